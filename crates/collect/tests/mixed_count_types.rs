//! A sweep whose older jobs stored their counts (`step`, `contacts`, …) as doubles, from before
//! series.parquet wrote them as unsigned integers, and whose newer jobs store them as integers,
//! collects as one: resuming an old sweep with a new binary must not make it uncollectable.

use durian_collect::collect::{collect, CollectOptions};
use durian_collect::series::write_series;
use durian_collect::table::{read_table, write_f64_table, ColumnSpec};
use durian_contract::SERIES_COLUMNS;
use std::path::{Path, PathBuf};

fn job(root: &Path, seed: u64, integer_counts: bool) {
    let dir = root
        .join("jobs")
        .join(format!("phi0.84_s{seed}-{seed:012x}"));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = format!(
        r#"{{"phi":0.84,"shear_rate":1e-3,"n":100,"lx":20,"ly":20,
            "dissipation":"durian","seed":{seed},"strain":4,"transient":0}}"#
    );
    std::fs::write(dir.join("scene.json"), &scene).unwrap();
    std::fs::write(dir.join("status.json"), r#"{"state":"done","strain":4}"#).unwrap();
    // 40 steady samples; every count a whole number, as a job writes them.
    let rows: Vec<Vec<f64>> = (0..40)
        .map(|k| {
            SERIES_COLUMNS
                .iter()
                .map(|c| match c.name {
                    "step" => (100 * k) as f64,
                    "strain" => 0.1 * k as f64,
                    _ => 1.0 + ((k + seed as usize) % 3) as f64,
                })
                .collect()
        })
        .collect();
    let path = dir.join("series.parquet");
    if integer_counts {
        write_series(&path, &scene, &[], SERIES_COLUMNS, &rows).unwrap();
    } else {
        let specs: Vec<ColumnSpec> = SERIES_COLUMNS
            .iter()
            .map(|c| ColumnSpec::new(c.name, c.unit, c.doc))
            .collect();
        write_f64_table(&path, &specs, &rows, &[]).unwrap();
    }
    // The two layouts really differ on disk.
    let t = read_table(&path).unwrap();
    assert_eq!(t.u64("step").is_some(), integer_counts);
}

#[test]
fn old_double_counts_and_new_integer_counts_collect_together() {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mixed-count-types");
    let _ = std::fs::remove_dir_all(&root);
    job(&root, 1, false);
    job(&root, 2, true);
    let report = collect(&root, &CollectOptions::default()).unwrap();
    assert_eq!(report.averaged.len(), 2);
    let samples = read_table(&root.join("tables").join("samples.parquet")).unwrap();
    // Joined, then made integers again: 80 rows of whole steps.
    let step = samples
        .u64("step")
        .expect("step is uint64 in the joined table");
    assert_eq!(step.len(), 80);
    assert_eq!(step[..3], [0, 100, 200]);
    assert_eq!(step[40..43], [0, 100, 200]);
}
