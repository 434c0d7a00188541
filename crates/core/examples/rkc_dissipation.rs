//! Does an `rkc` state carry stiff residual velocities? From a sheared start (`final.json` of a
//! run at the same φ), runs `rkc` step by step and, at every `EVERY`-th accepted state (default 5; 25× that for Euler), relaxes a
//! copy of that state with forward Euler at Δt = 0.05 (far inside its bound) for τ = 1, 3 and
//! 10 b/k, and compares the dissipation rate D and each contact's |Δv| before and after. In an
//! exact trajectory the stiff modes are slaved to the slow ones, so a short relaxation changes
//! D by O(τ/slow time) only; a residual left in stiff modes relaxes within ~b/k and takes its
//! large velocities with it. The same is done from forward-Euler (Δt = 1) states as the control.
//!
//! `cargo run --release -p durian-core --example rkc_dissipation -- START.json PHI RATE STRAIN
//! TOL [EVERY]`
//!
//! With `steps DT` instead of EVERY it checks the quadrature of each accepted step instead:
//! from every accepted state, forward Euler at Δt = DT over that step's length h gives the
//! dissipation of the exact trajectory from that state, against which the trapezoid of D at
//! the step's ends and the chord rule the record uses (the record's own increments) are summed.
//! RATE 0 relaxes for STRAIN b/k instead. `DT_MAX` sets the longest rkc step.

use durian_core::{Configuration, Integrator, Scene, Simulation};
use std::collections::HashMap;

/// D = Σ_q b_q|Δv_q|² + Σ_i εb|u_i|² at the simulation's current contacts and velocities, and
/// |Δv| per contact keyed by its pair.
fn dissipation(sim: &Simulation) -> (f64, HashMap<(u32, u32), f64>) {
    let c = sim.contacts();
    let u = sim.velocities();
    let n = u.len() / 2;
    let s = &sim.scene().scene;
    let gd = s.shear_rate;
    let mut d = 0.0;
    let mut dv = HashMap::with_capacity(c.len());
    for q in 0..c.len() {
        let (i, j) = (c.i[q] as usize, c.j[q] as usize);
        let dvx = u[j] - u[i];
        let dvy = u[n + j] - u[n + i] + gd * c.rx[q];
        let m2 = dvx * dvx + dvy * dvy;
        d += c.b[q] * m2;
        dv.insert((c.i[q], c.j[q]), m2.sqrt());
    }
    for i in 0..n {
        d += s.epsilon * s.b * (u[i] * u[i] + u[n + i] * u[n + i]);
    }
    (d, dv)
}

/// What relaxing a state for τ gave: D and per-contact |Δv| at the relaxed state, and ∫D dt
/// over the relaxation with the time it covers (the energy record's).
type Relaxed = (f64, HashMap<(u32, u32), f64>, f64, f64);

/// The state of `sim` relaxed by forward Euler at Δt = 0.05 for each time in `taus` (b/k):
/// D and the per-contact |Δv| at each, after solving the velocities at the relaxed positions.
fn relax(sim: &Simulation, taus: &[f64]) -> Vec<Relaxed> {
    let s = &sim.scene().scene;
    let scene = Scene {
        integrator: Integrator::Euler,
        dt: Some(0.05),
        dt_tol: None,
        dt_max: None,
        strain: 1.0,
        ..s.clone()
    };
    let mut e = Simulation::from_configuration(&scene, &sim.configuration()).unwrap();
    let mut out = Vec::new();
    let mut done = 0u64;
    for &tau in taus {
        let steps = (tau / 0.05).round() as u64;
        e.advance(steps - done).unwrap();
        done = steps;
        let rec = e.energy_record().unwrap();
        let covered = (rec.evaluations - 1) as f64 * 0.05;
        e.compute_velocities().unwrap();
        let (d, dv) = dissipation(&e);
        out.push((d, dv, rec.dissipated, covered));
    }
    out
}

/// A relaxed state waiting for its weight: the step before it, D and |Δv| there, relaxations.
type Pending = (f64, f64, HashMap<(u32, u32), f64>, Vec<Relaxed>);

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let start = Configuration::load(std::path::Path::new(&a[1])).unwrap();
    let (phi, rate, strain, tol): (f64, f64, f64, f64) = (
        a[2].parse().unwrap(),
        a[3].parse().unwrap(),
        a[4].parse().unwrap(),
        a[5].parse().unwrap(),
    );
    if a.get(6).map(String::as_str) == Some("steps") {
        let fine = a.get(7).map_or(0.05, |v| v.parse().unwrap());
        return step_quadrature(&start, phi, rate, strain, tol, fine);
    }
    let every: u64 = a.get(6).map_or(5, |v| v.parse().unwrap());
    let taus = [1.0, 3.0, 10.0];
    for (name, integrator, dt, dt_tol) in [
        ("rkc", Integrator::Rkc, None, Some(tol)),
        ("euler", Integrator::Euler, Some(1.0), None),
    ] {
        let scene = Scene {
            phi,
            shear_rate: rate,
            strain,
            integrator,
            dt,
            dt_tol,
            ..Scene::default()
        };
        let mut sim = Simulation::from_configuration(&scene, &start).unwrap();
        // Euler takes ~50× more steps over the same strain: relax as many of its states.
        let stride = if name == "euler" { 25 * every } else { every };
        let mut sums = vec![Sums::default(); taus.len()];
        let mut states = 0;
        // The last relaxed state, booked once the step after it (and so its weight) is known.
        let mut pending: Option<Pending> = None;
        let mut t_prev = sim.time();
        let mut h_sum = 0.0;
        let mut k = 0u64;
        while !sim.is_finished() {
            sim.advance(1).unwrap();
            k += 1;
            let t = sim.time();
            h_sum += t - t_prev;
            if let Some((h_before, d0, dv0, relaxed)) = pending.take() {
                accumulate(&mut sums, 0.5 * (h_before + t - t_prev), d0, &dv0, &relaxed);
            }
            let h_before = t - t_prev;
            t_prev = t;
            if !k.is_multiple_of(stride) || sim.is_finished() {
                continue;
            }
            if name == "euler" {
                // Euler's velocities are those of the step's start; solve at the state itself.
                let scene = Scene {
                    dt: Some(0.05),
                    strain: 1.0,
                    ..sim.scene().scene.clone()
                };
                let mut at = Simulation::from_configuration(&scene, &sim.configuration()).unwrap();
                at.compute_velocities().unwrap();
                let (d0, dv0) = dissipation(&at);
                pending = Some((h_before, d0, dv0, relax(&at, &taus)));
            } else {
                let (d0, dv0) = dissipation(&sim);
                pending = Some((h_before, d0, dv0, relax(&sim, &taus)));
            }
            states += 1;
        }
        println!(
            "{name}: {k} steps, mean step {:.2} b/k, {states} states relaxed",
            h_sum / k as f64
        );
        for (tau, s) in taus.iter().zip(&sums) {
            println!(
                "  tau = {tau:>4}: time-weighted <D> at the states {:.4e}, relaxed {:.4e} \
                 (ratio {:.3}); contacts with |dv| changed > 2x: {:.3} of {}",
                s.before / s.weight,
                s.after / s.weight,
                s.before / s.after,
                s.changed as f64 / s.compared as f64,
                s.compared
            );
            // What the trapezoid books for the excess, h·(D_state − D_relaxed), against what
            // the relaxation really dissipates beyond the relaxed state's rate.
            println!(
                "             excess booked h*(D - D_relaxed) {:.4e}, dissipated relaxing it \
                 {:.4e} (ratio {:.1}; mean h*k/b {:.1})",
                s.booked / states as f64,
                s.shed / states as f64,
                s.booked / s.shed,
                s.weight / states as f64
            );
        }
    }
}

/// Sums over the relaxed states for one τ.
#[derive(Clone, Default)]
struct Sums {
    /// Σ w, Σ w·D at the state, Σ w·D relaxed (w: the state's share of time, its two half-steps).
    weight: f64,
    before: f64,
    after: f64,
    /// Σ w·(D − D_relaxed), and Σ (∫D dt while relaxing − its time × D_relaxed).
    booked: f64,
    shed: f64,
    /// Contacts found at both, and those whose |Δv| changed by more than 2×.
    compared: usize,
    changed: usize,
}

fn accumulate(
    sums: &mut [Sums],
    w: f64,
    d0: f64,
    dv0: &HashMap<(u32, u32), f64>,
    relaxed: &[Relaxed],
) {
    for (s, (d1, dv1, q, covered)) in sums.iter_mut().zip(relaxed) {
        s.weight += w;
        s.before += w * d0;
        s.after += w * d1;
        s.booked += w * (d0 - d1);
        s.shed += q - covered * d1;
        for (key, a) in dv0 {
            if let Some(b) = dv1.get(key) {
                s.compared += 1;
                if a / b > 2.0 || b / a > 2.0 {
                    s.changed += 1;
                }
            }
        }
    }
}

/// Sums over the run of ∫D dt per accepted `rkc` step: the trapezoid of D at its ends, the
/// record's (chord) increments, and forward Euler at Δt = `fine` from the step's start state
/// over the same length (the exact trajectory from there, to Euler's error at `fine`).
fn step_quadrature(start: &Configuration, phi: f64, rate: f64, strain: f64, tol: f64, fine: f64) {
    // RATE 0: a relaxation for STRAIN b/k.
    let scene = Scene {
        phi,
        shear_rate: rate,
        strain: if rate > 0.0 { strain } else { 1.0 },
        duration: (rate == 0.0).then_some(strain),
        integrator: Integrator::Rkc,
        dt_tol: Some(tol),
        // DT_MAX: the longest step (the scene's default 10⁻³/γ̇ otherwise).
        dt_max: std::env::var("DT_MAX")
            .ok()
            .map(|v| v.parse().expect("DT_MAX")),
        ..Scene::default()
    };
    let mut sim = Simulation::from_configuration(&scene, start).unwrap();
    let (mut trap, mut chord, mut exact, mut w_exact, mut de_exact) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut steps = 0u64;
    // The same sums by step length: [0, 2), [2, 5), [5, 20), ≥ 20 b/k.
    let edges = [2.0, 5.0, 20.0];
    let mut bins = [(0u64, 0.0, 0.0, 0.0); 4];
    // The record books a step at the next step's start: step 0 first, so D there is needed.
    sim.advance(1).unwrap();
    let mut q_before = sim.energy_record().unwrap().dissipated;
    while !sim.is_finished() {
        let t0 = sim.time();
        let config = sim.configuration();
        let (d0, _) = dissipation(&sim);
        sim.advance(1).unwrap();
        if sim.is_finished() {
            break;
        }
        let h = sim.time() - t0;
        let (d1, _) = dissipation(&sim);
        // This advance evaluated the state the previous step reached: its increment is the
        // previous step's; booked one step late, summed over the same steps below.
        let q = sim.energy_record().unwrap().dissipated;
        // (The previous step's increment: binned with this step's h, close to it.)
        let chord_prev = q_before;
        chord += q - q_before;
        q_before = q;
        trap += 0.5 * h * (d0 + d1);
        let m = (h / fine).ceil() as u64;
        let e_scene = Scene {
            integrator: Integrator::Euler,
            dt: Some(h / m as f64),
            dt_tol: None,
            dt_max: None,
            strain: 1.0,
            duration: (rate == 0.0).then_some(1e6),
            ..sim.scene().scene.clone()
        };
        let mut e = Simulation::from_configuration(&e_scene, &config).unwrap();
        // m steps, and the state they reach evaluated by one more: the record then covers h.
        e.advance(m + 1).unwrap();
        let rec = e.energy_record().unwrap();
        exact += rec.dissipated;
        let bin = &mut bins[edges.iter().filter(|&&e| h >= e).count()];
        *bin = (
            bin.0 + 1,
            bin.1 + 0.5 * h * (d0 + d1),
            bin.2 + (q - chord_prev),
            bin.3 + rec.dissipated,
        );
        w_exact += rec.work_in;
        de_exact += rec.e_end - rec.e_start;
        steps += 1;
    }
    let e = sim.energy_record().unwrap();
    println!(
        "{steps} steps of rkc at dt_tol = {tol} (mean h {:.2} b/k); sum of dissipation per step: \
         trapezoid of D at the ends {trap:.5e}, chord (the record's) {chord:.5e}, Euler at \
         {fine} from each start {exact:.5e} (its W {w_exact:.5e}, dE {de_exact:.5e}); \
         the rkc record: W {:.5e}, Q {:.5e}, dE {:.5e}, r {:.3e}",
        (sim.time() - 0.0) / sim.progress().step as f64,
        e.work_in,
        e.dissipated,
        e.e_end - e.e_start,
        e.residual.unwrap()
    );
    for (k, (m, t, c, x)) in bins.iter().enumerate() {
        if *m > 0 {
            println!(
                "  h in bin {k} (edges {edges:?}): {m} steps, trapezoid/exact {:.4}, \
                 chord/exact {:.4}",
                t / x,
                c / x
            );
        }
    }
}
