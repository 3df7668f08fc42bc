//! Runs `steps` steps of the settled bed (after `settled_bed` has cached it), then as
//! many again timed, and prints where the time went per particle-step. One thread, or
//! `DEM_THREADS`; `DEM_TRACK_DISSIPATION=0` without booking the contacts' losses, `DEM_PREDICT_VELOCITIES=0` with
//! dashpots at the half-step velocities. For instruction counts: `valgrind --tool=callgrind
//! --toggle-collect='*step_inner*' target/release/examples/bed_steps 20`.

use dem_core::{EffectRegistry, Simulation, bench_scenes::settled_bed};

fn main() {
    let steps: u64 = std::env::args().nth(1).map(|a| a.parse().expect("a number")).unwrap_or(100);
    let mut scene = settled_bed(27, 28, 1e-5);
    scene.run.threads = std::env::var("DEM_THREADS").map_or(1, |t| t.parse().expect("DEM_THREADS: a number"));
    let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
    let cache = std::env::temp_dir().join("dem_bed_27_28_30000.json");
    sim.restore_checkpoint(&cache).expect("run the settled_bed example first");
    sim.set_dt(2e-6).unwrap();
    sim.set_dissipation_tracking(dem_core::bench_scenes::dissipation_tracked_from_env());
    sim.set_velocity_prediction(dem_core::bench_scenes::velocities_predicted_from_env());
    sim.run_steps(steps).unwrap();
    sim.reset_timings();
    sim.run_steps(steps).unwrap();
    let (t, n) = (sim.timings(), sim.particles().len());
    let ns = |s: f64| 1e9 * t.per_particle_step(s, n);
    println!(
        "{n} particles, {} threads, {steps} steps: {:.1} ns per particle-step (pairs {:.1}, neighbour {:.1}, kick+drift {:.1}, kick+check {:.1}); state hash {:016x}",
        sim.threads(),
        ns(t.total()),
        ns(t.pairs),
        ns(t.neighbour),
        ns(t.kick_drift),
        ns(t.kick_check),
        dem_core::bench_scenes::state_hash(&sim)
    );
}
