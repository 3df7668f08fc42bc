//! `straw diagnose`, `straw calibrate`, `straw synth` and `straw merge`
//! ([`straw_model::diagnose`], [`straw_model::synth`]).

use anyhow::{Context, Result};
use dem_core::cache::RunCache;
use dem_core::model::Model;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use straw_model::diagnose::{CalibrateSettings, CandidateLibrary, DiagnoseSettings, calibrate_pile, diagnose_pile};
use straw_model::synth::{SynthSettings, synth_pile};

use crate::compare_cmd::parse_seeds;

/// Options shared by `straw diagnose` and `straw calibrate`.
pub struct LoopArgs {
    /// The measurement file.
    pub measurements: PathBuf,
    /// Replicate seeds.
    pub seeds: String,
    /// Runs at once.
    pub jobs: Option<usize>,
    /// The run cache.
    pub cache: PathBuf,
    /// Output directory.
    pub out: PathBuf,
    /// Probe amplitudes NAME=H.
    pub probes: Vec<String>,
}

/// `straw diagnose`'s own options.
pub struct DiagnoseArgs {
    /// Candidates (empty: all shipped).
    pub candidates: Vec<String>,
    /// Baseline parameters (paths).
    pub baseline: Vec<String>,
    /// `K/N`.
    pub shard: Option<String>,
    /// `--emit-slurm`: write the Slurm scripts instead of running.
    pub emit: Option<EmitSlurm>,
}

/// `straw diagnose --emit-slurm FILE [--slurm-tasks N]` ([`straw_model::slurm`]).
pub struct EmitSlurm {
    /// The array's script.
    pub file: PathBuf,
    /// Tasks (default: one per run of the plan).
    pub tasks: Option<usize>,
    /// `--scene`, as given.
    pub scene: Option<PathBuf>,
    /// `--set PATH=VALUE`, as given.
    pub set: Vec<String>,
}

/// Writes the Slurm scripts of the diagnosis `args`/`d` (`runs` in its plan): every path
/// absolute, the same arguments as this call.
fn emit_slurm(e: &EmitSlurm, args: &LoopArgs, d: &DiagnoseArgs, runs: usize) -> Result<()> {
    anyhow::ensure!(d.shard.is_none(), "--emit-slurm with --shard: the scripts give each task its shard; leave --shard out");
    let found = |what: &str, p: &std::path::Path| {
        std::fs::canonicalize(p).with_context(|| format!("{what} {}: cannot find it (the scripts need its absolute path)", p.display()))
    };
    let abs = |what: &str, p: &std::path::Path| std::path::absolute(p).with_context(|| format!("{what} {}: no absolute path", p.display()));
    let path_text = |p: PathBuf| p.to_string_lossy().into_owned();
    let mut a: Vec<String> = Vec::new();
    if let Some(scene) = &e.scene {
        a.extend(["--scene".into(), path_text(found("--scene", scene)?)]);
    }
    a.extend(["--measurements".into(), path_text(found("--measurements", &args.measurements)?)]);
    if !d.candidates.is_empty() {
        a.extend(["--candidates".into(), d.candidates.join(",")]);
    }
    if !d.baseline.is_empty() {
        a.extend(["--baseline".into(), d.baseline.join(",")]);
    }
    a.extend(["--seeds".into(), args.seeds.clone()]);
    for p in &args.probes {
        a.extend(["--probe".into(), p.clone()]);
    }
    for s in &e.set {
        a.extend(["--set".into(), s.clone()]);
    }
    let job = straw_model::slurm::SlurmDiagnosis {
        straw: std::env::current_exe().and_then(std::fs::canonicalize).context("the straw binary's path")?,
        args: a,
        cache: abs("--cache", &args.cache)?,
        out: abs("--out", &args.out)?,
        tasks: e.tasks.unwrap_or(runs),
        cpus_per_task: args.jobs.unwrap_or(1),
    };
    let (array, last) = job.write(&abs("--emit-slurm", &e.file)?)?;
    println!(
        "wrote {} (a job array of {} task(s) over the {runs} runs of the plan, {} core(s) each, into the cache {}) and {} (the diagnosis from the cache, into {})",
        array.display(),
        job.tasks,
        job.cpus_per_task,
        job.cache.display(),
        last.display(),
        job.out.display()
    );
    println!("submit: {}", straw_model::slurm::submit_command(&array, &last));
    Ok(())
}

fn parse_probes(list: &[String]) -> Result<Vec<(String, f64)>> {
    list.iter()
        .map(|s| {
            let (n, v) = s.split_once('=').with_context(|| format!("--probe {s}: write NAME=AMPLITUDE"))?;
            let v: f64 = v.trim().parse().with_context(|| format!("--probe {s}: `{v}` is not a number"))?;
            Ok((n.trim().to_string(), v))
        })
        .collect()
}

fn settings(model: &Model, args: &LoopArgs) -> Result<DiagnoseSettings> {
    let mut s = DiagnoseSettings::for_model(model);
    s.seeds = parse_seeds(&args.seeds)?;
    if let Some(j) = args.jobs {
        anyhow::ensure!(j >= 1, "--jobs {j}: give at least 1");
        s.jobs = j;
    }
    s.cache_dir = Some(args.cache.clone());
    s.probes = parse_probes(&args.probes)?;
    Ok(s)
}

fn bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs  elapsed {elapsed}  eta {eta}").expect("valid template"));
    bar
}

fn say(bar: &ProgressBar, line: &str) {
    if bar.is_hidden() {
        println!("  {line}");
    } else {
        bar.println(format!("  {line}"));
    }
}

/// `straw diagnose`.
pub fn run_diagnose(model: Model, args: &LoopArgs, d: &DiagnoseArgs) -> Result<()> {
    let measured = dem_analysis::MeasurementSet::read(&args.measurements)?;
    let mut s = settings(&model, args)?;
    s.baseline_params = d.baseline.clone();
    if let Some(sh) = &d.shard {
        let (k, n) = sh.split_once('/').with_context(|| format!("--shard {sh}: write K/N"))?;
        s.shard = Some((k.trim().parse().context("--shard K")?, n.trim().parse().context("--shard N")?));
    }
    let library = CandidateLibrary::shipped();
    let candidates = library.select(&d.candidates)?;
    // The plan's runs (candidates that do not apply to the document are left out).
    let total = straw_model::diagnose::plan(&model, &candidates, &s)?.runs.len() as u64;
    if let Some(e) = &d.emit {
        return emit_slurm(e, args, d, total as usize);
    }
    println!(
        "diagnose: {} against {}, {} candidate(s) ({}), {} baseline parameter(s), {} seed(s): {} runs{}, cache {}",
        model.file(),
        args.measurements.display(),
        candidates.len(),
        candidates.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", "),
        s.baseline_params.len(),
        s.seeds.len(),
        total,
        s.shard.map_or(String::new(), |(k, n)| format!(" (shard {k}/{n}: its share only)")),
        args.cache.display()
    );
    let pb = bar(total);
    let outcome = diagnose_pile(&model, &measured, &candidates, &s, &|line| {
        say(&pb, line);
        if line.starts_with('[') {
            pb.inc(1);
        }
    });
    pb.finish_and_clear();
    let outcome = outcome?;
    let files = outcome.write(&args.out)?;
    print!("{}", outcome.summary());
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `straw calibrate`.
pub fn run_calibrate(model: Model, args: &LoopArgs, effects: &[String], start: Option<Vec<f64>>) -> Result<()> {
    let measured = dem_analysis::MeasurementSet::read(&args.measurements)?;
    let s = settings(&model, args)?;
    let library = CandidateLibrary::shipped();
    anyhow::ensure!(!effects.is_empty(), "--effect: name one effect at least; known: {}", library.names().join(", "));
    let chosen = library.select(effects)?;
    let mut cal = CalibrateSettings::from_diagnose(&s);
    cal.start = start;
    println!(
        "calibrate: {} against {}, effect(s) {}, seeds {:?} (fixed), cache {}",
        model.file(),
        args.measurements.display(),
        chosen.iter().map(|c| format!("{} ({})", c.name, c.path)).collect::<Vec<_>>().join(", "),
        cal.seeds,
        args.cache.display()
    );
    let pb = bar((cal.max_evaluations * cal.seeds.len()) as u64);
    let outcome = calibrate_pile(&model, &measured, &chosen, &cal, &|line| {
        say(&pb, line);
        if line.starts_with('[') {
            pb.inc(1);
        }
    });
    pb.finish_and_clear();
    let outcome = outcome?;
    let files = outcome.write(&args.out)?;
    print!("{}", outcome.summary());
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `straw synth`'s options.
pub struct SynthArgs {
    /// PATH=VALUE list.
    pub hidden: Vec<String>,
    /// Truth seeds.
    pub seeds: String,
    /// Angle noise [deg].
    pub noise_deg: f64,
    /// Length noise [m].
    pub noise_length: f64,
    /// Time-step factor.
    pub dt_factor: f64,
    /// Particle-count factor.
    pub count_factor: Option<f64>,
    /// Crush: load-cell noise [N], offset [N] and displacement noise [m] (default: the
    /// settings' own).
    pub crush_noise: (Option<f64>, Option<f64>, Option<f64>),
    /// Noise seed.
    pub seed: u64,
    /// Runs at once.
    pub jobs: Option<usize>,
    /// Cache.
    pub cache: PathBuf,
    /// The measurement file to write.
    pub out: PathBuf,
}

/// `straw synth`.
pub fn run_synth(model: Model, a: &SynthArgs) -> Result<()> {
    let mut s = SynthSettings::for_model(&model);
    s.hidden = a
        .hidden
        .iter()
        .map(|h| {
            let (p, v) = h.split_once('=').with_context(|| format!("--hidden {h}: write PATH=VALUE"))?;
            Ok((p.trim().to_string(), v.trim().parse::<f64>().with_context(|| format!("--hidden {h}: `{v}` is not a number"))?))
        })
        .collect::<Result<_>>()?;
    s.seeds = parse_seeds(&a.seeds)?;
    s.noise_deg = a.noise_deg;
    s.noise_length = a.noise_length;
    s.dt_factor = a.dt_factor;
    s.count_factor = a.count_factor;
    s.noise_load = a.crush_noise.0.unwrap_or(s.noise_load);
    s.load_offset = a.crush_noise.1.unwrap_or(s.load_offset);
    s.noise_displacement = a.crush_noise.2.unwrap_or(s.noise_displacement);
    s.noise_seed = a.seed;
    if let Some(j) = a.jobs {
        s.jobs = j.max(1);
    }
    s.cache_dir = Some(a.cache.clone());
    let noise = match straw_model::observed::ExperimentKind::of(&model) {
        straw_model::observed::ExperimentKind::Pile => format!("noise {} deg / {} m", s.noise_deg, s.noise_length),
        straw_model::observed::ExperimentKind::Crush => {
            format!("load cell noise {} N, offset {} N, displacement noise {} m", s.noise_load, s.load_offset, s.noise_displacement)
        }
    };
    println!(
        "synth: {} with {} hidden, truth seeds {:?}, dt x {}, {noise}",
        model.file(),
        if s.hidden.is_empty() { "nothing".to_string() } else { a.hidden.join(", ") },
        s.seeds,
        s.dt_factor,
    );
    let (set, info) = synth_pile(&model, &s, &|l| println!("  {l}"))?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    set.write(&a.out)?;
    println!(
        "wrote {} ({} observable(s); truth model {}, seeds {:?}, dt {:e} s; {} run now)",
        a.out.display(),
        set.experiments[0].observables.len(),
        info.truth_hash,
        info.seeds_ok,
        info.dt,
        info.runs_done
    );
    Ok(())
}

/// `straw merge`.
pub fn run_merge(cache: &PathBuf, from: &[PathBuf]) -> Result<()> {
    let c = RunCache::open(cache)?;
    for f in from {
        let r = c.merge_from(f)?;
        println!(
            "merged {} into {}: {} copied, {} already present{}{}",
            f.display(),
            cache.display(),
            r.copied,
            r.present,
            if r.differing.is_empty() {
                String::new()
            } else {
                format!(", {} differing (kept ours): {}", r.differing.len(), r.differing.join(", "))
            },
            if r.unreadable.is_empty() { String::new() } else { format!(", {} unreadable", r.unreadable.len()) }
        );
    }
    Ok(())
}
