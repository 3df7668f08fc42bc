//! Stacking (repose) angle of a particle pile by radial slices, the study's method.
//!
//! The study (banana-straw DEM, Sec. 4) cut the simulated pile with radial measurement
//! slices every 60 degrees, fitted a straight line to each slice's surface contour and
//! averaged the slice angles; its physical experiment did the same on photographs. The
//! reference notes (surface-profile fit, Sec. 6) describe the deterministic version used
//! here:
//!
//! 1. **Axis and base.** The pile axis is given or found from the crest
//!    ([`Pile::find_axis`]); the base is given or taken as the lowest particle bottom.
//! 2. **Slices** ([`slices`]): the particles whose centres lie in a vertical half-band of
//!    set thickness starting at the axis, at each azimuth (default 0, 60, ..., 300).
//! 3. **Contour** ([`contour`]): per radial bin the highest point of the slice's particle
//!    silhouette ([`ContourRule::Envelope`], default), or the top or centre of the
//!    highest particle centred in the bin.
//! 4. **Flank window**: the straight part of the flank, between an inner fraction (which
//!    excludes the crest plateau) and an outer fraction (which excludes the toe) of the
//!    slice's toe radius, or between two fractions of the crest height.
//!    The toe radius is where the contour, walking outward from the crest, first comes
//!    down to `toe_height` above the base (one loose layer lying on the plate). Only points
//!    outward of the crest (the highest contour point) are fitted.
//! 5. **Fit** ([`fit`]): least-squares line `height = a + b * radius`; the slice angle is
//!    `atan(-b)` in degrees, reported with R^2 and the standard error of the angle.
//! 6. **Summary**: the mean and sample standard deviation over the slices (the study
//!    reports the mean as "the stacking angle").
//!
//! ```
//! use dem_analysis::stacking::{measure, StackingConfig};
//! // Particles of radius 1 mm lying tangent under a 30 degree cone (apex 60 mm high),
//! // along 72 rays: the contour is exactly straight.
//! let (r, h, tan) = (0.001, 0.06, 30f64.to_radians().tan());
//! let mut pos = Vec::new();
//! for ray in 0..72 {
//!     let phi = (ray as f64 * 5.0f64).to_radians();
//!     for k in 0..50 {
//!         let s = 0.002 * k as f64;
//!         let z = h - s * tan - r / 30f64.to_radians().cos();
//!         if z > r { pos.push([s * phi.cos(), s * phi.sin(), z]); }
//!     }
//! }
//! let n = pos.len();
//! let pile = dem_core::Snapshot::from_positions(pos, vec![r; n]);
//! let result = measure(&pile, &StackingConfig::default()).unwrap();
//! assert_eq!(result.slices.len(), 6);
//! assert!((result.mean_deg - 30.0).abs() < 1e-6);
//! ```

pub mod contour;
pub mod fit;
pub mod slices;

use std::path::Path;

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::measurement::{Observable, ObservableData};
use crate::pile::Pile;
pub use contour::{ContourPoint, ContourRule};
pub use fit::LineFit;

/// Which part of the contour counts as the straight flank.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "by", rename_all = "snake_case", deny_unknown_fields)]
pub enum FlankWindow {
    /// Points with `inner * toe_radius <= radius <= outer * toe_radius`, measured from the
    /// axis. Selecting on the independent variable keeps the slope unbiased by noise.
    Radius {
        /// Inner fraction of the toe radius (excludes the crest plateau).
        inner: f64,
        /// Outer fraction of the toe radius (excludes the toe).
        outer: f64,
    },
    /// Points between `lower` and `upper` fractions of the slice's crest height above the
    /// base, outward of the crest and inside the toe (the reference notes' 20-80 % rule).
    Height {
        /// Lower fraction of the crest height (excludes the toe).
        lower: f64,
        /// Upper fraction of the crest height (excludes the crest).
        upper: f64,
    },
}

impl Default for FlankWindow {
    fn default() -> Self {
        FlankWindow::Radius { inner: 0.2, outer: 0.8 }
    }
}

/// How to measure: slice directions and sizes, contour rule, flank window, axis and base.
/// Every length left `None` is derived from the particle size, so the defaults scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StackingConfig {
    /// Slice azimuths \[degrees\], 0 = `+x`, counter-clockwise from above.
    /// Default 0, 60, ..., 300 as in the study.
    pub azimuths_deg: Vec<f64>,
    /// Full width of each slice band \[m\]. Default: two mean particle diameters.
    pub slice_thickness: Option<f64>,
    /// Width of the radial bins of the contour \[m\]. Default: one mean particle diameter.
    pub bin_width: Option<f64>,
    /// Which particle height forms the contour.
    pub contour: ContourRule,
    /// The straight part of the flank that is fitted.
    pub flank: FlankWindow,
    /// Pile axis `[x, y]` \[m\]; found from the crest when `None`.
    pub axis: Option<[f64; 2]>,
    /// Height of the base plate \[m\]; the lowest particle bottom when `None`.
    pub base_height: Option<f64>,
    /// Height band below the highest top, as a fraction of the pile height, whose particles
    /// locate the axis (see [`Pile::find_axis`]). Default 0.1.
    pub axis_band_fraction: f64,
    /// A contour point whose top is at most this high above the base belongs to the toe
    /// \[m\]. Default: 1.5 mean diameters (a single layer on the plate tops out at one).
    pub toe_height: Option<f64>,
    /// Fewest contour points a slice's fit may use. Default 5.
    pub min_fit_points: usize,
}

impl Default for StackingConfig {
    fn default() -> Self {
        StackingConfig {
            azimuths_deg: (0..6).map(|k| 60.0 * k as f64).collect(),
            slice_thickness: None,
            bin_width: None,
            contour: ContourRule::default(),
            flank: FlankWindow::default(),
            axis: None,
            base_height: None,
            axis_band_fraction: 0.1,
            toe_height: None,
            min_fit_points: 5,
        }
    }
}

/// The lengths actually used (defaults resolved against the particle size), kept with the
/// result so a measurement can be repeated exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedConfig {
    /// Slice azimuths \[degrees\].
    pub azimuths_deg: Vec<f64>,
    /// Slice band width \[m\].
    pub slice_thickness: f64,
    /// Radial bin width \[m\].
    pub bin_width: f64,
    /// Contour rule.
    pub contour: ContourRule,
    /// Flank window.
    pub flank: FlankWindow,
    /// Toe height above the base \[m\].
    pub toe_height: f64,
    /// Fewest fit points.
    pub min_fit_points: usize,
}

/// One slice's measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SliceResult {
    /// Azimuth of the slice \[degrees\].
    pub azimuth_deg: f64,
    /// Stacking angle of this slice, `atan(-slope)` \[degrees\].
    pub angle_deg: f64,
    /// Standard error of the angle from the fit's slope standard error \[degrees\].
    pub angle_std_error_deg: f64,
    /// The fitted line `height = intercept + slope * radius`.
    pub fit: LineFit,
    /// Radial range `[from, to]` of the flank window that was fitted \[m\].
    pub window: [f64; 2],
    /// Toe radius of this slice \[m\].
    pub toe_radius: f64,
    /// Highest contour height of this slice \[m\] (absolute).
    pub crest_height: f64,
    /// Particles whose centres fall in the slice band.
    pub particles_in_slice: usize,
    /// The full contour, outward; `in_fit` marks the fitted points.
    pub contour: Vec<ContourPoint>,
}

/// The stacking angle of a pile: per-slice angles, their mean and spread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StackingResult {
    /// Pile axis `[x, y]` used \[m\].
    pub axis: [f64; 2],
    /// True when the axis was found from the data, false when given.
    pub axis_found: bool,
    /// Base height used \[m\].
    pub base_height: f64,
    /// Number of particles in the pile.
    pub particles: usize,
    /// Mean of the slice angles \[degrees\] (the study's "stacking angle").
    pub mean_deg: f64,
    /// Sample standard deviation of the slice angles \[degrees\] (0 for one slice).
    pub std_deg: f64,
    /// Smallest slice angle \[degrees\].
    pub min_deg: f64,
    /// Largest slice angle \[degrees\].
    pub max_deg: f64,
    /// One entry per azimuth, in the configured order.
    pub slices: Vec<SliceResult>,
    /// The configuration with defaults resolved.
    pub config: ResolvedConfig,
}

fn check_fraction(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(AnalysisError::invalid(
            format!("stacking.flank.{field}"),
            format!("{v} is not a fraction between 0 and 1"),
            "give the window bounds as fractions, e.g. inner = 0.2, outer = 0.8",
        ))
    }
}

fn positive(field: &str, v: Option<f64>, default: f64) -> Result<f64> {
    match v {
        None => Ok(default),
        Some(v) if v.is_finite() && v > 0.0 => Ok(v),
        Some(v) => Err(AnalysisError::invalid(
            format!("stacking.{field}"),
            format!("{v} is not a positive length"),
            "give a positive length in metres or leave it out for the particle-size default",
        )),
    }
}

impl StackingConfig {
    /// Checks the configuration and resolves the defaults against the pile's particle size.
    pub fn resolve(&self, mean_radius: f64) -> Result<ResolvedConfig> {
        if self.azimuths_deg.is_empty() {
            return Err(AnalysisError::invalid(
                "stacking.azimuths_deg",
                "no slice azimuth given",
                "list at least one azimuth, e.g. [0, 60, 120, 180, 240, 300]",
            ));
        }
        for (i, a) in self.azimuths_deg.iter().enumerate() {
            crate::error::check_finite(|| format!("stacking.azimuths_deg[{i}]"), *a)?;
        }
        match self.flank {
            FlankWindow::Radius { inner, outer } => {
                check_fraction("inner", inner)?;
                check_fraction("outer", outer)?;
                if inner >= outer {
                    return Err(AnalysisError::invalid(
                        "stacking.flank",
                        format!("inner = {inner} is not below outer = {outer}"),
                        "the window runs from the inner to the outer fraction; swap them",
                    ));
                }
            }
            FlankWindow::Height { lower, upper } => {
                check_fraction("lower", lower)?;
                check_fraction("upper", upper)?;
                if lower >= upper {
                    return Err(AnalysisError::invalid(
                        "stacking.flank",
                        format!("lower = {lower} is not below upper = {upper}"),
                        "the window runs from the lower to the upper fraction; swap them",
                    ));
                }
            }
        }
        if !(self.axis_band_fraction.is_finite() && self.axis_band_fraction > 0.0) {
            return Err(AnalysisError::invalid(
                "stacking.axis_band_fraction",
                format!("{} is not a positive fraction", self.axis_band_fraction),
                "use e.g. 0.1 (the top tenth of the pile locates the axis)",
            ));
        }
        if self.min_fit_points < 2 {
            return Err(AnalysisError::invalid(
                "stacking.min_fit_points",
                format!("{} is below 2", self.min_fit_points),
                "a line needs at least 2 points; 5 or more gives a meaningful R^2",
            ));
        }
        if let Some(a) = self.axis {
            crate::error::check_finite(|| "stacking.axis[0]".into(), a[0])?;
            crate::error::check_finite(|| "stacking.axis[1]".into(), a[1])?;
        }
        if let Some(b) = self.base_height {
            crate::error::check_finite(|| "stacking.base_height".into(), b)?;
        }
        let d = 2.0 * mean_radius;
        Ok(ResolvedConfig {
            azimuths_deg: self.azimuths_deg.clone(),
            slice_thickness: positive("slice_thickness", self.slice_thickness, 2.0 * d)?,
            bin_width: positive("bin_width", self.bin_width, d)?,
            contour: self.contour,
            flank: self.flank,
            toe_height: positive("toe_height", self.toe_height, 1.5 * d)?,
            min_fit_points: self.min_fit_points,
        })
    }
}

/// Measures the stacking angle of the pile in `snapshot` by radial slices.
///
/// Errors (never panics) on an empty pile, NaN coordinates, non-positive radii, a bad
/// configuration, or a slice too sparse to fit; each error names the slice or field.
/// See the [module docs](self) for the method and an example.
pub fn measure(snapshot: &Snapshot, config: &StackingConfig) -> Result<StackingResult> {
    let pile = Pile::from_snapshot(snapshot)?;
    measure_pile(&pile, config)
}

/// [`measure`] on a pile read from a file (particle CSV or VTK frame, see
/// [`crate::io::read_particles`]).
pub fn measure_file(path: &Path, config: &StackingConfig) -> Result<StackingResult> {
    let snapshot = crate::io::read_particles(path)?;
    measure(&snapshot, config)
}

/// [`measure`] on an already validated [`Pile`].
pub fn measure_pile(pile: &Pile, config: &StackingConfig) -> Result<StackingResult> {
    let ext = pile.extent();
    let rc = config.resolve(ext.mean_radius)?;
    let base = config.base_height.unwrap_or(ext.base_height);
    let (axis, axis_found) = match config.axis {
        Some(a) => (a, false),
        None => (pile.find_axis(base, config.axis_band_fraction), true),
    };
    let mut out = Vec::with_capacity(rc.azimuths_deg.len());
    for &az in &rc.azimuths_deg {
        out.push(measure_slice(pile, axis, base, az, &rc)?);
    }
    let n = out.len() as f64;
    let mean = out.iter().map(|s| s.angle_deg).sum::<f64>() / n;
    let var = if out.len() > 1 { out.iter().map(|s| (s.angle_deg - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    Ok(StackingResult {
        axis,
        axis_found,
        base_height: base,
        particles: pile.len(),
        mean_deg: mean,
        std_deg: var.sqrt(),
        min_deg: out.iter().map(|s| s.angle_deg).fold(f64::INFINITY, f64::min),
        max_deg: out.iter().map(|s| s.angle_deg).fold(f64::NEG_INFINITY, f64::max),
        slices: out,
        config: rc,
    })
}

fn measure_slice(pile: &Pile, axis: [f64; 2], base: f64, az: f64, rc: &ResolvedConfig) -> Result<SliceResult> {
    let slice_err = |problem: String, fix: &str| AnalysisError::Slice { azimuth_deg: az, problem, fix: fix.to_string() };
    let members = slices::select(pile, axis, az, rc.slice_thickness);
    if members.is_empty() {
        return Err(slice_err(
            format!("no particle centre lies in the {:.4} m wide band from the axis ({:.4}, {:.4})", rc.slice_thickness, axis[0], axis[1]),
            "check the axis (it must lie inside the pile) or widen slice_thickness",
        ));
    }
    let mut contour = contour::surface_contour(&members, &pile.id, rc.bin_width, rc.contour);
    // Crest: the highest contour point (the first one on ties, nearest the axis).
    let mut crest = 0;
    for (i, p) in contour.iter().enumerate() {
        if p.height > contour[crest].height {
            crest = i;
        }
    }
    if contour[crest].top - base <= rc.toe_height {
        return Err(slice_err(
            format!(
                "the highest particle top is {:.4} m above the base, not above the toe height {:.4} m",
                contour[crest].top - base,
                rc.toe_height
            ),
            "the slice holds no pile: check base_height and the axis, or lower toe_height",
        ));
    }
    let toe_index = contour
        .iter()
        .enumerate()
        .skip(crest + 1)
        .find(|(_, p)| p.top - base <= rc.toe_height)
        .map(|(i, _)| i - 1)
        .unwrap_or(contour.len() - 1);
    let toe_radius = contour[toe_index].radial;
    let crest_height = contour[crest].height;
    let (lo, hi) = match rc.flank {
        FlankWindow::Radius { inner, outer } => (inner * toe_radius, outer * toe_radius),
        FlankWindow::Height { .. } => (contour[crest].radial, toe_radius),
    };
    let (hmin, hmax) = match rc.flank {
        FlankWindow::Radius { .. } => (f64::NEG_INFINITY, f64::INFINITY),
        FlankWindow::Height { lower, upper } => (base + lower * (crest_height - base), base + upper * (crest_height - base)),
    };
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let crest_radial = contour[crest].radial;
    for p in contour.iter_mut().take(toe_index + 1) {
        if p.radial >= lo.max(crest_radial) && p.radial <= hi && p.height >= hmin && p.height <= hmax {
            p.in_fit = true;
            xs.push(p.radial);
            ys.push(p.height);
        }
    }
    if xs.len() < rc.min_fit_points {
        return Err(slice_err(
            format!(
                "only {} contour point(s) in the flank window (radius {:.4} to {:.4} m, toe at {:.4} m); at least {} needed",
                xs.len(),
                lo,
                hi,
                toe_radius,
                rc.min_fit_points
            ),
            "use narrower bins (bin_width), a thicker slice (slice_thickness) or a wider flank window",
        ));
    }
    let fit = fit::fit_line(&xs, &ys)?;
    let window = [xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max)];
    Ok(SliceResult {
        azimuth_deg: az,
        angle_deg: (-fit.slope).atan().to_degrees(),
        angle_std_error_deg: (fit.slope_std_error / (1.0 + fit.slope * fit.slope)).to_degrees(),
        fit,
        window,
        toe_radius,
        crest_height,
        particles_in_slice: members.len(),
        contour,
    })
}

impl StackingResult {
    /// The result as observables in the measurement format, so a simulated pile compares
    /// with a measured one through [`crate::compare()`]:
    ///
    /// - `name` (scalar): the mean angle, uncertainty = standard error of the mean over
    ///   the slices (`std / sqrt(n)`);
    /// - `{name}_per_slice` (vector labelled by azimuth): the slice angles, uncertainty =
    ///   each fit's angle standard error.
    ///
    /// Both have kind `stacking_angle` and unit `deg`.
    pub fn observables(&self, name: &str) -> Vec<Observable> {
        let n = self.slices.len() as f64;
        vec![
            Observable {
                name: name.to_string(),
                kind: "stacking_angle".into(),
                unit: Some("deg".into()),
                x_unit: None,
                data: ObservableData::Scalar { value: self.mean_deg, uncertainty: self.std_deg / n.sqrt() },
            },
            Observable {
                name: format!("{name}_per_slice"),
                kind: "stacking_angle".into(),
                unit: Some("deg".into()),
                x_unit: Some("deg".into()),
                data: ObservableData::Vector {
                    labels: self.slices.iter().map(|s| crate::measurement::format_label(s.azimuth_deg)).collect(),
                    values: self.slices.iter().map(|s| s.angle_deg).collect(),
                    uncertainty: self.slices.iter().map(|s| s.angle_std_error_deg).collect(),
                },
            },
        ]
    }
}
