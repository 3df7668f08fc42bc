//! Flank detection: where the straight flank of a profile starts (the shoulder, where the
//! contour bends onto the top) and ends (the toe, where it bends onto the plate or onto
//! an apron of loose particles), shared by the slice and the silhouette estimators.
//!
//! **Method.** A profile (points `(radius, height)` ordered outward from the axis) is
//! fitted by least squares with the continuous three-piece model
//!
//! ```text
//! h(r) = top                              r <= r_s   (top plateau, horizontal)
//! h(r) = top - tan(theta) (r - r_s)       r_s <= r <= r_t   (flank)
//! h(r) = top - tan(theta) (r_t - r_s)     r >= r_t   (toe: plate, apron, strays)
//! ```
//!
//! For fixed breakpoints the model is linear in its two parameters (`top`, `tan(theta)`),
//! so the breakpoints are found by an exhaustive search over all pairs of profile points
//! (`r_s = r_a`, `r_t = r_b`), each pair solved in O(1) from prefix sums: O(n^2) for `n`
//! profile points, with no starting guess and no local minimum to fall into. A cone gives
//! `r_s` at the apex, a frustum or a cohesive flat-topped pile the plateau edge; a
//! monolayer apron or loose particles on the plate all lie on the toe piece, whatever
//! their extent, so they neither enter the flank nor stretch it (the fixed toe-radius
//! fractions of the older windows do both when the apron moves the "toe").
//!
//! The angle is then **not** taken from the three-piece fit but from an ordinary straight
//! line (the study's estimator) through the flank points between the breakpoints, less a
//! margin of `edge_margin` measured along the flank at each end: a heap of spheres rounds
//! its convex shoulder over about a particle radius, and least-squares breakpoints
//! assign the points next to a bend by their noise, so the margin keeps both out of the
//! slope. When the margin would leave fewer than the required points, it is dropped (a
//! short steep flank is measured on all its points rather than refused).
//!
//! The top height is the plateau level of the three-piece fit and the top radius is
//! where the fitted flank line reaches it (0 for a sharp cone); the toe radius is where
//! the line reaches the toe level.

use serde::{Deserialize, Serialize};

use super::fit::{LineFit, fit_line};
use crate::error::Result;

/// The outcome of flank detection on one profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlankDetection {
    /// Index of the shoulder breakpoint in the profile.
    pub shoulder_index: usize,
    /// Index of the toe breakpoint in the profile.
    pub toe_index: usize,
    /// Plateau level of the three-piece fit, height above the base \[m\].
    pub top_height: f64,
    /// Toe level of the three-piece fit, height above the base \[m\].
    pub toe_height: f64,
    /// Residual sum of squares of the three-piece fit \[m^2\].
    pub sse: f64,
    /// Indices of the points that enter the straight-line fit (ascending).
    pub fit_indices: Vec<usize>,
    /// Whether the end margins were applied (false: too few points, all flank points used).
    pub margin_applied: bool,
    /// The straight line fitted to the flank points, `height above base = a + b r`.
    pub line: LineFit,
    /// Where the line reaches the top level \[m\] (clamped at 0).
    pub top_radius: f64,
    /// Where the line reaches the toe level \[m\].
    pub toe_radius: f64,
}

/// Why a profile has no detectable flank, for the caller to wrap in an error naming the
/// slice or silhouette.
#[derive(Clone, Debug, PartialEq)]
pub struct NoFlank(pub String);

#[derive(Clone, Copy, Default)]
struct Prefix {
    n: f64,
    r: f64,
    rr: f64,
    h: f64,
    rh: f64,
}

/// Detects the flank of `(radial, height)` (heights above the base, ordered by ascending
/// radius) and fits its straight line.
///
/// `min_points` is the fewest points the flank line may use; `edge_margin` \[m\] is the
/// length along the flank dropped at each end (see the [module docs](self)).
pub fn detect(radial: &[f64], height: &[f64], min_points: usize, edge_margin: f64) -> Result<FlankDetection, NoFlank> {
    let n = radial.len();
    let min_points = min_points.max(2);
    if height.len() != n {
        return Err(NoFlank(format!("{n} radii for {} heights", height.len())));
    }
    if n < min_points {
        return Err(NoFlank(format!("the profile has {n} point(s); a flank needs at least {min_points}")));
    }
    if radial.iter().chain(height).any(|v| !v.is_finite()) || radial.windows(2).any(|w| w[1] < w[0]) {
        return Err(NoFlank("the profile is not finite and ordered by radius".into()));
    }
    // Prefix sums P[k] over points 0..k; radii taken relative to the first point to keep
    // the sums well conditioned.
    let r0 = radial[0];
    let mut p = vec![Prefix::default(); n + 1];
    let (mut sh, mut shh) = (0.0, 0.0);
    for i in 0..n {
        let (r, h) = (radial[i] - r0, height[i]);
        let q = p[i];
        p[i + 1] = Prefix { n: q.n + 1.0, r: q.r + r, rr: q.rr + r * r, h: q.h + h, rh: q.rh + r * h };
        sh += h;
        shh += h * h;
    }
    let range = |a: usize, b: usize| {
        let (x, y) = (p[b], p[a]);
        Prefix { n: x.n - y.n, r: x.r - y.r, rr: x.rr - y.rr, h: x.h - y.h, rh: x.rh - y.rh }
    };
    let nn = n as f64;
    let mut best: Option<(f64, usize, usize, f64, f64)> = None;
    for a in 0..n {
        let ra = radial[a] - r0;
        // Flank points a..=b: at least min_points of them.
        for (b, &rb) in radial.iter().enumerate().skip(a + min_points - 1) {
            let rb = rb - r0;
            let len = rb - ra;
            if len <= 0.0 {
                continue;
            }
            // u = 0 for i <= a, r_i - r_a for a < i < b, len for i >= b.
            let mid = range(a + 1, b);
            let beyond = range(b, n);
            let su = mid.r - mid.n * ra + beyond.n * len;
            let suu = mid.rr - 2.0 * ra * mid.r + mid.n * ra * ra + beyond.n * len * len;
            let suh = mid.rh - ra * mid.h + len * beyond.h;
            let det = nn * suu - su * su;
            if det <= 1e-300 {
                continue;
            }
            let c1 = (nn * suh - su * sh) / det;
            let c0 = (sh - c1 * su) / nn;
            if c1 >= 0.0 {
                continue;
            }
            let sse = (shh - c0 * sh - c1 * suh).max(0.0);
            if best.is_none_or(|(s, ..)| sse < s) {
                best = Some((sse, a, b, c0, c1));
            }
        }
    }
    let Some((sse, a, b, top, c1)) = best else {
        return Err(NoFlank(format!(
            "no descending flank of at least {min_points} points: the profile of {n} point(s) does not fall outward"
        )));
    };
    let toe_level = top + c1 * (radial[b] - radial[a]);
    // The margin along the flank, as a horizontal distance.
    let cos = 1.0 / (1.0 + c1 * c1).sqrt();
    let m = edge_margin.max(0.0) * cos;
    let inner: Vec<usize> = (a..=b).filter(|&i| radial[i] >= radial[a] + m && radial[i] <= radial[b] - m).collect();
    let (fit_indices, margin_applied) = if inner.len() >= min_points { (inner, true) } else { ((a..=b).collect(), false) };
    let xs: Vec<f64> = fit_indices.iter().map(|&i| radial[i]).collect();
    let ys: Vec<f64> = fit_indices.iter().map(|&i| height[i]).collect();
    let line = fit_line(&xs, &ys).map_err(|e| NoFlank(e.to_string()))?;
    if line.slope >= 0.0 {
        return Err(NoFlank(format!(
            "the line through the {} flank points (radius {:.4} to {:.4} m) does not fall outward (slope {:.4})",
            xs.len(),
            xs[0],
            xs[xs.len() - 1],
            line.slope
        )));
    }
    let top_radius = ((line.intercept - top) / -line.slope).max(0.0);
    let toe_radius = (line.intercept - toe_level) / -line.slope;
    Ok(FlankDetection {
        shoulder_index: a,
        toe_index: b,
        top_height: top,
        toe_height: toe_level,
        sse,
        fit_indices,
        margin_applied,
        line,
        top_radius,
        toe_radius,
    })
}

/// A flank read by height: the outer edge of the pile's side at each height, fitted as
/// `radius = a + b height`. Used where the flank is steep: a standing column's side is
/// a vertical line, which a profile of heights by radius cannot hold (its points pile
/// up in one or two radial bins), but a profile of radii by height samples evenly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideFlank {
    /// The straight line `radius = intercept + slope * (height above base)`.
    pub line: LineFit,
    /// Indices of the side-profile samples that entered the fit (ascending).
    pub fit_indices: Vec<usize>,
    /// Flank angle from the horizontal \[degrees\]: 90 for a vertical side, above 90 for
    /// an overhang.
    pub angle_deg: f64,
    /// Standard error of the angle \[degrees\].
    pub angle_std_error_deg: f64,
    /// Where the line reaches the top level \[m\].
    pub top_radius: f64,
    /// Top level above the base \[m\].
    pub top_height: f64,
    /// Where the line reaches the toe level \[m\].
    pub toe_radius: f64,
    /// Toe level above the base \[m\].
    pub toe_height: f64,
}

impl SideFlank {
    /// The same line written `height above base = a + b radius`, as
    /// [`FlankDetection::line`] is; a vertical side is given the slope -1e9.
    pub fn as_height_line(&self) -> LineFit {
        let b = self.line.slope;
        let b = if b.abs() < 1e-9 { -1e-9 } else { b };
        LineFit { slope: 1.0 / b, intercept: -self.line.intercept / b, ..self.line }
    }
}

/// The outer edge of a pile's side at heights `k * spacing` (ascending): for each disc
/// `(along, height, radius)` of a slice or an image half, the farthest point
/// `along + sqrt(r^2 - (h - height)^2)` at each sample height `h` it covers. Samples
/// no disc covers are left out.
pub fn side_profile(discs: impl IntoIterator<Item = (f64, f64, f64)>, spacing: f64) -> (Vec<f64>, Vec<f64>) {
    let mut best: std::collections::BTreeMap<i64, f64> = Default::default();
    for (along, z, r) in discs {
        let first = ((z - r) / spacing).ceil() as i64;
        let last = ((z + r) / spacing).floor() as i64;
        for k in first..=last {
            let d = k as f64 * spacing - z;
            if d.abs() < r {
                let e = along + (r * r - d * d).sqrt();
                let v = best.entry(k).or_insert(f64::NEG_INFINITY);
                *v = v.max(e);
            }
        }
    }
    best.into_iter().map(|(k, e)| (k as f64 * spacing, e)).unzip()
}

/// Fits the side profile (`height` ascending, above the base; `outer` the edge there)
/// between `toe + margin` and `top - margin`: the flank of a steep pile between the toe
/// and the shoulder, the rounded rim and foot left out as [`detect`] leaves them out.
/// When the margins would leave fewer than `min_points` samples they are dropped.
pub fn by_height(height: &[f64], outer: &[f64], toe: f64, top: f64, margin: f64, min_points: usize) -> Result<SideFlank, NoFlank> {
    let min_points = min_points.max(2);
    let window = |m: f64| -> Vec<usize> { (0..height.len()).filter(|&i| height[i] >= toe + m && height[i] <= top - m).collect() };
    let inner = window(margin.max(0.0));
    let fit_indices = if inner.len() >= min_points { inner } else { window(0.0) };
    if fit_indices.len() < min_points {
        return Err(NoFlank(format!(
            "{} side-profile sample(s) between the toe ({toe:.4} m) and the top ({top:.4} m); at least {min_points} needed",
            fit_indices.len()
        )));
    }
    let xs: Vec<f64> = fit_indices.iter().map(|&i| height[i]).collect();
    let ys: Vec<f64> = fit_indices.iter().map(|&i| outer[i]).collect();
    let line = fit_line(&xs, &ys).map_err(|e| NoFlank(e.to_string()))?;
    // dr/dh = b: the side rises at atan(1 / -b) from the horizontal, 90 degrees at b = 0.
    let angle = 1f64.atan2(-line.slope);
    Ok(SideFlank {
        line,
        angle_deg: angle.to_degrees(),
        angle_std_error_deg: (line.slope_std_error / (1.0 + line.slope * line.slope)).to_degrees(),
        top_radius: (line.intercept + line.slope * top).max(0.0),
        top_height: top,
        toe_radius: line.intercept + line.slope * toe,
        toe_height: toe,
        fit_indices,
    })
}

/// Whether a reading by radius falls at least half of `height` (the pile's highest point
/// above the base), as the pile's flank does. On a standing column's flat top the
/// three-piece fit finds a "flank" of a few degrees in the plateau's noise (2.9 degrees,
/// falling 0.5 of 31 mm, on the study's pile at 0.9 J/m^2), while the side, a drop of the
/// whole height, lies in one bin; [`choose`] then reads the side by height.
pub fn spans(d: &FlankDetection, height: f64) -> bool {
    d.top_height - d.toe_height >= 0.5 * height
}

/// The level of a column's top, for the reading by height where the reading by radius
/// found no flank (a standing side leaves a profile that is all top): the median of the
/// profile's heights above `toe`, so that a clump on the cap or a stray sphere does not
/// raise it (the highest point would take the clump's side into the flank). The highest
/// height when none lies above the toe.
pub fn top_level(heights: &[f64], toe: f64) -> f64 {
    let mut above: Vec<f64> = heights.iter().copied().filter(|&h| h > toe).collect();
    if above.is_empty() {
        return heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    }
    above.sort_by(f64::total_cmp);
    let n = above.len();
    if n % 2 == 1 { above[n / 2] } else { 0.5 * (above[n / 2 - 1] + above[n / 2]) }
}

/// The reading of a flank that was used.
#[derive(Clone, Debug, PartialEq)]
pub enum Flank {
    /// Heights by radius ([`detect`]).
    ByRadius(FlankDetection),
    /// Radii by height ([`by_height`]).
    ByHeight(SideFlank),
}

/// Picks the reading: by radius (the study's contour fit) unless the reading by height
/// holds more than twice its samples along the flank, that is where the side rises more
/// than twice as far as it runs (above about 63 degrees: each reading samples the flank
/// once a bin width, along its run or along its rise), so that the samples by radius
/// crowd into a few bins, or unless the reading by radius does not fall half the pile's
/// `height` ([`spans`]). One that failed yields to the other (a low pile whose side is
/// too short to read by height keeps its reading by radius, whatever it spans); both
/// failing is an error with both reasons.
pub fn choose(by_radius: Result<FlankDetection, NoFlank>, by_height: Result<SideFlank, NoFlank>, height: f64) -> Result<Flank, NoFlank> {
    match (by_radius, by_height) {
        (Ok(r), Ok(h)) if h.fit_indices.len() > 2 * r.fit_indices.len() || !spans(&r, height) => Ok(Flank::ByHeight(h)),
        (Ok(r), _) => Ok(Flank::ByRadius(r)),
        (Err(_), Ok(h)) => Ok(Flank::ByHeight(h)),
        (Err(r), Err(h)) => Err(NoFlank(format!("{}; read by height: {}", r.0, h.0))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frustum profile sampled every 0.5: plateau at 10 out to r = 4, flank of slope -2
    /// down to height 2 at r = 8, toe at 2 out to r = 12.
    fn frustum() -> (Vec<f64>, Vec<f64>) {
        let r: Vec<f64> = (0..=24).map(|i| 0.5 * i as f64).collect();
        let h = r.iter().map(|&x: &f64| (10.0 - 2.0 * (x - 4.0).max(0.0)).max(2.0)).collect();
        (r, h)
    }

    #[test]
    fn exact_frustum_breakpoints_and_line() {
        let (r, h) = frustum();
        let d = detect(&r, &h, 3, 0.0).unwrap();
        assert_eq!((d.shoulder_index, d.toe_index), (8, 16));
        assert!(d.sse < 1e-18);
        assert!((d.line.slope + 2.0).abs() < 1e-12 && (d.line.intercept - 18.0).abs() < 1e-12);
        assert!((d.top_height - 10.0).abs() < 1e-12 && (d.top_radius - 4.0).abs() < 1e-12);
        assert!((d.toe_height - 2.0).abs() < 1e-12 && (d.toe_radius - 8.0).abs() < 1e-12);
        // A margin of sqrt(5) along the flank is 1 horizontally: points at r = 5 .. 7 remain.
        let d = detect(&r, &h, 3, 5f64.sqrt()).unwrap();
        assert!(d.margin_applied);
        assert_eq!(d.fit_indices, (10..=14).collect::<Vec<_>>());
        // With 6 points required the margin is dropped and the 9 flank points are used.
        let d = detect(&r, &h, 6, 5f64.sqrt()).unwrap();
        assert!(!d.margin_applied);
        assert_eq!(d.fit_indices, (8..=16).collect::<Vec<_>>());
    }

    #[test]
    fn a_vertical_side_reads_ninety_degrees_by_height() {
        // Discs of radius 1 centred at along = 4 every 0.5 up to height 20: the side is the
        // vertical line along = 5. By radius there is no flank; by height, 90 degrees.
        let discs: Vec<(f64, f64, f64)> = (0..=40).map(|k| (4.0, 0.5 * k as f64, 1.0)).collect();
        let (h, e) = side_profile(discs.iter().copied(), 0.5);
        // Within the stack the edge is at 5; beyond its ends a cap's edge curves in.
        let inside: Vec<f64> = h.iter().zip(&e).filter(|(z, _)| (0.0..=20.0).contains(*z)).map(|(_, x)| *x).collect();
        assert!(inside.len() == 41 && inside.iter().all(|&x| (x - 5.0).abs() < 1e-12));
        assert!((e[0] - (4.0 + 0.75f64.sqrt())).abs() < 1e-12);
        let side = by_height(&h, &e, 1.0, 20.0, 1.0, 5).unwrap();
        assert!((side.angle_deg - 90.0).abs() < 1e-9, "{}", side.angle_deg);
        assert!((side.top_radius - 5.0).abs() < 1e-9 && (side.top_height - 20.0).abs() < 1e-12);
        assert!(side.as_height_line().slope.is_finite());
        // A side leaning in at 60 degrees: radius = 10 - h / tan(60).
        let t = 60f64.to_radians().tan();
        let h: Vec<f64> = (0..30).map(|k| 0.5 * k as f64).collect();
        let e: Vec<f64> = h.iter().map(|z| 10.0 - z / t).collect();
        let side = by_height(&h, &e, 0.0, 14.5, 0.0, 5).unwrap();
        assert!((side.angle_deg - 60.0).abs() < 1e-9);
        let line = side.as_height_line();
        assert!((line.slope + t).abs() < 1e-9 && (line.intercept - 10.0 * t).abs() < 1e-9);
        // A top of eight points at 20 with a clump of three at 26 on it: the level is 20.
        let top = [1.0, 20.0, 20.1, 19.9, 26.0, 26.0, 20.0, 26.0, 20.2, 19.8, 20.0];
        assert!((top_level(&top, 2.0) - 20.05).abs() < 1e-12);
        assert_eq!(top_level(&[0.5, 1.0], 2.0), 1.0);
        // Too short a side is refused, naming the window.
        assert!(by_height(&h[..3], &e[..3], 0.0, 1.0, 0.0, 5).unwrap_err().0.contains("at least 5"));
    }

    #[test]
    fn the_reading_by_height_wins_on_a_side_twice_as_high_as_wide() {
        let (r, h) = frustum();
        let radial = detect(&r, &h, 3, 0.0).unwrap();
        let n = radial.fit_indices.len();
        let side = |k: usize| SideFlank {
            fit_indices: (0..k).collect(),
            ..by_height(&[0.0, 1.0, 2.0], &[3.0, 2.0, 1.0], 0.0, 2.0, 0.0, 2).unwrap()
        };
        assert!(matches!(choose(Ok(radial.clone()), Ok(side(2 * n)), 10.0), Ok(Flank::ByRadius(_))));
        assert!(matches!(choose(Ok(radial), Ok(side(2 * n + 1)), 10.0), Ok(Flank::ByHeight(_))));
        assert!(matches!(choose(Err(NoFlank("flat".into())), Ok(side(2)), 10.0), Ok(Flank::ByHeight(_))));
        let both = choose(Err(NoFlank("flat".into())), Err(NoFlank("short".into())), 10.0).unwrap_err();
        assert_eq!(both.0, "flat; read by height: short");
    }

    #[test]
    fn a_flank_in_the_noise_of_a_plateau_yields_to_the_side() {
        // The frustum falls 8 of its 10: it spans the pile. A plateau at 10 with a dip of
        // 0.2 does not, and yields to a reading by height; with none, it stays.
        let (r, h) = frustum();
        assert!(spans(&detect(&r, &h, 3, 0.0).unwrap(), 10.0));
        let flat: Vec<f64> = r.iter().map(|&x| if x < 6.0 { 10.0 } else { 9.8 }).collect();
        let d = detect(&r, &flat, 3, 0.0).unwrap();
        assert!(!spans(&d, 10.0));
        let side = by_height(&[0.0, 1.0, 2.0], &[3.0, 2.0, 1.0], 0.0, 2.0, 0.0, 2).unwrap();
        assert!(matches!(choose(Ok(d.clone()), Ok(side), 10.0), Ok(Flank::ByHeight(_))));
        assert!(matches!(choose(Ok(d), Err(NoFlank("short".into())), 10.0), Ok(Flank::ByRadius(_))));
    }

    #[test]
    fn flat_or_rising_profiles_have_no_flank() {
        let r: Vec<f64> = (0..10).map(|i| i as f64).collect();
        assert!(detect(&r, &[1.0; 10], 3, 0.0).is_err());
        assert!(detect(&r, &r, 3, 0.0).is_err());
        assert!(detect(&r[..2], &[2.0, 1.0], 3, 0.0).is_err());
        assert!(detect(&[0.0, 2.0, 1.0], &[3.0, 2.0, 1.0], 2, 0.0).is_err());
    }
}
