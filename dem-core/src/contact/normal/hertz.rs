//! Hertz elastic normal force (Hertz 1882; as in EDEM's Hertz-Mindlin and LIGGGHTS `model hertz`).

use crate::contact::lane::{LANE_PARAMS, LANE_SLOTS, LaneEffect, LaneLoad, LaneMode, apply_lane_effect};
use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use serde::Deserialize;

/// F_n = 4/3 E* sqrt(R*) overlap^(3/2), acting only while the bodies overlap. The tangent
/// stiffness S_n = 2 E* sqrt(R* overlap) is passed on for the damping stage.
#[derive(Clone, Copy, Debug)]
pub struct HertzNormal {
    pub(crate) e_eff: f64,
}

/// `hertz` takes no parameters: E* comes from the materials.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HertzParams {}

impl HertzNormal {
    /// A Hertz contact with effective modulus `e_eff` [Pa].
    pub fn new(e_eff: f64) -> Self {
        HertzNormal { e_eff }
    }
}

impl ContactEffect for HertzNormal {
    #[inline(always)]
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        apply_lane_effect(self, k, state, load);
    }

    /// Work done compressing the contact: integral of F_n = 8/15 E* sqrt(R*) overlap^(5/2).
    fn stored_energy(&self, k: &ContactKinematics, _state: &[f64], _load: &ContactLoad) -> f64 {
        if k.overlap <= 0.0 {
            return 0.0;
        }
        // sqrt(R*) overlap^(5/2) written as sqrt(R* overlap) overlap^2: one square root
        // instead of a power (walls book this every step).
        8.0 / 15.0 * self.e_eff * (k.r_eff * k.overlap).sqrt() * k.overlap * k.overlap
    }
}

impl LaneEffect for HertzNormal {
    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [self.e_eff, 0.0, 0.0, 0.0]
    }

    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self {
        HertzNormal { e_eff: p[0] }
    }

    /// Acts only while the bodies overlap; apart, the load is left as it was (where that
    /// matters: [`LaneMode::held_apart`]).
    #[inline(always)]
    fn lane(&self, k: &ContactKinematics, _state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode) {
        let touching = k.overlap > 0.0;
        // The same square root as the tangential stage's stiffness (`mindlin.rs`), so the
        // kernel computes it once.
        let root = (k.r_eff * k.overlap.max(0.0)).sqrt();
        let elastic = 4.0 / 3.0 * self.e_eff * root * k.overlap;
        let stiffness = 2.0 * self.e_eff * root;
        load.active |= touching;
        let write = touching || !mode.held_apart;
        load.normal_elastic = if write { elastic } else { load.normal_elastic };
        load.normal_stiffness = if write { stiffness } else { load.normal_stiffness };
    }
}

impl EffectFactory for HertzNormal {
    const KEYWORD: &'static str = "hertz";
    const STAGE: Stage = Stage::Normal;
    const PARAMS: &'static [ParamInfo] = &[];
    const DOC: &'static str = "Hertz elastic normal force 4/3 E* sqrt(R*) overlap^1.5";
    type Params = HertzParams;
    fn build(_: HertzParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        Ok(HertzNormal::new(pair.e_eff))
    }
}
