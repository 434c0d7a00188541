//! `durian-collect`: from job folders to the tables a physicist plots and fits.
//!
//! Layers, in the order data flows:
//! - [`table`]: atomic Parquet tables of documented columns (also used by `durian run` for each
//!   job's `series.parquet`). The only module that knows arrow/parquet.
//! - [`stats`]: time averages with error bars that survive correlated samples (block averaging,
//!   integrated autocorrelation time, drift check).
//!
//! This crate must never depend on `durian-core`: it reads the data contract (scene.json,
//! status.json, series.parquet, summary.json), not the solver's types.
#![warn(missing_docs)]

pub mod collapse;
mod error;
pub mod flow;
pub mod jobs;
pub mod rng;
pub mod samples;
pub mod stats;
pub mod table;

pub use error::CollectError;
pub use table::{read_f64_columns, write_f64_table, ColumnSpec};
