//! The walls' two force passes give the same simulation: the flat pass (one entry per
//! particle near a plane or a cylinder, built at list builds, its contacts eight at a
//! time through the core's kernel where the law batches) against the per-particle pass
//! (histories kept per particle, every contact one at a time). A small bed falls onto a
//! floor inside a tube that lifts, so contacts form, slide, end and move from the tube
//! to the floor, and the particles are marked near again as the tube rises.
//!
//! Positions, velocities, spins, the tube's load and the walls' stored energy are
//! compared bit for bit; the energy lost books to rounding (the flat pass sums the energy
//! of contacts that ended per chunk, the per-particle pass per particle).

use dem_core::contact::EffectSpec;
use dem_core::scene::ParticleSource;
use dem_core::{EffectRegistry, LawSpec, Simulation, Vec3};
use dem_geometry::motion::Motion;
use dem_geometry::walls::{Shape, Wall, Walls};

/// Which wall pass a run takes.
#[derive(Clone, Copy, Debug)]
enum Pass {
    FlatBatched,
    FlatOneAtATime,
    PerParticle,
}

/// A 6 x 6 x 8 straw bed released above a floor inside a tube of radius 8.4 mm lifting at
/// 0.2 m/s, under gravity tilted towards the tube's side, with the core law (EPSD2 rolling) or that law with JKR cohesion between the
/// grains and the walls.
fn bed(pass: Pass, threads: usize, jkr: bool) -> Simulation {
    let mut scene = dem_core::bench_scenes::settled_bed(6, 8, 1e-5);
    scene.particles.retain(|s| !matches!(s, ParticleSource::Lattice { frozen: true, .. }));
    scene.particle_types.retain(|t| t.name != "floor");
    scene.domain.periodic = [false; 3];
    for a in 0..2 {
        scene.domain.lo[a] = -0.012;
        scene.domain.hi[a] = 0.012;
    }
    scene.run.threads = threads;
    // Tilted: the bed slides into the tube's side.
    scene.gravity = [2.0, 1.0, -9.81];
    let mut law = LawSpec::with_rolling("epsd2");
    if jkr {
        law.cohesion = Some(EffectSpec::new("jkr").with("surface_energy", 0.3));
    }
    scene.contact.default = law;
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    let mut sim = Simulation::from_scene(&scene, &registry).expect("the bed scene is valid");
    let tube = Shape::Cylinder { point: Vec3::zeros(), axis: Vec3::z(), radius: 0.0084, length: Some(0.05), inside: true };
    let walls = vec![
        Wall::plane("floor", "straw", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        Wall::new("tube", tube, "straw").with_motion(Motion::Linear { velocity: [0.0, 0.0, 0.2] }),
    ];
    let walls = Walls::new(walls, &sim, &registry).expect("walls");
    let walls = match pass {
        Pass::FlatBatched => walls,
        Pass::FlatOneAtATime => walls.without_batching(),
        Pass::PerParticle => walls.without_flat_pass(),
    };
    sim.add_provider(Box::new(walls)).expect("walls fit the time step");
    sim
}

/// The bed's state after `steps` steps: a hash of every position, velocity and spin, the
/// walls' stored and dissipated energy and work, and the tube's load.
fn run(pass: Pass, threads: usize, jkr: bool, steps: u64) -> (u64, [f64; 3], Vec3) {
    let mut sim = bed(pass, threads, jkr);
    sim.run_steps(steps).expect("the bed runs");
    state(&sim)
}

fn state(sim: &Simulation) -> (u64, [f64; 3], Vec3) {
    let h = tests::state_hash(sim);
    let e = sim.energy();
    let load = Vec3::new(
        sim.observe("wall.tube.force_x").unwrap(),
        sim.observe("wall.tube.force_y").unwrap(),
        sim.observe("wall.tube.force_z").unwrap(),
    );
    (h, [e.provider_stored, e.provider_dissipated, e.work_in], load)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

#[test]
fn flat_and_per_particle_wall_passes_give_the_same_bed() {
    for jkr in [false, true] {
        let (reference, energy, load) = run(Pass::PerParticle, 1, jkr, 3000);
        assert!(energy[1] > 0.0 && load.norm() > 0.0, "the walls act (jkr {jkr}): dissipated {}, tube load {load:?}", energy[1]);
        for pass in [Pass::FlatBatched, Pass::FlatOneAtATime, Pass::PerParticle] {
            for threads in [1, 2] {
                let (h, e, l) = run(pass, threads, jkr, 3000);
                assert_eq!(h, reference, "{pass:?} on {threads} threads (jkr {jkr}): positions, velocities or spins differ");
                assert_eq!(l.map(f64::to_bits), load.map(f64::to_bits), "{pass:?} on {threads} threads (jkr {jkr}): tube load");
                assert!(
                    e.iter().zip(&energy).all(|(a, b)| close(*a, *b)),
                    "{pass:?} on {threads} threads (jkr {jkr}): energies {e:?} against {energy:?}"
                );
            }
        }
    }
}

#[test]
fn the_flat_pass_resumes_from_a_checkpoint_bit_identically() {
    // A checkpoint taken while the histories live in the flat entries; the restored run
    // takes the per-particle pass until its next list build.
    let path = std::env::temp_dir().join(format!("dem-wall-passes-{}.json", std::process::id()));
    let mut a = bed(Pass::FlatBatched, 1, true);
    a.run_steps(1500).unwrap();
    a.save_checkpoint(&path).unwrap();
    a.run_steps(1500).unwrap();
    let mut b = bed(Pass::FlatBatched, 2, true);
    b.restore_checkpoint(&path).unwrap();
    b.run_steps(1500).unwrap();
    let _ = std::fs::remove_file(&path);
    let ((ha, ea, la), (hb, eb, lb)) = (state(&a), state(&b));
    assert_eq!(ha, hb, "positions, velocities or spins differ after the resume");
    assert_eq!(la.map(f64::to_bits), lb.map(f64::to_bits), "tube load");
    assert!(ea.iter().zip(&eb).all(|(x, y)| close(*x, *y)), "energies {ea:?} against {eb:?}");
}

#[test]
fn the_stored_energy_read_between_steps_is_the_per_particle_pass_one() {
    // The flat pass computes its contacts' energies when asked; read after every 137
    // steps (between list builds, after reorders), they are the bits the per-particle
    // pass books every step: the same terms summed in the same order.
    for jkr in [false, true] {
        let (mut flat, mut each) = (bed(Pass::FlatBatched, 1, jkr), bed(Pass::PerParticle, 1, jkr));
        let mut touched = 0;
        for segment in 0..22 {
            flat.run_steps(137).unwrap();
            each.run_steps(137).unwrap();
            let (a, b) = (flat.energy(), each.energy());
            assert_eq!(a.provider_stored.to_bits(), b.provider_stored.to_bits(), "segment {segment} (jkr {jkr}): {a:?} against {b:?}");
            assert!(close(a.provider_dissipated, b.provider_dissipated), "segment {segment} (jkr {jkr}): dissipated");
            touched += usize::from(a.provider_stored > 0.0);
        }
        assert!(touched > 15, "the walls hold energy at most reads (jkr {jkr}): {touched} of 22");
    }
}
