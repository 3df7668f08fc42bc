//! One bond in tension and compression (force = S_n A extension), the axial pair
//! vibration and the static axial chain of physics reference 4.4 (BPM-1).

use dem_core::Vec3;
use tests::bonds::*;

/// Frozen sphere at the origin, heavy sphere at L moving along x at `v`: the bond
/// force is S_n A times the extension read from the positions, to round-off.
fn axial(v: f64) {
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { vel: [v, 0.0, 0.0], heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (mut sim, bonds) = bonded(&bodies, 1e-8, 1, strong_params(), 0.0);
    assert_eq!(bonds.lock().len(), 1);
    let k_ax = worked_params().k_axial();
    assert!((k_ax - 1.57080e8).abs() < 1e3, "k_ax = {k_ax}");
    for _ in 0..10 {
        sim.run_steps(50).unwrap();
        let ext = pos(&sim, 1).x - pos(&sim, 0).x - L;
        let load = bonds.lock().load(0, sim.particles());
        // F_n positive in compression: F_n = -S_n A extension.
        let expected = -k_ax * ext;
        assert!((load.normal_force - expected).abs() <= 1e-6 * expected.abs(), "F_n = {} vs {expected}", load.normal_force);
        assert!(load.shear_force.norm() < 1e-12 && load.bending_moment.norm() < 1e-15);
        // The force on the moving sphere is -F_n along -n = +x in compression, plus the
        // (Hertz + damping) contact while the spheres overlap: bond plus contact.
        let i1 = sim.index_of(1).unwrap();
        let mut contact = Vec3::zeros();
        for c in sim.contacts() {
            let fc = c.normal_force + c.tangential_force;
            if c.index_i == i1 {
                contact += fc;
            } else if c.index_j == i1 {
                contact -= fc;
            }
        }
        assert_eq!(contact == Vec3::zeros(), v > 0.0, "contact acts only in compression");
        let f = sim.particles().force[i1] - contact;
        assert!((f.x - expected).abs() <= 1e-6 * expected.abs(), "force {f:?} vs {expected}");
    }
}

#[test]
fn bond_force_in_tension_is_sn_a_extension() {
    axial(1e-3);
}

#[test]
fn bond_force_in_compression_is_sn_a_extension() {
    axial(-1e-3);
}

#[test]
fn bonded_pair_oscillates_at_analytic_frequency() {
    // Reference: omega = sqrt(S_n A / m*) = 3.100868e6 rad/s, period 2.026266e-6 s.
    assert!((MASS - 3.267256e-5).abs() < 1e-10);
    let v = 1e-3;
    let bodies =
        [Body { vel: [-v, 0.0, 0.0], ..Body::at([-0.5 * L, 0.0, 0.0]) }, Body { vel: [v, 0.0, 0.0], ..Body::at([0.5 * L, 0.0, 0.0]) }];
    let dt = 1e-9;
    let (mut sim, _bonds) = bonded(&bodies, dt, 1, strong_params(), 0.0);
    let mut last = 0.0;
    let mut crossings = Vec::new();
    for s in 1..=8000 {
        sim.step().unwrap();
        let e = pos(&sim, 1).x - pos(&sim, 0).x - L;
        if s > 1 && (last > 0.0) != (e > 0.0) {
            // Linear interpolation of the zero crossing.
            crossings.push((s as f64 - 1.0 + last / (last - e)) * dt);
        }
        last = e;
    }
    assert!(crossings.len() >= 6, "{} crossings", crossings.len());
    let half = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let omega = std::f64::consts::PI / half;
    let expected = 3.100868e6;
    eprintln!("pair vibration omega {omega:e} rad/s (expected {expected:e})");
    assert!((omega / expected - 1.0).abs() < 1e-4, "omega = {omega:e}, expected {expected:e}");
}

#[test]
fn axial_chain_static_elongation_bpm1() {
    // BPM-1: N = 10 bonds, end force 1 N: 10 / 1.5708e8 = 6.366198e-8 m.
    let n = 10;
    let (mut sim, _bonds) = bonded(&chain(n), 2e-8, 1, strong_params(), 0.0);
    let loads = Loads { items: vec![(n as u64, Vec3::new(1.0, 0.0, 0.0), Vec3::zeros())], ramp_time: 0.0, alpha: 6.5e5 };
    sim.add_provider(Box::new(loads)).unwrap();
    sim.run_steps(15_000).unwrap();
    let elong = pos(&sim, n as u64).x - n as f64 * L;
    let expected = 6.366198e-8;
    eprintln!("BPM-1 elongation {elong:e} m (expected {expected:e})");
    assert!((elong / expected - 1.0).abs() < 1e-6, "elongation {elong:e} vs {expected:e}");
}

#[test]
fn set_up_leaves_the_bond_unloaded() {
    // Frozen sphere at the origin, heavy sphere just touching at L and moving apart at
    // 1 mm/s: a bond is stress-free at creation (physics reference 7, item 12), and
    // computing the first forces must not advance it either (no increment at a fixed
    // state, as for contacts), so the moving sphere feels nothing. One step's increment
    // would be S_n A v dt = 1.57e8 x 1e-3 x 1e-8 = 1.6e-3 N.
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { vel: [1e-3, 0.0, 0.0], heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (sim, bonds) = bonded(&bodies, 1e-8, 1, strong_params(), 0.0);
    assert_eq!(bonds.lock().len(), 1);
    let f = sim.particles().force[sim.index_of(1).unwrap()];
    assert_eq!(f, Vec3::zeros(), "no force on the moving sphere after set-up, got {f:?}");
}
