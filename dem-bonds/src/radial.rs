//! A radial profile of bond strength and stiffness across a cylindrical bonded body.
//!
//! The banana pseudostem of the study is wetter toward its centre: "the closer the
//! coating particles are to the radial center, the water content gradually increases,
//! and the bonding force gradually decreases" (Zhang, Jiang and Wang). A bond table
//! holds one set of parameters per pair of particle types, so this profile is a
//! per-bond factor on top of it, linear in the distance d of the bond's midpoint (the
//! midpoint of the two particle centres) from the body's axis:
//!
//! f(d) = c + (1 - c) min(d/R, 1)
//!
//! with R the body's outer radius and c the factor on the axis: c on the axis, 1 at the
//! surface and beyond. One such line multiplies sigma_c and tau_c (`strength_at_centre`),
//! another S_n and S_t (`stiffness_at_centre`); the bond radius is left alone. It is
//! computed as 1 + (c - 1) (1 - d/R) clamped, which is exactly 1 from the surface
//! outward.
//!
//! ```
//! use dem_bonds::RadialScale;
//! use dem_core::Vec3;
//! let s = RadialScale::new(Vec3::zeros(), Vec3::x(), 0.036, 0.5, 0.8).unwrap();
//! let (strength, stiffness) = s.factor(Vec3::new(0.3, 0.018, 0.0)); // d = R/2
//! assert!((strength - 0.75).abs() < 1e-15 && (stiffness - 0.9).abs() < 1e-15);
//! assert_eq!(s.factor(Vec3::new(0.0, 0.0, 0.05)), (1.0, 1.0)); // outside: unchanged
//! assert!(RadialScale::new(Vec3::zeros(), Vec3::zeros(), 0.036, 0.5, 0.8).is_err());
//! ```

use crate::error::{BondError, positive};
use dem_core::Vec3;
use serde::{Deserialize, Serialize};

/// Bond strength and stiffness falling off linearly toward the axis of a cylindrical
/// body (module [`crate::radial`]); `[bonds.radial_scale]` in a model document.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadialScale {
    /// A point of the body's axis [m] (default the origin).
    #[serde(default)]
    pub origin: [f64; 3],
    /// The axis direction (any length but zero; normalised where used).
    pub axis: [f64; 3],
    /// The body's outer radius R [m] (> 0).
    pub radius: f64,
    /// Factor on sigma_c and tau_c of a bond whose midpoint lies on the axis (> 0;
    /// default 1).
    #[serde(default = "one")]
    pub strength_at_centre: f64,
    /// Factor on S_n and S_t of a bond whose midpoint lies on the axis (> 0; default 1).
    #[serde(default = "one")]
    pub stiffness_at_centre: f64,
}

fn one() -> f64 {
    1.0
}

impl RadialScale {
    /// A checked profile ([`RadialScale::validate`]); errors name the field
    /// (`radial_scale.axis` ...).
    pub fn new(origin: Vec3, axis: Vec3, radius: f64, strength_at_centre: f64, stiffness_at_centre: f64) -> Result<Self, BondError> {
        let s = RadialScale { origin: origin.into(), axis: axis.into(), radius, strength_at_centre, stiffness_at_centre };
        s.validate("radial_scale")?;
        Ok(s)
    }

    /// Checks the profile; errors name `{field}.origin`, `{field}.axis`, `{field}.radius`,
    /// `{field}.strength_at_centre` or `{field}.stiffness_at_centre` and say what fits.
    pub fn validate(&self, field: &str) -> Result<(), BondError> {
        let show = |v: &[f64; 3]| format!("[{}, {}, {}]", v[0], v[1], v[2]);
        if !self.origin.iter().all(|x| x.is_finite()) {
            return Err(BondError::invalid(format!("{field}.origin"), show(&self.origin), "give a finite point of the body's axis [m]"));
        }
        let n = Vec3::from(self.axis).norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(BondError::invalid(
                format!("{field}.axis"),
                show(&self.axis),
                "give a finite, non-zero direction of the body's axis, e.g. [1.0, 0.0, 0.0] (it is normalised)",
            ));
        }
        positive(&format!("{field}.radius"), self.radius).map_err(|_| {
            BondError::invalid(format!("{field}.radius"), self.radius, "must be a finite number > 0: the body's outer radius [m]")
        })?;
        for (name, v) in [("strength_at_centre", self.strength_at_centre), ("stiffness_at_centre", self.stiffness_at_centre)] {
            positive(&format!("{field}.{name}"), v).map_err(|_| {
                BondError::invalid(format!("{field}.{name}"), v, "must be a finite number > 0: the factor on the axis (1 = no change)")
            })?;
        }
        Ok(())
    }

    /// True when both factors are 1 (it changes nothing).
    pub fn is_off(&self) -> bool {
        self.strength_at_centre == 1.0 && self.stiffness_at_centre == 1.0
    }

    /// Distance of `x` from the axis [m].
    pub fn distance(&self, x: Vec3) -> f64 {
        let axis = Vec3::from(self.axis);
        let n = axis / axis.norm();
        let r = x - Vec3::from(self.origin);
        (r - n * r.dot(&n)).norm()
    }

    /// (strength, stiffness) factors at distance `d` [m] from the axis.
    pub fn factor_at(&self, d: f64) -> (f64, f64) {
        let w = (1.0 - d / self.radius).clamp(0.0, 1.0);
        (1.0 + (self.strength_at_centre - 1.0) * w, 1.0 + (self.stiffness_at_centre - 1.0) * w)
    }

    /// (strength, stiffness) factors of a bond whose midpoint is `midpoint` [m].
    pub fn factor(&self, midpoint: Vec3) -> (f64, f64) {
        self.factor_at(self.distance(midpoint))
    }
}
