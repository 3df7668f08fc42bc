//! Where the pile's time goes: the default pile (or `PILE_SCENE`, with `PILE_SET`
//! settings `PATH=VALUE;PATH=VALUE`, `PILE_THREADS`) run stage by stage, printing per stage the wall
//! time, the particle-steps per second and the step's parts (`Simulation::timings`).
//! Ignored by default (minutes):
//!
//! ```sh
//! cargo test --release -p straw-model --test pile_speed -- --ignored --nocapture
//! PILE_SCENE=straw-model/scenes/pile-liggghts.toml PILE_THREADS=1 cargo test --release -p straw-model --test pile_speed -- --ignored --nocapture
//! ```

use dem_core::model::{Experiment, Model, ModelRegistry};

/// CPU seconds of this process so far (user + system, all threads; Linux), for the
/// figures of a loaded machine, where wall time also counts other jobs' time.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = after.split_whitespace().map(|x| x.parse().unwrap_or(0.0)).collect();
    // Fields 14 and 15 (utime, stime) in clock ticks, 100 per second on Linux.
    f.get(11).zip(f.get(12)).map_or(f64::NAN, |(u, s)| (u + s) / 100.0)
}

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::with_core();
    dem_jkr::register(r.effects_mut());
    dem_geometry::register(&mut r);
    dem_bonds::register(&mut r);
    r
}

#[test]
#[ignore = "minutes: the full-size pile, timed"]
fn pile_time_per_stage() {
    let reg = registry();
    let mut m = match std::env::var("PILE_SCENE") {
        Ok(p) => {
            // Relative to the workspace root, where the commands above run.
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
            Model::from_file(&root.join(p), &reg).unwrap()
        }
        Err(_) => straw_model::pile::default_model(&reg).unwrap(),
    };
    let threads: f64 = std::env::var("PILE_THREADS").map_or(1.0, |t| t.parse().unwrap());
    m.set("run.threads", threads).unwrap();
    m.set("output.every", 0.0).unwrap();
    let settings: Vec<String> =
        std::env::var("PILE_SET").map(|s| s.split(';').filter(|x| !x.is_empty()).map(String::from).collect()).unwrap_or_default();
    m.apply_settings(&settings).unwrap();
    let mut exp = Experiment::new(m).unwrap();
    // PILE_OUTSIDE_POOL=1: every step enters the pool from outside, as before `pile::in_pool`.
    let outside = std::env::var("PILE_OUTSIDE_POOL").is_ok_and(|v| v == "1");
    let names: Vec<String> = exp.stages().iter().map(|s| s.name.clone()).collect();
    let (started, cpu0) = (std::time::Instant::now(), cpu_seconds());
    let mut particle_steps = 0.0;
    for name in &names {
        exp.simulation_mut().reset_timings();
        let builds = exp.simulation().neighbour_search().builds;
        let (n0, s0) = (exp.simulation().particles().len(), exp.simulation().step_count());
        let (t, c) = (std::time::Instant::now(), cpu_seconds());
        if outside {
            exp.run_through(Some(name), |_, _| {}).unwrap();
        } else {
            straw_model::pile::in_pool(&mut exp, |exp| exp.run_through(Some(name), |_, _| {})).unwrap();
        }
        let (secs, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
        let sim = exp.simulation();
        let (steps, n) = (sim.step_count() - s0, sim.particles().len().max(1));
        let ps = steps as f64 * 0.5 * (n0 + n) as f64;
        particle_steps += ps;
        let tm = sim.timings();
        let ns = |s: f64| 1e9 * s / ps.max(1.0);
        println!(
            "{name:>8}: {steps} steps, {secs:.1} s ({cpu:.1} s CPU), {:.2} M particle-steps/s, {} list builds, {} contacts at the end; ns per particle-step: pairs {:.1}, neighbour {:.1}, kick+drift {:.1}, providers {:.1}, kick+check {:.1}, outside the step {:.1}",
            1e-6 * ps / secs,
            sim.neighbour_search().builds - builds,
            sim.contact_count(),
            ns(tm.pairs),
            ns(tm.neighbour),
            ns(tm.kick_drift),
            ns(tm.providers),
            ns(tm.kick_check),
            ns(secs - tm.total()),
        );
    }
    let secs = started.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    println!(
        "whole run: {secs:.1} s ({cpu:.1} s CPU), {:.2} M particle-steps/s ({:.2} M per CPU second), {} threads",
        1e-6 * particle_steps / secs,
        1e-6 * particle_steps / cpu,
        exp.simulation().threads()
    );
}
