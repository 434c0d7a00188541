//! Per-job time averages (flow curves) and their seed-merged points.
//!
//! For each job: drop the samples with strain below the transient, average every
//! [`QUANTITIES`] entry with [`crate::stats::estimate`], check drift, and keep the job's
//! identity. [`flow_curves_table`] writes one row per job, [`flow_points_table`] one row per
//! (φ, γ̇, N, dissipation and every other swept key) with seeds merged by
//! [`crate::stats::combine`]: a key that varies across the jobs ([`swept_keys`]) is a column of
//! both tables, and only `seed` is merged over.
//!
//! This file owns the per-job averages and `flow_curves`; `points` the seed-merged points,
//! `keys` the swept keys (which scene keys vary, their columns, the row order).

mod keys;
mod points;
use keys::{cmp_values, key_column, key_spec};
pub use keys::{sort_jobs, swept_keys, KeyDocs};
pub use points::*;

use std::collections::BTreeMap;

use serde_json::Value;

use crate::jobs::{JobInfo, JobState};
use crate::stats::{self, Drift, Estimate};
use crate::table::{ColumnData, ColumnSpec, Table};

/// A time-averaged quantity: the sum of one or more series columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quantity {
    /// Column name in the output tables.
    pub name: &'static str,
    /// Series columns summed sample by sample (total stress = elastic + viscous).
    pub sources: &'static [&'static str],
    /// Unit used when the series file carries none.
    pub unit: &'static str,
    /// One-line meaning.
    pub doc: &'static str,
}

const fn q(
    name: &'static str,
    sources: &'static [&'static str],
    unit: &'static str,
    doc: &'static str,
) -> Quantity {
    Quantity {
        name,
        sources,
        unit,
        doc,
    }
}

/// Everything averaged per job, in table order.
pub const QUANTITIES: &[Quantity] = &[
    q(
        "sxx_e",
        &["sxx_e"],
        "k",
        "elastic stress σᵉ_xx (Born–Huang)",
    ),
    q(
        "sxy_e",
        &["sxy_e"],
        "k",
        "elastic shear stress σᵉ_xy (Born–Huang)",
    ),
    q(
        "syx_e",
        &["syx_e"],
        "k",
        "elastic stress σᵉ_yx (= σᵉ_xy to rounding: contact forces are central)",
    ),
    q("syy_e", &["syy_e"], "k", "elastic stress σᵉ_yy"),
    q("sxx_v", &["sxx_v"], "k", "viscous stress σᵛ_xx"),
    q("sxy_v", &["sxy_v"], "k", "viscous shear stress σᵛ_xy"),
    q(
        "syx_v",
        &["syx_v"],
        "k",
        "viscous stress σᵛ_yx (≠ σᵛ_xy: no torque balance)",
    ),
    q("syy_v", &["syy_v"], "k", "viscous stress σᵛ_yy"),
    q(
        "sxx_tot",
        &["sxx_e", "sxx_v"],
        "k",
        "total stress σ_xx = σᵉ + σᵛ",
    ),
    q(
        "sxy_tot",
        &["sxy_e", "sxy_v"],
        "k",
        "total shear stress σ_xy = σᵉ + σᵛ",
    ),
    q(
        "syx_tot",
        &["syx_e", "syx_v"],
        "k",
        "total stress σ_yx = σᵉ + σᵛ (≠ σ_xy through σᵛ)",
    ),
    q(
        "syy_tot",
        &["syy_e", "syy_v"],
        "k",
        "total stress σ_yy = σᵉ + σᵛ",
    ),
    q("pressure_e", &["pressure_e"], "k", "elastic pressure"),
    q("pressure_v", &["pressure_v"], "k", "viscous pressure"),
    q(
        "pressure_tot",
        &["pressure_e", "pressure_v"],
        "k",
        "total pressure",
    ),
    q(
        "z",
        &["z"],
        "1",
        "contact number (contacts per bubble, all bubbles)",
    ),
    q("z_nr", &["z_nr"], "1", "contact number without rattlers"),
    q(
        "energy",
        &["energy"],
        "k r_s^2",
        "elastic energy per bubble",
    ),
];

/// Averages of one quantity in one job.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuantityAverage {
    /// Mean, error, n_eff, τ_int (in samples) and reliability.
    pub est: Estimate,
    /// Integrated autocorrelation time converted to strain units.
    pub tau_strain: f64,
    /// Half-vs-half drift check (`None` for fewer than 8 samples).
    pub drift: Option<Drift>,
}

impl QuantityAverage {
    /// True when this quantity's error bar can be trusted: long enough a series and no drift
    /// after the transient. Each quantity's own, so σᵉxy is not flagged for z's drift.
    pub fn trusted(&self) -> bool {
        self.est.reliable && !self.drift.is_some_and(|d| d.drifting)
    }
}

/// The averages of one job after its transient.
#[derive(Debug, Clone, PartialEq)]
pub struct JobAverage {
    /// The job's identity and bookkeeping.
    pub info: JobInfo,
    /// Transient dropped, in strain units.
    pub transient: f64,
    /// Samples averaged.
    pub n_samples: usize,
    /// Strain of the first sample averaged.
    pub strain_first: f64,
    /// Strain of the last sample in the series (averaged or not).
    pub strain_last: f64,
    /// True when the job is done (state `done`); partial and running jobs are incomplete.
    pub complete: bool,
    /// One entry per [`QUANTITIES`] element.
    pub values: Vec<QuantityAverage>,
    /// Units of each quantity (from the series metadata, else the built-in unit).
    pub units: Vec<String>,
}

impl JobAverage {
    /// True when every quantity's error is reliable.
    pub fn reliable(&self) -> bool {
        self.values.iter().all(|v| v.est.reliable)
    }

    /// The quantity with the largest |drift z|, with that z.
    pub fn worst_drift(&self) -> (&'static str, f64) {
        QUANTITIES
            .iter()
            .zip(&self.values)
            .map(|(q, v)| (q.name, v.drift.map_or(0.0, |d| d.z)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap_or(("", 0.0))
    }

    /// True when any quantity drifts after the transient.
    pub fn drifting(&self) -> bool {
        self.values
            .iter()
            .any(|v| v.drift.is_some_and(|d| d.drifting))
    }

    /// The job's relative energy-balance residual (W − Q − ΔE)/W from its summary, when it
    /// recorded one that means what it says: an `rkc` job's version-1 record booked its
    /// dissipation at the step ends and over-counts it by up to ~h·k/b, so it is left out.
    pub fn energy_residual(&self) -> Option<f64> {
        let rkc = self.info.scene.get("integrator").and_then(|v| v.as_str()) == Some("rkc");
        self.info
            .energy
            .as_ref()
            .filter(|e| !(rkc && e.version < 2))
            .and_then(|e| e.residual)
    }

    /// The average of quantity `name`.
    pub fn get(&self, name: &str) -> Option<&QuantityAverage> {
        QUANTITIES
            .iter()
            .position(|q| q.name == name)
            .map(|i| &self.values[i])
    }
}

/// Why a job could not be averaged.
#[derive(Debug, Clone, PartialEq)]
pub enum Skip {
    /// A required series column is missing.
    MissingColumn(String),
    /// Fewer than two samples are left after the transient.
    TooShort {
        /// Samples after the transient.
        samples: usize,
        /// Last strain in the series.
        strain_last: f64,
    },
}

impl std::fmt::Display for Skip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::MissingColumn(c) => write!(f, "series has no column `{c}`"),
            Self::TooShort {
                samples,
                strain_last,
            } => write!(
                f,
                "{samples} samples after the transient (series ends at strain {strain_last:.3})"
            ),
        }
    }
}

/// Averages one job's series; `transient` overrides the scene's value when given.
pub fn average_job(
    info: &JobInfo,
    series: &Table,
    transient: Option<f64>,
) -> Result<JobAverage, Skip> {
    let transient = transient.unwrap_or(info.transient);
    let col = |name: &str| {
        series
            .f64(name)
            .ok_or_else(|| Skip::MissingColumn(name.to_string()))
    };
    let strain = col("strain")?;
    let keep: Vec<usize> = (0..strain.len())
        .filter(|&i| strain[i] >= transient)
        .collect();
    let strain_last = strain.last().copied().unwrap_or(0.0);
    if keep.len() < 2 {
        return Err(Skip::TooShort {
            samples: keep.len(),
            strain_last,
        });
    }
    let strain_first = strain[keep[0]];
    // Mean strain per sample converts τ from samples to strain units.
    let ds = (strain[keep[keep.len() - 1]] - strain_first) / (keep.len() - 1) as f64;
    let mut values = Vec::with_capacity(QUANTITIES.len());
    let mut units = Vec::with_capacity(QUANTITIES.len());
    for quantity in QUANTITIES {
        let mut x = vec![0.0; keep.len()];
        for src in quantity.sources {
            let s = col(src)?;
            for (xi, &i) in x.iter_mut().zip(&keep) {
                *xi += s[i];
            }
        }
        let est = stats::estimate(&x).expect("at least two samples");
        values.push(QuantityAverage {
            est,
            tau_strain: est.tau_int * ds,
            drift: stats::drift(&x),
        });
        let unit = series
            .column(quantity.sources[0])
            .map(|c| c.spec.unit.to_string())
            .filter(|u| !u.is_empty())
            .unwrap_or_else(|| quantity.unit.to_string());
        units.push(unit);
    }
    Ok(JobAverage {
        info: info.clone(),
        transient,
        n_samples: keep.len(),
        strain_first,
        strain_last,
        complete: info.state == Some(JobState::Done),
        values,
        units,
    })
}

fn f64s<T>(rows: &[T], f: impl Fn(&T) -> f64) -> ColumnData {
    ColumnData::F64(rows.iter().map(f).collect())
}

fn u64s<T>(rows: &[T], f: impl Fn(&T) -> u64) -> ColumnData {
    ColumnData::U64(rows.iter().map(f).collect())
}

fn strs<T>(rows: &[T], f: impl Fn(&T) -> String) -> ColumnData {
    ColumnData::Utf8(rows.iter().map(f).collect())
}

fn bools<T>(rows: &[T], f: impl Fn(&T) -> bool) -> ColumnData {
    ColumnData::Bool(rows.iter().map(f).collect())
}

/// Unit of quantity `i` as found in the first job (all jobs share the solver's units).
fn unit_of(units: Option<&Vec<String>>, i: usize) -> String {
    units
        .and_then(|u| u.get(i).cloned())
        .unwrap_or_else(|| QUANTITIES[i].unit.to_string())
}

/// One row per job: identity, the swept keys, coverage, and every quantity with `_err`,
/// `_neff`, `_tau`, `_drift` columns. See SCHEMA.md.
pub fn flow_curves_table(jobs: &[JobAverage], docs: &KeyDocs) -> Table {
    let mut t = Table::new();
    t.push(
        ColumnSpec::new("job", "", "job folder name <job_name>-<id>"),
        strs(jobs, |j| j.info.job.clone()),
    )
    .push(
        ColumnSpec::new("job_id", "", "content hash of the resolved scene"),
        strs(jobs, |j| j.info.id.clone()),
    )
    .push(ColumnSpec::PHI, f64s(jobs, |j| j.info.phi))
    .push(ColumnSpec::SHEAR_RATE, f64s(jobs, |j| j.info.shear_rate))
    .push(ColumnSpec::N, u64s(jobs, |j| j.info.n))
    .push(
        ColumnSpec::new("lx", "r_s", "box width"),
        f64s(jobs, |j| j.info.lx),
    )
    .push(
        ColumnSpec::new("ly", "r_s", "box height"),
        f64s(jobs, |j| j.info.ly),
    )
    .push(
        ColumnSpec::new("dissipation", "", "viscous model: durian or mean_field"),
        strs(jobs, |j| j.info.dissipation.clone()),
    )
    .push(
        ColumnSpec::new("seed", "1", "seed of the initial packing"),
        u64s(jobs, |j| j.info.seed),
    );
    for key in swept_keys(jobs) {
        if t.column(&key).is_none() && key != "transient" {
            t.push(
                key_spec(&key, docs),
                key_column(jobs, |j| j.info.scene.get(&key)),
            );
        }
    }
    t.push(
        ColumnSpec::new("state", "", "job state from status.json"),
        strs(jobs, |j| j.info.state_word().to_string()),
    )
    .push(
        ColumnSpec::new(
            "complete",
            "",
            "true when the job finished its target strain",
        ),
        bools(jobs, |j| j.complete),
    )
    .push(
        ColumnSpec::new(
            "reliable",
            "",
            "true when every error bar passed the length checks",
        ),
        bools(jobs, JobAverage::reliable),
    )
    .push(
        ColumnSpec::new(
            "drifting",
            "",
            "true when any quantity drifts after the transient",
        ),
        bools(jobs, JobAverage::drifting),
    )
    .push(
        ColumnSpec::new("drift_worst", "", "quantity with the largest |drift z|"),
        strs(jobs, |j| j.worst_drift().0.to_string()),
    )
    .push(
        ColumnSpec::new("strain_target", "1", "target strain of the run"),
        f64s(jobs, |j| j.info.strain_target),
    )
    .push(
        ColumnSpec::new("transient", "1", "strain dropped before averaging"),
        f64s(jobs, |j| j.transient),
    )
    .push(
        ColumnSpec::new(
            "strain_last",
            "1",
            "strain of the last sample in the series",
        ),
        f64s(jobs, |j| j.strain_last),
    )
    .push(
        ColumnSpec::new(
            "strain_averaged",
            "1",
            "strain covered by the averaged samples",
        ),
        f64s(jobs, |j| j.strain_last - j.strain_first),
    )
    .push(
        ColumnSpec::new("n_samples", "1", "samples averaged"),
        u64s(jobs, |j| j.n_samples as u64),
    )
    .push(
        ColumnSpec::new(
            "steps",
            "1",
            "integration steps (0 when the job has no summary)",
        ),
        u64s(jobs, |j| j.info.steps),
    )
    .push(
        ColumnSpec::new(
            "wall_seconds",
            "s",
            "wall time (0 when the job has no summary)",
        ),
        f64s(jobs, |j| j.info.wall_seconds),
    )
    .push(
        ColumnSpec::new(
            "steps_per_second",
            "1/s",
            "speed (0 when the job has no summary)",
        ),
        f64s(jobs, |j| j.info.steps_per_second),
    )
    .push(
        ColumnSpec::new(
            "energy_measured",
            "",
            "true when summary.json holds the energy balance (energy_residual is null otherwise)",
        ),
        bools(jobs, |j| j.energy_residual().is_some()),
    )
    .push(
        ColumnSpec::new(
            "energy_residual",
            "1",
            "(W − Q − ΔE)/W of the run: boundary work, dissipation, elastic energy (null unless energy_measured)",
        ),
        ColumnData::OptF64(jobs.iter().map(|j| j.energy_residual()).collect()),
    );
    let units = jobs.first().map(|j| &j.units);
    for (i, q) in QUANTITIES.iter().enumerate() {
        let unit = unit_of(units, i);
        t.push(
            ColumnSpec::owned(q.name, unit.clone(), format!("time average of {}", q.doc)),
            f64s(jobs, |j| j.values[i].est.mean),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_err", q.name),
                unit,
                format!(
                    "standard error of {} (blocking or τ_int, the larger)",
                    q.name
                ),
            ),
            f64s(jobs, |j| j.values[i].est.err),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_neff", q.name),
                "1",
                format!("effective independent samples of {}", q.name),
            ),
            f64s(jobs, |j| j.values[i].est.neff),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_tau", q.name),
                "1",
                format!("integrated autocorrelation time of {} in strain", q.name),
            ),
            f64s(jobs, |j| j.values[i].tau_strain),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_drift", q.name),
                "1",
                format!("(second half − first half)/error of {}", q.name),
            ),
            f64s(jobs, |j| j.values[i].drift.map_or(0.0, |d| d.z)),
        );
    }
    t.meta("schema", "durian.flow_curves/1").meta(
        "description",
        "one row per job: time averages after the transient with blocking errors",
    );
    t
}
