//! Coverage of the collapse fit's error bars on synthetic flow curves whose truth is known.
//!
//! The synthetic data are built to fail a naive error bar the way durian's data do
//! (docs/collapse.md): an exact Olsson–Teitel collapse, multiplied by corrections to scaling
//! (a rate correction like the viscous stress's leak into σᵉ at high γ̇ and an analytic
//! background in Δφ), with two seeds per point whose deviation is shared along the whole flow
//! curve (a seed is one initial packing for every rate) plus each job's own time-average noise,
//! which is what the job reports as its error. The correction amplitudes are drawn per trial,
//! so the test averages over how bad the corrections are.
//!
//! Pass: the true φ_J lies inside the reported `stat ⊕ sys` 1σ interval in 55–80 % of 200
//! trials (68 % for a calibrated error; the band is ±4 binomial σ at 200 trials, 3.3 % each,
//! with room for an interval that is not exactly Gaussian). The stat part alone and the old
//! points bootstrap are run on the same trials and must fall far short; without corrections
//! the stat part alone must cover. The rates are printed (`--nocapture`) for docs/collapse.md.
//! Deterministic: every trial has its own fixed seed.

use durian_collect::collapse::{
    fit, points_bootstrap, CollapseParams, CollapsePoint, FitOptions, Realization,
};
use durian_collect::rng::SplitMix64;
use durian_collect::stats;
use rayon::prelude::*;

const TRUTH: CollapseParams = CollapseParams {
    phi_j: 0.8423,
    delta: 1.4,
    q: 0.45,
};

/// The collapse sweep's densities and rates below 10⁻² (2 per decade).
const PHIS: [f64; 8] = [0.82, 0.83, 0.835, 0.839, 0.846, 0.85, 0.855, 0.865];
const RATES: [f64; 7] = [3.162e-6, 1e-5, 3.162e-5, 1e-4, 3.162e-4, 1e-3, 3.162e-3];
const SEEDS: u64 = 2;
/// Relative time-average noise of one job (its reported error), and the shared per-(seed,
/// curve) deviation: durian's jobs show about 1 % for σᵉxy over 18.5 strain units.
const NOISE: f64 = 0.01;
const REALIZATION: f64 = 0.01;

/// One synthetic data set: seed-merged points and each point's realizations.
fn synthetic(trial: u64, corrections: f64) -> (Vec<CollapsePoint>, Vec<Vec<Realization>>) {
    let mut rng = SplitMix64::new(0xC0FE_0000 + trial);
    // Correction amplitudes of this trial: a rate correction up to ~20 % at the fastest rate
    // and a background up to ~10 % at the farthest density, either sign.
    let sign = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
    let c_rate = corrections * (1.0 + 3.0 * rng.uniform()) * sign;
    let c_phi = corrections * 4.0 * (2.0 * rng.uniform() - 1.0);
    let shared: Vec<Vec<f64>> = (0..PHIS.len())
        .map(|_| (0..SEEDS).map(|_| REALIZATION * rng.normal()).collect())
        .collect();
    let mut pts = Vec::new();
    let mut reals = Vec::new();
    for (c, &phi) in PHIS.iter().enumerate() {
        for &rate in &RATES {
            let dphi = phi - TRUTH.phi_j;
            let a = dphi.abs();
            let x = rate / a.powf(TRUTH.delta / TRUTH.q);
            let f = if dphi > 0.0 {
                1.0 + x.powf(TRUTH.q)
            } else {
                x / (1.0 + x.powf(1.0 - TRUTH.q))
            };
            let exact = a.powf(TRUTH.delta) * f;
            let corrected = exact * (1.0 + c_rate * rate.sqrt()) * (1.0 + c_phi * dphi);
            let r: Vec<Realization> = (0..SEEDS)
                .map(|s| {
                    let dev = shared[c][s as usize] + NOISE * rng.normal();
                    let sigma = corrected * dev.exp();
                    Realization {
                        seed: s + 1,
                        sigma,
                        sigma_err: NOISE * sigma,
                    }
                })
                .collect();
            let est: Vec<(f64, f64)> = r.iter().map(|r| (r.sigma, r.sigma_err)).collect();
            let (sigma, sigma_err) = stats::combine(&est);
            pts.push(CollapsePoint {
                phi,
                shear_rate: rate,
                sigma,
                sigma_err,
            });
            reals.push(r);
        }
    }
    (pts, reals)
}

/// One trial's outcome.
struct Outcome {
    /// The truth inside the `stat ⊕ sys` interval.
    covered: bool,
    /// Inside the `stat` interval alone.
    covered_stat: bool,
    /// Inside the old points bootstrap's interval.
    covered_old: bool,
    /// |fitted φ_J − truth|, stat and sys.
    miss: f64,
    stat: f64,
    sys: f64,
}

fn trial(t: u64, corrections: f64) -> Outcome {
    let (pts, reals) = synthetic(t, corrections);
    let opts = FitOptions {
        bootstrap: 40,
        seed: 7 + t,
        windows: true,
        min_rate_scan: false,
    };
    let f = fit(&pts, &reals, &opts).expect("synthetic data fit");
    let miss = (f.params.phi_j - TRUTH.phi_j).abs();
    let total = f.total().phi_j;
    let old = points_bootstrap(&pts, &f.params, 40, 7 + t).unwrap();
    Outcome {
        covered: miss <= total,
        covered_stat: miss <= f.stat.phi_j,
        covered_old: miss <= old.phi_j,
        miss,
        stat: f.stat.phi_j,
        sys: f.sys.phi_j,
    }
}

/// Runs `trials` trials; returns (stat ⊕ sys, stat alone, old points bootstrap) coverage.
fn coverage(trials: u64, corrections: f64) -> (f64, f64, f64) {
    let out: Vec<Outcome> = (0..trials)
        .into_par_iter()
        .map(|t| trial(t, corrections))
        .collect();
    let rate = |k: fn(&Outcome) -> bool| out.iter().filter(|o| k(o)).count() as f64 / trials as f64;
    let median = |k: fn(&Outcome) -> f64| {
        let mut v: Vec<f64> = out.iter().map(k).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let c = (
        rate(|o| o.covered),
        rate(|o| o.covered_stat),
        rate(|o| o.covered_old),
    );
    eprintln!(
        "corrections x{corrections}, {trials} trials: coverage stat (+) sys {:.1} %, stat alone \
         {:.1} %, old points bootstrap {:.1} %; median |phi_J - truth| {:.5}, stat {:.5}, \
         sys {:.5}",
        100.0 * c.0,
        100.0 * c.1,
        100.0 * c.2,
        median(|o| o.miss),
        median(|o| o.stat),
        median(|o| o.sys),
    );
    c
}

#[test]
fn phi_j_interval_covers_the_truth_about_68_percent_of_the_time() {
    let (new, stat, old) = coverage(200, 1.0);
    assert!((0.55..=0.80).contains(&new), "coverage {new}");
    // Corrections to scaling dominate: the statistical error alone, like the old bootstrap,
    // must fall far short; that is what the systematic term is for.
    assert!(stat < 0.45 && old < 0.45, "stat {stat} old {old}");
}

#[test]
fn without_corrections_the_statistical_error_alone_covers() {
    // An exact collapse with noise only: the realization bootstrap must cover by itself
    // (68 %; 55–85 % is ±3 binomial σ at 120 trials, 4.3 % each). The window spread then only
    // widens the interval (measured: about 98 % with it), the safe side.
    let (_, stat, _) = coverage(120, 0.0);
    assert!((0.55..=0.85).contains(&stat), "stat coverage {stat}");
}

#[test]
fn same_seed_same_errors_whatever_the_thread_count() {
    let (pts, reals) = synthetic(3, 1.0);
    let opts = FitOptions {
        bootstrap: 16,
        seed: 11,
        windows: true,
        min_rate_scan: true,
    };
    let a = fit(&pts, &reals, &opts).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| fit(&pts, &reals, &opts).unwrap());
    assert_eq!(a, b);
    assert!(a.stat.phi_j > 0.0 && a.sys.phi_j > 0.0, "{a:?}");
}
