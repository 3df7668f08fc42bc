//! Elastic normal force models.
pub mod hertz;
