//! The `sweep status` view: one row per job from its own `status.json` (plus a non-blocking look
//! at its lock, to tell a live run from one whose process was killed), totals, and an ETA.
//!
//! **ETA.** Each unfinished job's remaining time is its remaining steps over its own measured
//! rate, or, for a job never run, over a rate estimated from the measured jobs' median cost per
//! bubble-step (seconds per step per bubble) times its N, each cost scaled by
//! [`relative_cost`] (N, dissipation, integrator) so that jobs of different kinds compare. The
//! ETA is the finishing time of the longest-first schedule of those times on the workers (the running jobs each on its own
//! worker first), so it is never shorter than the longest remaining job, and it grows with the
//! number of jobs left when they outnumber the workers. Its uncertainty is the spread (16–84 %
//! range) of the measured costs per bubble-step.
//!
//! This file owns the rows, the totals and the status table; `plan` the listing of `sweep plan`
//! with its projection.

mod plan;
pub use plan::plan_text;

use crate::grid::{Job, Plan};
use crate::layout::{self, SweepDir};
use crate::lock;
use crate::status::{JobStatus, State, StatusFile};
use std::collections::BTreeMap;

/// One job's line in the table.
#[derive(Clone, Debug)]
pub struct Row {
    /// Job name.
    pub name: String,
    /// Job id.
    pub id: String,
    /// State as shown: `running` only if a process holds the lock now; a `running` file whose
    /// holder is gone shows as `partial`.
    pub state: State,
    /// The status file said running but nobody holds the lock (the process was killed).
    pub stale: bool,
    /// Strain reached (a done job: its target, where its last sample is).
    pub strain: f64,
    /// Strain to reach.
    pub target_strain: f64,
    /// Fraction done.
    pub fraction: f64,
    /// Steps done, in planned steps ([`Job::planned_steps_done`]).
    pub step: u64,
    /// Steps of the whole job: planned ([`Job::total_steps`]), or for a done job the steps it
    /// took (a fixed-step run takes one more than planned: the step that samples the target
    /// strain also moves the bubbles on by Δt).
    pub total_steps: u64,
    /// Latest measured planned steps per second (0 if never run).
    pub steps_per_second: f64,
    /// Failure or stop reason.
    pub error: Option<String>,
    /// Host running it, when running.
    pub host: Option<String>,
    /// Bubbles.
    pub n: usize,
    /// Wall seconds spent on it so far (summed across runs).
    pub wall_seconds: f64,
    /// Seconds still to run, when a rate is known or estimated (None for done/failed jobs).
    pub eta_seconds: Option<f64>,
    /// Whether `eta_seconds` rests on the job's own measured rate.
    pub eta_measured: bool,
    /// Whether the job's integrator chooses its own steps (its cost per planned step differs
    /// from a fixed-step job's, so unmeasured ones are estimated from their own kind).
    pub adaptive: bool,
    /// Its cost per bubble-step relative to a full-Durian job at N = 1000 ([`relative_cost`]).
    pub weight: f64,
}

/// Rows for every job of the plan, in plan order.
pub fn rows(plan: &Plan, dir: &SweepDir) -> Vec<Row> {
    plan.jobs.iter().map(|j| row(j, dir)).collect()
}

/// What `sweep status` shows: the rows of the jobs in `states` (all without it) and the totals
/// over every job, scheduled on `jobs` workers, else the jobs running now, else this machine's
/// cores (a run about to start).
pub fn status(
    plan: &Plan,
    dir: &SweepDir,
    jobs: Option<usize>,
    states: Option<&[String]>,
) -> (Vec<Row>, Totals) {
    let mut rows = rows(plan, dir);
    let running = rows.iter().filter(|r| r.state == State::Running).count();
    let workers = jobs.unwrap_or(if running > 0 { running } else { crate::cores() });
    let totals = totals(&mut rows, workers);
    if let Some(filter) = states {
        rows.retain(|r| filter.iter().any(|s| s == r.state.as_str()));
    }
    (rows, totals)
}

fn row(job: &Job, dir: &SweepDir) -> Row {
    let jd = dir.job(job);
    let status = JobStatus::read(&jd.file(layout::STATUS_FILE))
        .ok()
        .flatten();
    let mut r = Row {
        name: job.name.clone(),
        id: job.id.clone(),
        state: State::Pending,
        stale: false,
        strain: 0.0,
        target_strain: job.target_strain(),
        fraction: 0.0,
        step: 0,
        total_steps: job.total_steps,
        steps_per_second: 0.0,
        error: None,
        host: None,
        n: job.scene.n(),
        wall_seconds: 0.0,
        eta_seconds: None,
        eta_measured: false,
        adaptive: job.scene.scene.integrator.is_adaptive(),
        weight: job_relative_cost(job),
    };
    if let Some(s) = status {
        r.state = s.state;
        r.strain = s.strain;
        r.fraction = s.fraction;
        r.step = job.planned_steps_done(s.step, s.fraction);
        r.steps_per_second = job.planned_rate(s.step, s.fraction, s.steps_per_second);
        r.wall_seconds = s.wall_seconds;
        r.error = s.error;
        if s.state == State::Done {
            if let Err(d) = crate::integrity::verify(&jd.path) {
                // Redone from the start by the next run: its steps are still to do.
                r.state = State::Damaged;
                r.error = Some(d.to_string());
                r.step = 0;
                r.fraction = 0.0;
            }
        }
        if r.state == State::Done {
            // A fixed-step run measures at the start of each step, so the step that takes the
            // last sample, at exactly the target strain (step `total_steps`), also moves the
            // bubbles one Δt on: the run ends after `total_steps + 1` steps, one Δt past the
            // target (`step 200001` of 200000, strain 20.001/20). A done job reports the steps
            // it took as its total and the strain its samples reach, so its numbers agree.
            r.total_steps = r.step;
            if r.target_strain > 0.0 {
                r.strain = r.strain.min(r.target_strain);
            }
        }
        if s.state == State::Running {
            if lock::is_locked(&jd.file(layout::LOCK_FILE)).unwrap_or(false) {
                r.host = Some(s.host);
            } else {
                r.state = State::Partial;
                r.stale = true;
            }
        }
    }
    r
}

/// Counts per state, remaining work and the ETA.
#[derive(Clone, Debug, Default)]
pub struct Totals {
    /// Jobs per state.
    pub by_state: BTreeMap<State, usize>,
    /// Jobs in all.
    pub jobs: usize,
    /// Steps still to do over unfinished (non-failed) jobs.
    pub remaining_steps: u64,
    /// Unfinished (non-failed) jobs.
    pub remaining_jobs: usize,
    /// Median steps per second of one job thread over the jobs that measured it.
    pub steps_per_second: Option<f64>,
    /// Jobs whose rate was measured (the basis of every estimate).
    pub measured_jobs: usize,
    /// Workers the ETA assumes.
    pub workers: usize,
    /// Seconds until the last job ends on `workers` workers, if a rate is known.
    pub eta_seconds: Option<f64>,
    /// Relative uncertainty of the ETA (half the 16–84 % range of the measured costs per
    /// bubble-step over their median); 0 with one measured job.
    pub eta_spread: f64,
    /// The longest remaining job: its name and seconds left.
    pub longest: Option<(String, f64)>,
}

/// Cost of one step per bubble, in seconds, assumed before any job of a sweep has run: a full
/// Durian Euler step at N ≈ 1000 takes about 0.09 ms on the development machine (one core,
/// φ = 0.865, γ̇ = 3·10⁻⁵: 0.12 ms before the three-pass contacts and the interleaved solve,
/// 0.72× that since, farm-bench median of 5 pairs). Mean-field steps are about 3.6× cheaper,
/// rkc jobs several times cheaper per planned step; large N grows faster than linearly. Only
/// `sweep plan` uses it; `sweep status` uses measured costs.
pub const ASSUMED_COST_PER_BUBBLE_STEP: f64 = 0.85e-7;

/// Growth of the cost per bubble-step with N: a full step grows like N^1.37 from N = 10³ to 10⁵
/// at Δt = 0.1 and N^1.46 at Δt = 1, measured side by side (docs/performance.md, "Growth with
/// N, measured in one run": 92.9 µs → 51.4 ms and 171.8 µs → 142 ms), i.e. the solve's
/// elimination paths lengthen with N.
pub const SIZE_EXPONENT: f64 = 0.4;

/// Cost of a mean-field step relative to a full-Durian one (25.2 µs at N = 1046, Δt = 0.1,
/// skin 0.6, against 92.8 µs for the full model at the same Δt, `scripts/lammps_bench.py`
/// 15 rounds; 0.28 of the full Euler step of [`ASSUMED_COST_PER_BUBBLE_STEP`]): no solve.
pub const MEAN_FIELD_COST: f64 = 0.28;

/// Cost per planned step of an adaptive (rkc) job relative to forward Euler's: the 1 % maps
/// measured 1/2.4 … 1/3.5 at 3·10⁻⁶ ≤ γ̇ ≤ 10⁻⁵ (docs/accuracy.md, "The default integrator").
pub const ADAPTIVE_COST: f64 = 0.33;

/// A job's cost per bubble-step relative to a full-Durian forward-Euler job of N = 1000:
/// (N/1000)^[`SIZE_EXPONENT`], times [`MEAN_FIELD_COST`] for mean-field dissipation and
/// [`ADAPTIVE_COST`] for an adaptive integrator. Only a model for jobs never run (measured jobs
/// use their own rate); measured costs are divided by it before they are pooled, so a sweep's
/// small jobs estimate its large ones.
pub fn relative_cost(n: usize, mean_field: bool, adaptive: bool) -> f64 {
    let mut c = (n.max(1) as f64 / 1000.0).powf(SIZE_EXPONENT);
    if mean_field {
        c *= MEAN_FIELD_COST;
    }
    if adaptive {
        c *= ADAPTIVE_COST;
    }
    c
}

/// A measured rate as the cost per bubble-step of an equivalent full-Durian forward-Euler job
/// of N = 1000, the form in which costs are pooled: 1 / (steps/s · N · `weight`).
pub fn pooled_cost(steps_per_second: f64, n: usize, weight: f64) -> f64 {
    1.0 / (steps_per_second * n.max(1) as f64 * weight)
}

/// [`relative_cost`] of a planned job.
pub fn job_relative_cost(job: &Job) -> f64 {
    let s = &job.scene.scene;
    let mean_field = s.dissipation == durian_core::Dissipation::MeanField;
    relative_cost(job.scene.n(), mean_field, s.integrator.is_adaptive())
}

/// Sums the rows and schedules what is left; `workers` is the number of jobs run at once
/// (raised to the number running now).
pub fn totals(rows: &mut [Row], workers: usize) -> Totals {
    totals_with(rows, workers, None)
}

/// [`totals`], with a cost per bubble-step to assume when no job has measured one (the
/// projection of `sweep plan`); `measured_jobs` = 0 then tells the estimate is an assumption.
pub fn totals_with(rows: &mut [Row], workers: usize, assumed_cost: Option<f64>) -> Totals {
    let mut t = Totals {
        jobs: rows.len(),
        ..Totals::default()
    };
    let mut costs = Vec::new();
    let mut rates = Vec::new();
    let (mut adaptive_costs, mut fixed_costs) = (Vec::new(), Vec::new());
    for r in rows.iter() {
        *t.by_state.entry(r.state).or_default() += 1;
        if !matches!(r.state, State::Done | State::Failed) {
            t.remaining_steps += r.total_steps.saturating_sub(r.step);
            t.remaining_jobs += 1;
        }
        if r.steps_per_second > 0.0 && r.step > 0 {
            let c = pooled_cost(r.steps_per_second, r.n, r.weight);
            costs.push(c);
            if r.adaptive {
                adaptive_costs.push(c);
            } else {
                fixed_costs.push(c);
            }
            rates.push(r.steps_per_second);
        }
    }
    let running = t.by_state.get(&State::Running).copied().unwrap_or(0);
    t.workers = workers.max(running).max(1);
    t.measured_jobs = costs.len();
    let cost = if costs.is_empty() {
        match assumed_cost {
            Some(c) => c,
            None => return t,
        }
    } else {
        t.steps_per_second = Some(quantile(&mut rates, 0.5));
        let c = quantile(&mut costs, 0.5);
        t.eta_spread = (quantile(&mut costs, 0.84) - quantile(&mut costs, 0.16)) / (2.0 * c);
        c
    };
    // Each kind's own median when some job of that kind ran, else every measured job's.
    let median_or = |v: &mut Vec<f64>| if v.is_empty() { cost } else { quantile(v, 0.5) };
    let (adaptive_cost, fixed_cost) = (median_or(&mut adaptive_costs), median_or(&mut fixed_costs));
    let (mut now, mut later) = (Vec::new(), Vec::new());
    for r in rows.iter_mut() {
        if matches!(r.state, State::Done | State::Failed) {
            continue;
        }
        r.eta_measured = r.steps_per_second > 0.0 && r.step > 0;
        let rate = if r.eta_measured {
            r.steps_per_second
        } else {
            0.0
        };
        // A job never run costs what its kind costs: per planned step an adaptive job is
        // several times cheaper than a fixed-step one.
        let kind_cost = r.weight
            * if r.adaptive {
                adaptive_cost
            } else {
                fixed_cost
            };
        let secs = time_left(r.total_steps.saturating_sub(r.step), r.n, rate, kind_cost);
        r.eta_seconds = Some(secs);
        if t.longest.as_ref().is_none_or(|l| secs > l.1) {
            t.longest = Some((r.name.clone(), secs));
        }
        if r.state == State::Running {
            now.push(secs);
        } else {
            later.push(secs);
        }
    }
    t.eta_seconds = Some(makespan(&now, &mut later, t.workers));
    t
}

/// Seconds a job needs for `left` steps: at its own measured `rate` (steps/s) if it has one
/// (> 0), else at `cost` seconds per step per bubble times its `n` bubbles.
pub fn time_left(left: u64, n: usize, rate: f64, cost: f64) -> f64 {
    if rate > 0.0 {
        left as f64 / rate
    } else {
        left as f64 * cost * n.max(1) as f64
    }
}

/// When the last of `later` ends if the `now` jobs hold a worker each and `later` is handed out
/// longest first to the worker free soonest.
pub fn makespan(now: &[f64], later: &mut [f64], workers: usize) -> f64 {
    let mut free: Vec<f64> = now.to_vec();
    free.resize(free.len().max(workers), 0.0);
    later.sort_by(|a, b| b.total_cmp(a));
    for &t in later.iter() {
        let k = (0..free.len())
            .min_by(|&a, &b| free[a].total_cmp(&free[b]))
            .expect("at least one worker");
        free[k] += t;
    }
    free.into_iter().fold(0.0, f64::max)
}

/// The `p` quantile of `v` (sorted in place; nearest rank with linear interpolation).
pub fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let x = p * (v.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x.fract());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

/// Seconds as `3 h 05 min`, `12 min 30 s` or `45 s`.
pub fn human_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        3600..172_800 => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
        _ => format!("{:.1} days", s as f64 / 86_400.0),
    }
}

/// The table as text: one line per job, then totals and the ETA.
pub fn render(rows: &[Row], totals: &Totals, only_totals: bool) -> String {
    let mut out = String::new();
    if !only_totals {
        let w = rows.iter().map(|r| r.name.len()).max().unwrap_or(4).max(4);
        out.push_str(&format!(
            "{:<w$}  {:<12}  {:<7}  {:>17}  {:>6}  {:>9}  {:>13}  {:>14}  note\n",
            "job", "id", "state", "strain", "done", "steps/s", "elapsed", "left"
        ));
        for r in rows {
            let strain = if r.target_strain > 0.0 {
                format!("{:.3}/{}", r.strain, r.target_strain)
            } else {
                "-".into()
            };
            let rate = if r.steps_per_second > 0.0 {
                format!("{:.0}", r.steps_per_second)
            } else {
                "-".into()
            };
            let mut note = String::new();
            if r.stale {
                note.push_str("process gone; resumes on next run");
            }
            if let Some(h) = &r.host {
                note.push_str(&format!("on {h}"));
            }
            if r.state == State::Damaged {
                note.push_str(&format!(
                    "{}; `durian sweep run` redoes it",
                    r.error.as_deref().unwrap_or("damaged")
                ));
            }
            if r.state == State::Failed {
                note.push_str(r.error.as_deref().unwrap_or("unknown error"));
            }
            let elapsed = if r.wall_seconds > 0.0 {
                human_duration(r.wall_seconds)
            } else {
                "-".into()
            };
            // `~` marks a time estimated from other jobs' cost per bubble-step.
            let left = r.eta_seconds.map_or("-".into(), |e| {
                format!(
                    "{}{}",
                    if r.eta_measured { "" } else { "~" },
                    human_duration(e)
                )
            });
            out.push_str(&format!(
                "{:<w$}  {:<12}  {:<7}  {:>17}  {:>5.1}%  {:>9}  {:>13}  {:>14}  {note}\n",
                r.name,
                r.id,
                r.state.as_str(),
                strain,
                100.0 * r.fraction,
                rate,
                elapsed,
                left,
            ));
        }
    }
    let count = |s: State| totals.by_state.get(&s).copied().unwrap_or(0);
    out.push_str(&format!(
        "total {}: {} done, {} running, {} partial, {} failed, {} pending{}\n",
        totals.jobs,
        count(State::Done),
        count(State::Running),
        count(State::Partial),
        count(State::Failed),
        count(State::Pending),
        match count(State::Damaged) {
            0 => String::new(),
            k => format!(", {k} damaged"),
        }
    ));
    match (totals.eta_seconds, &totals.longest) {
        _ if totals.remaining_steps == 0 => out.push_str("nothing left to run\n"),
        (Some(eta), Some((name, longest))) => out.push_str(&format!(
            "left: {} jobs, {} steps; ETA {} ± {:.0} % on {} worker{} (longest job left: {} \
             {}; costs from {} measured job{})\n",
            totals.remaining_jobs,
            totals.remaining_steps,
            human_duration(eta),
            100.0 * totals.eta_spread,
            totals.workers,
            if totals.workers == 1 { "" } else { "s" },
            name,
            human_duration(*longest),
            totals.measured_jobs,
            if totals.measured_jobs == 1 { "" } else { "s" },
        )),
        _ => out.push_str(&format!(
            "left: {} steps; no rate measured yet, so no ETA\n",
            totals.remaining_steps
        )),
    }
    out
}

/// What `sweep status` prints for sweep `sweep` in `dir`: the `--json` document ([`to_json`]),
/// or a header line and the table ([`render`]).
pub fn status_output(
    sweep: &str,
    dir: &SweepDir,
    rows: &[Row],
    totals: &Totals,
    only_totals: bool,
    json: bool,
) -> String {
    let root = dir.root.display().to_string();
    if json {
        let doc = to_json(sweep, &root, rows, totals);
        return serde_json::to_string_pretty(&doc).expect("status serializes") + "\n";
    }
    format!(
        "sweep {sweep} ({root})\n{}",
        render(rows, totals, only_totals)
    )
}

/// The `sweep status --json` document (schema in `crates/sweep/LAYOUT.md`).
pub fn to_json(sweep: &str, folder: &str, rows: &[Row], totals: &Totals) -> serde_json::Value {
    let jobs: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "name": r.name,
                "id": r.id,
                "state": r.state.as_str(),
                "stale": r.stale,
                "n": r.n,
                "strain": r.strain,
                "target_strain": r.target_strain,
                "fraction": r.fraction,
                "step": r.step,
                "total_steps": r.total_steps,
                "steps_per_second": (r.steps_per_second > 0.0).then_some(r.steps_per_second),
                "elapsed_seconds": r.wall_seconds,
                "eta_seconds": r.eta_seconds,
                "eta_measured": r.eta_measured,
                "host": r.host,
                "error": r.error,
            })
        })
        .collect();
    let by_state: serde_json::Map<String, serde_json::Value> = totals
        .by_state
        .iter()
        .map(|(s, k)| (s.as_str().to_string(), (*k).into()))
        .collect();
    serde_json::json!({
        "format": "durian-sweep-status 1",
        "sweep": sweep,
        "folder": folder,
        "jobs": jobs,
        "totals": {
            "jobs": totals.jobs,
            "by_state": by_state,
            "remaining_jobs": totals.remaining_jobs,
            "remaining_steps": totals.remaining_steps,
            "workers": totals.workers,
            "measured_jobs": totals.measured_jobs,
            "median_steps_per_second": totals.steps_per_second,
            "eta_seconds": totals.eta_seconds,
            "eta_relative_uncertainty": totals.eta_spread,
            "longest_job": totals.longest.as_ref().map(|l| l.0.clone()),
            "longest_job_seconds": totals.longest.as_ref().map(|l| l.1),
        }
    })
}

#[cfg(test)]
mod tests;
