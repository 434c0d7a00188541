//! Helpers shared by the `sweep_*` CLI tests: scratch folders, running the real `durian` binary,
//! reading job folders. Included with `#[path]`, never a test binary of its own.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub fn durian() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_durian"))
}

/// A scratch folder removed on drop (kept when the test panics, to look at).
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// A fresh folder named after the test.
    pub fn new(name: &str) -> Scratch {
        let p = std::env::temp_dir().join(format!("durian-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }

    /// Writes a sweep file `<stem>.toml` here and returns its path.
    pub fn sweep(&self, stem: &str, text: &str) -> PathBuf {
        let p = self.0.join(format!("{stem}.toml"));
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// `durian sweep <args…>` in `dir`, without progress bars.
pub fn sweep_cmd(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(durian());
    c.current_dir(dir).arg("sweep").args(args);
    c.env_remove("DURIAN_SWEEP_FAULT");
    c
}

/// Runs `durian sweep run <file> --results <results> <extra…>` to completion.
pub fn run(dir: &Path, file: &Path, results: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        file.to_str().unwrap(),
        "--results",
        results,
        "--progress",
        "never",
    ];
    args.extend_from_slice(extra);
    sweep_cmd(dir, &args).output().unwrap()
}

/// Starts a run in the background (output discarded unless piped by the caller).
pub fn spawn(dir: &Path, file: &Path, results: &str, extra: &[&str]) -> Child {
    let mut args = vec![
        "run",
        file.to_str().unwrap(),
        "--results",
        results,
        "--progress",
        "never",
    ];
    args.extend_from_slice(extra);
    sweep_cmd(dir, &args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Every job folder of a sweep, sorted.
pub fn job_dirs(results: &Path, sweep: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = match std::fs::read_dir(results.join(sweep).join("jobs")) {
        Ok(rd) => rd.map(|e| e.unwrap().path()).collect(),
        Err(_) => Vec::new(),
    };
    v.sort();
    v
}

/// A job's status.json as JSON (Null if absent).
pub fn status(job: &Path) -> serde_json::Value {
    std::fs::read(job.join("status.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// A job's state word, or "" without a status file.
pub fn state(job: &Path) -> String {
    status(job)["state"].as_str().unwrap_or("").to_string()
}

/// A job's log (empty if none).
pub fn log(job: &Path) -> String {
    std::fs::read_to_string(job.join("log")).unwrap_or_default()
}

/// Asserts that two results folders hold bit-identical series and final configurations.
pub fn assert_same_results(a: &Path, b: &Path, sweep: &str) {
    let (ja, jb) = (job_dirs(a, sweep), job_dirs(b, sweep));
    assert_eq!(ja.len(), jb.len(), "job count");
    assert!(!ja.is_empty());
    for (x, y) in ja.iter().zip(&jb) {
        assert_eq!(x.file_name(), y.file_name(), "job ids");
        assert_eq!(state(x), "done", "{}", x.display());
        assert_eq!(state(y), "done", "{}", y.display());
        for f in ["series.parquet", "final.json", "scene.json"] {
            let (p, q) = (
                std::fs::read(x.join(f)).unwrap(),
                std::fs::read(y.join(f)).unwrap(),
            );
            assert!(
                p == q,
                "{f} differs in {}",
                x.file_name().unwrap().to_string_lossy()
            );
        }
    }
}

/// Polls `cond` every 20 ms until it holds or `timeout` passes; returns whether it held.
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}

/// Sends a signal by name (`TERM`, `KILL`) to a child.
pub fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([format!("-{sig}"), child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig}");
}

/// A tiny deterministic PRNG (xorshift) for kill timings: seeded, so failures reproduce.
pub struct Rng(pub u64);

impl Rng {
    /// Next value in [lo, hi).
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + self.0 % (hi - lo)
    }
}
