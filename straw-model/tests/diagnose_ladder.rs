//! The diagnosis ladder on the tiny pile (`scenes/pile-diag.toml`, 400 grains, about 2 s
//! of one core per run): synthetic measurements with a hidden effect (other packing
//! seeds, a 0.9 time step, +-1 degree and 0.2 mm of instrument noise), a diagnosis with
//! the shipped candidates, then a calibration of the winner with the real model.
//!
//! Each case asserts what the design asks: the true effect ranks first (or nothing is
//! claimed in the null case), the calibrated parameter's interval holds the truth, and
//! the error after calibration is within 1.5 times the noise floor (whitened RMS <= 1.5).
//! The runs of one test share a cache in a temporary directory.

use std::path::{Path, PathBuf};

use dem_core::model::Model;
use straw_model::diagnose::{CalibrateSettings, CandidateLibrary, DiagnoseSettings, calibrate_pile, diagnose_pile};
use straw_model::synth::{SynthSettings, synth_pile};

fn fixture() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/pile-diag.toml");
    Model::from_file(&path, &straw_model::registry()).unwrap()
}

fn cache(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("straw-ladder-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn settings(model: &Model, cache: &Path) -> DiagnoseSettings {
    DiagnoseSettings { seeds: vec![1, 2, 3, 4], jobs: 2, cache_dir: Some(cache.to_path_buf()), ..DiagnoseSettings::for_model(model) }
}

fn quiet(_: &str) {}

/// Synthetic measurements, diagnosis, and (when a path is hidden) calibration of the
/// winner, on the fixture with `base` set (in the fitted model and the truth alike).
fn ladder(name: &str, base: &[(&str, f64)], hidden: &[(&str, f64)], expect: Option<&str>) {
    let started = std::time::Instant::now();
    let mut model = fixture();
    for (p, v) in base {
        model.set(p, *v).unwrap();
    }
    let dir = cache(name);
    let synth = SynthSettings {
        hidden: hidden.iter().map(|(p, v)| (p.to_string(), *v)).collect(),
        jobs: 2,
        cache_dir: Some(dir.clone()),
        ..SynthSettings::for_model(&model)
    };
    let (measured, _) = synth_pile(&model, &synth, &quiet).unwrap();
    let settings = settings(&model, &dir);
    let library = CandidateLibrary::shipped();
    let candidates = library.select(&[]).unwrap();
    let outcome = diagnose_pile(&model, &measured, &candidates, &settings, &quiet).unwrap();
    let d = outcome.diagnosis.as_ref().unwrap();
    let summary = outcome.summary();
    eprintln!("{name}:\n{summary}");
    let Some(expect) = expect else {
        assert!(d.claimed().is_empty(), "the null case claims an effect:\n{summary}");
        assert!(d.selection.is_empty(), "{summary}");
        eprintln!("{name}: {:.0} s", started.elapsed().as_secs_f64());
        return;
    };
    assert_eq!(d.ranking[0].name, expect, "the true effect does not rank first:\n{summary}");
    assert!(d.ranking[0].claimed, "{summary}");
    // Calibrate the winner with the real model, from the diagnosis's estimate.
    let effect = library.get(expect).unwrap().clone();
    let truth = hidden.iter().find(|(p, _)| *p == effect.path).unwrap().1;
    let cal = CalibrateSettings { start: Some(vec![d.ranking[0].value_after]), ..CalibrateSettings::from_diagnose(&settings) };
    let c = calibrate_pile(&model, &measured, &[effect], &cal, &quiet).unwrap();
    let cs = c.summary();
    eprintln!("{cs}");
    let e = &c.effects[0];
    assert!(e.interval.0 <= truth && truth <= e.interval.1, "the calibrated interval misses the truth {truth}:\n{cs}");
    assert!(c.after.rms_z() <= 1.5, "the error after calibration is above 1.5 times the noise floor:\n{cs}");
    assert!(c.after.chi2 < c.before.chi2, "{cs}");
    // A repeated diagnosis re-runs nothing.
    let again = diagnose_pile(&model, &measured, &candidates, &settings, &quiet).unwrap();
    assert_eq!(again.runs_done, 0);
    assert_eq!(again.diagnosis.as_ref().unwrap().ranking[0].name, expect);
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{name}: {:.0} s", started.elapsed().as_secs_f64());
}

#[test]
fn null_case_claims_nothing() {
    ladder("null", &[], &[], None);
}

#[test]
fn hidden_jkr_cohesion_ranks_first_and_calibrates() {
    ladder("jkr", &[], &[(straw_model::pile::SURFACE_ENERGY, 0.005)], Some("jkr"));
}

/// From rolling friction 0.2 to a hidden 0.45 (from the fixture's 0.35 to 0.45 the
/// pile changes by less than the seed noise of four seeds: chi2 16.9 over 13 points).
#[test]
fn hidden_rolling_resistance_ranks_first_and_calibrates() {
    const ROLLING: &str = "interaction.straw.straw.rolling_friction";
    ladder("rolling", &[(ROLLING, 0.2)], &[(ROLLING, 0.45)], Some("rolling"));
}
