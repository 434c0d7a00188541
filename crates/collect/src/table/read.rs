//! Reading tables back: f64 columns, whole tables with their metadata, column units.

use super::*;

/// Reads the named columns of a Parquet file as `f64`, in the order asked.
///
/// Integer and `f32` columns are converted; a missing column, a non-numeric column or a null
/// value is an error naming the column.
pub fn read_f64_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, CollectError> {
    let (schema_names, builder) = open(path)?;
    let mut roots = Vec::with_capacity(names.len());
    for name in names {
        match schema_names.iter().position(|n| n == name) {
            Some(i) => roots.push(i),
            None => {
                return Err(CollectError::MissingColumn {
                    path: path.to_path_buf(),
                    column: (*name).to_string(),
                    available: schema_names.join(", "),
                })
            }
        }
    }
    let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
    let batches = read_batches(path, builder.with_projection(mask))?;
    let mut out = vec![Vec::new(); names.len()];
    for batch in &batches {
        for (dst, name) in out.iter_mut().zip(names) {
            let array = batch
                .column_by_name(name)
                .expect("projected column is present");
            append_f64(path, name, array.as_ref(), dst)?;
        }
    }
    Ok(out)
}

/// Reads a whole Parquet file: every column with its unit/doc, and the table metadata.
pub fn read_table(path: &Path) -> Result<Table, CollectError> {
    let (_, builder) = open(path)?;
    let schema = builder.schema().clone();
    let batches = read_batches(path, builder)?;
    let mut table = Table::new();
    for (k, v) in schema.metadata() {
        if k != "ARROW:schema" {
            table.meta(k.clone(), v.clone());
        }
    }
    for (j, field) in schema.fields().iter().enumerate() {
        let meta = field.metadata();
        let spec = ColumnSpec::owned(
            field.name().clone(),
            meta.get(UNIT_KEY).cloned().unwrap_or_default(),
            meta.get(DOC_KEY).cloned().unwrap_or_default(),
        );
        let name = field.name().as_str();
        let data = match field.data_type() {
            DataType::UInt64 => {
                let mut v = Vec::new();
                for b in &batches {
                    let a = downcast::<UInt64Array>(path, name, b.column(j).as_ref())?;
                    check_no_nulls(path, name, a, v.len())?;
                    v.extend(a.values().iter().copied());
                }
                ColumnData::U64(v)
            }
            DataType::Boolean => {
                let mut v = Vec::new();
                for b in &batches {
                    let a = downcast::<BooleanArray>(path, name, b.column(j).as_ref())?;
                    check_no_nulls(path, name, a, v.len())?;
                    v.extend(a.values().iter());
                }
                ColumnData::Bool(v)
            }
            DataType::Utf8 | DataType::LargeUtf8 => {
                let mut v = Vec::new();
                for b in &batches {
                    let a = b.column(j).as_ref();
                    check_no_nulls(path, name, a, v.len())?;
                    if let Some(s) = a.as_any().downcast_ref::<StringArray>() {
                        v.extend(s.iter().map(|x| x.unwrap_or_default().to_string()));
                    } else {
                        let s = downcast::<LargeStringArray>(path, name, a)?;
                        v.extend(s.iter().map(|x| x.unwrap_or_default().to_string()));
                    }
                }
                ColumnData::Utf8(v)
            }
            // A nullable double column holds undefined values as nulls (ColumnData::OptF64).
            DataType::Float64 if field.is_nullable() => {
                let mut v = Vec::new();
                for b in &batches {
                    let a = downcast::<Float64Array>(path, name, b.column(j).as_ref())?;
                    v.extend(a.iter());
                }
                ColumnData::OptF64(v)
            }
            _ => {
                let mut v = Vec::new();
                for b in &batches {
                    append_f64(path, name, b.column(j).as_ref(), &mut v)?;
                }
                ColumnData::F64(v)
            }
        };
        table.push(spec, data);
    }
    Ok(table)
}

/// Opens a Parquet file for reading and lists its top-level column names.
pub(super) fn open(
    path: &Path,
) -> Result<(Vec<String>, ParquetRecordBatchReaderBuilder<File>), CollectError> {
    let file = File::open(path).map_err(|e| CollectError::io(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|source| CollectError::Parquet {
            path: path.to_path_buf(),
            source,
        })?;
    let names = builder
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    Ok((names, builder))
}

pub(super) fn read_batches(
    path: &Path,
    builder: ParquetRecordBatchReaderBuilder<File>,
) -> Result<Vec<RecordBatch>, CollectError> {
    let reader = builder.build().map_err(|source| CollectError::Parquet {
        path: path.to_path_buf(),
        source,
    })?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| CollectError::Arrow {
            path: path.to_path_buf(),
            source,
        })
}

pub(super) fn downcast<'a, T: 'static>(
    path: &Path,
    name: &str,
    array: &'a dyn Array,
) -> Result<&'a T, CollectError> {
    array
        .as_any()
        .downcast_ref::<T>()
        .ok_or_else(|| CollectError::ColumnType {
            path: path.to_path_buf(),
            column: name.to_string(),
            found: array.data_type().to_string(),
            expected: std::any::type_name::<T>(),
        })
}

pub(super) fn check_no_nulls(
    path: &Path,
    name: &str,
    array: &dyn Array,
    offset: usize,
) -> Result<(), CollectError> {
    if array.null_count() == 0 {
        return Ok(());
    }
    let row = (0..array.len()).find(|&i| array.is_null(i)).unwrap_or(0);
    Err(CollectError::Null {
        path: path.to_path_buf(),
        column: name.to_string(),
        row: offset + row,
    })
}

/// Appends a numeric Arrow array to `dst` as `f64`.
pub(super) fn append_f64(
    path: &Path,
    name: &str,
    array: &dyn Array,
    dst: &mut Vec<f64>,
) -> Result<(), CollectError> {
    check_no_nulls(path, name, array, dst.len())?;
    let any = array.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        dst.extend_from_slice(a.values());
    } else if let Some(a) = any.downcast_ref::<Float32Array>() {
        dst.extend(a.values().iter().map(|&x| f64::from(x)));
    } else if let Some(a) = any.downcast_ref::<Int64Array>() {
        dst.extend(a.values().iter().map(|&x| x as f64));
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        dst.extend(a.values().iter().map(|&x| x as f64));
    } else if let Some(a) = any.downcast_ref::<Int32Array>() {
        dst.extend(a.values().iter().map(|&x| f64::from(x)));
    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
        dst.extend(a.values().iter().map(|&x| f64::from(x)));
    } else {
        return Err(CollectError::ColumnType {
            path: path.to_path_buf(),
            column: name.to_string(),
            found: array.data_type().to_string(),
            expected: "a numeric column",
        });
    }
    Ok(())
}

/// Reads the unit stored on each column of a Parquet file (empty string when absent).
pub fn read_units(path: &Path) -> Result<BTreeMap<String, String>, CollectError> {
    let (_, builder) = open(path)?;
    Ok(builder
        .schema()
        .fields()
        .iter()
        .map(|f| {
            (
                f.name().clone(),
                f.metadata().get(UNIT_KEY).cloned().unwrap_or_default(),
            )
        })
        .collect())
}
