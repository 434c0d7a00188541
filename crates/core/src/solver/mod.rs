//! Stage 3, the velocity solve: the overdamped force balance Cᵀ(Fᵉ − b·C·V) = 0 (thesis Eq. 2.6).
//!
//! Written for the non-affine velocity u = v − (0, γ̇x), the Lees–Edwards terms become a
//! right-hand side and the x and y systems share one matrix A = b·L + ε·b·I (L the contact-graph
//! Laplacian). ε gives every floating cluster and rattler the mean affine velocity of its
//! members instead of a singular direction. The linearly implicit integrator adds Δt·k·n nᵀ per
//! contact, coupling x and y (block size 2).
//!
//! Solvers (chosen by the scene):
//! - **direct**: a faer supernodal Cholesky of A on the Verlet pattern (nested-dissection
//!   order), kept exact from step to step by rank-one up/downdates of the factor for the
//!   contacts that appeared or vanished (each change is a term ±b·(eᵢ − eⱼ)(eᵢ − eⱼ)ᵀ, and the
//!   pattern already holds every Verlet pair). A step whose updates would cost more than a
//!   factorization refactorizes instead. Every solution is checked against the force balance;
//!   a residual above [`DIRECT_RESIDUAL_MAX`] refactorizes.
//! - **cg**: conjugate gradient warm-started from the previous velocities and preconditioned
//!   by a stale factor, refreshed when iterations stop being cheap.
//!
//! Refactorization also happens on a fixed step schedule (see `Simulation`), which is what makes
//! a resumed run bit-identical: solver state is a function of the checkpointed state.

pub mod factor;
pub mod order_quality;
mod ordering;

use crate::contacts::Contacts;
use crate::neighbours::VerletList;
use crate::scene::SolverKind;
use factor::{Factor, FactorError};
use serde::{Deserialize, Serialize};

/// Largest relative force-balance residual a direct solve may leave before it refactorizes.
pub const DIRECT_RESIDUAL_MAX: f64 = 1e-9;
/// Most right-hand-side columns one solve takes (sizes the solve scratch): the x and y systems.
pub const SOLVE_RHS_MAX: usize = 2;
/// Cost of a factorization flop relative to an update flop, for choosing between updating
/// and refactorizing.
const FACTOR_FLOP_WEIGHT: f64 = 1.0;
/// CG iteration count above which the preconditioning factor is refreshed for the next step.
pub const CG_REFRESH_ITERATIONS: u32 = 12;
/// Hard cap on CG iterations before falling back to a fresh factorization.
pub const CG_MAX_ITERATIONS: u32 = 5000;

/// The linear system of one step, described by the contacts (never assembled for CG).
#[derive(Clone, Copy)]
pub struct System<'a> {
    /// Per-bubble drag on the diagonal (ε·b for Durian, b for mean field).
    pub diag: &'a [f64],
    /// Contacts; `contacts.b` is each contact's drag.
    pub contacts: &'a Contacts,
    /// Per-contact normal stiffness Δt·k (empty: uncoupled scalar system).
    pub stiff: &'a [f64],
}

impl System<'_> {
    fn coupled(&self) -> bool {
        !self.stiff.is_empty()
    }

    /// y = A·u for u in block layout (x-components, then y-components), by contacts.
    pub fn apply(&self, u: &[f64], y: &mut [f64]) {
        let n = self.diag.len();
        let (ux, uy) = u.split_at(n);
        let (yx, yy) = y.split_at_mut(n);
        for i in 0..n {
            yx[i] = self.diag[i] * ux[i];
            yy[i] = self.diag[i] * uy[i];
        }
        let c = self.contacts;
        let coupled = self.coupled();
        for k in 0..c.len() {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            let dx = ux[i] - ux[j];
            let dy = uy[i] - uy[j];
            let mut fx = c.b[k] * dx;
            let mut fy = c.b[k] * dy;
            if coupled {
                let proj = self.stiff[k] * (c.nx[k] * dx + c.ny[k] * dy);
                fx += proj * c.nx[k];
                fy += proj * c.ny[k];
            }
            yx[i] += fx;
            yy[i] += fy;
            yx[j] -= fx;
            yy[j] -= fy;
        }
    }
}

/// What a solver did, accumulated over a run (part of the run summary).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolverStats {
    /// Velocity solves.
    pub solves: u64,
    /// CG iterations in total (CG solver).
    pub cg_iterations: u64,
    /// Most CG iterations in one solve.
    pub cg_iterations_max: u32,
    /// Symbolic analyses (AMD + elimination tree).
    pub analyses: u64,
    /// Numeric Cholesky factorizations.
    pub factorizations: u64,
    /// Rank-one updates and downdates applied to the factor (contacts made or broken).
    #[serde(default)]
    pub factor_updates: u64,
    /// Most rank-one updates in one step.
    #[serde(default)]
    pub factor_updates_max: u32,
    /// Largest relative force-balance residual of any accepted solve.
    pub residual_max: f64,
    /// Times a solve fell back (residual too large, CG stalled).
    pub fallbacks: u64,
    /// Times a factorization met a non-positive pivot and was retried with more regularization.
    pub pivot_fallbacks: u64,
}

/// Outcome of one solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveInfo {
    /// CG iterations (0 for direct).
    pub iterations: u32,
    /// Relative residual ‖b − A·u‖/‖b‖.
    pub residual: f64,
}

/// The velocity solver of one job, with all its scratch sized once.
pub struct VelocitySolver {
    kind: SolverKind,
    tol: f64,
    factor: Factor,
    refresh_next: bool,
    /// Whether the last solve returned without touching the factor (zero right-hand side).
    skipped_last: bool,
    // Contact set the factor currently represents.
    base_i: Vec<u32>,
    base_j: Vec<u32>,
    base_b: Vec<f64>,
    // This step's changes against it: pair and weight.
    chg_i: Vec<u32>,
    chg_j: Vec<u32>,
    chg_s: Vec<f64>,
    /// The step's downdates while the merge runs (appended to the changes after the updates).
    down_i: Vec<u32>,
    down_j: Vec<u32>,
    down_s: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    /// Accumulated statistics.
    pub stats: SolverStats,
}

impl std::fmt::Debug for VelocitySolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VelocitySolver")
            .field("kind", &self.kind)
            .field("stats", &self.stats)
            .finish()
    }
}

impl VelocitySolver {
    /// A solver of the given kind; `coupled` selects the 2N×2N system of the implicit scheme.
    pub fn new(kind: SolverKind, tol: f64, coupled: bool) -> Self {
        VelocitySolver {
            kind,
            tol,
            factor: Factor::new(if coupled { 2 } else { 1 }),
            refresh_next: false,
            skipped_last: false,
            base_i: Vec::new(),
            base_j: Vec::new(),
            base_b: Vec::new(),
            chg_i: Vec::new(),
            chg_j: Vec::new(),
            chg_s: Vec::new(),
            down_i: Vec::new(),
            down_j: Vec::new(),
            down_s: Vec::new(),
            r: Vec::new(),
            z: Vec::new(),
            p: Vec::new(),
            ap: Vec::new(),
            stats: SolverStats::default(),
        }
    }

    /// Forgets the factor: the next solve refactorizes (called on the fixed schedule).
    pub fn reset(&mut self) {
        self.factor.invalidate();
        self.chg_i.clear();
        self.chg_j.clear();
        self.chg_s.clear();
        self.refresh_next = false;
    }

    fn size(&mut self, n: usize) {
        for v in [&mut self.r, &mut self.z, &mut self.p, &mut self.ap] {
            if v.len() != 2 * n {
                v.clear();
                v.resize(2 * n, 0.0);
            }
        }
    }

    fn refactor(&mut self, verlet: &VerletList, sys: &System) -> Result<(), FactorError> {
        let c = sys.contacts;
        // The factor counts its own work since it was built; the run's totals add that work,
        // so totals restored from a checkpoint are not replaced by a fresh factor's count.
        let (analyses, factorizations) = (self.factor.analyses, self.factor.factorizations);
        let result = self.factor.factorize(verlet, sys.diag, c, sys.stiff);
        let result = match result {
            Ok(()) => Ok(()),
            Err(_) => {
                // Rounding can make a nearly singular network lose positivity; more drag on the
                // diagonal gives a factor that is still an excellent preconditioner, and the
                // solve below is then finished by CG to full accuracy.
                self.stats.pivot_fallbacks += 1;
                let bumped: Vec<f64> = sys.diag.iter().map(|d| d * 1e3 + 1e-9).collect();
                self.factor.factorize(verlet, &bumped, c, sys.stiff)
            }
        };
        self.base_i.clone_from(&c.i);
        self.base_j.clone_from(&c.j);
        self.base_b.clone_from(&c.b);
        self.chg_i.clear();
        self.chg_j.clear();
        self.chg_s.clear();
        self.stats.analyses += self.factor.analyses - analyses;
        self.stats.factorizations += self.factor.factorizations - factorizations;
        result
    }

    /// Solves A·u = rhs (block layout, length 2N). `u` holds the previous solution on entry
    /// (the CG warm start) and the new one on return.
    pub fn solve(
        &mut self,
        verlet: &VerletList,
        sys: &System,
        rhs: &[f64],
        u: &mut [f64],
    ) -> Result<SolveInfo, FactorError> {
        let n = sys.diag.len();
        self.size(n);
        self.stats.solves += 1;
        let rhs_norm = sum_squares(rhs).sqrt();
        self.skipped_last = rhs_norm == 0.0;
        if rhs_norm == 0.0 {
            u.fill(0.0);
            return Ok(SolveInfo::default());
        }
        let info = match self.kind {
            SolverKind::Direct if !sys.coupled() => self.solve_updated(verlet, sys, rhs, u)?,
            SolverKind::Direct => {
                self.refactor(verlet, sys)?;
                u.copy_from_slice(rhs);
                self.factor.solve_in_place(u, 1);
                SolveInfo::default()
            }
            SolverKind::Cg => {
                if !self.factor.is_factored() || self.refresh_next {
                    self.refactor(verlet, sys)?;
                    self.refresh_next = false;
                }
                let info = self.pcg(sys, rhs, u, self.tol);
                self.refresh_next = info.iterations > CG_REFRESH_ITERATIONS;
                info
            }
        };
        // Independent check of the force balance, contact by contact.
        let residual = self.residual(sys, rhs, u) / rhs_norm;
        let limit = match self.kind {
            SolverKind::Direct => DIRECT_RESIDUAL_MAX,
            SolverKind::Cg => self.tol * 10.0,
        };
        if residual > limit || !residual.is_finite() {
            self.stats.fallbacks += 1;
            self.refactor(verlet, sys)?;
            // Fresh factor as preconditioner, finished by CG: exact when the factor is.
            let tol = match self.kind {
                SolverKind::Direct => DIRECT_RESIDUAL_MAX * 0.1,
                SolverKind::Cg => self.tol,
            };
            u.copy_from_slice(rhs);
            self.factor
                .solve_in_place(u, if sys.coupled() { 1 } else { 2 });
            let mut info2 = self.pcg(sys, rhs, u, tol);
            info2.iterations += info.iterations;
            info2.residual = self.residual(sys, rhs, u) / rhs_norm;
            self.stats.residual_max = self.stats.residual_max.max(info2.residual);
            return Ok(info2);
        }
        self.stats.residual_max = self.stats.residual_max.max(residual);
        Ok(SolveInfo {
            iterations: info.iterations,
            residual,
        })
    }

    /// Solves with the factor of `sys` (the system of the last [`VelocitySolver::solve`]):
    /// `v` holds the right-hand side on entry, the solution on return. A solve whose
    /// right-hand side vanished factorized nothing; then the factor is made here.
    pub fn solve_with_factor_of(
        &mut self,
        verlet: &VerletList,
        sys: &System,
        v: &mut [f64],
    ) -> Result<(), FactorError> {
        if self.skipped_last || !self.factor.is_factored() {
            self.refactor(verlet, sys)?;
            self.skipped_last = false;
        }
        // The factor's own layout decides: a coupled system without contacts has no stiffness
        // entries but is still factored as 2N unknowns.
        let ncols = if self.factor.block_size() == 2 { 1 } else { 2 };
        self.factor.solve_in_place(v, ncols);
        Ok(())
    }

    /// ‖rhs − A·u‖.
    fn residual(&mut self, sys: &System, rhs: &[f64], u: &[f64]) -> f64 {
        sys.apply(u, &mut self.ap);
        let ap = &self.ap[..rhs.len()];
        let mut acc = [0.0f64; LANES];
        let (head, tail) = rhs.split_at(rhs.len() - rhs.len() % LANES);
        for (r, a) in head.chunks_exact(LANES).zip(ap.chunks_exact(LANES)) {
            for l in 0..LANES {
                let d = r[l] - a[l];
                acc[l] += d * d;
            }
        }
        let mut s: f64 = acc.iter().sum();
        for (r, a) in tail.iter().zip(&ap[head.len()..]) {
            s += (r - a) * (r - a);
        }
        s.sqrt()
    }

    fn precondition(&mut self, coupled: bool) {
        self.z.copy_from_slice(&self.r);
        self.factor
            .solve_in_place(&mut self.z, if coupled { 1 } else { 2 });
    }

    /// Preconditioned CG from the warm start in `u` to relative residual `tol`.
    fn pcg(&mut self, sys: &System, rhs: &[f64], u: &mut [f64], tol: f64) -> SolveInfo {
        let coupled = sys.coupled();
        let target = tol * norm(rhs);
        sys.apply(u, &mut self.ap);
        for k in 0..rhs.len() {
            self.r[k] = rhs[k] - self.ap[k];
        }
        let mut rnorm = norm(&self.r);
        let mut it = 0;
        if rnorm > target {
            self.precondition(coupled);
            self.p.copy_from_slice(&self.z);
            let mut rz = dot(&self.r, &self.z);
            while it < CG_MAX_ITERATIONS {
                it += 1;
                sys.apply(&self.p, &mut self.ap);
                let pap = dot(&self.p, &self.ap);
                if pap <= 0.0 || !pap.is_finite() {
                    break;
                }
                let alpha = rz / pap;
                for k in 0..u.len() {
                    u[k] += alpha * self.p[k];
                    self.r[k] -= alpha * self.ap[k];
                }
                rnorm = norm(&self.r);
                if rnorm <= target {
                    break;
                }
                self.precondition(coupled);
                let rz_new = dot(&self.r, &self.z);
                let beta = rz_new / rz;
                rz = rz_new;
                for k in 0..u.len() {
                    self.p[k] = self.z[k] + beta * self.p[k];
                }
            }
        }
        self.stats.cg_iterations += it as u64;
        self.stats.cg_iterations_max = self.stats.cg_iterations_max.max(it);
        SolveInfo {
            iterations: it,
            residual: rnorm / norm(rhs),
        }
    }

    /// Direct solve of the scalar system by a factor kept current with rank-one up/downdates
    /// for the contacts that appeared or vanished since the last step; refactorized instead
    /// when the updates would cost more than a factorization.
    fn solve_updated(
        &mut self,
        verlet: &VerletList,
        sys: &System,
        rhs: &[f64],
        u: &mut [f64],
    ) -> Result<SolveInfo, FactorError> {
        if !self.factor.is_factored() || !self.update_factor(sys.contacts) {
            self.refactor(verlet, sys)?;
        }
        u.copy_from_slice(rhs);
        self.factor.solve_in_place(u, 2);
        Ok(SolveInfo::default())
    }

    /// Brings the factor from the baseline contact set to the current one by rank-one
    /// up/downdates; false (refactorize) when they would cost more than a factorization, a
    /// changed pair lies outside the factor's structure (possible after a Verlet rebuild), or
    /// a downdate loses positivity.
    fn update_factor(&mut self, c: &Contacts) -> bool {
        // Most steps at low rates change no contact: three comparisons of contiguous memory
        // instead of the merge below, with the same outcome (no change, nothing to do).
        if self.base_i == c.i && self.base_j == c.j && self.base_b == c.b {
            return true;
        }
        self.chg_i.clear();
        self.chg_j.clear();
        self.chg_s.clear();
        self.down_i.clear();
        self.down_j.clear();
        self.down_s.clear();
        // Merge the sorted baseline and current contact lists; each difference is a change.
        let (mut a, mut b) = (0usize, 0usize);
        let (na, nb) = (self.base_i.len(), c.len());
        let (factor_flops, _) = self.factor.flop_estimates();
        let budget = FACTOR_FLOP_WEIGHT * factor_flops;
        let mut flops = 0.0;
        while a < na || b < nb {
            let ka = if a < na {
                (self.base_i[a], self.base_j[a])
            } else {
                (u32::MAX, u32::MAX)
            };
            let kb = if b < nb {
                (c.i[b], c.j[b])
            } else {
                (u32::MAX, u32::MAX)
            };
            let (pair, weight) = if ka == kb {
                let w = c.b[b] - self.base_b[a];
                a += 1;
                b += 1;
                if w == 0.0 {
                    continue;
                }
                (ka, w)
            } else if ka < kb {
                a += 1;
                (ka, -self.base_b[a - 1])
            } else {
                b += 1;
                (kb, c.b[b - 1])
            };
            let (i, j) = (pair.0 as usize, pair.1 as usize);
            flops += self.factor.update_flops(i, j);
            if flops > budget || !self.factor.holds(i, j) {
                return false;
            }
            // Updates before downdates: the matrix never passes through a less positive state
            // than the final one, which keeps the downdates' cancellations small.
            if weight < 0.0 {
                self.down_i.push(pair.0);
                self.down_j.push(pair.1);
                self.down_s.push(weight);
            } else {
                self.chg_i.push(pair.0);
                self.chg_j.push(pair.1);
                self.chg_s.push(weight);
            }
        }
        self.chg_i.extend_from_slice(&self.down_i);
        self.chg_j.extend_from_slice(&self.down_j);
        self.chg_s.extend_from_slice(&self.down_s);
        let m = self.chg_i.len();
        if m == 0 {
            return true;
        }
        if self
            .factor
            .rank_one_updates(&self.chg_i, &self.chg_j, &self.chg_s)
            .is_err()
        {
            return false;
        }
        self.stats.factor_updates_max = self.stats.factor_updates_max.max(m as u32);
        self.stats.factor_updates += m as u64;
        self.base_i.clone_from(&c.i);
        self.base_j.clone_from(&c.j);
        self.base_b.clone_from(&c.b);
        true
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Independent partial sums of the residual check's sums of squares: one running sum is a
/// chain of dependent adds (4 cycles each, 7 % of a low-rate step at N ≈ 1000); eight let
/// the adds overlap. Only the check's own value changes in its last bits (the summary's
/// `residual_max`); CG keeps [`norm`], whose value decides its iterations.
const LANES: usize = 8;

/// Σ aᵢ² in [`LANES`] partial sums.
fn sum_squares(a: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let (head, tail) = a.split_at(a.len() - a.len() % LANES);
    for c in head.chunks_exact(LANES) {
        for l in 0..LANES {
            acc[l] += c[l] * c[l];
        }
    }
    acc.iter().sum::<f64>() + tail.iter().map(|v| v * v).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn updated_solves_match_fresh_ones_and_count_every_change() {
        // Contact sets that change at the first contact, at the last, in runs, and not at
        // all, one after the other: the kept factor must solve as a fresh one does, and the
        // solver must apply exactly one update per contact made or broken.
        let n = 1200;
        let (verlet, all) = factor::tests::random_network(n, 60.0, 0.0, 31);
        let mut rng = SplitMix64::new(32);
        let m = all.len();
        assert!(m > 200, "{m} contacts");
        // Few enough changes per step that none costs more than a factorization.
        let base: Vec<bool> = (0..m).map(|q| q % 7 != 3).collect();
        let toggled = |from: &[bool], at: &[usize]| {
            let mut s = from.to_vec();
            for &q in at {
                s[q] = !s[q];
            }
            s
        };
        let s1 = toggled(&base, &[0]);
        let s2 = toggled(&s1, &[m - 1]);
        let s3 = toggled(&s2, &(40..57).collect::<Vec<_>>());
        let s5 = toggled(&s3, &[1, 100, m - 2]);
        // A change nine contacts before the end, where a merge that steps in runs of eight
        // ends both lists at once.
        let kept5: Vec<usize> = (0..m).filter(|&q| s5[q]).collect();
        let s6 = toggled(&s5, &[kept5[kept5.len() - 9]]);
        let sets = [base.clone(), s1, s2, s3.clone(), s3, s5, s6, base];
        let diag = vec![1e-6; n];
        let rhs: Vec<f64> = (0..2 * n).map(|_| rng.uniform() - 0.5).collect();
        let mut kept = VelocitySolver::new(SolverKind::Direct, 1e-10, false);
        for (k, keep) in sets.iter().enumerate() {
            let c = all.subset(|q| keep[q]);
            let sys = System {
                diag: &diag,
                contacts: &c,
                stiff: &[],
            };
            let before = kept.stats.factor_updates;
            let mut u = vec![0.0; 2 * n];
            kept.solve(&verlet, &sys, &rhs, &mut u).unwrap();
            if k > 0 {
                let changes = sets[k - 1].iter().zip(keep).filter(|(a, b)| a != b).count();
                assert_eq!(
                    kept.stats.factor_updates - before,
                    changes as u64,
                    "set {k}"
                );
            }
            let mut fresh = VelocitySolver::new(SolverKind::Direct, 1e-10, false);
            let mut v = vec![0.0; 2 * n];
            fresh.solve(&verlet, &sys, &rhs, &mut v).unwrap();
            let scale = v.iter().fold(0.0f64, |a, w| a.max(w.abs()));
            let err = u
                .iter()
                .zip(&v)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
            assert!(err <= 1e-8 * scale, "set {k}: {err:e} against {scale:e}");
        }
        assert_eq!(
            kept.stats.factorizations, 1,
            "every later set was an update"
        );
    }
}
