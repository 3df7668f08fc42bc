//! An elastic gas (restitution 1, no friction, no rolling, no gravity) in a periodic
//! box: the energy budget `total()` (kinetic + contact elastic + dissipated) is
//! conserved (reference 7, items 4 and 5).

use dem_core::Simulation;
use dem_core::rng::SplitMix64;
use tests::*;

/// 216 glass spheres of R = 1 mm on a jittered 6 x 6 x 6 lattice (spacing 4 mm, jitter
/// +-0.8 mm, so none overlap) in a periodic box of 24 mm (volume fraction 0.066), random
/// velocities uniform in [-2, 2] m/s per component; dt = 1e-7 s (about 60 steps per
/// contact at the typical relative speed of 3 m/s: t_c = 5.9e-6 s, reference 1.5).
fn elastic_gas(static_friction: f64) -> Simulation {
    let (r, spacing, n) = (1e-3, 4e-3, 6);
    let mut rng = SplitMix64::new(2024);
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for iz in 0..n {
        for iy in 0..n {
            for ix in 0..n {
                let p = [ix, iy, iz].map(|i| (i as f64 + 0.5) * spacing + rng.range(-0.8e-3, 0.8e-3));
                positions.push(p);
                velocities.push([0; 3].map(|_| rng.range(-2.0, 2.0)));
            }
        }
    }
    let l = spacing * n as f64;
    SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 1.0, static_friction, 0.0)
        .domain([0.0; 3], [l; 3], [true; 3])
        .dt(1e-7)
        .max_velocity(7.0)
        .list("glass", r, positions, velocities, false)
        .simulation()
}

/// Runs 10,000 steps, sampling the energy budget every 100 steps; returns the largest
/// relative deviations of `total()` and of kinetic + contact elastic from the start, and
/// the number of contacts seen.
fn run_gas(sim: &mut Simulation) -> (f64, f64, usize) {
    let e0 = sim.energy();
    assert_eq!(e0.contact_elastic, 0.0, "no overlaps at the start");
    let (mut dev_total, mut dev_mech, mut contacts) = (0.0f64, 0.0f64, 0);
    for _ in 0..100 {
        sim.run_steps(100).unwrap();
        let e = sim.energy();
        contacts += sim.contacts().len();
        dev_total = dev_total.max(rel_err(e.total(), e0.total()));
        dev_mech = dev_mech.max(rel_err(e.kinetic() + e.contact_elastic, e0.kinetic()));
    }
    let e = sim.energy();
    eprintln!("end: {e}\nmax deviation: total {dev_total:e}, kinetic + elastic {dev_mech:e}; contacts seen at samples {contacts}");
    (dev_total, dev_mech, contacts)
}

#[test]
fn elastic_gas_conserves_total_energy() {
    // Issue / reference 7.4-7.5: total energy (kinetic + contact elastic + dissipated, from
    // `energy().total()`) conserved within 1e-4 relative over 10,000 steps.
    let mut sim = elastic_gas(0.0);
    let (dev_total, dev_mech, contacts) = run_gas(&mut sim);
    assert!(contacts > 0, "the gas collides");
    assert!(dev_mech < 1e-4, "kinetic + contact elastic conserved within 1e-4, got {dev_mech:e}");
    assert!(dev_total < 1e-4, "energy().total() conserved within 1e-4 (reference 7.5), got {dev_total:e}");
    assert_eq!(sim.energy().dissipated_friction, 0.0, "no friction, no friction loss");
}

#[test]
fn elastic_gas_conserves_mechanical_energy() {
    // The same gas: the mechanical energy alone (kinetic + contact elastic, nothing
    // dissipated with e = 1 and mu = 0) conserved within 1e-4 relative over 10,000 steps
    // (issue tolerance), and no damping loss booked.
    let mut sim = elastic_gas(0.0);
    let builds0 = sim.neighbour_search().builds;
    let (_, dev_mech, contacts) = run_gas(&mut sim);
    assert!(contacts > 10, "the gas collides ({contacts} contacts at the samples)");
    assert!(sim.neighbour_search().builds > builds0 + 5, "particles crossed the periodic faces and the list was rebuilt");
    // The time breakdown counted every step, and the rebuilds under `neighbour`.
    let t = sim.timings();
    assert_eq!(t.steps, 10_000);
    assert!(t.pairs > 0.0 && t.neighbour > 0.0 && t.kick_drift > 0.0 && t.kick_check > 0.0, "{t}");
    assert!(t.total() >= t.pairs + t.neighbour);
    assert!(dev_mech < 1e-4, "kinetic + contact elastic conserved within 1e-4 (reference 7.4), got {dev_mech:e}");
    assert_eq!(sim.energy().dissipated_damping, 0.0, "e = 1: no damping loss");
}

#[test]
fn set_up_leaves_the_springs_unloaded() {
    // Two glass beads (R = 1 mm) created overlapping by 100 nm while sliding past each
    // other at 0.2 m/s, frictional: building the simulation computes the first forces,
    // but must not load the tangential spring, so the stored elastic energy is the
    // Hertz normal spring's alone, (8/15) E* sqrt(R*) delta^(5/2): the integral of the
    // Hertz force (4/3) E* sqrt(R*) delta^(3/2) (physics reference, sec. 1.2; Johnson
    // 1985, ch. 4). Elastic (e = 1), a spring loaded by one step (0.2 m/s x 1e-7 s =
    // 20 nm, below the Coulomb limit) would add 6.7 %. Damped (e = 0.5), the tangential
    // dashpot alone exceeds the Coulomb limit, so the first force slides; the budget
    // must still book the spring as stored (empty), not the capped force over the
    // stiffness (23 % more).
    let (r, delta) = (1e-3, 1e-7);
    for restitution in [1.0, 0.5] {
        let sim = SceneBuilder::new()
            .material(&GLASS)
            .interaction(GLASS.name, GLASS.name, restitution, 0.5, 0.0)
            .dt(1e-7)
            .list("glass", r, vec![[0.0; 3], [2.0 * r - delta, 0.0, 0.0]], vec![[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]], false)
            .simulation();
        let (e_star, r_star) = (e_eff(&GLASS, &GLASS), reduced(r, r));
        let expected = 8.0 / 15.0 * e_star * r_star.sqrt() * delta.powf(2.5);
        let stored = sim.energy().contact_elastic;
        assert!(rel_err(stored, expected) < 1e-6, "e = {restitution}: stored {stored:e} J, Hertz normal spring {expected:e} J");
    }
}
