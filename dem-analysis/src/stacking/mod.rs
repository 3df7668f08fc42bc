//! Stacking (repose) angle of a particle pile, by the study's two estimators.
//!
//! The study (banana-straw DEM, Sec. 4) measured its simulated piles by radial slices
//! every 60 degrees (a straight line fitted to each slice's surface contour, the slice
//! angles averaged) and its physical piles by three photographs 120 degrees apart (a line
//! fitted to the left and the right flank of each outline, six lines averaged). Both are
//! here, so model and measurement can be read the same way:
//!
//! - [`measure`] (this module): **radial slices**, the simulated side;
//! - [`silhouette::measure`]: **silhouettes**, the photographs; see [`silhouette`];
//! - [`measure_both`] runs both and gives the table rows, the `mean: X deg` line and the
//!   report files ([`both`]).
//!
//! # Radial slices
//!
//! 1. **Axis and base.** The pile axis is given (`axis`) or found from the data
//!    ([`AxisRule::TopArea`], default: the area centroid of the top of the height map,
//!    [`Pile::find_axis_top_area`]; [`AxisRule::Volume`] the volume centroid above the
//!    toe, for cohesive plugs with an uneven top; [`AxisRule::CrestParticles`] the older
//!    particle centroid near the crest); the base is given or taken as the lowest
//!    particle bottom.
//! 2. **Slices** ([`slices`]): the particles whose centres lie in a vertical half-band of
//!    set thickness starting at the axis, at each azimuth (default 0, 60, ..., 300).
//! 3. **Contour** ([`contour`]): per radial bin the highest point of the slice's particle
//!    silhouette ([`ContourRule::Envelope`], default), or the top or centre of the
//!    highest particle centred in the bin.
//! 4. **Flank** ([`FlankWindow`]). Default [`FlankWindow::Detect`]: the flank between the
//!    shoulder (where the contour bends onto the top) and the toe (where it bends onto the
//!    plate or an apron), found by a continuous three-piece least-squares fit (horizontal
//!    top, straight flank, horizontal toe) with the breakpoints searched exhaustively, then
//!    trimmed by an edge margin at both ends ([`flank`] has the details). It follows the
//!    flank on low heaps, cones, flat-topped cohesive piles and steep columns alike and
//!    reports the top's radius and height. A side that rises more than twice as far as
//!    it runs (above about 63 degrees, up to a standing column's 90) is read the other
//!    way round ([`flank::choose`]): the outer edge of a band twice the slice's width at
//!    each height, fitted as `radius = a + b * height` between the toe and the top
//!    ([`flank::by_height`], `side_fit` in the result), since by radius such a side falls
//!    into one or two bins. The silhouettes do the same with the outline's outer edge.
//!    The older windows stay available: a fixed fraction of the toe radius
//!    ([`FlankWindow::Radius`], the former default, which on a flat-topped pile fits
//!    mostly the top and reads far low: 13.9 instead of 30 degrees on the test frustum) or of the crest height ([`FlankWindow::Height`]); there the toe
//!    radius is where the contour, walking outward from the crest, first comes down to
//!    `toe_height` above the base, and only points outward of the crest are fitted.
//! 5. **Fit** ([`fit`]): least-squares line `height = a + b * radius` through the flank
//!    points; the slice angle is `atan(-b)` in degrees, reported with R^2 and the
//!    standard error of the angle.
//! 6. **Summary**: the mean and sample standard deviation over the slices (the study
//!    reports the mean as "the stacking angle"), and the mean top radius and height.
//!
//! # Slices or silhouettes
//!
//! A slice sees one azimuth's contour: the surface in a band two diameters wide through
//! the axis. A silhouette sees the outermost envelope of a whole half-space: at each
//! image position the highest particle anywhere along the line of sight. On an
//! axisymmetric pile both read the meridian profile and agree (within 0.5 degree on every
//! test pile). On a rough or asymmetric pile they differ, and not by chance: every
//! silhouette flank lies on or outside every profile behind it, so a lobe or a bump
//! anywhere moves the outline out and the silhouette top reads wider and higher. On the
//! test pile skewed as `30 + 10 cos(phi)` degrees the slices read their own azimuth's
//! 40 ... 20 degrees, while the silhouette flanks facing 90 and 270 degrees read 28.0
//! (the shallow side shows beside the 30 degree meridian) and those facing 30 and 330
//! read 37.9. Compare a model with a measurement by the same estimator.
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
//! // The axis is given: found from the data (the default) it lands within 0.1 mm of the
//! // origin on this ray-built pile, which moves the angles by 1e-4 degree.
//! let config = StackingConfig { axis: Some([0.0, 0.0]), ..Default::default() };
//! let result = measure(&pile, &config).unwrap();
//! assert_eq!(result.slices.len(), 6);
//! assert!((result.mean_deg - 30.0).abs() < 1e-6);
//! ```

pub mod both;
pub mod contour;
pub mod fit;
pub mod flank;
pub mod silhouette;
pub mod slices;

use std::path::Path;

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::measurement::{Observable, ObservableData};
use crate::pile::Pile;
pub use both::{AngleConfig, AngleTableRow, BothResult, measure_both, measure_both_file, table_rows, write_report};
pub use contour::{ContourPoint, ContourRule};
pub use fit::LineFit;
pub use flank::FlankDetection;
pub use silhouette::{SilhouetteConfig, SilhouetteResult};

/// Which part of the contour counts as the straight flank.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "by", rename_all = "snake_case", deny_unknown_fields)]
pub enum FlankWindow {
    /// The flank detected between the toe and the shoulder by a three-piece (plateau,
    /// flank, toe) least-squares fit, see [`flank`] (the default).
    Detect {
        /// Length along the flank dropped at each end of the detected flank \[m\].
        /// Default: one mean particle diameter.
        #[serde(default)]
        edge_margin: Option<f64>,
    },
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
        FlankWindow::Detect { edge_margin: None }
    }
}

/// How the pile axis is found when it is not given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisRule {
    /// Area centroid of the top of the pile's height map ([`Pile::find_axis_top_area`]):
    /// each column of the surface near the highest top counts once, however many
    /// particles it holds (the default: it lands on the apex of a cone however uneven
    /// its flanks).
    #[default]
    TopArea,
    /// Volume centroid of the pile's height map above the toe
    /// ([`Pile::find_axis_volume`]): every column of the surface, weighed by its height
    /// above the toe height. For a cohesive plug with an uneven top, where the top band
    /// holds only a clump; on a cone with uneven flanks it moves toward the shallow side
    /// (on a 30 +- 10 degree cone far enough to read a slice 4 degrees off).
    Volume,
    /// Centroid of the particles near the crest ([`Pile::find_axis`], the older rule).
    CrestParticles,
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
    /// Pile axis `[x, y]` \[m\]; found from the data by `axis_rule` when `None`.
    pub axis: Option<[f64; 2]>,
    /// How the axis is found when `axis` is `None`.
    pub axis_rule: AxisRule,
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
            axis_rule: AxisRule::default(),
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
    /// Edge margin of the detected flank \[m\] (0 unless the window is `detect`).
    #[serde(default)]
    pub edge_margin: f64,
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
    /// Where the flank was read by height (a steep side, see [`flank::choose`]): the line
    /// `radius = intercept + slope * (height above base)` that was fitted; `fit` is then
    /// the same line solved for the height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_fit: Option<LineFit>,
    /// Radial range `[from, to]` of the flank window that was fitted \[m\].
    pub window: [f64; 2],
    /// Toe radius of this slice \[m\]: with the `detect` window where the fitted line
    /// reaches the detected toe level, otherwise where the contour first comes down to
    /// the toe height.
    pub toe_radius: f64,
    /// Highest contour height of this slice \[m\] (absolute).
    pub crest_height: f64,
    /// Radius of the top \[m\]: where the fitted line reaches the top level (0 for a sharp
    /// cone, the plateau radius for a flat-topped pile).
    #[serde(default)]
    pub top_radius: f64,
    /// Height of the top above the base \[m\]: the plateau level of the three-piece fit
    /// (`detect` window) or the crest height above the base (other windows).
    #[serde(default)]
    pub top_height: f64,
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
    /// Mean over the slices of the top radius \[m\].
    #[serde(default)]
    pub top_radius: f64,
    /// Mean over the slices of the top height above the base \[m\].
    #[serde(default)]
    pub top_height: f64,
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
            FlankWindow::Detect { edge_margin } => {
                if let Some(m) = edge_margin
                    && !(m.is_finite() && m >= 0.0)
                {
                    return Err(AnalysisError::invalid(
                        "stacking.flank.edge_margin",
                        format!("{m} is not a length of 0 or more"),
                        "give the margin in metres (e.g. one particle diameter) or leave it out",
                    ));
                }
            }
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
            edge_margin: match self.flank {
                FlankWindow::Detect { edge_margin } => edge_margin.unwrap_or(d),
                _ => 0.0,
            },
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
    let (axis, axis_found) = resolve_axis(pile, config.axis, config.axis_rule, base, rc.toe_height, config.axis_band_fraction);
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
        top_radius: out.iter().map(|s| s.top_radius).sum::<f64>() / n,
        top_height: out.iter().map(|s| s.top_height).sum::<f64>() / n,
        slices: out,
        config: rc,
    })
}

/// The axis to use: the given one, or the one found by `rule`; the flag says "found".
pub(crate) fn resolve_axis(
    pile: &Pile,
    given: Option<[f64; 2]>,
    rule: AxisRule,
    base: f64,
    toe_height: f64,
    band_fraction: f64,
) -> ([f64; 2], bool) {
    match (given, rule) {
        (Some(a), _) => (a, false),
        (None, AxisRule::Volume) => (pile.find_axis_volume(base, base + toe_height, band_fraction), true),
        (None, AxisRule::TopArea) => (pile.find_axis_top_area(base, band_fraction), true),
        (None, AxisRule::CrestParticles) => (pile.find_axis(base, band_fraction), true),
    }
}

/// The slice band is widened this many times for the reading by height: a steep side
/// offers one or two surface spheres to a band two diameters wide at each height, too few
/// for its outer edge.
const SIDE_BAND: f64 = 2.0;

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
    let crest_height = contour[crest].height;
    if let FlankWindow::Detect { .. } = rc.flank {
        let xs: Vec<f64> = contour.iter().map(|p| p.radial).collect();
        let ys: Vec<f64> = contour.iter().map(|p| p.height - base).collect();
        let by_radius = flank::detect(&xs, &ys, rc.min_fit_points, rc.edge_margin);
        // The same flank read by height, for a steep side: up to the plateau the reading by
        // radius found, or to the level of the top where it found none across the pile.
        let height = crest_height - base;
        let top = match &by_radius {
            Ok(d) if flank::spans(d, height) => d.top_height,
            _ => flank::top_level(&ys, rc.toe_height),
        };
        let side_band = slices::select(pile, axis, az, SIDE_BAND * rc.slice_thickness);
        let (hs, outer) = flank::side_profile(side_band.iter().map(|m| (m.radial, m.z - base, m.r)), rc.bin_width);
        let by_height = flank::by_height(&hs, &outer, rc.toe_height, top, rc.edge_margin, rc.min_fit_points);
        let chosen = flank::choose(by_radius, by_height, height).map_err(|e| {
            slice_err(
                format!("flank detection on the {} contour point(s) failed: {}", contour.len(), e.0),
                "use narrower bins (bin_width) or a thicker slice (slice_thickness), or check the axis and base",
            )
        })?;
        let d = match chosen {
            flank::Flank::ByRadius(d) => d,
            flank::Flank::ByHeight(side) => {
                let mut fit = side.as_height_line();
                fit.intercept += base;
                let edge: Vec<f64> = side.fit_indices.iter().map(|&i| outer[i]).collect();
                return Ok(SliceResult {
                    azimuth_deg: az,
                    angle_deg: side.angle_deg,
                    angle_std_error_deg: side.angle_std_error_deg,
                    fit,
                    side_fit: Some(side.line),
                    window: [edge.iter().copied().fold(f64::INFINITY, f64::min), edge.iter().copied().fold(f64::NEG_INFINITY, f64::max)],
                    toe_radius: side.toe_radius,
                    crest_height,
                    top_radius: side.top_radius,
                    top_height: side.top_height,
                    particles_in_slice: members.len(),
                    contour,
                });
            }
        };
        for &i in &d.fit_indices {
            contour[i].in_fit = true;
        }
        let mut fit = d.line;
        fit.intercept += base;
        let window = [xs[d.fit_indices[0]], xs[*d.fit_indices.last().unwrap_or(&0)]];
        return Ok(SliceResult {
            azimuth_deg: az,
            angle_deg: (-fit.slope).atan().to_degrees(),
            angle_std_error_deg: (fit.slope_std_error / (1.0 + fit.slope * fit.slope)).to_degrees(),
            fit,
            side_fit: None,
            window,
            toe_radius: d.toe_radius,
            crest_height,
            top_radius: d.top_radius,
            top_height: d.top_height,
            particles_in_slice: members.len(),
            contour,
        });
    }
    let toe_index = contour
        .iter()
        .enumerate()
        .skip(crest + 1)
        .find(|(_, p)| p.top - base <= rc.toe_height)
        .map(|(i, _)| i - 1)
        .unwrap_or(contour.len() - 1);
    let toe_radius = contour[toe_index].radial;
    let (lo, hi) = match rc.flank {
        FlankWindow::Radius { inner, outer } => (inner * toe_radius, outer * toe_radius),
        _ => (contour[crest].radial, toe_radius),
    };
    let (hmin, hmax) = match rc.flank {
        FlankWindow::Height { lower, upper } => (base + lower * (crest_height - base), base + upper * (crest_height - base)),
        _ => (f64::NEG_INFINITY, f64::INFINITY),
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
            "use narrower bins (bin_width), a thicker slice (slice_thickness), a wider flank window, or the detected flank (flank.by = \"detect\")",
        ));
    }
    let fit = fit::fit_line(&xs, &ys)?;
    let window = [xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max)];
    // The top of a fixed window: the crest level, reached by the line at this radius.
    let top_radius = if fit.slope < 0.0 { ((fit.intercept - crest_height) / -fit.slope).max(0.0) } else { 0.0 };
    Ok(SliceResult {
        azimuth_deg: az,
        angle_deg: (-fit.slope).atan().to_degrees(),
        angle_std_error_deg: (fit.slope_std_error / (1.0 + fit.slope * fit.slope)).to_degrees(),
        fit,
        side_fit: None,
        window,
        toe_radius,
        crest_height,
        top_radius,
        top_height: crest_height - base,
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
