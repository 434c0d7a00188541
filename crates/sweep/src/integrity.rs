//! Per-job integrity: when a job finishes, `outputs.json` records the size and sha256 of every
//! output it wrote (series, final configuration, summary, extra tables, snapshots) and of its
//! resolved scene; [`verify`] checks a job folder against it.
//!
//! A finished job is trusted only when its `outputs.json` verifies: every recorded file exists
//! with its recorded size and hash, the required outputs are among them, and the `scene.json`
//! still hashes to the id in the folder's name. `sweep status` shows any other finished job as
//! damaged, `sweep run` runs it again, `sweep verify` lists it, and `collect` never averages it.
//!
//! The files left out are the ones that change after the job is done or mean nothing on their
//! own: `status.json`, `log`, `lock`, checkpoints and temporary files.

use crate::digest::sha256_hex;
use crate::grid::{id_of_scene_json, Plan};
use crate::io::{self, Kind};
use crate::layout::{self, JobDir, SweepDir};
use crate::status::{JobStatus, State, StatusFile};
use serde_json::{json, Map, Value};
use std::fmt;
use std::path::Path;

/// The format line of `outputs.json`.
pub const FORMAT: &str = "durian-job-outputs 1";

/// Outputs every finished job has; an `outputs.json` without one of them is damaged.
pub const REQUIRED: &[&str] = &[
    layout::SCENE_FILE,
    layout::SERIES_FILE,
    layout::SUMMARY_FILE,
    layout::FINAL_FILE,
];

/// Why a finished job cannot be trusted: the file and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Damage {
    /// The file, relative to the job folder (`series.parquet`, `snapshots/snap_00001.json`).
    pub file: String,
    /// What is wrong (missing, size, checksum, id).
    pub reason: String,
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file, self.reason)
    }
}

fn damage(file: &str, reason: impl Into<String>) -> Damage {
    Damage {
        file: file.to_string(),
        reason: reason.into(),
    }
}

/// Whether a file name in a job folder is an output to record.
fn is_output(name: &str) -> bool {
    !(name.starts_with('.')
        || name == layout::STATUS_FILE
        || name == layout::LOG_FILE
        || name == layout::LOCK_FILE
        || name == layout::OUTPUTS_FILE
        || name.ends_with(layout::CHECKPOINT_SUFFIX)
        || name.ends_with(layout::ROWS_SUFFIX)
        || name.ends_with(layout::CORRUPT_SUFFIX))
}

/// Every output file under `dir` (one level of sub-folders, for `snapshots/`), sorted, as
/// paths relative to `dir` with `/` separators.
fn outputs(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !is_output(&name) {
            continue;
        }
        let ty = entry.file_type()?;
        if ty.is_file() {
            out.push(name);
        } else if ty.is_dir() {
            for sub in std::fs::read_dir(entry.path())? {
                let sub = sub?;
                let sname = sub.file_name().to_string_lossy().into_owned();
                if sub.file_type()?.is_file() && is_output(&sname) {
                    out.push(format!("{name}/{sname}"));
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The id part of a job folder name `<name>-<id>`.
pub fn folder_id(dir: &Path) -> String {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    name.rsplit_once('-')
        .map_or(name.clone(), |(_, id)| id.to_string())
}

/// Records every output of a finished job in `outputs.json` (atomically). Call after the last
/// output is written and before `status.json` says done.
pub fn record(dir: &JobDir, job_id: &str) -> std::io::Result<()> {
    let mut files = Map::new();
    for rel in outputs(&dir.path)? {
        let bytes = std::fs::read(dir.path.join(&rel))?;
        files.insert(
            rel,
            json!({"bytes": bytes.len(), "sha256": sha256_hex(&bytes)}),
        );
    }
    let doc = json!({"format": FORMAT, "job_id": job_id, "files": files});
    let mut text = serde_json::to_vec_pretty(&doc).expect("outputs serialize");
    text.push(b'\n');
    io::write_atomic(&dir.file(layout::OUTPUTS_FILE), &text, Kind::Other)
}

/// Checks a finished job's folder: `outputs.json` is readable and names the folder's id, every
/// recorded file has its size and sha256, the required outputs are recorded, and `scene.json`
/// hashes to the id. Returns the verified files (relative paths) or the first damage found.
pub fn verify(dir: &Path) -> Result<Vec<String>, Damage> {
    let of = layout::OUTPUTS_FILE;
    let bytes = std::fs::read(dir.join(of)).map_err(|e| {
        damage(
            of,
            if e.kind() == std::io::ErrorKind::NotFound {
                "missing (the job finished before integrity records, or the file was deleted)"
                    .to_string()
            } else {
                e.to_string()
            },
        )
    })?;
    let doc: Value =
        serde_json::from_slice(&bytes).map_err(|e| damage(of, format!("not valid JSON: {e}")))?;
    if doc["format"] != FORMAT {
        return Err(damage(of, format!("format is not `{FORMAT}`")));
    }
    let id = folder_id(dir);
    if doc["job_id"].as_str() != Some(id.as_str()) {
        return Err(damage(
            of,
            format!("records job id {} but the folder is {id}", doc["job_id"]),
        ));
    }
    let files = doc["files"]
        .as_object()
        .ok_or_else(|| damage(of, "no `files` object"))?;
    for req in REQUIRED {
        if !files.contains_key(*req) {
            return Err(damage(req, "not recorded in outputs.json"));
        }
    }
    let mut verified = Vec::new();
    for (rel, rec) in files {
        if rel.contains("..") || rel.starts_with('/') {
            return Err(damage(of, format!("bad path {rel}")));
        }
        let (Some(size), Some(sum)) = (rec["bytes"].as_u64(), rec["sha256"].as_str()) else {
            return Err(damage(of, format!("bad record for {rel}")));
        };
        let data = match std::fs::read(dir.join(rel)) {
            Ok(d) => d,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(damage(rel, "missing"))
            }
            Err(e) => return Err(damage(rel, e.to_string())),
        };
        if data.len() as u64 != size {
            return Err(damage(
                rel,
                format!("{} bytes, recorded {size}", data.len()),
            ));
        }
        if sha256_hex(&data) != sum {
            return Err(damage(rel, "sha256 differs from the one recorded"));
        }
        verified.push(rel.clone());
    }
    let scene_path = dir.join(layout::SCENE_FILE);
    let scene: Value = std::fs::read(&scene_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .ok_or_else(|| damage(layout::SCENE_FILE, "not valid JSON"))?;
    let scene_id = id_of_scene_json(scene);
    if scene_id != id {
        return Err(damage(
            layout::SCENE_FILE,
            format!("hashes to job id {scene_id}, not the folder's {id}"),
        ));
    }
    Ok(verified)
}

/// `sweep verify`: every finished job of `plan` (results in `dir`) checked by [`verify`];
/// returns how many are damaged and the text to print (each damaged job, then the counts).
pub fn verify_plan(plan: &Plan, dir: &SweepDir) -> (usize, String) {
    let mut out = String::new();
    let (mut ok, mut damaged, mut unfinished, mut files) = (0, 0, 0, 0);
    for job in &plan.jobs {
        let jd = dir.job(job);
        let status = JobStatus::read(&jd.file(layout::STATUS_FILE))
            .ok()
            .flatten();
        if status.is_none_or(|s| s.state != State::Done) {
            unfinished += 1;
            continue;
        }
        match verify(&jd.path) {
            Ok(v) => {
                ok += 1;
                files += v.len();
            }
            Err(d) => {
                damaged += 1;
                out.push_str(&format!("damaged {}: {d}\n", job.dir_name()));
            }
        }
    }
    out.push_str(&format!(
        "sweep {}: {} jobs: {ok} verified ({files} files), {damaged} damaged, {unfinished} not \
         finished\n",
        plan.sweep,
        plan.jobs.len()
    ));
    if damaged > 0 {
        out.push_str("`durian sweep run` runs the damaged jobs again\n");
    }
    (damaged, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_skip_state_logs_checkpoints_and_temps() {
        for name in [
            "status.json",
            "log",
            "lock",
            "outputs.json",
            "checkpoint-000001.ckpt",
            "checkpoint-000001.ckpt.corrupt",
            ".series.parquet.tmp-1-2",
        ] {
            assert!(!is_output(name), "{name}");
        }
        for name in ["series.parquet", "corr.parquet", "final.json", "scene.json"] {
            assert!(is_output(name), "{name}");
        }
    }

    #[test]
    fn a_folder_without_outputs_json_is_damaged() {
        let d = tempfile::tempdir().unwrap();
        let job = d.path().join("phi0.8-abcdef012345");
        std::fs::create_dir_all(&job).unwrap();
        let err = verify(&job).unwrap_err();
        assert_eq!(err.file, "outputs.json");
    }
}
