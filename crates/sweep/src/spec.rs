//! The sweep file as written by a person (TOML), parsed and checked but not yet expanded.
//!
//! ```toml
//! description = "what this sweep is for"
//! [base]                      # scene keys shared by every job
//! box_size = 75
//! [axes]                      # one grid: the Cartesian product of these
//! phi = [0.8, 0.8424, 0.87]                               # explicit list (any scene value)
//! shear_rate = { from = 1e-6, to = 1e-1, per_decade = 2 } # log range, rounded to `digits` (4)
//! seed = { from = 1, to = 3 }                             # integer range, step 1
//! [[grid]]                    # further grids, unioned with [axes] (duplicates dropped)
//! axes = { phi = { from = 0.80, to = 0.90, step = 0.005 }, shear_rate = [1e-4] }
//! [run]                       # how to run: never part of a job's identity
//! checkpoint_wall = 60        # seconds of wall time between checkpoints
//! checkpoint_strain = 1.0     # strain units between checkpoints
//! ```
//!
//! Axis keys override `[base]`. Linear ranges are exact decimals ([`crate::decimal`]); a range
//! whose `from`, `to` and `step` are all integers gives integers. This module only parses: a
//! point's scene is validated when the grid is expanded ([`crate::grid`]).
//!
//! This file owns the types and the file's top level; `axis` parses the axes and their ranges,
//! `suggest` the "did you mean" hints for a mistyped name.

mod axis;
mod suggest;
pub use axis::DEFAULT_LOG_DIGITS;

use crate::error::SweepError;
use crate::MAX_JOBS;
use axis::{number, parse_axes};
use durian_core::scene::{suggest_key, SCENE_KEYS};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use suggest::{nearest, scene_file_hint, suggest_sweep_file};

/// A parsed sweep file.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    /// The sweep's name: the file stem (`quick` for `sweeps/quick.toml`); names `results/<name>/`.
    pub name: String,
    /// Where the file was read from (empty for text parsed directly).
    pub path: PathBuf,
    /// Free text from the `description` key.
    pub description: Option<String>,
    /// Scene keys shared by every job, as JSON values.
    pub base: BTreeMap<String, Value>,
    /// The grids (from `[axes]` and each `[[grid]]`), whose union is the sweep.
    pub grids: Vec<Grid>,
    /// Run settings from `[run]` (defaults for the command line; not part of any id).
    pub run: RunSettings,
    /// sha256 of the file's text, recorded in the manifest.
    pub source_sha256: String,
    /// What `--set` did beyond setting a key, for the command line to print (this crate never
    /// prints): an axis it replaced, with the grid's points before and after, or a `[base]` key
    /// it dropped ([`Self::apply_overrides`]). Empty without overrides.
    pub notes: Vec<String>,
}

/// One Cartesian product of axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Optional label (`label = "rate sweep"`), only for messages.
    pub label: Option<String>,
    /// Where the grid is in the file, for messages: `[axes]` or `grid[i]` (the i-th `[[grid]]`).
    pub at: String,
    /// Axes by scene key (sorted, so the file's order of axes never matters).
    pub axes: BTreeMap<String, Vec<Value>>,
}

impl Grid {
    /// Number of points: the product of the axis lengths (saturating).
    pub fn len(&self) -> u128 {
        self.axes
            .values()
            .fold(1u128, |acc, v| acc.saturating_mul(v.len() as u128))
    }

    /// Whether the grid has no point (an axis with no value).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The grid as messages name it: where it is in the file, and its label if it has one.
    pub fn describe(&self) -> String {
        match &self.label {
            Some(l) => format!("{} (\"{l}\")", self.at),
            None => self.at.clone(),
        }
    }
}

/// `[run]`: how jobs are run, never what they compute.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    /// Seconds of wall time between checkpoints. Default 60.
    pub checkpoint_wall: f64,
    /// Strain units between checkpoints. Default 1.
    pub checkpoint_strain: f64,
}

impl RunSettings {
    /// Default wall interval between checkpoints, seconds.
    pub const DEFAULT_CHECKPOINT_WALL: f64 = 60.0;
    /// Default strain interval between checkpoints.
    pub const DEFAULT_CHECKPOINT_STRAIN: f64 = 1.0;
    /// Largest wall interval between checkpoints, seconds (about 30 years: "never", but a
    /// number a `Duration` holds).
    pub const MAX_CHECKPOINT_WALL: f64 = 1e9;

    /// Checks a wall interval between checkpoints (`what` names the key or flag): allowed
    /// [0, [`Self::MAX_CHECKPOINT_WALL`]] seconds.
    pub fn check_checkpoint_wall(what: &str, seconds: f64) -> Result<(), String> {
        if seconds.is_finite() && (0.0..=Self::MAX_CHECKPOINT_WALL).contains(&seconds) {
            Ok(())
        } else {
            Err(format!(
                "{what} = {seconds:e} is out of range: allowed [0, {:e}] seconds",
                Self::MAX_CHECKPOINT_WALL
            ))
        }
    }
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            checkpoint_wall: Self::DEFAULT_CHECKPOINT_WALL,
            checkpoint_strain: Self::DEFAULT_CHECKPOINT_STRAIN,
        }
    }
}

const TOP_KEYS: &[&str] = &["description", "base", "axes", "grid", "run"];

impl SweepSpec {
    /// The one way a sweep file enters durian from a person: [`Self::from_path`], then the
    /// `--set KEY=VALUE` overrides ([`Self::apply_overrides`]).
    pub fn load(path: &Path, sets: &[String]) -> Result<SweepSpec, SweepError> {
        let mut spec = SweepSpec::from_path(path)?;
        spec.apply_overrides(sets)?;
        Ok(spec)
    }

    /// Reads and parses a sweep file; its stem names the sweep. A file that does not exist is
    /// refused naming the nearest sweep file of its folder, when one is a plausible typo.
    pub fn from_path(path: &Path) -> Result<SweepSpec, SweepError> {
        let text = durian_core::input::read_input_file(path, "sweep file").map_err(|message| {
            let hint = if path.exists() {
                String::new()
            } else {
                suggest_sweep_file(path)
                    .map(|p| format!(" (did you mean `{}`?)", p.display()))
                    .unwrap_or_default()
            };
            SweepError::File {
                path: path.to_path_buf(),
                message: format!("{message}{hint}"),
            }
        })?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty() && !s.starts_with('.'))
            .ok_or_else(|| SweepError::File {
                path: path.to_path_buf(),
                message: "the file name must have a readable stem (it names results/<stem>/)"
                    .into(),
            })?
            .to_string();
        let mut spec = SweepSpec::from_str_named(&text, &name).map_err(|e| match e {
            SweepError::File { message, .. } => SweepError::File {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })?;
        spec.path = path.to_path_buf();
        Ok(spec)
    }

    /// Parses sweep text under a given sweep name.
    pub fn from_str_named(text: &str, name: &str) -> Result<SweepSpec, SweepError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| SweepError::File {
                path: PathBuf::new(),
                message: format!(
                    "invalid TOML at {}",
                    durian_core::input::toml_error(text, &e)
                ),
            })?;
        if let Some(message) = scene_file_hint(&table) {
            return Err(SweepError::File {
                path: PathBuf::new(),
                message,
            });
        }
        for key in table.keys() {
            if !TOP_KEYS.contains(&key.as_str()) {
                let hint = if SCENE_KEYS.contains(&key.as_str()) {
                    format!(" (scene keys go under [base] or [axes]: `base.{key}`)")
                } else if let Some(top) = nearest(key, TOP_KEYS.iter().copied()) {
                    format!(" (did you mean `{top}`?)")
                } else {
                    String::new()
                };
                return Err(SweepError::spec(
                    key,
                    format!(
                        "unknown top-level key; allowed: {}{hint}",
                        TOP_KEYS.join(", ")
                    ),
                ));
            }
        }
        let description = match table.get("description") {
            None => None,
            Some(toml::Value::String(s)) => Some(s.clone()),
            Some(_) => return Err(SweepError::spec("description", "must be a string")),
        };
        let base = match table.get("base") {
            None => BTreeMap::new(),
            Some(toml::Value::Table(t)) => {
                let mut base = BTreeMap::new();
                for (k, v) in t {
                    check_scene_key("base", k)?;
                    base.insert(k.clone(), to_json(&format!("base.{k}"), v)?);
                }
                base
            }
            Some(_) => return Err(SweepError::spec("base", "must be a table of scene keys")),
        };
        let mut grids = Vec::new();
        if let Some(axes) = table.get("axes") {
            grids.push(Grid {
                label: None,
                at: "[axes]".into(),
                axes: parse_axes("axes", axes)?,
            });
        }
        match table.get("grid") {
            None => {}
            Some(toml::Value::Array(list)) => {
                for (i, g) in list.iter().enumerate() {
                    let at = format!("grid[{i}]");
                    let toml::Value::Table(g) = g else {
                        return Err(SweepError::spec(at, "each [[grid]] must be a table"));
                    };
                    let mut label = None;
                    let mut axes = None;
                    for (k, v) in g {
                        match (k.as_str(), v) {
                            ("label", toml::Value::String(s)) => label = Some(s.clone()),
                            ("axes", v) => axes = Some(parse_axes(&format!("{at}.axes"), v)?),
                            _ => {
                                return Err(SweepError::spec(
                                    format!("{at}.{k}"),
                                    "a [[grid]] holds only `axes` (a table) and `label` (a string)",
                                ))
                            }
                        }
                    }
                    let axes = axes
                        .ok_or_else(|| SweepError::spec(&at, "a [[grid]] needs an `axes` table"))?;
                    grids.push(Grid { label, at, axes });
                }
            }
            Some(_) => {
                return Err(SweepError::spec(
                    "grid",
                    "must be an array of tables ([[grid]])",
                ))
            }
        }
        let run = match table.get("run") {
            None => RunSettings::default(),
            Some(toml::Value::Table(t)) => parse_run(t)?,
            Some(_) => return Err(SweepError::spec("run", "must be a table")),
        };
        // An empty `[axes]` (or `[[grid]]` with empty axes) sets nothing either: refused too.
        if base.is_empty() && grids.iter().all(|g| g.axes.is_empty()) {
            return Err(SweepError::File {
                path: PathBuf::new(),
                message: "the sweep sets no scene key; give [base] and/or [axes] \
                          (an empty sweep would run one job of defaults)"
                    .into(),
            });
        }
        let total = grids
            .iter()
            .fold(0u128, |acc, g| acc.saturating_add(g.len()));
        if total > MAX_JOBS as u128 {
            return Err(SweepError::TooManyJobs {
                count: total,
                limit: MAX_JOBS,
            });
        }
        Ok(SweepSpec {
            name: name.to_string(),
            path: PathBuf::new(),
            description,
            base,
            grids,
            run,
            source_sha256: crate::digest::sha256_hex(text.as_bytes()),
            notes: Vec::new(),
        })
    }
}

fn check_scene_key(section: &str, key: &str) -> Result<(), SweepError> {
    if SCENE_KEYS.contains(&key) {
        return Ok(());
    }
    let hint = suggest_key(key)
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default();
    Err(SweepError::spec(
        format!("{section}.{key}"),
        format!("not a scene key{hint}"),
    ))
}

pub(crate) fn to_json(at: &str, v: &toml::Value) -> Result<Value, SweepError> {
    if let toml::Value::Float(x) = v {
        if !x.is_finite() {
            return Err(SweepError::spec(at, format!("{x} is not a finite number")));
        }
    }
    if let toml::Value::Datetime(_) = v {
        return Err(SweepError::spec(at, "a date is not a scene value"));
    }
    serde_json::to_value(v).map_err(|e| SweepError::spec(at, e.to_string()))
}

fn parse_run(t: &toml::Table) -> Result<RunSettings, SweepError> {
    let mut run = RunSettings::default();
    for (k, v) in t {
        let at = format!("run.{k}");
        let x = number(&at, v)?.to_f64();
        match k.as_str() {
            "checkpoint_wall" => {
                RunSettings::check_checkpoint_wall("value", x)
                    .map_err(|e| SweepError::spec(&at, e))?;
                run.checkpoint_wall = x;
            }
            "checkpoint_strain" if x > 0.0 => run.checkpoint_strain = x,
            "checkpoint_strain" => return Err(SweepError::spec(at, "must be > 0")),
            _ => {
                return Err(SweepError::spec(
                    at,
                    "unknown run setting; allowed: checkpoint_wall, checkpoint_strain",
                ))
            }
        }
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_files_say_what_is_wrong() {
        let cases = [
            ("[axes]\nphi = []\n", "no value"),
            ("[axes]\nphi = 0.8\n", "single value in [base]"),
            ("[axes]\nphee = [0.8]\n", "did you mean `phi`"),
            ("[base]\nshear_rat = 1e-3\n", "did you mean `shear_rate`"),
            ("phi = 0.8\n[axes]\nn = [40]\n", "base.phi"),
            // Issue 30: a scene file, a mistyped table name.
            ("phi = 0.8\nn = 40\n", "this is a scene file"),
            ("phi = 0.8\n", "run it with `durian run`"),
            ("[scene]\nphi = 0.8\n", "run it with `durian run`"),
            (
                "[bse]\nphi = 0.8\n[axes]\nn = [40]\n",
                "`bse`: unknown top-level key; allowed: description, base, axes, grid, run \
                 (did you mean `base`?)",
            ),
            ("[axs]\nphi = [0.8]\n", "(did you mean `axes`?)"),
            (
                "[axes]\nphi = { from = 0.9, to = 0.8, step = 0.01 }\n",
                "upward",
            ),
            ("[axes]\nphi = { from = 0.8, to = 0.9, step = 0 }\n", "> 0"),
            ("[axes]\nphi = { from = 0.8, to = 0.9 }\n", "needs `step`"),
            (
                "[axes]\nphi = { from = 0.8, to = 0.9, stp = 0.1 }\n",
                "unknown range key",
            ),
            (
                "[axes]\nphi = { from = 0, to = 1, per_decade = 2 }\n",
                "> 0",
            ),
            ("[axes]\nphi = [nan]\n", "finite"),
            ("[axes]\nphi = { from = 0, to = 1, step = 1e-7 }\n", "limit"),
            (
                "[axes]\nphi = { from = 0, to = 999, step = 1 }\nseed = { from = 0, to = 999 }\n",
                "limit",
            ),
            ("[run]\ncheckpoint_wal = 3\n", "unknown run setting"),
            (
                "[run]\ncheckpoint_wall = 1e300\n",
                "`run.checkpoint_wall`: value = 1e300 is out of range: allowed [0, 1e9] seconds",
            ),
            ("[run]\ncheckpoint_wall = -1\n", "allowed [0, 1e9]"),
            ("[axes\n", "invalid TOML at line 1, column"),
            (
                "[base]\nphi = 0.8\nn = = 3\n",
                "invalid TOML at line 3, column 5",
            ),
            ("", "sets no scene key"),
            (
                "# only a comment\ndescription = \"x\"\n[run]\n",
                "sets no scene key",
            ),
            ("[base]\n", "sets no scene key"),
            ("[axes]\n", "sets no scene key"),
            ("[base]\n[axes]\n", "sets no scene key"),
            ("[[grid]]\naxes = {}\n", "sets no scene key"),
        ];
        for (text, want) in cases {
            let err = SweepSpec::from_str_named(text, "t")
                .unwrap_err()
                .to_string();
            assert!(err.contains(want), "{text:?}: {err}");
        }
    }
}
