//! The stem description file (`stems/banana.toml`): its types, reading and checks.

use super::StemError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A stem description: everything the generator needs (see `stems/banana.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StemSpec {
    /// A name for reports.
    pub name: String,
    /// Sizes.
    pub geometry: Geometry,
    /// The void pattern of the porous layers.
    pub porous: Porous,
    /// Elastic constants: `straw` (all types) and `q235` (platens).
    pub material: Materials,
    /// Density per particle type [kg/m^3].
    pub density: BTreeMap<String, f64>,
    /// Interaction coefficients.
    pub interaction: Interactions,
    /// Bond table and bond-forming rule.
    pub bonds: BondRule,
    /// Preset name -> axial layer count.
    #[serde(default)]
    pub presets: BTreeMap<String, u32>,
    /// The particle types, in id order.
    pub types: Types,
    /// The radial layers, outermost first.
    #[serde(rename = "layer")]
    pub layers: Vec<Layer>,
    /// Directory relative paths start from (the stem file's); not part of the file.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// `[geometry]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Particle radius [m].
    pub particle_radius: f64,
    /// Stem radius [m]; the radial layers share it evenly.
    pub stem_radius: f64,
    /// Stem length [m] of `axial_layers` layers: fixes the axial spacing.
    pub stem_length: f64,
    /// Axial layer count.
    pub axial_layers: u32,
}

/// `[porous]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Porous {
    /// Axial period of the pattern (layers).
    pub period: u32,
    /// Complete layers at the start of each period.
    pub dense_layers: u32,
    /// Fraction of the sites of a `voids` layer left empty in the other layers.
    pub void_fraction: f64,
}

/// `[material.*]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Materials {
    /// The straw's elastic constants.
    pub straw: Elastic,
    /// The platen material (Q235).
    pub q235: Solid,
}

/// Elastic constants without a density (it is per type).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Elastic {
    /// Shear modulus [Pa].
    pub shear_modulus: f64,
    /// Poisson's ratio.
    pub poisson: f64,
}

/// Elastic constants and density.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solid {
    /// Shear modulus [Pa].
    pub shear_modulus: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Density [kg/m^3].
    pub density: f64,
}

/// `[interaction.*]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interactions {
    /// Straw on straw.
    pub straw_straw: Coefficients,
    /// Straw on Q235.
    pub straw_q235: Coefficients,
}

/// Restitution and friction of one pair of materials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coefficients {
    /// Coefficient of restitution.
    pub restitution: f64,
    /// Static friction.
    pub static_friction: f64,
    /// Rolling friction.
    pub rolling_friction: f64,
}

/// `[bonds]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondRule {
    /// The bond table, relative to the stem file.
    pub table: String,
    /// Bonded when the centre distance is below this factor x (r_i + r_j).
    pub distance_factor: f64,
    /// Per-bond factors by radial position.
    #[serde(default)]
    pub radial_scale: RadialScale,
}

/// `[bonds.radial_scale]`: factors linear in the radius of a bond's midpoint, 1 at the
/// stem's surface and `*_at_centre` on its axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadialScale {
    /// Factor on sigma_c and tau_c on the axis.
    pub strength_at_centre: f64,
    /// Factor on S_n and S_t on the axis.
    pub stiffness_at_centre: f64,
}

impl Default for RadialScale {
    fn default() -> Self {
        RadialScale { strength_at_centre: 1.0, stiffness_at_centre: 1.0 }
    }
}

impl RadialScale {
    /// True when it changes nothing.
    pub fn is_off(&self) -> bool {
        self.strength_at_centre == 1.0 && self.stiffness_at_centre == 1.0
    }

    /// (strength, stiffness) factors at radius `r` of a stem of radius `big_r`.
    pub fn at(&self, r: f64, big_r: f64) -> (f64, f64) {
        let w = (1.0 - r / big_r).clamp(0.0, 1.0);
        (1.0 + (self.strength_at_centre - 1.0) * w, 1.0 + (self.stiffness_at_centre - 1.0) * w)
    }
}

/// `[types]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Types {
    /// Type names in id order.
    pub names: Vec<String>,
}

/// One `[[layer]]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// One type, or types alternating around the circumference.
    pub types: Vec<String>,
    /// The leaf sheath it belongs to (0: the core).
    #[serde(default)]
    pub sheath: u32,
    /// The porous void pattern applies.
    #[serde(default)]
    pub voids: bool,
}

impl StemSpec {
    /// The banana stem shipped with the crate (`stems/banana.toml`).
    pub fn banana() -> Result<StemSpec, StemError> {
        Self::from_file(&Self::banana_path())
    }

    /// Where the shipped banana stem file is.
    pub fn banana_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("stems").join("banana.toml")
    }

    /// Reads and checks a stem file; relative paths in it start from its directory.
    pub fn from_file(path: &Path) -> Result<StemSpec, StemError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| StemError::new(format!("cannot read the stem file {}: {e}; check the path", path.display())))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_toml(&text, &base).map_err(|e| StemError::new(format!("{}: {e}", path.display())))
    }

    /// Parses and checks a stem description; relative paths start from `base_dir`.
    pub fn from_toml(text: &str, base_dir: &Path) -> Result<StemSpec, StemError> {
        let mut spec: StemSpec = toml::from_str(text).map_err(|e| StemError::new(e.to_string()))?;
        spec.base_dir = base_dir.to_path_buf();
        spec.validate()?;
        Ok(spec)
    }

    /// The stem of preset `name` (its axial layer count from `[presets]`).
    pub fn preset(&self, name: &str) -> Result<StemSpec, StemError> {
        let Some(&n) = self.presets.get(name) else {
            return Err(StemError::invalid(
                "presets",
                name,
                format!("unknown preset; known: {}", self.presets.keys().cloned().collect::<Vec<_>>().join(", ")),
            ));
        };
        self.with_axial_layers(n)
    }

    /// The same stem with `n` axial layers at the same spacing.
    pub fn with_axial_layers(&self, n: u32) -> Result<StemSpec, StemError> {
        if n == 0 {
            return Err(StemError::invalid("geometry.axial_layers", n, "give at least 1 axial layer"));
        }
        let mut s = self.clone();
        s.geometry.stem_length = self.axial_spacing() * n as f64;
        s.geometry.axial_layers = n;
        s.validate()?;
        Ok(s)
    }

    /// Axial spacing [m]: length / axial layers.
    pub fn axial_spacing(&self) -> f64 {
        self.geometry.stem_length / self.geometry.axial_layers as f64
    }

    /// Radial spacing [m]: stem radius / radial layers.
    pub fn radial_spacing(&self) -> f64 {
        self.geometry.stem_radius / self.layers.len() as f64
    }

    /// Bond cut-off distance [m] between two particles' centres.
    pub fn bond_cutoff(&self) -> f64 {
        self.bonds.distance_factor * 2.0 * self.geometry.particle_radius
    }

    /// The bond table's path.
    pub fn table_path(&self) -> PathBuf {
        self.base_dir.join(&self.bonds.table)
    }

    /// Index of type `name` in `types.names`.
    pub fn type_index(&self, name: &str) -> Option<u16> {
        self.types.names.iter().position(|t| t == name).map(|i| i as u16)
    }

    /// Checks every value; errors name the key path and the fix.
    pub fn validate(&self) -> Result<(), StemError> {
        let g = &self.geometry;
        positive("geometry.particle_radius", g.particle_radius)?;
        positive("geometry.stem_radius", g.stem_radius)?;
        positive("geometry.stem_length", g.stem_length)?;
        if g.axial_layers == 0 {
            return Err(StemError::invalid("geometry.axial_layers", 0, "give at least 1 axial layer"));
        }
        let d = 2.0 * g.particle_radius;
        if self.layers.is_empty() {
            return Err(StemError::invalid("layer", "[]", "list the radial layers as [[layer]] tables, outermost first"));
        }
        if self.radial_spacing() < d * (1.0 - 1e-12) {
            return Err(StemError::invalid(
                "geometry.stem_radius",
                g.stem_radius,
                format!(
                    "gives a radial spacing of {:e} m (radius / {} layers), below the particle diameter {d:e} m: adjacent rings would overlap; enlarge the radius or use fewer layers",
                    self.radial_spacing(),
                    self.layers.len()
                ),
            ));
        }
        if self.axial_spacing() < d * (1.0 - 1e-12) {
            return Err(StemError::invalid(
                "geometry.stem_length",
                g.stem_length,
                format!(
                    "gives an axial spacing of {:e} m (length / axial_layers), below the particle diameter {d:e} m; lengthen the stem or use fewer axial layers",
                    self.axial_spacing()
                ),
            ));
        }
        let p = &self.porous;
        if p.period == 0 {
            return Err(StemError::invalid("porous.period", 0, "give a period of at least 1 layer"));
        }
        if p.dense_layers > p.period {
            return Err(StemError::invalid("porous.dense_layers", p.dense_layers, format!("must be at most porous.period = {}", p.period)));
        }
        if !(0.0..=1.0).contains(&p.void_fraction) {
            return Err(StemError::invalid("porous.void_fraction", p.void_fraction, "must be between 0 and 1"));
        }
        let m = &self.material;
        positive("material.straw.shear_modulus", m.straw.shear_modulus)?;
        poisson("material.straw.poisson", m.straw.poisson)?;
        positive("material.q235.shear_modulus", m.q235.shear_modulus)?;
        poisson("material.q235.poisson", m.q235.poisson)?;
        positive("material.q235.density", m.q235.density)?;
        for (name, c) in [("straw_straw", &self.interaction.straw_straw), ("straw_q235", &self.interaction.straw_q235)] {
            if !(c.restitution > 0.0 && c.restitution <= 1.0) {
                return Err(StemError::invalid(format!("interaction.{name}.restitution"), c.restitution, "must be in (0, 1]"));
            }
            if !(c.static_friction >= 0.0 && c.static_friction.is_finite()) {
                return Err(StemError::invalid(format!("interaction.{name}.static_friction"), c.static_friction, "must be >= 0"));
            }
            if !(c.rolling_friction >= 0.0 && c.rolling_friction.is_finite()) {
                return Err(StemError::invalid(format!("interaction.{name}.rolling_friction"), c.rolling_friction, "must be >= 0"));
            }
        }
        if self.types.names.is_empty() {
            return Err(StemError::invalid("types.names", "[]", "list the particle type names, e.g. [\"P1\", ..., \"P18\"]"));
        }
        for (k, t) in self.types.names.iter().enumerate() {
            if t.is_empty() || t.contains('-') || t.contains(',') || t.contains(char::is_whitespace) {
                return Err(StemError::invalid(
                    format!("types.names[{k}]"),
                    format!("{t:?}"),
                    "type names must be non-empty, without '-', ',' or spaces (the bond table joins them with '-')",
                ));
            }
            if self.types.names[..k].contains(t) {
                return Err(StemError::invalid(format!("types.names[{k}]"), t, "type names must be unique"));
            }
            match self.density.get(t) {
                Some(&rho) => positive(&format!("density.{t}"), rho).map(|_| ())?,
                None => {
                    return Err(StemError::invalid(format!("density.{t}"), "missing", format!("give the density of type {t} [kg/m^3]")));
                }
            }
        }
        for name in self.density.keys() {
            if self.type_index(name).is_none() {
                return Err(StemError::invalid(format!("density.{name}"), name, "is not a type of types.names; remove it or add the type"));
            }
        }
        for (k, l) in self.layers.iter().enumerate() {
            if l.types.is_empty() {
                return Err(StemError::invalid(
                    format!("layer[{k}].types"),
                    "[]",
                    "give one type, or several that alternate around the ring",
                ));
            }
            for (q, t) in l.types.iter().enumerate() {
                if self.type_index(t).is_none() {
                    return Err(StemError::invalid(
                        format!("layer[{k}].types[{q}]"),
                        t,
                        format!("unknown type; known: {}", self.types.names.join(", ")),
                    ));
                }
            }
        }
        let f = self.bonds.distance_factor;
        positive("bonds.distance_factor", f)?;
        // Only ring neighbours, adjacent rings in one axial layer and direct axial
        // neighbours may bond (what the analytic counts assume): the next closest
        // pairs are diagonal ones, sqrt(s_ax^2 + d^2) apart, two rings apart (2 dr) or
        // two axial layers apart (2 s_ax).
        let (s_ax, dr) = (self.axial_spacing(), self.radial_spacing());
        let limit = (s_ax * s_ax + d * d).sqrt().min(2.0 * dr).min(2.0 * s_ax);
        if self.bond_cutoff() >= limit * (1.0 - 1e-9) {
            return Err(StemError::invalid(
                "bonds.distance_factor",
                f,
                format!("reaches diagonal or second neighbours; keep it below {:.4} (cut-off {limit:e} m)", limit / d),
            ));
        }
        for (name, v) in [
            ("bonds.radial_scale.strength_at_centre", self.bonds.radial_scale.strength_at_centre),
            ("bonds.radial_scale.stiffness_at_centre", self.bonds.radial_scale.stiffness_at_centre),
        ] {
            positive(name, v)?;
        }
        for (name, &n) in &self.presets {
            if n == 0 {
                return Err(StemError::invalid(format!("presets.{name}"), 0, "give at least 1 axial layer"));
            }
        }
        // Sites before placing any: a typo in the layer count or the radius must not ask
        // for gigabytes (about 460 bytes a particle running, and its bonds beside).
        let sites = self.geometry.axial_layers as u64 * super::rings(self).iter().map(|r| r.count as u64).sum::<u64>();
        if sites > dem_core::scene::MAX_PARTICLES_PER_SOURCE {
            return Err(StemError::invalid(
                "geometry.axial_layers",
                self.geometry.axial_layers,
                format!(
                    "gives up to {sites} particles ({} sites per cross-section), which need about {:.1} GiB, more than the {} a stem may have; use fewer axial layers (a preset such as section-20) or a larger particle_radius",
                    sites / self.geometry.axial_layers.max(1) as u64,
                    sites as f64 * dem_core::scene::BYTES_PER_PARTICLE as f64 / (1u64 << 30) as f64,
                    dem_core::scene::MAX_PARTICLES_PER_SOURCE
                ),
            ));
        }
        Ok(())
    }
}

fn positive(field: &str, v: f64) -> Result<f64, StemError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(StemError::invalid(field, v, "must be a finite number > 0")) }
}

fn poisson(field: &str, v: f64) -> Result<f64, StemError> {
    if v.is_finite() && v > -1.0 && v < 0.5 { Ok(v) } else { Err(StemError::invalid(field, v, "must be between -1 and 0.5")) }
}
