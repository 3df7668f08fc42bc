//! The contact pipeline: kinematics computed once per contact, then a chain of
//! composable effects by stage (normal, damping, cohesion, tangential, rolling,
//! twisting) that accumulate a [`ContactLoad`].
//!
//! Adding an effect touches one file (the effect, its parameters and
//! [`EffectFactory`] impl) plus one registration line (`r.add::<MyEffect>()`).

pub mod batch;
pub mod damping;
mod effect;
mod kinematics;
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
    r.add::<normal::hertz::HertzNormal>();
    r.add::<damping::restitution::RestitutionDamping>();
    r.add::<tangential::mindlin::MindlinTangential>();
    r.add::<rolling::constant_torque::ConstantTorqueRolling>();
    r.add::<rolling::epsd2::Epsd2Rolling>();
}
