//! The study's tables: starts combined into one row per run, written as `accuracy.parquet`
//! (units and meanings in the schema) and `accuracy.txt`.

use super::run::{Row, OBSERVABLES};
use super::{AccuracyError, Settings};
use durian_collect::table::{write_table, ColumnData, Table};
use durian_collect::ColumnSpec;
use durian_core::{write_atomic, Scene};

/// Standard error of the mean of `xs` from their scatter (0 for fewer than two).
fn scatter_error(xs: &[f64]) -> f64 {
    let n = xs.len() as f64;
    if xs.len() < 2 {
        return 0.0;
    }
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (var / n).sqrt()
}

/// Combines the same run over independent starts into one row.
///
/// Means are averaged. The error is the larger of two estimates of the error of that average:
/// the scatter between starts (honest, because starts are independent, but itself noisy for a
/// few starts) and the per-start blocking errors added in quadrature.
pub(super) fn combine_starts(per_start: &[Vec<Row>]) -> Vec<Row> {
    let k = per_start.len();
    if k == 1 {
        return per_start[0].clone();
    }
    let kf = k as f64;
    (0..per_start[0].len())
        .map(|i| {
            let runs: Vec<&Row> = per_start.iter().map(|rows| &rows[i]).collect();
            let mut row = runs[0].clone();
            row.steps = runs.iter().map(|r| r.steps).sum();
            row.wall = runs.iter().map(|r| r.wall).sum();
            row.samples = runs.iter().map(|r| r.samples).sum();
            let failed: Vec<&&Row> = runs.iter().filter(|r| !r.measured).collect();
            if !failed.is_empty() {
                row.measured = false;
                row.status = failed[0].status.clone();
                if row.status == "diverged" {
                    row.error = format!(
                        "in {} of {k} starts; first: {}",
                        failed.len(),
                        failed[0].error
                    );
                }
                row.wall_per_strain = 0.0;
                row.steps_per_strain = 0.0;
                row.mean = [0.0; 3];
                row.err = [0.0; 3];
                row.rel = [0.0; 3];
                row.rel_err = [0.0; 3];
                row.below_noise = [false; 3];
            } else {
                row.wall_per_strain = runs.iter().map(|r| r.wall_per_strain).sum::<f64>() / kf;
                row.steps_per_strain = runs.iter().map(|r| r.steps_per_strain).sum::<f64>() / kf;
                for o in 0..3 {
                    let means: Vec<f64> = runs.iter().map(|r| r.mean[o]).collect();
                    let rels: Vec<f64> = runs.iter().map(|r| r.rel[o]).collect();
                    let quad = |f: &dyn Fn(&Row) -> f64| {
                        runs.iter().map(|r| f(r).powi(2)).sum::<f64>().sqrt() / kf
                    };
                    row.mean[o] = means.iter().sum::<f64>() / kf;
                    row.err[o] = scatter_error(&means).max(quad(&|r| r.err[o]));
                    if row.reference {
                        row.rel_err[o] = row.err[o] / row.mean[o].abs().max(f64::MIN_POSITIVE);
                        row.below_noise[o] = true;
                    } else {
                        row.rel[o] = rels.iter().sum::<f64>() / kf;
                        row.rel_err[o] = scatter_error(&rels).max(quad(&|r| r.rel_err[o]));
                        row.below_noise[o] = row.rel[o].abs() < 2.0 * row.rel_err[o];
                    }
                }
            }
            row.traj_measured = runs.iter().all(|r| r.traj_measured);
            row.traj = if row.traj_measured {
                runs.iter().map(|r| r.traj).sum::<f64>() / kf
            } else {
                0.0
            };
            row
        })
        .collect()
}

/// Writes `accuracy.parquet` and `accuracy.txt` into `out`.
pub(super) fn write_tables(
    out: &std::path::Path,
    rows: &[Row],
    scene: &Scene,
    args: &Settings,
    starts: usize,
    start_strain: f64,
    n: usize,
) -> Result<(), AccuracyError> {
    let f = |g: &dyn Fn(&Row) -> f64| ColumnData::F64(rows.iter().map(g).collect());
    let s = |g: &dyn Fn(&Row) -> String| ColumnData::Utf8(rows.iter().map(g).collect());
    let b = |g: &dyn Fn(&Row) -> bool| ColumnData::Bool(rows.iter().map(g).collect());
    let u = |g: &dyn Fn(&Row) -> u64| ColumnData::U64(rows.iter().map(g).collect());
    let mut t = Table::new();
    t.push(
        ColumnSpec::new("variant", "", "integrator-solver label"),
        s(&|r| r.variant.clone()),
    )
    .push(
        ColumnSpec::new("integrator", "", "euler or implicit"),
        s(&|r| r.integrator.clone()),
    )
    .push(
        ColumnSpec::new("solver", "", "direct or cg"),
        s(&|r| r.solver.clone()),
    )
    .push(
        ColumnSpec::new("cg_tol", "1", "CG relative residual (0 for direct)"),
        f(&|r| r.cg_tol),
    )
    .push(ColumnSpec::new("dt", "b/k", "time step"), f(&|r| r.dt))
    .push(
        ColumnSpec::new(
            "status",
            "",
            "reference, ok, diverged or refused: stability bound",
        ),
        s(&|r| r.status.clone()),
    )
    .push(
        ColumnSpec::new(
            "error",
            "",
            "why the run has no result (empty when measured)",
        ),
        s(&|r| r.error.clone()),
    )
    .push(
        ColumnSpec::new("reference", "", "the reference run"),
        b(&|r| r.reference),
    )
    .push(
        ColumnSpec::new(
            "measured",
            "",
            "false: refused or diverged; its numeric columns are 0",
        ),
        b(&|r| r.measured),
    )
    .push(
        ColumnSpec::new("samples", "1", "samples in the window"),
        u(&|r| r.samples),
    )
    .push(
        ColumnSpec::new("steps", "1", "steps taken"),
        u(&|r| r.steps),
    )
    .push(
        ColumnSpec::new("wall_seconds", "s", "wall time of the run"),
        f(&|r| r.wall),
    )
    .push(
        ColumnSpec::new("wall_per_strain", "s", "wall seconds per unit strain"),
        f(&|r| r.wall_per_strain),
    )
    .push(
        ColumnSpec::new("steps_per_strain", "1", "steps per unit strain"),
        f(&|r| r.steps_per_strain),
    );
    for (k, (name, unit, doc)) in OBSERVABLES.iter().enumerate() {
        t.push(
            ColumnSpec::owned(*name, *unit, format!("time average of {doc}")),
            f(&|r| r.mean[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_err"),
                *unit,
                format!("statistical error of {name} (blocking)"),
            ),
            f(&|r| r.err[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_rel"),
                "1",
                format!("({name} − reference)/|reference|"),
            ),
            f(&|r| r.rel[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_rel_err"),
                "1",
                format!("combined statistical error of {name}_rel (reference row: its own)"),
            ),
            f(&|r| r.rel_err[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_below_noise"),
                "",
                format!("|{name}_rel| < 2·{name}_rel_err"),
            ),
            b(&|r| r.below_noise[k]),
        );
    }
    t.push(
        ColumnSpec::new("traj_max_disp", "r_s", "max over bubbles of the minimum-image displacement from the reference after traj_strain"),
        f(&|r| r.traj),
    )
    .push(ColumnSpec::new("traj_measured", "", "the run reached traj_strain"), b(&|r| r.traj_measured));
    t.meta(
        "durian.scene",
        scene
            .clone()
            .resolve()
            .map(|r| r.canonical_json())
            .unwrap_or_default(),
    )
    .meta(
        "durian.units",
        "length: small radius r_s; time: b/k; stress: k (2D); wall: s",
    )
    .meta("durian.accuracy.window", args.window.to_string())
    .meta("durian.accuracy.transient", args.transient.to_string())
    .meta("durian.accuracy.traj_strain", args.trajectory.to_string())
    .meta("durian.accuracy.start_strain", start_strain.to_string())
    .meta("durian.accuracy.starts", starts.to_string())
    .meta("durian.accuracy.n", n.to_string());
    write_table(&out.join("accuracy.parquet"), &t).map_err(|e| {
        AccuracyError::Failed(format!("writing {}/accuracy.parquet: {e}", out.display()))
    })?;
    write_atomic(
        &out.join("accuracy.txt"),
        table_text(rows, args, starts).as_bytes(),
    )
    .map_err(|e| AccuracyError::Failed(format!("writing {}/accuracy.txt: {e}", out.display())))
}

/// The table as text: one line per run, relative differences with their error bars.
pub fn table_text(rows: &[Row], args: &Settings, starts: usize) -> String {
    let mut s = format!(
        "{starts} start(s), window {} strain each, trajectory after {} strain; rel = (run − reference)/|reference| ± combined error; * = below noise (< 2σ)\n",
        args.window, args.trajectory
    );
    s += &format!(
        "{:<18} {:>6} {:>10} {:>10} {:>22} {:>22} {:>22} {:>10}  status\n",
        "variant",
        "dt",
        "s/strain",
        "steps/str",
        "rel <sxy_e>",
        "rel <sxy_v>",
        "rel <p_e>",
        "traj r_s"
    );
    for r in rows {
        let cell = |k: usize| {
            if r.measured {
                format!(
                    "{:+.2e}±{:.1e}{}",
                    r.rel[k],
                    r.rel_err[k],
                    if r.below_noise[k] { "*" } else { " " }
                )
            } else {
                "—".into()
            }
        };
        let traj = if r.traj_measured {
            format!("{:.2e}", r.traj)
        } else {
            "—".into()
        };
        s += &format!(
            "{:<18} {:>6} {:>10.3} {:>10.0} {:>22} {:>22} {:>22} {:>10}  {}{}\n",
            r.variant,
            r.dt,
            r.wall_per_strain,
            r.steps_per_strain,
            cell(0),
            cell(1),
            cell(2),
            traj,
            r.status,
            if r.error.is_empty() || r.status.starts_with("refused") {
                String::new()
            } else {
                format!(": {}", r.error)
            }
        );
    }
    s
}
