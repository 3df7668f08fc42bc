//! The wall pass over a flat list of (particle, wall) entries, built at each pair-list
//! build like the pair list: for walls that give at most one contact per particle
//! (planes and analytic cylinders) and keep their orientation, every particle that may
//! reach a wall before the next build has one entry per such wall, in particle and then
//! wall order, and the entry holds the contact's history (carried from entry to entry
//! at the next build, [`Flat::rebuild`]). A step then visits the
//! entries in order: no per-particle history lists to walk and match, no allocation, and
//! the contacts of a chunk go eight at a time through the core's kernel on wall lanes
//! ([`ContactBatch::evaluate_walls`]), which gives the bits of the law on one contact.
//!
//! Each contact is booked in entry order, as the per-particle pass books it, so the
//! forces, torques, histories and load cells are the same bits on either pass, batched
//! or not. Only the energy lost by contacts that ended is summed in another order (per
//! chunk instead of per particle): equal to rounding.
//!
//! A batched contact's energies (the elastic energy it stores, and the part its springs
//! hold, lost when it ends) are not computed each step: the entry keeps what they are
//! made from ([`Energies::Lane`]), and they are computed when asked, at the contact's end
//! and when the energy budget or a checkpoint reads them ([`Flat::stored`]). Booked
//! every step they were a fifth of the pile's wall pass.

use super::{Acc, CHUNK, Hist, MAX_STATE, WallRt, contact_kinematics, wall_bit};
use dem_core::contact::batch::{BatchKernel, BatchParams, ContactBatch, LANES, PairInput};
use dem_core::provider::StepContext;
use dem_core::{ContactKinematics, ContactLaw, ContactLoad, Particles, Vec3};

/// A (particle, wall) pair that may touch before the next list build, with the history
/// of its contact.
#[derive(Clone, Copy, Debug)]
pub(super) struct Entry {
    /// The particle's offset in its chunk.
    o: u32,
    wall: u32,
    /// The particle's type (with `wall`, the contact's law).
    kind: u16,
    /// Whether the pair touched at the last step (then `state` and `energies` hold its
    /// history; otherwise `state` is zero).
    live: bool,
    /// Whether its contact slid at the last step (the kernel's hint).
    slid: bool,
    /// The contact normal at the last step (kept for the per-particle histories).
    normal: Vec3,
    /// How far beyond touching its law acts for this particle [m] (`ContactLaw::reach`,
    /// found at the list build: for JKR two cube roots, which every step would pay).
    reach: f64,
    energies: Energies,
    state: [f64; MAX_STATE],
}

/// A live contact's energies at its last evaluation, or what they are made from.
#[derive(Clone, Copy, Debug)]
enum Energies {
    /// Evaluated with the contact (a law one contact at a time):
    /// [`ContactLaw::energies`], stored and held by the history [J].
    Evaluated(f64, f64),
    /// What the energies of a law that batches read (`ContactLaw::energies`: the
    /// overlap and effective radius, the tangential stiffness and the history; a
    /// batched cohesion effect stores none, see `LaneCohesion`), from its lane.
    Lane { overlap: f64, r_eff: f64, stiffness: f64 },
    /// Carried in from the per-particle lists, which keep only what the history holds
    /// [J]. The stored energy of such an entry is never read: [`Flat::evaluated`] is false
    /// until the next evaluation, which replaces it.
    Held(f64),
}

impl Entry {
    fn new(o: usize, wall: usize, kind: u16) -> Self {
        Entry {
            o: o as u32,
            wall: wall as u32,
            kind,
            live: false,
            slid: false,
            normal: Vec3::zeros(),
            reach: 0.0,
            energies: Energies::Held(0.0),
            state: [0.0; MAX_STATE],
        }
    }

    /// No contact: the history dropped.
    #[inline]
    fn clear(&mut self) {
        self.live = false;
        self.slid = false;
        self.energies = Energies::Held(0.0);
        self.state = [0.0; MAX_STATE];
    }

    /// The contact's stored energy and the part its history holds, as its last
    /// evaluation left them [J] (zero where it is not live).
    fn energies(&self, walls: &[WallRt], dt: f64) -> (f64, f64) {
        match self.energies {
            _ if !self.live => (0.0, 0.0),
            Energies::Evaluated(stored, held) => (stored, held),
            Energies::Held(held) => (0.0, held),
            Energies::Lane { overlap, r_eff, stiffness } => {
                let law = walls[self.wall as usize].laws[self.kind as usize].as_ref().expect("a live contact has a law");
                let load = ContactLoad { active: true, tangential_stiffness: stiffness, ..ContactLoad::default() };
                law.energies(&energy_kinematics(overlap, r_eff, dt), &self.state[..law.state_len()], &load)
            }
        }
    }

    /// What the history holds [J]: lost when the contact ends.
    fn held(&self, walls: &[WallRt], dt: f64) -> f64 {
        match self.energies {
            _ if !self.live => 0.0,
            Energies::Evaluated(_, held) | Energies::Held(held) => held,
            Energies::Lane { .. } => self.energies(walls, dt).1,
        }
    }
}

/// The entries of one chunk of [`CHUNK`] particles, and its lanes (made at its first
/// batched contact and kept: a batch is 5 kB to set up).
#[derive(Default)]
pub(super) struct Chunk {
    entries: Vec<Entry>,
    lanes: Option<Box<Lanes>>,
}

/// The entries of every chunk of [`CHUNK`] particles, for `n` particles.
pub(super) struct Flat {
    pub n: usize,
    pub chunks: Vec<Chunk>,
    /// Whether the entries were evaluated since they were made from the per-particle
    /// lists: then the walls' stored energy is theirs ([`stored`](Self::stored)), not
    /// the sum the walls kept.
    pub evaluated: bool,
    /// The time step of the last evaluation [s] (what the energies' kinematics carry).
    pub dt: f64,
}

impl Flat {
    /// The entries of the particles marked near some wall (`near`, [`wall_bit`]) and of
    /// those with a history, whose histories are moved out of `hist` into them. Every
    /// wall gives at most one contact per particle (checked by the caller).
    pub fn build(walls: &[WallRt], p: &Particles, near: &[u8], hist: &mut [Vec<Hist>]) -> Flat {
        let n = p.len();
        let mut carried = Vec::new();
        let chunks = (0..n.div_ceil(CHUNK))
            .map(|b| {
                let mut entries = Vec::new();
                for i in b * CHUNK..((b + 1) * CHUNK).min(n) {
                    let o = i - b * CHUNK;
                    carried.clear();
                    carried.extend(std::mem::take(&mut hist[i]).iter().map(|h| Entry {
                        live: true,
                        normal: h.normal,
                        energies: Energies::Held(h.held),
                        state: h.state,
                        ..Entry::new(o, h.wall as usize, p.kind[i])
                    }));
                    entries_of(walls, (p.kind[i], p.radius[i]), o, near[i], &carried, &mut entries);
                }
                Chunk { entries, lanes: None }
            })
            .collect();
        Flat { n, chunks, evaluated: false, dt: 0.0 }
    }

    /// The entries for new marks `near` of the same particles (no reorder since these
    /// were built), the histories carried over from these entries: a list build that
    /// moves no history through the per-particle lists.
    pub fn rebuild(mut self, walls: &[WallRt], p: &Particles, near: &[u8]) -> Flat {
        debug_assert_eq!(p.len(), self.n);
        let mut carried = Vec::new();
        for (b, chunk) in self.chunks.iter_mut().enumerate() {
            let old = std::mem::take(&mut chunk.entries);
            let mut live = old.iter().filter(|e| e.live).peekable();
            let mut entries = Vec::with_capacity(old.len());
            let first = b * CHUNK;
            for (o, &mark) in near[first..(first + CHUNK).min(self.n)].iter().enumerate() {
                carried.clear();
                while let Some(e) = live.next_if(|e| e.o as usize == o) {
                    carried.push(*e);
                }
                entries_of(walls, (p.kind[first + o], p.radius[first + o]), o, mark, &carried, &mut entries);
            }
            chunk.entries = entries;
        }
        self
    }

    /// Writes the live histories back into the per-particle lists `hist` (empty for
    /// every particle that has entries), in wall order.
    pub fn write_hist(&self, walls: &[WallRt], hist: &mut [Vec<Hist>]) {
        for (b, chunk) in self.chunks.iter().enumerate() {
            for e in chunk.entries.iter().filter(|e| e.live) {
                let held = e.held(walls, self.dt);
                hist[b * CHUNK + e.o as usize].push(Hist { wall: e.wall, used: false, normal: e.normal, state: e.state, held });
            }
        }
    }

    /// The elastic energy the live contacts store, as their last evaluation left them
    /// [J]: summed in the order the pass booked them (per chunk, then over the chunks),
    /// so the same bits as booked each step. Meaningful while [`evaluated`](Self::evaluated).
    pub fn stored(&self, walls: &[WallRt]) -> f64 {
        let mut total = 0.0;
        for chunk in &self.chunks {
            let mut sum = 0.0;
            for e in chunk.entries.iter().filter(|e| e.live) {
                sum += e.energies(walls, self.dt).0;
            }
            total += sum;
        }
        total
    }
}

/// Appends the entries of the chunk's particle `o` (of type `kind` and radius `r`): one
/// for each wall marked in `near` where its type has a law, and one for each contact in
/// `carried` (the particle's live histories, which they keep), in wall order.
fn entries_of(walls: &[WallRt], (kind, r): (u16, f64), o: usize, near: u8, carried: &[Entry], out: &mut Vec<Entry>) {
    let mask = carried.iter().fold(near, |m, e| m | wall_bit(e.wall as usize));
    if mask == 0 {
        return;
    }
    for (k, w) in walls.iter().enumerate() {
        let has = carried.iter().find(|e| e.wall as usize == k);
        let law = w.laws.get(kind as usize).and_then(Option::as_ref);
        if mask & wall_bit(k) == 0 || (law.is_none() && has.is_none()) {
            continue;
        }
        let reach = law.filter(|l| l.has_reach()).map_or(0.0, |l| l.reach(r));
        out.push(Entry { reach, ..has.copied().unwrap_or_else(|| Entry::new(o, k, kind)) });
    }
}

/// Per (wall, particle type): the law's lane constants where its contacts go through
/// the kernel.
pub(super) type Batched = Vec<Vec<Option<BatchParams>>>;

/// A contact waiting in a lane: its entry, and what booking it needs.
#[derive(Clone, Copy, Default)]
struct Queued {
    entry: u32,
    point: Vec3,
    vc: Vec3,
}

/// The contacts waiting for the kernel.
struct Lanes {
    kernel: BatchKernel,
    batch: ContactBatch,
    queued: [Queued; LANES],
    len: usize,
    /// The (wall, particle type) whose constants each lane holds.
    holds: [Option<(u32, u32)>; LANES],
    slid: bool,
}

/// One chunk's wall forces from its entries.
pub(super) struct ChunkPass<'a> {
    pub walls: &'a [WallRt],
    pub p: &'a Particles,
    pub ctx: &'a StepContext<'a>,
    /// Velocities predicted at the force time, where the core gives them.
    pub pred: Option<(&'a [Vec3], &'a [Vec3])>,
    /// The chunk's first particle.
    pub first: usize,
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    pub acc: Acc,
    /// The kernel and the lane constants, where contacts batch.
    pub batched: Option<(BatchKernel, &'a Batched)>,
}

impl ChunkPass<'_> {
    /// Visits the chunk's entries in order and returns its sums.
    pub fn run(mut self, chunk: &mut Chunk) -> Acc {
        let Chunk { entries, lanes } = chunk;
        let entries = &mut entries[..];
        let (p, walls) = (self.p, self.walls);
        let mut ended = 0.0;
        for ei in 0..entries.len() {
            let e = &mut entries[ei];
            let (o, wi) = (e.o as usize, e.wall as usize);
            let i = self.first + o;
            if p.inv_mass[i] == 0.0 {
                e.clear();
                continue;
            }
            let (x, r, kind) = (p.pos[i], p.radius[i], p.kind[i] as usize);
            let w = &walls[wi];
            let Some(law) = w.laws.get(kind).and_then(Option::as_ref) else {
                ended += e.held(walls, self.ctx.dt);
                e.clear();
                continue;
            };
            // Effects acting beyond touching (cohesion) widen the search by their reach.
            let Some(t) = w.one_touch(&x, r + e.reach) else {
                // Apart: what the springs held at the last step is lost.
                ended += e.held(walls, self.ctx.dt);
                e.clear();
                continue;
            };
            e.normal = t.normal;
            let vc = w.pose.velocity + w.pose.omega.cross(&(t.point - w.centre()));
            let (v_pred, w_pred) = match self.pred {
                Some((vp, wp)) => (vp[i], wp[i]),
                None => (p.vel[i], p.omega[i]),
            };
            let q = Queued { entry: ei as u32, point: t.point, vc };
            if let Some((kernel, params)) = self.batched.and_then(|(k, b)| Some((k, b[wi].get(kind)?.as_ref()?))) {
                let lanes = lanes.get_or_insert_with(|| {
                    Box::new(Lanes {
                        kernel,
                        batch: ContactBatch::default(),
                        queued: [Queued::default(); LANES],
                        len: 0,
                        holds: [None; LANES],
                        slid: false,
                    })
                });
                let input = PairInput {
                    delta: t.normal * t.distance,
                    r_i: r,
                    r_j: 0.0,
                    r_eff: r,
                    m_eff: p.mass[i],
                    inv_inertia_sum: p.inv_inertia[i],
                    dv: p.vel[i] - vc,
                    w_i: p.omega[i],
                    w_j: w.pose.omega,
                    dv_pred: v_pred - vc,
                    w_i_pred: w_pred,
                    w_j_pred: w.pose.omega,
                };
                let l = lanes.len;
                let holds = Some((wi as u32, kind as u32));
                if lanes.holds[l] != holds {
                    lanes.batch.set_params(l, params);
                    lanes.holds[l] = holds;
                }
                lanes.batch.set_wall(l, &input, t.distance, &e.state[..law.state_len()]);
                lanes.slid |= e.slid;
                lanes.queued[l] = q;
                lanes.len += 1;
                if lanes.len == LANES {
                    self.flush(lanes, entries);
                }
                continue;
            }
            // One at a time, after the contacts waiting in lanes (booked in order).
            if let Some(lanes) = lanes.as_mut() {
                self.flush(lanes, entries);
            }
            let e = &mut entries[ei];
            let kin = contact_kinematics(p, i, &t, &vc, w, (v_pred, w_pred), self.ctx);
            // A fixed-state evaluation (set-up) holds the springs, and keeps the history
            // as it was where the cap clips a spring for the force (as the pairs do).
            let kept = (self.ctx.spring_dt == 0.0).then_some(e.state);
            let load = law.evaluate(&kin, &mut e.state[..law.state_len()]);
            let booked = load.active.then(|| {
                if let Some(kept) = kept {
                    e.state = kept;
                }
                Booked {
                    force: kin.normal * load.normal_force() + load.tangential,
                    torque: load.rolling_torque - kin.normal.cross(&load.tangential) * kin.lever_i,
                    rolling: load.rolling_torque,
                    lost: load.damping_loss + load.friction_loss,
                    slid: load.sliding,
                    energies: {
                        let (stored, held) = law.energies(&kin, &e.state[..law.state_len()], &load);
                        Energies::Evaluated(stored, held)
                    },
                }
            });
            self.book(q, e, booked);
        }
        if let Some(lanes) = lanes.as_mut() {
            self.flush(lanes, entries);
        }
        self.acc.dissipated += ended;
        self.acc
    }

    /// Evaluates the contacts waiting in the lanes and books them in order.
    fn flush(&mut self, lanes: &mut Lanes, entries: &mut [Entry]) {
        if lanes.len == 0 {
            return;
        }
        let (dt, spring_dt) = (self.ctx.dt, self.ctx.spring_dt);
        lanes.batch.expect_sliding(lanes.slid);
        lanes.batch.evaluate_walls(lanes.kernel, dt, spring_dt);
        let b = &lanes.batch;
        for l in 0..lanes.len {
            let q = lanes.queued[l];
            let e = &mut entries[q.entry as usize];
            let law = law_of(self.walls, e);
            let booked = b.active[l].then(|| {
                if spring_dt > 0.0 {
                    for (c, s) in e.state.iter_mut().enumerate().take(law.state_len()) {
                        *s = b.state_out[c][l];
                    }
                }
                let lane = |a: &[[f64; LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
                let r_eff = self.p.radius[self.first + e.o as usize];
                Booked {
                    force: lane(&b.force),
                    torque: lane(&b.torque_i),
                    rolling: lane(&b.rolling_torque),
                    lost: b.damping_loss[l] + b.friction_loss[l],
                    slid: b.sliding[l],
                    energies: Energies::Lane { overlap: b.wall_overlap[l], r_eff, stiffness: b.tangential_stiffness[l] },
                }
            });
            self.book(q, e, booked);
        }
        lanes.len = 0;
        lanes.slid = false;
    }

    /// Books an evaluated contact (its history already updated): the force and torque
    /// on the particle, the wall's load cell, the work, losses and stored energy. A
    /// contact that is not active (`None`: apart, for a law with reach) has its history
    /// dropped, and what it held is lost.
    #[inline]
    fn book(&mut self, q: Queued, e: &mut Entry, booked: Option<Booked>) {
        let acc = &mut self.acc;
        let Some(b) = booked else {
            acc.dissipated += e.held(self.walls, self.ctx.dt);
            e.clear();
            return;
        };
        let (o, wi) = (e.o as usize, e.wall as usize);
        let w = &self.walls[wi];
        e.live = true;
        e.slid = b.slid;
        self.force[o] += b.force;
        self.torque[o] += b.torque;
        acc.force[wi] -= b.force;
        acc.torque[wi] += (q.point - w.centre()).cross(&(-b.force)) - b.rolling;
        acc.contacts[wi] += 1;
        acc.power += b.force.dot(&q.vc) + b.rolling.dot(&w.pose.omega);
        acc.dissipated += b.lost;
        e.energies = b.energies;
    }
}

/// An active contact's results.
struct Booked {
    /// Force and torque on the particle [N, N m].
    force: Vec3,
    torque: Vec3,
    /// The rolling torque on the particle [N m].
    rolling: Vec3,
    /// Energy dissipated by dashpots and friction this step [J].
    lost: f64,
    /// Whether the tangential force sits on the Coulomb cap.
    slid: bool,
    energies: Energies,
}

/// Kinematics that hold only what the core law's energies read: the overlap and the
/// effective radius (the particle's, against a wall).
fn energy_kinematics(overlap: f64, r_eff: f64, dt: f64) -> ContactKinematics {
    let zero = Vec3::zeros();
    ContactKinematics {
        normal: zero,
        overlap,
        r_eff,
        m_eff: 0.0,
        i_eff: 0.0,
        lever_i: 0.0,
        lever_j: 0.0,
        v_n: 0.0,
        v_t: zero,
        omega_rel: zero,
        v_n_pred: 0.0,
        v_t_pred: zero,
        omega_rel_pred: zero,
        dt,
        spring_dt: dt,
    }
}

fn law_of<'a>(walls: &'a [WallRt], e: &Entry) -> &'a ContactLaw {
    walls[e.wall as usize].laws[e.kind as usize].as_ref().expect("a queued contact has a law")
}
