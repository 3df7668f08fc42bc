//! Criterion bench of JKR cohesion on the batched path: the batch kernel alone on eight
//! lanes (`cohesion_kernel`, per-contact throughput), and steps of the settled 20k bed
//! (`dem_core::bench_scenes`, the bed of dem-core's step benches) without cohesion and
//! with `jkr` at a surface energy of 0.5 J/m^2, on 1 and 2 threads, and the JKR bed on
//! the per-pair path for comparison. Throughput is in particles per second =
//! particle-steps/s.
//!
//! `cargo bench -p dem-jkr --bench cohesion` (the first run settles the bed once, a few
//! minutes, cached under target/dem-bench-cache, shared with dem-core's benches;
//! `DEM_BENCH_BED=0` runs the kernel alone). Both
//! beds start from the same settled positions and velocities with unloaded springs and
//! run the same warm-up, so they differ only in the law.
//!
//! `DEM_BENCH_INTERLEAVED=4 cargo bench -p dem-jkr --bench cohesion` instead times the
//! plain and the JKR bed alternately (plain, jkr, plain, jkr, ... four rounds on 1 and
//! on 2 threads, 400 steps each in 50-step chunks) and prints the best chunk of each: on
//! a shared machine, the comparison least disturbed by other jobs.

use criterion::{Criterion, Throughput, criterion_group};
use dem_core::bench_scenes::{settled_bed_cached, tiled_bed, time_steps};
use dem_core::contact::batch::{ContactBatch, LANES, PairInput};
use dem_core::contact::{ContactLaw, EffectSpec, LawSpec};
use dem_core::{EffectRegistry, Interaction, Material, PairProperties, Simulation, Vec3};
use std::hint::black_box;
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
    if std::env::var("DEM_BENCH_BED").is_ok_and(|v| v == "0") {
        return;
    }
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

/// The batch kernel alone on eight JKR lanes (per-lane throughput): the contacts of a
/// packed bed (attached, from 0.5 um apart to 5.5 um of overlap, below the Coulomb cap)
/// at zero surface energy (the stage does nothing, so the kernel skips it) and at
/// `GAMMA`, and the core law without cohesion on the same lanes.
fn kernel(c: &mut Criterion) {
    let straw = Material::from_youngs("straw", 8.76e6, 0.27, 1647.0);
    let pair = PairProperties::new(&straw, &straw, &Interaction::new("straw", "straw", 0.437, 0.579, 0.00192), false);
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    let (r, density) = (0.95e-3, 1647.0);
    let m = density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let mut g = c.benchmark_group("cohesion_kernel");
    g.throughput(Throughput::Elements(LANES as u64));
    for (name, gamma) in [("core_batch8", None), ("jkr_0_batch8", Some(0.0)), ("jkr_batch8", Some(GAMMA))] {
        let mut spec = LawSpec::with_rolling("epsd2");
        spec.cohesion = gamma.map(|g| EffectSpec::new("jkr").with("surface_energy", g));
        let law = ContactLaw::build(&spec, &pair, &registry, "bench").expect("the law builds");
        let (params, kernel) = law.batch_params().expect("the law batches");
        let mut batch = ContactBatch::default();
        for l in 0..LANES {
            let overlap = -0.5e-6 + 1e-6 * (l % 7) as f64;
            let v = Vec3::new(0.0, 0.0, -1e-3);
            let input = PairInput {
                delta: Vec3::new(0.0, 0.0, 2.0 * r - overlap),
                r_i: r,
                r_j: r,
                r_eff: r / 2.0,
                m_eff: m / 2.0,
                inv_inertia_sum: 2.0 / (0.4 * m * r * r),
                dv: v,
                w_i: Vec3::zeros(),
                w_j: Vec3::zeros(),
                dv_pred: v,
                w_i_pred: Vec3::zeros(),
                w_j_pred: Vec3::zeros(),
            };
            // Springs below the cap, after the cohesion slot (a held JKR contact keeps
            // R*^(1/3)) where the law has one.
            let springs = [1e-9, -2e-9, 0.0, 1e-9, 0.0, -1e-9];
            let state: Vec<f64> = gamma.map(|_| (r / 2.0f64).cbrt()).into_iter().chain(springs).collect();
            assert_eq!(state.len(), law.state_len());
            batch.set_params(l, &params);
            batch.set(l, &input, &state);
        }
        g.bench_function(name, |b| b.iter(|| black_box(&mut batch).evaluate(kernel, 2e-6)));
    }
    g.finish();
}

criterion_group!(benches, kernel, bed_steps);

fn main() {
    if let Some(rounds) = std::env::var("DEM_BENCH_INTERLEAVED").ok().and_then(|v| v.parse().ok()) {
        interleaved(rounds);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
