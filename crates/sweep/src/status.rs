//! `status.json`: one small file per job saying where it stands, rewritten atomically at start,
//! at each checkpoint and at the end. `collect` reads `state` and `strain`; `sweep status` reads
//! all of it, so the table of thousands of jobs needs no shared, growing document.

use crate::io::{self, Kind};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where a job stands: the contract's job states (`durian-contract`), shared with `collect`.
pub use durian_contract::JobState as State;

/// The content of `status.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct JobStatus {
    /// Where the job stands.
    pub state: State,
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
            state: State::Pending,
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

impl JobStatus {
    /// Reads a status file; `Ok(None)` if there is none. A damaged file reads as `None` too
    /// (it is rewritten atomically, so that only happens by hand), which makes the job pending.
    pub fn read(path: &Path) -> std::io::Result<Option<JobStatus>> {
        match std::fs::read(path) {
            Ok(bytes) => Ok(serde_json::from_slice(&bytes).ok()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Writes the status file atomically, stamping host, pid and time.
    pub fn write(&mut self, path: &Path) -> std::io::Result<()> {
        self.host = io::hostname();
        self.pid = std::process::id();
        self.updated = io::unix_now();
        let mut text = serde_json::to_vec_pretty(self).expect("status serializes");
        text.push(b'\n');
        io::write_atomic(path, &text, Kind::Other)
    }
}
