//! One job's run ([`run_job`]), the only one in durian: a sweep maps it over its plan and
//! `durian run` calls it for a one-job folder. Lock, status, resume or start, advance in chunks
//! with checkpoints (panics caught), then finish. A [`JobRun`] holds what the stages share, and
//! [`JobRun::write_status`] is the one place that writes `status.json`. `start` holds where a
//! job starts from (its newest good checkpoint, a finished shorter job it extends, or scratch).

mod start;

use super::folder::{
    checkpoint_limit, log, not_regular, note, panic_message, reinstate_done, sim_error, tidy_done,
    update_status,
};
use super::streams::{
    cut_streams, remove_streams, set_streamed, stream_path, stream_rows, streamed_rows, table_path,
    write_snapshots, write_tables,
};
use super::thermo::Thermo;
use super::{JobWriter, Observer, Outcome, RunOptions, STATUS_REFRESH};
use crate::checkpoint::{self, Envelope};
use crate::error::SweepError;
use crate::extend;
use crate::grid::Job;
use crate::integrity;
use crate::io::{self, Kind};
use crate::layout::{self, JobDir, SweepDir};
use crate::lock;
use crate::status::{JobStatus, State, StatusFile};
use crate::StopFlag;
use durian_core::{Checkpoint, Simulation, EPOCH};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What every job of one run shares: the options, the series writer, who hears about
/// progress, and the stop flag.
#[derive(Clone, Copy)]
pub struct JobContext<'a> {
    /// How to run (checkpoint schedule, retries, thermo lines).
    pub opts: &'a RunOptions,
    /// Writes the series tables.
    pub writer: &'a dyn JobWriter,
    /// Hears progress and notes.
    pub observer: &'a dyn Observer,
    /// Raised to checkpoint and stop.
    pub stop: &'a StopFlag,
}

/// Runs one job in folder `dir` to its end or to the stop flag. `sweep` is the sweep folder
/// whose finished shorter runs of the same scene a fresh job extends (`None` for a lone
/// `durian run`, which then keeps no extension state either). `wait` polls for a lock
/// another process holds (taking the job over if that process dies) instead of returning
/// [`Outcome::Locked`]. `Err` only for I/O errors on the results folder; physics failures and
/// panics are an [`Outcome`].
pub fn run_job(
    job: &Job,
    dir: &JobDir,
    sweep: Option<&SweepDir>,
    ctx: &JobContext,
    wait: bool,
) -> Result<Outcome, SweepError> {
    let JobContext {
        opts,
        writer,
        observer,
        stop,
    } = *ctx;
    let dir = dir.clone();
    std::fs::create_dir_all(&dir.path).map_err(|e| SweepError::io(&dir.path, e))?;
    // A damaged folder is this job's problem, not the sweep's: fail it alone (an I/O error
    // would stop every job, as a full disk should).
    if let Some(msg) = not_regular(&dir) {
        return Ok(Outcome::Failed(msg));
    }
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
        // `outputs.json` is written only after every output, so outputs that verify are a
        // finished job whatever happened to its status file: rewrite it, do not recompute.
        None if dir.file(layout::OUTPUTS_FILE).is_file()
            && integrity::verify(&dir.path).is_ok() =>
        {
            reinstate_done(job, &dir, &status_path, observer)?;
            return Ok(Outcome::AlreadyDone);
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
    let mut run = JobRun {
        job,
        sweep,
        dir,
        writer,
        observer,
        status,
        status_path,
        seq: 0,
        runs: 1,
        last_ckpt_strain: 0.0,
        streamed: Vec::new(),
        numerics_from: None,
    };
    let mut sim = match run.resume_or_start()? {
        Ok(sim) => sim,
        Err(outcome) => return Ok(outcome),
    };
    run.advance(&mut sim, opts, stop)
}

/// What the stages of one job's run share: the job, its folder, its status and checkpoint
/// sequence.
pub(super) struct JobRun<'a> {
    job: &'a Job,
    /// The sweep's folder, where a job to extend is looked for (none for `durian run`).
    sweep: Option<&'a SweepDir>,
    dir: JobDir,
    writer: &'a dyn JobWriter,
    observer: &'a dyn Observer,
    status: JobStatus,
    status_path: PathBuf,
    /// Sequence number of the newest checkpoint.
    seq: u64,
    /// Processes that have run this job, this one included.
    runs: u32,
    /// Strain of the newest checkpoint (or of the start).
    last_ckpt_strain: f64,
    /// Rows in each of the job's streams (`<stem>.rows`), as the next checkpoint records them.
    streamed: Vec<(String, u64)>,
    /// The numerics version of the checkpoint resumed from, when it is not this binary's.
    numerics_from: Option<u32>,
}

impl JobRun<'_> {
    /// Sets the state (and the progress of `sim`), then writes `status.json`: the only writer.
    fn write_status(&mut self, state: State, sim: Option<&Simulation>) -> Result<(), SweepError> {
        self.status.state = state;
        if let Some(sim) = sim {
            update_status(&mut self.status, sim);
        }
        self.status
            .write(&self.status_path)
            .map_err(|e| SweepError::io(&self.status_path, e))
    }

    /// Records a failure in the status and the log.
    fn fail(&mut self, msg: String) -> Result<Outcome, SweepError> {
        self.status.error = Some(msg.clone());
        self.write_status(State::Failed, None)?;
        log(&self.dir, &format!("FAILED: {msg}"))?;
        Ok(Outcome::Failed(msg))
    }

    fn note(&self, text: &str) -> Result<(), SweepError> {
        note(&self.dir, self.job, self.observer, text)
    }

    /// Advances in chunks of about a quarter second to the end (then [`Self::finish`]) or the
    /// stop flag (then a checkpoint), checkpointing on the wall-time and strain schedules.
    fn advance(
        &mut self,
        sim: &mut Simulation,
        opts: &RunOptions,
        stop: &StopFlag,
    ) -> Result<Outcome, SweepError> {
        let started = Instant::now();
        let steps_at_start = sim.progress().step;
        let mut last_ckpt = Instant::now();
        let mut last_status = Instant::now();
        self.last_ckpt_strain = sim.progress().strain;
        let mut chunk: u64 = 16;
        // The state a longer job of this scene would continue from (see `extend`): with a
        // fixed step the last checkpoint boundary before the end, known in advance; with an
        // adaptive one the last boundary it shares with longer runs, so every boundary is
        // visited and the latest shared one kept.
        let keep_at = self.sweep.and(sim.last_boundary_step());
        let mut kept: Option<Envelope<Checkpoint>> = None;
        let mut thermo = Thermo::new(sim);
        loop {
            self.keep(sim, &mut kept);
            // Stop on the boundary to keep, not past it.
            let step_now = sim.progress().step;
            let n = match keep_at {
                Some(b) if kept.is_none() && step_now < b => chunk.min(b - step_now),
                Some(_) => chunk,
                None => chunk.min(EPOCH - step_now % EPOCH),
            };
            let t0 = Instant::now();
            match catch_unwind(AssertUnwindSafe(|| sim.advance(n))) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    // The samples before a divergence are what a user looks at to see why.
                    stream_rows(&self.dir, sim, &mut self.streamed)?;
                    write_tables(self.writer, &self.dir, sim, &self.streamed)?;
                    return self.fail(format!(
                        "{}; the samples before it are in {}",
                        sim_error(&e),
                        layout::SERIES_FILE
                    ));
                }
                Err(p) => return self.fail(format!("panic: {}", panic_message(p))),
            }
            // Aim at chunks of about a quarter second, so stop and progress stay responsive.
            let dt = t0.elapsed().as_secs_f64().max(1e-6);
            if n == chunk {
                chunk =
                    ((chunk as f64 * 0.25 / dt) as u64).clamp(1, chunk.saturating_mul(4).max(16));
            }
            let p = sim.progress();
            let run_steps = p.step - steps_at_start;
            let rate = run_steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
            self.status.steps_per_second = rate;
            self.observer.job_progress(self.job, &p, rate);
            if let Some(line) = thermo.line(sim, rate, opts.thermo_every) {
                self.note(&line)?;
            }
            if sim.is_finished() {
                break;
            }
            if last_status.elapsed() >= STATUS_REFRESH {
                self.write_status(State::Running, Some(sim))?;
                last_status = Instant::now();
            }
            if stop.is_raised() {
                if let Err(msg) = self.save_guarded(sim, State::Partial)? {
                    return self.fail(msg);
                }
                if sim.is_finished() {
                    break;
                }
                log(&self.dir, "stopped by signal after checkpoint")?;
                return Ok(Outcome::Interrupted {
                    strain: sim.progress().strain,
                });
            }
            let strain_due = self.job.target_strain() > 0.0
                && p.strain - self.last_ckpt_strain >= opts.checkpoint_strain;
            if last_ckpt.elapsed() >= opts.checkpoint_wall || strain_due {
                if let Err(msg) = self.save_guarded(sim, State::Running)? {
                    return self.fail(msg);
                }
                last_ckpt = Instant::now();
                self.last_ckpt_strain = sim.progress().strain;
            }
        }
        self.keep(sim, &mut kept);
        if kept.is_none() && self.sweep.is_some() {
            log(
                &self.dir,
                "no state kept for extensions (resumed after its last checkpoint boundary)",
            )?;
        }
        self.finish(sim, kept.as_ref())
    }

    /// Takes the extension state when `sim` stands on the boundary `keep_at`.
    fn keep(&self, sim: &Simulation, kept: &mut Option<Envelope<Checkpoint>>) {
        if self.sweep.is_none() {
            return;
        }
        let p = sim.progress();
        let newer = kept.as_ref().is_none_or(|k| k.step < p.step);
        if newer && sim.at_shared_boundary() {
            *kept = Some(Envelope {
                job_id: self.job.id.clone(),
                seq: 0,
                wall_seconds: sim.summary().wall_seconds,
                runs: self.runs,
                step: p.step,
                strain: p.strain,
                streamed: self.streamed.clone(),
                numerics: durian_contract::NUMERICS_VERSION,
                sim: sim.checkpoint(),
            });
        }
    }

    /// [`Self::save`] with a panic turned into a failure message.
    fn save_guarded(
        &mut self,
        sim: &mut Simulation,
        state: State,
    ) -> Result<Result<(), String>, SweepError> {
        catch_unwind(AssertUnwindSafe(|| self.save(sim, state)))
            .unwrap_or_else(|p| Ok(Err(format!("panic: {}", panic_message(p)))))
    }

    /// Advances to a solver boundary and writes a checkpoint, the series so far and the status
    /// (`Ok(Err)`: the simulation failed on the way to the boundary).
    fn save(
        &mut self,
        sim: &mut Simulation,
        state: State,
    ) -> Result<Result<(), String>, SweepError> {
        if let Err(e) = sim.advance_to_boundary() {
            return Ok(Err(e.to_string()));
        }
        stream_rows(&self.dir, sim, &mut self.streamed)?;
        self.seq += 1;
        let p = sim.progress();
        let env = Envelope {
            job_id: self.job.id.clone(),
            seq: self.seq,
            wall_seconds: sim.summary().wall_seconds,
            runs: self.runs,
            step: p.step,
            strain: p.strain,
            streamed: self.streamed.clone(),
            numerics: durian_contract::NUMERICS_VERSION,
            sim: sim.checkpoint(),
        };
        let last_ckpt_strain = self.last_ckpt_strain;
        let path = checkpoint::save(&self.dir, &env).map_err(|e| {
            SweepError::io(
                self.dir.checkpoint(self.seq),
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "{e}; the job keeps its previous checkpoint (strain {last_ckpt_strain}); \
                         free space and run again"
                    ),
                ),
            )
        })?;
        write_snapshots(&self.dir, sim)?;
        self.write_status(state, Some(sim))?;
        log(
            &self.dir,
            &format!(
                "checkpoint {} at step {} strain {}",
                path.file_name().unwrap_or_default().to_string_lossy(),
                p.step,
                p.strain
            ),
        )?;
        Ok(Ok(()))
    }

    /// Writes the results and their `outputs.json`, then `status.json` = done as the commit
    /// point, then drops checkpoints.
    fn finish(
        &mut self,
        sim: &mut Simulation,
        kept: Option<&Envelope<Checkpoint>>,
    ) -> Result<Outcome, SweepError> {
        stream_rows(&self.dir, sim, &mut self.streamed)?;
        let (job, dir) = (self.job, &self.dir);
        write_tables(self.writer, dir, sim, &self.streamed)?;
        if let Some(env) = kept {
            extend::save(dir, env).map_err(|e| SweepError::io(dir.file(layout::EXTEND_FILE), e))?;
        }
        let summary = sim.summary();
        let mut value = serde_json::to_value(&summary).expect("summary serializes");
        if let Some(map) = value.as_object_mut() {
            map.insert("name".into(), job.name.clone().into());
            map.insert("id".into(), job.id.clone().into());
            map.insert("attempts".into(), self.status.attempts.into());
            if let Some(v) = self.numerics_from {
                map.insert("numerics_version_resumed_from".into(), v.into());
            }
        }
        write_json(&dir.file(layout::SUMMARY_FILE), &value)?;
        write_json(&dir.file(layout::FINAL_FILE), &sim.configuration())?;
        integrity::record(dir, &job.id)
            .map_err(|e| SweepError::io(dir.file(layout::OUTPUTS_FILE), e))?;
        // The final rate is the whole job's, not this run's chunk average.
        self.status.steps_per_second = summary.steps_per_second;
        self.write_status(State::Done, Some(sim))?;
        io::fault_after_done();
        log(
            &self.dir,
            &format!(
                "done: {} steps, strain {}, {:.1} s wall, {:.0} steps/s",
                summary.steps, summary.strain, summary.wall_seconds, summary.steps_per_second
            ),
        )?;
        checkpoint::remove_all(&self.dir).map_err(|e| SweepError::io(&self.dir.path, e))?;
        remove_streams(&self.dir)?;
        Ok(Outcome::Done {
            wall_seconds: summary.wall_seconds,
            steps_per_second: summary.steps_per_second,
        })
    }
}

pub(super) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), SweepError> {
    let mut text = serde_json::to_vec_pretty(value).expect("serializes");
    text.push(b'\n');
    io::write_atomic(path, &text, Kind::Other).map_err(|e| SweepError::io(path, e))
}
