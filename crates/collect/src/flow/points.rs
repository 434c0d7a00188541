//! Seed-merged flow points: one per (φ, γ̇, N, dissipation and every other swept key), and
//! their table.

use super::*;

/// One state point: all seeds of the same (φ, γ̇, N, dissipation), merged.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowPoint {
    /// Packing fraction.
    pub phi: f64,
    /// Shear rate.
    pub shear_rate: f64,
    /// Bubbles.
    pub n: u64,
    /// Dissipation model.
    pub dissipation: String,
    /// Values of the other swept keys ([`swept_keys`]) at this point.
    pub keys: BTreeMap<String, Value>,
    /// Job folder names merged, in order.
    pub jobs: Vec<String>,
    /// True when every merged job is complete.
    pub complete: bool,
    /// True when every merged job's error bars are reliable.
    pub reliable: bool,
    /// True when any merged job drifts.
    pub drifting: bool,
    /// Total strain averaged over all seeds.
    pub strain_averaged: f64,
    /// (mean, err, n_eff) per [`QUANTITIES`] element.
    pub values: Vec<(f64, f64, f64)>,
    /// Per [`QUANTITIES`] element: every merged job's error bar of it is trusted
    /// ([`QuantityAverage::trusted`]).
    pub trusted: Vec<bool>,
    /// The merged jobs' energy-balance residual of largest magnitude; `None` when any merged
    /// job has no energy record.
    pub energy_residual: Option<f64>,
}

impl FlowPoint {
    /// (mean, err) of quantity `name`.
    pub fn get(&self, name: &str) -> Option<(f64, f64)> {
        QUANTITIES
            .iter()
            .position(|q| q.name == name)
            .map(|i| (self.values[i].0, self.values[i].1))
    }
}

/// Groups jobs by (dissipation, N, φ, γ̇ and every other swept key) and merges seeds: jobs
/// that differ in anything but `seed` are never merged. Sorted by that key, numbers in numeric
/// order.
pub fn flow_points(jobs: &[JobAverage]) -> Vec<FlowPoint> {
    let swept = swept_keys(jobs);
    // Exact bit patterns: every seed of a grid point comes from the same parsed grid value.
    type Key = (String, u64, u64, u64, Vec<String>);
    let mut groups: BTreeMap<Key, Vec<&JobAverage>> = BTreeMap::new();
    for j in jobs {
        let key = (
            j.info.dissipation.clone(),
            j.info.n,
            j.info.phi.to_bits(),
            j.info.shear_rate.to_bits(),
            swept
                .iter()
                .map(|k| {
                    j.info
                        .scene
                        .get(k)
                        .map(Value::to_string)
                        .unwrap_or_default()
                })
                .collect(),
        );
        groups.entry(key).or_default().push(j);
    }
    let mut points: Vec<FlowPoint> = groups
        .into_values()
        .map(|g| {
            let first = g[0];
            let values = (0..QUANTITIES.len())
                .map(|i| {
                    let ests: Vec<(f64, f64)> = g
                        .iter()
                        .map(|j| (j.values[i].est.mean, j.values[i].est.err))
                        .collect();
                    let (mean, err) = stats::combine(&ests);
                    let neff = g.iter().map(|j| j.values[i].est.neff).sum();
                    (mean, err, neff)
                })
                .collect();
            FlowPoint {
                phi: first.info.phi,
                shear_rate: first.info.shear_rate,
                n: first.info.n,
                dissipation: first.info.dissipation.clone(),
                keys: swept
                    .iter()
                    .filter(|k| !matches!(k.as_str(), "phi" | "shear_rate" | "n" | "dissipation"))
                    .map(|k| {
                        (
                            k.clone(),
                            first.info.scene.get(k).cloned().unwrap_or(Value::Null),
                        )
                    })
                    .collect(),
                jobs: g.iter().map(|j| j.info.job.clone()).collect(),
                complete: g.iter().all(|j| j.complete),
                reliable: g.iter().all(|j| j.reliable()),
                drifting: g.iter().any(|j| j.drifting()),
                strain_averaged: g.iter().map(|j| j.strain_last - j.strain_first).sum(),
                values,
                trusted: (0..QUANTITIES.len())
                    .map(|i| g.iter().all(|j| j.values[i].trusted()))
                    .collect(),
                energy_residual: g
                    .iter()
                    .map(|j| j.energy_residual())
                    .collect::<Option<Vec<f64>>>()
                    .and_then(|r| r.into_iter().max_by(|a, b| a.abs().total_cmp(&b.abs()))),
            }
        })
        .collect();
    // Positive floats order like their bit patterns, but say it explicitly.
    points.sort_by(|a, b| {
        (a.dissipation.as_str(), a.n)
            .cmp(&(b.dissipation.as_str(), b.n))
            .then(a.phi.total_cmp(&b.phi))
            .then(a.shear_rate.total_cmp(&b.shear_rate))
            .then_with(|| {
                a.keys
                    .iter()
                    .zip(&b.keys)
                    .map(|((_, x), (_, y))| cmp_values(Some(x), Some(y)))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
    });
    points
}

/// One row per state point with seeds merged; see SCHEMA.md.
pub fn flow_points_table(
    points: &[FlowPoint],
    units: Option<&Vec<String>>,
    docs: &KeyDocs,
) -> Table {
    let mut t = Table::new();
    t.push(ColumnSpec::PHI, f64s(points, |p| p.phi))
        .push(ColumnSpec::SHEAR_RATE, f64s(points, |p| p.shear_rate))
        .push(ColumnSpec::N, u64s(points, |p| p.n))
        .push(
            ColumnSpec::new("dissipation", "", "viscous model: durian or mean_field"),
            strs(points, |p| p.dissipation.clone()),
        );
    let keys: Vec<String> = points
        .first()
        .map(|p| p.keys.keys().cloned().collect())
        .unwrap_or_default();
    for key in keys {
        t.push(
            key_spec(&key, docs),
            key_column(points, |p| p.keys.get(&key)),
        );
    }
    t.push(
        ColumnSpec::new("seeds", "1", "number of jobs (seeds) merged"),
        u64s(points, |p| p.jobs.len() as u64),
    )
    .push(
        ColumnSpec::new("jobs", "", "comma-separated job folder names merged"),
        strs(points, |p| p.jobs.join(",")),
    )
    .push(
        ColumnSpec::new("complete", "", "true when every merged job finished"),
        bools(points, |p| p.complete),
    )
    .push(
        ColumnSpec::new(
            "reliable",
            "",
            "true when every merged error bar is reliable",
        ),
        bools(points, |p| p.reliable),
    )
    .push(
        ColumnSpec::new("drifting", "", "true when any merged job drifts"),
        bools(points, |p| p.drifting),
    )
    .push(
        ColumnSpec::new("strain_averaged", "1", "strain averaged, summed over seeds"),
        f64s(points, |p| p.strain_averaged),
    )
    .push(
        ColumnSpec::new(
            "energy_measured",
            "",
            "true when every merged job recorded its energy balance",
        ),
        bools(points, |p| p.energy_residual.is_some()),
    )
    .push(
        ColumnSpec::new(
            "energy_residual",
            "1",
            "(W − Q − ΔE)/W of the merged job with the largest |value| (null unless energy_measured)",
        ),
        ColumnData::OptF64(points.iter().map(|p| p.energy_residual).collect()),
    );
    for (i, q) in QUANTITIES.iter().enumerate() {
        let unit = unit_of(units, i);
        t.push(
            ColumnSpec::owned(q.name, unit.clone(), format!("seed-merged {}", q.doc)),
            f64s(points, |p| p.values[i].0),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_err", q.name),
                unit,
                format!(
                    "combined error of {}: inverse-variance, scaled by √(χ²/dof) when seeds disagree",
                    q.name
                ),
            ),
            f64s(points, |p| p.values[i].1),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_neff", q.name),
                "1",
                format!("effective independent samples of {}, summed over seeds", q.name),
            ),
            f64s(points, |p| p.values[i].2),
        )
        .push(
            ColumnSpec::owned(
                format!("{}_reliable", q.name),
                "",
                format!(
                    "true when every merged job's error bar of {} is reliable and it does not \
                     drift (this quantity's own flag)",
                    q.name
                ),
            ),
            bools(points, |p| p.trusted[i]),
        );
    }
    t.meta("schema", "durian.flow_points/1").meta(
        "description",
        "one row per (phi, shear_rate, n, dissipation, other swept keys): seeds merged with a combined error",
    );
    t
}
