//! `sweep plan`: the jobs a sweep file expands to, the snapshots they will write, and a
//! projection of the CPU time they need, from this sweep's measured costs if some of its jobs
//! ran, else from [`ASSUMED_COST_PER_BUBBLE_STEP`].

use super::*;
use std::fmt::Write;

/// The listing of `sweep plan` for `plan`, whose results are in `dir`, projected on this
/// machine's cores.
pub fn plan_text(plan: &Plan, dir: &SweepDir) -> String {
    let mut out = String::new();
    let w = plan.jobs.iter().map(|j| j.name.len()).max().unwrap_or(4);
    let _ = writeln!(
        out,
        "{:<w$}  {:<12}  {:>5}  {:>12}",
        "job", "id", "N", "steps"
    );
    for j in &plan.jobs {
        let _ = writeln!(
            out,
            "{:<w$}  {:<12}  {:>5}  {:>12}",
            j.name,
            j.id,
            j.scene.n(),
            j.total_steps
        );
    }
    let steps: u64 = plan.jobs.iter().map(|j| j.total_steps).sum();
    let _ = writeln!(
        out,
        "{} jobs ({} duplicate points dropped), {steps} steps in all, into {}",
        plan.jobs.len(),
        plan.duplicates,
        dir.root.display()
    );
    // Snapshots are files, one per snapshot: say how many the plan will write.
    let snaps: Vec<u64> = plan
        .jobs
        .iter()
        .map(|j| j.scene.planned_snapshots())
        .collect();
    if let Some(&most) = snaps.iter().max().filter(|&&m| m > 0) {
        let _ = writeln!(
            out,
            "snapshots: {} files in all, at most {most} per job (snapshots/snap_NNNNN.json)",
            snaps.iter().sum::<u64>()
        );
    }
    let (mut rows, workers) = (rows(plan, dir), crate::cores());
    let t = totals_with(&mut rows, workers, Some(ASSUMED_COST_PER_BUBBLE_STEP));
    let cpu: f64 = rows.iter().filter_map(|r| r.eta_seconds).sum();
    if let (Some(eta), Some((name, longest))) = (t.eta_seconds, &t.longest) {
        let basis = if t.measured_jobs > 0 {
            format!(
                "from the measured costs of {} of its jobs (± {:.0} %)",
                t.measured_jobs,
                100.0 * t.eta_spread
            )
        } else {
            use super::{ADAPTIVE_COST as A, MEAN_FIELD_COST as M, SIZE_EXPONENT as E};
            format!(
                "at an assumed {ASSUMED_COST_PER_BUBBLE_STEP:.1e} s per bubble-step (full \
                 Durian, Euler, N = 1000, measured on the development machine; × (N/1000)^{E}, \
                 × {M} for mean field, × {A} for rkc)"
            )
        };
        let _ = writeln!(
            out,
            "projected: {} of CPU for the {} unfinished job(s), {} on {workers} worker(s) \
             (longest: {name}, {}), {basis}",
            human_duration(cpu),
            t.remaining_jobs,
            human_duration(eta),
            human_duration(*longest),
        );
    } else if t.remaining_jobs == 0 {
        let _ = writeln!(out, "every job is done");
    }
    out
}
