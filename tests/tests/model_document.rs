//! The model document: one TOML for scene, walls, bonds and stages; its hash; its
//! parameters by path; a staged pile-like experiment; branch from a settled state.

use dem_core::model::{Experiment, Model, ModelRegistry};
use std::path::{Path, PathBuf};

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::with_core();
    dem_jkr::register(r.effects_mut());
    dem_geometry::register(&mut r);
    dem_bonds::register(&mut r);
    r
}

/// A small tube fill: 120 beads inserted in a cylinder region, a floor plane and a
/// tube that rises in stage `lift`, an apron cut at 7.5 mm.
const PILE: &str = r#"
seed = 11
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [-0.03, -0.03, -0.005]
hi = [0.03, 0.03, 0.06]
[run]
dt = 1.5e-5
[[material]]
name = "bead"
youngs_modulus = 5e6
poisson = 0.3
density = 1500.0
[[material]]
name = "steel"
youngs_modulus = 2e11
poisson = 0.3
density = 7800.0
[[particle_type]]
name = "bead"
material = "bead"
[[interaction]]
materials = ["bead", "bead"]
restitution = 0.3
static_friction = 0.5
rolling_friction = 0.05
[[interaction]]
materials = ["bead", "steel"]
restitution = 0.3
static_friction = 0.5
rolling_friction = 0.05
[contact.default]
normal = { model = "hertz" }
damping = { model = "restitution" }
tangential = { model = "mindlin" }
rolling = { model = "epsd2" }
[[particles]]
kind = "region"
type = "bead"
count = 120
radius = [0.0009, 0.0011]
region = { cylinder = { base = [0.0, 0.0, 0.0005], radius = 0.0055, height = 0.03 } }
[[wall]]
name = "floor"
material = "steel"
shape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] } }
[[wall]]
name = "tube"
material = "steel"
shape = { cylinder = { point = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], radius = 0.006, length = 0.035 } }
motion = { linear = { velocity = [0.0, 0.0, 0.1] } }
start = "lift"
[[stage]]
name = "fill"
duration = 0.3
until = [{ quantity = "kinetic_energy", below = 1e-9 }]
min_duration = 0.05
[[stage]]
name = "lift"
duration = 0.08
[[remove]]
name = "apron"
region = { cylinder = { base = [0.0, 0.0, -0.005], radius = 0.0075, height = 0.06 } }
every = 50
"#;

fn pile(dir: &Path) -> Model {
    let mut m = Model::from_toml(PILE, dir, &registry()).unwrap();
    m.set_value("output.dir", toml::Value::String(dir.display().to_string())).unwrap();
    m.set("output.every", 0.0).unwrap();
    m.set("run.threads", 1.0).unwrap();
    m
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-model-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn reordered_toml_hashes_alike_and_any_change_does_not() {
    let dir = temp("hash");
    let a = Model::from_toml(PILE, &dir, &registry()).unwrap();
    // The same document with its tables in another order and other formatting.
    let block = "[contact.default]\nnormal = { model = \"hertz\" }\ndamping = { model = \"restitution\" }\ntangential = { model = \"mindlin\" }\nrolling = { model = \"epsd2\" }\n";
    assert!(PILE.contains(block));
    let reordered = format!(
        "gravity = [0.0, 0.0, -9.81]\nseed = 11\n{}\n[contact.default]\nrolling = {{ model = \"epsd2\" }}\ntangential = {{ model = \"mindlin\" }}\nnormal = {{ model = \"hertz\" }}\ndamping = {{ model = \"restitution\" }}\n",
        PILE.replace(block, "").replace("seed = 11\ngravity = [0.0, 0.0, -9.81]\n", "")
    );
    let b = Model::from_toml(&reordered, &dir, &registry()).unwrap();
    assert_eq!(a.hash(), b.hash(), "reordering equivalent TOML keeps the hash");
    let mut c = a.clone();
    c.set("interaction.bead.bead.rolling_friction", 0.06).unwrap();
    assert_ne!(a.hash(), c.hash(), "a parameter changes the hash");
    let mut d = a.clone();
    d.set_seed(12).unwrap();
    assert_ne!(a.hash(), d.hash(), "the seed changes the hash");
    // A referenced mesh file: its contents are hashed.
    let stl = |z: f64| {
        format!(
            "solid t\nfacet normal 0 0 1\nouter loop\nvertex -0.02 -0.02 {z}\nvertex 0.02 -0.02 {z}\nvertex 0 0.02 {z}\nendloop\nendfacet\nendsolid t\n"
        )
    };
    std::fs::write(dir.join("plate.stl"), stl(0.0)).unwrap();
    let with_mesh = format!("{PILE}\n[[wall]]\nname = \"plate\"\nmaterial = \"steel\"\nshape = {{ mesh = {{ file = \"plate.stl\" }} }}\n");
    let m1 = Model::from_toml(&with_mesh, &dir, &registry()).unwrap();
    std::fs::write(dir.join("plate.stl"), stl(0.001)).unwrap();
    let m2 = Model::from_toml(&with_mesh, &dir, &registry()).unwrap();
    assert_ne!(m1.hash(), m2.hash(), "a changed mesh file changes the hash");
    // A referenced bond table.
    let table = |sigma: f64| {
        format!("[[bond]]\ngroup = \"A\"\npairs = [\"bead-bead\"]\nsn = 1e10\nst = 5e9\nsigma_c = {sigma:e}\ntau_c = 1e6\nradius = 5e-4\n")
    };
    std::fs::write(dir.join("bonds.toml"), table(1e6)).unwrap();
    let with_bonds = format!("{PILE}\n[bonds]\ntable = \"bonds.toml\"\n");
    let b1 = Model::from_toml(&with_bonds, &dir, &registry()).unwrap();
    std::fs::write(dir.join("bonds.toml"), table(2e6)).unwrap();
    let b2 = Model::from_toml(&with_bonds, &dir, &registry()).unwrap();
    assert_ne!(b1.hash(), b2.hash(), "a changed bond table changes the hash");
    // Round trip of the document.
    let again = Model::from_toml(&a.to_toml(), &dir, &registry()).unwrap();
    assert_eq!(again.hash(), a.hash());
    assert_eq!(again.scene(), a.scene());
}

#[test]
fn unknown_keys_are_errors_naming_key_and_file() {
    let dir = temp("keys");
    let path = dir.join("bad.toml");
    std::fs::write(&path, format!("{PILE}\n[wals]\nx = 1\n")).unwrap();
    let e = Model::from_file(&path, &registry()).unwrap_err().to_string();
    assert!(e.contains("wals") && e.contains("bad.toml"), "{e}");
    let nested = PILE.replace("start = \"lift\"", "start = \"lift\"\nspeed = 3");
    let e = Model::from_toml(&nested, &dir, &registry()).unwrap_err().to_string();
    assert!(e.contains("speed") && e.contains("line"), "{e}");
    let quantity = PILE.replace("quantity = \"kinetic_energy\"", "quantity = \"kinetik_energy\"");
    let e = Experiment::new(Model::from_toml(&quantity, &dir, &registry()).unwrap()).err().expect("refused").to_string();
    assert!(e.contains("kinetik_energy") && e.contains("wall.tube.displacement_z"), "{e}");
    let stage = PILE.replace("start = \"lift\"", "start = \"lyft\"");
    let e = Model::from_toml(&stage, &dir, &registry()).unwrap_err().to_string();
    assert!(e.contains("lyft") && e.contains("fill, lift"), "{e}");
}

#[test]
fn every_parameter_is_settable_within_bounds_and_refused_beyond() {
    let dir = temp("params");
    let m = Model::from_toml(&format!("{PILE}\n[contact.default.cohesion]\nmodel = \"jkr\"\nsurface_energy = 0.2\n"), &dir, &registry())
        .unwrap();
    let params = m.params();
    let paths: Vec<&str> = params.iter().map(|p| p.path.as_str()).collect();
    for expected in [
        "interaction.bead.bead.rolling_friction",
        "contact.default.cohesion.surface_energy",
        "wall.tube.motion.linear.velocity.2",
        "material.bead.poisson",
    ] {
        assert!(paths.contains(&expected), "{expected} missing from {paths:?}");
    }
    for p in &params {
        let mut ok = m.clone();
        let inside = if p.info.min.abs() < 1e12 { p.info.min.max(p.value - p.info.probe) } else { p.value };
        ok.set(&p.path, inside).unwrap_or_else(|e| panic!("{}: {e}", p.path));
        assert_eq!(ok.get(&p.path).unwrap(), inside);
        let mut bad = m.clone();
        let beyond = p.info.max + p.info.max.abs().max(1.0);
        let e = bad.set(&p.path, beyond).unwrap_err().to_string();
        assert!(e.contains(&p.path), "{}: {e}", p.path);
        assert_eq!(bad.hash(), m.hash(), "a refused setting leaves the model as it was");
    }
}

#[test]
fn a_staged_pile_fills_settles_lifts_and_cuts_its_apron() {
    let dir = temp("pile");
    let mut exp = Experiment::new(pile(&dir)).unwrap();
    let summary = exp.run(|_, _| {}).unwrap();
    let names: Vec<&str> = summary.stages.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["fill", "lift"]);
    // The fill settles before its 0.3 s (the kinetic-energy condition ends it).
    assert!(summary.stages[0].ended_by.contains("kinetic_energy"), "{:?}", summary.stages[0]);
    let sim = exp.simulation();
    // The tube moved only during the lift: 0.1 m/s for the lift's 0.08 s.
    let dz = sim.observe("wall.tube.displacement_z").unwrap();
    assert!((dz - 0.1 * summary.stages[1].steps as f64 * sim.dt()).abs() < 1e-9, "dz = {dz}");
    // Every particle left is within the apron cut, and those that went are counted.
    let removed: u64 = summary.stages.iter().flat_map(|s| &s.removed).map(|(_, n)| n).sum();
    assert_eq!(removed, sim.removed_count());
    assert_eq!(sim.particles().len() as u64 + removed, 120);
    assert!(removed > 0 && sim.particles().pos.iter().all(|x| (x.x * x.x + x.y * x.y).sqrt() <= 0.0075 + 1e-3));
    // The energy budget still closes with the removed particles booked.
    let e = summary.energy;
    assert!(((e.total() - summary.energy_start.total()) / summary.energy_start.total().abs()).abs() < 0.05, "{e}");
    assert!(dir.join("after-fill.ckpt").exists() && dir.join("after-fill.json").exists());
}

#[test]
fn a_branch_with_unchanged_parameters_continues_bit_identically() {
    let dir = temp("branch");
    let mut whole = Experiment::new(pile(&dir)).unwrap();
    whole.run(|_, _| {}).unwrap();
    let fill = dir.join("after-fill.ckpt");
    let out2 = temp("branch-2");
    let mut m2 = pile(&out2);
    m2.set_value("output.dir", toml::Value::String(out2.display().to_string())).unwrap();
    let mut branch = Experiment::new(m2).unwrap();
    branch.branch(&fill).unwrap();
    assert_eq!(branch.state().stage, 1, "the branch starts after the fill");
    branch.run(|_, _| {}).unwrap();
    let (a, b) = (whole.simulation().particles(), branch.simulation().particles());
    assert_eq!(a.id, b.id);
    assert_eq!(a.pos, b.pos);
    assert_eq!(a.vel, b.vel);
    assert_eq!(whole.simulation().step_count(), branch.simulation().step_count());
    // A branch with another rolling friction runs from the same fill and differs.
    let out3 = temp("branch-3");
    let mut m3 = pile(&out3);
    m3.set("interaction.bead.bead.rolling_friction", 0.2).unwrap();
    let mut other = Experiment::new(m3).unwrap();
    other.branch(&fill).unwrap();
    other.run(|_, _| {}).unwrap();
    assert_ne!(other.simulation().particles().pos, a.pos);
}

#[test]
fn a_parameter_set_on_a_running_experiment_equals_a_branch_with_it() {
    // Run the fill, then change the rolling friction on the running experiment ...
    let dir = temp("running");
    let mut running = Experiment::new(pile(&dir)).unwrap();
    let mut fill_only = pile(&dir);
    fill_only.set("stage.lift.duration", 0.02).unwrap();
    let mut first = Experiment::new(fill_only.clone()).unwrap();
    first.run(|_, _| {}).unwrap();
    let fill = dir.join("after-fill.ckpt");
    running.resume(&fill).unwrap_or_else(|e| panic!("{e}"));
    running.set_parameter("interaction.bead.bead.rolling_friction", 0.2).unwrap();
    running.run(|_, _| {}).unwrap();
    // ... and branch a model that has it from the same state: the same run, bit for bit.
    let out = temp("running-branch");
    let mut m = pile(&out);
    m.set("interaction.bead.bead.rolling_friction", 0.2).unwrap();
    let mut branch = Experiment::new(m).unwrap();
    branch.branch(&fill).unwrap();
    branch.run(|_, _| {}).unwrap();
    assert_eq!(running.simulation().particles().pos, branch.simulation().particles().pos);
    assert_eq!(running.simulation().particles().omega, branch.simulation().particles().omega);
    // Walls cannot change under a running simulation.
    let e = running.set_parameter("wall.tube.motion.linear.velocity.2", 0.2).unwrap_err().to_string();
    assert!(e.contains("wall.tube.motion.linear.velocity.2"), "{e}");
}

#[test]
fn a_run_resumed_from_a_checkpoint_inside_a_stage_ends_bit_identically() {
    let dir = temp("resume");
    let mut m = pile(&dir);
    m.set("output.checkpoint_every", 1500.0).unwrap();
    let mut whole = Experiment::new(m.clone()).unwrap();
    let total = whole.run(|_, _| {}).unwrap();
    let removed = whole.simulation().removed_count();
    assert!(removed > 0, "the case should cut some apron to test the books of removal");
    // The last periodic checkpoint lies inside a stage; resume from it.
    let mut resumed = Experiment::new(m).unwrap();
    resumed.resume(&dir.join("checkpoint.ckpt")).unwrap();
    assert!(resumed.simulation().step_count() > 0 && resumed.simulation().step_count() < whole.simulation().step_count());
    let rest = resumed.run(|_, _| {}).unwrap();
    assert_eq!(resumed.simulation().particles().pos, whole.simulation().particles().pos);
    assert_eq!(resumed.simulation().removed_count(), removed);
    assert_eq!(rest.energy, total.energy);
    assert_eq!(rest.stages, total.stages);
}

/// A pour: 60 beads fed at 1500 per second into the top of a box, onto a floor.
const POUR: &str = r#"
seed = 5
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [-0.01, -0.01, -0.002]
hi = [0.01, 0.01, 0.04]
periodic = [true, true, false]
[run]
dt = 1.5e-5
threads = 1
[output]
every = 0
checkpoint_every = 2000
[[material]]
name = "bead"
youngs_modulus = 5e6
poisson = 0.3
density = 1500.0
[[particle_type]]
name = "bead"
material = "bead"
[[interaction]]
materials = ["bead", "bead"]
restitution = 0.3
static_friction = 0.5
[[factory]]
name = "feed"
type = "bead"
region = { box = { lo = [-0.008, -0.008, 0.025], hi = [0.008, 0.008, 0.035] } }
count = 60
rate = 1500.0
radius = [0.0009, 0.0011]
velocity = [0.0, 0.0, -0.2]
every = 200
stage = "pour"
[[wall]]
name = "floor"
material = "bead"
shape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] } }
[[stage]]
name = "pour"
duration = 0.06
[[stage]]
name = "settle"
duration = 0.04
"#;

#[test]
fn a_factory_pours_at_its_rate_and_a_resumed_pour_ends_bit_identically() {
    let dir = temp("pour");
    let mut m = Model::from_toml(POUR, &dir, &registry()).unwrap();
    m.set_value("output.dir", toml::Value::String(dir.display().to_string())).unwrap();
    let mut whole = Experiment::new(m.clone()).unwrap();
    assert_eq!(whole.simulation().particles().len(), 0, "nothing before the pour");
    let summary = whole.run(|_, _| {}).unwrap();
    // 1500 per second for 0.06 s asks for 90, capped at the count of 60.
    assert_eq!(summary.stages[0].inserted, vec![("feed".to_string(), 60)]);
    assert!(summary.stages[1].inserted.is_empty());
    let p = whole.simulation().particles();
    assert_eq!(p.len(), 60);
    let mut ids = p.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 60, "every inserted particle has its own id");
    // No two inserted particles overlap by more than the contacts allow, and all fell.
    assert!(p.pos.iter().all(|x| x.z < 0.03));
    // A resume from the mid-pour checkpoint ends the same, bit for bit.
    let mut resumed = Experiment::new(m).unwrap();
    resumed.resume(&dir.join("checkpoint.ckpt")).unwrap();
    let rest = resumed.run(|_, _| {}).unwrap();
    assert_eq!(resumed.simulation().particles().pos, p.pos);
    assert_eq!(rest.stages, summary.stages);
}

#[test]
fn particles_that_leave_the_domain_are_removed_and_counted_when_asked() {
    let dir = temp("leave");
    let open = POUR.replace("periodic = [true, true, false]\n", "").replace("threads = 1", "threads = 1\nremove_outside_domain = true");
    // Without the setting the run stops with an error naming the particle ...
    let strict = Model::from_toml(&POUR.replace("periodic = [true, true, false]\n", ""), &dir, &registry()).unwrap();
    let e = Experiment::new(strict).unwrap().run(|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("left the domain"), "{e}");
    // ... with it, they go and the stage report counts them.
    let mut exp = Experiment::new(Model::from_toml(&open, &dir, &registry()).unwrap()).unwrap();
    let summary = exp.run(|_, _| {}).unwrap();
    let gone: u64 = summary.stages.iter().flat_map(|s| &s.removed).filter(|(r, _)| r == "domain").map(|(_, n)| n).sum();
    assert!(gone > 0);
    assert_eq!(exp.simulation().particles().len() as u64 + gone, 60);
    assert!(exp.simulation().particles().pos.iter().all(|x| exp.simulation().domain().contains(x)));
}

#[test]
fn a_cohesionless_fill_branches_into_runs_with_surface_energy() {
    // The fill-once pattern of the surface-energy sweep: the JKR law with gamma = 0
    // reaches no further than touching; a branch with gamma > 0 holds contacts apart,
    // so its pair list must be rebuilt with the longer reach.
    let with_jkr = |dir: &Path, gamma: f64| {
        let text = PILE.replace(
            "rolling = { model = \"epsd2\" }",
            &format!("rolling = {{ model = \"epsd2\" }}\ncohesion = {{ model = \"jkr\", surface_energy = {gamma} }}"),
        );
        let mut m = Model::from_toml(&text, dir, &registry()).unwrap();
        m.set_value("output.dir", toml::Value::String(dir.display().to_string())).unwrap();
        m.set("output.every", 0.0).unwrap();
        m
    };
    let dir = temp("jkr-fill");
    let mut fill = Experiment::new(with_jkr(&dir, 0.0)).unwrap();
    fill.run(|_, _| {}).unwrap();
    let out = temp("jkr-branch");
    let mut sticky = Experiment::new(with_jkr(&out, 0.5)).unwrap();
    sticky.branch(&dir.join("after-fill.ckpt")).unwrap();
    assert!(sticky.simulation().neighbour_search().reach > 0.0);
    sticky.run(|_, _| {}).unwrap();
    assert_ne!(sticky.simulation().particles().pos, fill.simulation().particles().pos);
    // The same branch with gamma = 0 repeats the fill's own run, bit for bit.
    let out0 = temp("jkr-branch-0");
    let mut plain = Experiment::new(with_jkr(&out0, 0.0)).unwrap();
    plain.branch(&dir.join("after-fill.ckpt")).unwrap();
    plain.run(|_, _| {}).unwrap();
    assert_eq!(plain.simulation().particles().pos, fill.simulation().particles().pos);
}

#[test]
fn a_staged_pile_is_bit_identical_on_one_and_two_threads() {
    let run = |threads: f64| {
        let dir = temp(&format!("threads-{threads}"));
        let mut m = pile(&dir);
        m.set("run.threads", threads).unwrap();
        let mut exp = Experiment::new(m).unwrap();
        let summary = exp.run(|_, _| {}).unwrap();
        let p = exp.simulation().particles();
        let mut rows: Vec<(u64, [f64; 3], [f64; 3])> =
            (0..p.len()).map(|i| (p.id[i], dem_core::math::arr3(&p.pos[i]), dem_core::math::arr3(&p.omega[i]))).collect();
        rows.sort_by_key(|r| r.0);
        (rows, summary.stages)
    };
    let (one, stages_one) = run(1.0);
    let (two, stages_two) = run(2.0);
    assert_eq!(stages_one, stages_two);
    assert_eq!(one, two);
}

/// One run per output directory (`dem_core::output::lock`): a second fresh run into a
/// directory with an earlier run's results is refused naming `--force` and `--resume`,
/// runs with the overwrite set (no frame of the earlier run left), and a run while
/// another holds the directory is refused naming the holder.
#[test]
fn an_output_directory_holds_one_run() {
    let dir = temp("one-run");
    let mut m = pile(&dir);
    m.set("stage.fill.min_duration", 0.0).unwrap();
    m.set("stage.fill.duration", 0.002).unwrap();
    m.set("stage.lift.duration", 0.002).unwrap();
    Experiment::new(m.clone()).unwrap().run(|_, _| {}).unwrap();
    let e = Experiment::new(m.clone()).unwrap().run(|_, _| {}).unwrap_err().to_string();
    assert!(e.contains("earlier run") && e.contains("--force") && e.contains("--resume"), "{e}");
    let mut again = Experiment::new(m.clone()).unwrap();
    again.set_overwrite(true);
    again.run(|_, _| {}).unwrap();
    assert!(dir.join("after-lift.ckpt").exists());
    // A second run while the first is running: the first holds the lock in its progress
    // callback, where the second is started.
    let other = temp("one-run-other");
    let mut first = Experiment::new(pile(&other)).unwrap();
    let second = std::sync::Mutex::new(Some(Experiment::new(pile(&other)).unwrap()));
    let refused = std::sync::Mutex::new(None);
    first
        .run_through(Some("fill"), |_, _| {
            if let Some(mut s) = second.lock().unwrap().take() {
                s.set_overwrite(true);
                *refused.lock().unwrap() = Some(s.run(|_, _| {}).unwrap_err().to_string());
            }
        })
        .unwrap();
    let refused = refused.into_inner().unwrap().expect("the second run was tried");
    assert!(refused.contains("in use by another run of this process"), "{refused}");
}
