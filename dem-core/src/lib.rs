//! # dem-core
//!
//! The engine of the workspace: particles (structure of arrays, stable ids),
//! materials and pair tables, a contact pipeline of composable effects
//! (Hertz normal, restitution damping, Mindlin tangential, rolling resistance),
//! linked-cell + Verlet neighbour search, velocity-Verlet integration, an energy
//! budget, checkpoints and VTK output for ParaView.
//!
//! ```
//! use dem_core::{EffectRegistry, Scene, Simulation};
//! // Two glass beads approaching head-on: they collide and separate.
//! let scene = Scene::from_toml(r#"
//!     gravity = [0.0, 0.0, 0.0]
//!     [domain]
//!     lo = [-0.1, -0.1, -0.1]
//!     hi = [0.1, 0.1, 0.1]
//!     [run]
//!     dt = 2e-7
//!     [[material]]
//!     name = "glass"
//!     youngs_modulus = 4.8e10
//!     poisson = 0.2
//!     density = 2800.0
//!     [[particle_type]]
//!     name = "bead"
//!     material = "glass"
//!     [[interaction]]
//!     materials = ["glass", "glass"]
//!     restitution = 0.5
//!     static_friction = 0.3
//!     [[particles]]
//!     kind = "list"
//!     type = "bead"
//!     radius = 0.01
//!     positions = [[-0.0101, 0.0, 0.0], [0.0101, 0.0, 0.0]]
//!     velocities = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
//! "#).unwrap();
//! let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
//! sim.run_steps(2000).unwrap();
//! let v = sim.particles().vel[sim.index_of(0).unwrap()].x;
//! assert!((v + 0.5).abs() < 1e-3); // rebounds with e = 0.5
//! ```
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

mod awake;
pub mod bench_scenes;
pub mod builder;
pub mod cache;
pub mod checkpoint_format;
pub mod contact;
pub mod domain;
pub mod energy;
pub mod error;
pub mod impact;
mod integrate;
pub mod jobs;
pub mod material;
pub mod math;
pub mod memory;
pub mod model;
pub mod neighbour;
pub mod output;
mod pair_pass;
pub mod particles;
pub mod provider;
pub mod region;
pub mod rng;
pub mod scene;
pub mod simulation;
pub mod snapshot;
pub mod stage;
pub mod timestep;

pub use contact::{ContactEffect, ContactKinematics, ContactLaw, ContactLoad, EffectFactory, EffectRegistry, LawSpec, Stage};
pub use domain::Domain;
pub use energy::EnergyBudget;
pub use error::{ConfigError, RunError};
pub use material::{Interaction, Material, MaterialTable, PairProperties};
pub use math::Vec3;
pub use particles::{NewParticle, ParticleId, ParticleType, Particles};
pub use provider::{ForceProvider, ProviderEnergy, StepContext};
pub use scene::Scene;
pub use simulation::{RunSummary, Simulation};
pub use snapshot::Snapshot;
