//! Shared helpers for the workspace tests (analytic formulas and small scenes).
//!
//! * [`analytic`]: closed-form oracles from the physics reference
//!   (`/work/shared/reference/dem-physics.md`), independent of `dem-core`.
//! * [`scenes`]: a Rust builder for small scenes (one or two spheres, frozen
//!   supports) and a recorder of two-body impacts.

pub mod analytic;
pub mod scenes;

pub use analytic::*;
pub use scenes::*;
pub mod bonds;
pub mod geometry;
