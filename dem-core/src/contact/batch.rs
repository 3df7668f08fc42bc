//! The core law (hertz + restitution + mindlin + optional rolling) evaluated for
//! [`LANES`] contacts at once.
//!
//! The per-pair pipeline reads and writes one contact at a time through
//! [`ContactKinematics`](super::ContactKinematics) and [`ContactLoad`](super::ContactLoad);
//! here the same arithmetic runs over structure-of-arrays lanes without branches, so
//! the compiler emits SIMD code (2, 4 or 8 contacts per instruction). Every operation
//! mirrors the effect files (`normal/hertz.rs`, `damping/restitution.rs`,
//! `tangential/mindlin.rs`, `rolling/*.rs`) in the same order, so a batch gives
//! bit-identical forces, torques, histories and losses to
//! [`ContactLaw::evaluate`](super::ContactLaw::evaluate) (a property test checks it).
//! A cohesion stage batches too when its effect implements [`LaneCohesion`]: its
//! arithmetic for one contact lives in the effect's own file, written without
//! branches, and both its per-pair `apply` ([`apply_lane`]) and this kernel call it, so
//! the two paths are bit-identical by construction. `dem-jkr` plugs `jkr` and `sjkr` in
//! this way with one registration line each ([`EffectRegistry::add_batched`](super::EffectRegistry::add_batched)).
//! The core stages (hertz, restitution, mindlin, rolling) are still restated lane-wise
//! here; other effects (twisting, ...) always take the per-pair path.
//!
//! ```
//! use dem_core::contact::batch::{ContactBatch, PairInput};
//! use dem_core::contact::{ContactKinematics, ContactLaw, EffectRegistry, LawSpec};
//! use dem_core::{Material, Interaction, PairProperties, Vec3};
//! let glass = Material::from_youngs("glass", 4.8e10, 0.2, 2800.0);
//! let pair = PairProperties::new(&glass, &glass, &Interaction::new("glass", "glass", 0.5, 0.3, 0.01), false);
//! let law = ContactLaw::build(&LawSpec::with_rolling("epsd2"), &pair, &EffectRegistry::with_core(), "law").unwrap();
//! let (params, rolling) = law.batch_params().expect("the core law batches");
//! let r = 1e-3;
//! let m = 2800.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
//! let (v, w) = (Vec3::new(0.1, 0.0, -0.5), Vec3::new(0.0, 3.0, 0.0));
//! let input = PairInput {
//!     delta: Vec3::new(0.0, 0.0, 2.0 * r - 1e-6),
//!     r_i: r,
//!     r_j: r,
//!     r_eff: r * r / (r + r),
//!     m_eff: m / 2.0,
//!     inv_inertia_sum: 2.0 / (0.4 * m * r * r),
//!     dv: v,
//!     w_i: w,
//!     w_j: Vec3::zeros(),
//!     dv_pred: v,
//!     w_i_pred: w,
//!     w_j_pred: Vec3::zeros(),
//! };
//! let mut batch = ContactBatch::default();
//! batch.set_params(0, &params);
//! batch.set(0, &input, &[0.0; 6]);
//! batch.evaluate(rolling, 1e-7);
//! // The same contact through the per-pair pipeline.
//! let d = input.delta;
//! let kin = ContactKinematics::between(d, d.norm(), r, r, m / 2.0, 0.2 * m * r * r, &v, &Vec3::zeros(), &w, &Vec3::zeros(), 1e-7);
//! let mut state = [0.0; 6];
//! let load = law.evaluate(&kin, &mut state);
//! assert!(batch.active[0] && load.active);
//! assert_eq!(batch.tangential(0), load.tangential);
//! assert_eq!(batch.state_out[3][0], state[3]);
//! ```

use super::{ContactKinematics, ContactLoad, EffectFactory};
use crate::math::Vec3;

/// Contacts per batch: 8 fills an AVX-512 register of `f64`, and two of AVX2.
pub const LANES: usize = 8;

/// The rolling model of a batch (the law's other stages are always hertz,
/// restitution and mindlin).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BatchRolling {
    /// No rolling resistance.
    None,
    /// `constant_torque`.
    ConstantTorque,
    /// `epsd2`.
    Epsd2,
}

/// Law constants a batched cohesion effect may keep per lane.
pub const COHESION_PARAMS: usize = 4;
/// History slots a batched cohesion effect may keep per contact.
pub const COHESION_SLOTS: usize = 1;
/// History slots of a batch lane: cohesion, then the tangential spring, then the rolling
/// spring (the order of the stages, as in the law's flat history).
pub const STATE_SLOTS: usize = COHESION_SLOTS + 6;

/// What a cohesion effect reads of one contact's geometry (as in
/// [`ContactKinematics`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneGeometry {
    /// Overlap [m]; negative for a gap.
    pub overlap: f64,
    /// Effective radius R* [m].
    pub r_eff: f64,
    /// Lever arm of i [m].
    pub lever_i: f64,
    /// Lever arm of j [m] (0 for a wall).
    pub lever_j: f64,
}

/// The part of a [`ContactLoad`] the cohesion stage reads and rewrites, as plain
/// scalars (an `Option` becomes a flag and a value, so the kernel can select on it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalLane {
    /// [`ContactLoad::active`].
    pub active: bool,
    /// [`ContactLoad::normal_elastic`] [N].
    pub normal_elastic: f64,
    /// [`ContactLoad::normal_damping`] [N].
    pub normal_damping: f64,
    /// [`ContactLoad::normal_cohesion`] [N].
    pub normal_cohesion: f64,
    /// Whether [`friction_load`](Self::friction_load) is prescribed
    /// ([`ContactLoad::friction_load_override`] is `Some`).
    pub has_friction_load: bool,
    /// The prescribed friction load [N].
    pub friction_load: f64,
}

impl NormalLane {
    /// The fields of `load`.
    #[inline(always)]
    pub fn of(load: &ContactLoad) -> Self {
        NormalLane {
            active: load.active,
            normal_elastic: load.normal_elastic,
            normal_damping: load.normal_damping,
            normal_cohesion: load.normal_cohesion,
            has_friction_load: load.friction_load_override.is_some(),
            friction_load: load.friction_load_override.unwrap_or(0.0),
        }
    }

    /// Writes the fields back into `load`.
    #[inline(always)]
    pub fn store(&self, load: &mut ContactLoad) {
        load.active = self.active;
        load.normal_elastic = self.normal_elastic;
        load.normal_damping = self.normal_damping;
        load.normal_cohesion = self.normal_cohesion;
        load.friction_load_override = self.has_friction_load.then_some(self.friction_load);
    }
}

/// A cohesion effect with a lane-wise form: the arithmetic of one contact, without
/// branches on the data (selects only), which the batch kernel runs for [`LANES`]
/// contacts at once and the effect's own `apply` runs for one ([`apply_lane`]), so that
/// both paths give the same bits. Registered with
/// [`EffectRegistry::add_batched`](super::EffectRegistry::add_batched).
pub trait LaneCohesion: Copy + Send + Sync + 'static {
    /// History slots, as [`ContactEffect::state_len`](super::ContactEffect::state_len)
    /// (at most [`COHESION_SLOTS`]).
    const SLOTS: usize;
    /// Whether the effect can keep a contact loaded at negative overlap (JKR's necking
    /// branch): the kernel then evaluates the other stages there as the per-pair path
    /// does (no Hertz force, no damping, zero spring stiffness).
    const HOLDS_APART: bool;
    /// Whether [`prepare`](Self::prepare) does anything.
    const PREPARES: bool = false;
    /// The law constants one lane needs.
    fn lane_params(&self) -> [f64; COHESION_PARAMS];
    /// A value too costly for the vector loop (a cube root), computed lane by lane
    /// before it and handed to [`lane`](Self::lane) as `aux`. `may_touch` is true at
    /// least wherever the overlap is >= 0 (the kernel tests the squared distance, with a
    /// margin). It must be a function of its arguments only.
    #[inline(always)]
    fn prepare(_p: &[f64; COHESION_PARAMS], _r_eff: f64, _state: &[f64; COHESION_SLOTS], _may_touch: bool) -> f64 {
        0.0
    }
    /// The effect on one contact: reads and rewrites the normal stage's results and the
    /// effect's history (`state[..SLOTS]`).
    fn lane(p: &[f64; COHESION_PARAMS], g: &LaneGeometry, aux: f64, state: &mut [f64; COHESION_SLOTS], load: &mut NormalLane);
}

/// [`ContactEffect::apply`](super::ContactEffect::apply) of a [`LaneCohesion`]: the
/// lane arithmetic on one contact.
#[inline(always)]
pub fn apply_lane<C: LaneCohesion>(c: &C, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
    let p = c.lane_params();
    let mut s = [0.0; COHESION_SLOTS];
    s[..C::SLOTS].copy_from_slice(&state[..C::SLOTS]);
    let g = LaneGeometry { overlap: k.overlap, r_eff: k.r_eff, lever_i: k.lever_i, lever_j: k.lever_j };
    let aux = if C::PREPARES { C::prepare(&p, k.r_eff, &s, k.overlap >= 0.0) } else { 0.0 };
    let mut n = NormalLane::of(load);
    C::lane(&p, &g, aux, &mut s, &mut n);
    n.store(load);
    state[..C::SLOTS].copy_from_slice(&s[..C::SLOTS]);
}

/// No cohesion stage (the core law).
#[derive(Clone, Copy, Debug)]
struct NoCohesion;

impl LaneCohesion for NoCohesion {
    const SLOTS: usize = 0;
    const HOLDS_APART: bool = false;
    fn lane_params(&self) -> [f64; COHESION_PARAMS] {
        [0.0; COHESION_PARAMS]
    }
    #[inline(always)]
    fn lane(_: &[f64; COHESION_PARAMS], _: &LaneGeometry, _: f64, _: &mut [f64; COHESION_SLOTS], _: &mut NormalLane) {}
}

type KernelFn = fn(&mut ContactBatch, f64, f64);

/// The batch kernel of one cohesion effect, compiled for each rolling model (made by
/// [`CohesionKernel::of`], in the crate that defines the effect).
#[derive(Clone, Copy)]
pub struct CohesionKernel {
    keyword: &'static str,
    slots: usize,
    run: [KernelFn; 3],
}

impl CohesionKernel {
    /// The kernel with cohesion effect `C`.
    pub fn of<C: LaneCohesion + EffectFactory>() -> Self {
        assert!(C::SLOTS <= COHESION_SLOTS, "`{}` keeps more history than a batch lane holds", C::KEYWORD);
        CohesionKernel { keyword: C::KEYWORD, slots: C::SLOTS, run: [dispatch::<C, 0>, dispatch::<C, 1>, dispatch::<C, 2>] }
    }

    /// The effect's keyword.
    pub fn keyword(&self) -> &'static str {
        self.keyword
    }
}

impl PartialEq for CohesionKernel {
    /// Kernels of the same effect are the same kernel.
    fn eq(&self, other: &Self) -> bool {
        self.keyword == other.keyword
    }
}

impl std::fmt::Debug for CohesionKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CohesionKernel({})", self.keyword)
    }
}

/// Which kernel a batched law runs: its rolling model and, if any, its cohesion effect
/// (the other stages are always hertz, restitution and mindlin). A simulation batches
/// the laws of one kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatchKernel {
    /// The rolling model.
    pub rolling: BatchRolling,
    /// The cohesion effect.
    pub cohesion: Option<CohesionKernel>,
}

impl From<BatchRolling> for BatchKernel {
    fn from(rolling: BatchRolling) -> Self {
        BatchKernel { rolling, cohesion: None }
    }
}

impl BatchKernel {
    /// History slots per contact (cohesion, tangential, rolling).
    pub fn slots(&self) -> usize {
        self.tangential_offset() + if self.rolling == BatchRolling::Epsd2 { 6 } else { 3 }
    }

    /// Where the tangential spring starts in a contact's history.
    fn tangential_offset(&self) -> usize {
        self.cohesion.map_or(0, |c| c.slots)
    }
}

/// The constants of one contact law, as a batch lane needs them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BatchParams {
    /// E* [Pa].
    pub e_eff: f64,
    /// Normal dashpot prefactor 2 sqrt(5/6) |beta|.
    pub damping_prefactor: f64,
    /// Clip the normal force at zero (restitution `limit_force`).
    pub limit_force: bool,
    /// G* [Pa].
    pub g_eff: f64,
    /// Static friction coefficient.
    pub friction: f64,
    /// Tangential dashpot prefactor (0 without tangential damping).
    pub tangential_prefactor: f64,
    /// Rolling friction coefficient.
    pub rolling_friction: f64,
    /// The cohesion effect's constants ([`LaneCohesion::lane_params`]).
    pub cohesion: [f64; COHESION_PARAMS],
}

/// What one lane of a batch reads for a particle pair (i, j).
#[derive(Clone, Copy, Debug)]
pub struct PairInput {
    /// x_i - x_j, minimum-imaged [m].
    pub delta: Vec3,
    /// Radius of i [m].
    pub r_i: f64,
    /// Radius of j [m].
    pub r_j: f64,
    /// Effective radius r_i r_j / (r_i + r_j) [m] (computed once per list build: a
    /// division fewer per contact).
    pub r_eff: f64,
    /// Effective mass 1 / (1/m_i + 1/m_j) [kg] (likewise).
    pub m_eff: f64,
    /// 1/I_i + 1/I_j [1/(kg m^2)].
    pub inv_inertia_sum: f64,
    /// v_i - v_j at the half step [m/s].
    pub dv: Vec3,
    /// Angular velocity of i at the half step [rad/s].
    pub w_i: Vec3,
    /// Angular velocity of j at the half step [rad/s].
    pub w_j: Vec3,
    /// v_i - v_j predicted at the force time [m/s].
    pub dv_pred: Vec3,
    /// Angular velocity of i predicted at the force time [rad/s].
    pub w_i_pred: Vec3,
    /// Angular velocity of j predicted at the force time [rad/s].
    pub w_j_pred: Vec3,
}

type Lanes = [f64; LANES];
type Lanes3 = [Lanes; 3];

/// Up to [`LANES`] contacts in structure-of-arrays form: inputs, histories (updated in
/// place) and outputs. Lanes that were not set hold stale values; their results are
/// meaningless and must be ignored.
#[derive(Clone, Debug, Default)]
pub struct ContactBatch {
    delta: Lanes3,
    r_i: Lanes,
    r_j: Lanes,
    r_eff: Lanes,
    m_eff: Lanes,
    inv_inertia_sum: Lanes,
    dv: Lanes3,
    w_i: Lanes3,
    w_j: Lanes3,
    dv_pred: Lanes3,
    w_i_pred: Lanes3,
    w_j_pred: Lanes3,
    e_eff: Lanes,
    damping_prefactor: Lanes,
    limit_force: [bool; LANES],
    g_eff: Lanes,
    friction: Lanes,
    tangential_prefactor: Lanes,
    rolling_friction: Lanes,
    cohesion: [Lanes; COHESION_PARAMS],
    /// [`LaneCohesion::prepare`] of each lane.
    aux: Lanes,
    /// Contact history before the step, in the law's order: the cohesion effect's slots
    /// (none without one), the tangential spring (3) and, for `epsd2`, the rolling
    /// spring (3).
    pub state: [Lanes; STATE_SLOTS],
    /// The history after the step (same slots; the input is left as it was).
    pub state_out: [Lanes; STATE_SLOTS],
    /// Whether the lane is in contact (Hertz overlap > 0). Inactive lanes have their
    /// history zeroed and no force.
    pub active: [bool; LANES],
    /// Whether the lane's tangential force sits on the Coulomb cap
    /// ([`ContactLoad::sliding`](crate::contact::ContactLoad::sliding)).
    pub sliding: [bool; LANES],
    /// Force on i (j receives the opposite) [N].
    pub force: Lanes3,
    /// Torque on i [N m].
    pub torque_i: Lanes3,
    /// Torque on j [N m].
    pub torque_j: Lanes3,
    tangential: Lanes3,
    /// Energy dissipated by the dashpots this step [J].
    pub damping_loss: Lanes,
    /// Energy dissipated by friction (sliding and rolling) this step [J], as
    /// [`ContactLoad::friction_loss`](crate::contact::ContactLoad::friction_loss); for an
    /// inactive lane see [`released_energy`](Self::released_energy).
    pub friction_loss: Lanes,
}

impl ContactBatch {
    /// Sets the law constants of lane `l` (they stay until set again).
    #[inline(always)]
    pub fn set_params(&mut self, l: usize, q: &BatchParams) {
        self.e_eff[l] = q.e_eff;
        self.damping_prefactor[l] = q.damping_prefactor;
        self.limit_force[l] = q.limit_force;
        self.g_eff[l] = q.g_eff;
        self.friction[l] = q.friction;
        self.tangential_prefactor[l] = q.tangential_prefactor;
        self.rolling_friction[l] = q.rolling_friction;
        for (c, &v) in q.cohesion.iter().enumerate() {
            self.cohesion[c][l] = v;
        }
    }

    /// Loads lane `l` with a pair and its history (`state`: the law's
    /// [`BatchKernel::slots`]).
    #[inline(always)]
    pub fn set(&mut self, l: usize, p: &PairInput, state: &[f64]) {
        self.set_pair(l, p);
        for (s, &v) in self.state.iter_mut().zip(state) {
            s[l] = v;
        }
    }

    /// [`set`](Self::set) with a history of a length known at compile time (the pair
    /// loop's fast path: no length checks per slot).
    #[inline(always)]
    pub(crate) fn set_array<const S: usize>(&mut self, l: usize, p: &PairInput, state: &[f64; S]) {
        self.set_pair(l, p);
        for (c, &v) in state.iter().enumerate().take(STATE_SLOTS) {
            self.state[c][l] = v;
        }
    }

    #[inline(always)]
    fn set_pair(&mut self, l: usize, p: &PairInput) {
        for c in 0..3 {
            self.delta[c][l] = p.delta[c];
            self.dv[c][l] = p.dv[c];
            self.w_i[c][l] = p.w_i[c];
            self.w_j[c][l] = p.w_j[c];
            self.dv_pred[c][l] = p.dv_pred[c];
            self.w_i_pred[c][l] = p.w_i_pred[c];
            self.w_j_pred[c][l] = p.w_j_pred[c];
        }
        self.r_i[l] = p.r_i;
        self.r_j[l] = p.r_j;
        self.r_eff[l] = p.r_eff;
        self.m_eff[l] = p.m_eff;
        self.inv_inertia_sum[l] = p.inv_inertia_sum;
    }

    /// The energy the springs of lane `l` held at the last step, lost when its contact
    /// ended (an inactive lane drops its history): the inactive branches of the effects
    /// themselves (`mindlin.rs`, `epsd2.rs`), on the lane's kinematics. Rare, so kept out
    /// of the kernel.
    pub fn released_energy(&self, l: usize, kernel: impl Into<BatchKernel>, dt: f64) -> f64 {
        let kernel = kernel.into();
        let t0 = kernel.tangential_offset();
        use crate::contact::ContactEffect;
        use crate::contact::rolling::epsd2::Epsd2Rolling;
        use crate::contact::tangential::mindlin::MindlinTangential;
        let v = |a: &Lanes3| Vec3::new(a[0][l], a[1][l], a[2][l]);
        let delta = v(&self.delta);
        let (dv, w_i, w_j) = (v(&self.dv), v(&self.w_i), v(&self.w_j));
        // Only the geometry and the half-step velocities matter to a contact that ended.
        let kin = ContactKinematics::between(delta, delta.norm(), self.r_i[l], self.r_j[l], 1.0, 1.0, &dv, &Vec3::zeros(), &w_i, &w_j, dt);
        let mut state: [f64; 6] = std::array::from_fn(|c| self.state[(t0 + c).min(STATE_SLOTS - 1)][l]);
        let mut load = ContactLoad::default();
        MindlinTangential { g_eff: self.g_eff[l], friction: 0.0, prefactor: 0.0 }.apply(&kin, &mut state[..3], &mut load);
        if kernel.rolling == BatchRolling::Epsd2 {
            Epsd2Rolling { rolling_friction: 0.0 }.apply(&kin, &mut state[3..], &mut load);
        }
        load.friction_loss
    }

    /// The tangential force of lane `l` [N].
    pub fn tangential(&self, l: usize) -> Vec3 {
        Vec3::new(self.tangential[0][l], self.tangential[1][l], self.tangential[2][l])
    }

    /// Whether this CPU runs the kernel on wide vectors (x86-64 with AVX2 or AVX-512).
    /// Only then is it faster than the per-pair fast path (measured on the settled bed:
    /// 20 ns per contact with AVX-512, 25 with AVX2, 79 with SSE2 against 54 pair by
    /// pair), so simulations batch only then.
    pub fn accelerated() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            simd::level() != simd::Level::Portable
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// Evaluates every lane with time step `dt`, on the widest SIMD the CPU has, with the
    /// kernel of the lanes' law (a [`BatchRolling`] for the core law).
    #[inline]
    pub fn evaluate(&mut self, kernel: impl Into<BatchKernel>, dt: f64) {
        self.evaluate_springs(kernel, dt, dt);
    }

    /// As [`evaluate`](Self::evaluate), with the springs advancing over `spring_dt`
    /// instead of `dt` ([`ContactKinematics::spring_dt`](crate::contact::ContactKinematics::spring_dt)).
    #[inline]
    pub fn evaluate_springs(&mut self, kernel: impl Into<BatchKernel>, dt: f64, spring_dt: f64) {
        let kernel = kernel.into();
        match kernel.cohesion {
            Some(c) => (c.run[kernel.rolling as usize])(self, dt, spring_dt),
            None => match kernel.rolling {
                BatchRolling::None => dispatch::<NoCohesion, 0>(self, dt, spring_dt),
                BatchRolling::ConstantTorque => dispatch::<NoCohesion, 1>(self, dt, spring_dt),
                BatchRolling::Epsd2 => dispatch::<NoCohesion, 2>(self, dt, spring_dt),
            },
        }
    }

    /// [`LaneCohesion::prepare`] of every lane, one at a time (rarely more than a test).
    #[inline(always)]
    fn prepare<C: LaneCohesion>(&mut self) {
        if !C::PREPARES {
            return;
        }
        for l in 0..LANES {
            let p: [f64; COHESION_PARAMS] = std::array::from_fn(|c| self.cohesion[c][l]);
            let s: [f64; COHESION_SLOTS] = std::array::from_fn(|c| self.state[c][l]);
            let (dx, dy, dz) = (self.delta[0][l], self.delta[1][l], self.delta[2][l]);
            let rs = self.r_i[l] + self.r_j[l];
            // Overlap >= 0 (rs - sqrt(d2) >= 0) implies this, whatever the rounding.
            let may_touch = dx * dx + dy * dy + dz * dz <= rs * rs * (1.0 + 1e-12);
            self.aux[l] = C::prepare(&p, self.r_eff[l], &s, may_touch);
        }
    }

    /// The kernel. `ROLL`: 0 none, 1 constant torque, 2 EPSD2.
    ///
    /// Sliding is rare where the kernel matters (packed beds: 0.15 % of the contacts of
    /// the settled bed, 1 % of its batches), so a first pass leaves the Coulomb branch
    /// (a square root and two divisions) out and says whether any lane slides; only then
    /// is the batch evaluated again, in full (the input history is never overwritten).
    /// Lanes that do not slide get the same bits either way.
    #[inline(always)]
    fn run<C: LaneCohesion, const ROLL: u8>(&mut self, dt: f64, spring_dt: f64) {
        if self.lanes::<C, ROLL, false>(dt, spring_dt) {
            self.lanes::<C, ROLL, true>(dt, spring_dt);
        }
    }

    /// One pass over the lanes; `SLIDE`: whether the Coulomb branch is evaluated (without
    /// it, sliding lanes get wrong results). Returns whether any lane slides. Comments
    /// name the effect file each block mirrors.
    #[inline(always)]
    fn lanes<C: LaneCohesion, const ROLL: u8, const SLIDE: bool>(&mut self, dt: f64, spring_dt: f64) -> bool {
        let mut any_sliding = false;
        // Where the tangential spring starts in the history.
        let t0 = C::SLOTS;
        for l in 0..LANES {
            // kinematics.rs: ContactKinematics::between + with_prediction.
            let (dx, dy, dz) = (self.delta[0][l], self.delta[1][l], self.delta[2][l]);
            let dist = (dx * dx + dy * dy + dz * dz).sqrt();
            let (r_i, r_j) = (self.r_i[l], self.r_j[l]);
            let inv_dist = 1.0 / dist;
            let (nx, ny, nz) = (dx * inv_dist, dy * inv_dist, dz * inv_dist);
            let overlap = r_i + r_j - dist;
            let lever_i = r_i - 0.5 * overlap;
            let lever_j = r_j - 0.5 * overlap;
            let rel = |dv: &Lanes3, wi: &Lanes3, wj: &Lanes3| {
                let ax = wi[0][l] * lever_i + wj[0][l] * lever_j;
                let ay = wi[1][l] * lever_i + wj[1][l] * lever_j;
                let az = wi[2][l] * lever_i + wj[2][l] * lever_j;
                let vx = dv[0][l] - (ay * nz - az * ny);
                let vy = dv[1][l] - (az * nx - ax * nz);
                let vz = dv[2][l] - (ax * ny - ay * nx);
                let vn = vx * nx + vy * ny + vz * nz;
                (vn, vx - nx * vn, vy - ny * vn, vz - nz * vn)
            };
            let (v_n, vtx, vty, vtz) = rel(&self.dv, &self.w_i, &self.w_j);
            let (v_n_pred, vpx, vpy, vpz) = rel(&self.dv_pred, &self.w_i_pred, &self.w_j_pred);
            let (r_eff, m_eff) = (self.r_eff[l], self.m_eff[l]);

            // normal/hertz.rs
            let touching = overlap > 0.0;
            // With a cohesion effect that holds contacts apart, the lanes that do not touch
            // need Hertz's and the damping's values exactly (zero); otherwise they are
            // inactive and their results ignored.
            let root = if C::HOLDS_APART { (r_eff * overlap.max(0.0)).sqrt() } else { (r_eff * overlap).sqrt() };
            let e_eff = self.e_eff[l];
            let normal_elastic = 4.0 / 3.0 * e_eff * root * overlap;
            let normal_stiffness = 2.0 * e_eff * root;

            // damping/restitution.rs
            let c = self.damping_prefactor[l] * (normal_stiffness * m_eff).sqrt();
            let fd = -c * v_n_pred;
            let normal_damping = if self.limit_force[l] && normal_elastic + fd < 0.0 { -normal_elastic } else { fd };
            let damping_loss = 0.0 - normal_damping * v_n_pred * dt;
            let apart = C::HOLDS_APART && !touching;
            let (normal_elastic, normal_damping, mut damping_loss) =
                if apart { (0.0, 0.0, 0.0) } else { (normal_elastic, normal_damping, damping_loss) };

            // The cohesion effect's own lane arithmetic (`LaneCohesion::lane`).
            let mut load = NormalLane { active: touching, normal_elastic, normal_damping, ..NormalLane::default() };
            let mut cstate = [0.0; COHESION_SLOTS];
            for (c, s) in cstate.iter_mut().enumerate().take(C::SLOTS) {
                *s = self.state[c][l];
            }
            let p: [f64; COHESION_PARAMS] = std::array::from_fn(|c| self.cohesion[c][l]);
            let geometry = LaneGeometry { overlap, r_eff, lever_i, lever_j };
            C::lane(&p, &geometry, self.aux[l], &mut cstate, &mut load);
            let NormalLane { active, normal_elastic, .. } = load;
            let normal_force = load.normal_elastic + load.normal_damping + load.normal_cohesion;
            let friction_load = if load.has_friction_load { load.friction_load } else { normal_force.abs() };

            // tangential/mindlin.rs
            let (sx, sy, sz) = in_tangent_plane(self.state[t0][l], self.state[t0 + 1][l], self.state[t0 + 2][l], nx, ny, nz);
            let old = {
                let (ox, oy, oz) = (self.state[t0][l], self.state[t0 + 1][l], self.state[t0 + 2][l]);
                ox * ox + oy * oy + oz * oz
            };
            let g8 = 8.0 * self.g_eff[l];
            // sqrt(r_eff * max(overlap, 0)) is `root` wherever the lane is active.
            let stiffness = g8 * root;
            let spring_before = 0.5 * stiffness * old;
            let stiffness_before = g8 * (r_eff * (overlap + v_n * dt).max(0.0)).sqrt();
            let mut friction_loss = if old > 0.0 { 0.0 + 0.5 * (stiffness_before - stiffness) * old } else { 0.0 };
            let (sx, sy, sz) = (sx + vtx * spring_dt, sy + vty * spring_dt, sz + vtz * spring_dt);
            let damping = self.tangential_prefactor[l] * (stiffness * m_eff).sqrt();
            let (fx, fy, fz) = (-sx * stiffness - vpx * damping, -sy * stiffness - vpy * damping, -sz * stiffness - vpz * damping);
            let cap = self.friction[l] * friction_load;
            let f2 = fx * fx + fy * fy + fz * fz;
            let sliding = f2 > cap * cap;
            any_sliding |= sliding;
            let sliding = SLIDE && sliding;
            let scale = if SLIDE && f2 > 0.0 { cap / f2.sqrt() } else { 0.0 };
            let (fx, fy, fz) = if sliding { (fx * scale, fy * scale, fz * scale) } else { (fx, fy, fz) };
            let (sx, sy, sz) = match (sliding, stiffness > 0.0) {
                (false, _) => (sx, sy, sz),
                (true, true) => {
                    let k = -1.0 / stiffness;
                    (fx * k, fy * k, fz * k)
                }
                (true, false) => (0.0, 0.0, 0.0),
            };
            let vp2 = vpx * vpx + vpy * vpy + vpz * vpz;
            let dashpot = if sliding { 0.0 } else { damping * vp2 * dt };
            if !sliding {
                damping_loss += damping * vp2 * dt;
            }
            let spring_after = 0.5 * stiffness * (sx * sx + sy * sy + sz * sz);
            friction_loss += spring_before - (fx * vpx + fy * vpy + fz * vpz) * dt - spring_after - dashpot;

            // rolling/constant_torque.rs or rolling/epsd2.rs
            let (mut rtx, mut rty, mut rtz) = (0.0, 0.0, 0.0);
            let mut state_r = (0.0, 0.0, 0.0);
            if ROLL != 0 {
                let (ox, oy, oz) = (self.w_i[0][l] - self.w_j[0][l], self.w_i[1][l] - self.w_j[1][l], self.w_i[2][l] - self.w_j[2][l]);
                let on = nx * ox + ny * oy + nz * oz;
                let (wx, wy, wz) = (ox - nx * on, oy - ny * on, oz - nz * on);
                let mu_r = self.rolling_friction[l];
                if ROLL == 1 {
                    let wn = (wx * wx + wy * wy + wz * wz).sqrt();
                    let i_eff = 1.0 / self.inv_inertia_sum[l];
                    let full = mu_r * r_eff * normal_elastic.max(0.0);
                    let m = full.min(wn * i_eff / dt);
                    let spins = wn != 0.0;
                    let k = m / wn;
                    if spins {
                        (rtx, rty, rtz) = (0.0 - wx * k, 0.0 - wy * k, 0.0 - wz * k);
                        friction_loss += m * wn * dt;
                    }
                } else {
                    let (ox3, oy3, oz3) = (self.state[t0 + 3][l], self.state[t0 + 4][l], self.state[t0 + 5][l]);
                    let old = ox3 * ox3 + oy3 * oy3 + oz3 * oz3;
                    let (mx, my, mz) = in_tangent_plane(ox3, oy3, oz3, nx, ny, nz);
                    let kr = stiffness * r_eff * r_eff;
                    let kr_before = stiffness_before * r_eff * r_eff;
                    let kr_before = if kr_before > 0.0 { kr_before } else { kr };
                    let inv_both = if kr > 0.0 { 1.0 / (kr * kr_before) } else { 0.0 };
                    let (inv_kr, inv_kr_before) = (kr_before * inv_both, kr * inv_both);
                    let spring_before = 0.5 * old * inv_kr;
                    if old > 0.0 {
                        friction_loss += 0.5 * old * (inv_kr_before - inv_kr);
                    }
                    // Held apart by cohesion: the spring loses its stiffness and what it
                    // held (`epsd2.rs`).
                    if C::HOLDS_APART && old > 0.0 && kr == 0.0 && stiffness_before > 0.0 {
                        friction_loss += 0.5 * old / (stiffness_before * r_eff * r_eff);
                    }
                    let krdt = kr * spring_dt;
                    let (mx, my, mz) = (mx - wx * krdt, my - wy * krdt, mz - wz * krdt);
                    let cap = mu_r * r_eff * friction_load;
                    let m2 = mx * mx + my * my + mz * mz;
                    let rolls = m2 > cap * cap;
                    let scale = if m2 > 0.0 { cap / m2.sqrt() } else { 0.0 };
                    let (mx, my, mz) = if rolls { (mx * scale, my * scale, mz * scale) } else { (mx, my, mz) };
                    let spring_after = 0.5 * (mx * mx + my * my + mz * mz) * inv_kr;
                    let (px, py, pz) = (
                        self.w_i_pred[0][l] - self.w_j_pred[0][l],
                        self.w_i_pred[1][l] - self.w_j_pred[1][l],
                        self.w_i_pred[2][l] - self.w_j_pred[2][l],
                    );
                    let pn = nx * px + ny * py + nz * pz;
                    let (px, py, pz) = (px - nx * pn, py - ny * pn, pz - nz * pn);
                    friction_loss += spring_before - (mx * px + my * py + mz * pz) * dt - spring_after;
                    state_r = (mx, my, mz);
                    (rtx, rty, rtz) = (0.0 + mx, 0.0 + my, 0.0 + mz);
                }
            }

            // law.rs (history reset) and the pair loop (force and torques on i and j).
            let keep = |x: f64| if active { x } else { 0.0 };
            self.active[l] = active;
            self.sliding[l] = sliding;
            for (c, &s) in cstate.iter().enumerate().take(C::SLOTS) {
                self.state_out[c][l] = keep(s);
            }
            self.state_out[t0][l] = keep(sx);
            self.state_out[t0 + 1][l] = keep(sy);
            self.state_out[t0 + 2][l] = keep(sz);
            if ROLL == 2 {
                self.state_out[t0 + 3][l] = keep(state_r.0);
                self.state_out[t0 + 4][l] = keep(state_r.1);
                self.state_out[t0 + 5][l] = keep(state_r.2);
            }
            self.tangential[0][l] = fx;
            self.tangential[1][l] = fy;
            self.tangential[2][l] = fz;
            self.force[0][l] = nx * normal_force + fx;
            self.force[1][l] = ny * normal_force + fy;
            self.force[2][l] = nz * normal_force + fz;
            let (cx, cy, cz) = (ny * fz - nz * fy, nz * fx - nx * fz, nx * fy - ny * fx);
            self.torque_i[0][l] = rtx - cx * lever_i;
            self.torque_i[1][l] = rty - cy * lever_i;
            self.torque_i[2][l] = rtz - cz * lever_i;
            self.torque_j[0][l] = -rtx - cx * lever_j;
            self.torque_j[1][l] = -rty - cy * lever_j;
            self.torque_j[2][l] = -rtz - cz * lever_j;
            self.damping_loss[l] = damping_loss;
            self.friction_loss[l] = friction_loss;
        }
        any_sliding
    }
}

/// The kernel with cohesion `C` and rolling model `ROLL` (0 none, 1 constant torque,
/// 2 EPSD2) on the widest SIMD the CPU has.
fn dispatch<C: LaneCohesion, const ROLL: u8>(b: &mut ContactBatch, dt: f64, spring_dt: f64) {
    b.prepare::<C>();
    #[cfg(target_arch = "x86_64")]
    match simd::level() {
        // SAFETY: the CPU supports the instruction set (checked at run time).
        simd::Level::Avx512 => return unsafe { simd::evaluate_avx512::<C, ROLL>(b, dt, spring_dt) },
        simd::Level::Avx2 => return unsafe { simd::evaluate_avx2::<C, ROLL>(b, dt, spring_dt) },
        simd::Level::Portable => {}
    }
    b.run::<C, ROLL>(dt, spring_dt);
}

/// A history vector turned into the current tangent plane with its length kept (the
/// first lines of `mindlin.rs` and `epsd2.rs`), without branches.
#[inline(always)]
fn in_tangent_plane(x: f64, y: f64, z: f64, nx: f64, ny: f64, nz: f64) -> (f64, f64, f64) {
    let old = x * x + y * y + z * z;
    let dot = nx * x + ny * y + nz * z;
    let (px, py, pz) = (x - nx * dot, y - ny * dot, z - nz * dot);
    let new = px * px + py * py + pz * pz;
    let scale = (old / new).sqrt();
    match (old > 0.0, new > 0.0) {
        (false, _) => (x, y, z),
        (true, false) => (px, py, pz),
        (true, true) => (px * scale, py * scale, pz * scale),
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use simd::Level as SimdLevel;

/// The instruction set the kernel runs on here (the pair loop around it is compiled
/// for the same).
#[cfg(target_arch = "x86_64")]
pub(crate) fn simd_level() -> SimdLevel {
    simd::level()
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{ContactBatch, LaneCohesion};
    use std::sync::atomic::{AtomicU8, Ordering};

    /// The widest instruction set the kernel is compiled for that the CPU has.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(crate) enum Level {
        Portable = 1,
        Avx2 = 2,
        Avx512 = 3,
    }

    static LEVEL: AtomicU8 = AtomicU8::new(0);

    /// Detected once; `DEM_SIMD=portable|avx2` caps it (to compare builds).
    #[inline]
    pub(crate) fn level() -> Level {
        match LEVEL.load(Ordering::Relaxed) {
            1 => Level::Portable,
            2 => Level::Avx2,
            3 => Level::Avx512,
            _ => {
                let cap = std::env::var("DEM_SIMD").unwrap_or_default();
                let level = if std::arch::is_x86_feature_detected!("avx512f") && cap.is_empty() {
                    Level::Avx512
                } else if std::arch::is_x86_feature_detected!("avx2") && cap != "portable" {
                    Level::Avx2
                } else {
                    Level::Portable
                };
                LEVEL.store(level as u8, Ordering::Relaxed);
                level
            }
        }
    }

    // The kernel compiled for wider vectors. No FMA: Rust never contracts `a * b + c`,
    // so every level gives bit-identical results.

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn evaluate_avx2<C: LaneCohesion, const ROLL: u8>(b: &mut ContactBatch, dt: f64, spring_dt: f64) {
        b.run::<C, ROLL>(dt, spring_dt);
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn evaluate_avx512<C: LaneCohesion, const ROLL: u8>(b: &mut ContactBatch, dt: f64, spring_dt: f64) {
        b.run::<C, ROLL>(dt, spring_dt);
    }
}
