//! Helpers for the dem-bonds tests: small bonded scenes (chains, pairs, clusters) in
//! the units of the worked example of physics reference 4.4, its bond parameters, and
//! a test-only force provider that applies loads and global viscous damping.

use dem_bonds::{BondEntry, BondOptions, BondParams, BondSet, BondTable, SharedBonds};
use dem_core::{EffectRegistry, ForceProvider, ParticleId, Particles, RunError, Scene, Simulation, StepContext, Vec3};

/// Particle radius of the worked example [m].
pub const R: f64 = 1e-3;
/// Bond length (touching spheres) [m].
pub const L: f64 = 2e-3;
/// Normal stiffness per unit area [N/m^3].
pub const SN: f64 = 5e13;
/// Mass of one steel sphere of radius 1 mm [kg] (reference: 3.267256e-5).
pub const MASS: f64 = 7800.0 * 4.0 / 3.0 * std::f64::consts::PI * R * R * R;

/// The worked example's bond: S_n = 5e13, S_t = S_n/2.6, R_B = 1 mm, sigma_c = tau_c = 1e7 Pa.
pub fn worked_params() -> BondParams {
    BondParams { sn: SN, st: SN / 2.6, sigma_c: 1e7, tau_c: 1e7, radius: 1e-3 }
}

/// The worked example's bond, unbreakable.
pub fn strong_params() -> BondParams {
    BondParams { sigma_c: 1e30, tau_c: 1e30, ..worked_params() }
}

/// A table of one group "A" bonding the types S (steel) and H (heavy) in all pairs.
pub fn table(p: BondParams) -> BondTable {
    BondTable {
        entries: vec![BondEntry {
            group: "A".into(),
            pairs: vec!["S-S".into(), "S-H".into(), "H-H".into()],
            sn: p.sn,
            st: p.st,
            sigma_c: p.sigma_c,
            tau_c: p.tau_c,
            radius: p.radius,
        }],
        spread: None,
    }
}

/// One sphere of a test scene (radius [`R`]).
#[derive(Clone, Copy, Debug)]
pub struct Body {
    /// Centre [m].
    pub pos: [f64; 3],
    /// Velocity [m/s].
    pub vel: [f64; 3],
    /// Frozen (clamped: no translation, no rotation).
    pub frozen: bool,
    /// Heavy (density 7.8e12: moves at a nearly constant velocity, a kinematic driver).
    pub heavy: bool,
}

impl Body {
    /// A steel sphere at rest.
    pub fn at(pos: [f64; 3]) -> Self {
        Body { pos, vel: [0.0; 3], frozen: false, heavy: false }
    }
}

/// A chain of `n + 1` touching steel spheres along x from the origin, the first frozen.
pub fn chain(n: usize) -> Vec<Body> {
    (0..=n).map(|k| Body { frozen: k == 0, ..Body::at([k as f64 * L, 0.0, 0.0]) }).collect()
}

/// A scene of the bodies (one list source each, so ids follow the order), no gravity,
/// steel of density 7800 made very soft (E = 1e6 Pa) so that contact forces are
/// negligible against the bonds.
pub fn scene(bodies: &[Body], dt: f64, threads: usize) -> Scene {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for b in bodies {
        for c in 0..3 {
            lo[c] = lo[c].min(b.pos[c] - 0.01);
            hi[c] = hi[c].max(b.pos[c] + 0.01);
        }
    }
    let mut s = format!(
        "gravity = [0.0, 0.0, 0.0]\n[domain]\nlo = {lo:?}\nhi = {hi:?}\n[run]\ndt = {dt:e}\nthreads = {threads}\n\
         [[material]]\nname = \"steel\"\nyoungs_modulus = 1e6\npoisson = 0.3\ndensity = 7800.0\n\
         [[material]]\nname = \"heavy\"\nyoungs_modulus = 1e6\npoisson = 0.3\ndensity = 7.8e12\n\
         [[particle_type]]\nname = \"S\"\nmaterial = \"steel\"\n[[particle_type]]\nname = \"H\"\nmaterial = \"heavy\"\n"
    );
    for m in [["steel", "steel"], ["steel", "heavy"], ["heavy", "heavy"]] {
        s.push_str(&format!("[[interaction]]\nmaterials = {m:?}\nrestitution = 0.5\nstatic_friction = 0.3\n"));
    }
    for b in bodies {
        s.push_str(&format!(
            "[[particles]]\nkind = \"list\"\ntype = \"{}\"\nradius = {R:e}\npositions = [{:?}]\nvelocities = [{:?}]\nfrozen = {}\n",
            if b.heavy { "H" } else { "S" },
            b.pos,
            b.vel,
            b.frozen
        ));
    }
    Scene::from_toml(&s).expect("test scene")
}

/// A simulation of `bodies` with bonds of `params` (bond damping ratio `beta`), and
/// the shared bond set.
pub fn bonded(bodies: &[Body], dt: f64, threads: usize, params: BondParams, beta: f64) -> (Simulation, SharedBonds) {
    let mut sim = Simulation::from_scene(&scene(bodies, dt, threads), &EffectRegistry::with_core()).expect("simulation");
    let options = BondOptions { damping_ratio: beta, print_summary: false, ..Default::default() };
    let bonds = SharedBonds::new(BondSet::create(&sim, &table(params), &options).expect("bonds"));
    sim.add_provider(bonds.provider()).expect("bond provider");
    (sim, bonds)
}

/// Test-only loads: constant (or linearly ramped) forces and torques on chosen
/// particles, and optional global viscous damping -alpha m v, -alpha I w (to reach a
/// static equilibrium quickly; it vanishes at rest, so the equilibrium is unchanged).
#[derive(Clone, Debug, Default)]
pub struct Loads {
    /// (particle id, force [N], torque [N m]).
    pub items: Vec<(ParticleId, Vec3, Vec3)>,
    /// Ramp the loads from 0 to full over this time [s] (0: applied at once).
    pub ramp_time: f64,
    /// Global damping rate alpha [1/s].
    pub alpha: f64,
}

impl ForceProvider for Loads {
    fn name(&self) -> &str {
        "test loads"
    }
    fn add_forces(&mut self, ctx: &StepContext, p: &Particles, force: &mut [Vec3], torque: &mut [Vec3]) -> Result<(), RunError> {
        let s = if self.ramp_time > 0.0 { (ctx.time / self.ramp_time).min(1.0) } else { 1.0 };
        for (id, f, t) in &self.items {
            if let Some(i) = p.id.iter().position(|x| x == id) {
                force[i] += f * s;
                torque[i] += t * s;
            }
        }
        if self.alpha > 0.0 {
            for i in 0..p.len() {
                if !p.is_frozen(i) {
                    force[i] -= p.vel[i] * (self.alpha * p.mass[i]);
                    torque[i] -= p.omega[i] * (self.alpha * p.inertia(i));
                }
            }
        }
        Ok(())
    }
}

/// Position of particle `id`.
pub fn pos(sim: &Simulation, id: ParticleId) -> Vec3 {
    sim.particles().pos[sim.index_of(id).expect("particle")]
}
