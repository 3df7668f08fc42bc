//! The diagnosis ladder on the crush (`scenes/crush-diag.toml`: a 2-layer section of
//! the stem, 1,722 particles and 3,785 bonds, crushed by 2.4 mm at 0.5 m/s; a few
//! seconds of one core per run): synthetic measurements with a hidden effect (other
//! seeds of the bonds' strength spread, a 0.9 time step, load-cell noise and offset,
//! displacement noise), a diagnosis with the shipped candidates and
//! `bonds.strength_scale` as a re-tunable baseline parameter (so that the gradient is
//! not mistaken for weaker bonds everywhere), then a calibration of the winner with the
//! real model.
//!
//! Cases, as the design asks: the null case claims nothing; a hidden radial gradient
//! of bond strength (0.6 on the axis, 1 at the surface) ranks `radial` first and claims
//! it, and its calibration holds the truth in its interval, ends within 1.5 times the
//! noise floor (whitened RMS) and lowers chi2. Both cases share one run cache (the
//! diagnosis runs the same plan on both), so the file runs as one test.

use std::path::PathBuf;

use dem_core::model::Model;
use straw_model::diagnose::{CalibrateSettings, CandidateLibrary, DiagnoseSettings, RADIAL_STRENGTH, calibrate_model, diagnose_model};
use straw_model::synth::{SynthSettings, synth_model};

fn fixture() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/crush-diag.toml");
    Model::from_file(&path, &straw_model::registry()).unwrap()
}

fn quiet(_: &str) {}

#[test]
fn crush_ladder_null_claims_nothing_and_a_hidden_radial_gradient_ranks_first_and_calibrates() {
    let started = std::time::Instant::now();
    let model = fixture();
    let cache = std::env::temp_dir().join(format!("straw-crush-ladder-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cache);
    let settings = DiagnoseSettings {
        seeds: vec![1, 2, 3],
        jobs: 2,
        cache_dir: Some(cache.clone()),
        baseline_params: vec!["bonds.strength_scale".into()],
        // Downwards: no bond breaks in the baseline crush, so stronger bonds change
        // nothing; weaker ones break earlier everywhere (the confounder to beat).
        // The gradient probed by 0.4 (the axis's bonds at 0.6): at the shipped 0.2 its
        // signature is within the seed noise of three crushes (signature z 0.5), and a
        // diagnosis claims only an effect whose probe moved the observables beyond it.
        probes: vec![("bonds.strength_scale".into(), -0.1), ("radial".into(), 0.4)],
        ..DiagnoseSettings::for_model(&model)
    };
    let library = CandidateLibrary::shipped();
    let candidates = library.select(&[]).unwrap();
    let synth = |hidden: &[(&str, f64)]| {
        let s = SynthSettings {
            hidden: hidden.iter().map(|(p, v)| (p.to_string(), *v)).collect(),
            jobs: 2,
            cache_dir: Some(cache.clone()),
            ..SynthSettings::for_model(&model)
        };
        synth_model(&model, &s, &quiet).unwrap().0
    };

    // The null case: the truth is the model (other seeds, time step and noise).
    let measured = synth(&[]);
    assert_eq!(measured.experiments[0].name, "crush");
    let names: Vec<&str> = measured.experiments[0].observables.iter().map(|o| o.name.as_str()).collect();
    assert!(names.contains(&"load.curve") && names.contains(&"load.peak") && names.contains(&"break.first.D"), "{names:?}");
    let outcome = diagnose_model(&model, &measured, &candidates, &settings, &quiet).unwrap();
    let summary = outcome.summary();
    eprintln!("null:\n{summary}");
    let d = outcome.diagnosis.as_ref().unwrap();
    assert!(d.claimed().is_empty(), "the null case claims an effect:\n{summary}");
    assert!(d.selection.is_empty(), "{summary}");
    // The pile's candidates do not apply to a bonded stem: skipped, each with its reason.
    for skipped in ["jkr", "sjkr", "rolling", "friction", "wall-friction", "restitution"] {
        assert!(
            outcome.skipped.iter().any(|s| s.starts_with(&format!("candidate {skipped}:"))),
            "{skipped} not skipped: {:?}",
            outcome.skipped
        );
    }
    assert_eq!(outcome.probes.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["bonds.strength_scale", "radial", "bond-damping"]);
    let null_seconds = started.elapsed().as_secs_f64();

    // A hidden radial gradient: bonds on the axis at 0.6 of their strength.
    let truth = 0.6;
    let measured = synth(&[(RADIAL_STRENGTH, truth)]);
    let outcome = diagnose_model(&model, &measured, &candidates, &settings, &quiet).unwrap();
    let summary = outcome.summary();
    eprintln!("radial:\n{summary}");
    // The same plan as the null case's: every run read from the cache.
    assert_eq!(outcome.runs_done, 0, "{summary}");
    let d = outcome.diagnosis.as_ref().unwrap();
    assert_eq!(d.ranking[0].name, "radial", "the true effect does not rank first:\n{summary}");
    assert!(d.ranking[0].claimed, "{summary}");
    let effect = library.get("radial").unwrap().clone();
    let cal = CalibrateSettings { start: Some(vec![d.ranking[0].value_after]), ..CalibrateSettings::from_diagnose(&settings) };
    let c = calibrate_model(&model, &measured, &[effect], &cal, &quiet).unwrap();
    let cs = c.summary();
    eprintln!("{cs}");
    let e = &c.effects[0];
    assert!(e.interval.0 <= truth && truth <= e.interval.1, "the calibrated interval misses the truth {truth}:\n{cs}");
    assert!(c.after.rms_z() <= 1.5, "the error after calibration is above 1.5 times the noise floor:\n{cs}");
    assert!(c.after.chi2 < c.before.chi2, "{cs}");
    let _ = std::fs::remove_dir_all(&cache);
    eprintln!("crush ladder: null case {null_seconds:.0} s, all {:.0} s", started.elapsed().as_secs_f64());
}
