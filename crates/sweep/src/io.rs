//! Atomic file writes (the contract's: temporary file, fsync, rename, fsync of the folder) with
//! the fault hooks the tests use to prove that a kill or a full disk mid-write loses nothing.
//!
//! Every file this crate leaves in a results folder is written here, so a reader sees either the
//! old content or the new one, never a torn file. Temporary files are named
//! `.<name>.tmp-<pid>-<n>`; [`remove_stale_temps`] clears those a killed process left behind.
//!
//! Fault hooks (tests only; read once from `DURIAN_SWEEP_FAULT`, comma-separated):
//! - `abort-in-checkpoint=K`: the process aborts (like `kill -9`) halfway through writing its
//!   K-th checkpoint (1-based), leaving a torn temporary file.
//! - `enospc-after=K`: every atomic write after the first K fails halfway with "No space left on
//!   device", as a full disk would.
//! - `abort-after-done=K`: the process aborts just after the K-th job's `status.json` says done
//!   (1-based), before its checkpoints are removed and its log line written.

use durian_contract::atomic::Writers;
use std::fs::OpenOptions;
use std::io::{self, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

/// What kind of file is being written, for the fault hooks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A checkpoint.
    Checkpoint,
    /// Anything else (status, scene, series, summary, manifest).
    Other,
}

#[derive(Default, Debug)]
struct Faults {
    abort_in_checkpoint: Option<u64>,
    enospc_after: Option<u64>,
    abort_after_done: Option<u64>,
}

fn faults() -> &'static Faults {
    static FAULTS: OnceLock<Faults> = OnceLock::new();
    FAULTS.get_or_init(|| {
        let mut f = Faults::default();
        if let Ok(spec) = std::env::var("DURIAN_SWEEP_FAULT") {
            for part in spec.split(',') {
                let (k, v) = part.split_once('=').unwrap_or((part, ""));
                let v = v.trim().parse().ok();
                match k.trim() {
                    "abort-in-checkpoint" => f.abort_in_checkpoint = v,
                    "enospc-after" => f.enospc_after = v,
                    "abort-after-done" => f.abort_after_done = v,
                    _ => {}
                }
            }
        }
        f
    })
}

static WRITES: AtomicU64 = AtomicU64::new(0);
static CHECKPOINTS: AtomicU64 = AtomicU64::new(0);
static DONE: AtomicU64 = AtomicU64::new(0);

/// Fault hook `abort-after-done`: called by the runner right after a job's status says done.
pub(crate) fn fault_after_done() {
    if let Some(k) = faults().abort_after_done {
        if DONE.fetch_add(1, Ordering::SeqCst) + 1 == k {
            std::process::abort();
        }
    }
}

/// The error a full disk gives (ENOSPC), for the `enospc-after` hook.
fn enospc() -> io::Error {
    io::Error::from_raw_os_error(28)
}

pub use durian_contract::atomic::{sync_dir, temp_path};

/// Writes `bytes` to `path` atomically (the contract's one atomic write,
/// `durian_contract::atomic`), with the fault hooks of this module inside the write.
pub fn write_atomic(path: &Path, bytes: &[u8], kind: Kind) -> io::Result<()> {
    durian_contract::atomic::write_with(path, |tmp| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(tmp)?;
        let write_no = WRITES.fetch_add(1, Ordering::SeqCst) + 1;
        let half = bytes.len() / 2;
        if faults().enospc_after.is_some_and(|k| write_no > k) {
            f.write_all(&bytes[..half])?;
            return Err(enospc());
        }
        if kind == Kind::Checkpoint {
            let ck = CHECKPOINTS.fetch_add(1, Ordering::SeqCst) + 1;
            if faults().abort_in_checkpoint == Some(ck) {
                f.write_all(&bytes[..half])?;
                f.sync_all()?;
                std::process::abort();
            }
        }
        f.write_all(bytes)
    })
}

/// Makes `path` atomically from a writer callback that fills a temporary path (for files other
/// code formats, such as the Parquet series); then fsync and rename.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), String>,
) -> io::Result<()> {
    durian_contract::atomic::write_with(path, |tmp| {
        let write_no = WRITES.fetch_add(1, Ordering::SeqCst) + 1;
        if faults().enospc_after.is_some_and(|k| write_no > k) {
            return Err(enospc());
        }
        fill(tmp).map_err(io::Error::other)
    })
}

/// Removes temporary files a killed process left in job folder `dir`; call only while holding
/// the job lock, which every writer of the folder holds ([`Writers::Excluded`]).
pub fn remove_stale_temps(dir: &Path) -> io::Result<usize> {
    durian_contract::atomic::remove_stale_temps(dir, Writers::Excluded)
}

/// Appends one line to a log file (not fsynced: the log is for people, state lives elsewhere).
pub fn append_line(path: &Path, line: &str) -> io::Result<()> {
    let mut f = OpenOptions::new().create(true).append(true).open(path)?;
    writeln!(f, "{line}")
}

/// Seconds since the Unix epoch, for timestamps in status files and logs.
pub fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// A UTC timestamp `YYYY-MM-DDTHH:MM:SSZ` for log lines.
pub fn timestamp() -> String {
    let secs = unix_now() as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil-from-days (Howard Hinnant's algorithm), to avoid a date crate for one log column.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// This machine's host name, for status files (which process holds a job).
pub fn hostname() -> String {
    rustix::system::uname()
        .nodename()
        .to_string_lossy()
        .into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"one", Kind::Other).unwrap();
        write_atomic(&p, b"two", Kind::Other).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        fs::write(temp_path(&p), b"torn").unwrap();
        assert_eq!(remove_stale_temps(dir.path()).unwrap(), 1);
    }

    #[test]
    fn timestamp_is_iso() {
        let t = timestamp();
        assert_eq!(t.len(), 20, "{t}");
        assert!(t.starts_with("20") && t.ends_with('Z'));
    }
}
