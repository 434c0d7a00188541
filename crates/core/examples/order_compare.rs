//! Fill and factorization flops of durian's nested dissection against faer's AMD, and against
//! an order computed elsewhere (METIS), on one configuration's Verlet-pair graph (issue 31).
//!
//!     cargo run --release -p durian-core --example order_compare -- FINAL.json [SKIN]
//!     GRAPH_OUT=g.txt …   # also writes the graph: line i = the neighbours of bubble i
//!     ORDER_FILE=o.txt …  # also rates that order: line k = the bubble eliminated k-th
//!
//! `scripts/order_vs_metis.py` runs both and METIS' nested dissection (pymetis) in between.
//! Skin 10⁻⁹ is the contacts alone; the solver factors on the skin-0.6 pattern.
#[allow(dead_code)] // the kernel examples share more of it than this one needs
mod common;

use durian_core::neighbours::VerletList;
use durian_core::solver::order_quality::{durian_order, order_quality};
use std::time::Instant;

fn main() {
    let common::Args {
        config: c,
        bx,
        skin,
        ..
    } = common::args("order_compare");
    let n = c.x.len();
    let mut verlet = VerletList::new();
    verlet.rebuild(&bx, &c.x, &c.y, &c.r, skin);
    let (pi, pj) = (&verlet.pi, &verlet.pj);
    if let Some(path) = std::env::var_os("GRAPH_OUT") {
        let mut adj = vec![Vec::new(); n];
        for (&a, &b) in pi.iter().zip(pj.iter()) {
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
        let text: String = adj
            .iter()
            .map(|l| {
                let s: Vec<String> = l.iter().map(u32::to_string).collect();
                s.join(" ") + "\n"
            })
            .collect();
        std::fs::write(&path, text).expect("GRAPH_OUT writable");
    }
    let (bx_, by_) = verlet.built_positions();
    let t = Instant::now();
    let nd = durian_order(bx_, by_, pi, pj);
    let t_nd = t.elapsed().as_secs_f64();
    let report = |name: &str, order: Option<&[u32]>, secs: Option<f64>| {
        let (nnz, flops) = order_quality(n, pi, pj, order);
        let time = secs.map_or(String::new(), |s| format!(", ordered in {:.1} ms", s * 1e3));
        println!(
            "N = {n}, skin {skin}, {} pairs, {name}: nnz(L) = {nnz}, flops = {flops:.3e}{time}",
            pi.len()
        );
    };
    report("durian nested dissection", Some(&nd), Some(t_nd));
    report("faer AMD", None, None);
    if let Some(path) = std::env::var_os("ORDER_FILE") {
        let text = std::fs::read_to_string(&path).expect("ORDER_FILE readable");
        let order: Vec<u32> = text
            .split_whitespace()
            .map(|w| w.parse().expect("one bubble index per line"))
            .collect();
        assert_eq!(
            order.len(),
            n,
            "ORDER_FILE holds {} of {n} bubbles",
            order.len()
        );
        report(
            &format!("{}", std::path::Path::new(&path).display()),
            Some(&order),
            None,
        );
    }
}
