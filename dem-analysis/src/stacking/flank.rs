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
    fn flat_or_rising_profiles_have_no_flank() {
        let r: Vec<f64> = (0..10).map(|i| i as f64).collect();
        assert!(detect(&r, &[1.0; 10], 3, 0.0).is_err());
        assert!(detect(&r, &r, 3, 0.0).is_err());
        assert!(detect(&r[..2], &[2.0, 1.0], 3, 0.0).is_err());
        assert!(detect(&[0.0, 2.0, 1.0], &[3.0, 2.0, 1.0], 2, 0.0).is_err());
    }
}
