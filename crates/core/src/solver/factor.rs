//! A sparse Cholesky factor (faer, supernodal) of the velocity matrix on the Verlet-pair
//! pattern, and its rank-one up/downdates.
//!
//! The pattern holds every Verlet pair, touching or not (explicit zeros), so the symbolic
//! analysis (nested-dissection ordering, elimination tree: the expensive part) is done at most
//! once per Verlet rebuild and every numeric factorization in between reuses it; and a contact
//! appearing or vanishing is a rank-one change inside the factor's structure, applied in place
//! along its elimination path instead of refactorizing. All scratch is sized once;
//! factorizing, updating and solving allocate nothing.
//!
//! Unknowns are laid out in blocks, x-components then y-components (`a·N + i`): the scalar
//! system (bs = 1) solves both blocks as two right-hand sides of one N×N factor; the coupled
//! system (bs = 2) is one 2N×2N factor.
//!
//! This file owns the pattern, analysis, factorization and solve; `update` the rank-one
//! up/downdates.

mod update;

use super::ordering::nested_dissection;
use crate::contacts::Contacts;
use crate::neighbours::VerletList;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side, Spec};

/// Why a numeric factorization failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FactorError {
    /// faer met a non-positive pivot (the matrix is not numerically SPD).
    #[error("non-positive pivot at unknown {index}")]
    NonPositivePivot {
        /// Index of the pivot in faer's permuted order.
        index: usize,
    },
}

/// Unknowns from which the factor is supernodal rather than simplicial (measured: at N ≈ 1000
/// the simplicial thesis-size job ran in 30–35 s against 38–44 s supernodal; at N ≈ 10⁴ the
/// supernodal step was 2.4–2.9 ms against 3.6 ms simplicial).
pub const SUPERNODAL_FROM: usize = 5000;

/// Pattern, symbolic analysis and numeric factor for one block size.
pub struct Factor {
    bs: usize,
    n_nodes: usize,
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    /// Slots of each Verlet pair's block entries (a,b) = (0,0),(0,1),(1,0),(1,1).
    pair_slot: Vec<[u32; 4]>,
    /// Slots of each node's diagonal block entries (0,0),(0,1),(1,1).
    node_slot: Vec<[u32; 3]>,
    values: Vec<f64>,
    symbolic: Option<SymbolicCholesky<u32>>,
    /// Nested-dissection order of the bubbles and the dof permutation built from it.
    order: Vec<u32>,
    perm_fwd: Vec<u32>,
    perm_inv: Vec<u32>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    /// Verlet-list version the pattern was built from.
    pattern_version: u64,
    /// Whether `l_values` holds a factor of the current pattern.
    factored: bool,
    /// Supernode of each (permuted) column, and the flops of a rank-one update from a
    /// supernode's first column to the root (the longest update starting there). A simplicial
    /// factor has one column per "supernode".
    col_super: Vec<u32>,
    path_flops: Vec<f64>,
    /// Elimination-tree parent of each column of a simplicial factor (`u32::MAX` at a root).
    parent: Vec<u32>,
    /// Permuted position of each unknown.
    perm_of: Vec<u32>,
    /// Dense work vector of the rank-one updates, all zero between calls.
    work: Vec<f64>,
    /// The work vector gathered on one supernode's rows.
    work_local: Vec<f64>,
    /// The [`update::BATCH`] work vectors of a batched update, one after the other, all zero
    /// between calls.
    work_batch: Vec<f64>,
    /// The two right-hand sides of a scalar solve, interleaved.
    pairs: Vec<[f64; 2]>,
    /// Flop estimate of one numeric factorization (from the symbolic structure).
    factor_flops: f64,
    /// Flop estimate of one forward + backward solve of one right-hand side.
    solve_flops: f64,
    /// Symbolic analyses done.
    pub analyses: u64,
    /// Numeric factorizations done.
    pub factorizations: u64,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Factor")
            .field("bs", &self.bs)
            .field("n_nodes", &self.n_nodes)
            .field("nnz", &self.row_idx.len())
            .field("factored", &self.factored)
            .finish()
    }
}

impl Factor {
    /// An empty factor for block size `bs` (1: scalar Laplacian; 2: coupled x/y system).
    pub fn new(bs: usize) -> Self {
        assert!(bs == 1 || bs == 2);
        Factor {
            bs,
            n_nodes: 0,
            col_ptr: Vec::new(),
            row_idx: Vec::new(),
            pair_slot: Vec::new(),
            node_slot: Vec::new(),
            values: Vec::new(),
            symbolic: None,
            order: Vec::new(),
            perm_fwd: Vec::new(),
            perm_inv: Vec::new(),
            l_values: Vec::new(),
            mem: MemBuffer::new(StackReq::EMPTY),
            pattern_version: u64::MAX,
            factored: false,
            col_super: Vec::new(),
            path_flops: Vec::new(),
            parent: Vec::new(),
            perm_of: Vec::new(),
            work: Vec::new(),
            work_local: Vec::new(),
            work_batch: Vec::new(),
            pairs: Vec::new(),
            factor_flops: 0.0,
            solve_flops: 0.0,
            analyses: 0,
            factorizations: 0,
        }
    }

    /// Flop estimates (numeric factorization, solve of one right-hand side) of the current
    /// pattern: deterministic costs for deciding when a stale factor stops paying.
    pub fn flop_estimates(&self) -> (f64, f64) {
        (self.factor_flops, self.solve_flops)
    }

    /// Whether the factor's structure holds the pair (`i`, `j`): only then does a rank-one
    /// update on it stay inside that structure (no fill), so a factor may outlive the Verlet
    /// list it was built on as long as every changed contact passes this test.
    pub fn holds(&self, i: usize, j: usize) -> bool {
        let (p, q) = (self.perm_of[i], self.perm_of[j]);
        let (p, q) = (p.min(q), p.max(q));
        let sn = match self.symbolic.as_ref().map(|s| s.raw()) {
            Some(SymbolicCholeskyRaw::Supernodal(sn)) => sn,
            Some(SymbolicCholeskyRaw::Simplicial(l)) => {
                let cp = l.col_ptr();
                return l.row_idx()[cp[p as usize] as usize..cp[p as usize + 1] as usize]
                    .contains(&q);
            }
            None => return false,
        };
        let s = self.col_super[p as usize] as usize;
        if q < sn.supernode_end()[s] {
            return true;
        }
        let rp = sn.col_ptr_for_row_idx();
        sn.row_idx()[rp[s] as usize..rp[s + 1] as usize]
            .binary_search(&q)
            .is_ok()
    }

    /// Stored entries of the numeric factor L (diagonal included).
    pub fn factor_nnz(&self) -> usize {
        self.l_values.len()
    }

    /// Block size: 1 for the scalar Laplacian, 2 for the coupled system.
    pub fn block_size(&self) -> usize {
        self.bs
    }

    /// Whether a usable factor exists.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Drops the factor (the next solve must refactorize).
    pub fn invalidate(&mut self) {
        self.factored = false;
    }

    /// Rebuilds pattern and symbolic analysis if the Verlet list changed since the last one.
    fn ensure_pattern(&mut self, n_nodes: usize, verlet: &VerletList) {
        if self.symbolic.is_some()
            && self.pattern_version == verlet.version
            && self.n_nodes == n_nodes
        {
            return;
        }
        let n = n_nodes;
        let bs = self.bs;
        let dof = |a: usize, i: usize| (a * n + i) as u32;
        // (col, row, which-slot) triples in the upper triangle; sorted into CSC below.
        let mut entries: Vec<(u32, u32, u32)> = Vec::new();
        // which-slot encodes pair p entry e as 8p + e, node i entry e as 8i + 4 + e (+ tag bit).
        let tag_node = 1u32 << 31;
        for p in 0..verlet.len() {
            let i = verlet.pi[p] as usize;
            let j = verlet.pj[p] as usize;
            for a in 0..bs {
                for b in 0..bs {
                    let (r, c) = (dof(a, i), dof(b, j));
                    let (r, c) = if r <= c { (r, c) } else { (c, r) };
                    entries.push((c, r, (p * 4 + a * 2 + b) as u32));
                }
            }
        }
        for i in 0..n {
            entries.push((dof(0, i), dof(0, i), tag_node | (i * 3) as u32));
            if bs == 2 {
                entries.push((dof(1, i), dof(0, i), tag_node | (i * 3 + 1) as u32));
                entries.push((dof(1, i), dof(1, i), tag_node | (i * 3 + 2) as u32));
            }
        }
        entries.sort_unstable_by_key(|&(c, r, _)| (c, r));
        let ndof = bs * n;
        self.col_ptr.clear();
        self.col_ptr.resize(ndof + 1, 0);
        self.row_idx.clear();
        self.pair_slot.clear();
        self.pair_slot.resize(verlet.len(), [u32::MAX; 4]);
        self.node_slot.clear();
        self.node_slot.resize(n, [u32::MAX; 3]);
        for (slot, &(c, r, w)) in entries.iter().enumerate() {
            self.col_ptr[c as usize + 1] += 1;
            self.row_idx.push(r);
            if w & tag_node != 0 {
                let w = (w & !tag_node) as usize;
                self.node_slot[w / 3][w % 3] = slot as u32;
            } else {
                let w = w as usize;
                self.pair_slot[w / 4][w % 4] = slot as u32;
            }
        }
        for c in 0..ndof {
            self.col_ptr[c + 1] += self.col_ptr[c];
        }
        self.values.clear();
        self.values.resize(self.row_idx.len(), 0.0);
        let sym =
            SymbolicSparseColMatRef::new_checked(ndof, ndof, &self.col_ptr, None, &self.row_idx);
        // Nested dissection needs the positions the list was built from; AMD otherwise.
        let use_nd = verlet.built_positions().0.len() == n;
        let ordering = if use_nd {
            let (bx, by) = verlet.built_positions();
            nested_dissection(bx, by, &verlet.pi, &verlet.pj, &mut self.order);
            self.perm_fwd.clear();
            for &v in &self.order {
                for a in 0..bs {
                    self.perm_fwd.push(dof(a, v as usize));
                }
            }
            self.perm_inv.clear();
            self.perm_inv.resize(ndof, 0);
            for (k, &d) in self.perm_fwd.iter().enumerate() {
                self.perm_inv[d as usize] = k as u32;
            }
            SymmetricOrdering::Custom(PermRef::new_checked(&self.perm_fwd, &self.perm_inv, ndof))
        } else {
            SymmetricOrdering::Amd
        };
        // Supernodal from SUPERNODAL_FROM unknowns: its dense blocks win at large N, while at the
        // thesis size (N ≈ 1000) the simplicial factor's solves and updates are faster. The
        // coupled 2N system is refactorized every step, where supernodal wins at every size
        // (N = 1028, Δt = 1: 2.2 ms per step against 3.5 ms simplicial).
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: if ndof >= SUPERNODAL_FROM || bs == 2 {
                SupernodalThreshold::FORCE_SUPERNODAL
            } else {
                SupernodalThreshold::FORCE_SIMPLICIAL
            },
            ..CholeskySymbolicParams::default()
        };
        let symbolic = factorize_symbolic_cholesky(sym, Side::Upper, ordering, params)
            .expect("symbolic analysis of a valid pattern");
        check_structure(&symbolic);
        self.l_values.clear();
        self.l_values.resize(symbolic.len_val(), 0.0);
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Spec::default())
            .or(symbolic.solve_in_place_scratch::<f64>(super::SOLVE_RHS_MAX, Par::Seq));
        self.mem = MemBuffer::new(req);
        (self.factor_flops, self.solve_flops) = flop_estimates(&symbolic);
        self.build_update_maps(&symbolic);
        self.symbolic = Some(symbolic);
        self.pattern_version = verlet.version;
        self.n_nodes = n;
        self.factored = false;
        self.analyses += 1;
    }

    /// Fills the matrix diag·I + Σ_c (drag_c·I + stiff_c·n nᵀ) ⊗ (eᵢ − eⱼ)(eᵢ − eⱼ)ᵀ and factorizes.
    ///
    /// For bs = 1 the stiffness is ignored (scalar Laplacian). `diag[i]` is the per-bubble drag.
    pub fn factorize(
        &mut self,
        verlet: &VerletList,
        diag: &[f64],
        contacts: &Contacts,
        stiff: &[f64],
    ) -> Result<(), FactorError> {
        let n = diag.len();
        self.ensure_pattern(n, verlet);
        self.values.fill(0.0);
        for (i, &d) in diag.iter().enumerate() {
            let s = self.node_slot[i];
            self.values[s[0] as usize] += d;
            if self.bs == 2 {
                self.values[s[2] as usize] += d;
            }
        }
        for c in 0..contacts.len() {
            let (i, j) = (contacts.i[c] as usize, contacts.j[c] as usize);
            let p = contacts.pair[c] as usize;
            let bc = contacts.b[c];
            let (si, sj, sp) = (self.node_slot[i], self.node_slot[j], self.pair_slot[p]);
            if self.bs == 1 {
                self.values[si[0] as usize] += bc;
                self.values[sj[0] as usize] += bc;
                self.values[sp[0] as usize] -= bc;
            } else {
                let (nx, ny, ks) = (contacts.nx[c], contacts.ny[c], stiff[c]);
                let bxx = bc + ks * nx * nx;
                let bxy = ks * nx * ny;
                let byy = bc + ks * ny * ny;
                for s in [si, sj] {
                    self.values[s[0] as usize] += bxx;
                    self.values[s[1] as usize] += bxy;
                    self.values[s[2] as usize] += byy;
                }
                self.values[sp[0] as usize] -= bxx;
                self.values[sp[1] as usize] -= bxy;
                self.values[sp[2] as usize] -= bxy;
                self.values[sp[3] as usize] -= byy;
            }
        }
        let ndof = self.bs * n;
        let symbolic = self.symbolic.as_ref().expect("pattern built");
        let sym =
            SymbolicSparseColMatRef::new_checked(ndof, ndof, &self.col_ptr, None, &self.row_idx);
        let a = SparseColMatRef::new(sym, &self.values);
        self.factorizations += 1;
        let stack = MemStack::new(&mut self.mem);
        match symbolic.factorize_numeric_llt(
            &mut self.l_values,
            a,
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            stack,
            Spec::default(),
        ) {
            Ok(_) => {
                self.factored = true;
                Ok(())
            }
            Err(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                self.factored = false;
                Err(FactorError::NonPositivePivot { index })
            }
        }
    }

    /// Solves in place: `rhs` holds `ncols` right-hand sides of length N·bs, column-major;
    /// scratch is sized for up to `SOLVE_RHS_MAX` columns.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) {
        debug_assert!(self.factored && ncols <= super::SOLVE_RHS_MAX);
        let symbolic = self.symbolic.as_ref().expect("factor present");
        if ncols == 2 {
            match (symbolic.raw(), symbolic.perm()) {
                (SymbolicCholeskyRaw::Simplicial(l), Some(perm)) => {
                    let (cp, ri) = (l.col_ptr(), l.row_idx());
                    let lv = &self.l_values;
                    solve_two_simplicial(cp, ri, lv, perm.arrays(), &mut self.pairs, rhs);
                    return;
                }
                (SymbolicCholeskyRaw::Supernodal(sn), Some(perm)) => {
                    let lv = &self.l_values;
                    let solve = match lv.len() >= PREFETCH_FROM {
                        true => solve_two_supernodal::<true>,
                        false => solve_two_supernodal::<false>,
                    };
                    solve(sn, lv, perm.arrays(), &mut self.pairs, rhs);
                    return;
                }
                _ => {}
            }
        }
        let nrows = symbolic.nrows();
        let llt = LltRef::<u32, f64>::new(symbolic, &self.l_values);
        let mat = MatMut::from_column_major_slice_mut(rhs, nrows, ncols);
        llt.solve_in_place_with_conj(Conj::No, mat, Par::Seq, MemStack::new(&mut self.mem));
    }
}

/// Checks, once per symbolic analysis and in release builds too, what the solve kernels'
/// unchecked indexing relies on: column pointers non-decreasing and within the row indices,
/// and every row index below N. faer builds a valid structure; the check turns a violation
/// into a panic (which fails the job) instead of memory corruption. O(nnz), against the
/// analysis' own O(nnz) and more.
fn check_structure(symbolic: &SymbolicCholesky<u32>) {
    let n = symbolic.nrows();
    let below_n = |rows: &[u32]| rows.iter().all(|&i| (i as usize) < n);
    let pointers = |ptr: &[u32], len: usize| {
        ptr.windows(2).all(|w| w[0] <= w[1]) && ptr.last().is_none_or(|&e| e as usize <= len)
    };
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(l) => {
            let (cp, ri) = (l.col_ptr(), l.row_idx());
            assert!(
                cp.len() == n + 1 && pointers(cp, ri.len()) && below_n(ri),
                "faer's simplicial structure is not what the solve kernels index"
            );
        }
        SymbolicCholeskyRaw::Supernodal(sn) => {
            let (rp, rows) = (sn.col_ptr_for_row_idx(), sn.row_idx());
            assert!(
                pointers(rp, rows.len())
                    && pointers(sn.col_ptr_for_val(), usize::MAX)
                    && below_n(rows),
                "faer's supernodal structure is not what the solve kernels index"
            );
        }
    }
}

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
fn solve_two_simplicial(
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
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: the CPU has AVX2, checked just above; the structure's rows are below n.
        unsafe { simplicial_passes_avx2(cp, ri, lv, x) };
    } else {
        simplicial_passes(cp, ri, lv, x);
    }
    #[cfg(not(target_arch = "x86_64"))]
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

/// [`simplicial_passes`] two entries (four values) per instruction: the products of two
/// entries in one register, then the subtractions (forward) or the additions to the running
/// sum (backward) one entry at a time in the scalar order. A column's rows are distinct, so
/// the two entries' stores never alias, and the bits are the scalar passes'.
///
/// Measured (`examples/solve_kernel`, N = 1046): 0.94–0.96× the scalar passes' time, and a
/// 20 000-step job at γ̇ = 1e-6 0.98× (farm-bench median). Passes that take the entries as one
/// flat stream without the per-column loop were 1.5× slower. So neither instructions nor
/// mispredicted loop exits bound the passes; most likely the dependences through x from
/// column to column do, which no order of the same operations removes (not proven: this
/// machine has no hardware counters).
///
/// # Safety
/// The CPU must have AVX2, and every row index of `ri` must be below `x.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn simplicial_passes_avx2(cp: &[u32], ri: &[u32], lv: &[f64], x: &mut [[f64; 2]]) {
    use std::arch::x86_64::*;
    let n = x.len();
    assert!(cp.len() == n + 1 && ri.len() >= cp[n] as usize && lv.len() >= cp[n] as usize);
    let xp = x.as_mut_ptr() as *mut f64;
    // Two interleaved sides of rows i1, i2 in one register, and entries (l1, l2) as
    // [l1, l1, l2, l2].
    let pair_of = |i1: usize, i2: usize| unsafe {
        _mm256_insertf128_pd(
            _mm256_castpd128_pd256(_mm_loadu_pd(xp.add(2 * i1))),
            _mm_loadu_pd(xp.add(2 * i2)),
            1,
        )
    };
    let spread = |e: usize| unsafe {
        _mm256_permute4x64_pd(
            _mm256_castpd128_pd256(_mm_loadu_pd(lv.as_ptr().add(e))),
            0x50,
        )
    };
    for j in 0..n {
        let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
        let d = lv[start].recip();
        let xj = [x[j][0] * d, x[j][1] * d];
        x[j] = xj;
        let xjv = _mm256_set_pd(xj[1], xj[0], xj[1], xj[0]);
        let mut e = start + 1;
        // SAFETY: e + 1 < end ≤ cp[n] bounds `ri` and `lv`; the rows are below n (caller).
        unsafe {
            while e + 2 <= end {
                let (i1, i2) = (
                    *ri.get_unchecked(e) as usize,
                    *ri.get_unchecked(e + 1) as usize,
                );
                let r = _mm256_sub_pd(pair_of(i1, i2), _mm256_mul_pd(spread(e), xjv));
                _mm_storeu_pd(xp.add(2 * i1), _mm256_castpd256_pd128(r));
                _mm_storeu_pd(xp.add(2 * i2), _mm256_extractf128_pd(r, 1));
                e += 2;
            }
            if e < end {
                let xi = x.get_unchecked_mut(*ri.get_unchecked(e) as usize);
                let l = *lv.get_unchecked(e);
                xi[0] -= l * xj[0];
                xi[1] -= l * xj[1];
            }
        }
    }
    for j in (0..n).rev() {
        let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
        let mut acc = _mm_setzero_pd();
        let mut e = end;
        // SAFETY: as above; every e read lies in start + 1..end.
        unsafe {
            // From the column's last entry up, as the scalar pass: an odd one out first.
            if (end - start - 1) % 2 == 1 {
                e -= 1;
                let l = _mm_set1_pd(*lv.get_unchecked(e));
                let xi = _mm_loadu_pd(xp.add(2 * *ri.get_unchecked(e) as usize));
                acc = _mm_add_pd(acc, _mm_mul_pd(l, xi));
            }
            while e >= start + 3 {
                let (i1, i2) = (
                    *ri.get_unchecked(e - 2) as usize,
                    *ri.get_unchecked(e - 1) as usize,
                );
                let p = _mm256_mul_pd(spread(e - 2), pair_of(i1, i2));
                acc = _mm_add_pd(acc, _mm256_extractf128_pd(p, 1));
                acc = _mm_add_pd(acc, _mm256_castpd256_pd128(p));
                e -= 2;
            }
        }
        let mut a = [0.0f64; 2];
        // SAFETY: `a` holds two f64.
        unsafe { _mm_storeu_pd(a.as_mut_ptr(), acc) };
        let d = lv[start].recip();
        x[j] = [(x[j][0] - a[0]) * d, (x[j][1] - a[1]) * d];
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
fn solve_two_supernodal<const PREFETCH: bool>(
    sn: &faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky<u32>,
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
const PREFETCH_FROM: usize = 1 << 20;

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

/// Factorization flops of one simplicial column with `c` stored entries.
fn column_flops(c: f64) -> f64 {
    c * c
}

/// Factorization flops of one supernode `w` columns wide with `m` rows below its diagonal
/// block: the dense diagonal block, the panel solve and the Schur update to the ancestors.
fn supernode_flops(w: f64, m: f64) -> f64 {
    w * w * w / 3.0 + m * w * w + m * m * w
}

/// (factorization, one-column solve) flop counts of a symbolic Cholesky structure.
fn flop_estimates(symbolic: &SymbolicCholesky<u32>) -> (f64, f64) {
    let (mut fac, mut sol) = (0.0, 0.0);
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            let cp = s.col_ptr();
            for j in 0..s.ncols() {
                let c = (cp[j + 1] - cp[j]) as f64;
                fac += column_flops(c);
                sol += 4.0 * c;
            }
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let (begin, end) = (s.supernode_begin(), s.supernode_end());
            let rp = s.col_ptr_for_row_idx();
            for k in 0..s.n_supernodes() {
                let w = (end[k] - begin[k]) as f64;
                let m = (rp[k + 1] - rp[k]) as f64;
                fac += supernode_flops(w, m);
                sol += 2.0 * (w * w + 2.0 * m * w);
            }
        }
    }
    (fac, sol)
}

#[cfg(test)]
pub(super) mod tests;
