//! Constant directional torque rolling resistance (Ai et al. 2011, model type A; EDEM
//! "standard" as a couple; LIGGGHTS `cdt`).

use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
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
    fn apply(&self, k: &ContactKinematics, _state: &mut [f64], load: &mut ContactLoad) {
        if !load.active {
            return;
        }
        let w = k.omega_rel - k.normal * k.normal.dot(&k.omega_rel);
        let wn = w.norm();
        if wn == 0.0 {
            return;
        }
        let full = self.rolling_friction * k.r_eff * load.normal_elastic.max(0.0);
        let m = full.min(wn * k.i_eff / k.dt);
        load.rolling_torque -= w * (m / wn);
        load.friction_loss += m * wn * k.dt;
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
