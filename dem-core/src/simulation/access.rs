//! Reading the state, and changing it between steps.

use super::*;
use crate::particles::NewParticle;

impl Simulation {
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

    /// Turns the booking of what particle contacts dissipate on or off
    /// ([`RunSettings::track_dissipation`](crate::scene::RunSettings::track_dissipation)):
    /// off, steps skip it (the same trajectory, faster) and [`energy`](Self::energy)
    /// marks the budget untracked; the losses booked so far stay. The setting is part
    /// of the scene, so a checkpoint saved after it resumes only with the same setting.
    ///
    /// ```
    /// use dem_core::{EffectRegistry, Simulation, bench_scenes::settled_bed};
    /// let build = || Simulation::from_scene(&settled_bed(3, 2, 1e-5), &EffectRegistry::with_core()).unwrap();
    /// let (mut booked, mut free) = (build(), build());
    /// free.set_dissipation_tracking(false);
    /// booked.run_steps(1500).unwrap();
    /// free.run_steps(1500).unwrap();
    /// assert_eq!(booked.particles().pos, free.particles().pos, "the same trajectory");
    /// assert!(booked.energy().dissipated_damping > 0.0 && !booked.energy().dissipation_untracked);
    /// assert!(free.energy().dissipated_damping == 0.0 && free.energy().dissipation_untracked);
    /// ```
    pub fn set_dissipation_tracking(&mut self, yes: bool) {
        self.scene.run.track_dissipation = yes;
    }

    /// Whether the velocity-dependent contact forces are taken at velocities predicted
    /// for the force time (the default) or at the half-step velocities, as LIGGGHTS
    /// takes them ([`RunSettings::predict_velocities`](crate::scene::RunSettings::predict_velocities)):
    /// second or first order in dt, and off, a step skips the second relative velocity
    /// of every contact. From the next step on; the setting is part of the scene.
    ///
    /// ```
    /// use dem_core::{EffectRegistry, Simulation, bench_scenes::{settled_bed, state_hash}};
    /// let build = || Simulation::from_scene(&settled_bed(3, 2, 1e-5), &EffectRegistry::with_core()).unwrap();
    /// let (mut predicted, mut half_step) = (build(), build());
    /// half_step.set_velocity_prediction(false);
    /// predicted.run_steps(1500).unwrap();
    /// half_step.run_steps(1500).unwrap();
    /// assert_ne!(state_hash(&predicted), state_hash(&half_step), "dashpots at other velocities");
    /// assert!(!half_step.scene().run.predict_velocities);
    /// ```
    pub fn set_velocity_prediction(&mut self, yes: bool) {
        self.scene.run.predict_velocities = yes;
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

    /// The worker pool the steps run in. [`step`](Self::step) enters it for every
    /// step, which hands the step to a pool thread and waits for it: tens of
    /// microseconds, more on a loaded machine, a large share of a step of a few
    /// thousand particles. A loop that steps one at a time (an experiment's stages)
    /// runs faster inside the pool, where `step` runs on the calling thread:
    /// `let pool = sim.thread_pool(); pool.install(|| ...)`. Same results either way.
    pub fn thread_pool(&self) -> Arc<rayon::ThreadPool> {
        self.pool.clone()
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

    /// Sets the velocity of particle `id` (takes effect from the next step). An
    /// unknown id, a frozen particle or a non-finite value is an error.
    pub fn set_velocity(&mut self, id: ParticleId, v: Vec3) -> Result<(), ConfigError> {
        let i = self.movable(id, "velocity", &v)?;
        self.particles.vel[i] = v;
        self.next_far = None;
        Ok(())
    }

    /// Sets the angular velocity of particle `id`; errors as for
    /// [`set_velocity`](Self::set_velocity).
    pub fn set_angular_velocity(&mut self, id: ParticleId, w: Vec3) -> Result<(), ConfigError> {
        let i = self.movable(id, "angular_velocity", &w)?;
        self.particles.omega[i] = w;
        self.next_far = None;
        Ok(())
    }

    /// The dense index of a particle whose motion may be set to `value`.
    fn movable(&self, id: ParticleId, what: &str, value: &Vec3) -> Result<usize, ConfigError> {
        let Some(i) = self.index_of(id) else {
            return Err(ConfigError::invalid("id", id, format!("names no particle ({} particles)", self.particles.len())));
        };
        if self.particles.is_frozen(i) {
            return Err(ConfigError::invalid("id", id, "is a frozen particle: release its type first (set_frozen_type)"));
        }
        if !value.iter().all(|c| c.is_finite()) {
            return Err(ConfigError::invalid(what, format!("{:?}", crate::math::arr3(value)), "must be finite"));
        }
        Ok(i)
    }

    /// Sets the position of particle `id` and rebuilds the pair list.
    pub fn set_position(&mut self, id: ParticleId, x: Vec3) -> Result<(), ConfigError> {
        let Some(i) = self.index_of(id) else {
            return Err(ConfigError::invalid("id", id, format!("names no particle ({} particles)", self.particles.len())));
        };
        if !x.iter().all(|c| c.is_finite()) {
            return Err(ConfigError::invalid("position", format!("{:?}", crate::math::arr3(&x)), "must be finite [m]"));
        }
        self.particles.pos[i] = x;
        self.rebuild_with_forces()
    }

    /// The contact law between particle types `a` and `b`.
    pub fn law(&self, a: u16, b: u16) -> Option<&ContactLaw> {
        let (a, b) = (a as usize, b as usize);
        if a >= self.ntypes || b >= self.ntypes {
            return None;
        }
        self.laws.get(self.law_index[a * self.ntypes + b] as usize)
    }
}

impl Simulation {
    /// Freezes (`true`) or releases every particle of type `kind`: a frozen particle
    /// keeps its place (velocity and spin set to zero, infinite mass), a released one
    /// moves again from rest. The pair list is rebuilt (frozen pairs are not listed).
    pub fn set_frozen_type(&mut self, kind: u16, frozen: bool) -> Result<(), ConfigError> {
        if kind as usize >= self.ntypes {
            return Err(ConfigError::invalid("kind", kind, format!("must name one of the {} particle types", self.ntypes)));
        }
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.kind[i] != kind || p.is_frozen(i) == frozen {
                continue;
            }
            if frozen {
                p.inv_mass[i] = 0.0;
                p.inv_inertia[i] = 0.0;
                p.vel[i] = Vec3::zeros();
                p.omega[i] = Vec3::zeros();
            } else {
                p.inv_mass[i] = 1.0 / p.mass[i];
                p.inv_inertia[i] = 1.0 / p.inertia(i);
            }
        }
        self.next_far = None;
        self.vel_pred.clear();
        self.omega_pred.clear();
        self.rebuild_with_forces()
    }

    /// Removes the particles for which `remove(index)` holds (their ids are not
    /// reused), and returns how many went. Their kinetic and potential energy leave the
    /// books as [`EnergyBudget::removed`], so the budget still balances; bonds to them
    /// end, contacts with them are dropped.
    pub fn remove_particles(&mut self, remove: impl Fn(usize, &Particles) -> bool) -> Result<usize, ConfigError> {
        let p = &self.particles;
        let gone: Vec<bool> = (0..p.len()).map(|i| remove(i, p)).collect();
        let count = gone.iter().filter(|&&g| g).count();
        if count == 0 {
            return Ok(0);
        }
        for (i, _) in gone.iter().enumerate().filter(|(_, g)| **g) {
            if !p.is_frozen(i) {
                self.removed_energy += 0.5 * p.mass[i] * p.vel[i].norm_squared() + 0.5 * p.inertia(i) * p.omega[i].norm_squared()
                    - p.mass[i] * self.gravity.dot(&p.pos[i]);
            }
        }
        self.removed_count += count as u64;
        let pool = self.pool.clone();
        pool.install(|| self.rebuild(Some(&gone)))?;
        self.next_far = None;
        Ok(count)
    }

    /// Particles removed so far ([`remove_particles`](Self::remove_particles) and
    /// `run.remove_outside_domain`).
    pub fn removed_count(&self) -> u64 {
        self.removed_count
    }

    /// A quantity by name: `time`, `steps`, `kinetic_energy` [J],
    /// `kinetic_energy_per_particle` [J], `max_speed` [m/s], `particles`, `removed`,
    /// `contact_energy` (elastic energy held in the contacts [J]), or one a force
    /// provider measures ([`ForceProvider::observe`]).
    pub fn observe(&self, quantity: &str) -> Option<f64> {
        let p = &self.particles;
        let moving = || (0..p.len()).filter(|&i| !p.is_frozen(i));
        let kinetic =
            || moving().map(|i| 0.5 * p.mass[i] * p.vel[i].norm_squared() + 0.5 * p.inertia(i) * p.omega[i].norm_squared()).sum::<f64>();
        match quantity {
            "time" => Some(self.time),
            "steps" => Some(self.step as f64),
            "particles" => Some(p.len() as f64),
            "removed" => Some(self.removed_count as f64),
            "kinetic_energy" => Some(kinetic()),
            "kinetic_energy_per_particle" => Some(kinetic() / moving().count().max(1) as f64),
            "max_speed" => Some(moving().map(|i| p.vel[i].norm()).fold(0.0, f64::max)),
            "contact_energy" => Some(self.energy().contact_elastic),
            _ => self.providers.iter().find_map(|pr| pr.observe(quantity)),
        }
    }

    /// The names [`observe`](Self::observe) answers.
    pub fn observables(&self) -> Vec<String> {
        let mut out: Vec<String> =
            ["time", "steps", "particles", "removed", "kinetic_energy", "kinetic_energy_per_particle", "max_speed", "contact_energy"]
                .map(String::from)
                .to_vec();
        for pr in &self.providers {
            out.extend(pr.observables());
        }
        out
    }

    /// Changes the parameters that can change between steps without rebuilding:
    /// the interaction coefficients (restitution, static and rolling friction) and the
    /// contact effects' own parameters (surface energy ...), given as a scene that
    /// differs from the current one only there and in material moduli. The laws are
    /// built again from it; every contact keeps its history as stored (tangential and
    /// rolling springs keep their displacement and torque, a JKR contact stays
    /// attached), and the new values act from the next step. A change that alters the
    /// history layout (another effect) is refused: build a new simulation and seed it
    /// from a checkpoint instead.
    pub fn update_parameters(&mut self, scene: &Scene, registry: &EffectRegistry) -> Result<(), ConfigError> {
        let same = |a: &Scene, b: &Scene| {
            let strip = |s: &Scene| {
                let mut s = s.clone();
                s.interactions.clear();
                s.contact = Default::default();
                for m in &mut s.materials {
                    m.youngs_modulus = None;
                    m.shear_modulus = None;
                    m.poisson = 0.0;
                }
                s.run = Default::default();
                s.output = Default::default();
                s.stages.clear();
                s
            };
            strip(a) == strip(b)
        };
        if !same(scene, &self.scene) {
            return Err(ConfigError::invalid(
                "scene",
                "changed",
                "only interactions, contact parameters and material moduli can change on a running simulation",
            ));
        }
        let (laws, law_index) = Self::build_laws(scene, registry, &self.present_types())?;
        let same_layout = law_index == self.law_index && laws.iter().zip(&self.laws).all(|(n, o)| n.state_len() == o.state_len());
        if !same_layout {
            return Err(ConfigError::invalid(
                "contact",
                "changed",
                "the new laws keep other contact histories; build a new simulation and seed it from a checkpoint",
            ));
        }
        let (batch, rolling) = Self::batch_plan(&laws);
        self.laws = laws;
        self.batch = batch;
        self.batch_rolling = rolling;
        let keep = (self.scene.run.clone(), self.scene.output.clone(), self.scene.stages.clone());
        self.scene = scene.clone();
        (self.scene.run, self.scene.output, self.scene.stages) = keep;
        // A cohesion that reaches further needs pairs listed further apart.
        let r_max = self.particles.radius.iter().copied().fold(0.0, f64::max);
        let reach = self.laws.iter().map(|l| l.reach(r_max)).fold(0.0, f64::max);
        if reach != self.search.reach {
            self.search.reach = reach;
            let pool = self.pool.clone();
            pool.install(|| self.rebuild(None))?;
            self.next_far = None;
        }
        Ok(())
    }

    /// Which particle types have particles.
    fn present_types(&self) -> Vec<bool> {
        let mut present = vec![false; self.ntypes];
        for &k in &self.particles.kind {
            present[k as usize] = true;
        }
        present
    }
}

impl Simulation {
    /// Whether particle type `kind` has contact laws here: it had particles when the
    /// simulation was built, or a `[[factory]]` inserts it.
    pub fn type_in_use(&self, kind: u16) -> bool {
        self.in_use.get(kind as usize).copied().unwrap_or(false)
    }

    /// Adds particles between steps (a factory's insertion): they get new ids, the
    /// density of their type, and the pair list is rebuilt. Each must be of a type in
    /// use ([`type_in_use`](Self::type_in_use)), finite, inside the domain, and no
    /// smaller than the time step allows (its Rayleigh time).
    pub fn insert_particles(&mut self, new: &[NewParticle]) -> Result<Vec<ParticleId>, ConfigError> {
        for (k, p) in new.iter().enumerate() {
            let field = format!("new particle {k}");
            if !self.type_in_use(p.kind) {
                return Err(ConfigError::invalid(
                    format!("{field}.kind"),
                    p.kind,
                    "is a type without contact laws here: give it particles or a [[factory]] in the scene",
                ));
            }
            if !self.domain.contains(&p.position) {
                return Err(ConfigError::invalid(
                    format!("{field}.position"),
                    format!("{:?}", crate::math::arr3(&p.position)),
                    "lies outside the domain",
                ));
            }
            // What `Particles::push` refuses, refused before any particle is added (no
            // copy of the particles to roll back to).
            crate::error::positive(&format!("{field}.radius"), p.radius)?;
            if !p.velocity.iter().chain(p.angular_velocity.iter()).all(|c| c.is_finite()) {
                return Err(ConfigError::invalid(
                    format!("{field}.velocity"),
                    format!("{:?}", crate::math::arr3(&p.velocity)),
                    "must be finite",
                ));
            }
        }
        let mut ids = Vec::with_capacity(new.len());
        for p in new {
            ids.push(self.particles.push(p, self.type_density[p.kind as usize])?);
        }
        self.index_by_id = self.particles.index_of_ids();
        self.vel_pred.clear();
        self.omega_pred.clear();
        self.next_far = None;
        self.rebuild_with_forces()?;
        Ok(ids)
    }
}
