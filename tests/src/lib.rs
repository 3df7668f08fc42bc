//! Shared helpers for the workspace tests (analytic formulas and small scenes).
//!
//! * [`analytic`]: closed-form oracles from the physics reference
//!   (`/work/shared/reference/dem-physics.md`), independent of `dem-core`.
//! * [`scenes`]: a Rust builder for small scenes (one or two spheres, frozen
//!   supports) and a recorder of two-body impacts.

// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod analytic;
pub mod scenes;

pub use analytic::*;
pub use scenes::*;
pub mod bonds;
pub mod geometry;
