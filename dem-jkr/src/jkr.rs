//! JKR cohesion (Johnson, Kendall and Roberts 1971), hysteretic form.
//!
//! Conventions (physics reference, section 3): the surface energy `gamma` is per
//! surface, as EDEM quotes it (the study's 0 to 0.9 J/m^2), so the work of adhesion
//! is w = 2 gamma. With contact radius a:
//!
//! - F(a) = 4 E* a^3 / (3 R*) - 4 sqrt(pi gamma E*) a^(3/2)   (repulsive positive)
//! - overlap(a) = a^2 / R* - sqrt(4 pi gamma a / E*)
//!
//! The contact forms only on touch (overlap >= 0), follows F(overlap) on loading and
//! unloading, and stays attached at negative overlap along the necking branch until
//! the classical (displacement-controlled) separation overlap
//! delta_c = -(3/4) (pi^2 w^2 R* / E*^2)^(1/3), where F = -5/9 P_c with P_c = 3 pi gamma R*;
//! there the contact is released. The force minimum on the way is -P_c = -3 pi gamma R*
//! (EDEM's quoted pull-out 1.5 pi gamma R* is half of it; this effect breaks at delta_c,
//! not at EDEM V1's a_c). Friction and rolling resistance use the repulsive (Hertzian)
//! part 4 E* a^3 / (3 R*) as their normal load. Energy lost per impact is the area of the
//! necking branch, 0.93550 P_c |delta_c| (reference 3.3).
//!
//! Not yet in the energy budget: the contact's surface and elastic energy (the budget
//! counts the Hertz part only) and the energy lost when a contact is released, so a
//! run with `jkr` shows an imbalance of that size in `EnergyBudget::total`.

use dem_core::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use dem_core::{ConfigError, PairProperties};
use serde::Deserialize;
use std::f64::consts::PI;

/// JKR cohesion for one pair of materials.
#[derive(Clone, Copy, Debug)]
pub struct JkrCohesion {
    e_eff: f64,
    gamma: f64,
}

/// Parameters of `jkr`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JkrParams {
    /// Surface energy per surface gamma [J/m^2] (EDEM's convention; w = 2 gamma).
    pub surface_energy: f64,
}

impl JkrCohesion {
    /// A JKR contact with effective modulus `e_eff` [Pa] and surface energy `gamma` [J/m^2].
    pub fn new(e_eff: f64, gamma: f64) -> Self {
        JkrCohesion { e_eff, gamma }
    }

    /// Pull-off force scale P_c = 3 pi gamma R* [N] (the force minimum's magnitude).
    pub fn pull_off(&self, r_eff: f64) -> f64 {
        3.0 * PI * self.gamma * r_eff
    }

    /// Classical separation overlap delta_c (negative) [m].
    pub fn separation_overlap(&self, r_eff: f64) -> f64 {
        let w = 2.0 * self.gamma;
        -0.75 * (PI * PI * w * w * r_eff / (self.e_eff * self.e_eff)).cbrt()
    }

    /// Contact radius at separation: a^3 = pi gamma R*^2 / (4 E*) (a quarter of the unit).
    fn a_separation(&self, r_eff: f64) -> f64 {
        (PI * self.gamma * r_eff * r_eff / (4.0 * self.e_eff)).cbrt()
    }

    /// Overlap at contact radius `a`.
    pub fn overlap_at(&self, a: f64, r_eff: f64) -> f64 {
        a * a / r_eff - (4.0 * PI * self.gamma * a / self.e_eff).sqrt()
    }

    /// Force at contact radius `a`: (repulsive Hertzian part, adhesive part) [N].
    pub fn force_parts(&self, a: f64, r_eff: f64) -> (f64, f64) {
        (4.0 * self.e_eff * a * a * a / (3.0 * r_eff), -4.0 * (PI * self.gamma * self.e_eff).sqrt() * a.powf(1.5))
    }

    /// Contact radius on the stable branch for `overlap` >= delta_c, by Newton's method
    /// on overlap(a), which increases monotonically beyond the separation radius.
    pub fn contact_radius(&self, overlap: f64, r_eff: f64) -> f64 {
        let a_min = self.a_separation(r_eff);
        // Start above the root: overlap(a) <= a^2 / R*, so a >= sqrt(R* overlap); the
        // larger of that and the zero-overlap radius bounds it from above after a step.
        let a_touch = (4.0 * PI * self.gamma * r_eff * r_eff / self.e_eff).cbrt();
        let mut a = if overlap > 0.0 { (r_eff * overlap).sqrt().max(a_touch) * 1.5 } else { a_touch };
        for _ in 0..60 {
            let f = self.overlap_at(a, r_eff) - overlap;
            let df = 2.0 * a / r_eff - 0.5 * (4.0 * PI * self.gamma / (self.e_eff * a)).sqrt();
            let next = (a - f / df).max(a_min);
            if (next - a).abs() <= 1e-15 * a {
                return next;
            }
            a = next;
        }
        a
    }
}

impl ContactEffect for JkrCohesion {
    /// One slot: 1 while the contact is attached.
    fn state_len(&self) -> usize {
        1
    }

    fn reach(&self, r_eff: f64) -> f64 {
        -self.separation_overlap(r_eff)
    }

    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        if self.gamma == 0.0 {
            return; // plain Hertz-Mindlin, bit for bit
        }
        let attached = state[0] != 0.0 || k.overlap >= 0.0;
        if !attached || k.overlap < self.separation_overlap(k.r_eff) {
            state[0] = 0.0;
            if k.overlap < 0.0 {
                load.active = false;
                load.normal_elastic = 0.0;
                load.normal_damping = 0.0;
            }
            return;
        }
        state[0] = 1.0;
        let a = self.contact_radius(k.overlap, k.r_eff);
        let (repulsive, adhesive) = self.force_parts(a, k.r_eff);
        load.active = true;
        load.normal_elastic = repulsive;
        load.normal_cohesion = adhesive;
        load.friction_load_override = Some(repulsive);
    }

    /// The flag is symmetric in i and j.
    fn swap_state(&self, _state: &mut [f64]) {}
}

impl EffectFactory for JkrCohesion {
    const KEYWORD: &'static str = "jkr";
    const STAGE: Stage = Stage::Cohesion;
    const PARAMS: &'static [ParamInfo] = &[ParamInfo {
        name: "surface_energy",
        units: "J/m^2",
        min: 0.0,
        max: 2.0,
        doc: "surface energy per surface gamma (EDEM convention, work of adhesion 2 gamma)",
    }];
    const DOC: &'static str = "JKR cohesion: force from the JKR contact radius, attached until the classical separation";
    const REQUIRES: &'static [Stage] = &[Stage::Normal];
    type Params = JkrParams;
    fn build(p: JkrParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        if !(p.surface_energy.is_finite() && p.surface_energy >= 0.0) {
            return Err(ConfigError::invalid("cohesion.surface_energy", p.surface_energy, "must be a finite surface energy >= 0 [J/m^2]"));
        }
        Ok(JkrCohesion::new(pair.e_eff, p.surface_energy))
    }
}
