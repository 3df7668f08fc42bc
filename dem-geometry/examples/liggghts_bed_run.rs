//! One whole timed run of the five-plane settled bed, on the protocol of the LIGGGHTS
//! deck `shared/reference/liggghts-bed/bed_timed.in`: the settled state (settled once,
//! 30,000 steps at dt = 1e-5 s, cached in `target/bench-cache`), `warm` steps at
//! dt = 2e-6 s, then `steps` timed as one block. One process a run, so that
//! `/usr/bin/time -v` gives each run's peak memory; `bench/liggghts/side_by_side.sh`
//! interleaves these runs with LIGGGHTS's.
//!
//! `cargo run --release -p dem-geometry --example liggghts_bed_run -- THREADS [WARM] [STEPS] [NX NZ]`
//! (defaults 5,000 and 20,000 steps, the 27 x 27 x 28 bed). Every particle of this bed
//! moves, so its particle-steps are moving particles' steps.
//!
//! `DEM_TRACK_DISSIPATION=0` runs without booking the contacts' dissipation, as the
//! LIGGGHTS deck runs (it computes no energy budget); the default books it.
//! `DEM_PREDICT_VELOCITIES=0` takes the dashpots at the half-step velocities, as
//! LIGGGHTS does (the default predicts them for the force time).

fn main() {
    dem_core::memory::return_freed_arrays_to_the_system();
    let arg = |i: usize, default: u64| std::env::args().nth(i).map_or(default, |s| s.parse().expect("a whole number"));
    let (threads, warm, steps) = (arg(1, 1) as usize, arg(2, 5000), arg(3, 20000));
    let (nx, nz) = (arg(4, 27) as u32, arg(5, 28) as u32);
    let cache = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-cache");
    let mut sim = dem_geometry::bench::liggghts_bed_settled_sized(&cache, nx, nz, threads);
    let tracked = dem_core::bench_scenes::dissipation_tracked_from_env();
    sim.set_dissipation_tracking(tracked);
    let predicted = dem_core::bench_scenes::velocities_predicted_from_env();
    sim.set_velocity_prediction(predicted);
    sim.run_steps(warm).expect("warm-up");
    sim.reset_timings();
    let clock = std::time::Instant::now();
    sim.run_steps(steps).expect("timed run");
    let seconds = clock.elapsed().as_secs_f64();
    let n = sim.particles().len();
    let rate = n as f64 * steps as f64 / seconds;
    let contacts = 2.0 * sim.contact_count() as f64 / n as f64;
    // The process's resident memory now and at its peak (the peak may be the restore).
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = |key: &str| status.lines().find(|l| l.starts_with(key)).and_then(|l| l.split_whitespace().nth(1)).unwrap_or("?").to_string();
    println!(
        "dem-core: {threads} thread(s), {n} particles, {steps} steps in {seconds:.2} s: {:.3} million particle-steps/s ({:.1} ns per particle-step), {contacts:.2} contacts per particle, dissipation {}, dashpots at {} velocities, RSS {} kB at the end, {} kB at the peak | {}",
        rate / 1e6,
        1e9 / rate,
        if tracked { "booked" } else { "not booked" },
        if predicted { "predicted" } else { "half-step" },
        kb("VmRSS:"),
        kb("VmHWM:"),
        dem_core::bench_scenes::host()
    );
    // Where the timed block went, per particle-step of each part.
    let t = sim.timings();
    let ns = |s: f64| 1e9 * t.per_particle_step(s, n);
    println!(
        "  parts, ns per particle-step: pairs {:.1} (threads idle {:.1}), walls {:.1}, kick+check {:.1}, neighbour {:.1}, kick+drift {:.1}; state hash {:016x}",
        ns(t.pairs),
        ns(t.pair_idle),
        ns(t.providers),
        ns(t.kick_check),
        ns(t.neighbour),
        ns(t.kick_drift),
        dem_core::bench_scenes::state_hash(&sim)
    );
}
