//! `straw compare`: a pile scene against measurements, replicate seeds in parallel, runs
//! cached ([`straw_model::compare`]).

use anyhow::{Context, Result};
use dem_core::model::Model;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use straw_model::compare::{CompareSettings, compare_pile};

/// Options of `straw compare` (besides the model).
pub struct CompareArgs {
    /// The measurement file (TOML, CSV or JSON).
    pub measurements: PathBuf,
    /// Replicate seeds, comma-separated.
    pub seeds: String,
    /// Runs at once (default: the number of cores).
    pub jobs: Option<usize>,
    /// The run cache directory.
    pub cache: PathBuf,
    /// No cache: run every seed.
    pub no_cache: bool,
    /// Output directory.
    pub out: PathBuf,
}

/// Parses `1,2,3` (or a range `1:5`, inclusive) into seeds.
pub fn parse_seeds(spec: &str) -> Result<Vec<u64>> {
    let num = |s: &str| s.trim().parse::<u64>().with_context(|| format!("--seeds: `{s}` is not a whole number >= 0"));
    if let Some((a, b)) = spec.split_once(':') {
        let (a, b) = (num(a)?, num(b)?);
        anyhow::ensure!(a <= b && b - a < 10_000, "--seeds {spec}: write FIRST:LAST with FIRST <= LAST (or a comma list)");
        return Ok((a..=b).collect());
    }
    let seeds: Vec<u64> = spec.split(',').map(num).collect::<Result<_>>()?;
    let mut unique = seeds.clone();
    unique.sort_unstable();
    unique.dedup();
    anyhow::ensure!(unique.len() == seeds.len(), "--seeds {spec}: a seed appears twice (replicates need distinct seeds)");
    Ok(seeds)
}

/// `straw compare`.
pub fn run_compare(model: Model, args: &CompareArgs) -> Result<()> {
    let measured = dem_analysis::MeasurementSet::read(&args.measurements)?;
    let mut settings = CompareSettings::for_model(&model);
    settings.seeds = parse_seeds(&args.seeds)?;
    if let Some(j) = args.jobs {
        anyhow::ensure!(j >= 1, "--jobs {j}: give at least 1");
        settings.jobs = j;
    }
    settings.cache_dir = (!args.no_cache).then(|| args.cache.clone());
    println!(
        "compare: {} against {} ({} observable(s)), {} seed(s), {} at a time, cache {}",
        model.file(),
        args.measurements.display(),
        measured.experiments.iter().map(|e| e.observables.len()).sum::<usize>(),
        settings.seeds.len(),
        settings.jobs.min(settings.seeds.len()),
        settings.cache_dir.as_deref().map_or("off".into(), |d: &Path| d.display().to_string())
    );
    let bar = ProgressBar::new(settings.seeds.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs  elapsed {elapsed}  eta {eta}").expect("valid template"));
    let outcome = compare_pile(&model, &measured, &settings, &|line| {
        if bar.is_hidden() {
            println!("  {line}");
        } else {
            bar.println(format!("  {line}"));
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    let outcome = outcome?;
    let files = outcome.write(&args.out)?;
    print!("{}", outcome.summary());
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
