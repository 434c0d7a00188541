//! Time averages of correlated series with honest error bars.
//!
//! Samples every 2/3 % strain are strongly correlated, so the naive standard error
//! `s/√n` is too small by `√(2τ_int)`. Two independent estimators are computed:
//!
//! - **Blocking** (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)): average pairs of
//!   neighbours repeatedly; the naive error of the blocked series grows until blocks are longer
//!   than the correlation time, then plateaus. The plateau level is chosen by the criterion of
//!   Lee et al., Phys. Rev. E 83, 066706 (2011): the smallest block size `B` with
//!   `B³ > 2n (SE_B/SE_1)⁴`. This is the error reported in the tables.
//! - **Integrated autocorrelation time** `τ_int = ½ + Σ_{t=1}^{W} ρ(t)` with Sokal's automatic
//!   window (smallest `W ≥ c·τ_int(W)`, `c = 5`), reported as a cross-check and used for the
//!   reliability flag.
//!
//! The reported error is the larger of the two: both are biased low on a short series, and a
//! blocking level with few blocks can by chance give a near-zero error that the τ estimate
//! catches. `n_eff = s²/err²` (= `n/(2τ)` for a stationary series; `n` for independent samples).
//! An estimate is flagged unreliable when no blocking level satisfies the criterion with at
//! least [`MIN_BLOCKS`] blocks, or when `n < 50 τ_int` (Sokal's rule of thumb for a trustworthy
//! τ). Drift is checked separately by [`drift`].

/// Fewest blocks at the chosen blocking level for the error to count as reliable: with `m`
/// blocks the error itself is uncertain by `1/√(2(m-1))`, 27 % at 8 blocks. Stricter values
/// flag most thesis-length series, because the plateau criterion's own noise often pushes the
/// chosen level one doubling up.
pub const MIN_BLOCKS: usize = 8;
/// Sokal's window constant `c` in `W ≥ c·τ_int(W)`; 5 keeps the truncation bias below e⁻⁵.
pub const SOKAL_C: f64 = 5.0;
/// Series shorter than this many `τ_int` get the unreliable flag (Sokal; emcee uses the same).
pub const MIN_TAU_LENGTHS: f64 = 50.0;
/// |z| above which the two halves of a series are said to disagree (see [`drift`]).
pub const DRIFT_Z: f64 = 4.0;

/// One level of the blocking transformation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockLevel {
    /// Samples per block (a power of two).
    pub block_size: usize,
    /// Number of blocks at this level.
    pub blocks: usize,
    /// Naive standard error of the mean computed from the blocks.
    pub err: f64,
    /// Uncertainty of `err`, `err/√(2(blocks-1))`.
    pub err_err: f64,
}

/// A time average with its error bar and the diagnostics behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Number of samples averaged.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Standard error of the mean: the larger of the blocking error and `err_tau` (0 when
    /// `n < 2`).
    pub err: f64,
    /// Standard error from blocking alone, at the plateau level.
    pub err_block: f64,
    /// Effective number of independent samples, `s²/err²` (capped to `n`).
    pub neff: f64,
    /// Integrated autocorrelation time in samples (Sokal window); ½ for independent samples.
    pub tau_int: f64,
    /// Standard error implied by `tau_int`: `√(2 τ_int s²/n)`.
    pub err_tau: f64,
    /// Block size chosen by the plateau criterion.
    pub block_size: usize,
    /// False when the series is too short for the error bar to be trusted.
    pub reliable: bool,
}

/// Mean and variance (with `n-1`) of a slice; `(0, 0)` for an empty slice.
pub fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (mean, 0.0);
    }
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    (mean, var)
}

/// All blocking levels with at least two blocks (Flyvbjerg–Petersen).
///
/// At each level a trailing odd sample is dropped, as in the original method.
pub fn blocking(x: &[f64]) -> Vec<BlockLevel> {
    let mut levels = Vec::new();
    let mut cur: Vec<f64> = x.to_vec();
    let mut block_size = 1;
    while cur.len() >= 2 {
        let m = cur.len();
        let (_, var) = mean_var(&cur);
        let err = (var / m as f64).sqrt();
        levels.push(BlockLevel {
            block_size,
            blocks: m,
            err,
            err_err: err / (2.0 * (m - 1) as f64).sqrt(),
        });
        cur = cur.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        block_size *= 2;
    }
    levels
}

/// Fewest blocks a level needs to be a candidate for the plateau: with 2 or 3 blocks the error
/// estimate is so noisy that a chance near-zero value would "satisfy" the criterion.
pub const MIN_CANDIDATE_BLOCKS: usize = 4;

/// Index of the blocking level chosen by the Lee et al. criterion `B³ > 2n (SE_B/SE_1)⁴`
/// among levels with at least [`MIN_CANDIDATE_BLOCKS`] blocks, or `None` when none satisfies it.
pub fn plateau_level(levels: &[BlockLevel], n: usize) -> Option<usize> {
    let se1 = levels.first()?.err;
    if se1 == 0.0 {
        return Some(0);
    }
    levels.iter().position(|l| {
        let ratio = l.err / se1;
        l.blocks >= MIN_CANDIDATE_BLOCKS
            && (l.block_size as f64).powi(3) > 2.0 * n as f64 * ratio.powi(4)
    })
}

/// Integrated autocorrelation time with Sokal's automatic window, in samples.
///
/// Returns ½ for a constant or too short series. The autocovariance is normalised by `n`
/// (the biased estimator), which keeps ρ(t) well behaved at large lags.
pub fn tau_int(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 4 {
        return 0.5;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let c0 = d.iter().map(|v| v * v).sum::<f64>() / n as f64;
    if c0 == 0.0 {
        return 0.5;
    }
    let mut tau = 0.5;
    for t in 1..n / 2 {
        let ct = d[..n - t]
            .iter()
            .zip(&d[t..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / n as f64;
        tau += ct / c0;
        if t as f64 >= SOKAL_C * tau {
            break;
        }
    }
    // Anticorrelated noise can push the sum below ½; τ < ½ would claim more than n samples.
    tau.max(0.5)
}

/// Mean, blocking error, `n_eff`, `τ_int` and the reliability flag of a series.
///
/// Returns `None` for an empty series. A single sample gives `err = 0` with `reliable = false`.
pub fn estimate(x: &[f64]) -> Option<Estimate> {
    let n = x.len();
    if n == 0 {
        return None;
    }
    let (mean, var) = mean_var(x);
    let tau = tau_int(x);
    let err_tau = (2.0 * tau * var / n as f64).sqrt();
    let levels = blocking(x);
    let (err_block, block_size, plateau_ok) = match plateau_level(&levels, n) {
        Some(k) => (
            levels[k].err,
            levels[k].block_size,
            levels[k].blocks >= MIN_BLOCKS,
        ),
        // No plateau: the largest error among levels with enough blocks to mean anything is
        // the least biased (if noisy) choice.
        None => levels
            .iter()
            .filter(|l| l.blocks >= MIN_CANDIDATE_BLOCKS)
            .max_by(|a, b| a.err.total_cmp(&b.err))
            .map_or((0.0, 1, false), |l| (l.err, l.block_size, false)),
    };
    // Both estimators are biased low on short series (blocks shorter than the correlation,
    // a truncated window), and noisy in different ways; the larger one is the safer bar.
    let err = err_block.max(err_tau);
    let neff = if err > 0.0 {
        (var / (err * err)).min(n as f64)
    } else {
        n as f64
    };
    let reliable = n >= 2 && plateau_ok && n as f64 >= MIN_TAU_LENGTHS * tau;
    Some(Estimate {
        n,
        mean,
        err,
        err_block,
        neff,
        tau_int: tau,
        err_tau,
        block_size,
        reliable,
    })
}

/// Comparison of the first and second half of a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// Mean of the first half.
    pub first: f64,
    /// Mean of the second half.
    pub second: f64,
    /// `(second − first)/err_diff`; 0 when the error vanishes and the means agree.
    pub z: f64,
    /// True when `|z| >` [`DRIFT_Z`].
    pub drifting: bool,
}

/// Checks for a trend left after the transient by comparing the means of the two halves.
///
/// The error of the difference is twice the error of the mean of the residuals of a
/// straight-line fit to the whole series (each half-mean has twice the variance of the full
/// mean), with that error from [`estimate`] (the larger of blocking and τ_int). Estimating the
/// error from the raw halves would count the trend itself as slow fluctuation and hide it; the
/// detrended residuals keep the test's power while matching the plain error for a stationary
/// series, and taking the larger estimator curbs false alarms on short series whose τ_int
/// comes out too small.
///
/// The threshold [`DRIFT_Z`] = 4 rather than 2 or 3 because a collect run tests ~20 quantities
/// in each of ~100 jobs, and the errors are themselves uncertain by ~10–20 %, which fattens the
/// tails of `z`; at 4 a stationary sweep raises about no false alarms.
/// Returns `None` when there are fewer than 8 samples.
pub fn drift(x: &[f64]) -> Option<Drift> {
    let n = x.len();
    if n < 8 {
        return None;
    }
    let (a, b) = x.split_at(n / 2);
    let first = a.iter().sum::<f64>() / a.len() as f64;
    let second = b.iter().sum::<f64>() / b.len() as f64;
    let tm = (n - 1) as f64 / 2.0;
    let (xm, _) = mean_var(x);
    let sxx: f64 = (0..n).map(|i| (i as f64 - tm).powi(2)).sum();
    let sxy: f64 = x
        .iter()
        .enumerate()
        .map(|(i, v)| (i as f64 - tm) * (v - xm))
        .sum();
    let slope = sxy / sxx;
    let resid: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| v - xm - slope * (i as f64 - tm))
        .collect();
    // Each half-mean has twice the variance of the full mean, so the difference has four times.
    let err_diff = 2.0 * estimate(&resid).map_or(0.0, |e| e.err);
    let diff = second - first;
    let z = if err_diff > 0.0 {
        diff / err_diff
    } else if diff.abs() <= f64::EPSILON * xm.abs() {
        0.0
    } else {
        // Noise-free halves at different levels: a step, which is drift; keep z finite.
        f64::MAX.copysign(diff)
    };
    Some(Drift {
        first,
        second,
        z,
        drifting: z.abs() > DRIFT_Z,
    })
}

/// Inverse-variance weighted mean of independent estimates `(mean, err)`, with its error.
///
/// Estimates with zero error would get infinite weight, so when any error is zero (or there is
/// a single estimate) the plain mean is used with the error `√(Σ err²)/m`. The returned error
/// is inflated by `√(χ²/(m−1))` when the estimates scatter more than their errors allow
/// (the Particle Data Group's scale factor), so disagreeing seeds widen the error bar.
pub fn combine(estimates: &[(f64, f64)]) -> (f64, f64) {
    let m = estimates.len();
    if m == 0 {
        return (0.0, 0.0);
    }
    if m == 1 || estimates.iter().any(|&(_, e)| e <= 0.0) {
        let mean = estimates.iter().map(|e| e.0).sum::<f64>() / m as f64;
        let err = estimates.iter().map(|e| e.1 * e.1).sum::<f64>().sqrt() / m as f64;
        let (_, var) = mean_var(&estimates.iter().map(|e| e.0).collect::<Vec<_>>());
        // Fall back on the seed-to-seed scatter if it is larger than the propagated error.
        return (mean, err.max((var / m as f64).sqrt()));
    }
    let w: Vec<f64> = estimates.iter().map(|&(_, e)| 1.0 / (e * e)).collect();
    let wsum: f64 = w.iter().sum();
    let mean = estimates.iter().zip(&w).map(|(e, w)| e.0 * w).sum::<f64>() / wsum;
    let err = wsum.recip().sqrt();
    let chi2: f64 = estimates
        .iter()
        .zip(&w)
        .map(|(e, w)| (e.0 - mean).powi(2) * w)
        .sum();
    let scale = (chi2 / (m - 1) as f64).sqrt().max(1.0);
    (mean, err * scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Stationary AR(1) with unit variance: x₀ ~ N(0,1), x_{t+1} = a x_t + √(1−a²) ξ.
    fn ar1(rng: &mut SplitMix64, a: f64, n: usize) -> Vec<f64> {
        let s = (1.0 - a * a).sqrt();
        let mut x = rng.normal();
        (0..n)
            .map(|_| {
                let v = x;
                x = a * x + s * rng.normal();
                v
            })
            .collect()
    }

    /// Estimates over `reps` replicas: (RMS estimated error, std of the means, mean τ_int,
    /// mean n_eff, coverage fraction of the 1σ interval around the true mean 0).
    fn replicas(a: f64, n: usize, reps: usize, seed: u64) -> (f64, f64, f64, f64, f64) {
        let mut rng = SplitMix64::new(seed);
        let ests: Vec<Estimate> = (0..reps)
            .map(|_| estimate(&ar1(&mut rng, a, n)).unwrap())
            .collect();
        let r = reps as f64;
        let rms_err = (ests.iter().map(|e| e.err * e.err).sum::<f64>() / r).sqrt();
        let spread = (ests.iter().map(|e| e.mean * e.mean).sum::<f64>() / r).sqrt();
        let tau = ests.iter().map(|e| e.tau_int).sum::<f64>() / r;
        let neff = ests.iter().map(|e| e.neff).sum::<f64>() / r;
        let cover = ests.iter().filter(|e| e.mean.abs() < e.err).count() as f64 / r;
        eprintln!("a={a} n={n}: rms err {rms_err:.5}, spread {spread:.5}, tau {tau:.3}, neff {neff:.1}, coverage {cover:.3}");
        (rms_err, spread, tau, neff, cover)
    }

    #[test]
    fn independent_samples_give_the_naive_error() {
        // 400 replicas of n = 4096 N(0,1): the exact error is 1/64. The RMS estimated error is
        // averaged over 400 noisy estimates (each ±4 % at B = 16, 256 blocks), so it is good to
        // ~0.3 %; the true spread of the means from 400 replicas is uncertain by 1/√800 = 3.5 %.
        let (n, reps) = (4096, 400);
        let (rms_err, spread, tau, neff, cover) = replicas(0.0, n, reps, 1);
        let exact = 1.0 / (n as f64).sqrt();
        assert!(
            (rms_err / exact - 1.0).abs() < 0.05,
            "err {rms_err} vs {exact}"
        );
        assert!(
            (spread / exact - 1.0).abs() < 0.12,
            "spread {spread} vs {exact}"
        );
        // τ_int of white noise is ½; the windowed sum fluctuates by ~√(2W/n) ≈ 0.05.
        assert!((tau - 0.5).abs() < 0.05, "tau {tau}");
        assert!((neff / n as f64 - 1.0).abs() < 0.1, "neff {neff}");
        // 1σ coverage 68.3 %, binomial sd √(0.68·0.32/400) = 2.3 %; allow 3σ.
        assert!((cover - 0.683).abs() < 0.07, "coverage {cover}");
    }

    #[test]
    fn ar1_error_matches_the_analytic_result() {
        // For AR(1) with coefficient a and unit variance, Var(mean) → (1/n)(1+a)/(1−a) and
        // τ_int = (1+a)/(2(1−a)). With a = 0.9, n = 16384: err = 0.0341, τ = 9.5, n_eff = n/19.
        // The blocking level chosen is B = 256 (64 blocks): its bias is −2a/(B(1−a)²)/19 = −3.7 %
        // and its noise 1/√126 = 9 % per replica, 0.6 % averaged over 200. Tolerance 8 %.
        let (a, n, reps) = (0.9, 16384, 200);
        let (rms_err, spread, tau, neff, cover) = replicas(a, n, reps, 2);
        let factor = (1.0 + a) / (1.0 - a);
        let exact = (factor / n as f64).sqrt();
        assert!(
            (rms_err / exact - 1.0).abs() < 0.08,
            "err {rms_err} vs {exact}"
        );
        // The spread of 200 replica means is known to 1/√400 = 5 %; allow 3σ.
        assert!(
            (spread / exact - 1.0).abs() < 0.15,
            "spread {spread} vs {exact}"
        );
        // Sokal's window truncation bias is ~e^{-W/τ_exp}; with W ≈ 5τ it is below 2 %.
        let tau_exact = factor / 2.0;
        assert!(
            (tau / tau_exact - 1.0).abs() < 0.06,
            "tau {tau} vs {tau_exact}"
        );
        assert!(
            (neff / (n as f64 / factor) - 1.0).abs() < 0.15,
            "neff {neff}"
        );
        assert!((cover - 0.683).abs() < 0.1, "coverage {cover}");
    }

    #[test]
    fn thesis_length_series_is_reliable_but_too_short_one_is_flagged() {
        let mut rng = SplitMix64::new(3);
        // 18.5 strain units after the transient at 150 samples per unit: n = 2775.
        let ok = estimate(&ar1(&mut rng, 0.9, 2775)).unwrap();
        assert!(ok.reliable, "{ok:?}");
        // τ ≈ 500 samples in a series of 2775: not 50 τ long, no plateau with 16 blocks.
        let short = estimate(&ar1(&mut rng, 0.998, 2775)).unwrap();
        assert!(!short.reliable, "{short:?}");
        let one = estimate(&[1.0]).unwrap();
        assert!(!one.reliable && one.err == 0.0);
        assert!(estimate(&[]).is_none());
    }

    #[test]
    fn short_smooth_series_never_gets_a_tiny_error() {
        // Regression: on the quick sweep (750 samples, τ ≈ 20–60) the plateau criterion once
        // accepted a 2-block level whose two means agreed by chance, reporting n_eff = n and an
        // error 10× too small. AR(1) a = 0.97: τ = 32.8, exact err = √(65.7/750) = 0.296.
        let (a, n) = (0.97, 750);
        let exact = ((1.0 + a) / (1.0 - a) / n as f64).sqrt();
        let mut rng = SplitMix64::new(5);
        let ests: Vec<Estimate> = (0..300)
            .map(|_| estimate(&ar1(&mut rng, a, n)).unwrap())
            .collect();
        let worst = ests
            .iter()
            .map(|e| e.err / exact)
            .fold(f64::INFINITY, f64::min);
        let rms = (ests.iter().map(|e| e.err * e.err).sum::<f64>() / 300.0).sqrt() / exact;
        eprintln!("short AR(0.97): min err/exact {worst:.3}, rms err/exact {rms:.3}");
        // n < 50 τ must be flagged, save for replicas whose τ estimate itself came out low.
        let flagged = ests.iter().filter(|e| !e.reliable).count();
        assert!(flagged >= 285, "{flagged}/300 flagged");
        // Measured min 0.31, rms 0.96; the 2-block bug gave errors near 0.
        assert!(worst > 0.2, "an error bar {worst:.3}× the truth");
        assert!(rms > 0.75 && rms < 1.15, "rms err/exact {rms:.3}");
    }

    #[test]
    fn constant_series_has_zero_error_and_full_neff() {
        let e = estimate(&[2.5; 100]).unwrap();
        assert_eq!((e.mean, e.err, e.neff, e.tau_int), (2.5, 0.0, 100.0, 0.5));
        assert_eq!(e.err_block, 0.0);
        assert!(!drift(&[2.5; 100]).unwrap().drifting);
    }

    #[test]
    fn drift_detects_a_trend_and_ignores_stationary_noise() {
        let mut rng = SplitMix64::new(4);
        let mut false_alarms = 0;
        for _ in 0..200 {
            let d = drift(&ar1(&mut rng, 0.9, 2775)).unwrap();
            false_alarms += usize::from(d.drifting);
        }
        // At |z| > 4 the Gaussian rate is 6e-5; allow for the heavier tail of estimated errors.
        eprintln!("false alarms {false_alarms}/200");
        assert!(false_alarms <= 2, "{false_alarms} false alarms in 200");
        // A relaxation with amplitude 3σ_x decaying over 1/3 of the series: clearly drifting.
        let x: Vec<f64> = ar1(&mut rng, 0.9, 2775)
            .iter()
            .enumerate()
            .map(|(i, v)| v + 3.0 * (-(i as f64) / 900.0).exp())
            .collect();
        let d = drift(&x).unwrap();
        eprintln!("{d:?}");
        assert!(d.drifting && d.z < 0.0, "{d:?}");
    }

    #[test]
    fn combine_weights_by_inverse_variance_and_inflates_on_scatter() {
        let (m, e) = combine(&[(1.0, 0.1), (1.0, 0.1)]);
        assert!((m - 1.0).abs() < 1e-12 && (e - 0.1 / 2f64.sqrt()).abs() < 1e-12);
        let (m, e) = combine(&[(1.0, 0.1), (2.0, 0.2)]);
        assert!((m - 1.2).abs() < 1e-12, "{m}");
        // χ² = 0.04·100 + 0.64·25 = 20 > 1, so the error is scaled by √20.
        assert!((e - (0.008f64).sqrt() * 20f64.sqrt()).abs() < 1e-12, "{e}");
        assert_eq!(combine(&[(3.0, 0.5)]), (3.0, 0.5));
    }
}
