//! What a partial refactorization could save: per step of a job, the flops of the factor's
//! supernodes on the elimination paths of the contacts that changed, against a whole
//! factorization.
//!
//!     cargo run --release -p durian-core --example partial_refactor -- FINAL.json [DT] [STEPS]
//!
//! Starts a full-model job (φ from the file, γ̇ = 10⁻³, Δt = DT, default 1) from the
//! configuration, builds the velocity factor on its Verlet pattern (skin 0.6) once, then for
//! STEPS steps (default 20) diffs the contact set before and after each step and prints the
//! share of the factorization's flops, and of its supernodes, on the union of the changed
//! pairs' paths: what refactorizing only the affected subtree would at least redo.
use durian_core::contacts::{find_contacts, Contacts};
use durian_core::neighbours::VerletList;
use durian_core::solver::factor::Factor;
use durian_core::{Configuration, Dissipation, Integrator, Scene, Simulation, SolverKind};

fn pairs(sim: &Simulation) -> Vec<(u32, u32)> {
    let c = sim.contacts();
    let mut v: Vec<(u32, u32)> =
        c.i.iter()
            .zip(&c.j)
            .map(|(&i, &j)| (i.min(j), i.max(j)))
            .collect();
    v.sort_unstable();
    v
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let fail = |what: &str| -> ! {
        eprintln!("partial_refactor: {what}\nusage: partial_refactor FINAL.json [DT] [STEPS]  (DT > 0, default 1; STEPS ≥ 1, default 20)");
        std::process::exit(2)
    };
    let Some(path) = args.get(1) else {
        fail("no configuration file given")
    };
    let dt: f64 = match args.get(2).map(|s| s.parse::<f64>()) {
        None => 1.0,
        Some(Ok(d)) if d > 0.0 && d.is_finite() => d,
        Some(_) => fail("DT: allowed a number > 0"),
    };
    let steps: usize = match args.get(3).map(|s| s.parse::<usize>()) {
        None => 20,
        Some(Ok(s)) if s >= 1 => s,
        Some(_) => fail("STEPS: allowed an integer ≥ 1"),
    };
    let config =
        Configuration::load(std::path::Path::new(path)).unwrap_or_else(|e| fail(&e.to_string()));
    let area: f64 = config.r.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let scene = Scene {
        phi: area / (config.lx * config.ly),
        box_size: config.lx,
        shear_rate: 1e-3,
        // Long enough never to end within a measurement (10⁷ steps at Δt = 0.1), and short
        // enough for the job budget's count of samples (1.5·10⁵; 10⁶ strain was refused).
        strain: 1e3,
        dissipation: Dissipation::Durian,
        solver: SolverKind::Direct,
        integrator: Integrator::Euler,
        dt: Some(dt),
        ..Scene::default()
    };
    let mut sim =
        Simulation::from_configuration(&scene, &config).unwrap_or_else(|e| fail(&e.to_string()));
    sim.advance(1).unwrap_or_else(|e| fail(&e.to_string()));
    // The job's own numbering: radii follow its order when it re-numbered the file.
    let r: Vec<f64> = match sim.order() {
        [] => config.r.clone(),
        order => order.iter().map(|&k| config.r[k as usize]).collect(),
    };
    let n = r.len();
    let mut verlet = VerletList::new();
    verlet.rebuild(sim.lees_edwards_box(), sim.x(), sim.y(), &r, 0.6);
    // The factor's contacts must name pairs of its own Verlet list.
    let (mut contacts, mut fx, mut fy) = (Contacts::default(), vec![0.0; n], vec![0.0; n]);
    let (bx, x, y) = (sim.lees_edwards_box(), sim.x(), sim.y());
    find_contacts(
        bx,
        x,
        y,
        &r,
        1.0,
        |_| 1.0,
        &verlet,
        &mut contacts,
        &mut fx,
        &mut fy,
    );
    let mut factor = Factor::new(1);
    factor
        .factorize(&verlet, &vec![1e-6; n], &contacts, &[])
        .unwrap_or_else(|e| fail(&e.to_string()));
    let (total, _) = factor.flop_estimates();
    let (mut shares, mut node_shares, mut changes) = (Vec::new(), Vec::new(), Vec::new());
    let mut before = pairs(&sim);
    for _ in 0..steps {
        sim.advance(1).unwrap_or_else(|e| fail(&e.to_string()));
        let after = pairs(&sim);
        let (mut ci, mut cj) = (Vec::new(), Vec::new());
        let (mut a, mut b) = (0, 0);
        while a < before.len() || b < after.len() {
            let (pa, pb) = (before.get(a).copied(), after.get(b).copied());
            let changed = match (pa, pb) {
                (Some(x), Some(y)) if x == y => {
                    a += 1;
                    b += 1;
                    None
                }
                (Some(x), Some(y)) if x < y => {
                    a += 1;
                    Some(x)
                }
                (Some(x), None) => {
                    a += 1;
                    Some(x)
                }
                (_, Some(y)) => {
                    b += 1;
                    Some(y)
                }
                (None, None) => unreachable!(),
            };
            if let Some((i, j)) = changed {
                ci.push(i);
                cj.push(j);
            }
        }
        let (f, on, all) = factor.path_union_flops(&ci, &cj);
        shares.push(f / total);
        node_shares.push(on as f64 / all as f64);
        changes.push(ci.len() as f64);
        before = after;
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[0], v[v.len() - 1])
    };
    let (c, c0, c1) = median(&mut changes);
    let (s, s0, s1) = median(&mut shares);
    let (q, q0, q1) = median(&mut node_shares);
    println!(
        "N = {n}, dt = {dt}, {steps} steps: changed contacts per step {c} ({c0}–{c1}); \
         flops on their paths {:.1} % ({:.1}–{:.1}) of a factorization ({total:.3e}); \
         supernodes on them {:.1} % ({:.1}–{:.1})",
        100.0 * s,
        100.0 * s0,
        100.0 * s1,
        100.0 * q,
        100.0 * q0,
        100.0 * q1
    );
}
