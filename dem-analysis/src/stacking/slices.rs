//! Radial slices through the pile axis: which particles belong to the slice at a given
//! azimuth.
//!
//! A slice is the vertical half-plane that starts at the pile axis and points along the
//! azimuth (0 degrees = `+x`, counter-clockwise seen from above), thickened to a band of
//! the given width. The study cut six such half-planes 60 degrees apart (0, 60, ..., 300);
//! half-planes rather than full planes, since the 0 and 180 degree slices are reported
//! separately.

use crate::pile::Pile;

/// One particle inside a slice, with the coordinates the contour needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliceMember {
    /// Index of the particle in the pile.
    pub index: usize,
    /// Horizontal distance of the centre from the pile axis \[m\]. The true distance, not
    /// the projection onto the slice direction: the surface of an axisymmetric pile
    /// depends on it alone, so particles off the slice's mid-plane are not biased.
    pub radial: f64,
    /// Signed distance of the centre from the slice's mid-plane \[m\].
    pub lateral: f64,
    /// Centre height \[m\].
    pub z: f64,
    /// Radius \[m\].
    pub r: f64,
}

/// Unit vector of an azimuth in the horizontal plane.
pub fn direction(azimuth_deg: f64) -> [f64; 2] {
    let a = azimuth_deg.to_radians();
    [a.cos(), a.sin()]
}

/// The particles whose centres lie in the half-band `along >= 0, |lateral| <= thickness / 2`
/// of the slice at `azimuth_deg` through `axis`.
pub fn select(pile: &Pile, axis: [f64; 2], azimuth_deg: f64, thickness: f64) -> Vec<SliceMember> {
    let [ux, uy] = direction(azimuth_deg);
    let half = 0.5 * thickness;
    pile.position
        .iter()
        .zip(&pile.radius)
        .enumerate()
        .filter_map(|(index, (p, &r))| {
            let dx = p[0] - axis[0];
            let dy = p[1] - axis[1];
            let along = ux * dx + uy * dy;
            let lateral = -uy * dx + ux * dy;
            (along >= 0.0 && lateral.abs() <= half).then(|| SliceMember { index, radial: (dx * dx + dy * dy).sqrt(), lateral, z: p[2], r })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_plane_band_selection() {
        // Axis at (1, 1). Particles along +x, -x, +y and one just outside the band.
        let pile = Pile {
            id: vec![0, 1, 2, 3],
            position: vec![[2.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 2.0, 0.0], [2.0, 1.2, 0.0]],
            radius: vec![0.1; 4],
        };
        let s0 = select(&pile, [1.0, 1.0], 0.0, 0.3);
        assert_eq!(s0.iter().map(|m| m.index).collect::<Vec<_>>(), vec![0]);
        let s180 = select(&pile, [1.0, 1.0], 180.0, 0.3);
        assert_eq!(s180.iter().map(|m| m.index).collect::<Vec<_>>(), vec![1]);
        let s90 = select(&pile, [1.0, 1.0], 90.0, 0.3);
        assert_eq!(s90.iter().map(|m| m.index).collect::<Vec<_>>(), vec![2]);
        // A 0.5 m band takes particle 3 (lateral 0.2 m), at true radial distance sqrt(1.04).
        let wide = select(&pile, [1.0, 1.0], 0.0, 0.5);
        assert_eq!(wide.len(), 2);
        assert!((wide[1].radial - 1.04f64.sqrt()).abs() < 1e-12);
        assert!((wide[1].lateral - 0.2).abs() < 1e-12);
    }
}
