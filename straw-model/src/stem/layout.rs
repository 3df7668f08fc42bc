//! Rings, sites and the analytic counts: the layer table turned into index arithmetic.
//!
//! [`rings`] and [`site_present`] say where sites are and which are filled; the
//! generator ([`super::Stem::generate`]) places particles on them in 3D, and
//! [`analytic_counts`] counts particles and bonds from the same rules in index space
//! (ring angles and windows), without coordinates or a neighbour search, so that a
//! test can compare the two.

use super::StemSpec;
use dem_bonds::BondTable;
use std::collections::HashMap;
use std::f64::consts::PI;

/// One radial layer's ring of sites in a cross-section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ring {
    /// Index in the layer table (0 = outermost).
    pub layer: usize,
    /// Radius of the ring of centres [m] (0 for a single particle on the axis).
    pub radius: f64,
    /// Sites around it.
    pub count: usize,
}

/// The rings of a stem: ring k at radius R - (k + 1/2) dr with dr = R / layers, as many
/// sites as fit without overlap (chord 2 r sin(pi/n) >= d), rounded down to a multiple
/// of the layer's alternating types; one site on the axis when two do not fit.
pub fn rings(spec: &StemSpec) -> Vec<Ring> {
    let rp = spec.geometry.particle_radius;
    let dr = spec.radial_spacing();
    spec.layers
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let r = spec.geometry.stem_radius - (k as f64 + 0.5) * dr;
            if r < rp {
                return Ring { layer: k, radius: 0.0, count: 1 };
            }
            // The most n with 2 r sin(pi/n) >= 2 rp, i.e. n <= pi / asin(rp/r).
            let n_max = ((PI / (rp / r).min(1.0).asin()) * (1.0 + 1e-12)).floor() as usize;
            let m = l.types.len();
            let n = if n_max >= m { n_max - n_max % m } else { n_max };
            Ring { layer: k, radius: r, count: n.max(1) }
        })
        .collect()
}

/// Whether axial layer `a` is a complete (dense) one.
pub fn is_dense_layer(spec: &StemSpec, a: u32) -> bool {
    a % spec.porous.period < spec.porous.dense_layers
}

/// Whether site `j` of a `voids` layer is one of the empty ones (fraction `f`, spread
/// evenly: empty when floor((j+1) f) > floor(j f)).
pub fn is_void_site(j: usize, f: f64) -> bool {
    ((j + 1) as f64 * f).floor() > (j as f64 * f).floor()
}

/// Whether site `j` of ring `ring` in axial layer `a` holds a particle.
pub fn site_present(spec: &StemSpec, ring: &Ring, a: u32, j: usize) -> bool {
    !(spec.layers[ring.layer].voids && !is_dense_layer(spec, a) && is_void_site(j, spec.porous.void_fraction))
}

/// Type index of site `j` of `ring`.
pub fn site_type(spec: &StemSpec, ring: &Ring, j: usize) -> u16 {
    let types = &spec.layers[ring.layer].types;
    spec.type_index(&types[j % types.len()]).expect("validated")
}

/// Particle and bond counts.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Particles per type (index of `types.names`).
    pub particles: Vec<usize>,
    /// Bonds per bond type (the table's [`BondTable::types`] order).
    pub bonds: Vec<usize>,
    /// Neighbour pairs within the cut-off whose pair of types the table does not list.
    pub unbonded_pairs: usize,
}

/// Bond type index (table order) per pair of particle type indices.
pub fn pair_types(spec: &StemSpec, table: &BondTable) -> HashMap<(u16, u16), usize> {
    let mut out = HashMap::new();
    for (k, t) in table.types().iter().enumerate() {
        let mut it = t.name.split('-');
        if let (Some(a), Some(b)) = (it.next(), it.next())
            && let (Some(i), Some(j)) = (spec.type_index(a.trim()), spec.type_index(b.trim()))
        {
            out.insert((i, j), k);
            out.insert((j, i), k);
        }
    }
    out
}

/// Counts per type and bond type from the layer table alone. Pairs that can bond (the
/// stem file's check keeps the cut-off below every other distance): sites of one ring
/// whose chord 2 r sin(pi m / n) is within the cut-off, sites of adjacent rings in one
/// cross-section whose angular distance is within the window where
/// r1^2 + r2^2 - 2 r1 r2 cos(dtheta) <= c^2, and the same site in adjacent axial layers.
pub fn analytic_counts(spec: &StemSpec, table: &BondTable) -> Counts {
    let rings = rings(spec);
    let lookup = pair_types(spec, table);
    let nt = table.types().len();
    let cut = spec.bond_cutoff();
    let mut counts = Counts { particles: vec![0; spec.types.names.len()], bonds: vec![0; nt], unbonded_pairs: 0 };
    let add = |counts: &mut Counts, a: u16, b: u16, times: usize| match lookup.get(&(a, b)) {
        Some(&k) => counts.bonds[k] += times,
        None => counts.unbonded_pairs += times,
    };
    // A cross-section's particles and in-plane bonds depend only on whether it is dense.
    let layers = spec.geometry.axial_layers;
    let dense = (0..layers).filter(|&a| is_dense_layer(spec, a)).count();
    let a_of = |dense: bool| (0..layers).find(|&a| is_dense_layer(spec, a) == dense);
    for (class_dense, times) in [(true, dense), (false, layers as usize - dense)] {
        let Some(a) = a_of(class_dense) else { continue };
        if times == 0 {
            continue;
        }
        for ring in &rings {
            let n = ring.count;
            for j in 0..n {
                if site_present(spec, ring, a, j) {
                    counts.particles[site_type(spec, ring, j) as usize] += times;
                }
            }
            // Ring neighbours at offset m: n pairs, n/2 at the opposite offset of an even ring.
            for m in 1..=n / 2 {
                if 2.0 * ring.radius * (PI * m as f64 / n as f64).sin() > cut {
                    continue;
                }
                let pairs = if 2 * m == n { n / 2 } else { n };
                for j in 0..pairs {
                    let i = (j + m) % n;
                    if site_present(spec, ring, a, j) && site_present(spec, ring, a, i) {
                        add(&mut counts, site_type(spec, ring, j), site_type(spec, ring, i), times);
                    }
                }
            }
        }
        for w in rings.windows(2) {
            let (r1, r2) = (&w[0], &w[1]);
            for j in 0..r1.count {
                if !site_present(spec, r1, a, j) {
                    continue;
                }
                for i in window(r1, r2, j, cut) {
                    if site_present(spec, r2, a, i) {
                        add(&mut counts, site_type(spec, r1, j), site_type(spec, r2, i), times);
                    }
                }
            }
        }
    }
    // Axial neighbours: the same site in layers a and a + 1.
    if spec.axial_spacing() <= cut {
        let mut transitions: HashMap<(bool, bool), usize> = HashMap::new();
        for a in 0..layers.saturating_sub(1) {
            *transitions.entry((is_dense_layer(spec, a), is_dense_layer(spec, a + 1))).or_default() += 1;
        }
        for ((d0, d1), times) in transitions {
            let a0 = a_of(d0).expect("a layer of this class exists");
            let a1 = a_of(d1).expect("a layer of this class exists");
            for ring in &rings {
                for j in 0..ring.count {
                    if site_present(spec, ring, a0, j) && site_present(spec, ring, a1, j) {
                        let t = site_type(spec, ring, j);
                        add(&mut counts, t, t, times);
                    }
                }
            }
        }
    }
    counts
}

/// Sites of ring `r2` within the cut-off of site `j` of ring `r1` (same cross-section).
fn window(r1: &Ring, r2: &Ring, j: usize, cut: f64) -> Vec<usize> {
    let (a, b) = (r1.radius, r2.radius);
    if r1.count == 1 || r2.count == 1 {
        // One of them on the axis (radius 0): the distance is the other's radius.
        return if a.max(b) <= cut { (0..r2.count).collect() } else { Vec::new() };
    }
    let c = (a * a + b * b - cut * cut) / (2.0 * a * b);
    if c > 1.0 {
        return Vec::new();
    }
    if c <= -1.0 {
        return (0..r2.count).collect();
    }
    let delta = c.acos();
    let theta = 2.0 * PI * j as f64 / r1.count as f64;
    let n2 = r2.count as f64;
    let lo = ((theta - delta) * n2 / (2.0 * PI)).ceil() as i64;
    let hi = ((theta + delta) * n2 / (2.0 * PI)).floor() as i64;
    let span = (hi - lo + 1).clamp(0, r2.count as i64);
    (0..span).map(|s| (lo + s).rem_euclid(r2.count as i64) as usize).collect()
}
