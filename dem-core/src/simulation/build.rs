//! Building a simulation from a scene: laws, particles, the time step, providers.

use super::*;

impl Simulation {
    /// Builds a simulation: validates the scene, builds the contact laws of every pair
    /// of particle types, generates the particles, checks the time step, builds the
    /// pair list and computes the initial forces.
    pub fn from_scene(scene: &Scene, registry: &EffectRegistry) -> Result<Self, ConfigError> {
        scene.domain.validate()?;
        scene.validate(registry)?;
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
        // Types in use: those of the particles, and those factories will insert.
        let mut factory_types = Vec::new();
        for (k, f) in scene.factories.iter().enumerate() {
            factory_types.push((scene.type_index(&format!("factory[{k}].type"), &f.kind)? as usize, f.radius.min()));
        }
        let present: Vec<bool> =
            (0..ntypes).map(|t| new.iter().any(|p| p.kind as usize == t) || factory_types.iter().any(|f| f.0 == t)).collect();
        let (laws, law_index) = Self::build_laws(scene, registry, &present)?;
        let stride = laws.iter().map(|l| l.state_len()).max().unwrap_or(0);
        let (batch, batch_rolling) = Self::batch_plan(&laws);
        let mut particles = Particles::default();
        for p in &new {
            particles.push(p, materials.materials()[type_material[p.kind as usize]].density)?;
        }
        let r_max = particles.radius.iter().copied().chain(scene.factories.iter().map(|f| f.radius.max())).fold(0.0, f64::max);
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
        for &(k, r) in &factory_types {
            let m = &materials.materials()[type_material[k]];
            rayleigh = rayleigh.min(rayleigh_time(r, m.density, m.shear(), m.poisson));
            r_min_type[k] = r_min_type[k].min(r);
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
            awake: Default::default(),
            threads,
            series: None,
            removed_count: 0,
            removed_energy: 0.0,
            in_use: present.clone(),
            type_density: type_material.iter().map(|&m| materials.materials()[m].density).collect(),
        };
        sim.rebuild_with_forces()?;
        Ok(sim)
    }

    /// One law per unordered pair of the particle types that occur (`present`), and
    /// the law index of every ordered pair of types (`u16::MAX`: none).
    pub(super) fn build_laws(
        scene: &Scene,
        registry: &EffectRegistry,
        present: &[bool],
    ) -> Result<(Vec<ContactLaw>, Vec<u16>), ConfigError> {
        let materials = MaterialTable::new(scene.materials.clone(), scene.interactions.clone())?;
        let ntypes = scene.particle_types.len();
        let mut type_material = Vec::new();
        for (k, t) in scene.particle_types.iter().enumerate() {
            type_material.push(materials.index(&format!("particle_type[{k}].material"), &t.material)?);
        }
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
        Ok((laws, law_index))
    }

    /// Which laws run through the batched kernel: the laws with the kernel (rolling
    /// model and cohesion effect) of the first law that batches (laws with another run
    /// pair by pair), on CPUs where the kernel is vectorised (`DEM_SIMD=portable` turns
    /// batching off).
    pub(super) fn batch_plan(laws: &[ContactLaw]) -> (Vec<Option<BatchParams>>, BatchKernel) {
        if !ContactBatch::accelerated() {
            return (vec![None; laws.len()], BatchRolling::None.into());
        }
        let kernel = laws.iter().find_map(|l| l.batch_params()).map_or(BatchRolling::None.into(), |(_, k)| k);
        let batch = laws.iter().map(|l| l.batch_params().filter(|(_, k)| *k == kernel).map(|(p, _)| p)).collect();
        (batch, kernel)
    }

    /// Runs every contact through its law's effect list, one pair at a time, instead of
    /// the batched kernel (to check one against the other; results are bit-identical).
    pub fn without_batching(mut self) -> Self {
        self.batch.iter_mut().for_each(|b| *b = None);
        self
    }

    /// Refuses a step above the stable limit unless the scene allows it (then
    /// [`warnings`](Self::warnings) says so: the library prints nothing).
    pub(super) fn check_dt(dt: f64, limit: &TimeStepLimit, allow: bool) -> Result<(), ConfigError> {
        if dt > limit.limit() && !allow {
            return Err(ConfigError::UnstableTimeStep { dt, limit: limit.limit(), reason: limit.reason() });
        }
        Ok(())
    }

    /// What the caller should tell the user about this simulation (a time step above
    /// the stable limit that the scene allowed).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.dt > self.limit.limit() {
            out.push(format!(
                "run.dt = {:e} s exceeds the stable limit {:e} s ({}); running anyway as allowed",
                self.dt,
                self.limit.limit(),
                self.limit.reason()
            ));
        }
        out
    }

    /// Adds a force provider (walls, bonds). Its time-step limit is checked against
    /// the current step (a step the scene derived, `run.dt` absent, is lowered to
    /// `safety` x the new limit before the first step), and the forces are
    /// recomputed with it.
    pub fn add_provider(&mut self, provider: Box<dyn ForceProvider>) -> Result<(), ConfigError> {
        if let Some(l) = provider.stable_time_step(&self.particles) {
            self.limit.providers.push(l);
        }
        if self.scene.run.dt.is_none() && self.step == 0 && self.dt > self.limit.limit() {
            self.dt = self.limit.limit();
            self.next_far = None;
        }
        Self::check_dt(self.dt, &self.limit, self.scene.run.allow_large_time_step)?;
        self.providers.push(provider);
        let pool = self.pool.clone();
        pool.install(|| self.compute_forces(false)).map_err(provider_error)
    }
}

/// A provider's failure while forces are computed at set-up, as a configuration error.
pub(super) fn provider_error(e: RunError) -> ConfigError {
    ConfigError::invalid("force provider", "set-up", e.to_string())
}
