//! One size's inputs: the points of its `flow_points.parquet`, each point's seeds from the
//! `flow_curves.parquet` beside it when there is one, and its box width L.

use super::*;
use crate::collapse::Realization;
use crate::table::{read_table, Table};
use std::path::Path;

pub(super) type SizePoints = (
    Vec<CollapsePoint>,
    Vec<Vec<Realization>>,
    f64,
    (u64, u64),
    Vec<u64>,
);

/// Reads one size's points (full-model rows with γ̇ < `max_rate` and a nonzero quantity), its
/// realizations when `flow_curves.parquet` is beside, and its L.
pub(super) fn read_size(
    input: &Path,
    opts: &FiniteSizeOptions,
) -> Result<SizePoints, CollectError> {
    let dir = if input.is_dir() {
        input.to_path_buf()
    } else {
        input.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let fp_path = if input.is_dir() {
        dir.join("flow_points.parquet")
    } else {
        input.to_path_buf()
    };
    let fp = read_table(&fp_path)?;
    let q = opts.quantity.as_str();
    let col = |t: &Table, name: &str, path: &Path| -> Result<Vec<f64>, CollectError> {
        t.f64(name)
            .map(<[f64]>::to_vec)
            .ok_or_else(|| CollectError::Invalid {
                name: "finite size",
                reason: format!("{}: no column `{name}`", path.display()),
            })
    };
    let (phi, rate) = (
        col(&fp, "phi", &fp_path)?,
        col(&fp, "shear_rate", &fp_path)?,
    );
    let (sigma, err) = (
        col(&fp, q, &fp_path)?,
        col(&fp, &format!("{q}_err"), &fp_path)?,
    );
    let n = fp.u64("n").map(<[u64]>::to_vec).unwrap_or_default();
    let diss = fp.utf8("dissipation").map(<[String]>::to_vec);
    let curves_path = dir.join("flow_curves.parquet");
    let curves = if curves_path.is_file() {
        Some(read_table(&curves_path)?)
    } else {
        None
    };
    let mut pts = Vec::new();
    let mut reals = Vec::new();
    let mut ns = Vec::new();
    for i in 0..phi.len() {
        let model_ok = diss.as_ref().is_none_or(|d| d[i] == "durian");
        if !model_ok || sigma[i] == 0.0 || rate[i] >= opts.max_rate || rate[i] < opts.min_rate {
            continue;
        }
        pts.push(CollapsePoint {
            phi: phi[i],
            shear_rate: rate[i],
            sigma: sigma[i].abs(),
            sigma_err: err[i],
        });
        ns.push(n.get(i).copied().unwrap_or(0));
        if let Some(fc) = &curves {
            reals.push(realizations_of(fc, phi[i], rate[i], n.get(i).copied(), q));
        }
    }
    if reals.iter().any(Vec::is_empty) {
        reals.clear();
    }
    let l = box_size(&fp, &pts, &ns);
    let n_range = (
        ns.iter().copied().min().unwrap_or(0),
        ns.iter().copied().max().unwrap_or(0),
    );
    Ok((pts, reals, l, n_range, ns))
}

/// The per-job rows of `flow_curves` at one point, as realizations.
fn realizations_of(fc: &Table, phi: f64, rate: f64, n: Option<u64>, q: &str) -> Vec<Realization> {
    let (Some(p), Some(r), Some(s), Some(e), Some(seed)) = (
        fc.f64("phi"),
        fc.f64("shear_rate"),
        fc.f64(q),
        fc.f64(&format!("{q}_err")),
        fc.u64("seed"),
    ) else {
        return Vec::new();
    };
    let ns = fc.u64("n");
    let diss = fc.utf8("dissipation");
    (0..p.len())
        .filter(|&i| p[i] == phi && r[i] == rate)
        .filter(|&i| n.is_none_or(|n| ns.is_none_or(|ns| ns[i] == n)))
        .filter(|&i| diss.is_none_or(|d| d[i] == "durian"))
        .map(|i| Realization {
            seed: seed[i],
            sigma: s[i].abs(),
            sigma_err: e[i],
        })
        .collect()
}

/// L: the swept `box_size` column, else the sweep's base scene's, else from N and φ for the
/// default mixture (radii 1 and 1.4, 50:50, square box).
fn box_size(fp: &Table, pts: &[CollapsePoint], ns: &[u64]) -> f64 {
    if let Some(b) = fp.f64("box_size") {
        if let Some(&l) = b.first() {
            return l;
        }
    }
    let base = fp
        .metadata
        .get("sweep.base_scene")
        .and_then(|s| serde_json::from_str::<serde_json::Value>(s).ok())
        .and_then(|v| v.get("box_size").and_then(serde_json::Value::as_f64));
    if let Some(l) = base {
        return l;
    }
    let mut ls: Vec<f64> = pts
        .iter()
        .zip(ns)
        .map(|(p, &n)| (n as f64 * std::f64::consts::PI * 1.48 / p.phi).sqrt())
        .collect();
    ls.sort_by(f64::total_cmp);
    ls.get(ls.len() / 2).copied().unwrap_or(0.0)
}
