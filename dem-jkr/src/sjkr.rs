//! Simplified JKR cohesion (LIGGGHTS `cohesion sjkr`): F = -k A, with k a cohesion
//! energy density [J/m^3] and A the area of the lens where the two spheres overlap.

use dem_core::contact::batch::{COHESION_PARAMS, COHESION_SLOTS, LaneCohesion, LaneGeometry, NormalLane, apply_lane};
use dem_core::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use dem_core::{ConfigError, PairProperties};
use serde::Deserialize;
use std::f64::consts::PI;

/// SJKR cohesion: acts only while the bodies overlap (no force across a gap, no
/// hysteresis), so it needs no extra neighbour reach.
#[derive(Clone, Copy, Debug)]
pub struct SjkrCohesion {
    energy_density: f64,
}

/// Parameters of `sjkr`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SjkrParams {
    /// Cohesion energy density k [J/m^3].
    pub cohesion_energy_density: f64,
}

impl SjkrCohesion {
    /// Contact area: the exact sphere-sphere lens, from radii r_i, r_j and centre
    /// distance d = r_i + r_j - overlap (reference 3.4); a wall (r_j infinite) gives
    /// pi (r_i^2 - d^2) with d the centre-to-wall distance.
    pub fn area(k: &ContactKinematics) -> f64 {
        lens_area(k.lever_i, k.lever_j, k.overlap)
    }
}

/// [`SjkrCohesion::area`] from the lever arms and the overlap, without branches.
#[inline(always)]
fn lens_area(lever_i: f64, lever_j: f64, overlap: f64) -> f64 {
    let r_i = lever_i + 0.5 * overlap;
    let wall = {
        let d = r_i - overlap;
        PI * (r_i * r_i - d * d)
    };
    let r_j = lever_j + 0.5 * overlap;
    let d = r_i + r_j - overlap;
    let pair = -PI / 4.0 * (d - r_i - r_j) * (d + r_i - r_j) * (d - r_i + r_j) * (d + r_i + r_j) / (d * d);
    if lever_j == 0.0 { wall } else { pair }
}

impl ContactEffect for SjkrCohesion {
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        apply_lane(self, k, state, load);
    }
}

impl LaneCohesion for SjkrCohesion {
    const SLOTS: usize = 0;
    const HOLDS_APART: bool = false;

    /// The energy density k.
    fn lane_params(&self) -> [f64; COHESION_PARAMS] {
        [self.energy_density, 0.0, 0.0, 0.0]
    }

    /// -k A while the bodies overlap.
    #[inline(always)]
    fn lane(p: &[f64; COHESION_PARAMS], g: &LaneGeometry, _aux: f64, _state: &mut [f64; COHESION_SLOTS], load: &mut NormalLane) {
        let cohesion = load.normal_cohesion - p[0] * lens_area(g.lever_i, g.lever_j, g.overlap);
        load.normal_cohesion = if load.active && g.overlap > 0.0 { cohesion } else { load.normal_cohesion };
    }
}

impl EffectFactory for SjkrCohesion {
    const KEYWORD: &'static str = "sjkr";
    const STAGE: Stage = Stage::Cohesion;
    const PARAMS: &'static [ParamInfo] = &[ParamInfo {
        name: "cohesion_energy_density",
        units: "J/m^3",
        min: 0.0,
        max: 1e7,
        probe: 1e4,
        doc: "cohesion energy density k of F = -k A",
    }];
    const DOC: &'static str = "simplified JKR cohesion -k A over the overlap lens (LIGGGHTS sjkr)";
    const REQUIRES: &'static [Stage] = &[Stage::Normal];
    type Params = SjkrParams;
    fn build(p: SjkrParams, _pair: &PairProperties) -> Result<Self, ConfigError> {
        if !(p.cohesion_energy_density.is_finite() && p.cohesion_energy_density >= 0.0) {
            return Err(ConfigError::invalid(
                "cohesion.cohesion_energy_density",
                p.cohesion_energy_density,
                "must be a finite energy density >= 0 [J/m^3]",
            ));
        }
        Ok(SjkrCohesion { energy_density: p.cohesion_energy_density })
    }
}
