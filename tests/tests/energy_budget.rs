//! The energy budget with dissipation (physics reference 7, item 5): kinetic + contact
//! elastic + dissipated stays at its initial value up to the time-integration error,
//! which velocity Verlet makes second order in dt. So halving dt must cut the error
//! about four times; a leak in the bookkeeping shows as an error that does not fall.
//!
//! Two leaks were found this way, both in the springs' books:
//! * a damped contact sliding on the Coulomb cap holds a finite spring energy down to
//!   zero overlap (the cap mu |F_n| follows the dashpot force, which scales as
//!   sqrt(S_n), so 1/2 |F_t|^2 / S_t tends to a constant), and the contact dropped it
//!   unbooked when it ended (pairs and walls);
//! * the EPSD2 rolling spring booked neither the energy its stiffness change moves nor
//!   what its explicit update gives away below the cap.
//!
//! With both, the impacts below were off by 2.5e-3 of their energy at every dt (2.48e-3,
//! 2.53e-3, 2.55e-3 for the pair; 2.5e-3 to 3.4e-3 for the wall); now 8.1e-5, 1.9e-5,
//! 4.6e-6 and 2.2e-4, 5.1e-5, 1.2e-5 at dt = 1e-7, 5e-8, 2.5e-8 s.

use dem_core::{LawSpec, Simulation, Vec3};
use dem_geometry::Wall;
use tests::geometry::*;
use tests::*;

/// Two glass beads (R = 1 mm), one at rest, the other hitting it at 0.5 m/s, 45 degrees
/// off centre, spinning at 300 rad/s about z (so the EPSD2 rolling spring loads too);
/// damped (e = 0.5) and frictional (mu = 0.5, mu_r = 0.05): the contact slides.
fn pair_impact(dt: f64, batched: bool) -> Simulation {
    let (r, v, a) = (1e-3, 0.5, 45f64.to_radians());
    let b = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.05)
        .law(LawSpec::with_rolling("epsd2"))
        .dt(dt)
        .max_velocity(2.0)
        .list("glass", r, vec![[0.0; 3], [2.0 * r + 1e-6, 0.0, 0.0]], vec![[v * a.cos(), v * a.sin(), 0.0], [0.0; 3]], false);
    let mut sim = if batched { b.simulation() } else { b.simulation().without_batching() };
    sim.set_angular_velocity(0, Vec3::new(0.0, 0.0, 300.0)).unwrap();
    sim
}

/// |total(end) - total(start)| / total(start) after `duration` seconds, with the number
/// of contacts left (0: the impact is over).
fn budget_error(sim: &mut Simulation, duration: f64) -> (f64, usize) {
    let e0 = sim.energy().total();
    sim.run_steps((duration / sim.dt()).round() as u64).unwrap();
    ((sim.energy().total() - e0).abs() / e0, sim.contact_count())
}

/// Asserts second-order convergence of `errors` (at dt, dt/2, dt/4 ...): each halving
/// cuts the error at least 3 times (4 in theory), and the finest is below `finest`.
fn assert_second_order(what: &str, errors: &[f64], finest: f64) {
    eprintln!("{what}: budget errors {errors:?}");
    for w in errors.windows(2) {
        assert!(w[1] * 3.0 < w[0], "{what}: halving dt must cut the budget error about 4 times, got {errors:?}");
    }
    let last = *errors.last().unwrap();
    assert!(last < finest, "{what}: budget error {last:e} at the finest dt (expected below {finest:e})");
}

#[test]
fn damped_sliding_pair_impact_balances_to_second_order() {
    for batched in [true, false] {
        let errors: Vec<f64> = [1e-7, 5e-8, 2.5e-8]
            .iter()
            .map(|&dt| {
                let mut sim = pair_impact(dt, batched);
                let (err, contacts) = budget_error(&mut sim, 2e-5);
                assert_eq!(contacts, 0, "the beads separated");
                err
            })
            .collect();
        assert_second_order(if batched { "pair impact, batched" } else { "pair impact, per pair" }, &errors, 2e-5);
    }
}

#[test]
fn damped_sliding_wall_impact_balances_to_second_order() {
    // The same glass bead hitting a rigid Q235 plane at 0.5 m/s, 45 degrees from the
    // normal, spinning at 300 rad/s about x (e = 0.5, mu = 0.5, mu_r = 0.05, EPSD2).
    let errors: Vec<f64> = [1e-7, 5e-8, 2.5e-8]
        .iter()
        .map(|&dt| {
            let (mut sim, h) = oblique_wall_impact(dt);
            let (err, _) = budget_error(&mut sim, 2e-5);
            assert_eq!(h.load("floor").unwrap().contacts, 0, "the bead left the floor");
            assert!(sim.energy().provider_dissipated > 0.0, "the bead hit the floor");
            err
        })
        .collect();
    assert_second_order("wall impact", &errors, 2e-5);
}

#[test]
fn set_up_leaves_wall_springs_unloaded() {
    // A glass bead (R = 1 mm) created 100 nm into a rigid Q235 plane while sliding along
    // it at 0.2 m/s, frictional (mu = 0.5): adding the walls computes the first forces
    // but must not load the tangential spring (no spring increment at a fixed state,
    // as for pairs), so the walls hold the Hertz normal spring's energy alone,
    // (8/15) E* sqrt(R) delta^(5/2) with E* = E / (1 - nu^2) of the bead (rigid wall,
    // physics reference 1.1 and 1.2; Johnson 1985, ch. 4). One step's spring
    // (0.2 m/s x 1e-7 s) would add 6.7 %.
    let (r, delta) = (1e-3, 1e-7);
    for restitution in [1.0, 0.5] {
        let b = SceneBuilder::new()
            .material(&GLASS)
            .material(&Q235)
            .interaction(GLASS.name, Q235.name, restitution, 0.5, 0.0)
            .interaction(GLASS.name, GLASS.name, restitution, 0.5, 0.0)
            .dt(1e-7)
            .sphere("glass", r, [0.0, 0.0, r - delta], [0.2, 0.0, 0.0]);
        let (sim, _) = wall_sim(b, vec![Wall::plane("floor", "q235", [0.0; 3], [0.0, 0.0, 1.0]).rigid()]);
        let expected = 8.0 / 15.0 * e_rigid(&GLASS) * r.sqrt() * delta.powf(2.5);
        let stored = sim.energy().provider_stored;
        assert!(rel_err(stored, expected) < 1e-6, "e = {restitution}: walls hold {stored:e} J, Hertz normal spring {expected:e} J");
    }
}
