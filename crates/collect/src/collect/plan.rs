//! The jobs of a plan as the caller found them ([`PlannedJob`], [`Verdict`]), and which of them
//! `collect` may average: a plan with a job that is not verified is refused unless `partial`.

use std::path::Path;

use durian_contract::files::STATUS_FILE;
use durian_contract::{JobState, JobStatus};

use crate::jobs::{self, JobInfo};
use crate::CollectError;

/// One job of the sweep's plan, as the caller found it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedJob {
    /// Folder name under `jobs/`, `<name>-<id>`.
    pub folder: String,
    /// What checking the folder found.
    pub verdict: Verdict,
}

/// What checking one planned job's folder found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Finished, and every output matches its recorded size and sha256.
    Verified,
    /// Not finished: its state (`pending`, `partial`, `running`, `failed: …`).
    Unfinished(String),
    /// No folder: never run.
    Missing,
    /// Says done but an output does not verify: `file: reason`.
    Damaged(String),
}

impl Verdict {
    /// What checking job folder `dir` finds: missing, unfinished (its state from `status.json`),
    /// or, for a done job, verified or damaged as `verify` (the sweep's check of its recorded
    /// outputs) says; this crate never judges the outputs itself.
    pub fn of(dir: &Path, verify: impl Fn(&Path) -> Result<(), String>) -> Verdict {
        if !dir.is_dir() {
            return Verdict::Missing;
        }
        // Unreadable or damaged status reads as none: the job is pending.
        let status = std::fs::read(dir.join(STATUS_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice::<JobStatus>(&b).ok());
        match status {
            None => Verdict::Unfinished("pending".into()),
            Some(s) if s.state == JobState::Done => match verify(dir) {
                Ok(()) => Verdict::Verified,
                Err(d) => Verdict::Damaged(d),
            },
            Some(s) => Verdict::Unfinished(format!(
                "{} at strain {}/{}{}",
                s.state.as_str(),
                s.strain,
                s.target_strain,
                s.error.map(|e| format!(": {e}")).unwrap_or_default()
            )),
        }
    }
}

/// What [`read_plan`] found: jobs to average, planned jobs left out (folder, reason), how many
/// of those are damaged, and folders not in the plan.
pub(super) type PlanRead = (Vec<JobInfo>, Vec<(String, String)>, usize, usize);

/// Reads the planned jobs that may be averaged; returns them with the planned jobs that may not
/// (folder and reason), how many of those are damaged, and how many folders are not in the plan.
/// Without `partial`, any planned job that is not verified refuses the whole collect.
pub(super) fn read_plan(
    results_dir: &Path,
    plan: &[PlannedJob],
    partial: bool,
) -> Result<PlanRead, CollectError> {
    let planned: std::collections::BTreeSet<&str> =
        plan.iter().map(|p| p.folder.as_str()).collect();
    let jobs_dir = results_dir.join(durian_contract::files::JOBS_DIR);
    let mut not_in_plan = 0;
    if let Ok(entries) = std::fs::read_dir(&jobs_dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() && !planned.contains(name.as_str()) {
                not_in_plan += 1;
            }
        }
    }
    let mut infos = Vec::new();
    let mut left = Vec::new();
    let mut damaged = 0;
    for p in plan {
        let dir = jobs_dir.join(&p.folder);
        match &p.verdict {
            Verdict::Verified => infos.push(jobs::read_job(&dir)?),
            Verdict::Unfinished(state)
                if partial && dir.join(durian_contract::files::SCENE_FILE).is_file() =>
            {
                infos.push(jobs::read_job(&dir)?);
                left.push((p.folder.clone(), format!("unfinished, {state}")));
            }
            Verdict::Unfinished(state) => {
                left.push((p.folder.clone(), format!("unfinished, {state}")))
            }
            Verdict::Missing => left.push((p.folder.clone(), "missing: never run".into())),
            Verdict::Damaged(why) => {
                damaged += 1;
                left.push((p.folder.clone(), format!("damaged, {why}")));
            }
        }
    }
    infos.sort_by(|a, b| a.job.cmp(&b.job));
    // Unfinished jobs averaged under `partial` stay listed: their rows say complete = false.
    if !partial && !left.is_empty() {
        return Err(CollectError::Incomplete {
            planned: plan.len(),
            jobs: left.iter().map(|(j, why)| format!("{j}: {why}")).collect(),
        });
    }
    Ok((infos, left, damaged, not_in_plan))
}
