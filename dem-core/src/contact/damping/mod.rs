//! Damping models.
pub mod restitution;
