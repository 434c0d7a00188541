//! The energy balance of the sheared run: boundary work W = ∫P dt, dissipation Q = ∫D dt and
//! elastic energy E, accumulated at every step's start state (see
//! [`durian_contract::energy`] for what the record means).
//!
//! Derivation, in the code's conventions (bond r = r_j − r_i, f = kδn the force on j from i,
//! Δv = u_j − u_i + γ̇r_x ŷ with u the non-affine velocity, Lees–Edwards image shift included,
//! g = −b_ij Δv the drag on j): dE/dt = Σ kδ dδ/dt = −Σ f·Δv. Multiplying bubble i's force
//! balance F^e_i + F^v_i = 0 by u_i and summing, Σ_q (u_j − u_i)·(f + g) − Σ_i drag_i|u_i|² = 0,
//! and (u_j − u_i) = Δv − γ̇r_x ŷ turns it into
//! −dE/dt = Σ f·Δv = γ̇Σ r_x(f_y + g_y) + Σ b|Δv|² + Σ drag|u|²,
//! i.e. dE/dt = P − D with P = −γ̇Σ r_x(f_y + g_y) = γ̇·V·σ_xy (σᵉ + σᵛ of
//! [`crate::measure::stresses`]) and D = Σ_q b_q|Δv_q|² + Σ_i drag_i|u_i|². The identity needs
//! only the force balance, so its residual tests the solve; W − Q − ΔE tests the stepping.

use crate::contacts::Contacts;
use durian_contract::energy::{EnergyRecord, ENERGY_NOTE, ENERGY_VERSION};
use serde::{Deserialize, Serialize};

/// P, D, dE/dt and E at one state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Power {
    /// Power injected by the boundary, γ̇·V·σ_xy (k r_s²·k/b).
    pub p_in: f64,
    /// Dissipation rate D.
    pub dissipation: f64,
    /// Rate of change of the elastic energy, −Σ f·Δv.
    pub de_dt: f64,
    /// Elastic energy Σ kδ²/2.
    pub elastic: f64,
}

/// P, D, dE/dt and E of contacts `c` (drag b_q per contact; `contact_drag` false when every
/// b_q is 0, as in mean field), spring constant `k`, the elastic forces per bubble `f` (summed
/// over `c`), non-affine velocities `u` (block layout) and per-bubble drag `diag` toward the
/// affine flow `gd`·x. Allocates nothing.
///
/// Σ_q f·Δv is taken as Σ_i u_i·F_i + γ̇Σ_q r_x f_y (the same sum regrouped by bubble), so the
/// contact pass reads only contiguous arrays unless there is drag across contacts: a mean-field
/// step, which costs little else, is not slowed by gathers of the velocities.
pub fn power(
    c: &Contacts,
    k: f64,
    f: (&[f64], &[f64]),
    u: &[f64],
    diag: &[f64],
    gd: f64,
    contact_drag: bool,
) -> Power {
    let n = diag.len();
    let (ux, uy) = u.split_at(n);
    let (fx, fy) = f;
    let (mut sxy_e, mut e) = (0.0, 0.0);
    for q in 0..c.len() {
        let f = k * c.delta[q];
        sxy_e += c.rx[q] * (f * c.ny[q]);
        e += 0.5 * f * c.delta[q];
    }
    // Σ r_x b Δv_y (the viscous shear stress times V) and Σ b|Δv|².
    let (mut sxy_v, mut diss) = (0.0, 0.0);
    if contact_drag {
        for q in 0..c.len() {
            let (i, j) = (c.i[q] as usize, c.j[q] as usize);
            let dvx = ux[j] - ux[i];
            let dvy = uy[j] - uy[i] + gd * c.rx[q];
            let b = c.b[q];
            sxy_v += c.rx[q] * (b * dvy);
            diss += b * (dvx * dvx + dvy * dvy);
        }
    }
    let mut uf = 0.0;
    for i in 0..n {
        uf += ux[i] * fx[i] + uy[i] * fy[i];
        diss += diag[i] * (ux[i] * ux[i] + uy[i] * uy[i]);
    }
    Power {
        p_in: -gd * (sxy_e - sxy_v),
        dissipation: diss,
        de_dt: -(uf + gd * sxy_e),
        elastic: e,
    }
}

/// One end's contacts of a step, for [`chord_dissipation`]: bubbles, bond r_j − r_i, centre
/// distance, overlap and drag per contact, as in [`Contacts`].
#[derive(Clone, Copy)]
pub struct ChordEnd<'a> {
    /// Lower bubble index.
    pub i: &'a [u32],
    /// Higher bubble index.
    pub j: &'a [u32],
    /// Bond x.
    pub rx: &'a [f64],
    /// Bond y.
    pub ry: &'a [f64],
    /// Centre distance.
    pub d: &'a [f64],
    /// Overlap.
    pub delta: &'a [f64],
    /// Drag coefficient.
    pub b: &'a [f64],
}

impl<'a> ChordEnd<'a> {
    /// The arrays of `c`.
    pub fn of(c: &'a Contacts) -> Self {
        ChordEnd {
            i: &c.i,
            j: &c.j,
            rx: &c.rx,
            ry: &c.ry,
            d: &c.d,
            delta: &c.delta,
            b: &c.b,
        }
    }
}

/// ∫D dt over a step of length `h` with the chord velocity `ubar` (non-affine, block layout:
/// the step's displacement over h, less the affine flow): the contact part from the step's
/// start contacts `start` and end contacts `end`, and the per-bubble drag `diag` (toward the
/// affine flow `gd`·x) for the whole step.
///
/// Why a chord: a long `rkc` step ends in a state that still carries a small displacement in
/// stiff contact modes (its Chebyshev polynomial damps them only partly), and the exact velocity
/// solve there turns it into relaxation velocities ~k·δ/b that an exact trajectory sheds within
/// ~b/k. D is quadratic in them, so D at the step ends times h ≫ b/k over-counts them by ~h·k/b;
/// the chord sees the same residual only as its change over h, smaller by 1/(h·k/b), and is the
/// velocity at mid-step to second order (a midpoint rule, blind to the residual).
///
/// Each contact counts for the part of the step it exists: with the chord, its bond moves
/// linearly from one end to the other, and so (to first order) does its overlap; a pair in
/// contact at both ends counts half from each end's list, one in contact at one end only for
/// the fraction δ/(δ − δ_other) of the step, δ_other < 0 its overlap extrapolated to the other
/// end. (Counting such a contact for half the step, whatever its share, booked +0.5 % too much
/// at γ̇ = 10⁻³, where many contacts open and close within a step.)
///
/// Checked against forward Euler at Δt ≤ 0.05 from every accepted `rkc` state over the same h
/// (N = 400, `examples/rkc_dissipation … steps`): the chord booked +0.3 %, +1.5 %, +1.4 %,
/// +0.02 %, −1.4 % of that at mean h = 1, 2, 4, 9, 52 b/k under shear (γ̇ = 10⁻³, 10⁻⁴ with
/// `dt_max` 2 and 4, 10⁻⁴, 10⁻⁵) and −0.5 % in a relaxation at h = 0.5; the trapezoid of D at
/// the ends +0.07 %, +0.5 %, +1.7 %, +19 %, +45 % and +2.3 %. (At h = 52 most of the −1.4 % is
/// the residual's own relaxation, which the Euler check dissipates from every state and rkc's
/// trajectory never does: its ΔE is 1.0 % of Q below rkc's.) The trapezoid is better only at
/// the shortest sheared steps, and there both are within 0.3 %; so `rkc` uses the chord always.
pub fn chord_dissipation(
    start: ChordEnd,
    end: ChordEnd,
    ubar: &[f64],
    diag: &[f64],
    gd: f64,
    h: f64,
) -> f64 {
    let n = diag.len();
    let (ux, uy) = ubar.split_at(n);
    let mut diss = 0.0;
    // The start's bonds move forward by h·Δv̄, the end's backward.
    for (c, sign) in [(start, 1.0), (end, -1.0)] {
        for q in 0..c.i.len() {
            let (i, j) = (c.i[q] as usize, c.j[q] as usize);
            let dvx = ux[j] - ux[i];
            // The bond's x at mid-step, for the affine relative velocity γ̇·r_x: with it the
            // chord's relative displacement is exactly the bond's change over the step,
            // Lees–Edwards image shift included.
            let rx_mid = c.rx[q] + sign * 0.5 * h * dvx;
            let dvy = uy[j] - uy[i] + gd * rx_mid;
            let (ox, oy) = (c.rx[q] + sign * h * dvx, c.ry[q] + sign * h * dvy);
            let other = c.d[q] + c.delta[q] - (ox * ox + oy * oy).sqrt();
            let share = if other > 0.0 {
                0.5
            } else {
                c.delta[q] / (c.delta[q] - other)
            };
            diss += share * c.b[q] * (dvx * dvx + dvy * dvy);
        }
    }
    for i in 0..n {
        diss += diag[i] * (ux[i] * ux[i] + uy[i] * uy[i]);
    }
    h * diss
}

/// The accumulators (part of the checkpoint): trapezoid sums so far and the last evaluation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyState {
    /// ∫P dt up to the last evaluated step start.
    pub work_in: f64,
    /// ∫D dt up to the last evaluated step start.
    pub dissipated: f64,
    /// E at the first evaluation.
    pub e_start: f64,
    /// E at the last evaluation.
    pub e_last: f64,
    /// P at the last evaluation.
    pub p_last: f64,
    /// D at the last evaluation.
    pub d_last: f64,
    /// Length of the step taken from the last evaluated state (0 until it is taken).
    pub h_last: f64,
    /// ∫D dt over that step when the integrator measured it itself (`rkc`: the chord rule of
    /// [`chord_dissipation`]); `None`: the trapezoid of D at the step's ends. Absent in a
    /// checkpoint of an earlier version, which then books its pending step by the trapezoid.
    #[serde(default)]
    pub q_step: Option<f64>,
    /// Largest relative identity residual so far (negative: no evaluation had a nonzero term).
    pub identity_max: f64,
    /// States evaluated.
    pub evaluations: u64,
}

impl EnergyState {
    /// A run about to take its first step.
    pub fn new() -> Self {
        EnergyState {
            identity_max: -1.0,
            ..EnergyState::default()
        }
    }

    /// Adds the step from the last evaluated state to `p` (trapezoid) and makes `p` the last.
    pub fn evaluate(&mut self, p: Power) {
        if self.evaluations == 0 {
            self.e_start = p.elastic;
        } else {
            let h = self.h_last;
            self.work_in += 0.5 * h * (self.p_last + p.p_in);
            self.dissipated += match self.q_step {
                Some(q) => q,
                None => 0.5 * h * (self.d_last + p.dissipation),
            };
        }
        self.e_last = p.elastic;
        self.p_last = p.p_in;
        self.d_last = p.dissipation;
        self.h_last = 0.0;
        self.q_step = None;
        self.evaluations += 1;
        let scale = p.p_in.abs().max(p.dissipation).max(p.de_dt.abs());
        if scale > 0.0 {
            let r = (p.p_in - p.dissipation - p.de_dt).abs() / scale;
            self.identity_max = self.identity_max.max(r);
        }
    }

    /// Records the length `h` of the step taken from the last evaluated state.
    pub fn taken(&mut self, h: f64) {
        self.h_last = h;
    }

    /// Records the length `h` of the step taken from the last evaluated state and the
    /// dissipation `q` the integrator measured over it (used instead of the trapezoid of D).
    pub fn taken_dissipating(&mut self, h: f64, q: f64) {
        self.h_last = h;
        self.q_step = Some(q);
    }

    /// The summary record; `sheared` says whether W (else Q) is the residual's denominator.
    pub fn record(&self, sheared: bool) -> EnergyRecord {
        let balance = self.work_in - self.dissipated - (self.e_last - self.e_start);
        let scale = if sheared {
            self.work_in
        } else {
            self.dissipated
        };
        let residual = balance / scale;
        EnergyRecord {
            version: ENERGY_VERSION,
            note: ENERGY_NOTE.to_string(),
            work_in: self.work_in,
            dissipated: self.dissipated,
            e_start: self.e_start,
            e_end: self.e_last,
            residual: residual.is_finite().then_some(residual),
            identity_residual_max: (self.identity_max >= 0.0).then_some(self.identity_max),
            evaluations: self.evaluations,
        }
    }
}

impl super::Simulation {
    /// Evaluates the current state (contacts and velocities of this step's start) into the
    /// accumulators; `h` is the step about to be taken when it is already known.
    pub(super) fn account_energy(&mut self, h: Option<f64>) {
        if let Some(e) = self.energy.as_mut() {
            let s = &self.scene.scene;
            e.evaluate(power(
                &self.contacts,
                s.k,
                (&self.fx, &self.fy),
                &self.u,
                &self.diag,
                s.shear_rate,
                s.dissipation != crate::scene::Dissipation::MeanField,
            ));
            if let Some(h) = h {
                e.taken(h);
            }
        }
    }

    /// Records the length of the accepted step from the last evaluated state.
    pub(super) fn energy_step_taken(&mut self, h: f64) {
        if let Some(e) = self.energy.as_mut() {
            e.taken(h);
        }
    }

    /// Records the accepted step's length and the dissipation `q` measured over it.
    pub(super) fn energy_step_dissipated(&mut self, h: f64, q: f64) {
        if let Some(e) = self.energy.as_mut() {
            e.taken_dissipating(h, q);
        }
    }

    /// The energy balance so far; `None` when the job resumed from a checkpoint without it.
    pub fn energy_record(&self) -> Option<EnergyRecord> {
        let sheared = self.scene.scene.shear_rate > 0.0;
        self.energy.as_ref().map(|e| e.record(sheared))
    }
}
