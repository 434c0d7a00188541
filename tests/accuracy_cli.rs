//! `durian accuracy` as a user meets it: a tiny map (≈ 36 bubbles, 0.3 strain) and bad input.
//! The statistics themselves are tested in `crates/collect`; this checks the table's contract
//! (one row per run, a zero-error reference, refused rows without NaN) and one physical fact,
//! forward Euler's first-order trajectory error.

use assert_cmd::Command;
use durian_collect::table::read_table;
use std::path::PathBuf;

fn durian() -> Command {
    Command::cargo_bin("durian").expect("binary built")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("durian-accuracy-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const TINY: &str = "box_size = 14\nphi = 0.86\nshear_rate = 1e-2\nseed = 2\n";

#[test]
fn tiny_map_has_one_row_per_run_and_first_order_euler() {
    let d = tmp("map");
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    let out = d.join("out");
    let o = durian()
        .arg("accuracy")
        .arg(d.join("tiny.toml"))
        .args([
            "--dts",
            "0.02,0.1,0.2,2",
            "--variants",
            "euler-direct,implicit-direct",
        ])
        .args([
            "--transient",
            "0.2",
            "--window",
            "0.3",
            "--trajectory",
            "0.1",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("refused: stability bound"));
    assert!(out.join("start.json").exists());
    let t = read_table(&out.join("accuracy.parquet")).unwrap();
    // Reference (euler-direct at 0.02, not run twice) + 3 more euler + 4 implicit.
    assert_eq!(t.num_rows(), 8);
    let variant = t.utf8("variant").unwrap();
    let status = t.utf8("status").unwrap();
    let dt = t.f64("dt").unwrap();
    let rel = t.f64("sxy_e_rel").unwrap();
    let traj = t.f64("traj_max_disp").unwrap();
    let reference = t.bool("reference").unwrap();
    let r = reference.iter().position(|&b| b).unwrap();
    assert_eq!(reference.iter().filter(|&&b| b).count(), 1);
    assert_eq!((dt[r], rel[r], traj[r]), (0.02, 0.0, 0.0));
    let row = |v: &str, d: f64| {
        (0..t.num_rows())
            .find(|&i| variant[i] == v && dt[i] == d)
            .unwrap()
    };
    assert_eq!(status[row("euler-direct", 2.0)], "refused: stability bound");
    assert_eq!(status[row("implicit-direct", 2.0)], "ok");
    // Against a reference at Δt_ref, a first-order error is ∝ (Δt − Δt_ref): the expected ratio
    // between Δt = 0.2 and 0.1 is 0.18/0.08 = 2.25, not 2. Chaos and the nonlinearity of
    // contacts opening and closing move it a little over 0.1 strain; 1.3–3 still tells first
    // order (a second-order one would give (0.2² − 0.02²)/(0.1² − 0.02²) ≈ 4.1).
    let (e1, e2) = (
        traj[row("euler-direct", 0.1)],
        traj[row("euler-direct", 0.2)],
    );
    assert!(e1 > 0.0, "Δt = 0.1 must differ from the reference");
    let ratio = e2 / e1;
    assert!(
        (1.3..3.0).contains(&ratio),
        "trajectory error ratio {ratio} ({e1} → {e2})"
    );
}

#[test]
fn negative_time_step_exits_2_naming_the_flag() {
    let d = tmp("bad");
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    let out = d.join("out");
    let o = durian()
        .arg("accuracy")
        .arg(d.join("tiny.toml"))
        .args(["--dts", "0.1,-0.2", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dts"));
    assert!(!out.exists(), "bad input writes nothing");
    let o = durian()
        .arg("accuracy")
        .arg(d.join("tiny.toml"))
        .args(["--variants", "rk4-direct", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--variants"));
}

/// Runs the tiny map (euler-direct at Δt = 0.02 and 0.1) and returns its table.
fn tiny_map(
    d: &std::path::Path,
    name: &str,
    seed: u64,
    starts: &str,
) -> durian_collect::table::Table {
    let scene = d.join(format!("{name}.toml"));
    std::fs::write(&scene, TINY.replace("seed = 2", &format!("seed = {seed}"))).unwrap();
    let out = d.join(name);
    let o = durian()
        .arg("accuracy")
        .arg(&scene)
        .args(["--dts", "0.02,0.1", "--variants", "euler-direct"])
        .args([
            "--transient",
            "0.2",
            "--window",
            "0.3",
            "--trajectory",
            "0.1",
        ])
        .args(["--starts", starts, "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    read_table(&out.join("accuracy.parquet")).unwrap()
}

#[test]
fn several_starts_average_the_single_start_maps() {
    // --starts 2 from seed 2 is the maps of seeds 2 and 3 combined: means and differences
    // averaged, steps summed, and an error bar no smaller than the per-start ones allow.
    let d = tmp("starts");
    let both = tiny_map(&d, "both", 2, "2");
    let a = tiny_map(&d, "a", 2, "1");
    let b = tiny_map(&d, "b", 3, "1");
    assert!(d.join("both/start.json").exists() && d.join("both/start_seed3.json").exists());
    assert_eq!(both.num_rows(), a.num_rows());
    let col = |t: &durian_collect::table::Table, c: &str| t.f64(c).unwrap().to_vec();
    for c in ["sxy_e", "sxy_e_rel", "pressure_e_rel", "traj_max_disp"] {
        for r in 0..both.num_rows() {
            let want = 0.5 * (col(&a, c)[r] + col(&b, c)[r]);
            let got = col(&both, c)[r];
            assert!(
                (got - want).abs() <= 1e-15 * want.abs().max(1e-300),
                "{c} row {r}: {got} vs {want}"
            );
        }
    }
    let steps = |t: &durian_collect::table::Table| t.u64("steps").unwrap().to_vec();
    let reference = both.bool("reference").unwrap().to_vec();
    for (r, &is_ref) in reference.iter().enumerate() {
        assert_eq!(steps(&both)[r], steps(&a)[r] + steps(&b)[r]);
        if is_ref {
            continue; // its error is relative to its own mean, not a difference
        }
        let quad = col(&a, "sxy_e_rel_err")[r].hypot(col(&b, "sxy_e_rel_err")[r]) / 2.0;
        assert!(col(&both, "sxy_e_rel_err")[r] >= quad * (1.0 - 1e-12));
    }
    // Bad counts are refused before anything runs.
    let o = durian()
        .arg("accuracy")
        .arg(d.join("a.toml"))
        .args(["--starts", "0", "--quiet", "--out"])
        .arg(d.join("zero"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--starts"));
    assert!(!d.join("zero").exists());
}

#[test]
fn a_failed_start_keeps_the_starts_that_finished() {
    // One failing start once discarded every finished one: nothing was written.
    let d = tmp("failstart");
    let single = tiny_map(&d, "single", 2, "1");
    let scene = d.join("single.toml");
    let out = d.join("two");
    let o = durian()
        .arg("accuracy")
        .arg(&scene)
        .args(["--dts", "0.02,0.1", "--variants", "euler-direct"])
        .args([
            "--transient",
            "0.2",
            "--window",
            "0.3",
            "--trajectory",
            "0.1",
        ])
        .args(["--starts", "2", "--quiet", "--out"])
        .arg(&out)
        .env("DURIAN_ACCURACY_FAULT", "fail-start=1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("start 1 (seed 3) failed"), "{err}");
    assert!(err.contains("1 of 2 starts failed"), "{err}");
    let kept = read_table(&out.join("accuracy.parquet")).unwrap();
    assert_eq!(kept.metadata["durian.accuracy.starts"], "1");
    // What is kept is exactly start 0's map (seed 2), the single-start run.
    assert_eq!(kept.f64("sxy_e").unwrap(), single.f64("sxy_e").unwrap());
    assert_eq!(kept.u64("steps").unwrap(), single.u64("steps").unwrap());
}
