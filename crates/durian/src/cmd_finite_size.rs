//! `durian finite-size`: one collapse fit per system size and φ_J extrapolated to L → ∞.

use std::path::PathBuf;

use crate::InputError;
use clap::Args;
use durian_collect::finite_size::{finite_size, finite_size_table, report_text, FiniteSizeOptions};
use durian_collect::table::write_table;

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
    let opts = FiniteSizeOptions {
        quantity: args.quantity.clone(),
        max_rate: args.max_rate,
        min_rate: args.min_rate,
        bootstrap: args.bootstrap,
        seed: args.seed,
    };
    opts.check_inputs(&args.tables).map_err(InputError)?;
    let report = finite_size(&args.tables, &opts)?;
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join("finite_size.parquet");
    write_table(&path, &finite_size_table(&report))?;
    let mut written = vec![format!("  {}", path.display())];
    for size in &report.sizes {
        let sub = args.out.join(size.folder_name());
        std::fs::create_dir_all(&sub)?;
        let (collapse, fits) = size.tables(&args.quantity);
        for (file, t) in [
            ("collapse.parquet", collapse),
            ("collapse_fits.parquet", fits),
        ] {
            write_table(&sub.join(file), &t)?;
            written.push(format!("  {}", sub.join(file).display()));
        }
    }
    let (text, list) = (report_text(&report), written.join("\n"));
    crate::print_out(&format!("{text}\ntables:\n{list}\n"))?;
    Ok(())
}
