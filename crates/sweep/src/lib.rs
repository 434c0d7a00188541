//! `durian-sweep`: φ × γ̇ grids as resumable, content-addressed jobs on a rayon pool or SLURM.
//!
//! Layers, in the order a sweep flows through them:
//! - [`spec`]: the sweep file (TOML: `[base]`, `[axes]`, `[[grid]]`, `[run]`), with exact
//!   decimal ranges ([`decimal`]);
//! - [`grid`]: expansion into a [`Plan`] of [`Job`]s, each a resolved scene with a content id
//!   (sha256 of its canonical scene) and a readable name, plus `--shard i/n` selection;
//! - [`runner`]: one thread per job on a rayon pool; `flock` per job ([`lock`]), checksummed
//!   rotating checkpoints ([`checkpoint`]), atomic writes ([`io`]), per-job `status.json`
//!   ([`status`]) under the folder layout of [`layout`] (documented in `LAYOUT.md`);
//! - [`integrity`]: `outputs.json`, the size and sha256 of every output of a finished job, and
//!   its verification (`sweep status`, `sweep verify`, `collect`);
//! - [`extend`]: a longer job of an edited sweep starts from its finished shorter sibling;
//! - [`progress`]: what the progress display of a run shows (counts, ETA, bars, log lines),
//!   worked out from the runner's events, and its indicatif bars ([`progress::bars`]);
//! - [`report`]: the `sweep status` table and ETA from the per-job status files, and the
//!   `sweep plan` listing;
//! - [`clean`]: job folders no longer in the plan and temporary files of dead writers;
//! - [`slurm`]: sbatch job-array scripts whose tasks run shards of the same sweep;
//! - [`single`]: one job outside a sweep (`durian run`) in a job folder of its own;
//! - [`results`]: what `collect` needs of a results folder (its plan's folders, provenance);
//! - [`digest`]: sha256 as hex, under every id, hash and checksum above.
//!
//! A job's tables are written in the collect crate's format through [`ParquetWriter`] (the
//! runner takes any [`JobWriter`], so tests can check the rows themselves). It never prints: it
//! returns the text for the binary to print, and the runner reports to an [`Observer`]; only
//! [`progress::bars`] draws on the terminal. Errors are [`SweepError`], never `anyhow`.
//!
//! ```no_run
//! use durian_sweep::{expand, layout::SweepDir, run_jobs, RunOptions, Silent, StopFlag, SweepSpec};
//! use durian_sweep::ParquetWriter;
//! let spec = SweepSpec::from_path("sweeps/quick.toml".as_ref())?;
//! let plan = expand(&spec)?;
//! let dir = SweepDir::new("results".as_ref(), &plan.sweep);
//! let jobs = plan.select(None, &[])?;
//! let report = run_jobs(&jobs, &dir, &RunOptions::default(), &ParquetWriter::new("0.1.0", "unknown"), &Silent, &StopFlag::new())?;
//! assert!(report.all_done());
//! # Ok::<(), durian_sweep::SweepError>(())
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
pub mod clean;
pub mod decimal;
pub mod digest;
mod error;
pub mod extend;
pub mod grid;
pub mod integrity;
pub mod io;
pub mod layout;
pub mod lock;
mod overrides;
pub mod progress;
pub mod report;
pub mod results;
pub mod runner;
pub mod single;
pub mod slurm;
pub mod spec;
pub mod status;

pub use durian_contract::{Manifest, NUMERICS_VERSION};
pub use error::SweepError;
pub use grid::{expand, job_id, Job, Plan, Shard};
pub use runner::{
    check_identity, run_job, run_jobs, write_manifest, JobContext, JobWriter, Observer, Outcome,
    ParquetWriter, RunEnd, RunFlags, RunOptions, RunReport, Silent,
};
pub use spec::SweepSpec;
pub use status::{JobStatus, State, StatusFile};

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Largest number of jobs a sweep may expand to; beyond it the file is refused before anything
/// is expanded or written.
pub const MAX_JOBS: usize = 100_000;

/// This machine's cores: the default number of jobs run at once.
pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Exit status of `sweep run` when it stopped on a signal after checkpointing (EX_TEMPFAIL): run
/// the same command again to resume. The SLURM script requeues on it only when the signal was
/// its time-limit signal (SIGUSR1), never after `scancel`'s SIGTERM ([`crate::slurm`]).
pub const EXIT_INTERRUPTED: u8 = 75;

/// A flag raised by SIGTERM, SIGINT or SIGUSR1 (or by a caller) asking every job to checkpoint
/// and stop; it remembers whether SIGUSR1 (the SLURM time-limit signal) was among them.
#[derive(Clone, Debug, Default)]
pub struct StopFlag(Arc<AtomicBool>, Arc<AtomicBool>);

impl StopFlag {
    /// A lowered flag.
    pub fn new() -> StopFlag {
        StopFlag::default()
    }

    /// Raises the flag.
    pub fn raise(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the flag is raised.
    pub fn is_raised(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Whether SIGUSR1 raised the flag (the time-limit signal of the SLURM script).
    pub fn time_limit_signalled(&self) -> bool {
        self.1.load(Ordering::SeqCst)
    }

    /// Raises this flag on SIGTERM, SIGINT and SIGUSR1 (without a handler SIGUSR1 would kill the
    /// process before it checkpoints). A second SIGINT while raised exits at once with status
    /// 130 (the user pressed Ctrl-C twice; checkpoints on disk stay valid). SIGTERM never does:
    /// SLURM signals every process of a job and the batch script forwards the signal too, so
    /// duplicates are normal and must not skip the checkpoint. Every one of them, once the jobs
    /// are checkpointed, ends the run with [`EXIT_INTERRUPTED`].
    pub fn on_signals(&self) -> std::io::Result<()> {
        use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
        // Registered first, so it sees the flag as it was before this signal raised it.
        signal_hook::flag::register_conditional_shutdown(SIGINT, 130, Arc::clone(&self.0))?;
        signal_hook::flag::register(SIGUSR1, Arc::clone(&self.1))?;
        for sig in [SIGINT, SIGTERM, SIGUSR1] {
            signal_hook::flag::register(sig, Arc::clone(&self.0))?;
        }
        Ok(())
    }
}
