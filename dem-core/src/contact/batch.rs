//! The contact laws whose stages all have a lane form, evaluated for [`LANES`] contacts
//! at once.
//!
//! The per-pair pipeline reads and writes one contact at a time through
//! [`ContactKinematics`] and [`ContactLoad`]; here the same arithmetic runs over
//! structure-of-arrays lanes without branches, so the compiler emits SIMD code (2, 4 or
//! 8 contacts per instruction). No force formula lives in this file: every stage is the
//! effect's own lane function ([`LaneEffect::lane`] for normal, damping, tangential and
//! rolling, in the effect files; [`LaneCohesion::lane`] for cohesion, possibly in
//! another crate), which the effect's `apply` calls too, so a batch gives bit-identical
//! forces, torques, histories and losses to [`ContactLaw::evaluate`](super::ContactLaw::evaluate)
//! by construction (property tests check it). This file holds the composition (normal ->
//! damping -> cohesion -> tangential -> rolling, generic over the five stage types,
//! [`Stages`]), the lane layout and the SIMD dispatch. The kernel is compiled for every
//! combination of the core effects listed in `contact/mod.rs` (`lane_effects!`), with no
//! damping or rolling stage as options, and for each cohesion effect registered with
//! [`EffectRegistry::add_batched`](super::EffectRegistry::add_batched) (`dem-jkr` plugs
//! `jkr` and `sjkr` in that way). Laws with other effects (twisting, ...) take the
//! per-pair path.
//!
//! ```
//! use dem_core::contact::batch::{ContactBatch, PairInput};
//! use dem_core::contact::{ContactKinematics, ContactLaw, EffectRegistry, LawSpec};
//! use dem_core::{Material, Interaction, PairProperties, Vec3};
//! let glass = Material::from_youngs("glass", 4.8e10, 0.2, 2800.0);
//! let pair = PairProperties::new(&glass, &glass, &Interaction::new("glass", "glass", 0.5, 0.3, 0.01), false);
//! let law = ContactLaw::build(&LawSpec::with_rolling("epsd2"), &pair, &EffectRegistry::with_core(), "law").unwrap();
//! let (params, kernel) = law.batch_params().expect("the core law batches");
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
//! batch.evaluate(kernel, 1e-7);
//! // The same contact through the per-pair pipeline.
//! let d = input.delta;
//! let kin = ContactKinematics::between(d, d.norm(), r, r, m / 2.0, 0.2 * m * r * r, &v, &Vec3::zeros(), &w, &Vec3::zeros(), 1e-7);
//! let mut state = [0.0; 6];
//! let load = law.evaluate(&kin, &mut state);
//! assert!(batch.active[0] && load.active);
//! assert_eq!(batch.tangential(0), load.tangential);
//! assert_eq!(batch.state_out[3][0], state[3]);
//! // Without booking the losses (`book_losses`): the same force, nothing booked.
//! let mut unbooked = batch.clone();
//! unbooked.book_losses(false);
//! unbooked.evaluate(kernel, 1e-7);
//! assert!(batch.damping_loss[0] > 0.0 && unbooked.damping_loss[0] == 0.0);
//! assert_eq!([0, 1, 2].map(|c| unbooked.force[c][0]), [0, 1, 2].map(|c| batch.force[c][0]));
//! ```

use super::lane::LANE_SLOTS;
pub use super::lane::{LANE_PARAMS, LaneEffect, LaneLoad, LaneMode, NoStage};
use super::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, EffectSpec, LawSpec};
use crate::error::ConfigError;
use crate::material::PairProperties;
use crate::math::Vec3;

/// Contacts per batch: 8 fills an AVX-512 register of `f64`, and two of AVX2.
pub const LANES: usize = 8;

/// The rolling models of dem-core, for naming the kernel of a core law
/// (hertz + restitution + mindlin + this rolling model) without building the law:
/// `BatchKernel::from(BatchRolling::Epsd2)`.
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
pub const COHESION_PARAMS: usize = LANE_PARAMS;
/// History slots a batched cohesion effect may keep per contact.
pub const COHESION_SLOTS: usize = 1;
/// History slots of a batch lane, in the order of the stages (as in the law's flat
/// history): for the core effects, the cohesion effect's, then the tangential spring,
/// then the rolling spring.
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
///
/// The effect's `ContactEffect::stored_energy` may read no more than the overlap and
/// effective radius of the kinematics, the tangential stiffness of the load and its
/// history (JKR and SJKR store none): the walls book a batched lane's energies from
/// those alone ([`ContactBatch::wall_overlap`]).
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
    /// Whether a lane with constants `p` does anything. Where it does not (JKR at zero
    /// surface energy), [`lane`](Self::lane) must leave the load and the history as they
    /// are, and the kernel skips the stage in a batch where no lane acts: the same bits,
    /// without arithmetic whose results every lane would discard.
    #[inline(always)]
    fn acts(_p: &[f64; COHESION_PARAMS]) -> bool {
        true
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
    fn acts(_: &[f64; COHESION_PARAMS]) -> bool {
        false
    }
    #[inline(always)]
    fn lane(_: &[f64; COHESION_PARAMS], _: &LaneGeometry, _: f64, _: &mut [f64; COHESION_SLOTS], _: &mut NormalLane) {}
}

/// A core stage of a batch kernel: an effect with a lane form, or [`NoStage`] where the
/// law leaves a stage out. Implemented for every [`LaneEffect`] that is an
/// [`EffectFactory`].
pub trait LaneStage: LaneEffect {
    /// The effect's keyword ("none" for [`NoStage`]).
    const NAME: &'static str;
    /// The lane constants of the effect `spec` builds for `pair`.
    fn stage_params(spec: Option<&EffectSpec>, pair: &PairProperties) -> Result<[f64; LANE_PARAMS], ConfigError>;
}

impl<E: LaneEffect + EffectFactory> LaneStage for E {
    const NAME: &'static str = E::KEYWORD;
    fn stage_params(spec: Option<&EffectSpec>, pair: &PairProperties) -> Result<[f64; LANE_PARAMS], ConfigError> {
        let table = spec.map(|s| s.params.clone()).unwrap_or_default();
        let p: E::Params = toml::Value::Table(table).try_into().map_err(|e| ConfigError::Parse(e.to_string()))?;
        Ok(E::build(p, pair)?.lane_params())
    }
}

impl LaneStage for NoStage {
    const NAME: &'static str = "none";
    fn stage_params(_: Option<&EffectSpec>, _: &PairProperties) -> Result<[f64; LANE_PARAMS], ConfigError> {
        Ok([0.0; LANE_PARAMS])
    }
}

/// The five stages of a batch kernel, in pipeline order; implemented for the tuple
/// `(normal, damping, cohesion, tangential, rolling)`.
pub trait Stages: 'static {
    /// The normal stage.
    type Normal: LaneStage;
    /// The damping stage.
    type Damping: LaneStage;
    /// The cohesion stage.
    type Cohesion: LaneCohesion;
    /// The tangential stage.
    type Tangential: LaneStage;
    /// The rolling stage.
    type Rolling: LaneStage;
}

impl<N: LaneStage, D: LaneStage, C: LaneCohesion, T: LaneStage, R: LaneStage> Stages for (N, D, C, T, R) {
    type Normal = N;
    type Damping = D;
    type Cohesion = C;
    type Tangential = T;
    type Rolling = R;
}

/// Where each stage's history starts in a contact's (normal, damping, cohesion,
/// tangential, rolling), and the total.
#[inline(always)]
fn offsets<S: Stages>() -> [usize; 6] {
    let d = <S::Normal as LaneEffect>::SLOTS;
    let c = d + <S::Damping as LaneEffect>::SLOTS;
    let t = c + <S::Cohesion as LaneCohesion>::SLOTS;
    let r = t + <S::Tangential as LaneEffect>::SLOTS;
    [0, d, c, t, r, r + <S::Rolling as LaneEffect>::SLOTS]
}

/// Index of each stage's constants in [`BatchParams::stages`].
const NORMAL: usize = 0;
const DAMPING: usize = 1;
/// Index of the cohesion stage's constants in [`BatchParams::stages`].
pub const COHESION: usize = 2;
const TANGENTIAL: usize = 3;
const ROLLING: usize = 4;

type KernelFn = fn(&mut ContactBatch, f64, f64);
type ReleasedFn = fn(&ContactBatch, usize, f64) -> f64;
type ParamsFn = fn(&LawSpec, &PairProperties) -> Result<BatchParams, ConfigError>;

/// The compiled kernel of one combination of stages.
#[derive(Clone, Copy)]
pub struct KernelFns {
    names: [&'static str; 4],
    slots: usize,
    reads_inertia: bool,
    run: KernelFn,
    /// The kernel on particle-wall lanes ([`ContactBatch::evaluate_walls`]).
    run_walls: KernelFn,
    released: ReleasedFn,
    params: ParamsFn,
}

impl KernelFns {
    /// The kernel of stages `S`.
    pub fn of<S: Stages>() -> Self {
        let slots = offsets::<S>()[5];
        assert!(
            <S::Normal as LaneEffect>::SLOTS <= LANE_SLOTS
                && <S::Damping as LaneEffect>::SLOTS <= LANE_SLOTS
                && <S::Tangential as LaneEffect>::SLOTS <= LANE_SLOTS
                && <S::Rolling as LaneEffect>::SLOTS <= LANE_SLOTS
                && <S::Cohesion as LaneCohesion>::SLOTS <= COHESION_SLOTS
                && slots <= STATE_SLOTS,
            "the stages keep more history than a batch lane holds"
        );
        KernelFns {
            names: [<S::Normal>::NAME, <S::Damping>::NAME, <S::Tangential>::NAME, <S::Rolling>::NAME],
            slots,
            reads_inertia: <S::Normal>::READS_INERTIA
                || <S::Damping>::READS_INERTIA
                || <S::Tangential>::READS_INERTIA
                || <S::Rolling>::READS_INERTIA,
            run: dispatch::<S, false>,
            run_walls: dispatch::<S, true>,
            released: released::<S>,
            params: params::<S>,
        }
    }
}

/// The keywords of a law's core stages, as the kernel table is searched with them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageNames<'a> {
    /// The normal effect.
    pub normal: Option<&'a str>,
    /// The damping effect.
    pub damping: Option<&'a str>,
    /// The tangential effect.
    pub tangential: Option<&'a str>,
    /// The rolling effect.
    pub rolling: Option<&'a str>,
}

impl<'a> StageNames<'a> {
    /// The core stages of `spec`.
    pub fn of(spec: &'a LawSpec) -> Self {
        let name = |s: &'a Option<EffectSpec>| s.as_ref().map(|s| s.model.as_str());
        StageNames {
            normal: name(&spec.normal),
            damping: name(&spec.damping),
            tangential: name(&spec.tangential),
            rolling: name(&spec.rolling),
        }
    }
}

/// Generates, from the lists of core effects with a lane form, their registration
/// (`add_lane_effects`) and the search of the kernel for a law (`select_kernel`), which
/// instantiates the kernel for every combination: one normal and one tangential effect
/// of the lists, a damping and a rolling effect of the lists or none. Invoked once, in
/// `contact/mod.rs`.
macro_rules! lane_effects {
    (
        normal: [$($n:ty),* $(,)?],
        damping: [$($d:ty),* $(,)?],
        tangential: [$($t:ty),* $(,)?],
        rolling: [$($r:ty),* $(,)?] $(,)?
    ) => {
        /// Registers the core effects that have a lane form.
        fn add_lane_effects(r: &mut $crate::contact::EffectRegistry) {
            $(r.add::<$n>();)*
            $(r.add::<$d>();)*
            $(r.add::<$t>();)*
            $(r.add::<$r>();)*
        }

        /// The kernel of the law whose core stages are named `names`, with cohesion
        /// effect `C`; `None` where a stage names an effect without a lane form.
        pub(crate) fn select_kernel<C: $crate::contact::batch::LaneCohesion>(
            names: &$crate::contact::batch::StageNames,
        ) -> Option<$crate::contact::batch::KernelFns> {
            use $crate::contact::EffectFactory;
            use $crate::contact::batch::{KernelFns, LaneCohesion, LaneStage, NoStage, StageNames};
            fn normal<C: LaneCohesion>(s: &StageNames) -> Option<KernelFns> {
                $(if s.normal == Some(<$n as EffectFactory>::KEYWORD) {
                    return damping::<C, $n>(s);
                })*
                None
            }
            fn damping<C: LaneCohesion, N: LaneStage>(s: &StageNames) -> Option<KernelFns> {
                if s.damping.is_none() {
                    return tangential::<C, N, NoStage>(s);
                }
                $(if s.damping == Some(<$d as EffectFactory>::KEYWORD) {
                    return tangential::<C, N, $d>(s);
                })*
                None
            }
            fn tangential<C: LaneCohesion, N: LaneStage, D: LaneStage>(s: &StageNames) -> Option<KernelFns> {
                $(if s.tangential == Some(<$t as EffectFactory>::KEYWORD) {
                    return rolling::<C, N, D, $t>(s);
                })*
                None
            }
            fn rolling<C: LaneCohesion, N: LaneStage, D: LaneStage, T: LaneStage>(s: &StageNames) -> Option<KernelFns> {
                if s.rolling.is_none() {
                    return Some(KernelFns::of::<(N, D, C, T, NoStage)>());
                }
                $(if s.rolling == Some(<$r as EffectFactory>::KEYWORD) {
                    return Some(KernelFns::of::<(N, D, C, T, $r)>());
                })*
                None
            }
            normal::<C>(names)
        }
    };
}
pub(crate) use lane_effects;

/// The batch kernel of one cohesion effect, compiled for every combination of the core
/// effects (made by [`CohesionKernel::of`], in the crate that defines the effect).
#[derive(Clone, Copy)]
pub struct CohesionKernel {
    keyword: &'static str,
    select: fn(&StageNames) -> Option<KernelFns>,
}

impl CohesionKernel {
    /// The kernel with cohesion effect `C`.
    pub fn of<C: LaneCohesion + EffectFactory>() -> Self {
        assert!(C::SLOTS <= COHESION_SLOTS, "`{}` keeps more history than a batch lane holds", C::KEYWORD);
        CohesionKernel { keyword: C::KEYWORD, select: super::select_kernel::<C> }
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

/// Which kernel a batched law runs: its core effects (normal, damping, tangential,
/// rolling) and, if any, its cohesion effect. A simulation batches the laws of one
/// kernel.
#[derive(Clone, Copy)]
pub struct BatchKernel {
    /// The cohesion effect.
    pub cohesion: Option<CohesionKernel>,
    fns: KernelFns,
}

impl BatchKernel {
    /// The kernel of a law with core stages `names` and cohesion effect `cohesion`, when
    /// every one has a lane form.
    pub fn select(names: &StageNames, cohesion: Option<CohesionKernel>) -> Option<Self> {
        let fns = match cohesion {
            Some(c) => (c.select)(names)?,
            None => super::select_kernel::<NoCohesion>(names)?,
        };
        Some(BatchKernel { cohesion, fns })
    }

    /// History slots per contact (all stages).
    pub fn slots(&self) -> usize {
        self.fns.slots
    }

    /// Whether a lane reads [`PairInput::inv_inertia_sum`].
    pub fn reads_inertia(&self) -> bool {
        self.fns.reads_inertia
    }

    /// The keywords of the normal, damping, tangential and rolling effects ("none" for
    /// a stage the law leaves out).
    pub fn keywords(&self) -> [&'static str; 4] {
        self.fns.names
    }

    /// The lane constants of the law `spec` for `pair`, but for the cohesion stage's
    /// (the cohesion effect's [`LaneCohesion::lane_params`], set with
    /// [`BatchParams::with_cohesion`]). The law must have been built from `spec` (so it
    /// is valid).
    pub fn params(&self, spec: &LawSpec, pair: &PairProperties) -> Result<BatchParams, ConfigError> {
        (self.fns.params)(spec, pair)
    }
}

impl From<BatchRolling> for BatchKernel {
    /// The core law hertz + restitution + mindlin with `rolling`.
    fn from(rolling: BatchRolling) -> Self {
        let rolling = match rolling {
            BatchRolling::None => None,
            BatchRolling::ConstantTorque => Some(super::rolling::constant_torque::ConstantTorqueRolling::KEYWORD),
            BatchRolling::Epsd2 => Some(super::rolling::epsd2::Epsd2Rolling::KEYWORD),
        };
        let names = StageNames {
            normal: Some(super::normal::hertz::HertzNormal::KEYWORD),
            damping: Some(super::damping::restitution::RestitutionDamping::KEYWORD),
            tangential: Some(super::tangential::mindlin::MindlinTangential::KEYWORD),
            rolling,
        };
        BatchKernel::select(&names, None).expect("the core laws batch")
    }
}

impl PartialEq for BatchKernel {
    /// Kernels of the same effects are the same kernel.
    fn eq(&self, other: &Self) -> bool {
        self.fns.names == other.fns.names && self.cohesion == other.cohesion
    }
}

impl std::fmt::Debug for BatchKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [n, d, t, r] = self.fns.names;
        let c = self.cohesion.map_or("none", |c| c.keyword);
        write!(f, "BatchKernel({n}, {d}, {c}, {t}, {r})")
    }
}

/// The constants of one contact law, as a batch lane needs them: each stage's
/// [`LaneEffect::lane_params`] (or [`LaneCohesion::lane_params`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BatchParams {
    /// By stage: normal, damping, cohesion, tangential, rolling.
    pub stages: [[f64; LANE_PARAMS]; 5],
}

impl BatchParams {
    /// These constants with the cohesion stage's `p`.
    pub fn with_cohesion(mut self, p: [f64; COHESION_PARAMS]) -> Self {
        self.stages[COHESION] = p;
        self
    }
}

fn params<S: Stages>(spec: &LawSpec, pair: &PairProperties) -> Result<BatchParams, ConfigError> {
    let mut stages = [[0.0; LANE_PARAMS]; 5];
    stages[NORMAL] = S::Normal::stage_params(spec.normal.as_ref(), pair)?;
    stages[DAMPING] = S::Damping::stage_params(spec.damping.as_ref(), pair)?;
    stages[TANGENTIAL] = S::Tangential::stage_params(spec.tangential.as_ref(), pair)?;
    stages[ROLLING] = S::Rolling::stage_params(spec.rolling.as_ref(), pair)?;
    Ok(BatchParams { stages })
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

/// The effective radius r_i r_j / (r_i + r_j) and mass 1 / (1/m_i + 1/m_j) of a pair,
/// in the operations of [`ContactKinematics::between`](crate::contact::ContactKinematics::between),
/// so that every path gives the same bits. Computed per contact: a per-pair array of
/// them, filled at list builds, was no faster (interleaved runs at 20k and 1M) and held
/// 58 bytes per particle.
#[inline(always)]
pub(crate) fn effective(r_i: f64, r_j: f64, inv_mass_i: f64, inv_mass_j: f64) -> (f64, f64) {
    (r_i * r_j / (r_i + r_j), 1.0 / (inv_mass_i + inv_mass_j))
}

/// The particle arrays a batch's lanes are filled from ([`ContactBatch::gather`]), all
/// of one length.
pub(crate) struct LaneSources<'a> {
    pub vel: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub vel_pred: &'a [Vec3],
    pub omega_pred: &'a [Vec3],
    pub radius: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
}

impl LaneSources<'_> {
    /// What a lane reads for the pair (i, j) at separation `delta`, with the effective
    /// radius and mass of [`effective`], 1/I_i + 1/I_j only with `reads_inertia` (0
    /// otherwise), and the predicted velocities only with `predicted` (0 otherwise: for
    /// lanes that take the half-step ones, [`ContactBatch::predict_velocities`]).
    ///
    /// # Safety
    /// `i` and `j` are below the length of every array.
    #[inline(always)]
    pub(crate) unsafe fn pair_input(&self, i: usize, j: usize, delta: Vec3, reads_inertia: bool, predicted: bool) -> PairInput {
        // SAFETY: the caller's contract.
        let at = |a: &[Vec3], x: usize| unsafe { *a.get_unchecked(x) };
        let at_f = |a: &[f64], x: usize| unsafe { *a.get_unchecked(x) };
        let (r_i, r_j) = (at_f(self.radius, i), at_f(self.radius, j));
        let (r_eff, m_eff) = effective(r_i, r_j, at_f(self.inv_mass, i), at_f(self.inv_mass, j));
        PairInput {
            delta,
            r_i,
            r_j,
            r_eff,
            m_eff,
            inv_inertia_sum: if reads_inertia { at_f(self.inv_inertia, i) + at_f(self.inv_inertia, j) } else { 0.0 },
            dv: at(self.vel, i) - at(self.vel, j),
            w_i: at(self.omega, i),
            w_j: at(self.omega, j),
            dv_pred: if predicted { at(self.vel_pred, i) - at(self.vel_pred, j) } else { Vec3::zeros() },
            w_i_pred: if predicted { at(self.omega_pred, i) } else { Vec3::zeros() },
            w_j_pred: if predicted { at(self.omega_pred, j) } else { Vec3::zeros() },
        }
    }

    /// The number of particles, checked to be that of every array.
    pub fn len(&self) -> usize {
        let n = self.vel.len();
        let vecs = [self.omega.len(), self.vel_pred.len(), self.omega_pred.len()];
        let scalars = [self.radius.len(), self.inv_mass.len(), self.inv_inertia.len()];
        assert!(vecs.iter().chain(&scalars).all(|&l| l == n), "every lane source has one entry per particle");
        n
    }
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
    /// Each stage's constants ([`BatchParams::stages`]).
    params: [[Lanes; LANE_PARAMS]; 5],
    /// [`LaneCohesion::prepare`] of each lane.
    aux: Lanes,
    /// Contact history before the step, in the law's order (each stage's slots, in
    /// stage order: for the core effects, the cohesion effect's, the tangential spring
    /// (3) and, for `epsd2`, the rolling spring (3)).
    pub state: [Lanes; STATE_SLOTS],
    /// The history after the step (same slots; the input is left as it was).
    pub state_out: [Lanes; STATE_SLOTS],
    /// Whether the lane is in contact. Inactive lanes have their history zeroed and no
    /// force.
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
    /// Whether some lane is expected to slide ([`expect_sliding`](Self::expect_sliding)).
    sliding_expected: bool,
    /// Whether the pair kernel leaves the losses out ([`book_losses`](Self::book_losses)).
    skip_losses: bool,
    /// Whether pair lanes take the half-step velocities for the predicted ones
    /// ([`predict_velocities`](Self::predict_velocities)).
    skip_prediction: bool,
    /// Particle-wall lanes only: each lane's distance from the surface to the centre
    /// (input, [`set_wall`](Self::set_wall)) [m] ...
    wall_distance: Lanes,
    /// ... and, out, the rolling torque on the particle [N m] ...
    pub rolling_torque: Lanes3,
    /// ... the tangential stiffness
    /// ([`ContactLoad::tangential_stiffness`](crate::contact::ContactLoad::tangential_stiffness))
    /// [N/m] ...
    pub tangential_stiffness: Lanes,
    /// ... and the overlap [m]: with the radius and the history, what the core law's
    /// energies read ([`ContactLaw::energies`](crate::contact::ContactLaw::energies)).
    pub wall_overlap: Lanes,
}

impl ContactBatch {
    /// Tells the next evaluation whether some lane will probably slide (its contact slid
    /// at the last step): then the kernel runs its full pass alone, not the pass without
    /// the Coulomb branch first (see `evaluate_springs`). The result is the same bits
    /// either way; a flowing pile, where most batches hold a sliding contact, saves the
    /// first pass.
    #[inline(always)]
    pub fn expect_sliding(&mut self, yes: bool) {
        self.sliding_expected = yes;
    }

    /// Whether the next evaluations of pair lanes book the energy their contacts
    /// dissipate (the default) into [`damping_loss`](Self::damping_loss) and
    /// [`friction_loss`](Self::friction_loss). Without, those stay zero and the kernel
    /// skips what only they need (a quarter of the core law's operations, a square root
    /// and a division a lane); forces, torques and histories are the same bits either way.
    /// Particle-wall lanes ([`evaluate_walls`](Self::evaluate_walls)) always book them.
    /// The module's example evaluates a contact both ways.
    #[inline(always)]
    pub fn book_losses(&mut self, yes: bool) {
        self.skip_losses = !yes;
    }

    /// Whether the next evaluations of pair lanes take the velocity-dependent forces
    /// (dashpots, the friction and rolling work) at the lanes' predicted velocities (the
    /// default) or at their half-step ones, which then stand in for the predicted lanes,
    /// unread (so they need not be set). Without booked losses the kernel then computes
    /// one relative velocity a lane instead of two. Particle-wall lanes always read
    /// their predicted lanes.
    /// ([`RunSettings::predict_velocities`](crate::scene::RunSettings::predict_velocities)
    /// tells what either choice costs in accuracy.)
    #[inline(always)]
    pub fn predict_velocities(&mut self, yes: bool) {
        self.skip_prediction = !yes;
    }

    /// Sets the law constants of lane `l` (they stay until set again).
    #[inline(always)]
    pub fn set_params(&mut self, l: usize, q: &BatchParams) {
        for (lanes, p) in self.params.iter_mut().zip(&q.stages) {
            for (c, &v) in p.iter().enumerate() {
                lanes[c][l] = v;
            }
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

    /// Loads lane `l` with a particle-wall contact for [`evaluate_walls`](Self::evaluate_walls):
    /// the particle is body i, and `p` holds `delta` = the normal times `distance`
    /// (the surface point to the centre), `r_j` = 0, the particle's radius, mass and
    /// 1/I as `r_eff`, `m_eff` and `inv_inertia_sum`, `dv` its velocity less the wall's
    /// at the contact point and `w_j` the wall's spin (as
    /// [`ContactKinematics::against_wall`](crate::contact::ContactKinematics::against_wall)
    /// takes them).
    #[inline(always)]
    pub fn set_wall(&mut self, l: usize, p: &PairInput, distance: f64, state: &[f64]) {
        self.set(l, p, state);
        self.wall_distance[l] = distance;
    }

    /// [`set`](Self::set) with a history of a length known at compile time (the pair
    /// loop's fast path: no length checks per slot); without `predicted`, the predicted
    /// velocities are left as they were (lanes that take the half-step ones).
    #[inline(always)]
    pub(crate) fn set_array<const S: usize>(&mut self, l: usize, p: &PairInput, state: &[f64; S], predicted: bool) {
        self.set_delta(l, &p.delta);
        self.set_bodies_of(l, p, predicted);
        for (c, &v) in state.iter().enumerate().take(STATE_SLOTS) {
            self.state[c][l] = v;
        }
    }

    #[inline(always)]
    fn set_pair(&mut self, l: usize, p: &PairInput) {
        self.set_delta(l, &p.delta);
        self.set_bodies(l, p);
    }

    /// [`set_pair`](Self::set_pair) but for the separation.
    #[inline(always)]
    fn set_bodies(&mut self, l: usize, p: &PairInput) {
        self.set_bodies_of(l, p, true);
    }

    /// [`set_bodies`](Self::set_bodies), the predicted velocities only with `predicted`.
    #[inline(always)]
    fn set_bodies_of(&mut self, l: usize, p: &PairInput, predicted: bool) {
        for c in 0..3 {
            self.dv[c][l] = p.dv[c];
            self.w_i[c][l] = p.w_i[c];
            self.w_j[c][l] = p.w_j[c];
            if predicted {
                self.dv_pred[c][l] = p.dv_pred[c];
                self.w_i_pred[c][l] = p.w_i_pred[c];
                self.w_j_pred[c][l] = p.w_j_pred[c];
            }
        }
        self.r_i[l] = p.r_i;
        self.r_j[l] = p.r_j;
        self.r_eff[l] = p.r_eff;
        self.m_eff[l] = p.m_eff;
        self.inv_inertia_sum[l] = p.inv_inertia_sum;
    }

    /// Sets lane `l`'s separation x_i - x_j (minimum-imaged) alone, for
    /// [`gather`](Self::gather).
    #[inline(always)]
    pub(crate) fn set_delta(&mut self, l: usize, d: &Vec3) {
        for c in 0..3 {
            self.delta[c][l] = d[c];
        }
    }

    /// Fills every lane, but for its separation ([`set_delta`](Self::set_delta)), with
    /// what [`set_array`](Self::set_array) stores for the particles `i[l]` and `j[l]` of
    /// `src` and the history of pair `pair[l]` in `state` (`S` slots per pair): with
    /// AVX-512, eight lanes at a time by vector gathers, where scalar code loads and
    /// stores each of some forty numbers per lane on its own. The effective radius and
    /// mass are [`effective`]'s, and 1/I_i + 1/I_j is read only with `reads_inertia` (0
    /// otherwise), as the pair loop fills them lane by lane.
    ///
    /// # Safety
    /// Every `i[l]` and `j[l]` is below the length of every array of `src`, every
    /// `pair[l]` is below `state.len() / S`, and `3 * src.vel.len()` and `state.len()`
    /// fit in an `i32` (the gathers' offsets). Lanes the caller will ignore must name
    /// valid particles and pairs too.
    #[inline(always)]
    pub(crate) unsafe fn gather<const S: usize>(
        &mut self,
        src: &LaneSources,
        i: &[u32; LANES],
        j: &[u32; LANES],
        pair: &[u32; LANES],
        state: &[f64],
        reads_inertia: bool,
    ) {
        debug_assert!(i.iter().chain(j).all(|&x| (x as usize) < src.len()) && pair.iter().all(|&k| (k as usize + 1) * S <= state.len()));
        #[cfg(target_arch = "x86_64")]
        if simd::level() == simd::Level::Avx512 {
            // SAFETY: the CPU has AVX-512 (checked at run time); the caller's contract.
            return unsafe { simd::gather_avx512::<S>(self, src, i, j, pair, state, reads_inertia) };
        }
        for l in 0..LANES {
            let (i, j, k) = (i[l] as usize, j[l] as usize, pair[l] as usize);
            // SAFETY: the caller's contract.
            let input = unsafe { src.pair_input(i, j, Vec3::zeros(), reads_inertia, true) };
            self.set_bodies(l, &input);
            for c in 0..S.min(STATE_SLOTS) {
                // SAFETY: the caller's contract.
                self.state[c][l] = unsafe { *state.get_unchecked(k * S + c) };
            }
        }
    }

    /// The energy the springs of lane `l` held at the last step, lost when its contact
    /// ended (an inactive lane drops its history): the damping, tangential and rolling
    /// effects' own `apply` on a contact that ended, with the lane's kinematics. Rare, so
    /// kept out of the kernel.
    pub fn released_energy(&self, l: usize, kernel: impl Into<BatchKernel>, dt: f64) -> f64 {
        (kernel.into().fns.released)(self, l, dt)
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
        (kernel.into().fns.run)(self, dt, spring_dt);
    }

    /// [`evaluate_springs`](Self::evaluate_springs) on lanes of particle-wall contacts
    /// ([`set_wall`](Self::set_wall)): the kinematics of
    /// [`ContactKinematics::against_wall`](crate::contact::ContactKinematics::against_wall)
    /// with its prediction (the given distance, the particle's lever arm reaching the
    /// surface, none for the wall), so that each lane gives the bits of the law on one
    /// contact, and [`rolling_torque`](Self::rolling_torque),
    /// [`tangential_stiffness`](Self::tangential_stiffness) and
    /// [`wall_overlap`](Self::wall_overlap) set. Kernels with a
    /// cohesion stage are not for walls (their reach needs the wall's own search).
    #[inline]
    pub fn evaluate_walls(&mut self, kernel: impl Into<BatchKernel>, dt: f64, spring_dt: f64) {
        (kernel.into().fns.run_walls)(self, dt, spring_dt);
    }

    /// [`LaneCohesion::prepare`] of every lane, one at a time (rarely more than a test);
    /// the cohesion history starts at slot `c0`.
    #[inline(always)]
    fn prepare<C: LaneCohesion>(&mut self, c0: usize) {
        if !C::PREPARES {
            return;
        }
        for l in 0..LANES {
            let p = self.param(COHESION, l);
            let s = self.history::<COHESION_SLOTS>(c0, C::SLOTS, l);
            let (dx, dy, dz) = (self.delta[0][l], self.delta[1][l], self.delta[2][l]);
            let rs = self.r_i[l] + self.r_j[l];
            // Overlap >= 0 (rs - sqrt(d2) >= 0) implies this, whatever the rounding.
            let may_touch = dx * dx + dy * dy + dz * dz <= rs * rs * (1.0 + 1e-12);
            self.aux[l] = C::prepare(&p, self.r_eff[l], &s, may_touch);
        }
    }

    /// The constants of stage `stage` in lane `l`.
    #[inline(always)]
    fn param(&self, stage: usize, l: usize) -> [f64; LANE_PARAMS] {
        std::array::from_fn(|c| self.params[stage][c][l])
    }

    /// `len` history slots from slot `off` of lane `l` (zeros after them).
    #[inline(always)]
    fn history<const M: usize>(&self, off: usize, len: usize, l: usize) -> [f64; M] {
        std::array::from_fn(|c| if c < len { self.state[(off + c).min(STATE_SLOTS - 1)][l] } else { 0.0 })
    }

    /// Stores `len` history slots from slot `off` of lane `l`, zeroed if the contact
    /// is not active (`law.rs`: the history of a contact that ended is dropped).
    #[inline(always)]
    fn store_history(&mut self, off: usize, len: usize, l: usize, s: &[f64], active: bool) {
        for (c, &x) in s.iter().enumerate().take(len) {
            self.state_out[(off + c).min(STATE_SLOTS - 1)][l] = if active { x } else { 0.0 };
        }
    }

    /// The kinematics of lane `l` (`kinematics.rs`: `ContactKinematics::between` and
    /// `with_prediction`, the same operations in the same order).
    #[inline(always)]
    fn kinematics(&self, l: usize, dt: f64, spring_dt: f64) -> ContactKinematics {
        if self.skip_prediction {
            self.kinematics_of::<false, false>(l, dt, spring_dt)
        } else {
            self.kinematics_of::<false, true>(l, dt, spring_dt)
        }
    }

    /// [`kinematics`](Self::kinematics), or with `WALL` those of
    /// `ContactKinematics::against_wall` and `with_prediction`, the same operations in
    /// the same order: the lane's distance, r_j = 0, the lever arms r_i - overlap and 0,
    /// the wall's spin left out of the half-step velocity (as `against_wall` has it) and
    /// taken with its lever arm 0 into the predicted one (as `with_prediction` does).
    #[inline(always)]
    ///
    /// Without `PREDICTS` (pair lanes only), the half-step velocities stand in for the
    /// predicted ones: the same bits as predicted lanes that hold them.
    fn kinematics_of<const WALL: bool, const PREDICTS: bool>(&self, l: usize, dt: f64, spring_dt: f64) -> ContactKinematics {
        let (dx, dy, dz) = (self.delta[0][l], self.delta[1][l], self.delta[2][l]);
        let dist = if WALL { self.wall_distance[l] } else { (dx * dx + dy * dy + dz * dz).sqrt() };
        let (r_i, r_j) = (self.r_i[l], self.r_j[l]);
        let inv_dist = 1.0 / dist;
        let (nx, ny, nz) = (dx * inv_dist, dy * inv_dist, dz * inv_dist);
        let overlap = if WALL { r_i - dist } else { r_i + r_j - dist };
        let (lever_i, lever_j) = if WALL { (r_i - overlap, 0.0) } else { (r_i - 0.5 * overlap, r_j - 0.5 * overlap) };
        let rel = |dv: &Lanes3, wi: &Lanes3, wj: &Lanes3, with_j: bool| {
            let arm = |c: usize| if with_j { wi[c][l] * lever_i + wj[c][l] * lever_j } else { wi[c][l] * lever_i };
            let (ax, ay, az) = (arm(0), arm(1), arm(2));
            let vx = dv[0][l] - (ay * nz - az * ny);
            let vy = dv[1][l] - (az * nx - ax * nz);
            let vz = dv[2][l] - (ax * ny - ay * nx);
            let vn = vx * nx + vy * ny + vz * nz;
            (vn, Vec3::new(vx - nx * vn, vy - ny * vn, vz - nz * vn))
        };
        let (v_n, v_t) = rel(&self.dv, &self.w_i, &self.w_j, !WALL);
        let (v_n_pred, v_t_pred) = if PREDICTS { rel(&self.dv_pred, &self.w_i_pred, &self.w_j_pred, true) } else { (v_n, v_t) };
        let diff = |a: &Lanes3, b: &Lanes3| Vec3::new(a[0][l] - b[0][l], a[1][l] - b[1][l], a[2][l] - b[2][l]);
        let omega_rel = diff(&self.w_i, &self.w_j);
        ContactKinematics {
            normal: Vec3::new(nx, ny, nz),
            overlap,
            r_eff: self.r_eff[l],
            m_eff: self.m_eff[l],
            // Computed only where a stage reads it (`LaneEffect::READS_INERTIA`).
            i_eff: 1.0 / self.inv_inertia_sum[l],
            lever_i,
            lever_j,
            v_n,
            v_t,
            omega_rel,
            v_n_pred,
            v_t_pred,
            omega_rel_pred: if PREDICTS { diff(&self.w_i_pred, &self.w_j_pred) } else { omega_rel },
            dt,
            spring_dt,
        }
    }

    /// Whether the cohesion stage of any lane acts ([`LaneCohesion::acts`]; lanes left
    /// empty count too, which is only ever more work).
    #[inline(always)]
    fn cohesion_acts<S: Stages>(&self) -> bool {
        (0..LANES).any(|l| <S::Cohesion as LaneCohesion>::acts(&self.param(COHESION, l)))
    }

    /// The kernel of stages `S`.
    ///
    /// Sliding is rare where the kernel matters (packed beds: 0.15 % of the contacts of
    /// the settled bed, 1 % of its batches), so a first pass leaves the Coulomb branch
    /// (a square root and two divisions) out and says whether any lane slides; only then
    /// is the batch evaluated again, in full (the input history is never overwritten).
    /// Lanes that do not slide get the same bits either way. Where a lane is expected to
    /// slide ([`expect_sliding`](Self::expect_sliding)), the full pass runs alone.
    ///
    /// `COHESIVE`: whether the cohesion stage is evaluated ([`cohesion_acts`](Self::cohesion_acts)).
    #[inline(always)]
    fn run<S: Stages, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
        &mut self,
        dt: f64,
        spring_dt: f64,
    ) {
        if self.sliding_expected || self.lanes::<S, false, WALL, COHESIVE, ACCOUNTS, PREDICTS>(dt, spring_dt) {
            self.lanes::<S, true, WALL, COHESIVE, ACCOUNTS, PREDICTS>(dt, spring_dt);
        }
    }

    /// One pass over the lanes: kinematics, then each stage's lane function in stage
    /// order; `COULOMB`: whether the Coulomb branch is evaluated
    /// ([`LaneMode::coulomb`]). Returns whether any lane slides.
    #[inline(always)]
    fn lanes<S: Stages, const COULOMB: bool, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
        &mut self,
        dt: f64,
        spring_dt: f64,
    ) -> bool {
        type C<S> = <S as Stages>::Cohesion;
        let mode = LaneMode { coulomb: COULOMB, held_apart: C::<S>::HOLDS_APART, accounts: ACCOUNTS };
        let [n0, d0, c0, t0, r0, _] = offsets::<S>();
        let (ns, ds, cs, ts, rs) = (
            <S::Normal as LaneEffect>::SLOTS,
            <S::Damping as LaneEffect>::SLOTS,
            C::<S>::SLOTS,
            <S::Tangential as LaneEffect>::SLOTS,
            <S::Rolling as LaneEffect>::SLOTS,
        );
        let mut any_sliding = false;
        for l in 0..LANES {
            let k = self.kinematics_of::<WALL, PREDICTS>(l, dt, spring_dt);
            let mut load = LaneLoad::default();
            let mut normal = self.history::<LANE_SLOTS>(n0, ns, l);
            S::Normal::from_lane_params(&self.param(NORMAL, l)).lane(&k, &mut normal, &mut load, mode);
            let mut damping = self.history::<LANE_SLOTS>(d0, ds, l);
            S::Damping::from_lane_params(&self.param(DAMPING, l)).lane(&k, &mut damping, &mut load, mode);
            let mut cohesion = self.history::<COHESION_SLOTS>(c0, cs, l);
            let geometry = LaneGeometry { overlap: k.overlap, r_eff: k.r_eff, lever_i: k.lever_i, lever_j: k.lever_j };
            let mut n = NormalLane {
                active: load.active,
                normal_elastic: load.normal_elastic,
                normal_damping: load.normal_damping,
                normal_cohesion: load.normal_cohesion,
                has_friction_load: load.has_friction_load,
                friction_load: load.friction_load,
            };
            if COHESIVE {
                C::<S>::lane(&self.param(COHESION, l), &geometry, self.aux[l], &mut cohesion, &mut n);
            }
            (load.active, load.normal_elastic, load.normal_damping, load.normal_cohesion) =
                (n.active, n.normal_elastic, n.normal_damping, n.normal_cohesion);
            (load.has_friction_load, load.friction_load) = (n.has_friction_load, n.friction_load);
            let mut tangential = self.history::<LANE_SLOTS>(t0, ts, l);
            S::Tangential::from_lane_params(&self.param(TANGENTIAL, l)).lane(&k, &mut tangential, &mut load, mode);
            let mut rolling = self.history::<LANE_SLOTS>(r0, rs, l);
            S::Rolling::from_lane_params(&self.param(ROLLING, l)).lane(&k, &mut rolling, &mut load, mode);
            any_sliding |= load.sliding;

            // law.rs (history reset) and the pair loop (force and torques on i and j).
            let active = load.active;
            self.active[l] = active;
            self.sliding[l] = load.sliding;
            self.store_history(n0, ns, l, &normal, active);
            self.store_history(d0, ds, l, &damping, active);
            self.store_history(c0, cs, l, &cohesion, active);
            self.store_history(t0, ts, l, &tangential, active);
            self.store_history(r0, rs, l, &rolling, active);
            let normal_force = load.normal_force();
            let (n, f, m) = (k.normal, load.tangential, load.rolling_torque);
            self.tangential[0][l] = f.x;
            self.tangential[1][l] = f.y;
            self.tangential[2][l] = f.z;
            self.force[0][l] = n.x * normal_force + f.x;
            self.force[1][l] = n.y * normal_force + f.y;
            self.force[2][l] = n.z * normal_force + f.z;
            let (cx, cy, cz) = (n.y * f.z - n.z * f.y, n.z * f.x - n.x * f.z, n.x * f.y - n.y * f.x);
            self.torque_i[0][l] = m.x - cx * k.lever_i;
            self.torque_i[1][l] = m.y - cy * k.lever_i;
            self.torque_i[2][l] = m.z - cz * k.lever_i;
            self.torque_j[0][l] = -m.x - cx * k.lever_j;
            self.torque_j[1][l] = -m.y - cy * k.lever_j;
            self.torque_j[2][l] = -m.z - cz * k.lever_j;
            self.damping_loss[l] = load.damping_loss;
            self.friction_loss[l] = load.friction_loss;
            if WALL {
                self.rolling_torque[0][l] = m.x;
                self.rolling_torque[1][l] = m.y;
                self.rolling_torque[2][l] = m.z;
                self.tangential_stiffness[l] = load.tangential_stiffness;
                self.wall_overlap[l] = k.overlap;
            }
        }
        any_sliding
    }
}

/// [`ContactBatch::released_energy`] with stages `S`.
fn released<S: Stages>(b: &ContactBatch, l: usize, dt: f64) -> f64 {
    let k = b.kinematics(l, dt, dt);
    let mut state: [f64; STATE_SLOTS] = std::array::from_fn(|c| b.state[c][l]);
    let [_, d0, _, t0, r0, end] = offsets::<S>();
    let mut load = ContactLoad::default();
    S::Damping::from_lane_params(&b.param(DAMPING, l)).apply(&k, &mut state[d0..t0], &mut load);
    S::Tangential::from_lane_params(&b.param(TANGENTIAL, l)).apply(&k, &mut state[t0..r0], &mut load);
    S::Rolling::from_lane_params(&b.param(ROLLING, l)).apply(&k, &mut state[r0..end], &mut load);
    load.damping_loss + load.friction_loss
}

/// The kernel of stages `S` on the widest SIMD the CPU has.
fn dispatch<S: Stages, const WALL: bool>(b: &mut ContactBatch, dt: f64, spring_dt: f64) {
    b.prepare::<S::Cohesion>(offsets::<S>()[2]);
    // Particle-wall lanes always book their losses and read their predicted lanes (the
    // walls' pass is a small part of a step), so only the pair kernel has forms
    // without them; booking pair lanes without a prediction get the half-step lanes
    // copied into the predicted ones (the same bits as the form without, one form fewer).
    let (accounts, predicts) = (WALL || !b.skip_losses, WALL || !b.skip_prediction);
    if accounts && !predicts {
        (b.dv_pred, b.w_i_pred, b.w_j_pred) = (b.dv, b.w_i, b.w_j);
    }
    match (b.cohesion_acts::<S>(), accounts, predicts) {
        (true, true, _) => evaluate::<S, WALL, true, true, true>(b, dt, spring_dt),
        (false, true, _) => evaluate::<S, WALL, false, true, true>(b, dt, spring_dt),
        (true, false, true) => evaluate::<S, false, true, false, true>(b, dt, spring_dt),
        (false, false, true) => evaluate::<S, false, false, false, true>(b, dt, spring_dt),
        (true, false, false) => evaluate::<S, false, true, false, false>(b, dt, spring_dt),
        (false, false, false) => evaluate::<S, false, false, false, false>(b, dt, spring_dt),
    }
}

/// [`ContactBatch::run`] on the widest SIMD the CPU has. Each kernel stays a function
/// of its own (the SIMD ones by their target features), so that the compiler
/// vectorises each: with both kernels of a law inlined into one function, one of them
/// came out scalar.
#[inline(always)]
fn evaluate<S: Stages, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
    b: &mut ContactBatch,
    dt: f64,
    spring_dt: f64,
) {
    #[cfg(target_arch = "x86_64")]
    match simd::level() {
        // SAFETY: the CPU supports the instruction set (checked at run time).
        simd::Level::Avx512 => return unsafe { simd::evaluate_avx512::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(b, dt, spring_dt) },
        simd::Level::Avx2 => return unsafe { simd::evaluate_avx2::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(b, dt, spring_dt) },
        simd::Level::Portable => {}
    }
    evaluate_portable::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(b, dt, spring_dt);
}

/// [`evaluate`] without a target feature.
#[inline(never)]
fn evaluate_portable<S: Stages, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
    b: &mut ContactBatch,
    dt: f64,
    spring_dt: f64,
) {
    b.run::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(dt, spring_dt);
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
    use super::{ContactBatch, LANES, LaneSources, STATE_SLOTS, Stages};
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
    pub(super) unsafe fn evaluate_avx2<S: Stages, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
        b: &mut ContactBatch,
        dt: f64,
        spring_dt: f64,
    ) {
        b.run::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(dt, spring_dt);
    }

    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn evaluate_avx512<S: Stages, const WALL: bool, const COHESIVE: bool, const ACCOUNTS: bool, const PREDICTS: bool>(
        b: &mut ContactBatch,
        dt: f64,
        spring_dt: f64,
    ) {
        b.run::<S, WALL, COHESIVE, ACCOUNTS, PREDICTS>(dt, spring_dt);
    }

    /// [`ContactBatch::gather`] by AVX-512 gathers: the same loads and the same
    /// operations (a subtraction, a sum, two divisions) as its lane-by-lane form, so the
    /// same bits.
    ///
    /// # Safety
    /// The CPU has AVX-512F, and the contract of [`ContactBatch::gather`].
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub(super) unsafe fn gather_avx512<const S: usize>(
        b: &mut ContactBatch,
        src: &LaneSources,
        i: &[u32; LANES],
        j: &[u32; LANES],
        pair: &[u32; LANES],
        state: &[f64],
        reads_inertia: bool,
    ) {
        use std::arch::x86_64::*;
        const { assert!(LANES == 8, "one AVX-512 register of f64 per lane field") };
        // SAFETY: the caller's contract (every offset below names an element of its array).
        unsafe {
            // Eight f64 from `a` at element offsets `idx` (+ `c`).
            macro_rules! gather {
                ($a:expr, $idx:expr, $c:expr) => {
                    _mm512_i32gather_pd::<8>($idx, ($a.as_ptr() as *const f64).add($c))
                };
            }
            macro_rules! store {
                ($out:expr, $v:expr) => {
                    _mm512_storeu_pd($out.as_mut_ptr(), $v)
                };
            }
            let vi = _mm256_loadu_si256(i.as_ptr().cast());
            let vj = _mm256_loadu_si256(j.as_ptr().cast());
            let three = _mm256_set1_epi32(3);
            let (vi3, vj3) = (_mm256_mullo_epi32(vi, three), _mm256_mullo_epi32(vj, three));
            for c in 0..3 {
                store!(b.dv[c], _mm512_sub_pd(gather!(src.vel, vi3, c), gather!(src.vel, vj3, c)));
                store!(b.w_i[c], gather!(src.omega, vi3, c));
                store!(b.w_j[c], gather!(src.omega, vj3, c));
                store!(b.dv_pred[c], _mm512_sub_pd(gather!(src.vel_pred, vi3, c), gather!(src.vel_pred, vj3, c)));
                store!(b.w_i_pred[c], gather!(src.omega_pred, vi3, c));
                store!(b.w_j_pred[c], gather!(src.omega_pred, vj3, c));
            }
            let (r_i, r_j) = (gather!(src.radius, vi, 0), gather!(src.radius, vj, 0));
            store!(b.r_i, r_i);
            store!(b.r_j, r_j);
            // `effective`: r_i r_j / (r_i + r_j) and 1 / (1/m_i + 1/m_j).
            store!(b.r_eff, _mm512_div_pd(_mm512_mul_pd(r_i, r_j), _mm512_add_pd(r_i, r_j)));
            let inv_mass = _mm512_add_pd(gather!(src.inv_mass, vi, 0), gather!(src.inv_mass, vj, 0));
            store!(b.m_eff, _mm512_div_pd(_mm512_set1_pd(1.0), inv_mass));
            let inertia = if reads_inertia {
                _mm512_add_pd(gather!(src.inv_inertia, vi, 0), gather!(src.inv_inertia, vj, 0))
            } else {
                _mm512_setzero_pd()
            };
            store!(b.inv_inertia_sum, inertia);
            let vk = _mm256_mullo_epi32(_mm256_loadu_si256(pair.as_ptr().cast()), _mm256_set1_epi32(S as i32));
            for c in 0..S.min(STATE_SLOTS) {
                store!(b.state[c], gather!(state, vk, c));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{ContactLaw, EffectRegistry, LawSpec};
    use crate::material::{Interaction, Material};
    use crate::rng::SplitMix64;

    /// Lanes gathered from particle arrays ([`ContactBatch::gather`], AVX-512 where the
    /// CPU has it) evaluate to the same bits as lanes set one by one from the same
    /// numbers ([`ContactBatch::set_array`]), for 40 random batches of touching pairs
    /// with random histories, repeated particles and a partly filled last batch.
    #[test]
    fn gathered_lanes_give_the_bits_of_lanes_set_one_by_one() {
        let glass = Material::from_youngs("glass", 4.8e10, 0.2, 2800.0);
        let pair = PairProperties::new(&glass, &glass, &Interaction::new("glass", "glass", 0.5, 0.3, 0.01), false);
        let law = ContactLaw::build(&LawSpec::with_rolling("epsd2"), &pair, &EffectRegistry::with_core(), "law").unwrap();
        let (params, kernel) = law.batch_params().expect("the core law batches");
        const S: usize = 6;
        let mut rng = SplitMix64::new(7);
        let n = 50;
        let v3 = |rng: &mut SplitMix64, s: f64| Vec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s));
        let vel: Vec<Vec3> = (0..n).map(|_| v3(&mut rng, 0.3)).collect();
        let omega: Vec<Vec3> = (0..n).map(|_| v3(&mut rng, 20.0)).collect();
        let vel_pred: Vec<Vec3> = vel.iter().map(|v| v * 1.001).collect();
        let omega_pred: Vec<Vec3> = omega.iter().map(|w| w * 0.999).collect();
        let radius: Vec<f64> = (0..n).map(|_| rng.range(1e-3, 3e-3)).collect();
        let inv_mass: Vec<f64> = radius.iter().map(|r| 1.0 / (2800.0 * 4.19 * r * r * r)).collect();
        let inv_inertia: Vec<f64> = radius.iter().zip(&inv_mass).map(|(r, im)| im / (0.4 * r * r)).collect();
        let pairs = 30;
        let state: Vec<f64> = (0..pairs * S).map(|_| rng.range(-1e-6, 1e-6)).collect();
        let src = LaneSources {
            vel: &vel,
            omega: &omega,
            vel_pred: &vel_pred,
            omega_pred: &omega_pred,
            radius: &radius,
            inv_mass: &inv_mass,
            inv_inertia: &inv_inertia,
        };
        for round in 0..40 {
            let lanes = if round == 39 { 3 } else { LANES };
            let (mut set, mut gathered) = (ContactBatch::default(), ContactBatch::default());
            let (mut i, mut j, mut k) = ([0u32; LANES], [0u32; LANES], [0u32; LANES]);
            for l in 0..LANES {
                let (a, b) = ((rng.next_u64() % n as u64) as usize, (rng.next_u64() % n as u64) as usize);
                let p = (rng.next_u64() % pairs as u64) as usize;
                (i[l], j[l], k[l]) = (a as u32, b as u32, p as u32);
                // Overlapping by up to 1 % of the radii.
                let dir = v3(&mut rng, 1.0).normalize();
                let delta = dir * ((radius[a] + radius[b]) * rng.range(0.99, 1.0));
                let (r_eff, m_eff) = effective(radius[a], radius[b], inv_mass[a], inv_mass[b]);
                let input = PairInput {
                    delta,
                    r_i: radius[a],
                    r_j: radius[b],
                    r_eff,
                    m_eff,
                    inv_inertia_sum: 0.0,
                    dv: vel[a] - vel[b],
                    w_i: omega[a],
                    w_j: omega[b],
                    dv_pred: vel_pred[a] - vel_pred[b],
                    w_i_pred: omega_pred[a],
                    w_j_pred: omega_pred[b],
                };
                let history: &[f64; S] = state[p * S..p * S + S].try_into().unwrap();
                set.set_params(l, &params);
                gathered.set_params(l, &params);
                set.set_array(l, &input, history, true);
                gathered.set_delta(l, &delta);
            }
            assert!(!kernel.reads_inertia(), "epsd2 reads no inertia, so the sum is 0 on both sides");
            // SAFETY: every index is below its array's length.
            unsafe { gathered.gather::<S>(&src, &i, &j, &k, &state, false) };
            set.evaluate(kernel, 1e-7);
            gathered.evaluate(kernel, 1e-7);
            for l in 0..lanes {
                assert_eq!(set.active[l], gathered.active[l]);
                for c in 0..3 {
                    assert_eq!(set.force[c][l].to_bits(), gathered.force[c][l].to_bits(), "round {round}, lane {l}");
                    assert_eq!(set.torque_i[c][l].to_bits(), gathered.torque_i[c][l].to_bits());
                    assert_eq!(set.torque_j[c][l].to_bits(), gathered.torque_j[c][l].to_bits());
                }
                for c in 0..S {
                    assert_eq!(set.state_out[c][l].to_bits(), gathered.state_out[c][l].to_bits());
                }
                assert_eq!(set.damping_loss[l].to_bits(), gathered.damping_loss[l].to_bits());
                assert_eq!(set.friction_loss[l].to_bits(), gathered.friction_loss[l].to_bits());
            }
            assert!((0..lanes).any(|l| set.active[l]), "some lanes touch");
        }
    }
}
