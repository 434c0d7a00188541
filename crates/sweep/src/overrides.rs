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
    /// mix with the unmodified sweep's.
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
            for g in &mut self.grids {
                g.axes.remove(key);
            }
            // Keys that both set the size: an override of one replaces the others.
            for other in size_partners(key) {
                self.base.remove(*other);
                for g in &mut self.grids {
                    g.axes.remove(*other);
                }
            }
            self.base.insert(key.to_string(), v);
            self.name.push_str(&format!("+{key}={shown}"));
        }
        Ok(())
    }
}
