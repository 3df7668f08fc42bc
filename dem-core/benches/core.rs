//! Criterion benches of dem-core: one contact evaluation, neighbour-list builds at
//! 1e4-1e6 particles, and full steps of the settled bed (20k and ~1M particles) at 1
//! and 2 threads. Throughput is reported in particles per second = particle-steps/s.
//!
//! `cargo bench -p dem-core` (the first run settles the bed once, a few minutes,
//! cached under target/dem-bench-cache; `DEM_BENCH_1M=0` skips the 1M-particle case).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use dem_core::bench_scenes::{settled_bed_cached, tiled_settled_bed};
use dem_core::contact::batch::{ContactBatch, LANES, PairInput};
use dem_core::contact::{ContactKinematics, ContactLaw, LawSpec};
use dem_core::domain::Domain;
use dem_core::neighbour::NeighbourSearch;
use dem_core::rng::SplitMix64;
use dem_core::{EffectRegistry, Interaction, Material, PairProperties, Vec3};
use std::hint::black_box;
use std::path::PathBuf;

fn cache_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/dem-bench-cache")
}

fn contact_kernel(c: &mut Criterion) {
    let straw = Material::from_youngs("straw", 8.76e6, 0.27, 1647.0);
    let pair = PairProperties::new(&straw, &straw, &Interaction::new("straw", "straw", 0.437, 0.579, 0.00192), false);
    let registry = EffectRegistry::with_core();
    let spec = LawSpec::with_rolling("epsd2");
    let fast = ContactLaw::build(&spec, &pair, &registry, "bench").unwrap();
    let dynamic = ContactLaw::build(&spec, &pair, &registry, "bench").unwrap().without_fast_path();
    let r = 0.95e-3;
    let m = 1647.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let kin = ContactKinematics::between(
        Vec3::new(0.0, 0.0, 1.899e-3),
        1.899e-3,
        r,
        r,
        m / 2.0,
        0.4 * m * r * r / 2.0,
        &Vec3::new(1e-3, 2e-3, -1e-3),
        &Vec3::zeros(),
        &Vec3::new(0.1, -0.2, 0.3),
        &Vec3::zeros(),
        2e-6,
    );
    let mut g = c.benchmark_group("contact");
    g.throughput(Throughput::Elements(1));
    for (name, law) in [("hertz_mindlin_epsd2_fast", &fast), ("hertz_mindlin_epsd2_dynamic", &dynamic)] {
        let mut state = vec![1e-7, -2e-7, 0.0, 1e-9, 0.0, -1e-9];
        g.bench_function(name, |b| b.iter(|| black_box(law.evaluate(black_box(&kin), &mut state))));
    }
    g.finish();
    // Eight contacts through the SIMD batch kernel (per-contact throughput), as in a
    // packed bed: a spring below the Coulomb cap that does not grow (no tangential
    // motion), so no lane slides; and the worst case, where every lane slides each time
    // and the kernel's second, full pass runs too.
    let (params, rolling) = fast.batch_params().unwrap();
    let input = |dv: Vec3, w: Vec3| PairInput {
        delta: Vec3::new(0.0, 0.0, 1.899e-3),
        r_i: r,
        r_j: r,
        r_eff: r / 2.0,
        m_eff: m / 2.0,
        inv_inertia_sum: 2.0 / (0.4 * m * r * r),
        dv,
        w_i: w,
        w_j: Vec3::zeros(),
        dv_pred: dv,
        w_i_pred: w,
        w_j_pred: Vec3::zeros(),
    };
    let sticking = input(Vec3::new(0.0, 0.0, -1e-3), Vec3::zeros());
    let sliding = input(Vec3::new(1e-3, 2e-3, -1e-3), Vec3::new(0.1, -0.2, 0.3));
    let mut g = c.benchmark_group("contact");
    g.throughput(Throughput::Elements(LANES as u64));
    for (name, pair, history) in [
        ("hertz_mindlin_epsd2_batch8", sticking, [1e-9, -2e-9, 0.0, 1e-9, 0.0, -1e-9]),
        ("hertz_mindlin_epsd2_batch8_sliding", sliding, [1e-3, -2e-3, 0.0, 1e-9, 0.0, -1e-9]),
    ] {
        let mut batch = ContactBatch::default();
        for l in 0..LANES {
            batch.set_params(l, &params);
            batch.set(l, &pair, &history);
        }
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(&mut batch).evaluate(rolling, 2e-6);
            })
        });
    }
    g.finish();
}

/// A dense random packing of `n` spheres (radius 0.95 mm, lattice + jitter) in a
/// periodic box: the neighbour-build input.
fn packing(n: usize) -> (Domain, Vec<Vec3>, Vec<f64>) {
    let side = (n as f64).cbrt().ceil() as usize;
    let sp = 2.0e-3;
    let l = side as f64 * sp;
    let mut rng = SplitMix64::new(1);
    let mut pos = Vec::with_capacity(n);
    'fill: for z in 0..side {
        for y in 0..side {
            for x in 0..side {
                if pos.len() == n {
                    break 'fill;
                }
                pos.push(Vec3::new(
                    (x as f64 + 0.5) * sp + rng.range(-5e-5, 5e-5),
                    (y as f64 + 0.5) * sp + rng.range(-5e-5, 5e-5),
                    (z as f64 + 0.5) * sp + rng.range(-5e-5, 5e-5),
                ));
            }
        }
    }
    let domain = Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] };
    (domain, pos, vec![0.95e-3; n])
}

fn neighbour_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbour_build");
    g.sample_size(10);
    for n in [10_000usize, 100_000, 1_000_000] {
        let (domain, pos, radius) = packing(n);
        let frozen = vec![false; n];
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{n}"), |b| {
            b.iter_batched(
                || NeighbourSearch::new(2e-4, 0.0),
                |mut s| {
                    let (grid, order) = s.plan(&domain, &pos, 0.95e-3).unwrap();
                    let sorted: Vec<Vec3> = order.iter().map(|&o| pos[o as usize]).collect();
                    s.build(&grid, &domain, &sorted, &radius, &frozen);
                    black_box(s.list.len())
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn bed_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("settled_bed_step");
    g.sample_size(10);
    for threads in [1, 2] {
        let mut sim = settled_bed_cached(&cache_dir(), threads);
        sim.run_steps(100).unwrap();
        g.throughput(Throughput::Elements(sim.particles().len() as u64));
        g.bench_function(format!("20k_threads_{threads}"), |b| b.iter(|| sim.step().unwrap()));
        eprintln!(
            "20k bed: {} particles, {:.2} contacts/particle, {:.0} bytes/particle",
            sim.particles().len(),
            2.0 * sim.contact_count() as f64 / sim.particles().len() as f64,
            sim.bytes_per_particle()
        );
    }
    // DEM_BENCH_1M=0 skips the million-particle case.
    if std::env::var("DEM_BENCH_1M").map_or(true, |v| v != "0") {
        let base = settled_bed_cached(&cache_dir(), 1);
        for threads in [1, 2] {
            // The 20k bed tiled 7 x 7, settled as it is (contact histories included).
            let mut sim = tiled_settled_bed(&base, 7, threads);
            sim.run_steps(20).unwrap();
            g.throughput(Throughput::Elements(sim.particles().len() as u64));
            g.bench_function(format!("1M_threads_{threads}"), |b| b.iter(|| sim.step().unwrap()));
            eprintln!("1M bed: {} particles, {:.0} bytes/particle", sim.particles().len(), sim.bytes_per_particle());
        }
    }
    g.finish();
}

criterion_group!(benches, contact_kernel, neighbour_build, bed_steps);
criterion_main!(benches);
