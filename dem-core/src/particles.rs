//! Particles as a structure of arrays with stable ids.
//!
//! Hot loops use dense indices (which change when particles are reordered by cell
//! for memory locality); users, output and contact history use the stable
//! [`ParticleId`].

use crate::error::{ConfigError, positive};
use crate::math::Vec3;
use crate::snapshot::Snapshot;
use serde::{Deserialize, Serialize};

/// Stable identity of a particle, unchanged by reordering.
pub type ParticleId = u64;

/// A named particle type: which material it is made of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleType {
    /// Name used by particle generators, contact overrides and bonds (e.g. `P1`).
    pub name: String,
    /// Material name.
    pub material: String,
}

/// One particle to insert.
#[derive(Clone, Debug, PartialEq)]
pub struct NewParticle {
    /// Particle type index.
    pub kind: u16,
    /// Centre [m].
    pub position: Vec3,
    /// Radius [m].
    pub radius: f64,
    /// Velocity [m/s].
    pub velocity: Vec3,
    /// Angular velocity [rad/s].
    pub angular_velocity: Vec3,
    /// Frozen particles never move (a rough floor, a clamp).
    pub frozen: bool,
}

/// All particles, as parallel arrays indexed by dense index.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Stable ids.
    pub id: Vec<ParticleId>,
    /// Particle type index.
    pub kind: Vec<u16>,
    /// Centres [m].
    pub pos: Vec<Vec3>,
    /// Velocities [m/s].
    pub vel: Vec<Vec3>,
    /// Angular velocities [rad/s].
    pub omega: Vec<Vec3>,
    /// Total force of the last step [N].
    pub force: Vec<Vec3>,
    /// Total torque of the last step [N m].
    pub torque: Vec<Vec3>,
    /// Radii [m].
    pub radius: Vec<f64>,
    /// Masses [kg].
    pub mass: Vec<f64>,
    /// Inverse masses, 0 for frozen particles [1/kg].
    pub inv_mass: Vec<f64>,
    /// Inverse moments of inertia of a solid sphere, 0 for frozen particles [1/(kg m^2)].
    pub inv_inertia: Vec<f64>,
    /// Touching contacts of each particle at the last step.
    pub coordination: Vec<u32>,
    next_id: ParticleId,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends a particle of the given density and returns its stable id.
    pub fn push(&mut self, p: &NewParticle, density: f64) -> Result<ParticleId, ConfigError> {
        let field = format!("particle {}", self.next_id);
        positive(&format!("{field}.radius"), p.radius)?;
        for (name, v) in [("position", &p.position), ("velocity", &p.velocity), ("angular_velocity", &p.angular_velocity)] {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(ConfigError::invalid(format!("{field}.{name}"), format!("{v:?}"), "must be finite"));
            }
        }
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        let inertia = 0.4 * mass * p.radius * p.radius;
        let id = self.next_id;
        self.next_id += 1;
        self.id.push(id);
        self.kind.push(p.kind);
        self.pos.push(p.position);
        self.vel.push(if p.frozen { Vec3::zeros() } else { p.velocity });
        self.omega.push(if p.frozen { Vec3::zeros() } else { p.angular_velocity });
        self.force.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.radius.push(p.radius);
        self.mass.push(mass);
        self.inv_mass.push(if p.frozen { 0.0 } else { 1.0 / mass });
        self.inv_inertia.push(if p.frozen { 0.0 } else { 1.0 / inertia });
        self.coordination.push(0);
        Ok(id)
    }

    /// True when particle `i` is frozen.
    #[inline]
    pub fn is_frozen(&self, i: usize) -> bool {
        self.inv_mass[i] == 0.0
    }

    /// Moment of inertia of particle `i` (solid sphere, 2/5 m r^2).
    #[inline]
    pub fn inertia(&self, i: usize) -> f64 {
        0.4 * self.mass[i] * self.radius[i] * self.radius[i]
    }

    /// Reorders all arrays so that new index `k` holds old index `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Clone>(v: &mut Vec<T>, order: &[u32]) {
            let permuted: Vec<T> = order.iter().map(|&o| v[o as usize].clone()).collect();
            *v = permuted;
        }
        apply(&mut self.id, order);
        apply(&mut self.kind, order);
        apply(&mut self.pos, order);
        apply(&mut self.vel, order);
        apply(&mut self.omega, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.inv_inertia, order);
        apply(&mut self.coordination, order);
    }

    /// Dense index of every id: `index_of[id]` (ids are assigned 0, 1, 2 ...).
    pub fn index_of_ids(&self) -> Vec<u32> {
        let mut index = vec![u32::MAX; self.next_id as usize];
        for (i, &id) in self.id.iter().enumerate() {
            index[id as usize] = i as u32;
        }
        index
    }

    /// A plain copy of the particle state at `time`, for analysis and output.
    pub fn snapshot(&self, time: f64) -> Snapshot {
        let a = |v: &Vec<Vec3>| v.iter().map(crate::math::arr3).collect::<Vec<_>>();
        Snapshot {
            time,
            id: self.id.clone(),
            kind: self.kind.clone(),
            position: a(&self.pos),
            radius: self.radius.clone(),
            velocity: a(&self.vel),
            angular_velocity: a(&self.omega),
            force: a(&self.force),
            coordination: self.coordination.clone(),
        }
    }

    /// Bytes of heap memory held per particle by these arrays.
    pub fn bytes_per_particle(&self) -> usize {
        8 + 2 + 5 * 24 + 4 * 8 + 4
    }
}
