//! `--set KEY=VALUE` on sweep commands: overrides of a sweep file's scene keys for a quick test
//! run, kept apart from the real sweep by the results folder's name.

use crate::error::SweepError;
use crate::spec::{to_json, SweepSpec};
use durian_core::scene::{size_partners, suggest_key, SCENE_KEYS};
use serde_json::Value;

impl SweepSpec {
    /// Applies `--set KEY=VALUE` overrides (values in TOML syntax, e.g. `n=64`,
    /// `dissipation="mean_field"`): each key goes into `[base]`, and out of every grid's axes if
    /// it was one (an axis pinned to one value). The sweep's name gains `+KEY=VALUE` for each,
    /// so the results land in their own folder (`results/quick+n=64+strain=0.5/`) and never
    /// mix with the unmodified sweep's. Each axis (or size key of `[base]`) an override replaces
    /// is told in [`SweepSpec::notes`], with the grid's points before and after.
    pub fn apply_overrides(&mut self, sets: &[String]) -> Result<(), SweepError> {
        for s in sets {
            let (key, value) = s.split_once('=').ok_or_else(|| {
                SweepError::Usage(format!("--set {s}: expected KEY=VALUE, e.g. --set n=64"))
            })?;
            let key = key.trim();
            if !SCENE_KEYS.contains(&key) {
                let hint = suggest_key(key)
                    .map(|k| format!(" (did you mean `{k}`?)"))
                    .unwrap_or_default();
                return Err(SweepError::Usage(format!(
                    "--set {key}: not a scene key{hint}; `durian scene --explain` lists them"
                )));
            }
            let parsed: toml::Table = format!("v = {value}")
                .parse()
                .or_else(|_| format!("v = \"{value}\"").parse())
                .map_err(|e: toml::de::Error| {
                    SweepError::Usage(format!("--set {key}: {}", e.message()))
                })?;
            let v = to_json(&format!("--set {key}"), &parsed["v"])
                .map_err(|e| SweepError::Usage(e.to_string()))?;
            let shown = match &v {
                Value::String(t) => t.clone(),
                other => other.to_string(),
            };
            // A grid left with no axis is one point (the base), as an empty product should be.
            // Keys that both set the size: an override of one replaces the others. Each axis
            // replaced is a note: the grid shrinks, which a person should not have to notice
            // from the job count alone.
            let replaced_keys: Vec<&str> = std::iter::once(key)
                .chain(size_partners(key).iter().copied())
                .collect();
            for g in &mut self.grids {
                let before = g.len();
                let replaced: Vec<String> = replaced_keys
                    .iter()
                    .filter_map(|k| {
                        let n = g.axes.remove(*k)?.len();
                        Some(format!(
                            "`{k}` ({n} value{})",
                            if n == 1 { "" } else { "s" }
                        ))
                    })
                    .collect();
                if !replaced.is_empty() {
                    let what = if replaced.len() == 1 { "axis" } else { "axes" };
                    self.notes.push(format!(
                        "--set {key}={shown} replaces the {what} {} of {}: its {before} point{} \
                         become {}",
                        replaced.join(" and "),
                        g.describe(),
                        if before == 1 { "" } else { "s" },
                        g.len()
                    ));
                }
            }
            for other in size_partners(key) {
                if let Some(old) = self.base.remove(*other) {
                    self.notes.push(format!(
                        "--set {key}={shown} replaces `{other} = {old}` of [base] (both set the \
                         system size)"
                    ));
                }
            }
            self.base.insert(key.to_string(), v);
            self.name.push_str(&format!("+{key}={shown}"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str, sets: &[&str]) -> SweepSpec {
        let mut s = SweepSpec::from_str_named(text, "tiny").unwrap();
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        s.apply_overrides(&sets).unwrap();
        s
    }

    #[test]
    fn an_override_of_an_axis_names_the_axis_and_the_points_left() {
        let text = "[base]\nn = 40\n[axes]\nphi = [0.86, 0.9, 0.95]\nshear_rate = [1e-3, 2e-3]\n";
        let s = spec(text, &["phi=0.95"]);
        assert_eq!(
            s.notes,
            ["--set phi=0.95 replaces the axis `phi` (3 values) of [axes]: its 6 points become 2"]
        );
        assert_eq!(s.name, "tiny+phi=0.95");
        // A key that is no axis changes no grid: nothing to tell.
        assert!(spec(text, &["strain=0.5"]).notes.is_empty());
        assert!(spec(text, &[]).notes.is_empty());
    }

    #[test]
    fn size_partners_replaced_in_grids_and_base_are_told() {
        let text = "[base]\nbox_size = 30\n[axes]\nphi = [0.86]\n\
                    [[grid]]\nlabel = \"sizes\"\naxes = { n = [40, 80], phi = [0.9] }\n";
        let s = spec(text, &["box_size=20"]);
        assert_eq!(
            s.notes,
            [
                "--set box_size=20 replaces the axis `n` (2 values) of grid[0] (\"sizes\"): its 2 \
              points become 1"
            ]
        );
        let s = spec(text, &["n=64"]);
        assert_eq!(
            s.notes,
            [
                "--set n=64 replaces the axis `n` (2 values) of grid[0] (\"sizes\"): its 2 \
                 points become 1",
                "--set n=64 replaces `box_size = 30` of [base] (both set the system size)",
            ]
        );
    }
}
