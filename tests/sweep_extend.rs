//! Extending a finished sweep: raising `strain` in the sweep file makes new jobs that continue
//! from the finished shorter ones, and their outputs are bit-identical to a from-scratch run of
//! the longer sweep, for fixed-step and adaptive integrators alike. Jobs that differ in anything
//! but the run length start from scratch.

#[path = "sweep_common.rs"]
mod common;

use common::*;

/// Full Durian and mean-field jobs with every optional measurement, so the observers' state
/// crosses the extension too. N = 100: well under a second each.
fn sweep(strain: f64, integrator: &str) -> String {
    format!(
        r#"
[base]
n = 100
strain = {strain}
transient = 0.1
corr_every = 0.1
dv_every = 0.1
# Pinned: its default follows the run length below 3 strain units (min(1.5, strain/2)).
observe_from = 0.2
snapshot_every = 0.25
integrator = "{integrator}"
[axes]
phi = [0.86, 0.9]
shear_rate = [1e-3]
dissipation = ["durian", "mean_field"]
"#
    )
}

fn ok(out: std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The job folders of `results/<sweep>` whose scene has this strain.
fn jobs_with_strain(results: &std::path::Path, strain: f64) -> Vec<std::path::PathBuf> {
    job_dirs(results, "e")
        .into_iter()
        .filter(|j| {
            let scene: serde_json::Value =
                serde_json::from_slice(&std::fs::read(j.join("scene.json")).unwrap()).unwrap();
            scene["strain"].as_f64() == Some(strain)
        })
        .collect()
}

#[test]
fn longer_strain_continues_finished_jobs_bit_identically() {
    check_extension("euler");
}

#[test]
fn adaptive_jobs_continue_from_the_last_state_they_share_with_longer_runs() {
    // rkc aims its steps at sample points, and at the end only once the end comes first: its
    // last boundary before that is the state the longer run passes through too.
    check_extension("rkc");
    check_extension("adaptive_implicit");
}

fn check_extension(integrator: &str) {
    let s = Scratch::new(&format!("extend-{integrator}"));
    let short = s.sweep("e", &sweep(0.6, integrator));
    ok(run(&s.0, &short, "ext", &[]));
    for j in job_dirs(&s.0.join("ext"), "e") {
        assert!(j.join("extend.ckpt").exists(), "{}", j.display());
    }
    let long = s.sweep("e", &sweep(1.3, integrator));
    ok(run(&s.0, &long, "ext", &[]));
    ok(run(&s.0, &long, "fresh", &[]));

    let extended = jobs_with_strain(&s.0.join("ext"), 1.3);
    let fresh = job_dirs(&s.0.join("fresh"), "e");
    assert_eq!(extended.len(), 4);
    assert_eq!(fresh.len(), 4);
    for (x, y) in extended.iter().zip(&fresh) {
        assert_eq!(x.file_name(), y.file_name(), "same job ids");
        let log = log(x);
        assert!(log.contains("extended from"), "{}: {log}", x.display());
        // From a state well into the shorter run (0.6 strain), not from its start.
        let from: f64 = log
            .split("extended from")
            .nth(1)
            .and_then(|t| t.split(" strain ").nth(1))
            .and_then(|t| t.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no strain in: {log}"));
        assert!(
            from > 0.25 && from <= 0.6,
            "extended from strain {from}: {log}"
        );
        assert!(!log.contains("started from the beginning"), "{log}");
        for f in [
            "series.parquet",
            "final.json",
            "scene.json",
            "corr.parquet",
            "dv_hist.parquet",
        ] {
            let (p, q) = (
                std::fs::read(x.join(f)).unwrap(),
                std::fs::read(y.join(f)).unwrap(),
            );
            assert!(p == q, "{f} differs in {}", x.display());
        }
        let snaps = |d: &std::path::Path| {
            let mut v: Vec<(std::ffi::OsString, Vec<u8>)> = std::fs::read_dir(d.join("snapshots"))
                .unwrap()
                .map(|e| {
                    let e = e.unwrap();
                    (e.file_name(), std::fs::read(e.path()).unwrap())
                })
                .collect();
            v.sort();
            v
        };
        let (a, b) = (snaps(x), snaps(y));
        assert!(a.len() >= 4, "snapshots: {}", a.len());
        assert!(a == b, "snapshots differ in {}", x.display());
    }
    // The short jobs are untouched and still verify.
    for j in jobs_with_strain(&s.0.join("ext"), 0.6) {
        assert_eq!(state(&j), "done");
    }
    let out = sweep_cmd(
        &s.0,
        &["verify", short.to_str().unwrap(), "--results", "ext"],
    )
    .output()
    .unwrap();
    ok(out);
}

#[test]
fn other_scenes_start_from_scratch() {
    let s = Scratch::new("extend-refused");
    // A shorter run at another density is no parent of these jobs.
    let other = s.sweep("e", &sweep(0.6, "euler").replace("[0.86, 0.9]", "[0.87]"));
    ok(run(&s.0, &other, "r", &[]));
    let long = s.sweep("e", &sweep(1.3, "euler"));
    ok(run(&s.0, &long, "r", &[]));
    for j in jobs_with_strain(&s.0.join("r"), 1.3) {
        let log = log(&j);
        assert!(log.contains("started from the beginning"), "{log}");
        assert!(!log.contains("extended from"), "{log}");
    }
}

#[test]
fn a_damaged_extension_state_is_refused_and_the_job_starts_from_scratch() {
    let s = Scratch::new("extend-damaged");
    let short = s.sweep("e", &sweep(0.6, "euler"));
    ok(run(&s.0, &short, "r", &[]));
    for j in job_dirs(&s.0.join("r"), "e") {
        let p = j.join("extend.ckpt");
        let mut b = std::fs::read(&p).unwrap();
        let k = b.len() - 10;
        b[k] ^= 0x55;
        std::fs::write(&p, b).unwrap();
    }
    let long = s.sweep("e", &sweep(1.3, "euler"));
    ok(run(&s.0, &long, "r", &[]));
    ok(run(&s.0, &long, "fresh", &[]));
    for (x, y) in jobs_with_strain(&s.0.join("r"), 1.3)
        .iter()
        .zip(&job_dirs(&s.0.join("fresh"), "e"))
    {
        let log = log(x);
        assert!(log.contains("checksum mismatch"), "{log}");
        assert!(log.contains("started from the beginning"), "{log}");
        assert_eq!(
            std::fs::read(x.join("series.parquet")).unwrap(),
            std::fs::read(y.join("series.parquet")).unwrap()
        );
    }
}
