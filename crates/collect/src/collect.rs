//! The `collect` pipeline: job folders in, `tables/*.parquet` + `tables/check.json` out.
//!
//! Order: discover jobs → read each series (skipping pending, failed or unreadable ones with a
//! reason) → average → merge seeds → rescale/fit the collapse → write every table atomically.
//! `check.json` records, for each table written, its columns with units and a few values, so an
//! independent reader (scripts/check_tables.py) can verify what Rust meant to write.

//!
//! This file owns the options, the report and the pipeline; `plan` reads the jobs of a plan by
//! their verdicts, `check` writes the tables about the tables (`units.parquet`, `check.json`).

mod check;
mod plan;
pub use plan::{PlannedJob, Verdict};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use check::{check_json, units_table};
use plan::read_plan;

use crate::collapse::{self, CollapseParams, CollapsePoint, FitOptions, FitResult, Realization};
use crate::flow::{self, FlowPoint, JobAverage};
use crate::jobs::{self, JobInfo};
use crate::samples;
use crate::table::{self, Table};
use crate::CollectError;

/// Seed of the collapse bootstrap when the caller does not choose one.
pub const DEFAULT_BOOTSTRAP_SEED: u64 = 0x5EED_D041;

/// Points with γ̇ below this enter the collapse by default: thesis §2.3.1 analyses γ̇ < 10⁻²,
/// where the elastic stress dominates the viscous one.
pub const DEFAULT_MAX_RATE: f64 = 1e-2;

/// What `collect` should do beyond the always-written flow tables.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectOptions {
    /// Transient in strain units for every job, overriding each scene's `transient`.
    pub transient: Option<f64>,
    /// Collapse parameters; missing ones default to [`CollapseParams::THESIS`].
    pub phi_j: Option<f64>,
    /// Stress exponent Δ of the collapse.
    pub delta: Option<f64>,
    /// Shear-thinning exponent q of the collapse.
    pub q: Option<f64>,
    /// Fit (φ_J, Δ, q) instead of using the given values.
    pub fit: bool,
    /// Bootstrap resamples for the fit's uncertainty.
    pub bootstrap: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
    /// Flow-point quantity collapsed (its absolute value), e.g. `sxy_e`.
    pub quantity: String,
    /// Only points with γ̇ strictly below this enter the collapse ([`DEFAULT_MAX_RATE`];
    /// `f64::INFINITY` keeps every rate).
    pub max_rate: f64,
    /// Only points with γ̇ at or above this enter the collapse (to test how the fit depends on
    /// the slowest rates, where a finite box bounds the growing length scale).
    pub min_rate: Option<f64>,
    /// The jobs to average, each with what the caller found on checking it; `None` reads every
    /// folder under `jobs/` (hand-made folders, tests). With a plan, folders not in it are
    /// ignored and counted, and a job not [`Verdict::Verified`] is never averaged unless it is
    /// [`Verdict::Unfinished`] and `partial` is set.
    pub plan: Option<Vec<PlannedJob>>,
    /// Write the tables even when some planned jobs are missing, unfinished or damaged (they
    /// are listed in the report and in each table's `plan_not_averaged` metadata; unfinished
    /// jobs with a series are averaged with `complete` = false). Without it such a plan is
    /// refused with [`CollectError::Incomplete`] before anything is written.
    pub partial: bool,
    /// Unit and meaning of scene keys, for the swept-key columns (the CLI passes the scene
    /// reference; unknown keys get no unit).
    pub key_docs: flow::KeyDocs,
    /// Provenance written into every table's file metadata (durian version and commit, the
    /// sweep file and its hashes, the resolved base scene), as the caller knows it.
    pub provenance: Vec<(String, String)>,
}

impl Default for CollectOptions {
    fn default() -> Self {
        Self {
            transient: None,
            phi_j: None,
            delta: None,
            q: None,
            fit: false,
            bootstrap: 100,
            seed: DEFAULT_BOOTSTRAP_SEED,
            quantity: "sxy_e".into(),
            max_rate: DEFAULT_MAX_RATE,
            min_rate: None,
            plan: None,
            partial: false,
            key_docs: flow::KeyDocs::new(),
            provenance: Vec::new(),
        }
    }
}

impl CollectOptions {
    /// Checks what a person gives before anything is read; an error names the option as
    /// `durian collect`'s flag: a transient ≥ 0 and a rate window `min_rate` < `max_rate`.
    pub fn check_flags(&self) -> Result<(), String> {
        let bad = |flag: &str, v: f64, allowed: &str| Err(format!("{flag} {v}: must be {allowed}"));
        if let Some(t) = self.transient.filter(|t| !(t.is_finite() && *t >= 0.0)) {
            return bad("--transient", t, "a finite strain ≥ 0");
        }
        if self.max_rate.is_nan() || self.max_rate <= 0.0 {
            return bad("--max-rate", self.max_rate, "a shear rate > 0 (or inf)");
        }
        if let Some(r) = self.min_rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return bad("--min-rate", r, "a finite shear rate > 0");
        }
        match self.min_rate {
            Some(lo) if lo >= self.max_rate => Err(format!(
                "--min-rate {lo} is above --max-rate {}: no point would enter the collapse",
                self.max_rate
            )),
            _ => Ok(()),
        }
    }
}

/// Where the collapse parameters came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamsSource {
    /// Thesis defaults (nothing given).
    Default,
    /// Given on the command line (missing ones from the thesis defaults).
    Given,
    /// Fitted.
    Fit,
}

/// What a collect run did, for the human summary.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectReport {
    /// The results folder.
    pub results_dir: PathBuf,
    /// Job folders found.
    pub jobs_found: usize,
    /// Jobs averaged (one row each in flow_curves).
    pub averaged: Vec<JobAverage>,
    /// Jobs left out, with the reason.
    pub skipped: Vec<(String, String)>,
    /// Planned jobs not averaged because they are missing, unfinished or damaged (with
    /// `partial`), with the reason.
    pub not_averaged: Vec<(String, String)>,
    /// Planned jobs whose outputs do not verify (also in `not_averaged`).
    pub damaged: usize,
    /// Job folders under `jobs/` that are not in the plan (ignored).
    pub not_in_plan: usize,
    /// Seed-merged points.
    pub points: Vec<FlowPoint>,
    /// Collapse parameters used, their source and quality, if a collapse was written.
    pub collapse: Option<(CollapseParams, ParamsSource, f64)>,
    /// Fit result when `--fit` was asked and succeeded.
    pub fit: Option<FitResult>,
    /// Non-fatal problems (fit failure, drifting jobs, …).
    pub warnings: Vec<String>,
    /// Tables written.
    pub tables: Vec<PathBuf>,
}

/// Runs the whole pipeline on `results_dir` and writes `results_dir/tables/`.
pub fn collect(results_dir: &Path, opts: &CollectOptions) -> Result<CollectReport, CollectError> {
    if let Some(t) = opts.transient {
        if !(t.is_finite() && t >= 0.0) {
            return Err(CollectError::Invalid {
                name: "transient",
                reason: format!("{t} must be a finite strain ≥ 0"),
            });
        }
    }
    let (infos, not_averaged, damaged, not_in_plan) = match &opts.plan {
        None => (jobs::discover(results_dir)?, Vec::new(), 0, 0),
        Some(plan) => read_plan(results_dir, plan, opts.partial)?,
    };
    let mut report = CollectReport {
        results_dir: results_dir.to_path_buf(),
        jobs_found: infos.len(),
        averaged: Vec::new(),
        skipped: Vec::new(),
        not_averaged,
        damaged,
        not_in_plan,
        points: Vec::new(),
        collapse: None,
        fit: None,
        warnings: Vec::new(),
        tables: Vec::new(),
    };
    let mut series_parts: Vec<(&JobInfo, Table)> = Vec::new();
    let mut transients = Vec::new();
    for info in &infos {
        let path = info.series_path();
        // A running (or stopped) job has no series.parquet yet: its samples so far are in the
        // append-only stream it writes before each checkpoint.
        let stream = info
            .dir
            .join(format!("series{}", durian_contract::files::ROWS_SUFFIX));
        let series = if path.is_file() {
            table::read_table(&path)
        } else if stream.is_file() {
            crate::series::read_stream(&stream)
        } else {
            let why = match &info.error {
                Some(e) => format!("{}: {e}", info.state_word()),
                None => format!("{}: no series.parquet", info.state_word()),
            };
            report.skipped.push((info.job.clone(), why));
            continue;
        };
        let series = match series {
            Ok(s) => s,
            Err(e) => {
                report.skipped.push((info.job.clone(), e.to_string()));
                continue;
            }
        };
        match flow::average_job(info, &series, opts.transient) {
            Ok(avg) => {
                if avg.drifting() {
                    let (q, z) = avg.worst_drift();
                    report.warnings.push(format!(
                        "{}: {q} still drifts after the transient (z = {z:.1}); consider a longer transient",
                        info.job
                    ));
                }
                report.averaged.push(avg);
            }
            Err(skip) => report.skipped.push((info.job.clone(), skip.to_string())),
        }
        transients.push(opts.transient.unwrap_or(info.transient));
        series_parts.push((info, series));
    }
    flow::sort_jobs(&mut report.averaged);
    report.points = flow::flow_points(&report.averaged);

    let tables_dir = results_dir.join("tables");
    let stale = table::remove_stale_temps(&tables_dir)?;
    if stale > 0 {
        report.warnings.push(format!(
            "removed {stale} temporary file(s) a killed collect left in {}",
            tables_dir.display()
        ));
    }
    let sweep = results_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut written: Vec<(String, Table)> = Vec::new();
    let units = report.averaged.first().map(|j| &j.units);
    written.push((
        "flow_curves.parquet".into(),
        flow::flow_curves_table(&report.averaged, &opts.key_docs),
    ));
    written.push((
        "flow_points.parquet".into(),
        flow::flow_points_table(&report.points, units, &opts.key_docs),
    ));
    let mut samples_t = samples::join(
        &series_parts,
        &["strain"],
        "durian.samples/1",
        "every sample of every job, with the job's identity",
    )?;
    samples::mark_transient(&mut samples_t, &series_parts, &transients);
    samples::integer_columns(&mut samples_t, jobs::INTEGER_COLUMNS);
    written.push(("samples.parquet".into(), samples_t));

    let mut corr_parts = Vec::new();
    let mut dv_parts = Vec::new();
    for info in &infos {
        let corr = info.dir.join(durian_contract::files::CORR_FILE);
        if corr.is_file() {
            corr_parts.push((info, table::read_table(&corr)?));
        }
        let dv = info.dir.join(durian_contract::files::DV_HIST_FILE);
        if dv.is_file() {
            let mut t = table::read_table(&dv)?;
            samples::normalize_component(&mut t);
            dv_parts.push((info, t));
        }
    }
    let optional = [
        (
            "corr.parquet",
            corr_parts,
            &["y", "c", "count"][..],
            "durian.corr/1",
            "velocity correlation C(y) = <v_x(0) v_x(y)> per job",
        ),
        (
            "dv_hist.parquet",
            dv_parts,
            &["component", "bin_lo", "bin_hi", "count", "pdf"][..],
            "durian.dv_hist/1",
            "histograms of contact velocity differences per job",
        ),
    ];
    let mut stale = Vec::new();
    for (name, parts, required, schema, desc) in optional {
        if parts.is_empty() {
            stale.push(name);
        } else {
            let mut t = samples::join(&parts, required, schema, desc)?;
            samples::integer_columns(&mut t, jobs::INTEGER_COLUMNS);
            written.push((name.into(), t));
        }
    }

    let points = std::mem::take(&mut report.points);
    let averaged = std::mem::take(&mut report.averaged);
    match collapse_stage(&points, &averaged, opts, &mut report) {
        Some(t) => written.push(("collapse.parquet".into(), t)),
        None => stale.push("collapse.parquet"),
    }
    match report.fit.as_ref() {
        Some(f) => written.push(("collapse_fits.parquet".into(), collapse::fits_table(f))),
        None => stale.push("collapse_fits.parquet"),
    }
    report.points = points;
    report.averaged = averaged;

    let units = units_table(&written);
    written.push(("units.parquet".into(), units));
    for (name, t) in &mut written {
        t.meta(
            "producer",
            concat!("durian-collect ", env!("CARGO_PKG_VERSION")),
        )
        .meta("sweep", sweep.clone())
        .meta("schema_doc", "crates/collect/SCHEMA.md");
        if let Some(tr) = opts.transient {
            t.meta("transient_override", tr.to_string());
        }
        for (k, v) in &opts.provenance {
            t.meta(k.clone(), v.clone());
        }
        if !report.not_averaged.is_empty() {
            let list: Vec<String> = report
                .not_averaged
                .iter()
                .map(|(j, why)| format!("{j} ({why})"))
                .collect();
            t.meta("plan_not_averaged", list.join("; "));
        }
        let path = tables_dir.join(name.as_str());
        table::write_table(&path, t)?;
        report.tables.push(path);
    }
    for name in stale {
        // A table from an earlier collect that this run did not produce would be out of date.
        let path = tables_dir.join(name);
        if path.is_file() {
            std::fs::remove_file(&path).map_err(|e| CollectError::io(&path, e))?;
        }
    }
    let doc = crate::schema::schema_markdown(&written);
    table::atomic_write_bytes(&tables_dir.join("SCHEMA.md"), doc.as_bytes())?;
    let check = check_json(&written, &report);
    let bytes = serde_json::to_vec_pretty(&check).expect("JSON of plain values");
    table::atomic_write_bytes(&tables_dir.join("check.json"), &bytes)?;
    Ok(report)
}

/// Chooses the collapse points and parameters, fits when asked, and builds the table.
///
/// Points come from the dissipation model with the most points, since mixing models in one
/// collapse would be meaningless. N is not a grouping key because a φ sweep changes N at fixed
/// box; where several N exist at the same (φ, γ̇) (a finite-size study) the largest is used.
/// Only points with a nonzero quantity and `min_rate` ≤ γ̇ < `max_rate` enter. Each point
/// carries its seeds' own averages (from `jobs`) for the fit's realization bootstrap. Returns
/// `None` (with a warning) when fewer than 4 points remain.
fn collapse_stage(
    points: &[FlowPoint],
    jobs: &[JobAverage],
    opts: &CollectOptions,
    report: &mut CollectReport,
) -> Option<Table> {
    if points.first()?.get(&opts.quantity).is_none() {
        report.warnings.push(format!(
            "collapse: no quantity `{}`; use one of the flow_points columns such as sxy_e",
            opts.quantity
        ));
        return None;
    }
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for p in points {
        *counts.entry(p.dissipation.as_str()).or_default() += 1;
    }
    let diss = counts
        .iter()
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
        .map(|(d, _)| d.to_string())?;
    let mut chosen: BTreeMap<(u64, u64), &FlowPoint> = BTreeMap::new();
    for p in points.iter().filter(|p| p.dissipation == diss) {
        let entry = chosen
            .entry((p.phi.to_bits(), p.shear_rate.to_bits()))
            .or_insert(p);
        if p.n > entry.n {
            *entry = p;
        }
    }
    let qi = flow::QUANTITIES
        .iter()
        .position(|q| q.name == opts.quantity)?;
    let by_name: BTreeMap<&str, &JobAverage> =
        jobs.iter().map(|j| (j.info.job.as_str(), j)).collect();
    let mut pts = Vec::new();
    let mut reals = Vec::new();
    let mut labels = Vec::new();
    for p in chosen.into_values() {
        let (mean, err) = p.get(&opts.quantity)?;
        if mean == 0.0
            || p.shear_rate >= opts.max_rate
            || opts.min_rate.is_some_and(|m| p.shear_rate < m)
        {
            continue;
        }
        pts.push(CollapsePoint {
            phi: p.phi,
            shear_rate: p.shear_rate,
            sigma: mean.abs(),
            sigma_err: err,
        });
        reals.push(
            p.jobs
                .iter()
                .filter_map(|name| by_name.get(name.as_str()))
                .map(|j| Realization {
                    seed: j.info.seed,
                    sigma: j.values[qi].est.mean.abs(),
                    sigma_err: j.values[qi].est.err,
                })
                .collect::<Vec<_>>(),
        );
        labels.push((p.n, p.dissipation.clone()));
    }
    if pts.len() < 4 {
        report.warnings.push(format!(
            "collapse: only {} usable points for dissipation {diss} with {} <= shear rate \
             < {} (--min-rate, --max-rate); no collapse table",
            pts.len(),
            opts.min_rate.unwrap_or(0.0),
            opts.max_rate
        ));
        return None;
    }
    let given = opts.phi_j.is_some() || opts.delta.is_some() || opts.q.is_some();
    let mut params = CollapseParams {
        phi_j: opts.phi_j.unwrap_or(CollapseParams::THESIS.phi_j),
        delta: opts.delta.unwrap_or(CollapseParams::THESIS.delta),
        q: opts.q.unwrap_or(CollapseParams::THESIS.q),
    };
    let mut source = if given {
        ParamsSource::Given
    } else {
        ParamsSource::Default
    };
    if let Err(e) = params.validate() {
        report.warnings.push(format!("collapse: {e}"));
        return None;
    }
    if opts.fit {
        let fit_opts = FitOptions {
            bootstrap: opts.bootstrap,
            seed: opts.seed,
            windows: true,
            min_rate_scan: true,
        };
        match collapse::fit(&pts, &reals, &fit_opts) {
            Ok(f) => {
                params = f.params;
                source = ParamsSource::Fit;
                report.fit = Some(f);
            }
            Err(e) => report.warnings.push(format!("collapse fit: {e}")),
        }
    }
    let quality = collapse::quality(&pts, &params);
    report.collapse = Some((params, source, quality));
    let mut t =
        collapse::collapse_table(&pts, &labels, &params, &opts.quantity, report.fit.as_ref());
    let bound = |b: Option<f64>| b.map_or("none".to_string(), |r| r.to_string());
    t.meta("min_rate", bound(opts.min_rate));
    t.meta(
        "max_rate",
        bound(opts.max_rate.is_finite().then_some(opts.max_rate)),
    );
    t.meta(
        "rate_window",
        "points with min_rate <= shear_rate < max_rate (max_rate exclusive)",
    );
    t.meta(
        "params_source",
        match source {
            ParamsSource::Default => "default",
            ParamsSource::Given => "given",
            ParamsSource::Fit => "fit",
        },
    );
    Some(t)
}
