//! Durian's bubble model of 2D foams and emulsions near jamming, one job at a time.
//!
//! Physics from chapter 2 of E. Woldhuis, *Foam Rheology Near the Jamming Transition* (Leiden
//! 2013): bidisperse discs (radii 1 : 1.4) with harmonic contact forces k·δ, overdamped, driven
//! by Lees–Edwards shear at fixed φ and γ̇ (flow along y, gradient along x). Dissipation is the
//! full Durian drag −b·Δv across every contact (one sparse solve per step) or the mean-field drag
//! −b(v − v_affine).
//!
//! The step is split by stage, one module each, in the order a step runs them:
//! [`neighbours`] (Verlet list, cell list with Lees–Edwards images) → [`contacts`] (overlaps and
//! elastic forces) → [`solver`] (velocity solve: faer Cholesky kept current by rank-one updates, or
//! preconditioned CG) → [`measure`] (Born–Huang stresses, contact numbers) → integration in
//! [`sim`]. [`scene`] parses and validates what a job simulates; [`config`] reads and writes
//! configuration files.
//!
//! ```no_run
//! use durian_core::{Scene, Simulation};
//! let scene = Scene { phi: 0.87, shear_rate: 1e-3, strain: 1.0, box_size: 20.0, ..Scene::default() };
//! let mut sim = Simulation::new(&scene.resolve()?)?;
//! sim.run()?;
//! println!("{} samples, mean sxy_e = {}", sim.samples().len(),
//!     sim.samples().iter().map(|s| s.sigma_e[1]).sum::<f64>() / sim.samples().len() as f64);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! This crate never spawns threads: one job runs on one thread, deterministically; parallelism
//! is across jobs (crate `durian-sweep`).
#![warn(missing_docs)]
// Structs of arrays are walked by index in lockstep; iterator zips of five slices read worse.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod contacts;
pub mod geometry;
pub mod input;
pub mod measure;
pub mod neighbours;
pub mod observe;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod simd;
pub mod solver;

pub use config::{write_atomic, Configuration};
pub use measure::{Column, Sample};
pub use scene::{Dissipation, Integrator, ResolvedScene, Scene, SceneError, SolverKind};
pub use sim::{Checkpoint, Observers, Progress, SimError, Simulation, Summary, EPOCH};
