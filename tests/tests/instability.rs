//! Unstable runs stop with `RunError::Unstable` naming the step and the particle,
//! instead of carrying on with NaN.

use dem_core::{RunError, Simulation};
use tests::*;

/// A bystander (id 0) far from the action, and glass spheres 1 and 2 (R = 0.01) at
/// centre distance `distance` along x approaching each other at `speed` each.
fn pair(distance: f64, speed: f64, dt: Option<f64>) -> Simulation {
    let mut b = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.3, 0.0)
        .domain([-0.5; 3], [0.5; 3], [false; 3])
        .sphere("glass", 0.01, [0.0, 0.3, 0.0], [0.0; 3])
        .sphere("glass", 0.01, [-distance / 2.0, 0.0, 0.0], [speed, 0.0, 0.0])
        .sphere("glass", 0.01, [distance / 2.0, 0.0, 0.0], [-speed, 0.0, 0.0]);
    if let Some(dt) = dt {
        b = b.dt(dt);
        b.scene.run.allow_large_time_step = true;
    }
    b.simulation()
}

/// Steps until the run fails (at most `max` steps); every successful step must leave a
/// finite state. Returns the error and the step it happened at.
fn run_until_error(sim: &mut Simulation, max: u64) -> (RunError, u64) {
    for k in 1..=max {
        match sim.step() {
            Ok(()) => {
                let p = sim.particles();
                let finite = (0..p.len()).all(|i| {
                    p.pos[i].iter().chain(p.vel[i].iter()).chain(p.omega[i].iter()).chain(p.force[i].iter()).all(|x| x.is_finite())
                });
                assert!(finite, "step {k} succeeded with a non-finite state");
            }
            Err(e) => return (e, k),
        }
    }
    panic!("the run stayed stable for {max} steps");
}

fn check_unstable(e: &RunError, at: u64) {
    match e {
        RunError::Unstable { step, time, particle, what, cause } => {
            assert_eq!(*step, at, "the error names the step it happened at");
            assert!(*time > 0.0);
            assert!(*particle == 1 || *particle == 2, "the error names a colliding particle (1 or 2), not the bystander: {particle}");
            assert!(!what.is_empty() && !cause.is_empty());
            let msg = e.to_string();
            assert!(msg.contains(&format!("step {at}")) && msg.contains(&format!("particle id {particle}")), "message: {msg}");
            assert!(msg.contains("run.dt"), "the message says what to change: {msg}");
        }
        other => panic!("expected RunError::Unstable, got {other}"),
    }
}

#[test]
fn time_step_far_above_the_limit_stops_the_run() {
    // dt = 50 x the stable limit (0.2 T_R = 2.585680e-6 s, HM-2), allowed explicitly; the
    // spheres meet at 10 m/s, the first contact sample overlaps by ~0.9 mm, the Hertz force
    // (~1e5 N) throws them apart at ~1e3 m/s, more than a quarter radius per step: the run
    // stops at that step, naming it and one of the two spheres.
    let limit = 0.2 * rayleigh_time(&GLASS, 0.01);
    let dt = 50.0 * limit;
    let mut sim = pair(0.02 + 2.0 * 5.0 * dt * 2.3, 5.0, Some(dt));
    assert_eq!(sim.dt(), dt);
    let (e, at) = run_until_error(&mut sim, 100);
    eprintln!("{e}");
    assert!(at <= 5, "detected at the first contact steps, got step {at}");
    check_unstable(&e, at);
}

#[test]
fn nearly_coincident_spheres_stop_the_run() {
    // Centres 2 mm apart (overlap 1.8 R) with the default step: the first kick exceeds a
    // quarter radius per step.
    let mut sim = pair(0.002, 0.0, None);
    let (e, at) = run_until_error(&mut sim, 10);
    eprintln!("{e}");
    assert!(at <= 3, "detected immediately, at step {at}");
    check_unstable(&e, at);
}

#[test]
fn coincident_spheres_stop_the_run_instead_of_spreading_nan() {
    // Identical centres: the contact normal is 0/0. The run must stop with Unstable at
    // the first step, never return Ok with NaN in the state.
    let mut sim = pair(0.0, 0.0, None);
    let (e, at) = run_until_error(&mut sim, 10);
    eprintln!("{e}");
    assert_eq!(at, 1, "detected at the first step");
    check_unstable(&e, at);
}

#[test]
fn huge_initial_overlap_stops_the_run() {
    // An initial overlap of half a radius with the default step: the spheres are shot
    // apart at ~380 m/s each (stored energy 1.7 kJ), which the step still resolves, and
    // leave the closed domain after ~500 steps: the run stops there with Unstable.
    let mut sim = pair(0.015, 0.0, None);
    let (e, at) = run_until_error(&mut sim, 5000);
    eprintln!("{e}");
    check_unstable(&e, at);
}
