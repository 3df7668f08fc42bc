//! The hook through which other crates add forces to a step: walls (`dem-geometry`),
//! bonds (`dem-bonds`), or anything else that is not a pair-list contact.

use crate::error::RunError;
use crate::math::Vec3;
use crate::output::vtk::Frame;
use crate::particles::Particles;

pub use crate::checkpoint_format::ProviderState;

/// Where a step stands, for providers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepContext<'a> {
    /// Step number being computed (1 for the first step).
    pub step: u64,
    /// Time at the end of the step [s].
    pub time: f64,
    /// Time step [s].
    pub dt: f64,
    /// How far contact springs advance in this evaluation [s]
    /// ([`ContactKinematics::spring_dt`](crate::ContactKinematics::spring_dt)): `dt` in
    /// a step, 0 where the forces are computed at a fixed state (set-up, a provider
    /// added, a particle moved), so that such a call does not load them. A provider
    /// books losses and work only from calls with `spring_dt > 0` (bonds commit theirs
    /// in `after_step`, which fixed-state calls never reach).
    pub spring_dt: f64,
    /// Velocities predicted at the force time from the last step's total force,
    /// v + F dt / 2m (the core's pairs use them for dashpots and spring increments),
    /// one per particle; empty where there is no prediction (a provider's own tests),
    /// and then the velocities themselves stand in.
    pub vel_pred: &'a [Vec3],
    /// Angular velocities predicted at the force time, as `vel_pred`.
    pub omega_pred: &'a [Vec3],
}

/// Energy held, lost and put in by a provider, for the energy budget [J].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProviderEnergy {
    /// Elastic energy stored now (e.g. in bonds or wall contacts).
    pub stored: f64,
    /// Energy dissipated so far.
    pub dissipated: f64,
    /// Work done on the particles so far by prescribed motion (moving walls).
    pub work_in: f64,
}

/// Something that adds forces and torques to particles every step.
///
/// Forces must be added in an order that does not depend on the thread count.
pub trait ForceProvider: Send + Sync {
    /// Short name, for messages and output parts.
    fn name(&self) -> &str;

    /// The particles were reordered: new index `k` holds old index `order[k]`.
    /// Providers that store particle indices remap them here.
    fn on_reorder(&mut self, _order: &[u32], _particles: &Particles) {}

    /// A pair list was just built: until the next call no particle moves farther than
    /// `max_move` (half the skin) from where it is now, so a provider may keep a list of
    /// the particles that can reach it, as the core keeps its pair list.
    fn on_list_build(&mut self, _particles: &Particles, _max_move: f64) {}

    /// A stable time-step limit this provider imposes, with the reason.
    fn stable_time_step(&self, _particles: &Particles) -> Option<(f64, String)> {
        None
    }

    /// Adds forces and torques (indexed like `particles`) onto `force` and `torque`,
    /// which hold this step's contact sums (add, never assign). While this runs the sums
    /// are lent out: `particles.force` and `particles.torque` are empty.
    fn add_forces(&mut self, ctx: &StepContext, particles: &Particles, force: &mut [Vec3], torque: &mut [Vec3]) -> Result<(), RunError>;

    /// Called once the step is complete (update prescribed motion, record load cells).
    fn after_step(&mut self, _ctx: &StepContext, _particles: &Particles) -> Result<(), RunError> {
        Ok(())
    }

    /// Energy for the budget.
    fn energy(&self) -> ProviderEnergy {
        ProviderEnergy::default()
    }

    /// Output parts for a VTK frame (name, frame).
    fn frames(&self, _particles: &Particles) -> Vec<(String, Frame)> {
        Vec::new()
    }

    /// State to store in a checkpoint, encoded with [`ProviderState::encode`] (CBOR bytes,
    /// compact at a million bonds); the message of an error names what could not be
    /// encoded.
    fn checkpoint(&self) -> Result<ProviderState, String> {
        Ok(ProviderState::none())
    }

    /// Restores the state written by [`checkpoint`](Self::checkpoint), for the restored
    /// `particles` (already checked: lengths, ids, finite values). The state comes from a
    /// file: check every index and length against `particles` and this provider before
    /// changing anything, and say what is wrong in the message, so that a damaged file is
    /// an error, never a panic or a silently different run.
    fn restore(&mut self, _state: &ProviderState, _particles: &Particles) -> Result<(), String> {
        Ok(())
    }

    /// A stage of the experiment begins at `time` (walls start or stop moving).
    fn on_stage(&mut self, _stage: &str, _time: f64) {}

    /// A quantity this provider measures, by name (`wall.platen.displacement`,
    /// `bonds.broken` ...), for stage conditions and reports; `None` when unknown.
    fn observe(&self, _quantity: &str) -> Option<f64> {
        None
    }

    /// The names [`observe`](Self::observe) answers, for messages.
    fn observables(&self) -> Vec<String> {
        Vec::new()
    }
}
