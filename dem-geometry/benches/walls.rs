//! Wall-contact cost: 20,000 straw spheres settled on a 10,000-triangle mesh (plus four
//! side planes), one full step versus the wall force pass alone, per particle-step
//! (`cargo bench -p dem-geometry`). The settled-bed bench with planes is the example
//! `liggghts_bed`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_core::StepContext;
use dem_core::Vec3;

fn mesh_bed(c: &mut Criterion) {
    let mut sim = dem_geometry::bench::mesh_bed(100, 1);
    let n = sim.particles().len() as u64;
    let mut g = c.benchmark_group("mesh_bed_20k_on_10k_triangles");
    g.sample_size(10).throughput(Throughput::Elements(n));
    g.bench_function("full_step_1_thread", |b| b.iter(|| sim.step().expect("stable")));
    let particles = sim.particles().clone();
    let mut force = vec![Vec3::zeros(); particles.len()];
    let mut torque = vec![Vec3::zeros(); particles.len()];
    let ctx =
        StepContext { step: sim.step_count() + 1, time: sim.time(), dt: sim.dt(), spring_dt: sim.dt(), vel_pred: &[], omega_pred: &[] };
    let walls = &mut sim.providers_mut()[0];
    // On one thread, like the full step above.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    g.bench_function("walls_only_1_thread", |b| {
        b.iter(|| pool.install(|| walls.add_forces(&ctx, &particles, &mut force, &mut torque).expect("forces")))
    });
    g.finish();
}

criterion_group!(benches, mesh_bed);
criterion_main!(benches);
