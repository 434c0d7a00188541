//! The stabilized explicit integrator (`integrator = "rkc"`): the second-order
//! Runge–Kutta–Chebyshev method of Sommeijer, Shampine and Verwer (1997) with its embedded error
//! estimate and a step length that follows `dt_tol`.
//!
//! Why it fits this model: the overdamped dynamics ṙ = A⁻¹F(r) has the Jacobian −A⁻¹K, similar
//! to a symmetric matrix, so its spectrum is real; and since every contact adds at most k·nnᵀ ≤ k·I
//! to K and at least b·I to A, its spectral radius is bounded by the model itself (forward
//! Euler's stability bound Δt_E, here `euler_dt_bound`, gives ρ = 2/Δt_E). A Chebyshev method
//! with s stages is stable for h·ρ ≤ 0.653·s², so a step of length h costs about
//! √(1.54·h·ρ) force-balance solves instead of h·ρ/2: long steps are cheap where the dynamics is
//! slow, and each stage is exactly forward Euler's velocity evaluation (contacts at the stage
//! point, drag matrix factor kept by rank-one updates). No coupled 2N×2N system is ever solved.
//!
//! One step from (tₙ, rₙ) with velocity F₀ = v(rₙ) known:
//! Y₀ = rₙ, Y₁ = Y₀ + μ̃₁hF₀,
//! Yⱼ = (1 − μⱼ − νⱼ)Y₀ + μⱼYⱼ₋₁ + νⱼYⱼ₋₂ + μ̃ⱼh·F(tₙ + cⱼ₋₁h, Yⱼ₋₁) + γ̃ⱼh·F₀, rₙ₊₁ = Yₛ;
//! written here for the displacements Dⱼ = Yⱼ − rₙ (unwrapped, so the affine velocity γ̇x stays
//! continuous across the Lees–Edwards boundary). The error estimate
//! (12(rₙ − rₙ₊₁) + 6h(F₀ + F(rₙ₊₁)))/15 needs F(rₙ₊₁), which is the next step's F₀.

use super::control::{Integration, Outcome, Root, Rule};
use super::{solve_velocity_system, SimError, Simulation};
use crate::contacts::find_contacts;
use crate::scene::Dissipation;
use std::time::Instant;

/// Damping of the Chebyshev polynomial (ε = 2/13, the RKC code's choice).
const DAMPING: f64 = 2.0 / 13.0;
/// Most stages of one step (the stability interval then reaches 0.653·s² ≈ 6500/ρ).
pub const MAX_STAGES: usize = 100;

/// Coefficients of stage j (1 ≤ j ≤ s): μⱼ, νⱼ, μ̃ⱼ, γ̃ⱼ and the stage's time fraction cⱼ.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stage {
    /// Weight of Yⱼ₋₁.
    pub mu: f64,
    /// Weight of Yⱼ₋₂.
    pub nu: f64,
    /// Weight of h·F(Yⱼ₋₁).
    pub mu_t: f64,
    /// Weight of h·F₀.
    pub gamma_t: f64,
    /// Time of Yⱼ as a fraction of the step.
    pub c: f64,
}

/// The stages of the s-stage second-order RKC method (index 0 is unused), and its stability
/// bound β(s) on h·ρ.
pub fn coefficients(s: usize, out: &mut Vec<Stage>) -> f64 {
    assert!(s >= 2);
    let w0 = 1.0 + DAMPING / (s * s) as f64;
    // Chebyshev polynomials and their first two derivatives at w0.
    let mut t = vec![0.0; s + 1];
    let mut t1 = vec![0.0; s + 1];
    let mut t2 = vec![0.0; s + 1];
    t[0] = 1.0;
    t[1] = w0;
    t1[1] = 1.0;
    for j in 2..=s {
        t[j] = 2.0 * w0 * t[j - 1] - t[j - 2];
        t1[j] = 2.0 * t[j - 1] + 2.0 * w0 * t1[j - 1] - t1[j - 2];
        t2[j] = 4.0 * t1[j - 1] + 2.0 * w0 * t2[j - 1] - t2[j - 2];
    }
    let w1 = t1[s] / t2[s];
    let mut b = vec![0.0; s + 1];
    for j in 2..=s {
        b[j] = t2[j] / (t1[j] * t1[j]);
    }
    b[0] = b[2];
    b[1] = b[2];
    let a = |j: usize| 1.0 - b[j] * t[j];
    out.clear();
    out.resize(s + 1, Stage::default());
    let c2 = w1 * t2[2] / t1[2];
    out[1] = Stage {
        mu: 0.0,
        nu: 0.0,
        mu_t: b[1] * w1,
        gamma_t: 0.0,
        c: c2 / t1[2],
    };
    for j in 2..=s {
        let mu_t = 2.0 * w1 * b[j] / b[j - 1];
        out[j] = Stage {
            mu: 2.0 * w0 * b[j] / b[j - 1],
            nu: -b[j] / b[j - 2],
            mu_t,
            gamma_t: -a(j - 1) * mu_t,
            c: if j == s { 1.0 } else { w1 * t2[j] / t1[j] },
        };
    }
    // The stability interval: (w0 + 1)·T_s''(w0)/T_s'(w0).
    (w0 + 1.0) * t2[s] / t1[s]
}

/// Stages needed for a step h·ρ: the fewest whose stability interval covers it (at least 2).
pub fn stages_for(h_rho: f64) -> usize {
    let s = 1.0 + (1.0 + 1.54 * h_rho).sqrt();
    (s.floor() as usize).clamp(2, MAX_STAGES)
}

/// Scratch of the RKC step, sized once (rebuilt on resume).
pub(super) struct Work {
    /// Coefficients of the s-stage method at index s, computed the first time s is used (the
    /// Chebyshev recurrences allocate; a step must not).
    coef: Vec<Vec<Stage>>,
    /// F₀ = v(rₙ) (full velocity, block layout).
    f0: Vec<f64>,
    /// Velocity at the previous stage.
    fj: Vec<f64>,
    /// Displacements of stages j − 1 and j − 2, and the new one.
    d1: Vec<f64>,
    d2: Vec<f64>,
    dn: Vec<f64>,
    xt: Vec<f64>,
    yt: Vec<f64>,
    ut: Vec<f64>,
    rhs: Vec<f64>,
    stiff: Vec<f64>,
    nax: Vec<f64>,
    nay: Vec<f64>,
    /// The step's start contacts (bubbles, bonds, distances, overlaps, drags; the other fields
    /// unused), kept for the energy record's chord dissipation: the stages overwrite the
    /// simulation's contacts. Empty without a record.
    start: crate::contacts::Contacts,
    /// The chord velocity of the accepted step (non-affine).
    ubar: Vec<f64>,
}

/// The non-affine part of a displacement (`dx`, `dy`) made over a strain `dgamma` from the
/// positions `x`: the affine part γ̇∫x dt lies between dγ·x and dγ·(x + dx), so the rest is
/// bounded by |dy − dγ·x| + |dγ·dx|, which is what the Verlet bookkeeping is given (in y).
fn nonaffine(dx: &[f64], dy: &[f64], x: &[f64], dgamma: f64, ox: &mut [f64], oy: &mut [f64]) {
    for i in 0..dx.len() {
        ox[i] = dx[i];
        let r = dy[i] - dgamma * x[i];
        oy[i] = r.signum() * (r.abs() + (dgamma * dx[i]).abs());
    }
}

impl Work {
    pub(super) fn new(n: usize) -> Self {
        Work {
            coef: vec![Vec::new(); MAX_STAGES + 1],
            f0: vec![0.0; 2 * n],
            fj: vec![0.0; 2 * n],
            d1: vec![0.0; 2 * n],
            d2: vec![0.0; 2 * n],
            dn: vec![0.0; 2 * n],
            xt: vec![0.0; n],
            yt: vec![0.0; n],
            ut: vec![0.0; 2 * n],
            rhs: vec![0.0; 2 * n],
            stiff: Vec::new(),
            nax: vec![0.0; n],
            nay: vec![0.0; n],
            start: crate::contacts::Contacts::default(),
            ubar: vec![0.0; 2 * n],
        }
    }
}

/// The controller of RKC: a second-order method, so the factor is a cube root; a rebuild of the
/// list leaves the contacts alone, since every stage detects its own.
const RULE: Rule = Rule {
    what: "rkc step (b/k)",
    safety: 0.8,
    root: Root::Cube,
    accept_shrink: 0.1,
    contacts_after_rebuild: false,
};

impl Simulation {
    /// One accepted RKC step (with as many rejected attempts as needed).
    pub(super) fn step_rkc(&mut self) -> Result<(), SimError> {
        let s = &self.scene.scene;
        // Forward Euler's bound Δt_E is a stability interval of 2/ρ. The linear bound of the
        // full model is ρ = k/b (Δt_E = 2), but contacts opening and closing made Euler unstable
        // from 1.3, and a 0.6× smaller ρ measured more rejected steps than it saved stages.
        let rho = 2.0 / (s.euler_dt_bound() * s.b / s.k);
        self.controlled_step(RULE, Self::rkc_prepare, |sim, h, tol| {
            let stages = stages_for(h * rho);
            // Beyond the most stages the stability interval covers, the step is too long.
            let h = if stages == MAX_STAGES {
                h.min(0.653 * (MAX_STAGES * MAX_STAGES) as f64 / rho)
            } else {
                h
            };
            Ok((sim.attempt_rkc(h, stages, tol)?, h))
        })
    }

    /// Before the first attempt of a step of about `h`: a list the step would outrun at
    /// today's velocities is rebuilt rather than after its stages were spent (the stage check
    /// stays the guarantee), and the start contacts are kept for the energy record.
    fn rkc_prepare(&mut self, h: f64) {
        let n = self.x.len();
        let (skin, gd) = (self.scene.scene.skin, self.scene.scene.shear_rate);
        let (ux, uy) = self.u.split_at(n);
        if !self.verlet.is_fresh() && self.verlet.would_need_rebuild(ux, uy, 1.5 * h, gd * h) {
            let tr = Instant::now();
            self.verlet
                .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            self.timings.rebuilds += 1;
            self.timings.neighbours += tr.elapsed().as_secs_f64();
        }
        if self.energy.is_some() {
            let mut w = self.take_rkc();
            // Field by field into the kept buffers (a derived clone_from allocates anew), and
            // only what the chord rule reads.
            let (st, c) = (&mut w.start, &self.contacts);
            for (dst, src) in [(&mut st.i, &c.i), (&mut st.j, &c.j)] {
                dst.clear();
                dst.extend_from_slice(src);
            }
            for (dst, src) in [
                (&mut st.rx, &c.rx),
                (&mut st.ry, &c.ry),
                (&mut st.d, &c.d),
                (&mut st.delta, &c.delta),
                (&mut st.b, &c.b),
            ] {
                dst.clear();
                dst.extend_from_slice(src);
            }
            self.put_rkc(w);
        }
    }

    /// The stages' scratch, made at its first use.
    fn take_rkc(&mut self) -> Box<Work> {
        let n = self.x.len();
        match &mut self.integration {
            Integration::Rkc(_, w) => w.take().unwrap_or_else(|| Box::new(Work::new(n))),
            _ => unreachable!("only rkc takes the stages' scratch"),
        }
    }

    /// Gives the scratch back after an attempt.
    fn put_rkc(&mut self, w: Box<Work>) {
        if let Integration::Rkc(_, slot) = &mut self.integration {
            *slot = Some(w);
        }
    }

    /// Velocity (full, block layout) at the positions rₙ + D (D from `which`) and time
    /// tₙ + `dt`, into `w.fj`, its non-affine part into `w.ut`, the wrapped positions into
    /// `w.xt`, `w.yt`. `None` when the point lies beyond what the Verlet list guarantees.
    fn rkc_velocity(
        &mut self,
        w: &mut Work,
        which: Which,
        dt: f64,
    ) -> Result<Option<crate::solver::SolveInfo>, SimError> {
        let n = self.x.len();
        let s = &self.scene.scene;
        let (k, b, gd) = (s.k, s.b, s.shear_rate);
        let dissipation = s.dissipation;
        let drag = s.drag_law();
        let d = match which {
            Which::New => &w.dn,
            Which::Prev => &w.d1,
        };
        let (dx, dy) = d.split_at(n);
        nonaffine(dx, dy, &self.x, gd * dt, &mut w.nax, &mut w.nay);
        if self.verlet.would_need_rebuild_disp(&w.nax, &w.nay, gd * dt) {
            return Ok(None);
        }
        let mut bxt = self.bx;
        if gd != 0.0 {
            bxt.shear(gd * dt);
        }
        let (xt, yt) = (&mut w.xt[..n], &mut w.yt[..n]);
        for i in 0..n {
            xt[i] = self.x[i] + dx[i];
            yt[i] = self.y[i] + dy[i];
            bxt.wrap_position(&mut xt[i], &mut yt[i]);
        }
        let tc = Instant::now();
        find_contacts(
            &bxt,
            &w.xt,
            &w.yt,
            &self.r,
            k,
            drag,
            &self.verlet,
            &mut self.contacts,
            &mut self.fx,
            &mut self.fy,
        );
        let ts = Instant::now();
        self.timings.contacts += (ts - tc).as_secs_f64();
        let info = if dissipation == Dissipation::MeanField {
            for i in 0..n {
                w.ut[i] = self.fx[i] / b;
                w.ut[n + i] = self.fy[i] / b;
            }
            crate::solver::SolveInfo::default()
        } else {
            let step = self.step;
            solve_velocity_system(
                &mut self.solver,
                &self.verlet,
                &self.diag,
                &self.contacts,
                (&self.fx, &self.fy),
                gd,
                None,
                (&mut w.rhs, &mut w.stiff),
                &mut w.ut,
            )
            .map_err(|source| SimError::Solve { step, source })?
        };
        self.timings.solve += ts.elapsed().as_secs_f64();
        // Full velocity, with the affine part at the unwrapped position.
        w.fj[..n].copy_from_slice(&w.ut[..n]);
        let (fjy, uty, x) = (&mut w.fj[n..2 * n], &w.ut[n..2 * n], &self.x[..n]);
        for i in 0..n {
            fjy[i] = uty[i] + gd * (x[i] + dx[i]);
        }
        Ok(Some(info))
    }

    fn attempt_rkc(&mut self, h: f64, s: usize, tol: f64) -> Result<Outcome, SimError> {
        let n = self.x.len();
        let gd = self.scene.scene.shear_rate;
        let mut w = self.take_rkc();
        if w.coef[s].is_empty() {
            coefficients(s, &mut w.coef[s]);
        }
        // F₀ from the state's velocities. (The loops over Work's arrays take slices first: as
        // fields of one struct the compiler reloads their pointers at every element and
        // vectorizes nothing.)
        w.f0[..n].copy_from_slice(&self.u[..n]);
        {
            let (f0y, uy, x) = (&mut w.f0[n..2 * n], &self.u[n..2 * n], &self.x[..n]);
            for i in 0..n {
                f0y[i] = uy[i] + gd * x[i];
            }
        }
        w.ut.copy_from_slice(&self.u);
        w.d2.fill(0.0);
        let c1 = w.coef[s][1];
        {
            let (d1, f0) = (&mut w.d1[..2 * n], &w.f0[..2 * n]);
            for q in 0..2 * n {
                d1[q] = c1.mu_t * h * f0[q];
            }
        }
        for j in 2..=s {
            let cj = w.coef[s][j];
            let c_prev = w.coef[s][j - 1].c;
            match self.rkc_velocity(&mut w, Which::Prev, c_prev * h)? {
                Some(_) => {}
                None => {
                    self.put_rkc(w);
                    return Ok(Outcome::Reach);
                }
            }
            let (dn, d1, d2) = (&mut w.dn[..2 * n], &w.d1[..2 * n], &w.d2[..2 * n]);
            let (fj, f0) = (&w.fj[..2 * n], &w.f0[..2 * n]);
            for q in 0..2 * n {
                dn[q] =
                    cj.mu * d1[q] + cj.nu * d2[q] + cj.mu_t * h * fj[q] + cj.gamma_t * h * f0[q];
            }
            std::mem::swap(&mut w.d2, &mut w.d1);
            std::mem::swap(&mut w.d1, &mut w.dn);
        }
        // The end point rₙ₊₁ = rₙ + D_s (now in d1) and its velocity.
        std::mem::swap(&mut w.dn, &mut w.d1);
        let info = match self.rkc_velocity(&mut w, Which::New, h)? {
            Some(i) => i,
            None => {
                self.put_rkc(w);
                return Ok(Outcome::Reach);
            }
        };
        // Embedded estimate of the local error, root mean square over bubbles (r_s).
        let mut e2 = 0.0;
        let (dn, f0, fj) = (&w.dn[..2 * n], &w.f0[..2 * n], &w.fj[..2 * n]);
        for q in 0..2 * n {
            let e = (-12.0 * dn[q] + 6.0 * h * (f0[q] + fj[q])) / 15.0;
            e2 += e * e;
        }
        let err = (e2 / n as f64).sqrt();
        if err.is_nan() || err > tol || w.ut.iter().any(|v| !v.is_finite()) {
            self.put_rkc(w);
            self.control().stats.stages += s as u64;
            return Ok(Outcome::Reject(if err.is_finite() {
                err
            } else {
                f64::INFINITY
            }));
        }
        // Accept: the end point (already wrapped in xt, yt) becomes the state.
        let q = if self.energy.is_some() {
            self.rkc_chord_dissipation(&mut w, h)
        } else {
            0.0
        };
        let (dx, dy) = w.dn.split_at(n);
        nonaffine(dx, dy, &self.x, gd * h, &mut w.nax, &mut w.nay);
        self.verlet.record_displacement(&w.nax, &w.nay, gd * h);
        std::mem::swap(&mut self.x, &mut w.xt);
        std::mem::swap(&mut self.y, &mut w.yt);
        std::mem::swap(&mut self.u, &mut w.ut);
        if gd != 0.0 {
            self.bx.shear(gd * h);
        }
        self.last_solve = info;
        self.put_rkc(w);
        self.control().stats.stages += s as u64;
        self.energy_step_dissipated(h, q);
        Ok(Outcome::Accept(err))
    }
}

impl Simulation {
    /// ∫D dt over an accepted step of length `h` whose displacement is in `w.dn`, for the energy
    /// record: the chord rule of [`super::energy::chord_dissipation`] on the start contacts
    /// (kept in `w`) and the end contacts (the simulation's now). Reads the start positions, so
    /// it runs before the end point becomes the state. Changes nothing the trajectory uses.
    fn rkc_chord_dissipation(&self, w: &mut Work, h: f64) -> f64 {
        let n = self.x.len();
        let gd = self.scene.scene.shear_rate;
        let (dx, dy) = w.dn.split_at(n);
        let (bx, by) = w.ubar.split_at_mut(n);
        for i in 0..n {
            bx[i] = dx[i] / h;
            // The affine displacement γ̇∫x dt along the chord, x from the unwrapped start.
            by[i] = (dy[i] - gd * h * (self.x[i] + 0.5 * dx[i])) / h;
        }
        use super::energy::{chord_dissipation, ChordEnd};
        let (start, end) = (ChordEnd::of(&w.start), ChordEnd::of(&self.contacts));
        chord_dissipation(start, end, &w.ubar, &self.diag, gd, h)
    }
}

/// The length an error tolerance is relative to (r_s): the RMS overlap of the contacts plus the
/// overlap γ̇·b/k that shear alone makes, at least [`OVERLAP_FLOOR`]. Overlaps are the scale on
/// which forces and stresses are resolved — ~10⁻² r_s in a jammed packing, ∝ γ̇ below jamming —
/// so one relative tolerance means the same accuracy of the stresses at every density and rate;
/// the γ̇·b/k term keeps a contact that has just formed (δ → 0) from asking for steps of zero.
pub fn overlap_scale(c: &crate::contacts::Contacts, shear_overlap: f64) -> f64 {
    let rms = if c.is_empty() {
        0.0
    } else {
        (c.delta.iter().map(|d| d * d).sum::<f64>() / c.len() as f64).sqrt()
    };
    (rms + shear_overlap).max(OVERLAP_FLOOR)
}

/// Smallest overlap scale (r_s): without contacts the error estimate is rounding only.
pub const OVERLAP_FLOOR: f64 = 1e-9;

/// Which displacement a stage evaluation uses.
#[derive(Clone, Copy)]
enum Which {
    /// Dⱼ₋₁ (in `d1`).
    Prev,
    /// The end point (in `dn`).
    New,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One s-stage step of the scalar ODE y' = f(t, y) from (t, y): the same recurrence as the
    /// integrator's, for checking the coefficients on problems with known answers.
    fn scalar_step(coef: &[Stage], f: impl Fn(f64, f64) -> f64, t: f64, y: f64, h: f64) -> f64 {
        let s = coef.len() - 1;
        let f0 = f(t, y);
        let (mut y2, mut y1) = (y, y + coef[1].mu_t * h * f0);
        for j in 2..=s {
            let c = coef[j];
            let yn = (1.0 - c.mu - c.nu) * y
                + c.mu * y1
                + c.nu * y2
                + c.mu_t * h * f(t + coef[j - 1].c * h, y1)
                + c.gamma_t * h * f0;
            y2 = y1;
            y1 = yn;
        }
        y1
    }

    /// Integrates y' = λ(y − sin t) + cos t (exact y = sin t + (y₀)e^{λt}) with fixed steps.
    fn integrate(lambda: f64, h: f64, t_end: f64, s: usize) -> f64 {
        let mut coef = Vec::new();
        coefficients(s, &mut coef);
        let f = |t: f64, y: f64| lambda * (y - t.sin()) + t.cos();
        let (mut t, mut y) = (0.0, 0.0);
        let steps = (t_end / h).round() as usize;
        for _ in 0..steps {
            y = scalar_step(&coef, f, t, y, h);
            t += h;
        }
        (y - t.sin()).abs()
    }

    #[test]
    fn rkc_is_second_order_on_a_smooth_problem() {
        for s in [2, 5, 10] {
            let e1 = integrate(-1.0, 0.1, 2.0, s);
            let e2 = integrate(-1.0, 0.05, 2.0, s);
            let order = (e1 / e2).log2();
            assert!(
                (1.8..2.3).contains(&order),
                "s = {s}: errors {e1:e}, {e2:e}, order {order}"
            );
        }
    }

    #[test]
    fn error_estimate_is_third_order_per_step_on_a_smooth_problem() {
        // One step from the exact solution of y' = λ(y − sin t) + cos t, y = sin t + e^{λt}:
        // the embedded estimate of the local error must fall like h³.
        let lambda = -0.5;
        let exact = |t: f64| t.sin() + (lambda * t).exp();
        let f = |t: f64, y: f64| lambda * (y - t.sin()) + t.cos();
        let est = |h: f64, s: usize| {
            let mut coef = Vec::new();
            coefficients(s, &mut coef);
            let (t, y) = (0.3, exact(0.3));
            let f0 = f(t, y);
            let y1 = scalar_step(&coef, f, t, y, h);
            ((12.0 * (y - y1) + 6.0 * h * (f0 + f(t + h, y1))) / 15.0).abs()
        };
        for s in [3, 8] {
            let ratio = est(0.2, s) / est(0.1, s);
            assert!((6.5..9.5).contains(&ratio), "s = {s}: ratio {ratio}");
        }
    }

    #[test]
    fn rkc_is_stable_up_to_its_interval_and_not_beyond() {
        for s in [2, 4, 8, 16, 50] {
            let mut coef = Vec::new();
            let beta = coefficients(s, &mut coef);
            assert!(
                (0.6 * (s * s) as f64..0.7 * (s * s) as f64).contains(&beta) || s < 4,
                "s = {s}: beta {beta}"
            );
            // Amplification of y' = λy in one step, for hλ = −z.
            let amp = |z: f64| {
                let (mut y2, mut y1) = (1.0, 1.0 - coef[1].mu_t * z);
                for j in 2..=s {
                    let c = coef[j];
                    let yn = (1.0 - c.mu - c.nu) + c.mu * y1 + c.nu * y2
                        - c.mu_t * z * y1
                        - c.gamma_t * z;
                    y2 = y1;
                    y1 = yn;
                }
                y1
            };
            for k in 1..=100 {
                let z = beta * k as f64 / 100.0;
                assert!(
                    amp(z).abs() <= 1.0 + 1e-9,
                    "s = {s}: |R(-{z})| = {}",
                    amp(z)
                );
            }
            assert!(amp(1.05 * beta).abs() > 1.0, "s = {s}: stable beyond beta");
        }
        // The stage rule always picks a stable method.
        let mut coef = Vec::new();
        for k in 0..400 {
            let z = 0.05 * 1.03f64.powi(k);
            let s = stages_for(z);
            if s < MAX_STAGES {
                assert!(coefficients(s, &mut coef) >= z, "h·rho = {z}: {s} stages");
            }
        }
    }
}
