//! # dem-geometry
//!
//! Walls for `dem-core`, as one [`dem_core::ForceProvider`] ([`Walls`]): infinite planes,
//! finite boxes, cylinders (open tubes, contact inside or outside, analytic or
//! tessellated), triangle meshes from STL (ASCII and binary) or OBJ in metres, centimetres
//! or millimetres. Walls move (fixed, constant velocity, piecewise-linear schedules of
//! velocity or displacement, rotation about an axis, a force-controlled servo platen),
//! carry load cells (force and torque every step, samples to CSV), and are drawn as VTK
//! triangle surfaces in the same `.pvd` series as the particles.
//!
//! Particle-wall contacts use parry's point projection on triangles (with the feature the
//! point lands on) and run through the same contact law as particle pairs, so every
//! effect (friction, rolling, cohesion) acts against walls. See [`mesh`] for the rule
//! that gives one contact per flat or convex region, and [`walls`] for the history and
//! determinism conventions. This is the only crate of the workspace that uses parry.
//!
//! Moduli: by default a wall's own material enters the pair like a second body
//! (`PairProperties::new(particle, wall, interaction, true)`: 1/E* = (1 - nu_p^2)/E_p +
//! (1 - nu_w^2)/E_w); `rigid = true` drops the wall term (E* = E_p/(1 - nu_p^2),
//! G* = G_p/(2 - nu_p)), as the Chung & Ooi rigid-plane tests assume. Every wall material
//! needs an `[[interaction]]` with each particle material (restitution, static and rolling
//! friction: e.g. the study's Q235 steel against straw, 0.487 / 0.768 / 0.00321); a missing
//! one is an error naming the pair. Use one [`Walls`] per simulation (its VTK part is `walls`).
//!
//! A walls file (`Walls::from_toml`):
//!
//! ```toml
//! [[wall]]
//! name = "floor"
//! material = "q235"
//! shape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0], size = 0.2 } }
//! [[wall]]
//! name = "tube"
//! material = "q235"
//! shape = { cylinder = { point = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], radius = 0.02, length = 0.1, inside = true } }
//! motion = { schedule = { times = [0.0, 0.2, 1.2], displacements = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.02]] } }
//! [[wall]]
//! name = "platen"
//! material = "q235"
//! shape = { mesh = { file = "platen.stl", units = "mm" } }
//! motion = { servo = { direction = [0.0, 0.0, -1.0], target_force = 50.0, gain = 1e-4, max_speed = 0.01 } }
//! [load_cells]
//! every = 100
//! ```
//!
//! ```
//! use dem_core::{EffectRegistry, Scene, Simulation};
//! use dem_geometry::Walls;
//! // A steel ball dropped on a Q235 steel floor bounces back with e = 0.5.
//! let scene = Scene::from_toml(r#"
//!     gravity = [0.0, 0.0, 0.0]
//!     [domain]
//!     lo = [-0.05, -0.05, -0.01]
//!     hi = [0.05, 0.05, 0.05]
//!     [run]
//!     dt = 2e-7
//!     threads = 1
//!     [[material]]
//!     name = "steel"
//!     shear_modulus = 8.23e10
//!     poisson = 0.288
//!     density = 7860.0
//!     [[particle_type]]
//!     name = "ball"
//!     material = "steel"
//!     [[interaction]]
//!     materials = ["steel", "steel"]
//!     restitution = 0.5
//!     static_friction = 0.3
//!     [[particles]]
//!     kind = "list"
//!     type = "ball"
//!     radius = 0.005
//!     positions = [[0.0, 0.0, 0.0051]]
//!     velocities = [[0.0, 0.0, -1.0]]
//! "#).unwrap();
//! let registry = EffectRegistry::with_core();
//! let mut sim = Simulation::from_scene(&scene, &registry).unwrap();
//! let walls = Walls::from_toml(r#"
//!     [[wall]]
//!     name = "floor"
//!     material = "steel"
//!     shape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] } }
//! "#, &sim, &registry, std::path::Path::new(".")).unwrap();
//! let handle = walls.handle();
//! sim.add_provider(Box::new(walls)).unwrap();
//! sim.run_steps(1000).unwrap();
//! assert!((sim.particles().vel[0].z - 0.5).abs() < 2e-3);
//! assert_eq!(handle.load("floor").unwrap().contacts, 0);
//! ```
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

pub mod bench;
pub mod error;
pub mod mesh;
pub mod motion;
pub mod section;
pub mod walls;

pub use error::GeometryError;
pub use mesh::{Feature, Touch, TriMesh, Units};
pub use motion::{Motion, Pose};
pub use section::{WallsSection, register};
pub use walls::{LoadCell, LoadSample, Shape, Wall, WallSpec, Walls, WallsHandle, WallsSpec};
