//! `durian accuracy SCENE.toml`: parses the arguments, runs the accuracy study
//! ([`durian_accuracy`]) with a progress bar and prints its table.
//!
//! A failed start is reported and the command exits 1 with the others' table written; input
//! errors ([`AccuracyError::is_input`]) exit 2 (in `main`).

use crate::cmd_run::load_scene;
use crate::InputError;
use durian_accuracy::{self as accuracy, AccuracyError, Settings, Study};
use durian_sweep::single::out_folder;
use indicatif::ProgressBar;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `durian accuracy`.
#[derive(clap::Args, Debug)]
pub struct AccuracyArgs {
    /// Scene file (TOML) naming the physical point (φ, γ̇, box, dissipation).
    pub scene: PathBuf,
    /// Override a scene key, e.g. --set shear_rate=1e-4 (repeatable; values in TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Time steps to map, comma separated (b/k); the smallest is the reference's.
    #[arg(
        long,
        default_value = "0.05,0.1,0.2,0.5,1,2,5",
        allow_hyphen_values = true
    )]
    pub dts: String,
    /// Integrator-solver variants: euler|implicit, then direct or cg<tol>, e.g. implicit-cg1e-8.
    #[arg(
        long,
        default_value = "euler-direct,euler-cg1e-6,euler-cg1e-8,implicit-cg1e-10,implicit-direct"
    )]
    pub variants: String,
    /// Strain of the transient that makes the common start (scene's own settings).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub transient: f64,
    /// Strain window of every compared run.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub window: f64,
    /// Strain after which trajectories are compared.
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true)]
    pub trajectory: f64,
    /// Output folder (default results/accuracy/<scene file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Independent starts (seeds seed, seed+1, ...), each with its own reference; their
    /// differences are averaged and the error bar comes from their scatter. Run in parallel.
    #[arg(long, default_value_t = 1)]
    pub starts: u64,
    /// Print no progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The progress bar as the study's [`accuracy::Progress`].
struct Bar(ProgressBar);

impl accuracy::Progress for Bar {
    fn run_done(&self) {
        self.0.inc(1);
    }
    fn message(&self, text: &str) {
        self.0.set_message(text.to_string());
    }
}

/// Runs `durian accuracy`.
pub fn run(args: &AccuracyArgs) -> anyhow::Result<ExitCode> {
    let (dts, variants) = accuracy::parse_lists(&args.dts, &args.variants)?;
    let scene = load_scene(&args.scene, &args.set)?;
    let settings = Settings {
        dts,
        variants,
        transient: args.transient,
        window: args.window,
        trajectory: args.trajectory,
        starts: args.starts,
        out: args
            .out
            .clone()
            .unwrap_or_else(|| out_folder(&args.scene, "results/accuracy")),
    };
    let study = Study::new(scene, settings).map_err(|e| match e {
        AccuracyError::Setting(m) => InputError(m),
        e => InputError(format!("{}: {e}", args.scene.display())),
    })?;
    say!(
        "durian accuracy: {}; {} start(s) on {} thread(s)",
        study.resolved(),
        args.starts,
        rayon::current_num_threads().min(args.starts as usize)
    );
    let bar = Bar(durian_sweep::progress::bars::bar(
        args.quiet,
        study.total_runs(),
        "{bar:30} {pos}/{len} runs  elapsed {elapsed}  eta {eta}",
    ));
    let report = study.run(&bar);
    bar.0.finish_and_clear();
    let report = report?;
    // Only a closed pipe or a full disk can fail here; the tables are already written.
    let text = accuracy::table_text(&report.rows, study.settings(), report.starts_done);
    if let Err(e) = crate::print_out(&text) {
        say!("warning: printing the table: {e}");
    }
    say!("-> {}/accuracy.parquet", study.settings().out.display());
    let failures = report.failure_lines(args.starts);
    for line in &failures {
        say!("{line}");
    }
    Ok(ExitCode::from(u8::from(!failures.is_empty())))
}
