//! A real SLURM job array runs a small sweep to completion, one task sent the time-limit signal
//! mid-job (it checkpoints and requeues itself), with results bit-identical to a local run; a
//! task stopped by `scancel` stays stopped. The argument checks of `sweep slurm` need no SLURM.
//!
//! The two tests that need a running single-node SLURM (`.ci/slurm/start.sh`) are `#[ignore]`d,
//! so a plain `cargo test` reports them as ignored, not as passed; `scripts/test.sh` runs them
//! with `--ignored` when `sinfo` answers or `DURIAN_REQUIRE_SLURM=1` (set by `.ci/run`).

#[path = "sweep_common.rs"]
mod common;

use common::*;
use std::process::Command;
use std::time::{Duration, Instant};

fn slurm_up() -> bool {
    Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .map(|o| o.status.success() && !o.stdout.is_empty())
        .unwrap_or(false)
}

/// The SLURM tests are `#[ignore]`d, so `cargo test` lists them as ignored rather than passing
/// them without SLURM; `scripts/test.sh` runs them with `--ignored` when SLURM answers or
/// `DURIAN_REQUIRE_SLURM=1` (CI). Asked to run, a test without SLURM fails.
fn require_slurm() {
    assert!(
        slurm_up(),
        "no SLURM answers `sinfo` (start one with .ci/slurm/start.sh)"
    );
}

fn scontrol(args: &[&str]) -> String {
    let o = Command::new("scontrol").args(args).output().unwrap();
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

fn job_state(task: &str) -> String {
    let info = scontrol(&["show", "job", task]);
    info.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .unwrap_or("")
        .to_string()
}

/// The last lines of the controller's and node daemon's logs (`.ci/slurm/start.sh` puts them in
/// `$SLURM_CI_DIR/log`), for a failure message: SLURM's side of a task that did not run.
fn slurm_logs_tail() -> String {
    let dir = std::env::var("SLURM_CI_DIR").unwrap_or_else(|_| "/tmp/slurm-ci".into());
    ["slurmctld.log", "slurmd.log"]
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(format!("{dir}/log/{f}")).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            format!(
                "--- {f} ---\n{}",
                lines[lines.len().saturating_sub(25)..].join("\n")
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
#[ignore = "needs a running SLURM; scripts/test.sh runs it with --ignored when one answers"]
fn slurm_array_with_a_time_limit_requeue_completes_identically() {
    require_slurm();
    let s = Scratch::new("slurm");
    // Shards are filled longest-first: shard 0 of 3 is the long job (shear rate 1e-4).
    let file = s.sweep(
        "s",
        r#"
[base]
n = 100
strain = 4
transient = 0.5
# Pinned: the run times these tests aim signals at were set at this step.
dt = 0.1
phi = 0.88
[axes]
shear_rate = [1e-4, 1e-3, 2e-3]
"#,
    );
    let out = run(&s.0, &file, "ref", &["-j", "2"]);
    assert!(out.status.success());

    let out = sweep_cmd(
        &s.0,
        &[
            "slurm",
            file.to_str().unwrap(),
            "--results",
            "res",
            "--tasks",
            "3",
            "--time",
            "00:10:00",
            "--checkpoint-wall",
            "0",
            "--submit",
        ],
    )
    .output()
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let array = stdout
        .lines()
        .find_map(|l| l.strip_prefix("submitted array job "))
        .expect("array job id")
        .trim()
        .to_string();
    let task0 = format!("{array}_0");
    let results = s.0.join("res");
    let long_job = || {
        job_dirs(&results, "s").into_iter().find(|j| {
            j.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("gd1e-4")
        })
    };
    assert!(
        wait_until(Duration::from_secs(120), || long_job()
            .is_some_and(|j| log(&j).contains("checkpoint checkpoint-"))),
        "task 0 never checkpointed: {}",
        scontrol(&["show", "job", &task0])
    );
    // What SLURM sends near the time limit (`--signal=B:USR1@s`): SIGUSR1 to the batch shell
    // only, which forwards it, and requeues the task once durian has checkpointed.
    // scancel can report "Job can not be altered now" (and retry for a minute) although the
    // signal reached the job, when the job is already checkpointing and requeueing: seen once
    // here. So what counts is durian's log saying it stopped on the signal; scancel is
    // retried only while the log does not.
    let stopped = || long_job().is_some_and(|j| log(&j).contains("stopped by signal"));
    let mut tries = Vec::new();
    for _ in 0..5 {
        let sig = Command::new("scancel")
            .args(["--batch", "--signal=USR1", &task0])
            .output()
            .unwrap();
        tries.push(sig);
        if wait_until(Duration::from_secs(10), stopped) {
            break;
        }
    }
    assert!(
        stopped(),
        "the time-limit signal never reached durian: {tries:?}"
    );
    // A requeued job waits ~2 minutes before it is eligible again; the test brings that
    // forward with StartTime=now, but only 3 s after it first sees the job pending: slurmd
    // revokes the killed instance's credential with 1 s resolution, and a relaunch within
    // that second is refused ("Job credential revoked"; the task then fails for good, as it
    // did once in CI). "now", not a time ahead: a start time in the future waits for the
    // scheduler's next periodic pass, which a poke every 30 s kept missing (also seen).
    let t0 = Instant::now();
    let mut started_again = false;
    let mut first_pending: Option<Instant> = None;
    while t0.elapsed() < Duration::from_secs(180) {
        let st = job_state(&task0);
        if st == "PENDING" {
            let since = *first_pending.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(3) {
                scontrol(&["update", &format!("JobId={task0}"), "StartTime=now"]);
            }
        }
        if long_job().is_some_and(|j| log(&j).matches(" run ").count() >= 2) {
            started_again = true;
        }
        if started_again && job_dirs(&results, "s").iter().all(|j| state(j) == "done") {
            break;
        }
        if !started_again && (st == "FAILED" || st == "COMPLETED") {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    let j = long_job().unwrap();
    let l = log(&j);
    assert!(
        started_again,
        "the requeued task never ran again: {l}\n{}\n{}",
        scontrol(&["show", "job", &task0]),
        slurm_logs_tail()
    );
    assert!(l.contains("resumed from checkpoint"), "{l}");
    // The time-limit signal made durian checkpoint and exit 75, and the script requeue.
    assert!(l.contains("stopped by signal after checkpoint"), "{l}");
    let out_file = std::fs::read_dir(results.join("s").join("slurm"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with("_0.out"))
        .expect("task 0 output");
    let task_out = std::fs::read_to_string(out_file).unwrap();
    assert!(task_out.contains("durian exited 75"), "{task_out}");
    assert!(task_out.contains("requeueing"), "{task_out}");
    assert!(task_out.contains("restart 1"), "{task_out}");
    assert_eq!(job_dirs(&results, "s").len(), 3);
    assert!(
        scontrol(&["show", "job", &task0]).contains("Restarts=1"),
        "{}",
        scontrol(&["show", "job", &task0])
    );
    assert_same_results(&s.0.join("ref"), &results, "s");
    eprintln!(
        "sweep_slurm: array {array} done with task 0 requeued, in {:.0} s",
        t0.elapsed().as_secs_f64()
    );
}

/// Writes the `sweep slurm` script of `file` with `extra` arguments (no submission).
fn slurm_script(s: &Scratch, file: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["slurm", file.to_str().unwrap(), "--results", "res"];
    args.extend_from_slice(extra);
    sweep_cmd(&s.0, &args).output().unwrap()
}

#[test]
#[ignore = "needs a running SLURM; scripts/test.sh runs it with --ignored when one answers"]
fn scancel_stops_a_task_for_good() {
    require_slurm();
    let s = Scratch::new("slurm-cancel");
    let file = s.sweep(
        "c",
        "[base]\nn = 100\nstrain = 4\ntransient = 0.5\ndt = 0.1\nphi = 0.88\nshear_rate = 1e-4\n",
    );
    let out = slurm_script(
        &s,
        &file,
        &["--time", "00:10:00", "--checkpoint-wall", "0", "--submit"],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let array = stdout
        .lines()
        .find_map(|l| l.strip_prefix("submitted array job "))
        .expect("array job id")
        .trim()
        .to_string();
    let task0 = format!("{array}_0");
    let results = s.0.join("res");
    let job = || job_dirs(&results, "c").into_iter().next();
    assert!(
        wait_until(Duration::from_secs(120), || job()
            .is_some_and(|j| log(&j).contains("checkpoint checkpoint-"))),
        "the task never checkpointed: {}",
        scontrol(&["show", "job", &task0])
    );
    let out = Command::new("scancel").arg(&task0).output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let j = job().unwrap();
    assert!(
        wait_until(Duration::from_secs(60), || state(&j) == "partial"),
        "{}",
        log(&j)
    );
    // A requeue would show within seconds as PENDING; a cancelled task stays CANCELLED.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        let st = job_state(&task0);
        assert!(
            st.is_empty() || st == "CANCELLED" || st == "COMPLETING" || st == "RUNNING",
            "the cancelled task came back as {st}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    assert!(
        log(&j).contains("stopped by signal after checkpoint"),
        "{}",
        log(&j)
    );
    assert_eq!(log(&j).matches(" run ").count(), 1, "{}", log(&j));
}

#[test]
fn slurm_refuses_a_bad_time_limit_or_signal_lead_time() {
    let s = Scratch::new("slurm-args");
    let file = s.sweep("a", "[base]\nn = 20\nstrain = 0.1\n");
    for (extra, want) in [
        (
            &["--time", "garbage"][..],
            "--time \"garbage\" is not a SLURM time limit",
        ),
        (
            &["--time", "00:04:00"][..],
            "--signal-seconds 300 leaves a task",
        ),
        (
            &["--time", "1", "--signal-seconds", "50"][..],
            "--signal-seconds 50 leaves a task",
        ),
        (
            &["--signal-seconds", "0"][..],
            "--signal-seconds 0 is out of range: allowed [10, 65535]",
        ),
    ] {
        let out = slurm_script(&s, &file, extra);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
        assert!(!s.0.join("res").exists(), "{extra:?} wrote results");
    }
    let out = slurm_script(&s, &file, &["--time", "1-00:00:00"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let script = std::fs::read_to_string(s.0.join("res/a/slurm/a.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --signal=B:USR1@300"), "{script}");
    // Issue 29: --tasks 99999999999 wrote an array sbatch refuses; it is capped at the job count.
    let out = slurm_script(&s, &file, &["--tasks", "99999999999"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("using 1 array task(s)"), "{err}");
    let script = std::fs::read_to_string(s.0.join("res/a/slurm/a.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-0\n"), "{script}");
}
