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
    /// rᵢ + rⱼ of each pair, from the radii the list was built with: the contact kernels'
    /// lanes load it as one vector instead of gathering eight radii per four pairs.
    pub reach: Vec<f64>,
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
    /// Largest squared displacement in `disp_x`, `disp_y`, kept by the passes that add to
    /// them, so the check at every step reads it instead of a pass of its own.
    max2: f64,
    /// Positions at the last build (the solver orders its factor by them).
    built_x: Vec<f64>,
    built_y: Vec<f64>,
    /// Cell-sorted copy of the bubbles and each cell's first entry in it (rebuild scratch).
    sorted: Vec<Sorted>,
    cell_start: Vec<u32>,
    cell_fill: Vec<u32>,
    /// First pair of each bubble's row (pairs are sorted by lower index): `row_start[i]..
    /// row_start[i + 1]` are bubble i's pairs, so its position loads once per row.
    pub row_start: Vec<u32>,
}

/// `c.rem_euclid(n)` for the few rows around the box a cell range reaches: a 64-bit
/// division costs more than the rest of a column's set-up.
#[inline]
fn cell_row(mut c: isize, n: isize) -> isize {
    while c < 0 {
        c += n;
    }
    while c >= n {
        c -= n;
    }
    c
}

/// One bubble in the rebuild's cell order: what a distance test reads, side by side.
#[derive(Clone, Copy, Debug, Default)]
struct Sorted {
    x: f64,
    y: f64,
    r: f64,
    j: u32,
}

/// `v.floor() as isize` without a call: on baseline x86-64 `floor` is a libm call. The
/// truncation, one less when it rounded up (NaN gives 0 and out-of-range values saturate,
/// as the cast of the floor does).
#[inline]
fn floor_index(v: f64) -> isize {
    let t = v as isize;
    t.saturating_sub(isize::from(t as f64 > v))
}

/// The largest of `f(0)`, …, `f(n − 1)` and 0, NaNs ignored (as `f64::max` does), in eight
/// running maxima: one is a chain of dependent 4-cycle operations, and the rebuild checks
/// run it over every bubble at every step. The maximum of a set does not depend on the order
/// it is taken in, so the result is the one running maximum's.
///
/// A maximum is taken as `if v > m { v } else { m }`: one `maxpd` (`f64::max` adds a NaN
/// test and a blend), and the same value, since `m` starts at 0 and so is never NaN, and
/// a NaN `v` compares false. (For −0 against +0 either may be kept; the callers' squares are
/// never −0.)
#[inline(always)]
fn largest(n: usize, f: impl Fn(usize) -> f64) -> f64 {
    const LANES: usize = 8;
    let max = |m: f64, v: f64| if v > m { v } else { m };
    let mut m = [0.0f64; LANES];
    let full = n - n % LANES;
    for c in (0..full).step_by(LANES) {
        for (l, ml) in m.iter_mut().enumerate() {
            *ml = max(*ml, f(c + l));
        }
    }
    (full..n).fold(m.iter().fold(0.0, |a, &b| max(a, b)), |a, i| max(a, f(i)))
}

impl VerletList {
    /// An empty list; call [`VerletList::rebuild`] before use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the motion of one step: non-affine velocities `ux`, `uy` over `dt`, strain `dgamma`.
    #[inline(always)]
    pub fn record_motion(&mut self, ux: &[f64], uy: &[f64], dt: f64, dgamma: f64) {
        let n = self.disp_x.len();
        let (px, py) = (&mut self.disp_x[..n], &mut self.disp_y[..n]);
        for ((p, q), (u, v)) in px.iter_mut().zip(py).zip(ux[..n].iter().zip(&uy[..n])) {
            *p += u * dt;
            *q += v * dt;
        }
        self.recorded(dgamma);
    }

    /// Keeps `max2` and the strain after the displacements grew by one step of strain `dgamma`:
    /// a pass over fresh data in the cache, where the check at every step made a pass of its
    /// own over data one step old.
    #[inline(always)]
    fn recorded(&mut self, dgamma: f64) {
        let n = self.disp_x.len();
        let (px, py) = (&self.disp_x[..n], &self.disp_y[..n]);
        self.max2 = largest(n, |i| px[i] * px[i] + py[i] * py[i]);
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
        let n = self.disp_x.len();
        let (px, py) = (&mut self.disp_x[..n], &mut self.disp_y[..n]);
        for ((p, q), (d, e)) in px.iter_mut().zip(py).zip(dx[..n].iter().zip(&dy[..n])) {
            *p += d;
            *q += e;
        }
        self.recorded(dgamma);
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
        self.too_far(self.max2, self.strain_since)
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
        self.max2 = 0.0;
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
            self.pair_reach(r);
            return;
        }
        let hx = bx.lx / ncx as f64;
        let hy = bx.ly / ncy as f64;
        let cell_of = |i: usize| {
            let cx = ((x[i] / hx) as usize).min(ncx - 1);
            let cy = ((y[i] / hy) as usize).min(ncy - 1);
            cx * ncy + cy
        };
        // Bubbles sorted by cell (a counting sort, so each cell lists them in increasing
        // order), with their positions and radii copied alongside: a cell's candidates are one
        // contiguous run, not a linked chain of dependent loads across the arrays.
        let cells = ncx * ncy;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for i in 0..n {
            self.cell_start[cell_of(i) + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start[..cells]);
        self.sorted.clear();
        self.sorted.resize(n, Sorted::default());
        for i in 0..n {
            let slot = &mut self.cell_fill[cell_of(i)];
            self.sorted[*slot as usize] = Sorted {
                x: x[i],
                y: y[i],
                r: r[i],
                j: i as u32,
            };
            *slot += 1;
        }
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        let mut m = 0;
        for i in 0..n {
            let cx = ((x[i] / hx) as usize).min(ncx - 1) as isize;
            // Each column's candidates as one run of the sorted order, or two where its
            // cells wrap around y (or the whole column when they reach around it: each
            // cell once, so no duplicates to remove).
            let mut runs = [0..0, 0..0, 0..0, 0..0, 0..0, 0..0];
            let rows = |yc: f64| {
                (
                    floor_index((yc - cutoff) / hy),
                    floor_index((yc + cutoff) / hy),
                )
            };
            // Columns without a shift share the rows of y itself.
            let unshifted = rows(y[i]);
            for (dcx, pair) in (-1isize..=1).zip(runs.chunks_exact_mut(2)) {
                let mut col = cx + dcx;
                // Across the x boundary the neighbouring column's image is shifted in y.
                let (lo, hi) = if col == ncx as isize {
                    col = 0;
                    rows(y[i] + -bx.offset)
                } else if col < 0 {
                    col = ncx as isize - 1;
                    rows(y[i] + bx.offset)
                } else {
                    // (y + 0.0 would give the same rows.)
                    unshifted
                };
                let base = col as usize * ncy;
                let cell = |cy: isize| self.cell_start[base + cy as usize] as usize;
                let ny = ncy as isize;
                if hi - lo + 1 >= ny {
                    pair[0] = cell(0)..cell(ny);
                } else {
                    let (l, h) = (cell_row(lo, ny), cell_row(hi, ny));
                    if l <= h {
                        pair[0] = cell(l)..cell(h + 1);
                    } else {
                        pair[0] = cell(l)..cell(ny);
                        pair[1] = cell(0)..cell(h + 1);
                    }
                }
            }
            // Room for every candidate, then each written and kept by the test: which pass
            // is data, and a branch on it mispredicted about every third time. The room
            // grows by doubling, not by a resize (a fill) per bubble.
            let row_from = m;
            let candidates: usize = runs.iter().map(|run| run.len()).sum();
            if self.pj.len() < m + candidates {
                self.pj.resize(2 * (m + candidates), 0);
            }
            for run in runs {
                for b in &self.sorted[run] {
                    let s = bx.separation(x[i], y[i], b.x, b.y);
                    let rc = r[i] + b.r + skin;
                    self.pj[m] = b.j;
                    m += usize::from((b.j as usize > i) & (s.dx * s.dx + s.dy * s.dy < rc * rc));
                }
            }
            self.pj[row_from..m].sort_unstable();
            self.row_start[i + 1] = m as u32;
        }
        self.pj.truncate(m);
        for i in 0..n {
            let row = self.row_start[i] as usize..self.row_start[i + 1] as usize;
            self.pi.resize(row.end, i as u32);
        }
        self.pair_reach(r);
    }

    /// Fills `reach` from the pairs (rᵢ + rⱼ, the kernels' order of the sum).
    fn pair_reach(&mut self, r: &[f64]) {
        self.reach.clear();
        let pairs = self.pi.iter().zip(&self.pj);
        self.reach
            .extend(pairs.map(|(&i, &j)| r[i as usize] + r[j as usize]));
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
    fn the_cell_helpers_agree_with_floor_and_rem_euclid() {
        let values = [
            -3.5,
            -3.0,
            -2.999_999_999,
            -0.5,
            -0.0,
            0.0,
            0.25,
            1.0,
            2.5,
            1e300,
            -1e300,
            f64::NAN,
        ];
        for v in values {
            assert_eq!(floor_index(v), v.floor() as isize, "floor of {v}");
        }
        for c in -9isize..=17 {
            assert_eq!(cell_row(c, 5), c.rem_euclid(5), "row {c}");
        }
    }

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

    /// The cell list at skin 0.6, after checking it pair for pair against every pair tested.
    fn cells_match_brute_force(bx: &LeesEdwardsBox, x: &[f64], y: &[f64], r: &[f64]) -> VerletList {
        let mut a = VerletList::new();
        a.rebuild(bx, x, y, r, 0.6);
        let mut b = VerletList::new();
        b.rebuild_brute(bx, x, y, r, 0.6);
        assert_eq!((&a.pi, &a.pj), (&b.pi, &b.pj), "offset {}", bx.offset);
        a
    }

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
            assert!(!cells_match_brute_force(&bx, &x, &y, &r).is_empty());
        }
    }

    #[test]
    fn every_pair_carries_its_reach_from_the_cell_and_the_brute_force_paths() {
        let mut rng = SplitMix64::new(5);
        // 400 bubbles take the cell list, 40 the all-pairs loop (under 64).
        for n in [400, 40] {
            let side = (n as f64 * 1.5).sqrt();
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * side).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * side).collect();
            let r: Vec<f64> = (0..n).map(|_| 1.0 + 0.4 * rng.uniform()).collect();
            let mut v = VerletList::new();
            v.rebuild(&LeesEdwardsBox::new(side, side), &x, &y, &r, 0.6);
            assert!(!v.is_empty() && v.reach.len() == v.len(), "n {n}");
            for ((&i, &j), &reach) in v.pi.iter().zip(&v.pj).zip(&v.reach) {
                assert_eq!(reach.to_bits(), (r[i as usize] + r[j as usize]).to_bits());
            }
        }
    }

    #[test]
    fn cell_list_equals_brute_force_in_a_box_three_cells_high_and_on_cell_edges() {
        // ly = 11 over a cutoff of 3.4 gives three rows of cells, so a bubble's range of
        // rows reaches around the box (the whole-column case); x = 30 gives eight columns.
        // Half the bubbles sit exactly on cell edges and on the box's lower edges.
        let mut rng = SplitMix64::new(11);
        let n = 150;
        let (lx, ly) = (30.0, 11.0);
        let (hx, hy) = (lx / 8.0, ly / 3.0);
        let mut x: Vec<f64> = (0..n).map(|_| rng.uniform() * lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.uniform() * ly).collect();
        for i in (0..n).step_by(2) {
            x[i] = (i % 8) as f64 * hx;
            y[i] = (i % 3) as f64 * hy;
        }
        let r: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1.4 }).collect();
        for offset in [0.0, 0.5 * hy, hy, 10.99] {
            let mut bx = LeesEdwardsBox::new(lx, ly);
            bx.offset = offset;
            assert!(cells_match_brute_force(&bx, &x, &y, &r).len() > n);
        }
    }

    #[test]
    fn the_kept_largest_displacement_is_a_fresh_maximum_after_every_record() {
        let mut rng = SplitMix64::new(3);
        let n = 37;
        let bx = LeesEdwardsBox::new(20.0, 20.0);
        let x: Vec<f64> = (0..n).map(|_| rng.uniform() * 20.0).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.uniform() * 20.0).collect();
        let mut v = VerletList::new();
        v.rebuild(&bx, &x, &y, &vec![1.0; n], 0.6);
        let fresh = |v: &VerletList| {
            let (px, py) = (&v.disp_x, &v.disp_y);
            px.iter()
                .zip(py)
                .fold(0.0f64, |m, (a, b)| m.max(a * a + b * b))
        };
        for round in 0..6 {
            let (ux, uy): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|_| (rng.uniform() - 0.5, rng.uniform() - 0.5))
                .unzip();
            if round % 2 == 0 {
                v.record_motion(&ux, &uy, 0.01, 1e-4);
            } else {
                v.record_displacement(&ux, &uy, 1e-4);
            }
            assert!(v.max2 > 0.0);
            assert_eq!(v.max2.to_bits(), fresh(&v).to_bits(), "round {round}");
        }
        v.rebuild(&bx, &x, &y, &vec![1.0; n], 0.6);
        assert_eq!(v.max2, 0.0);
    }
}
