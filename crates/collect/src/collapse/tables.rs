//! The collapse's tables: `collapse.parquet`, one row per rescaled point with the branch's
//! master curve beside it, and `collapse_fits.parquet`, one row per rate window of the fit.

use super::*;
use crate::table::{ColumnData, ColumnSpec, Table};

/// The rescaled table: one row per point with a branch (points exactly at φ_J are dropped).
///
/// `labels` are (n, dissipation) per point, carried through for filtering.
pub fn collapse_table(
    pts: &[CollapsePoint],
    labels: &[(u64, String)],
    p: &CollapseParams,
    quantity: &str,
    fit: Option<&FitResult>,
) -> Table {
    type Row<'a> = (CollapsePoint, &'a (u64, String), Rescaled);
    let rows: Vec<Row> = pts
        .iter()
        .zip(labels)
        .zip(rescale(pts, p))
        .filter_map(|((pt, l), r)| r.map(|r| (*pt, l, r)))
        .collect();
    let f = |g: &dyn Fn(&Row) -> f64| ColumnData::F64(rows.iter().map(g).collect());
    let mut t = Table::new();
    t.push(ColumnSpec::PHI, f(&|r| r.0.phi))
        .push(ColumnSpec::SHEAR_RATE, f(&|r| r.0.shear_rate))
        .push(
            ColumnSpec::N,
            ColumnData::U64(rows.iter().map(|r| r.1 .0).collect()),
        )
        .push(
            ColumnSpec::new("dissipation", "", "viscous model"),
            ColumnData::Utf8(rows.iter().map(|r| r.1 .1.clone()).collect()),
        )
        .push(
            ColumnSpec::new("branch", "", "above or below φ_J"),
            ColumnData::Utf8(rows.iter().map(|r| r.2.branch.as_str().into()).collect()),
        )
        .push(ColumnSpec::new("dphi", "1", "φ − φ_J"), f(&|r| r.2.dphi))
        .push(
            ColumnSpec::owned(
                "sigma",
                "k",
                format!("|{quantity}| of the seed-merged point"),
            ),
            f(&|r| r.0.sigma),
        )
        .push(
            ColumnSpec::new("sigma_err", "k", "standard error of sigma"),
            f(&|r| r.0.sigma_err),
        )
        .push(ColumnSpec::new("x", "k/b", "γ̇/|Δφ|^(Δ/q)"), f(&|r| r.2.x))
        .push(ColumnSpec::new("y", "k", "σ/|Δφ|^Δ"), f(&|r| r.2.y))
        .push(
            ColumnSpec::new("y_err", "k", "standard error of y"),
            f(&|r| r.2.y_err),
        )
        .push(
            ColumnSpec::new(
                "y_master",
                "k",
                "branch master curve (polynomial in ln x) at x",
            ),
            f(&|r| r.2.y_master),
        );
    t.meta("schema", "durian.collapse/1")
        .meta(
            "master_curve",
            "y_master: least-squares polynomial of degree <= 4 in ln x per branch (guide only)",
        )
        .meta(
            "description",
            "Olsson-Teitel collapse y = sigma/|dphi|^delta vs x = shear_rate/|dphi|^(delta/q)",
        )
        .meta("quantity", quantity)
        .meta("phi_j", p.phi_j.to_string())
        .meta("delta", p.delta.to_string())
        .meta("q", p.q.to_string())
        .meta("quality", quality(pts, p).to_string())
        .meta(
            "quality_definition",
            "rms difference in ln y between each point and the other curves of its branch \
             (linear interpolation in ln x, overlapping ranges only)",
        )
        .meta("fitted", fit.is_some().to_string());
    if let Some(fr) = fit {
        let tot = fr.total();
        t.meta("phi_j_err", tot.phi_j.to_string())
            .meta("delta_err", tot.delta.to_string())
            .meta("q_err", tot.q.to_string())
            .meta("phi_j_stat", fr.stat.phi_j.to_string())
            .meta("delta_stat", fr.stat.delta.to_string())
            .meta("q_stat", fr.stat.q.to_string())
            .meta("phi_j_sys", fr.sys.phi_j.to_string())
            .meta("delta_sys", fr.sys.delta.to_string())
            .meta("q_sys", fr.sys.q.to_string())
            .meta(
                "errors",
                "*_err = stat (+) sys in quadrature; stat: realization bootstrap (seeds per \
                 curve with replacement, each redrawn from its own error); sys: half the \
                 range over the default and systematic rate windows (collapse_fits.parquet)",
            )
            .meta("chi2_dof", fr.chi2_dof.to_string())
            .meta("bootstrap", fr.bootstrap.to_string())
            .meta("systematic_windows", fr.systematic_fitted().to_string());
    }
    t
}

/// `collapse_fits.parquet`: one row per rate window the fit was repeated over (the default,
/// the systematic family, the lowest-rate scan), with its best parameters, `S` and χ²/dof;
/// windows that could not be fitted say why in `failure`, and their numbers are 0 (χ²/dof null).
pub fn fits_table(fr: &FitResult) -> Table {
    let w = &fr.windows;
    let val = |g: fn(&(CollapseParams, f64, f64)) -> f64| {
        ColumnData::F64(
            w.iter()
                .map(|x| x.fit.as_ref().map_or(0.0, g))
                .map(|v| if v.is_finite() { v } else { f64::MAX })
                .collect(),
        )
    };
    let mut t = Table::new();
    t.push(
        ColumnSpec::new("window", "", "what the window leaves out"),
        ColumnData::Utf8(w.iter().map(|x| x.name.clone()).collect()),
    )
    .push(
        ColumnSpec::new(
            "role",
            "",
            "default, systematic (enters sys) or min_rate_scan (phi_J against the lowest rate)",
        ),
        ColumnData::Utf8(w.iter().map(|x| x.role.as_str().into()).collect()),
    )
    .push(
        ColumnSpec::new("min_rate", "k/b", "lowest shear rate in the window"),
        ColumnData::F64(w.iter().map(|x| x.min_rate).collect()),
    )
    .push(
        ColumnSpec::new("max_rate", "k/b", "highest shear rate in the window"),
        ColumnData::F64(w.iter().map(|x| x.max_rate).collect()),
    )
    .push(
        ColumnSpec::new("points", "1", "flow points in the window"),
        ColumnData::U64(w.iter().map(|x| x.points as u64).collect()),
    )
    .push(
        ColumnSpec::new("fitted", "", "true when the window could be fitted"),
        ColumnData::Bool(w.iter().map(|x| x.fit.is_ok()).collect()),
    )
    .push(
        ColumnSpec::new(
            "failure",
            "",
            "why the window could not be fitted (empty if it was)",
        ),
        ColumnData::Utf8(
            w.iter()
                .map(|x| x.fit.as_ref().err().cloned().unwrap_or_default())
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new("phi_j", "1", "fitted φ_J"),
        val(|f| f.0.phi_j),
    )
    .push(
        ColumnSpec::new("delta", "1", "fitted Δ"),
        val(|f| f.0.delta),
    )
    .push(ColumnSpec::new("q", "1", "fitted q"), val(|f| f.0.q))
    .push(
        ColumnSpec::new("quality", "1", "collapse quality S at the fit"),
        val(|f| f.1),
    )
    .push(
        ColumnSpec::new(
            "chi2_dof",
            "1",
            "chi^2/dof of the collapse at the fit (1: collapsed within the error bars; \
             null when undefined)",
        ),
        ColumnData::OptF64(
            w.iter()
                .map(|x| x.fit.as_ref().ok().map(|f| f.2).filter(|v| v.is_finite()))
                .collect(),
        ),
    );
    t.meta("schema", "durian.collapse_fits/1")
        .meta(
            "description",
            "the collapse fit repeated over rate windows: sys = half the range of the default \
             and systematic rows",
        )
        .meta("phi_j_stat", fr.stat.phi_j.to_string())
        .meta("phi_j_sys", fr.sys.phi_j.to_string())
        .meta("delta_stat", fr.stat.delta.to_string())
        .meta("delta_sys", fr.sys.delta.to_string())
        .meta("q_stat", fr.stat.q.to_string())
        .meta("q_sys", fr.sys.q.to_string());
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::tests::synthetic;

    #[test]
    fn rescaled_table_has_both_branches_and_master_curve() {
        let truth = CollapseParams::THESIS;
        let pts = synthetic(&truth, 0.0, 3);
        let labels = vec![(1000u64, "durian".to_string()); pts.len()];
        let t = collapse_table(&pts, &labels, &truth, "sxy_e", None);
        let b = t.utf8("branch").unwrap();
        assert!(b.iter().any(|s| s == "above") && b.iter().any(|s| s == "below"));
        let (y, ym) = (t.f64("y").unwrap(), t.f64("y_master").unwrap());
        let worst = y
            .iter()
            .zip(ym)
            .map(|(a, b)| (a / b).ln().abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.05, "master curve misses by {worst}");
    }
}
