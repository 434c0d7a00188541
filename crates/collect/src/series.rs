//! The one format of a job's own tables (`series.parquet`, `corr.parquet`, `dv_hist.parquet`,
//! `steps.parquet`): the contract's columns with units and docs, and the file metadata that
//! makes each file self-describing (its resolved scene, the units, the stress sign).
//! Every job writes them through [`write_series`], whether it ran alone or in a sweep.

use crate::error::CollectError;
use crate::table::{write_f64_table, ColumnSpec};
use durian_contract::Column;
use std::path::Path;

/// Metadata key holding the job's canonical resolved scene (JSON).
pub const SCENE_KEY: &str = "durian.scene";

/// The file metadata of every job table: the scene, the units and the stress sign convention.
pub fn series_metadata(canonical_scene_json: &str) -> Vec<(String, String)> {
    vec![
        (SCENE_KEY.to_string(), canonical_scene_json.to_string()),
        ("durian.units".to_string(), "length: small radius; time: b/k; stress: k (2D)".to_string()),
        ("durian.sign".to_string(), "sigma_ab = -(1/V) sum_contacts r_a f_b (Cauchy, tension positive); r = r_j - r_i, f on j".to_string()),
    ]
}

/// Column specs (name, unit, doc) for the contract's column descriptions.
pub fn column_specs(columns: &[Column]) -> Vec<ColumnSpec> {
    columns
        .iter()
        .map(|c| ColumnSpec::new(c.name, c.unit, c.doc))
        .collect()
}

/// Writes one job table at `path` (atomically, as every table): `rows` in `columns` order.
pub fn write_series(
    path: &Path,
    canonical_scene_json: &str,
    columns: &[Column],
    rows: &[Vec<f64>],
) -> Result<(), CollectError> {
    write_f64_table(
        path,
        &column_specs(columns),
        rows,
        &series_metadata(canonical_scene_json),
    )
}
