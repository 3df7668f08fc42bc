//! Criterion bench of JKR cohesion on the batched path: steps of the settled 20k bed
//! (`dem_core::bench_scenes`, the bed of dem-core's step benches) without cohesion and
//! with `jkr` at a surface energy of 0.5 J/m^2, on 1 and 2 threads, and the JKR bed on
//! the per-pair path for comparison. Throughput is in particles per second =
//! particle-steps/s.
//!
//! `cargo bench -p dem-jkr --bench cohesion` (the first run settles the bed once, a few
//! minutes, cached under target/dem-bench-cache, shared with dem-core's benches). Both
//! beds start from the same settled positions and velocities with unloaded springs and
//! run the same warm-up, so they differ only in the law.
//!
//! `DEM_BENCH_INTERLEAVED=4 cargo bench -p dem-jkr --bench cohesion` instead times the
//! plain and the JKR bed alternately (plain, jkr, plain, jkr, ... four rounds on 1 and
//! on 2 threads, 400 steps each in 50-step chunks) and prints the best chunk of each: on
//! a shared machine, the comparison least disturbed by other jobs.

use criterion::{Criterion, Throughput, criterion_group};
use dem_core::bench_scenes::{settled_bed_cached, tiled_bed, time_steps};
use dem_core::contact::EffectSpec;
use dem_core::{EffectRegistry, Simulation};
use std::path::PathBuf;

/// Surface energy of the JKR bed [J/m^2] (the middle of the study's 0 to 0.9).
const GAMMA: f64 = 0.5;
/// Steps run before timing, so that the springs (and the cohesive necks) load.
const WARMUP: u64 = 300;

fn cache_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/dem-bench-cache")
}

/// The settled bed `base` rebuilt with `jkr` of surface energy `gamma` (or none), on
/// `threads` threads, after the warm-up.
fn bed(base: &Simulation, gamma: Option<f64>, threads: usize) -> Simulation {
    let mut scene = tiled_bed(base, 1);
    scene.run.threads = threads;
    scene.run.dt = Some(base.dt());
    scene.contact.default.cohesion = gamma.map(|g| EffectSpec::new("jkr").with("surface_energy", g));
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    let mut sim = Simulation::from_scene(&scene, &registry).expect("the bed with cohesion is valid");
    sim.run_steps(WARMUP).expect("the bed runs");
    sim
}

fn bed_steps(c: &mut Criterion) {
    let base = settled_bed_cached(&cache_dir(), 1);
    let mut g = c.benchmark_group("cohesion_bed_step");
    g.sample_size(10);
    for threads in [1, 2] {
        for (name, gamma) in [("plain", None), ("jkr", Some(GAMMA))] {
            let mut sim = bed(&base, gamma, threads);
            g.throughput(Throughput::Elements(sim.particles().len() as u64));
            g.bench_function(format!("20k_{name}_threads_{threads}"), |b| b.iter(|| sim.step().unwrap()));
            eprintln!(
                "20k bed, {name}: {:.2} contacts/particle, {:.0} bytes/particle",
                2.0 * sim.contact_count() as f64 / sim.particles().len() as f64,
                sim.bytes_per_particle()
            );
        }
    }
    // The JKR bed pair by pair (the path cohesion took before it batched).
    let mut sim = bed(&base, Some(GAMMA), 1).without_batching();
    g.throughput(Throughput::Elements(sim.particles().len() as u64));
    g.bench_function("20k_jkr_per_pair_threads_1", |b| b.iter(|| sim.step().unwrap()));
    g.finish();
}

/// The plain and the JKR bed timed alternately, `rounds` times on each thread count:
/// the best 50-step chunk of 400 steps, in ns per particle-step.
fn interleaved(rounds: usize) {
    let base = settled_bed_cached(&cache_dir(), 1);
    for threads in [1, 2] {
        let mut beds = [bed(&base, None, threads), bed(&base, Some(GAMMA), threads)];
        let mut best = [Vec::new(), Vec::new()];
        for _ in 0..rounds {
            for (sim, best) in beds.iter_mut().zip(&mut best) {
                let (fastest, _) = time_steps(sim, 400, 50).expect("the bed runs");
                best.push(fastest * 1e9 / sim.particles().len() as f64);
            }
        }
        let range = |v: &[f64]| (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(0.0, f64::max));
        let ((p0, p1), (j0, j1)) = (range(&best[0]), range(&best[1]));
        println!("{threads} thread(s): plain {p0:.1}-{p1:.1} ns, jkr {j0:.1}-{j1:.1} ns per particle-step (best chunk per run)");
        let ratios: Vec<f64> = best[1].iter().zip(&best[0]).map(|(j, p)| j / p).collect();
        println!("  jkr / plain, run by run: {:?}", ratios.iter().map(|r| format!("{r:.3}")).collect::<Vec<_>>());
    }
}

criterion_group!(benches, bed_steps);

fn main() {
    if let Some(rounds) = std::env::var("DEM_BENCH_INTERLEAVED").ok().and_then(|v| v.parse().ok()) {
        interleaved(rounds);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
