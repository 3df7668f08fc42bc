//! The diagnosis ladder on the tiny pile (`scenes/pile-diag.toml`, 400 grains, about 2 s
//! of one core per run): synthetic measurements with a hidden effect (other packing
//! seeds, a 0.9 time step, +-1 degree and 0.2 mm of instrument noise), a diagnosis with
//! the shipped candidates, then a calibration of the winner with the real model.
//!
//! The rungs (design: `shared/design/diagnosis.md`, "Testing it fairly"):
//!
//! - no hidden effect: nothing is claimed;
//! - hidden JKR cohesion at 0.005 and at 0.02 J/m^2 (the second on grains that roll
//!   more easily, where the pile still answers it), hidden rolling resistance: the true effect ranks
//!   first, the calibrated interval holds the truth, the error after calibration is
//!   within 1.5 times the noise floor (whitened RMS <= 1.5);
//! - a confounded pair: a lab that measured the mean stacking angle only (as the study
//!   did) cannot tell cohesion from friction; the warning fires and names the computed
//!   observable that would separate them, and measuring it does;
//! - an effect outside the library (the plate tilted, as the grains feel it): the answer
//!   is "unexplained" and says where the residual lies; the test then declares the effect a
//!   candidate (the function [`plate_tilt`] below plus one `library.add` line), and the
//!   loop ranks it first, calibrates it and brings the error to the noise floor.
//!
//! The tests on the fixture as it is share one run cache (same model and seed, same
//! key): the shipped candidates' baseline and probe runs are done once, by the first
//! test that needs them (the others wait for it), and the truth runs of one hidden
//! effect are made once.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use dem_analysis::MeasurementSet;
use dem_analysis::diagnose::{Diagnosis, Warning};
use dem_core::model::Model;
use straw_model::diagnose::{
    CalibrateSettings, Candidate, CandidateLibrary, DiagnoseOutcome, DiagnoseSettings, calibrate_pile, diagnose_pile,
};
use straw_model::synth::{SynthSettings, synth_pile};

const ROLLING: &str = "interaction.straw.straw.rolling_friction";

/// Tests that use the shared cache; the last one to finish removes it.
const CACHE_USERS: usize = 6;
static FINISHED: AtomicUsize = AtomicUsize::new(0);

fn fixture() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/pile-diag.toml");
    Model::from_file(&path, &straw_model::registry()).unwrap()
}

fn quiet(_: &str) {}

/// The run cache of this test process.
fn cache() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("straw-ladder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    })
}

fn done() {
    if FINISHED.fetch_add(1, Ordering::SeqCst) + 1 == CACHE_USERS {
        let runs = dem_core::cache::RunCache::open(cache()).and_then(|c| c.keys()).map_or(0, |k| k.len());
        eprintln!("ladder: {runs} distinct runs in the shared cache");
        let _ = std::fs::remove_dir_all(cache());
    }
}

fn settings(model: &Model) -> DiagnoseSettings {
    DiagnoseSettings { seeds: vec![1, 2, 3, 4], jobs: 2, cache_dir: Some(cache().to_path_buf()), ..DiagnoseSettings::for_model(model) }
}

/// The fixture's baseline and shipped-candidate runs, done once: the first caller runs
/// them (the diagnosis of the null case's measurements, on two cores) while the others
/// wait, then every diagnosis of the fixture reads them from the cache.
fn warm_fixture() -> &'static DiagnoseOutcome {
    static WARM: OnceLock<DiagnoseOutcome> = OnceLock::new();
    WARM.get_or_init(|| {
        let model = fixture();
        let null = measured(&model, &[]);
        let outcome = diagnose(&model, &null, &CandidateLibrary::shipped().candidates, "null (the shared runs)");
        assert!(outcome.runs_missing.is_empty(), "a run of the fixture's plan failed: {:?}", outcome.runs_missing);
        outcome
    })
}

/// Synthetic measurements of `model` with `hidden` set, made once per (model, hidden).
fn measured(model: &Model, hidden: &[(&str, f64)]) -> MeasurementSet {
    type Memo = Mutex<HashMap<String, Arc<OnceLock<MeasurementSet>>>>;
    static MEMO: OnceLock<Memo> = OnceLock::new();
    let key = format!("{} {hidden:?}", model.hash());
    let slot = MEMO.get_or_init(Default::default).lock().unwrap().entry(key).or_default().clone();
    slot.get_or_init(|| {
        let synth = SynthSettings {
            hidden: hidden.iter().map(|(p, v)| (p.to_string(), *v)).collect(),
            jobs: 2,
            cache_dir: Some(cache().to_path_buf()),
            ..SynthSettings::for_model(model)
        };
        synth_pile(model, &synth, &quiet).unwrap().0
    })
    .clone()
}

/// Only the observables `keep` (a lab that measured some).
fn only(set: &MeasurementSet, keep: &[&str]) -> MeasurementSet {
    let mut s = set.clone();
    s.experiments[0].observables.retain(|o| keep.contains(&o.name.as_str()));
    assert_eq!(s.experiments[0].observables.len(), keep.len(), "not every one of {keep:?} is measured");
    s
}

fn diagnose(model: &Model, measured: &MeasurementSet, candidates: &[Candidate], name: &str) -> DiagnoseOutcome {
    let outcome = diagnose_pile(model, measured, candidates, &settings(model), &quiet).unwrap();
    eprintln!("{name}:\n{}", outcome.summary());
    outcome
}

/// The true effect ranks first and is claimed; calibrated from the diagnosis's estimate
/// with the real model, its interval holds the truth, chi2 falls and the whitened RMS
/// error is at most 1.5 (1 is the noise floor).
fn ranks_first_and_calibrates(model: &Model, measured: &MeasurementSet, d: &Diagnosis, summary: &str, effect: &Candidate, truth: f64) {
    assert_eq!(d.ranking[0].name, effect.name, "the true effect does not rank first:\n{summary}");
    assert!(d.ranking[0].claimed, "{summary}");
    let cal = CalibrateSettings { start: Some(vec![d.ranking[0].value_after]), ..CalibrateSettings::from_diagnose(&settings(model)) };
    let c = calibrate_pile(model, measured, std::slice::from_ref(effect), &cal, &quiet).unwrap();
    let cs = c.summary();
    eprintln!("{cs}");
    let e = &c.effects[0];
    assert!(e.interval.0 <= truth && truth <= e.interval.1, "the calibrated interval misses the truth {truth}:\n{cs}");
    assert!(c.after.rms_z() <= 1.5, "the error after calibration is above 1.5 times the noise floor:\n{cs}");
    assert!(c.after.chi2 < c.before.chi2, "{cs}");
}

/// A hidden library effect on `base` (set in the fitted model and the truth alike).
fn hidden_library_effect(name: &str, base: &[(&str, f64)], hidden: &[(&str, f64)], expect: &str) {
    let started = std::time::Instant::now();
    let mut model = fixture();
    for (p, v) in base {
        model.set(p, *v).unwrap();
    }
    if base.is_empty() {
        warm_fixture();
    }
    let measured = measured(&model, hidden);
    let library = CandidateLibrary::shipped();
    let outcome = diagnose(&model, &measured, &library.candidates, name);
    let d = outcome.diagnosis.as_ref().unwrap();
    let effect = library.get(expect).unwrap();
    let truth = hidden.iter().find(|(p, _)| *p == effect.path).unwrap().1;
    ranks_first_and_calibrates(&model, &measured, d, &outcome.summary(), effect, truth);
    // A repeated diagnosis re-runs nothing.
    let again = diagnose_pile(&model, &measured, &library.candidates, &settings(&model), &quiet).unwrap();
    assert_eq!(again.runs_done, 0);
    assert_eq!(again.diagnosis.as_ref().unwrap().ranking[0].name, expect);
    eprintln!("{name}: {:.0} s", started.elapsed().as_secs_f64());
    done();
}

#[test]
fn null_case_claims_nothing() {
    let started = std::time::Instant::now();
    let outcome = warm_fixture();
    let d = outcome.diagnosis.as_ref().unwrap();
    let summary = outcome.summary();
    assert!(d.claimed().is_empty(), "the null case claims an effect:\n{summary}");
    assert!(d.selection.is_empty(), "{summary}");
    assert!(!d.unexplained(), "the null case calls a discrepancy unexplained:\n{summary}");
    eprintln!("null: {:.0} s", started.elapsed().as_secs_f64());
    done();
}

#[test]
fn hidden_jkr_cohesion_ranks_first_and_calibrates() {
    hidden_library_effect("jkr", &[], &[(straw_model::pile::SURFACE_ENERGY, 0.005)], "jkr");
}

/// JKR at a second magnitude, four times the first: 0.02 J/m^2. On the fixture as it is
/// (rolling friction 0.35) the pile answers surface energy nearly on or off: the mean
/// slice angle over 4-6 seeds (`straw pile --scene scenes/pile-diag.toml
/// --surface-energy G --seed S`) is 25.7 deg at 0, 27.8 at 0.001 and 28.9-31.6 from
/// 0.0015 to 0.02 J/m^2 with no trend beyond the seed spread of 1.3-2.8 deg, so every
/// value from about 0.0015 up fits the same piles (a hidden 0.008 was claimed at
/// 0.0034 [0.0013, 0.0049]). With the grains' rolling friction at 0.1 the pile keeps
/// answering up to 0.04 J/m^2 (three seeds: silhouette angle 20.8, 22.3, 23.3, 25.8,
/// 28.1 and 29.7 deg at 0, 0.002, 0.005, 0.01, 0.02 and 0.04; footprint 15.1 -> 14.1
/// mm), so this rung sets it there, in the fitted model and the truth alike.
#[test]
fn hidden_jkr_cohesion_at_a_second_magnitude_ranks_first_and_calibrates() {
    hidden_library_effect("jkr at 0.02", &[(ROLLING, 0.1)], &[(straw_model::pile::SURFACE_ENERGY, 0.02)], "jkr");
}

/// From rolling friction 0.2 to a hidden 0.45 (from the fixture's 0.35 to 0.45 the
/// pile changes by less than the seed noise of four seeds: chi2 16.9 over 13 points).
#[test]
fn hidden_rolling_resistance_ranks_first_and_calibrates() {
    hidden_library_effect("rolling", &[(ROLLING, 0.2)], &[(ROLLING, 0.45)], "rolling");
}

/// The observable group that measures a computed scalar (`pile.profile.r10` is a point
/// of the curve `pile.profile`).
fn group_of(observable: &str) -> &str {
    if observable.starts_with("angle.slice.") {
        "angle.slices"
    } else if observable.starts_with("pile.profile.") {
        "pile.profile"
    } else {
        observable
    }
}

/// The study measured the mean stacking angle only. With hidden cohesion, that one number
/// cannot tell JKR cohesion from friction between grains (both raise the angle: one
/// observable, collinear signatures); the warning names the computed but unmeasured
/// observable that would separate them, and once it is measured too (the lab measures
/// it: no new run) they are told apart.
#[test]
fn a_confounded_pair_is_flagged_with_the_observable_that_separates_it() {
    let started = std::time::Instant::now();
    warm_fixture();
    let model = fixture();
    let full = measured(&model, &[(straw_model::pile::SURFACE_ENERGY, 0.005)]);
    let angle_only = only(&full, &["angle.mean"]);
    // The material candidates (a second cohesion law would be a second confounded pair).
    let candidates =
        CandidateLibrary::shipped().select(&["jkr", "rolling", "friction", "wall-friction", "restitution"].map(String::from)).unwrap();
    let outcome = diagnose(&model, &angle_only, &candidates, "confounded");
    assert_eq!(outcome.runs_done, 0, "the confounded case needs no run beyond the shared ones");
    let d = outcome.diagnosis.as_ref().unwrap();
    let summary = outcome.summary();
    let pair = d.warnings.iter().find_map(|w| match w {
        Warning::Indistinguishable { a, b, separated_by, message, .. } if [a, b].contains(&&"jkr".to_string()) => {
            Some((if a == "jkr" { b.clone() } else { a.clone() }, separated_by.clone(), message.clone()))
        }
        _ => None,
    });
    let (other, by, message) = pair.unwrap_or_else(|| panic!("no `cannot be told apart` warning names jkr:\n{summary}"));
    assert!(message.contains("cannot be told apart with these observables"), "{message}");
    let by = by.unwrap_or_else(|| panic!("the warning names no separating observable:\n{summary}"));
    assert!(outcome.layout.scalars.contains(&by), "`{by}` is not a computed, unmeasured observable:\n{summary}");
    assert!(message.contains(&format!("measuring {by} would separate them")), "{message}");
    // The lab measures what the warning names: the pair is told apart.
    let group = group_of(&by);
    let both = only(&full, &["angle.mean", group]);
    let outcome = diagnose(&model, &both, &candidates, &format!("confounded, {group} measured too"));
    assert_eq!(outcome.runs_done, 0);
    let d = outcome.diagnosis.as_ref().unwrap();
    let still = d
        .warnings
        .iter()
        .any(|w| matches!(w, Warning::Indistinguishable { a, b, .. } if (a == "jkr" && *b == other) || (b == "jkr" && *a == other)));
    assert!(!still, "measuring {group} does not separate jkr and {other}:\n{}", outcome.summary());
    eprintln!("confounded (jkr and {other}, separated by {by}): {:.0} s", started.elapsed().as_secs_f64());
    done();
}

/// The tilt's path: gravity's component along x (the plate tilted about the y axis as
/// the grains feel it: 9.81 sin 12 deg = 2.04 m/s^2 at 12 degrees).
const TILT: &str = "gravity.0";

/// A user's new candidate, written where they need it: a tilted plate (a set-up fault no
/// shipped candidate describes). One parameter with its units, bounds and probe.
fn plate_tilt() -> Candidate {
    Candidate::new(
        "tilt",
        TILT,
        "m/s^2",
        (-3.0, 3.0),
        1.5,
        "a tilted plate: gravity's component along the plate (9.81 sin(tilt)); the pile leans downhill, its slices differ",
    )
}

/// The user's whole story on an effect outside the library: the lab's plate was tilted
/// by 12 degrees. No shipped candidate makes a pile lean, so the diagnosis claims none
/// and answers "unexplained", naming where the residual lies; declared as a candidate
/// (one function, one line), the tilt ranks first, calibrates, and the error falls to
/// the noise floor.
#[test]
fn an_effect_outside_the_library_is_unexplained_until_it_is_added() {
    let started = std::time::Instant::now();
    warm_fixture();
    let model = fixture();
    let truth = 9.81 * 12f64.to_radians().sin();
    let measured = measured(&model, &[(TILT, truth)]);
    let shipped = CandidateLibrary::shipped();
    let outcome = diagnose(&model, &measured, &shipped.candidates, "tilt, shipped candidates");
    let d = outcome.diagnosis.as_ref().unwrap();
    let summary = outcome.summary();
    assert!(d.claimed().is_empty(), "a shipped candidate is claimed for a tilted plate:\n{summary}");
    let along = d.warnings.iter().find_map(|w| match w {
        Warning::Unexplained { along, .. } => Some(along.clone()),
        _ => None,
    });
    let along = along.unwrap_or_else(|| panic!("the tilt is not called unexplained:\n{summary}"));
    // Located: the leaning pile spreads downhill past the footprint a level plate gives
    // and is lower about the tube's axis (the residual lies along the footprint and the
    // profile; the slices' spread from seed to seed hides the lean's first harmonic).
    assert!(!along.is_empty(), "the unexplained residual is not located on any observable:\n{summary}");
    // The user adds the effect: one line.
    let mut library = CandidateLibrary::shipped();
    library.add(plate_tilt());
    let outcome = diagnose(&model, &measured, &library.candidates, "tilt, declared");
    let d = outcome.diagnosis.as_ref().unwrap();
    ranks_first_and_calibrates(&model, &measured, d, &outcome.summary(), &plate_tilt(), truth);
    eprintln!("tilt: {:.0} s", started.elapsed().as_secs_f64());
    done();
}
