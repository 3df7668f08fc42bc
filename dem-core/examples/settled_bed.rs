//! Settles the benchmark bed and times steps at 1 and 2 threads:
//! `cargo run --release -p dem-core --example settled_bed -- [nx nz settle_steps timed_steps]`.

use dem_core::bench_scenes::{settled_bed, time_steps};
use dem_core::{EffectRegistry, Simulation};
use std::time::Instant;

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().expect("numbers")).collect();
    let (nx, nz, settle, timed) = match args[..] {
        [a, b, c, d] => (a as u32, b as u32, c, d),
        _ => (27, 28, 30_000, 2_000),
    };
    let registry = EffectRegistry::with_core();
    let mut scene = settled_bed(nx, nz, 1e-5);
    let cache = std::env::temp_dir().join(format!("dem_bed_{nx}_{nz}_{settle}.json"));
    let mut sim = Simulation::from_scene(&scene, &registry).unwrap();
    println!("{} particles, dt limit {:e} s", sim.particles().len(), sim.time_step_limit().limit());
    if cache.exists() && sim.restore_checkpoint(&cache).is_ok() {
        println!("settled bed loaded from {}", cache.display());
    } else {
        let t = Instant::now();
        sim.run_steps(settle).unwrap();
        println!(
            "settled {settle} steps in {:.1} s ({:.2e} p-steps/s)",
            t.elapsed().as_secs_f64(),
            (settle * sim.particles().len() as u64) as f64 / t.elapsed().as_secs_f64()
        );
        sim.save_checkpoint(&cache).unwrap();
    }
    let settled = cache;
    for threads in [1, 2] {
        scene.run.threads = threads;
        let mut s = Simulation::from_scene(&scene, &registry).unwrap();
        s.restore_checkpoint(&settled).unwrap();
        // The timed block runs at dt = 2e-6 s, as the LIGGGHTS deck.
        s.set_dt(2e-6).unwrap();
        s.run_steps(500).unwrap();
        s.reset_timings();
        let builds = s.neighbour_search().builds;
        // Seconds per step of the fastest and the median chunk of 100 steps.
        let (best, median) = time_steps(&mut s, timed, 100).unwrap();
        let n = s.particles().len();
        let (blocks, far) = s.pair_blocks();
        println!("pair loop: {blocks} blocks, {far} far pairs of {}", s.neighbour_search().list.len());
        let contacts = s.contact_count() as f64 * 2.0 / n as f64;
        println!(
            "threads {threads}: {:.3e} particle-steps/s ({:.0} ns per particle-step; median {:.0} ns), {:.2} contacts/particle, {:.2} pairs/particle, {} rebuilds, {:.0} bytes/particle",
            n as f64 / best,
            best / n as f64 * 1e9,
            median / n as f64 * 1e9,
            contacts,
            s.neighbour_search().list.len() as f64 / n as f64,
            s.neighbour_search().builds - builds,
            s.bytes_per_particle()
        );
        println!("  time: {}", s.timings());
    }
}
