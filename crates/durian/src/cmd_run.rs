//! `durian run SCENE.toml`: one job, start to end, into a folder laid out as a sweep's job
//! folder, by the sweep's own job runner ([`run_job`]); what the folder holds and how a run
//! survives a stop is [`durian_sweep::single`]'s. A scene that does not validate writes nothing.

use crate::InputError;
use anyhow::Context;
use durian_core::scene::LoadError;
use durian_core::{ResolvedScene, Scene};
use durian_sweep::progress::{bars, RunProgress};
use durian_sweep::single::{self, SingleRun};
use durian_sweep::{run_job, JobContext, StopFlag};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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

/// [`Scene::load`], the one input path, as an input error (exit code 2).
pub fn load_scene(path: &Path, sets: &[String]) -> Result<Scene, InputError> {
    Scene::load(path, sets).map_err(|e| InputError(e.to_string()))
}

/// [`load_scene`], resolved; a scene that does not resolve names its file and overrides.
pub fn load_resolved(path: &Path, sets: &[String]) -> Result<ResolvedScene, InputError> {
    load_scene(path, sets)?
        .resolve()
        .map_err(|e| InputError(LoadError::scene(path, sets, e).to_string()))
}

/// Runs `durian run`: the sweep's job runner ([`durian_sweep::run_job`]) on a one-job folder.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let resolved = load_resolved(&args.scene, &args.set)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| single::run_folder(&args.scene, &args.set));
    let run = SingleRun::prepare(resolved, &out, args.restart, args.checkpoint_wall)?;
    let stop = StopFlag::new();
    stop.on_signals()
        .context("installing the SIGTERM/SIGINT handler")?;
    say!("durian run: {}", run.job.scene);
    let template = "{bar:40} {percent:>3}% strain {msg} eta {eta}";
    let bar = bars::OneBar(bars::bar(args.quiet, RunProgress::BAR_LEN, template));
    let ctx = JobContext {
        opts: &run.opts,
        writer: &crate::cmd_sweep::job_writer(),
        observer: &RunProgress(&bar),
        stop: &stop,
    };
    let outcome = run_job(&run.job, &run.dir, None, &ctx, false);
    bar.0.finish_and_clear();
    let (line, end) = run.ending(&outcome?)?;
    say!("{line}");
    Ok(ExitCode::from(end.exit_code().map_err(anyhow::Error::msg)?))
}
