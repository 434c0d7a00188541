//! One start of the study: its transient, the reference and every (variant, Δt) run, each
//! compared with the reference into a [`Row`].

use super::{AccuracyError, Progress, Study, Variant};
use durian_collect::stats::estimate;
use durian_core::geometry::LeesEdwardsBox;
use durian_core::{Configuration, Scene, SimError, Simulation};
use std::time::Instant;

/// What one compared run produced.
pub(super) struct Outcome {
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
    progress: &dyn Progress,
) -> Result<Outcome, AccuracyError> {
    let mut sim = Simulation::from_configuration(scene, start).map_err(AccuracyError::of_sim)?;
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
            progress.message(&format!("strain {:.3}", sim.strain()));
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
pub(super) const OBSERVABLES: [(&str, &str, &str); 3] = [
    ("sxy_e", "k", "elastic shear stress σᵉxy"),
    ("sxy_v", "k", "viscous shear stress σᵛxy"),
    ("pressure_e", "k", "elastic pressure"),
];

/// One row of the accuracy table.
#[derive(Clone, Debug, Default)]
pub struct Row {
    /// Variant label.
    pub variant: String,
    /// Integrator name.
    pub integrator: String,
    /// Solver name.
    pub solver: String,
    /// CG tolerance (0 for direct).
    pub cg_tol: f64,
    /// Time step (b/k).
    pub dt: f64,
    /// reference, ok, diverged or refused: stability bound.
    pub status: String,
    /// Why the run has no result (empty when measured).
    pub error: String,
    /// Whether this is the reference run.
    pub reference: bool,
    /// False when refused or diverged (numeric fields 0).
    pub measured: bool,
    /// Samples in the window.
    pub samples: u64,
    /// Steps taken.
    pub steps: u64,
    /// Wall seconds.
    pub wall: f64,
    /// Wall seconds per unit strain.
    pub wall_per_strain: f64,
    /// Steps per unit strain.
    pub steps_per_strain: f64,
    /// Time averages of σᵉxy, σᵛxy, pᵉ.
    pub mean: [f64; 3],
    /// Their blocking errors.
    pub err: [f64; 3],
    /// (run − reference)/|reference|.
    pub rel: [f64; 3],
    /// Combined error of `rel` (reference: its own).
    pub rel_err: [f64; 3],
    /// |rel| < 2·rel_err.
    pub below_noise: [bool; 3],
    /// Largest displacement from the reference after the trajectory strain (r_s).
    pub traj: f64,
    /// Whether the run reached the trajectory strain.
    pub traj_measured: bool,
}

impl Study {
    fn traj_steps(&self, v: &Variant, dt: f64) -> u64 {
        if v.integrator.is_adaptive() {
            return TRAJ_BY_STRAIN;
        }
        (self.settings.trajectory / (self.scene.shear_rate * dt)).round() as u64
    }

    /// Runs one start (seed `scene.seed + index`): transient, reference, every variant.
    /// Returns the rows and the start's (strain, bubble count) for the table's metadata.
    pub(super) fn map_start(
        &self,
        index: u64,
        progress: &dyn Progress,
    ) -> Result<(Vec<Row>, f64, usize), AccuracyError> {
        let args = &self.settings;
        if std::env::var("DURIAN_ACCURACY_FAULT").ok().as_deref()
            == Some(&format!("fail-start={index}"))
        {
            return Err(AccuracyError::Failed(format!(
                "start {index} failed (fault hook DURIAN_ACCURACY_FAULT)"
            )));
        }
        let mut scene = self.scene.clone();
        scene.seed = scene.seed.wrapping_add(index);
        let resolved = scene
            .resolve()
            .map_err(|e| AccuracyError::Input(format!("seed {}: {e}", scene.seed)))?;
        // The common start: the scene's own integrator, solver and Δt over the transient.
        let mut sim = Simulation::new(&resolved).map_err(AccuracyError::of_sim)?;
        let steps = (args.transient / (scene.shear_rate * resolved.dt)).round() as u64;
        let mut done = 0;
        while done < steps {
            let k = (steps - done).min(1024);
            sim.advance(k).map_err(|e| {
                AccuracyError::Failed(format!("transient of seed {} diverged: {e}", scene.seed))
            })?;
            done += k;
        }
        let start = sim.configuration();
        let name = if index == 0 {
            "start.json".to_string()
        } else {
            format!("start_seed{}.json", scene.seed)
        };
        let out = &self.settings.out;
        start
            .save(&out.join(&name))
            .map_err(|e| AccuracyError::Failed(format!("writing {}/{name}: {e}", out.display())))?;
        progress.run_done();

        let reference = Variant::reference();
        let dt_ref = self.settings.dts[0];
        let ref_out = run_one(
            &self.run_scene(&reference, dt_ref),
            &start,
            self.traj_steps(&reference, dt_ref),
            args.trajectory,
            progress,
        )?;
        if let Some(e) = &ref_out.error {
            return Err(AccuracyError::Failed(format!(
                "the reference run (euler-direct, dt {dt_ref}, seed {}) failed: {e}",
                scene.seed
            )));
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
        progress.run_done();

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
        for v in &self.settings.variants {
            for (d, &dt) in self.settings.dts.iter().enumerate() {
                if v.integrator.is_adaptive() && d > 0 {
                    // One run per tolerance: its steps choose themselves.
                    progress.run_done();
                    continue;
                }
                if self.refused(v, dt) {
                    rows.push(make_row(v, dt, None, false));
                } else if *v == reference && dt == dt_ref {
                    // Identical to the reference (a job is deterministic): one run, one row.
                    progress.run_done();
                    continue;
                } else {
                    let o = run_one(
                        &self.run_scene(v, dt),
                        &start,
                        self.traj_steps(v, dt),
                        args.trajectory,
                        progress,
                    )?;
                    rows.push(make_row(v, dt, Some(&o), false));
                }
                progress.run_done();
            }
        }
        Ok((rows, start.strain, start.x.len()))
    }
}
