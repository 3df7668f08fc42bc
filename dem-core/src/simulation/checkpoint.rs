//! Checkpoints: the complete state, saved atomically and restored.

use super::*;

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
}
