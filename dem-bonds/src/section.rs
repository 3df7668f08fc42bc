//! Bonds in a model document, read by dem-core's model runner through [`register`]:
//!
//! ```toml
//! [bonds]
//! table = "bonds.toml"        # the bond table (relative to the document)
//! gap_factor = 1.01
//! strength_scale = 1.0        # multiplies sigma_c and tau_c of every type
//! stiffness_scale = 1.0       # multiplies S_n and S_t of every type
//! damping_ratio = 0.0
//! sample_spread = false       # seeded from the document's seed
//! ```

use crate::{BondOptions, BondSet, BondTable, SharedBonds};
use dem_core::contact::ParamInfo;
use dem_core::model::{ModelRegistry, Part, Section, SectionInfo, param};
use dem_core::{ConfigError, EffectRegistry, Scene, Simulation};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `[bonds]` of a model document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondsSpec {
    /// Path of the bond table (format of `shared/data/seed-tables.toml`).
    pub table: String,
    /// Bond neighbours closer than `gap_factor x (r_i + r_j) + gap`.
    #[serde(default = "default_gap_factor")]
    pub gap_factor: f64,
    /// Absolute extra gap [m].
    #[serde(default)]
    pub gap: f64,
    /// Multiplies every critical stress (sigma_c, tau_c).
    #[serde(default = "one")]
    pub strength_scale: f64,
    /// Multiplies every stiffness (S_n, S_t).
    #[serde(default = "one")]
    pub stiffness_scale: f64,
    /// Bond damping ratio.
    #[serde(default)]
    pub damping_ratio: f64,
    /// Sample the table's spreads per bond (seeded from the document's seed).
    #[serde(default)]
    pub sample_spread: bool,
}

fn default_gap_factor() -> f64 {
    1.01
}
fn one() -> f64 {
    1.0
}

#[derive(Deserialize)]
struct Doc {
    bonds: BondsSpec,
}

const STRENGTH: ParamInfo =
    ParamInfo { name: "strength_scale", units: "1", min: 1e-6, max: 1e6, probe: 0.1, doc: "factor on every bond's critical stresses" };
const STIFFNESS: ParamInfo =
    ParamInfo { name: "stiffness_scale", units: "1", min: 1e-6, max: 1e6, probe: 0.1, doc: "factor on every bond's stiffnesses" };
const DAMPING: ParamInfo = ParamInfo { name: "damping_ratio", units: "1", min: 0.0, max: 1.0, probe: 0.05, doc: "bond damping ratio" };
const GAP: ParamInfo =
    ParamInfo { name: "gap_factor", units: "1", min: 0.5, max: 2.0, probe: 0.005, doc: "bond-forming distance over the sum of radii" };

/// The bonds section (`[bonds]`).
pub struct BondsSection;

/// Registers the bonds section: one line in a program's registry set-up.
pub fn register(r: &mut ModelRegistry) {
    r.add_section(BondsSection);
}

impl BondsSection {
    fn table(part: &Part, spec: &BondsSpec) -> Result<(PathBuf, BondTable), ConfigError> {
        let path = part.base_dir().join(&spec.table);
        let mut table = BondTable::from_file(&path).map_err(|e| ConfigError::invalid("bonds.table", &spec.table, e.to_string()))?;
        for e in &mut table.entries {
            e.sn *= spec.stiffness_scale;
            e.st *= spec.stiffness_scale;
            e.sigma_c *= spec.strength_scale;
            e.tau_c *= spec.strength_scale;
        }
        Ok((path, table))
    }
}

impl Section for BondsSection {
    fn name(&self) -> &'static str {
        "bonds"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["bonds"]
    }

    fn check(&self, part: &Part, _scene: &Scene) -> Result<SectionInfo, ConfigError> {
        let spec = part.parse::<Doc>()?.bonds;
        let params = vec![
            param("bonds.strength_scale", spec.strength_scale, STRENGTH),
            param("bonds.stiffness_scale", spec.stiffness_scale, STIFFNESS),
            param("bonds.damping_ratio", spec.damping_ratio, DAMPING),
            param("bonds.gap_factor", spec.gap_factor, GAP),
        ];
        for p in &params {
            p.check()?;
        }
        let (path, _) = Self::table(part, &spec)?;
        let canonical = serde_json::to_value(&spec).map_err(|e| ConfigError::Parse(format!("bonds: {e}")))?;
        Ok(SectionInfo { canonical, files: vec![path], params })
    }

    fn build(&self, part: &Part, sim: &mut Simulation, _effects: &EffectRegistry) -> Result<(), ConfigError> {
        let spec = part.parse::<Doc>()?.bonds;
        let (_, table) = Self::table(part, &spec)?;
        let options = BondOptions {
            gap_factor: spec.gap_factor,
            gap: spec.gap,
            sample_spread: spec.sample_spread,
            seed: sim.scene().derived_seed("bonds"),
            damping_ratio: spec.damping_ratio,
            print_summary: false,
        };
        let set = BondSet::create(sim, &table, &options).map_err(|e| ConfigError::invalid("bonds", "?", e.to_string()))?;
        sim.add_provider(SharedBonds::new(set).provider())
    }
}
