//! Velocity Verlet's two half kicks over one block of particles (Allen and Tildesley
//! 2017, sec. 3.2: kick by dt/2, drift by dt, forces, kick by dt/2). Plain code: built
//! for AVX-512 these loops measured slower (second kick 6 -> 7.2 ns per particle).
//!
//! New values are kept in locals, never read back from the arrays: a 16-byte load
//! across the two stores of a `Vec3` (16 + 8 bytes) stalls store forwarding (measured:
//! 13.5 against 6 ns per particle for the second kick).

use crate::domain::Domain;
use crate::math::Vec3;

/// The arrays of one block for the first half kick and drift (all of one length; the
/// reference positions of the last list build, or empty when there are none).
pub(crate) struct Drift<'a> {
    pub pos: &'a mut [Vec3],
    pub vel: &'a mut [Vec3],
    pub omega: &'a mut [Vec3],
    pub vel_pred: &'a mut [Vec3],
    pub omega_pred: &'a mut [Vec3],
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    pub reference: &'a [Vec3],
    /// Whether `vel_pred` and `omega_pred` get the velocities predicted at the force
    /// time; otherwise the half-step ones ([`RunSettings::predict_velocities`](crate::scene::RunSettings::predict_velocities)).
    pub predict: bool,
}

impl<'a> Drift<'a> {
    /// Kicks by `half` = dt/2 with the last forces, drifts by `dt`, predicts the
    /// velocities at the force time t + dt (second order, for dashpots and spring
    /// increments) and zeroes the force sums for this step. Returns whether a particle
    /// moved farther than `sqrt(limit)` from its reference position (true without one).
    pub fn run(self, half: f64, dt: f64, limit: f64) -> bool {
        let reference = self.reference;
        let xs = self.drift(half, dt);
        reference.len() != xs.len() || xs.iter().zip(reference).any(|(x, r)| (x - r).norm_squared() > limit)
    }

    /// [`run`](Self::run) without the test against the reference positions (when the
    /// last kick has already found that no particle gets that far: [`Kick::run`]).
    /// Returns the new positions.
    pub fn drift(self, half: f64, dt: f64) -> &'a mut [Vec3] {
        let n = self.pos.len();
        let (xs, vs, ws) = (self.pos, &mut self.vel[..n], &mut self.omega[..n]);
        let (vps, wps, fs, ts) = (&mut self.vel_pred[..n], &mut self.omega_pred[..n], &mut self.force[..n], &mut self.torque[..n]);
        let (im, ii) = (&self.inv_mass[..n], &self.inv_inertia[..n]);
        for o in 0..n {
            let dv = fs[o] * (im[o] * half);
            let dw = ts[o] * (ii[o] * half);
            let v = vs[o] + dv;
            let w = ws[o] + dw;
            vs[o] = v;
            xs[o] += v * dt;
            ws[o] = w;
            (vps[o], wps[o]) = if self.predict { (v + dv, w + dw) } else { (v, w) };
            fs[o] = Vec3::zeros();
            ts[o] = Vec3::zeros();
        }
        xs
    }
}

/// The arrays of one block for gravity and the second half kick (all of one length).
pub(crate) struct Kick<'a> {
    pub force: &'a mut [Vec3],
    pub torque: &'a [Vec3],
    pub vel: &'a mut [Vec3],
    pub omega: &'a mut [Vec3],
    pub mass: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    pub radius: &'a [f64],
    pub pos: &'a [Vec3],
    /// The reference positions of the last list build (empty when there are none).
    pub reference: &'a [Vec3],
}

/// What one [`Kick`] pass found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct KickReport {
    /// The first particle (index in the block) whose state is unstable.
    pub first_bad: Option<usize>,
    /// Whether the next drift, with these velocities and forces, will carry some
    /// particle farther than the skin test's limit from its reference position.
    pub next_far: bool,
}

impl Kick<'_> {
    /// Adds gravity `g` to the force sums; with `kick` also kicks by `half` = dt/2.
    /// Reports the first particle whose state is unstable (not finite, outside the
    /// domain, or moving more than a quarter radius per step), and whether the next
    /// step's drift will move a particle farther than `sqrt(limit)` from its reference:
    /// the drift's own operations on the same numbers, so the answer is exact and the
    /// next step may drift block by block inside the pair loop ([`Drift::drift`]).
    pub fn run(self, g: Vec3, half: f64, kick: bool, dt: f64, limit: f64, domain: &Domain) -> KickReport {
        let n = self.force.len();
        let (fs, ts, vs, ws) = (self.force, &self.torque[..n], &mut self.vel[..n], &mut self.omega[..n]);
        let (mass, inv_mass, inv_inertia) = (&self.mass[..n], &self.inv_mass[..n], &self.inv_inertia[..n]);
        let (radius, pos) = (&self.radius[..n], &self.pos[..n]);
        for (f, &m) in fs.iter_mut().zip(mass) {
            *f += g * m;
        }
        let mut report = KickReport { first_bad: None, next_far: self.reference.len() != n };
        let reference = if report.next_far { pos } else { &self.reference[..n] };
        for o in 0..n {
            let dv = fs[o] * (inv_mass[o] * half);
            let x = &pos[o];
            let v = if kick {
                let v = vs[o] + dv;
                let w = ws[o] + ts[o] * (inv_inertia[o] * half);
                (vs[o], ws[o]) = (v, w);
                let finite = (x.x + x.y + x.z + v.x + v.y + v.z + w.x + w.y + w.z).is_finite();
                let stable = finite && v.norm_squared() * dt * dt <= 0.0625 * radius[o] * radius[o] && domain.contains(x);
                if !stable && report.first_bad.is_none() {
                    report.first_bad = Some(o);
                }
                v
            } else {
                vs[o]
            };
            // The next drift: x + (v + dv) dt, as `Drift::drift` computes it.
            let next = x + (v + dv) * dt;
            report.next_far |= (next - reference[o]).norm_squared() > limit;
        }
        report
    }
}
