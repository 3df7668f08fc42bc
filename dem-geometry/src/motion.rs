//! Prescribed and force-controlled wall motion.
//!
//! A wall moves rigidly: a point `p0` of its initial geometry is at
//! `origin + d(t) + R(theta(t)) (p0 - origin)` at time t, with `d` the displacement and
//! `R` the rotation by `theta` about `axis` through `origin`.

use crate::error::GeometryError;
use dem_core::Vec3;
use dem_core::math::vec3;
use serde::{Deserialize, Serialize};

/// How a wall moves (`motion = "fixed"`, `motion = { linear = { velocity = [..] } }`, ...).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Motion {
    /// Does not move.
    #[default]
    Fixed,
    /// Constant velocity from t = 0.
    Linear {
        /// Velocity [m/s].
        velocity: [f64; 3],
    },
    /// Piecewise-linear schedule of the velocity or of the displacement over `times`;
    /// before the first time the first value holds, after the last the last value
    /// (a velocity keeps moving the wall, a displacement holds it).
    Schedule {
        /// Increasing times [s].
        times: Vec<f64>,
        /// Velocities at `times` [m/s] (give this or `displacements`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        velocities: Option<Vec<[f64; 3]>>,
        /// Displacements from the initial position at `times` [m].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        displacements: Option<Vec<[f64; 3]>>,
    },
    /// Rotation at a constant rate about an axis.
    Rotation {
        /// A point on the axis [m].
        origin: [f64; 3],
        /// Axis direction (normalised here).
        axis: [f64; 3],
        /// Angular rate [rad/s] (right-hand rule about `axis`).
        rate: f64,
    },
    /// Force-controlled platen: moves along `direction` at
    /// v = clamp(gain (target_force - F), -max_speed, max_speed), with F the force the
    /// particles exert on the wall against `direction` (the load it measures).
    Servo {
        /// Unit direction of travel when the load is below the target.
        direction: [f64; 3],
        /// Target load [N].
        target_force: f64,
        /// Gain [m/(s N)].
        gain: f64,
        /// Speed limit [m/s].
        max_speed: f64,
    },
}

impl Motion {
    /// Checks the parameters; `field` is the motion's path for errors.
    pub fn validate(&self, field: &str) -> Result<(), GeometryError> {
        let finite = |name: &str, v: &[f64]| -> Result<(), GeometryError> {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(GeometryError::invalid(format!("{field}.{name}"), format!("{v:?}"), "must be finite numbers"))
            }
        };
        match self {
            Motion::Fixed => Ok(()),
            Motion::Linear { velocity } => finite("linear.velocity", velocity),
            Motion::Schedule { times, velocities, displacements } => {
                let f = format!("{field}.schedule");
                if times.is_empty() || times.windows(2).any(|w| w[1] <= w[0]) || !times.iter().all(|t| t.is_finite()) {
                    return Err(GeometryError::invalid(
                        format!("{f}.times"),
                        format!("{times:?}"),
                        "give at least one time, strictly increasing",
                    ));
                }
                let vals = match (velocities, displacements) {
                    (Some(v), None) => v,
                    (None, Some(d)) => d,
                    _ => {
                        return Err(GeometryError::invalid(
                            format!("{f}.velocities"),
                            "both or neither",
                            "give exactly one of `velocities` or `displacements`",
                        ));
                    }
                };
                if vals.len() != times.len() {
                    return Err(GeometryError::invalid(f.clone(), vals.len(), format!("give one value per time ({} times)", times.len())));
                }
                finite("schedule values", &vals.iter().flatten().copied().collect::<Vec<_>>())
            }
            Motion::Rotation { origin, axis, rate } => {
                finite("rotation.origin", origin)?;
                finite("rotation.rate", &[*rate])?;
                if vec3(*axis).norm().is_nan() || vec3(*axis).norm() <= 0.0 {
                    return Err(GeometryError::invalid(format!("{field}.rotation.axis"), format!("{axis:?}"), "must be a non-zero vector"));
                }
                Ok(())
            }
            Motion::Servo { direction, target_force, gain, max_speed } => {
                if vec3(*direction).norm().is_nan() || vec3(*direction).norm() <= 0.0 {
                    return Err(GeometryError::invalid(
                        format!("{field}.servo.direction"),
                        format!("{direction:?}"),
                        "must be a non-zero vector",
                    ));
                }
                finite("servo.target_force", &[*target_force])?;
                if !(*gain > 0.0 && gain.is_finite()) {
                    return Err(GeometryError::invalid(format!("{field}.servo.gain"), gain, "must be > 0 [m/(s N)]"));
                }
                if !(*max_speed > 0.0 && max_speed.is_finite()) {
                    return Err(GeometryError::invalid(format!("{field}.servo.max_speed"), max_speed, "must be > 0 [m/s]"));
                }
                Ok(())
            }
        }
    }

    /// The rotation origin, where the motion has one.
    pub fn origin(&self) -> Option<Vec3> {
        match self {
            Motion::Rotation { origin, .. } => Some(vec3(*origin)),
            _ => None,
        }
    }
}

/// The pose and velocity of a wall at some time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Time [s].
    pub time: f64,
    /// Displacement from the initial position [m].
    pub displacement: Vec3,
    /// Rotation angle about the motion's axis [rad].
    pub angle: f64,
    /// Linear velocity [m/s].
    pub velocity: Vec3,
    /// Angular velocity [rad/s].
    pub omega: Vec3,
}

/// Displacement and velocity of a piecewise-linear velocity schedule at `t`.
fn velocity_schedule(times: &[f64], v: &[[f64; 3]], t: f64) -> (Vec3, Vec3) {
    let vv = |k: usize| vec3(v[k]);
    let mut d = Vec3::zeros();
    if t <= times[0] {
        return (vv(0) * t, vv(0));
    }
    d += vv(0) * times[0];
    for k in 0..times.len() - 1 {
        let (t0, t1) = (times[k], times[k + 1]);
        if t <= t1 {
            let s = (t - t0) / (t1 - t0);
            let vt = vv(k) + (vv(k + 1) - vv(k)) * s;
            d += (vv(k) + vt) * 0.5 * (t - t0);
            return (d, vt);
        }
        d += (vv(k) + vv(k + 1)) * 0.5 * (t1 - t0);
    }
    let last = times.len() - 1;
    d += vv(last) * (t - times[last]);
    (d, vv(last))
}

/// Displacement and velocity of a piecewise-linear displacement schedule at `t`.
fn displacement_schedule(times: &[f64], x: &[[f64; 3]], t: f64) -> (Vec3, Vec3) {
    if t <= times[0] {
        return (vec3(x[0]), Vec3::zeros());
    }
    for k in 0..times.len() - 1 {
        let (t0, t1) = (times[k], times[k + 1]);
        if t <= t1 {
            let v = (vec3(x[k + 1]) - vec3(x[k])) / (t1 - t0);
            return (vec3(x[k]) + v * (t - t0), v);
        }
    }
    (vec3(x[times.len() - 1]), Vec3::zeros())
}

impl Motion {
    /// Advances `pose` to time `t`. Prescribed motions are exact functions of time; the
    /// servo integrates its last velocity (set by [`Motion::servo_update`]).
    pub fn advance(&self, pose: &mut Pose, t: f64) {
        match self {
            Motion::Fixed => {}
            Motion::Linear { velocity } => {
                pose.velocity = vec3(*velocity);
                pose.displacement = pose.velocity * t;
            }
            Motion::Schedule { times, velocities, displacements } => {
                let (d, v) = match (velocities, displacements) {
                    (Some(v), _) => velocity_schedule(times, v, t),
                    (None, Some(x)) => displacement_schedule(times, x, t),
                    (None, None) => (Vec3::zeros(), Vec3::zeros()),
                };
                pose.displacement = d;
                pose.velocity = v;
            }
            Motion::Rotation { axis, rate, .. } => {
                pose.angle = rate * t;
                pose.omega = vec3(*axis).normalize() * *rate;
            }
            Motion::Servo { .. } => {
                if t > pose.time {
                    pose.displacement += pose.velocity * (t - pose.time);
                }
            }
        }
        pose.time = t;
    }

    /// Sets the servo velocity from the force `wall_force` the particles exert on the wall.
    pub fn servo_update(&self, pose: &mut Pose, wall_force: &Vec3) {
        if let Motion::Servo { direction, target_force, gain, max_speed } = self {
            let dir = vec3(*direction).normalize();
            let load = -wall_force.dot(&dir);
            pose.velocity = dir * (gain * (target_force - load)).clamp(-max_speed, *max_speed);
        }
    }

    /// The rotation axis (unit), if any.
    pub fn axis(&self) -> Vec3 {
        match self {
            Motion::Rotation { axis, .. } => vec3(*axis).normalize(),
            _ => Vec3::z(),
        }
    }
}
