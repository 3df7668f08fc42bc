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

/// Most ids ever given per live particle that [`Particles::check`] accepts (beyond 2^24):
/// a run that removes particles gives more ids than it keeps, but not 64 times as many.
pub const MAX_IDS_PER_PARTICLE: u64 = 64;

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

    /// Appends a particle of the given density and returns its stable id. The radius
    /// and density must be positive and the vectors finite. The kind is not checked
    /// here, since the container does not know the scene's types. A simulation takes
    /// particles only through `Simulation::insert_particles`, which refuses an unknown
    /// kind, so a bad kind never reaches one.
    pub fn push(&mut self, p: &NewParticle, density: f64) -> Result<ParticleId, ConfigError> {
        let field = format!("particle {}", self.next_id);
        positive(&format!("{field}.radius"), p.radius)?;
        positive(&format!("{field}.density"), density)?;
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
    ///
    /// One entry per id ever given (`next_id`), so [`check`](Self::check) bounds `next_id`
    /// before state from a file gets here; an id at or beyond it is left out, not a panic.
    pub fn index_of_ids(&self) -> Vec<u32> {
        let mut index = vec![u32::MAX; self.next_id as usize];
        for (i, &id) in self.id.iter().enumerate() {
            if let Some(slot) = index.get_mut(id as usize) {
                *slot = i as u32;
            }
        }
        index
    }

    /// The id the next particle will get (one more than any id given so far).
    pub fn next_id(&self) -> ParticleId {
        self.next_id
    }

    /// Checks particles read from a file before the simulation trusts them: every array
    /// as long as `id`, fewer particles than `u32::MAX` (dense indices are `u32`), kinds
    /// below `ntypes`, ids unique and below `next_id`, `next_id` at most
    /// [`MAX_IDS_PER_PARTICLE`] per particle plus 2^24 (the id index takes 4 bytes per id
    /// ever given, so a damaged `next_id` cannot make it allocate terabytes), finite
    /// vectors, positive finite radii and masses, non-negative finite inverse masses and
    /// inertias. The message names the field and the particle.
    pub fn check(&self, ntypes: usize) -> Result<(), String> {
        let n = self.id.len();
        let lengths = [
            ("kind", self.kind.len()),
            ("pos", self.pos.len()),
            ("vel", self.vel.len()),
            ("omega", self.omega.len()),
            ("force", self.force.len()),
            ("torque", self.torque.len()),
            ("radius", self.radius.len()),
            ("mass", self.mass.len()),
            ("inv_mass", self.inv_mass.len()),
            ("inv_inertia", self.inv_inertia.len()),
            ("coordination", self.coordination.len()),
        ];
        for (name, len) in lengths {
            if len != n {
                return Err(format!("particles.{name} has {len} entries for {n} particle ids (arrays of different lengths)"));
            }
        }
        if n >= u32::MAX as usize {
            return Err(format!("{n} particles: more than dense u32 indices can address"));
        }
        let most = (n as u64).saturating_mul(MAX_IDS_PER_PARTICLE).saturating_add(1 << 24);
        if self.next_id < n as u64 || self.next_id > most {
            return Err(format!("particles.next_id = {} is not sane for {n} particles (it must lie between {n} and {most})", self.next_id));
        }
        if let Some(i) = self.kind.iter().position(|&k| k as usize >= ntypes) {
            return Err(format!("particle index {i} has kind {}, but the scene has {ntypes} particle types", self.kind[i]));
        }
        let mut seen = vec![false; self.next_id as usize];
        for (i, &id) in self.id.iter().enumerate() {
            match seen.get_mut(id as usize) {
                None => return Err(format!("particle index {i} has id {id}, not below particles.next_id = {}", self.next_id)),
                Some(s) if *s => return Err(format!("particle id {id} appears twice (duplicate ids; the second at index {i})")),
                Some(s) => *s = true,
            }
        }
        let vectors = [("pos", &self.pos), ("vel", &self.vel), ("omega", &self.omega), ("force", &self.force), ("torque", &self.torque)];
        for (name, v) in vectors {
            if let Some(i) = v.iter().position(|x| !x.iter().all(|c| c.is_finite())) {
                return Err(format!("particles.{name} of particle {} (index {i}) is not finite: {:?}", self.id[i], v[i].as_slice()));
            }
        }
        for (name, v, positive) in [
            ("radius", &self.radius, true),
            ("mass", &self.mass, true),
            ("inv_mass", &self.inv_mass, false),
            ("inv_inertia", &self.inv_inertia, false),
        ] {
            let bad = |x: f64| !x.is_finite() || x < 0.0 || (positive && x == 0.0);
            if let Some(i) = v.iter().position(|&x| bad(x)) {
                let want = if positive { "positive and finite" } else { "non-negative and finite" };
                return Err(format!("particles.{name} of particle {} (index {i}) is {}, must be {want}", self.id[i], v[i]));
            }
        }
        Ok(())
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
