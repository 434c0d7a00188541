//! Per-job locks with `flock(2)`: held by an open file, released by the kernel when the holder
//! exits however it exits (`kill -9` included), so a stale lock cannot exist. The `lock` file
//! itself stays in the job folder and means nothing when nobody holds it.
//!
//! Two processes (or two threads, each opening the file) never hold one job's lock at once.
//! On NFS, Linux clients map `flock` onto byte-range locks the server arbitrates, so shared
//! file systems are covered too (with `local_lock=none`, the default).

use rustix::fs::{flock, FlockOperation};
use std::fs::{File, OpenOptions};
use std::io;
use std::path::Path;

/// An exclusive job lock; dropping it (or dying) releases it.
#[derive(Debug)]
pub struct JobLock {
    _file: File,
}

/// Takes the exclusive lock on `path` (created if missing) without waiting; `None` if another
/// process or thread holds it.
pub fn try_lock(path: &Path) -> io::Result<Option<JobLock>> {
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)?;
    match flock(&file, FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => Ok(Some(JobLock { _file: file })),
        Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// Whether someone holds the lock on `path` right now (a missing file means nobody does). Takes
/// and drops a shared lock, so it never blocks and never keeps a job from starting for long.
pub fn is_locked(path: &Path) -> io::Result<bool> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(e),
    };
    match flock(&file, FlockOperation::NonBlockingLockShared) {
        Ok(()) => Ok(false),
        Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(true),
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_holder_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lock");
        assert!(!is_locked(&p).unwrap());
        let held = try_lock(&p).unwrap().expect("free");
        assert!(
            try_lock(&p).unwrap().is_none(),
            "second open file must not get it"
        );
        assert!(is_locked(&p).unwrap());
        drop(held);
        assert!(!is_locked(&p).unwrap());
        assert!(try_lock(&p).unwrap().is_some());
    }
}
