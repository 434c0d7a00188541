//! The `sweep status` view: one row per job from its own `status.json` (plus a non-blocking look
//! at its lock, to tell a live run from one whose process was killed), totals, and an ETA in
//! steps: remaining steps over the measured steps per second, divided among parallel jobs.

use crate::grid::{Job, Plan};
use crate::layout::{self, SweepDir};
use crate::lock;
use crate::status::{JobStatus, State};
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
    /// Strain reached.
    pub strain: f64,
    /// Strain to reach.
    pub target_strain: f64,
    /// Fraction done.
    pub fraction: f64,
    /// Steps done.
    pub step: u64,
    /// Steps of the whole job (estimated).
    pub total_steps: u64,
    /// Latest measured steps per second (0 if never run).
    pub steps_per_second: f64,
    /// Failure or stop reason.
    pub error: Option<String>,
    /// Host running it, when running.
    pub host: Option<String>,
}

/// Rows for every job of the plan, in plan order.
pub fn rows(plan: &Plan, dir: &SweepDir) -> Vec<Row> {
    plan.jobs.iter().map(|j| row(j, dir)).collect()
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
    };
    if let Some(s) = status {
        r.state = s.state;
        r.strain = s.strain;
        r.fraction = s.fraction;
        r.step = s.step;
        r.steps_per_second = s.steps_per_second;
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
    /// Steps per second of one job thread, from every job that measured it (step-weighted).
    pub steps_per_second: Option<f64>,
    /// Seconds left at `parallel` jobs at once, if a rate is known.
    pub eta_seconds: Option<f64>,
}

/// Sums the rows; `parallel` is the number of jobs run at once (for the ETA).
pub fn totals(rows: &[Row], parallel: usize) -> Totals {
    let mut t = Totals {
        jobs: rows.len(),
        ..Totals::default()
    };
    let (mut steps, mut secs) = (0.0, 0.0);
    for r in rows {
        *t.by_state.entry(r.state).or_default() += 1;
        if !matches!(r.state, State::Done | State::Failed) {
            t.remaining_steps += r.total_steps.saturating_sub(r.step);
        }
        if r.steps_per_second > 0.0 && r.step > 0 {
            steps += r.step as f64;
            secs += r.step as f64 / r.steps_per_second;
        }
    }
    if secs > 0.0 {
        let rate = steps / secs;
        t.steps_per_second = Some(rate);
        let running = t.by_state.get(&State::Running).copied().unwrap_or(0);
        let parallel = parallel.max(running).max(1) as f64;
        t.eta_seconds = Some(t.remaining_steps as f64 / rate / parallel);
    }
    t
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
pub fn render(rows: &[Row], totals: &Totals, parallel: usize, only_totals: bool) -> String {
    let mut out = String::new();
    if !only_totals {
        let w = rows.iter().map(|r| r.name.len()).max().unwrap_or(4).max(4);
        out.push_str(&format!(
            "{:<w$}  {:<12}  {:<7}  {:>17}  {:>6}  {:>9}  note\n",
            "job", "id", "state", "strain", "done", "steps/s"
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
            out.push_str(&format!(
                "{:<w$}  {:<12}  {:<7}  {:>17}  {:>5.1}%  {:>9}  {note}\n",
                r.name,
                r.id,
                r.state.as_str(),
                strain,
                100.0 * r.fraction,
                rate,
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
    match (totals.eta_seconds, totals.steps_per_second) {
        _ if totals.remaining_steps == 0 => out.push_str("nothing left to run\n"),
        (Some(eta), Some(rate)) => out.push_str(&format!(
            "left: {} steps; ETA {} at {} jobs at once ({:.0} steps/s per job measured)\n",
            totals.remaining_steps,
            human_duration(eta),
            parallel.max(count(State::Running)).max(1),
            rate
        )),
        _ => out.push_str(&format!(
            "left: {} steps; no rate measured yet, so no ETA\n",
            totals.remaining_steps
        )),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_well() {
        assert_eq!(human_duration(45.2), "45 s");
        assert_eq!(human_duration(750.0), "12 min 30 s");
        assert_eq!(human_duration(3.0 * 3600.0 + 300.0), "3 h 05 min");
    }
}
