//! `durian accuracy SCENE.toml`: what accuracy costs, for one physical point.
//!
//! A transient with the scene's own settings gives one common start (`start.json`). From it a
//! reference run (smallest Δt, forward Euler, direct solver) and every (variant, Δt) pair run
//! over the same strain window. Each run is compared with the reference on the time averages of
//! σᵉxy, σᵛxy and pᵉ (relative difference, with the combined blocking error bar, flagged "below
//! noise" when smaller than two of them), on the trajectory (largest minimum-image displacement
//! between run and reference after a short strain), and on cost (wall seconds and steps per unit
//! strain). Output: `accuracy.parquet`, one row per run (refused and diverged ones included,
//! never with NaN), and a table on stdout. This command never changes a scene default.
//!
//! With `--starts k` the table is rewritten each time a start finishes, from the starts done so
//! far, so a failure (or a kill) late in a long map keeps what finished; a start that fails is
//! reported and the command exits 1 with the others' table written.
//!
//! Fault hook (tests only): `DURIAN_ACCURACY_FAULT=fail-start=K` makes start K (0-based) fail.

use crate::cmd_run::{load_scene, InputError};
use anyhow::Context;
use durian_collect::stats::estimate;
use durian_collect::table::{write_table, ColumnData, Table};
use durian_collect::ColumnSpec;
use durian_core::geometry::LeesEdwardsBox;
use durian_core::{
    write_atomic, Configuration, Integrator, Scene, SimError, Simulation, SolverKind,
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `durian accuracy`.
#[derive(clap::Args, Debug)]
pub struct AccuracyArgs {
    /// Scene file (TOML) naming the physical point (φ, γ̇, box, dissipation).
    pub scene: PathBuf,
    /// Override a scene key, e.g. --set shear_rate=1e-4 (repeatable; values in TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Time steps to map, comma separated (b/k); the smallest is the reference's.
    #[arg(
        long,
        default_value = "0.05,0.1,0.2,0.5,1,2,5",
        allow_hyphen_values = true
    )]
    pub dts: String,
    /// Integrator-solver variants: euler|implicit, then direct or cg<tol>, e.g. implicit-cg1e-8.
    #[arg(
        long,
        default_value = "euler-direct,euler-cg1e-6,euler-cg1e-8,implicit-cg1e-10,implicit-direct"
    )]
    pub variants: String,
    /// Strain of the transient that makes the common start (scene's own settings).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub transient: f64,
    /// Strain window of every compared run.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub window: f64,
    /// Strain after which trajectories are compared.
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true)]
    pub trajectory: f64,
    /// Output folder (default results/accuracy/<scene file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Independent starts (seeds seed, seed+1, ...), each with its own reference; their
    /// differences are averaged and the error bar comes from their scatter. Run in parallel.
    #[arg(long, default_value_t = 1)]
    pub starts: u64,
    /// Print no progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One integrator + solver choice.
#[derive(Clone, Debug, PartialEq)]
struct Variant {
    name: String,
    integrator: Integrator,
    solver: SolverKind,
    cg_tol: Option<f64>,
    /// Error tolerance of an adaptive integrator (`rkc<tol>`, `adaptive_implicit<tol>`); it then
    /// runs once, from
    /// the first of `--dts` as its first step.
    dt_tol: Option<f64>,
}

impl Variant {
    fn parse(s: &str) -> Result<Variant, InputError> {
        let bad = |why: &str| InputError(format!("--variants {s}: {why}"));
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

    fn reference() -> Variant {
        Variant::parse("euler-direct").expect("valid variant")
    }

    fn integrator_name(&self) -> &'static str {
        match self.integrator {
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

/// Parses `--dts`: finite, positive, sorted ascending, duplicates dropped.
fn parse_dts(s: &str) -> Result<Vec<f64>, InputError> {
    let mut dts = Vec::new();
    for part in s.split(',') {
        let v: f64 = part
            .trim()
            .parse()
            .map_err(|_| InputError(format!("--dts: `{part}` is not a number")))?;
        if !(v.is_finite() && v > 0.0 && v <= 1e3) {
            return Err(InputError(format!(
                "--dts: {part} is outside (0, 1e3]; time steps must be positive"
            )));
        }
        dts.push(v);
    }
    dts.sort_by(f64::total_cmp);
    dts.dedup();
    if dts.len() > 64 {
        return Err(InputError("--dts: at most 64 time steps".into()));
    }
    Ok(dts)
}

fn check_strain(flag: &str, v: f64, allow_zero: bool) -> Result<(), InputError> {
    let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) && v <= 1e6;
    if ok {
        Ok(())
    } else {
        let range = if allow_zero { "[0, 1e6]" } else { "(0, 1e6]" };
        Err(InputError(format!("--{flag}: {v} is outside {range}")))
    }
}

/// What one compared run produced.
struct Outcome {
    /// Time series of (σᵉxy, σᵛxy, pᵉ); empty when refused.
    series: [Vec<f64>; 3],
    steps: u64,
    wall: f64,
    /// Positions after `--trajectory` strain, when the run got that far.
    traj: Option<(Vec<f64>, Vec<f64>, LeesEdwardsBox)>,
    error: Option<String>,
}

/// Runs `scene` from `start`, recording the positions after `traj_steps` steps on the way.
///
/// Taking the trajectory positions inside the run is the same as a separate short run to that
/// strain: same start, same steps, and a job is deterministic.
/// `traj_steps` value that asks for the trajectory at the first step reaching `traj_strain`.
const TRAJ_BY_STRAIN: u64 = u64::MAX;

fn run_one(
    scene: &Scene,
    start: &Configuration,
    traj_steps: u64,
    traj_strain: f64,
    bar: &ProgressBar,
) -> anyhow::Result<Outcome> {
    let mut sim = Simulation::from_configuration(scene, start).map_err(|e| match e {
        SimError::Scene(_) | SimError::Config(_) => anyhow::Error::new(InputError(e.to_string())),
        e => anyhow::Error::new(e),
    })?;
    let t0 = Instant::now();
    let mut traj = None;
    let mut error = None;
    let result = (|| -> Result<(), SimError> {
        if traj_steps == TRAJ_BY_STRAIN {
            let s0 = sim.strain();
            while sim.strain() - s0 < traj_strain * (1.0 - 1e-9) && !sim.is_finished() {
                sim.advance(1)?;
            }
        } else {
            sim.advance(traj_steps)?;
        }
        traj = Some((sim.x().to_vec(), sim.y().to_vec(), *sim.lees_edwards_box()));
        while !sim.is_finished() {
            sim.advance(1024)?;
            bar.set_message(format!("strain {:.3}", sim.strain()));
        }
        Ok(())
    })();
    let wall = t0.elapsed().as_secs_f64();
    if let Err(e) = result {
        error = Some(e.to_string());
    }
    let s = sim.samples();
    Ok(Outcome {
        series: [
            s.iter().map(|s| s.sigma_e[1]).collect(),
            s.iter().map(|s| s.sigma_v[1]).collect(),
            s.iter().map(|s| s.pressure_e).collect(),
        ],
        steps: sim.summary().steps,
        wall,
        traj,
        error,
    })
}

/// Largest minimum-image displacement between two configurations of the same bubbles.
fn max_displacement(
    a: &(Vec<f64>, Vec<f64>, LeesEdwardsBox),
    b: &(Vec<f64>, Vec<f64>, LeesEdwardsBox),
) -> f64 {
    let bx = &a.2;
    (0..a.0.len())
        .map(|i| {
            let s = bx.separation(a.0[i], a.1[i], b.0[i], b.1[i]);
            s.dx.hypot(s.dy)
        })
        .fold(0.0, f64::max)
}

/// Names of the three compared observables, with their units and meanings.
const OBSERVABLES: [(&str, &str, &str); 3] = [
    ("sxy_e", "k", "elastic shear stress σᵉxy"),
    ("sxy_v", "k", "viscous shear stress σᵛxy"),
    ("pressure_e", "k", "elastic pressure"),
];

/// One row of the accuracy table.
#[derive(Clone, Debug, Default)]
struct Row {
    variant: String,
    integrator: String,
    solver: String,
    cg_tol: f64,
    dt: f64,
    status: String,
    error: String,
    reference: bool,
    measured: bool,
    samples: u64,
    steps: u64,
    wall: f64,
    wall_per_strain: f64,
    steps_per_strain: f64,
    mean: [f64; 3],
    err: [f64; 3],
    rel: [f64; 3],
    rel_err: [f64; 3],
    below_noise: [bool; 3],
    traj: f64,
    traj_measured: bool,
}

/// What every start of a map shares: the validated input.
struct Plan<'a> {
    args: &'a AccuracyArgs,
    scene: Scene,
    dts: Vec<f64>,
    variants: Vec<Variant>,
    bound: f64,
    out: PathBuf,
}

impl Plan<'_> {
    /// The scene of one compared run: the window, the variant, the time step.
    fn run_scene(&self, v: &Variant, dt: f64) -> Scene {
        let mut s = self.scene.clone();
        s.strain = self.args.window;
        s.sample_strain = s.sample_strain.min(self.args.window);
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

    fn traj_steps(&self, v: &Variant, dt: f64) -> u64 {
        if v.integrator.is_adaptive() {
            return TRAJ_BY_STRAIN;
        }
        (self.args.trajectory / (self.scene.shear_rate * dt)).round() as u64
    }

    /// Runs one start (seed `scene.seed + index`): transient, reference, every variant.
    /// Returns the rows and the start's (strain, bubble count) for the table's metadata.
    fn map_start(&self, index: u64, bar: &ProgressBar) -> anyhow::Result<(Vec<Row>, f64, usize)> {
        let args = self.args;
        if std::env::var("DURIAN_ACCURACY_FAULT").ok().as_deref()
            == Some(&format!("fail-start={index}"))
        {
            anyhow::bail!("start {index} failed (fault hook DURIAN_ACCURACY_FAULT)");
        }
        let mut scene = self.scene.clone();
        scene.seed = scene.seed.wrapping_add(index);
        let resolved = scene
            .resolve()
            .map_err(|e| InputError(format!("{}: {e}", args.scene.display())))?;
        // The common start: the scene's own integrator, solver and Δt over the transient.
        let mut sim = Simulation::new(&resolved).map_err(|e| match e {
            SimError::Scene(_) | SimError::Config(_) => {
                anyhow::Error::new(InputError(e.to_string()))
            }
            e => anyhow::Error::new(e),
        })?;
        let steps = (args.transient / (scene.shear_rate * resolved.dt)).round() as u64;
        let mut done = 0;
        while done < steps {
            let k = (steps - done).min(1024);
            sim.advance(k)
                .with_context(|| format!("transient of seed {} diverged", scene.seed))?;
            done += k;
        }
        let start = sim.configuration();
        let name = if index == 0 {
            "start.json".to_string()
        } else {
            format!("start_seed{}.json", scene.seed)
        };
        start
            .save(&self.out.join(&name))
            .with_context(|| format!("writing {}/{name}", self.out.display()))?;
        bar.inc(1);

        let reference = Variant::reference();
        let dt_ref = self.dts[0];
        let ref_out = run_one(
            &self.run_scene(&reference, dt_ref),
            &start,
            self.traj_steps(&reference, dt_ref),
            args.trajectory,
            bar,
        )?;
        if let Some(e) = &ref_out.error {
            anyhow::bail!(
                "the reference run (euler-direct, dt {dt_ref}, seed {}) failed: {e}",
                scene.seed
            );
        }
        let ref_est: Vec<_> = ref_out
            .series
            .iter()
            .map(|s| estimate(s).expect("the reference has samples"))
            .collect();
        let ref_traj = ref_out
            .traj
            .clone()
            .expect("the reference reached the trajectory strain");
        bar.inc(1);

        let make_row = |v: &Variant, dt: f64, o: Option<&Outcome>, is_ref: bool| -> Row {
            let mut row = Row {
                variant: v.name.clone(),
                integrator: v.integrator_name().into(),
                solver: v.solver_name().into(),
                cg_tol: v.cg_tol.unwrap_or(0.0),
                dt,
                reference: is_ref,
                ..Row::default()
            };
            let Some(o) = o else {
                row.status = "refused: stability bound".into();
                row.error = format!("forward Euler needs dt·k/b <= {}", self.bound);
                return row;
            };
            row.steps = o.steps;
            row.wall = o.wall;
            row.samples = o.series[0].len() as u64;
            if let Some(e) = &o.error {
                row.status = "diverged".into();
                row.error = e.clone();
            } else {
                row.status = if is_ref { "reference" } else { "ok" }.into();
                row.measured = true;
                row.wall_per_strain = o.wall / args.window;
                row.steps_per_strain = o.steps as f64 / args.window;
                for (k, (series, r)) in o.series.iter().zip(&ref_est).enumerate() {
                    let e = estimate(series).expect("a finished run has samples");
                    let scale = r.mean.abs().max(f64::MIN_POSITIVE);
                    row.mean[k] = e.mean;
                    row.err[k] = e.err;
                    if is_ref {
                        row.rel_err[k] = e.err / scale;
                        row.below_noise[k] = true;
                    } else {
                        // Independent errors add in quadrature; runs from one start are
                        // positively correlated early on, so this bar is if anything too wide.
                        let comb = e.err.hypot(r.err);
                        let diff = e.mean - r.mean;
                        row.rel[k] = diff / scale;
                        row.rel_err[k] = comb / scale;
                        row.below_noise[k] = diff.abs() < 2.0 * comb;
                    }
                }
            }
            if let Some(t) = &o.traj {
                row.traj = max_displacement(&ref_traj, t);
                row.traj_measured = true;
            }
            row
        };

        let mut rows = vec![make_row(&reference, dt_ref, Some(&ref_out), true)];
        for v in &self.variants {
            for (d, &dt) in self.dts.iter().enumerate() {
                if v.integrator.is_adaptive() && d > 0 {
                    // One run per tolerance: its steps choose themselves.
                    bar.inc(1);
                    continue;
                }
                if self.refused(v, dt) {
                    rows.push(make_row(v, dt, None, false));
                } else if *v == reference && dt == dt_ref {
                    // Identical to the reference (a job is deterministic): one run, one row.
                    bar.inc(1);
                    continue;
                } else {
                    let o = run_one(
                        &self.run_scene(v, dt),
                        &start,
                        self.traj_steps(v, dt),
                        args.trajectory,
                        bar,
                    )?;
                    rows.push(make_row(v, dt, Some(&o), false));
                }
                bar.inc(1);
            }
        }
        Ok((rows, start.strain, start.x.len()))
    }
}

/// Standard error of the mean of `xs` from their scatter (0 for fewer than two).
fn scatter_error(xs: &[f64]) -> f64 {
    let n = xs.len() as f64;
    if xs.len() < 2 {
        return 0.0;
    }
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (var / n).sqrt()
}

/// Combines the same run over independent starts into one row.
///
/// Means are averaged. The error is the larger of two estimates of the error of that average:
/// the scatter between starts (honest, because starts are independent, but itself noisy for a
/// few starts) and the per-start blocking errors added in quadrature.
fn combine_starts(per_start: &[Vec<Row>]) -> Vec<Row> {
    let k = per_start.len();
    if k == 1 {
        return per_start[0].clone();
    }
    let kf = k as f64;
    (0..per_start[0].len())
        .map(|i| {
            let runs: Vec<&Row> = per_start.iter().map(|rows| &rows[i]).collect();
            let mut row = runs[0].clone();
            row.steps = runs.iter().map(|r| r.steps).sum();
            row.wall = runs.iter().map(|r| r.wall).sum();
            row.samples = runs.iter().map(|r| r.samples).sum();
            let failed: Vec<&&Row> = runs.iter().filter(|r| !r.measured).collect();
            if !failed.is_empty() {
                row.measured = false;
                row.status = failed[0].status.clone();
                if row.status == "diverged" {
                    row.error = format!(
                        "in {} of {k} starts; first: {}",
                        failed.len(),
                        failed[0].error
                    );
                }
                row.wall_per_strain = 0.0;
                row.steps_per_strain = 0.0;
                row.mean = [0.0; 3];
                row.err = [0.0; 3];
                row.rel = [0.0; 3];
                row.rel_err = [0.0; 3];
                row.below_noise = [false; 3];
            } else {
                row.wall_per_strain = runs.iter().map(|r| r.wall_per_strain).sum::<f64>() / kf;
                row.steps_per_strain = runs.iter().map(|r| r.steps_per_strain).sum::<f64>() / kf;
                for o in 0..3 {
                    let means: Vec<f64> = runs.iter().map(|r| r.mean[o]).collect();
                    let rels: Vec<f64> = runs.iter().map(|r| r.rel[o]).collect();
                    let quad = |f: &dyn Fn(&Row) -> f64| {
                        runs.iter().map(|r| f(r).powi(2)).sum::<f64>().sqrt() / kf
                    };
                    row.mean[o] = means.iter().sum::<f64>() / kf;
                    row.err[o] = scatter_error(&means).max(quad(&|r| r.err[o]));
                    if row.reference {
                        row.rel_err[o] = row.err[o] / row.mean[o].abs().max(f64::MIN_POSITIVE);
                        row.below_noise[o] = true;
                    } else {
                        row.rel[o] = rels.iter().sum::<f64>() / kf;
                        row.rel_err[o] = scatter_error(&rels).max(quad(&|r| r.rel_err[o]));
                        row.below_noise[o] = row.rel[o].abs() < 2.0 * row.rel_err[o];
                    }
                }
            }
            row.traj_measured = runs.iter().all(|r| r.traj_measured);
            row.traj = if row.traj_measured {
                runs.iter().map(|r| r.traj).sum::<f64>() / kf
            } else {
                0.0
            };
            row
        })
        .collect()
}

/// Runs `durian accuracy`.
pub fn run(args: &AccuracyArgs) -> anyhow::Result<ExitCode> {
    let dts = parse_dts(&args.dts)?;
    let variants = args
        .variants
        .split(',')
        .map(|s| Variant::parse(s.trim()))
        .collect::<Result<Vec<_>, _>>()?;
    check_strain("transient", args.transient, true)?;
    check_strain("window", args.window, false)?;
    check_strain("trajectory", args.trajectory, false)?;
    if args.trajectory > args.window {
        return Err(InputError(format!(
            "--trajectory: {} exceeds --window {}",
            args.trajectory, args.window
        ))
        .into());
    }
    if !(1..=256).contains(&args.starts) {
        return Err(InputError(format!("--starts: {} is outside [1, 256]", args.starts)).into());
    }
    let mut scene = load_scene(&args.scene, &args.set)?;
    if scene.shear_rate <= 0.0 {
        return Err(
            InputError("shear_rate: accuracy maps need a sheared scene (> 0)".into()).into(),
        );
    }
    // Optional measurements only cost time here; the map compares stresses and positions.
    scene.corr_every = None;
    scene.dv_every = None;
    scene.snapshot_every = None;
    let resolved = scene
        .resolve()
        .map_err(|e| InputError(format!("{}: {e}", args.scene.display())))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::cmd_run::default_out(&args.scene, "results/accuracy"));
    let bound = scene.euler_dt_bound();
    let plan = Plan {
        args,
        scene,
        dts,
        variants,
        bound,
        out,
    };
    // Validate every run's scene before anything runs, so bad input writes nothing.
    for v in &plan.variants {
        for &dt in &plan.dts {
            if !plan.refused(v, dt) {
                plan.run_scene(v, dt)
                    .resolve()
                    .map_err(|e| InputError(format!("{} at dt {dt}: {e}", v.name)))?;
            }
        }
    }
    let dt_ref = plan.dts[0];
    if plan.refused(&Variant::reference(), dt_ref) {
        return Err(InputError(format!(
            "--dts: the smallest time step {dt_ref} is above forward Euler's bound {bound}; the reference needs a stable step"
        ))
        .into());
    }

    std::fs::create_dir_all(&plan.out)
        .with_context(|| format!("creating {}", plan.out.display()))?;
    eprintln!(
        "durian accuracy: {resolved}; {} start(s) on {} thread(s)",
        args.starts,
        rayon::current_num_threads().min(args.starts as usize)
    );
    let per_start_runs = 1 + plan.variants.len() * plan.dts.len();
    let total = args.starts * (1 + per_start_runs as u64);
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} runs  elapsed {elapsed}  eta {eta}")
            .expect("valid template"),
    );
    // Starts are independent jobs: one per thread, each deterministic on its own. Each one that
    // finishes rewrites the table from every start done so far (in start order), so a start
    // that fails later costs only itself.
    use rayon::prelude::*;
    type StartResult = (Vec<Row>, f64, usize);
    let done: std::sync::Mutex<Vec<(u64, StartResult)>> = Default::default();
    let write_done = |done: &mut Vec<(u64, StartResult)>| -> anyhow::Result<Vec<Row>> {
        done.sort_by_key(|d| d.0);
        // Every start has the scene's N and transient; the first one's strain is recorded.
        let (start_strain, n) = (done[0].1 .1, done[0].1 .2);
        let per_start: Vec<Vec<Row>> = done.iter().map(|(_, r)| r.0.clone()).collect();
        let rows = combine_starts(&per_start);
        write_parquet(
            &plan.out,
            &rows,
            &plan.scene,
            args,
            per_start.len(),
            start_strain,
            n,
        )?;
        Ok(rows)
    };
    let failures: Vec<(u64, anyhow::Error)> = (0..args.starts)
        .into_par_iter()
        .filter_map(|i| {
            let result = plan.map_start(i, &bar).and_then(|r| {
                let mut done = done.lock().expect("accuracy results");
                done.push((i, r));
                write_done(&mut done).map(|_| ())
            });
            result.err().map(|e| (i, e))
        })
        .collect();
    bar.finish_and_clear();
    let mut done = done.into_inner().expect("accuracy results");
    if done.is_empty() {
        // Nothing finished: the first start's error, as the command always reported it.
        let (_, e) = failures
            .into_iter()
            .min_by_key(|f| f.0)
            .expect("a start ran");
        return Err(e);
    }
    let rows = write_done(&mut done)?;
    print_table(&rows, args, done.len());
    eprintln!("-> {}/accuracy.parquet", plan.out.display());
    if failures.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    let mut failures = failures;
    failures.sort_by_key(|f| f.0);
    for (i, e) in &failures {
        eprintln!(
            "error: start {i} (seed {}) failed: {e:#}",
            plan.scene.seed.wrapping_add(*i)
        );
    }
    eprintln!(
        "{} of {} starts failed; accuracy.parquet holds the {} that finished",
        failures.len(),
        args.starts,
        done.len()
    );
    Ok(ExitCode::from(1))
}

fn write_parquet(
    out: &std::path::Path,
    rows: &[Row],
    scene: &Scene,
    args: &AccuracyArgs,
    starts: usize,
    start_strain: f64,
    n: usize,
) -> anyhow::Result<()> {
    let f = |g: &dyn Fn(&Row) -> f64| ColumnData::F64(rows.iter().map(g).collect());
    let s = |g: &dyn Fn(&Row) -> String| ColumnData::Utf8(rows.iter().map(g).collect());
    let b = |g: &dyn Fn(&Row) -> bool| ColumnData::Bool(rows.iter().map(g).collect());
    let u = |g: &dyn Fn(&Row) -> u64| ColumnData::U64(rows.iter().map(g).collect());
    let mut t = Table::new();
    t.push(
        ColumnSpec::new("variant", "", "integrator-solver label"),
        s(&|r| r.variant.clone()),
    )
    .push(
        ColumnSpec::new("integrator", "", "euler or implicit"),
        s(&|r| r.integrator.clone()),
    )
    .push(
        ColumnSpec::new("solver", "", "direct or cg"),
        s(&|r| r.solver.clone()),
    )
    .push(
        ColumnSpec::new("cg_tol", "1", "CG relative residual (0 for direct)"),
        f(&|r| r.cg_tol),
    )
    .push(ColumnSpec::new("dt", "b/k", "time step"), f(&|r| r.dt))
    .push(
        ColumnSpec::new(
            "status",
            "",
            "reference, ok, diverged or refused: stability bound",
        ),
        s(&|r| r.status.clone()),
    )
    .push(
        ColumnSpec::new(
            "error",
            "",
            "why the run has no result (empty when measured)",
        ),
        s(&|r| r.error.clone()),
    )
    .push(
        ColumnSpec::new("reference", "", "the reference run"),
        b(&|r| r.reference),
    )
    .push(
        ColumnSpec::new(
            "measured",
            "",
            "false: refused or diverged; its numeric columns are 0",
        ),
        b(&|r| r.measured),
    )
    .push(
        ColumnSpec::new("samples", "1", "samples in the window"),
        u(&|r| r.samples),
    )
    .push(
        ColumnSpec::new("steps", "1", "steps taken"),
        u(&|r| r.steps),
    )
    .push(
        ColumnSpec::new("wall_seconds", "s", "wall time of the run"),
        f(&|r| r.wall),
    )
    .push(
        ColumnSpec::new("wall_per_strain", "s", "wall seconds per unit strain"),
        f(&|r| r.wall_per_strain),
    )
    .push(
        ColumnSpec::new("steps_per_strain", "1", "steps per unit strain"),
        f(&|r| r.steps_per_strain),
    );
    for (k, (name, unit, doc)) in OBSERVABLES.iter().enumerate() {
        t.push(
            ColumnSpec::owned(*name, *unit, format!("time average of {doc}")),
            f(&|r| r.mean[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_err"),
                *unit,
                format!("statistical error of {name} (blocking)"),
            ),
            f(&|r| r.err[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_rel"),
                "1",
                format!("({name} − reference)/|reference|"),
            ),
            f(&|r| r.rel[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_rel_err"),
                "1",
                format!("combined statistical error of {name}_rel (reference row: its own)"),
            ),
            f(&|r| r.rel_err[k]),
        )
        .push(
            ColumnSpec::owned(
                format!("{name}_below_noise"),
                "",
                format!("|{name}_rel| < 2·{name}_rel_err"),
            ),
            b(&|r| r.below_noise[k]),
        );
    }
    t.push(
        ColumnSpec::new("traj_max_disp", "r_s", "max over bubbles of the minimum-image displacement from the reference after traj_strain"),
        f(&|r| r.traj),
    )
    .push(ColumnSpec::new("traj_measured", "", "the run reached traj_strain"), b(&|r| r.traj_measured));
    t.meta(
        "durian.scene",
        scene
            .clone()
            .resolve()
            .map(|r| r.canonical_json())
            .unwrap_or_default(),
    )
    .meta(
        "durian.units",
        "length: small radius r_s; time: b/k; stress: k (2D); wall: s",
    )
    .meta("durian.accuracy.window", args.window.to_string())
    .meta("durian.accuracy.transient", args.transient.to_string())
    .meta("durian.accuracy.traj_strain", args.trajectory.to_string())
    .meta("durian.accuracy.start_strain", start_strain.to_string())
    .meta("durian.accuracy.starts", starts.to_string())
    .meta("durian.accuracy.n", n.to_string());
    write_table(&out.join("accuracy.parquet"), &t)
        .with_context(|| format!("writing {}/accuracy.parquet", out.display()))?;
    write_atomic(
        &out.join("accuracy.txt"),
        table_text(rows, args, starts).as_bytes(),
    )?;
    Ok(())
}

fn table_text(rows: &[Row], args: &AccuracyArgs, starts: usize) -> String {
    let mut s = format!(
        "{starts} start(s), window {} strain each, trajectory after {} strain; rel = (run − reference)/|reference| ± combined error; * = below noise (< 2σ)\n",
        args.window, args.trajectory
    );
    s += &format!(
        "{:<18} {:>6} {:>10} {:>10} {:>22} {:>22} {:>22} {:>10}  status\n",
        "variant",
        "dt",
        "s/strain",
        "steps/str",
        "rel <sxy_e>",
        "rel <sxy_v>",
        "rel <p_e>",
        "traj r_s"
    );
    for r in rows {
        let cell = |k: usize| {
            if r.measured {
                format!(
                    "{:+.2e}±{:.1e}{}",
                    r.rel[k],
                    r.rel_err[k],
                    if r.below_noise[k] { "*" } else { " " }
                )
            } else {
                "—".into()
            }
        };
        let traj = if r.traj_measured {
            format!("{:.2e}", r.traj)
        } else {
            "—".into()
        };
        s += &format!(
            "{:<18} {:>6} {:>10.3} {:>10.0} {:>22} {:>22} {:>22} {:>10}  {}{}\n",
            r.variant,
            r.dt,
            r.wall_per_strain,
            r.steps_per_strain,
            cell(0),
            cell(1),
            cell(2),
            traj,
            r.status,
            if r.error.is_empty() || r.status.starts_with("refused") {
                String::new()
            } else {
                format!(": {}", r.error)
            }
        );
    }
    s
}

fn print_table(rows: &[Row], args: &AccuracyArgs, starts: usize) {
    // Only a closed pipe or a full disk can fail here; the tables are already written.
    if let Err(e) = crate::print_out(&table_text(rows, args, starts)) {
        eprintln!("warning: printing the table: {e}");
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
        assert!(parse_dts("0.1,-0.2").unwrap_err().0.contains("--dts"));
        assert!(parse_dts("0.1,x").is_err());
    }
}
