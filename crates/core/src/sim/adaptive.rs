//! The adaptive implicit integrator (`integrator = "adaptive_implicit"`): backward Euler on the
//! contact set of the end of the step, with the step length chosen by a local error estimate.
//! The step length comes from the controller both error-controlled integrators share
//! ([`super::control`]); this file is the trial step.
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

use super::control::{Integration, Outcome, Root, Rule};
use super::{solve_velocity_system, SimError, Simulation};
use crate::contacts::{find_contacts, pair_contacts, Contacts};
use crate::geometry::LeesEdwardsBox;
use crate::scene::{Dissipation, SolverKind};
use crate::solver::{System, VelocitySolver};
use std::time::Instant;

/// Most solves of one attempt while the end-point contact set settles.
pub const ACTIVE_SET_ITERATIONS: u32 = 2;

/// The controller of backward Euler: a first-order method, so the factor is a square root; a
/// rebuild of the list re-detects the start contacts, which seed the first active set.
const RULE: Rule = Rule {
    what: "adaptive step (b/k)",
    safety: 0.9,
    root: Root::Square,
    accept_shrink: 0.2,
    contacts_after_rebuild: true,
};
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

impl Simulation {
    /// The implicit step's scratch, made at its first use.
    fn take_work(&mut self) -> Box<Work> {
        let n = self.x.len();
        match &mut self.integration {
            Integration::Implicit(_, w) => w.take().unwrap_or_else(|| Box::new(Work::new(n))),
            _ => unreachable!("only adaptive_implicit takes the implicit scratch"),
        }
    }

    /// Gives the scratch back after an attempt.
    fn put_work(&mut self, w: Box<Work>) {
        if let Integration::Implicit(_, slot) = &mut self.integration {
            *slot = Some(w);
        }
    }

    /// One accepted step of the adaptive integrator (with as many rejected attempts as needed).
    pub(super) fn step_adaptive(&mut self) -> Result<(), SimError> {
        self.controlled_step(RULE, |_, _| {}, |sim, h, tol| Ok((sim.attempt(h, tol)?, h)))
    }

    /// One trial step of length `h` from the current state; on acceptance the state moves to
    /// its end point.
    fn attempt(&mut self, h: f64, tol: f64) -> Result<Outcome, SimError> {
        let ta = Instant::now();
        let n = self.x.len();
        let s = &self.scene.scene;
        let (k, b, gd) = (s.k, s.b, s.shear_rate);
        let dissipation = s.dissipation;
        let drag = s.drag_law();
        let step = self.step;
        let mut w = self.take_work();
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
                self.put_work(w);
                return Err(SimError::Solve { step, source });
            }
            let (ux, uy) = w.ustar.split_at(n);
            if self.verlet.would_need_rebuild(ux, uy, h, gd * h) {
                self.put_work(w);
                self.timings.solve += solve_time;
                self.timings.contacts += contact_time;
                return Ok(Outcome::Reach);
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
                self.control().stats.active_iterations += 1;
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
                    self.put_work(w);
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
            self.put_work(w);
            return Err(SimError::Solve { step, source });
        }
        // Root mean square over bubbles: one bubble's contact event among a thousand is a
        // thousandth of the configuration's error, not all of it.
        let err = (w.efilt.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        if err.is_nan() || err > tol {
            self.put_work(w);
            return Ok(Outcome::Reject(err));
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
        self.put_work(w);
        if !settled {
            self.control().stats.unsettled += 1;
        }
        self.energy_step_taken(h);
        Ok(Outcome::Accept(err))
    }
}
