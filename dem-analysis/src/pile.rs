//! A validated particle pile: the checked view of a [`Snapshot`] that the stacking-angle
//! method works on, plus the base plane and pile axis found from the data.
//!
//! Conventions: `z` is up (gravity along `-z`), lengths in metres. Rotate data from a
//! code with another up axis before measuring.

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// Particle centres and radii checked once (finite, positive radii, equal lengths), so the
/// measuring code downstream can index without further checks.
#[derive(Clone, Debug, PartialEq)]
pub struct Pile {
    /// Particle ids (from the snapshot).
    pub id: Vec<u64>,
    /// Centre positions \[m\].
    pub position: Vec<[f64; 3]>,
    /// Radii \[m\].
    pub radius: Vec<f64>,
}

/// Summary of the pile's extent, used to derive default slice thickness and bin width
/// from the particle size so the defaults scale with the material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PileExtent {
    /// Lowest particle bottom, `min(z - r)` \[m\]: the base plate when none is given.
    pub base_height: f64,
    /// Highest particle top, `max(z + r)` \[m\].
    pub top_height: f64,
    /// Mean particle radius \[m\].
    pub mean_radius: f64,
    /// Largest particle radius \[m\].
    pub max_radius: f64,
}

impl Pile {
    /// Checks a snapshot and keeps what the measurement needs.
    ///
    /// Errors name the particle index and field: an empty snapshot, mismatched array
    /// lengths, a NaN/infinite coordinate, or a radius that is not positive.
    pub fn from_snapshot(s: &Snapshot) -> Result<Self> {
        if s.position.is_empty() {
            return Err(AnalysisError::invalid(
                "snapshot",
                "the pile holds no particle",
                "pass a snapshot with the pile's particles (check the file or the time of the frame)",
            ));
        }
        if s.radius.len() != s.position.len() {
            return Err(AnalysisError::invalid(
                "snapshot.radius",
                format!("{} radii for {} positions", s.radius.len(), s.position.len()),
                "give one radius per particle",
            ));
        }
        let id: Vec<u64> = if s.id.len() == s.position.len() { s.id.clone() } else { (0..s.position.len() as u64).collect() };
        for (i, (p, &r)) in s.position.iter().zip(&s.radius).enumerate() {
            for (c, &v) in p.iter().enumerate() {
                if !v.is_finite() {
                    return Err(AnalysisError::invalid(
                        format!("snapshot.position[{i}][{c}] (particle id {})", id[i]),
                        format!("coordinate {v} is not a finite number"),
                        "remove the particle or correct its position",
                    ));
                }
            }
            if !(r.is_finite() && r > 0.0) {
                return Err(AnalysisError::invalid(
                    format!("snapshot.radius[{i}] (particle id {})", id[i]),
                    format!("radius {r} is not a positive finite number"),
                    "give every particle a positive radius in metres",
                ));
            }
        }
        Ok(Pile { id, position: s.position.clone(), radius: s.radius.clone() })
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when the pile has no particle (never, for a pile built by [`Pile::from_snapshot`]).
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Base, top and particle-size figures of the pile.
    pub fn extent(&self) -> PileExtent {
        let mut base = f64::INFINITY;
        let mut top = f64::NEG_INFINITY;
        let mut sum_r = 0.0;
        let mut max_r: f64 = 0.0;
        for (p, &r) in self.position.iter().zip(&self.radius) {
            base = base.min(p[2] - r);
            top = top.max(p[2] + r);
            sum_r += r;
            max_r = max_r.max(r);
        }
        PileExtent { base_height: base, top_height: top, mean_radius: sum_r / self.len().max(1) as f64, max_radius: max_r }
    }

    /// The pile axis (a vertical line, returned as its `[x, y]`) found from the data.
    ///
    /// Method (our choice, documented so it can be judged): the axis passes through the
    /// crest, so it is taken as the centroid in `x, y` of the particles whose tops lie within
    /// the upper `band_fraction` of the pile height (but at least one mean particle diameter
    /// below the highest top). A flat crest plateau left by a lifted tube is centred on the
    /// tube axis, and for a sharp cone the band shrinks onto the apex. Unlike the centroid
    /// of the whole pile, this is not pulled toward a shallow side that spreads further.
    pub fn find_axis(&self, base_height: f64, band_fraction: f64) -> [f64; 2] {
        let ext = self.extent();
        let height = (ext.top_height - base_height).max(0.0);
        let band = (band_fraction * height).max(2.0 * ext.mean_radius);
        let level = ext.top_height - band;
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (p, &r) in self.position.iter().zip(&self.radius) {
            if p[2] + r >= level {
                sx += p[0];
                sy += p[1];
                n += 1;
            }
        }
        // n >= 1: the highest particle is always inside the band.
        [sx / n.max(1) as f64, sy / n.max(1) as f64]
    }

    /// The pile axis found from the top of the pile's height map.
    ///
    /// Method: the plan is cut into square columns one mean particle diameter wide; each
    /// column's surface is the highest particle top among the particles centred in it, at
    /// that particle's `x, y`. The columns whose surface lies within the top band (the
    /// upper `band_fraction` of the pile height, but at least two mean diameters, the
    /// roughness of a loose top) form the top region, and the axis is the mean `x, y` of
    /// their surface particles: the area centroid of the top. A flat plateau left by a
    /// lifted tube is a disc centred on the tube axis, so the centroid lands on it however
    /// the plateau's particles are stacked underneath (the particle centroid of
    /// [`Pile::find_axis`] weighs a column by how many particles it holds, so a denser or
    /// thicker part of the top pulls it); on a cone the region shrinks onto the apex.
    pub fn find_axis_top_area(&self, base_height: f64, band_fraction: f64) -> [f64; 2] {
        let ext = self.extent();
        let cell = 2.0 * ext.mean_radius;
        let columns = self.height_map(cell);
        let height = (ext.top_height - base_height).max(0.0);
        let band = (band_fraction * height).max(2.0 * cell);
        let level = ext.top_height - band;
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (top, xy) in columns.values() {
            if *top >= level {
                sx += xy[0];
                sy += xy[1];
                n += 1;
            }
        }
        // n >= 1: the column of the highest particle is always in the band.
        [sx / n.max(1) as f64, sy / n.max(1) as f64]
    }

    /// The pile axis as the volume centroid of the pile's height map above the toe.
    ///
    /// Method: the columns of [`find_axis_top_area`](Self::find_axis_top_area), each
    /// weighed by how far its surface stands above `toe_level` (absolute height), at its
    /// surface particle's `x, y`; columns at or below it (the plate layer, an apron) do
    /// not count. Every column of the pile counts, not just those near the highest top:
    /// a cohesive plug's top is uneven (a clump a few millimetres above the rest), and a
    /// band below its highest point takes only part of it (on the study's pile at 0.8
    /// J/m^2, 40 columns 12.7 mm off the tube's axis, where this finds it within 0.2 mm).
    /// On a cone with flanks of one angle the weights fall to the toe evenly around the
    /// axis; where the flanks differ, the shallow side weighs more and the centroid moves
    /// off the apex toward it. Falls back to the top area when no column stands above the
    /// toe.
    pub fn find_axis_volume(&self, base_height: f64, toe_level: f64, band_fraction: f64) -> [f64; 2] {
        let cell = 2.0 * self.extent().mean_radius;
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for (top, xy) in self.height_map(cell).values() {
            let w = top - toe_level;
            if w > 0.0 {
                sx += w * xy[0];
                sy += w * xy[1];
                sw += w;
            }
        }
        if sw > 0.0 { [sx / sw, sy / sw] } else { self.find_axis_top_area(base_height, band_fraction) }
    }

    /// The height map in square columns `cell` wide: each column's highest particle top
    /// and that particle's `x, y`.
    fn height_map(&self, cell: f64) -> std::collections::BTreeMap<(i64, i64), (f64, [f64; 2])> {
        let mut columns: std::collections::BTreeMap<(i64, i64), (f64, [f64; 2])> = Default::default();
        for (p, &r) in self.position.iter().zip(&self.radius) {
            let key = ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
            let top = p[2] + r;
            let e = columns.entry(key).or_insert((f64::NEG_INFINITY, [p[0], p[1]]));
            if top > e.0 {
                *e = (top, [p[0], p[1]]);
            }
        }
        columns
    }
}
