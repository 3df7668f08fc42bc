//! `straw`: the command line of the workspace.
//!
//! `straw demo` is the quick start (a section of the stem built, crushed and reported,
//! and a small pile built and measured); `straw crush` runs the study's crush test and
//! `straw pile` / `straw sweep` its cylinder-lifting test and surface-energy sweep;
//! `straw run MODEL.toml` runs any model document through its stages (`--set`,
//! `--seed`, `--from STATE`, `--resume`); `straw params MODEL.toml` lists its tunable
//! parameters; `straw effects` lists the registered contact effects; `straw build`
//! generates the banana pseudostem (`stems/banana.toml`, see `straw_model::stem`) and
//! writes it for ParaView, as CSV and as a LAMMPS data file.

mod compare_cmd;
mod crush_cmd;
mod diagnose_cmd;
mod interrupt;
mod pile_cmd;
mod run_report;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dem_core::model::{Model, ModelRegistry};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(name = "straw", version, about = "DEM model of the banana pseudostem, and the runner of dem-core scenes")]
struct Cli {
    /// Replace the results of an earlier run in the output directory (without it, a new
    /// run into a directory that holds frames or checkpoints is refused; `--resume`
    /// continues them).
    #[arg(long, global = true)]
    force: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The quick start: build a short section of the pseudostem (section-20), crush it (load curve, bond breaks per group, report), and build and measure a small pile; VTK for ParaView and a report for each.
    Demo {
        /// Output directory (stem/, crush/, pile/ under it).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Go on after an interruption: the crush and the pile resume from their
        /// checkpoints, parts already reported are skipped.
        #[arg(long)]
        resume: bool,
    },
    /// Run a model document (scene, walls, bonds, stages) through its stages.
    Run {
        /// The model document (TOML).
        model: PathBuf,
        /// Output directory (overrides the document's output.dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Resume from the checkpoint in the output directory.
        #[arg(long)]
        resume: bool,
        /// Seed this run from a state another run of the same geometry wrote (an
        /// `after-<stage>.ckpt` or `checkpoint.ckpt`), with this document's parameters.
        #[arg(long)]
        from: Option<PathBuf>,
        /// Set a parameter: PATH=VALUE (see `straw params`); repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
        /// The global seed; a comma-separated list runs replicates into DIR/seed-N.
        #[arg(long)]
        seed: Option<String>,
        /// Worker threads (0 = all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// List a model's tunable parameters: path, value, units, bounds, probe amplitude.
    Params {
        /// The model document (TOML).
        model: PathBuf,
    },
    /// List the registered contact effects with parameters, units and bounds.
    Effects,
    /// The study's cylinder-lifting test: fill a tube, lift it, measure the pile by six radial slices.
    Pile {
        /// A pile document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/pile")]
        out: PathBuf,
        /// JKR surface energy [J/m^2] (the path contact.default.cohesion.surface_energy).
        #[arg(long)]
        surface_energy: Option<f64>,
        /// Set a parameter: PATH=VALUE; repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
        /// The global seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Resume from the checkpoint in the output directory.
        #[arg(long)]
        resume: bool,
        /// Worker threads (0 = all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// The stacking angle of any pile (particle CSV `id,x,y,z,radius` or a VTK frame), by radial slices and by three side views.
    Angle {
        /// The pile: CSV with a header, or a `.vtu` particle frame.
        #[arg(long)]
        particles: PathBuf,
        /// Output directory for the table (CSV, JSON) and the SVGs.
        #[arg(long, default_value = "out/angle")]
        out: PathBuf,
        /// Pile axis as X,Y [m] (default: found from the data).
        #[arg(long, value_delimiter = ',')]
        axis: Option<Vec<f64>>,
        /// Number of radial slices (default 6: 0, 60, ..., 300 degrees).
        #[arg(long)]
        slices: Option<usize>,
        /// Full width of each slice [m] (default: two particle diameters).
        #[arg(long)]
        slice_width: Option<f64>,
        /// Floor height [m] (default: the lowest particle bottom).
        #[arg(long)]
        floor: Option<f64>,
        /// Leave out particles farther than this from the axis [m].
        #[arg(long)]
        apron: Option<f64>,
        /// How the axis is found when not given: `top-area` (the centroid of the pile's top, lands on a cone's apex), `volume` (the centroid of the pile above its toe, for a cohesive plug with an uneven top) or `crest` (the particles near the crest).
        #[arg(long, default_value = "top-area", value_parser = ["top-area", "volume", "crest"])]
        axis_rule: String,
    },
    /// The surface-energy sweep of the study's Table 3: one fill per seed, every value branched from it.
    Sweep {
        /// A pile document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Surface energies: START:STOP:STEP or a comma list [J/m^2].
        #[arg(long, default_value = "0:0.9:0.1")]
        surface_energy: String,
        /// Replicate seeds, comma-separated.
        #[arg(long, default_value = "1")]
        seeds: String,
        /// Points run at once (default: the number of cores), one thread each.
        #[arg(long)]
        jobs: Option<usize>,
        /// Set a parameter of every point: PATH=VALUE; repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
    },
    /// A pile scene against measurements: replicate seeds in parallel (cached), error, relative error, chi2/dof against measurement and seed noise, failure map; report.md, JSON, SVGs.
    Compare {
        /// A pile or crush document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The measurement file (TOML, CSV or JSON; e.g. straw-model/data/measurements/pile-study.toml).
        #[arg(long)]
        measurements: PathBuf,
        /// Replicate seeds: a comma list or FIRST:LAST.
        #[arg(long, default_value = "1,2,3")]
        seeds: String,
        /// Runs at once (default: the number of cores), one thread each.
        #[arg(long)]
        jobs: Option<usize>,
        /// The run cache directory (shared by repeated comparisons).
        #[arg(long, default_value = "out/cache")]
        cache: PathBuf,
        /// Run every seed, reading and writing no cache.
        #[arg(long)]
        no_cache: bool,
        /// Output directory.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        /// Set a parameter of every run: PATH=VALUE; repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
    },
    /// The study's crush test: a stem section between two Q235 platens, the top one coming down; load curve, bond breaks per group, quasi-static proof.
    Crush {
        /// A crush document (default: the shipped scenes/crush.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/crush")]
        out: PathBuf,
        /// The stem's preset (`section-20`, `section-40`, `full`): the path stem.preset.
        #[arg(long)]
        preset: Option<String>,
        /// Set a parameter: PATH=VALUE (see `straw params scenes/crush.toml`); repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
        /// The global seed.
        #[arg(long)]
        seed: Option<u64>,
        /// VTK frames over the run (0: the document's output.every).
        #[arg(long, default_value_t = 30)]
        frames: u64,
        /// Also crush at half the platen speed and compare the curves (the quasi-static check).
        #[arg(long)]
        check_rate: bool,
        /// Resume from the checkpoint in the output directory.
        #[arg(long)]
        resume: bool,
        /// Worker threads (0 = all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Which missing effect explains the residual: every candidate probed with the same seeds, ranked by the part of the residual it explains beyond re-tuning, with intervals and warnings; report.md, diagnose.json.
    Diagnose {
        /// A pile or crush document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The measurement file (TOML, CSV or JSON).
        #[arg(long)]
        measurements: PathBuf,
        /// Candidates, comma-separated (default: all shipped: jkr, sjkr, rolling, friction, wall-friction, restitution, radial, bond-damping; those that do not apply to the document are skipped).
        #[arg(long, value_delimiter = ',')]
        candidates: Vec<String>,
        /// Baseline parameters whose re-tuning may absorb the residual (paths, comma-separated).
        #[arg(long, value_delimiter = ',')]
        baseline: Vec<String>,
        /// Replicate seeds: a comma list or FIRST:LAST.
        #[arg(long, default_value = "1,2,3")]
        seeds: String,
        /// Runs at once (default: the number of cores), one thread each.
        #[arg(long)]
        jobs: Option<usize>,
        /// The run cache directory.
        #[arg(long, default_value = "out/cache")]
        cache: PathBuf,
        /// Run only shard K of N of the runs into the cache, then stop (merge with `straw merge`).
        #[arg(long)]
        shard: Option<String>,
        /// Probe amplitude of a candidate or parameter: NAME=H; repeatable.
        #[arg(long = "probe")]
        probes: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out/diagnose")]
        out: PathBuf,
        /// Set a parameter of every run: PATH=VALUE; repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
        /// Run nothing: write a Slurm job array to FILE (task K runs --shard K/N into the cache) and FILE.final (the diagnosis from the cache, after the array).
        #[arg(long, value_name = "FILE")]
        emit_slurm: Option<PathBuf>,
        /// Tasks of the Slurm array (default: one per run of the plan).
        #[arg(long, requires = "emit_slurm")]
        slurm_tasks: Option<usize>,
    },
    /// Calibrate effects with the real model: bounded Brent (one) or Levenberg-Marquardt (several), seeds fixed; error before and after with seed bands.
    Calibrate {
        /// A pile or crush document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The measurement file.
        #[arg(long)]
        measurements: PathBuf,
        /// The effects to calibrate, comma-separated (candidate names or paths).
        #[arg(long, value_delimiter = ',')]
        effect: Vec<String>,
        /// Starting values, comma-separated (default: the document's).
        #[arg(long, value_delimiter = ',')]
        start: Option<Vec<f64>>,
        /// Replicate seeds (fixed for every evaluation).
        #[arg(long, default_value = "1,2,3")]
        seeds: String,
        /// Runs at once.
        #[arg(long)]
        jobs: Option<usize>,
        /// The run cache directory.
        #[arg(long, default_value = "out/cache")]
        cache: PathBuf,
        /// Probe amplitude of an effect: NAME=H; repeatable.
        #[arg(long = "probe")]
        probes: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out/calibrate")]
        out: PathBuf,
        /// Set a parameter of every run: PATH=VALUE; repeatable.
        #[arg(long = "set")]
        set: Vec<String>,
    },
    /// Synthetic measurements with a hidden effect: other seeds and time step, instrument-like noise, in the measurement format.
    Synth {
        /// A pile or crush document (default: the shipped scenes/pile.toml).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Hidden values PATH=VALUE, comma-separated (none: the null case).
        #[arg(long, value_delimiter = ',')]
        hidden: Vec<String>,
        /// Truth packing seeds.
        #[arg(long, default_value = "1001,1002,1003")]
        seeds: String,
        /// Seed of the instrument noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Instrument noise on angles [deg].
        #[arg(long, default_value_t = 1.0)]
        noise_deg: f64,
        /// Instrument noise on lengths [m].
        #[arg(long, default_value_t = 2e-4)]
        noise_length: f64,
        /// Time step of the truth runs as a factor of the document's.
        #[arg(long, default_value_t = 0.9)]
        dt_factor: f64,
        /// Particle count of the truth runs as a factor of the document's.
        #[arg(long)]
        count_factor: Option<f64>,
        /// Crush: load-cell noise per reading [N] (default 0.05).
        #[arg(long)]
        noise_load: Option<f64>,
        /// Crush: load-cell offset added to every load [N] (default 0.05).
        #[arg(long)]
        load_offset: Option<f64>,
        /// Crush: displacement noise [m] (default 5e-6).
        #[arg(long)]
        noise_displacement: Option<f64>,
        /// Runs at once.
        #[arg(long)]
        jobs: Option<usize>,
        /// The run cache directory.
        #[arg(long, default_value = "out/cache")]
        cache: PathBuf,
        /// The measurement file to write.
        #[arg(long, default_value = "out/synth/measurements.toml")]
        out: PathBuf,
    },
    /// Merge run caches (shards of a diagnosis) into one.
    Merge {
        /// The cache to merge into.
        #[arg(long)]
        cache: PathBuf,
        /// Caches to merge from; repeatable.
        #[arg(long, required = true)]
        from: Vec<PathBuf>,
    },
    /// Generate the pseudostem: print counts, bond lengths, memory and time; write VTK
    /// (+ .pvd), particles.csv, bonds.csv, a LAMMPS data file and a model document.
    Build {
        /// A preset of the stem file (`full`, `section-40`, `section-20`).
        #[arg(long, default_value = "section-20")]
        preset: String,
        /// The stem description file (default: the shipped stems/banana.toml).
        #[arg(long)]
        stem: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/stem")]
        out: PathBuf,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
}

/// Every effect and section of the workspace.
fn registry() -> ModelRegistry {
    straw_model::registry()
}

fn main() -> std::process::ExitCode {
    dem_core::memory::return_freed_arrays_to_the_system();
    interrupt::main(cli)
}

fn cli() -> Result<()> {
    let cli = Cli::parse();
    dem_core::output::lock::set_overwrite_by_default(cli.force);
    // The commands that step experiments stop cleanly on SIGINT/SIGTERM (checkpoint,
    // how to resume); the others keep the default (the process ends at once).
    if matches!(cli.command, Command::Demo { .. } | Command::Run { .. } | Command::Crush { .. } | Command::Pile { .. }) {
        interrupt::install()?;
    }
    match cli.command {
        Command::Demo { out, threads, resume } => demo(&out, threads, resume),
        Command::Run { model, out, resume, from, set, seed, threads } => {
            let mut m = Model::from_file(&model, &registry())?;
            m.apply_settings(&set)?;
            if let Some(t) = threads {
                m.set("run.threads", t as f64)?;
            }
            let out = out.or_else(|| m.scene().output.dir.clone().map(PathBuf::from)).unwrap_or_else(|| PathBuf::from("out/run"));
            let seeds: Vec<u64> = match &seed {
                Some(list) => list
                    .split(',')
                    .map(|s| s.trim().parse::<u64>().with_context(|| format!("--seed: `{s}` is not a whole number >= 0")))
                    .collect::<Result<_>>()?,
                None => Vec::new(),
            };
            if seeds.len() <= 1 {
                if let Some(&s) = seeds.first() {
                    m.set_seed(s)?;
                }
                return run_model(m, &out, resume, from.as_deref());
            }
            for s in seeds {
                let mut r = m.clone();
                r.set_seed(s)?;
                run_model(r, &out.join(format!("seed-{s}")), resume, from.as_deref())?;
            }
            Ok(())
        }
        Command::Params { model } => {
            let m = Model::from_file(&model, &registry())?;
            println!("{:<48} {:>12} {:<8} {:>24} {:>10}  meaning", "path", "value", "units", "bounds", "probe");
            for p in m.params() {
                let i = &p.info;
                println!(
                    "{:<48} {:>12.5e} {:<8} {:>24} {:>10.3e}  {}",
                    p.path,
                    p.value,
                    i.units,
                    format!("[{:e}, {:e}]", i.min, i.max),
                    p.probe_amplitude(),
                    i.doc
                );
            }
            println!("model hash: {}", m.hash());
            Ok(())
        }
        Command::Crush { scene, out, preset, set, seed, frames, check_rate, resume, threads } => {
            let mut m = straw_model::crush::model(&registry(), scene.as_deref(), &set)?;
            if let Some(p) = preset {
                m.set_value("stem.preset", toml::Value::String(p))?;
            }
            if let Some(s) = seed {
                m.set_seed(s)?;
            }
            if let Some(t) = threads {
                m.set("run.threads", t as f64)?;
            }
            crush_cmd::run(m, &out, &crush_cmd::CrushOptions { frames, check_rate, resume })
        }
        Command::Build { preset, stem, out, threads } => build_stem(&preset, stem.as_deref(), &out, threads),
        Command::Pile { scene, out, surface_energy, set, seed, resume, threads } => {
            let mut m = pile_cmd::pile_model(&registry(), scene.as_deref(), &set)?;
            if let Some(g) = surface_energy {
                m.set(straw_model::pile::SURFACE_ENERGY, g)?;
            }
            if let Some(s) = seed {
                m.set_seed(s)?;
            }
            if let Some(t) = threads {
                m.set("run.threads", t as f64)?;
            }
            pile_cmd::run_pile(m, &out, resume)
        }
        Command::Angle { particles, out, axis, slices, slice_width, floor, apron, axis_rule } => {
            use dem_analysis::stacking::AxisRule;
            let axis_rule = match axis_rule.as_str() {
                "volume" => AxisRule::Volume,
                "crest" => AxisRule::CrestParticles,
                _ => AxisRule::TopArea,
            };
            let axis = match axis.as_deref() {
                None => None,
                Some([x, y]) => Some([*x, *y]),
                Some(other) => anyhow::bail!("--axis: give X,Y (two numbers), not {other:?}"),
            };
            pile_cmd::run_angle(&particles, &out, &pile_cmd::AngleOptions { axis, slices, slice_width, floor, apron, axis_rule })
        }
        Command::Sweep { scene, out, surface_energy, seeds, jobs, set } => {
            let m = pile_cmd::pile_model(&registry(), scene.as_deref(), &set)?;
            pile_cmd::run_sweep(m, &out, &surface_energy, &seeds, jobs)
        }
        Command::Compare { scene, measurements, seeds, jobs, cache, no_cache, out, set } => {
            let m = pile_cmd::pile_model(&registry(), scene.as_deref(), &set)?;
            compare_cmd::run_compare(m, &compare_cmd::CompareArgs { measurements, seeds, jobs, cache, no_cache, out })
        }
        Command::Diagnose {
            scene,
            measurements,
            candidates,
            baseline,
            seeds,
            jobs,
            cache,
            shard,
            probes,
            out,
            set,
            emit_slurm,
            slurm_tasks,
        } => {
            let m = pile_cmd::pile_model(&registry(), scene.as_deref(), &set)?;
            let emit = emit_slurm.map(|file| diagnose_cmd::EmitSlurm { file, tasks: slurm_tasks, scene, set });
            let args = diagnose_cmd::LoopArgs { measurements, seeds, jobs, cache, out, probes };
            diagnose_cmd::run_diagnose(m, &args, &diagnose_cmd::DiagnoseArgs { candidates, baseline, shard, emit })
        }
        Command::Calibrate { scene, measurements, effect, start, seeds, jobs, cache, probes, out, set } => {
            let m = pile_cmd::pile_model(&registry(), scene.as_deref(), &set)?;
            let args = diagnose_cmd::LoopArgs { measurements, seeds, jobs, cache, out, probes };
            diagnose_cmd::run_calibrate(m, &args, &effect, start)
        }
        Command::Synth {
            scene,
            hidden,
            seeds,
            seed,
            noise_deg,
            noise_length,
            dt_factor,
            count_factor,
            noise_load,
            load_offset,
            noise_displacement,
            jobs,
            cache,
            out,
        } => {
            let m = pile_cmd::pile_model(&registry(), scene.as_deref(), &[])?;
            let crush_noise = (noise_load, load_offset, noise_displacement);
            let a = diagnose_cmd::SynthArgs {
                hidden,
                seeds,
                noise_deg,
                noise_length,
                dt_factor,
                count_factor,
                crush_noise,
                seed,
                jobs,
                cache,
                out,
            };
            diagnose_cmd::run_synth(m, &a)
        }
        Command::Merge { cache, from } => diagnose_cmd::run_merge(&cache, &from),
        Command::Effects => {
            for e in registry().effects().iter() {
                println!("{:<18} stage {:<10} {}", e.keyword, e.stage.keyword(), e.doc);
                for p in e.params {
                    println!("    {:<18} [{}] in [{}, {}]  {}", p.name, p.units, p.min, p.max, p.doc);
                }
            }
            Ok(())
        }
    }
}

fn run_model(mut model: Model, out: &Path, resume: bool, from: Option<&Path>) -> Result<()> {
    model.set_value("output.dir", toml::Value::String(out.display().to_string()))?;
    let mut exp = straw_model::experiment_of(model)?;
    let checkpoint = out.join("checkpoint.ckpt");
    if resume {
        exp.resume(&checkpoint)?;
        println!("resumed from {} at step {}", checkpoint.display(), exp.simulation().step_count());
    } else if let Some(state) = from {
        exp.branch(state)?;
        println!("seeded from {} at step {} (stage {})", state.display(), exp.simulation().step_count(), exp.state().stage + 1);
    }
    let sim = exp.simulation();
    for w in sim.warnings() {
        eprintln!("warning: {w}");
    }
    let total: u64 = exp.stages().iter().map(|s| s.steps.unwrap_or_else(|| (s.duration.unwrap_or(0.0) / sim.dt()).round() as u64)).sum();
    println!(
        "{} particles, dt = {:.3e} s (stable limit {:.3e} s: {}), stages: {}, {} threads, model {}",
        sim.particles().len(),
        sim.dt(),
        sim.time_step_limit().limit(),
        sim.time_step_limit().reason(),
        exp.stages().iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(" -> "),
        sim.threads(),
        exp.model().hash()
    );
    let bar = ProgressBar::new(total.max(1));
    bar.set_style(ProgressStyle::with_template("{msg:>10} {bar:40} {pos}/{len} steps  {per_sec}  eta {eta}").expect("valid template"));
    bar.set_position(sim.step_count());
    let summary = exp.run(|s, stage| {
        if s.step_count() % 100 == 0 {
            bar.set_message(stage.to_string());
            bar.set_position(s.step_count());
        }
    });
    bar.finish_and_clear();
    let summary = summary?;
    let (text, files) = run_report::write(&exp, &summary, out)?;
    println!("{text}");
    println!("VTK frames and index: {}", summary.pvd.map(|p| p.display().to_string()).unwrap_or_else(|| "none".into()));
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `straw demo`: the stem, its crush and a small pile, each with its report.
fn demo(out: &Path, threads: usize, resume: bool) -> Result<()> {
    let started = std::time::Instant::now();
    println!("== 1/3 the stem: section-20 of the banana pseudostem ==");
    if resume && out.join("stem").join("stem.pvd").exists() {
        println!("(--resume: {} is there)", out.join("stem").display());
    } else {
        build_stem("section-20", None, &out.join("stem"), threads)?;
    }
    println!("\n== 2/3 the crush test on it ==");
    let crush_dir = out.join("crush");
    match demo_part(&crush_dir, resume) {
        Some(part) => {
            let mut crush = straw_model::crush::default_model(&registry())?;
            crush.set("run.threads", threads as f64)?;
            crush_cmd::run(crush, &crush_dir, &crush_cmd::CrushOptions { frames: 30, check_rate: false, resume: part })?;
        }
        None => println!("(--resume: {} is done)", crush_dir.join("report.md").display()),
    }
    println!("\n== 3/3 a small pile (1,000 particles, cylinder lifting) ==");
    let pile_dir = out.join("pile");
    match demo_part(&pile_dir, resume) {
        Some(part) => {
            let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join("pile-small.toml");
            let mut pile = pile_cmd::pile_model(&registry(), Some(&small), &[])?;
            pile.set("run.threads", threads as f64)?;
            pile_cmd::run_pile(pile, &pile_dir, part)?;
        }
        None => println!("(--resume: {} is done)", pile_dir.join("report.md").display()),
    }
    println!(
        "\ndone in {:.0} s. Reports: {}/crush/report.md and {}/pile/report.md. Open {}/crush/frame.pvd, {}/pile/frame.pvd and {}/stem/stem.pvd in ParaView.",
        started.elapsed().as_secs_f64(),
        out.display(),
        out.display(),
        out.display(),
        out.display(),
        out.display()
    );
    Ok(())
}

/// How `straw demo --resume` treats one of its runs in `dir`: `None` when it is done (its
/// `report.md` is newer than its checkpoint), `Some(true)` to resume from
/// `checkpoint.ckpt`, `Some(false)` to run it from the start.
fn demo_part(dir: &Path, resume: bool) -> Option<bool> {
    if !resume {
        return Some(false);
    }
    let modified = |p: PathBuf| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    match (modified(dir.join("checkpoint.ckpt")), modified(dir.join("report.md"))) {
        (Some(c), Some(r)) if r >= c => None,
        (Some(_), _) => Some(true),
        (None, _) => Some(false),
    }
}

/// Peak resident memory of this process [bytes] (VmHWM of /proc/self/status), where
/// the system has it.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn build_stem(preset: &str, stem: Option<&Path>, out: &Path, threads: usize) -> Result<()> {
    use straw_model::stem::{self, Stem, StemSpec};
    let start = std::time::Instant::now();
    let file = stem.map(Path::to_path_buf).unwrap_or_else(StemSpec::banana_path);
    let spec = StemSpec::from_file(&file)?.preset(preset)?;
    let stem = Stem::generate(&spec)?;
    let mut scene = stem.scene()?;
    scene.run.threads = threads;
    let sim = dem_core::Simulation::from_scene(&scene, registry().effects()).context("the stem's scene")?;
    let bonds = stem.bonds(&sim)?;
    let built = start.elapsed().as_secs_f64();
    let names = &spec.types.names;
    let g = &spec.geometry;
    println!(
        "{} ({}), preset {preset}: {} axial layers, length {:.1} mm, radius {:.1} mm, particle radius {} mm",
        spec.name,
        file.display(),
        g.axial_layers,
        g.stem_length * 1e3,
        g.stem_radius * 1e3,
        g.particle_radius * 1e3
    );
    let per_type = stem.particles_per_type();
    println!("particles: {}", stem.particles.len());
    println!("  per type: {}", names.iter().zip(&per_type).map(|(t, n)| format!("{t} {n}")).collect::<Vec<_>>().join(", "));
    println!("  mean particle density {:.3} kg/m^3 (the study: 1647.259)", stem.mean_density());
    let summary = bonds.summary();
    println!("bonds: {}", bonds.len());
    for (group, n) in &summary.per_group {
        println!("  group {group}: {n}");
    }
    println!("  per type (all {} types of the table):", summary.per_type.len());
    for (t, n) in &summary.per_type {
        let never = summary.never_created.iter().find(|(name, _)| name == t).map(|(_, why)| format!("  never created: {why}"));
        println!("    {t:<8} {n:>9}{}", never.unwrap_or_default());
    }
    if summary.unbonded_pairs > 0 {
        println!("  neighbour pairs whose types the table does not list (not bonded): {}", summary.unbonded_pairs);
    }
    let records = stem::bond_records(&bonds);
    let (mut lo, mut hi, mut sum) = (f64::INFINITY, 0.0f64, 0.0);
    for b in &records {
        let (p, q) = (stem.particles[b.id_i as usize].pos, stem.particles[b.id_j as usize].pos);
        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        (lo, hi, sum) = (lo.min(d), hi.max(d), sum + d);
    }
    if !records.is_empty() {
        println!("bond length [mm]: min {:.4}, mean {:.4}, max {:.4}", lo * 1e3, sum / records.len() as f64 * 1e3, hi * 1e3);
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let vtk = stem::write_vtk(&stem, &records, out, "stem")?;
    stem::write_particles_csv(&stem, &out.join("particles.csv"))?;
    stem::write_bonds_csv(&records, &out.join("bonds.csv"))?;
    stem::write_lammps_data(&stem, &bonds, &records, &out.join("stem.data"))?;
    // The model document, with a copy of the bond table beside it.
    let table_copy = out.join("bond-table.toml");
    let table_text = std::fs::read(spec.table_path()).with_context(|| format!("cannot read {}", spec.table_path().display()))?;
    dem_core::output::write_atomic(&table_copy, &table_text)?;
    let model_written = match stem.model_toml("bond-table.toml", Stem::stable_dt(&sim, &bonds)) {
        Ok(text) => {
            dem_core::output::write_atomic(&out.join("model.toml"), text.as_bytes())?;
            true
        }
        Err(e) => {
            println!("model.toml not written: {e}");
            false
        }
    };
    let written = start.elapsed().as_secs_f64();
    println!("time: {built:.2} s to build (particles, simulation, bonds), {written:.2} s with the files written");
    match peak_rss() {
        Some(b) => println!("peak memory (VmHWM): {:.1} MiB", b as f64 / (1024.0 * 1024.0)),
        None => println!("peak memory: unknown (no /proc/self/status)"),
    }
    println!(
        "wrote {} (parts particles, bonds), particles.csv, bonds.csv, stem.data (LAMMPS){} in {}",
        vtk.pvd.display(),
        if model_written { ", model.toml (+ bond-table.toml)" } else { "" },
        out.display()
    );
    Ok(())
}
