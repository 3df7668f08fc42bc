//! # dem-core
//!
//! The engine of the workspace: particles (structure of arrays, stable ids),
//! materials and pair tables, a contact pipeline of composable effects
//! (Hertz normal, restitution damping, Mindlin tangential, rolling resistance),
//! linked-cell + Verlet neighbour search, velocity-Verlet integration, energy
//! budget, checkpoints and VTK output for ParaView.
#![warn(missing_docs)]

pub mod output;
pub mod snapshot;

pub use snapshot::Snapshot;
