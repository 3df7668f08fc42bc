//! The settled-bed benchmark in its exact form (20,412 straw spheres between a floor and
//! four side planes, `shared/reference/liggghts-bed`), timed at 1 and 2 threads next to
//! the LIGGGHTS 3.8 figures (3.95 million particle-steps/s on one core, 8.04 on two ranks).
//!
//! `cargo run --release -p dem-geometry --example liggghts_bed [steps]`
//! (settles once, 30,000 steps, and caches the state in `target/bench-cache`).

fn main() {
    let steps: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let cache = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-cache");
    for threads in [1, 2] {
        let mut sim = dem_geometry::bench::liggghts_bed_settled(&cache, threads);
        sim.run_steps(200).expect("warm-up");
        sim.reset_timings();
        // Seconds per step of the fastest and the median chunk of 100 steps.
        let (best, median) = dem_core::bench_scenes::time_steps(&mut sim, steps, 100).expect("timed run");
        let n = sim.particles().len() as f64;
        let rate = n / best;
        let contacts = 2.0 * sim.contact_count() as f64 / sim.particles().len() as f64;
        println!(
            "{threads} thread(s): {} particles, {steps} steps: {:.2} million particle-steps/s ({:.0} ns per particle-step; median {:.0} ns; {contacts:.2} particle-particle contacts per particle, LIGGGHTS 4.51) | LIGGGHTS: {}",
            sim.particles().len(),
            rate / 1e6,
            1e9 / rate,
            median / n * 1e9,
            if threads == 1 { "3.95 million (one core)" } else { "8.04 million (two ranks)" }
        );
        println!("  time: {}", sim.timings());
    }
}
