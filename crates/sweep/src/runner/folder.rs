//! The job folder's small things: its log and notes, its status fields, the checks of what
//! lies in it (non-regular files, the checkpoint bound) and the tidying after a kill.

use super::streams::remove_streams;
use super::Observer;
use crate::checkpoint;
use crate::error::SweepError;
use crate::grid::Job;
use crate::io;
use crate::layout::{self, JobDir};
use crate::status::{JobStatus, State, StatusFile};
use durian_contract::SummaryRecord;
use durian_core::{SimError, Simulation};
use std::path::Path;

/// The job's `summary.json` as the contract's record; `None` when it is missing or is not one
/// (the outputs' hashes, not the summary, decide whether the job is done).
fn read_summary(dir: &JobDir) -> Option<SummaryRecord> {
    std::fs::read(dir.file(layout::SUMMARY_FILE))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
}

/// Marks a job done again whose status file is missing or unreadable but whose outputs verify
/// (`outputs.json` is written only after every output), and tidies what a kill left.
pub(super) fn reinstate_done(
    job: &Job,
    dir: &JobDir,
    status_path: &Path,
    observer: &dyn Observer,
) -> Result<(), SweepError> {
    let summary = read_summary(dir);
    let mut status = JobStatus {
        state: State::Done,
        name: job.name.clone(),
        id: job.id.clone(),
        target_strain: job.target_strain(),
        strain: summary.as_ref().map_or(job.target_strain(), |s| s.strain),
        fraction: 1.0,
        step: summary.as_ref().map_or(0, |s| s.steps),
        total_steps: job.total_steps,
        wall_seconds: summary.as_ref().map_or(0.0, |s| s.wall_seconds),
        steps_per_second: summary.as_ref().map_or(0.0, |s| s.steps_per_second),
        ..JobStatus::default()
    };
    status
        .write(status_path)
        .map_err(|e| SweepError::io(status_path, e))?;
    note(
        dir,
        job,
        observer,
        "status.json was missing or unreadable but the outputs verify: marked done again",
    )?;
    tidy_done(job, dir, observer)?;
    Ok(())
}

/// The most bytes a checkpoint (or extension state) of `job` can have: its arrays as the core
/// counts them in memory, times 4 for JSON text (an f64 is at most 24 characters against 8
/// bytes, and the memory counts are upper bounds), plus 64 MiB for everything of fixed size.
/// A larger file under a checkpoint's name is damage, refused unread.
pub(crate) fn checkpoint_limit(job: &Job) -> u64 {
    let bytes = 64.0 * (1u64 << 20) as f64 + 4.0 * job.scene.memory_bytes();
    if bytes.is_finite() && bytes < u64::MAX as f64 {
        bytes as u64
    } else {
        u64::MAX
    }
}

/// The first file of the job's own that exists but is not a regular file (a directory, a
/// FIFO, a device, a symlink to one), as a message saying what to fix.
pub(super) fn not_regular(dir: &JobDir) -> Option<String> {
    [
        layout::LOCK_FILE,
        layout::STATUS_FILE,
        layout::SCENE_FILE,
        layout::LOG_FILE,
        layout::OUTPUTS_FILE,
    ]
    .iter()
    .find_map(|name| {
        let path = dir.file(name);
        let meta = std::fs::metadata(&path).ok()?;
        (!meta.is_file()).then(|| {
            format!(
                "{} is not a regular file ({}); remove it and run again",
                path.display(),
                if meta.is_dir() {
                    "a directory"
                } else {
                    "a device, FIFO or socket"
                }
            )
        })
    })
}

/// Appends to the job log and tells the observer.
pub(super) fn note(
    dir: &JobDir,
    job: &Job,
    observer: &dyn Observer,
    text: &str,
) -> Result<(), SweepError> {
    observer.note(job, text);
    log(dir, text)
}

pub(super) fn log(dir: &JobDir, text: &str) -> Result<(), SweepError> {
    let path = dir.file(layout::LOG_FILE);
    io::append_line(
        &path,
        &format!("{} pid {} {text}", io::timestamp(), std::process::id()),
    )
    .map_err(|e| SweepError::io(path, e))
}

/// The text of a caught panic.
pub(super) fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Finishes what a process killed right after a job turned done left undone (call holding the
/// job's lock): removes its checkpoints and temporary files, and writes the log's `done:` line
/// if it is missing.
pub(super) fn tidy_done(
    job: &Job,
    dir: &JobDir,
    observer: &dyn Observer,
) -> Result<(), SweepError> {
    let left = checkpoint::list(dir).map_err(|e| SweepError::io(&dir.path, e))?;
    if left.is_empty() {
        return Ok(());
    }
    let removed = checkpoint::remove_all(dir).map_err(|e| SweepError::io(&dir.path, e))?;
    remove_streams(dir)?;
    io::remove_stale_temps(&dir.path).map_err(|e| SweepError::io(&dir.path, e))?;
    let path = dir.file(layout::LOG_FILE);
    let logged = std::fs::read_to_string(&path)
        .map(|l| l.lines().any(|l| l.contains(" done: ")))
        .unwrap_or(false);
    if !logged {
        let steps = read_summary(dir).map(|s| s.steps);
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
pub(super) fn sim_error(e: &SimError) -> String {
    e.to_string()
}

pub(super) fn update_status(status: &mut JobStatus, sim: &Simulation) {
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
