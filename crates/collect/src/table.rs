//! Atomic Parquet tables of plain columns, with a unit and a doc string on every column.
//!
//! This is the only file that touches the arrow and parquet crates. The solver (`durian run`)
//! writes each job's `series.parquet` through [`write_f64_table`]; `collect` writes its derived
//! tables through [`write_table`]. Every write goes to a temporary file in the destination
//! folder, is fsynced, then renamed over the target, so a reader never sees half a table and a
//! crash leaves the previous version intact. Non-finite floats are refused, never written.
//!
//! Column metadata keys are [`UNIT_KEY`] and [`DOC_KEY`]; table metadata goes into the Parquet
//! key-value metadata (and the embedded Arrow schema, which is where pyarrow looks for it).
//!
//! This file owns the types and writing; `read` reads tables back.

mod read;
pub use read::*;

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float32Array, Float64Array, Int32Array, Int64Array,
    LargeStringArray, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::CollectError;

/// Field-metadata key holding a column's unit (e.g. `"k"`, `"k/r_s"`, `"1"` for dimensionless).
pub const UNIT_KEY: &str = "unit";
/// Field-metadata key holding a column's one-line meaning.
pub const DOC_KEY: &str = "doc";

/// Name, unit and meaning of one column; `const`-constructible so a column list can be a static.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnSpec {
    /// Column name, unique within a table.
    pub name: Cow<'static, str>,
    /// Unit in the simulation's units (r_s, k, b/k); `"1"` for dimensionless, `""` for labels.
    pub unit: Cow<'static, str>,
    /// One-line meaning, stored in the Parquet field metadata.
    pub doc: Cow<'static, str>,
}

impl ColumnSpec {
    /// `phi`, the packing fraction: every collected table's first identity column.
    pub const PHI: ColumnSpec = ColumnSpec::new("phi", "1", "packing fraction φ");
    /// `shear_rate`, the imposed rate γ̇ (k/b).
    pub const SHEAR_RATE: ColumnSpec = ColumnSpec::new("shear_rate", "k/b", "imposed shear rate γ̇");
    /// `n`, the number of bubbles.
    pub const N: ColumnSpec = ColumnSpec::new("n", "1", "number of bubbles");

    /// A spec from static strings, usable in `const` column lists.
    pub const fn new(name: &'static str, unit: &'static str, doc: &'static str) -> Self {
        Self {
            name: Cow::Borrowed(name),
            unit: Cow::Borrowed(unit),
            doc: Cow::Borrowed(doc),
        }
    }

    /// A spec from computed strings (e.g. `sxy_e_err` derived from `sxy_e`).
    pub fn owned(name: impl Into<String>, unit: impl Into<String>, doc: impl Into<String>) -> Self {
        Self {
            name: Cow::Owned(name.into()),
            unit: Cow::Owned(unit.into()),
            doc: Cow::Owned(doc.into()),
        }
    }
}

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    /// 64-bit floats; must all be finite when written.
    F64(Vec<f64>),
    /// 64-bit floats that may be undefined (an unmeasured residual, a χ² without degrees of
    /// freedom): written as Parquet nulls, never as a sentinel value; the others finite.
    OptF64(Vec<Option<f64>>),
    /// Unsigned counts and ids (N, seed).
    U64(Vec<u64>),
    /// Flags (complete, reliable).
    Bool(Vec<bool>),
    /// Labels (job name, dissipation model, branch).
    Utf8(Vec<String>),
}

impl ColumnData {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Self::F64(v) => v.len(),
            Self::OptF64(v) => v.len(),
            Self::U64(v) => v.len(),
            Self::Bool(v) => v.len(),
            Self::Utf8(v) => v.len(),
        }
    }

    /// True when the column has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn data_type(&self) -> DataType {
        match self {
            Self::F64(_) | Self::OptF64(_) => DataType::Float64,
            Self::U64(_) => DataType::UInt64,
            Self::Bool(_) => DataType::Boolean,
            Self::Utf8(_) => DataType::Utf8,
        }
    }

    fn to_array(&self) -> ArrayRef {
        match self {
            Self::F64(v) => Arc::new(Float64Array::from(v.clone())),
            Self::OptF64(v) => Arc::new(Float64Array::from(v.clone())),
            Self::U64(v) => Arc::new(UInt64Array::from(v.clone())),
            Self::Bool(v) => Arc::new(BooleanArray::from(v.clone())),
            Self::Utf8(v) => Arc::new(StringArray::from(v.clone())),
        }
    }
}

/// One named, documented column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Name, unit and doc.
    pub spec: ColumnSpec,
    /// Values.
    pub data: ColumnData,
}

/// A column-major table with table-level metadata, as written to and read from one Parquet file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Columns in file order; all of the same length when written.
    pub columns: Vec<Column>,
    /// Table-level key-value metadata (schema version, producer, description, …).
    pub metadata: BTreeMap<String, String>,
}

impl Table {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a column (builder style).
    pub fn push(&mut self, spec: ColumnSpec, data: ColumnData) -> &mut Self {
        self.columns.push(Column { spec, data });
        self
    }

    /// Sets one table-level metadata entry.
    pub fn meta(&mut self, key: impl Into<String>, value: impl Into<String>) -> &mut Self {
        self.metadata.insert(key.into(), value.into());
        self
    }

    /// Number of rows (length of the first column; 0 for a table without columns).
    pub fn num_rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }

    /// The column called `name`, if any.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.spec.name == name)
    }

    /// The float values of column `name`, if it exists and is a float column.
    pub fn f64(&self, name: &str) -> Option<&[f64]> {
        match &self.column(name)?.data {
            ColumnData::F64(v) => Some(v),
            _ => None,
        }
    }

    /// The values of column `name` that may be undefined, if it is such a column.
    pub fn opt_f64(&self, name: &str) -> Option<&[Option<f64>]> {
        match &self.column(name)?.data {
            ColumnData::OptF64(v) => Some(v),
            _ => None,
        }
    }

    /// The integer values of column `name`, if it exists and is a `u64` column.
    pub fn u64(&self, name: &str) -> Option<&[u64]> {
        match &self.column(name)?.data {
            ColumnData::U64(v) => Some(v),
            _ => None,
        }
    }

    /// The labels of column `name`, if it exists and is a string column.
    pub fn utf8(&self, name: &str) -> Option<&[String]> {
        match &self.column(name)?.data {
            ColumnData::Utf8(v) => Some(v),
            _ => None,
        }
    }

    /// The flags of column `name`, if it exists and is a boolean column.
    pub fn bool(&self, name: &str) -> Option<&[bool]> {
        match &self.column(name)?.data {
            ColumnData::Bool(v) => Some(v),
            _ => None,
        }
    }
}

/// Writes a table of `f64` columns given row by row (the solver's natural layout), atomically.
///
/// `rows[i][j]` is the value of column `columns[j]` in row `i`; every row must have
/// `columns.len()` values. Each column's unit and doc go into its field metadata; `metadata`
/// goes into the file's key-value metadata. Fails with [`CollectError::NonFinite`] naming the
/// column and row of the first NaN/inf, and writes nothing in that case.
pub fn write_f64_table<R: AsRef<[f64]>>(
    path: &Path,
    columns: &[ColumnSpec],
    rows: &[R],
    metadata: &[(String, String)],
) -> Result<(), CollectError> {
    write_table(path, &f64_rows_table(path, columns, rows, metadata)?)
}

/// The table [`write_f64_table`] writes, for a writer that changes it first (a job's tables
/// store their counts as integers); `path` only names the file in a shape error.
pub fn f64_rows_table<R: AsRef<[f64]>>(
    path: &Path,
    columns: &[ColumnSpec],
    rows: &[R],
    metadata: &[(String, String)],
) -> Result<Table, CollectError> {
    let mut data: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); columns.len()];
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_ref();
        if row.len() != columns.len() {
            return Err(CollectError::Shape {
                what: format!("{}: row {i}", path.display()),
                expected: columns.len(),
                got: row.len(),
            });
        }
        for (col, &v) in data.iter_mut().zip(row) {
            col.push(v);
        }
    }
    let mut table = Table::new();
    for (spec, values) in columns.iter().zip(data) {
        table.push(spec.clone(), ColumnData::F64(values));
    }
    for (k, v) in metadata {
        table.meta(k.clone(), v.clone());
    }
    Ok(table)
}

/// Writes a table of `f64` columns given column by column, atomically; see [`write_f64_table`].
pub fn write_f64_columns<C: AsRef<[f64]>>(
    path: &Path,
    columns: &[ColumnSpec],
    data: &[C],
    metadata: &[(String, String)],
) -> Result<(), CollectError> {
    if data.len() != columns.len() {
        return Err(CollectError::Shape {
            what: format!("{}: number of columns", path.display()),
            expected: columns.len(),
            got: data.len(),
        });
    }
    let mut table = Table::new();
    for (spec, values) in columns.iter().zip(data) {
        table.push(spec.clone(), ColumnData::F64(values.as_ref().to_vec()));
    }
    for (k, v) in metadata {
        table.meta(k.clone(), v.clone());
    }
    write_table(path, &table)
}

/// Validates `table` (unique names, equal lengths, finite floats) and writes it atomically.
pub fn write_table(path: &Path, table: &Table) -> Result<(), CollectError> {
    let batch = to_batch(path, table)?;
    let kv: Vec<KeyValue> = table
        .metadata
        .iter()
        .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
        .collect();
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata(Some(kv))
        .build();
    atomic_write(path, |file| {
        let pq = |source| CollectError::Parquet {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(pq)?;
        writer.write(&batch).map_err(pq)?;
        let file = writer.into_inner().map_err(pq)?;
        file.sync_all().map_err(|e| CollectError::io(path, e))
    })
}

/// Checks the table and turns it into one Arrow record batch carrying all metadata.
fn to_batch(path: &Path, table: &Table) -> Result<RecordBatch, CollectError> {
    let rows = table.num_rows();
    let mut seen = BTreeSet::new();
    let mut fields = Vec::with_capacity(table.columns.len());
    let mut arrays = Vec::with_capacity(table.columns.len());
    for col in &table.columns {
        let name = col.spec.name.as_ref();
        if !seen.insert(name) {
            return Err(CollectError::DuplicateColumn(name.to_string()));
        }
        if col.data.len() != rows {
            return Err(CollectError::Shape {
                what: format!("{}: column `{name}`", path.display()),
                expected: rows,
                got: col.data.len(),
            });
        }
        let non_finite = match &col.data {
            ColumnData::F64(values) => values.iter().enumerate().find(|(_, v)| !v.is_finite()),
            ColumnData::OptF64(values) => values
                .iter()
                .enumerate()
                .find_map(|(i, v)| v.as_ref().filter(|v| !v.is_finite()).map(|v| (i, v))),
            _ => None,
        };
        if let Some((row, &value)) = non_finite {
            let job = table.columns.iter().find_map(|c| match &c.data {
                ColumnData::Utf8(jobs) if c.spec.name.as_ref() == "job" => jobs.get(row).cloned(),
                _ => None,
            });
            return Err(CollectError::NonFinite {
                job,
                column: name.to_string(),
                row,
                value,
            });
        }
        let meta: BTreeMap<String, String> = [
            (UNIT_KEY.to_string(), col.spec.unit.to_string()),
            (DOC_KEY.to_string(), col.spec.doc.to_string()),
        ]
        .into();
        let nullable = matches!(col.data, ColumnData::OptF64(_));
        fields.push(Field::new(name, col.data.data_type(), nullable).with_metadata(meta));
        arrays.push(col.data.to_array());
    }
    let schema = Arc::new(Schema::new_with_metadata(fields, table.metadata.clone()));
    let arrow = |source| CollectError::Arrow {
        path: path.to_path_buf(),
        source,
    };
    if arrays.is_empty() {
        return RecordBatch::try_new_with_options(
            schema,
            arrays,
            &arrow_array::RecordBatchOptions::new().with_row_count(Some(0)),
        )
        .map_err(arrow);
    }
    RecordBatch::try_new(schema, arrays).map_err(arrow)
}

/// Runs `write` on a fresh temporary file beside `path`, then renames it over `path` and fsyncs
/// the folder; on any error the temporary file is removed and `path` is untouched.
pub fn atomic_write(
    path: &Path,
    write: impl FnOnce(File) -> Result<(), CollectError>,
) -> Result<(), CollectError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| CollectError::io(&dir, e))?;
    /// The contract's atomic write reports its own I/O errors; ours carry the path already.
    enum Fail {
        Io(std::io::Error),
        Collect(CollectError),
    }
    impl From<std::io::Error> for Fail {
        fn from(e: std::io::Error) -> Self {
            Fail::Io(e)
        }
    }
    durian_contract::atomic::write_with(path, |tmp| {
        let file = File::create(tmp).map_err(|e| Fail::Collect(CollectError::io(tmp, e)))?;
        write(file).map_err(Fail::Collect)
    })
    .map_err(|f| match f {
        Fail::Io(e) => CollectError::io(path, e),
        Fail::Collect(e) => e,
    })
}

/// Removes the temporary files a killed writer left in the tables folder `dir`, by the
/// contract's cluster-safe rule ([`durian_contract::atomic::stale_temp`]: pid gone here and
/// unchanged for ten minutes), so a `collect` on another node keeps its own.
pub fn remove_stale_temps(dir: &Path) -> Result<usize, CollectError> {
    durian_contract::atomic::remove_stale_temps(dir, durian_contract::atomic::Writers::Anyone)
        .map_err(|e| CollectError::io(dir, e))
}

/// Writes a small text file (JSON, markdown) with the same temp + fsync + rename discipline.
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> Result<(), CollectError> {
    atomic_write(path, |mut file| {
        file.write_all(bytes)
            .and_then(|()| file.sync_all())
            .map_err(|e| CollectError::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch folder removed when the test ends (also on panic).
    struct TmpDir(PathBuf);

    impl Drop for TmpDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    impl std::ops::Deref for TmpDir {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    fn tmpdir(name: &str) -> TmpDir {
        let d = std::env::temp_dir().join(format!("durian-collect-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TmpDir(d)
    }

    const COLS: &[ColumnSpec] = &[
        ColumnSpec::new("time", "b/k", "simulation time"),
        ColumnSpec::new("sxy_e", "k", "elastic shear stress"),
    ];

    #[test]
    fn rows_round_trip_with_units_and_metadata() {
        let dir = tmpdir("rt");
        let path = dir.join("s.parquet");
        let rows = vec![vec![0.0, 1.5], vec![0.1, -2.0], vec![0.2, 3.25]];
        let meta = vec![("producer".to_string(), "test".to_string())];
        write_f64_table(&path, COLS, &rows, &meta).unwrap();
        let cols = read_f64_columns(&path, &["sxy_e", "time"]).unwrap();
        assert_eq!(cols[0], vec![1.5, -2.0, 3.25]);
        assert_eq!(cols[1], vec![0.0, 0.1, 0.2]);
        let t = read_table(&path).unwrap();
        assert_eq!(t.metadata.get("producer").map(String::as_str), Some("test"));
        assert_eq!(t.column("time").unwrap().spec.unit, "b/k");
        assert_eq!(t.column("sxy_e").unwrap().spec.doc, "elastic shear stress");
        assert_eq!(read_units(&path).unwrap()["sxy_e"], "k");
        // No temporary file is left behind.
        let names: Vec<_> = std::fs::read_dir(&*dir).unwrap().collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn nan_is_refused_with_column_and_row_and_old_file_survives() {
        let dir = tmpdir("nan");
        let path = dir.join("s.parquet");
        write_f64_table(&path, COLS, &[[1.0, 2.0]], &[]).unwrap();
        let err = write_f64_table(&path, COLS, &[[1.0, 2.0], [2.0, f64::NAN]], &[]).unwrap_err();
        match err {
            CollectError::NonFinite { column, row, .. } => {
                assert_eq!(column, "sxy_e");
                assert_eq!(row, 1);
            }
            e => panic!("wrong error {e}"),
        }
        let cols = read_f64_columns(&path, &["sxy_e"]).unwrap();
        assert_eq!(cols[0], vec![2.0]);
        assert_eq!(std::fs::read_dir(&*dir).unwrap().count(), 1);
    }

    #[test]
    fn ragged_rows_and_missing_columns_are_errors() {
        let dir = tmpdir("ragged");
        let path = dir.join("s.parquet");
        let err = write_f64_table(&path, COLS, &[vec![1.0]], &[]).unwrap_err();
        assert!(matches!(
            err,
            CollectError::Shape {
                expected: 2,
                got: 1,
                ..
            }
        ));
        write_f64_table::<Vec<f64>>(&path, COLS, &[], &[]).unwrap();
        assert_eq!(read_f64_columns(&path, &["time"]).unwrap()[0].len(), 0);
        let err = read_f64_columns(&path, &["nope"]).unwrap_err();
        assert!(err.to_string().contains("nope"), "{err}");
    }

    #[test]
    fn mixed_table_round_trips() {
        let dir = tmpdir("mixed");
        let path = dir.join("t.parquet");
        let mut t = Table::new();
        t.push(
            ColumnSpec::new("name", "", "job"),
            ColumnData::Utf8(vec!["a".into(), "b".into()]),
        )
        .push(
            ColumnSpec::new("n", "1", "bubbles"),
            ColumnData::U64(vec![3, 4]),
        )
        .push(
            ColumnSpec::new("ok", "", "flag"),
            ColumnData::Bool(vec![true, false]),
        )
        .push(
            ColumnSpec::new("x", "k", "x"),
            ColumnData::F64(vec![0.5, 1.5]),
        )
        .meta("schema_version", "1");
        write_table(&path, &t).unwrap();
        let back = read_table(&path).unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn a_non_finite_value_names_its_job() {
        let dir = tmpdir("infjob");
        let mut t = Table::new();
        t.push(
            ColumnSpec::new("job", "", "job folder"),
            ColumnData::Utf8(vec!["phi0.8-aaa".into(), "phi0.9-bbb".into()]),
        )
        .push(
            ColumnSpec::new("sxy_e", "k", "x"),
            ColumnData::F64(vec![0.5, f64::INFINITY]),
        );
        let e = write_table(&dir.join("t.parquet"), &t)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("job phi0.9-bbb: column `sxy_e` row 1: value inf"),
            "{e}"
        );
    }
}
