//! `durian finite-size`: one collapse fit per system size and φ_J extrapolated to L → ∞.

use std::path::PathBuf;

use clap::Args;
use durian_collect::finite_size::{finite_size, finite_size_table, report_text, FiniteSizeOptions};

/// Arguments of `durian finite-size`.
#[derive(Args, Debug)]
pub struct FiniteSizeArgs {
    /// The `tables/` folder (or its flow_points.parquet) of each size, two or more.
    #[arg(required = true, num_args = 2..)]
    pub tables: Vec<PathBuf>,
    /// Folder to write finite_size.parquet into (created if missing), and each size's
    /// collapse.parquet and collapse_fits.parquet into `<out>/<name of its tables folder>/`.
    #[arg(long)]
    pub out: PathBuf,
    /// Flow-point column collapsed (its absolute value).
    #[arg(long, default_value = "sxy_e")]
    pub quantity: String,
    /// Only points with shear rate below this enter each collapse (`inf` keeps every rate).
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_MAX_RATE)]
    pub max_rate: f64,
    /// Only points with shear rate at or above this enter (inclusive; default 0: all): one
    /// common window for sizes whose slowest rates differ.
    #[arg(long, default_value_t = 0.0)]
    pub min_rate: f64,
    /// Resamples of each size's statistical error.
    #[arg(long, default_value_t = 100)]
    pub bootstrap: usize,
    /// Seed of the resampling.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_BOOTSTRAP_SEED)]
    pub seed: u64,
}

/// Runs `durian finite-size`: prints the per-size fits and the extrapolation, writes the table.
pub fn run(args: &FiniteSizeArgs) -> anyhow::Result<()> {
    if args.max_rate.is_nan() || args.max_rate <= 0.0 {
        return Err(crate::InputError(format!(
            "--max-rate {}: must be a shear rate > 0 (or inf)",
            args.max_rate
        ))
        .into());
    }
    if !(args.min_rate.is_finite() && args.min_rate >= 0.0 && args.min_rate < args.max_rate) {
        return Err(crate::InputError(format!(
            "--min-rate {}: must be a shear rate in [0, --max-rate {})",
            args.min_rate, args.max_rate
        ))
        .into());
    }
    for t in &args.tables {
        if !t.exists() {
            return Err(crate::InputError(format!(
                "{}: no such tables folder or file (give a sweep's results/<name>/tables)",
                t.display()
            ))
            .into());
        }
    }
    let opts = FiniteSizeOptions {
        quantity: args.quantity.clone(),
        max_rate: args.max_rate,
        min_rate: args.min_rate,
        bootstrap: args.bootstrap,
        seed: args.seed,
    };
    let report = finite_size(&args.tables, &opts)?;
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join("finite_size.parquet");
    durian_collect::table::write_table(&path, &finite_size_table(&report))?;
    let mut written = vec![path];
    for size in &report.sizes {
        let dir = if size.source.is_dir() {
            size.source.clone()
        } else {
            size.source.parent().map(PathBuf::from).unwrap_or_default()
        };
        let name = dir
            .file_name()
            .map(PathBuf::from)
            .unwrap_or_else(|| "size".into());
        let sub = args.out.join(name);
        std::fs::create_dir_all(&sub)?;
        let (collapse, fits) = size.tables(&args.quantity);
        for (file, t) in [
            ("collapse.parquet", collapse),
            ("collapse_fits.parquet", fits),
        ] {
            durian_collect::table::write_table(&sub.join(file), &t)?;
            written.push(sub.join(file));
        }
    }
    let list: Vec<String> = written
        .iter()
        .map(|p| format!("  {}", p.display()))
        .collect();
    crate::print_out(&format!(
        "{}\ntables:\n{}\n",
        report_text(&report),
        list.join("\n")
    ))?;
    Ok(())
}
