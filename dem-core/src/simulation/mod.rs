//! The simulation: state, one time step, runs with output and checkpoints.
//!
//! One step (velocity Verlet, as LIGGGHTS `nve/sphere`): half kick of v and w with the
//! last forces, drift of x; rebuild the pair list if some particle moved more than half
//! the skin; contact forces of every pair, summed per particle in an order that does
//! not depend on the thread count (see `pair_pass`); forces of the providers (walls,
//! bonds); gravity and the second half kick; stability check.

use crate::contact::batch::{BatchKernel, BatchParams, BatchRolling, ContactBatch};
use crate::contact::{ContactKinematics, ContactLaw, ContactLoad, EffectRegistry};
use crate::domain::Domain;
use crate::energy::EnergyBudget;
use crate::error::{ConfigError, RunError};
use crate::integrate::{Drift, Kick, KickReport};
use crate::material::MaterialTable;
use crate::math::{Vec3, vec3};
use crate::neighbour::{BLOCK, NeighbourSearch};
use crate::output::FrameSeries;
use crate::output::pvd::PvdEntry;
use crate::output::vtk::{Cells, Field, FieldData, Frame, snapshot_frame};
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

mod access;
mod build;
mod checkpoint;
mod histories;
mod inspect;
mod run;
mod step;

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
        format!("{} x {} {:.3e} s", self.safety, best.1, best.0)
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
    batch_rolling: BatchKernel,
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
    /// The pool's other threads kept awake between a step's parallel passes.
    awake: crate::awake::Awake,
    threads: usize,
    series: Option<FrameSeries>,
    /// Particles removed so far, and the kinetic plus potential energy they took.
    removed_count: u64,
    removed_energy: f64,
    /// Per particle type: whether it has particles or a factory inserts some (the types
    /// with contact laws), and its density.
    in_use: Vec<bool>,
    type_density: Vec<f64>,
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
    /// Overlap r_i + r_j - |x_i - x_j| [m] (negative for a cohesive contact held
    /// beyond touching).
    pub overlap: f64,
    /// Effective radius R* = r_i r_j / (r_i + r_j) [m].
    pub r_eff: f64,
    /// Normal force along `normal`, repulsive positive (elastic + damping + cohesion) [N].
    pub normal_force_signed: f64,
    /// Hertz contact radius a = sqrt(R* overlap) [m] (0 apart; a JKR contact's radius
    /// is `dem_jkr::JkrCohesion::contact_radius`).
    pub contact_radius: f64,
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
    /// Of [`pairs`](Self::pairs), the time the pair loop's threads spent idle, summed
    /// over the threads [thread-seconds]: waiting for a neighbour block, done while
    /// another thread still worked, or waiting while one ran the far pairs. 0 on one
    /// thread. What two threads lose beyond it is each thread running slower.
    #[serde(default)]
    pub pair_idle: f64,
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
        if self.pair_idle > 0.0 {
            // Summed over the threads, against the pair loop's wall time.
            write!(f, " (pair loop: threads idle {:.1} % of its time, summed over them)", 100.0 * self.pair_idle / self.pairs.max(1e-300))?;
        }
        Ok(())
    }
}
