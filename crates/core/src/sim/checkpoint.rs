//! What outlives the process: a [`Checkpoint`] of the state (and the job resumed from it), the
//! final configuration and the [`Summary`].

use super::*;

impl Simulation {
    /// Continues a job from a checkpoint of the same scene.
    pub fn from_checkpoint(
        scene: &ResolvedScene,
        ckpt: Checkpoint,
    ) -> Result<Simulation, SimError> {
        if ckpt.scene != scene.canonical_json() {
            let old: serde_json::Value = serde_json::from_str(&ckpt.scene)
                .map_err(|e| SimError::Checkpoint(format!("its scene is not JSON: {e}")))?;
            let differing = super::extend::differing_keys(&old, &scene.to_flat_json());
            if let Some(k) = differing.first() {
                return Err(SimError::Checkpoint(format!(
                    "it belongs to a different scene (`{k}` differs)"
                )));
            }
        }
        let n = scene.n();
        if ckpt.x.len() != n || ckpt.y.len() != n || ckpt.r.len() != n || ckpt.u.len() != 2 * n {
            return Err(SimError::Checkpoint(
                "array lengths do not match the scene".into(),
            ));
        }
        if !ckpt.step.is_multiple_of(EPOCH) {
            return Err(SimError::Checkpoint(format!(
                "step {} is not a checkpoint boundary (multiple of {EPOCH})",
                ckpt.step
            )));
        }
        if !ckpt.order.is_empty() && !is_permutation(&ckpt.order, n) {
            return Err(SimError::Checkpoint(format!(
                "its bubble order is not a permutation of 0..{n}"
            )));
        }
        let mut sim = Self::with_state(scene, ckpt.bx, ckpt.x, ckpt.y, ckpt.r)?;
        sim.order = ckpt.order;
        sim.u = ckpt.u;
        sim.step = ckpt.step;
        sim.next_sample = ckpt.next_sample;
        sim.samples = ckpt.samples;
        sim.solver.stats = ckpt.stats;
        sim.timings = ckpt.timings;
        sim.wall_seconds = ckpt.wall_seconds;
        sim.prep_steps = ckpt.prep_steps;
        sim.observers = ckpt.observers;
        sim.energy = ckpt.energy;
        if let Some(a) = sim.integration.control_mut() {
            let Some(kept) = ckpt.adaptive else {
                return Err(SimError::Checkpoint(
                    "it lacks the adaptive integrator's state".into(),
                ));
            };
            *a = kept;
            sim.last_solve = SolveInfo {
                iterations: a.last_iterations,
                residual: a.last_residual,
            };
        }
        Ok(sim)
    }

    /// The job's state; exact for resume only when [`Simulation::at_boundary`] holds.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            scene: self.canonical.clone(),
            step: self.step,
            bx: self.bx,
            x: self.x.clone(),
            y: self.y.clone(),
            r: self.r.clone(),
            u: self.u.clone(),
            next_sample: self.next_sample,
            samples: self.samples.clone(),
            stats: self.solver.stats.clone(),
            timings: self.timings.clone(),
            wall_seconds: self.wall_seconds,
            prep_steps: self.prep_steps,
            observers: self.observers.clone(),
            adaptive: self.integration.control().cloned().map(|mut a| {
                a.last_iterations = self.last_solve.iterations;
                a.last_residual = self.last_solve.residual;
                a
            }),
            order: self.order.clone(),
            energy: self.energy.clone(),
        }
    }

    /// The run summary.
    pub fn summary(&self) -> Summary {
        Summary {
            numerics_version: durian_contract::NUMERICS_VERSION,
            steps: self.step,
            strain: self.strain(),
            samples: self.next_sample as usize,
            wall_seconds: self.wall_seconds,
            steps_per_second: if self.wall_seconds > 0.0 {
                self.step as f64 / self.wall_seconds
            } else {
                0.0
            },
            us_per_step: if self.step > 0 {
                1e6 * self.wall_seconds / self.step as f64
            } else {
                0.0
            },
            solver: self.solver.stats.clone(),
            timings: self.timings.clone(),
            prep_steps: self.prep_steps,
            adaptive: self.integration.control().map(|a| a.stats.clone()),
            implicit_factorizations: match &self.integration {
                Integration::Implicit(_, w) => Some(w.as_ref().map_or(0, |w| w.factorizations())),
                _ => None,
            },
            energy: self.energy_record(),
        }
    }

    /// The current configuration, in the format a run can start from and in the start file's
    /// numbering (see [`Simulation::order`]).
    pub fn configuration(&self) -> Configuration {
        let n = self.x.len();
        let gd = self.scene.scene.shear_rate;
        let public = |v: Vec<f64>| {
            if self.order.is_empty() {
                return v;
            }
            let mut out = vec![0.0; n];
            for (&k, value) in self.order.iter().zip(v) {
                out[k as usize] = value;
            }
            out
        };
        Configuration {
            format: FORMAT.into(),
            lx: self.bx.lx,
            ly: self.bx.ly,
            strain: self.strain(),
            offset: self.bx.offset,
            x: public(self.x.clone()),
            y: public(self.y.clone()),
            r: public(self.r.clone()),
            vx: public(self.u[..n].to_vec()),
            vy: public((0..n).map(|i| self.u[n + i] + gd * self.x[i]).collect()),
        }
    }
}

/// Whether `order` holds each of 0..n once.
fn is_permutation(order: &[u32], n: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n
        && order
            .iter()
            .all(|&k| (k as usize) < n && !std::mem::replace(&mut seen[k as usize], true))
}
