//! Resolution: the Δt rules (defaults, stability bounds), the drag law, and the derived quantities
//! (bubble counts, the box fine-tuned to exact φ) of a [`ResolvedScene`].

use super::{Dissipation, Init, Integrator, Scene, SceneError, SolverKind};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Forward Euler's largest allowed Δt·k/b for the full model: the linear bound is 2, and dense
/// sheared packings were measured to blow up from 1.3 (shared/SOLVER-NOTES.md).
pub const EULER_DT_MAX_DURIAN: f64 = 1.0;
/// Forward Euler's largest allowed Δt·k/b for mean field: a bubble with z contacts has stiffness
/// up to ~2zk against drag b, so z = 6–8 gives a linear bound near 0.15–0.25.
pub const EULER_DT_MAX_MEAN_FIELD: f64 = 0.15;

/// Default Δt·k/b of the full model (forward Euler, Durian drag) at low shear rates: its
/// stability bound. The accuracy map (docs/accuracy.md) found its systematic error
/// in ⟨σᵉxy⟩ within 1 % of Δt = 0.1 at φ = 0.80, 0.8424 and 0.87 (γ̇ = 1e-3, ±0.5 %).
pub const DEFAULT_DT_DURIAN: f64 = 1.0;
/// Default Δt·k/b where no accuracy map was made (mean field, overlap drag): a tenth of the
/// relaxation time, inside both stability bounds.
pub const DEFAULT_DT_UNMAPPED: f64 = 0.1;
/// Largest default strain per step: at γ̇ = 0.1 a step of 2 % strain shifted ⟨σᵉxy⟩ by 4 % and
/// 5 % diverged, while 0.1 % agreed with 0.2 % within noise (docs/accuracy.md).
pub const DEFAULT_STRAIN_PER_STEP: f64 = 1e-3;
/// Default `observe_from`: the strain the averages drop by default (collect's transient), or
/// half the run when it is shorter than twice that.
pub const DEFAULT_OBSERVE_FROM: f64 = 1.5;

/// Default `dt_tol` of `adaptive_implicit` (fraction of the RMS overlap per step).
pub const DEFAULT_DT_TOL: f64 = 0.1;
/// Default `dt_tol` of `rkc`: the tolerance whose averages the accuracy map checked against
/// forward Euler at 1 % (docs/accuracy.md).
pub const DEFAULT_DT_TOL_RKC: f64 = 0.3;
/// Highest shear rate at which `integrator = "auto"` picks `rkc` (k/b units): above it the
/// 10⁻³-strain cap keeps steps short and `rkc`'s two solves per step lose to forward Euler.
pub const RKC_RATE_MAX: f64 = 1e-5;
/// Lowest shear rate at which `integrator = "auto"` picks `rkc` at every φ ≥ [`RKC_PHI_MIN`]:
/// the lowest rate its 12-start 1 % maps reached (3.162·10⁻⁶, docs/accuracy.md).
pub const RKC_RATE_MIN: f64 = 3e-6;
/// Lowest packing fraction at which `integrator = "auto"` picks `rkc`: below jamming contact
/// events every few b/k hold its steps near forward Euler's, and each stage costs more.
pub const RKC_PHI_MIN: f64 = 0.84;
/// Lowest shear rate at which `auto` picks `rkc` for φ ≥ [`RKC_SLOWEST_PHI_MIN`]: at 10⁻⁶ three
/// 20-strain rkc/Euler pairs at φ = 0.85, 0.865, 0.87 agree to −0.6 ± 0.7 % (⟨σᵉxy⟩) and
/// −0.04 ± 0.27 % (⟨pᵉ⟩); nearer jamming (φ = 0.8424) the evidence resolves only ±2 %.
pub const RKC_SLOWEST_RATE: f64 = 1e-6;
/// Lowest packing fraction at which `auto` picks `rkc` below [`RKC_RATE_MIN`].
pub const RKC_SLOWEST_PHI_MIN: f64 = 0.85;
/// Default `dt_max` of the adaptive integrator without shear (b/k).
pub const DEFAULT_DT_MAX_UNSHEARED: f64 = 1e6;

impl Scene {
    /// The drag coefficient of a contact with overlap δ under this scene's dissipation model:
    /// b (Durian), 0 (mean field: its drag acts on the background fluid), b·(δ/δ₀)^α (overlap).
    pub fn drag_law(&self) -> impl Fn(f64) -> f64 + Copy {
        let (b, alpha, d0, dissipation) = (
            self.b,
            self.drag_exponent,
            self.drag_overlap_ref,
            self.dissipation,
        );
        move |delta: f64| match dissipation {
            Dissipation::Durian => b,
            Dissipation::MeanField => 0.0,
            Dissipation::Overlap => b * (delta / d0).powf(alpha),
        }
    }

    /// Forward Euler's stability bound on Δt·k/b for this scene's dissipation model.
    pub fn euler_dt_bound(&self) -> f64 {
        match self.dissipation {
            // The overlap drag is weaker than b below δ₀, which stiffens the explicit step.
            Dissipation::Durian | Dissipation::Overlap => EULER_DT_MAX_DURIAN,
            Dissipation::MeanField => EULER_DT_MAX_MEAN_FIELD,
        }
    }

    /// The integrator that runs: `integrator` unless it is `auto`, whose rule is in
    /// [`Integrator::Auto`].
    pub fn chosen_integrator(&self) -> Integrator {
        if self.integrator != Integrator::Auto {
            return self.integrator;
        }
        let rkc = self.dissipation == Dissipation::Durian
            && self.solver == SolverKind::Direct
            && self.dt.is_none()
            && self.shear_rate <= RKC_RATE_MAX * (1.0 + 1e-9)
            && ((self.shear_rate >= RKC_RATE_MIN * (1.0 - 1e-9) && self.phi >= RKC_PHI_MIN)
                || (self.shear_rate >= RKC_SLOWEST_RATE * (1.0 - 1e-9)
                    && self.phi >= RKC_SLOWEST_PHI_MIN));
        if rkc {
            Integrator::Rkc
        } else {
            Integrator::Euler
        }
    }

    /// Default `dt_tol` of an adaptive integrator.
    pub fn default_dt_tol(integrator: Integrator) -> f64 {
        match integrator {
            Integrator::Rkc => DEFAULT_DT_TOL_RKC,
            _ => DEFAULT_DT_TOL,
        }
    }

    /// The time step: `dt` if given, else the integrator's default in b/k units. `dt` is in the
    /// same time units as `duration` and 1/`shear_rate`, so resolving twice changes nothing.
    pub fn time_step(&self) -> f64 {
        self.dt.unwrap_or_else(|| {
            // `chosen_integrator` never returns `Auto`; it sits with Euler only so the match is
            // exhaustive.
            let relax = match (self.chosen_integrator(), self.dissipation) {
                (Integrator::Euler | Integrator::Auto, Dissipation::Durian) => DEFAULT_DT_DURIAN,
                (Integrator::Euler | Integrator::Auto, _) => DEFAULT_DT_UNMAPPED,
                (Integrator::Implicit | Integrator::AdaptiveImplicit | Integrator::Rkc, _) => {
                    DEFAULT_DT_DURIAN
                }
            } * self.b
                / self.k;
            if self.shear_rate > 0.0 {
                relax.min(DEFAULT_STRAIN_PER_STEP / self.shear_rate)
            } else {
                relax
            }
        })
    }

    /// The adaptive integrator's longest step: `dt_max`, else 10⁻³ strain per step.
    pub fn adaptive_dt_max(&self) -> f64 {
        self.dt_max.unwrap_or(if self.shear_rate > 0.0 {
            DEFAULT_STRAIN_PER_STEP / self.shear_rate
        } else {
            DEFAULT_DT_MAX_UNSHEARED * self.b / self.k
        })
    }

    /// Writes the defaults that depend on other keys (`dt`, `cg_tol`) into the scene, so the
    /// resolved scene (and the job id hashed from it) says what was run.
    pub fn make_defaults_explicit(&mut self) {
        // First: the time step's default depends on the integrator, and the rule on `dt`.
        self.integrator = self.chosen_integrator();
        self.dt = Some(self.time_step());
        if self.integrator.is_adaptive() {
            self.dt_tol = Some(self.dt_tol.unwrap_or(Self::default_dt_tol(self.integrator)));
            self.dt_max = Some(self.adaptive_dt_max());
        }
        if self.solver == SolverKind::Cg && self.cg_tol.is_none() {
            self.cg_tol = Some(1e-10);
        }
        if self.corr_every.is_some() || self.dv_every.is_some() {
            let short = 0.5 * self.strain;
            self.observe_from = Some(self.observe_from.unwrap_or(DEFAULT_OBSERVE_FROM.min(short)));
        }
    }

    /// Resolves derived quantities: bubble counts, the box fine-tuned to exact φ, the time step;
    /// refuses a job whose arrays would not fit in [`MAX_JOB_BYTES`](super::MAX_JOB_BYTES).
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        self.validate()?;
        let r_small = 1.0;
        let r_large = self.radius_ratio;
        let area_mean = std::f64::consts::PI
            * (self.small_fraction * r_small * r_small
                + (1.0 - self.small_fraction) * r_large * r_large);
        let n = match self.n {
            Some(n) => n,
            None => {
                let n =
                    (self.phi * self.box_size * self.box_size * self.aspect / area_mean).round();
                if n < 2.0 {
                    return Err(SceneError::OutOfRange {
                        key: "box_size",
                        value: format!("{}", self.box_size),
                        allowed: format!(
                            "large enough to hold at least 2 bubbles at phi = {} (got {n})",
                            self.phi
                        ),
                    });
                }
                if n > 1e7 {
                    return Err(SceneError::OutOfRange {
                        key: "box_size",
                        value: format!("{}", self.box_size),
                        allowed: "at most 10^7 bubbles".into(),
                    });
                }
                n as u64
            }
        };
        let mut n_small = ((n as f64) * self.small_fraction).round() as u64;
        let mut n_large = n - n_small;
        let bubble_area = std::f64::consts::PI
            * (n_small as f64 * r_small * r_small + n_large as f64 * r_large * r_large);
        let mut lx = (bubble_area / (self.phi * self.aspect)).sqrt();
        let mut ly = lx * self.aspect;
        if let Init::File(path) = &self.init {
            // The file fixes N, the radii and the box; the scene must agree on φ.
            let c =
                crate::config::Configuration::load(std::path::Path::new(path)).map_err(|e| {
                    SceneError::BadValue {
                        key: "init".into(),
                        detail: format!(": {e}"),
                    }
                })?;
            let phi = c.phi();
            if (phi - self.phi).abs() > 1e-6 * self.phi {
                return Err(SceneError::Contradiction {
                    keys: vec!["phi", "init"],
                    text: format!(
                        "`phi` = {} but the configuration `init` = {path} has phi = {phi:.9}; set phi to that",
                        self.phi
                    ),
                });
            }
            n_small = c.r.iter().filter(|r| (**r - r_small).abs() < 1e-12).count() as u64;
            n_large = c.r.len() as u64 - n_small;
            lx = c.lx;
            ly = c.ly;
        }
        let n = n_small + n_large;
        let min_box = 4.0 * r_large;
        if lx <= min_box || ly <= min_box {
            return Err(SceneError::OutOfRange {
                key: "phi",
                value: format!("{}", self.phi),
                allowed: format!(
                    "small enough that the box ({lx:.3} x {ly:.3}) exceeds four large radii ({min_box}); \
                     add bubbles (`n`, `box_size`) or lower `phi`"
                ),
            });
        }
        if self.corr_every.is_some() && (self.corr_lane_width > lx || self.corr_bin > ly / 2.0) {
            return Err(SceneError::OutOfRange {
                key: "corr_lane_width",
                value: format!("{} (corr_bin {})", self.corr_lane_width, self.corr_bin),
                allowed: format!(
                    "corr_lane_width <= lx = {lx:.3} and corr_bin <= ly/2 = {:.3}",
                    ly / 2.0
                ),
            });
        }
        let n_key = match (&self.init, self.n) {
            (Init::File(_), _) => "init",
            (Init::Random, Some(_)) => "n",
            (Init::Random, None) => "box_size",
        };
        self.check_memory(n as usize, lx, ly, n_key)?;
        let dt = self.time_step();
        let mut scene = self.clone();
        scene.n = Some(n);
        scene.make_defaults_explicit();
        Ok(ResolvedScene {
            scene,
            n_small: n_small as usize,
            n_large: n_large as usize,
            lx,
            ly,
            r_small,
            r_large,
            dt,
        })
    }
}

/// A validated scene with every derived quantity fixed; the input of a [`crate::Simulation`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedScene {
    /// The scene with defaults filled in (`n`, `dt`, `cg_tol` made explicit).
    pub scene: Scene,
    /// Number of small bubbles.
    pub n_small: usize,
    /// Number of large bubbles.
    pub n_large: usize,
    /// Box width along the gradient direction x (small radii), fine-tuned for exact φ.
    pub lx: f64,
    /// Box height along the flow direction y (small radii).
    pub ly: f64,
    /// Small radius (the length unit, 1).
    pub r_small: f64,
    /// Large radius.
    pub r_large: f64,
    /// Time step in b/k units.
    pub dt: f64,
}

impl ResolvedScene {
    /// Total number of bubbles.
    pub fn n(&self) -> usize {
        self.n_small + self.n_large
    }

    /// Refuses a job whose arrays would need more than
    /// [`MAX_JOB_BYTES`](super::MAX_JOB_BYTES), as [`Scene::resolve`] does; for a resolved
    /// scene built another way (a [`crate::Simulation`] checks it before it allocates).
    pub fn check_memory(&self) -> Result<(), SceneError> {
        self.scene.check_memory(self.n(), self.lx, self.ly, "n")
    }

    /// The bytes of the arrays this job sizes (bubbles, samples, C(y) bins and lanes, Δv bins,
    /// pending snapshots), the count [`Self::check_memory`] bounds: what a checkpoint's reader
    /// may expect at most, times the JSON overhead.
    pub fn memory_bytes(&self) -> f64 {
        self.scene.memory_bytes(self.n(), self.lx, self.ly)
    }

    /// Configuration snapshots the job will write (one file each; 0 without `snapshot_every`).
    pub fn planned_snapshots(&self) -> u64 {
        match self.scene.snapshot_every {
            Some(every) if self.scene.shear_rate > 0.0 => {
                ((self.scene.strain / every).floor() + 1.0).min(super::MAX_SNAPSHOTS as f64) as u64
            }
            _ => 0,
        }
    }

    /// Whether the job ends by strain (sheared) or by time (γ̇ = 0).
    pub fn end_time(&self) -> f64 {
        match self.scene.duration {
            Some(d) => d,
            None => self.scene.strain / self.scene.shear_rate,
        }
    }

    /// The flat JSON written as `scene.json`: every scene key resolved, plus derived quantities.
    pub fn to_flat_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.scene).expect("scene serializes");
        let map = v.as_object_mut().expect("scene is an object");
        map.insert("n_small".into(), self.n_small.into());
        map.insert("n_large".into(), self.n_large.into());
        map.insert("lx".into(), self.lx.into());
        map.insert("ly".into(), self.ly.into());
        v
    }

    /// Canonical text of the physical content: equal scenes give equal text (a job's identity).
    pub fn canonical_json(&self) -> String {
        // serde_json maps are BTreeMaps here (no preserve_order), so keys come out sorted.
        serde_json::to_string(&self.to_flat_json()).expect("scene serializes")
    }
}

impl fmt::Display for ResolvedScene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "phi={} N={} box={:.4}x{:.4} shear_rate={:e} {:?}/{:?}/{:?} dt={}",
            self.scene.phi,
            self.n(),
            self.lx,
            self.ly,
            self.scene.shear_rate,
            self.scene.dissipation,
            self.scene.integrator,
            self.scene.solver,
            self.dt
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_picks_rkc_only_inside_the_mapped_region() {
        let at = |f: &dyn Fn(&mut Scene)| {
            let mut s = Scene {
                phi: 0.87,
                shear_rate: 5e-6,
                ..Scene::default()
            };
            f(&mut s);
            s.chosen_integrator()
        };
        assert_eq!(at(&|_| {}), Integrator::Rkc);
        assert_eq!(at(&|s| s.phi = RKC_PHI_MIN), Integrator::Rkc);
        assert_eq!(at(&|s| s.shear_rate = RKC_RATE_MAX), Integrator::Rkc);
        assert_eq!(at(&|s| s.shear_rate = RKC_RATE_MIN), Integrator::Rkc);
        assert_eq!(at(&|s| s.shear_rate = 3.162e-6), Integrator::Rkc);
        // Each condition of the rule on its own turns it off.
        assert_eq!(at(&|s| s.phi = 0.839), Integrator::Euler);
        assert_eq!(at(&|s| s.shear_rate = 1.01e-5), Integrator::Euler);
        assert_eq!(at(&|s| s.shear_rate = 0.0), Integrator::Euler);
        // Below 3·10⁻⁶ only from φ = 0.85, and not below 10⁻⁶.
        assert_eq!(at(&|s| s.shear_rate = 1e-6), Integrator::Rkc);
        assert_eq!(at(&|s| s.shear_rate = 2.9e-6), Integrator::Rkc);
        let slow = |phi: f64, rate: f64| {
            at(&|s| {
                s.phi = phi;
                s.shear_rate = rate;
            })
        };
        assert_eq!(slow(RKC_SLOWEST_PHI_MIN, 1e-6), Integrator::Rkc);
        assert_eq!(slow(0.8424, 1e-6), Integrator::Euler);
        assert_eq!(slow(0.8424, 2.9e-6), Integrator::Euler);
        assert_eq!(slow(0.8424, 3.162e-6), Integrator::Rkc);
        assert_eq!(slow(0.87, 0.99e-6), Integrator::Euler);
        assert_eq!(slow(0.87, 5e-7), Integrator::Euler);
        assert_eq!(at(&|s| s.dt = Some(0.5)), Integrator::Euler);
        assert_eq!(at(&|s| s.solver = SolverKind::Cg), Integrator::Euler);
        assert_eq!(
            at(&|s| s.dissipation = Dissipation::MeanField),
            Integrator::Euler
        );
        assert_eq!(
            at(&|s| s.dissipation = Dissipation::Overlap),
            Integrator::Euler
        );
        // A named integrator is never overridden.
        assert_eq!(at(&|s| s.integrator = Integrator::Euler), Integrator::Euler);
        assert_eq!(
            at(&|s| s.integrator = Integrator::Implicit),
            Integrator::Implicit
        );
        // Resolution writes what runs, with rkc's own tolerance, so the id says it.
        let r = Scene {
            phi: 0.87,
            shear_rate: 5e-6,
            ..Scene::default()
        }
        .resolve()
        .unwrap();
        assert_eq!(r.scene.integrator, Integrator::Rkc);
        assert_eq!(r.scene.dt_tol, Some(DEFAULT_DT_TOL_RKC));
        let e = Scene::default().resolve().unwrap();
        assert_eq!(e.scene.integrator, Integrator::Euler);
        assert_eq!(e.scene.dt_tol, None);
    }

    #[test]
    fn dt_tol_without_an_adaptive_integrator_names_the_rule() {
        let s = Scene {
            phi: 0.80,
            shear_rate: 5e-6,
            dt_tol: Some(0.3),
            ..Scene::default()
        };
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("dt_tol") && err.contains("auto"), "{err}");
        let ok = Scene { phi: 0.87, ..s };
        assert!(ok.validate().is_ok());
    }

    #[test]
    fn default_time_step_is_the_stability_bound_capped_by_strain_per_step() {
        let at = |shear_rate: f64, dissipation: Dissipation, k: f64| {
            Scene {
                shear_rate,
                dissipation,
                k,
                ..Scene::default()
            }
            .time_step()
        };
        assert_eq!(at(1e-5, Dissipation::Durian, 1.0), 1.0);
        assert_eq!(at(0.0, Dissipation::Durian, 1.0), 1.0);
        // No φ dependence: below jamming (φ = 0.80) the map found Δt = 1 within 1 % as well.
        let unjammed = Scene {
            phi: 0.80,
            ..Scene::default()
        };
        assert_eq!(unjammed.time_step(), 1.0);
        assert_eq!(at(1e-1, Dissipation::Durian, 1.0), 1e-3 / 1e-1);
        // k = 4 makes the relaxation time b/k four times shorter.
        assert_eq!(at(1e-5, Dissipation::Durian, 4.0), 0.25);
        assert_eq!(at(1e-5, Dissipation::MeanField, 1.0), 0.1);
        assert_eq!(at(1e-5, Dissipation::Overlap, 1.0), 0.1);
        assert_eq!(at(1e-1, Dissipation::MeanField, 1.0), 1e-3 / 1e-1);
        // Every default passes validation: it never exceeds forward Euler's bound.
        for d in [
            Dissipation::Durian,
            Dissipation::MeanField,
            Dissipation::Overlap,
        ] {
            let mut s = Scene {
                dissipation: d,
                ..Scene::default()
            };
            s.make_defaults_explicit();
            assert!(s.validate().is_ok(), "{d:?}");
        }
    }
}
