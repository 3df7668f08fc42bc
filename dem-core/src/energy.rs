//! The energy budget: where the energy of a run is at any time.

use serde::{Deserialize, Serialize};

/// Energies of a run at one instant [J]. With every term counted, `total()` stays
/// constant up to the time-integration error: what kinetic and potential energy
/// lose, the contacts store or dissipate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudget {
    /// Sum of 1/2 m v^2.
    pub kinetic_translational: f64,
    /// Sum of 1/2 I w^2.
    pub kinetic_rotational: f64,
    /// Gravitational potential energy, -sum m g . x (zero level at the origin).
    pub gravitational: f64,
    /// Elastic energy stored in particle-particle contacts (normal, tangential and rolling springs).
    pub contact_elastic: f64,
    /// Energy dissipated so far by viscous damping in contacts.
    pub dissipated_damping: f64,
    /// Energy dissipated so far by sliding and rolling friction in contacts, with what
    /// the springs of ended contacts held and the exchanges of springs whose stiffness
    /// follows the overlap ([`ContactLoad::friction_loss`](crate::ContactLoad::friction_loss)).
    pub dissipated_friction: f64,
    /// Energy stored by force providers (walls, bonds).
    pub provider_stored: f64,
    /// Energy dissipated by force providers.
    pub provider_dissipated: f64,
    /// Work done on the particles by prescribed motion (moving walls).
    pub work_in: f64,
    /// Kinetic and potential energy of the particles removed so far (they left the
    /// domain or a `[[remove]]` region).
    #[serde(default)]
    pub removed: f64,
    /// The run does not book what particle contacts dissipate (`[run]
    /// track_dissipation = false`): nothing is added to `dissipated_damping` and
    /// `dissipated_friction` (zero for a run untracked from its start), and `total()` is
    /// not conserved.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub dissipation_untracked: bool,
}

impl EnergyBudget {
    /// Total mechanical energy plus everything dissipated, minus the work put in:
    /// the conserved quantity (unless [`dissipation_untracked`](Self::dissipation_untracked)).
    pub fn total(&self) -> f64 {
        self.kinetic_translational
            + self.kinetic_rotational
            + self.gravitational
            + self.contact_elastic
            + self.dissipated_damping
            + self.dissipated_friction
            + self.provider_stored
            + self.provider_dissipated
            + self.removed
            - self.work_in
    }

    /// Kinetic energy, translational plus rotational.
    pub fn kinetic(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
}

impl std::fmt::Display for EnergyBudget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "kinetic (translation)  {:>14.6e} J", self.kinetic_translational)?;
        writeln!(f, "kinetic (rotation)     {:>14.6e} J", self.kinetic_rotational)?;
        writeln!(f, "gravitational          {:>14.6e} J", self.gravitational)?;
        writeln!(f, "contact elastic        {:>14.6e} J", self.contact_elastic)?;
        if self.dissipation_untracked {
            writeln!(f, "dissipated, damping    not tracked ([run] track_dissipation = false)")?;
            writeln!(f, "dissipated, friction   not tracked")?;
        } else {
            writeln!(f, "dissipated, damping    {:>14.6e} J", self.dissipated_damping)?;
            writeln!(f, "dissipated, friction   {:>14.6e} J", self.dissipated_friction)?;
        }
        writeln!(f, "providers stored       {:>14.6e} J", self.provider_stored)?;
        writeln!(f, "providers dissipated   {:>14.6e} J", self.provider_dissipated)?;
        writeln!(f, "work in (walls)        {:>14.6e} J", self.work_in)?;
        if self.removed != 0.0 {
            writeln!(f, "removed particles      {:>14.6e} J", self.removed)?;
        }
        let note = if self.dissipation_untracked { " (without the contacts' dissipation: not conserved)" } else { "" };
        write!(f, "total                  {:>14.6e} J{note}", self.total())
    }
}
