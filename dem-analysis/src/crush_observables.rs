//! The named observables of a crush test (a specimen between two platens, one coming
//! down, its load recorded against its travel; bonds breaking group by group), for
//! comparing a model with measurements and for the missing-effect diagnosis: every
//! figure a scalar with a fixed name, kind and unit, as [`crate::pile_observables`]
//! does for piles, so that any code's crush curve (ours, another DEM code's, a lab's
//! load cell) is measured the same way.
//!
//! | name | unit | kind | what |
//! |---|---|---|---|
//! | `load.curve.d<mm>` | N | `load` | the load at the fixed platen displacement `<mm>` millimetres (linear interpolation between samples) |
//! | `load.peak` | N | `peak_load` | the highest load over the whole curve ([`Curve::peak`]) |
//! | `load.peak_displacement` | m | `peak_displacement` | the displacement of that peak |
//! | `load.stiffness` | N/m | `initial_stiffness` | the slope of the least-squares line through the rising branch between `stiffness_window` fractions of the peak ([`Curve::initial_stiffness`]) |
//! | `load.work` | J | `work` | the work `integral F dx` from the start to the last control point (trapezoidal rule on the samples, the last piece interpolated) |
//! | `load.drop.largest` | N | `load_drop` | the size of the largest sharp load drop ([`Curve::load_drops`]); 0 when there is none |
//! | `load.drop.largest_at` | m | `load_drop_displacement` | where that drop starts; censored at the end displacement when there is none |
//! | `load.drop.count` | 1 | `load_drop_count` | the number of sharp drops of at least `min_drop_fraction` of the peak |
//! | `break.first.<G>` | m | `first_break_displacement` | the platen displacement at the first break of bond group `<G>`; censored at the end displacement when the group never broke |
//! | `break.count.<G>` | 1 | `broken_bonds` | the bonds of group `<G>` broken by the end |
//!
//! **Control points.** The curve is read at fixed displacements, lengths and not
//! fractions of the run, so that a model and a measurement (or two seeds) are compared
//! at the same places whatever their sampling and however far each went; a control
//! point beyond the curve's range is an error naming it. They are named in
//! millimetres: `load.curve.d0.5`, `load.curve.d1`, `load.curve.d2.25`.
//!
//! **A group that never broke.** `break.first.<G>` is then the crush's end
//! displacement (the curve's last sample): the group held at least that far. The value
//! is censored, not missing, so a comparison never meets a NaN; the names of such
//! groups are listed in [`CrushObservables::censored`]. A measurement that saw the
//! group break later than the model's end reads as "later than the end" by this value.
//! The same holds for `load.drop.largest_at` on a curve without a sharp drop.
//!
//! [`CrushObservables::grouped`] adds the curve `load.curve` (control displacement
//! \[m\] against load \[N\]) for overlay and residual plots.
//!
//! ```
//! use dem_analysis::Curve;
//! use dem_analysis::crush_observables::{CrushObservableConfig, FirstBreak, measure};
//! // 1000 N/m up to 2 N at 2 mm, a sharp drop to 1 N, then 1000 N/m again to 3 mm.
//! let x = vec![0.0, 0.0005, 0.001, 0.0015, 0.002, 0.0021, 0.003];
//! let y = vec![0.0, 0.5, 1.0, 1.5, 2.0, 1.0, 1.9];
//! let curve = Curve::new(x, y).unwrap();
//! let breaks = vec![
//!     FirstBreak { group: "D".into(), displacement: Some(0.0021), broken: 12 },
//!     FirstBreak { group: "A".into(), displacement: None, broken: 0 },
//! ];
//! let config = CrushObservableConfig { control_points: vec![0.0005, 0.001, 0.0025], ..Default::default() };
//! let obs = measure(&curve, &breaks, &config).unwrap();
//! assert_eq!(obs.get("load.curve.d0.5"), Some(0.5));
//! assert_eq!(obs.get("load.peak"), Some(2.0));
//! assert!((obs.get("load.stiffness").unwrap() - 1000.0).abs() < 1e-9);
//! assert!((obs.get("load.drop.largest").unwrap() - 1.0).abs() < 1e-12);
//! assert_eq!(obs.get("break.first.D"), Some(0.0021));
//! // Group A never broke: censored at the end of the crush, 3 mm.
//! assert_eq!(obs.get("break.first.A"), Some(0.003));
//! assert_eq!(obs.censored, vec!["break.first.A".to_string()]);
//! assert_eq!(obs.unit("load.stiffness"), Some("N/m"));
//! ```

use serde::{Deserialize, Serialize};

use crate::curve::{Curve, CurveOptions};
use crate::error::{AnalysisError, Result};
use crate::measurement::{Observable, ObservableData, format_label};
pub use crate::replicates::ObservableValue;
use crate::replicates::{ReplicateStat, stats_observables};

/// How the crush observables are measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrushObservableConfig {
    /// Platen displacements at which the load is read \[m\], each named in
    /// millimetres. Default every 0.5 mm from 0.5 to 4 mm.
    pub control_points: Vec<f64>,
    /// Peak, stiffness window and drop thresholds ([`CurveOptions`]).
    pub curve: CurveOptions,
}

impl Default for CrushObservableConfig {
    fn default() -> Self {
        CrushObservableConfig { control_points: (1..=8).map(|k| 5e-4 * k as f64).collect(), curve: CurveOptions::default() }
    }
}

/// The first break of one bond group, as a crush analysis gives it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FirstBreak {
    /// Group name (`A`-`D` in the study's Table 2).
    pub group: String,
    /// Platen displacement at the group's first break \[m\]; `None`: it never broke.
    pub displacement: Option<f64>,
    /// Bonds of the group broken by the end.
    pub broken: u64,
}

/// The observables of one crush, in a fixed order (curve points, peak, peak
/// displacement, stiffness, work, drops, then per group its first break and count).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrushObservables {
    /// The named values.
    pub values: Vec<ObservableValue>,
    /// The control displacements \[m\], one per `load.curve.d<mm>`, sorted.
    pub control_points: Vec<f64>,
    /// The bond groups, sorted by name.
    pub groups: Vec<String>,
    /// Values that are censored at the end displacement (a group that never broke, no
    /// drop).
    pub censored: Vec<String>,
    /// The crush's end displacement (the curve's last sample) \[m\].
    pub end_displacement: f64,
}

/// The name of the load at control displacement `d` \[m\]: `load.curve.d<mm>`.
///
/// ```
/// use dem_analysis::crush_observables::curve_point_name;
/// assert_eq!(curve_point_name(0.001), "load.curve.d1");
/// assert_eq!(curve_point_name(0.0005), "load.curve.d0.5");
/// ```
pub fn curve_point_name(d: f64) -> String {
    format!("load.curve.d{}", format_label((d * 1e9).round() / 1e6))
}

/// The name of group `g`'s first break: `break.first.<G>`.
pub fn first_break_name(g: &str) -> String {
    format!("break.first.{g}")
}

/// The name of group `g`'s broken-bond count: `break.count.<G>`.
pub fn break_count_name(g: &str) -> String {
    format!("break.count.{g}")
}

fn value(name: impl Into<String>, kind: &str, unit: &str, v: f64) -> ObservableValue {
    ObservableValue { name: name.into(), kind: kind.into(), unit: unit.into(), value: v }
}

/// Measures the crush observables of a load-displacement `curve` (load \[N\] over
/// platen displacement \[m\], `x` not decreasing) and its groups' first breaks; see
/// the [module docs](self).
///
/// Errors (never panics) on a control point that is negative, not finite, named twice
/// or beyond the curve's range, an unsorted curve, a curve whose rising branch the
/// stiffness window cannot fit, or a group named twice or with a non-finite break.
pub fn measure(curve: &Curve, breaks: &[FirstBreak], config: &CrushObservableConfig) -> Result<CrushObservables> {
    curve.check_sorted()?;
    let (lo, hi) = (curve.x[0], curve.x[curve.len() - 1]);
    let mut points = config.control_points.clone();
    for (i, &d) in points.iter().enumerate() {
        if !(d.is_finite() && d >= 0.0) {
            return Err(AnalysisError::invalid(
                format!("crush_observables.control_points[{i}]"),
                format!("{d} is not a displacement of 0 or more"),
                "give the displacements in metres, e.g. [0.0005, 0.001]",
            ));
        }
        if d < lo || d > hi {
            return Err(AnalysisError::invalid(
                format!("crush_observables.control_points[{i}]"),
                format!("{d} m is outside the curve's range [{lo}, {hi}] m"),
                "read the curve only where every crush reaches (below the platen's travel)",
            ));
        }
    }
    points.sort_by(f64::total_cmp);
    let names: Vec<String> = points.iter().map(|&d| curve_point_name(d)).collect();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(AnalysisError::invalid(
            "crush_observables.control_points",
            format!("two points are both named `{}`", w[0]),
            "give each displacement once (names are in whole micrometres)",
        ));
    }
    let analysis = curve.analyse(&config.curve)?;
    let mut values = Vec::new();
    for (d, name) in points.iter().zip(&names) {
        let load = curve.interpolate(*d).expect("checked inside the range");
        values.push(value(name.clone(), "load", "N", load));
    }
    values.push(value("load.peak", "peak_load", "N", analysis.peak.y));
    values.push(value("load.peak_displacement", "peak_displacement", "m", analysis.peak.x));
    values.push(value("load.stiffness", "initial_stiffness", "N/m", analysis.initial_stiffness.slope));
    values.push(value("load.work", "work", "J", work_to(curve, points.last().copied().unwrap_or(hi))));
    let mut censored = Vec::new();
    let largest = analysis.drops.iter().max_by(|a, b| a.size.total_cmp(&b.size));
    values.push(value("load.drop.largest", "load_drop", "N", largest.map_or(0.0, |d| d.size)));
    values.push(value("load.drop.largest_at", "load_drop_displacement", "m", largest.map_or(hi, |d| d.x_start)));
    if largest.is_none() {
        censored.push("load.drop.largest_at".to_string());
    }
    values.push(value("load.drop.count", "load_drop_count", "1", analysis.drops.len() as f64));
    let mut groups: Vec<&FirstBreak> = breaks.iter().collect();
    groups.sort_by(|a, b| a.group.cmp(&b.group));
    if let Some(w) = groups.windows(2).find(|w| w[0].group == w[1].group) {
        return Err(AnalysisError::invalid("crush breaks", format!("group `{}` is given twice", w[0].group), "give each group once"));
    }
    for g in &groups {
        if let Some(d) = g.displacement {
            crate::error::check_finite(|| format!("crush breaks: group {}", g.group), d)?;
        }
        let name = first_break_name(&g.group);
        if g.displacement.is_none() {
            censored.push(name.clone());
        }
        values.push(value(name, "first_break_displacement", "m", g.displacement.unwrap_or(hi)));
        values.push(value(break_count_name(&g.group), "broken_bonds", "1", g.broken as f64));
    }
    Ok(CrushObservables {
        values,
        control_points: points,
        groups: groups.iter().map(|g| g.group.clone()).collect(),
        censored,
        end_displacement: hi,
    })
}

/// `integral y dx` from the curve's start to `end` (inside its range), trapezoidal on
/// the samples and the last piece up to `end` interpolated.
fn work_to(curve: &Curve, end: f64) -> f64 {
    let mut w = 0.0;
    for i in 1..curve.len() {
        let (x0, x1, y0, y1) = (curve.x[i - 1], curve.x[i], curve.y[i - 1], curve.y[i]);
        if x1 <= end {
            w += 0.5 * (y0 + y1) * (x1 - x0);
        } else {
            if x0 < end {
                let ye = y0 + (y1 - y0) * (end - x0) / (x1 - x0);
                w += 0.5 * (y0 + ye) * (end - x0);
            }
            break;
        }
    }
    w
}

impl CrushObservables {
    /// The value named `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.iter().find(|v| v.name == name).map(|v| v.value)
    }

    /// The unit of `name`.
    pub fn unit(&self, name: &str) -> Option<&str> {
        self.values.iter().find(|v| v.name == name).map(|v| v.unit.as_str())
    }

    /// The loads at the control points \[N\], in displacement order.
    pub fn curve_loads(&self) -> Vec<f64> {
        self.control_points.iter().filter_map(|&d| self.get(&curve_point_name(d))).collect()
    }

    /// Every value as a scalar observable without uncertainty (one run).
    pub fn observables(&self) -> Vec<Observable> {
        self.values.iter().map(|v| Observable::scalar(&v.name, &v.kind, &v.unit, v.value, 0.0)).collect()
    }

    /// The grouped view for plots, from per-name `(value, uncertainty)`: the curve
    /// `load.curve` (control displacement \[m\] against load \[N\]); left out when a
    /// point is missing from `stat`.
    pub fn grouped(&self, stat: impl Fn(&str) -> Option<(f64, f64)>) -> Vec<Observable> {
        let pts: Option<Vec<(f64, f64)>> = self.control_points.iter().map(|&d| stat(&curve_point_name(d))).collect();
        match pts.filter(|p| !p.is_empty()) {
            Some(p) => vec![Observable {
                name: "load.curve".into(),
                kind: "load".into(),
                unit: Some("N".into()),
                x_unit: Some("m".into()),
                data: ObservableData::Curve {
                    x: self.control_points.clone(),
                    y: p.iter().map(|v| v.0).collect(),
                    uncertainty: p.iter().map(|v| v.1).collect(),
                },
            }],
            None => Vec::new(),
        }
    }
}

/// The simulated side of a comparison from replicate crushes: every named scalar as its
/// mean over the runs with the standard error as uncertainty ([`crate::replicates`]),
/// then the grouped view ([`CrushObservables::grouped`]) from the same numbers. The
/// first run's control points name the curve.
pub fn replicate_observables(runs: &[CrushObservables], stats: &[ReplicateStat]) -> Vec<Observable> {
    let mut out = stats_observables(stats);
    if let Some(first) = runs.first() {
        out.extend(first.grouped(|name| stats.iter().find(|s| s.name == name).map(|s| (s.mean, s.std_error))));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rises at 2000 N/m to 4 N at 2 mm, falls sharply to 2.5 N over 0.05 mm, rises
    /// at 900 N/m to 3.85 N at 3.55 mm, falls to 3.45 N (a smaller drop), then flat to
    /// 4 mm; sampled every 0.05 mm.
    fn analytic() -> Curve {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for k in 0..=80 {
            let d = k as f64 / 20000.0;
            let f = if k <= 40 {
                2000.0 * d
            } else if k <= 41 {
                2.5
            } else if k <= 71 {
                2.5 + 900.0 * (d - 2.05e-3)
            } else {
                3.45
            };
            x.push(d);
            y.push(f);
        }
        Curve::new(x, y).unwrap()
    }

    fn breaks() -> Vec<FirstBreak> {
        vec![
            FirstBreak { group: "D".into(), displacement: Some(2.05e-3), broken: 40 },
            FirstBreak { group: "B".into(), displacement: Some(3.6e-3), broken: 3 },
            FirstBreak { group: "A".into(), displacement: None, broken: 0 },
        ]
    }

    #[test]
    fn an_analytic_curve_reads_its_numbers() {
        let c = analytic();
        let o = measure(&c, &breaks(), &CrushObservableConfig::default()).unwrap();
        let close = |name: &str, want: f64| {
            let got = o.get(name).unwrap_or_else(|| panic!("no {name}"));
            assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "{name}: {got}, expected {want}");
        };
        // The load at the fixed points: 2000 N/m x d up to 2 mm, then 2.5 + 900 (d - 2.05 mm).
        close("load.curve.d0.5", 1.0);
        close("load.curve.d1", 2.0);
        close("load.curve.d2", 4.0);
        close("load.curve.d2.5", 2.905);
        close("load.curve.d3.5", 3.805);
        close("load.curve.d4", 3.45);
        close("load.peak", 4.0);
        close("load.peak_displacement", 2e-3);
        // Window [0.1, 0.5] of the peak: samples from 0.4 to 2 N, all on the 2000 N/m line.
        close("load.stiffness", 2000.0);
        // Work to 4 mm: 0.5 x 4 N x 2 mm = 4 mJ; 0.05 mm at (4 + 2.5)/2 = 0.1625 mJ;
        // 1.5 mm at (2.5 + 3.85)/2 = 4.7625 mJ; 0.05 mm at (3.85 + 3.45)/2 = 0.1825 mJ;
        // 0.4 mm at 3.45 N = 1.38 mJ.
        close("load.work", 4e-3 + 0.1625e-3 + 4.7625e-3 + 0.1825e-3 + 1.38e-3);
        // Two drops of at least 5 % of the peak (1.5 N and 0.4 N = 10 %), the largest at 2 mm.
        close("load.drop.largest", 1.5);
        close("load.drop.largest_at", 2e-3);
        close("load.drop.count", 2.0);
        close("break.first.D", 2.05e-3);
        close("break.first.B", 3.6e-3);
        close("break.count.D", 40.0);
        // A never broke: censored at the end, 4 mm.
        close("break.first.A", 4e-3);
        assert_eq!(o.censored, vec!["break.first.A".to_string()]);
        assert_eq!(o.groups, ["A", "B", "D"]);
        assert_eq!(o.end_displacement, 4e-3);
        assert_eq!(o.curve_loads().len(), 8);
        // The grouped curve holds the control points.
        let g = o.grouped(|n| o.get(n).map(|v| (v, 0.1)));
        assert_eq!(g.len(), 1);
        assert_eq!(g[0].name, "load.curve");
        assert_eq!(g[0].len(), 8);
        // The work to a control point inside a sample interval is interpolated.
        let cfg = CrushObservableConfig { control_points: vec![1.025e-3], ..Default::default() };
        let o = measure(&c, &breaks(), &cfg).unwrap();
        close_to(o.get("load.work").unwrap(), 0.5 * 2000.0 * 1.025e-3f64.powi(2));
    }

    fn close_to(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} against {b}");
    }

    #[test]
    fn a_curve_without_drops_censors_the_drop_at_the_end() {
        let c = Curve::new(vec![0.0, 1e-3, 2e-3, 3e-3, 4e-3], vec![0.0, 1.0, 2.0, 3.0, 4.0]).unwrap();
        let o = measure(&c, &[], &CrushObservableConfig::default()).unwrap();
        assert_eq!(o.get("load.drop.largest"), Some(0.0));
        assert_eq!(o.get("load.drop.count"), Some(0.0));
        assert_eq!(o.get("load.drop.largest_at"), Some(4e-3));
        assert_eq!(o.censored, vec!["load.drop.largest_at".to_string()]);
        assert!(o.values.iter().all(|v| v.value.is_finite()));
    }

    #[test]
    fn bad_settings_are_errors_naming_the_field() {
        let c = analytic();
        let with = |p: Vec<f64>| measure(&c, &breaks(), &CrushObservableConfig { control_points: p, ..Default::default() });
        assert!(with(vec![5e-3]).unwrap_err().to_string().contains("control_points[0]"));
        assert!(with(vec![1e-3, -1.0]).unwrap_err().to_string().contains("control_points[1]"));
        assert!(with(vec![1e-3, 1e-3]).unwrap_err().to_string().contains("load.curve.d1"));
        let twice = vec![breaks()[0].clone(), breaks()[0].clone()];
        assert!(measure(&c, &twice, &CrushObservableConfig::default()).unwrap_err().to_string().contains("group `D`"));
    }
}
