//! Mesh files, walls TOML, VTK output, checkpoints and determinism of the walls.
//!
//! * STL (ASCII, binary) and OBJ give the same welded mesh (a 3 x 3 plate: 16 vertices,
//!   18 triangles, 33 edges), scaled by the units (mm -> m); malformed files give errors
//!   naming the file and the line.
//! * `[[wall]]` tables: unknown fields are refused, a missing `[[interaction]]` names the pair.
//! * Walls appear as a `walls` part (triangles) in the same `.pvd` as the particles.
//! * A run with walls resumed from a checkpoint continues bit-identically, and 1 and 2
//!   threads give bit-identical results (wall forces summed in fixed chunks).

use dem_core::{EffectRegistry, Simulation, Vec3};
use dem_geometry::mesh::{write_ascii_stl, write_binary_stl};
use dem_geometry::{GeometryError, TriMesh, Units, Walls};
use tests::geometry::*;
use tests::*;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("geometry_io_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn stl_and_obj_files_load_with_units() {
    let dir = tmp("files");
    let plate = TriMesh::plate([0.0, 0.0], [30.0, 30.0], 5.0, 3, 3); // in mm
    let tris = plate.corner_positions();
    std::fs::write(dir.join("a.stl"), write_ascii_stl(&tris, "plate")).unwrap();
    std::fs::write(dir.join("b.stl"), write_binary_stl(&tris)).unwrap();
    let mut obj = String::from("# plate\n");
    for v in plate.vertices() {
        obj += &format!("v {} {} {}\n", v.x, v.y, v.z);
    }
    for t in plate.triangles() {
        obj += &format!("f {}/1 {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(dir.join("c.obj"), obj).unwrap();
    for f in ["a.stl", "b.stl", "c.obj"] {
        let m = TriMesh::load(&dir.join(f), Units::Mm).unwrap();
        assert_eq!((m.vertices().len(), m.triangles().len(), m.num_edges()), (16, 18, 33), "{f}");
        let (lo, hi) = m.bounds();
        assert!((lo - Vec3::new(0.0, 0.0, 0.005)).norm() < 1e-9 && (hi - Vec3::new(0.03, 0.03, 0.005)).norm() < 1e-9, "{f}: {lo:?} {hi:?}");
    }
}

#[test]
fn malformed_mesh_files_name_file_and_line() {
    let dir = tmp("bad");
    let cases = [
        ("bad1.stl", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 zero 0\n", 5),
        ("bad2.stl", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n  endloop\n", 5),
        ("bad3.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n", 3),
        ("bad4.obj", "v 0 0\n", 1),
    ];
    for (name, text, line) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        match TriMesh::load(&p, Units::M) {
            Err(GeometryError::Mesh { path, line: l, message }) => {
                assert_eq!(path, p);
                assert_eq!(l, line, "{name}: {message}");
                let shown = GeometryError::Mesh { path, line: l, message }.to_string();
                assert!(shown.contains(name) && shown.contains(&format!("line {line}")), "{shown}");
            }
            other => panic!("{name}: expected a mesh error, got {other:?}"),
        }
    }
    assert!(matches!(TriMesh::load(&dir.join("missing.stl"), Units::M), Err(GeometryError::Io { .. })));
}

fn one_glass(threads: usize) -> Simulation {
    let b = SceneBuilder::new()
        .material(&GLASS)
        .material(&Q235)
        .interaction(GLASS.name, Q235.name, 0.5, 0.5, 0.0)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.0);
    let b = b.dt(2e-6).gravity([0.0, 0.0, -G]).threads(threads).sphere("glass", 0.01, [0.0, 0.0, 0.05], [0.0; 3]);
    simulation(&b.build())
}

#[test]
fn walls_toml_is_checked() {
    let sim = one_glass(1);
    let reg = EffectRegistry::with_core();
    let here = std::path::Path::new(".");
    let bad = "[[wall]]\nname = \"f\"\nmaterial = \"q235\"\nshape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0], colour = 1 } }\n";
    let e = Walls::from_toml(bad, &sim, &reg, here).err().expect("unknown field refused").to_string();
    assert!(e.contains("colour"), "{e}");
    let zero = "[[wall]]\nname = \"f\"\nmaterial = \"q235\"\nshape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 0.0] } }\n";
    let e = Walls::from_toml(zero, &sim, &reg, here).err().expect("zero normal refused").to_string();
    assert!(e.contains("wall[0].shape.plane.normal"), "{e}");
    // A wall material without an interaction with the particle material.
    let b = SceneBuilder::new().material(&GLASS).material(&Q235).interaction(GLASS.name, GLASS.name, 0.5, 0.5, 0.0).dt(2e-6).sphere(
        "glass",
        0.01,
        [0.0, 0.0, 0.05],
        [0.0; 3],
    );
    let sim2 = simulation(&b.build());
    let ok = "[[wall]]\nname = \"f\"\nmaterial = \"q235\"\nshape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] } }\n";
    let e = Walls::from_toml(ok, &sim2, &reg, here).err().expect("missing pair").to_string();
    assert!(e.contains("glass") && e.contains("q235") && e.contains("[[interaction]]"), "{e}");
    assert!(Walls::from_toml(ok, &sim, &reg, here).is_ok());
    let mesh = "[[wall]]\nname = \"m\"\nmaterial = \"q235\"\nshape = { mesh = { file = \"nope.stl\", units = \"mm\" } }\n";
    let e = Walls::from_toml(mesh, &sim, &reg, here).err().expect("missing file").to_string();
    assert!(e.contains("nope.stl"), "{e}");
}

const SOFT: Mat = Mat { name: "bead", youngs: 5.0e7, poisson: 0.3, density: 1000.0 };

/// 60 soft beads (radius 2-3 mm) released over a 50 mm square with `velocity`, under
/// gravity, EPSD2 rolling, on `threads` threads; no walls yet.
fn beads(threads: usize, seed: u64, velocity: [f64; 3]) -> Simulation {
    let mut b = SceneBuilder::new()
        .material(&SOFT)
        .material(&Q235)
        .interaction(SOFT.name, Q235.name, 0.5, 0.5, 0.001)
        .interaction(SOFT.name, SOFT.name, 0.5, 0.5, 0.001);
    b = b.dt(5e-6).gravity([0.0, 0.0, -G]).threads(threads).law(dem_core::LawSpec::with_rolling("epsd2"));
    b.scene.particles.push(dem_core::scene::ParticleSource::Random {
        kind: "bead".into(),
        count: 60,
        radius: dem_core::scene::RadiusSpec::Range([0.002, 0.003]),
        lo: [-0.025, -0.025, 0.0],
        hi: [0.025, 0.025, 0.04],
        seed: Some(seed),
        velocity,
    });
    simulation(&b.build())
}

/// 60 soft beads poured into a box mesh with a spinning paddle plate, with walls from TOML.
fn pour(threads: usize) -> Simulation {
    let mut sim = beads(threads, 3, [0.3, -0.2, -0.5]);
    let text = r#"
        [[wall]]
        name = "box"
        material = "q235"
        shape = { box = { lo = [-0.03, -0.03, -0.005], hi = [0.03, 0.03, 0.06] } }
        [[wall]]
        name = "paddle"
        material = "q235"
        shape = { cylinder = { point = [0.0, 0.0, -0.004], axis = [0.0, 0.0, 1.0], radius = 0.004, length = 0.03, inside = false } }
        motion = { rotation = { origin = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], rate = 20.0 } }
        [load_cells]
        every = 10
    "#;
    let walls = Walls::from_toml(text, &sim, &EffectRegistry::with_core(), std::path::Path::new(".")).unwrap();
    sim.add_provider(Box::new(walls)).unwrap();
    sim
}

/// 60 soft beads poured into a box of five planes; with `still_motion` the floor has a
/// zero-velocity linear motion, which turns the walls' near-particle list off.
fn plane_box(still_motion: bool) -> Simulation {
    plane_box_after(still_motion, 0, [0.4, -0.3, -0.5])
}

/// [`plane_box`] with `far` planes that no bead reaches listed before the box's, so that
/// the box's walls have later indices, and the beads thrown at `velocity`.
fn plane_box_after(still_motion: bool, far: usize, velocity: [f64; 3]) -> Simulation {
    let mut sim = beads(1, 5, velocity);
    let floor_motion = if still_motion { "motion = { linear = { velocity = [0.0, 0.0, 0.0] } }" } else { "" };
    let mut text = String::new();
    for k in 0..far {
        text += &format!(
            "[[wall]]\nname = \"far{k}\"\nmaterial = \"q235\"\nshape = {{ plane = {{ point = [0.0, 0.0, {:?}], normal = [0.0, 0.0, -1.0] }} }}\n",
            1.0 + k as f64
        );
    }
    text += &format!(
        "[[wall]]\nname = \"floor\"\nmaterial = \"q235\"\nshape = {{ plane = {{ point = [0.0, 0.0, -0.005], normal = [0.0, 0.0, 1.0] }} }}\n{floor_motion}\n"
    );
    for (k, (p, n)) in [([-0.03, 0.0], [1.0, 0.0]), ([0.03, 0.0], [-1.0, 0.0]), ([0.0, -0.03], [0.0, 1.0]), ([0.0, 0.03], [0.0, -1.0])]
        .into_iter()
        .enumerate()
    {
        text += &format!(
            "[[wall]]\nname = \"side{k}\"\nmaterial = \"q235\"\nshape = {{ plane = {{ point = [{:?}, {:?}, 0.0], normal = [{:?}, {:?}, 0.0] }} }}\n",
            p[0], p[1], n[0], n[1]
        );
    }
    let walls = Walls::from_toml(&text, &sim, &EffectRegistry::with_core(), std::path::Path::new(".")).unwrap();
    sim.add_provider(Box::new(walls)).unwrap();
    sim
}

#[test]
fn near_particle_list_of_fixed_planes_changes_nothing() {
    // Fixed planes test only the particles that were within reach at the last list
    // build; a floor with a zero-velocity motion makes every particle take the plane
    // test every step. Both give the same bits, through list rebuilds and wall contacts.
    let (mut a, mut b) = (plane_box(false), plane_box(true));
    let builds = a.neighbour_search().builds;
    a.run_steps(4000).unwrap();
    b.run_steps(4000).unwrap();
    assert!(a.neighbour_search().builds > builds + 3, "the list was rebuilt during the pour");
    assert!(a.energy().provider_dissipated > 0.0, "the beads hit the planes");
    assert_eq!(state(&a), state(&b));
    assert_eq!(a.energy().provider_dissipated.to_bits(), b.energy().provider_dissipated.to_bits());
    // Resumed from a checkpoint, the planes mark their near particles from the restored
    // list's reference positions; the run continues with the same bits.
    let dir = tmp("near");
    a.save_checkpoint(&dir.join("c.json")).unwrap();
    let mut c = plane_box(false);
    c.restore_checkpoint(&dir.join("c.json")).unwrap();
    a.run_steps(2000).unwrap();
    c.run_steps(2000).unwrap();
    assert_eq!(state(&a), state(&c));
}

#[test]
fn near_particle_list_changes_nothing_beyond_seven_walls() {
    // The near list marks each particle with the walls it may touch, one bit for each
    // of the first seven and one for all later walls: with four planes first, the box's
    // sides are walls 5 to 8, and the list still gives the bits of testing every wall.
    // Thrown towards -y, at side 2.
    let v = [0.3, -1.5, -0.5];
    let (mut a, mut b) = (plane_box_after(false, 4, v), plane_box_after(true, 4, v));
    // Steps in which walls 7 and 8 (sides 2 and 3) held contacts.
    let mut late = 0;
    for _ in 0..40 {
        a.run_steps(100).unwrap();
        b.run_steps(100).unwrap();
        let contacts = |s: &str| a.observe(&format!("wall.{s}.contacts")).expect("a wall observable");
        late += usize::from(contacts("side2") + contacts("side3") > 0.0);
    }
    assert!(late > 5, "beads reach the walls of the last bit ({late} of 40 samples)");
    assert_eq!(state(&a), state(&b));
    assert_eq!(a.energy().provider_dissipated.to_bits(), b.energy().provider_dissipated.to_bits());
    // And the far planes change nothing: the same pour as in the box alone.
    let mut c = plane_box_after(false, 0, v);
    c.run_steps(4000).unwrap();
    assert_eq!(state(&a), state(&c));
}

fn state(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    let mut v: Vec<(u64, [u64; 6])> = (0..p.len())
        .map(|i| (p.id[i], [p.pos[i].x, p.pos[i].y, p.pos[i].z, p.vel[i].x, p.vel[i].y, p.omega[i].z].map(f64::to_bits)))
        .collect();
    v.sort();
    v.into_iter().flat_map(|(id, s)| std::iter::once(id).chain(s)).collect()
}

#[test]
fn one_and_two_threads_agree_bitwise() {
    let (mut a, mut b) = (pour(1), pour(2));
    a.run_steps(4000).unwrap();
    b.run_steps(4000).unwrap();
    assert_eq!(state(&a), state(&b));
    let (ea, eb) = (a.energy(), b.energy());
    assert_eq!(ea.work_in.to_bits(), eb.work_in.to_bits());
    assert!(ea.provider_dissipated > 0.0 && ea.work_in != 0.0, "the beads hit the box and the paddle");
}

#[test]
fn checkpoint_resumes_bit_identically() {
    let dir = tmp("ckpt");
    let mut a = pour(1);
    a.run_steps(3000).unwrap();
    a.save_checkpoint(&dir.join("c.json")).unwrap();
    a.run_steps(2000).unwrap();
    let mut b = pour(1);
    b.restore_checkpoint(&dir.join("c.json")).unwrap();
    b.run_steps(2000).unwrap();
    assert_eq!(state(&a), state(&b));
    assert_eq!(a.energy().provider_dissipated.to_bits(), b.energy().provider_dissipated.to_bits());
}

#[test]
fn walls_share_the_particles_pvd() {
    let dir = tmp("vtk");
    let mut sim = pour(1);
    sim.run_steps(100).unwrap();
    sim.write_frame(&dir).unwrap();
    sim.run_steps(100).unwrap();
    let files = sim.write_frame(&dir).unwrap();
    let walls = files.iter().find(|p| p.to_string_lossy().contains("_walls_")).expect("a walls part");
    let frame = dem_core::output::read_vtu(walls).unwrap();
    match &frame.cells {
        // 12 box triangles + 48 x 2 for the drawn paddle cylinder.
        dem_core::output::Cells::Triangles(t) => assert_eq!(t.len(), 12 + 96),
        other => panic!("walls must be triangles, got {other:?}"),
    }
    let pvd = dem_core::output::PvdIndex::read(sim.pvd_path().unwrap()).unwrap();
    let parts = pvd.parts();
    assert!(parts.contains(&"particles") && parts.contains(&"walls"), "{parts:?}");
    assert_eq!(pvd.times().len(), 2);
}
