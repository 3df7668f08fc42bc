//! Small scenes for the verification tests, and a recorder for two-body impacts.

use crate::analytic::{G, GLASS, Mat};
use dem_core::{EffectRegistry, LawSpec, Scene, Simulation, Vec3};

pub use dem_core::builder::SceneBuilder;

impl From<&Mat> for dem_core::Material {
    fn from(m: &Mat) -> Self {
        m.material()
    }
}

/// The simulation of a built scene with the core effects, panicking with the error.
pub trait CoreSimulation {
    /// Builds it.
    fn simulation(self) -> Simulation;
}

impl CoreSimulation for SceneBuilder {
    fn simulation(self) -> Simulation {
        simulation(&self.scene)
    }
}

/// Builds the simulation of `scene` with the core effects, panicking with the error.
pub fn simulation(scene: &Scene) -> Simulation {
    Simulation::from_scene(scene, &EffectRegistry::with_core()).unwrap_or_else(|e| panic!("scene must build: {e}"))
}

/// Position, velocity and angular velocity of particle `id`.
pub fn state_of(sim: &Simulation, id: u64) -> (Vec3, Vec3, Vec3) {
    let i = sim.index_of(id).unwrap_or_else(|| panic!("particle {id} exists"));
    let p = sim.particles();
    (p.pos[i], p.vel[i], p.omega[i])
}

/// What happened during the impact of particles 0 and 1.
#[derive(Clone, Debug)]
pub struct ImpactRecord {
    /// Steps run.
    pub steps: u64,
    /// Steps after which the pair was reported touching by `contacts()`.
    pub contact_steps: u64,
    /// Contact onset, interpolated linearly between the samples around it [s].
    pub onset: f64,
    /// Contact end, interpolated linearly between the samples around it [s].
    pub end: f64,
    /// Largest overlap r_0 + r_1 - |x_0 - x_1| sampled at the end of a step [m].
    pub max_overlap: f64,
    /// Largest normal force magnitude reported by `contacts()` [N].
    pub max_normal_force: f64,
    /// Unit normal from 1 to 0 at the largest overlap.
    pub normal_at_max: Vec3,
    /// Velocities of 0 and 1 before the impact.
    pub v_before: [Vec3; 2],
    /// Angular velocities of 0 and 1 before the impact.
    pub w_before: [Vec3; 2],
    /// Velocities of 0 and 1 after the impact.
    pub v_after: [Vec3; 2],
    /// Angular velocities of 0 and 1 after the impact.
    pub w_after: [Vec3; 2],
}

impl ImpactRecord {
    /// Contact duration from the interpolated onset and end [s].
    pub fn duration(&self) -> f64 {
        self.end - self.onset
    }

    /// Normal coefficient of restitution -(v_rel' . n) / (v_rel . n), with n the normal at
    /// the largest overlap.
    pub fn restitution(&self) -> f64 {
        let n = self.normal_at_max;
        -(self.v_after[0] - self.v_after[1]).dot(&n) / (self.v_before[0] - self.v_before[1]).dot(&n)
    }
}

/// Steps `sim` until particles 0 and 1 have touched and separated again, sampling
/// the overlap every step; panics when that takes more than `max_steps`.
pub fn run_impact(sim: &mut Simulation, max_steps: u64) -> ImpactRecord {
    let dt = sim.dt();
    let r = [0u64, 1].map(|id| sim.particles().radius[sim.index_of(id).expect("particle exists")]);
    let overlap = |sim: &Simulation| {
        let (x0, _, _) = state_of(sim, 0);
        let (x1, _, _) = state_of(sim, 1);
        (r[0] + r[1] - (x0 - x1).norm(), (x0 - x1).normalize())
    };
    let (_, v0, w0) = state_of(sim, 0);
    let (_, v1, w1) = state_of(sim, 1);
    let (mut prev, _) = overlap(sim);
    assert!(prev < 0.0, "the spheres must start apart (overlap {prev:e} m)");
    let mut rec = ImpactRecord {
        steps: 0,
        contact_steps: 0,
        onset: f64::NAN,
        end: f64::NAN,
        max_overlap: 0.0,
        max_normal_force: 0.0,
        normal_at_max: Vec3::zeros(),
        v_before: [v0, v1],
        w_before: [w0, w1],
        v_after: [Vec3::zeros(); 2],
        w_after: [Vec3::zeros(); 2],
    };
    let mut after = 0;
    for k in 1..=max_steps {
        sim.step().unwrap_or_else(|e| panic!("impact step {k}: {e}"));
        rec.steps = k;
        let (d, n) = overlap(sim);
        let contacts = sim.contacts();
        if !contacts.is_empty() {
            rec.contact_steps += 1;
            for c in &contacts {
                rec.max_normal_force = rec.max_normal_force.max(c.normal_force.norm());
            }
        }
        let t = k as f64 * dt;
        if prev <= 0.0 && d > 0.0 && rec.onset.is_nan() {
            rec.onset = t - dt * d / (d - prev);
        }
        if prev > 0.0 && d <= 0.0 {
            rec.end = t - dt * d / (d - prev);
        }
        if d > rec.max_overlap {
            rec.max_overlap = d;
            rec.normal_at_max = n;
        }
        prev = d;
        if !rec.end.is_nan() {
            after += 1;
            if after > 3 {
                let (_, v0, w0) = state_of(sim, 0);
                let (_, v1, w1) = state_of(sim, 1);
                rec.v_after = [v0, v1];
                rec.w_after = [w0, w1];
                assert!(contacts.is_empty(), "the pair must be reported apart after separation");
                return rec;
            }
        }
    }
    panic!("no complete impact within {max_steps} steps (onset {:e} s, max overlap {:e} m)", rec.onset, rec.max_overlap);
}

/// 64 glass spheres (R = 1 mm) on and above a frozen 8 x 8 layer, periodic in x and
/// y, with friction, damping and EPSD2 rolling (so contacts carry tangential and rolling
/// history), under gravity.
pub fn periodic_pile() -> Scene {
    let mut rng = dem_core::rng::SplitMix64::new(11);
    let (r, s) = (1e-3, 2e-3);
    let floor: Vec<[f64; 3]> = (0..64).map(|k| [((k % 8) as f64 + 0.5) * s, ((k / 8) as f64 + 0.5) * s, 0.0]).collect();
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    // Bottom layer: resting in the pockets between four floor spheres with an overlap of
    // 3 nm (about the static overlap under gravity); three more layers 2.1 mm apart above them fall on it.
    let z0 = ((2.0 * r - 3e-9f64).powi(2) - 2.0 * (s / 2.0).powi(2)).sqrt();
    for k in 0..64 {
        let (ix, iy, iz) = (k % 4, (k / 4) % 4, k / 16);
        positions.push([(ix as f64 * 2.0 + 1.0) * s, (iy as f64 * 2.0 + 1.0) * s, z0 + iz as f64 * 2.1e-3]);
        // The bottom layer creeps (tangential and rolling history), the others are thrown down.
        let (lateral, down) = if iz == 0 { (1e-3, 0.0) } else { (0.05, -0.5) };
        velocities.push([rng.range(-lateral, lateral), rng.range(-lateral, lateral), down]);
    }
    SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.05)
        .law(LawSpec::with_rolling("epsd2"))
        .gravity([0.0, 0.0, -G])
        .domain([0.0, 0.0, -0.002], [8.0 * s, 8.0 * s, 0.05], [true, true, false])
        .skin(2e-5)
        .list("glass", r, floor, Vec::new(), true)
        .list("glass", r, positions, velocities, false)
        .build()
}
