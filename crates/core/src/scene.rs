//! The scene: what one job simulates, parsed and validated, then resolved into derived quantities.
//!
//! Two tiers, as in ripgrep's `lowargs`/`hiargs`: [`Scene`] only parses (every key has a unit, a
//! default and an allowed range, checked by [`Scene::validate`]); [`ResolvedScene`] adds what
//! follows from it (bubble counts, the fine-tuned box, the time step) and its canonical JSON is
//! the job's identity. Nothing here allocates per step or is consulted inside the hot loop.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How the viscous force is modelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dissipation {
    /// Full Durian model: drag −b·Δv between touching bubbles (thesis Eq. 2.3); one sparse
    /// solve per step.
    Durian,
    /// Mean field: drag −b(v − v_affine) against the imposed flow (thesis Eq. 2.5/2.7); explicit.
    MeanField,
    /// Full model with an overlap-dependent contact drag b_ij = b·(δ_ij/δ₀)^α (thesis §2.1.1,
    /// "roads not traveled"): α = ½ makes the drag grow like the contact length of two
    /// overlapping discs (≈ 2√(2Rδ)), so friction vanishes continuously as a contact opens.
    Overlap,
}

/// Time-stepping scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Forward Euler exactly as in thesis §2.2.1: velocities from force balance at r(t), then
    /// r(t+Δt) = r(t) + v Δt.
    Euler,
    /// Linearly implicit Euler: (D + Δt·Kₙ)·v = Fᵉ with Kₙ the normal contact stiffness; stable
    /// at steps far beyond forward Euler's bound.
    Implicit,
    /// Adaptive backward Euler: each step solves the linearized force balance at the end of
    /// the step, (D + Δt·Kₙ)·v = Fᵉ, on the contact set found at the end point (iterated), and
    /// its length follows a filtered local error estimate against `dt_tol`, with step
    /// rejection and growth bounded by 2. Large steps through quasi-static loading, small ones
    /// through rearrangements. Costs a coupled 2N×2N factorization per solve: L-stable and
    /// exact for quasi-static loading, but slower than `rkc` wherever they were compared.
    AdaptiveImplicit,
    /// Second-order Runge–Kutta–Chebyshev (stabilized explicit), adaptive: each step is s
    /// force-balance solves with s ≈ √(1.54·Δt·ρ), ρ = 2/(forward Euler's bound), stable where
    /// forward Euler needs Δt·ρ/2 steps; its length follows an embedded error estimate against
    /// `dt_tol`.
    Rkc,
}

impl Integrator {
    /// Whether the step length is chosen by an error estimate (keys `dt_tol`, `dt_max`).
    pub fn is_adaptive(self) -> bool {
        matches!(self, Integrator::AdaptiveImplicit | Integrator::Rkc)
    }
}

/// Linear solver for the velocity system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Sparse Cholesky (faer) with symbolic reuse, kept exact by rank-one up/downdates of the
    /// factor for every contact made or broken.
    Direct,
    /// Conjugate gradient, warm-started, preconditioned by a stale Cholesky factor.
    Cg,
}

/// How the initial configuration is made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Uniformly random positions from `seed` (overlaps relax in the first steps).
    #[default]
    Random,
    /// A configuration file (see [`crate::config::Configuration`]), e.g. another run's end.
    File(String),
}

/// One job's description as written by a person: every field is a key of the scene file.
///
/// Units: lengths in small radii, time in b/k, stress in k (2D). See the README's scene reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Packing fraction φ = Σπr²/(LₓL_y); allowed (0, 1.5]. Default 0.85.
    pub phi: f64,
    /// Number of bubbles; when absent it follows from φ and `box_size`. Allowed ≥ 2.
    pub n: Option<u64>,
    /// Requested box width Lₓ before fine-tuning to exact φ (small radii). Default 75.
    pub box_size: f64,
    /// L_y / Lₓ. Default 1 (square box as in the thesis); allowed [0.1, 10].
    pub aspect: f64,
    /// Large/small radius ratio. Default 1.4; allowed [1, 10].
    pub radius_ratio: f64,
    /// Fraction of small bubbles. Default 0.5; allowed [0, 1].
    pub small_fraction: f64,
    /// Spring constant k. Default 1 (the stress unit); allowed (0, 1e6].
    pub k: f64,
    /// Viscous constant b. Default 1 (with k sets the time unit); allowed (0, 1e6].
    pub b: f64,
    /// Imposed strain rate γ̇ (1/time); 0 means relaxation without shear. Allowed [0, 1].
    pub shear_rate: f64,
    /// Total strain to run when γ̇ > 0. Default 20 (thesis §2.3); allowed (0, 1e6].
    pub strain: f64,
    /// Time to run when γ̇ = 0 (b/k units). Required then, refused otherwise.
    pub duration: Option<f64>,
    /// Dissipation model. Default `durian`.
    pub dissipation: Dissipation,
    /// Time-stepping scheme. Default `euler`.
    pub integrator: Integrator,
    /// Time step, in the units of `duration` (b/k when k = b = 1). Default: min(Δt₀, 10⁻³/γ̇)
    /// with Δt₀ = 1·b/k for the full model (either integrator), 0.1·b/k for forward Euler with
    /// mean-field or overlap drag. Forward Euler is refused when Δt·k/b exceeds its stability
    /// bound, unless `force = true`.
    pub dt: Option<f64>,
    /// Local error tolerance of the adaptive integrators: the estimated root-mean-square
    /// position error of one step, as a fraction of the RMS contact overlap at its start (so it
    /// means the same resolution of forces at every density and rate). Only with an adaptive
    /// `integrator`; default [`DEFAULT_DT_TOL`]; allowed [1e-6, 1].
    pub dt_tol: Option<f64>,
    /// Longest step of the adaptive integrators (b/k units). Only with `integrator = "rkc"` or
    /// `"adaptive_implicit"`; default 10⁻³ strain per step (10⁻³/γ̇), 10⁶ without shear; (0, 1e9].
    pub dt_max: Option<f64>,
    /// Velocity solver (full model only). Default `direct`.
    pub solver: SolverKind,
    /// Relative residual tolerance of CG; only with `solver = "cg"`. Default 1e-10; (0, 1e-2].
    pub cg_tol: Option<f64>,
    /// Regularizing drag ε·b toward the affine flow that pins floating clusters and rattlers.
    /// Default 1e-6; allowed (0, 1e-2].
    pub epsilon: f64,
    /// Strain between samples. Default 2/3 % (thesis §2.3); allowed (0, strain].
    pub sample_strain: f64,
    /// Time between samples when γ̇ = 0. Default 1.
    pub sample_time: f64,
    /// Strain units excluded from averages by `collect`. Default 1.5; allowed [0, strain).
    pub transient: f64,
    /// Seed of the initial configuration.
    pub seed: u64,
    /// Initial configuration: `random` or `{ file = "path.json" }`.
    pub init: Init,
    /// Verlet skin (small radii). Default 0.6; allowed (0, 5].
    pub skin: f64,
    /// Largest overlap δ/r_small before the job is declared diverged. Default 1.0.
    pub max_overlap: f64,
    /// Run forward Euler above its stability bound (divergence is then detected, not prevented).
    pub force: bool,
    /// Exponent α of the overlap-dependent drag (`dissipation = "overlap"` only). Default 0.5;
    /// allowed [0, 2]; α = 0 is the constant-b Durian model.
    pub drag_exponent: f64,
    /// Reference overlap δ₀ at which the overlap-dependent drag equals b. Default 0.1; (0, 1].
    pub drag_overlap_ref: f64,
    /// Strain between measurements of the lane velocity correlation C(y) (thesis Eq. 2.9);
    /// absent: not measured. Allowed (0, strain].
    pub corr_every: Option<f64>,
    /// Width of the stream-wise lanes of C(y) along x (small radii). Default 2; (0, lx].
    pub corr_lane_width: f64,
    /// Bin width of C(y) along y (small radii). Default 0.25; (0, ly/2].
    pub corr_bin: f64,
    /// Strain between samples of the contact relative-velocity distribution (thesis Fig. 2.6);
    /// absent: not measured. Allowed (0, strain].
    pub dv_every: Option<f64>,
    /// Logarithmic bins per decade of the Δv histograms. Default 10; [1, 100].
    pub dv_bins_per_decade: u32,
    /// Lower edge of the Δv histograms (k·r_s/b units). Default 1e-9; (0, dv_max).
    pub dv_min: f64,
    /// Upper edge of the Δv histograms. Default 10.
    pub dv_max: f64,
    /// Strain between configuration snapshots (positions, radii, velocities, in the init-file
    /// format); absent: none. Allowed (0, strain].
    pub snapshot_every: Option<f64>,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            phi: 0.85,
            n: None,
            box_size: 75.0,
            aspect: 1.0,
            radius_ratio: 1.4,
            small_fraction: 0.5,
            k: 1.0,
            b: 1.0,
            shear_rate: 1e-3,
            strain: 20.0,
            duration: None,
            dissipation: Dissipation::Durian,
            integrator: Integrator::Euler,
            dt: None,
            dt_tol: None,
            dt_max: None,
            solver: SolverKind::Direct,
            cg_tol: None,
            epsilon: 1e-6,
            sample_strain: 2.0 / 300.0,
            sample_time: 1.0,
            transient: 1.5,
            seed: 1,
            init: Init::Random,
            skin: 0.6,
            max_overlap: 1.0,
            force: false,
            drag_exponent: 0.5,
            drag_overlap_ref: 0.1,
            corr_every: None,
            corr_lane_width: 2.0,
            corr_bin: 0.25,
            dv_every: None,
            dv_bins_per_decade: 10,
            dv_min: 1e-9,
            dv_max: 10.0,
            snapshot_every: None,
        }
    }
}

/// One documented scene key: what `durian scene --explain` prints and the README lists.
#[derive(Clone, Copy, Debug)]
pub struct KeyDoc {
    /// The key.
    pub key: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its default.
    pub default: &'static str,
    /// Allowed values.
    pub allowed: &'static str,
    /// What it does.
    pub effect: &'static str,
}

const fn kd(
    key: &'static str,
    unit: &'static str,
    default: &'static str,
    allowed: &'static str,
    effect: &'static str,
) -> KeyDoc {
    KeyDoc {
        key,
        unit,
        default,
        allowed,
        effect,
    }
}

/// The scene reference: every key a scene accepts, in file order.
pub const SCENE_REFERENCE: &[KeyDoc] = &[
    kd(
        "phi",
        "1",
        "0.85",
        "(0, 1.5]",
        "packing fraction, exact after box fine-tuning",
    ),
    kd(
        "n",
        "1",
        "from phi and box_size",
        "[2, 1e7]",
        "number of bubbles; then the box follows from phi",
    ),
    kd(
        "box_size",
        "r_s",
        "75",
        "(0, 1e5]",
        "requested box width before fine-tuning; box > 4 large radii",
    ),
    kd("aspect", "1", "1", "[0.1, 10]", "Ly / Lx"),
    kd(
        "radius_ratio",
        "1",
        "1.4",
        "[1, 10]",
        "large / small radius",
    ),
    kd(
        "small_fraction",
        "1",
        "0.5",
        "[0, 1]",
        "fraction of small bubbles",
    ),
    kd("k", "k", "1", "(0, 1e6]", "spring constant (stress unit)"),
    kd(
        "b",
        "b",
        "1",
        "(0, 1e6]",
        "drag constant (with k: time unit b/k)",
    ),
    kd(
        "shear_rate",
        "k/b",
        "1e-3",
        "[0, 1]",
        "imposed strain rate; 0 = relaxation, needs duration",
    ),
    kd(
        "strain",
        "1",
        "20",
        "(0, 1e6]",
        "strain to run when shear_rate > 0",
    ),
    kd(
        "duration",
        "b/k",
        "none",
        "(0, 1e9]; only with shear_rate = 0",
        "time to run without shear",
    ),
    kd(
        "dissipation",
        "-",
        "durian",
        "durian | mean_field | overlap",
        "viscous force model",
    ),
    kd(
        "integrator",
        "-",
        "euler",
        "euler | implicit | rkc | adaptive_implicit",
        "time stepping",
    ),
    kd(
        "dt",
        "b/k",
        "min(dt0, 1e-3/shear_rate); dt0 = 1 (durian; implicit), 0.1 (euler with mean_field or overlap)",
        "(0, 1e3]; euler <= 1.0 (durian, overlap), <= 0.15 (mean_field) unless force",
        "time step (adaptive: the first step)",
    ),
    kd(
        "dt_tol",
        "RMS overlap",
        "0.1 with rkc or adaptive_implicit",
        "[1e-6, 1]; only with integrator = rkc or adaptive_implicit",
        "largest estimated RMS position error of one step, relative to the RMS overlap",
    ),
    kd(
        "dt_max",
        "b/k",
        "1e-3/shear_rate with rkc or adaptive_implicit (1e6 without shear)",
        "(0, 1e9]; only with integrator = rkc or adaptive_implicit",
        "longest adaptive step",
    ),
    kd("solver", "-", "direct", "direct | cg", "velocity solver"),
    kd(
        "cg_tol",
        "1",
        "1e-10 with cg",
        "(0, 1e-2]; only with solver = cg",
        "CG relative residual",
    ),
    kd(
        "epsilon",
        "b",
        "1e-6",
        "(0, 1e-2]",
        "regularizing drag toward the affine flow (rattlers, floating clusters)",
    ),
    kd(
        "sample_strain",
        "1",
        "2/3 %",
        "(0, strain]",
        "strain between time-series samples",
    ),
    kd(
        "sample_time",
        "b/k",
        "1",
        "(0, 1e9]",
        "time between samples when shear_rate = 0",
    ),
    kd(
        "transient",
        "1",
        "1.5",
        "[0, 1e6]",
        "strain excluded from averages by collect",
    ),
    kd("seed", "-", "1", "u64", "random initial positions"),
    kd(
        "init",
        "-",
        "random",
        "random | { file = \"path\" }",
        "initial configuration",
    ),
    kd("skin", "r_s", "0.6", "(0, 5]", "Verlet skin (cost only)"),
    kd(
        "max_overlap",
        "r_s",
        "1.0",
        "(0, 2 radius_ratio]",
        "overlap at which the job is declared diverged",
    ),
    kd(
        "force",
        "-",
        "false",
        "bool",
        "allow forward Euler above its stability bound",
    ),
    kd(
        "drag_exponent",
        "1",
        "0.5",
        "[0, 2]",
        "alpha of b_ij = b (delta/delta0)^alpha (overlap only)",
    ),
    kd(
        "drag_overlap_ref",
        "r_s",
        "0.1",
        "(0, 1]",
        "delta0 where the overlap drag equals b",
    ),
    kd(
        "corr_every",
        "1",
        "off",
        "(0, strain]",
        "strain between C(y) measurements (corr.parquet)",
    ),
    kd(
        "corr_lane_width",
        "r_s",
        "2",
        "(0, lx]",
        "width of the stream-wise lanes of C(y)",
    ),
    kd("corr_bin", "r_s", "0.25", "(0, ly/2]", "bin width of C(y)"),
    kd(
        "dv_every",
        "1",
        "off",
        "(0, strain]",
        "strain between contact dv samples (dv_hist.parquet)",
    ),
    kd(
        "dv_bins_per_decade",
        "1",
        "10",
        "[1, 100]",
        "log bins per decade of the dv histograms",
    ),
    kd(
        "dv_min",
        "k r_s/b",
        "1e-9",
        "(0, dv_max)",
        "lower edge of the dv histograms",
    ),
    kd(
        "dv_max",
        "k r_s/b",
        "10",
        "(dv_min, 1e6], <= 30 decades",
        "upper edge of the dv histograms",
    ),
    kd(
        "snapshot_every",
        "1",
        "off",
        "(0, strain]",
        "strain between configuration snapshots (snapshots/)",
    ),
];

/// Every key a scene accepts, for unknown-key suggestions (the keys of [`SCENE_REFERENCE`]).
pub const SCENE_KEYS: &[&str] = &[
    "phi",
    "n",
    "box_size",
    "aspect",
    "radius_ratio",
    "small_fraction",
    "k",
    "b",
    "shear_rate",
    "strain",
    "duration",
    "dissipation",
    "integrator",
    "dt",
    "dt_tol",
    "dt_max",
    "solver",
    "cg_tol",
    "epsilon",
    "sample_strain",
    "sample_time",
    "transient",
    "seed",
    "init",
    "skin",
    "max_overlap",
    "force",
    "drag_exponent",
    "drag_overlap_ref",
    "corr_every",
    "corr_lane_width",
    "corr_bin",
    "dv_every",
    "dv_bins_per_decade",
    "dv_min",
    "dv_max",
    "snapshot_every",
];

fn scene_keys() -> impl Iterator<Item = &'static str> {
    SCENE_KEYS.iter().copied()
}

/// Forward Euler's largest allowed Δt·k/b for the full model: the linear bound is 2, and dense
/// sheared packings were measured to blow up from 1.3 (shared/SOLVER-NOTES.md).
pub const EULER_DT_MAX_DURIAN: f64 = 1.0;
/// Forward Euler's largest allowed Δt·k/b for mean field: a bubble with z contacts has stiffness
/// up to ~2zk against drag b, so z = 6–8 gives a linear bound near 0.15–0.25.
pub const EULER_DT_MAX_MEAN_FIELD: f64 = 0.15;

/// Default Δt·k/b of the full model (forward Euler, Durian drag) at low shear rates: its
/// stability bound. The accuracy map (README "Accuracy versus cost") found its systematic error
/// in ⟨σᵉxy⟩ within 1 % of Δt = 0.1 at φ = 0.80, 0.8424 and 0.87 (γ̇ = 1e-3, ±0.5 %).
pub const DEFAULT_DT_DURIAN: f64 = 1.0;
/// Default Δt·k/b where no accuracy map was made (mean field, overlap drag): a tenth of the
/// relaxation time, inside both stability bounds.
pub const DEFAULT_DT_UNMAPPED: f64 = 0.1;
/// Largest default strain per step: at γ̇ = 0.1 a step of 2 % strain shifted ⟨σᵉxy⟩ by 4 % and
/// 5 % diverged, while 0.1 % agreed with 0.2 % within noise (README "Accuracy versus cost").
pub const DEFAULT_STRAIN_PER_STEP: f64 = 1e-3;
/// Default `dt_tol` of the adaptive integrators (fraction of the RMS overlap per step).
pub const DEFAULT_DT_TOL: f64 = 0.1;
/// Default `dt_max` of the adaptive integrator without shear (b/k).
pub const DEFAULT_DT_MAX_UNSHEARED: f64 = 1e6;

/// Why a scene was refused. Every variant names the key and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// A key no scene has.
    #[error("unknown scene key `{key}`{}", suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default())]
    UnknownKey {
        /// The offending key.
        key: String,
        /// The nearest valid key, if any is close.
        suggestion: Option<String>,
    },
    /// A value outside its range (or not finite).
    #[error("scene key `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The key.
        key: &'static str,
        /// The value given, printed.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// Keys that contradict each other.
    #[error("scene keys contradict: {0}")]
    Contradiction(String),
    /// The file could not be parsed (wrong type, syntax).
    #[error("scene could not be parsed: {0}")]
    Parse(String),
}

/// Converts a TOML scene table to JSON, refusing what JSON cannot hold: a NaN or infinity would
/// become `null` and silently mean "default" for an optional key.
pub fn table_to_json(table: &toml::Table) -> Result<serde_json::Value, SceneError> {
    fn finite(key: &str, v: &toml::Value) -> Result<(), SceneError> {
        match v {
            toml::Value::Float(x) if !x.is_finite() => Err(SceneError::Parse(format!(
                "key `{key}` = {x}: not a finite number"
            ))),
            toml::Value::Datetime(_) => Err(SceneError::Parse(format!(
                "key `{key}`: a date is not a scene value"
            ))),
            toml::Value::Array(a) => a.iter().try_for_each(|v| finite(key, v)),
            toml::Value::Table(t) => t.values().try_for_each(|v| finite(key, v)),
            _ => Ok(()),
        }
    }
    for (k, v) in table {
        finite(k, v)?;
    }
    serde_json::to_value(table).map_err(|e| SceneError::Parse(e.to_string()))
}

/// Edit distance, for "did you mean" on unknown keys.
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The valid key nearest to `key`, when it is plausibly a typo.
pub fn suggest_key(key: &str) -> Option<String> {
    scene_keys()
        .map(|k| (levenshtein(key, k), k))
        .min()
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .map(|(_, k)| k.to_string())
}

/// Most steps a scene may ask for: 10¹² steps are decades of CPU time at any N, so a scene
/// beyond it (γ̇ = 10⁻³²⁰ is inside `shear_rate`'s range) is a mistake, refused before it hangs.
pub const MAX_STEPS: f64 = 1e12;

/// A number as a person reads it in a message: `1e300`, not 301 digits.
fn short(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-5..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn check(key: &'static str, v: f64, ok: bool, allowed: &str) -> Result<(), SceneError> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(SceneError::OutOfRange {
            key,
            value: short(v),
            allowed: allowed.to_string(),
        })
    }
}

impl Scene {
    /// Parses a scene from a JSON object, refusing unknown keys by name, then validates it.
    pub fn from_json_value(value: serde_json::Value) -> Result<Scene, SceneError> {
        if let serde_json::Value::Object(map) = &value {
            for key in map.keys() {
                if !scene_keys().any(|k| k == key) {
                    return Err(SceneError::UnknownKey {
                        key: key.clone(),
                        suggestion: suggest_key(key),
                    });
                }
            }
        } else {
            return Err(SceneError::Parse("a scene must be a table of keys".into()));
        }
        let scene: Scene = serde_json::from_value(value.clone()).map_err(|e| {
            // serde's message names the type but not the key: find the key by trying each alone.
            if let serde_json::Value::Object(map) = &value {
                for (k, v) in map {
                    let mut base = serde_json::to_value(Scene::default()).expect("serializes");
                    base[k] = v.clone();
                    if let Err(e1) = serde_json::from_value::<Scene>(base) {
                        return SceneError::Parse(format!("key `{k}` = {v}: {e1}"));
                    }
                }
            }
            SceneError::Parse(e.to_string())
        })?;
        scene.validate()?;
        Ok(scene)
    }

    /// Parses a scene from TOML text (a flat table, or one under `[scene]`), then validates it.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            SceneError::Parse(format!(
                "invalid TOML at {}",
                crate::input::toml_error(text, &e)
            ))
        })?;
        let table = match table.get("scene") {
            Some(toml::Value::Table(t)) if table.len() == 1 => t.clone(),
            _ => table,
        };
        Scene::from_json_value(table_to_json(&table)?)
    }

    /// Checks every key against its allowed range and the keys against each other.
    pub fn validate(&self) -> Result<(), SceneError> {
        check(
            "phi",
            self.phi,
            self.phi > 0.0 && self.phi <= 1.5,
            "(0, 1.5]",
        )?;
        if let Some(n) = self.n {
            if !(2..=10_000_000).contains(&n) {
                return Err(SceneError::OutOfRange {
                    key: "n",
                    value: n.to_string(),
                    allowed: "[2, 10^7]".into(),
                });
            }
        }
        check(
            "box_size",
            self.box_size,
            self.box_size > 0.0 && self.box_size <= 1e5,
            "(0, 1e5]",
        )?;
        check(
            "aspect",
            self.aspect,
            (0.1..=10.0).contains(&self.aspect),
            "[0.1, 10]",
        )?;
        check(
            "radius_ratio",
            self.radius_ratio,
            (1.0..=10.0).contains(&self.radius_ratio),
            "[1, 10]",
        )?;
        check(
            "small_fraction",
            self.small_fraction,
            (0.0..=1.0).contains(&self.small_fraction),
            "[0, 1]",
        )?;
        check("k", self.k, self.k > 0.0 && self.k <= 1e6, "(0, 1e6]")?;
        check("b", self.b, self.b > 0.0 && self.b <= 1e6, "(0, 1e6]")?;
        check(
            "shear_rate",
            self.shear_rate,
            (0.0..=1.0).contains(&self.shear_rate),
            "[0, 1] (1/time, time unit b/k)",
        )?;
        check(
            "strain",
            self.strain,
            self.strain > 0.0 && self.strain <= 1e6,
            "(0, 1e6]",
        )?;
        match (self.shear_rate == 0.0, self.duration) {
            (true, None) => {
                return Err(SceneError::Contradiction(
                    "`shear_rate` = 0 needs `duration` (time to relax, b/k units)".into(),
                ))
            }
            (false, Some(_)) => return Err(SceneError::Contradiction(
                "`duration` is only for `shear_rate` = 0; with shear the run length is `strain`"
                    .into(),
            )),
            (true, Some(d)) => check("duration", d, d > 0.0 && d <= 1e9, "(0, 1e9]")?,
            _ => {}
        }
        check(
            "epsilon",
            self.epsilon,
            self.epsilon > 0.0 && self.epsilon <= 1e-2,
            "(0, 1e-2] (fraction of b)",
        )?;
        check(
            "sample_strain",
            self.sample_strain,
            self.sample_strain > 0.0 && self.sample_strain <= self.strain,
            "(0, strain]",
        )?;
        check(
            "sample_time",
            self.sample_time,
            self.sample_time > 0.0 && self.sample_time <= 1e9,
            "(0, 1e9]",
        )?;
        check(
            "transient",
            self.transient,
            self.transient >= 0.0 && self.transient <= 1e6,
            "[0, 1e6] (collect flags a transient that leaves too little strain)",
        )?;
        check(
            "skin",
            self.skin,
            self.skin > 0.0 && self.skin <= 5.0,
            "(0, 5]",
        )?;
        check(
            "max_overlap",
            self.max_overlap,
            self.max_overlap > 0.0 && self.max_overlap <= 2.0 * self.radius_ratio,
            "(0, 2·radius_ratio]",
        )?;
        check(
            "drag_exponent",
            self.drag_exponent,
            (0.0..=2.0).contains(&self.drag_exponent),
            "[0, 2]",
        )?;
        check(
            "drag_overlap_ref",
            self.drag_overlap_ref,
            self.drag_overlap_ref > 0.0 && self.drag_overlap_ref <= 1.0,
            "(0, 1]",
        )?;
        let span = if self.shear_rate > 0.0 {
            self.strain
        } else {
            f64::INFINITY
        };
        for (key, v) in [
            ("corr_every", self.corr_every),
            ("dv_every", self.dv_every),
            ("snapshot_every", self.snapshot_every),
        ] {
            if let Some(v) = v {
                if self.shear_rate == 0.0 {
                    return Err(SceneError::Contradiction(format!(
                        "`{key}` is a strain interval, but `shear_rate` = 0"
                    )));
                }
                check(key, v, v > 0.0 && v <= span, "(0, strain]")?;
            }
        }
        check(
            "corr_lane_width",
            self.corr_lane_width,
            self.corr_lane_width > 0.0 && self.corr_lane_width <= 1e5,
            "(0, lx]",
        )?;
        check(
            "corr_bin",
            self.corr_bin,
            self.corr_bin > 0.0 && self.corr_bin <= 1e5,
            "(0, ly/2]",
        )?;
        if !(1..=100).contains(&self.dv_bins_per_decade) {
            return Err(SceneError::OutOfRange {
                key: "dv_bins_per_decade",
                value: self.dv_bins_per_decade.to_string(),
                allowed: "[1, 100]".into(),
            });
        }
        check(
            "dv_min",
            self.dv_min,
            self.dv_min > 0.0 && self.dv_min < self.dv_max,
            "(0, dv_max)",
        )?;
        check(
            "dv_max",
            self.dv_max,
            self.dv_max > self.dv_min
                && self.dv_max <= 1e6
                && (self.dv_max / self.dv_min).log10() <= 30.0,
            "(dv_min, 1e6], at most 30 decades",
        )?;
        if let Some(tol) = self.cg_tol {
            if self.solver != SolverKind::Cg {
                return Err(SceneError::Contradiction(
                    "`cg_tol` is given but `solver` is not \"cg\"; drop it or set solver = \"cg\""
                        .into(),
                ));
            }
            check("cg_tol", tol, tol > 0.0 && tol <= 1e-2, "(0, 1e-2]")?;
        }
        for (key, v) in [("dt_tol", self.dt_tol), ("dt_max", self.dt_max)] {
            if v.is_some() && !self.integrator.is_adaptive() {
                return Err(SceneError::Contradiction(format!(
                    "`{key}` is given but `integrator` is not adaptive; drop it or set integrator = \"rkc\" (or \"adaptive_implicit\")"
                )));
            }
        }
        if let Some(tol) = self.dt_tol {
            check(
                "dt_tol",
                tol,
                (1e-6..=1.0).contains(&tol),
                "[1e-6, 1] (fraction of the RMS overlap)",
            )?;
        }
        if let Some(m) = self.dt_max {
            check("dt_max", m, m > 0.0 && m <= 1e9, "(0, 1e9] (b/k units)")?;
        }
        if let Some(dt) = self.dt {
            check("dt", dt, dt > 0.0 && dt <= 1e3, "(0, 1e3] (b/k units)")?;
            if self.integrator == Integrator::Euler && !self.force {
                let bound = self.euler_dt_bound();
                if dt * self.k / self.b > bound {
                    return Err(SceneError::OutOfRange {
                        key: "dt",
                        value: format!("{dt}"),
                        allowed: format!(
                            "(0, {}] for forward Euler with {:?} dissipation (stability bound); \
                             use integrator = \"implicit\" or force = true",
                            bound * self.b / self.k,
                            self.dissipation
                        ),
                    });
                }
            }
        }
        self.check_step_count()
    }

    /// Refuses a run longer than [`MAX_STEPS`], naming the key that makes it long: `dt` when
    /// given, else `shear_rate` (sheared) or `duration`. Computed in floating point, where an
    /// overflow is infinity and refused, never a wrapped integer.
    fn check_step_count(&self) -> Result<(), SceneError> {
        let dt = self.time_step();
        let (end, what) = match self.duration {
            Some(d) if self.shear_rate == 0.0 => {
                (d, format!("duration / dt = {} / {}", short(d), short(dt)))
            }
            _ => (
                self.strain / self.shear_rate,
                format!(
                    "strain / (shear_rate · dt) = {} / ({} · {})",
                    short(self.strain),
                    short(self.shear_rate),
                    short(dt)
                ),
            ),
        };
        let steps = end / dt;
        if steps <= MAX_STEPS {
            return Ok(());
        }
        let (key, value) = match (self.dt, self.shear_rate > 0.0) {
            (Some(dt), _) => ("dt", dt),
            (None, true) => ("shear_rate", self.shear_rate),
            (None, false) => ("duration", end),
        };
        Err(SceneError::OutOfRange {
            key,
            value: short(value),
            allowed: format!(
                "a run of at most {MAX_STEPS:e} steps; {what} = {} steps",
                short(steps)
            ),
        })
    }

    /// The drag coefficient of a contact with overlap δ under this scene's dissipation model:
    /// b (Durian), 0 (mean field: its drag acts on the background fluid), b·(δ/δ₀)^α (overlap).
    pub fn drag_law(&self) -> impl Fn(f64) -> f64 + Copy {
        let (b, alpha, d0, dissipation) = (
            self.b,
            self.drag_exponent,
            self.drag_overlap_ref,
            self.dissipation,
        );
        move |delta: f64| match dissipation {
            Dissipation::Durian => b,
            Dissipation::MeanField => 0.0,
            Dissipation::Overlap => b * (delta / d0).powf(alpha),
        }
    }

    /// Forward Euler's stability bound on Δt·k/b for this scene's dissipation model.
    pub fn euler_dt_bound(&self) -> f64 {
        match self.dissipation {
            // The overlap drag is weaker than b below δ₀, which stiffens the explicit step.
            Dissipation::Durian | Dissipation::Overlap => EULER_DT_MAX_DURIAN,
            Dissipation::MeanField => EULER_DT_MAX_MEAN_FIELD,
        }
    }

    /// The time step: `dt` if given, else the integrator's default in b/k units. `dt` is in the
    /// same time units as `duration` and 1/`shear_rate`, so resolving twice changes nothing.
    pub fn time_step(&self) -> f64 {
        self.dt.unwrap_or_else(|| {
            let relax = match (self.integrator, self.dissipation) {
                (Integrator::Euler, Dissipation::Durian) => DEFAULT_DT_DURIAN,
                (Integrator::Euler, _) => DEFAULT_DT_UNMAPPED,
                (Integrator::Implicit | Integrator::AdaptiveImplicit | Integrator::Rkc, _) => {
                    DEFAULT_DT_DURIAN
                }
            } * self.b
                / self.k;
            if self.shear_rate > 0.0 {
                relax.min(DEFAULT_STRAIN_PER_STEP / self.shear_rate)
            } else {
                relax
            }
        })
    }

    /// The adaptive integrator's longest step: `dt_max`, else 10⁻³ strain per step.
    pub fn adaptive_dt_max(&self) -> f64 {
        self.dt_max.unwrap_or(if self.shear_rate > 0.0 {
            DEFAULT_STRAIN_PER_STEP / self.shear_rate
        } else {
            DEFAULT_DT_MAX_UNSHEARED * self.b / self.k
        })
    }

    /// Writes the defaults that depend on other keys (`dt`, `cg_tol`) into the scene, so the
    /// resolved scene (and the job id hashed from it) says what was run.
    pub fn make_defaults_explicit(&mut self) {
        self.dt = Some(self.time_step());
        if self.integrator.is_adaptive() {
            self.dt_tol = Some(self.dt_tol.unwrap_or(DEFAULT_DT_TOL));
            self.dt_max = Some(self.adaptive_dt_max());
        }
        if self.solver == SolverKind::Cg && self.cg_tol.is_none() {
            self.cg_tol = Some(1e-10);
        }
    }

    /// Resolves derived quantities: bubble counts, the box fine-tuned to exact φ, the time step.
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        self.validate()?;
        let r_small = 1.0;
        let r_large = self.radius_ratio;
        let area_mean = std::f64::consts::PI
            * (self.small_fraction * r_small * r_small
                + (1.0 - self.small_fraction) * r_large * r_large);
        let n = match self.n {
            Some(n) => n,
            None => {
                let n =
                    (self.phi * self.box_size * self.box_size * self.aspect / area_mean).round();
                if n < 2.0 {
                    return Err(SceneError::OutOfRange {
                        key: "box_size",
                        value: format!("{}", self.box_size),
                        allowed: format!(
                            "large enough to hold at least 2 bubbles at phi = {} (got {n})",
                            self.phi
                        ),
                    });
                }
                if n > 1e7 {
                    return Err(SceneError::OutOfRange {
                        key: "box_size",
                        value: format!("{}", self.box_size),
                        allowed: "at most 10^7 bubbles".into(),
                    });
                }
                n as u64
            }
        };
        let mut n_small = ((n as f64) * self.small_fraction).round() as u64;
        let mut n_large = n - n_small;
        let bubble_area = std::f64::consts::PI
            * (n_small as f64 * r_small * r_small + n_large as f64 * r_large * r_large);
        let mut lx = (bubble_area / (self.phi * self.aspect)).sqrt();
        let mut ly = lx * self.aspect;
        if let Init::File(path) = &self.init {
            // The file fixes N, the radii and the box; the scene must agree on φ.
            let c = crate::config::Configuration::load(std::path::Path::new(path))
                .map_err(|e| SceneError::Parse(e.to_string()))?;
            let phi = c.phi();
            if (phi - self.phi).abs() > 1e-6 * self.phi {
                return Err(SceneError::Contradiction(format!(
                    "`phi` = {} but the configuration `init` = {path} has phi = {phi:.9}; set phi to that",
                    self.phi
                )));
            }
            n_small = c.r.iter().filter(|r| (**r - r_small).abs() < 1e-12).count() as u64;
            n_large = c.r.len() as u64 - n_small;
            lx = c.lx;
            ly = c.ly;
        }
        let n = n_small + n_large;
        let min_box = 4.0 * r_large;
        if lx <= min_box || ly <= min_box {
            return Err(SceneError::OutOfRange {
                key: "phi",
                value: format!("{}", self.phi),
                allowed: format!(
                    "small enough that the box ({lx:.3} x {ly:.3}) exceeds four large radii ({min_box}); \
                     add bubbles (`n`, `box_size`) or lower `phi`"
                ),
            });
        }
        if self.corr_every.is_some() && (self.corr_lane_width > lx || self.corr_bin > ly / 2.0) {
            return Err(SceneError::OutOfRange {
                key: "corr_lane_width",
                value: format!("{} (corr_bin {})", self.corr_lane_width, self.corr_bin),
                allowed: format!(
                    "corr_lane_width <= lx = {lx:.3} and corr_bin <= ly/2 = {:.3}",
                    ly / 2.0
                ),
            });
        }
        let dt = self.time_step();
        let mut scene = self.clone();
        scene.n = Some(n);
        scene.make_defaults_explicit();
        Ok(ResolvedScene {
            scene,
            n_small: n_small as usize,
            n_large: n_large as usize,
            lx,
            ly,
            r_small,
            r_large,
            dt,
        })
    }
}

/// A validated scene with every derived quantity fixed; the input of a [`crate::Simulation`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedScene {
    /// The scene with defaults filled in (`n`, `dt`, `cg_tol` made explicit).
    pub scene: Scene,
    /// Number of small bubbles.
    pub n_small: usize,
    /// Number of large bubbles.
    pub n_large: usize,
    /// Box width along the gradient direction x (small radii), fine-tuned for exact φ.
    pub lx: f64,
    /// Box height along the flow direction y (small radii).
    pub ly: f64,
    /// Small radius (the length unit, 1).
    pub r_small: f64,
    /// Large radius.
    pub r_large: f64,
    /// Time step in b/k units.
    pub dt: f64,
}

impl ResolvedScene {
    /// Total number of bubbles.
    pub fn n(&self) -> usize {
        self.n_small + self.n_large
    }

    /// Whether the job ends by strain (sheared) or by time (γ̇ = 0).
    pub fn end_time(&self) -> f64 {
        match self.scene.duration {
            Some(d) => d,
            None => self.scene.strain / self.scene.shear_rate,
        }
    }

    /// The flat JSON written as `scene.json`: every scene key resolved, plus derived quantities.
    pub fn to_flat_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.scene).expect("scene serializes");
        let map = v.as_object_mut().expect("scene is an object");
        map.insert("n_small".into(), self.n_small.into());
        map.insert("n_large".into(), self.n_large.into());
        map.insert("lx".into(), self.lx.into());
        map.insert("ly".into(), self.ly.into());
        v
    }

    /// Canonical text of the physical content: equal scenes give equal text (a job's identity).
    pub fn canonical_json(&self) -> String {
        // serde_json maps are BTreeMaps here (no preserve_order), so keys come out sorted.
        serde_json::to_string(&self.to_flat_json()).expect("scene serializes")
    }
}

impl fmt::Display for ResolvedScene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "phi={} N={} box={:.4}x{:.4} shear_rate={:e} {:?}/{:?}/{:?} dt={}",
            self.scene.phi,
            self.n(),
            self.lx,
            self.ly,
            self.scene.shear_rate,
            self.scene.dissipation,
            self.scene.integrator,
            self.scene.solver,
            self.dt
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_time_step_is_the_stability_bound_capped_by_strain_per_step() {
        let at = |shear_rate: f64, dissipation: Dissipation, k: f64| {
            Scene {
                shear_rate,
                dissipation,
                k,
                ..Scene::default()
            }
            .time_step()
        };
        assert_eq!(at(1e-5, Dissipation::Durian, 1.0), 1.0);
        assert_eq!(at(0.0, Dissipation::Durian, 1.0), 1.0);
        // No φ dependence: below jamming (φ = 0.80) the map found Δt = 1 within 1 % as well.
        let unjammed = Scene {
            phi: 0.80,
            ..Scene::default()
        };
        assert_eq!(unjammed.time_step(), 1.0);
        assert_eq!(at(1e-1, Dissipation::Durian, 1.0), 1e-3 / 1e-1);
        // k = 4 makes the relaxation time b/k four times shorter.
        assert_eq!(at(1e-5, Dissipation::Durian, 4.0), 0.25);
        assert_eq!(at(1e-5, Dissipation::MeanField, 1.0), 0.1);
        assert_eq!(at(1e-5, Dissipation::Overlap, 1.0), 0.1);
        assert_eq!(at(1e-1, Dissipation::MeanField, 1.0), 1e-3 / 1e-1);
        // Every default passes validation: it never exceeds forward Euler's bound.
        for d in [
            Dissipation::Durian,
            Dissipation::MeanField,
            Dissipation::Overlap,
        ] {
            let mut s = Scene {
                dissipation: d,
                ..Scene::default()
            };
            s.make_defaults_explicit();
            assert!(s.validate().is_ok(), "{d:?}");
        }
    }

    #[test]
    fn reference_lists_exactly_the_serialized_keys() {
        let v = serde_json::to_value(Scene::default()).unwrap();
        let mut fields: Vec<&str> = v.as_object().unwrap().keys().map(|s| s.as_str()).collect();
        let mut documented: Vec<&str> = SCENE_REFERENCE.iter().map(|d| d.key).collect();
        assert_eq!(
            documented, SCENE_KEYS,
            "reference and key list in the same order"
        );
        fields.sort_unstable();
        documented.sort_unstable();
        assert_eq!(fields, documented);
    }

    #[test]
    fn runs_beyond_the_step_limit_are_refused_naming_the_key() {
        // Once a hang: 18446744073709551615 steps in `sweep plan`, `durian run` never ending.
        let e = Scene::from_toml_str("shear_rate = 1e-320\n").unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                e,
                SceneError::OutOfRange {
                    key: "shear_rate",
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("at most 1e12 steps") && msg.contains("= inf steps"),
            "{msg}"
        );
        let e = Scene::from_toml_str("shear_rate = 1e-9\nstrain = 1e6\ndt = 0.5\n").unwrap_err();
        assert!(matches!(e, SceneError::OutOfRange { key: "dt", .. }), "{e}");
        assert!(e.to_string().contains("= 2e15 steps"), "{e}");
        let e = Scene::from_toml_str("shear_rate = 0\nduration = 1e9\ndt = 1e-4\n").unwrap_err();
        assert!(matches!(e, SceneError::OutOfRange { key: "dt", .. }), "{e}");
        // 10^12 steps exactly is allowed; a long but reachable run is too.
        assert!(Scene::from_toml_str("shear_rate = 1e-6\nstrain = 1e6\n").is_ok());
        assert!(Scene::from_toml_str("shear_rate = 1e-7\nstrain = 10\n").is_ok());
    }

    #[test]
    fn big_values_print_short_in_messages() {
        let e = Scene::from_toml_str("k = 1e300\n").unwrap_err().to_string();
        assert!(e.contains("`k` = 1e300 is out of range"), "{e}");
    }

    #[test]
    fn unknown_keys_get_the_nearest_suggestion() {
        assert_eq!(suggest_key("shear_rat").as_deref(), Some("shear_rate"));
        assert_eq!(suggest_key("phii").as_deref(), Some("phi"));
        assert_eq!(suggest_key("zzzzzzzzzzzz"), None);
    }
}
