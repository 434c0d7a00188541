//! Reading the data contract of one sweep: `results/<sweep>/jobs/<name>-<id>/` folders with
//! `scene.json`, `status.json`, `summary.json` and the Parquet files the solver wrote.
//!
//! Nothing here computes; it only finds and parses. Unknown JSON keys are ignored so the solver
//! and the sweep runner can add fields without breaking `collect`.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::CollectError;

/// The energy balance a job records in `summary.json` (see [`durian_contract::energy`]).
pub use durian_contract::energy::EnergyRecord;
use durian_contract::files::{JOBS_DIR, SCENE_FILE, SERIES_FILE, STATUS_FILE, SUMMARY_FILE};
/// The contract's definitions (`durian-contract`) this module reads by: the series columns,
/// the default transient and the job states, declared once for the solver, the sweep runner
/// and collect.
pub use durian_contract::{JobState, DEFAULT_TRANSIENT, SERIES_COLUMNS};
use durian_contract::{JobStatus, SceneRecord, SummaryRecord};

/// Series and extra-table columns that count things (steps, contacts, rattlers, iterations,
/// pairs, contacts in a bin), written as integers ([`crate::samples::integer_columns`]) in a
/// job's own tables ([`crate::series`]) and in the collected ones. Job tables of a durian before
/// 2026-12-22 hold them as doubles, which every reader here accepts.
pub const INTEGER_COLUMNS: &[&str] =
    &["step", "contacts", "rattlers", "solver_iterations", "count"];

/// Everything `collect` needs to know about one job folder apart from its series.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInfo {
    /// The job folder.
    pub dir: PathBuf,
    /// Folder name, `<job_name>-<id>`.
    pub job: String,
    /// Part of the folder name before the last `-`.
    pub name: String,
    /// Part after the last `-` (the content hash), or the whole name without a `-`.
    pub id: String,
    /// Packing fraction φ.
    pub phi: f64,
    /// Shear rate γ̇ in k/b.
    pub shear_rate: f64,
    /// Number of bubbles.
    pub n: u64,
    /// Box width in r_s.
    pub lx: f64,
    /// Box height in r_s.
    pub ly: f64,
    /// `"durian"` or `"mean_field"`.
    pub dissipation: String,
    /// Random seed of the initial packing.
    pub seed: u64,
    /// Target strain of the run.
    pub strain_target: f64,
    /// Transient from the scene (strain units), [`DEFAULT_TRANSIENT`] when absent.
    pub transient: f64,
    /// State from `status.json` (`None`: no file, or a word the contract does not know).
    pub state: Option<JobState>,
    /// Strain reached according to `status.json` (0 when absent).
    pub strain_reached: f64,
    /// Error message of a failed job.
    pub error: Option<String>,
    /// Wall time from `summary.json`, 0 when the job has no summary yet.
    pub wall_seconds: f64,
    /// Steps per second from `summary.json`, 0 when absent.
    pub steps_per_second: f64,
    /// Steps from `summary.json`, 0 when absent.
    pub steps: u64,
    /// The energy balance from `summary.json`; `None` without a summary, in a summary written
    /// before the record existed, or `null` there (resumed from an older checkpoint).
    pub energy: Option<EnergyRecord>,
    /// The whole resolved scene (`scene.json`), for the swept keys ([`crate::flow::swept_keys`]).
    pub scene: Map<String, Value>,
}

impl JobInfo {
    /// Path of the job's time series.
    pub fn series_path(&self) -> PathBuf {
        self.dir.join(SERIES_FILE)
    }

    /// The state's word, `unknown` without a (readable) state.
    pub fn state_word(&self) -> &'static str {
        self.state.map_or("unknown", JobState::as_str)
    }
}

/// Resolves the `collect` argument: a sweep file `sweeps/X.toml` means `<results_root>/X/`
/// (as `durian sweep run` lays it out), anything else must be a folder with `jobs/` inside.
pub fn resolve_results_dir(arg: &Path, results_root: &Path) -> Result<PathBuf, CollectError> {
    let dir = if arg.extension().is_some_and(|e| e == "toml") {
        results_root.join(arg.file_stem().unwrap_or_default())
    } else {
        arg.to_path_buf()
    };
    if dir.join(JOBS_DIR).is_dir() {
        Ok(dir)
    } else if arg.extension().is_some_and(|e| e == "toml") {
        Err(CollectError::NotRunYet {
            path: dir,
            sweep: arg.to_path_buf(),
        })
    } else {
        Err(CollectError::NotAResultsDir { path: dir })
    }
}

/// Lists and parses every job folder under `results_dir/jobs/`, sorted by folder name.
pub fn discover(results_dir: &Path) -> Result<Vec<JobInfo>, CollectError> {
    let jobs_dir = results_dir.join(JOBS_DIR);
    let entries = std::fs::read_dir(&jobs_dir).map_err(|e| CollectError::io(&jobs_dir, e))?;
    let mut dirs = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| CollectError::io(&jobs_dir, e))?;
        let path = entry.path();
        if path.is_dir() && path.join(SCENE_FILE).is_file() {
            dirs.push(path);
        }
    }
    dirs.sort();
    dirs.iter().map(|d| read_job(d)).collect()
}

/// Parses one job folder's JSON files.
pub fn read_job(dir: &Path) -> Result<JobInfo, CollectError> {
    let scene_path = dir.join(SCENE_FILE);
    let scene = read_json_object(&scene_path)?;
    let status_path = dir.join(STATUS_FILE);
    // The contract's record, by its type. A file that is not one (edited by hand, or a state
    // word this durian does not know) reads as no status, as the sweep runner reads it.
    let status: Option<JobStatus> = match std::fs::read(&status_path) {
        Ok(bytes) => serde_json::from_slice(&bytes).ok(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(CollectError::io(&status_path, e)),
    };
    let summary_path = dir.join(SUMMARY_FILE);
    let summary: SummaryRecord = if summary_path.is_file() {
        record(
            &summary_path,
            Value::Object(read_json_object(&summary_path)?),
        )?
    } else {
        SummaryRecord::default()
    };
    let job = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (name, id) = match job.rsplit_once('-') {
        Some((a, b)) => (a.to_string(), b.to_string()),
        None => (job.clone(), job.clone()),
    };
    let fields: SceneRecord = record(&scene_path, Value::Object(scene.clone()))?;
    Ok(JobInfo {
        dir: dir.to_path_buf(),
        phi: fields.phi,
        shear_rate: fields.shear_rate,
        n: fields.n,
        lx: fields.lx,
        ly: fields.ly,
        dissipation: fields.dissipation,
        seed: fields.seed,
        strain_target: fields.strain,
        transient: fields.transient.unwrap_or(DEFAULT_TRANSIENT),
        state: status.as_ref().map(|s| s.state),
        strain_reached: status.as_ref().map_or(0.0, |s| s.strain),
        error: status.and_then(|s| s.error),
        wall_seconds: summary.wall_seconds,
        steps_per_second: summary.steps_per_second,
        steps: summary.steps,
        energy: summary.energy,
        job,
        name,
        id,
        scene,
    })
}

/// The contract's record `T` of the JSON object read from `path`; a missing or mistyped field
/// is an error naming the file and the field.
fn record<T: serde::de::DeserializeOwned>(path: &Path, value: Value) -> Result<T, CollectError> {
    serde_json::from_value(value).map_err(|source| CollectError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a JSON file that must hold an object.
pub fn read_json_object(path: &Path) -> Result<Map<String, Value>, CollectError> {
    let text = std::fs::read_to_string(path).map_err(|e| CollectError::io(path, e))?;
    let value: Value = serde_json::from_str(&text).map_err(|source| CollectError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    match value {
        Value::Object(m) => Ok(m),
        _ => Err(bad_key(path, "<root>", "an object")),
    }
}

fn bad_key(path: &Path, key: &str, expected: &'static str) -> CollectError {
    CollectError::BadKey {
        path: path.to_path_buf(),
        key: key.to_string(),
        expected,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_argument_maps_to_results_folder() {
        let root = std::env::temp_dir().join(format!("durian-resolve-{}", std::process::id()));
        std::fs::create_dir_all(root.join("results/quick/jobs")).unwrap();
        let results = root.join("results");
        let dir = resolve_results_dir(Path::new("sweeps/quick.toml"), &results).unwrap();
        assert_eq!(dir, root.join("results/quick"));
        assert_eq!(resolve_results_dir(&dir, Path::new("unused")).unwrap(), dir);
        let err = resolve_results_dir(Path::new("sweeps/none.toml"), &results).unwrap_err();
        assert!(matches!(err, CollectError::NotRunYet { .. }));
        assert!(
            err.to_string()
                .contains("run the sweep first, `durian sweep run sweeps/none.toml`"),
            "{err}"
        );
        let err = resolve_results_dir(&root.join("elsewhere"), &results).unwrap_err();
        assert!(matches!(err, CollectError::NotAResultsDir { .. }));
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn job_folder_parses_with_missing_status_and_summary() {
        let dir = std::env::temp_dir()
            .join(format!("durian-job-{}", std::process::id()))
            .join("jobs/phi0.84-abc123");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("scene.json"),
            r#"{"phi":0.84,"shear_rate":1e-3,"n":1000.0,"lx":75,"ly":75,
                "dissipation":"durian","seed":3,"strain":20,"extra":"ignored"}"#,
        )
        .unwrap();
        let job = read_job(&dir).unwrap();
        assert_eq!((job.name.as_str(), job.id.as_str()), ("phi0.84", "abc123"));
        assert_eq!(
            (job.n, job.seed, job.transient),
            (1000, 3, DEFAULT_TRANSIENT)
        );
        assert_eq!(job.state, None);
        assert_eq!(job.energy, None);
        std::fs::write(dir.join("scene.json"), r#"{"phi":0.84}"#).unwrap();
        let err = read_job(&dir).unwrap_err().to_string();
        assert!(err.contains("shear_rate"), "{err}");
        let _ = std::fs::remove_dir_all(dir.parent().unwrap().parent().unwrap());
    }
}
