//! `status.json`: one small file per job saying where it stands, rewritten atomically at start,
//! at each checkpoint and at the end. `collect` reads `state` and `strain`; `sweep status` reads
//! all of it, so the table of thousands of jobs needs no shared, growing document.

use crate::io::{self, Kind};
use std::path::Path;

/// Where a job stands: the contract's job states (`durian-contract`), shared with `collect`.
pub use durian_contract::JobState as State;

/// The content of `status.json`: the contract's record ([`durian_contract::JobStatus`]), which
/// `collect` reads by the same type; this crate reads and writes it ([`StatusFile`]).
pub use durian_contract::JobStatus;

/// Reading and writing `status.json` (the contract crate has no JSON; this one does).
pub trait StatusFile: Sized {
    /// Reads a status file; `Ok(None)` if there is none. A damaged file reads as `None` too
    /// (it is rewritten atomically, so that only happens by hand), which makes the job pending.
    fn read(path: &Path) -> std::io::Result<Option<Self>>;
    /// Writes the status file atomically, stamping host, pid and time.
    fn write(&mut self, path: &Path) -> std::io::Result<()>;
}

impl StatusFile for JobStatus {
    /// Reads a status file; `Ok(None)` if there is none. A damaged file reads as `None` too
    /// (it is rewritten atomically, so that only happens by hand), which makes the job pending.
    fn read(path: &Path) -> std::io::Result<Option<JobStatus>> {
        match std::fs::read(path) {
            Ok(bytes) => Ok(serde_json::from_slice(&bytes).ok()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Writes the status file atomically, stamping host, pid and time.
    fn write(&mut self, path: &Path) -> std::io::Result<()> {
        self.host = io::hostname();
        self.pid = std::process::id();
        self.updated = io::unix_now();
        let mut text = serde_json::to_vec_pretty(self).expect("status serializes");
        text.push(b'\n');
        io::write_atomic(path, &text, Kind::Other)
    }
}
