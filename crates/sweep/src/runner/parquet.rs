//! The writer every job uses for its tables: the collect crate's one job-table format
//! ([`durian_collect::series`]), so a job's `series.parquet` is written where its job runs and
//! read by the crate that averages it; the binary passes nothing but this writer.

use super::JobWriter;
use durian_core::{Column, ResolvedScene};
use std::path::Path;

/// Writes each job's `series.parquet` (and extra tables) in [`durian_collect::series`]'s format,
/// with the binary's provenance in every file.
pub struct ParquetWriter {
    provenance: Vec<(String, String)>,
}

impl ParquetWriter {
    /// The writer of a binary of `version` built from `commit` (both go into every table's
    /// metadata, with the numerics version, as in the collected tables).
    pub fn new(version: &str, commit: &str) -> Self {
        ParquetWriter {
            provenance: crate::results::binary_provenance(version, commit),
        }
    }
}

impl JobWriter for ParquetWriter {
    fn write_series(
        &self,
        path: &Path,
        scene: &ResolvedScene,
        columns: &[Column],
        rows: &[Vec<f64>],
    ) -> Result<(), String> {
        let scene = scene.canonical_json();
        durian_collect::series::write_series(path, &scene, &self.provenance, columns, rows)
            .map_err(|e| e.to_string())
    }

    fn read_rows(&self, path: &Path, columns: &[Column]) -> Result<Vec<Vec<f64>>, String> {
        durian_collect::series::read_series(path, columns).map_err(|e| e.to_string())
    }
}
