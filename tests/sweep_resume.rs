//! Resume equals uninterrupted: a sweep killed with SIGKILL dozens of times (checkpointing as
//! often as it can, so many kills land mid-write), aborted exactly halfway through a checkpoint
//! write, or stopped by SIGTERM, finishes with series and final configurations bit-identical to
//! a run that was never interrupted.

#[path = "sweep_common.rs"]
mod common;

use common::*;
use std::time::{Duration, Instant};

/// Two jobs of ~1e5 steps each (N = 100): a few seconds uninterrupted.
const SWEEP: &str = r#"
[base]
n = 100
strain = 3
transient = 0.5
# Pinned: the run times these tests aim signals at were set at this step.
dt = 0.1
[axes]
phi = [0.86, 0.9]
shear_rate = [2e-4]
"#;

#[test]
fn resume_after_many_sigkills_is_bit_identical() {
    let s = Scratch::new("resume-kills");
    let file = s.sweep("k", SWEEP);
    let out = run(&s.0, &file, "ref", &["-j", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut kills = 0;
    let t0 = Instant::now();
    // Checkpoints written so far, from the job logs: the observable state each kill waits for,
    // so how many kills land depends on the job's steps, not on this machine's speed.
    let checkpoints = || -> usize {
        job_dirs(&s.0.join("killed"), "k")
            .iter()
            .map(|j| log(j).matches(" checkpoint checkpoint-").count())
            .sum()
    };
    while kills < 50 {
        // Checkpoint after every chunk (--checkpoint-wall 0): the next write follows at once,
        // so many kills hit one.
        let before = checkpoints();
        let mut child = spawn(
            &s.0,
            &file,
            "killed",
            &["-j", "2", "--checkpoint-wall", "0"],
        );
        let progressed = wait_until(Duration::from_secs(120), || {
            checkpoints() > before || child.try_wait().unwrap().is_some()
        });
        assert!(progressed, "no checkpoint within 120 s");
        std::thread::sleep(Duration::from_millis(rng.range(0, 20)));
        if child.try_wait().unwrap().is_some() {
            break; // finished before the kill
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
    }
    let out = run(&s.0, &file, "killed", &["-j", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_results(&s.0.join("ref"), &s.0.join("killed"), "k");
    let resumes: usize = job_dirs(&s.0.join("killed"), "k")
        .iter()
        .map(|j| log(j).matches("resumed from checkpoint").count())
        .sum();
    eprintln!(
        "sweep_resume: {kills} SIGKILLs, {resumes} resumes, {:.1} s; results bit-identical",
        t0.elapsed().as_secs_f64()
    );
    // Each run is killed after its first checkpoint (16 steps at least, as a run starts with
    // chunks of 16 steps) of a sweep of 2 x 150 000 steps, so 50 kills always land.
    assert_eq!(kills, 50, "the sweep finished after {kills} kills");
    assert!(resumes >= 2, "kills never hit a checkpointed job");
}

#[test]
fn abort_halfway_through_a_checkpoint_write_loses_nothing() {
    let s = Scratch::new("resume-abort");
    let file = s.sweep("a", SWEEP);
    let out = run(&s.0, &file, "ref", &["-j", "2"]);
    assert!(out.status.success());
    for k in ["1", "3"] {
        // The process dies (SIGABRT, like a kill) with a half-written checkpoint on disk.
        let out = sweep_cmd(
            &s.0,
            &[
                "run",
                file.to_str().unwrap(),
                "--results",
                "torn",
                "--progress",
                "never",
                "-j",
                "1",
                "--checkpoint-wall",
                "0",
            ],
        )
        .env("DURIAN_SWEEP_FAULT", format!("abort-in-checkpoint={k}"))
        .output()
        .unwrap();
        assert!(!out.status.success(), "the fault hook must have aborted");
        let torn = job_dirs(&s.0.join("torn"), "a")
            .iter()
            .flat_map(|j| std::fs::read_dir(j).unwrap())
            .filter(|e| {
                let n = e.as_ref().unwrap().file_name();
                n.to_string_lossy().contains(".tmp-")
            })
            .count();
        assert_eq!(torn, 1, "a torn temporary checkpoint is left behind");
    }
    let out = run(&s.0, &file, "torn", &["-j", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let logs: String = job_dirs(&s.0.join("torn"), "a")
        .iter()
        .map(|j| log(j))
        .collect();
    assert!(
        logs.contains("temporary file(s) left by a killed process"),
        "{logs}"
    );
    assert_same_results(&s.0.join("ref"), &s.0.join("torn"), "a");
}

#[test]
fn sigterm_checkpoints_exits_75_and_resumes_identically() {
    let s = Scratch::new("resume-term");
    let file = s.sweep("t", SWEEP);
    let out = run(&s.0, &file, "ref", &["-j", "2"]);
    assert!(out.status.success());
    let child = spawn(
        &s.0,
        &file,
        "term",
        &["-j", "2", "--checkpoint-strain", "0.05"],
    );
    let jobs = || job_dirs(&s.0.join("term"), "t");
    // Both jobs have made progress (each wrote a checkpoint): the event, not a guessed delay.
    assert!(wait_until(Duration::from_secs(20), || {
        let j = jobs();
        j.len() == 2
            && j.iter()
                .all(|d| state(d) == "running" && log(d).contains("checkpoint checkpoint-"))
    }));
    // Twice, as SLURM and a forwarding batch script do: a duplicate must not skip the checkpoint.
    signal(&child, "TERM");
    signal(&child, "TERM");
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(75),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for j in jobs() {
        assert_eq!(state(&j), "partial", "{}", log(&j));
        assert!(log(&j).contains("stopped by signal after checkpoint"));
    }
    let out = run(&s.0, &file, "term", &["-j", "2"]);
    assert!(out.status.success());
    assert_same_results(&s.0.join("ref"), &s.0.join("term"), "t");
}

#[test]
fn sigusr1_the_slurm_time_limit_signal_checkpoints_and_exits_75() {
    let s = Scratch::new("resume-usr1");
    let file = s.sweep("u", SWEEP);
    let child = spawn(&s.0, &file, "r", &["-j", "2"]);
    let jobs = || job_dirs(&s.0.join("r"), "u");
    assert!(wait_until(Duration::from_secs(20), || {
        let j = jobs();
        j.len() == 2 && j.iter().all(|d| state(d) == "running")
    }));
    // Without a handler SIGUSR1 would kill durian before it checkpoints.
    signal(&child, "USR1");
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(75),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for j in jobs() {
        assert_eq!(state(&j), "partial", "{}", log(&j));
        assert!(log(&j).contains("stopped by signal after checkpoint"));
    }
}

#[test]
fn a_stopped_run_counts_the_jobs_done_before_it() {
    let s = Scratch::new("resume-counts");
    // The slow job runs first (longest first); the fast one is done before the run starts.
    let file = s.sweep(
        "c",
        &SWEEP.replace("shear_rate = [2e-4]", "shear_rate = [2e-4, 2e-3]"),
    );
    let plan = sweep_cmd(&s.0, &["plan", file.to_str().unwrap()])
        .output()
        .unwrap();
    let plan = String::from_utf8_lossy(&plan.stdout).to_string();
    let fast: Vec<&str> = plan
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| name.contains("gd0.002"))
        .collect();
    assert_eq!(fast.len(), 2, "{plan}");
    let mut first = vec!["-j", "1"];
    for name in &fast {
        first.extend(["--job", name]);
    }
    assert!(run(&s.0, &file, "r", &first).status.success());
    let child = spawn(
        &s.0,
        &file,
        "r",
        &["-j", "1", "--checkpoint-strain", "0.05"],
    );
    let jobs = || job_dirs(&s.0.join("r"), "c");
    // Running and checkpointed: the handler is installed (the done jobs' logs have
    // checkpoints too, so the log alone would not say this run has started).
    assert!(wait_until(Duration::from_secs(20), || jobs().iter().any(
        |d| state(d) == "running" && log(d).contains("checkpoint checkpoint-")
    )));
    signal(&child, "TERM");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(75), "{err}");
    // 4 jobs: 2 done before, 1 checkpointed, 1 never reached.
    assert!(err.contains("0 done now, 2 already done"), "{err}");
    assert!(
        err.contains("1 running job(s) checkpointed, 1 not started"),
        "{err}"
    );
}
