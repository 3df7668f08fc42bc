//! Criterion bench of the bond update: a bonded simple-cubic block of 48 x 48 x 45 =
//! 103,680 spheres (radius 0.95 mm, touching) with 304,416 bonds of the study's group A
//! parameters, small random velocities; one bond step = `add_forces` + `after_step`.
//! Throughput is reported in bonds per second = bond-steps/s, at 1 and 2 threads; the
//! bytes per bond are printed.
//!
//! `cargo bench -p dem-bonds`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_bonds::{BondOptions, BondParams, BondSet, BondTable};
use dem_core::provider::{ForceProvider, StepContext};
use dem_core::rng::SplitMix64;
use dem_core::{EffectRegistry, Particles, Scene, Simulation, Vec3};

fn block() -> (Particles, BondSet) {
    let scene = Scene::from_toml(
        r#"
        gravity = [0.0, 0.0, 0.0]
        [domain]
        lo = [-0.01, -0.01, -0.01]
        hi = [0.1, 0.1, 0.1]
        [run]
        dt = 1e-8
        threads = 1
        [[material]]
        name = "straw"
        youngs_modulus = 8.76e6
        poisson = 0.27
        density = 1954.21
        [[particle_type]]
        name = "P1"
        material = "straw"
        [[interaction]]
        materials = ["straw", "straw"]
        restitution = 0.437
        static_friction = 0.579
        [[particles]]
        kind = "lattice"
        type = "P1"
        radius = 0.95e-3
        origin = [0.0, 0.0, 0.0]
        spacing = 1.9e-3
        counts = [48, 48, 45]
    "#,
    )
    .expect("scene");
    let sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).expect("simulation");
    let q = BondParams { sn: 2.15e10, st: 1.89e10, sigma_c: 1.13e11, tau_c: 7.10e10, radius: 0.95e-3 };
    let set = BondSet::create(&sim, &BondTable::single("A", "P1-P1", q), &BondOptions { print_summary: false, ..Default::default() })
        .expect("bonds");
    let mut p = sim.particles().clone();
    let mut rng = SplitMix64::new(1);
    for i in 0..p.len() {
        p.vel[i] = Vec3::new(rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3));
        p.omega[i] = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
    }
    (p, set)
}

fn bond_steps(c: &mut Criterion) {
    let (p, set) = block();
    eprintln!("bonded block: {} particles, {} bonds, {:.1} bytes per bond", p.len(), set.len(), set.bytes_per_bond());
    let mut g = c.benchmark_group("bonds");
    g.sample_size(10);
    g.throughput(Throughput::Elements(set.len() as u64));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        let mut set = set.clone();
        let (mut f, mut t) = (vec![Vec3::zeros(); p.len()], vec![Vec3::zeros(); p.len()]);
        let mut step = 0u64;
        g.bench_function(format!("bond_step_block_{}_threads", threads), |b| {
            b.iter(|| {
                step += 1;
                let ctx = StepContext { step, time: step as f64 * 1e-8, dt: 1e-8, spring_dt: 1e-8, vel_pred: &[], omega_pred: &[] };
                pool.install(|| {
                    set.add_forces(&ctx, &p, &mut f, &mut t).expect("forces");
                    set.after_step(&ctx, &p).expect("after step");
                });
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bond_steps);
criterion_main!(benches);
