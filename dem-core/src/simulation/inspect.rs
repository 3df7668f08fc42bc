//! What a user reads off a simulation: energy, contacts, timings, memory.

use super::*;

impl Simulation {
    /// The energy budget now.
    pub fn energy(&self) -> EnergyBudget {
        let p = &self.particles;
        let mut e = EnergyBudget {
            dissipated_damping: self.damping_loss,
            dissipated_friction: self.friction_loss,
            removed: self.removed_energy,
            dissipation_untracked: !self.scene.run.track_dissipation,
            ..Default::default()
        };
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
    pub(super) fn for_each_contact(&self, mut f: impl FnMut(usize, usize, &ContactLaw, &ContactKinematics, &[f64], &ContactLoad)) {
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
                overlap: kin.overlap,
                r_eff: kin.r_eff,
                normal_force_signed: load.normal_force(),
                contact_radius: (kin.r_eff * kin.overlap.max(0.0)).sqrt(),
            });
        });
        out
    }

    /// The number of touching contacts of the last step (`contacts().len()`).
    pub fn contact_count(&self) -> usize {
        self.touch.iter().filter(|&&t| t != APART).count()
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
