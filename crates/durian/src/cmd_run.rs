//! `durian run SCENE.toml`: one job, start to end, into a folder laid out as a sweep's job
//! folder (`crates/sweep/LAYOUT.md`), by the sweep's own job runner ([`run_job`]).
//!
//! The folder holds `scene.json` (the resolved scene), `series.parquet` (one row per sample,
//! units in the schema metadata), `final.json` (the final configuration, loadable as
//! `init = { file = "…/final.json" }`), `summary.json` (steps, wall time, steps/s, solver
//! statistics, per-stage timings), `status.json`, `log` and `outputs.json`. A scene that does
//! not validate writes nothing.
//!
//! A run survives being stopped as every sweep job does: checkpoints every `--checkpoint-wall`
//! seconds and every strain unit; SIGTERM, SIGINT or SIGUSR1 make it checkpoint and exit 75;
//! the same command resumes it bit-identically. Run again after it finished, it says so and
//! leaves it (`--restart` runs it again).

use anyhow::Context;
use durian_core::scene::LoadError;
use durian_core::Scene;
use durian_sweep::checkpoint;
use durian_sweep::layout::{self, JobDir};
use durian_sweep::spec::RunSettings;
use durian_sweep::{
    lock, run_job, Job, JobContext, Outcome, RunOptions, StopFlag, EXIT_INTERRUPTED,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `durian run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML), e.g. scenes/phi087.toml.
    pub scene: PathBuf,
    /// Output folder (default results/run/<scene file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scene key, e.g. --set shear_rate=1e-4 (repeatable; values in TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print no progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds of wall time between checkpoints in the output folder ([0, 1e9]; 0: after every
    /// chunk of about a quarter second).
    #[arg(long, default_value_t = 60.0)]
    pub checkpoint_wall: f64,
    /// Ignore (and remove) checkpoints left in the output folder and start from the beginning.
    #[arg(long)]
    pub restart: bool,
}

/// Error for input the user must fix: main maps it to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// [`Scene::load`], the one input path, as an input error (exit code 2).
pub fn load_scene(path: &Path, sets: &[String]) -> Result<Scene, InputError> {
    Scene::load(path, sets).map_err(|e| InputError(e.to_string()))
}

/// `<root>/<scene file stem>`: where a command writes when no `--out` is given.
pub fn default_out(scene: &Path, root: &str) -> PathBuf {
    let stem = scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    PathBuf::from(root).join(stem)
}

/// Refuses a folder holding another scene's results (its `scene.json` differs): overwriting
/// it would lose them silently.
fn refuse_other_scene(out: &Path, scene: &durian_core::ResolvedScene) -> anyhow::Result<()> {
    let Ok(bytes) = std::fs::read(out.join("scene.json")) else {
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
    Err(InputError(format!(
        "{} holds the results of another scene ({}); give another --out, or --restart to \
         replace them",
        out.display(),
        diffs.join(", ")
    ))
    .into())
}

/// Runs `durian run`: the sweep's job runner ([`durian_sweep::run_job`]) on a one-job folder.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let scene = load_scene(&args.scene, &args.set)?;
    let resolved = scene
        .resolve()
        .map_err(|e| InputError(LoadError::scene(&args.scene, &args.set, e).to_string()))?;
    RunSettings::check_checkpoint_wall("--checkpoint-wall", args.checkpoint_wall)
        .map_err(InputError)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let mut p = default_out(&args.scene, "results/run");
        // Overrides name the folder, so a run with other --set values never replaces this one.
        let mut name = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        for s in &args.set {
            let (k, v) = s.split_once('=').unwrap_or((s, ""));
            name.push_str(&format!("+{}={}", k.trim(), v.trim().trim_matches('"')));
        }
        p.set_file_name(name);
        p
    });
    if !args.restart {
        refuse_other_scene(&out, &resolved)?;
    }
    let name = out
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let job = Job::single(&name, resolved);
    let dir = JobDir { path: out.clone() };
    if args.restart {
        restart(&dir)?;
    }
    let opts = RunOptions {
        jobs: 1,
        checkpoint_wall: Duration::from_secs_f64(args.checkpoint_wall),
        // Run again after a failure: a user who reruns one scene by hand wants it run.
        retry_failed: true,
        wait_for_locked: false,
        ..RunOptions::default()
    };
    let stop = StopFlag::new();
    stop.on_signals()
        .context("installing the SIGTERM/SIGINT handler")?;
    say!("durian run: {}", job.scene);
    let observer = crate::progress::RunProgress::new(args.quiet);
    let ctx = JobContext {
        opts: &opts,
        writer: &crate::cmd_sweep::ParquetWriter,
        observer: &observer,
        stop: &stop,
    };
    let outcome = run_job(&job, &dir, None, &ctx, false);
    observer.finish();
    match outcome? {
        Outcome::AlreadyDone => {
            say!(
                "already done in {} (outputs verified); --restart runs it again",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Done { .. } => {
            let summary: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.file(layout::SUMMARY_FILE))?)?;
            let f = |k: &str| summary[k].as_f64().unwrap_or(f64::NAN);
            say!(
                "done: {} steps, {} samples, {:.1} s ({:.0} steps/s, {:.1} us/step) -> {}",
                f("steps"),
                f("samples"),
                f("wall_seconds"),
                f("steps_per_second"),
                f("us_per_step"),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Interrupted { strain } => {
            say!(
                "stopped by a signal at strain {strain:.4}, checkpointed in {}; run the same \
                 command again to resume",
                out.display()
            );
            Ok(ExitCode::from(EXIT_INTERRUPTED))
        }
        Outcome::Failed(e) | Outcome::SkippedFailed(e) => {
            say!("error: {e} (folder {})", out.display());
            Ok(ExitCode::from(1))
        }
        Outcome::Locked => Err(InputError(format!(
            "{} is in use by another durian run; wait for it, or give another --out",
            out.display()
        ))
        .into()),
    }
}

/// `--restart`: drops the checkpoints and the status, so the job starts from the beginning
/// (its old outputs are replaced when it finishes).
fn restart(dir: &JobDir) -> anyhow::Result<()> {
    if !dir.path.is_dir() {
        return Ok(());
    }
    let _lock = lock::try_lock(&dir.file(layout::LOCK_FILE))
        .with_context(|| format!("locking {}", dir.path.display()))?
        .ok_or_else(|| {
            InputError(format!(
                "{} is in use by another durian run; wait for it, or give another --out",
                dir.path.display()
            ))
        })?;
    checkpoint::remove_all(dir).with_context(|| format!("cleaning {}", dir.path.display()))?;
    match std::fs::remove_file(dir.file(layout::STATUS_FILE)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cleaning {}", dir.path.display()))
        }
        _ => Ok(()),
    }
}
