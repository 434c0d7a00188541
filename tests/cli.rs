//! The `durian` binary as a user meets it: `run` on good and bad scenes.

use assert_cmd::Command;
use std::path::Path;

fn durian() -> Command {
    Command::cargo_bin("durian").expect("binary built")
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("durian-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SMALL: &str =
    "phi = 0.86\nbox_size = 14.0\nshear_rate = 1e-2\nstrain = 0.2\nsample_strain = 0.01\n";

#[test]
fn run_writes_scene_series_final_and_summary_deterministically() {
    let d = tmp("run");
    let scene = write(&d, "s.toml", SMALL);
    for out in ["a", "b"] {
        durian()
            .args(["run", "--quiet"])
            .arg(&scene)
            .arg("--out")
            .arg(d.join(out))
            .assert()
            .success();
    }
    for f in ["scene.json", "series.parquet", "final.json", "summary.json"] {
        assert!(d.join("a").join(f).is_file(), "{f} missing");
    }
    let a = std::fs::read(d.join("a/series.parquet")).unwrap();
    let b = std::fs::read(d.join("b/series.parquet")).unwrap();
    assert_eq!(a, b, "same scene and seed must give identical series");
    // The final configuration starts another run.
    let phi: f64 = {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("a/scene.json")).unwrap()).unwrap();
        v["phi"].as_f64().unwrap()
    };
    let next = write(
        &d,
        "next.toml",
        &format!(
            "phi = {phi}\nshear_rate = 1e-2\nstrain = 0.05\ninit = {{ file = \"{}\" }}\n",
            d.join("a/final.json").display()
        ),
    );
    durian()
        .args(["run", "--quiet"])
        .arg(&next)
        .arg("--out")
        .arg(d.join("c"))
        .assert()
        .success();
}

#[test]
fn bad_scenes_exit_2_naming_the_key_and_write_nothing() {
    let d = tmp("bad");
    let cases = [
        ("phi = -0.2\n", "phi"),
        (
            "phi = 0.85\nshear_rat = 1e-3\n",
            "did you mean `shear_rate`",
        ),
        ("shear_rate = -1e-3\n", "shear_rate"),
        ("solver = \"direct\"\ncg_tol = 1e-8\n", "cg_tol"),
        ("dt = 1.5\n", "dt"),
        ("phi = 0.85\nn = 1\n", "`n`"),
        ("phi = \"dense\"\n", "phi"),
        ("phi = nan\n", "phi"),
        ("box_size = 3.0\nphi = 0.9\n", "four large radii"),
        ("", "scene file is empty"),
        ("# only a comment\n", "sets no key"),
        // Issue 29 F4: these ran N = 1028 for 20 strain units of defaults.
        ("[scene]\n", "the [scene] table sets no key"),
        ("scene = {}\n", "the [scene] table sets no key"),
        ("shear_rate = 1e-320\n", "at most 1e12 steps"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let scene = write(&d, &format!("bad{i}.toml"), text);
        let out = d.join(format!("out{i}"));
        let a = durian()
            .args(["run", "--quiet"])
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2);
        let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        assert!(
            err.contains(needle),
            "case {text:?}: stderr {err:?} lacks {needle:?}"
        );
        assert!(!out.exists(), "case {text:?} wrote {out:?}");
    }
}

#[test]
fn readme_scene_reference_and_explain_list_every_key() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    let out = durian().args(["scene", "--explain"]).assert().success();
    let explain = String::from_utf8_lossy(&out.get_output().stdout).to_string();
    for key in durian_core::scene::SCENE_KEYS {
        assert!(
            readme.contains(&format!("`{key}`")),
            "README scene reference lacks `{key}`"
        );
        assert!(
            explain.lines().any(|l| l.starts_with(key)),
            "scene --explain lacks {key}"
        );
    }
}

#[test]
fn fifos_and_devices_as_scene_sweep_or_init_files_are_refused_at_once() {
    // Issue 29: a FIFO as scene, sweep or init file blocked forever (open waits for a writer);
    // init = { file = "/dev/zero" } read 2 GiB before refusing.
    let d = tmp("fifo");
    let fifo = d.join("f.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    for cmd in [
        &["scene"][..],
        &["run", "--quiet", "--out", "/nonexistent/x"][..],
        &["sweep", "plan"][..],
    ] {
        let a = durian()
            .args(cmd)
            .arg(&fifo)
            .timeout(std::time::Duration::from_secs(20))
            .assert()
            .code(2);
        let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        assert!(
            err.contains("is a FIFO or socket, not a file"),
            "{cmd:?}: {err}"
        );
    }
    for init in ["/dev/zero", fifo.to_str().unwrap()] {
        let scene = write(
            &d,
            "init.toml",
            &format!("phi = 0.85\ninit = {{ file = \"{init}\" }}\n"),
        );
        let a = durian()
            .args(["run", "--quiet", "--out"])
            .arg(d.join("never"))
            .arg(&scene)
            .timeout(std::time::Duration::from_secs(20))
            .assert()
            .code(2);
        let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
        assert!(err.contains("not a regular file"), "{init}: {err}");
        assert!(!d.join("never").exists());
    }
}

#[test]
fn devices_and_empty_files_are_refused_at_once() {
    // /dev/zero once grew to 4.4 GB in 5 s; /dev/null ran a scene of defaults.
    for (file, want) in [
        ("/dev/zero", "larger than the limit of 1024 KiB"),
        ("/dev/null", "scene file is empty"),
    ] {
        for cmd in [
            &["scene"][..],
            &["run", "--quiet", "--out", "/nonexistent/x"][..],
        ] {
            let a = durian()
                .args(cmd)
                .arg(file)
                .timeout(std::time::Duration::from_secs(20))
                .assert()
                .code(2);
            let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
            assert!(err.contains(want), "{cmd:?} {file}: {err}");
        }
    }
}

#[test]
fn a_closed_pipe_is_not_a_crash() {
    // `durian scene --explain | head` once exited 101 with "failed printing to stdout".
    // The reading end is closed before durian starts, so every write meets EPIPE.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_durian"))
        .args(["scene", "--explain"])
        .env("RUST_BACKTRACE", "1")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
}

#[test]
fn a_closed_stderr_is_not_a_crash_either() {
    // `durian sweep run … 2>&1 | head -1` once killed the job thread at its first log line
    // ("failed printing to stderr: Broken pipe", exit 101); `durian run` too. Both must finish
    // their work with every stderr write meeting EPIPE.
    let d = tmp("stderr");
    let scene = write(
        &d,
        "s.toml",
        "phi = 0.85\nn = 30\nshear_rate = 1e-2\nstrain = 0.05\n",
    );
    std::fs::create_dir_all(d.join("sweeps")).unwrap();
    std::fs::write(
        d.join("sweeps/tiny.toml"),
        "[base]\nn = 30\nstrain = 0.05\n[axes]\nphi = [0.84, 0.86]\nshear_rate = [1e-2]\n",
    )
    .unwrap();
    let runs: [Vec<std::ffi::OsString>; 2] = [
        vec![
            "run".into(),
            scene.into(),
            "--out".into(),
            d.join("run").into(),
        ],
        vec![
            "sweep".into(),
            "run".into(),
            d.join("sweeps/tiny.toml").into(),
            "--progress".into(),
            "never".into(),
        ],
    ];
    for args in runs {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_durian"))
            .args(&args)
            .stdout(std::process::Stdio::null())
            .stderr(writer)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}");
    }
    assert!(d.join("run/summary.json").is_file());
    let jobs: Vec<_> = std::fs::read_dir(d.join("results/tiny/jobs"))
        .unwrap()
        .collect();
    assert_eq!(jobs.len(), 2);
    for j in jobs {
        assert!(j.unwrap().path().join("outputs.json").is_file());
    }
}

#[test]
fn run_stopped_by_sigterm_checkpoints_exits_75_and_resumes_bit_identically() {
    // `durian run` once kept everything in memory and died on SIGTERM, losing the whole run.
    let d = tmp("resume");
    let scene = write(
        &d,
        "long.toml",
        "phi = 0.88\nn = 100\nshear_rate = 2e-4\nstrain = 3\ntransient = 0.5\ndt = 0.1\n",
    );
    let cmd = |out: &str, extra: &[&str]| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_durian"));
        c.args(["run", "--quiet"])
            .arg(&scene)
            .arg("--out")
            .arg(d.join(out))
            .args(extra);
        c
    };
    let reference = cmd("ref", &[]).output().unwrap();
    assert!(reference.status.success(), "{reference:?}");
    let ckpts = |dir: &Path| -> usize {
        std::fs::read_dir(dir).map_or(0, |r| {
            r.filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".ckpt")
            })
            .count()
        })
    };
    let int = d.join("int");
    let child = cmd("int", &["--checkpoint-wall", "0"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while ckpts(&int) == 0 {
        assert!(t0.elapsed().as_secs() < 60, "no checkpoint was written");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(75), "{err}");
    assert!(
        err.contains("run the same command again to resume"),
        "{err}"
    );
    assert!(ckpts(&int) > 0);
    assert!(
        !int.join("final.json").exists(),
        "a stopped run has no final configuration"
    );
    let out = cmd("int", &["--checkpoint-wall", "0"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("resuming from checkpoint"), "{err}");
    assert_eq!(ckpts(&int), 0, "a finished run keeps no checkpoint");
    for f in ["series.parquet", "final.json", "scene.json"] {
        let (a, b) = (
            std::fs::read(d.join("ref").join(f)).unwrap(),
            std::fs::read(int.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs from the uninterrupted run");
    }
}

#[test]
fn rkc_run_writes_its_step_table_and_statistics() {
    let d = tmp("rkc");
    let scene = write(
        &d,
        "s.toml",
        &format!("{SMALL}shear_rate = 1e-4\nintegrator = \"rkc\"\ndt_tol = 0.3\n")
            .replace("shear_rate = 1e-2\n", ""),
    );
    durian()
        .args(["run", "--quiet"])
        .arg(&scene)
        .arg("--out")
        .arg(d.join("a"))
        .assert()
        .success();
    assert!(d.join("a/steps.parquet").is_file(), "steps.parquet missing");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("a/summary.json")).unwrap()).unwrap();
    let a = &summary["adaptive"];
    let accepted = a["accepted"].as_u64().unwrap();
    assert_eq!(accepted, summary["steps"].as_u64().unwrap());
    // 0.2 strain at 1e-4 is 2000 forward-Euler steps of Δt = 1; the adaptive steps are longer.
    assert!(accepted < 2000, "{accepted} steps");
    assert!(a["dt_max"].as_f64().unwrap() > 1.0);
    assert_eq!(
        a["dt_hist"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .sum::<u64>(),
        accepted
    );
    // A tolerance outside its range is refused naming the key and the range, nothing written.
    let bad = write(&d, "bad.toml", "integrator = \"rkc\"\ndt_tol = 2.0\n");
    let out = durian()
        .args(["run", "--quiet"])
        .arg(&bad)
        .arg("--out")
        .arg(d.join("bad"))
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let err = String::from_utf8_lossy(&out);
    assert!(err.contains("dt_tol") && err.contains("[1e-6, 1]"), "{err}");
    assert!(!d.join("bad").exists());
}

#[test]
fn a_bad_set_value_is_blamed_on_set_and_a_bad_file_value_on_the_file() {
    let d = tmp("set-blame");
    let scene = write(&d, "s.toml", SMALL);
    let out = durian()
        .args(["run", "--quiet"])
        .arg(&scene)
        .args(["--set", "phi=2", "--out"])
        .arg(d.join("o"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--set: scene key `phi` = 2 is out of range"),
        "{err}"
    );
    let bad = write(&d, "b.toml", &SMALL.replace("phi = 0.86", "phi = 2.0"));
    let out = durian()
        .args(["run", "--quiet"])
        .arg(&bad)
        .args(["--set", "strain=0.1", "--out"])
        .arg(d.join("o"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("b.toml: scene key `phi`"), "{err}");
    assert!(!d.join("o").exists());
}

#[test]
fn run_on_a_sweep_file_points_to_sweep_run() {
    let d = tmp("run-sweep-file");
    let f = write(&d, "x.toml", "[base]\nn = 40\n[axes]\nphi = [0.85, 0.9]\n");
    let out = durian().args(["run"]).arg(&f).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("this is a sweep file"), "{err}");
    assert!(err.contains("durian sweep run"), "{err}");
}

#[test]
fn run_never_silently_replaces_another_scenes_results() {
    let d = tmp("run-other-scene");
    write(&d, "s.toml", SMALL);
    // Default folders: --set values name the folder, so the two runs land side by side.
    for set in [None, Some("phi=0.9")] {
        let mut c = durian();
        c.current_dir(&d).args(["run", "--quiet", "s.toml"]);
        if let Some(s) = set {
            c.args(["--set", s]);
        }
        c.assert().success();
    }
    assert!(d.join("results/run/s/series.parquet").is_file());
    assert!(d.join("results/run/s+phi=0.9/series.parquet").is_file());
    // An explicit --out that holds another scene is refused, naming the key that differs.
    let before = std::fs::read(d.join("results/run/s/series.parquet")).unwrap();
    let out = durian()
        .current_dir(&d)
        .args([
            "run",
            "--quiet",
            "s.toml",
            "--set",
            "phi=0.9",
            "--out",
            "results/run/s",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("holds the results of another scene (`phi` 0.86 → 0.9"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(d.join("results/run/s/series.parquet")).unwrap(),
        before
    );
    // A scene.json written by an older durian, before an optional key existed, is the same
    // scene: the same run into that folder is accepted.
    let sj = d.join("results/run/s/scene.json");
    let mut old: serde_json::Value = serde_json::from_slice(&std::fs::read(&sj).unwrap()).unwrap();
    assert!(old
        .as_object_mut()
        .unwrap()
        .remove("observe_from")
        .is_some());
    std::fs::write(&sj, serde_json::to_vec_pretty(&old).unwrap()).unwrap();
    durian()
        .current_dir(&d)
        .args(["run", "--quiet", "s.toml", "--out", "results/run/s"])
        .assert()
        .success();
}

#[test]
fn contradicting_size_keys_are_refused_and_a_set_size_replaces_the_other() {
    let d = tmp("size-keys");
    for (name, text, want) in [
        (
            "nb.toml",
            "n = 100\nbox_size = 30\n",
            "`n` and `box_size` are both given",
        ),
        (
            "ib.toml",
            "init = { file = \"x.json\" }\nbox_size = 30\n",
            "so `box_size` would be ignored",
        ),
    ] {
        let f = write(&d, name, text);
        let out = durian().arg("run").arg(&f).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{err}");
    }
    // SMALL sets box_size; --set n replaces it instead of contradicting it.
    let scene = write(&d, "s.toml", SMALL);
    durian()
        .args(["run", "--quiet"])
        .arg(&scene)
        .args(["--set", "n=30", "--out"])
        .arg(d.join("o"))
        .assert()
        .success();
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("o/scene.json")).unwrap()).unwrap();
    assert_eq!(s["n"], 30);
    // --set init = { file } replaces box_size too: the run starts from that configuration.
    let init = format!("init={{file=\"{}\"}}", d.join("o/final.json").display());
    durian()
        .args(["run", "--quiet"])
        .arg(&scene)
        .args(["--set", &init, "--out"])
        .arg(d.join("i"))
        .assert()
        .success();
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("i/scene.json")).unwrap()).unwrap();
    assert_eq!(s["n"], 30, "N from the file");
}
