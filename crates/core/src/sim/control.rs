//! The integrators behind one interface: [`Integration`] is the scene's integrator with what it
//! carries from step to step, and [`Simulation::controlled_step`] is the step-length controller
//! both error-controlled integrators (`adaptive_implicit`, `rkc`) share: the prologue at the
//! start state, the accept/reject loop, the landing on measurement grids, the retries after an
//! attempt outran the Verlet list, and the statistics. Each integrator supplies its trial step
//! as a function and its constants as a [`Rule`]; the loops were once two copies, and drifted.
//!
//! The controller's state ([`AdaptiveState`]) is part of the checkpoint; the scratch of each
//! integrator is workspace, rebuilt on resume.

use super::{adaptive, rkc, SimError, Simulation};
use crate::measure::Column;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Shortest step before an integrator gives up (b/k): far below any physical time scale.
pub const DT_FLOOR: f64 = 1e-9;
/// Bound on the growth of the step after an accepted step.
const GROW_MAX: f64 = 2.0;
/// Bounds of the step-length factor after a rejected step (and the factor for a non-finite
/// error, the lower bound).
const REJECT_SHRINK: (f64, f64) = (0.1, 0.5);
/// Bins per decade of the Δt histogram and its lowest edge (b/k).
const HIST_PER_DECADE: f64 = 4.0;
const HIST_LOW: f64 = 1e-4;
/// Bins of the Δt histogram (1e-4 … 1e9).
pub const HIST_BINS: usize = 52;

/// The scene's integrator and what it carries from step to step.
pub(super) enum Integration {
    /// Forward Euler or the linearly implicit step: a fixed Δt, nothing carried.
    Fixed,
    /// `adaptive_implicit`: the controller and the implicit step's scratch (made at first use).
    Implicit(AdaptiveState, Option<Box<adaptive::Work>>),
    /// `rkc`: the controller and the stages' scratch (made at first use).
    Rkc(AdaptiveState, Option<Box<rkc::Work>>),
}

impl Integration {
    /// The controller's state, for the error-controlled integrators.
    pub(super) fn control(&self) -> Option<&AdaptiveState> {
        match self {
            Integration::Fixed => None,
            Integration::Implicit(a, _) | Integration::Rkc(a, _) => Some(a),
        }
    }

    /// [`Self::control`], mutable.
    pub(super) fn control_mut(&mut self) -> Option<&mut AdaptiveState> {
        match self {
            Integration::Fixed => None,
            Integration::Implicit(a, _) | Integration::Rkc(a, _) => Some(a),
        }
    }
}

/// How one trial step ended.
pub(super) enum Outcome {
    /// Within tolerance, with this error estimate; the state moved to the end point.
    Accept(f64),
    /// Above tolerance (the estimate; infinite when it was not finite).
    Reject(f64),
    /// The end point lies beyond what the Verlet list guarantees.
    Reach,
}

/// The root the step factor takes of tol/err: the local error of a method of order p falls
/// like h^(p+1).
#[derive(Clone, Copy, Debug)]
pub(super) enum Root {
    /// First-order method (backward Euler).
    Square,
    /// Second-order method (RKC).
    Cube,
}

impl Root {
    fn of(self, x: f64) -> f64 {
        // sqrt and cbrt, not powf: they round correctly, so the factor has the same bits
        // on every platform.
        match self {
            Root::Square => x.sqrt(),
            Root::Cube => x.cbrt(),
        }
    }
}

/// One integrator's controller constants.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rule {
    /// What the divergence message names when the step falls below [`DT_FLOOR`].
    pub what: &'static str,
    /// Safety factor on the optimal step.
    pub safety: f64,
    /// The method's order, as a root.
    pub root: Root,
    /// Smallest factor after an accepted step.
    pub accept_shrink: f64,
    /// Whether a Verlet rebuild after a reach rejection re-detects the start point's contacts:
    /// the implicit step takes its first active set from them, while every RKC stage detects
    /// its own (and the start contacts it keeps for the energy record are copied before).
    pub contacts_after_rebuild: bool,
}

/// Counts of the adaptive integrator, for the run summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Steps rejected because the error estimate exceeded `dt_tol`.
    pub rejected: u64,
    /// Attempts cut short because the step would have outrun the Verlet skin.
    pub rejected_reach: u64,
    /// Extra implicit solves spent settling the end-point contact set.
    pub active_iterations: u64,
    /// Accepted steps whose contact set had not settled after
    /// [`adaptive::ACTIVE_SET_ITERATIONS`].
    pub unsettled: u64,
    /// Force-balance solves spent in stages (rkc), rejected attempts included.
    #[serde(default)]
    pub stages: u64,
    /// Shortest accepted step (b/k; 0 before the first).
    pub dt_min: f64,
    /// Longest accepted step (b/k).
    pub dt_max: f64,
    /// Accepted steps per Δt bin: 4 bins per decade from 10⁻⁴ (bin k holds
    /// [10^(k/4 − 4), 10^((k+1)/4 − 4))).
    pub dt_hist: Vec<u64>,
}

/// What the controller carries between steps (part of the checkpoint).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveState {
    /// Time reached (b/k).
    pub t: f64,
    /// Length of the next trial step (b/k).
    pub h: f64,
    /// Whether the end was reached and its sample taken.
    pub finished: bool,
    /// Statistics so far.
    pub stats: AdaptiveStats,
    /// Steps of the current sample interval: count, rejected, Σh, min h, max h.
    interval: [f64; 5],
    /// One row per closed sample interval (see [`STEP_COLUMNS`]).
    pub rows: Vec<[f64; 6]>,
    /// The solve of the current configuration (what its sample reports), kept because the
    /// next step samples a configuration solved by the previous one.
    #[serde(default)]
    pub last_iterations: u32,
    /// Its relative force-balance residual.
    #[serde(default)]
    pub last_residual: f64,
}

/// Columns of `steps.parquet`: the step lengths of an adaptive run, one row per sample interval.
pub const STEP_COLUMNS: &[Column] = &[
    Column {
        name: "strain",
        unit: "1",
        doc: "strain at the end of the interval (a sample point)",
    },
    Column {
        name: "steps",
        unit: "1",
        doc: "accepted steps in the interval",
    },
    Column {
        name: "rejected",
        unit: "1",
        doc: "rejected attempts in the interval",
    },
    Column {
        name: "dt_mean",
        unit: "b/k",
        doc: "mean accepted step",
    },
    Column {
        name: "dt_min",
        unit: "b/k",
        doc: "shortest accepted step",
    },
    Column {
        name: "dt_max",
        unit: "b/k",
        doc: "longest accepted step",
    },
];

impl AdaptiveState {
    /// The state at t = 0 with first trial step `h`.
    pub fn new(h: f64) -> Self {
        AdaptiveState {
            h,
            stats: AdaptiveStats {
                dt_min: 0.0,
                dt_hist: vec![0; HIST_BINS],
                ..AdaptiveStats::default()
            },
            ..AdaptiveState::default()
        }
    }

    fn record(&mut self, h: f64, rejected: u64) {
        let s = &mut self.stats;
        s.accepted += 1;
        // Minima start from the first value (JSON has no infinity for an empty minimum).
        s.dt_min = if s.accepted == 1 { h } else { s.dt_min.min(h) };
        s.dt_max = s.dt_max.max(h);
        let bin = ((h / HIST_LOW).log10() * HIST_PER_DECADE).floor();
        let bin = (bin.max(0.0) as usize).min(HIST_BINS - 1);
        s.dt_hist[bin] += 1;
        let iv = &mut self.interval;
        iv[0] += 1.0;
        iv[1] += rejected as f64;
        iv[2] += h;
        iv[3] = if iv[0] == 1.0 { h } else { iv[3].min(h) };
        iv[4] = iv[4].max(h);
    }

    /// Closes the current sample interval at `strain` (called when a sample is taken).
    pub(super) fn close_interval(&mut self, strain: f64) {
        let iv = self.interval;
        if iv[0] > 0.0 {
            self.rows
                .push([strain, iv[0], iv[1], iv[2] / iv[0], iv[3], iv[4]]);
        }
        self.interval = [0.0; 5];
    }
}

impl Simulation {
    /// The controller's state; only the error-controlled integrators call it.
    pub(super) fn control(&mut self) -> &mut AdaptiveState {
        self.integration
            .control_mut()
            .expect("only an error-controlled integrator asks for its controller")
    }

    /// One accepted step of an error-controlled integrator, with as many rejected attempts as
    /// needed. `prepare` runs once at the start state, given the first trial length (already
    /// clipped to the next grid point); `attempt(sim, h, tol)` tries a step of length h (it
    /// may shorten it, and returns the length it tried) and, on acceptance, moves the state to
    /// the end point and records what only the integrator knows (its energy, its counts).
    pub(super) fn controlled_step(
        &mut self,
        rule: Rule,
        prepare: impl FnOnce(&mut Self, f64),
        mut attempt: impl FnMut(&mut Self, f64, f64) -> Result<(Outcome, f64), SimError>,
    ) -> Result<(), SimError> {
        let wall = Instant::now();
        let Some(t) = self.adaptive_prologue()? else {
            self.wall_seconds += wall.elapsed().as_secs_f64();
            return Ok(());
        };
        let end = self.scene.end_time();
        let s = &self.scene.scene;
        let relative = s
            .dt_tol
            .expect("resolve makes dt_tol explicit for an error-controlled integrator");
        let tol = relative * rkc::overlap_scale(&self.contacts, s.shear_rate * s.b / s.k);
        let dt_max = s.adaptive_dt_max();
        let skin = s.skin;
        let target = self.next_grid_time().min(end);
        let mut h = self.control().h.min(dt_max);
        prepare(self, h.min(target - t));
        let mut rejected = 0u64;
        loop {
            let clipped = t + h >= target * (1.0 - 1e-12);
            let h_try = if clipped { target - t } else { h };
            if h_try.is_nan() || h_try < DT_FLOOR {
                return Err(self.diverged(0, rule.what, h_try));
            }
            let (outcome, h_try) = attempt(self, h_try, tol)?;
            // An attempt shortened below the grid point no longer lands on it.
            let clipped = clipped && h_try == target - t;
            match outcome {
                Outcome::Accept(err) => {
                    let fac = if err > 0.0 {
                        (rule.safety * rule.root.of(tol / err)).clamp(rule.accept_shrink, GROW_MAX)
                    } else {
                        GROW_MAX
                    };
                    let next = (h_try * fac).min(dt_max);
                    let st = self.control();
                    // A step cut short to land on a grid point says nothing against the
                    // longer step the controller had proposed.
                    st.h = if clipped {
                        next.max(st.h.min(dt_max))
                    } else {
                        next
                    };
                    st.t = if clipped { target } else { t + h_try };
                    st.record(h_try, rejected);
                    break;
                }
                Outcome::Reject(err) => {
                    rejected += 1;
                    self.control().stats.rejected += 1;
                    let fac = if err.is_finite() {
                        (rule.safety * rule.root.of(tol / err))
                            .clamp(REJECT_SHRINK.0, REJECT_SHRINK.1)
                    } else {
                        REJECT_SHRINK.0
                    };
                    h = h_try * fac;
                }
                Outcome::Reach => {
                    rejected += 1;
                    self.control().stats.rejected_reach += 1;
                    if self.verlet.is_fresh() {
                        h = h_try * 0.5;
                    } else {
                        let tr = Instant::now();
                        self.verlet
                            .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
                        self.timings.rebuilds += 1;
                        if rule.contacts_after_rebuild {
                            self.detect_contacts();
                        }
                        self.timings.neighbours += tr.elapsed().as_secs_f64();
                        h = h_try;
                    }
                }
            }
        }
        self.step += 1;
        self.wall_seconds += wall.elapsed().as_secs_f64();
        Ok(())
    }

    /// Time of the next point on any strain (or time) grid of a measurement after `t`.
    pub(super) fn next_grid_time(&self) -> f64 {
        let s = &self.scene.scene;
        let gd = s.shear_rate;
        if gd == 0.0 {
            return self.next_sample as f64 * s.sample_time;
        }
        let mut t = self.next_sample as f64 * s.sample_strain / gd;
        let obs = &self.observers;
        for (every, next) in [
            (s.corr_every, obs.next_corr),
            (s.dv_every, obs.next_dv),
            (s.snapshot_every, obs.next_snapshot),
        ] {
            if let Some(e) = every {
                t = t.min(next as f64 * e / gd);
            }
        }
        t
    }

    /// What every controlled step does first, at the state it starts from: the workspace on the
    /// [`EPOCH`](super::EPOCH) schedule, contacts and (at step 0) velocities, divergence checks, the sample and
    /// measurements due there. Returns the time reached, or `None` once the end was sampled.
    fn adaptive_prologue(&mut self) -> Result<Option<f64>, SimError> {
        let t0 = Instant::now();
        self.refresh_workspace();
        let t1 = Instant::now();
        self.detect_contacts();
        if self.step == 0 {
            self.last_solve = self.solve_velocities()?;
        }
        let t2 = Instant::now();
        self.check_finite()?;
        // The step's start state: its contacts and the velocities solved there (by the
        // previous accepted step, or just above at step 0). The length comes on acceptance.
        self.account_energy(None);
        self.maybe_sample();
        self.maybe_observe();
        let t3 = Instant::now();
        self.timings.neighbours += (t1 - t0).as_secs_f64();
        self.timings.contacts += (t2 - t1).as_secs_f64();
        self.timings.measure += (t3 - t2).as_secs_f64();
        let end = self.scene.end_time();
        let st = self.control();
        if st.t >= end * (1.0 - 1e-12) {
            st.finished = true;
            return Ok(None);
        }
        Ok(Some(st.t))
    }
}
