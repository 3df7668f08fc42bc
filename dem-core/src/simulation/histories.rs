//! Pair-list rebuilds and the contact histories they carry over.

use super::*;

impl Simulation {
    /// Rebuilds the pair list: wraps periodic positions, reorders particles by cell
    /// and carries every contact's history over to the new list. With `remove`, the
    /// particles it marks are dropped first.
    ///
    /// The histories are carried by index, not through a map of particle ids: the
    /// loaded ones are first copied out of the old state, which is then freed, and each
    /// of them finds its new pair by a search in the new list's row. A
    /// rebuild of the five-plane bed (20,412 spheres, 46,000 loaded contacts) then
    /// holds 2.2 MB of compact histories beside the new state, where an id map (2.2 MB)
    /// and the whole old state (3.5 MB) made it the run's memory peak.
    pub(super) fn rebuild(&mut self, remove: Option<&[bool]>) -> Result<(), ConfigError> {
        let old = LoadedHistories::take(self);
        // Old dense index of every particle, through the removal and the sort below.
        let mut old_index: Vec<u32> = (0..self.particles.len() as u32).collect();
        if let Some(gone) = remove {
            let keep: Vec<u32> = (0..self.particles.len() as u32).filter(|&i| !gone[i as usize]).collect();
            self.particles.permute(&keep);
            if self.vel_pred.len() == gone.len() {
                self.vel_pred = keep.iter().map(|&o| self.vel_pred[o as usize]).collect();
                self.omega_pred = keep.iter().map(|&o| self.omega_pred[o as usize]).collect();
            }
            for p in self.providers.iter_mut() {
                p.on_reorder(&keep, &self.particles);
            }
            old_index = keep;
        }
        let n = self.particles.len();
        for x in self.particles.pos.iter_mut() {
            self.domain.wrap(x);
        }
        let r_max = self.particles.radius.iter().copied().fold(0.0, f64::max);
        let (grid, order) = self.search.plan(&self.domain, &self.particles.pos, r_max)?;
        self.particles.permute(&order);
        let old_index: Vec<u32> = order.iter().map(|&o| old_index[o as usize]).collect();
        self.index_by_id = self.particles.index_of_ids();
        if self.vel_pred.len() == n {
            self.vel_pred = order.iter().map(|&o| self.vel_pred[o as usize]).collect();
            self.omega_pred = order.iter().map(|&o| self.omega_pred[o as usize]).collect();
        }
        for p in self.providers.iter_mut() {
            p.on_reorder(&order, &self.particles);
        }
        drop(order);
        self.frozen = (0..n).map(|i| self.particles.is_frozen(i)).collect();
        self.search.build(&grid, &self.domain, &self.particles.pos, &self.particles.radius, &self.frozen);
        drop(grid);
        for p in self.providers.iter_mut() {
            p.on_list_build(&self.particles, 0.5 * self.search.skin);
        }
        self.state = vec![0.0; self.search.list.len() * self.stride];
        if !old.pairs.is_empty() {
            self.carry_loaded(&old, &old_index);
        }
        drop(old);
        self.reset_pair_buffers();
        crate::memory::release_free_heap_pages();
        Ok(())
    }

    /// [`rebuild`](Self::rebuild) and the forces at this fixed state (the springs held),
    /// on the simulation's threads: the set-up, and what follows a change of particles
    /// between steps.
    pub(super) fn rebuild_with_forces(&mut self) -> Result<(), ConfigError> {
        let pool = self.pool.clone();
        pool.install(|| {
            self.rebuild(None)?;
            self.compute_forces(false).map_err(build::provider_error)
        })
    }

    /// Every pair of the list with a history: (smaller id, larger id) -> (whether the
    /// pair's first particle has the smaller id, pair index).
    pub(super) fn histories_by_id(&self) -> HashMap<(ParticleId, ParticleId), (bool, usize)> {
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

    /// Copies old histories to the pairs of the current list: `find(i, j)` gives, for
    /// the pair of dense particles i < j, the index of its old history in `old_state`
    /// (in units of the stride) and whether the old pair had its particles the other
    /// way round (then the history is turned round).
    pub(super) fn carry_histories(&mut self, old_state: &[f64], find: impl Fn(usize, usize) -> Option<(usize, bool)>) {
        let stride = self.stride;
        let list = &self.search.list;
        for i in 0..list.offsets.len().saturating_sub(1) {
            for k in list.offsets[i] as usize..list.offsets[i + 1] as usize {
                let j = list.neighbours[k] as usize;
                let Some((old_k, reversed)) = find(i, j) else { continue };
                let dst = &mut self.state[k * stride..(k + 1) * stride];
                dst.copy_from_slice(&old_state[old_k * stride..(old_k + 1) * stride]);
                if reversed {
                    let kinds = (self.particles.kind[i] as usize, self.particles.kind[j] as usize);
                    let li = self.law_index[kinds.0 * self.ntypes + kinds.1];
                    self.laws[li as usize].swap_state(dst);
                }
            }
        }
    }

    /// Copies the histories of `old` to the pairs of the new list, where `old_index[i]`
    /// is the old dense index of particle `i`: each loaded history looks up its pair in
    /// the new (sorted) row of its first particle, one search per contact instead of two
    /// per listed pair, and is turned round where the pair's particles swapped order.
    fn carry_loaded(&mut self, old: &LoadedHistories, old_index: &[u32]) {
        let stride = self.stride;
        let size = old.pairs.iter().map(|p| p[1] as usize + 1).max().unwrap_or(0);
        let mut new_of_old = vec![u32::MAX; size];
        for (i, &o) in old_index.iter().enumerate() {
            if let Some(slot) = new_of_old.get_mut(o as usize) {
                *slot = i as u32;
            }
        }
        let list = &self.search.list;
        for (c, &[a, b]) in old.pairs.iter().enumerate() {
            let (i, j) = (new_of_old[a as usize], new_of_old[b as usize]);
            if i == u32::MAX || j == u32::MAX {
                continue; // a particle removed
            }
            let (lo, hi) = (i.min(j) as usize, i.max(j) as usize);
            let row = list.offsets[lo] as usize..list.offsets[lo + 1] as usize;
            let Ok(at) = list.neighbours[row.clone()].binary_search(&(hi as u32)) else { continue };
            let k = row.start + at;
            let dst = &mut self.state[k * stride..(k + 1) * stride];
            dst.copy_from_slice(&old.state[c * stride..(c + 1) * stride]);
            if i > j {
                let kinds = (self.particles.kind[lo] as usize, self.particles.kind[hi] as usize);
                let li = self.law_index[kinds.0 * self.ntypes + kinds.1];
                self.laws[li as usize].swap_state(dst);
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
        let ids = self.particles.id.clone();
        self.carry_histories(&source.state, |i, j| {
            let (a, b) = (origin[ids[i] as usize], origin[ids[j] as usize]);
            saved.get(&(a.min(b), a.max(b))).map(|&(old_first_smaller, old_k)| (old_k, old_first_smaller != (a < b)))
        });
        self.reset_pair_buffers();
        let pool = self.pool.clone();
        pool.install(|| self.compute_forces(false)).map_err(build::provider_error)
    }

    /// Sizes the per-pair buffers for the current list. Pairs that carry history count
    /// as touching until their next evaluation, so that a contact which ended while
    /// the list was rebuilt (or the run was checkpointed) still has its history dropped.
    pub(super) fn reset_pair_buffers(&mut self) {
        let (npairs, stride) = (self.search.list.len(), self.stride);
        let loaded = |k: usize| self.state[k * stride..(k + 1) * stride].iter().any(|&x| x != 0.0);
        self.touch = (0..npairs).map(|k| if loaded(k) { STICKING } else { APART }).collect();
        self.schedule = Schedule::new(&self.search.list);
    }
}

/// The loaded contact histories of a pair list, copied out of the full state before a
/// rebuild (see [`Simulation::rebuild`]): the old pairs that hold one, as old dense
/// particles (a, b) with a < b, and their histories, `stride` values each.
struct LoadedHistories {
    pairs: Vec<[u32; 2]>,
    state: Vec<f64>,
}

impl LoadedHistories {
    /// Takes the list and the loaded histories out of `sim`, freeing its full state.
    fn take(sim: &mut Simulation) -> Self {
        let stride = sim.stride;
        let list = std::mem::take(&mut sim.search.list);
        let full = std::mem::take(&mut sim.state);
        sim.schedule = Schedule::default();
        let mut pairs = Vec::new();
        let mut state = Vec::new();
        if stride > 0 {
            // The row of pair k, found by walking the rows along with the pairs.
            let mut row = 0;
            for (k, h) in full.chunks_exact(stride).enumerate() {
                if h.iter().any(|&x| x != 0.0) {
                    while list.offsets[row + 1] as usize <= k {
                        row += 1;
                    }
                    pairs.push([row as u32, list.neighbours[k]]);
                    state.extend_from_slice(h);
                }
            }
        }
        LoadedHistories { pairs, state }
    }
}
