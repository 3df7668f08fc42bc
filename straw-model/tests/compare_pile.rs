//! `straw compare` on the tiny pile scene (`scenes/pile-tiny.toml`, 400 particles, about
//! 2 s of one core per run) with two seeds: the runs go into the run cache, a second
//! comparison re-runs nothing and gives the same numbers, the report has every pile
//! observable, and the command line reads the same cache.

use dem_analysis::MeasurementSet;
use dem_core::model::Model;
use std::path::PathBuf;
use std::process::Command;
use straw_model::compare::{CompareSettings, compare_pile, registry, run_key};

/// Measurements of every shape: the study's mean angle, a slice vector, a profile curve
/// and scalars of the pile's size (the numbers are made up near a 30 degree heap of 400
/// grains, to exercise the comparison, not to judge the model).
const MEASURED: &str = r#"
[[experiment]]
name = "cylinder_lift"

[[experiment.observable]]
name = "angle.mean"
kind = "stacking_angle"
unit = "deg"
value = 29.156
uncertainty = 1.0

[[experiment.observable]]
name = "angle.scatter"
kind = "stacking_angle_scatter"
unit = "deg"
value = 3.0
uncertainty = 1.0

[[experiment.observable]]
name = "angle.slices"
kind = "stacking_angle"
unit = "deg"
labels = [0, 60, 120, 180, 240, 300]
values = [29.0, 30.0, 28.0, 29.5, 29.0, 29.5]
uncertainty = 1.0

[[experiment.observable]]
name = "pile.height"
kind = "pile_height"
unit = "m"
value = 0.008
uncertainty = 0.001

[[experiment.observable]]
name = "pile.footprint_radius"
kind = "footprint_radius"
unit = "m"
value = 0.012
uncertainty = 0.001

[[experiment.observable]]
name = "pile.profile"
kind = "height_profile"
unit = "m"
x_unit = "m"
x = [0.0, 0.005, 0.01, 0.015]
y = [0.008, 0.006, 0.003, 0.001]
uncertainty = 0.001
"#;

fn tiny() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/pile-tiny.toml");
    Model::from_file(&path, &registry()).unwrap()
}

#[test]
fn compare_caches_every_seed_and_a_second_call_runs_nothing() {
    let dir = std::env::temp_dir().join(format!("straw-compare-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let model = tiny();
    let measured = MeasurementSet::from_toml_str(MEASURED, "test").unwrap();
    let settings = CompareSettings { seeds: vec![1, 2], jobs: 2, cache_dir: Some(dir.join("cache")), ..CompareSettings::for_model(&model) };
    let lines = std::sync::Mutex::new(Vec::new());
    let note = |l: &str| lines.lock().unwrap().push(l.to_string());

    let first = compare_pile(&model, &measured, &settings, &note).unwrap();
    assert_eq!((first.runs_done, first.cache_hits), (2, 0), "{}", first.summary());
    assert!(first.runs.iter().all(|r| r.error.is_none() && !r.cached), "{:?}", first.runs);
    // Two seeds, two packings, two piles.
    let a = first.stat("angle.mean").unwrap();
    assert_eq!(a.n, 2);
    assert_ne!(a.values[0], a.values[1]);
    assert!(a.std > 0.0);
    assert_eq!(first.runs[0].key, run_key(&straw_model::compare::replicate_model(&model, 1, None).unwrap(), &settings.observables));
    assert_ne!(first.runs[0].key, first.runs[1].key);

    let second = compare_pile(&model, &measured, &settings, &note).unwrap();
    assert_eq!((second.runs_done, second.cache_hits), (0, 2), "{}", second.summary());
    assert!(second.runs.iter().all(|r| r.cached));
    assert_eq!(second.stats, first.stats, "the cache gives the runs back bit for bit");
    assert_eq!(second.report, first.report);
    assert!(second.cache_problems.is_empty(), "{:?}", second.cache_problems);
    let lines = lines.lock().unwrap();
    assert_eq!(lines.iter().filter(|l| l.contains("(cache)")).count(), 2, "{lines:?}");

    // Every observable is there, per run and compared.
    for name in [
        "angle.slice.0",
        "angle.slice.5",
        "angle.mean",
        "angle.scatter",
        "pile.height",
        "pile.footprint_radius",
        "pile.profile.r0",
        "pile.profile.r60",
    ] {
        assert!(first.stat(name).is_some(), "{name}");
    }
    for name in ["angle.mean", "angle.scatter", "angle.slices", "pile.height", "pile.footprint_radius", "pile.profile"] {
        let c = first.report.get("cylinder_lift", name).unwrap_or_else(|| panic!("{name} compared"));
        // chi2 against the measurement's sigma plus the seed noise of the mean.
        assert!(c.summary.chi2_per_dof.is_some(), "{name}");
        assert!(c.points.iter().all(|p| p.uncertainty >= p.measured_uncertainty), "{name}");
    }
    let mean = &first.report.get("cylinder_lift", "angle.mean").unwrap().points[0];
    assert!((mean.simulated_uncertainty - a.std / 2f64.sqrt()).abs() < 1e-12);

    // The files.
    let out = dir.join("out");
    let files = second.write(&out).unwrap();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "compare: chi2/dof",
        "| angle.mean |",
        "| pile.footprint_radius |",
        "pile.profile.r10",
        "## Seed noise",
        "0 run now, 2 read from the cache",
    ] {
        assert!(report.contains(needle), "report.md lacks `{needle}`:\n{report}");
    }
    for f in [
        "compare.json",
        "simulated.toml",
        "comparison.json",
        "comparison-cylinder_lift-pile_profile-overlay.svg",
        "comparison-cylinder_lift-angle_slices-residual.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing; wrote {files:?}");
    }
    assert!(report.contains("](comparison-cylinder_lift-pile_profile-overlay.svg)"));
    // The simulated side reads back in the measurement format.
    let sim = MeasurementSet::read(&out.join("simulated.toml")).unwrap();
    assert_eq!(sim, first.simulated);

    // The command line: its own cache (the binary's registry may hold more sections
    // than the library's `registry()`, and the model hash covers them), run twice.
    let measurements = dir.join("measured.toml");
    std::fs::write(&measurements, MEASURED).unwrap();
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/pile-tiny.toml");
    let cli = || {
        let run = Command::new(env!("CARGO_BIN_EXE_straw"))
            .args(["compare", "--scene"])
            .arg(&scene)
            .arg("--measurements")
            .arg(&measurements)
            .args(["--seeds", "1,2", "--jobs", "2", "--cache"])
            .arg(dir.join("cli-cache"))
            .arg("--out")
            .arg(dir.join("cli"))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
        assert!(run.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
        stdout
    };
    let once = cli();
    assert!(once.starts_with("compare: ") && once.contains("2 run now, 0 read from the cache"), "{once}");
    assert!(once.contains("angle.mean") && once.contains("measured 29.156 +- 1.0000 deg"), "{once}");
    let twice = cli();
    assert!(twice.contains("compare: chi2/dof = ") && twice.contains("0 run now, 2 read from the cache"), "{twice}");
    assert!(dir.join("cli/report.md").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_run_key_follows_the_physics_and_the_measurement_settings() {
    let model = tiny();
    let settings = CompareSettings::for_model(&model);
    let key = |m: &Model, s: &CompareSettings| run_key(m, &s.observables);
    let base = key(&model, &settings);
    // Threads and output do not change a result; a parameter, the seed and the
    // measurement settings do.
    let mut threads = model.clone();
    threads.set("run.threads", 2.0).unwrap();
    assert_eq!(key(&threads, &settings), base);
    let mut sticky = model.clone();
    sticky.set(straw_model::pile::SURFACE_ENERGY, 0.1).unwrap();
    assert_ne!(key(&sticky, &settings), base);
    let mut seed = model.clone();
    seed.set_seed(7).unwrap();
    assert_ne!(key(&seed, &settings), base);
    let mut radii = settings.clone();
    radii.observables.profile_radii = vec![0.0, 0.01];
    assert_ne!(key(&model, &radii), base);
    assert!(base.starts_with(&model.hash()) && base.contains("pile-observables-v1"), "{base}");
}

#[test]
fn the_shipped_study_measurement_reads() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/measurements/pile-study.toml");
    let set = MeasurementSet::read(&path).unwrap();
    let o = set.observable("cylinder_lift", "angle.mean").unwrap();
    assert_eq!(
        o.data,
        dem_analysis::ObservableData::Scalar { value: straw_model::pile::study_angles().measured_mean_deg, uncertainty: 1.0 }
    );
    assert_eq!(set.experiments[0].observables.len(), 1);
}

/// A run that fails deterministically (here a time step far above the stable one, refused
/// when the run is built) is a result too: its failure is kept in the run cache, and a
/// second comparison reports it from there without running it again.
#[test]
fn a_failed_run_is_kept_in_the_cache_and_not_run_again() {
    let dir = std::env::temp_dir().join(format!("straw-compare-failed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut model = tiny();
    model.set("run.dt", 1e-3).unwrap();
    let measured = MeasurementSet::from_toml_str(MEASURED, "test").unwrap();
    let settings = CompareSettings { seeds: vec![1, 2], jobs: 2, cache_dir: Some(dir.join("cache")), ..CompareSettings::for_model(&model) };
    let note = |_: &str| {};
    let first = compare_pile(&model, &measured, &settings, &note).unwrap_err().to_string();
    assert!(first.contains("no seed gave") && first.contains("run.dt"), "{first}");
    assert!(!first.contains("failed before"), "{first}");
    let cache = dem_core::cache::RunCache::open(dir.join("cache")).unwrap();
    let failed: Vec<String> = cache.keys().unwrap().into_iter().filter(|k| k.ends_with(".failed")).collect();
    assert_eq!(failed.len(), 2, "one failure per seed: {failed:?}");
    let second = compare_pile(&model, &measured, &settings, &note).unwrap_err().to_string();
    assert_eq!(second.matches("(failed before: the failure is in the run cache)").count(), 2, "{second}");
    let _ = std::fs::remove_dir_all(&dir);
}
