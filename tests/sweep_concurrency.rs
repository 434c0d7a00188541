//! Several `sweep run` processes on one sweep: every job runs exactly once, and a process killed
//! mid-job is taken over by a survivor (its `flock` died with it).

#[path = "sweep_common.rs"]
mod common;

use common::*;
use std::time::Duration;

#[test]
fn three_processes_run_every_job_exactly_once() {
    let s = Scratch::new("conc-once");
    let file = s.sweep(
        "c",
        r#"
[base]
n = 60
strain = 2
transient = 0.5
# Pinned: the run times these tests aim signals at were set at this step.
dt = 0.1
phi = 0.88
[axes]
shear_rate = [1e-3, 2e-3, 3e-3]
seed = { from = 1, to = 3 }
"#,
    );
    let children: Vec<_> = (0..3)
        .map(|_| spawn(&s.0, &file, "r", &["-j", "1"]))
        .collect();
    let mut done_lines = 0;
    for c in children {
        let out = c.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        done_lines += stderr.matches("] done ").count();
    }
    let jobs = job_dirs(&s.0.join("r"), "c");
    assert_eq!(jobs.len(), 9);
    for j in &jobs {
        let l = log(j);
        assert_eq!(state(j), "done", "{l}");
        assert_eq!(l.matches("started from the beginning").count(), 1, "{l}");
        assert_eq!(l.matches(" run ").count(), 1, "ran more than once: {l}");
        assert!(!l.contains("resumed"), "{l}");
    }
    assert_eq!(
        done_lines, 9,
        "each job reported done by exactly one process"
    );
}

#[test]
fn a_survivor_takes_over_the_job_of_a_killed_process() {
    let s = Scratch::new("conc-takeover");
    let file = s.sweep(
        "t",
        r#"
[base]
n = 100
strain = 3
transient = 0.5
# Pinned: the run times these tests aim signals at were set at this step.
dt = 0.1
phi = 0.88
shear_rate = 2e-4
"#,
    );
    let mut a = spawn(&s.0, &file, "r", &["-j", "1", "--checkpoint-wall", "0"]);
    let job = || job_dirs(&s.0.join("r"), "t").into_iter().next();
    assert!(wait_until(Duration::from_secs(20), || {
        job().is_some_and(|j| log(&j).contains("checkpoint checkpoint-"))
    }));
    // A is paused holding the lock, so B meets a held job however fast this machine finishes
    // it; SIGKILL below reaches a stopped process too.
    let stopped = std::process::Command::new("kill")
        .args(["-STOP", &a.id().to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    // B finds the job locked and says it waits on it (the event, not a guessed delay).
    let mut b = spawn(&s.0, &file, "r", &["-j", "1"]);
    let mut b_err = std::io::BufReader::new(b.stderr.take().unwrap());
    let mut seen = String::new();
    let waiting = loop {
        let mut line = String::new();
        if std::io::BufRead::read_line(&mut b_err, &mut line).unwrap() == 0 {
            break false;
        }
        seen.push_str(&line);
        if line.contains("held by another process; waiting") {
            break true;
        }
    };
    assert!(waiting, "B never said it waits: {seen}");
    assert_eq!(state(&job().unwrap()), "running");
    a.kill().unwrap();
    a.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut b_err, &mut rest).unwrap();
    let out = b.wait_with_output().unwrap();
    assert!(out.status.success(), "{seen}{rest}");
    let j = job().unwrap();
    assert_eq!(state(&j), "done");
    let l = log(&j);
    assert!(
        l.contains(&format!("pid {} resumed from checkpoint", out_pid(&l))),
        "{l}"
    );
    assert_eq!(l.matches(" run ").count(), 2, "{l}");
}

/// The pid on the log's last `run` line (the survivor's).
fn out_pid(log: &str) -> String {
    log.lines()
        .rev()
        .find(|l| l.contains(" run "))
        .and_then(|l| l.split_whitespace().nth(2))
        .unwrap_or("")
        .to_string()
}

#[test]
fn no_wait_exits_75_while_another_process_holds_an_unfinished_job() {
    let s = Scratch::new("conc-nowait");
    let file = s.sweep(
        "w",
        "[base]\nn = 100\nstrain = 3\ntransient = 0.5\ndt = 0.1\nphi = 0.88\nshear_rate = 2e-4\n",
    );
    let mut a = spawn(&s.0, &file, "r", &["-j", "1"]);
    let job = || job_dirs(&s.0.join("r"), "w").into_iter().next();
    // `running` is written while holding the lock.
    assert!(wait_until(Duration::from_secs(20), || {
        job().is_some_and(|j| state(&j) == "running")
    }));
    let out = run(&s.0, &file, "r", &["--no-wait"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let still_running = state(&job().unwrap()) == "running";
    a.kill().unwrap();
    a.wait().unwrap();
    assert!(
        still_running,
        "the job ended before the check; make it longer"
    );
    // LAYOUT.md: exit 0 means every selected job is done; this one was not.
    assert_eq!(out.status.code(), Some(75), "{stderr}");
    assert!(
        stderr.contains("1 selected job(s) held by another process and not done"),
        "{stderr}"
    );
}
