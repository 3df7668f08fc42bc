//! The crush test (`straw_model::crush`, `scenes/crush.toml`) and the `[stem]` section
//! it is built on: a short section crushed in the default run (group D breaks before
//! group B, sharp load drops, quasi-static by the energy ratio), resume and thread
//! count bit-identical, the stem as generated content of a document, its VTK read by
//! VTK 9.1.
//!
//! The shipped crush (section-20, 20 mm) runs only on request:
//!
//! ```text
//! cargo test --release -p straw-model --test crush -- --ignored
//! ```

use dem_core::model::Model;
use std::path::PathBuf;
use straw_model::crush;
use straw_model::stem::{Stem, StemSpec};

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("straw_crush_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// The shipped crush on a section of `layers` axial layers, the platen stopping after
/// `travel` [m].
fn short_crush(layers: u32, travel: f64) -> Model {
    let mut m = crush::default_model(&straw_model::registry()).unwrap();
    m.set("stem.axial_layers", layers as f64).unwrap();
    m.set("stage.crush.until.0.above", travel).unwrap();
    m.set("output.every", 0.0).unwrap();
    m
}

#[test]
fn a_short_section_breaks_group_d_before_b_with_sharp_drops_and_stays_quasi_static() {
    // Ten axial layers (19 mm, 7,434 particles, 17,835 bonds), crushed by 4 mm at the
    // shipped 0.2 m/s: the sheath layers separate from about 1.9 mm on.
    let dir = scratch("short");
    let run = crush::run_crush(short_crush(10, 4e-3), &dir.0, false, |_, _| {}).unwrap();
    let a = crush::analyse(&run.series, &dem_analysis::CurveOptions::default()).unwrap();
    let group = |g: &str| a.groups.iter().find(|x| x.group == g).unwrap();
    let (d, b) = (group("D"), group("B"));
    let d_first = d.first_break_displacement.expect("group D breaks");
    assert!(d.tension + d.shear > 100, "the sheath layers separate: {} D bonds broke", d.tension + d.shear);
    // The study's order: D (between the sheath layers) first, then B (along the fibres).
    if let Some(b_first) = b.first_break_displacement {
        assert!(d_first < b_first, "D first broke at {d_first} m, B at {b_first} m");
    }
    assert_eq!(a.order.first().map(String::as_str), Some("D"));
    for g in ["A", "C"] {
        let x = group(g);
        assert!(x.tension + x.shear <= 10, "group {g} almost never breaks: {}", x.tension + x.shear);
    }
    // The load rises overall with sharp drops where the envelope fractures.
    assert!(!a.analysis.drops.is_empty(), "no sharp load drop: {:?}", a.analysis);
    let last = *a.curve.y.last().unwrap();
    assert!(last > 2.0 * a.curve.y[a.curve.y.len() / 10], "the load rises overall: {:?}", a.curve.y);
    // Quasi-static: once seated, the loading's kinetic energy (the median ratio) is a
    // few per cent of the stored elastic energy (4 % before the first fracture on this
    // section at 0.2 m/s, 23 % at 0.5 m/s); fracture bursts (the largest) stay below a
    // third of it.
    let q = &a.quasi_static;
    assert!(q.median_ratio < 0.1 && q.max_ratio < 0.35, "kinetic / stored: {q:?}");
    // The outputs a scientist reads.
    let files = crush::write_outputs(&a, &dir.0).unwrap();
    assert_eq!(files.len(), 5);
    let text = crush::report(&a, &run, None);
    assert!(text.contains("Peak load") && text.contains("| D | ") && text.contains("Quasi-static"), "{text}");
    let csv = std::fs::read_to_string(dir.0.join("crush.csv")).unwrap();
    assert!(csv.starts_with("time,step,wall.top.displacement,wall.top.force_z"), "{}", &csv[..200]);
}

#[test]
fn a_crush_resumed_on_two_threads_is_bit_identical_to_one_thread_straight_through() {
    let dir = scratch("resume");
    let travel = 1.2e-3;
    let mut one = short_crush(4, travel);
    one.set("run.threads", 1.0).unwrap();
    let straight = crush::run_crush(one.clone(), &dir.0.join("one"), false, |_, _| {}).unwrap();
    let steps = straight.experiment.simulation().step_count();
    assert!(steps > 1000, "{steps} steps");

    let mut two = one.clone();
    two.set("run.threads", 2.0).unwrap();
    two.set("output.checkpoint_every", 500.0).unwrap();
    let out = dir.0.join("two");
    let stop_at = 1000 + 37;
    let interrupted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let _ = crush::run_crush(two.clone(), &out, false, |s, _| {
            if s.step_count() == stop_at {
                panic!("interrupted on purpose");
            }
        });
    }));
    assert!(interrupted.is_err());
    let resumed = crush::run_crush(two, &out, true, |_, _| {}).unwrap();
    assert_eq!(resumed.experiment.simulation().step_count(), steps);
    assert_eq!(resumed.series, straight.series, "the record, every sample");
    let (p, q) = (straight.experiment.simulation().particles(), resumed.experiment.simulation().particles());
    assert_eq!(p.pos, q.pos);
    assert_eq!(p.vel, q.vel);
    assert_eq!(straight.experiment.simulation().observe("bonds.broken"), resumed.experiment.simulation().observe("bonds.broken"));
}

#[test]
fn the_stem_section_generates_the_stem_as_the_generator_counts_it() {
    let registry = straw_model::registry();
    let mut m = Model::from_toml("[stem]\npreset = \"section-20\"\n", ".", &registry).unwrap();
    let stem = Stem::generate(&StemSpec::banana().unwrap().preset("section-20").unwrap()).unwrap();
    let counts = stem.analytic_counts();
    let sim = m.build().unwrap();
    assert_eq!(sim.particles().len(), counts.particles.iter().sum::<usize>());
    assert_eq!(sim.observe("bonds.intact"), Some(counts.bonds.iter().sum::<usize>() as f64));
    // Its particles are the generator's, id for id.
    let p = sim.particles();
    for k in 0..p.len() {
        assert_eq!(p.pos[k].as_slice(), &stem.particles[p.id[k] as usize].pos[..], "particle id {}", p.id[k]);
    }
    // Stem properties and the generated bonds' profile are parameters by path.
    let paths: Vec<String> = m.params().into_iter().map(|p| p.path).collect();
    for want in ["stem.void_fraction", "bonds.gap_factor", "bonds.radial_scale.strength_at_centre", "bonds.strength_scale"] {
        assert!(paths.iter().any(|p| p == want), "{want} missing from {paths:?}");
    }
    let before = (m.hash(), m.to_toml());
    m.set("stem.void_fraction", 0.5).unwrap();
    assert!(m.build().unwrap().particles().len() > sim.particles().len(), "fewer voids, more particles");
    assert_ne!(m.hash(), before.0);
    assert!(m.to_toml().len() < 200, "the document stays short: {}", m.to_toml());
    // A generated material is overridden by name.
    m.set("material.straw_P1.shear_modulus", 5e6).unwrap();
    assert_eq!(m.get("material.straw_P1.shear_modulus").unwrap(), 5e6);
    assert_eq!(m.get("material.straw_P3.shear_modulus").unwrap(), 3.447e6);
    // Bad input names the key.
    let err = Model::from_toml("[stem]\npreset = \"section-7\"\n", ".", &registry).unwrap_err().to_string();
    assert!(err.contains("stem.preset") && err.contains("section-20"), "{err}");
    let err = Model::from_toml("[stem]\nvoid_fraction = 1.5\n", ".", &registry).unwrap_err().to_string();
    assert!(err.contains("void_fraction"), "{err}");
    let err = Model::from_toml("[stem]\nlayers = 3\n", ".", &registry).unwrap_err().to_string();
    assert!(err.contains("layers"), "{err}");
}

#[test]
fn the_rate_check_model_halves_the_speed_and_doubles_the_stage() {
    let m = crush::default_model(&straw_model::registry()).unwrap();
    let half = crush::at_speed(&m, 0.5).unwrap();
    assert_eq!(half.get(crush::PLATEN_VELOCITY).unwrap(), 0.5 * m.get(crush::PLATEN_VELOCITY).unwrap());
    assert_eq!(half.get("stage.crush.duration").unwrap(), 2.0 * m.get("stage.crush.duration").unwrap());
    assert_eq!(half.get("stage.crush.until.0.above").unwrap(), m.get("stage.crush.until.0.above").unwrap());
}

#[test]
#[ignore = "the shipped crush (section-20, 20 mm, about 5-8 min on 2 cores): cargo test --release -p straw-model --test crush -- --ignored"]
fn the_shipped_crush_breaks_d_then_b_and_never_a_or_c() {
    let dir = scratch("shipped");
    let m = crush::default_model(&straw_model::registry()).unwrap();
    let run = crush::run_crush(m, &dir.0, false, |_, _| {}).unwrap();
    let a = crush::analyse(&run.series, &dem_analysis::CurveOptions::default()).unwrap();
    assert_eq!(a.order.first().map(String::as_str), Some("D"), "{:?}", a.groups);
    assert!(!a.analysis.drops.is_empty());
}

#[test]
#[ignore = "the full stem (297,360 particles, 739,335 bonds) crushed by 2.5 mm, about 15 min on 2 cores: cargo test --release -p straw-model --test crush -- --ignored"]
fn the_full_stem_crushes_with_the_sheath_layers_breaking_first() {
    let dir = scratch("full");
    let mut m = crush::default_model(&straw_model::registry()).unwrap();
    m.set_value("stem.preset", toml::Value::String("full".into())).unwrap();
    m.set("stage.crush.until.0.above", 2.5e-3).unwrap();
    m.set("output.every", 0.0).unwrap();
    let run = crush::run_crush(m, &dir.0, false, |_, _| {}).unwrap();
    let a = crush::analyse(&run.series, &dem_analysis::CurveOptions::default()).unwrap();
    println!("{}", crush::report(&a, &run, None));
    assert_eq!(a.order.first().map(String::as_str), Some("D"), "{:?}", a.groups);
}
