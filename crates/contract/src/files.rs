//! File and folder names of `results/<sweep>/` (see `crates/sweep/LAYOUT.md`).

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
/// The lane velocity correlation C(y) of a job that measured it (`corr_every`).
pub const CORR_FILE: &str = "corr.parquet";
/// The relative-velocity histograms of a job that measured them (`dv_every`).
pub const DV_HIST_FILE: &str = "dv_hist.parquet";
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
