//! The sampling schedule: time-series samples, the accumulating observers (C(y), Δv
//! histograms) and configuration snapshots, each due at its own strain interval.

use super::*;

impl Simulation {
    /// Whether the next time-series sample is due at the current step.
    pub(super) fn sample_due(&self) -> bool {
        let s = &self.scene.scene;
        if s.shear_rate > 0.0 {
            self.strain() >= self.next_sample as f64 * s.sample_strain * (1.0 - 1e-12)
        } else {
            self.time() >= self.next_sample as f64 * s.sample_time * (1.0 - 1e-12)
        }
    }

    pub(super) fn maybe_sample(&mut self) {
        if self.sample_due() {
            let sample = self.measure();
            if let Some(a) = self.integration.control_mut() {
                a.close_interval(sample.strain);
            }
            self.samples.push(sample);
            self.next_sample += 1;
        }
    }

    /// Whether the measurement with index `next` on a strain grid of `every` is due now.
    pub(super) fn due(&self, next: u64, every: f64) -> bool {
        self.strain() >= next as f64 * every * (1.0 - 1e-12)
    }

    pub(super) fn maybe_observe(&mut self) {
        let s = &self.scene.scene;
        let n = self.x.len();
        // Before `observe_from` the measurements stay on their grid but add nothing.
        let on = self.strain() >= s.observe_from.unwrap_or(0.0) * (1.0 - 1e-12);
        if let Some(every) = s.corr_every {
            if self.due(self.observers.next_corr, every) {
                if let Some(c) = self.observers.corr.as_mut().filter(|_| on) {
                    c.accumulate(&self.x, &self.y, &self.u[..n], self.bx.lx, self.bx.ly);
                }
                self.observers.next_corr += 1;
            }
        }
        if let Some(every) = s.dv_every {
            if self.due(self.observers.next_dv, every) {
                let gd = s.shear_rate;
                if let Some(h) = self.observers.dv.as_mut().filter(|_| on) {
                    h.accumulate(&self.contacts, &self.u[..n], &self.u[n..], gd);
                }
                self.observers.next_dv += 1;
            }
        }
        if let Some(every) = s.snapshot_every {
            if self.due(self.observers.next_snapshot, every) {
                let conf = self.configuration();
                let k = self.observers.next_snapshot;
                self.observers.snapshots.push((k, conf));
                self.observers.next_snapshot += 1;
            }
        }
    }

    /// Snapshots taken since the last call, with their index (write them as they come).
    pub fn drain_snapshots(&mut self) -> Vec<(u64, Configuration)> {
        std::mem::take(&mut self.observers.snapshots)
    }

    /// Tables of the switched-on accumulating measurements: (file stem, columns, rows), e.g.
    /// `("corr", …)` for `corr.parquet` and `("dv_hist", …)` for `dv_hist.parquet`.
    pub fn extra_tables(&self) -> Vec<ExtraTable> {
        let mut t = Vec::new();
        if let Some(c) = &self.observers.corr {
            t.push(("corr", Correlation::COLUMNS, c.table()));
        }
        if let Some(h) = &self.observers.dv {
            t.push(("dv_hist", DvHistogram::COLUMNS, h.table()));
        }
        t
    }

    /// The rows of the tables that grow with the run, taken since the last [`Self::drain_rows`]:
    /// `series` (one row per sample) and, with an adaptive integrator, `steps` (one row per
    /// sample interval). Every run's rows are the concatenation of its drains and these.
    pub fn pending_rows(&self) -> Vec<ExtraTable> {
        let mut t = vec![(
            "series",
            Sample::COLUMNS,
            self.samples.iter().map(|s| s.values()).collect(),
        )];
        if let Some(a) = self.integration.control() {
            let rows = a.rows.iter().map(|r| r.to_vec()).collect();
            t.push(("steps", super::control::STEP_COLUMNS, rows));
        }
        t
    }

    /// [`Self::pending_rows`], handed over and forgotten: a job streams them to disk at each
    /// checkpoint, so neither its memory nor its checkpoints grow with its length.
    pub fn drain_rows(&mut self) -> Vec<ExtraTable> {
        let t = self.pending_rows();
        self.samples.clear();
        if let Some(a) = self.integration.control_mut() {
            a.rows.clear();
        }
        t
    }

    /// Samples taken since the start (drained or not).
    pub fn samples_taken(&self) -> u64 {
        self.next_sample
    }
}
