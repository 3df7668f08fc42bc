//! Time-step limits: the Rayleigh wave time and the Hertz collision time (as LIGGGHTS
//! `fix check/timestep/gran` computes them; physics reference 1.4).

/// Rayleigh time T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766) [s]: the time a
/// surface wave needs to cross a particle.
///
/// ```
/// // Glass, R = 1 cm (physics reference HM-2): 1.292840e-5 s.
/// let t = dem_core::timestep::rayleigh_time(0.01, 2800.0, 2.0e10, 0.2);
/// assert!((t - 1.292840e-5).abs() < 1e-11);
/// ```
pub fn rayleigh_time(radius: f64, density: f64, shear_modulus: f64, poisson: f64) -> f64 {
    std::f64::consts::PI * radius * (density / shear_modulus).sqrt() / (0.1631 * poisson + 0.8766)
}

/// Hertz collision time t_H = 2.87 (m*^2 / (R* E*^2 v))^(1/5) [s] for an impact at
/// relative speed `v`.
pub fn hertz_time(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> f64 {
    2.87 * (m_eff * m_eff / (r_eff * e_eff * e_eff * v)).powf(0.2)
}

/// The exact duration of an elastic Hertz impact, t_c = 2.943275 delta_max / v with
/// delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) (physics reference 1.5).
pub fn hertz_contact_duration(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> f64 {
    2.943275 * hertz_max_overlap(m_eff, r_eff, e_eff, v) / v
}

/// Maximum overlap of an elastic Hertz impact at relative speed `v` [m].
pub fn hertz_max_overlap(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4)
}
