//! The lane form of an effect: its arithmetic for one contact written without branches
//! that a vector loop cannot turn into selects (no early return, no writes behind a
//! condition), so that the same function serves the effect's per-pair `apply` and the
//! batched SIMD kernel ([`ContactBatch`](super::batch::ContactBatch), which composes the
//! lane functions of a law's stages). The two paths then give the same bits by
//! construction.
//!
//! A core-stage effect (normal, damping, tangential, rolling) implements [`LaneEffect`]
//! in its own file, its `apply` calls [`apply_lane_effect`] (after booking, on a contact
//! that ended, what its history held), and it is listed once in `contact/mod.rs`
//! (`lane_effects!`). A cohesion effect implements
//! [`LaneCohesion`](super::batch::LaneCohesion) instead and registers with
//! [`EffectRegistry::add_batched`](super::EffectRegistry::add_batched).

use super::{ContactEffect, ContactKinematics, ContactLoad};
use crate::math::Vec3;

/// Law constants a lane of one stage may keep.
pub const LANE_PARAMS: usize = 4;
/// History slots one core stage may keep per contact.
pub const LANE_SLOTS: usize = 3;

/// A [`ContactLoad`] as plain scalars (its `Option` becomes a flag and a value), so a
/// vector loop can select on every field.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LaneLoad {
    /// [`ContactLoad::active`].
    pub active: bool,
    /// [`ContactLoad::normal_elastic`] [N].
    pub normal_elastic: f64,
    /// [`ContactLoad::normal_damping`] [N].
    pub normal_damping: f64,
    /// [`ContactLoad::normal_cohesion`] [N].
    pub normal_cohesion: f64,
    /// [`ContactLoad::normal_stiffness`] [N/m].
    pub normal_stiffness: f64,
    /// [`ContactLoad::tangential_stiffness`] [N/m].
    pub tangential_stiffness: f64,
    /// [`ContactLoad::tangential_stiffness_before`] [N/m].
    pub tangential_stiffness_before: f64,
    /// Whether [`friction_load`](Self::friction_load) is prescribed
    /// ([`ContactLoad::friction_load_override`] is `Some`).
    pub has_friction_load: bool,
    /// The prescribed friction load [N].
    pub friction_load: f64,
    /// [`ContactLoad::tangential`] [N].
    pub tangential: Vec3,
    /// [`ContactLoad::sliding`]; in a kernel pass without the Coulomb branch
    /// ([`LaneMode::coulomb`] false), whether the trial force exceeds the cap.
    pub sliding: bool,
    /// [`ContactLoad::rolling_torque`] [N m].
    pub rolling_torque: Vec3,
    /// [`ContactLoad::damping_loss`] [J].
    pub damping_loss: f64,
    /// [`ContactLoad::friction_loss`] [J].
    pub friction_loss: f64,
}

impl LaneLoad {
    /// The fields of `load`.
    #[inline(always)]
    pub fn of(load: &ContactLoad) -> Self {
        LaneLoad {
            active: load.active,
            normal_elastic: load.normal_elastic,
            normal_damping: load.normal_damping,
            normal_cohesion: load.normal_cohesion,
            normal_stiffness: load.normal_stiffness,
            tangential_stiffness: load.tangential_stiffness,
            tangential_stiffness_before: load.tangential_stiffness_before,
            has_friction_load: load.friction_load_override.is_some(),
            friction_load: load.friction_load_override.unwrap_or(0.0),
            tangential: load.tangential,
            sliding: load.sliding,
            rolling_torque: load.rolling_torque,
            damping_loss: load.damping_loss,
            friction_loss: load.friction_loss,
        }
    }

    /// Writes the fields back into `load`.
    #[inline(always)]
    pub fn store(&self, load: &mut ContactLoad) {
        *load = ContactLoad {
            active: self.active,
            normal_elastic: self.normal_elastic,
            normal_damping: self.normal_damping,
            normal_cohesion: self.normal_cohesion,
            normal_stiffness: self.normal_stiffness,
            tangential_stiffness: self.tangential_stiffness,
            tangential_stiffness_before: self.tangential_stiffness_before,
            friction_load_override: self.has_friction_load.then_some(self.friction_load),
            tangential: self.tangential,
            sliding: self.sliding,
            rolling_torque: self.rolling_torque,
            damping_loss: self.damping_loss,
            friction_loss: self.friction_loss,
        };
    }

    /// [`ContactLoad::normal_force`].
    #[inline(always)]
    pub fn normal_force(&self) -> f64 {
        self.normal_elastic + self.normal_damping + self.normal_cohesion
    }

    /// [`ContactLoad::friction_load`].
    #[inline(always)]
    pub fn friction_load(&self) -> f64 {
        if self.has_friction_load { self.friction_load } else { self.normal_force().abs() }
    }
}

/// What the caller of a lane function knows at compile time (the kernel passes
/// constants, so the branches on them fold away).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneMode {
    /// Evaluate the Coulomb branch (the cap's square root and division). The kernel's
    /// first pass leaves it out and only records in [`LaneLoad::sliding`] that a lane
    /// would slide; it then runs again with it. Lanes that do not slide give the same bits
    /// either way.
    pub coulomb: bool,
    /// A cohesion stage may activate a contact the normal stage left inactive, and keep
    /// it loaded where the bodies do not touch (zero spring stiffness). When false (no
    /// such stage), a contact inactive after the normal stage stays inactive and its
    /// results are ignored, so the stages skip what only such contacts need: keeping an
    /// inactive load as it was (normal, damping) and the terms of a contact held at zero
    /// stiffness (`epsd2`).
    pub held_apart: bool,
    /// Book the energy the stage dissipates ([`LaneLoad::damping_loss`],
    /// [`LaneLoad::friction_loss`]) for the energy budget. When false the losses are
    /// left as they are and only what they alone need is skipped (in the core law, a
    /// square root and a division a lane, a quarter of its operations); the force,
    /// the torques and the histories must come out the same bits either way.
    pub accounts: bool,
}

impl LaneMode {
    /// One contact at a time: everything evaluated.
    pub const PAIR: LaneMode = LaneMode { coulomb: true, held_apart: true, accounts: true };
}

/// A core-stage effect with a lane form.
///
/// [`lane`](Self::lane) is the effect's arithmetic on one contact. It must give what the
/// effect's `apply` gives, bit for bit, on an active contact, and for the stages before
/// the cohesion stage (normal, damping) on an inactive one too where
/// [`LaneMode::held_apart`] (a cohesion effect may still activate it); the later stages
/// may assume an active contact (the kernel ignores
/// the lanes that end inactive and books what their histories held with `apply`).
/// Its constants travel through the kernel as [`LANE_PARAMS`] numbers.
pub trait LaneEffect: ContactEffect + Copy + 'static {
    /// History slots, as [`ContactEffect::state_len`] (at most [`LANE_SLOTS`]).
    const SLOTS: usize = 0;
    /// Whether [`lane`](Self::lane) reads [`ContactKinematics::i_eff`] (the pair loop
    /// loads the inertias only then).
    const READS_INERTIA: bool = false;
    /// The constants one lane needs.
    fn lane_params(&self) -> [f64; LANE_PARAMS];
    /// The effect again from [`lane_params`](Self::lane_params).
    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self;
    /// The effect on one contact: reads and rewrites `load` and the effect's history
    /// (`state[..SLOTS]`).
    fn lane(&self, k: &ContactKinematics, state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode);
}

/// [`ContactEffect::apply`] of a [`LaneEffect`]: the lane arithmetic on one contact.
#[inline(always)]
pub fn apply_lane_effect<E: LaneEffect>(e: &E, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
    let mut s = [0.0; LANE_SLOTS];
    s[..E::SLOTS].copy_from_slice(&state[..E::SLOTS]);
    let mut l = LaneLoad::of(load);
    e.lane(k, &mut s, &mut l, LaneMode::PAIR);
    l.store(load);
    state[..E::SLOTS].copy_from_slice(&s[..E::SLOTS]);
}

/// An empty stage (a law without damping or without rolling resistance).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoStage;

impl ContactEffect for NoStage {
    #[inline(always)]
    fn apply(&self, _: &ContactKinematics, _: &mut [f64], _: &mut ContactLoad) {}
}

impl LaneEffect for NoStage {
    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [0.0; LANE_PARAMS]
    }
    fn from_lane_params(_: &[f64; LANE_PARAMS]) -> Self {
        NoStage
    }
    #[inline(always)]
    fn lane(&self, _: &ContactKinematics, _: &mut [f64; LANE_SLOTS], _: &mut LaneLoad, _: LaneMode) {}
}

/// A history vector turned into the current tangent plane (unit normal `n`) with its
/// length kept, without branches: what `mindlin` and `epsd2` do to their springs.
#[inline(always)]
pub fn in_tangent_plane(x: f64, y: f64, z: f64, n: &Vec3) -> (f64, f64, f64) {
    let (nx, ny, nz) = (n.x, n.y, n.z);
    let old = x * x + y * y + z * z;
    let dot = nx * x + ny * y + nz * z;
    let (px, py, pz) = (x - nx * dot, y - ny * dot, z - nz * dot);
    let new = px * px + py * py + pz * pz;
    let scale = if old > 0.0 && new > 0.0 { (old / new).sqrt() } else { 1.0 };
    match (old > 0.0, new > 0.0) {
        (false, _) => (x, y, z),
        (true, false) => (px, py, pz),
        (true, true) => (px * scale, py * scale, pz * scale),
    }
}
