//! Validation: every key against its range from the table ([`super::keys`]), then the rules
//! that relate keys to each other (and the step-count limit).

use super::{Integrator, Scene, SceneError, SolverKind};

/// Most steps a scene may ask for: 10¹² steps are decades of CPU time at any N, so a scene
/// beyond it (γ̇ = 10⁻³²⁰ is inside `shear_rate`'s range) is a mistake, refused before it hangs.
pub const MAX_STEPS: f64 = 1e12;

/// A number as a person reads it in a message: `1e300`, not 301 digits.
pub(super) fn short(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-5..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn check(key: &'static str, v: f64, ok: bool, allowed: &str) -> Result<(), SceneError> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(SceneError::OutOfRange {
            key,
            value: short(v),
            allowed: allowed.to_string(),
        })
    }
}

impl Scene {
    /// Checks every key against its range in the table, then the keys against each other.
    pub fn validate(&self) -> Result<(), SceneError> {
        self.check_ranges()?;
        match (self.shear_rate == 0.0, self.duration) {
            (true, None) => {
                return Err(SceneError::Contradiction(
                    "`shear_rate` = 0 needs `duration` (time to relax, b/k units)".into(),
                ))
            }
            (false, Some(_)) => return Err(SceneError::Contradiction(
                "`duration` is only for `shear_rate` = 0; with shear the run length is `strain`"
                    .into(),
            )),
            _ => {}
        }
        check(
            "sample_strain",
            self.sample_strain,
            self.sample_strain > 0.0 && self.sample_strain <= self.strain,
            "(0, strain]",
        )?;
        check(
            "max_overlap",
            self.max_overlap,
            self.max_overlap > 0.0 && self.max_overlap <= 2.0 * self.radius_ratio,
            "(0, 2·radius_ratio]",
        )?;
        let span = if self.shear_rate > 0.0 {
            self.strain
        } else {
            f64::INFINITY
        };
        for (key, v) in [
            ("corr_every", self.corr_every),
            ("dv_every", self.dv_every),
            ("snapshot_every", self.snapshot_every),
        ] {
            if let Some(v) = v {
                if self.shear_rate == 0.0 {
                    return Err(SceneError::Contradiction(format!(
                        "`{key}` is a strain interval, but `shear_rate` = 0"
                    )));
                }
                check(key, v, v > 0.0 && v <= span, "(0, strain]")?;
            }
        }
        check(
            "dv_min",
            self.dv_min,
            self.dv_min > 0.0 && self.dv_min < self.dv_max,
            "(0, dv_max)",
        )?;
        check(
            "dv_max",
            self.dv_max,
            self.dv_max > self.dv_min
                && self.dv_max <= 1e6
                && (self.dv_max / self.dv_min).log10() <= 30.0,
            "(dv_min, 1e6], at most 30 decades",
        )?;
        if self.cg_tol.is_some() && self.solver != SolverKind::Cg {
            return Err(SceneError::Contradiction(
                "`cg_tol` is given but `solver` is not \"cg\"; drop it or set solver = \"cg\""
                    .into(),
            ));
        }
        if let Some(from) = self.observe_from {
            if self.corr_every.is_none() && self.dv_every.is_none() {
                return Err(SceneError::Contradiction(
                    "`observe_from` is given but neither `corr_every` nor `dv_every`; drop it or \
                     switch a measurement on"
                        .into(),
                ));
            }
            check(
                "observe_from",
                from,
                from >= 0.0 && from < self.strain,
                "[0, strain)",
            )?;
        }
        for (key, v) in [("dt_tol", self.dt_tol), ("dt_max", self.dt_max)] {
            if v.is_some() && !self.chosen_integrator().is_adaptive() {
                return Err(SceneError::Contradiction(format!(
                    "`{key}` is given but the integrator is not adaptive ({}); drop it or set integrator = \"rkc\" (or \"adaptive_implicit\")",
                    match self.integrator {
                        Integrator::Auto => "\"auto\" picks euler for this scene",
                        _ => "integrator is not rkc or adaptive_implicit",
                    }
                )));
            }
        }
        if let Some(dt) = self.dt {
            if self.chosen_integrator() == Integrator::Euler && !self.force {
                let bound = self.euler_dt_bound();
                if dt * self.k / self.b > bound {
                    return Err(SceneError::OutOfRange {
                        key: "dt",
                        value: format!("{dt}"),
                        allowed: format!(
                            "(0, {}] for forward Euler with {:?} dissipation (stability bound); \
                             use integrator = \"implicit\" or force = true",
                            bound * self.b / self.k,
                            self.dissipation
                        ),
                    });
                }
            }
        }
        self.check_step_count()
    }

    /// Refuses a run longer than [`MAX_STEPS`], naming the key that makes it long: `dt` when
    /// given, else `shear_rate` (sheared) or `duration`. Computed in floating point, where an
    /// overflow is infinity and refused, never a wrapped integer.
    fn check_step_count(&self) -> Result<(), SceneError> {
        let dt = self.time_step();
        let (end, what) = match self.duration {
            Some(d) if self.shear_rate == 0.0 => {
                (d, format!("duration / dt = {} / {}", short(d), short(dt)))
            }
            _ => (
                self.strain / self.shear_rate,
                format!(
                    "strain / (shear_rate · dt) = {} / ({} · {})",
                    short(self.strain),
                    short(self.shear_rate),
                    short(dt)
                ),
            ),
        };
        let steps = end / dt;
        if steps <= MAX_STEPS {
            return Ok(());
        }
        let (key, value) = match (self.dt, self.shear_rate > 0.0) {
            (Some(dt), _) => ("dt", dt),
            (None, true) => ("shear_rate", self.shear_rate),
            (None, false) => ("duration", end),
        };
        Err(SceneError::OutOfRange {
            key,
            value: short(value),
            allowed: format!(
                "a run of at most {MAX_STEPS:e} steps; {what} = {} steps",
                short(steps)
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_beyond_the_step_limit_are_refused_naming_the_key() {
        // Once a hang: 18446744073709551615 steps in `sweep plan`, `durian run` never ending.
        let e = Scene::from_toml_str("shear_rate = 1e-320\n").unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                e,
                SceneError::OutOfRange {
                    key: "shear_rate",
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("at most 1e12 steps") && msg.contains("= inf steps"),
            "{msg}"
        );
        let e = Scene::from_toml_str("shear_rate = 1e-9\nstrain = 1e6\ndt = 0.5\n").unwrap_err();
        assert!(matches!(e, SceneError::OutOfRange { key: "dt", .. }), "{e}");
        assert!(e.to_string().contains("= 2e15 steps"), "{e}");
        let e = Scene::from_toml_str("shear_rate = 0\nduration = 1e9\ndt = 1e-4\n").unwrap_err();
        assert!(matches!(e, SceneError::OutOfRange { key: "dt", .. }), "{e}");
        // 10^12 steps exactly is allowed; a long but reachable run is too.
        assert!(Scene::from_toml_str("shear_rate = 1e-6\nstrain = 1e6\n").is_ok());
        assert!(Scene::from_toml_str("shear_rate = 1e-7\nstrain = 10\n").is_ok());
    }

    #[test]
    fn big_values_print_short_in_messages() {
        let e = Scene::from_toml_str("k = 1e300\n").unwrap_err().to_string();
        assert!(e.contains("`k` = 1e300 is out of range"), "{e}");
    }
}
