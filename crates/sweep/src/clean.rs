//! `durian sweep clean`: what a results folder holds that its sweep no longer needs — job
//! folders not in the current plan (an edited sweep file, an older strain) and temporary files
//! left by killed writers — listed, and removed only when asked.
//!
//! Never touched: a folder a live process holds the lock of, a temporary file whose writer is
//! still alive, and anything outside `jobs/` but the sweep's own temporary files.

use crate::grid::Plan;
use crate::layout::{self, SweepDir};
use crate::lock;
use crate::status::{JobStatus, StatusFile};
use durian_contract::atomic::Writers;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One thing `clean` would remove.
#[derive(Clone, Debug, PartialEq)]
pub enum Leftover {
    /// A job folder that no job of the plan names.
    Folder {
        /// The folder.
        path: PathBuf,
        /// Its state word (`done`, `partial`, …; `none` without a status file).
        state: String,
        /// Bytes in it.
        bytes: u64,
    },
    /// A temporary file whose writer is gone.
    Temp {
        /// The file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
}

impl Leftover {
    /// The path removed.
    pub fn path(&self) -> &Path {
        match self {
            Leftover::Folder { path, .. } | Leftover::Temp { path, .. } => path,
        }
    }

    /// Its size in bytes.
    pub fn bytes(&self) -> u64 {
        match self {
            Leftover::Folder { bytes, .. } | Leftover::Temp { bytes, .. } => *bytes,
        }
    }
}

/// What `clean` found, and what it skipped because a live process holds it.
#[derive(Clone, Debug, Default)]
pub struct Survey {
    /// Removable, in path order.
    pub leftovers: Vec<Leftover>,
    /// Folders not in the plan that a live process holds (left alone).
    pub busy: Vec<PathBuf>,
}

/// Lists what the results folder `dir` of `plan` holds that the plan does not need.
pub fn survey(plan: &Plan, dir: &SweepDir) -> std::io::Result<Survey> {
    let wanted: BTreeSet<String> = plan.jobs.iter().map(|j| j.dir_name()).collect();
    let mut s = Survey::default();
    let jobs = dir.jobs();
    let mut entries: Vec<PathBuf> = match std::fs::read_dir(&jobs) {
        Ok(rd) => rd.map(|e| e.map(|e| e.path())).collect::<Result<_, _>>()?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(e),
    };
    entries.sort();
    for path in entries {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !path.is_dir() {
            if let Some(t) = dead_temp(&path)? {
                s.leftovers.push(t);
            }
            continue;
        }
        if wanted.contains(&name) {
            for f in sorted_files(&path)? {
                if let Some(t) = dead_temp(&f)? {
                    s.leftovers.push(t);
                }
            }
            continue;
        }
        if lock::is_locked(&path.join(layout::LOCK_FILE)).unwrap_or(false) {
            s.busy.push(path);
            continue;
        }
        let state = JobStatus::read(&path.join(layout::STATUS_FILE))
            .ok()
            .flatten()
            .map_or("none".to_string(), |st| st.state.as_str().to_string());
        s.leftovers.push(Leftover::Folder {
            bytes: size_of(&path)?,
            path,
            state,
        });
    }
    for f in sorted_files(&dir.root).unwrap_or_default() {
        if let Some(t) = dead_temp(&f)? {
            s.leftovers.push(t);
        }
    }
    Ok(s)
}

/// Removes what [`survey`] listed; returns the bytes freed.
pub fn remove(s: &Survey) -> std::io::Result<u64> {
    let mut freed = 0;
    for l in &s.leftovers {
        match l {
            Leftover::Folder { path, .. } => {
                // Checked again: a process may have taken the job since the survey.
                if lock::is_locked(&path.join(layout::LOCK_FILE)).unwrap_or(false) {
                    continue;
                }
                std::fs::remove_dir_all(path)?;
            }
            Leftover::Temp { path, .. } => std::fs::remove_file(path)?,
        }
        freed += l.bytes();
    }
    Ok(freed)
}

/// What `sweep clean` prints for the results folder `root`: each leftover with its size and
/// kind, each busy folder, then the total; `freed` is what [`remove`] freed, when it ran.
pub fn report(s: &Survey, root: &Path, freed: Option<u64>) -> String {
    let mut out = String::new();
    for l in &s.leftovers {
        let what = match l {
            Leftover::Folder { state, .. } => format!("job folder not in the plan ({state})"),
            Leftover::Temp { .. } => "temporary file of a dead writer".into(),
        };
        out.push_str(&format!(
            "{}  {}  {what}\n",
            l.path().display(),
            human_bytes(l.bytes())
        ));
    }
    for b in &s.busy {
        out.push_str(&format!(
            "{}  held by a live process: left alone\n",
            b.display()
        ));
    }
    let total: u64 = s.leftovers.iter().map(|l| l.bytes()).sum();
    out.push_str(&match freed {
        _ if s.leftovers.is_empty() => format!("{}: nothing to clean\n", root.display()),
        Some(freed) => format!(
            "removed {} item(s), {} freed\n",
            s.leftovers.len(),
            human_bytes(freed)
        ),
        None => format!(
            "{} item(s), {}; nothing removed: run again with --delete to remove them\n",
            s.leftovers.len(),
            human_bytes(total)
        ),
    });
    out
}

fn human_bytes(b: u64) -> String {
    indicatif::HumanBytes(b).to_string()
}

fn sorted_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    Ok(v)
}

/// A temporary file whose writer is gone, by the contract's cluster-safe rule
/// ([`durian_contract::atomic::stale_temp`]).
fn dead_temp(path: &Path) -> std::io::Result<Option<Leftover>> {
    Ok(
        durian_contract::atomic::stale_temp(path, Writers::Anyone)?.map(|bytes| Leftover::Temp {
            bytes,
            path: path.to_path_buf(),
        }),
    )
}

fn size_of(path: &Path) -> std::io::Result<u64> {
    let mut total = 0;
    for e in std::fs::read_dir(path)? {
        let e = e?;
        let m = e.metadata()?;
        total += if m.is_dir() {
            size_of(&e.path())?
        } else {
            m.len()
        };
    }
    Ok(total)
}
