//! Load-displacement curves: built from wall force records (the load cell of a crush
//! test), resampled onto a common grid, and summarised by peak load, initial stiffness,
//! sharp load drops and work done.
//!
//! ```
//! use dem_analysis::curve::{Curve, CurveOptions};
//! // Rises at 1000 N/m to 10 N at 10 mm, drops sharply to 6 N, rises again.
//! let x = vec![0.0, 0.002, 0.004, 0.006, 0.008, 0.010, 0.0101, 0.015, 0.020];
//! let y = vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 6.0, 8.0, 10.0];
//! let c = Curve::new(x, y).unwrap();
//! let a = c.analyse(&CurveOptions::default()).unwrap();
//! assert_eq!(a.peak.y, 10.0);
//! assert!((a.initial_stiffness.slope - 1000.0).abs() < 1e-9);
//! assert_eq!(a.drops.len(), 1);
//! assert!((a.drops[0].size - 4.0).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::stacking::fit::{LineFit, fit_line};

/// A sampled curve `y(x)`, e.g. load \[N\] versus platen displacement \[m\].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// Abscissae (displacement) \[m\].
    pub x: Vec<f64>,
    /// Ordinates (load) \[N\].
    pub y: Vec<f64>,
}

/// One force record of a wall, as an observer samples it during a run (plain data, so
/// records from another code can be built by hand).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WallForceRecord {
    /// Time \[s\].
    pub time: f64,
    /// A reference point of the wall (e.g. its centre) \[m\].
    pub position: [f64; 3],
    /// Total force the particles exert on the wall \[N\].
    pub force: [f64; 3],
}

/// The highest point of a curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Index of the sample.
    pub index: usize,
    /// Displacement at the peak.
    pub x: f64,
    /// Peak load.
    pub y: f64,
}

/// A sharp load drop: the load falls from a local maximum by a large amount over a short
/// displacement (in a crush test, the fracture of an envelope layer).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoadDrop {
    /// Index of the sample where the drop starts (the local maximum).
    pub start_index: usize,
    /// Index of the lowest sample of the drop.
    pub end_index: usize,
    /// Displacement at the start of the drop.
    pub x_start: f64,
    /// Displacement at the lowest sample.
    pub x_end: f64,
    /// Load at the start.
    pub y_start: f64,
    /// Lowest load of the drop.
    pub y_end: f64,
    /// Size of the drop, `y_start - y_end` (positive).
    pub size: f64,
    /// Size relative to the curve's peak load.
    pub relative_size: f64,
    /// Displacement from the start to the first sample within the rise tolerance of the
    /// lowest load: how sharp the drop is.
    pub span: f64,
}

/// Settings for [`Curve::analyse`]. Fractions refer to the curve's peak load so one
/// setting suits small and large specimens.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurveOptions {
    /// Initial stiffness: fit the rising branch between these fractions of the peak load.
    /// Default `[0.1, 0.5]`: above seating at the start, below damage near the peak.
    pub stiffness_window: [f64; 2],
    /// Smallest drop reported, as a fraction of the peak load. Default 0.05.
    pub min_drop_fraction: f64,
    /// Rises smaller than this fraction of the peak are noise inside a drop. Default 0.01.
    pub rise_tolerance_fraction: f64,
    /// Longest displacement span of a drop that still counts as sharp; `None` means 5 % of
    /// the curve's displacement range.
    pub max_drop_span: Option<f64>,
}

impl Default for CurveOptions {
    fn default() -> Self {
        CurveOptions { stiffness_window: [0.1, 0.5], min_drop_fraction: 0.05, rise_tolerance_fraction: 0.01, max_drop_span: None }
    }
}

/// Everything [`Curve::analyse`] finds, as plain data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveAnalysis {
    /// The peak load.
    pub peak: Peak,
    /// Line fitted to the initial rising branch; its slope is the initial stiffness \[N/m\].
    pub initial_stiffness: LineFit,
    /// Sharp load drops in order of displacement.
    pub drops: Vec<LoadDrop>,
    /// Work done, the integral of load over displacement (trapezoidal rule) \[J\].
    pub work: f64,
}

impl Curve {
    /// A curve from samples; errors on unequal lengths, fewer than two points or values
    /// that are not finite (naming the index).
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self> {
        if x.len() != y.len() {
            return Err(AnalysisError::invalid("curve", format!("{} x values for {} y values", x.len(), y.len()), "give one y per x"));
        }
        if x.len() < 2 {
            return Err(AnalysisError::invalid("curve", format!("{} point(s)", x.len()), "a curve needs at least two points"));
        }
        for (i, (a, b)) in x.iter().zip(&y).enumerate() {
            crate::error::check_finite(|| format!("curve.x[{i}]"), *a)?;
            crate::error::check_finite(|| format!("curve.y[{i}]"), *b)?;
        }
        Ok(Curve { x, y })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the curve has no sample.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Errors unless `x` never decreases (needed to interpolate), naming the first index
    /// that goes back.
    pub fn check_sorted(&self) -> Result<()> {
        for i in 1..self.x.len() {
            if self.x[i] < self.x[i - 1] {
                return Err(AnalysisError::invalid(
                    format!("curve.x[{i}]"),
                    format!("{} is below the previous value {}", self.x[i], self.x[i - 1]),
                    "sort the samples by x (Curve::sorted) or drop the unloading branch",
                ));
            }
        }
        Ok(())
    }

    /// The samples sorted by `x` (stable, so equal `x` keep their order).
    pub fn sorted(&self) -> Curve {
        let mut idx: Vec<usize> = (0..self.x.len()).collect();
        idx.sort_by(|&a, &b| self.x[a].total_cmp(&self.x[b]));
        Curve { x: idx.iter().map(|&i| self.x[i]).collect(), y: idx.iter().map(|&i| self.y[i]).collect() }
    }

    /// Linear interpolation at `x`; `None` outside the sampled range. Assumes sorted `x`.
    pub fn interpolate(&self, x: f64) -> Option<f64> {
        interpolate(&self.x, &self.y, x)
    }

    /// The curve linearly interpolated onto `grid`, which must lie inside the sampled
    /// range (see [`common_grid`]).
    pub fn resample(&self, grid: &[f64]) -> Result<Curve> {
        self.check_sorted()?;
        let mut y = Vec::with_capacity(grid.len());
        for (i, &g) in grid.iter().enumerate() {
            y.push(interpolate(&self.x, &self.y, g).ok_or_else(|| {
                AnalysisError::invalid(
                    format!("grid[{i}]"),
                    format!(
                        "{g} is outside the curve's range [{}, {}]",
                        self.x.first().copied().unwrap_or(f64::NAN),
                        self.x.last().copied().unwrap_or(f64::NAN)
                    ),
                    "resample inside the range covered by every curve (common_grid)",
                )
            })?);
        }
        Ok(Curve { x: grid.to_vec(), y })
    }

    /// The highest sample (the first one on ties).
    pub fn peak(&self) -> Result<Peak> {
        if self.is_empty() {
            return Err(AnalysisError::invalid("curve", "no sample", "give a curve with samples"));
        }
        let mut best = 0;
        for i in 1..self.y.len() {
            if self.y[i] > self.y[best] {
                best = i;
            }
        }
        Ok(Peak { index: best, x: self.x[best], y: self.y[best] })
    }

    /// Initial stiffness: a least-squares line through the samples before the peak whose
    /// load lies between `window[0]` and `window[1]` times the peak load.
    pub fn initial_stiffness(&self, window: [f64; 2]) -> Result<LineFit> {
        let peak = self.peak()?;
        if window[0].partial_cmp(&window[1]) != Some(std::cmp::Ordering::Less) {
            return Err(AnalysisError::invalid(
                "curve.stiffness_window",
                format!("[{}, {}] is not an increasing pair", window[0], window[1]),
                "give [lower, upper] fractions of the peak load, e.g. [0.1, 0.5]",
            ));
        }
        let (lo, hi) = (window[0] * peak.y, window[1] * peak.y);
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for i in 0..=peak.index {
            if self.y[i] >= lo && self.y[i] <= hi {
                xs.push(self.x[i]);
                ys.push(self.y[i]);
            }
        }
        if xs.len() < 2 {
            return Err(AnalysisError::invalid(
                "curve.initial_stiffness",
                format!("{} sample(s) between {lo} and {hi} on the rising branch", xs.len()),
                "sample the curve more finely or widen stiffness_window",
            ));
        }
        fit_line(&xs, &ys)
    }

    /// Work done `integral y dx` by the trapezoidal rule (in J for N and m).
    pub fn work(&self) -> f64 {
        self.x.windows(2).zip(self.y.windows(2)).map(|(x, y)| 0.5 * (y[0] + y[1]) * (x[1] - x[0])).sum()
    }

    /// Sharp load drops.
    ///
    /// A candidate drop starts at a sample after which the load decreases and follows the
    /// descent, tolerating rises of up to the rise tolerance (load-cell noise), until the
    /// load climbs more than the tolerance above the lowest load reached. Its size is the
    /// start load minus that minimum; its span runs from the start to the first sample
    /// within the tolerance of the minimum, so a noisy flat stretch after the fall does
    /// not lengthen it. It is reported when its size is at least `min_drop_fraction` of the
    /// peak and its span at most `max_drop_span`. A gentle decline leading straight into a
    /// fall counts as part of the drop's span.
    pub fn load_drops(&self, opts: &CurveOptions) -> Result<Vec<LoadDrop>> {
        let peak = self.peak()?;
        let scale = peak.y.abs();
        let tol = (opts.rise_tolerance_fraction * scale).max(0.0);
        let min_drop = opts.min_drop_fraction * scale;
        let range = self.x.iter().copied().fold(f64::NEG_INFINITY, f64::max) - self.x.iter().copied().fold(f64::INFINITY, f64::min);
        let max_span = opts.max_drop_span.unwrap_or(0.05 * range);
        let n = self.y.len();
        let mut drops = Vec::new();
        let mut i = 0;
        while i + 1 < n {
            if self.y[i + 1] >= self.y[i] {
                i += 1;
                continue;
            }
            let start = i;
            let mut min = i + 1;
            let mut j = i + 1;
            while j + 1 < n && self.y[j + 1] <= self.y[min] + tol {
                j += 1;
                if self.y[j] < self.y[min] {
                    min = j;
                }
            }
            let settled = (start + 1..=min).find(|&k| self.y[k] <= self.y[min] + tol).unwrap_or(min);
            let size = self.y[start] - self.y[min];
            let span = self.x[settled] - self.x[start];
            if size >= min_drop && size > 0.0 && span <= max_span {
                drops.push(LoadDrop {
                    start_index: start,
                    end_index: min,
                    x_start: self.x[start],
                    x_end: self.x[min],
                    y_start: self.y[start],
                    y_end: self.y[min],
                    size,
                    relative_size: if scale > 0.0 { size / scale } else { 0.0 },
                    span,
                });
            }
            i = min;
        }
        Ok(drops)
    }

    /// Peak, initial stiffness, sharp drops and work in one call.
    pub fn analyse(&self, opts: &CurveOptions) -> Result<CurveAnalysis> {
        Ok(CurveAnalysis {
            peak: self.peak()?,
            initial_stiffness: self.initial_stiffness(opts.stiffness_window)?,
            drops: self.load_drops(opts)?,
            work: self.work(),
        })
    }
}

/// Linear interpolation on sorted `xs`; `None` outside `[xs[0], xs[n-1]]`.
pub(crate) fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    let n = xs.len();
    if n == 0 || !x.is_finite() || x < xs[0] || x > xs[n - 1] {
        return None;
    }
    // First index with xs[k] >= x.
    let k = xs.partition_point(|&v| v < x);
    if k == 0 || xs[k] == x {
        return Some(ys[k]);
    }
    let (x0, x1, y0, y1) = (xs[k - 1], xs[k], ys[k - 1], ys[k]);
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// `n` evenly spaced points over the range every curve covers (the largest start to the
/// smallest end), so curves sampled differently can be compared point by point.
pub fn common_grid(curves: &[&Curve], n: usize) -> Result<Vec<f64>> {
    if curves.is_empty() || n < 2 {
        return Err(AnalysisError::invalid(
            "common_grid",
            format!("{} curve(s), {n} grid point(s)", curves.len()),
            "give at least one curve and two grid points",
        ));
    }
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for c in curves {
        c.check_sorted()?;
        lo = lo.max(c.x.first().copied().unwrap_or(f64::NAN));
        hi = hi.min(c.x.last().copied().unwrap_or(f64::NAN));
    }
    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return Err(AnalysisError::invalid(
            "common_grid",
            format!("the curves share no range (largest start {lo}, smallest end {hi})"),
            "compare curves that overlap in x",
        ));
    }
    Ok((0..n).map(|k| if k == n - 1 { hi } else { lo + (hi - lo) * k as f64 / (n - 1) as f64 }).collect())
}

/// A load-displacement curve from a wall's force records.
///
/// `direction` is the wall's direction of motion (e.g. `[0, 0, -1]` for a top platen
/// pressing down). Displacement is the wall's travel along it from the first record,
/// `(p - p_0) . d`; the load is the force component opposing the motion, `-F . d`, so a
/// specimen resisting compression gives positive load.
pub fn load_displacement(records: &[WallForceRecord], direction: [f64; 3]) -> Result<Curve> {
    let norm = (direction[0].powi(2) + direction[1].powi(2) + direction[2].powi(2)).sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(AnalysisError::invalid(
            "load_displacement.direction",
            format!("{direction:?} is not a usable direction"),
            "give the wall's direction of motion as a non-zero vector, e.g. [0, 0, -1]",
        ));
    }
    let d = direction.map(|v| v / norm);
    let Some(first) = records.first() else {
        return Err(AnalysisError::invalid("wall force records", "no record", "sample the wall force during the run"));
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let p0 = first.position;
    let x = records.iter().map(|r| dot([r.position[0] - p0[0], r.position[1] - p0[1], r.position[2] - p0[2]], d)).collect();
    let y = records.iter().map(|r| -dot(r.force, d)).collect();
    Curve::new(x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_range() {
        let c = Curve::new(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 6.0]).unwrap();
        assert_eq!(c.interpolate(2.0), Some(4.0));
        assert_eq!(c.interpolate(3.0), Some(6.0));
        assert_eq!(c.interpolate(3.5), None);
        assert!(c.resample(&[0.5, 4.0]).is_err());
    }

    #[test]
    fn work_of_triangle() {
        // Triangle of base 2 m and height 10 N: 10 J.
        let c = Curve::new(vec![0.0, 1.0, 2.0], vec![0.0, 10.0, 0.0]).unwrap();
        assert!((c.work() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn wall_records_to_curve() {
        let recs: Vec<WallForceRecord> = (0..4)
            .map(|k| WallForceRecord { time: k as f64, position: [0.0, 0.0, 1.0 - 0.1 * k as f64], force: [0.3, 0.0, 5.0 * k as f64] })
            .collect();
        let c = load_displacement(&recs, [0.0, 0.0, -2.0]).unwrap();
        for k in 0..4 {
            assert!((c.x[k] - 0.1 * k as f64).abs() < 1e-12);
            assert!((c.y[k] - 5.0 * k as f64).abs() < 1e-12);
        }
        assert!(load_displacement(&[], [0.0, 0.0, 1.0]).is_err());
        assert!(load_displacement(&recs, [0.0, 0.0, 0.0]).is_err());
    }
}
