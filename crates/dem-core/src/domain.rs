//! The simulation box: bounds and periodic axes.

use crate::error::ConfigError;
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box. Along a periodic axis, particles leaving one face re-enter at
/// the other and interact across it (minimum image); along the others, a particle
/// leaving the box stops the run (it has escaped: a leaking wall or an unstable step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner [m].
    pub lo: [f64; 3],
    /// Upper corner [m].
    pub hi: [f64; 3],
    /// Periodic flag per axis.
    #[serde(default)]
    pub periodic: [bool; 3],
}

impl Domain {
    /// Checks that the box is non-empty and finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for a in 0..3 {
            if !(self.lo[a].is_finite() && self.hi[a].is_finite() && self.hi[a] > self.lo[a]) {
                return Err(ConfigError::invalid(
                    format!("domain.hi[{a}]"),
                    self.hi[a],
                    format!("must be finite and greater than domain.lo[{a}] = {}", self.lo[a]),
                ));
            }
        }
        Ok(())
    }

    /// Edge length along axis `a` [m].
    #[inline]
    pub fn length(&self, a: usize) -> f64 {
        self.hi[a] - self.lo[a]
    }

    /// True when any axis is periodic.
    #[inline]
    pub fn any_periodic(&self) -> bool {
        self.periodic.iter().any(|&p| p)
    }

    /// Replaces `d` (a difference of two positions) by its nearest periodic image.
    /// Positions stay within a skin of the box between wraps, so one shift suffices
    /// (no `round`, which is a slow library call in the hot loop).
    #[inline]
    pub fn minimum_image(&self, d: &mut Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.hi[a] - self.lo[a];
                if d[a] > 0.5 * l {
                    d[a] -= l;
                } else if d[a] < -0.5 * l {
                    d[a] += l;
                }
            }
        }
    }

    /// Maps `x` back into the box along periodic axes.
    #[inline]
    pub fn wrap(&self, x: &mut Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.length(a);
                x[a] -= l * ((x[a] - self.lo[a]) / l).floor();
            }
        }
    }

    /// True when `x` lies inside the box along every non-periodic axis.
    #[inline]
    pub fn contains(&self, x: &Vec3) -> bool {
        (0..3).all(|a| self.periodic[a] || (x[a] >= self.lo[a] && x[a] <= self.hi[a]))
    }
}
