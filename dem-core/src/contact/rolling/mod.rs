//! Rolling resistance models (Ai et al. 2011 classification).
pub mod constant_torque;
pub mod epsd2;
