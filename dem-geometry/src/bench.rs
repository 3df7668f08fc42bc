//! Benchmark cases with walls.

use crate::walls::{Wall, Walls};
use dem_core::scene::ParticleSource;
use dem_core::{EffectRegistry, Simulation};

/// The settled-bed benchmark in its exact form (`shared/reference/liggghts-bed`):
/// `nx` x `nx` x `nz` straw spheres (radius 0.95 mm, lattice spacing 2.1 mm, jitter
/// +-50 um) in a box of side (nx + 1) x 2.1 mm + 0.2 mm (59 mm for nx = 27) closed by a
/// floor and four side planes of the same straw material and model (no periodic sides,
/// no frozen floor particles). `nx = 27, nz = 28` is the 20,412-particle case.
pub fn liggghts_bed(nx: u32, nz: u32, dt: f64, threads: usize) -> Simulation {
    let mut scene = dem_core::bench_scenes::settled_bed(nx, nz, dt);
    scene.particles.retain(|s| !matches!(s, ParticleSource::Lattice { frozen: true, .. }));
    scene.particle_types.retain(|t| t.name != "floor");
    scene.domain.periodic = [false; 3];
    let half = (nx as f64 + 1.0) * 0.0021 / 2.0 + 0.0001;
    for a in 0..2 {
        scene.domain.lo[a] = -half - 0.002;
        scene.domain.hi[a] = half + 0.002;
    }
    scene.run.threads = threads;
    let registry = EffectRegistry::with_core();
    let mut sim = Simulation::from_scene(&scene, &registry).expect("the bed scene is valid");
    let walls = vec![
        Wall::plane("floor", "straw", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        Wall::plane("x_lo", "straw", [-half, 0.0, 0.0], [1.0, 0.0, 0.0]),
        Wall::plane("x_hi", "straw", [half, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        Wall::plane("y_lo", "straw", [0.0, -half, 0.0], [0.0, 1.0, 0.0]),
        Wall::plane("y_hi", "straw", [0.0, half, 0.0], [0.0, -1.0, 0.0]),
    ];
    let walls = Walls::new(walls, &sim, &registry).expect("bed walls");
    sim.add_provider(Box::new(walls)).expect("bed walls fit the time step");
    sim
}

/// The settled [`liggghts_bed`] (27 x 27 x 28 = 20,412 spheres): settles it (30,000 steps
/// at dt = 1e-5 s, as the LIGGGHTS deck) the first time and caches the checkpoint in
/// `cache_dir`; later calls load it. The simulation returned runs at dt = 2e-6 s on
/// `threads` threads, as the timed part of the deck.
pub fn liggghts_bed_settled(cache_dir: &std::path::Path, threads: usize) -> Simulation {
    liggghts_bed_settled_sized(cache_dir, 27, 28, threads)
}

/// [`liggghts_bed_settled`] for a bed of `nx` x `nx` x `nz` spheres (the deck's `NX` and
/// `NZ`; 54 x 54 x 28 is its 4x larger bed), cached per size.
pub fn liggghts_bed_settled_sized(cache_dir: &std::path::Path, nx: u32, nz: u32, threads: usize) -> Simulation {
    let mut sim = liggghts_bed(nx, nz, 1e-5, threads);
    let cache = cache_dir.join(format!("liggghts_bed_walls_{nx}x{nx}x{nz}.json"));
    if sim.restore_checkpoint(&cache).is_err() {
        eprintln!("settling the {nx} x {nx} x {nz} bed between planes once (30,000 steps); cached in {}", cache.display());
        sim.run_steps(30_000).expect("the bed settles");
        std::fs::create_dir_all(cache_dir).expect("cache dir");
        sim.save_checkpoint(&cache).expect("cache the settled bed");
    }
    sim.set_dt(2e-6).expect("2e-6 s is below the limit");
    sim
}

/// `n` x `n` x 2 straw spheres (radius 0.95 mm, spacing 2.1 mm) settled for 3,000 steps
/// (dt = 1e-5 s) on a flat triangle mesh of `2 m x m` triangles (m = n / 2: 10,000
/// triangles for n = 100, i.e. 20,000 particles), with four side planes; returned at
/// dt = 2e-6 s on `threads` threads.
pub fn mesh_bed(n: u32, threads: usize) -> Simulation {
    use crate::mesh::TriMesh;
    use crate::walls::Shape;
    let sp = 0.0021;
    let half = (n as f64 + 1.0) * sp / 2.0 + 0.0001;
    let mut scene = dem_core::bench_scenes::settled_bed(n, 2, 1e-5);
    scene.particles.retain(|s| !matches!(s, ParticleSource::Lattice { frozen: true, .. }));
    scene.particle_types.retain(|t| t.name != "floor");
    scene.domain.periodic = [false; 3];
    for a in 0..2 {
        scene.domain.lo[a] = -half - 0.002;
        scene.domain.hi[a] = half + 0.002;
    }
    scene.run.threads = threads;
    let registry = EffectRegistry::with_core();
    let mut sim = Simulation::from_scene(&scene, &registry).expect("the bed scene is valid");
    let m = (n as usize / 2).max(1);
    let plate = TriMesh::plate([-half, -half], [half, half], 0.0, m, 2 * m);
    let walls = vec![
        Wall::new("floor", Shape::Mesh(Box::new(plate)), "straw"),
        Wall::plane("x_lo", "straw", [-half, 0.0, 0.0], [1.0, 0.0, 0.0]),
        Wall::plane("x_hi", "straw", [half, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        Wall::plane("y_lo", "straw", [0.0, -half, 0.0], [0.0, 1.0, 0.0]),
        Wall::plane("y_hi", "straw", [0.0, half, 0.0], [0.0, -1.0, 0.0]),
    ];
    let walls = Walls::new(walls, &sim, &registry).expect("bed walls");
    sim.add_provider(Box::new(walls)).expect("bed walls fit the time step");
    sim.run_steps(3000).expect("the bed settles");
    sim.set_dt(2e-6).expect("2e-6 s is below the limit");
    sim
}
