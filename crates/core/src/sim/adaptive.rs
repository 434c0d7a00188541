//! The adaptive implicit integrator (`integrator = "adaptive_implicit"`): backward Euler on the
//! contact set of the end of the step, with the step length chosen by a local error estimate.
//! It also owns the controller state both adaptive integrators share ([`AdaptiveState`]).
//!
//! What it costs (N ≈ 1000, φ = 0.87, γ̇ = 10⁻⁵): about 10× fewer steps than forward Euler at
//! Δt = 1 for the same tolerance as `rkc`, but each step factorizes the coupled 2N × 2N system
//! one to three times (≈ 1.4 ms each) and solves the explicit system once, ≈ 3.8 ms per step
//! against 0.12 ms for forward Euler, so it is slower overall. Conjugate gradients on the coupled
//! system preconditioned by the drag factor needed ≈ 15 iterations per solve and did not pay
//! either; `rkc` is the integrator to use for long steps.
//!
//! One step from rₙ with trial length h:
//! 1. **Implicit solve.** The force balance at the end point, linearized about rₙ:
//!    (A + h·Kₙ)·u* = Fᵉ + (shear terms), with A the drag matrix and Kₙ the normal contact
//!    stiffness of the *active set* of pairs. The active set starts as the contacts at rₙ; the
//!    end point rₙ + h·(u* + affine) is searched for contacts and, where the set differs, the
//!    solve is repeated on the new set (a pair that closes during the step acts over all of it,
//!    with the linear extension kδ of its force from the gap δ < 0 it had at rₙ). That is what
//!    makes long steps through quasi-static loading possible: a contact that forms mid-step
//!    ends the step at its quasi-static overlap instead of overshooting by γ̇·h.
//! 2. **Error estimate.** The velocities at the end point, v(rₙ₊₁), come from the ordinary
//!    force balance (the explicit solver, its factor kept by rank-one updates). Backward Euler's
//!    local error is −h²/2·v̇, so the estimate is h/2·(v(rₙ₊₁) − v(rₙ)), filtered through the
//!    step's matrix and taken as a root mean square over bubbles: a position error in r_s,
//!    compared with `dt_tol` times the RMS overlap. Above it the step is rejected.
//! 3. **Controller.** The next length is h·clamp(0.9·√(tol/err), 0.2, 2), at most `dt_max`,
//!    clipped so that every sample and measurement falls on its strain grid exactly.
//!
//! The end-point velocities are the true overdamped velocities of the accepted configuration,
//! so samples measure exactly what a forward Euler run measures there. The controller's state
//! (time, next length, statistics) is part of the checkpoint; the workspace is rebuilt on the
//! same [`EPOCH`](super::EPOCH) schedule as forward Euler's, so a resumed job is bit-identical.

use super::{solve_velocity_system, SimError, Simulation};
use crate::contacts::{find_contacts, pair_contacts, Contacts};
use crate::geometry::LeesEdwardsBox;
use crate::measure::Column;
use crate::scene::{Dissipation, SolverKind};
use crate::solver::{System, VelocitySolver};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Most solves of one attempt while the end-point contact set settles.
pub const ACTIVE_SET_ITERATIONS: u32 = 2;
/// Shortest step before the integrator gives up (b/k): far below any physical time scale.
pub const DT_FLOOR: f64 = 1e-9;
/// Bounds of the step-length factor after an accepted step.
const GROW_MAX: f64 = 2.0;
const SHRINK_MAX: f64 = 0.2;
/// Bins per decade of the Δt histogram and its lowest edge (b/k).
const HIST_PER_DECADE: f64 = 4.0;
const HIST_LOW: f64 = 1e-4;
/// Bins of the Δt histogram (1e-4 … 1e9).
pub const HIST_BINS: usize = 52;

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
    /// Accepted steps whose contact set had not settled after [`ACTIVE_SET_ITERATIONS`].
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

    pub(super) fn record(&mut self, h: f64, rejected: u64) {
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

/// Scratch of the adaptive step, sized once (rebuilt on resume).
pub(super) struct Work {
    /// Solver of the coupled implicit system (refactorized for every solve).
    imp: VelocitySolver,
    xt: Vec<f64>,
    yt: Vec<f64>,
    ustar: Vec<f64>,
    uend: Vec<f64>,
    lin: Contacts,
    flx: Vec<f64>,
    fly: Vec<f64>,
    pairs: Vec<u32>,
    trial: Contacts,
    ftx: Vec<f64>,
    fty: Vec<f64>,
    rhs: Vec<f64>,
    stiff_w: Vec<f64>,
    stiff_e: Vec<f64>,
    eraw: Vec<f64>,
    efilt: Vec<f64>,
}

impl Work {
    pub(super) fn new(n: usize) -> Self {
        Work {
            imp: VelocitySolver::new(SolverKind::Direct, 1e-10, true),
            xt: vec![0.0; n],
            yt: vec![0.0; n],
            ustar: vec![0.0; 2 * n],
            uend: vec![0.0; 2 * n],
            lin: Contacts::default(),
            flx: vec![0.0; n],
            fly: vec![0.0; n],
            pairs: Vec::new(),
            trial: Contacts::default(),
            ftx: vec![0.0; n],
            fty: vec![0.0; n],
            rhs: vec![0.0; 2 * n],
            stiff_w: Vec::new(),
            stiff_e: Vec::new(),
            eraw: vec![0.0; 2 * n],
            efilt: vec![0.0; 2 * n],
        }
    }

    /// Forgets the implicit factor (on the checkpoint schedule).
    pub(super) fn reset(&mut self) {
        self.imp.reset();
    }

    /// Factorizations of the implicit system so far.
    pub(super) fn factorizations(&self) -> u64 {
        self.imp.stats.factorizations
    }
}

/// How one attempt ended.
enum Attempt {
    /// Within tolerance: the error estimate, and whether the contact set settled.
    Accept(f64, bool),
    /// Above tolerance.
    Reject(f64),
    /// The end point lies beyond what the Verlet list guarantees.
    Reach,
}

impl Simulation {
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

    /// What every adaptive step does first, at the state it starts from: the workspace on the
    /// [`EPOCH`](super::EPOCH) schedule, contacts and (at step 0) velocities, divergence checks, the sample and
    /// measurements due there. Returns the time reached, or `None` once the end was sampled.
    pub(super) fn adaptive_prologue(&mut self) -> Result<Option<f64>, SimError> {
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
        let st = self.adaptive.as_mut().expect("adaptive state");
        if st.t >= end * (1.0 - 1e-12) {
            st.finished = true;
            return Ok(None);
        }
        Ok(Some(st.t))
    }

    /// One accepted step of the adaptive integrator (with as many rejected attempts as needed).
    pub(super) fn step_adaptive(&mut self) -> Result<(), SimError> {
        let wall = Instant::now();
        let n = self.x.len();
        let skin = self.scene.scene.skin;
        if self.work.is_none() {
            self.work = Some(Box::new(Work::new(n)));
        }
        let Some(t) = self.adaptive_prologue()? else {
            self.wall_seconds += wall.elapsed().as_secs_f64();
            return Ok(());
        };
        let end = self.scene.end_time();
        let s = &self.scene.scene;
        let tol = s
            .dt_tol
            .unwrap_or(crate::scene::Scene::default_dt_tol(s.integrator))
            * super::rkc::overlap_scale(&self.contacts, s.shear_rate * s.b / s.k);
        let dt_max = s.adaptive_dt_max();
        let target = self.next_grid_time().min(end);
        let mut h = self
            .adaptive
            .as_ref()
            .expect("adaptive state")
            .h
            .min(dt_max);
        let mut rejected = 0u64;
        loop {
            let clipped = t + h >= target * (1.0 - 1e-12);
            let h_try = if clipped { target - t } else { h };
            if h_try.is_nan() || h_try < DT_FLOOR {
                return Err(self.diverged(0, "adaptive step (b/k)", h_try));
            }
            match self.attempt(h_try, tol)? {
                Attempt::Accept(err, settled) => {
                    let fac = if err > 0.0 {
                        (0.9 * (tol / err).sqrt()).clamp(SHRINK_MAX, GROW_MAX)
                    } else {
                        GROW_MAX
                    };
                    let next = (h_try * fac).min(dt_max);
                    let st = self.adaptive.as_mut().expect("adaptive state");
                    // A step cut short to land on a grid point says nothing against the
                    // longer step the controller had proposed.
                    st.h = if clipped {
                        next.max(st.h.min(dt_max))
                    } else {
                        next
                    };
                    st.t = if clipped { target } else { t + h_try };
                    if !settled {
                        st.stats.unsettled += 1;
                    }
                    st.record(h_try, rejected);
                    self.energy_step_taken(h_try);
                    break;
                }
                Attempt::Reject(err) => {
                    rejected += 1;
                    let st = self.adaptive.as_mut().expect("adaptive state");
                    st.stats.rejected += 1;
                    let fac = if err.is_finite() {
                        (0.9 * (tol / err).sqrt()).clamp(0.1, 0.5)
                    } else {
                        0.1
                    };
                    h = h_try * fac;
                }
                Attempt::Reach => {
                    rejected += 1;
                    self.adaptive
                        .as_mut()
                        .expect("adaptive state")
                        .stats
                        .rejected_reach += 1;
                    if self.verlet.is_fresh() {
                        h = h_try * 0.5;
                    } else {
                        let tr = Instant::now();
                        self.verlet
                            .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
                        self.timings.rebuilds += 1;
                        self.detect_contacts();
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

    /// One trial step of length `h` from the current state; on acceptance the state moves to
    /// its end point.
    fn attempt(&mut self, h: f64, tol: f64) -> Result<Attempt, SimError> {
        let ta = Instant::now();
        let n = self.x.len();
        let s = &self.scene.scene;
        let (k, b, gd) = (s.k, s.b, s.shear_rate);
        let dissipation = s.dissipation;
        let drag = s.drag_law();
        let step = self.step;
        let mut w = self.work.take().expect("adaptive workspace");
        let mut bxt: LeesEdwardsBox = self.bx;
        if gd != 0.0 {
            bxt.shear(gd * h);
        }
        w.pairs.clear();
        w.pairs.extend_from_slice(&self.contacts.pair);
        let mut settled = false;
        let mut solve_time = 0.0;
        let mut contact_time = 0.0;
        for it in 0..ACTIVE_SET_ITERATIONS {
            let tc = Instant::now();
            pair_contacts(
                &self.bx,
                &self.x,
                &self.y,
                &self.r,
                k,
                drag,
                &self.verlet,
                &w.pairs,
                &mut w.lin,
                &mut w.flx,
                &mut w.fly,
            );
            let ts = Instant::now();
            w.ustar.copy_from_slice(&self.u);
            let solved = solve_velocity_system(
                &mut w.imp,
                &self.verlet,
                &self.diag,
                &w.lin,
                (&w.flx, &w.fly),
                gd,
                Some(h * k),
                (&mut w.rhs, &mut w.stiff_w),
                &mut w.ustar,
            );
            let te = Instant::now();
            solve_time += (te - ts).as_secs_f64();
            contact_time += (ts - tc).as_secs_f64();
            if let Err(source) = solved {
                self.work = Some(w);
                return Err(SimError::Solve { step, source });
            }
            let (ux, uy) = w.ustar.split_at(n);
            if self.verlet.would_need_rebuild(ux, uy, h, gd * h) {
                self.work = Some(w);
                self.timings.solve += solve_time;
                self.timings.contacts += contact_time;
                return Ok(Attempt::Reach);
            }
            for i in 0..n {
                let x0 = self.x[i];
                w.xt[i] = x0 + ux[i] * h;
                w.yt[i] = self.y[i] + (uy[i] + gd * x0) * h;
                let (xi, yi) = (&mut w.xt[i], &mut w.yt[i]);
                bxt.wrap_position(xi, yi);
            }
            let tf = Instant::now();
            find_contacts(
                &bxt,
                &w.xt,
                &w.yt,
                &self.r,
                k,
                drag,
                &self.verlet,
                &mut w.trial,
                &mut w.ftx,
                &mut w.fty,
            );
            contact_time += tf.elapsed().as_secs_f64();
            if w.trial.pair == w.pairs {
                settled = true;
                break;
            }
            if it + 1 < ACTIVE_SET_ITERATIONS {
                let st = self.adaptive.as_mut().expect("adaptive state");
                st.stats.active_iterations += 1;
                w.pairs.clear();
                w.pairs.extend_from_slice(&w.trial.pair);
            }
        }
        // The true velocities at the end point: the force balance there.
        let ts = Instant::now();
        let info = if dissipation == Dissipation::MeanField {
            for i in 0..n {
                w.uend[i] = w.ftx[i] / b;
                w.uend[n + i] = w.fty[i] / b;
            }
            Default::default()
        } else {
            w.uend.copy_from_slice(&self.u);
            match solve_velocity_system(
                &mut self.solver,
                &self.verlet,
                &self.diag,
                &w.trial,
                (&w.ftx, &w.fty),
                gd,
                None,
                (&mut w.rhs, &mut w.stiff_e),
                &mut w.uend,
            ) {
                Ok(info) => info,
                Err(source) => {
                    self.work = Some(w);
                    return Err(SimError::Solve { step, source });
                }
            }
        };
        solve_time += ts.elapsed().as_secs_f64();
        self.timings.solve += solve_time;
        self.timings.contacts += contact_time;
        // Backward Euler's local error, h/2·(v(rₙ₊₁) − v(rₙ)) with v = u + (0, γ̇x), filtered
        // through the step's own matrix, (I − hJ)⁻¹ = W⁻¹A: a change of velocity in a stiff
        // mode (a pair that closes and stops approaching) has relaxed by the end of a long step
        // and leaves no error there, while one in a soft mode (sliding, rearranging) does.
        for i in 0..n {
            w.eraw[i] = 0.5 * h * (w.uend[i] - self.u[i]);
            w.eraw[n + i] = 0.5 * h * (w.uend[n + i] - self.u[n + i] + gd * h * w.ustar[i]);
        }
        let drag_only = System {
            diag: &self.diag,
            contacts: &w.lin,
            stiff: &[],
        };
        drag_only.apply(&w.eraw, &mut w.rhs);
        let wsys = System {
            diag: &self.diag,
            contacts: &w.lin,
            stiff: &w.stiff_w,
        };
        w.efilt.copy_from_slice(&w.rhs);
        if let Err(source) = w
            .imp
            .solve_with_factor_of(&self.verlet, &wsys, &mut w.efilt)
        {
            self.work = Some(w);
            return Err(SimError::Solve { step, source });
        }
        // Root mean square over bubbles: one bubble's contact event among a thousand is a
        // thousandth of the configuration's error, not all of it.
        let err = (w.efilt.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        if err.is_nan() || err > tol {
            self.work = Some(w);
            return Ok(Attempt::Reject(err));
        }
        // Accept: the end point becomes the state.
        std::mem::swap(&mut self.x, &mut w.xt);
        std::mem::swap(&mut self.y, &mut w.yt);
        std::mem::swap(&mut self.u, &mut w.uend);
        self.bx = bxt;
        let (ux, uy) = w.ustar.split_at(n);
        self.verlet.record_motion(ux, uy, h, gd * h);
        self.last_solve = info;
        self.timings.integrate += ta.elapsed().as_secs_f64() - solve_time - contact_time;
        self.work = Some(w);
        Ok(Attempt::Accept(err, settled))
    }
}
