//! The collapse fit: Nelder–Mead on the quality measure from a grid start; its statistical
//! error from resampling what is independent (realizations and each point's own error bar), and
//! its systematic error from a documented family of rate windows.
//!
//! **Statistical error.** Each resample redraws every flow curve (one φ) as a new experiment
//! would: the curve's seeds are drawn with replacement *once for the whole curve* (a seed's
//! initial packing is shared by all its rates, so its deviation is correlated along the curve),
//! and every drawn seed's time average is redrawn from its own blocking error, log-normally
//! (`σ·exp(z·err/σ)`, positive like σ and Gaussian in the `ln σ` the fit works in). A point
//! with one seed is drawn from its error alone. The resampled points are refitted and the error
//! is half the central 68 % interval of each parameter. Points are never resampled as if they
//! were independent: the old points bootstrap ([`points_bootstrap`]) under-covers, measured on
//! synthetic data in `tests/coverage.rs`.
//!
//! **Systematic error.** The data carry corrections to scaling that one power-law collapse
//! does not describe, so the answer depends on the rate window (docs/collapse.md). The fit is
//! repeated, each time with a search of its own, over [`SYSTEMATIC_WINDOWS`] (the fastest or
//! slowest half decade or decade left out), and `sys` is half the range of the estimates, the
//! default window's included. Each estimate is quoted `x ± stat ± sys`; their quadrature sum is
//! the interval whose coverage `tests/coverage.rs` checks on synthetic data with corrections to
//! scaling (about 75 %). It errs on the safe side for an exact collapse (about 98 %): a window
//! without the slowest rates leaves φ_J and Δ nearly degenerate, so its own noise enters the
//! spread.

use rayon::prelude::*;

use super::*;

/// One realization (seed) of a collapse point: that job's own time average and its error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realization {
    /// Seed of the job's initial packing (the same seed along a flow curve is one realization).
    pub seed: u64,
    /// |time average| of the collapsed quantity.
    pub sigma: f64,
    /// Its blocking standard error.
    pub sigma_err: f64,
}

/// What [`fit`] computes beyond the best parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Resamples of the statistical bootstrap (0: no statistical error).
    pub bootstrap: usize,
    /// Seed of the resampling.
    pub seed: u64,
    /// Fit the systematic window family (and so report `sys`).
    pub windows: bool,
    /// Fit the lowest-rate scan too (reported, not part of any error).
    pub min_rate_scan: bool,
}

/// Why a rate window was fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowRole {
    /// The default window (every point given).
    Default,
    /// One of [`SYSTEMATIC_WINDOWS`]; enters `sys`.
    Systematic,
    /// Lowest rate raised to each rate of the data in turn (reported, not part of `sys`).
    MinRateScan,
}

impl WindowRole {
    /// `"default"`, `"systematic"` or `"min_rate_scan"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Systematic => "systematic",
            Self::MinRateScan => "min_rate_scan",
        }
    }
}

/// The best fit over one rate window.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowFit {
    /// What the window leaves out, e.g. `"no fastest decade"`.
    pub name: String,
    /// Why it was fitted.
    pub role: WindowRole,
    /// Lowest rate in the window.
    pub min_rate: f64,
    /// Highest rate in the window.
    pub max_rate: f64,
    /// Points in the window.
    pub points: usize,
    /// Best parameters, quality `S` and χ²/dof, or why the window could not be fitted.
    pub fit: Result<(CollapseParams, f64, f64), String>,
}

/// The systematic window family: (name, decades left out at the slow end, at the fast end).
pub const SYSTEMATIC_WINDOWS: [(&str, f64, f64); 4] = [
    ("no fastest half-decade", 0.0, 0.5),
    ("no fastest decade", 0.0, 1.0),
    ("no slowest half-decade", 0.5, 0.0),
    ("no slowest decade", 1.0, 0.0),
];

/// Result of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// Best parameters.
    pub params: CollapseParams,
    /// Quality `S` at the best parameters.
    pub quality: f64,
    /// χ²/dof of the collapse at the best parameters ([`chi2_dof`]).
    pub chi2_dof: f64,
    /// Statistical errors of (φ_J, Δ, q): half the central 68 % interval of the realization
    /// bootstrap; zero when no bootstrap was asked.
    pub stat: CollapseParams,
    /// Systematic errors: half the range over the default and [`SYSTEMATIC_WINDOWS`] fits;
    /// zero when no window was asked or none could be fitted.
    pub sys: CollapseParams,
    /// Bootstrap resamples that converged.
    pub bootstrap: usize,
    /// Points used.
    pub points: usize,
    /// The default window, the systematic family and the lowest-rate scan.
    pub windows: Vec<WindowFit>,
}

impl FitResult {
    /// `stat ⊕ sys` per parameter: the 1σ interval the coverage test checks.
    pub fn total(&self) -> CollapseParams {
        let q = |a: f64, b: f64| a.hypot(b);
        CollapseParams {
            phi_j: q(self.stat.phi_j, self.sys.phi_j),
            delta: q(self.stat.delta, self.sys.delta),
            q: q(self.stat.q, self.sys.q),
        }
    }

    /// Systematic windows that could be fitted.
    pub fn systematic_fitted(&self) -> usize {
        self.windows
            .iter()
            .filter(|w| w.role == WindowRole::Systematic && w.fit.is_ok())
            .count()
    }
}

/// Nelder–Mead on `f` from `x0` with initial steps `step`; returns (x, f(x)).
pub(super) fn nelder_mead(
    f: &dyn Fn(&[f64; 3]) -> f64,
    x0: [f64; 3],
    step: [f64; 3],
) -> ([f64; 3], f64) {
    let mut simplex = vec![x0];
    for i in 0..3 {
        let mut x = x0;
        x[i] += step[i];
        simplex.push(x);
    }
    let mut vals: Vec<f64> = simplex.iter().map(f).collect();
    for _ in 0..2000 {
        let mut order: Vec<usize> = (0..4).collect();
        order.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
        simplex = order.iter().map(|&i| simplex[i]).collect();
        vals = order.iter().map(|&i| vals[i]).collect();
        let spread = (vals[3] - vals[0]).abs();
        if spread <= 1e-10 * vals[0].abs().max(1e-12) {
            break;
        }
        let mut c = [0.0; 3];
        for x in &simplex[..3] {
            for d in 0..3 {
                c[d] += x[d] / 3.0;
            }
        }
        let along = |t: f64| {
            let mut x = [0.0; 3];
            for d in 0..3 {
                x[d] = c[d] + t * (simplex[3][d] - c[d]);
            }
            x
        };
        let xr = along(-1.0);
        let fr = f(&xr);
        if fr < vals[0] {
            let xe = along(-2.0);
            let fe = f(&xe);
            if fe < fr {
                simplex[3] = xe;
                vals[3] = fe;
            } else {
                simplex[3] = xr;
                vals[3] = fr;
            }
        } else if fr < vals[2] {
            simplex[3] = xr;
            vals[3] = fr;
        } else {
            let xc = if fr < vals[3] {
                along(-0.5)
            } else {
                along(0.5)
            };
            let fc = f(&xc);
            if fc < vals[3].min(fr) {
                simplex[3] = xc;
                vals[3] = fc;
            } else {
                let x0 = simplex[0];
                for (x, val) in simplex.iter_mut().zip(vals.iter_mut()).skip(1) {
                    for (xd, &x0d) in x.iter_mut().zip(&x0) {
                        *xd = x0d + 0.5 * (*xd - x0d);
                    }
                    *val = f(x);
                }
            }
        }
    }
    let best = (0..4).min_by(|&a, &b| vals[a].total_cmp(&vals[b])).unwrap();
    (simplex[best], vals[best])
}

pub(super) fn params(x: &[f64; 3]) -> CollapseParams {
    CollapseParams {
        phi_j: x[0],
        delta: x[1],
        q: x[2],
    }
}

fn as_array(p: &CollapseParams) -> [f64; 3] {
    [p.phi_j, p.delta, p.q]
}

/// The search problem of one set of points: φ_J strictly between the second-lowest and the
/// second-highest φ, so both branches hold two curves or more.
struct Search<'a> {
    pts: &'a [CollapsePoint],
    lo: f64,
    hi: f64,
}

impl<'a> Search<'a> {
    fn new(pts: &'a [CollapsePoint]) -> Result<Self, String> {
        let mut phis: Vec<f64> = pts.iter().map(|p| p.phi).collect();
        phis.sort_by(f64::total_cmp);
        phis.dedup();
        if pts.len() < 8 || phis.len() < 4 {
            return Err(format!(
                "needs at least 4 densities (two on each side of φ_J) and 8 points; got {} \
                 densities and {} points",
                phis.len(),
                pts.len()
            ));
        }
        Ok(Self {
            pts,
            lo: phis[1],
            hi: phis[phis.len() - 2],
        })
    }

    fn objective(&self, w: Option<&[f64]>, x: &[f64; 3]) -> f64 {
        let inside = x[0] > self.lo && x[0] < self.hi && DELTA_RANGE.contains(&x[1]);
        if !inside || !Q_RANGE.contains(&x[2]) {
            return f64::INFINITY;
        }
        quality_weighted(self.pts, w, &params(x))
    }

    fn refine(&self, w: Option<&[f64]>, start: [f64; 3]) -> ([f64; 3], f64) {
        let f = |x: &[f64; 3]| self.objective(w, x);
        nelder_mead(&f, start, [(self.hi - self.lo) * 0.05, 0.1, 0.05])
    }

    /// Δ in [0.4, 3.2] and q in [0.15, 1.2] on a coarse grid: the start of the refinement.
    fn grid(&self, w: Option<&[f64]>) -> ([f64; 3], f64) {
        let mut best = ([0.0; 3], f64::INFINITY);
        let steps = 24;
        for i in 1..steps {
            let phi_j = self.lo + (self.hi - self.lo) * i as f64 / steps as f64;
            for delta in [0.4, 0.7, 1.0, 1.3, 1.6, 2.0, 2.5, 3.2] {
                for q in [0.15, 0.25, 0.35, 0.45, 0.55, 0.7, 0.9, 1.2] {
                    let x = [phi_j, delta, q];
                    let s = quality_weighted(self.pts, w, &params(&x));
                    if s < best.1 {
                        best = (x, s);
                    }
                }
            }
        }
        best
    }

    /// Grid, then Nelder–Mead twice (a restart guards against a degenerate simplex).
    fn best(&self, w: Option<&[f64]>) -> Result<([f64; 3], f64), String> {
        let (mut x, s) = self.grid(w);
        if !s.is_finite() {
            return Err("no parameters give a finite collapse quality".into());
        }
        let mut s = s;
        for _ in 0..2 {
            (x, s) = self.refine(w, x);
        }
        Ok((x, s))
    }

    /// Refit from `x` (the full-data optimum), or from a fresh grid when the resample lost
    /// the overlap there; dropping such resamples would bias the spread toward easy ones.
    fn refit(&self, w: Option<&[f64]>, x: [f64; 3]) -> Option<[f64; 3]> {
        let start = if self.objective(w, &x).is_finite() {
            x
        } else {
            self.grid(w).0
        };
        let (xb, sb) = self.refine(w, start);
        sb.is_finite().then_some(xb)
    }
}

/// Best (φ_J, Δ, q) minimizing the quality `S` of `pts`, with `S` and χ²/dof.
///
/// Δ in [0.4, 3.2] and q in [0.15, 1.2] on the starting grid, then Nelder–Mead refines (Δ and q
/// within [`DELTA_RANGE`] and [`Q_RANGE`], φ_J inside its range).
pub fn best_fit(pts: &[CollapsePoint]) -> Result<(CollapseParams, f64, f64), CollectError> {
    let search = Search::new(pts).map_err(invalid)?;
    let (x, s) = search.best(None).map_err(invalid)?;
    let p = params(&x);
    Ok((p, s, chi2_dof(pts, &p)))
}

fn invalid(reason: String) -> CollectError {
    CollectError::Invalid {
        name: "collapse fit",
        reason,
    }
}

/// Fits the collapse and its uncertainty; see the module docs.
///
/// `realizations[i]` are point `i`'s seeds (empty: the point is drawn from its own merged
/// error). The bootstrap and the windows run on rayon; every resample has its own generator
/// derived from `opts.seed` and its index, so the answer does not depend on the thread count.
pub fn fit(
    pts: &[CollapsePoint],
    realizations: &[Vec<Realization>],
    opts: &FitOptions,
) -> Result<FitResult, CollectError> {
    assert!(realizations.is_empty() || realizations.len() == pts.len());
    let search = Search::new(pts).map_err(invalid)?;
    let (x, s) = search.best(None).map_err(invalid)?;
    let best = params(&x);
    let samples: Vec<[f64; 3]> = (0..opts.bootstrap)
        .into_par_iter()
        .filter_map(|b| {
            let mut rng = SplitMix64::new(resample_seed(opts.seed, b));
            let drawn = redraw(pts, realizations, &mut rng);
            Search::new(&drawn).ok()?.refit(None, x)
        })
        .collect();
    let chi2 = chi2_dof(pts, &best);
    let (lo, hi) = rate_bounds(pts);
    let mut windows = vec![WindowFit {
        name: "default".into(),
        role: WindowRole::Default,
        min_rate: lo,
        max_rate: hi,
        points: pts.len(),
        fit: Ok((best, s, chi2)),
    }];
    // Each window gets a search of its own (grid and refinement): the question is where that
    // window's data put the optimum, not how far the default optimum moves locally.
    let family: Vec<WindowFit> = window_family(pts)
        .into_iter()
        .filter(|w| match w.1 {
            WindowRole::Systematic => opts.windows,
            _ => opts.min_rate_scan,
        })
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(name, role, sel)| {
            let sub: Vec<CollapsePoint> = sel.iter().map(|&i| pts[i]).collect();
            let (min_rate, max_rate) = rate_bounds(&sub);
            WindowFit {
                name,
                role,
                min_rate,
                max_rate,
                points: sub.len(),
                fit: best_fit(&sub).map_err(|e| e.to_string()),
            }
        })
        .collect();
    windows.extend(family);
    Ok(FitResult {
        params: best,
        quality: s,
        chi2_dof: chi2,
        stat: spread_68(&samples),
        sys: systematic(&windows),
        bootstrap: samples.len(),
        points: pts.len(),
        windows,
    })
}

/// Half the range of each parameter over the default and the fitted systematic windows.
fn systematic(windows: &[WindowFit]) -> CollapseParams {
    let fitted: Vec<[f64; 3]> = windows
        .iter()
        .filter(|w| matches!(w.role, WindowRole::Default | WindowRole::Systematic))
        .filter_map(|w| w.fit.as_ref().ok().map(|f| as_array(&f.0)))
        .collect();
    let half_range = |d: usize| {
        let (lo, hi) = fitted
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x[d]), b.max(x[d]))
            });
        if fitted.len() < 2 {
            0.0
        } else {
            0.5 * (hi - lo)
        }
    };
    CollapseParams {
        phi_j: half_range(0),
        delta: half_range(1),
        q: half_range(2),
    }
}

/// Lowest and highest rate of `pts`.
fn rate_bounds(pts: &[CollapsePoint]) -> (f64, f64) {
    pts.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.shear_rate), b.max(p.shear_rate))
        })
}

/// The systematic windows and the lowest-rate scan as (name, role, indices of the points),
/// with windows that select the same points as an earlier one (or as the default) left out.
fn window_family(pts: &[CollapsePoint]) -> Vec<(String, WindowRole, Vec<usize>)> {
    let (lo, hi) = rate_bounds(pts);
    // Rates come from decimal grids that round 10^(k/2) (3.162e-3 for 10^-2.5): 5 % slack
    // keeps such a rate on the side of a half-decade cut it belongs to.
    let slack = 0.05;
    let select = |min: f64, max: f64| -> Vec<usize> {
        (0..pts.len())
            .filter(|&i| {
                let r = pts[i].shear_rate;
                r >= min * (1.0 - slack) && r <= max * (1.0 + slack)
            })
            .collect()
    };
    let mut out: Vec<(String, WindowRole, Vec<usize>)> = Vec::new();
    let mut seen: Vec<Vec<usize>> = vec![(0..pts.len()).collect()];
    let mut add = |name: String, role, sel: Vec<usize>| {
        if !sel.is_empty() && !seen.contains(&sel) {
            seen.push(sel.clone());
            out.push((name, role, sel));
        }
    };
    for (name, slow, fast) in SYSTEMATIC_WINDOWS {
        let sel = select(lo * 10f64.powf(slow), hi / 10f64.powf(fast));
        add(name.to_string(), WindowRole::Systematic, sel);
    }
    let mut rates: Vec<f64> = pts.iter().map(|p| p.shear_rate).collect();
    rates.sort_by(f64::total_cmp);
    rates.dedup();
    // Up to the second-fastest rate: one rate alone has no two points on a curve to overlap.
    for &r in rates.iter().skip(1).take(rates.len().saturating_sub(2)) {
        let sel = select(r, hi);
        add(format!("min rate {r:.4e}"), WindowRole::MinRateScan, sel);
    }
    out
}

/// The generator seed of resample `b`: distinct streams for every index, fixed by `seed`.
fn resample_seed(seed: u64, b: usize) -> u64 {
    SplitMix64::new(seed ^ (b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64()
}

/// [`half_68`] of each parameter.
fn spread_68(samples: &[[f64; 3]]) -> CollapseParams {
    params(&[0, 1, 2].map(|d| half_68(samples, d)))
}

/// Half the central 68 % interval of coordinate `d`: σ for a Gaussian spread, but not
/// dominated by the odd resample that lands at a range bound.
fn half_68(samples: &[[f64; 3]], d: usize) -> f64 {
    if samples.len() < 2 {
        return 0.0;
    }
    let mut v: Vec<f64> = samples.iter().map(|x| x[d]).collect();
    v.sort_by(f64::total_cmp);
    let at = |p: f64| {
        let r = p * (v.len() - 1) as f64;
        let (i, t) = (r.floor() as usize, r.fract());
        v[i] + t * (v[(i + 1).min(v.len() - 1)] - v[i])
    };
    0.5 * (at(0.84) - at(0.16))
}

/// One realization resample of every point (module docs): seeds drawn per curve, each drawn
/// seed's value redrawn from its own error.
fn redraw(
    pts: &[CollapsePoint],
    realizations: &[Vec<Realization>],
    rng: &mut SplitMix64,
) -> Vec<CollapsePoint> {
    let jitter = |s: f64, e: f64, rng: &mut SplitMix64| {
        if s > 0.0 && e > 0.0 {
            s * (rng.normal() * e / s).exp()
        } else {
            s
        }
    };
    let mut out = pts.to_vec();
    let mut curves: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, p) in pts.iter().enumerate() {
        curves.entry(p.phi.to_bits()).or_default().push(i);
    }
    for members in curves.values() {
        let mut seeds: Vec<u64> = members
            .iter()
            .flat_map(|&i| realizations.get(i).into_iter().flatten().map(|r| r.seed))
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        let drawn: Vec<u64> = (0..seeds.len())
            .map(|_| seeds[rng.below(seeds.len())])
            .collect();
        for &i in members {
            let reals = realizations.get(i).map_or(&[][..], |r| &r[..]);
            let mut values: Vec<f64> = Vec::with_capacity(drawn.len());
            for s in &drawn {
                for r in reals.iter().filter(|r| r.seed == *s) {
                    values.push(jitter(r.sigma, r.sigma_err, rng));
                }
            }
            if values.is_empty() {
                // None of the drawn seeds ran at this rate: the point's own seeds, redrawn.
                values.extend(reals.iter().map(|r| jitter(r.sigma, r.sigma_err, rng)));
            }
            out[i].sigma = if values.is_empty() {
                jitter(pts[i].sigma, pts[i].sigma_err, rng)
            } else {
                values.iter().sum::<f64>() / values.len() as f64
            };
        }
    }
    out
}

/// The old uncertainty: points resampled with replacement as if independent. Kept only so
/// the coverage test can show how far it under-covers; `collect` never reports it.
pub fn points_bootstrap(
    pts: &[CollapsePoint],
    best: &CollapseParams,
    bootstrap: usize,
    seed: u64,
) -> Result<CollapseParams, CollectError> {
    let search = Search::new(pts).map_err(invalid)?;
    let x = as_array(best);
    let samples: Vec<[f64; 3]> = (0..bootstrap)
        .into_par_iter()
        .filter_map(|b| {
            let mut rng = SplitMix64::new(resample_seed(seed, b));
            let mut w = vec![0.0; pts.len()];
            for _ in 0..pts.len() {
                w[rng.below(pts.len())] += 1.0;
            }
            search.refit(Some(&w), x)
        })
        .collect();
    Ok(spread_68(&samples))
}
