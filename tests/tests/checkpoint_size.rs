//! A checkpoint at the size of a full banana stem: about 0.4 million particles and 1.2
//! million bonds. Ignored by default (a minute and ~2 GB); run it with
//!
//! ```text
//! cargo test --profile test -p tests --test checkpoint_size -- --ignored --nocapture
//! ```
//!
//! It prints the file size and the save and restore times, and checks that the restored
//! state is bit-identical.

use dem_bonds::{BondOptions, BondParams, BondSet, BondTable, SharedBonds};
use dem_core::{EffectRegistry, Scene, Simulation, Vec3};
use std::time::Instant;

/// Particles per lattice axis: 74^3 = 405,224 particles, 3 x 74^2 x 73 = 1,199,244 bonds.
const N: u32 = 74;
const R: f64 = 1e-3;

fn scene() -> Scene {
    let half = N as f64 * R + 0.01;
    Scene::from_toml(&format!(
        r#"
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [{lo}, {lo}, {lo}]
hi = [{half}, {half}, {half}]
[run]
dt = 1e-7
skin = 0.0001
threads = 2
[[material]]
name = "stem"
youngs_modulus = 8.76e6
poisson = 0.27
density = 1647.0
[[particle_type]]
name = "P1"
material = "stem"
[[interaction]]
materials = ["stem", "stem"]
restitution = 0.437
static_friction = 0.579
rolling_friction = 0.00192
[contact.default]
normal = {{ model = "hertz" }}
damping = {{ model = "restitution" }}
tangential = {{ model = "mindlin" }}
rolling = {{ model = "epsd2" }}
[[particles]]
kind = "lattice"
type = "P1"
radius = {R}
origin = [{o}, {o}, {o}]
spacing = {s}
counts = [{N}, {N}, {N}]
jitter = 0.00002
seed = 7
"#,
        lo = -half,
        o = -(N as f64 - 1.0) * R,
        s = 2.0 * R,
    ))
    .expect("the lattice scene is valid")
}

fn bonded() -> (Simulation, SharedBonds) {
    let sim = Simulation::from_scene(&scene(), &EffectRegistry::with_core()).expect("simulation");
    let params = BondParams { sn: 1e10, st: 1e10 / 2.6, sigma_c: 1e7, tau_c: 1e7, radius: 0.5e-3 };
    let options = BondOptions { gap_factor: 1.1, print_summary: false, ..Default::default() };
    let bonds = SharedBonds::new(BondSet::create(&sim, &BondTable::single("stem", "P1-P1", params), &options).expect("bonds"));
    let mut sim = sim;
    sim.add_provider(bonds.provider()).expect("bond provider");
    (sim, bonds)
}

#[test]
#[ignore = "a full-size checkpoint: a minute and ~2 GB; run with --ignored --nocapture"]
fn full_stem_checkpoint_size_and_speed() {
    let t = Instant::now();
    let (mut a, ba) = bonded();
    let (n, nb) = (a.particles().len(), ba.lock().len());
    println!("built {n} particles, {nb} bonds in {:.1} s", t.elapsed().as_secs_f64());
    // Random velocities and a few steps: every float of the state is a full-width value
    // (a state of zeros would encode in 3 bytes per float and flatter the size).
    let mut rng = dem_core::rng::SplitMix64::new(3);
    for id in 0..n as u64 {
        let v = Vec3::new(rng.range(-0.01, 0.01), rng.range(-0.01, 0.01), rng.range(-0.01, 0.01));
        a.set_velocity(id, v).unwrap();
        a.set_angular_velocity(id, v * 100.0).unwrap();
    }
    a.run_steps(3).unwrap();
    let pairs = a.neighbour_search().list.len();

    let dir = std::env::temp_dir().join(format!("dem_ckpt_size_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    let t = Instant::now();
    a.save_checkpoint(&path).unwrap();
    let save = t.elapsed().as_secs_f64();
    let size = std::fs::metadata(&path).unwrap().len();

    let (mut b, bb) = bonded();
    let t = Instant::now();
    b.restore_checkpoint(&path).unwrap();
    let restore = t.elapsed().as_secs_f64();

    let bytes = std::fs::read(&path).unwrap();
    let t = Instant::now();
    let sum = dem_core::checkpoint_format::xxh64(&bytes, 0);
    let hash = t.elapsed().as_secs_f64();

    println!(
        "{n} particles, {pairs} pairs, {nb} bonds: checkpoint {:.1} MB ({:.0} bytes per particle), save {save:.2} s, \
         restore {restore:.2} s (XXH64 of the file alone {:.3} s, sum {sum:016x})",
        size as f64 / 1e6,
        size as f64 / n as f64,
        hash
    );

    // Bit-identical: particles, bonds, energy, and the same next step.
    assert_eq!(a.particles(), b.particles());
    assert_eq!(ba.lock().loads(a.particles()), bb.lock().loads(b.particles()));
    assert_eq!(a.energy(), b.energy());
    a.run_steps(1).unwrap();
    b.run_steps(1).unwrap();
    assert_eq!(a.particles(), b.particles(), "the step after the restore differs");
    let _ = std::fs::remove_dir_all(&dir);
}
