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

pub use dem_core::bench_scenes::state_hash;

/// Position, velocity and angular velocity of particle `id`.
pub fn state_of(sim: &Simulation, id: u64) -> (Vec3, Vec3, Vec3) {
    let i = sim.index_of(id).unwrap_or_else(|| panic!("particle {id} exists"));
    let p = sim.particles();
    (p.pos[i], p.vel[i], p.omega[i])
}

pub use dem_core::impact::ImpactRecord;

/// Steps `sim` until particles 0 and 1 have touched and separated again
/// ([`dem_core::impact::record_impact`]); panics when that fails.
pub fn run_impact(sim: &mut Simulation, max_steps: u64) -> ImpactRecord {
    dem_core::impact::record_impact(sim, 0, 1, max_steps).unwrap_or_else(|e| panic!("impact: {e}"))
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

/// Checks a `[run]` switch that defaults to on (`key`, read by `get`, set by `set`):
/// on in the settled-bed scene, not written while on (so scene hashes stay as they
/// were), written and read back when off, part of `Scene::hash` then, and taken by its
/// path `run.<key>` in a model document (as `straw ... --set` takes it), where it
/// changes `Model::hash`.
pub fn check_run_switch(key: &str, get: fn(&dem_core::Scene) -> bool, set: fn(&mut dem_core::Scene, bool)) {
    use dem_core::model::{Model, ModelRegistry};
    let on = dem_core::bench_scenes::settled_bed(3, 2, 1e-5);
    assert!(get(&on), "{key}: on by default");
    assert!(!on.to_toml().contains(key), "{key}: the default is not written (scene hashes stay as they were)");
    let mut off = on.clone();
    set(&mut off, false);
    let text = off.to_toml();
    assert!(text.contains(&format!("{key} = false")), "{key}: written when off:\n{text}");
    assert!(!get(&Scene::from_toml(&text).unwrap()), "{key}: read back");
    assert_ne!(off.hash(), on.hash(), "{key}: a checkpoint of one does not resume as the other");
    let dir = std::env::temp_dir();
    let mut model = Model::from_toml(&on.to_toml(), &dir, &ModelRegistry::with_core()).unwrap();
    let before = model.hash();
    model.apply_settings(&[format!("run.{key}=false")]).unwrap();
    assert!(!get(model.scene()), "{key}: set by path");
    assert_ne!(model.hash(), before, "{key}: a result of one does not stand for the other");
}
