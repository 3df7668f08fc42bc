//! Regions of space: where particles are inserted (`kind = "region"` sources) and
//! which particles a run keeps (`[[remove]]`). A region is a box or a finite cylinder.
//!
//! ```
//! use dem_core::region::Region;
//! use dem_core::Vec3;
//! let tube = Region::Cylinder { base: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0], radius: 0.02, height: 0.08 };
//! tube.validate("region").unwrap();
//! assert!(tube.contains(&Vec3::new(0.01, 0.0, 0.04)));
//! assert!(!tube.contains(&Vec3::new(0.03, 0.0, 0.04)));
//! assert!((tube.volume() - std::f64::consts::PI * 0.02f64.powi(2) * 0.08).abs() < 1e-15);
//! ```

use crate::error::{ConfigError, positive};
use crate::math::{Vec3, vec3};
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};

/// A box or a finite cylinder (`region = { box = { lo, hi } }`,
/// `region = { cylinder = { base, axis, radius, height } }`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Region {
    /// An axis-aligned box.
    Box {
        /// Lower corner [m].
        lo: [f64; 3],
        /// Upper corner [m].
        hi: [f64; 3],
    },
    /// A solid cylinder from `base` along `axis` for `height`.
    Cylinder {
        /// Centre of the bottom face [m].
        base: [f64; 3],
        /// Axis direction (normalised here; default +z).
        #[serde(default = "z_axis")]
        axis: [f64; 3],
        /// Radius [m].
        radius: f64,
        /// Length along the axis [m].
        height: f64,
    },
}

fn z_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Region {
    /// Checks the region; `field` is its path in the scene.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        let finite = |name: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(ConfigError::invalid(format!("{field}.{name}"), format!("{v:?}"), "must be finite numbers [m]"))
            }
        };
        match self {
            Region::Box { lo, hi } => {
                finite("box.lo", lo)?;
                finite("box.hi", hi)?;
                if (0..3).any(|a| hi[a] <= lo[a]) {
                    return Err(ConfigError::invalid(format!("{field}.box.hi"), format!("{hi:?}"), "must exceed `lo` on every axis"));
                }
            }
            Region::Cylinder { base, axis, radius, height } => {
                finite("cylinder.base", base)?;
                finite("cylinder.axis", axis)?;
                if vec3(*axis).norm().is_nan() || vec3(*axis).norm() <= 0.0 {
                    return Err(ConfigError::invalid(format!("{field}.cylinder.axis"), format!("{axis:?}"), "must be a non-zero vector"));
                }
                positive(&format!("{field}.cylinder.radius"), *radius)?;
                positive(&format!("{field}.cylinder.height"), *height)?;
            }
        }
        Ok(())
    }

    /// True when `x` lies inside (boundary included).
    pub fn contains(&self, x: &Vec3) -> bool {
        self.contains_sphere(x, 0.0)
    }

    /// True when a sphere of radius `r` at `x` lies wholly inside.
    pub fn contains_sphere(&self, x: &Vec3, r: f64) -> bool {
        match self {
            Region::Box { lo, hi } => (0..3).all(|a| x[a] - r >= lo[a] && x[a] + r <= hi[a]),
            Region::Cylinder { base, axis, radius, height } => {
                let a = vec3(*axis).normalize();
                let rel = x - vec3(*base);
                let h = rel.dot(&a);
                let rho = (rel - a * h).norm();
                h - r >= 0.0 && h + r <= *height && rho + r <= *radius
            }
        }
    }

    /// Volume [m^3].
    pub fn volume(&self) -> f64 {
        match self {
            Region::Box { lo, hi } => (0..3).map(|a| hi[a] - lo[a]).product(),
            Region::Cylinder { radius, height, .. } => std::f64::consts::PI * radius * radius * height,
        }
    }

    /// The axis-aligned bounding box (lower, upper corner) [m].
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Region::Box { lo, hi } => (vec3(*lo), vec3(*hi)),
            Region::Cylinder { base, axis, radius, height } => {
                let a = vec3(*axis).normalize();
                let (b, t) = (vec3(*base), vec3(*base) + a * *height);
                // A disc of radius R normal to a reaches R sqrt(1 - a_k^2) along axis k.
                let ext = Vec3::new(
                    radius * (1.0 - a.x * a.x).max(0.0).sqrt(),
                    radius * (1.0 - a.y * a.y).max(0.0).sqrt(),
                    radius * (1.0 - a.z * a.z).max(0.0).sqrt(),
                );
                (b.inf(&t) - ext, b.sup(&t) + ext)
            }
        }
    }

    /// A point drawn uniformly where a sphere of radius `r` fits wholly inside, or
    /// `None` when it does not fit at all.
    pub fn sample(&self, r: f64, rng: &mut SplitMix64) -> Option<Vec3> {
        match self {
            Region::Box { lo, hi } => {
                if (0..3).any(|a| hi[a] - lo[a] < 2.0 * r) {
                    return None;
                }
                Some(Vec3::new(rng.range(lo[0] + r, hi[0] - r), rng.range(lo[1] + r, hi[1] - r), rng.range(lo[2] + r, hi[2] - r)))
            }
            Region::Cylinder { base, axis, radius, height } => {
                if *radius < r || *height < 2.0 * r {
                    return None;
                }
                let a = vec3(*axis).normalize();
                let (u, w) = perpendiculars(&a);
                // Uniform in the disc of radius R - r: rejection from its square.
                let rr = radius - r;
                let (x, y) = loop {
                    let (x, y) = (rng.range(-rr, rr), rng.range(-rr, rr));
                    if x * x + y * y <= rr * rr {
                        break (x, y);
                    }
                };
                let h = rng.range(r, height - r);
                Some(vec3(*base) + a * h + u * x + w * y)
            }
        }
    }
}

/// Two unit vectors perpendicular to unit `a` and to each other.
fn perpendiculars(a: &Vec3) -> (Vec3, Vec3) {
    let helper = if a.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let u = a.cross(&helper).normalize();
    (u, a.cross(&u))
}
