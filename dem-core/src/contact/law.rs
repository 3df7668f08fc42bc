use super::batch::{BatchKernel, BatchParams, StageNames};
use super::damping::restitution::RestitutionDamping;
use super::lane::{LANE_SLOTS, LaneEffect, LaneLoad, LaneMode};
use super::normal::hertz::HertzNormal;
use super::rolling::constant_torque::ConstantTorqueRolling;
use super::rolling::epsd2::Epsd2Rolling;
use super::tangential::mindlin::MindlinTangential;
use super::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, EffectRegistry, EffectSpec, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use serde::{Deserialize, Serialize};

/// The effects of a contact law by stage, as a scene gives them (`[contact.default]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawSpec {
    /// Elastic normal force (required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<EffectSpec>,
    /// Damping.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<EffectSpec>,
    /// Cohesion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cohesion: Option<EffectSpec>,
    /// Tangential force.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangential: Option<EffectSpec>,
    /// Rolling resistance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling: Option<EffectSpec>,
    /// Twisting resistance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twisting: Option<EffectSpec>,
}

impl LawSpec {
    /// The entry of `stage`, if the law has one.
    pub fn stage(&self, stage: Stage) -> Option<&EffectSpec> {
        match stage {
            Stage::Normal => self.normal.as_ref(),
            Stage::Damping => self.damping.as_ref(),
            Stage::Cohesion => self.cohesion.as_ref(),
            Stage::Tangential => self.tangential.as_ref(),
            Stage::Rolling => self.rolling.as_ref(),
            Stage::Twisting => self.twisting.as_ref(),
        }
    }
}

impl Default for LawSpec {
    /// EDEM's default Hertz-Mindlin (no slip): hertz + restitution + mindlin.
    fn default() -> Self {
        LawSpec {
            normal: Some(EffectSpec::new("hertz")),
            damping: Some(EffectSpec::new("restitution")),
            cohesion: None,
            tangential: Some(EffectSpec::new("mindlin")),
            rolling: None,
            twisting: None,
        }
    }
}

impl LawSpec {
    /// The default law plus a rolling model (`constant_torque` or `epsd2`).
    pub fn with_rolling(model: &str) -> Self {
        LawSpec { rolling: Some(EffectSpec::new(model)), ..Self::default() }
    }

    /// The spec of each stage, in pipeline order.
    pub fn stages(&self) -> [(Stage, Option<&EffectSpec>); 6] {
        [
            (Stage::Normal, self.normal.as_ref()),
            (Stage::Damping, self.damping.as_ref()),
            (Stage::Cohesion, self.cohesion.as_ref()),
            (Stage::Tangential, self.tangential.as_ref()),
            (Stage::Rolling, self.rolling.as_ref()),
            (Stage::Twisting, self.twisting.as_ref()),
        ]
    }
}

/// Rolling models of the statically dispatched fast path.
#[derive(Debug)]
enum FastRolling {
    None,
    ConstantTorque(ConstantTorqueRolling),
    Epsd2(Epsd2Rolling),
}

/// The common law (hertz + restitution + mindlin + optional rolling) with static
/// dispatch; it calls exactly the same effect code as the dynamic path.
#[derive(Debug)]
struct FastLaw {
    hertz: HertzNormal,
    damping: RestitutionDamping,
    tangential: MindlinTangential,
    rolling: FastRolling,
}

#[derive(Debug)]
struct Slot {
    effect: Box<dyn ContactEffect>,
    offset: usize,
    len: usize,
}

/// A contact law built for one pair of materials: its effects in stage order and the
/// layout of their per-contact history in one flat buffer.
#[derive(Debug)]
pub struct ContactLaw {
    slots: Vec<Slot>,
    fast: Option<FastLaw>,
    /// The constants and kernel of the batched path, when the law has one.
    batch: Option<(BatchParams, BatchKernel)>,
    state_len: usize,
    has_reach: bool,
}

impl ContactLaw {
    /// Builds `spec` for `pair`. `field` is the spec's path for errors (e.g.
    /// `contact.default`). Validation happens here, never in the force loop.
    pub fn build(spec: &LawSpec, pair: &PairProperties, registry: &EffectRegistry, field: &str) -> Result<Self, ConfigError> {
        if spec.normal.is_none() {
            return Err(ConfigError::invalid(
                format!("{field}.normal"),
                "missing",
                format!("a contact law needs a normal effect, one of: {}", registry.keywords(Some(Stage::Normal))),
            ));
        }
        let mut slots = Vec::new();
        let mut offset = 0;
        let present: Vec<Stage> = spec.stages().iter().filter(|(_, s)| s.is_some()).map(|(st, _)| *st).collect();
        for (stage, s) in spec.stages() {
            let Some(s) = s else { continue };
            let sf = format!("{field}.{}", stage.keyword());
            let info = registry.get(&s.model).ok_or_else(|| ConfigError::Unknown {
                field: format!("{sf}.model"),
                what: format!("{} effect", stage.keyword()),
                name: s.model.clone(),
                known: registry.keywords(Some(stage)),
            })?;
            if info.stage != stage {
                return Err(ConfigError::invalid(
                    format!("{sf}.model"),
                    &s.model,
                    format!(
                        "`{}` is a {} effect; {} effects are: {}",
                        s.model,
                        info.stage.keyword(),
                        stage.keyword(),
                        registry.keywords(Some(stage))
                    ),
                ));
            }
            if let Some(missing) = info.requires.iter().find(|r| !present.contains(r)) {
                return Err(ConfigError::invalid(
                    format!("{field}.{}", missing.keyword()),
                    "missing",
                    format!("`{}` needs a {} effect in the same law", s.model, missing.keyword()),
                ));
            }
            let effect = info.build(&s.params, pair, &sf)?;
            let len = effect.state_len();
            slots.push(Slot { effect, offset, len });
            offset += len;
        }
        let has_reach = slots.iter().any(|s| s.effect.reach(1.0) > 0.0);
        // Only the core law runs on the per-pair static path.
        let fast = Self::fast_path(spec, pair)?;
        let batch = Self::batch_plan(spec, pair, registry, field)?;
        Ok(ContactLaw { slots, fast, batch, state_len: offset, has_reach })
    }

    /// The batch kernel and constants of `spec` when each of its stages has a lane form
    /// (`lane_effects!` in `contact/mod.rs`, or a cohesion effect registered with
    /// [`EffectRegistry::add_batched`]); `spec` has been validated.
    fn batch_plan(
        spec: &LawSpec,
        pair: &PairProperties,
        registry: &EffectRegistry,
        field: &str,
    ) -> Result<Option<(BatchParams, BatchKernel)>, ConfigError> {
        if spec.twisting.is_some() {
            return Ok(None);
        }
        let cohesion = match &spec.cohesion {
            None => None,
            Some(c) => match registry.get(&c.model).and_then(|info| info.lanes()) {
                Some(lanes) => Some(lanes(&c.params, pair, &format!("{field}.cohesion"))?),
                None => return Ok(None),
            },
        };
        let Some(kernel) = BatchKernel::select(&StageNames::of(spec), cohesion.map(|(_, k)| k)) else {
            return Ok(None);
        };
        let mut params = kernel.params(spec, pair)?;
        if let Some((p, _)) = cohesion {
            params = params.with_cohesion(p);
        }
        Ok(Some((params, kernel)))
    }

    /// The fast path applies only when the spec names exactly the core effects.
    fn fast_path(spec: &LawSpec, pair: &PairProperties) -> Result<Option<FastLaw>, ConfigError> {
        fn params<E: EffectFactory>(s: &EffectSpec, pair: &PairProperties) -> Result<E, ConfigError> {
            let p: E::Params = toml::Value::Table(s.params.clone()).try_into().map_err(|e| ConfigError::Parse(e.to_string()))?;
            E::build(p, pair)
        }
        let is = |s: &Option<EffectSpec>, k: &str| s.as_ref().is_some_and(|s| s.model == k);
        if !(is(&spec.normal, HertzNormal::KEYWORD)
            && is(&spec.damping, RestitutionDamping::KEYWORD)
            && is(&spec.tangential, MindlinTangential::KEYWORD)
            && spec.cohesion.is_none()
            && spec.twisting.is_none())
        {
            return Ok(None);
        }
        let rolling = match &spec.rolling {
            None => FastRolling::None,
            Some(s) if s.model == ConstantTorqueRolling::KEYWORD => FastRolling::ConstantTorque(params(s, pair)?),
            Some(s) if s.model == Epsd2Rolling::KEYWORD => FastRolling::Epsd2(params(s, pair)?),
            Some(_) => return Ok(None),
        };
        Ok(Some(FastLaw {
            hertz: params(spec.normal.as_ref().unwrap(), pair)?,
            damping: params(spec.damping.as_ref().unwrap(), pair)?,
            tangential: params(spec.tangential.as_ref().unwrap(), pair)?,
            rolling,
        }))
    }

    /// The law's constants for a [`ContactBatch`](super::batch::ContactBatch) and the
    /// kernel to run them with, when it is the core law, with or without a cohesion
    /// effect that has a lane-wise form
    /// ([`EffectRegistry::add_batched`](super::EffectRegistry::add_batched)); `None` for
    /// any other law.
    pub fn batch_params(&self) -> Option<(BatchParams, BatchKernel)> {
        self.batch
    }

    /// Turns the static fast path off (used to check that both paths agree; the batched
    /// path is left as it is).
    pub fn without_fast_path(mut self) -> Self {
        self.fast = None;
        self
    }

    /// True when the law runs on the statically dispatched fast path.
    pub fn is_fast(&self) -> bool {
        self.fast.is_some()
    }

    /// Number of `f64` history slots per contact.
    pub fn state_len(&self) -> usize {
        self.state_len
    }

    /// How far beyond touching the law acts for effective radius `r_eff` [m].
    pub fn reach(&self, r_eff: f64) -> f64 {
        if !self.has_reach {
            return 0.0;
        }
        self.slots.iter().map(|s| s.effect.reach(r_eff)).fold(0.0, f64::max)
    }

    /// True when some effect acts beyond touching.
    #[inline]
    pub fn has_reach(&self) -> bool {
        self.has_reach
    }

    /// Runs the pipeline for one contact; `state` is the contact's history
    /// (`state_len()` slots), reset to zero when the contact is not active.
    #[inline(always)]
    pub fn evaluate(&self, k: &ContactKinematics, state: &mut [f64]) -> ContactLoad {
        let mut load = ContactLoad::default();
        if let Some(f) = &self.fast {
            // The effects' `apply` in stage order, with their lane functions run on one
            // `LaneLoad` while the contact is active (the same operations, without a
            // conversion between stages).
            let mode = LaneMode::PAIR;
            let mut l = LaneLoad::default();
            let mut none = [0.0; LANE_SLOTS];
            f.hertz.lane(k, &mut none, &mut l, mode);
            if l.active {
                f.damping.lane(k, &mut none, &mut l, mode);
                let mut s: [f64; LANE_SLOTS] = [state[0], state[1], state[2]];
                f.tangential.lane(k, &mut s, &mut l, mode);
                state[..3].copy_from_slice(&s);
                match &f.rolling {
                    FastRolling::None => {}
                    FastRolling::ConstantTorque(r) => r.lane(k, &mut none, &mut l, mode),
                    FastRolling::Epsd2(r) => {
                        let mut s: [f64; LANE_SLOTS] = [state[3], state[4], state[5]];
                        r.lane(k, &mut s, &mut l, mode);
                        state[3..6].copy_from_slice(&s);
                    }
                }
                l.store(&mut load);
                return load;
            }
            l.store(&mut load);
            f.damping.apply(k, &mut [], &mut load);
            f.tangential.apply(k, &mut state[..3], &mut load);
            match &f.rolling {
                FastRolling::None => {}
                FastRolling::ConstantTorque(r) => r.apply(k, &mut [], &mut load),
                FastRolling::Epsd2(r) => r.apply(k, &mut state[3..6], &mut load),
            }
        } else {
            for s in &self.slots {
                s.effect.apply(k, &mut state[s.offset..s.offset + s.len], &mut load);
            }
        }
        if !load.active {
            state.iter_mut().for_each(|x| *x = 0.0);
        }
        load
    }

    /// Rewrites a contact's history for i and j exchanged (see [`ContactEffect::swap_state`]).
    pub fn swap_state(&self, state: &mut [f64]) {
        for s in &self.slots {
            s.effect.swap_state(&mut state[s.offset..s.offset + s.len]);
        }
    }

    /// The part of [`stored_energy`](Self::stored_energy) held by the contact's history
    /// (its springs) [J]: what is lost when the history is dropped. A caller that drops
    /// histories without evaluating them ended (walls) books this from the last step.
    pub fn history_energy(&self, k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        if !load.active {
            return 0.0;
        }
        if let Some(f) = &self.fast {
            let rolling = match &f.rolling {
                FastRolling::Epsd2(r) => r.stored_energy(k, &state[3..6], load),
                _ => 0.0,
            };
            return f.tangential.stored_energy(k, &state[..3], load) + rolling;
        }
        self.slots.iter().filter(|s| s.len > 0).map(|s| s.effect.stored_energy(k, &state[s.offset..s.offset + s.len], load)).sum()
    }

    /// Elastic energy held in the contact, given the load `evaluate` returned [J].
    /// The energy budget reads it for every contact, and walls for every contact they
    /// evaluate one at a time, so the core law sums it with static dispatch too (the
    /// same terms in the same order as the effect list).
    pub fn stored_energy(&self, k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        if !load.active {
            return 0.0;
        }
        if let Some(f) = &self.fast {
            let rolling = match &f.rolling {
                FastRolling::None => None,
                FastRolling::ConstantTorque(r) => Some(r.stored_energy(k, &[], load)),
                FastRolling::Epsd2(r) => Some(r.stored_energy(k, &state[3..6], load)),
            };
            let core = [
                f.hertz.stored_energy(k, &[], load),
                f.damping.stored_energy(k, &[], load),
                f.tangential.stored_energy(k, &state[..3], load),
            ];
            return core.into_iter().chain(rolling).sum();
        }
        self.slots.iter().map(|s| s.effect.stored_energy(k, &state[s.offset..s.offset + s.len], load)).sum()
    }

    /// [`stored_energy`](Self::stored_energy) and [`history_energy`](Self::history_energy)
    /// together, bit for bit, for a caller that needs both (walls: what a contact stores,
    /// and what its springs held when it ends): each effect's term is computed once.
    ///
    /// ```
    /// use dem_core::{ContactKinematics, ContactLaw, EffectRegistry, LawSpec, PairProperties, Vec3};
    /// let pair = PairProperties { e_eff: 1e9, g_eff: 4e8, restitution: 0.5, static_friction: 0.5, rolling_friction: 0.1, wall: true };
    /// let law = ContactLaw::build(&LawSpec::with_rolling("epsd2"), &pair, &EffectRegistry::with_core(), "doc").unwrap();
    /// let (v, w) = (Vec3::new(0.1, 0.0, -0.2), Vec3::new(0.0, 3.0, 0.0));
    /// let kin = ContactKinematics::against_wall(Vec3::new(0.0, 0.0, 9.9e-4), 9.9e-4, 1e-3, 1e-5, 4e-12, &v, &w, &Vec3::zeros(), &Vec3::zeros(), 1e-6);
    /// let mut state = vec![0.0; law.state_len()];
    /// let load = law.evaluate(&kin, &mut state);
    /// let (stored, held) = law.energies(&kin, &state, &load);
    /// assert_eq!(stored.to_bits(), law.stored_energy(&kin, &state, &load).to_bits());
    /// assert_eq!(held.to_bits(), law.history_energy(&kin, &state, &load).to_bits());
    /// assert!(stored > held && held > 0.0);
    /// ```
    pub fn energies(&self, k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> (f64, f64) {
        if !load.active {
            return (0.0, 0.0);
        }
        let Some(f) = self.fast.as_ref() else {
            // Each effect's term once (a law has one effect per stage at most), summed
            // in effect order twice: all of them, and those of the effects with a
            // history, as `stored_energy` and `history_energy` sum them.
            let mut terms = [0.0; super::effect::Stage::ALL.len()];
            let terms = &mut terms[..self.slots.len()];
            for (t, s) in terms.iter_mut().zip(&self.slots) {
                *t = s.effect.stored_energy(k, &state[s.offset..s.offset + s.len], load);
            }
            let all = terms.iter().sum::<f64>();
            let held = terms.iter().zip(&self.slots).filter(|(_, s)| s.len > 0).map(|(t, _)| *t).sum::<f64>();
            return (all, held);
        };
        let tangential = f.tangential.stored_energy(k, &state[..3], load);
        let rolling = match &f.rolling {
            FastRolling::None => None,
            FastRolling::ConstantTorque(r) => Some(r.stored_energy(k, &[], load)),
            FastRolling::Epsd2(r) => Some(r.stored_energy(k, &state[3..6], load)),
        };
        let held = tangential + if let FastRolling::Epsd2(_) = &f.rolling { rolling.unwrap_or(0.0) } else { 0.0 };
        let core = [f.hertz.stored_energy(k, &[], load), f.damping.stored_energy(k, &[], load), tangential];
        (core.into_iter().chain(rolling).sum(), held)
    }
}
