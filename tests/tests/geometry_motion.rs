//! Moving walls and load cells.
//!
//! * A tube lifted by the schedule "rise at 20 mm/s from t = 0.2 s" is at exactly
//!   0.02 (t - 0.2) m, and its drawn surface moves with it.
//! * A Q235 steel platen pressing a steel ball on a rigid floor: the platen's load cell
//!   equals Hertz theory F = (4/3) E* sqrt(R) delta^(3/2) (reference 1.2) for the measured
//!   platen overlap within 1 %, with E* of the ball against Q235 (finite wall modulus,
//!   reference 1.1); the recorded load-displacement curve goes to CSV; the work the platen
//!   did (work_in) equals the integral of F dd within 2 %.
//! * A servo platen reaches its target load within 1 %.
//! * A constant-velocity wall moves at that velocity; a rotating wall turns at its rate.

use dem_core::{LawSpec, Vec3};
use dem_geometry::{Motion, Shape, TriMesh, Wall, Walls};
use tests::geometry::*;
use tests::*;

const STEEL_BALL: Mat = Mat { name: "ball", youngs: 2.1e11, poisson: 0.3, density: 7800.0 };

#[test]
fn tube_lifted_on_schedule() {
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.5, 0.0)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.0)
        .dt(1e-4);
    let mut b = b.sphere("glass", 0.001, [0.09, 0.09, 0.09], [0.0; 3]);
    b.scene.run.allow_large_time_step = true; // a lone particle far from every wall
    let rise =
        Motion::Schedule { times: vec![0.0, 0.2, 1.2], velocities: None, displacements: Some(vec![[0.0; 3], [0.0; 3], [0.0, 0.0, 0.02]]) };
    let tube = Wall::new(
        "tube",
        Shape::Cylinder { point: Vec3::zeros(), axis: Vec3::z(), radius: 0.02, length: Some(0.05), inside: true },
        "q235",
    )
    .with_motion(rise);
    let mut sim = simulation(&b.build());
    let walls = Walls::new(vec![tube], &sim, &dem_core::EffectRegistry::with_core()).unwrap();
    let h = walls.handle();
    sim.add_provider(Box::new(walls)).unwrap();
    let z0 = frame_z(&sim);
    for _ in 0..10 {
        sim.run_steps(500).unwrap();
        let t = sim.time();
        let expected = if t <= 0.2 { 0.0 } else { 0.02 * (t - 0.2) };
        let p = h.pose("tube").unwrap();
        assert!((p.displacement.z - expected).abs() < 1e-12, "t = {t}: {} vs {expected}", p.displacement.z);
        assert!(p.displacement.x == 0.0 && p.displacement.y == 0.0);
        let v = if t < 0.2 { 0.0 } else { 0.02 };
        assert!((p.velocity.z - v).abs() < 1e-12);
        assert!((frame_z(&sim) - z0 - expected).abs() < 1e-12, "the drawn tube moves with the wall");
    }
}

fn frame_z(sim: &dem_core::Simulation) -> f64 {
    let f = sim.providers()[0].frames(sim.particles());
    let pts = &f[0].1.points;
    pts.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min)
}

/// A steel ball (R = 5 mm) on a rigid floor, under a Q235 platen (finite modulus) that
/// moves with `motion` from 1 um above the ball.
fn press(motion: Motion, steps: u64) -> (dem_core::Simulation, dem_geometry::WallsHandle, Vec<(f64, f64, f64)>) {
    let r = 0.005;
    let b = SceneBuilder::new()
        .material(&STEEL_BALL)
        .material(&Q235)
        .interaction(STEEL_BALL.name, Q235.name, 0.3, 0.3, 0.0)
        .interaction(STEEL_BALL.name, STEEL_BALL.name, 0.3, 0.3, 0.0)
        .law(LawSpec::default())
        .dt(5e-7)
        .sphere("ball", r, [0.0, 0.0, r], [0.0; 3]);
    let platen = Wall::plane("platen", "q235", [0.0, 0.0, 2.0 * r + 1e-6], [0.0, 0.0, -1.0]).with_motion(motion);
    let floor = Wall::plane("floor", "q235", [0.0; 3], [0.0, 0.0, 1.0]);
    let mut sim = simulation(&b.build());
    let walls = Walls::new(vec![platen, floor], &sim, &dem_core::EffectRegistry::with_core()).unwrap().record_every(100);
    let h = walls.handle();
    sim.add_provider(Box::new(walls)).unwrap();
    let mut curve = Vec::new();
    for _ in 0..steps / 100 {
        sim.run_steps(100).unwrap();
        let p = h.pose("platen").unwrap();
        let top = state_of(&sim, 0).0.z + r;
        let overlap = top - (2.0 * r + 1e-6 + p.displacement.z);
        curve.push((-p.displacement.z, overlap, h.load("platen").unwrap().force.z));
    }
    (sim, h, curve)
}

#[test]
fn platen_load_cell_matches_hertz() {
    let r = 0.005;
    // Quasi-static: 1 mm/s (the ball rings with a period of ~70 us, damped by e = 0.3);
    // compared beyond 1 um of overlap, where the dashpot force is below 0.6 % of Hertz.
    let (sim, h, curve) = press(Motion::Linear { velocity: [0.0, 0.0, -0.001] }, 40_000);
    let e_star = e_eff(&STEEL_BALL, &Q235);
    let mut checked = 0;
    for &(_, overlap, fz) in &curve {
        if overlap > 1e-6 {
            let hertz = hertz_force(r, e_star, overlap);
            assert!(rel_err(fz, hertz) < 0.01, "platen load {fz} N, Hertz {hertz} N at overlap {overlap:e}");
            checked += 1;
        }
    }
    assert!(checked > 50, "the platen pressed the ball ({checked} samples)");
    // Both contacts carry the same load: the ball sits between equal springs.
    let (fp, ff) = (h.load("platen").unwrap().force.z, h.load("floor").unwrap().force.z);
    assert!(rel_err(-ff, fp) < 0.01, "floor {ff} N and platen {fp} N balance");
    // Work done by the platen = integral F dd over the recorded samples (trapezoid).
    let s: Vec<_> = h.samples().into_iter().filter(|s| s.wall == 0).collect();
    let mut w = 0.0;
    for k in 1..s.len() {
        w += 0.5 * (s[k].load.force.z + s[k - 1].load.force.z) * -(s[k].displacement.z - s[k - 1].displacement.z);
    }
    let work_in = sim.energy().work_in;
    assert!(rel_err(work_in, w) < 0.02, "work_in {work_in} J vs integral F dd {w} J");
    // Energy budget (reference 7.5): kinetic + elastic + dissipated - work_in stays at its
    // initial value 0 within 2 % of the work put in.
    let e = sim.energy();
    assert!(e.total().abs() < 0.02 * work_in, "energy budget off by {} J of {work_in} J ({e:?})", e.total());
    // CSV of the load-displacement curve.
    let dir = std::env::temp_dir().join(format!("geometry_platen_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("load.csv");
    h.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("time,wall,dx,dy,dz,angle,fx,fy,fz,tx,ty,tz,contacts\n"));
    assert_eq!(text.lines().count(), 1 + 2 * 400, "one row per wall and sample");
    assert!(text.lines().nth(1).unwrap().contains(",platen,"));
}

#[test]
fn servo_platen_reaches_its_target_load() {
    let servo = Motion::Servo { direction: [0.0, 0.0, -1.0], target_force: 50.0, gain: 2e-4, max_speed: 0.01 };
    let (_, h, _) = press(servo, 60_000);
    let f = h.load("platen").unwrap().force.z;
    assert!(rel_err(f, 50.0) < 0.01, "servo load {f} N, target 50 N");
}

#[test]
fn linear_and_rotating_walls_move_as_told() {
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.5, 0.0)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.0)
        .dt(1e-4);
    let mut b = b.sphere("glass", 0.001, [0.09, 0.09, 0.09], [0.0; 3]);
    b.scene.run.allow_large_time_step = true; // a lone particle far from every wall
    let mut sim = simulation(&b.build());
    let walls = vec![
        Wall::plane("slide", "q235", [0.0; 3], [0.0, 0.0, 1.0]).with_motion(Motion::Linear { velocity: [0.01, 0.0, 0.0] }),
        Wall::new("spin", Shape::Mesh(Box::new(TriMesh::cuboid(Vec3::repeat(-0.01), Vec3::repeat(0.01)))), "q235")
            .with_motion(Motion::Rotation { origin: [0.0; 3], axis: [0.0, 0.0, 1.0], rate: 2.0 }),
    ];
    let walls = Walls::new(walls, &sim, &dem_core::EffectRegistry::with_core()).unwrap();
    let h = walls.handle();
    sim.add_provider(Box::new(walls)).unwrap();
    sim.run_steps(1000).unwrap();
    let t = sim.time();
    assert!((h.pose("slide").unwrap().displacement.x - 0.01 * t).abs() < 1e-12);
    assert!((h.pose("spin").unwrap().angle - 2.0 * t).abs() < 1e-12);
    // The box's corner (0.01, 0.01, 0.01) has turned by 2 t about z.
    let f = sim.providers()[0].frames(sim.particles());
    let a = 2.0 * t + std::f64::consts::FRAC_PI_4;
    let want = [0.01 * 2f64.sqrt() * a.cos(), 0.01 * 2f64.sqrt() * a.sin(), 0.01];
    assert!(f[0].1.points.iter().any(|p| (0..3).all(|k| (p[k] - want[k]).abs() < 1e-12)), "rotated corner {want:?}");
}

#[test]
fn velocity_schedule_integrates_exactly() {
    // Velocity 0 until 0.2 s, ramping to 20 mm/s at 0.3 s, then constant: the displacement is
    // the integral, 0.5 x 0.02 x 0.1 = 1 mm at 0.3 s and 1 mm + 0.02 (t - 0.3) after.
    let m =
        Motion::Schedule { times: vec![0.0, 0.2, 0.3], velocities: Some(vec![[0.0; 3], [0.0; 3], [0.0, 0.0, 0.02]]), displacements: None };
    m.validate("motion").unwrap();
    let mut p = dem_geometry::Pose::default();
    for (t, d, v) in [(0.1, 0.0, 0.0), (0.25, 0.5 * 0.01 * 0.05, 0.01), (0.3, 0.001, 0.02), (0.5, 0.005, 0.02)] {
        m.advance(&mut p, t);
        assert!((p.displacement.z - d).abs() < 1e-15 && (p.velocity.z - v).abs() < 1e-15, "t = {t}: {p:?}");
    }
    let bad = Motion::Schedule { times: vec![0.0, 0.0], velocities: Some(vec![[0.0; 3]; 2]), displacements: None };
    assert!(bad.validate("wall[0].motion").unwrap_err().to_string().contains("wall[0].motion.schedule.times"));
}

#[test]
fn energy_budget_balances_for_a_bouncing_ball() {
    // A glass ball (R = 5 mm) dropped from 2 cm on a rigid Q235 floor (e = 0.5, mu = 0.3),
    // thrown sideways with spin: the budget total (reference 7.5) stays constant within
    // 1 % of the energy dissipated.
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.3, 0.0)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.3, 0.0)
        .gravity([0.0, 0.0, -G])
        .dt(1e-6)
        .sphere("glass", 0.005, [0.0, 0.0, 0.025], [0.3, 0.0, 0.0]);
    let (mut sim, h) = wall_sim(b, vec![Wall::plane("floor", "q235", [0.0; 3], [0.0, 0.0, 1.0]).rigid()]);
    sim.set_angular_velocity(0, Vec3::new(0.0, 0.0, 50.0)).unwrap();
    let e0 = sim.energy().total();
    let mut touched = false;
    for _ in 0..200_000 {
        sim.step().unwrap();
        touched |= h.load("floor").unwrap().contacts > 0;
    }
    let e = sim.energy();
    assert!(touched && e.provider_dissipated > 0.0, "the ball bounced");
    assert!(
        (e.total() - e0).abs() < 0.01 * e.provider_dissipated,
        "budget drift {} J, dissipated {} J",
        e.total() - e0,
        e.provider_dissipated
    );
}
