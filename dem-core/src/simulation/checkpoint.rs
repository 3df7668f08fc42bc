//! Checkpoints: the complete state, saved atomically in the binary format of
//! [`crate::checkpoint_format`] and restored only after every value has been checked.

use super::*;
use crate::checkpoint_format::{self as format, Header, ProviderState};
use std::borrow::Cow;
use std::path::Component;

/// What a checkpoint payload holds: the complete state, so a resumed run continues
/// bit-identically. Borrowed when saved, owned when restored.
///
/// To extend it, append a field with `#[serde(default)]` (files without it still read);
/// bump [`format::VERSION`] only for a change an older build must refuse. Unknown fields
/// are refused, so an older build never drops state it does not know.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Checkpoint<'a> {
    time: f64,
    step: u64,
    dt: f64,
    particles: Cow<'a, Particles>,
    search: Cow<'a, NeighbourSearch>,
    /// Contact histories, `stride` values per pair.
    state: Cow<'a, [f64]>,
    /// Contact marks of the last evaluation (what `contacts()` repeats the forces with).
    touch: Cow<'a, [u8]>,
    vel_pred: Cow<'a, [Vec3]>,
    omega_pred: Cow<'a, [Vec3]>,
    damping_loss: f64,
    friction_loss: f64,
    /// Particles removed so far and the energy they took.
    #[serde(default)]
    removed_count: u64,
    #[serde(default)]
    removed_energy: f64,
    series: Option<(usize, Cow<'a, [PvdEntry]>)>,
    providers: Vec<ProviderState>,
}

/// What to do about a checkpoint whose contents contradict themselves.
const DAMAGED: &str = "the checkpoint is damaged; resume from another checkpoint or rerun from the start";

impl Simulation {
    /// Saves the complete state atomically (never a half-written file) in the binary
    /// checkpoint format ([`crate::checkpoint_format`]): header with the scene hash and a
    /// checksum, then the CBOR payload.
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), RunError> {
        let err = |m: String| RunError::Checkpoint { path: path.display().to_string(), message: m };
        let providers = self
            .providers
            .iter()
            .map(|p| p.checkpoint().map_err(|m| err(format!("provider {}: {m}", p.name()))))
            .collect::<Result<Vec<_>, _>>()?;
        let c = Checkpoint {
            time: self.time,
            step: self.step,
            dt: self.dt,
            particles: Cow::Borrowed(&self.particles),
            search: Cow::Borrowed(&self.search),
            state: Cow::Borrowed(&self.state),
            touch: Cow::Borrowed(&self.touch),
            vel_pred: Cow::Borrowed(&self.vel_pred),
            omega_pred: Cow::Borrowed(&self.omega_pred),
            damping_loss: self.damping_loss,
            friction_loss: self.friction_loss,
            removed_count: self.removed_count,
            removed_energy: self.removed_energy,
            series: self.series.as_ref().map(|s| (s.frames_written(), Cow::Borrowed(s.entries()))),
            providers,
        };
        let payload = format::encode(&c).map_err(err)?;
        let header = Header::for_payload(self.scene.hash(), &payload).to_bytes();
        crate::output::write_atomic_with(path, |w| {
            w.write_all(&header)?;
            w.write_all(&payload)
        })?;
        Ok(())
    }

    /// Restores the state saved by [`save_checkpoint`](Self::save_checkpoint) into a
    /// simulation built from the same scene (and with the same providers added).
    ///
    /// Everything is checked before anything changes: the header (magic, version,
    /// length, checksums), the scene hash, then every value of the payload (see
    /// `check`) and the provider states. On any error the simulation is left as it was
    /// and the [`RunError::Checkpoint`] message names what is wrong and what to do.
    pub fn restore_checkpoint(&mut self, path: &Path) -> Result<(), RunError> {
        self.restore_from(path, true)
    }

    /// Restores a checkpoint that a simulation of the same geometry but other
    /// parameters wrote (friction, surface energy, bond strength ...): a settled state
    /// seeds a run with this simulation's laws. Everything is checked as in
    /// [`restore_checkpoint`](Self::restore_checkpoint) except the scene hash; the
    /// particle types, history layout and providers must still fit.
    pub fn restore_checkpoint_from_other_model(&mut self, path: &Path) -> Result<(), RunError> {
        self.restore_from(path, false)
    }

    fn restore_from(&mut self, path: &Path, same_scene: bool) -> Result<(), RunError> {
        let err = |m: String| RunError::Checkpoint { path: path.display().to_string(), message: m };
        // Decoded straight from the file: its bytes are never all in memory beside the
        // state they hold and the simulation's own.
        let file = format::CheckpointFile::open_file(path).map_err(err)?;
        let header = *file.header();
        if same_scene && header.scene_hash != self.scene.hash() {
            return Err(err(format!(
                "was written by a different scene (hash {:016x}, this scene {:016x}); resume with the scene that wrote it",
                header.scene_hash,
                self.scene.hash()
            )));
        }
        // A simulation that has not stepped holds no contact history: its pair list and
        // predicted velocities are functions of its particles, as `from_scene` made them.
        // They are freed while the checkpoint decodes (the five-plane bed: 1.8 MB less
        // at the restore's peak) and made again, with the forces, only if it fails.
        let fresh = self.step == 0 && self.state.iter().all(|&x| x == 0.0);
        let builds = self.search.builds;
        if fresh {
            self.free_derived_state();
        }
        crate::memory::release_free_heap_pages();
        let checked = file
            .decode::<Checkpoint>()
            .map_err(|e| match e {
                format::PayloadError::Damaged(m) => m,
                format::PayloadError::Invalid(e) => {
                    format!("the payload does not decode as a checkpoint of format version {}: {e}; {DAMAGED}", format::VERSION)
                }
            })
            .and_then(|c| {
                self.check_checkpoint(&c, same_scene).map_err(|m| format!("{m}; {DAMAGED}"))?;
                self.restore_provider_states(&c)?;
                Ok(c)
            });
        let c = match checked {
            Ok(c) => c,
            Err(m) => {
                if fresh {
                    let again = self.rebuild_with_forces();
                    self.search.builds = builds;
                    again.map_err(|e| err(format!("{m}; and setting the simulation up again after it failed: {e}")))?;
                }
                return Err(err(m));
            }
        };
        // A branch's laws may reach further or less far (another surface energy): its
        // pair list is rebuilt with this scene's reach once the state is in.
        let reach = self.search.reach;
        self.commit_checkpoint(c);
        if self.search.reach != reach {
            self.search.reach = reach;
            let pool = self.pool.clone();
            pool.install(|| self.rebuild(None)).map_err(|e| err(format!("rebuilding the pair list for this model's reach: {e}")))?;
            self.next_far = None;
        }
        Ok(())
    }

    /// Frees the pair list, its histories and marks, the schedule and the predicted
    /// velocities of a simulation that has not stepped (see `restore_from`).
    fn free_derived_state(&mut self) {
        self.search.list = Default::default();
        self.search.ref_pos = Vec::new();
        self.state = Vec::new();
        self.touch = Vec::new();
        self.schedule = Schedule::default();
        self.vel_pred = Vec::new();
        self.omega_pred = Vec::new();
        self.next_far = None;
    }

    /// Restores every provider from its state, for the restored particles; if one refuses,
    /// those already restored get their previous state back.
    fn restore_provider_states(&mut self, c: &Checkpoint) -> Result<(), String> {
        if c.providers.len() != self.providers.len() {
            return Err(format!(
                "holds {} force provider states, the simulation has {} providers; add the same providers (walls, bonds) \
                 in the same order before restoring",
                c.providers.len(),
                self.providers.len()
            ));
        }
        let mut backup = Vec::with_capacity(self.providers.len());
        for p in &self.providers {
            backup.push(p.checkpoint().map_err(|m| format!("provider {}: cannot keep its state while restoring: {m}", p.name()))?);
        }
        for k in 0..self.providers.len() {
            if let Err(m) = self.providers[k].restore(&c.providers[k], &c.particles) {
                for (p, b) in self.providers[..k].iter_mut().zip(&backup) {
                    // The state it had a moment ago, for the particles it had: cannot fail.
                    let _ = p.restore(b, &self.particles);
                }
                return Err(format!("provider {k} ({}): {m}", self.providers[k].name()));
            }
        }
        Ok(())
    }

    /// Checks every value of a decoded checkpoint against itself and this simulation:
    /// particles ([`Particles::check`]), time step (positive, finite, within the stable
    /// limit as [`set_dt`](Self::set_dt) requires), time and step, neighbour search and
    /// pair list, contact histories and marks, predicted velocities, energy accounts and
    /// the frame series. Never panics; the message names the field. A checkpoint of
    /// another model (`same_scene` false, a branch) may hold another reach.
    fn check_checkpoint(&self, c: &Checkpoint, same_scene: bool) -> Result<(), String> {
        let p = &c.particles;
        p.check(self.ntypes)?;
        let n = p.len();
        let finite3 = |v: &Vec3| v.iter().all(|x| x.is_finite());

        if !(c.dt.is_finite() && c.dt > 0.0) {
            return Err(format!("time step dt = {} s must be positive and finite", c.dt));
        }
        Self::check_dt(c.dt, &self.limit, self.scene.run.allow_large_time_step).map_err(|e| format!("the checkpoint's time step: {e}"))?;
        if !(c.time.is_finite() && c.time >= 0.0) {
            return Err(format!("time = {} s must be finite and non-negative", c.time));
        }
        let expected = c.step as f64 * c.dt;
        if (c.time - expected).abs() > 1e-6 * expected.max(c.time) {
            // The step was changed during the run (set_dt): the mean step lies between the
            // smallest and the largest step used, each positive and, unless allowed, below
            // the limit; more than 1000 times below both the limit and the current step
            // is no run anyone makes.
            if c.step == 0 {
                return Err(format!("step 0 but time {:e} s (it must be 0 before the first step)", c.time));
            }
            let mean = c.time / c.step as f64;
            let limit = self.limit.limit();
            let hi = if self.scene.run.allow_large_time_step { f64::INFINITY } else { limit.max(c.dt) * (1.0 + 1e-6) };
            let lo = limit.min(c.dt) * 1e-3;
            if !(mean >= lo && mean <= hi) {
                return Err(format!(
                    "step {} and time {:e} s imply a mean time step of {mean:e} s, inconsistent with dt = {:e} s and the \
                     stable limit {limit:e} s",
                    c.step, c.time, c.dt
                ));
            }
        }

        let s = &c.search;
        if s.skin.to_bits() != self.search.skin.to_bits() || (same_scene && s.reach.to_bits() != self.search.reach.to_bits()) {
            return Err(format!(
                "neighbour search skin {:e} m / reach {:e} m differ from this scene's {:e} m / {:e} m",
                s.skin, s.reach, self.search.skin, self.search.reach
            ));
        }
        if !(s.ref_pos.is_empty() || s.ref_pos.len() == n) {
            return Err(format!("neighbour search holds {} reference positions for {n} particles", s.ref_pos.len()));
        }
        if let Some(i) = s.ref_pos.iter().position(|x| !finite3(x)) {
            return Err(format!("neighbour search reference position {i} is not finite"));
        }
        s.list.check(n)?;
        let pairs = s.list.len();
        if c.state.len() != pairs * self.stride {
            return Err(format!(
                "contact state holds {} values, the pair list {pairs} pairs x {} values per pair = {}",
                c.state.len(),
                self.stride,
                pairs * self.stride
            ));
        }
        if let Some(k) = c.state.iter().position(|x| !x.is_finite()) {
            return Err(format!("contact state value {k} (pair {}) is not finite", k / self.stride.max(1)));
        }
        if c.touch.len() != pairs {
            return Err(format!("touch marks: {} for {pairs} pairs", c.touch.len()));
        }
        if let Some(k) = c.touch.iter().position(|&t| !matches!(t, APART | STICKING | SLIDING)) {
            return Err(format!(
                "touch mark of pair {k} is {}, not one of {APART} (apart), {STICKING} (sticking), {SLIDING} (sliding)",
                c.touch[k]
            ));
        }
        for (name, v) in [("vel_pred", &c.vel_pred), ("omega_pred", &c.omega_pred)] {
            if !(v.is_empty() || v.len() == n) || v.len() != c.vel_pred.len() {
                return Err(format!("{name} holds {} values for {n} particles", v.len()));
            }
            if let Some(i) = v.iter().position(|x| !finite3(x)) {
                return Err(format!("{name} of particle index {i} is not finite"));
            }
        }
        for (name, x) in [("damping_loss", c.damping_loss), ("friction_loss", c.friction_loss), ("removed_energy", c.removed_energy)] {
            if !x.is_finite() {
                return Err(format!("energy account {name} = {x} J is not finite"));
            }
        }
        if let Some((_, entries)) = &c.series {
            for (k, e) in entries.iter().enumerate() {
                let inside =
                    !e.file.as_os_str().is_empty() && e.file.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
                if !inside {
                    return Err(format!(
                        "pvd entry {k} points to {:?}, outside the output directory (absolute or with `..`)",
                        e.file.display().to_string()
                    ));
                }
                let name_ok = !e.part.is_empty()
                    && !e.part.starts_with('.')
                    && e.part.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
                if !e.time.is_finite() || !name_ok {
                    return Err(format!(
                        "pvd entry {k} has time {} and part {:?}: a finite time and a plain part name are required",
                        e.time, e.part
                    ));
                }
            }
        }
        Ok(())
    }

    /// Puts a checked checkpoint's state in place.
    fn commit_checkpoint(&mut self, c: Checkpoint) {
        self.vel_pred.clear();
        self.omega_pred.clear();
        self.next_far = None;
        self.time = c.time;
        self.step = c.step;
        self.dt = c.dt;
        self.particles = c.particles.into_owned();
        self.index_by_id = self.particles.index_of_ids();
        self.search = c.search.into_owned();
        if self.domain.any_periodic() && self.search.list.images.len() != self.search.list.len() {
            self.search.list.recompute_images(&self.domain, &self.particles.pos);
        }
        self.state = c.state.into_owned();
        self.damping_loss = c.damping_loss;
        self.friction_loss = c.friction_loss;
        self.removed_count = c.removed_count;
        self.removed_energy = c.removed_energy;
        let n = self.particles.len();
        self.frozen = (0..n).map(|i| self.particles.is_frozen(i)).collect();
        self.reset_pair_buffers();
        // What `contacts()` repeats the last forces with.
        self.touch = c.touch.into_owned();
        if c.vel_pred.len() == n {
            self.vel_pred = c.vel_pred.into_owned();
            self.omega_pred = c.omega_pred.into_owned();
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
            self.series = Some(FrameSeries::resume(Path::new(dir), &self.scene.output.prefix, frames, entries.into_owned()));
        }
    }
}
