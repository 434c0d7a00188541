//! Where a job starts: its newest checkpoint that verifies (the others refused with a note),
//! else the boundary state of a finished shorter job of the sweep that it extends, with the rows
//! that job wrote before it, else the beginning.

use super::*;

impl JobRun<'_> {
    /// The simulation resumed from the newest good checkpoint, else started fresh (`Err`: the
    /// start failed, with its outcome); status `running` written.
    pub(super) fn resume_or_start(&mut self) -> Result<Result<Simulation, Outcome>, SweepError> {
        let job = self.job;
        let loaded = checkpoint::load::<Checkpoint>(&self.dir, &job.id, checkpoint_limit(job))
            .map_err(|e| SweepError::io(&self.dir.path, e))?;
        for line in &loaded.refused {
            self.note(line)?;
        }
        self.seq = loaded.last_seq;
        let mut resumed_seq = 0;
        let resumed = match loaded.envelope {
            Some(env) => {
                self.runs = env.runs + 1;
                if env.numerics != durian_contract::NUMERICS_VERSION {
                    // Allowed, once per version change: the job goes on under this version,
                    // so its bits match neither version's uninterrupted run.
                    self.note(&format!(
                        "checkpoint {} was written under numerics version {}, this durian runs \
                         version {}: resuming, but the result is bit-identical to neither \
                         version's uninterrupted run",
                        env.seq,
                        env.numerics,
                        durian_contract::NUMERICS_VERSION
                    ))?;
                    self.numerics_from = Some(env.numerics);
                }
                resumed_seq = env.seq;
                match Simulation::from_checkpoint(&job.scene, env.sim) {
                    Ok(sim) if cut_streams(&self.dir, &sim, &env.streamed)? => {
                        self.streamed = env.streamed;
                        Some(sim)
                    }
                    Ok(_) => {
                        self.note(&format!(
                            "checkpoint {} covers more rows than the job's {} streams hold; \
                             restarting cleanly",
                            env.seq,
                            layout::ROWS_SUFFIX
                        ))?;
                        None
                    }
                    Err(e) => {
                        self.note(&format!(
                            "checkpoint {} not usable ({e}); restarting cleanly",
                            env.seq
                        ))?;
                        None
                    }
                }
            }
            None if !loaded.refused.is_empty() => {
                self.note("no good checkpoint left; restarting cleanly")?;
                None
            }
            None => None,
        };
        let mut from = resumed.as_ref().map(|s| s.progress());
        if let Some(p) = from {
            log(
                &self.dir,
                &format!(
                    "resumed from checkpoint {resumed_seq} at step {} strain {}",
                    p.step, p.strain
                ),
            )?;
        }
        // A fresh job first looks for a finished shorter run of its scene to extend.
        let parent = match (&resumed, self.sweep) {
            (Some(_), _) | (None, None) => None,
            (None, Some(sweep)) => {
                let mut notes = Vec::new();
                let found = extend::find_parent(job, sweep, &mut notes)
                    .map_err(|e| SweepError::io(sweep.jobs(), e))?;
                for line in &notes {
                    self.note(line)?;
                }
                found
            }
        };
        if resumed.is_none() {
            remove_streams(&self.dir)?;
        }
        let parent = match parent {
            Some(parent) => match self.adopt_rows(&parent)? {
                Ok(()) => Some(parent),
                Err(why) => {
                    self.note(&format!("not extending {}: {why}", parent.folder))?;
                    remove_streams(&self.dir)?;
                    self.streamed.clear();
                    None
                }
            },
            None => None,
        };
        let sim = match (resumed, parent) {
            (Some(sim), _) => sim,
            (None, Some(parent)) => {
                let p = parent.sim.progress();
                log(
                    &self.dir,
                    &format!(
                        "extended from {} at step {} strain {}",
                        parent.folder, p.step, p.strain
                    ),
                )?;
                from = Some(p);
                parent.sim
            }
            (None, None) => match catch_unwind(|| Simulation::new(&job.scene)) {
                Ok(Ok(sim)) => {
                    log(&self.dir, "started from the beginning")?;
                    sim
                }
                Ok(Err(e)) => return self.fail(e.to_string()).map(Err),
                Err(p) => return self.fail(format!("panic: {}", panic_message(p))).map(Err),
            },
        };
        self.observer.job_started(job, from);
        self.write_status(State::Running, Some(&sim))?;
        Ok(Ok(sim))
    }

    /// Starts this job's streams with the rows the parent had written before the state it
    /// continues from (read back from the parent's finished tables); `Ok(Err)` says why not.
    fn adopt_rows(&mut self, parent: &extend::Parent) -> Result<Result<(), String>, SweepError> {
        let from = JobDir {
            path: self
                .sweep
                .map_or_else(PathBuf::new, |s| s.jobs().join(&parent.folder)),
        };
        for (stem, columns, _) in parent.sim.pending_rows() {
            let n = streamed_rows(&parent.streamed, stem);
            let table = table_path(&from, stem);
            let rows = if n == 0 {
                Vec::new()
            } else {
                match self.writer.read_rows(&table, columns) {
                    Ok(rows) if rows.len() as u64 >= n => rows[..n as usize].to_vec(),
                    Ok(rows) => {
                        return Ok(Err(format!(
                            "{} has {} rows, its extension state needs {n}",
                            table.display(),
                            rows.len()
                        )))
                    }
                    Err(e) => return Ok(Err(format!("{}: {e}", table.display()))),
                }
            };
            let path = stream_path(&self.dir, stem);
            let total = durian_contract::rows::append(&path, columns.len(), &rows)
                .map_err(|e| SweepError::io(&path, e))?;
            set_streamed(&mut self.streamed, stem, total);
        }
        Ok(Ok(()))
    }
}
