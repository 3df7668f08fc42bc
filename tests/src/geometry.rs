//! Helpers for the wall tests (`tests/tests/geometry_*.rs`): materials of the wall
//! benchmarks, a simulation with walls, and a recorder of sphere-floor impacts.

use crate::analytic::{GLASS, Mat};
use crate::scenes::{SceneBuilder, simulation, state_of};
use dem_core::{EffectRegistry, LawSpec, Simulation, Vec3};
use dem_geometry::{Wall, Walls, WallsHandle};

/// Aluminium alloy of Chung & Ooi Test 2 (E = 70 GPa, nu = 0.30, rho = 2699; reference 5).
pub const AL_ALLOY_T2: Mat = Mat { name: "al_alloy", youngs: 7.0e10, poisson: 0.30, density: 2699.0 };
/// Magnesium alloy of Chung & Ooi Test 2 (E = 40 GPa, nu = 0.35, rho = 1800; reference 5).
pub const MG_ALLOY: Mat = Mat { name: "mg_alloy", youngs: 4.0e10, poisson: 0.35, density: 1800.0 };
/// The study's Q235 steel: G = 82.3 GPa, nu = 0.288 (E = 2 G (1 + nu)), rho = 7860.
pub const Q235: Mat = Mat { name: "q235", youngs: 2.0 * 82.3e9 * 1.288, poisson: 0.288, density: 7860.0 };

/// Effective modulus of a particle against a rigid wall, E* = E / (1 - nu^2) (reference 1.1).
pub fn e_rigid(m: &Mat) -> f64 {
    m.youngs / (1.0 - m.poisson * m.poisson)
}

/// The simulation of `b` with `walls` added (core effects), and the walls' handle.
pub fn wall_sim(b: SceneBuilder, walls: Vec<Wall>) -> (Simulation, WallsHandle) {
    let mut sim = simulation(&b.build());
    let w = Walls::new(walls, &sim, &EffectRegistry::with_core()).unwrap_or_else(|e| panic!("walls must build: {e}"));
    let h = w.handle();
    sim.add_provider(Box::new(w)).unwrap_or_else(|e| panic!("walls must fit the time step: {e}"));
    (sim, h)
}

/// A glass bead (R = 1 mm) hitting a rigid Q235 plane (`floor`, z = 0) at 0.5 m/s, 45
/// degrees from the normal, spinning at 300 rad/s about x (e = 0.5, mu = 0.5,
/// mu_r = 0.05, EPSD2): its contact slides and its rolling spring loads.
pub fn oblique_wall_impact(dt: f64) -> (Simulation, WallsHandle) {
    let (r, v, a) = (1e-3, 0.5, 45f64.to_radians());
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.5, 0.05)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.05)
        .law(LawSpec::with_rolling("epsd2"))
        .dt(dt)
        .max_velocity(2.0)
        .sphere("glass", r, [0.0, 0.0, r + 1e-6], [v * a.sin(), 0.0, -v * a.cos()]);
    let (mut sim, h) = wall_sim(b, vec![Wall::plane("floor", "q235", [0.0; 3], [0.0, 0.0, 1.0]).rigid()]);
    sim.set_angular_velocity(0, Vec3::new(300.0, 0.0, 0.0)).unwrap();
    (sim, h)
}

/// What happened while particle 0 hit the surface z = `z0` (normal +z) of wall `wall`.
#[derive(Clone, Debug)]
pub struct WallImpact {
    /// Velocity and angular velocity before.
    pub before: (Vec3, Vec3),
    /// Velocity and angular velocity after.
    pub after: (Vec3, Vec3),
    /// Largest overlap r - (z - z0) at the end of a step [m].
    pub max_overlap: f64,
    /// Largest |F_z| on the wall's load cell [N].
    pub max_force: f64,
    /// Contact onset and end, interpolated linearly in the overlap [s].
    pub onset: f64,
    /// See `onset`.
    pub end: f64,
}

impl WallImpact {
    /// Contact duration [s].
    pub fn duration(&self) -> f64 {
        self.end - self.onset
    }
    /// Normal restitution -v'_z / v_z.
    pub fn restitution(&self) -> f64 {
        -self.after.0.z / self.before.0.z
    }
}

/// Steps until particle 0 has touched the surface z = `z0` and left it.
pub fn run_wall_impact(sim: &mut Simulation, h: &WallsHandle, wall: &str, z0: f64, max_steps: u64) -> WallImpact {
    let r = sim.particles().radius[sim.index_of(0).unwrap()];
    let overlap = |s: &Simulation| r - (state_of(s, 0).0.z - z0);
    let (_, v0, w0) = state_of(sim, 0);
    let mut prev = overlap(sim);
    assert!(prev < 0.0, "the sphere must start clear of the wall");
    let mut rec = WallImpact { before: (v0, w0), after: (v0, w0), max_overlap: 0.0, max_force: 0.0, onset: f64::NAN, end: f64::NAN };
    let dt = sim.dt();
    for _ in 0..max_steps {
        sim.step().expect("stable");
        let o = overlap(sim);
        let t = sim.time();
        if prev < 0.0 && o >= 0.0 {
            rec.onset = t - dt * o / (o - prev);
        }
        if prev >= 0.0 && o < 0.0 {
            rec.end = t - dt * o / (o - prev);
            let (_, v, w) = state_of(sim, 0);
            // One more step of free flight to be clear of the contact.
            rec.after = (v, w);
            return rec;
        }
        rec.max_overlap = rec.max_overlap.max(o);
        rec.max_force = rec.max_force.max(h.load(wall).unwrap().force.z.abs());
        prev = o;
    }
    panic!("no rebound within {max_steps} steps");
}
