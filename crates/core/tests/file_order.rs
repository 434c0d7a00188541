//! A configuration file of 5000 bubbles or more is numbered in space inside the job, and what
//! the job writes keeps the file's numbering: the same physics bit for bit whatever order the
//! file lists its bubbles in, and a checkpoint that resumes exactly.
use durian_core::config::{Configuration, FORMAT};
use durian_core::rng::SplitMix64;
use durian_core::{Checkpoint, Dissipation, Scene, Simulation};

/// 72 × 72 = 5184 bubbles on a jittered square lattice of spacing 2.6, radii 1 or 1.4 at
/// random (large neighbours overlap by about 0.2, so there are contacts), listed in an order
/// shuffled by `seed`; with each file entry's lattice site.
fn lattice(seed: u64) -> (Configuration, Vec<usize>) {
    let (side, a) = (72usize, 2.6);
    let mut rng = SplitMix64::new(1);
    let sites: Vec<[f64; 3]> = (0..side * side)
        .map(|k| {
            let (i, j) = ((k % side) as f64, (k / side) as f64);
            let r = if rng.uniform() < 0.5 { 1.0 } else { 1.4 };
            let mut jitter = || 0.1 * (rng.uniform() - 0.5);
            [(i + 0.5) * a + jitter(), (j + 0.5) * a + jitter(), r]
        })
        .collect();
    let mut site: Vec<usize> = (0..sites.len()).collect();
    let mut rng = SplitMix64::new(seed);
    for i in (1..site.len()).rev() {
        let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
        site.swap(i, j);
    }
    let l = side as f64 * a;
    let c = Configuration {
        format: FORMAT.into(),
        lx: l,
        ly: l,
        strain: 0.0,
        offset: 0.0,
        x: site.iter().map(|&s| sites[s][0]).collect(),
        y: site.iter().map(|&s| sites[s][1]).collect(),
        r: site.iter().map(|&s| sites[s][2]).collect(),
        vx: vec![],
        vy: vec![],
    };
    (c, site)
}

/// Each bubble's (x, y, vx, vy) as bits, by lattice site.
fn by_site(conf: &Configuration, site: &[usize]) -> Vec<[u64; 4]> {
    let mut out = vec![[0; 4]; site.len()];
    for (k, &s) in site.iter().enumerate() {
        out[s] = [conf.x[k], conf.y[k], conf.vx[k], conf.vy[k]].map(f64::to_bits);
    }
    out
}

fn scene() -> Scene {
    Scene {
        dissipation: Dissipation::MeanField,
        shear_rate: 1e-3,
        strain: 1.0,
        ..Scene::default()
    }
}

#[test]
fn a_large_file_start_is_numbered_in_space_and_writes_in_the_files_numbering() {
    let (c, _) = lattice(7);
    let sim = Simulation::from_configuration(&scene(), &c).unwrap();
    let order = sim.order().to_vec();
    assert_eq!(order.len(), c.x.len());
    assert!(order.iter().enumerate().any(|(k, &i)| k != i as usize));
    // Inside, bubble k is the file's order[k]; strips of 2 r_large along x.
    for (k, &i) in order.iter().enumerate() {
        assert_eq!(sim.x()[k].to_bits(), c.x[i as usize].to_bits());
    }
    let strips: Vec<i64> = sim.x().iter().map(|x| (x / 2.8).floor() as i64).collect();
    assert!(strips.windows(2).all(|w| w[0] <= w[1]));
    // What the job writes is in the file's numbering, bit for bit, before and after steps.
    let out = sim.configuration();
    assert_eq!((&out.x, &out.y, &out.r), (&c.x, &c.y, &c.r));
    // Without shear (no affine drift, no wrap: every site is 1.3 from the edges), each
    // bubble only relaxes its overlaps, so each stays near its own start.
    let still = Scene {
        shear_rate: 0.0,
        duration: Some(100.0),
        ..scene()
    };
    let mut sim = Simulation::from_configuration(&still, &c).unwrap();
    sim.advance(50).unwrap();
    let later = sim.configuration();
    assert_eq!(later.r, c.r);
    let moved = |k: usize| (later.x[k] - c.x[k]).hypot(later.y[k] - c.y[k]);
    assert!(
        (0..c.x.len()).all(|k| moved(k) < 0.5),
        "a bubble changed identity"
    );
}

#[test]
fn the_files_order_does_not_change_a_bit_of_the_run() {
    // The same bubbles listed in two orders: the inside numbering is the same (space, then
    // the file index only to break exact ties, which a jittered lattice has none of), so the
    // runs are the same, bubble for bubble.
    let ((a, sa), (b, sb)) = (lattice(7), lattice(8));
    assert_ne!(a.x, b.x);
    let run = |c: &Configuration| {
        let mut sim = Simulation::from_configuration(&scene(), c).unwrap();
        sim.advance(300).unwrap();
        sim.configuration()
    };
    assert_eq!(by_site(&run(&a), &sa), by_site(&run(&b), &sb));
}

#[test]
fn a_large_file_start_resumes_from_its_checkpoint_bit_identically() {
    let (c, _) = lattice(7);
    let mut whole = Simulation::from_configuration(&scene(), &c).unwrap();
    whole.advance(300).unwrap();
    let mut first = Simulation::from_configuration(&scene(), &c).unwrap();
    first.advance(256).unwrap();
    assert!(first.at_boundary());
    let text = serde_json::to_string(&first.checkpoint()).unwrap();
    let ckpt: Checkpoint = serde_json::from_str(&text).unwrap();
    assert_eq!(ckpt.order, first.order());
    let mut resumed = Simulation::from_checkpoint(first.scene(), ckpt.clone()).unwrap();
    resumed.advance(44).unwrap();
    let (w, r) = (whole.configuration(), resumed.configuration());
    assert_eq!((&w.x, &w.y, &w.vx, &w.vy), (&r.x, &r.y, &r.vx, &r.vy));
    // A checkpoint whose order is not a permutation is refused, by name.
    let mut bad = ckpt;
    bad.order[1] = bad.order[0];
    let err = Simulation::from_checkpoint(first.scene(), bad).unwrap_err();
    assert!(err.to_string().contains("not a permutation"), "{err}");
}
