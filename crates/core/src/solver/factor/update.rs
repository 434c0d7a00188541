//! Rank-one up/downdates of the factor in place, along the elimination path: a contact made or
//! broken without refactorizing.

use super::*;

/// Most rank-one changes one batched sweep carries ([`Factor::rank_one_updates`]). Its work
/// vectors cost 8·BATCH bytes per unknown (26 MB at N = 10⁵, beside a 50 MB factor).
/// Measured (farm-bench, whole process): 32 against 8 is 0.93 at N = 10⁵, dt = 0.1, and
/// equal at N = 10⁴, dt = 1.
pub const BATCH: usize = 32;

impl Factor {
    pub(super) fn build_update_maps(&mut self, symbolic: &SymbolicCholesky<u32>) {
        let n = symbolic.nrows();
        self.perm_of.clear();
        match symbolic.perm() {
            Some(p) => self.perm_of.extend_from_slice(p.arrays().1),
            None => self.perm_of.extend(0..n as u32),
        }
        self.work.clear();
        self.work.resize(n, 0.0);
        self.work_batch.clear();
        self.work_batch.resize(n * BATCH, 0.0);
        self.col_super.clear();
        self.col_super.resize(n, 0);
        self.path_flops.clear();
        self.parent.clear();
        let sn = match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => sn,
            SymbolicCholeskyRaw::Simplicial(l) => {
                // faer stores each column's diagonal first; the parent is the smallest row below.
                let (cp, ri) = (l.col_ptr(), l.row_idx());
                self.parent.extend((0..n).map(|k| {
                    ri[cp[k] as usize + 1..cp[k + 1] as usize]
                        .iter()
                        .copied()
                        .min()
                        .unwrap_or(u32::MAX)
                }));
                self.path_flops.resize(n, 0.0);
                for k in (0..n).rev() {
                    self.col_super[k] = k as u32;
                    let up = match self.parent[k] {
                        u32::MAX => 0.0,
                        p => self.path_flops[p as usize],
                    };
                    self.path_flops[k] = 4.0 * (cp[k + 1] - cp[k]) as f64 + up;
                }
                return;
            }
        };
        let (begin, end, rp) = (
            sn.supernode_begin(),
            sn.supernode_end(),
            sn.col_ptr_for_row_idx(),
        );
        let ns = sn.n_supernodes();
        self.path_flops.resize(ns, 0.0);
        let mut tallest = 0;
        for k in 0..ns {
            for c in begin[k]..end[k] {
                self.col_super[c as usize] = k as u32;
            }
            tallest = tallest.max((end[k] - begin[k] + rp[k + 1] - rp[k]) as usize);
        }
        self.work_local.clear();
        self.work_local.reserve(tallest * BATCH);
        // Parents come later in the order, so one backward sweep accumulates the path costs.
        for k in (0..ns).rev() {
            let w = (end[k] - begin[k]) as f64;
            let m = (rp[k + 1] - rp[k]) as f64;
            let own = 4.0 * w * (0.5 * w + m);
            let up = if rp[k + 1] > rp[k] {
                let parent = self.col_super[sn.row_idx()[rp[k] as usize] as usize] as usize;
                self.path_flops[parent]
            } else {
                0.0
            };
            self.path_flops[k] = own + up;
        }
    }

    /// Flops of the factorization's supernodes (columns, if simplicial) on the union of the
    /// pairs' elimination paths, and how many of them there are: what a partial
    /// refactorization after these changes would at least redo, against
    /// [`Factor::flop_estimates`]: (flops, nodes on the paths, nodes in all). A diagnostic;
    /// it allocates.
    pub fn path_union_flops(&self, i: &[u32], j: &[u32]) -> (f64, usize, usize) {
        let Some(symbolic) = self.symbolic.as_ref() else {
            return (0.0, 0, 0);
        };
        // Per node of the tree (supernode or column): its own flops and its parent.
        let (own, parent): (Vec<f64>, Vec<u32>) = match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => {
                let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
                let rp = sn.col_ptr_for_row_idx();
                (0..sn.n_supernodes())
                    .map(|k| {
                        let w = (end[k] - begin[k]) as f64;
                        let m = (rp[k + 1] - rp[k]) as f64;
                        let up = match rp[k + 1] > rp[k] {
                            true => self.col_super[sn.row_idx()[rp[k] as usize] as usize],
                            false => u32::MAX,
                        };
                        (supernode_flops(w, m), up)
                    })
                    .unzip()
            }
            SymbolicCholeskyRaw::Simplicial(l) => {
                let cp = l.col_ptr();
                (0..l.ncols())
                    .map(|k| (column_flops((cp[k + 1] - cp[k]) as f64), self.parent[k]))
                    .unzip()
            }
        };
        let mut on = vec![false; own.len()];
        for (&a, &b) in i.iter().zip(j) {
            let p = self.perm_of[a as usize].min(self.perm_of[b as usize]);
            let mut s = self.col_super[p as usize];
            while s != u32::MAX && !on[s as usize] {
                on[s as usize] = true;
                s = parent[s as usize];
            }
        }
        let flops = own
            .iter()
            .zip(&on)
            .filter(|(_, &o)| o)
            .map(|(f, _)| f)
            .sum();
        (flops, on.iter().filter(|&&o| o).count(), on.len())
    }

    /// Upper bound on the flops of [`Factor::rank_one_update`] for the pair (`i`, `j`).
    pub fn update_flops(&self, i: usize, j: usize) -> f64 {
        let p = self.perm_of[i].min(self.perm_of[j]);
        self.path_flops[self.col_super[p as usize] as usize]
    }

    /// Turns the factor of A into one of A + σ·(eᵢ − eⱼ)(eᵢ − eⱼ)ᵀ in place (scalar system;
    /// the pair must be in the pattern). A downdate that would lose positivity leaves the
    /// factor invalid and reports the pivot.
    pub fn rank_one_update(&mut self, i: usize, j: usize, sigma: f64) -> Result<(), FactorError> {
        debug_assert!(self.factored && self.bs == 1);
        match self.symbolic.as_ref().map(|s| s.raw()) {
            Some(SymbolicCholeskyRaw::Supernodal(_)) => {
                // A batch of one is the one-change sweep: one definition of it.
                self.update_batch(&[i as u32], &[j as u32], &[sigma])
            }
            _ => self.rank_one_update_simplicial(i, j, sigma),
        }
    }

    /// The rank-one changes σᵣ·(eᵢ − eⱼ)(eᵢ − eⱼ)ᵀ for r in order, with the same result, bit
    /// for bit, as [`Factor::rank_one_update`] called on each in turn.
    ///
    /// Why: at large N every update's path ends in the same top separators, whose dense
    /// supernodes are larger than the caches, so one change at a time reloads them once per
    /// change. Here up to [`BATCH`] changes sweep the union of their paths together, and each
    /// column is loaded once for all the changes passing through it. Within a column the
    /// changes still rotate in their order, each on the values the previous one left, so every
    /// floating-point operation is the one the one-at-a-time sweep does.
    pub fn rank_one_updates(
        &mut self,
        i: &[u32],
        j: &[u32],
        sigma: &[f64],
    ) -> Result<(), FactorError> {
        debug_assert!(self.factored && self.bs == 1);
        let supernodal = matches!(
            self.symbolic.as_ref().map(|s| s.raw()),
            Some(SymbolicCholeskyRaw::Supernodal(_))
        );
        if !supernodal {
            for r in 0..i.len() {
                self.rank_one_update(i[r] as usize, j[r] as usize, sigma[r])?;
            }
            return Ok(());
        }
        for start in (0..i.len()).step_by(BATCH) {
            let end = (start + BATCH).min(i.len());
            self.update_batch(&i[start..end], &j[start..end], &sigma[start..end])?;
        }
        Ok(())
    }

    /// One batch of [`Factor::rank_one_updates`] (at most [`BATCH`] changes, supernodal).
    fn update_batch(&mut self, i: &[u32], j: &[u32], sigma: &[f64]) -> Result<(), FactorError> {
        let symbolic = self.symbolic.as_ref().expect("factor present");
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            unreachable!("called on a supernodal factor");
        };
        let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
        let (rp, vp, rows) = (sn.col_ptr_for_row_idx(), sn.col_ptr_for_val(), sn.row_idx());
        let nb = i.len();
        let n = self.perm_of.len();
        debug_assert!(nb <= BATCH);
        let wb = &mut self.work_batch;
        // Next supernode on each change's path (usize::MAX: done).
        let mut next = [usize::MAX; BATCH];
        let mut down = [false; BATCH];
        for r in 0..nb {
            let (pi, pj) = (self.perm_of[i[r] as usize], self.perm_of[j[r] as usize]);
            let root = sigma[r].abs().sqrt();
            wb[r * n + pi as usize] = root;
            wb[r * n + pj as usize] = -root;
            down[r] = sigma[r] < 0.0;
            next[r] = self.col_super[pi.min(pj) as usize] as usize;
        }
        // Each active change's rotation at the current column: (slot, 1/c, ±s/c, c, s).
        let mut rot = [(0usize, 0.0f64, 0.0f64, 0.0f64, 0.0f64); BATCH];
        let mut failed = None;
        'path: loop {
            // Supernodes in increasing order: a child always precedes its parent, so each
            // change meets its path's columns in the order the one-at-a-time sweep does.
            let s = next[..nb].iter().copied().min().unwrap_or(usize::MAX);
            if s == usize::MAX {
                break;
            }
            let mut active = [0usize; BATCH];
            let mut na = 0;
            for r in 0..nb {
                if next[r] == s {
                    active[na] = r;
                    na += 1;
                }
            }
            let active = &active[..na];
            let (c0, c1) = (begin[s] as usize, end[s] as usize);
            let pattern = &rows[rp[s] as usize..rp[s + 1] as usize];
            let width = c1 - c0;
            let nrows = width + pattern.len();
            let block = &mut self.l_values[vp[s] as usize..vp[s + 1] as usize];
            // Each active change's work values on the supernode's rows, one change after the
            // other, so each rotation below runs over contiguous memory.
            let wl = &mut self.work_local;
            wl.clear();
            for &r in active {
                let wr = &wb[r * n..(r + 1) * n];
                wl.extend_from_slice(&wr[c0..c1]);
                wl.extend(pattern.iter().map(|&g| wr[g as usize]));
            }
            for kk in 0..width {
                let col = &mut block[kk * nrows..(kk + 1) * nrows];
                let mut nr = 0;
                for (a, &r) in active.iter().enumerate() {
                    let wk = wl[a * nrows + kk];
                    if wk == 0.0 {
                        continue;
                    }
                    let Some((root, inv_c, ss, c, sn_)) = pivot(col[kk], wk, down[r]) else {
                        failed = Some(c0 + kk);
                        break 'path;
                    };
                    col[kk] = root;
                    wl[a * nrows + kk] = 0.0;
                    rot[nr] = (a, inv_c, ss, c, sn_);
                    nr += 1;
                }
                // Rotation after rotation down the column: it stays in cache while the changes
                // pass, and each element sees them in order, as one change at a time would.
                for &(a, inv_c, ss, c, s) in &rot[..nr] {
                    let wa = &mut wl[a * nrows + kk + 1..(a + 1) * nrows];
                    rotate(&mut col[kk + 1..], wa, inv_c, ss, c, s);
                }
            }
            for (a, &r) in active.iter().enumerate() {
                let wa = &wl[a * nrows..(a + 1) * nrows];
                let wr = &mut wb[r * n..(r + 1) * n];
                wr[c0..c1].copy_from_slice(&wa[..width]);
                for (&g, &v) in pattern.iter().zip(&wa[width..]) {
                    wr[g as usize] = v;
                }
            }
            let up = pattern
                .first()
                .map_or(usize::MAX, |&row| self.col_super[row as usize] as usize);
            for &r in active {
                next[r] = up;
            }
        }
        if let Some(index) = failed {
            wb.fill(0.0);
            self.factored = false;
            return Err(FactorError::NonPositivePivot { index });
        }
        Ok(())
    }

    /// [`Factor::rank_one_update`] on a simplicial factor: the same rotations, one column at a
    /// time along the elimination-tree path.
    pub(super) fn rank_one_update_simplicial(
        &mut self,
        i: usize,
        j: usize,
        sigma: f64,
    ) -> Result<(), FactorError> {
        let symbolic = self.symbolic.as_ref().expect("factor present");
        let SymbolicCholeskyRaw::Simplicial(l) = symbolic.raw() else {
            unreachable!("called on a simplicial factor");
        };
        let (cp, ri) = (l.col_ptr(), l.row_idx());
        let (pi, pj) = (self.perm_of[i] as usize, self.perm_of[j] as usize);
        let root = sigma.abs().sqrt();
        let w = &mut self.work;
        w[pi] = root;
        w[pj] = -root;
        let (lv, parent, k, down) = (&mut self.l_values, &self.parent, pi.min(pj), sigma < 0.0);
        #[cfg(target_arch = "x86_64")]
        let failed = if crate::simd::avx() {
            // SAFETY: the CPU has AVX, checked just above.
            unsafe { simplicial_path_avx(cp, ri, parent, lv, w, k, down) }
        } else {
            simplicial_path::<false>(cp, ri, parent, lv, w, k, down)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let failed = simplicial_path::<false>(cp, ri, parent, lv, w, k, down);
        if let Some(k) = failed {
            w.fill(0.0);
            self.factored = false;
            return Err(FactorError::NonPositivePivot { index: k });
        }
        Ok(())
    }
}

/// The rotations of one rank-one change along its elimination-tree path from column `k` of a
/// simplicial factor (`cp`, `ri`, values `lv`, tree `parent`) with work vector `w`; returns
/// the column whose pivot a downdate would make non-positive, if any. `WIDE` (AVX) rotates
/// four entries at a time, with the same bits.
#[inline(always)]
fn simplicial_path<const WIDE: bool>(
    cp: &[u32],
    ri: &[u32],
    parent: &[u32],
    lv: &mut [f64],
    w: &mut [f64],
    mut k: usize,
    down: bool,
) -> Option<usize> {
    loop {
        let (start, end) = (cp[k] as usize, cp[k + 1] as usize);
        let wk = w[k];
        w[k] = 0.0;
        if wk != 0.0 {
            let Some((r, inv_c, ss, c, s)) = pivot(lv[start], wk, down) else {
                return Some(k);
            };
            lv[start] = r;
            let (col, rows) = (&mut lv[start + 1..end], &ri[start + 1..end]);
            #[cfg(target_arch = "x86_64")]
            if WIDE {
                // SAFETY: the WIDE path runs only with AVX enabled (`simplicial_path_avx`);
                // faer's symbolic structure has every row index below n = w.len().
                unsafe { rotate_scattered_avx(col, rows, w, inv_c, ss, c, s) };
            } else {
                rotate_scattered(col, rows, w, inv_c, ss, c, s);
            }
            #[cfg(not(target_arch = "x86_64"))]
            rotate_scattered(col, rows, w, inv_c, ss, c, s);
        }
        match parent[k] {
            u32::MAX => return None,
            p => k = p as usize,
        }
    }
}

/// [`simplicial_path`] with AVX.
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn simplicial_path_avx(
    cp: &[u32],
    ri: &[u32],
    parent: &[u32],
    lv: &mut [f64],
    w: &mut [f64],
    k: usize,
    down: bool,
) -> Option<usize> {
    simplicial_path::<true>(cp, ri, parent, lv, w, k, down)
}

/// One column of a simplicial update below its pivot, the work vector indexed by the column's
/// rows: l ← l/c ± (s/c)·w[row], then w[row] ← c·w[row] − s·l.
#[inline(always)]
fn rotate_scattered(
    col: &mut [f64],
    rows: &[u32],
    w: &mut [f64],
    inv_c: f64,
    ss: f64,
    c: f64,
    s: f64,
) {
    for (l, &row) in col.iter_mut().zip(rows) {
        let wr = &mut w[row as usize];
        let v = *l * inv_c + ss * *wr;
        *l = v;
        *wr = c * *wr - s * v;
    }
}

/// [`rotate_scattered`] four entries at a time: the arithmetic in four lanes (multiply and add
/// kept separate, no FMA, so every lane rounds as the scalar loop does), the work values
/// loaded and stored one by one. The rows of one column are distinct, so the four stores of a
/// chunk never alias, and the result is the scalar loop's bit for bit.
///
/// Why: the scalar loop issues six floating-point operations per entry on two ports (3 cycles
/// an entry), and the updates are the largest stage of a Δt = 1 step at N ≈ 1000.
///
/// # Safety
/// The CPU must have AVX, and every entry of `rows` must be below `w.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn rotate_scattered_avx(
    col: &mut [f64],
    rows: &[u32],
    w: &mut [f64],
    inv_c: f64,
    ss: f64,
    c: f64,
    s: f64,
) {
    use std::arch::x86_64::*;
    let m = col.len().min(rows.len());
    debug_assert!(rows.iter().all(|&r| (r as usize) < w.len()));
    let (vinv_c, vss, vc, vs) = (
        _mm256_set1_pd(inv_c),
        _mm256_set1_pd(ss),
        _mm256_set1_pd(c),
        _mm256_set1_pd(s),
    );
    let wp = w.as_mut_ptr();
    let lp = col.as_mut_ptr();
    let mut e = 0;
    while e + 4 <= m {
        // SAFETY: e + 4 <= m bounds `col` and `rows`; the caller bounds the rows by w.len().
        unsafe {
            let (r0, r1, r2, r3) = (
                *rows.get_unchecked(e) as usize,
                *rows.get_unchecked(e + 1) as usize,
                *rows.get_unchecked(e + 2) as usize,
                *rows.get_unchecked(e + 3) as usize,
            );
            let lo = _mm_loadh_pd(_mm_load_sd(wp.add(r0)), wp.add(r1));
            let hi = _mm_loadh_pd(_mm_load_sd(wp.add(r2)), wp.add(r3));
            let wv = _mm256_insertf128_pd(_mm256_castpd128_pd256(lo), hi, 1);
            let l = _mm256_loadu_pd(lp.add(e));
            let v = _mm256_add_pd(_mm256_mul_pd(l, vinv_c), _mm256_mul_pd(vss, wv));
            _mm256_storeu_pd(lp.add(e), v);
            let wn = _mm256_sub_pd(_mm256_mul_pd(vc, wv), _mm256_mul_pd(vs, v));
            let (lo, hi) = (_mm256_castpd256_pd128(wn), _mm256_extractf128_pd(wn, 1));
            _mm_storel_pd(wp.add(r0), lo);
            _mm_storeh_pd(wp.add(r1), lo);
            _mm_storel_pd(wp.add(r2), hi);
            _mm_storeh_pd(wp.add(r3), hi);
        }
        e += 4;
    }
    rotate_scattered(&mut col[e..m], &rows[e..m], w, inv_c, ss, c, s);
}

/// The new pivot of a column with diagonal `lkk` met by work value `wk` (√(lkk² ± wk²)) and
/// its rotation (r, 1/c, ±s/c, c, s), or None where a downdate loses positivity (NaN too).
#[inline(always)]
fn pivot(lkk: f64, wk: f64, down: bool) -> Option<(f64, f64, f64, f64, f64)> {
    let r2 = if down {
        lkk * lkk - wk * wk
    } else {
        lkk * lkk + wk * wk
    };
    if r2.is_nan() || r2 <= 0.0 {
        return None;
    }
    let r = r2.sqrt();
    let (c, s) = (r / lkk, wk / lkk);
    let inv_c = lkk / r;
    let ss = if down { -s * inv_c } else { s * inv_c };
    Some((r, inv_c, ss, c, s))
}

/// One column of a rank-one update below its pivot: l ← l/c ± (s/c)·w, then w ← c·w − s·l.
///
/// The whole crate builds for baseline x86-64 (SSE2, two lanes); the factor's dense supernodes
/// make this loop most of a large-N step, so it runs four lanes wide where the CPU has AVX.
/// Every lane does the same multiply and add as the scalar loop (no fused multiply-add), so
/// the result is the same bit for bit on either path.
pub(super) fn rotate(col: &mut [f64], w: &mut [f64], inv_c: f64, ss: f64, c: f64, s: f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx() {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { rotate_avx(col, w, inv_c, ss, c, s) };
        return;
    }
    rotate_body(col, w, inv_c, ss, c, s);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn rotate_avx(col: &mut [f64], w: &mut [f64], inv_c: f64, ss: f64, c: f64, s: f64) {
    rotate_body(col, w, inv_c, ss, c, s);
}

#[inline(always)]
fn rotate_body(col: &mut [f64], w: &mut [f64], inv_c: f64, ss: f64, c: f64, s: f64) {
    for (l, wi) in col.iter_mut().zip(w.iter_mut()) {
        let v = *l * inv_c + ss * *wi;
        *l = v;
        *wi = c * *wi - s * v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wide_scattered_rotation_is_the_scalar_one_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX here: the wide kernel is never called");
            return;
        }
        // Distinct rows in a scrambled order (as a column's rows index the work vector), work
        // values of every scale and both signs, and lengths that leave every remainder.
        let n = 101usize;
        let w0: Vec<f64> = (0..n)
            .map(|k| (7.1 - k as f64) * 10f64.powi((k % 5) as i32 - 2))
            .collect();
        for m in [0usize, 1, 3, 4, 5, 38, 41] {
            let rows: Vec<u32> = (0..m as u32).map(|e| (e * 37 + 5) % n as u32).collect();
            let col0: Vec<f64> = (0..m)
                .map(|k| (k as f64 - 11.3) * 10f64.powi((k % 9) as i32 - 4))
                .collect();
            let (inv_c, ss, c, s) = (0.93, -0.37, 1.0 / 0.93, 0.41);
            let (mut col_a, mut w_a) = (col0.clone(), w0.clone());
            // SAFETY: AVX checked above; every row is below n.
            unsafe { rotate_scattered_avx(&mut col_a, &rows, &mut w_a, inv_c, ss, c, s) };
            let (mut col_b, mut w_b) = (col0, w0.clone());
            rotate_scattered(&mut col_b, &rows, &mut w_b, inv_c, ss, c, s);
            assert!(m == 0 || w_a != w0, "the kernel changed nothing");
            for k in 0..m {
                assert_eq!(col_a[k].to_bits(), col_b[k].to_bits(), "m = {m}: l[{k}]");
            }
            for k in 0..n {
                assert_eq!(w_a[k].to_bits(), w_b[k].to_bits(), "m = {m}: w[{k}]");
            }
        }
    }

    #[test]
    fn the_wide_rotation_is_the_scalar_one_bit_for_bit() {
        // Values of every scale and both signs, and a length that leaves a remainder.
        let n = 37usize;
        let col0: Vec<f64> = (0..n)
            .map(|k| (k as f64 - 11.3) * 10f64.powi((k % 9) as i32 - 4))
            .collect();
        let w0: Vec<f64> = (0..n)
            .map(|k| (7.1 - k as f64) * 10f64.powi((k % 5) as i32 - 2))
            .collect();
        let (inv_c, ss, c, s) = (0.93, -0.37, 1.0 / 0.93, 0.41);
        let (mut col_a, mut w_a) = (col0.clone(), w0.clone());
        rotate(&mut col_a, &mut w_a, inv_c, ss, c, s);
        let (mut col_b, mut w_b) = (col0, w0);
        rotate_body(&mut col_b, &mut w_b, inv_c, ss, c, s);
        for k in 0..n {
            assert_eq!(col_a[k].to_bits(), col_b[k].to_bits(), "l[{k}]");
            assert_eq!(w_a[k].to_bits(), w_b[k].to_bits(), "w[{k}]");
        }
    }
}
