//! An impact recorder: steps a simulation through one collision of two particles and
//! reports what a law is checked against by hand (the largest overlap and normal
//! force, contact start and end, the velocities before and after).
//!
//! ```
//! use dem_core::builder::SceneBuilder;
//! use dem_core::impact::record_impact;
//! use dem_core::{EffectRegistry, Material};
//! let mut sim = SceneBuilder::new()
//!     .material(Material::from_youngs("glass", 4.8e10, 0.2, 2800.0))
//!     .interaction("glass", "glass", 0.5, 0.3, 0.0)
//!     .dt(2e-7)
//!     .sphere("glass", 0.01, [-0.0101, 0.0, 0.0], [1.0, 0.0, 0.0])
//!     .sphere("glass", 0.01, [0.0101, 0.0, 0.0], [-1.0, 0.0, 0.0])
//!     .build_simulation(&EffectRegistry::with_core())
//!     .unwrap();
//! let rec = record_impact(&mut sim, 0, 1, 100_000).unwrap();
//! assert!((rec.restitution() - 0.5).abs() < 1e-3);
//! assert!(rec.max_overlap > 0.0 && rec.duration() > 0.0);
//! ```

use crate::error::RunError;
use crate::math::Vec3;
use crate::particles::ParticleId;
use crate::simulation::Simulation;

/// What happened during the impact of two particles.
#[derive(Clone, Debug)]
pub struct ImpactRecord {
    /// Steps run.
    pub steps: u64,
    /// Steps after which the pair was reported touching by `contacts()`.
    pub contact_steps: u64,
    /// Contact onset, interpolated linearly between the samples around it [s].
    pub onset: f64,
    /// Contact end, interpolated linearly between the samples around it [s].
    pub end: f64,
    /// Largest overlap r_a + r_b - |x_a - x_b| sampled at the end of a step [m].
    pub max_overlap: f64,
    /// Largest normal force magnitude reported by `contacts()` [N].
    pub max_normal_force: f64,
    /// Unit normal from b to a at the largest overlap.
    pub normal_at_max: Vec3,
    /// Velocities of a and b before the impact.
    pub v_before: [Vec3; 2],
    /// Angular velocities of a and b before the impact.
    pub w_before: [Vec3; 2],
    /// Velocities of a and b after the impact.
    pub v_after: [Vec3; 2],
    /// Angular velocities of a and b after the impact.
    pub w_after: [Vec3; 2],
}

impl ImpactRecord {
    /// Contact duration from the interpolated onset and end [s].
    pub fn duration(&self) -> f64 {
        self.end - self.onset
    }

    /// Normal coefficient of restitution -(v_rel' . n) / (v_rel . n), with n the normal
    /// at the largest overlap.
    pub fn restitution(&self) -> f64 {
        let n = self.normal_at_max;
        -(self.v_after[0] - self.v_after[1]).dot(&n) / (self.v_before[0] - self.v_before[1]).dot(&n)
    }
}

/// Overlap, unit normal from b to a, and (velocity, spin) of a and b.
type PairState = (f64, Vec3, [(Vec3, Vec3); 2]);

/// Steps `sim` until particles `a` and `b` have touched and separated again (and
/// three steps more), sampling the overlap every step. Errors: an unknown id, the two
/// already touching, or no complete impact within `max_steps`.
pub fn record_impact(sim: &mut Simulation, a: ParticleId, b: ParticleId, max_steps: u64) -> Result<ImpactRecord, RunError> {
    let bad = |m: String| RunError::Config(crate::error::ConfigError::invalid("impact", format!("particles {a} and {b}"), m));
    let state = |sim: &Simulation, id: ParticleId| {
        let i = sim.index_of(id)?;
        let p = sim.particles();
        Some((p.pos[i], p.vel[i], p.omega[i], p.radius[i]))
    };
    let pair = |sim: &Simulation| -> Result<PairState, RunError> {
        let (Some((xa, va, wa, ra)), Some((xb, vb, wb, rb))) = (state(sim, a), state(sim, b)) else {
            return Err(bad("name no particles of the simulation".into()));
        };
        Ok((ra + rb - (xa - xb).norm(), (xa - xb).normalize(), [(va, wa), (vb, wb)]))
    };
    let dt = sim.dt();
    let (mut prev, _, before) = pair(sim)?;
    if prev >= 0.0 {
        return Err(bad(format!("must start apart (overlap {prev:e} m)")));
    }
    let mut rec = ImpactRecord {
        steps: 0,
        contact_steps: 0,
        onset: f64::NAN,
        end: f64::NAN,
        max_overlap: 0.0,
        max_normal_force: 0.0,
        normal_at_max: Vec3::zeros(),
        v_before: [before[0].0, before[1].0],
        w_before: [before[0].1, before[1].1],
        v_after: [Vec3::zeros(); 2],
        w_after: [Vec3::zeros(); 2],
    };
    let mut after = 0;
    for k in 1..=max_steps {
        sim.step()?;
        rec.steps = k;
        let (d, n, now) = pair(sim)?;
        let touching: Vec<_> = sim.contacts().into_iter().filter(|c| (c.i == a && c.j == b) || (c.i == b && c.j == a)).collect();
        if !touching.is_empty() {
            rec.contact_steps += 1;
            rec.max_normal_force = touching.iter().map(|c| c.normal_force.norm()).fold(rec.max_normal_force, f64::max);
        }
        let t = k as f64 * dt;
        if prev <= 0.0 && d > 0.0 && rec.onset.is_nan() {
            rec.onset = t - dt * d / (d - prev);
        }
        if prev > 0.0 && d <= 0.0 {
            rec.end = t - dt * d / (d - prev);
        }
        if d > rec.max_overlap {
            rec.max_overlap = d;
            rec.normal_at_max = n;
        }
        prev = d;
        if !rec.end.is_nan() {
            after += 1;
            if after > 3 {
                rec.v_after = [now[0].0, now[1].0];
                rec.w_after = [now[0].1, now[1].1];
                if !touching.is_empty() {
                    return Err(bad("are still reported in contact after they separated (a cohesive law?)".into()));
                }
                return Ok(rec);
            }
        }
    }
    Err(bad(format!("made no complete impact within {max_steps} steps (onset {:e} s, largest overlap {:e} m)", rec.onset, rec.max_overlap)))
}
