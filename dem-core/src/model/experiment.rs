//! Runs a model's stages: the experiment runner.
//!
//! Each stage starts by applying its settings (time step, frozen and released types,
//! the providers' `on_stage`: walls that start or stop), then steps until its length
//! or one of its conditions; `[[remove]]` regions drop particles as they leave. Frames
//! go to one `.pvd` series; a checkpoint is written every `output.checkpoint_every`
//! steps and at the end of every stage (`after-<stage>.ckpt`), with the runner's
//! state beside it (`.json`), so a run resumes where it stopped and a settled state
//! seeds other runs ([`Experiment::branch`]).

use super::{Model, StopFlag};
use crate::energy::EnergyBudget;
use crate::error::{ConfigError, RunError};
use crate::output::lock::{Claim, RunLock};
use crate::output::write_atomic;
use crate::rng::SplitMix64;
use crate::scene::place_random;
use crate::simulation::Simulation;
use crate::stage::{Series, StageSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What one stage did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Stage name.
    pub name: String,
    /// Simulated time at its start and end [s].
    pub start_time: f64,
    /// Simulated time at its end [s].
    pub end_time: f64,
    /// Steps it took.
    pub steps: u64,
    /// Why it ended (`length`, or the condition that held).
    pub ended_by: String,
    /// Particles removed during it, per `[[remove]]` region (and `domain`).
    pub removed: Vec<(String, u64)>,
    /// Particles inserted during it, per `[[factory]]`.
    #[serde(default)]
    pub inserted: Vec<(String, u64)>,
}

/// Where a `[[factory]]` stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactoryState {
    /// Particles inserted so far.
    pub inserted: u64,
    /// When it began inserting [s] (`None`: not yet).
    pub started: Option<f64>,
    /// Its random generator.
    pub rng: SplitMix64,
}

/// Where an experiment stands: saved with every checkpoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ExperimentState {
    /// Step of the simulation this state belongs to.
    pub step: u64,
    /// Index of the current stage.
    pub stage: usize,
    /// Whether the current stage's start settings were applied.
    pub started: bool,
    /// Time and step at which the current stage started.
    pub start_time: f64,
    /// Step at which the current stage started.
    pub start_step: u64,
    /// Length of the current stage in steps.
    pub length: u64,
    /// Removals during the current stage, per region.
    pub removed: Vec<(String, u64)>,
    /// Insertions during the current stage, per factory.
    #[serde(default)]
    pub inserted: Vec<(String, u64)>,
    /// The factories.
    #[serde(default)]
    pub factories: Vec<FactoryState>,
    /// The stages done.
    pub done: Vec<StageReport>,
    /// The `[[record]]` series so far.
    #[serde(default)]
    pub records: Vec<Series>,
    /// Where the whole run began (its first call; a resume keeps it), so that a
    /// resumed run's summary covers the whole run. Wall-clock time is not kept: the
    /// state of an interrupted run is byte-identical to an uninterrupted one's.
    #[serde(default)]
    pub run_start: Option<RunStart>,
}

/// Where a whole run began: the step and energy budget of its first call.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunStart {
    /// The simulation's step when the run began (0, or a branch's fill step).
    pub step: u64,
    /// The energy budget then.
    pub energy: EnergyBudget,
}

/// What a whole run did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSummary {
    /// The stages, in order.
    pub stages: Vec<StageReport>,
    /// Steps done by this call.
    pub steps: u64,
    /// Steps of the whole run, over every call (a resumed run counts what ran before).
    #[serde(default)]
    pub run_steps: u64,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
    /// Particle-steps per second of this call.
    pub particle_steps_per_second: f64,
    /// Energy budget at the start of the whole run (a resumed run's first call).
    pub energy_start: EnergyBudget,
    /// Energy budget at the end.
    pub energy: EnergyBudget,
    /// The `.pvd` index of the frames, if any.
    pub pvd: Option<PathBuf>,
    /// The model's run-cache hash.
    pub model_hash: String,
}

/// A model built into a simulation, with the stage it is in.
pub struct Experiment {
    model: Model,
    sim: Simulation,
    stages: Vec<StageSpec>,
    state: ExperimentState,
    /// Whether a fresh run may replace an earlier run's results in its directory.
    overwrite: bool,
    /// Asked to stop between two steps ([`Experiment::set_stop`]).
    stop: StopFlag,
}

impl Experiment {
    /// Builds the model's simulation, at the start of its first stage. Without
    /// `[[stage]]` tables the run is one stage, `run`, of `[run]`'s length.
    pub fn new(model: Model) -> Result<Experiment, ConfigError> {
        let sim = model.build()?;
        let mut stages = model.scene().stages.clone();
        if stages.is_empty() {
            stages.push(StageSpec {
                name: "run".into(),
                duration: None,
                steps: Some(sim.scheduled_steps()),
                until: Vec::new(),
                min_duration: 0.0,
                check_every: 100,
                dt: None,
                freeze: Vec::new(),
                release: Vec::new(),
                output_every: None,
            });
        }
        // A condition on a quantity nobody measures would only fail when first tested.
        for st in &stages {
            for c in &st.until {
                if c.quantity != "stage_time" && sim.observe(&c.quantity).is_none() {
                    return Err(unknown_quantity(&st.name, &c.quantity, &sim));
                }
            }
        }
        let mut records = Vec::new();
        for (k, r) in model.scene().record.iter().enumerate() {
            for (j, q) in r.quantities.iter().enumerate() {
                if sim.observe(q).is_none() {
                    return Err(ConfigError::Unknown {
                        field: format!("record[{k}].quantities[{j}]"),
                        what: "quantity".into(),
                        name: q.clone(),
                        known: sim.observables().join(", "),
                    });
                }
            }
            let columns = ["time", "step"].into_iter().map(String::from).chain(r.quantities.iter().cloned()).collect();
            records.push(Series { name: r.name.clone(), columns, rows: Vec::new() });
        }
        let factories = (0..model.scene().factories.len())
            .map(|k| FactoryState {
                inserted: 0,
                started: None,
                rng: SplitMix64::new(model.scene().derived_seed(&format!("factory[{k}]"))),
            })
            .collect();
        Ok(Experiment {
            model,
            sim,
            stages,
            state: ExperimentState { factories, records, ..Default::default() },
            overwrite: crate::output::lock::overwrite_by_default(),
            stop: StopFlag::process(),
        })
    }

    /// Lets a fresh run replace an earlier run's results in its output directory (the
    /// command line's `--force`): without it such a directory is refused, so that two
    /// runs never mix their frames ([`crate::output::lock`]). A resumed or branched run
    /// continues the results it finds either way. While [`run`](Self::run) runs, the
    /// directory is locked against every other run.
    pub fn set_overwrite(&mut self, overwrite: bool) {
        self.overwrite = overwrite;
    }

    /// Lets `flag` stop the run cleanly, in place of the process's flag
    /// ([`StopFlag::process`], which every experiment watches by default): after every
    /// step the runner looks at it, and once it is set it writes `checkpoint.ckpt` (and
    /// its runner state) and the record CSVs into the output directory and returns
    /// [`RunError::Interrupted`]; [`resume`](Self::resume) from that checkpoint ends
    /// bit-identically to a run that was never stopped.
    ///
    /// ```
    /// use dem_core::model::{Experiment, Model, ModelRegistry, StopFlag};
    /// use dem_core::RunError;
    /// let doc = r#"
    ///     [domain]
    ///     lo = [-0.1, -0.1, -0.1]
    ///     hi = [0.1, 0.1, 0.1]
    ///     [run]
    ///     dt = 1e-6
    ///     steps = 100
    ///     [[material]]
    ///     name = "glass"
    ///     youngs_modulus = 4.8e10
    ///     poisson = 0.2
    ///     density = 2800.0
    ///     [[particle_type]]
    ///     name = "bead"
    ///     material = "glass"
    ///     [[interaction]]
    ///     materials = ["glass", "glass"]
    ///     restitution = 0.5
    ///     static_friction = 0.3
    ///     [[particles]]
    ///     kind = "list"
    ///     type = "bead"
    ///     radius = 0.01
    ///     positions = [[0.0, 0.0, 0.0]]
    /// "#;
    /// let model = Model::from_toml(doc, ".", &ModelRegistry::with_core()).unwrap();
    /// let mut exp = Experiment::new(model).unwrap();
    /// let flag = StopFlag::new();
    /// exp.set_stop(flag.clone());
    /// flag.request(2); // as a SIGINT handler would
    /// match exp.run(|_, _| {}) {
    ///     Err(RunError::Interrupted { step, reason, .. }) => assert_eq!((step, reason), (1, 2)),
    ///     other => panic!("expected an interruption, got {:?}", other.map(|s| s.steps)),
    /// }
    /// ```
    pub fn set_stop(&mut self, flag: StopFlag) {
        self.stop = flag;
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The simulation, mutable.
    pub fn simulation_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Where the run stands.
    pub fn state(&self) -> &ExperimentState {
        &self.state
    }

    /// The `[[record]]` time series so far (whole after a resume).
    pub fn records(&self) -> &[Series] {
        &self.state.records
    }

    /// The stages.
    pub fn stages(&self) -> &[StageSpec] {
        &self.stages
    }

    /// Changes a parameter of the running experiment (friction, rolling friction,
    /// restitution, a contact effect's parameter such as the surface energy): the
    /// model is set and checked as [`Model::set`] does, and the simulation's laws are
    /// built again ([`Simulation::update_parameters`]: contact histories are kept as
    /// stored, the new value acts from the next step). Parameters that need a new
    /// simulation (particles, walls, bonds) are refused with an error naming them.
    pub fn set_parameter(&mut self, path: &str, value: f64) -> Result<(), ConfigError> {
        let mut next = self.model.clone();
        next.set(path, value)?;
        if next.sections_canonical() != self.model.sections_canonical() {
            return Err(ConfigError::invalid(
                path,
                value,
                "changes walls or bonds, which a running simulation cannot take; set it before building, or branch from a checkpoint",
            ));
        }
        self.sim.update_parameters(next.scene(), next.registry().effects())?;
        self.model = next;
        Ok(())
    }

    /// Restores the checkpoint `path` (and its runner state beside it, `path` with
    /// extension `json`), written by a run of this same model: the run continues
    /// bit-identically.
    pub fn resume(&mut self, path: &Path) -> Result<(), RunError> {
        self.sim.restore_checkpoint(path)?;
        self.load_state(path)
    }

    /// Seeds this run from a state another run of the same geometry wrote (particles,
    /// velocities, spins, contact histories, wall and bond states, the stage reached),
    /// with this model's parameters: the fill-once, branch-many pattern. The contact
    /// laws, bond parameters and wall motions are this model's; everything that moves
    /// comes from the state. With unchanged parameters the branch continues
    /// bit-identically to the run that wrote the state.
    pub fn branch(&mut self, path: &Path) -> Result<(), RunError> {
        self.sim.restore_checkpoint_from_other_model(path)?;
        self.load_state(path)
    }

    fn load_state(&mut self, path: &Path) -> Result<(), RunError> {
        let side = path.with_extension("json");
        let err = |m: String| RunError::Checkpoint { path: side.display().to_string(), message: m };
        let read = |p: &Path| -> Result<ExperimentState, RunError> {
            let text = std::fs::read_to_string(p).map_err(|e| err(format!("cannot read the runner state: {e}")))?;
            serde_json::from_str(&text).map_err(|e| err(format!("not a runner state: {e}")))
        };
        // A run killed between the two writes of `save` leaves the previous state beside
        // the checkpoint it belongs to.
        let state = match read(&side) {
            Ok(s) if s.step == self.sim.step_count() => s,
            first => match read(&previous_state_path(path)) {
                Ok(s) if s.step == self.sim.step_count() => s,
                _ => first?,
            },
        };
        if state.step != self.sim.step_count() {
            return Err(err(format!(
                "belongs to step {}, the checkpoint to step {}: the pair was not written together",
                state.step,
                self.sim.step_count()
            )));
        }
        if state.records.len() != self.state.records.len() {
            return Err(err(format!("holds {} records, the model {}", state.records.len(), self.state.records.len())));
        }
        if state.factories.len() != self.state.factories.len() {
            return Err(err(format!("holds {} factories, the model {}", state.factories.len(), self.state.factories.len())));
        }
        if state.stage > self.stages.len() {
            return Err(err(format!("is in stage {} of a model with {} stages", state.stage + 1, self.stages.len())));
        }
        self.state = state;
        Ok(())
    }

    /// Writes a checkpoint and the runner state beside it (each atomically). The state
    /// is written first and the one it replaces kept as `<name>.prev.json`, so that a run
    /// killed between the two writes still leaves a pair that resumes: the old
    /// checkpoint with the previous state, or the new one with the new state.
    pub fn save(&mut self, path: &Path) -> Result<(), RunError> {
        self.state.step = self.sim.step_count();
        let text = serde_json::to_string_pretty(&self.state)
            .map_err(|e| RunError::Checkpoint { path: path.display().to_string(), message: e.to_string() })?;
        let side = path.with_extension("json");
        if side.exists() {
            let prev = previous_state_path(path);
            std::fs::rename(&side, &prev).map_err(|e| RunError::Checkpoint {
                path: prev.display().to_string(),
                message: format!("cannot keep the previous runner state: {e}"),
            })?;
        }
        write_atomic(&side, text.as_bytes())?;
        self.sim.save_checkpoint(path)?;
        Ok(())
    }

    /// Runs the remaining stages, writing frames and checkpoints into the scene's
    /// `output.dir` (if any). `progress(sim, stage)` is called after every step.
    pub fn run(&mut self, progress: impl FnMut(&Simulation, &str) + Send) -> Result<ExperimentSummary, RunError> {
        self.run_through(None, progress)
    }

    /// Runs the remaining stages up to and including `last` (all when `None`): a fill
    /// that other runs branch from stops after its fill.
    ///
    /// The stages run inside the simulation's worker pool
    /// ([`Simulation::thread_pool`]): a step taken from outside it hands itself to a
    /// pool thread and waits, a large share of a step of a few thousand particles.
    pub fn run_through(
        &mut self,
        last: Option<&str>,
        progress: impl FnMut(&Simulation, &str) + Send,
    ) -> Result<ExperimentSummary, RunError> {
        let pool = self.sim.thread_pool();
        pool.install(|| self.run_stages(last, progress))
    }

    fn run_stages(&mut self, last: Option<&str>, mut progress: impl FnMut(&Simulation, &str)) -> Result<ExperimentSummary, RunError> {
        let end = match last {
            None => self.stages.len(),
            Some(name) => {
                1 + self.stages.iter().position(|s| s.name == name).ok_or_else(|| ConfigError::Unknown {
                    field: "last stage".into(),
                    what: "stage".into(),
                    name: name.into(),
                    known: self.stages.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
                })?
            }
        };
        let out = self.sim.scene().output.clone();
        let dir = out.dir.as_ref().map(PathBuf::from);
        let started = std::time::Instant::now();
        let first_step = self.sim.step_count();
        let run_start = self.state.run_start.get_or_insert_with(|| RunStart { step: first_step, energy: self.sim.energy() }).clone();
        // The directory is this run's until it returns (crate::output::lock).
        let claim = match (first_step > 0 || self.state.stage > 0, self.overwrite) {
            (true, _) => Claim::Continue,
            (false, true) => Claim::Overwrite,
            (false, false) => Claim::Fresh,
        };
        let _lock = dir.as_deref().map(|d| RunLock::acquire(d, claim)).transpose()?;
        if let Some(d) = &dir
            && (self.sim.step_count() == 0 || self.sim.pvd_path().is_none())
        {
            self.sim.write_frame(d)?;
        }
        let removes = self.model.scene().remove.clone();
        while self.state.stage < end {
            let stage = self.stages[self.state.stage].clone();
            if !self.state.started {
                self.start_stage(&stage)?;
            }
            let every = stage.output_every.unwrap_or(out.every);
            let ended_by = loop {
                let done = self.sim.step_count() - self.state.start_step;
                if done >= self.state.length {
                    break "length".to_string();
                }
                let stage_time = self.sim.time() - self.state.start_time;
                if done > 0
                    && done.is_multiple_of(stage.check_every)
                    && stage_time >= stage.min_duration
                    && let Some(c) = self.holding_condition(&stage)?
                {
                    break c;
                }
                let before = self.sim.removed_count();
                if let Err(e) = self.sim.step() {
                    if let Some(d) = &dir {
                        let _ = self.sim.write_frame(d);
                    }
                    return Err(e);
                }
                self.count_removed("domain", self.sim.removed_count() - before);
                let active_stage = self.state.stage;
                for r in &removes {
                    let from = r.from_stage.as_ref().and_then(|s| self.stages.iter().position(|st| &st.name == s)).unwrap_or(0);
                    if active_stage >= from && self.sim.step_count().is_multiple_of(r.every) {
                        let region = r.region.clone();
                        let n = self.sim.remove_particles(|i, p| !region.contains(&p.pos[i]))?;
                        self.count_removed(&r.name, n as u64);
                    }
                }
                self.run_factories(&stage.name)?;
                self.sample_records(&stage.name);
                progress(&self.sim, &stage.name);
                if let Some(d) = &dir {
                    if every > 0 && self.sim.step_count().is_multiple_of(every) {
                        self.sim.write_frame(d)?;
                    }
                    if out.checkpoint_every > 0 && self.sim.step_count().is_multiple_of(out.checkpoint_every) {
                        self.save(&d.join("checkpoint.ckpt"))?;
                    }
                }
                if let Some(reason) = self.stop.requested() {
                    return Err(self.interrupt(dir.as_deref(), reason));
                }
            };
            let report = StageReport {
                name: stage.name.clone(),
                start_time: self.state.start_time,
                end_time: self.sim.time(),
                steps: self.sim.step_count() - self.state.start_step,
                ended_by,
                removed: std::mem::take(&mut self.state.removed),
                inserted: std::mem::take(&mut self.state.inserted),
            };
            self.state.done.push(report);
            self.state.stage += 1;
            self.state.started = false;
            if let Some(d) = &dir {
                self.sim.write_frame(d)?;
                self.save(&d.join(format!("after-{}.ckpt", stage.name)))?;
                for series in &self.state.records {
                    write_atomic(&d.join(format!("{}.csv", series.name)), series.to_csv().as_bytes())?;
                }
            }
        }
        let seconds = started.elapsed().as_secs_f64();
        let steps = self.sim.step_count() - first_step;
        Ok(ExperimentSummary {
            stages: self.state.done.clone(),
            steps,
            run_steps: self.sim.step_count() - run_start.step,
            seconds,
            particle_steps_per_second: steps as f64 * self.sim.particles().len() as f64 / seconds.max(1e-12),
            energy_start: run_start.energy,
            energy: self.sim.energy(),
            pvd: self.sim.pvd_path().map(Path::to_path_buf),
            model_hash: self.model.hash(),
        })
    }

    /// Writes what a resume needs (the checkpoint, the records so far, the `.pvd`
    /// index as it stands) and describes the interruption; a failure to write is
    /// returned in its place.
    fn interrupt(&mut self, dir: Option<&Path>, reason: usize) -> RunError {
        let (step, time) = (self.sim.step_count(), self.sim.time());
        let Some(d) = dir else {
            return RunError::Interrupted { step, time, reason, checkpoint: None };
        };
        let checkpoint = d.join("checkpoint.ckpt");
        let written = self.save(&checkpoint).and_then(|()| {
            for series in &self.state.records {
                write_atomic(&d.join(format!("{}.csv", series.name)), series.to_csv().as_bytes())?;
            }
            Ok(())
        });
        match written {
            Ok(()) => RunError::Interrupted { step, time, reason, checkpoint: Some(checkpoint) },
            Err(e) => e,
        }
    }

    /// Adds a row to every `[[record]]` due at this step.
    fn sample_records(&mut self, stage: &str) {
        let step = self.sim.step_count();
        for (spec, series) in self.model.scene().record.iter().zip(&mut self.state.records) {
            if step.is_multiple_of(spec.every) && spec.stage.as_deref().is_none_or(|s| s == stage) {
                let mut row = vec![self.sim.time(), step as f64];
                row.extend(spec.quantities.iter().map(|q| self.sim.observe(q).unwrap_or(f64::NAN)));
                series.rows.push(row);
            }
        }
    }

    /// Applies a stage's start settings and fixes its length in steps.
    fn start_stage(&mut self, stage: &StageSpec) -> Result<(), RunError> {
        let field = format!("stage `{}`", stage.name);
        if let Some(dt) = stage.dt {
            self.sim.set_dt(dt).map_err(|e| ConfigError::invalid(format!("{field}.dt"), dt, e.to_string()))?;
        }
        for (names, frozen) in [(&stage.freeze, true), (&stage.release, false)] {
            for name in names {
                let kind = self.sim.scene().type_index(&format!("{field}.freeze"), name)?;
                self.sim.set_frozen_type(kind, frozen)?;
            }
        }
        let time = self.sim.time();
        for p in self.sim.providers_mut() {
            p.on_stage(&stage.name, time);
        }
        self.state.length = match (stage.duration, stage.steps) {
            (Some(d), _) => (d / self.sim.dt()).round().max(1.0) as u64,
            (None, Some(s)) => s,
            (None, None) => 0,
        };
        self.state.start_time = time;
        self.state.start_step = self.sim.step_count();
        self.state.started = true;
        self.state.removed.clear();
        self.state.inserted.clear();
        Ok(())
    }

    /// The first of the stage's conditions that holds, described.
    fn holding_condition(&self, stage: &StageSpec) -> Result<Option<String>, ConfigError> {
        for c in &stage.until {
            let value =
                if c.quantity == "stage_time" { Some(self.sim.time() - self.state.start_time) } else { self.sim.observe(&c.quantity) };
            let Some(v) = value else {
                return Err(unknown_quantity(&stage.name, &c.quantity, &self.sim));
            };
            if c.holds(v) {
                let (op, x) = if c.below.is_some_and(|b| v < b) { ("<", c.below) } else { (">", c.above) };
                return Ok(Some(format!("{} = {v:.3e} {op} {:e}", c.quantity, x.unwrap_or_default())));
            }
        }
        Ok(None)
    }

    fn count_removed(&mut self, name: &str, n: u64) {
        add_count(&mut self.state.removed, name, n);
    }

    /// Lets every active `[[factory]]` insert what its rate asks for by now.
    fn run_factories(&mut self, stage: &str) -> Result<(), RunError> {
        let factories = self.model.scene().factories.clone();
        for (k, f) in factories.iter().enumerate() {
            let state = &mut self.state.factories[k];
            if state.inserted >= f.count || f.stage.as_deref().is_some_and(|s| s != stage) {
                continue;
            }
            let now = self.sim.time();
            let started = *state.started.get_or_insert(now - self.sim.dt());
            if !self.sim.step_count().is_multiple_of(f.every) {
                continue;
            }
            let due = ((f.rate * (now - started)).floor() as u64).min(f.count);
            if due <= state.inserted {
                continue;
            }
            let want = due - state.inserted;
            let p = self.sim.particles();
            let obstacles: Vec<_> = p.pos.iter().copied().zip(p.radius.iter().copied()).collect();
            let placed = place_random(&f.region, want, &f.radius, &mut state.rng, &obstacles, 50 * want + 100);
            let kind = self.sim.scene().type_index(&format!("factory `{}`.type", f.name), &f.kind)?;
            let new: Vec<_> = placed
                .iter()
                .map(|&(position, radius)| crate::particles::NewParticle {
                    kind,
                    position,
                    radius,
                    velocity: crate::math::vec3(f.velocity),
                    angular_velocity: crate::math::Vec3::zeros(),
                    frozen: false,
                })
                .collect();
            if !new.is_empty() {
                self.sim.insert_particles(&new)?;
                self.state.factories[k].inserted += new.len() as u64;
                add_count(&mut self.state.inserted, &f.name, new.len() as u64);
            }
        }
        Ok(())
    }
}

fn add_count(list: &mut Vec<(String, u64)>, name: &str, n: u64) {
    if n == 0 {
        return;
    }
    match list.iter_mut().find(|(r, _)| r == name) {
        Some(e) => e.1 += n,
        None => list.push((name.to_string(), n)),
    }
}

/// A stage condition names a quantity that nothing measures.
fn unknown_quantity(stage: &str, quantity: &str, sim: &Simulation) -> ConfigError {
    ConfigError::Unknown {
        field: format!("stage `{stage}`.until.quantity"),
        what: "quantity".into(),
        name: quantity.into(),
        known: std::iter::once("stage_time".to_string()).chain(sim.observables()).collect::<Vec<_>>().join(", "),
    }
}

/// Where [`Experiment::save`] keeps the runner state it replaced: `<name>.prev.json`.
fn previous_state_path(checkpoint: &Path) -> PathBuf {
    let stem = checkpoint.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    checkpoint.with_file_name(format!("{stem}.prev.json"))
}
