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
