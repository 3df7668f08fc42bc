//! # dem-bonds
//!
//! The bonded-particle model of the study (its Section 3.2, Eq. 1): the EDEM bonding
//! model, itself the parallel bond of Potyondy and Cundall (2004), for dem-core.
//! Formulas and verification cases: `shared/reference/dem-physics.md`, section 4.
//!
//! * [`BondTable`]: bond types per pair of particle types, grouped (the study's groups
//!   A-D, 57 types), read from TOML in the format of `shared/data/seed-tables.toml`,
//!   with the table's +- spreads.
//! * [`BondSet`]: bonds made at set-up between neighbours closer than a gap, the
//!   incremental force law with objective rotation of the stored loads, breakage in
//!   tension or shear with an event log, optional damping, the time-step limit, the
//!   energy budget, VTK line cells for ParaView and checkpoints. It is a
//!   [`dem_core::ForceProvider`]; [`SharedBonds`] lets the owner read it during a run.
//! * [`RadialScale`]: bond strength and stiffness falling off toward the axis of a
//!   cylindrical body (the stem's wetter centre), applied per bond at set-up with
//!   [`BondSet::apply_radial_scale`].
//!
//! ```
//! use dem_bonds::{BondOptions, BondParams, BondTable, SharedBonds};
//! use dem_core::{EffectRegistry, Scene, Simulation};
//! // Two steel beads 2 mm apart, bonded (the worked example of physics reference 4.4),
//! // pulled apart at 1 mm/s.
//! let scene = Scene::from_toml(r#"
//!     gravity = [0.0, 0.0, 0.0]
//!     [domain]
//!     lo = [-0.01, -0.01, -0.01]
//!     hi = [0.01, 0.01, 0.01]
//!     [run]
//!     dt = 1e-8
//!     [[material]]
//!     name = "steel"
//!     youngs_modulus = 1e6
//!     poisson = 0.3
//!     density = 7800.0
//!     [[particle_type]]
//!     name = "S"
//!     material = "steel"
//!     [[interaction]]
//!     materials = ["steel", "steel"]
//!     restitution = 0.5
//!     static_friction = 0.3
//!     [[particles]]
//!     kind = "list"
//!     type = "S"
//!     radius = 1e-3
//!     positions = [[-1e-3, 0.0, 0.0], [1e-3, 0.0, 0.0]]
//!     velocities = [[-5e-4, 0.0, 0.0], [5e-4, 0.0, 0.0]]
//! "#).unwrap();
//! let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
//! let params = BondParams { sn: 5e13, st: 5e13 / 2.6, sigma_c: 1e7, tau_c: 1e7, radius: 1e-3 };
//! let table = BondTable::single("A", "S-S", params);
//! let options = BondOptions { print_summary: false, ..Default::default() };
//! let bonds = SharedBonds::new(dem_bonds::BondSet::create(&sim, &table, &options).unwrap());
//! assert_eq!(bonds.lock().len(), 1);
//! sim.add_provider(bonds.provider()).unwrap();
//! sim.run_steps(10).unwrap();
//! // In tension: F_n < 0 (compression positive), and the bond pulls the beads back.
//! let load = bonds.lock().load(0, sim.particles());
//! assert!(load.normal_force < 0.0 && load.normal_stress > 0.0);
//! ```
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

mod error;
pub mod radial;
pub mod section;
mod set;
mod shared;
mod table;

pub use error::BondError;
pub use radial::RadialScale;
pub use section::{BondsSection, BondsSpec, register};
pub use set::{BondBroken, BondLoad, BondOptions, BondSet, BondSummary, BreakMode};
pub use shared::SharedBonds;
pub use table::{BondEntry, BondParams, BondSpread, BondTable, BondType, BreakLoads};
