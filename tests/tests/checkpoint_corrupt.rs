//! Damaged checkpoints: every variant of a real checkpoint that is cut, flipped, of
//! another version or scene, or re-encoded with a valid checksum but impossible contents,
//! is refused with a message that names the problem; random bytes and random mutations
//! never panic.

use dem_core::checkpoint_format::{HEADER_LEN, Header, Value, decode, encode, open, seal};
use dem_core::{RunError, Simulation};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use tests::bonds::{bonded, chain, worked_params};
use tests::*;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem_tests_ckpt_corrupt_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The field `name` of a CBOR map.
fn field<'a>(v: &'a mut Value, name: &str) -> &'a mut Value {
    let m = v.as_map_mut().unwrap_or_else(|| panic!("`{name}`: not inside a map"));
    &mut m.iter_mut().find(|(k, _)| k.as_text() == Some(name)).unwrap_or_else(|| panic!("field `{name}` is stored")).1
}

/// `v` at a path of map fields and array indices (`"particles.pos.0.2"`).
fn at<'a>(v: &'a mut Value, path: &str) -> &'a mut Value {
    path.split('.').fold(v, |v, part| match part.parse::<usize>() {
        Ok(k) => &mut v.as_array_mut().unwrap_or_else(|| panic!("`{part}` of `{path}`: not an array"))[k],
        Err(_) => field(v, part),
    })
}

fn int(x: u64) -> Value {
    Value::Integer(x.into())
}

/// A real checkpoint: its bytes, header and decoded payload.
struct Real {
    bytes: Vec<u8>,
    header: Header,
    payload: Value,
}

impl Real {
    fn read(path: &Path) -> Real {
        let bytes = std::fs::read(path).unwrap();
        let (header, payload) = open(&bytes).unwrap();
        let payload = decode(payload).unwrap();
        Real { header, payload, bytes }
    }

    /// The payload changed by `f`, re-encoded and sealed with a valid checksum.
    fn edit(&self, f: impl FnOnce(&mut Value)) -> Vec<u8> {
        let mut v = self.payload.clone();
        f(&mut v);
        seal(self.header.scene_hash, &encode(&v).unwrap())
    }

    /// The file bytes changed by `f`.
    fn bytes_with(&self, f: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
        let mut b = self.bytes.clone();
        f(&mut b);
        b
    }

    /// A file with `header` (its own checksum recomputed) and this payload.
    fn with_header(&self, header: Header) -> Vec<u8> {
        let mut b = header.to_bytes().to_vec();
        b.extend_from_slice(&self.bytes[HEADER_LEN..]);
        b
    }
}

/// Restores `bytes` written to `path` into `sim`: the error message, or "" when accepted.
fn restore(sim: &mut Simulation, path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).unwrap();
    match sim.restore_checkpoint(path) {
        Ok(()) => Ok(()),
        Err(RunError::Checkpoint { message, .. }) => Err(message),
        Err(e) => panic!("expected RunError::Checkpoint, got {e}"),
    }
}

/// Runs every case in this thread (a panic fails the test) and checks its message.
fn check_corpus(sim: &mut Simulation, path: &Path, cases: Vec<(&str, Vec<u8>, &str)>) {
    let (step, time) = (sim.step_count(), sim.time().to_bits());
    let mut failures = Vec::new();
    for (name, bytes, expect) in &cases {
        match restore(sim, path, bytes) {
            Ok(()) => failures.push(format!("{name}: accepted")),
            Err(m) if !m.contains(expect) => failures.push(format!("{name}: message lacks {expect:?}: {m}")),
            Err(m) => eprintln!("{name}: {m}"),
        }
        assert_eq!((sim.step_count(), sim.time().to_bits()), (step, time), "{name}: the simulation changed");
    }
    assert!(failures.is_empty(), "{} of {} cases wrong:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

/// `sim` holds the same pairs as `twin` and runs 100 steps to the same bits.
fn assert_runs_as(sim: &mut Simulation, twin: &mut Simulation) {
    assert_eq!(sim.neighbour_search().list, twin.neighbour_search().list, "the pair list");
    sim.run_steps(100).unwrap();
    twin.run_steps(100).unwrap();
    let bits = |s: &Simulation| {
        let p = s.particles();
        p.pos.iter().chain(&p.vel).chain(&p.omega).flat_map(|v| v.iter().map(|x| x.to_bits())).collect::<Vec<_>>()
    };
    assert_eq!(bits(sim), bits(twin), "positions and velocities after 100 steps");
}

#[test]
fn corrupted_checkpoints_are_refused_with_the_reason() {
    let dir = scratch("corpus");
    let path = dir.join("checkpoint.bin");
    let scene = periodic_pile();
    let mut a = simulation(&scene);
    a.run_steps(300).unwrap();
    a.save_checkpoint(&path).unwrap();
    let real = Real::read(&path);
    let len = real.bytes.len();
    assert!(a.neighbour_search().list.len() > 10, "the checkpoint holds pairs");
    let mut b = simulation(&scene);
    // The unchanged file restores (and leaves b where a was).
    restore(&mut b, &path, &real.bytes).unwrap();
    let mut b = simulation(&scene);

    let flip = |k: usize| real.bytes_with(|b| b[k] ^= 0x04);
    let mut version = real.header;
    version.version = 3;
    let mut hash = real.header;
    hash.scene_hash ^= 1;
    let mut reserved = real.header;
    reserved.reserved = 1;
    let dt = b.dt();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty file", Vec::new(), "truncated"),
        ("cut inside the magic", real.bytes[..4].to_vec(), "truncated"),
        ("cut inside the header", real.bytes[..20].to_vec(), "truncated"),
        ("cut after the header", real.bytes[..HEADER_LEN].to_vec(), "truncated"),
        ("cut in the middle", real.bytes[..len / 2].to_vec(), "truncated"),
        ("cut one byte short", real.bytes[..len - 1].to_vec(), "truncated"),
        ("one byte appended", real.bytes_with(|b| b.push(0)), "trailing"),
        ("wrong magic", flip(1), "magic"),
        ("a JSON checkpoint", br#"{"format":1,"time":0.0}"#.to_vec(), "magic"),
        ("version byte flipped", flip(8), "version"),
        ("version 3", real.with_header(version), "unknown format version 3"),
        ("reserved field set", real.with_header(reserved), "reserved"),
        ("reserved byte flipped", flip(12), "header checksum"),
        ("scene hash byte flipped", flip(17), "header checksum"),
        ("another scene's hash", real.with_header(hash), "different scene"),
        ("length byte flipped", flip(24), "header checksum"),
        ("checksum byte flipped", flip(33), "header checksum"),
        ("header checksum flipped", flip(47), "header checksum"),
        ("first payload byte flipped", flip(HEADER_LEN), "payload checksum"),
        ("middle payload byte flipped", flip(len / 2), "payload checksum"),
        ("last payload byte flipped", flip(len - 1), "payload checksum"),
        ("garbage payload, valid checksum", seal(real.header.scene_hash, &[0xff, 0x00, 0x13, 0x37]), "does not decode"),
        ("payload of another type", seal(real.header.scene_hash, &encode(&vec![1.0f64; 3]).unwrap()), "does not decode"),
        ("unknown field", real.edit(|v| v.as_map_mut().unwrap().push((Value::Text("extra".into()), int(1)))), "unknown field"),
        ("missing field", real.edit(|v| v.as_map_mut().unwrap().retain(|(k, _)| k.as_text() != Some("dt"))), "missing field"),
        ("kind out of range", real.edit(|v| *at(v, "particles.kind.5") = int(7)), "kind 7"),
        (
            "duplicate ids",
            real.edit(|v| {
                let other = at(v, "particles.id.4").clone();
                *at(v, "particles.id.3") = other;
            }),
            "appears twice",
        ),
        ("id not below next_id", real.edit(|v| *at(v, "particles.id.3") = int(500)), "not below particles.next_id"),
        ("next_id = 1e12", real.edit(|v| *at(v, "particles.next_id") = int(1_000_000_000_000)), "next_id"),
        ("short velocity array", real.edit(|v| drop(at(v, "particles.vel").as_array_mut().unwrap().pop())), "particles.vel has"),
        ("NaN position", real.edit(|v| *at(v, "particles.pos.9.2") = Value::Float(f64::NAN)), "particles.pos"),
        ("infinite velocity", real.edit(|v| *at(v, "particles.vel.9.0") = Value::Float(f64::INFINITY)), "particles.vel"),
        ("negative radius", real.edit(|v| *at(v, "particles.radius.2") = Value::Float(-1e-3)), "particles.radius"),
        ("negative dt", real.edit(|v| *field(v, "dt") = Value::Float(-dt)), "positive and finite"),
        ("dt = 1 s above the limit", real.edit(|v| *field(v, "dt") = Value::Float(1.0)), "exceeds the stable limit"),
        ("negative time", real.edit(|v| *field(v, "time") = Value::Float(-1.0)), "non-negative"),
        ("step 1e12 with tiny time", real.edit(|v| *field(v, "step") = int(1_000_000_000_000)), "mean time step"),
        ("time without steps", real.edit(|v| *field(v, "step") = int(0)), "step 0"),
        ("NaN energy account", real.edit(|v| *field(v, "friction_loss") = Value::Float(f64::NAN)), "friction_loss"),
        ("other skin", real.edit(|v| *at(v, "search.skin") = Value::Float(1.0)), "skin"),
        ("short reference positions", real.edit(|v| drop(at(v, "search.ref_pos").as_array_mut().unwrap().pop())), "reference positions"),
        ("pair index beyond the particles", real.edit(|v| *at(v, "search.list.neighbours.0") = int(1_000_000)), "out of range"),
        ("pair index below its row", real.edit(|v| *at(v, "search.list.neighbours.0") = int(0)), "out of range"),
        ("offsets too few", real.edit(|v| drop(at(v, "search.list.offsets").as_array_mut().unwrap().pop())), "row offsets"),
        ("offsets past the pairs", real.edit(|v| *at(v, "search.list.offsets.128") = int(u32::MAX as u64)), "pair list"),
        ("periodic image code 27", real.edit(|v| *at(v, "search.list.images.0") = int(27)), "image code"),
        ("short contact state", real.edit(|v| drop(field(v, "state").as_array_mut().unwrap().pop())), "contact state"),
        ("NaN contact state", real.edit(|v| *at(v, "state.0") = Value::Float(f64::NAN)), "not finite"),
        ("touch mark 7", real.edit(|v| *at(v, "touch.0") = int(7)), "touch mark"),
        ("short touch marks", real.edit(|v| drop(field(v, "touch").as_array_mut().unwrap().pop())), "touch marks"),
        ("short predicted velocities", real.edit(|v| drop(field(v, "vel_pred").as_array_mut().unwrap().pop())), "vel_pred"),
        (
            "pvd entry ../x.vtu",
            real.edit(|v| {
                let entry = Value::Map(vec![
                    (Value::Text("time".into()), Value::Float(0.0)),
                    (Value::Text("part".into()), Value::Text("particles".into())),
                    (Value::Text("file".into()), Value::Text("../x.vtu".into())),
                ]);
                *field(v, "series") = Value::Array(vec![int(1), Value::Array(vec![entry])]);
            }),
            "outside the output directory",
        ),
        (
            "pvd entry /etc/x.vtu",
            real.edit(|v| {
                let entry = Value::Map(vec![
                    (Value::Text("time".into()), Value::Float(0.0)),
                    (Value::Text("part".into()), Value::Text("particles".into())),
                    (Value::Text("file".into()), Value::Text("/etc/x.vtu".into())),
                ]);
                *field(v, "series") = Value::Array(vec![int(1), Value::Array(vec![entry])]);
            }),
            "outside the output directory",
        ),
        ("a provider state too many", real.edit(|v| field(v, "providers").as_array_mut().unwrap().push(Value::Bytes(vec![]))), "provider"),
    ];
    assert!(cases.len() >= 20);
    check_corpus(&mut b, &path, cases);
    // A refused restore frees and remakes what a simulation that has not stepped derives
    // from its particles: b still runs as an untouched twin does, bit for bit.
    assert_runs_as(&mut b, &mut simulation(&scene));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn corrupted_bond_states_are_refused_with_the_reason() {
    let dir = scratch("bonds");
    let path = dir.join("checkpoint.bin");
    let bodies = chain(6);
    let (mut a, _) = bonded(&bodies, 2e-8, 1, worked_params(), 0.1);
    a.run_steps(50).unwrap();
    a.save_checkpoint(&path).unwrap();
    let real = Real::read(&path);
    let (mut b, _) = bonded(&bodies, 2e-8, 1, worked_params(), 0.1);
    restore(&mut b, &path, &real.bytes).unwrap();
    let (mut b, _) = bonded(&bodies, 2e-8, 1, worked_params(), 0.1);
    // The bond set's own state, a CBOR byte string inside the payload.
    let bonds = |f: &dyn Fn(&mut Value)| {
        real.edit(|v| {
            let slot = at(v, "providers.0");
            let mut state: Value = decode(slot.as_bytes().expect("a byte string")).unwrap();
            f(&mut state);
            *slot = Value::Bytes(encode(&state).unwrap());
        })
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("bond index beyond the particles", bonds(&|s| *at(s, "a.0") = int(1000)), "bond 0 names particle indices"),
        ("bond index of another particle", bonds(&|s| *at(s, "b.1") = int(0)), "bond 1 names particle indices"),
        ("bond between other particles", bonds(&|s| *at(s, "id_b.0") = int(5)), "other particles"),
        ("short bond arrays", bonds(&|s| drop(field(s, "intact").as_array_mut().unwrap().pop())), "different lengths"),
        ("intact mark 2", bonds(&|s| *at(s, "intact.0") = int(2)), "intact mark"),
        ("NaN bond load", bonds(&|s| *at(s, "state.0.f.0") = Value::Float(f64::NAN)), "not finite"),
        ("bonds for other particles", bonds(&|s| *field(s, "n_particles") = int(99)), "saved for 99 particles"),
        ("unreadable bond state", real.edit(|v| *at(v, "providers.0") = Value::Bytes(vec![0xff])), "not a bond checkpoint"),
    ];
    check_corpus(&mut b, &path, cases);
    assert_runs_as(&mut b, &mut bonded(&bodies, 2e-8, 1, worked_params(), 0.1).0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The checkpoint every mutation starts from (written once).
fn fuzz_source() -> &'static (Vec<u8>, PathBuf) {
    static SOURCE: std::sync::OnceLock<(Vec<u8>, PathBuf)> = std::sync::OnceLock::new();
    SOURCE.get_or_init(|| {
        let dir = scratch("fuzz");
        let path = dir.join("checkpoint.bin");
        let mut a = simulation(&periodic_pile());
        a.run_steps(100).unwrap();
        a.save_checkpoint(&path).unwrap();
        (std::fs::read(&path).unwrap(), dir)
    })
}

fn fuzz_restore(bytes: &[u8], name: &str) -> Result<(), String> {
    let (_, dir) = fuzz_source();
    let path = dir.join(format!("{name}_{:?}.bin", std::thread::current().id()));
    let mut sim = simulation(&periodic_pile());
    restore(&mut sim, &path, bytes)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512), magic in any::<bool>()) {
        let mut bytes = bytes;
        if magic {
            // Past the magic test, into the length and checksum tests.
            let mut b = dem_core::checkpoint_format::MAGIC.to_vec();
            b.extend_from_slice(&bytes);
            bytes = b;
        }
        prop_assert!(fuzz_restore(&bytes, "random").is_err());
    }

    #[test]
    fn mutated_files_are_refused(flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8)) {
        let (source, _) = fuzz_source();
        let mut bytes = source.clone();
        for (k, x) in &flips {
            bytes[k.index(source.len())] ^= x;
        }
        prop_assume!(bytes != *source);
        prop_assert!(fuzz_restore(&bytes, "mutated").is_err());
    }

    #[test]
    fn mutated_payloads_with_valid_checksums_never_panic(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        // Resealed, so the decoder and every content check see the damage.
        let (source, _) = fuzz_source();
        let (header, payload) = open(source).unwrap();
        let mut payload = payload.to_vec();
        for (k, x) in &flips {
            let n = payload.len();
            payload[k.index(n)] ^= x;
        }
        if truncate {
            payload.truncate(cut.index(payload.len()));
        }
        // Accepted only where the damage hit a value that may hold anything (a velocity's
        // low bits); never a panic.
        let _ = fuzz_restore(&seal(header.scene_hash, &payload), "resealed");
    }
}
