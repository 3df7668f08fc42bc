use super::{ContactKinematics, ContactLoad};
use crate::error::ConfigError;
use crate::material::PairProperties;
use serde::de::DeserializeOwned;

/// The stages of the contact pipeline, applied in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Elastic normal force (Hertz).
    Normal,
    /// Normal and tangential damping.
    Damping,
    /// Cohesion (JKR, SJKR ...), may replace the normal force and keep a contact attached.
    Cohesion,
    /// Tangential force (Mindlin spring with Coulomb cap).
    Tangential,
    /// Rolling resistance.
    Rolling,
    /// Twisting resistance.
    Twisting,
}

impl Stage {
    /// All stages in pipeline order.
    pub const ALL: [Stage; 6] = [Stage::Normal, Stage::Damping, Stage::Cohesion, Stage::Tangential, Stage::Rolling, Stage::Twisting];

    /// The scene keyword of the stage (`normal`, `damping`, ...).
    pub fn keyword(self) -> &'static str {
        match self {
            Stage::Normal => "normal",
            Stage::Damping => "damping",
            Stage::Cohesion => "cohesion",
            Stage::Tangential => "tangential",
            Stage::Rolling => "rolling",
            Stage::Twisting => "twisting",
        }
    }
}

/// A parameter an effect reads, with units and physical bounds: the diagnosis loop
/// uses these as its candidates.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ParamInfo {
    /// Parameter key in the effect's scene table, or the pair-table field it reads.
    pub name: &'static str,
    /// SI units.
    pub units: &'static str,
    /// Lower physical bound.
    pub min: f64,
    /// Upper physical bound.
    pub max: f64,
    /// A physical perturbation for sensitivity work (signatures, finite differences),
    /// in the same units; 0 where no absolute one fits (moduli, densities: then 5 %
    /// of the value, `dem_core::model::Param::probe_amplitude`).
    pub probe: f64,
    /// What it means.
    pub doc: &'static str,
}

/// One contact effect, built for one pair of materials. Object safe: a law holds
/// its effects as `Box<dyn ContactEffect>`.
pub trait ContactEffect: Send + Sync + std::fmt::Debug {
    /// Number of `f64` history slots per contact (0 when stateless).
    fn state_len(&self) -> usize {
        0
    }

    /// How far beyond touching the effect acts, for effective radius `r_eff` [m].
    fn reach(&self, _r_eff: f64) -> f64 {
        0.0
    }

    /// Adds this effect's contribution to `load`; `state` is this effect's history.
    ///
    /// History increments take [`ContactKinematics::spring_dt`], 0 where the state
    /// is held (set-up, `Simulation::contacts`). An effect that caps its force so
    /// that the stored spring carries all of it sets [`ContactLoad::sliding`], so that
    /// a later evaluation of the same history can leave the dashpot out and give the
    /// same force. Called with `load.active` false too, for a contact that ended or
    /// never formed (a law with reach, a wall touch); the law then zeroes the history,
    /// so an effect whose history holds energy books it in `load.friction_loss`. A
    /// tangential effect sets `load.tangential_stiffness_before` either way (EPSD2 reads
    /// it).
    fn apply(&self, k: &ContactKinematics, state: &mut [f64], load: &mut ContactLoad);

    /// Rewrites `state` for the same contact seen with i and j exchanged (after a
    /// reorder). The default negates every slot, right for relative vectors such as a
    /// tangential displacement or a rolling torque; flags must override it.
    fn swap_state(&self, state: &mut [f64]) {
        state.iter_mut().for_each(|x| *x = -*x);
    }

    /// Elastic energy held by this effect in the contact [J].
    fn stored_energy(&self, _k: &ContactKinematics, _state: &[f64], _load: &ContactLoad) -> f64 {
        0.0
    }
}

/// How an effect is built from its scene parameters: implemented next to each effect
/// and registered with one line, `r.add::<MyEffect>()`.
pub trait EffectFactory: ContactEffect + Sized + 'static {
    /// Scene keyword (the file stem).
    const KEYWORD: &'static str;
    /// Pipeline stage.
    const STAGE: Stage;
    /// Parameters read by the effect (its own and the pair-table ones it uses).
    const PARAMS: &'static [ParamInfo];
    /// One-line description.
    const DOC: &'static str;
    /// Stages that must be present in the same law (e.g. EPSD2 reads the tangential stiffness).
    const REQUIRES: &'static [Stage] = &[];
    /// Scene parameters (deserialised from the effect's inline table; use
    /// `#[serde(deny_unknown_fields)]`).
    type Params: DeserializeOwned;
    /// Builds the effect for one pair of materials; validate here, never in `apply`.
    fn build(params: Self::Params, pair: &PairProperties) -> Result<Self, ConfigError>;
}
