//! Nanoseconds per Verlet pair of the mean-field contact kernels on one configuration.
//!
//!     cargo run --release -p durian-core --example contact_kernels -- FINAL.json [SKIN] [REPS]
//!
//! Prints the mean time of one Verlet rebuild (200 of them), the median over 9 rounds of the
//! full model's contact stage (`find_contacts`), then the median over rounds of the scalar
//! mean-field kernel, the dispatched one (AVX2 where the CPU has it) and their ratio per round;
//! rounds alternate the two, so drift hits both alike.
mod common;

use durian_core::contacts::{elastic_forces, elastic_forces_scalar, Contacts};
use durian_core::neighbours::VerletList;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let common::Args {
        config: c,
        bx,
        skin,
        reps,
    } = common::args("contact_kernels");
    let n = c.x.len();
    let mut verlet = VerletList::new();
    let t = Instant::now();
    for _ in 0..200 {
        verlet.rebuild(&bx, &c.x, &c.y, &c.r, skin);
    }
    let rebuild_us = t.elapsed().as_secs_f64() * 1e6 / 200.0;
    let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
    let pairs = verlet.len();
    let mut time = |lanes: bool| {
        let t = Instant::now();
        for _ in 0..reps {
            black_box(if lanes {
                elastic_forces(&bx, &c.x, &c.y, &c.r, 1.0, &verlet, &mut fx, &mut fy, 1.0)
            } else {
                elastic_forces_scalar(&bx, &c.x, &c.y, &c.r, 1.0, &verlet, &mut fx, &mut fy, 1.0)
            });
        }
        t.elapsed().as_secs_f64() * 1e9 / (reps * pairs) as f64
    };
    let (mut s, mut v, mut ratio) = (vec![], vec![], vec![]);
    for _ in 0..9 {
        let a = time(false);
        let b = time(true);
        s.push(a);
        v.push(b);
        ratio.push(b / a);
    }
    let med = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    // The full model's contact stage: the contact arrays, geometry and forces.
    let mut contacts = Contacts::default();
    let full = common::median_of(9, || {
        let t = Instant::now();
        for _ in 0..reps {
            common::contacts_into(&bx, &c, &verlet, &mut contacts, &mut fx, &mut fy);
            black_box(&contacts);
        }
        t.elapsed().as_secs_f64() * 1e9 / (reps * pairs) as f64
    });
    println!("Verlet rebuild: {rebuild_us:.1} us");
    println!(
        "find_contacts (full model, {} contacts): {:.2} ns/pair",
        contacts.len(),
        full
    );
    println!(
        "N = {n}, {pairs} Verlet pairs ({:.2} per bubble), skin {skin}: scalar {:.2} ns/pair, dispatched {:.2} ns/pair, ratio {:.3}",
        pairs as f64 / n as f64,
        med(s),
        med(v),
        med(ratio)
    );
}
