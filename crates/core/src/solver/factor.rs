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
//! This file owns the pattern, analysis, factorization and the solve's dispatch; `solve` the
//! two-right-hand-side kernels, `update` the rank-one up/downdates.

mod solve;
mod update;

use solve::{solve_two_simplicial, solve_two_supernodal, PREFETCH_FROM};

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
pub(crate) fn flop_estimates(symbolic: &SymbolicCholesky<u32>) -> (f64, f64) {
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
