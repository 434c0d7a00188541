//! One step of the pipeline: neighbours → contacts and forces → velocity solve → measure →
//! integrate, and the right-hand side of the velocity system.

use super::*;

impl Simulation {
    /// Computes contacts, forces and velocities at the current positions without moving
    /// (used by tests and by the first sample).
    pub fn compute_velocities(&mut self) -> Result<SolveInfo, SimError> {
        let s = &self.scene.scene;
        let skin = s.skin;
        if self.verlet.needs_rebuild(self.x.len()) {
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
        }
        self.detect_contacts();
        self.solve_velocities()
    }

    /// Contacts and elastic forces at the current positions, with each contact's drag law.
    pub(super) fn detect_contacts(&mut self) {
        let s = &self.scene.scene;
        find_contacts(
            &self.bx,
            &self.x,
            &self.y,
            &self.r,
            s.k,
            s.drag_law(),
            &self.verlet,
            &mut self.contacts,
            &mut self.fx,
            &mut self.fy,
        );
    }

    pub(super) fn solve_velocities(&mut self) -> Result<SolveInfo, SimError> {
        let s = &self.scene.scene;
        let n = self.x.len();
        let (k, b, gd, dt) = (s.k, s.b, s.shear_rate, self.scene.dt);
        let implicit = s.integrator == Integrator::Implicit;
        if s.dissipation == Dissipation::MeanField && !implicit {
            let (ux, uy) = self.u.split_at_mut(n);
            // For b = 2^k, f·(1/b) is f/b bit for bit: 1/b is exact, and both round the same
            // real number once. A multiply is a fraction of a divide's cost (b = 1 by default).
            let inv = 1.0 / b;
            let exact = b.is_normal() && inv.is_normal() && b.to_bits() & ((1 << 52) - 1) == 0;
            // Two plain loops, not one chained iterator: a chain tests which half it is in at
            // every element, and neither loop vectorized.
            wide(|| {
                for (u, f) in [(ux, &self.fx), (uy, &self.fy)] {
                    if exact {
                        u.iter_mut().zip(f).for_each(|(u, f)| *u = f * inv);
                    } else {
                        u.iter_mut().zip(f).for_each(|(u, f)| *u = f / b);
                    }
                }
            });
            return Ok(SolveInfo::default());
        }
        let ks = if implicit { Some(dt * k) } else { None };
        let step = self.step;
        solve_velocity_system(
            &mut self.solver,
            &self.verlet,
            &self.diag,
            &self.contacts,
            (&self.fx, &self.fy),
            gd,
            ks,
            (&mut self.rhs, &mut self.stiff),
            &mut self.u,
        )
        .map_err(|source| SimError::Solve { step, source })
    }

    /// One step of the scene's integrator.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.step_keeping(true)
    }

    /// One step; with `keep_contacts` false a mean-field Euler step that measures nothing may
    /// skip the contact arrays ([`Simulation::contacts`] is then stale until the next step
    /// that keeps them). Only `advance` passes false, for all but its last step, so what the
    /// public API shows after a call is unchanged.
    pub(super) fn step_keeping(&mut self, keep_contacts: bool) -> Result<(), SimError> {
        match self.integration {
            Integration::Implicit(..) => return self.step_adaptive(),
            Integration::Rkc(..) => return self.step_rkc(),
            Integration::Fixed => {}
        }
        let wall = Instant::now();
        let gd = self.scene.scene.shear_rate;
        let dt = self.scene.dt;
        let t0 = Instant::now();
        self.refresh_workspace();
        let t1 = Instant::now();
        let forces_only = !keep_contacts && self.forces_suffice();
        let overlap = if forces_only {
            let s = &self.scene.scene;
            elastic_forces(
                &self.bx,
                &self.x,
                &self.y,
                &self.r,
                s.k,
                &self.verlet,
                &mut self.fx,
                &mut self.fy,
                s.max_overlap,
            )
        } else {
            self.detect_contacts();
            None
        };
        let t2 = Instant::now();
        self.last_solve = self.solve_velocities()?;
        let t3 = Instant::now();
        if let Some((bubble, value)) = overlap {
            return Err(self.diverged(bubble, "overlap", value));
        }
        if forces_only {
            self.check_velocities()?;
        } else {
            self.check_finite()?;
        }
        self.account_energy(Some(dt));
        self.maybe_sample();
        self.maybe_observe();
        let t4 = Instant::now();
        self.advance_positions(dt, gd);
        self.step += 1;
        let t5 = Instant::now();
        self.timings.neighbours += (t1 - t0).as_secs_f64();
        self.timings.contacts += (t2 - t1).as_secs_f64();
        self.timings.solve += (t3 - t2).as_secs_f64();
        self.timings.measure += (t4 - t3).as_secs_f64();
        self.timings.integrate += (t5 - t4).as_secs_f64();
        self.wall_seconds += wall.elapsed().as_secs_f64();
        Ok(())
    }

    /// The Verlet list and solver state on their schedule: rebuilt from the state every
    /// [`EPOCH`] steps (what makes resume bit-identical), and the list whenever it is outrun.
    pub(super) fn refresh_workspace(&mut self) {
        let skin = self.scene.scene.skin;
        if self.step.is_multiple_of(EPOCH) {
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            self.solver.reset();
            if let Integration::Implicit(_, Some(w)) = &mut self.integration {
                w.reset();
            }
            self.timings.rebuilds += 1;
        } else if self.verlet.needs_rebuild(self.x.len()) {
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            self.timings.rebuilds += 1;
        }
    }

    /// Whether this step's velocities and measurements need only the elastic forces: a
    /// mean-field forward-Euler step at which no sample and no Δv histogram is due (the only
    /// measurements that read contacts).
    /// The energy balance reads the contacts at every step, so a job that keeps one never
    /// skips them (same bits: the forces are the same either way).
    fn forces_suffice(&self) -> bool {
        let s = &self.scene.scene;
        self.energy.is_none()
            && s.dissipation == Dissipation::MeanField
            && s.integrator == Integrator::Euler
            && !self.sample_due()
            && !s
                .dv_every
                .is_some_and(|every| self.due(self.observers.next_dv, every))
    }

    /// The velocity half of [`Self::check_finite`].
    fn check_velocities(&self) -> Result<(), SimError> {
        // Most steps find nothing: a branch-free scan first (it vectorizes), and the search
        // for the culprit only once the scan saw one.
        if !self.u.iter().fold(false, |a, v| a | !v.is_finite()) {
            return Ok(());
        }
        let n = self.x.len();
        if let Some(i) = self.u.iter().position(|v| !v.is_finite()) {
            return Err(self.diverged(i % n, "velocity", self.u[i]));
        }
        Ok(())
    }

    /// No overlap beyond `max_overlap` and every velocity finite, else the first culprit.
    pub(super) fn check_finite(&self) -> Result<(), SimError> {
        let bound = self.scene.scene.max_overlap;
        let delta = &self.contacts.delta;
        // As in check_velocities: the exact search only after a branch-free scan saw one.
        if delta.iter().fold(false, |a, d| a | (*d > bound)) {
            if let Some(q) = delta.iter().position(|d| *d > bound) {
                let bubble = self.contacts.i[q] as usize;
                return Err(self.diverged(bubble, "overlap", delta[q]));
            }
        }
        self.check_velocities()
    }

    /// The error of a step that diverged at `bubble`.
    pub(super) fn diverged(&self, bubble: usize, quantity: &'static str, value: f64) -> SimError {
        SimError::Diverged {
            step: self.step,
            strain: self.strain(),
            bubble,
            quantity,
            value,
        }
    }

    /// All measurements at the current positions and velocities.
    pub fn measure(&mut self) -> Sample {
        let s = &self.scene.scene;
        let n = self.x.len();
        let c = &self.contacts;
        let (se, sv) = stresses(
            c,
            s.k,
            &self.u[..n],
            &self.u[n..],
            s.shear_rate,
            self.bx.area(),
        );
        let (dead, z_alive) = rattlers(c, &mut self.count, &mut self.alive);
        let energy: f64 = c.delta.iter().map(|d| 0.5 * s.k * d * d).sum::<f64>() / n as f64;
        let alive = n - dead;
        Sample {
            step: self.step,
            time: self.time(),
            strain: self.strain(),
            sigma_e: se,
            sigma_v: sv,
            pressure_e: -(se[0] + se[3]) / 2.0,
            pressure_v: -(sv[0] + sv[3]) / 2.0,
            energy,
            contacts: c.len() as u64,
            z: 2.0 * c.len() as f64 / n as f64,
            z_nr: if alive > 0 {
                2.0 * z_alive as f64 / alive as f64
            } else {
                0.0
            },
            rattlers: dead as u64,
            solver_iterations: self.last_solve.iterations,
            solver_residual: self.last_solve.residual,
        }
    }

    /// r ← r + (u + affine)·Δt, then wrap; the box offset advances with the strain.
    pub(super) fn advance_positions(&mut self, dt: f64, gd: f64) {
        wide(|| self.move_bubbles(dt, gd));
    }

    /// [`Simulation::advance_positions`], inlined into [`wide`]'s two builds.
    #[inline(always)]
    fn move_bubbles(&mut self, dt: f64, gd: f64) {
        let n = self.x.len();
        let dgamma = gd * dt;
        if gd != 0.0 {
            // Without shear the offset never moves: no Lees–Edwards arithmetic at all.
            self.bx.shear(dgamma);
        }
        // The offset moves first. A branch-free pass moves every bubble and counts those
        // that left the box (NaN counts), and only then are they wrapped: a step moves a few
        // bubbles out, and a wrap inside the move kept the pass from vectorizing.
        let (ux, uy) = self.u.split_at(n);
        let (lx, ly) = (self.bx.lx, self.bx.ly);
        let mut outside = 0usize;
        for (((x, y), u), v) in self.x.iter_mut().zip(&mut self.y[..n]).zip(ux).zip(uy) {
            let x0 = *x;
            *x += u * dt;
            *y += (v + gd * x0) * dt;
            outside += usize::from(!((0.0..lx).contains(x) & (0.0..ly).contains(y)));
        }
        if outside > 0 {
            for (x, y) in self.x.iter_mut().zip(&mut self.y) {
                self.bx.wrap_position(x, y);
            }
        }
        self.verlet.record_motion(ux, uy, dt, dgamma);
    }
}

/// The right-hand side of the velocity system for the non-affine velocity: elastic forces,
/// the drag of the affine relative motion across each contact, and, for a linearly implicit
/// step (`ks` = Δt·k), the normal stiffness acting on that affine motion; `stiff` receives the
/// per-contact stiffness of the matrix (empty for an explicit step).
pub(crate) fn velocity_rhs(
    c: &Contacts,
    fx: &[f64],
    fy: &[f64],
    gd: f64,
    ks: Option<f64>,
    rhs: &mut [f64],
    stiff: &mut Vec<f64>,
) {
    let n = fx.len();
    rhs[..n].copy_from_slice(fx);
    rhs[n..].copy_from_slice(fy);
    // Drag across a sheared contact pulls the pair toward the affine relative velocity γ̇·r_x.
    // (Keeping bubble i's sum in a register row by row, same bits, measured no faster:
    // farm-bench 1.007 on a 20 000-step job at γ̇ = 1e-6; a row's end mispredicts.)
    for q in 0..c.len() {
        let (i, j) = (c.i[q] as usize, c.j[q] as usize);
        let t = c.b[q] * gd * c.rx[q];
        rhs[n + i] += t;
        rhs[n + j] -= t;
    }
    stiff.clear();
    if let Some(ks) = ks {
        // Linearized elastic force at r + Δt·v: the normal stiffness Δt·k·n nᵀ joins the
        // matrix, and its action on the affine relative motion γ̇·r_x·ŷ joins the rhs.
        for q in 0..c.len() {
            let (i, j) = (c.i[q] as usize, c.j[q] as usize);
            stiff.push(ks);
            let g = ks * gd * c.rx[q] * c.ny[q];
            rhs[i] += g * c.nx[q];
            rhs[n + i] += g * c.ny[q];
            rhs[j] -= g * c.nx[q];
            rhs[n + j] -= g * c.ny[q];
        }
    }
}

/// The velocity solve of every integrator, written once: the right-hand side from the forces
/// `f` on `contacts` and the affine drag (with `ks`, also the implicit stiffness) into `work`,
/// then `solver` on that system, warm-started from `u`.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_velocity_system(
    solver: &mut VelocitySolver,
    verlet: &VerletList,
    diag: &[f64],
    contacts: &Contacts,
    f: (&[f64], &[f64]),
    gd: f64,
    ks: Option<f64>,
    work: (&mut [f64], &mut Vec<f64>),
    u: &mut [f64],
) -> Result<SolveInfo, FactorError> {
    let (rhs, stiff) = work;
    velocity_rhs(contacts, f.0, f.1, gd, ks, rhs, stiff);
    let sys = System {
        diag,
        contacts,
        stiff,
    };
    solver.solve(verlet, &sys, rhs, u)
}

/// Runs `f` built with AVX2 where the CPU has it, so the per-bubble passes inlined into it
/// take four lanes instead of baseline x86-64's two. The operations are the same (no FMA:
/// AVX2 does not enable it, and Rust never contracts a multiply and an add), so the bits are.
#[inline(always)]
fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the CPU has AVX2.
        return unsafe { avx2(f) };
    }
    f()
}
