//! The scene: what one job simulates, parsed and validated, then resolved into derived quantities.
//!
//! Two tiers, as in ripgrep's `lowargs`/`hiargs`: [`Scene`] only parses (every key has a unit, a
//! default and an allowed range, checked by [`Scene::validate`]); [`ResolvedScene`] adds what
//! follows from it (bubble counts, the fine-tuned box, the time step) and its canonical JSON is
//! the job's identity. Nothing here allocates per step or is consulted inside the hot loop.
//!
//! This file owns the value types and parsing; `keys` is the one table of scene keys, `load`
//! the one input path from a file and `--set` overrides, `validate` the checks, `resolve` the
//! Δt rules and the derived quantities.

mod keys;
mod load;
mod resolve;
mod validate;

pub use keys::{
    keys_outside_id, reference_markdown, Allowed, IdRole, KeyDoc, Range, Scene, SCENE_KEYS,
    SCENE_REFERENCE,
};
pub use load::LoadError;
pub use resolve::*;
pub use validate::{MAX_JOB_BYTES, MAX_SNAPSHOTS, MAX_STEPS};

use serde::{Deserialize, Serialize};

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
    /// The default: `rkc` where the accuracy map showed it both within 1 % of forward Euler and
    /// cheaper (full Durian model, direct solver, no `dt` given,
    /// γ̇ ≤ [`RKC_RATE_MAX`](super::scene::RKC_RATE_MAX), and either
    /// γ̇ ≥ [`RKC_RATE_MIN`](super::scene::RKC_RATE_MIN) with
    /// φ ≥ [`RKC_PHI_MIN`](super::scene::RKC_PHI_MIN) or
    /// γ̇ ≥ [`RKC_SLOWEST_RATE`](super::scene::RKC_SLOWEST_RATE) with
    /// φ ≥ [`RKC_SLOWEST_PHI_MIN`](super::scene::RKC_SLOWEST_PHI_MIN)), forward Euler
    /// everywhere else. Resolved before a run, so job ids and `scene.json` name the integrator
    /// that ran.
    Auto,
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
    #[error("scene keys contradict: {text}")]
    Contradiction {
        /// The keys involved.
        keys: Vec<&'static str>,
        /// What contradicts what, and how to fix it.
        text: String,
    },
    /// One key's value has the wrong type or cannot be held (a NaN, a date).
    #[error("scene could not be parsed: key `{key}`{detail}")]
    BadValue {
        /// The key.
        key: String,
        /// What is wrong, starting with ` = value: ` or `: `.
        detail: String,
    },
    /// The input could not be parsed (syntax, not a table).
    #[error("scene could not be parsed: {0}")]
    Parse(String),
}

impl SceneError {
    /// The scene keys this error is about (none for a syntax error), so a caller can tell
    /// whether a key given on the command line is involved without reading the message.
    pub fn keys(&self) -> Vec<&str> {
        match self {
            SceneError::UnknownKey { key, .. } | SceneError::BadValue { key, .. } => vec![key],
            SceneError::OutOfRange { key, .. } => vec![key],
            SceneError::Contradiction { keys, .. } => keys.clone(),
            SceneError::Parse(_) => Vec::new(),
        }
    }
}

/// Converts a TOML scene table to JSON, refusing what JSON cannot hold: a NaN or infinity would
/// become `null` and silently mean "default" for an optional key.
pub fn table_to_json(table: &toml::Table) -> Result<serde_json::Value, SceneError> {
    fn finite(key: &str, v: &toml::Value) -> Result<(), SceneError> {
        match v {
            toml::Value::Float(x) if !x.is_finite() => Err(SceneError::BadValue {
                key: key.to_string(),
                detail: format!(" = {x}: not a finite number"),
            }),
            toml::Value::Datetime(_) => Err(SceneError::BadValue {
                key: key.to_string(),
                detail: ": a date is not a scene value".into(),
            }),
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

/// The valid key nearest to `key`, when it is plausibly a typo.
pub fn suggest_key(key: &str) -> Option<String> {
    SCENE_KEYS
        .iter()
        .copied()
        .map(|k| (strsim::levenshtein(key, k), k))
        .min()
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .map(|(_, k)| k.to_string())
}

/// The keys an override of `key` replaces because both set the system size: `n` and
/// `box_size` each other, and `init = { file = … }` (which brings its own box) `box_size`. A
/// scene gives one of them; `--set` of one drops the others.
pub fn size_partners(key: &str) -> &'static [&'static str] {
    match key {
        "n" => &["box_size"],
        "box_size" => &["n"],
        "init" => &["box_size"],
        _ => &[],
    }
}

impl Scene {
    /// Parses a scene from a JSON object, refusing unknown keys by name, then validates it.
    pub fn from_json_value(value: serde_json::Value) -> Result<Scene, SceneError> {
        if let serde_json::Value::Object(map) = &value {
            for key in map.keys() {
                if !SCENE_KEYS.iter().copied().any(|k| k == key) {
                    return Err(SceneError::UnknownKey {
                        key: key.clone(),
                        suggestion: suggest_key(key),
                    });
                }
            }
            // Keys that would silently override each other: refuse rather than pick one.
            if map.contains_key("n") && map.contains_key("box_size") {
                return Err(SceneError::Contradiction {
                    keys: vec!["n", "box_size"],
                    text: "`n` and `box_size` are both given, but with `n` the box follows from \
                           `phi`; drop one of them"
                        .into(),
                });
            }
            if map.get("init").is_some_and(|v| v.is_object()) && map.contains_key("box_size") {
                return Err(SceneError::Contradiction {
                    keys: vec!["init", "box_size"],
                    text: "`init` = { file = … } sets the box from the file, so `box_size` would \
                           be ignored; drop `box_size`"
                        .into(),
                });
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
                        return SceneError::BadValue {
                            key: k.clone(),
                            detail: format!(" = {v}: {e1}"),
                        };
                    }
                }
            }
            SceneError::Parse(e.to_string())
        })?;
        scene.validate()?;
        Ok(scene)
    }
}

#[cfg(test)]
mod tests {
    use super::keys::{cc, oc};
    use super::*;

    #[test]
    fn reference_lists_exactly_the_serialized_keys() {
        // `note` is only serialized when set.
        let noted = Scene {
            note: Some("x".into()),
            ..Scene::default()
        };
        let v = serde_json::to_value(noted).unwrap();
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
    fn unknown_keys_get_the_nearest_suggestion() {
        assert_eq!(suggest_key("shear_rat").as_deref(), Some("shear_rate"));
        assert_eq!(suggest_key("phii").as_deref(), Some("phi"));
        assert_eq!(suggest_key("zzzzzzzzzzzz"), None);
    }

    #[test]
    fn readme_scene_table_is_the_generated_reference() {
        let readme = include_str!("../../../../README.md");
        let start = "<!-- scene-reference: generated by `durian scene --markdown`; a test keeps it equal -->\n";
        let from = readme
            .find(start)
            .expect("README has the scene reference marker")
            + start.len();
        let to = readme[from..]
            .find("<!-- end of scene reference -->")
            .expect("README ends the scene reference")
            + from;
        assert_eq!(
            &readme[from..to],
            reference_markdown(),
            "README's scene table differs: paste `durian scene --markdown`"
        );
    }

    #[test]
    fn doc_ranges_are_the_checked_ranges() {
        assert_eq!(oc(0.0, 1.5).to_string(), "(0, 1.5]");
        assert_eq!(cc(0.0, 1e6).to_string(), "[0, 1e6]");
        assert_eq!(oc(0.0, 1e-2).to_string(), "(0, 1e-2]");
        let transient = SCENE_REFERENCE
            .iter()
            .find(|d| d.key == "transient")
            .unwrap();
        let r = transient.allowed.range().unwrap();
        assert!(r.contains(1e6) && !r.contains(1e6 * (1.0 + 1e-15)) && r.contains(0.0));
        assert_eq!(transient.id, IdRole::Outside);
    }
}
