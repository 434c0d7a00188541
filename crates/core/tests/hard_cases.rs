//! Hard cases stay numerically stable (issue 7): far below, at and far above jamming, γ̇ up to
//! 10⁻¹, coincident and exactly touching bubbles, strain 10⁶·L with bubbles on the boundary,
//! N = 2 in the smallest box, forward Euler's time-step bound, and divergence detection.
//!
//! Every case checks the same three things through [`check_state`]: finite velocities, the
//! force balance recomputed by brute force over *all* Lees–Edwards images (no library geometry,
//! so a missed or doubled image shows up), and stresses inside bounds that follow from the
//! contacts alone. Each test prints one line of figures (`--nocapture`) for the reliability
//! table in docs/reliability.md.

#![allow(clippy::needless_range_loop)]

use durian_core::config::{Configuration, FORMAT};
use durian_core::scene::{EULER_DT_MAX_DURIAN, EULER_DT_MAX_MEAN_FIELD};
use durian_core::solver::DIRECT_RESIDUAL_MAX;
use durian_core::{Dissipation, Scene, SceneError, SimError, Simulation, SolverKind};

/// What the brute-force recomputation found at the current positions and velocities.
#[derive(Debug, Default)]
struct Balance {
    /// Largest force-balance residual on any bubble (either component).
    rmax: f64,
    /// Largest sum of the magnitudes of the terms acting on one bubble: the scale the solver's
    /// rounding and tolerance act on.
    scale: f64,
    /// Largest overlap δ.
    overlap_max: f64,
    /// Contacts with δ > [`DELTA_COUNTED`].
    contacts: usize,
    /// Number of contacts of each bubble (all δ > 0).
    degree: Vec<usize>,
    /// Σ_contacts d·k·δ / A, which bounds every component of σᵉ.
    bound_e: f64,
    /// Σ_contacts d·b·|Δv| / A, which bounds every component of σᵛ.
    bound_v: f64,
}

/// Contacts are compared with the library's count only above this overlap: at exactly touching
/// distance the library and this file may round d² differently by one ulp.
const DELTA_COUNTED: f64 = 1e-12;

/// Force balance on every bubble from positions and non-affine velocities u alone, over every
/// image r_j + sx·(Lₓ, offset) + sy·(0, L_y) (|sx| ≤ 1, |sy| ≤ 2 covers |Δy| < 2L_y):
/// Σ_j [k δ n_ji + b_c (Δu + γ̇·Δx ŷ)] − b_s u_i = 0, where γ̇·Δx is the affine relative velocity
/// of the image (it carries the Lees–Edwards image velocity sx·γ̇Lₓ), and (b_c, b_s) = (b, ε·b)
/// for the Durian model, (0, b) for mean field. Working with u rather than full velocities keeps
/// the rounding of γ̇x (up to γ̇Lₓ) out of residuals that may be as small as the forces.
fn brute_balance(sim: &Simulation) -> Balance {
    let s = &sim.scene().scene;
    let bx = sim.lees_edwards_box();
    let (x, y) = (sim.x(), sim.y());
    let r = &sim.configuration().r;
    let n = x.len();
    let (ux, uy) = sim.velocities().split_at(n);
    let gd = s.shear_rate;
    let (b_contact, b_self) = if s.dissipation == Dissipation::MeanField {
        (0.0, s.b)
    } else {
        (s.b, s.epsilon * s.b)
    };
    let mut out = Balance {
        degree: vec![0; n],
        ..Balance::default()
    };
    let (mut sum_e, mut sum_v) = (0.0, 0.0);
    for i in 0..n {
        let (ex, ey) = (b_self * ux[i], b_self * uy[i]);
        let mut res = [-ex, -ey];
        let mut abs = ex.abs() + ey.abs();
        for j in 0..n {
            for sx in -1i32..=1 {
                for sy in -2i32..=2 {
                    if i == j && sx == 0 && sy == 0 {
                        continue;
                    }
                    let dx = x[j] - x[i] + sx as f64 * bx.lx;
                    let dy = y[j] - y[i] + sx as f64 * bx.offset + sy as f64 * bx.ly;
                    let d2 = dx * dx + dy * dy;
                    let reach = r[i] + r[j];
                    if d2 >= reach * reach {
                        continue;
                    }
                    let d = d2.sqrt();
                    // Coincident centres: the library pushes the higher index along +x.
                    let (nx, ny) = if d > 0.0 {
                        (dx / d, dy / d)
                    } else if j > i {
                        (1.0, 0.0)
                    } else {
                        (-1.0, 0.0)
                    };
                    let delta = reach - d;
                    let f = s.k * delta;
                    let dux = ux[j] - ux[i];
                    let duy = uy[j] - uy[i];
                    let aff = gd * dx;
                    res[0] += -f * nx + b_contact * dux;
                    res[1] += -f * ny + b_contact * (duy + aff);
                    abs += 2.0 * f + b_contact * (dux.abs() + duy.abs() + aff.abs());
                    out.degree[i] += 1;
                    // Each contact is met twice (from i and from j): halve its stress terms.
                    sum_e += 0.5 * d * f;
                    sum_v += 0.5 * d * b_contact * (dux * dux + (duy + aff).powi(2)).sqrt();
                    if j > i || (j == i && (sx, sy) > (0, 0)) {
                        out.overlap_max = out.overlap_max.max(delta);
                        if delta > DELTA_COUNTED {
                            out.contacts += 1;
                        }
                    }
                }
            }
        }
        out.rmax = out.rmax.max(res[0].abs()).max(res[1].abs());
        out.scale = out.scale.max(abs);
    }
    out.bound_e = sum_e / bx.area();
    out.bound_v = sum_v / bx.area();
    out
}

/// Figures of one checked state, printed by the tests.
#[derive(Debug)]
struct Report {
    balance: Balance,
    sample: durian_core::Sample,
    umax: f64,
}

/// Solves the velocities at the current positions and checks finiteness, force balance and
/// stress bounds. `tol` is the accepted relative residual of the solver in use.
fn check_state(sim: &mut Simulation, tol: f64, what: &str) -> Report {
    let info = sim
        .compute_velocities()
        .unwrap_or_else(|e| panic!("{what}: velocity solve failed: {e}"));
    let n = sim.x().len();
    let u = sim.velocities();
    if let Some(k) = u.iter().position(|v| !v.is_finite()) {
        panic!("{what}: velocity {k} of bubble {} is {}", k % n, u[k]);
    }
    assert!(info.residual.is_finite(), "{what}: residual {info:?}");
    let umax = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let bal = brute_balance(sim);
    // The solver bounds ‖r‖₂ ≤ tol·‖rhs‖₂ ≤ tol·√(2N)·max|rhsᵢ|, and max|rhsᵢ| ≤ `scale`; the
    // factor 4 covers this file summing in another order (rounding of terms of size `scale`).
    let limit = 4.0 * tol * (2.0 * n as f64).sqrt() * bal.scale + 1e-14 * bal.scale;
    assert!(
        bal.rmax <= limit,
        "{what}: force-balance residual {:e} above {limit:e} (scale {:e})",
        bal.rmax,
        bal.scale
    );
    let sample = sim.measure();
    let v = sample.values();
    assert!(v.iter().all(|x| x.is_finite()), "{what}: sample {sample:?}");
    let lib_contacts = sim
        .contacts()
        .delta
        .iter()
        .filter(|d| **d > DELTA_COUNTED)
        .count();
    assert_eq!(
        lib_contacts, bal.contacts,
        "{what}: the library and the brute force over all images disagree on the contacts"
    );
    // |σ_ab| = |Σ r_a f_b|/A ≤ Σ |r||f|/A: the brute-force sums bound every component; 1e-9
    // relative covers rounding of sums of equal-sign terms.
    let slack = |b: f64| b * (1.0 + 1e-9) + 1e-300;
    for q in 0..4 {
        assert!(
            sample.sigma_e[q].abs() <= slack(bal.bound_e),
            "{what}: sigma_e[{q}] = {} above {}",
            sample.sigma_e[q],
            bal.bound_e
        );
        assert!(
            sample.sigma_v[q].abs() <= slack(bal.bound_v),
            "{what}: sigma_v[{q}] = {} above {}",
            sample.sigma_v[q],
            bal.bound_v
        );
    }
    // And that bound by the geometry: every contact has d ≤ 2r_L and kδ ≤ k·max_overlap, so
    // |σᵉ| ≤ k·max_overlap·2r_L·N_c/A = k·max_overlap·r_L·z/(A/N) (z = 2N_c/N).
    let s = &sim.scene().scene;
    let geo = s.k * s.max_overlap * 2.0 * s.radius_ratio * sim.contacts().len() as f64
        / sim.lees_edwards_box().area();
    assert!(bal.bound_e <= slack(geo), "{what}: {} > {geo}", bal.bound_e);
    // Repulsive central forces: σᵉ is symmetric, compressive (p ≥ 0), and |σᵉ_xy| ≤ p because
    // |n_x n_y| ≤ (n_x² + n_y²)/2 contact by contact.
    let se = sample.sigma_e;
    assert!(
        sample.pressure_e >= -1e-15,
        "{what}: pressure {}",
        sample.pressure_e
    );
    assert!(
        (se[1] - se[2]).abs() <= 1e-12 * bal.bound_e + 1e-300,
        "{what}: σᵉ not symmetric"
    );
    assert!(
        se[1].abs() <= slack(sample.pressure_e),
        "{what}: |σᵉ_xy| {} > p {}",
        se[1],
        sample.pressure_e
    );
    Report {
        balance: bal,
        sample,
        umax,
    }
}

/// The accepted relative residual of a scene's solver (see `solver::DIRECT_RESIDUAL_MAX` and the
/// CG acceptance limit of ten times its tolerance).
fn solver_tol(scene: &Scene) -> f64 {
    match scene.solver {
        SolverKind::Direct => DIRECT_RESIDUAL_MAX,
        SolverKind::Cg => 10.0 * scene.cg_tol.unwrap_or(1e-10),
    }
}

fn small_scene(phi: f64, shear_rate: f64) -> Scene {
    Scene {
        phi,
        box_size: 18.0,
        shear_rate,
        // Long enough never to finish: the tests step a fixed count.
        strain: 1e3,
        seed: 11,
        // The step counts were chosen at Δt = 0.1: 200 steps at γ̇ = 1e-3 leave a quarter of
        // the bubbles at φ = 0.6 free; ten times the strain (the default Δt, 1) leaves 5 of 42.
        dt: Some(0.1),
        ..Scene::default()
    }
}

/// Runs `steps` steps of a random start, then checks the state.
fn run_and_check(scene: &Scene, steps: u64, what: &str) -> (Simulation, Report) {
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    sim.advance(steps).unwrap_or_else(|e| panic!("{what}: {e}"));
    for s in sim.samples() {
        assert!(s.values().iter().all(|v| v.is_finite()), "{what}: {s:?}");
    }
    let rep = check_state(&mut sim, solver_tol(scene), what);
    (sim, rep)
}

#[test]
fn far_below_jamming_rattlers_move_affinely() {
    for phi in [0.3, 0.6] {
        for gd in [1e-7, 1e-5, 1e-3, 1e-1] {
            let scene = small_scene(phi, gd);
            let what = format!("phi {phi} gd {gd:e}");
            let (sim, rep) = run_and_check(&scene, 200, &what);
            let c = sim.configuration();
            let n = c.x.len();
            // A bubble without contacts has the row ε·b·uᵢ = 0: u = 0 exactly in exact
            // arithmetic. But the solver only bounds the residual, ‖r‖ ≤ tol·‖rhs‖, and the
            // low-rank update leaks rounding of the connected velocities into such rows (its
            // baseline factor may predate the contact's end); a residual rᵢ there is a velocity
            // rᵢ/(ε·b). So the affine motion holds to 4·tol·√(2N)·scale/(ε·b), the ε effect.
            let tol = solver_tol(&scene);
            let limit =
                4.0 * tol * (2.0 * n as f64).sqrt() * rep.balance.scale / (scene.epsilon * scene.b);
            let mut free = 0;
            let mut dev: f64 = 0.0;
            for i in 0..n {
                if rep.balance.degree[i] == 0 {
                    free += 1;
                    dev = dev.max(c.vx[i].abs()).max((c.vy[i] - gd * c.x[i]).abs());
                }
            }
            // At γ̇ = 0.1 collisions last about as long as the time between them, so only the
            // slower rates are required to leave some bubbles free (about a quarter are).
            assert!(
                gd > 1e-2 || free >= n / 6,
                "{what}: only {free} of {n} bubbles are free"
            );
            assert!(
                dev <= limit,
                "{what}: a free bubble deviates from the affine flow by {dev:e} (limit {limit:e})"
            );
            println!(
                "hard case far-below {what}: N {n}, free {free}, rattlers {}, contacts {}, \
                 residual {:.1e} of {:.1e}, max non-affine {:.1e}, free deviation {dev:.1e} \
                 (limit {limit:.1e}), max overlap {:.2e}",
                rep.sample.rattlers,
                rep.balance.contacts,
                rep.balance.rmax,
                rep.balance.scale,
                rep.umax,
                rep.balance.overlap_max
            );
        }
    }
}

/// Condition number of A = b·L + ε·b·I (the scalar velocity matrix) from its dense spectrum,
/// and how many eigenvalues lie within 10·ε·b of the floor ε·b (the nearly singular directions).
fn condition(sim: &Simulation) -> (f64, usize, f64) {
    let s = &sim.scene().scene;
    let n = sim.x().len();
    let c = sim.contacts();
    let mut a = faer::Mat::<f64>::zeros(n, n);
    for i in 0..n {
        a[(i, i)] = s.epsilon * s.b;
    }
    for q in 0..c.len() {
        let (i, j) = (c.i[q] as usize, c.j[q] as usize);
        a[(i, i)] += c.b[q];
        a[(j, j)] += c.b[q];
        a[(i, j)] -= c.b[q];
        a[(j, i)] -= c.b[q];
    }
    let ev = a
        .self_adjoint_eigenvalues(faer::Side::Lower)
        .expect("a symmetric matrix has eigenvalues");
    let lo = ev.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = ev.iter().cloned().fold(0.0, f64::max);
    let soft = ev.iter().filter(|e| **e < 10.0 * s.epsilon * s.b).count();
    (hi / lo, soft, lo)
}

#[test]
fn at_jamming_both_solvers_balance_forces() {
    for (solver, cg_tol) in [(SolverKind::Direct, None), (SolverKind::Cg, Some(1e-10))] {
        let scene = Scene {
            solver,
            cg_tol,
            ..small_scene(0.8424, 1e-6)
        };
        let what = format!("phi 0.8424 gd 1e-6 {solver:?}");
        let (sim, rep) = run_and_check(&scene, 300, &what);
        let (cond, soft, lo) = condition(&sim);
        let s = &scene;
        // Gershgorin: λ ≤ ε·b + 2·b·(max degree), and λ ≥ ε·b (L is positive semidefinite).
        let deg = rep.balance.degree.iter().cloned().max().unwrap_or(0) as f64;
        assert!(lo >= s.epsilon * s.b * (1.0 - 1e-6), "{what}: λ_min {lo}");
        assert!(
            cond <= (1.0 + 2.0 * deg / s.epsilon) * (1.0 + 1e-6),
            "{what}"
        );
        let st = sim.summary().solver;
        println!(
            "hard case jamming {what}: N {}, contacts {}, z {:.3}, rattlers {}, cond {cond:.3e}, \
             {soft} eigenvalues < 10 eps b, solves {}, cg iterations {} (max {}), factorizations \
             {}, factor updates {}, fallbacks {}, pivot fallbacks {}, solver residual max {:.1e}, \
             brute residual {:.1e} of {:.1e}, max overlap {:.2e}",
            sim.x().len(),
            rep.balance.contacts,
            rep.sample.z,
            rep.sample.rattlers,
            st.solves,
            st.cg_iterations,
            st.cg_iterations_max,
            st.factorizations,
            st.factor_updates,
            st.fallbacks,
            st.pivot_fallbacks,
            st.residual_max,
            rep.balance.rmax,
            rep.balance.scale,
            rep.balance.overlap_max
        );
    }
}

#[test]
fn far_above_jamming_large_overlaps_stay_bounded() {
    for phi in [0.95, 1.0] {
        let scene = small_scene(phi, 1e-3);
        let what = format!("phi {phi} gd 1e-3");
        let (sim, rep) = run_and_check(&scene, 300, &what);
        assert!(rep.balance.overlap_max < scene.max_overlap, "{what}");
        assert!(
            rep.sample.pressure_e > 0.0 && rep.sample.z > 4.0,
            "{what}: jammed"
        );
        println!(
            "hard case far-above {what}: N {}, z {:.3}, p {:.3e}, sxy_e {:.3e}, max overlap \
             {:.3} (bound {}), residual {:.1e} of {:.1e}, bound_e {:.3e}",
            sim.x().len(),
            rep.sample.z,
            rep.sample.pressure_e,
            rep.sample.sigma_e[1],
            rep.balance.overlap_max,
            scene.max_overlap,
            rep.balance.rmax,
            rep.balance.scale,
            rep.balance.bound_e
        );
    }
}

#[test]
fn shear_rate_one_tenth_with_dt_one_tenth() {
    for phi in [0.85, 0.95] {
        let scene = Scene {
            dt: Some(0.1),
            ..small_scene(phi, 0.1)
        };
        let what = format!("phi {phi} gd 0.1 dt 0.1");
        // 300 steps: strain 3, many contact changes per step.
        let (sim, rep) = run_and_check(&scene, 300, &what);
        let omax = sim
            .samples()
            .iter()
            .map(|s| s.energy)
            .fold(0.0f64, f64::max);
        println!(
            "hard case fast-shear {what}: N {}, samples {}, max energy/bubble {omax:.3e}, z {:.3}, \
             sxy_e {:.3e}, sxy_v {:.3e}, max overlap {:.3}, residual {:.1e} of {:.1e}",
            sim.x().len(),
            sim.samples().len(),
            rep.sample.z,
            rep.sample.sigma_e[1],
            rep.sample.sigma_v[1],
            rep.balance.overlap_max,
            rep.balance.rmax,
            rep.balance.scale
        );
    }
}

fn configuration(l: f64, x: Vec<f64>, y: Vec<f64>, r: Vec<f64>) -> Configuration {
    Configuration {
        format: FORMAT.into(),
        lx: l,
        ly: l,
        strain: 0.0,
        offset: 0.0,
        x,
        y,
        r,
        vx: vec![],
        vy: vec![],
    }
}

#[test]
fn coincident_centres_separate_without_nan() {
    for (r, gd) in [([1.0, 1.0], 0.0), ([1.0, 1.4], 0.0), ([1.0, 1.4], 1e-2)] {
        let c = configuration(20.0, vec![7.5, 7.5], vec![3.25, 3.25], r.to_vec());
        let reach = r[0] + r[1];
        let base = Scene {
            shear_rate: gd,
            duration: (gd == 0.0).then_some(100.0),
            strain: 1.0,
            ..Scene::default()
        };
        // With the default bound δ ≤ 1 an overlap of rᵢ + rⱼ is refused at step 0, by name.
        let mut sim = Simulation::from_configuration(&base, &c).unwrap();
        match sim.step() {
            Err(
                e @ SimError::Diverged {
                    step: 0,
                    bubble: 0,
                    quantity: "overlap",
                    ..
                },
            ) => {
                let SimError::Diverged { value, .. } = e else {
                    unreachable!()
                };
                assert_eq!(value, reach);
                // The message names the bound and how far it may be raised.
                let text = e.to_string();
                assert!(
                    text.contains("max_overlap") && text.contains("2·radius_ratio"),
                    "{text}"
                );
            }
            other => panic!("r {r:?}: expected an overlap divergence at step 0, got {other:?}"),
        }
        // With the bound at its ceiling 2·radius_ratio the pair separates along x.
        let scene = Scene {
            max_overlap: 2.8,
            ..base
        };
        let what = format!("coincident r {r:?} gd {gd}");
        let mut sim = Simulation::from_configuration(&scene, &c).unwrap();
        let first = check_state(&mut sim, DIRECT_RESIDUAL_MAX, &what);
        assert_eq!(first.balance.overlap_max, reach);
        sim.advance(100).unwrap_or_else(|e| panic!("{what}: {e}"));
        let rep = check_state(&mut sim, DIRECT_RESIDUAL_MAX, &what);
        let dx = (sim.x()[1] - sim.x()[0]).abs();
        assert!(
            rep.balance.overlap_max < 1e-3 * reach,
            "{what}: still overlapping by {}",
            rep.balance.overlap_max
        );
        println!(
            "hard case coincident {what}: after 100 steps centre distance {dx:.6}, overlap \
             {:.2e}, first-step velocity {:.3}",
            rep.balance.overlap_max, first.umax
        );
    }
}

/// A square lattice of small bubbles at spacing `a` in an `m·a` box.
fn lattice(m: usize, a: f64) -> Configuration {
    let (mut x, mut y, mut r) = (vec![], vec![], vec![]);
    for p in 0..m {
        for q in 0..m {
            x.push(0.5 * a + p as f64 * a);
            y.push(0.5 * a + q as f64 * a);
            r.push(1.0);
        }
    }
    configuration(m as f64 * a, x, y, r)
}

#[test]
fn exactly_touching_bubbles_flicker_without_nan() {
    // Spacing exactly 2 = rᵢ + rⱼ: d² = reach², no contact. Under shear the columns (equal x)
    // move together and rounding of y + γ̇xΔt makes their distance flicker by an ulp either
    // side of contact; one ulp below and above 2 are checked too.
    let two = 2.0f64;
    for a in [
        two,
        f64::from_bits(two.to_bits() - 1),
        f64::from_bits(two.to_bits() + 1),
    ] {
        for solver in [SolverKind::Direct, SolverKind::Cg] {
            let c = lattice(8, a);
            // The direct solve runs at the default Δt (1 here). CG runs at Δt = 0.1: its
            // velocity error (residual 1e-10 relative, weakly held chains) is multiplied by Δt,
            // and at Δt = 1 it leaves overlaps near 1e-9, which measures CG, not the flicker.
            let scene = Scene {
                shear_rate: 1e-3,
                solver,
                cg_tol: (solver == SolverKind::Cg).then_some(1e-10),
                dt: (solver == SolverKind::Cg).then_some(0.1),
                ..Scene::default()
            };
            let what = format!("touching a = {a:?} {solver:?}");
            let mut sim = Simulation::from_configuration(&scene, &c).unwrap();
            let tol = solver_tol(&scene);
            let mut contacts_seen = 0usize;
            for _ in 0..20 {
                sim.advance(10).unwrap_or_else(|e| panic!("{what}: {e}"));
                let rep = check_state(&mut sim, tol, &what);
                contacts_seen = contacts_seen.max(sim.contacts().len());
                assert!(rep.balance.overlap_max < 1e-12, "{what}");
            }
            let st = sim.summary().solver;
            println!(
                "hard case touching {what}: 200 steps, most contacts at once {contacts_seen}, \
                 solves {}, factorizations {}, cg iterations {}, residual max {:.1e}",
                st.solves, st.factorizations, st.cg_iterations, st.residual_max
            );
        }
    }
}

fn in_box(sim: &Simulation) -> bool {
    let bx = sim.lees_edwards_box();
    sim.x().iter().all(|x| (0.0..bx.lx).contains(x))
        && sim.y().iter().all(|y| (0.0..bx.ly).contains(y))
        && (0.0..bx.ly).contains(&bx.offset)
}

#[test]
fn huge_strain_offset_and_bubbles_on_the_boundary() {
    // A sheared dense state, then the same state written with an offset grown by whole box
    // heights to about 10⁶·Lₓ (strain 10⁶): physically identical, since only offset mod L_y
    // matters. Then the packing is translated so that bubbles sit exactly on x = 0 and y = 0,
    // and the bubble nearest the right edge is put one ulp below Lₓ.
    let scene = small_scene(0.85, 1e-3);
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    sim.advance(200).unwrap();
    let mut c = sim.configuration();
    let (lx, ly, o) = (c.lx, c.ly, c.offset);
    let (xa, yb) = (c.x[3], c.y[5]);
    for i in 0..c.x.len() {
        c.x[i] -= xa;
        c.y[i] -= yb;
        if c.x[i] < 0.0 {
            c.x[i] += lx;
            c.y[i] += o;
        }
        c.y[i] = c.y[i].rem_euclid(ly);
    }
    assert_eq!((c.x[3], c.y[5]), (0.0, 0.0));
    let right = (0..c.x.len())
        .max_by(|&i, &j| c.x[i].total_cmp(&c.x[j]))
        .unwrap();
    let moved = lx - c.x[right];
    c.x[right] = f64::from_bits(lx.to_bits() - 1);
    // Bubble 3 written at its image x = Lₓ (y shifted by the offset): loading must wrap it back
    // onto x = 0 exactly.
    c.x[3] = lx;
    c.y[3] = (c.y[3] + o).rem_euclid(ly);
    let turns = (1e6 * lx / ly).round();
    c.offset = o + turns * ly;
    let mut b = Simulation::from_configuration(&scene, &c).unwrap();
    assert!(in_box(&b), "wrapped into the box on load");
    assert_eq!((b.x()[3], b.y()[5]), (0.0, 0.0));
    assert!(b.y().contains(&0.0));
    let first = check_state(&mut b, DIRECT_RESIDUAL_MAX, "huge offset, on boundary");
    for step in 0..300 {
        b.step().unwrap_or_else(|e| panic!("step {step}: {e}"));
        assert!(in_box(&b), "step {step}: a bubble left the box");
    }
    let rep = check_state(&mut b, DIRECT_RESIDUAL_MAX, "huge offset after 300 steps");
    // Same physics as the original: the offset mod L_y differs by rounding only (ulp of 10⁶·L).
    let o_err = (b.lees_edwards_box().offset
        - (sim.lees_edwards_box().offset + 300.0 * 1e-3 * 0.1 * lx).rem_euclid(ly))
    .abs();
    println!(
        "hard case huge-offset: offset {:.6e} (turns {turns}) reduced to {:.9}, edge bubble moved \
         {moved:.3}, first residual {:.1e} of {:.1e}, after 300 steps in box, residual {:.1e} of \
         {:.1e}, max overlap {:.3}, offset drift vs unshifted {o_err:.1e}",
        c.offset,
        b.lees_edwards_box().offset,
        first.balance.rmax,
        first.balance.scale,
        rep.balance.rmax,
        rep.balance.scale,
        rep.balance.overlap_max
    );
}

#[test]
fn two_bubbles_in_the_smallest_box() {
    // N = 2 (one small, one large) gives Lₓ = √(π(1 + 1.4²)/φ); the scene needs Lₓ > 4·1.4.
    let rl: f64 = 1.4;
    let phi_max = std::f64::consts::PI * (1.0 + rl * rl) / (16.0 * rl * rl);
    let at = Scene {
        n: Some(2),
        phi: phi_max * (1.0 + 1e-12),
        ..small_scene(0.3, 1e-2)
    };
    match at.resolve() {
        Err(SceneError::OutOfRange { key: "phi", .. }) => {}
        other => panic!("box at four large radii must be refused by phi, got {other:?}"),
    }
    let scene = Scene {
        phi: phi_max * (1.0 - 1e-6),
        ..at
    };
    let r = scene.resolve().unwrap();
    assert_eq!(r.n(), 2);
    assert!(
        r.lx > 4.0 * rl && r.lx < 4.0 * rl * (1.0 + 1e-6),
        "{}",
        r.lx
    );
    // γ̇ = 0.1 for 300 steps (strain 3) slides the pair past its images many times, so most
    // seeds collide, through the Lees–Edwards boundary as often as not.
    let mut collided = 0;
    for seed in 0..8 {
        let scene = Scene {
            seed,
            shear_rate: 0.1,
            ..scene.clone()
        };
        let what = format!("N 2 box {:.7} seed {seed}", r.lx);
        let (sim, _) = run_and_check(&scene, 300, &what);
        assert!(in_box(&sim), "{what}");
        collided += usize::from(sim.samples().iter().any(|s| s.contacts > 0));
    }
    assert!(
        collided > 0,
        "no seed ever made contact: the test tests nothing"
    );
    println!(
        "hard case smallest-box N 2 box {:.7} (4 r_L = 5.6) gd 0.1: {collided} of 8 seeds \
         collided, all finite and balanced",
        r.lx
    );
    // Two large bubbles exactly facing across both boundaries of a box just above 4·r_L:
    // each touches the other through one image only.
    // (1e-12 above, not one ulp: `from_configuration` resolves the box again from φ.)
    // `small_fraction` = 0: `from_configuration` resolves the scene's own box from φ, N and its
    // composition before taking the file's box, and with the default 0.5 that intermediate box
    // (4.87) is refused although the file's (5.6) is allowed (reported in issue 7's notes).
    let l = 4.0 * rl * (1.0 + 1e-12);
    // Bubble 1 overlaps bubble 0 by 0.1 directly and misses its image by 0.1.
    let c = configuration(l, vec![0.0, 0.5 * l - 0.1], vec![0.0, 0.0], vec![rl, rl]);
    let s = Scene {
        shear_rate: 1e-2,
        small_fraction: 0.0,
        ..Scene::default()
    };
    let mut sim = Simulation::from_configuration(&s, &c).unwrap();
    let first = check_state(&mut sim, DIRECT_RESIDUAL_MAX, "two large in 4 r_L box");
    assert_eq!(first.balance.contacts, 1);
    // δ = 0.1 − 2.8e-12 from the box's 1e-12 margin.
    assert!((first.balance.overlap_max - 0.1).abs() < 1e-11);
    sim.advance(100).unwrap();
    let rep = check_state(&mut sim, DIRECT_RESIDUAL_MAX, "two large in 4 r_L box");
    println!(
        "hard case smallest-box two large in box {l}: contacts {}, max overlap {:.2e}",
        rep.balance.contacts, rep.balance.overlap_max
    );
}

fn dt_scene(dissipation: Dissipation, dt: f64, force: bool) -> Scene {
    Scene {
        dissipation,
        dt: Some(dt),
        force,
        ..small_scene(0.9, 1e-3)
    }
}

#[test]
fn euler_time_step_bound_below_runs_above_refused() {
    for (diss, bound) in [
        (Dissipation::Durian, EULER_DT_MAX_DURIAN),
        (Dissipation::MeanField, EULER_DT_MAX_MEAN_FIELD),
    ] {
        let below = f64::from_bits(bound.to_bits() - 1);
        let above = f64::from_bits(bound.to_bits() + 1);
        let what = format!("{diss:?} dt {below:?}");
        let scene = dt_scene(diss, below, false);
        let (sim, rep) = run_and_check(&scene, 300, &what);
        println!(
            "hard case euler-bound {what}: 300 steps, z {:.3}, max overlap {:.3}, residual {:.1e}",
            rep.sample.z, rep.balance.overlap_max, rep.balance.rmax
        );
        drop(sim);
        // Just above: refused by name, from every entry point.
        let scene = dt_scene(diss, above, false);
        match scene.validate() {
            Err(SceneError::OutOfRange { key: "dt", .. }) => {}
            other => panic!("{diss:?} dt {above:?} must be refused by `dt`, got {other:?}"),
        }
        let json =
            serde_json::json!({"dt": above, "dissipation": serde_json::to_value(diss).unwrap()});
        let e = Scene::from_json_value(json).unwrap_err();
        assert!(e.to_string().contains("`dt`"), "{e}");
        // Forced: it runs or stops with a diagnosis, and never records a non-finite sample.
        let scene = dt_scene(diss, 1.5 * bound, true);
        let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
        let outcome = sim.advance(300);
        for s in sim.samples() {
            assert!(s.values().iter().all(|v| v.is_finite()), "{s:?}");
        }
        match &outcome {
            Ok(()) => {
                check_state(&mut sim, DIRECT_RESIDUAL_MAX, "forced 1.5x bound");
            }
            Err(SimError::Diverged { .. }) => {}
            Err(e) => panic!("{diss:?} forced dt: unexpected error {e}"),
        }
        println!(
            "hard case euler-bound {diss:?} forced dt {}: {}",
            1.5 * bound,
            match outcome {
                Ok(()) => "ran 300 steps".to_string(),
                Err(e) => e.to_string(),
            }
        );
    }
}

#[test]
fn forced_huge_time_step_diverges_with_a_diagnosis() {
    for diss in [Dissipation::Durian, Dissipation::MeanField] {
        let scene = dt_scene(diss, 50.0, true);
        let r = scene.resolve().unwrap();
        let mut sim = Simulation::new(&r).unwrap();
        let err = sim.run().unwrap_err();
        match &err {
            SimError::Diverged {
                step,
                bubble,
                quantity,
                value,
                strain,
            } => {
                assert!(*bubble < r.n(), "{err}");
                assert!(*step < 1000, "{err}: detected late");
                assert_eq!(*strain, *step as f64 * 50.0 * 1e-3);
                assert!(
                    *quantity == "velocity"
                        || (*quantity == "overlap" && *value > scene.max_overlap),
                    "{err}"
                );
                let text = err.to_string();
                assert!(
                    text.contains(&format!("step {step}"))
                        && text.contains(&format!("bubble {bubble}"))
                );
            }
            other => panic!("{diss:?}: expected Diverged, got {other}"),
        }
        assert!(
            !sim.samples().is_empty(),
            "samples before the blow-up were kept"
        );
        for s in sim.samples() {
            assert!(s.values().iter().all(|v| v.is_finite()), "{s:?}");
        }
        println!(
            "hard case divergence {diss:?} dt 50 forced: {err}; {} finite samples kept",
            sim.samples().len()
        );
    }
}

#[test]
fn vanishing_regularization_is_caught_not_written() {
    // ε = 1e-300 (allowed: the range is (0, 1e-2]) leaves floating clusters and rattlers with a
    // drag of 1e-300·b: the velocity matrix is singular to working precision. The factor then
    // meets non-positive pivots; the solver's fallback (more drag on the diagonal, finished by
    // CG) must carry every one of the 300 steps with finite velocities, a force balance within
    // the direct solver's limit, and count the fallbacks in the summary. Nothing else passes:
    // a Diverged or Solve error here would mean the fallback no longer works.
    for (phi, eps) in [(0.6, 1e-300), (0.6, 5e-324), (0.85, 1e-300)] {
        let scene = Scene {
            epsilon: eps,
            ..small_scene(phi, 1e-3)
        };
        let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
        let outcome = sim.advance(300);
        for s in sim.samples() {
            assert!(s.values().iter().all(|v| v.is_finite()), "{s:?}");
        }
        if let Err(e) = &outcome {
            panic!("phi {phi} eps {eps:e}: the singular system stopped the run: {e}");
        }
        assert_eq!(sim.progress().step, 300, "phi {phi} eps {eps:e}");
        assert!(sim.velocities().iter().all(|v| v.is_finite()));
        let st = sim.summary().solver;
        assert!(
            st.residual_max <= DIRECT_RESIDUAL_MAX,
            "phi {phi} eps {eps:e}: residual {:e}",
            st.residual_max
        );
        if phi < 0.7 {
            // Mostly rattlers: nearly every solve meets a non-positive pivot (291 of 300 when
            // this was written); at least one must have been met and recorded.
            assert!(
                st.pivot_fallbacks > 0,
                "phi {phi} eps {eps:e}: the singular case never reached the pivot fallback"
            );
        }
        println!(
            "hard case singular phi {phi} eps {eps:e}: {}; solves {}, factorizations {}, \
             fallbacks {}, pivot fallbacks {}, residual max {:.1e}",
            match &outcome {
                Ok(()) => "ran 300 steps".to_string(),
                Err(e) => e.to_string(),
            },
            st.solves,
            st.factorizations,
            st.fallbacks,
            st.pivot_fallbacks,
            st.residual_max
        );
    }
}

#[test]
fn euler_bound_holds_for_any_b_and_k() {
    // The bound is Δt·k/b ≤ 1, i.e. Δt ≤ b/k: 4 for b = 4, k = 1 and 0.25 for b = 1, k = 4.
    // Each scale has a step just inside (must run) and just outside (must be refused), so an
    // inverted bound (Δt·b/k, once a real bug) fails one of the four.
    for (b, k, inside, outside) in [(4.0, 1.0, 3.9, 4.1), (1.0, 4.0, 0.24, 0.26)] {
        let scene = |dt: f64| Scene {
            b,
            k,
            dt: Some(dt),
            ..Scene::default()
        };
        let r = scene(inside)
            .resolve()
            .unwrap_or_else(|e| panic!("b = {b}, k = {k}: Δt = {inside} refused: {e}"));
        let dimensionless = r.dt * k / b;
        assert!(
            dimensionless <= EULER_DT_MAX_DURIAN,
            "accepted a step of Δt·k/b = {dimensionless}"
        );
        assert_eq!(
            r.scene.resolve().unwrap().dt,
            r.dt,
            "resolve is not idempotent"
        );
        match scene(outside).resolve() {
            Err(SceneError::OutOfRange { key: "dt", .. }) => {}
            other => panic!("b = {b}, k = {k}: Δt = {outside} not refused on `dt`: {other:?}"),
        }
    }
}
