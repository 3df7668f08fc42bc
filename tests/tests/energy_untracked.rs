//! `[run] track_dissipation = false`: a run that does not book what its particle
//! contacts dissipate follows the same trajectory to the bit as one that does (the
//! kernel skips only what feeds the losses), on one thread and two, with JKR cohesion
//! and EPSD2 rolling; its budget says the dissipation is untracked, walls still book
//! theirs, and the setting is part of the scene (its hash, its TOML) only when off.

use dem_core::contact::EffectSpec;
use dem_core::{EffectRegistry, Simulation};
use tests::geometry::*;
use tests::*;

/// The settled-bed scene (8 x 8 x 6 spheres settling onto a frozen floor, periodic
/// sides) with JKR cohesion at `gamma` J/m^2 and EPSD2 rolling, on `threads` threads.
fn cohesive_bed(gamma: f64, threads: usize, tracked: bool) -> Simulation {
    let mut scene = dem_core::bench_scenes::settled_bed(8, 6, 1e-5);
    scene.contact.default.cohesion = Some(EffectSpec::new("jkr").with("surface_energy", gamma));
    scene.run.threads = threads;
    scene.run.track_dissipation = tracked;
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    Simulation::from_scene(&scene, &registry).unwrap()
}

#[test]
fn an_untracked_bed_follows_the_tracked_trajectory_bit_for_bit() {
    for gamma in [0.0, 0.3] {
        let mut tracked = cohesive_bed(gamma, 1, true);
        tracked.run_steps(2500).unwrap();
        assert!(tracked.contact_count() > 200, "the bed is in contact ({} contacts)", tracked.contact_count());
        let booked = tracked.energy();
        assert!(!booked.dissipation_untracked);
        assert!(booked.dissipated_damping > 0.0 && booked.dissipated_friction != 0.0, "the tracked run books: {booked}");
        for threads in [1, 2] {
            let mut free = cohesive_bed(gamma, threads, false);
            free.run_steps(2500).unwrap();
            assert_eq!(state_hash(&free), state_hash(&tracked), "gamma {gamma}, {threads} thread(s): the same trajectory untracked");
            let e = free.energy();
            assert!(e.dissipation_untracked, "the budget says so");
            assert_eq!((e.dissipated_damping, e.dissipated_friction), (0.0, 0.0), "nothing booked untracked");
            assert_eq!(e.kinetic().to_bits(), booked.kinetic().to_bits(), "the same kinetic energy");
            assert_eq!(e.contact_elastic.to_bits(), booked.contact_elastic.to_bits(), "the same stored energy");
            assert!(e.to_string().contains("not tracked"), "the budget prints that it is untracked:\n{e}");
        }
    }
}

#[test]
fn walls_book_their_losses_in_an_untracked_run() {
    // A glass bead hitting a rigid Q235 plane at 0.5 m/s, 45 degrees off the normal and
    // spinning (e = 0.5, mu = 0.5, mu_r = 0.05, EPSD2): tracked or not, the same
    // trajectory and the same dissipation booked by the wall.
    let run = |tracked: bool| {
        let (mut sim, _) = oblique_wall_impact(1e-7);
        sim.set_dissipation_tracking(tracked);
        sim.run_steps(200).unwrap();
        (state_hash(&sim), sim.energy())
    };
    let ((a, ea), (b, eb)) = (run(true), run(false));
    assert_eq!(a, b, "the same trajectory");
    assert!(ea.provider_dissipated > 0.0, "the bead hit the floor");
    assert_eq!(ea.provider_dissipated.to_bits(), eb.provider_dissipated.to_bits(), "the wall books the same untracked");
    assert!(eb.dissipation_untracked && !ea.dissipation_untracked);
}

#[test]
fn the_setting_is_in_the_scene_only_when_off() {
    check_run_switch("track_dissipation", |s| s.run.track_dissipation, |s, on| s.run.track_dissipation = on);
}
