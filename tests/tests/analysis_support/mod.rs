//! Test helpers for the `analysis_*` tests: a tiny deterministic RNG and synthetic
//! particle piles (spheres stacked on a cone surface over a filled interior) of known
//! angle, so the stacking-angle method is checked against piles whose answer is known.
#![allow(dead_code)]

use dem_core::Snapshot;

/// SplitMix64 (Steele, Lea & Flood 2014): enough randomness for test geometry, seeded
/// and platform independent, without a dependency.
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
}

/// A cone-shaped pile: flank angle `theta(phi) = angle + skew * cos(phi - skew_azimuth)`
/// (degrees), apex `height` above the base plate at `axis`.
#[derive(Clone, Debug)]
pub struct ConeSpec {
    pub axis: [f64; 2],
    pub base: f64,
    pub height: f64,
    pub angle_deg: f64,
    pub skew_deg: f64,
    pub skew_azimuth_deg: f64,
    /// Mean particle radius [m].
    pub r_mean: f64,
    /// Radii uniform in `r_mean * [1 - spread, 1 + spread]`.
    pub r_spread: f64,
    /// Depth of each surface sphere below the surface is its radius plus a uniform noise
    /// of `+- noise * r_mean` along the surface normal.
    pub noise: f64,
    /// Random-sequential-adsorption attempts per `pi r_mean^2` of footprint area.
    pub attempts_per_site: f64,
    /// Fill the interior with a lattice of spheres.
    pub fill: bool,
    /// Loose particles lying on the plate just outside the toe.
    pub strays: usize,
    pub seed: u64,
}

impl ConeSpec {
    /// A pile of 1 mm particles whose mean footprint radius is 100 particle radii (about
    /// the size of a lab cylinder-lift pile relative to its grains).
    pub fn new(angle_deg: f64, seed: u64) -> Self {
        let r_mean = 0.001;
        ConeSpec {
            axis: [0.013, -0.021],
            base: 0.05,
            height: 100.0 * r_mean * angle_deg.to_radians().tan(),
            angle_deg,
            skew_deg: 0.0,
            skew_azimuth_deg: 0.0,
            r_mean,
            r_spread: 0.2,
            noise: 0.0,
            attempts_per_site: 10.0,
            fill: true,
            strays: 0,
            seed,
        }
    }

    /// Flank angle at azimuth `phi` [rad] -> (tan theta, d tan theta / d phi).
    fn slope(&self, phi: f64) -> (f64, f64) {
        let a = self.skew_azimuth_deg.to_radians();
        let th = (self.angle_deg + self.skew_deg * (phi - a).cos()).to_radians();
        let dth = -self.skew_deg.to_radians() * (phi - a).sin();
        let t = th.tan();
        (t, (1.0 + t * t) * dth)
    }

    /// The design angle of the slice at `azimuth_deg`.
    pub fn angle_at(&self, azimuth_deg: f64) -> f64 {
        self.angle_deg + self.skew_deg * (azimuth_deg - self.skew_azimuth_deg).to_radians().cos()
    }

    fn surface(&self, x: f64, y: f64) -> (f64, f64, [f64; 3]) {
        let dx = x - self.axis[0];
        let dy = y - self.axis[1];
        let s = (dx * dx + dy * dy).sqrt();
        let phi = dy.atan2(dx);
        let (g, dg) = self.slope(phi);
        let z = self.base + self.height - s * g;
        // Upward unit normal of z = base + H - s g(phi).
        let (es, ep) = ([phi.cos(), phi.sin()], [-phi.sin(), phi.cos()]);
        let norm = (1.0 + g * g + dg * dg).sqrt();
        let n = [(g * es[0] + dg * ep[0]) / norm, (g * es[1] + dg * ep[1]) / norm, 1.0 / norm];
        (z, s, n)
    }

    pub fn build(&self) -> Snapshot {
        let mut rng = SplitMix64::new(self.seed);
        let r_max = self.r_mean * (1.0 + self.r_spread);
        let min_tan = (self.angle_deg - self.skew_deg.abs()).to_radians().tan();
        let r_foot = self.height / min_tan;
        let mut grid = Grid::new(2.0 * r_max);
        let mut pos: Vec<[f64; 3]> = Vec::new();
        let mut rad: Vec<f64> = Vec::new();
        let sites = (r_foot / self.r_mean).powi(2);
        let attempts = (self.attempts_per_site * sites) as usize;
        // Surface layer: spheres tangent under the surface (depth = radius + noise), then a
        // sub-surface shell (depth up to `shell` more) that fills the gaps below it, both
        // by random sequential adsorption with overlap rejection.
        let shell = 4.0 * self.r_mean;
        for pass in 0..2 {
            for _ in 0..attempts {
                let x = self.axis[0] + rng.range(-r_foot, r_foot);
                let y = self.axis[1] + rng.range(-r_foot, r_foot);
                let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
                let extra = if pass == 0 { 0.0 } else { rng.range(0.0, shell) };
                let depth = r + extra + self.noise * self.r_mean * rng.range(-1.0, 1.0);
                let (z, _, n) = self.surface(x, y);
                if z < self.base {
                    continue;
                }
                let c = [x - depth * n[0], y - depth * n[1], z - depth * n[2]];
                if c[2] - r < self.base || grid.overlaps(&pos, &rad, c, r) {
                    continue;
                }
                grid.insert(pos.len(), c);
                pos.push(c);
                rad.push(r);
            }
        }
        if self.fill {
            let a = 2.2 * r_max;
            let clear = shell + 2.0 * r_max + self.noise * self.r_mean;
            let n = (r_foot / a).ceil() as i64;
            let nz = (self.height / a).ceil() as i64;
            for i in -n..=n {
                for j in -n..=n {
                    for k in 0..=nz {
                        let x = self.axis[0] + i as f64 * a;
                        let y = self.axis[1] + j as f64 * a;
                        let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
                        let zc = self.base + r_max + k as f64 * a;
                        let (zs, _, nrm) = self.surface(x, y);
                        if (zs - zc) * nrm[2] >= clear + r && zc - r >= self.base {
                            pos.push([x, y, zc]);
                            rad.push(r);
                        }
                    }
                }
            }
        }
        for _ in 0..self.strays {
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let (g, _) = self.slope(phi);
            let s = self.height / g + rng.range(3.0, 30.0) * self.r_mean;
            let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
            pos.push([self.axis[0] + s * phi.cos(), self.axis[1] + s * phi.sin(), self.base + r]);
            rad.push(r);
        }
        Snapshot::from_positions(pos, rad)
    }
}

/// An axisymmetric pile of known geometry: a flat top of radius `top_radius` at `height`
/// above the plate, and a straight flank of `angle_deg` down to the plate (a cone when
/// `top_radius = 0`, a frustum otherwise), optionally ringed by a monolayer apron of
/// loose particles lying on the plate around the toe.
///
/// Particles lie under the surface: a sphere centred at horizontal radius `s` with
/// clearance `c` from the surface has its centre at
/// `min(H - c, H + R_top tan(theta) - s tan(theta) - c / cos(theta))` above the plate
/// (the clearance holds from both the plateau and the flank). Surface spheres have
/// clearance `r` (tangent) plus `+- noise * r_mean`; a shell below them and a lattice
/// fill the interior.
#[derive(Clone, Debug)]
pub struct PileSpec {
    pub axis: [f64; 2],
    pub base: f64,
    /// Height of the top above the plate [m].
    pub height: f64,
    pub angle_deg: f64,
    /// Radius of the flat top (the surface corner) [m].
    pub top_radius: f64,
    pub r_mean: f64,
    pub r_spread: f64,
    pub noise: f64,
    pub attempts_per_site: f64,
    /// Width of the apron ring beyond the toe [m] (0: none).
    pub apron_width: f64,
    pub seed: u64,
}

impl PileSpec {
    /// A cone of 1 mm particles with a footprint radius of 100 particle radii.
    pub fn cone(angle_deg: f64, seed: u64) -> Self {
        let r_mean = 0.001;
        PileSpec {
            axis: [0.013, -0.021],
            base: 0.05,
            height: 100.0 * r_mean * angle_deg.to_radians().tan(),
            angle_deg,
            top_radius: 0.0,
            r_mean,
            r_spread: 0.2,
            noise: 0.0,
            attempts_per_site: 10.0,
            apron_width: 0.0,
            seed,
        }
    }

    /// A frustum: flat top of radius `top_radius`, flank of `angle_deg` and height `height`.
    pub fn frustum(angle_deg: f64, top_radius: f64, height: f64, seed: u64) -> Self {
        PileSpec { top_radius, height, ..PileSpec::cone(angle_deg, seed) }
    }

    /// Radius where the flank meets the plate [m].
    pub fn foot_radius(&self) -> f64 {
        self.top_radius + self.height / self.angle_deg.to_radians().tan()
    }

    /// Highest centre height above the plate for a sphere at horizontal radius `s` with
    /// clearance `c` from the surface.
    fn centre_height(&self, s: f64, c: f64) -> f64 {
        let th = self.angle_deg.to_radians();
        let (t, cos) = (th.tan(), th.cos());
        (self.height - c).min(self.height + self.top_radius * t - s * t - c / cos)
    }

    pub fn build(&self) -> Snapshot {
        let mut rng = SplitMix64::new(self.seed);
        let r_max = self.r_mean * (1.0 + self.r_spread);
        let r_foot = self.foot_radius();
        let mut grid = Grid::new(2.0 * r_max);
        let mut pos: Vec<[f64; 3]> = Vec::new();
        let mut rad: Vec<f64> = Vec::new();
        // Steeper flanks have more surface per footprint area: scale the attempts.
        let sites = (r_foot / self.r_mean).powi(2) / self.angle_deg.to_radians().cos();
        let attempts = (self.attempts_per_site * sites) as usize;
        let shell = 4.0 * self.r_mean;
        for pass in 0..2 {
            for _ in 0..attempts {
                let x = rng.range(-r_foot, r_foot);
                let y = rng.range(-r_foot, r_foot);
                let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
                let extra = if pass == 0 { 0.0 } else { rng.range(0.0, shell) };
                let c = r + extra + self.noise * self.r_mean * rng.range(-1.0, 1.0);
                let s = (x * x + y * y).sqrt();
                let zc = self.centre_height(s, c);
                if zc - r < 0.0 {
                    continue;
                }
                let p = [self.axis[0] + x, self.axis[1] + y, self.base + zc];
                if grid.overlaps(&pos, &rad, p, r) {
                    continue;
                }
                grid.insert(pos.len(), p);
                pos.push(p);
                rad.push(r);
            }
        }
        // Interior lattice, clear of the shell.
        let a = 2.2 * r_max;
        let clear = shell + 2.0 * r_max + self.noise * self.r_mean;
        let n = (r_foot / a).ceil() as i64;
        let nz = (self.height / a).ceil() as i64;
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f64 * a, j as f64 * a);
                let s = (x * x + y * y).sqrt();
                for k in 0..=nz {
                    let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
                    let zc = r_max + k as f64 * a;
                    if zc <= self.centre_height(s, clear + r) && zc - r >= 0.0 {
                        grid.insert(pos.len(), [self.axis[0] + x, self.axis[1] + y, self.base + zc]);
                        pos.push([self.axis[0] + x, self.axis[1] + y, self.base + zc]);
                        rad.push(r);
                    }
                }
            }
        }
        // Apron: one layer on the plate from just inside the toe out to apron_width beyond.
        if self.apron_width > 0.0 {
            let (s0, s1) = (r_foot - 10.0 * self.r_mean, r_foot + self.apron_width);
            let tries = (self.attempts_per_site * (s1 * s1 - s0 * s0) / (self.r_mean * self.r_mean)) as usize;
            for _ in 0..tries {
                let phi = rng.range(0.0, std::f64::consts::TAU);
                let s = (s0 * s0 + rng.uniform() * (s1 * s1 - s0 * s0)).sqrt();
                let r = self.r_mean * (1.0 + self.r_spread * rng.range(-1.0, 1.0));
                let p = [self.axis[0] + s * phi.cos(), self.axis[1] + s * phi.sin(), self.base + r];
                if grid.overlaps(&pos, &rad, p, r) {
                    continue;
                }
                grid.insert(pos.len(), p);
                pos.push(p);
                rad.push(r);
            }
        }
        Snapshot::from_positions(pos, rad)
    }
}

/// A hash grid for the overlap test of the sequential adsorption.
struct Grid {
    cell: f64,
    map: std::collections::HashMap<(i64, i64, i64), Vec<usize>>,
}

impl Grid {
    fn new(cell: f64) -> Self {
        Grid { cell, map: Default::default() }
    }
    fn key(&self, p: [f64; 3]) -> (i64, i64, i64) {
        ((p[0] / self.cell).floor() as i64, (p[1] / self.cell).floor() as i64, (p[2] / self.cell).floor() as i64)
    }
    fn insert(&mut self, i: usize, p: [f64; 3]) {
        let k = self.key(p);
        self.map.entry(k).or_default().push(i);
    }
    fn overlaps(&self, pos: &[[f64; 3]], rad: &[f64], p: [f64; 3], r: f64) -> bool {
        let (a, b, c) = self.key(p);
        for i in a - 1..=a + 1 {
            for j in b - 1..=b + 1 {
                for k in c - 1..=c + 1 {
                    if let Some(v) = self.map.get(&(i, j, k)) {
                        for &q in v {
                            let d2 = (0..3).map(|m| (pos[q][m] - p[m]).powi(2)).sum::<f64>();
                            if d2 < (rad[q] + r).powi(2) {
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }
}
