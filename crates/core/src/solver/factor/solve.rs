//! The two-right-hand-side solves of a factor, the kernel of every step: both blocks of the
//! scalar system (x- and y-components) side by side, one pass over the factor for both.

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;

/// Solves L·Lᵀ·x = b for the two right-hand sides `rhs` = [b_x | b_y] of a simplicial factor
/// with the fill-reducing permutation `(fwd, inv)`, bit for bit what faer's solve computes.
///
/// Why not faer's: its columns are N apart, so each row touched costs two cache lines and two
/// scalar operations; here the two sides sit side by side (`pairs`), so one 16-byte load and
/// one two-wide multiply-subtract serve both. The operations and their order are faer's:
/// forward, x_j ← x_j·(1/l_jj), then x_i ← x_i − l_ij·x_j down the column; backward, the sum
/// l_ij·x_i from the column's last entry up, from zero, then x_j ← (x_j − sum)·(1/l_jj).
/// Measured: 13 % off a whole forward-Euler step at N ≈ 1000 (bounds checks included it was
/// 3 %: the inner loops are a few instructions per entry, so the unchecked indexing is the gain).
pub(super) fn solve_two_simplicial(
    cp: &[u32],
    ri: &[u32],
    lv: &[f64],
    (fwd, inv): (&[u32], &[u32]),
    pairs: &mut Vec<[f64; 2]>,
    rhs: &mut [f64],
) {
    let n = fwd.len();
    assert!(rhs.len() == 2 * n && cp.len() == n + 1 && inv.len() == n);
    // The rows are below n: checked once per analysis ([`check_structure`]).
    pairs.clear();
    pairs.extend(fwd.iter().map(|&f| [rhs[f as usize], rhs[n + f as usize]]));
    let x = &mut pairs[..n];
    // Scalar on purpose: an AVX2 version (two entries per instruction, same bits) measured
    // 0.94–0.96× these passes' time and 0.99× a whole job (see docs/performance.md), not
    // worth its unsafe lines; the dependences through x from column to column bound them.
    simplicial_passes(cp, ri, lv, x);
    for (i, &v) in inv.iter().enumerate() {
        let xi = x[v as usize];
        rhs[i] = xi[0];
        rhs[n + i] = xi[1];
    }
}

/// The forward and backward passes of [`solve_two_simplicial`] on the interleaved sides `x`.
fn simplicial_passes(cp: &[u32], ri: &[u32], lv: &[f64], x: &mut [[f64; 2]]) {
    let n = x.len();
    for j in 0..n {
        let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
        let d = lv[start].recip();
        let xj = [x[j][0] * d, x[j][1] * d];
        x[j] = xj;
        for (&i, &l) in ri[start + 1..end].iter().zip(&lv[start + 1..end]) {
            // SAFETY: faer's symbolic structure has every row index below n.
            let xi = unsafe { x.get_unchecked_mut(i as usize) };
            xi[0] -= l * xj[0];
            xi[1] -= l * xj[1];
        }
    }
    for j in (0..n).rev() {
        let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
        let mut acc = [0.0f64; 2];
        for (&i, &l) in ri[start + 1..end].iter().zip(&lv[start + 1..end]).rev() {
            // SAFETY: as above.
            let xi = unsafe { *x.get_unchecked(i as usize) };
            acc[0] += l * xi[0];
            acc[1] += l * xi[1];
        }
        let d = lv[start].recip();
        x[j] = [(x[j][0] - acc[0]) * d, (x[j][1] - acc[1]) * d];
    }
}

/// Solves L·Lᵀ·x = b for the two right-hand sides `rhs` = [b_x | b_y] of a supernodal factor
/// with the fill-reducing permutation `(fwd, inv)`.
///
/// Why not faer's: with two right-hand sides its per-supernode dense kernels (a triangular
/// solve and a small matrix product, each planned per call) cost more than their arithmetic,
/// and it was 40–45 % of a step at N = 10⁴, Δt = 0.1 (perf). Here each column is the
/// simplicial loop on the two sides side by side: its rows are the rest of the supernode's
/// diagonal block (contiguous) and then the supernode's pattern. The same arithmetic as
/// faer's in a different order, so the bits differ from faer's (in the last places).
/// `PREFETCH`: ask for the factor [`PREFETCH_AHEAD`] values ahead (a large factor).
pub(super) fn solve_two_supernodal<const PREFETCH: bool>(
    sn: &SymbolicSupernodalCholesky<u32>,
    lv: &[f64],
    (fwd, inv): (&[u32], &[u32]),
    pairs: &mut Vec<[f64; 2]>,
    rhs: &mut [f64],
) {
    let n = fwd.len();
    assert!(rhs.len() == 2 * n && inv.len() == n);
    let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
    let (rp, vp, rows) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val(), sn.row_idx());
    let ns = sn.n_supernodes();
    assert!(lv.len() >= vp[ns] as usize);
    // The rows are below n: checked once per analysis ([`check_structure`]).
    pairs.clear();
    pairs.extend(fwd.iter().map(|&f| [rhs[f as usize], rhs[n + f as usize]]));
    let x = &mut pairs[..n];
    for s in 0..ns {
        let (c0, c1) = (begin[s] as usize, end[s] as usize);
        let pattern = &rows[rp[s] as usize..rp[s + 1] as usize];
        let w = c1 - c0;
        let nrows = w + pattern.len();
        let block = &lv[vp[s] as usize..vp[s + 1] as usize];
        for kk in 0..w {
            let col = &block[kk * nrows..(kk + 1) * nrows];
            if PREFETCH {
                prefetch_span(&col[kk..], PREFETCH_AHEAD);
            }
            let d = col[kk].recip();
            let xj = [x[c0 + kk][0] * d, x[c0 + kk][1] * d];
            x[c0 + kk] = xj;
            for (xi, &l) in x[c0 + kk + 1..c1].iter_mut().zip(&col[kk + 1..w]) {
                xi[0] -= l * xj[0];
                xi[1] -= l * xj[1];
            }
            for (&i, &l) in pattern.iter().zip(&col[w..]) {
                // SAFETY: faer's symbolic structure has every row index below n.
                let xi = unsafe { x.get_unchecked_mut(i as usize) };
                xi[0] -= l * xj[0];
                xi[1] -= l * xj[1];
            }
        }
    }
    for s in (0..ns).rev() {
        let (c0, c1) = (begin[s] as usize, end[s] as usize);
        let pattern = &rows[rp[s] as usize..rp[s + 1] as usize];
        let w = c1 - c0;
        let nrows = w + pattern.len();
        let block = &lv[vp[s] as usize..vp[s + 1] as usize];
        for kk in (0..w).rev() {
            let col = &block[kk * nrows..(kk + 1) * nrows];
            if PREFETCH {
                prefetch_span(&col[kk + 1..], -PREFETCH_AHEAD);
            }
            let mut acc = [0.0f64; 2];
            for (&i, &l) in pattern.iter().zip(&col[w..]) {
                // SAFETY: as above.
                let xi = unsafe { *x.get_unchecked(i as usize) };
                acc[0] += l * xi[0];
                acc[1] += l * xi[1];
            }
            for (xi, &l) in x[c0 + kk + 1..c1].iter().zip(&col[kk + 1..w]) {
                acc[0] += l * xi[0];
                acc[1] += l * xi[1];
            }
            let d = col[kk].recip();
            x[c0 + kk] = [(x[c0 + kk][0] - acc[0]) * d, (x[c0 + kk][1] - acc[1]) * d];
        }
    }
    for (i, &v) in inv.iter().enumerate() {
        let xi = x[v as usize];
        rhs[i] = xi[0];
        rhs[n + i] = xi[1];
    }
}

/// How far ahead of its use, in values, the supernodal solve asks for the factor (4 KB).
///
/// Why: at N = 10⁵ the factor (50 MB) streams from memory, and with the hardware prefetcher
/// alone each pass read it at 3.3 GB/s, half of what one core streams here (7.6 GB/s, a plain
/// sum). `solve_kernel` at N = 102 832, five alternating rounds: 20.5–22.6 ms per two-sided
/// solve without, 18.1–18.7 ms at 512 values ahead, 17.9–18.7 ms at 1024. Same arithmetic.
const PREFETCH_AHEAD: isize = 512;

/// Factor values from which the solve prefetches (8 MB). Medians of five alternating rounds of
/// `solve_kernel`, without → with: N = 10 268 (0.49 M values) 1.01 → 1.10 ms, a loss (that
/// factor stays in the caches and the requests only cost issue slots); N = 32 248 (1.8 M)
/// 5.19 → 4.45 ms; N = 57 330 9.90 → 8.72 ms; N = 102 832 (6.2 M) 22.5 → 18.8 ms.
pub(super) const PREFETCH_FROM: usize = 1 << 20;

/// Asks for the cache lines of `span` shifted by `ahead` values (negative: behind), one request
/// per line: a hint only, so addresses past either end of the factor are harmless.
#[inline(always)]
fn prefetch_span(span: &[f64], ahead: isize) {
    #[cfg(target_arch = "x86_64")]
    {
        let p = span.as_ptr().wrapping_offset(ahead);
        for o in (0..span.len()).step_by(8) {
            // SAFETY: a prefetch never faults and reads nothing into the program, whatever
            // the address; `wrapping_offset` keeps the pointer arithmetic defined.
            unsafe {
                use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(o) as *const i8);
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (span, ahead);
}
