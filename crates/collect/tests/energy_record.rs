//! The energy record of a job's `summary.json` as collect reads it (typed, through the
//! contract's `EnergyRecord`) and the `energy_measured` / `energy_residual` columns of
//! `flow_curves`.

use durian_collect::flow::{average_job, flow_curves_table, KeyDocs};
use durian_collect::jobs::read_job;
use durian_collect::table::{ColumnData, Table};
use durian_collect::ColumnSpec;
use std::path::Path;

fn job_folder(root: &Path, name: &str, summary: Option<&str>) -> std::path::PathBuf {
    let dir = root.join("jobs").join(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("scene.json"),
        r#"{"phi":0.84,"shear_rate":1e-3,"n":100,"lx":20,"ly":20,
            "dissipation":"durian","seed":3,"strain":4,"transient":0}"#,
    )
    .unwrap();
    if let Some(text) = summary {
        std::fs::write(dir.join("summary.json"), text).unwrap();
    }
    dir
}

/// A steady 40-sample series of every column (the averages do not matter here).
fn series() -> Table {
    let strain: Vec<f64> = (0..40).map(|k| 0.1 * k as f64).collect();
    let mut series = Table::new();
    series.push(ColumnSpec::new("strain", "1", ""), ColumnData::F64(strain));
    for c in durian_collect::jobs::SERIES_COLUMNS {
        if c.name != "strain" {
            let v = (0..40).map(|k| 1.0 + (k % 3) as f64).collect();
            series.push(ColumnSpec::new(c.name, c.unit, ""), ColumnData::F64(v));
        }
    }
    series
}

const RECORD: &str = r#"{"steps": 10, "energy": {"version": 1, "note": "n", "work_in": 2.0,
    "dissipated": 1.5, "e_start": 0.1, "e_end": 0.6, "residual": -1e-4,
    "identity_residual_max": 1e-15, "evaluations": 11}}"#;

#[test]
fn summaries_with_without_and_with_a_null_record() {
    let root = std::env::temp_dir().join(format!("durian-energy-{}", std::process::id()));
    let cases = [
        ("none-a", None, None),
        ("old-b", Some(r#"{"steps": 10}"#), None),
        ("null-c", Some(r#"{"steps": 10, "energy": null}"#), None),
        ("rec-d", Some(RECORD), Some(-1e-4)),
    ];
    let mut jobs = Vec::new();
    for (name, summary, residual) in cases {
        let dir = job_folder(&root, name, summary);
        let info = read_job(&dir).unwrap();
        assert_eq!(
            info.energy.as_ref().and_then(|e| e.residual),
            residual,
            "{name}"
        );
        let series = series();
        jobs.push(average_job(&info, &series, None).unwrap());
    }
    let t = flow_curves_table(&jobs, &KeyDocs::new());
    let measured = match &t.column("energy_measured").unwrap().data {
        ColumnData::Bool(v) => v.clone(),
        other => panic!("energy_measured is {other:?}"),
    };
    assert_eq!(measured, [false, false, false, true]);
    // Unmeasured residuals are nulls, never a 0 that reads as a perfect balance.
    assert_eq!(
        t.opt_f64("energy_residual").unwrap(),
        [None, None, None, Some(-1e-4)]
    );
    // An rkc job's version-1 record booked its dissipation at the step ends (over-counted up
    // to ~h·k/b): not reported; a version-2 one is.
    for (name, version, want) in [("rkc-old", 1, None), ("rkc-new", 2, Some(-1e-4))] {
        let dir = job_folder(
            &root,
            name,
            Some(&RECORD.replace("\"version\": 1", &format!("\"version\": {version}"))),
        );
        let scene = std::fs::read_to_string(dir.join("scene.json")).unwrap();
        std::fs::write(
            dir.join("scene.json"),
            scene.replace("\"seed\"", "\"integrator\":\"rkc\",\"seed\""),
        )
        .unwrap();
        let info = read_job(&dir).unwrap();
        let series = series();
        let avg = average_job(&info, &series, None).unwrap();
        assert_eq!(avg.energy_residual(), want, "{name}");
    }
    // A record of the wrong shape is an error naming the file, not a silent 0.
    let dir = job_folder(&root, "bad-e", Some(r#"{"energy": {"work_in": "x"}}"#));
    let err = read_job(&dir).unwrap_err().to_string();
    assert!(err.contains("summary.json"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}
