//! `durian sweep run|status|plan|slurm`: the command-line face of `durian-sweep`.
//!
//! This file only turns arguments into library calls (progress: [`crate::progress::SweepProgress`])
//! and maps outcomes to exit codes; each job's Parquet writer ([`ParquetWriter`]) lives here
//! too, so the sweep crate never knows the format.
//!
//! Exit codes: 0 every selected job done; 1 some job failed (or an I/O error stopped the run);
//! 2 the sweep file or an argument is wrong (nothing written); 75 stopped by a signal after
//! checkpointing, or (`--no-wait`) a selected job is held by another process and not done: run
//! the same command again to resume; 130 a second Ctrl-C.

use crate::progress::SweepProgress;
use anyhow::Context;
use durian_core::Column;
use durian_sweep::layout::SweepDir;
use durian_sweep::report;
use durian_sweep::slurm::{self, SlurmScript};
use durian_sweep::spec::RunSettings;
use durian_sweep::{
    expand, run_jobs, write_manifest, JobWriter, Outcome, Plan, RunOptions, Shard, StopFlag,
    SweepError, SweepSpec, EXIT_INTERRUPTED,
};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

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

/// Writes each job's `series.parquet` (and extra tables) in the collect crate's one job-table
/// format ([`durian_collect::series`]).
pub struct ParquetWriter;

impl JobWriter for ParquetWriter {
    fn write_series(
        &self,
        path: &Path,
        scene: &durian_core::ResolvedScene,
        columns: &[Column],
        rows: &[Vec<f64>],
    ) -> Result<(), String> {
        durian_collect::series::write_series(path, &scene.canonical_json(), columns, rows)
            .map_err(|e| e.to_string())
    }

    fn read_rows(&self, path: &Path, columns: &[Column]) -> Result<Vec<Vec<f64>>, String> {
        durian_collect::series::read_series(path, columns).map_err(|e| e.to_string())
    }
}

/// Runs a sweep command; input errors are printed here and give exit code 2.
pub fn run(cmd: &SweepCmd, writer: &dyn JobWriter) -> anyhow::Result<ExitCode> {
    let result = match cmd {
        SweepCmd::Run(a) => cmd_run(a, writer),
        SweepCmd::Status(a) => cmd_status(a),
        SweepCmd::Plan(a) => cmd_plan(a),
        SweepCmd::Verify(a) => cmd_verify(a),
        SweepCmd::Slurm(a) => cmd_slurm(a),
        SweepCmd::Clean(a) => cmd_clean(a),
    };
    match result {
        Err(e) => match e.downcast_ref::<SweepError>() {
            Some(se) if se.is_input() => {
                say!("error: {se}");
                Ok(ExitCode::from(2))
            }
            _ => Err(e),
        },
        ok => ok,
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

/// `--thermo-every` as a duration: [0, 1e9] seconds, named with the range (a value such as
/// 1e300 is echoed in exponent form, not as 300 digits).
fn check_thermo_every(seconds: f64) -> Result<Duration, SweepError> {
    if !(0.0..=1e9).contains(&seconds) {
        return Err(SweepError::Usage(format!(
            "--thermo-every {seconds:e}: must be in [0, 1e9] seconds (0: no thermo lines)"
        )));
    }
    Ok(Duration::from_secs_f64(seconds))
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn cmd_run(a: &RunArgs, writer: &dyn JobWriter) -> anyhow::Result<ExitCode> {
    let (spec, plan, dir) = load(&a.common)?;
    let wall = a.checkpoint_wall.unwrap_or(spec.run.checkpoint_wall);
    let strain = a.checkpoint_strain.unwrap_or(spec.run.checkpoint_strain);
    RunSettings::check_checkpoint_wall("--checkpoint-wall", wall).map_err(SweepError::Usage)?;
    if !(strain.is_finite() && strain > 0.0) {
        return Err(SweepError::Usage("--checkpoint-strain must be > 0".into()).into());
    }
    if a.jobs == Some(0) {
        return Err(SweepError::Usage("--jobs must be ≥ 1".into()).into());
    }
    let jobs = plan.select(a.shard, &a.select)?;
    let opts = RunOptions {
        jobs: a.jobs.unwrap_or_else(cores).min(jobs.len().max(1)),
        checkpoint_wall: Duration::try_from_secs_f64(wall)
            .map_err(|e| SweepError::Usage(format!("--checkpoint-wall {wall}: {e}")))?,
        checkpoint_strain: strain,
        retry_failed: a.retry_failed,
        wait_for_locked: !a.no_wait,
        thermo_every: check_thermo_every(a.thermo_every)?,
    };
    write_manifest(&plan, &dir, &spec)?;
    let stop = StopFlag::new();
    stop.on_signals()
        .context("installing the SIGTERM/SIGINT handler")?;
    let bars = a.progress == ProgressMode::Always
        || (a.progress == ProgressMode::Auto && std::io::stderr().is_terminal());
    let progress = SweepProgress::new(bars, &jobs, &plan.sweep, opts.jobs);
    let report = run_jobs(&jobs, &dir, &opts, writer, &progress, &stop)?;
    progress.finish();

    let done_now = report.count(|o| matches!(o, Outcome::Done { .. }));
    // Done before this run, reached or not: a stopped run may never reach them.
    let reached_done = report.count(|o| matches!(o, Outcome::AlreadyDone));
    let already = report.done_before.max(reached_done);
    let failed: Vec<_> = report
        .outcomes
        .iter()
        .filter_map(|(n, o)| match o {
            Outcome::Failed(e) | Outcome::SkippedFailed(e) => Some((n, e)),
            _ => None,
        })
        .collect();
    let interrupted = report.count(|o| matches!(o, Outcome::Interrupted { .. }));
    let locked = report.count(|o| matches!(o, Outcome::Locked));
    let not_started = jobs
        .len()
        .saturating_sub(report.outcomes.len() - reached_done + already + report.io_errors.len());
    // A job an I/O error stopped counts as failed (its progress line said FAILED), and says why.
    let io_stopped = report.io_errors.len();
    let io_note = if io_stopped > 0 {
        format!(" ({io_stopped} stopped by an I/O error)")
    } else {
        String::new()
    };
    say!(
        "sweep {}: {} jobs selected: {done_now} done now, {already} already done, {} failed{io_note}, \
         {interrupted} checkpointed and stopped, {locked} held by another process; results in {}",
        plan.sweep,
        jobs.len(),
        failed.len() + io_stopped,
        dir.root.display()
    );
    for (name, err) in &failed {
        say!("  failed {name}: {err}");
    }
    if !failed.is_empty() && !a.retry_failed {
        say!(
            "  (fix the cause, then run again with --retry-failed; a changed scene key makes new \
             jobs with new ids instead, and the failed ones stay as they are)"
        );
    }
    if !report.io_errors.is_empty() {
        anyhow::bail!(
            "the run stopped on an I/O error; every job keeps its last checkpoint:\n  {}",
            report.io_errors.join("\n  ")
        );
    }
    if stop.is_raised() {
        say!(
            "stopped by a signal: {interrupted} running job(s) checkpointed, {not_started} not started; \
             run the same command again to resume"
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if !failed.is_empty() {
        return Ok(ExitCode::from(1));
    }
    if locked > 0 {
        say!(
            "{locked} selected job(s) held by another process and not done (--no-wait skipped \
             them); run again later, or without --no-wait to wait and take them over"
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_status(a: &StatusArgs) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(&a.common)?;
    let mut rows = report::rows(&plan, &dir);
    // Workers: --jobs, else the jobs running now, else this machine's cores (a run about to start).
    let running = rows
        .iter()
        .filter(|r| r.state == durian_sweep::State::Running)
        .count();
    let workers = a
        .jobs
        .unwrap_or(if running > 0 { running } else { cores() });
    let totals = report::totals(&mut rows, workers);
    if let Some(filter) = &a.state {
        rows.retain(|r| filter.iter().any(|s| s == r.state.as_str()));
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        let doc = report::to_json(&plan.sweep, &dir.root.display().to_string(), &rows, &totals);
        let mut text = serde_json::to_vec_pretty(&doc).expect("status serializes");
        text.push(b'\n');
        let _ = out.write_all(&text);
        return Ok(ExitCode::SUCCESS);
    }
    let text = report::render(&rows, &totals, a.totals);
    // A closed pipe (`| head`) is not an error worth a message.
    let _ = out.write_all(format!("sweep {} ({})\n", plan.sweep, dir.root.display()).as_bytes());
    let _ = out.write_all(text.as_bytes());
    Ok(ExitCode::SUCCESS)
}

fn cmd_clean(a: &CleanArgs) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(&a.common)?;
    let survey = durian_sweep::clean::survey(&plan, &dir)
        .with_context(|| format!("surveying {}", dir.root.display()))?;
    let mut out = String::new();
    for l in &survey.leftovers {
        let what = match l {
            durian_sweep::clean::Leftover::Folder { state, .. } => {
                format!("job folder not in the plan ({state})")
            }
            durian_sweep::clean::Leftover::Temp { .. } => "temporary file of a dead writer".into(),
        };
        out.push_str(&format!(
            "{}  {}  {what}\n",
            l.path().display(),
            human_bytes(l.bytes())
        ));
    }
    for b in &survey.busy {
        out.push_str(&format!(
            "{}  held by a live process: left alone\n",
            b.display()
        ));
    }
    let total: u64 = survey.leftovers.iter().map(|l| l.bytes()).sum();
    if survey.leftovers.is_empty() {
        out.push_str(&format!("{}: nothing to clean\n", dir.root.display()));
    } else if a.delete {
        let freed = durian_sweep::clean::remove(&survey)
            .with_context(|| format!("cleaning {}", dir.root.display()))?;
        out.push_str(&format!(
            "removed {} item(s), {} freed\n",
            survey.leftovers.len(),
            human_bytes(freed)
        ));
    } else {
        out.push_str(&format!(
            "{} item(s), {}; nothing removed: run again with --delete to remove them\n",
            survey.leftovers.len(),
            human_bytes(total)
        ));
    }
    let _ = std::io::stdout().lock().write_all(out.as_bytes());
    Ok(ExitCode::SUCCESS)
}

fn human_bytes(b: u64) -> String {
    match b {
        0..1024 => format!("{b} B"),
        1024..1_048_576 => format!("{:.1} KiB", b as f64 / 1024.0),
        1_048_576..1_073_741_824 => format!("{:.1} MiB", b as f64 / 1_048_576.0),
        _ => format!("{:.2} GiB", b as f64 / 1_073_741_824.0),
    }
}

fn cmd_verify(a: &Common) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(a)?;
    let mut out = String::new();
    let (mut ok, mut damaged, mut unfinished, mut files) = (0, 0, 0, 0);
    for job in &plan.jobs {
        let jd = dir.job(job);
        let status = <durian_sweep::JobStatus as durian_sweep::StatusFile>::read(
            &jd.file(durian_sweep::layout::STATUS_FILE),
        )
        .ok()
        .flatten();
        if status.is_none_or(|s| s.state != durian_sweep::State::Done) {
            unfinished += 1;
            continue;
        }
        match durian_sweep::integrity::verify(&jd.path) {
            Ok(v) => {
                ok += 1;
                files += v.len();
            }
            Err(d) => {
                damaged += 1;
                out.push_str(&format!("damaged {}: {d}\n", job.dir_name()));
            }
        }
    }
    out.push_str(&format!(
        "sweep {}: {} jobs: {ok} verified ({files} files), {damaged} damaged, {unfinished} not \
         finished\n",
        plan.sweep,
        plan.jobs.len()
    ));
    if damaged > 0 {
        out.push_str("`durian sweep run` runs the damaged jobs again\n");
    }
    crate::print_out(&out)?;
    Ok(if damaged > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn cmd_plan(a: &Common) -> anyhow::Result<ExitCode> {
    let (_, plan, dir) = load(a)?;
    let mut out = std::io::stdout().lock();
    let w = plan.jobs.iter().map(|j| j.name.len()).max().unwrap_or(4);
    let _ = writeln!(
        out,
        "{:<w$}  {:<12}  {:>5}  {:>12}",
        "job", "id", "N", "steps"
    );
    for j in &plan.jobs {
        let _ = writeln!(
            out,
            "{:<w$}  {:<12}  {:>5}  {:>12}",
            j.name,
            j.id,
            j.scene.n(),
            j.total_steps
        );
    }
    let steps: u64 = plan.jobs.iter().map(|j| j.total_steps).sum();
    let _ = writeln!(
        out,
        "{} jobs ({} duplicate points dropped), {steps} steps in all, into {}",
        plan.jobs.len(),
        plan.duplicates,
        dir.root.display()
    );
    // Snapshots are files, one per snapshot: say how many the plan will write.
    let snaps: Vec<u64> = plan
        .jobs
        .iter()
        .map(|j| j.scene.planned_snapshots())
        .collect();
    if let Some(&most) = snaps.iter().max().filter(|&&m| m > 0) {
        let _ = writeln!(
            out,
            "snapshots: {} files in all, at most {most} per job (snapshots/snap_NNNNN.json)",
            snaps.iter().sum::<u64>()
        );
    }
    // A projection from this sweep's measured costs if some of its jobs ran, else assumed.
    let (mut rows, workers) = (report::rows(&plan, &dir), cores());
    let t = report::totals_with(
        &mut rows,
        workers,
        Some(report::ASSUMED_COST_PER_BUBBLE_STEP),
    );
    let cpu: f64 = rows.iter().filter_map(|r| r.eta_seconds).sum();
    if let (Some(eta), Some((name, longest))) = (t.eta_seconds, &t.longest) {
        let basis = if t.measured_jobs > 0 {
            format!(
                "from the measured costs of {} of its jobs (± {:.0} %)",
                t.measured_jobs,
                100.0 * t.eta_spread
            )
        } else {
            use report::{ADAPTIVE_COST as A, MEAN_FIELD_COST as M, SIZE_EXPONENT as E};
            format!(
                "at an assumed {:.1e} s per bubble-step (full Durian, Euler, N = 1000, measured \
                 on the development machine; × (N/1000)^{E}, × {M} for mean field, × {A} for rkc)",
                report::ASSUMED_COST_PER_BUBBLE_STEP
            )
        };
        let _ = writeln!(
            out,
            "projected: {} of CPU for the {} unfinished job(s), {} on {workers} worker(s) \
             (longest: {name}, {}), {basis}",
            report::human_duration(cpu),
            t.remaining_jobs,
            report::human_duration(eta),
            report::human_duration(*longest),
        );
    } else if t.remaining_jobs == 0 {
        let _ = writeln!(out, "every job is done");
    }
    Ok(ExitCode::SUCCESS)
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

fn cmd_slurm(a: &SlurmArgs) -> anyhow::Result<ExitCode> {
    let (spec, plan, dir) = load(&a.common)?;
    let tasks = a.tasks.unwrap_or(plan.jobs.len().min(1000));
    if tasks == 0 || a.cpus_per_task == 0 {
        return Err(SweepError::Usage("--tasks and --cpus-per-task must be ≥ 1".into()).into());
    }
    // More tasks than jobs would only start empty shards (and a huge --array sbatch refuses).
    let jobs = plan.jobs.len();
    if tasks > jobs {
        say!("--tasks {tasks} is more than the {jobs} job(s): using {jobs} array task(s)");
    }
    let tasks = tasks.min(jobs);
    let limit = slurm::parse_time(&a.time).map_err(SweepError::Usage)?;
    if let Some(w) = a.checkpoint_wall {
        RunSettings::check_checkpoint_wall("--checkpoint-wall", w).map_err(SweepError::Usage)?;
    }
    slurm::check_signal_seconds(a.signal_seconds, limit).map_err(SweepError::Usage)?;
    let durian = match &a.durian {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().context("finding the durian binary")?,
    };
    write_manifest(&plan, &dir, &spec)?;
    let slurm_dir = dir.slurm();
    std::fs::create_dir_all(&slurm_dir)
        .with_context(|| format!("creating {}", slurm_dir.display()))?;
    let mut run_args = Vec::new();
    if let Some(w) = a.checkpoint_wall {
        run_args.extend(["--checkpoint-wall".to_string(), w.to_string()]);
    }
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
        run_args,
    };
    let path = slurm_dir.join(format!("{}.sbatch", plan.sweep));
    durian_sweep::io::write_atomic(
        &path,
        script.render().as_bytes(),
        durian_sweep::io::Kind::Other,
    )
    .with_context(|| format!("writing {}", path.display()))?;
    crate::print_out(&format!("{}\n", path.display()))?;
    say!(
        "{} jobs in {tasks} array tasks of {} cpu(s); task output in {}",
        plan.jobs.len(),
        a.cpus_per_task,
        slurm_dir.display()
    );
    if a.submit {
        let out = std::process::Command::new("sbatch")
            .arg("--parsable")
            .arg(&path)
            .output()
            .context("running sbatch (is SLURM installed and on PATH?)")?;
        if !out.status.success() {
            anyhow::bail!(
                "sbatch refused the script: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let id = String::from_utf8_lossy(&out.stdout).trim().to_string();
        crate::print_out(&format!("submitted array job {id}\n"))?;
    }
    Ok(ExitCode::SUCCESS)
}
