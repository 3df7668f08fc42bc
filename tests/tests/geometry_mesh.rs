//! Triangle meshes behave like the surfaces they approximate.
//!
//! * Contact rule (dem_geometry::mesh): one contact for a sphere over a face, an edge or a
//!   vertex of a flat plate, and over a convex edge or corner of a box; one contact per face
//!   in a concave corner; normals along the face normal, the edge bisector or the corner diagonal.
//! * Chung & Ooi Test 3 (normal, e = 0.5) and Test 4 (50 deg, mu = 0.092, e = 0.98) impacts on
//!   triangulated plates with 50 mm and 2.5 mm triangles, on a face, an edge and a vertex: the
//!   rebound velocity equals the analytic plane's within 0.5 %.
//! * Static rest on a plate (HM-7, reference 7.9): delta_eq = 6.678382e-8 m within 1e-3.
//! * A glass sphere rolling across a plate of 5 mm triangles: the normal force stays within
//!   1 % of m g at every step (one contact at every step).
//! * A rotating tessellated drum (R = 50 mm, 64 x 10 or 64 x 19 facets, 3 rad/s; 2,000
//!   particles for 100,000 steps in the ignored long test, 300 for 8,000 steps here): no particle leaks through the mesh.

use dem_core::{LawSpec, Vec3};
use dem_geometry::mesh::Feature;
use dem_geometry::{Motion, Shape, TriMesh, Wall};
use tests::geometry::*;
use tests::*;

fn count(mesh: &TriMesh, x: Vec3, r: f64) -> Vec<dem_geometry::Touch> {
    let mut out = Vec::new();
    mesh.touches(&x, r, &mut out);
    out
}

#[test]
fn flat_plate_gives_one_contact_on_face_edge_and_vertex() {
    let mut plate = TriMesh::plate([-0.02, -0.02], [0.02, 0.02], 0.0, 4, 4); // 10 mm squares
    plate.build_grid(0.005);
    let r = 0.005;
    let h = 0.0049;
    for (what, x, y) in [
        ("face", 0.003, 0.001),
        ("diagonal edge", 0.005, 0.005),
        ("grid edge", 0.0, 0.004),
        ("vertex", 0.0, 0.0),
        ("near vertex", 1e-9, -1e-9),
    ] {
        let t = count(&plate, Vec3::new(x, y, h), r);
        assert_eq!(t.len(), 1, "{what}: {t:?}");
        assert!((t[0].normal - Vec3::z()).norm() < 1e-9, "{what}: normal {:?}", t[0].normal);
        assert!((t[0].distance - h).abs() < 1e-12, "{what}: distance {}", t[0].distance);
    }
    // Beside the plate's corner: one vertex contact, normal from the corner to the centre.
    let t = count(&plate, Vec3::new(0.022, 0.023, 0.001), r);
    assert_eq!(t.len(), 1);
    assert!(matches!(t[0].feature, Feature::Vertex(_)));
    assert!((t[0].normal - Vec3::new(0.002, 0.003, 0.001).normalize()).norm() < 1e-9);
}

#[test]
fn box_edges_and_corners_give_the_right_normals() {
    let mut b = TriMesh::cuboid(Vec3::new(-0.01, -0.01, -0.01), Vec3::new(0.01, 0.01, 0.01));
    b.build_grid(0.005);
    let r = 0.005;
    // Convex edge (x = y = 0.01): one contact along the bisector.
    let t = count(&b, Vec3::new(0.012, 0.012, 0.0), r);
    assert_eq!(t.len(), 1, "{t:?}");
    assert!((t[0].normal - Vec3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-9);
    assert!((t[0].distance - 0.002 * 2f64.sqrt()).abs() < 1e-12);
    // Convex corner: one contact along the diagonal.
    let t = count(&b, Vec3::new(0.012, 0.012, 0.012), r);
    assert_eq!(t.len(), 1, "{t:?}");
    assert!((t[0].normal - Vec3::new(1.0, 1.0, 1.0).normalize()).norm() < 1e-9);
    // Over a face next to a convex edge: only the face.
    let t = count(&b, Vec3::new(0.009, 0.0, 0.013), r);
    assert_eq!(t.len(), 1, "{t:?}");
    assert!((t[0].normal - Vec3::z()).norm() < 1e-9);
    // Inside, in a concave corner: one contact per face, normals +x, +y, +z (into the box).
    let t = count(&b, Vec3::new(-0.007, -0.007, -0.007), r);
    assert_eq!(t.len(), 3, "{t:?}");
    for n in [Vec3::x(), Vec3::y(), Vec3::z()] {
        assert!(t.iter().any(|c| (c.normal - n).norm() < 1e-9 && (c.distance - 0.003).abs() < 1e-12), "missing {n:?}: {t:?}");
    }
    // Inside, along a concave edge: two contacts.
    assert_eq!(count(&b, Vec3::new(-0.007, -0.007, 0.0), r).len(), 2);
}

/// Rebound velocity of an Al oxide sphere (R = 2.5 mm, 3.9 m/s, `theta` from the normal) on
/// wall `shape` (rigid), hitting it at (x, y).
fn rebound(shape: Shape, x: f64, y: f64, theta: f64, e: f64, mu: f64) -> Vec3 {
    let (m, r, v) = (AL_OXIDE, 0.0025, 3.9);
    let th = theta.to_radians();
    let t_c = hertz_contact_duration(m.sphere_mass(r), r, e_rigid(&m), v * th.cos());
    let mut b = SceneBuilder::new()
        .material(&m)
        .material(&Q235)
        .interaction(m.name, Q235.name, e, mu, 0.0)
        .interaction(m.name, m.name, e, mu, 0.0)
        .dt(t_c / 200.0)
        .max_velocity(v)
        .law(LawSpec::default())
        .sphere(m.name, r, [x, y, r * 1.0001], [v * th.sin(), 0.0, -v * th.cos()]);
    b.scene.run.allow_large_time_step = true;
    let (mut sim, h) = wall_sim(b, vec![Wall::new("w", shape, "q235").rigid()]);
    run_wall_impact(&mut sim, &h, "w", 0.0, 4000).after.0
}

#[test]
fn impacts_on_triangulated_plates_match_the_analytic_plane() {
    let plane = || Shape::Plane { point: Vec3::zeros(), normal: Vec3::z(), size: 0.1 };
    for (theta, e, mu) in [(0.0, 0.5, 0.0), (50.0, 0.98, 0.092)] {
        let reference = rebound(plane(), 0.0, 0.0, theta, e, mu);
        // (squares per side over 0.1 m: 2 -> 50 mm, 40 -> 2.5 mm), impact points on a face,
        // a diagonal edge, a grid edge and a vertex (in units of the square side).
        for n in [2usize, 40] {
            let s = 0.1 / n as f64;
            for (what, fx, fy) in [("face", 0.3, 0.1), ("diagonal edge", 0.5, 0.5), ("grid edge", 0.0, 0.37), ("vertex", 0.0, 0.0)] {
                let plate = Shape::Mesh(Box::new(TriMesh::plate([-0.05, -0.05], [0.05, 0.05], 0.0, n, n)));
                let v = rebound(plate, fx * s, fy * s, theta, e, mu);
                assert!((v - reference).norm() < 0.005 * reference.norm(), "theta {theta}, {n}x{n}, {what}: {v:?} vs plane {reference:?}");
            }
        }
    }
}

/// A glass sphere (R = 1 cm) resting on, or rolling across, wall `shape` (rigid, z = 0)
/// under gravity; returns the simulation and the handle.
fn glass_on(shape: Shape, v: [f64; 3], e: f64) -> (dem_core::Simulation, dem_geometry::WallsHandle) {
    let (m, r) = (GLASS, 0.01);
    let weight = m.sphere_mass(r) * G;
    let delta = equilibrium_overlap(weight, r, e_rigid(&m));
    let b = SceneBuilder::new()
        .material(&m)
        .material(&Q235)
        .interaction(m.name, Q235.name, e, 0.5, 0.0)
        .interaction(m.name, m.name, e, 0.5, 0.0)
        .gravity([0.0, 0.0, -G])
        .dt(2e-6)
        .sphere(m.name, r, [-0.04, -0.03, r - delta], v);
    let (mut sim, h) = wall_sim(b, vec![Wall::new("w", shape, "q235").rigid()]);
    // Rolling without slip: w = (z x v) / R.
    sim.set_angular_velocity(0, Vec3::z().cross(&dem_core::math::vec3(v)) / r).unwrap();
    (sim, h)
}

#[test]
fn static_rest_on_a_triangulated_plate() {
    // HM-7 (reference 7.9): glass R = 0.01 on a rigid plane, E* = 5.0e10: delta_eq = 6.678382e-8 m.
    for shape in [
        Shape::Plane { point: Vec3::zeros(), normal: Vec3::z(), size: 0.1 },
        Shape::Mesh(Box::new(TriMesh::plate([-0.06, -0.06], [0.06, 0.06], 0.0, 24, 24))),
    ] {
        let (mut b, _) = glass_on(shape, [0.0; 3], 0.3);
        let p0 = state_of(&b, 0).0;
        b.set_position(0, p0 + Vec3::new(0.0, 0.0, 5e-8)).unwrap();
        b.run_steps(20_000).unwrap();
        let delta = 0.01 - state_of(&b, 0).0.z;
        assert!(rel_err(delta, 6.678382e-8) < 1e-3, "delta_eq = {delta:e}");
    }
}

#[test]
fn rolling_across_a_triangulated_plate_keeps_the_normal_force() {
    let weight = GLASS.sphere_mass(0.01) * G;
    let plate = Shape::Mesh(Box::new(TriMesh::plate([-0.06, -0.06], [0.06, 0.06], 0.0, 24, 24))); // 5 mm squares
    let (mut sim, h) = glass_on(plate, [0.4, 0.3, 0.0], 0.5);
    let mut worst: f64 = 0.0;
    // 0.16 s at 0.5 m/s: 8 cm, across ~16 squares diagonally (faces, edges, vertices).
    for _ in 0..80_000 {
        sim.step().unwrap();
        let l = h.load("w").unwrap();
        assert_eq!(l.contacts, 1, "one contact at every step, at t = {}", sim.time());
        worst = worst.max(((-l.force.z) - weight).abs() / weight);
    }
    assert!(worst < 0.01, "normal force deviates from m g by {:.3} %", worst * 100.0);
    let x = state_of(&sim, 0).0;
    assert!(x.x > 0.02, "the sphere rolled across the plate (x = {})", x.x);
}

fn drum(n: u32, steps: u64, length: f64) {
    let soft = Mat { name: "bead", youngs: 1.0e7, poisson: 0.3, density: 1000.0 };
    let (radius, r) = (0.05, 0.002);
    let mut b = SceneBuilder::new()
        .material(&soft)
        .material(&Q235)
        .interaction(soft.name, Q235.name, 0.5, 0.5, 0.0)
        .interaction(soft.name, soft.name, 0.5, 0.5, 0.0)
        .gravity([0.0, 0.0, -G])
        .domain([-0.07, -0.01, -0.07], [0.07, length + 0.01, 0.07], [false; 3])
        .dt(2e-5);
    b.scene.particles.push(dem_core::scene::ParticleSource::Random {
        kind: "bead".into(),
        count: n,
        radius: dem_core::scene::RadiusSpec::Fixed(r),
        lo: [-0.033, 0.0025, -0.033],
        hi: [0.033, length - 0.0025, 0.033],
        seed: Some(7),
        velocity: [0.0; 3],
    });
    let tube = TriMesh::tube(Vec3::zeros(), Vec3::y(), radius, length, 64, 10);
    let spin = Motion::Rotation { origin: [0.0; 3], axis: [0.0, 1.0, 0.0], rate: 3.0 };
    let walls = vec![
        Wall::new("drum", Shape::Mesh(Box::new(tube)), "q235").with_motion(spin),
        Wall::plane("front", "q235", [0.0; 3], [0.0, 1.0, 0.0]),
        Wall::plane("back", "q235", [0.0, length, 0.0], [0.0, -1.0, 0.0]),
    ];
    let (mut sim, h) = wall_sim(b, walls);
    let chunk = 1000.min(steps);
    let mut done = 0;
    while done < steps {
        sim.run_steps(chunk).unwrap();
        done += chunk;
        let p = sim.particles();
        for i in 0..p.len() {
            let x = p.pos[i];
            let rho = (x.x * x.x + x.z * x.z).sqrt();
            // The centre of a particle never gets closer than half a radius to the mesh
            // from inside, and never crosses it.
            assert!(rho < radius - 0.5 * r, "particle {} leaked: rho = {rho} at step {done}", p.id[i]);
            assert!(x.y > 0.5 * r && x.y < length - 0.5 * r, "particle {} left through an end: y = {}", p.id[i], x.y);
        }
    }
    assert!(h.load("drum").unwrap().contacts > 0, "the bed rests on the drum");
    let angle = h.pose("drum").unwrap().angle;
    assert!((angle - 3.0 * sim.time()).abs() < 1e-9, "the drum turned at 3 rad/s: {angle}");
}

#[test]
fn rotating_drum_holds_its_particles() {
    drum(300, 8_000, 0.03);
}

#[test]
#[ignore = "long: 2,000 particles for 100,000 steps"]
fn rotating_drum_2000_particles_100k_steps() {
    drum(2000, 100_000, 0.06);
}

proptest::proptest! {
    /// Anywhere over a flat plate (away from its rim), a sphere gets exactly one contact,
    /// with the plane's normal and distance: the mesh behaves like the plane it approximates.
    #[test]
    fn any_point_over_a_flat_plate_gives_the_plane_contact(x in -0.015f64..0.015, y in -0.015f64..0.015, h in 0.0005f64..0.0049, n in 1usize..8) {
        let mut plate = TriMesh::plate([-0.02, -0.02], [0.02, 0.02], 0.0, n, n);
        plate.build_grid(0.005);
        let t = count(&plate, Vec3::new(x, y, h), 0.005);
        proptest::prop_assert_eq!(t.len(), 1);
        proptest::prop_assert!((t[0].normal - Vec3::z()).norm() < 1e-9);
        proptest::prop_assert!((t[0].distance - h).abs() < 1e-12);
    }
}

#[test]
fn analytic_cylinder_contacts_inside_and_outside() {
    // Spheres (r = 2 mm) at 9.5 mm and 8.5 mm from the axis, inside a tube of radius 10 mm:
    // contacts at 0.5 mm and 1.5 mm, normals towards the axis. Around a tube of radius 7 mm
    // (contact outside): the 8.5 mm sphere touches at 1.5 mm with the normal away from the
    // axis; the 9.5 mm one is 2.5 mm away and does not touch.
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.5, 0.0)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.0)
        .dt(1e-7)
        .list("glass", 0.002, vec![[0.0095, 0.0, 0.01], [0.0, 0.0085, 0.01]], Vec::new(), false);
    let sim = simulation(&b.build());
    let tube = |radius: f64, inside: bool| Shape::Cylinder { point: Vec3::zeros(), axis: Vec3::z(), radius, length: Some(0.02), inside };
    let walls = dem_geometry::Walls::new(
        vec![Wall::new("in", tube(0.010, true), "q235"), Wall::new("out", tube(0.007, false), "q235")],
        &sim,
        &dem_core::EffectRegistry::with_core(),
    )
    .unwrap();
    let a = walls.touches_of(sim.particles(), sim.index_of(0).unwrap());
    assert_eq!(a.len(), 1, "{a:?}");
    assert_eq!(a[0].0, 0);
    assert!((a[0].1.distance - 0.0005).abs() < 1e-12 && (a[0].1.normal + Vec3::x()).norm() < 1e-12);
    let b = walls.touches_of(sim.particles(), sim.index_of(1).unwrap());
    assert_eq!(b.len(), 2, "{b:?}");
    let inn = b.iter().find(|t| t.0 == 0).unwrap();
    assert!((inn.1.distance - 0.0015).abs() < 1e-12 && (inn.1.normal + Vec3::y()).norm() < 1e-12);
    let out = b.iter().find(|t| t.0 == 1).unwrap();
    assert!((out.1.distance - 0.0015).abs() < 1e-12 && (out.1.normal - Vec3::y()).norm() < 1e-12);
}
