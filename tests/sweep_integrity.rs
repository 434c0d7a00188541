//! Per-job integrity as a user meets it: a finished job records the size and sha256 of every
//! output in `outputs.json`; `sweep verify` and `sweep status` find any damage by job and file,
//! and the next `sweep run` runs a damaged job again (issue 12, case 4).

#[path = "sweep_common.rs"]
mod common;

use common::*;
use std::path::Path;

const SWEEP: &str = r#"
[base]
n = 40
strain = 0.05
transient = 0.0
[axes]
phi = [0.86, 0.9]
shear_rate = [1e-2]
"#;

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn verify(s: &Scratch, file: &Path) -> std::process::Output {
    sweep_cmd(
        &s.0,
        &["verify", file.to_str().unwrap(), "--results", "results"],
    )
    .output()
    .unwrap()
}

fn flip_byte(path: &Path, at: usize) {
    let mut b = std::fs::read(path).unwrap();
    let i = at % b.len();
    b[i] ^= 0x10;
    std::fs::write(path, b).unwrap();
}

#[test]
fn damaged_outputs_are_found_shown_and_redone() {
    let s = Scratch::new("integrity");
    let file = s.sweep("integ", SWEEP);
    let out = run(&s.0, &file, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let jobs = job_dirs(&s.0.join("results"), "integ");
    assert_eq!(jobs.len(), 2);
    let rec: serde_json::Value =
        serde_json::from_slice(&std::fs::read(jobs[0].join("outputs.json")).unwrap()).unwrap();
    for f in ["scene.json", "series.parquet", "summary.json", "final.json"] {
        assert!(rec["files"][f]["sha256"].is_string(), "{f} not recorded");
    }
    let out = verify(&s, &file);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("2 verified"), "{}", text(&out));

    let series = jobs[0].join("series.parquet");
    let original = std::fs::read(&series).unwrap();
    flip_byte(&series, original.len() / 2);
    let out = verify(&s, &file);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let name = jobs[0].file_name().unwrap().to_string_lossy().into_owned();
    let t = text(&out);
    assert!(
        t.contains(&format!("damaged {name}: series.parquet: sha256")),
        "{t}"
    );
    let out = sweep_cmd(
        &s.0,
        &["status", file.to_str().unwrap(), "--results", "results"],
    )
    .output()
    .unwrap();
    let t = text(&out);
    assert!(t.contains("damaged") && t.contains("1 done"), "{t}");

    let out = run(&s.0, &file, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("1 done now, 1 already done"),
        "{}",
        text(&out)
    );
    assert!(log(&jobs[0]).contains("damaged: series.parquet"));
    assert_eq!(
        std::fs::read(&series).unwrap(),
        original,
        "rerun is bit-identical"
    );
    assert!(verify(&s, &file).status.success());

    // A deleted series, a truncated summary and an edited scene are damage too.
    std::fs::remove_file(&series).unwrap();
    let t = text(&verify(&s, &file));
    assert!(t.contains("series.parquet: missing"), "{t}");
    let out = run(&s.0, &file, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let summary = jobs[1].join("summary.json");
    let b = std::fs::read(&summary).unwrap();
    std::fs::write(&summary, &b[..b.len() / 2]).unwrap();
    let t = text(&verify(&s, &file));
    assert!(
        t.contains("summary.json: ") && t.contains("bytes, recorded"),
        "{t}"
    );
    let out = run(&s.0, &file, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let scene = jobs[1].join("scene.json");
    let edited = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("\"phi\": 0.9", "\"phi\": 0.8");
    std::fs::write(&scene, edited).unwrap();
    let out = verify(&s, &file);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).contains("scene.json"), "{}", text(&out));
}
