//! Runs `STEPS` steps of one benchmark variant, for profilers (perf, callgrind):
//! `cargo run --release -p durian-core --example profile_step -- durian_direct 75 2000 [WARMUP]`
//! (WARMUP sheared steps before timing, default 300). With `DURIAN_PROFILE_CACHE=DIR` the
//! warmed-up configuration is saved to (or, when present, loaded from) `DIR/<variant>_<box>.json`,
//! so repeated runs at large N skip the random start's relaxation and the warm-up.

use durian_core::{Configuration, Dissipation, Integrator, Scene, Simulation, SolverKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let variant = args.get(1).map(String::as_str).unwrap_or("durian_direct");
    let box_size: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(75.0);
    let steps: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let warmup: u64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(300);
    let (dissipation, solver, integrator) = match variant {
        "mean_field" => (
            Dissipation::MeanField,
            SolverKind::Direct,
            Integrator::Euler,
        ),
        "durian_cg" => (Dissipation::Durian, SolverKind::Cg, Integrator::Euler),
        "durian_implicit_cg" => (Dissipation::Durian, SolverKind::Cg, Integrator::Implicit),
        "durian_implicit_direct" => (
            Dissipation::Durian,
            SolverKind::Direct,
            Integrator::Implicit,
        ),
        _ => (Dissipation::Durian, SolverKind::Direct, Integrator::Euler),
    };
    let scene = Scene {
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
        dt: std::env::var("DT")
            .ok()
            .map(|v| v.parse().expect("DT: a time step")),
        ..Scene::default()
    };
    let cache = std::env::var_os("DURIAN_PROFILE_CACHE")
        .map(|d| std::path::PathBuf::from(d).join(format!("{variant}_{box_size}.json")));
    let mut sim = match &cache {
        Some(path) if path.exists() => {
            let config = Configuration::load(path).unwrap();
            Simulation::from_configuration(&scene, &config).unwrap()
        }
        _ => {
            let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
            sim.advance(warmup).unwrap();
            if let Some(path) = &cache {
                sim.configuration().save(path).unwrap();
            }
            sim
        }
    };
    // Past the epoch rebuild at step 0 of a loaded configuration.
    sim.advance(2).unwrap();
    let before = sim.summary();
    sim.advance(steps).unwrap();
    let s = sim.summary();
    println!(
        "{variant} N={} {:.1} us/step (solve {:.1}, contacts {:.1}) factorizations {} analyses {} fallbacks {} updates max {} updates/step {:.2} cg {} residual max {:.1e}",
        sim.x().len(),
        1e6 * (s.wall_seconds - before.wall_seconds) / steps as f64,
        1e6 * (s.timings.solve - before.timings.solve) / steps as f64,
        1e6 * (s.timings.contacts - before.timings.contacts) / steps as f64,
        s.solver.factorizations - before.solver.factorizations,
        s.solver.analyses - before.solver.analyses,
        s.solver.fallbacks - before.solver.fallbacks,
        s.solver.factor_updates_max,
        (s.solver.factor_updates - before.solver.factor_updates) as f64 / steps as f64,
        s.solver.cg_iterations - before.solver.cg_iterations,
        s.solver.residual_max
    );
}
