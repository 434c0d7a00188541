//! The step pipeline of one job: neighbours → contacts and forces → velocity solve → measure →
//! integrate, plus checkpoints that make a resumed job bit-identical to an uninterrupted one.
//!
//! State (positions, velocities, strain, samples) is what a [`Checkpoint`] holds; the Verlet
//! list, contacts, factor and scratch are workspace, rebuilt on resume. Bit-identical resume
//! rests on two rules: every sum runs over contacts in sorted pair order, and the workspace is
//! rebuilt from the state on a fixed schedule (every [`EPOCH`] steps), the only steps at which a
//! checkpoint may be taken.

use crate::config::{ConfigError, Configuration, FORMAT};
use crate::contacts::{find_contacts, Contacts};
use crate::geometry::LeesEdwardsBox;
use crate::measure::{rattlers, stresses, Sample};
use crate::neighbours::VerletList;
use crate::observe::{Correlation, DvHistogram};
use crate::rng::SplitMix64;
use crate::scene::{Dissipation, Init, Integrator, ResolvedScene, Scene};
use crate::solver::factor::FactorError;
use crate::solver::{SolveInfo, SolverStats, System, VelocitySolver};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

pub mod adaptive;
pub mod extend;
pub mod rkc;
use adaptive::AdaptiveState;

/// Steps between forced rebuilds of the workspace; checkpoints are taken only on these steps.
pub const EPOCH: u64 = 256;
/// Mean-field relaxation steps used to remove the overlaps of a random start before step 0.
pub const PREP_STEPS_MAX: u32 = 4000;

/// Why a job stopped early.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scene was refused.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The initial configuration could not be used.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A velocity, force or overlap left its physical range.
    #[error(
        "diverged at step {step} (strain {strain:.6}): bubble {bubble} has {quantity} = {value:e}"
    )]
    Diverged {
        /// Step at which it was detected.
        step: u64,
        /// Strain at that step.
        strain: f64,
        /// The offending bubble.
        bubble: usize,
        /// Which quantity (velocity, overlap).
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// The velocity factorization failed even with extra regularization.
    #[error("velocity solve failed at step {step}: {source}")]
    Solve {
        /// Step.
        step: u64,
        /// Cause.
        source: FactorError,
    },
    /// A checkpoint does not belong to this scene or is inconsistent.
    #[error("checkpoint rejected: {0}")]
    Checkpoint(String),
}

/// Where a job stands.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// Time reached.
    pub time: f64,
    /// Strain reached.
    pub strain: f64,
    /// Fraction of the run done, in [0, 1].
    pub fraction: f64,
}

/// Wall time spent per stage (seconds), for the run summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Verlet-list rebuilds.
    pub neighbours: f64,
    /// Contact detection and elastic forces.
    pub contacts: f64,
    /// Right-hand side and velocity solve.
    pub solve: f64,
    /// Measurements.
    pub measure: f64,
    /// Position update.
    pub integrate: f64,
    /// Verlet rebuilds done.
    pub rebuilds: u64,
}

/// The run summary written as `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Steps done.
    pub steps: u64,
    /// Strain reached.
    pub strain: f64,
    /// Samples taken.
    pub samples: usize,
    /// Wall time of the stepping (seconds, summed over resumes).
    pub wall_seconds: f64,
    /// Steps per wall second.
    pub steps_per_second: f64,
    /// Microseconds per step.
    pub us_per_step: f64,
    /// Solver statistics.
    pub solver: SolverStats,
    /// Per-stage wall time.
    pub timings: Timings,
    /// Mean-field relaxation steps before step 0 (random starts).
    pub prep_steps: u32,
    /// Accepted and rejected steps and the distribution of Δt (adaptive integrators only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<adaptive::AdaptiveStats>,
    /// Factorizations of the coupled implicit system (`adaptive_implicit` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub implicit_factorizations: Option<u64>,
}

/// Everything needed to continue a job exactly where it stopped.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    /// Canonical scene text, to refuse a checkpoint of another job.
    pub scene: String,
    /// Step.
    pub step: u64,
    /// Lees–Edwards box.
    pub bx: LeesEdwardsBox,
    /// Positions.
    pub x: Vec<f64>,
    /// Positions.
    pub y: Vec<f64>,
    /// Radii.
    pub r: Vec<f64>,
    /// Non-affine velocities of the last step, block layout (the CG warm start).
    pub u: Vec<f64>,
    /// Index of the next sample.
    pub next_sample: u64,
    /// Samples so far.
    pub samples: Vec<Sample>,
    /// Solver statistics so far.
    pub stats: SolverStats,
    /// Stage timings so far.
    pub timings: Timings,
    /// Wall seconds so far.
    pub wall_seconds: f64,
    /// Relaxation steps of the random start.
    pub prep_steps: u32,
    /// Optional measurements and their schedules.
    pub observers: Observers,
    /// The adaptive integrators' controller (time, next step, statistics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveState>,
}

/// The optional measurements of a job (scene keys `corr_every`, `dv_every`, `snapshot_every`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Observers {
    /// Lane velocity correlation, when switched on.
    pub corr: Option<Correlation>,
    /// Relative-velocity histograms, when switched on.
    pub dv: Option<DvHistogram>,
    /// Index of the next C(y) measurement.
    pub next_corr: u64,
    /// Index of the next Δv measurement.
    pub next_dv: u64,
    /// Index of the next snapshot.
    pub next_snapshot: u64,
    /// Snapshots taken but not yet collected with [`Simulation::drain_snapshots`].
    pub snapshots: Vec<(u64, Configuration)>,
}

/// A table of an accumulating measurement: (file stem, columns, rows).
pub type ExtraTable = (
    &'static str,
    &'static [crate::measure::Column],
    Vec<Vec<f64>>,
);

/// One job: state plus the workspace of its step pipeline.
pub struct Simulation {
    scene: ResolvedScene,
    canonical: String,
    bx: LeesEdwardsBox,
    x: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    /// Non-affine velocity, block layout [ux.., uy..].
    u: Vec<f64>,
    step: u64,
    next_sample: u64,
    samples: Vec<Sample>,
    wall_seconds: f64,
    prep_steps: u32,
    timings: Timings,
    observers: Observers,
    // Workspace.
    verlet: VerletList,
    contacts: Contacts,
    fx: Vec<f64>,
    fy: Vec<f64>,
    rhs: Vec<f64>,
    diag: Vec<f64>,
    stiff: Vec<f64>,
    count: Vec<u32>,
    alive: Vec<bool>,
    solver: VelocitySolver,
    last_solve: SolveInfo,
    adaptive: Option<AdaptiveState>,
    work: Option<Box<adaptive::Work>>,
    rkc: Option<Box<rkc::Work>>,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("scene", &self.scene.to_string())
            .field("step", &self.step)
            .finish()
    }
}

impl Simulation {
    /// A new job at step 0: a random start (relaxed) or the configuration file of the scene.
    pub fn new(scene: &ResolvedScene) -> Result<Simulation, SimError> {
        let n = scene.n();
        let (bx, x, y, r) = match &scene.scene.init {
            Init::Random => {
                let mut rng = SplitMix64::new(scene.scene.seed);
                let mut x = Vec::with_capacity(n);
                let mut y = Vec::with_capacity(n);
                for _ in 0..n {
                    x.push(rng.uniform() * scene.lx);
                    y.push(rng.uniform() * scene.ly);
                }
                let r = (0..n)
                    .map(|i| {
                        if i < scene.n_small {
                            scene.r_small
                        } else {
                            scene.r_large
                        }
                    })
                    .collect();
                (LeesEdwardsBox::new(scene.lx, scene.ly), x, y, r)
            }
            Init::File(path) => {
                let c = Configuration::load(Path::new(path))?;
                let mut bx = LeesEdwardsBox::new(c.lx, c.ly);
                bx.offset = crate::geometry::wrap(c.offset, c.ly);
                (bx, c.x, c.y, c.r)
            }
        };
        let mut sim = Self::with_state(scene, bx, x, y, r)?;
        for i in 0..n {
            let (xi, yi) = (&mut sim.x[i], &mut sim.y[i]);
            sim.bx.wrap_position(xi, yi);
        }
        if matches!(scene.scene.init, Init::Random) {
            sim.relax_start();
        }
        Ok(sim)
    }

    /// A job starting from `config` (bubbles, radii, box, offset); the scene's `n`, `phi` and
    /// box are replaced by the configuration's.
    pub fn from_configuration(
        scene: &Scene,
        config: &Configuration,
    ) -> Result<Simulation, SimError> {
        config.validate()?;
        let mut s = scene.clone();
        s.phi = config.phi();
        s.n = Some(config.x.len() as u64);
        s.init = Init::Random;
        // The file fixes box and radii; the scene's own box rules (from φ, N, small_fraction)
        // would judge a box the run never uses.
        s.validate()?;
        let r_small = 1.0;
        let n_small = config
            .r
            .iter()
            .filter(|r| (**r - r_small).abs() < 1e-12)
            .count();
        s.make_defaults_explicit();
        let dt = s.time_step();
        let resolved = ResolvedScene {
            scene: s,
            n_small,
            n_large: config.r.len() - n_small,
            lx: config.lx,
            ly: config.ly,
            r_small,
            r_large: config.r.iter().cloned().fold(r_small, f64::max),
            dt,
        };
        let mut bx = LeesEdwardsBox::new(config.lx, config.ly);
        bx.offset = crate::geometry::wrap(config.offset, config.ly);
        let mut sim = Self::with_state(
            &resolved,
            bx,
            config.x.clone(),
            config.y.clone(),
            config.r.clone(),
        )?;
        for i in 0..sim.x.len() {
            let (xi, yi) = (&mut sim.x[i], &mut sim.y[i]);
            sim.bx.wrap_position(xi, yi);
        }
        Ok(sim)
    }

    fn with_state(
        scene: &ResolvedScene,
        bx: LeesEdwardsBox,
        x: Vec<f64>,
        y: Vec<f64>,
        r: Vec<f64>,
    ) -> Result<Simulation, SimError> {
        let n = x.len();
        let s = &scene.scene;
        let coupled = s.integrator == Integrator::Implicit;
        let diag_value = match s.dissipation {
            Dissipation::Durian | Dissipation::Overlap => s.epsilon * s.b,
            Dissipation::MeanField => s.b,
        };
        Ok(Simulation {
            canonical: scene.canonical_json(),
            scene: scene.clone(),
            bx,
            x,
            y,
            r,
            u: vec![0.0; 2 * n],
            step: 0,
            next_sample: 0,
            samples: Vec::new(),
            wall_seconds: 0.0,
            prep_steps: 0,
            timings: Timings::default(),
            observers: Observers {
                corr: s
                    .corr_every
                    .map(|_| Correlation::new(s.corr_lane_width, s.corr_bin, bx.ly)),
                dv: s
                    .dv_every
                    .map(|_| DvHistogram::new(s.dv_min, s.dv_max, s.dv_bins_per_decade)),
                ..Observers::default()
            },
            verlet: VerletList::new(),
            contacts: Contacts::default(),
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            rhs: vec![0.0; 2 * n],
            diag: vec![diag_value; n],
            stiff: Vec::new(),
            count: vec![0; n],
            alive: vec![true; n],
            solver: VelocitySolver::new(s.solver, s.cg_tol.unwrap_or(1e-10), coupled),
            last_solve: SolveInfo::default(),
            adaptive: s
                .integrator
                .is_adaptive()
                .then(|| AdaptiveState::new(scene.dt.min(s.adaptive_dt_max()))),
            work: None,
            rkc: None,
        })
    }

    /// Steepest descent with mean-field drag (no shear) until the random start's huge overlaps
    /// are gone: the energy stops falling by more than 1e-6 per step relative.
    fn relax_start(&mut self) {
        let s = &self.scene.scene;
        let (k, b, skin) = (s.k, s.b, s.skin);
        // Stable for mean field (stiffness up to ~2zk against b); the random start is far
        // denser locally, so start smaller.
        let dt = 0.05 * b / k;
        let mut e_prev = f64::INFINITY;
        for it in 0..PREP_STEPS_MAX {
            if self.verlet.needs_rebuild(self.x.len()) {
                self.verlet
                    .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            }
            find_contacts(
                &self.bx,
                &self.x,
                &self.y,
                &self.r,
                k,
                |_| 0.0,
                &self.verlet,
                &mut self.contacts,
                &mut self.fx,
                &mut self.fy,
            );
            let e: f64 = self.contacts.delta.iter().map(|d| 0.5 * k * d * d).sum();
            self.prep_steps = it + 1;
            if e == 0.0 || (e_prev - e) < 1e-6 * e {
                break;
            }
            e_prev = e;
            let n = self.x.len();
            for i in 0..n {
                self.u[i] = self.fx[i] / b;
                self.u[n + i] = self.fy[i] / b;
            }
            self.advance_positions(dt, 0.0);
        }
        self.u.fill(0.0);
        self.verlet = VerletList::new();
    }

    /// Continues a job from a checkpoint of the same scene.
    pub fn from_checkpoint(
        scene: &ResolvedScene,
        ckpt: Checkpoint,
    ) -> Result<Simulation, SimError> {
        if ckpt.scene != scene.canonical_json() {
            return Err(SimError::Checkpoint(
                "it belongs to a different scene".into(),
            ));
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
        let mut sim = Self::with_state(scene, ckpt.bx, ckpt.x, ckpt.y, ckpt.r)?;
        sim.u = ckpt.u;
        sim.step = ckpt.step;
        sim.next_sample = ckpt.next_sample;
        sim.samples = ckpt.samples;
        sim.solver.stats = ckpt.stats;
        sim.timings = ckpt.timings;
        sim.wall_seconds = ckpt.wall_seconds;
        sim.prep_steps = ckpt.prep_steps;
        sim.observers = ckpt.observers;
        if sim.adaptive.is_some() {
            if ckpt.adaptive.is_none() {
                return Err(SimError::Checkpoint(
                    "it lacks the adaptive integrator's state".into(),
                ));
            }
            sim.adaptive = ckpt.adaptive;
            let a = sim.adaptive.as_ref().expect("checked above");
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
            adaptive: self.adaptive.clone().map(|mut a| {
                a.last_iterations = self.last_solve.iterations;
                a.last_residual = self.last_solve.residual;
                a
            }),
        }
    }

    /// Whether a checkpoint taken now resumes bit-identically.
    pub fn at_boundary(&self) -> bool {
        self.step.is_multiple_of(EPOCH)
    }

    /// Steps until the next checkpoint boundary (or the end).
    pub fn advance_to_boundary(&mut self) -> Result<(), SimError> {
        while !self.at_boundary() && !self.is_finished() {
            self.step()?;
        }
        Ok(())
    }

    /// Runs at most `max_steps` steps, stopping early at the end of the job.
    pub fn advance(&mut self, max_steps: u64) -> Result<(), SimError> {
        for _ in 0..max_steps {
            if self.is_finished() {
                break;
            }
            self.step()?;
        }
        Ok(())
    }

    /// Runs to the end.
    pub fn run(&mut self) -> Result<(), SimError> {
        self.advance(u64::MAX)
    }

    /// Time at the start of the current step.
    pub fn time(&self) -> f64 {
        match &self.adaptive {
            Some(a) => a.t,
            None => self.step as f64 * self.scene.dt,
        }
    }

    /// Strain at the start of the current step.
    pub fn strain(&self) -> f64 {
        self.scene.scene.shear_rate * self.time()
    }

    /// Whether the run reached its end (strain, or duration when γ̇ = 0) and took its last sample.
    pub fn is_finished(&self) -> bool {
        if let Some(a) = &self.adaptive {
            return a.finished;
        }
        // The small tolerance keeps a final sample at exactly `strain` from being lost to rounding.
        self.time() > self.scene.end_time() * (1.0 + 1e-12) + 1e-12
    }

    /// Where the job stands.
    pub fn progress(&self) -> Progress {
        Progress {
            step: self.step,
            time: self.time(),
            strain: self.strain(),
            fraction: (self.time() / self.scene.end_time()).min(1.0),
        }
    }

    /// Samples taken so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The resolved scene.
    pub fn scene(&self) -> &ResolvedScene {
        &self.scene
    }

    /// Positions x.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Positions y.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Non-affine velocities of the last step (block layout: x-components, then y-components).
    pub fn velocities(&self) -> &[f64] {
        &self.u
    }

    /// The box.
    pub fn lees_edwards_box(&self) -> &LeesEdwardsBox {
        &self.bx
    }

    /// Current contacts (after the last step's detection).
    pub fn contacts(&self) -> &Contacts {
        &self.contacts
    }

    /// Number of pairs in the Verlet list (a cost indicator for benchmarks).
    pub fn verlet_pairs(&self) -> usize {
        self.verlet.len()
    }

    /// The run summary.
    pub fn summary(&self) -> Summary {
        Summary {
            steps: self.step,
            strain: self.strain(),
            samples: self.samples.len(),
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
            adaptive: self.adaptive.as_ref().map(|a| a.stats.clone()),
            implicit_factorizations: (self.scene.scene.integrator == Integrator::AdaptiveImplicit)
                .then(|| self.work.as_ref().map_or(0, |w| w.factorizations())),
        }
    }

    /// The current configuration, in the format a run can start from.
    pub fn configuration(&self) -> Configuration {
        let n = self.x.len();
        let gd = self.scene.scene.shear_rate;
        Configuration {
            format: FORMAT.into(),
            lx: self.bx.lx,
            ly: self.bx.ly,
            strain: self.strain(),
            offset: self.bx.offset,
            x: self.x.clone(),
            y: self.y.clone(),
            r: self.r.clone(),
            vx: self.u[..n].to_vec(),
            vy: (0..n).map(|i| self.u[n + i] + gd * self.x[i]).collect(),
        }
    }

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
    fn detect_contacts(&mut self) {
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

    fn solve_velocities(&mut self) -> Result<SolveInfo, SimError> {
        let s = &self.scene.scene;
        let n = self.x.len();
        let (k, b, gd, dt) = (s.k, s.b, s.shear_rate, self.scene.dt);
        let implicit = s.integrator == Integrator::Implicit;
        if s.dissipation == Dissipation::MeanField && !implicit {
            for i in 0..n {
                self.u[i] = self.fx[i] / b;
                self.u[n + i] = self.fy[i] / b;
            }
            return Ok(SolveInfo::default());
        }
        let ks = if implicit { Some(dt * k) } else { None };
        velocity_rhs(
            &self.contacts,
            &self.fx,
            &self.fy,
            gd,
            ks,
            &mut self.rhs,
            &mut self.stiff,
        );
        let sys = System {
            diag: &self.diag,
            contacts: &self.contacts,
            stiff: &self.stiff,
        };
        let step = self.step;
        let info = self
            .solver
            .solve(&self.verlet, &sys, &self.rhs, &mut self.u)
            .map_err(|source| SimError::Solve { step, source })?;
        Ok(info)
    }

    /// One step of the scene's integrator.
    pub fn step(&mut self) -> Result<(), SimError> {
        match self.scene.scene.integrator {
            Integrator::AdaptiveImplicit => return self.step_adaptive(),
            Integrator::Rkc => return self.step_rkc(),
            Integrator::Euler | Integrator::Implicit => {}
        }
        let wall = Instant::now();
        let gd = self.scene.scene.shear_rate;
        let dt = self.scene.dt;
        let t0 = Instant::now();
        self.refresh_workspace();
        let t1 = Instant::now();
        self.detect_contacts();
        let t2 = Instant::now();
        self.last_solve = self.solve_velocities()?;
        let t3 = Instant::now();
        self.check_finite()?;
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
    fn refresh_workspace(&mut self) {
        let skin = self.scene.scene.skin;
        if self.step.is_multiple_of(EPOCH) {
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            self.solver.reset();
            if let Some(w) = self.work.as_mut() {
                w.reset();
            }
            self.timings.rebuilds += 1;
        } else if self.verlet.needs_rebuild(self.x.len()) {
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            self.timings.rebuilds += 1;
        }
    }

    fn check_finite(&self) -> Result<(), SimError> {
        let n = self.x.len();
        let bound = self.scene.scene.max_overlap;
        let diverged = |bubble, quantity, value| SimError::Diverged {
            step: self.step,
            strain: self.strain(),
            bubble,
            quantity,
            value,
        };
        if let Some(q) = self.contacts.delta.iter().position(|d| *d > bound) {
            return Err(diverged(
                self.contacts.i[q] as usize,
                "overlap",
                self.contacts.delta[q],
            ));
        }
        if let Some(i) = self.u.iter().position(|v| !v.is_finite()) {
            return Err(diverged(i % n, "velocity", self.u[i]));
        }
        Ok(())
    }

    fn maybe_sample(&mut self) {
        let s = &self.scene.scene;
        let due = if s.shear_rate > 0.0 {
            self.strain() >= self.next_sample as f64 * s.sample_strain * (1.0 - 1e-12)
        } else {
            self.time() >= self.next_sample as f64 * s.sample_time * (1.0 - 1e-12)
        };
        if due {
            let sample = self.measure();
            if let Some(a) = self.adaptive.as_mut() {
                a.close_interval(sample.strain);
            }
            self.samples.push(sample);
            self.next_sample += 1;
        }
    }

    /// Whether the measurement with index `next` on a strain grid of `every` is due now.
    fn due(&self, next: u64, every: f64) -> bool {
        self.strain() >= next as f64 * every * (1.0 - 1e-12)
    }

    fn maybe_observe(&mut self) {
        let s = &self.scene.scene;
        let n = self.x.len();
        if let Some(every) = s.corr_every {
            if self.due(self.observers.next_corr, every) {
                if let Some(c) = self.observers.corr.as_mut() {
                    c.accumulate(&self.x, &self.y, &self.u[..n], self.bx.lx, self.bx.ly);
                }
                self.observers.next_corr += 1;
            }
        }
        if let Some(every) = s.dv_every {
            if self.due(self.observers.next_dv, every) {
                let gd = s.shear_rate;
                if let Some(h) = self.observers.dv.as_mut() {
                    h.accumulate(&self.contacts, &self.u[..n], &self.u[n..], gd);
                }
                self.observers.next_dv += 1;
            }
        }
        if let Some(every) = s.snapshot_every {
            if self.due(self.observers.next_snapshot, every) {
                let conf = self.configuration();
                let k = self.observers.next_snapshot;
                self.observers.snapshots.push((k, conf));
                self.observers.next_snapshot += 1;
            }
        }
    }

    /// Snapshots taken since the last call, with their index (write them as they come).
    pub fn drain_snapshots(&mut self) -> Vec<(u64, Configuration)> {
        std::mem::take(&mut self.observers.snapshots)
    }

    /// Tables of the switched-on accumulating measurements: (file stem, columns, rows), e.g.
    /// `("corr", …)` for `corr.parquet` and `("dv_hist", …)` for `dv_hist.parquet`.
    pub fn extra_tables(&self) -> Vec<ExtraTable> {
        let mut t = Vec::new();
        if let Some(c) = &self.observers.corr {
            t.push(("corr", Correlation::COLUMNS, c.table()));
        }
        if let Some(h) = &self.observers.dv {
            t.push(("dv_hist", DvHistogram::COLUMNS, h.table()));
        }
        if let Some(a) = &self.adaptive {
            let rows = a.rows.iter().map(|r| r.to_vec()).collect();
            t.push(("steps", adaptive::STEP_COLUMNS, rows));
        }
        t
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
    fn advance_positions(&mut self, dt: f64, gd: f64) {
        let n = self.x.len();
        for i in 0..n {
            let x0 = self.x[i];
            self.x[i] += self.u[i] * dt;
            self.y[i] += (self.u[n + i] + gd * x0) * dt;
        }
        let dgamma = gd * dt;
        if gd != 0.0 {
            // Without shear the offset never moves: no Lees–Edwards arithmetic at all.
            self.bx.shear(dgamma);
        }
        for i in 0..n {
            let (xi, yi) = (&mut self.x[i], &mut self.y[i]);
            self.bx.wrap_position(xi, yi);
        }
        let (ux, uy) = self.u.split_at(n);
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
