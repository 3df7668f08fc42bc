//! Scenes: serde round trip (Scene -> TOML -> Scene, hash), and configuration errors
//! that name the field at fault.

use dem_core::contact::EffectSpec;
use dem_core::rng::SplitMix64;
use dem_core::scene::{ContactSettings, OutputSettings, PairLaw, ParticleSource, RadiusSpec, RunSettings};
use dem_core::{ConfigError, Domain, EffectRegistry, Interaction, LawSpec, Material, ParticleType, Scene, Simulation};
use proptest::prelude::*;
use tests::*;

/// A random but structurally complete scene (every optional part exercised by some
/// seed); it need not be physically valid, only serialisable.
fn random_scene(seed: u64) -> Scene {
    let mut rng = SplitMix64::new(seed);
    let coin = |p: f64, rng: &mut SplitMix64| rng.uniform() < p;
    let r = &mut rng;
    let f = |r: &mut SplitMix64, lo: f64, hi: f64| r.range(lo, hi);
    let v3 = |r: &mut SplitMix64, lo: f64, hi: f64| [r.range(lo, hi), r.range(lo, hi), r.range(lo, hi)];
    let nm = 1 + (r.next_u64() % 3) as usize;
    let materials: Vec<Material> = (0..nm)
        .map(|k| {
            let name = format!("mat{k}");
            if coin(0.5, r) {
                Material::from_youngs(&name, f(r, 1e6, 1e12), f(r, 0.0, 0.5), f(r, 100.0, 9000.0))
            } else {
                Material::from_shear(&name, f(r, 1e6, 1e12), f(r, 0.0, 0.5), f(r, 100.0, 9000.0))
            }
        })
        .collect();
    let particle_types: Vec<ParticleType> =
        (0..nm).map(|k| ParticleType { name: format!("type{k}"), material: format!("mat{}", (k + 1) % nm) }).collect();
    let mut interactions = Vec::new();
    for a in 0..nm {
        for b in a..nm {
            interactions.push(Interaction::new(&format!("mat{a}"), &format!("mat{b}"), f(r, 0.01, 1.0), f(r, 0.0, 1.0), f(r, 0.0, 0.3)));
        }
    }
    let spec = |r: &mut SplitMix64, models: &[&str]| {
        let mut s = EffectSpec::new(models[(r.next_u64() % models.len() as u64) as usize]);
        if r.uniform() < 0.5 {
            s = s.with("limit_force", r.uniform() < 0.5);
        }
        if r.uniform() < 0.3 {
            s = s.with("some_float", r.range(-1.0, 1.0)).with("some_int", (r.next_u64() % 1000) as i64).with("some_text", "abc");
        }
        s
    };
    let default = LawSpec {
        normal: Some(spec(r, &["hertz"])),
        damping: coin(0.8, r).then(|| spec(r, &["restitution"])),
        cohesion: coin(0.2, r).then(|| spec(r, &["jkr", "sjkr"])),
        tangential: coin(0.8, r).then(|| spec(r, &["mindlin"])),
        rolling: coin(0.5, r).then(|| spec(r, &["constant_torque", "epsd2"])),
        twisting: coin(0.2, r).then(|| spec(r, &["twist"])),
    };
    let pair = (0..(r.next_u64() % 3))
        .map(|k| PairLaw {
            types: [format!("type{k}"), "type0".into()],
            normal: None,
            damping: coin(0.5, r).then(|| spec(r, &["restitution", "none"])),
            cohesion: None,
            tangential: coin(0.5, r).then(|| spec(r, &["mindlin", "none"])),
            rolling: coin(0.5, r).then(|| spec(r, &["epsd2", "none"])),
            twisting: None,
        })
        .collect();
    let mut particles = Vec::new();
    for k in 0..(1 + r.next_u64() % 4) {
        let kind = format!("type{}", k as usize % nm);
        particles.push(match r.next_u64() % 3 {
            0 => {
                let n = 1 + (r.next_u64() % 4) as usize;
                ParticleSource::List {
                    kind,
                    radius: f(r, 1e-4, 1e-2),
                    positions: (0..n).map(|_| v3(r, -1.0, 1.0)).collect(),
                    velocities: if coin(0.5, r) { (0..n).map(|_| v3(r, -5.0, 5.0)).collect() } else { Vec::new() },
                    frozen: coin(0.3, r),
                }
            }
            1 => ParticleSource::Lattice {
                kind,
                radius: f(r, 1e-4, 1e-2),
                origin: v3(r, -1.0, 1.0),
                spacing: f(r, 1e-3, 1e-1),
                counts: [0; 3].map(|_| 1 + (r.next_u64() % 5) as u32),
                jitter: if coin(0.5, r) { f(r, 0.0, 1e-3) } else { 0.0 },
                seed: coin(0.5, r).then(|| r.next_u64() >> 1),
                frozen: coin(0.3, r),
                velocity: v3(r, -1.0, 1.0),
            },
            _ => ParticleSource::Random {
                kind,
                count: (r.next_u64() % 500) as u32,
                radius: if coin(0.5, r) {
                    RadiusSpec::Fixed(f(r, 1e-4, 1e-2))
                } else {
                    let a = f(r, 1e-4, 1e-2);
                    RadiusSpec::Range([a, a * f(r, 1.0, 2.0)])
                },
                lo: v3(r, -1.0, 0.0),
                hi: v3(r, 0.0, 1.0),
                seed: coin(0.5, r).then(|| r.next_u64() >> 1),
                velocity: v3(r, -1.0, 1.0),
            },
        });
    }
    Scene {
        gravity: v3(r, -10.0, 10.0),
        domain: Domain { lo: v3(r, -2.0, -1.0), hi: v3(r, 1.0, 2.0), periodic: [coin(0.5, r), coin(0.5, r), coin(0.5, r)] },
        run: RunSettings {
            dt: coin(0.5, r).then(|| f(r, 1e-9, 1e-4)),
            safety: f(r, 0.01, 1.0),
            steps: coin(0.5, r).then(|| r.next_u64() >> 20),
            duration: coin(0.5, r).then(|| f(r, 1e-3, 10.0)),
            skin: coin(0.5, r).then(|| f(r, 1e-5, 1e-3)),
            max_velocity: f(r, 0.1, 100.0),
            allow_large_time_step: coin(0.5, r),
            threads: (r.next_u64() % 5) as usize,
            track_dissipation: coin(0.5, r),
            predict_velocities: coin(0.5, r),
            remove_outside_domain: coin(0.5, r),
        },
        materials,
        particle_types,
        interactions,
        contact: ContactSettings { default, pair },
        particles,
        output: OutputSettings {
            dir: coin(0.5, r).then(|| format!("out/run {}", r.next_u64() % 100)),
            prefix: if coin(0.5, r) { "frame".into() } else { "snap\"q\"".into() },
            every: r.next_u64() % 1000,
            contacts: coin(0.5, r),
            checkpoint_every: r.next_u64() % 10_000,
        },
        seed: coin(0.5, r).then(|| r.next_u64() >> 1),
        stages: Vec::new(),
        remove: Vec::new(),
        factories: Vec::new(),
        record: Vec::new(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// Scene -> to_toml -> from_toml gives an equal scene with an equal hash, and the TOML
    /// text is a fixed point.
    #[test]
    fn scene_toml_round_trip(seed in any::<u64>()) {
        let scene = random_scene(seed);
        let text = scene.to_toml();
        let back = Scene::from_toml(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(&back, &scene, "round trip changed the scene:\n{}", text);
        prop_assert_eq!(back.hash(), scene.hash());
        prop_assert_eq!(back.to_toml(), text);
        // The hash sees the physics.
        let mut moved = scene.clone();
        moved.gravity[2] += 1.0;
        prop_assert_ne!(moved.hash(), scene.hash(), "changing gravity changes the hash");
    }
}

/// A valid scene: glass and limestone, one bead of each.
const BASE: &str = r#"
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [-0.1, -0.1, -0.1]
hi = [0.1, 0.1, 0.1]
[run]
threads = 1
[[material]]
name = "glass"
youngs_modulus = 4.8e10
poisson = 0.2
density = 2800.0
[[material]]
name = "limestone"
youngs_modulus = 2.0e10
poisson = 0.25
density = 2500.0
[[particle_type]]
name = "bead"
material = "glass"
[[particle_type]]
name = "stone"
material = "limestone"
[[interaction]]
materials = ["glass", "glass"]
restitution = 0.5
static_friction = 0.3
[[interaction]]
materials = ["glass", "limestone"]
restitution = 0.5
static_friction = 0.3
[[interaction]]
materials = ["limestone", "limestone"]
restitution = 0.5
static_friction = 0.3
[contact.default]
normal = { model = "hertz" }
damping = { model = "restitution" }
tangential = { model = "mindlin" }
[[particles]]
kind = "list"
type = "bead"
radius = 0.01
positions = [[0.0, 0.0, 0.0]]
[[particles]]
kind = "list"
type = "stone"
radius = 0.01
positions = [[0.05, 0.0, 0.0]]
"#;

fn build(text: &str) -> Result<Simulation, ConfigError> {
    let scene = Scene::from_toml(text)?;
    Simulation::from_scene(&scene, &EffectRegistry::with_core())
}

fn build_err(text: &str) -> ConfigError {
    match build(text) {
        Ok(_) => panic!("the scene must be rejected:\n{text}"),
        Err(e) => e,
    }
}

fn replaced(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "BASE contains {from:?}");
    BASE.replacen(from, to, 1)
}

#[test]
fn the_base_scene_is_valid() {
    let sim = build(BASE).expect("BASE builds");
    assert_eq!(sim.particles().len(), 2);
}

#[test]
fn negative_radius_names_the_field() {
    // A list source's radius: `particles[1].radius`.
    let e = build_err(&replaced("radius = 0.01\npositions = [[0.05", "radius = -0.01\npositions = [[0.05"));
    match &e {
        ConfigError::Invalid { field, value, .. } => {
            assert_eq!(field, "particles[1].radius", "{e}");
            assert_eq!(value, "-0.01");
        }
        other => panic!("expected Invalid naming particles[1].radius, got {other:?}"),
    }
    // A random source's radius range: `particles[2].radius[0]`.
    let text = format!(
        "{BASE}\n[[particles]]\nkind = \"random\"\ntype = \"bead\"\ncount = 3\nradius = [-1e-3, 2e-3]\nlo = [-0.05, -0.05, -0.05]\nhi = [0.05, 0.05, 0.05]\n"
    );
    match build_err(&text) {
        ConfigError::Invalid { field, .. } => assert_eq!(field, "particles[2].radius[0]"),
        other => panic!("expected Invalid naming particles[2].radius[0], got {other:?}"),
    }
}

#[test]
fn missing_material_names_the_field() {
    let e = build_err(&replaced("name = \"stone\"\nmaterial = \"limestone\"", "name = \"stone\"\nmaterial = \"steel\""));
    match &e {
        ConfigError::Unknown { field, what, name, known } => {
            assert_eq!(field, "particle_type[1].material", "{e}");
            assert_eq!(what, "material");
            assert_eq!(name, "steel");
            assert!(known.contains("glass") && known.contains("limestone"), "lists the defined materials: {known}");
        }
        other => panic!("expected Unknown material, got {other:?}"),
    }
    let e = build_err(&replaced("materials = [\"glass\", \"limestone\"]", "materials = [\"glass\", \"granite\"]"));
    match &e {
        ConfigError::Unknown { field, name, .. } => {
            assert_eq!(field, "interaction[1].materials[1]", "{e}");
            assert_eq!(name, "granite");
        }
        other => panic!("expected Unknown material in an interaction, got {other:?}"),
    }
    let e = build_err(&replaced("type = \"stone\"", "type = \"pebble\""));
    match &e {
        ConfigError::Unknown { field, what, name, .. } => {
            assert_eq!(field, "particles[1].type", "{e}");
            assert_eq!((what.as_str(), name.as_str()), ("particle type", "pebble"));
        }
        other => panic!("expected Unknown particle type, got {other:?}"),
    }
}

#[test]
fn unknown_effect_keyword_names_the_stage() {
    let e = build_err(&replaced(
        "tangential = { model = \"mindlin\" }",
        "tangential = { model = \"mindlin\" }\nrolling = { model = \"sticky\" }",
    ));
    match &e {
        ConfigError::Unknown { field, what, name, known } => {
            assert!(field.ends_with("rolling.model"), "the field names the rolling stage: {field}");
            assert_eq!(what, "rolling effect");
            assert_eq!(name, "sticky");
            assert!(known.contains("constant_torque") && known.contains("epsd2"), "lists the rolling effects: {known}");
        }
        other => panic!("expected Unknown effect, got {other:?}"),
    }
    // An effect in the wrong stage.
    let e = build_err(&replaced("normal = { model = \"hertz\" }", "normal = { model = \"mindlin\" }"));
    match &e {
        ConfigError::Invalid { field, .. } => assert!(field.ends_with("normal.model"), "{e}"),
        other => panic!("expected Invalid stage, got {other:?}"),
    }
    // An unknown parameter of a known effect.
    let e = build_err(&replaced("damping = { model = \"restitution\" }", "damping = { model = \"restitution\", limit_forse = true }"));
    let msg = e.to_string();
    assert!(msg.contains("limit_forse") && msg.contains("damping"), "names the parameter and the stage: {msg}");
}

#[test]
fn missing_interaction_pair_is_named() {
    let text = replaced("[[interaction]]\nmaterials = [\"glass\", \"limestone\"]\nrestitution = 0.5\nstatic_friction = 0.3\n", "");
    match build_err(&text) {
        ConfigError::MissingPair { a, b } => {
            let mut pair = [a, b];
            pair.sort();
            assert_eq!(pair, ["glass".to_string(), "limestone".to_string()]);
        }
        other => panic!("expected MissingPair, got {other:?}"),
    }
}

#[test]
fn time_step_above_the_limit_names_the_limit() {
    // Stable limit: 0.2 x the Rayleigh time of glass R = 0.01 (HM-2: 1.292840e-5 s) =
    // 2.585680e-6 s (limestone R = 0.01 has T_R = 1.44e-5 s; the Hertz time at 1 m/s is
    // larger still). dt = 1e-5 is rejected with UnstableTimeStep naming that limit.
    let text = replaced("[run]\n", "[run]\ndt = 1e-5\n");
    let e = build_err(&text);
    match &e {
        ConfigError::UnstableTimeStep { dt, limit, reason } => {
            assert_eq!(*dt, 1e-5);
            assert!(rel_err(*limit, 0.2 * 1.292840e-5) < 1e-6, "limit = 0.2 T_R = 2.585680e-6 s, got {limit:e}");
            assert!(reason.contains("Rayleigh"), "the reason names the Rayleigh time: {reason}");
        }
        other => panic!("expected UnstableTimeStep, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("run.dt") && msg.contains("allow_large_time_step"), "the message names the field and the way out: {msg}");
    // Allowed on request.
    let sim = build(&replaced("[run]\n", "[run]\ndt = 1e-5\nallow_large_time_step = true\n")).expect("allowed");
    assert_eq!(sim.dt(), 1e-5);
    // Just below the limit is accepted.
    build(&replaced("[run]\n", "[run]\ndt = 2.5e-6\n")).expect("dt below the limit builds");
}

#[test]
fn unknown_toml_fields_are_rejected() {
    for (from, to, key) in [
        ("[run]\n", "[run]\ndtt = 1e-6\n", "dtt"),
        ("poisson = 0.2\n", "poisson = 0.2\nyoungs = 1e9\n", "youngs"),
        ("[domain]\n", "[domain]\nperiodik = [true, true, true]\n", "periodik"),
        ("kind = \"list\"\ntype = \"bead\"\n", "kind = \"list\"\ntype = \"bead\"\nfrozn = true\n", "frozn"),
        (
            "restitution = 0.5\nstatic_friction = 0.3\n",
            "restitution = 0.5\nstatic_friction = 0.3\nrollin_friction = 0.1\n",
            "rollin_friction",
        ),
        ("gravity = ", "gravitty = [0.0, 0.0, 0.0]\ngravity = ", "gravitty"),
    ] {
        let text = replaced(from, to);
        match Scene::from_toml(&text) {
            Err(ConfigError::Parse(msg)) => assert!(msg.contains(key), "the parse error names `{key}`: {msg}"),
            other => panic!("unknown field `{key}` must be rejected, got {other:?}"),
        }
    }
    // A bad value names its field too.
    match build_err(&replaced("poisson = 0.25", "poisson = 0.7")) {
        ConfigError::Invalid { field, .. } => assert_eq!(field, "material[1].poisson"),
        other => panic!("expected Invalid poisson, got {other:?}"),
    }
    match build_err(&replaced("positions = [[0.05, 0.0, 0.0]]", "positions = [[0.5, 0.0, 0.0]]")) {
        ConfigError::Invalid { field, .. } => assert_eq!(field, "particle 1 position"),
        other => panic!("expected Invalid position, got {other:?}"),
    }
}
