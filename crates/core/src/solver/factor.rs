//! A sparse Cholesky factor (faer) of the velocity matrix on the Verlet-pair pattern.
//!
//! The pattern holds every Verlet pair, touching or not (explicit zeros), so the symbolic
//! analysis (AMD ordering, elimination tree: the expensive part) is done once per Verlet rebuild
//! and every numeric factorization in between reuses it. All scratch is sized once; factorizing
//! and solving allocate nothing.
//!
//! Unknowns are laid out in blocks, x-components then y-components (`a·N + i`): the scalar
//! system (bs = 1) solves both blocks as two right-hand sides of one N×N factor; the coupled
//! system (bs = 2) is one 2N×2N factor.

use crate::contacts::Contacts;
use crate::neighbours::VerletList;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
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
    l_values: Vec<f64>,
    mem: MemBuffer,
    /// Verlet-list version the pattern was built from.
    pattern_version: u64,
    /// Whether `l_values` holds a factor of the current pattern.
    factored: bool,
    /// Elimination-tree parent of each column of L (`u32::MAX` at a root); scalar system only.
    parent: Vec<u32>,
    /// Position of each unknown in faer's fill-reducing order.
    perm_inv: Vec<u32>,
    /// Entries of L a rank-one update starting at each column touches (its path to the root).
    path_work: Vec<u64>,
    /// Multiply-adds of a numeric factorization, Σ_k |L_k|² (the cost to beat).
    refactor_work: u64,
    /// Dense work vector of rank-one updates, all zero between calls.
    work: Vec<f64>,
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
            l_values: Vec::new(),
            mem: MemBuffer::new(StackReq::EMPTY),
            pattern_version: u64::MAX,
            factored: false,
            parent: Vec::new(),
            perm_inv: Vec::new(),
            path_work: Vec::new(),
            refactor_work: 0,
            work: Vec::new(),
            analyses: 0,
            factorizations: 0,
        }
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
        // The scalar factor is kept current by rank-one updates, which need the simplicial
        // (column-by-column) layout; the coupled one is refactorized every step anyway.
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: if bs == 1 {
                SupernodalThreshold::FORCE_SIMPLICIAL
            } else {
                SupernodalThreshold::AUTO
            },
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Upper, SymmetricOrdering::Amd, params)
                .expect("symbolic analysis of a valid pattern");
        self.parent.clear();
        self.perm_inv.clear();
        if let SymbolicCholeskyRaw::Simplicial(l) = symbolic.raw() {
            // faer stores each column's diagonal first; the parent is the smallest row below it.
            let (cp, ri) = (l.col_ptr(), l.row_idx());
            self.parent.extend((0..ndof).map(|k| {
                ri[cp[k] as usize + 1..cp[k + 1] as usize]
                    .iter()
                    .copied()
                    .min()
                    .unwrap_or(u32::MAX)
            }));
            // A parent has the larger index, so paths accumulate from the roots down.
            self.path_work.clear();
            self.path_work.resize(ndof, 0);
            self.refactor_work = 0;
            for k in (0..ndof).rev() {
                let len = (cp[k + 1] - cp[k]) as u64;
                let up = self.parent[k];
                let above = if up == u32::MAX {
                    0
                } else {
                    self.path_work[up as usize]
                };
                self.path_work[k] = len + above;
                self.refactor_work += len * len;
            }
            match symbolic.perm() {
                Some(perm) => self.perm_inv.extend_from_slice(perm.arrays().1),
                None => self.perm_inv.extend(0..ndof as u32),
            }
        }
        self.work.clear();
        self.work.resize(ndof, 0.0);
        self.l_values.clear();
        self.l_values.resize(symbolic.len_val(), 0.0);
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Spec::default())
            .or(symbolic.solve_in_place_scratch::<f64>(2, Par::Seq));
        self.mem = MemBuffer::new(req);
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

    /// Whether [`Factor::rank_one_update`] is available: a scalar simplicial factor on the
    /// pattern of this Verlet list (a contact of a newer list may lie outside the pattern).
    pub fn updatable(&self, verlet: &VerletList) -> bool {
        self.factored
            && self.bs == 1
            && !self.parent.is_empty()
            && self.pattern_version == verlet.version
    }

    /// Entries of L touched by a rank-one update on pair (i, j), to compare with
    /// [`Factor::refactor_work`].
    pub fn update_work(&self, i: usize, j: usize) -> u64 {
        let (p, q) = (self.perm_inv[i] as usize, self.perm_inv[j] as usize);
        self.path_work[p.min(q)]
    }

    /// Multiply-adds of one numeric factorization on the current pattern.
    pub fn refactor_work(&self) -> u64 {
        self.refactor_work
    }

    /// Makes the factor that of A + w·(eᵢ − eⱼ)(eᵢ − eⱼ)ᵀ: a contact of drag w appearing (w > 0)
    /// or vanishing (w < 0), without refactorizing.
    ///
    /// The pair (i, j) must be in the pattern (a Verlet pair), so the update changes values only,
    /// along the elimination-tree path from the pair's first column to the root: the sparse
    /// form of the classical Cholesky rank-one update (Gill, Golub, Murray and Saunders 1974;
    /// Davis and Hager 1999). Returns false, leaving no factor, when a downdate would lose
    /// positive definiteness to rounding; the caller refactorizes.
    pub fn rank_one_update(&mut self, i: usize, j: usize, weight: f64) -> bool {
        debug_assert!(self.factored && self.bs == 1 && i != j);
        let Some(symbolic) = self.symbolic.as_ref() else {
            return false;
        };
        let SymbolicCholeskyRaw::Simplicial(l) = symbolic.raw() else {
            return false;
        };
        let (cp, ri) = (l.col_ptr(), l.row_idx());
        let x = &mut self.work;
        let lv = &mut self.l_values;
        let sigma = weight.signum();
        let scale = weight.abs().sqrt();
        let (p, q) = (self.perm_inv[i] as usize, self.perm_inv[j] as usize);
        x[p] = scale;
        x[q] = -scale;
        // q is an ancestor of p (or the reverse): A[p, q] is in the pattern.
        let mut k = p.min(q);
        loop {
            let (start, end) = (cp[k] as usize, cp[k + 1] as usize);
            let xk = x[k];
            x[k] = 0.0;
            if xk != 0.0 {
                let d = lv[start];
                let r2 = d * d + sigma * xk * xk;
                // A downdate that leaves a pivot below 1e-12 of its square has lost all but a
                // few digits to cancellation; a fresh factorization is cheaper than the drift.
                if r2.is_nan() || r2 <= 1e-12 * d * d {
                    x.fill(0.0);
                    self.factored = false;
                    return false;
                }
                let r = r2.sqrt();
                let (c, s) = (r / d, xk / d);
                let (ss, inv_c) = (sigma * s, 1.0 / c);
                lv[start] = r;
                let rows = &ri[start + 1..end];
                let vals = &mut lv[start + 1..end];
                for (le, &row) in vals.iter_mut().zip(rows) {
                    let xr = &mut x[row as usize];
                    let l_new = (*le + ss * *xr) * inv_c;
                    *xr = c * *xr - s * l_new;
                    *le = l_new;
                }
            }
            let up = self.parent[k];
            if up == u32::MAX {
                break;
            }
            k = up as usize;
        }
        true
    }

    /// Solves in place: `rhs` holds `ncols` right-hand sides of length N·bs, column-major;
    /// scratch is sized for up to two columns.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) {
        debug_assert!(self.factored);
        let symbolic = self.symbolic.as_ref().expect("factor present");
        let nrows = symbolic.nrows();
        let llt = LltRef::<u32, f64>::new(symbolic, &self.l_values);
        let mat = MatMut::from_column_major_slice_mut(rhs, nrows, ncols);
        llt.solve_in_place_with_conj(Conj::No, mat, Par::Seq, MemStack::new(&mut self.mem));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// A contact set on `pairs` where `on[p]` says which pairs touch, all with drag `b`.
    fn contacts(verlet: &VerletList, on: &[bool], b: f64) -> Contacts {
        let mut c = Contacts::default();
        for p in 0..verlet.len() {
            if on[p] {
                c.i.push(verlet.pi[p]);
                c.j.push(verlet.pj[p]);
                c.b.push(b);
                c.pair.push(p as u32);
                for v in [
                    &mut c.rx,
                    &mut c.ry,
                    &mut c.nx,
                    &mut c.ny,
                    &mut c.d,
                    &mut c.delta,
                ] {
                    v.push(0.0);
                }
            }
        }
        c
    }

    #[test]
    fn rank_one_updates_match_a_fresh_factorization() {
        // A 12×12 periodic grid with diagonals as the pattern; 300 random contacts made and
        // broken one at a time. With half the pairs touching, about two bubbles at a time have
        // lost their last contact: the near-singular downdates that only ε = 1e-6 keeps positive.
        let m = 12;
        let n = m * m;
        let mut verlet = VerletList::new();
        for a in 0..n {
            let (r, c) = (a / m, a % m);
            let mut nb = vec![
                ((r + 1) % m) * m + c,
                r * m + (c + 1) % m,
                ((r + 1) % m) * m + (c + 1) % m,
            ];
            nb.sort_unstable();
            for b in nb {
                let (i, j) = (a.min(b), a.max(b));
                verlet.pi.push(i as u32);
                verlet.pj.push(j as u32);
            }
        }
        let mut order: Vec<usize> = (0..verlet.len()).collect();
        order.sort_by_key(|&p| (verlet.pi[p], verlet.pj[p]));
        verlet.pi = order.iter().map(|&p| verlet.pi[p]).collect();
        verlet.pj = order.iter().map(|&p| verlet.pj[p]).collect();
        verlet.version = 7;
        let diag = vec![1e-6; n];
        let mut rng = SplitMix64::new(5);
        let mut on: Vec<bool> = (0..verlet.len()).map(|_| rng.uniform() < 0.5).collect();
        let mut f = Factor::new(1);
        f.factorize(&verlet, &diag, &contacts(&verlet, &on, 1.0), &[])
            .unwrap();
        let mut fresh = Factor::new(1);
        for step in 0..300 {
            let p = (rng.uniform() * verlet.len() as f64) as usize;
            on[p] = !on[p];
            let w = if on[p] { 1.0 } else { -1.0 };
            assert!(f.updatable(&verlet));
            assert!(f.rank_one_update(verlet.pi[p] as usize, verlet.pj[p] as usize, w));
            if step % 30 == 29 {
                fresh
                    .factorize(&verlet, &diag, &contacts(&verlet, &on, 1.0), &[])
                    .unwrap();
                // Same symbolic pattern and ordering, so the factors compare entry by entry.
                // Measured: below 1e-12. A downdate near singularity loses up to a factor
                // 1/√ε = 1e3 of rounding; 1e-9 leaves room for that, while any wrong term is O(1).
                let err = f
                    .l_values
                    .iter()
                    .zip(&fresh.l_values)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(err < 1e-9, "step {step}: largest entry difference {err:e}");
            }
        }
        assert!(f.work.iter().all(|&v| v == 0.0), "work vector left dirty");
    }
}
