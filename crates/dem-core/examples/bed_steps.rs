//! Runs `steps` steps of the settled bed on one thread (after `settled_bed` has cached
//! it), for instruction counts: `valgrind --tool=callgrind --toggle-collect='*run_steps*'
//! target/release/examples/bed_steps 100`.

use dem_core::{EffectRegistry, Simulation, bench_scenes::settled_bed};

fn main() {
    let steps: u64 = std::env::args().nth(1).map(|a| a.parse().expect("a number")).unwrap_or(100);
    let mut scene = settled_bed(27, 28, 1e-5);
    scene.run.threads = 1;
    let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
    let cache = std::env::temp_dir().join("dem_bed_27_28_30000.json");
    sim.restore_checkpoint(&cache).expect("run the settled_bed example first");
    sim.set_dt(2e-6).unwrap();
    sim.run_steps(steps).unwrap();
    println!("{} particles, {} steps", sim.particles().len(), steps);
}
