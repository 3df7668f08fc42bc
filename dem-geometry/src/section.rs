//! Walls in a model document: `[[wall]]` tables and `[load_cells]`, read by the
//! model runner of dem-core (`dem_core::model`) through [`register`].
//!
//! A wall may start or stop moving with a stage (`start = "lift"`, `stop = "rest"`):
//! its motion's clock then starts at that stage's start. Parameters: the numbers of a
//! wall's motion (`wall.tube.motion.linear.velocity.2`, `wall.platen.motion.servo.target_force`).

use crate::walls::ShapeSpec;
use crate::walls::{Walls, WallsSpec};
use crate::{GeometryError, Motion};
use dem_core::contact::ParamInfo;
use dem_core::model::{ModelRegistry, Param, Part, Section, SectionInfo, law_params, param};
use dem_core::{ConfigError, EffectRegistry, Scene, Simulation};

/// The walls section (`[[wall]]`, `[load_cells]`).
pub struct WallsSection;

/// Registers the walls section: one line in a program's registry set-up.
pub fn register(r: &mut ModelRegistry) {
    r.add_section(WallsSection);
}

fn config(e: GeometryError) -> ConfigError {
    match e {
        GeometryError::Config(c) => c,
        other => ConfigError::Parse(format!("walls: {other}")),
    }
}

/// Bounds of a wall speed: beyond 10 m/s a wall outruns a DEM time step of contact.
const SPEED: ParamInfo = ParamInfo { name: "speed", units: "m/s", min: -10.0, max: 10.0, probe: 0.005, doc: "wall speed" };
const FORCE: ParamInfo = ParamInfo { name: "target_force", units: "N", min: -1e7, max: 1e7, probe: 1.0, doc: "servo target load" };
const RATE: ParamInfo = ParamInfo { name: "rate", units: "rad/s", min: -1e3, max: 1e3, probe: 0.1, doc: "rotation rate" };

impl Section for WallsSection {
    fn name(&self) -> &'static str {
        "walls"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["wall", "load_cells"]
    }

    fn check(&self, part: &Part, scene: &Scene) -> Result<SectionInfo, ConfigError> {
        let spec: WallsSpec = part.parse()?;
        spec.walls(part.base_dir(), 1.0).map_err(config)?;
        let stages: Vec<&str> = scene.stages.iter().map(|s| s.name.as_str()).collect();
        let mut files = Vec::new();
        let mut params: Vec<Param> = Vec::new();
        for (k, w) in spec.walls.iter().enumerate() {
            if spec.walls[..k].iter().any(|o| o.name == w.name) {
                return Err(ConfigError::invalid(format!("wall[{k}].name"), &w.name, "wall names must be unique"));
            }
            if let ShapeSpec::Mesh { file, .. } = &w.shape {
                files.push(part.base_dir().join(file));
            }
            for (key, stage) in [("start", &w.start), ("stop", &w.stop)] {
                if let Some(s) = stage
                    && !stages.contains(&s.as_str())
                {
                    return Err(ConfigError::Unknown {
                        field: format!("wall[{k}].{key}"),
                        what: "stage".into(),
                        name: s.clone(),
                        known: stages.join(", "),
                    });
                }
            }
            let at = |rest: &str| format!("wall.{}.motion.{rest}", w.name);
            match &w.motion {
                Motion::Linear { velocity } => {
                    for (a, v) in velocity.iter().enumerate() {
                        params.push(param(at(&format!("linear.velocity.{a}")), *v, ParamInfo { doc: "wall velocity component", ..SPEED }));
                    }
                }
                Motion::Servo { target_force, max_speed, .. } => {
                    params.push(param(at("servo.target_force"), *target_force, FORCE));
                    params.push(param(at("servo.max_speed"), *max_speed, ParamInfo { name: "max_speed", min: 0.0, ..SPEED }));
                }
                Motion::Rotation { rate, .. } => params.push(param(at("rotation.rate"), *rate, RATE)),
                Motion::Fixed | Motion::Schedule { .. } => {}
            }
            if let Some(law) = &w.contact {
                law_params(law, &format!("wall.{}.contact", w.name), part.effects(), &mut params);
            }
        }
        for p in &params {
            p.check()?;
        }
        let canonical = serde_json::to_value(&spec).map_err(|e| ConfigError::Parse(format!("walls: {e}")))?;
        Ok(SectionInfo { canonical, files, params })
    }

    fn build(&self, part: &Part, sim: &mut Simulation, effects: &EffectRegistry) -> Result<(), ConfigError> {
        let spec: WallsSpec = part.parse()?;
        let d = sim.domain();
        let size = (0..3).map(|a| d.hi[a] - d.lo[a]).fold(0.0, f64::max);
        let walls = Walls::new(spec.walls(part.base_dir(), size).map_err(config)?, sim, effects).map_err(config)?;
        sim.add_provider(Box::new(walls.record_every(spec.load_cells.every)))
    }
}
