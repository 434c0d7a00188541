//! `durian-contract`: the on-disk contract every other crate reads or writes, defined once.
//!
//! What lives here is what a file on disk promises a reader: the names of the files in a job
//! folder and a results folder ([`files`]), the words of a job's state ([`JobState`]), the
//! columns of a job's time series with their units ([`SERIES_COLUMNS`]) and the transient
//! `collect` drops when a scene says nothing ([`DEFAULT_TRANSIENT`]). `durian-core` writes the
//! series with these columns, `durian-sweep` lays out job folders with these names and states,
//! `durian-collect` reads them, and none of them re-declares any of it.
//!
//! The one atomic write every crate uses is here too ([`atomic`]): a reader of any file of the
//! contract sees the old content or the new one, never a torn file.
//!
//! So is the one seeded generator ([`rng`]): a scene's seed and a table's bootstrap seed are
//! promises about numbers, kept by one stream for every crate.
//!
//! This crate must stay a leaf: no dependency but `serde`, no physics.
#![warn(missing_docs)]

use serde::{Deserialize, Serialize};

pub mod energy;
/// The one seeded generator (SplitMix64): a seed in a scene or a table names the same numbers forever.
pub mod rng;

/// The one atomic write (temporary file, fsync, rename) and the rule for stale temporaries.
pub mod atomic;

/// The typed records of a job folder and a results folder: `status.json`, `manifest.json`,
/// and the fields of `scene.json` and `summary.json` that readers rely on.
pub mod records;
pub use records::{JobStatus, Manifest, ManifestJob, SceneRecord, SummaryRecord, MANIFEST_FORMAT};

/// The numerics a job ran under. Within one version every result is bit-identical for the same
/// scene and seed, whatever the machine's thread count and however often the job was resumed;
/// a new version may change the last bits of trajectories (and averages within their error
/// bars) once, and says so in its notes. Recorded in every job's `summary.json`, in every
/// checkpoint, and in every collected table's metadata.
/// 1: the numerics up to and including the streaming of samples (issue 29).
pub const NUMERICS_VERSION: u32 = 1;

/// A running job's growing tables as append-only row streams (`<stem>.rows`).
pub mod rows;

/// File and folder names of `results/<sweep>/` and of a job folder.
pub mod files;

/// Where a job stands: the `state` of its `status.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Not started (no status file yet).
    Pending,
    /// A process holds the job's lock and is advancing it (or held it and was killed: `sweep
    /// status` checks the lock and shows such jobs as partial).
    Running,
    /// Stopped at a checkpoint before the end; the next run resumes it.
    Partial,
    /// Finished: series, summary, final configuration and `outputs.json` are written.
    Done,
    /// Stopped by an error (divergence, panic, bad scene); `error` says why.
    Failed,
    /// Never written: how `sweep status` shows a job whose status says done but whose outputs
    /// do not verify; the next `sweep run` runs it again.
    Damaged,
}

impl JobState {
    /// Every state, in the order above.
    pub const ALL: &'static [JobState] = &[
        JobState::Pending,
        JobState::Running,
        JobState::Partial,
        JobState::Done,
        JobState::Failed,
        JobState::Damaged,
    ];

    /// The word used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Partial => "partial",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Damaged => "damaged",
        }
    }

    /// The state named by `word`, if any.
    pub fn parse(word: &str) -> Option<JobState> {
        JobState::ALL.iter().copied().find(|s| s.as_str() == word)
    }
}

/// Transient (strain units) `collect` drops when neither the scene nor the command line says
/// otherwise (thesis §2.3); the scene's `transient` defaults to it.
pub const DEFAULT_TRANSIENT: f64 = 1.5;

/// One column of a job's time series: name, unit, meaning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    /// Column name in `series.parquet`.
    pub name: &'static str,
    /// Unit in simulation units (length r_small, time b/k, stress k).
    pub unit: &'static str,
    /// What the column holds.
    pub doc: &'static str,
}

/// Columns of `series.parquet`, in file order (the order of `durian_core::Sample::values`).
pub const SERIES_COLUMNS: &[Column] = &[
    Column {
        name: "step",
        unit: "1",
        doc: "step index",
    },
    Column {
        name: "time",
        unit: "b/k",
        doc: "time",
    },
    Column {
        name: "strain",
        unit: "1",
        doc: "accumulated strain",
    },
    Column {
        name: "sxx_e",
        unit: "k",
        doc: "elastic stress xx (Born-Huang, Cauchy sign)",
    },
    Column {
        name: "sxy_e",
        unit: "k",
        doc: "elastic shear stress xy = -(1/V) sum r_x f_y; positive drives the flow",
    },
    Column {
        name: "syx_e",
        unit: "k",
        doc: "elastic stress yx",
    },
    Column {
        name: "syy_e",
        unit: "k",
        doc: "elastic stress yy",
    },
    Column {
        name: "sxx_v",
        unit: "k",
        doc: "viscous stress xx",
    },
    Column {
        name: "sxy_v",
        unit: "k",
        doc: "viscous shear stress xy",
    },
    Column {
        name: "syx_v",
        unit: "k",
        doc: "viscous stress yx (differs from xy: no torque balance)",
    },
    Column {
        name: "syy_v",
        unit: "k",
        doc: "viscous stress yy",
    },
    Column {
        name: "pressure_e",
        unit: "k",
        doc: "elastic pressure -(sxx_e+syy_e)/2",
    },
    Column {
        name: "pressure_v",
        unit: "k",
        doc: "viscous pressure -(sxx_v+syy_v)/2",
    },
    Column {
        name: "energy",
        unit: "k r_s^2",
        doc: "elastic energy per bubble, sum k delta^2/2 / N",
    },
    Column {
        name: "contacts",
        unit: "1",
        doc: "number of contacts",
    },
    Column {
        name: "z",
        unit: "1",
        doc: "contact number 2 Z / N",
    },
    Column {
        name: "z_nr",
        unit: "1",
        doc: "contact number without rattlers",
    },
    Column {
        name: "rattlers",
        unit: "1",
        doc: "number of rattlers (fewer than 3 contacts, removed iteratively)",
    },
    Column {
        name: "solver_iterations",
        unit: "1",
        doc: "CG iterations of this step's velocity solve (0: direct)",
    },
    Column {
        name: "solver_residual",
        unit: "1",
        doc: "relative force-balance residual of this step's solve",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_round_trip_through_their_words() {
        for s in JobState::ALL {
            assert_eq!(JobState::parse(s.as_str()), Some(*s));
        }
        assert_eq!(JobState::parse("finished"), None);
    }

    #[test]
    fn atomic_write_replaces_leaves_no_temp_and_names_its_pid() {
        let dir = std::env::temp_dir().join(format!("durian-contract-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.json");
        atomic::write(&p, b"one").unwrap();
        atomic::write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let failed: Result<(), std::io::Error> =
            atomic::write_with(&p, |_| Err(std::io::Error::other("disk full")));
        assert!(failed.is_err());
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"two",
            "a failed write keeps the old file"
        );
        let tmp = atomic::temp_path(&p);
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(atomic::temp_pid(name), Some(std::process::id()));
        assert_eq!(atomic::temp_pid(".t.parquet.tmp-42"), Some(42));
        assert_eq!(atomic::temp_pid("series.parquet"), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn series_columns_are_unique_and_documented() {
        let mut names: Vec<&str> = SERIES_COLUMNS.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), SERIES_COLUMNS.len());
        assert!(SERIES_COLUMNS
            .iter()
            .all(|c| !c.unit.is_empty() && !c.doc.is_empty()));
    }
}
