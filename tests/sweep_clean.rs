//! `durian sweep clean`: lists job folders no longer in the plan and temporary files of dead
//! writers, touches nothing without `--delete`, and with it removes exactly those.

#[path = "sweep_common.rs"]
mod common;

use common::*;
use std::time::{Duration, SystemTime};

fn sweep(strain: f64) -> String {
    format!("[base]\nn = 40\nstrain = {strain}\ntransient = 0.1\n[axes]\nphi = [0.86, 0.9]\nshear_rate = [1e-3]\n")
}

fn clean(dir: &std::path::Path, file: &std::path::Path, extra: &[&str]) -> String {
    let mut args = vec!["clean", file.to_str().unwrap(), "--results", "r"];
    args.extend_from_slice(extra);
    let out = sweep_cmd(dir, &args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn clean_lists_then_removes_folders_out_of_the_plan_and_dead_temporaries() {
    let s = Scratch::new("clean");
    let file = s.sweep("c", &sweep(0.2));
    assert!(run(&s.0, &file, "r", &[]).status.success());
    let old = job_dirs(&s.0.join("r"), "c");
    assert_eq!(old.len(), 2);
    // The sweep file is edited: the old jobs leave the plan.
    let file = s.sweep("c", &sweep(0.3));
    assert!(run(&s.0, &file, "r", &[]).status.success());
    assert_eq!(job_dirs(&s.0.join("r"), "c").len(), 4);

    // A temporary file of a dead writer (a finished child's pid), an hour old, in a kept job;
    // and one of a live writer (this process), which must stay.
    let dead_pid = std::process::Command::new("true").spawn().unwrap();
    let pid = dead_pid.id();
    let mut child = dead_pid;
    child.wait().unwrap();
    let kept: Vec<_> = job_dirs(&s.0.join("r"), "c")
        .into_iter()
        .filter(|d| !old.contains(d))
        .collect();
    let dead = kept[0].join(format!(".series.parquet.tmp-{pid}-0"));
    std::fs::write(&dead, b"half a file").unwrap();
    let hour_ago = SystemTime::now() - Duration::from_secs(3600);
    std::fs::File::options()
        .write(true)
        .open(&dead)
        .unwrap()
        .set_modified(hour_ago)
        .unwrap();
    let live = kept[0].join(format!(".status.json.tmp-{}-0", std::process::id()));
    std::fs::write(&live, b"being written").unwrap();

    let listed = clean(&s.0, &file, &[]);
    for d in &old {
        let name = d.file_name().unwrap().to_string_lossy().into_owned();
        assert!(listed.contains(&name), "{listed}");
        assert!(d.exists(), "listing removes nothing");
    }
    assert!(
        listed.contains("job folder not in the plan (done)"),
        "{listed}"
    );
    let name = |p: &std::path::Path| p.file_name().unwrap().to_string_lossy().into_owned();
    assert!(listed.contains(&name(&dead)), "{listed}");
    assert!(!listed.contains(&name(&live)), "{listed}");
    assert!(listed.contains("--delete"), "{listed}");

    let removed = clean(&s.0, &file, &["--delete"]);
    assert!(removed.contains("removed 3 item(s)"), "{removed}");
    for d in &old {
        assert!(!d.exists(), "{}", d.display());
    }
    assert!(!dead.exists() && live.exists());
    // The plan's jobs are intact and still verify.
    std::fs::remove_file(&live).unwrap();
    let out = sweep_cmd(&s.0, &["verify", file.to_str().unwrap(), "--results", "r"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(clean(&s.0, &file, &[]).contains("nothing to clean"));
}
