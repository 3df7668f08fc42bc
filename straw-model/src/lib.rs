//! The banana pseudostem model (Zhang, Jiang and Wang): scenes, experiments and the `straw` command line.
//!
//! * [`stem`]: the pseudostem as data (`stems/banana.toml`), its generator, its
//!   exports, and the `[stem]` section that puts it into a model document.
//! * [`crush`]: the crush test (`scenes/crush.toml`, `straw crush`): load curve, bond
//!   breaks per group, quasi-static proof.
//! * [`pile`]: the cylinder-lifting test and the surface-energy sweep (`scenes/pile.toml`,
//!   `straw pile`, `straw sweep`, `straw angle`).
//! * [`compare`]: a pile scene against measurements through the run cache.
//! * [`registry`]: every effect and section, as the command reads documents.
//!
//! ## Model against measurements: `straw compare`
//!
//! ```text
//! straw compare --measurements straw-model/data/measurements/pile-study.toml \
//!     [--scene straw-model/scenes/pile.toml] [--seeds 1,2,3] [--jobs N] \
//!     [--cache out/cache] [--no-cache] [--out out/compare] [--set PATH=VALUE ...]
//! ```
//!
//! runs the pile scene once per seed (in parallel, one thread each), measures every
//! pile's named observables (`angle.slice.0`..`angle.slice.5`, `angle.mean`,
//! `angle.scatter`, `pile.height`, `pile.footprint_radius`, `pile.profile.r<mm>`;
//! [`dem_analysis::pile_observables`]), caches each run under its model hash
//! ([`dem_core::cache::RunCache`]) and compares the seed means with the measurements
//! ([`compare`]). It prints the result first, then the runs:
//!
//! ```text
//! compare: chi2/dof = 0.468 over 1 point(s); all 1 observable(s) consistent with the measurement within its uncertainty and the seed noise
//!   angle.mean               measured 29.156 +- 1.0000 deg, simulated 28.324 +- 0.69371 deg, seed spread 1.2015 over 3 seed(s): error -0.83245 deg (2.86 %), z = 0.68, consistent
//! runs: 3 seed(s): 0 run now, 3 read from the cache (out/cache); 0.0 s
//! ```
//!
//! and writes `report.md` (summary, runs, seed noise, comparison), `compare.json`,
//! `simulated.toml` (the simulated side in the measurement format), `comparison.md`,
//! `comparison.json` and an overlay and a residual SVG per measured vector or curve
//! (`angle.slices`, `pile.profile`). `scenes/pile-tiny.toml` (400 particles, seconds per
//! run) is the fixture of the tests (`tests/compare_pile.rs`).
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

pub mod compare;
pub mod crush;

/// Every effect and section of the workspace, as the `straw` command reads documents:
/// dem-core's and dem-jkr's effects, dem-geometry's walls, dem-bonds' bonds and the
/// stem (`[stem]`). One registry, so that the library and the command give a
/// document the same hash (run-cache key).
pub fn registry() -> dem_core::model::ModelRegistry {
    let mut r = dem_core::model::ModelRegistry::with_core();
    dem_jkr::register(r.effects_mut());
    dem_geometry::register(&mut r);
    dem_bonds::register(&mut r);
    stem::register(&mut r);
    r
}
/// The document's experiment; an error in building it names the document
/// (`scene: FILE: ...`), as its parse errors do.
pub fn experiment_of(model: dem_core::model::Model) -> anyhow::Result<dem_core::model::Experiment> {
    let file = model.file().to_string();
    dem_core::model::Experiment::new(model).map_err(|e| anyhow::anyhow!("scene: {file}: {e}"))
}

pub mod diagnose;
pub mod observed;
pub mod pile;
pub mod slurm;
pub mod stem;
pub mod synth;
