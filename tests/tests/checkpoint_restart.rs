//! Checkpoint and restart: a run resumed from a checkpoint continues bit-identically.

use dem_core::{RunError, Simulation};
use std::path::PathBuf;
use tests::*;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem_tests_checkpoint_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn state_bits(sim: &Simulation) -> Vec<Vec<u64>> {
    let p = sim.particles();
    (0..p.len() as u64)
        .map(|id| {
            let i = sim.index_of(id).expect("id exists");
            [p.pos[i], p.vel[i], p.omega[i], p.force[i], p.torque[i]].iter().flat_map(|v| v.iter().map(|x| x.to_bits())).collect()
        })
        .collect()
}

#[test]
fn restart_from_checkpoint_is_bit_identical() {
    // Issue: run N steps, save, run M = 1000 more; a fresh simulation restored from
    // the checkpoint and run M steps gives the bit-identical particle state (and energy
    // budget, step count and time).
    let dir = scratch("restart");
    let path = dir.join("checkpoint.bin");
    let scene = periodic_pile();
    let mut a = simulation(&scene);
    // N: the first multiple of 50 steps past 500 with at least 40 contacts (the upper
    // layers landing on the bottom one).
    a.run_steps(500).unwrap();
    while a.contacts().len() < 40 {
        assert!(a.step_count() < 3000, "the layers collide");
        a.run_steps(50).unwrap();
    }
    let n = a.step_count();
    let builds_at_save = a.neighbour_search().builds;
    a.save_checkpoint(&path).unwrap();
    let contacts_at_save = a.contacts();
    a.run_steps(1000).unwrap();
    assert!(a.neighbour_search().builds > builds_at_save, "the pair list was rebuilt after the checkpoint");

    let mut b = simulation(&scene);
    b.restore_checkpoint(&path).unwrap();
    assert_eq!(b.step_count(), n);
    // The checkpoint holds what `contacts()` repeats the last forces with (contact
    // and sliding marks, predicted velocities): the same records, bit for bit.
    assert_eq!(b.contacts(), contacts_at_save, "contacts right after the restore differ");
    b.run_steps(1000).unwrap();
    assert_eq!(b.step_count(), a.step_count());
    assert_eq!(b.time().to_bits(), a.time().to_bits());
    assert_eq!(state_bits(&b), state_bits(&a), "restored run differs from the continuous run");
    assert_eq!(b.energy(), a.energy(), "energy budgets differ");
    assert_eq!(b.contacts(), a.contacts(), "contacts differ");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checkpoint_of_another_scene_is_rejected() {
    let dir = scratch("other");
    let path = dir.join("checkpoint.bin");
    let scene = periodic_pile();
    let mut a = simulation(&scene);
    a.run_steps(10).unwrap();
    a.save_checkpoint(&path).unwrap();
    let mut other = scene.clone();
    other.gravity = [0.0, 0.0, -1.0];
    let mut b = simulation(&other);
    match b.restore_checkpoint(&path) {
        Err(RunError::Checkpoint { path: p, message }) => {
            assert!(p.contains("checkpoint.bin"), "names the file: {p}");
            assert!(message.contains("different scene"), "says why: {message}");
        }
        Err(e) => panic!("expected RunError::Checkpoint, got {e}"),
        Ok(()) => panic!("a checkpoint of another scene must be rejected"),
    }
    assert_eq!(b.step_count(), 0, "the simulation is unchanged");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checkpoint_with_a_corrupt_pair_list_is_rejected() {
    // The pair loop trusts every neighbour index of the list; one read from a file is
    // checked first, so an index beyond the particles is an error, not a crash (the
    // payload is re-encoded with a valid checksum, so only the content check can see it).
    use dem_core::checkpoint_format::{Value, decode, encode, open, seal};
    let dir = scratch("corrupt");
    let path = dir.join("checkpoint.bin");
    let scene = periodic_pile();
    let mut a = simulation(&scene);
    a.run_steps(10).unwrap();
    a.save_checkpoint(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (header, payload) = open(&bytes).unwrap();
    let mut v: Value = decode(payload).unwrap();
    fn field<'a>(v: &'a mut Value, name: &str) -> &'a mut Value {
        let m = v.as_map_mut().expect("a map");
        &mut m.iter_mut().find(|(k, _)| k.as_text() == Some(name)).expect("the field is stored").1
    }
    let list = field(field(&mut v, "search"), "list");
    let neighbours = field(list, "neighbours").as_array_mut().expect("the list is stored");
    assert!(!neighbours.is_empty());
    neighbours[0] = Value::Integer(1_000_000u32.into());
    std::fs::write(&path, seal(header.scene_hash, &encode(&v).unwrap())).unwrap();
    let mut b = simulation(&scene);
    match b.restore_checkpoint(&path) {
        Err(RunError::Checkpoint { message, .. }) => {
            assert!(message.contains("damaged") && message.contains("out of range"), "says why: {message}")
        }
        Err(e) => panic!("expected RunError::Checkpoint, got {e}"),
        Ok(()) => panic!("a corrupt pair list must be rejected"),
    }
    assert_eq!(b.step_count(), 0, "the simulation is unchanged");
    let _ = std::fs::remove_dir_all(&dir);
}
