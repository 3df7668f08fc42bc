//! The small pile (`scenes/pile-small.toml`, 1,000 of the study's particles in a
//! 10 mm tube) through the sweep, and the scene overrides doing what they say. The
//! bit-identity of a staged pile on one and two threads is `tests/tests/model_document.rs`
//! (`a_staged_pile_is_bit_identical_on_one_and_two_threads`).

use dem_core::model::{Experiment, Model, ModelRegistry};
use std::path::PathBuf;
use straw_model::pile;

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::with_core();
    dem_jkr::register(r.effects_mut());
    dem_geometry::register(&mut r);
    dem_bonds::register(&mut r);
    r
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("straw-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The stacking angle grows with the surface energy: 0, 0.2 and 0.3 J/m^2, one fill
/// branched three ways (the sweep's own path), seed 1.
///
/// Why these values: on this small pile a JKR surface energy of 0.3 J/m^2 already pulls
/// more than 20 times a particle's weight (3 pi gamma R* against m g), so the pile stands
/// as a column (71-84 degrees on seeds 1-3), while without cohesion it spreads to a low
/// heap (7.7-11.2 degrees). Between 0 and 0.1 J/m^2 the rise is within the seed scatter
/// of a 1,000-particle pile (seed 3: 11.16 and 11.43 degrees; seeds 1 and 2: +8.6 and
/// +3.7), so 0.1 would test the noise; 0.2 lies well between (18.1 and 39.9 degrees on
/// seeds 1 and 3). At 0.4 one seed of three went unstable at dt = 1e-5 s (the time-step
/// check does not know JKR), so the test stays below it.
#[test]
fn a_small_pile_steepens_with_surface_energy() {
    let model = Model::from_file(&scene("pile-small.toml"), &registry()).unwrap();
    let out = temp("pile-small-sweep");
    let points = pile::sweep(&model, &[0.0, 0.2, 0.3], &[1], &out, 2, &|_| {}).unwrap();
    let angles: Vec<(f64, f64)> = points.iter().map(|p| (p.surface_energy, p.mean_deg)).collect();
    for p in &points {
        assert!(p.error.is_none(), "{} J/m^2 failed: {:?}", p.surface_energy, p.error);
    }
    assert!(angles.windows(2).all(|w| w[1].1 > w[0].1), "the angle does not rise with the surface energy: {angles:?}");
    assert!(out.join("gamma-0.3/seed-1/pile.csv").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// A scene override changes the set-up as it says: the small pile's tube radius,
/// particle count and fill region are those of its file, and the built tube holds the
/// fill inside its 10 mm (the default's is 20 mm).
#[test]
fn a_scene_override_sets_up_the_tube_and_fill_it_names() {
    let reg = registry();
    let default = pile::default_model(&reg).unwrap();
    let mut small = Model::from_file(&scene("pile-small.toml"), &reg).unwrap();
    let radius = "wall.tube.shape.cylinder.radius";
    assert_eq!((default.get(radius).unwrap(), small.get(radius).unwrap()), (0.02, 0.01));
    assert_eq!(small.get("particles.0.count").unwrap(), 1000.0);
    assert_eq!(small.get("wall.tube.motion.linear.velocity.2").unwrap(), 0.2);
    // The same material and contact law as the default.
    for path in ["interaction.straw.straw.rolling_friction", "material.straw.shear_modulus", pile::SURFACE_ENERGY] {
        assert_eq!(small.get(path).unwrap(), default.get(path).unwrap(), "{path}");
    }
    small.set("run.threads", 1.0).unwrap();
    let mut exp = Experiment::new(small).unwrap();
    let n = exp.simulation().particles().len();
    assert_eq!(n, 1000);
    let outside = |exp: &Experiment, r: f64| {
        let p = exp.simulation().particles();
        (0..p.len()).filter(|&i| p.pos[i].x.hypot(p.pos[i].y) + p.radius[i] > r).count()
    };
    // Placed inside the region of 9.5 mm, and held by the 10 mm tube through the fill
    // (overlaps with the wall are a few micrometres).
    assert_eq!(outside(&exp, 0.0095 + 1e-12), 0);
    pile::in_pool(&mut exp, |exp| exp.run_through(Some("fill"), |_, _| {})).unwrap();
    assert_eq!(outside(&exp, 0.01 + 2e-5), 0);
    assert!(outside(&exp, 0.0095) > 0, "the fill spreads to the tube's wall, past the placing region");
}

/// The LIGGGHTS override reproduces the anchor's set-up: 6,000 spheres of radius
/// 0.95 mm +-5 %, no cohesion, a tube of 20 mm radius and 80 mm height lifted at
/// 0.05 m/s, stages of 0.4, 1 and 0.5 s run to their full length, dt 1e-5 s.
#[test]
fn the_liggghts_override_is_the_anchor_set_up() {
    let m = Model::from_file(&scene("pile-liggghts.toml"), &registry()).unwrap();
    assert_eq!(m.get("particles.0.count").unwrap(), 6000.0);
    assert_eq!((m.get("particles.0.radius.0").unwrap(), m.get("particles.0.radius.1").unwrap()), (0.0009025, 0.0009975));
    assert_eq!(m.get("wall.tube.shape.cylinder.radius").unwrap(), 0.02);
    assert_eq!(m.get("wall.tube.shape.cylinder.length").unwrap(), 0.08);
    assert_eq!(m.get("wall.tube.motion.linear.velocity.2").unwrap(), 0.05);
    assert_eq!(m.get("run.dt").unwrap(), 1e-5);
    assert!(m.get(pile::SURFACE_ENERGY).is_err(), "no cohesion");
    let stages: Vec<(&str, Option<f64>, usize)> = m.scene().stages.iter().map(|s| (s.name.as_str(), s.duration, s.until.len())).collect();
    assert_eq!(stages, [("fill", Some(0.4), 0), ("lift", Some(1.0), 0), ("settle", Some(0.5), 0)]);
    assert_eq!(m.scene().contact.default.rolling.as_ref().map(|r| r.model.as_str()), Some("epsd2"));
}
