//! Running a plan: a rayon pool of `--jobs` threads, one job per thread, each job locked,
//! checkpointed, resumable and isolated from the others' failures.
//!
//! This file owns the pool and the run's types; `job` runs one job, `summary` checks the flags
//! of `sweep run` and says how a run ended. One job's life ([`run_job`]): take its `flock` (or leave it to whoever holds it) → read its
//! status (done: skip; failed: skip unless `retry_failed`) → resume from the newest checkpoint
//! that verifies, else start fresh → advance in short chunks, checkpointing at a step boundary
//! every `checkpoint_wall` seconds and `checkpoint_strain` strain units and when the stop flag is
//! raised → write series, summary and final configuration, and last `status.json` = done (the
//! commit point), then drop its checkpoints.
//!
//! Because a checkpoint is taken only at a solver boundary and the trajectory does not depend on
//! where chunks end, a job resumed any number of times produces the same bits as one run through.
//! Jobs locked by another process are retried after this process's own queue is empty, so a
//! process killed mid-job is taken over by any survivor.

mod folder;
mod job;
mod parquet;
mod streams;
mod summary;
mod thermo;
pub(crate) use folder::checkpoint_limit;
pub use job::{run_job, JobContext};
pub use parquet::ParquetWriter;
pub use summary::{RunEnd, RunFlags};

use crate::error::SweepError;
use crate::grid::{Job, Plan};
use crate::integrity;
use crate::io::{self, Kind};
use crate::layout::{self, SweepDir};
use crate::status::{JobStatus, State, StatusFile};
use crate::StopFlag;
use durian_contract::{Manifest, ManifestJob};
use durian_core::{Column, Progress, ResolvedScene};
use serde_json::Value;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// Writes a job's time series: [`ParquetWriter`] in every run, another writer in tests that
/// check what the runner does with the rows. `path` is a temporary file the runner then fsyncs
/// and renames into place.
pub trait JobWriter: Sync {
    /// Writes `rows` (each in `columns` order) of a job of `scene` to `path` (the scene is for
    /// the file's provenance metadata, as `durian run` writes it).
    fn write_series(
        &self,
        path: &Path,
        scene: &ResolvedScene,
        columns: &[Column],
        rows: &[Vec<f64>],
    ) -> Result<(), String>;

    /// Reads back the rows (in `columns` order) of a table this writer wrote, for a job that
    /// extends a finished shorter one and starts with its rows.
    fn read_rows(&self, path: &Path, columns: &[Column]) -> Result<Vec<Vec<f64>>, String>;
}

/// Hears what the runner does, for progress bars and log lines; every method may be called from
/// any worker thread.
pub trait Observer: Sync {
    /// Before any job starts: jobs selected, and how many are already done.
    fn planned(&self, _selected: &[&Job], _already_done: usize) {}
    /// A job starts or resumes (`from` is the progress it resumes from).
    fn job_started(&self, _job: &Job, _from: Option<Progress>) {}
    /// A job advanced (called every chunk, about four times a second).
    fn job_progress(&self, _job: &Job, _progress: &Progress, _steps_per_second: f64) {}
    /// A job stopped, for any reason.
    fn job_finished(&self, _job: &Job, _outcome: &Outcome) {}
    /// Something worth telling a person about a job (also written to its log, except the note
    /// that the job is held by another process and this one waits for it).
    fn note(&self, _job: &Job, _text: &str) {}
}

/// An observer that hears nothing.
pub struct Silent;
impl Observer for Silent {}

/// How to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Jobs run at once (threads of the pool).
    pub jobs: usize,
    /// Wall time between checkpoints (zero: every chunk).
    pub checkpoint_wall: Duration,
    /// Strain between checkpoints.
    pub checkpoint_strain: f64,
    /// Re-run jobs recorded as failed.
    pub retry_failed: bool,
    /// Wait for jobs another process holds and take them over if it dies (else skip them).
    pub wait_for_locked: bool,
    /// Wall time between a job's thermo log lines (strain, σᵉxy, p, z, E, steps/s); zero: none.
    pub thermo_every: Duration,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: crate::cores(),
            checkpoint_wall: Duration::from_secs(60),
            checkpoint_strain: 1.0,
            retry_failed: false,
            wait_for_locked: true,
            thermo_every: Duration::from_secs(300),
        }
    }
}

/// How one job's turn ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Ran to the end now.
    Done {
        /// Wall seconds, summed across resumes.
        wall_seconds: f64,
        /// Steps per wall second over the whole job.
        steps_per_second: f64,
    },
    /// Was already done.
    AlreadyDone,
    /// Failed now (diverged, panicked, bad scene or checkpoint); the reason.
    Failed(String),
    /// Recorded as failed earlier and not retried.
    SkippedFailed(String),
    /// Stopped by the stop flag after a checkpoint, at this strain.
    Interrupted {
        /// Strain reached and checkpointed.
        strain: f64,
    },
    /// Another process holds the job (and waiting was off, or we were stopped while waiting).
    Locked,
}

/// What a run did, job by job.
#[derive(Debug, Default)]
pub struct RunReport {
    /// (job name, outcome) in completion order.
    pub outcomes: Vec<(String, Outcome)>,
    /// I/O errors that stopped jobs (full disk, permissions); the run stopped after the first.
    pub io_errors: Vec<String>,
    /// Selected jobs already done (and intact) before the run started: a run stopped early
    /// never reaches some of them, so `outcomes` alone would not count them.
    pub done_before: usize,
}

impl RunReport {
    /// Jobs with this kind of outcome.
    pub fn count(&self, pred: impl Fn(&Outcome) -> bool) -> usize {
        self.outcomes.iter().filter(|(_, o)| pred(o)).count()
    }

    /// Whether every selected job is done now.
    pub fn all_done(&self) -> bool {
        self.io_errors.is_empty()
            && self
                .outcomes
                .iter()
                .all(|(_, o)| matches!(o, Outcome::Done { .. } | Outcome::AlreadyDone))
    }
}

/// How often a running job refreshes its `status.json` between checkpoints (for `sweep status`).
pub const STATUS_REFRESH: Duration = Duration::from_secs(10);

/// The sweep file's absolute path, as recorded in the manifest (`source_path`).
fn source_path(spec: &crate::SweepSpec) -> String {
    std::fs::canonicalize(&spec.path)
        .or_else(|_| std::path::absolute(&spec.path))
        .unwrap_or_else(|_| spec.path.clone())
        .display()
        .to_string()
}

/// Refuses a results folder whose `manifest.json` was written for a different sweep file: one
/// at another path whose plan is not this one's (a file with the same stem elsewhere). The same
/// file, edited, is accepted (its plan changes; the manifest follows it), and so is an equal
/// plan from another path (a moved checkout). A manifest from before `source_path` and
/// `plan_sha256` were recorded is accepted. Nothing is written.
pub fn check_identity(
    plan: &Plan,
    dir: &SweepDir,
    spec: &crate::SweepSpec,
) -> Result<(), SweepError> {
    let Ok(bytes) = std::fs::read(dir.manifest()) else {
        return Ok(());
    };
    let Ok(m) = serde_json::from_slice::<Manifest<Value>>(&bytes) else {
        return Ok(());
    };
    let (recorded, hash) = (m.source_path.as_str(), m.plan_sha256.as_str());
    if recorded.is_empty() || hash.is_empty() {
        return Ok(());
    }
    if recorded == source_path(spec) || hash == plan.sha256() {
        return Ok(());
    }
    Err(SweepError::ForeignResults {
        results: dir.root.clone(),
        recorded: recorded.to_string(),
        given: spec.path.display().to_string(),
        sweep: plan.sweep.clone(),
    })
}

/// Writes `results/<sweep>/manifest.json`: the plan, readable, with the sweep's identity
/// (the sweep file's path and [`Plan::sha256`]) after [`check_identity`] accepts the folder.
/// Deterministic content, so two processes writing it at once write the same bytes.
pub fn write_manifest(
    plan: &Plan,
    dir: &SweepDir,
    spec: &crate::SweepSpec,
) -> Result<(), SweepError> {
    check_identity(plan, dir, spec)?;
    let manifest = Manifest::<Value> {
        axis_keys: plan.axis_keys.clone(),
        base: spec.base.clone(),
        description: spec.description.clone(),
        format: durian_contract::MANIFEST_FORMAT.to_string(),
        job_count: plan.jobs.len(),
        jobs: plan
            .jobs
            .iter()
            .map(|j| ManifestJob {
                dir: format!("{}/{}", layout::JOBS_DIR, j.dir_name()),
                id: j.id.clone(),
                name: j.name.clone(),
                point: j.point.clone(),
                target_strain: j.target_strain(),
                total_steps: j.total_steps,
            })
            .collect(),
        plan_sha256: plan.sha256(),
        source: spec.path.display().to_string(),
        source_path: source_path(spec),
        source_sha256: spec.source_sha256.clone(),
        sweep: plan.sweep.clone(),
    };
    std::fs::create_dir_all(dir.jobs()).map_err(|e| SweepError::io(dir.jobs(), e))?;
    let mut text = serde_json::to_vec_pretty(&manifest).expect("manifest serializes");
    text.push(b'\n');
    io::write_atomic(&dir.manifest(), &text, Kind::Other)
        .map_err(|e| SweepError::io(dir.manifest(), e))
}

/// Runs the selected jobs on a pool of `opts.jobs` threads, most expensive first. Returns when
/// every job is done, failed, or skipped, or soon after `stop` is raised (each running job
/// checkpoints first), or after the first I/O error (a full disk would fail every job alike).
pub fn run_jobs(
    jobs: &[&Job],
    dir: &SweepDir,
    opts: &RunOptions,
    writer: &dyn JobWriter,
    observer: &dyn Observer,
    stop: &StopFlag,
) -> Result<RunReport, SweepError> {
    std::fs::create_dir_all(dir.jobs()).map_err(|e| SweepError::io(dir.jobs(), e))?;
    let already = jobs
        .iter()
        .filter(|j| {
            let jd = dir.job(j);
            JobStatus::read(&jd.file(layout::STATUS_FILE))
                .ok()
                .flatten()
                .is_some_and(|s| s.state == State::Done)
                && integrity::verify(&jd.path).is_ok()
        })
        .count();
    observer.planned(jobs, already);
    // Longest first: with uneven jobs (γ̇ spans five decades) this keeps the pool busy to the end.
    let mut order: Vec<&Job> = jobs.to_vec();
    order.sort_by_key(|j| std::cmp::Reverse(j.total_steps.saturating_mul(j.scene.n() as u64)));
    let report = Mutex::new(RunReport {
        done_before: already,
        ..RunReport::default()
    });
    let deferred: Mutex<Vec<&Job>> = Mutex::new(Vec::new());
    let io_failed = StopFlag::new();
    let halt = || stop.is_raised() || io_failed.is_raised();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .thread_name(|i| format!("durian-job-{i}"))
        .build()
        .map_err(|e| SweepError::Usage(format!("cannot start {} threads: {e}", opts.jobs)))?;
    let record = |job: &Job, result: Result<Outcome, SweepError>| {
        let mut r = report.lock().expect("report lock");
        match result {
            Ok(outcome) => {
                observer.job_finished(job, &outcome);
                r.outcomes.push((job.name.clone(), outcome));
            }
            Err(e) => {
                io_failed.raise();
                let outcome = Outcome::Failed(format!("stopped by I/O error: {e}"));
                observer.job_finished(job, &outcome);
                r.io_errors.push(format!("{}: {e}", job.name));
            }
        }
    };
    let ctx = JobContext {
        opts,
        writer,
        observer,
        stop,
    };
    let next = AtomicUsize::new(0);
    pool.scope(|s| {
        for _ in 0..opts.jobs.max(1) {
            s.spawn(|_| loop {
                if halt() {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = order.get(i) else { return };
                match run_job(job, &dir.job(job), Some(dir), &ctx, false) {
                    Ok(Outcome::Locked) => deferred.lock().expect("deferred").push(job),
                    other => record(job, other),
                }
            });
        }
    });
    let deferred = deferred.into_inner().expect("deferred");
    if !deferred.is_empty() && !halt() {
        let next = AtomicUsize::new(0);
        pool.scope(|s| {
            for _ in 0..opts.jobs.max(1).min(deferred.len()) {
                s.spawn(|_| loop {
                    if halt() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = deferred.get(i) else { return };
                    let result = run_job(job, &dir.job(job), Some(dir), &ctx, opts.wait_for_locked);
                    record(job, result);
                });
            }
        });
    } else {
        for job in deferred {
            record(job, Ok(Outcome::Locked));
        }
    }
    Ok(report.into_inner().expect("report lock"))
}
