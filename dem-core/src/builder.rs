//! Scenes written in Rust instead of TOML: the two beads of a verification case in a
//! few lines.
//!
//! ```
//! use dem_core::builder::SceneBuilder;
//! use dem_core::{EffectRegistry, Material};
//! // Two glass beads approaching head-on at 1 m/s each.
//! let sim = SceneBuilder::new()
//!     .material(Material::from_youngs("glass", 4.8e10, 0.2, 2800.0))
//!     .interaction("glass", "glass", 0.5, 0.3, 0.0)
//!     .dt(2e-7)
//!     .sphere("glass", 0.01, [-0.0101, 0.0, 0.0], [1.0, 0.0, 0.0])
//!     .sphere("glass", 0.01, [0.0101, 0.0, 0.0], [-1.0, 0.0, 0.0])
//!     .build_simulation(&EffectRegistry::with_core())
//!     .unwrap();
//! assert_eq!(sim.particles().len(), 2);
//! ```

use crate::contact::{EffectRegistry, LawSpec};
use crate::domain::Domain;
use crate::error::ConfigError;
use crate::material::{Interaction, Material};
use crate::particles::ParticleType;
use crate::scene::{ContactSettings, OutputSettings, ParticleSource, RunSettings, Scene};
use crate::simulation::Simulation;

/// Builds a [`Scene`]: no gravity, a closed box of +-0.1 m, one worker thread and
/// the default Hertz-Mindlin law unless told otherwise. Each material added also
/// defines a particle type of the same name.
#[derive(Clone, Debug)]
pub struct SceneBuilder {
    /// The scene being built.
    pub scene: Scene,
}

impl Default for SceneBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl SceneBuilder {
    /// An empty scene (see the type's documentation for the defaults).
    pub fn new() -> Self {
        SceneBuilder {
            scene: Scene {
                gravity: [0.0; 3],
                domain: Domain { lo: [-0.1; 3], hi: [0.1; 3], periodic: [false; 3] },
                run: RunSettings { threads: 1, ..RunSettings::default() },
                materials: Vec::new(),
                particle_types: Vec::new(),
                interactions: Vec::new(),
                contact: ContactSettings::default(),
                particles: Vec::new(),
                output: OutputSettings::default(),
                seed: None,
                stages: Vec::new(),
                remove: Vec::new(),
                factories: Vec::new(),
                record: Vec::new(),
            },
        }
    }

    /// Adds a material and a particle type of the same name.
    pub fn material(mut self, m: impl Into<Material>) -> Self {
        let m = m.into();
        self.scene.particle_types.push(ParticleType { name: m.name.clone(), material: m.name.clone() });
        self.scene.materials.push(m);
        self
    }

    /// Adds the interaction of materials `a` and `b`.
    pub fn interaction(
        mut self,
        a: impl AsRef<str>,
        b: impl AsRef<str>,
        restitution: f64,
        static_friction: f64,
        rolling_friction: f64,
    ) -> Self {
        self.scene.interactions.push(Interaction::new(a.as_ref(), b.as_ref(), restitution, static_friction, rolling_friction));
        self
    }

    /// Sets gravity [m/s^2].
    pub fn gravity(mut self, g: [f64; 3]) -> Self {
        self.scene.gravity = g;
        self
    }

    /// Sets the domain.
    pub fn domain(mut self, lo: [f64; 3], hi: [f64; 3], periodic: [bool; 3]) -> Self {
        self.scene.domain = Domain { lo, hi, periodic };
        self
    }

    /// Sets the time step [s].
    pub fn dt(mut self, dt: f64) -> Self {
        self.scene.run.dt = Some(dt);
        self
    }

    /// Sets the largest expected impact speed for the Hertz time-step limit [m/s].
    pub fn max_velocity(mut self, v: f64) -> Self {
        self.scene.run.max_velocity = v;
        self
    }

    /// Sets the neighbour-list skin [m].
    pub fn skin(mut self, skin: f64) -> Self {
        self.scene.run.skin = Some(skin);
        self
    }

    /// Sets the number of worker threads.
    pub fn threads(mut self, n: usize) -> Self {
        self.scene.run.threads = n;
        self
    }

    /// Sets the global seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.scene.seed = Some(seed);
        self
    }

    /// Sets the default contact law.
    pub fn law(mut self, law: LawSpec) -> Self {
        self.scene.contact.default = law;
        self
    }

    /// Adds one free sphere of type `kind` (its id is the number of particles before it).
    pub fn sphere(self, kind: &str, radius: f64, position: [f64; 3], velocity: [f64; 3]) -> Self {
        self.list(kind, radius, vec![position], vec![velocity], false)
    }

    /// Adds one frozen sphere of type `kind`.
    pub fn frozen_sphere(self, kind: &str, radius: f64, position: [f64; 3]) -> Self {
        self.list(kind, radius, vec![position], Vec::new(), true)
    }

    /// Adds a list of spheres of one radius.
    pub fn list(self, kind: &str, radius: f64, positions: Vec<[f64; 3]>, velocities: Vec<[f64; 3]>, frozen: bool) -> Self {
        self.source(ParticleSource::List { kind: kind.into(), radius, positions, velocities, frozen })
    }

    /// Adds any particle source (a lattice, a region insertion ...).
    pub fn source(mut self, source: ParticleSource) -> Self {
        self.scene.particles.push(source);
        self
    }

    /// The scene.
    pub fn build(self) -> Scene {
        self.scene
    }

    /// The simulation of the scene with the effects of `registry`.
    pub fn build_simulation(&self, registry: &EffectRegistry) -> Result<Simulation, ConfigError> {
        Simulation::from_scene(&self.scene, registry)
    }
}
