//! JKR cohesion (dem-jkr) works against walls through the same pipeline: a sphere with
//! R* = R = 0.5 mm, m* = m = 5.236e-6 kg on a rigid wall with E* = E/(1 - nu^2) = 5.494505e6 Pa
//! and gamma = 0.1 J/m^2 is case JKR-2 of the physics reference (3.3): it sticks below
//! V_s = 1.5367e-2 m/s (tested at 0.98 V_s) and rebounds above it with
//! e = sqrt(1 - (V_s/v)^2) (0.1970, 0.4166, 0.8660 at 1.02, 1.1, 2 V_s; within 1 %), on a plane
//! and on a triangulated plate.

use dem_core::contact::EffectSpec;
use dem_core::{EffectRegistry, LawSpec, Vec3};
use dem_geometry::{Shape, TriMesh, Wall, Walls};
use tests::*;

const BEAD: Mat = Mat { name: "bead", youngs: 5.0e6, poisson: 0.3, density: 10_000.0 };
const V_S: f64 = 1.5367e-2;

fn registry() -> EffectRegistry {
    let mut r = EffectRegistry::with_core();
    dem_jkr::register(&mut r);
    r
}

/// Returns (stuck, restitution) of a normal impact at `v` on `shape`.
fn drop_on(shape: Shape, v: f64) -> (bool, f64) {
    let r = 0.0005;
    let law = LawSpec { cohesion: Some(EffectSpec::new("jkr").with("surface_energy", 0.1)), ..LawSpec::default() };
    let b = SceneBuilder::new()
        .material(&BEAD)
        .interaction(BEAD.name, BEAD.name, 1.0, 0.0, 0.0)
        .domain([-0.01; 3], [0.01; 3], [false; 3])
        .dt(2e-7)
        .law(law)
        .sphere("bead", r, [0.0013, 0.0021, r + 2e-7], [0.0, 0.0, -v]);
    let reg = registry();
    let mut sim = dem_core::Simulation::from_scene(&b.build(), &reg).unwrap();
    let walls = Walls::new(vec![Wall::new("w", shape, "bead").rigid()], &sim, &reg).unwrap();
    sim.add_provider(Box::new(walls)).unwrap();
    for _ in 0..100_000 {
        sim.step().unwrap();
        let (x, vel, _) = state_of(&sim, 0);
        if x.z > r + 2e-6 && vel.z > 0.0 {
            return (false, vel.z / v);
        }
    }
    (true, 0.0)
}

#[test]
fn jkr_sticks_and_bounces_against_walls() {
    let shapes = || {
        [
            Shape::Plane { point: Vec3::zeros(), normal: Vec3::z(), size: 0.01 },
            Shape::Mesh(Box::new(TriMesh::plate([-0.005, -0.005], [0.005, 0.005], 0.0, 5, 5))),
        ]
    };
    for s in shapes() {
        assert!(drop_on(s, 0.98 * V_S).0, "0.98 V_s sticks");
    }
    // Above the threshold (1.02 V_s: the threshold within 2 %), e = sqrt(1 - (V_s/v)^2):
    // 0.1970 at 1.02 V_s, 0.4166 at 1.1 V_s, 0.8660 at 2 V_s, each within 1 % (issue).
    for f in [1.02f64, 1.1, 2.0] {
        let theory = (1.0 - 1.0 / (f * f)).sqrt();
        for s in shapes() {
            let (stuck, e) = drop_on(s, f * V_S);
            assert!(!stuck, "{f} V_s separates");
            assert!(rel_err(e, theory) < 0.01, "e({f} V_s) = {theory:.4} within 1 %, got {e:.5}");
        }
    }
}
