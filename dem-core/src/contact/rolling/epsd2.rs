//! Elastic-plastic spring rolling resistance EPSD2 (Iwashita and Oda 1998 stiffness,
//! as LIGGGHTS `rolling_friction epsd2`; Wensrich and Katterfeld 2012).

use crate::contact::lane::{LANE_PARAMS, LANE_SLOTS, LaneEffect, LaneLoad, LaneMode, apply_lane_effect, in_tangent_plane};
use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use crate::math::Vec3;
use serde::Deserialize;

/// A rolling spring M += -k_r w dt with k_r = S_t R*^2 (S_t the tangential stiffness of
/// the tangential stage), capped at mu_r R* |F_n|; no dashpot. The stored torque is
/// kept in the tangent plane as the contact rotates.
#[derive(Clone, Copy, Debug)]
pub struct Epsd2Rolling {
    pub(crate) rolling_friction: f64,
}

/// `epsd2` takes no parameters: mu_r comes from the pair table.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Epsd2Params {}

impl ContactEffect for Epsd2Rolling {
    fn state_len(&self) -> usize {
        3
    }

    #[inline(always)]
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        if load.active {
            return apply_lane_effect(self, k, state, load);
        }
        // The contact ended and its history is dropped: the energy the spring held at
        // the last step (with the stiffness the tangential stage had then) is lost.
        let old = state[0] * state[0] + state[1] * state[1] + state[2] * state[2];
        let kr = load.tangential_stiffness_before * k.r_eff * k.r_eff;
        if old > 0.0 && kr > 0.0 {
            load.friction_loss += 0.5 * old / kr;
        }
    }

    fn stored_energy(&self, k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        let kr = load.tangential_stiffness * k.r_eff * k.r_eff;
        if kr > 0.0 { 0.5 * (state[0] * state[0] + state[1] * state[1] + state[2] * state[2]) / kr } else { 0.0 }
    }
}

impl LaneEffect for Epsd2Rolling {
    const SLOTS: usize = 3;

    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [self.rolling_friction, 0.0, 0.0, 0.0]
    }

    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self {
        Epsd2Rolling { rolling_friction: p[0] }
    }

    /// The rolling spring on an active contact.
    #[inline(always)]
    fn lane(&self, k: &ContactKinematics, state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode) {
        let n = &k.normal;
        let r_eff = k.r_eff;
        // The rolling parts of the relative spin, at the half step and predicted.
        let o = &k.omega_rel;
        let on = n.x * o.x + n.y * o.y + n.z * o.z;
        let (wx, wy, wz) = (o.x - n.x * on, o.y - n.y * on, o.z - n.z * on);
        let p = &k.omega_rel_pred;
        let pn = n.x * p.x + n.y * p.y + n.z * p.z;
        let (px, py, pz) = (p.x - n.x * pn, p.y - n.y * pn, p.z - n.z * pn);
        let [ox, oy, oz] = *state;
        let old = ox * ox + oy * oy + oz * oz;
        // Kept in the tangent plane as the contact rotates.
        let (mx, my, mz) = in_tangent_plane(ox, oy, oz, n);
        let (stiffness, stiffness_before) = (load.tangential_stiffness, load.tangential_stiffness_before);
        let kr = stiffness * r_eff * r_eff;
        // k_r at the last step's overlap (k_r itself where there is none), and both
        // reciprocals from one division (the batch kernel is bound by its divider).
        let kr_before = stiffness_before * r_eff * r_eff;
        let kr_before = if kr_before > 0.0 { kr_before } else { kr };
        let inv_both = if mode.accounts && kr > 0.0 { 1.0 / (kr * kr_before) } else { 0.0 };
        let (inv_kr, inv_kr_before) = (kr_before * inv_both, kr * inv_both);
        let spring_before = 0.5 * old * inv_kr;
        // The spring keeps its torque while k_r follows the overlap, so its energy
        // 1/2 |M|^2 / k_r changes with no work done: booked, as in `mindlin.rs`.
        let mut friction_loss = load.friction_loss;
        if mode.accounts && old > 0.0 {
            friction_loss += 0.5 * old * (inv_kr_before - inv_kr);
        }
        // Touching no more but held (cohesion at negative overlap): the spring loses its
        // stiffness, and the energy it held.
        if mode.accounts && mode.held_apart && old > 0.0 && kr == 0.0 && stiffness_before > 0.0 {
            friction_loss += 0.5 * old / (stiffness_before * r_eff * r_eff);
        }
        let krdt = kr * k.spring_dt;
        let (mx, my, mz) = (mx - wx * krdt, my - wy * krdt, mz - wz * krdt);
        let cap = self.rolling_friction * r_eff * load.friction_load();
        let m2 = mx * mx + my * my + mz * mz;
        // Fully mobilised: the spring is capped.
        let rolls = m2 > cap * cap;
        let scale = if rolls && m2 > 0.0 { cap / m2.sqrt() } else { 0.0 };
        let (mx, my, mz) = if rolls { (mx * scale, my * scale, mz * scale) } else { (mx, my, mz) };
        // The work of the relative rolling (-M.w dt) that the spring does not keep is
        // lost to rolling friction: while mobilised, and the 1/2 k_r |w dt|^2 the
        // explicit update gives away each step below the cap (as in `mindlin.rs`).
        if mode.accounts {
            let spring_after = 0.5 * (mx * mx + my * my + mz * mz) * inv_kr;
            friction_loss += spring_before - (mx * px + my * py + mz * pz) * k.dt - spring_after;
        }
        *state = [mx, my, mz];
        let t = &load.rolling_torque;
        load.rolling_torque = Vec3::new(t.x + mx, t.y + my, t.z + mz);
        load.friction_loss = friction_loss;
    }
}

impl EffectFactory for Epsd2Rolling {
    const KEYWORD: &'static str = "epsd2";
    const STAGE: Stage = Stage::Rolling;
    const PARAMS: &'static [ParamInfo] = &[crate::material::ROLLING_FRICTION];
    const DOC: &'static str = "elastic-plastic rolling spring k_r = S_t R*^2 capped at mu_r R* F_n (LIGGGHTS epsd2)";
    const REQUIRES: &'static [Stage] = &[Stage::Tangential];
    type Params = Epsd2Params;
    fn build(_: Epsd2Params, pair: &PairProperties) -> Result<Self, ConfigError> {
        Ok(Epsd2Rolling { rolling_friction: pair.rolling_friction })
    }
}
