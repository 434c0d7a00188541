//! What the kernel examples share: their arguments (a configuration file, the Verlet skin,
//! repetitions per round) with the configuration's sheared box, the median of rounds, and the
//! contacts of a configuration.
use durian_core::config::Configuration;
use durian_core::contacts::{find_contacts, Contacts};
use durian_core::geometry::LeesEdwardsBox;
use durian_core::neighbours::VerletList;

/// The parsed arguments `FINAL.json [SKIN] [REPS]`.
pub struct Args {
    pub config: Configuration,
    pub bx: LeesEdwardsBox,
    pub skin: f64,
    pub reps: usize,
}

/// Reads `FINAL.json [SKIN] [REPS]` (skin 0.6 and 2000 repetitions unless given).
pub fn args(example: &str) -> Args {
    let args: Vec<String> = std::env::args().collect();
    // A developer's tool, but it still says what to fix rather than panicking.
    let fail = |what: String| -> ! {
        eprintln!("{example}: {what}\nusage: {example} FINAL.json [SKIN] [REPS]  (a durian configuration, e.g. a run's final.json; SKIN > 0, default 0.6; REPS ≥ 1, default 2000)");
        std::process::exit(2)
    };
    let Some(path) = args.get(1) else {
        fail("no configuration file given".into())
    };
    let skin: f64 = match args.get(2).map(|s| s.parse::<f64>()) {
        None => 0.6,
        Some(Ok(s)) if s > 0.0 && s.is_finite() => s,
        Some(_) => fail(format!("SKIN = {:?}: allowed a number > 0", args[2])),
    };
    let reps: usize = match args.get(3).map(|s| s.parse::<usize>()) {
        None => 2000,
        Some(Ok(r)) if r >= 1 => r,
        Some(_) => fail(format!("REPS = {:?}: allowed an integer ≥ 1", args[3])),
    };
    let config =
        Configuration::load(std::path::Path::new(path)).unwrap_or_else(|e| fail(e.to_string()));
    let mut bx = LeesEdwardsBox::new(config.lx, config.ly);
    bx.offset = config.offset;
    Args {
        config,
        bx,
        skin,
        reps,
    }
}

/// The median of `rounds` values of `round()`.
pub fn median_of(rounds: usize, round: impl FnMut() -> f64) -> f64 {
    let mut v: Vec<f64> = std::iter::repeat_with(round).take(rounds).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The contacts of `c` on `verlet` (k = 1, drag 1) into `out`, with the elastic forces in
/// `fx`, `fy`: the full model's contact stage as the examples run it.
#[inline(always)]
pub fn contacts_into(
    bx: &LeesEdwardsBox,
    c: &Configuration,
    verlet: &VerletList,
    out: &mut Contacts,
    fx: &mut [f64],
    fy: &mut [f64],
) {
    find_contacts(bx, &c.x, &c.y, &c.r, 1.0, |_| 1.0, verlet, out, fx, fy);
}
