//! `[stem]` in a model document: the pseudostem generated from a stem file, so that an
//! experiment on it (the crush test, `scenes/crush.toml`) is one short document whose
//! stem properties are parameters by name.
//!
//! ```toml
//! [stem]
//! file = "../stems/banana.toml"   # default: the shipped banana stem
//! preset = "section-20"           # or axial_layers = 12, which wins (default: the file's length)
//! void_fraction = 0.75            # optional override of the file's value
//! ```
//!
//! The section generates, under the document ([`dem_core::model::Section::expand`]):
//! gravity, a domain around the stem, the straw materials (one per distinct Table 1
//! density) and Q235, the 18 particle types, the Table 1 interactions, Hertz-Mindlin
//! with EPSD2 rolling friction, one particle list per type (ids as
//! [`Stem::particles`]), and a `[bonds]` section (dem-bonds) with the stem's table,
//! its distance factor and its radial strength/stiffness profile
//! (`[bonds.radial_scale]`, axis = the stem's). The document's own values win, so
//! `[bonds] strength_scale = 0.8` or `--set material.straw_P1.shear_modulus=5e6`
//! change a generated stem without editing the stem file.
//!
//! Parameters: `stem.void_fraction`; the generated bonds' are dem-bonds' own
//! (`bonds.gap_factor`, the stem file's distance factor; `bonds.strength_scale`,
//! `bonds.radial_scale.strength_at_centre` ...), one path for each value.

use super::{Stem, StemSpec};
use dem_core::contact::ParamInfo;
use dem_core::model::{ModelRegistry, Part, Section, SectionInfo, param};
use dem_core::{ConfigError, EffectRegistry, Scene, Simulation};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `[stem]` as written.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StemPart {
    /// The stem file, relative to the document (default: the shipped banana stem).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// A preset of the stem file (`full`, `section-40`, `section-20`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// Axial layers (wins over `preset`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axial_layers: Option<u32>,
    /// Overrides `porous.void_fraction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub void_fraction: Option<f64>,
}

#[derive(Deserialize)]
struct Doc {
    stem: StemPart,
}

const VOIDS: ParamInfo = ParamInfo {
    name: "void_fraction",
    units: "1",
    min: 0.0,
    max: 0.95,
    probe: 0.05,
    doc: "fraction of porous-tissue sites left empty in the void layers",
};

/// The `[stem]` section.
pub struct StemSection;

/// Registers the `[stem]` section (after dem-bonds' `[bonds]`, which it generates).
pub fn register(r: &mut ModelRegistry) {
    r.add_section(StemSection);
}

fn config(field: &str, e: impl std::fmt::Display) -> ConfigError {
    ConfigError::Parse(format!("{field}: {e}"))
}

impl StemPart {
    /// The stem file's path (as the document names it) and the spec it describes with
    /// this part's preset and overrides.
    pub fn spec(&self, base_dir: &Path) -> Result<(PathBuf, StemSpec), ConfigError> {
        let (named, read) = match &self.file {
            Some(f) => (PathBuf::from(f), base_dir.join(f)),
            None => (StemSpec::banana_path(), StemSpec::banana_path()),
        };
        let mut spec = StemSpec::from_file(&read).map_err(|e| config("stem.file", e))?;
        // A layer count given beside a preset wins (`--set stem.axial_layers=4` on a
        // document that names a preset).
        match (&self.preset, self.axial_layers) {
            (_, Some(n)) => spec = spec.with_axial_layers(n).map_err(|e| config("stem.axial_layers", e))?,
            (Some(p), None) => spec = spec.preset(p).map_err(|e| config("stem.preset", e))?,
            (None, None) => {}
        }
        if let Some(f) = self.void_fraction {
            spec.porous.void_fraction = f;
        }
        spec.validate().map_err(|e| config("stem", e))?;
        Ok((named, spec))
    }
}

impl Section for StemSection {
    fn name(&self) -> &'static str {
        "stem"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["stem"]
    }

    fn expand(&self, part: &Part) -> Result<Option<toml::Table>, ConfigError> {
        let Doc { stem: written } = part.parse()?;
        let (named, spec) = written.spec(part.base_dir())?;
        let stem = Stem::generate(&spec).map_err(|e| config("stem", e))?;
        let mut t = stem.header();
        let sources = toml::Value::try_from(stem.sources()).map_err(|e| config("stem", e))?;
        t.insert("particles".into(), sources);
        // The bond table as the document finds it: beside the stem file.
        let table = named.parent().unwrap_or(Path::new("")).join(&spec.bonds.table);
        let r = spec.geometry.stem_radius;
        let bonds: toml::Table = toml::from_str(&format!(
            "table = {:?}\ngap_factor = {:?}\n[radial_scale]\norigin = [0.0, 0.0, 0.0]\naxis = [1.0, 0.0, 0.0]\nradius = {r:?}\nstrength_at_centre = {:?}\nstiffness_at_centre = {:?}\n",
            table.display().to_string(),
            spec.bonds.distance_factor,
            spec.bonds.radial_scale.strength_at_centre,
            spec.bonds.radial_scale.stiffness_at_centre,
        ))
        .map_err(|e| config("stem", e))?;
        t.insert("bonds".into(), toml::Value::Table(bonds));
        // The stem's values made explicit, so that they are parameters by path.
        let resolved = StemPart { void_fraction: Some(spec.porous.void_fraction), ..StemPart::default() };
        t.insert("stem".into(), toml::Value::try_from(resolved).map_err(|e| config("stem", e))?);
        Ok(Some(t))
    }

    fn check(&self, part: &Part, _scene: &Scene) -> Result<SectionInfo, ConfigError> {
        let Doc { stem } = part.parse()?;
        let (_, spec) = stem.spec(part.base_dir())?;
        let file = match &stem.file {
            Some(f) => part.base_dir().join(f),
            None => StemSpec::banana_path(),
        };
        let mut canonical = serde_json::to_value(&stem).unwrap_or_default();
        // The file's contents are hashed, not where it lies.
        if let Some(m) = canonical.as_object_mut() {
            m.remove("file");
        }
        Ok(SectionInfo {
            canonical,
            files: vec![file, spec.table_path()],
            params: vec![param("stem.void_fraction", spec.porous.void_fraction, VOIDS)],
        })
    }

    fn build(&self, _part: &Part, _sim: &mut Simulation, _effects: &EffectRegistry) -> Result<(), ConfigError> {
        // The particles are the scene's and the bonds dem-bonds' section: nothing left.
        Ok(())
    }
}
