//! Stage 2, contacts and forces: which Verlet pairs overlap, their geometry, and the harmonic
//! elastic force kδ (thesis Eq. 2.1) summed per bubble.
//!
//! Contacts are kept in the Verlet list's sorted order (i < j), one struct of arrays; the bond
//! vector points from the lower to the higher index, as in the thesis' contact matrix C.

use crate::geometry::{LeesEdwardsBox, Separation};
use crate::neighbours::VerletList;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// The current contact network, as arrays indexed by contact.
#[derive(Debug, Default, Clone)]
pub struct Contacts {
    /// Lower bubble index.
    pub i: Vec<u32>,
    /// Higher bubble index.
    pub j: Vec<u32>,
    /// Bond vector r_j − r_i, x (minimum image).
    pub rx: Vec<f64>,
    /// Bond vector r_j − r_i, y.
    pub ry: Vec<f64>,
    /// Unit normal along the bond, x.
    pub nx: Vec<f64>,
    /// Unit normal along the bond, y.
    pub ny: Vec<f64>,
    /// Centre distance d.
    pub d: Vec<f64>,
    /// Overlap δ = rᵢ + rⱼ − d > 0.
    pub delta: Vec<f64>,
    /// Drag coefficient b_ij of the contact.
    pub b: Vec<f64>,
    /// Index of the contact's pair in the Verlet list (its slot in the solver's pattern).
    pub pair: Vec<u32>,
}

impl Contacts {
    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Whether there is no contact.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// Sets the length of every array the pair pass writes (all but `b`); values kept.
    fn resize_pair_arrays(&mut self, len: usize) {
        for v in [
            &mut self.rx,
            &mut self.ry,
            &mut self.d,
            &mut self.delta,
            &mut self.nx,
            &mut self.ny,
        ] {
            v.resize(len, 0.0);
        }
        for v in [&mut self.i, &mut self.j, &mut self.pair] {
            v.resize(len, 0);
        }
    }

    /// The contacts `keep` selects, with what the velocity solver reads (i, j, b, pair), for
    /// the solver's tests.
    #[cfg(test)]
    pub(crate) fn subset(&self, keep: impl Fn(usize) -> bool) -> Contacts {
        let mut c = Contacts::default();
        for q in (0..self.len()).filter(|&q| keep(q)) {
            c.i.push(self.i[q]);
            c.j.push(self.j[q]);
            c.b.push(self.b[q]);
            c.pair.push(self.pair[q]);
        }
        c
    }

    /// Empties every array (capacity kept).
    pub fn clear(&mut self) {
        self.i.clear();
        self.j.clear();
        self.rx.clear();
        self.ry.clear();
        self.nx.clear();
        self.ny.clear();
        self.d.clear();
        self.delta.clear();
        self.b.clear();
        self.pair.clear();
    }
}

/// Finds the contacts among the Verlet pairs and writes elastic forces `fx`, `fy` per bubble.
///
/// `drag` maps an overlap to the contact's drag coefficient (constant b for the Durian model).
/// Coincident centres (d = 0) have no direction; the force then acts along +x on the higher
/// index, an arbitrary but deterministic choice that separates them.
///
/// Three passes instead of one loop, for speed with the same bits: the pair pass
/// ([`touching_pairs`]) compacts the touching pairs without a branch; the geometry pass has
/// no gather and no store dependency, so the square roots and divisions of successive
/// contacts overlap instead of forming one latency chain, two to an instruction; the force
/// pass adds in contact order, as before. Under AVX2 the first two are one pass in four
/// lanes.
#[allow(clippy::too_many_arguments)]
pub fn find_contacts(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    drag: impl Fn(f64) -> f64,
    verlet: &VerletList,
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
) {
    let np = verlet.pj.len();
    // Every pair is written at slot m and kept by advancing m; the arrays hold np slots and
    // the lanes' slack (only the tail past the previous call's contacts is filled here).
    out.resize_pair_arrays(np + PAIR_SLACK);
    let (m, with_geometry) = touching_pairs(bx, x, y, r, verlet, out);
    out.resize_pair_arrays(m);
    out.b.resize(m, 0.0);
    let (rx, ry) = (&out.rx[..m], &out.ry[..m]);
    let (d, delta) = (&mut out.d[..m], &mut out.delta[..m]);
    let (nx, ny, b) = (&mut out.nx[..m], &mut out.ny[..m], &mut out.b[..m]);
    if !with_geometry {
        geometry(d, delta, nx, ny, rx, ry);
    }
    for (b, dl) in b.iter_mut().zip(delta.iter()) {
        *b = drag(*dl);
    }
    fx.fill(0.0);
    fy.fill(0.0);
    // Row by row, bubble i's force in a register: no contact of a later row touches i (its
    // other bubble has the higher index), so the sums are added in the same order as one
    // contact at a time, without a store-to-load chain through fx[i].
    let (ci, cj) = (&out.i[..m], &out.j[..m]);
    let mut c = 0;
    while c < m {
        let i = ci[c] as usize;
        let (mut ax, mut ay) = (fx[i], fy[i]);
        while c < m && ci[c] as usize == i {
            let j = cj[c] as usize;
            let f = k * delta[c];
            let (gx, gy) = (f * nx[c], f * ny[c]);
            fx[j] += gx;
            fy[j] += gy;
            ax -= gx;
            ay -= gy;
            c += 1;
        }
        fx[i] = ax;
        fy[i] = ay;
    }
}

/// Panics unless `verlet` was built with the radii `r` (its first pair's reach checked): the
/// lanes read rᵢ + rⱼ from the list and never `r`, the scalar loops read `r`, and a list
/// built with other radii would also miss pairs.
fn check_radii(verlet: &VerletList, r: &[f64]) {
    let first = verlet.pi.first().zip(verlet.pj.first());
    assert!(
        verlet.reach.len() == verlet.len()
            && first.is_none_or(|(&i, &j)| verlet.reach[0] == r[i as usize] + r[j as usize]),
        "the Verlet list was built with other radii; rebuild it with these"
    );
}

/// Whether the AVX2 kernels may run: the CPU has AVX2, and bubble and pair indices fit the
/// lanes' 32-bit integers (no real run comes near 2³¹ of either).
#[cfg(target_arch = "x86_64")]
fn lanes_fit(bubbles: usize, pairs: usize) -> bool {
    bubbles < i32::MAX as usize && pairs < i32::MAX as usize && crate::simd::avx2()
}

/// Slots past the Verlet list's length that the pair pass may write (and drop): the lanes
/// store four candidates at every chunk, kept or not.
const PAIR_SLACK: usize = 4;

/// The pair pass of [`find_contacts`]: every touching pair's (i, j, bond vector, d², reach,
/// pair index) compacted into `out`'s first slots in pair order. Returns how many, and
/// whether the pass also did [`geometry`]'s work (the lanes do: d, δ, the normal). `out`'s
/// arrays must hold the list's length plus [`PAIR_SLACK`].
fn touching_pairs(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    verlet: &VerletList,
    out: &mut Contacts,
) -> (usize, bool) {
    check_radii(verlet, r);
    #[cfg(target_arch = "x86_64")]
    if lanes_fit(x.len(), verlet.len()) {
        // SAFETY: the CPU has AVX2, checked just above.
        return (unsafe { avx2::touching_pairs(bx, x, y, verlet, out) }, true);
    }
    (touching_pairs_scalar(bx, x, y, r, verlet, out), false)
}

/// [`touching_pairs`] one pair at a time, row by row (bubble i's position loaded once): the
/// definition the AVX2 lanes reproduce. The compaction has no branch: a quarter of the pairs
/// do not touch, which a branch mispredicts.
fn touching_pairs_scalar(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    verlet: &VerletList,
    out: &mut Contacts,
) -> usize {
    let pj = &verlet.pj[..];
    let np = pj.len();
    let (oi, oj, orx, ory) = (
        &mut out.i[..np],
        &mut out.j[..np],
        &mut out.rx[..np],
        &mut out.ry[..np],
    );
    let (od2, oreach, opair) = (&mut out.d[..np], &mut out.delta[..np], &mut out.pair[..np]);
    let rows = &verlet.row_start;
    debug_assert_eq!(rows.len(), x.len() + 1);
    let mut m = 0;
    for i in 0..rows.len().saturating_sub(1) {
        let (xi, yi, ri) = (x[i], y[i], r[i]);
        for p in rows[i] as usize..rows[i + 1] as usize {
            let j = pj[p] as usize;
            let reach = ri + r[j];
            let s = bx.separation(xi, yi, x[j], y[j]);
            let d2 = s.dx * s.dx + s.dy * s.dy;
            oi[m] = i as u32;
            oj[m] = j as u32;
            orx[m] = s.dx;
            ory[m] = s.dy;
            od2[m] = d2;
            oreach[m] = reach;
            opair[m] = p as u32;
            // `!(≥)` rather than `<`: a NaN distance counts as touching, as it did when
            // this was a branch, so the finiteness check downstream still sees it.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let touching = !(d2 >= reach * reach);
            m += usize::from(touching);
        }
    }
    m
}

/// The geometry of the compacted contacts: d² → d, reach → overlap δ = reach − d, and the unit
/// normal (rx, ry)/d, or (1, 0) at d = 0.
///
/// Square root and division share the divider, which bounds this pass, and the compiler does
/// not pack them for baseline x86-64: two contacts per SSE2 instruction (part of x86-64, so no
/// feature detection) take 6 % off a mean-field step (docs/performance.md). Each lane does the
/// scalar operations in the scalar order, so the bits are those of the scalar loop; the
/// reciprocal of d = 0 is computed and discarded by a mask, as the scalar select discards it.
fn geometry(
    d: &mut [f64],
    delta: &mut [f64],
    nx: &mut [f64],
    ny: &mut [f64],
    rx: &[f64],
    ry: &[f64],
) {
    let m = d.len();
    assert!(delta.len() == m && nx.len() == m && ny.len() == m && rx.len() == m && ry.len() == m);
    let mut c = 0;
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64; every access is at c, c + 1 < m (the assert above
        // gives all six slices length m).
        unsafe {
            let one = _mm_set1_pd(1.0);
            let zero = _mm_setzero_pd();
            while c + 2 <= m {
                let dc = _mm_sqrt_pd(_mm_loadu_pd(d.as_ptr().add(c)));
                _mm_storeu_pd(d.as_mut_ptr().add(c), dc);
                let reach = _mm_loadu_pd(delta.as_ptr().add(c));
                _mm_storeu_pd(delta.as_mut_ptr().add(c), _mm_sub_pd(reach, dc));
                let inv = _mm_div_pd(one, dc);
                let apart = _mm_cmpgt_pd(dc, zero);
                let ux = _mm_mul_pd(_mm_loadu_pd(rx.as_ptr().add(c)), inv);
                let uy = _mm_mul_pd(_mm_loadu_pd(ry.as_ptr().add(c)), inv);
                let ux = _mm_or_pd(_mm_and_pd(apart, ux), _mm_andnot_pd(apart, one));
                let uy = _mm_and_pd(apart, uy);
                _mm_storeu_pd(nx.as_mut_ptr().add(c), ux);
                _mm_storeu_pd(ny.as_mut_ptr().add(c), uy);
                c += 2;
            }
        }
    }
    for c in c..m {
        let dc = d[c].sqrt();
        d[c] = dc;
        delta[c] -= dc;
        let (ux, uy) = if dc > 0.0 {
            let inv = 1.0 / dc;
            (rx[c] * inv, ry[c] * inv)
        } else {
            (1.0, 0.0)
        };
        nx[c] = ux;
        ny[c] = uy;
    }
}

/// The elastic forces of [`find_contacts`], bit for bit, without the contact arrays: for a
/// mean-field step that measures nothing, whose velocities need only `fx`, `fy`.
///
/// Returns the lower bubble and the overlap of the first contact (in contact order) whose
/// overlap exceeds `max_overlap`, the check [`find_contacts`]' caller makes on its arrays.
///
/// One pass with no branch on touching: every pair's force is computed, and a pair that does
/// not touch adds −0 to bubble j and subtracts +0 from bubble i, which leave every value
/// (±0 included) unchanged, so the sums are exactly those of the three-pass version. The
/// square root of a non-touching pair (a quarter of them) is cheaper than the stores of the
/// compaction it replaces.
#[allow(clippy::too_many_arguments)]
pub fn elastic_forces(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    verlet: &VerletList,
    fx: &mut [f64],
    fy: &mut [f64],
    max_overlap: f64,
) -> Option<(usize, f64)> {
    check_radii(verlet, r);
    #[cfg(target_arch = "x86_64")]
    if lanes_fit(x.len(), verlet.len()) {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::elastic_forces(bx, x, y, k, verlet, fx, fy, max_overlap) };
    }
    elastic_forces_scalar(bx, x, y, r, k, verlet, fx, fy, max_overlap)
}

/// [`elastic_forces`] one pair at a time: the definition the AVX2 lanes reproduce (public for
/// the contact-kernel benchmark).
#[allow(clippy::too_many_arguments)]
pub fn elastic_forces_scalar(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    verlet: &VerletList,
    fx: &mut [f64],
    fy: &mut [f64],
    max_overlap: f64,
) -> Option<(usize, f64)> {
    let pj = &verlet.pj[..];
    let rows = &verlet.row_start;
    let n = rows.len().saturating_sub(1);
    debug_assert_eq!(n, x.len());
    fx.fill(0.0);
    fy.fill(0.0);
    let mut first = None;
    for i in 0..n {
        let (xi, yi, ri) = (x[i], y[i], r[i]);
        let (mut ax, mut ay) = (fx[i], fy[i]);
        for &j in &pj[rows[i] as usize..rows[i + 1] as usize] {
            let j = j as usize;
            let reach = ri + r[j];
            let s = bx.separation(xi, yi, x[j], y[j]);
            let d2 = s.dx * s.dx + s.dy * s.dy;
            // As in `find_contacts`: a NaN distance counts as touching.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let touching = !(d2 >= reach * reach);
            let dc = d2.sqrt();
            let dl = reach - dc;
            let (ux, uy) = if dc > 0.0 {
                let inv = 1.0 / dc;
                (s.dx * inv, s.dy * inv)
            } else {
                (1.0, 0.0)
            };
            let f = k * dl;
            let (gx, gy) = (f * ux, f * uy);
            let (jx, jy) = if touching { (gx, gy) } else { (-0.0, -0.0) };
            let (ix, iy) = if touching { (gx, gy) } else { (0.0, 0.0) };
            fx[j] += jx;
            fy[j] += jy;
            ax -= ix;
            ay -= iy;
            if touching && dl > max_overlap && first.is_none() {
                first = Some((i, dl));
            }
        }
        fx[i] = ax;
        fy[i] = ay;
    }
    first
}

/// Appends the contact `(i, j, pair)` at separation `s`, distance `d` and overlap `delta`, with
/// drag `b`, and adds its elastic force k·δ along the bond to both bubbles.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn push_contact(
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
    (i, j, pair): (usize, usize, u32),
    s: &Separation,
    d: f64,
    delta: f64,
    k: f64,
    b: f64,
) {
    let (nx, ny) = if d > 0.0 {
        let inv = 1.0 / d;
        (s.dx * inv, s.dy * inv)
    } else {
        (1.0, 0.0)
    };
    let f = k * delta;
    let (gx, gy) = (f * nx, f * ny);
    fx[j] += gx;
    fy[j] += gy;
    fx[i] -= gx;
    fy[i] -= gy;
    out.i.push(i as u32);
    out.j.push(j as u32);
    out.rx.push(s.dx);
    out.ry.push(s.dy);
    out.nx.push(nx);
    out.ny.push(ny);
    out.d.push(d);
    out.delta.push(delta);
    out.b.push(b);
    out.pair.push(pair);
}

/// The contacts of the given Verlet pairs (indices into the list, ascending), whether they
/// touch or not, with forces `fx`, `fy` per bubble from the linear extension of the force law:
/// a pair at a gap (δ < 0) attracts with k·δ. This is the linearization point of a backward
/// Euler step whose contact set is the one at the end of the step: a contact formed during the
/// step acts over all of it, and its overlap at the end is kδ + k·n·(Δrⱼ − Δrᵢ).
#[allow(clippy::too_many_arguments)]
pub fn pair_contacts(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    k: f64,
    drag: impl Fn(f64) -> f64,
    verlet: &VerletList,
    pairs: &[u32],
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
) {
    out.clear();
    fx.fill(0.0);
    fy.fill(0.0);
    for &p in pairs {
        let i = verlet.pi[p as usize] as usize;
        let j = verlet.pj[p as usize] as usize;
        let s = bx.separation(x[i], y[i], x[j], y[j]);
        let d = (s.dx * s.dx + s.dy * s.dy).sqrt();
        let delta = r[i] + r[j] - d;
        push_contact(
            out,
            fx,
            fy,
            (i, j, p),
            &s,
            d,
            delta,
            k,
            drag(delta.max(0.0)),
        );
    }
}
