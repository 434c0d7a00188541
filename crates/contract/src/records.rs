//! The typed records of the contract: every JSON file of a job folder or a results folder that
//! more than one crate reads is read (and, where this crate can, written) by one type here.
//!
//! `status.json` and `manifest.json` are written and read by [`JobStatus`] and [`Manifest`].
//! `scene.json` and `summary.json` are written by `durian-core` from its own types (the whole
//! resolved scene, the run's statistics), which this leaf crate cannot name; their readers take
//! the fields they rely on through [`SceneRecord`] and [`SummaryRecord`], and core's tests hold
//! its writers to these records, so a renamed or retyped field fails a test, not a reader.

use crate::energy::EnergyRecord;
use crate::JobState;
use serde::{Deserialize, Deserializer, Serialize};

/// The content of `status.json`, one small file per job saying where it stands: written by
/// the sweep runner, read by `sweep status` and `collect`, by this one type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct JobStatus {
    /// Where the job stands.
    pub state: JobState,
    /// Strain reached (at the last checkpoint, or the end).
    pub strain: f64,
    /// Strain the job runs to (0 for unsheared relaxation).
    pub target_strain: f64,
    /// Fraction of the run done, in [0, 1].
    pub fraction: f64,
    /// Steps done.
    pub step: u64,
    /// Estimated steps of the whole run.
    pub total_steps: u64,
    /// Wall seconds spent, summed across resumes (up to the last checkpoint).
    pub wall_seconds: f64,
    /// Steps per wall second of the latest run.
    pub steps_per_second: f64,
    /// Why the job failed or last stopped.
    pub error: Option<String>,
    /// Readable job name.
    pub name: String,
    /// Job id.
    pub id: String,
    /// Host of the process that wrote this file.
    pub host: String,
    /// Pid of the process that wrote this file.
    pub pid: u32,
    /// How many times a run of this job was started.
    pub attempts: u32,
    /// Unix time of this write.
    pub updated: f64,
}

impl Default for JobStatus {
    fn default() -> Self {
        JobStatus {
            state: JobState::Pending,
            strain: 0.0,
            target_strain: 0.0,
            fraction: 0.0,
            step: 0,
            total_steps: 0,
            wall_seconds: 0.0,
            steps_per_second: 0.0,
            error: None,
            name: String::new(),
            id: String::new(),
            host: String::new(),
            pid: 0,
            attempts: 0,
            updated: 0.0,
        }
    }
}

/// The format line of `manifest.json`.
pub const MANIFEST_FORMAT: &str = "durian-sweep-manifest 1";

/// `results/<sweep>/manifest.json`: the expanded plan and the sweep's identity, written by the
/// sweep runner and read by `collect` and the runner's own identity check, by this one type.
/// `V` is the JSON value type of the reader (scene values; this crate has no JSON). Fields are
/// in alphabetical order, the order the file has always had. Every field has a default, so a
/// manifest of an older durian (without `source_path` or `plan_sha256`) still reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Manifest<V> {
    /// The axis keys of the sweep, in order.
    pub axis_keys: Vec<String>,
    /// The sweep's `[base]` table.
    pub base: std::collections::BTreeMap<String, V>,
    /// The sweep's description, if it has one.
    pub description: Option<String>,
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// Number of jobs.
    pub job_count: usize,
    /// One entry per job of the plan.
    pub jobs: Vec<ManifestJob<V>>,
    /// sha256 of the plan (its jobs' ids in order).
    pub plan_sha256: String,
    /// The sweep file as given.
    pub source: String,
    /// The sweep file's absolute path.
    pub source_path: String,
    /// sha256 of the sweep file's text.
    pub source_sha256: String,
    /// The sweep's name (the file's stem, with `+KEY=VALUE` for overrides).
    pub sweep: String,
}

impl<V> Default for Manifest<V> {
    fn default() -> Self {
        Manifest {
            axis_keys: Vec::new(),
            base: std::collections::BTreeMap::new(),
            description: None,
            format: String::new(),
            job_count: 0,
            jobs: Vec::new(),
            plan_sha256: String::new(),
            source: String::new(),
            source_path: String::new(),
            source_sha256: String::new(),
            sweep: String::new(),
        }
    }
}

/// One job of a [`Manifest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestJob<V> {
    /// The job's folder, relative to the sweep's (`jobs/<name>-<id>`).
    pub dir: String,
    /// Content id.
    pub id: String,
    /// Readable name.
    pub name: String,
    /// The job's value of each axis key.
    pub point: std::collections::BTreeMap<String, V>,
    /// Strain the job runs to.
    pub target_strain: f64,
    /// Planned steps.
    pub total_steps: u64,
}

/// The fields of a job's `scene.json` that readers rely on. The file holds every key of the
/// resolved scene, with every default explicit; a reader that needs the others (collect's
/// detection of the swept keys) keeps the file's map beside this record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// Packing fraction.
    pub phi: f64,
    /// Shear rate γ̇ (k/b).
    pub shear_rate: f64,
    /// Number of bubbles.
    #[serde(deserialize_with = "whole_number")]
    pub n: u64,
    /// Box length along the gradient direction x (r_s).
    pub lx: f64,
    /// Box length along the flow direction y (r_s).
    pub ly: f64,
    /// Dissipation model (`durian`, `mean_field`, `overlap`).
    pub dissipation: String,
    /// Random seed of the start.
    #[serde(deserialize_with = "whole_number")]
    pub seed: u64,
    /// Strain the job runs to.
    pub strain: f64,
    /// Strain excluded from averages as transient (absent: [`crate::DEFAULT_TRANSIENT`]).
    #[serde(default)]
    pub transient: Option<f64>,
    /// The integrator the job ran (absent in files of readers' own fixtures).
    #[serde(default)]
    pub integrator: Option<String>,
}

/// The fields of a job's `summary.json` that readers rely on; every one may be absent (a
/// summary of an older durian), and reads as zero or `None` then.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SummaryRecord {
    /// The numerics version the job ran under ([`crate::NUMERICS_VERSION`]; 0: before it was
    /// recorded).
    pub numerics_version: u32,
    /// Steps done.
    pub steps: u64,
    /// Strain reached.
    pub strain: f64,
    /// Wall time of the stepping (seconds, summed over resumes).
    pub wall_seconds: f64,
    /// Steps per wall second.
    pub steps_per_second: f64,
    /// The energy balance of the run; `None` in a summary written before the record existed,
    /// or after a resume from a checkpoint that predates it.
    pub energy: Option<EnergyRecord>,
}

/// A non-negative integer, also when a writer stored it as a float (`1000.0`).
fn whole_number<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Number {
        Int(u64),
        Float(f64),
    }
    match Number::deserialize(d)? {
        Number::Int(v) => Ok(v),
        Number::Float(x) if x.fract() == 0.0 && (0.0..=u64::MAX as f64).contains(&x) => {
            Ok(x as u64)
        }
        Number::Float(x) => Err(serde::de::Error::custom(format!(
            "{x}: expected a non-negative integer"
        ))),
    }
}
