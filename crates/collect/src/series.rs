//! The one format of a job's own tables (`series.parquet`, `corr.parquet`, `dv_hist.parquet`,
//! `steps.parquet`): the contract's columns with units and docs, counts stored as integers as in
//! the collected tables, and the file metadata that makes each file self-describing (its
//! resolved scene, the units, the stress sign, and the numerics version, version and commit of
//! the binary that wrote it).
//! Every job writes them through [`write_series`], whether it ran alone or in a sweep.

use crate::error::CollectError;
use crate::table::{f64_rows_table, read_f64_columns, write_table, ColumnData, ColumnSpec, Table};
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

/// Writes one job table at `path` (atomically, as every table): `rows` in `columns` order, the
/// counts of [`crate::jobs::INTEGER_COLUMNS`] as unsigned integers, and `provenance` (the
/// binary's numerics version, version and commit) beside the scene in the file metadata.
pub fn write_series(
    path: &Path,
    canonical_scene_json: &str,
    provenance: &[(String, String)],
    columns: &[Column],
    rows: &[Vec<f64>],
) -> Result<(), CollectError> {
    let mut metadata = series_metadata(canonical_scene_json);
    metadata.extend_from_slice(provenance);
    let mut table = f64_rows_table(path, &column_specs(columns), rows, &metadata)?;
    crate::samples::integer_columns(&mut table, crate::jobs::INTEGER_COLUMNS);
    write_table(path, &table)
}

/// Reads back a job table's rows in `columns` order, bit-exact (a job that extends a finished
/// shorter one starts with its rows).
pub fn read_series(path: &Path, columns: &[Column]) -> Result<Vec<Vec<f64>>, CollectError> {
    let names: Vec<&str> = columns.iter().map(|c| c.name).collect();
    let cols = read_f64_columns(path, &names)?;
    let n = cols.first().map_or(0, |c| c.len());
    Ok((0..n)
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect())
}

/// The series of a job that is not done yet, from its append-only stream (`series.rows`, see
/// [`durian_contract::rows`]): the samples up to its last checkpoint or beyond.
pub fn read_stream(path: &Path) -> Result<Table, CollectError> {
    let columns = durian_contract::SERIES_COLUMNS;
    let rows = durian_contract::rows::read(path, columns.len(), None)
        .map_err(|e| CollectError::io(path, e))?;
    let mut table = Table::new();
    for (j, spec) in column_specs(columns).into_iter().enumerate() {
        table.push(spec, ColumnData::F64(rows.iter().map(|r| r[j]).collect()));
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_running_jobs_stream_reads_as_its_series_table() {
        let dir = std::env::temp_dir().join(format!("durian-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("series.rows");
        let _ = std::fs::remove_file(&path);
        let ncols = durian_contract::SERIES_COLUMNS.len();
        let rows: Vec<Vec<f64>> = (0..5)
            .map(|i| (0..ncols).map(|j| (i * 100 + j) as f64 / 3.0).collect())
            .collect();
        durian_contract::rows::append(&path, ncols, &rows).unwrap();
        let t = read_stream(&path).unwrap();
        assert_eq!(t.num_rows(), 5);
        let name = durian_contract::SERIES_COLUMNS[2].name;
        let col = t.f64(name).unwrap();
        assert_eq!(col[4].to_bits(), (402.0f64 / 3.0).to_bits());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
