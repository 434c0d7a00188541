//! `durian-accuracy`: the accuracy study, what accuracy costs for one physical point.
//!
//! It runs simulations (a rayon pool of short runs against a reference), so it sits beside the
//! job runner, above `durian-core`, and uses `durian-collect` only for its error bars and tables:
//! `collect` itself only reads and averages.
//!
//! A transient with the scene's own settings gives one common start (`start.json`). From it a
//! reference run (smallest Δt, forward Euler, direct solver) and every (variant, Δt) pair run
//! over the same strain window. Each run is compared with the reference on the time averages of
//! σᵉxy, σᵛxy and pᵉ (relative difference, with the combined blocking error bar, flagged "below
//! noise" when smaller than two of them), on the trajectory (largest minimum-image displacement
//! between run and reference after a short strain), and on cost (wall seconds and steps per unit
//! strain). Output: `accuracy.parquet` and `accuracy.txt`, one row per run (refused and diverged
//! ones included, never with NaN). The study never changes a scene default.
//!
//! With several starts the table is rewritten each time a start finishes, from the starts done
//! so far, so a failure (or a kill) late in a long map keeps what finished.
//!
//! This file owns the inputs ([`Settings`], [`Variant`]) and the driver ([`Study::run`]);
//! `run` holds one start's runs and their rows, `table` combines starts and writes the tables.
//!
//! Fault hook (tests only): `DURIAN_ACCURACY_FAULT=fail-start=K` makes start K (0-based) fail.

#![warn(missing_docs)]

mod run;
mod table;

pub use run::Row;
pub use table::table_text;

use durian_core::{Integrator, ResolvedScene, Scene, SimError, SolverKind};
use std::path::PathBuf;

/// Why a study could not run or a start failed.
#[derive(Debug, thiserror::Error)]
pub enum AccuracyError {
    /// The input is wrong (a run's scene, a start's seed): nothing was run.
    #[error("{0}")]
    Input(String),
    /// A study setting is wrong; the message names it as `--name`.
    #[error("{0}")]
    Setting(String),
    /// The study's scene is wrong (not sheared, does not resolve); the caller names its file.
    #[error("{0}")]
    Scene(String),
    /// A run, or writing a table, failed.
    #[error("{0}")]
    Failed(String),
}

impl AccuracyError {
    /// Whether the user must fix it (input, a setting, the scene): nothing was run.
    pub fn is_input(&self) -> bool {
        !matches!(self, AccuracyError::Failed(_))
    }

    /// A simulation error: the scene's or configuration's fault is input, the rest a failure.
    fn of_sim(e: SimError) -> AccuracyError {
        match e {
            SimError::Scene(_) | SimError::Config(_) => AccuracyError::Input(e.to_string()),
            e => AccuracyError::Failed(e.to_string()),
        }
    }
}

/// Hears the study's progress (from any worker thread).
pub trait Progress: Sync {
    /// One run (or one skipped run, or a start's transient) is done.
    fn run_done(&self) {}
    /// What the current run is doing, e.g. its strain.
    fn message(&self, _text: &str) {}
}

/// A [`Progress`] that hears nothing.
pub struct Quiet;
impl Progress for Quiet {}

/// What to map; [`Study::new`] checks it.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Time steps (b/k), ascending ([`parse_dts`]); the smallest is the reference's.
    pub dts: Vec<f64>,
    /// Integrator-solver variants.
    pub variants: Vec<Variant>,
    /// Strain of the transient that makes the common start, in [0, 1e6].
    pub transient: f64,
    /// Strain window of every compared run, in (0, 1e6].
    pub window: f64,
    /// Strain after which trajectories are compared, in (0, window].
    pub trajectory: f64,
    /// Independent starts (seeds seed, seed+1, ...), in [1, 256].
    pub starts: u64,
    /// Output folder.
    pub out: PathBuf,
}

/// One integrator + solver choice.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// The label as given, e.g. `implicit-cg1e-8`.
    pub name: String,
    /// The integrator.
    pub integrator: Integrator,
    /// The velocity solver.
    pub solver: SolverKind,
    /// CG tolerance (`cg<tol>`).
    pub cg_tol: Option<f64>,
    /// Error tolerance of an adaptive integrator (`rkc<tol>`, `adaptive_implicit<tol>`); it then
    /// runs once, from
    /// the first of `--dts` as its first step.
    pub dt_tol: Option<f64>,
}

impl Variant {
    /// Parses `INTEGRATOR-SOLVER` (`euler-direct`, `implicit-cg1e-8`, `rkc1e-4-direct`); the
    /// error says what is wrong, without the label.
    pub fn parse(s: &str) -> Result<Variant, String> {
        let bad = |why: &str| why.to_string();
        // The integrator may carry a tolerance with a '-' of its own (rkc1e-4-direct): the
        // solver starts at the first '-' followed by a solver name.
        let split = s
            .match_indices('-')
            .map(|(i, _)| i)
            .find(|&i| s[i + 1..].starts_with("direct") || s[i + 1..].starts_with("cg"));
        let (integ, solv) = split.map(|i| (&s[..i], &s[i + 1..])).ok_or_else(|| {
            bad("expected INTEGRATOR-SOLVER, e.g. euler-direct, implicit-cg1e-8 or rkc1e-4-direct")
        })?;
        let (integrator, dt_tol) = match integ {
            "euler" => (Integrator::Euler, None),
            "implicit" => (Integrator::Implicit, None),
            _ => {
                match integ
                    .strip_prefix("adaptive_implicit")
                    .map(|t| (Integrator::AdaptiveImplicit, t))
                    .or_else(|| integ.strip_prefix("rkc").map(|t| (Integrator::Rkc, t)))
                {
                    Some((integrator, tol)) => {
                        let tol: f64 = tol.parse().map_err(|_| {
                        bad("adaptive and rkc need their tolerance dt_tol (fraction of the RMS overlap), e.g. rkc0.1-direct")
                    })?;
                        if !(1e-6..=1.0).contains(&tol) {
                            return Err(bad("adaptive tolerance (dt_tol) must be in [1e-6, 1]"));
                        }
                        (integrator, Some(tol))
                    }
                    None => return Err(bad(
                        "integrator must be euler, implicit, rkc<tol> or adaptive_implicit<tol> (e.g. rkc0.1)",
                    )),
                }
            }
        };
        let (solver, cg_tol) = if solv == "direct" {
            (SolverKind::Direct, None)
        } else if let Some(tol) = solv.strip_prefix("cg") {
            let tol: f64 = tol
                .parse()
                .map_err(|_| bad("cg tolerance must be a number, e.g. cg1e-8"))?;
            if !(tol > 0.0 && tol <= 1e-2) {
                return Err(bad("cg tolerance must be in (0, 1e-2]"));
            }
            (SolverKind::Cg, Some(tol))
        } else {
            return Err(bad("solver must be direct or cg<tol>"));
        };
        Ok(Variant {
            name: s.to_string(),
            integrator,
            solver,
            cg_tol,
            dt_tol,
        })
    }

    /// The reference: forward Euler with the direct solver.
    pub fn reference() -> Variant {
        Variant::parse("euler-direct").expect("valid variant")
    }

    fn integrator_name(&self) -> &'static str {
        match self.integrator {
            Integrator::Auto => "auto",
            Integrator::Euler => "euler",
            Integrator::Implicit => "implicit",
            Integrator::AdaptiveImplicit => "adaptive_implicit",
            Integrator::Rkc => "rkc",
        }
    }

    fn solver_name(&self) -> &'static str {
        match self.solver {
            SolverKind::Direct => "direct",
            SolverKind::Cg => "cg",
        }
    }
}

/// Parses a comma-separated list of time steps: finite, in (0, 1e3], sorted ascending,
/// duplicates dropped, at most 64.
pub fn parse_dts(s: &str) -> Result<Vec<f64>, String> {
    let mut dts = Vec::new();
    for part in s.split(',') {
        let v: f64 = part
            .trim()
            .parse()
            .map_err(|_| format!("`{part}` is not a number"))?;
        if !(v.is_finite() && v > 0.0 && v <= 1e3) {
            return Err(format!(
                "{part} is outside (0, 1e3]; time steps must be positive"
            ));
        }
        dts.push(v);
    }
    dts.sort_by(f64::total_cmp);
    dts.dedup();
    if dts.len() > 64 {
        return Err("at most 64 time steps".into());
    }
    Ok(dts)
}

/// The command line's two lists, `--dts` ([`parse_dts`]) and `--variants` (comma-separated,
/// each [`Variant::parse`]); an error names the flag and the entry.
pub fn parse_lists(dts: &str, variants: &str) -> Result<(Vec<f64>, Vec<Variant>), AccuracyError> {
    let dts = parse_dts(dts).map_err(|e| AccuracyError::Setting(format!("--dts: {e}")))?;
    let variants = variants
        .split(',')
        .map(|s| {
            let s = s.trim();
            Variant::parse(s).map_err(|e| AccuracyError::Setting(format!("--variants {s}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((dts, variants))
}

fn check_strain(name: &str, v: f64, allow_zero: bool) -> Result<(), AccuracyError> {
    let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) && v <= 1e6;
    if ok {
        Ok(())
    } else {
        let range = if allow_zero { "[0, 1e6]" } else { "(0, 1e6]" };
        Err(AccuracyError::Setting(format!(
            "--{name}: {v} is outside {range}"
        )))
    }
}

/// A checked study: the scene (optional measurements off) and the settings.
pub struct Study {
    settings: Settings,
    scene: Scene,
    resolved: ResolvedScene,
    /// Forward Euler's stability bound on Δt·k/b for the scene.
    bound: f64,
}

/// What a study produced: the combined rows of the starts that finished, and the failures.
pub struct Report {
    /// One row per run, combined over the finished starts.
    pub rows: Vec<Row>,
    /// Starts that finished.
    pub starts_done: usize,
    /// Starts that failed: (index, seed, error), in start order.
    pub failures: Vec<(u64, u64, AccuracyError)>,
}

impl Report {
    /// What to say of the failed starts of a study of `starts` starts: each one's error, then
    /// how many failed and what the table holds; empty when none failed.
    pub fn failure_lines(&self, starts: u64) -> Vec<String> {
        if self.failures.is_empty() {
            return Vec::new();
        }
        let mut lines: Vec<String> = self
            .failures
            .iter()
            .map(|(i, seed, e)| format!("error: start {i} (seed {seed}) failed: {e}"))
            .collect();
        lines.push(format!(
            "{} of {starts} starts failed; accuracy.parquet holds the {} that finished",
            self.failures.len(),
            self.starts_done
        ));
        lines
    }
}

impl Study {
    /// Checks the settings (errors name them as `--name`) and every run's scene before anything
    /// runs, so bad input writes nothing.
    pub fn new(mut scene: Scene, settings: Settings) -> Result<Study, AccuracyError> {
        let input = |m: String| Err(AccuracyError::Setting(m));
        check_strain("transient", settings.transient, true)?;
        check_strain("window", settings.window, false)?;
        check_strain("trajectory", settings.trajectory, false)?;
        if settings.trajectory > settings.window {
            return input(format!(
                "--trajectory: {} exceeds --window {}",
                settings.trajectory, settings.window
            ));
        }
        if !(1..=256).contains(&settings.starts) {
            return input(format!("--starts: {} is outside [1, 256]", settings.starts));
        }
        if settings.dts.is_empty() {
            return input("--dts: no time step".into());
        }
        if scene.shear_rate <= 0.0 {
            return Err(AccuracyError::Scene(
                "shear_rate: accuracy maps need a sheared scene (> 0)".into(),
            ));
        }
        // Optional measurements only cost time here; the map compares stresses and positions.
        scene.corr_every = None;
        scene.dv_every = None;
        scene.snapshot_every = None;
        let resolved = scene
            .resolve()
            .map_err(|e| AccuracyError::Scene(e.to_string()))?;
        let bound = scene.euler_dt_bound();
        let study = Study {
            settings,
            scene,
            resolved,
            bound,
        };
        for v in &study.settings.variants {
            for &dt in &study.settings.dts {
                if !study.refused(v, dt) {
                    study
                        .run_scene(v, dt)
                        .resolve()
                        .map_err(|e| AccuracyError::Input(format!("{} at dt {dt}: {e}", v.name)))?;
                }
            }
        }
        let dt_ref = study.settings.dts[0];
        if study.refused(&Variant::reference(), dt_ref) {
            return input(format!(
                "--dts: the smallest time step {dt_ref} is above forward Euler's bound {bound}; the reference needs a stable step"
            ));
        }
        Ok(study)
    }

    /// The scene as resolved (for a header line).
    pub fn resolved(&self) -> &ResolvedScene {
        &self.resolved
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Runs (including skipped ones and transients) that [`Progress::run_done`] will count.
    pub fn total_runs(&self) -> u64 {
        let per_start = 1 + self.settings.variants.len() * self.settings.dts.len();
        self.settings.starts * (1 + per_start as u64)
    }

    /// Runs every start, in parallel on the current rayon pool, rewriting the tables in the
    /// output folder as each finishes. `Err` only when no start finished (the first one's
    /// error) or the output folder cannot be made.
    pub fn run(&self, progress: &dyn Progress) -> Result<Report, AccuracyError> {
        let out = &self.settings.out;
        std::fs::create_dir_all(out)
            .map_err(|e| AccuracyError::Failed(format!("creating {}: {e}", out.display())))?;
        // Starts are independent jobs: one per thread, each deterministic on its own. Each one
        // that finishes rewrites the table from every start done so far (in start order), so a
        // start that fails later costs only itself.
        use rayon::prelude::*;
        type StartResult = (Vec<Row>, f64, usize);
        let done: std::sync::Mutex<Vec<(u64, StartResult)>> = Default::default();
        let write_done = |done: &mut Vec<(u64, StartResult)>| -> Result<Vec<Row>, AccuracyError> {
            done.sort_by_key(|d| d.0);
            // Every start has the scene's N and transient; the first one's strain is recorded.
            let (start_strain, n) = (done[0].1 .1, done[0].1 .2);
            let per_start: Vec<Vec<Row>> = done.iter().map(|(_, r)| r.0.clone()).collect();
            let rows = table::combine_starts(&per_start);
            table::write_tables(
                out,
                &rows,
                &self.scene,
                &self.settings,
                per_start.len(),
                start_strain,
                n,
            )?;
            Ok(rows)
        };
        let mut failures: Vec<(u64, AccuracyError)> = (0..self.settings.starts)
            .into_par_iter()
            .filter_map(|i| {
                let result = self.map_start(i, progress).and_then(|r| {
                    let mut done = done.lock().expect("accuracy results");
                    done.push((i, r));
                    write_done(&mut done).map(|_| ())
                });
                result.err().map(|e| (i, e))
            })
            .collect();
        let mut done = done.into_inner().expect("accuracy results");
        failures.sort_by_key(|f| f.0);
        if done.is_empty() {
            // Nothing finished: the first start's error, as the command always reported it.
            let (_, e) = failures.into_iter().next().expect("a start ran");
            return Err(e);
        }
        let rows = write_done(&mut done)?;
        Ok(Report {
            rows,
            starts_done: done.len(),
            failures: failures
                .into_iter()
                .map(|(i, e)| (i, self.scene.seed.wrapping_add(i), e))
                .collect(),
        })
    }

    /// The scene of one compared run: the window, the variant, the time step.
    fn run_scene(&self, v: &Variant, dt: f64) -> Scene {
        let mut s = self.scene.clone();
        s.strain = self.settings.window;
        s.sample_strain = s.sample_strain.min(self.settings.window);
        s.integrator = v.integrator;
        s.solver = v.solver;
        s.cg_tol = v.cg_tol;
        s.dt_tol = v.dt_tol;
        s.dt_max = None;
        s.dt = Some(dt);
        s.force = false;
        s
    }

    fn refused(&self, v: &Variant, dt: f64) -> bool {
        v.integrator == Integrator::Euler && dt * self.scene.k / self.scene.b > self.bound
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_and_refuse() {
        let v = Variant::parse("implicit-cg1e-8").unwrap();
        assert_eq!(v.integrator, Integrator::Implicit);
        assert_eq!(v.cg_tol, Some(1e-8));
        assert!(Variant::parse("rk4-direct").is_err());
        assert!(Variant::parse("euler-cg").is_err());
        assert!(Variant::parse("euler-cg1").is_err());
    }

    #[test]
    fn dts_sorted_and_positive() {
        assert_eq!(parse_dts("0.2,0.1,0.1").unwrap(), vec![0.1, 0.2]);
        assert!(parse_dts("0.1,-0.2").unwrap_err().contains("outside"));
        assert!(parse_dts("0.1,x").is_err());
    }
}
