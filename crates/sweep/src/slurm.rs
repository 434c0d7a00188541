//! SLURM job-array scripts: task `i` of `n` runs `durian sweep run --shard i/n` on the same
//! sweep file and results folder, so `status` and `collect` work unchanged.
//!
//! Two signals, two meanings:
//! - **time limit**: `<s>` seconds before it SLURM sends SIGUSR1 to the batch shell
//!   (`--signal=B:USR1@<s>`); the script forwards it to `durian`, which checkpoints every
//!   running job and exits with [`crate::EXIT_INTERRUPTED`]; the script then requeues its own
//!   task (`scontrol requeue`), and the requeued task resumes from the checkpoints.
//! - **`scancel`**: SLURM sends SIGTERM (to the shell and to `durian`); `durian` checkpoints and
//!   exits the same way, but the script does not requeue: a cancelled task stays cancelled, and
//!   `durian sweep run` (or another array) resumes it later.
//!
//! The script requeues only when it saw SIGUSR1, saw no SIGTERM and `durian` exited
//! [`crate::EXIT_INTERRUPTED`]. `--requeue` also lets SLURM requeue tasks of a failed node.
//! Tasks share nothing but the folder; the per-job `flock` keeps two tasks (or a task and a
//! stray requeue) from running one job at once.
//!
//! [`parse_time`] and [`check_signal_seconds`] refuse a time limit SLURM would not take or one
//! that leaves a task no time to work before its signal.

use crate::error::SweepError;
use crate::spec::RunSettings;
use crate::EXIT_INTERRUPTED;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What goes into the script.
#[derive(Clone, Debug)]
pub struct SlurmScript {
    /// Sweep name (job name `durian-<sweep>`).
    pub sweep: String,
    /// Absolute path of the `durian` binary.
    pub durian: PathBuf,
    /// Absolute path of the sweep file.
    pub sweep_file: PathBuf,
    /// Absolute path of the results root.
    pub results: PathBuf,
    /// Folder the tasks start in (absolute).
    pub workdir: PathBuf,
    /// Folder for task output (`%A_%a.out`).
    pub log_dir: PathBuf,
    /// Number of array tasks (shards).
    pub tasks: usize,
    /// CPUs per task; each task runs this many jobs at once.
    pub cpus_per_task: usize,
    /// Time limit per task, SLURM syntax (`HH:MM:SS`, `D-HH:MM:SS`).
    pub time: String,
    /// Seconds before the limit at which SIGUSR1 asks for checkpoints and a requeue.
    pub signal_seconds: u32,
    /// Partition, if any.
    pub partition: Option<String>,
    /// Further `#SBATCH` arguments, verbatim (`--account=x`, `--mem=2G`).
    pub extra: Vec<String>,
    /// Further `durian sweep run` arguments (`--checkpoint-wall 300`).
    pub run_args: Vec<String>,
}

/// Largest `--signal` lead time SLURM accepts (sbatch: `sig_time` in [0, 65535]).
pub const MAX_SIGNAL_SECONDS: u32 = 65_535;

/// Smallest lead time: enough to finish the current chunk and write a checkpoint.
pub const MIN_SIGNAL_SECONDS: u32 = 10;

/// Least work time a task must get before its time-limit signal: SLURM may send the signal up
/// to a minute early (its event resolution), and a task signalled as it starts makes no progress
/// and requeues forever.
pub const MIN_WORK_SECONDS: u64 = 120;

/// Parses a SLURM time limit (`MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`) into
/// seconds; `None` for `INFINITE`/`UNLIMITED`. The error names `--time` and the forms allowed.
pub fn parse_time(text: &str) -> Result<Option<u64>, String> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("infinite") || t.eq_ignore_ascii_case("unlimited") {
        return Ok(None);
    }
    let bad = || {
        format!(
            "--time {text:?} is not a SLURM time limit; allowed: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS (e.g. 24:00:00 or 2-00:00:00), at least 1 minute"
        )
    };
    let num = |s: &str| -> Result<u64, String> {
        if s.is_empty() || s.len() > 6 || !s.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        s.parse().map_err(|_| bad())
    };
    let (days, rest) = match t.split_once('-') {
        Some((d, rest)) => (Some(num(d)?), rest),
        None => (None, t),
    };
    let parts = rest
        .split(':')
        .map(num)
        .collect::<Result<Vec<u64>, String>>()?;
    let secs = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) | (Some(_), [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(_), [h]) => h * 3600,
        (Some(_), [h, m]) => h * 3600 + m * 60,
        _ => return Err(bad()),
    } + days.unwrap_or(0) * 86_400;
    if secs < 60 {
        return Err(bad());
    }
    Ok(Some(secs))
}

/// Checks `--signal-seconds` against SLURM's range and the time limit (`None`: no limit).
pub fn check_signal_seconds(signal_seconds: u32, limit: Option<u64>) -> Result<(), String> {
    if !(MIN_SIGNAL_SECONDS..=MAX_SIGNAL_SECONDS).contains(&signal_seconds) {
        return Err(format!(
            "--signal-seconds {signal_seconds} is out of range: allowed [{MIN_SIGNAL_SECONDS}, {MAX_SIGNAL_SECONDS}] seconds before the time limit"
        ));
    }
    if let Some(limit) = limit {
        if u64::from(signal_seconds) + MIN_WORK_SECONDS > limit {
            return Err(format!(
                "--signal-seconds {signal_seconds} leaves a task of --time {limit} s less than {MIN_WORK_SECONDS} s of work before its checkpoint signal (SLURM may signal up to 60 s early); allowed: at most {} s for this --time, or a longer --time",
                limit.saturating_sub(MIN_WORK_SECONDS)
            ));
        }
    }
    Ok(())
}

/// The array tasks for `--tasks` (default one per job, at most 1000) over a plan of `jobs`
/// jobs, `cpus_per_task` checked too: never more tasks than jobs, which would only start empty
/// shards (and a huge `--array` sbatch refuses); a note says when `--tasks` was cut.
pub fn array_tasks(
    jobs: usize,
    tasks: Option<usize>,
    cpus_per_task: usize,
) -> Result<(usize, Option<String>), SweepError> {
    let tasks = tasks.unwrap_or(jobs.min(1000));
    if tasks == 0 || cpus_per_task == 0 {
        return Err(SweepError::Usage(
            "--tasks and --cpus-per-task must be ≥ 1".into(),
        ));
    }
    let note = (tasks > jobs).then(|| {
        format!("--tasks {tasks} is more than the {jobs} job(s): using {jobs} array task(s)")
    });
    Ok((tasks.min(jobs), note))
}

/// Checks the time flags of `sweep slurm`: `--time`, `--checkpoint-wall` and `--signal-seconds`
/// against that time limit.
pub fn check_times(
    time: &str,
    checkpoint_wall: Option<f64>,
    signal_seconds: u32,
) -> Result<(), SweepError> {
    let limit = parse_time(time).map_err(SweepError::Usage)?;
    if let Some(w) = checkpoint_wall {
        RunSettings::check_checkpoint_wall("--checkpoint-wall", w).map_err(SweepError::Usage)?;
    }
    check_signal_seconds(signal_seconds, limit).map_err(SweepError::Usage)
}

/// The `durian sweep run` arguments of every task beyond the shard: `--checkpoint-wall` if given.
pub fn run_args(checkpoint_wall: Option<f64>) -> Vec<String> {
    checkpoint_wall
        .iter()
        .flat_map(|w| ["--checkpoint-wall".to_string(), w.to_string()])
        .collect()
}

/// Submits a script with `sbatch --parsable`; returns the array job id, or what went wrong
/// (sbatch missing, or its refusal).
pub fn submit(script: &Path) -> Result<String, String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| format!("running sbatch (is SLURM installed and on PATH?): {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "sbatch refused the script: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Quotes a string for bash (single quotes).
fn sh(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

impl SlurmScript {
    /// The sbatch script text.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let p = |p: &PathBuf| sh(&p.display().to_string());
        let _ = writeln!(s, "#!/bin/bash");
        let _ = writeln!(
            s,
            "# Written by `durian sweep slurm`: a job array over sweep `{}`.",
            self.sweep
        );
        let _ = writeln!(
            s,
            "# Task i runs shard i/{}; on SIGUSR1 before the time limit durian checkpoints,",
            self.tasks
        );
        let _ = writeln!(
            s,
            "# exits {EXIT_INTERRUPTED}, and the task requeues itself to resume. On scancel (SIGTERM)"
        );
        let _ = writeln!(
            s,
            "# durian checkpoints and exits, and the task stays cancelled."
        );
        let _ = writeln!(s, "#SBATCH --job-name=durian-{}", self.sweep);
        let _ = writeln!(s, "#SBATCH --array=0-{}", self.tasks.saturating_sub(1));
        let _ = writeln!(s, "#SBATCH --ntasks=1");
        let _ = writeln!(s, "#SBATCH --cpus-per-task={}", self.cpus_per_task);
        let _ = writeln!(s, "#SBATCH --time={}", self.time);
        let _ = writeln!(s, "#SBATCH --requeue");
        let _ = writeln!(s, "#SBATCH --signal=B:USR1@{}", self.signal_seconds);
        let _ = writeln!(s, "#SBATCH --open-mode=append");
        let _ = writeln!(s, "#SBATCH --output={}/%A_%a.out", self.log_dir.display());
        let _ = writeln!(s, "#SBATCH --chdir={}", self.workdir.display());
        if let Some(part) = &self.partition {
            let _ = writeln!(s, "#SBATCH --partition={part}");
        }
        for e in &self.extra {
            let _ = writeln!(s, "#SBATCH {e}");
        }
        let mut cmd = format!(
            "{} sweep run {} --results {} --shard \"$SLURM_ARRAY_TASK_ID/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\" --progress never",
            p(&self.durian),
            p(&self.sweep_file),
            p(&self.results),
            self.tasks
        );
        for a in &self.run_args {
            cmd.push(' ');
            cmd.push_str(&sh(a));
        }
        let _ = write!(
            s,
            r#"
echo "task ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}} on $(hostname) restart ${{SLURM_RESTART_COUNT:-0}} at $(date -u +%FT%TZ)"
# durian runs as a child so this shell can forward signals and then decide on a requeue.
# The traps come first, so a signal at once is not lost (they forward once $pid is known).
time_limit=0
cancelled=0
pid=
trap 'time_limit=1; [ -n "$pid" ] && kill -USR1 "$pid" 2>/dev/null' USR1
trap 'cancelled=1; [ -n "$pid" ] && kill -TERM "$pid" 2>/dev/null' TERM INT
{cmd} &
pid=$!
while true; do
    wait "$pid"; rc=$?
    # wait returns >128 when a trapped signal interrupted it; the child may still be running.
    kill -0 "$pid" 2>/dev/null || break
done
echo "durian exited $rc"
if [ "$rc" -eq {EXIT_INTERRUPTED} ] && [ "$time_limit" -eq 1 ] && [ "$cancelled" -eq 0 ]; then
    echo "time limit near: checkpointed, requeueing"
    scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
elif [ "$cancelled" -eq 1 ]; then
    echo "stopped by SIGTERM (scancel, or SLURM itself requeueing): checkpointed, not requeued here"
fi
exit "$rc"
"#
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_has_array_requeue_and_signal() {
        let s = SlurmScript {
            sweep: "quick".into(),
            durian: "/opt/durian".into(),
            sweep_file: "/w/sweeps/quick.toml".into(),
            results: "/w/results".into(),
            workdir: "/w".into(),
            log_dir: "/w/results/quick/slurm".into(),
            tasks: 4,
            cpus_per_task: 2,
            time: "01:00:00".into(),
            signal_seconds: 120,
            partition: None,
            extra: vec!["--mem=1G".into()],
            run_args: vec!["--checkpoint-wall".into(), "30".into()],
        }
        .render();
        for want in [
            "#SBATCH --array=0-3",
            "#SBATCH --requeue",
            "#SBATCH --signal=B:USR1@120",
            "#SBATCH --mem=1G",
            "--shard \"$SLURM_ARRAY_TASK_ID/4\"",
            "--checkpoint-wall 30",
            "scontrol requeue",
        ] {
            assert!(s.contains(want), "missing {want}:\n{s}");
        }
        assert_eq!(sh("it's"), r"'it'\''s'");
    }

    #[test]
    fn time_limits_parse_in_every_slurm_form() {
        for (t, secs) in [
            ("30", 1800),
            ("1:30", 90),
            ("01:00:00", 3600),
            ("24:00:00", 86_400),
            ("2-00", 2 * 86_400),
            ("1-02:03", 86_400 + 2 * 3600 + 180),
            ("1-00:00:05", 86_405),
        ] {
            assert_eq!(parse_time(t), Ok(Some(secs)), "{t}");
        }
        assert_eq!(parse_time("UNLIMITED"), Ok(None));
        for bad in [
            "garbage",
            "",
            "1:2:3:4",
            "-1",
            "1-",
            "1-2:3:4:5",
            "00:00:30",
            "1h",
            "99999999999",
        ] {
            let e = parse_time(bad).unwrap_err();
            assert!(e.contains("--time") && e.contains("HH:MM:SS"), "{bad}: {e}");
        }
    }

    #[test]
    fn signal_seconds_must_leave_time_to_work() {
        assert!(check_signal_seconds(300, Some(3600)).is_ok());
        assert!(check_signal_seconds(300, None).is_ok());
        // The issue's cases: signalled before the task starts, or within seconds of starting.
        let e = check_signal_seconds(300, parse_time("00:04:00").unwrap()).unwrap_err();
        assert!(
            e.contains("--signal-seconds 300") && e.contains("at most 120 s"),
            "{e}"
        );
        let e = check_signal_seconds(50, parse_time("1").unwrap()).unwrap_err();
        assert!(e.contains("--signal-seconds 50"), "{e}");
        let e = check_signal_seconds(0, Some(3600)).unwrap_err();
        assert!(e.contains("[10, 65535]"), "{e}");
        assert!(check_signal_seconds(70_000, None).is_err());
    }

    /// Runs the rendered script with bash, a stub `durian` that exits 75 on SIGTERM or SIGUSR1
    /// (as the real one does after checkpointing) and a stub `scontrol` that records its
    /// arguments; sends `signal` to the script and returns (exit code, scontrol calls, output).
    fn run_script(signal: Option<&str>) -> (Option<i32>, String, String) {
        use std::process::{Command, Stdio};
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let exe = |name: &str, text: &str| {
            use std::os::unix::fs::PermissionsExt;
            let p = d.join(name);
            std::fs::write(&p, text).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
            p
        };
        let started = d.join("started");
        let durian = exe(
            "durian",
            &format!(
                "#!/bin/bash\ntrap 'exit 75' TERM USR1\ntouch {}\n{}\n",
                started.display(),
                if signal.is_some() {
                    "while true; do sleep 0.05; done"
                } else {
                    "exit 0"
                }
            ),
        );
        exe(
            "scontrol",
            &format!("#!/bin/sh\necho \"$@\" >> {}/scontrol.log\n", d.display()),
        );
        let script = SlurmScript {
            sweep: "t".into(),
            durian,
            sweep_file: d.join("t.toml"),
            results: d.join("res"),
            workdir: d.to_path_buf(),
            log_dir: d.to_path_buf(),
            tasks: 1,
            cpus_per_task: 1,
            time: "01:00:00".into(),
            signal_seconds: 300,
            partition: None,
            extra: vec![],
            run_args: vec![],
        }
        .render();
        let path = exe("t.sbatch", &script);
        let child = Command::new("bash")
            .arg(&path)
            .env(
                "PATH",
                format!("{}:{}", d.display(), std::env::var("PATH").unwrap()),
            )
            .env("SLURM_ARRAY_JOB_ID", "7")
            .env("SLURM_ARRAY_TASK_ID", "0")
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        if let Some(sig) = signal {
            let t0 = std::time::Instant::now();
            while !started.exists() {
                assert!(t0.elapsed().as_secs() < 20, "the stub durian never started");
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            let ok = Command::new("kill")
                .args([format!("-{sig}"), child.id().to_string()])
                .status()
                .unwrap()
                .success();
            assert!(ok);
        }
        let out = child.wait_with_output().unwrap();
        let calls = std::fs::read_to_string(d.join("scontrol.log")).unwrap_or_default();
        (
            out.status.code(),
            calls,
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    }

    #[test]
    fn the_time_limit_signal_requeues_and_scancel_does_not() {
        // SIGUSR1 (`--signal=B:USR1@s`): checkpoint, exit 75, requeue this task.
        let (code, calls, out) = run_script(Some("USR1"));
        assert_eq!(code, Some(i32::from(EXIT_INTERRUPTED)), "{out}");
        assert_eq!(calls.trim(), "requeue 7_0", "{out}");
        // SIGTERM (`scancel`): checkpoint and exit, but the task stays cancelled.
        let (code, calls, out) = run_script(Some("TERM"));
        assert_eq!(code, Some(i32::from(EXIT_INTERRUPTED)), "{out}");
        assert_eq!(calls, "", "scancel must not requeue: {out}");
        assert!(out.contains("not requeued"), "{out}");
        // A task that finishes is not requeued either.
        let (code, calls, out) = run_script(None);
        assert_eq!(code, Some(0), "{out}");
        assert_eq!(calls, "", "{out}");
    }
}
