//! The energy balance of a run (`summary.json`'s `energy`): exact where the flow is affine,
//! small and growing with Δt for forward Euler on a sheared packing, clearly violated by a step
//! beyond the stability bound, checkpointed so a resumed job reports the same bits, and absent
//! (never invented) after resuming a checkpoint that predates it.

use durian_core::config::{Configuration, FORMAT};
use durian_core::{Dissipation, Integrator, Scene, Simulation, EPOCH};

/// Columns of bubbles along y, each a periodic chain overlapping by 0.1 (so E > 0), 3 apart in
/// x so no column touches another: under shear every column slides rigidly with γ̇x, the
/// affine flow, and no contact changes.
fn columns() -> Configuration {
    let (cols, rows, dy) = (6, 10, 1.9);
    let mut c = Configuration {
        format: FORMAT.into(),
        lx: 3.0 * cols as f64,
        ly: dy * rows as f64,
        strain: 0.0,
        offset: 0.0,
        x: vec![],
        y: vec![],
        r: vec![],
        vx: vec![],
        vy: vec![],
    };
    for a in 0..cols {
        for b in 0..rows {
            c.x.push(1.5 + 3.0 * a as f64);
            c.y.push(0.5 + dy * b as f64);
            c.r.push(1.0);
        }
    }
    c
}

#[test]
fn an_affine_flow_balances_exactly() {
    for dissipation in [Dissipation::Durian, Dissipation::MeanField] {
        let s = Scene {
            dissipation,
            shear_rate: 1e-2,
            strain: 0.5,
            dt: Some(0.1),
            ..Scene::default()
        };
        let mut sim = Simulation::from_configuration(&s, &columns()).unwrap();
        sim.run().unwrap();
        let e = sim.energy_record().expect("a fresh run keeps the record");
        // 60 contacts at δ = 0.1: E = 60·0.1²/2. No bond has an x component, so the boundary
        // does no work and nothing slides: W, Q and ΔE vanish up to rounding of E's size.
        assert!((e.e_start - 0.3).abs() < 1e-12, "{e:?}");
        assert!(e.evaluations > 400, "{e:?}");
        let tiny = 1e-12 * e.e_start;
        assert!(e.work_in.abs() <= tiny, "{dissipation:?}: {e:?}");
        assert!(e.dissipated.abs() <= tiny, "{dissipation:?}: {e:?}");
        assert!(
            (e.e_end - e.e_start).abs() <= tiny,
            "{dissipation:?}: {e:?}"
        );
    }
}

/// N = 128 at φ = 0.85, γ̇ = 10⁻², one strain unit of forward Euler at `dt` (`force` above the
/// scene's bound).
fn packing(dt: f64) -> Scene {
    Scene {
        phi: 0.85,
        n: Some(128),
        shear_rate: 1e-2,
        strain: 1.0,
        integrator: Integrator::Euler,
        dt: Some(dt),
        force: dt > 1.0,
        seed: 7,
        ..Scene::default()
    }
}

fn residual(scene: &Scene) -> (f64, f64) {
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    sim.run().unwrap();
    let e = sim.energy_record().unwrap();
    (e.residual.unwrap(), e.identity_residual_max.unwrap())
}

#[test]
fn forward_euler_balances_energy_to_its_step_error() {
    // An independent implementation (rectangle rule, P and D at each step's start) measured
    // r = 2e-5, −1.0e-4, −4.5e-3 at Δt = 0.1, 0.3, 1 on such a packing; the error of forward
    // Euler's trajectory is first order, so |r| grows roughly like Δt (here with the trapezoid
    // rule, whose own error is second order). Bounds: 10× the reference at each Δt, and
    // growth with Δt.
    let r: Vec<(f64, f64)> = [0.1, 0.3, 1.0]
        .iter()
        .map(|&dt| residual(&packing(dt)))
        .collect();
    eprintln!("r(dt = 0.1, 0.3, 1) = {r:?}");
    for (dt, (res, identity), bound) in [(0.1, r[0], 3e-4), (0.3, r[1], 1e-3), (1.0, r[2], 5e-2)] {
        assert!(res.abs() < bound, "dt {dt}: r = {res:e}");
        // Every step's velocities balance the forces: P = D + dE/dt to rounding.
        assert!(identity < 1e-10, "dt {dt}: identity residual {identity:e}");
    }
    assert!(r[2].0.abs() > r[1].0.abs(), "{r:?}");
    assert!(r[2].0.abs() > 3.0 * r[0].0.abs(), "{r:?}");
}

#[test]
fn a_step_beyond_the_stability_bound_breaks_the_balance() {
    // Δt = 1.5 with `force`: stable in the linear bound (2) but contacts opening and closing
    // make it oscillate; the balance is off by far more than at Δt = 1.
    let scene = packing(1.5);
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    let outcome = sim.run();
    let e = sim.energy_record().unwrap();
    let (ok, _) = residual(&packing(1.0));
    let r = e.residual.unwrap();
    eprintln!("dt = 1.5: {outcome:?}, r = {r:e} (dt = 1: {ok:e})");
    assert!(
        r.abs() > 0.05 && r.abs() > 10.0 * ok.abs(),
        "r = {r:e}, at dt 1: {ok:e}"
    );
}

#[test]
fn the_energy_record_resumes_bit_identically_and_is_absent_after_an_old_checkpoint() {
    for integrator in [Integrator::Euler, Integrator::Rkc] {
        let s = Scene {
            integrator,
            // rkc's steps are at most 1e-3/γ̇ = 0.1 here: both outlast two boundaries.
            strain: 0.8,
            dt: (integrator == Integrator::Euler).then_some(0.1),
            ..packing(0.1)
        };
        let r = s.resolve().unwrap();
        let mut straight = Simulation::new(&r).unwrap();
        straight.run().unwrap();
        let mut sim = Simulation::new(&r).unwrap();
        sim.advance(EPOCH + 3).unwrap();
        sim.advance_to_boundary().unwrap();
        assert!(
            !sim.is_finished(),
            "{integrator:?}: the run must outlast a boundary"
        );
        let text = serde_json::to_string(&sim.checkpoint()).unwrap();
        let mut resumed =
            Simulation::from_checkpoint(&r, serde_json::from_str(&text).unwrap()).unwrap();
        resumed.run().unwrap();
        let (a, b) = (straight.energy_record(), resumed.energy_record());
        assert!(a.is_some());
        assert_eq!(a, b, "{integrator:?}: resumed energy record differs");
        // A checkpoint of an earlier version has no accumulators: the resumed job runs the
        // same trajectory and reports no energy record (null in summary.json).
        let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(old.as_object_mut().unwrap().remove("energy").is_some());
        let mut legacy =
            Simulation::from_checkpoint(&r, serde_json::from_value(old).unwrap()).unwrap();
        legacy.run().unwrap();
        assert_eq!(legacy.samples(), straight.samples());
        assert_eq!(legacy.energy_record(), None);
        let summary = serde_json::to_value(legacy.summary()).unwrap();
        assert_eq!(summary["energy"], serde_json::Value::Null);
        let summary = serde_json::to_value(straight.summary()).unwrap();
        assert!(summary["energy"]["residual"].is_f64(), "{summary}");
    }
}

#[test]
fn an_extended_job_reports_the_energy_record_of_a_run_from_scratch() {
    // A longer job continues from the shorter one's last boundary state, accumulators included.
    let long = Scene {
        strain: 0.8,
        ..packing(0.1)
    }
    .resolve()
    .unwrap();
    let short = Scene {
        strain: 0.6,
        ..packing(0.1)
    }
    .resolve()
    .unwrap();
    let mut straight = Simulation::new(&long).unwrap();
    straight.run().unwrap();
    let mut parent = Simulation::new(&short).unwrap();
    let boundary = parent.last_boundary_step().unwrap();
    assert!(boundary >= EPOCH);
    parent.advance(boundary).unwrap();
    let mut child = Simulation::extend_from(&long, parent.checkpoint()).unwrap();
    child.run().unwrap();
    assert!(straight.energy_record().is_some());
    assert_eq!(child.energy_record(), straight.energy_record());
}

#[test]
fn every_model_and_integrator_satisfies_the_instantaneous_identity() {
    // P = D + dE/dt needs only the force balance of the step's velocities, so it holds to
    // rounding for every dissipation model and every integrator that solves it at the step's
    // start state; `implicit` does not (its velocities balance the linearized end-of-step
    // forces), and the record says so by a residual of order Δt·k/b.
    let base = Scene {
        strain: 0.05,
        shear_rate: 1e-3,
        ..packing(0.3)
    };
    let cases = [
        (Dissipation::Durian, Integrator::Euler, None),
        (Dissipation::MeanField, Integrator::Euler, Some(0.1)),
        (Dissipation::Overlap, Integrator::Euler, None),
        (Dissipation::Durian, Integrator::Rkc, None),
        (Dissipation::Durian, Integrator::AdaptiveImplicit, None),
    ];
    for (dissipation, integrator, dt) in cases {
        let s = Scene {
            dissipation,
            integrator,
            dt: if integrator.is_adaptive() {
                None
            } else {
                dt.or(Some(0.3))
            },
            force: false,
            ..base.clone()
        };
        let mut sim = Simulation::new(&s.resolve().unwrap()).unwrap();
        sim.run().unwrap();
        let e = sim.energy_record().unwrap();
        let id = e.identity_residual_max.unwrap();
        assert!(id < 1e-10, "{dissipation:?} {integrator:?}: {id:e}");
    }
    let s = Scene {
        integrator: Integrator::Implicit,
        dt: Some(1.0),
        ..base
    };
    let mut sim = Simulation::new(&s.resolve().unwrap()).unwrap();
    sim.run().unwrap();
    let id = sim.energy_record().unwrap().identity_residual_max.unwrap();
    assert!(id > 1e-4, "implicit: {id:e}");
}

#[test]
fn rkc_balances_energy_at_its_long_steps() {
    // At γ̇ = 10⁻⁵ `rkc` takes steps of tens of b/k, and each accepted state keeps a small
    // displacement in stiff contact modes whose relaxation velocities (~k·δ/b) an exact
    // trajectory sheds within ~b/k. The trapezoid of D at the step ends booked them for the
    // whole step: r = −0.40 at dt_tol = 0.3 on N = 400 (docs/accuracy.md), −0.37 here (105
    // steps of 48 b/k on average; +4.1e-3 with the chord rule, so the bound has room). The
    // chord rule leaves rkc's own stepping error. From a start sheared by
    // forward Euler (1 strain at γ̇ = 10⁻³, then 0.3 at 10⁻⁵), so that W sets the scale, not
    // the energy a random start or a drop in rate releases.
    let mut sim: Option<Simulation> = None;
    for (shear_rate, strain) in [(1e-3, 1.0), (1e-5, 0.3)] {
        let prep = Scene {
            phi: 0.87,
            strain,
            shear_rate,
            ..packing(1.0)
        };
        let mut next = match &sim {
            None => Simulation::new(&prep.resolve().unwrap()).unwrap(),
            Some(s) => Simulation::from_configuration(&prep, &s.configuration()).unwrap(),
        };
        next.run().unwrap();
        sim = Some(next);
    }
    let sim = sim.unwrap();
    let s = Scene {
        phi: 0.87,
        shear_rate: 1e-5,
        strain: 0.05,
        integrator: Integrator::Rkc,
        dt: None,
        dt_tol: Some(0.3),
        ..packing(1.0)
    };
    let mut sim = Simulation::from_configuration(&s, &sim.configuration()).unwrap();
    sim.run().unwrap();
    let e = sim.energy_record().unwrap();
    let r = e.residual.unwrap();
    let steps = sim.progress().step;
    eprintln!("rkc dt_tol = 0.3: r = {r:e}, {steps} steps, {e:?}");
    assert!(
        steps < 150,
        "{steps} steps: not the long steps this is about"
    );
    assert!(r.abs() < 0.01, "r = {r:e}");
}
