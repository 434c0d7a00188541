//! Grid expansion: a [`SweepSpec`] becomes a [`Plan`] of [`Job`]s, each a fully resolved scene
//! named by content.
//!
//! A job's id is the first 12 hex digits of sha256 over its resolved scene's canonical JSON
//! (signac's statepoint id), without the keys the scene table marks as outside the id
//! ([`durian_core::scene::IdRole::Outside`], e.g. `transient`): equal physics, equal id, whatever
//! the file's axis order, grid or `[run]` settings. Its readable name (`phi0.8424_gd1e-4_s1`)
//! lists the values of the sweep's axis keys; the folder is `<name>-<id>`, so names may collide
//! without harm.
//!
//! This file owns jobs, the plan and the expansion; `id` computes the content ids, `name` the
//! readable names, `shard` the `--shard i/n` and `--job` selection.

mod id;
mod name;
mod shard;
pub use id::{id_of_scene_json, job_id, ID_BASELINE, ID_HEX_DIGITS};
pub use shard::Shard;

use crate::digest::sha256_hex;
use crate::error::SweepError;
use crate::spec::SweepSpec;
use crate::MAX_JOBS;
use durian_core::{ResolvedScene, Scene};
use name::{job_name, name_order};
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};

/// One job: a resolved scene with its identity.
#[derive(Clone, Debug)]
pub struct Job {
    /// Readable name from the axis values, e.g. `phi0.8424_gd1e-4_s1`.
    pub name: String,
    /// Content id: [`ID_HEX_DIGITS`] hex digits of sha256 of the canonical resolved scene.
    pub id: String,
    /// The scene to simulate.
    pub scene: ResolvedScene,
    /// This job's value of each axis key of the sweep (resolved values).
    pub point: BTreeMap<String, Value>,
    /// Estimated number of steps to the end (end time / dt), for ETAs and scheduling.
    pub total_steps: u64,
}

/// Steps to the end at the first Δt (end time / dt), the plan's unit of progress.
fn planned_steps(scene: &ResolvedScene) -> u64 {
    (scene.end_time() / scene.dt).ceil().max(0.0) as u64
}

impl Job {
    /// A job outside any sweep (`durian run`): the scene's content id, no axis values.
    pub fn single(name: &str, scene: ResolvedScene) -> Job {
        Job {
            name: name.to_string(),
            id: job_id(&scene),
            total_steps: planned_steps(&scene),
            scene,
            point: BTreeMap::new(),
        }
    }

    /// The job's folder name under `jobs/`: `<name>-<id>`.
    pub fn dir_name(&self) -> String {
        format!("{}-{}", self.name, self.id)
    }

    /// Planned cost in bubble-steps (steps × N): a step's cost grows about linearly with N,
    /// so this ranks jobs by wall time for sharding. It ignores that a mean-field step is
    /// cheaper than a full Durian one.
    pub fn planned_cost(&self) -> f64 {
        self.total_steps as f64 * self.scene.n() as f64
    }

    /// Steps done in the plan's units (`total_steps` = end time / first Δt): the job's own
    /// count for a fixed step; for an adaptive integrator, whose steps are fewer and unequal,
    /// its fraction of the run, so progress, rates and ETAs compare with the plan.
    pub fn planned_steps_done(&self, step: u64, fraction: f64) -> u64 {
        if self.scene.scene.integrator.is_adaptive() {
            (self.total_steps as f64 * fraction.clamp(0.0, 1.0)).round() as u64
        } else {
            step
        }
    }

    /// A measured rate (own steps per second) in planned steps per second, as
    /// [`Job::planned_steps_done`] counts them.
    pub fn planned_rate(&self, step: u64, fraction: f64, steps_per_second: f64) -> f64 {
        if step == 0 {
            return steps_per_second;
        }
        steps_per_second * self.planned_steps_done(step, fraction) as f64 / step as f64
    }

    /// Target strain (0 for unsheared relaxation jobs).
    pub fn target_strain(&self) -> f64 {
        if self.scene.scene.shear_rate > 0.0 {
            self.scene.scene.strain
        } else {
            0.0
        }
    }

    /// Whether `selector` (a name, an id, or a `<name>-<id>` folder name) picks this job.
    pub fn matches(&self, selector: &str) -> bool {
        selector == self.name || selector == self.id || selector == self.dir_name()
    }
}

/// The expanded sweep.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The sweep name (file stem).
    pub sweep: String,
    /// Jobs in grid order (grids in file order; within a grid, axes in key order, last fastest).
    pub jobs: Vec<Job>,
    /// Axis keys of the whole sweep, in name order.
    pub axis_keys: Vec<String>,
    /// Grid points dropped because an earlier point had the same id.
    pub duplicates: usize,
}

impl Plan {
    /// sha256 of the plan's defining content: its sweep name, axis keys and sorted job folder
    /// names (each ends in the content id of its resolved scene). Recorded in `manifest.json`
    /// as the sweep's identity; `[run]` settings and comments do not change it.
    pub fn sha256(&self) -> String {
        let mut dirs: Vec<String> = self.jobs.iter().map(Job::dir_name).collect();
        dirs.sort();
        let text = format!(
            "{}\n{}\n{}",
            self.sweep,
            self.axis_keys.join(","),
            dirs.join("\n")
        );
        sha256_hex(text.as_bytes())
    }
}

/// Expands every grid, validates and resolves each point, names it and drops duplicates.
pub fn expand(spec: &SweepSpec) -> Result<Plan, SweepError> {
    let total = spec
        .grids
        .iter()
        .fold(0u128, |acc, g| acc.saturating_add(g.len()));
    if total > MAX_JOBS as u128 {
        return Err(SweepError::TooManyJobs {
            count: total,
            limit: MAX_JOBS,
        });
    }
    let keys: BTreeSet<String> = spec
        .grids
        .iter()
        .flat_map(|g| g.axes.keys().cloned())
        .collect();
    let axis_keys = name_order(&keys);
    let mut points: Vec<Map<String, Value>> = Vec::new();
    if spec.grids.is_empty() {
        points.push(spec.base.clone().into_iter().collect());
    }
    for grid in &spec.grids {
        if grid.is_empty() {
            return Err(SweepError::EmptyGrid(format!(
                "grid {} has an axis with no value",
                grid.label.as_deref().unwrap_or("")
            )));
        }
        let axes: Vec<(&String, &Vec<Value>)> = grid.axes.iter().collect();
        let mut index = vec![0usize; axes.len()];
        loop {
            let mut point: Map<String, Value> = spec.base.clone().into_iter().collect();
            for (a, (k, values)) in axes.iter().enumerate() {
                point.insert((*k).clone(), values[index[a]].clone());
            }
            points.push(point);
            // Odometer increment, last axis fastest.
            let mut a = axes.len();
            loop {
                if a == 0 {
                    break;
                }
                a -= 1;
                index[a] += 1;
                if index[a] < axes[a].1.len() {
                    break;
                }
                index[a] = 0;
            }
            if index.iter().all(|&i| i == 0) {
                break;
            }
        }
    }
    let mut jobs = Vec::with_capacity(points.len());
    let mut seen = BTreeSet::new();
    let mut duplicates = 0;
    for point in points {
        let describe = || {
            let text = keys
                .iter()
                .filter_map(|k| point.get(k).map(|v| format!("{k}={v}")))
                .collect::<Vec<_>>()
                .join(", ");
            if text.is_empty() {
                "[base]".to_string()
            } else {
                text
            }
        };
        let scene = Scene::from_json_value(Value::Object(point.clone()))
            .and_then(|s| s.resolve())
            .map_err(|error| SweepError::InvalidPoint {
                point: describe(),
                error,
            })?;
        let id = job_id(&scene);
        if !seen.insert(id.clone()) {
            duplicates += 1;
            continue;
        }
        let flat = scene.to_flat_json();
        let resolved: BTreeMap<String, Value> = axis_keys
            .iter()
            .map(|k| (k.clone(), flat.get(k).cloned().unwrap_or(Value::Null)))
            .collect();
        let total_steps = planned_steps(&scene);
        jobs.push(Job {
            name: job_name(&axis_keys, &resolved),
            id,
            scene,
            point: resolved,
            total_steps,
        });
    }
    if jobs.is_empty() {
        return Err(SweepError::EmptyGrid("no grid point".into()));
    }
    Ok(Plan {
        sweep: spec.name.clone(),
        jobs,
        axis_keys,
        duplicates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn plan(text: &str) -> Plan {
        expand(&SweepSpec::from_str_named(text, "t").unwrap()).unwrap()
    }

    pub(super) const SMALL: &str = "[base]\nn = 40\nstrain = 2\n";

    #[test]
    fn adaptive_jobs_count_progress_in_planned_steps() {
        let p = plan(&format!(
            "{SMALL}[axes]\nphi = [0.87]\nshear_rate = [1e-5, 1e-3]\n"
        ));
        let (rkc, euler) = (&p.jobs[0], &p.jobs[1]);
        assert_eq!(rkc.scene.scene.integrator, durian_core::Integrator::Rkc);
        assert_eq!(euler.scene.scene.integrator, durian_core::Integrator::Euler);
        // Half-way in 300 of its own steps: half the plan's steps, at the plan's rate.
        let half = rkc.total_steps / 2;
        assert_eq!(rkc.planned_steps_done(300, 0.5), half);
        let rate = rkc.planned_rate(300, 0.5, 10.0);
        assert!((rate - 10.0 * half as f64 / 300.0).abs() < 1e-9, "{rate}");
        // A fixed step counts its own steps.
        assert_eq!(euler.planned_steps_done(300, 0.9), 300);
        assert_eq!(euler.planned_rate(300, 0.9, 10.0), 10.0);
    }

    #[test]
    fn grids_union_without_duplicates() {
        let p = plan(&format!(
            "{SMALL}[[grid]]\naxes = {{ phi = [0.87], shear_rate = [1e-3, 1e-4] }}\n\
             [[grid]]\naxes = {{ phi = [0.85, 0.87], shear_rate = [1e-4] }}\n"
        ));
        assert_eq!(p.jobs.len(), 3);
        assert_eq!(p.duplicates, 1);
    }

    #[test]
    fn invalid_point_names_the_point_and_key() {
        let spec =
            SweepSpec::from_str_named(&format!("{SMALL}[axes]\nphi = [0.85, 2.0]\n"), "t").unwrap();
        let err = expand(&spec).unwrap_err().to_string();
        assert!(err.contains("phi=2.0") && err.contains("`phi`"), "{err}");
    }
}
