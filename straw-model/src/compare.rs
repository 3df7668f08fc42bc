//! `straw compare` for pile and crush documents: the model against measurements, with
//! seed noise.
//!
//! [`compare_model`] (and its older name [`compare_pile`]) runs a document once per
//! replicate seed, `jobs` runs at a time on one thread each, measures each run's named
//! observables and compares their mean
//! over the seeds with the measurements through [`dem_analysis::compare()`]. A pile (the
//! cylinder-lifting test, `scenes/pile.toml`) is measured by
//! [`dem_analysis::pile_observables`] (the slice angles, their mean and scatter, the
//! height, the footprint radius and the radial height profile), a crush (a document
//! with a `[[record]]` named `crush`, `scenes/crush.toml`) by
//! [`dem_analysis::crush_observables`] (the load at fixed displacements, peak, initial
//! stiffness, drops, first break per bond group); [`crate::observed`] says how the
//! experiment is chosen. Per
//! observable the error, the relative error, chi^2 per degree of freedom against the
//! measurement's uncertainty plus the seed noise of the mean (`sigma^2 = sigma_m^2 +
//! s^2 / R`), and the failure map.
//!
//! Every run's observables go into a [`RunCache`] under the key
//! `<model hash>-pile-observables-v1-<config>` (`crush-observables-v1` for a crush): the
//! model hash
//! ([`Model::hash`]) covers the document after defaults with its seed, the files it
//! references, the registered effects and the code version; the suffix hashes the
//! measurement settings. A repeated comparison re-runs nothing; an interrupted one loses
//! only the runs in flight.
//!
//! ```no_run
//! use straw_model::compare::{CompareSettings, compare_pile, registry};
//! let model = straw_model::pile::default_model(&registry()).unwrap();
//! let measured = dem_analysis::MeasurementSet::read("straw-model/data/measurements/pile-study.toml".as_ref()).unwrap();
//! let settings = CompareSettings { seeds: vec![1, 2, 3], ..CompareSettings::for_model(&model) };
//! let outcome = compare_pile(&model, &measured, &settings, &|line| println!("{line}")).unwrap();
//! print!("{}", outcome.summary());
//! ```

use dem_analysis::diagnose::num;
use dem_core::jobs::parallel;
use std::path::{Path, PathBuf};

use dem_analysis::crush_observables::CrushObservableConfig;
use dem_analysis::pile_observables::{self, PileObservableConfig, PileObservables};
use dem_analysis::replicates::{ReplicateStat, replicate_stats};

use crate::observed::{ExperimentKind, Measure, Observed};
use dem_analysis::{ComparisonReport, MeasurementSet};
use dem_core::cache::RunCache;
use dem_core::model::{Experiment, Model, ModelRegistry, fnv1a};
use dem_core::{ConfigError, RunError};
use serde::{Deserialize, Serialize};

/// The experiment name of the cylinder-lifting test in measurement files.
pub const EXPERIMENT: &str = "cylinder_lift";

/// What a cached pile run holds; the version is part of the key.
pub const OBSERVABLES_VERSION: &str = "pile-observables-v1";

/// The workspace's registry ([`crate::registry`]), the one the `straw` command uses, so
/// that a document has one run key however it is run.
pub fn registry() -> ModelRegistry {
    crate::registry()
}

/// How to compare.
#[derive(Clone, Debug)]
pub struct CompareSettings {
    /// Replicate seeds (the document's `seed` replaced by each).
    pub seeds: Vec<u64>,
    /// Runs at once, one thread each.
    pub jobs: usize,
    /// The run cache directory (`None`: no cache, every run is done).
    pub cache_dir: Option<PathBuf>,
    /// The experiment name the measurements use (when they hold one experiment only,
    /// its name is used whatever this says).
    pub experiment: String,
    /// How the piles are measured.
    pub observables: PileObservableConfig,
    /// How the crushes are measured (used when the document is a crush).
    pub crush: CrushObservableConfig,
    /// Thresholds of the comparison.
    pub options: dem_analysis::CompareOptions,
}

impl CompareSettings {
    /// Seeds 1, 2, 3, all cores, no cache, the pile measured about the document's
    /// tube axis from its plate ([`crate::pile::stacking_config`]), a crush at every
    /// tenth of its platen travel ([`crate::observed::crush_config`]), the experiment
    /// named as measurement files name the document's kind.
    pub fn for_model(model: &Model) -> Self {
        let kind = ExperimentKind::of(model);
        let observables = match kind {
            ExperimentKind::Pile => PileObservableConfig { stacking: crate::pile::stacking_config(model).slices, ..Default::default() },
            ExperimentKind::Crush => PileObservableConfig::default(),
        };
        CompareSettings {
            seeds: vec![1, 2, 3],
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cache_dir: None,
            experiment: kind.measurement_name().into(),
            observables,
            crush: crate::observed::crush_config(model),
            options: dem_analysis::CompareOptions::default(),
        }
    }

    /// How a run of `model` is measured (the pile's or the crush's settings).
    pub fn measure(&self, model: &Model) -> Measure<'_> {
        Measure::choose(model, &self.observables, &self.crush)
    }
}

/// What the cache keeps of one pile run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PileRun {
    /// The observables.
    pub observables: PileObservables,
    /// Particles removed (apron cut, domain).
    pub removed: u64,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// The model hash of the run (with its seed).
    pub model_hash: String,
}

/// One replicate of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// Its run-cache key.
    pub key: String,
    /// True when the result came from the cache (nothing was run).
    pub cached: bool,
    /// The run, when it succeeded.
    pub run: Option<Observed>,
    /// Why it failed, if it did.
    pub error: Option<String>,
}

/// A finished comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareOutcome {
    /// The document compared (its name).
    pub scene: String,
    /// The experiment run (pile or crush).
    pub kind: ExperimentKind,
    /// The base model's hash (before the seeds are set).
    pub model_hash: String,
    /// The experiment name used.
    pub experiment: String,
    /// One entry per seed, in seed order.
    pub runs: Vec<SeedRun>,
    /// Runs done by this call.
    pub runs_done: usize,
    /// Runs read from the cache.
    pub cache_hits: usize,
    /// The cache directory, if any.
    pub cache_dir: Option<PathBuf>,
    /// Cache entries that could not be used (and were run again).
    pub cache_problems: Vec<String>,
    /// Per observable over the successful seeds: values, mean, seed spread.
    pub stats: Vec<ReplicateStat>,
    /// The simulated side (means with standard errors, and the grouped views).
    pub simulated: MeasurementSet,
    /// The comparison.
    pub report: ComparisonReport,
    /// Wall-clock seconds of the whole call.
    pub seconds: f64,
}

/// The run-cache key of `model` (seed included) measured with `config`.
pub fn run_key(model: &Model, config: &PileObservableConfig) -> String {
    let text = serde_json::to_string(config).unwrap_or_default();
    let h = fnv1a(0xcbf2_9ce4_8422_2325, text.as_bytes());
    RunCache::run_key(&model.hash(), &format!("{OBSERVABLES_VERSION}-{h:016x}"))
}

/// Runs one pile (all the document's stages) and measures its observables. The model is
/// run as given (set `run.threads` before for a replicate in a pool).
pub fn run_pile_observables(model: &Model, config: &PileObservableConfig) -> Result<PileRun, RunError> {
    let started = std::time::Instant::now();
    let mut exp = Experiment::new(model.clone())?;
    exp.run(|_, _| {})?;
    let sim = exp.simulation();
    let pile = sim.particles().snapshot(sim.time());
    let observables = pile_observables::measure(&pile, config)
        .map_err(|e| RunError::Config(ConfigError::invalid("pile", "observables", e.to_string())))?;
    Ok(PileRun { observables, removed: sim.removed_count(), seconds: started.elapsed().as_secs_f64(), model_hash: model.hash() })
}

/// The model of one replicate: `seed`, one thread, no frames (an output directory of
/// the document is moved under `runs_dir/seed-<seed>` so parallel runs do not share it;
/// neither changes the hash).
pub fn replicate_model(base: &Model, seed: u64, runs_dir: Option<&Path>) -> Result<Model, ConfigError> {
    let mut m = base.clone();
    m.set_seed(seed)?;
    m.set("run.threads", 1.0)?;
    if m.scene().output.dir.is_some() {
        let dir =
            runs_dir.map(|d| d.join(format!("seed-{seed}"))).unwrap_or_else(|| PathBuf::from(format!("out/compare/runs/seed-{seed}")));
        m.set_value("output.dir", toml::Value::String(dir.display().to_string()))?;
        m.set("output.every", 0.0)?;
    }
    Ok(m)
}

/// [`compare_model`] under its first name (it compares crush documents too).
pub fn compare_pile(
    base: &Model,
    measured: &MeasurementSet,
    settings: &CompareSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<CompareOutcome> {
    compare_model(base, measured, settings, note)
}

/// Runs (or reads from the cache) every seed and compares the mean observables with
/// `measured`; see the [module docs](self). `note` receives one line per finished run.
/// Errors when no seed gives a result, the measurements are of the other experiment,
/// or the comparison itself fails (an observable of another shape than measured); a
/// failed seed is recorded and the others go on.
pub fn compare_model(
    base: &Model,
    measured: &MeasurementSet,
    settings: &CompareSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<CompareOutcome> {
    anyhow::ensure!(!settings.seeds.is_empty(), "no seed given: give at least one replicate seed");
    let measure = settings.measure(base);
    let kind = measure.kind();
    kind.check_measured(measured, base.file())?;
    let started = std::time::Instant::now();
    let cache = settings.cache_dir.as_ref().map(RunCache::open).transpose()?;
    let runs_dir = settings.cache_dir.as_ref().map(|d| d.join("runs"));
    let models: Vec<Model> =
        settings.seeds.iter().map(|&s| replicate_model(base, s, runs_dir.as_deref())).collect::<Result<_, ConfigError>>()?;
    let total = models.len();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let runs: Vec<SeedRun> = parallel(models.len(), settings.jobs, |k| {
        let (m, seed) = (&models[k], settings.seeds[k]);
        let key = measure.key(m);
        let mut run = SeedRun { seed, key: key.clone(), cached: false, run: None, error: None };
        if let Some(hit) = cache.as_ref().and_then(|c| measure.cached(c, &key)) {
            run.cached = true;
            run.run = Some(hit);
        } else if let Some(failed) = cache.as_ref().and_then(|c| c.failure(&key)) {
            run.cached = true;
            run.error = Some(format!("{failed} (failed before: the failure is in the run cache)"));
        } else {
            match measure.run(m) {
                Ok(r) => {
                    if let Some(c) = &cache
                        && let Err(e) = crate::observed::put(c, &key, &r)
                    {
                        note(&format!("seed {seed}: could not store the run in the cache: {e}"));
                    }
                    run.run = Some(r);
                }
                Err(e) => {
                    crate::observed::keep_failure(cache.as_ref(), &key, &e, note);
                    run.error = Some(e.to_string())
                }
            }
        }
        let done = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        note(&format!(
            "[{done}/{total}] seed {seed}: {}",
            match (&run.run, &run.error) {
                (Some(r), _) => {
                    let (name, v, unit) = r.headline();
                    format!("{name} {v:.2} {unit}{}", if run.cached { " (cache)".to_string() } else { format!(" ({:.1} s)", r.seconds()) })
                }
                (None, Some(e)) => format!("failed: {e}"),
                _ => "no result".into(),
            }
        ));
        run
    });
    let ok: Vec<&Observed> = runs.iter().filter_map(|r| r.run.as_ref()).collect();
    if ok.is_empty() {
        let why: Vec<String> = runs.iter().map(|r| format!("seed {}: {}", r.seed, r.error.as_deref().unwrap_or("?"))).collect();
        anyhow::bail!("no seed gave a {} to compare: {}", kind.word(), why.join("; "));
    }
    let values: Vec<_> = ok.iter().map(|r| r.values().to_vec()).collect();
    let stats = replicate_stats(&values);
    let experiment = match measured.experiments.as_slice() {
        [only] => only.name.clone(),
        _ => settings.experiment.clone(),
    };
    let mut simulated = MeasurementSet::single(&experiment, crate::observed::replicate_observables(&ok, &stats));
    simulated.experiments[0].source = Some(format!("{} with seeds {:?} (model hash {})", base.file(), settings.seeds, base.hash()));
    let report = dem_analysis::compare(measured, &simulated, &settings.options)?;
    Ok(CompareOutcome {
        scene: base.file().to_string(),
        kind,
        model_hash: base.hash(),
        experiment,
        runs_done: runs.iter().filter(|r| !r.cached).count(),
        cache_hits: runs.iter().filter(|r| r.cached).count(),
        runs,
        cache_dir: settings.cache_dir.clone(),
        cache_problems: cache.map(|c| c.problems()).unwrap_or_default(),
        stats,
        simulated,
        report,
        seconds: started.elapsed().as_secs_f64(),
    })
}

impl CompareOutcome {
    /// The seed statistics of `name`.
    pub fn stat(&self, name: &str) -> Option<&ReplicateStat> {
        self.stats.iter().find(|s| s.name == name)
    }

    /// The result first: overall chi^2/dof and the observables beyond the noise, then
    /// one line per compared observable (measured, simulated with its seed spread, error,
    /// relative error, whitened residual, verdict), then the runs.
    pub fn summary(&self) -> String {
        let r = &self.report;
        let failing: Vec<&str> = r.comparisons.iter().filter(|c| !c.failure.consistent).map(|c| c.observable.as_str()).collect();
        let mut s = format!(
            "compare: chi2/dof = {} over {} point(s); {}\n",
            r.overall.chi2_per_dof.map_or("-".into(), |c| format!("{c:.3}")),
            r.overall.points,
            if failing.is_empty() {
                format!(
                    "all {} observable(s) consistent with the measurement within its uncertainty and the seed noise",
                    r.comparisons.len()
                )
            } else {
                format!("{} of {} observable(s) off: {}", failing.len(), r.comparisons.len(), failing.join(", "))
            }
        );
        for c in &r.comparisons {
            let unit = c.unit.as_deref().unwrap_or("");
            if let [p] = c.points.as_slice() {
                let spread =
                    self.stat(&c.observable).map_or(String::new(), |st| format!(", seed spread {} over {} seed(s)", num(st.std), st.n));
                s.push_str(&format!(
                    "  {:<24} measured {} +- {} {unit}, simulated {} +- {} {unit}{spread}: error {} {unit} ({}), {}{}\n",
                    c.observable,
                    num(p.measured),
                    num(p.measured_uncertainty),
                    num(p.simulated),
                    num(p.simulated_uncertainty),
                    num(p.error),
                    p.relative_error_pct.map_or("-".into(), |e| format!("{e:.2} %")),
                    p.whitened_residual.map_or(String::new(), |z| format!("z = {z:.2}, ")),
                    if c.failure.consistent { "consistent" } else { "OFF" }
                ));
            } else {
                s.push_str(&format!(
                    "  {:<24} {} points: RMSE {} {unit}, relative error of the mean {}, chi2/dof {}, {}\n",
                    c.observable,
                    c.points.len(),
                    num(c.summary.rmse),
                    c.summary.relative_error_of_mean_pct.map_or("-".into(), |e| format!("{e:.2} %")),
                    c.summary.chi2_per_dof.map_or("-".into(), |v| format!("{v:.3}")),
                    if c.failure.consistent { "consistent" } else { "OFF" }
                ));
            }
        }
        if !r.unmatched_measured.is_empty() {
            s.push_str(&format!("  measured but not simulated: {}\n", r.unmatched_measured.join(", ")));
        }
        let failed = self.runs.iter().filter(|r| r.error.is_some()).count();
        s.push_str(&format!(
            "runs: {} seed(s): {} run now, {} read from the cache{}{}; {:.1} s\n",
            self.runs.len(),
            self.runs_done,
            self.cache_hits,
            self.cache_dir.as_ref().map_or(" (no cache)".into(), |d| format!(" ({})", d.display())),
            if failed > 0 { format!(", {failed} failed") } else { String::new() },
            self.seconds
        ));
        for p in &self.cache_problems {
            s.push_str(&format!("warning: {p}\n"));
        }
        s
    }

    /// Writes `report.md` (the summary, the runs and seed noise, then the comparison with
    /// its plots), `compare.json` (everything), `simulated.toml` (the simulated side in
    /// the measurement format) and, through [`ComparisonReport::write`],
    /// `comparison.md`, `comparison.json` and the overlay and residual SVG of every
    /// vector or curve observable measured. Returns the files.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let title = format!(
            "{}: model against measurements ({})",
            match self.kind {
                ExperimentKind::Pile => "Pile",
                ExperimentKind::Crush => "Crush",
            },
            self.scene
        );
        let files = self.report.write(dir, "comparison", &title)?;
        // The plots in report order: two per vector or curve comparison.
        let mut links = dem_analysis::report::PlotLinks::default();
        let mut plots = files.plots.iter().map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        for c in &self.report.comparisons {
            links.per_comparison.push(if c.shape == "scalar" { None } else { plots.next().zip(plots.next()) });
        }
        let mut md = format!("# {title}\n\n```\n{}```\n\n## Runs\n\n", self.summary());
        let (head, unit, last) = match self.kind {
            ExperimentKind::Pile => ("angle.mean", "deg", "removed"),
            ExperimentKind::Crush => ("load.peak", "N", "bonds broken"),
        };
        md.push_str(&format!(
            "Model hash `{}` (before the seeds are set); experiment `{}`.\n\n| seed | run-cache key | from the cache | seconds | {head} [{unit}] | {last} | error |\n|---|---|---|---:|---:|---:|---|\n",
            self.model_hash, self.experiment
        ));
        for r in &self.runs {
            md.push_str(&format!(
                "| {} | `{}` | {} | {} | {} | {} | {} |\n",
                r.seed,
                r.key,
                if r.cached { "yes" } else { "" },
                r.run.as_ref().map_or("-".into(), |p| format!("{:.1}", p.seconds())),
                r.run.as_ref().and_then(|p| p.get(head)).map_or("-".into(), |a| format!("{a:.3}")),
                r.run.as_ref().map_or("-".into(), |p| match p {
                    Observed::Pile(p) => p.removed.to_string(),
                    Observed::Crush(c) => c.broken.to_string(),
                }),
                r.error.as_deref().unwrap_or("")
            ));
        }
        md.push_str("\n## Seed noise\n\nPer observable over the seeds: mean, sample standard deviation (the noise of one run) and the standard error of the mean (the simulated uncertainty the comparison uses).\n\n| observable | unit | mean | seed std | std error | seeds |\n|---|---|---:|---:|---:|---:|\n");
        for s in &self.stats {
            md.push_str(&format!("| {} | {} | {} | {} | {} | {} |\n", s.name, s.unit, num(s.mean), num(s.std), num(s.std_error), s.n));
        }
        md.push('\n');
        let body = self.report.to_markdown("Comparison", Some(&links));
        md.push_str(&body.replacen("# Comparison", "## Comparison", 1).replace("\n## ", "\n### "));
        let report = dir.join("report.md");
        dem_core::output::write_atomic(&report, md.as_bytes())?;
        let json = dir.join("compare.json");
        dem_core::output::write_atomic(&json, serde_json::to_string_pretty(self)?.as_bytes())?;
        let simulated = dir.join("simulated.toml");
        self.simulated.write(&simulated)?;
        let mut out = vec![report, json, simulated, files.markdown, files.json];
        out.extend(files.plots);
        Ok(out)
    }
}
