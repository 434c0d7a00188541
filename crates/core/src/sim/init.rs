//! Starting a job: a random start relaxed to a mechanical state, or a configuration; the
//! state and workspace of a new [`Simulation`].

use super::*;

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
                let r = (0..n)
                    .map(|i| {
                        if i < scene.n_small {
                            scene.r_small
                        } else {
                            scene.r_large
                        }
                    })
                    .collect();
                (LeesEdwardsBox::new(scene.lx, scene.ly), x, y, r)
            }
            Init::File(path) => {
                let c = Configuration::load(Path::new(path))?;
                let mut bx = LeesEdwardsBox::new(c.lx, c.ly);
                bx.offset = crate::geometry::wrap(c.offset, c.ly);
                (bx, c.x, c.y, c.r)
            }
        };
        let mut sim = Self::with_state(scene, bx, x, y, r)?;
        for i in 0..n {
            let (xi, yi) = (&mut sim.x[i], &mut sim.y[i]);
            sim.bx.wrap_position(xi, yi);
        }
        if matches!(scene.scene.init, Init::Random) {
            sim.relax_start();
        }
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
        let mut bx = LeesEdwardsBox::new(config.lx, config.ly);
        bx.offset = crate::geometry::wrap(config.offset, config.ly);
        let mut sim = Self::with_state(
            &resolved,
            bx,
            config.x.clone(),
            config.y.clone(),
            config.r.clone(),
        )?;
        for i in 0..sim.x.len() {
            let (xi, yi) = (&mut sim.x[i], &mut sim.y[i]);
            sim.bx.wrap_position(xi, yi);
        }
        Ok(sim)
    }

    pub(super) fn with_state(
        scene: &ResolvedScene,
        bx: LeesEdwardsBox,
        x: Vec<f64>,
        y: Vec<f64>,
        r: Vec<f64>,
    ) -> Result<Simulation, SimError> {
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
            adaptive: s
                .integrator
                .is_adaptive()
                .then(|| AdaptiveState::new(scene.dt.min(s.adaptive_dt_max()))),
            work: None,
            rkc: None,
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
