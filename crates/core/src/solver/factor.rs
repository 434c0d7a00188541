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
    SymmetricOrdering,
};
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
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .expect("symbolic analysis of a valid pattern");
        self.l_values.clear();
        self.l_values.resize(symbolic.len_val(), 0.0);
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Spec::default())
            .or(symbolic.solve_in_place_scratch::<f64>(super::LOW_RANK_MAX.max(2), Par::Seq));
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

    /// Solves in place: `rhs` holds `ncols` right-hand sides of length N·bs, column-major;
    /// scratch is sized for up to `LOW_RANK_MAX` columns.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) {
        debug_assert!(self.factored);
        let symbolic = self.symbolic.as_ref().expect("factor present");
        let nrows = symbolic.nrows();
        let llt = LltRef::<u32, f64>::new(symbolic, &self.l_values);
        let mat = MatMut::from_column_major_slice_mut(rhs, nrows, ncols);
        llt.solve_in_place_with_conj(Conj::No, mat, Par::Seq, MemStack::new(&mut self.mem));
    }
}
