//! Tangential force models.
pub mod mindlin;
