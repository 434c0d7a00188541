//! The adaptive integrators (`rkc`, `adaptive`) against exact recurrences and invariants: two
//! bubbles relaxing step by step, a free bubble in affine flow at any step, a contact made
//! mid-step rejecting the step, bit-identical resume across checkpoints, and refused
//! tolerances.

use durian_core::config::{Configuration, FORMAT};
use durian_core::sim::rkc::{coefficients, stages_for};
use durian_core::{Dissipation, Integrator, Scene, SceneError, Simulation, EPOCH};

/// Two small bubbles on the x axis, overlapping by `delta0`, in a 20 × 20 box.
fn pair(delta0: f64) -> Configuration {
    let d = 2.0 - delta0;
    Configuration {
        format: FORMAT.into(),
        lx: 20.0,
        ly: 20.0,
        strain: 0.0,
        offset: 0.0,
        x: vec![10.0 - d / 2.0, 10.0 + d / 2.0],
        y: vec![10.0, 10.0],
        r: vec![1.0, 1.0],
        vx: vec![],
        vy: vec![],
    }
}

fn overlap(sim: &Simulation) -> f64 {
    let (x, y) = (sim.x(), sim.y());
    let s = sim.lees_edwards_box().separation(x[0], y[0], x[1], y[1]);
    2.0 - s.dx.hypot(s.dy)
}

fn relax(integrator: Integrator, dt: f64, tol: f64) -> Scene {
    Scene {
        integrator,
        dt: Some(dt),
        dt_tol: Some(tol),
        shear_rate: 0.0,
        duration: Some(400.0),
        sample_time: 400.0,
        ..Scene::default()
    }
}

/// One step of the s-stage RKC method on y' = −λy, as a factor: R_s(−hλ), and whether every
/// internal stage stayed positive (so a contact never opened inside the step).
fn rkc_factor(s: usize, z: f64) -> (f64, bool) {
    let mut c = Vec::new();
    coefficients(s, &mut c);
    let (mut y2, mut y1) = (1.0, 1.0 - c[1].mu_t * z);
    let mut positive = y1 > 0.0;
    for cj in &c[2..=s] {
        let yn =
            (1.0 - cj.mu - cj.nu) + cj.mu * y1 + cj.nu * y2 - cj.mu_t * z * y1 - cj.gamma_t * z;
        y2 = y1;
        y1 = yn;
        positive &= y1 > 0.0;
    }
    (y1, positive)
}

#[test]
fn rkc_two_bubbles_follow_the_chebyshev_recurrence_step_by_step() {
    // A collinear pair is linear: δ' = −λδ with λ = 2k/((2+ε)b); each accepted step of length
    // h with s stages multiplies δ by the stability polynomial R_s(−hλ). The step lengths are
    // the controller's (read back from the time), the stage count the rule's (ρ = 2k/b).
    let s = relax(Integrator::Rkc, 3.0, 1.0);
    let mut sim = Simulation::from_configuration(&s, &pair(0.2)).unwrap();
    let lambda = 2.0 / (2.0 + s.epsilon);
    let mut checked = 0;
    let mut stage_counts = Vec::new();
    while checked < 30 && !sim.is_finished() {
        let (d0, t0) = (overlap(&sim), sim.time());
        sim.step().unwrap();
        let h = sim.time() - t0;
        if h == 0.0 {
            continue; // the call that samples at the end
        }
        let stages = stages_for(2.0 * h);
        let (f, positive) = rkc_factor(stages, h * lambda);
        assert!(positive, "h = {h}: an internal stage opened the contact");
        let expect = d0 * f;
        assert!(f.abs() < 1.0, "h = {h}: amplification {f}");
        assert!(
            (overlap(&sim) - expect).abs() <= 1e-9 * 0.2,
            "step of h = {h} ({stages} stages): overlap {} vs {expect}",
            overlap(&sim)
        );
        stage_counts.push(stages);
        checked += 1;
    }
    let stats = sim.summary().adaptive.unwrap();
    // Every stage of an accepted step is counted; rejected attempts add their own.
    assert!(stats.stages >= stage_counts.iter().sum::<usize>() as u64);
    if stats.rejected == 0 {
        assert_eq!(stats.stages, stage_counts.iter().sum::<usize>() as u64);
    }
    // The first step, h = 3, is beyond forward Euler's stability bound (its factor 1 − 3λ ≈ −2
    // would flip and grow the overlap); the Chebyshev step spends its stages on it and stays
    // exact and stable.
    assert!(
        stats.dt_max >= 3.0 && stage_counts[0] >= 3,
        "{stage_counts:?}"
    );
}

#[test]
fn adaptive_backward_euler_two_bubbles_follow_its_recurrence() {
    // (A + h·Kₙ)·v = Fᵉ for the pair: δ_{n+1} = δ_n·(1 − 2kh/((2+ε)b + 2kh)) for any h.
    let s = relax(Integrator::AdaptiveImplicit, 5.0, 1.0);
    let mut sim = Simulation::from_configuration(&s, &pair(0.2)).unwrap();
    let mut checked = 0;
    let mut longest: f64 = 0.0;
    // The relaxation itself (rate ≈ 1) holds the first steps short; once the overlap has
    // decayed the steps grow far past forward Euler's bound.
    while checked < 60 && !sim.is_finished() {
        let (d0, t0) = (overlap(&sim), sim.time());
        sim.step().unwrap();
        let h = sim.time() - t0;
        if h == 0.0 {
            continue;
        }
        let expect = d0 * (1.0 - 2.0 * h / ((2.0 + s.epsilon) + 2.0 * h));
        // Relative to the initial overlap: once δ is tiny, the rounding of positions of size 10
        // (1e-15) dominates its relative error.
        assert!(
            (overlap(&sim) - expect).abs() <= 1e-9 * 0.2,
            "h = {h}: {} vs {expect}",
            overlap(&sim)
        );
        longest = longest.max(h);
        checked += 1;
    }
    assert!(
        longest > 20.0,
        "longest step {longest}: the steps never grew"
    );
}

#[test]
fn free_bubbles_move_affinely_at_any_step() {
    // No contacts: the non-affine velocity is zero and the error estimate is zero, so the steps
    // grow to the grid and every one is exact: x never changes, y advances by γ̇·x·t.
    let mut c = pair(-5.0);
    c.x = vec![3.0, 13.0];
    for integrator in [Integrator::Rkc, Integrator::AdaptiveImplicit] {
        let s = Scene {
            integrator,
            shear_rate: 1e-3,
            strain: 0.3,
            sample_strain: 0.05,
            dt_max: Some(1e4),
            dt_tol: Some(1e-3),
            ..Scene::default()
        };
        let mut sim = Simulation::from_configuration(&s, &c).unwrap();
        sim.run().unwrap();
        let t = sim.time();
        assert!((t - 300.0).abs() < 1e-9);
        for i in 0..2 {
            assert_eq!(sim.x()[i], c.x[i], "{integrator:?}");
            let expect = (c.y[i] + 1e-3 * c.x[i] * t).rem_euclid(20.0);
            assert!(
                (sim.y()[i] - expect).abs() < 1e-9,
                "{integrator:?}: y {} vs {expect}",
                sim.y()[i]
            );
        }
        let st = sim.summary().adaptive.unwrap();
        assert_eq!(st.rejected, 0, "{integrator:?}");
        // Six sample intervals of 50 b/k: the first step is 1, then a doubling per step until
        // the grid, then about one step per interval.
        assert!(st.accepted <= 14, "{integrator:?}: {} steps", st.accepted);
        assert_eq!(sim.samples().len(), 7);
    }
}

#[test]
fn a_contact_made_mid_step_rejects_the_step() {
    // Two bubbles on neighbouring streamlines (x apart by 1.6 < 2) are carried past each other
    // by the shear: they touch when |Δy| < 1.2, first at t* = 3.8/(γ̇·1.6) ≈ 237. Before that
    // nothing moves non-affinely and the steps grow freely; the step that crosses t* sees the
    // pair collide and must be rejected and shortened.
    let mut c = pair(0.0);
    c.x = vec![10.0, 11.6];
    c.y = vec![10.0, 5.0];
    for integrator in [Integrator::Rkc, Integrator::AdaptiveImplicit] {
        let s = Scene {
            integrator,
            shear_rate: 1e-2,
            strain: 4.0,
            sample_strain: 4.0,
            dt_max: Some(1e3),
            dt_tol: Some(1e-5),
            ..Scene::default()
        };
        let mut sim = Simulation::from_configuration(&s, &c).unwrap();
        let mut first_contact = None;
        while !sim.is_finished() {
            sim.step().unwrap();
            if first_contact.is_none() && !sim.contacts().is_empty() {
                first_contact = Some(sim.time());
            }
        }
        let t_contact = first_contact.expect("the pair collides");
        assert!(
            t_contact > 237.0 && t_contact < 300.0,
            "{integrator:?}: first contact at {t_contact}"
        );
        let st = sim.summary().adaptive.unwrap();
        assert!(st.rejected >= 1, "{integrator:?}: no step was rejected");
        assert!(
            st.dt_min < 0.1 * st.dt_max,
            "{integrator:?}: steps {} .. {}",
            st.dt_min,
            st.dt_max
        );
        // Once touching, the contact drag makes the pair a floating dimer that moves with its
        // members' mean affine velocity: it stays in contact, at a vanishing overlap.
        assert_eq!(sim.contacts().len(), 1, "{integrator:?}");
        assert!(sim.contacts().delta[0] < 1e-3, "{integrator:?}");
    }
}

#[test]
fn adaptive_runs_resume_bit_identically_from_checkpoints() {
    for integrator in [Integrator::Rkc, Integrator::AdaptiveImplicit] {
        let s = Scene {
            integrator,
            phi: 0.86,
            box_size: 16.0,
            shear_rate: 1e-4,
            strain: 0.9,
            sample_strain: 0.002,
            seed: 3,
            ..Scene::default()
        };
        let r = s.resolve().unwrap();
        let mut a = Simulation::new(&r).unwrap();
        a.run().unwrap();
        assert!(
            a.summary().steps > 3 * EPOCH + 40,
            "{integrator:?}: only {} steps",
            a.summary().steps
        );
        // Interrupt at two boundaries, between two accepted steps of whatever length the
        // controller chose, round-trip the checkpoint through JSON, resume.
        let mut c = Simulation::new(&r).unwrap();
        c.advance(EPOCH + 17).unwrap();
        c.advance_to_boundary().unwrap();
        let text = serde_json::to_string(&c.checkpoint()).unwrap();
        let mut c = Simulation::from_checkpoint(&r, serde_json::from_str(&text).unwrap()).unwrap();
        c.advance(EPOCH).unwrap();
        let text = serde_json::to_string(&c.checkpoint()).unwrap();
        let mut c = Simulation::from_checkpoint(&r, serde_json::from_str(&text).unwrap()).unwrap();
        c.run().unwrap();
        if let Some(k) = (0..a.samples().len()).find(|&k| a.samples().get(k) != c.samples().get(k))
        {
            panic!(
                "{integrator:?}: resumed run differs from sample {k} on: {:?} vs {:?}",
                a.samples()[k],
                c.samples().get(k)
            );
        }
        assert_eq!(a.samples().len(), c.samples().len());
        assert_eq!(a.configuration(), c.configuration());
        assert_eq!(a.extra_tables(), c.extra_tables());
        assert_eq!(a.pending_rows(), c.pending_rows());
        assert_eq!(
            a.summary().adaptive,
            c.summary().adaptive,
            "{integrator:?}: controller statistics differ"
        );
        // Samples sit on the strain grid exactly (the steps land on it).
        for (k, smp) in a.samples().iter().enumerate() {
            let grid = k as f64 * 0.002;
            assert!(
                (smp.strain - grid).abs() <= 1e-12 * grid.max(1.0),
                "{integrator:?}: sample {k} at strain {} (grid {grid})",
                smp.strain
            );
        }
    }
}

#[test]
fn tolerances_out_of_range_or_without_an_adaptive_integrator_are_refused() {
    for (tol, ok) in [
        (0.0, false),
        (9e-7, false),
        (1e-6, true),
        (1.0, true),
        (1.5, false),
        (f64::NAN, false),
    ] {
        let s = Scene {
            integrator: Integrator::Rkc,
            dt_tol: Some(tol),
            ..Scene::default()
        };
        match s.validate() {
            Ok(()) => assert!(ok, "dt_tol = {tol} accepted"),
            Err(e) => {
                assert!(!ok, "dt_tol = {tol} refused: {e}");
                let text = e.to_string();
                assert!(
                    text.contains("dt_tol") && text.contains("[1e-6, 1]"),
                    "{text}"
                );
            }
        }
    }
    let s = Scene {
        dt_max: Some(-1.0),
        integrator: Integrator::AdaptiveImplicit,
        ..Scene::default()
    };
    assert!(matches!(
        s.validate(),
        Err(SceneError::OutOfRange { key: "dt_max", .. })
    ));
    let s = Scene {
        dt_tol: Some(1e-4),
        ..Scene::default()
    };
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("dt_tol") && e.contains("rkc"), "{e}");
    // Mean field is the same machinery with its own stage rule; a scene with it resolves.
    let s = Scene {
        integrator: Integrator::Rkc,
        dissipation: Dissipation::MeanField,
        ..Scene::default()
    };
    assert!(s.resolve().is_ok());
}
