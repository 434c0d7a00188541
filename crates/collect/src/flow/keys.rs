//! The swept keys: the scene keys whose value varies across the jobs, each a column of
//! `flow_curves` and `flow_points` and a part of the rows' order.

use super::*;

/// Scene keys that never become swept-key columns: the seed (what flow points merge over) and
/// quantities derived from the others (box sides, species counts).
const NOT_SWEPT: &[&str] = &["seed", "lx", "ly", "n_small", "n_large"];

/// Scene keys whose value differs between the given jobs (other than [`NOT_SWEPT`]), sorted.
/// These, with φ, γ̇, N and dissipation, identify a flow point; each is a column of
/// `flow_curves` and `flow_points`.
pub fn swept_keys(jobs: &[JobAverage]) -> Vec<String> {
    let Some(first) = jobs.first() else {
        return Vec::new();
    };
    let mut keys: std::collections::BTreeSet<&String> = first.info.scene.keys().collect();
    for j in jobs {
        keys.extend(j.info.scene.keys());
    }
    keys.into_iter()
        .filter(|k| !NOT_SWEPT.contains(&k.as_str()))
        .filter(|k| {
            jobs.iter()
                .any(|j| j.info.scene.get(*k) != first.info.scene.get(*k))
        })
        .cloned()
        .collect()
}

/// Unit and meaning of a swept key, from the caller's key reference (the scene's), if known.
pub type KeyDocs = BTreeMap<String, (String, String)>;

/// The column of scene key `key` over `rows`: numbers as doubles (integers as uint64), strings
/// and booleans as such, anything else (or a mix) as its JSON text. Absent values are `null`
/// text in a text column, never NaN.
pub(super) fn key_column<T>(rows: &[T], scene: impl Fn(&T) -> Option<&Value>) -> ColumnData {
    let vals: Vec<Option<&Value>> = rows.iter().map(&scene).collect();
    if vals.iter().all(|v| v.is_some_and(Value::is_u64)) {
        return ColumnData::U64(
            vals.iter()
                .map(|v| v.and_then(Value::as_u64).unwrap_or(0))
                .collect(),
        );
    }
    if vals.iter().all(|v| v.is_some_and(Value::is_number)) {
        return ColumnData::F64(
            vals.iter()
                .map(|v| v.and_then(Value::as_f64).unwrap_or(0.0))
                .collect(),
        );
    }
    if vals.iter().all(|v| v.is_some_and(Value::is_boolean)) {
        return ColumnData::Bool(
            vals.iter()
                .map(|v| v.and_then(Value::as_bool).unwrap_or(false))
                .collect(),
        );
    }
    ColumnData::Utf8(
        vals.iter()
            .map(|v| match v {
                Some(Value::String(s)) => s.clone(),
                Some(v) => v.to_string(),
                None => "null".into(),
            })
            .collect(),
    )
}

/// What a key column is: a key differs across the jobs because it is an axis of the sweep, or
/// because the scene derives it from one (`dt` from the rate in mean field), which the tables
/// cannot tell apart.
const KEY_LABEL: &str = "scene key varying across the jobs (swept, or derived from a swept key)";

pub(super) fn key_spec(key: &str, docs: &KeyDocs) -> ColumnSpec {
    match docs.get(key) {
        Some((unit, doc)) => ColumnSpec::owned(key, unit.clone(), format!("{KEY_LABEL}: {doc}")),
        None => ColumnSpec::owned(key, "", KEY_LABEL),
    }
}

/// Orders values of one key: numbers numerically, anything else by its JSON text.
pub(super) fn cmp_values(a: Option<&Value>, b: Option<&Value>) -> std::cmp::Ordering {
    match (a.and_then(Value::as_f64), b.and_then(Value::as_f64)) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        _ => {
            let t = |v: Option<&Value>| v.map(Value::to_string).unwrap_or_default();
            t(a).cmp(&t(b))
        }
    }
}

/// Sorts jobs by dissipation, N, φ, γ̇, then the swept keys (numbers in numeric order), then
/// seed: the row order of `flow_curves`.
pub fn sort_jobs(jobs: &mut [JobAverage]) {
    let keys = swept_keys(jobs);
    jobs.sort_by(|a, b| {
        (a.info.dissipation.as_str(), a.info.n)
            .cmp(&(b.info.dissipation.as_str(), b.info.n))
            .then(a.info.phi.total_cmp(&b.info.phi))
            .then(a.info.shear_rate.total_cmp(&b.info.shear_rate))
            .then_with(|| {
                keys.iter()
                    .map(|k| cmp_values(a.info.scene.get(k), b.info.scene.get(k)))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .then(a.info.seed.cmp(&b.info.seed))
            .then(a.info.job.cmp(&b.info.job))
    });
}
