//! An experiment as a list of stages (`[[stage]]`): fill, settle, lift, settle ...
//! Each stage runs until its length (`duration` or `steps`) is reached, or earlier
//! when one of its `until` conditions holds; at its start it can freeze or release
//! particle types, change the time step and the frame interval, and walls can start
//! or stop moving (`dem-geometry`: `start = "lift"`). `[[remove]]` keeps only the
//! particles inside a region; what it removes is counted by stage.
//!
//! ```toml
//! [[stage]]
//! name = "settle"
//! duration = 0.5                     # at most
//! until = [{ quantity = "kinetic_energy", below = 1e-7 }]
//! min_duration = 0.05                # conditions are tested after this
//!
//! [[stage]]
//! name = "lift"
//! duration = 1.0
//!
//! [[remove]]
//! name = "apron"
//! region = { cylinder = { base = [0.0, 0.0, -0.01], radius = 0.1, height = 0.2 } }
//! ```
//!
//! `[[record]]` samples quantities into a time series while the run goes on (as
//! LIGGGHTS' `fix ave/time` or EDEM's data export): saved with every checkpoint, so a
//! resumed run's series is whole, and written as CSV (`<output.dir>/<name>.csv`,
//! atomically) at the end of every stage:
//!
//! ```toml
//! [[record]]
//! name = "load"                      # -> load.csv
//! every = 50                         # steps
//! quantities = ["wall.top.displacement", "wall.top.force_z", "kinetic_energy"]
//! stage = "crush"                    # only during this stage (default: always)
//! ```
//!
//! Quantities for conditions and records: `time`, `stage_time`, `kinetic_energy` [J],
//! `kinetic_energy_per_particle` [J], `max_speed` [m/s], `contact_energy` [J],
//! `particles`, `removed`, and
//! whatever the force providers report ([`ForceProvider::observe`](crate::ForceProvider::observe):
//! `wall.<name>.displacement`, `wall.<name>.force`, `bonds.broken` ...).

use crate::error::{ConfigError, positive};
use crate::region::Region;
use serde::{Deserialize, Serialize};

/// `[[stage]]`: one stage of an experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    /// Name (wall motions and outputs refer to it; reports list removals by it).
    pub name: String,
    /// Longest simulated time of the stage [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Longest step count of the stage (used when `duration` is absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// The stage ends early when any of these holds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub until: Vec<Condition>,
    /// The conditions are tested only after this much of the stage [s].
    #[serde(default)]
    pub min_duration: f64,
    /// Test the conditions every this many steps.
    #[serde(default = "default_check_every")]
    pub check_every: u64,
    /// Time step of the stage [s] (default: the run's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Particle types frozen at the start of the stage.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub freeze: Vec<String>,
    /// Particle types released at the start of the stage.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub release: Vec<String>,
    /// Frame interval during the stage in steps (default: `output.every`; 0: none but the last).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_every: Option<u64>,
}

/// Whether `name` (if given) is one of `stages`: an error naming `field` and the
/// known stages if not.
fn known_stage(field: &str, name: Option<&str>, stages: &[StageSpec]) -> Result<(), ConfigError> {
    match name {
        Some(s) if !stages.iter().any(|st| st.name == s) => Err(ConfigError::Unknown {
            field: field.into(),
            what: "stage".into(),
            name: s.into(),
            known: stages.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
        }),
        _ => Ok(()),
    }
}

fn default_check_every() -> u64 {
    100
}

/// A condition on an observed quantity: it holds when the value is below `below`
/// (if given) or above `above` (if given).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// The quantity (see the module docs).
    pub quantity: String,
    /// Holds when the quantity is below this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// Holds when the quantity is above this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
}

impl Condition {
    /// Whether the condition holds for `value`.
    pub fn holds(&self, value: f64) -> bool {
        self.below.is_some_and(|b| value < b) || self.above.is_some_and(|a| value > a)
    }
}

impl StageSpec {
    /// Checks the stage; `field` is its path in the scene.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        if self.name.is_empty() {
            return Err(ConfigError::invalid(format!("{field}.name"), "\"\"", "give the stage a name"));
        }
        match (self.duration, self.steps) {
            (Some(d), _) => {
                positive(&format!("{field}.duration"), d)?;
                if d > 1e6 {
                    return Err(ConfigError::invalid(format!("{field}.duration"), d, "must be at most 1e6 s"));
                }
            }
            (None, Some(_)) => {}
            (None, None) => {
                return Err(ConfigError::invalid(
                    format!("{field}.duration"),
                    "missing",
                    "give `duration` [s] or `steps`: the longest the stage may run (`until` can end it earlier)",
                ));
            }
        }
        if !(self.min_duration.is_finite() && self.min_duration >= 0.0) {
            return Err(ConfigError::invalid(format!("{field}.min_duration"), self.min_duration, "must be a finite time >= 0 [s]"));
        }
        if self.check_every == 0 {
            return Err(ConfigError::invalid(format!("{field}.check_every"), 0, "must be at least 1 step"));
        }
        if let Some(dt) = self.dt {
            positive(&format!("{field}.dt"), dt)?;
        }
        for (k, c) in self.until.iter().enumerate() {
            let f = format!("{field}.until[{k}]");
            if c.below.is_none() && c.above.is_none() {
                return Err(ConfigError::invalid(format!("{f}.below"), "missing", "give `below` or `above`"));
            }
            for v in [c.below, c.above].into_iter().flatten() {
                if !v.is_finite() {
                    return Err(ConfigError::invalid(f.clone(), v, "thresholds must be finite numbers"));
                }
            }
        }
        Ok(())
    }
}

/// `[[remove]]`: particles outside `region` are removed (and counted), every
/// `every` steps. A pile's apron, or material that falls off a plate, leaves the run
/// instead of running across an infinite floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RemoveSpec {
    /// Name, for reports.
    pub name: String,
    /// The region whose particles are kept.
    pub region: Region,
    /// Test every this many steps.
    #[serde(default = "default_check_every")]
    pub every: u64,
    /// Only from this stage on (default: from the start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_stage: Option<String>,
}

impl RemoveSpec {
    /// Checks the spec; `field` is its path in the scene.
    pub fn validate(&self, field: &str, stages: &[StageSpec]) -> Result<(), ConfigError> {
        self.region.validate(&format!("{field}.region"))?;
        if self.every == 0 {
            return Err(ConfigError::invalid(format!("{field}.every"), 0, "must be at least 1 step"));
        }
        known_stage(&format!("{field}.from_stage"), self.from_stage.as_deref(), stages)?;
        Ok(())
    }
}

/// `[[record]]`: a time series of observed quantities (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Name; the series is written to `<name>.csv`.
    pub name: String,
    /// Sample every this many steps.
    #[serde(default = "default_check_every")]
    pub every: u64,
    /// The quantities, columns after `time` and `step`.
    pub quantities: Vec<String>,
    /// Only during this stage (default: every stage).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
}

impl RecordSpec {
    /// Checks the spec; `field` is its path in the scene. (Whether the quantities
    /// exist is checked when the simulation is built: the providers name theirs.)
    pub fn validate(&self, field: &str, stages: &[StageSpec]) -> Result<(), ConfigError> {
        if self.every == 0 {
            return Err(ConfigError::invalid(format!("{field}.every"), 0, "must be at least 1 step"));
        }
        if self.quantities.is_empty() {
            return Err(ConfigError::invalid(format!("{field}.quantities"), "[]", "name at least one quantity, e.g. \"kinetic_energy\""));
        }
        if self.name.is_empty() || self.name.contains(['/', '\\']) {
            return Err(ConfigError::invalid(format!("{field}.name"), &self.name, "give a plain file name stem, e.g. \"load\""));
        }
        known_stage(&format!("{field}.stage"), self.stage.as_deref(), stages)?;
        Ok(())
    }
}

/// A recorded time series: `time`, `step`, then the quantities.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// The record's name.
    pub name: String,
    /// Column names (`time`, `step`, the quantities).
    pub columns: Vec<String>,
    /// Rows of values, in time order.
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    /// The column `name` (none if it is not recorded).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    /// The series as CSV with a header.
    pub fn to_csv(&self) -> String {
        let mut s = self.columns.join(",");
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(","));
            s.push('\n');
        }
        s
    }
}

/// `[[factory]]`: particles inserted over time into a region (a pour, a hopper
/// feed), as LIGGGHTS' `insert/rate/region` and EDEM's dynamic factories do: every
/// `every` steps, as many particles as `rate` asks for by then are placed at random
/// where they overlap nothing; those that find no room are tried again at the next
/// insertion. Counted by stage in the reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FactorySpec {
    /// Name, for reports.
    pub name: String,
    /// Particle type name.
    #[serde(rename = "type")]
    pub kind: String,
    /// Where particles appear (wholly inside).
    pub region: Region,
    /// How many particles in all.
    pub count: u64,
    /// Particles per second.
    pub rate: f64,
    /// Radius or `[min, max]` range [m].
    pub radius: crate::scene::RadiusSpec,
    /// Initial velocity [m/s].
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Insert every this many steps.
    #[serde(default = "default_check_every")]
    pub every: u64,
    /// Only during this stage (default: from the start until done).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
}

impl FactorySpec {
    /// Checks the spec; `field` is its path in the scene.
    pub fn validate(&self, field: &str, stages: &[StageSpec]) -> Result<(), ConfigError> {
        self.region.validate(&format!("{field}.region"))?;
        positive(&format!("{field}.rate"), self.rate)?;
        if self.count > crate::scene::MAX_PARTICLES_PER_SOURCE {
            return Err(ConfigError::invalid(format!("{field}.count"), self.count, "is more than one source may make; lower it"));
        }
        if self.every == 0 {
            return Err(ConfigError::invalid(format!("{field}.every"), 0, "must be at least 1 step"));
        }
        if !self.velocity.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::invalid(format!("{field}.velocity"), format!("{:?}", self.velocity), "must be finite [m/s]"));
        }
        known_stage(&format!("{field}.stage"), self.stage.as_deref(), stages)?;
        Ok(())
    }
}
