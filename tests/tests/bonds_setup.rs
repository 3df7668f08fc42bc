//! Bond set-up from the study's table (57 types in groups A-D), the summary, spread
//! sampling, input errors, the time-step limit, VTK output, checkpoints and
//! thread-count determinism.

use dem_bonds::{BondError, BondOptions, BondSet, BondTable, SharedBonds};
use dem_core::{EffectRegistry, Scene, Simulation, Vec3};
use tests::bonds::*;

const SEED_TABLES: &str = "/work/shared/data/seed-tables.toml";

fn seed_table() -> BondTable {
    let path = std::path::Path::new(SEED_TABLES);
    let local = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/seed-tables.toml");
    BondTable::from_file(if path.exists() { path } else { &local }).expect("seed table")
}

#[test]
fn seed_table_has_57_types_in_4_groups() {
    let t = seed_table();
    assert_eq!(t.groups(), vec!["A", "B", "C", "D"]);
    let types = t.types();
    assert_eq!(types.len(), 57);
    let per_group: Vec<usize> = (0..4).map(|g| types.iter().filter(|x| x.group == g).count()).collect();
    assert_eq!(per_group, vec![18, 8, 17, 14]);
    let p1 = types.iter().find(|x| x.name == "P1-P1").unwrap();
    assert_eq!((p1.params.sn, p1.params.sigma_c, p1.params.radius), (2.15e10, 1.13e11, 0.95e-3));
    let s = t.spread.as_ref().unwrap();
    assert_eq!((s.stiffness, s.sigma_c("B"), s.tau_c("D")), (0.07e10, 0.25e6, 0.3e5));
}

/// A lattice of P1 / P2 / P18 spheres (radius 0.95 mm) in rows of the three types.
fn straw_scene() -> Scene {
    let mut s = String::from(
        "gravity = [0.0, 0.0, 0.0]\n[domain]\nlo = [-0.01, -0.01, -0.01]\nhi = [0.02, 0.02, 0.02]\n[run]\ndt = 1e-8\nthreads = 1\n\
         [[material]]\nname = \"straw\"\nyoungs_modulus = 8.76e6\npoisson = 0.27\ndensity = 1647.0\n\
         [[interaction]]\nmaterials = [\"straw\", \"straw\"]\nrestitution = 0.437\nstatic_friction = 0.579\n",
    );
    for (k, t) in ["P1", "P2", "P18", "P3"].iter().enumerate() {
        s.push_str(&format!("[[particle_type]]\nname = \"{t}\"\nmaterial = \"straw\"\n"));
        if k < 3 {
            s.push_str(&format!(
                "[[particles]]\nkind = \"lattice\"\ntype = \"{t}\"\nradius = 0.95e-3\norigin = [0.0, {:e}, 0.0]\nspacing = 1.9e-3\ncounts = [4, 1, 3]\n",
                k as f64 * 1.9e-3
            ));
        }
    }
    Scene::from_toml(&s).unwrap()
}

#[test]
fn creation_summary_counts_groups_and_types() {
    let sim = Simulation::from_scene(&straw_scene(), &EffectRegistry::with_core()).unwrap();
    let set = BondSet::create(&sim, &seed_table(), &BondOptions::default()).unwrap();
    // Rows y = 0 (P1), 1 (P2), 2 (P18), each a 4 x 3 grid in x-z: 17 bonds per row,
    // 12 between neighbouring rows.
    let s = set.summary();
    let count = |name: &str| s.per_type.iter().find(|t| t.0 == name).unwrap().1;
    assert_eq!((count("P1-P1"), count("P2-P2"), count("P18-P18")), (17, 17, 17));
    assert_eq!((count("P1-P2"), count("P2-P18"), count("P1-P18")), (12, 12, 0));
    assert_eq!(s.per_group, vec![("A".into(), 51), ("B".into(), 12), ("C".into(), 12), ("D".into(), 0)]);
    assert_eq!(set.len(), 75);
    assert!(s.never_created.iter().any(|(t, why)| t == "P3-P3" && why.contains("no neighbours")));
    assert!(s.never_created.iter().any(|(t, why)| t == "P5-P5" && why.contains("not in the scene")));
    assert!(s.never_created.iter().any(|(t, _)| t == "P1-P18"));
    let text = s.to_string();
    assert!(text.contains("bonds created: 75") && text.contains("group B: 12") && text.contains("never created"));
}

#[test]
fn spreads_are_sampled_per_bond_and_seeded() {
    let sim = Simulation::from_scene(&straw_scene(), &EffectRegistry::with_core()).unwrap();
    let t = seed_table();
    let opts = |seed| BondOptions { sample_spread: true, seed, print_summary: false, ..Default::default() };
    let (a, b, c) = (
        BondSet::create(&sim, &t, &opts(1)).unwrap(),
        BondSet::create(&sim, &t, &opts(1)).unwrap(),
        BondSet::create(&sim, &t, &opts(2)).unwrap(),
    );
    let mut differs = false;
    for k in 0..a.len() {
        assert_eq!(a.params(k), b.params(k));
        differs |= a.params(k) != c.params(k);
        let base = a.bond_type(k).params;
        let (q, s) = (a.params(k), t.spread.as_ref().unwrap());
        assert!((q.sn - base.sn).abs() <= s.stiffness && (q.radius - base.radius).abs() <= s.radius);
        assert!((q.sigma_c - base.sigma_c).abs() <= s.sigma_c(a.group(k)));
        assert!(q.sn != base.sn);
    }
    assert!(differs);
    let plain = BondSet::create(&sim, &t, &BondOptions { print_summary: false, ..Default::default() }).unwrap();
    assert!((0..plain.len()).all(|k| *plain.params(k) == plain.bond_type(k).params));
}

#[test]
fn bad_tables_are_refused_with_the_field() {
    let entry = |extra: &str| {
        format!("[[bond]]\ngroup = \"A\"\npairs = [\"P1-P1\"]\nsn = 1e10\nst = 1e10\nsigma_c = 1e6\ntau_c = 1e6\nradius = 1e-3\n{extra}")
    };
    let bad = [
        (entry("").replace("sn = 1e10", "sn = -1e10"), "bond[0].sn"),
        (entry("").replace("[\"P1-P1\"]", "[\"P1P1\"]"), "bond[0].pairs[0]"),
        (entry("").replace("[\"P1-P1\"]", "[]"), "bond[0].pairs"),
        (entry("[bond_spread]\nsigma_c_Z = 1.0\n"), "bond_spread.sigma_c_Z"),
        (entry("[bond_spread]\nstiffness = 2e10\n"), "bond_spread.stiffness"),
        (format!("{}{}", entry(""), entry("")), "bond[1].pairs[0]"),
        (entry("colour = 1\n"), "colour"),
    ];
    for (text, field) in bad {
        let e = BondTable::from_toml(&text).expect_err(field);
        assert!(e.to_string().contains(field), "{e} should name {field}");
    }
    let sim = Simulation::from_scene(&straw_scene(), &EffectRegistry::with_core()).unwrap();
    let e = BondSet::create(&sim, &seed_table(), &BondOptions { gap_factor: -1.0, ..Default::default() }).unwrap_err();
    assert!(matches!(e, BondError::Invalid { ref field, .. } if field == "gap_factor"));
}

#[test]
fn time_step_limit_includes_the_bond_stiffness() {
    // Pair: the axial mode alone gives 2 sqrt(m*/k_ax) = 2 / 3.100868e6 = 6.45e-7 s; the
    // bound over all modes (with rotations) is below it, and dem-core refuses a step
    // above safety x that.
    let bodies = [Body::at([0.0; 3]), Body::at([L, 0.0, 0.0])];
    let sim = Simulation::from_scene(&scene(&bodies, 1e-6, 1), &EffectRegistry::with_core()).unwrap();
    let set = BondSet::create(&sim, &table(worked_params()), &BondOptions { print_summary: false, ..Default::default() }).unwrap();
    let (t, why) = set.critical_time_step(sim.particles()).unwrap();
    assert!(t < 2.0 / 3.100868e6 && t > 0.2 * 2.0 / 3.100868e6, "t = {t:e}");
    assert!(why.contains("bond"));
    let mut sim2 = Simulation::from_scene(&scene(&bodies, 1e-6, 1), &EffectRegistry::with_core()).unwrap();
    let err = sim2.add_provider(Box::new(set)).unwrap_err();
    assert!(err.to_string().contains("bond stiffness"), "{err}");
}

#[test]
fn vtk_frame_has_bond_lines_and_fields() {
    let (mut sim, bonds) = bonded(&chain(3), 2e-8, 1, worked_params(), 0.0);
    sim.set_velocity(3, Vec3::new(0.0, 1e-3, 0.0)).unwrap();
    sim.run_steps(100).unwrap();
    let frame = bonds.lock().frame(sim.particles());
    assert_eq!(frame.num_cells(), 3);
    for name in ["group", "type", "normal_stress", "shear_stress", "intact", "normal_force"] {
        assert_eq!(frame.cell_field(name).unwrap().data.len(), 3, "{name}");
    }
    let dir = std::env::temp_dir().join(format!("bonds_vtk_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bonds.vtu");
    dem_core::output::vtk::write_vtu(&path, &frame).unwrap();
    let back = dem_core::output::vtk::read_vtu(&path).unwrap();
    assert_eq!(back.num_cells(), 3);
    assert!(back.cell_field("shear_stress").is_some());
    // Written through the simulation's frame series too.
    let files = sim.write_frame(&dir).unwrap();
    assert!(files.iter().any(|f| f.to_string_lossy().contains("bonds")), "{files:?}");
    std::fs::remove_dir_all(&dir).ok();
}

fn moving_chain(threads: usize) -> (Simulation, SharedBonds) {
    let mut bodies = chain(6);
    bodies[6].vel = [1e-2, 2e-2, -1e-2];
    bodies[3].vel = [0.0, -1e-2, 0.0];
    let (mut sim, bonds) = bonded(&bodies, 2e-8, threads, worked_params(), 0.1);
    sim.set_angular_velocity(4, Vec3::new(30.0, -20.0, 10.0)).unwrap();
    (sim, bonds)
}

#[test]
fn checkpoint_restart_is_bit_identical() {
    let dir = std::env::temp_dir().join(format!("bonds_ckpt_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.json");
    let (mut a, ba) = moving_chain(1);
    a.run_steps(300).unwrap();
    a.save_checkpoint(&path).unwrap();
    a.run_steps(300).unwrap();
    let (mut b, bb) = moving_chain(1);
    b.restore_checkpoint(&path).unwrap();
    b.run_steps(300).unwrap();
    assert_eq!(a.particles().pos, b.particles().pos);
    assert_eq!(ba.lock().loads(a.particles()), bb.lock().loads(b.particles()));
    assert_eq!(a.energy(), b.energy());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn one_and_two_threads_agree_bitwise() {
    let (mut a, ba) = moving_chain(1);
    let (mut b, bb) = moving_chain(2);
    a.run_steps(500).unwrap();
    b.run_steps(500).unwrap();
    assert_eq!(a.particles().pos, b.particles().pos);
    assert_eq!(a.particles().omega, b.particles().omega);
    assert_eq!(ba.lock().loads(a.particles()), bb.lock().loads(b.particles()));
    assert!(ba.lock().damping_loss() > 0.0);
}
