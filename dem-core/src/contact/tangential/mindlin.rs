//! Mindlin tangential spring with history and a Coulomb cap (Mindlin 1949, in the
//! no-slip form of EDEM's Hertz-Mindlin and LIGGGHTS `tangential history`).

use crate::contact::damping::restitution::dashpot_prefactor;
use crate::contact::lane::{LANE_PARAMS, LANE_SLOTS, LaneEffect, LaneLoad, LaneMode, apply_lane_effect, in_tangent_plane};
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
        if load.active {
            return apply_lane_effect(self, k, state, load);
        }
        // The contact ended and its history is dropped (`ContactLaw::evaluate`): the
        // energy the spring held at the last step is lost to friction.
        let old = state[0] * state[0] + state[1] * state[1] + state[2] * state[2];
        let stiffness_before = self.stiffness(k.r_eff, k.overlap + k.v_n * k.dt);
        load.tangential_stiffness_before = stiffness_before;
        if old > 0.0 {
            load.friction_loss += 0.5 * stiffness_before * old;
        }
    }

    fn stored_energy(&self, _k: &ContactKinematics, state: &[f64], load: &ContactLoad) -> f64 {
        0.5 * load.tangential_stiffness * (state[0] * state[0] + state[1] * state[1] + state[2] * state[2])
    }
}

impl LaneEffect for MindlinTangential {
    const SLOTS: usize = 3;

    fn lane_params(&self) -> [f64; LANE_PARAMS] {
        [self.g_eff, self.friction, self.prefactor, 0.0]
    }

    fn from_lane_params(p: &[f64; LANE_PARAMS]) -> Self {
        MindlinTangential { g_eff: p[0], friction: p[1], prefactor: p[2] }
    }

    /// The spring and dashpot on an active contact.
    #[inline(always)]
    fn lane(&self, k: &ContactKinematics, state: &mut [f64; LANE_SLOTS], load: &mut LaneLoad, mode: LaneMode) {
        let [ox, oy, oz] = *state;
        let old = ox * ox + oy * oy + oz * oz;
        // The stiffness at the overlap of the last step (only the accounting reads it).
        let stiffness_before = if mode.accounts { self.stiffness(k.r_eff, k.overlap + k.v_n * k.dt) } else { 0.0 };
        // Keep the history in the current tangent plane, preserving its length.
        let (sx, sy, sz) = in_tangent_plane(ox, oy, oz, &k.normal);
        let stiffness = self.stiffness(k.r_eff, k.overlap);
        let spring_before = 0.5 * stiffness * old;
        // The total-form spring changes its energy when S_t follows the overlap, with no
        // work done (Mindlin in the EDEM/LIGGGHTS form is not conservative); that exchange,
        // 1/2 (S_t,old - S_t) |delta_t|^2 with the overlap of the last step, is booked here
        // so the budget balances (negative while loading).
        let mut friction_loss = load.friction_loss;
        if mode.accounts && old > 0.0 {
            friction_loss += 0.5 * (stiffness_before - stiffness) * old;
        }
        let (v, vp) = (&k.v_t, &k.v_t_pred);
        let (sx, sy, sz) = (sx + v.x * k.spring_dt, sy + v.y * k.spring_dt, sz + v.z * k.spring_dt);
        let damping = self.prefactor * (stiffness * k.m_eff).sqrt();
        let (fx, fy, fz) = (-sx * stiffness - vp.x * damping, -sy * stiffness - vp.y * damping, -sz * stiffness - vp.z * damping);
        let cap = self.friction * load.friction_load();
        let f2 = fx * fx + fy * fy + fz * fz;
        let slides = f2 > cap * cap;
        // Sliding: scale onto the Coulomb cone and let the spring carry it (no dashpot).
        let sliding = mode.coulomb && slides;
        // (Behind `sliding`, so that one contact at a time skips the square root and the
        // division where it sticks.)
        let scale = if sliding && f2 > 0.0 { cap / f2.sqrt() } else { 0.0 };
        let (fx, fy, fz) = if sliding { (fx * scale, fy * scale, fz * scale) } else { (fx, fy, fz) };
        let (sx, sy, sz) = match (sliding, stiffness > 0.0) {
            (false, _) => (sx, sy, sz),
            (true, true) => {
                let k = -1.0 / stiffness;
                (fx * k, fy * k, fz * k)
            }
            (true, false) => (0.0, 0.0, 0.0),
        };
        let vp2 = vp.x * vp.x + vp.y * vp.y + vp.z * vp.z;
        let dashpot = if sliding { 0.0 } else { damping * vp2 * k.dt };
        let mut damping_loss = load.damping_loss;
        if mode.accounts && !sliding {
            damping_loss += damping * vp2 * k.dt;
        }
        // What the relative motion put in (-F.v dt) and the spring did not keep is lost:
        // to sliding friction, to the dashpot (booked above) and, while sticking, the
        // 1/2 S_t |v_t dt|^2 the explicit spring update gives away each step.
        if mode.accounts {
            let spring_after = 0.5 * stiffness * (sx * sx + sy * sy + sz * sz);
            friction_loss += spring_before - (fx * vp.x + fy * vp.y + fz * vp.z) * k.dt - spring_after - dashpot;
        }
        *state = [sx, sy, sz];
        load.tangential_stiffness_before = stiffness_before;
        load.tangential_stiffness = stiffness;
        load.tangential = Vec3::new(fx, fy, fz);
        load.sliding |= slides;
        load.damping_loss = damping_loss;
        load.friction_loss = friction_loss;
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
