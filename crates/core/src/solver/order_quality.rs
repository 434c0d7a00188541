//! Diagnostics of a fill-reducing ordering (issue 31): the fill and the factorization flops a
//! given elimination order of the Verlet-pair graph costs, so that durian's nested dissection
//! can be held against another ordering (faer's AMD, METIS) on the same pattern. Not on any
//! run path.

use super::factor::flop_estimates;
use super::ordering::nested_dissection;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SymbolicSparseColMatRef;
use faer::Side;

/// durian's own order of `n` bubbles at (`x`, `y`) joined by the pairs (`pi`, `pj`), as the
/// direct solver computes it at each re-analysis: `order[k]` is the bubble eliminated k-th.
pub fn durian_order(x: &[f64], y: &[f64], pi: &[u32], pj: &[u32]) -> Vec<u32> {
    let mut order = Vec::new();
    nested_dissection(x, y, pi, pj, &mut order);
    order
}

/// (entries of L, factorization flops Σ cⱼ²) of the scalar Cholesky factor of the graph
/// Laplacian of `n` nodes and pairs (`pi`, `pj`) eliminated in `order` (`None`: faer's AMD).
/// Counted on the simplicial structure, the convention of CHOLMOD's `fl` and METIS' `opc`.
pub fn order_quality(n: usize, pi: &[u32], pj: &[u32], order: Option<&[u32]>) -> (usize, f64) {
    // Upper triangle in compressed columns: the diagonal and each pair once.
    let mut cols: Vec<Vec<u32>> = (0..n as u32).map(|i| vec![i]).collect();
    for (&a, &b) in pi.iter().zip(pj) {
        let (r, c) = if a <= b { (a, b) } else { (b, a) };
        cols[c as usize].push(r);
    }
    let mut col_ptr = vec![0u32];
    let mut row_idx = Vec::new();
    for c in &mut cols {
        c.sort_unstable();
        c.dedup();
        row_idx.extend_from_slice(c);
        col_ptr.push(row_idx.len() as u32);
    }
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let (fwd, inv);
    let ordering = match order {
        Some(o) => {
            fwd = o.to_vec();
            let mut v = vec![0u32; n];
            for (k, &d) in fwd.iter().enumerate() {
                v[d as usize] = k as u32;
            }
            inv = v;
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n))
        }
        None => SymmetricOrdering::Amd,
    };
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
        ..CholeskySymbolicParams::default()
    };
    let symbolic = factorize_symbolic_cholesky(pattern, Side::Upper, ordering, params)
        .expect("symbolic analysis of a valid pattern");
    // The solver's own count; on the forced simplicial structure it is Σ cⱼ².
    (symbolic.len_val(), flop_estimates(&symbolic).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_eliminated_in_order_has_no_fill_and_the_reverse_of_a_star_has_none_either() {
        // Path 0-1-2-3: natural order, L has n + (n-1) entries, columns of 2, 2, 2, 1.
        let (pi, pj) = (vec![0, 1, 2], vec![1, 2, 3]);
        let (nnz, flops) = order_quality(4, &pi, &pj, Some(&[0, 1, 2, 3]));
        assert_eq!((nnz, flops), (7, 13.0));
        // Star with centre 0: eliminating the centre first fills the whole matrix (10 entries),
        // eliminating it last fills nothing (7).
        let (pi, pj) = (vec![0, 0, 0], vec![1, 2, 3]);
        assert_eq!(order_quality(4, &pi, &pj, Some(&[0, 1, 2, 3])).0, 10);
        assert_eq!(order_quality(4, &pi, &pj, Some(&[1, 2, 3, 0])).0, 7);
    }
}
