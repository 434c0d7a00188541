//! The scene keys, each defined once: field, type, default, unit, allowed range, doc and whether
//! it is part of a job's identity. The [`Scene`] struct, its `Default`, [`SCENE_REFERENCE`]
//! (`durian scene --explain`, the README table), [`SCENE_KEYS`], the range checks of
//! [`Scene::validate`] and the keys left out of job ids all follow from the one table below.

use super::{Dissipation, Init, Integrator, SolverKind};
use serde::{Deserialize, Serialize};
use std::fmt;

/// An interval of allowed values; its text in the reference and in errors comes from the same
/// bounds the check uses, so the two cannot drift apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub lo: f64,
    /// Whether `lo` itself is allowed.
    pub lo_closed: bool,
    /// Upper bound.
    pub hi: f64,
    /// Whether `hi` itself is allowed.
    pub hi_closed: bool,
}

/// (lo, hi].
pub(super) const fn oc(lo: f64, hi: f64) -> Range {
    Range {
        lo,
        lo_closed: false,
        hi,
        hi_closed: true,
    }
}

/// [lo, hi].
pub(super) const fn cc(lo: f64, hi: f64) -> Range {
    Range {
        lo,
        lo_closed: true,
        hi,
        hi_closed: true,
    }
}

impl Range {
    /// Whether `v` is finite and inside the interval.
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_closed {
            v >= self.lo
        } else {
            v > self.lo
        };
        let below = if self.hi_closed {
            v <= self.hi
        } else {
            v < self.hi
        };
        v.is_finite() && above && below
    }
}

/// A bound as the reference prints it: `1e5`, `1e-2`, `0.1`, `10`.
fn bound(v: f64) -> String {
    if v != 0.0 && !(0.05..1e3).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = format!(
            "{}{}, {}{}",
            if self.lo_closed { '[' } else { '(' },
            bound(self.lo),
            bound(self.hi),
            if self.hi_closed { ']' } else { ')' }
        );
        f.pad(&text)
    }
}

/// What a key accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allowed {
    /// An interval, checked by [`Scene::validate`] from this definition.
    Range(Range),
    /// An interval plus a condition in words (checked by a cross-key rule in `validate`).
    RangeAnd(Range, &'static str),
    /// Choices or a bound on other keys, in words; checked by a rule in `validate`.
    Text(&'static str),
}

impl Allowed {
    /// The interval checked from the table, if any.
    pub fn range(&self) -> Option<Range> {
        match self {
            Allowed::Range(r) | Allowed::RangeAnd(r, _) => Some(*r),
            Allowed::Text(_) => None,
        }
    }
}

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Allowed::Range(r) => f.pad(&r.to_string()),
            Allowed::RangeAnd(r, more) => f.pad(&format!("{r}; {more}")),
            Allowed::Text(t) => f.pad(t),
        }
    }
}

/// Whether a key is part of a job's identity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IdRole {
    /// Changes what is simulated (or what a job writes): hashed into the job id.
    Physics,
    /// Read after the run only (by `collect`): left out of the job id, so changing it reuses the
    /// finished job.
    Outside,
}

/// One scene key as defined in the table: what `durian scene --explain` prints, the README
/// lists, `validate` checks and the job id uses.
#[derive(Clone, Copy, Debug)]
pub struct KeyDoc {
    /// The key.
    pub key: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its default, in words.
    pub default: &'static str,
    /// Allowed values.
    pub allowed: Allowed,
    /// Whether it is part of the job id.
    pub id: IdRole,
    /// What it does.
    pub effect: &'static str,
}

/// A field's value as the table's range check sees it: a number, or nothing to check.
trait KeyValue {
    /// The value as a number, when there is one to range-check.
    fn number(&self) -> Option<f64> {
        None
    }
    /// The value as printed in an error.
    fn shown(&self) -> String {
        String::new()
    }
}

impl KeyValue for f64 {
    fn number(&self) -> Option<f64> {
        Some(*self)
    }
    fn shown(&self) -> String {
        super::validate::short(*self)
    }
}
impl KeyValue for Option<f64> {
    fn number(&self) -> Option<f64> {
        *self
    }
    fn shown(&self) -> String {
        self.map(super::validate::short).unwrap_or_default()
    }
}
impl KeyValue for Option<u64> {
    fn number(&self) -> Option<f64> {
        self.map(|n| n as f64)
    }
    fn shown(&self) -> String {
        self.map(|n| n.to_string()).unwrap_or_default()
    }
}
impl KeyValue for u32 {
    fn number(&self) -> Option<f64> {
        Some(f64::from(*self))
    }
    fn shown(&self) -> String {
        self.to_string()
    }
}
impl KeyValue for u64 {}
impl KeyValue for bool {}
impl KeyValue for Dissipation {}
impl KeyValue for Integrator {}
impl KeyValue for SolverKind {}
impl KeyValue for Init {}
impl KeyValue for Option<String> {}

/// Defines the scene keys from one table (see the module doc). Each entry:
/// `/// doc` `name: Type = default => { unit, default (in words), allowed, id, effect }`.
macro_rules! scene_keys {
    ($(
        $(#[$attr:meta])*
        $name:ident : $ty:ty = $default:expr => {
            unit: $unit:expr, default: $ddoc:expr,
            allowed: $allowed:expr,
            id: $id:ident,
            effect: $effect:expr $(,)?
        }
    ),* $(,)?) => {
        /// One job's description as written by a person: every field is a key of the scene
        /// file. Units: lengths in small radii, time in b/k, stress in k (2D); ranges and
        /// defaults are in [`SCENE_REFERENCE`].
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct Scene {
            $( $(#[$attr])* pub $name: $ty, )*
        }

        impl Default for Scene {
            fn default() -> Self {
                Scene { $( $name: $default, )* }
            }
        }

        /// The scene reference: every key a scene accepts, in file order.
        pub const SCENE_REFERENCE: &[KeyDoc] = &[$(
            KeyDoc {
                key: stringify!($name),
                unit: $unit,
                default: $ddoc,
                allowed: { use Allowed::*; $allowed },
                id: IdRole::$id,
                effect: $effect,
            },
        )*];

        /// Every key a scene accepts, for unknown-key suggestions (the keys of
        /// [`SCENE_REFERENCE`]).
        pub const SCENE_KEYS: &[&str] = &[$( stringify!($name), )*];

        impl Scene {
            /// Checks every key that has an interval in the table against it, in table order.
            pub(super) fn check_ranges(&self) -> Result<(), super::SceneError> {
                $( check_range(stringify!($name), &self.$name, { use Allowed::*; $allowed })?; )*
                Ok(())
            }
        }
    };
}

fn check_range(
    key: &'static str,
    v: &dyn KeyValue,
    allowed: Allowed,
) -> Result<(), super::SceneError> {
    match (allowed.range(), v.number()) {
        (Some(range), Some(x)) if !range.contains(x) => Err(super::SceneError::OutOfRange {
            key,
            value: v.shown(),
            allowed: allowed.to_string(),
        }),
        _ => Ok(()),
    }
}

/// The keys left out of a job's id ([`IdRole::Outside`]).
pub fn keys_outside_id() -> impl Iterator<Item = &'static str> {
    SCENE_REFERENCE
        .iter()
        .filter(|d| d.id == IdRole::Outside)
        .map(|d| d.key)
}

/// The scene reference as the README's Markdown table.
pub fn reference_markdown() -> String {
    let mut text =
        String::from("| key | unit | default | allowed | effect |\n|---|---|---|---|---|\n");
    for d in SCENE_REFERENCE {
        let cell = |s: &str| s.replace('|', "\\|");
        text.push_str(&format!(
            "| `{}` | {} | {} | {} | {}{} |\n",
            d.key,
            cell(d.unit),
            cell(d.default),
            cell(&d.allowed.to_string()),
            cell(d.effect),
            if d.id == IdRole::Outside {
                " (not part of the job id)"
            } else {
                ""
            }
        ));
    }
    text
}

scene_keys! {
    /// Packing fraction φ = Σπr²/(LₓL_y).
    phi: f64 = 0.85 => {
        unit: "1", default: "0.85",
        allowed: Range(oc(0.0, 1.5)),
        id: Physics,
        effect: "packing fraction, exact after box fine-tuning",
    },
    /// Number of bubbles; when absent it follows from φ and `box_size`. With the other arrays
    /// a scene sizes, the bubbles (1.5 KiB each, 0.5 KiB with mean-field drag) must fit in the
    /// job's memory ([`super::MAX_JOB_BYTES`]).
    n: Option<u64> = None => {
        unit: "1", default: "from phi and box_size",
        allowed: Range(cc(2.0, 1e7)),
        id: Physics,
        effect: "number of bubbles; then the box follows from phi",
    },
    /// Requested box width Lₓ before fine-tuning to exact φ (small radii).
    box_size: f64 = 75.0 => {
        unit: "r_s", default: "75",
        allowed: Range(oc(0.0, 1e5)),
        id: Physics,
        effect: "requested box width before fine-tuning; box > 4 large radii",
    },
    /// L_y / Lₓ. Square by default, as in the thesis.
    aspect: f64 = 1.0 => {
        unit: "1", default: "1",
        allowed: Range(cc(0.1, 10.0)),
        id: Physics,
        effect: "Ly / Lx",
    },
    /// Large/small radius ratio.
    radius_ratio: f64 = 1.4 => {
        unit: "1", default: "1.4",
        allowed: Range(cc(1.0, 10.0)),
        id: Physics,
        effect: "large / small radius",
    },
    /// Fraction of small bubbles.
    small_fraction: f64 = 0.5 => {
        unit: "1", default: "0.5",
        allowed: Range(cc(0.0, 1.0)),
        id: Physics,
        effect: "fraction of small bubbles",
    },
    /// Spring constant k (the stress unit).
    k: f64 = 1.0 => {
        unit: "k", default: "1",
        allowed: Range(oc(0.0, 1e6)),
        id: Physics,
        effect: "spring constant (stress unit)",
    },
    /// Viscous constant b (with k sets the time unit).
    b: f64 = 1.0 => {
        unit: "b", default: "1",
        allowed: Range(oc(0.0, 1e6)),
        id: Physics,
        effect: "drag constant (with k: time unit b/k)",
    },
    /// Imposed strain rate γ̇ (1/time); 0 means relaxation without shear.
    shear_rate: f64 = 1e-3 => {
        unit: "k/b", default: "1e-3",
        allowed: Range(cc(0.0, 1.0)),
        id: Physics,
        effect: "imposed strain rate; 0 = relaxation, needs duration",
    },
    /// Total strain to run when γ̇ > 0 (thesis §2.3: 20).
    strain: f64 = 20.0 => {
        unit: "1", default: "20",
        allowed: Range(oc(0.0, 1e6)),
        id: Physics,
        effect: "strain to run when shear_rate > 0",
    },
    /// Time to run when γ̇ = 0 (b/k units). Required then, refused otherwise.
    duration: Option<f64> = None => {
        unit: "b/k", default: "none",
        allowed: RangeAnd(oc(0.0, 1e9), "only with shear_rate = 0"),
        id: Physics,
        effect: "time to run without shear",
    },
    /// Dissipation model.
    dissipation: Dissipation = Dissipation::Durian => {
        unit: "-", default: "durian",
        allowed: Text("durian | mean_field | overlap"),
        id: Physics,
        effect: "viscous force model",
    },
    /// Time-stepping scheme.
    integrator: Integrator = Integrator::Auto => {
        unit: "-", default: "auto: rkc for durian + direct, no dt, shear_rate <= 1e-5 and (shear_rate >= 3e-6, phi >= 0.84 or shear_rate >= 1e-6, phi >= 0.85); else euler",
        allowed: Text("auto | euler | implicit | rkc | adaptive_implicit"),
        id: Physics,
        effect: "time stepping",
    },
    /// Time step, in the units of `duration` (b/k when k = b = 1). Default: min(Δt₀, 10⁻³/γ̇)
    /// with Δt₀ = 1·b/k for the full model (either integrator), 0.1·b/k for forward Euler with
    /// mean-field or overlap drag. Forward Euler is refused when Δt·k/b exceeds its stability
    /// bound, unless `force = true`.
    dt: Option<f64> = None => {
        unit: "b/k", default: "min(dt0, 1e-3/shear_rate); dt0 = 1 (durian; implicit), 0.1 (euler with mean_field or overlap)",
        allowed: RangeAnd(
            oc(0.0, 1e3),
            "euler <= 1.0 (durian, overlap), <= 0.15 (mean_field) unless force",
        ),
        id: Physics,
        effect: "time step (adaptive: the first step)",
    },
    /// Local error tolerance of the adaptive integrators: the estimated root-mean-square
    /// position error of one step, as a fraction of the RMS contact overlap at its start (so it
    /// means the same resolution of forces at every density and rate). Only with an adaptive
    /// `integrator`; default [`super::DEFAULT_DT_TOL_RKC`] (rkc), [`super::DEFAULT_DT_TOL`]
    /// (adaptive_implicit).
    dt_tol: Option<f64> = None => {
        unit: "RMS overlap", default: "0.3 with rkc, 0.1 with adaptive_implicit",
        allowed: RangeAnd(cc(1e-6, 1.0), "only with integrator = rkc or adaptive_implicit"),
        id: Physics,
        effect: "largest estimated RMS position error of one step, relative to the RMS overlap",
    },
    /// Longest step of the adaptive integrators (b/k units). Only with `integrator = "rkc"` or
    /// `"adaptive_implicit"`; default 10⁻³ strain per step (10⁻³/γ̇), 10⁶ without shear.
    dt_max: Option<f64> = None => {
        unit: "b/k", default: "1e-3/shear_rate with rkc or adaptive_implicit (1e6 without shear)",
        allowed: RangeAnd(oc(0.0, 1e9), "only with integrator = rkc or adaptive_implicit"),
        id: Physics,
        effect: "longest adaptive step",
    },
    /// Velocity solver (full model only).
    solver: SolverKind = SolverKind::Direct => {
        unit: "-", default: "direct",
        allowed: Text("direct | cg"),
        id: Physics,
        effect: "velocity solver",
    },
    /// Relative residual tolerance of CG; only with `solver = "cg"`.
    cg_tol: Option<f64> = None => {
        unit: "1", default: "1e-10 with cg",
        allowed: RangeAnd(oc(0.0, 1e-2), "only with solver = cg"),
        id: Physics,
        effect: "CG relative residual",
    },
    /// Regularizing drag ε·b toward the affine flow that pins floating clusters and rattlers.
    epsilon: f64 = 1e-6 => {
        unit: "b", default: "1e-6",
        allowed: Range(oc(0.0, 1e-2)),
        id: Physics,
        effect: "regularizing drag toward the affine flow (rattlers, floating clusters)",
    },
    /// Strain between samples. (thesis §2.3: 2/3 %). The samples are held until the end, so
    /// their count (strain / sample_strain, at most one per step of a fixed Δt) must fit in the
    /// job's memory ([`super::MAX_JOB_BYTES`], 1 KiB a sample).
    sample_strain: f64 = 2.0 / 300.0 => {
        unit: "1", default: "2/3 %",
        allowed: Text("(0, strain]"),
        id: Physics,
        effect: "strain between time-series samples",
    },
    /// Time between samples when γ̇ = 0; duration / sample_time samples must fit in the job's
    /// memory as for `sample_strain`.
    sample_time: f64 = 1.0 => {
        unit: "b/k", default: "1",
        allowed: Range(oc(0.0, 1e9)),
        id: Physics,
        effect: "time between samples when shear_rate = 0",
    },
    /// Strain units excluded from averages by `collect`; read only by `collect`, so not part of the job id.
    transient: f64 = 1.5 => {
        unit: "1", default: "1.5",
        allowed: Range(cc(0.0, 1e6)),
        id: Outside,
        effect: "strain excluded from averages by collect",
    },
    /// Seed of the initial configuration.
    seed: u64 = 1 => {
        unit: "-", default: "1",
        allowed: Text("u64"),
        id: Physics,
        effect: "random initial positions",
    },
    /// Initial configuration: `random` or `{ file = "path.json" }`.
    init: Init = Init::Random => {
        unit: "-", default: "random",
        allowed: Text("random | { file = \"path\" }"),
        id: Physics,
        effect: "initial configuration",
    },
    /// Verlet skin (small radii).
    skin: f64 = 0.6 => {
        unit: "r_s", default: "0.6",
        allowed: Range(oc(0.0, 5.0)),
        id: Physics,
        effect: "Verlet skin (cost only)",
    },
    /// Largest overlap δ/r_small before the job is declared diverged.
    max_overlap: f64 = 1.0 => {
        unit: "r_s", default: "1.0",
        allowed: Text("(0, 2 radius_ratio]"),
        id: Physics,
        effect: "overlap at which the job is declared diverged",
    },
    /// Run forward Euler above its stability bound (divergence is then detected, not prevented).
    force: bool = false => {
        unit: "-", default: "false",
        allowed: Text("bool"),
        id: Physics,
        effect: "allow forward Euler above its stability bound",
    },
    /// Exponent α of the overlap-dependent drag (`dissipation = "overlap"` only);
    /// α = 0 is the constant-b Durian model.
    drag_exponent: f64 = 0.5 => {
        unit: "1", default: "0.5",
        allowed: Range(cc(0.0, 2.0)),
        id: Physics,
        effect: "alpha of b_ij = b (delta/delta0)^alpha (overlap only)",
    },
    /// Reference overlap δ₀ at which the overlap-dependent drag equals b.
    drag_overlap_ref: f64 = 0.1 => {
        unit: "r_s", default: "0.1",
        allowed: Range(oc(0.0, 1.0)),
        id: Physics,
        effect: "delta0 where the overlap drag equals b",
    },
    /// Strain between measurements of the lane velocity correlation C(y) (thesis Eq. 2.9);
    /// absent: not measured.
    corr_every: Option<f64> = None => {
        unit: "1", default: "off",
        allowed: Text("(0, strain]"),
        id: Physics,
        effect: "strain between C(y) measurements (corr.parquet)",
    },
    /// Width of the stream-wise lanes of C(y) along x (small radii); at most Lₓ when measured,
    /// and wide enough that the Lₓ/width lanes fit in the job's memory
    /// ([`super::MAX_JOB_BYTES`], 8 bytes a lane).
    corr_lane_width: f64 = 2.0 => {
        unit: "r_s", default: "2",
        allowed: RangeAnd(oc(0.0, 1e5), "<= lx when measured; its lanes within a job's 4 GiB"),
        id: Physics,
        effect: "width of the stream-wise lanes of C(y)",
    },
    /// Bin width of C(y) along y (small radii); at most L_y/2 when measured, and wide enough
    /// that the L_y/(2·width) bins fit in the job's memory ([`super::MAX_JOB_BYTES`], 64 bytes
    /// a bin with its checkpoint copy).
    corr_bin: f64 = 0.25 => {
        unit: "r_s", default: "0.25",
        allowed: RangeAnd(oc(0.0, 1e5), "<= ly/2 when measured; its bins within a job's 4 GiB"),
        id: Physics,
        effect: "bin width of C(y)",
    },
    /// Strain between samples of the contact relative-velocity distribution (thesis Fig. 2.6);
    /// absent: not measured.
    dv_every: Option<f64> = None => {
        unit: "1", default: "off",
        allowed: Text("(0, strain]"),
        id: Physics,
        effect: "strain between contact dv samples (dv_hist.parquet)",
    },
    /// Logarithmic bins per decade of the Δv histograms.
    dv_bins_per_decade: u32 = 10 => {
        unit: "1", default: "10",
        allowed: Range(cc(1.0, 100.0)),
        id: Physics,
        effect: "log bins per decade of the dv histograms",
    },
    /// Lower edge of the Δv histograms (k·r_s/b units).
    dv_min: f64 = 1e-9 => {
        unit: "k r_s/b", default: "1e-9",
        allowed: Text("(0, dv_max)"),
        id: Physics,
        effect: "lower edge of the dv histograms",
    },
    /// Upper edge of the Δv histograms.
    dv_max: f64 = 10.0 => {
        unit: "k r_s/b", default: "10",
        allowed: Text("(dv_min, 1e6], <= 30 decades"),
        id: Physics,
        effect: "upper edge of the dv histograms",
    },
    /// Strain from which C(y) and the Δv histograms accumulate. Both are sums of squares, so
    /// the start-up transient's coherent velocities (hundreds of times the steady ones) would
    /// dominate them. Only with `corr_every` or `dv_every`; default 1.5, the averages' default
    /// transient (half the strain for runs shorter than 3).
    observe_from: Option<f64> = None => {
        unit: "1", default: "min(1.5, strain/2) with corr_every or dv_every",
        allowed: Text("[0, strain); only with corr_every or dv_every"),
        id: Physics,
        effect: "strain from which C(y) and dv accumulate (the start-up is left out)",
    },
    /// Strain between configuration snapshots (positions, radii, velocities, in the init-file
    /// format); absent: none. Snapshots wait in memory for the next checkpoint, so all of them
    /// (strain / snapshot_every, at most one per step of a fixed Δt) must fit in the job's
    /// memory ([`super::MAX_JOB_BYTES`], 192 bytes a bubble each); each is a file, so a job
    /// takes at most [`super::MAX_SNAPSHOTS`] of them.
    snapshot_every: Option<f64> = None => {
        unit: "1", default: "off",
        allowed: Text("(0, strain]; at most 1e5 snapshots a job"),
        id: Physics,
        effect: "strain between configuration snapshots (snapshots/)",
    },
    /// Free text on what the run is for, kept in `scene.json` (absent: not written); read by
    /// people only, so not part of the job id.
    #[serde(skip_serializing_if = "Option::is_none")]
    note: Option<String> = None => {
        unit: "-", default: "none",
        allowed: Text("text"),
        id: Outside,
        effect: "free-text note kept in scene.json",
    },
}
