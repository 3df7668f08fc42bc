//! `straw diagnose` and `straw calibrate` for pile and crush documents: which missing
//! effect explains the residual, and its value with the real model. The experiment is
//! the document's ([`crate::observed`]): a pile measured at its end, or a crush from its
//! `crush` record.
//!
//! - **Candidates** ([`Candidate`], [`CandidateLibrary`]): one entry each, a name, a
//!   parameter path, units, bounds, a probe amplitude and how to switch the effect on in
//!   a document where it is off. [`CandidateLibrary::shipped`] holds JKR surface energy
//!   (`jkr`), SJKR cohesion (`sjkr`), rolling resistance (`rolling`), particle-particle
//!   friction (`friction`), particle-wall friction (`wall-friction`), restitution
//!   (`restitution`), the radial gradient of bond strength (`radial`: the study's wetter,
//!   weaker centre) and bond damping (`bond-damping`). A candidate that does not apply
//!   to a document (cohesion between loose grains in a bonded stem, bonds in a pile) is
//!   left out of the plan with the reason ([`Plan::skipped`]). A new candidate is one
//!   function returning a [`Candidate`] (one file) and one [`CandidateLibrary::add`]
//!   line.
//! - **Runs** ([`plan`], [`run_plan`]): the baseline at every seed, every candidate and
//!   every baseline parameter at its probe amplitude with the same seeds (common random
//!   numbers), each run through the [`RunCache`] under its model hash, so a repeated
//!   diagnosis re-runs nothing and an interrupted one loses only the runs in flight; a
//!   shard (`k/n`) runs only every n-th run of the plan, and [`RunCache::merge_from`]
//!   collects the shards.
//! - **Diagnosis** ([`diagnose_model`], also called [`diagnose_pile`]): the runs flattened onto the measured points (each
//!   run compared with the measurements by [`dem_analysis::compare()`], so vectors and
//!   curves are matched as `straw compare` matches them) and handed to
//!   [`dem_analysis::diagnose`].
//! - **Calibration** ([`calibrate_model`], also called [`calibrate_pile`]): bounded Brent for one effect, bounded
//!   Levenberg-Marquardt for several, with the real model on seeds fixed in advance; it
//!   stops when the predicted gain is below the seed noise of chi^2.

use dem_core::jobs::parallel;
use std::path::{Path, PathBuf};

use dem_analysis::crush_observables::CrushObservableConfig;
use dem_analysis::diagnose::{DiagnoseOptions, Diagnosis, DiagnosisInput, ObservableSpec, Probe};
use dem_analysis::pile_observables::PileObservableConfig;
use dem_analysis::{CompareOptions, MeasurementSet};
use dem_core::ConfigError;
use dem_core::cache::RunCache;
use dem_core::model::Model;
use serde::Serialize;

use crate::compare::replicate_model;
use crate::observed::{ExperimentKind, Measure, Observed};

/// One candidate effect.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Short name (`jkr`, `rolling`), as `--candidates` and `--effect` take it.
    pub name: String,
    /// Its one parameter's path in the document.
    pub path: String,
    /// Units of the parameter.
    pub units: String,
    /// Physical bounds (intersected with the model's own bounds of the path).
    pub bounds: (f64, f64),
    /// Probe amplitude (a physical step that moves the observables beyond seed noise).
    pub probe: f64,
    /// What it is.
    pub doc: String,
    /// Switches the effect on (at no strength) in a document where the path is absent,
    /// e.g. adds a cohesion table; `None`: the path must exist.
    pub enable: Option<EnableFn>,
}

/// How a candidate is switched on in a document that lacks its path.
pub type EnableFn = fn(&mut Model) -> Result<(), ConfigError>;

/// A calibration's values, why it stopped, and the values' 95 % intervals.
type Fitted = (Vec<f64>, String, Vec<(f64, f64)>);

impl Candidate {
    /// A candidate whose path every document of its kind has.
    pub fn new(name: &str, path: &str, units: &str, bounds: (f64, f64), probe: f64, doc: &str) -> Self {
        Candidate { name: name.into(), path: path.into(), units: units.into(), bounds, probe, doc: doc.into(), enable: None }
    }

    /// `model` with the effect available (switched on at no strength when absent), the
    /// value now and the bounds (the candidate's within the model's).
    ///
    /// A path the document leaves at its default (`bonds.damping_ratio` of a `[bonds]`
    /// that does not name it) is there: its value is the declared parameter's
    /// ([`Model::params`]).
    pub fn prepare(&self, model: &Model) -> anyhow::Result<(Model, f64, (f64, f64))> {
        let mut m = model.clone();
        let declared = |m: &Model| m.params().into_iter().find(|p| p.path == self.path);
        if m.get(&self.path).is_err() && declared(&m).is_none() {
            match self.enable {
                Some(enable) => enable(&mut m).map_err(|e| anyhow::anyhow!("candidate {}: cannot switch it on: {e}", self.name))?,
                None => anyhow::bail!("candidate {}: the document has no `{}`", self.name, self.path),
            }
        }
        let param = declared(&m);
        let value = match m.get(&self.path) {
            Ok(v) => v,
            Err(e) => param.as_ref().map(|p| p.value).ok_or_else(|| anyhow::anyhow!("candidate {}: {e}", self.name))?,
        };
        let mut bounds = self.bounds;
        if let Some(p) = param {
            bounds = (bounds.0.max(p.info.min), bounds.1.min(p.info.max));
        }
        Ok((m, value, bounds))
    }
}

/// The candidates a diagnosis considers.
#[derive(Clone, Debug, Default)]
pub struct CandidateLibrary {
    /// In registration order.
    pub candidates: Vec<Candidate>,
}

/// Refuses a cohesion candidate on a bonded document: cohesion between loose grains
/// (moisture bridges) does not act in a bonded stem, whose contacts the bonds carry.
fn refuse_bonded(m: &Model, what: &str) -> Result<(), ConfigError> {
    if has_bonds(m) {
        return Err(ConfigError::invalid(
            "contact.default.cohesion",
            "(a document with [bonds])",
            format!("{what} is cohesion between loose grains; in a bonded body the bonds carry it (see the bonds.* candidates)"),
        ));
    }
    Ok(())
}

/// Whether `m` has a `[bonds]` section (its parameters are declared, defaults included).
fn has_bonds(m: &Model) -> bool {
    m.params().iter().any(|p| p.path == "bonds.strength_scale")
}

/// JKR cohesion (`contact.default.cohesion`, dem-jkr), added at 0 where absent.
fn enable_jkr(m: &mut Model) -> Result<(), ConfigError> {
    refuse_bonded(m, "JKR surface energy")?;
    let mut t = toml::Table::new();
    t.insert("model".into(), toml::Value::String("jkr".into()));
    t.insert("surface_energy".into(), toml::Value::Float(0.0));
    m.set_value("contact.default.cohesion", toml::Value::Table(t))
}

/// JKR surface energy, particle-particle and particle-wall (`[contact.default]`).
pub fn jkr_surface_energy() -> Candidate {
    Candidate {
        enable: Some(enable_jkr),
        ..Candidate::new(
            "jkr",
            crate::pile::SURFACE_ENERGY,
            "J/m^2",
            (0.0, 2.0),
            0.005,
            "JKR surface energy (dem-jkr): moisture cohesion between grains (0.005 J/m^2 is a Bond number near 0.3 for 1 mm straw grains)",
        )
    }
}

/// SJKR cohesion (`contact.default.cohesion`, dem-jkr's `sjkr`), added at 0 where the
/// document has no cohesion stage or holds JKR at no strength (which it replaces: one
/// cohesion law per contact); refused where JKR acts (surface energy above 0) and in a
/// bonded document.
fn enable_sjkr(m: &mut Model) -> Result<(), ConfigError> {
    refuse_bonded(m, "SJKR cohesion")?;
    if let Ok(g) = m.get(crate::pile::SURFACE_ENERGY)
        && g != 0.0
    {
        return Err(ConfigError::invalid(
            crate::pile::SURFACE_ENERGY,
            g,
            "the cohesion stage holds JKR at a surface energy above 0; one cohesion law acts per contact: set it to 0 or leave sjkr out",
        ));
    }
    let mut t = toml::Table::new();
    t.insert("model".into(), toml::Value::String("sjkr".into()));
    t.insert("cohesion_energy_density".into(), toml::Value::Float(0.0));
    m.set_value("contact.default.cohesion", toml::Value::Table(t))
}

/// The SJKR cohesion energy density's path.
pub const SJKR_ENERGY_DENSITY: &str = "contact.default.cohesion.cohesion_energy_density";

/// SJKR cohesion energy density, particle-particle and particle-wall
/// (`[contact.default]`; LIGGGHTS `cohesion sjkr`: F = -k A over the overlap lens).
pub fn sjkr_cohesion() -> Candidate {
    Candidate {
        enable: Some(enable_sjkr),
        ..Candidate::new(
            "sjkr",
            SJKR_ENERGY_DENSITY,
            "J/m^3",
            (0.0, 1e6),
            2e4,
            "SJKR cohesion (dem-jkr, LIGGGHTS sjkr): F = -k A over the overlap lens; moisture cohesion that acts only in contact (2e4 J/m^3 on 1 mm straw grains pulls about 0.3 of a grain's weight at the overlap its weight gives, 0.06 % of the radius: Hertz with the study's G and Poisson)",
        )
    }
}

/// The radial strength factor's path (dem-bonds' `[bonds.radial_scale]`).
pub const RADIAL_STRENGTH: &str = "bonds.radial_scale.strength_at_centre";

/// Adds `[bonds.radial_scale]` at factor 1 (no gradient) about the stem generator's
/// axis (the x axis through the origin, the shipped stem's radius) to a bonded document
/// that lacks it; a `[stem]` document has it already (generated from the stem file).
fn enable_radial(m: &mut Model) -> Result<(), ConfigError> {
    if !has_bonds(m) {
        return Err(ConfigError::invalid(
            "bonds",
            "(absent)",
            "the radial gradient of bond strength acts on bonds: the document has no [bonds] section",
        ));
    }
    let spec = crate::stem::StemSpec::from_file(&crate::stem::StemSpec::banana_path())
        .map_err(|e| ConfigError::invalid("bonds.radial_scale", "?", format!("the shipped stem's radius: {e}")))?;
    let mut t = toml::Table::new();
    t.insert("origin".into(), toml::Value::try_from([0.0, 0.0, 0.0]).expect("numbers"));
    t.insert("axis".into(), toml::Value::try_from([1.0, 0.0, 0.0]).expect("numbers"));
    t.insert("radius".into(), toml::Value::Float(spec.geometry.stem_radius));
    t.insert("strength_at_centre".into(), toml::Value::Float(1.0));
    t.insert("stiffness_at_centre".into(), toml::Value::Float(1.0));
    m.set_value("bonds.radial_scale", toml::Value::Table(t))
}

/// The radial gradient of bond strength: the factor on sigma_c and tau_c of a bond on
/// the stem's axis, 1 at its surface, linear between (dem-bonds' `radial_scale`; the
/// study's "the closer ... to the radial center, the water content gradually increases,
/// and the bonding force gradually decreases"). Bounded to [0.1, 1]: weaker toward the
/// centre, as the study says; probed downwards from 1.
pub fn radial_bond_strength() -> Candidate {
    Candidate {
        enable: Some(enable_radial),
        ..Candidate::new(
            "radial",
            RADIAL_STRENGTH,
            "1",
            (0.1, 1.0),
            0.2,
            "radial gradient of bond strength: the factor on the critical stresses of a bond on the stem's axis (1 at the surface; the study's moisture toward the centre)",
        )
    }
}

/// Bond damping (dem-bonds' `bonds.damping_ratio`: dashpots on the bonds' relative
/// motion); a document without `[bonds]` has no such path and skips it.
pub fn bond_damping() -> Candidate {
    Candidate::new(
        "bond-damping",
        "bonds.damping_ratio",
        "1",
        (0.0, 1.0),
        0.1,
        "bond damping ratio (dem-bonds): viscous loss in the bonds' relative motion, smoothing the load drops",
    )
}

/// Rolling resistance between grains.
pub fn rolling_resistance() -> Candidate {
    Candidate::new(
        "rolling",
        "interaction.straw.straw.rolling_friction",
        "1",
        (0.0, 0.5),
        0.1,
        "rolling friction between grains (shape: non-spherical grains roll less)",
    )
}

/// Friction between grains.
pub fn friction() -> Candidate {
    Candidate::new("friction", "interaction.straw.straw.static_friction", "1", (0.0, 1.5), 0.15, "static friction between grains")
}

/// Friction of grains on the walls (plate, tube).
pub fn wall_friction() -> Candidate {
    Candidate::new(
        "wall-friction",
        "interaction.straw.q235.static_friction",
        "1",
        (0.0, 1.5),
        0.15,
        "static friction of grains on the steel plate and tube",
    )
}

/// Restitution between grains.
pub fn restitution() -> Candidate {
    Candidate::new("restitution", "interaction.straw.straw.restitution", "1", (0.01, 1.0), 0.1, "coefficient of restitution between grains")
}

impl CandidateLibrary {
    /// The shipped candidates: for piles `jkr`, `sjkr`, `rolling`, `friction`,
    /// `wall-friction`, `restitution`; for bonded bodies (the crush) `radial` and
    /// `bond-damping`. Each document skips those that do not apply to it.
    pub fn shipped() -> Self {
        let mut l = CandidateLibrary::default();
        l.add(jkr_surface_energy());
        l.add(sjkr_cohesion());
        l.add(rolling_resistance());
        l.add(friction());
        l.add(wall_friction());
        l.add(restitution());
        l.add(radial_bond_strength());
        l.add(bond_damping());
        l
    }

    /// Registers a candidate (replacing one of the same name).
    pub fn add(&mut self, c: Candidate) {
        self.candidates.retain(|o| o.name != c.name);
        self.candidates.push(c);
    }

    /// The candidate `name` (or of path `name`).
    pub fn get(&self, name: &str) -> Option<&Candidate> {
        self.candidates.iter().find(|c| c.name == name || c.path == name)
    }

    /// The names.
    pub fn names(&self) -> Vec<&str> {
        self.candidates.iter().map(|c| c.name.as_str()).collect()
    }

    /// The candidates named in `list` (all when empty); an unknown name is an error
    /// listing the known ones.
    pub fn select(&self, list: &[String]) -> anyhow::Result<Vec<Candidate>> {
        if list.is_empty() {
            return Ok(self.candidates.clone());
        }
        list.iter()
            .map(|n| self.get(n).cloned().ok_or_else(|| anyhow::anyhow!("unknown candidate `{n}`; known: {}", self.names().join(", "))))
            .collect()
    }
}

/// How to diagnose.
#[derive(Clone, Debug)]
pub struct DiagnoseSettings {
    /// Replicate seeds (each run of the plan at every one).
    pub seeds: Vec<u64>,
    /// Runs at once, one thread each.
    pub jobs: usize,
    /// The run cache (`None`: no cache).
    pub cache_dir: Option<PathBuf>,
    /// `(k, n)`: run only runs `k-1, k-1+n, ...` of the plan (1-based k), then stop.
    pub shard: Option<(usize, usize)>,
    /// Baseline parameters whose re-tuning may absorb the residual (paths).
    pub baseline_params: Vec<String>,
    /// Probe amplitudes overriding the candidates' or parameters' (name or path, h); a
    /// negative h probes downwards (a parameter whose increase does nothing, such as
    /// the strength of bonds none of which breaks).
    pub probes: Vec<(String, f64)>,
    /// How the piles are measured.
    pub observables: PileObservableConfig,
    /// How the crushes are measured (used when the document is a crush).
    pub crush: CrushObservableConfig,
    /// Thresholds of the diagnosis.
    pub options: DiagnoseOptions,
}

impl DiagnoseSettings {
    /// Seeds 1, 2, 3, all cores, no cache, no baseline parameter, the pile or crush
    /// measured as `straw compare` measures it.
    pub fn for_model(model: &Model) -> Self {
        let c = crate::compare::CompareSettings::for_model(model);
        DiagnoseSettings {
            seeds: c.seeds,
            jobs: c.jobs,
            cache_dir: None,
            shard: None,
            baseline_params: Vec::new(),
            probes: Vec::new(),
            observables: c.observables,
            crush: c.crush,
            options: DiagnoseOptions::default(),
        }
    }

    /// How a run of `model` is measured (the pile's or the crush's settings).
    pub fn measure(&self, model: &Model) -> Measure<'_> {
        Measure::choose(model, &self.observables, &self.crush)
    }

    fn probe_of(&self, name: &str, path: &str, default: f64) -> f64 {
        self.probes.iter().find(|(n, _)| n == name || n == path).map_or(default, |p| p.1)
    }
}

/// One probed parameter of a plan.
#[derive(Clone, Debug, Serialize)]
pub struct PlannedProbe {
    /// Name (a candidate's, or the path of a baseline parameter).
    pub name: String,
    /// Path.
    pub path: String,
    /// Units.
    pub units: String,
    /// Value in the baseline.
    pub value: f64,
    /// Bounds.
    pub bounds: (f64, f64),
    /// Probe amplitude.
    pub amplitude: f64,
    /// The probed value (`value + h`, or `value - h` at the upper bound).
    pub probed: f64,
    /// Whether this is a baseline parameter (else a candidate).
    pub baseline: bool,
    /// Index of its first run in the plan (then one per seed).
    #[serde(skip)]
    pub first_run: usize,
}

/// One run of a plan.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// `baseline`, or the probe's name.
    pub what: String,
    /// The seed.
    pub seed: u64,
    /// The model (seed set, one thread).
    pub model: Model,
    /// Its run-cache key.
    pub key: String,
}

/// Every run of a diagnosis.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The runs: the baseline at every seed, then every probe at every seed.
    pub runs: Vec<PlannedRun>,
    /// The probes (baseline parameters first, then candidates).
    pub probes: Vec<PlannedProbe>,
    /// Candidates left out, with the reason.
    pub skipped: Vec<String>,
}

/// The runs of a diagnosis of `base` with `candidates`.
pub fn plan(base: &Model, candidates: &[Candidate], settings: &DiagnoseSettings) -> anyhow::Result<Plan> {
    anyhow::ensure!(!settings.seeds.is_empty(), "no seed given: give at least one replicate seed");
    let runs_dir = settings.cache_dir.as_ref().map(|d| d.join("runs"));
    let mut runs = Vec::new();
    let push = |runs: &mut Vec<PlannedRun>, what: &str, m: &Model| -> anyhow::Result<()> {
        for &s in &settings.seeds {
            let model = replicate_model(m, s, runs_dir.as_deref())?;
            let key = settings.measure(&model).key(&model);
            runs.push(PlannedRun { what: what.into(), seed: s, model, key });
        }
        Ok(())
    };
    push(&mut runs, "baseline", base)?;
    let mut probes = Vec::new();
    let mut skipped = Vec::new();
    let params = base.params();
    let mut todo: Vec<(Candidate, bool)> = Vec::new();
    for path in &settings.baseline_params {
        let p = params
            .iter()
            .find(|p| &p.path == path)
            .ok_or_else(|| anyhow::anyhow!("baseline parameter `{path}` is not a parameter of {} (see `straw params`)", base.file()))?;
        anyhow::ensure!(
            !candidates.iter().any(|c| &c.path == path),
            "`{path}` is both a baseline parameter and a candidate: leave it out of one of --baseline and --candidates"
        );
        todo.push((Candidate::new(path, path, p.info.units, (p.info.min, p.info.max), p.probe_amplitude(), p.info.doc), true));
    }
    todo.extend(candidates.iter().map(|c| (c.clone(), false)));
    for (c, baseline) in todo {
        let (model, value, bounds) = match c.prepare(base) {
            Ok(x) => x,
            Err(e) => {
                skipped.push(e.to_string());
                continue;
            }
        };
        let given = settings.probe_of(&c.name, &c.path, c.probe);
        anyhow::ensure!(
            given != 0.0 && given.is_finite(),
            "probe amplitude of {}: {given} is not a number other than 0 (a negative one probes downwards)",
            c.name
        );
        let h = given.abs();
        // Upwards unless that leaves the bounds, or the amplitude given is negative.
        let probed = if given > 0.0 && value + h <= bounds.1 { value + h } else { value - h };
        if probed < bounds.0 {
            skipped.push(format!("candidate {}: no room to probe by {h} within [{}, {}]", c.name, bounds.0, bounds.1));
            continue;
        }
        let mut m = model;
        m.set(&c.path, probed).map_err(|e| anyhow::anyhow!("candidate {}: {e}", c.name))?;
        let first_run = runs.len();
        push(&mut runs, &c.name, &m)?;
        probes.push(PlannedProbe {
            name: c.name.clone(),
            path: c.path.clone(),
            units: c.units.clone(),
            value,
            bounds,
            amplitude: h,
            probed,
            baseline,
            first_run,
        });
    }
    Ok(Plan { runs, probes, skipped })
}

/// A run's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct RunOutcome {
    /// The run, when it succeeded (or came from the cache).
    pub run: Option<Observed>,
    /// From the cache.
    pub cached: bool,
    /// Not run (another shard's, or failed): why.
    pub error: Option<String>,
}

/// Runs (or reads) the runs of `runs` whose index `select` accepts, `jobs` at a time,
/// through the cache, each measured as `measure` says (the pile's or the crush's
/// settings: [`DiagnoseSettings::measure`]); the others are looked up in the cache
/// only. `note` gets a line per finished run.
pub fn run_plan(
    runs: &[PlannedRun],
    jobs: usize,
    cache_dir: Option<&Path>,
    select: &(dyn Fn(usize) -> bool + Sync),
    measure: Measure<'_>,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<Vec<RunOutcome>> {
    let cache = cache_dir.map(RunCache::open).transpose()?;
    let total = runs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let out = parallel(runs.len(), jobs, |k| {
        let r = &runs[k];
        let mut o = RunOutcome { run: None, cached: false, error: None };
        if let Some(hit) = cache.as_ref().and_then(|c| measure.cached(c, &r.key)) {
            o.run = Some(hit);
            o.cached = true;
            return o;
        }
        if let Some(failed) = cache.as_ref().and_then(|c| c.failure(&r.key)) {
            o.error = Some(format!("{failed} (failed before: the failure is in the run cache)"));
            o.cached = true;
            return o;
        }
        if !select(k) {
            o.error = Some("not run here (another shard's)".into());
            return o;
        }
        match measure.run(&r.model) {
            Ok(p) => {
                if let Some(c) = &cache
                    && let Err(e) = crate::observed::put(c, &r.key, &p)
                {
                    note(&format!("{} seed {}: could not store the run: {e}", r.what, r.seed));
                }
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                note(&format!("[{n} run now of {total}] {} seed {}: {:.1} s", r.what, r.seed, p.seconds()));
                o.run = Some(p);
            }
            Err(e) => {
                note(&format!("{} seed {}: failed: {e}", r.what, r.seed));
                crate::observed::keep_failure(cache.as_ref(), &r.key, &e, note);
                o.error = Some(e.to_string());
            }
        }
        o
    });
    Ok(out)
}

/// The measured points and the computed observables, in a fixed order: every measured
/// point (`observable` for a scalar, `observable[label]` for vectors and curves) as a
/// measured observable, then every scalar of the runs that no measured observable covers
/// as a computed one.
#[derive(Clone, Debug, Serialize)]
pub struct Layout {
    /// The observables.
    pub specs: Vec<ObservableSpec>,
    /// For each measured point: (experiment, observable, label).
    pub points: Vec<(String, String, String)>,
    /// The computed scalars' names (after the points).
    pub scalars: Vec<String>,
}

fn single_run_set(experiment: &str, run: &Observed) -> MeasurementSet {
    let mut v = run.observables();
    v.extend(run.grouped(|name| run.get(name).map(|x| (x, 0.0))));
    MeasurementSet::single(experiment, v)
}

fn kind_of(run: &Observed) -> ExperimentKind {
    match run {
        Observed::Pile(_) => ExperimentKind::Pile,
        Observed::Crush(_) => ExperimentKind::Crush,
    }
}

fn experiment_name(measured: &MeasurementSet, run: &Observed) -> String {
    match measured.experiments.as_slice() {
        [only] => only.name.clone(),
        _ => kind_of(run).measurement_name().into(),
    }
}

/// The layout of `measured` against a run's observables.
pub fn layout(measured: &MeasurementSet, run: &Observed) -> anyhow::Result<Layout> {
    let exp = experiment_name(measured, run);
    let report = dem_analysis::compare(measured, &single_run_set(&exp, run), &CompareOptions::default())?;
    let mut specs = Vec::new();
    let mut points = Vec::new();
    let mut groups = Vec::new();
    for c in &report.comparisons {
        groups.push(c.observable.clone());
        for p in &c.points {
            let name = if c.shape == "scalar" { c.observable.clone() } else { format!("{}[{}]", c.observable, p.label) };
            specs.push(ObservableSpec::measured(&name, c.unit.as_deref().unwrap_or(""), p.measured, p.measured_uncertainty));
            points.push((c.experiment.clone(), c.observable.clone(), p.label.clone()));
        }
    }
    anyhow::ensure!(
        !specs.is_empty(),
        "none of the measured observables is computed by the {} runs (names: {})",
        kind_of(run).word(),
        run.values().iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", ")
    );
    let covered = |name: &str| groups.iter().any(|g| Observed::covers(g, name));
    let mut scalars = Vec::new();
    for v in run.values() {
        if !covered(&v.name) {
            specs.push(ObservableSpec::computed(&v.name, &v.unit));
            scalars.push(v.name.clone());
        }
    }
    Ok(Layout { specs, points, scalars })
}

/// A run as the layout's vector (NaN where it lacks a point).
pub fn flatten(layout: &Layout, measured: &MeasurementSet, run: &Observed) -> Vec<f64> {
    let exp = experiment_name(measured, run);
    let mut out = vec![f64::NAN; layout.points.len()];
    if let Ok(report) = dem_analysis::compare(measured, &single_run_set(&exp, run), &CompareOptions::default()) {
        for c in &report.comparisons {
            for p in &c.points {
                if let Some(k) = layout.points.iter().position(|(e, o, l)| e == &c.experiment && o == &c.observable && l == &p.label) {
                    out[k] = p.simulated;
                }
            }
        }
    }
    out.extend(layout.scalars.iter().map(|n| run.get(n).unwrap_or(f64::NAN)));
    out
}

/// A finished diagnosis.
#[derive(Clone, Debug, Serialize)]
pub struct DiagnoseOutcome {
    /// The scene (its file).
    pub scene: String,
    /// The base model's hash.
    pub model_hash: String,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// The probes.
    pub probes: Vec<PlannedProbe>,
    /// Candidates left out.
    pub skipped: Vec<String>,
    /// Runs in the plan.
    pub runs_total: usize,
    /// Runs done by this call.
    pub runs_done: usize,
    /// Runs read from the cache.
    pub cache_hits: usize,
    /// Runs that failed or were not run (shards).
    pub runs_missing: Vec<String>,
    /// The layout.
    pub layout: Layout,
    /// The diagnosis (`None` for a shard that stops after its runs).
    pub diagnosis: Option<Diagnosis>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// [`diagnose_model`] under its first name (it diagnoses crush documents too).
pub fn diagnose_pile(
    base: &Model,
    measured: &MeasurementSet,
    candidates: &[Candidate],
    settings: &DiagnoseSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<DiagnoseOutcome> {
    diagnose_model(base, measured, candidates, settings, note)
}

/// Runs (or reads) every run of the plan, then diagnoses; see the [module docs](self).
/// With a shard set, runs only its share and returns without a diagnosis.
pub fn diagnose_model(
    base: &Model,
    measured: &MeasurementSet,
    candidates: &[Candidate],
    settings: &DiagnoseSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<DiagnoseOutcome> {
    let started = std::time::Instant::now();
    let measure = settings.measure(base);
    measure.kind().check_measured(measured, base.file())?;
    let plan = plan(base, candidates, settings)?;
    for s in &plan.skipped {
        note(&format!("skipped: {s}"));
    }
    let shard = settings.shard;
    if let Some((k, n)) = shard {
        anyhow::ensure!(n >= 1 && k >= 1 && k <= n, "--shard {k}/{n}: give K/N with 1 <= K <= N");
    }
    let select = |i: usize| shard.is_none_or(|(k, n)| i % n == k - 1);
    let outcomes = run_plan(&plan.runs, settings.jobs, settings.cache_dir.as_deref(), &select, measure, note)?;
    let runs_done = outcomes.iter().filter(|o| !o.cached && o.run.is_some()).count();
    let cache_hits = outcomes.iter().filter(|o| o.cached).count();
    let runs_missing: Vec<String> = plan
        .runs
        .iter()
        .zip(&outcomes)
        .filter(|(_, o)| o.run.is_none())
        .map(|(r, o)| format!("{} seed {}: {}", r.what, r.seed, o.error.as_deref().unwrap_or("?")))
        .collect();
    let mut outcome = DiagnoseOutcome {
        scene: base.file().to_string(),
        model_hash: base.hash(),
        seeds: settings.seeds.clone(),
        probes: plan.probes.clone(),
        skipped: plan.skipped.clone(),
        runs_total: plan.runs.len(),
        runs_done,
        cache_hits,
        runs_missing,
        layout: Layout { specs: vec![], points: vec![], scalars: vec![] },
        diagnosis: None,
        seconds: 0.0,
    };
    if shard.is_some() {
        outcome.seconds = started.elapsed().as_secs_f64();
        return Ok(outcome);
    }
    let r = settings.seeds.len();
    let base_ok: Vec<&Observed> = outcomes[..r].iter().filter_map(|o| o.run.as_ref()).collect();
    anyhow::ensure!(!base_ok.is_empty(), "no baseline seed gave a {}: {}", measure.kind().word(), outcome.runs_missing.join("; "));
    // The first successful baseline seed names the layout.
    let layout = layout(measured, base_ok[0])?;
    let row = |o: &RunOutcome| match &o.run {
        Some(p) => flatten(&layout, measured, p),
        None => vec![f64::NAN; layout.specs.len()],
    };
    // Seeds whose baseline failed are left out everywhere.
    let good: Vec<usize> = (0..r).filter(|&s| outcomes[s].run.is_some()).collect();
    let baseline: Vec<Vec<f64>> = good.iter().map(|&s| row(&outcomes[s])).collect();
    let mut baseline_params = Vec::new();
    let mut cands = Vec::new();
    for p in &plan.probes {
        let rows: Vec<Vec<f64>> = good.iter().map(|&s| row(&outcomes[p.first_run + s])).collect();
        let mut probe = Probe::new(&p.name, &p.path, &p.units, p.value, p.bounds, p.amplitude, rows);
        if p.probed < p.value {
            // Probed downwards (at the upper bound): (base - minus) / h as a central
            // difference of half the step.
            probe.minus = Some(std::mem::take(&mut probe.plus));
            probe.plus = baseline.clone();
            probe.amplitude = p.amplitude / 2.0;
        }
        if p.baseline { baseline_params.push(probe) } else { cands.push(probe) }
    }
    let input = DiagnosisInput { observables: layout.specs.clone(), baseline, baseline_params, candidates: cands };
    let diagnosis = dem_analysis::diagnose::diagnose(&input, &settings.options)?;
    outcome.layout = layout;
    outcome.diagnosis = Some(diagnosis);
    outcome.seconds = started.elapsed().as_secs_f64();
    Ok(outcome)
}

impl DiagnoseOutcome {
    /// Result first: the diagnosis summary, then the runs.
    pub fn summary(&self) -> String {
        let mut s = match &self.diagnosis {
            Some(d) => d.summary(),
            None => format!(
                "diagnose: shard finished: {} run(s) now, {} from the cache, {} left to other shards; merge the caches (`straw merge`) and run `straw diagnose` without --shard\n",
                self.runs_done,
                self.cache_hits,
                self.runs_missing.len()
            ),
        };
        s.push_str(&format!(
            "runs: {} in the plan ({} seed(s) x {} set-up(s)): {} run now, {} read from the cache, {} missing; {:.1} s\n",
            self.runs_total,
            self.seeds.len(),
            1 + self.probes.len(),
            self.runs_done,
            self.cache_hits,
            self.runs_missing.len(),
            self.seconds
        ));
        for sk in &self.skipped {
            s.push_str(&format!("skipped: {sk}\n"));
        }
        s
    }

    /// Writes `report.md` and `diagnose.json`; returns the files.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let title = format!("Diagnosis: which effect is missing ({})", self.scene);
        let mut md = match &self.diagnosis {
            Some(d) => d.to_markdown(&title),
            None => format!("# {title}\n\n```\n{}```\n", self.summary()),
        };
        md.push_str(&format!(
            "\n## Probes\n\nModel hash `{}`; seeds {:?}; every probe run at every seed (common random numbers).\n\n| name | path | value | bounds | amplitude | probed at | role |\n|---|---|---:|---|---:|---:|---|\n",
            self.model_hash, self.seeds
        ));
        for p in &self.probes {
            md.push_str(&format!(
                "| {} | `{}` | {} {} | [{}, {}] | {} | {} | {} |\n",
                p.name,
                p.path,
                p.value,
                p.units,
                p.bounds.0,
                p.bounds.1,
                p.amplitude,
                p.probed,
                if p.baseline { "baseline parameter" } else { "candidate" }
            ));
        }
        md.push_str(&format!(
            "\n```\n{}```\n",
            self.summary().lines().rev().take(1 + self.skipped.len()).collect::<Vec<_>>().into_iter().rev().collect::<Vec<_>>().join("\n")
                + "\n"
        ));
        if !self.runs_missing.is_empty() {
            md.push_str("\n## Missing runs\n\n");
            for m in &self.runs_missing {
                md.push_str(&format!("- {m}\n"));
            }
        }
        let report = dir.join("report.md");
        dem_core::output::write_atomic(&report, md.as_bytes())?;
        let json = dir.join("diagnose.json");
        dem_core::output::write_atomic(&json, serde_json::to_string_pretty(self)?.as_bytes())?;
        Ok(vec![report, json])
    }
}

/// How to calibrate.
#[derive(Clone, Debug)]
pub struct CalibrateSettings {
    /// Seeds, fixed in advance (every evaluation runs all of them).
    pub seeds: Vec<u64>,
    /// Runs at once.
    pub jobs: usize,
    /// The run cache.
    pub cache_dir: Option<PathBuf>,
    /// How the piles are measured.
    pub observables: PileObservableConfig,
    /// How the crushes are measured (used when the document is a crush).
    pub crush: CrushObservableConfig,
    /// Most model evaluations (each one run per seed). Default 10.
    pub max_evaluations: usize,
    /// Starting values (one per effect; default: each effect's value in the document,
    /// or a diagnosis's estimate when the caller gives one).
    pub start: Option<Vec<f64>>,
    /// Probe amplitudes overriding the candidates' (finite differences, intervals).
    pub probes: Vec<(String, f64)>,
    /// The search stays within this many probe amplitudes of the start (and within the
    /// bounds). Default 3.
    pub reach: f64,
}

impl CalibrateSettings {
    /// The seeds, jobs, cache and measurement of a diagnosis.
    pub fn from_diagnose(d: &DiagnoseSettings) -> Self {
        CalibrateSettings {
            seeds: d.seeds.clone(),
            jobs: d.jobs,
            cache_dir: d.cache_dir.clone(),
            observables: d.observables.clone(),
            crush: d.crush.clone(),
            max_evaluations: 10,
            start: None,
            probes: d.probes.clone(),
            reach: 3.0,
        }
    }
}

/// The model at one set of values, over the seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// The effects' values.
    pub values: Vec<f64>,
    /// `sum ((y - mean) / sigma)^2` over the measured points, `sigma^2 = sigma_m^2 + s^2 / R`.
    pub chi2: f64,
    /// Per measured point: the seed mean.
    pub mean: Vec<f64>,
    /// Per measured point: the seed spread of one run.
    pub seed_std: Vec<f64>,
    /// Per measured point: sigma.
    pub sigma: Vec<f64>,
    /// Seeds that gave a pile.
    pub seeds_ok: usize,
    /// Per seed that gave a pile, the measured points' values.
    pub rows: Vec<Vec<f64>>,
}

impl Evaluation {
    /// `sqrt(chi2 / points)`: the whitened RMS error (1 at the noise floor).
    pub fn rms_z(&self) -> f64 {
        (self.chi2 / self.mean.len().max(1) as f64).sqrt()
    }
}

/// One calibrated effect.
#[derive(Clone, Debug, Serialize)]
pub struct CalibratedEffect {
    /// Name.
    pub name: String,
    /// Path.
    pub path: String,
    /// Units.
    pub units: String,
    /// Bounds.
    pub bounds: (f64, f64),
    /// Value before.
    pub before: f64,
    /// Value after.
    pub after: f64,
    /// 95 % interval (local linearisation at the optimum: measurement and seed noise).
    pub interval: (f64, f64),
}

/// A finished calibration.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrateOutcome {
    /// Scene.
    pub scene: String,
    /// Method (`brent` or `levenberg-marquardt`).
    pub method: String,
    /// The effects.
    pub effects: Vec<CalibratedEffect>,
    /// The measured points' names and units.
    pub points: Vec<(String, String)>,
    /// Measured values and uncertainties.
    pub measured: Vec<(f64, f64)>,
    /// The document as it was.
    pub before: Evaluation,
    /// At the calibrated values.
    pub after: Evaluation,
    /// Every evaluation, in order.
    pub evaluations: Vec<Evaluation>,
    /// Why it stopped.
    pub stop: String,
    /// Runs done now.
    pub runs_done: usize,
    /// Runs read from the cache.
    pub cache_hits: usize,
    /// Seconds.
    pub seconds: f64,
}

/// The chi^2 of an evaluation where no seed gave a pile.
const FAILED_CHI2: f64 = 1e12;

struct Evaluator<'a> {
    base: Model,
    paths: Vec<String>,
    measured: &'a MeasurementSet,
    layout: Option<Layout>,
    settings: &'a CalibrateSettings,
    note: &'a (dyn Fn(&str) + Sync),
    evaluations: Vec<Evaluation>,
    runs_done: usize,
    cache_hits: usize,
}

impl Evaluator<'_> {
    fn measure(&self) -> Measure<'_> {
        Measure::choose(&self.base, &self.settings.observables, &self.settings.crush)
    }

    fn eval(&mut self, values: &[f64]) -> anyhow::Result<Evaluation> {
        if let Some(e) = self.evaluations.iter().find(|e| e.values == values) {
            return Ok(e.clone());
        }
        let mut m = self.base.clone();
        for (p, v) in self.paths.iter().zip(values) {
            m.set(p, *v)?;
        }
        let runs_dir = self.settings.cache_dir.as_ref().map(|d| d.join("runs"));
        let runs: Vec<PlannedRun> = self
            .settings
            .seeds
            .iter()
            .map(|&s| {
                let model = replicate_model(&m, s, runs_dir.as_deref())?;
                let key = self.measure().key(&model);
                Ok(PlannedRun { what: format!("{values:?}"), seed: s, model, key })
            })
            .collect::<anyhow::Result<_>>()?;
        let out = run_plan(&runs, self.settings.jobs, self.settings.cache_dir.as_deref(), &|_| true, self.measure(), self.note)?;
        self.runs_done += out.iter().filter(|o| !o.cached && o.run.is_some()).count();
        self.cache_hits += out.iter().filter(|o| o.cached).count();
        let ok: Vec<&Observed> = out.iter().filter_map(|o| o.run.as_ref()).collect();
        if ok.is_empty() {
            // No pile to measure (a column stuck in the tube, grains lost): the worst
            // value, so the search turns back.
            anyhow::ensure!(self.layout.is_some(), "no seed gave a pile at {} (the starting point)", fmt_values(&self.paths, values));
            (self.note)(&format!("no seed gave a pile at {}: counted as chi2 = {FAILED_CHI2:e}", fmt_values(&self.paths, values)));
            let np = self.layout.as_ref().map_or(0, |l| l.points.len());
            let e = Evaluation {
                values: values.to_vec(),
                chi2: FAILED_CHI2,
                mean: vec![f64::NAN; np],
                seed_std: vec![0.0; np],
                sigma: vec![1.0; np],
                seeds_ok: 0,
                rows: vec![],
            };
            self.evaluations.push(e.clone());
            return Ok(e);
        }
        if self.layout.is_none() {
            self.layout = Some(layout(self.measured, ok[0])?);
        }
        let lay = self.layout.as_ref().expect("set above");
        let np = lay.points.len();
        let rows: Vec<Vec<f64>> = ok.iter().map(|r| flatten(lay, self.measured, r)[..np].to_vec()).collect();
        let (mut mean, mut std, mut sigma) = (vec![0.0; np], vec![0.0; np], vec![0.0; np]);
        let mut chi2 = 0.0;
        for i in 0..np {
            let v: Vec<f64> = rows.iter().map(|r| r[i]).filter(|x| x.is_finite()).collect();
            let n = v.len().max(1) as f64;
            mean[i] = v.iter().sum::<f64>() / n;
            std[i] = if v.len() > 1 { (v.iter().map(|x| (x - mean[i]).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
            let (y, sm) = lay.specs[i].measured.unwrap_or_default();
            sigma[i] = (sm * sm + std[i] * std[i] / n).sqrt().max(f64::MIN_POSITIVE);
            chi2 += if v.is_empty() { 1e6 } else { ((y - mean[i]) / sigma[i]).powi(2) };
        }
        let e = Evaluation { values: values.to_vec(), chi2, mean, seed_std: std, sigma, seeds_ok: ok.len(), rows };
        (self.note)(&format!("evaluation {}: {} -> chi2 {:.3}", self.evaluations.len() + 1, fmt_values(&self.paths, values), chi2));
        self.evaluations.push(e.clone());
        Ok(e)
    }

    /// The seed noise of chi^2 at `e`: `sqrt(sum 4 z^2 f + 2 f^2)` with `f` the part of
    /// sigma^2 that the seed mean's noise makes.
    fn chi2_noise(&self, e: &Evaluation) -> f64 {
        let lay = self.layout.as_ref().expect("evaluated once");
        let r = e.seeds_ok.max(1) as f64;
        let mut v = 0.0;
        for i in 0..e.mean.len() {
            let y = lay.specs[i].measured.map_or(0.0, |m| m.0);
            let z = (y - e.mean[i]) / e.sigma[i];
            let f = e.seed_std[i].powi(2) / r / e.sigma[i].powi(2);
            v += 4.0 * z * z * f + 2.0 * f * f;
        }
        v.sqrt()
    }

    /// Whitened residual `(y - mean) / sigma`.
    fn z(&self, e: &Evaluation) -> Vec<f64> {
        let lay = self.layout.as_ref().expect("evaluated once");
        (0..e.mean.len()).map(|i| (lay.specs[i].measured.map_or(0.0, |m| m.0) - e.mean[i]) / e.sigma[i]).collect()
    }
}

fn fmt_values(paths: &[String], values: &[f64]) -> String {
    paths.iter().zip(values).map(|(p, v)| format!("{p} = {}", dem_analysis::diagnose::num(*v))).collect::<Vec<_>>().join(", ")
}

/// [`calibrate_model`] under its first name (it calibrates crush documents too).
pub fn calibrate_pile(
    base: &Model,
    measured: &MeasurementSet,
    effects: &[Candidate],
    settings: &CalibrateSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<CalibrateOutcome> {
    calibrate_model(base, measured, effects, settings, note)
}

/// Calibrates the effects `effects` of `base` against `measured` with the real model;
/// see the [module docs](self).
pub fn calibrate_model(
    base: &Model,
    measured: &MeasurementSet,
    effects: &[Candidate],
    settings: &CalibrateSettings,
    note: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<CalibrateOutcome> {
    anyhow::ensure!(!effects.is_empty(), "no effect to calibrate: give --effect NAME[,NAME]");
    Measure::choose(base, &settings.observables, &settings.crush).kind().check_measured(measured, base.file())?;
    anyhow::ensure!(!settings.seeds.is_empty(), "no seed given");
    let started = std::time::Instant::now();
    let mut model = base.clone();
    let mut info = Vec::new();
    for c in effects {
        let (m, value, bounds) = c.prepare(&model)?;
        model = m;
        let h = settings.probes.iter().find(|(n, _)| n == &c.name || n == &c.path).map_or(c.probe, |p| p.1.abs());
        info.push((c.clone(), value, bounds, h));
    }
    let paths: Vec<String> = effects.iter().map(|c| c.path.clone()).collect();
    let mut ev = Evaluator {
        base: model,
        paths: paths.clone(),
        measured,
        layout: None,
        settings,
        note,
        evaluations: vec![],
        runs_done: 0,
        cache_hits: 0,
    };
    let before_values: Vec<f64> = info.iter().map(|i| i.1).collect();
    let before = ev.eval(&before_values)?;
    let start: Vec<f64> =
        settings.start.clone().unwrap_or_else(|| before_values.clone()).iter().zip(&info).map(|(v, i)| v.clamp(i.2.0, i.2.1)).collect();
    anyhow::ensure!(start.len() == effects.len(), "{} start values for {} effects", start.len(), effects.len());
    // The search region: the bounds, within `reach` probes of the start.
    let search: Vec<(f64, f64)> =
        info.iter().zip(&start).map(|(i, s)| (i.2.0.max(s - settings.reach * i.3), i.2.1.min(s + settings.reach * i.3))).collect();
    let (method, best, stop, intervals) = if effects.len() == 1 {
        let (lo, hi) = search[0];
        let h = info[0].3;
        let (x, stop) = brent(&mut ev, start[0], lo, hi, h, settings.max_evaluations)?;
        let iv = interval_1d(&mut ev, x, lo, hi, h)?;
        ("brent".to_string(), vec![x], stop, vec![iv])
    } else {
        let bounds = search.clone();
        let hs: Vec<f64> = info.iter().map(|i| i.3).collect();
        let (x, stop, iv) = levenberg_marquardt(&mut ev, start, &bounds, &hs, settings.max_evaluations)?;
        ("levenberg-marquardt".to_string(), x, stop, iv)
    };
    let after = ev.eval(&best)?;
    let lay = ev.layout.clone().expect("evaluated");
    Ok(CalibrateOutcome {
        scene: base.file().to_string(),
        method,
        effects: info
            .iter()
            .zip(&best)
            .zip(&intervals)
            .map(|(((c, v, b, _), x), iv)| CalibratedEffect {
                name: c.name.clone(),
                path: c.path.clone(),
                units: c.units.clone(),
                bounds: *b,
                before: *v,
                after: *x,
                interval: *iv,
            })
            .collect(),
        points: lay.specs[..lay.points.len()].iter().map(|s| (s.name.clone(), s.unit.clone())).collect(),
        measured: lay.specs[..lay.points.len()].iter().map(|s| s.measured.unwrap_or_default()).collect(),
        before,
        after,
        evaluations: ev.evaluations.clone(),
        stop,
        runs_done: ev.runs_done,
        cache_hits: ev.cache_hits,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Bounded Brent minimisation of chi^2 over [lo, hi] from `x0` (golden sections and
/// parabolic steps); stops when a parabolic step predicts a gain below the seed noise of
/// chi^2, the bracket is narrower than a hundredth of the probe, or after `max_evals`.
fn brent(ev: &mut Evaluator, x0: f64, lo: f64, hi: f64, h: f64, max_evals: usize) -> anyhow::Result<(f64, String)> {
    const CGOLD: f64 = 0.381_966_011_250_105;
    let (mut a, mut b) = (lo, hi);
    let mut x = if x0 > a && x0 < b { x0 } else { a + CGOLD * (b - a) };
    let mut fx = ev.eval(&[x])?.chi2;
    let (mut w, mut v, mut fw, mut fv) = (x, x, fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    let xtol = (0.01 * h).max(1e-12);
    for _ in 0..max_evals.saturating_sub(2) {
        let m = 0.5 * (a + b);
        if (b - a) < 2.0 * xtol {
            return Ok((x, format!("bracket narrower than {xtol:e}")));
        }
        let mut parabolic = false;
        if e.abs() > xtol {
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                parabolic = true;
                // The parabola's predicted gain.
                let gain = predicted_gain(x, fx, w, fw, v, fv, x + d);
                let best = ev.evaluations.iter().min_by(|p, q| p.chi2.total_cmp(&q.chi2)).cloned();
                if let (Some(g), Some(bst)) = (gain, best) {
                    let noise = ev.chi2_noise(&bst);
                    if g < noise {
                        return Ok((x, format!("predicted gain {g:.3} below the seed noise of chi2 ({noise:.3})")));
                    }
                }
                if (x + d - a) < 2.0 * xtol || (b - x - d) < 2.0 * xtol {
                    d = if x < m { xtol } else { -xtol };
                }
            }
        }
        if !parabolic {
            e = if x >= m { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= xtol { x + d } else { x + xtol * d.signum() };
        let fu = ev.eval(&[u.clamp(lo, hi)])?.chi2;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    Ok((x, format!("{max_evals} evaluations")))
}

/// `f(x_best) - f(u)` on the parabola through three points (None when degenerate).
fn predicted_gain(x: f64, fx: f64, w: f64, fw: f64, v: f64, fv: f64, u: f64) -> Option<f64> {
    let den = (x - w) * (x - v) * (w - v);
    if den == 0.0 {
        return None;
    }
    let a = (v * (fw - fx) + w * (fx - fv) + x * (fv - fw)) / den;
    let b = (v * v * (fx - fw) + w * w * (fv - fx) + x * x * (fw - fv)) / den;
    let c = fx - a * x * x - b * x;
    let fu = a * u * u + b * u + c;
    Some(fx.min(fw).min(fv) - fu)
}

/// The 95 % interval of one parameter at `x` from the whitened secant sensitivity to
/// `x +- h` (common random numbers): `x +- 1.96 / |w|`, clipped to the bounds.
fn interval_1d(ev: &mut Evaluator, x: f64, lo: f64, hi: f64, h: f64) -> anyhow::Result<(f64, f64)> {
    let at = ev.eval(&[x])?;
    let other = if x + h <= hi { x + h } else { x - h };
    let e2 = ev.eval(&[other])?;
    let a: Vec<f64> = (0..at.mean.len()).map(|i| (e2.mean[i] - at.mean[i]) / (other - x) / at.sigma[i]).collect();
    let w = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    if w == 0.0 || !w.is_finite() {
        return Ok((lo, hi));
    }
    let half = 1.96 * design_effect(&at, &a).sqrt() / w;
    Ok(((x - half).max(lo), (x + half).min(hi)))
}

/// How much correlations between the points inflate the variance of the estimate
/// along the whitened direction `a` (1 for independent points): the variance over the
/// seeds of `sum a_i x_s,i / sigma_i` against what independent points would give,
/// `sum a_i^2 s_i^2 / sigma_i^2`, at least 1. The slices and their mean, or neighbouring
/// profile points, move together; counting them as independent would make intervals too
/// narrow. The measurement's own noise is taken to be correlated alike.
fn design_effect(e: &Evaluation, a: &[f64]) -> f64 {
    let r = e.rows.len();
    if r < 3 {
        return 1.0;
    }
    let t: Vec<f64> = e.rows.iter().map(|row| row.iter().zip(a).zip(&e.sigma).map(|((x, ai), s)| ai * x / s).sum()).collect();
    let m = t.iter().sum::<f64>() / r as f64;
    let var = t.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (r - 1) as f64;
    let indep: f64 = a.iter().zip(&e.seed_std).zip(&e.sigma).map(|((ai, s), sg)| (ai * s / sg).powi(2)).sum();
    if indep > 0.0 && var.is_finite() { (var / indep).max(1.0) } else { 1.0 }
}

/// Bounded Levenberg-Marquardt on the whitened residual with forward-difference
/// Jacobians (common random numbers); stops when the predicted gain is below the seed
/// noise of chi^2. Returns the values, why it stopped and 95 % intervals from
/// `(J^T J)^-1`.
fn levenberg_marquardt(ev: &mut Evaluator, start: Vec<f64>, bounds: &[(f64, f64)], hs: &[f64], max_evals: usize) -> anyhow::Result<Fitted> {
    let p = start.len();
    let mut x = start;
    let mut cur = ev.eval(&x)?;
    let mut lambda = 1e-2;
    let mut stop = format!("{max_evals} evaluations");
    let mut jac: Vec<Vec<f64>>;
    loop {
        // Jacobian of the model mean, whitened, per parameter.
        jac = Vec::new();
        for k in 0..p {
            let mut y = x.clone();
            let step = if x[k] + hs[k] <= bounds[k].1 { hs[k] } else { -hs[k] };
            y[k] += step;
            let e = ev.eval(&y)?;
            jac.push(
                (0..cur.mean.len())
                    .map(|i| (e.mean[i] - cur.mean[i]) / step / cur.sigma[i])
                    .map(|v| if v.is_finite() { v } else { 0.0 })
                    .collect(),
            );
        }
        let z = ev.z(&cur);
        let noise = ev.chi2_noise(&cur);
        let jtj: Vec<Vec<f64>> = (0..p).map(|a| (0..p).map(|b| jac[a].iter().zip(&jac[b]).map(|(u, v)| u * v).sum()).collect()).collect();
        let jtz: Vec<f64> = (0..p).map(|a| jac[a].iter().zip(&z).map(|(u, v)| u * v).sum()).collect();
        let mut accepted = false;
        for _ in 0..4 {
            if ev.evaluations.len() >= max_evals {
                break;
            }
            let mut m = jtj.clone();
            for (k, row) in m.iter_mut().enumerate() {
                row[k] *= 1.0 + lambda;
                row[k] += 1e-12;
            }
            let Some(delta) = solve(&m, &jtz) else { break };
            let y: Vec<f64> = (0..p).map(|k| (x[k] + delta[k]).clamp(bounds[k].0, bounds[k].1)).collect();
            let dy: Vec<f64> = (0..p).map(|k| y[k] - x[k]).collect();
            // Predicted chi2 after the (clipped) step, linear.
            let pred: f64 = z.iter().enumerate().map(|(i, zi)| (zi - (0..p).map(|k| jac[k][i] * dy[k]).sum::<f64>()).powi(2)).sum();
            let gain = cur.chi2 - pred;
            if gain < noise {
                stop = format!("predicted gain {gain:.3} below the seed noise of chi2 ({noise:.3})");
                let de: Vec<f64> = jac.iter().map(|a| design_effect(&cur, a)).collect();
                return Ok((x.clone(), stop, lm_intervals(&jtj, &x, bounds, &de)));
            }
            let e = ev.eval(&y)?;
            if e.chi2 < cur.chi2 {
                x = y;
                cur = e;
                lambda = (lambda / 3.0).max(1e-6);
                accepted = true;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted || ev.evaluations.len() + p >= max_evals {
            if !accepted {
                stop = "no step lowered chi2".into();
            }
            break;
        }
    }
    let jtj: Vec<Vec<f64>> = (0..p).map(|a| (0..p).map(|b| jac[a].iter().zip(&jac[b]).map(|(u, v)| u * v).sum()).collect()).collect();
    let de: Vec<f64> = jac.iter().map(|a| design_effect(&cur, a)).collect();
    Ok((x.clone(), stop, lm_intervals(&jtj, &x, bounds, &de)))
}

fn lm_intervals(jtj: &[Vec<f64>], x: &[f64], bounds: &[(f64, f64)], design: &[f64]) -> Vec<(f64, f64)> {
    let p = x.len();
    (0..p)
        .map(|k| {
            let mut e = vec![0.0; p];
            e[k] = 1.0;
            match solve(jtj, &e) {
                Some(col) if col[k] > 0.0 => {
                    let half = 1.96 * (col[k] * design[k]).sqrt();
                    ((x[k] - half).max(bounds[k].0), (x[k] + half).min(bounds[k].1))
                }
                _ => bounds[k],
            }
        })
        .collect()
}

/// Solves a small dense system (dem-analysis' Gauss-Jordan; a pivot is refused only
/// when it is zero to the last bits).
fn solve(a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    dem_analysis::diagnose::solve_dense(a, b, 1e-300)
}

impl CalibrateOutcome {
    /// Result first: the values with intervals, the error before and after, then the
    /// per-point table with seed bands.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "calibrate ({}): chi2 {:.2} -> {:.2} over {} point(s) (whitened RMS {:.2} -> {:.2}; 1 is the noise floor); stopped: {}\n",
            self.method,
            self.before.chi2,
            self.after.chi2,
            self.points.len(),
            self.before.rms_z(),
            self.after.rms_z(),
            self.stop
        );
        for e in &self.effects {
            s.push_str(&format!(
                "  {:<14} {} : {} -> {} {} (95 % [{}, {}], bounds [{}, {}])\n",
                e.name,
                e.path,
                dem_analysis::diagnose::num(e.before),
                dem_analysis::diagnose::num(e.after),
                e.units,
                dem_analysis::diagnose::num(e.interval.0),
                dem_analysis::diagnose::num(e.interval.1),
                e.bounds.0,
                e.bounds.1
            ));
        }
        s.push_str(&format!("  {:<28} {:>24} {:>28} {:>28}\n", "point", "measured", "before (seed band)", "after (seed band)"));
        for (i, (name, unit)) in self.points.iter().enumerate() {
            let n = dem_analysis::diagnose::num;
            s.push_str(&format!(
                "  {:<28} {:>24} {:>28} {:>28}\n",
                name,
                format!("{} +- {} {unit}", n(self.measured[i].0), n(self.measured[i].1)),
                format!("{} +- {}", n(self.before.mean[i]), n(self.before.seed_std[i])),
                format!("{} +- {}", n(self.after.mean[i]), n(self.after.seed_std[i]))
            ));
        }
        s.push_str(&format!(
            "  evaluations (values -> chi2): {}\n",
            self.evaluations
                .iter()
                .map(|e| format!(
                    "{} -> {:.2}",
                    e.values.iter().map(|v| dem_analysis::diagnose::num(*v)).collect::<Vec<_>>().join("/"),
                    e.chi2
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        s.push_str(&format!(
            "runs: {} evaluation(s) x {} seed(s): {} run now, {} from the cache; {:.1} s\n",
            self.evaluations.len(),
            self.before.seeds_ok,
            self.runs_done,
            self.cache_hits,
            self.seconds
        ));
        s
    }

    /// Writes `report.md` (summary, the evaluations) and `calibrate.json`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut md = format!(
            "# Calibration ({})\n\n```\n{}```\n\n## Evaluations\n\n| # | values | chi2 |\n|---:|---|---:|\n",
            self.scene,
            self.summary()
        );
        for (k, e) in self.evaluations.iter().enumerate() {
            md.push_str(&format!(
                "| {} | {} | {:.3} |\n",
                k + 1,
                e.values.iter().map(|v| dem_analysis::diagnose::num(*v)).collect::<Vec<_>>().join(", "),
                e.chi2
            ));
        }
        let report = dir.join("report.md");
        dem_core::output::write_atomic(&report, md.as_bytes())?;
        let json = dir.join("calibrate.json");
        dem_core::output::write_atomic(&json, serde_json::to_string_pretty(self)?.as_bytes())?;
        Ok(vec![report, json])
    }
}
