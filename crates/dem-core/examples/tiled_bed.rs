//! Times steps of the settled bed tiled T x T times side by side (T = 7: about a
//! million particles) at 1 and 2 threads, after `settled_bed` has cached the bed:
//! `cargo run --release -p dem-core --example tiled_bed -- [tiles timed_steps]`.

use dem_core::bench_scenes::{settled_bed, tiled_bed};
use dem_core::{EffectRegistry, Simulation};
use std::time::Instant;

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().expect("numbers")).collect();
    let (tiles, timed) = match args[..] {
        [a, b] => (a as u32, b),
        [a] => (a as u32, 20),
        _ => (7, 20),
    };
    let registry = EffectRegistry::with_core();
    let scene = settled_bed(27, 28, 1e-5);
    let mut base = Simulation::from_scene(&scene, &registry).unwrap();
    let cache = std::env::temp_dir().join("dem_bed_27_28_30000.json");
    base.restore_checkpoint(&cache).expect("run the settled_bed example first");
    for threads in [1, 2] {
        let mut tiled = tiled_bed(&base, tiles);
        tiled.run.threads = threads;
        tiled.run.dt = Some(2e-6);
        let mut s = Simulation::from_scene(&tiled, &registry).unwrap();
        s.run_steps(5).unwrap();
        s.reset_timings();
        let t = Instant::now();
        s.run_steps(timed).unwrap();
        let secs = t.elapsed().as_secs_f64();
        let n = s.particles().len();
        println!(
            "{n} particles, threads {threads}: {:.3e} particle-steps/s ({:.0} ns per particle-step), {:.0} bytes/particle",
            (timed * n as u64) as f64 / secs,
            secs / (timed * n as u64) as f64 * 1e9,
            s.bytes_per_particle()
        );
        let tm = s.timings();
        println!("  time: {tm} ({:.0} ns per particle-step without rebuilds)", 1e9 * tm.per_particle_step(tm.total() - tm.neighbour, n));
    }
}
