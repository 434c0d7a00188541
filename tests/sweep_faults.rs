//! Faults that must never cost results: a corrupted or truncated checkpoint (detected by its
//! checksum, the job falls back or restarts and says so), a full disk (the run stops with a
//! clear error, the previous checkpoint stays good), a diverging job (recorded as failed, the
//! others finish), and bad sweep files (exit 2, nothing written).

#[path = "sweep_common.rs"]
mod common;

use common::*;

const SWEEP: &str = r#"
[base]
n = 100
strain = 3
transient = 0.5
# Pinned: the run times these tests aim signals at were set at this step.
dt = 0.1
[axes]
phi = [0.86, 0.9]
shear_rate = [1e-3]
"#;

fn checkpoints(job: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(job)
        .unwrap()
        .map(|e| e.unwrap().path())
        // `extend.ckpt` is kept on purpose (the state a longer job continues from).
        .filter(|p| {
            p.extension().is_some_and(|e| e == "ckpt")
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("checkpoint-"))
        })
        .collect();
    v.sort();
    v
}

/// Runs one job until it has written `n` checkpoints, then dies mid-write of checkpoint n+1.
fn partial_run(s: &Scratch, file: &std::path::Path, results: &str, n: u32) {
    let out = sweep_cmd(
        &s.0,
        &[
            "run",
            file.to_str().unwrap(),
            "--results",
            results,
            "--progress",
            "never",
            "-j",
            "1",
            "--checkpoint-wall",
            "0",
        ],
    )
    .env(
        "DURIAN_SWEEP_FAULT",
        format!("abort-in-checkpoint={}", n + 1),
    )
    .output()
    .unwrap();
    assert!(!out.status.success());
}

#[test]
fn corrupt_checkpoint_falls_back_to_the_previous_good_one() {
    let s = Scratch::new("faults-corrupt");
    let file = s.sweep("c", SWEEP);
    assert!(run(&s.0, &file, "ref", &["-j", "2"]).status.success());
    partial_run(&s, &file, "bad", 3);
    let job = job_dirs(&s.0.join("bad"), "c")
        .into_iter()
        .find(|j| !checkpoints(j).is_empty())
        .expect("a job with checkpoints");
    let cks = checkpoints(&job);
    assert_eq!(cks.len(), 2, "two checkpoints kept: {cks:?}");
    // Flip one byte in the middle of the newest checkpoint's payload.
    let newest = cks.last().unwrap();
    let mut bytes = std::fs::read(newest).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(newest, bytes).unwrap();

    let out = run(&s.0, &file, "bad", &["-j", "2"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let l = log(&job);
    assert!(l.contains("refused: checksum mismatch"), "{l}");
    assert!(l.contains("resumed from checkpoint 2"), "{l}");
    assert!(
        stderr.contains("checksum mismatch"),
        "the user is told: {stderr}"
    );
    assert!(job
        .join(format!(
            "{}.corrupt",
            newest.file_name().unwrap().to_string_lossy()
        ))
        .exists());
    assert_same_results(&s.0.join("ref"), &s.0.join("bad"), "c");
}

#[test]
fn truncated_checkpoints_restart_the_job_cleanly() {
    let s = Scratch::new("faults-truncated");
    let file = s.sweep("t", SWEEP);
    assert!(run(&s.0, &file, "ref", &["-j", "2"]).status.success());
    partial_run(&s, &file, "bad", 2);
    let job = job_dirs(&s.0.join("bad"), "t")
        .into_iter()
        .find(|j| !checkpoints(j).is_empty())
        .unwrap();
    for ck in checkpoints(&job) {
        let bytes = std::fs::read(&ck).unwrap();
        std::fs::write(&ck, &bytes[..bytes.len() * 2 / 3]).unwrap();
    }
    let out = run(&s.0, &file, "bad", &["-j", "2"]);
    assert!(out.status.success());
    let l = log(&job);
    assert_eq!(l.matches("(truncated)").count(), 2, "{l}");
    assert!(
        l.contains("no good checkpoint left; restarting cleanly"),
        "{l}"
    );
    assert_same_results(&s.0.join("ref"), &s.0.join("bad"), "t");
}

#[test]
fn full_disk_stops_with_a_clear_error_and_keeps_the_last_checkpoint() {
    let s = Scratch::new("faults-enospc");
    let file = s.sweep("f", SWEEP);
    assert!(run(&s.0, &file, "ref", &["-j", "2"]).status.success());
    for after in [4, 9, 14] {
        let out = sweep_cmd(
            &s.0,
            &[
                "run",
                file.to_str().unwrap(),
                "--results",
                "full",
                "--progress",
                "never",
                "-j",
                "1",
                "--checkpoint-wall",
                "0",
            ],
        )
        .env("DURIAN_SWEEP_FAULT", format!("enospc-after={after}"))
        .output()
        .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "a full disk is an error");
        // The progress line says FAILED; the summary once said "0 failed".
        assert!(
            stderr.contains("1 failed (1 stopped by an I/O error)"),
            "{stderr}"
        );
        assert!(
            stderr.contains("No space left on device"),
            "the message names the cause: {stderr}"
        );
        // Nothing half-written is left in place of a good file.
        for j in job_dirs(&s.0.join("full"), "f") {
            for e in std::fs::read_dir(&j).unwrap() {
                let n = e.unwrap().file_name().to_string_lossy().into_owned();
                assert!(!n.contains(".tmp-"), "temporary file left: {n}");
            }
            assert_ne!(state(&j), "done");
        }
    }
    let out = run(&s.0, &file, "full", &["-j", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resumed = job_dirs(&s.0.join("full"), "f")
        .iter()
        .any(|j| log(j).contains("resumed from checkpoint"));
    assert!(
        resumed,
        "the checkpoint written before the disk filled was used"
    );
    assert_same_results(&s.0.join("ref"), &s.0.join("full"), "f");
}

#[test]
fn a_diverging_job_is_recorded_and_the_others_finish() {
    let s = Scratch::new("faults-diverge");
    // dt = 5 is far above forward Euler's bound; `force` runs it anyway, so it must diverge.
    let file = s.sweep(
        "d",
        r#"
[base]
n = 60
strain = 1
transient = 0.2
phi = 0.9
shear_rate = 1e-2
force = true
[axes]
dt = [0.1, 5.0]
"#,
    );
    let out = run(&s.0, &file, "r", &["-j", "2"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let jobs = job_dirs(&s.0.join("r"), "d");
    let (bad, good): (Vec<_>, Vec<_>) = jobs.iter().partition(|j| state(j) == "failed");
    assert_eq!((bad.len(), good.len()), (1, 1), "{stderr}");
    assert_eq!(state(good[0]), "done");
    let err = status(bad[0])["error"].as_str().unwrap().to_string();
    assert!(err.contains("diverged"), "{err}");
    assert!(stderr.contains(&err), "the run's summary names the error");
    // Not retried by default; retried with --retry-failed (and fails the same way).
    let out = run(&s.0, &file, "r", &["-j", "2"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(log(bad[0]).matches("FAILED").count(), 1);
    let out = run(&s.0, &file, "r", &["-j", "2", "--retry-failed"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(log(bad[0]).matches("FAILED").count(), 2);
    let st = sweep_cmd(&s.0, &["status", file.to_str().unwrap(), "--results", "r"])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&st.stdout);
    assert!(
        table.contains("1 done") && table.contains("1 failed"),
        "{table}"
    );
    assert!(table.contains("diverged"), "{table}");
}

#[test]
fn bad_sweep_files_exit_2_and_write_nothing() {
    let s = Scratch::new("faults-badfile");
    let cases = [
        ("[axes]\nphee = [0.8]\n", "did you mean `phi`"),
        ("[axes]\nphi = []\n", "no value"),
        ("[axes]\nphi = [0.8, 2.0]\n", "phi=2.0"),
        ("[axes]\nphi = { from = 0, to = 1, step = 1e-9 }\n", "limit"),
        ("[axes\nphi = 1", "invalid TOML"),
        ("[base]\nn = -3\n", "grid point [base] is not a valid scene"),
        // Once a hang: 18446744073709551615 steps in `sweep plan`, a run that never ends.
        (
            "[base]\nn = 40\nshear_rate = 1e-320\n",
            "`shear_rate` = 1e-320 is out of range: allowed a run of at most 1e12 steps",
        ),
        // Once a panic in `sweep run` ("cannot convert float seconds to Duration").
        (
            "[base]\nn = 40\n[run]\ncheckpoint_wall = 1e300\n",
            "`run.checkpoint_wall`: value = 1e300 is out of range: allowed [0, 1e9] seconds",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let file = s.sweep(&format!("bad{i}"), text);
        let out = run(&s.0, &file, "res", &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text:?}: {stderr}");
        assert!(stderr.contains(want), "{text:?}: {stderr}");
    }
    let file = s.0.join("nonutf8.toml");
    std::fs::write(&file, b"[base]\nphi = \xff\n").unwrap();
    let out = run(&s.0, &file, "res", &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        !s.0.join("res").exists(),
        "no results folder for a bad sweep"
    );
    let out = run(&s.0, &s.0.join("missing.toml"), "res", &[]);
    assert_eq!(out.status.code(), Some(2));
    // An empty sweep once ran a full job of defaults and exited 0; /dev/zero filled memory.
    for (text, want) in [
        ("", "sweep file is empty"),
        ("description = \"nothing\"\n", "the sweep sets no scene key"),
    ] {
        let out = run(&s.0, &s.sweep("empty", text), "res", &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text:?}: {stderr}");
        assert!(stderr.contains(want), "{text:?}: {stderr}");
    }
    let zero = s.0.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let out = run(&s.0, &zero, "res", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("larger than the limit of 1024 KiB"),
        "{stderr}"
    );
    let out = run(
        &s.0,
        &s.sweep("ok", "[base]\nn = 40\nstrain = 2\n"),
        "res",
        &["--shard", "2/2"],
    );
    assert_eq!(out.status.code(), Some(2));
    let ok = s.sweep("ok", "[base]\nn = 40\nstrain = 2\n");
    let out = run(&s.0, &ok, "res", &["--checkpoint-wall", "1e20"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--checkpoint-wall = 1e20 is out of range: allowed [0, 1e9] seconds"),
        "{stderr}"
    );
    assert!(!s.0.join("res").exists());
}

#[test]
fn checkpoints_left_by_a_kill_just_after_done_are_removed_by_the_next_run() {
    // A SIGKILL between `status.json` = done and the clean-up once left checkpoints forever
    // and no `done:` line in the log.
    let s = Scratch::new("faults-afterdone");
    let file = s.sweep(
        "d",
        "[base]\nn = 100\nstrain = 0.3\ntransient = 0.1\ndt = 0.1\nphi = 0.86\nshear_rate = 1e-3\n",
    );
    let out = sweep_cmd(
        &s.0,
        &[
            "run",
            file.to_str().unwrap(),
            "--results",
            "res",
            "--progress",
            "never",
            "--checkpoint-wall",
            "0",
        ],
    )
    .env("DURIAN_SWEEP_FAULT", "abort-after-done=1")
    .output()
    .unwrap();
    assert!(!out.status.success(), "the fault hook aborts");
    let job = job_dirs(&s.0.join("res"), "d").remove(0);
    assert_eq!(state(&job), "done");
    assert!(!checkpoints(&job).is_empty(), "the abort left checkpoints");
    assert!(!log(&job).contains(" done: "), "{}", log(&job));
    let out = run(&s.0, &file, "res", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(checkpoints(&job).is_empty(), "{}", log(&job));
    let l = log(&job);
    assert!(l.contains(" done: "), "{l}");
    assert!(
        l.contains("checkpoint(s) left by a process killed after the job was done"),
        "{l}"
    );
    assert!(stderr.contains("left by a process killed"), "{stderr}");
}

#[test]
fn a_bad_job_folder_fails_that_job_only_and_verified_outputs_outlive_a_garbage_status() {
    // Issue 29 F7: a `lock` that was a directory stopped the whole sweep with exit 1 and the
    // other jobs never started. Now that job fails alone, naming the file to fix.
    let s = Scratch::new("faults-bad-folder");
    let file = s.sweep(
        "b",
        "[base]\nn = 40\nstrain = 0.05\ntransient = 0.01\nshear_rate = 1e-2\n[axes]\nphi = [0.86, 0.9]\n",
    );
    // Run once so both job folders exist, then break one of them.
    let out = run(&s.0, &file, "r", &["-j", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let jobs = job_dirs(&s.0.join("r"), "b");
    assert_eq!(jobs.len(), 2);
    let (broken, other) = (&jobs[0], &jobs[1]);
    for j in &jobs {
        std::fs::remove_file(j.join("status.json")).unwrap();
        std::fs::remove_file(j.join("outputs.json")).unwrap();
    }
    std::fs::remove_file(broken.join("lock")).unwrap();
    std::fs::create_dir(broken.join("lock")).unwrap();
    let out = run(&s.0, &file, "r", &["-j", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("lock is not a regular file (a directory); remove it"),
        "{stderr}"
    );
    assert!(!stderr.contains("I/O error"), "{stderr}");
    assert_eq!(state(other), "done", "the other job ran: {stderr}");
    std::fs::remove_dir(broken.join("lock")).unwrap();
    let out = run(&s.0, &file, "r", &["-j", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // Issue 29: a done job whose status.json is garbage was computed again although its
    // outputs.json verified. Verified outputs are a finished job: the status is rewritten.
    let series = std::fs::read(other.join("series.parquet")).unwrap();
    let steps_before = log(other).matches("started from the beginning").count();
    std::fs::write(other.join("status.json"), b"{ garbage").unwrap();
    let out = run(&s.0, &file, "r", &["-j", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(state(other), "done");
    assert_eq!(
        log(other).matches("started from the beginning").count(),
        steps_before,
        "the job was run again"
    );
    assert!(log(other).contains("outputs verify: marked done again"));
    assert_eq!(std::fs::read(other.join("series.parquet")).unwrap(), series);
}
