//! Progress display shared by the commands: the bar of `durian run` and `durian accuracy`
//! ([`bar`]), and the sweep's overall and per-job bars, or one stderr line per event when
//! stderr is not a terminal ([`SweepProgress`]).

use durian_sweep::{report, Job, Observer, Outcome};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::HashMap;
use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A bar of `len` on stderr with the indicatif `template`, or a hidden one when `quiet`.
pub fn bar(quiet: bool, len: u64, template: &str) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr())
    };
    bar.set_style(ProgressStyle::with_template(template).expect("valid template"));
    bar
}

/// An indicatif draw target that writes ANSI to stderr whether or not it is a terminal
/// (`--progress always`).
#[derive(Debug)]
struct AnsiStderr;

impl indicatif::TermLike for AnsiStderr {
    fn width(&self) -> u16 {
        100
    }
    fn move_cursor_up(&self, n: usize) -> std::io::Result<()> {
        if n > 0 {
            self.write_str(&format!("\x1b[{n}A"))?;
        }
        Ok(())
    }
    fn move_cursor_down(&self, n: usize) -> std::io::Result<()> {
        if n > 0 {
            self.write_str(&format!("\x1b[{n}B"))?;
        }
        Ok(())
    }
    fn move_cursor_right(&self, n: usize) -> std::io::Result<()> {
        if n > 0 {
            self.write_str(&format!("\x1b[{n}C"))?;
        }
        Ok(())
    }
    fn move_cursor_left(&self, n: usize) -> std::io::Result<()> {
        if n > 0 {
            self.write_str(&format!("\x1b[{n}D"))?;
        }
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(&format!("{s}\n"))
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        std::io::stderr().write_all(s.as_bytes())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        self.write_str("\r\x1b[2K")
    }
    fn flush(&self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Progress for `sweep run`: bars, or one stderr line per event.
pub struct SweepProgress {
    bars: Option<(MultiProgress, ProgressBar)>,
    per_job: Mutex<HashMap<String, ProgressBar>>,
    /// Last step seen per job, to advance the overall bar by differences.
    seen: Mutex<HashMap<String, u64>>,
    finished: AtomicUsize,
    failed: AtomicUsize,
    total: usize,
    eta: Mutex<Eta>,
}

/// The overall bar's ETA, from the same model as `sweep status` (indicatif's own swings with
/// every burst of a resumed job): running jobs at their measured rates, jobs not started at the
/// median cost per bubble-step × N, scheduled longest first on the workers.
struct Eta {
    workers: usize,
    /// Every selected job not finished: id → (remaining steps, N, measured steps/s or 0, its
    /// relative cost per bubble-step).
    left: HashMap<String, (u64, usize, f64, f64)>,
    /// Measured costs (s per step per bubble, over the job's relative cost) of jobs that ran.
    costs: HashMap<String, f64>,
    shown: Option<std::time::Instant>,
}

impl Eta {
    fn seconds(&self) -> Option<f64> {
        let mut costs: Vec<f64> = self.costs.values().copied().collect();
        if costs.is_empty() {
            return None;
        }
        let cost = durian_sweep::report::quantile(&mut costs, 0.5);
        let (mut now, mut later) = (Vec::new(), Vec::new());
        for &(left, n, rate, weight) in self.left.values() {
            let secs = durian_sweep::report::time_left(left, n, rate, cost * weight);
            if rate > 0.0 {
                now.push(secs);
            } else {
                later.push(secs);
            }
        }
        Some(durian_sweep::report::makespan(
            &now,
            &mut later,
            self.workers,
        ))
    }
}

impl SweepProgress {
    /// Bars (`bars`) or plain lines for the selected `jobs` of sweep `sweep`.
    pub fn new(bars: bool, jobs: &[&Job], sweep: &str, workers: usize) -> SweepProgress {
        let bars = bars.then(|| {
            let target = if std::io::stderr().is_terminal() {
                ProgressDrawTarget::stderr_with_hz(4)
            } else {
                ProgressDrawTarget::term_like_with_hz(Box::new(AnsiStderr), 4)
            };
            let multi = MultiProgress::with_draw_target(target);
            let steps: u64 = jobs.iter().map(|j| j.total_steps).sum();
            let overall = multi.add(ProgressBar::new(steps.max(1)));
            overall.set_style(
                ProgressStyle::with_template(
                    "{prefix:.bold} [{bar:30.cyan/blue}] {percent:>3}% {msg} · {elapsed}",
                )
                .expect("template")
                .progress_chars("=> "),
            );
            overall.set_prefix(sweep.to_string());
            overall.set_message(format!("jobs 0/{}", jobs.len()));
            (multi, overall)
        });
        SweepProgress {
            bars,
            per_job: Mutex::new(HashMap::new()),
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

    fn line(&self, text: &str) {
        match &self.bars {
            Some((multi, _)) => {
                let _ = multi.println(text);
            }
            None => say!("{text}"),
        }
    }

    /// Moves the overall bar to this job's step `step`.
    fn advance(&self, job: &Job, step: u64) {
        let mut seen = self.seen.lock().expect("seen");
        let last = seen.entry(job.id.clone()).or_insert(0);
        let step = step.min(job.total_steps);
        if let Some((_, overall)) = &self.bars {
            overall.inc(step.saturating_sub(*last));
        }
        *last = (*last).max(step);
    }

    fn overall_message(&self) {
        if let Some((_, overall)) = &self.bars {
            let running = self.per_job.lock().expect("bars").len();
            let eta = match self.eta.lock().expect("eta").seconds() {
                Some(s) => format!(" · ETA {}", durian_sweep::report::human_duration(s)),
                None => " · ETA after the first rates".to_string(),
            };
            overall.set_message(format!(
                "jobs {}/{} · {running} running · {} failed{eta}",
                self.finished.load(Ordering::SeqCst),
                self.total,
                self.failed.load(Ordering::SeqCst)
            ));
        }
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
                eta.shown = Some(std::time::Instant::now());
            }
            due
        };
        if refresh {
            self.overall_message();
        }
    }

    /// Clears the bars.
    pub fn finish(&self) {
        if let Some((multi, overall)) = &self.bars {
            overall.abandon();
            let _ = multi.clear();
        }
    }
}

impl Observer for SweepProgress {
    fn planned(&self, selected: &[&Job], already_done: usize) {
        self.line(&format!(
            "{} jobs selected, {already_done} already done",
            selected.len()
        ));
    }

    fn job_started(&self, job: &Job, from: Option<durian_core::Progress>) {
        if let Some(p) = from {
            self.advance(job, job.planned_steps_done(p.step, p.fraction));
        }
        let what = match from {
            Some(p) => format!("resume {} from strain {:.3}", job.name, p.strain),
            None => format!("start  {}", job.name),
        };
        match &self.bars {
            Some((multi, overall)) => {
                let len = (1000.0 * job.target_strain().max(1.0)) as u64;
                let bar = multi.insert_after(overall, ProgressBar::new(len));
                bar.set_style(
                    ProgressStyle::with_template("  {prefix:32} [{bar:24}] {msg}")
                        .expect("template")
                        .progress_chars("=> "),
                );
                bar.set_prefix(job.name.clone());
                self.per_job
                    .lock()
                    .expect("bars")
                    .insert(job.id.clone(), bar);
                self.overall_message();
            }
            None => self.line(&what),
        }
    }

    fn job_progress(&self, job: &Job, p: &durian_core::Progress, steps_per_second: f64) {
        let planned = job.planned_steps_done(p.step, p.fraction);
        self.advance(job, planned);
        let rate = job.planned_rate(p.step, p.fraction, steps_per_second);
        self.eta_progress(job, planned, rate);
        if let Some(bar) = self.per_job.lock().expect("bars").get(&job.id) {
            let target = job.target_strain();
            if target > 0.0 {
                bar.set_position((1000.0 * p.strain) as u64);
                bar.set_message(format!(
                    "strain {:.3}/{target} · {steps_per_second:.0} steps/s",
                    p.strain
                ));
            } else {
                bar.set_position((1000.0 * p.fraction) as u64);
                bar.set_message(format!(
                    "time {:.1} · {steps_per_second:.0} steps/s",
                    p.time
                ));
            }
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
        if let Some(bar) = self.per_job.lock().expect("bars").remove(&job.id) {
            bar.finish_and_clear();
            if let Some((multi, _)) = &self.bars {
                multi.remove(&bar);
            }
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
            self.line(&t);
        }
        self.overall_message();
    }

    fn note(&self, job: &Job, text: &str) {
        self.line(&format!("note    {}: {text}", job.name));
    }
}

/// Progress for `durian run`: one bar (hidden with `--quiet`) and the job's notes as lines.
pub struct RunProgress {
    bar: ProgressBar,
}

impl RunProgress {
    /// A bar on stderr, or a hidden one when `quiet`.
    pub fn new(quiet: bool) -> RunProgress {
        RunProgress {
            bar: bar(quiet, 1000, "{bar:40} {percent:>3}% strain {msg} eta {eta}"),
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    fn line(&self, text: &str) {
        self.bar.suspend(|| say!("{text}"));
    }
}

impl Observer for RunProgress {
    fn job_started(&self, _job: &Job, from: Option<durian_core::Progress>) {
        if let Some(p) = from {
            self.line(&format!(
                "durian run: resuming from checkpoint at step {} strain {}",
                p.step, p.strain
            ));
        }
    }

    fn job_progress(&self, _job: &Job, p: &durian_core::Progress, steps_per_second: f64) {
        self.bar.set_position((p.fraction * 1000.0) as u64);
        self.bar
            .set_message(format!("{:.3}  {steps_per_second:.0} steps/s", p.strain));
    }

    fn note(&self, _job: &Job, text: &str) {
        self.line(&format!("note: {text}"));
    }
}
