//! `durian sweep status`: the JSON document a script reads (`--json`, schema in LAYOUT.md), the
//! state filter, and an ETA that rests on measured per-job costs.

#[path = "sweep_common.rs"]
mod common;

use common::*;

const SWEEP: &str = r#"
[base]
n = 60
strain = 0.5
transient = 0.1
[axes]
phi = [0.86, 0.9]
shear_rate = [1e-3, 2e-3]
"#;

fn status_json(dir: &std::path::Path, file: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["status", file.to_str().unwrap(), "--results", "r", "--json"];
    args.extend_from_slice(extra);
    let out = sweep_cmd(dir, &args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("status --json prints one JSON document")
}

#[test]
fn status_json_reports_every_job_and_an_eta_from_measured_costs() {
    let s = Scratch::new("status-json");
    let file = s.sweep("st", SWEEP);
    let before = status_json(&s.0, &file, &[]);
    assert_eq!(before["format"], "durian-sweep-status 1");
    assert_eq!(before["jobs"].as_array().unwrap().len(), 4);
    assert_eq!(before["totals"]["by_state"]["pending"], 4);
    assert!(
        before["totals"]["eta_seconds"].is_null(),
        "no rate measured, no ETA"
    );

    let plan = |extra: &[&str]| {
        let mut args = vec!["plan", file.to_str().unwrap(), "--results", "r"];
        args.extend_from_slice(extra);
        String::from_utf8_lossy(&sweep_cmd(&s.0, &args).output().unwrap().stdout).into_owned()
    };
    assert!(plan(&[]).contains("projected: "), "{}", plan(&[]));
    assert!(plan(&[]).contains("at an assumed"), "{}", plan(&[]));

    // Two of the four jobs done.
    let out = run(
        &s.0,
        &file,
        "r",
        &["--job", "phi0.86_gd0.001", "--job", "phi0.9_gd0.001"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = status_json(&s.0, &file, &["-j", "1"]);
    let totals = &doc["totals"];
    assert_eq!(totals["by_state"]["done"], 2);
    assert_eq!(totals["by_state"]["pending"], 2);
    assert_eq!(totals["measured_jobs"], 2);
    assert_eq!(totals["remaining_jobs"], 2);
    let eta = totals["eta_seconds"]
        .as_f64()
        .expect("an ETA once rates are measured");
    let longest = totals["longest_job_seconds"].as_f64().unwrap();
    assert!(eta > 0.0 && eta >= longest, "{eta} vs {longest}");
    let jobs = doc["jobs"].as_array().unwrap();
    let left: f64 = jobs.iter().filter_map(|j| j["eta_seconds"].as_f64()).sum();
    assert!(
        (left - eta).abs() <= 1e-9 * eta,
        "one worker runs them in turn: {left} vs {eta}"
    );
    for j in jobs {
        match j["state"].as_str().unwrap() {
            "done" => {
                assert!(j["elapsed_seconds"].as_f64().unwrap() > 0.0, "{j}");
                assert!(j["steps_per_second"].as_f64().unwrap() > 0.0, "{j}");
                assert!(j["eta_seconds"].is_null(), "{j}");
            }
            "pending" => {
                assert_eq!(j["eta_measured"], false, "{j}");
                assert!(j["eta_seconds"].as_f64().unwrap() > 0.0, "{j}");
            }
            other => panic!("unexpected state {other}"),
        }
    }

    // The plan's projection now rests on this sweep's own costs.
    assert!(
        plan(&[]).contains("from the measured costs of 2 of its jobs"),
        "{}",
        plan(&[])
    );

    // The filter keeps the rows asked for; the totals still count every job.
    let pending = status_json(&s.0, &file, &["--state", "pending"]);
    let names: Vec<&str> = pending["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["phi0.86_gd0.002", "phi0.9_gd0.002"]);
    assert_eq!(pending["totals"]["jobs"], 4);
    let out = sweep_cmd(
        &s.0,
        &[
            "status",
            file.to_str().unwrap(),
            "--results",
            "r",
            "--state",
            "finished",
        ],
    )
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("finished"));
}

#[test]
fn set_overrides_make_a_separate_quick_test_sweep() {
    let s = Scratch::new("sweep-set");
    let file = s.sweep("st", SWEEP);
    let out = run(&s.0, &file, "r", &["--set", "n=40", "--set", "strain=0.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !s.0.join("r/st").exists(),
        "the unmodified sweep's folder is not touched"
    );
    let jobs = job_dirs(&s.0.join("r"), "st+n=40+strain=0.2");
    assert_eq!(jobs.len(), 4);
    for j in &jobs {
        assert_eq!(state(j), "done");
        let scene: serde_json::Value =
            serde_json::from_slice(&std::fs::read(j.join("scene.json")).unwrap()).unwrap();
        assert_eq!(scene["n"], 40);
        assert_eq!(scene["strain"], 0.2);
    }
    // Status and collect find it with the same overrides.
    let doc = status_json(&s.0, &file, &["--set", "n=40", "--set", "strain=0.2"]);
    assert_eq!(doc["totals"]["by_state"]["done"], 4);
    // A key that is not a scene key is refused naming --set and the likely key.
    let out = run(&s.0, &file, "r", &["--set", "strian=0.2"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--set strian: not a scene key (did you mean `strain`?)"),
        "{err}"
    );
}

#[test]
fn running_jobs_log_thermo_lines_unless_switched_off() {
    let s = Scratch::new("thermo");
    let file = s.sweep(
        "th",
        "[base]\nn = 200\nstrain = 0.6\n[axes]\nphi = [0.86]\nshear_rate = [1e-3]\n",
    );
    let out = run(&s.0, &file, "on", &["--thermo-every", "0.001"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let job = job_dirs(&s.0.join("on"), "th").remove(0);
    let l = log(&job);
    let line = l
        .lines()
        .find(|l| l.contains(" thermo strain "))
        .expect("a thermo line");
    for field in [" sxy_e ", " p_e ", " z ", " E ", " steps/s "] {
        assert!(line.contains(field), "{line}");
    }
    assert!(String::from_utf8_lossy(&out.stderr).contains("thermo strain"));
    let out = run(&s.0, &file, "off", &["--thermo-every", "0"]);
    assert!(out.status.success());
    let job = job_dirs(&s.0.join("off"), "th").remove(0);
    assert!(!log(&job).contains("thermo"), "{}", log(&job));
    // Out of range: the range is named, and 1e300 is not echoed as 300 digits (issue 29).
    for bad in ["-1", "1e20", "1e300"] {
        let arg = format!("--thermo-every={bad}");
        let out = run(&s.0, &file, "bad", &[&arg]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("must be in [0, 1e9] seconds"), "{bad}: {err}");
        assert!(err.len() < 300, "{bad}: {err}");
    }
}

/// Issue 30: `--set` of an axis key replaces the axis; every sweep command says so on stderr,
/// naming the axis and the grid's points before and after (the plan alone said "0 duplicate
/// points dropped").
#[test]
fn set_of_an_axis_key_warns_naming_the_axis_and_the_counts() {
    let s = Scratch::new("sweep-set-axis");
    let file = s.sweep(
        "tiny",
        "[base]\nn = 40\nstrain = 0.05\n[axes]\nphi = [0.86, 0.9, 0.95]\nshear_rate = [1e-3, 2e-3]\n",
    );
    let want = "note: --set phi=0.95 replaces the axis `phi` (3 values) of [axes]: its 6 points \
                become 2";
    for cmd in ["plan", "status"] {
        let out = sweep_cmd(
            &s.0,
            &[
                cmd,
                file.to_str().unwrap(),
                "--results",
                "r",
                "--set",
                "phi=0.95",
            ],
        )
        .output()
        .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{cmd}: {err}");
        assert!(err.contains(want), "{cmd}: {err}");
    }
    let out = run(&s.0, &file, "r", &["--set", "phi=0.95"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains(want), "{err}");
    assert_eq!(job_dirs(&s.0.join("r"), "tiny+phi=0.95").len(), 2);
    // A key that is no axis replaces nothing: no note.
    let out = sweep_cmd(
        &s.0,
        &[
            "plan",
            file.to_str().unwrap(),
            "--results",
            "r",
            "--set",
            "strain=0.04",
        ],
    )
    .output()
    .unwrap();
    assert!(out.status.success());
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("note:"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Issue 30: a scene file given to a sweep command says to use `durian run` (as `durian run`
/// on a sweep file says to use `durian sweep run`); a missing sweep file names the nearest one.
#[test]
fn wrong_files_given_to_sweep_commands_get_a_hint() {
    let s = Scratch::new("sweep-hints");
    let scene = s.0.join("point.toml");
    std::fs::write(&scene, "phi = 0.86\nn = 40\nstrain = 0.05\n").unwrap();
    s.sweep("quick", SWEEP);
    for (file, want) in [
        ("point.toml", "point.toml: this is a scene file"),
        ("point.toml", "run it with `durian run`"),
        ("quik.toml", "(did you mean `quick.toml`?)"),
    ] {
        let out = sweep_cmd(&s.0, &["run", file, "--results", "r"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(want), "{file}: {err}");
    }
}

/// Issue 30: a done job's status agrees with itself. A fixed-step run takes one step more than
/// planned (the step sampling the target strain moves on by Δt), which `status --json` showed
/// as `step 201` of `total_steps 200` and strain 0.201/0.2.
#[test]
fn a_done_job_reports_its_own_steps_as_its_total_and_its_target_strain() {
    let s = Scratch::new("status-done-totals");
    let file = s.sweep(
        "dn",
        "[base]\nn = 40\nstrain = 0.2\n[axes]\nshear_rate = [1e-3]\n",
    );
    let out = run(&s.0, &file, "r", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = status_json(&s.0, &file, &[]);
    let job = &doc["jobs"][0];
    assert_eq!(job["state"], "done", "{job}");
    assert_eq!(job["step"], job["total_steps"], "{job}");
    assert_eq!(job["strain"], job["target_strain"], "{job}");
    assert_eq!(job["fraction"], 1.0, "{job}");
    assert_eq!(doc["totals"]["remaining_steps"], 0);
    let out = sweep_cmd(&s.0, &["status", file.to_str().unwrap(), "--results", "r"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(" 0.200/0.2 "), "{text}");
}

/// Issue 29 F5: snapshots are files, one each; `sweep plan` says how many the plan writes.
#[test]
fn plan_counts_the_snapshot_files() {
    let s = Scratch::new("plan-snapshots");
    let file = s.sweep(
        "p",
        "[base]\nn = 40\nstrain = 1\nsnapshot_every = 0.1\n[axes]\nphi = [0.86, 0.9]\n",
    );
    let out = sweep_cmd(&s.0, &["plan", file.to_str().unwrap(), "--results", "r"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("snapshots: 22 files in all, at most 11 per job"),
        "{text}"
    );
}
