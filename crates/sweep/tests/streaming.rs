//! Issue 29 F5: a job's memory and checkpoints must not grow with its length. Every checkpoint
//! used to serialize all samples so far (≈ 470 B each), so a long run's checkpoints grew without
//! bound. Now the rows stream to `series.rows` before each checkpoint, which records how many
//! it covers; this test stops one job three times at growing strains through the real job
//! runner and checks that the checkpoint stays the same size while the stream grows, and that
//! the resumed job's series equals an uninterrupted run's, row for row and bit for bit.

use durian_core::{Column, Progress, ResolvedScene, Scene};
use durian_sweep::layout::JobDir;
use durian_sweep::{run_job, Job, JobContext, JobWriter, Observer, Outcome, RunOptions, StopFlag};
use std::path::Path;
use std::sync::Mutex;
use std::time::Duration;

/// Writes tables as the raw bits of their rows (this crate never knows Parquet).
struct BitsWriter;

impl JobWriter for BitsWriter {
    fn write_series(
        &self,
        path: &Path,
        _: &ResolvedScene,
        columns: &[Column],
        rows: &[Vec<f64>],
    ) -> Result<(), String> {
        let mut out = format!("{}\n", columns.len()).into_bytes();
        for v in rows.iter().flatten() {
            out.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        std::fs::write(path, out).map_err(|e| e.to_string())
    }

    fn read_rows(&self, _: &Path, _: &[Column]) -> Result<Vec<Vec<f64>>, String> {
        Err("not used".into())
    }
}

/// Raises the stop flag once the job passes `strain`.
struct StopAt {
    strain: f64,
    stop: StopFlag,
    seen: Mutex<f64>,
}

impl Observer for StopAt {
    fn job_progress(&self, _: &Job, p: &Progress, _: f64) {
        *self.seen.lock().unwrap() = p.strain;
        if p.strain >= self.strain {
            self.stop.raise();
        }
    }
}

fn run_until(job: &Job, dir: &JobDir, strain: f64) -> Outcome {
    let stop = StopFlag::new();
    let observer = StopAt {
        strain,
        stop: stop.clone(),
        seen: Mutex::new(0.0),
    };
    let opts = RunOptions {
        jobs: 1,
        // Only the stop flag checkpoints, so each stop leaves exactly one fresh checkpoint.
        checkpoint_wall: Duration::from_secs(1_000_000),
        checkpoint_strain: f64::INFINITY,
        retry_failed: true,
        wait_for_locked: false,
        thermo_every: Duration::ZERO,
    };
    let ctx = JobContext {
        opts: &opts,
        writer: &BitsWriter,
        observer: &observer,
        stop: &stop,
    };
    run_job(job, dir, None, &ctx, false).unwrap()
}

fn checkpoint_bytes(dir: &Path) -> u64 {
    let mut newest = (0u64, 0u64);
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(seq) = name
            .strip_prefix("checkpoint-")
            .and_then(|r| r.strip_suffix(".ckpt"))
        {
            let seq: u64 = seq.parse().unwrap();
            if seq >= newest.0 {
                newest = (seq, e.metadata().unwrap().len());
            }
        }
    }
    assert!(newest.1 > 0, "no checkpoint in {}", dir.display());
    newest.1
}

#[test]
fn checkpoints_stay_flat_as_the_series_streams_and_resume_bit_identically() {
    // 40 bubbles, a sample at every step (Δt = 0.1 at γ̇ = 1e-2 is 1e-3 strain, more than
    // `sample_strain`): ~2000 samples over 2 strain units, so a checkpoint holding them all
    // would grow by ~0.7 MB from the first stop to the last.
    let scene = Scene::from_toml_str(
        "phi = 0.9\nn = 40\nshear_rate = 1e-2\nstrain = 2\ntransient = 0.1\nsample_strain = 1e-4\n",
    )
    .unwrap()
    .resolve()
    .unwrap();
    let job = Job::single("flat", scene);
    let tmp = tempfile::tempdir().unwrap();
    let dir = JobDir {
        path: tmp.path().join("stopped"),
    };
    let ncols = durian_core::Sample::COLUMNS.len();
    // (checkpoint bytes, rows in the stream) at each stop.
    let mut sizes = Vec::new();
    for strain in [0.1, 0.6, 1.6] {
        match run_until(&job, &dir, strain) {
            Outcome::Interrupted { .. } => {}
            other => panic!("stopping at {strain}: {other:?}"),
        }
        let rows = durian_contract::rows::count(&dir.path.join("series.rows"), ncols).unwrap();
        sizes.push((checkpoint_bytes(&dir.path), rows));
    }
    println!("(checkpoint bytes, streamed rows) at strain 0.1, 0.6, 1.6: {sizes:?}");
    let (first, last) = (sizes[0], sizes[2]);
    assert!(
        last.1 >= 5 * first.1,
        "the stream did not grow with the run: {sizes:?}"
    );
    // The same state but for its numbers' digits: a quarter allows for that, not for the
    // ~0.7 MB the extra samples would add.
    assert!(
        last.0 < first.0 + first.0 / 4,
        "checkpoint grew from {} to {} bytes with the run: {sizes:?}",
        first.0,
        last.0
    );
    let done = run_until(&job, &dir, f64::INFINITY);
    assert!(matches!(done, Outcome::Done { .. }), "{done:?}");
    assert!(
        !dir.path.join("series.rows").exists(),
        "a done job keeps no stream"
    );

    let whole = JobDir {
        path: tmp.path().join("whole"),
    };
    assert!(matches!(
        run_until(&job, &whole, f64::INFINITY),
        Outcome::Done { .. }
    ));
    let (a, b) = (
        std::fs::read(dir.path.join("series.parquet")).unwrap(),
        std::fs::read(whole.path.join("series.parquet")).unwrap(),
    );
    // ~2000 samples of 8-byte values and a one-line header.
    assert!(a.len() > 1_500 * 8 * ncols, "{} bytes", a.len());
    assert!(
        a == b,
        "the stopped and resumed series differs from the uninterrupted one"
    );
}

#[test]
fn a_checkpoint_of_another_numerics_version_resumes_with_a_note_and_is_recorded() {
    // Issue 31's rule: a checkpoint written under an earlier numerics version resumes under
    // this one with a warning, and the summary records both versions.
    let scene = Scene::from_toml_str("phi = 0.9\nn = 40\nshear_rate = 1e-2\nstrain = 0.5\n")
        .unwrap()
        .resolve()
        .unwrap();
    let job = Job::single("version", scene);
    let tmp = tempfile::tempdir().unwrap();
    let dir = JobDir {
        path: tmp.path().join("v"),
    };
    assert!(matches!(
        run_until(&job, &dir, 0.1),
        Outcome::Interrupted { .. }
    ));
    let loaded =
        durian_sweep::checkpoint::load::<durian_core::Checkpoint>(&dir, &job.id, 1 << 30).unwrap();
    let mut env = loaded.envelope.expect("a checkpoint");
    assert_eq!(env.numerics, durian_contract::NUMERICS_VERSION);
    let older = durian_contract::NUMERICS_VERSION + 100;
    env.numerics = older;
    env.seq += 1;
    durian_sweep::checkpoint::save(&dir, &env).unwrap();
    assert!(matches!(
        run_until(&job, &dir, f64::INFINITY),
        Outcome::Done { .. }
    ));
    let log = std::fs::read_to_string(dir.path.join("log")).unwrap();
    assert!(
        log.contains(&format!("written under numerics version {older}")),
        "{log}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["numerics_version"],
        durian_contract::NUMERICS_VERSION
    );
    assert_eq!(summary["numerics_version_resumed_from"], older);
}
