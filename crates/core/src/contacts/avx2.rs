//! [`super::elastic_forces`] four pairs at a time, for CPUs with AVX2 (checked at run time).
//!
//! Every lane does the scalar loop's operations in the scalar order (no FMA: a fused
//! multiply-add rounds once where the scalar code rounds twice), square root and division are
//! correctly rounded in either form, and the sums into `fx`, `fy` are added one lane at a time
//! in pair order; so the result is the scalar loop's, bit for bit.
//!
//! The lanes run over the flat pair list, not row by row: at N ≈ 1000 a row holds 2.7 pairs
//! on average, so row-wise lanes sat idle and mispredicted every row's end (1.2× slower than
//! the scalar loop, measured). Flat, the kernel takes 0.73–0.78× the scalar loop's time
//! (`examples/contact_kernels`); what bounds it is the loads that build the lanes and the
//! scalar sums, not the divider.
use crate::geometry::LeesEdwardsBox;
use crate::neighbours::VerletList;
use std::arch::x86_64::*;

/// The lanes of one chunk, spilled for the scalar sums.
#[repr(C, align(32))]
struct Lanes([f64; 4]);

/// Four indices, spilled.
#[repr(C, align(16))]
struct Lanes32([u32; 4]);

/// The box's constants in four lanes, for [`BoxLanes::separation`].
struct BoxLanes {
    half: __m256d,
    neg_half: __m256d,
    hy: __m256d,
    neg_hy: __m256d,
    lx: __m256d,
    ly: __m256d,
    offset: __m256d,
    one: __m256d,
    minus_one: __m256d,
}

impl BoxLanes {
    #[target_feature(enable = "avx2")]
    fn new(bx: &LeesEdwardsBox) -> Self {
        BoxLanes {
            half: _mm256_set1_pd(0.5 * bx.lx),
            neg_half: _mm256_set1_pd(-(0.5 * bx.lx)),
            hy: _mm256_set1_pd(0.5 * bx.ly),
            neg_hy: _mm256_set1_pd(-(0.5 * bx.ly)),
            lx: _mm256_set1_pd(bx.lx),
            ly: _mm256_set1_pd(bx.ly),
            offset: _mm256_set1_pd(bx.offset),
            one: _mm256_set1_pd(1.0),
            minus_one: _mm256_set1_pd(-1.0),
        }
    }

    /// `LeesEdwardsBox::separation` of four pairs, bit for bit: one x image, then at most two
    /// y corrections each way (|dy| < 2·ly after the shift), which is what its loops do.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn separation(&self, xi: __m256d, yi: __m256d, xj: __m256d, yj: __m256d) -> (__m256d, __m256d) {
        let mut dx = _mm256_sub_pd(xj, xi);
        let mut dy = _mm256_sub_pd(yj, yi);
        let right = _mm256_cmp_pd::<_CMP_GT_OQ>(dx, self.half);
        let left = _mm256_cmp_pd::<_CMP_LT_OQ>(dx, self.neg_half);
        let sf = _mm256_or_pd(
            _mm256_and_pd(right, self.minus_one),
            _mm256_and_pd(left, self.one),
        );
        dx = _mm256_add_pd(dx, _mm256_mul_pd(sf, self.lx));
        dy = _mm256_add_pd(dy, _mm256_mul_pd(sf, self.offset));
        for _ in 0..2 {
            let above = _mm256_cmp_pd::<_CMP_GT_OQ>(dy, self.hy);
            dy = _mm256_blendv_pd(dy, _mm256_sub_pd(dy, self.ly), above);
        }
        for _ in 0..2 {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(dy, self.neg_hy);
            dy = _mm256_blendv_pd(dy, _mm256_add_pd(dy, self.ly), below);
        }
        (dx, dy)
    }
}

/// One chunk of four pairs from `p` of the flat list, as both kernels take it: the indices
/// (checked against n), the Lees–Edwards separation, reach, d² and the touching test (a NaN
/// distance counts as touching, as in the scalar loops).
struct PairLanes {
    ii: __m128i,
    jj: __m128i,
    dx: __m256d,
    dy: __m256d,
    reach: __m256d,
    d2: __m256d,
    touching: __m256d,
}

/// Loads and measures the chunk of four pairs from `p` ([`PairLanes`]); the indices are also
/// spilled to `spill` for the kernels' lane-by-lane stores. The last chunk's missing lanes
/// repeat its first pair; the kernels mask them out.
///
/// Always inlined, and without a target feature of its own: it runs inside the two AVX2
/// kernels, where a call (the inliner declines a helper this size) cost 17 % of their time.
///
/// # Safety
/// Only called from AVX2 code; `p` < the list's length; `pi`, `pj`, `reach` of the list's
/// length; `x`, `y` of equal length n, and `last` = n − 1 in every lane.
#[inline(always)]
unsafe fn pair_lanes(
    lanes_box: &BoxLanes,
    (pi, pj, reach): (&[u32], &[u32], &[f64]),
    p: usize,
    last: __m128i,
    (x, y): (&[f64], &[f64]),
    (is, js): (&mut Lanes32, &mut Lanes32),
) -> PairLanes {
    let np = pj.len();
    let load_idx = |v: &[u32]| {
        if p + 4 <= np {
            _mm_loadu_si128(v.as_ptr().add(p) as *const __m128i)
        } else {
            let mut pad = [v[p]; 4];
            pad[..np - p].copy_from_slice(&v[p..]);
            _mm_loadu_si128(pad.as_ptr() as *const __m128i)
        }
    };
    let (ii, jj) = (load_idx(pi), load_idx(pj));
    // Unsigned index ≤ n − 1 in every lane, or no load happens.
    let inside = _mm_and_si128(
        _mm_cmpeq_epi32(_mm_min_epu32(ii, last), ii),
        _mm_cmpeq_epi32(_mm_min_epu32(jj, last), jj),
    );
    assert!(
        _mm_movemask_epi8(inside) == 0xffff,
        "Verlet index out of range"
    );
    _mm_store_si128(is.0.as_mut_ptr() as *mut __m128i, ii);
    _mm_store_si128(js.0.as_mut_ptr() as *mut __m128i, jj);
    // Scalar loads, not vgatherdpd: with the Gather Data Sampling mitigation in microcode a
    // gather costs more than its four loads.
    let load = |v: &[f64], at: &Lanes32| {
        _mm256_set_pd(
            *v.get_unchecked(at.0[3] as usize),
            *v.get_unchecked(at.0[2] as usize),
            *v.get_unchecked(at.0[1] as usize),
            *v.get_unchecked(at.0[0] as usize),
        )
    };
    let (xi, yi) = (load(x, is), load(y, is));
    let (xj, yj) = (load(x, js), load(y, js));
    let (dx, dy) = lanes_box.separation(xi, yi, xj, yj);
    // rᵢ + rⱼ from the list (the same sum, made at its build): one load where the radii
    // were eight scalar loads and their inserts, 7 % of the kernel (contact_kernels).
    let reach = if p + 4 <= np {
        _mm256_loadu_pd(reach.as_ptr().add(p))
    } else {
        let mut pad = [reach[p]; 4];
        pad[..np - p].copy_from_slice(&reach[p..]);
        _mm256_loadu_pd(pad.as_ptr())
    };
    let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    let touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(d2, _mm256_mul_pd(reach, reach));
    PairLanes {
        ii,
        jj,
        dx,
        dy,
        reach,
        d2,
        touching,
    }
}

/// [`super::elastic_forces`] with the pair geometry and force in four lanes.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn elastic_forces(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    k: f64,
    verlet: &VerletList,
    fx: &mut [f64],
    fy: &mut [f64],
    max_overlap: f64,
) -> Option<(usize, f64)> {
    let (pi, pj, reach) = (&verlet.pi[..], &verlet.pj[..], &verlet.reach[..]);
    let n = x.len();
    let np = pj.len();
    // The loads below are unchecked: every length is checked here, and every index against
    // n in its chunk.
    assert!(pi.len() == np && reach.len() == np && y.len() == n && fx.len() == n && fy.len() == n);
    assert!(
        n < i32::MAX as usize,
        "indices are compared as 32-bit integers"
    );
    fx.fill(0.0);
    fy.fill(0.0);
    let mut first = None;
    if np == 0 {
        return first;
    }
    let lanes_box = BoxLanes::new(bx);
    let one = _mm256_set1_pd(1.0);
    let zero = _mm256_setzero_pd();
    let kv = _mm256_set1_pd(k);
    let limit = _mm256_set1_pd(max_overlap);
    let last = _mm_set1_epi32((n - 1) as i32);
    // lane_masks[c]: the first c lanes set.
    let lane_masks: [__m256d; 5] = std::array::from_fn(|c| {
        let on = |l: usize| if l < c { -1i64 } else { 0 };
        _mm256_castsi256_pd(_mm256_set_epi64x(on(3), on(2), on(1), on(0)))
    });
    let (mut is, mut js) = (Lanes32([0; 4]), Lanes32([0; 4]));
    let (mut gxs, mut gys, mut dls) = (Lanes([0.0; 4]), Lanes([0.0; 4]), Lanes([0.0; 4]));
    let mut p = 0;
    while p < np {
        let count = (np - p).min(4);
        let PairLanes {
            dx,
            dy,
            reach,
            d2,
            touching,
            ..
        } = pair_lanes(
            &lanes_box,
            (pi, pj, reach),
            p,
            last,
            (x, y),
            (&mut is, &mut js),
        );
        let dc = _mm256_sqrt_pd(d2);
        let dl = _mm256_sub_pd(reach, dc);
        let apart = _mm256_cmp_pd::<_CMP_GT_OQ>(dc, zero);
        let inv = _mm256_div_pd(one, dc);
        let ux = _mm256_blendv_pd(one, _mm256_mul_pd(dx, inv), apart);
        let uy = _mm256_blendv_pd(zero, _mm256_mul_pd(dy, inv), apart);
        let f = _mm256_mul_pd(kv, dl);
        // A pair that does not touch, and a lane past the end (a repeat of the chunk's first
        // pair), adds zero: no sum is ever −0 (they start at +0, and x + y is −0 only for
        // x = y = −0), so x ± 0 = x, whichever zero. Four lanes every time, so the loop has
        // no trip count to mispredict.
        let keep = _mm256_and_pd(touching, lane_masks[count]);
        _mm256_store_pd(
            gxs.0.as_mut_ptr(),
            _mm256_and_pd(keep, _mm256_mul_pd(f, ux)),
        );
        _mm256_store_pd(
            gys.0.as_mut_ptr(),
            _mm256_and_pd(keep, _mm256_mul_pd(f, uy)),
        );
        // In pair order, j's sum then i's, as the scalar loop: each bubble's sum sees the
        // same additions in the same order (i's row keeps it in a register there; no other
        // pair of the row touches i).
        for l in 0..4 {
            let (i, j) = (is.0[l] as usize, js.0[l] as usize);
            *fx.get_unchecked_mut(j) += gxs.0[l];
            *fy.get_unchecked_mut(j) += gys.0[l];
            *fx.get_unchecked_mut(i) -= gxs.0[l];
            *fy.get_unchecked_mut(i) -= gys.0[l];
        }
        if first.is_none() {
            let over = _mm256_and_pd(keep, _mm256_cmp_pd::<_CMP_GT_OQ>(dl, limit));
            let mask = _mm256_movemask_pd(over);
            if mask != 0 {
                _mm256_store_pd(dls.0.as_mut_ptr(), dl);
                let l = mask.trailing_zeros() as usize;
                first = Some((is.0[l] as usize, dls.0[l]));
            }
        }
        p += 4;
    }
    first
}

/// Permutations that move the kept lanes of a 4-bit mask to the front, in order: as eight
/// 32-bit indices for four f64 lanes (`vpermps`), and as four for four u32 lanes
/// (`vpermilps`). Lanes past the kept ones are don't-cares.
const fn compress_tables() -> ([[i32; 8]; 16], [[i32; 4]; 16]) {
    let (mut f, mut u) = ([[0i32; 8]; 16], [[0i32; 4]; 16]);
    let mut mask = 0;
    while mask < 16 {
        let (mut k, mut l) = (0usize, 0i32);
        while l < 4 {
            if mask & (1 << l) != 0 {
                f[mask][2 * k] = 2 * l;
                f[mask][2 * k + 1] = 2 * l + 1;
                u[mask][k] = l;
                k += 1;
            }
            l += 1;
        }
        mask += 1;
    }
    (f, u)
}

static COMPRESS: ([[i32; 8]; 16], [[i32; 4]; 16]) = compress_tables();

/// [`super::touching_pairs`] and [`super::geometry`] four pairs at a time, bit for bit: the
/// separation, d², d, δ and the normal in four lanes in the scalar order (the geometry's
/// unit normal (1, 0) at d = 0 included), then each output array takes the chunk's touching
/// pairs in one
/// store, moved to the front by a permutation (AVX2 has no compress-store), and the count
/// advances by how many touched. The lanes past the kept ones land in slots the next chunk
/// overwrites or past the count, hence [`super::PAIR_SLACK`].
///
/// Why: the scalar pass is seven stores per pair, kept or not, one pair's loads at a time,
/// and then a second pass for the geometry; here it is nine vector stores per four pairs.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn touching_pairs(
    bx: &LeesEdwardsBox,
    x: &[f64],
    y: &[f64],
    verlet: &VerletList,
    out: &mut super::Contacts,
) -> usize {
    let (pi, pj, reach) = (&verlet.pi[..], &verlet.pj[..], &verlet.reach[..]);
    let n = x.len();
    let np = pj.len();
    let room = np + super::PAIR_SLACK;
    // The loads and stores below are unchecked: every length is checked here, and every
    // index against n in its chunk.
    assert!(pi.len() == np && reach.len() == np && y.len() == n);
    assert!(n < i32::MAX as usize && np < i32::MAX as usize);
    assert!(
        [out.i.len(), out.j.len(), out.pair.len()]
            .iter()
            .all(|&l| l >= room)
            && [
                out.rx.len(),
                out.ry.len(),
                out.d.len(),
                out.delta.len(),
                out.nx.len(),
                out.ny.len(),
            ]
            .iter()
            .all(|&l| l >= room),
        "contact arrays shorter than the pairs and their slack"
    );
    let lanes_box = BoxLanes::new(bx);
    let last = _mm_set1_epi32((n - 1) as i32);
    let lane_masks: [__m256d; 5] = std::array::from_fn(|c| {
        let on = |l: usize| if l < c { -1i64 } else { 0 };
        _mm256_castsi256_pd(_mm256_set_epi64x(on(3), on(2), on(1), on(0)))
    });
    let steps = _mm_setr_epi32(0, 1, 2, 3);
    let (mut is, mut js) = (Lanes32([0; 4]), Lanes32([0; 4]));
    let (oi, oj, op) = (
        out.i.as_mut_ptr(),
        out.j.as_mut_ptr(),
        out.pair.as_mut_ptr(),
    );
    let (orx, ory, od, odelta) = (
        out.rx.as_mut_ptr(),
        out.ry.as_mut_ptr(),
        out.d.as_mut_ptr(),
        out.delta.as_mut_ptr(),
    );
    let (onx, ony) = (out.nx.as_mut_ptr(), out.ny.as_mut_ptr());
    let one = _mm256_set1_pd(1.0);
    let zero = _mm256_setzero_pd();
    let mut m = 0;
    let mut p = 0;
    while p < np {
        let count = (np - p).min(4);
        let PairLanes {
            ii,
            jj,
            dx,
            dy,
            reach,
            d2,
            touching,
        } = pair_lanes(
            &lanes_box,
            (pi, pj, reach),
            p,
            last,
            (x, y),
            (&mut is, &mut js),
        );
        let keep = _mm256_movemask_pd(_mm256_and_pd(touching, lane_masks[count])) as usize;
        let pf = _mm256_loadu_si256(COMPRESS.0[keep].as_ptr() as *const __m256i);
        let pu = _mm_loadu_si128(COMPRESS.1[keep].as_ptr() as *const __m128i);
        let front =
            |v: __m256d| _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), pf));
        let front32 = |v: __m128i| _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(v), pu));
        // m ≤ p < np, so the four slots from m lie within np + PAIR_SLACK.
        // The geometry pass's operations, in its order, on every lane: a quarter of the
        // square roots and divisions are wasted on pairs apart, which costs less than a
        // second pass over the compacted arrays.
        let dc = _mm256_sqrt_pd(d2);
        let inv = _mm256_div_pd(one, dc);
        let apart = _mm256_cmp_pd::<_CMP_GT_OQ>(dc, zero);
        let ux = _mm256_blendv_pd(one, _mm256_mul_pd(dx, inv), apart);
        let uy = _mm256_and_pd(apart, _mm256_mul_pd(dy, inv));
        _mm256_storeu_pd(orx.add(m), front(dx));
        _mm256_storeu_pd(ory.add(m), front(dy));
        _mm256_storeu_pd(od.add(m), front(dc));
        _mm256_storeu_pd(odelta.add(m), front(_mm256_sub_pd(reach, dc)));
        _mm256_storeu_pd(onx.add(m), front(ux));
        _mm256_storeu_pd(ony.add(m), front(uy));
        _mm_storeu_si128(oi.add(m) as *mut __m128i, front32(ii));
        _mm_storeu_si128(oj.add(m) as *mut __m128i, front32(jj));
        let pairs = _mm_add_epi32(_mm_set1_epi32(p as i32), steps);
        _mm_storeu_si128(op.add(m) as *mut __m128i, front32(pairs));
        m += keep.count_ones() as usize;
        p += 4;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::super::elastic_forces_scalar;
    use crate::geometry::LeesEdwardsBox;
    use crate::neighbours::VerletList;
    use crate::rng::SplitMix64;

    /// Force bits and the first over-limit contact (its overlap as bits) of one kernel.
    type Outcome = (Vec<u64>, Option<(usize, u64)>);

    /// The scalar kernel's outcome and the lanes'.
    fn both(
        bx: &LeesEdwardsBox,
        x: &[f64],
        y: &[f64],
        r: &[f64],
        verlet: &VerletList,
        limit: f64,
    ) -> [Outcome; 2] {
        let n = x.len();
        let run = |lanes: bool| {
            let (mut fx, mut fy) = (vec![7.0; n], vec![7.0; n]);
            let first = if lanes {
                // SAFETY: only called after the caller checked AVX2.
                unsafe { super::elastic_forces(bx, x, y, 1.0, verlet, &mut fx, &mut fy, limit) }
            } else {
                elastic_forces_scalar(bx, x, y, r, 1.0, verlet, &mut fx, &mut fy, limit)
            };
            let bits = fx.iter().chain(&fy).map(|v| v.to_bits()).collect();
            (bits, first.map(|(i, d)| (i, d.to_bits())))
        };
        [run(false), run(true)]
    }

    /// A dense random packing in a sheared box, so pairs cross both boundaries and the image
    /// shift takes all three values.
    fn packing(seed: u64, n: usize, side: f64) -> (LeesEdwardsBox, Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = SplitMix64::new(seed);
        let mut bx = LeesEdwardsBox::new(side, side);
        bx.set_strain(0.37 + rng.uniform());
        let x = (0..n).map(|_| rng.uniform() * side).collect();
        let y = (0..n).map(|_| rng.uniform() * side).collect();
        let r = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1.4 }).collect();
        (bx, x, y, r)
    }

    #[test]
    #[should_panic(expected = "built with other radii")]
    fn a_list_built_with_other_radii_is_refused() {
        // The lanes read rᵢ + rⱼ from the list: forces from other radii would be wrong.
        let (bx, x, y, r) = packing(9, 200, 18.0);
        let mut verlet = VerletList::new();
        verlet.rebuild(&bx, &x, &y, &r, 0.6);
        let grown: Vec<f64> = r.iter().map(|r| r * 1.01).collect();
        let (mut fx, mut fy) = (vec![0.0; 200], vec![0.0; 200]);
        super::super::elastic_forces(&bx, &x, &y, &grown, 1.0, &verlet, &mut fx, &mut fy, 1.0);
    }

    #[test]
    fn four_lanes_give_the_scalar_forces_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        for (seed, n, side) in [(1, 300, 30.0), (2, 97, 12.0), (3, 1000, 50.0), (4, 5, 9.0)] {
            let (bx, mut x, mut y, r) = packing(seed, n, side);
            // Coincident centres (d = 0) and a centre on the box edge.
            x[3] = x[1];
            y[3] = y[1];
            x[4] = 0.0;
            let mut verlet = VerletList::new();
            verlet.rebuild(&bx, &x, &y, &r, 0.6);
            assert!(
                verlet.len() > n / 2,
                "too few pairs to test: {}",
                verlet.len()
            );
            for limit in [f64::INFINITY, 1.5, 0.3] {
                let [scalar, lanes] = both(&bx, &x, &y, &r, &verlet, limit);
                assert_eq!(scalar, lanes, "seed {seed}, limit {limit}");
                if limit == 0.3 {
                    assert!(scalar.1.is_some(), "a random packing has overlaps over 0.3");
                }
            }
            // A NaN position counts as touching in both, and spreads the same way.
            x[2] = f64::NAN;
            let [scalar, lanes] = both(&bx, &x, &y, &r, &verlet, 0.3);
            assert_eq!(scalar, lanes, "seed {seed}, NaN position");
        }
    }

    /// Every array of the pair pass and the geometry, up to the count, as bits.
    fn pair_pass(
        bx: &LeesEdwardsBox,
        x: &[f64],
        y: &[f64],
        r: &[f64],
        verlet: &VerletList,
        lanes: bool,
    ) -> (usize, Vec<u64>) {
        let mut c = super::super::Contacts::default();
        let room = verlet.len() + super::super::PAIR_SLACK;
        // Stale values in the slots, as a previous step leaves them.
        for v in [
            &mut c.rx,
            &mut c.ry,
            &mut c.d,
            &mut c.delta,
            &mut c.nx,
            &mut c.ny,
        ] {
            v.resize(room, 7.5);
        }
        for v in [&mut c.i, &mut c.j, &mut c.pair] {
            v.resize(room, 9);
        }
        let m = if lanes {
            // SAFETY: only called after the caller checked AVX2.
            unsafe { super::touching_pairs(bx, x, y, verlet, &mut c) }
        } else {
            let m = super::super::touching_pairs_scalar(bx, x, y, r, verlet, &mut c);
            let (d, delta) = (&mut c.d[..m], &mut c.delta[..m]);
            let (nx, ny) = (&mut c.nx[..m], &mut c.ny[..m]);
            super::super::geometry(d, delta, nx, ny, &c.rx[..m], &c.ry[..m]);
            m
        };
        let mut bits: Vec<u64> = Vec::new();
        for v in [&c.i, &c.j, &c.pair] {
            bits.extend(v[..m].iter().map(|&u| u as u64));
        }
        for v in [&c.rx, &c.ry, &c.d, &c.delta, &c.nx, &c.ny] {
            bits.extend(v[..m].iter().map(|f| f.to_bits()));
        }
        (m, bits)
    }

    #[test]
    fn four_lanes_find_the_scalar_contacts_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let mut apart = false;
        for (seed, n, side) in [(1, 300, 30.0), (2, 97, 12.0), (3, 1000, 50.0), (4, 5, 9.0)] {
            let (bx, mut x, mut y, r) = packing(seed, n, side);
            x[3] = x[1];
            y[3] = y[1];
            x[4] = 0.0;
            let mut verlet = VerletList::new();
            verlet.rebuild(&bx, &x, &y, &r, 0.6);
            let scalar = pair_pass(&bx, &x, &y, &r, &verlet, false);
            assert!(scalar.0 > 0, "seed {seed}: no pair touches");
            apart |= scalar.0 < verlet.len();
            assert_eq!(
                scalar,
                pair_pass(&bx, &x, &y, &r, &verlet, true),
                "seed {seed}"
            );
            // A NaN position: its pairs count as touching in both.
            x[2] = f64::NAN;
            let scalar = pair_pass(&bx, &x, &y, &r, &verlet, false);
            assert_eq!(
                scalar,
                pair_pass(&bx, &x, &y, &r, &verlet, true),
                "seed {seed}, NaN"
            );
        }
        assert!(apart, "the test needs pairs that do not touch");
    }
}
