use super::batch::{COHESION_PARAMS, CohesionKernel, LaneCohesion};
use super::{ContactEffect, EffectFactory, ParamInfo, Stage};
use crate::error::ConfigError;
use crate::material::PairProperties;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;

type BuildFn = fn(&toml::Table, &PairProperties, &str) -> Result<Box<dyn ContactEffect>, ConfigError>;

/// How a cohesion effect with a lane-wise form gives its batch constants and kernel.
pub type LanesFn = fn(&toml::Table, &PairProperties, &str) -> Result<([f64; COHESION_PARAMS], CohesionKernel), ConfigError>;

/// What the registry knows of one effect: keyword, stage, parameters with units and
/// bounds (the diagnosis loop's candidates), and how to build it.
#[derive(Clone, Debug)]
pub struct EffectInfo {
    /// Scene keyword.
    pub keyword: &'static str,
    /// Pipeline stage.
    pub stage: Stage,
    /// Parameters with units and bounds.
    pub params: &'static [ParamInfo],
    /// Stages this effect needs to be present in the same law.
    pub requires: &'static [Stage],
    /// One-line description.
    pub doc: &'static str,
    build: BuildFn,
    lanes: Option<LanesFn>,
}

impl EffectInfo {
    /// Builds the effect from its scene table; `field` names the table for errors.
    pub fn build(&self, params: &toml::Table, pair: &PairProperties, field: &str) -> Result<Box<dyn ContactEffect>, ConfigError> {
        (self.build)(params, pair, field)
    }

    /// The batched form of a cohesion effect registered with
    /// [`EffectRegistry::add_batched`].
    pub fn lanes(&self) -> Option<LanesFn> {
        self.lanes
    }
}

fn lanes_of<E: EffectFactory + LaneCohesion>(
    params: &toml::Table,
    pair: &PairProperties,
    field: &str,
) -> Result<([f64; COHESION_PARAMS], CohesionKernel), ConfigError> {
    let p: E::Params = toml::Value::Table(params.clone())
        .try_into()
        .map_err(|e| ConfigError::Parse(format!("`{field}` (model = \"{}\"): {e}", E::KEYWORD)))?;
    Ok((E::build(p, pair)?.lane_params(), CohesionKernel::of::<E>()))
}

fn build_boxed<E: EffectFactory>(params: &toml::Table, pair: &PairProperties, field: &str) -> Result<Box<dyn ContactEffect>, ConfigError> {
    // The bounds `straw effects` prints hold wherever a value comes from.
    for p in E::PARAMS {
        if let Some(v) = params.get(p.name).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))) {
            crate::error::in_range(&format!("{field}.{}", p.name), v, p.min, p.max)?;
        }
    }
    let p: E::Params = toml::Value::Table(params.clone())
        .try_into()
        .map_err(|e| ConfigError::Parse(format!("`{field}` (model = \"{}\"): {e}", E::KEYWORD)))?;
    Ok(Box::new(E::build(p, pair)?))
}

/// The effects a scene may name, by keyword. Each crate adds its own with a
/// `register(&mut EffectRegistry)` function; `dem-core` never learns of the others.
///
/// ```
/// let r = dem_core::EffectRegistry::with_core();
/// assert!(r.get("hertz").is_some());
/// assert_eq!(r.get("epsd2").unwrap().stage, dem_core::contact::Stage::Rolling);
/// ```
#[derive(Clone, Debug, Default)]
pub struct EffectRegistry {
    effects: BTreeMap<&'static str, EffectInfo>,
}

impl EffectRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// A registry with the effects of `dem-core`.
    pub fn with_core() -> Self {
        let mut r = Self::new();
        super::register(&mut r);
        r
    }

    /// Registers effect `E` under its keyword (a later registration of the same
    /// keyword replaces the earlier one).
    pub fn add<E: EffectFactory>(&mut self) {
        self.effects.insert(
            E::KEYWORD,
            EffectInfo {
                keyword: E::KEYWORD,
                stage: E::STAGE,
                params: E::PARAMS,
                requires: E::REQUIRES,
                doc: E::DOC,
                build: build_boxed::<E>,
                lanes: None,
            },
        );
    }

    /// Registers cohesion effect `E` with its lane-wise form: laws made of the core
    /// effects and `E` then run on the batched SIMD kernel, with `E`'s own lane
    /// arithmetic ([`LaneCohesion`]).
    pub fn add_batched<E: EffectFactory + LaneCohesion>(&mut self) {
        assert_eq!(E::STAGE, Stage::Cohesion, "only cohesion effects plug into the batch kernel");
        self.add::<E>();
        if let Some(info) = self.effects.get_mut(E::KEYWORD) {
            info.lanes = Some(lanes_of::<E>);
        }
    }

    /// The effect registered under `keyword`.
    pub fn get(&self, keyword: &str) -> Option<&EffectInfo> {
        self.effects.get(keyword)
    }

    /// All registered effects, by keyword.
    pub fn iter(&self) -> impl Iterator<Item = &EffectInfo> {
        self.effects.values()
    }

    /// The keywords, comma separated (for error messages).
    pub fn keywords(&self, stage: Option<Stage>) -> String {
        self.effects.values().filter(|e| stage.is_none_or(|s| e.stage == s)).map(|e| e.keyword).collect::<Vec<_>>().join(", ")
    }
}

/// One stage's entry in a scene: `{ model = "keyword", param = value, ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct EffectSpec {
    /// Effect keyword.
    pub model: String,
    /// The remaining keys: the effect's own parameters.
    pub params: toml::Table,
}

impl EffectSpec {
    /// A spec naming `model` with no parameters.
    pub fn new(model: &str) -> Self {
        EffectSpec { model: model.into(), params: toml::Table::new() }
    }

    /// Adds a parameter.
    pub fn with(mut self, key: &str, value: impl Into<toml::Value>) -> Self {
        self.params.insert(key.into(), value.into());
        self
    }
}

impl Serialize for EffectSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = self.params.clone();
        t.insert("model".into(), toml::Value::String(self.model.clone()));
        t.serialize(s)
    }
}

impl<'de> Deserialize<'de> for EffectSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let mut t = toml::Table::deserialize(d)?;
        match t.remove("model") {
            Some(toml::Value::String(model)) => Ok(EffectSpec { model, params: t }),
            Some(other) => Err(serde::de::Error::custom(format!("`model` must be a string keyword, found {other}"))),
            None => Err(serde::de::Error::custom("missing `model = \"keyword\"` in the effect table")),
        }
    }
}
