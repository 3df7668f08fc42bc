//! What a run produced, for a bed of particles resting under gravity: how high it is,
//! how densely packed, and whether it has settled.
//!
//! * **Height**: "up" is against gravity (z when there is none). The bed's bottom is the
//!   lowest bottom of a free (not frozen) particle; its top is the 95th percentile of
//!   their tops, so a few grains bouncing above the surface do not raise it.
//! * **Solid fraction**: the volume of free particles between 20 % and 80 % of the bed
//!   height (spheres cut exactly at the two planes) over the volume of that slab of the
//!   bed's footprint (the convex hull of their centres in the plane, grown by the mean
//!   radius). Away from the floor and the loose surface, this is the packing of the
//!   bulk; a box or a cylinder is measured to within its wall layer.
//! * **Settled**: the kinetic energy of the free particles (translation and rotation)
//!   against the energy that would lift each of them by its own diameter,
//!   sum m |g| 2r. Below [`SETTLED_RATIO`] the bed is at rest: a 2 mm bead then moves at
//!   about 0.6 mm/s.

use dem_core::Snapshot;

use crate::error::{AnalysisError, Result};

/// Kinetic over lift energy below which a bed counts as settled.
pub const SETTLED_RATIO: f64 = 1e-5;

/// A bed's height, packing and state of rest.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bed {
    /// Free particles measured.
    pub particles: usize,
    /// Frozen particles left out (a floor of fixed spheres, for instance).
    pub frozen: usize,
    /// Height of the bed's bottom along "up" [m].
    pub bottom: f64,
    /// Height of its top (95th percentile of particle tops) [m].
    pub top: f64,
    /// `top - bottom` [m].
    pub height: f64,
    /// Mean particle radius [m].
    pub mean_radius: f64,
    /// Solid fraction of the bulk (20-80 % of the height); `None` for a bed less than
    /// three particle diameters high, whose "bulk" would be its boundary layers.
    pub solid_fraction: Option<f64>,
    /// Kinetic energy of the free particles [J].
    pub kinetic_energy: f64,
    /// Energy to lift each free particle by its diameter [J] (0 without gravity).
    pub lift_energy: f64,
    /// Whether `kinetic_energy / lift_energy < SETTLED_RATIO`; `None` without gravity.
    pub settled: Option<bool>,
}

impl Bed {
    /// Kinetic over lift energy (`NaN` without gravity).
    pub fn rest_ratio(&self) -> f64 {
        if self.lift_energy > 0.0 { self.kinetic_energy / self.lift_energy } else { f64::NAN }
    }
}

/// Measures the bed of `s`'s free particles; `mass[i]` of particle `i` [kg] (0 or
/// infinite: frozen, left out), `kinetic[i]` its kinetic energy [J], `gravity` [m/s^2].
///
/// ```
/// use dem_analysis::bed;
/// // A cubic lattice of 1 mm beads, 10 x 10 x 10, at rest: solid fraction pi/6.
/// let (r, n) = (0.001, 10);
/// let mut pos = Vec::new();
/// for i in 0..n { for j in 0..n { for k in 0..n {
///     pos.push([(2 * i + 1) as f64 * r, (2 * j + 1) as f64 * r, (2 * k + 1) as f64 * r]);
/// }}}
/// let s = dem_core::Snapshot::from_positions(pos, vec![r; 1000]);
/// let b = bed::measure(&s, &vec![1e-5; 1000], &vec![0.0; 1000], [0.0, 0.0, -9.81]).unwrap();
/// assert!((b.height - 0.02).abs() < 1e-12);
/// let phi = b.solid_fraction.unwrap();
/// assert!((phi - std::f64::consts::PI / 6.0).abs() < 0.02, "{phi}");
/// assert_eq!(b.settled, Some(true));
/// ```
pub fn measure(s: &Snapshot, mass: &[f64], kinetic: &[f64], gravity: [f64; 3]) -> Result<Bed> {
    let n = s.len();
    for (name, len) in [("mass", mass.len()), ("kinetic", kinetic.len())] {
        if len != n {
            return Err(AnalysisError::Invalid {
                what: format!("bed {name}"),
                problem: format!("holds {len} values for {n} particles"),
                fix: "give one value per particle of the snapshot".into(),
            });
        }
    }
    let g = (gravity[0] * gravity[0] + gravity[1] * gravity[1] + gravity[2] * gravity[2]).sqrt();
    let up = if g > 0.0 { [-gravity[0] / g, -gravity[1] / g, -gravity[2] / g] } else { [0.0, 0.0, 1.0] };
    let (e1, e2) = plane_basis(up);
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let free: Vec<usize> = (0..n).filter(|&i| mass[i].is_finite() && mass[i] > 0.0 && s.radius[i] > 0.0).collect();
    if free.is_empty() {
        return Err(AnalysisError::Invalid {
            what: "bed".into(),
            problem: format!("none of the {n} particles is free (every mass is 0 or infinite)"),
            fix: "measure a state with particles that move".into(),
        });
    }
    let h: Vec<f64> = free.iter().map(|&i| dot(&s.position[i], &up)).collect();
    let r: Vec<f64> = free.iter().map(|&i| s.radius[i]).collect();
    let bottom = h.iter().zip(&r).map(|(h, r)| h - r).fold(f64::INFINITY, f64::min);
    let mut tops: Vec<f64> = h.iter().zip(&r).map(|(h, r)| h + r).collect();
    tops.sort_by(f64::total_cmp);
    let top = tops[((0.95 * (tops.len() - 1) as f64).round() as usize).min(tops.len() - 1)];
    let height = top - bottom;
    let mean_radius = r.iter().sum::<f64>() / r.len() as f64;
    let solid_fraction = (height >= 6.0 * mean_radius).then(|| {
        let (a, b) = (bottom + 0.2 * height, bottom + 0.8 * height);
        let mut volume = 0.0;
        let mut centres = Vec::new();
        for (k, &i) in free.iter().enumerate() {
            let v = sphere_slab_volume(h[k], r[k], a, b);
            if v > 0.0 {
                volume += v;
                centres.push([dot(&s.position[i], &e1), dot(&s.position[i], &e2)]);
            }
        }
        let hull = convex_hull(centres);
        let area = polygon_area(&hull) + perimeter(&hull) * mean_radius + std::f64::consts::PI * mean_radius * mean_radius;
        volume / (area * (b - a))
    });
    let kinetic_energy: f64 = free.iter().map(|&i| kinetic[i]).sum();
    let lift_energy: f64 = free.iter().map(|&i| mass[i] * g * 2.0 * s.radius[i]).sum();
    let settled = (lift_energy > 0.0).then(|| kinetic_energy / lift_energy < SETTLED_RATIO);
    Ok(Bed {
        particles: free.len(),
        frozen: n - free.len(),
        bottom,
        top,
        height,
        mean_radius,
        solid_fraction,
        kinetic_energy,
        lift_energy,
        settled,
    })
}

/// Two unit vectors spanning the plane normal to `up`.
fn plane_basis(up: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if up[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let e2 = cross(up, helper);
    let norm = (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]).sqrt();
    let e2 = [e2[0] / norm, e2[1] / norm, e2[2] / norm];
    (cross(e2, up), e2)
}

/// Volume of the sphere of centre height `c` and radius `r` between heights `a` and `b`.
fn sphere_slab_volume(c: f64, r: f64, a: f64, b: f64) -> f64 {
    let (lo, hi) = (a.max(c - r), b.min(c + r));
    if hi <= lo {
        return 0.0;
    }
    let f = |t: f64| r * r * (t - c) - (t - c).powi(3) / 3.0;
    std::f64::consts::PI * (f(hi) - f(lo))
}

/// The convex hull of points, counter-clockwise (Andrew's monotone chain).
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let turn = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in points {
            while hull.len() >= start + 2 && turn(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

fn polygon_area(p: &[[f64; 2]]) -> f64 {
    if p.len() < 3 {
        return 0.0;
    }
    let mut a = 0.0;
    for k in 0..p.len() {
        let (u, v) = (p[k], p[(k + 1) % p.len()]);
        a += u[0] * v[1] - v[0] * u[1];
    }
    0.5 * a.abs()
}

fn perimeter(p: &[[f64; 2]]) -> f64 {
    match p.len() {
        0 | 1 => 0.0,
        2 => 2.0 * ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt(),
        n => (0..n).map(|k| ((p[(k + 1) % n][0] - p[k][0]).powi(2) + (p[(k + 1) % n][1] - p[k][1]).powi(2)).sqrt()).sum(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sphere_cut_by_a_slab_has_the_volume_of_its_caps() {
        let v = sphere_slab_volume(0.0, 1.0, -2.0, 2.0);
        assert!((v - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
        // The upper half.
        assert!((sphere_slab_volume(0.0, 1.0, 0.0, 5.0) - 2.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(sphere_slab_volume(0.0, 1.0, 1.5, 2.0), 0.0);
    }

    #[test]
    fn the_hull_of_a_square_grid_is_its_outline() {
        let pts: Vec<[f64; 2]> = (0..5).flat_map(|i| (0..5).map(move |j| [i as f64, j as f64])).collect();
        let hull = convex_hull(pts);
        assert_eq!(hull.len(), 4);
        assert!((polygon_area(&hull) - 16.0).abs() < 1e-12);
        assert!((perimeter(&hull) - 16.0).abs() < 1e-12);
    }

    #[test]
    fn a_moving_bed_is_not_settled_and_frozen_particles_are_left_out() {
        let s = Snapshot::from_positions(vec![[0.0, 0.0, 0.001], [0.0, 0.0, 0.003], [0.0, 0.0, -0.001]], vec![0.001; 3]);
        let mass = [4e-6, 4e-6, 0.0];
        // 1 mm/s on each: 1/2 m v^2 = 2e-12 J against m g d = 7.8e-8 J: ratio 2.5e-5.
        let b = measure(&s, &mass, &[2e-12, 2e-12, 0.0], [0.0, 0.0, -9.81]).unwrap();
        assert_eq!((b.particles, b.frozen), (2, 1));
        assert!((b.bottom - 0.0).abs() < 1e-15 && (b.top - 0.004).abs() < 1e-15);
        assert_eq!(b.settled, Some(false));
        assert_eq!(b.solid_fraction, None, "two beads make no bulk");
        let calm = measure(&s, &mass, &[1e-17, 1e-17, 0.0], [0.0, 0.0, -9.81]).unwrap();
        assert_eq!(calm.settled, Some(true));
        let floating = measure(&s, &mass, &[0.0; 3], [0.0; 3]).unwrap();
        assert_eq!(floating.settled, None);
    }

    #[test]
    fn lengths_that_do_not_match_are_refused() {
        let s = Snapshot::from_positions(vec![[0.0; 3]], vec![0.001]);
        let e = measure(&s, &[], &[0.0], [0.0, 0.0, -9.81]).unwrap_err().to_string();
        assert!(e.contains("bed mass") && e.contains("0 values for 1"), "{e}");
    }
}
