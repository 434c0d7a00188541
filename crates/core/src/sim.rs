//! The step pipeline of one job: neighbours → contacts and forces → velocity solve → measure →
//! integrate, plus checkpoints that make a resumed job bit-identical to an uninterrupted one.
//!
//! State (positions, velocities, strain, samples) is what a [`Checkpoint`] holds; the Verlet
//! list, contacts, factor and scratch are workspace, rebuilt on resume. Bit-identical resume
//! rests on two rules: every sum runs over contacts in sorted pair order, and the workspace is
//! rebuilt from the state on a fixed schedule (every [`EPOCH`] steps), the only steps at which a
//! checkpoint may be taken.
//!
//! This file owns the types and the run loop; `init` starts a job, `step` is the pipeline (and
//! the fixed-Δt step), `control` the integrators' common interface and the step-length
//! controller of the error-controlled ones, `adaptive` and `rkc` their trial steps, `sampling`
//! the schedule of measurements, `checkpoint` what outlives the process.

use crate::config::{ConfigError, Configuration, FORMAT};
use crate::contacts::{elastic_forces, find_contacts, Contacts};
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
mod checkpoint;
pub mod control;
pub mod energy;
pub mod extend;
mod init;
pub mod rkc;
mod sampling;
mod step;
use control::{AdaptiveState, Integration};
use step::solve_velocity_system;

/// Steps between forced rebuilds of the workspace; checkpoints are taken only on these steps.
pub const EPOCH: u64 = 256;
/// Mean-field relaxation steps used to remove the overlaps of a random start before step 0.
pub const PREP_STEPS_MAX: u32 = 4000;

/// What to check after a divergence: an overlap beyond `max_overlap` is a bound of the scene,
/// and at high rates it can be the model itself (fig2_4's φ = 0.87, γ̇ = 0.1 job reached
/// δ = 1.0 r_s at Δt = 0.01, 200× inside Euler's bound, and runs to the end with the bound at 2:
/// docs/collapse.md).
fn divergence_hint(quantity: &str) -> &'static str {
    if quantity == "overlap" {
        " (over the scene's max_overlap: if Δt is well inside the integrator's stability bound the \
         overlap may be the model's at this rate, not a numerical divergence; max_overlap can be \
         raised to 2·radius_ratio)"
    } else {
        ""
    }
}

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
        "diverged at step {step} (strain {strain:.6}): bubble {bubble} has {quantity} = {value:e}{}",
        divergence_hint(.quantity)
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
    /// The numerics version this binary runs ([`durian_contract::NUMERICS_VERSION`]).
    #[serde(default)]
    pub numerics_version: u32,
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
    pub adaptive: Option<control::AdaptiveStats>,
    /// Factorizations of the coupled implicit system (`adaptive_implicit` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub implicit_factorizations: Option<u64>,
    /// The energy balance of the run; `null` after a resume from a checkpoint that predates it.
    #[serde(default)]
    pub energy: Option<durian_contract::energy::EnergyRecord>,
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
    /// Samples taken since the last drain ([`Simulation::drain_rows`]; all of them in a
    /// checkpoint of a run that never drains).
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
    /// [`Simulation::order`]: the start file's numbering (empty, or absent in a checkpoint of
    /// an earlier version: the same numbering).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub order: Vec<u32>,
    /// The energy-balance accumulators (absent in a checkpoint of an earlier version: the
    /// resumed job then reports no energy record rather than one missing its first steps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<energy::EnergyState>,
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
    /// The integrator, with its controller and scratch.
    integration: Integration,
    /// Bubble k is the start file's bubble `order[k]` (empty: the same numbering).
    order: Vec<u32>,
    /// Energy-balance accumulators (`None` after resuming a checkpoint without them).
    energy: Option<energy::EnergyState>,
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
        for k in 0..max_steps {
            if self.is_finished() {
                break;
            }
            // The last step keeps its contacts, so `contacts()` and `measure()` afterwards
            // read what they would after `step()`.
            self.step_keeping(k + 1 == max_steps)?;
        }
        Ok(())
    }

    /// Runs to the end.
    pub fn run(&mut self) -> Result<(), SimError> {
        self.advance(u64::MAX)
    }

    /// Time at the start of the current step.
    pub fn time(&self) -> f64 {
        match self.integration.control() {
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
        if let Some(a) = self.integration.control() {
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

    /// Samples taken so far, or since the last [`Simulation::drain_rows`] of a job that streams
    /// them to disk.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The resolved scene.
    pub fn scene(&self) -> &ResolvedScene {
        &self.scene
    }

    /// Where each bubble came from: bubble k of this job (of [`Simulation::x`],
    /// [`Simulation::contacts`], …) is bubble `order()[k]` of the start file; empty when the
    /// numbering is the file's own (below 5000 bubbles) or the start was random. What the job
    /// writes ([`Simulation::configuration`], snapshots) is in the file's numbering.
    pub fn order(&self) -> &[u32] {
        &self.order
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
}
