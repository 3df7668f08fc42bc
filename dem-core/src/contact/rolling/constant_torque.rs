//! Constant directional torque rolling resistance (Ai et al. 2011, model type A; EDEM
//! "standard" as a couple; LIGGGHTS `cdt`).

use crate::contact::lane::{LANE_PARAMS, LANE_SLOTS, LaneEffect, LaneLoad, LaneMode, apply_lane_effect};
use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use crate::math::Vec3;
use serde::Deserialize;

/// M_r = -mu_r R* F_n,el w_hat, with w the rolling (tangential) part of omega_i - omega_j
/// and F_n,el the elastic normal force, applied as a couple (+ on i, - on j).
///
/// An explicit constant torque would reverse a slow spin within one step and make
/// resting particles chatter (the known artefact of type A); the torque is therefore
/// limited to what stops the relative rolling in this step, |M| <= |w| I* / dt.
#[derive(Clone, Copy, Debug)]
pub struct ConstantTorqueRolling {
    pub(crate) rolling_friction: f64,
}

/// `constant_torque` takes no parameters: mu_r comes from the pair table.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantTorqueParams {}

impl ContactEffect for ConstantTorqueRolling {
    #[inline(always)]
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        if load.active {
            apply_lane_effect(self, k, state, load);
        }
    }
}

impl LaneEffect for ConstantTorqueRolling {
    const READS_INERTIA: bool = true;

    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [self.rolling_friction, 0.0, 0.0, 0.0]
    }

    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self {
        ConstantTorqueRolling { rolling_friction: p[0] }
    }

    /// The torque on an active contact (none without rolling).
    #[inline(always)]
    fn lane(&self, k: &ContactKinematics, _state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode) {
        let (n, o) = (&k.normal, &k.omega_rel);
        let on = n.x * o.x + n.y * o.y + n.z * o.z;
        let (wx, wy, wz) = (o.x - n.x * on, o.y - n.y * on, o.z - n.z * on);
        let wn = (wx * wx + wy * wy + wz * wz).sqrt();
        let full = self.rolling_friction * k.r_eff * load.normal_elastic.max(0.0);
        let m = full.min(wn * k.i_eff / k.dt);
        let f = m / wn;
        let t = &load.rolling_torque;
        let torque = Vec3::new(t.x - wx * f, t.y - wy * f, t.z - wz * f);
        let loss = if mode.accounts { load.friction_loss + m * wn * k.dt } else { load.friction_loss };
        let spins = wn != 0.0;
        load.rolling_torque = if spins { torque } else { load.rolling_torque };
        load.friction_loss = if spins { loss } else { load.friction_loss };
    }
}

impl EffectFactory for ConstantTorqueRolling {
    const KEYWORD: &'static str = "constant_torque";
    const STAGE: Stage = Stage::Rolling;
    const PARAMS: &'static [ParamInfo] = &[crate::material::ROLLING_FRICTION];
    const DOC: &'static str = "constant directional rolling torque mu_r R* F_n (Ai et al. 2011 type A)";
    type Params = ConstantTorqueParams;
    fn build(_: ConstantTorqueParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        Ok(ConstantTorqueRolling { rolling_friction: pair.rolling_friction })
    }
}
