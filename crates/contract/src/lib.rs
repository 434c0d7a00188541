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

/// The numerics a job ran under. Within one version every result is bit-identical for the same
/// scene and seed, whatever the machine's thread count and however often the job was resumed;
/// a new version may change the last bits of trajectories (and averages within their error
/// bars) once, and says so in its notes. Recorded in every job's `summary.json`, in every
/// checkpoint, and in every collected table's metadata.
/// 1: the numerics up to and including the streaming of samples (issue 29).
pub const NUMERICS_VERSION: u32 = 1;

/// A running job's growing tables as append-only row streams (`<stem>.rows`): a job appends the
/// rows it took since its last checkpoint, fsyncs, and only then writes the checkpoint, which
/// records how many rows of each stream it covers; a resume truncates each stream to that
/// count. So neither a job's memory nor its checkpoints grow with its length, and the Parquet
/// tables are written once, from the streams, when the job is done.
///
/// Format: the line `durian-rows 1`, the column count as a little-endian `u32`, then the rows,
/// each that many little-endian `f64`. A torn last row (a kill mid-append) is ignored.
pub mod rows {
    use std::fs::{File, OpenOptions};
    use std::io::{self, Read, Seek, SeekFrom, Write};
    use std::path::Path;

    const MAGIC: &[u8] = b"durian-rows 1\n";
    const HEADER: u64 = MAGIC.len() as u64 + 4;

    fn bad(path: &Path, what: &str) -> io::Error {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {what}", path.display()),
        )
    }

    fn check_header(path: &Path, file: &mut File, ncols: usize) -> io::Result<()> {
        let mut head = vec![0u8; HEADER as usize];
        file.seek(SeekFrom::Start(0))?;
        file.read_exact(&mut head)
            .map_err(|_| bad(path, "not a row stream (short header)"))?;
        if &head[..MAGIC.len()] != MAGIC {
            return Err(bad(path, "not a row stream (bad header)"));
        }
        let n = u32::from_le_bytes(head[MAGIC.len()..].try_into().expect("4 bytes"));
        if n as usize != ncols {
            return Err(bad(path, &format!("rows of {n} columns, expected {ncols}")));
        }
        Ok(())
    }

    fn row_bytes(ncols: usize) -> u64 {
        8 * ncols as u64
    }

    /// Whole rows in the stream at `path` (0 if it does not exist).
    pub fn count(path: &Path, ncols: usize) -> io::Result<u64> {
        let mut file = match File::open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
            Err(e) => return Err(e),
        };
        let len = file.metadata()?.len();
        if len == 0 {
            return Ok(0);
        }
        check_header(path, &mut file, ncols)?;
        Ok((len.saturating_sub(HEADER)) / row_bytes(ncols))
    }

    /// Appends `rows` (each of `ncols` values) to the stream at `path`, creating it, and
    /// fsyncs; returns the rows it now holds.
    pub fn append(path: &Path, ncols: usize, rows: &[Vec<f64>]) -> io::Result<u64> {
        let have = count(path, ncols)?;
        let mut file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(path)?;
        if file.metadata()?.len() < HEADER {
            file.set_len(0)?;
            file.write_all(MAGIC)?;
            file.write_all(&(ncols as u32).to_le_bytes())?;
        }
        // Past the last whole row: a torn row of a killed append is overwritten.
        file.seek(SeekFrom::Start(HEADER + have * row_bytes(ncols)))?;
        let mut buf = Vec::with_capacity(rows.len() * ncols * 8);
        for row in rows {
            if row.len() != ncols {
                return Err(bad(
                    path,
                    &format!("a row of {} values, expected {ncols}", row.len()),
                ));
            }
            for v in row {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        file.write_all(&buf)?;
        let total = have + rows.len() as u64;
        file.set_len(HEADER + total * row_bytes(ncols))?;
        file.sync_all()?;
        Ok(total)
    }

    /// Cuts the stream at `path` to its first `rows` rows (removing it for 0); `false` if it
    /// holds fewer (the stream does not match the checkpoint that asks for them).
    pub fn truncate(path: &Path, ncols: usize, rows: u64) -> io::Result<bool> {
        if rows == 0 {
            return match std::fs::remove_file(path) {
                Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
                _ => Ok(true),
            };
        }
        if count(path, ncols)? < rows {
            return Ok(false);
        }
        let file = OpenOptions::new().write(true).open(path)?;
        file.set_len(HEADER + rows * row_bytes(ncols))?;
        file.sync_all()?;
        Ok(true)
    }

    /// The first `limit` (default: all) whole rows of the stream at `path`.
    pub fn read(path: &Path, ncols: usize, limit: Option<u64>) -> io::Result<Vec<Vec<f64>>> {
        let n = count(path, ncols)?.min(limit.unwrap_or(u64::MAX));
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut file = File::open(path)?;
        file.seek(SeekFrom::Start(HEADER))?;
        let mut buf = vec![0u8; (n * row_bytes(ncols)) as usize];
        file.read_exact(&mut buf)?;
        Ok(buf
            .chunks_exact(ncols * 8)
            .map(|row| {
                row.chunks_exact(8)
                    .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                    .collect()
            })
            .collect())
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn append_truncate_read_round_trip_bit_exact() {
            let dir = std::env::temp_dir().join(format!("durian-rows-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let p = dir.join("s.rows");
            let _ = std::fs::remove_file(&p);
            assert_eq!(count(&p, 3).unwrap(), 0);
            let a = vec![
                vec![1.0, 1.0 / 3.0, -0.0],
                vec![f64::MIN_POSITIVE, 2.0, 3.0],
            ];
            assert_eq!(append(&p, 3, &a).unwrap(), 2);
            assert_eq!(append(&p, 3, &[vec![7.0, 8.0, 9.0]]).unwrap(), 3);
            let back = read(&p, 3, None).unwrap();
            assert_eq!(back.len(), 3);
            assert_eq!(back[0][1].to_bits(), (1.0f64 / 3.0).to_bits());
            assert_eq!(back[0][2].to_bits(), (-0.0f64).to_bits());
            // A torn row (a kill mid-append) is not a row, and the next append replaces it.
            let mut f = OpenOptions::new().append(true).open(&p).unwrap();
            f.write_all(&[1, 2, 3]).unwrap();
            drop(f);
            assert_eq!(count(&p, 3).unwrap(), 3);
            assert_eq!(append(&p, 3, &[vec![4.0, 5.0, 6.0]]).unwrap(), 4);
            assert_eq!(read(&p, 3, None).unwrap()[3], vec![4.0, 5.0, 6.0]);
            assert!(truncate(&p, 3, 2).unwrap());
            assert_eq!(read(&p, 3, None).unwrap(), a);
            assert!(!truncate(&p, 3, 5).unwrap(), "fewer rows than asked for");
            assert!(count(&p, 4).is_err(), "wrong column count");
            assert!(truncate(&p, 3, 0).unwrap());
            assert!(!p.exists());
            std::fs::remove_dir_all(&dir).unwrap();
        }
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
    /// Suffix of a running job's append-only row streams (`series.rows`, `steps.rows`, see
    /// [`crate::rows`]): its growing tables on disk, removed once the job is done.
    pub const ROWS_SUFFIX: &str = ".rows";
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
