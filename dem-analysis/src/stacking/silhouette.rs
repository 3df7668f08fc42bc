//! The study's experimental estimator: three side views 120 degrees apart, the pile's
//! silhouette in each, a straight line fitted to its left and to its right flank (six
//! lines), and their mean.
//!
//! 1. **Views.** A camera stands at azimuth `view` (0 = on the `+x` side, counter-clockwise
//!    from above) and looks horizontally at the pile axis, orthographically. Its image
//!    has the horizontal coordinate `u = (p - axis) . e` with `e` the unit vector at
//!    azimuth `view + 90` (the camera's right) and the vertical `z`. Default views 0, 120,
//!    240 as in the study's three photographs.
//! 2. **Silhouette.** Every particle projects to a disc; the silhouette at `u` is the
//!    highest point of all discs, `max z_c + sqrt(r^2 - (u - u_c)^2)`, sampled every
//!    `sample_spacing` from the axis outward (`u = k * spacing`). Positions no disc covers
//!    are left out (so gaps between loose particles are not read as a dip to the plate).
//! 3. **Flanks.** The right half (`u >= 0`, the outline of the pile side facing azimuth
//!    `view + 90`) and the left half (`u <= 0`, facing `view - 90`) are profiles
//!    `(|u|, height)`; each goes through the same flank detection as a slice contour
//!    ([`super::flank`]: three-piece plateau/flank/toe least-squares fit, then a straight
//!    line between shoulder and toe less an edge margin), giving the flank angle
//!    `atan(-slope)`, the top radius and height.
//! 4. **Summary**: the six angles, their mean and sample standard deviation.
//!
//! The three default views' flanks face 90, 270, 210, 30, 330 and 150 degrees: between
//! the six default slices, not on them.
//!
//! **When it differs from the slices.** A slice sees one azimuth's contour, the profile in
//! a thin band through the axis. A silhouette is the outermost envelope of the whole pile
//! seen from the side: at each `u` the highest particle anywhere along the line of sight.
//! For an axisymmetric pile both give the meridian profile and the same angle (the tests
//! check it on cones, a frustum, an aproned heap and a steep column). Elsewhere the
//! silhouette flank facing `psi` is the envelope of all profiles in its half-space: for a
//! surface `z = H - s tan(theta(phi))` its slope is the minimum over `phi` within 90
//! degrees of `psi` of `tan(theta(phi)) / cos(phi - psi)`, never above the meridian's own.
//! So a lobe, a bump or a ridge anywhere behind the outline moves it out: the silhouette
//! top reads wider and higher, and the flank is steeper where the outline runs over a
//! steep lobe and shallower where a shallow side shows beside the meridian (on the
//! `30 + 10 cos(phi)` test pile: 28.0 degrees facing 90, against 30 in the slice there).
//! Read model and measurement by the same estimator.

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use super::fit::LineFit;
use super::{AxisRule, flank, resolve_axis};
use crate::error::{AnalysisError, Result};
use crate::pile::Pile;

/// Which flank of a view, as the camera sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The left half of the image (`u <= 0`), facing azimuth `view - 90`.
    Left,
    /// The right half of the image (`u >= 0`), facing azimuth `view + 90`.
    Right,
}

impl Side {
    /// `left` or `right`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// How to measure by silhouettes. Lengths left `None` derive from the particle size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SilhouetteConfig {
    /// Camera azimuths \[degrees\]. Default 0, 120, 240 (the study's three photographs).
    pub views_deg: Vec<f64>,
    /// Spacing of the silhouette samples along `u` \[m\]. Default: one mean particle radius.
    pub sample_spacing: Option<f64>,
    /// Length along the flank dropped at each end of the detected flank \[m\]. Default:
    /// one mean particle diameter.
    pub edge_margin: Option<f64>,
    /// Pile axis `[x, y]` \[m\]; found from the data by `axis_rule` when `None`.
    pub axis: Option<[f64; 2]>,
    /// How the axis is found when `axis` is `None`.
    pub axis_rule: AxisRule,
    /// Top band fraction used to find the axis (see [`Pile::find_axis_top_area`]).
    pub axis_band_fraction: f64,
    /// Height of the base plate \[m\]; the lowest particle bottom when `None`.
    pub base_height: Option<f64>,
    /// A silhouette whose highest point is at most this high above the base holds no pile
    /// \[m\]. Default: 1.5 mean diameters.
    pub toe_height: Option<f64>,
    /// Fewest silhouette points a flank line may use. Default 5.
    pub min_fit_points: usize,
}

impl Default for SilhouetteConfig {
    fn default() -> Self {
        SilhouetteConfig {
            views_deg: vec![0.0, 120.0, 240.0],
            sample_spacing: None,
            edge_margin: None,
            axis: None,
            axis_rule: AxisRule::default(),
            axis_band_fraction: 0.1,
            base_height: None,
            toe_height: None,
            min_fit_points: 5,
        }
    }
}

/// The lengths actually used, kept with the result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedSilhouetteConfig {
    /// Camera azimuths \[degrees\].
    pub views_deg: Vec<f64>,
    /// Sample spacing \[m\].
    pub sample_spacing: f64,
    /// Edge margin \[m\].
    pub edge_margin: f64,
    /// Toe height \[m\].
    pub toe_height: f64,
    /// Fewest fit points.
    pub min_fit_points: usize,
}

/// One point of a silhouette half-profile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    /// Distance `|u|` from the axis in the image \[m\].
    pub radial: f64,
    /// Silhouette height \[m\] (absolute).
    pub height: f64,
    /// Id of the particle whose disc forms the silhouette here.
    pub particle_id: u64,
    /// Whether the point entered the line fit.
    pub in_fit: bool,
}

/// One flank line of one view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlankLine {
    /// Camera azimuth \[degrees\].
    pub view_deg: f64,
    /// Left or right flank of the image.
    pub side: Side,
    /// Azimuth the flank faces, `view -+ 90` in `[0, 360)` \[degrees\].
    pub facing_deg: f64,
    /// Flank angle `atan(-slope)` \[degrees\].
    pub angle_deg: f64,
    /// Standard error of the angle \[degrees\].
    pub angle_std_error_deg: f64,
    /// The fitted line `height = intercept + slope * |u|` (absolute heights).
    pub fit: LineFit,
    /// Where the flank was read by height (a steep side, see [`flank::choose`]): the line
    /// `|u| = intercept + slope * (height above base)` that was fitted; `fit` is then the
    /// same line solved for the height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_fit: Option<LineFit>,
    /// Range `[from, to]` of `|u|` fitted \[m\].
    pub window: [f64; 2],
    /// Where the line reaches the top level \[m\].
    pub top_radius: f64,
    /// Top level above the base \[m\].
    pub top_height: f64,
    /// Where the line reaches the toe level \[m\].
    pub toe_radius: f64,
    /// The half-profile, outward.
    pub profile: Vec<ProfilePoint>,
}

impl FlankLine {
    /// `view 0 deg left` and the like.
    pub fn label(&self) -> String {
        format!("view {} deg {}", crate::measurement::format_label(self.view_deg), self.side.name())
    }
}

/// The silhouette measurement: six (in general `2 x views`) flank lines and their mean.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SilhouetteResult {
    /// Pile axis `[x, y]` used \[m\].
    pub axis: [f64; 2],
    /// True when the axis was found from the data.
    pub axis_found: bool,
    /// Base height used \[m\].
    pub base_height: f64,
    /// Number of particles.
    pub particles: usize,
    /// Mean of the flank angles \[degrees\].
    pub mean_deg: f64,
    /// Sample standard deviation of the flank angles \[degrees\].
    pub std_deg: f64,
    /// Smallest flank angle \[degrees\].
    pub min_deg: f64,
    /// Largest flank angle \[degrees\].
    pub max_deg: f64,
    /// Mean top radius \[m\].
    pub top_radius: f64,
    /// Mean top height above the base \[m\].
    pub top_height: f64,
    /// Left then right line of each view, views in the configured order.
    pub lines: Vec<FlankLine>,
    /// The configuration with defaults resolved.
    pub config: ResolvedSilhouetteConfig,
}

fn positive(field: &str, v: Option<f64>, default: f64, zero_ok: bool) -> Result<f64> {
    match v {
        None => Ok(default),
        Some(v) if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) => Ok(v),
        Some(v) => Err(AnalysisError::invalid(
            format!("silhouette.{field}"),
            format!("{v} is not a positive length"),
            "give a positive length in metres or leave it out for the particle-size default",
        )),
    }
}

impl SilhouetteConfig {
    /// Checks the configuration and resolves the defaults against the particle size.
    pub fn resolve(&self, mean_radius: f64) -> Result<ResolvedSilhouetteConfig> {
        if self.views_deg.is_empty() {
            return Err(AnalysisError::invalid("silhouette.views_deg", "no view given", "list the camera azimuths, e.g. [0, 120, 240]"));
        }
        for (i, a) in self.views_deg.iter().enumerate() {
            crate::error::check_finite(|| format!("silhouette.views_deg[{i}]"), *a)?;
        }
        if self.min_fit_points < 2 {
            return Err(AnalysisError::invalid(
                "silhouette.min_fit_points",
                format!("{} is below 2", self.min_fit_points),
                "a line needs at least 2 points; 5 or more gives a meaningful R^2",
            ));
        }
        if !(self.axis_band_fraction.is_finite() && self.axis_band_fraction > 0.0) {
            return Err(AnalysisError::invalid(
                "silhouette.axis_band_fraction",
                format!("{} is not a positive fraction", self.axis_band_fraction),
                "use e.g. 0.1",
            ));
        }
        if let Some(a) = self.axis {
            crate::error::check_finite(|| "silhouette.axis[0]".into(), a[0])?;
            crate::error::check_finite(|| "silhouette.axis[1]".into(), a[1])?;
        }
        if let Some(b) = self.base_height {
            crate::error::check_finite(|| "silhouette.base_height".into(), b)?;
        }
        let d = 2.0 * mean_radius;
        Ok(ResolvedSilhouetteConfig {
            views_deg: self.views_deg.clone(),
            sample_spacing: positive("sample_spacing", self.sample_spacing, mean_radius, false)?,
            edge_margin: positive("edge_margin", self.edge_margin, d, true)?,
            toe_height: positive("toe_height", self.toe_height, 1.5 * d, false)?,
            min_fit_points: self.min_fit_points,
        })
    }
}

/// Measures the stacking angle by silhouettes; see the [module docs](self).
///
/// Errors (never panics) on an empty or invalid pile, a bad configuration, or a flank
/// that cannot be detected; the error names the view and the side.
pub fn measure(snapshot: &Snapshot, config: &SilhouetteConfig) -> Result<SilhouetteResult> {
    measure_pile(&Pile::from_snapshot(snapshot)?, config)
}

/// [`measure`] on an already validated [`Pile`].
pub fn measure_pile(pile: &Pile, config: &SilhouetteConfig) -> Result<SilhouetteResult> {
    let ext = pile.extent();
    let rc = config.resolve(ext.mean_radius)?;
    let base = config.base_height.unwrap_or(ext.base_height);
    let (axis, axis_found) = resolve_axis(pile, config.axis, config.axis_rule, base, rc.toe_height, config.axis_band_fraction);
    let mut lines = Vec::with_capacity(2 * rc.views_deg.len());
    for &view in &rc.views_deg {
        let [left, right] = outline(pile, axis, view, rc.sample_spacing);
        let [left_edge, right_edge] = outer_edges(pile, axis, view, rc.sample_spacing, base);
        for (side, profile, edge) in [(Side::Left, left, left_edge), (Side::Right, right, right_edge)] {
            lines.push(measure_flank(view, side, profile, &edge, base, &rc)?);
        }
    }
    let n = lines.len() as f64;
    let mean = lines.iter().map(|l| l.angle_deg).sum::<f64>() / n;
    let var = if lines.len() > 1 { lines.iter().map(|l| (l.angle_deg - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    Ok(SilhouetteResult {
        axis,
        axis_found,
        base_height: base,
        particles: pile.len(),
        mean_deg: mean,
        std_deg: var.sqrt(),
        min_deg: lines.iter().map(|l| l.angle_deg).fold(f64::INFINITY, f64::min),
        max_deg: lines.iter().map(|l| l.angle_deg).fold(f64::NEG_INFINITY, f64::max),
        top_radius: lines.iter().map(|l| l.top_radius).sum::<f64>() / n,
        top_height: lines.iter().map(|l| l.top_height).sum::<f64>() / n,
        lines,
        config: rc,
    })
}

/// The silhouette of the pile seen from `view_deg`, as its left and right half-profiles
/// (`|u|` ascending; the sample at `u = 0` is in both).
pub fn outline(pile: &Pile, axis: [f64; 2], view_deg: f64, spacing: f64) -> [Vec<ProfilePoint>; 2] {
    let [ex, ey] = super::slices::direction(view_deg + 90.0);
    let mut best: std::collections::BTreeMap<i64, (f64, u64)> = Default::default();
    for (i, (p, &r)) in pile.position.iter().zip(&pile.radius).enumerate() {
        let u = (p[0] - axis[0]) * ex + (p[1] - axis[1]) * ey;
        let first = ((u - r) / spacing).ceil() as i64;
        let last = ((u + r) / spacing).floor() as i64;
        for k in first..=last {
            let d = k as f64 * spacing - u;
            if d.abs() < r {
                let h = p[2] + (r * r - d * d).sqrt();
                let e = best.entry(k).or_insert((f64::NEG_INFINITY, 0));
                if h > e.0 {
                    *e = (h, pile.id[i]);
                }
            }
        }
    }
    let point =
        |k: i64, (h, id): (f64, u64)| ProfilePoint { radial: (k as f64 * spacing).abs(), height: h, particle_id: id, in_fit: false };
    let right: Vec<ProfilePoint> = best.range(0..).map(|(&k, &v)| point(k, v)).collect();
    let left: Vec<ProfilePoint> = best.range(..=0).rev().map(|(&k, &v)| point(k, v)).collect();
    [left, right]
}

/// The outline's outer edge seen from `view_deg`, by height above `base`: for the left
/// and the right half of the image, the heights sampled every `spacing` and the
/// farthest `|u|` the silhouette reaches there ([`flank::side_profile`]).
pub fn outer_edges(pile: &Pile, axis: [f64; 2], view_deg: f64, spacing: f64, base: f64) -> [(Vec<f64>, Vec<f64>); 2] {
    let [ex, ey] = super::slices::direction(view_deg + 90.0);
    let discs = |sign: f64| {
        pile.position.iter().zip(&pile.radius).map(move |(p, &r)| (sign * ((p[0] - axis[0]) * ex + (p[1] - axis[1]) * ey), p[2] - base, r))
    };
    [flank::side_profile(discs(-1.0), spacing), flank::side_profile(discs(1.0), spacing)]
}

fn measure_flank(
    view: f64,
    side: Side,
    mut profile: Vec<ProfilePoint>,
    edge: &(Vec<f64>, Vec<f64>),
    base: f64,
    rc: &ResolvedSilhouetteConfig,
) -> Result<FlankLine> {
    let err = |problem: String, fix: &str| AnalysisError::Silhouette { view_deg: view, side: side.name().into(), problem, fix: fix.into() };
    let highest = profile.iter().map(|p| p.height).fold(f64::NEG_INFINITY, f64::max);
    if profile.is_empty() {
        return Err(err("no particle reaches this half of the image".into(), "check the axis (it must lie inside the pile's footprint)"));
    }
    if highest - base <= rc.toe_height {
        return Err(err(
            format!(
                "the highest silhouette point is {:.4} m above the base, not above the toe height {:.4} m",
                highest - base,
                rc.toe_height
            ),
            "the view shows no pile: check base_height and the axis, or lower toe_height",
        ));
    }
    let xs: Vec<f64> = profile.iter().map(|p| p.radial).collect();
    let ys: Vec<f64> = profile.iter().map(|p| p.height - base).collect();
    let by_radius = flank::detect(&xs, &ys, rc.min_fit_points, rc.edge_margin);
    // The same flank read by height (the outline's outer edge at each height), for a
    // steep side: up to the plateau the reading by radius found, or to the level of the
    // top where it found no flank.
    let height = highest - base;
    let top = match &by_radius {
        Ok(d) if flank::spans(d, height) => d.top_height,
        _ => flank::top_level(&ys, rc.toe_height),
    };
    let by_height = flank::by_height(&edge.0, &edge.1, rc.toe_height, top, rc.edge_margin, rc.min_fit_points);
    let chosen = flank::choose(by_radius, by_height, height).map_err(|e| {
        err(
            format!("flank detection on the {} silhouette point(s) failed: {}", profile.len(), e.0),
            "use a finer sample_spacing, or check the axis and base",
        )
    })?;
    let facing = (view + if side == Side::Right { 90.0 } else { -90.0 }).rem_euclid(360.0);
    let d = match chosen {
        flank::Flank::ByRadius(d) => d,
        flank::Flank::ByHeight(s) => {
            let mut fit = s.as_height_line();
            fit.intercept += base;
            let us: Vec<f64> = s.fit_indices.iter().map(|&i| edge.1[i]).collect();
            return Ok(FlankLine {
                view_deg: view,
                side,
                facing_deg: facing,
                angle_deg: s.angle_deg,
                angle_std_error_deg: s.angle_std_error_deg,
                fit,
                side_fit: Some(s.line),
                window: [us.iter().copied().fold(f64::INFINITY, f64::min), us.iter().copied().fold(f64::NEG_INFINITY, f64::max)],
                top_radius: s.top_radius,
                top_height: s.top_height,
                toe_radius: s.toe_radius,
                profile,
            });
        }
    };
    for &i in &d.fit_indices {
        profile[i].in_fit = true;
    }
    let mut fit = d.line;
    fit.intercept += base;
    Ok(FlankLine {
        view_deg: view,
        side,
        facing_deg: facing,
        angle_deg: (-fit.slope).atan().to_degrees(),
        angle_std_error_deg: (fit.slope_std_error / (1.0 + fit.slope * fit.slope)).to_degrees(),
        fit,
        side_fit: None,
        window: [xs[d.fit_indices[0]], xs[*d.fit_indices.last().unwrap_or(&0)]],
        top_radius: d.top_radius,
        top_height: d.top_height,
        toe_radius: d.toe_radius,
        profile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outline_of_two_spheres() {
        // Axis at the origin, camera at 0 deg: u runs along +y (its right).
        let pile = Pile { id: vec![5, 6], position: vec![[0.0, 0.0, 1.0], [3.0, 2.0, 0.5]], radius: vec![1.0, 0.5] };
        let [left, right] = outline(&pile, [0.0, 0.0], 0.0, 0.5);
        // Sphere 5 covers u in (-1, 1): samples -0.5, 0, 0.5; sphere 6 covers (1.5, 2.5): 2.0.
        assert_eq!(right.iter().map(|p| p.radial).collect::<Vec<_>>(), vec![0.0, 0.5, 2.0]);
        assert_eq!(left.iter().map(|p| p.radial).collect::<Vec<_>>(), vec![0.0, 0.5]);
        assert_eq!(right[0].height, 2.0);
        assert!((right[1].height - (1.0 + 0.75f64.sqrt())).abs() < 1e-15);
        assert_eq!((right[2].height, right[2].particle_id), (1.0, 6));
    }
}
