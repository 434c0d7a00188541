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

//!
//! This file owns the study and the L fit; `read` reads each size's tables, `report` writes the
//! text and the tables of the result.

mod read;
mod report;
pub use report::{finite_size_table, report_text};

use std::path::PathBuf;

use nalgebra::{DMatrix, DVector};

use crate::collapse::{self, CollapsePoint, FitOptions, FitResult, WindowRole};
use crate::collect::DEFAULT_MAX_RATE;
use crate::CollectError;
use read::read_size;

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

impl FiniteSizeOptions {
    /// Checks what a person gives before anything is read; an error names the option as
    /// `durian finite-size`'s flag, or the input `tables` folder that does not exist.
    pub fn check_inputs(&self, tables: &[PathBuf]) -> Result<(), String> {
        if self.max_rate.is_nan() || self.max_rate <= 0.0 {
            return Err(format!(
                "--max-rate {}: must be a shear rate > 0 (or inf)",
                self.max_rate
            ));
        }
        let min = self.min_rate;
        if !(min.is_finite() && min >= 0.0 && min < self.max_rate) {
            return Err(format!(
                "--min-rate {min}: must be a shear rate in [0, --max-rate {})",
                self.max_rate
            ));
        }
        match tables.iter().find(|t| !t.exists()) {
            Some(t) => Err(format!(
                "{}: no such tables folder or file (give a sweep's results/<name>/tables)",
                t.display()
            )),
            None => Ok(()),
        }
    }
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
