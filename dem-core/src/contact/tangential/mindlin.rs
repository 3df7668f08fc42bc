//! Mindlin tangential spring with history and a Coulomb cap (Mindlin 1949, in the
//! no-slip form of EDEM's Hertz-Mindlin and LIGGGHTS `tangential history`).

use crate::contact::damping::restitution::dashpot_prefactor;
use crate::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use crate::math::Vec3;
use serde::Deserialize;

/// F_t = -S_t delta_t - c_t v_t with S_t = 8 G* sqrt(R* overlap), the displacement
/// delta_t accumulated since the contact formed and kept in the tangent plane (rotated
/// with the contact, its length preserved). When |F_t| would exceed mu_s F_n the force
/// is scaled onto the cone and the spring is reset to carry it alone (no dashpot while
/// sliding), so |F_t| <= mu_s F_n holds at every step. The dashpot uses the same beta
/// as the normal damping (EDEM).
#[derive(Clone, Copy, Debug)]
pub struct MindlinTangential {
    pub(crate) g_eff: f64,
    pub(crate) friction: f64,
    pub(crate) prefactor: f64,
}

/// Parameters of `mindlin`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MindlinParams {
    /// Add the tangential dashpot (EDEM default: yes).
    #[serde(default = "yes")]
    pub damping: bool,
}

fn yes() -> bool {
    true
}

impl MindlinTangential {
    /// S_t = 8 G* sqrt(R* overlap), 0 apart.
    #[inline(always)]
    fn stiffness(&self, r_eff: f64, overlap: f64) -> f64 {
        8.0 * self.g_eff * (r_eff * overlap.max(0.0)).sqrt()
    }
}

impl ContactEffect for MindlinTangential {
    fn state_len(&self) -> usize {
        3
    }

    #[inline(always)]
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        let mut s = Vec3::new(state[0], state[1], state[2]);
        let old = s.norm_squared();
        // The stiffness at the overlap of the last step.
        let stiffness_before = self.stiffness(k.r_eff, k.overlap + k.v_n * k.dt);
        load.tangential_stiffness_before = stiffness_before;
        if !load.active {
            // The contact ended and its history is dropped (`ContactLaw::evaluate`): the
            // energy the spring held at the last step is lost to friction.
            if old > 0.0 {
                load.friction_loss += 0.5 * stiffness_before * old;
            }
            return;
        }
        // Keep the history in the current tangent plane, preserving its length.
        if old > 0.0 {
            s -= k.normal * k.normal.dot(&s);
            let new = s.norm_squared();
            if new > 0.0 {
                s *= (old / new).sqrt();
            }
        }
        let stiffness = self.stiffness(k.r_eff, k.overlap);
        let spring_before = 0.5 * stiffness * old;
        // The total-form spring changes its energy when S_t follows the overlap, with no
        // work done (Mindlin in the EDEM/LIGGGHTS form is not conservative); that exchange,
        // 1/2 (S_t,old - S_t) |delta_t|^2 with the overlap of the last step, is booked here
        // so the budget balances (negative while loading).
        if old > 0.0 {
            load.friction_loss += 0.5 * (stiffness_before - stiffness) * old;
        }
        s += k.v_t * k.spring_dt;
        load.tangential_stiffness = stiffness;
        let damping = self.prefactor * (stiffness * k.m_eff).sqrt();
        let mut f = -s * stiffness - k.v_t_pred * damping;
        let cap = self.friction * load.friction_load();
        let f2 = f.norm_squared();
        if f2 > cap * cap {
            // Sliding: scale onto the Coulomb cone and let the spring carry it (no dashpot).
            f *= if f2 > 0.0 { cap / f2.sqrt() } else { 0.0 };
            s = if stiffness > 0.0 { f * (-1.0 / stiffness) } else { Vec3::zeros() };
            load.sliding = true;
        } else {
            load.damping_loss += damping * k.v_t_pred.norm_squared() * k.dt;
        }
        // What the relative motion put in (-F.v dt) and the spring did not keep is lost:
        // to sliding friction, to the dashpot (booked above) and, while sticking, the
        // 1/2 S_t |v_t dt|^2 the explicit spring update gives away each step.
        let spring_after = 0.5 * stiffness * s.norm_squared();
        let dashpot = if f2 > cap * cap { 0.0 } else { damping * k.v_t_pred.norm_squared() * k.dt };
        load.friction_loss += spring_before - f.dot(&k.v_t_pred) * k.dt - spring_after - dashpot;
        state[0] = s.x;
        state[1] = s.y;
        state[2] = s.z;
        load.tangential = f;
    }

    fn stored_energy(&self, _k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        0.5 * load.tangential_stiffness * (state[0] * state[0] + state[1] * state[1] + state[2] * state[2])
    }
}

impl EffectFactory for MindlinTangential {
    const KEYWORD: &'static str = "mindlin";
    const STAGE: Stage = Stage::Tangential;
    const PARAMS: &'static [ParamInfo] = &[crate::material::STATIC_FRICTION];
    const DOC: &'static str = "Mindlin tangential spring 8 G* sqrt(R* overlap) with history and Coulomb cap";
    type Params = MindlinParams;
    fn build(p: MindlinParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        Ok(MindlinTangential {
            g_eff: pair.g_eff,
            friction: pair.static_friction,
            prefactor: if p.damping { dashpot_prefactor(pair.restitution) } else { 0.0 },
        })
    }
}
