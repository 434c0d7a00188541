//! Time of one two-sided solve (x and y right-hand sides) with the velocity factor of one
//! configuration: the largest stage of a low-rate step.
//!
//!     cargo run --release -p durian-core --example solve_kernel -- FINAL.json [SKIN] [REPS]
//!
//! Builds the Verlet list (skin 0.6 unless given) and the contacts of the configuration,
//! factorizes the scalar velocity matrix once, and prints the median over 15 rounds of REPS
//! solves: microseconds per solve and nanoseconds per stored factor entry (each entry is used
//! once forward and once backward, for both sides).
mod common;

use durian_core::contacts::Contacts;
use durian_core::neighbours::VerletList;
use durian_core::solver::factor::Factor;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let common::Args {
        config: c,
        bx,
        skin,
        reps,
    } = common::args("solve_kernel");
    let n = c.x.len();
    let mut verlet = VerletList::new();
    verlet.rebuild(&bx, &c.x, &c.y, &c.r, skin);
    let (mut contacts, mut fx, mut fy) = (Contacts::default(), vec![0.0; n], vec![0.0; n]);
    common::contacts_into(&bx, &c, &verlet, &mut contacts, &mut fx, &mut fy);
    let mut factor = Factor::new(1);
    factor
        .factorize(&verlet, &vec![1e-6; n], &contacts, &[])
        .expect("factor");
    let entries = factor.factor_nnz();
    let rhs: Vec<f64> = fx.iter().chain(&fy).copied().collect();
    let mut u = rhs.clone();
    let t = common::median_of(15, || {
        let t = Instant::now();
        for _ in 0..reps {
            u.copy_from_slice(&rhs);
            factor.solve_in_place(black_box(&mut u), 2);
        }
        t.elapsed().as_secs_f64() / reps as f64
    });
    println!(
        "N = {n}, {} contacts, skin {skin}: {entries} factor entries, solve {:.2} us, {:.3} ns per entry",
        contacts.len(),
        t * 1e6,
        t * 1e9 / entries as f64
    );
}
