//! What a finite-size study prints and writes: the text report, `finite_size.parquet`, and each
//! size's collapse tables.

use super::*;
use crate::table::{ColumnData, ColumnSpec, Table};

impl SizeFit {
    /// The folder its tables go in under the output folder: the name of its `tables/` folder
    /// (of the folder holding its `flow_points.parquet`, when that file was given).
    pub fn folder_name(&self) -> PathBuf {
        let dir = if self.source.is_dir() {
            self.source.clone()
        } else {
            self.source.parent().map(PathBuf::from).unwrap_or_default()
        };
        dir.file_name()
            .map(PathBuf::from)
            .unwrap_or_else(|| "size".into())
    }

    /// This size's `collapse.parquet` and `collapse_fits.parquet`, as `collect --fit` writes
    /// them, with `source` recorded.
    pub fn tables(&self, quantity: &str) -> (Table, Table) {
        let labels: Vec<(u64, String)> = self.n.iter().map(|&n| (n, "durian".into())).collect();
        let mut c = collapse::collapse_table(
            &self.points,
            &labels,
            &self.fit.params,
            quantity,
            Some(&self.fit),
        );
        let mut f = collapse::fits_table(&self.fit);
        let w = &self.fit.windows[0];
        for t in [&mut c, &mut f] {
            t.meta("source", self.source.display().to_string())
                .meta("params_source", "fit")
                .meta("min_rate", w.min_rate.to_string())
                .meta("max_rate", w.max_rate.to_string())
                .meta(
                    "producer",
                    concat!("durian finite-size ", env!("CARGO_PKG_VERSION")),
                )
                .meta("realizations", self.realizations.to_string());
        }
        (c, f)
    }
}

/// The report as text: each size's φ_J, Δ, q as `value ± stat ± sys` with S and χ²/dof, then
/// φ_J(∞) for each 1/ν.
pub fn report_text(r: &FiniteSizeReport) -> String {
    use crate::summary::pm;
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "collapse per size (value ± stat ± sys):");
    for z in &r.sizes {
        let f = &z.fit;
        let w = &f.windows[0];
        let _ = writeln!(
            s,
            "  L = {:>6.1} (N {}–{}): phi_J = {} ± {:.4}, Delta = {} ± {:.3}, q = {} ± {:.3}; \
             S = {:.4}, chi2/dof = {:.2}; {} points, {:.2e} <= rate <= {:.2e}{}",
            z.l,
            z.n_range.0,
            z.n_range.1,
            pm(f.params.phi_j, f.stat.phi_j),
            f.sys.phi_j,
            pm(f.params.delta, f.stat.delta),
            f.sys.delta,
            pm(f.params.q, f.stat.q),
            f.sys.q,
            f.quality,
            f.chi2_dof,
            f.points,
            w.min_rate,
            w.max_rate,
            if z.realizations {
                ""
            } else {
                " (no flow_curves: stat from merged errors only)"
            },
        );
        for w in &f.windows[1..] {
            match &w.fit {
                Ok((p, q, c)) => {
                    let _ = writeln!(
                        s,
                        "      {:<26} {:.2e}..{:.2e} ({:>2} points): phi_J = {:.4}, \
                         Delta = {:.3}, q = {:.3}, S = {:.4}, chi2/dof = {:.2}",
                        w.name, w.min_rate, w.max_rate, w.points, p.phi_j, p.delta, p.q, q, c
                    );
                }
                Err(e) => {
                    let _ = writeln!(s, "      {:<26} not fitted: {e}", w.name);
                }
            }
        }
    }
    let _ = writeln!(
        s,
        "phi_J(L) = phi_J(inf) + a L^(-1/nu), GLS, sys correlated between sizes:"
    );
    for e in &r.extrapolations {
        let chi = if e.dof == 0 {
            "chi2/dof undefined (two sizes: the line is exact)".to_string()
        } else {
            format!("chi2/dof = {:.2} ({} dof)", e.chi2 / e.dof as f64, e.dof)
        };
        let _ = writeln!(
            s,
            "  1/nu = {:.2}{}: phi_J(inf) = {}, a = {}; {chi}",
            e.inv_nu,
            if e.fitted { " (fitted)" } else { "" },
            pm(e.phi_inf.0, e.phi_inf.1),
            pm(e.amplitude.0, e.amplitude.1),
        );
    }
    if !r.window_extrapolations.is_empty() {
        let _ = writeln!(
            s,
            "phi_J(L) = phi_J(inf) + a L^(-1/nu) per rate window (stat-only weights; sys = half \
             the range of phi_J(inf) over the windows every size could fit):"
        );
    }
    for e in &r.window_extrapolations {
        let chi = if e.dof == 0 {
            "chi2/dof undefined (two sizes: the line is exact)".to_string()
        } else {
            format!(
                "chi2/dof = {:.2} ({} dof, stat only)",
                e.chi2 / e.dof as f64,
                e.dof
            )
        };
        let _ = writeln!(
            s,
            "  1/nu = {:.2}: phi_J(inf) = {} ± {:.4}, a = {}; {chi}",
            e.inv_nu,
            pm(e.phi_inf.0, e.phi_inf.1),
            e.window_sys.unwrap_or(0.0),
            pm(e.amplitude.0, e.amplitude.1),
        );
    }
    s
}

/// `finite_size.parquet`: one row per size (its fit ± stat ± sys), then one row per 1/ν of the
/// extrapolation (size columns 0 there; `kind` tells the two apart).
pub fn finite_size_table(r: &FiniteSizeReport) -> Table {
    let s = &r.sizes;
    let all: Vec<Extrapolation> = r
        .extrapolations
        .iter()
        .chain(&r.window_extrapolations)
        .copied()
        .collect();
    let e = &all;
    let rows = s.len() + e.len();
    let size_col = |g: &dyn Fn(&SizeFit) -> f64| {
        ColumnData::F64(
            s.iter()
                .map(g)
                .chain(std::iter::repeat_n(0.0, e.len()))
                .collect(),
        )
    };
    let ext_col = |g: &dyn Fn(&Extrapolation) -> f64| {
        ColumnData::F64(
            std::iter::repeat_n(0.0, s.len())
                .chain(e.iter().map(g))
                .collect(),
        )
    };
    let mut kind: Vec<String> = vec!["size".into(); s.len()];
    kind.extend(e.iter().map(|x| {
        if x.window_sys.is_some() {
            "window_scan".to_string()
        } else if x.fitted {
            "fitted_inv_nu".to_string()
        } else {
            "inv_nu_scan".to_string()
        }
    }));
    let mut t = Table::new();
    t.push(
        ColumnSpec::new(
            "kind",
            "",
            "size (one collapse fit), inv_nu_scan / fitted_inv_nu (GLS, correlated window \
             systematics) or window_scan (the line per rate window, phi_inf_sys its spread)",
        ),
        ColumnData::Utf8(kind),
    )
    .push(
        ColumnSpec::new("source", "", "tables the size's points came from"),
        ColumnData::Utf8(
            s.iter()
                .map(|x| x.source.display().to_string())
                .chain(std::iter::repeat_n(String::new(), e.len()))
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new("l", "r_s", "box width L"),
        size_col(&|x| x.l),
    )
    .push(
        ColumnSpec::new("n_min", "1", "fewest bubbles of the size's points"),
        ColumnData::U64(
            s.iter()
                .map(|x| x.n_range.0)
                .chain(std::iter::repeat_n(0, e.len()))
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new("n_max", "1", "most bubbles of the size's points"),
        ColumnData::U64(
            s.iter()
                .map(|x| x.n_range.1)
                .chain(std::iter::repeat_n(0, e.len()))
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new(
            "realizations",
            "",
            "true when seeds were resampled (flow_curves beside), false: merged errors only",
        ),
        ColumnData::Bool(
            s.iter()
                .map(|x| x.realizations)
                .chain(std::iter::repeat_n(false, e.len()))
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new("phi_j", "1", "fitted φ_J of the size"),
        size_col(&|x| x.fit.params.phi_j),
    )
    .push(
        ColumnSpec::new("phi_j_stat", "1", "statistical error of phi_j"),
        size_col(&|x| x.fit.stat.phi_j),
    )
    .push(
        ColumnSpec::new("phi_j_sys", "1", "rate-window systematic error of phi_j"),
        size_col(&|x| x.fit.sys.phi_j),
    )
    .push(
        ColumnSpec::new("delta", "1", "fitted Δ"),
        size_col(&|x| x.fit.params.delta),
    )
    .push(
        ColumnSpec::new("delta_stat", "1", "statistical error of delta"),
        size_col(&|x| x.fit.stat.delta),
    )
    .push(
        ColumnSpec::new("delta_sys", "1", "systematic error of delta"),
        size_col(&|x| x.fit.sys.delta),
    )
    .push(
        ColumnSpec::new("q", "1", "fitted q"),
        size_col(&|x| x.fit.params.q),
    )
    .push(
        ColumnSpec::new("q_stat", "1", "statistical error of q"),
        size_col(&|x| x.fit.stat.q),
    )
    .push(
        ColumnSpec::new("q_sys", "1", "systematic error of q"),
        size_col(&|x| x.fit.sys.q),
    )
    .push(
        ColumnSpec::new("quality", "1", "collapse quality S of the size"),
        size_col(&|x| x.fit.quality),
    )
    .push(
        ColumnSpec::new(
            "chi2_dof",
            "1",
            "size rows: χ²/dof of the collapse; extrapolation rows: χ²/dof of φ_J(L) \
             (null when undefined: two sizes leave no degree of freedom)",
        ),
        ColumnData::OptF64(
            s.iter()
                .map(|x| Some(x.fit.chi2_dof).filter(|v| v.is_finite()))
                .chain(e.iter().map(|x| (x.dof > 0).then(|| x.chi2 / x.dof as f64)))
                .collect(),
        ),
    )
    .push(
        ColumnSpec::new("inv_nu", "1", "shift exponent 1/ν"),
        ext_col(&|x| x.inv_nu),
    )
    .push(
        ColumnSpec::new("phi_inf", "1", "extrapolated φ_J(∞)"),
        ext_col(&|x| x.phi_inf.0),
    )
    .push(
        ColumnSpec::new(
            "phi_inf_err",
            "1",
            "error of phi_inf (GLS rows: stat and sys; window_scan rows: stat only)",
        ),
        ext_col(&|x| x.phi_inf.1),
    )
    .push(
        ColumnSpec::new(
            "phi_inf_sys",
            "1",
            "window_scan rows: half the range of phi_inf over the rate windows (0 elsewhere)",
        ),
        ext_col(&|x| x.window_sys.unwrap_or(0.0)),
    )
    .push(
        ColumnSpec::new("amplitude", "1", "a of φ_J(L) = φ_J(∞) + a L^(−1/ν)"),
        ext_col(&|x| x.amplitude.0),
    )
    .push(
        ColumnSpec::new("amplitude_err", "1", "GLS error of amplitude"),
        ext_col(&|x| x.amplitude.1),
    );
    debug_assert!(t.columns.iter().all(|c| c.data.len() == rows));
    t.meta("schema", "durian.finite_size/1").meta(
        "description",
        "collapse fit per system size and phi_J(L) = phi_inf + a L^(-1/nu) by GLS with \
         C = diag(stat^2) + sys sys^T (window systematics fully correlated between sizes), \
         and window by window (window_scan rows)",
    );
    t
}
