//! End-to-end test of `collect` on a fabricated sweep: synthetic series written through the
//! same table writer the solver uses, with finished, partial, running, failed and pending jobs.
//!
//! The fabricated folder is left at `$CARGO_TARGET_TMPDIR/collect-fixture/results/fixture` (`target/tmp/…` by default) so the Python
//! scripts can be run on it (`python scripts/figures.py <that folder>`).

use std::path::{Path, PathBuf};

use durian_collect::collapse::CollapseParams;
use durian_collect::rng::SplitMix64;
use durian_collect::table::{read_table, write_table, ColumnData, Table};
use durian_collect::{collect, write_f64_table, CollectOptions, ColumnSpec};

/// Parameters the fixture's stresses obey exactly (before noise).
const TRUTH: CollapseParams = CollapseParams {
    phi_j: 0.8423,
    delta: 1.2,
    q: 0.5,
};
const PHIS: [f64; 5] = [0.80, 0.83, 0.8424, 0.855, 0.87];
const RATES: [f64; 5] = [1e-5, 1e-4, 1e-3, 1e-2, 1e-1];
/// Relative amplitude of the AR(1) fluctuations around each mean.
const NOISE: f64 = 0.15;
/// AR(1) coefficient per sample: τ_int = (1+a)/(2(1−a)) = 4.5 samples = 0.03 strain.
const AR: f64 = 0.8;
/// Samples per unit strain (every 2/3 %).
const PER_STRAIN: f64 = 150.0;

const SERIES: &[ColumnSpec] = &[
    ColumnSpec::new("step", "1", "integration step"),
    ColumnSpec::new("time", "b/k", "simulation time"),
    ColumnSpec::new("strain", "1", "accumulated shear strain"),
    ColumnSpec::new("sxx_e", "k", "elastic stress xx"),
    ColumnSpec::new("sxy_e", "k", "elastic stress xy"),
    ColumnSpec::new("syx_e", "k", "elastic stress yx"),
    ColumnSpec::new("syy_e", "k", "elastic stress yy"),
    ColumnSpec::new("sxx_v", "k", "viscous stress xx"),
    ColumnSpec::new("sxy_v", "k", "viscous stress xy"),
    ColumnSpec::new("syx_v", "k", "viscous stress yx"),
    ColumnSpec::new("syy_v", "k", "viscous stress yy"),
    ColumnSpec::new("pressure_e", "k", "elastic pressure"),
    ColumnSpec::new("pressure_v", "k", "viscous pressure"),
    ColumnSpec::new("energy", "k r_s^2", "elastic energy per bubble"),
    ColumnSpec::new("contacts", "1", "number of contacts"),
    ColumnSpec::new("z", "1", "contact number"),
    ColumnSpec::new("z_nr", "1", "contact number without rattlers"),
    ColumnSpec::new("rattlers", "1", "number of rattlers"),
    ColumnSpec::new("solver_iterations", "1", "velocity-solve iterations"),
    ColumnSpec::new(
        "solver_residual",
        "1",
        "relative force-balance residual of this step's solve",
    ),
];

/// The model's steady elastic shear stress: Olsson–Teitel with f₋(x) = x/(1+x^(1−q)) and
/// f₊(x) = 1 + x^q, scaled by 0.1.
fn sigma_e(phi: f64, rate: f64) -> f64 {
    let d = phi - TRUTH.phi_j;
    let a = d.abs();
    let x = rate / a.powf(TRUTH.delta / TRUTH.q);
    let f = if d > 0.0 {
        1.0 + x.powf(TRUTH.q)
    } else {
        x / (1.0 + x.powf(1.0 - TRUTH.q))
    };
    0.1 * a.powf(TRUTH.delta) * f
}

/// Newtonian viscous stress, nearly independent of φ as in thesis Fig. 2.3.
fn sigma_v(phi: f64, rate: f64) -> f64 {
    0.3 * rate * (1.0 + 0.5 * (phi - 0.84))
}

struct Job<'a> {
    phi: f64,
    rate: f64,
    seed: u64,
    state: &'a str,
    /// Strain the series reaches (None: no series).
    reached: Option<f64>,
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

fn fabricate_job(jobs_dir: &Path, j: &Job, target: f64) {
    let name = format!("phi{}-rate{:e}-s{}", j.phi, j.rate, j.seed);
    let id = format!(
        "{:016x}",
        SplitMix64::new(j.phi.to_bits() ^ j.rate.to_bits() ^ j.seed).next_u64()
    );
    let dir = jobs_dir.join(format!("{name}-{id}"));
    std::fs::create_dir_all(&dir).unwrap();
    let n = (j.phi * 75.0 * 75.0 / (std::f64::consts::PI * 1.48)).round() as u64;
    write_json(
        &dir.join("scene.json"),
        &serde_json::json!({
            "phi": j.phi, "shear_rate": j.rate, "n": n, "lx": 75.0, "ly": 75.0,
            "dissipation": "durian", "seed": j.seed, "strain": target, "transient": 1.5,
            "integrator": "euler", "solver": "cg", "dt": 0.05
        }),
    );
    let mut status = serde_json::json!({"state": j.state, "strain": j.reached.unwrap_or(0.0)});
    if j.state == "failed" {
        status["error"] = "velocity solve did not converge at step 1234".into();
    }
    write_json(&dir.join("status.json"), &status);
    let Some(reached) = j.reached else { return };
    let mut rng = SplitMix64::new(
        j.seed.wrapping_mul(1000) + (j.phi * 1e4) as u64 + (j.rate.log10() * -10.0) as u64,
    );
    let (se, sv) = (sigma_e(j.phi, j.rate), sigma_v(j.phi, j.rate));
    let dphi = j.phi - TRUTH.phi_j;
    let z0 = if dphi > 0.0 {
        4.0 + 8.0 * dphi.sqrt()
    } else {
        3.6 + 5.0 * dphi
    };
    let samples = (reached * PER_STRAIN).round() as usize;
    // One job's coordination numbers (z and z_nr) creep up by 20 % over the run while its stresses are
    // steady: only z may be flagged there (per-quantity reliability).
    let z_creep = if j.phi == PHIS[0] && j.rate == RATES[0] && j.seed == 0 {
        0.2
    } else {
        0.0
    };
    let mut noise = [0.0f64; 4];
    let s = (1.0 - AR * AR).sqrt();
    for v in &mut noise {
        *v = rng.normal();
    }
    let dt_per_sample = 1.0 / (PER_STRAIN * j.rate);
    let rows: Vec<Vec<f64>> = (0..samples)
        .map(|i| {
            let strain = (i + 1) as f64 / PER_STRAIN;
            for v in &mut noise {
                *v = AR * *v + s * rng.normal();
            }
            // Start-up overshoot decaying within the transient, as in a sheared packing.
            let tr = 1.0 + 2.0 * (-strain / 0.25).exp();
            let e = se * tr * (1.0 + NOISE * noise[0]);
            let p_e = 2.5 * se * tr * (1.0 + NOISE * noise[1]);
            let z = z0 * (1.0 + 0.02 * noise[2]) * (1.0 + z_creep * strain / target);
            let v = sv * (1.0 + 0.05 * noise[3]);
            let step = (strain / (j.rate * 0.05)).round();
            vec![
                step,
                (i + 1) as f64 * dt_per_sample,
                strain,
                p_e * 0.9,
                e,
                0.95 * e,
                p_e * 1.1,
                0.5 * v,
                v,
                v,
                0.5 * v,
                p_e,
                0.5 * v,
                10.0 * e * e / (0.1 + dphi.abs()),
                z * n as f64 / 2.0,
                z,
                z * 1.05,
                0.05 * n as f64,
                20.0,
                1e-9,
            ]
        })
        .collect();
    let meta = vec![("producer".to_string(), "fixture".to_string())];
    write_f64_table(&dir.join("series.parquet"), SERIES, &rows, &meta).unwrap();
    write_json(
        &dir.join("summary.json"),
        &serde_json::json!({"steps": rows.last().map_or(0.0, |r| r[0]) as u64, "wall_seconds": 12.5, "steps_per_second": 800.0}),
    );
    if j.seed == 0 && (j.rate == 1e-4 || j.rate == 1e-2) {
        // C(y): a short-range decay on top of a box-size mode, as the thesis finds for Durian.
        let ys: Vec<f64> = (0..76).map(|k| k as f64 * 0.5).collect();
        let c: Vec<f64> = ys
            .iter()
            .map(|y| {
                se * se * (0.6 * (-y / 3.0).exp() + 0.4 * (std::f64::consts::TAU * y / 75.0).cos())
            })
            .collect();
        let mut t = Table::new();
        t.push(
            ColumnSpec::new("y", "r_s", "lane separation"),
            ColumnData::F64(ys.clone()),
        )
        .push(
            ColumnSpec::new("c", "(r_s k/b)^2", "C(y)"),
            ColumnData::F64(c),
        )
        .push(
            ColumnSpec::new("count", "1", "pairs"),
            ColumnData::F64(vec![1000.0; ys.len()]),
        );
        write_table(&dir.join("corr.parquet"), &t).unwrap();
        // Δv PDFs: exponential |Δv| with a width set by the rate; the φ = 0.83 job stores
        // the component as a numeric code to exercise the normalisation.
        let width = j.rate * (1.0 + 10.0 * dphi.abs());
        let mut comp = Vec::new();
        let (mut lo, mut hi, mut cnt, mut pdf) = (vec![], vec![], vec![], vec![]);
        for (code, name) in [(0.0, "abs"), (1.0, "x")] {
            for k in 0..60 {
                let (a, b) = if code == 0.0 {
                    (k as f64 * 0.25 * width, (k + 1) as f64 * 0.25 * width)
                } else {
                    (
                        (k as f64 - 30.0) * 0.2 * width,
                        (k as f64 - 29.0) * 0.2 * width,
                    )
                };
                let m = 0.5 * (a + b) / width;
                let p = if code == 0.0 {
                    (-m).exp() / width
                } else {
                    (-m.abs()).exp() / (2.0 * width)
                };
                comp.push((code, name));
                lo.push(a);
                hi.push(b);
                pdf.push(p);
                cnt.push((p * (b - a) * 1e5).round());
            }
        }
        let comp_data = if j.phi == 0.83 {
            ColumnData::F64(comp.iter().map(|c| c.0).collect())
        } else {
            ColumnData::Utf8(comp.iter().map(|c| c.1.to_string()).collect())
        };
        let mut t = Table::new();
        t.push(ColumnSpec::new("component", "", "component"), comp_data)
            .push(
                ColumnSpec::new("bin_lo", "r_s k/b", "bin start"),
                ColumnData::F64(lo),
            )
            .push(
                ColumnSpec::new("bin_hi", "r_s k/b", "bin end"),
                ColumnData::F64(hi),
            )
            .push(
                ColumnSpec::new("count", "1", "contacts in bin"),
                ColumnData::F64(cnt),
            )
            .push(
                ColumnSpec::new("pdf", "b/(r_s k)", "probability density"),
                ColumnData::F64(pdf),
            );
        write_table(&dir.join("dv_hist.parquet"), &t).unwrap();
    }
}

/// Builds the fixture sweep and returns its results folder.
fn fabricate() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("collect-fixture");
    let _ = std::fs::remove_dir_all(&root);
    let results = root.join("results").join("fixture");
    let jobs = results.join("jobs");
    let target = 10.0;
    for &phi in &PHIS {
        for &rate in &RATES {
            for seed in 0..2 {
                let partial = phi == 0.87 && rate == 1e-5 && seed == 1;
                fabricate_job(
                    &jobs,
                    &Job {
                        phi,
                        rate,
                        seed,
                        state: if partial { "partial" } else { "done" },
                        reached: Some(if partial { 3.0 } else { target }),
                    },
                    target,
                );
            }
        }
    }
    let extra = [
        Job {
            phi: 0.84,
            rate: 1e-3,
            seed: 0,
            state: "pending",
            reached: None,
        },
        Job {
            phi: 0.84,
            rate: 1e-3,
            seed: 1,
            state: "failed",
            reached: None,
        },
        Job {
            phi: 0.84,
            rate: 1e-2,
            seed: 0,
            state: "running",
            reached: Some(1.0),
        },
    ];
    for j in &extra {
        fabricate_job(&jobs, j, target);
    }
    std::fs::create_dir_all(root.join("sweeps")).unwrap();
    std::fs::write(root.join("sweeps/fixture.toml"), "# fabricated\n").unwrap();
    results
}

#[test]
fn collect_on_a_fabricated_sweep() {
    let results = fabricate();
    let opts = CollectOptions {
        fit: true,
        bootstrap: 30,
        ..CollectOptions::default()
    };
    let report = collect(&results, &opts).unwrap();
    eprintln!("{}", durian_collect::summary::summary_text(&report));
    assert_eq!(report.jobs_found, 53);
    assert_eq!(report.averaged.len(), 50);
    let skipped: Vec<&str> = report.skipped.iter().map(|s| s.1.as_str()).collect();
    assert_eq!(skipped.len(), 3, "{skipped:?}");
    assert!(
        skipped.iter().any(|s| s.contains("did not converge")),
        "{skipped:?}"
    );
    assert!(
        skipped
            .iter()
            .any(|s| s.contains("0 samples after the transient")),
        "{skipped:?}"
    );

    let tables = results.join("tables");
    let fc = read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert_eq!(fc.num_rows(), 50);
    let complete = fc.bool("complete").unwrap();
    assert_eq!(
        complete.iter().filter(|c| !**c).count(),
        1,
        "one partial job"
    );
    assert_eq!(fc.column("sxy_e").unwrap().spec.unit, "k");
    assert_eq!(fc.column("sxy_tot_err").unwrap().spec.unit, "k");

    // Error bars are honest: the time averages scatter around the model value as their errors
    // say. Noise is AR(1) with 15 % amplitude; over 50 jobs, ≥ 85 % should be within 2σ
    // (95 % expected) and none beyond 5σ.
    let (phi, rate) = (fc.f64("phi").unwrap(), fc.f64("shear_rate").unwrap());
    let (m, e) = (fc.f64("sxy_e").unwrap(), fc.f64("sxy_e_err").unwrap());
    let pulls: Vec<f64> = (0..50)
        .map(|i| (m[i] - sigma_e(phi[i], rate[i])) / e[i])
        .collect();
    let within2 = pulls.iter().filter(|p| p.abs() < 2.0).count();
    eprintln!(
        "pulls: {within2}/50 within 2σ, max |pull| {:.2}",
        pulls.iter().fold(0.0f64, |a, p| a.max(p.abs()))
    );
    assert!(within2 >= 42, "{pulls:?}");
    assert!(pulls.iter().all(|p| p.abs() < 5.0), "{pulls:?}");
    // The transient overshoot (×3 at strain 0) must be gone: only the job whose z creeps
    // drifts, and by z.
    let drifting = fc.bool("drifting").unwrap();
    let worst = fc.utf8("drift_worst").unwrap();
    for i in (0..50).filter(|&i| drifting[i]) {
        let z = fc.f64(&format!("{}_drift", worst[i])).unwrap()[i];
        eprintln!(
            "drifting: {} {} z={z:.2}",
            fc.utf8("job").unwrap()[i],
            worst[i]
        );
    }
    let jobs_col = fc.utf8("job").unwrap();
    let creeping = format!("phi{}-rate{:e}-s0", PHIS[0], RATES[0]);
    for i in 0..fc.num_rows() {
        let expect = jobs_col[i].starts_with(&format!("{creeping}-"));
        assert_eq!(drifting[i], expect, "{}", jobs_col[i]);
        if expect {
            assert!(worst[i] == "z" || worst[i] == "z_nr", "{}", worst[i]);
        }
    }
    // n_eff ≈ n/(2τ) = 1275/9 for the 49 full jobs; measured −4 % (the error is the larger of
    // the blocking and τ estimates, which biases it slightly up).
    let neff = fc.f64("sxy_e_neff").unwrap();
    let mean_neff = neff.iter().sum::<f64>() / 50.0;
    eprintln!("mean n_eff {mean_neff:.1}");
    assert!(
        (mean_neff / (8.5 * PER_STRAIN / 9.0) - 1.0).abs() < 0.25,
        "neff {mean_neff}"
    );
    let reliable = fc.bool("reliable").unwrap().iter().filter(|r| **r).count();
    assert!(reliable >= 48, "{reliable} reliable jobs");

    let fp = read_table(&tables.join("flow_points.parquet")).unwrap();
    assert_eq!(fp.num_rows(), 25);
    // Each quantity's own flag: at the creeping point z is flagged, σᵉxy is not.
    let at = (0..25)
        .find(|&i| {
            fp.f64("phi").unwrap()[i] == PHIS[0] && fp.f64("shear_rate").unwrap()[i] == RATES[0]
        })
        .unwrap();
    assert!(fp.bool("drifting").unwrap()[at]);
    assert!(!fp.bool("z_reliable").unwrap()[at]);
    assert!(fp.bool("sxy_e_reliable").unwrap()[at]);
    let fully = fp
        .bool("sxy_e_reliable")
        .unwrap()
        .iter()
        .filter(|r| **r)
        .count();
    assert!(fully >= 23, "{fully} points with a reliable sxy_e");
    assert!(fp.u64("seeds").unwrap().iter().all(|&s| s == 2));
    assert_eq!(
        fp.bool("complete").unwrap().iter().filter(|c| !**c).count(),
        1
    );

    let samples = read_table(&tables.join("samples.parquet")).unwrap();
    // 49 full jobs × 1500 + partial 450 + running 150.
    assert_eq!(samples.num_rows(), 49 * 1500 + 450 + 150);
    assert!(samples.column("sxy_e").is_some() && samples.bool("after_transient").is_some());

    let corr = read_table(&tables.join("corr.parquet")).unwrap();
    // 10 finished jobs plus the running one at rate 1e-2 wrote C(y).
    assert_eq!(corr.num_rows(), 11 * 76);
    let dv = read_table(&tables.join("dv_hist.parquet")).unwrap();
    let comps = dv.utf8("component").unwrap();
    assert!(
        comps.iter().all(|c| c == "abs" || c == "x"),
        "codes normalised"
    );

    // The fit recovers the fixture's collapse from 5 densities × 5 rates.
    let fit = report.fit.clone().expect("fit ran");
    eprintln!("fit: {fit:?}");
    let p = fit.params;
    assert!((p.phi_j - TRUTH.phi_j).abs() < 0.003, "{p:?}");
    assert!((p.q - TRUTH.q).abs() < 0.1, "{p:?}");
    let collapse_t = read_table(&tables.join("collapse.parquet")).unwrap();
    assert_eq!(
        collapse_t.metadata.get("params_source").map(String::as_str),
        Some("fit")
    );
    // The default window is γ̇ < 10⁻² (thesis §2.3.1): no point at or above it is collapsed.
    assert!(collapse_t
        .f64("shear_rate")
        .unwrap()
        .iter()
        .all(|&r| r < 1e-2));
    // The quoted error is stat ⊕ sys, both recorded, and every window fitted is in its table.
    let meta = |k: &str| collapse_t.metadata[k].parse::<f64>().unwrap();
    let total = meta("phi_j_stat").hypot(meta("phi_j_sys"));
    assert!((meta("phi_j_err") - total).abs() <= 1e-12 * total.max(1e-300));
    assert!(meta("chi2_dof").is_finite() && meta("chi2_dof") > 0.0);
    let fits = read_table(&tables.join("collapse_fits.parquet")).unwrap();
    let roles = fits.utf8("role").unwrap();
    assert_eq!(roles[0], "default");
    assert_eq!(roles.len(), fit.windows.len());
    assert_eq!(fits.f64("phi_j").unwrap()[0], p.phi_j);

    // check.json exists and quotes a value that is really in the table.
    let check: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tables.join("check.json")).unwrap()).unwrap();
    let first_phi = check["tables"]["flow_curves.parquet"]["values"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["column"] == "phi" && v["row"] == 0)
        .unwrap()["value"]
        .as_f64()
        .unwrap();
    assert_eq!(first_phi, phi[0]);

    // Collect is deterministic and leaves no temporary files.
    let report2 = collect(&results, &opts).unwrap();
    assert_eq!(report2.fit, report.fit);
    assert_eq!(read_table(&tables.join("flow_curves.parquet")).unwrap(), fc);
    for entry in std::fs::read_dir(&tables).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "temporary file {name} left behind");
    }

    // The committed schema document is what collect generates.
    let generated = std::fs::read_to_string(tables.join("SCHEMA.md")).unwrap();
    let committed_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("SCHEMA.md");
    if std::env::var_os("UPDATE_SCHEMA").is_some() {
        std::fs::write(&committed_path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&committed_path).unwrap_or_default();
    assert!(
        committed == generated,
        "crates/collect/SCHEMA.md is stale: rerun with UPDATE_SCHEMA=1"
    );
}

#[test]
fn sweep_file_argument_and_given_parameters() {
    // A separate folder so this test can run in parallel with the one above.
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("collect-given");
    let _ = std::fs::remove_dir_all(&root);
    let jobs = root.join("results/given/jobs");
    for &phi in &[0.80, 0.87] {
        for &rate in &[1e-4, 1e-3, 1e-2] {
            fabricate_job(
                &jobs,
                &Job {
                    phi,
                    rate,
                    seed: 0,
                    state: "done",
                    reached: Some(4.0),
                },
                4.0,
            );
        }
    }
    let dir = durian_collect::jobs::resolve_results_dir(
        Path::new("sweeps/given.toml"),
        &root.join("results"),
    )
    .unwrap();
    let opts = CollectOptions {
        phi_j: Some(0.84),
        transient: Some(2.0),
        ..CollectOptions::default()
    };
    let report = collect(&dir, &opts).unwrap();
    let (params, _, _) = report
        .collapse
        .unwrap_or_else(|| panic!("{:?}", report.warnings));
    assert_eq!(
        params,
        CollapseParams {
            phi_j: 0.84,
            ..CollapseParams::THESIS
        }
    );
    let fc = read_table(&dir.join("tables/flow_curves.parquet")).unwrap();
    assert!(fc.f64("transient").unwrap().iter().all(|&t| t == 2.0));
    assert!(fc.u64("n_samples").unwrap().iter().all(|&n| n == 301));
    assert!(!dir.join("tables/corr.parquet").exists() || fc.num_rows() > 0);
}
