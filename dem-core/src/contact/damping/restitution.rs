//! Restitution-based viscous damping of the normal force, in the form EDEM's
//! Hertz-Mindlin and LIGGGHTS use (after Tsuji, Tanaka and Ishida 1992).

use crate::contact::lane::{LANE_PARAMS, LANE_SLOTS, LaneEffect, LaneLoad, LaneMode, apply_lane_effect};
use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use serde::Deserialize;

/// The damping ratio beta = ln e / sqrt(ln^2 e + pi^2) (beta <= 0), shared with the
/// Mindlin tangential dashpot.
pub fn beta(restitution: f64) -> f64 {
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// The dashpot prefactor 2 sqrt(5/6) |beta| of EDEM and LIGGGHTS (physics reference 1.2):
/// c = prefactor * sqrt(S m*).
pub fn dashpot_prefactor(restitution: f64) -> f64 {
    2.0 * (5.0f64 / 6.0).sqrt() * beta(restitution).abs()
}

/// F_d = -2 sqrt(5/6) |beta| sqrt(S_n m*) v_n with S_n the tangent normal stiffness.
/// With the force allowed to become attractive (the default, as EDEM), the rebound
/// ratio equals the input restitution for any impact speed; `limit_force = true`
/// clips the total normal force at zero (LIGGGHTS `limitForce`), which raises it.
#[derive(Clone, Copy, Debug)]
pub struct RestitutionDamping {
    pub(crate) prefactor: f64,
    pub(crate) limit_force: bool,
}

/// Parameters of `restitution` (the coefficient itself comes from the pair table).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestitutionParams {
    /// Clip the total normal force at zero (no attraction from damping).
    #[serde(default)]
    pub limit_force: bool,
}

impl ContactEffect for RestitutionDamping {
    #[inline(always)]
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        if load.active {
            apply_lane_effect(self, k, state, load);
        }
    }
}

impl LaneEffect for RestitutionDamping {
    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [self.prefactor, if self.limit_force { 1.0 } else { 0.0 }, 0.0, 0.0]
    }

    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self {
        RestitutionDamping { prefactor: p[0], limit_force: p[1] != 0.0 }
    }

    /// Acts only on an active contact; otherwise the load is left as it was (where that
    /// matters: [`LaneMode::held_apart`]).
    #[inline(always)]
    fn lane(&self, k: &ContactKinematics, _state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode) {
        let c = self.prefactor * (load.normal_stiffness * k.m_eff).sqrt();
        let fd = -c * k.v_n_pred;
        let f = if self.limit_force && load.normal_elastic + fd < 0.0 { -load.normal_elastic } else { fd };
        let loss = if mode.accounts { load.damping_loss - f * k.v_n_pred * k.dt } else { load.damping_loss };
        let write = load.active || !mode.held_apart;
        load.normal_damping = if write { f } else { load.normal_damping };
        load.damping_loss = if write { loss } else { load.damping_loss };
    }
}

impl EffectFactory for RestitutionDamping {
    const KEYWORD: &'static str = "restitution";
    const STAGE: Stage = Stage::Damping;
    const PARAMS: &'static [ParamInfo] = &[crate::material::RESTITUTION];
    const DOC: &'static str = "viscous normal damping from the coefficient of restitution (EDEM/LIGGGHTS form)";
    type Params = RestitutionParams;
    fn build(p: RestitutionParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        Ok(RestitutionDamping { prefactor: dashpot_prefactor(pair.restitution), limit_force: p.limit_force })
    }
}
