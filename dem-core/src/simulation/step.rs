//! One time step: kick, drift, list build, pair forces, providers, kick and check.

use super::*;

impl Simulation {
    /// Contact forces of every pair, summed per particle. With `account` the dissipated
    /// energy is booked and added to the budget (without, the batched kernel skips it); `zeroed`: the force and torque sums are already
    /// zero (the first half kick clears them); `drift = Some((dt / 2, dt))`: the first
    /// half kick and drift are done inside the pair loop, block by block
    /// ([`PairContext::run`]; only when the last kick found that no list build is due).
    /// With [`Springs::Hold`] the springs do not advance (set-up). Returns how long the
    /// threads were idle in the pair loop [thread-seconds].
    pub(super) fn pair_forces(&mut self, account: bool, zeroed: bool, drift: Option<(f64, f64)>, springs: Springs) -> f64 {
        let n = self.particles.len();
        if self.vel_pred.len() != n {
            // Set-up or restart: no prediction yet, the current velocities stand in.
            self.vel_pred.clone_from(&self.particles.vel);
            self.omega_pred.clone_from(&self.particles.omega);
        }
        let Simulation { particles: p, search, laws, law_index, ntypes, stride, state, touch, domain, dt, vel_pred, omega_pred, .. } = self;
        let ctx = PairContext {
            list: &search.list,
            schedule: &self.schedule,
            shifts: domain.image_shifts(),
            laws,
            batch: &self.batch,
            rolling: self.batch_rolling,
            law_index,
            ntypes: *ntypes,
            stride: *stride,
            periodic: domain.any_periodic(),
            dt: *dt,
            spring_dt: springs.dt(*dt),
            reach: search.reach,
            book_losses: account,
            predicts: self.scene.run.predict_velocities,
        };
        if drift.is_none() {
            if !zeroed {
                p.force.par_iter_mut().for_each(|f| *f = Vec3::zeros());
                p.torque.par_iter_mut().for_each(|t| *t = Vec3::zeros());
            }
            p.coordination.par_iter_mut().for_each(|c| *c = 0);
        }
        let arrays = Arrays::new(p, vel_pred, omega_pred, self.scene.run.predict_velocities);
        let pairs = PairData { base: 0, touch, state };
        let sums = ctx.run(&arrays, pairs, drift);
        if account {
            self.damping_loss += sums.damping_loss;
            self.friction_loss += sums.friction_loss;
        }
        sums.idle
    }

    /// All forces at the current state, without moving anything (set-up, a provider
    /// added, a particle moved, histories adopted): the springs hold their histories
    /// (no increment; limits such as the rolling torque's still use the time step), so
    /// set-up does not load them. A spring beyond the Coulomb cap is capped for the
    /// force but kept as it was, and marked as sticking, so that
    /// [`contacts`](Self::contacts) repeats this very evaluation. Mid-run this is not
    /// the force a step would have applied: a sliding contact gets its dashpot back.
    pub(super) fn compute_forces(&mut self, account: bool) -> Result<(), RunError> {
        if !self.scene.run.predict_velocities {
            // The forces of a step are taken where its drift left the velocities; here
            // at the velocities as they are, for pairs, providers and `contacts` alike.
            self.vel_pred.clone_from(&self.particles.vel);
            self.omega_pred.clone_from(&self.particles.omega);
        }
        let kept = self.state.clone();
        self.pair_forces(account, false, None, Springs::Hold);
        let stride = self.stride;
        for (k, t) in self.touch.iter_mut().enumerate().filter(|(_, t)| **t != APART) {
            self.state[k * stride..(k + 1) * stride].copy_from_slice(&kept[k * stride..(k + 1) * stride]);
            *t = STICKING;
        }
        self.provider_forces(Springs::Hold)?;
        self.gather(false);
        Ok(())
    }

    /// Forces of the providers (walls, bonds), added straight onto the contact sums.
    /// The sums are lent to the providers, so `particles.force`/`torque` are empty for
    /// the duration of `add_forces` (they are incomplete then anyway).
    pub(super) fn provider_forces(&mut self, springs: Springs) -> Result<(), RunError> {
        if self.providers.is_empty() {
            return Ok(());
        }
        let mut force = std::mem::take(&mut self.particles.force);
        let mut torque = std::mem::take(&mut self.particles.torque);
        let ctx = StepContext {
            step: self.step + 1,
            time: self.time + self.dt,
            dt: self.dt,
            spring_dt: springs.dt(self.dt),
            vel_pred: &self.vel_pred,
            omega_pred: &self.omega_pred,
        };
        let mut failed = Ok(());
        for prov in self.providers.iter_mut() {
            failed = prov.add_forces(&ctx, &self.particles, &mut force, &mut torque);
            if failed.is_err() {
                break;
            }
        }
        self.particles.force = force;
        self.particles.torque = torque;
        failed
    }

    /// Adds gravity to the force sums (contacts and providers); with `kick` it also
    /// applies the second half kick and returns the first particle (dense index) whose
    /// state is unstable. Either way it predicts whether the next drift uses up the skin
    /// (`next_far`).
    pub(super) fn gather(&mut self, kick: bool) -> Option<usize> {
        let g = self.gravity;
        let (dt, domain) = (self.dt, &self.domain);
        let limit = 0.25 * self.search.skin * self.search.skin;
        let reference = &self.search.ref_pos;
        let complete = reference.len() == self.particles.len();
        let p = &mut self.particles;
        let (mass, inv_mass, inv_inertia, radius, pos) = (&p.mass, &p.inv_mass, &p.inv_inertia, &p.radius, &p.pos);
        let reports: Vec<KickReport> =
            p.force
                .par_chunks_mut(BLOCK)
                .zip(p.torque.par_chunks(BLOCK))
                .zip(p.vel.par_chunks_mut(BLOCK))
                .zip(p.omega.par_chunks_mut(BLOCK))
                .enumerate()
                .with_max_len(1)
                .map(|(b, (((fs, ts), vs), ws))| {
                    let rows = b * BLOCK..b * BLOCK + fs.len();
                    let reference = if complete { &reference[rows.clone()] } else { &[][..] };
                    let (mass, inv_mass, inv_inertia) = (&mass[rows.clone()], &inv_mass[rows.clone()], &inv_inertia[rows.clone()]);
                    let (radius, pos) = (&radius[rows.clone()], &pos[rows]);
                    let report = Kick { force: fs, torque: ts, vel: vs, omega: ws, mass, inv_mass, inv_inertia, radius, pos, reference }
                        .run(g, 0.5 * dt, kick, dt, limit, domain);
                    KickReport { first_bad: report.first_bad.map(|o| b * BLOCK + o), ..report }
                })
                .collect();
        self.next_far = Some(reports.iter().any(|r| r.next_far));
        reports.iter().find_map(|r| r.first_bad)
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<(), RunError> {
        let pool = self.pool.clone();
        pool.install(|| self.step_inner())
    }

    /// Advances `n` steps.
    pub fn run_steps(&mut self, n: u64) -> Result<(), RunError> {
        let pool = self.pool.clone();
        pool.install(|| {
            for _ in 0..n {
                self.step_inner()?;
            }
            Ok(())
        })
    }

    pub(super) fn step_inner(&mut self) -> Result<(), RunError> {
        let t0 = Instant::now();
        if self.threads > 1 {
            self.awake.arm();
        }
        let (dt, half) = (self.dt, 0.5 * self.dt);
        let n = self.particles.len();
        self.vel_pred.resize(n, Vec3::zeros());
        self.omega_pred.resize(n, Vec3::zeros());
        // The last kick predicted whether this drift uses up the skin. When it does not,
        // the drift runs block by block inside the pair loop, on particles still in the
        // caches (the same operations on the same numbers).
        if self.next_far.take() == Some(false) {
            let idle = self.pair_forces(self.scene.run.track_dissipation, true, Some((half, dt)), Springs::Advance);
            let t3 = Instant::now();
            self.timings.pairs += (t3 - t0).as_secs_f64();
            self.timings.pair_idle += idle;
            return self.finish_step(t3);
        }
        // First half kick and drift, checking on the way whether the skin is used up.
        let moved_far = {
            let p = &mut self.particles;
            let (im, ii) = (&p.inv_mass, &p.inv_inertia);
            let reference = &self.search.ref_pos;
            let limit = 0.25 * self.search.skin * self.search.skin;
            let complete = reference.len() == p.pos.len();
            let predict = self.scene.run.predict_velocities;
            let far: Vec<bool> = p
                .pos
                .par_chunks_mut(BLOCK)
                .zip(p.vel.par_chunks_mut(BLOCK))
                .zip(p.omega.par_chunks_mut(BLOCK))
                .zip(self.vel_pred.par_chunks_mut(BLOCK))
                .zip(self.omega_pred.par_chunks_mut(BLOCK))
                .zip(p.force.par_chunks_mut(BLOCK))
                .zip(p.torque.par_chunks_mut(BLOCK))
                .enumerate()
                .map(|(b, ((((((xs, vs), ws), vps), wps), fs), ts))| {
                    let rows = b * BLOCK..b * BLOCK + xs.len();
                    let reference = if complete { &reference[rows.clone()] } else { &[][..] };
                    let (inv_mass, inv_inertia) = (&im[rows.clone()], &ii[rows]);
                    Drift {
                        pos: xs,
                        vel: vs,
                        omega: ws,
                        vel_pred: vps,
                        omega_pred: wps,
                        force: fs,
                        torque: ts,
                        inv_mass,
                        inv_inertia,
                        reference,
                        predict,
                    }
                    .run(half, dt, limit)
                })
                .collect();
            far.into_iter().any(|x| x)
        };
        self.timings.separate_drifts += 1;
        let t1 = Instant::now();
        if moved_far {
            self.rebuild(None)?;
        }
        let t2 = Instant::now();
        let idle = self.pair_forces(self.scene.run.track_dissipation, true, None, Springs::Advance);
        let t3 = Instant::now();
        let tm = &mut self.timings;
        tm.kick_drift += (t1 - t0).as_secs_f64();
        tm.neighbour += (t2 - t1).as_secs_f64();
        tm.pairs += (t3 - t2).as_secs_f64();
        tm.pair_idle += idle;
        self.finish_step(t3)
    }

    /// The rest of a step after the pair loop (which ended at `t3`): providers, the
    /// second half kick, the clock and the providers' `after_step`.
    pub(super) fn finish_step(&mut self, t3: Instant) -> Result<(), RunError> {
        let dt = self.dt;
        self.provider_forces(Springs::Advance)?;
        let t4 = Instant::now();
        let bad = self.gather(true);
        let t5 = Instant::now();
        let tm = &mut self.timings;
        tm.providers += (t4 - t3).as_secs_f64();
        tm.kick_check += (t5 - t4).as_secs_f64();
        tm.steps += 1;
        self.step += 1;
        self.time += dt;
        let ctx =
            StepContext { step: self.step, time: self.time, dt, spring_dt: dt, vel_pred: &self.vel_pred, omega_pred: &self.omega_pred };
        for prov in self.providers.iter_mut() {
            prov.after_step(&ctx, &self.particles)?;
        }
        match bad {
            None => Ok(()),
            Some(i) if self.scene.run.remove_outside_domain && self.left_domain(i) => {
                // Leaving is no error here: every particle outside goes (a fast one
                // elsewhere is caught by the next step's check).
                let domain = self.domain;
                let outside = |i: usize, p: &Particles| p.pos[i].iter().all(|c| c.is_finite()) && !domain.contains(&p.pos[i]);
                self.remove_particles(outside)?;
                Ok(())
            }
            Some(i) => Err(self.instability(i)),
        }
    }

    /// Whether particle `i` (dense index) has a finite state outside the domain.
    fn left_domain(&self, i: usize) -> bool {
        let p = &self.particles;
        p.pos[i].iter().chain(p.vel[i].iter()).all(|c| c.is_finite()) && !self.domain.contains(&p.pos[i])
    }

    /// Describes why particle `i` (dense index) is unstable: its state is not finite,
    /// it has left the domain, or it moves more than a quarter of its radius per step.
    pub(super) fn instability(&self, i: usize) -> RunError {
        let p = &self.particles;
        let (dt, domain) = (self.dt, &self.domain);
        let (x, v) = (&p.pos[i], &p.vel[i]);
        let (what, cause) = if !x.iter().chain(v.iter()).chain(p.omega[i].iter()).all(|c| c.is_finite()) {
            (
                "position or velocity is not finite".to_string(),
                "the time step is too large for the contact stiffness; lower run.dt (or run.safety)".to_string(),
            )
        } else if !domain.contains(x) {
            (
                format!("left the domain at {:?}", crate::math::arr3(x)),
                "a wall leaks or the domain is too small; check walls and [domain], or lower run.dt if it was shot out".into(),
            )
        } else {
            (
                format!("moves {:.3e} m per step, more than a quarter of its radius {:.3e} m", v.norm() * dt, p.radius[i]),
                format!(
                    "the time step is too large for the stiffness (limit {:e} s, {}) or an overlap was created; lower run.dt",
                    self.limit.limit(),
                    self.limit.reason()
                ),
            )
        };
        RunError::Unstable { step: self.step, time: self.time, particle: p.id[i], what, cause }
    }
}
