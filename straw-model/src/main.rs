//! `straw`: the command line of the workspace.
//!
//! `straw demo` runs the default case (a pour of 2,000 spheres, VTK frames + report);
//! `straw run SCENE.toml` runs any scene; `straw effects` lists the registered
//! contact effects with their parameters, units and bounds.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dem_core::{EffectRegistry, Scene, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(name = "straw", version, about = "DEM model of the banana pseudostem, and the runner of dem-core scenes")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the default demo: 2,000 spheres poured onto a floor; writes VTK frames, a .pvd index and a report.
    Demo {
        /// Output directory.
        #[arg(long, default_value = "out/pour")]
        out: PathBuf,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Run a scene file.
    Run {
        /// The scene (TOML).
        scene: PathBuf,
        /// Output directory (overrides the scene's output.dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Resume from the checkpoint in the output directory.
        #[arg(long)]
        resume: bool,
        /// Worker threads (0 = all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// List the registered contact effects with parameters, units and bounds.
    Effects,
}

/// Every effect of the workspace, by keyword.
fn registry() -> EffectRegistry {
    let mut r = EffectRegistry::with_core();
    dem_jkr::register(&mut r);
    r
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Demo { out, threads } => {
            let mut scene = Scene::from_toml(include_str!("../scenes/pour.toml")).context("the built-in demo scene")?;
            scene.run.threads = threads;
            run_scene(scene, &out, false)
        }
        Command::Run { scene, out, resume, threads } => {
            let text = std::fs::read_to_string(&scene).with_context(|| format!("reading {}", scene.display()))?;
            let mut s = Scene::from_toml(&text).with_context(|| format!("in {}", scene.display()))?;
            if let Some(t) = threads {
                s.run.threads = t;
            }
            let out = out.or_else(|| s.output.dir.clone().map(PathBuf::from)).unwrap_or_else(|| PathBuf::from("out/run"));
            run_scene(s, &out, resume)
        }
        Command::Effects => {
            for e in registry().iter() {
                println!("{:<18} stage {:<10} {}", e.keyword, e.stage.keyword(), e.doc);
                for p in e.params {
                    println!("    {:<18} [{}] in [{}, {}]  {}", p.name, p.units, p.min, p.max, p.doc);
                }
            }
            Ok(())
        }
    }
}

fn run_scene(mut scene: Scene, out: &Path, resume: bool) -> Result<()> {
    scene.output.dir = Some(out.display().to_string());
    let mut sim = Simulation::from_scene(&scene, &registry())?;
    let checkpoint = out.join("checkpoint.json");
    if resume {
        sim.restore_checkpoint(&checkpoint)?;
        println!("resumed from {} at step {}", checkpoint.display(), sim.step_count());
    }
    let total = sim.scheduled_steps();
    println!(
        "{} particles, dt = {:e} s (stable limit {:e} s: {}), {} steps, {} threads",
        sim.particles().len(),
        sim.dt(),
        sim.time_step_limit().limit(),
        sim.time_step_limit().reason(),
        total,
        sim.threads()
    );
    let bar = ProgressBar::new(total);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}").expect("valid template"));
    bar.set_position(sim.step_count());
    let summary = sim.run(|s| {
        if s.step_count() % 100 == 0 {
            bar.set_position(s.step_count());
        }
    });
    bar.finish_and_clear();
    let summary = summary?;
    let report = out.join("report.md");
    let e = summary.energy;
    let text = format!(
        "# Run report\n\n| quantity | value |\n|---|---|\n| particles | {} |\n| steps (this run) | {} |\n| simulated time | {:.6} s |\n| time step | {:e} s |\n| wall time | {:.2} s |\n| throughput | {:.3e} particle-steps/s |\n| neighbour-list builds | {} |\n| contacts per particle | {:.2} |\n\n## Energy budget [J]\n\nAt the end of the run:\n\n```\n{}\n```\n\nThe total (kinetic + potential + stored + dissipated - work in) was {:.6e} J at the start: it changed by {:.3e} of itself: the time-integration error, second order in the time step (halving `run.dt` cuts it about four times; `tests/tests/energy_budget.rs`).\n\nFrames: `{}` (open in ParaView).\n",
        sim.particles().len(),
        summary.steps,
        summary.time,
        sim.dt(),
        summary.seconds,
        summary.particle_steps_per_second,
        summary.neighbour_builds,
        2.0 * sim.contact_count() as f64 / sim.particles().len().max(1) as f64,
        e,
        summary.energy_start.total(),
        (e.total() - summary.energy_start.total()) / summary.energy_start.total().abs().max(f64::MIN_POSITIVE),
        summary.pvd.as_ref().map(|p| p.display().to_string()).unwrap_or_default()
    );
    dem_core::output::write_atomic(&report, text.as_bytes())?;
    println!("{text}");
    println!("VTK frames and index: {}", summary.pvd.map(|p| p.display().to_string()).unwrap_or_else(|| "none".into()));
    println!("report: {}", report.display());
    Ok(())
}
