//! `durian run SCENE.toml`: one job, start to end, into a folder of plain files.
//!
//! The folder holds `scene.json` (the resolved scene), `series.parquet` (one row per sample,
//! units in the schema metadata), `final.json` (the final configuration, loadable as
//! `init = { file = "…/final.json" }`) and `summary.json` (steps, wall time, steps/s, solver
//! statistics, per-stage timings). A scene that does not validate writes nothing.
//!
//! Like a sweep job, a run survives being stopped: every `--checkpoint-wall` seconds it writes a
//! checkpoint (`checkpoint-NNNNNN.ckpt`, the sweep crate's checksummed format, newest two kept)
//! at a solver boundary; SIGTERM, SIGINT or SIGUSR1 make it checkpoint and exit 75; running
//! the same command again resumes from the newest good checkpoint, and the result is
//! bit-identical to an uninterrupted run. A finished run removes its checkpoints. A `lock`
//! file (`flock`) keeps two runs out of one folder.

use anyhow::Context;
use durian_core::{write_atomic, Checkpoint, Sample, Scene, SimError, Simulation};
use durian_sweep::checkpoint::{self, Envelope};
use durian_sweep::layout::{self, JobDir};
use durian_sweep::spec::RunSettings;
use durian_sweep::{lock, StopFlag, EXIT_INTERRUPTED};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Arguments of `durian run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML), e.g. scenes/phi087.toml.
    pub scene: PathBuf,
    /// Output folder (default results/run/<scene file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scene key, e.g. --set shear_rate=1e-4 (repeatable; values in TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print no progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds of wall time between checkpoints in the output folder ([0, 1e9]; 0: every 256
    /// steps).
    #[arg(long, default_value_t = 60.0)]
    pub checkpoint_wall: f64,
    /// Ignore (and remove) checkpoints left in the output folder and start from the beginning.
    #[arg(long)]
    pub restart: bool,
}

/// Error for input the user must fix: main maps it to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Reads a scene file and applies `--set` overrides; every failure names the key.
pub fn load_scene(path: &Path, sets: &[String]) -> Result<Scene, InputError> {
    let text = durian_core::input::read_input_file(path, "scene file")
        .map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        InputError(format!(
            "{}: invalid TOML at {}",
            path.display(),
            durian_core::input::toml_error(&text, &e)
        ))
    })?;
    if table.is_empty() {
        return Err(InputError(format!(
            "{}: the scene file sets no key (only comments); write at least one, \
             e.g. phi = 0.85 (`durian scene --explain` lists them)",
            path.display()
        )));
    }
    if ["base", "axes", "grid"]
        .iter()
        .any(|k| table.contains_key(*k))
    {
        return Err(InputError(format!(
            "{}: this is a sweep file ([base], [axes] or [[grid]]), not a scene: run it with \
             `durian sweep run {}`",
            path.display(),
            path.display()
        )));
    }
    if let Some(toml::Value::Table(inner)) = table.get("scene") {
        if table.len() == 1 {
            table = inner.clone();
        }
    }
    for s in sets {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| InputError(format!("--set {s}: expected KEY=VALUE")))?;
        let parsed: toml::Table = format!("v = {value}")
            .parse()
            .or_else(|_| format!("v = \"{value}\"").parse())
            .map_err(|e: toml::de::Error| InputError(format!("--set {key}: {}", e.message())))?;
        // Keys that both set the size: overriding one replaces the others.
        for other in durian_core::scene::size_partners(key.trim()) {
            table.remove(*other);
        }
        table.insert(key.trim().to_string(), parsed["v"].clone());
    }
    // An error about a key given with --set blames --set, not the file.
    let blame = |e: String| {
        let from_set = sets.iter().filter_map(|s| s.split_once('=')).any(|(k, _)| {
            let k = k.trim();
            e.contains(&format!("`{k}`")) || e.starts_with(&format!("{k}:"))
        });
        if from_set {
            InputError(format!("--set: {e}"))
        } else {
            InputError(format!("{}: {e}", path.display()))
        }
    };
    let value = durian_core::scene::table_to_json(&table).map_err(|e| blame(e.to_string()))?;
    Scene::from_json_value(value).map_err(|e| blame(e.to_string()))
}

/// `<root>/<scene file stem>`: where a command writes when no `--out` is given.
pub fn default_out(scene: &Path, root: &str) -> PathBuf {
    let stem = scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    PathBuf::from(root).join(stem)
}

/// Refuses a folder holding another scene's results (its `scene.json` differs): overwriting
/// it would lose them silently.
fn refuse_other_scene(out: &Path, scene: &durian_core::ResolvedScene) -> anyhow::Result<()> {
    let Ok(bytes) = std::fs::read(out.join("scene.json")) else {
        return Ok(());
    };
    let Ok(old) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
        return Ok(());
    };
    if !old.is_object() {
        return Ok(());
    }
    let new = scene.to_flat_json();
    // The core's comparison: a key an older durian did not write counts as unset, not as a
    // different scene.
    let show = |v: &serde_json::Value, k: &str| match v.get(k) {
        None | Some(serde_json::Value::Null) => "(unset)".to_string(),
        Some(x) => x.to_string(),
    };
    let mut diffs: Vec<String> = durian_core::sim::extend::differing_keys(&old, &new)
        .iter()
        .map(|k| format!("`{k}` {} → {}", show(&old, k), show(&new, k)))
        .collect();
    if diffs.is_empty() {
        return Ok(());
    }
    // Keys a user sets first; derived ones (box lengths, counts) only follow from them.
    let derived = |d: &String| {
        ["`lx`", "`ly`", "`n`", "`n_small`", "`n_large`"]
            .iter()
            .any(|k| d.starts_with(k))
    };
    diffs.sort_by_key(|d| derived(d));
    diffs.truncate(3);
    Err(InputError(format!(
        "{} holds the results of another scene ({}); give another --out, or --restart to \
         replace them",
        out.display(),
        diffs.join(", ")
    ))
    .into())
}

/// Runs `durian run`.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let scene = load_scene(&args.scene, &args.set)?;
    let resolved = scene
        .resolve()
        .map_err(|e| InputError(format!("{}: {e}", args.scene.display())))?;
    RunSettings::check_checkpoint_wall("--checkpoint-wall", args.checkpoint_wall)
        .map_err(InputError)?;
    let checkpoint_wall = Duration::from_secs_f64(args.checkpoint_wall);
    let out = args.out.clone().unwrap_or_else(|| {
        let mut p = default_out(&args.scene, "results/run");
        // Overrides name the folder, so a run with other --set values never replaces this one.
        let mut name = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        for s in &args.set {
            let (k, v) = s.split_once('=').unwrap_or((s, ""));
            name.push_str(&format!("+{}={}", k.trim(), v.trim().trim_matches('"')));
        }
        p.set_file_name(name);
        p
    });
    let fresh = Simulation::new(&resolved).map_err(|e| match e {
        SimError::Scene(_) | SimError::Config(_) => anyhow::Error::new(InputError(e.to_string())),
        e => anyhow::Error::new(e),
    })?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let lock_path = out.join(layout::LOCK_FILE);
    let _lock = lock::try_lock(&lock_path)
        .with_context(|| format!("locking {}", lock_path.display()))?
        .ok_or_else(|| {
            InputError(format!(
                "{} is in use by another durian run; wait for it, or give another --out",
                out.display()
            ))
        })?;
    let dir = JobDir { path: out.clone() };
    let id = durian_sweep::job_id(&resolved);
    if !args.restart {
        refuse_other_scene(&out, &resolved)?;
    }
    if args.restart {
        checkpoint::remove_all(&dir).with_context(|| format!("cleaning {}", out.display()))?;
    }
    durian_sweep::io::remove_stale_temps(&out)
        .with_context(|| format!("cleaning {}", out.display()))?;
    let loaded = checkpoint::load::<Checkpoint>(&dir, &id)
        .with_context(|| format!("reading the checkpoints in {}", out.display()))?;
    for line in &loaded.refused {
        say!("note: {line} (renamed *.corrupt)");
    }
    let mut seq = loaded.last_seq;
    let mut runs = 1;
    let mut sim = match loaded.envelope {
        Some(env) => {
            runs = env.runs + 1;
            match Simulation::from_checkpoint(&resolved, env.sim) {
                Ok(sim) => {
                    say!(
                        "durian run: resuming from checkpoint {} at step {} strain {}",
                        env.seq,
                        env.step,
                        env.strain
                    );
                    sim
                }
                Err(e) => {
                    say!(
                        "note: checkpoint {} not usable ({e}); starting over",
                        env.seq
                    );
                    fresh
                }
            }
        }
        None => fresh,
    };
    write_atomic(
        &out.join("scene.json"),
        serde_json::to_string_pretty(&resolved.to_flat_json())?.as_bytes(),
    )
    .with_context(|| format!("writing {}/scene.json", out.display()))?;
    let stop = StopFlag::new();
    stop.on_signals()
        .context("installing the SIGTERM/SIGINT handler")?;
    say!("durian run: {resolved}");
    let bar = crate::progress::bar(
        args.quiet,
        1000,
        "{bar:40} {percent:>3}% strain {msg} eta {eta}",
    );
    let start = Instant::now();
    let steps_at_start = sim.progress().step;
    let mut last = Instant::now();
    let mut last_ckpt = Instant::now();
    let mut save = |sim: &mut Simulation| -> anyhow::Result<Result<(), SimError>> {
        if let Err(e) = sim.advance_to_boundary() {
            return Ok(Err(e));
        }
        write_snapshots(&out, sim)?;
        seq += 1;
        let p = sim.progress();
        let env = Envelope {
            job_id: id.clone(),
            seq,
            wall_seconds: sim.summary().wall_seconds,
            runs,
            step: p.step,
            strain: p.strain,
            sim: sim.checkpoint(),
        };
        checkpoint::save(&dir, &env)
            .with_context(|| format!("writing checkpoint {seq} in {}", out.display()))?;
        Ok(Ok(()))
    };
    let result = loop {
        let r = sim.advance(256);
        write_snapshots(&out, &mut sim)?;
        if let Err(e) = r {
            break Err(e);
        }
        if sim.is_finished() {
            break Ok(());
        }
        if stop.is_raised() {
            if let Err(e) = save(&mut sim)? {
                break Err(e);
            }
            if sim.is_finished() {
                break Ok(());
            }
            bar.finish_and_clear();
            say!(
                "stopped by a signal at strain {:.4} (step {}), checkpointed in {}; \
                 run the same command again to resume",
                sim.progress().strain,
                sim.progress().step,
                out.display()
            );
            return Ok(ExitCode::from(EXIT_INTERRUPTED));
        }
        if last_ckpt.elapsed() >= checkpoint_wall {
            if let Err(e) = save(&mut sim)? {
                break Err(e);
            }
            last_ckpt = Instant::now();
        }
        if last.elapsed() > Duration::from_millis(200) {
            let p = sim.progress();
            bar.set_position((p.fraction * 1000.0) as u64);
            bar.set_message(format!(
                "{:.3}  {:.0} steps/s",
                p.strain,
                (p.step - steps_at_start) as f64 / start.elapsed().as_secs_f64()
            ));
            last = Instant::now();
        }
    };
    bar.finish_and_clear();
    write_outputs(&out, &sim)?;
    let summary = sim.summary();
    match result {
        Ok(()) => {
            checkpoint::remove_all(&dir)
                .with_context(|| format!("removing the checkpoints in {}", out.display()))?;
            say!(
                "done: {} steps, {} samples, {:.1} s ({:.0} steps/s, {:.1} us/step) -> {}",
                summary.steps,
                summary.samples,
                summary.wall_seconds,
                summary.steps_per_second,
                summary.us_per_step,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            write_atomic(&out.join("error.txt"), format!("{e}\n").as_bytes())?;
            say!(
                "error: {e}\nthe samples before it are in {}/series.parquet",
                out.display()
            );
            Ok(ExitCode::from(1))
        }
    }
}

/// Writes series, final configuration and summary of `sim` into `out`.
pub fn write_outputs(out: &Path, sim: &Simulation) -> anyhow::Result<()> {
    let specs = column_specs(Sample::COLUMNS);
    let rows: Vec<Vec<f64>> = sim.samples().iter().map(|s| s.values()).collect();
    let meta = series_metadata(sim.scene());
    durian_collect::write_f64_table(&out.join("series.parquet"), &specs, &rows, &meta)
        .with_context(|| format!("writing {}/series.parquet", out.display()))?;
    for (stem, columns, rows) in sim.extra_tables() {
        let specs = column_specs(columns);
        let path = out.join(format!("{stem}.parquet"));
        durian_collect::write_f64_table(&path, &specs, &rows, &meta)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    sim.configuration()
        .save(&out.join("final.json"))
        .with_context(|| format!("writing {}/final.json", out.display()))?;
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&sim.summary())?.as_bytes(),
    )?;
    Ok(())
}

/// Writes the snapshots taken since the last call as `snapshots/snap_NNNNN.json`.
pub fn write_snapshots(out: &Path, sim: &mut Simulation) -> anyhow::Result<()> {
    let snaps = sim.drain_snapshots();
    if snaps.is_empty() {
        return Ok(());
    }
    let dir = out.join("snapshots");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for (k, conf) in snaps {
        let path = dir.join(format!("snap_{k:05}.json"));
        conf.save(&path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The file metadata of every series and extra table a job writes (`durian run` and each sweep
/// job alike): the resolved scene, the units and the stress sign convention.
pub fn series_metadata(scene: &durian_core::ResolvedScene) -> Vec<(String, String)> {
    vec![
        ("durian.scene".to_string(), scene.canonical_json()),
        ("durian.units".to_string(), "length: small radius; time: b/k; stress: k (2D)".to_string()),
        ("durian.sign".to_string(), "sigma_ab = -(1/V) sum_contacts r_a f_b (Cauchy, tension positive); r = r_j - r_i, f on j".to_string()),
    ]
}

/// The collect crate's column specs for the core's column descriptions.
pub fn column_specs(columns: &[durian_core::Column]) -> Vec<durian_collect::ColumnSpec> {
    columns
        .iter()
        .map(|c| durian_collect::ColumnSpec::new(c.name, c.unit, c.doc))
        .collect()
}
