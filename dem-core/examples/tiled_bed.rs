//! Times steps of the settled bed tiled T x T times side by side (T = 7: about a
//! million particles), with its velocities and contact histories, against the bed
//! itself (T = 1) on the same protocol, at 1 and 2 threads, after `settled_bed` has
//! cached the bed: `cargo run --release -p dem-core --example tiled_bed -- [tiles timed_steps]`.

use dem_core::bench_scenes::{settled_bed, tiled_settled_bed, time_steps};
use dem_core::{EffectRegistry, Simulation};

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().expect("numbers")).collect();
    let (tiles, timed) = match args[..] {
        [a, b] => (a as u32, b),
        [a] => (a as u32, 40),
        _ => (7, 40),
    };
    let registry = EffectRegistry::with_core();
    let scene = settled_bed(27, 28, 1e-5);
    let mut base = Simulation::from_scene(&scene, &registry).unwrap();
    let cache = std::env::temp_dir().join("dem_bed_27_28_30000.json");
    base.restore_checkpoint(&cache).expect("run the settled_bed example first");
    base.set_dt(2e-6).unwrap();
    for t in [1, tiles] {
        for threads in [1, 2] {
            let mut s = tiled_settled_bed(&base, t, threads);
            s.run_steps(5).unwrap();
            s.reset_timings();
            // Chunks of 10 steps (ten times as many steps for the small bed, which takes
            // 1/49 of the time).
            let steps = if t == 1 { 10 * timed } else { timed };
            let (best, median) = time_steps(&mut s, steps, 10).unwrap();
            let n = s.particles().len() as f64;
            let (best, median) = (best / n, median / n);
            println!(
                "{t} x {t} tiles, {n} particles, threads {threads}: {:.3e} particle-steps/s ({:.0} ns per particle-step; median {:.0} ns), {:.0} bytes/particle",
                1.0 / best,
                best * 1e9,
                median * 1e9,
                s.bytes_per_particle()
            );
            println!("  time: {}", s.timings());
        }
    }
}
