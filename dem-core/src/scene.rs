//! Scenes in TOML: everything a run needs, and nothing else, so that a run is fully
//! determined by scene + seed.
//!
//! ```toml
//! gravity = [0.0, 0.0, -9.81]
//! [domain]
//! lo = [-0.03, -0.03, 0.0]
//! hi = [0.03, 0.03, 0.1]
//! periodic = [true, true, false]
//! [run]
//! dt = 1e-5          # optional: defaults to safety x the stable limit
//! duration = 0.05
//! [[material]]
//! name = "straw"
//! youngs_modulus = 8.76e6
//! poisson = 0.27
//! density = 1647.0
//! [[particle_type]]
//! name = "straw"
//! material = "straw"
//! [[interaction]]
//! materials = ["straw", "straw"]
//! restitution = 0.437
//! static_friction = 0.579
//! rolling_friction = 0.00192
//! [contact.default]
//! normal = { model = "hertz" }
//! damping = { model = "restitution" }
//! tangential = { model = "mindlin" }
//! rolling = { model = "epsd2" }
//! [[particles]]
//! kind = "random"
//! type = "straw"
//! count = 200
//! radius = [0.9e-3, 1.0e-3]
//! lo = [-0.03, -0.03, 0.01]
//! hi = [0.03, 0.03, 0.09]
//! seed = 1
//! [output]
//! dir = "out/pour"
//! every = 500
//! ```

use crate::contact::{EffectSpec, LawSpec};
use crate::domain::Domain;
use crate::error::{ConfigError, positive};
use crate::material::{Interaction, Material};
use crate::math::{Vec3, vec3};
use crate::particles::{NewParticle, ParticleType};
use crate::region::Region;
use crate::rng::SplitMix64;
use crate::stage::{FactorySpec, RecordSpec, RemoveSpec, StageSpec};
use serde::{Deserialize, Serialize};

/// A complete scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Gravitational acceleration [m/s^2].
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// The simulation box.
    pub domain: Domain,
    /// Time stepping and run length.
    #[serde(default)]
    pub run: RunSettings,
    /// Materials.
    #[serde(rename = "material", default)]
    pub materials: Vec<Material>,
    /// Particle types.
    #[serde(rename = "particle_type", default)]
    pub particle_types: Vec<ParticleType>,
    /// Interaction parameters per pair of materials.
    #[serde(rename = "interaction", default)]
    pub interactions: Vec<Interaction>,
    /// Contact laws.
    #[serde(default)]
    pub contact: ContactSettings,
    /// Particle sources.
    #[serde(default)]
    pub particles: Vec<ParticleSource>,
    /// Output.
    #[serde(default)]
    pub output: OutputSettings,
    /// The global seed: every random source without a `seed` of its own, and every
    /// other random choice of a run (bond spreads ...), derives its seed from this one
    /// ([`Scene::derived_seed`]). Absent: sources use seed 0 unless they give one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The stages of the experiment (none: one stage of `[run]`'s length).
    #[serde(rename = "stage", default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageSpec>,
    /// Regions whose particles are kept; the others are removed and counted.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove: Vec<RemoveSpec>,
    /// Particles inserted over time.
    #[serde(rename = "factory", default, skip_serializing_if = "Vec::is_empty")]
    pub factories: Vec<FactorySpec>,
    /// Time series of observed quantities.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub record: Vec<RecordSpec>,
}

/// The top-level keys of a scene, in the order of [`Scene`]'s fields.
pub const SCENE_KEYS: &[&str] = &[
    "gravity",
    "domain",
    "run",
    "material",
    "particle_type",
    "interaction",
    "contact",
    "particles",
    "output",
    "seed",
    "stage",
    "remove",
    "factory",
    "record",
];

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl Scene {
    /// Parses a scene from TOML; errors name the line, the field and the allowed values.
    pub fn from_toml(text: &str) -> Result<Scene, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Writes the scene as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// A stable 64-bit hash of the physics of the scene (FNV-1a over its TOML form),
    /// to check that a checkpoint belongs to the scene: without the thread count and
    /// output settings, which do not change results, and without the run's and the
    /// stages' lengths and end conditions, so that a run can be extended (a longer
    /// `duration`) and resumed. The model hash (`dem_core::model::Model::hash`) keeps
    /// them: it names a result.
    pub fn hash(&self) -> u64 {
        let mut physics = self.clone();
        physics.run.threads = 0;
        (physics.run.steps, physics.run.duration) = (None, None);
        for s in &mut physics.stages {
            (s.duration, s.steps, s.output_every) = (None, None, None);
            s.until.clear();
            (s.min_duration, s.check_every) = (0.0, 1);
        }
        physics.output = OutputSettings::default();
        physics.to_toml().bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
    }

    /// The seed of random choice `label` (for example `particles[2]` or `bonds`),
    /// derived from the global seed, so one number reseeds a whole run; without a global
    /// seed, 0 (the behaviour of scenes written before there was one).
    ///
    /// ```
    /// let mut scene = dem_core::Scene::from_toml("[domain]\nlo = [0.0, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]").unwrap();
    /// assert_eq!(scene.derived_seed("bonds"), 0);
    /// scene.seed = Some(7);
    /// let (a, b) = (scene.derived_seed("bonds"), scene.derived_seed("particles[0]"));
    /// assert!(a != b && a != 0);
    /// scene.seed = Some(8);
    /// assert_ne!(scene.derived_seed("bonds"), a);
    /// ```
    pub fn derived_seed(&self, label: &str) -> u64 {
        let Some(g) = self.seed else { return 0 };
        let h = label.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        SplitMix64::new(g ^ h).next_u64()
    }

    /// Checks what no single part can: names unique, `[[contact.pair]]` naming known
    /// types and effects, run lengths finite (a `duration = inf` would schedule 2^64
    /// steps), then the stages.
    pub fn validate(&self, registry: &crate::contact::EffectRegistry) -> Result<(), ConfigError> {
        for (list, key) in [
            (self.materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), "material"),
            (self.particle_types.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(), "particle_type"),
        ] {
            for (k, name) in list.iter().enumerate() {
                if list[..k].contains(name) {
                    return Err(ConfigError::invalid(format!("{key}[{k}].name"), name, "is defined twice; names must be unique"));
                }
            }
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(ConfigError::invalid(
                "gravity",
                format!("{:?}", self.gravity),
                "must be three finite numbers [m/s^2], e.g. [0.0, 0.0, -9.81]",
            ));
        }
        check_prefix(&self.output.prefix)?;
        if let Some(d) = self.run.duration
            && !(d.is_finite() && d > 0.0 && d <= 1e7)
        {
            return Err(ConfigError::invalid("run.duration", d, "must be a finite time in (0, 1e7] s"));
        }
        if let Some(n) = self.run.steps
            && n > 1_000_000_000_000
        {
            return Err(ConfigError::invalid("run.steps", n, "must be at most 1e12"));
        }
        for (k, p) in self.contact.pair.iter().enumerate() {
            let f = format!("contact.pair[{k}]");
            self.type_index(&format!("{f}.types[0]"), &p.types[0])?;
            self.type_index(&format!("{f}.types[1]"), &p.types[1])?;
            let law = p.overrides();
            for stage in crate::contact::Stage::ALL {
                if let Some(spec) = law.stage(stage)
                    && spec.model != "none"
                    && registry.get(&spec.model).is_none()
                {
                    return Err(ConfigError::Unknown {
                        field: format!("{f}.{}.model", stage.keyword()),
                        what: "contact effect".into(),
                        name: spec.model.clone(),
                        known: registry.iter().map(|e| e.keyword).collect::<Vec<_>>().join(", "),
                    });
                }
            }
        }
        self.validate_stages()
    }

    /// Checks the stages and removal regions (names unique, references known).
    pub fn validate_stages(&self) -> Result<(), ConfigError> {
        for (k, st) in self.stages.iter().enumerate() {
            st.validate(&format!("stage[{k}]"))?;
            if self.stages[..k].iter().any(|o| o.name == st.name) {
                return Err(ConfigError::invalid(format!("stage[{k}].name"), &st.name, "stage names must be unique"));
            }
            for (list, key) in [(&st.freeze, "freeze"), (&st.release, "release")] {
                for (j, name) in list.iter().enumerate() {
                    self.type_index(&format!("stage[{k}].{key}[{j}]"), name)?;
                }
            }
        }
        for (k, r) in self.remove.iter().enumerate() {
            r.validate(&format!("remove[{k}]"), &self.stages)?;
        }
        for (k, r) in self.record.iter().enumerate() {
            r.validate(&format!("record[{k}]"), &self.stages)?;
            if self.record[..k].iter().any(|o| o.name == r.name) {
                return Err(ConfigError::invalid(format!("record[{k}].name"), &r.name, "record names must be unique"));
            }
        }
        for (k, f) in self.factories.iter().enumerate() {
            f.validate(&format!("factory[{k}]"), &self.stages)?;
            self.type_index(&format!("factory[{k}].type"), &f.kind)?;
            f.radius.check(&format!("factory[{k}].radius"))?;
        }
        Ok(())
    }

    /// Index of the particle type `name`.
    pub fn type_index(&self, field: &str, name: &str) -> Result<u16, ConfigError> {
        self.particle_types.iter().position(|t| t.name == name).map(|i| i as u16).ok_or_else(|| ConfigError::Unknown {
            field: field.into(),
            what: "particle type".into(),
            name: name.into(),
            known: self.particle_types.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// The law for particle types `a` and `b`: the default with the stages a
    /// `[[contact.pair]]` override gives replaced (`model = "none"` removes a stage).
    pub fn law_for(&self, a: &str, b: &str) -> LawSpec {
        let mut law = self.contact.default.clone();
        for p in &self.contact.pair {
            if (p.types[0] == a && p.types[1] == b) || (p.types[0] == b && p.types[1] == a) {
                for (slot, over) in [
                    (&mut law.normal, &p.normal),
                    (&mut law.damping, &p.damping),
                    (&mut law.cohesion, &p.cohesion),
                    (&mut law.tangential, &p.tangential),
                    (&mut law.rolling, &p.rolling),
                    (&mut law.twisting, &p.twisting),
                ] {
                    if let Some(o) = over {
                        *slot = if o.model == "none" { None } else { Some(o.clone()) };
                    }
                }
            }
        }
        for slot in [&mut law.normal, &mut law.damping, &mut law.cohesion, &mut law.tangential, &mut law.rolling, &mut law.twisting] {
            if slot.as_ref().is_some_and(|s| s.model == "none") {
                *slot = None;
            }
        }
        law
    }

    /// Generates the particles of every source, in order (deterministic for a seed).
    pub fn generate_particles(&self) -> Result<Vec<NewParticle>, ConfigError> {
        let mut out = Vec::new();
        for (k, s) in self.particles.iter().enumerate() {
            s.generate(&format!("particles[{k}]"), self, &mut out)?;
        }
        Ok(out)
    }
}

/// Time stepping and run length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Time step [s]; default: `safety` x the stable limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Fraction of the stable limit (min of Rayleigh and Hertz times) used as the
    /// largest allowed step.
    #[serde(default = "default_safety")]
    pub safety: f64,
    /// Run length in steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// Run length in simulated seconds (used when `steps` is absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Neighbour-list skin [m]; default 0.2 x the largest radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<f64>,
    /// Largest expected impact speed, for the Hertz time limit [m/s].
    #[serde(default = "default_max_velocity")]
    pub max_velocity: f64,
    /// Run with a step above the stable limit (with a warning).
    #[serde(default)]
    pub allow_large_time_step: bool,
    /// Worker threads (0 = all cores).
    #[serde(default)]
    pub threads: usize,
    /// Remove (and count) particles that leave the domain instead of stopping the run
    /// with an error.
    #[serde(default)]
    pub remove_outside_domain: bool,
    /// Book the energy that contact damping and friction dissipate, for the energy
    /// budget ([`EnergyBudget`](crate::EnergyBudget)). Off, the contact kernel skips
    /// what only the losses need (27 % of its operations on the core law; a dense bed's
    /// step 2-6 % faster on a Zen 1 EPYC) with the same trajectory to the bit, and the
    /// budget's particle-contact dissipation stays at zero, marked untracked (walls and
    /// bonds still book theirs).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub track_dissipation: bool,
    /// Evaluate the velocity-dependent contact forces (dashpots, the friction and
    /// rolling work) at velocities predicted for the force time, v(t + dt/2) +
    /// F(t) dt / 2m, rather than at the half-step velocity v(t + dt/2). Predicted,
    /// the coefficient of restitution comes out second order in dt (HM-4: 8e-4 off at
    /// 100 steps per contact, e = 0.1); at the half step, as LIGGGHTS evaluates it, first
    /// order (2.4e-2). Off, the pair kernel reads and computes no predicted relative
    /// velocity (with `track_dissipation` off too, the five-plane bed's step takes
    /// 12-14 % less time on a Zen 1 EPYC).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub predict_velocities: bool,
}

fn yes() -> bool {
    true
}
fn is_true(x: &bool) -> bool {
    *x
}

fn default_safety() -> f64 {
    0.2
}
fn default_max_velocity() -> f64 {
    1.0
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            dt: None,
            safety: default_safety(),
            steps: None,
            duration: None,
            skin: None,
            max_velocity: default_max_velocity(),
            allow_large_time_step: false,
            threads: 0,
            remove_outside_domain: false,
            track_dissipation: true,
            predict_velocities: true,
        }
    }
}

/// `[contact]`: the default law and per-type-pair overrides.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSettings {
    /// The law of every pair without an override.
    #[serde(default)]
    pub default: LawSpec,
    /// Overrides per pair of particle types.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pair: Vec<PairLaw>,
}

/// `[[contact.pair]]`: stages that differ for one pair of particle types.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairLaw {
    /// The two particle type names.
    pub types: [String; 2],
    /// Normal stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<EffectSpec>,
    /// Damping stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<EffectSpec>,
    /// Cohesion stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cohesion: Option<EffectSpec>,
    /// Tangential stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangential: Option<EffectSpec>,
    /// Rolling stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling: Option<EffectSpec>,
    /// Twisting stage override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twisting: Option<EffectSpec>,
}

impl PairLaw {
    /// The stages this override gives, as a law (the stages it leaves out absent).
    pub fn overrides(&self) -> LawSpec {
        LawSpec {
            normal: self.normal.clone(),
            damping: self.damping.clone(),
            cohesion: self.cohesion.clone(),
            tangential: self.tangential.clone(),
            rolling: self.rolling.clone(),
            twisting: self.twisting.clone(),
        }
    }
}

/// A radius given as one value or as a `[min, max]` range (sampled uniformly).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RadiusSpec {
    /// Every particle has this radius [m].
    Fixed(f64),
    /// Uniform in [min, max] [m].
    Range([f64; 2]),
}

impl RadiusSpec {
    /// Checks the radii; `field` is the spec's path.
    pub fn check(&self, field: &str) -> Result<(), ConfigError> {
        match *self {
            RadiusSpec::Fixed(r) => positive(field, r).map(|_| ()),
            RadiusSpec::Range([a, b]) => {
                positive(&format!("{field}[0]"), a)?;
                positive(&format!("{field}[1]"), b)?;
                if b < a {
                    return Err(ConfigError::invalid(format!("{field}[1]"), b, format!("must be >= {field}[0] = {a}")));
                }
                Ok(())
            }
        }
    }

    /// A radius drawn from the spec.
    pub fn sample(&self, rng: &mut SplitMix64) -> f64 {
        match *self {
            RadiusSpec::Fixed(r) => r,
            RadiusSpec::Range([a, b]) => rng.range(a, b),
        }
    }

    /// Mean volume of a particle [m^3] (for a uniform radius in [a, b]: the mean of
    /// 4/3 pi r^3, (4/3) pi (b^4 - a^4) / (4 (b - a))).
    pub fn mean_volume(&self) -> f64 {
        let c = 4.0 / 3.0 * std::f64::consts::PI;
        match *self {
            RadiusSpec::Fixed(r) => c * r * r * r,
            RadiusSpec::Range([a, b]) if b > a => c * (b.powi(4) - a.powi(4)) / (4.0 * (b - a)),
            RadiusSpec::Range([a, _]) => c * a * a * a,
        }
    }

    /// The smallest radius the spec can produce [m].
    pub fn min(&self) -> f64 {
        match *self {
            RadiusSpec::Fixed(r) => r,
            RadiusSpec::Range([a, _]) => a,
        }
    }

    /// The largest radius the spec can produce [m].
    pub fn max(&self) -> f64 {
        match *self {
            RadiusSpec::Fixed(r) => r,
            RadiusSpec::Range([_, b]) => b,
        }
    }
}

/// Where particles come from. Sources without a `seed` of their own derive it from
/// the scene's global seed ([`Scene::derived_seed`] of `particles[k]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ParticleSource {
    /// Explicit particles.
    List {
        /// Particle type name.
        #[serde(rename = "type")]
        kind: String,
        /// Radius of all of them [m].
        radius: f64,
        /// Centres [m].
        positions: Vec<[f64; 3]>,
        /// Velocities [m/s] (one per particle, or none for rest).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        velocities: Vec<[f64; 3]>,
        /// Frozen (fixed) particles.
        #[serde(default)]
        frozen: bool,
    },
    /// A simple-cubic lattice, optionally jittered (seeded).
    Lattice {
        /// Particle type name.
        #[serde(rename = "type")]
        kind: String,
        /// Radius [m].
        radius: f64,
        /// Centre of the first particle [m].
        origin: [f64; 3],
        /// Lattice spacing [m].
        spacing: f64,
        /// Particles per axis.
        counts: [u32; 3],
        /// Random displacement amplitude per axis [m].
        #[serde(default)]
        jitter: f64,
        /// Seed of the jitter (default: derived from the scene's seed).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Frozen (fixed) particles.
        #[serde(default)]
        frozen: bool,
        /// Initial velocity [m/s].
        #[serde(default)]
        velocity: [f64; 3],
    },
    /// Non-overlapping random insertion in a box (random sequential addition, seeded).
    Random {
        /// Particle type name.
        #[serde(rename = "type")]
        kind: String,
        /// How many particles (an integer, or a whole number such as `1e4`).
        #[serde(deserialize_with = "count")]
        count: u32,
        /// Radius or `[min, max]` range [m].
        radius: RadiusSpec,
        /// Lower corner of the insertion box [m].
        lo: [f64; 3],
        /// Upper corner of the insertion box [m].
        hi: [f64; 3],
        /// Seed (default: derived from the scene's seed).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Initial velocity [m/s].
        #[serde(default)]
        velocity: [f64; 3],
    },
    /// Non-overlapping random insertion into a [`Region`] (box or cylinder), a target
    /// count or a target solid fraction (random sequential addition reaches about
    /// 0.3 for equal spheres; ask for more and the error says how far it got).
    Region {
        /// Particle type name.
        #[serde(rename = "type")]
        kind: String,
        /// The insertion region (particles lie wholly inside).
        region: Region,
        /// How many particles (give this or `solid_fraction`; an integer, or a whole
        /// number such as `1e4`).
        #[serde(default, deserialize_with = "optional_count", skip_serializing_if = "Option::is_none")]
        count: Option<u32>,
        /// Volume of the particles over the region's volume (give this or `count`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        solid_fraction: Option<f64>,
        /// Radius or `[min, max]` range [m].
        radius: RadiusSpec,
        /// Seed (default: derived from the scene's seed).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Initial velocity [m/s].
        #[serde(default)]
        velocity: [f64; 3],
    },
}

/// A particle count as written: an integer, or a float that is a whole number (`1e6`).
#[derive(Deserialize)]
#[serde(untagged)]
enum CountValue {
    Int(i64),
    Float(f64),
}

fn count<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = CountValue::deserialize(d)?;
    let n = match v {
        CountValue::Int(n) => n as f64,
        CountValue::Float(x) => x,
    };
    if n.is_finite() && n >= 0.0 && n.fract() == 0.0 && n <= u32::MAX as f64 {
        return Ok(n as u32);
    }
    let need = if n.is_finite() && n > 0.0 {
        format!(" ({n:e} particles need about {:.3e} GiB)", n * BYTES_PER_PARTICLE as f64 / (1u64 << 30) as f64)
    } else {
        String::new()
    };
    Err(serde::de::Error::custom(format!(
        "`count` = {n}{need}: a count is a whole number from 0 to {MAX_PARTICLES_PER_SOURCE} per source; lower it"
    )))
}

fn optional_count<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    count(d).map(Some)
}

/// Most particles one source may make: beyond this a typo (`count = 1e9`) would
/// ask for gigabytes before any check.
pub const MAX_PARTICLES_PER_SOURCE: u64 = 50_000_000;

impl ParticleSource {
    fn generate(&self, field: &str, scene: &Scene, out: &mut Vec<NewParticle>) -> Result<(), ConfigError> {
        let particle = |kind: u16, position: Vec3, radius: f64, velocity: Vec3, frozen: bool| NewParticle {
            kind,
            position,
            radius,
            velocity,
            angular_velocity: Vec3::zeros(),
            frozen,
        };
        let seed_of = |own: &Option<u64>| own.unwrap_or_else(|| scene.derived_seed(field));
        match self {
            ParticleSource::List { kind, radius, positions, velocities, frozen } => {
                let t = scene.type_index(&format!("{field}.type"), kind)?;
                positive(&format!("{field}.radius"), *radius)?;
                if !velocities.is_empty() && velocities.len() != positions.len() {
                    return Err(ConfigError::invalid(
                        format!("{field}.velocities"),
                        velocities.len(),
                        format!("give one velocity per position ({}) or none", positions.len()),
                    ));
                }
                check_distinct(field, positions, *radius)?;
                for (k, v) in velocities.iter().enumerate() {
                    finite3(&format!("{field}.velocities[{k}]"), v)?;
                }
                for (k, p) in positions.iter().enumerate() {
                    let v = velocities.get(k).copied().unwrap_or([0.0; 3]);
                    out.push(particle(t, vec3(*p), *radius, vec3(v), *frozen));
                }
            }
            ParticleSource::Lattice { kind, radius, origin, spacing, counts, jitter, seed, frozen, velocity } => {
                let t = scene.type_index(&format!("{field}.type"), kind)?;
                positive(&format!("{field}.radius"), *radius)?;
                positive(&format!("{field}.spacing"), *spacing)?;
                if *spacing < 1e-3 * radius {
                    return Err(ConfigError::invalid(
                        format!("{field}.spacing"),
                        spacing,
                        format!("puts neighbouring particles at one place (radius {radius:e} m); give about 2 x radius or more"),
                    ));
                }
                if !(jitter.is_finite() && *jitter >= 0.0) {
                    return Err(ConfigError::invalid(format!("{field}.jitter"), jitter, "must be a finite number >= 0 [m]"));
                }
                finite3(&format!("{field}.origin"), origin)?;
                finite3(&format!("{field}.velocity"), velocity)?;
                let total = counts.iter().fold(1u64, |n, &c| n.saturating_mul(c as u64));
                if total > MAX_PARTICLES_PER_SOURCE {
                    return Err(too_many(&format!("{field}.counts"), format!("{counts:?}"), total, "lower the counts"));
                }
                let mut rng = SplitMix64::new(seed_of(seed));
                for iz in 0..counts[2] {
                    for iy in 0..counts[1] {
                        for ix in 0..counts[0] {
                            let mut p = vec3(*origin) + Vec3::new(ix as f64, iy as f64, iz as f64) * *spacing;
                            if *jitter > 0.0 {
                                for a in 0..3 {
                                    p[a] += rng.range(-jitter, *jitter);
                                }
                            }
                            out.push(particle(t, p, *radius, vec3(*velocity), *frozen));
                        }
                    }
                }
            }
            ParticleSource::Random { kind, count, radius, lo, hi, seed, velocity } => {
                let t = scene.type_index(&format!("{field}.type"), kind)?;
                finite3(&format!("{field}.lo"), lo)?;
                finite3(&format!("{field}.hi"), hi)?;
                finite3(&format!("{field}.velocity"), velocity)?;
                radius.check(&format!("{field}.radius"))?;
                for a in 0..3 {
                    if (hi[a] - lo[a]).is_nan() || hi[a] - lo[a] < 2.0 * radius.max() {
                        return Err(ConfigError::invalid(
                            format!("{field}.hi[{a}]"),
                            hi[a],
                            "the insertion box must be wider than a particle",
                        ));
                    }
                }
                let region = Region::Box { lo: *lo, hi: *hi };
                let placed = insert_random(
                    &region,
                    *count as u64,
                    radius,
                    seed_of(seed),
                    &format!("{field}.count"),
                    "enlarge the box (lo, hi) or lower count",
                )?;
                out.extend(placed.into_iter().map(|(p, r)| particle(t, p, r, vec3(*velocity), false)));
            }
            ParticleSource::Region { kind, region, count, solid_fraction, radius, seed, velocity } => {
                let t = scene.type_index(&format!("{field}.type"), kind)?;
                region.validate(&format!("{field}.region"))?;
                finite3(&format!("{field}.velocity"), velocity)?;
                radius.check(&format!("{field}.radius"))?;
                let (n, what) = match (count, solid_fraction) {
                    (Some(n), None) => (*n as u64, format!("{field}.count")),
                    (None, Some(phi)) => {
                        crate::error::in_range(&format!("{field}.solid_fraction"), *phi, 1e-6, 0.64)?;
                        let n = (phi * region.volume() / radius.mean_volume()).round();
                        (n.min(u64::MAX as f64) as u64, format!("{field}.solid_fraction"))
                    }
                    _ => {
                        return Err(ConfigError::invalid(
                            format!("{field}.count"),
                            if count.is_some() { "both" } else { "neither" },
                            "give exactly one of `count` or `solid_fraction`",
                        ));
                    }
                };
                let placed = insert_random(region, n, radius, seed_of(seed), &what, "enlarge the region or ask for fewer particles")?;
                out.extend(placed.into_iter().map(|(p, r)| particle(t, p, r, vec3(*velocity), false)));
            }
        }
        Ok(())
    }
}

/// Checks that the three numbers at `field` are finite.
fn finite3(field: &str, v: &[f64; 3]) -> Result<(), ConfigError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, format!("{v:?}"), "must be three finite numbers"))
    }
}

/// Checks that the centres of a particle list are finite and that no two lie at one
/// place (closer than a thousandth of the radius): such a pair would push apart with
/// an unbounded force on the first step and the run would stop as if the time step
/// were too large.
fn check_distinct(field: &str, positions: &[[f64; 3]], radius: f64) -> Result<(), ConfigError> {
    let mut cells: std::collections::HashMap<[i64; 3], Vec<usize>> = std::collections::HashMap::new();
    let cell = |p: &[f64; 3]| p.map(|x| (x / radius).floor() as i64);
    for (k, p) in positions.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::invalid(format!("{field}.positions[{k}]"), format!("{p:?}"), "must be three finite numbers [m]"));
        }
        let c = cell(p);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    for &j in cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]).into_iter().flatten() {
                        let q = positions[j];
                        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                        if d < 1e-3 * radius {
                            return Err(ConfigError::invalid(
                                format!("{field}.positions[{k}]"),
                                format!("{p:?}"),
                                format!(
                                    "lies at positions[{j}] (centres {d:e} m apart, radius {radius:e} m): two particles at one place; remove one or move it"
                                ),
                            ));
                        }
                    }
                }
            }
        }
        cells.entry(c).or_default().push(k);
    }
    Ok(())
}

/// Bytes one particle takes in a running simulation, about (457 in the settled bed of
/// the benchmarks, with its contacts and pair list): for the memory a count would need.
pub const BYTES_PER_PARTICLE: u64 = 460;

/// The error for a source asking for more than [`MAX_PARTICLES_PER_SOURCE`] particles,
/// with the memory they would need.
fn too_many(field: &str, value: impl ToString, n: u64, fix: &str) -> ConfigError {
    ConfigError::invalid(
        field,
        value,
        format!(
            "{n} particles need about {:.1} GiB ({BYTES_PER_PARTICLE} bytes each), more than the {MAX_PARTICLES_PER_SOURCE} one source may make; {fix}",
            (n as f64 * BYTES_PER_PARTICLE as f64) / (1u64 << 30) as f64
        ),
    )
}

/// Random sequential addition of `count` spheres into `region` without overlap
/// ([`place_random`] from a generator seeded with `seed`). Errors name `field` when
/// they do not fit.
fn insert_random(
    region: &Region,
    count: u64,
    radius: &RadiusSpec,
    seed: u64,
    field: &str,
    fix: &str,
) -> Result<Vec<(Vec3, f64)>, ConfigError> {
    if count > MAX_PARTICLES_PER_SOURCE {
        return Err(too_many(field, count, count, "lower it"));
    }
    // Spheres of the smallest radius at the densest random packing (0.64) bound what can
    // fit: beyond it the draws below would run 200 x count times in vain.
    let r = radius.min();
    let needed = count as f64 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    if needed > 0.64 * region.volume() {
        return Err(ConfigError::invalid(
            field,
            count,
            format!(
                "{count} spheres of radius {r:e} m fill {needed:.3e} m^3, more than 0.64 of the region's {:.3e} m^3 (the densest random packing); {fix}",
                region.volume()
            ),
        ));
    }
    let placed = place_random(region, count, radius, &mut SplitMix64::new(seed), &[], 200 * count + 1000);
    if (placed.len() as u64) < count {
        return Err(ConfigError::invalid(field, count, format!("only {} particles fit without overlap; {fix}", placed.len())));
    }
    Ok(placed)
}

/// Places up to `count` spheres (radii from `radius`) uniformly where they fit wholly
/// inside `region`, overlapping neither each other nor the `obstacles` (centre,
/// radius), in at most `max_tries` draws; a bucket grid keeps each test local.
pub(crate) fn place_random(
    region: &Region,
    count: u64,
    radius: &RadiusSpec,
    rng: &mut SplitMix64,
    obstacles: &[(Vec3, f64)],
    max_tries: u64,
) -> Vec<(Vec3, f64)> {
    let r_max = radius.max();
    let (lo, hi) = region.bounds();
    let near = |(x, r): &(Vec3, f64)| (0..3).all(|a| x[a] + r + r_max >= lo[a] && x[a] - r - r_max <= hi[a]);
    let mut spheres: Vec<(Vec3, f64)> = obstacles.iter().filter(|o| near(o)).copied().collect();
    let first_new = spheres.len();
    let h = 2.0 * spheres.iter().map(|o| o.1).fold(r_max, f64::max);
    let dims = [0, 1, 2].map(|a| (((hi[a] - lo[a]) / h).ceil() as usize).max(1));
    let cell = |p: &Vec3| [0, 1, 2].map(|a| (((p[a] - lo[a]) / h).max(0.0) as usize).min(dims[a] - 1));
    let mut cells: std::collections::HashMap<[usize; 3], Vec<usize>> = std::collections::HashMap::new();
    for (k, o) in spheres.iter().enumerate() {
        cells.entry(cell(&o.0)).or_default().push(k);
    }
    let mut tries = 0u64;
    while ((spheres.len() - first_new) as u64) < count && tries < max_tries {
        tries += 1;
        let r = radius.sample(rng);
        let Some(p) = region.sample(r, rng) else { break };
        let c = cell(&p);
        let mut free = true;
        'search: for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                    if q.iter().any(|&v| v < 0) {
                        continue;
                    }
                    if let Some(list) = cells.get(&q.map(|v| v as usize)) {
                        for &o in list {
                            let (po, ro) = spheres[o];
                            if (po - p).norm() < ro + r {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        if free {
            cells.entry(c).or_default().push(spheres.len());
            spheres.push((p, r));
        }
    }
    spheres.split_off(first_new)
}

/// The longest `output.prefix`: frames are `<prefix>_<part>_<NNNNNN>.vtu`, written through
/// a temporary file with a longer name, and a file name has at most 255 bytes.
pub const MAX_PREFIX_LEN: usize = 100;

/// Checks `output.prefix` before any file is named after it.
fn check_prefix(prefix: &str) -> Result<(), ConfigError> {
    let chars = prefix.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if prefix.is_empty() || prefix.starts_with('.') || !chars || prefix.len() > MAX_PREFIX_LEN {
        let shown: String = prefix.chars().take(40).collect();
        let shown = if prefix.chars().count() > 40 { format!("{shown:?}... ({} bytes)", prefix.len()) } else { format!("{shown:?}") };
        return Err(ConfigError::invalid(
            "output.prefix",
            shown,
            format!(
                "must be a file name of 1 to {MAX_PREFIX_LEN} ASCII letters, digits, `_`, `-` or `.`, not starting with `.` (output.dir says where the files go)"
            ),
        ));
    }
    Ok(())
}

/// Output settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSettings {
    /// Directory for VTK frames, the `.pvd` index and checkpoints (none: no output).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// File name prefix.
    #[serde(default = "default_prefix")]
    pub prefix: String,
    /// Write a frame every this many steps (0: first and last only).
    #[serde(default)]
    pub every: u64,
    /// Also write contacts as line cells with normal and tangential force.
    #[serde(default)]
    pub contacts: bool,
    /// Write a checkpoint every this many steps (0: none).
    #[serde(default)]
    pub checkpoint_every: u64,
}

fn default_prefix() -> String {
    "frame".into()
}

impl Default for OutputSettings {
    fn default() -> Self {
        OutputSettings { dir: None, prefix: default_prefix(), every: 0, contacts: false, checkpoint_every: 0 }
    }
}
