//! Validation: every key against its range from the table ([`super::keys`]), then the rules
//! that relate keys to each other (and the step-count limit), and the memory limit a resolved
//! box is held to ([`MAX_JOB_BYTES`]).

use super::{Dissipation, Integrator, Scene, SceneError, SolverKind};

/// Most steps a scene may ask for: 10¹² steps are decades of CPU time at any N, so a scene
/// beyond it (γ̇ = 10⁻³²⁰ is inside `shear_rate`'s range) is a mistake, refused before it hangs.
pub const MAX_STEPS: f64 = 1e12;

/// Most configuration snapshots (`snapshots/snap_NNNNN.json`, one file each) a job may take.
pub const MAX_SNAPSHOTS: u64 = 100_000;

/// Most memory one job may ask for, in bytes: 4 GiB. Sweeps run several jobs side by side in
/// one process (and on nodes of a few GiB per core), and an allocation that fails aborts the
/// whole process, every co-running job with it; so a scene whose arrays (C(y) bins and lanes,
/// Δv histogram bins, the samples and pending snapshots it holds, its bubbles) would need more
/// is refused when it is resolved, naming the key, the memory it would need and the value that
/// fits. The figures per element (the constants below) count the array, its copy in a
/// checkpoint and that copy's JSON, so they are estimates of the peak, not of the minimum.
pub const MAX_JOB_BYTES: u64 = 4 << 30;

/// Bytes per bubble of the state and the step's workspace (positions, velocities, forces, the
/// Verlet and contact lists, the solver's factor) with contact drag (`durian`, `overlap`): a
/// lower bound, the peak RSS of `durian run` grew by 1.62 KB (φ = 0.80) and 1.82 KB (φ = 0.87)
/// a bubble from N = 10⁴ to 4·10⁴.
const BUBBLE_BYTES: f64 = 1536.0;
/// Bytes per bubble with `mean_field` drag (no velocity solve): measured 0.55 KB, N = 10⁴ to
/// 8·10⁴ at φ = 0.87.
const BUBBLE_BYTES_MEAN_FIELD: f64 = 512.0;
/// Bytes per time-series sample: the [`crate::Sample`] held (~150), its clone in a checkpoint
/// (~150), its JSON there (~470, measured in issue 29) and the adaptive step row; rounded up.
const SAMPLE_BYTES: f64 = 1024.0;
/// Bytes per C(y) bin: Σ and count (16), their clone in a checkpoint (16) and its JSON (≤ 32).
const CORR_BIN_BYTES: f64 = 64.0;
/// Bytes per C(y) lane: the two u32 scratch offsets per lane (not checkpointed).
const CORR_LANE_BYTES: f64 = 8.0;
/// Bytes per Δv histogram bin and component: a count, its checkpoint clone and JSON.
const DV_BIN_BYTES: f64 = 32.0;
/// Bytes per bubble of a pending snapshot (x, y, r, vx, vy: 40), its checkpoint clone (40) and
/// JSON (~100): snapshots are held until the next checkpoint writes them, so a job whose run is
/// shorter than a checkpoint interval holds all of them.
const SNAPSHOT_BUBBLE_BYTES: f64 = 192.0;

/// A size as a person reads it: MiB below 0.1 GiB, GiB above (e-notation when huge).
fn size(bytes: f64) -> String {
    let gib = bytes / (1u64 << 30) as f64;
    if !gib.is_finite() {
        format!("{gib} GiB")
    } else if gib < 0.1 {
        format!("{:.1} MiB", bytes / (1u64 << 20) as f64)
    } else if gib < 1e4 {
        format!("{gib:.1} GiB")
    } else {
        format!("{gib:.2e} GiB")
    }
}

/// A length as a person reads it: `75.123`, `7.071e16`.
fn dim(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v:.3}")
    } else {
        format!("{v:.3e}")
    }
}

/// A count as a person reads it: `3002`, `3.750e10`.
fn count_text(c: f64) -> String {
    if c.is_finite() && c < 1e8 {
        format!("{c:.0}")
    } else {
        format!("{c:.3e}")
    }
}

/// How the count of a [`Demand`] follows from its key, to say which value would fit.
enum Knob {
    /// count = numerator / key + offset: the key must be at least numerator / (count − offset).
    Divides { numerator: f64, offset: f64 },
    /// count = key: the key must be at most the count that fits.
    Is,
    /// Bounded by the key's own range; no hint.
    Fixed,
}

/// One array a job allocates, counted by [`Scene::check_memory`].
struct Demand {
    key: &'static str,
    value: String,
    /// What is counted and how: `C(y) bins 0.5·ly / corr_bin = 0.5·75 / 1e-9`.
    what: String,
    count: f64,
    /// Bytes per counted element.
    each: f64,
    knob: Knob,
    /// Whether the count grows with the box (C(y) bins and lanes), which `phi` and N set.
    with_box: bool,
}

impl Demand {
    fn bytes(&self) -> f64 {
        self.count * self.each
    }
}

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
                return Err(SceneError::Contradiction {
                    keys: vec!["shear_rate", "duration"],
                    text: "`shear_rate` = 0 needs `duration` (time to relax, b/k units)".into(),
                })
            }
            (false, Some(_)) => {
                return Err(SceneError::Contradiction {
                    keys: vec!["duration", "shear_rate"],
                    text: "`duration` is only for `shear_rate` = 0; with shear the run length is \
                           `strain`"
                        .into(),
                })
            }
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
                    return Err(SceneError::Contradiction {
                        keys: vec![key, "shear_rate"],
                        text: format!("`{key}` is a strain interval, but `shear_rate` = 0"),
                    });
                }
                check(key, v, v > 0.0 && v <= span, "(0, strain]")?;
            }
        }
        if let Some(every) = self.snapshot_every {
            // Each snapshot is a file: a count beyond this is a typo, not a measurement.
            let files = (self.strain / every).floor() + 1.0;
            if files > MAX_SNAPSHOTS as f64 {
                return Err(SceneError::OutOfRange {
                    key: "snapshot_every",
                    value: short(every),
                    allowed: format!(
                        "(0, strain], at most {MAX_SNAPSHOTS} snapshot files per job: strain / \
                         snapshot_every = {} / {} asks for {}; `snapshot_every` >= {:.3e} fits",
                        short(self.strain),
                        short(every),
                        count_text(files),
                        self.strain / (MAX_SNAPSHOTS as f64 - 1.0) * (1.0 + 1e-3)
                    ),
                });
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
            return Err(SceneError::Contradiction {
                keys: vec!["cg_tol", "solver"],
                text:
                    "`cg_tol` is given but `solver` is not \"cg\"; drop it or set solver = \"cg\""
                        .into(),
            });
        }
        if let Some(from) = self.observe_from {
            if self.corr_every.is_none() && self.dv_every.is_none() {
                return Err(SceneError::Contradiction {
                    keys: vec!["observe_from", "corr_every", "dv_every"],
                    text: "`observe_from` is given but neither `corr_every` nor `dv_every`; drop \
                           it or switch a measurement on"
                        .into(),
                });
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
                return Err(SceneError::Contradiction {
                    keys: vec![key, "integrator"],
                    text: format!(
                        "`{key}` is given but the integrator is not adaptive ({}); drop it or set integrator = \"rkc\" (or \"adaptive_implicit\")",
                        match self.integrator {
                            Integrator::Auto => "\"auto\" picks euler for this scene",
                            _ => "integrator is not rkc or adaptive_implicit",
                        }
                    ),
                });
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

impl Scene {
    /// Every array whose length the scene chooses, with its count and bytes per element.
    fn demands(&self, n: f64, lx: f64, ly: f64, n_key: &'static str) -> Vec<Demand> {
        let mut demands = vec![Demand {
            key: n_key,
            value: match n_key {
                "n" => count_text(n),
                "box_size" => short(self.box_size),
                _ => String::from("its file"),
            },
            what: "bubbles".into(),
            count: n,
            each: match self.dissipation {
                Dissipation::MeanField => BUBBLE_BYTES_MEAN_FIELD,
                Dissipation::Durian | Dissipation::Overlap => BUBBLE_BYTES,
            },
            knob: Knob::Is,
            with_box: false,
        }];
        // A fixed step takes at most one sample (and snapshot) per step; the adaptive ones
        // land on every point of the grid.
        let dt = self.time_step();
        let steps = if self.chosen_integrator().is_adaptive() {
            f64::INFINITY
        } else if self.shear_rate > 0.0 {
            self.strain / self.shear_rate / dt
        } else {
            self.duration.unwrap_or(0.0) / dt
        };
        let on_grid = |end: f64, every: f64| (end / every).floor().min(steps) + 2.0;
        let per_step = |end: f64, every: f64| {
            if (end / every).floor() > steps {
                format!(", one per step of {}", count_text(steps))
            } else {
                String::new()
            }
        };
        let (key, every, end) = match self.duration {
            Some(d) if self.shear_rate == 0.0 => ("sample_time", self.sample_time, d),
            _ => ("sample_strain", self.sample_strain, self.strain),
        };
        demands.push(Demand {
            key,
            value: short(every),
            what: format!(
                "samples {} / {key} = {} / {}{}",
                if key == "sample_time" {
                    "duration"
                } else {
                    "strain"
                },
                short(end),
                short(every),
                per_step(end, every)
            ),
            count: on_grid(end, every),
            each: SAMPLE_BYTES,
            knob: Knob::Divides {
                numerator: end,
                offset: 2.0,
            },
            with_box: false,
        });
        if self.corr_every.is_some() {
            let half = 0.5 * ly;
            demands.push(Demand {
                key: "corr_bin",
                value: short(self.corr_bin),
                what: format!(
                    "C(y) bins 0.5·ly / corr_bin = 0.5·{} / {}",
                    dim(ly),
                    short(self.corr_bin)
                ),
                count: (half / self.corr_bin).floor() + 1.0,
                each: CORR_BIN_BYTES,
                knob: Knob::Divides {
                    numerator: half,
                    offset: 1.0,
                },
                with_box: true,
            });
            demands.push(Demand {
                key: "corr_lane_width",
                value: short(self.corr_lane_width),
                what: format!(
                    "C(y) lanes lx / corr_lane_width = {} / {}",
                    dim(lx),
                    short(self.corr_lane_width)
                ),
                count: (lx / self.corr_lane_width).floor().max(1.0) + 1.0,
                each: CORR_LANE_BYTES,
                knob: Knob::Divides {
                    numerator: lx,
                    offset: 1.0,
                },
                with_box: true,
            });
        }
        if self.dv_every.is_some() {
            let per = (self.dv_max / self.dv_min).log10() * f64::from(self.dv_bins_per_decade);
            demands.push(Demand {
                key: "dv_bins_per_decade",
                value: self.dv_bins_per_decade.to_string(),
                what: "dv histogram bins, 3 components".into(),
                count: 3.0 * per.ceil().max(1.0),
                each: DV_BIN_BYTES,
                knob: Knob::Fixed,
                with_box: false,
            });
        }
        if let Some(every) = self.snapshot_every {
            demands.push(Demand {
                key: "snapshot_every",
                value: short(every),
                what: format!(
                    "snapshots of {} bubbles strain / snapshot_every = {} / {}{}",
                    count_text(n),
                    short(self.strain),
                    short(every),
                    per_step(self.strain, every)
                ),
                count: on_grid(self.strain, every),
                each: n * SNAPSHOT_BUBBLE_BYTES,
                knob: Knob::Divides {
                    numerator: self.strain,
                    offset: 2.0,
                },
                with_box: false,
            });
        }
        demands
    }

    /// The bytes of the arrays a job of `n` bubbles in a box `lx` × `ly` sizes, as
    /// [`Self::check_memory`] counts them (in floating point: infinite if they overflow).
    pub(crate) fn memory_bytes(&self, n: usize, lx: f64, ly: f64) -> f64 {
        self.demands(n as f64, lx, ly, "n")
            .iter()
            .map(Demand::bytes)
            .sum()
    }

    /// Refuses a job that would need more than [`MAX_JOB_BYTES`] for a box `lx` × `ly` of `n`
    /// bubbles (`n_key` names the key that set N), counting every array whose length the scene
    /// chooses. The key blamed is the one of the largest array; the message gives its count,
    /// the job's total and the value of the key that would fit. Counts are computed in floating
    /// point, where an overflow is infinity and refused, never a wrapped integer.
    pub(crate) fn check_memory(
        &self,
        n: usize,
        lx: f64,
        ly: f64,
        n_key: &'static str,
    ) -> Result<(), SceneError> {
        let n = n as f64;
        let demands = self.demands(n, lx, ly, n_key);
        let total: f64 = demands.iter().map(Demand::bytes).sum();
        let budget = MAX_JOB_BYTES as f64;
        if total <= budget {
            return Ok(());
        }
        let (w, worst) = demands
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.bytes().total_cmp(&b.1.bytes()))
            .expect("bubbles are always counted");
        // Summed, not total − worst: an infinite array would leave NaN.
        let rest: f64 = (demands.iter().enumerate())
            .filter(|&(i, _)| i != w)
            .map(|(_, d)| d.bytes())
            .sum();
        // What fits of this array once the others have theirs.
        let fits = (budget - rest) / worst.each;
        let hint = match worst.knob {
            Knob::Divides { numerator, offset } if fits > offset + 1.0 => {
                // Rounded up to 4 digits with a margin, so the value printed does fit.
                let at_least = numerator / (fits - offset) * (1.0 + 1e-3);
                format!("`{}` >= {at_least:.3e} fits", worst.key)
            }
            Knob::Is if fits >= 2.0 && worst.key == "n" => {
                format!("`n` <= {} fits", fits.floor())
            }
            Knob::Is if fits >= 2.0 => format!("at most {} bubbles fit", fits.floor()),
            _ if rest > budget => format!("the rest of the job alone needs {}", size(rest)),
            _ => format!(
                "the rest of the job needs {}, leaving {} for these",
                size(rest),
                size(budget - rest)
            ),
        };
        let hint = if worst.with_box {
            format!(
                "{hint}; the count follows the box, set by `phi` = {} and {} bubbles",
                short(self.phi),
                count_text(n)
            )
        } else {
            hint
        };
        Err(SceneError::OutOfRange {
            key: worst.key,
            value: worst.value.clone(),
            allowed: format!(
                "a job within MAX_JOB_BYTES = {} of memory; {} = {} x {} B = {} (the whole job {}, box {} x {}); {hint}",
                size(budget),
                worst.what,
                count_text(worst.count),
                count_text(worst.each),
                size(worst.bytes()),
                size(total),
                dim(lx),
                dim(ly)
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
