//! Physics against analytic results and invariants: two-bubble relaxation (continuous and
//! forward Euler, full model and mean field, across the Lees–Edwards boundary), the affine
//! limit, force balance checked contact by contact, translation invariance, determinism and
//! bit-identical resume, regularization and solver agreement, and the thesis' φ = 0.87 contrast.

#![allow(clippy::needless_range_loop)]

use durian_core::config::{Configuration, FORMAT};
use durian_core::geometry::LeesEdwardsBox;
use durian_core::{Dissipation, Integrator, Scene, Simulation, SolverKind, EPOCH};

/// Two small bubbles on the x axis, overlapping by `delta0`, centred at `xc` in a `l`-box.
fn pair(l: f64, xc: f64, delta0: f64, offset: f64) -> Configuration {
    let d = 2.0 - delta0;
    let wrap = |v: f64| v.rem_euclid(l);
    Configuration {
        format: FORMAT.into(),
        lx: l,
        ly: l,
        strain: 0.0,
        offset,
        x: vec![wrap(xc - d / 2.0), wrap(xc + d / 2.0)],
        y: vec![l / 2.0, l / 2.0],
        r: vec![1.0, 1.0],
        vx: vec![],
        vy: vec![],
    }
}

fn overlap(sim: &Simulation) -> f64 {
    let b: &LeesEdwardsBox = sim.lees_edwards_box();
    let (x, y) = (sim.x(), sim.y());
    let s = b.separation(x[0], y[0], x[1], y[1]);
    2.0 - (s.dx * s.dx + s.dy * s.dy).sqrt()
}

fn relax_scene(dissipation: Dissipation, dt: f64, shear_rate: f64) -> Scene {
    Scene {
        dissipation,
        dt: Some(dt),
        shear_rate,
        duration: if shear_rate == 0.0 { Some(1.0) } else { None },
        strain: 1.0,
        ..Scene::default()
    }
}

/// Per-step factor of forward Euler for the overlap: the relative velocity of the pair is
/// 2kδ/((2+ε)b) in the full model (ε the regularizing drag) and 2kδ/b in mean field.
fn euler_factor(s: &Scene) -> f64 {
    let rate = match s.dissipation {
        Dissipation::Durian | Dissipation::Overlap => 2.0 * s.k / ((2.0 + s.epsilon) * s.b),
        Dissipation::MeanField => 2.0 * s.k / s.b,
    };
    1.0 - rate * s.dt.unwrap()
}

fn check_euler_pair(scene: &Scene, config: &Configuration, steps: usize, tol: f64) {
    let mut sim = Simulation::from_configuration(scene, config).unwrap();
    let d0 = overlap(&sim);
    let f = euler_factor(scene);
    for n in 1..=steps {
        sim.step().unwrap();
        let expect = d0 * f.powi(n as i32);
        let got = overlap(&sim);
        assert!(
            (got - expect).abs() <= tol * expect,
            "step {n}: overlap {got} vs {expect} ({:?})",
            scene.dissipation
        );
    }
}

#[test]
fn two_bubbles_follow_forward_euler_exactly() {
    // Collinear motion: FE is exact up to rounding, δ_n = δ₀ (1 − aΔt)ⁿ; 1e-9 allows for the
    // rounding of 40 steps of positions of size 10.
    for diss in [Dissipation::Durian, Dissipation::MeanField] {
        for dt in [0.1, 0.05] {
            let s = relax_scene(diss, dt, 0.0);
            check_euler_pair(&s, &pair(20.0, 10.0, 0.2, 0.0), 40, 1e-9);
        }
    }
}

#[test]
fn two_bubbles_relax_exponentially_in_the_continuum_limit() {
    // δ(t) = δ₀ e^{−kt/b} (full) and δ₀ e^{−2kt/b} (mean field); FE with Δt = 2e-4 deviates by
    // about a²Δt·t/2 relative (4e-4 for mean field at t = 1): tolerance 1e-3.
    for (diss, rate) in [(Dissipation::Durian, 1.0), (Dissipation::MeanField, 2.0)] {
        let s = relax_scene(diss, 2e-4, 0.0);
        let mut sim = Simulation::from_configuration(&s, &pair(20.0, 10.0, 0.2, 0.0)).unwrap();
        let d0 = overlap(&sim);
        sim.advance(5000).unwrap();
        let t = sim.time();
        let expect = d0 * (-rate * t).exp();
        let got = overlap(&sim);
        assert!(
            (got / expect - 1.0).abs() < 1e-3,
            "{diss:?}: {got} vs {expect}"
        );
    }
}

#[test]
fn pair_across_lees_edwards_boundary_at_huge_offset() {
    // The pair straddles x = 0 with the image shifted by an offset left from strain 10⁶·L.
    let l = 20.0;
    let offset = (1e6f64 * l * l).rem_euclid(l) + 0.37;
    for diss in [Dissipation::Durian, Dissipation::MeanField] {
        let mut c = pair(l, 0.0, 0.2, offset);
        // Bubble 0 sits at x ≈ l − 0.9; bubble 1's image beyond x = l sits at y₁ + offset, so
        // put bubble 0 there to face it head-on.
        c.y[0] = (c.y[1] + offset).rem_euclid(l);
        check_euler_pair(&relax_scene(diss, 0.1, 0.0), &c, 30, 1e-9);
        let sim = Simulation::from_configuration(&relax_scene(diss, 0.1, 0.0), &c).unwrap();
        assert!(
            (overlap(&sim) - 0.2).abs() < 1e-9,
            "the pair overlaps through the boundary"
        );
        // Sheared: a pair along x has no affine relative motion along its normal, and the drag
        // across the boundary must use the image velocity γ̇·Lₓ; a wrong image velocity would
        // tear the pair apart at rate γ̇·L = 2. Remaining deviations are O(ε·γ̇) and O(strain²).
        let s = relax_scene(diss, 0.1, 1e-3);
        let mut sim = Simulation::from_configuration(&s, &c).unwrap();
        let d0 = overlap(&sim);
        let f = euler_factor(&s);
        for n in 1..=30 {
            sim.step().unwrap();
            let expect = d0 * f.powi(n);
            assert!(
                (overlap(&sim) - expect).abs() < 1e-4 * d0,
                "{diss:?} sheared step {n}: {} vs {expect}",
                overlap(&sim)
            );
        }
    }
}

#[test]
fn implicit_euler_two_bubbles_is_backward_euler_and_stable_at_huge_steps() {
    // (D + Δt·K)·v = Fᵉ for a collinear pair gives δ_{n+1} = δ_n (1 − 2kΔt/((2+ε)b + 2kΔt)).
    for dt in [0.1, 5.0, 50.0] {
        let s = Scene {
            integrator: Integrator::Implicit,
            ..relax_scene(Dissipation::Durian, dt, 0.0)
        };
        let s = Scene {
            duration: Some(100.0 * dt),
            ..s
        };
        let mut sim = Simulation::from_configuration(&s, &pair(20.0, 10.0, 0.2, 0.0)).unwrap();
        let d0 = overlap(&sim);
        let f = 1.0 - 2.0 * dt / ((2.0 + s.epsilon) + 2.0 * dt);
        for n in 1..=10 {
            sim.step().unwrap();
            let expect = d0 * f.powi(n);
            assert!(
                (overlap(&sim) - expect).abs() <= 1e-9 * d0,
                "dt {dt} step {n}"
            );
        }
    }
}

fn dense_scene(phi: f64, shear_rate: f64) -> Scene {
    Scene {
        phi,
        box_size: 16.0,
        shear_rate,
        strain: 0.3,
        seed: 3,
        ..Scene::default()
    }
}

/// A sheared dense state after a short transient.
fn sheared(scene: &Scene) -> Simulation {
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    sim.advance(300).unwrap();
    sim
}

#[test]
fn no_contacts_gives_affine_flow() {
    // A square lattice of small bubbles with spacing 3: nobody touches.
    let mut c = pair(30.0, 15.0, 0.0, 0.0);
    c.x.clear();
    c.y.clear();
    c.r.clear();
    for a in 0..10 {
        for b in 0..10 {
            c.x.push(1.5 + 3.0 * a as f64);
            c.y.push(1.5 + 3.0 * b as f64);
            c.r.push(1.0);
        }
    }
    let s = Scene {
        shear_rate: 1e-2,
        ..Scene::default()
    };
    let mut sim = Simulation::from_configuration(&s, &c).unwrap();
    sim.compute_velocities().unwrap();
    assert!(sim.contacts().is_empty());
    let c = sim.configuration();
    for i in 0..c.x.len() {
        assert_eq!(c.vx[i], 0.0);
        assert!((c.vy[i] - 1e-2 * c.x[i]).abs() < 1e-15);
    }
}

/// Force balance on every bubble, from positions alone (brute-force contacts, no solver code):
/// Σ_j [k δ n_ji − b (v_i − v_j')] − ε b (v_i − v_aff,i) = 0.
fn force_balance_residual(sim: &Simulation) -> (f64, f64) {
    let s = &sim.scene().scene;
    let c = sim.configuration();
    let b: &LeesEdwardsBox = sim.lees_edwards_box();
    let n = c.x.len();
    let gd = s.shear_rate;
    let mut res = vec![[0.0f64; 2]; n];
    let mut fmax: f64 = 0.0;
    for i in 0..n {
        res[i][0] -= s.epsilon * s.b * c.vx[i];
        res[i][1] -= s.epsilon * s.b * (c.vy[i] - gd * c.x[i]);
        for j in 0..n {
            if i == j {
                continue;
            }
            let sep = b.separation(c.x[i], c.y[i], c.x[j], c.y[j]);
            let d = (sep.dx * sep.dx + sep.dy * sep.dy).sqrt();
            let reach = c.r[i] + c.r[j];
            if d >= reach {
                continue;
            }
            let f = s.k * (reach - d);
            // Force on i points away from j.
            res[i][0] -= f * sep.dx / d;
            res[i][1] -= f * sep.dy / d;
            fmax = fmax.max(f);
            let vjx = c.vx[j];
            let vjy = c.vy[j] + sep.shift as f64 * gd * c.lx;
            res[i][0] -= s.b * (c.vx[i] - vjx);
            res[i][1] -= s.b * (c.vy[i] - vjy);
        }
    }
    let rmax = res
        .iter()
        .map(|r| r[0].abs().max(r[1].abs()))
        .fold(0.0, f64::max);
    (rmax, fmax)
}

#[test]
fn solved_velocities_balance_forces_contact_by_contact() {
    // Direct: residual at rounding level (1e-9 of the largest contact force, the accepted
    // relative residual); CG at 1e-10 tolerance: 1e-7 (the residual norm bound spread over
    // bubbles, and the recomputed sums round differently).
    for (solver, tol, cg_tol) in [
        (SolverKind::Direct, 1e-9, None),
        (SolverKind::Cg, 1e-7, Some(1e-10)),
    ] {
        let s = Scene {
            solver,
            cg_tol,
            ..dense_scene(0.86, 1e-3)
        };
        let mut sim = sheared(&s);
        sim.compute_velocities().unwrap();
        let (rmax, fmax) = force_balance_residual(&sim);
        assert!(fmax > 1e-3, "the packing is compressed");
        assert!(
            rmax < tol * fmax.max(1.0),
            "{solver:?}: residual {rmax} vs force {fmax}"
        );
    }
}

#[test]
fn affine_viscous_stress_is_b_gammadot_sum_rx2_over_area() {
    let s = dense_scene(0.86, 1e-3);
    let mut sim = sheared(&s);
    sim.compute_velocities().unwrap();
    let c = sim.contacts();
    let n = sim.x().len();
    let zero = vec![0.0; n];
    let area = sim.lees_edwards_box().area();
    let (_, sv) = durian_core::measure::stresses(c, 1.0, &zero, &zero, 1e-3, area);
    let expect: f64 = c.rx.iter().map(|rx| 1e-3 * rx * rx).sum::<f64>() / area;
    assert!(expect > 0.0);
    assert!(
        (sv[1] - expect).abs() < 1e-12 * expect,
        "{} vs {expect}",
        sv[1]
    );
}

#[test]
fn translation_invariance() {
    let s = dense_scene(0.86, 1e-3);
    let mut a = sheared(&s);
    a.compute_velocities().unwrap();
    let sa = a.measure();
    let mut c = a.configuration();
    let (lx, ly) = (c.lx, c.ly);
    for i in 0..c.x.len() {
        c.x[i] += 3.3;
        c.y[i] += 5.1;
        // Re-enter the box the Lees–Edwards way: crossing x shifts y by the offset.
        if c.x[i] >= lx {
            c.x[i] -= lx;
            c.y[i] -= c.offset;
        }
        c.y[i] = c.y[i].rem_euclid(ly);
    }
    let mut b = Simulation::from_configuration(&s, &c).unwrap();
    b.compute_velocities().unwrap();
    let sb = b.measure();
    let (ua, ub) = (a.velocities(), b.velocities());
    let umax = ua.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..ua.len() {
        assert!(
            (ua[k] - ub[k]).abs() < 1e-8 * umax,
            "u[{k}] {} vs {}",
            ua[k],
            ub[k]
        );
    }
    for q in 0..4 {
        assert!(
            (sa.sigma_e[q] - sb.sigma_e[q]).abs() < 1e-10,
            "sigma_e[{q}]"
        );
        assert!(
            (sa.sigma_v[q] - sb.sigma_v[q]).abs() < 1e-10,
            "sigma_v[{q}]"
        );
    }
}

#[test]
fn same_scene_gives_bit_identical_series_and_resume_equals_uninterrupted() {
    for solver in [SolverKind::Direct, SolverKind::Cg] {
        let s = Scene {
            solver,
            // Past the three checkpoint boundaries used below (3·256 steps) at the default Δt = 1.
            strain: 1.0,
            shear_rate: 1e-3,
            ..dense_scene(0.85, 1e-3)
        };
        let r = s.resolve().unwrap();
        let mut a = Simulation::new(&r).unwrap();
        a.run().unwrap();
        let mut b = Simulation::new(&r).unwrap();
        b.run().unwrap();
        assert!(a.samples().len() > 20);
        assert_eq!(a.samples(), b.samples(), "{solver:?}: two runs differ");
        // Interrupt at two boundaries, round-trip the checkpoint through JSON, resume.
        let mut c = Simulation::new(&r).unwrap();
        c.advance(EPOCH + 17).unwrap();
        c.advance_to_boundary().unwrap();
        let text = serde_json::to_string(&c.checkpoint()).unwrap();
        let mut c = Simulation::from_checkpoint(&r, serde_json::from_str(&text).unwrap()).unwrap();
        c.advance(EPOCH).unwrap();
        let text = serde_json::to_string(&c.checkpoint()).unwrap();
        let mut c = Simulation::from_checkpoint(&r, serde_json::from_str(&text).unwrap()).unwrap();
        c.run().unwrap();
        assert_eq!(a.samples(), c.samples(), "{solver:?}: resumed run differs");
        assert_eq!(a.configuration(), c.configuration());
        // The solver's counters too: a resumed job once reported only its last process's
        // analyses and factorizations (issue 29, F8).
        assert_eq!(
            a.summary().solver,
            c.summary().solver,
            "{solver:?}: counters"
        );
    }
}

#[test]
fn regularization_epsilon_is_negligible_for_stresses() {
    // Same positions, ε = 1e-6 (default) against 1e-9: stresses agree to 1e-4 relative.
    let s = dense_scene(0.86, 1e-3);
    let mut a = sheared(&s);
    a.compute_velocities().unwrap();
    let sa = a.measure();
    let conf = a.configuration();
    let mut b = Simulation::from_configuration(&Scene { epsilon: 1e-9, ..s }, &conf).unwrap();
    b.compute_velocities().unwrap();
    let sb = b.measure();
    for q in 0..4 {
        let scale = sa.sigma_e[1].abs().max(sa.sigma_v[1].abs());
        assert!(
            (sa.sigma_v[q] - sb.sigma_v[q]).abs() < 1e-4 * scale,
            "sigma_v[{q}] {} vs {}",
            sa.sigma_v[q],
            sb.sigma_v[q]
        );
        assert_eq!(
            sa.sigma_e[q], sb.sigma_e[q],
            "elastic stress depends on positions only"
        );
    }
}

#[test]
fn direct_and_cg_agree() {
    let s = dense_scene(0.84, 1e-3);
    let mut a = sheared(&s);
    a.compute_velocities().unwrap();
    let conf = a.configuration();
    let mut b = Simulation::from_configuration(
        &Scene {
            solver: SolverKind::Cg,
            cg_tol: Some(1e-12),
            ..s
        },
        &conf,
    )
    .unwrap();
    b.compute_velocities().unwrap();
    let (ua, ub) = (a.velocities(), b.velocities());
    let umax = ua.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let dmax = ua
        .iter()
        .zip(ub)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        dmax < 1e-6 * umax,
        "max difference {dmax} vs max velocity {umax}"
    );
}

#[test]
fn phi_087_elastic_shear_stress_is_positive_and_dominates() {
    // Thesis Fig. 2.3a at φ = 0.87, γ̇ = 1e-3: σᵉ_xy > σᵛ_xy > 0 (small box, 2 strain units).
    let s = Scene {
        phi: 0.87,
        box_size: 20.0,
        shear_rate: 1e-3,
        strain: 1.0,
        sample_strain: 0.01,
        ..Scene::default()
    };
    let mut sim = Simulation::new(&s.resolve().unwrap()).unwrap();
    sim.run().unwrap();
    let late: Vec<_> = sim.samples().iter().filter(|x| x.strain > 0.3).collect();
    let mean = |f: &dyn Fn(&durian_core::Sample) -> f64| {
        late.iter().map(|x| f(x)).sum::<f64>() / late.len() as f64
    };
    let se = mean(&|x| x.sigma_e[1]);
    let sv = mean(&|x| x.sigma_v[1]);
    let p = mean(&|x| x.pressure_e);
    assert!(sv > 0.0, "viscous shear stress {sv}");
    assert!(se > 2.0 * sv, "elastic {se} vs viscous {sv}");
    assert!(
        p > se,
        "pressure {p} exceeds shear stress {se} above jamming"
    );
}

#[test]
fn mean_field_without_overlap_is_affine() {
    let mut c = pair(30.0, 15.0, 0.0, 0.0);
    c.x = vec![5.0, 12.0, 20.0];
    c.y = vec![3.0, 17.0, 25.0];
    c.r = vec![1.0, 1.4, 1.0];
    let s = Scene {
        dissipation: Dissipation::MeanField,
        shear_rate: 3e-2,
        ..Scene::default()
    };
    let mut sim = Simulation::from_configuration(&s, &c).unwrap();
    sim.compute_velocities().unwrap();
    let conf = sim.configuration();
    for i in 0..3 {
        assert_eq!(conf.vx[i], 0.0);
        assert!((conf.vy[i] - 3e-2 * conf.x[i]).abs() < 1e-15);
    }
}

#[test]
fn overlap_drag_reduces_to_constant_b_and_follows_its_two_bubble_recurrence() {
    // α = 0: b·(δ/δ₀)⁰ = b exactly, so the run is bit-identical to the Durian model.
    // Δt pinned: the two models' defaults differ (only the full model's was mapped).
    let base = Scene {
        strain: 0.05,
        dt: Some(0.1),
        ..dense_scene(0.86, 1e-3)
    };
    let r0 = base.resolve().unwrap();
    let mut a = Simulation::new(&r0).unwrap();
    a.run().unwrap();
    let ov = Scene {
        dissipation: Dissipation::Overlap,
        drag_exponent: 0.0,
        ..base.clone()
    };
    let mut b = Simulation::new(&ov.resolve().unwrap()).unwrap();
    b.run().unwrap();
    assert_eq!(a.samples(), b.samples());
    // α = ½: the pair's relative velocity is 2kδ/(2b_ij + εb) with b_ij = b(δ/δ₀)^α, so forward
    // Euler gives δ_{n+1} = δ_n − Δt·2kδ_n/(2b(δ_n/δ₀)^½ + εb): relaxation slows as δ grows
    // beyond δ₀ and speeds up below it (finite-time closure in the continuum, δ ∝ (t* − t)²).
    let s = Scene {
        dissipation: Dissipation::Overlap,
        drag_exponent: 0.5,
        drag_overlap_ref: 0.1,
        ..relax_scene(Dissipation::Overlap, 0.05, 0.0)
    };
    let mut sim = Simulation::from_configuration(&s, &pair(20.0, 10.0, 0.3, 0.0)).unwrap();
    let mut d = overlap(&sim);
    for n in 1..=20 {
        sim.step().unwrap();
        let bij = (d / 0.1f64).sqrt();
        d -= 0.05 * 2.0 * d / (2.0 * bij + s.epsilon);
        assert!(
            (overlap(&sim) - d).abs() < 1e-9 * d,
            "step {n}: {} vs {d}",
            overlap(&sim)
        );
    }
}

#[test]
fn relaxation_without_shear_keeps_offset_zero_and_energy_non_increasing() {
    let s = Scene {
        phi: 0.9,
        box_size: 16.0,
        shear_rate: 0.0,
        duration: Some(80.0),
        sample_time: 1.0,
        ..Scene::default()
    };
    let r = s.resolve().unwrap();
    // A random start is pre-relaxed; start from a compressed copy instead so there is work left.
    let mut warm = Simulation::new(&r).unwrap();
    warm.run().unwrap();
    let mut c = warm.configuration();
    for x in &mut c.x {
        *x *= 0.97;
    }
    let mut sim = Simulation::from_configuration(&s, &c).unwrap();
    sim.run().unwrap();
    assert_eq!(sim.lees_edwards_box().offset, 0.0);
    let e: Vec<f64> = sim.samples().iter().map(|x| x.energy).collect();
    assert!(e.len() >= 80 && e[0] > e[e.len() - 1]);
    for k in 1..e.len() {
        assert!(
            e[k] <= e[k - 1] * (1.0 + 1e-12),
            "energy rose at sample {k}: {} -> {}",
            e[k - 1],
            e[k]
        );
    }
}

#[test]
fn switched_off_measurements_leave_the_series_untouched() {
    // Measurements only read the state: switching C(y), Δv and snapshots on changes no sample.
    // Δt pinned: the two models' defaults differ (only the full model's was mapped).
    let base = Scene {
        strain: 0.05,
        dt: Some(0.1),
        ..dense_scene(0.86, 1e-3)
    };
    let mut a = Simulation::new(&base.resolve().unwrap()).unwrap();
    a.run().unwrap();
    let on = Scene {
        corr_every: Some(0.01),
        dv_every: Some(0.01),
        snapshot_every: Some(0.02),
        ..base
    };
    let mut b = Simulation::new(&on.resolve().unwrap()).unwrap();
    b.run().unwrap();
    assert_eq!(a.samples(), b.samples());
    assert!(a.extra_tables().is_empty());
    let t = b.extra_tables();
    assert_eq!(t.len(), 2);
    assert_eq!(b.drain_snapshots().len(), 3, "strain 0, 0.02, 0.04");
}

#[test]
fn observe_from_partitions_the_measurements_exactly() {
    // The measurements before `observe_from` add nothing; the trajectory is the same. So a run
    // to strain 0.1 observed from 0, plus one to 0.2 observed from 0.105, hold exactly the pair
    // counts (and, to rounding, the sums) of one run to 0.2 observed from 0.
    let run = |strain: f64, from: f64| {
        let s = Scene {
            strain,
            dt: Some(0.1),
            corr_every: Some(0.01),
            dv_every: Some(0.01),
            observe_from: Some(from),
            ..dense_scene(0.86, 1e-3)
        };
        let mut sim = Simulation::new(&s.resolve().unwrap()).unwrap();
        sim.run().unwrap();
        let o = sim.checkpoint().observers;
        (o.corr.unwrap(), o.dv.unwrap())
    };
    let (early, early_dv) = run(0.1, 0.0);
    let (late, late_dv) = run(0.2, 0.105);
    let (all, all_dv) = run(0.2, 0.0);
    assert_eq!(early.measurements + late.measurements, all.measurements);
    assert_eq!(early.measurements, 11, "strain 0, 0.01, …, 0.1");
    for k in 0..all.count.len() {
        assert_eq!(early.count[k] + late.count[k], all.count[k], "bin {k}");
        let (a, b) = (early.sum[k] + late.sum[k], all.sum[k]);
        assert!(
            (a - b).abs() <= 1e-12 * b.abs().max(1e-300),
            "bin {k}: {a} vs {b}"
        );
    }
    assert_eq!(early_dv.total + late_dv.total, all_dv.total);
    assert!(late.measurements > 0 && late.measurements < all.measurements);
    // The default leaves out the start-up: half the run here (strain 0.2 < 3).
    let s = Scene {
        strain: 0.2,
        corr_every: Some(0.01),
        ..dense_scene(0.86, 1e-3)
    };
    assert_eq!(s.resolve().unwrap().scene.observe_from, Some(0.1));
    let s = Scene {
        observe_from: Some(0.1),
        ..dense_scene(0.86, 1e-3)
    };
    assert!(
        s.resolve().is_err(),
        "observe_from without a measurement is refused"
    );
}

#[test]
fn a_checkpoint_from_before_an_optional_key_existed_still_resumes_identically() {
    // An older durian wrote scenes without later optional keys (here `observe_from`, unset
    // without measurements): such a checkpoint means the same scene and must resume exactly;
    // one whose scene differs in a real key is refused, naming it.
    let scene = Scene {
        strain: 0.6,
        ..dense_scene(0.86, 1e-3)
    }
    .resolve()
    .unwrap();
    let mut straight = Simulation::new(&scene).unwrap();
    straight.run().unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    sim.advance(EPOCH).unwrap();
    let mut ckpt = sim.checkpoint();
    let mut old: serde_json::Value = serde_json::from_str(&ckpt.scene).unwrap();
    assert!(old
        .as_object_mut()
        .unwrap()
        .remove("observe_from")
        .is_some());
    ckpt.scene = serde_json::to_string(&old).unwrap();
    let mut resumed = Simulation::from_checkpoint(&scene, ckpt.clone()).unwrap();
    resumed.run().unwrap();
    assert_eq!(resumed.samples(), straight.samples());
    assert_eq!(resumed.x(), straight.x());
    old["phi"] = serde_json::json!(0.9);
    ckpt.scene = serde_json::to_string(&old).unwrap();
    let Err(e) = Simulation::from_checkpoint(&scene, ckpt) else {
        panic!("a checkpoint of another phi was accepted");
    };
    assert!(e.to_string().contains("`phi` differs"), "{e}");
}

#[test]
fn a_mean_field_run_advanced_in_one_call_equals_one_stepped_singly() {
    // `advance` lets a mean-field step that measures nothing compute its forces without the
    // contact arrays; stepping one at a time always builds them. Same bits either way, samples
    // and the Δv histogram (the measurements that read contacts) included, and the contacts
    // after the call are the last step's.
    let s = Scene {
        dissipation: Dissipation::MeanField,
        dt: Some(0.1),
        strain: 0.1,
        shear_rate: 1e-2,
        dv_every: Some(0.01),
        ..dense_scene(0.86, 1e-2)
    };
    let r = s.resolve().unwrap();
    let mut a = Simulation::new(&r).unwrap();
    a.advance(u64::MAX).unwrap();
    let mut b = Simulation::new(&r).unwrap();
    while !b.is_finished() {
        b.step().unwrap();
    }
    assert!(a.samples().len() > 10);
    assert_eq!(a.samples(), b.samples());
    assert_eq!(a.configuration(), b.configuration());
    assert_eq!(a.velocities(), b.velocities());
    assert_eq!(a.contacts().delta, b.contacts().delta);
    assert_eq!(a.contacts().i, b.contacts().i);
    let (ca, cb) = (a.checkpoint(), b.checkpoint());
    let (ha, hb) = (ca.observers.dv.unwrap(), cb.observers.dv.unwrap());
    assert!(ha.counts[0].iter().sum::<u64>() > 0);
    assert_eq!(ha, hb);
}
