//! The energy balance of a job: the `energy` object of its `summary.json`.
//!
//! In the overdamped model nothing stores kinetic energy, so over the sheared run the work the
//! boundary does, W = ∫ γ̇·V·σ_xy dt (σ = σᵉ + σᵛ, Born–Huang, tension positive), goes into
//! dissipation Q = ∫ D dt and elastic energy E = Σ kδ²/2: W = Q + E_end − E_start exactly for
//! the continuous dynamics. What a job measures of the difference is its time-stepping error.

use serde::{Deserialize, Serialize};

/// Version of the record's definitions (bumped when a term or the quadrature changes).
/// 1: the trapezoid of D for every integrator; 2: `rkc` books each step by its chord velocity
/// (a version-1 `rkc` residual over-counts dissipation by up to ~h·k/b: −0.40 against +2.7e-3
/// at dt_tol = 0.3, N = 400, φ = 0.87, γ̇ = 10⁻⁵).
pub const ENERGY_VERSION: u32 = 2;

/// What the record's numbers are, written beside them so a reader of an old file knows.
pub const ENERGY_NOTE: &str = "energy/2: work_in = ∫ γ̇·V·σ_xy(total) dt and dissipated = \
∫ D dt by the trapezoid rule over the steps taken (accepted steps and their length h for \
adaptive integrators), from P and D at each step's start state and the velocities solved \
there, except for integrator = rkc, whose dissipation is h·D of each accepted step's chord \
velocity (r_end − r_start)/h, each contact for the part of the step it overlaps (D at rkc's \
step ends carries stiff residual velocities that relax within ~b/k); D = Σ_contacts b_ij|Δv|² + Σ_bubbles drag·|v − v_affine|² (drag = εb, or b in mean \
field); e_start, e_end = Σ kδ²/2 at the first and the last evaluated step start (the \
mean-field preparation of a random start excluded); residual = (work_in − dissipated − \
(e_end − e_start))/work_in (divided by dissipated when γ̇ = 0), the time-stepping error; \
identity_residual_max = max over steps of |P − D − dE/dt|/max(|P|, D, |dE/dt|) with \
dE/dt = −Σ f·Δv, which tests the velocity solve alone (not 0 for integrator = implicit, \
whose velocities balance the forces linearized to the step's end)";

/// The `energy` object of `summary.json`; `null` there when the job resumed from a checkpoint
/// written before this record existed (its early steps were never accounted for).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyRecord {
    /// [`ENERGY_VERSION`] of the writer.
    pub version: u32,
    /// [`ENERGY_NOTE`] of the writer.
    pub note: String,
    /// Work done by the boundary, ∫ γ̇·V·σ_xy dt (k r_s²).
    pub work_in: f64,
    /// Energy dissipated, ∫ D dt (k r_s²).
    pub dissipated: f64,
    /// Elastic energy Σ kδ²/2 at the first step's start (k r_s²).
    pub e_start: f64,
    /// Elastic energy at the last evaluated step's start (k r_s²).
    pub e_end: f64,
    /// (W − Q − ΔE)/W; `None` when the denominator is 0 (no shear and no dissipation).
    pub residual: Option<f64>,
    /// Largest relative violation of P = D + dE/dt at one step; `None` when every term was 0.
    pub identity_residual_max: Option<f64>,
    /// Step starts evaluated (steps taken + 1).
    pub evaluations: u64,
}
