//! The one atomic write: temporary file beside the target, fsync, rename, fsync of the folder.
//!
//! Temporary files are named `.<name>.tmp-<pid>-<n>`, so whoever cleans a folder can tell a
//! live writer's from a dead one's by the pid ([`temp_pid`]).

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary path beside `path`, unique to this process and call.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// The pid in a temporary file name made by [`temp_path`] (or the older `.<name>.tmp-<pid>`).
pub fn temp_pid(file_name: &str) -> Option<u32> {
    let (_, tail) = file_name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    tail.split('-').next()?.parse().ok()
}

/// A temporary file unchanged this long is left over even if its pid is in use here: on a
/// cluster the pid may be another node's, and a live writer renames its file within
/// seconds.
pub const TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(600);

/// Who else may be writing the folder a cleaner looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Writers {
    /// Only holders of a lock the caller now holds (a job folder under its `flock`): every
    /// temporary file in it is a dead holder's.
    Excluded,
    /// Anyone, on any node of a shared file system (tables, a sweep's folders).
    Anyone,
}

/// The one rule for a leftover temporary file (`.<name>.tmp-<pid>-<n>`), returning its size
/// when it is one: with [`Writers::Excluded`] every temporary file is; with
/// [`Writers::Anyone`] only one whose pid is not alive here *and* that has not changed for
/// [`TEMP_AGE`], because a pid we cannot see may be a live writer on another node.
pub fn stale_temp(path: &Path, writers: Writers) -> io::Result<Option<u64>> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let Some(pid) = temp_pid(&name) else {
        return Ok(None);
    };
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() => m,
        Ok(_) => return Ok(None),
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e),
    };
    if writers == Writers::Anyone {
        let age = meta
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .unwrap_or_default();
        if pid_alive(pid) || age < TEMP_AGE {
            return Ok(None);
        }
    }
    Ok(Some(meta.len()))
}

/// Removes the leftover temporary files directly in `dir` by [`stale_temp`]'s rule; returns
/// how many. A missing folder removes nothing.
pub fn remove_stale_temps(dir: &Path, writers: Writers) -> io::Result<usize> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut removed = 0;
    for entry in entries {
        let path = entry?.path();
        if stale_temp(&path, writers)?.is_some() {
            match std::fs::remove_file(&path) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(removed)
}

/// Whether a process with this pid exists on this machine (`/proc`, so Linux; elsewhere
/// every writer counts as alive, so only [`Writers::Excluded`] removes anything).
fn pid_alive(pid: u32) -> bool {
    if pid == std::process::id() || !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Flushes a folder's entries (a rename) to disk.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// Makes `path` atomically from `fill`, which writes a temporary path (it may fail with its
/// own error type); then fsync, rename, fsync of the folder. On any failure the temporary
/// file is removed and `path` is untouched.
pub fn write_with<E: From<io::Error>>(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let tmp = temp_path(path);
    let result = fill(&tmp).and_then(|()| {
        File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)?;
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        sync_dir(dir)?;
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically ([`write_with`]).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |tmp| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(tmp)?;
        f.write_all(bytes)
    })
}
