use crate::math::Vec3;

/// Geometry and relative motion of one contact, computed once and read by every effect.
///
/// Conventions (physics reference, section 1.2, after LIGGGHTS): `normal` points from
/// body j to body i; `overlap` = r_i + r_j - |x_i - x_j| (> 0 when touching); the
/// relative velocity is that of i with respect to j at the contact point, with lever
/// arms c_i = r_i - overlap/2 and c_j = r_j - overlap/2 so that angular momentum is
/// balanced exactly. For a wall, j is the wall: `r_j` is infinite and the effective
/// radius and mass are those of the particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactKinematics {
    /// Unit normal from j to i.
    pub normal: Vec3,
    /// Overlap [m]; negative for a gap.
    pub overlap: f64,
    /// Effective radius R* (1/R* = 1/r_i + 1/r_j) [m].
    pub r_eff: f64,
    /// Effective mass m* (1/m* = 1/m_i + 1/m_j) [kg].
    pub m_eff: f64,
    /// Effective moment of inertia I* (1/I* = 1/I_i + 1/I_j) [kg m^2].
    pub i_eff: f64,
    /// Lever arm from the centre of i to the contact point [m].
    pub lever_i: f64,
    /// Lever arm from the centre of j to the contact point [m] (0 for a wall).
    pub lever_j: f64,
    /// Relative normal velocity (v_rel . n) [m/s]; negative while approaching.
    pub v_n: f64,
    /// Tangential relative velocity at the contact point [m/s].
    pub v_t: Vec3,
    /// Relative angular velocity omega_i - omega_j [rad/s].
    pub omega_rel: Vec3,
    /// Relative normal velocity predicted at the force time t + dt [m/s]. The engine
    /// integrates with velocity Verlet, whose velocities at force time are half a step
    /// old; `v_n`, `v_t` and `omega_rel` are those half-step values (they move the
    /// particles, so spring increments use them), while dashpots and the work booked
    /// in the energy budget use these predictions (second order instead of first).
    pub v_n_pred: f64,
    /// Tangential relative velocity at the contact point predicted at t + dt [m/s].
    pub v_t_pred: Vec3,
    /// Relative angular velocity predicted at t + dt [rad/s].
    pub omega_rel_pred: Vec3,
    /// Time step [s]: for limits on what one step may do, and for the energy booked.
    pub dt: f64,
    /// Time over which the springs advance in this evaluation [s]: `dt` in a step, 0
    /// where forces are evaluated at a fixed state (set-up, `Simulation::contacts`,
    /// `Simulation::energy`), so the histories give the forces they hold.
    pub spring_dt: f64,
}

impl ContactKinematics {
    /// Kinematics of a particle-particle pair (i, j), from positions (with `delta` =
    /// x_i - x_j, already minimum-imaged) and velocities.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn between(
        delta: Vec3,
        distance: f64,
        r_i: f64,
        r_j: f64,
        m_eff: f64,
        i_eff: f64,
        v_i: &Vec3,
        v_j: &Vec3,
        w_i: &Vec3,
        w_j: &Vec3,
        dt: f64,
    ) -> Self {
        let normal = delta * (1.0 / distance);
        let overlap = r_i + r_j - distance;
        let lever_i = r_i - 0.5 * overlap;
        let lever_j = r_j - 0.5 * overlap;
        let v_rel = v_i - v_j - (w_i * lever_i + w_j * lever_j).cross(&normal);
        let v_n = v_rel.dot(&normal);
        let v_t = v_rel - normal * v_n;
        let omega_rel = w_i - w_j;
        ContactKinematics {
            normal,
            overlap,
            r_eff: r_i * r_j / (r_i + r_j),
            m_eff,
            i_eff,
            lever_i,
            lever_j,
            v_n,
            v_t,
            omega_rel,
            v_n_pred: v_n,
            v_t_pred: v_t,
            omega_rel_pred: omega_rel,
            dt,
            spring_dt: dt,
        }
    }

    /// As [`between`](Self::between), with the velocities `pred` = (v_i, v_j, w_i, w_j)
    /// predicted at the force time for the velocity-dependent forces.
    #[inline(always)]
    pub fn with_prediction(mut self, pred: [&Vec3; 4]) -> Self {
        let [v_i, v_j, w_i, w_j] = pred;
        let v_rel = v_i - v_j - (w_i * self.lever_i + w_j * self.lever_j).cross(&self.normal);
        self.v_n_pred = v_rel.dot(&self.normal);
        self.v_t_pred = v_rel - self.normal * self.v_n_pred;
        self.omega_rel_pred = w_i - w_j;
        self
    }

    /// Kinematics of a particle against a wall whose surface point nearest the centre
    /// is at `delta` = x_i - x_wall, moving with `v_wall` and spinning with `w_wall`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn against_wall(
        delta: Vec3,
        distance: f64,
        r_i: f64,
        m_i: f64,
        inertia_i: f64,
        v_i: &Vec3,
        w_i: &Vec3,
        v_wall: &Vec3,
        w_wall: &Vec3,
        dt: f64,
    ) -> Self {
        let normal = delta * (1.0 / distance);
        let overlap = r_i - distance;
        let lever_i = r_i - overlap;
        let v_rel = v_i - v_wall - (w_i * lever_i).cross(&normal);
        let v_n = v_rel.dot(&normal);
        let v_t = v_rel - normal * v_n;
        let omega_rel = w_i - w_wall;
        ContactKinematics {
            normal,
            overlap,
            r_eff: r_i,
            m_eff: m_i,
            i_eff: inertia_i,
            lever_i,
            lever_j: 0.0,
            v_n,
            v_t,
            omega_rel,
            v_n_pred: v_n,
            v_t_pred: v_t,
            omega_rel_pred: omega_rel,
            dt,
            spring_dt: dt,
        }
    }
}
