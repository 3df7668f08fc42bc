use crate::math::Vec3;

/// What the effects of one contact accumulate, stage after stage.
///
/// The force on body i is `normal_force() * n + tangential`; body j receives the
/// opposite. Torques: i receives `-lever_i n x tangential + rolling_torque`, j
/// receives `-lever_j n x tangential - rolling_torque` (rolling and twisting torques
/// are couples).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactLoad {
    /// True while the contact carries load (set by the normal or cohesion stage). When
    /// it is false the effects book what their history held and the law zeroes it.
    pub active: bool,
    /// Elastic normal force along n, positive = repulsive [N].
    pub normal_elastic: f64,
    /// Damping normal force along n [N].
    pub normal_damping: f64,
    /// Cohesive normal force along n, negative = attractive [N].
    pub normal_cohesion: f64,
    /// Tangent normal stiffness dF/d(overlap) [N/m], for damping and time-step estimates.
    pub normal_stiffness: f64,
    /// Tangential stiffness [N/m] of the tangential stage (read by EPSD2).
    pub tangential_stiffness: f64,
    /// The tangential stiffness at the overlap of the last step [N/m]: springs whose
    /// stiffness follows the overlap book the energy that change moves (EPSD2), and a
    /// contact that ended books what its springs held with it.
    pub tangential_stiffness_before: f64,
    /// Normal load friction and rolling must use, when a cohesion model prescribes one
    /// (otherwise |elastic + damping + cohesion|).
    pub friction_load_override: Option<f64>,
    /// Tangential force on i [N].
    pub tangential: Vec3,
    /// True when the tangential force sits on the Coulomb cap (the spring then carries
    /// it all, with no dashpot), so a later evaluation of the same history can give the
    /// same force (`Simulation::contacts`).
    pub sliding: bool,
    /// Rolling and twisting couple on i [N m].
    pub rolling_torque: Vec3,
    /// Energy dissipated by viscous damping in this contact during this step [J].
    pub damping_loss: f64,
    /// Energy dissipated by sliding and rolling friction during this step [J], with what
    /// the springs of a contact that ended held and the energy a spring's stiffness
    /// change moves (negative while a contact loads: not every term is positive).
    pub friction_loss: f64,
}

impl ContactLoad {
    /// Total normal force along n (elastic + damping + cohesion) [N].
    #[inline]
    pub fn normal_force(&self) -> f64 {
        self.normal_elastic + self.normal_damping + self.normal_cohesion
    }

    /// The normal load that limits friction and rolling resistance [N].
    #[inline]
    pub fn friction_load(&self) -> f64 {
        self.friction_load_override.unwrap_or_else(|| self.normal_force().abs())
    }
}
