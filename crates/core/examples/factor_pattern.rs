//! What the Verlet skin costs the velocity factor: for one configuration and a range of
//! skins, the Verlet pairs, the factor's entries and flops, one symbolic analysis and the
//! median numeric factorization.
//!
//!     cargo run --release -p durian-core --example factor_pattern -- FINAL.json [SKIN] [REPS]
//!
//! Skins 10⁻⁹ (the contacts alone), 0.1, 0.2, 0.3, 0.6 and SKIN (default 0.6); REPS (capped at
//! 7, default 7) numeric factorizations per skin. The factor lives on the Verlet pattern so
//! that a contact made or broken is an update inside it; a smaller skin means fewer entries
//! but more rebuilds, each with a new analysis.
mod common;

use durian_core::contacts::Contacts;
use durian_core::neighbours::VerletList;
use durian_core::solver::factor::Factor;
use std::time::Instant;

fn main() {
    let common::Args {
        config: c,
        bx,
        skin,
        reps,
    } = common::args("factor_pattern");
    let n = c.x.len();
    let diag = vec![1e-6; n];
    for s in [1e-9, 0.1, 0.2, 0.3, 0.6, skin] {
        let mut verlet = VerletList::new();
        verlet.rebuild(&bx, &c.x, &c.y, &c.r, s);
        let (mut contacts, mut fx, mut fy) = (Contacts::default(), vec![0.0; n], vec![0.0; n]);
        common::contacts_into(&bx, &c, &verlet, &mut contacts, &mut fx, &mut fy);
        let mut factor = Factor::new(1);
        let t = Instant::now();
        factor
            .factorize(&verlet, &diag, &contacts, &[])
            .expect("factor");
        let first = t.elapsed().as_secs_f64();
        let numeric = common::median_of(reps.min(7), || {
            let t = Instant::now();
            factor
                .factorize(&verlet, &diag, &contacts, &[])
                .expect("factor");
            t.elapsed().as_secs_f64()
        });
        println!(
            "N = {n}, skin {s:.2}: {} pairs, {} contacts, {} factor entries, {:.3e} flops; \
             analysis {:.1} ms, numeric factorization {:.1} ms",
            verlet.len(),
            contacts.len(),
            factor.factor_nnz(),
            factor.flop_estimates().0,
            (first - numeric) * 1e3,
            numeric * 1e3
        );
    }
}
