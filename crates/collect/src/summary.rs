//! The short human summary `durian collect` prints: a table of state points with mean ± error,
//! then skipped jobs, warnings, the collapse and the tables written.

use std::fmt::Write;

use crate::collapse::WindowRole;
use crate::collect::{CollectReport, ParamsSource};

/// `mean ± err` with the error to two significant digits and the mean to the same decimal.
pub fn pm(mean: f64, err: f64) -> String {
    if err > 0.0 && err.is_finite() && mean.is_finite() {
        let scale = mean.abs().max(err);
        let exp = scale.log10().floor() as i32;
        let err_digit = err.log10().floor() as i32;
        let decimals = (exp - err_digit + 1).clamp(0, 8) as usize;
        let m = mean / 10f64.powi(exp);
        let e = err / 10f64.powi(exp);
        if exp.abs() <= 2 {
            let d = (decimals as i32 - exp).max(0) as usize;
            format!("{mean:.d$} ± {err:.d$}")
        } else {
            format!("({m:.decimals$} ± {e:.decimals$})e{exp}")
        }
    } else {
        format!("{mean:.4e} ± 0")
    }
}

/// `err` to two significant digits (the systematic error needs no more).
fn sig2(err: f64) -> String {
    if err > 0.0 && err.is_finite() {
        let digits = (1 - err.log10().floor() as i32).max(0) as usize;
        format!("{err:.digits$}")
    } else {
        "0".into()
    }
}

/// The report as text: one line per point, flags `*` incomplete, `?` unreliable error,
/// `~` drifting; then skipped jobs, warnings, the collapse parameters and the tables.
pub fn summary_text(r: &CollectReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} job folders, {} averaged, {} skipped, {} state points",
        r.results_dir.display(),
        r.jobs_found,
        r.averaged.len(),
        r.skipped.len(),
        r.points.len()
    );
    if r.not_in_plan > 0 {
        let _ = writeln!(
            s,
            "{} job folder(s) not in this plan were ignored (from an earlier version of the sweep file)",
            r.not_in_plan
        );
    }
    if !r.not_averaged.is_empty() {
        let _ = writeln!(
            s,
            "{} planned job(s) not finished or not verified (--partial):",
            r.not_averaged.len()
        );
        for (j, why) in &r.not_averaged {
            let _ = writeln!(s, "  {j}: {why}");
        }
    }
    if !r.points.is_empty() {
        let _ = writeln!(
            s,
            "\n{:<10} {:>6} {:>8} {:>10} {:>5}  {:<26} {:<26} {:<18} flags",
            "model", "N", "phi", "rate", "seeds", "sxy_e", "sxy_v", "z"
        );
    }
    for p in &r.points {
        let get = |q: &str| p.get(q).map_or_else(String::new, |(m, e)| pm(m, e));
        let flags = format!(
            "{}{}{}",
            if p.complete { "" } else { "*" },
            if p.reliable { "" } else { "?" },
            if p.drifting { "~" } else { "" }
        );
        let _ = writeln!(
            s,
            "{:<10} {:>6} {:>8.4} {:>10.2e} {:>5}  {:<26} {:<26} {:<18} {flags}",
            p.dissipation,
            p.n,
            p.phi,
            p.shear_rate,
            p.jobs.len(),
            get("sxy_e"),
            get("sxy_v"),
            get("z"),
        );
    }
    if r.points
        .iter()
        .any(|p| !p.complete || !p.reliable || p.drifting)
    {
        s.push_str("flags: * incomplete job  ? error bar unreliable (series too short)  ~ drifts after the transient\n");
    }
    if !r.skipped.is_empty() {
        let _ = writeln!(s, "\nskipped:");
        for (job, why) in &r.skipped {
            let _ = writeln!(s, "  {job}: {why}");
        }
    }
    if !r.warnings.is_empty() {
        let _ = writeln!(s, "\nwarnings:");
        for w in &r.warnings {
            let _ = writeln!(s, "  {w}");
        }
    }
    if let Some((p, source, quality)) = &r.collapse {
        let src = match source {
            ParamsSource::Default => "thesis defaults",
            ParamsSource::Given => "given",
            ParamsSource::Fit => "fit",
        };
        let _ = write!(s, "\ncollapse ({src}): ");
        match &r.fit {
            Some(f) if *source == ParamsSource::Fit => {
                let pm3 = |m: f64, st: f64, sy: f64| format!("{} ± {}", pm(m, st), sig2(sy));
                let _ = writeln!(
                    s,
                    "phi_J = {}, Delta = {}, q = {}  (value ± stat ± sys)",
                    pm3(p.phi_j, f.stat.phi_j, f.sys.phi_j),
                    pm3(p.delta, f.stat.delta, f.sys.delta),
                    pm3(p.q, f.stat.q, f.sys.q),
                );
                let _ = writeln!(
                    s,
                    "  {} points with {:.3e} <= rate <= {:.3e}; chi2/dof = {:.2}; stat: {} \
                     realization resamples (seeds per curve, each redrawn from its error); \
                     sys: half the range over the default and {} more rate windows \
                     (collapse_fits.parquet)",
                    f.points,
                    f.windows[0].min_rate,
                    f.windows[0].max_rate,
                    f.chi2_dof,
                    f.bootstrap,
                    f.systematic_fitted(),
                );
                let _ = writeln!(s, "  phi_J against the lowest rate included:");
                for w in &f.windows {
                    if matches!(w.role, WindowRole::Default | WindowRole::MinRateScan) {
                        match &w.fit {
                            Ok((wp, ws, wc)) => {
                                let _ = writeln!(
                                    s,
                                    "    >= {:.3e}: phi_J = {:.4}, Delta = {:.3}, q = {:.3}, \
                                     S = {:.4}, chi2/dof = {:.2} ({} points)",
                                    w.min_rate, wp.phi_j, wp.delta, wp.q, ws, wc, w.points
                                );
                            }
                            Err(e) => {
                                let _ = writeln!(s, "    >= {:.3e}: no fit ({e})", w.min_rate);
                                break;
                            }
                        }
                    }
                }
            }
            _ => {
                let _ = writeln!(s, "phi_J = {}, Delta = {}, q = {}", p.phi_j, p.delta, p.q);
            }
        }
        if quality.is_finite() {
            let _ = writeln!(
                s,
                "  quality S = {quality:.4} (rms ln-distance between overlapping curves of a branch)"
            );
        } else {
            s.push_str(
                "  quality S undefined: no two curves of a branch overlap (too few densities)\n",
            );
        }
    }
    if !r.tables.is_empty() {
        let _ = writeln!(s, "\ntables:");
        for t in &r.tables {
            let _ = writeln!(s, "  {}", t.display());
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pm_rounds_to_the_error() {
        assert_eq!(pm(0.84236, 0.00014), "0.84236 ± 0.00014");
        assert_eq!(pm(1.2345e-4, 5.6e-6), "(1.234 ± 0.056)e-4");
        assert_eq!(pm(3.0, 0.0), "3.0000e0 ± 0");
    }
}
