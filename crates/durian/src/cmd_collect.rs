//! `durian collect`: the command-line face of `durian-collect`.
//!
//! Only turns arguments into [`durian_collect::CollectOptions`], runs the pipeline and prints
//! its summary; every number is computed in the library.

use std::path::PathBuf;

use anyhow::Context;
use durian_collect::{collect, jobs, summary, CollectOptions};

/// `durian collect SWEEP|RESULTS_DIR`: time averages with error bars, Parquet tables, collapse.
#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    /// A sweep file `sweeps/X.toml` (results in `<results>/X/`) or a results folder with `jobs/`.
    pub input: PathBuf,
    /// Root of the results folders when INPUT is a sweep file.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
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
    /// Bootstrap resamples over points for the fit's uncertainty.
    #[arg(long, default_value_t = 100)]
    pub bootstrap: usize,
    /// Seed of the bootstrap resampling.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_BOOTSTRAP_SEED)]
    pub seed: u64,
    /// Flow-point column collapsed (its absolute value), e.g. sxy_e or sxy_tot.
    #[arg(long, default_value = "sxy_e")]
    pub quantity: String,
    /// Leave points above this shear rate out of the collapse (thesis: 1e-2, σᵉ ≫ σᵛ below).
    #[arg(long)]
    pub max_rate: Option<f64>,
}

/// Runs `durian collect`: writes `<results>/<sweep>/tables/` and prints the summary.
pub fn run(args: &CollectArgs) -> anyhow::Result<()> {
    let dir = jobs::resolve_results_dir(&args.input, &args.results)?;
    let opts = CollectOptions {
        transient: args.transient,
        phi_j: args.phi_j,
        delta: args.delta,
        q: args.q,
        fit: args.fit,
        bootstrap: args.bootstrap,
        seed: args.seed,
        quantity: args.quantity.clone(),
        max_rate: args.max_rate,
    };
    let report = collect(&dir, &opts).with_context(|| format!("collecting {}", dir.display()))?;
    crate::print_out(&summary::summary_text(&report))?;
    Ok(())
}
