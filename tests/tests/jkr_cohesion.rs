//! JKR and SJKR cohesion (dem-jkr) against JKR theory: the physics reference, section 3
//! (JKR-1 key points, the necking-branch energy of 3.3, the stick/bounce threshold
//! JKR-2) and 3.4 (SJKR lens area).

use dem_core::contact::EffectSpec;
use dem_core::{ContactKinematics, ContactLaw, EffectRegistry, Interaction, LawSpec, Material, PairProperties, Scene, Simulation, Vec3};

// Reference 3.1 example: R_i = R_j = 1 mm (R* = 0.5 mm), E = 1e7 Pa, nu = 0.3
// (E* = 5.494505e6 Pa), gamma = 0.1 J/m^2, rho = 2500 kg/m^3 (m* = 5.235988e-6 kg).
const R: f64 = 1e-3;
const GAMMA: f64 = 0.1;

fn registry() -> EffectRegistry {
    let mut r = EffectRegistry::with_core();
    dem_jkr::register(&mut r);
    r
}

fn pair() -> PairProperties {
    let m = Material::from_youngs("soft", 1e7, 0.3, 2500.0);
    PairProperties::new(&m, &m, &Interaction::new("soft", "soft", 1.0, 0.0, 0.0), false)
}

fn jkr_law(gamma: f64) -> ContactLaw {
    let spec = LawSpec { cohesion: Some(EffectSpec::new("jkr").with("surface_energy", gamma)), ..LawSpec::default() };
    ContactLaw::build(&spec, &pair(), &registry(), "contact.default").unwrap()
}

fn kin(overlap: f64) -> ContactKinematics {
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * R * R * R;
    let d = 2.0 * R - overlap;
    ContactKinematics::between(
        Vec3::new(d, 0.0, 0.0),
        d,
        R,
        R,
        m / 2.0,
        0.2 * m * R * R,
        &Vec3::zeros(),
        &Vec3::zeros(),
        &Vec3::zeros(),
        &Vec3::zeros(),
        1e-7,
    )
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Normal force of an attached contact at `overlap` (touch first, then move there).
fn attached_force(law: &ContactLaw, overlap: f64) -> f64 {
    let mut state = vec![0.0; law.state_len()];
    law.evaluate(&kin(1e-7), &mut state);
    law.evaluate(&kin(overlap), &mut state).normal_force()
}

#[test]
fn force_overlap_curve_key_points() {
    // JKR-1 (reference 3.1, derived): zero force at delta0 = 1.698940e-6 m; at touch
    // F = -4.188790e-4 N; minimum F = -4.712389e-4 N at delta = -6.742246e-7 m; classical
    // separation delta_c = -1.402444e-6 m with F = -2.617994e-4 N. All within 1e-6 relative.
    let law = jkr_law(GAMMA);
    let jkr = dem_jkr::JkrCohesion::new(pair().e_eff, GAMMA);
    assert!(rel(pair().e_eff, 5.494505e6) < 1e-6);
    assert!(rel(jkr.separation_overlap(5e-4), -1.402444e-6) < 1e-6, "delta_c = -1.402444e-6 m");
    assert!(rel(jkr.pull_off(5e-4), 4.712389e-4) < 1e-6, "P_c = 3 pi gamma R* = 4.712389e-4 N");
    let f0 = attached_force(&law, 1.698940e-6);
    assert!(f0.abs() < 1e-6 * 4.712389e-4, "F(delta0) = 0 within 1e-6 P_c, got {f0:e}");
    for (overlap, expected, what) in [
        (0.0, -4.188790e-4, "touch"),
        (-6.742246e-7, -4.712389e-4, "force minimum"),
        // Just inside the exact delta_c (which equals the reference's 7 digits, above).
        (jkr.separation_overlap(5e-4), -2.617994e-4, "classical separation"),
    ] {
        let f = attached_force(&law, overlap);
        assert!(rel(f, expected) < 1e-6, "{what}: F({overlap:e}) = {expected:e} N within 1e-6, got {f:e}");
    }
    // The minimum is a minimum: nearby overlaps pull less.
    let fmin = attached_force(&law, -6.742246e-7);
    assert!(attached_force(&law, -6.2e-7) > fmin && attached_force(&law, -7.2e-7) > fmin);
}

/// The load friction and rolling resistance read, by `friction_load` rule (derived from
/// the JKR-1 example of reference 3.1, P_c = 3 pi gamma R* = 4.712389e-4 N): at the
/// zero-force overlap delta0 = 1.698940e-6 m the contact radius's Hertzian load is
/// 4 E* a0^3 / (3 R*) = 4 P_c = 1.884956e-3 N, the Hertz force at delta0 is
/// 4 P_c / (3 sqrt 3) = 3.627599e-4 N and the net force is 0; at the force minimum
/// (delta = -6.742246e-7 m, a gap) they are P_c, 0 and 0.
#[test]
fn friction_load_by_rule_at_rest_and_in_the_neck() {
    let registry = registry();
    let law = |rule: &str| {
        let c = EffectSpec::new("jkr").with("surface_energy", GAMMA).with("friction_load", rule);
        ContactLaw::build(&LawSpec { cohesion: Some(c), ..LawSpec::default() }, &pair(), &registry, "contact.default").unwrap()
    };
    let load_at = |law: &ContactLaw, overlap: f64| {
        let mut state = vec![0.0; law.state_len()];
        law.evaluate(&kin(1e-7), &mut state);
        law.evaluate(&kin(overlap), &mut state).friction_load()
    };
    for (rule, at_rest, in_neck) in [("contact_radius", 1.884956e-3, 4.712389e-4), ("overlap", 3.627599e-4, 0.0), ("net", 0.0, 0.0)] {
        let law = law(rule);
        let (a, b) = (load_at(&law, 1.698940e-6), load_at(&law, -6.742246e-7));
        let close = |x: f64, want: f64| if want == 0.0 { x.abs() < 1e-6 * 4.712389e-4 } else { rel(x, want) < 1e-6 };
        assert!(close(a, at_rest), "{rule}: at rest {a:e}, expected {at_rest:e} N");
        assert!(close(b, in_neck), "{rule}: in the neck {b:e}, expected {in_neck:e} N");
    }
    // The default is the contact radius's load, bit for bit.
    assert_eq!(load_at(&jkr_law(GAMMA), 2e-6), load_at(&law("contact_radius"), 2e-6));
    // An unknown rule is refused, naming the choices.
    let c = EffectSpec::new("jkr").with("surface_energy", GAMMA).with("friction_load", "sideways");
    let e = ContactLaw::build(&LawSpec { cohesion: Some(c), ..LawSpec::default() }, &pair(), &registry, "contact.default").unwrap_err();
    assert!(e.to_string().contains("contact_radius"), "{e}");
}

#[test]
fn contact_forms_on_touch_and_breaks_at_separation() {
    let law = jkr_law(GAMMA);
    let mut state = vec![0.0; law.state_len()];
    // Approaching across a gap inside the reach: no force before touch.
    let l = law.evaluate(&kin(-1e-6), &mut state);
    assert!(!l.active && l.normal_force() == 0.0, "no attraction before touch (hysteretic JKR, reference 3.2)");
    // Touch: jumps to -8/9 P_c = -4.188790e-4 N.
    let l = law.evaluate(&kin(0.0), &mut state);
    assert!(rel(l.normal_force(), -4.188790e-4) < 1e-6);
    // Pulled to just beyond delta_c: released, force 0, history cleared.
    let l = law.evaluate(&kin(-1.41e-6), &mut state);
    assert!(!l.active && l.normal_force() == 0.0 && state.iter().all(|&s| s == 0.0));
    // And it does not re-attach across the gap.
    let l = law.evaluate(&kin(-1.0e-6), &mut state);
    assert!(!l.active);
    assert!((law.reach(5e-4) - 1.402444e-6).abs() < 1e-6 * 1.402444e-6, "reach = |delta_c|");
}

#[test]
fn loading_unloading_cycle_loses_the_necking_area() {
    // Reference 3.3: the energy lost in a cycle (formation at delta = 0, break at delta_c)
    // is the area under the necking branch, W = 0.93550 P_c |delta_c| = 6.1823e-10 J for
    // the example. Integrate F d(delta) from delta_c to 0 along the attached curve
    // (Simpson, 20,000 intervals); on the approach the force is zero for delta < 0, and
    // above zero loading and unloading share one curve.
    let law = jkr_law(GAMMA);
    let dc = dem_jkr::JkrCohesion::new(pair().e_eff, GAMMA).separation_overlap(5e-4) * (1.0 - 1e-12);
    let n = 20_000;
    let h = -dc / n as f64;
    let mut sum = 0.0;
    for k in 0..=n {
        let w = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * attached_force(&law, dc + k as f64 * h);
    }
    let area = -(sum * h / 3.0);
    let expected = 0.93550 * 4.712389e-4 * 1.402444e-6;
    assert!(rel(area, expected) < 1e-4, "W = 0.93550 P_c |delta_c| = {expected:e} J within 1e-4, got {area:e}");
}

#[test]
fn zero_surface_energy_is_plain_hertz_mindlin() {
    // gamma = 0 must reproduce hertz + restitution + mindlin bit for bit.
    let plain = ContactLaw::build(&LawSpec::default(), &pair(), &registry(), "c").unwrap();
    let jkr = jkr_law(0.0);
    for overlap in [-1e-6, 0.0, 1e-7, 2e-6, 1e-5] {
        let mut k = kin(overlap);
        k.v_t = Vec3::new(0.0, 1e-3, 2e-3);
        k.v_t_pred = k.v_t;
        k.v_n = -0.01;
        k.v_n_pred = -0.01;
        let (mut s1, mut s2) = (vec![0.0; plain.state_len()], vec![0.0; jkr.state_len()]);
        let a = plain.evaluate(&k, &mut s1);
        let b = jkr.evaluate(&k, &mut s2);
        assert_eq!(a, b, "overlap {overlap:e}");
    }
}

/// Spheres of the reference example (soft material, radius R, no gravity) with JKR of
/// surface energy `gamma`, restitution `e`, friction `mu` and rolling friction `mu_r`
/// (EPSD2 when > 0), at `positions` with `velocities` (TOML arrays).
fn jkr_scene(positions: &str, velocities: &str, e: f64, mu: f64, mu_r: f64, gamma: f64) -> Scene {
    let rolling = if mu_r > 0.0 { r#"rolling = { model = "epsd2" }"# } else { "" };
    Scene::from_toml(&format!(
        r#"
gravity = [0.0, 0.0, 0.0]
[domain]
lo = [-0.05, -0.05, -0.05]
hi = [0.05, 0.05, 0.05]
[run]
dt = 2e-7
[[material]]
name = "soft"
youngs_modulus = 1e7
poisson = 0.3
density = 2500.0
[[particle_type]]
name = "p"
material = "soft"
[[interaction]]
materials = ["soft", "soft"]
restitution = {e}
static_friction = {mu}
rolling_friction = {mu_r}
[contact.default]
normal = {{ model = "hertz" }}
damping = {{ model = "restitution" }}
tangential = {{ model = "mindlin" }}
cohesion = {{ model = "jkr", surface_energy = {gamma} }}
{rolling}
[[particles]]
kind = "list"
type = "p"
radius = {R}
positions = [{positions}]
velocities = [{velocities}]
"#
    ))
    .unwrap()
}

fn impact(v: f64) -> (bool, f64) {
    // Two spheres approaching at relative speed v (no damping, no friction, no gravity).
    let gap = 2e-7;
    let (x0, x1) = (-(R + gap / 2.0), R + gap / 2.0);
    let positions = format!("[{x0}, 0.0, 0.0], [{x1}, 0.0, 0.0]");
    let scene = jkr_scene(&positions, &format!("[{}, 0.0, 0.0], [{}, 0.0, 0.0]", v / 2.0, -v / 2.0), 1.0, 0.0, 0.0, GAMMA);
    let mut sim = Simulation::from_scene(&scene, &registry()).unwrap();
    for _ in 0..100_000 {
        sim.step().unwrap();
        let p = sim.particles();
        let (a, b) = (sim.index_of(0).unwrap(), sim.index_of(1).unwrap());
        let dist = (p.pos[b] - p.pos[a]).norm();
        let v_rel = (p.vel[b] - p.vel[a]).x;
        if dist > 2.0 * R + 2e-6 && v_rel > 0.0 {
            return (false, v_rel / v);
        }
    }
    (true, 0.0)
}

#[test]
fn sticks_below_and_bounces_above_the_critical_velocity() {
    // JKR-2 (reference 3.3): V_s = 1.0348 (P_c^5 / (E*^2 R* m*^3))^(1/6) = 1.5367e-2 m/s;
    // below it the spheres stick (tested at 0.98 V_s), above it they separate (1.02 V_s:
    // the threshold within 2 %) with e = sqrt(1 - (V_s/v)^2): 0.1970 at 1.02 V_s,
    // 0.4166 at 1.1 V_s, 0.8660 at 2 V_s, each within 1 %.
    let pc: f64 = 4.712389e-4;
    let (e_eff, r_eff, m_eff): (f64, f64, f64) = (5.494505e6, 5e-4, 5.235988e-6);
    let vs = 1.0348 * (pc.powi(5) / (e_eff * e_eff * r_eff * m_eff.powi(3))).powf(1.0 / 6.0);
    assert!(rel(vs, 1.5367e-2) < 1e-4, "V_s = 1.5367e-2 m/s, got {vs:e}");
    let (stuck, _) = impact(0.98 * vs);
    assert!(stuck, "0.98 V_s sticks");
    for f in [1.02, 1.1, 2.0] {
        let (stuck, e) = impact(f * vs);
        let theory = (1.0 - 1.0 / (f * f)).sqrt();
        assert!(!stuck, "{f} V_s separates");
        assert!(rel(e, theory) < 0.01, "e({f} V_s) = sqrt(1 - (V_s/v)^2) = {theory:.4} within 1 %, got {e:.5}");
    }
}

#[test]
fn sjkr_area_and_force() {
    // Reference 3.4 (LIGGGHTS sjkr): F_coh = -k A with the exact lens area; for equal
    // spheres A = pi (R delta - delta^2 / 4). k = 1e5 J/m^3, delta = 1e-5 m.
    let spec = LawSpec { cohesion: Some(EffectSpec::new("sjkr").with("cohesion_energy_density", 1e5)), ..LawSpec::default() };
    let law = ContactLaw::build(&spec, &pair(), &registry(), "c").unwrap();
    let plain = ContactLaw::build(&LawSpec::default(), &pair(), &registry(), "c").unwrap();
    let delta = 1e-5;
    let area = std::f64::consts::PI * (R * delta - delta * delta / 4.0);
    assert!(rel(dem_jkr::SjkrCohesion::area(&kin(delta)), area) < 1e-9, "lens area");
    let (mut s1, mut s2) = (vec![0.0; law.state_len()], vec![0.0; plain.state_len()]);
    let with = law.evaluate(&kin(delta), &mut s1).normal_force();
    let without = plain.evaluate(&kin(delta), &mut s2).normal_force();
    assert!(rel(without - with, 1e5 * area) < 1e-9, "F_coh = k A = {:e} N", 1e5 * area);
    // No force across a gap and no reach: the contact ends at touch.
    assert_eq!(law.reach(5e-4), 0.0);
    let mut s = vec![0.0; law.state_len()];
    assert!(!law.evaluate(&kin(-1e-7), &mut s).active);
}

fn cluster_scene(n: usize, seed: u64, e: f64) -> Scene {
    // n spheres in a row, touching or nearly so, with random velocities (no gravity).
    let mut rng = dem_core::rng::SplitMix64::new(seed);
    let mut positions = String::new();
    let mut velocities = String::new();
    for k in 0..n {
        let x = k as f64 * (2.0 * R - 2e-7);
        positions += &format!("[{x}, {}, {}],", rng.range(-1e-5, 1e-5), rng.range(-1e-5, 1e-5));
        velocities += &format!("[{}, {}, {}],", rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), rng.range(-0.05, 0.05));
    }
    jkr_scene(&positions, &velocities, e, 0.5, 0.01, 0.5)
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]

    /// With JKR (plus friction and rolling) and no external force, total linear and
    /// angular momentum stay constant (reference 7, items 2-3): JKR acts along the
    /// normal and in pairs, so action-reaction holds as for the other effects.
    #[test]
    fn jkr_cluster_conserves_momentum(n in 2usize..8, seed in 0u64..1000, e in 0.3f64..1.0) {
        let mut sim = Simulation::from_scene(&cluster_scene(n, seed, e), &registry()).unwrap();
        let momenta = |s: &Simulation| {
            let p = s.particles();
            let (mut lin, mut ang) = (Vec3::zeros(), Vec3::zeros());
            for i in 0..p.len() {
                lin += p.vel[i] * p.mass[i];
                ang += p.pos[i].cross(&(p.vel[i] * p.mass[i])) + p.omega[i] * p.inertia(i);
            }
            (lin, ang)
        };
        let (l0, a0) = momenta(&sim);
        let scale_l = (0..n).map(|i| sim.particles().mass[i] * sim.particles().vel[i].norm()).sum::<f64>();
        sim.run_steps(400).unwrap();
        let (l1, a1) = momenta(&sim);
        proptest::prop_assert!((l1 - l0).norm() <= 1e-12 * scale_l, "linear momentum {l0:?} -> {l1:?}");
        proptest::prop_assert!((a1 - a0).norm() <= 1e-9 * (a0.norm() + scale_l * R), "angular momentum {a0:?} -> {a1:?}");
    }

    /// An adhesive impact never gives back more energy than it took (no work is done
    /// from outside): the rebound speed is at most the impact speed, for any speed and
    /// any restitution, and it is zero below V_s.
    #[test]
    fn jkr_impact_never_gains_energy(f in 0.5f64..4.0) {
        let v = f * 1.5367e-2;
        let (stuck, e) = impact(v);
        proptest::prop_assert!(stuck || (0.0..=1.0).contains(&e), "rebound ratio {e} at {f} V_s");
        if f < 0.98 {
            proptest::prop_assert!(stuck, "sticks below V_s ({f} V_s)");
        }
    }
}

/// A clump of 64 spheres on a lattice of spacing 2R - 2e-7 m with +-3e-7 m of jitter
/// (pairs overlapping, and apart within the JKR reach of 1.4e-6 m) and random velocities,
/// with `jkr` (gamma 0.5) or, when `sjkr`, `sjkr` (k = 2e5 J/m^3) as the cohesion stage.
fn clump_scene(seed: u64, sjkr: bool) -> Scene {
    let mut rng = dem_core::rng::SplitMix64::new(seed);
    let (mut positions, mut velocities) = (String::new(), String::new());
    for k in 0..64 {
        let c = [k % 4, (k / 4) % 4, k / 16].map(|c| c as f64 * (2.0 * R - 2e-7) + rng.range(-3e-7, 3e-7));
        positions += &format!("[{}, {}, {}],", c[0], c[1], c[2]);
        velocities += &format!("[{}, {}, {}],", rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), rng.range(-0.05, 0.05));
    }
    let mut scene = jkr_scene(&positions, &velocities, 0.5, 0.5, 0.05, 0.5);
    if sjkr {
        scene.contact.default.cohesion = Some(EffectSpec::new("sjkr").with("cohesion_energy_density", 2e5));
    }
    scene
}

#[test]
fn batched_cohesion_equals_the_effect_pipeline_over_whole_runs() {
    // Laws with jkr or sjkr run on the batch kernel (where the CPU vectorises it): whole
    // runs with and without batching end bit-identical, positions, velocities and spins,
    // and energy budgets, while contacts form, neck, detach and re-form.
    for sjkr in [false, true] {
        let scene = clump_scene(3, sjkr);
        let mut a = Simulation::from_scene(&scene, &registry()).unwrap();
        let mut b = Simulation::from_scene(&scene, &registry()).unwrap().without_batching();
        assert!(a.law(0, 0).unwrap().batch_params().is_some(), "the cohesion law batches");
        let contacts0 = a.contact_count();
        a.run_steps(4000).unwrap();
        b.run_steps(4000).unwrap();
        let p = (a.particles(), b.particles());
        for id in 0..64 {
            let (i, j) = (a.index_of(id).unwrap(), b.index_of(id).unwrap());
            let bits = |v: &Vec3| v.map(f64::to_bits);
            assert_eq!(bits(&p.0.pos[i]), bits(&p.1.pos[j]), "sjkr {sjkr}: particle {id} position");
            assert_eq!(bits(&p.0.vel[i]), bits(&p.1.vel[j]), "sjkr {sjkr}: particle {id} velocity");
            assert_eq!(bits(&p.0.omega[i]), bits(&p.1.omega[j]), "sjkr {sjkr}: particle {id} spin");
        }
        assert_eq!(a.energy(), b.energy(), "sjkr {sjkr}: energy budgets differ");
        assert!(contacts0 > 20 && a.contact_count() > 0, "the clump has contacts ({contacts0}, then {})", a.contact_count());
    }
}

/// A held contact follows a new surface energy at once (a branch or a change on a
/// running run): its history keeps R*^(1/3), not a unit made with the old gamma. At
/// the zero-force overlap of gamma = 0.1 (reference 3.1: delta0 = 1.698940e-6 m) the
/// contact attached under 0.1 carries, under 0.4, the force of a 0.4 contact there.
#[test]
fn a_held_contact_takes_a_new_surface_energy() {
    let (old, new) = (jkr_law(GAMMA), jkr_law(0.4));
    let d0 = 1.698940e-6;
    let mut state = vec![0.0; old.state_len()];
    old.evaluate(&kin(1e-7), &mut state);
    assert!(old.evaluate(&kin(d0), &mut state).normal_force().abs() < 1e-9, "zero force at delta0 under the old gamma");
    let under_new = new.evaluate(&kin(d0), &mut state).normal_force();
    let expected = dem_jkr::JkrCohesion::new(pair().e_eff, 0.4).force_at(d0, 0.5e-3);
    assert!(rel(under_new, expected) < 1e-9, "{under_new} vs {expected}");
    assert!(expected < -1e-4, "more adhesion pulls the held contact in");
}
