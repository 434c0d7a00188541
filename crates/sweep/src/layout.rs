//! Where everything lives under `results/<sweep>/`: the one place that knows file names (see
//! `crates/sweep/LAYOUT.md` for the reader's view).

use crate::grid::Job;
use std::path::{Path, PathBuf};

/// The job's resolved scene (flat JSON, every key explicit).
pub const SCENE_FILE: &str = "scene.json";
/// The job's state: `{"state": "done"|"partial"|"running"|"failed"|"pending", "strain": …}`.
pub const STATUS_FILE: &str = "status.json";
/// Append-only human log of the job's runs, resumes, checkpoints and errors.
pub const LOG_FILE: &str = "log";
/// The `flock` target; its presence means nothing, only a held lock does.
pub const LOCK_FILE: &str = "lock";
/// The sampled time series (written by the binary's [`crate::JobWriter`]).
pub const SERIES_FILE: &str = "series.parquet";
/// Steps, wall time (summed across resumes), steps/s, solver statistics.
pub const SUMMARY_FILE: &str = "summary.json";
/// The final configuration (same format as an init file).
pub const FINAL_FILE: &str = "final.json";
/// Checkpoint file names are `checkpoint-<seq, 6 digits>.ckpt`.
pub const CHECKPOINT_PREFIX: &str = "checkpoint-";
/// See [`CHECKPOINT_PREFIX`].
pub const CHECKPOINT_SUFFIX: &str = ".ckpt";
/// Suffix given to a checkpoint that failed verification (kept for inspection, never read).
pub const CORRUPT_SUFFIX: &str = ".corrupt";
/// Size and sha256 of every output of a finished job ([`crate::integrity`]).
pub const OUTPUTS_FILE: &str = "outputs.json";
/// The sweep's manifest.
pub const MANIFEST_FILE: &str = "manifest.json";

/// `results/<sweep>/`.
#[derive(Clone, Debug)]
pub struct SweepDir {
    /// The folder.
    pub root: PathBuf,
}

impl SweepDir {
    /// The folder of sweep `name` under a results root (usually `results`).
    pub fn new(results: &Path, name: &str) -> SweepDir {
        SweepDir {
            root: results.join(name),
        }
    }

    /// `results/<sweep>/jobs/`.
    pub fn jobs(&self) -> PathBuf {
        self.root.join("jobs")
    }

    /// `results/<sweep>/manifest.json`.
    pub fn manifest(&self) -> PathBuf {
        self.root.join(MANIFEST_FILE)
    }

    /// `results/<sweep>/slurm/`: generated sbatch scripts and task output.
    pub fn slurm(&self) -> PathBuf {
        self.root.join("slurm")
    }

    /// The folder of one job.
    pub fn job(&self, job: &Job) -> JobDir {
        JobDir {
            path: self.jobs().join(job.dir_name()),
        }
    }
}

/// `results/<sweep>/jobs/<name>-<id>/`.
#[derive(Clone, Debug)]
pub struct JobDir {
    /// The folder.
    pub path: PathBuf,
}

impl JobDir {
    /// A file in the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// The checkpoint with sequence number `seq`.
    pub fn checkpoint(&self, seq: u64) -> PathBuf {
        self.path
            .join(format!("{CHECKPOINT_PREFIX}{seq:06}{CHECKPOINT_SUFFIX}"))
    }

    /// The sequence number of a checkpoint file name, if it is one.
    pub fn checkpoint_seq(file_name: &str) -> Option<u64> {
        file_name
            .strip_prefix(CHECKPOINT_PREFIX)?
            .strip_suffix(CHECKPOINT_SUFFIX)?
            .parse()
            .ok()
    }
}
