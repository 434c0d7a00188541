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
    // The sweep's series carries the same provenance as `durian run`'s (issue 12, case 5).
    let t = durian_collect::table::read_table(&jobs[0].join("series.parquet")).unwrap();
    for key in ["durian.scene", "durian.units", "durian.sign"] {
        assert!(
            t.metadata.contains_key(key),
            "{key} missing: {:?}",
            t.metadata
        );
    }
    assert!(t.metadata["durian.scene"].contains("\"phi\":0.86"));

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

/// Issue 12, case 2: a results folder belongs to one sweep file; another file with the same
/// stem is refused (run and collect) with a message naming both files and the fix.
#[test]
fn a_second_sweep_file_with_the_same_stem_is_refused() {
    let s = Scratch::new("identity");
    std::fs::create_dir_all(s.0.join("a")).unwrap();
    std::fs::create_dir_all(s.0.join("b")).unwrap();
    let a = s.0.join("a/same.toml");
    let b = s.0.join("b/same.toml");
    std::fs::write(&a, SWEEP).unwrap();
    std::fs::write(&b, SWEEP.replace("0.86, 0.9", "0.87")).unwrap();
    let out = run(&s.0, &a, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let manifest = std::fs::read(s.0.join("results/same/manifest.json")).unwrap();

    let out = run(&s.0, &b, "results", &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let t = text(&out);
    assert!(
        t.contains("a/same.toml") && t.contains("b/same.toml") && t.contains("--results"),
        "{t}"
    );
    assert_eq!(
        std::fs::read(s.0.join("results/same/manifest.json")).unwrap(),
        manifest,
        "the refused run wrote nothing"
    );
    assert_eq!(job_dirs(&s.0.join("results"), "same").len(), 2);
    let out = std::process::Command::new(durian())
        .current_dir(&s.0)
        .args(["collect", b.to_str().unwrap(), "--results", "results"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("a/same.toml"), "{}", text(&out));

    // The same file, edited, still owns its folder; the other file runs with its own root.
    std::fs::write(&a, SWEEP.replace("0.86, 0.9", "0.86")).unwrap();
    let out = run(&s.0, &a, "results", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let out = run(&s.0, &b, "results-b", &[]);
    assert!(out.status.success(), "{}", text(&out));
}
