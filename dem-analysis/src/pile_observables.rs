//! The named observables of a particle pile, for comparing a model with measurements and
//! for the missing-effect diagnosis: every figure a scalar with a fixed name, kind and
//! unit, so runs, seeds and measurement files line up by name.
//!
//! | name | unit | kind | what |
//! |---|---|---|---|
//! | `angle.slice.<k>` | deg | `stacking_angle` | the angle of radial slice `k` (`k = 0..5` at azimuths `60 k` degrees by default; [`crate::stacking`]) |
//! | `angle.mean` | deg | `stacking_angle` | the mean of the slice angles (the study's "stacking angle") |
//! | `angle.scatter` | deg | `stacking_angle_scatter` | the sample standard deviation of the slice angles (slice to slice, one pile) |
//! | `pile.height` | m | `pile_height` | the highest particle top above the base plate |
//! | `pile.footprint_radius` | m | `footprint_radius` | the radius about the pile axis holding 95 % of the particle centres above the floor layer |
//! | `pile.profile.r<mm>` | m | `height_profile` | the azimuthal mean surface height above the base at the fixed radius `<mm>` millimetres from the axis |
//!
//! Definitions (all about the pile axis and base that the stacking measurement uses:
//! given in [`PileObservableConfig::stacking`] or found from the data):
//!
//! - **Floor layer.** Particles whose centre lies less than `floor_layer` (default one
//!   mean particle diameter) above the base: the monolayer that rolls out over the plate
//!   (an apron) and the bottom layer of the pile. They are left out of the footprint, so
//!   a few grains rolling far across the plate do not move it.
//! - **Footprint radius.** The `footprint_fraction` quantile (default 0.95, linear
//!   interpolation between order statistics) of the horizontal distance of the particle
//!   centres above the floor layer from the axis. It is a particle-count quantile, not
//!   the geometric edge: for a uniformly filled cone of base radius `R` it is `0.865 R`
//!   (`3 x^2 - 2 x^3 = 0.95`), for a cylinder `0.975 R`. A stray on top of the pile
//!   moves it by at most one order statistic.
//! - **Height profile.** The surface height at a point is the highest particle top
//!   (`z + r`) among the particles centred within the square of one mean diameter
//!   around it, or within the square of two diameters where the first holds none (a
//!   loose or sparse surface), and 0 (the plate) where neither holds one; sampled on a
//!   square grid of points half a mean radius apart. A square of one diameter nearly
//!   always holds a centre inside a dense pile, so gaps between the top grains do not
//!   read as holes; on a flank of angle `theta` the window reads high by at most
//!   `d/2 tan(theta)` (`d tan(theta)` where the wide one is used): the uphill grain.
//!   The profile at radius `r_k` is the mean surface height above the base
//!   over the sample points with a distance from the axis in `[r_k - w/2, r_k + w/2]`
//!   (`w` = `profile_width`, default two mean diameters; at `r_k < w/2` the disc of
//!   radius `r_k + w/2`). The radii are fixed lengths, not fractions of the pile, so
//!   two piles (seeds, a model and a scan) are compared at the same places; default
//!   every 5 mm from 0 to 60 mm (the shipped pile scene removes particles beyond 60 mm).
//!   A radius is named in millimetres: `pile.profile.r0`, `pile.profile.r5`, ...,
//!   `pile.profile.r2.5` for 2.5 mm.
//! - **Height.** `max(z + r) - base`.
//!
//! [`PileObservables::grouped`] adds two views of the same numbers for plots: the
//! vector `angle.slices` (labelled by azimuth in degrees) and the curve `pile.profile`
//! (radius [m] against height [m]); a measurement that gives them gets overlay and
//! residual SVGs from [`crate::ComparisonReport::write`].
//!
//! ```
//! use dem_analysis::pile_observables::{measure, PileObservableConfig};
//! use dem_analysis::stacking::StackingConfig;
//! // A 30 degree cone of touching 1 mm particles along 90 rays, apex 40 mm high.
//! let (r, h, tan) = (0.001, 0.04, 30f64.to_radians().tan());
//! let mut pos = Vec::new();
//! for ray in 0..90 {
//!     let phi = (4.0 * ray as f64).to_radians();
//!     for k in 0..60 {
//!         let s = 0.002 * k as f64;
//!         let z = h - s * tan - r / 30f64.to_radians().cos();
//!         if z > r { pos.push([s * phi.cos(), s * phi.sin(), z]); }
//!     }
//! }
//! let n = pos.len();
//! let pile = dem_core::Snapshot::from_positions(pos, vec![r; n]);
//! let config = PileObservableConfig {
//!     stacking: StackingConfig { axis: Some([0.0, 0.0]), base_height: Some(0.0), ..Default::default() },
//!     ..Default::default()
//! };
//! let obs = measure(&pile, &config).unwrap();
//! assert!((obs.get("angle.mean").unwrap() - 30.0).abs() < 1e-6);
//! assert!(obs.get("angle.scatter").unwrap() < 1e-6);
//! assert_eq!(obs.get("angle.slice.3"), Some(obs.slice_angles_deg()[3]));
//! assert!((obs.get("pile.height").unwrap() - h).abs() < r);
//! // The profile follows the flank: 40 mm - 20 mm tan(30 deg) = 28.5 mm at r = 20 mm.
//! assert!((obs.get("pile.profile.r20").unwrap() - (h - 0.02 * tan)).abs() < r);
//! assert_eq!(obs.unit("pile.height"), Some("m"));
//! ```

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::measurement::{Observable, ObservableData, format_label};
use crate::pile::Pile;
pub use crate::replicates::ObservableValue;
use crate::replicates::{ReplicateStat, stats_observables};
use crate::stacking::{StackingConfig, StackingResult, measure_pile};

/// How the pile observables are measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PileObservableConfig {
    /// The stacking measurement (slices, axis, base); its axis and base are used for
    /// every observable.
    pub stacking: StackingConfig,
    /// Radii of the height profile \[m\], each named in millimetres. Default 0, 5, ...,
    /// 60 mm.
    pub profile_radii: Vec<f64>,
    /// Width of each profile annulus \[m\]. Default: two mean particle diameters.
    pub profile_width: Option<f64>,
    /// Fraction of the particles above the floor layer the footprint radius holds.
    /// Default 0.95.
    pub footprint_fraction: f64,
    /// A particle whose centre lies less than this above the base is in the floor layer
    /// \[m\]. Default: one mean particle diameter.
    pub floor_layer: Option<f64>,
}

impl Default for PileObservableConfig {
    fn default() -> Self {
        PileObservableConfig {
            stacking: StackingConfig::default(),
            profile_radii: (0..=12).map(|k| 0.005 * k as f64).collect(),
            profile_width: None,
            footprint_fraction: 0.95,
            floor_layer: None,
        }
    }
}

/// The observables of one pile, in a fixed order (slices, mean, scatter, height,
/// footprint, profile), with what was needed to measure them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PileObservables {
    /// The named values.
    pub values: Vec<ObservableValue>,
    /// Slice azimuths \[deg\], one per `angle.slice.<k>`.
    pub azimuths_deg: Vec<f64>,
    /// Profile radii \[m\], one per `pile.profile.r<mm>`.
    pub profile_radii: Vec<f64>,
    /// Axis used `[x, y]` \[m\].
    pub axis: [f64; 2],
    /// Base height used \[m\].
    pub base_height: f64,
    /// Particles in the pile.
    pub particles: usize,
    /// Particles above the floor layer (those the footprint counts).
    pub particles_above_floor: usize,
}

/// The name of the profile point at `radius` \[m\]: `pile.profile.r<mm>`.
///
/// ```
/// use dem_analysis::pile_observables::profile_name;
/// assert_eq!(profile_name(0.005), "pile.profile.r5");
/// assert_eq!(profile_name(0.0025), "pile.profile.r2.5");
/// ```
pub fn profile_name(radius: f64) -> String {
    format!("pile.profile.r{}", format_label((radius * 1e9).round() / 1e6))
}

/// The name of slice `k`: `angle.slice.<k>`.
pub fn slice_name(k: usize) -> String {
    format!("angle.slice.{k}")
}

fn value(name: impl Into<String>, kind: &str, unit: &str, v: f64) -> ObservableValue {
    ObservableValue { name: name.into(), kind: kind.into(), unit: unit.into(), value: v }
}

/// Measures the pile observables of `snapshot`; see the [module docs](self).
///
/// Errors (never panics) on an empty or invalid pile, a bad configuration, a slice the
/// stacking measurement cannot fit, or no particle above the floor layer.
pub fn measure(snapshot: &Snapshot, config: &PileObservableConfig) -> Result<PileObservables> {
    let pile = Pile::from_snapshot(snapshot)?;
    let stacking = measure_pile(&pile, &config.stacking)?;
    from_stacking(&pile, &stacking, config)
}

/// The observables of a pile whose stacking angle is measured already (`stacking` from
/// [`crate::stacking::measure_pile`] on `pile` with `config.stacking`).
pub fn from_stacking(pile: &Pile, stacking: &StackingResult, config: &PileObservableConfig) -> Result<PileObservables> {
    let ext = pile.extent();
    let d = 2.0 * ext.mean_radius;
    if !(config.footprint_fraction > 0.0 && config.footprint_fraction <= 1.0) {
        return Err(AnalysisError::invalid(
            "pile_observables.footprint_fraction",
            format!("{} is not a fraction in (0, 1]", config.footprint_fraction),
            "use e.g. 0.95",
        ));
    }
    let positive = |field: &str, v: Option<f64>, default: f64| -> Result<f64> {
        match v {
            None => Ok(default),
            Some(v) if v.is_finite() && v > 0.0 => Ok(v),
            Some(v) => Err(AnalysisError::invalid(
                format!("pile_observables.{field}"),
                format!("{v} is not a positive length"),
                "give a length in metres or leave it out for the particle-size default",
            )),
        }
    };
    let floor = positive("floor_layer", config.floor_layer, d)?;
    let width = positive("profile_width", config.profile_width, 2.0 * d)?;
    for (i, &r) in config.profile_radii.iter().enumerate() {
        if !(r.is_finite() && r >= 0.0) {
            return Err(AnalysisError::invalid(
                format!("pile_observables.profile_radii[{i}]"),
                format!("{r} is not a radius of 0 or more"),
                "give the radii in metres, e.g. [0.0, 0.005, 0.01]",
            ));
        }
    }
    let mut names: Vec<String> = config.profile_radii.iter().map(|&r| profile_name(r)).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(AnalysisError::invalid(
            "pile_observables.profile_radii",
            format!("two radii are both named `{}`", w[0]),
            "give each radius once (names are in whole micrometres)",
        ));
    }
    let base = stacking.base_height;
    let axis = stacking.axis;
    let mut values = Vec::new();
    for (k, s) in stacking.slices.iter().enumerate() {
        values.push(value(slice_name(k), "stacking_angle", "deg", s.angle_deg));
    }
    values.push(value("angle.mean", "stacking_angle", "deg", stacking.mean_deg));
    values.push(value("angle.scatter", "stacking_angle_scatter", "deg", stacking.std_deg));
    values.push(value("pile.height", "pile_height", "m", ext.top_height - base));
    // Footprint: quantile of the horizontal distances above the floor layer.
    let mut dist: Vec<f64> =
        pile.position.iter().filter(|p| p[2] - base >= floor).map(|p| (p[0] - axis[0]).hypot(p[1] - axis[1])).collect();
    if dist.is_empty() {
        return Err(AnalysisError::invalid(
            "pile",
            format!("no particle centre lies {floor:.4} m or more above the base {base:.4} m (the floor layer)"),
            "check the base height, or lower pile_observables.floor_layer",
        ));
    }
    dist.sort_by(f64::total_cmp);
    let above = dist.len();
    values.push(value("pile.footprint_radius", "footprint_radius", "m", quantile(&dist, config.footprint_fraction)));
    // Height profile on the sphere envelope.
    if !config.profile_radii.is_empty() {
        let reach = config.profile_radii.iter().fold(0.0f64, |m, &r| m.max(r)) + 0.5 * width;
        let mut map = HeightMap::new(pile, axis, base, reach, 0.5 * ext.mean_radius, d);
        // Where a window of one diameter holds no centre (a loose or sparse surface), the
        // window of two diameters.
        let wide = HeightMap::new(pile, axis, base, reach, 0.5 * ext.mean_radius, 2.0 * d);
        for (h, w) in map.heights.iter_mut().zip(&wide.heights) {
            if *h == 0.0 {
                *h = *w;
            }
        }
        for &r in &config.profile_radii {
            values.push(value(profile_name(r), "height_profile", "m", map.annulus_mean((r - 0.5 * width).max(0.0), r + 0.5 * width)));
        }
    }
    Ok(PileObservables {
        values,
        azimuths_deg: stacking.slices.iter().map(|s| s.azimuth_deg).collect(),
        profile_radii: config.profile_radii.clone(),
        axis,
        base_height: base,
        particles: pile.len(),
        particles_above_floor: above,
    })
}

/// The `q` quantile of sorted values, linear between order statistics
/// (`x[(n - 1) q]`).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let t = (sorted.len() - 1) as f64 * q;
    let i = t.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (t - i as f64) * (sorted[j] - sorted[i])
}

/// The surface height above the base on a square grid of sample points about the axis:
/// at each point the highest particle top (`z + r`) among the particles centred within
/// the `window` square around it.
struct HeightMap {
    step: f64,
    half: i64,
    heights: Vec<f64>,
}

impl HeightMap {
    fn new(pile: &Pile, axis: [f64; 2], base: f64, reach: f64, step: f64, window: f64) -> Self {
        let half = (reach / step).ceil() as i64 + 1;
        let side = (2 * half + 1) as usize;
        let mut heights = vec![0.0f64; side * side];
        let w = 0.5 * window;
        for (p, &r) in pile.position.iter().zip(&pile.radius) {
            let (x, y) = (p[0] - axis[0], p[1] - axis[1]);
            if x.abs() > reach + window || y.abs() > reach + window {
                continue;
            }
            let top = p[2] + r - base;
            let (i0, i1) = (((x - w) / step).ceil() as i64, ((x + w) / step).floor() as i64);
            let (j0, j1) = (((y - w) / step).ceil() as i64, ((y + w) / step).floor() as i64);
            for i in i0.max(-half)..=i1.min(half) {
                for j in j0.max(-half)..=j1.min(half) {
                    let k = (i + half) as usize * side + (j + half) as usize;
                    if top > heights[k] {
                        heights[k] = top;
                    }
                }
            }
        }
        HeightMap { step, half, heights }
    }

    /// Mean height over the grid points with `inner <= distance <= outer`.
    fn annulus_mean(&self, inner: f64, outer: f64) -> f64 {
        let side = (2 * self.half + 1) as usize;
        let (mut sum, mut n) = (0.0, 0usize);
        for i in -self.half..=self.half {
            for j in -self.half..=self.half {
                let d = (i as f64 * self.step).hypot(j as f64 * self.step);
                if d >= inner && d <= outer {
                    sum += self.heights[(i + self.half) as usize * side + (j + self.half) as usize];
                    n += 1;
                }
            }
        }
        if n == 0 { 0.0 } else { sum / n as f64 }
    }
}

impl PileObservables {
    /// The value named `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.iter().find(|v| v.name == name).map(|v| v.value)
    }

    /// The unit of `name`.
    pub fn unit(&self, name: &str) -> Option<&str> {
        self.values.iter().find(|v| v.name == name).map(|v| v.unit.as_str())
    }

    /// The slice angles \[deg\], in slice order.
    pub fn slice_angles_deg(&self) -> Vec<f64> {
        (0..self.azimuths_deg.len()).filter_map(|k| self.get(&slice_name(k))).collect()
    }

    /// Every value as a scalar observable without uncertainty (one run).
    pub fn observables(&self) -> Vec<Observable> {
        self.values.iter().map(|v| Observable::scalar(&v.name, &v.kind, &v.unit, v.value, 0.0)).collect()
    }

    /// The grouped views for plots, from per-name `(value, uncertainty)`: the vector
    /// `angle.slices` (labelled by azimuth in degrees) and the curve `pile.profile`
    /// (radius \[m\] against height \[m\]). Names missing from `stat` are left out.
    pub fn grouped(&self, stat: impl Fn(&str) -> Option<(f64, f64)>) -> Vec<Observable> {
        let mut out = Vec::new();
        let slices: Option<Vec<(f64, f64)>> = (0..self.azimuths_deg.len()).map(|k| stat(&slice_name(k))).collect();
        if let Some(s) = slices.filter(|s| !s.is_empty()) {
            out.push(Observable {
                name: "angle.slices".into(),
                kind: "stacking_angle".into(),
                unit: Some("deg".into()),
                x_unit: Some("deg".into()),
                data: ObservableData::Vector {
                    labels: self.azimuths_deg.iter().map(|&a| format_label(a)).collect(),
                    values: s.iter().map(|v| v.0).collect(),
                    uncertainty: s.iter().map(|v| v.1).collect(),
                },
            });
        }
        let mut radii = self.profile_radii.clone();
        radii.sort_by(f64::total_cmp);
        let profile: Option<Vec<(f64, f64)>> = radii.iter().map(|&r| stat(&profile_name(r))).collect();
        if let Some(p) = profile.filter(|p| !p.is_empty()) {
            out.push(Observable {
                name: "pile.profile".into(),
                kind: "height_profile".into(),
                unit: Some("m".into()),
                x_unit: Some("m".into()),
                data: ObservableData::Curve { x: radii, y: p.iter().map(|v| v.0).collect(), uncertainty: p.iter().map(|v| v.1).collect() },
            });
        }
        out
    }
}

/// The simulated side of a comparison from replicate runs of one pile set-up: every
/// named scalar as its mean over the runs with the standard error as uncertainty
/// ([`crate::replicates`]), then the grouped views ([`PileObservables::grouped`]) from
/// the same numbers. `runs` must be non-empty; the first run's azimuths and radii name
/// the groups.
pub fn replicate_observables(runs: &[PileObservables], stats: &[ReplicateStat]) -> Vec<Observable> {
    let mut out = stats_observables(stats);
    if let Some(first) = runs.first() {
        out.extend(first.grouped(|name| stats.iter().find(|s| s.name == name).map(|s| (s.mean, s.std_error))));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cone of slope `angle` filled with a simple cubic lattice of spheres of radius
    /// `r` (spacing 2r), every sphere under the surface `z = h - s tan`, plus a
    /// monolayer of `strays` particles on the plate from 1.2 to 2 foot radii.
    fn lattice_cone(angle: f64, h: f64, r: f64, strays: usize) -> (Snapshot, f64) {
        let tan = angle.to_radians().tan();
        let cos = angle.to_radians().cos();
        let foot = h / tan;
        let n = (foot / (2.0 * r)).ceil() as i64;
        let mut pos = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (2.0 * r * i as f64, 2.0 * r * j as f64);
                let s = x.hypot(y);
                let mut z = r;
                while z <= h - s * tan - r / cos {
                    pos.push([x, y, z]);
                    z += 2.0 * r;
                }
            }
        }
        for k in 0..strays {
            let phi = k as f64 * 2.399_963;
            let s = foot * (1.2 + 0.8 * (k as f64 / strays as f64));
            pos.push([s * phi.cos(), s * phi.sin(), r]);
        }
        let m = pos.len();
        (Snapshot::from_positions(pos, vec![r; m]), foot)
    }

    fn config() -> PileObservableConfig {
        PileObservableConfig {
            stacking: StackingConfig { axis: Some([0.0, 0.0]), base_height: Some(0.0), ..Default::default() },
            profile_radii: (0..=10).map(|k| 0.01 * k as f64).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn names_units_and_order() {
        let (pile, _) = lattice_cone(30.0, 0.04, 0.001, 0);
        let o = measure(&pile, &config()).unwrap();
        let names: Vec<&str> = o.values.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            &names[..10],
            [
                "angle.slice.0",
                "angle.slice.1",
                "angle.slice.2",
                "angle.slice.3",
                "angle.slice.4",
                "angle.slice.5",
                "angle.mean",
                "angle.scatter",
                "pile.height",
                "pile.footprint_radius"
            ]
        );
        assert_eq!(names[10], "pile.profile.r0");
        assert_eq!(names.last(), Some(&"pile.profile.r100"));
        assert_eq!(o.unit("angle.mean"), Some("deg"));
        assert_eq!(o.unit("pile.profile.r50"), Some("m"));
        assert_eq!(o.observables().len(), o.values.len());
        let g = o.grouped(|n| o.get(n).map(|v| (v, 0.1)));
        assert_eq!(g.iter().map(|x| x.name.as_str()).collect::<Vec<_>>(), ["angle.slices", "pile.profile"]);
        assert_eq!(g[1].len(), 11);
    }

    #[test]
    fn a_lattice_cone_reads_its_geometry() {
        let (r, h) = (0.001, 0.04);
        for angle in [20.0, 30.0, 40.0] {
            let (pile, _) = lattice_cone(angle, h, r, 0);
            let o = measure(&pile, &config()).unwrap();
            let tan = f64::tan(angle.to_radians());
            // A cubic lattice's surface is a staircase: the slices read its slope
            // within a degree.
            assert!((o.get("angle.mean").unwrap() - angle).abs() < 1.0, "{angle}: {:?}", o.get("angle.mean"));
            // Highest top: within a diameter of the apex.
            assert!((o.get("pile.height").unwrap() - h).abs() < 2.0 * r, "{angle}: {:?}", o.get("pile.height"));
            // Footprint: the centres fill a cone of height h' = h - r/cos - d above the
            // floor layer, slope tan; 95 % of a uniform cone lie within 0.8648 of its
            // base radius.
            let hp = h - r / angle.to_radians().cos() - 2.0 * r;
            let expect = 0.8648 * hp / tan;
            let got = o.get("pile.footprint_radius").unwrap();
            assert!((got - expect).abs() < 2.0 * r, "{angle}: footprint {got}, expected {expect}");
            // Profile on the flank: the lattice's surface is a staircase two radii high
            // under the cone, read through a window one diameter wide: within 3 radii.
            for k in 1..10 {
                let s = 0.01 * k as f64;
                let surface = (h - s * tan).max(0.0);
                if surface > 3.0 * r && s > 3.0 * r {
                    let got = o.get(&profile_name(s)).unwrap();
                    assert!((got - surface).abs() < 3.0 * r, "{angle} deg at {s}: {got} against {surface}");
                }
            }
            // Beyond the foot: the bare plate.
            if h / tan + 2.0 * r < 0.095 {
                assert_eq!(o.get("pile.profile.r100").unwrap(), 0.0, "{angle}");
            }
        }
    }

    #[test]
    fn the_footprint_ignores_a_rolled_out_floor_layer() {
        let (bare, _) = lattice_cone(30.0, 0.04, 0.001, 0);
        let (apron, _) = lattice_cone(30.0, 0.04, 0.001, 400);
        let a = measure(&bare, &config()).unwrap();
        let b = measure(&apron, &config()).unwrap();
        assert_eq!(a.get("pile.footprint_radius"), b.get("pile.footprint_radius"));
        assert_eq!(b.particles, a.particles + 400);
        assert_eq!(b.particles_above_floor, a.particles_above_floor);
    }

    #[test]
    fn bad_settings_are_errors_naming_the_field() {
        let (pile, _) = lattice_cone(30.0, 0.04, 0.001, 0);
        let mut c = config();
        c.footprint_fraction = 1.5;
        assert!(measure(&pile, &c).unwrap_err().to_string().contains("footprint_fraction"));
        let mut c = config();
        c.profile_radii = vec![0.01, 0.01];
        assert!(measure(&pile, &c).unwrap_err().to_string().contains("pile.profile.r10"));
        let mut c = config();
        c.floor_layer = Some(1.0);
        assert!(measure(&pile, &c).unwrap_err().to_string().contains("floor layer"));
    }
}
