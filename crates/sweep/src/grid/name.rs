//! Readable job names (`phi0.8424_gd1e-4_s1`): the values of the sweep's axis keys, the common
//! keys first. Names may collide; the folder's id suffix keeps jobs apart.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};

/// Name fragments for common axis keys, in the order they appear in names.
const NAME_ORDER: &[(&str, &str)] = &[
    ("phi", "phi"),
    ("shear_rate", "gd"),
    ("seed", "s"),
    ("n", "n"),
    ("box_size", "L"),
    ("dissipation", ""),
    ("integrator", ""),
    ("solver", ""),
];

/// Formats a number for a name: plain decimals in [1e-3, 1e6), `1e-4` style outside.
fn name_number(v: &serde_json::Number) -> String {
    if let Some(i) = v.as_i64() {
        return i.to_string();
    }
    let x = v.as_f64().unwrap_or(f64::NAN);
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn name_value(v: &Value) -> String {
    let raw = match v {
        Value::Number(n) => name_number(n),
        Value::String(s) => s.clone(),
        Value::Bool(b) => b.to_string(),
        Value::Null => "none".into(),
        Value::Object(m) if m.len() == 1 => {
            // `init = { file = "runs/a.json" }` reads best as its file stem.
            let (_, inner) = m.iter().next().expect("one entry");
            let s = name_value(inner);
            s.rsplit('/')
                .next()
                .unwrap_or(&s)
                .trim_end_matches(".json")
                .to_string()
        }
        other => other.to_string(),
    };
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "+-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Orders axis keys for names: the common ones first ([`NAME_ORDER`]), then alphabetically.
pub(super) fn name_order(keys: &BTreeSet<String>) -> Vec<String> {
    let mut out: Vec<String> = NAME_ORDER
        .iter()
        .filter(|(k, _)| keys.contains(*k))
        .map(|(k, _)| k.to_string())
        .collect();
    out.extend(
        keys.iter()
            .filter(|k| !NAME_ORDER.iter().any(|(n, _)| n == k))
            .cloned(),
    );
    out
}

pub(super) fn job_name(axis_keys: &[String], point: &BTreeMap<String, Value>) -> String {
    if axis_keys.is_empty() {
        return "job".into();
    }
    let mut name = axis_keys
        .iter()
        .map(|k| {
            let prefix = NAME_ORDER
                .iter()
                .find(|(n, _)| n == k)
                .map(|(_, p)| p.to_string())
                .unwrap_or_else(|| k.clone());
            format!("{prefix}{}", name_value(&point[k]))
        })
        .collect::<Vec<_>>()
        .join("_");
    // Folder names stay well under file-system limits whatever the axes.
    if name.len() > 120 {
        name.truncate(120);
    }
    name
}

#[cfg(test)]
mod tests {
    use crate::grid::tests::{plan, SMALL};
    use crate::grid::ID_HEX_DIGITS;

    #[test]
    fn names_are_readable() {
        let p = plan(&format!(
            "{SMALL}[axes]\nseed = [1]\nshear_rate = [1e-4]\nphi = [0.8424]\n"
        ));
        assert_eq!(p.jobs[0].name, "phi0.8424_gd1e-4_s1");
        assert_eq!(p.jobs[0].id.len(), ID_HEX_DIGITS);
        assert_eq!(
            p.jobs[0].dir_name(),
            format!("phi0.8424_gd1e-4_s1-{}", p.jobs[0].id)
        );
    }
}
