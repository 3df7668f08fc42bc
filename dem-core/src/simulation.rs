//! The simulation: state, one time step, runs with output and checkpoints.
//!
//! One step (velocity Verlet, as LIGGGHTS `nve/sphere`): half kick of v and w with the
//! last forces, drift of x; rebuild the pair list if some particle moved more than half
//! the skin; contact forces of every pair, summed per particle in an order that does
//! not depend on the thread count (see `pair_pass`); forces of the providers (walls,
//! bonds); gravity and the second half kick; stability check.

use crate::contact::batch::{BatchParams, BatchRolling, ContactBatch};
use crate::contact::{ContactKinematics, ContactLaw, ContactLoad, EffectRegistry};
use crate::domain::Domain;
use crate::energy::EnergyBudget;
use crate::error::{ConfigError, RunError};
use crate::integrate::{Drift, Kick, KickReport};
use crate::material::MaterialTable;
use crate::math::{Vec3, vec3};
use crate::neighbour::{BLOCK, NeighbourSearch};
use crate::output::pvd::PvdEntry;
use crate::output::vtk::{Cells, Field, FieldData, Frame, snapshot_frame};
use crate::output::{FrameSeries, write_atomic};
use crate::pair_pass::{APART, Arrays, PairContext, PairData, SLIDING, STICKING, Schedule};
use crate::particles::{ParticleId, Particles};
use crate::provider::{ForceProvider, StepContext};
use crate::scene::Scene;
use crate::timestep::{hertz_time, rayleigh_time};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The stable time-step limit and what sets it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeStepLimit {
    /// Smallest Rayleigh time over the particles [s].
    pub rayleigh: f64,
    /// Smallest Hertz collision time at `run.max_velocity` [s].
    pub hertz: f64,
    /// Limits of force providers (bonds ...) [s], with reasons.
    pub providers: Vec<(f64, String)>,
    /// Safety factor applied.
    pub safety: f64,
}

impl TimeStepLimit {
    /// The largest allowed step: safety x the smallest time scale [s].
    pub fn limit(&self) -> f64 {
        self.providers.iter().map(|p| p.0).fold(self.rayleigh.min(self.hertz), f64::min) * self.safety
    }

    /// Which time scale sets the limit.
    pub fn reason(&self) -> String {
        let mut best = (self.rayleigh, "Rayleigh time".to_string());
        if self.hertz < best.0 {
            best = (self.hertz, "Hertz collision time".into());
        }
        for p in &self.providers {
            if p.0 < best.0 {
                best = p.clone();
            }
        }
        format!("{} x {} {:e} s", self.safety, best.1, best.0)
    }
}

/// A DEM simulation built from a [`Scene`].
///
/// ```
/// use dem_core::{EffectRegistry, Scene, Simulation};
/// let scene = Scene::from_toml(r#"
///     [domain]
///     lo = [-0.01, -0.01, 0.0]
///     hi = [0.01, 0.01, 0.02]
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
///     radius = 0.001
///     positions = [[0.0, 0.0, 0.005]]
/// "#).unwrap();
/// let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
/// let steps = (0.01 / sim.dt()).round() as u64;
/// sim.run_steps(steps).unwrap();
/// // Free fall: v = g t.
/// let v = sim.particles().vel[0].z;
/// assert!((v + 9.81 * sim.time()).abs() < 1e-9);
/// ```
pub struct Simulation {
    scene: Scene,
    domain: Domain,
    gravity: Vec3,
    dt: f64,
    time: f64,
    step: u64,
    particles: Particles,
    frozen: Vec<bool>,
    laws: Vec<ContactLaw>,
    law_index: Vec<u16>,
    ntypes: usize,
    stride: usize,
    search: NeighbourSearch,
    state: Vec<f64>,
    touch: Vec<u8>,
    schedule: Schedule,
    batch: Vec<Option<BatchParams>>,
    batch_rolling: BatchRolling,
    timings: StepTimings,
    vel_pred: Vec<Vec3>,
    omega_pred: Vec<Vec3>,
    /// Whether the next drift moves some particle beyond half the skin, as the last
    /// kick predicted (`None`: unknown, the state has been changed since).
    next_far: Option<bool>,
    index_by_id: Vec<u32>,
    damping_loss: f64,
    friction_loss: f64,
    limit: TimeStepLimit,
    providers: Vec<Box<dyn ForceProvider>>,
    pool: Arc<rayon::ThreadPool>,
    threads: usize,
    series: Option<FrameSeries>,
}

/// What a checkpoint holds: the complete state, so a resumed run continues
/// bit-identically.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    format: u32,
    scene_hash: u64,
    time: f64,
    step: u64,
    dt: f64,
    particles: Particles,
    search: NeighbourSearch,
    state: Vec<f64>,
    /// What `contacts()` needs to repeat the last forces (absent from older files).
    #[serde(default)]
    touch: Vec<u8>,
    #[serde(default)]
    vel_pred: Vec<Vec3>,
    #[serde(default)]
    omega_pred: Vec<Vec3>,
    damping_loss: f64,
    friction_loss: f64,
    series: Option<(usize, Vec<PvdEntry>)>,
    providers: Vec<serde_json::Value>,
}

impl Simulation {
    /// Builds a simulation: validates the scene, builds the contact laws of every pair
    /// of particle types, generates the particles, checks the time step, builds the
    /// pair list and computes the initial forces.
    pub fn from_scene(scene: &Scene, registry: &EffectRegistry) -> Result<Self, ConfigError> {
        scene.domain.validate()?;
        let materials = MaterialTable::new(scene.materials.clone(), scene.interactions.clone())?;
        if scene.particle_types.is_empty() {
            return Err(ConfigError::invalid("particle_type", "none", "define at least one [[particle_type]] with a name and a material"));
        }
        let mut type_material = Vec::new();
        for (k, t) in scene.particle_types.iter().enumerate() {
            type_material.push(materials.index(&format!("particle_type[{k}].material"), &t.material)?);
        }
        let new = scene.generate_particles()?;
        let ntypes = scene.particle_types.len();
        let present: Vec<bool> = (0..ntypes).map(|t| new.iter().any(|p| p.kind as usize == t)).collect();
        // One law per unordered pair of types that occur.
        let mut laws = Vec::new();
        let mut law_index = vec![u16::MAX; ntypes * ntypes];
        for a in 0..ntypes {
            for b in a..ntypes {
                if !(present[a] && present[b]) {
                    continue;
                }
                let (ta, tb) = (&scene.particle_types[a], &scene.particle_types[b]);
                let pair = materials.pair(type_material[a], type_material[b], false)?;
                let spec = scene.law_for(&ta.name, &tb.name);
                let law = ContactLaw::build(&spec, &pair, registry, &format!("contact (types {} and {})", ta.name, tb.name))?;
                law_index[a * ntypes + b] = laws.len() as u16;
                law_index[b * ntypes + a] = laws.len() as u16;
                laws.push(law);
            }
        }
        let stride = laws.iter().map(|l| l.state_len()).max().unwrap_or(0);
        let (batch, batch_rolling) = Self::batch_plan(&laws);
        let mut particles = Particles::default();
        for p in &new {
            particles.push(p, materials.materials()[type_material[p.kind as usize]].density)?;
        }
        let r_max = particles.radius.iter().copied().fold(0.0, f64::max);
        let reach = laws.iter().map(|l| l.reach(r_max)).fold(0.0, f64::max);
        let skin = match scene.run.skin {
            Some(s) => crate::error::positive("run.skin", s)?,
            None => 0.2 * r_max.max(f64::MIN_POSITIVE),
        };
        // Time-step limit.
        let run = &scene.run;
        crate::error::in_range("run.safety", run.safety, 1e-6, 1.0)?;
        crate::error::positive("run.max_velocity", run.max_velocity)?;
        let mut rayleigh = f64::INFINITY;
        let mut r_min_type = vec![f64::INFINITY; ntypes];
        for i in 0..particles.len() {
            let k = particles.kind[i] as usize;
            let m = &materials.materials()[type_material[k]];
            rayleigh = rayleigh.min(rayleigh_time(particles.radius[i], m.density, m.shear(), m.poisson));
            r_min_type[k] = r_min_type[k].min(particles.radius[i]);
        }
        let mut hertz = f64::INFINITY;
        for a in 0..ntypes {
            for b in a..ntypes {
                if !(present[a] && present[b]) {
                    continue;
                }
                let (ma, mb) = (&materials.materials()[type_material[a]], &materials.materials()[type_material[b]]);
                let (ra, rb) = (r_min_type[a], r_min_type[b]);
                let mass = |m: &crate::Material, r: f64| m.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
                let (xa, xb) = (mass(ma, ra), mass(mb, rb));
                let pair = materials.pair(type_material[a], type_material[b], false)?;
                hertz = hertz.min(hertz_time(xa * xb / (xa + xb), ra * rb / (ra + rb), pair.e_eff, run.max_velocity));
            }
        }
        let limit = TimeStepLimit { rayleigh, hertz, providers: Vec::new(), safety: run.safety };
        let dt = match run.dt {
            Some(dt) => crate::error::positive("run.dt", dt)?,
            None if limit.limit().is_finite() => limit.limit(),
            None => return Err(ConfigError::invalid("run.dt", "missing", "give run.dt: there are no particles to derive it from")),
        };
        Self::check_dt(dt, &limit, run.allow_large_time_step)?;
        let threads = if run.threads == 0 { rayon::current_num_threads() } else { run.threads };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| ConfigError::invalid("run.threads", threads, format!("could not start the thread pool: {e}")))?;
        for (i, p) in particles.pos.iter().enumerate() {
            if !scene.domain.contains(p) {
                return Err(ConfigError::invalid(
                    format!("particle {} position", particles.id[i]),
                    format!("{:?}", crate::math::arr3(p)),
                    "lies outside the domain; enlarge [domain] or move the particle source",
                ));
            }
        }
        let mut sim = Simulation {
            scene: scene.clone(),
            domain: scene.domain,
            gravity: vec3(scene.gravity),
            dt,
            time: 0.0,
            step: 0,
            particles,
            frozen: Vec::new(),
            laws,
            law_index,
            ntypes,
            stride,
            search: NeighbourSearch::new(skin, reach),
            state: Vec::new(),
            touch: Vec::new(),
            schedule: Schedule::default(),
            batch,
            batch_rolling,
            timings: StepTimings::default(),
            vel_pred: Vec::new(),
            omega_pred: Vec::new(),
            next_far: None,
            index_by_id: Vec::new(),
            damping_loss: 0.0,
            friction_loss: 0.0,
            limit,
            providers: Vec::new(),
            pool: Arc::new(pool),
            threads,
            series: None,
        };
        let pool = sim.pool.clone();
        pool.install(|| {
            sim.rebuild()?;
            sim.compute_forces(false);
            Ok::<(), ConfigError>(())
        })?;
        Ok(sim)
    }

    /// Which laws run through the batched kernel: the core laws with the rolling model
    /// of the first of them (laws with another rolling model run pair by pair), on CPUs
    /// where the kernel is vectorised (`DEM_SIMD=portable` turns batching off).
    fn batch_plan(laws: &[ContactLaw]) -> (Vec<Option<BatchParams>>, BatchRolling) {
        if !ContactBatch::accelerated() {
            return (vec![None; laws.len()], BatchRolling::None);
        }
        let rolling = laws.iter().find_map(|l| l.batch_params()).map_or(BatchRolling::None, |(_, r)| r);
        let batch = laws.iter().map(|l| l.batch_params().filter(|(_, r)| *r == rolling).map(|(p, _)| p)).collect();
        (batch, rolling)
    }

    /// Runs every contact through its law's effect list, one pair at a time, instead of
    /// the batched kernel (to check one against the other; results are bit-identical).
    pub fn without_batching(mut self) -> Self {
        self.batch.iter_mut().for_each(|b| *b = None);
        self
    }

    fn check_dt(dt: f64, limit: &TimeStepLimit, allow: bool) -> Result<(), ConfigError> {
        if dt > limit.limit() {
            if allow {
                eprintln!(
                    "warning: run.dt = {dt:e} s exceeds the stable limit {:e} s ({}); running anyway as allowed",
                    limit.limit(),
                    limit.reason()
                );
            } else {
                return Err(ConfigError::UnstableTimeStep { dt, limit: limit.limit(), reason: limit.reason() });
            }
        }
        Ok(())
    }

    /// Adds a force provider (walls, bonds). Its time-step limit is checked against
    /// the current step, and the forces are recomputed with it.
    pub fn add_provider(&mut self, provider: Box<dyn ForceProvider>) -> Result<(), ConfigError> {
        if let Some(l) = provider.stable_time_step(&self.particles) {
            self.limit.providers.push(l);
        }
        Self::check_dt(self.dt, &self.limit, self.scene.run.allow_large_time_step)?;
        self.providers.push(provider);
        let pool = self.pool.clone();
        pool.install(|| self.compute_forces(false));
        Ok(())
    }

    /// The force providers.
    pub fn providers(&self) -> &[Box<dyn ForceProvider>] {
        &self.providers
    }

    /// The force providers, mutable (e.g. to change a wall's motion).
    pub fn providers_mut(&mut self) -> &mut [Box<dyn ForceProvider>] {
        &mut self.providers
    }

    /// The scene the simulation was built from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The particles (dense order changes at pair-list rebuilds; use ids to follow one).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Time step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Changes the time step (e.g. a settling run at a large step, then a measured run
    /// at a small one); refused above the stable limit unless the scene allows it.
    pub fn set_dt(&mut self, dt: f64) -> Result<(), ConfigError> {
        crate::error::positive("dt", dt)?;
        Self::check_dt(dt, &self.limit, self.scene.run.allow_large_time_step)?;
        self.dt = dt;
        self.next_far = None;
        Ok(())
    }

    /// The stable time-step limit and its parts.
    pub fn time_step_limit(&self) -> &TimeStepLimit {
        &self.limit
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps done.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The domain.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Gravity [m/s^2].
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// The neighbour search (pair list, skin, number of builds).
    pub fn neighbour_search(&self) -> &NeighbourSearch {
        &self.search
    }

    /// Dense index of the particle with stable id `id`.
    pub fn index_of(&self, id: ParticleId) -> Option<usize> {
        self.index_by_id.get(id as usize).filter(|&&i| i != u32::MAX).map(|&i| i as usize)
    }

    /// Sets the velocity of particle `id` (takes effect from the next step).
    pub fn set_velocity(&mut self, id: ParticleId, v: Vec3) {
        if let Some(i) = self.index_of(id)
            && !self.particles.is_frozen(i)
        {
            self.particles.vel[i] = v;
            self.next_far = None;
        }
    }

    /// Sets the angular velocity of particle `id`.
    pub fn set_angular_velocity(&mut self, id: ParticleId, w: Vec3) {
        if let Some(i) = self.index_of(id)
            && !self.particles.is_frozen(i)
        {
            self.particles.omega[i] = w;
            self.next_far = None;
        }
    }

    /// Sets the position of particle `id` and rebuilds the pair list.
    pub fn set_position(&mut self, id: ParticleId, x: Vec3) -> Result<(), ConfigError> {
        if let Some(i) = self.index_of(id) {
            self.particles.pos[i] = x;
            let pool = self.pool.clone();
            pool.install(|| {
                self.rebuild()?;
                self.compute_forces(false);
                Ok::<(), ConfigError>(())
            })?;
        }
        Ok(())
    }

    /// The contact law between particle types `a` and `b`.
    pub fn law(&self, a: u16, b: u16) -> Option<&ContactLaw> {
        let k = self.law_index[a as usize * self.ntypes + b as usize];
        self.laws.get(k as usize)
    }

    /// Rebuilds the pair list: wraps periodic positions, reorders particles by cell
    /// and carries every contact's history over by the ids of its two particles.
    fn rebuild(&mut self) -> Result<(), ConfigError> {
        let n = self.particles.len();
        for x in self.particles.pos.iter_mut() {
            self.domain.wrap(x);
        }
        let saved = self.histories_by_id();
        let old_state = std::mem::take(&mut self.state);
        let r_max = self.particles.radius.iter().copied().fold(0.0, f64::max);
        let (grid, order) = self.search.plan(&self.domain, &self.particles.pos, r_max)?;
        self.particles.permute(&order);
        self.index_by_id = self.particles.index_of_ids();
        if self.vel_pred.len() == n {
            self.vel_pred = order.iter().map(|&o| self.vel_pred[o as usize]).collect();
            self.omega_pred = order.iter().map(|&o| self.omega_pred[o as usize]).collect();
        }
        for p in self.providers.iter_mut() {
            p.on_reorder(&order, &self.particles);
        }
        self.frozen = (0..n).map(|i| self.particles.is_frozen(i)).collect();
        self.search.build(&grid, &self.domain, &self.particles.pos, &self.particles.radius, &self.frozen);
        for p in self.providers.iter_mut() {
            p.on_list_build(&self.particles, 0.5 * self.search.skin);
        }
        self.state = vec![0.0; self.search.list.len() * self.stride];
        self.carry_histories(&saved, &old_state, |id| id);
        self.reset_pair_buffers();
        Ok(())
    }

    /// Every pair of the list with a history: (smaller id, larger id) -> (whether the
    /// pair's first particle has the smaller id, pair index).
    fn histories_by_id(&self) -> HashMap<(ParticleId, ParticleId), (bool, usize)> {
        let stride = self.stride;
        let mut saved = HashMap::new();
        if stride > 0 && !self.search.list.is_empty() {
            let firsts = self.search.list.firsts();
            for (k, (&i, &j)) in firsts.iter().zip(&self.search.list.neighbours).enumerate() {
                if self.state[k * stride..(k + 1) * stride].iter().any(|&x| x != 0.0) {
                    let (a, b) = (self.particles.id[i as usize], self.particles.id[j as usize]);
                    saved.insert((a.min(b), a.max(b)), (a < b, k));
                }
            }
        }
        saved
    }

    /// Copies the histories `saved` (of [`histories_by_id`](Self::histories_by_id),
    /// pointing into `old_state`) to the pairs of the current list whose particles map
    /// to a saved pair by `origin`, turned round where the pair's order is reversed.
    fn carry_histories(
        &mut self,
        saved: &HashMap<(ParticleId, ParticleId), (bool, usize)>,
        old_state: &[f64],
        origin: impl Fn(ParticleId) -> ParticleId,
    ) {
        let stride = self.stride;
        if saved.is_empty() {
            return;
        }
        let firsts = self.search.list.firsts();
        for (k, (&i, &j)) in firsts.iter().zip(&self.search.list.neighbours).enumerate() {
            let (a, b) = (origin(self.particles.id[i as usize]), origin(self.particles.id[j as usize]));
            if let Some(&(old_first_smaller, old_k)) = saved.get(&(a.min(b), a.max(b))) {
                let li = self.law_index[self.particles.kind[i as usize] as usize * self.ntypes + self.particles.kind[j as usize] as usize];
                let dst = &mut self.state[k * stride..(k + 1) * stride];
                dst.copy_from_slice(&old_state[old_k * stride..(old_k + 1) * stride]);
                if old_first_smaller != (a < b) {
                    self.laws[li as usize].swap_state(dst);
                }
            }
        }
    }

    /// Takes over the contact histories (tangential and rolling springs) of `source`,
    /// a simulation with the same particle types and contact laws: every pair whose two
    /// particles copy a pair of `source` gets that pair's history, where `origin[id]`
    /// is the id in `source` of the particle that particle `id` copies. A bed tiled from
    /// a settled one then starts settled, instead of relaxing from unloaded springs.
    /// Forces are recomputed.
    ///
    /// ```
    /// use dem_core::{EffectRegistry, Scene, Simulation};
    /// // Two touching beads sliding past each other: the tangential spring loads.
    /// let scene = Scene::from_toml(r#"
    ///     gravity = [0.0, 0.0, 0.0]
    ///     [domain]
    ///     lo = [-0.01, -0.01, -0.01]
    ///     hi = [0.01, 0.01, 0.01]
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
    ///     static_friction = 0.5
    ///     [[particles]]
    ///     kind = "list"
    ///     type = "bead"
    ///     radius = 0.001
    ///     positions = [[0.0, 0.0, 0.0], [0.0019999, 0.0, 0.0]]
    ///     velocities = [[0.0, 0.001, 0.0], [0.0, -0.001, 0.0]]
    /// "#).unwrap();
    /// let registry = EffectRegistry::with_core();
    /// let mut source = Simulation::from_scene(&scene, &registry).unwrap();
    /// source.run_steps(20).unwrap();
    /// let fresh = Simulation::from_scene(&scene, &registry).unwrap();
    /// let mut copy = Simulation::from_scene(&scene, &registry).unwrap();
    /// copy.adopt_contact_history(&source, &[0, 1]).unwrap();
    /// // Same overlap, but the copy's contact also stores the source's loaded spring.
    /// let elastic = |s: &Simulation| s.energy().contact_elastic;
    /// assert!(elastic(&copy) > elastic(&fresh) && elastic(&fresh) > 0.0);
    /// assert!(copy.adopt_contact_history(&source, &[0]).is_err(), "one origin per particle");
    /// ```
    pub fn adopt_contact_history(&mut self, source: &Simulation, origin: &[ParticleId]) -> Result<(), ConfigError> {
        if source.stride != self.stride || source.ntypes != self.ntypes {
            return Err(ConfigError::invalid(
                "source",
                format!("{} history slots, {} particle types", source.stride, source.ntypes),
                format!("a simulation with the same particle types and laws ({} slots, {} types)", self.stride, self.ntypes),
            ));
        }
        let ids = self.index_by_id.len();
        if origin.len() != ids || origin.iter().any(|&o| source.index_of(o).is_none()) {
            return Err(ConfigError::invalid(
                "origin",
                format!("{} entries", origin.len()),
                format!("one id of a particle of the source per particle id of this simulation ({ids})"),
            ));
        }
        let saved = source.histories_by_id();
        self.carry_histories(&saved, &source.state, |id| origin[id as usize]);
        self.reset_pair_buffers();
        let pool = self.pool.clone();
        pool.install(|| self.compute_forces(false));
        Ok(())
    }

    /// Sizes the per-pair buffers for the current list. Pairs that carry history count
    /// as touching until their next evaluation, so that a contact which ended while
    /// the list was rebuilt (or the run was checkpointed) still has its history dropped.
    fn reset_pair_buffers(&mut self) {
        let (npairs, stride) = (self.search.list.len(), self.stride);
        let loaded = |k: usize| self.state[k * stride..(k + 1) * stride].iter().any(|&x| x != 0.0);
        self.touch = (0..npairs).map(|k| if loaded(k) { STICKING } else { APART }).collect();
        self.schedule = Schedule::new(&self.search.list);
    }

    /// Contact forces of every pair, summed per particle. With `account` the dissipated
    /// energy is added to the budget; `zeroed`: the force and torque sums are already
    /// zero (the first half kick clears them); `drift = Some((dt / 2, dt))`: the first
    /// half kick and drift are done inside the pair loop, block by block
    /// ([`PairContext::run`]; only when the last kick found that no list build is due).
    /// With [`Springs::Hold`] the springs do not advance (set-up).
    fn pair_forces(&mut self, account: bool, zeroed: bool, drift: Option<(f64, f64)>, springs: Springs) {
        let n = self.particles.len();
        if self.vel_pred.len() != n {
            // Set-up or restart: no prediction yet, the current velocities stand in.
            self.vel_pred.clone_from(&self.particles.vel);
            self.omega_pred.clone_from(&self.particles.omega);
        }
        let Simulation { particles: p, search, laws, law_index, ntypes, stride, state, touch, domain, dt, vel_pred, omega_pred, .. } = self;
        let ctx = PairContext {
            list: &search.list,
            schedule: &self.schedule,
            shifts: domain.image_shifts(),
            laws,
            batch: &self.batch,
            rolling: self.batch_rolling,
            law_index,
            ntypes: *ntypes,
            stride: *stride,
            periodic: domain.any_periodic(),
            dt: *dt,
            spring_dt: springs.dt(*dt),
            reach: search.reach,
        };
        if drift.is_none() {
            if !zeroed {
                p.force.par_iter_mut().for_each(|f| *f = Vec3::zeros());
                p.torque.par_iter_mut().for_each(|t| *t = Vec3::zeros());
            }
            p.coordination.par_iter_mut().for_each(|c| *c = 0);
        }
        let arrays = Arrays::new(p, vel_pred, omega_pred);
        let pairs = PairData { base: 0, touch, state };
        let (dl, fl) = ctx.run(&arrays, pairs, drift);
        if account {
            self.damping_loss += dl;
            self.friction_loss += fl;
        }
    }

    /// All forces at the current state, without moving anything (set-up, a provider
    /// added, a particle moved, histories adopted): the springs hold their histories
    /// (no increment; limits such as the rolling torque's still use the time step), so
    /// set-up does not load them. A spring beyond the Coulomb cap is capped for the
    /// force but kept as it was, and marked as sticking, so that
    /// [`contacts`](Self::contacts) repeats this very evaluation. Mid-run this is not
    /// the force a step would have applied: a sliding contact gets its dashpot back.
    fn compute_forces(&mut self, account: bool) {
        let kept = self.state.clone();
        self.pair_forces(account, false, None, Springs::Hold);
        let stride = self.stride;
        for (k, t) in self.touch.iter_mut().enumerate().filter(|(_, t)| **t != APART) {
            self.state[k * stride..(k + 1) * stride].copy_from_slice(&kept[k * stride..(k + 1) * stride]);
            *t = STICKING;
        }
        self.provider_forces(Springs::Hold);
        self.gather(false);
    }

    /// Forces of the providers (walls, bonds), added straight onto the contact sums.
    /// The sums are lent to the providers, so `particles.force`/`torque` are empty for
    /// the duration of `add_forces` (they are incomplete then anyway).
    fn provider_forces(&mut self, springs: Springs) {
        if self.providers.is_empty() {
            return;
        }
        let mut force = std::mem::take(&mut self.particles.force);
        let mut torque = std::mem::take(&mut self.particles.torque);
        let ctx = StepContext { step: self.step + 1, time: self.time + self.dt, dt: self.dt, spring_dt: springs.dt(self.dt) };
        for prov in self.providers.iter_mut() {
            if let Err(e) = prov.add_forces(&ctx, &self.particles, &mut force, &mut torque) {
                eprintln!("warning: provider {}: {e}", prov.name());
            }
        }
        self.particles.force = force;
        self.particles.torque = torque;
    }

    /// Adds gravity to the force sums (contacts and providers); with `kick` it also
    /// applies the second half kick and returns the first particle (dense index) whose
    /// state is unstable. Either way it predicts whether the next drift uses up the skin
    /// (`next_far`).
    fn gather(&mut self, kick: bool) -> Option<usize> {
        let g = self.gravity;
        let (dt, domain) = (self.dt, &self.domain);
        let limit = 0.25 * self.search.skin * self.search.skin;
        let reference = &self.search.ref_pos;
        let complete = reference.len() == self.particles.len();
        let p = &mut self.particles;
        let (mass, inv_mass, inv_inertia, radius, pos) = (&p.mass, &p.inv_mass, &p.inv_inertia, &p.radius, &p.pos);
        let reports: Vec<KickReport> =
            p.force
                .par_chunks_mut(BLOCK)
                .zip(p.torque.par_chunks(BLOCK))
                .zip(p.vel.par_chunks_mut(BLOCK))
                .zip(p.omega.par_chunks_mut(BLOCK))
                .enumerate()
                .map(|(b, (((fs, ts), vs), ws))| {
                    let rows = b * BLOCK..b * BLOCK + fs.len();
                    let reference = if complete { &reference[rows.clone()] } else { &[][..] };
                    let (mass, inv_mass, inv_inertia) = (&mass[rows.clone()], &inv_mass[rows.clone()], &inv_inertia[rows.clone()]);
                    let (radius, pos) = (&radius[rows.clone()], &pos[rows]);
                    let report = Kick { force: fs, torque: ts, vel: vs, omega: ws, mass, inv_mass, inv_inertia, radius, pos, reference }
                        .run(g, 0.5 * dt, kick, dt, limit, domain);
                    KickReport { first_bad: report.first_bad.map(|o| b * BLOCK + o), ..report }
                })
                .collect();
        self.next_far = Some(reports.iter().any(|r| r.next_far));
        reports.iter().find_map(|r| r.first_bad)
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<(), RunError> {
        let pool = self.pool.clone();
        pool.install(|| self.step_inner())
    }

    /// Advances `n` steps.
    pub fn run_steps(&mut self, n: u64) -> Result<(), RunError> {
        let pool = self.pool.clone();
        pool.install(|| {
            for _ in 0..n {
                self.step_inner()?;
            }
            Ok(())
        })
    }

    fn step_inner(&mut self) -> Result<(), RunError> {
        let t0 = Instant::now();
        let (dt, half) = (self.dt, 0.5 * self.dt);
        let n = self.particles.len();
        self.vel_pred.resize(n, Vec3::zeros());
        self.omega_pred.resize(n, Vec3::zeros());
        // The last kick predicted whether this drift uses up the skin. When it does not,
        // the drift runs block by block inside the pair loop, on particles still in the
        // caches (the same operations on the same numbers).
        if self.next_far.take() == Some(false) {
            self.pair_forces(true, true, Some((half, dt)), Springs::Advance);
            let t3 = Instant::now();
            self.timings.pairs += (t3 - t0).as_secs_f64();
            return self.finish_step(t3);
        }
        // First half kick and drift, checking on the way whether the skin is used up.
        let moved_far = {
            let p = &mut self.particles;
            let (im, ii) = (&p.inv_mass, &p.inv_inertia);
            let reference = &self.search.ref_pos;
            let limit = 0.25 * self.search.skin * self.search.skin;
            let complete = reference.len() == p.pos.len();
            let far: Vec<bool> = p
                .pos
                .par_chunks_mut(BLOCK)
                .zip(p.vel.par_chunks_mut(BLOCK))
                .zip(p.omega.par_chunks_mut(BLOCK))
                .zip(self.vel_pred.par_chunks_mut(BLOCK))
                .zip(self.omega_pred.par_chunks_mut(BLOCK))
                .zip(p.force.par_chunks_mut(BLOCK))
                .zip(p.torque.par_chunks_mut(BLOCK))
                .enumerate()
                .map(|(b, ((((((xs, vs), ws), vps), wps), fs), ts))| {
                    let rows = b * BLOCK..b * BLOCK + xs.len();
                    let reference = if complete { &reference[rows.clone()] } else { &[][..] };
                    let (inv_mass, inv_inertia) = (&im[rows.clone()], &ii[rows]);
                    Drift {
                        pos: xs,
                        vel: vs,
                        omega: ws,
                        vel_pred: vps,
                        omega_pred: wps,
                        force: fs,
                        torque: ts,
                        inv_mass,
                        inv_inertia,
                        reference,
                    }
                    .run(half, dt, limit)
                })
                .collect();
            far.into_iter().any(|x| x)
        };
        self.timings.separate_drifts += 1;
        let t1 = Instant::now();
        if moved_far {
            self.rebuild()?;
        }
        let t2 = Instant::now();
        self.pair_forces(true, true, None, Springs::Advance);
        let t3 = Instant::now();
        let tm = &mut self.timings;
        tm.kick_drift += (t1 - t0).as_secs_f64();
        tm.neighbour += (t2 - t1).as_secs_f64();
        tm.pairs += (t3 - t2).as_secs_f64();
        self.finish_step(t3)
    }

    /// The rest of a step after the pair loop (which ended at `t3`): providers, the
    /// second half kick, the clock and the providers' `after_step`.
    fn finish_step(&mut self, t3: Instant) -> Result<(), RunError> {
        let dt = self.dt;
        self.provider_forces(Springs::Advance);
        let t4 = Instant::now();
        let bad = self.gather(true);
        let t5 = Instant::now();
        let tm = &mut self.timings;
        tm.providers += (t4 - t3).as_secs_f64();
        tm.kick_check += (t5 - t4).as_secs_f64();
        tm.steps += 1;
        self.step += 1;
        self.time += dt;
        let ctx = StepContext { step: self.step, time: self.time, dt, spring_dt: dt };
        for prov in self.providers.iter_mut() {
            prov.after_step(&ctx, &self.particles)?;
        }
        match bad {
            None => Ok(()),
            Some(i) => Err(self.instability(i)),
        }
    }

    /// Describes why particle `i` (dense index) is unstable: its state is not finite,
    /// it has left the domain, or it moves more than a quarter of its radius per step.
    fn instability(&self, i: usize) -> RunError {
        let p = &self.particles;
        let (dt, domain) = (self.dt, &self.domain);
        let (x, v) = (&p.pos[i], &p.vel[i]);
        let (what, cause) = if !x.iter().chain(v.iter()).chain(p.omega[i].iter()).all(|c| c.is_finite()) {
            (
                "position or velocity is not finite".to_string(),
                "the time step is too large for the contact stiffness; lower run.dt (or run.safety)".to_string(),
            )
        } else if !domain.contains(x) {
            (
                format!("left the domain at {:?}", crate::math::arr3(x)),
                "a wall leaks or the domain is too small; check walls and [domain], or lower run.dt if it was shot out".into(),
            )
        } else {
            (
                format!("moves {:.3e} m per step, more than a quarter of its radius {:.3e} m", v.norm() * dt, p.radius[i]),
                format!(
                    "the time step is too large for the stiffness (limit {:e} s, {}) or an overlap was created; lower run.dt",
                    self.limit.limit(),
                    self.limit.reason()
                ),
            )
        };
        RunError::Unstable { step: self.step, time: self.time, particle: p.id[i], what, cause }
    }

    /// The energy budget now.
    pub fn energy(&self) -> EnergyBudget {
        let p = &self.particles;
        let mut e = EnergyBudget { dissipated_damping: self.damping_loss, dissipated_friction: self.friction_loss, ..Default::default() };
        for i in 0..p.len() {
            if p.is_frozen(i) {
                continue;
            }
            e.kinetic_translational += 0.5 * p.mass[i] * p.vel[i].norm_squared();
            e.kinetic_rotational += 0.5 * p.inertia(i) * p.omega[i].norm_squared();
            e.gravitational -= p.mass[i] * self.gravity.dot(&p.pos[i]);
        }
        // The springs as stored (the histories the last step left), with the stiffness
        // of the current overlap: an evaluation can cap a spring for its force, but the
        // loss accounting (`friction_loss`) books the stored spring.
        self.for_each_contact(|_, _, law, kin, state, load| {
            e.contact_elastic += law.stored_energy(kin, state, load);
        });
        for prov in &self.providers {
            let pe = prov.energy();
            e.provider_stored += pe.stored;
            e.provider_dissipated += pe.dissipated;
            e.work_in += pe.work_in;
        }
        e
    }

    /// Calls `f(i, j, law, kinematics, state, load)` for every touching pair of the last
    /// step, with its stored history `state` and the `load` of its law evaluated again
    /// with the springs held (`spring_dt` = 0, the history left as it is) and the
    /// kinematics that step's forces used: the predicted velocities, and for a sliding
    /// contact no tangential velocity, so that its dashpot stays off and the capped
    /// spring gives the force again.
    fn for_each_contact(&self, mut f: impl FnMut(usize, usize, &ContactLaw, &ContactKinematics, &[f64], &ContactLoad)) {
        let p = &self.particles;
        let list = &self.search.list;
        let prediction = self.vel_pred.len() == p.len();
        let mut scratch = Vec::new();
        for i in 0..p.len() {
            for k in list.offsets[i] as usize..list.offsets[i + 1] as usize {
                if self.touch[k] == APART {
                    continue;
                }
                let j = list.neighbours[k] as usize;
                let mut d = p.pos[i] - p.pos[j];
                self.domain.minimum_image(&mut d);
                let dist = d.norm();
                let m_eff = 1.0 / (p.inv_mass[i] + p.inv_mass[j]);
                let i_eff = 1.0 / (p.inv_inertia[i] + p.inv_inertia[j]);
                let mut kin = ContactKinematics::between(
                    d,
                    dist,
                    p.radius[i],
                    p.radius[j],
                    m_eff,
                    i_eff,
                    &p.vel[i],
                    &p.vel[j],
                    &p.omega[i],
                    &p.omega[j],
                    self.dt,
                );
                if prediction {
                    kin = kin.with_prediction([&self.vel_pred[i], &self.vel_pred[j], &self.omega_pred[i], &self.omega_pred[j]]);
                }
                if self.touch[k] == SLIDING {
                    kin.v_t_pred = Vec3::zeros();
                }
                kin.spring_dt = 0.0;
                let law = self.law(p.kind[i], p.kind[j]).expect("law exists");
                let state = &self.state[k * self.stride..k * self.stride + law.state_len()];
                scratch.clear();
                scratch.extend_from_slice(state);
                let load = law.evaluate(&kin, &mut scratch);
                f(i, j, law, &kin, state, &load);
            }
        }
    }

    /// The touching contacts of the last step, with their forces.
    ///
    /// The pair loop keeps no per-pair force (storing it cost 6 % of a
    /// million-particle step), so each force is evaluated again here, as LIGGGHTS's
    /// `compute pair/gran/local` does: at the positions and predicted velocities of the
    /// last force computation, with the spring histories it left and no spring
    /// increment; a contact that slid is evaluated without its
    /// tangential dashpot, which the Coulomb cap had switched off. That is the force
    /// applied, to rounding: the per-particle sums of these forces equal the particles'
    /// contact force sums (`tests/tests/invariants.rs`). To count contacts,
    /// [`contact_count`](Self::contact_count) evaluates nothing.
    pub fn contacts(&self) -> Vec<ContactRecord> {
        let p = &self.particles;
        let mut out = Vec::new();
        self.for_each_contact(|i, j, _, kin, _, load| {
            let fn_ = kin.normal * load.normal_force();
            out.push(ContactRecord {
                i: p.id[i],
                j: p.id[j],
                index_i: i,
                index_j: j,
                normal: kin.normal,
                normal_force: fn_,
                tangential_force: load.tangential,
            });
        });
        out
    }

    /// The number of touching contacts of the last step (`contacts().len()`).
    pub fn contact_count(&self) -> usize {
        self.touch.iter().filter(|&&t| t != APART).count()
    }

    /// A VTK frame of the particles.
    pub fn particle_frame(&self) -> Frame {
        snapshot_frame(&self.particles.snapshot(self.time))
    }

    /// A VTK frame of the contacts as line cells between particle centres, with
    /// normal and tangential force.
    pub fn contact_frame(&self) -> Frame {
        let contacts = self.contacts();
        let points = self.particles.pos.iter().map(crate::math::arr3).collect();
        let lines = contacts.iter().map(|c| [c.index_i as u32, c.index_j as u32]).collect();
        let cell_fields = vec![
            Field {
                name: "normal_force".into(),
                data: FieldData::Vectors(contacts.iter().map(|c| crate::math::arr3(&c.normal_force)).collect()),
            },
            Field {
                name: "tangential_force".into(),
                data: FieldData::Vectors(contacts.iter().map(|c| crate::math::arr3(&c.tangential_force)).collect()),
            },
            Field {
                name: "normal_force_magnitude".into(),
                data: FieldData::Scalars(contacts.iter().map(|c| c.normal_force.norm()).collect()),
            },
        ];
        Frame { points, cells: Cells::Lines(lines), point_fields: Vec::new(), cell_fields }
    }

    /// Writes one output frame (particles, contacts if asked, provider parts) into
    /// the series in `dir`, creating it on first use.
    pub fn write_frame(&mut self, dir: &Path) -> Result<Vec<PathBuf>, RunError> {
        if self.series.as_ref().is_none_or(|s| s.pvd_path().parent() != Some(dir)) {
            self.series = Some(FrameSeries::create(dir, &self.scene.output.prefix)?);
        }
        let mut parts: Vec<(String, Frame)> = vec![("particles".into(), self.particle_frame())];
        if self.scene.output.contacts {
            parts.push(("contacts".into(), self.contact_frame()));
        }
        for prov in &self.providers {
            parts.extend(prov.frames(&self.particles));
        }
        let refs: Vec<(&str, &Frame)> = parts.iter().map(|(n, f)| (n.as_str(), f)).collect();
        let time = self.time;
        Ok(self.series.as_mut().expect("series was just created").write_frame(time, &refs)?)
    }

    /// The `.pvd` index of the frames written so far, if any.
    pub fn pvd_path(&self) -> Option<&Path> {
        self.series.as_ref().map(|s| s.pvd_path())
    }

    /// Number of steps the scene's `[run]` asks for.
    pub fn scheduled_steps(&self) -> u64 {
        match (self.scene.run.steps, self.scene.run.duration) {
            (Some(s), _) => s,
            (None, Some(d)) => (d / self.dt).ceil() as u64,
            (None, None) => 0,
        }
    }

    /// Runs the scene's schedule from the current step: frames every `output.every`
    /// steps, checkpoints every `output.checkpoint_every` steps. `progress` is called
    /// after every step. On an instability the frames and checkpoint written so far
    /// are kept, and a last frame of the failing state is written for inspection.
    pub fn run(&mut self, mut progress: impl FnMut(&Simulation) + Send) -> Result<RunSummary, RunError> {
        let total = self.scheduled_steps();
        let out = self.scene.output.clone();
        let dir = out.dir.as_ref().map(PathBuf::from);
        let pool = self.pool.clone();
        let started = std::time::Instant::now();
        let first_step = self.step;
        let energy_start = self.energy();
        pool.install(|| {
            if let Some(d) = &dir
                && (self.step == 0 || self.series.is_none())
            {
                self.write_frame(d)?;
            }
            while self.step < total {
                if let Err(e) = self.step_inner() {
                    if let Some(d) = &dir {
                        let _ = self.write_frame(d);
                    }
                    return Err(e);
                }
                progress(self);
                if let Some(d) = &dir {
                    if (out.every > 0 && self.step.is_multiple_of(out.every)) || self.step == total {
                        self.write_frame(d)?;
                    }
                    if out.checkpoint_every > 0 && self.step.is_multiple_of(out.checkpoint_every) {
                        self.save_checkpoint(&d.join("checkpoint.json"))?;
                    }
                }
            }
            Ok(())
        })?;
        let seconds = started.elapsed().as_secs_f64();
        let steps = self.step - first_step;
        Ok(RunSummary {
            steps,
            time: self.time,
            seconds,
            particle_steps_per_second: (steps as f64 * self.particles.len() as f64) / seconds.max(1e-12),
            pvd: self.pvd_path().map(Path::to_path_buf),
            energy_start,
            energy: self.energy(),
            neighbour_builds: self.search.builds,
            timings: self.timings,
        })
    }

    /// Wall-clock time spent in each part of the steps taken since this simulation was
    /// made (or since [`reset_timings`](Self::reset_timings)).
    pub fn timings(&self) -> StepTimings {
        self.timings
    }

    /// Starts the [`timings`](Self::timings) afresh.
    pub fn reset_timings(&mut self) {
        self.timings = StepTimings::default();
    }

    /// Saves the complete state atomically (never a half-written file).
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), RunError> {
        let c = Checkpoint {
            format: 1,
            scene_hash: self.scene.hash(),
            time: self.time,
            step: self.step,
            dt: self.dt,
            particles: self.particles.clone(),
            search: self.search.clone(),
            state: self.state.clone(),
            touch: self.touch.clone(),
            vel_pred: self.vel_pred.clone(),
            omega_pred: self.omega_pred.clone(),
            damping_loss: self.damping_loss,
            friction_loss: self.friction_loss,
            series: self.series.as_ref().map(|s| (s.frames_written(), s.entries().to_vec())),
            providers: self.providers.iter().map(|p| p.checkpoint()).collect(),
        };
        let bytes =
            serde_json::to_vec(&c).map_err(|e| RunError::Checkpoint { path: path.display().to_string(), message: e.to_string() })?;
        write_atomic(path, &bytes)?;
        Ok(())
    }

    /// Restores the state saved by [`save_checkpoint`](Self::save_checkpoint) into a
    /// simulation built from the same scene (and with the same providers added).
    pub fn restore_checkpoint(&mut self, path: &Path) -> Result<(), RunError> {
        let err = |m: String| RunError::Checkpoint { path: path.display().to_string(), message: m };
        let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let c: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| err(format!("not a checkpoint of this version: {e}")))?;
        if c.scene_hash != self.scene.hash() {
            return Err(err("was written by a different scene; resume with the scene that wrote it".into()));
        }
        if c.providers.len() != self.providers.len() {
            return Err(err(format!("holds {} force providers, the simulation has {}", c.providers.len(), self.providers.len())));
        }
        if !c.search.list.is_consistent(c.particles.len()) || c.state.len() != c.search.list.len() * self.stride {
            return Err(err("holds a pair list or contact history that does not fit its particles (corrupt file)".into()));
        }
        for (p, s) in self.providers.iter_mut().zip(&c.providers) {
            p.restore(s).map_err(|m| err(format!("provider {}: {m}", p.name())))?;
        }
        self.vel_pred.clear();
        self.omega_pred.clear();
        self.next_far = None;
        self.time = c.time;
        self.step = c.step;
        self.dt = c.dt;
        self.particles = c.particles;
        self.index_by_id = self.particles.index_of_ids();
        self.search = c.search;
        if self.domain.any_periodic() && self.search.list.images.len() != self.search.list.len() {
            self.search.list.recompute_images(&self.domain, &self.particles.pos);
        }
        self.state = c.state;
        self.damping_loss = c.damping_loss;
        self.friction_loss = c.friction_loss;
        let n = self.particles.len();
        self.frozen = (0..n).map(|i| self.particles.is_frozen(i)).collect();
        self.reset_pair_buffers();
        // What `contacts()` repeats the last forces with (files that hold it).
        if c.touch.len() == self.touch.len() && c.vel_pred.len() == n && c.omega_pred.len() == n {
            self.touch = c.touch;
            self.vel_pred = c.vel_pred;
            self.omega_pred = c.omega_pred;
        }
        // The list came with the checkpoint: until its next build a particle stays within
        // half the skin of its reference position, so within that plus its distance from
        // the reference of where it is now.
        if self.search.ref_pos.len() == n {
            let moved = self.search.ref_pos.iter().zip(&self.particles.pos).map(|(r, x)| (x - r).norm()).fold(0.0, f64::max);
            for p in self.providers.iter_mut() {
                p.on_list_build(&self.particles, 0.5 * self.search.skin + moved);
            }
        }
        if let (Some((frames, entries)), Some(dir)) = (c.series, self.scene.output.dir.as_ref()) {
            self.series = Some(FrameSeries::resume(Path::new(dir), &self.scene.output.prefix, frames, entries));
        }
        Ok(())
    }

    /// How the pair loop is split for threads: (blocks of rows, far pairs evaluated on
    /// one thread after the parallel phases).
    pub fn pair_blocks(&self) -> (usize, usize) {
        (self.schedule.blocks(), self.schedule.far_pairs(&self.search.list))
    }

    /// Bytes of memory per particle held by the particle arrays, the pair list and
    /// the contact history (measured from the current sizes).
    pub fn bytes_per_particle(&self) -> f64 {
        let n = self.particles.len().max(1) as f64;
        let pairs = self.search.list.len() as f64;
        let particle = self.particles.bytes_per_particle() as f64
            + 24.0 /* ref_pos */
            + 48.0 /* predicted velocities */
            + 1.0 /* frozen */
            + 4.0 /* offsets */
            + self.schedule.bytes_per_particle();
        let images = if self.search.list.images.is_empty() { 0.0 } else { 1.0 };
        let per_pair = 4.0 /* neighbour */ + images + 1.0 /* touch */ + 8.0 * self.stride as f64;
        particle + per_pair * pairs / n
    }
}

/// Whether a force computation advances the contact springs by the time step.
#[derive(Clone, Copy)]
enum Springs {
    Advance,
    Hold,
}

impl Springs {
    /// How far the springs advance with time step `dt` ([`ContactKinematics::spring_dt`]).
    fn dt(self, dt: f64) -> f64 {
        match self {
            Springs::Advance => dt,
            Springs::Hold => 0.0,
        }
    }
}

/// One touching contact.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactRecord {
    /// Id of the first particle.
    pub i: ParticleId,
    /// Id of the second particle.
    pub j: ParticleId,
    /// Dense index of the first particle.
    pub index_i: usize,
    /// Dense index of the second particle.
    pub index_j: usize,
    /// Unit normal from j to i.
    pub normal: Vec3,
    /// Normal force on i [N].
    pub normal_force: Vec3,
    /// Tangential force on i [N].
    pub tangential_force: Vec3,
}

/// What a run did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Steps done in this run.
    pub steps: u64,
    /// Simulated time at the end [s].
    pub time: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Throughput.
    pub particle_steps_per_second: f64,
    /// The `.pvd` index, if output was written.
    pub pvd: Option<PathBuf>,
    /// Energy budget at the start of the run.
    pub energy_start: EnergyBudget,
    /// Energy budget at the end.
    pub energy: EnergyBudget,
    /// Pair-list builds so far.
    pub neighbour_builds: u64,
    /// Where the wall-clock time of the steps went (since the simulation was made).
    #[serde(default)]
    pub timings: StepTimings,
}

/// Wall-clock seconds spent in each part of the time steps, summed over steps (the
/// breakdown LIGGGHTS prints after a run as Pair / Neigh / Modify / Other).
///
/// ```
/// let t = dem_core::simulation::StepTimings { pairs: 3.0, kick_drift: 1.0, steps: 10, ..Default::default() };
/// assert_eq!(t.total(), 4.0);
/// assert_eq!(t.per_particle_step(t.pairs, 100), 3.0 / 1000.0);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepTimings {
    /// First half kick, drift and the skin check, in steps that need them in a pass of
    /// their own (a list build is due, or the state was changed between steps) [s].
    pub kick_drift: f64,
    /// Neighbour-list rebuilds (cell sort, list, history carry-over, schedule) [s].
    pub neighbour: f64,
    /// Contact forces: the pair loop, with the first half kick and drift of the steps
    /// that do them block by block inside it (most steps) [s].
    pub pairs: f64,
    /// Force providers (walls, bonds, ...) [s].
    pub providers: f64,
    /// Gravity, second half kick, the stability check and the prediction of the next
    /// skin check [s].
    pub kick_check: f64,
    /// Steps timed.
    pub steps: u64,
    /// Of these, the steps whose first half kick and drift ran in a pass of their own.
    #[serde(default)]
    pub separate_drifts: u64,
}

impl StepTimings {
    /// All parts together [s].
    pub fn total(&self) -> f64 {
        self.kick_drift + self.neighbour + self.pairs + self.providers + self.kick_check
    }

    /// `seconds` (one of the parts, or the total) per particle-step, for `particles`
    /// particles [s].
    pub fn per_particle_step(&self, seconds: f64, particles: usize) -> f64 {
        seconds / (self.steps.max(1) as f64 * particles.max(1) as f64)
    }
}

impl std::fmt::Display for StepTimings {
    /// One line: each part's share of the total.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total = self.total().max(1e-300);
        let parts = [
            ("pairs", self.pairs),
            ("neighbour", self.neighbour),
            ("providers", self.providers),
            ("kick+drift", self.kick_drift),
            ("kick+check", self.kick_check),
        ];
        write!(f, "{:.3} s in {} steps ({} with a separate drift):", self.total(), self.steps, self.separate_drifts)?;
        for (name, t) in parts {
            write!(f, " {name} {:.1} %", 100.0 * t / total)?;
        }
        Ok(())
    }
}
