//! The axes of a grid: a list of values, a linear range of exact decimals (`{ from, to, step }`)
//! or a log range rounded to `digits` significant digits (`{ from, to, per_decade }`).

use super::{check_scene_key, to_json};
use crate::decimal::Decimal;
use crate::error::SweepError;
use crate::MAX_JOBS;
use serde_json::Value;
use std::collections::BTreeMap;

/// Significant digits kept by log ranges unless `digits` says otherwise: readable values
/// (3.162e-6) that do not depend on the platform's `powf` in the last bit.
pub const DEFAULT_LOG_DIGITS: u32 = 4;

pub(super) fn parse_axes(
    at: &str,
    v: &toml::Value,
) -> Result<BTreeMap<String, Vec<Value>>, SweepError> {
    let toml::Value::Table(t) = v else {
        return Err(SweepError::spec(at, "must be a table of scene keys"));
    };
    let mut axes = BTreeMap::new();
    for (key, v) in t {
        check_scene_key(at, key)?;
        let at = format!("{at}.{key}");
        let values = parse_axis(&at, v)?;
        if values.is_empty() {
            return Err(SweepError::EmptyGrid(format!("axis `{at}` has no value")));
        }
        axes.insert(key.clone(), values);
    }
    Ok(axes)
}

/// One axis: a list, a linear range `{ from, to, step }` or a log range `{ from, to, per_decade }`.
fn parse_axis(at: &str, v: &toml::Value) -> Result<Vec<Value>, SweepError> {
    match v {
        toml::Value::Array(list) => {
            if list.len() > MAX_JOBS {
                return Err(SweepError::TooManyJobs {
                    count: list.len() as u128,
                    limit: MAX_JOBS,
                });
            }
            list.iter()
                .enumerate()
                .map(|(i, x)| to_json(&format!("{at}[{i}]"), x))
                .collect()
        }
        toml::Value::Table(t) if t.contains_key("per_decade") => log_range(at, t),
        toml::Value::Table(t) if t.contains_key("from") || t.contains_key("to") => {
            linear_range(at, t)
        }
        _ => Err(SweepError::spec(
            at,
            "an axis is a list `[a, b]`, a range `{ from, to, step }` or a log range \
             `{ from, to, per_decade }`; put a single value in [base]",
        )),
    }
}

/// A number from TOML as an exact decimal: integers, floats (their shortest text), or strings
/// of decimal text for those who want to be explicit.
pub(super) fn number(at: &str, v: &toml::Value) -> Result<Decimal, SweepError> {
    let d = match v {
        toml::Value::Integer(i) => Some(Decimal::from_i64(*i)),
        toml::Value::Float(x) => Decimal::from_f64(*x),
        toml::Value::String(s) => Decimal::parse(s),
        _ => None,
    };
    d.ok_or_else(|| SweepError::spec(at, format!("`{v}` is not a finite number")))
}

fn range_keys(at: &str, t: &toml::Table, allowed: &[&str]) -> Result<(), SweepError> {
    for k in t.keys() {
        if !allowed.contains(&k.as_str()) {
            return Err(SweepError::spec(
                format!("{at}.{k}"),
                format!("unknown range key; allowed: {}", allowed.join(", ")),
            ));
        }
    }
    for k in ["from", "to"] {
        if !t.contains_key(k) {
            return Err(SweepError::spec(at, format!("a range needs `{k}`")));
        }
    }
    Ok(())
}

fn linear_range(at: &str, t: &toml::Table) -> Result<Vec<Value>, SweepError> {
    range_keys(at, t, &["from", "to", "step"])?;
    let is_int = |k: &str| matches!(t.get(k), Some(toml::Value::Integer(_)));
    let integers = is_int("from") && is_int("to") && (is_int("step") || !t.contains_key("step"));
    let from = number(&format!("{at}.from"), &t["from"])?;
    let to = number(&format!("{at}.to"), &t["to"])?;
    let step = match t.get("step") {
        Some(s) => number(&format!("{at}.step"), s)?,
        None if integers => Decimal::from_i64(1),
        None => {
            return Err(SweepError::spec(
                at,
                "a range of decimals needs `step` (only integer ranges default to step 1)",
            ))
        }
    };
    if !step.is_positive() {
        return Err(SweepError::spec(format!("{at}.step"), "must be > 0"));
    }
    if from > to {
        return Err(SweepError::spec(
            at,
            "`from` is larger than `to`; write the range upward",
        ));
    }
    let count = Decimal::range_count(from, to, step)
        .ok_or_else(|| SweepError::spec(at, "range too wide to count exactly"))?;
    if count > MAX_JOBS as u128 {
        return Err(SweepError::TooManyJobs {
            count,
            limit: MAX_JOBS,
        });
    }
    (0..count)
        .map(|i| {
            let v = step
                .checked_mul_int(i)
                .and_then(|s| from.checked_add(s))
                .ok_or_else(|| SweepError::spec(at, "range overflows"))?;
            Ok(match (integers, v.to_i64()) {
                (true, Some(n)) => Value::from(n),
                _ => Value::from(v.to_f64()),
            })
        })
        .collect()
}

fn log_range(at: &str, t: &toml::Table) -> Result<Vec<Value>, SweepError> {
    range_keys(at, t, &["from", "to", "per_decade", "digits"])?;
    let from = number(&format!("{at}.from"), &t["from"])?;
    let to = number(&format!("{at}.to"), &t["to"])?;
    let per_decade = match &t["per_decade"] {
        toml::Value::Integer(p) if (1..=1000).contains(p) => *p as i32,
        _ => {
            return Err(SweepError::spec(
                format!("{at}.per_decade"),
                "must be an integer in [1, 1000]",
            ))
        }
    };
    let digits = match t.get("digits") {
        None => DEFAULT_LOG_DIGITS,
        Some(toml::Value::Integer(d)) if (1..=15).contains(d) => *d as u32,
        Some(_) => {
            return Err(SweepError::spec(
                format!("{at}.digits"),
                "must be an integer in [1, 15]",
            ))
        }
    };
    if !from.is_positive() || !to.is_positive() {
        return Err(SweepError::spec(
            at,
            "a log range needs `from` > 0 and `to` > 0",
        ));
    }
    if from > to {
        return Err(SweepError::spec(
            at,
            "`from` is larger than `to`; write the range upward",
        ));
    }
    let mut values = Vec::new();
    for k in 0.. {
        let (decade, r) = (k / per_decade, k % per_decade);
        let v = if r == 0 {
            // Whole decades stay exact: 1e-6, 1e-5, … never pass through powf.
            from.shift(decade)
        } else {
            let x = from.to_f64() * 10f64.powf(decade as f64 + r as f64 / per_decade as f64);
            Decimal::parse(&format!("{:.*e}", (digits - 1) as usize, x))
        }
        .ok_or_else(|| SweepError::spec(at, "log range leaves the representable numbers"))?;
        if v > to {
            break;
        }
        values.push(Value::from(v.to_f64()));
        if values.len() > MAX_JOBS {
            return Err(SweepError::TooManyJobs {
                count: values.len() as u128,
                limit: MAX_JOBS,
            });
        }
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SweepSpec;

    fn axis(text: &str) -> Result<Vec<Value>, SweepError> {
        let spec = SweepSpec::from_str_named(&format!("[axes]\nphi = {text}\n"), "t")?;
        Ok(spec.grids[0].axes["phi"].clone())
    }

    fn floats(v: Vec<Value>) -> Vec<f64> {
        v.iter().map(|x| x.as_f64().unwrap()).collect()
    }

    #[test]
    fn linear_ranges_are_exact() {
        let v = floats(axis("{ from = 0.80, to = 0.90, step = 0.01 }").unwrap());
        assert_eq!(v.len(), 11);
        assert_eq!(v[3], 0.83);
        assert_eq!(v[10], 0.9);
        let v = floats(axis("{ from = 0.1, to = 1.0, step = 0.1 }").unwrap());
        assert_eq!(v, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]);
        // `to` off the grid is not reached.
        assert_eq!(axis("{ from = 0, to = 1, step = 0.3 }").unwrap().len(), 4);
    }

    #[test]
    fn integer_ranges_give_integers() {
        let v = axis("{ from = 1, to = 4 }").unwrap();
        assert_eq!(v, [1, 2, 3, 4].map(Value::from));
        assert!(v[0].is_u64());
    }

    #[test]
    fn log_ranges_keep_decades_exact() {
        let v = floats(axis("{ from = 1e-6, to = 1e-1, per_decade = 1 }").unwrap());
        assert_eq!(v, [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1]);
        let v = floats(axis("{ from = 1e-4, to = 1e-2, per_decade = 2 }").unwrap());
        assert_eq!(v, [1e-4, 3.162e-4, 1e-3, 3.162e-3, 1e-2]);
        let v = floats(axis("{ from = 1e-3, to = 1e-2, per_decade = 3, digits = 2 }").unwrap());
        assert_eq!(v, [1e-3, 2.2e-3, 4.6e-3, 1e-2]);
    }
}
