//! Starting a job: a random start relaxed to a mechanical state, or a configuration; the
//! state and workspace of a new [`Simulation`].

use super::*;

/// Bubbles from which a random start is numbered in space ([`number_in_space`]). Below it the
/// arrays fit in the L2 cache whatever the order, and the start keeps the numbering (and so
/// the bits) of earlier versions.
pub const SPATIAL_ORDER_FROM: usize = 5000;

/// Renumbers bubbles strip by strip along the gradient direction x (strips `width` wide), by y
/// within a strip; returns the order taken (new index k holds old bubble `order[k]`).
///
/// Why: contact detection and the force scatter read every neighbour's position and radius;
/// with random numbering at N = 10⁵ each read is a cache miss. Strips of x keep neighbours
/// within a few strips' worth of indices, and stay so under shear: the affine flow is along
/// y, which moves a strip's bubbles along the strip and no bubble to another strip, so only
/// the slow non-affine diffusion in x erodes the order. Deterministic: ties break on the
/// original index.
pub fn number_in_space(x: &mut [f64], y: &mut [f64], r: &mut [f64], width: f64) -> Vec<u32> {
    let n = x.len();
    let strip = |i: usize| (x[i] / width).floor() as i64;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        strip(a)
            .cmp(&strip(b))
            .then(y[a].total_cmp(&y[b]))
            .then(a.cmp(&b))
    });
    let take = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let (nx, ny, nr) = (take(x), take(y), take(r));
    x.copy_from_slice(&nx);
    y.copy_from_slice(&ny);
    r.copy_from_slice(&nr);
    order.into_iter().map(|i| i as u32).collect()
}

impl Simulation {
    /// A new job at step 0: a random start (relaxed) or the configuration file of the scene.
    pub fn new(scene: &ResolvedScene) -> Result<Simulation, SimError> {
        let n = scene.n();
        let (bx, x, y, r) = match &scene.scene.init {
            Init::Random => {
                let mut rng = SplitMix64::new(scene.scene.seed);
                let mut x = Vec::with_capacity(n);
                let mut y = Vec::with_capacity(n);
                for _ in 0..n {
                    x.push(rng.uniform() * scene.lx);
                    y.push(rng.uniform() * scene.ly);
                }
                let mut r: Vec<f64> = (0..n)
                    .map(|i| {
                        if i < scene.n_small {
                            scene.r_small
                        } else {
                            scene.r_large
                        }
                    })
                    .collect();
                if n >= SPATIAL_ORDER_FROM {
                    number_in_space(&mut x, &mut y, &mut r, 2.0 * scene.r_large);
                }
                (LeesEdwardsBox::new(scene.lx, scene.ly), x, y, r)
            }
            Init::File(path) => {
                let c = Configuration::load(Path::new(path))?;
                return Self::from_file_state(scene, &c);
            }
        };
        let mut sim = Self::with_state(scene, bx, x, y, r)?;
        for i in 0..n {
            let (xi, yi) = (&mut sim.x[i], &mut sim.y[i]);
            sim.bx.wrap_position(xi, yi);
        }
        sim.relax_start();
        Ok(sim)
    }

    /// A job at step 0 from configuration `c` under `scene`: positions wrapped into the box
    /// and, from [`SPATIAL_ORDER_FROM`] bubbles, numbered in space as a random start is, with
    /// the file's numbering kept in [`Simulation::order`] for everything written out.
    fn from_file_state(scene: &ResolvedScene, c: &Configuration) -> Result<Simulation, SimError> {
        let mut bx = LeesEdwardsBox::new(c.lx, c.ly);
        bx.offset = crate::geometry::wrap(c.offset, c.ly);
        let (mut x, mut y, mut r) = (c.x.clone(), c.y.clone(), c.r.clone());
        for (xi, yi) in x.iter_mut().zip(&mut y) {
            bx.wrap_position(xi, yi);
        }
        let order = if x.len() >= SPATIAL_ORDER_FROM {
            let widest = r.iter().cloned().fold(0.0, f64::max);
            number_in_space(&mut x, &mut y, &mut r, 2.0 * widest)
        } else {
            Vec::new()
        };
        let mut sim = Self::with_state(scene, bx, x, y, r)?;
        sim.order = order;
        Ok(sim)
    }

    /// A job starting from `config` (bubbles, radii, box, offset); the scene's `n`, `phi` and
    /// box are replaced by the configuration's.
    pub fn from_configuration(
        scene: &Scene,
        config: &Configuration,
    ) -> Result<Simulation, SimError> {
        config.validate()?;
        let mut s = scene.clone();
        s.phi = config.phi();
        s.n = Some(config.x.len() as u64);
        s.init = Init::Random;
        // The file fixes box and radii; the scene's own box rules (from φ, N, small_fraction)
        // would judge a box the run never uses.
        s.validate()?;
        let r_small = 1.0;
        let n_small = config
            .r
            .iter()
            .filter(|r| (**r - r_small).abs() < 1e-12)
            .count();
        s.make_defaults_explicit();
        let dt = s.time_step();
        let resolved = ResolvedScene {
            scene: s,
            n_small,
            n_large: config.r.len() - n_small,
            lx: config.lx,
            ly: config.ly,
            r_small,
            r_large: config.r.iter().cloned().fold(r_small, f64::max),
            dt,
        };
        Self::from_file_state(&resolved, config)
    }

    pub(super) fn with_state(
        scene: &ResolvedScene,
        bx: LeesEdwardsBox,
        x: Vec<f64>,
        y: Vec<f64>,
        r: Vec<f64>,
    ) -> Result<Simulation, SimError> {
        // Before any array the scene sizes: a resolved scene built without `resolve` (a
        // configuration's) is held to the same memory limit.
        scene.check_memory()?;
        let n = x.len();
        let s = &scene.scene;
        let coupled = s.integrator == Integrator::Implicit;
        let diag_value = match s.dissipation {
            Dissipation::Durian | Dissipation::Overlap => s.epsilon * s.b,
            Dissipation::MeanField => s.b,
        };
        Ok(Simulation {
            canonical: scene.canonical_json(),
            scene: scene.clone(),
            bx,
            x,
            y,
            r,
            u: vec![0.0; 2 * n],
            step: 0,
            next_sample: 0,
            samples: Vec::new(),
            wall_seconds: 0.0,
            prep_steps: 0,
            timings: Timings::default(),
            observers: Observers {
                corr: s
                    .corr_every
                    .map(|_| Correlation::new(s.corr_lane_width, s.corr_bin, bx.ly)),
                dv: s
                    .dv_every
                    .map(|_| DvHistogram::new(s.dv_min, s.dv_max, s.dv_bins_per_decade)),
                ..Observers::default()
            },
            verlet: VerletList::new(),
            contacts: Contacts::default(),
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            rhs: vec![0.0; 2 * n],
            diag: vec![diag_value; n],
            stiff: Vec::new(),
            count: vec![0; n],
            alive: vec![true; n],
            solver: VelocitySolver::new(s.solver, s.cg_tol.unwrap_or(1e-10), coupled),
            last_solve: SolveInfo::default(),
            integration: match s.integrator {
                Integrator::AdaptiveImplicit => Integration::Implicit(
                    AdaptiveState::new(scene.dt.min(s.adaptive_dt_max())),
                    None,
                ),
                Integrator::Rkc => {
                    Integration::Rkc(AdaptiveState::new(scene.dt.min(s.adaptive_dt_max())), None)
                }
                _ => Integration::Fixed,
            },
            order: Vec::new(),
            energy: Some(energy::EnergyState::new()),
        })
    }

    /// Steepest descent with mean-field drag (no shear) until the random start's huge overlaps
    /// are gone: the energy stops falling by more than 1e-6 per step relative.
    pub(super) fn relax_start(&mut self) {
        let s = &self.scene.scene;
        let (k, b, skin) = (s.k, s.b, s.skin);
        // Stable for mean field (stiffness up to ~2zk against b); the random start is far
        // denser locally, so start smaller.
        let dt = 0.05 * b / k;
        let mut e_prev = f64::INFINITY;
        for it in 0..PREP_STEPS_MAX {
            if self.verlet.needs_rebuild(self.x.len()) {
                self.verlet
                    .rebuild(&self.bx, &self.x, &self.y, &self.r, skin);
            }
            find_contacts(
                &self.bx,
                &self.x,
                &self.y,
                &self.r,
                k,
                |_| 0.0,
                &self.verlet,
                &mut self.contacts,
                &mut self.fx,
                &mut self.fy,
            );
            let e: f64 = self.contacts.delta.iter().map(|d| 0.5 * k * d * d).sum();
            self.prep_steps = it + 1;
            if e == 0.0 || (e_prev - e) < 1e-6 * e {
                break;
            }
            e_prev = e;
            let n = self.x.len();
            for i in 0..n {
                self.u[i] = self.fx[i] / b;
                self.u[n + i] = self.fy[i] / b;
            }
            self.advance_positions(dt, 0.0);
        }
        self.u.fill(0.0);
        self.verlet = VerletList::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbering_in_space_permutes_bubbles_into_strips() {
        let mut rng = SplitMix64::new(3);
        let n = 2000;
        let mut x: Vec<f64> = (0..n).map(|_| rng.uniform() * 60.0).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.uniform() * 60.0).collect();
        let mut r: Vec<f64> = (0..n).map(|i| if i < n / 2 { 1.0 } else { 1.4 }).collect();
        let key = |x: &[f64], y: &[f64], r: &[f64]| {
            let mut k: Vec<[u64; 3]> = (0..x.len())
                .map(|i| [x[i].to_bits(), y[i].to_bits(), r[i].to_bits()])
                .collect();
            k.sort_unstable();
            k
        };
        let before = key(&x, &y, &r);
        number_in_space(&mut x, &mut y, &mut r, 2.8);
        // The same bubbles (each keeps its position and radius), in strip-then-y order.
        assert_eq!(key(&x, &y, &r), before);
        for i in 1..n {
            let (s0, s1) = ((x[i - 1] / 2.8).floor(), (x[i] / 2.8).floor());
            assert!(
                s0 < s1 || (s0 == s1 && y[i - 1] <= y[i]),
                "bubble {i} out of order"
            );
        }
    }
}
