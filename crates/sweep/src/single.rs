//! One job outside a sweep (`durian run`), in a folder laid out as a sweep's job folder
//! (`crates/sweep/LAYOUT.md`) and run by the same job runner: the folder's name, the refusal of
//! a folder holding another scene's results, `--restart`, and what the job's end says.
//!
//! The folder holds `scene.json` (the resolved scene), `series.parquet` (one row per sample,
//! units in the schema metadata), `final.json` (the final configuration, loadable as
//! `init = { file = "…/final.json" }`), `summary.json` (steps, wall time, steps/s, solver
//! statistics, per-stage timings), `status.json`, `log` and `outputs.json`.
//!
//! A run survives being stopped as every sweep job does: checkpoints every `--checkpoint-wall`
//! seconds and every strain unit; SIGTERM, SIGINT or SIGUSR1 make it checkpoint and exit 75;
//! the same command resumes it bit-identically. Run again after it finished, it says so and
//! leaves it (`--restart` runs it again).

use crate::checkpoint;
use crate::grid::Job;
use crate::layout::{self, JobDir};
use crate::lock;
use crate::runner::{Outcome, RunEnd, RunOptions};
use crate::spec::RunSettings;
use durian_core::ResolvedScene;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Why a single run did not start, or what failed around it.
#[derive(Debug, thiserror::Error)]
pub enum SingleError {
    /// The user must fix it (a flag, a folder of another scene, a folder in use).
    #[error("{0}")]
    Input(String),
    /// Reading or cleaning the folder failed; the message says what was being done.
    #[error("{0}")]
    Failed(String),
}

/// `<root>/<scene file stem>`: where a command writes when no `--out` is given.
pub fn out_folder(scene: &Path, root: &str) -> PathBuf {
    let stem = scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    PathBuf::from(root).join(stem)
}

/// `durian run`'s folder without `--out`: `results/run/<stem>`, with each override appended
/// (`+KEY=VALUE`), so a run with other `--set` values never replaces this one.
pub fn run_folder(scene: &Path, sets: &[String]) -> PathBuf {
    let mut p = out_folder(scene, "results/run");
    let mut name = p
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    for s in sets {
        let (k, v) = s.split_once('=').unwrap_or((s, ""));
        name.push_str(&format!("+{}={}", k.trim(), v.trim().trim_matches('"')));
    }
    p.set_file_name(name);
    p
}

/// A single run, ready to go: its job (named after its folder), the folder and the options.
pub struct SingleRun {
    /// The job.
    pub job: Job,
    /// Its folder.
    pub dir: JobDir,
    /// One thread, checkpoints every `--checkpoint-wall`, failed jobs run again.
    pub opts: RunOptions,
}

impl SingleRun {
    /// The run of `scene` in `out`, checkpointing every `checkpoint_wall` seconds. A folder
    /// holding another scene's results is refused, unless `restart`, which instead drops the
    /// folder's checkpoints and status so the job starts from the beginning.
    pub fn prepare(
        scene: ResolvedScene,
        out: &Path,
        restart: bool,
        checkpoint_wall: f64,
    ) -> Result<SingleRun, SingleError> {
        RunSettings::check_checkpoint_wall("--checkpoint-wall", checkpoint_wall)
            .map_err(SingleError::Input)?;
        if !restart {
            refuse_other_scene(out, &scene)?;
        }
        let name = out
            .file_name()
            .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
        let dir = JobDir {
            path: out.to_path_buf(),
        };
        if restart {
            drop_progress(&dir)?;
        }
        Ok(SingleRun {
            job: Job::single(&name, scene),
            dir,
            opts: RunOptions {
                jobs: 1,
                checkpoint_wall: Duration::from_secs_f64(checkpoint_wall),
                // Run again after a failure: a user who reruns one scene by hand wants it run.
                retry_failed: true,
                wait_for_locked: false,
                ..RunOptions::default()
            },
        })
    }

    /// What the end of the job's turn says, and how the run ended.
    pub fn ending(&self, outcome: &Outcome) -> Result<(String, RunEnd), SingleError> {
        let out = self.dir.path.display();
        Ok(match outcome {
            Outcome::AlreadyDone => (
                format!("already done in {out} (outputs verified); --restart runs it again"),
                RunEnd::Done,
            ),
            Outcome::Done { .. } => {
                let failed = |e: &dyn std::fmt::Display| SingleError::Failed(e.to_string());
                let bytes =
                    std::fs::read(self.dir.file(layout::SUMMARY_FILE)).map_err(|e| failed(&e))?;
                let summary: serde_json::Value =
                    serde_json::from_slice(&bytes).map_err(|e| failed(&e))?;
                let f = |k: &str| summary[k].as_f64().unwrap_or(f64::NAN);
                let line = format!(
                    "done: {} steps, {} samples, {:.1} s ({:.0} steps/s, {:.1} us/step) -> {out}",
                    f("steps"),
                    f("samples"),
                    f("wall_seconds"),
                    f("steps_per_second"),
                    f("us_per_step"),
                );
                (line, RunEnd::Done)
            }
            Outcome::Interrupted { strain } => (
                format!(
                    "stopped by a signal at strain {strain:.4}, checkpointed in {out}; run the \
                     same command again to resume"
                ),
                RunEnd::Stopped,
            ),
            Outcome::Failed(e) | Outcome::SkippedFailed(e) => {
                (format!("error: {e} (folder {out})"), RunEnd::Failed)
            }
            Outcome::Locked => return Err(in_use(&self.dir.path)),
        })
    }
}

fn in_use(out: &Path) -> SingleError {
    SingleError::Input(format!(
        "{} is in use by another durian run; wait for it, or give another --out",
        out.display()
    ))
}

/// Refuses a folder holding another scene's results (its `scene.json` differs): overwriting
/// it would lose them silently.
fn refuse_other_scene(out: &Path, scene: &ResolvedScene) -> Result<(), SingleError> {
    let Ok(bytes) = std::fs::read(out.join(layout::SCENE_FILE)) else {
        return Ok(());
    };
    let Ok(old) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
        return Ok(());
    };
    if !old.is_object() {
        return Ok(());
    }
    let new = scene.to_flat_json();
    // The core's comparison: a key an older durian did not write counts as unset, not as a
    // different scene.
    let show = |v: &serde_json::Value, k: &str| match v.get(k) {
        None | Some(serde_json::Value::Null) => "(unset)".to_string(),
        Some(x) => x.to_string(),
    };
    let mut diffs: Vec<String> = durian_core::sim::extend::differing_keys(&old, &new)
        .iter()
        .map(|k| format!("`{k}` {} → {}", show(&old, k), show(&new, k)))
        .collect();
    if diffs.is_empty() {
        return Ok(());
    }
    // Keys a user sets first; derived ones (box lengths, counts) only follow from them.
    let derived = |d: &String| {
        ["`lx`", "`ly`", "`n`", "`n_small`", "`n_large`"]
            .iter()
            .any(|k| d.starts_with(k))
    };
    diffs.sort_by_key(|d| derived(d));
    diffs.truncate(3);
    Err(SingleError::Input(format!(
        "{} holds the results of another scene ({}); give another --out, or --restart to \
         replace them",
        out.display(),
        diffs.join(", ")
    )))
}

/// `--restart`: drops the checkpoints and the status, so the job starts from the beginning
/// (its old outputs are replaced when it finishes).
fn drop_progress(dir: &JobDir) -> Result<(), SingleError> {
    if !dir.path.is_dir() {
        return Ok(());
    }
    let failed = |what: &str, e: std::io::Error| {
        SingleError::Failed(format!("{what} {}: {e}", dir.path.display()))
    };
    let _lock = lock::try_lock(&dir.file(layout::LOCK_FILE))
        .map_err(|e| failed("locking", e))?
        .ok_or_else(|| in_use(&dir.path))?;
    checkpoint::remove_all(dir).map_err(|e| failed("cleaning", e))?;
    match std::fs::remove_file(dir.file(layout::STATUS_FILE)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(failed("cleaning", e)),
        _ => Ok(()),
    }
}
