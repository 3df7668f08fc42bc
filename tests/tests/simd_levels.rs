//! The pair loop gives the same bits on every instruction set: the settled bed run
//! here (AVX-512 where the CPU has it: its lanes gathered and its pairs tested eight at
//! a time) against the same run in child processes capped at AVX2 and at portable code
//! (`DEM_SIMD`, read once per process), periodic and not, with the dashpots at predicted
//! velocities and at half-step ones (`[run] predict_velocities`).
//!
//! The test binary runs itself as the children: `hash_process` does nothing unless
//! `DEM_SIMD_TEST_PERIODIC` is set, which only the parent test sets for its children.

use dem_core::Simulation;
use dem_core::contact::EffectRegistry;
use std::process::Command;

/// A hash of every particle's position, velocity and spin after 2,500 steps (25 ms) of a bed of
/// 10 x 10 x 12 spheres settling (periodic sides or closed ones).
fn bed_hash(periodic: bool, predicted: bool) -> u64 {
    let mut scene = dem_core::bench_scenes::settled_bed(10, 12, 1e-5);
    scene.domain.periodic = [periodic, periodic, false];
    scene.run.predict_velocities = predicted;
    let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core()).unwrap();
    sim.run_steps(2500).unwrap();
    assert!(sim.contact_count() > 500, "the bed is in contact ({} contacts)", sim.contact_count());
    tests::state_hash(&sim)
}

#[test]
fn hash_process() {
    let Ok(periodic) = std::env::var("DEM_SIMD_TEST_PERIODIC") else {
        return;
    };
    let predicted = std::env::var("DEM_SIMD_TEST_PREDICTED").map_or(true, |p| p == "1");
    println!("hash={:016x}", bed_hash(periodic == "1", predicted));
}

fn child_hash(level: &str, periodic: bool, predicted: bool) -> u64 {
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "hash_process", "--nocapture", "--test-threads", "1"])
        .env("DEM_SIMD", level)
        .env("DEM_SIMD_TEST_PERIODIC", if periodic { "1" } else { "0" })
        .env("DEM_SIMD_TEST_PREDICTED", if predicted { "1" } else { "0" })
        .output()
        .unwrap();
    assert!(out.status.success(), "child ({level}) failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    // (The harness may print the test's name on the same line.)
    let hex = text.split("hash=").nth(1).and_then(|t| t.get(..16)).unwrap_or_else(|| panic!("no hash from the child: {text}"));
    u64::from_str_radix(hex, 16).unwrap()
}

#[test]
fn every_instruction_set_gives_the_same_bed() {
    for (periodic, predicted) in [(true, true), (false, true), (true, false)] {
        let here = bed_hash(periodic, predicted);
        for level in ["avx2", "portable"] {
            assert_eq!(
                child_hash(level, periodic, predicted),
                here,
                "DEM_SIMD={level} (periodic: {periodic}, predicted: {predicted}) against the widest level here"
            );
        }
    }
}
