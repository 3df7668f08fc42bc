//! Closed-form oracles, written independently of `dem-core` from the physics reference
//! (`/work/shared/reference/dem-physics.md`, sections 1.1 to 1.6, 2 and 5).

use std::f64::consts::PI;

/// Gravitational acceleration used throughout the reference [m/s^2].
pub const G: f64 = 9.81;

/// The constant 2 * int_0^1 (1 - x^(5/2))^(-1/2) dx of the Hertz contact duration
/// (reference 1.5): t_c = 2.943275 delta_max / v0.
pub const HERTZ_DURATION_FACTOR: f64 = 2.943275;

/// An elastic material of the reference tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mat {
    /// Name used for the material and for its particle type.
    pub name: &'static str,
    /// Young's modulus [Pa].
    pub youngs: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Density [kg/m^3].
    pub density: f64,
}

impl Mat {
    /// Shear modulus G = E / (2 (1 + nu)) [Pa].
    pub fn shear(&self) -> f64 {
        self.youngs / (2.0 * (1.0 + self.poisson))
    }

    /// Mass of a solid sphere of radius `r` [kg].
    pub fn sphere_mass(&self, r: f64) -> f64 {
        self.density * 4.0 / 3.0 * PI * r * r * r
    }

    /// The `dem-core` material.
    pub fn material(&self) -> dem_core::Material {
        dem_core::Material::from_youngs(self.name, self.youngs, self.poisson, self.density)
    }
}

/// Glass (Chung & Ooi Test 1; reference 1.3).
pub const GLASS: Mat = Mat { name: "glass", youngs: 4.8e10, poisson: 0.2, density: 2800.0 };
/// Limestone (Chung & Ooi Test 1).
pub const LIMESTONE: Mat = Mat { name: "limestone", youngs: 2.0e10, poisson: 0.25, density: 2500.0 };
/// Aluminium oxide (Chung & Ooi Tests 3 and 4).
pub const AL_OXIDE: Mat = Mat { name: "al_oxide", youngs: 3.8e11, poisson: 0.23, density: 4000.0 };
/// Cast iron (Chung & Ooi Test 3).
pub const CAST_IRON: Mat = Mat { name: "cast_iron", youngs: 1.0e11, poisson: 0.25, density: 7000.0 };
/// Aluminium alloy (Chung & Ooi Test 7).
pub const AL_ALLOY: Mat = Mat { name: "al_alloy", youngs: 7.0e10, poisson: 0.33, density: 2700.0 };

/// Effective Young's modulus of two materials: 1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j (reference 1.1).
pub fn e_eff(a: &Mat, b: &Mat) -> f64 {
    1.0 / ((1.0 - a.poisson * a.poisson) / a.youngs + (1.0 - b.poisson * b.poisson) / b.youngs)
}

/// Effective shear modulus of two materials: 1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j (reference 1.1).
pub fn g_eff(a: &Mat, b: &Mat) -> f64 {
    1.0 / ((2.0 - a.poisson) / a.shear() + (2.0 - b.poisson) / b.shear())
}

/// Harmonic combination a b / (a + b): R* and m* (reference 1.1).
pub fn reduced(a: f64, b: f64) -> f64 {
    a * b / (a + b)
}

/// Maximum overlap of an elastic Hertz impact, (15 m* v0^2 / (16 E* sqrt(R*)))^(2/5) (reference 1.5).
pub fn hertz_max_overlap(m_eff: f64, r_eff: f64, e_eff: f64, v0: f64) -> f64 {
    (15.0 * m_eff * v0 * v0 / (16.0 * e_eff * r_eff.sqrt())).powf(0.4)
}

/// Hertz elastic force (4/3) E* sqrt(R*) delta^(3/2) (reference 1.2).
pub fn hertz_force(r_eff: f64, e_eff: f64, delta: f64) -> f64 {
    4.0 / 3.0 * e_eff * r_eff.sqrt() * delta.powf(1.5)
}

/// Duration of an elastic Hertz impact, 2.943275 delta_max / v0 (reference 1.5).
pub fn hertz_contact_duration(m_eff: f64, r_eff: f64, e_eff: f64, v0: f64) -> f64 {
    HERTZ_DURATION_FACTOR * hertz_max_overlap(m_eff, r_eff, e_eff, v0) / v0
}

/// Damping ratio beta = ln e / sqrt(ln^2 e + pi^2) (reference 1.2).
pub fn beta(e: f64) -> f64 {
    let l = e.ln();
    l / (l * l + PI * PI).sqrt()
}

/// Dashpot coefficient 2 sqrt(5/6) |beta| sqrt(S m*) (reference 1.2).
pub fn dashpot(e: f64, stiffness: f64, m_eff: f64) -> f64 {
    2.0 * (5.0f64 / 6.0).sqrt() * beta(e).abs() * (stiffness * m_eff).sqrt()
}

/// Rayleigh time pi R sqrt(rho / G) / (0.1631 nu + 0.8766) (reference 1.4).
pub fn rayleigh_time(m: &Mat, r: f64) -> f64 {
    PI * r * (m.density / m.shear()).sqrt() / (0.1631 * m.poisson + 0.8766)
}

/// Hertz collision time 2.87 (m*^2 / (R* E*^2 v))^(1/5) (reference 1.4).
pub fn hertz_time(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> f64 {
    2.87 * (m_eff * m_eff / (r_eff * e_eff * e_eff * v)).powf(0.2)
}

/// Static Hertz overlap under a load `f`: (f / ((4/3) E* sqrt(R*)))^(2/3) (reference 7, item 9).
pub fn equilibrium_overlap(f: f64, r_eff: f64, e_eff: f64) -> f64 {
    (f / (4.0 / 3.0 * e_eff * r_eff.sqrt())).powf(2.0 / 3.0)
}

/// |a - b| / |b|.
pub fn rel_err(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Rigid-body outcome of an oblique impact of two solid spheres of equal radius in
/// gross sliding throughout the contact (derivation in `oblique_impact.rs`).
#[derive(Clone, Copy, Debug)]
pub struct SlidingImpact {
    /// Tangential coefficient of restitution V'_t / V_t of the relative centre velocity.
    pub e_t: f64,
    /// Sum of the two spins about the axis n x t, magnitude [rad/s] (= the wall spin for a sphere on a plane).
    pub spin_sum: f64,
    /// Contact-patch rebound angle atan(v'_slip / V'_n) [deg].
    pub rebound_deg: f64,
}

/// Gross sliding of two equal-radius solid spheres: the relative slip changes by
/// 3.5 times the change of the relative centre velocity, so sliding lasts the whole
/// impact iff tan(theta) >= 3.5 mu (1 + e), and then V'_t = V_t - mu (1 + e) V_n,
/// R (w_i + w_j) = (5/2) mu (1 + e) V_n, tan(theta') = (tan(theta) - 3.5 mu (1 + e)) / e.
pub fn sliding_impact(tan_theta: f64, mu: f64, e: f64, v_n: f64, radius: f64) -> SlidingImpact {
    SlidingImpact {
        e_t: 1.0 - mu * (1.0 + e) / tan_theta,
        spin_sum: 2.5 * mu * (1.0 + e) * v_n / radius,
        rebound_deg: ((tan_theta - 3.5 * mu * (1.0 + e)) / e).atan().to_degrees(),
    }
}
