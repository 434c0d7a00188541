//! The collapse fit: Nelder–Mead on the quality measure from a grid start, and the bootstrap
//! of its uncertainty.

use super::*;

/// Result of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// Best parameters.
    pub params: CollapseParams,
    /// Quality `S` at the best parameters.
    pub quality: f64,
    /// Bootstrap uncertainties of (φ_J, Δ, q): half the central 68 % interval of the resampled
    /// fits; zero when no bootstrap was asked.
    pub err: CollapseParams,
    /// Bootstrap resamples that converged.
    pub bootstrap: usize,
    /// Points used.
    pub points: usize,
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

/// Finds (φ_J, Δ, q) minimizing the quality `S`, with `bootstrap` seeded resamples for errors.
///
/// φ_J is searched strictly between the second-lowest and second-highest φ, so both branches
/// hold two curves or more; Δ in [0.4, 3.2] and q in [0.15, 1.2] on the starting grid, then
/// Nelder–Mead refines (Δ and q free, φ_J kept inside its range).
pub fn fit(pts: &[CollapsePoint], bootstrap: usize, seed: u64) -> Result<FitResult, CollectError> {
    let mut phis: Vec<f64> = pts.iter().map(|p| p.phi).collect();
    phis.sort_by(f64::total_cmp);
    phis.dedup();
    if pts.len() < 8 || phis.len() < 4 {
        return Err(CollectError::Invalid {
            name: "collapse fit",
            reason: format!(
                "needs at least 4 densities (two on each side of φ_J) and 8 points; got {} \
                 densities and {} points",
                phis.len(),
                pts.len()
            ),
        });
    }
    // Each branch needs two curves to compare: φ_J lies between the 2nd and the 2nd-to-last φ.
    let (lo, hi) = (phis[1], phis[phis.len() - 2]);
    let run = |w: Option<&[f64]>, start: [f64; 3]| {
        let f = |x: &[f64; 3]| {
            let inside = x[0] > lo && x[0] < hi && DELTA_RANGE.contains(&x[1]);
            if !inside || !Q_RANGE.contains(&x[2]) {
                return f64::INFINITY;
            }
            quality_weighted(pts, w, &params(x))
        };
        nelder_mead(&f, start, [(hi - lo) * 0.05, 0.1, 0.05])
    };
    let grid = |w: Option<&[f64]>| {
        let mut best = ([0.0; 3], f64::INFINITY);
        let steps = 24;
        for i in 1..steps {
            let phi_j = lo + (hi - lo) * i as f64 / steps as f64;
            for delta in [0.4, 0.7, 1.0, 1.3, 1.6, 2.0, 2.5, 3.2] {
                for q in [0.15, 0.25, 0.35, 0.45, 0.55, 0.7, 0.9, 1.2] {
                    let x = [phi_j, delta, q];
                    let s = quality_weighted(pts, w, &params(&x));
                    if s < best.1 {
                        best = (x, s);
                    }
                }
            }
        }
        best
    };
    let best = grid(None);
    if !best.1.is_finite() {
        return Err(CollectError::Invalid {
            name: "collapse fit",
            reason: "no parameters give a finite collapse quality".into(),
        });
    }
    // Two restarts guard against Nelder–Mead stalling on a degenerate simplex.
    let mut x = best.0;
    let mut s = best.1;
    for _ in 0..2 {
        (x, s) = run(None, x);
    }
    let mut rng = SplitMix64::new(seed);
    let mut samples: Vec<[f64; 3]> = Vec::with_capacity(bootstrap);
    for _ in 0..bootstrap {
        let mut w = vec![0.0; pts.len()];
        for _ in 0..pts.len() {
            w[rng.below(pts.len())] += 1.0;
        }
        // A resample can lose the overlap at the full-data optimum (a curve's end points were
        // not drawn); restart it from its own grid rather than drop it, which would bias the
        // spread toward easy resamples.
        let start = if quality_weighted(pts, Some(&w), &params(&x)).is_finite() {
            x
        } else {
            grid(Some(&w)).0
        };
        let (xb, sb) = run(Some(&w), start);
        if sb.is_finite() {
            samples.push(xb);
        }
    }
    // Half the central 68 % interval: equals σ for a Gaussian spread but is not dominated
    // by the odd resample that lands at a range bound.
    let sd = |d: usize| {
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
    };
    Ok(FitResult {
        params: params(&x),
        quality: s,
        err: CollapseParams {
            phi_j: sd(0),
            delta: sd(1),
            q: sd(2),
        },
        bootstrap: samples.len(),
        points: pts.len(),
    })
}
