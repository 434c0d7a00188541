//! Stage 1, neighbours: a Verlet list of pairs closer than rᵢ + rⱼ + skin, built with a cell
//! list that knows the Lees–Edwards offset.
//!
//! Pairs are stored sorted (i < j, lexicographic) so that the contacts found from them, and
//! every sum over contacts, come out in the same order however often or whenever the list was
//! rebuilt: that is what makes a resumed job bit-identical to an uninterrupted one.

use crate::geometry::LeesEdwardsBox;

/// Pairs that may touch before the next rebuild, plus the bookkeeping that says when that is.
#[derive(Debug, Default)]
pub struct VerletList {
    /// Lower index of each pair.
    pub pi: Vec<u32>,
    /// Higher index of each pair.
    pub pj: Vec<u32>,
    /// Bumped on every rebuild; the solver compares it to know its pattern is stale.
    pub version: u64,
    /// Skin used at the last build.
    skin: f64,
    /// Largest contact distance rᵢ + rⱼ.
    max_contact: f64,
    /// Non-affine displacement of each bubble since the last build.
    disp_x: Vec<f64>,
    disp_y: Vec<f64>,
    /// Strain accumulated since the last build (affine relative motion of pairs).
    strain_since: f64,
    /// Positions at the last build (the solver orders its factor by them).
    built_x: Vec<f64>,
    built_y: Vec<f64>,
    cell_head: Vec<u32>,
    cell_next: Vec<u32>,
    row: Vec<u32>,
    /// First pair of each bubble's row (pairs are sorted by lower index): `row_start[i]..
    /// row_start[i + 1]` are bubble i's pairs, so its position loads once per row.
    pub row_start: Vec<u32>,
}

const NONE: u32 = u32::MAX;

/// The largest of `f(0)`, …, `f(n − 1)` and 0, NaNs ignored (as `f64::max` does), in eight
/// running maxima: one is a chain of dependent 4-cycle operations, and the rebuild checks
/// run it over every bubble at every step. The maximum of a set does not depend on the order
/// it is taken in, so the result is the one running maximum's.
#[inline(always)]
fn largest(n: usize, f: impl Fn(usize) -> f64) -> f64 {
    const LANES: usize = 8;
    let mut m = [0.0f64; LANES];
    let full = n - n % LANES;
    for c in (0..full).step_by(LANES) {
        for (l, ml) in m.iter_mut().enumerate() {
            *ml = ml.max(f(c + l));
        }
    }
    (full..n).fold(m.iter().fold(0.0, |a: f64, &b| a.max(b)), |a, i| {
        a.max(f(i))
    })
}

impl VerletList {
    /// An empty list; call [`VerletList::rebuild`] before use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the motion of one step: non-affine velocities `ux`, `uy` over `dt`, strain `dgamma`.
    pub fn record_motion(&mut self, ux: &[f64], uy: &[f64], dt: f64, dgamma: f64) {
        for i in 0..self.disp_x.len() {
            self.disp_x[i] += ux[i] * dt;
            self.disp_y[i] += uy[i] * dt;
        }
        self.strain_since += dgamma.abs();
    }

    /// Whether some pair not in the list could be touching after one more step of
    /// non-affine velocities `ux`, `uy` over `dt` and strain `dgamma` (the step is not recorded).
    pub fn would_need_rebuild(&self, ux: &[f64], uy: &[f64], dt: f64, dgamma: f64) -> bool {
        if self.disp_x.len() != ux.len() {
            return true;
        }
        let (px, py) = (&self.disp_x[..ux.len()], &self.disp_y[..ux.len()]);
        let max2 = largest(ux.len(), |i| {
            let (dx, dy) = (px[i] + ux[i] * dt, py[i] + uy[i] * dt);
            dx * dx + dy * dy
        });
        self.too_far(max2, self.strain_since + dgamma.abs())
    }

    /// Whether some pair not in the list could be touching after a further displacement
    /// `dx`, `dy` per bubble and strain `dgamma` (nothing is recorded).
    pub fn would_need_rebuild_disp(&self, dx: &[f64], dy: &[f64], dgamma: f64) -> bool {
        if self.disp_x.len() != dx.len() {
            return true;
        }
        let (px, py) = (&self.disp_x[..dx.len()], &self.disp_y[..dx.len()]);
        let max2 = largest(dx.len(), |i| {
            let (ex, ey) = (px[i] + dx[i], py[i] + dy[i]);
            ex * ex + ey * ey
        });
        // The displacement includes the affine part γ̇·x·t, which the strain term already
        // bounds for pairs; counting it twice only rebuilds a little early.
        self.too_far(max2, self.strain_since + dgamma.abs())
    }

    /// Records a displacement `dx`, `dy` per bubble and strain `dgamma` of one step.
    pub fn record_displacement(&mut self, dx: &[f64], dy: &[f64], dgamma: f64) {
        for i in 0..self.disp_x.len() {
            self.disp_x[i] += dx[i];
            self.disp_y[i] += dy[i];
        }
        self.strain_since += dgamma.abs();
    }

    /// Whether nothing moved since the last build (a step that would leave such a list is
    /// too long, not the list too old).
    pub fn is_fresh(&self) -> bool {
        self.strain_since == 0.0
            && self.disp_x.iter().all(|d| *d == 0.0)
            && self.disp_y.iter().all(|d| *d == 0.0)
    }

    /// Whether some pair not in the list could now be touching.
    pub fn needs_rebuild(&self, n: usize) -> bool {
        if self.disp_x.len() != n {
            return true;
        }
        let (px, py) = (&self.disp_x[..n], &self.disp_y[..n]);
        let max2 = largest(n, |i| px[i] * px[i] + py[i] * py[i]);
        self.too_far(max2, self.strain_since)
    }

    /// Whether bubbles displaced (non-affinely) by at most √`max2` over an accumulated
    /// `strain` could bring a pair not in the list into contact: two bubbles approach by at
    /// most twice the largest displacement plus the affine shear of their separation
    /// (≤ strain·cutoff); 0.95 leaves room for rounding.
    fn too_far(&self, max2: f64, strain: f64) -> bool {
        2.0 * max2.sqrt() + strain * (self.max_contact + self.skin) >= 0.95 * self.skin
    }

    /// Rebuilds the list from scratch.
    pub fn rebuild(&mut self, bx: &LeesEdwardsBox, x: &[f64], y: &[f64], r: &[f64], skin: f64) {
        let n = x.len();
        let r_max = r.iter().cloned().fold(0.0, f64::max);
        self.skin = skin;
        self.max_contact = 2.0 * r_max;
        let cutoff = 2.0 * r_max + skin;
        self.pi.clear();
        self.pj.clear();
        self.disp_x.clear();
        self.disp_x.resize(n, 0.0);
        self.disp_y.clear();
        self.disp_y.resize(n, 0.0);
        self.strain_since = 0.0;
        self.version += 1;
        self.built_x.clear();
        self.built_x.extend_from_slice(x);
        self.built_y.clear();
        self.built_y.extend_from_slice(y);
        let mut ncx = (bx.lx / cutoff).floor() as usize;
        let mut ncy = (bx.ly / cutoff).floor() as usize;
        // A dilute box would otherwise get far more cells than bubbles (memory, not speed).
        while ncx * ncy > 4 * n.max(16) {
            ncx = (ncx / 2).max(1);
            ncy = (ncy / 2).max(1);
        }
        if ncx < 3 || ncy < 3 || n < 64 {
            self.rebuild_brute(bx, x, y, r, skin);
            self.index_rows(n);
            return;
        }
        let hx = bx.lx / ncx as f64;
        let hy = bx.ly / ncy as f64;
        self.cell_head.clear();
        self.cell_head.resize(ncx * ncy, NONE);
        self.cell_next.clear();
        self.cell_next.resize(n, NONE);
        // Insert in index order, so each cell's chain lists bubbles in decreasing order and a
        // walk for i's partners (j > i) stops at the first j ≤ i.
        for i in 0..n {
            let cx = ((x[i] / hx) as usize).min(ncx - 1);
            let cy = ((y[i] / hy) as usize).min(ncy - 1);
            let c = cx * ncy + cy;
            self.cell_next[i] = self.cell_head[c];
            self.cell_head[c] = i as u32;
        }
        for i in 0..n {
            self.row.clear();
            let cx = ((x[i] / hx) as usize).min(ncx - 1) as isize;
            for dcx in -1isize..=1 {
                let mut col = cx + dcx;
                // Across the x boundary the neighbouring column's image is shifted in y.
                let mut yshift = 0.0;
                if col == ncx as isize {
                    col = 0;
                    yshift = -bx.offset;
                } else if col < 0 {
                    col = ncx as isize - 1;
                    yshift = bx.offset;
                }
                let yc = y[i] + yshift;
                let lo = ((yc - cutoff) / hy).floor() as isize;
                let hi = ((yc + cutoff) / hy).floor() as isize;
                for cyy in lo..=hi {
                    let cy = cyy.rem_euclid(ncy as isize) as usize;
                    let mut j = self.cell_head[col as usize * ncy + cy];
                    while j != NONE && j as usize > i {
                        let ju = j as usize;
                        let s = bx.separation(x[i], y[i], x[ju], y[ju]);
                        let rc = r[i] + r[ju] + skin;
                        if s.dx * s.dx + s.dy * s.dy < rc * rc {
                            self.row.push(j);
                        }
                        j = self.cell_next[ju];
                    }
                }
            }
            self.row.sort_unstable();
            self.row.dedup();
            for &j in &self.row {
                self.pi.push(i as u32);
                self.pj.push(j);
            }
        }
        self.index_rows(n);
    }

    fn index_rows(&mut self, n: usize) {
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        for &i in &self.pi {
            self.row_start[i as usize + 1] += 1;
        }
        for i in 0..n {
            self.row_start[i + 1] += self.row_start[i];
        }
    }

    fn rebuild_brute(&mut self, bx: &LeesEdwardsBox, x: &[f64], y: &[f64], r: &[f64], skin: f64) {
        let n = x.len();
        for i in 0..n {
            for j in i + 1..n {
                let s = bx.separation(x[i], y[i], x[j], y[j]);
                let rc = r[i] + r[j] + skin;
                if s.dx * s.dx + s.dy * s.dy < rc * rc {
                    self.pi.push(i as u32);
                    self.pj.push(j as u32);
                }
            }
        }
    }

    /// Positions the list was built from.
    pub fn built_positions(&self) -> (&[f64], &[f64]) {
        (&self.built_x, &self.built_y)
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.pi.len()
    }

    /// Whether the list holds no pair.
    pub fn is_empty(&self) -> bool {
        self.pi.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lanes_maximum_is_the_running_one() {
        // Every remainder length, a NaN (ignored by both), and the largest value in the
        // remainder, in the first lane and in a middle one.
        for n in 0usize..27 {
            for peak in [0, n / 2, n.saturating_sub(1)] {
                let v: Vec<f64> = (0..n)
                    .map(|i| match i {
                        _ if i == peak => 9.5,
                        5 => f64::NAN,
                        _ => ((i * 37) % 11) as f64 * 0.3,
                    })
                    .collect();
                let running = v.iter().fold(0.0f64, |a, &b| a.max(b));
                assert_eq!(largest(n, |i| v[i]).to_bits(), running.to_bits(), "n {n}");
            }
        }
    }
    use crate::rng::SplitMix64;

    #[test]
    fn cell_list_equals_brute_force_at_any_offset() {
        let mut rng = SplitMix64::new(7);
        let n = 400;
        let (lx, ly) = (30.0, 24.0);
        let x: Vec<f64> = (0..n).map(|_| rng.uniform() * lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.uniform() * ly).collect();
        let r: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1.4 }).collect();
        for offset in [0.0, 0.37, 5.0, 12.0, 23.99] {
            let mut bx = LeesEdwardsBox::new(lx, ly);
            bx.offset = offset;
            let mut a = VerletList::new();
            a.rebuild(&bx, &x, &y, &r, 0.6);
            let mut b = VerletList::new();
            b.rebuild_brute(&bx, &x, &y, &r, 0.6);
            assert_eq!(a.pi, b.pi, "offset {offset}");
            assert_eq!(a.pj, b.pj, "offset {offset}");
            assert!(!a.is_empty());
        }
    }
}
