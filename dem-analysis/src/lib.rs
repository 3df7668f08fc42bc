//! # dem-analysis
//!
//! Turns plain particle snapshots, wall force records and bond-break events into
//! observables, and compares them with measurements. It depends on `dem-core`'s plain
//! [`dem_core::Snapshot`] only, so a pile or a curve from another code (EDEM, LIGGGHTS), a
//! scan or a lab (CSV) goes through the same functions as our own results.
//!
//! - [`stacking`]: the stacking (repose) angle by the study's two estimators: radial
//!   slices every 60 degrees through the pile axis (its simulated side) and the left and
//!   right flanks of three side silhouettes 120 degrees apart (its photographs); in both
//!   the flank is detected between toe and shoulder and fitted by a least-squares line
//!   (faer); per-slice/per-line angle, R^2, top radius and height, mean and spread;
//!   [`stacking::measure_both`] gives both side by side with a report.
//! - [`pile_observables`]: a pile's named observables (`angle.slice.<k>`, `angle.mean`,
//!   `angle.scatter`, `pile.height`, `pile.footprint_radius`, `pile.profile.r<mm>`) and
//!   the simulated side of a comparison from replicate runs.
//! - [`crush_observables`]: a crush test's named observables from its load curve and
//!   its groups' first breaks (`load.curve.d<mm>`, `load.peak`, `load.stiffness`,
//!   `load.drop.largest`, `break.first.<G>`, ...), the crush counterpart of
//!   [`pile_observables`].
//! - [`replicates`]: per named scalar over replicate seeds the mean, the seed spread and
//!   the standard error that the comparison adds to the measurement's uncertainty.
//! - [`curve`]: load-displacement curves from wall force records: resampling, peak load,
//!   initial stiffness, sharp load drops, work.
//! - [`breaks`]: bond breaks per group over time and the order in which groups break.
//! - [`measurement`]: the measurement format (TOML, CSV, JSON) for scalars, vectors and
//!   curves with uncertainties; simulated results use the same format.
//! - [`compare`](mod@compare): errors, relative errors (as the study's Table 3), chi^2 per
//!   degree of freedom and a failure map (regions beyond the uncertainty, shifts, structure
//!   in the residual); the whitened residuals are public for the diagnosis.
//! - [`report`] and [`plot`]: Markdown + JSON reports and SVG plots.
//! - [`bed`]: what a run of a bed produced: height, solid fraction, settled or not.
//! - [`views`]: side and top SVG views of a particle state, coloured by a field.
//! - [`io`]: particle, curve and break CSV; VTK frames.
//!
//! Conventions: SI units, `z` up, angles in degrees in results.
//!
//! ```
//! use dem_analysis::{compare, stacking, CompareOptions, MeasurementSet};
//!
//! // A 25 degree cone of touching 1 mm particles along 90 rays (a simulated pile).
//! let (r, h) = (0.001, 0.04);
//! let tan = 25f64.to_radians().tan();
//! let mut pos = Vec::new();
//! for ray in 0..90 {
//!     let phi = (4.0 * ray as f64).to_radians();
//!     for k in 0..60 {
//!         let s = 0.002 * k as f64;
//!         let z = h - s * tan - r / 25f64.to_radians().cos();
//!         if z > r { pos.push([s * phi.cos(), s * phi.sin(), z]); }
//!     }
//! }
//! let n = pos.len();
//! let pile = dem_core::Snapshot::from_positions(pos, vec![r; n]);
//! let config = stacking::StackingConfig { axis: Some([0.0, 0.0]), ..Default::default() };
//! let angle = stacking::measure(&pile, &config).unwrap();
//! assert!((angle.mean_deg - 25.0).abs() < 1e-6);
//!
//! // The study's measured mean, compared with the simulated pile.
//! let measured = MeasurementSet::from_toml_str(r#"
//!     [[experiment]]
//!     name = "cylinder_lift"
//!     [[experiment.observable]]
//!     name = "stacking_angle"
//!     kind = "stacking_angle"
//!     unit = "deg"
//!     value = 29.156
//!     uncertainty = 1.0
//! "#, "<memory>").unwrap();
//! let simulated = MeasurementSet::single("cylinder_lift", angle.observables("stacking_angle"));
//! let report = compare(&measured, &simulated, &CompareOptions::default()).unwrap();
//! let c = report.get("cylinder_lift", "stacking_angle").unwrap();
//! // 100 * |25 - 29.156| / 29.156 = 14.254 %
//! assert!((c.points[0].relative_error_pct.unwrap() - 14.2544).abs() < 1e-3);
//! assert!(!c.failure.consistent); // 4.156 deg off with sigma = 1 deg
//! assert!(report.to_markdown("Pile versus study", None).contains("| cylinder_lift | stacking_angle |"));
//! ```
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

pub mod bed;
pub mod breaks;
pub mod compare;
pub mod crush_observables;
pub mod curve;
pub mod diagnose;
pub mod error;
pub mod io;
pub mod measurement;
pub mod pile;
pub mod pile_observables;
pub mod plot;
pub mod replicates;
pub mod report;
pub mod stacking;
pub mod views;

pub use compare::{CompareOptions, Comparison, ComparisonReport, compare};
pub use curve::{Curve, CurveAnalysis, CurveOptions, WallForceRecord};
pub use error::{AnalysisError, Result};
pub use measurement::{Experiment, MeasurementSet, Observable, ObservableData};
pub use stacking::{StackingConfig, StackingResult};
