//! The bond set: creation at set-up, the incremental force law, breakage, energy,
//! output and checkpoints. [`BondSet`] is a [`dem_core::ForceProvider`].

use crate::error::{BondError, non_negative, positive};
use crate::radial::RadialScale;
use crate::table::{BondParams, BondTable, BondType, split_pair};
use dem_core::output::vtk::{Cells, Field, FieldData, Frame};
use dem_core::provider::{ForceProvider, ProviderEnergy, StepContext};
use dem_core::rng::SplitMix64;
use dem_core::{ParticleId, Particles, RunError, Simulation, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::path::Path;

/// Bonds per parallel work item.
const CHUNK: usize = 4096;
/// Particles per parallel gather item.
const PBLOCK: usize = 1024;

/// How bonds are made at set-up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BondOptions {
    /// Two particles are bonded when their centre distance is at most
    /// `gap_factor x (r_i + r_j) + gap` (default 1.01: touching neighbours, with room for round-off).
    pub gap_factor: f64,
    /// Absolute extra gap [m] (default 0).
    pub gap: f64,
    /// Sample the table's `[bond_spread]` per bond (default off).
    pub sample_spread: bool,
    /// Seed of the spread sampling.
    pub seed: u64,
    /// Bond damping ratio beta (default 0 = off): see [`BondSet`].
    pub damping_ratio: f64,
    /// Print the creation summary to standard output (default off: a library leaves
    /// the printing to its caller, which has [`BondSet::summary`]).
    pub print_summary: bool,
}

impl Default for BondOptions {
    fn default() -> Self {
        BondOptions { gap_factor: 1.01, gap: 0.0, sample_spread: false, seed: 0, damping_ratio: 0.0, print_summary: false }
    }
}

/// How a bond failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BreakMode {
    /// The maximum normal stress (tension plus bending) exceeded sigma_c.
    Tension,
    /// The maximum shear stress (shear plus twist) exceeded tau_c.
    Shear,
}

impl fmt::Display for BreakMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BreakMode::Tension => "tension",
            BreakMode::Shear => "shear",
        })
    }
}

/// One bond breakage event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondBroken {
    /// Time at the end of the step in which it broke [s].
    pub time: f64,
    /// Step number.
    pub step: u64,
    /// Bond index (stable: bonds are never reordered).
    pub bond: usize,
    /// Particle ids (first, second).
    pub ids: (ParticleId, ParticleId),
    /// Bond type name (e.g. `P1-P18`).
    pub kind: String,
    /// Group name.
    pub group: String,
    /// Failure mode.
    pub mode: BreakMode,
    /// Maximum normal stress at failure [Pa].
    pub normal_stress: f64,
    /// Maximum shear stress at failure [Pa].
    pub shear_stress: f64,
}

/// The loads a bond carries, decomposed on its current axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondLoad {
    /// Normal force F_n [N], positive in compression.
    pub normal_force: f64,
    /// Shear force on the first particle [N] (perpendicular to the axis).
    pub shear_force: Vec3,
    /// Twisting moment M_n [N m].
    pub twist_moment: f64,
    /// Bending moment on the first particle [N m] (perpendicular to the axis).
    pub bending_moment: Vec3,
    /// Maximum normal stress sigma = -F_n/A + |M_t| R_B / I [Pa] (tension positive).
    pub normal_stress: f64,
    /// Maximum shear stress tau = |F_t|/A + |M_n| R_B / J [Pa].
    pub shear_stress: f64,
    /// Stored elastic energy [J].
    pub energy: f64,
    /// Still intact.
    pub intact: bool,
}

/// What was created at set-up.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondSummary {
    /// Bonds per group (all groups of the table, in table order).
    pub per_group: Vec<(String, usize)>,
    /// Bonds per type (all types of the table, in table order).
    pub per_type: Vec<(String, usize)>,
    /// Types of the table of which no bond was made, with the reason.
    pub never_created: Vec<(String, String)>,
    /// Neighbour pairs within the gap whose pair of types has no bond type.
    pub unbonded_pairs: usize,
}

impl fmt::Display for BondSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let total: usize = self.per_group.iter().map(|g| g.1).sum();
        writeln!(f, "bonds created: {total}")?;
        for (g, n) in &self.per_group {
            writeln!(f, "  group {g}: {n}")?;
        }
        let made: Vec<String> = self.per_type.iter().filter(|t| t.1 > 0).map(|(t, n)| format!("{t}: {n}")).collect();
        writeln!(f, "  per type: {}", made.join(", "))?;
        if !self.never_created.is_empty() {
            let v: Vec<String> = self.never_created.iter().map(|(t, why)| format!("{t} ({why})")).collect();
            writeln!(f, "  types requested but never created: {}", v.join(", "))?;
        }
        write!(f, "  neighbour pairs without a bond type: {}", self.unbonded_pairs)
    }
}

/// Force on the first particle and moment on the first particle, global frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Load {
    f: Vec3,
    m: Vec3,
}

/// A break found while computing a step, committed when the step completes.
#[derive(Clone, Copy, Debug)]
struct PendingBreak {
    bond: u32,
    mode: BreakMode,
    sigma: f64,
    tau: f64,
    energy: f64,
}

/// Results of one chunk of bonds.
#[derive(Default)]
struct ChunkOut {
    stored: f64,
    damping: f64,
    breaks: Vec<PendingBreak>,
}

/// State of the step being computed.
#[derive(Clone, Debug, Default)]
struct Pending {
    valid: bool,
    stored: f64,
    damping: f64,
    breaks: Vec<PendingBreak>,
}

/// Geometry of a bond now: unit axis from the second particle to the first, distance
/// and the lever arms from each centre to the contact point (c_i = r_i - overlap/2 as
/// dem-core's contacts, so that they sum to the distance and angular momentum balances).
#[derive(Clone, Copy, Debug)]
struct Geometry {
    n: Vec3,
    la: f64,
    lb: f64,
}

#[inline]
fn geometry(p: &Particles, a: usize, b: usize) -> Option<Geometry> {
    let d = p.pos[a] - p.pos[b];
    let dist = d.norm();
    if dist.is_nan() || dist <= 0.0 {
        return None;
    }
    let (ra, rb) = (p.radius[a], p.radius[b]);
    Some(Geometry { n: d / dist, la: 0.5 * (ra - rb + dist), lb: 0.5 * (rb - ra + dist) })
}

/// Decomposition of a load on axis `n`, stresses and energy.
#[inline]
fn decompose(l: &Load, n: &Vec3, q: &BondParams) -> BondLoad {
    let fnn = l.f.dot(n);
    let ft = l.f - n * fnn;
    let mn = l.m.dot(n);
    let mt = l.m - n * mn;
    let (area, r) = (q.area(), q.radius);
    let (i, j) = (q.inertia(), q.polar());
    let normal_stress = -fnn / area + mt.norm() * r / i;
    let shear_stress = ft.norm() / area + mn.abs() * r / j;
    let energy = 0.5 * (fnn * fnn / q.k_axial() + ft.norm_squared() / q.k_shear() + mn * mn / q.k_twist() + mt.norm_squared() / q.k_bend());
    BondLoad { normal_force: fnn, shear_force: ft, twist_moment: mn, bending_moment: mt, normal_stress, shear_stress, energy, intact: true }
}

/// The exact rotation taking unit vector `n0` to unit vector `n` (about `n0 x n`),
/// applied to `v` (no trigonometry: R v = c v + k x v + k (k.v)/(1+c), k = n0 x n,
/// c = n0.n).
#[inline]
fn rotate_between(n0: &Vec3, n: &Vec3, v: &Vec3) -> Vec3 {
    let c = n0.dot(n);
    if c <= -0.5 {
        // The axis flipped within one step: no meaningful rotation.
        return *v;
    }
    let k = n0.cross(n);
    v * c + k.cross(v) + k * (k.dot(v) / (1.0 + c))
}

/// Rotation about unit `n` by angle `phi` (Cayley form with tan(phi/2) ~ phi/2: exactly
/// orthogonal, so it never changes a stored vector's length).
#[inline]
fn spin(n: &Vec3, phi: f64, v: &Vec3) -> Vec3 {
    if phi == 0.0 {
        return *v;
    }
    let a = n * (0.5 * phi);
    let av = a.cross(v);
    v + (av + a.cross(&av)) * (2.0 / (1.0 + a.norm_squared()))
}

/// Bonded particles: the EDEM bonding model (after Potyondy and Cundall 2004), as a
/// [`ForceProvider`] for dem-core.
///
/// # The force law (physics reference 4.1, the study's Eq. 1)
///
/// A bond between particles a (the one with the smaller id) and b is a short beam of
/// radius R_B (A = pi R_B^2, J = pi R_B^4/2, I = J/2), stress-free when made. Each
/// step its force F (on a; b receives -F) and moment M grow by
/// dF_n = -v_n S_n A dt, dF_t = -v_t S_t A dt, dM_n = -w_n S_t J dt,
/// dM_t = -w_t S_n (J/2) dt, with v the velocity of a relative to b at the contact
/// point (lever arms as dem-core's contacts) and w = w_a - w_b the full relative
/// angular velocity (not the half rate of LIGGGHTS-WITH-BONDS). F_n = F.n is positive
/// in compression (n points from b to a), so -F_n/A is the tensile stress.
///
/// Before the increment, the stored F and M are rotated with the bond: by the exact
/// rotation taking last step's axis to the current one, then about the axis by the
/// mean spin of the two particles. A rigidly rotating bonded pair therefore keeps its
/// load (no leak of normal force into shear), and a stress-free one stays stress-free.
/// The shear force acts at the contact point: torque -l_a n x F on a and -l_b n x F on
/// b, plus the couple M on a and -M on b, so angular momentum is conserved.
///
/// # Failure
///
/// After each increment, sigma = -F_n/A + |M_t| R_B/I and tau = |F_t|/A + |M_n| R_B/J
/// are compared with sigma_c and tau_c; when one is exceeded the bond breaks (mode
/// tension or shear, whichever is exceeded by the larger ratio), carries no load from
/// that step on and never re-forms. Its stored energy is booked as dissipated and
/// an event [`BondBroken`] is recorded.
///
/// # Bond and contact together
///
/// Two bonded particles that also overlap feel **bond plus contact**: dem-core's contact
/// law (Hertz-Mindlin ...) acts on every overlapping pair, and the bond adds its force
/// on top. This is the EDEM convention (the bond is added to the base contact model,
/// physics reference 4.1): in compression the particles resist both through the bond
/// and through the Hertz overlap, and after breakage only the contact is left, with no
/// change of model at the moment of failure. When the particles are only touching at
/// creation (overlap 0), the contact carries nothing until they are pressed together.
///
/// # Bond damping (off by default)
///
/// With `damping_ratio` beta > 0, each bond also gets dashpots on the same relative
/// velocities: F_d = -2 beta sqrt(m* k_ax) v_n n - 2 beta sqrt(m* k_sh) v_t, and the
/// same for twist and bending with I* and k_tor, k_bend (m*, I*: effective mass and
/// inertia of the pair). They damp the bond vibrations for quasi-static loading (a crush
/// test), are not stored in the elastic state, and their work is booked as dissipated.
/// A damped run is no longer the study's model; use it only to remove vibrations.
///
/// # Time step
///
/// [`ForceProvider::stable_time_step`] reports 2/omega_max, with omega_max^2 bounded by
/// Gershgorin's theorem on the mass-scaled stiffness of the bonded network
/// (translations and rotations, including the coupling of shear springs through the
/// lever arms). For a bonded pair this is exactly 2 sqrt(m*/k_ax) for the axial mode;
/// dem-core multiplies it by `run.safety`.
///
/// # Determinism
///
/// Bond loads are computed in parallel chunks into a buffer, then every particle sums
/// its bonds in a fixed order: 1 and 2 threads give bit-identical results.
///
/// # Two-phase update
///
/// `add_forces` reads the committed loads and writes the new ones to a second buffer;
/// `after_step` (called only by a real step) commits them, records breaks and books
/// energies. The force re-evaluations dem-core does at set-up (`add_provider`,
/// `set_position`) therefore never count an increment twice.
///
/// # Limits
///
/// Bonds do not cross periodic boundaries (the axis is the plain difference of centres).
#[derive(Clone, Debug)]
pub struct BondSet {
    types: Vec<BondType>,
    groups: Vec<String>,
    a: Vec<u32>,
    b: Vec<u32>,
    id_a: Vec<ParticleId>,
    id_b: Vec<ParticleId>,
    kind: Vec<u16>,
    params: Vec<BondParams>,
    intact: Vec<u8>,
    state: Vec<Load>,
    next: Vec<Load>,
    damp: Vec<Load>,
    damping_ratio: f64,
    csr_off: Vec<u32>,
    csr: Vec<u32>,
    pending: Pending,
    stored: f64,
    damping_loss: f64,
    released: f64,
    events: Vec<BondBroken>,
    summary: BondSummary,
    counts: Counts,
}

/// Counters behind the observables, kept at break time so that `observe` never scans
/// the bonds: per group (table order), the bonds made, those still intact, and the
/// break events by mode (tension, shear). Derived from `intact` and `events`
/// ([`BondSet::recount`]), so checkpoints need not hold them.
#[derive(Clone, Debug, Default)]
struct Counts {
    made: Vec<u32>,
    intact: Vec<u32>,
    modes: Vec<[u32; 2]>,
}

#[inline]
fn mode_slot(m: BreakMode) -> usize {
    match m {
        BreakMode::Tension => 0,
        BreakMode::Shear => 1,
    }
}

/// What a checkpoint holds.
#[derive(Serialize, Deserialize)]
struct BondCheckpoint {
    a: Vec<u32>,
    b: Vec<u32>,
    id_a: Vec<ParticleId>,
    id_b: Vec<ParticleId>,
    intact: Vec<u8>,
    params: Vec<BondParams>,
    state: Vec<Load>,
    n_particles: usize,
    stored: f64,
    damping_loss: f64,
    released: f64,
    events: Vec<BondBroken>,
}

impl BondSet {
    /// Makes bonds between all neighbours of `sim` closer than
    /// `options.gap_factor x (r_i + r_j) + options.gap` whose pair of particle types has
    /// a bond type in `table` (looked up by particle type name), stress-free, ordered by
    /// the ids of their particles. Pairs of two frozen particles are not bonded. The
    /// summary ([`BondSet::summary`]) is printed only with `options.print_summary`.
    pub fn create(sim: &Simulation, table: &BondTable, options: &BondOptions) -> Result<BondSet, BondError> {
        table.validate()?;
        positive("gap_factor", options.gap_factor)?;
        non_negative("gap", options.gap)?;
        non_negative("damping_ratio", options.damping_ratio)?;
        let names: Vec<&str> = sim.scene().particle_types.iter().map(|t| t.name.as_str()).collect();
        let nt = names.len();
        let types = table.types();
        let groups = table.groups();
        let mut never_created: Vec<(String, String)> = Vec::new();
        let mut type_of = vec![u16::MAX; nt * nt];
        for (k, t) in types.iter().enumerate() {
            let (x, y) = split_pair(&t.name).expect("validated");
            match (names.iter().position(|n| *n == x), names.iter().position(|n| *n == y)) {
                (Some(i), Some(j)) => {
                    type_of[i * nt + j] = k as u16;
                    type_of[j * nt + i] = k as u16;
                }
                _ => never_created.push((t.name.clone(), "particle type not in the scene".into())),
            }
        }
        let p = sim.particles();
        let n = p.len();
        // Cell search: cells of the largest cut-off.
        let r_max = p.radius.iter().copied().fold(0.0, f64::max);
        let h = (options.gap_factor * 2.0 * r_max + options.gap).max(f64::MIN_POSITIVE);
        let cell = |x: &Vec3| [(x.x / h).floor() as i64, (x.y / h).floor() as i64, (x.z / h).floor() as i64];
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for i in 0..n {
            cells.entry(cell(&p.pos[i])).or_default().push(i as u32);
        }
        let mut found: Vec<(ParticleId, ParticleId, u32, u32, u16)> = Vec::new();
        let mut unbonded = 0usize;
        for i in 0..n {
            let c = cell(&p.pos[i]);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else { continue };
                        for &j in list {
                            let j = j as usize;
                            if p.id[j] <= p.id[i] || (p.is_frozen(i) && p.is_frozen(j)) {
                                continue;
                            }
                            let cut = options.gap_factor * (p.radius[i] + p.radius[j]) + options.gap;
                            if (p.pos[i] - p.pos[j]).norm_squared() > cut * cut {
                                continue;
                            }
                            let t = type_of[p.kind[i] as usize * nt + p.kind[j] as usize];
                            if t == u16::MAX {
                                unbonded += 1;
                                continue;
                            }
                            found.push((p.id[i], p.id[j], i as u32, j as u32, t));
                        }
                    }
                }
            }
        }
        found.sort_unstable_by_key(|f| (f.0, f.1));
        let nb = found.len();
        let mut rng = SplitMix64::new(options.seed);
        let spread = if options.sample_spread { table.spread.clone() } else { None };
        let mut set = BondSet {
            types: types.clone(),
            groups: groups.clone(),
            a: found.iter().map(|f| f.2).collect(),
            b: found.iter().map(|f| f.3).collect(),
            id_a: found.iter().map(|f| f.0).collect(),
            id_b: found.iter().map(|f| f.1).collect(),
            kind: found.iter().map(|f| f.4).collect(),
            params: Vec::with_capacity(nb),
            intact: vec![1; nb],
            state: vec![Load::default(); nb],
            next: vec![Load::default(); nb],
            damp: if options.damping_ratio > 0.0 { vec![Load::default(); nb] } else { Vec::new() },
            damping_ratio: options.damping_ratio,
            csr_off: Vec::new(),
            csr: Vec::new(),
            pending: Pending::default(),
            stored: 0.0,
            damping_loss: 0.0,
            released: 0.0,
            events: Vec::new(),
            summary: BondSummary::default(),
            counts: Counts::default(),
        };
        for f in &found {
            let t = &types[f.4 as usize];
            let mut q = t.params;
            if let Some(s) = &spread {
                let g = &groups[t.group as usize];
                let mut u = |v: f64, d: f64| if d > 0.0 { rng.range(v - d, v + d) } else { v };
                q.sn = u(q.sn, s.stiffness);
                q.st = u(q.st, s.stiffness);
                q.sigma_c = u(q.sigma_c, s.sigma_c(g));
                q.tau_c = u(q.tau_c, s.tau_c(g));
                q.radius = u(q.radius, s.radius);
            }
            set.params.push(q);
        }
        let mut per_type: Vec<(String, usize)> = types.iter().map(|t| (t.name.clone(), 0)).collect();
        let mut per_group: Vec<(String, usize)> = groups.iter().map(|g| (g.clone(), 0)).collect();
        for &k in &set.kind {
            per_type[k as usize].1 += 1;
            per_group[types[k as usize].group as usize].1 += 1;
        }
        for (name, count) in &per_type {
            if *count == 0 && !never_created.iter().any(|(t, _)| t == name) {
                never_created.push((name.clone(), "no neighbours of these types within the gap".into()));
            }
        }
        set.summary = BondSummary { per_group, per_type, never_created, unbonded_pairs: unbonded };
        set.build_csr(n);
        set.recount();
        if options.print_summary {
            println!("{}", set.summary);
        }
        Ok(set)
    }

    /// Recomputes the observable counters from `intact` and `events` (at creation,
    /// restore and reorder, which are O(bonds) anyway).
    fn recount(&mut self) {
        let ng = self.groups.len();
        let mut c = Counts { made: vec![0; ng], intact: vec![0; ng], modes: vec![[0; 2]; ng] };
        for (k, &t) in self.kind.iter().enumerate() {
            let g = self.types[t as usize].group as usize;
            c.made[g] += 1;
            c.intact[g] += u32::from(self.intact[k] != 0);
        }
        for e in &self.events {
            let g = self.types[self.kind[e.bond] as usize].group as usize;
            c.modes[g][mode_slot(e.mode)] += 1;
        }
        self.counts = c;
    }

    /// Bonds per particle, in bond order: entry `2 k + side` (side 0: first particle).
    fn build_csr(&mut self, n: usize) {
        let mut count = vec![0u32; n + 1];
        for k in 0..self.a.len() {
            count[self.a[k] as usize + 1] += 1;
            count[self.b[k] as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut csr = vec![0u32; 2 * self.a.len()];
        for k in 0..self.a.len() {
            for (side, i) in [(0u32, self.a[k]), (1, self.b[k])] {
                let slot = &mut fill[i as usize];
                csr[*slot as usize] = 2 * k as u32 + side;
                *slot += 1;
            }
        }
        self.csr_off = count;
        self.csr = csr;
    }

    /// Number of bonds made (intact or broken).
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// True when no bond was made.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Number of intact bonds.
    pub fn intact_count(&self) -> usize {
        self.counts.intact.iter().map(|&n| n as usize).sum()
    }

    /// Bonds of group `group` (a name of the table) no longer intact: broken, or ended
    /// because a particle was removed; `None` for a group the table does not name.
    pub fn broken_in_group(&self, group: &str) -> Option<usize> {
        let g = self.groups.iter().position(|x| x == group)?;
        Some((self.counts.made[g] - self.counts.intact[g]) as usize)
    }

    /// Break events of group `group` in mode `mode` so far; `None` for a group the
    /// table does not name.
    pub fn breaks_in_group(&self, group: &str, mode: BreakMode) -> Option<usize> {
        let g = self.groups.iter().position(|x| x == group)?;
        Some(self.counts.modes[g][mode_slot(mode)] as usize)
    }

    /// The group names of the table, in table order.
    pub fn groups(&self) -> &[String] {
        &self.groups
    }

    /// True when bond `k` is intact.
    pub fn is_intact(&self, k: usize) -> bool {
        self.intact[k] != 0
    }

    /// Particle ids of bond `k` (first, second).
    pub fn ids(&self, k: usize) -> (ParticleId, ParticleId) {
        (self.id_a[k], self.id_b[k])
    }

    /// Changes the parameters of every bond through `f(k, &mut params)` (bond index,
    /// its parameters): for a per-bond profile the table cannot hold, such as the
    /// study's bonds weakening toward the stem's centre (Zhang, Jiang and Wang). Call it
    /// before the first step, while every bond is still stress-free, so that no stored
    /// load or energy depends on the old values; afterwards it is refused. When a new
    /// value is not finite and positive, the error names the bond and the set is left
    /// unchanged.
    ///
    /// ```
    /// # use dem_bonds::{BondOptions, BondParams, BondSet, BondTable};
    /// # use dem_core::{EffectRegistry, Material, builder::SceneBuilder};
    /// let sim = SceneBuilder::new()
    ///     .material(Material::from_youngs("S", 1e7, 0.3, 1000.0))
    ///     .interaction("S", "S", 0.5, 0.3, 0.0)
    ///     .sphere("S", 1e-3, [-1e-3, 0.0, 0.0], [0.0; 3])
    ///     .sphere("S", 1e-3, [1e-3, 0.0, 0.0], [0.0; 3])
    ///     .build_simulation(&EffectRegistry::with_core())
    ///     .unwrap();
    /// let p = BondParams { sn: 1e12, st: 1e12, sigma_c: 1e6, tau_c: 1e6, radius: 1e-3 };
    /// let mut set = BondSet::create(&sim, &BondTable::single("A", "S-S", p), &BondOptions::default()).unwrap();
    /// set.map_params(|_, q| q.sigma_c *= 0.5).unwrap();
    /// assert_eq!(set.params(0).sigma_c, 5e5);
    /// assert!(set.map_params(|_, q| q.sn = -1.0).is_err());
    /// ```
    pub fn map_params(&mut self, mut f: impl FnMut(usize, &mut BondParams)) -> Result<(), BondError> {
        let loaded = self.stored != 0.0 || !self.events.is_empty() || self.state.iter().any(|l| *l != Load::default());
        if loaded {
            return Err(BondError::invalid(
                "map_params",
                "a loaded bond set",
                "change bond parameters right after BondSet::create, before the first step",
            ));
        }
        let mut next = self.params.clone();
        for (k, q) in next.iter_mut().enumerate() {
            f(k, q);
            q.validate(&format!("bond {k} ({})", self.types[self.kind[k] as usize].name))?;
        }
        self.params = next;
        Ok(())
    }

    /// Scales every bond by the radial profile `scale` ([`RadialScale`]): sigma_c and
    /// tau_c by its strength factor, S_n and S_t by its stiffness factor, at the
    /// distance from the axis of the midpoint of the bond's two particle centres in
    /// `particles` (the particles the set was made for). Through
    /// [`BondSet::map_params`], so the same rule holds: right after creation, before the
    /// first step; on an error (a bad profile, named by field `radial_scale.*`, or a
    /// loaded set) nothing changes. Applying it twice scales twice.
    ///
    /// ```
    /// # use dem_bonds::{BondOptions, BondParams, BondSet, BondTable, RadialScale};
    /// # use dem_core::{EffectRegistry, Material, Vec3, builder::SceneBuilder};
    /// // A pair on the x axis of a body of radius 10 mm, half as strong there.
    /// let sim = SceneBuilder::new()
    ///     .material(Material::from_youngs("S", 1e7, 0.3, 1000.0))
    ///     .interaction("S", "S", 0.5, 0.3, 0.0)
    ///     .sphere("S", 1e-3, [-1e-3, 0.0, 0.0], [0.0; 3])
    ///     .sphere("S", 1e-3, [1e-3, 0.0, 0.0], [0.0; 3])
    ///     .build_simulation(&EffectRegistry::with_core())
    ///     .unwrap();
    /// let p = BondParams { sn: 1e12, st: 1e12, sigma_c: 1e6, tau_c: 1e6, radius: 1e-3 };
    /// let mut set = BondSet::create(&sim, &BondTable::single("A", "S-S", p), &BondOptions::default()).unwrap();
    /// let scale = RadialScale::new(Vec3::zeros(), Vec3::x(), 0.01, 0.5, 1.0).unwrap();
    /// set.apply_radial_scale(sim.particles(), &scale).unwrap();
    /// assert_eq!(set.params(0).sigma_c, 5e5);
    /// assert_eq!(set.params(0).sn, 1e12);
    /// ```
    pub fn apply_radial_scale(&mut self, particles: &Particles, scale: &RadialScale) -> Result<(), BondError> {
        scale.validate("radial_scale")?;
        if self.a.iter().chain(&self.b).any(|&i| i as usize >= particles.len()) {
            return Err(BondError::invalid(
                "apply_radial_scale",
                format!("{} particles", particles.len()),
                "pass the particles of the simulation the bonds were made for",
            ));
        }
        let factors: Vec<(f64, f64)> = (0..self.len())
            .map(|k| {
                let (a, b) = self.indices(k);
                scale.factor((particles.pos[a] + particles.pos[b]) * 0.5)
            })
            .collect();
        self.map_params(|k, q| {
            let (fs, fk) = factors[k];
            q.sigma_c *= fs;
            q.tau_c *= fs;
            q.sn *= fk;
            q.st *= fk;
        })
    }

    /// Current dense indices of bond `k` (first, second).
    pub fn indices(&self, k: usize) -> (usize, usize) {
        (self.a[k] as usize, self.b[k] as usize)
    }

    /// Parameters of bond `k` (sampled, when spreads are on).
    pub fn params(&self, k: usize) -> &BondParams {
        &self.params[k]
    }

    /// Type of bond `k`.
    pub fn bond_type(&self, k: usize) -> &BondType {
        &self.types[self.kind[k] as usize]
    }

    /// Group name of bond `k`.
    pub fn group(&self, k: usize) -> &str {
        &self.groups[self.types[self.kind[k] as usize].group as usize]
    }

    /// The bond types of the table.
    pub fn types(&self) -> &[BondType] {
        &self.types
    }

    /// The set-up summary.
    pub fn summary(&self) -> &BondSummary {
        &self.summary
    }

    /// Breakage events so far, in order.
    pub fn events(&self) -> &[BondBroken] {
        &self.events
    }

    /// Loads of every bond at the last completed step, on the current axes.
    pub fn loads(&self, particles: &Particles) -> Vec<BondLoad> {
        (0..self.len()).map(|k| self.load(k, particles)).collect()
    }

    /// Load of bond `k` at the last completed step.
    pub fn load(&self, k: usize, particles: &Particles) -> BondLoad {
        let n = geometry(particles, self.a[k] as usize, self.b[k] as usize).map(|g| g.n).unwrap_or(Vec3::x());
        let mut l = decompose(&self.state[k], &n, &self.params[k]);
        l.intact = self.intact[k] != 0;
        l
    }

    /// Stored elastic energy of the intact bonds [J].
    pub fn stored_energy(&self) -> f64 {
        self.stored
    }

    /// Energy dissipated by bond damping so far [J].
    pub fn damping_loss(&self) -> f64 {
        self.damping_loss
    }

    /// Elastic energy released by breakage so far [J].
    pub fn released_energy(&self) -> f64 {
        self.released
    }

    /// Heap bytes per bond held by this set (measured from its current buffers).
    pub fn bytes_per_bond(&self) -> f64 {
        use std::mem::size_of;
        let bytes = self.a.capacity() * 4
            + self.b.capacity() * 4
            + self.id_a.capacity() * 8
            + self.id_b.capacity() * 8
            + self.kind.capacity() * 2
            + self.params.capacity() * size_of::<BondParams>()
            + self.intact.capacity()
            + (self.state.capacity() + self.next.capacity() + self.damp.capacity()) * size_of::<Load>()
            + self.csr.capacity() * 4
            + self.csr_off.capacity() * 4;
        bytes as f64 / self.len().max(1) as f64
    }

    /// Writes the breakage events as CSV (atomically: never a half-written file):
    /// `time,step,bond,id_a,id_b,type,group,mode,normal_stress,shear_stress`.
    pub fn write_events_csv(&self, path: &Path) -> Result<(), BondError> {
        let mut s = String::from("time,step,bond,id_a,id_b,type,group,mode,normal_stress,shear_stress\n");
        for e in &self.events {
            s.push_str(&format!(
                "{:e},{},{},{},{},{},{},{},{:e},{:e}\n",
                e.time, e.step, e.bond, e.ids.0, e.ids.1, e.kind, e.group, e.mode, e.normal_stress, e.shear_stress
            ));
        }
        dem_core::output::write_atomic(path, s.as_bytes())?;
        Ok(())
    }

    /// A VTK frame of the bonds: line cells between the particle centres (all bonds,
    /// broken ones with `intact` = 0 and zero stress), with cell fields `group`
    /// (index in the table's group order: A = 0 ...), `type`, `normal_stress` and
    /// `shear_stress` (the failure stresses, Pa; tension positive), `normal_force`
    /// (N, compression positive) and `intact`. Colour by `normal_stress` for the study's
    /// Fig. 7c.
    pub fn frame(&self, particles: &Particles) -> Frame {
        let loads = self.loads(particles);
        let points = particles.pos.iter().map(|x| [x.x, x.y, x.z]).collect();
        let lines = self.a.iter().zip(&self.b).map(|(&a, &b)| [a, b]).collect();
        let cell_fields = vec![
            Field::new("group", FieldData::Ints(self.kind.iter().map(|&k| self.types[k as usize].group as i64).collect())),
            Field::new("type", FieldData::Ints(self.kind.iter().map(|&k| k as i64).collect())),
            Field::new("normal_stress", FieldData::Scalars(loads.iter().map(|l| l.normal_stress).collect())),
            Field::new("shear_stress", FieldData::Scalars(loads.iter().map(|l| l.shear_stress).collect())),
            Field::new("normal_force", FieldData::Scalars(loads.iter().map(|l| l.normal_force).collect())),
            Field::new("intact", FieldData::Ints(self.intact.iter().map(|&x| x as i64).collect())),
        ];
        Frame { points, cells: Cells::Lines(lines), point_fields: Vec::new(), cell_fields }
    }

    /// The stable time step of the bonded network (see the type's documentation), with
    /// the criterion; `None` without intact bonds.
    pub fn critical_time_step(&self, p: &Particles) -> Option<(f64, String)> {
        let n = p.len();
        let mut trans = vec![0.0f64; n];
        let mut rot = vec![0.0f64; n];
        let inertia_inv = &p.inv_inertia;
        for k in 0..self.len() {
            if self.intact[k] == 0 {
                continue;
            }
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let Some(g) = geometry(p, a, b) else { continue };
            let q = &self.params[k];
            let (kax, ksh, krot) = (q.k_axial(), q.k_shear(), q.k_twist().max(q.k_bend()));
            let ktr = kax.max(ksh);
            for (i, j, li, lj) in [(a, b, g.la, g.lb), (b, a, g.lb, g.la)] {
                let (mi, mj, ii, ij) = (p.inv_mass[i], p.inv_mass[j], inertia_inv[i], inertia_inv[j]);
                // Rows of M^-1/2 K M^-1/2 (Gershgorin): translation and rotation of i.
                trans[i] += ktr * (mi + (mi * mj).sqrt()) + ksh * (li * (mi * ii).sqrt() + lj * (mi * ij).sqrt());
                rot[i] += (krot + ksh * li * li) * ii
                    + (krot + ksh * li * lj) * (ii * ij).sqrt()
                    + ksh * li * ((ii * mi).sqrt() + (ii * mj).sqrt());
            }
        }
        let w2 = trans.iter().chain(&rot).copied().fold(0.0, f64::max);
        if w2 > 0.0 { Some((2.0 / w2.sqrt(), "bond stiffness (2/omega_max, Gershgorin bound of the bonded network)".into())) } else { None }
    }

    /// Bond loads of the step being computed into `next` (and `damp`), one chunk. The
    /// stored loads advance over `spring_dt` ([`StepContext::spring_dt`]: `dt` in a
    /// step, 0 at set-up, where they hold), the damping loss books over `dt`.
    #[allow(clippy::too_many_arguments)]
    fn chunk(&self, k0: usize, next: &mut [Load], mut damp: Option<&mut [Load]>, p: &Particles, dt: f64, spring_dt: f64) -> ChunkOut {
        let mut out = ChunkOut::default();
        let beta = self.damping_ratio;
        for o in 0..next.len() {
            let k = k0 + o;
            if self.intact[k] == 0 {
                next[o] = Load::default();
                if let Some(d) = damp.as_deref_mut() {
                    d[o] = Load::default();
                }
                continue;
            }
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let Some(g) = geometry(p, a, b) else {
                next[o] = self.state[k];
                continue;
            };
            let n = g.n;
            let (va, vb, wa, wb) = (&p.vel[a], &p.vel[b], &p.omega[a], &p.omega[b]);
            // Axis of the last step, from the drift x_new = x_old + v dt undone.
            let d0 = (p.pos[a] - p.pos[b]) - (va - vb) * spring_dt;
            let n0 = d0 / d0.norm();
            let phi = 0.5 * (wa + wb).dot(&n) * spring_dt;
            let old = &self.state[k];
            let f_rot = spin(&n, phi, &rotate_between(&n0, &n, &old.f));
            let m_rot = spin(&n, phi, &rotate_between(&n0, &n, &old.m));
            let v_rel = va - vb - (wa * g.la + wb * g.lb).cross(&n);
            let vn = v_rel.dot(&n);
            let vt = v_rel - n * vn;
            let w_rel = wa - wb;
            let wn = w_rel.dot(&n);
            let wt = w_rel - n * wn;
            let q = &self.params[k];
            let (kax, ksh, ktor, kb) = (q.k_axial(), q.k_shear(), q.k_twist(), q.k_bend());
            let f = f_rot - n * (kax * vn * spring_dt) - vt * (ksh * spring_dt);
            let m = m_rot - n * (ktor * wn * spring_dt) - wt * (kb * spring_dt);
            let load = Load { f, m };
            let d = decompose(&load, &n, q);
            let rs = d.normal_stress / q.sigma_c;
            let rt = d.shear_stress / q.tau_c;
            if d.normal_stress > q.sigma_c || d.shear_stress > q.tau_c {
                let mode = if rs >= rt { BreakMode::Tension } else { BreakMode::Shear };
                // Energy released: the mean of the bond's energy before and after the
                // step. The breaking step's force is never applied to the second half
                // kick, which (to first order in dt) takes half the step's change of
                // stored energy out of the kinetic energy; booking the mean keeps the
                // budget balanced.
                let before = decompose(old, &n0, q).energy;
                let energy = 0.5 * (before + d.energy);
                out.breaks.push(PendingBreak { bond: k as u32, mode, sigma: d.normal_stress, tau: d.shear_stress, energy });
                next[o] = Load::default();
                if let Some(dd) = damp.as_deref_mut() {
                    dd[o] = Load::default();
                }
                continue;
            }
            out.stored += d.energy;
            next[o] = load;
            if let Some(dd) = damp.as_deref_mut() {
                let m_eff = 1.0 / (p.inv_mass[a] + p.inv_mass[b]);
                let i_eff = 1.0 / (p.inv_inertia[a] + p.inv_inertia[b]);
                let (cn, ct) = (2.0 * beta * (m_eff * kax).sqrt(), 2.0 * beta * (m_eff * ksh).sqrt());
                let (cr, cb) = (2.0 * beta * (i_eff * ktor).sqrt(), 2.0 * beta * (i_eff * kb).sqrt());
                let (cn, ct, cr, cb) = if m_eff.is_finite() && i_eff.is_finite() { (cn, ct, cr, cb) } else { (0.0, 0.0, 0.0, 0.0) };
                let fd = -(n * (cn * vn) + vt * ct);
                let md = -(n * (cr * wn) + wt * cb);
                out.damping += (cn * vn * vn + ct * vt.norm_squared() + cr * wn * wn + cb * wt.norm_squared()) * dt;
                dd[o] = Load { f: fd, m: md };
            }
        }
        out
    }
}

impl ForceProvider for BondSet {
    fn name(&self) -> &str {
        "bonds"
    }

    /// A bond to a particle that is gone (removed from the run) ends: it is marked
    /// broken and points at particle 0 from then on (its force is never computed again).
    fn on_reorder(&mut self, order: &[u32], particles: &Particles) {
        let old_n = self.a.iter().chain(&self.b).chain(order).map(|&x| x as usize + 1).max().unwrap_or(0);
        let mut inv = vec![u32::MAX; old_n];
        for (k, &o) in order.iter().enumerate() {
            inv[o as usize] = k as u32;
        }
        for k in 0..self.a.len() {
            let (a, b) = (inv[self.a[k] as usize], inv[self.b[k] as usize]);
            if a == u32::MAX || b == u32::MAX {
                self.intact[k] = 0;
            }
            self.a[k] = if a == u32::MAX { 0 } else { a };
            self.b[k] = if b == u32::MAX { 0 } else { b };
        }
        self.build_csr(particles.len());
        self.recount();
    }

    /// `bonds.intact` and `bonds.broken` (counts; broken includes bonds ended by the
    /// removal of a particle), `bonds.energy` (elastic energy stored in the intact bonds
    /// at the last completed step [J]: the `stored` of [`ForceProvider::energy`], the
    /// energy budget's), and per group G of the table `bonds.broken.G` (its bonds no
    /// longer intact) and `bonds.broken.G.tension`, `bonds.broken.G.shear` (its break
    /// events by mode). Counters kept at break time: no scan of the bonds.
    fn observe(&self, quantity: &str) -> Option<f64> {
        match quantity {
            "bonds.intact" => Some(self.intact_count() as f64),
            "bonds.broken" => Some((self.len() - self.intact_count()) as f64),
            "bonds.energy" => Some(self.stored),
            _ => {
                let rest = quantity.strip_prefix("bonds.broken.")?;
                if let Some(n) = self.broken_in_group(rest) {
                    return Some(n as f64);
                }
                let (group, mode) = rest.rsplit_once('.')?;
                let mode = match mode {
                    "tension" => BreakMode::Tension,
                    "shear" => BreakMode::Shear,
                    _ => return None,
                };
                self.breaks_in_group(group, mode).map(|n| n as f64)
            }
        }
    }

    fn observables(&self) -> Vec<String> {
        let mut v: Vec<String> = vec!["bonds.intact".into(), "bonds.broken".into(), "bonds.energy".into()];
        for g in &self.groups {
            v.push(format!("bonds.broken.{g}"));
            v.push(format!("bonds.broken.{g}.tension"));
            v.push(format!("bonds.broken.{g}.shear"));
        }
        v
    }

    fn stable_time_step(&self, particles: &Particles) -> Option<(f64, String)> {
        self.critical_time_step(particles)
    }

    fn add_forces(&mut self, ctx: &StepContext, p: &Particles, force: &mut [Vec3], torque: &mut [Vec3]) -> Result<(), RunError> {
        let (dt, spring_dt) = (ctx.dt, ctx.spring_dt);
        if self.csr_off.len() != p.len() + 1 {
            self.build_csr(p.len());
        }
        let mut next = std::mem::take(&mut self.next);
        let mut damp = std::mem::take(&mut self.damp);
        let this = &*self;
        let outs: Vec<ChunkOut> = if damp.is_empty() {
            next.par_chunks_mut(CHUNK).enumerate().map(|(c, nx)| this.chunk(c * CHUNK, nx, None, p, dt, spring_dt)).collect()
        } else {
            next.par_chunks_mut(CHUNK)
                .zip(damp.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (nx, dm))| this.chunk(c * CHUNK, nx, Some(dm), p, dt, spring_dt))
                .collect()
        };
        // Gather per particle in a fixed order (its bonds in bond order).
        {
            let (off, csr, a, b) = (&this.csr_off, &this.csr, &this.a, &this.b);
            let (next, damp) = (&next, &damp);
            let damped = !damp.is_empty();
            force.par_chunks_mut(PBLOCK).zip(torque.par_chunks_mut(PBLOCK)).enumerate().for_each(|(blk, (fs, ts))| {
                for o in 0..fs.len() {
                    let i = blk * PBLOCK + o;
                    let (mut fi, mut ti) = (Vec3::zeros(), Vec3::zeros());
                    for &e in &csr[off[i] as usize..off[i + 1] as usize] {
                        let k = (e >> 1) as usize;
                        let mut l = next[k];
                        if damped {
                            l.f += damp[k].f;
                            l.m += damp[k].m;
                        }
                        if l.f == Vec3::zeros() && l.m == Vec3::zeros() {
                            continue;
                        }
                        let Some(g) = geometry(p, a[k] as usize, b[k] as usize) else { continue };
                        let nxf = g.n.cross(&l.f);
                        if e & 1 == 0 {
                            fi += l.f;
                            ti += l.m - nxf * g.la;
                        } else {
                            fi -= l.f;
                            ti += -l.m - nxf * g.lb;
                        }
                    }
                    fs[o] += fi;
                    ts[o] += ti;
                }
            });
        }
        let mut pending = Pending { valid: true, ..Default::default() };
        for o in outs {
            pending.stored += o.stored;
            pending.damping += o.damping;
            pending.breaks.extend(o.breaks);
        }
        self.pending = pending;
        self.next = next;
        self.damp = damp;
        Ok(())
    }

    fn after_step(&mut self, ctx: &StepContext, _particles: &Particles) -> Result<(), RunError> {
        if !self.pending.valid {
            return Ok(());
        }
        std::mem::swap(&mut self.state, &mut self.next);
        let pending = std::mem::take(&mut self.pending);
        for br in &pending.breaks {
            let k = br.bond as usize;
            let g = self.types[self.kind[k] as usize].group as usize;
            if self.intact[k] != 0 {
                self.counts.intact[g] -= 1;
            }
            self.counts.modes[g][mode_slot(br.mode)] += 1;
            self.intact[k] = 0;
            self.released += br.energy;
            let t = &self.types[self.kind[k] as usize];
            self.events.push(BondBroken {
                time: ctx.time,
                step: ctx.step,
                bond: k,
                ids: (self.id_a[k], self.id_b[k]),
                kind: t.name.clone(),
                group: self.groups[t.group as usize].clone(),
                mode: br.mode,
                normal_stress: br.sigma,
                shear_stress: br.tau,
            });
        }
        self.stored = pending.stored;
        self.damping_loss += pending.damping;
        Ok(())
    }

    fn energy(&self) -> ProviderEnergy {
        ProviderEnergy { stored: self.stored, dissipated: self.damping_loss + self.released, work_in: 0.0 }
    }

    fn frames(&self, particles: &Particles) -> Vec<(String, Frame)> {
        vec![("bonds".into(), self.frame(particles))]
    }

    fn checkpoint(&self) -> Result<dem_core::provider::ProviderState, String> {
        let c = BondCheckpoint {
            a: self.a.clone(),
            b: self.b.clone(),
            id_a: self.id_a.clone(),
            id_b: self.id_b.clone(),
            intact: self.intact.clone(),
            params: self.params.clone(),
            state: self.state.clone(),
            n_particles: self.csr_off.len().saturating_sub(1),
            stored: self.stored,
            damping_loss: self.damping_loss,
            released: self.released,
            events: self.events.clone(),
        };
        dem_core::provider::ProviderState::encode(&c).map_err(|e| format!("bond state: {e}"))
    }

    fn restore(&mut self, state: &dem_core::provider::ProviderState, particles: &Particles) -> Result<(), String> {
        let c: BondCheckpoint = state
            .decode()
            .map_err(|e| format!("not a bond checkpoint of this version ({e}); the checkpoint is damaged or from another version"))?;
        if c.id_a != self.id_a || c.id_b != self.id_b {
            return Err(format!(
                "the checkpoint holds {} bonds between other particles than the {} of this set; create the bonds with the same scene, table and options",
                c.id_a.len(),
                self.len()
            ));
        }
        let nb = c.a.len();
        if [c.b.len(), c.id_a.len(), c.intact.len(), c.params.len(), c.state.len()].iter().any(|&l| l != nb) {
            return Err("bond arrays of different lengths: the checkpoint is damaged".into());
        }
        let n = particles.len();
        if c.n_particles != n {
            return Err(format!(
                "the bonds were saved for {} particles, the checkpoint holds {n}: the checkpoint is damaged",
                c.n_particles
            ));
        }
        if let Some(k) = c.intact.iter().position(|&x| x > 1) {
            return Err(format!("bond {k} has intact mark {}, not 0 or 1: the checkpoint is damaged", c.intact[k]));
        }
        // The dense indices must lie among the particles, and those of an intact bond name
        // its particles (the force loop trusts them; a broken bond may point at a particle
        // that has been removed).
        for k in 0..nb {
            let (i, j) = (c.a[k] as usize, c.b[k] as usize);
            let named = || particles.id[i] == c.id_a[k] && particles.id[j] == c.id_b[k];
            if i >= n || j >= n || (c.intact[k] == 1 && !named()) {
                return Err(format!(
                    "bond {k} names particle indices {i} and {j}, which do not hold its particles {} and {} (of {n}): the checkpoint is damaged",
                    c.id_a[k], c.id_b[k]
                ));
            }
        }
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        if let Some(k) = (0..nb).find(|&k| {
            let p = &c.params[k];
            ![p.sn, p.st, p.sigma_c, p.tau_c, p.radius].iter().all(|x| x.is_finite()) || !finite(&c.state[k].f) || !finite(&c.state[k].m)
        }) {
            return Err(format!("bond {k} has a parameter or load that is not finite: the checkpoint is damaged"));
        }
        if ![c.stored, c.damping_loss, c.released].iter().all(|x| x.is_finite()) {
            return Err("the bond energy accounts are not finite: the checkpoint is damaged".into());
        }
        if let Some(e) = c.events.iter().find(|e| e.bond >= nb) {
            return Err(format!("a break event names bond {} of {nb}: the checkpoint is damaged", e.bond));
        }
        self.a = c.a;
        self.b = c.b;
        self.intact = c.intact;
        self.params = c.params;
        self.state = c.state;
        self.next = vec![Load::default(); nb];
        if !self.damp.is_empty() {
            self.damp = vec![Load::default(); nb];
        }
        self.stored = c.stored;
        self.damping_loss = c.damping_loss;
        self.released = c.released;
        self.events = c.events;
        self.pending = Pending::default();
        self.build_csr(c.n_particles);
        self.recount();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::BondTable;
    use dem_core::{EffectRegistry, Scene};

    #[test]
    fn rotations_are_orthogonal_and_map_the_axis() {
        let n0 = Vec3::new(1.0, 0.2, -0.3).normalize();
        let n = Vec3::new(0.9, 0.35, -0.1).normalize();
        let v = Vec3::new(0.3, -2.0, 0.7);
        assert!((rotate_between(&n0, &n, &n0) - n).norm() < 1e-15);
        assert!((rotate_between(&n0, &n, &v).norm() - v.norm()).abs() < 1e-14);
        let s = spin(&n, 0.01, &v);
        assert!((s.norm() - v.norm()).abs() < 1e-14);
        assert!((s.dot(&n) - v.dot(&n)).abs() < 1e-14);
    }

    /// Physics reference 7 item 12: a pre-loaded bonded pair under rigid rotation keeps
    /// its load: |F| exactly, and the leak of normal force into shear vanishes as the
    /// step shrinks (O(dtheta) over a finite rotation; pure re-projection loses O(1)).
    #[test]
    fn preloaded_pair_keeps_its_load_under_rigid_rotation() {
        let scene = Scene::from_toml(
            r#"
            gravity = [0.0, 0.0, 0.0]
            [domain]
            lo = [-0.01, -0.01, -0.01]
            hi = [0.01, 0.01, 0.01]
            [run]
            dt = 1e-8
            [[material]]
            name = "steel"
            youngs_modulus = 1e6
            poisson = 0.3
            density = 7800.0
            [[particle_type]]
            name = "S"
            material = "steel"
            [[interaction]]
            materials = ["steel", "steel"]
            restitution = 0.5
            static_friction = 0.3
            [[particles]]
            kind = "list"
            type = "S"
            radius = 1e-3
            positions = [[-1e-3, 0.0, 0.0], [1e-3, 0.0, 0.0]]
        "#,
        )
        .unwrap();
        let sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
        let q = BondParams { sn: 5e13, st: 5e13 / 2.6, sigma_c: 1e30, tau_c: 1e30, radius: 1e-3 };
        let table = BondTable::single("A", "S-S", q);
        let base = BondSet::create(&sim, &table, &BondOptions { print_summary: false, ..Default::default() }).unwrap();
        let leak = |steps: usize| {
            let mut set = base.clone();
            let mut p = sim.particles().clone();
            let (ia, ib) = (set.a[0] as usize, set.b[0] as usize);
            let omega = Vec3::new(0.3, 0.0, 1.0).normalize() * 100.0;
            let turn = 0.5 * std::f64::consts::PI / omega.norm();
            let dt = turn / steps as f64;
            let x0 = [p.pos[ia], p.pos[ib]];
            let n_start = (x0[0] - x0[1]).normalize();
            set.state[0] = Load { f: n_start * 10.0, m: Vec3::zeros() };
            let (mut f, mut t) = (vec![Vec3::zeros(); 2], vec![Vec3::zeros(); 2]);
            for s in 1..=steps {
                let rot = nalgebra::Rotation3::new(omega * (s as f64 * dt));
                for (k, i) in [ia, ib].into_iter().enumerate() {
                    p.pos[i] = rot * x0[k];
                    p.vel[i] = omega.cross(&p.pos[i]);
                    p.omega[i] = omega;
                }
                let ctx = StepContext { step: s as u64, time: s as f64 * dt, dt, spring_dt: dt, vel_pred: &[], omega_pred: &[] };
                set.add_forces(&ctx, &p, &mut f, &mut t).unwrap();
                set.after_step(&ctx, &p).unwrap();
            }
            let l = set.load(0, &p);
            assert!((set.state[0].f.norm() - 10.0).abs() < 1e-9, "|F| = {}", set.state[0].f.norm());
            l.shear_force.norm() / 10.0
        };
        let (a, b) = (leak(1000), leak(2000));
        assert!(a < 1e-2, "shear leak {a:e}");
        assert!(b < 0.6 * a, "leak must shrink with the step: {a:e} -> {b:e}");
    }
}
