//! The model document: one TOML file that holds a whole experiment (the scene, its
//! stages and removal regions, and the sections other crates register: walls, bonds
//! ...), parameters addressed by name, and one content hash over everything that
//! determines a result.
//!
//! A crate that adds forces to a run (dem-geometry's walls, dem-bonds' bonds) also
//! adds a [`Section`] to the [`ModelRegistry`]: the top-level keys it reads, how to
//! check them (its canonical form for the hash, the files it references, its tunable
//! parameters) and how to build its force provider. dem-core never learns of them.
//!
//! ```
//! use dem_core::model::{Model, ModelRegistry};
//! let registry = ModelRegistry::with_core();
//! let mut model = Model::from_toml(r#"
//!     seed = 3
//!     [domain]
//!     lo = [-0.01, -0.01, 0.0]
//!     hi = [0.01, 0.01, 0.02]
//!     [run]
//!     duration = 0.001
//!     [[material]]
//!     name = "glass"
//!     youngs_modulus = 4.8e10
//!     poisson = 0.2
//!     density = 2800.0
//!     [[particle_type]]
//!     name = "bead"
//!     material = "glass"
//!     [[interaction]]
//!     materials = ["glass", "glass"]
//!     restitution = 0.5
//!     static_friction = 0.3
//!     [[particles]]
//!     kind = "region"
//!     type = "bead"
//!     count = 20
//!     radius = 0.001
//!     region = { cylinder = { base = [0.0, 0.0, 0.001], radius = 0.008, height = 0.015 } }
//! "#, ".", &registry).unwrap();
//! let before = model.hash();
//! model.set("interaction.glass.glass.static_friction", 0.5).unwrap();
//! assert_eq!(model.get("interaction.glass.glass.static_friction").unwrap(), 0.5);
//! assert_ne!(model.hash(), before);
//! // Bounds are enforced, naming the path.
//! let err = model.set("interaction.glass.glass.static_friction", 5.0).unwrap_err().to_string();
//! assert!(err.contains("interaction.glass.glass.static_friction"), "{err}");
//! let sim = model.build().unwrap();
//! assert_eq!(sim.particles().len(), 20);
//! ```

mod experiment;
mod hash;
mod params;
mod path;
mod stop;

pub use experiment::{Experiment, ExperimentState, ExperimentSummary, FactoryState, RunStart, StageReport};
pub use hash::{code_version, fnv1a};
pub use params::{Param, law_params};
pub use path::{get_path, set_path};
pub use stop::StopFlag;

use crate::contact::{EffectRegistry, ParamInfo};
use crate::error::ConfigError;
use crate::scene::{SCENE_KEYS, Scene};
use crate::simulation::Simulation;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What a [`Section`] found when it checked its part of a document.
#[derive(Clone, Debug, Default)]
pub struct SectionInfo {
    /// The part after defaults, as the section reads it (hashed; key order does not matter).
    pub canonical: serde_json::Value,
    /// Files the part references (meshes, bond tables): their contents are hashed.
    pub files: Vec<PathBuf>,
    /// Its tunable parameters, with their current values.
    pub params: Vec<Param>,
}

/// One part of a model document that another crate reads (walls, bonds ...).
pub trait Section: Send + Sync {
    /// Short name, for messages (`walls`).
    fn name(&self) -> &'static str;
    /// The top-level keys of the document it owns (`["wall", "load_cells"]`).
    fn keys(&self) -> &'static [&'static str];
    /// Parses and validates its part (`part.parse()`), against the scene.
    fn check(&self, part: &Part, scene: &Scene) -> Result<SectionInfo, ConfigError>;
    /// Adds its force providers to a simulation built from the scene.
    fn build(&self, part: &Part, sim: &mut Simulation, effects: &EffectRegistry) -> Result<(), ConfigError>;
    /// Content it generates from its part (a generated body: particle sources,
    /// materials, types, other sections' keys), merged under the document before the
    /// scene is read: the document's own values win ([`merge_under`]). Default: none.
    /// Called on every parse (each [`Model::set`]), so keep it deterministic and cheap.
    fn expand(&self, _part: &Part) -> Result<Option<toml::Table>, ConfigError> {
        Ok(None)
    }
}

/// A section's view of the document: the text, the keys it owns, the directory
/// relative paths start from.
pub struct Part<'a> {
    text: &'a str,
    keys: &'static [&'static str],
    file: &'a str,
    base_dir: &'a Path,
    effects: &'a EffectRegistry,
}

impl Part<'_> {
    /// Whether the document holds any of the section's keys.
    pub fn is_present(&self) -> bool {
        toml::from_str::<toml::Table>(self.text).is_ok_and(|t| self.keys.iter().any(|k| t.contains_key(*k)))
    }

    /// Deserialises the section's keys into `T` (the other keys of the document are
    /// not seen, so `T` may deny unknown fields); errors name the file and the line.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ConfigError> {
        parse_part(self.text, self.file, |k| self.keys.contains(&k))
    }

    /// The directory relative file paths in the part start from.
    pub fn base_dir(&self) -> &Path {
        self.base_dir
    }

    /// The document's name (file path), for messages.
    pub fn file(&self) -> &str {
        self.file
    }

    /// The contact effects the model knows: for a section that holds contact laws of
    /// its own (a wall's), to list their parameters ([`law_params`]).
    pub fn effects(&self) -> &EffectRegistry {
        self.effects
    }
}

/// Deserialises the top-level keys of `text` for which `keep` holds into `T`, with
/// line numbers in errors.
fn parse_part<T: DeserializeOwned>(text: &str, file: &str, keep: impl Fn(&str) -> bool) -> Result<T, ConfigError> {
    let located = |mut e: toml::de::Error| {
        e.set_input(Some(text));
        let at = misnamed_at(text, e.message(), e.span().map_or(0, |s| s.start)).unwrap_or_default();
        ConfigError::Parse(format!("{file}: {e}{at}"))
    };
    let mut root = toml::de::DeTable::parse(text).map_err(located)?;
    let others: Vec<_> = root.get_ref().keys().filter(|k| !keep(k.get_ref())).cloned().collect();
    for k in others {
        root.get_mut().remove(&k);
    }
    T::deserialize(toml::de::Deserializer::from(root)).map_err(located)
}

/// Where an unknown name of a parse error (`unknown variant `X``, `unknown field `X``)
/// stands in `text`, searched from `from`, when that is not on the line the TOML reader
/// points at. For a variant inside an inline table it points at the header of the
/// table that holds it, which may be many lines above the misspelt name.
fn misnamed_at(text: &str, message: &str, from: usize) -> Option<String> {
    let name = ["unknown variant `", "unknown field `"]
        .iter()
        .find_map(|p| message.split_once(p))
        .and_then(|(_, rest)| rest.split_once('`'))
        .map(|(n, _)| n)
        .filter(|n| !n.is_empty())?;
    let ident = |c: char| c.is_alphanumeric() || c == '_' || c == '-';
    let start = text.get(from..)?.match_indices(name).map(|(i, _)| from + i).find(|&i| {
        let before = text[..i].chars().next_back().is_none_or(|c| !ident(c));
        let after = text[i + name.len()..].chars().next().is_none_or(|c| !ident(c));
        before && after
    })?;
    let line = text[..start].matches('\n').count() + 1;
    if line == text[..from.min(text.len())].matches('\n').count() + 1 {
        return None; // the reader's own pointer is on that line already
    }
    let column = start - text[..start].rfind('\n').map_or(0, |n| n + 1) + 1;
    let content = text.lines().nth(line - 1).unwrap_or("").trim();
    Some(format!("`{name}` is at line {line}, column {column}: {content}\n"))
}

/// The effects and sections a model document may use.
#[derive(Clone, Default)]
pub struct ModelRegistry {
    effects: EffectRegistry,
    sections: Vec<Arc<dyn Section>>,
}

impl ModelRegistry {
    /// dem-core's effects and no sections.
    pub fn with_core() -> Self {
        ModelRegistry { effects: EffectRegistry::with_core(), sections: Vec::new() }
    }

    /// The contact effects.
    pub fn effects(&self) -> &EffectRegistry {
        &self.effects
    }

    /// The contact effects, to register more (`dem_jkr::register(r.effects_mut())`).
    pub fn effects_mut(&mut self) -> &mut EffectRegistry {
        &mut self.effects
    }

    /// Registers a section (a later one with the same name replaces the earlier).
    pub fn add_section(&mut self, section: impl Section + 'static) {
        self.sections.retain(|s| s.name() != section.name());
        self.sections.push(Arc::new(section));
    }

    /// The sections.
    pub fn sections(&self) -> impl Iterator<Item = &dyn Section> {
        self.sections.iter().map(|s| s.as_ref())
    }

    fn owner(&self, key: &str) -> Option<&dyn Section> {
        self.sections().find(|s| s.keys().contains(&key))
    }
}

/// A parsed, validated model document.
#[derive(Clone)]
pub struct Model {
    /// The document as written (with the values [`Model::set`] changed).
    doc: toml::Table,
    /// The document over what its sections generate ([`Section::expand`]): what the
    /// scene and sections are read from; `doc` itself when nothing is generated.
    expanded: toml::Table,
    file: String,
    base_dir: PathBuf,
    scene: Scene,
    sections: Vec<(usize, SectionInfo)>,
    /// The hash of the referenced files' paths and contents, as they were read.
    files_hash: u64,
    registry: Arc<ModelRegistry>,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model").field("file", &self.file).field("doc", &self.doc).finish()
    }
}

impl Model {
    /// Reads a model document; relative paths in it start from its directory.
    pub fn from_file(path: &Path, registry: &ModelRegistry) -> Result<Model, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Parse(format!("cannot read {}: {e}", path.display())))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse(&text, &path.display().to_string(), &base, Arc::new(registry.clone()))
    }

    /// Parses a model document; relative paths in it start from `base_dir`.
    pub fn from_toml(text: &str, base_dir: impl AsRef<Path>, registry: &ModelRegistry) -> Result<Model, ConfigError> {
        Self::parse(text, "model", base_dir.as_ref(), Arc::new(registry.clone()))
    }

    fn parse(text: &str, file: &str, base_dir: &Path, registry: Arc<ModelRegistry>) -> Result<Model, ConfigError> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse(format!("{file}: {e}")))?;
        for key in doc.keys() {
            if !SCENE_KEYS.contains(&key.as_str()) && registry.owner(key).is_none() {
                let mut known: Vec<&str> = SCENE_KEYS.to_vec();
                known.extend(registry.sections().flat_map(|s| s.keys().iter().copied()));
                return Err(ConfigError::Parse(format!("{file}: unknown key `{key}`; known top-level keys: {}", known.join(", "))));
            }
        }
        // What the sections generate, under the document.
        let mut generated: Option<toml::Table> = None;
        for s in registry.sections() {
            let part = Part { text, keys: s.keys(), file, base_dir, effects: &registry.effects };
            if part.is_present()
                && let Some(fragment) = s.expand(&part)?
            {
                merge_under(generated.get_or_insert_with(toml::Table::new), fragment);
            }
        }
        let (expanded, expanded_text) = match generated {
            None => (doc.clone(), None),
            Some(mut under) => {
                merge_under(&mut under, doc.clone());
                for key in under.keys() {
                    if !SCENE_KEYS.contains(&key.as_str()) && registry.owner(key).is_none() {
                        return Err(ConfigError::Parse(format!("{file}: a section generated the unknown top-level key `{key}`")));
                    }
                }
                let t =
                    toml::to_string(&under).map_err(|e| ConfigError::Parse(format!("{file}: cannot write the expanded document: {e}")))?;
                (under, Some(t))
            }
        };
        let text = expanded_text.as_deref().unwrap_or(text);
        let scene: Scene = parse_part(text, file, |k| SCENE_KEYS.contains(&k))?;
        scene.validate_stages()?;
        let mut sections = Vec::new();
        for (k, s) in registry.sections.iter().enumerate() {
            let part = Part { text, keys: s.keys(), file, base_dir, effects: &registry.effects };
            if part.is_present() {
                sections.push((k, s.check(&part, &scene)?));
            }
        }
        let mut files_hash = 0xcbf2_9ce4_8422_2325;
        for f in sections.iter().flat_map(|(_, info)| &info.files) {
            let bytes = std::fs::read(f).map_err(|e| ConfigError::Parse(format!("{file}: cannot read {}: {e}", f.display())))?;
            // The file's name and contents, not where it lies: a copied document tree
            // hashes the same.
            let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            files_hash = fnv1a(fnv1a(files_hash, name.as_bytes()), &bytes);
        }
        let model = Model { doc, expanded, file: file.into(), base_dir: base_dir.into(), scene, sections, files_hash, registry };
        model.check_bounds()?;
        Ok(model)
    }

    /// The scene part (particles, materials, laws, stages ...).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The document as TOML (with the values [`set`](Self::set) changed).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.doc).unwrap_or_default()
    }

    /// The document's name, for messages.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The registry the model was read with.
    pub fn registry(&self) -> &ModelRegistry {
        &self.registry
    }

    /// The number at `path` (see [`get_path`] for the path syntax).
    pub fn get(&self, path: &str) -> Result<f64, ConfigError> {
        let v = get_path(&self.expanded, path)?;
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .ok_or_else(|| ConfigError::invalid(path, v.to_string(), "is not a number; use `set_value` for other values"))
    }

    /// Sets the number at `path` and checks the whole document again (bounds
    /// included): on an error the model is left as it was.
    pub fn set(&mut self, path: &str, value: f64) -> Result<(), ConfigError> {
        if !value.is_finite() {
            return Err(ConfigError::invalid(path, value, "must be a finite number"));
        }
        let old = get_path(&self.expanded, path).ok().cloned();
        // Whole numbers stay integers where the document had one or had none (a
        // count must stay an integer; a float field reads an integer too).
        let v = match old {
            Some(toml::Value::Float(_)) => toml::Value::Float(value),
            _ if value.fract() == 0.0 && value.abs() < 9e15 => toml::Value::Integer(value as i64),
            _ => toml::Value::Float(value),
        };
        self.set_value(path, v)
    }

    /// Sets any value (a string, an array ...) at `path`, checking the document again.
    ///
    /// A value a section generated ([`Section::expand`]) is overridden in the
    /// document: a named element (`material.straw_P1`) gets an entry of its own there
    /// holding just its name and the new value, which wins over the generated one.
    pub fn set_value(&mut self, path: &str, value: toml::Value) -> Result<(), ConfigError> {
        let mut doc = self.doc.clone();
        let generated_only = get_path(&doc, path).is_err() && get_path(&self.expanded, path).is_ok();
        if generated_only && !path::make_room(&mut doc, &self.expanded, path) {
            return Err(by_index(path, &value));
        }
        set_path(&mut doc, path, value.clone())?;
        let text = toml::to_string(&doc).map_err(|e| ConfigError::invalid(path, "?", format!("cannot write the document: {e}")))?;
        let next = Self::parse(&text, &self.file, &self.base_dir, self.registry.clone())?;
        if generated_only && get_path(&next.expanded, path).ok() != Some(&value) {
            return Err(by_index(path, &value));
        }
        *self = Model { file: self.file.clone(), ..next };
        Ok(())
    }

    /// The document with what its sections generate, as TOML: what a run reads.
    pub fn expanded_toml(&self) -> String {
        toml::to_string(&self.expanded).unwrap_or_default()
    }

    /// Applies `path=value` settings (the command line's `--set`).
    pub fn apply_settings(&mut self, settings: &[String]) -> Result<(), ConfigError> {
        for s in settings {
            let Some((path, value)) = s.split_once('=') else {
                return Err(ConfigError::invalid("--set", s, "write PATH=VALUE, e.g. interaction.straw.straw.rolling_friction=0.01"));
            };
            let (path, value) = (path.trim(), value.trim());
            match value.parse::<f64>() {
                Ok(x) => self.set(path, x)?,
                Err(_) => {
                    let v: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
                        .ok()
                        .and_then(|mut t| t.remove("v"))
                        .unwrap_or_else(|| toml::Value::String(value.to_string()));
                    self.set_value(path, v)?
                }
            }
        }
        Ok(())
    }

    /// Sets the global seed (replicates: the same model, other packings).
    pub fn set_seed(&mut self, seed: u64) -> Result<(), ConfigError> {
        self.set_value("seed", toml::Value::Integer(seed as i64 & i64::MAX))
    }

    /// Every tunable parameter with its path, current value, units, bounds and probe
    /// amplitude: the scene's (materials, interactions, contact effects) and the
    /// sections'.
    pub fn params(&self) -> Vec<Param> {
        let mut out = params::scene_params(&self.scene, &self.registry.effects);
        for (_, info) in &self.sections {
            out.extend(info.params.iter().cloned());
        }
        out
    }

    fn check_bounds(&self) -> Result<(), ConfigError> {
        for p in self.params() {
            p.check()?;
        }
        Ok(())
    }

    /// The hash of everything that determines a result but the code: the document
    /// after defaults (key order and formatting do not matter) and the contents of
    /// every file it references, as they were when the document was read.
    pub fn physics_hash(&self) -> u64 {
        fnv1a(self.files_hash, self.canonical().to_string().as_bytes())
    }

    /// The run-cache key: [`physics_hash`](Self::physics_hash), the registered
    /// effects, the sections the document uses, and the code version
    /// ([`code_version`]), as 32 hex digits.
    pub fn hash(&self) -> String {
        let mut code = code_version();
        for e in self.registry.effects.iter() {
            code.push_str(&format!("|{}:{}:{:?}", e.keyword, e.stage.keyword(), e.params));
        }
        // Only the sections the document uses: one a program registers but the document
        // does not use cannot change its result.
        for (k, _) in &self.sections {
            let s = &self.registry.sections[*k];
            code.push_str(&format!("|section {}:{:?}", s.name(), s.keys()));
        }
        let physics = self.physics_hash();
        let a = fnv1a(physics, code.as_bytes());
        let b = fnv1a(a ^ 0x9e37_79b9_7f4a_7c15, code.as_bytes());
        format!("{a:016x}{b:016x}")
    }

    /// The sections' parts after defaults.
    pub(crate) fn sections_canonical(&self) -> Vec<&serde_json::Value> {
        self.sections.iter().map(|(_, info)| &info.canonical).collect()
    }

    /// The document after defaults, as JSON with sorted keys.
    fn canonical(&self) -> serde_json::Value {
        let mut scene = self.scene.clone();
        scene.run.threads = 0;
        scene.output = crate::scene::OutputSettings::default();
        scene.record.clear();
        let mut map = serde_json::Map::new();
        map.insert("scene".into(), serde_json::to_value(&scene).unwrap_or_default());
        for (k, info) in &self.sections {
            map.insert(self.registry.sections[*k].name().into(), info.canonical.clone());
        }
        serde_json::Value::Object(map)
    }

    /// Builds the simulation: the scene, then each section's force providers.
    pub fn build(&self) -> Result<Simulation, ConfigError> {
        let mut sim = Simulation::from_scene(&self.scene, &self.registry.effects)?;
        let text = self.expanded_toml();
        for (k, _) in &self.sections {
            let s = &self.registry.sections[*k];
            let part = Part { text: &text, keys: s.keys(), file: &self.file, base_dir: &self.base_dir, effects: &self.registry.effects };
            s.build(&part, &mut sim, &self.registry.effects)?;
        }
        Ok(sim)
    }
}

fn by_index(path: &str, value: &toml::Value) -> ConfigError {
    ConfigError::invalid(
        path,
        value,
        "names generated content the document cannot override (an element picked by index); pick it by name, or change what generates it",
    )
}

/// Merges `top` over `base`: tables merge key by key, arrays of tables merge element
/// by element where an element of `top` names one of `base` (the same `name`, or the
/// same `materials`/`types` pair) and are appended otherwise (so `[[particles]]`
/// sources add up, `base`'s first), anything else in `top` replaces.
///
/// ```
/// let mut base: toml::Table = toml::from_str("a = 1\n[[material]]\nname = \"s\"\ndensity = 1.0\npoisson = 0.3").unwrap();
/// let top: toml::Table = toml::from_str("b = 2\n[[material]]\nname = \"s\"\ndensity = 2.0").unwrap();
/// dem_core::model::merge_under(&mut base, top);
/// assert_eq!(base["material"][0]["density"].as_float(), Some(2.0));
/// assert_eq!(base["material"][0]["poisson"].as_float(), Some(0.3));
/// assert_eq!(base["b"].as_integer(), Some(2));
/// ```
pub fn merge_under(base: &mut toml::Table, top: toml::Table) {
    for (key, value) in top {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge_under(b, t),
            (Some(toml::Value::Array(b)), toml::Value::Array(t))
                if b.iter().chain(&t).all(toml::Value::is_table) && !b.is_empty() && !t.is_empty() =>
            {
                for element in t {
                    let same = path::identity(&element).and_then(|id| b.iter().position(|e| path::identity(e).as_ref() == Some(&id)));
                    match (same, element) {
                        (Some(i), toml::Value::Table(e)) => {
                            if let toml::Value::Table(target) = &mut b[i] {
                                merge_under(target, e)
                            }
                        }
                        (_, element) => b.push(element),
                    }
                }
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// A parameter's metadata for a value a section reads (path, value, info).
pub fn param(path: impl Into<String>, value: f64, info: ParamInfo) -> Param {
    Param { path: path.into(), value, info }
}
