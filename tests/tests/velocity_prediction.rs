//! `[run] predict_velocities = false`: dashpots (and the friction and rolling work) at
//! the half-step velocities, as LIGGGHTS takes them, instead of velocities predicted
//! for the force time. The trajectory is the same to the bit on one thread and two,
//! booked or not (the pair kernel's form without the prediction against its form that
//! reads the half-step velocities copied into the predicted lanes), with JKR cohesion
//! and EPSD2 rolling; it is another trajectory than the predicted one; and the setting
//! is part of the scene only when off. The accuracy each choice gives is HM-4's, in
//! `normal_impact.rs`.

use dem_core::contact::EffectSpec;
use dem_core::{EffectRegistry, Simulation};
use tests::geometry::*;
use tests::*;

/// The settled-bed scene (8 x 8 x 6 spheres settling onto a frozen floor, periodic
/// sides) with JKR cohesion at `gamma` J/m^2 and EPSD2 rolling.
fn cohesive_bed(gamma: f64, threads: usize, tracked: bool, predicted: bool) -> Simulation {
    let mut scene = dem_core::bench_scenes::settled_bed(8, 6, 1e-5);
    scene.contact.default.cohesion = Some(EffectSpec::new("jkr").with("surface_energy", gamma));
    scene.run.threads = threads;
    scene.run.track_dissipation = tracked;
    scene.run.predict_velocities = predicted;
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    Simulation::from_scene(&scene, &registry).unwrap()
}

#[test]
fn half_step_dashpots_give_one_trajectory_booked_or_not_on_any_thread_count() {
    for gamma in [0.0, 0.3] {
        let mut booked = cohesive_bed(gamma, 1, true, false);
        booked.run_steps(2500).unwrap();
        assert!(booked.contact_count() > 200, "the bed is in contact ({} contacts)", booked.contact_count());
        let e = booked.energy();
        assert!(e.dissipated_damping > 0.0 && e.dissipated_friction != 0.0, "booked at the half step: {e}");
        for (threads, tracked) in [(2, true), (1, false), (2, false)] {
            let mut other = cohesive_bed(gamma, threads, tracked, false);
            other.run_steps(2500).unwrap();
            assert_eq!(
                state_hash(&other),
                state_hash(&booked),
                "gamma {gamma}, {threads} thread(s), booked {tracked}: the same trajectory"
            );
            if tracked {
                let o = other.energy();
                assert_eq!(o.dissipated_damping.to_bits(), e.dissipated_damping.to_bits(), "the same damping loss on {threads} threads");
            }
        }
        let mut predicted = cohesive_bed(gamma, 1, true, true);
        predicted.run_steps(2500).unwrap();
        assert_ne!(state_hash(&predicted), state_hash(&booked), "gamma {gamma}: the prediction changes the dashpots");
    }
}

#[test]
fn walls_take_the_half_step_velocities_too() {
    // A glass bead hitting a rigid Q235 plane at 0.5 m/s, 45 degrees off the normal and
    // spinning (e = 0.5, mu = 0.5, mu_r = 0.05, EPSD2): the wall's dashpot changes with
    // the setting, and both runs dissipate.
    let run = |predicted: bool| {
        let (mut sim, _) = oblique_wall_impact(1e-7);
        sim.set_velocity_prediction(predicted);
        sim.run_steps(200).unwrap();
        (state_hash(&sim), sim.energy())
    };
    let ((a, ea), (b, eb)) = (run(true), run(false));
    assert_ne!(a, b, "the wall's dashpot reads the velocities the setting names");
    assert!(ea.provider_dissipated > 0.0 && eb.provider_dissipated > 0.0, "the bead hit the floor both times");
    let rel = (ea.provider_dissipated - eb.provider_dissipated).abs() / ea.provider_dissipated;
    assert!(rel < 0.05, "the same impact to first order in dt: dissipated {} and {}", ea.provider_dissipated, eb.provider_dissipated);
}

#[test]
fn the_setting_is_in_the_scene_only_when_off() {
    check_run_switch("predict_velocities", |s| s.run.predict_velocities, |s, on| s.run.predict_velocities = on);
}
