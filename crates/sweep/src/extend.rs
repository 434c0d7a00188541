//! Extending a finished sweep: a job whose scene differs from a finished job of the same sweep
//! only by a longer run starts from the state that job kept at its last checkpoint boundary
//! ([`layout::EXTEND_FILE`]) instead of from scratch, and ends bit-identical to a from-scratch
//! run (the physics argument is in `durian_core::sim::extend`).
//!
//! A user doubles `strain` in a sweep file for smaller error bars; the plan then holds new job
//! ids, each of which finds its shorter sibling here. The shorter jobs stay as they are.

use crate::checkpoint::{self, Envelope};
use crate::integrity::folder_id;
use crate::io::{self, Kind};
use crate::layout::{self, JobDir, SweepDir};
use crate::status::{JobStatus, State, StatusFile};
use crate::Job;
use durian_core::sim::extend::shorter_run_of;
use durian_core::{Checkpoint, Simulation};
use serde_json::Value;

/// Keeps a finished job's boundary state for later extensions (atomic write).
pub fn save(dir: &JobDir, env: &Envelope<Checkpoint>) -> std::io::Result<()> {
    io::write_atomic(
        &dir.file(layout::EXTEND_FILE),
        &checkpoint::encode(env),
        Kind::Checkpoint,
    )
}

/// A finished job a new job continues from.
pub struct Parent {
    /// The parent's folder name.
    pub folder: String,
    /// The simulation, at the parent's last boundary, now running the new job's scene.
    pub sim: Simulation,
    /// Rows of each streamed table the parent had written before that boundary (the rest are
    /// pending in `sim`): the new job's tables start with the parent's first rows.
    pub streamed: Vec<(String, u64)>,
}

/// Finds the longest finished job of `sweep` that `job` extends and rebuilds its state, or
/// `None` (then the job starts from scratch). `notes` collects one line per candidate that
/// looked right but could not be used (damaged state, refused by the core), for the job log.
pub fn find_parent(
    job: &Job,
    sweep: &SweepDir,
    notes: &mut Vec<String>,
) -> std::io::Result<Option<Parent>> {
    let mut candidates: Vec<(f64, String)> = Vec::new();
    let entries = match std::fs::read_dir(sweep.jobs()) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        let folder = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        if folder == job.dir_name() || !path.join(layout::EXTEND_FILE).is_file() {
            continue;
        }
        let done = JobStatus::read(&path.join(layout::STATUS_FILE))?
            .is_some_and(|s| s.state == State::Done);
        let scene: Option<Value> = std::fs::read(path.join(layout::SCENE_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        let Some(scene) = scene.filter(|_| done) else {
            continue;
        };
        if let Ok(end) = shorter_run_of(&scene, &job.scene) {
            candidates.push((end, folder));
        }
    }
    // Longest first; folder names break ties, so the choice does not depend on `read_dir`.
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
    for (_, folder) in candidates {
        let dir = JobDir {
            path: sweep.jobs().join(&folder),
        };
        // A parent is a shorter run of the same scene: its state fits this job's bound.
        let read = checkpoint::read_bounded(
            &dir.file(layout::EXTEND_FILE),
            crate::runner::checkpoint_limit(job),
        )?;
        let decoded = read.and_then(|bytes| {
            checkpoint::decode::<Checkpoint>(&bytes, &folder_id(&dir.path))
                .map_err(|e| e.to_string())
        });
        let env = match decoded {
            Ok(env) => env,
            Err(e) => {
                notes.push(format!(
                    "not extending {folder}: its {} is {e}",
                    layout::EXTEND_FILE
                ));
                continue;
            }
        };
        match Simulation::extend_from(&job.scene, env.sim) {
            Ok(sim) => {
                return Ok(Some(Parent {
                    folder,
                    sim,
                    streamed: env.streamed,
                }))
            }
            Err(e) => notes.push(format!("not extending {folder}: {e}")),
        }
    }
    Ok(None)
}
