//! `durian sweep run|status|plan|verify|slurm|clean`: the command-line face of `durian-sweep`.
//!
//! This file only turns arguments into library calls (progress: [`SweepBars`]) and prints
//! what they return.
//!
//! Exit codes: 0 every selected job done; 1 some job failed (or an I/O error stopped the run);
//! 2 the sweep file or an argument is wrong (nothing written); 75 stopped by a signal after
//! checkpointing, or (`--no-wait`) a selected job is held by another process and not done: run
//! the same command again to resume; 130 a second Ctrl-C.

use crate::print_out;
use anyhow::Context;
use durian_sweep::layout::SweepDir;
use durian_sweep::progress::{bars::SweepBars, SweepProgress};
use durian_sweep::slurm::{self, SlurmScript};
use durian_sweep::{clean, integrity, report};
use durian_sweep::{
    expand, run_jobs, write_manifest, ParquetWriter, Plan, RunFlags, Shard, StopFlag, SweepSpec,
};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `durian sweep …`.
#[derive(clap::Subcommand, Debug)]
pub enum SweepCmd {
    /// Run every unfinished job of a sweep: resumes partial jobs, skips done ones.
    Run(RunArgs),
    /// Print each job's state (done/running/partial/failed/pending), totals and the time left.
    Status(StatusArgs),
    /// List the jobs a sweep file expands to (names, ids, steps) without running anything.
    Plan(Common),
    /// Check every finished job's outputs against its outputs.json (sizes, sha256, scene id);
    /// exits 1 if any is damaged.
    Verify(Common),
    /// Write a SLURM job-array script whose task i runs shard i/n (and submit it with --submit).
    Slurm(SlurmArgs),
    /// List job folders no longer in the plan and temporary files left by killed writers;
    /// --delete removes them (never a folder a live process holds).
    Clean(CleanArgs),
}

/// `durian sweep clean`.
#[derive(clap::Args, Debug)]
pub struct CleanArgs {
    #[command(flatten)]
    pub common: Common,
    /// Remove what is listed (without it, nothing is touched).
    #[arg(long)]
    pub delete: bool,
}

/// Arguments every sweep command takes.
#[derive(clap::Args, Debug)]
pub struct Common {
    /// The sweep file (TOML), e.g. sweeps/quick.toml; its stem names results/<stem>/.
    pub file: PathBuf,
    /// Root of the results folders (default: `results/` beside the `sweeps/` folder holding
    /// FILE, else `results/` here).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Override a scene key for every job, e.g. --set n=64 --set strain=0.5 (a quick test of a
    /// big sweep); repeatable, values in TOML syntax. Results go to results/<stem>+KEY=VALUE/.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl Common {
    /// `--results`, or the default root for FILE.
    pub fn results_root(&self) -> PathBuf {
        self.results
            .clone()
            .unwrap_or_else(|| durian_sweep::layout::default_results_root(&self.file))
    }
}

/// When to draw progress bars.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// Bars when stderr is a terminal, plain log lines otherwise.
    Auto,
    /// Always bars (ANSI), even into a file.
    Always,
    /// Never bars: one log line per event.
    Never,
}

/// `durian sweep run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: Common,
    /// Jobs run at once, one thread each (default: the number of cores).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Seconds of wall time between checkpoints (default: the file's [run] or 60).
    #[arg(long)]
    pub checkpoint_wall: Option<f64>,
    /// Strain units between checkpoints (default: the file's [run] or 1).
    #[arg(long)]
    pub checkpoint_strain: Option<f64>,
    /// Run again the jobs recorded as failed.
    #[arg(long)]
    pub retry_failed: bool,
    /// Run only shard i of n (0-based), e.g. 0/4; shards are balanced by planned cost (steps × N, longest first).
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Run only this job (name, id or folder name); repeatable.
    #[arg(long = "job")]
    pub select: Vec<String>,
    /// Skip jobs another process holds instead of waiting to take them over if it dies.
    #[arg(long)]
    pub no_wait: bool,
    /// Seconds of wall time between each job's thermo line in its log and the sweep's output
    /// (strain, σᵉxy, p, z, E, steps/s; 0: none).
    #[arg(long, default_value_t = 300.0)]
    pub thermo_every: f64,
    /// Progress bars.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    pub progress: ProgressMode,
}

/// `durian sweep status`.
#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    #[command(flatten)]
    pub common: Common,
    /// Jobs run at once, for the ETA (default: the jobs running now, else this machine's cores).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Only the totals and the ETA, no per-job lines.
    #[arg(long)]
    pub totals: bool,
    /// Machine-readable output: one JSON document (schema in crates/sweep/LAYOUT.md).
    #[arg(long)]
    pub json: bool,
    /// Only jobs in these states (comma-separated; totals still count every job).
    #[arg(long, value_delimiter = ',', value_parser = ["pending", "running", "partial", "done", "failed", "damaged"])]
    pub state: Option<Vec<String>>,
}

/// `durian sweep slurm`.
#[derive(clap::Args, Debug)]
pub struct SlurmArgs {
    #[command(flatten)]
    pub common: Common,
    /// Array tasks (shards); default: one per job, at most 1000.
    #[arg(long)]
    pub tasks: Option<usize>,
    /// CPUs per task; each task runs this many jobs at once.
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// Time limit per task (SLURM syntax: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS).
    #[arg(long, default_value = "24:00:00")]
    pub time: String,
    /// Seconds before the time limit at which SIGUSR1 makes the task checkpoint and requeue
    /// ([10, 65535], and at least 120 s less than --time).
    #[arg(long, default_value_t = 300)]
    pub signal_seconds: u32,
    /// Partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Extra `#SBATCH` line content, e.g. --sbatch-arg=--mem=2G; repeatable.
    #[arg(long = "sbatch-arg", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Seconds between checkpoints inside each task (passed to `sweep run`).
    #[arg(long)]
    pub checkpoint_wall: Option<f64>,
    /// The durian binary the tasks run (default: this one).
    #[arg(long)]
    pub durian: Option<PathBuf>,
    /// Submit the script with sbatch and print the array job id.
    #[arg(long)]
    pub submit: bool,
}

/// The writer of every job's tables, stamped with this binary's version and commit.
pub fn job_writer() -> ParquetWriter {
    ParquetWriter::new(env!("CARGO_PKG_VERSION"), env!("DURIAN_GIT_COMMIT"))
}

/// Runs a sweep command; its input errors give exit code 2 (in `main`).
pub fn run(cmd: &SweepCmd) -> anyhow::Result<ExitCode> {
    match cmd {
        SweepCmd::Run(a) => cmd_run(a),
        SweepCmd::Status(a) => cmd_status(a),
        SweepCmd::Plan(a) => {
            let (_, plan, dir) = load(a)?;
            let _ = print_out(&report::plan_text(&plan, &dir));
            Ok(ExitCode::SUCCESS)
        }
        SweepCmd::Verify(a) => {
            let (_, plan, dir) = load(a)?;
            let (damaged, text) = integrity::verify_plan(&plan, &dir);
            print_out(&text)?;
            Ok(ExitCode::from(u8::from(damaged > 0)))
        }
        SweepCmd::Slurm(a) => cmd_slurm(a),
        SweepCmd::Clean(a) => cmd_clean(a),
    }
}

fn load(common: &Common) -> anyhow::Result<(SweepSpec, Plan, SweepDir)> {
    let spec = SweepSpec::load(&common.file, &common.set)?;
    // What `--set` replaced (an axis of a grid, a size key of [base]): the plan shrinks, and
    // a person should hear why before reading its job count.
    for note in &spec.notes {
        say!("note: {note}");
    }
    let plan = expand(&spec)?;
    let dir = SweepDir::new(&common.results_root(), &plan.sweep);
    Ok((spec, plan, dir))
}

fn cmd_run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    let (spec, plan, dir) = load(&a.common)?;
    let flags = RunFlags {
        jobs: a.jobs,
        checkpoint_wall: a.checkpoint_wall,
        checkpoint_strain: a.checkpoint_strain,
        retry_failed: a.retry_failed,
        no_wait: a.no_wait,
        thermo_every: a.thermo_every,
        shard: a.shard,
        select: a.select.clone(),
    };
    let (jobs, opts) = flags.resolve(&plan, &spec.run)?;
    write_manifest(&plan, &dir, &spec)?;
    let stop = StopFlag::new();
    stop.on_signals()
        .context("installing the SIGTERM/SIGINT handler")?;
    let bars = a.progress == ProgressMode::Always
        || (a.progress == ProgressMode::Auto && std::io::stderr().is_terminal());
    let steps = jobs.iter().map(|j| j.total_steps).sum();
    let view = SweepBars::new(bars, &plan.sweep, steps);
    let progress = SweepProgress::new(&view, &jobs, opts.jobs);
    let report = run_jobs(&jobs, &dir, &opts, &job_writer(), &progress, &stop)?;
    view.finish();
    let (lines, end) = report.summary(jobs.len(), &plan.sweep, &dir, &opts, &stop);
    for line in &lines {
        say!("{line}");
    }
    Ok(ExitCode::from(end.exit_code().map_err(anyhow::Error::msg)?))
}

fn cmd_status(a: &StatusArgs) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(&a.common)?;
    let (rows, totals) = report::status(&plan, &dir, a.jobs, a.state.as_deref());
    let text = report::status_output(&plan.sweep, &dir, &rows, &totals, a.totals, a.json);
    // A closed pipe (`| head`) is not an error worth a message.
    let _ = print_out(&text);
    Ok(ExitCode::SUCCESS)
}

fn cmd_clean(a: &CleanArgs) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(&a.common)?;
    let root = dir.root.display();
    let survey = clean::survey(&plan, &dir).with_context(|| format!("surveying {root}"))?;
    let freed = if a.delete && !survey.leftovers.is_empty() {
        Some(clean::remove(&survey).with_context(|| format!("cleaning {root}"))?)
    } else {
        None
    };
    let _ = print_out(&clean::report(&survey, &dir.root, freed));
    Ok(ExitCode::SUCCESS)
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

fn cmd_slurm(a: &SlurmArgs) -> anyhow::Result<ExitCode> {
    let (spec, plan, dir) = load(&a.common)?;
    let (tasks, note) = slurm::array_tasks(plan.jobs.len(), a.tasks, a.cpus_per_task)?;
    if let Some(note) = note {
        say!("{note}");
    }
    slurm::check_times(&a.time, a.checkpoint_wall, a.signal_seconds)?;
    let durian = match &a.durian {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().context("finding the durian binary")?,
    };
    write_manifest(&plan, &dir, &spec)?;
    let slurm_dir = dir.slurm();
    std::fs::create_dir_all(&slurm_dir)
        .with_context(|| format!("creating {}", slurm_dir.display()))?;
    let script = SlurmScript {
        sweep: plan.sweep.clone(),
        durian,
        sweep_file: absolute(&a.common.file)?,
        results: absolute(&a.common.results_root())?,
        workdir: std::env::current_dir()?,
        log_dir: absolute(&slurm_dir)?,
        tasks,
        cpus_per_task: a.cpus_per_task,
        time: a.time.clone(),
        signal_seconds: a.signal_seconds,
        partition: a.partition.clone(),
        extra: a.sbatch_args.clone(),
        run_args: slurm::run_args(a.checkpoint_wall),
    };
    let path = slurm_dir.join(format!("{}.sbatch", plan.sweep));
    let kind = durian_sweep::io::Kind::Other;
    durian_sweep::io::write_atomic(&path, script.render().as_bytes(), kind)
        .with_context(|| format!("writing {}", path.display()))?;
    print_out(&format!("{}\n", path.display()))?;
    say!(
        "{} jobs in {tasks} array tasks of {} cpu(s); task output in {}",
        plan.jobs.len(),
        a.cpus_per_task,
        slurm_dir.display()
    );
    if a.submit {
        let id = slurm::submit(&path).map_err(anyhow::Error::msg)?;
        print_out(&format!("submitted array job {id}\n"))?;
    }
    Ok(ExitCode::SUCCESS)
}
