//! Optional measurements, each switched on by its scene key and costing nothing when off:
//! the lane velocity correlation C(y) (thesis Eq. 2.9, footnote 6) and the distribution of
//! contact relative velocities Δv (thesis Fig. 2.6). Both accumulate over the run and are part
//! of the checkpointed state; their tables are produced by [`Correlation::table`] and
//! [`DvHistogram::table`].

use crate::contacts::Contacts;
use crate::measure::Column;
use serde::{Deserialize, Serialize};

/// Time-averaged C(y) = ⟨u_x(0)·u_x(y)⟩ over bubble pairs in the same stream-wise lane.
///
/// Lanes are strips of width `lane` along x (the gradient direction) in the primary box; pairs in
/// one lane are binned by their minimum-image separation |Δy| along the flow. u_x is the whole
/// cross-stream velocity (the affine flow has none). The i = j pairs fill bin 0 (its row says
/// y = 0), together with the few i ≠ j pairs closer than `bin` along y, so C(0) is the mean
/// square u_x over all bubbles to a fraction of a percent (φ = 0.87, L = 40, lanes 2 wide, bins
/// 0.25: 21 of 10 785 pairs). The next bins are nearly empty: two bubbles (radii 1 and 1.4)
/// closer than ~1.5 along y fit in one lane only side by side across it, so those bins hold ~1
/// pair per measurement, a selected population whose mean product is not bounded by C(0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    /// Lane width along x.
    pub lane: f64,
    /// Bin width along y.
    pub bin: f64,
    /// Σ u_x(i)·u_x(j) per bin.
    pub sum: Vec<f64>,
    /// Pairs per bin.
    pub count: Vec<u64>,
    /// Measurements accumulated.
    pub measurements: u64,
    #[serde(skip)]
    order: Vec<u32>,
    #[serde(skip)]
    lane_start: Vec<u32>,
    #[serde(skip)]
    fill: Vec<u32>,
}

impl Correlation {
    /// An empty accumulator for a box of height `ly`, with at least one bin. The bin count is
    /// bounded by the scene's memory check ([`crate::scene::MAX_JOB_BYTES`]); here the float to
    /// integer conversion saturates, so no width wraps the count around to 0.
    pub fn new(lane: f64, bin: f64, ly: f64) -> Self {
        let nbins = (((0.5 * ly) / bin).floor() as usize).saturating_add(1);
        Correlation {
            lane,
            bin,
            sum: vec![0.0; nbins],
            count: vec![0; nbins],
            measurements: 0,
            order: Vec::new(),
            lane_start: Vec::new(),
            fill: Vec::new(),
        }
    }

    /// Adds one measurement from positions and cross-stream velocities `ux`.
    pub fn accumulate(&mut self, x: &[f64], y: &[f64], ux: &[f64], lx: f64, ly: f64) {
        let n = x.len();
        // At least one lane, never a wrapped count (bounded by the scene's memory check).
        let nlanes = ((lx / self.lane).floor() as usize).clamp(1, usize::MAX - 1);
        let lane_of = |xi: f64| ((xi / lx * nlanes as f64) as usize).min(nlanes - 1);
        // Counting sort of bubbles by lane (scratch reused: no allocation after the first call).
        self.lane_start.clear();
        self.lane_start.resize(nlanes + 1, 0);
        for &xi in x {
            self.lane_start[lane_of(xi) + 1] += 1;
        }
        for l in 0..nlanes {
            self.lane_start[l + 1] += self.lane_start[l];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.fill.clone_from(&self.lane_start);
        for (i, &xi) in x.iter().enumerate() {
            let l = lane_of(xi);
            self.order[self.fill[l] as usize] = i as u32;
            self.fill[l] += 1;
        }
        let nbins = self.sum.len();
        let half = 0.5 * ly;
        for l in 0..nlanes {
            let members = &self.order[self.lane_start[l] as usize..self.lane_start[l + 1] as usize];
            for (a, &i) in members.iter().enumerate() {
                let i = i as usize;
                self.sum[0] += ux[i] * ux[i];
                self.count[0] += 1;
                for &j in &members[a + 1..] {
                    let j = j as usize;
                    let mut dy = (y[j] - y[i]).abs();
                    if dy > half {
                        dy = ly - dy;
                    }
                    let k = ((dy / self.bin) as usize).min(nbins - 1);
                    self.sum[k] += ux[i] * ux[j];
                    self.count[k] += 1;
                }
            }
        }
        self.measurements += 1;
    }

    /// Columns of `corr.parquet`.
    pub const COLUMNS: &'static [Column] = &[
        Column {
            name: "y",
            unit: "r_s",
            doc: "bin centre of the stream-wise separation |dy|",
        },
        Column {
            name: "c",
            unit: "(k r_s/b)^2",
            doc: "C(y) = <u_x(0) u_x(y)> over same-lane pairs",
        },
        Column {
            name: "count",
            unit: "1",
            doc: "pairs accumulated in the bin",
        },
    ];

    /// One row per non-empty bin: centre, C(y), count.
    pub fn table(&self) -> Vec<Vec<f64>> {
        (0..self.sum.len())
            .filter(|&k| self.count[k] > 0)
            .map(|k| {
                let centre = if k == 0 {
                    0.0
                } else {
                    (k as f64 + 0.5) * self.bin
                };
                vec![
                    centre,
                    self.sum[k] / self.count[k] as f64,
                    self.count[k] as f64,
                ]
            })
            .collect()
    }
}

/// Log-binned histograms of contact relative velocities: |Δv|, |Δv_x| and |Δv_y|.
///
/// Δv = v_j − v_i includes the affine part γ̇·r_x along y (Lees–Edwards images included).
/// Values below `min` or above `max` are counted as under- and overflow, never dropped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DvHistogram {
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin.
    pub max: f64,
    /// Bins per decade.
    pub per_decade: u32,
    /// Counts [component][bin], components |Δv|, |Δv_x|, |Δv_y|.
    pub counts: [Vec<u64>; 3],
    /// Values below `min`, per component.
    pub underflow: [u64; 3],
    /// Values above `max`, per component.
    pub overflow: [u64; 3],
    /// Contact samples per component (including under- and overflow).
    pub total: u64,
}

impl DvHistogram {
    /// An empty histogram.
    pub fn new(min: f64, max: f64, per_decade: u32) -> Self {
        let nb = ((max / min).log10() * per_decade as f64).ceil().max(1.0) as usize;
        DvHistogram {
            min,
            max,
            per_decade,
            counts: [vec![0; nb], vec![0; nb], vec![0; nb]],
            underflow: [0; 3],
            overflow: [0; 3],
            total: 0,
        }
    }

    fn edge(&self, k: usize) -> f64 {
        self.min * 10f64.powf(k as f64 / self.per_decade as f64)
    }

    fn add(&mut self, comp: usize, v: f64) {
        let nb = self.counts[comp].len();
        if v < self.min {
            self.underflow[comp] += 1;
        } else if v >= self.max {
            self.overflow[comp] += 1;
        } else {
            let k = ((v / self.min).log10() * self.per_decade as f64) as usize;
            self.counts[comp][k.min(nb - 1)] += 1;
        }
    }

    /// Adds every contact's relative velocity; `ux`, `uy` are non-affine velocities.
    pub fn accumulate(&mut self, c: &Contacts, ux: &[f64], uy: &[f64], shear_rate: f64) {
        for q in 0..c.len() {
            let (i, j) = (c.i[q] as usize, c.j[q] as usize);
            let dvx = ux[j] - ux[i];
            let dvy = uy[j] - uy[i] + shear_rate * c.rx[q];
            self.add(0, (dvx * dvx + dvy * dvy).sqrt());
            self.add(1, dvx.abs());
            self.add(2, dvy.abs());
            self.total += 1;
        }
    }

    /// Columns of `dv_hist.parquet`.
    pub const COLUMNS: &'static [Column] = &[
        Column {
            name: "component",
            unit: "1",
            doc: "0: |dv|, 1: |dv_x|, 2: |dv_y|",
        },
        Column {
            name: "bin_lo",
            unit: "k r_s/b",
            doc: "lower bin edge (0 for the underflow row)",
        },
        Column {
            name: "bin_hi",
            unit: "k r_s/b",
            doc: "upper bin edge (inf is never written: overflow row uses max)",
        },
        Column {
            name: "count",
            unit: "1",
            doc: "contact samples in the bin",
        },
        Column {
            name: "pdf",
            unit: "b/(k r_s)",
            doc: "count / (total * bin width); 0 for under/overflow rows",
        },
    ];

    /// Rows: per component an underflow row, the bins, an overflow row (bin_lo = bin_hi = max).
    pub fn table(&self) -> Vec<Vec<f64>> {
        let mut rows = Vec::new();
        let total = self.total.max(1) as f64;
        for comp in 0..3 {
            rows.push(vec![
                comp as f64,
                0.0,
                self.min,
                self.underflow[comp] as f64,
                0.0,
            ]);
            for (k, &n) in self.counts[comp].iter().enumerate() {
                let (lo, hi) = (self.edge(k), self.edge(k + 1).min(self.max));
                rows.push(vec![
                    comp as f64,
                    lo,
                    hi,
                    n as f64,
                    n as f64 / (total * (hi - lo)),
                ]);
            }
            rows.push(vec![
                comp as f64,
                self.max,
                self.max,
                self.overflow[comp] as f64,
                0.0,
            ]);
        }
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_of_a_lane_wave_is_its_cosine() {
        // u_x = cos(2π y / ly) on a regular grid: <u(y0) u(y0 + dy)> = cos(2π dy/ly)/2 exactly for
        // every grid separation dy, so C(y) follows the cosine up to binning (a bin of 0.49 in a
        // period of 40 moves the argument by at most 0.04 rad: error below 0.01). An O(N²)
        // reference written from the definition must agree to rounding.
        let (lx, ly) = (20.0, 40.0);
        let (nxg, nyg) = (20, 200);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for a in 0..nxg {
            for b in 0..nyg {
                x.push((a as f64 + 0.5) * lx / nxg as f64);
                y.push((b as f64 + 0.5) * ly / nyg as f64);
            }
        }
        let ux: Vec<f64> = y
            .iter()
            .map(|y| (2.0 * std::f64::consts::PI * y / ly).cos())
            .collect();
        // A bin width incommensurate with the grid spacing 0.2: no separation sits on a bin edge,
        // where rounding would split equal separations between two bins unevenly.
        let (lane, bin) = (2.0, 0.4937);
        let mut c = Correlation::new(lane, bin, ly);
        c.accumulate(&x, &y, &ux, lx, ly);
        let t = c.table();
        // Reference: every unordered pair (and each bubble with itself) in the same lane.
        let nb = c.sum.len();
        let (mut sum, mut cnt) = (vec![0.0; nb], vec![0u64; nb]);
        for i in 0..x.len() {
            for j in i..x.len() {
                if (x[i] / lane).floor() != (x[j] / lane).floor() {
                    continue;
                }
                let mut dy = (y[j] - y[i]).abs();
                dy = dy.min(ly - dy);
                let k = ((dy / bin) as usize).min(nb - 1);
                sum[k] += ux[i] * ux[j];
                cnt[k] += 1;
            }
        }
        let rows: Vec<_> = (0..nb).filter(|&k| cnt[k] > 0).collect();
        assert_eq!(rows.len(), t.len());
        for (row, &k) in t.iter().zip(&rows) {
            assert_eq!(row[2], cnt[k] as f64, "pair count of bin {k}");
            let reference = sum[k] / cnt[k] as f64;
            assert!(
                (row[1] - reference).abs() < 1e-12,
                "bin {k}: {} vs {reference}",
                row[1]
            );
            let cosine = 0.5 * (2.0 * std::f64::consts::PI * row[0] / ly).cos();
            assert!(
                (row[1] - cosine).abs() < 0.01,
                "y = {}: {} vs {cosine}",
                row[0],
                row[1]
            );
        }
        assert!((t[0][1] - 0.5).abs() < 1e-3, "C(0) = <cos²> = 1/2");
    }

    #[test]
    fn dv_histogram_counts_and_normalizes_known_velocities() {
        let mut c = Contacts::default();
        // Three contacts, i = 0 to j = 1, 2, 3 with bond along x of length 1 (affine Δv_y = γ̇).
        for j in 1..4u32 {
            c.i.push(0);
            c.j.push(j);
            c.rx.push(1.0);
            c.ry.push(0.0);
        }
        let ux = [0.0, 3e-3, 3e-5, 0.0];
        let uy = [0.0, 4e-3, 4e-5, 0.0];
        let mut h = DvHistogram::new(1e-6, 1.0, 10);
        h.accumulate(&c, &ux, &uy, 0.0);
        // |Δv| = 5e-3, 5e-5, 0 (underflow).
        assert_eq!(h.total, 3);
        assert_eq!(h.underflow[0], 1);
        let t = h.table();
        let abs_rows: Vec<_> = t.iter().filter(|r| r[0] == 0.0).collect();
        let counted: f64 = abs_rows.iter().map(|r| r[3]).sum();
        assert_eq!(counted, 3.0);
        let hit = |v: f64| {
            abs_rows
                .iter()
                .find(|r| r[1] <= v && v < r[2] && r[3] > 0.0)
                .is_some()
        };
        assert!(hit(5e-3) && hit(5e-5));
        // The pdf integrates to the in-range fraction 2/3.
        let integral: f64 = abs_rows.iter().map(|r| r[4] * (r[2] - r[1])).sum();
        assert!((integral - 2.0 / 3.0).abs() < 1e-12, "{integral}");
        // With shear, the affine part adds γ̇·r_x to Δv_y of every contact.
        let mut h = DvHistogram::new(1e-6, 1.0, 10);
        h.accumulate(&c, &[0.0; 4], &[0.0; 4], 1e-2);
        assert_eq!(
            h.counts[2].iter().sum::<u64>(),
            3,
            "each |Δv_y| = 1e-2 in range"
        );
        assert_eq!(h.underflow[1], 3, "no Δv_x at all");
    }
}
