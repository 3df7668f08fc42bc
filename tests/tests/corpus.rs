//! The corpus of malformed inputs (`tests/corpus/`, issue 18): every file there is read by
//! its reader, in this process, inside `catch_unwind`. Each must give an error (not Ok,
//! not a panic) whose text holds the substrings `tests/corpus/expected.toml` lists for
//! it: the field, key path or line at fault, and the fix. A file of the corpus missing
//! from the manifest, or a manifest entry without its file, fails the test too.
//!
//! `CORPUS_PRINT=1 cargo test -p tests --test corpus -- --nocapture` prints every error.

use dem_core::model::{Experiment, Model, ModelRegistry};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    case: Vec<Case>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    /// Relative to `tests/corpus/`.
    file: String,
    /// Which reader takes it (see [`read`]).
    reader: String,
    /// `--set` values applied to the document (reader `set`).
    #[serde(default)]
    set: Vec<String>,
    /// Substrings the error must contain.
    expect: Vec<String>,
}

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

fn manifest() -> Manifest {
    let text = std::fs::read_to_string(corpus().join("expected.toml")).expect("tests/corpus/expected.toml");
    toml::from_str(&text).expect("the manifest parses")
}

/// Steps a model runs after it is built: a fault that only shows when the state moves
/// (NaN gravity, two particles at one place) must show here.
const STEPS: u64 = 20;

fn run_model(model: Model) -> Result<(), String> {
    let mut exp = Experiment::new(model).map_err(|e| e.to_string())?;
    exp.simulation_mut().run_steps(STEPS).map_err(|e| e.to_string())
}

/// Reads `path` with `reader`; Ok(()) means the input was accepted.
fn read(reader: &str, path: &Path, set: &[String], registry: &ModelRegistry) -> Result<(), String> {
    match reader {
        // A model document as `straw run` reads it: parse, check, build, a few steps.
        "model" => run_model(Model::from_file(path, registry).map_err(|e| e.to_string())?),
        // A valid document with command-line `--set` values.
        "set" => {
            let mut model = Model::from_file(path, registry).map_err(|e| e.to_string())?;
            model.apply_settings(set).map_err(|e| e.to_string())?;
            run_model(model)
        }
        // A bare scene (no sections), as the library reads one.
        "scene" => {
            let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
            let scene = dem_core::Scene::from_toml(&text).map_err(|e| e.to_string())?;
            let mut sim = dem_core::Simulation::from_scene(&scene, &dem_core::EffectRegistry::with_core()).map_err(|e| e.to_string())?;
            sim.run_steps(STEPS).map_err(|e| e.to_string())
        }
        "measurement" => dem_analysis::MeasurementSet::read(path).map(|_| ()).map_err(|e| e.to_string()),
        "mesh" => dem_geometry::TriMesh::load(path, dem_geometry::Units::M).map(|_| ()).map_err(|e| e.to_string()),
        "particles_csv" => dem_analysis::io::read_particles_csv(path).map(|_| ()).map_err(|e| e.to_string()),
        "particles" => dem_analysis::io::read_particles(path).map(|_| ()).map_err(|e| e.to_string()),
        "stem" => straw_model::stem::StemSpec::from_file(path).map(|_| ()).map_err(|e| e.to_string()),
        other => panic!("unknown reader `{other}` in the manifest"),
    }
}

#[test]
fn every_malformed_input_is_an_error_naming_the_field_and_the_fix() {
    let registry = straw_model::registry();
    let m = manifest();
    let print = std::env::var_os("CORPUS_PRINT").is_some();
    let mut failures = Vec::new();
    for case in &m.case {
        let path = corpus().join(&case.file);
        assert!(path.exists(), "the manifest names {} but there is no such file", case.file);
        let outcome = catch_unwind(AssertUnwindSafe(|| read(&case.reader, &path, &case.set, &registry)));
        let message = match outcome {
            Err(_) => {
                failures.push(format!("{} ({}): PANICKED", case.file, case.reader));
                continue;
            }
            Ok(Ok(())) => {
                failures.push(format!("{} ({}): accepted", case.file, case.reader));
                continue;
            }
            Ok(Err(message)) => message,
        };
        if print {
            println!(
                "{} ({}{}):\n    {message}",
                case.file,
                case.reader,
                if case.set.is_empty() { String::new() } else { format!(" {:?}", case.set) }
            );
        }
        if case.expect.is_empty() {
            failures.push(format!("{}: the manifest lists no expected text; the error is: {message}", case.file));
        }
        for want in &case.expect {
            if !message.contains(want.as_str()) {
                failures.push(format!("{} ({}): the error lacks `{want}`: {message}", case.file, case.reader));
            }
        }
        if message.contains('\0') {
            failures.push(format!("{}: the error holds NUL bytes", case.file));
        }
    }
    assert!(failures.is_empty(), "{} of {} corpus cases fail:\n{}", failures.len(), m.case.len(), failures.join("\n"));
}

#[test]
fn the_manifest_covers_every_file_of_the_corpus() {
    let m = manifest();
    let named: BTreeSet<String> = m.case.iter().map(|c| c.file.clone()).collect();
    let mut files = BTreeSet::new();
    let mut stack = vec![corpus()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                files.insert(p.strip_prefix(corpus()).unwrap().to_string_lossy().replace('\\', "/"));
            }
        }
    }
    // The manifest itself and the valid documents the mutations start from.
    files.remove("expected.toml");
    files.remove("README.md");
    let unlisted: Vec<_> = files.iter().filter(|f| !named.contains(*f)).collect();
    assert!(unlisted.is_empty(), "corpus files without a manifest entry: {unlisted:?}");
    // Beyond the 62 checkpoint variants of checkpoint_corrupt.rs: at least 60 inputs.
    assert!(m.case.len() >= 60, "{} cases", m.case.len());
}
