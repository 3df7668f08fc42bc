//! The surface contour of a slice: the highest particle surface in each radial bin.

use serde::{Deserialize, Serialize};

use super::slices::SliceMember;

/// How the free surface of a slice is read off its particles, bin by bin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContourRule {
    /// The highest point of the slice's silhouette within each bin, as a side photograph
    /// of the slice band would show it: a sphere whose centre lies in the bin offers its
    /// top (centre + radius, at the centre's radius); a sphere centred in a neighbouring
    /// bin but reaching into this one offers its surface height at the bin edge. A bin
    /// whose own particles happen to sit low is thus not mistaken for a dip in the pile
    /// when a neighbour's cap covers it (the default).
    #[default]
    Envelope,
    /// The top (centre + radius) of the highest sphere centred in the bin (the
    /// surface-profile method of the reference notes).
    TopOfSphere,
    /// The particle centre (the points EDEMpy-style scripts usually fit).
    Centre,
}

/// One point of a slice's surface contour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContourPoint {
    /// Horizontal distance of the particle centre from the pile axis \[m\].
    pub radial: f64,
    /// Surface height by the slice's [`ContourRule`] \[m\].
    pub height: f64,
    /// Top of the particle (centre + radius) \[m\], used for toe detection whatever the rule.
    pub top: f64,
    /// Id of the particle that forms the surface in this bin.
    pub particle_id: u64,
    /// Whether the point lies in the flank window and entered the line fit.
    pub in_fit: bool,
}

/// The surface contour by `rule`, one point per non-empty radial bin of width
/// `bin_width`, sorted outward.
///
/// Points lie at their own radial position (a sphere's top at its centre, an envelope
/// point at the bin edge), so the choice of bin edges does not shift the contour; bins
/// that no particle reaches are absent.
pub fn surface_contour(members: &[SliceMember], ids: &[u64], bin_width: f64, rule: ContourRule) -> Vec<ContourPoint> {
    let mut best: std::collections::BTreeMap<i64, ContourPoint> = Default::default();
    let mut offer = |bin: i64, radial: f64, height: f64, top: f64, id: u64| {
        let point = ContourPoint { radial, height, top, particle_id: id, in_fit: false };
        best.entry(bin)
            .and_modify(|p| {
                if height > p.height {
                    *p = point;
                }
            })
            .or_insert(point);
    };
    for m in members {
        let id = ids.get(m.index).copied().unwrap_or(m.index as u64);
        let own = (m.radial / bin_width).floor() as i64;
        match rule {
            ContourRule::Centre => offer(own, m.radial, m.z, m.z + m.r, id),
            ContourRule::TopOfSphere => offer(own, m.radial, m.z + m.r, m.z + m.r, id),
            ContourRule::Envelope => {
                offer(own, m.radial, m.z + m.r, m.z + m.r, id);
                let first = ((m.radial - m.r) / bin_width).floor().max(0.0) as i64;
                let last = ((m.radial + m.r) / bin_width).floor() as i64;
                for bin in first..=last {
                    if bin == own {
                        continue;
                    }
                    let edge = if bin < own { (bin + 1) as f64 * bin_width } else { bin as f64 * bin_width };
                    let d = edge - m.radial;
                    if d.abs() < m.r {
                        let h = m.z + (m.r * m.r - d * d).sqrt();
                        offer(bin, edge, h, h, id);
                    }
                }
            }
        }
    }
    best.into_values().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_highest_per_bin() {
        let m = |index, radial, z| SliceMember { index, radial, lateral: 0.0, z, r: 0.5 };
        let members = [m(0, 0.2, 1.0), m(1, 0.7, 3.0), m(2, 1.5, 2.0), m(3, 3.1, 0.0)];
        let c = surface_contour(&members, &[10, 11, 12, 13], 1.0, ContourRule::TopOfSphere);
        // Bin 0 holds ids 10 and 11; 11 is higher.
        // Bin 0 -> particle 11 (top 3.5), bin 1 -> 12 (2.5), bin 3 -> 13 (0.5); bin 2 empty.
        assert_eq!(c.iter().map(|p| p.particle_id).collect::<Vec<_>>(), vec![11, 12, 13]);
        assert_eq!(c[0].height, 3.5);
        assert_eq!(c[0].radial, 0.7);
        let centre = surface_contour(&members, &[10, 11, 12, 13], 1.0, ContourRule::Centre);
        assert_eq!(centre[0].height, 3.0);
        assert_eq!(centre[0].top, 3.5);
    }

    #[test]
    fn envelope_lets_a_neighbour_cap_cover_a_bin() {
        // Sphere A (r = 0.5) centred at radius 1.9 with top 3.5 reaches 0.4 into bin 2
        // (edge at 2.0): its cap height there is 3.0 + sqrt(0.25 - 0.01) = 3.4899, above the
        // low particle B centred in bin 2 (top 1.5). Bin 1 keeps A's own top.
        let m = |index, radial, z| SliceMember { index, radial, lateral: 0.0, z, r: 0.5 };
        let members = [m(0, 1.9, 3.0), m(1, 2.5, 1.0)];
        let c = surface_contour(&members, &[0, 1], 1.0, ContourRule::Envelope);
        // B reaches bin 3 only at its edge (d = r), which does not count.
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].radial, c[0].height), (1.9, 3.5));
        assert_eq!(c[1].radial, 2.0);
        assert!((c[1].height - (3.0 + 0.24f64.sqrt())).abs() < 1e-12);
        assert_eq!(c[1].particle_id, 0);
    }
}
