//! Checkpoint files: the solver's state in a checksummed frame, rotated, verified on load.
//!
//! A file is a four-line header then the JSON payload:
//!
//! ```text
//! durian-checkpoint 1
//! sha256 <64 hex digits of the payload>
//! length <payload bytes>
//!
//! {"job_id": …, "seq": …, "wall_seconds": …, "step": …, "strain": …, "sim": {…}}
//! ```
//!
//! The payload is `serde_json` with `float_roundtrip`, so every `f64` comes back bit-exact. The
//! newest [`KEEP`] checkpoints are kept; on load the newest that verifies wins, and each one that
//! does not (torn, truncated, flipped bit, wrong job) is renamed `*.corrupt` and reported, so the
//! job falls back to the previous good one or restarts cleanly and says so.

use crate::io::{self, Kind};
use crate::layout::{JobDir, CORRUPT_SUFFIX};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Checkpoints kept per job: the newest plus one fallback.
pub const KEEP: usize = 2;

const MAGIC: &str = "durian-checkpoint 1";

/// What a checkpoint holds besides the solver state: enough to resume bookkeeping exactly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Envelope<T> {
    /// The job this belongs to (checked on load).
    pub job_id: String,
    /// Sequence number (also in the file name).
    pub seq: u64,
    /// Wall seconds spent on the job up to this checkpoint, summed across resumes.
    pub wall_seconds: f64,
    /// How many runs of the job came before this one's writer, plus one.
    pub runs: u32,
    /// Step count at the checkpoint.
    pub step: u64,
    /// Strain at the checkpoint.
    pub strain: f64,
    /// Rows of each of the job's streams (`<stem>.rows`) this checkpoint covers; a resume cuts
    /// the streams to them. Empty in a checkpoint of an older durian, whose `sim` holds every
    /// row itself.
    #[serde(default)]
    pub streamed: Vec<(String, u64)>,
    /// The numerics version of the process that wrote it ([`durian_contract::NUMERICS_VERSION`];
    /// 1 in a checkpoint of an older durian, which had version 1).
    #[serde(default = "numerics_v1")]
    pub numerics: u32,
    /// The solver state (`durian_core::Checkpoint`).
    pub sim: T,
}

fn numerics_v1() -> u32 {
    1
}

/// Frames a payload: header with checksum and length, then the bytes.
pub fn encode<T: Serialize>(env: &Envelope<T>) -> Vec<u8> {
    let payload = serde_json::to_vec(env).expect("checkpoint serializes");
    let mut out = format!(
        "{MAGIC}\nsha256 {}\nlength {}\n\n",
        crate::digest::sha256_hex(&payload),
        payload.len()
    )
    .into_bytes();
    out.extend_from_slice(&payload);
    out
}

/// Why a checkpoint file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// The file is not in the checkpoint format (or its header is torn).
    #[error("bad header")]
    Header,
    /// Fewer bytes than the header says (a truncated write), or more (a damaged length line or
    /// bytes appended).
    #[error("length {found} bytes, header says {expected} ({})", length_cause(.found, .expected))]
    Length {
        /// Bytes in the header.
        expected: usize,
        /// Bytes found.
        found: usize,
    },
    /// The payload does not match its checksum.
    #[error("checksum mismatch (corrupted)")]
    Checksum,
    /// The payload verifies but does not decode.
    #[error("payload does not decode: {0}")]
    Decode(String),
    /// The checkpoint belongs to another job.
    #[error("belongs to job {0}")]
    WrongJob(String),
}

fn length_cause(found: &usize, expected: &usize) -> &'static str {
    if found < expected {
        "truncated"
    } else {
        "longer than its header says: a damaged length line or appended bytes"
    }
}

/// Verifies and decodes one checkpoint file's bytes.
pub fn decode<T: DeserializeOwned>(
    bytes: &[u8],
    job_id: &str,
) -> Result<Envelope<T>, CheckpointError> {
    let mut rest = bytes;
    let mut line = || -> Result<&str, CheckpointError> {
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or(CheckpointError::Header)?;
        let l = std::str::from_utf8(&rest[..end]).map_err(|_| CheckpointError::Header)?;
        rest = &rest[end + 1..];
        Ok(l)
    };
    if line()? != MAGIC {
        return Err(CheckpointError::Header);
    }
    let sum = line()?
        .strip_prefix("sha256 ")
        .ok_or(CheckpointError::Header)?
        .to_string();
    let expected: usize = line()?
        .strip_prefix("length ")
        .and_then(|l| l.parse().ok())
        .ok_or(CheckpointError::Header)?;
    if !line()?.is_empty() {
        return Err(CheckpointError::Header);
    }
    if rest.len() != expected {
        return Err(CheckpointError::Length {
            expected,
            found: rest.len(),
        });
    }
    if crate::digest::sha256_hex(rest) != sum {
        return Err(CheckpointError::Checksum);
    }
    let env: Envelope<T> =
        serde_json::from_slice(rest).map_err(|e| CheckpointError::Decode(e.to_string()))?;
    if env.job_id != job_id {
        return Err(CheckpointError::WrongJob(env.job_id));
    }
    Ok(env)
}

/// The checkpoint files of a job, newest first, as (seq, path); `.corrupt` ones excluded.
pub fn list(dir: &JobDir) -> std::io::Result<Vec<(u64, PathBuf)>> {
    let mut found = Vec::new();
    match std::fs::read_dir(&dir.path) {
        Ok(entries) => {
            for entry in entries {
                let entry = entry?;
                if let Some(seq) = entry.file_name().to_str().and_then(JobDir::checkpoint_seq) {
                    found.push((seq, entry.path()));
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    found.sort_by_key(|f| std::cmp::Reverse(f.0));
    Ok(found)
}

/// The result of looking for a checkpoint to resume from.
#[derive(Debug)]
pub struct Loaded<T> {
    /// The newest good checkpoint, if any.
    pub envelope: Option<Envelope<T>>,
    /// One line per checkpoint refused (already renamed `*.corrupt`), for the log.
    pub refused: Vec<String>,
    /// The highest sequence number seen, good or not: the next checkpoint gets a higher one.
    pub last_seq: u64,
}

/// Reads a checkpoint file of at most `max_bytes`: a non-regular file (a directory, a device or
/// a symlink to one, which could stream forever) or a larger one is refused, unread, with the
/// reason (`Ok(Err)`), like a corrupt file; `Err` only for an I/O error reading a regular file.
pub(crate) fn read_bounded(
    path: &Path,
    max_bytes: u64,
) -> std::io::Result<Result<Vec<u8>, String>> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Err("vanished while being read".into()))
        }
        Err(e) => return Ok(Err(format!("cannot be inspected ({e})"))),
    };
    if !meta.is_file() {
        return Ok(Err(if meta.is_dir() {
            "not a regular file (a directory)".into()
        } else {
            "not a regular file (a device, FIFO or socket)".into()
        }));
    }
    if meta.len() > max_bytes {
        return Ok(Err(format!(
            "{} bytes, more than the {max_bytes} a checkpoint of this job can have",
            meta.len()
        )));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?
        .take(max_bytes + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Ok(Err(format!(
            "grew past the {max_bytes} bytes a checkpoint of this job can have while being read"
        )));
    }
    Ok(Ok(bytes))
}

/// Loads the newest checkpoint that verifies, renaming each refused one `*.corrupt`. A file
/// larger than `max_bytes` (the most a checkpoint of this job can hold) is refused unread.
pub fn load<T: DeserializeOwned>(
    dir: &JobDir,
    job_id: &str,
    max_bytes: u64,
) -> std::io::Result<Loaded<T>> {
    let files = list(dir)?;
    let mut last_seq = files.first().map_or(0, |f| f.0);
    // Corrupt files renamed earlier still hold their numbers, so new ones never reuse them.
    if let Ok(entries) = std::fs::read_dir(&dir.path) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(seq) = name
                .strip_suffix(CORRUPT_SUFFIX)
                .and_then(JobDir::checkpoint_seq)
            {
                last_seq = last_seq.max(seq);
            }
        }
    }
    let mut refused = Vec::new();
    for (_, path) in files {
        // A non-file or oversized file under a checkpoint's name is this job's damage, refused
        // like a corrupt file; it must neither stop the whole sweep as an I/O error nor be read
        // into memory.
        let decoded = read_bounded(&path, max_bytes)?
            .and_then(|bytes| decode::<T>(&bytes, job_id).map_err(|e| e.to_string()));
        match decoded {
            Ok(envelope) => {
                return Ok(Loaded {
                    envelope: Some(envelope),
                    refused,
                    last_seq,
                })
            }
            Err(e) => {
                let name = path.file_name().unwrap_or_default().to_string_lossy();
                refused.push(format!("checkpoint {name} refused: {e}"));
                let mut bad = path.clone().into_os_string();
                bad.push(CORRUPT_SUFFIX);
                std::fs::rename(&path, &bad)?;
            }
        }
    }
    Ok(Loaded {
        envelope: None,
        refused,
        last_seq,
    })
}

/// Writes checkpoint `env.seq` atomically, then removes all but the newest [`KEEP`].
pub fn save<T: Serialize>(dir: &JobDir, env: &Envelope<T>) -> std::io::Result<PathBuf> {
    let path = dir.checkpoint(env.seq);
    io::write_atomic(&path, &encode(env), Kind::Checkpoint)?;
    for (seq, old) in list(dir)?.into_iter().skip(KEEP) {
        debug_assert!(seq < env.seq);
        std::fs::remove_file(old)?;
    }
    Ok(path)
}

/// Removes every checkpoint of a finished job (the results replace them); returns how many.
pub fn remove_all(dir: &JobDir) -> std::io::Result<usize> {
    let files = list(dir)?;
    for (_, path) in &files {
        std::fs::remove_file(path)?;
    }
    Ok(files.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    fn env(seq: u64) -> Envelope<Value> {
        Envelope {
            job_id: "abc".into(),
            seq,
            wall_seconds: 1.5,
            runs: 1,
            step: seq * 10,
            strain: 0.1 * seq as f64,
            streamed: Vec::new(),
            numerics: durian_contract::NUMERICS_VERSION,
            sim: json!({"x": [0.1, 1.0 / 3.0, 1e-300]}),
        }
    }

    #[test]
    fn round_trips_bit_exact() {
        let e = env(3);
        let back: Envelope<Value> = decode(&encode(&e), "abc").unwrap();
        assert_eq!(back.sim, e.sim);
        assert_eq!(
            back.sim["x"][1].as_f64().unwrap().to_bits(),
            (1.0f64 / 3.0).to_bits()
        );
        assert_eq!(
            decode::<Value>(&encode(&e), "other").unwrap_err(),
            CheckpointError::WrongJob("abc".into())
        );
    }

    #[test]
    fn every_truncation_and_bit_flip_is_caught() {
        let bytes = encode(&env(1));
        for cut in 0..bytes.len() {
            assert!(
                decode::<Value>(&bytes[..cut], "abc").is_err(),
                "cut at {cut}"
            );
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x04;
            assert!(decode::<Value>(&b, "abc").is_err(), "flip at {i}");
        }
    }

    #[test]
    fn a_damaged_length_line_is_not_called_truncated() {
        let bytes = String::from_utf8(encode(&env(1))).unwrap();
        let len = bytes.split_once("\n\n").unwrap().1.len();
        let short = bytes.replace(&format!("length {len}"), &format!("length {}", len - 3));
        let e = decode::<Value>(short.as_bytes(), "abc")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("damaged length line") && !e.contains("truncated"),
            "{e}"
        );
        let long = bytes.replace(&format!("length {len}"), &format!("length {}", len + 3));
        let e = decode::<Value>(long.as_bytes(), "abc")
            .unwrap_err()
            .to_string();
        assert!(e.ends_with("(truncated)"), "{e}");
    }

    #[test]
    fn falls_back_to_previous_good_and_keeps_two() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = JobDir {
            path: tmp.path().to_path_buf(),
        };
        for seq in 1..=4 {
            save(&dir, &env(seq)).unwrap();
        }
        assert_eq!(
            list(&dir).unwrap().iter().map(|f| f.0).collect::<Vec<_>>(),
            [4, 3]
        );
        let newest = dir.checkpoint(4);
        let bytes = std::fs::read(&newest).unwrap();
        std::fs::write(&newest, &bytes[..bytes.len() - 7]).unwrap();
        let loaded: Loaded<Value> = load(&dir, "abc", 1 << 20).unwrap();
        assert_eq!(loaded.envelope.unwrap().seq, 3);
        assert_eq!(loaded.refused.len(), 1);
        assert!(
            loaded.refused[0].contains("truncated"),
            "{:?}",
            loaded.refused
        );
        assert_eq!(loaded.last_seq, 4);
        // A directory where a checkpoint should be is refused like a corrupt file.
        std::fs::create_dir(dir.checkpoint(5)).unwrap();
        let loaded: Loaded<Value> = load(&dir, "abc", 1 << 20).unwrap();
        assert_eq!(loaded.envelope.unwrap().seq, 3);
        assert!(
            loaded.refused[0].contains("not a regular file"),
            "{:?}",
            loaded.refused
        );
        assert!(!dir.checkpoint(5).exists());
        assert_eq!(loaded.last_seq, 5);
        // A symlink to a device (it would stream forever) and a file larger than the bound are
        // refused unread, and the good one is still found.
        std::os::unix::fs::symlink("/dev/zero", dir.checkpoint(6)).unwrap();
        let big = std::fs::File::create(dir.checkpoint(7)).unwrap();
        big.set_len(100 << 30).unwrap();
        drop(big);
        let loaded: Loaded<Value> = load(&dir, "abc", 1 << 20).unwrap();
        assert_eq!(loaded.envelope.unwrap().seq, 3);
        assert!(
            loaded.refused[0].contains("more than the 1048576")
                && loaded.refused[1].contains("a device, FIFO or socket"),
            "{:?}",
            loaded.refused
        );
        assert_eq!(loaded.last_seq, 7);
        // Both bad: a clean restart, and numbering still moves on.
        std::fs::write(dir.checkpoint(3), b"garbage").unwrap();
        let loaded: Loaded<Value> = load(&dir, "abc", 1 << 20).unwrap();
        assert!(loaded.envelope.is_none());
        assert_eq!(loaded.last_seq, 7);
    }
}
