//! What the kernel examples share: their arguments (a configuration file, the Verlet skin,
//! repetitions per round) with the configuration's sheared box, and the median of rounds.
use durian_core::config::Configuration;
use durian_core::geometry::LeesEdwardsBox;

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
    let usage = format!("usage: {example} FINAL.json [SKIN] [REPS]");
    let path = args.get(1).expect(&usage);
    let skin: f64 = args.get(2).map_or(0.6, |s| s.parse().expect("SKIN"));
    let reps: usize = args.get(3).map_or(2000, |s| s.parse().expect("REPS"));
    let config = Configuration::load(std::path::Path::new(path)).expect("configuration");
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
