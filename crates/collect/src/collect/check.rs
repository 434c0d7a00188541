//! The tables about the tables: `units.parquet` (every column's unit and meaning, for readers
//! that drop Arrow field metadata) and `check.json` (what an independent reader checks).

use serde_json::{json, Value};

use super::CollectReport;
use crate::schema::type_name;
use crate::table::{self, ColumnData, Table};

/// `units.parquet`: one row per (table, column) of the other tables with its unit and meaning,
/// so readers that drop Arrow field metadata (pandas, polars) still see the units.
pub(super) fn units_table(tables: &[(String, Table)]) -> Table {
    let mut rows: Vec<(String, String, String, String)> = Vec::new();
    for (name, t) in tables {
        for c in &t.columns {
            rows.push((
                name.clone(),
                c.spec.name.to_string(),
                c.spec.unit.to_string(),
                c.spec.doc.to_string(),
            ));
        }
    }
    let col = |f: fn(&(String, String, String, String)) -> &String| {
        ColumnData::Utf8(rows.iter().map(|r| f(r).clone()).collect())
    };
    let mut t = Table::new();
    t.push(
        table::ColumnSpec::new("table", "", "file name of the table in tables/"),
        col(|r| &r.0),
    )
    .push(
        table::ColumnSpec::new("column", "", "column name in that table"),
        col(|r| &r.1),
    )
    .push(
        table::ColumnSpec::new(
            "unit",
            "",
            "unit of the column (1: dimensionless; empty: a label or flag)",
        ),
        col(|r| &r.2),
    )
    .push(
        table::ColumnSpec::new("meaning", "", "what the column holds"),
        col(|r| &r.3),
    );
    t.meta("schema", "durian.units/1").meta(
        "description",
        "the unit and meaning of every column of the other tables, for readers that drop Arrow field metadata (pandas, polars)",
    );
    t
}

fn json_value(data: &ColumnData, row: usize) -> Value {
    match data {
        ColumnData::F64(v) => json!(v[row]),
        ColumnData::OptF64(v) => json!(v[row]),
        ColumnData::U64(v) => json!(v[row]),
        ColumnData::Bool(v) => json!(v[row]),
        ColumnData::Utf8(v) => json!(v[row]),
    }
}

/// The expectations file for scripts/check_tables.py: per table its row count, columns (name,
/// type, unit), metadata, and every value of the first, middle and last rows.
pub(super) fn check_json(tables: &[(String, Table)], report: &CollectReport) -> Value {
    let mut out = serde_json::Map::new();
    for (name, t) in tables {
        let rows = t.num_rows();
        let mut picks: Vec<usize> = if rows == 0 {
            Vec::new()
        } else {
            vec![0, rows / 2, rows - 1]
        };
        picks.dedup();
        let values: Vec<Value> = picks
            .iter()
            .flat_map(|&r| {
                t.columns.iter().map(move |c| {
                    json!({"row": r, "column": c.spec.name, "value": json_value(&c.data, r)})
                })
            })
            .collect();
        let columns: Vec<Value> = t
            .columns
            .iter()
            .map(|c| json!({"name": c.spec.name, "type": type_name(&c.data), "unit": c.spec.unit}))
            .collect();
        out.insert(
            name.clone(),
            json!({"rows": rows, "columns": columns, "metadata": t.metadata, "values": values}),
        );
    }
    json!({
        "producer": concat!("durian-collect ", env!("CARGO_PKG_VERSION")),
        "jobs_found": report.jobs_found,
        "jobs_averaged": report.averaged.len(),
        "jobs_skipped": report.skipped.len(),
        "tables": out,
    })
}
