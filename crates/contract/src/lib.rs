//! `durian-contract`: the on-disk contract every other crate reads or writes, defined once.
//!
//! What lives here is what a file on disk promises a reader: the names of the files in a job
//! folder and a results folder ([`files`]), the words of a job's state ([`JobState`]), the
//! columns of a job's time series with their units ([`SERIES_COLUMNS`]) and the transient
//! `collect` drops when a scene says nothing ([`DEFAULT_TRANSIENT`]). `durian-core` writes the
//! series with these columns, `durian-sweep` lays out job folders with these names and states,
//! `durian-collect` reads them, and none of them re-declares any of it.
//!
//! The one atomic write every crate uses is here too ([`atomic`]): a reader of any file of the
//! contract sees the old content or the new one, never a torn file.
//!
//! This crate must stay a leaf: no dependency but `serde`, no physics.
#![warn(missing_docs)]

use serde::{Deserialize, Serialize};

pub mod energy;

/// The one atomic write: temporary file beside the target, fsync, rename, fsync of the folder.
///
/// Temporary files are named `.<name>.tmp-<pid>-<n>`, so whoever cleans a folder can tell a
/// live writer's from a dead one's by the pid ([`atomic::temp_pid`]).
pub mod atomic {
    use std::fs::File;
    use std::io::{self, Write};
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicU64, Ordering};

    static COUNTER: AtomicU64 = AtomicU64::new(0);

    /// A temporary path beside `path`, unique to this process and call.
    pub fn temp_path(path: &Path) -> PathBuf {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
    }

    /// The pid in a temporary file name made by [`temp_path`] (or the older `.<name>.tmp-<pid>`).
    pub fn temp_pid(file_name: &str) -> Option<u32> {
        let (_, tail) = file_name.strip_prefix('.')?.rsplit_once(".tmp-")?;
        tail.split('-').next()?.parse().ok()
    }

    /// A temporary file unchanged this long is left over even if its pid is in use here: on a
    /// cluster the pid may be another node's, and a live writer renames its file within
    /// seconds.
    pub const TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(600);

    /// Who else may be writing the folder a cleaner looks at.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Writers {
        /// Only holders of a lock the caller now holds (a job folder under its `flock`): every
        /// temporary file in it is a dead holder's.
        Excluded,
        /// Anyone, on any node of a shared file system (tables, a sweep's folders).
        Anyone,
    }

    /// The one rule for a leftover temporary file (`.<name>.tmp-<pid>-<n>`), returning its size
    /// when it is one: with [`Writers::Excluded`] every temporary file is; with
    /// [`Writers::Anyone`] only one whose pid is not alive here *and* that has not changed for
    /// [`TEMP_AGE`], because a pid we cannot see may be a live writer on another node.
    pub fn stale_temp(path: &Path, writers: Writers) -> io::Result<Option<u64>> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(pid) = temp_pid(&name) else {
            return Ok(None);
        };
        let meta = match std::fs::symlink_metadata(path) {
            Ok(m) if m.is_file() => m,
            Ok(_) => return Ok(None),
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e),
        };
        if writers == Writers::Anyone {
            let age = meta
                .modified()
                .ok()
                .and_then(|t| t.elapsed().ok())
                .unwrap_or_default();
            if pid_alive(pid) || age < TEMP_AGE {
                return Ok(None);
            }
        }
        Ok(Some(meta.len()))
    }

    /// Removes the leftover temporary files directly in `dir` by [`stale_temp`]'s rule; returns
    /// how many. A missing folder removes nothing.
    pub fn remove_stale_temps(dir: &Path, writers: Writers) -> io::Result<usize> {
        let entries = match std::fs::read_dir(dir) {
            Ok(e) => e,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
            Err(e) => return Err(e),
        };
        let mut removed = 0;
        for entry in entries {
            let path = entry?.path();
            if stale_temp(&path, writers)?.is_some() {
                match std::fs::remove_file(&path) {
                    Ok(()) => removed += 1,
                    Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(removed)
    }

    /// Whether a process with this pid exists on this machine (`/proc`, so Linux; elsewhere
    /// every writer counts as alive, so only [`Writers::Excluded`] removes anything).
    fn pid_alive(pid: u32) -> bool {
        if pid == std::process::id() || !Path::new("/proc/self").exists() {
            return true;
        }
        Path::new(&format!("/proc/{pid}")).exists()
    }

    /// Flushes a folder's entries (a rename) to disk.
    pub fn sync_dir(dir: &Path) -> io::Result<()> {
        File::open(dir)?.sync_all()
    }

    /// Makes `path` atomically from `fill`, which writes a temporary path (it may fail with its
    /// own error type); then fsync, rename, fsync of the folder. On any failure the temporary
    /// file is removed and `path` is untouched.
    pub fn write_with<E: From<io::Error>>(
        path: &Path,
        fill: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<(), E> {
        let tmp = temp_path(path);
        let result = fill(&tmp).and_then(|()| {
            File::open(&tmp)?.sync_all()?;
            std::fs::rename(&tmp, path)?;
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            sync_dir(dir)?;
            Ok(())
        });
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }

    /// Writes `bytes` to `path` atomically ([`write_with`]).
    pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
        write_with(path, |tmp| {
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(tmp)?;
            f.write_all(bytes)
        })
    }
}

/// File and folder names of `results/<sweep>/` (see `crates/sweep/LAYOUT.md`).
pub mod files {
    /// The sweep's manifest: the plan and the sweep's identity.
    pub const MANIFEST_FILE: &str = "manifest.json";
    /// The folder of job folders.
    pub const JOBS_DIR: &str = "jobs";
    /// The folder `collect` writes its tables to.
    pub const TABLES_DIR: &str = "tables";
    /// The job's resolved scene (flat JSON, every key explicit).
    pub const SCENE_FILE: &str = "scene.json";
    /// The job's state: `{"state": "done"|"partial"|"running"|"failed"|"pending", "strain": …}`.
    pub const STATUS_FILE: &str = "status.json";
    /// Append-only human log of the job's runs, resumes, checkpoints and errors.
    pub const LOG_FILE: &str = "log";
    /// The `flock` target; its presence means nothing, only a held lock does.
    pub const LOCK_FILE: &str = "lock";
    /// The sampled time series.
    pub const SERIES_FILE: &str = "series.parquet";
    /// Steps, wall time (summed across resumes), steps/s, solver statistics.
    pub const SUMMARY_FILE: &str = "summary.json";
    /// The final configuration (same format as an init file).
    pub const FINAL_FILE: &str = "final.json";
    /// Size and sha256 of every output of a finished job.
    pub const OUTPUTS_FILE: &str = "outputs.json";
    /// A finished job's state at its last checkpoint boundary, kept so that a longer job of the
    /// same scene continues from it (checkpoint format; not an output, so deleting it to save
    /// space leaves the job intact).
    pub const EXTEND_FILE: &str = "extend.ckpt";
    /// Configuration snapshots, `snapshots/snap_NNNNN.json`.
    pub const SNAPSHOTS_DIR: &str = "snapshots";
    /// Checkpoint file names are `checkpoint-<seq, 6 digits>.ckpt`.
    pub const CHECKPOINT_PREFIX: &str = "checkpoint-";
    /// See [`CHECKPOINT_PREFIX`].
    pub const CHECKPOINT_SUFFIX: &str = ".ckpt";
    /// Suffix given to a checkpoint that failed verification (kept for inspection, never read).
    pub const CORRUPT_SUFFIX: &str = ".corrupt";
}

/// Where a job stands: the `state` of its `status.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Not started (no status file yet).
    Pending,
    /// A process holds the job's lock and is advancing it (or held it and was killed: `sweep
    /// status` checks the lock and shows such jobs as partial).
    Running,
    /// Stopped at a checkpoint before the end; the next run resumes it.
    Partial,
    /// Finished: series, summary, final configuration and `outputs.json` are written.
    Done,
    /// Stopped by an error (divergence, panic, bad scene); `error` says why.
    Failed,
    /// Never written: how `sweep status` shows a job whose status says done but whose outputs
    /// do not verify; the next `sweep run` runs it again.
    Damaged,
}

impl JobState {
    /// Every state, in the order above.
    pub const ALL: &'static [JobState] = &[
        JobState::Pending,
        JobState::Running,
        JobState::Partial,
        JobState::Done,
        JobState::Failed,
        JobState::Damaged,
    ];

    /// The word used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Partial => "partial",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Damaged => "damaged",
        }
    }

    /// The state named by `word`, if any.
    pub fn parse(word: &str) -> Option<JobState> {
        JobState::ALL.iter().copied().find(|s| s.as_str() == word)
    }
}

/// Transient (strain units) `collect` drops when neither the scene nor the command line says
/// otherwise (thesis §2.3); the scene's `transient` defaults to it.
pub const DEFAULT_TRANSIENT: f64 = 1.5;

/// One column of a job's time series: name, unit, meaning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    /// Column name in `series.parquet`.
    pub name: &'static str,
    /// Unit in simulation units (length r_small, time b/k, stress k).
    pub unit: &'static str,
    /// What the column holds.
    pub doc: &'static str,
}

/// Columns of `series.parquet`, in file order (the order of `durian_core::Sample::values`).
pub const SERIES_COLUMNS: &[Column] = &[
    Column {
        name: "step",
        unit: "1",
        doc: "step index",
    },
    Column {
        name: "time",
        unit: "b/k",
        doc: "time",
    },
    Column {
        name: "strain",
        unit: "1",
        doc: "accumulated strain",
    },
    Column {
        name: "sxx_e",
        unit: "k",
        doc: "elastic stress xx (Born-Huang, Cauchy sign)",
    },
    Column {
        name: "sxy_e",
        unit: "k",
        doc: "elastic shear stress xy = -(1/V) sum r_x f_y; positive drives the flow",
    },
    Column {
        name: "syx_e",
        unit: "k",
        doc: "elastic stress yx",
    },
    Column {
        name: "syy_e",
        unit: "k",
        doc: "elastic stress yy",
    },
    Column {
        name: "sxx_v",
        unit: "k",
        doc: "viscous stress xx",
    },
    Column {
        name: "sxy_v",
        unit: "k",
        doc: "viscous shear stress xy",
    },
    Column {
        name: "syx_v",
        unit: "k",
        doc: "viscous stress yx (differs from xy: no torque balance)",
    },
    Column {
        name: "syy_v",
        unit: "k",
        doc: "viscous stress yy",
    },
    Column {
        name: "pressure_e",
        unit: "k",
        doc: "elastic pressure -(sxx_e+syy_e)/2",
    },
    Column {
        name: "pressure_v",
        unit: "k",
        doc: "viscous pressure -(sxx_v+syy_v)/2",
    },
    Column {
        name: "energy",
        unit: "k r_s^2",
        doc: "elastic energy per bubble, sum k delta^2/2 / N",
    },
    Column {
        name: "contacts",
        unit: "1",
        doc: "number of contacts",
    },
    Column {
        name: "z",
        unit: "1",
        doc: "contact number 2 Z / N",
    },
    Column {
        name: "z_nr",
        unit: "1",
        doc: "contact number without rattlers",
    },
    Column {
        name: "rattlers",
        unit: "1",
        doc: "number of rattlers (fewer than 3 contacts, removed iteratively)",
    },
    Column {
        name: "solver_iterations",
        unit: "1",
        doc: "CG iterations of this step's velocity solve (0: direct)",
    },
    Column {
        name: "solver_residual",
        unit: "1",
        doc: "relative force-balance residual of this step's solve",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_round_trip_through_their_words() {
        for s in JobState::ALL {
            assert_eq!(JobState::parse(s.as_str()), Some(*s));
        }
        assert_eq!(JobState::parse("finished"), None);
    }

    #[test]
    fn atomic_write_replaces_leaves_no_temp_and_names_its_pid() {
        let dir = std::env::temp_dir().join(format!("durian-contract-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.json");
        atomic::write(&p, b"one").unwrap();
        atomic::write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let failed: Result<(), std::io::Error> =
            atomic::write_with(&p, |_| Err(std::io::Error::other("disk full")));
        assert!(failed.is_err());
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"two",
            "a failed write keeps the old file"
        );
        let tmp = atomic::temp_path(&p);
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(atomic::temp_pid(name), Some(std::process::id()));
        assert_eq!(atomic::temp_pid(".t.parquet.tmp-42"), Some(42));
        assert_eq!(atomic::temp_pid("series.parquet"), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn series_columns_are_unique_and_documented() {
        let mut names: Vec<&str> = SERIES_COLUMNS.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), SERIES_COLUMNS.len());
        assert!(SERIES_COLUMNS
            .iter()
            .all(|c| !c.unit.is_empty() && !c.doc.is_empty()));
    }
}
