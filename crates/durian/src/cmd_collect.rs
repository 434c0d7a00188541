//! `durian collect`: the command-line face of `durian-collect`.
//!
//! Only turns arguments into [`durian_collect::CollectOptions`], runs the pipeline and prints
//! its summary; every number is computed in the library.
//!
//! The plan comes from here, since only this crate sees both the sweep and the tables: a sweep
//! file is expanded to its current plan, a results folder gives the plan its `manifest.json`
//! recorded (or, without one, every job folder). Each planned job is checked with
//! [`durian_sweep::integrity::verify`] before `collect` may read it.

use std::path::{Path, PathBuf};

use anyhow::Context;
use durian_collect::{collect, jobs, summary, CollectOptions, PlannedJob, Verdict};
use durian_sweep::layout::{self, SweepDir};

use durian_sweep::{JobStatus, Manifest, State, StatusFile};

/// `durian collect SWEEP|RESULTS_DIR`: time averages with error bars, Parquet tables, collapse.
#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    /// A sweep file `sweeps/X.toml` (results in `<results>/X/`) or a results folder with `jobs/`.
    pub input: PathBuf,
    /// Root of the results folders when INPUT is a sweep file (default: `results/` beside the
    /// `sweeps/` folder holding it, else `results/` here).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Strain dropped before averaging, for every job (default: each scene's `transient`, 1.5).
    #[arg(long)]
    pub transient: Option<f64>,
    /// Jamming packing fraction of the collapse (default 0.8423, thesis §3.3.2).
    #[arg(long)]
    pub phi_j: Option<f64>,
    /// Stress exponent Δ of the collapse σ/|Δφ|^Δ (default 1.2).
    #[arg(long)]
    pub delta: Option<f64>,
    /// Shear-thinning exponent q of the collapse γ̇/|Δφ|^(Δ/q) (default 0.5).
    #[arg(long)]
    pub q: Option<f64>,
    /// Fit φ_J, Δ and q to collapse the data best instead of using the values above.
    #[arg(long)]
    pub fit: bool,
    /// Resamples of the fit's statistical error (seeds drawn per flow curve, each redrawn from
    /// its own error bar); the systematic error comes from refitting over rate windows.
    #[arg(long, default_value_t = 100)]
    pub bootstrap: usize,
    /// Seed of the bootstrap resampling.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_BOOTSTRAP_SEED)]
    pub seed: u64,
    /// Flow-point column collapsed (its absolute value), e.g. sxy_e or sxy_tot.
    #[arg(long, default_value = "sxy_e")]
    pub quantity: String,
    /// Only points with shear rate below this enter the collapse (thesis §2.3.1: γ̇ < 1e-2,
    /// where σᵉ ≫ σᵛ); `inf` keeps every rate.
    #[arg(long, default_value_t = durian_collect::collect::DEFAULT_MAX_RATE)]
    pub max_rate: f64,
    /// Leave points below this shear rate out of the collapse (to see how the fit depends on
    /// the slowest rates, where the finite box matters most).
    #[arg(long)]
    pub min_rate: Option<f64>,
    /// Write the tables even if some jobs of the plan are missing, unfinished or damaged (the
    /// tables list them; unfinished ones are averaged with complete = false).
    #[arg(long)]
    pub partial: bool,
    /// The `--set KEY=VALUE` overrides the sweep was run with (`durian sweep run FILE --set …`):
    /// collects `<results>/<stem>+KEY=VALUE/` against the overridden plan; repeatable. Only with
    /// a sweep file (a results folder already is one sweep's, overrides and all).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// What checking one job folder finds.
pub fn verdict(dir: &Path) -> Verdict {
    if !dir.is_dir() {
        return Verdict::Missing;
    }
    match JobStatus::read(&dir.join(layout::STATUS_FILE))
        .ok()
        .flatten()
    {
        None => Verdict::Unfinished("pending".into()),
        Some(s) if s.state == State::Done => match durian_sweep::integrity::verify(dir) {
            Ok(_) => Verdict::Verified,
            Err(d) => Verdict::Damaged(d.to_string()),
        },
        Some(s) => Verdict::Unfinished(format!(
            "{} at strain {}/{}{}",
            s.state.as_str(),
            s.strain,
            s.target_strain,
            s.error.map(|e| format!(": {e}")).unwrap_or_default()
        )),
    }
}

/// Provenance for every table: this binary's version and commit, and the sweep file, its
/// hashes and resolved base scene (from the sweep file given, else the results' manifest).
fn provenance(
    args: &CollectArgs,
    spec: Option<&durian_sweep::SweepSpec>,
    dir: &Path,
) -> Vec<(String, String)> {
    let mut p = vec![
        (
            "durian.numerics_version".to_string(),
            durian_sweep::NUMERICS_VERSION.to_string(),
        ),
        (
            "durian.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (
            "durian.git_commit".to_string(),
            env!("DURIAN_GIT_COMMIT").to_string(),
        ),
    ];
    let base_scene = |base: &serde_json::Value| {
        durian_core::Scene::from_json_value(base.clone())
            .and_then(|s| s.resolve())
            .map(|r| r.canonical_json())
            .unwrap_or_else(|_| base.to_string())
    };
    if let Some(spec) = spec {
        if let Ok(plan) = durian_sweep::expand(spec) {
            p.push(("sweep.plan_sha256".into(), plan.sha256()));
        }
        p.push(("sweep.file".into(), args.input.display().to_string()));
        p.push(("sweep.file_sha256".into(), spec.source_sha256.clone()));
        let base = serde_json::to_value(&spec.base).unwrap_or_default();
        p.push(("sweep.base_scene".into(), base_scene(&base)));
        return p;
    }
    let manifest = dir.join(layout::MANIFEST_FILE);
    if let Some(m) = std::fs::read(&manifest)
        .ok()
        .and_then(|b| serde_json::from_slice::<Manifest<serde_json::Value>>(&b).ok())
    {
        for (key, value) in [
            ("sweep.file", &m.source),
            ("sweep.file_sha256", &m.source_sha256),
            ("sweep.plan_sha256", &m.plan_sha256),
        ] {
            if !value.is_empty() {
                p.push((key.into(), value.clone()));
            }
        }
        let base = serde_json::Value::Object(m.base.into_iter().collect());
        p.push(("sweep.base_scene".into(), base_scene(&base)));
    }
    p
}

/// The folder names of the plan: the sweep file's current expansion, else the results folder's
/// `manifest.json`, else every folder under `jobs/`.
fn plan_folders(spec: Option<&durian_sweep::SweepSpec>, dir: &Path) -> anyhow::Result<Vec<String>> {
    if let Some(spec) = spec {
        let plan = durian_sweep::expand(spec).map_err(bad_sweep)?;
        let sweep_dir = SweepDir {
            root: dir.to_path_buf(),
        };
        durian_sweep::check_identity(&plan, &sweep_dir, spec).map_err(bad_sweep)?;
        return Ok(plan.jobs.iter().map(|j| j.dir_name()).collect());
    }
    let manifest = SweepDir {
        root: dir.to_path_buf(),
    }
    .manifest();
    if manifest.is_file() {
        let m: Manifest<serde_json::Value> = serde_json::from_slice(
            &std::fs::read(&manifest).with_context(|| format!("reading {}", manifest.display()))?,
        )
        .with_context(|| format!("{}: not a durian manifest", manifest.display()))?;
        return m
            .jobs
            .iter()
            .map(|j| {
                j.dir
                    .strip_prefix(layout::JOBS_DIR)
                    .and_then(|d| d.strip_prefix('/'))
                    .map(str::to_string)
                    .with_context(|| {
                        format!(
                            "{}: a job whose `dir` is not under jobs/",
                            manifest.display()
                        )
                    })
            })
            .collect();
    }
    let jobs_dir = dir.join("jobs");
    let mut v: Vec<String> = std::fs::read_dir(&jobs_dir)
        .with_context(|| format!("reading {}", jobs_dir.display()))?
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    Ok(v)
}

/// A sweep file or `--set` that is wrong: an input error (exit 2).
fn bad_sweep(e: durian_sweep::SweepError) -> crate::InputError {
    crate::InputError(e.to_string())
}

/// The sweep file given as INPUT with `--set` applied, as every sweep command reads it (`None`
/// for a results folder, which takes no `--set`), and the results folder it collects:
/// `<results>/<name>/`, the name carrying the overrides (`tiny+phi=0.95`).
fn sweep_and_dir(
    args: &CollectArgs,
    root: &Path,
) -> anyhow::Result<(Option<durian_sweep::SweepSpec>, PathBuf)> {
    let sweep_file = args.input.extension().is_some_and(|e| e == "toml");
    if !sweep_file {
        if let Some(s) = args.set.first() {
            return Err(crate::InputError(format!(
                "--set {s}: overrides apply to a sweep file, and {} is a results folder (its \
                 name already carries the overrides it was run with, e.g. \
                 results/<stem>+KEY=VALUE/); give that folder without --set, or the sweep file \
                 with the same --set as `durian sweep run`",
                args.input.display()
            ))
            .into());
        }
        return Ok((None, jobs::resolve_results_dir(&args.input, root)?));
    }
    let spec = durian_sweep::SweepSpec::load(&args.input, &args.set).map_err(bad_sweep)?;
    for note in &spec.notes {
        say!("note: {note}");
    }
    // The folder `sweep run` wrote: the sweep's name under the root, `--set` extending it.
    let dir = SweepDir::new(root, &spec.name).root;
    if !dir.join(layout::JOBS_DIR).is_dir() {
        if args.set.is_empty() {
            return Err(durian_collect::CollectError::NotRunYet {
                path: dir,
                sweep: args.input.clone(),
            }
            .into());
        }
        let sets: String = args.set.iter().map(|s| format!(" --set {s}")).collect();
        anyhow::bail!(
            "{}: no results yet (no `jobs/` inside): run the sweep with these overrides first, \
             `durian sweep run {}{sets}` (or pass --results if its results live under another \
             root)",
            dir.display(),
            args.input.display()
        );
    }
    Ok((Some(spec), dir))
}

/// Runs `durian collect`: writes `<results>/<sweep>/tables/` and prints the summary.
pub fn run(args: &CollectArgs) -> anyhow::Result<()> {
    let bad = |flag: &str, v: f64, allowed: &str| {
        crate::InputError(format!("{flag} {v}: must be {allowed}"))
    };
    if let Some(t) = args.transient.filter(|t| !(t.is_finite() && *t >= 0.0)) {
        return Err(bad("--transient", t, "a finite strain ≥ 0").into());
    }
    if args.max_rate.is_nan() || args.max_rate <= 0.0 {
        return Err(bad("--max-rate", args.max_rate, "a shear rate > 0 (or inf)").into());
    }
    if let Some(r) = args.min_rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(bad("--min-rate", r, "a finite shear rate > 0").into());
    }
    if let Some(lo) = args.min_rate {
        let hi = args.max_rate;
        if lo >= hi {
            return Err(crate::InputError(format!(
                "--min-rate {lo} is above --max-rate {hi}: no point would enter the collapse"
            ))
            .into());
        }
    }
    let root = args
        .results
        .clone()
        .unwrap_or_else(|| durian_sweep::layout::default_results_root(&args.input));
    let (spec, dir) = sweep_and_dir(args, &root)?;
    let plan = plan_folders(spec.as_ref(), &dir)?
        .into_iter()
        .map(|folder| PlannedJob {
            verdict: verdict(&dir.join("jobs").join(&folder)),
            folder,
        })
        .collect();
    let opts = CollectOptions {
        transient: args.transient,
        phi_j: args.phi_j,
        delta: args.delta,
        q: args.q,
        fit: args.fit,
        bootstrap: args.bootstrap,
        seed: args.seed,
        quantity: args.quantity.clone(),
        max_rate: args.max_rate,
        min_rate: args.min_rate,
        plan: Some(plan),
        partial: args.partial,
        provenance: provenance(args, spec.as_ref(), &dir),
        key_docs: durian_core::scene::SCENE_REFERENCE
            .iter()
            .map(|k| {
                let unit = if k.unit == "-" { "" } else { k.unit };
                (k.key.to_string(), (unit.to_string(), k.effect.to_string()))
            })
            .collect(),
    };
    let report = collect(&dir, &opts).with_context(|| format!("collecting {}", dir.display()))?;
    crate::print_out(&summary::summary_text(&report))?;
    if report.damaged > 0 {
        anyhow::bail!(
            "{} damaged job(s) left out of the tables; `durian sweep run` redoes them",
            report.damaged
        );
    }
    Ok(())
}
