//! Selecting jobs of a plan: `--job` by name, id or folder, and `--shard i/n`, shards balanced
//! by planned cost so every array task of a SLURM script gets a fair share.

use crate::error::SweepError;
use crate::grid::{Job, Plan};

impl Plan {
    /// The jobs a `--shard i/n` and `--job` selection keeps, in plan order.
    pub fn select(
        &self,
        shard: Option<Shard>,
        selectors: &[String],
    ) -> Result<Vec<&Job>, SweepError> {
        for s in selectors {
            if !self.jobs.iter().any(|j| j.matches(s)) {
                return Err(SweepError::Usage(format!(
                    "no job of sweep `{}` is named `{s}` (give a name, an id or a folder name; \
                     `durian sweep status` lists them)",
                    self.sweep
                )));
            }
        }
        let owner = shard.map(|s| self.shard_owners(s.count));
        Ok(self
            .jobs
            .iter()
            .enumerate()
            .filter(|(i, _)| shard.is_none_or(|s| owner.as_ref().is_some_and(|o| o[*i] == s.index)))
            .filter(|(_, j)| selectors.is_empty() || selectors.iter().any(|s| j.matches(s)))
            .map(|(_, j)| j)
            .collect())
    }

    /// The shard (in `0..count`) of every job, balanced by planned cost: jobs in decreasing
    /// [`Job::planned_cost`] (plan order among equals) each go to the shard with the least cost
    /// so far (the lowest index among equals), i.e. longest-processing-time-first. A function
    /// of the plan alone, so every array task and every requeue computes the same split.
    pub fn shard_owners(&self, count: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.jobs.len()).collect();
        order.sort_by(|&a, &b| {
            self.jobs[b]
                .planned_cost()
                .total_cmp(&self.jobs[a].planned_cost())
                .then(a.cmp(&b))
        });
        let mut load = vec![0.0f64; count.max(1)];
        let mut owner = vec![0; self.jobs.len()];
        for i in order {
            let (k, _) = load
                .iter()
                .enumerate()
                .min_by(|x, y| x.1.total_cmp(y.1).then(x.0.cmp(&y.0)))
                .expect("at least one shard");
            owner[i] = k;
            load[k] += self.jobs[i].planned_cost();
        }
        owner
    }
}

/// `--shard i/n`: this process takes shard `i` of `n` (0-based, so SLURM's
/// `$SLURM_ARRAY_TASK_ID` with `--array=0-(n-1)` fits directly); [`Plan::shard_owners`] splits
/// the plan so that the shards' planned costs are as equal as longest-first allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, in `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = || {
            SweepError::Usage(format!(
                "--shard `{s}`: expected i/n with 0 ≤ i < n, e.g. 0/4"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::tests::{plan, SMALL};

    #[test]
    fn shards_partition_the_plan() {
        let p = plan(&format!("{SMALL}[axes]\nseed = {{ from = 1, to = 10 }}\n"));
        let mut all: Vec<String> = (0..3)
            .flat_map(|i| {
                p.select(Some(Shard { index: i, count: 3 }), &[])
                    .unwrap()
                    .into_iter()
                    .map(|j| j.id.clone())
                    .collect::<Vec<_>>()
            })
            .collect();
        all.sort();
        let mut want: Vec<String> = p.jobs.iter().map(|j| j.id.clone()).collect();
        want.sort();
        assert_eq!(all, want);
        assert!("3/3".parse::<Shard>().is_err());

        // Balanced by cost: the fig2_4 shape (one axis of rates over five decades) split in
        // 4 leaves no shard with more than the largest job plus the mean.
        let p = plan(&format!(
            "{SMALL}[axes]\nshear_rate = {{ from = 1e-6, to = 1e-1, per_decade = 2 }}\nseed = [1, 2, 3]\n"
        ));
        let owners = p.shard_owners(4);
        let mut load = [0.0f64; 4];
        for (j, o) in p.jobs.iter().zip(&owners) {
            load[*o] += j.planned_cost();
        }
        let total: f64 = load.iter().sum();
        let largest = p.jobs.iter().map(Job::planned_cost).fold(0.0, f64::max);
        let max = load.iter().cloned().fold(0.0, f64::max);
        assert!(max <= total / 4.0 + largest, "{load:?}");
        // The three γ̇ = 1e-6 jobs, the longest, land on three different shards.
        let slow: Vec<usize> = p
            .jobs
            .iter()
            .zip(&owners)
            .filter(|(j, _)| j.total_steps == p.jobs.iter().map(|j| j.total_steps).max().unwrap())
            .map(|(_, o)| *o)
            .collect();
        assert_eq!(slow.len(), 3);
        assert!(
            slow[0] != slow[1] && slow[1] != slow[2] && slow[0] != slow[2],
            "{slow:?}"
        );
        assert_eq!(owners, p.shard_owners(4), "deterministic");
        assert!("1/0".parse::<Shard>().is_err());
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
    }
}
