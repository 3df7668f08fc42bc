//! Reading the state, and changing it between steps.

use super::*;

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
}
