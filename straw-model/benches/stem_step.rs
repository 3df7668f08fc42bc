//! Criterion benches of the pseudostem: one step of the `section-20` stem (14,868
//! particles, 36,335 bonds) between the crush test's platens, at 1 and 2 threads, and
//! of the full stem (297,360 particles, 739,335 bonds; `STRAW_BENCH_FULL=1`, its build
//! takes a few seconds). Throughput in particles per second = particle-steps/s; the
//! bond rate is that times the bonds per particle (2.44). Before the timed steps each
//! case prints where a step's time goes (pairs = contacts, providers = bonds and
//! walls, integration) over 100 steps.
//!
//! `cargo bench -p straw-model --bench stem_step`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_core::Simulation;

fn stem(preset: &str, threads: usize) -> Simulation {
    let mut m = straw_model::crush::default_model(&straw_model::registry()).expect("the crush document");
    m.set_value("stem.preset", toml::Value::String(preset.into())).expect("a preset");
    m.set("run.threads", threads as f64).expect("threads");
    let mut sim = m.build().expect("the stem builds");
    // The stem pressed 0.2 mm so that the platens carry load and the contacts work.
    for w in sim.providers_mut() {
        w.on_stage("crush", 0.0);
    }
    let steps = (0.2e-3 / 0.5 / sim.dt()) as usize;
    sim.run_steps(steps as u64).expect("the first steps");
    sim
}

fn breakdown(name: &str, sim: &mut Simulation) {
    sim.reset_timings();
    let t = std::time::Instant::now();
    sim.run_steps(100).expect("steps");
    let secs = t.elapsed().as_secs_f64();
    let tm = sim.timings();
    let ps = 100.0 * sim.particles().len() as f64;
    let ns = |s: f64| 1e9 * s / ps;
    eprintln!(
        "{name}: {:.2} M particle-steps/s over 100 steps; ns per particle-step: pairs {:.1}, neighbour {:.1}, kick+drift {:.1}, providers (bonds, walls) {:.1}, kick+check {:.1}, other {:.1}; {} contacts, {} intact bonds",
        1e-6 * ps / secs,
        ns(tm.pairs),
        ns(tm.neighbour),
        ns(tm.kick_drift),
        ns(tm.providers),
        ns(tm.kick_check),
        ns(secs - tm.total()),
        sim.contact_count(),
        sim.observe("bonds.intact").unwrap_or(0.0)
    );
}

fn stem_steps(c: &mut Criterion) {
    let mut cases = vec![("section-20", 1), ("section-20", 2)];
    if std::env::var("STRAW_BENCH_FULL").is_ok_and(|v| v == "1") {
        cases.push(("full", 2));
    }
    let mut g = c.benchmark_group("stem");
    g.sample_size(10);
    for (preset, threads) in cases {
        let mut sim = stem(preset, threads);
        let name = format!("{preset}_{threads}t");
        breakdown(&name, &mut sim);
        g.throughput(Throughput::Elements(sim.particles().len() as u64));
        g.bench_function(&name, |b| b.iter(|| sim.step().expect("a step")));
    }
    g.finish();
}

criterion_group!(benches, stem_steps);
criterion_main!(benches);
