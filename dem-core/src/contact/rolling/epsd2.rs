//! Elastic-plastic spring rolling resistance EPSD2 (Iwashita and Oda 1998 stiffness,
//! as LIGGGHTS `rolling_friction epsd2`; Wensrich and Katterfeld 2012).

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
        let mut m = Vec3::new(state[0], state[1], state[2]);
        let old = m.norm_squared();
        if !load.active {
            // The contact ended and its history is dropped: the energy the spring held at
            // the last step (with the stiffness the tangential stage had then) is lost.
            let kr = load.tangential_stiffness_before * k.r_eff * k.r_eff;
            if old > 0.0 && kr > 0.0 {
                load.friction_loss += 0.5 * old / kr;
            }
            return;
        }
        if old > 0.0 {
            m -= k.normal * k.normal.dot(&m);
            let new = m.norm_squared();
            if new > 0.0 {
                m *= (old / new).sqrt();
            }
        }
        let w = k.omega_rel - k.normal * k.normal.dot(&k.omega_rel);
        let kr = load.tangential_stiffness * k.r_eff * k.r_eff;
        // k_r at the last step's overlap (k_r itself where there is none), and both
        // reciprocals from one division (the batch kernel is bound by its divider).
        let kr_before = load.tangential_stiffness_before * k.r_eff * k.r_eff;
        let kr_before = if kr_before > 0.0 { kr_before } else { kr };
        let inv_both = if kr > 0.0 { 1.0 / (kr * kr_before) } else { 0.0 };
        let (inv_kr, inv_kr_before) = (kr_before * inv_both, kr * inv_both);
        let spring_before = 0.5 * old * inv_kr;
        // The spring keeps its torque while k_r follows the overlap, so its energy
        // 1/2 |M|^2 / k_r changes with no work done: booked, as in `mindlin.rs`.
        if old > 0.0 {
            load.friction_loss += 0.5 * old * (inv_kr_before - inv_kr);
            if kr == 0.0 && load.tangential_stiffness_before > 0.0 {
                // Touching no more but held (cohesion at negative overlap): the spring
                // loses its stiffness, and the energy it held (the batch kernel does the
                // same where its cohesion effect holds contacts apart).
                load.friction_loss += 0.5 * old / (load.tangential_stiffness_before * k.r_eff * k.r_eff);
            }
        }
        m -= w * (kr * k.spring_dt);
        let cap = self.rolling_friction * k.r_eff * load.friction_load();
        let m2 = m.norm_squared();
        if m2 > cap * cap {
            // Fully mobilised: the spring is capped.
            m *= if m2 > 0.0 { cap / m2.sqrt() } else { 0.0 };
        }
        // The work of the relative rolling (-M.w dt) that the spring does not keep is
        // lost to rolling friction: while mobilised, and the 1/2 k_r |w dt|^2 the
        // explicit update gives away each step below the cap (as in `mindlin.rs`).
        let spring_after = 0.5 * (m.x * m.x + m.y * m.y + m.z * m.z) * inv_kr;
        let w_pred = k.omega_rel_pred - k.normal * k.normal.dot(&k.omega_rel_pred);
        load.friction_loss += spring_before - m.dot(&w_pred) * k.dt - spring_after;
        state[0] = m.x;
        state[1] = m.y;
        state[2] = m.z;
        load.rolling_torque += m;
    }

    fn stored_energy(&self, k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        let kr = load.tangential_stiffness * k.r_eff * k.r_eff;
        if kr > 0.0 { 0.5 * (state[0] * state[0] + state[1] * state[1] + state[2] * state[2]) / kr } else { 0.0 }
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
