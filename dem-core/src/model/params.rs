//! The tunable parameters of a model: each with its path, value, units, bounds and a
//! probe amplitude for sensitivity work (the diagnosis loop perturbs by it).

use crate::contact::{EffectRegistry, LawSpec, ParamInfo};
use crate::error::ConfigError;
use crate::material::{INTERACTION_PARAMS, MATERIAL_PARAMS};
use crate::scene::Scene;
use serde::Serialize;

/// One tunable value of a model document.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Param {
    /// Its path ([`get_path`](super::get_path)).
    pub path: String,
    /// Its value now.
    pub value: f64,
    /// Units, bounds, probe amplitude and meaning.
    pub info: ParamInfo,
}

impl Param {
    /// The perturbation to probe this parameter with: the declared amplitude, or 5 %
    /// of the value where none is declared (moduli and densities span decades).
    pub fn probe_amplitude(&self) -> f64 {
        if self.info.probe > 0.0 { self.info.probe } else { 0.05 * self.value.abs() }
    }

    /// An error naming the path and the bounds when the value lies outside them.
    pub fn check(&self) -> Result<(), ConfigError> {
        let i = &self.info;
        if self.value.is_finite() && self.value >= i.min && self.value <= i.max {
            Ok(())
        } else {
            Err(ConfigError::invalid(&self.path, self.value, format!("must lie in [{}, {}] {} ({})", i.min, i.max, i.units, i.doc)))
        }
    }
}

/// The scene's parameters: material constants, interaction coefficients and the
/// numeric parameters of every contact effect named in `[contact]` (the pair-table
/// ones an effect reads are listed once, under `interaction`).
pub(super) fn scene_params(scene: &Scene, effects: &EffectRegistry) -> Vec<Param> {
    let mut out = Vec::new();
    for m in &scene.materials {
        let values = [
            ("youngs_modulus", m.youngs_modulus),
            ("shear_modulus", m.shear_modulus),
            ("poisson", Some(m.poisson)),
            ("density", Some(m.density)),
        ];
        for (name, value) in values {
            if let (Some(v), Some(info)) = (value, MATERIAL_PARAMS.iter().find(|p| p.name == name)) {
                out.push(Param { path: format!("material.{}.{name}", m.name), value: v, info: *info });
            }
        }
    }
    for i in &scene.interactions {
        let [a, b] = &i.materials;
        for info in INTERACTION_PARAMS {
            let v = match info.name {
                "restitution" => i.restitution,
                "static_friction" => i.static_friction,
                _ => i.rolling_friction,
            };
            out.push(Param { path: format!("interaction.{a}.{b}.{}", info.name), value: v, info: *info });
        }
    }
    law_params(&scene.contact.default, "contact.default", effects, &mut out);
    for p in &scene.contact.pair {
        let [a, b] = &p.types;
        law_params(&p.overrides(), &format!("contact.pair.{a}.{b}"), effects, &mut out);
    }
    out
}

/// The numeric parameters the effects of `law` hold in their own tables, as paths
/// under `prefix` (`contact.default` gives `contact.default.cohesion.surface_energy`):
/// for a section whose parts carry a law of their own, as a wall does.
pub fn law_params(law: &LawSpec, prefix: &str, effects: &EffectRegistry, out: &mut Vec<Param>) {
    for stage in crate::contact::Stage::ALL {
        let Some(spec) = law.stage(stage) else { continue };
        let Some(info) = effects.get(&spec.model) else { continue };
        for p in info.params {
            if let Some(v) = spec.params.get(p.name).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))) {
                out.push(Param { path: format!("{prefix}.{}.{}", stage.keyword(), p.name), value: v, info: *p });
            }
        }
    }
}
