//! Materials, particle types and the pair table of interaction parameters.
//!
//! A material carries the elastic constants and density; an [`Interaction`] carries
//! what belongs to a *pair* of materials (restitution, static and rolling friction),
//! as in EDEM's interaction tables. [`PairProperties`] is what a contact effect is
//! built from: the effective moduli of the pair plus the interaction parameters.

use crate::contact::ParamInfo;
use crate::error::{ConfigError, in_range, positive};
use serde::{Deserialize, Serialize};

/// An elastic material. Give either `youngs_modulus` or `shear_modulus` (the other
/// follows from G = E / (2 (1 + nu))).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name used by particle types, interactions and walls.
    pub name: String,
    /// Young's modulus E [Pa].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    /// Shear modulus G [Pa].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shear_modulus: Option<f64>,
    /// Poisson's ratio (0 to 0.5).
    pub poisson: f64,
    /// Solid density [kg/m^3].
    pub density: f64,
}

impl Material {
    /// A material from Young's modulus.
    ///
    /// ```
    /// let glass = dem_core::Material::from_youngs("glass", 4.8e10, 0.2, 2800.0);
    /// assert!((glass.shear() - 2.0e10).abs() < 1.0);
    /// ```
    pub fn from_youngs(name: &str, youngs_modulus: f64, poisson: f64, density: f64) -> Self {
        Material { name: name.into(), youngs_modulus: Some(youngs_modulus), shear_modulus: None, poisson, density }
    }

    /// A material from the shear modulus (the study's Table 1 gives G).
    pub fn from_shear(name: &str, shear_modulus: f64, poisson: f64, density: f64) -> Self {
        Material { name: name.into(), youngs_modulus: None, shear_modulus: Some(shear_modulus), poisson, density }
    }

    /// Young's modulus E [Pa] (derived from G when only G was given).
    pub fn youngs(&self) -> f64 {
        match (self.youngs_modulus, self.shear_modulus) {
            (Some(e), _) => e,
            (None, Some(g)) => 2.0 * g * (1.0 + self.poisson),
            (None, None) => f64::NAN,
        }
    }

    /// Shear modulus G [Pa] (derived from E when only E was given).
    pub fn shear(&self) -> f64 {
        match (self.shear_modulus, self.youngs_modulus) {
            (Some(g), _) => g,
            (None, Some(e)) => e / (2.0 * (1.0 + self.poisson)),
            (None, None) => f64::NAN,
        }
    }

    /// Checks the constants; `field` is the material's path in the scene.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        // Each modulus as written, before either is derived from the other: a negative
        // shear modulus is reported as itself, not as the Young's modulus it gives.
        if let Some(e) = self.youngs_modulus {
            positive(&format!("{field}.youngs_modulus"), e)?;
        }
        if let Some(g) = self.shear_modulus {
            positive(&format!("{field}.shear_modulus"), g)?;
        }
        match (self.youngs_modulus, self.shear_modulus) {
            (None, None) => {
                return Err(ConfigError::invalid(
                    format!("{field}.youngs_modulus"),
                    "missing",
                    "give youngs_modulus or shear_modulus [Pa]",
                ));
            }
            (Some(e), Some(g)) => {
                let g_from_e = e / (2.0 * (1.0 + self.poisson));
                if ((g - g_from_e) / g).abs() > 1e-6 {
                    return Err(ConfigError::invalid(
                        format!("{field}.shear_modulus"),
                        g,
                        format!("contradicts youngs_modulus and poisson (which give {g_from_e:e}); give only one modulus"),
                    ));
                }
            }
            _ => {}
        }
        in_range(&format!("{field}.poisson"), self.poisson, -0.99, 0.5)?;
        positive(&format!("{field}.youngs_modulus"), self.youngs())?;
        positive(&format!("{field}.density"), self.density)?;
        Ok(())
    }
}

/// Coefficient of restitution, as the pair table holds it.
pub const RESTITUTION: ParamInfo =
    ParamInfo { name: "restitution", units: "1", min: 0.01, max: 1.0, probe: 0.05, doc: "coefficient of restitution (pair table)" };
/// Coefficient of static friction, as the pair table holds it.
pub const STATIC_FRICTION: ParamInfo =
    ParamInfo { name: "static_friction", units: "1", min: 0.0, max: 1.5, probe: 0.05, doc: "coefficient of static friction (pair table)" };
/// Coefficient of rolling friction, as the pair table holds it.
pub const ROLLING_FRICTION: ParamInfo = ParamInfo {
    name: "rolling_friction",
    units: "1",
    min: 0.0,
    max: 0.5,
    probe: 0.01,
    doc: "coefficient of rolling friction (pair table)",
};
/// The parameters of an [`Interaction`], in field order: bounds enforced when a scene is read.
pub const INTERACTION_PARAMS: &[ParamInfo] = &[RESTITUTION, STATIC_FRICTION, ROLLING_FRICTION];
/// The tunable constants of a [`Material`] (bounds wide: physical, not typical).
pub const MATERIAL_PARAMS: &[ParamInfo] = &[
    ParamInfo { name: "youngs_modulus", units: "Pa", min: 1e3, max: 1e13, probe: 0.0, doc: "Young's modulus E" },
    ParamInfo { name: "shear_modulus", units: "Pa", min: 1e3, max: 1e13, probe: 0.0, doc: "shear modulus G" },
    ParamInfo { name: "poisson", units: "1", min: -0.99, max: 0.5, probe: 0.02, doc: "Poisson's ratio" },
    ParamInfo { name: "density", units: "kg/m^3", min: 1.0, max: 1e5, probe: 0.0, doc: "solid density" },
];

/// Interaction parameters of a pair of materials (order does not matter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interaction {
    /// The two material names.
    pub materials: [String; 2],
    /// Coefficient of restitution e (0 < e <= 1).
    pub restitution: f64,
    /// Coefficient of static (sliding) friction mu_s.
    pub static_friction: f64,
    /// Coefficient of rolling friction mu_r (dimensionless, as EDEM).
    #[serde(default)]
    pub rolling_friction: f64,
}

impl Interaction {
    /// An interaction between materials `a` and `b`.
    pub fn new(a: &str, b: &str, restitution: f64, static_friction: f64, rolling_friction: f64) -> Self {
        Interaction { materials: [a.into(), b.into()], restitution, static_friction, rolling_friction }
    }

    fn validate(&self, field: &str) -> Result<(), ConfigError> {
        for (info, v) in INTERACTION_PARAMS.iter().zip([self.restitution, self.static_friction, self.rolling_friction]) {
            in_range(&format!("{field}.{}", info.name), v, info.min, info.max)?;
        }
        Ok(())
    }
}

/// What a contact effect is built from for one pair of materials: effective moduli
/// (Hertz-Mindlin, as EDEM and LIGGGHTS define them) and the interaction parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairProperties {
    /// Effective Young's modulus: 1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j [Pa].
    pub e_eff: f64,
    /// Effective shear modulus: 1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j [Pa].
    pub g_eff: f64,
    /// Coefficient of restitution.
    pub restitution: f64,
    /// Coefficient of static friction.
    pub static_friction: f64,
    /// Coefficient of rolling friction.
    pub rolling_friction: f64,
    /// True when the second body is a wall (its radius and mass are infinite).
    pub wall: bool,
}

impl PairProperties {
    /// Effective properties of materials `a` and `b` with interaction `i`.
    ///
    /// ```
    /// use dem_core::{Material, Interaction, PairProperties};
    /// let glass = Material::from_youngs("glass", 4.8e10, 0.2, 2800.0);
    /// let p = PairProperties::new(&glass, &glass, &Interaction::new("glass", "glass", 0.5, 0.3, 0.0), false);
    /// assert!((p.e_eff - 2.5e10).abs() < 1.0);           // E/(2(1-nu^2)), physics reference 1.3
    /// assert!((p.g_eff - 5.555556e9).abs() < 1e3);
    /// ```
    pub fn new(a: &Material, b: &Material, i: &Interaction, wall: bool) -> Self {
        let e_eff = 1.0 / ((1.0 - a.poisson * a.poisson) / a.youngs() + (1.0 - b.poisson * b.poisson) / b.youngs());
        let g_eff = 1.0 / ((2.0 - a.poisson) / a.shear() + (2.0 - b.poisson) / b.shear());
        PairProperties {
            e_eff,
            g_eff,
            restitution: i.restitution,
            static_friction: i.static_friction,
            rolling_friction: i.rolling_friction,
            wall,
        }
    }
}

/// The validated set of materials and interactions of a scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaterialTable {
    materials: Vec<Material>,
    interactions: Vec<Interaction>,
}

impl MaterialTable {
    /// Validates materials and interactions (names unique, values physical).
    pub fn new(materials: Vec<Material>, interactions: Vec<Interaction>) -> Result<Self, ConfigError> {
        for (k, m) in materials.iter().enumerate() {
            m.validate(&format!("material[{k}]"))?;
            if materials[..k].iter().any(|o| o.name == m.name) {
                return Err(ConfigError::invalid(format!("material[{k}].name"), &m.name, "material names must be unique"));
            }
        }
        let t = MaterialTable { materials, interactions };
        for (k, i) in t.interactions.iter().enumerate() {
            i.validate(&format!("interaction[{k}]"))?;
            for (s, name) in i.materials.iter().enumerate() {
                t.index(&format!("interaction[{k}].materials[{s}]"), name)?;
            }
        }
        Ok(t)
    }

    /// The materials, in scene order.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// Index of the material `name`; `field` names the reference for the error.
    pub fn index(&self, field: &str, name: &str) -> Result<usize, ConfigError> {
        self.materials.iter().position(|m| m.name == name).ok_or_else(|| ConfigError::Unknown {
            field: field.into(),
            what: "material".into(),
            name: name.into(),
            known: self.materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// The interaction of two materials, or the error that says which pair is missing.
    pub fn interaction(&self, a: usize, b: usize) -> Result<&Interaction, ConfigError> {
        let (na, nb) = (&self.materials[a].name, &self.materials[b].name);
        self.interactions
            .iter()
            .find(|i| (&i.materials[0] == na && &i.materials[1] == nb) || (&i.materials[0] == nb && &i.materials[1] == na))
            .ok_or_else(|| ConfigError::MissingPair { a: na.clone(), b: nb.clone() })
    }

    /// Effective pair properties of materials `a` and `b`.
    pub fn pair(&self, a: usize, b: usize, wall: bool) -> Result<PairProperties, ConfigError> {
        let i = self.interaction(a, b)?;
        Ok(PairProperties::new(&self.materials[a], &self.materials[b], i, wall))
    }
}
