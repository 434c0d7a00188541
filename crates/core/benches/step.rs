//! One step of each model and solver at N ≈ 10³, 10⁴, 10⁵ (φ = 0.85, γ̇ = 10⁻³, Δt = 0.1 or `DT`),
//! timed after a sheared transient; setup is outside the timed loop.
//!
//! `cargo bench -p durian-core --bench step` (all sizes; `DURIAN_BENCH_MAX_N=20000` to skip 10⁵).
//! Stage breakdown: `cargo bench -p durian-core --bench step -- --stages`.

use criterion::{criterion_group, BenchmarkId, Criterion};
use durian_core::{Dissipation, Integrator, Scene, Simulation, SolverKind};
use std::time::Duration;

fn scene(
    box_size: f64,
    dissipation: Dissipation,
    solver: SolverKind,
    integrator: Integrator,
) -> Scene {
    Scene {
        phi: 0.85,
        box_size,
        shear_rate: 1e-3,
        // Long enough never to end within a measurement (10⁷ steps at Δt = 0.1), and short
        // enough for the job budget's count of samples (1.5·10⁵; 10⁶ strain was refused).
        strain: 1e3,
        dissipation,
        solver,
        integrator,
        cg_tol: (solver == SolverKind::Cg).then_some(1e-10),
        // The benchmark's fixed step, comparable across changes of the default rule (which
        // gives Δt = 1 here); DT overrides it.
        dt: Some(std::env::var("DT").map_or(0.1, |v| v.parse().expect("DT: a time step"))),
        ..Scene::default()
    }
}

fn variants() -> Vec<(&'static str, Dissipation, SolverKind, Integrator)> {
    vec![
        (
            "mean_field",
            Dissipation::MeanField,
            SolverKind::Direct,
            Integrator::Euler,
        ),
        (
            "durian_direct",
            Dissipation::Durian,
            SolverKind::Direct,
            Integrator::Euler,
        ),
        (
            "durian_cg",
            Dissipation::Durian,
            SolverKind::Cg,
            Integrator::Euler,
        ),
        (
            "durian_implicit_cg",
            Dissipation::Durian,
            SolverKind::Cg,
            Integrator::Implicit,
        ),
    ]
}

fn sizes() -> Vec<f64> {
    let max_n: f64 = std::env::var("DURIAN_BENCH_MAX_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2e5);
    [75.0, 237.0, 750.0]
        .into_iter()
        .filter(|l| 0.85 * l * l / 4.65 <= max_n)
        .collect()
}

fn warmed(s: &Scene, steps: u64) -> Simulation {
    let mut sim = Simulation::new(&s.resolve().unwrap()).unwrap();
    sim.advance(steps).unwrap();
    sim
}

fn bench_step(c: &mut Criterion) {
    for l in sizes() {
        let mut g = c.benchmark_group(format!("step_L{l}"));
        let big = l > 500.0;
        g.sample_size(if big { 10 } else { 30 });
        g.measurement_time(Duration::from_secs(if big { 20 } else { 5 }));
        for (name, d, solver, integ) in variants() {
            if big && integ == Integrator::Implicit {
                continue;
            }
            let mut sim = warmed(&scene(l, d, solver, integ), if big { 100 } else { 1000 });
            let n = sim.x().len();
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| sim.step().unwrap())
            });
        }
        g.finish();
    }
}

/// Prints per-stage microseconds per step from the run's own counters.
fn stages() {
    for l in sizes() {
        for (name, d, solver, integ) in variants() {
            if l > 500.0 && integ == Integrator::Implicit {
                continue; // seconds per step at 10⁵: not yet tuned (README, "Known limitations")
            }
            let mut sim = warmed(&scene(l, d, solver, integ), 300);
            let before = sim.summary();
            let steps = if l > 500.0 { 100 } else { 2000 };
            sim.advance(steps).unwrap();
            let s = sim.summary();
            let per = |a: f64, b: f64| 1e6 * (a - b) / steps as f64;
            println!(
                "N={:6} pairs {:6} contacts {:6} {name:20} total {:8.1} us | neighbours {:6.1} contacts {:6.1} solve {:7.1} measure {:5.1} integrate {:5.1} | factorizations/step {:.3} updates max {} cg it/step {:.2}",
                sim.x().len(),
                sim.verlet_pairs(),
                sim.contacts().len(),
                per(s.wall_seconds, before.wall_seconds),
                per(s.timings.neighbours, before.timings.neighbours),
                per(s.timings.contacts, before.timings.contacts),
                per(s.timings.solve, before.timings.solve),
                per(s.timings.measure, before.timings.measure),
                per(s.timings.integrate, before.timings.integrate),
                (s.solver.factorizations - before.solver.factorizations) as f64 / steps as f64,
                s.solver.factor_updates_max,
                (s.solver.cg_iterations - before.solver.cg_iterations) as f64 / steps as f64,
            );
        }
    }
}

/// What each measurement costs: one call of each on a warmed N ≈ 1000 state, and a whole step
/// with every optional measurement off versus on at the thesis' interval (2/3 % strain).
fn bench_measurements(c: &mut Criterion) {
    let mut g = c.benchmark_group("measurements_N1028");
    g.sample_size(30);
    g.measurement_time(Duration::from_secs(4));
    let base = scene(
        75.0,
        Dissipation::Durian,
        SolverKind::Direct,
        Integrator::Euler,
    );
    let mut sim = warmed(&base, 1000);
    sim.compute_velocities().unwrap();
    g.bench_function("stress_contacts_energy_sample", |b| {
        b.iter(|| sim.measure())
    });
    let n = sim.x().len();
    let (lx, ly) = (sim.lees_edwards_box().lx, sim.lees_edwards_box().ly);
    let mut corr = durian_core::observe::Correlation::new(2.0, 0.25, ly);
    let (x, y, u) = (
        sim.x().to_vec(),
        sim.y().to_vec(),
        sim.velocities().to_vec(),
    );
    g.bench_function("corr_accumulate", |b| {
        b.iter(|| corr.accumulate(&x, &y, &u[..n], lx, ly))
    });
    let mut dv = durian_core::observe::DvHistogram::new(1e-9, 10.0, 10);
    let contacts = sim.contacts().clone();
    g.bench_function("dv_accumulate", |b| {
        b.iter(|| dv.accumulate(&contacts, &u[..n], &u[n..], 1e-3))
    });
    g.bench_function("configuration_snapshot", |b| b.iter(|| sim.configuration()));
    let every = 2.0 / 300.0;
    for (name, on) in [
        ("step_measurements_off", false),
        ("step_measurements_on", true),
    ] {
        let s = if on {
            Scene {
                corr_every: Some(every),
                dv_every: Some(every),
                ..base.clone()
            }
        } else {
            base.clone()
        };
        let mut sim = warmed(&s, 1000);
        g.bench_function(name, |b| b.iter(|| sim.step().unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench_step, bench_measurements);

fn main() {
    if std::env::args().any(|a| a == "--stages") {
        stages();
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
