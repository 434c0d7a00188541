//! What the progress of a run shows, worked out from the runner's events ([`Observer`]): the
//! counts, the overall ETA, each job's bar and every log line, for any [`View`] to draw.
//!
//! [`SweepProgress`] (`sweep run`): an overall bar of planned steps with the jobs finished,
//! running and failed and an ETA, a bar per running job, and one line per finish and note
//! (without bars, per start too). [`RunProgress`] (`durian run`): one job's bar and its notes.
//! `bars` draws them on a terminal (indicatif); nothing else in this crate does.

pub mod bars;

use crate::grid::Job;
use crate::report;
use crate::runner::{Observer, Outcome};
use durian_core::Progress;
use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Draws what a [`SweepProgress`] or [`RunProgress`] shows: bars, or lines only. Called from
/// any worker thread; a bar method for a job without a bar does nothing.
pub trait View: Sync {
    /// Whether bars are drawn; without them every start and resume is a line of its own.
    fn has_bars(&self) -> bool {
        false
    }
    /// A log line (above the bars, if any).
    fn line(&self, text: &str);
    /// Moves the overall bar on by `steps` planned steps.
    fn advance(&self, _steps: u64) {}
    /// Sets the overall bar's message.
    fn overall(&self, _message: &str) {}
    /// Adds a bar of `len` for job `id`, labelled `name`.
    fn job_bar(&self, _id: &str, _name: &str, _len: u64) {}
    /// Moves job `id`'s bar to `position`, with `message`.
    fn job_bar_at(&self, _id: &str, _position: u64, _message: &str) {}
    /// Removes job `id`'s bar.
    fn job_bar_gone(&self, _id: &str) {}
}

/// The progress of `sweep run` on a [`View`].
pub struct SweepProgress<'a> {
    view: &'a dyn View,
    /// Jobs started and not finished (those with a bar).
    running: Mutex<HashSet<String>>,
    /// Last step seen per job, to advance the overall bar by differences.
    seen: Mutex<HashMap<String, u64>>,
    finished: AtomicUsize,
    failed: AtomicUsize,
    total: usize,
    eta: Mutex<Eta>,
}

/// The overall bar's ETA, from the same model as `sweep status` (a bar's own rate swings with
/// every burst of a resumed job): running jobs at their measured rates, jobs not started at the
/// median cost per bubble-step × N, scheduled longest first on the workers.
struct Eta {
    workers: usize,
    /// Every selected job not finished: id → (remaining steps, N, measured steps/s or 0, its
    /// relative cost per bubble-step).
    left: HashMap<String, (u64, usize, f64, f64)>,
    /// Measured costs (s per step per bubble, over the job's relative cost) of jobs that ran.
    costs: HashMap<String, f64>,
    shown: Option<Instant>,
}

impl Eta {
    fn seconds(&self) -> Option<f64> {
        let mut costs: Vec<f64> = self.costs.values().copied().collect();
        if costs.is_empty() {
            return None;
        }
        let cost = report::quantile(&mut costs, 0.5);
        let (mut now, mut later) = (Vec::new(), Vec::new());
        for &(left, n, rate, weight) in self.left.values() {
            let secs = report::time_left(left, n, rate, cost * weight);
            if rate > 0.0 {
                now.push(secs);
            } else {
                later.push(secs);
            }
        }
        Some(report::makespan(&now, &mut later, self.workers))
    }
}

impl<'a> SweepProgress<'a> {
    /// Progress of the selected `jobs` on `workers` workers, drawn on `view` (whose overall bar
    /// counts the jobs' planned steps).
    pub fn new(view: &'a dyn View, jobs: &[&Job], workers: usize) -> SweepProgress<'a> {
        view.overall(&format!("jobs 0/{}", jobs.len()));
        SweepProgress {
            view,
            running: Mutex::new(HashSet::new()),
            seen: Mutex::new(HashMap::new()),
            finished: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            total: jobs.len(),
            eta: Mutex::new(Eta {
                workers: workers.max(1),
                left: jobs
                    .iter()
                    .map(|j| {
                        let w = report::job_relative_cost(j);
                        (j.id.clone(), (j.total_steps, j.scene.n(), 0.0, w))
                    })
                    .collect(),
                costs: HashMap::new(),
                shown: None,
            }),
        }
    }

    /// Moves the overall bar to this job's step `step`.
    fn advance(&self, job: &Job, step: u64) {
        let mut seen = self.seen.lock().expect("seen");
        let last = seen.entry(job.id.clone()).or_insert(0);
        let step = step.min(job.total_steps);
        self.view.advance(step.saturating_sub(*last));
        *last = (*last).max(step);
    }

    fn overall_message(&self) {
        if !self.view.has_bars() {
            return;
        }
        let running = self.running.lock().expect("running").len();
        let eta = match self.eta.lock().expect("eta").seconds() {
            Some(s) => format!(" · ETA {}", report::human_duration(s)),
            None => " · ETA after the first rates".to_string(),
        };
        self.view.overall(&format!(
            "jobs {}/{} · {running} running · {} failed{eta}",
            self.finished.load(Ordering::SeqCst),
            self.total,
            self.failed.load(Ordering::SeqCst)
        ));
    }

    /// Records a job's progress for the ETA, and refreshes the overall line once a second.
    fn eta_progress(&self, job: &Job, step: u64, rate: f64) {
        let refresh = {
            let mut eta = self.eta.lock().expect("eta");
            let (n, w) = (job.scene.n(), report::job_relative_cost(job));
            eta.left.insert(
                job.id.clone(),
                (job.total_steps.saturating_sub(step), n, rate, w),
            );
            if rate > 0.0 {
                eta.costs
                    .insert(job.id.clone(), report::pooled_cost(rate, n, w));
            }
            let due = eta.shown.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0);
            if due {
                eta.shown = Some(Instant::now());
            }
            due
        };
        if refresh {
            self.overall_message();
        }
    }
}

impl Observer for SweepProgress<'_> {
    fn planned(&self, selected: &[&Job], already_done: usize) {
        self.view.line(&format!(
            "{} jobs selected, {already_done} already done",
            selected.len()
        ));
    }

    fn job_started(&self, job: &Job, from: Option<Progress>) {
        if let Some(p) = from {
            self.advance(job, job.planned_steps_done(p.step, p.fraction));
        }
        if !self.view.has_bars() {
            self.view.line(&match from {
                Some(p) => format!("resume {} from strain {:.3}", job.name, p.strain),
                None => format!("start  {}", job.name),
            });
            return;
        }
        let len = (1000.0 * job.target_strain().max(1.0)) as u64;
        self.view.job_bar(&job.id, &job.name, len);
        self.running.lock().expect("running").insert(job.id.clone());
        self.overall_message();
    }

    fn job_progress(&self, job: &Job, p: &Progress, steps_per_second: f64) {
        let planned = job.planned_steps_done(p.step, p.fraction);
        self.advance(job, planned);
        let rate = job.planned_rate(p.step, p.fraction, steps_per_second);
        self.eta_progress(job, planned, rate);
        if !self.view.has_bars() {
            return;
        }
        let target = job.target_strain();
        if target > 0.0 {
            self.view.job_bar_at(
                &job.id,
                (1000.0 * p.strain) as u64,
                &format!(
                    "strain {:.3}/{target} · {steps_per_second:.0} steps/s",
                    p.strain
                ),
            );
        } else {
            self.view.job_bar_at(
                &job.id,
                (1000.0 * p.fraction) as u64,
                &format!("time {:.1} · {steps_per_second:.0} steps/s", p.time),
            );
        }
    }

    fn job_finished(&self, job: &Job, outcome: &Outcome) {
        {
            let mut eta = self.eta.lock().expect("eta");
            if let Outcome::Done {
                steps_per_second, ..
            } = outcome
            {
                if *steps_per_second > 0.0 {
                    let w = report::job_relative_cost(job);
                    let cost = report::pooled_cost(*steps_per_second, job.scene.n(), w);
                    eta.costs.insert(job.id.clone(), cost);
                }
            }
            if !matches!(outcome, Outcome::Interrupted { .. } | Outcome::Locked) {
                eta.left.remove(&job.id);
            }
        }
        if self.running.lock().expect("running").remove(&job.id) {
            self.view.job_bar_gone(&job.id);
        }
        let n = match outcome {
            Outcome::Interrupted { .. } | Outcome::Locked => self.finished.load(Ordering::SeqCst),
            _ => {
                self.advance(job, job.total_steps);
                self.finished.fetch_add(1, Ordering::SeqCst) + 1
            }
        };
        let text = match outcome {
            Outcome::Done {
                wall_seconds,
                steps_per_second,
            } => Some(format!(
                "[{n}/{}] done    {} ({:.1} s, {:.0} steps/s)",
                self.total, job.name, wall_seconds, steps_per_second
            )),
            Outcome::Failed(e) => {
                self.failed.fetch_add(1, Ordering::SeqCst);
                Some(format!("[{n}/{}] FAILED  {}: {e}", self.total, job.name))
            }
            Outcome::SkippedFailed(_) => {
                self.failed.fetch_add(1, Ordering::SeqCst);
                None
            }
            Outcome::Interrupted { strain } => Some(format!(
                "stopped {} at strain {strain:.3} (checkpointed)",
                job.name
            )),
            Outcome::Locked => Some(format!("skipped {} (another process holds it)", job.name)),
            Outcome::AlreadyDone => None,
        };
        if let Some(t) = text {
            self.view.line(&t);
        }
        self.overall_message();
    }

    fn note(&self, job: &Job, text: &str) {
        self.view.line(&format!("note    {}: {text}", job.name));
    }
}

/// The progress of `durian run` on a [`View`]: the job's bar of [`RunProgress::BAR_LEN`]
/// (its fraction done), a line when it resumes, and its notes.
pub struct RunProgress<'a>(pub &'a dyn View);

impl RunProgress<'_> {
    /// Length of the job's bar: the fraction done in thousandths.
    pub const BAR_LEN: u64 = 1000;
}

impl Observer for RunProgress<'_> {
    fn job_started(&self, _job: &Job, from: Option<Progress>) {
        if let Some(p) = from {
            self.0.line(&format!(
                "durian run: resuming from checkpoint at step {} strain {}",
                p.step, p.strain
            ));
        }
    }

    fn job_progress(&self, job: &Job, p: &Progress, steps_per_second: f64) {
        self.0.job_bar_at(
            &job.id,
            (p.fraction * Self::BAR_LEN as f64) as u64,
            &format!("{:.3}  {steps_per_second:.0} steps/s", p.strain),
        );
    }

    fn note(&self, _job: &Job, text: &str) {
        self.0.line(&format!("note: {text}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{expand, SweepSpec};

    /// A view without bars that keeps its lines.
    #[derive(Default)]
    struct Lines(Mutex<Vec<String>>);

    impl View for Lines {
        fn line(&self, text: &str) {
            self.0.lock().unwrap().push(text.to_string());
        }
    }

    #[test]
    fn without_bars_every_event_is_a_line() {
        let spec = SweepSpec::from_str_named(
            "[base]\nn = 40\nstrain = 2\n[axes]\nphi = [0.85, 0.9]\n",
            "t",
        );
        let plan = expand(&spec.unwrap()).unwrap();
        let jobs: Vec<&Job> = plan.jobs.iter().collect();
        let view = Lines::default();
        let p = SweepProgress::new(&view, &jobs, 2);
        p.planned(&jobs, 0);
        p.job_started(jobs[0], None);
        p.note(jobs[0], "resumed");
        let done = Outcome::Done {
            wall_seconds: 1.25,
            steps_per_second: 40.0,
        };
        p.job_finished(jobs[0], &done);
        p.job_finished(jobs[1], &Outcome::Failed("diverged".into()));
        let (a, b) = (&jobs[0].name, &jobs[1].name);
        assert_eq!(
            *view.0.lock().unwrap(),
            [
                "2 jobs selected, 0 already done".to_string(),
                format!("start  {a}"),
                format!("note    {a}: resumed"),
                format!("[1/2] done    {a} (1.2 s, 40 steps/s)"),
                format!("[2/2] FAILED  {b}: diverged"),
            ]
        );
    }
}
