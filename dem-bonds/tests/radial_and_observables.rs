//! The radial bond profile (`RadialScale`, `[bonds.radial_scale]`) and the bond set's
//! observables (`bonds.energy`, `bonds.broken.<group>[.<mode>]`).
//!
//! Expected factors are worked by hand from f(d) = c + (1 - c) min(d/R, 1) (the
//! profile's definition in `dem_bonds::radial`).

use dem_bonds::{BondOptions, BondParams, BondSet, BondTable, BreakMode, RadialScale, SharedBonds};
use dem_core::model::{Model, ModelRegistry};
use dem_core::provider::ForceProvider;
use dem_core::{EffectRegistry, Material, Simulation, Vec3, builder::SceneBuilder};
use std::path::PathBuf;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-14 * b.abs().max(1.0)
}

#[test]
fn factor_is_c_on_the_axis_linear_to_one_at_the_surface_and_one_beyond() {
    // Axis through (5, 0, 0) along -x (not unit length: normalised by the code).
    let s =
        RadialScale { origin: [5.0, 0.0, 0.0], axis: [-3.0, 0.0, 0.0], radius: 0.01, strength_at_centre: 0.2, stiffness_at_centre: 0.5 };
    s.validate("radial_scale").unwrap();
    // d = 0: (c_s, c_k) = (0.2, 0.5).
    let (fs, fk) = s.factor(Vec3::new(-7.0, 0.0, 0.0));
    assert!(close(fs, 0.2) && close(fk, 0.5), "{fs} {fk}");
    // d = R/2 (in the y-z plane, 3-4-5): 0.2 + 0.8/2 = 0.6, 0.5 + 0.5/2 = 0.75.
    assert!(close(s.distance(Vec3::new(1.0, 0.003, 0.004)), 0.005));
    let (fs, fk) = s.factor(Vec3::new(1.0, 0.003, 0.004));
    assert!(close(fs, 0.6) && close(fk, 0.75), "{fs} {fk}");
    // d = R and d = 2R: exactly 1.
    assert_eq!(s.factor(Vec3::new(0.0, 0.01, 0.0)), (1.0, 1.0));
    assert_eq!(s.factor(Vec3::new(0.0, 0.0, -0.02)), (1.0, 1.0));
    // A tilted axis: (1, 0, 0) lies 1/sqrt(2) from the axis along (1, 1, 0); with
    // c = 0 and R = 1 the factor is the distance itself.
    let t = RadialScale { origin: [0.0; 3], axis: [1.0, 1.0, 0.0], radius: 1.0, strength_at_centre: 1e-3, stiffness_at_centre: 1.0 };
    let (fs, fk) = t.factor(Vec3::new(1.0, 0.0, 0.0));
    assert!(close(fs, 1e-3 + (1.0 - 1e-3) * std::f64::consts::FRAC_1_SQRT_2) && fk == 1.0, "{fs}");
}

#[test]
fn bad_profiles_are_errors_naming_the_field() {
    let good = RadialScale { origin: [0.0; 3], axis: [1.0, 0.0, 0.0], radius: 0.036, strength_at_centre: 0.5, stiffness_at_centre: 0.5 };
    let cases = [
        (RadialScale { axis: [0.0; 3], ..good }, "p.axis"),
        (RadialScale { radius: -0.036, ..good }, "p.radius"),
        (RadialScale { radius: 0.0, ..good }, "p.radius"),
        (RadialScale { strength_at_centre: 0.0, ..good }, "p.strength_at_centre"),
        (RadialScale { stiffness_at_centre: -1.0, ..good }, "p.stiffness_at_centre"),
        (RadialScale { origin: [f64::NAN, 0.0, 0.0], ..good }, "p.origin"),
    ];
    for (s, field) in cases {
        let e = s.validate("p").unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}

/// Four bonded pairs of beads (radius 1 mm, along x) whose midpoints lie 0, R/2, R
/// and 2R from the x axis, R = 10 mm.
fn four_pairs() -> Simulation {
    let mut b = SceneBuilder::new().material(Material::from_youngs("S", 1e7, 0.3, 1000.0)).interaction("S", "S", 0.5, 0.3, 0.0).dt(1e-8);
    for (y, z) in [(0.0, 0.0), (0.003, 0.004), (0.01, 0.0), (0.0, 0.02)] {
        b = b.sphere("S", 1e-3, [-1e-3, y, z], [0.0; 3]).sphere("S", 1e-3, [1e-3, y, z], [0.0; 3]);
    }
    b.build_simulation(&EffectRegistry::with_core()).unwrap()
}

#[test]
fn apply_radial_scale_scales_each_bond_by_its_midpoint_radius() {
    let sim = four_pairs();
    let base = BondParams { sn: 1e12, st: 4e11, sigma_c: 1e6, tau_c: 2e6, radius: 1e-3 };
    let mut set = BondSet::create(&sim, &BondTable::single("A", "S-S", base), &BondOptions::default()).unwrap();
    assert_eq!(set.len(), 4, "one bond per pair, none between pairs");
    let s = RadialScale::new(Vec3::zeros(), Vec3::x(), 0.01, 0.2, 0.5).unwrap();
    // A bad profile changes nothing.
    let bad = RadialScale { axis: [0.0; 3], ..s };
    assert!(set.apply_radial_scale(sim.particles(), &bad).unwrap_err().to_string().contains("radial_scale.axis"));
    assert_eq!(*set.params(0), base);
    set.apply_radial_scale(sim.particles(), &s).unwrap();
    // (strength, stiffness) at d = 0, R/2, R, 2R, by hand.
    let expected = [(0.2, 0.5), (0.6, 0.75), (1.0, 1.0), (1.0, 1.0)];
    for (k, (fs, fk)) in expected.into_iter().enumerate() {
        assert_eq!(set.ids(k), (2 * k as u64, 2 * k as u64 + 1), "bond order");
        let q = set.params(k);
        assert!(close(q.sigma_c, 1e6 * fs) && close(q.tau_c, 2e6 * fs), "bond {k}: {q:?}");
        assert!(close(q.sn, 1e12 * fk) && close(q.st, 4e11 * fk), "bond {k}: {q:?}");
        assert_eq!(q.radius, 1e-3, "the bond radius is not scaled");
    }
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-bonds-radial-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("bonds.toml"),
        "[[bond]]\ngroup = \"A\"\npairs = [\"S-S\"]\nsn = 5e13\nst = 1.9e13\nsigma_c = 1e7\ntau_c = 1e7\nradius = 1e-3\n",
    )
    .unwrap();
    d
}

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::with_core();
    dem_bonds::register(&mut r);
    r
}

/// A bonded pair on the x axis, with `radial` appended after `[bonds]`.
fn doc(radial: &str) -> String {
    format!(
        r#"
gravity = [0.0, 0.0, 0.0]
[domain]
lo = [-0.01, -0.01, -0.01]
hi = [0.01, 0.01, 0.01]
[run]
dt = 1e-8
[[material]]
name = "steel"
youngs_modulus = 1e6
poisson = 0.3
density = 7800.0
[[particle_type]]
name = "S"
material = "steel"
[[interaction]]
materials = ["steel", "steel"]
restitution = 0.5
static_friction = 0.3
[[particles]]
kind = "list"
type = "S"
radius = 1e-3
positions = [[-1e-3, 0.0, 0.0], [1e-3, 0.0, 0.0]]
[bonds]
table = "bonds.toml"
{radial}
"#
    )
}

const RADIAL: &str = "[bonds.radial_scale]\norigin = [0.0, 0.0, 0.0]\naxis = [1.0, 0.0, 0.0]\nradius = 0.005\nstrength_at_centre = 0.5\nstiffness_at_centre = 0.8\n";

#[test]
fn document_profile_is_listed_in_params_hashed_and_applied() {
    let dir = temp("doc");
    let r = registry();
    let off = Model::from_toml(&doc(""), &dir, &r).unwrap();
    assert!(!off.params().iter().any(|p| p.path.starts_with("bonds.radial_scale")), "absent = off, nothing listed");
    let mut m = Model::from_toml(&doc(RADIAL), &dir, &r).unwrap();
    assert_ne!(m.hash(), off.hash());
    let params = m.params();
    for (path, value) in [("bonds.radial_scale.strength_at_centre", 0.5), ("bonds.radial_scale.stiffness_at_centre", 0.8)] {
        let p = params.iter().find(|p| p.path == path).unwrap_or_else(|| panic!("{path} missing"));
        assert_eq!(p.value, value);
        assert_eq!(p.info.units, "1");
        assert!(p.info.min > 0.0 && p.info.min <= 1e-3 && p.info.max >= 10.0 && p.info.probe == 0.1, "{:?}", p.info);
        let before = m.hash();
        m.set(path, value - 0.1).unwrap();
        assert_ne!(m.hash(), before, "{path} enters the hash");
        m.set(path, value).unwrap();
        assert_eq!(m.hash(), before, "{path}: the same value hashes alike");
    }
    // The geometry enters the hash too.
    let before = m.hash();
    m.set("bonds.radial_scale.radius", 0.006).unwrap();
    assert_ne!(m.hash(), before);
    m.set("bonds.radial_scale.radius", 0.005).unwrap();

    // Built: the pair lies on the axis, so its stiffness is x 0.8 and the bond's stable
    // step (2/omega_max, omega^2 linear in every stiffness) grows by 1/sqrt(0.8).
    let dt_of = |m: &Model| {
        let sim = m.build().unwrap();
        let p = sim.providers().iter().find(|p| p.name() == "bonds").unwrap();
        p.stable_time_step(sim.particles()).unwrap().0
    };
    let (a, b) = (dt_of(&off), dt_of(&m));
    assert!(close(b / a, 1.0 / 0.8f64.sqrt()), "{a:e} {b:e}");
}

#[test]
fn bad_document_profiles_are_config_errors_naming_path_and_fix() {
    let dir = temp("bad");
    let r = registry();
    let cases = [
        ("radius = 0.005", "radius = -0.005", "bonds.radial_scale.radius"),
        ("axis = [1.0, 0.0, 0.0]", "axis = [0.0, 0.0, 0.0]", "bonds.radial_scale.axis"),
        ("strength_at_centre = 0.5", "strength_at_centre = 0.0", "bonds.radial_scale.strength_at_centre"),
        ("stiffness_at_centre = 0.8", "stiffness_at_centre = 20.0", "bonds.radial_scale.stiffness_at_centre"),
        ("strength_at_centre = 0.5", "strenght_at_centre = 0.5", "strenght_at_centre"),
        ("radius = 0.005\n", "", "radius"),
    ];
    for (from, to, field) in cases {
        let text = doc(&RADIAL.replace(from, to));
        let e = Model::from_toml(&text, &dir, &r).unwrap_err().to_string();
        assert!(e.contains(field), "{to}: {e}");
    }
    // Bounds through `set`: refused, the model unchanged.
    let mut m = Model::from_toml(&doc(RADIAL), &dir, &r).unwrap();
    let before = m.hash();
    let e = m.set("bonds.radial_scale.strength_at_centre", -1.0).unwrap_err().to_string();
    assert!(e.contains("bonds.radial_scale.strength_at_centre"), "{e}");
    assert_eq!(m.hash(), before);
}

/// Three bonded pairs, one per group, 10 mm apart: A pulled apart along its axis
/// (tension; tau_c out of reach), B sheared across it (shear; sigma_c out of reach), C
/// at rest. Group D is in the table but has no bond (its pair of types is never within
/// the gap). The break loads are sigma_c A = tau_c A = 1e3 x pi 1e-6 = 3.1e-3 N,
/// reached after an extension of 2e-11 m (A) or a slip of 5e-11 m (B), a few steps at
/// 1 mm/s and dt = 1e-8 s; the pairs' kinetic energy (8e-12 J) is far above what the
/// bonds store at breakage (3e-14 J, 8e-14 J), so both break.
fn three_groups() -> (Simulation, BondTable) {
    let mut b = SceneBuilder::new().dt(1e-8);
    for m in ["S", "T", "U"] {
        b = b.material(Material::from_youngs(m, 1e6, 0.3, 7800.0));
    }
    for (x, y) in [("S", "S"), ("T", "T"), ("U", "U"), ("S", "T"), ("S", "U"), ("T", "U")] {
        b = b.interaction(x, y, 0.5, 0.3, 0.0);
    }
    let v = 5e-4;
    let sim = b
        .sphere("S", 1e-3, [-1e-3, 0.0, 0.0], [-v, 0.0, 0.0])
        .sphere("S", 1e-3, [1e-3, 0.0, 0.0], [v, 0.0, 0.0])
        .sphere("T", 1e-3, [-1e-3, 0.01, 0.0], [0.0, -v, 0.0])
        .sphere("T", 1e-3, [1e-3, 0.01, 0.0], [0.0, v, 0.0])
        .sphere("U", 1e-3, [-1e-3, -0.01, 0.0], [0.0; 3])
        .sphere("U", 1e-3, [1e-3, -0.01, 0.0], [0.0; 3])
        .build_simulation(&EffectRegistry::with_core())
        .unwrap();
    let entry = |g: &str, pair: &str, sigma: f64, tau: f64| {
        format!(
            "[[bond]]\ngroup = \"{g}\"\npairs = [\"{pair}\"]\nsn = 5e13\nst = 1.923e13\nsigma_c = {sigma:e}\ntau_c = {tau:e}\nradius = 1e-3\n"
        )
    };
    let table = [entry("A", "S-S", 1e3, 1e30), entry("B", "T-T", 1e30, 1e3), entry("C", "U-U", 1e7, 1e7), entry("D", "S-T", 1e7, 1e7)];
    (sim, BondTable::from_toml(&table.concat()).unwrap())
}

#[test]
fn observables_count_breaks_per_group_and_mode_and_report_stored_energy() {
    let (mut sim, table) = three_groups();
    let bonds = SharedBonds::new(BondSet::create(&sim, &table, &BondOptions::default()).unwrap());
    assert_eq!(bonds.lock().len(), 3);
    sim.add_provider(bonds.provider()).unwrap();
    let names = sim.observables();
    for g in ["A", "B", "C", "D"] {
        for suffix in ["", ".tension", ".shear"] {
            let name = format!("bonds.broken.{g}{suffix}");
            assert!(names.contains(&name), "{name} not in {names:?}");
            assert_eq!(sim.observe(&name), Some(0.0), "{name} before any step");
        }
    }
    assert!(names.iter().any(|n| n == "bonds.energy"));
    assert_eq!(sim.observe("bonds.energy"), Some(0.0), "stress-free at creation");

    // One step: loaded, nothing broken yet (the breaking loads take a few steps).
    sim.run_steps(1).unwrap();
    let e = sim.observe("bonds.energy").unwrap();
    let set = bonds.lock();
    let by_loads: f64 = set.loads(sim.particles()).iter().filter(|l| l.intact).map(|l| l.energy).sum();
    assert_eq!(set.intact_count(), 3);
    assert!(e > 0.0 && e == set.energy().stored && e == set.stored_energy(), "{e:e}");
    assert!(close(e, by_loads), "{e:e} vs {by_loads:e}");
    drop(set);

    sim.run_steps(199).unwrap();
    let expect = [
        ("bonds.intact", 1.0),
        ("bonds.broken", 2.0),
        ("bonds.broken.A", 1.0),
        ("bonds.broken.A.tension", 1.0),
        ("bonds.broken.A.shear", 0.0),
        ("bonds.broken.B", 1.0),
        ("bonds.broken.B.tension", 0.0),
        ("bonds.broken.B.shear", 1.0),
        ("bonds.broken.C", 0.0),
        ("bonds.broken.D", 0.0),
        // Only the resting pair C is left, stress-free.
        ("bonds.energy", 0.0),
    ];
    for (name, value) in expect {
        assert_eq!(sim.observe(name), Some(value), "{name}");
    }
    assert_eq!(sim.observe("bonds.broken.E"), None);
    assert_eq!(sim.observe("bonds.broken.A.bending"), None);
    let set = bonds.lock();
    let modes: Vec<(&str, BreakMode)> = set.events().iter().map(|e| (e.group.as_str(), e.mode)).collect();
    assert_eq!(modes.len(), 2);
    assert!(modes.contains(&("A", BreakMode::Tension)) && modes.contains(&("B", BreakMode::Shear)), "{modes:?}");
    assert_eq!(set.breaks_in_group("B", BreakMode::Shear), Some(1));

    // The counters come back with a checkpoint (they are derived from it).
    let state = set.checkpoint().unwrap();
    let mut fresh = BondSet::create(&sim, &table, &BondOptions::default()).unwrap();
    assert_eq!(fresh.observe("bonds.broken"), Some(0.0));
    fresh.restore(&state, sim.particles()).unwrap();
    for (name, value) in expect {
        assert_eq!(fresh.observe(name), Some(value), "restored {name}");
    }
}
