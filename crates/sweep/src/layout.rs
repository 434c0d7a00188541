//! Where everything lives under `results/<sweep>/`: the one place that knows file names (see
//! `crates/sweep/LAYOUT.md` for the reader's view).

use crate::grid::Job;
use std::path::{Path, PathBuf};

// The names are the contract's (`durian-contract`), shared with `collect`.
pub use durian_contract::files::{
    CHECKPOINT_PREFIX, CHECKPOINT_SUFFIX, CORRUPT_SUFFIX, EXTEND_FILE, FINAL_FILE, JOBS_DIR,
    LOCK_FILE, LOG_FILE, MANIFEST_FILE, OUTPUTS_FILE, ROWS_SUFFIX, SCENE_FILE, SERIES_FILE,
    SNAPSHOTS_DIR, STATUS_FILE, SUMMARY_FILE,
};

/// The results root a sweep file's results go under when no `--results` is given: beside the
/// `sweeps/` folder holding the file (`<project>/sweeps/x.toml` → `<project>/results`), so a
/// command run from another directory finds the same results; for a file elsewhere, `results`
/// in the current directory.
pub fn default_results_root(sweep_file: &Path) -> PathBuf {
    match sweep_file.parent() {
        Some(dir) if dir.file_name().is_some_and(|n| n == "sweeps") => dir
            .parent()
            .map_or_else(|| PathBuf::from("results"), |p| p.join("results")),
        _ => PathBuf::from("results"),
    }
}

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
        self.root.join(JOBS_DIR)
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

#[cfg(test)]
mod tests {
    use super::default_results_root;
    use std::path::{Path, PathBuf};

    #[test]
    fn results_sit_beside_the_sweeps_folder() {
        let r = |p: &str| default_results_root(Path::new(p));
        assert_eq!(r("sweeps/quick.toml"), PathBuf::from("results"));
        assert_eq!(
            r("/work/main/sweeps/x.toml"),
            PathBuf::from("/work/main/results")
        );
        assert_eq!(r("../proj/sweeps/x.toml"), PathBuf::from("../proj/results"));
        assert_eq!(r("/tmp/x.toml"), PathBuf::from("results"));
        assert_eq!(r("x.toml"), PathBuf::from("results"));
    }
}
