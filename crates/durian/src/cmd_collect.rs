//! `durian collect`: the command-line face of `durian-collect`. Only turns arguments into
//! [`durian_collect::CollectOptions`], runs the pipeline and prints its summary. The plan and
//! the provenance come from the sweep's side ([`durian_sweep::results`]), each planned job
//! checked by [`durian_sweep::integrity::verify`] before `collect` may read it.

use std::path::{Path, PathBuf};

use anyhow::Context;
use durian_collect::{collect, jobs, summary, CollectOptions, PlannedJob, Verdict};
use durian_sweep::layout;
use durian_sweep::{integrity, results, SweepSpec};

use crate::InputError;

/// `durian collect SWEEP|RESULTS_DIR`: time averages with error bars, Parquet tables, collapse.
#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    /// A sweep file `sweeps/X.toml` (results in `<results>/X/`) or a results folder with `jobs/`.
    pub input: PathBuf,
    /// Root of the results folders when INPUT is a sweep file (default: `results/` beside the
    /// `sweeps/` folder holding it, else `results/` here).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Strain dropped before averaging, for every job (default: each scene's `transient`, 1.5).
    #[arg(long)]
    pub transient: Option<f64>,
    /// Jamming packing fraction of the collapse (default 0.8423, thesis §3.3.2).
    #[arg(long)]
    pub phi_j: Option<f64>,
    /// Stress exponent Δ of the collapse σ/|Δφ|^Δ (default 1.2).
    #[arg(long)]
    pub delta: Option<f64>,
    /// Shear-thinning exponent q of the collapse γ̇/|Δφ|^(Δ/q) (default 0.5).
    #[arg(long)]
    pub q: Option<f64>,
    /// Fit φ_J, Δ and q to collapse the data best instead of using the values above.
    #[arg(long)]
    pub fit: bool,
    /// Resamples of the fit's statistical error (seeds drawn per flow curve, each redrawn from
    /// its own error bar); the systematic error comes from refitting over rate windows.
    #[arg(long, default_value_t = 100)]
    pub bootstrap: usize,
    /// Seed of the bootstrap resampling.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_BOOTSTRAP_SEED)]
    pub seed: u64,
    /// Flow-point column collapsed (its absolute value), e.g. sxy_e or sxy_tot.
    #[arg(long, default_value = "sxy_e")]
    pub quantity: String,
    /// Only points with shear rate below this enter the collapse (thesis §2.3.1: γ̇ < 1e-2,
    /// where σᵉ ≫ σᵛ); `inf` keeps every rate.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_MAX_RATE)]
    pub max_rate: f64,
    /// Leave points below this shear rate out of the collapse (to see how the fit depends on
    /// the slowest rates, where the finite box matters most).
    #[arg(long)]
    pub min_rate: Option<f64>,
    /// Write the tables even if some jobs of the plan are missing, unfinished or damaged (the
    /// tables list them; unfinished ones are averaged with complete = false).
    #[arg(long)]
    pub partial: bool,
    /// The `--set KEY=VALUE` overrides the sweep was run with (`durian sweep run FILE --set …`):
    /// collects `<results>/<stem>+KEY=VALUE/` against the overridden plan; repeatable. Only with
    /// a sweep file (a results folder already is one sweep's, overrides and all).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The sweep file given as INPUT (`None` for a results folder) and the results folder it
/// collects.
fn sweep_and_dir(args: &CollectArgs, root: &Path) -> anyhow::Result<(Option<SweepSpec>, PathBuf)> {
    let Some(spec) = results::sweep_input(&args.input, &args.set)? else {
        return Ok((None, jobs::resolve_results_dir(&args.input, root)?));
    };
    for note in &spec.notes {
        say!("note: {note}");
    }
    let dir = if args.set.is_empty() {
        jobs::resolve_results_dir(&args.input, root)?
    } else {
        results::overridden_dir(&spec, root, &args.input, &args.set)?
    };
    Ok((Some(spec), dir))
}

/// Runs `durian collect`: writes `<results>/<sweep>/tables/` and prints the summary.
pub fn run(args: &CollectArgs) -> anyhow::Result<()> {
    let mut opts = CollectOptions {
        transient: args.transient,
        phi_j: args.phi_j,
        delta: args.delta,
        q: args.q,
        fit: args.fit,
        bootstrap: args.bootstrap,
        seed: args.seed,
        quantity: args.quantity.clone(),
        max_rate: args.max_rate,
        min_rate: args.min_rate,
        plan: None,
        partial: args.partial,
        provenance: Vec::new(),
        key_docs: results::scene_key_docs(),
    };
    opts.check_flags().map_err(InputError)?;
    let root = args
        .results
        .clone()
        .unwrap_or_else(|| layout::default_results_root(&args.input));
    let (spec, dir) = sweep_and_dir(args, &root)?;
    let verify = |d: &Path| integrity::verify(d).map(drop).map_err(|e| e.to_string());
    let plan = results::plan_folders(spec.as_ref(), &dir)?.into_iter();
    opts.plan = Some(
        plan.map(|folder| PlannedJob {
            verdict: Verdict::of(&dir.join(layout::JOBS_DIR).join(&folder), verify),
            folder,
        })
        .collect(),
    );
    let commit = env!("DURIAN_GIT_COMMIT");
    let version = env!("CARGO_PKG_VERSION");
    opts.provenance = results::provenance(spec.as_ref(), &args.input, &dir, version, commit);
    let report = collect(&dir, &opts).with_context(|| format!("collecting {}", dir.display()))?;
    crate::print_out(&summary::summary_text(&report))?;
    if report.damaged > 0 {
        anyhow::bail!(
            "{} damaged job(s) left out of the tables; `durian sweep run` redoes them",
            report.damaged
        );
    }
    Ok(())
}
