//! Model versus measurement: per observable the measured and simulated values, the error,
//! the relative error in percent (as the study's Table 3), chi^2 per degree of freedom,
//! and where along a curve or vector the model fails.
//!
//! Conventions (stated once, used everywhere):
//!
//! - `error = simulated - measured` (positive when the model over-predicts);
//! - `relative_error_pct = 100 |error| / |measured|`, unsigned as in Table 3 of the study
//!   (undefined where the measurement is 0);
//! - the *residual* is `measured - simulated`, the `r = y - M` of the diagnosis design, and
//!   the *whitened residual* is `r / sigma` with `sigma = sqrt(sigma_m^2 + sigma_s^2)`, the
//!   measurement and simulation uncertainties (for example seed noise) added in
//!   quadrature; `weights = 1 / sigma`;
//! - `chi^2 = sum r_i^2 / sigma_i^2`, with as many degrees of freedom as points (nothing
//!   is fitted here).
//!
//! Curves are compared at the measured abscissae: the simulated curve and its
//! uncertainty are interpolated linearly there, and measured points outside the simulated
//! range are dropped (counted in [`Comparison::dropped_points`]). Vectors are matched by
//! label.
//!
//! ```
//! use dem_analysis::{compare, CompareOptions, MeasurementSet, Observable};
//! let measured = MeasurementSet::single("cylinder_lift",
//!     vec![Observable::scalar("stacking_angle", "stacking_angle", "deg", 29.156, 0.0)]);
//! let simulated = MeasurementSet::single("cylinder_lift",
//!     vec![Observable::scalar("stacking_angle", "stacking_angle", "deg", 27.614, 0.0)]);
//! let report = compare(&measured, &simulated, &CompareOptions::default()).unwrap();
//! let rel = report.comparisons[0].points[0].relative_error_pct.unwrap();
//! assert!((rel - 5.2888).abs() < 1e-4); // Table 3 of the study: 5.288 %
//! ```

use serde::{Deserialize, Serialize};

use crate::curve::interpolate;
use crate::error::{AnalysisError, Result};
use crate::measurement::{MeasurementSet, Observable, ObservableData};

/// Thresholds of the comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompareOptions {
    /// A point fails when its whitened residual exceeds this many standard deviations.
    /// Default 2.
    pub threshold_sigma: f64,
    /// Where no uncertainty is known (sigma = 0), a point fails when its relative error
    /// exceeds this percentage. Default 5.
    pub relative_tolerance_pct: f64,
    /// Standard score above which a shift or a structure in the residual is reported.
    /// Default 2.
    pub significance: f64,
    /// Fewest points for the structure tests (runs test, autocorrelation). Default 6.
    pub min_structure_points: usize,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions { threshold_sigma: 2.0, relative_tolerance_pct: 5.0, significance: 2.0, min_structure_points: 6 }
    }
}

/// One compared point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointComparison {
    /// Vector label, or the abscissa as text for curves, `value` for scalars.
    pub label: String,
    /// Abscissa (curves only).
    pub x: Option<f64>,
    /// Measured value.
    pub measured: f64,
    /// Simulated value (interpolated for curves).
    pub simulated: f64,
    /// Measurement standard deviation.
    pub measured_uncertainty: f64,
    /// Simulation standard deviation.
    pub simulated_uncertainty: f64,
    /// Combined standard deviation `sqrt(sigma_m^2 + sigma_s^2)`.
    pub uncertainty: f64,
    /// `simulated - measured`.
    pub error: f64,
    /// `100 |error| / |measured|`; `None` where the measurement is 0.
    pub relative_error_pct: Option<f64>,
    /// `(measured - simulated) / uncertainty`; `None` where the uncertainty is 0.
    pub whitened_residual: Option<f64>,
    /// Beyond the threshold (see [`CompareOptions`]).
    pub fails: bool,
}

/// Error figures of one observable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorSummary {
    /// Number of compared points.
    pub points: usize,
    /// Mean of the measured values.
    pub mean_measured: f64,
    /// Mean of the simulated values.
    pub mean_simulated: f64,
    /// Mean error (simulated - measured).
    pub mean_error: f64,
    /// Root-mean-square error.
    pub rmse: f64,
    /// Largest absolute error.
    pub max_abs_error: f64,
    /// Label of the point with the largest absolute error.
    pub max_abs_error_at: String,
    /// `100 |mean_simulated - mean_measured| / |mean_measured|` (for a scalar, its
    /// relative error; for slice vectors, the study's error of the mean angle).
    pub relative_error_of_mean_pct: Option<f64>,
    /// Mean of the per-point relative errors (points with a zero measurement left out).
    pub mean_abs_relative_error_pct: Option<f64>,
    /// `sum (r / sigma)^2`; `None` when some point has no uncertainty.
    pub chi2: Option<f64>,
    /// Degrees of freedom (the number of points).
    pub dof: usize,
    /// `chi2 / dof`.
    pub chi2_per_dof: Option<f64>,
}

/// Whether the model lies above or below the measurement in a region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// The model over-predicts.
    ModelAbove,
    /// The model under-predicts.
    ModelBelow,
}

/// A contiguous run of failing points with the same sign of error, in point order (for
/// slice vectors the last and first slice are not joined across 360 degrees).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// First point index.
    pub start_index: usize,
    /// Last point index (inclusive).
    pub end_index: usize,
    /// Label of the first point.
    pub from_label: String,
    /// Label of the last point.
    pub to_label: String,
    /// Abscissa of the first point (curves).
    pub x_from: Option<f64>,
    /// Abscissa of the last point (curves).
    pub x_to: Option<f64>,
    /// Number of points.
    pub points: usize,
    /// Model above or below.
    pub direction: Direction,
    /// Mean error over the region.
    pub mean_error: f64,
    /// Largest |whitened residual| in the region (when uncertainties are known).
    pub max_abs_whitened: Option<f64>,
}

/// A systematic shift: the uncertainty-weighted mean error and its significance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShiftTest {
    /// Weighted mean of `simulated - measured` (weights `1 / sigma^2`; plain mean when no
    /// uncertainty is known).
    pub shift: f64,
    /// Standard error of the shift, `1 / sqrt(sum 1 / sigma^2)`.
    pub std_error: Option<f64>,
    /// `shift / std_error`.
    pub z: Option<f64>,
    /// Reported as a finding (never for a single point): `|z| > significance` (with
    /// uncertainties), or, without them, every error has the same sign and the mean is off
    /// by more than the relative tolerance.
    pub significant: bool,
    /// chi^2 left after removing the shift (`None` without uncertainties).
    pub chi2_after_shift: Option<f64>,
}

/// Structure in the residual beyond a shift: too few sign runs (Wald-Wolfowitz runs test)
/// or correlated neighbours (lag-1 autocorrelation), both computed on the residual with
/// the shift removed, so a pure offset is not mistaken for structure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StructureTest {
    /// Number of sign runs (`None` when not computed: too few points or no sign change).
    pub runs: Option<usize>,
    /// Runs expected for random signs, `2 n+ n- / n + 1`.
    pub expected_runs: Option<f64>,
    /// Standard score of the runs count (negative: clustered).
    pub runs_z: Option<f64>,
    /// Lag-1 autocorrelation of the (whitened) residual.
    pub lag1_autocorrelation: Option<f64>,
    /// Reported as a finding: `runs_z < -significance` or
    /// `lag1 * sqrt(n) > significance`.
    pub structured: bool,
}

/// Where and how the model fails for one observable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureMap {
    /// Failing regions.
    pub regions: Vec<Region>,
    /// The systematic shift test.
    pub shift: ShiftTest,
    /// The structure tests.
    pub structure: StructureTest,
    /// No region, no significant shift, no structure.
    pub consistent: bool,
    /// The findings in words (what the Markdown report prints).
    pub findings: Vec<String>,
}

/// One observable compared.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Experiment name.
    pub experiment: String,
    /// Observable name.
    pub observable: String,
    /// Observable kind (from the measurement).
    pub kind: String,
    /// Unit of the values.
    pub unit: Option<String>,
    /// Unit of the abscissa.
    pub x_unit: Option<String>,
    /// `scalar`, `vector` or `curve`.
    pub shape: String,
    /// The points compared.
    pub points: Vec<PointComparison>,
    /// Error figures.
    pub summary: ErrorSummary,
    /// Where the model fails.
    pub failure: FailureMap,
    /// Measured curve points outside the simulated range, left out.
    pub dropped_points: usize,
}

/// The overall figures of a report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Overall {
    /// Points compared over all observables.
    pub points: usize,
    /// Total chi^2 (`None` when some point has no uncertainty).
    pub chi2: Option<f64>,
    /// `chi2 / points`.
    pub chi2_per_dof: Option<f64>,
    /// Observables with a finding (not consistent).
    pub observables_failing: usize,
}

/// All comparisons of a measured set against a simulated set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComparisonReport {
    /// Options used.
    pub options: CompareOptions,
    /// One comparison per observable present on both sides (measured order).
    pub comparisons: Vec<Comparison>,
    /// Measured observables without a simulated partner, as `experiment/observable`.
    pub unmatched_measured: Vec<String>,
    /// Simulated observables without a measured partner.
    pub unmatched_simulated: Vec<String>,
    /// Overall figures.
    pub overall: Overall,
}

/// One entry of the stacked residual vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResidualEntry {
    /// Experiment name.
    pub experiment: String,
    /// Observable name.
    pub observable: String,
    /// Point label.
    pub label: String,
    /// `measured - simulated`.
    pub residual: f64,
    /// Combined standard deviation.
    pub uncertainty: f64,
}

/// Compares every observable present in both sets (matched by experiment and name).
///
/// Shapes must agree (scalar with scalar, ...); a mismatch is an error naming the
/// observable. Observables on one side only are listed as unmatched, not errors.
pub fn compare(measured: &MeasurementSet, simulated: &MeasurementSet, opts: &CompareOptions) -> Result<ComparisonReport> {
    measured.validate()?;
    simulated.validate()?;
    let mut comparisons = Vec::new();
    let mut unmatched_measured = Vec::new();
    for e in &measured.experiments {
        for m in &e.observables {
            match simulated.observable(&e.name, &m.name) {
                Some(s) => comparisons.push(compare_observables(&e.name, m, s, opts)?),
                None => unmatched_measured.push(format!("{}/{}", e.name, m.name)),
            }
        }
    }
    let mut unmatched_simulated = Vec::new();
    for e in &simulated.experiments {
        for s in &e.observables {
            if measured.observable(&e.name, &s.name).is_none() {
                unmatched_simulated.push(format!("{}/{}", e.name, s.name));
            }
        }
    }
    let points = comparisons.iter().map(|c| c.summary.points).sum::<usize>();
    let chi2 = comparisons.iter().map(|c| c.summary.chi2).sum::<Option<f64>>();
    Ok(ComparisonReport {
        options: opts.clone(),
        overall: Overall {
            points,
            chi2,
            chi2_per_dof: chi2.filter(|_| points > 0).map(|c| c / points as f64),
            observables_failing: comparisons.iter().filter(|c| !c.failure.consistent).count(),
        },
        comparisons,
        unmatched_measured,
        unmatched_simulated,
    })
}

fn labels_match(a: &str, b: &str) -> bool {
    a == b || matches!((a.trim().parse::<f64>(), b.trim().parse::<f64>()), (Ok(x), Ok(y)) if x == y)
}

/// Compares one measured observable with one simulated observable.
pub fn compare_observables(experiment: &str, measured: &Observable, simulated: &Observable, opts: &CompareOptions) -> Result<Comparison> {
    let what = || format!("experiment `{experiment}`, observable `{}`", measured.name);
    // (label, x, measured, sigma_m, simulated, sigma_s)
    let mut rows: Vec<(String, Option<f64>, f64, f64, f64, f64)> = Vec::new();
    let mut dropped = 0;
    match (&measured.data, &simulated.data) {
        (ObservableData::Scalar { value: m, uncertainty: um }, ObservableData::Scalar { value: s, uncertainty: us }) => {
            rows.push(("value".into(), None, *m, *um, *s, *us))
        }
        (
            ObservableData::Vector { labels: lm, values: vm, uncertainty: um },
            ObservableData::Vector { labels: ls, values: vs, uncertainty: us },
        ) => {
            if lm.len() != ls.len() {
                return Err(AnalysisError::invalid(
                    what(),
                    format!("{} measured elements, {} simulated", lm.len(), ls.len()),
                    "give both sides the same labels (e.g. the same slice azimuths)",
                ));
            }
            for (i, l) in lm.iter().enumerate() {
                let Some(j) = ls.iter().position(|k| labels_match(l, k)) else {
                    return Err(AnalysisError::invalid(
                        what(),
                        format!("measured label `{l}` has no simulated counterpart (simulated: {})", ls.join(", ")),
                        "give both sides the same labels (e.g. the same slice azimuths)",
                    ));
                };
                rows.push((l.clone(), None, vm[i], um[i], vs[j], us[j]));
            }
        }
        (ObservableData::Curve { x: xm, y: ym, uncertainty: um }, ObservableData::Curve { x: xs, y: ys, uncertainty: us }) => {
            for i in 0..xm.len() {
                match (interpolate(xs, ys, xm[i]), interpolate(xs, us, xm[i])) {
                    (Some(s), Some(u)) => rows.push((crate::measurement::format_label(xm[i]), Some(xm[i]), ym[i], um[i], s, u)),
                    _ => dropped += 1,
                }
            }
            if rows.is_empty() {
                return Err(AnalysisError::invalid(
                    what(),
                    "the measured and simulated curves do not overlap in x",
                    "simulate over the measured range (or check the x units)",
                ));
            }
        }
        _ => {
            return Err(AnalysisError::invalid(
                what(),
                format!("the measurement is a {} but the simulation gives a {}", measured.shape(), simulated.shape()),
                "write both sides with the same shape",
            ));
        }
    }
    let points: Vec<PointComparison> = rows
        .into_iter()
        .map(|(label, x, m, um, s, us)| {
            let sigma = (um * um + us * us).sqrt();
            let error = s - m;
            let rel = (m != 0.0).then(|| 100.0 * error.abs() / m.abs());
            let z = (sigma > 0.0).then(|| -error / sigma);
            let fails = match z {
                Some(z) => z.abs() > opts.threshold_sigma,
                None => match rel {
                    Some(r) => r > opts.relative_tolerance_pct,
                    None => error != 0.0,
                },
            };
            PointComparison {
                label,
                x,
                measured: m,
                simulated: s,
                measured_uncertainty: um,
                simulated_uncertainty: us,
                uncertainty: sigma,
                error,
                relative_error_pct: rel,
                whitened_residual: z,
                fails,
            }
        })
        .collect();
    let summary = summarize(&points);
    let failure = failure_map(&points, &summary, measured.unit.as_deref(), opts);
    Ok(Comparison {
        experiment: experiment.to_string(),
        observable: measured.name.clone(),
        kind: measured.kind.clone(),
        unit: measured.unit.clone(),
        x_unit: measured.x_unit.clone(),
        shape: measured.shape().to_string(),
        points,
        summary,
        failure,
        dropped_points: dropped,
    })
}

fn summarize(points: &[PointComparison]) -> ErrorSummary {
    let n = points.len() as f64;
    let mean = |f: &dyn Fn(&PointComparison) -> f64| points.iter().map(f).sum::<f64>() / n;
    let mean_measured = mean(&|p| p.measured);
    let mean_simulated = mean(&|p| p.simulated);
    let mut worst = 0;
    for (i, p) in points.iter().enumerate() {
        if p.error.abs() > points[worst].error.abs() {
            worst = i;
        }
    }
    let rels: Vec<f64> = points.iter().filter_map(|p| p.relative_error_pct).collect();
    let chi2 = points.iter().map(|p| p.whitened_residual.map(|z| z * z)).sum::<Option<f64>>();
    ErrorSummary {
        points: points.len(),
        mean_measured,
        mean_simulated,
        mean_error: mean(&|p| p.error),
        rmse: mean(&|p| p.error * p.error).sqrt(),
        max_abs_error: points[worst].error.abs(),
        max_abs_error_at: points[worst].label.clone(),
        relative_error_of_mean_pct: (mean_measured != 0.0).then(|| 100.0 * (mean_simulated - mean_measured).abs() / mean_measured.abs()),
        mean_abs_relative_error_pct: (!rels.is_empty()).then(|| rels.iter().sum::<f64>() / rels.len() as f64),
        chi2,
        dof: points.len(),
        chi2_per_dof: chi2.map(|c| c / n),
    }
}

fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn failure_map(points: &[PointComparison], summary: &ErrorSummary, unit: Option<&str>, opts: &CompareOptions) -> FailureMap {
    let unit = unit.map(|u| format!(" {u}")).unwrap_or_default();
    let all_sigma = points.iter().all(|p| p.uncertainty > 0.0);
    // Regions: runs of failing points with one sign of error.
    let mut regions = Vec::new();
    let mut i = 0;
    while i < points.len() {
        if !points[i].fails {
            i += 1;
            continue;
        }
        let above = points[i].error > 0.0;
        let mut j = i;
        while j + 1 < points.len() && points[j + 1].fails && (points[j + 1].error > 0.0) == above {
            j += 1;
        }
        let run = &points[i..=j];
        regions.push(Region {
            start_index: i,
            end_index: j,
            from_label: points[i].label.clone(),
            to_label: points[j].label.clone(),
            x_from: points[i].x,
            x_to: points[j].x,
            points: run.len(),
            direction: if above { Direction::ModelAbove } else { Direction::ModelBelow },
            mean_error: run.iter().map(|p| p.error).sum::<f64>() / run.len() as f64,
            max_abs_whitened: run.iter().map(|p| p.whitened_residual.map(f64::abs)).try_fold(0.0f64, |m, z| z.map(|z| m.max(z))),
        });
        i = j + 1;
    }
    // Shift: weighted mean error.
    let shift = if all_sigma {
        let w: Vec<f64> = points.iter().map(|p| 1.0 / (p.uncertainty * p.uncertainty)).collect();
        let sw: f64 = w.iter().sum();
        let b = points.iter().zip(&w).map(|(p, w)| w * p.error).sum::<f64>() / sw;
        let se = 1.0 / sw.sqrt();
        let chi2_after = points.iter().zip(&w).map(|(p, w)| w * (p.error - b).powi(2)).sum::<f64>();
        ShiftTest {
            shift: b,
            std_error: Some(se),
            z: Some(b / se),
            // A single point's offset is its own region, not a shift along anything.
            significant: points.len() > 1 && (b / se).abs() > opts.significance,
            chi2_after_shift: Some(chi2_after),
        }
    } else {
        let b = summary.mean_error;
        let same_sign = points.iter().all(|p| p.error > 0.0) || points.iter().all(|p| p.error < 0.0);
        ShiftTest {
            shift: b,
            std_error: None,
            z: None,
            significant: points.len() > 1
                && same_sign
                && summary.relative_error_of_mean_pct.is_some_and(|r| r > opts.relative_tolerance_pct),
            chi2_after_shift: None,
        }
    };
    // Structure beyond the shift.
    let d: Vec<f64> = points
        .iter()
        .map(|p| {
            let e = p.error - shift.shift;
            if all_sigma { e / p.uncertainty } else { e }
        })
        .collect();
    let mut structure = StructureTest { runs: None, expected_runs: None, runs_z: None, lag1_autocorrelation: None, structured: false };
    let n = d.len();
    let scale = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let data_scale = points.iter().fold(0.0f64, |m, p| m.max(p.measured.abs()).max(p.error.abs()));
    if n >= opts.min_structure_points.max(3) && scale > 1e-12 * data_scale.max(f64::MIN_POSITIVE) {
        let signs: Vec<bool> = d.iter().filter(|v| v.abs() > 1e-9 * scale).map(|v| *v > 0.0).collect();
        let np = signs.iter().filter(|s| **s).count() as f64;
        let nm = signs.len() as f64 - np;
        if np > 0.0 && nm > 0.0 {
            let runs = 1 + signs.windows(2).filter(|w| w[0] != w[1]).count();
            let nn = np + nm;
            let e = 2.0 * np * nm / nn + 1.0;
            let var = 2.0 * np * nm * (2.0 * np * nm - nn) / (nn * nn * (nn - 1.0));
            structure.runs = Some(runs);
            structure.expected_runs = Some(e);
            structure.runs_z = (var > 0.0).then(|| (runs as f64 - e) / var.sqrt());
        }
        let m = d.iter().sum::<f64>() / n as f64;
        let den: f64 = d.iter().map(|v| (v - m).powi(2)).sum();
        if den > 0.0 {
            let num: f64 = d.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum();
            structure.lag1_autocorrelation = Some(num / den);
        }
        structure.structured = structure.runs_z.is_some_and(|z| z < -opts.significance)
            || structure.lag1_autocorrelation.is_some_and(|r| r * (n as f64).sqrt() > opts.significance);
    }
    // Findings in words.
    let mut findings = Vec::new();
    let beyond = if all_sigma {
        format!("beyond {} sigma", opts.threshold_sigma)
    } else {
        format!("beyond {} % relative error", opts.relative_tolerance_pct)
    };
    for r in &regions {
        let place = match (r.x_from, r.x_to) {
            (Some(a), Some(b)) if r.points > 1 => format!("x = {} to {}", fmt_num(a), fmt_num(b)),
            (Some(a), _) => format!("x = {}", fmt_num(a)),
            _ if r.points > 1 => format!("`{}` to `{}`", r.from_label, r.to_label),
            _ => format!("`{}`", r.from_label),
        };
        findings.push(format!(
            "model {} the measurement {beyond} at {place} ({} point{}, mean error {}{unit})",
            match r.direction {
                Direction::ModelAbove => "above",
                Direction::ModelBelow => "below",
            },
            r.points,
            if r.points == 1 { "" } else { "s" },
            fmt_num(r.mean_error),
        ));
    }
    if shift.significant {
        let mut s = format!(
            "systematic shift: model {} by {}{unit} on average",
            if shift.shift > 0.0 { "higher" } else { "lower" },
            fmt_num(shift.shift.abs())
        );
        if let (Some(z), Some(c)) = (shift.z, shift.chi2_after_shift) {
            s.push_str(&format!(" (z = {:.1}); without it chi2/dof = {:.3}", z, c / points.len() as f64));
        }
        findings.push(s);
    }
    if structure.structured {
        let mut s = String::from("structured residual beyond a shift:");
        if let (Some(r), Some(e), Some(z)) = (structure.runs, structure.expected_runs, structure.runs_z) {
            s.push_str(&format!(" {r} sign runs where {e:.1} are expected for noise (z = {z:.1})"));
        }
        if let Some(a) = structure.lag1_autocorrelation {
            s.push_str(&format!(", lag-1 autocorrelation {a:.2}"));
        }
        findings.push(s);
    }
    let consistent = regions.is_empty() && !shift.significant && !structure.structured;
    if consistent {
        findings.push(match summary.chi2_per_dof {
            Some(c) => format!("consistent within the uncertainty (chi2/dof = {c:.3})"),
            None => format!("within {} % everywhere (no uncertainty given)", opts.relative_tolerance_pct),
        });
    }
    FailureMap { regions, shift, structure, consistent, findings }
}

impl Comparison {
    /// Residuals `measured - simulated`, one per point (the diagnosis' `y - M`).
    pub fn residuals(&self) -> Vec<f64> {
        self.points.iter().map(|p| p.measured - p.simulated).collect()
    }

    /// Combined standard deviations `sqrt(sigma_m^2 + sigma_s^2)`, one per point.
    pub fn uncertainties(&self) -> Vec<f64> {
        self.points.iter().map(|p| p.uncertainty).collect()
    }

    /// Whitening weights `1 / sigma`, one per point; `None` when some sigma is 0.
    pub fn weights(&self) -> Option<Vec<f64>> {
        self.points.iter().map(|p| (p.uncertainty > 0.0).then(|| 1.0 / p.uncertainty)).collect()
    }

    /// Whitened residuals `(measured - simulated) / sigma` (diagonal `W`); an error naming
    /// the first point without an uncertainty.
    pub fn whitened_residuals(&self) -> Result<Vec<f64>> {
        self.points
            .iter()
            .map(|p| {
                p.whitened_residual.ok_or_else(|| {
                    AnalysisError::invalid(
                        format!("experiment `{}`, observable `{}`, point `{}`", self.experiment, self.observable, p.label),
                        "no uncertainty on either side, so the residual cannot be whitened",
                        "give the measurement an `uncertainty` (or the simulation its seed spread)",
                    )
                })
            })
            .collect()
    }
}

impl ComparisonReport {
    /// All residuals stacked in report order, with their labels and uncertainties (the
    /// vector `r0` of the diagnosis, before whitening).
    pub fn residual_vector(&self) -> Vec<ResidualEntry> {
        self.comparisons
            .iter()
            .flat_map(|c| {
                c.points.iter().map(move |p| ResidualEntry {
                    experiment: c.experiment.clone(),
                    observable: c.observable.clone(),
                    label: p.label.clone(),
                    residual: p.measured - p.simulated,
                    uncertainty: p.uncertainty,
                })
            })
            .collect()
    }

    /// All whitened residuals stacked in report order; errors when a point has no
    /// uncertainty.
    pub fn whitened_residuals(&self) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        for c in &self.comparisons {
            out.extend(c.whitened_residuals()?);
        }
        Ok(out)
    }

    /// The comparison of `experiment/observable`.
    pub fn get(&self, experiment: &str, observable: &str) -> Option<&Comparison> {
        self.comparisons.iter().find(|c| c.experiment == experiment && c.observable == observable)
    }
}
