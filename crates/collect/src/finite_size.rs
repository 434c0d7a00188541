//! Finite-size extrapolation of the collapse's φ_J: one collapse fit per system size from its
//! collected tables, then φ_J(L) = φ_J(∞) + a·L^(−1/ν) by generalized least squares.
//!
//! **Inputs.** Each size is a `tables/` folder written by `collect` (or its
//! `flow_points.parquet`). Points are read from `flow_points.parquet`; when
//! `flow_curves.parquet` lies beside it, each point's seeds come from there, so the fit's
//! statistical error resamples realizations as `collect --fit` does, and otherwise each point is
//! drawn from its seed-merged error alone (said in the report). L is the swept `box_size`, else
//! the sweep's base scene's, else √(N·⟨πr²⟩/φ) for the default bidisperse mixture.
//!
//! **The L fit.** Each size's φ_J carries `stat` (independent between sizes) and `sys` (the
//! rate-window spread, the same corrections to scaling at every size, so taken as fully
//! correlated): the covariance is `C = diag(stat²) + sys·sysᵀ`. For each 1/ν of a scan the
//! linear model in (φ_J(∞), a) is solved by GLS with nalgebra; the errors come from
//! `(XᵀC⁻¹X)⁻¹`, χ² = rᵀC⁻¹r on `sizes − 2` degrees of freedom (undefined for two sizes: the
//! line is then exact and tests nothing about the form). With four sizes or more 1/ν is
//! fitted too (least χ² on a fine grid).

use crate::collapse::WindowRole;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};

use crate::collapse::{self, CollapsePoint, FitOptions, FitResult, Realization};
use crate::collect::DEFAULT_MAX_RATE;
use crate::table::{read_table, ColumnData, ColumnSpec, Table};
use crate::CollectError;

/// The 1/ν values of the scan: the static-jamming shift exponent 2Ω ≈ 1.1 (O'Hern et al.
/// 2003, N ∝ L²) lies inside.
pub const INV_NU_SCAN: [f64; 7] = [0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4];

/// One system size's collapse fit.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeFit {
    /// The tables the points came from.
    pub source: PathBuf,
    /// Box width in r_s.
    pub l: f64,
    /// Smallest and largest N of the points.
    pub n_range: (u64, u64),
    /// True when realizations (seeds) were resampled, false when only merged errors were.
    pub realizations: bool,
    /// The fit with its stat and sys errors.
    pub fit: FitResult,
    /// The points fitted, and each one's N.
    pub points: Vec<CollapsePoint>,
    /// N of each point.
    pub n: Vec<u64>,
}

impl SizeFit {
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

/// φ_J(∞) for one 1/ν.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrapolation {
    /// The shift exponent used (or fitted).
    pub inv_nu: f64,
    /// True for the fitted 1/ν row.
    pub fitted: bool,
    /// φ_J(∞) and its error.
    pub phi_inf: (f64, f64),
    /// Amplitude a of L^(−1/ν) and its error.
    pub amplitude: (f64, f64),
    /// χ² and its degrees of freedom (0 for two sizes: χ² undefined).
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// `None` for the GLS with correlated window systematics; for the per-window extrapolation
    /// ([`per_window`]) half the range of φ_J(∞) over the rate windows, the fit repeated in
    /// each window common to every size (then `phi_inf` is the default window's, its error
    /// statistical only).
    pub window_sys: Option<f64>,
}

/// What [`finite_size`] computed.
#[derive(Debug, Clone, PartialEq)]
pub struct FiniteSizeReport {
    /// One fit per size, by increasing L.
    pub sizes: Vec<SizeFit>,
    /// The scan over [`INV_NU_SCAN`], then the fitted 1/ν when four sizes or more were given.
    pub extrapolations: Vec<Extrapolation>,
    /// The same scan, extrapolated window by window ([`per_window`]).
    pub window_extrapolations: Vec<Extrapolation>,
}

/// Options of [`finite_size`].
#[derive(Debug, Clone, PartialEq)]
pub struct FiniteSizeOptions {
    /// Flow-point quantity collapsed (its absolute value).
    pub quantity: String,
    /// Points with γ̇ below this enter (exclusive).
    pub max_rate: f64,
    /// Points with γ̇ at or above this enter (inclusive; 0 keeps every slow rate), so every
    /// size can be fitted over one common window when their slowest rates differ.
    pub min_rate: f64,
    /// Resamples of each size's statistical error.
    pub bootstrap: usize,
    /// Seed of the resampling.
    pub seed: u64,
}

impl Default for FiniteSizeOptions {
    fn default() -> Self {
        Self {
            quantity: "sxy_e".into(),
            max_rate: DEFAULT_MAX_RATE,
            min_rate: 0.0,
            bootstrap: 100,
            seed: crate::collect::DEFAULT_BOOTSTRAP_SEED,
        }
    }
}

/// Fits every size's collapse and extrapolates φ_J to L → ∞.
pub fn finite_size(
    inputs: &[PathBuf],
    opts: &FiniteSizeOptions,
) -> Result<FiniteSizeReport, CollectError> {
    if inputs.len() < 2 {
        return Err(CollectError::Invalid {
            name: "finite size",
            reason: format!(
                "needs the tables of two sizes or more; got {}",
                inputs.len()
            ),
        });
    }
    let mut sizes = Vec::new();
    for input in inputs {
        let (pts, reals, l, n_range, ns) = read_size(input, opts)?;
        let fit = collapse::fit(
            &pts,
            &reals,
            &FitOptions {
                bootstrap: opts.bootstrap,
                seed: opts.seed,
                windows: true,
                min_rate_scan: true,
            },
        )
        .map_err(|e| CollectError::Invalid {
            name: "finite size",
            reason: format!("{}: {e}", input.display()),
        })?;
        sizes.push(SizeFit {
            source: input.clone(),
            l,
            n_range,
            realizations: !reals.is_empty(),
            fit,
            points: pts,
            n: ns,
        });
    }
    sizes.sort_by(|a, b| a.l.total_cmp(&b.l));
    let data: Vec<(f64, f64, f64, f64)> = sizes
        .iter()
        .map(|s| (s.l, s.fit.params.phi_j, s.fit.stat.phi_j, s.fit.sys.phi_j))
        .collect();
    let mut extrapolations: Vec<Extrapolation> = INV_NU_SCAN
        .iter()
        .filter_map(|&k| extrapolate(&data, k, false))
        .collect();
    if data.len() >= 4 {
        let best = (50..=250)
            .map(|i| i as f64 * 0.01)
            .filter_map(|k| extrapolate(&data, k, true))
            .min_by(|a, b| a.chi2.total_cmp(&b.chi2));
        extrapolations.extend(best);
    }
    let window_extrapolations = INV_NU_SCAN
        .iter()
        .filter_map(|&k| per_window(&sizes, k))
        .collect();
    Ok(FiniteSizeReport {
        sizes,
        extrapolations,
        window_extrapolations,
    })
}

/// φ_J(L) extrapolated in each rate window separately: the default window's φ_J(L) by weighted
/// least squares with the statistical errors only, then the same line through every
/// systematic window that all sizes could fit; the systematic error is half the range of those
/// φ_J(∞). Unlike the GLS with a fully correlated window systematic, which may put φ_J(∞)
/// outside the range of every size (as strongly correlated errors do in GLS), each line here
/// is fitted to the values one window gives.
pub fn per_window(sizes: &[SizeFit], inv_nu: f64) -> Option<Extrapolation> {
    let window = |s: &SizeFit, name: &str| -> Option<f64> {
        s.fit
            .windows
            .iter()
            .find(|w| w.name == name && w.role == WindowRole::Systematic)
            .and_then(|w| w.fit.as_ref().ok())
            .map(|f| f.0.phi_j)
    };
    let stat_only = |phi: &dyn Fn(&SizeFit) -> Option<f64>| -> Option<Extrapolation> {
        let data: Option<Vec<_>> = sizes
            .iter()
            .map(|s| phi(s).map(|p| (s.l, p, s.fit.stat.phi_j, 0.0)))
            .collect();
        extrapolate(&data?, inv_nu, false)
    };
    let mut e = stat_only(&|s| Some(s.fit.params.phi_j))?;
    let names: Vec<&str> = sizes
        .first()?
        .fit
        .windows
        .iter()
        .filter(|w| w.role == WindowRole::Systematic)
        .map(|w| w.name.as_str())
        .collect();
    let (mut lo, mut hi) = (e.phi_inf.0, e.phi_inf.0);
    for name in names {
        if let Some(x) = stat_only(&|s| window(s, name)) {
            lo = lo.min(x.phi_inf.0);
            hi = hi.max(x.phi_inf.0);
        }
    }
    e.window_sys = Some(0.5 * (hi - lo));
    Some(e)
}

/// GLS of φ_J(L) = φ_inf + a·L^(−inv_nu) with `C = diag(stat²) + sys·sysᵀ`; `None` when the
/// covariance or the normal matrix is singular.
pub fn extrapolate(
    data: &[(f64, f64, f64, f64)],
    inv_nu: f64,
    fitted: bool,
) -> Option<Extrapolation> {
    let m = data.len();
    let x = DMatrix::from_fn(
        m,
        2,
        |i, j| {
            if j == 0 {
                1.0
            } else {
                data[i].0.powf(-inv_nu)
            }
        },
    );
    let y = DVector::from_fn(m, |i, _| data[i].1);
    let c = DMatrix::from_fn(m, m, |i, j| {
        let stat = if i == j { data[i].2.powi(2) } else { 0.0 };
        stat + data[i].3 * data[j].3
    });
    let c_inv = c.try_inverse()?;
    let normal = x.transpose() * &c_inv * &x;
    let cov = normal.try_inverse()?;
    let beta = &cov * x.transpose() * &c_inv * &y;
    let r = &y - &x * &beta;
    let chi2 = (r.transpose() * &c_inv * &r)[(0, 0)];
    let ok = beta.iter().chain(cov.iter()).all(|v| v.is_finite()) && cov[(0, 0)] >= 0.0;
    ok.then(|| Extrapolation {
        inv_nu,
        fitted,
        phi_inf: (beta[0], cov[(0, 0)].sqrt()),
        amplitude: (beta[1], cov[(1, 1)].max(0.0).sqrt()),
        chi2: chi2.max(0.0),
        dof: m.saturating_sub(2),
        window_sys: None,
    })
}

type SizePoints = (
    Vec<CollapsePoint>,
    Vec<Vec<Realization>>,
    f64,
    (u64, u64),
    Vec<u64>,
);

/// Reads one size's points (full-model rows with γ̇ < `max_rate` and a nonzero quantity), its
/// realizations when `flow_curves.parquet` is beside, and its L.
fn read_size(input: &Path, opts: &FiniteSizeOptions) -> Result<SizePoints, CollectError> {
    let dir = if input.is_dir() {
        input.to_path_buf()
    } else {
        input.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let fp_path = if input.is_dir() {
        dir.join("flow_points.parquet")
    } else {
        input.to_path_buf()
    };
    let fp = read_table(&fp_path)?;
    let q = opts.quantity.as_str();
    let col = |t: &Table, name: &str, path: &Path| -> Result<Vec<f64>, CollectError> {
        t.f64(name)
            .map(<[f64]>::to_vec)
            .ok_or_else(|| CollectError::Invalid {
                name: "finite size",
                reason: format!("{}: no column `{name}`", path.display()),
            })
    };
    let (phi, rate) = (
        col(&fp, "phi", &fp_path)?,
        col(&fp, "shear_rate", &fp_path)?,
    );
    let (sigma, err) = (
        col(&fp, q, &fp_path)?,
        col(&fp, &format!("{q}_err"), &fp_path)?,
    );
    let n = fp.u64("n").map(<[u64]>::to_vec).unwrap_or_default();
    let diss = fp.utf8("dissipation").map(<[String]>::to_vec);
    let curves_path = dir.join("flow_curves.parquet");
    let curves = if curves_path.is_file() {
        Some(read_table(&curves_path)?)
    } else {
        None
    };
    let mut pts = Vec::new();
    let mut reals = Vec::new();
    let mut ns = Vec::new();
    for i in 0..phi.len() {
        let model_ok = diss.as_ref().is_none_or(|d| d[i] == "durian");
        if !model_ok || sigma[i] == 0.0 || rate[i] >= opts.max_rate || rate[i] < opts.min_rate {
            continue;
        }
        pts.push(CollapsePoint {
            phi: phi[i],
            shear_rate: rate[i],
            sigma: sigma[i].abs(),
            sigma_err: err[i],
        });
        ns.push(n.get(i).copied().unwrap_or(0));
        if let Some(fc) = &curves {
            reals.push(realizations_of(fc, phi[i], rate[i], n.get(i).copied(), q));
        }
    }
    if reals.iter().any(Vec::is_empty) {
        reals.clear();
    }
    let l = box_size(&fp, &pts, &ns);
    let n_range = (
        ns.iter().copied().min().unwrap_or(0),
        ns.iter().copied().max().unwrap_or(0),
    );
    Ok((pts, reals, l, n_range, ns))
}

/// The per-job rows of `flow_curves` at one point, as realizations.
fn realizations_of(fc: &Table, phi: f64, rate: f64, n: Option<u64>, q: &str) -> Vec<Realization> {
    let (Some(p), Some(r), Some(s), Some(e), Some(seed)) = (
        fc.f64("phi"),
        fc.f64("shear_rate"),
        fc.f64(q),
        fc.f64(&format!("{q}_err")),
        fc.u64("seed"),
    ) else {
        return Vec::new();
    };
    let ns = fc.u64("n");
    let diss = fc.utf8("dissipation");
    (0..p.len())
        .filter(|&i| p[i] == phi && r[i] == rate)
        .filter(|&i| n.is_none_or(|n| ns.is_none_or(|ns| ns[i] == n)))
        .filter(|&i| diss.is_none_or(|d| d[i] == "durian"))
        .map(|i| Realization {
            seed: seed[i],
            sigma: s[i].abs(),
            sigma_err: e[i],
        })
        .collect()
}

/// L: the swept `box_size` column, else the sweep's base scene's, else from N and φ for the
/// default mixture (radii 1 and 1.4, 50:50, square box).
fn box_size(fp: &Table, pts: &[CollapsePoint], ns: &[u64]) -> f64 {
    if let Some(b) = fp.f64("box_size") {
        if let Some(&l) = b.first() {
            return l;
        }
    }
    let base = fp
        .metadata
        .get("sweep.base_scene")
        .and_then(|s| serde_json::from_str::<serde_json::Value>(s).ok())
        .and_then(|v| v.get("box_size").and_then(serde_json::Value::as_f64));
    if let Some(l) = base {
        return l;
    }
    let mut ls: Vec<f64> = pts
        .iter()
        .zip(ns)
        .map(|(p, &n)| (n as f64 * std::f64::consts::PI * 1.48 / p.phi).sqrt())
        .collect();
    ls.sort_by(f64::total_cmp);
    ls.get(ls.len() / 2).copied().unwrap_or(0.0)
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
    let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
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
             (f64::MAX when undefined: two sizes leave no degree of freedom)",
        ),
        ColumnData::F64(
            s.iter()
                .map(|x| finite(x.fit.chi2_dof))
                .chain(e.iter().map(|x| {
                    if x.dof == 0 {
                        f64::MAX
                    } else {
                        x.chi2 / x.dof as f64
                    }
                }))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gls_recovers_a_known_line_and_its_chi2() {
        // φ_J(L) = 0.842 + 0.3 L^(-1.1) exactly at four sizes, equal stat errors, no sys.
        let data: Vec<(f64, f64, f64, f64)> = [30.0, 40.0, 55.0, 75.0]
            .iter()
            .map(|&l: &f64| (l, 0.842 + 0.3 * l.powf(-1.1), 1e-3, 0.0))
            .collect();
        let e = extrapolate(&data, 1.1, false).unwrap();
        assert!((e.phi_inf.0 - 0.842).abs() < 1e-12, "{e:?}");
        assert!((e.amplitude.0 - 0.3).abs() < 1e-9, "{e:?}");
        assert!(e.chi2 < 1e-12 && e.dof == 2);
        // The wrong exponent leaves a residual: χ² grows.
        let wrong = extrapolate(&data, 0.6, false).unwrap();
        assert!(wrong.chi2 > 1e-3, "{wrong:?}");
        // A fully correlated systematic shifts every size alike: it enters φ_J(∞)'s error
        // (in quadrature) but not a's.
        let with_sys: Vec<_> = data.iter().map(|d| (d.0, d.1, d.2, 2e-3)).collect();
        let s = extrapolate(&with_sys, 1.1, false).unwrap();
        assert!((s.amplitude.1 - e.amplitude.1).abs() < 1e-9 * e.amplitude.1.max(1e-30));
        assert!((s.phi_inf.1.powi(2) - e.phi_inf.1.powi(2) - 4e-6).abs() < 1e-9);
    }
}
