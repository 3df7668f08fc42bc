//! The contact pipeline: kinematics computed once per contact, then a chain of
//! composable effects by stage (normal, damping, cohesion, tangential, rolling,
//! twisting) that accumulate a [`ContactLoad`].
//!
//! Adding an effect touches one file (the effect, its parameters and
//! [`EffectFactory`] impl) plus one registration line (`r.add::<MyEffect>()`; for a
//! core-stage effect with a lane form, its entry in `lane_effects!` below, which also
//! compiles the batch kernel for it).

pub mod batch;
pub mod damping;
mod effect;
mod kinematics;
pub mod lane;
mod law;
mod load;
pub mod normal;
mod registry;
pub mod rolling;
pub mod tangential;

pub use effect::{ContactEffect, EffectFactory, ParamInfo, Stage};
pub use kinematics::ContactKinematics;
pub use law::{ContactLaw, LawSpec};
pub use load::ContactLoad;
pub use registry::{EffectInfo, EffectRegistry, EffectSpec, LanesFn};

/// Registers the effects of this crate: `hertz`, `restitution`, `mindlin`,
/// `constant_torque`, `epsd2`.
pub fn register(r: &mut EffectRegistry) {
    add_lane_effects(r);
}

// The core-stage effects with a lane form (`lane::LaneEffect`), one line each: they are
// registered, and the batch kernel is compiled for every combination of them (a damping
// or rolling stage may also be left out), with and without each batched cohesion effect.
batch::lane_effects! {
    normal: [normal::hertz::HertzNormal],
    damping: [damping::restitution::RestitutionDamping],
    tangential: [tangential::mindlin::MindlinTangential],
    rolling: [rolling::constant_torque::ConstantTorqueRolling, rolling::epsd2::Epsd2Rolling],
}
