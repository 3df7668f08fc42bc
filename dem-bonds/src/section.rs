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
//!
//! [bonds.radial_scale]         # optional: weaker, softer bonds toward a body's axis
//! origin = [0.0, 0.0, 0.0]     # a point of the body's axis [m] (default the origin)
//! axis = [1.0, 0.0, 0.0]       # the axis direction (normalised; not zero)
//! radius = 0.036               # the body's outer radius R [m] (> 0)
//! strength_at_centre = 1.0     # factor on sigma_c and tau_c of a bond on the axis
//! stiffness_at_centre = 1.0    # factor on S_n and S_t there
//! ```
//!
//! `[bonds.radial_scale]` ([`RadialScale`]) multiplies each bond's parameters once, when
//! the bonds are made, by f(d) = c + (1 - c) min(d/R, 1), d the distance of the bond's
//! midpoint from the axis: c on the axis, 1 at the surface and beyond. It stands for
//! the study's observation on the banana pseudostem (Zhang, Jiang and Wang): "the
//! closer the coating particles are to the radial center, the water content gradually
//! increases, and the bonding force gradually decreases". Absent, nothing is scaled.
//! Its two factors are tunable parameters (`bonds.radial_scale.strength_at_centre`,
//! `bonds.radial_scale.stiffness_at_centre`, in [1e-3, 10]); the whole table enters the
//! document's hash.
//!
//! ```
//! use dem_core::model::{Model, ModelRegistry};
//! let dir = std::env::temp_dir().join(format!("dem-bonds-section-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! std::fs::write(dir.join("bonds.toml"), r#"
//!     [[bond]]
//!     group = "A"
//!     pairs = ["S-S"]
//!     sn = 5e13
//!     st = 1.9e13
//!     sigma_c = 1e7
//!     tau_c = 1e7
//!     radius = 1e-3
//! "#).unwrap();
//! let mut registry = ModelRegistry::with_core();
//! dem_bonds::register(&mut registry);
//! let doc = r#"
//!     gravity = [0.0, 0.0, 0.0]
//!     [domain]
//!     lo = [-0.01, -0.01, -0.01]
//!     hi = [0.01, 0.01, 0.01]
//!     [run]
//!     dt = 1e-8
//!     [[material]]
//!     name = "steel"
//!     youngs_modulus = 1e6
//!     poisson = 0.3
//!     density = 7800.0
//!     [[particle_type]]
//!     name = "S"
//!     material = "steel"
//!     [[interaction]]
//!     materials = ["steel", "steel"]
//!     restitution = 0.5
//!     static_friction = 0.3
//!     [[particles]]
//!     kind = "list"
//!     type = "S"
//!     radius = 1e-3
//!     positions = [[-1e-3, 0.0, 0.0], [1e-3, 0.0, 0.0]]
//!     [bonds]
//!     table = "bonds.toml"
//!     [bonds.radial_scale]
//!     axis = [1.0, 0.0, 0.0]
//!     radius = 0.005
//!     strength_at_centre = 0.5
//! "#;
//! let mut model = Model::from_toml(doc, &dir, &registry).unwrap();
//! assert_eq!(model.get("bonds.radial_scale.strength_at_centre").unwrap(), 0.5);
//! assert!(model.params().iter().any(|p| p.path == "bonds.radial_scale.stiffness_at_centre"));
//! let before = model.hash();
//! model.set("bonds.radial_scale.strength_at_centre", 0.25).unwrap();
//! assert_ne!(model.hash(), before);
//! let sim = model.build().unwrap();
//! assert_eq!(sim.observe("bonds.intact"), Some(1.0));
//! ```

use crate::{BondError, BondOptions, BondSet, BondTable, RadialScale, SharedBonds};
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
    /// `[bonds.radial_scale]`: the radial profile of strength and stiffness applied
    /// per bond at creation (module docs); `None` = off. Left out of the canonical form
    /// when absent, so documents without it hash as before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radial_scale: Option<RadialScale>,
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
const STRENGTH_AT_CENTRE: ParamInfo = ParamInfo {
    name: "strength_at_centre",
    units: "1",
    min: 1e-3,
    max: 10.0,
    probe: 0.1,
    doc: "factor on sigma_c and tau_c of a bond on the body's axis (1 at its surface, linear between: the wetter, weaker centre)",
};
const STIFFNESS_AT_CENTRE: ParamInfo = ParamInfo {
    name: "stiffness_at_centre",
    units: "1",
    min: 1e-3,
    max: 10.0,
    probe: 0.1,
    doc: "factor on S_n and S_t of a bond on the body's axis (1 at its surface, linear between)",
};

/// A bond-model error as a document error (field, value and fix kept).
fn config(e: BondError, field: &str) -> ConfigError {
    match e {
        BondError::Invalid { field, value, fix } => ConfigError::Invalid { field, value, fix },
        other => ConfigError::invalid(field, "?", other.to_string()),
    }
}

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
        let mut params = vec![
            param("bonds.strength_scale", spec.strength_scale, STRENGTH),
            param("bonds.stiffness_scale", spec.stiffness_scale, STIFFNESS),
            param("bonds.damping_ratio", spec.damping_ratio, DAMPING),
            param("bonds.gap_factor", spec.gap_factor, GAP),
        ];
        if let Some(r) = &spec.radial_scale {
            r.validate("bonds.radial_scale").map_err(|e| config(e, "bonds.radial_scale"))?;
            params.push(param("bonds.radial_scale.strength_at_centre", r.strength_at_centre, STRENGTH_AT_CENTRE));
            params.push(param("bonds.radial_scale.stiffness_at_centre", r.stiffness_at_centre, STIFFNESS_AT_CENTRE));
        }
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
        let mut set = BondSet::create(sim, &table, &options).map_err(|e| ConfigError::invalid("bonds", "?", e.to_string()))?;
        if let Some(r) = &spec.radial_scale {
            set.apply_radial_scale(sim.particles(), r).map_err(|e| config(e, "bonds.radial_scale"))?;
        }
        sim.add_provider(SharedBonds::new(set).provider())
    }
}
