//! Running a plan: a rayon pool of `--jobs` threads, one job per thread, each job locked,
//! checkpointed, resumable and isolated from the others' failures.
//!
//! One job's life ([`run_job`]): take its `flock` (or leave it to whoever holds it) → read its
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

use crate::checkpoint::{self, Envelope};
use crate::error::SweepError;
use crate::extend;
use crate::grid::{Job, Plan};
use crate::integrity;
use crate::io::{self, Kind};
use crate::layout::{self, JobDir, SweepDir};
use crate::lock;
use crate::status::{JobStatus, State};
use crate::StopFlag;
use durian_core::{Checkpoint, Column, Progress, ResolvedScene, SimError, Simulation};
use serde_json::Value;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Writes a job's time series; the binary implements it (Parquet), so this crate never knows
/// the format. `path` is a temporary file the runner then fsyncs and renames into place.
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
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            checkpoint_wall: Duration::from_secs(60),
            checkpoint_strain: 1.0,
            retry_failed: false,
            wait_for_locked: true,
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
    let Ok(m) = serde_json::from_slice::<Value>(&bytes) else {
        return Ok(());
    };
    let (Some(recorded), Some(hash)) = (m["source_path"].as_str(), m["plan_sha256"].as_str())
    else {
        return Ok(());
    };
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
    let jobs: Vec<Value> = plan
        .jobs
        .iter()
        .map(|j| {
            serde_json::json!({
                "name": j.name,
                "id": j.id,
                "dir": format!("jobs/{}", j.dir_name()),
                "point": j.point,
                "target_strain": j.target_strain(),
                "total_steps": j.total_steps,
            })
        })
        .collect();
    let manifest = serde_json::json!({
        "format": "durian-sweep-manifest 1",
        "sweep": plan.sweep,
        "source": spec.path.display().to_string(),
        "source_sha256": spec.source_sha256,
        "source_path": source_path(spec),
        "plan_sha256": plan.sha256(),
        "description": spec.description,
        "axis_keys": plan.axis_keys,
        "base": spec.base,
        "job_count": plan.jobs.len(),
        "jobs": jobs,
    });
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
    let report = Mutex::new(RunReport::default());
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
    let next = AtomicUsize::new(0);
    pool.scope(|s| {
        for _ in 0..opts.jobs.max(1) {
            s.spawn(|_| loop {
                if halt() {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = order.get(i) else { return };
                match run_job(job, dir, opts, writer, observer, stop, false) {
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
                    let result =
                        run_job(job, dir, opts, writer, observer, stop, opts.wait_for_locked);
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

/// Appends to the job log and tells the observer.
fn note(dir: &JobDir, job: &Job, observer: &dyn Observer, text: &str) -> Result<(), SweepError> {
    observer.note(job, text);
    log(dir, text)
}

fn log(dir: &JobDir, text: &str) -> Result<(), SweepError> {
    let path = dir.file(layout::LOG_FILE);
    io::append_line(
        &path,
        &format!("{} pid {} {text}", io::timestamp(), std::process::id()),
    )
    .map_err(|e| SweepError::io(path, e))
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs one job to its end or to the stop flag. `wait` polls for a lock another process holds
/// (taking the job over if that process dies) instead of returning [`Outcome::Locked`].
/// `Err` only for I/O errors on the results folder; physics failures are an [`Outcome`].
pub fn run_job(
    job: &Job,
    sweep: &SweepDir,
    opts: &RunOptions,
    writer: &dyn JobWriter,
    observer: &dyn Observer,
    stop: &StopFlag,
    wait: bool,
) -> Result<Outcome, SweepError> {
    let dir = sweep.job(job);
    std::fs::create_dir_all(&dir.path).map_err(|e| SweepError::io(&dir.path, e))?;
    let lock_path = dir.file(layout::LOCK_FILE);
    let mut told = false;
    let _lock = loop {
        match lock::try_lock(&lock_path).map_err(|e| SweepError::io(&lock_path, e))? {
            Some(l) => break l,
            None if wait && !stop.is_raised() => {
                if !told {
                    // Only the observer hears it: the log belongs to the lock's holder.
                    observer.note(
                        job,
                        "held by another process; waiting to take it over if that process stops",
                    );
                    told = true;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            None => return Ok(Outcome::Locked),
        }
    };
    let status_path = dir.file(layout::STATUS_FILE);
    let previous = JobStatus::read(&status_path).map_err(|e| SweepError::io(&status_path, e))?;
    match &previous {
        Some(s) if s.state == State::Done => match integrity::verify(&dir.path) {
            Ok(_) => {
                tidy_done(job, &dir, observer)?;
                return Ok(Outcome::AlreadyDone);
            }
            Err(d) => note(
                &dir,
                job,
                observer,
                &format!("damaged: {d}; running the job again"),
            )?,
        },
        Some(s) if s.state == State::Failed && !opts.retry_failed => {
            return Ok(Outcome::SkippedFailed(s.error.clone().unwrap_or_default()))
        }
        _ => {}
    }
    let stale = io::remove_stale_temps(&dir.path).map_err(|e| SweepError::io(&dir.path, e))?;
    let scene_path = dir.file(layout::SCENE_FILE);
    let mut scene_text = serde_json::to_vec_pretty(&job.scene.to_flat_json()).expect("scene");
    scene_text.push(b'\n');
    if std::fs::read(&scene_path).ok().as_deref() != Some(&scene_text[..]) {
        io::write_atomic(&scene_path, &scene_text, Kind::Other)
            .map_err(|e| SweepError::io(&scene_path, e))?;
    }
    let mut status = previous.unwrap_or_default();
    status.name = job.name.clone();
    status.id = job.id.clone();
    status.target_strain = job.target_strain();
    status.total_steps = job.total_steps;
    status.error = None;
    status.attempts += 1;
    log(
        &dir,
        &format!(
            "run {} on {} ({})",
            status.attempts,
            io::hostname(),
            job.scene
        ),
    )?;
    if stale > 0 {
        note(
            &dir,
            job,
            observer,
            &format!("removed {stale} temporary file(s) left by a killed process"),
        )?;
    }

    let loaded =
        checkpoint::load::<Checkpoint>(&dir, &job.id).map_err(|e| SweepError::io(&dir.path, e))?;
    for line in &loaded.refused {
        note(&dir, job, observer, line)?;
    }
    let mut seq = loaded.last_seq;
    let mut runs = 1;
    let fail = |status: &mut JobStatus, msg: String| -> Result<Outcome, SweepError> {
        status.state = State::Failed;
        status.error = Some(msg.clone());
        status
            .write(&status_path)
            .map_err(|e| SweepError::io(&status_path, e))?;
        log(&dir, &format!("FAILED: {msg}"))?;
        Ok(Outcome::Failed(msg))
    };
    let mut resumed_seq = 0;
    let resumed = match loaded.envelope {
        Some(env) => {
            runs = env.runs + 1;
            resumed_seq = env.seq;
            match Simulation::from_checkpoint(&job.scene, env.sim) {
                Ok(sim) => Some(sim),
                Err(e) => {
                    note(
                        &dir,
                        job,
                        observer,
                        &format!(
                            "checkpoint {} not usable ({e}); restarting cleanly",
                            env.seq
                        ),
                    )?;
                    None
                }
            }
        }
        None if !loaded.refused.is_empty() => {
            note(
                &dir,
                job,
                observer,
                "no good checkpoint left; restarting cleanly",
            )?;
            None
        }
        None => None,
    };
    let mut from = resumed.as_ref().map(|s| s.progress());
    let was_resumed = resumed.is_some();
    let mut notes = Vec::new();
    let parent = match resumed {
        Some(_) => None,
        None => extend::find_parent(job, sweep, &mut notes)
            .map_err(|e| SweepError::io(sweep.jobs(), e))?,
    };
    for line in &notes {
        note(&dir, job, observer, line)?;
    }
    let mut sim = match (resumed, parent) {
        (Some(sim), _) => sim,
        (None, Some(parent)) => {
            let p = parent.sim.progress();
            log(
                &dir,
                &format!(
                    "extended from {} at step {} strain {}",
                    parent.folder, p.step, p.strain
                ),
            )?;
            from = Some(p);
            parent.sim
        }
        (None, None) => match catch_unwind(|| Simulation::new(&job.scene)) {
            Ok(Ok(sim)) => {
                log(&dir, "started from the beginning")?;
                sim
            }
            Ok(Err(e)) => return fail(&mut status, e.to_string()),
            Err(p) => return fail(&mut status, format!("panic: {}", panic_message(p))),
        },
    };
    if let Some(p) = from.filter(|_| was_resumed) {
        log(
            &dir,
            &format!(
                "resumed from checkpoint {resumed_seq} at step {} strain {}",
                p.step, p.strain
            ),
        )?;
    }
    observer.job_started(job, from);
    status.state = State::Running;
    update_status(&mut status, &sim);
    status
        .write(&status_path)
        .map_err(|e| SweepError::io(&status_path, e))?;

    let started = Instant::now();
    let steps_at_start = sim.progress().step;
    let mut last_ckpt = Instant::now();
    let mut last_status = Instant::now();
    let mut last_ckpt_strain = sim.progress().strain;
    let mut chunk: u64 = 16;
    // The state a longer job of this scene would continue from (see `extend`): taken once,
    // when the run passes its last checkpoint boundary.
    let keep_at = sim.last_boundary_step();
    let mut kept: Option<Envelope<Checkpoint>> = None;
    let keep = |sim: &Simulation, kept: &mut Option<Envelope<Checkpoint>>| {
        let p = sim.progress();
        if kept.is_none() && keep_at == Some(p.step) {
            *kept = Some(Envelope {
                job_id: job.id.clone(),
                seq: 0,
                wall_seconds: sim.summary().wall_seconds,
                runs,
                step: p.step,
                strain: p.strain,
                sim: sim.checkpoint(),
            });
        }
    };
    let save = |sim: &mut Simulation,
                seq: &mut u64,
                status: &mut JobStatus,
                state: State,
                last_ckpt_strain: f64|
     -> Result<Result<(), String>, SweepError> {
        if let Err(e) = sim.advance_to_boundary() {
            return Ok(Err(e.to_string()));
        }
        *seq += 1;
        let p = sim.progress();
        let env = Envelope {
            job_id: job.id.clone(),
            seq: *seq,
            wall_seconds: sim.summary().wall_seconds,
            runs,
            step: p.step,
            strain: p.strain,
            sim: sim.checkpoint(),
        };
        let path = checkpoint::save(&dir, &env).map_err(|e| {
            SweepError::io(
                dir.checkpoint(*seq),
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "{e}; the job keeps its previous checkpoint (strain {last_ckpt_strain}); \
                         free space and run again"
                    ),
                ),
            )
        })?;
        write_series(writer, &dir, sim)?;
        status.state = state;
        update_status(status, sim);
        status
            .write(&status_path)
            .map_err(|e| SweepError::io(&status_path, e))?;
        log(
            &dir,
            &format!(
                "checkpoint {} at step {} strain {}",
                path.file_name().unwrap_or_default().to_string_lossy(),
                p.step,
                p.strain
            ),
        )?;
        Ok(Ok(()))
    };
    loop {
        keep(&sim, &mut kept);
        // Stop on the boundary to keep, not past it.
        let step_now = sim.progress().step;
        let n = match keep_at {
            Some(b) if kept.is_none() && step_now < b => chunk.min(b - step_now),
            _ => chunk,
        };
        let t0 = Instant::now();
        match catch_unwind(AssertUnwindSafe(|| sim.advance(n))) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return fail(&mut status, sim_error(&e)),
            Err(p) => return fail(&mut status, format!("panic: {}", panic_message(p))),
        }
        // Aim at chunks of about a quarter second, so stop and progress stay responsive.
        let dt = t0.elapsed().as_secs_f64().max(1e-6);
        if n == chunk {
            chunk = ((chunk as f64 * 0.25 / dt) as u64).clamp(1, chunk.saturating_mul(4).max(16));
        }
        let p = sim.progress();
        let run_steps = p.step - steps_at_start;
        let rate = run_steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
        status.steps_per_second = rate;
        observer.job_progress(job, &p, rate);
        if sim.is_finished() {
            break;
        }
        if last_status.elapsed() >= STATUS_REFRESH {
            update_status(&mut status, &sim);
            status
                .write(&status_path)
                .map_err(|e| SweepError::io(&status_path, e))?;
            last_status = Instant::now();
        }
        if stop.is_raised() {
            let saved = catch_unwind(AssertUnwindSafe(|| {
                save(
                    &mut sim,
                    &mut seq,
                    &mut status,
                    State::Partial,
                    last_ckpt_strain,
                )
            }))
            .unwrap_or_else(|p| Ok(Err(format!("panic: {}", panic_message(p)))))?;
            if let Err(msg) = saved {
                return fail(&mut status, msg);
            }
            if sim.is_finished() {
                break;
            }
            log(&dir, "stopped by signal after checkpoint")?;
            return Ok(Outcome::Interrupted {
                strain: sim.progress().strain,
            });
        }
        let strain_due =
            job.target_strain() > 0.0 && p.strain - last_ckpt_strain >= opts.checkpoint_strain;
        if last_ckpt.elapsed() >= opts.checkpoint_wall || strain_due {
            let saved = catch_unwind(AssertUnwindSafe(|| {
                save(
                    &mut sim,
                    &mut seq,
                    &mut status,
                    State::Running,
                    last_ckpt_strain,
                )
            }))
            .unwrap_or_else(|p| Ok(Err(format!("panic: {}", panic_message(p)))))?;
            if let Err(msg) = saved {
                return fail(&mut status, msg);
            }
            last_ckpt = Instant::now();
            last_ckpt_strain = sim.progress().strain;
        }
    }
    keep(&sim, &mut kept);
    if kept.is_none() && keep_at.is_some() {
        log(
            &dir,
            "no state kept for extensions (resumed after its last checkpoint boundary)",
        )?;
    }
    finish(job, &dir, writer, &mut sim, &mut status, kept.as_ref())
}

/// Finishes what a process killed right after a job turned done left undone (call holding the
/// job's lock): removes its checkpoints and temporary files, and writes the log's `done:` line
/// if it is missing.
fn tidy_done(job: &Job, dir: &JobDir, observer: &dyn Observer) -> Result<(), SweepError> {
    let left = checkpoint::list(dir).map_err(|e| SweepError::io(&dir.path, e))?;
    if left.is_empty() {
        return Ok(());
    }
    let removed = checkpoint::remove_all(dir).map_err(|e| SweepError::io(&dir.path, e))?;
    io::remove_stale_temps(&dir.path).map_err(|e| SweepError::io(&dir.path, e))?;
    let path = dir.file(layout::LOG_FILE);
    let logged = std::fs::read_to_string(&path)
        .map(|l| l.lines().any(|l| l.contains(" done: ")))
        .unwrap_or(false);
    if !logged {
        let summary: Option<Value> = std::fs::read(dir.file(layout::SUMMARY_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        let steps = summary.as_ref().and_then(|s| s["steps"].as_u64());
        log(
            dir,
            &format!(
                "done: {} steps (the process that finished the job was killed before this line)",
                steps.map_or("?".into(), |s| s.to_string())
            ),
        )?;
    }
    note(
        dir,
        job,
        observer,
        &format!("removed {removed} checkpoint(s) left by a process killed after the job was done"),
    )
}

/// A solver error as a status message.
fn sim_error(e: &SimError) -> String {
    e.to_string()
}

fn update_status(status: &mut JobStatus, sim: &Simulation) {
    let p = sim.progress();
    let summary = sim.summary();
    status.strain = p.strain;
    status.fraction = p.fraction;
    status.step = p.step;
    status.wall_seconds = summary.wall_seconds;
    if status.steps_per_second == 0.0 {
        status.steps_per_second = summary.steps_per_second;
    }
}

/// Writes the series, the tables of switched-on measurements (`corr.parquet`,
/// `dv_hist.parquet`) and pending snapshots (`snapshots/snap_NNNNN.json`). Called after a
/// checkpoint is safe, which still holds the pending snapshots: a crash in between rewrites them.
fn write_series(
    writer: &dyn JobWriter,
    dir: &JobDir,
    sim: &mut Simulation,
) -> Result<(), SweepError> {
    let rows: Vec<Vec<f64>> = sim.samples().iter().map(|s| s.values()).collect();
    let path = dir.file(layout::SERIES_FILE);
    io::write_atomic_with(&path, |tmp| {
        writer.write_series(tmp, sim.scene(), durian_core::Sample::COLUMNS, &rows)
    })
    .map_err(|e| SweepError::io(path, e))?;
    for (stem, columns, rows) in sim.extra_tables() {
        let path = dir.file(&format!("{stem}.parquet"));
        io::write_atomic_with(&path, |tmp| {
            writer.write_series(tmp, sim.scene(), columns, &rows)
        })
        .map_err(|e| SweepError::io(path, e))?;
    }
    let snaps = sim.drain_snapshots();
    if !snaps.is_empty() {
        let sdir = dir.file(layout::SNAPSHOTS_DIR);
        std::fs::create_dir_all(&sdir).map_err(|e| SweepError::io(&sdir, e))?;
        for (k, conf) in snaps {
            write_json(&sdir.join(format!("snap_{k:05}.json")), &conf)?;
        }
    }
    Ok(())
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), SweepError> {
    let mut text = serde_json::to_vec_pretty(value).expect("serializes");
    text.push(b'\n');
    io::write_atomic(path, &text, Kind::Other).map_err(|e| SweepError::io(path, e))
}

/// Writes the results and their `outputs.json`, then `status.json` = done as the commit point,
/// then drops checkpoints.
fn finish(
    job: &Job,
    dir: &JobDir,
    writer: &dyn JobWriter,
    sim: &mut Simulation,
    status: &mut JobStatus,
    kept: Option<&Envelope<Checkpoint>>,
) -> Result<Outcome, SweepError> {
    write_series(writer, dir, sim)?;
    if let Some(env) = kept {
        extend::save(dir, env).map_err(|e| SweepError::io(dir.file(layout::EXTEND_FILE), e))?;
    }
    let summary = sim.summary();
    let mut value = serde_json::to_value(&summary).expect("summary serializes");
    if let Some(map) = value.as_object_mut() {
        map.insert("name".into(), job.name.clone().into());
        map.insert("id".into(), job.id.clone().into());
        map.insert("attempts".into(), status.attempts.into());
    }
    write_json(&dir.file(layout::SUMMARY_FILE), &value)?;
    write_json(&dir.file(layout::FINAL_FILE), &sim.configuration())?;
    integrity::record(dir, &job.id)
        .map_err(|e| SweepError::io(dir.file(layout::OUTPUTS_FILE), e))?;
    status.state = State::Done;
    update_status(status, sim);
    status.steps_per_second = summary.steps_per_second;
    let status_path = dir.file(layout::STATUS_FILE);
    status
        .write(&status_path)
        .map_err(|e| SweepError::io(&status_path, e))?;
    io::fault_after_done();
    log(
        dir,
        &format!(
            "done: {} steps, strain {}, {:.1} s wall, {:.0} steps/s",
            summary.steps, summary.strain, summary.wall_seconds, summary.steps_per_second
        ),
    )?;
    checkpoint::remove_all(dir).map_err(|e| SweepError::io(&dir.path, e))?;
    Ok(Outcome::Done {
        wall_seconds: summary.wall_seconds,
        steps_per_second: summary.steps_per_second,
    })
}
