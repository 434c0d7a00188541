//! Row-level tables joining many jobs: every job's time series (`samples.parquet`), the velocity
//! correlation C(y) (`corr.parquet`) and the Δv distributions (`dv_hist.parquet`).
//!
//! Each output row starts with the job's identity (job, job_id, phi, shear_rate, n,
//! dissipation, seed) so a plot can filter without a second table.

use crate::jobs::JobInfo;
use crate::table::{ColumnData, ColumnSpec, Table};
use crate::CollectError;

/// Identity columns prepended to every joined table, one value per row.
fn identity_columns(t: &mut Table, rows: &[(&JobInfo, usize)]) {
    let rep = |f: &dyn Fn(&JobInfo) -> f64| {
        ColumnData::F64(
            rows.iter()
                .flat_map(|(j, k)| std::iter::repeat_n(f(j), *k))
                .collect(),
        )
    };
    let rep_u = |f: &dyn Fn(&JobInfo) -> u64| {
        ColumnData::U64(
            rows.iter()
                .flat_map(|(j, k)| std::iter::repeat_n(f(j), *k))
                .collect(),
        )
    };
    let rep_s = |f: &dyn Fn(&JobInfo) -> String| {
        ColumnData::Utf8(
            rows.iter()
                .flat_map(|(j, k)| std::iter::repeat_n(f(j), *k))
                .collect(),
        )
    };
    t.push(
        ColumnSpec::new("job", "", "job folder name <job_name>-<id>"),
        rep_s(&|j| j.job.clone()),
    )
    .push(
        ColumnSpec::new("job_id", "", "content hash of the resolved scene"),
        rep_s(&|j| j.id.clone()),
    )
    .push(ColumnSpec::PHI, rep(&|j| j.phi))
    .push(ColumnSpec::SHEAR_RATE, rep(&|j| j.shear_rate))
    .push(ColumnSpec::N, rep_u(&|j| j.n))
    .push(
        ColumnSpec::new("dissipation", "", "viscous model: durian or mean_field"),
        rep_s(&|j| j.dissipation.clone()),
    )
    .push(
        ColumnSpec::new("seed", "1", "seed of the initial packing"),
        rep_u(&|j| j.seed),
    );
}

/// Concatenates `parts` (one table per job, same column names) after the identity columns.
///
/// `required` columns must be present in every part; every part's columns are kept in the
/// first part's order, with the first part's unit and doc. Columns missing from a later part
/// are an error naming the job, since a ragged join would silently misalign rows.
pub fn join(
    parts: &[(&JobInfo, Table)],
    required: &[&str],
    schema: &str,
    description: &str,
) -> Result<Table, CollectError> {
    let mut t = Table::new();
    let rows: Vec<(&JobInfo, usize)> = parts.iter().map(|(j, p)| (*j, p.num_rows())).collect();
    identity_columns(&mut t, &rows);
    t.meta("schema", schema).meta("description", description);
    let Some((_, first)) = parts.first() else {
        // An empty table still has the required columns so readers see a stable schema.
        for name in required {
            t.push(
                ColumnSpec::owned(*name, "", ""),
                ColumnData::F64(Vec::new()),
            );
        }
        return Ok(t);
    };
    for (job, part) in parts {
        for name in required {
            if part.column(name).is_none() {
                return Err(CollectError::MissingColumn {
                    path: job.dir.clone(),
                    column: (*name).to_string(),
                    available: part
                        .columns
                        .iter()
                        .map(|c| c.spec.name.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
    }
    for col in &first.columns {
        let name = col.spec.name.as_ref();
        if t.column(name).is_some() {
            continue;
        }
        let mut data = match &col.data {
            ColumnData::F64(_) => ColumnData::F64(Vec::new()),
            ColumnData::OptF64(_) => ColumnData::OptF64(Vec::new()),
            ColumnData::U64(_) => ColumnData::U64(Vec::new()),
            ColumnData::Bool(_) => ColumnData::Bool(Vec::new()),
            ColumnData::Utf8(_) => ColumnData::Utf8(Vec::new()),
        };
        for (job, part) in parts {
            let missing = || CollectError::MissingColumn {
                path: job.dir.clone(),
                column: name.to_string(),
                available: String::from("(differs from the first job)"),
            };
            let src = &part.column(name).ok_or_else(missing)?.data;
            match (&mut data, src) {
                (ColumnData::F64(d), ColumnData::F64(s)) => d.extend_from_slice(s),
                (ColumnData::OptF64(d), ColumnData::OptF64(s)) => d.extend_from_slice(s),
                (ColumnData::U64(d), ColumnData::U64(s)) => d.extend_from_slice(s),
                (ColumnData::Bool(d), ColumnData::Bool(s)) => d.extend_from_slice(s),
                (ColumnData::Utf8(d), ColumnData::Utf8(s)) => d.extend_from_slice(s),
                // Jobs written before counts were stored as integers (12-22) hold them as
                // doubles: join as doubles (exact below 2⁵³) and let integer_columns, which
                // every caller runs next, make the column uint64 again.
                (ColumnData::F64(d), ColumnData::U64(s)) => d.extend(s.iter().map(|&v| v as f64)),
                (ColumnData::U64(d), ColumnData::F64(s)) => {
                    let mut joined: Vec<f64> = d.iter().map(|&v| v as f64).collect();
                    joined.extend_from_slice(s);
                    data = ColumnData::F64(joined);
                }
                _ => {
                    return Err(CollectError::ColumnType {
                        path: job.dir.clone(),
                        column: name.to_string(),
                        found: "another type than in the first job".into(),
                        expected: "the same type in every job",
                    })
                }
            }
        }
        t.push(col.spec.clone(), data);
    }
    Ok(t)
}

/// Turns the double columns named in `names` into uint64 when every value is a whole number in
/// [0, 2⁵³] (the counts of [`crate::jobs::INTEGER_COLUMNS`]); a column with any other value
/// stays double, so nothing is ever rounded.
pub fn integer_columns(t: &mut Table, names: &[&str]) {
    for col in t.columns.iter_mut() {
        if !names.contains(&col.spec.name.as_ref()) {
            continue;
        }
        if let ColumnData::F64(v) = &col.data {
            let whole = |x: f64| x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= 9.007e15;
            if v.iter().all(|&x| whole(x)) {
                col.data = ColumnData::U64(v.iter().map(|&x| x as u64).collect());
            }
        }
    }
}

/// Adds the `after_transient` flag to a joined samples table (true for averaged rows).
pub fn mark_transient(t: &mut Table, parts: &[(&JobInfo, Table)], transients: &[f64]) {
    let mut flags = Vec::with_capacity(t.num_rows());
    for ((_, part), &tr) in parts.iter().zip(transients) {
        match part.f64("strain") {
            Some(s) => flags.extend(s.iter().map(|&x| x >= tr)),
            None => flags.extend(std::iter::repeat_n(false, part.num_rows())),
        }
    }
    t.push(
        ColumnSpec::new(
            "after_transient",
            "",
            "true for samples used in the averages (strain ≥ transient)",
        ),
        ColumnData::Bool(flags),
    );
}

/// Names the Δv histogram component: strings pass through; numeric codes 0, 1, 2 mean
/// `abs` (|Δv|), `x` (|Δv_x|), `y` (|Δv_y|), as the solver writes them; other codes are kept
/// as their decimal text.
pub fn normalize_component(t: &mut Table) {
    let Some(col) = t.columns.iter_mut().find(|c| c.spec.name == "component") else {
        return;
    };
    let names: Vec<String> = match &col.data {
        ColumnData::Utf8(_) => return,
        ColumnData::F64(v) => v.iter().map(|&c| code_name(c)).collect(),
        ColumnData::U64(v) => v.iter().map(|&c| code_name(c as f64)).collect(),
        ColumnData::OptF64(v) => v.iter().map(|c| c.map_or("".into(), code_name)).collect(),
        ColumnData::Bool(v) => v.iter().map(|b| b.to_string()).collect(),
    };
    col.data = ColumnData::Utf8(names);
    col.spec.unit = "".into();
    col.spec.doc = "abs: |Δv|, x: |Δv_x|, y: |Δv_y| (contact velocity differences)".into();
}

fn code_name(c: f64) -> String {
    match c {
        0.0 => "abs".into(),
        1.0 => "x".into(),
        2.0 => "y".into(),
        _ => format!("{c}"),
    }
}
