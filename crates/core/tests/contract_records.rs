//! core writes `scene.json` and `summary.json` from its own types; readers take them through the
//! contract's records (`durian_contract::SceneRecord`, `SummaryRecord`). These tests hold the
//! writers to the records: a field renamed or retyped on core's side fails here, not in a
//! reader of a finished sweep.

use durian_contract::{SceneRecord, SummaryRecord, NUMERICS_VERSION};
use durian_core::scene::{Dissipation, Integrator};
use durian_core::{Scene, Simulation};

fn small(integrator: Integrator, dissipation: Dissipation) -> Scene {
    Scene {
        phi: 0.86,
        box_size: 12.0,
        shear_rate: 1e-3,
        strain: 0.01,
        seed: 7,
        integrator,
        dissipation,
        ..Scene::default()
    }
}

#[test]
fn the_resolved_scene_reads_as_the_scene_record() {
    for (integrator, dissipation, name, word) in [
        (Integrator::Euler, Dissipation::Durian, "euler", "durian"),
        (Integrator::Rkc, Dissipation::MeanField, "rkc", "mean_field"),
        (
            Integrator::AdaptiveImplicit,
            Dissipation::Durian,
            "adaptive_implicit",
            "durian",
        ),
    ] {
        let resolved = small(integrator, dissipation).resolve().unwrap();
        let json = resolved.to_flat_json();
        let rec: SceneRecord = serde_json::from_value(json.clone())
            .unwrap_or_else(|e| panic!("scene.json of {name} is not a SceneRecord: {e}\n{json}"));
        assert_eq!(rec.phi, resolved.scene.phi);
        assert_eq!(rec.shear_rate, resolved.scene.shear_rate);
        assert_eq!(rec.n, resolved.n() as u64);
        assert_eq!((rec.lx, rec.ly), (resolved.lx, resolved.ly));
        assert_eq!(rec.seed, 7);
        assert_eq!(rec.strain, 0.01);
        assert_eq!(rec.dissipation, word);
        assert_eq!(rec.integrator.as_deref(), Some(name));
        assert_eq!(rec.transient, Some(resolved.scene.transient));
    }
}

#[test]
fn the_run_summary_reads_as_the_summary_record() {
    let resolved = small(Integrator::Euler, Dissipation::Durian)
        .resolve()
        .unwrap();
    let mut sim = Simulation::new(&resolved).unwrap();
    sim.run().unwrap();
    let summary = sim.summary();
    let json = serde_json::to_value(&summary).unwrap();
    let rec: SummaryRecord = serde_json::from_value(json.clone())
        .unwrap_or_else(|e| panic!("summary.json is not a SummaryRecord: {e}\n{json}"));
    assert_eq!(rec.numerics_version, NUMERICS_VERSION);
    assert_eq!(rec.steps, summary.steps);
    assert!(rec.steps > 0);
    assert_eq!(rec.wall_seconds, summary.wall_seconds);
    assert_eq!(rec.steps_per_second, summary.steps_per_second);
    assert_eq!(rec.energy, summary.energy);
    assert!(rec.energy.is_some(), "a fresh job keeps its energy balance");
}

#[test]
fn the_measurement_tables_are_named_as_the_contract_names_their_files() {
    // The runner writes each extra table to `<stem>.parquet`; collect reads the contract's names.
    let scene = Scene {
        corr_every: Some(0.005),
        dv_every: Some(0.005),
        ..small(Integrator::Euler, Dissipation::Durian)
    };
    let mut sim = Simulation::new(&scene.resolve().unwrap()).unwrap();
    sim.run().unwrap();
    let files: Vec<String> = sim
        .extra_tables()
        .iter()
        .map(|(stem, _, _)| format!("{stem}.parquet"))
        .collect();
    use durian_contract::files::{CORR_FILE, DV_HIST_FILE};
    assert_eq!(files, [CORR_FILE, DV_HIST_FILE]);
}
