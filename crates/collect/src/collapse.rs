//! Olsson–Teitel scaling collapse of flow curves near jamming, and a fit of its parameters.
//!
//! With Δφ = φ − φ_J, the collapse plots `y = σ/|Δφ|^Δ` against `x = γ̇/|Δφ|^(Δ/q)`; points
//! above and below φ_J form two branches, `σ = |Δφ|^Δ f±(γ̇/|Δφ|^(Δ/q))`, and at φ_J itself
//! `σ ∝ γ̇^q`, so `q` is the shear-thinning slope of the flow curve at jamming.
//!
//! **Quality measure** (the pairwise form of Bhattacharjee & Seno, J. Phys. A 34, 6375 (2001)).
//! In log–log coordinates, each point of a curve (one φ) is compared with every *other* curve
//! of the same branch whose `ln x` range covers it, by linear interpolation of that curve; `S`
//! is the root-mean-square of these differences in `ln y`, i.e. the typical relative distance
//! between curves (0.05 ≈ 5 %). No shape is assumed for the master curve. Parameters for which
//! fewer than [`MIN_OVERLAP`] of the points overlap another curve (or fewer than
//! [`MIN_PAIRS`] comparisons exist) get `S = ∞`, since pulling
//! curves apart must not count as collapsing them. The fit minimizes `S` over (φ_J, Δ, q) with
//! φ_J restricted so that each branch holds at least two densities: a grid, then Nelder–Mead.
//!
//! The `y_master` column of the table is a separate visual guide: a least-squares polynomial of
//! degree ≤ [`MASTER_DEGREE`] in `ln x` per branch. It plays no part in the fit.
//!
//! **Uncertainty** (`fit`): `value ± stat ± sys`, stat by resampling each flow curve's seeds
//! and redrawing each seed from its own error bar, sys from refitting over rate windows; see
//! the `fit` module's docs and `tests/coverage.rs` for how often the interval holds the truth.
//! Beside `S`, [`chi2_dof`] says whether the curves coincide within their error bars.
//! Δ and q are confined to [`DELTA_RANGE`] and [`Q_RANGE`].
//!
//! This file owns the rescaling and the quality measure; `fit` the fit, `tables` the rows of
//! `collapse.parquet` and `collapse_fits.parquet`.

mod fit;
mod tables;
pub use fit::*;
pub use tables::*;

use std::collections::BTreeMap;

use crate::rng::SplitMix64;
use crate::CollectError;

/// Highest polynomial degree of a branch's plotted master curve in `ln x`; 4 follows a
/// crossover between two power laws over ~6 decades to ~1 % without chasing noise.
pub const MASTER_DEGREE: usize = 4;

/// Fraction of points that must overlap another curve of their branch for `S` to be finite.
/// Not higher: the curve nearest φ_J is pushed far out in `x` by its tiny |Δφ| and rarely
/// overlaps anything, as the physics says it should (it is the critical curve σ ∝ γ̇^q).
pub const MIN_OVERLAP: f64 = 0.3;
/// Range of Δ the fit may explore; wide enough for every published jamming value (~1–2).
pub const DELTA_RANGE: std::ops::RangeInclusive<f64> = 0.05..=5.0;
/// Range of q the fit may explore. Without a bound a resample with little overlap can run off
/// to q → ∞, where x = γ̇ is not rescaled at all.
pub const Q_RANGE: std::ops::RangeInclusive<f64> = 0.05..=3.0;

/// Fewest (point, other curve) comparisons for `S` (and χ²/dof, which needs more than the 3
/// fitted parameters) to be finite.
pub const MIN_PAIRS: f64 = 4.0;

/// One flow-curve point to be collapsed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollapsePoint {
    /// Packing fraction.
    pub phi: f64,
    /// Shear rate.
    pub shear_rate: f64,
    /// Stress (must be > 0; callers pass |σ|).
    pub sigma: f64,
    /// Standard error of `sigma`.
    pub sigma_err: f64,
}

/// Parameters of the collapse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollapseParams {
    /// Jamming packing fraction φ_J.
    pub phi_j: f64,
    /// Stress exponent Δ.
    pub delta: f64,
    /// Shear-thinning exponent q (σ ∝ γ̇^q at φ_J).
    pub q: f64,
}

impl CollapseParams {
    /// φ_J = 0.8423 (thesis §3.3.2), Δ = 1.2 and q = 0.5 (thesis Fig. 2.4 slope): a starting
    /// point and the default rescaling when no exponents are given.
    pub const THESIS: Self = Self {
        phi_j: 0.8423,
        delta: 1.2,
        q: 0.5,
    };

    /// Checks that the exponents are positive and finite.
    pub fn validate(&self) -> Result<(), CollectError> {
        for (name, v) in [("phi_j", self.phi_j), ("delta", self.delta), ("q", self.q)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CollectError::Invalid {
                    name: match name {
                        "phi_j" => "phi_j",
                        "delta" => "delta",
                        _ => "q",
                    },
                    reason: format!("{v} must be a positive finite number"),
                });
            }
        }
        Ok(())
    }
}

/// Which side of φ_J a point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// φ > φ_J (yield-stress branch).
    Above,
    /// φ < φ_J (Newtonian branch).
    Below,
}

impl Branch {
    /// `"above"` or `"below"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Above => "above",
            Self::Below => "below",
        }
    }
}

/// A rescaled point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rescaled {
    /// Branch.
    pub branch: Branch,
    /// φ − φ_J.
    pub dphi: f64,
    /// γ̇/|Δφ|^(Δ/q).
    pub x: f64,
    /// σ/|Δφ|^Δ.
    pub y: f64,
    /// Error of `y`.
    pub y_err: f64,
    /// Master-curve value at `x` on this branch (equal to `y` when the branch has < 3 points).
    pub y_master: f64,
}

/// Rescales `pts`; a point exactly at φ_J has no branch and is returned as `None`.
pub fn rescale(pts: &[CollapsePoint], p: &CollapseParams) -> Vec<Option<Rescaled>> {
    let mut out: Vec<Option<Rescaled>> = pts
        .iter()
        .map(|pt| {
            let dphi = pt.phi - p.phi_j;
            if dphi == 0.0 {
                return None;
            }
            let a = dphi.abs();
            let sy = a.powf(p.delta);
            let y = pt.sigma / sy;
            Some(Rescaled {
                branch: if dphi > 0.0 {
                    Branch::Above
                } else {
                    Branch::Below
                },
                dphi,
                x: pt.shear_rate / a.powf(p.delta / p.q),
                y,
                y_err: pt.sigma_err / sy,
                y_master: y,
            })
        })
        .collect();
    for branch in [Branch::Above, Branch::Below] {
        let idx: Vec<usize> = (0..out.len())
            .filter(|&i| out[i].is_some_and(|r| r.branch == branch))
            .collect();
        let u: Vec<f64> = idx.iter().map(|&i| out[i].unwrap().x.ln()).collect();
        let v: Vec<f64> = idx.iter().map(|&i| out[i].unwrap().y.ln()).collect();
        let var: Vec<f64> = idx
            .iter()
            .map(|&i| (pts[i].sigma_err / pts[i].sigma).powi(2))
            .collect();
        if let Some(fit) = PolyFit::fit(&u, &v, &var) {
            for (&i, &ui) in idx.iter().zip(&u) {
                if let Some(r) = out[i].as_mut() {
                    r.y_master = fit.eval(ui).exp();
                }
            }
        }
    }
    out
}

/// Weighted least-squares polynomial in a variable mapped to [−1, 1] for conditioning.
#[derive(Debug, Clone)]
struct PolyFit {
    center: f64,
    half_width: f64,
    coef: Vec<f64>,
}

impl PolyFit {
    /// Fits `v(u)` with degree ≤ [`MASTER_DEGREE`] (and ≤ points − 2), each point weighted by
    /// `1/var` (unit weights when any variance is not positive); `None` for < 3 points.
    ///
    /// Solved by an SVD of the weighted design matrix (nalgebra), not the normal equations,
    /// so a cluster of points in `u` cannot square the condition number.
    fn fit(u: &[f64], v: &[f64], var: &[f64]) -> Option<Self> {
        let m = u.len();
        if m < 3 {
            return None;
        }
        let deg = MASTER_DEGREE.min(m - 2);
        let (lo, hi) = u
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let center = 0.5 * (lo + hi);
        let half_width = (0.5 * (hi - lo)).max(1e-12);
        let weighted = var.iter().all(|&s| s > 0.0 && s.is_finite());
        let sqrt_w = |i: usize| if weighted { var[i].sqrt().recip() } else { 1.0 };
        let k = deg + 1;
        let a = nalgebra::DMatrix::from_fn(m, k, |i, j| {
            sqrt_w(i) * ((u[i] - center) / half_width).powi(j as i32)
        });
        let b = nalgebra::DVector::from_fn(m, |i, _| sqrt_w(i) * v[i]);
        let coef = a.svd(true, true).solve(&b, 1e-12).ok()?;
        coef.iter().all(|c| c.is_finite()).then(|| Self {
            center,
            half_width,
            coef: coef.iter().copied().collect(),
        })
    }

    fn eval(&self, u: f64) -> f64 {
        let t = (u - self.center) / self.half_width;
        self.coef.iter().rev().fold(0.0, |acc, &c| acc * t + c)
    }
}

/// Collapse quality `S` (see the module docs); `+∞` when fewer than 4 points can be used or
/// the parameters are out of range.
pub fn quality(pts: &[CollapsePoint], p: &CollapseParams) -> f64 {
    quality_weighted(pts, None, p)
}

fn quality_weighted(pts: &[CollapsePoint], w: Option<&[f64]>, p: &CollapseParams) -> f64 {
    let m = pair_measures(pts, w, p);
    if !m.overlaps() {
        return f64::INFINITY;
    }
    (m.sum / m.pair_w).sqrt()
}

/// χ²/dof of the collapse: each (point, other curve) difference in `ln y` divided by its
/// variance, the point's `(σ_err/σ)²` plus the interpolated partner's
/// `(1−t)²·var_a + t²·var_b`, summed and divided by (comparisons − 3 fitted parameters).
///
/// Every term has expectation 1 when the curves coincide within their error bars, so χ²/dof ≈ 1
/// means "collapsed within the errors" and χ²/dof ≫ 1 that the deviations are real (corrections
/// to scaling). The comparisons share points, so χ² does not follow the χ² distribution:
/// read it as a scale, not a p-value. `+∞` where `S` is; NaN-free: points without an error
/// bar make it `+∞`.
pub fn chi2_dof(pts: &[CollapsePoint], p: &CollapseParams) -> f64 {
    let m = pair_measures(pts, None, p);
    // MIN_PAIRS > 3 keeps the dof positive wherever the curves overlap.
    if !m.overlaps() || !m.chi2.is_finite() {
        return f64::INFINITY;
    }
    m.chi2 / (m.pair_w - 3.0)
}

/// Sums over every (point, other curve of its branch) comparison.
struct PairMeasures {
    /// Σ w·(Δ ln y)².
    sum: f64,
    /// Σ w·(Δ ln y)²/var.
    chi2: f64,
    /// Σ w over comparisons.
    pair_w: f64,
    /// Σ w over points with at least one comparison.
    partnered: f64,
    /// Σ w over points.
    total: f64,
}

impl PairMeasures {
    /// Enough comparisons for a measure: without overlap there is nothing to compare, and
    /// shifting curves apart must not count as collapsing them.
    fn overlaps(&self) -> bool {
        self.pair_w >= MIN_PAIRS && self.partnered >= MIN_OVERLAP * self.total
    }
}

fn pair_measures(pts: &[CollapsePoint], w: Option<&[f64]>, p: &CollapseParams) -> PairMeasures {
    let mut m = PairMeasures {
        sum: 0.0,
        chi2: 0.0,
        pair_w: 0.0,
        partnered: 0.0,
        total: 0.0,
    };
    if !(p.delta > 0.0 && p.q > 0.0 && p.delta.is_finite() && p.q.is_finite()) {
        return m;
    }
    // Curves: the points of one φ, per branch, sorted by ln x.
    let mut curves: BTreeMap<(bool, u64), Vec<CurvePoint>> = BTreeMap::new();
    for (i, pt) in pts.iter().enumerate() {
        let wi = w.map_or(1.0, |w| w[i]);
        let dphi = pt.phi - p.phi_j;
        if dphi == 0.0 || wi == 0.0 {
            continue;
        }
        let a = dphi.abs().ln();
        curves
            .entry((dphi > 0.0, pt.phi.to_bits()))
            .or_default()
            .push(CurvePoint {
                u: pt.shear_rate.ln() - p.delta / p.q * a,
                v: pt.sigma.ln() - p.delta * a,
                w: wi,
                var: (pt.sigma_err / pt.sigma).powi(2),
            });
    }
    for c in curves.values_mut() {
        c.sort_by(|a, b| a.u.total_cmp(&b.u));
    }
    for (&(above_a, phi_a), ca) in &curves {
        for pa in ca {
            m.total += pa.w;
            let mut has_partner = false;
            for (&(above_b, phi_b), cb) in &curves {
                if above_b != above_a || phi_b == phi_a {
                    continue;
                }
                if let Some((vb, var_b)) = interpolate(cb, pa.u) {
                    let d2 = (pa.v - vb).powi(2);
                    m.sum += pa.w * d2;
                    m.chi2 += pa.w * d2 / (pa.var + var_b);
                    m.pair_w += pa.w;
                    has_partner = true;
                }
            }
            if has_partner {
                m.partnered += pa.w;
            }
        }
    }
    m
}

/// A point of one curve in log coordinates: `u = ln x`, `v = ln y`, its resampling weight and
/// the variance of `v`.
#[derive(Debug, Clone, Copy)]
struct CurvePoint {
    u: f64,
    v: f64,
    w: f64,
    var: f64,
}

/// Linear interpolation of `v(u)` and of its variance on a curve sorted by `u`; `None` outside
/// its range.
fn interpolate(curve: &[CurvePoint], u: f64) -> Option<(f64, f64)> {
    let first = curve.first()?;
    let last = curve.last()?;
    if curve.len() < 2 || u < first.u || u > last.u {
        return None;
    }
    let k = curve
        .partition_point(|c| c.u <= u)
        .clamp(1, curve.len() - 1);
    let (a, b) = (curve[k - 1], curve[k]);
    if b.u == a.u {
        return Some((0.5 * (a.v + b.v), 0.25 * (a.var + b.var)));
    }
    let t = (u - a.u) / (b.u - a.u);
    Some((
        a.v + (b.v - a.v) * t,
        (1.0 - t).powi(2) * a.var + t * t * b.var,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic flow curves obeying the collapse exactly, with 1 % multiplicative noise:
    /// f₋(x) = x/(1 + x^(1−q)) (Newtonian → x^q), f₊(x) = 1 + x^q (yield stress → x^q).
    pub(super) fn synthetic(truth: &CollapseParams, noise: f64, seed: u64) -> Vec<CollapsePoint> {
        let mut rng = SplitMix64::new(seed);
        let phis = [
            0.80, 0.81, 0.82, 0.83, 0.836, 0.849, 0.855, 0.86, 0.87, 0.88,
        ];
        let mut pts = Vec::new();
        for &phi in &phis {
            for k in 0..9 {
                let rate = 10f64.powf(-6.0 + 0.5 * k as f64);
                let dphi = phi - truth.phi_j;
                let a = dphi.abs();
                let x = rate / a.powf(truth.delta / truth.q);
                let f = if dphi > 0.0 {
                    1.0 + x.powf(truth.q)
                } else {
                    x / (1.0 + x.powf(1.0 - truth.q))
                };
                let sigma = a.powf(truth.delta) * f * (1.0 + noise * rng.normal());
                pts.push(CollapsePoint {
                    phi,
                    shear_rate: rate,
                    sigma,
                    sigma_err: noise * sigma,
                });
            }
        }
        pts
    }

    #[test]
    fn exact_parameters_collapse_better_than_wrong_ones() {
        let truth = CollapseParams {
            phi_j: 0.8423,
            delta: 1.2,
            q: 0.45,
        };
        let pts = synthetic(&truth, 0.0, 1);
        let s0 = quality(&pts, &truth);
        // Noise-free data: S is the master-curve misfit alone, a fraction of a percent.
        assert!(s0 < 0.02, "S at truth {s0}");
        for wrong in [
            CollapseParams {
                phi_j: 0.845,
                ..truth
            },
            CollapseParams {
                delta: 1.5,
                ..truth
            },
            CollapseParams { q: 0.6, ..truth },
        ] {
            assert!(quality(&pts, &wrong) > 2.0 * s0, "{wrong:?}");
        }
    }

    #[test]
    fn fit_recovers_known_parameters_with_bootstrap_errors() {
        let truth = CollapseParams {
            phi_j: 0.8423,
            delta: 1.2,
            q: 0.45,
        };
        let pts = synthetic(&truth, 0.01, 2);
        let opts = FitOptions {
            bootstrap: 40,
            seed: 9,
            windows: true,
            min_rate_scan: true,
        };
        let fit = fit(&pts, &[], &opts).unwrap();
        let p = fit.params;
        eprintln!("fit {fit:?}");
        // 90 points with 1 % noise: φ_J is pinned to ~1e-4 by the curves nearest to it, the
        // exponents to ~1 %. Tolerances are ~4–6 bootstrap σ, leaving room for the bias of the
        // polynomial master curve, which is not the true f±.
        // Measured: φ_J 0.84228 ± 0.00036, Δ 1.201 ± 0.021, q 0.4497 ± 0.0036.
        assert!((p.phi_j - truth.phi_j).abs() < 0.0006, "{p:?}");
        assert!((p.delta - truth.delta).abs() < 0.04, "{p:?}");
        assert!((p.q - truth.q).abs() < 0.012, "{p:?}");
        assert!(fit.quality < 0.03, "{}", fit.quality);
        assert!(fit.bootstrap >= 35);
        assert!(
            fit.stat.phi_j > 0.0 && fit.stat.phi_j < 0.003,
            "{:?}",
            fit.stat
        );
        // An exact collapse with 1 % noise: χ²/dof near 1 (the polynomial-free measure only
        // interpolates linearly between points, which adds a little).
        assert!(fit.chi2_dof > 0.5 && fit.chi2_dof < 2.0, "{}", fit.chi2_dof);
        // The lowest-rate scan starts at the default window and raises the lowest rate.
        let scan: Vec<&WindowFit> = fit
            .windows
            .iter()
            .filter(|w| w.role == WindowRole::MinRateScan)
            .collect();
        assert!(scan.len() >= 4, "{:?}", fit.windows);
        assert!(scan.windows(2).all(|w| w[0].min_rate < w[1].min_rate));
        assert!(fit.systematic_fitted() >= 3, "{:?}", fit.windows);
        // Same seed, same answer.
        let again = super::fit(&pts, &[], &opts).unwrap();
        assert_eq!(again, fit);
    }

    #[test]
    fn curves_pulled_apart_do_not_count_as_collapsed() {
        // Regression: on the 3-density quick sweep the polynomial measure "collapsed" one curve
        // per branch by shifting them 40 decades apart. Without overlap S must be infinite,
        // and a fit needs two densities on each side of φ_J.
        let truth = CollapseParams::THESIS;
        let pts = synthetic(&truth, 0.0, 4);
        let apart = CollapseParams {
            delta: 3.0,
            q: 0.13,
            ..truth
        };
        assert_eq!(quality(&pts, &apart), f64::INFINITY);
        let three: Vec<CollapsePoint> = pts
            .iter()
            .copied()
            .filter(|p| [0.80, 0.849, 0.87].contains(&p.phi))
            .collect();
        let opts = FitOptions {
            bootstrap: 0,
            seed: 1,
            windows: false,
            min_rate_scan: false,
        };
        let err = fit(&three, &[], &opts).unwrap_err().to_string();
        assert!(err.contains("4 densities"), "{err}");
    }
}
