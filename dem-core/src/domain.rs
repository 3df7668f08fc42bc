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

    /// The image code of a pair: which multiple of the box length (-1, 0, +1 per axis)
    /// turned the raw separation `raw` into the minimum image `imaged`.
    #[inline]
    pub fn image_code(&self, raw: &Vec3, imaged: &Vec3) -> u8 {
        let mut code = 0u8;
        for a in (0..3).rev() {
            let shift = if self.periodic[a] { ((imaged[a] - raw[a]) / self.length(a)).round() as i8 } else { 0 };
            code = code * 3 + (shift + 1) as u8;
        }
        code
    }

    /// The shift that image code `code` adds to a raw separation (see [`image_code`](Self::image_code)).
    pub fn image_shifts(&self) -> [Vec3; 27] {
        let mut t = [Vec3::zeros(); 27];
        for (code, s) in t.iter_mut().enumerate() {
            let mut c = code;
            for a in 0..3 {
                s[a] = ((c % 3) as f64 - 1.0) * self.length(a);
                c /= 3;
            }
        }
        t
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
