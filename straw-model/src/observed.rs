//! One run of either experiment as named observables: the step from a model document to
//! the values the missing-effect loop compares (`straw compare`, `straw diagnose`,
//! `straw calibrate`, `straw synth`), shared by the pile and the crush so that the
//! plan, the runs, the cache, the layout and the flattening exist once.
//!
//! - **The experiment** ([`ExperimentKind::of`]) is read from the document: a document
//!   with a `[[record]]` named `crush` (what [`crate::crush::analyse`] reads: the
//!   platen's travel and load, the breaks per group) is a crush, any other a pile (the
//!   cylinder-lifting test, measured from its particles at the end). The document
//!   decides because it is what can be run; the measurement file's experiment name is
//!   only checked against it ([`ExperimentKind::check_measured`]: `cylinder_lift` for
//!   piles, `crush` for crushes; a set of the other kind's name is an error naming both,
//!   any other name is taken as it is).
//! - **The run** ([`Measure::run`]): a pile is measured by
//!   [`dem_analysis::pile_observables`], a crush by
//!   [`dem_analysis::crush_observables`] from its `crush` record ([`crate::crush::analyse`]:
//!   load curve, first break per group).
//! - **The cache key** ([`Measure::key`]): `<model hash>-<version>-<hash of the
//!   measurement settings>`, the model hash covering the document after defaults with
//!   its seed, the files it references, the registered effects and the code version;
//!   the version names what a cached entry holds (`pile-observables-v1`,
//!   `crush-observables-v1`), so entries of one experiment never read as the other's.
//!
//! ```no_run
//! use straw_model::observed::{ExperimentKind, Measure};
//! let path = std::path::Path::new("straw-model/scenes/crush-diag.toml");
//! let model = dem_core::model::Model::from_file(path, &straw_model::registry()).unwrap();
//! assert_eq!(ExperimentKind::of(&model), ExperimentKind::Crush);
//! let crush = straw_model::observed::crush_config(&model);
//! let pile = Default::default();
//! let run = Measure::choose(&model, &pile, &crush).run(&model).unwrap();
//! println!("peak load {} N", run.get("load.peak").unwrap());
//! ```

use dem_analysis::MeasurementSet;
use dem_analysis::crush_observables::{self, CrushObservableConfig, CrushObservables, FirstBreak};
use dem_analysis::measurement::Observable;
use dem_analysis::pile_observables::{self, PileObservableConfig, PileObservables};
use dem_analysis::replicates::{ObservableValue, ReplicateStat};
use dem_core::cache::RunCache;
use dem_core::model::{Experiment, Model, fnv1a};
use dem_core::{ConfigError, RunError};
use serde::{Deserialize, Serialize};

use crate::compare::{PileRun, run_key, run_pile_observables};

/// The experiment name of the crush test in measurement files.
pub const CRUSH_EXPERIMENT: &str = "crush";

/// What a cached crush run holds; the version is part of the key.
pub const CRUSH_OBSERVABLES_VERSION: &str = "crush-observables-v1";

/// The two experiments of the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExperimentKind {
    /// The cylinder-lifting test (a pile measured at the end).
    Pile,
    /// The crush test (a `[[record]]` named `crush`).
    Crush,
}

impl ExperimentKind {
    /// The kind of `model`: a crush when it has a `[[record]]` named
    /// [`crate::crush::RECORD`], else a pile.
    pub fn of(model: &Model) -> Self {
        if model.scene().record.iter().any(|r| r.name == crate::crush::RECORD) { ExperimentKind::Crush } else { ExperimentKind::Pile }
    }

    /// The experiment name measurement files use (`cylinder_lift`, `crush`).
    pub fn measurement_name(self) -> &'static str {
        match self {
            ExperimentKind::Pile => crate::compare::EXPERIMENT,
            ExperimentKind::Crush => CRUSH_EXPERIMENT,
        }
    }

    /// `pile` or `crush`.
    pub fn word(self) -> &'static str {
        match self {
            ExperimentKind::Pile => "pile",
            ExperimentKind::Crush => "crush",
        }
    }

    /// Errors when every experiment of `measured` bears the other kind's name (a crush
    /// measured against a pile document, or the reverse), naming both.
    pub fn check_measured(self, measured: &MeasurementSet, file: &str) -> anyhow::Result<()> {
        let other = match self {
            ExperimentKind::Pile => ExperimentKind::Crush,
            ExperimentKind::Crush => ExperimentKind::Pile,
        };
        if !measured.experiments.is_empty() && measured.experiments.iter().all(|e| e.name == other.measurement_name()) {
            anyhow::bail!(
                "the measurements are of experiment `{}` (a {}) but {file} is a {} document ({}); give a {} document (`--scene`) or measurements of `{}`",
                other.measurement_name(),
                other.word(),
                self.word(),
                match self {
                    ExperimentKind::Crush => "it has a [[record]] named `crush`",
                    ExperimentKind::Pile => "it has no [[record]] named `crush`",
                },
                other.word(),
                self.measurement_name()
            );
        }
        Ok(())
    }
}

/// The crush observables' settings for `model`: the control points every tenth of
/// the platen's travel (`stage.crush.until.0.above`: the stage ends on the first step
/// past it, so every crush reaches it), rounded to whole micrometres; the default
/// settings when the document gives no travel.
pub fn crush_config(model: &Model) -> CrushObservableConfig {
    let mut c = CrushObservableConfig::default();
    if let Ok(t) = model.get("stage.crush.until.0.above")
        && t.is_finite()
        && t > 0.0
    {
        c.control_points = (1..=10).map(|k| (t * k as f64 / 10.0 * 1e6).round() / 1e6).collect();
    }
    c
}

/// What the cache keeps of one crush run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrushObserved {
    /// The observables.
    pub observables: CrushObservables,
    /// Every bond broken by the end.
    pub broken: u64,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// The model hash of the run (with its seed).
    pub model_hash: String,
}

/// One run's observables, of either experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "experiment", rename_all = "lowercase")]
pub enum Observed {
    /// A pile.
    Pile(PileRun),
    /// A crush.
    Crush(CrushObserved),
}

impl Observed {
    /// The named values, in their fixed order.
    pub fn values(&self) -> &[ObservableValue] {
        match self {
            Observed::Pile(p) => &p.observables.values,
            Observed::Crush(c) => &c.observables.values,
        }
    }

    /// The value named `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values().iter().find(|v| v.name == name).map(|v| v.value)
    }

    /// Wall-clock seconds of the run.
    pub fn seconds(&self) -> f64 {
        match self {
            Observed::Pile(p) => p.seconds,
            Observed::Crush(c) => c.seconds,
        }
    }

    /// The pile, if it is one.
    pub fn pile(&self) -> Option<&PileRun> {
        match self {
            Observed::Pile(p) => Some(p),
            Observed::Crush(_) => None,
        }
    }

    /// The crush, if it is one.
    pub fn crush(&self) -> Option<&CrushObserved> {
        match self {
            Observed::Crush(c) => Some(c),
            Observed::Pile(_) => None,
        }
    }

    /// The value a progress line shows: `angle.mean` for a pile, `load.peak` for a
    /// crush, as `(name, value, unit)`.
    pub fn headline(&self) -> (&'static str, f64, &'static str) {
        match self {
            Observed::Pile(_) => ("angle.mean", self.get("angle.mean").unwrap_or(f64::NAN), "deg"),
            Observed::Crush(_) => ("load.peak", self.get("load.peak").unwrap_or(f64::NAN), "N"),
        }
    }

    /// Every value as a scalar observable without uncertainty (one run).
    pub fn observables(&self) -> Vec<Observable> {
        match self {
            Observed::Pile(p) => p.observables.observables(),
            Observed::Crush(c) => c.observables.observables(),
        }
    }

    /// The grouped views for plots from per-name `(value, uncertainty)`
    /// ([`PileObservables::grouped`], [`CrushObservables::grouped`]).
    pub fn grouped(&self, stat: impl Fn(&str) -> Option<(f64, f64)>) -> Vec<Observable> {
        match self {
            Observed::Pile(p) => p.observables.grouped(stat),
            Observed::Crush(c) => c.observables.grouped(stat),
        }
    }

    /// Whether the grouped view `group` holds the scalar `name` (`angle.slices` holds
    /// `angle.slice.<k>`, `pile.profile` holds `pile.profile.r<mm>`, `load.curve` holds
    /// `load.curve.d<mm>`), or `group` is `name` itself.
    pub fn covers(group: &str, name: &str) -> bool {
        group == name
            || (group == "angle.slices" && name.starts_with("angle.slice."))
            || (group == "pile.profile" && name.starts_with("pile.profile."))
            || (group == "load.curve" && name.starts_with("load.curve."))
    }
}

/// The simulated side of a comparison from replicate runs (all of one experiment):
/// every named scalar as its seed mean with its standard error, then the grouped views.
pub fn replicate_observables(runs: &[&Observed], stats: &[ReplicateStat]) -> Vec<Observable> {
    let piles: Vec<PileObservables> = runs.iter().filter_map(|r| r.pile().map(|p| p.observables.clone())).collect();
    let crushes: Vec<CrushObservables> = runs.iter().filter_map(|r| r.crush().map(|c| c.observables.clone())).collect();
    if !crushes.is_empty() {
        crush_observables::replicate_observables(&crushes, stats)
    } else {
        pile_observables::replicate_observables(&piles, stats)
    }
}

/// How one run of a document is measured: the pile's or the crush's settings.
#[derive(Clone, Copy, Debug)]
pub enum Measure<'a> {
    /// A pile, measured with these settings.
    Pile(&'a PileObservableConfig),
    /// A crush, measured with these settings.
    Crush(&'a CrushObservableConfig),
}

impl<'a> Measure<'a> {
    /// The settings for `model`'s kind ([`ExperimentKind::of`]).
    pub fn choose(model: &Model, pile: &'a PileObservableConfig, crush: &'a CrushObservableConfig) -> Self {
        match ExperimentKind::of(model) {
            ExperimentKind::Pile => Measure::Pile(pile),
            ExperimentKind::Crush => Measure::Crush(crush),
        }
    }

    /// The experiment measured.
    pub fn kind(&self) -> ExperimentKind {
        match self {
            Measure::Pile(_) => ExperimentKind::Pile,
            Measure::Crush(_) => ExperimentKind::Crush,
        }
    }

    /// The run-cache key of `model` (seed included) measured so; see the
    /// [module docs](self). A pile's is [`crate::compare::run_key`].
    pub fn key(&self, model: &Model) -> String {
        match self {
            Measure::Pile(c) => run_key(model, c),
            Measure::Crush(c) => {
                let text = serde_json::to_string(c).unwrap_or_default();
                let h = fnv1a(0xcbf2_9ce4_8422_2325, text.as_bytes());
                RunCache::run_key(&model.hash(), &format!("{CRUSH_OBSERVABLES_VERSION}-{h:016x}"))
            }
        }
    }

    /// Runs `model` (all its stages) and measures it. The model is run as given (set
    /// `run.threads` before for a replicate in a pool).
    pub fn run(&self, model: &Model) -> Result<Observed, RunError> {
        match self {
            Measure::Pile(c) => run_pile_observables(model, c).map(Observed::Pile),
            Measure::Crush(c) => run_crush_observables(model, c).map(Observed::Crush),
        }
    }

    /// The cached run under `key`, if any (read as this experiment's entry).
    pub fn cached(&self, cache: &RunCache, key: &str) -> Option<Observed> {
        match self {
            Measure::Pile(_) => cache.get::<PileRun>(key).map(Observed::Pile),
            Measure::Crush(_) => cache.get::<CrushObserved>(key).map(Observed::Crush),
        }
    }
}

/// Keeps in `cache` the failure of `key`'s run when running it again would repeat it
/// (unstable, a refused configuration: the runs are deterministic); an interrupted run
/// or an output error is not kept. `note` gets a line if it cannot be written.
pub fn keep_failure(cache: Option<&RunCache>, key: &str, e: &RunError, note: &(dyn Fn(&str) + Sync)) {
    if let Some(c) = cache
        && matches!(e, RunError::Unstable { .. } | RunError::Config(_))
        && let Err(w) = c.put_failure(key, &e.to_string())
    {
        note(&format!("could not keep the failure of {key} in the run cache: {w}"));
    }
}

/// Stores `run` under `key` (the entry holds the experiment's own run type).
pub fn put(cache: &RunCache, key: &str, run: &Observed) -> Result<(), dem_core::cache::CacheError> {
    match run {
        Observed::Pile(p) => cache.put(key, p),
        Observed::Crush(c) => cache.put(key, c),
    }
}

/// Runs one crush (all the document's stages) and measures its `crush` record
/// ([`crate::crush::analyse`] with `config.curve`, then
/// [`dem_analysis::crush_observables::measure`]).
pub fn run_crush_observables(model: &Model, config: &CrushObservableConfig) -> Result<CrushObserved, RunError> {
    let started = std::time::Instant::now();
    let mut exp = Experiment::new(model.clone())?;
    exp.run(|_, _| {})?;
    let series = exp.records().iter().find(|s| s.name == crate::crush::RECORD).cloned().ok_or_else(|| {
        ConfigError::invalid("record", "?", format!("a crush document needs a [[record]] named `{}`", crate::crush::RECORD))
    })?;
    let a = crate::crush::analyse(&series, &config.curve)?;
    let breaks: Vec<FirstBreak> = a
        .groups
        .iter()
        .map(|g| FirstBreak { group: g.group.clone(), displacement: g.first_break_displacement, broken: g.tension + g.shear })
        .collect();
    let observables = crush_observables::measure(&a.curve, &breaks, config)
        .map_err(|e| RunError::Config(ConfigError::invalid("crush", "observables", e.to_string())))?;
    let broken = exp.simulation().observe("bonds.broken").unwrap_or(0.0) as u64;
    Ok(CrushObserved { observables, broken, seconds: started.elapsed().as_secs_f64(), model_hash: model.hash() })
}
