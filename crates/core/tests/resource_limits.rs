//! Scenes that ask for more memory than a job may have (issue 29, F1 and F2) are refused when
//! they are resolved, by an error that names the key, the limit and the memory they would need,
//! never by a panic or an allocation abort (which kills every job of the sweep process).
//!
//! Every scene goes through the entry point `durian run` and `sweep run` use:
//! `Scene::from_json_value`, `resolve`, `Simulation::new`, each under `catch_unwind`. A refused
//! scene must be refused before `Simulation::new`, which would allocate what it asks for.

use durian_core::scene::MAX_JOB_BYTES;
use durian_core::{Scene, Simulation};
use serde_json::{json, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// What the entry point answers: `Ok` with the built simulation's bubble count, or the error
/// text. A panic fails the test, naming the scene.
fn load(scene: &Value) -> Result<usize, String> {
    let parsed = catch_unwind(AssertUnwindSafe(|| Scene::from_json_value(scene.clone())))
        .unwrap_or_else(|_| panic!("from_json_value panicked on {scene}"))
        .map_err(|e| e.to_string())?;
    let resolved = catch_unwind(AssertUnwindSafe(|| parsed.resolve()))
        .unwrap_or_else(|_| panic!("resolve panicked on {scene}"))
        .map_err(|e| e.to_string())?;
    let sim = catch_unwind(AssertUnwindSafe(|| Simulation::new(&resolved)))
        .unwrap_or_else(|_| panic!("Simulation::new panicked on {scene}"))
        .map_err(|e| e.to_string())?;
    Ok(sim.scene().n())
}

/// Whether the scene is refused before anything is allocated: the scene parses (the value is
/// inside the key's documented range) and `resolve` refuses it. Returns the message.
fn refused_at_resolve(scene: &Value) -> String {
    let parsed = catch_unwind(AssertUnwindSafe(|| Scene::from_json_value(scene.clone())))
        .unwrap_or_else(|_| panic!("from_json_value panicked on {scene}"))
        .unwrap_or_else(|e| panic!("{scene} is inside the documented ranges, but: {e}"));
    match catch_unwind(AssertUnwindSafe(|| parsed.resolve())) {
        Err(_) => panic!("resolve panicked on {scene}"),
        Ok(Ok(_)) => panic!("{scene} resolved, but what it asks for cannot fit in a job"),
        Ok(Err(e)) => e.to_string(),
    }
}

/// Asserts the refusal names `key` as the scene key at fault, the limit, and the memory needed.
fn assert_names(msg: &str, key: &str) {
    assert!(msg.contains(&format!("scene key `{key}`")), "{msg}");
    assert!(msg.contains("MAX_JOB_BYTES = 4.0 GiB"), "{msg}");
    assert!(msg.contains(" GiB (the whole job "), "{msg}");
}

/// A small, fast scene with C(y) measured: 64 bubbles at φ = 0.87, strain 1.
fn corr_scene() -> Value {
    json!({ "phi": 0.87, "n": 64, "strain": 1.0, "sample_strain": 0.1, "corr_every": 0.1 })
}

fn with(mut base: Value, key: &str, v: Value) -> Value {
    base[key] = v;
    base
}

#[test]
fn tiny_corr_bins_are_refused_naming_corr_bin() {
    // F1: 1e-300, 5e-324 and 1e-30 panicked in `Correlation::accumulate` (no bins at all);
    // F2: 1e-9 asked for tens of GB and aborted the process.
    for bin in [1e-300, 5e-324, 1e-30, 1e-12, 1e-9] {
        let msg = refused_at_resolve(&with(corr_scene(), "corr_bin", json!(bin)));
        assert_names(&msg, "corr_bin");
        assert!(msg.contains("C(y) bins 0.5·ly / corr_bin"), "{msg}");
        assert!(msg.contains("`corr_bin` >= "), "{msg}");
    }
}

#[test]
fn tiny_corr_lanes_are_refused_naming_corr_lane_width() {
    // F1: 1e-300 indexed lane 9980695775204976641; F2: 1e-9 and 1e-12 aborted the process.
    for lane in [1e-300, 5e-324, 1e-12, 1e-9] {
        let msg = refused_at_resolve(&with(corr_scene(), "corr_lane_width", json!(lane)));
        assert_names(&msg, "corr_lane_width");
        assert!(msg.contains("C(y) lanes lx / corr_lane_width"), "{msg}");
        assert!(msg.contains("`corr_lane_width` >= "), "{msg}");
    }
}

#[test]
fn a_dilute_box_with_corr_is_refused_naming_corr_bin_and_the_box() {
    // φ = 1e-30 makes a box 10¹⁶ wide: its default C(y) bins and lanes asked for 10¹⁷ bytes.
    for n in [64, 1028] {
        let scene = with(with(corr_scene(), "phi", json!(1e-30)), "n", json!(n));
        let msg = refused_at_resolve(&scene);
        assert_names(&msg, "corr_bin");
        assert!(msg.contains("e16 x "), "the message shows the box: {msg}");
        assert!(msg.contains("`phi` = 1e-30"), "and what set it: {msg}");
    }
}

#[test]
fn more_samples_than_fit_are_refused_naming_the_interval() {
    // Sheared, adaptive (rkc lands on every sample point): 2·10⁹ samples.
    let rkc = json!({ "phi": 0.87, "n": 64, "shear_rate": 5e-6, "strain": 20.0,
                      "sample_strain": 1e-8 });
    let msg = refused_at_resolve(&rkc);
    assert_names(&msg, "sample_strain");
    assert!(msg.contains("samples strain / sample_strain"), "{msg}");
    // Without shear: 10⁹ samples of a relaxation 10⁹ long.
    let relax = json!({ "n": 64, "shear_rate": 0.0, "duration": 1e9, "sample_time": 1.0 });
    let msg = refused_at_resolve(&relax);
    assert_names(&msg, "sample_time");
    // A fixed step takes one sample per step at most: a sample interval below the step is
    // counted as one per step, and 2·10⁴ steps fit.
    let euler = json!({ "n": 64, "strain": 20.0, "sample_strain": 1e-9 });
    let scene = Scene::from_json_value(euler).unwrap();
    assert!(scene.resolve().is_ok());
}

#[test]
fn more_snapshots_than_fit_are_refused_naming_snapshot_every() {
    // rkc lands on every snapshot point: 2·10¹⁰ snapshots.
    let scene = json!({ "phi": 0.87, "n": 64, "shear_rate": 5e-6, "strain": 20.0,
                        "snapshot_every": 1e-9 });
    // Refused by the snapshot-file cap when the scene is parsed, before its memory is counted.
    let msg = load(&scene).unwrap_err();
    assert!(msg.contains("scene key `snapshot_every`"), "{msg}");
    assert!(msg.contains("`snapshot_every` >= "), "{msg}");
}

#[test]
fn more_snapshot_files_than_the_cap_are_refused_and_the_value_it_names_fits() {
    // Issue 29 F5: `snapshot_every = 1e-9` with rkc wrote thousands of files a second. Each
    // snapshot is a file, so their count is capped (MAX_SNAPSHOTS), not only their memory:
    // 2·10⁵ snapshots of 64 bubbles fit in memory but not in the cap.
    let scene = json!({ "phi": 0.87, "n": 64, "shear_rate": 1e-2, "strain": 20.0,
                        "snapshot_every": 1e-4 });
    let msg = load(&scene).unwrap_err();
    assert!(msg.contains("scene key `snapshot_every`"), "{msg}");
    assert!(
        msg.contains("at most 100000 snapshot files per job"),
        "{msg}"
    );
    let fits: f64 = msg
        .rsplit("`snapshot_every` >= ")
        .next()
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no value in {msg}"));
    let ok = json!({ "phi": 0.87, "n": 64, "shear_rate": 1e-2, "strain": 20.0,
                     "snapshot_every": fits });
    let parsed = Scene::from_json_value(ok).unwrap();
    assert!(parsed.resolve().unwrap().planned_snapshots() <= durian_core::scene::MAX_SNAPSHOTS);
}

#[test]
fn too_many_bubbles_are_refused_naming_n_or_box_size() {
    // 10⁷ bubbles (inside `n`'s range) need more than 14 GiB with the full model.
    let msg = refused_at_resolve(&json!({ "n": 10_000_000, "phi": 0.87, "strain": 1.0 }));
    assert_names(&msg, "n");
    assert!(msg.contains("bubbles = 10000000 x 1536 B"), "{msg}");
    assert!(msg.contains("`n` <= 2796"), "{msg}");
    // The same count from the box: a box 5000 wide holds 4.6·10⁶ bubbles at φ = 0.85.
    let msg = refused_at_resolve(&json!({ "box_size": 5000.0, "strain": 1.0 }));
    assert_names(&msg, "box_size");
    assert!(msg.contains("at most 2796"), "{msg}");
    // 10⁶ bubbles fit alone, not with 22 of their snapshots held at once: the snapshots are
    // the larger array and are blamed.
    let scene = json!({ "n": 1_000_000, "phi": 0.87, "strain": 1.0, "sample_strain": 0.1,
                        "snapshot_every": 0.05 });
    let msg = refused_at_resolve(&scene);
    assert_names(&msg, "snapshot_every");
    assert!(msg.contains("snapshots of 1000000 bubbles"), "{msg}");
    assert!(msg.contains("`snapshot_every` >= "), "{msg}");
    let alone = json!({ "n": 1_000_000, "phi": 0.87, "strain": 1.0, "sample_strain": 0.1 });
    assert!(Scene::from_json_value(alone).unwrap().resolve().is_ok());
}

#[test]
fn a_scene_right_below_the_limit_resolves_and_builds() {
    // The smallest bin the refusal names fits (and builds a simulation); 1 % less does not.
    let msg = refused_at_resolve(&with(corr_scene(), "corr_bin", json!(1e-9)));
    let hint = msg
        .split("`corr_bin` >= ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .unwrap_or_else(|| panic!("no hint in {msg}"));
    let bin: f64 = hint.parse().unwrap_or_else(|e| panic!("{hint}: {e}"));
    let resolved = Scene::from_json_value(with(corr_scene(), "corr_bin", json!(bin)))
        .unwrap()
        .resolve()
        .unwrap_or_else(|e| panic!("corr_bin = {bin} (the value named as fitting): {e}"));
    // Close to the limit: the C(y) bins alone take more than 90 % of it.
    let bins = (0.5 * resolved.ly / bin).floor() + 1.0;
    assert!(bins * 64.0 > 0.9 * MAX_JOB_BYTES as f64, "{bins} bins");
    // The bins are zero pages until touched: building the job costs no memory to speak of.
    assert_eq!(
        load(&with(corr_scene(), "corr_bin", json!(bin))),
        Ok(64),
        "corr_bin = {bin}"
    );
    let msg = refused_at_resolve(&with(corr_scene(), "corr_bin", json!(0.99 * bin)));
    assert_names(&msg, "corr_bin");
    // The same for the lanes.
    let msg = refused_at_resolve(&with(corr_scene(), "corr_lane_width", json!(1e-9)));
    let hint = msg.split("`corr_lane_width` >= ").nth(1).unwrap();
    let lane: f64 = hint.split(' ').next().unwrap().parse().unwrap();
    assert_eq!(
        load(&with(corr_scene(), "corr_lane_width", json!(lane))),
        Ok(64)
    );
    refused_at_resolve(&with(corr_scene(), "corr_lane_width", json!(0.99 * lane)));
}

#[test]
fn ordinary_scenes_still_resolve() {
    // The default scene, the thesis' C(y) settings and a long sheared run all fit.
    for scene in [
        json!({ "phi": 0.85 }),
        json!({ "phi": 0.87, "corr_every": 0.1, "dv_every": 0.1, "snapshot_every": 1.0 }),
        json!({ "phi": 0.87, "box_size": 140.0, "corr_every": 0.1 }),
        json!({ "phi": 0.87, "n": 400, "strain": 1e4 }),
    ] {
        let s = Scene::from_json_value(scene.clone()).unwrap();
        s.resolve().unwrap_or_else(|e| panic!("{scene}: {e}"));
    }
}

#[test]
fn the_issue_scenes_are_refused_naming_their_key() {
    // The shapes of issue 29 on the default scene (N = 1028, box 75) with C(y) on; run with
    // `--nocapture` to read the messages.
    for (key, value, blamed) in [
        ("corr_bin", json!(1e-9), "corr_bin"),
        ("corr_bin", json!(1e-300), "corr_bin"),
        ("corr_lane_width", json!(1e-300), "corr_lane_width"),
        ("corr_lane_width", json!(1e-12), "corr_lane_width"),
        ("phi", json!(1e-30), "corr_bin"),
    ] {
        let mut scene = json!({ "corr_every": 0.1 });
        scene[key] = value;
        if key == "phi" {
            scene["n"] = json!(1028);
        }
        let msg = refused_at_resolve(&scene);
        println!("{scene}\n  {msg}");
        assert_names(&msg, blamed);
    }
}
