//! `durian-collect`: from job folders to the tables a physicist plots and fits.
//!
//! Modules, in the order data flows:
//! - [`table`]: atomic Parquet tables of documented columns. The only module that knows
//!   arrow/parquet.
//! - [`series`]: the one format of a job's own tables (`series.parquet` …), written by every job.
//! - [`jobs`]: finds job folders and parses the data contract (scene/status/summary JSON).
//! - [`stats`]: time averages with error bars that survive correlated samples (blocking,
//!   integrated autocorrelation time, drift check, seed combination).
//! - [`flow`]: per-job averages of stresses, pressure, contact numbers and energy, and the
//!   seed-merged state points.
//! - [`samples`]: row-level tables joining all jobs (series, C(y), Δv histograms).
//! - [`collapse`]: Olsson–Teitel rescaling and the fit of (φ_J, Δ, q) with bootstrap errors.
//! - [`collect()`]: the pipeline that writes `results/<sweep>/tables/`; [`schema`] documents it.
//! - [`summary`]: the human summary printed by `durian collect`.
//! - [`rng`]: the seeded PRNG behind the bootstrap.
//!
//! This crate must never depend on `durian-core`: it reads the data contract (scene.json,
//! status.json, series.parquet, summary.json), not the solver's types. The contract's names,
//! job states and series columns come from `durian-contract`, the leaf crate the solver and the
//! sweep runner write by.
//!
//! ```no_run
//! use durian_collect::{collect, CollectOptions};
//! let report = collect(std::path::Path::new("results/quick"), &CollectOptions::default())?;
//! println!("{} jobs averaged", report.averaged.len());
//! # Ok::<(), durian_collect::CollectError>(())
//! ```
#![warn(missing_docs)]

pub mod collapse;
pub mod collect;
mod error;
pub mod finite_size;
pub mod flow;
pub mod jobs;
pub mod rng;
pub mod samples;
pub mod schema;
pub mod series;
pub mod stats;
pub mod summary;
pub mod table;

pub use collect::{collect, CollectOptions, CollectReport, PlannedJob, Verdict};
pub use error::CollectError;
pub use table::{read_f64_columns, write_f64_table, ColumnSpec};
