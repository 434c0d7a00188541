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
    r: &[f64],
    k: f64,
    verlet: &VerletList,
    fx: &mut [f64],
    fy: &mut [f64],
    max_overlap: f64,
) -> Option<(usize, f64)> {
    let (pi, pj) = (&verlet.pi[..], &verlet.pj[..]);
    let n = x.len();
    let np = pj.len();
    // The loads below are unchecked: every length is checked here, and every index against
    // n in its chunk.
    assert!(pi.len() == np && y.len() == n && r.len() == n && fx.len() == n && fy.len() == n);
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
    let half = _mm256_set1_pd(0.5 * bx.lx);
    let neg_half = _mm256_set1_pd(-(0.5 * bx.lx));
    let hy = _mm256_set1_pd(0.5 * bx.ly);
    let neg_hy = _mm256_set1_pd(-(0.5 * bx.ly));
    let lx = _mm256_set1_pd(bx.lx);
    let ly = _mm256_set1_pd(bx.ly);
    let offset = _mm256_set1_pd(bx.offset);
    let one = _mm256_set1_pd(1.0);
    let minus_one = _mm256_set1_pd(-1.0);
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
        // The last chunk's missing lanes repeat its first pair; they are computed and
        // dropped.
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
        // Scalar loads, not vgatherdpd: with the Gather Data Sampling mitigation in
        // microcode a gather costs more than its four loads.
        let load = |v: &[f64], at: &Lanes32| {
            _mm256_set_pd(
                *v.get_unchecked(at.0[3] as usize),
                *v.get_unchecked(at.0[2] as usize),
                *v.get_unchecked(at.0[1] as usize),
                *v.get_unchecked(at.0[0] as usize),
            )
        };
        let (xi, yi, ri) = (load(x, &is), load(y, &is), load(r, &is));
        let (xj, yj, rj) = (load(x, &js), load(y, &js), load(r, &js));
        // LeesEdwardsBox::separation: one x image, then at most two y corrections each
        // way (|dy| < 2·ly after the shift), which is what its while loops do.
        let mut dx = _mm256_sub_pd(xj, xi);
        let mut dy = _mm256_sub_pd(yj, yi);
        let right = _mm256_cmp_pd::<_CMP_GT_OQ>(dx, half);
        let left = _mm256_cmp_pd::<_CMP_LT_OQ>(dx, neg_half);
        let sf = _mm256_or_pd(_mm256_and_pd(right, minus_one), _mm256_and_pd(left, one));
        dx = _mm256_add_pd(dx, _mm256_mul_pd(sf, lx));
        dy = _mm256_add_pd(dy, _mm256_mul_pd(sf, offset));
        for _ in 0..2 {
            let above = _mm256_cmp_pd::<_CMP_GT_OQ>(dy, hy);
            dy = _mm256_blendv_pd(dy, _mm256_sub_pd(dy, ly), above);
        }
        for _ in 0..2 {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(dy, neg_hy);
            dy = _mm256_blendv_pd(dy, _mm256_add_pd(dy, ly), below);
        }
        let reach = _mm256_add_pd(ri, rj);
        let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
        // !(d2 ≥ reach²): a NaN distance counts as touching, as in the scalar loop.
        let touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(d2, _mm256_mul_pd(reach, reach));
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
                unsafe { super::elastic_forces(bx, x, y, r, 1.0, verlet, &mut fx, &mut fy, limit) }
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
}
