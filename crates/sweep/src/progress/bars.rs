//! The terminal side of progress, the one place of this crate that draws: indicatif bars on
//! stderr for the [`View`]s of `sweep run` ([`SweepBars`]) and `durian run` ([`OneBar`]), and
//! a plain bar for the binary's other commands ([`bar`]).

use super::View;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};
use std::collections::HashMap;
use std::io::{IsTerminal, Write};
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

/// A line on stderr; a closed stderr drops it and the work goes on.
fn say(text: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// An indicatif draw target that writes ANSI to stderr whether or not it is a terminal
/// (`--progress always`).
#[derive(Debug)]
struct AnsiStderr;

impl AnsiStderr {
    /// Moves the cursor `n` cells in the direction of the ANSI code `dir`.
    fn cursor(&self, n: usize, dir: char) -> std::io::Result<()> {
        if n > 0 {
            self.write_str(&format!("\x1b[{n}{dir}"))?;
        }
        Ok(())
    }
}

impl TermLike for AnsiStderr {
    fn width(&self) -> u16 {
        100
    }
    fn move_cursor_up(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'A')
    }
    fn move_cursor_down(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'B')
    }
    fn move_cursor_right(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'C')
    }
    fn move_cursor_left(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'D')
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

/// `sweep run`'s bars: the overall one and one per running job, or plain stderr lines.
pub struct SweepBars {
    bars: Option<(MultiProgress, ProgressBar)>,
    jobs: Mutex<HashMap<String, ProgressBar>>,
}

impl SweepBars {
    /// Bars (`bars`) for sweep `sweep` of `steps` planned steps, or plain lines.
    pub fn new(bars: bool, sweep: &str, steps: u64) -> SweepBars {
        let bars = bars.then(|| {
            let target = if std::io::stderr().is_terminal() {
                ProgressDrawTarget::stderr_with_hz(4)
            } else {
                ProgressDrawTarget::term_like_with_hz(Box::new(AnsiStderr), 4)
            };
            let multi = MultiProgress::with_draw_target(target);
            let overall = multi.add(ProgressBar::new(steps.max(1)));
            overall.set_style(
                ProgressStyle::with_template(
                    "{prefix:.bold} [{bar:30.cyan/blue}] {percent:>3}% {msg} · {elapsed}",
                )
                .expect("template")
                .progress_chars("=> "),
            );
            overall.set_prefix(sweep.to_string());
            (multi, overall)
        });
        SweepBars {
            bars,
            jobs: Mutex::new(HashMap::new()),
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

impl View for SweepBars {
    fn has_bars(&self) -> bool {
        self.bars.is_some()
    }
    fn line(&self, text: &str) {
        match &self.bars {
            Some((multi, _)) => {
                let _ = multi.println(text);
            }
            None => say(text),
        }
    }
    fn advance(&self, steps: u64) {
        if let Some((_, overall)) = &self.bars {
            overall.inc(steps);
        }
    }
    fn overall(&self, message: &str) {
        if let Some((_, overall)) = &self.bars {
            overall.set_message(message.to_string());
        }
    }
    fn job_bar(&self, id: &str, name: &str, len: u64) {
        if let Some((multi, overall)) = &self.bars {
            let bar = multi.insert_after(overall, ProgressBar::new(len));
            bar.set_style(
                ProgressStyle::with_template("  {prefix:32} [{bar:24}] {msg}")
                    .expect("template")
                    .progress_chars("=> "),
            );
            bar.set_prefix(name.to_string());
            self.jobs.lock().expect("bars").insert(id.to_string(), bar);
        }
    }
    fn job_bar_at(&self, id: &str, position: u64, message: &str) {
        if let Some(bar) = self.jobs.lock().expect("bars").get(id) {
            bar.set_position(position);
            bar.set_message(message.to_string());
        }
    }
    fn job_bar_gone(&self, id: &str) {
        if let Some(bar) = self.jobs.lock().expect("bars").remove(id) {
            bar.finish_and_clear();
            if let Some((multi, _)) = &self.bars {
                multi.remove(&bar);
            }
        }
    }
}

/// `durian run`'s one bar; lines are printed with the bar suspended.
pub struct OneBar(pub ProgressBar);

impl View for OneBar {
    fn line(&self, text: &str) {
        self.0.suspend(|| say(text));
    }
    fn job_bar_at(&self, _id: &str, position: u64, message: &str) {
        self.0.set_position(position);
        self.0.set_message(message.to_string());
    }
}
