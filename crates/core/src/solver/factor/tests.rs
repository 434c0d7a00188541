//! The factor against faer and against fresh factorizations.

use super::*;
use crate::contacts::find_contacts;
use crate::geometry::LeesEdwardsBox;
use crate::rng::SplitMix64;

#[test]
fn rank_one_updates_match_a_fresh_factorization() {
    // Both layouts: simplicial below SUPERNODAL_FROM unknowns, supernodal from it.
    for (n, side) in [(3000usize, 90.0f64), (6000, 127.3)] {
        check_updates(n, side);
    }
}

#[test]
fn the_paths_of_every_column_cover_the_whole_factorization() {
    // A pair (b, b) starts its path at b's own column, so all of them put every node of the
    // elimination forest on some path: the flops must then be the factorization's estimate
    // (the same per-node terms), and no change must cost nothing.
    for (n, side) in [(3000usize, 90.0f64), (6000, 127.3)] {
        let (verlet, c) = random_network(n, side, 3.7, 11);
        let mut f = Factor::new(1);
        f.factorize(&verlet, &vec![1e-6; n], &c, &[]).unwrap();
        let every: Vec<u32> = (0..n as u32).collect();
        let (flops, on, all) = f.path_union_flops(&every, &every);
        let total = f.flop_estimates().0;
        assert_eq!(on, all, "n = {n}");
        assert!(
            (flops - total).abs() <= 1e-12 * total,
            "n = {n}: {flops:e} against {total:e}"
        );
        assert_eq!(f.path_union_flops(&[], &[]), (0.0, 0, all));
        let (one, on1, _) = f.path_union_flops(&c.i[..1], &c.j[..1]);
        assert!(one > 0.0 && one < total && on1 >= 1 && on1 < all, "n = {n}");
    }
}

/// A random bidisperse packing of `n` bubbles in a `side`² box with Lees–Edwards `offset`:
/// its Verlet list and contacts (drag 1).
pub(crate) fn random_network(
    n: usize,
    side: f64,
    offset: f64,
    seed: u64,
) -> (VerletList, Contacts) {
    let mut rng = SplitMix64::new(seed);
    let x: Vec<f64> = (0..n).map(|_| rng.uniform() * side).collect();
    let y: Vec<f64> = (0..n).map(|_| rng.uniform() * side).collect();
    let r: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1.4 }).collect();
    let mut bx = LeesEdwardsBox::new(side, side);
    bx.offset = offset;
    let mut verlet = VerletList::new();
    verlet.rebuild(&bx, &x, &y, &r, 0.6);
    let (mut c, mut fx, mut fy) = (Contacts::default(), vec![0.0; n], vec![0.0; n]);
    find_contacts(
        &bx,
        &x,
        &y,
        &r,
        1.0,
        |_| 1.0,
        &verlet,
        &mut c,
        &mut fx,
        &mut fy,
    );
    (verlet, c)
}

#[test]
fn two_sided_solve_is_faers_bit_for_bit() {
    let n = 1000;
    let mut rng = SplitMix64::new(6);
    // Signed zeros and values of every scale, where a change of order would show.
    let mut rhs: Vec<f64> = (0..2 * n)
        .map(|k| (rng.uniform() - 0.5) * 10f64.powi((k % 7) as i32 - 3))
        .collect();
    rhs[3] = -0.0;
    rhs[n + 4] = 0.0;
    let (mut f, faers) = factor_and_faers_solve(n, 52.0, 5, &rhs);
    assert!(matches!(
        f.symbolic.as_ref().unwrap().raw(),
        SymbolicCholeskyRaw::Simplicial(_)
    ));
    let mut ours = rhs;
    f.solve_in_place(&mut ours, 2);
    for (k, (a, b)) in ours.iter().zip(&faers).enumerate() {
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "unknown {k}: {a:e} against faer's {b:e}"
        );
    }
}

fn check_updates(n: usize, side: f64) {
    let (verlet, all) = random_network(n, side, 3.7, 11);
    let mut rng = SplitMix64::new(12);
    assert!(all.len() > 1000);
    let diag = vec![1e-6; n];
    // Start from a third of the contacts missing, then add them and drop others.
    let before = all.subset(|q| !q.is_multiple_of(3));
    let after = all.subset(|q| !q.is_multiple_of(5));
    let mut updated = Factor::new(1);
    updated.factorize(&verlet, &diag, &before, &[]).unwrap();
    let supernodal = matches!(
        updated.symbolic.as_ref().map(|s| s.raw()),
        Some(SymbolicCholeskyRaw::Supernodal(_))
    );
    assert_eq!(supernodal, n >= SUPERNODAL_FROM, "layout at n = {n}");
    let in_before = |q: usize| !q.is_multiple_of(3);
    let in_after = |q: usize| !q.is_multiple_of(5);
    for down in [false, true] {
        for q in 0..all.len() {
            let sigma = match (in_before(q), in_after(q)) {
                (false, true) if !down => 1.0,
                (true, false) if down => -1.0,
                _ => continue,
            };
            let (i, j) = (all.i[q] as usize, all.j[q] as usize);
            updated.rank_one_update(i, j, sigma).unwrap();
        }
    }
    let mut fresh = Factor::new(1);
    fresh.factorize(&verlet, &diag, &after, &[]).unwrap();
    let rhs: Vec<f64> = (0..2 * n).map(|_| rng.uniform() - 0.5).collect();
    let (mut u1, mut u2) = (rhs.clone(), rhs.clone());
    updated.solve_in_place(&mut u1, 2);
    fresh.solve_in_place(&mut u2, 2);
    let scale = u2.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = u1
        .iter()
        .zip(&u2)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err <= 1e-8 * scale, "max error {err:e} against {scale:e}");
}

#[test]
fn a_failed_batch_leaves_no_trace() {
    // Supernodal (batched) layout. A downdate a hundred times the contact's drag leaves the
    // matrix indefinite: the factor must report it, and a refactorized one must then update
    // exactly as one that never failed (the work vectors were cleared).
    let n = 6000;
    let (verlet, all) = random_network(n, 127.3, 3.7, 21);
    let diag = vec![1e-6; n];
    let (i, j) = (all.i[7], all.j[7]);
    let mut f = Factor::new(1);
    f.factorize(&verlet, &diag, &all, &[]).unwrap();
    let (i2, j2) = (all.i[all.len() / 2], all.j[all.len() / 2]);
    let bad = f.rank_one_updates(&[i2, i, i2], &[j2, j, j2], &[1.0, -100.0, -1.0]);
    assert!(
        matches!(bad, Err(FactorError::NonPositivePivot { .. })),
        "{bad:?}"
    );
    assert!(!f.is_factored());
    f.factorize(&verlet, &diag, &all, &[]).unwrap();
    let mut clean = Factor::new(1);
    clean.factorize(&verlet, &diag, &all, &[]).unwrap();
    let pick: Vec<usize> = (0..all.len()).step_by(97).take(20).collect();
    let ci: Vec<u32> = pick.iter().map(|&q| all.i[q]).collect();
    let cj: Vec<u32> = pick.iter().map(|&q| all.j[q]).collect();
    let cs = vec![-1.0; pick.len()];
    f.rank_one_updates(&ci, &cj, &cs).unwrap();
    clean.rank_one_updates(&ci, &cj, &cs).unwrap();
    assert!(f.l_values == clean.l_values);
    assert!(f.work_batch.iter().all(|&w| w == 0.0));
}

#[test]
fn two_sided_supernodal_solve_agrees_with_faers() {
    // Different order of the same arithmetic: equal to rounding, amplified at most by the
    // conditioning (ε = 10⁻⁶ on the diagonal), far below the 10⁻⁹ residual the solver accepts.
    let n = 6000;
    let mut rng = SplitMix64::new(9);
    let rhs: Vec<f64> = (0..2 * n).map(|_| rng.uniform() - 0.5).collect();
    let (mut f, faers) = factor_and_faers_solve(n, 127.3, 8, &rhs);
    assert!(matches!(
        f.symbolic.as_ref().unwrap().raw(),
        SymbolicCholeskyRaw::Supernodal(_)
    ));
    let mut ours = rhs;
    f.solve_in_place(&mut ours, 2);
    for side in 0..2 {
        let (a, b) = (
            &ours[side * n..(side + 1) * n],
            &faers[side * n..(side + 1) * n],
        );
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        assert!(
            scale > 0.0 && err <= 1e-10 * scale,
            "side {side}: {err:e} against {scale:e}"
        );
    }
}

#[test]
fn the_prefetching_supernodal_solve_is_the_plain_one_bit_for_bit() {
    // Prefetches are hints: with them (a factor of ≥ PREFETCH_FROM values) the solve must be
    // the same arithmetic. A small factor takes both paths here; the request addresses run
    // past both ends of its values, which must be harmless too.
    let n = 6000;
    let mut rng = SplitMix64::new(11);
    let rhs: Vec<f64> = (0..2 * n).map(|_| rng.uniform() - 0.5).collect();
    let (f, _) = factor_and_faers_solve(n, 127.3, 8, &rhs);
    assert!(
        f.l_values.len() < PREFETCH_FROM,
        "the plain path is the one solve_in_place takes"
    );
    let Some(SymbolicCholeskyRaw::Supernodal(sn)) = f.symbolic.as_ref().map(|s| s.raw()) else {
        panic!("supernodal at n = {n}");
    };
    let perm = f.symbolic.as_ref().unwrap().perm().unwrap();
    let (mut plain, mut ahead) = (rhs.clone(), rhs);
    let mut pairs = Vec::new();
    solve_two_supernodal::<false>(sn, &f.l_values, perm.arrays(), &mut pairs, &mut plain);
    solve_two_supernodal::<true>(sn, &f.l_values, perm.arrays(), &mut pairs, &mut ahead);
    assert!(plain
        .iter()
        .zip(&ahead)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(plain.iter().all(|v| v.is_finite()) && plain.iter().any(|&v| v != 0.0));
}

/// The factor of a random network's Laplacian (ε = 10⁻⁶ on the diagonal) and faer's solve of
/// `rhs` with it, for comparing durian's own solves against.
fn factor_and_faers_solve(n: usize, side: f64, seed: u64, rhs: &[f64]) -> (Factor, Vec<f64>) {
    let (verlet, c) = random_network(n, side, 1.3, seed);
    let mut f = Factor::new(1);
    f.factorize(&verlet, &vec![1e-6; n], &c, &[]).unwrap();
    let mut faers = rhs.to_vec();
    let symbolic = f.symbolic.as_ref().unwrap();
    let llt = LltRef::<u32, f64>::new(symbolic, &f.l_values);
    let mat = MatMut::from_column_major_slice_mut(&mut faers, n, 2);
    llt.solve_in_place_with_conj(Conj::No, mat, Par::Seq, MemStack::new(&mut f.mem));
    (f, faers)
}
