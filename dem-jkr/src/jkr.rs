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
//! part 4 E* a^3 / (3 R*) as their normal load by default; `friction_load` picks the
//! Hertz force at the overlap or the net compressive force instead ([`FrictionLoad`]).
//! Energy lost per impact is the area of the necking branch, 0.93550 P_c |delta_c|
//! (reference 3.3).
//!
//! Solved in the scale-free form of the JKR relation (after Johnson, Kendall and Roberts
//! 1971, eq. for the approach): with a = (delta_u / c)^2 tau^2, c = sqrt(4 pi gamma / E*)
//! and the overlap unit delta_u = c (c R*)^(1/3), overlap / delta_u = tau^4 - tau and
//! F = 8 pi gamma R* (2/3 tau^6 - tau^3). The root tau is found from a bracketing start
//! by two Halley steps, a fixed count with no exit on the data, so that the same
//! arithmetic runs lane by lane in the batch kernel ([`LaneCohesion`]): 1e-14 relative
//! over any overlap, except within 1e-6 of delta_c, where the root is a double one and
//! rounding alone limits it to about 1e-12. The overlap unit is c^(4/3) R*^(1/3): the
//! law holds c^(4/3), and a contact keeps R*^(1/3) in its history from when it forms
//! (the one cube root), so a new surface energy acts on held contacts at once.
//!
//! Not yet in the energy budget: the contact's surface and elastic energy (the budget
//! counts the Hertz part only) and the energy lost when a contact is released, so a
//! run with `jkr` shows an imbalance of that size in `EnergyBudget::total`.

use dem_core::contact::batch::{COHESION_PARAMS, COHESION_SLOTS, LaneCohesion, LaneGeometry, NormalLane, apply_lane};
use dem_core::contact::{ContactEffect, ContactKinematics, ContactLoad, EffectFactory, ParamInfo, Stage};
use dem_core::{ConfigError, PairProperties};
use serde::Deserialize;
use std::f64::consts::PI;

/// tau at the force minimum of the scale-free curve, where d(tau^4 - tau)/d tau = 0:
/// (1/4)^(1/3).
const TAU_MIN: f64 = 0.629_960_524_947_436_6;
/// The classical separation overlap over the overlap unit, TAU_MIN^4 - TAU_MIN =
/// -(3/4) (1/4)^(1/3).
const X_SEPARATION: f64 = -0.75 * TAU_MIN;

/// JKR cohesion for one pair of materials.
#[derive(Clone, Copy, Debug)]
pub struct JkrCohesion {
    e_eff: f64,
    gamma: f64,
    friction_load: FrictionLoad,
}

/// The normal load that limits friction and rolling resistance on an attached contact.
///
/// JKR gives the normal force, not the load that the Coulomb cap and the rolling cap
/// read, and codes differ here (the physics reference, 3.1: EDEM's limit uses "the
/// repulsive part" of the JKR force, the exact expression not retrieved). At rest with no load (F = 0) the three rules give
/// 4 P_c, 0.77 P_c and 0 (P_c = 3 pi gamma R*), so on a soft material they decide
/// whether cohesive grains can slide past each other at all.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionLoad {
    /// The Hertzian load of the JKR contact radius, 4 E* a^3 / (3 R*): the load a
    /// non-adhesive contact of the same area carries. The default.
    #[default]
    ContactRadius,
    /// The Hertz force at the same overlap, (4/3) E* sqrt(R*) overlap^(3/2), zero at a
    /// gap: as if the adhesion were added beside a Hertz contact (LIGGGHTS' cohesion
    /// models without `tangential_reduce`).
    Overlap,
    /// The net normal force where it presses, zero where it pulls: adhesion lowers the
    /// friction as a tensile load would.
    Net,
}

impl FrictionLoad {
    /// The rule's code in the lane constants (never 0, which marks a law with no
    /// surface energy).
    fn code(self) -> f64 {
        match self {
            FrictionLoad::ContactRadius => 1.0,
            FrictionLoad::Overlap => 2.0,
            FrictionLoad::Net => 3.0,
        }
    }
}

/// Parameters of `jkr`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JkrParams {
    /// Surface energy per surface gamma [J/m^2] (EDEM's convention; w = 2 gamma).
    pub surface_energy: f64,
    /// The load friction and rolling resistance read ([`FrictionLoad`]):
    /// `contact_radius` (default), `overlap` or `net`.
    #[serde(default)]
    pub friction_load: FrictionLoad,
}

impl JkrCohesion {
    /// A JKR contact with effective modulus `e_eff` [Pa] and surface energy `gamma` [J/m^2].
    pub fn new(e_eff: f64, gamma: f64) -> Self {
        JkrCohesion { e_eff, gamma, friction_load: FrictionLoad::default() }
    }

    /// The same contact with friction and rolling resistance reading `rule`.
    pub fn with_friction_load(self, rule: FrictionLoad) -> Self {
        JkrCohesion { friction_load: rule, ..self }
    }

    /// Pull-off force scale P_c = 3 pi gamma R* [N] (the force minimum's magnitude).
    pub fn pull_off(&self, r_eff: f64) -> f64 {
        3.0 * PI * self.gamma * r_eff
    }

    /// c = sqrt(4 pi gamma / E*) [m^(1/2)].
    fn c(&self) -> f64 {
        (4.0 * PI * self.gamma / self.e_eff).sqrt()
    }

    /// The overlap unit delta_u = c (c R*)^(1/3) [m]: the overlap is delta_u (tau^4 - tau).
    pub fn overlap_unit(&self, r_eff: f64) -> f64 {
        overlap_unit(unit_factor(self.c()), r_eff.cbrt())
    }

    /// Classical separation overlap delta_c (negative) [m]:
    /// -(3/4) (pi^2 w^2 R* / E*^2)^(1/3) with w = 2 gamma.
    pub fn separation_overlap(&self, r_eff: f64) -> f64 {
        X_SEPARATION * self.overlap_unit(r_eff)
    }

    /// Overlap at contact radius `a`.
    pub fn overlap_at(&self, a: f64, r_eff: f64) -> f64 {
        a * a / r_eff - (4.0 * PI * self.gamma * a / self.e_eff).sqrt()
    }

    /// Force at contact radius `a`: (repulsive Hertzian part, adhesive part) [N].
    pub fn force_parts(&self, a: f64, r_eff: f64) -> (f64, f64) {
        (4.0 * self.e_eff * a * a * a / (3.0 * r_eff), -4.0 * (PI * self.gamma * self.e_eff).sqrt() * a.powf(1.5))
    }

    /// The normal force of an attached contact at `overlap` >= delta_c on the stable
    /// branch, repulsive positive [N]: the sum of [`force_parts`](Self::force_parts) at
    /// the contact radius the law finds, as a hand check of the law needs it.
    ///
    /// ```
    /// // Physics reference 3.1: R* = 0.5 mm, E* = 5.494505e6 Pa, gamma = 0.1 J/m^2.
    /// let jkr = dem_jkr::JkrCohesion::new(5.494505e6, 0.1);
    /// let r = 0.5e-3;
    /// assert!((jkr.force_at(0.0, r) + 4.188790e-4).abs() < 1e-9);         // at touch
    /// assert!((jkr.force_at(-6.742246e-7, r) + 4.712389e-4).abs() < 1e-9); // the minimum
    /// assert!(jkr.force_at(1.698940e-6, r).abs() < 1e-9);                 // equilibrium
    /// assert!((jkr.separation_overlap(r) + 1.402444e-6).abs() < 1e-12);
    /// ```
    pub fn force_at(&self, overlap: f64, r_eff: f64) -> f64 {
        let (repulsive, adhesive) = self.force_parts(self.contact_radius(overlap, r_eff), r_eff);
        repulsive + adhesive
    }

    /// Contact radius on the stable branch for `overlap` >= delta_c [m], as the contact
    /// law finds it: a = (delta_u tau / c)^2.
    pub fn contact_radius(&self, overlap: f64, r_eff: f64) -> f64 {
        let unit = self.overlap_unit(r_eff);
        let s = unit / self.c() * tau(overlap / unit);
        s * s
    }
}

/// The law's part of delta_u = c (c R*)^(1/3) = c^(4/3) R*^(1/3): c^(4/3).
fn unit_factor(c: f64) -> f64 {
    c * c.cbrt()
}

/// delta_u from the law's part and the contact's part R*^(1/3) [m]. A held contact
/// keeps only R*^(1/3), which no parameter changes, so a new surface energy (a branch,
/// a change on a running run) acts on held contacts at once.
#[inline(always)]
fn overlap_unit(factor: f64, r_cbrt: f64) -> f64 {
    factor * r_cbrt
}

/// The root tau >= TAU_MIN of tau^4 - tau = x for x >= X_SEPARATION, without branches
/// on the data.
///
/// The start bounds the root from above: about the minimum, tau^4 - tau is
/// X_SEPARATION + 6 TAU_MIN^2 h^2 + (terms >= 0) with h = tau - TAU_MIN, so
/// q = TAU_MIN + sqrt((x - X_SEPARATION) / (6 TAU_MIN^2)) >= root, and then
/// (x + q)^(1/4) lies between the root and q, at most 2.2 % above the root (near
/// x = 1.5). Two Halley steps follow (cubic convergence; Halley 1694, as in Press et
/// al. 2007, Sec. 9.4): 1e-5, then 2.5e-14 relative (4e-9 at the fold, where the root is
/// a double one and x's own rounding limits it).
///
/// What it costs (a batch kernel of eight JKR lanes, ns per lane, BENCHMARKS.md): the
/// start 3.1, each Halley step 2.1 of a lane's 22; the chain of dependent operations
/// sets it more than the divider does.
#[inline(always)]
fn tau(x: f64) -> f64 {
    const K: f64 = 1.0 / (6.0 * TAU_MIN * TAU_MIN);
    let q = TAU_MIN + ((x - X_SEPARATION).max(0.0) * K).sqrt();
    let mut t = (x + q).max(0.0).sqrt().sqrt();
    for _ in 0..2 {
        let t3 = t * t * t;
        let g = t3 * t - t - x;
        let d1 = 4.0 * t3 - 1.0;
        let d2 = 12.0 * t * t;
        let den = 2.0 * d1 * d1 - g * d2;
        let step = if den > 0.0 { 2.0 * g * d1 / den } else { 0.0 };
        t = (t - step).max(TAU_MIN);
    }
    t
}

impl ContactEffect for JkrCohesion {
    /// One slot: the overlap unit delta_u while the contact is attached, 0 otherwise.
    fn state_len(&self) -> usize {
        1
    }

    fn reach(&self, r_eff: f64) -> f64 {
        -self.separation_overlap(r_eff)
    }

    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad) {
        apply_lane(self, k, state, load);
    }

    /// The unit is symmetric in i and j.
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
        probe: 0.1,
        doc: "surface energy per surface gamma (EDEM convention, work of adhesion 2 gamma)",
    }];
    const DOC: &'static str = "JKR cohesion: force from the JKR contact radius, attached until the classical separation";
    const REQUIRES: &'static [Stage] = &[Stage::Normal];
    type Params = JkrParams;
    fn build(p: JkrParams, pair: &PairProperties) -> Result<Self, ConfigError> {
        if !(p.surface_energy.is_finite() && p.surface_energy >= 0.0) {
            return Err(ConfigError::invalid("cohesion.surface_energy", p.surface_energy, "must be a finite surface energy >= 0 [J/m^2]"));
        }
        Ok(JkrCohesion::new(pair.e_eff, p.surface_energy).with_friction_load(p.friction_load))
    }
}

impl LaneCohesion for JkrCohesion {
    const SLOTS: usize = 1;
    const HOLDS_APART: bool = true;
    const PREPARES: bool = true;

    /// The friction-load rule's code (0 when gamma = 0: no effect at all), c, the force
    /// unit 8 pi gamma and the law's part of the overlap unit, c^(4/3).
    fn lane_params(&self) -> [f64; COHESION_PARAMS] {
        let c = self.c();
        let mode = if self.gamma != 0.0 { self.friction_load.code() } else { 0.0 };
        [mode, c, 8.0 * PI * self.gamma, unit_factor(c)]
    }

    /// Nothing at zero surface energy: the lane is then plain Hertz-Mindlin.
    #[inline(always)]
    fn acts(p: &[f64; COHESION_PARAMS]) -> bool {
        p[0] != 0.0
    }

    /// R*^(1/3) of a contact that may form now (kept in the history after: the cube
    /// root is taken once per contact).
    #[inline(always)]
    fn prepare(p: &[f64; COHESION_PARAMS], r_eff: f64, state: &[f64; COHESION_SLOTS], may_touch: bool) -> f64 {
        if state[0] == 0.0 && may_touch && p[0] != 0.0 { r_eff.cbrt() } else { 0.0 }
    }

    /// The contact forms only on touch (overlap >= 0) and holds until delta_c; while it
    /// holds, its normal force is the JKR one, the damping the normal stage computed
    /// stays, and friction and rolling resistance read the load of its [`FrictionLoad`]
    /// rule (by default the repulsive part). Released at negative overlap, it carries
    /// nothing.
    #[inline(always)]
    fn lane(p: &[f64; COHESION_PARAMS], g: &LaneGeometry, aux: f64, state: &mut [f64; COHESION_SLOTS], load: &mut NormalLane) {
        let [mode, _, force_unit, factor] = *p;
        let held = state[0] != 0.0;
        let r_cbrt = if held { state[0] } else { aux };
        let unit = overlap_unit(factor, r_cbrt);
        let attached = held || g.overlap >= 0.0;
        let holds = attached && g.overlap >= X_SEPARATION * unit;
        let t = tau(g.overlap / unit);
        let t3 = t * t * t;
        let scale = force_unit * g.r_eff;
        let repulsive = scale * (2.0 / 3.0 * (t3 * t3));
        let adhesive = -(scale * t3);
        let released = !holds && g.overlap < 0.0;
        // gamma = 0: plain Hertz-Mindlin, bit for bit (nothing changes).
        let on = mode != 0.0;
        let (hold, release) = (on && holds, on && released);
        let kept = if on { 0.0 } else { state[0] };
        state[0] = if hold { r_cbrt } else { kept };
        load.active = (load.active || hold) && !release;
        // The Hertz force at this overlap, as the normal stage left it (FrictionLoad::Overlap).
        let hertz = load.normal_elastic.max(0.0);
        let elastic = if release { 0.0 } else { load.normal_elastic };
        load.normal_elastic = if hold { repulsive } else { elastic };
        load.normal_damping = if release { 0.0 } else { load.normal_damping };
        load.normal_cohesion = if hold { adhesive } else { load.normal_cohesion };
        // The friction load by the rule (FrictionLoad).
        let net = (repulsive + adhesive + load.normal_damping).max(0.0);
        let by_rule = if mode == 2.0 {
            hertz
        } else if mode == 3.0 {
            net
        } else {
            repulsive
        };
        load.friction_load = if hold { by_rule } else { load.friction_load };
        load.has_friction_load = hold || load.has_friction_load;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The root against tau^4 - tau = x solved to 40 digits (mpmath 1.3, Newton from
    /// above on the double of each x). Over 7,583 such x from 1e-6 above the fold to 1e12
    /// the worst was 2.5e-14 relative, next to the fold (4.4e-9 closer to it, where the
    /// root is a double one); 3e-14 here.
    #[test]
    fn the_root_is_the_quartic_one_to_the_last_bits() {
        let roots = [
            (-0.47, 0.661_637_635_450_418_1),
            (-0.3, 0.868_217_874_984_032_5),
            (0.0, 1.0),
            (0.5, 1.129_900_727_913_166_3),
            (1.0, 1.220_744_084_605_759_5),
            (2.0, 1.353_209_964_199_324_4),
            (10.0, 1.855_584_528_640_937_9),
            (1e3, 5.631_313_388_949_914_4),
            (1e6, 31.623_026_600_695_58),
        ];
        for (x, root) in roots {
            let t = tau(x);
            assert!(((t - root) / root).abs() < 3e-14, "tau({x}) = {t:e}, the root is {root:e}");
        }
    }

    /// Near the fold the root is a double one, and the roundings of x and of t^4 - t - x
    /// limit what any f64 method gets: at x = X_SEPARATION + 1e-10 the root
    /// 0.629_967_005_463_724_7 (TAU_MIN + 6.48e-6) moves by 2e-12 per rounding of x.
    #[test]
    fn the_root_holds_at_the_fold_and_never_falls_below_it() {
        assert!((tau(X_SEPARATION) - TAU_MIN).abs() < 3e-9 * TAU_MIN, "{:e}", tau(X_SEPARATION));
        let x = X_SEPARATION + 1e-10;
        let t = tau(x);
        assert!((t - 0.629_967_005_463_724_7).abs() < 1e-11, "{t:e}");
        // Lanes below the fold (released contacts) compute a value they discard: finite.
        for x in [X_SEPARATION - 1.0, -1e3, -1e300] {
            let t = tau(x);
            assert!(t.is_finite() && t >= TAU_MIN, "tau({x:e}) = {t:e}");
        }
    }
}
