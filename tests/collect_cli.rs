//! `durian collect` as a user meets it: after a real (tiny) sweep, on a plain folder, and on
//! bad input. The numbers themselves are tested in `crates/collect`; this checks the wiring
//! between `durian sweep run`'s output and `collect`'s data contract.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn durian() -> Command {
    Command::cargo_bin("durian").expect("binary built")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("durian-collect-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("sweeps")).unwrap();
    d
}

/// 2 densities × 2 rates of ~40 bubbles for 2 strain units: seconds, not minutes.
const TINY: &str = r#"description = "collect CLI test"
[base]
box_size = 14.0
strain = 2
transient = 0.5
seed = 3
[axes]
phi = [0.82, 0.87]
shear_rate = [1e-2, 3e-2]
"#;

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn collect_after_a_tiny_sweep_writes_every_table() {
    let d = tmp("sweep");
    let sweep = d.join("sweeps/tiny.toml");
    std::fs::write(&sweep, TINY).unwrap();
    let results = d.join("results");
    durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .assert()
        .success();
    let out = durian()
        .arg("collect")
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = stdout(&out);
    assert!(
        text.contains("4 job folders, 4 averaged, 0 skipped"),
        "{text}"
    );
    let tables = results.join("tiny/tables");
    for t in [
        "flow_curves.parquet",
        "flow_points.parquet",
        "samples.parquet",
        "check.json",
        "SCHEMA.md",
    ] {
        assert!(tables.join(t).is_file(), "{t} missing");
    }
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert_eq!(fc.num_rows(), 4);
    assert!(
        fc.bool("complete").unwrap().iter().all(|&c| c),
        "all jobs done"
    );
    // The solver's units reach the tables.
    assert_eq!(fc.column("sxy_e").unwrap().spec.unit, "k");
    let transient = fc.f64("transient").unwrap();
    assert!(
        transient.iter().all(|&t| t == 0.5),
        "scene transient used: {transient:?}"
    );
    // Shearing needs a positive elastic shear stress at φ = 0.87 (the yield-stress side).
    let (phi, sxy) = (fc.f64("phi").unwrap(), fc.f64("sxy_tot").unwrap());
    assert!(
        phi.iter().zip(sxy).all(|(&p, &s)| p < 0.85 || s > 0.0),
        "{sxy:?}"
    );

    // A killed collect leaves `.<table>.tmp-<pid>`; the next run removes it (its pid is gone)
    // and keeps a live writer's (pid 1 is always alive).
    let dead = std::process::Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait_with_output().unwrap();
    let stale = tables.join(format!(".flow_curves.parquet.tmp-{dead_pid}"));
    let live = tables.join(".samples.parquet.tmp-1");
    std::fs::write(&stale, b"torn").unwrap();
    std::fs::write(&live, b"busy").unwrap();

    // A results folder works as input too, and --transient overrides the scenes.
    let out = durian()
        .arg("collect")
        .arg(results.join("tiny"))
        .args(["--transient", "1.0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert!(fc.f64("transient").unwrap().iter().all(|&t| t == 1.0));
    assert!(!stale.exists(), "a dead collect's temporary file stays");
    assert!(live.exists(), "a live writer's temporary file was removed");
    assert!(
        stdout(&out).contains("removed 1 temporary file(s) a killed collect left"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn collect_fit_with_two_densities_warns_and_still_writes_tables() {
    let d = tmp("fit");
    let sweep = d.join("sweeps/tiny.toml");
    std::fs::write(&sweep, TINY).unwrap();
    let results = d.join("results");
    durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .assert()
        .success();
    let out = durian()
        .arg("collect")
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .args(["--fit", "--bootstrap", "5"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout(&out).contains("needs at least 4 densities"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn collect_rejects_a_folder_without_jobs() {
    let d = tmp("bad");
    let out = durian().arg("collect").arg(&d).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a results folder"), "{err}");
    let out = durian()
        .arg("collect")
        .arg(Path::new("sweeps/does_not_exist.toml"))
        .arg("--results")
        .arg(&d)
        .output()
        .unwrap();
    assert!(!out.status.success());
}
