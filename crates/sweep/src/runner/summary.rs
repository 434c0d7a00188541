//! `sweep run`'s two ends: its flags checked into [`RunOptions`] and a selection ([`RunFlags`]),
//! and what the finished run says ([`RunReport::summary`]) and how it ended ([`RunEnd`]).

use super::{Outcome, RunOptions, RunReport};
use crate::error::SweepError;
use crate::grid::{Job, Plan, Shard};
use crate::layout::SweepDir;
use crate::spec::RunSettings;
use crate::StopFlag;
use std::time::Duration;

/// `sweep run`'s flags as given; `None` takes the sweep file's `[run]` (or the machine's cores).
#[derive(Clone, Debug, Default)]
pub struct RunFlags {
    /// `--jobs`.
    pub jobs: Option<usize>,
    /// `--checkpoint-wall`, seconds.
    pub checkpoint_wall: Option<f64>,
    /// `--checkpoint-strain`.
    pub checkpoint_strain: Option<f64>,
    /// `--retry-failed`.
    pub retry_failed: bool,
    /// `--no-wait`.
    pub no_wait: bool,
    /// `--thermo-every`, seconds.
    pub thermo_every: f64,
    /// `--shard`.
    pub shard: Option<Shard>,
    /// `--job`, each a name, id or folder name.
    pub select: Vec<String>,
}

impl RunFlags {
    /// The selected jobs of `plan` and the options to run them with, every flag checked (an
    /// error names it) against the sweep file's `run` settings; at most one thread per job.
    pub fn resolve<'p>(
        &self,
        plan: &'p Plan,
        run: &RunSettings,
    ) -> Result<(Vec<&'p Job>, RunOptions), SweepError> {
        let wall = self.checkpoint_wall.unwrap_or(run.checkpoint_wall);
        let strain = self.checkpoint_strain.unwrap_or(run.checkpoint_strain);
        RunSettings::check_checkpoint_wall("--checkpoint-wall", wall).map_err(SweepError::Usage)?;
        if !(strain.is_finite() && strain > 0.0) {
            return Err(SweepError::Usage("--checkpoint-strain must be > 0".into()));
        }
        if self.jobs == Some(0) {
            return Err(SweepError::Usage("--jobs must be ≥ 1".into()));
        }
        let jobs = plan.select(self.shard, &self.select)?;
        let opts = RunOptions {
            jobs: self
                .jobs
                .unwrap_or_else(crate::cores)
                .min(jobs.len().max(1)),
            checkpoint_wall: Duration::try_from_secs_f64(wall)
                .map_err(|e| SweepError::Usage(format!("--checkpoint-wall {wall}: {e}")))?,
            checkpoint_strain: strain,
            retry_failed: self.retry_failed,
            wait_for_locked: !self.no_wait,
            thermo_every: check_thermo_every(self.thermo_every)?,
        };
        Ok((jobs, opts))
    }
}

/// `--thermo-every` as a duration: [0, 1e9] seconds, named with the range (a value such as
/// 1e300 is echoed in exponent form, not as 300 digits).
fn check_thermo_every(seconds: f64) -> Result<Duration, SweepError> {
    if !(0.0..=1e9).contains(&seconds) {
        return Err(SweepError::Usage(format!(
            "--thermo-every {seconds:e}: must be in [0, 1e9] seconds (0: no thermo lines)"
        )));
    }
    Ok(Duration::from_secs_f64(seconds))
}

/// How a run ended, as its exit status tells it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// Every selected job is done.
    Done,
    /// Some job failed.
    Failed,
    /// An I/O error stopped the run; the message says which jobs and why.
    IoError(String),
    /// A signal stopped it after checkpointing ([`crate::EXIT_INTERRUPTED`]).
    Stopped,
    /// Selected jobs held by another process are not done ([`crate::EXIT_INTERRUPTED`]).
    Locked,
}

impl RunEnd {
    /// The exit status of `sweep run` and `durian run` that ended so: 0, 1 for a failed job,
    /// [`crate::EXIT_INTERRUPTED`] to be run again; an I/O error is an error, its message.
    pub fn exit_code(self) -> Result<u8, String> {
        match self {
            RunEnd::Done => Ok(0),
            RunEnd::Failed => Ok(1),
            RunEnd::IoError(message) => Err(message),
            RunEnd::Stopped | RunEnd::Locked => Ok(crate::EXIT_INTERRUPTED),
        }
    }
}

impl RunReport {
    /// The lines a run of `selected` jobs of `sweep` (results in `dir`) with `opts` ends with,
    /// and how it ended (`stop` raised: by a signal); without `retry_failed` the lines say how
    /// to run failed jobs again.
    pub fn summary(
        &self,
        selected: usize,
        sweep: &str,
        dir: &SweepDir,
        opts: &RunOptions,
        stop: &StopFlag,
    ) -> (Vec<String>, RunEnd) {
        let done_now = self.count(|o| matches!(o, Outcome::Done { .. }));
        // Done before this run, reached or not: a stopped run may never reach them.
        let reached_done = self.count(|o| matches!(o, Outcome::AlreadyDone));
        let already = self.done_before.max(reached_done);
        let failed: Vec<_> = self
            .outcomes
            .iter()
            .filter_map(|(n, o)| match o {
                Outcome::Failed(e) | Outcome::SkippedFailed(e) => Some((n, e)),
                _ => None,
            })
            .collect();
        let interrupted = self.count(|o| matches!(o, Outcome::Interrupted { .. }));
        let locked = self.count(|o| matches!(o, Outcome::Locked));
        let not_started = selected
            .saturating_sub(self.outcomes.len() - reached_done + already + self.io_errors.len());
        // A job an I/O error stopped counts as failed (its progress line said FAILED), and says why.
        let io_stopped = self.io_errors.len();
        let io_note = if io_stopped > 0 {
            format!(" ({io_stopped} stopped by an I/O error)")
        } else {
            String::new()
        };
        let mut lines = vec![format!(
            "sweep {sweep}: {selected} jobs selected: {done_now} done now, {already} already \
             done, {} failed{io_note}, {interrupted} checkpointed and stopped, {locked} held by \
             another process; results in {}",
            failed.len() + io_stopped,
            dir.root.display()
        )];
        for (name, err) in &failed {
            lines.push(format!("  failed {name}: {err}"));
        }
        if !failed.is_empty() && !opts.retry_failed {
            lines.push(
                "  (fix the cause, then run again with --retry-failed; a changed scene key makes \
                 new jobs with new ids instead, and the failed ones stay as they are)"
                    .into(),
            );
        }
        let end = if !self.io_errors.is_empty() {
            RunEnd::IoError(format!(
                "the run stopped on an I/O error; every job keeps its last checkpoint:\n  {}",
                self.io_errors.join("\n  ")
            ))
        } else if stop.is_raised() {
            lines.push(format!(
                "stopped by a signal: {interrupted} running job(s) checkpointed, {not_started} \
                 not started; run the same command again to resume"
            ));
            RunEnd::Stopped
        } else if !failed.is_empty() {
            RunEnd::Failed
        } else if locked > 0 {
            lines.push(format!(
                "{locked} selected job(s) held by another process and not done (--no-wait \
                 skipped them); run again later, or without --no-wait to wait and take them over"
            ));
            RunEnd::Locked
        } else {
            RunEnd::Done
        };
        (lines, end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(report: &RunReport, retry_failed: bool, stop: &StopFlag) -> (Vec<String>, RunEnd) {
        let opts = RunOptions {
            retry_failed,
            ..RunOptions::default()
        };
        let dir = SweepDir::new("results".as_ref(), "t");
        report.summary(3, "t", &dir, &opts, stop)
    }

    #[test]
    fn the_end_of_a_run_says_what_failed_and_how_to_go_on() {
        let mut report = RunReport {
            outcomes: vec![
                ("a".into(), Outcome::AlreadyDone),
                ("b".into(), Outcome::Failed("diverged".into())),
            ],
            ..RunReport::default()
        };
        let (lines, end) = summary(&report, false, &StopFlag::new());
        assert_eq!(end, RunEnd::Failed);
        assert!(
            lines[0].starts_with("sweep t: 3 jobs selected: 0 done now, 1 already done, 1 failed,")
        );
        assert_eq!(lines[1], "  failed b: diverged");
        assert!(lines[2].contains("--retry-failed"), "{lines:?}");
        assert_eq!(summary(&report, true, &StopFlag::new()).0.len(), 2);

        let stop = StopFlag::new();
        stop.raise();
        let (lines, end) = summary(&report, true, &stop);
        assert_eq!(end, RunEnd::Stopped);
        assert!(lines[2].contains("1 not started"), "{lines:?}");

        // An I/O error ends the run before the stop is reported, and counts as a failure.
        report.io_errors.push("c: disk full".into());
        let (lines, end) = summary(&report, true, &stop);
        assert!(
            lines[0].contains("2 failed (1 stopped by an I/O error)"),
            "{lines:?}"
        );
        let RunEnd::IoError(message) = end else {
            panic!("{end:?}")
        };
        assert!(
            message.ends_with("checkpoint:\n  c: disk full"),
            "{message}"
        );
        assert_eq!(RunEnd::Locked.exit_code(), Ok(crate::EXIT_INTERRUPTED));
    }
}
