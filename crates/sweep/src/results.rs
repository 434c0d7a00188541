//! A sweep's results folder as `collect` reads it: which folder its input means, the job
//! folders of its plan, the provenance of its tables, and the scene keys' units. Only the binary sees both this crate and the
//! tables (`durian-collect` never depends on the solver's crates), so it hands these over.

use crate::error::SweepError;
use crate::layout::{self, SweepDir};
use crate::runner::check_identity;
use crate::spec::SweepSpec;
use durian_contract::Manifest;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The sweep file `collect` was given as `input`, `--set` applied as every sweep command applies
/// it; `None` for a results folder, which takes no `--set` (its name already carries them).
pub fn sweep_input(input: &Path, sets: &[String]) -> Result<Option<SweepSpec>, SweepError> {
    if input.extension().is_some_and(|e| e == "toml") {
        return SweepSpec::load(input, sets).map(Some);
    }
    match sets.first() {
        None => Ok(None),
        Some(s) => Err(SweepError::Usage(format!(
            "--set {s}: overrides apply to a sweep file, and {} is a results folder (its name \
             already carries the overrides it was run with, e.g. results/<stem>+KEY=VALUE/); \
             give that folder without --set, or the sweep file with the same --set as `durian \
             sweep run`",
            input.display()
        ))),
    }
}

/// The results folder of sweep file `input` run with overrides `sets` (`spec`, loaded with
/// them): `<root>/<name>/`, the name carrying the overrides (`tiny+phi=0.95`); refused when
/// that sweep has not run yet.
pub fn overridden_dir(
    spec: &SweepSpec,
    root: &Path,
    input: &Path,
    sets: &[String],
) -> Result<PathBuf, SweepError> {
    let dir = SweepDir::new(root, &spec.name).root;
    if dir.join(layout::JOBS_DIR).is_dir() {
        return Ok(dir);
    }
    let sets: String = sets.iter().map(|s| format!(" --set {s}")).collect();
    Err(SweepError::Results(format!(
        "{}: no results yet (no `jobs/` inside): run the sweep with these overrides first, \
         `durian sweep run {}{sets}` (or pass --results if its results live under another root)",
        dir.display(),
        input.display()
    )))
}

/// The folder names (under `jobs/`) of the plan of results folder `dir`: the sweep file's
/// current expansion (refused if the folder is another sweep file's), else the folder's
/// `manifest.json`, else every folder under `jobs/`, sorted.
pub fn plan_folders(spec: Option<&SweepSpec>, dir: &Path) -> Result<Vec<String>, SweepError> {
    let sweep_dir = SweepDir {
        root: dir.to_path_buf(),
    };
    if let Some(spec) = spec {
        let plan = crate::grid::expand(spec)?;
        check_identity(&plan, &sweep_dir, spec)?;
        return Ok(plan.jobs.iter().map(|j| j.dir_name()).collect());
    }
    let manifest = sweep_dir.manifest();
    let unreadable = |what: String| SweepError::Results(what);
    if manifest.is_file() {
        let bytes = std::fs::read(&manifest)
            .map_err(|e| unreadable(format!("reading {}: {e}", manifest.display())))?;
        let m: Manifest<Value> = serde_json::from_slice(&bytes).map_err(|e| {
            unreadable(format!(
                "{}: not a durian manifest: {e}",
                manifest.display()
            ))
        })?;
        return m
            .jobs
            .iter()
            .map(|j| {
                j.dir
                    .strip_prefix(layout::JOBS_DIR)
                    .and_then(|d| d.strip_prefix('/'))
                    .map(str::to_string)
                    .ok_or_else(|| {
                        unreadable(format!(
                            "{}: a job whose `dir` is not under jobs/",
                            manifest.display()
                        ))
                    })
            })
            .collect();
    }
    let jobs_dir = sweep_dir.jobs();
    let mut v: Vec<String> = std::fs::read_dir(&jobs_dir)
        .map_err(|e| unreadable(format!("reading {}: {e}", jobs_dir.display())))?
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    Ok(v)
}

/// What every table, collected or a job's own, says of the binary that wrote it: the numerics
/// version, the binary's `version` and its `commit`.
pub fn binary_provenance(version: &str, commit: &str) -> Vec<(String, String)> {
    vec![
        (
            "durian.numerics_version".to_string(),
            crate::NUMERICS_VERSION.to_string(),
        ),
        ("durian.version".to_string(), version.to_string()),
        ("durian.git_commit".to_string(), commit.to_string()),
    ]
}

/// Provenance for every table: the numerics version, the binary's `version` and `commit`, and
/// the sweep file (`input`), its hashes and resolved base scene, from `spec` when the sweep
/// file was given, else from the manifest of results folder `dir`.
pub fn provenance(
    spec: Option<&SweepSpec>,
    input: &Path,
    dir: &Path,
    version: &str,
    commit: &str,
) -> Vec<(String, String)> {
    let mut p = binary_provenance(version, commit);
    let base_scene = |base: &Value| {
        durian_core::Scene::from_json_value(base.clone())
            .and_then(|s| s.resolve())
            .map(|r| r.canonical_json())
            .unwrap_or_else(|_| base.to_string())
    };
    if let Some(spec) = spec {
        if let Ok(plan) = crate::grid::expand(spec) {
            p.push(("sweep.plan_sha256".into(), plan.sha256()));
        }
        p.push(("sweep.file".into(), input.display().to_string()));
        p.push(("sweep.file_sha256".into(), spec.source_sha256.clone()));
        let base = serde_json::to_value(&spec.base).unwrap_or_default();
        p.push(("sweep.base_scene".into(), base_scene(&base)));
        return p;
    }
    let manifest = dir.join(layout::MANIFEST_FILE);
    if let Some(m) = std::fs::read(&manifest)
        .ok()
        .and_then(|b| serde_json::from_slice::<Manifest<Value>>(&b).ok())
    {
        for (key, value) in [
            ("sweep.file", &m.source),
            ("sweep.file_sha256", &m.source_sha256),
            ("sweep.plan_sha256", &m.plan_sha256),
        ] {
            if !value.is_empty() {
                p.push((key.into(), value.clone()));
            }
        }
        let base = Value::Object(m.base.into_iter().collect());
        p.push(("sweep.base_scene".into(), base_scene(&base)));
    }
    p
}

/// Every scene key's unit (empty for a dimensionless `-`) and effect, for the documentation
/// of the tables' swept-key columns.
pub fn scene_key_docs() -> BTreeMap<String, (String, String)> {
    durian_core::scene::SCENE_REFERENCE
        .iter()
        .map(|k| {
            let unit = if k.unit == "-" { "" } else { k.unit };
            (k.key.to_string(), (unit.to_string(), k.effect.to_string()))
        })
        .collect()
}
