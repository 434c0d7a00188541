//! Extending a finished job: a longer job of otherwise the same scene continues from the state
//! the shorter one kept at its last checkpoint boundary, and ends bit-identical to a run of the
//! longer job from scratch.
//!
//! It is exact because, with a fixed step, nothing before the end of a run depends on how long
//! the run is: the step count, the sampling and measurement schedules (in strain) and the
//! workspace rebuilds (every [`EPOCH`] steps) are all independent of `strain`. An adaptive
//! integrator aims each step at the next sample point, or at the end of the run when that
//! comes first, so only its steps after the end came in sight depend on the run's length: its
//! shared state is the last boundary reached while it still aimed at a sample point below the
//! end ([`Simulation::at_shared_boundary`]).

use super::{Checkpoint, SimError, Simulation, EPOCH};
use crate::scene::ResolvedScene;
use serde_json::Value;

/// Scene keys a job may change when it extends another: the run length, and `transient`, which
/// only the averaging reads.
pub const EXTENSIBLE_KEYS: &[&str] = &["strain", "duration", "transient"];

impl Simulation {
    /// Whether a longer run of this scene passes through the state now, at a checkpoint
    /// boundary, so that [`Simulation::extend_from`] can continue from it: with a fixed step,
    /// the step [`Simulation::last_boundary_step`]; with an adaptive one, any boundary whose
    /// steps all aimed at sample points below the end (the grid point aimed at now is below it,
    /// and those aimed at before were lower still). The last such state is the one to keep.
    pub fn at_shared_boundary(&self) -> bool {
        let step = self.progress().step;
        match self.last_boundary_step() {
            Some(b) => step == b,
            None => {
                step.is_multiple_of(EPOCH)
                    && self.next_grid_time() < self.scene.end_time() * (1.0 - 1e-12)
            }
        }
    }

    /// The step of the last checkpoint boundary at or before the end of the run, where the
    /// state that [`Simulation::extend_from`] needs is taken; `None` for adaptive integrators,
    /// whose step count is not known in advance (see [`Simulation::at_shared_boundary`]).
    pub fn last_boundary_step(&self) -> Option<u64> {
        if self.scene.scene.integrator.is_adaptive() {
            return None;
        }
        // The first step at which `is_finished` holds: the same rounding tolerance as there.
        let end = self.scene.end_time() * (1.0 + 1e-12) + 1e-12;
        let dt = self.scene.dt;
        let mut last = (end / dt).floor() as u64;
        while last as f64 * dt <= end {
            last += 1;
        }
        while last > 0 && (last - 1) as f64 * dt > end {
            last -= 1;
        }
        Some(last / EPOCH * EPOCH)
    }

    /// Continues `scene` from the checkpoint a shorter job of the same scene kept at its last
    /// boundary (see [`Simulation::at_shared_boundary`]). Refuses a checkpoint of a scene that
    /// differs in anything but [`EXTENSIBLE_KEYS`], and one that is not shorter.
    pub fn extend_from(
        scene: &ResolvedScene,
        mut ckpt: Checkpoint,
    ) -> Result<Simulation, SimError> {
        let parent: Value = serde_json::from_str(&ckpt.scene)
            .map_err(|e| SimError::Checkpoint(format!("its scene is not JSON: {e}")))?;
        shorter_run_of(&parent, scene).map_err(SimError::Checkpoint)?;
        ckpt.scene = scene.canonical_json();
        Simulation::from_checkpoint(scene, ckpt)
    }
}

/// The end time (strain / γ̇, or `duration`) of `parent`, a flat scene (`scene.json`, a
/// checkpoint's scene), when it is `scene` but for a strictly shorter run: only
/// [`EXTENSIBLE_KEYS`] differ. Otherwise why not. A shorter child would have to stop before
/// the parent's boundary state, which it cannot reach backwards.
pub fn shorter_run_of(parent: &Value, scene: &ResolvedScene) -> Result<f64, String> {
    let differing = differing_keys(parent, &scene.to_flat_json());
    if let Some(k) = differing
        .iter()
        .find(|k| !EXTENSIBLE_KEYS.contains(&k.as_str()))
    {
        return Err(format!(
            "its scene differs in `{k}`; only {EXTENSIBLE_KEYS:?} may change"
        ));
    }
    let end = match (parent["duration"].as_f64(), parent["strain"].as_f64()) {
        (Some(d), _) => d,
        (None, Some(s)) => s / parent["shear_rate"].as_f64().unwrap_or(f64::NAN),
        _ => f64::NAN,
    };
    if end
        .partial_cmp(&scene.end_time())
        .is_some_and(|o| o.is_lt())
    {
        Ok(end)
    } else {
        Err("it is not from a shorter run of this scene".into())
    }
}

/// Keys whose values differ between two flat scene objects. A key missing on one side counts
/// as null there: a scene written before an optional key existed (a checkpoint from an older
/// durian) means what a scene with that key unset means today.
pub fn differing_keys(a: &Value, b: &Value) -> Vec<String> {
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
        return vec!["<not an object>".into()];
    };
    let null = Value::Null;
    let mut keys: Vec<String> = a
        .keys()
        .chain(b.keys().filter(|k| !a.contains_key(*k)))
        .filter(|k| a.get(*k).unwrap_or(&null) != b.get(*k).unwrap_or(&null))
        .cloned()
        .collect();
    keys.sort();
    keys
}
