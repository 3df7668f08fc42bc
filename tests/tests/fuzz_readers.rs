//! Arbitrary input to the readers (issue 18): random bytes and structured mutations
//! (cuts, flipped bytes, spliced keys and values, huge numbers, NaN and infinities,
//! deep nesting, repeated lines) of valid scene TOML, measurement TOML and CSV, STL
//! (ASCII and binary) and particle CSV. Every reader must return Ok or an error, never
//! panic; what it accepts must hold only finite numbers (and, for meshes, finite
//! normals). Inputs found here are kept in `tests/corpus/` as regression cases.
//!
//! `cargo fuzz` needs a nightly toolchain, which this project's machine does not have;
//! these proptest runs stand in for it. The default run is small (a few seconds per
//! reader); a longer one by hand: `FUZZ_CASES=20000 cargo test -p tests --test fuzz_readers`.

use dem_core::Scene;
use proptest::prelude::*;
use std::path::Path;

/// Cases per reader: `FUZZ_CASES` or a small default.
fn cases(default: u32) -> u32 {
    std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn corpus(file: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus").join(file)).unwrap()
}

/// Tokens a mutation splices in: numbers at and beyond the limits, TOML and CSV syntax,
/// keys of the formats.
const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "NaN",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0.0",
    "-1",
    "1e9",
    "4294967296",
    "18446744073709551616",
    "99999999999999999999999",
    "0x10",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    "\"",
    "'''",
    "=",
    ",",
    "\n",
    "\r\n",
    "#",
    "\0",
    "\u{feff}",
    "é",
    "particles",
    "count",
    "counts",
    "radius",
    "gravity",
    "duration",
    "steps",
    "dt",
    "material",
    "particle_type",
    "contact.pair",
    "types",
    "model",
    "value",
    "values",
    "uncertainty",
    "x",
    "y",
    "experiment",
    "observable",
    "solid",
    "facet",
    "outer loop",
    "vertex",
    "endloop",
    "endfacet",
    "endsolid",
    "id",
    "kind",
    "prefix",
];

#[derive(Clone, Debug)]
enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    Delete(usize, usize),
    Splice(usize, usize),
    Repeat(usize, usize, u8),
    Nest(usize, u16),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1u8..=255).prop_map(|(p, x)| Mutation::Flip(p, x)),
        (any::<usize>(), 1usize..40).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(p, t)| Mutation::Splice(p, t)),
        (any::<usize>(), 1usize..80, 2u8..20).prop_map(|(p, n, k)| Mutation::Repeat(p, n, k)),
        (any::<usize>(), 1u16..3000).prop_map(|(p, d)| Mutation::Nest(p, d)),
    ]
}

fn apply(mut b: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for m in muts {
        let at = |p: usize, b: &Vec<u8>| if b.is_empty() { 0 } else { p % (b.len() + 1) };
        match *m {
            Mutation::Truncate(p) => {
                let p = at(p, &b);
                b.truncate(p)
            }
            Mutation::Flip(p, x) => {
                if !b.is_empty() {
                    let p = p % b.len();
                    b[p] ^= x;
                }
            }
            Mutation::Delete(p, n) => {
                let p = at(p, &b);
                let end = (p + n).min(b.len());
                b.drain(p..end);
            }
            Mutation::Splice(p, t) => {
                let p = at(p, &b);
                b.splice(p..p, TOKENS[t].bytes());
            }
            Mutation::Repeat(p, n, k) => {
                // A run of bytes repeated (a line, a key, a number's digits).
                let p = at(p, &b);
                let end = (p + n).min(b.len());
                let piece = b[p..end].to_vec();
                for _ in 1..k {
                    b.splice(end..end, piece.iter().copied());
                }
            }
            Mutation::Nest(p, d) => {
                let p = at(p, &b);
                let mut s = "x = ".as_bytes().to_vec();
                s.extend(std::iter::repeat_n(b'[', d as usize));
                s.extend(std::iter::repeat_n(b']', d as usize));
                s.push(b'\n');
                b.splice(p..p, s);
            }
        }
    }
    b
}

fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(mutation(), 1..5).prop_map(move |m| apply(seed.clone(), &m))
}

/// Raw bytes or a mutation of `seed`.
fn input(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![1 => prop::collection::vec(any::<u8>(), 0..600), 4 => mutated(seed)]
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Particles a scene's sources ask for, as far as the text says (to build only small ones).
fn requested(scene: &Scene) -> u64 {
    use dem_core::scene::ParticleSource as P;
    scene
        .particles
        .iter()
        .map(|s| match s {
            P::List { positions, .. } => positions.len() as u64,
            P::Lattice { counts, .. } => counts.iter().fold(1u64, |n, &c| n.saturating_mul(c as u64)),
            P::Random { count, .. } => *count as u64,
            P::Region { count, .. } => count.map(|c| c as u64).unwrap_or(u64::MAX),
        })
        .fold(0u64, u64::saturating_add)
}

/// The scene reader: parse; a small scene is also checked and built as `straw run`
/// would (a large one is the memory check's business, see the corpus), and stepped.
fn scene_reader(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    let registry = straw_model::registry();
    let Ok(scene) = Scene::from_toml(text) else { return };
    if requested(&scene) > 2000 {
        return;
    }
    let Ok(model) = dem_core::model::Model::from_toml(text, ".", &registry) else { return };
    if let Ok(mut exp) = dem_core::model::Experiment::new(model) {
        let sim = exp.simulation_mut();
        if sim.run_steps(3).is_ok() {
            let p = sim.particles();
            assert!(p.pos.iter().all(|x| finite(x.as_slice())), "a run that went on holds a non-finite position");
        }
    }
}

fn measurement_reader(bytes: &[u8], csv: bool) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    let set = if csv {
        dem_analysis::MeasurementSet::from_csv_str(text, "fuzz.csv")
    } else {
        dem_analysis::MeasurementSet::from_toml_str(text, "fuzz.toml")
    };
    if let Ok(set) = set {
        set.validate().expect("what the reader accepts validates");
    }
}

fn mesh_reader(bytes: &[u8]) {
    if let Ok(tris) = dem_geometry::mesh::parse_stl(bytes, Path::new("fuzz.stl")) {
        assert!(tris.iter().all(|t| t.iter().all(|v| finite(v.as_slice()))), "accepted a non-finite vertex");
        let mesh = dem_geometry::TriMesh::from_triangles(&tris);
        for t in 0..mesh.triangles().len() {
            assert!(finite(mesh.normal(t).as_slice()), "triangle {t} has a non-finite normal");
        }
    }
}

fn particles_reader(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if let Ok(s) = dem_analysis::io::parse_particles_csv(text, "fuzz.csv") {
        assert!(s.radius.iter().all(|r| r.is_finite() && *r > 0.0), "accepted a radius that is not finite and positive");
        assert!(s.position.iter().all(|p| finite(p)), "accepted a non-finite position");
    }
}

const MEASUREMENT_TOML: &str = r#"[[experiment]]
name = "cylinder_lift"
source = "a test"

[[experiment.observable]]
name = "stacking_angle"
kind = "stacking_angle"
unit = "deg"
value = 29.156
uncertainty = 1.0

[[experiment.observable]]
name = "per_slice"
kind = "stacking_angle"
unit = "deg"
labels = [0, 60, 120]
values = [28.1, 29.9, 30.2]
uncertainty = [1.0, 1.0, 2.0]

[[experiment]]
name = "crush"

[[experiment.observable]]
name = "load"
kind = "load_displacement"
unit = "N"
x_unit = "m"
x = [0.0, 0.001, 0.002]
y = [0.0, 40.0, 75.0]
uncertainty = 0.5
"#;

const MEASUREMENT_CSV: &str = "experiment,observable,kind,unit,x_unit,label,x,value,uncertainty
cylinder_lift,stacking_angle,stacking_angle,deg,,,,29.156,1.0
cylinder_lift,per_slice,stacking_angle,deg,,0,,28.1,1.0
cylinder_lift,per_slice,stacking_angle,deg,,60,,29.9,1.0
crush,load,load_displacement,N,m,,0.0,0.0,0.5
crush,load,load_displacement,N,m,,0.001,40.0,0.5
";

const ASCII_STL: &str = "solid plate
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
facet normal 0 0 1
 outer loop
  vertex 1 0 0
  vertex 1 1 0
  vertex 0 1 0
 endloop
endfacet
endsolid plate
";

const PARTICLES_CSV: &str = "id,x,y,z,radius,kind
0,0.0,0.0,0.001,0.001,0
1,0.002,0.0,0.001,0.001,0
2,0.001,0.0017,0.0026,0.00095,1
";

fn binary_stl() -> Vec<u8> {
    let tris = dem_geometry::mesh::parse_stl(ASCII_STL.as_bytes(), Path::new("plate.stl")).unwrap();
    dem_geometry::mesh::write_binary_stl(&tris)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(300), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn scene_toml_never_panics(b in input(corpus("valid-base.toml"))) {
        scene_reader(&b);
    }

    #[test]
    fn measurement_toml_never_panics(b in input(MEASUREMENT_TOML.as_bytes().to_vec())) {
        measurement_reader(&b, false);
    }

    #[test]
    fn measurement_csv_never_panics(b in input(MEASUREMENT_CSV.as_bytes().to_vec())) {
        measurement_reader(&b, true);
    }

    #[test]
    fn ascii_stl_never_panics(b in input(ASCII_STL.as_bytes().to_vec())) {
        mesh_reader(&b);
    }

    #[test]
    fn binary_stl_never_panics(b in input(binary_stl())) {
        mesh_reader(&b);
    }

    #[test]
    fn particle_csv_never_panics(b in input(PARTICLES_CSV.as_bytes().to_vec())) {
        particles_reader(&b);
    }
}

/// The seeds themselves are read (so a mutation starts from an accepted input).
#[test]
fn the_seeds_are_valid() {
    let registry = straw_model::registry();
    let base = String::from_utf8(corpus("valid-base.toml")).unwrap();
    let model = dem_core::model::Model::from_toml(&base, ".", &registry).unwrap();
    dem_core::model::Experiment::new(model).unwrap().simulation_mut().run_steps(20).unwrap();
    dem_analysis::MeasurementSet::from_toml_str(MEASUREMENT_TOML, "m.toml").unwrap();
    dem_analysis::MeasurementSet::from_csv_str(MEASUREMENT_CSV, "m.csv").unwrap();
    assert_eq!(dem_geometry::mesh::parse_stl(&binary_stl(), Path::new("b.stl")).unwrap().len(), 2);
    assert_eq!(dem_analysis::io::parse_particles_csv(PARTICLES_CSV, "p.csv").unwrap().len(), 3);
}

/// Inputs the runs above found (`tests/fuzz-found/`), kept as regression cases: a
/// scene cut after its first interaction (no particles: the cell grid's size overflowed,
/// and a zero cut-off would have looped for ever).
#[test]
fn found_inputs_stay_fixed() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-found");
    let scene = std::fs::read(dir.join("scene-no-particles.toml")).unwrap();
    scene_reader(&scene);
    let text = String::from_utf8(scene).unwrap();
    let model = dem_core::model::Model::from_toml(&text, ".", &straw_model::registry()).unwrap();
    dem_core::model::Experiment::new(model).unwrap().simulation_mut().run_steps(5).unwrap();
}
