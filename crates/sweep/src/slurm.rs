//! SLURM job-array scripts: task `i` of `n` runs `durian sweep run --shard i/n` on the same
//! sweep file and results folder, so `status` and `collect` work unchanged.
//!
//! Before the time limit SLURM sends SIGTERM to the batch shell (`--signal=B:TERM@<s>`); the
//! script forwards it to `durian`, which checkpoints every running job and exits with
//! [`crate::EXIT_INTERRUPTED`]; the script then requeues its own task (`scontrol requeue`), and
//! the requeued task resumes from the checkpoints. `--requeue` also lets SLURM requeue tasks of
//! a failed node. Tasks share nothing but the folder; the per-job `flock` keeps two tasks (or a
//! task and a stray requeue) from running one job at once.

use crate::EXIT_INTERRUPTED;
use std::fmt::Write;
use std::path::PathBuf;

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
    /// Seconds before the limit at which SIGTERM asks for checkpoints.
    pub signal_seconds: u32,
    /// Partition, if any.
    pub partition: Option<String>,
    /// Further `#SBATCH` arguments, verbatim (`--account=x`, `--mem=2G`).
    pub extra: Vec<String>,
    /// Further `durian sweep run` arguments (`--checkpoint-wall 300`).
    pub run_args: Vec<String>,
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
            "# Task i runs shard i/{}; on SIGTERM before the limit durian checkpoints,",
            self.tasks
        );
        let _ = writeln!(
            s,
            "# exits {EXIT_INTERRUPTED}, and the task requeues itself to resume."
        );
        let _ = writeln!(s, "#SBATCH --job-name=durian-{}", self.sweep);
        let _ = writeln!(s, "#SBATCH --array=0-{}", self.tasks.saturating_sub(1));
        let _ = writeln!(s, "#SBATCH --ntasks=1");
        let _ = writeln!(s, "#SBATCH --cpus-per-task={}", self.cpus_per_task);
        let _ = writeln!(s, "#SBATCH --time={}", self.time);
        let _ = writeln!(s, "#SBATCH --requeue");
        let _ = writeln!(s, "#SBATCH --signal=B:TERM@{}", self.signal_seconds);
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
# durian runs as a child so this shell can forward SIGTERM and then requeue.
{cmd} &
pid=$!
trap 'kill -TERM "$pid" 2>/dev/null' TERM INT
while true; do
    wait "$pid"; rc=$?
    # wait returns >128 when a trapped signal interrupted it; the child may still be running.
    kill -0 "$pid" 2>/dev/null || break
done
echo "durian exited $rc"
if [ "$rc" -eq {EXIT_INTERRUPTED} ]; then
    scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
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
            "#SBATCH --signal=B:TERM@120",
            "#SBATCH --mem=1G",
            "--shard \"$SLURM_ARRAY_TASK_ID/4\"",
            "--checkpoint-wall 30",
            "scontrol requeue",
        ] {
            assert!(s.contains(want), "missing {want}:\n{s}");
        }
        assert_eq!(sh("it's"), r"'it'\''s'");
    }
}
