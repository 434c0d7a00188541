//! What holds `rkc`'s step below jamming (issue 31, item 3)? The hypothesis: a step that
//! straddles a contact onset (a kink in the force) has a first-order error, so h is held near
//! √tol·b/k whatever the rate. This runs `rkc` step by step over a fixed window of time at each
//! rate and tolerance and sorts every accepted step by whether the contact set changed across
//! it (a pair made or broken), with the rejected attempts that preceded it.
//!
//! `cargo run --release -p durian-core --example rkc_onsets -- [PHI] [BOX] [TRANSIENT] [WINDOW]`
//! (defaults 0.80, 40, 0.2, 0.05). A warm start: a random packing sheared at 10⁻⁴ for 0.3
//! strain; then at each (rate, dt_tol) TRANSIENT strain units from it, unmeasured (a start made
//! at another rate relaxes for a while, and its contact changes are not the steady state's),
//! and WINDOW strain units measured. Prints one row each.

use durian_core::scene::Dissipation;
use durian_core::{Configuration, Integrator, Scene, Simulation};
use std::collections::BTreeSet;

/// The contact set, as pairs.
fn pairs(sim: &Simulation) -> BTreeSet<(u32, u32)> {
    let c = sim.contacts();
    c.i.iter().copied().zip(c.j.iter().copied()).collect()
}

/// Counters of an adaptive run: (accepted, rejected on error, rejected on reach, stages).
fn counts(sim: &Simulation) -> (u64, u64, u64, u64) {
    let a = sim
        .summary()
        .adaptive
        .expect("rkc keeps adaptive statistics");
    (a.accepted, a.rejected, a.rejected_reach, a.stages)
}

/// `scene` run from `start` for `transient` strain units unmeasured, then set up for `window`
/// more from where it got, past its first step (which solves the start's velocities).
fn settled(scene: &Scene, start: &Configuration, transient: f64, window: f64) -> Simulation {
    let settle = Scene {
        strain: transient,
        sample_strain: transient,
        ..scene.clone()
    };
    let mut sim = Simulation::from_configuration(&settle, start).unwrap();
    sim.run().unwrap();
    let measured = Scene {
        strain: window,
        // One sample at the end: a sample grid would clip steps to land on it.
        sample_strain: window,
        ..settle
    };
    let mut sim = Simulation::from_configuration(&measured, &sim.configuration()).unwrap();
    sim.step().unwrap();
    sim
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: f64| args.get(i).map_or(d, |s| s.parse().expect("a number"));
    let (phi, box_size) = (arg(0, 0.80), arg(1, 40.0));
    let (transient, window) = (arg(2, 0.2), arg(3, 0.05));
    // DISSIPATION=mean_field: the drag against the affine flow has no switch at δ = 0 (only the
    // elastic force kinks there), the full model's contact drag does.
    let dissipation = match std::env::var("DISSIPATION").as_deref() {
        Ok("mean_field") => Dissipation::MeanField,
        _ => Dissipation::Durian,
    };
    let base = Scene {
        phi,
        box_size,
        dissipation,
        integrator: Integrator::Rkc,
        seed: 1,
        ..Scene::default()
    };
    let warm = Scene {
        shear_rate: 1e-4,
        strain: 0.3,
        ..base.clone()
    };
    let mut sim = Simulation::new(&warm.resolve().unwrap()).unwrap();
    sim.run().unwrap();
    let start = sim.configuration();
    println!(
        "{dissipation:?}, phi {phi}, N {}: {window} strain measured after {transient} at the rate, from a warm \
         start (0.3 strain at 1e-4)",
        start.x.len()
    );
    println!(
        "{:>8} {:>6} {:>7} {:>6} {:>7} {:>7} {:>8} {:>8} {:>7} {:>7} {:>8} {:>10} {:>9}",
        "rate",
        "tol",
        "steps",
        "rej",
        "h_mean",
        "h_med",
        "h_onset",
        "h_quiet",
        "onset%",
        "rej@on%",
        "onset/t",
        "stg/strain",
        "vs_euler"
    );
    // Forward Euler as the control: its contact changes per b/k, step by step at a fixed Δt
    // (a change that lives shorter than one step is missed at any Δt; a smaller Δt sees more).
    // Mean field's Euler bound is 0.15 b/k (the full model's 1.3): a tenth of the steps.
    let unit = if dissipation == Dissipation::MeanField {
        0.1
    } else {
        1.0
    };
    for (rate, dt) in [(1e-6, unit), (1e-6, 0.25 * unit), (1e-7, unit)] {
        let scene = Scene {
            shear_rate: rate,
            integrator: Integrator::Euler,
            dt: Some(dt),
            ..base.clone()
        };
        let mut sim = settled(&scene, &start, transient, window);
        let mut before = pairs(&sim);
        let (mut changed, mut steps) = (0u64, 0u64);
        // How often each pair was made or broken: a pair a shear flow brings into contact
        // changes once or twice; one that chatters on δ = 0 changes again and again.
        let mut toggles: std::collections::HashMap<(u32, u32), u64> = Default::default();
        while !sim.is_finished() {
            sim.step().unwrap();
            let after = pairs(&sim);
            changed += u64::from(after != before);
            for p in after.symmetric_difference(&before) {
                *toggles.entry(*p).or_default() += 1;
            }
            steps += 1;
            before = after;
        }
        let mut per_pair: Vec<u64> = toggles.values().copied().collect();
        per_pair.sort_unstable_by(|a, b| b.cmp(a));
        let total: u64 = per_pair.iter().sum();
        let top: u64 = per_pair.iter().take(per_pair.len().div_ceil(10)).sum();
        println!(
            "euler {rate:e} dt {dt}: {steps} steps, {:.1} % with a contact change, {:.4} per b/k; \
             {total} makes/breaks by {} pairs, the busiest tenth made {:.0} % of them (max {} by one pair)",
            100.0 * changed as f64 / steps as f64,
            changed as f64 / (steps as f64 * dt),
            per_pair.len(),
            100.0 * top as f64 / total.max(1) as f64,
            per_pair.first().copied().unwrap_or(0),
        );
    }
    for (rate, tol) in [
        (1e-5, 0.3),
        (1e-6, 0.3),
        (1e-7, 0.3),
        (1e-6, 0.1),
        (1e-6, 1.0),
    ] {
        let scene = Scene {
            shear_rate: rate,
            dt_tol: Some(tol),
            ..base.clone()
        };
        let mut sim = settled(&scene, &start, transient, window);
        let (mut h_on, mut h_off) = (Vec::new(), Vec::new());
        let (mut rej_on, mut rej_off) = (0u64, 0u64);
        let mut before = pairs(&sim);
        let mut c0 = counts(&sim);
        let (a_first, s_first, t_first) = (c0.0, c0.3, sim.time());
        while !sim.is_finished() {
            let t = sim.time();
            sim.step().unwrap();
            if sim.is_finished() {
                break;
            }
            let c1 = counts(&sim);
            if c1.0 == c0.0 {
                continue;
            }
            let h = sim.time() - t;
            let after = pairs(&sim);
            let rejected = (c1.1 - c0.1) + (c1.2 - c0.2);
            if after != before {
                h_on.push(h);
                rej_on += rejected;
            } else {
                h_off.push(h);
                rej_off += rejected;
            }
            before = after;
            c0 = c1;
        }
        let steps = (c0.0 - a_first) as f64;
        let strain = rate * (sim.time() - t_first);
        let stages = (c0.3 - s_first) as f64;
        let h_all: Vec<f64> = h_on.iter().chain(&h_off).copied().collect();
        let mean = h_all.iter().sum::<f64>() / h_all.len() as f64;
        let onset = h_on.len() as f64 / h_all.len() as f64;
        let rej = rej_on + rej_off;
        println!(
            "{:>8.0e} {:>6} {:>7} {:>6} {:>7.2} {:>7.2} {:>8.2} {:>8.2} {:>7.1} {:>7.1} {:>8.4} {:>10.3e} {:>9.2}",
            rate,
            tol,
            steps,
            rej,
            mean,
            median(&mut h_all.clone()),
            median(&mut h_on),
            median(&mut h_off),
            100.0 * onset,
            if rej > 0 { 100.0 * rej_on as f64 / rej as f64 } else { f64::NAN },
            // Steps with a contact change per b/k: a shear-driven change rate scales with γ̇.
            h_on.len() as f64 * rate / strain,
            stages / strain,
            // Forward Euler at Δt = 1 makes one solve per b/k: 1/γ̇ per strain.
            (1.0 / rate) / (stages / strain),
        );
    }
}
