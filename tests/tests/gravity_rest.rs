//! Gravity: free fall (exact for velocity Verlet), a sphere settling on a frozen sphere
//! at the Hertz equilibrium overlap, and the constant-torque rolling resistance
//! stopping a spin on a frozen support without ever reversing it.
//!
//! The sphere-on-rigid-wall versions (HM-7: delta_eq = 6.678382e-8 m, RR-1) need walls
//! (dem-geometry) and will be tested there.

use dem_core::{LawSpec, Vec3};
use tests::*;

#[test]
fn free_fall_is_exact_for_velocity_verlet() {
    // Constant acceleration is integrated exactly by velocity Verlet: after n steps,
    // v = v0 + g t and x = x0 + v0 t + g t^2 / 2 with t = n dt; asserted within 1e-12
    // relative (issue; only round-off remains).
    let (x0, v0) = (Vec3::new(-0.05, 0.01, 0.08), Vec3::new(0.3, -0.1, 0.2));
    let mut sim = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.3, 0.0)
        .gravity([0.0, 0.0, -G])
        .sphere("glass", 0.01, [x0.x, x0.y, x0.z], [v0.x, v0.y, v0.z])
        .simulation();
    let g = Vec3::new(0.0, 0.0, -G);
    let dt = sim.dt();
    for chunk in 1..=10u64 {
        sim.run_steps(1000).unwrap();
        let t = (chunk * 1000) as f64 * dt;
        let (x, v, w) = state_of(&sim, 0);
        let (xe, ve) = (x0 + v0 * t + g * (0.5 * t * t), v0 + g * t);
        for a in 0..3 {
            assert!((v[a] - ve[a]).abs() <= 1e-12 * ve.norm(), "t = {t:e}: v = v0 + g t = {ve:?}, got {v:?}");
            assert!((x[a] - xe[a]).abs() <= 1e-12 * xe.norm(), "t = {t:e}: x = x0 + v0 t + g t^2/2 = {xe:?}, got {x:?}");
        }
        assert_eq!(w, Vec3::zeros(), "no torque in free fall");
    }
    assert!(sim.time() > 0.02, "a long enough fall ({} s)", sim.time());
}

/// A glass sphere R = 0.01 resting on a frozen glass sphere R = 0.01 directly below it,
/// under gravity, starting at the given overlap at rest.
fn resting_on_frozen_sphere(law: LawSpec, restitution: f64, static_friction: f64, rolling: f64, overlap: f64) -> dem_core::Simulation {
    let r = 0.01;
    SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, restitution, static_friction, rolling)
        .law(law)
        .gravity([0.0, 0.0, -G])
        .frozen_sphere("glass", r, [0.0, 0.0, 0.0])
        .sphere("glass", r, [0.0, 0.0, 2.0 * r - overlap], [0.0; 3])
        .simulation()
}

fn overlap(sim: &dem_core::Simulation) -> f64 {
    let (x0, _, _) = state_of(sim, 0);
    let (x1, _, _) = state_of(sim, 1);
    0.02 - (x1 - x0).norm()
}

#[test]
fn sphere_settles_on_frozen_sphere_at_hertz_equilibrium() {
    // Reference 7, item 9, for two spheres: delta_eq = (m g / ((4/3) E* sqrt(R*)))^(2/3)
    // with E* = E/(2(1-nu^2)) = 2.5e10 Pa, R* = R/2 = 0.005 m (the frozen sphere keeps its
    // radius; its mass is infinite so the load is m g), m = 1.172861e-2 kg:
    // delta_eq = 1.335676e-7 m, within 1e-3 relative (issue). Released touching at rest,
    // damped with e = 0.3.
    let m = GLASS.sphere_mass(0.01);
    let d_eq = equilibrium_overlap(m * G, 0.005, 2.5e10);
    assert!(rel_err(d_eq, 1.335676e-7) < 1e-6, "delta_eq = 1.335676e-7 m, got {d_eq:e}");
    let mut sim = resting_on_frozen_sphere(LawSpec::default(), 0.3, 0.5, 0.0, 0.0);
    let dt = sim.dt();
    let steps = (0.02 / dt) as u64;
    sim.run_steps(steps).unwrap();
    let d = overlap(&sim);
    let (_, v, _) = state_of(&sim, 1);
    eprintln!("after {steps} steps: overlap {d:.7e} (theory {d_eq:.7e}), v {v:?}");
    assert!(rel_err(d, d_eq) < 1e-3, "delta_eq = {d_eq:e} m within 1e-3 (reference 7.9), got {d:e}");
    assert!(v.norm() < 1e-6, "at rest, got {v:?}");
    let c = sim.contacts();
    assert_eq!(c.len(), 1);
    assert!(rel_err(c[0].normal_force.norm(), m * G) < 1e-3, "the contact carries m g = {} N, got {:?}", m * G, c[0].normal_force);
    let (x0, _, _) = state_of(&sim, 0);
    assert_eq!(x0, Vec3::zeros(), "the frozen sphere never moves");
}

#[test]
fn constant_torque_stops_a_spin_without_reversing_it() {
    // A glass sphere resting on a frozen glass sphere (static_friction = 0, so no
    // tangential force and the sphere stays on top), spun about x, with constant-torque
    // rolling resistance mu_r = 0.1 (reference 2.1, type A): the torque is
    // mu_r R* F_n,el = mu_r (R/2) m g, so dw/dt = -mu_r R* m g / I = -1.25 mu_r g / R =
    // -122.625 rad/s^2, and w0 = 1 rad/s stops at t_s = 8.1549e-3 s (within 1 %). w must
    // decrease monotonically and never change sign (the torque is limited to what stops
    // the spin within one step).
    let m = GLASS.sphere_mass(0.01);
    let d_eq = equilibrium_overlap(m * G, 0.005, 2.5e10);
    let mut sim = resting_on_frozen_sphere(LawSpec::with_rolling("constant_torque"), 0.5, 0.0, 0.1, d_eq);
    let w0 = 1.0;
    sim.set_angular_velocity(1, Vec3::new(w0, 0.0, 0.0)).unwrap();
    let dt = sim.dt();
    let decel = 1.25 * 0.1 * G / 0.01;
    let t_stop = w0 / decel;
    assert!(rel_err(t_stop, 8.1549e-3) < 1e-4);
    let mut prev = w0;
    let mut stopped_at = None;
    let steps = (2.0 * t_stop / dt) as u64;
    for k in 1..=steps {
        sim.step().unwrap();
        let (_, _, w) = state_of(&sim, 1);
        assert!(w.x >= 0.0, "step {k}: the spin never changes sign, got w = {w:?}");
        assert!(w.x <= prev, "step {k}: the spin decreases monotonically, {prev} -> {}", w.x);
        assert_eq!((w.y, w.z), (0.0, 0.0), "spin stays about x");
        let t = k as f64 * dt;
        if k % 500 == 0 && t < 0.9 * t_stop {
            let expected = w0 - decel * t;
            assert!(rel_err(w.x, expected) < 0.01, "t = {t:e}: w = w0 - 1.25 mu_r g t / R = {expected} within 1 %, got {}", w.x);
        }
        if w.x == 0.0 && stopped_at.is_none() {
            stopped_at = Some(t);
        }
        prev = w.x;
    }
    let t_s = stopped_at.expect("the spin stops exactly");
    eprintln!("stopped at {t_s:e} s (theory {t_stop:e})");
    assert!(rel_err(t_s, t_stop) < 0.01, "stop time = w0 R / (1.25 mu_r g) = {t_stop:e} s within 1 %, got {t_s:e}");
    let (x, _, _) = state_of(&sim, 1);
    assert!(x.x.abs() + x.y.abs() < 1e-12, "the sphere stays on top, got {x:?}");
}
