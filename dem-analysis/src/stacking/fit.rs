//! Ordinary least-squares straight line `y = intercept + slope x`, solved with faer's QR
//! least-squares solver; used for the flank of each slice (the study fitted each contour
//! with a straight line) and for the initial stiffness of load curves.

use faer::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// A fitted straight line with its quality figures, so callers can judge the fit (R^2) and
/// propagate its precision (standard errors) instead of trusting a bare slope.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Slope `dy/dx`.
    pub slope: f64,
    /// Value at `x = 0`.
    pub intercept: f64,
    /// Coefficient of determination `1 - SS_res / SS_tot` (1 for a perfect fit; 1 as well
    /// when all `y` are equal and the fit reproduces them).
    pub r_squared: f64,
    /// Standard error of the slope, `sqrt(SS_res / (n - 2) / S_xx)` (0 when `n = 2`).
    pub slope_std_error: f64,
    /// Number of points used.
    pub n: usize,
}

/// Fits `y = intercept + slope x` by least squares.
///
/// The design matrix `[1, x - mean(x)]` is centred before the QR solve (faer
/// `Mat::qr().solve_lstsq`) so the fit stays well conditioned for coordinates far from
/// the origin.
///
/// ```
/// let fit = dem_analysis::stacking::fit::fit_line(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]).unwrap();
/// assert!((fit.slope - 2.0).abs() < 1e-12 && (fit.intercept - 1.0).abs() < 1e-12);
/// assert!((fit.r_squared - 1.0).abs() < 1e-12);
/// ```
pub fn fit_line(x: &[f64], y: &[f64]) -> Result<LineFit> {
    if x.len() != y.len() {
        return Err(AnalysisError::invalid("line fit", format!("{} x values for {} y values", x.len(), y.len()), "give one y per x"));
    }
    let n = x.len();
    if n < 2 {
        return Err(AnalysisError::invalid(
            "line fit",
            format!("{n} point(s); a straight line needs at least 2"),
            "widen the fit window or supply more data points",
        ));
    }
    if let Some(i) = x.iter().chain(y).position(|v| !v.is_finite()) {
        return Err(AnalysisError::invalid(
            "line fit",
            format!("value number {i} is not finite"),
            "remove NaN or infinite points before fitting",
        ));
    }
    let xm = x.iter().sum::<f64>() / n as f64;
    let ym = y.iter().sum::<f64>() / n as f64;
    let sxx: f64 = x.iter().map(|v| (v - xm).powi(2)).sum();
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    if sxx <= (1e-12 * scale).powi(2) * n as f64 {
        return Err(AnalysisError::invalid(
            "line fit",
            format!("all {n} points share the same x = {xm}"),
            "the slope is undefined; supply points spread along x",
        ));
    }
    let a = Mat::<f64>::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { x[i] - xm });
    let b = Mat::<f64>::from_fn(n, 1, |i, _| y[i] - ym);
    let sol = a.qr().solve_lstsq(&b);
    let slope = sol[(1, 0)];
    let intercept = ym + sol[(0, 0)] - slope * xm;
    let mut ss_res = 0.0;
    let mut ss_tot = 0.0;
    for (&xi, &yi) in x.iter().zip(y) {
        ss_res += (yi - intercept - slope * xi).powi(2);
        ss_tot += (yi - ym).powi(2);
    }
    let r_squared = if ss_tot > 0.0 { 1.0 - ss_res / ss_tot } else { 1.0 };
    let slope_std_error = if n > 2 { (ss_res / (n - 2) as f64 / sxx).sqrt() } else { 0.0 };
    Ok(LineFit { slope, intercept, r_squared, slope_std_error, n })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_line_far_from_origin() {
        // y = 7 - 0.5 x on x = 1000..1010: centring keeps the solve exact to rounding.
        let x: Vec<f64> = (0..11).map(|i| 1000.0 + i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| 7.0 - 0.5 * v).collect();
        let f = fit_line(&x, &y).unwrap();
        assert!((f.slope + 0.5).abs() < 1e-12);
        assert!((f.intercept - 7.0).abs() < 1e-9);
        assert!(f.slope_std_error < 1e-12);
    }

    #[test]
    fn known_residual_gives_known_r2() {
        // Points (0,0),(1,1),(2,0): slope 0, intercept 1/3, SS_res = 2/3, SS_tot = 2/3 -> R^2 = 0.
        let f = fit_line(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        assert!(f.slope.abs() < 1e-14);
        assert!((f.intercept - 1.0 / 3.0).abs() < 1e-14);
        assert!(f.r_squared.abs() < 1e-14);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        assert!(fit_line(&[1.0], &[1.0]).is_err());
        assert!(fit_line(&[1.0, 1.0, 1.0], &[0.0, 1.0, 2.0]).is_err());
        assert!(fit_line(&[0.0, f64::NAN], &[0.0, 1.0]).is_err());
        assert!(fit_line(&[0.0, 1.0], &[0.0]).is_err());
    }
}
