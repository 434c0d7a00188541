//! Grid expansion: a [`SweepSpec`] becomes a [`Plan`] of [`Job`]s, each a fully resolved scene
//! named by content.
//!
//! A job's id is the first 12 hex digits of sha256 over its resolved scene's canonical JSON
//! (signac's statepoint id), without the keys the scene table marks as outside the id
//! ([`durian_core::scene::IdRole::Outside`], e.g. `transient`): equal physics, equal id, whatever
//! the file's axis order, grid or `[run]` settings. Its readable name (`phi0.8424_gd1e-4_s1`)
//! lists the values of the sweep's axis keys; the folder is `<name>-<id>`, so names may collide
//! without harm.

use crate::digest::sha256_hex;
use crate::error::SweepError;
use crate::spec::SweepSpec;
use crate::MAX_JOBS;
use durian_core::{ResolvedScene, Scene};
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};

/// Hex digits of the sha256 kept in a job id: 48 bits, so a collision among 10⁵ jobs has
/// probability ~10⁻⁵.
pub const ID_HEX_DIGITS: usize = 12;

/// Name fragments for common axis keys, in the order they appear in names.
const NAME_ORDER: &[(&str, &str)] = &[
    ("phi", "phi"),
    ("shear_rate", "gd"),
    ("seed", "s"),
    ("n", "n"),
    ("box_size", "L"),
    ("dissipation", ""),
    ("integrator", ""),
    ("solver", ""),
];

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

/// The resolved default scene as it was when ids were introduced (flat JSON). A job's id hashes
/// only the keys whose value differs from this baseline, so a scene key added later with a
/// default leaves every existing id unchanged, while changing a default in the core (which
/// changes physics) changes the ids of the jobs that relied on it. A key missing here is
/// compared with the core's current default; `tests::baseline_covers_every_scene_key` asks for
/// it to be added with the default it was introduced with.
pub const ID_BASELINE: &str = include_str!("id_baseline.json");

fn baseline() -> &'static Map<String, Value> {
    static BASELINE: std::sync::OnceLock<Map<String, Value>> = std::sync::OnceLock::new();
    BASELINE.get_or_init(|| {
        let mut map: Map<String, Value> =
            serde_json::from_str(ID_BASELINE).expect("id_baseline.json is a JSON object");
        if let Ok(current) = Scene::default().resolve() {
            if let Value::Object(defaults) = current.to_flat_json() {
                for (k, v) in defaults {
                    map.entry(k).or_insert(v);
                }
            }
        }
        map
    })
}

/// A job's id: sha256 of the canonical resolved scene, without the keys outside the id and without
/// the keys equal to [`ID_BASELINE`] (an injective reduction: two scenes that differ in any key
/// still differ in what is hashed).
pub fn job_id(scene: &ResolvedScene) -> String {
    let v: Value = serde_json::from_str(&scene.canonical_json()).expect("canonical JSON parses");
    id_of_scene_json(v)
}

/// The job id of a scene in its flat JSON form (the content of a job's `scene.json`): what
/// [`job_id`] computes, so a reader can check that a `scene.json` still names its folder.
pub fn id_of_scene_json(mut v: Value) -> String {
    if let Some(map) = v.as_object_mut() {
        for k in durian_core::scene::keys_outside_id() {
            map.remove(k);
        }
        let base = baseline();
        map.retain(|k, val| base.get(k) != Some(val));
    }
    // Keys stay sorted (serde_json maps are BTreeMaps here), so the text is canonical.
    let text = serde_json::to_string(&v).expect("JSON serializes");
    let mut id = sha256_hex(text.as_bytes());
    id.truncate(ID_HEX_DIGITS);
    id
}

/// Formats a number for a name: plain decimals in [1e-3, 1e6), `1e-4` style outside.
fn name_number(v: &serde_json::Number) -> String {
    if let Some(i) = v.as_i64() {
        return i.to_string();
    }
    let x = v.as_f64().unwrap_or(f64::NAN);
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn name_value(v: &Value) -> String {
    let raw = match v {
        Value::Number(n) => name_number(n),
        Value::String(s) => s.clone(),
        Value::Bool(b) => b.to_string(),
        Value::Null => "none".into(),
        Value::Object(m) if m.len() == 1 => {
            // `init = { file = "runs/a.json" }` reads best as its file stem.
            let (_, inner) = m.iter().next().expect("one entry");
            let s = name_value(inner);
            s.rsplit('/')
                .next()
                .unwrap_or(&s)
                .trim_end_matches(".json")
                .to_string()
        }
        other => other.to_string(),
    };
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "+-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Orders axis keys for names: the common ones first ([`NAME_ORDER`]), then alphabetically.
fn name_order(keys: &BTreeSet<String>) -> Vec<String> {
    let mut out: Vec<String> = NAME_ORDER
        .iter()
        .filter(|(k, _)| keys.contains(*k))
        .map(|(k, _)| k.to_string())
        .collect();
    out.extend(
        keys.iter()
            .filter(|k| !NAME_ORDER.iter().any(|(n, _)| n == k))
            .cloned(),
    );
    out
}

fn job_name(axis_keys: &[String], point: &BTreeMap<String, Value>) -> String {
    if axis_keys.is_empty() {
        return "job".into();
    }
    let mut name = axis_keys
        .iter()
        .map(|k| {
            let prefix = NAME_ORDER
                .iter()
                .find(|(n, _)| n == k)
                .map(|(_, p)| p.to_string())
                .unwrap_or_else(|| k.clone());
            format!("{prefix}{}", name_value(&point[k]))
        })
        .collect::<Vec<_>>()
        .join("_");
    // Folder names stay well under file-system limits whatever the axes.
    if name.len() > 120 {
        name.truncate(120);
    }
    name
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

impl Plan {
    /// The jobs a `--shard i/n` and `--job` selection keeps, in plan order.
    pub fn select(
        &self,
        shard: Option<Shard>,
        selectors: &[String],
    ) -> Result<Vec<&Job>, SweepError> {
        for s in selectors {
            if !self.jobs.iter().any(|j| j.matches(s)) {
                return Err(SweepError::Usage(format!(
                    "no job of sweep `{}` is named `{s}` (give a name, an id or a folder name; \
                     `durian sweep status` lists them)",
                    self.sweep
                )));
            }
        }
        let owner = shard.map(|s| self.shard_owners(s.count));
        Ok(self
            .jobs
            .iter()
            .enumerate()
            .filter(|(i, _)| shard.is_none_or(|s| owner.as_ref().is_some_and(|o| o[*i] == s.index)))
            .filter(|(_, j)| selectors.is_empty() || selectors.iter().any(|s| j.matches(s)))
            .map(|(_, j)| j)
            .collect())
    }
}

impl Plan {
    /// The shard (in `0..count`) of every job, balanced by planned cost: jobs in decreasing
    /// [`Job::planned_cost`] (plan order among equals) each go to the shard with the least cost
    /// so far (the lowest index among equals), i.e. longest-processing-time-first. A function
    /// of the plan alone, so every array task and every requeue computes the same split.
    pub fn shard_owners(&self, count: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.jobs.len()).collect();
        order.sort_by(|&a, &b| {
            self.jobs[b]
                .planned_cost()
                .total_cmp(&self.jobs[a].planned_cost())
                .then(a.cmp(&b))
        });
        let mut load = vec![0.0f64; count.max(1)];
        let mut owner = vec![0; self.jobs.len()];
        for i in order {
            let (k, _) = load
                .iter()
                .enumerate()
                .min_by(|x, y| x.1.total_cmp(y.1).then(x.0.cmp(&y.0)))
                .expect("at least one shard");
            owner[i] = k;
            load[k] += self.jobs[i].planned_cost();
        }
        owner
    }
}

/// `--shard i/n`: this process takes shard `i` of `n` (0-based, so SLURM's
/// `$SLURM_ARRAY_TASK_ID` with `--array=0-(n-1)` fits directly); [`Plan::shard_owners`] splits
/// the plan so that the shards' planned costs are as equal as longest-first allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, in `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = || {
            SweepError::Usage(format!(
                "--shard `{s}`: expected i/n with 0 ≤ i < n, e.g. 0/4"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Plan {
        expand(&SweepSpec::from_str_named(text, "t").unwrap()).unwrap()
    }

    const SMALL: &str = "[base]\nn = 40\nstrain = 2\n";

    #[test]
    fn names_are_readable() {
        let p = plan(&format!(
            "{SMALL}[axes]\nseed = [1]\nshear_rate = [1e-4]\nphi = [0.8424]\n"
        ));
        assert_eq!(p.jobs[0].name, "phi0.8424_gd1e-4_s1");
        assert_eq!(p.jobs[0].id.len(), ID_HEX_DIGITS);
        assert_eq!(
            p.jobs[0].dir_name(),
            format!("phi0.8424_gd1e-4_s1-{}", p.jobs[0].id)
        );
    }

    #[test]
    fn run_settings_and_description_do_not_change_ids() {
        let a = plan(&format!("{SMALL}[axes]\nphi = [0.85, 0.9]\n"));
        let b = plan(&format!(
            "description = \"x\"\n{SMALL}[run]\ncheckpoint_wall = 5\n[axes]\nphi = [0.85, 0.9]\n"
        ));
        let ids = |p: &Plan| p.jobs.iter().map(|j| j.id.clone()).collect::<Vec<_>>();
        assert_eq!(ids(&a), ids(&b));
    }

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
    fn physics_changes_ids_and_defaults_do_not() {
        let a = plan(&format!("{SMALL}[axes]\nphi = [0.85]\n"));
        let b = plan(&format!("{SMALL}k = 1.0\n[axes]\nphi = [0.85]\n"));
        let c = plan(&format!("{SMALL}k = 2.0\n[axes]\nphi = [0.85]\n"));
        assert_eq!(
            a.jobs[0].id, b.jobs[0].id,
            "writing a default is the same physics"
        );
        assert_ne!(a.jobs[0].id, c.jobs[0].id);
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

    #[test]
    fn baseline_covers_every_scene_key() {
        let base: Map<String, Value> = serde_json::from_str(ID_BASELINE).unwrap();
        // Keys outside the id need no frozen default: they are never hashed.
        let hashed = durian_core::scene::SCENE_REFERENCE
            .iter()
            .filter(|d| d.id == durian_core::scene::IdRole::Physics)
            .map(|d| d.key);
        for k in hashed {
            assert!(
                base.contains_key(k),
                "scene key `{k}` is not in crates/sweep/src/id_baseline.json: add it with the \
                 default it was introduced with, so existing job ids stay valid"
            );
        }
    }

    #[test]
    fn shards_partition_the_plan() {
        let p = plan(&format!("{SMALL}[axes]\nseed = {{ from = 1, to = 10 }}\n"));
        let mut all: Vec<String> = (0..3)
            .flat_map(|i| {
                p.select(Some(Shard { index: i, count: 3 }), &[])
                    .unwrap()
                    .into_iter()
                    .map(|j| j.id.clone())
                    .collect::<Vec<_>>()
            })
            .collect();
        all.sort();
        let mut want: Vec<String> = p.jobs.iter().map(|j| j.id.clone()).collect();
        want.sort();
        assert_eq!(all, want);
        assert!("3/3".parse::<Shard>().is_err());

        // Balanced by cost: the fig2_4 shape (one axis of rates over five decades) split in
        // 4 leaves no shard with more than the largest job plus the mean.
        let p = plan(&format!(
            "{SMALL}[axes]\nshear_rate = {{ from = 1e-6, to = 1e-1, per_decade = 2 }}\nseed = [1, 2, 3]\n"
        ));
        let owners = p.shard_owners(4);
        let mut load = [0.0f64; 4];
        for (j, o) in p.jobs.iter().zip(&owners) {
            load[*o] += j.planned_cost();
        }
        let total: f64 = load.iter().sum();
        let largest = p.jobs.iter().map(Job::planned_cost).fold(0.0, f64::max);
        let max = load.iter().cloned().fold(0.0, f64::max);
        assert!(max <= total / 4.0 + largest, "{load:?}");
        // The three γ̇ = 1e-6 jobs, the longest, land on three different shards.
        let slow: Vec<usize> = p
            .jobs
            .iter()
            .zip(&owners)
            .filter(|(j, _)| j.total_steps == p.jobs.iter().map(|j| j.total_steps).max().unwrap())
            .map(|(_, o)| *o)
            .collect();
        assert_eq!(slow.len(), 3);
        assert!(
            slow[0] != slow[1] && slow[1] != slow[2] && slow[0] != slow[2],
            "{slow:?}"
        );
        assert_eq!(owners, p.shard_owners(4), "deterministic");
        assert!("1/0".parse::<Shard>().is_err());
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
    }
}
