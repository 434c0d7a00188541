//! `durian`: the command-line front end. Thin by design: it parses arguments, calls one library
//! function per command (`durian-sweep` for runs, sweeps and their progress bars,
//! `durian-collect` for tables, `durian-accuracy` for the accuracy study) and prints what it
//! returns. Exit codes: 0 success, 1 a job failed, 2 bad input (nothing written).

/// `eprintln!` that never panics: with stderr closed (`durian sweep run … 2>&1 | head -1`) the
/// text is dropped and the work goes on, as for stdout in [`print_out`].
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod cmd_accuracy;
mod cmd_collect;
mod cmd_finite_size;
mod cmd_run;
mod cmd_scene;
mod cmd_sweep;

use clap::{Parser, Subcommand};
use durian_accuracy::AccuracyError;
use durian_sweep::{single::SingleError, SweepError};
use std::io::Write;
use std::process::ExitCode;

/// Writes `text` to stdout. A reader that closed the pipe (`durian scene --explain | head`) is
/// not an error: the rest of the output is dropped quietly (no panic, no exit 101).
pub fn print_out(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r,
    }
}

/// Error for input the user must fix: main maps it to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Whether an error is the user's input (exit 2): ours, or the library's input errors.
fn is_input(e: &anyhow::Error) -> bool {
    e.downcast_ref::<InputError>().is_some()
        || e.downcast_ref::<SweepError>()
            .is_some_and(SweepError::is_input)
        || matches!(e.downcast_ref::<SingleError>(), Some(SingleError::Input(_)))
        || e.downcast_ref::<AccuracyError>()
            .is_some_and(AccuracyError::is_input)
}

/// Durian's bubble model of foams near jamming: runs, sweeps, tables.
#[derive(Parser, Debug)]
#[command(name = "durian", version, about)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run one scene to its end: time series, final configuration, summary.
    Run(cmd_run::RunArgs),
    /// Explain the scene keys, or validate a scene file.
    Scene(cmd_scene::SceneArgs),
    /// Run, inspect and distribute φ×γ̇ sweeps.
    #[command(subcommand)]
    Sweep(cmd_sweep::SweepCmd),
    /// Time averages with error bars, Parquet tables and collapse fits of a sweep's results.
    Collect(cmd_collect::CollectArgs),
    /// Collapse fits at several system sizes and φ_J extrapolated to L → ∞.
    FiniteSize(cmd_finite_size::FiniteSizeArgs),
    /// Map what accuracy costs: time steps × solvers × integrators against a reference run.
    Accuracy(cmd_accuracy::AccuracyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.cmd {
        Cmd::Run(a) => cmd_run::run(a),
        Cmd::Scene(a) => cmd_scene::run(a),
        Cmd::Sweep(c) => cmd_sweep::run(c),
        Cmd::Collect(a) => cmd_collect::run(a).map(|()| ExitCode::SUCCESS),
        Cmd::FiniteSize(a) => cmd_finite_size::run(a).map(|()| ExitCode::SUCCESS),
        Cmd::Accuracy(a) => cmd_accuracy::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            say!("error: {e:#}");
            ExitCode::from(if is_input(&e) { 2 } else { 1 })
        }
    }
}
