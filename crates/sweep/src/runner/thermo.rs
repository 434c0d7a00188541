//! The thermo line of a running job, as LAMMPS prints one: progress and recent means in the
//! job log and the sweep's output.

use durian_core::Simulation;
use std::time::{Duration, Instant};

/// The job's thermo-style log line (as LAMMPS prints one every few steps): every
/// `thermo_every` of wall time, the strain and the means since the previous line of σᵉxy, the
/// elastic pressure, z and the energy per bubble, and the steps per second, so an hour-long job
/// under nohup or SLURM says how it is doing.
pub(super) struct Thermo {
    last: Instant,
    /// Samples taken (drained or not) at the previous line.
    from_taken: u64,
}

impl Thermo {
    pub(super) fn new(sim: &Simulation) -> Thermo {
        Thermo {
            last: Instant::now(),
            from_taken: sim.samples_taken(),
        }
    }

    pub(super) fn line(&mut self, sim: &Simulation, rate: f64, every: Duration) -> Option<String> {
        if every.is_zero() || self.last.elapsed() < every {
            return None;
        }
        self.last = Instant::now();
        // The samples since the previous line still in memory: a checkpoint in between has
        // streamed the older ones to disk, so the means cover at least the latest ones.
        let since = sim.samples_taken().saturating_sub(self.from_taken);
        let held = sim.samples();
        let recent = &held[held
            .len()
            .saturating_sub(since.min(held.len() as u64) as usize)..];
        self.from_taken = sim.samples_taken();
        let p = sim.progress();
        if recent.is_empty() {
            return Some(format!(
                "thermo strain {:.4} ({:.1} %) steps/s {rate:.0} (no sample since the last line)",
                p.strain,
                100.0 * p.fraction
            ));
        }
        let mean = |f: &dyn Fn(&durian_core::Sample) -> f64| {
            recent.iter().map(f).sum::<f64>() / recent.len() as f64
        };
        Some(format!(
            "thermo strain {:.4} ({:.1} %) sxy_e {:.5e} p_e {:.5e} z {:.3} E {:.4e} steps/s {rate:.0} \
             ({} samples)",
            p.strain,
            100.0 * p.fraction,
            mean(&|s| s.sigma_e[1]),
            mean(&|s| s.pressure_e),
            mean(&|s| s.z),
            mean(&|s| s.energy),
            recent.len()
        ))
    }
}
