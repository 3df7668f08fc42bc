//! Generated content in a model document (`Section::expand`: a body made by a section,
//! overridden by the document's own values) and `[[record]]` time series (whole after a
//! resume).

use dem_core::model::{Experiment, Model, ModelRegistry, Part, Section, SectionInfo};
use dem_core::{ConfigError, EffectRegistry, Scene, Simulation};

/// A section that generates a row of `count` beads of material `gen` (density 1000)
/// with everything a scene needs: the stand-in for a generated body such as the stem.
struct Row;

#[derive(serde::Deserialize)]
struct RowDoc {
    row: RowPart,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RowPart {
    count: usize,
}

impl Section for Row {
    fn name(&self) -> &'static str {
        "row"
    }
    fn keys(&self) -> &'static [&'static str] {
        &["row"]
    }
    fn expand(&self, part: &Part) -> Result<Option<toml::Table>, ConfigError> {
        let RowDoc { row } = part.parse()?;
        let positions: Vec<String> = (0..row.count).map(|i| format!("[{:?}, 0.0, 0.0015]", i as f64 * 0.003)).collect();
        let text = format!(
            r#"
            gravity = [0.0, 0.0, -9.81]
            [domain]
            lo = [-0.01, -0.01, 0.0]
            hi = [0.05, 0.01, 0.02]
            [run]
            duration = 0.002
            [[material]]
            name = "gen"
            youngs_modulus = 1e7
            poisson = 0.3
            density = 1000.0
            [[particle_type]]
            name = "bead"
            material = "gen"
            [[interaction]]
            materials = ["gen", "gen"]
            restitution = 0.5
            static_friction = 0.4
            [[particles]]
            kind = "list"
            type = "bead"
            radius = 0.001
            positions = [{}]
            "#,
            positions.join(", ")
        );
        Ok(Some(toml::from_str(&text).map_err(|e| ConfigError::Parse(e.to_string()))?))
    }
    fn check(&self, part: &Part, _scene: &Scene) -> Result<SectionInfo, ConfigError> {
        let RowDoc { row } = part.parse()?;
        Ok(SectionInfo { canonical: serde_json::json!({ "count": row.count }), ..Default::default() })
    }
    fn build(&self, _part: &Part, _sim: &mut Simulation, _effects: &EffectRegistry) -> Result<(), ConfigError> {
        Ok(())
    }
}

fn registry() -> ModelRegistry {
    let mut r = ModelRegistry::with_core();
    r.add_section(Row);
    r
}

#[test]
fn a_generated_body_is_read_as_part_of_the_scene_and_the_document_wins() {
    let m = Model::from_toml("[row]\ncount = 4\n", ".", &registry()).unwrap();
    assert_eq!(m.scene().particles.len(), 1);
    assert_eq!(m.build().unwrap().particles().len(), 4);
    // The generated values are parameters by path, read from the generated content.
    assert_eq!(m.get("material.gen.density").unwrap(), 1000.0);
    // The document as written stays short: the body is not copied into it.
    assert!(!m.to_toml().contains("positions"), "{}", m.to_toml());

    // A value the document sets wins over the generated one, element by name.
    let written = Model::from_toml("[row]\ncount = 4\n[[material]]\nname = \"gen\"\ndensity = 2500.0\n", ".", &registry()).unwrap();
    assert_eq!(written.get("material.gen.density").unwrap(), 2500.0);
    assert_eq!(written.get("material.gen.poisson").unwrap(), 0.3);
    assert_eq!(written.scene().materials.len(), 1);

    // `set` on a generated value writes an override of just that value.
    let mut set = m.clone();
    set.set("material.gen.density", 2500.0).unwrap();
    assert_eq!(set.get("material.gen.density").unwrap(), 2500.0);
    assert_eq!(set.physics_hash(), written.physics_hash(), "the same model, however it was said");
    assert_ne!(set.physics_hash(), m.physics_hash());
    let doc = set.to_toml();
    assert!(doc.contains("2500") && !doc.contains("poisson"), "only the override is written: {doc}");
    // ... and the written document reads back to the same model.
    let again = Model::from_toml(&doc, ".", &registry()).unwrap();
    assert_eq!(again.physics_hash(), set.physics_hash());

    // A table value the document does not hold (run.duration) is overridden the same way.
    set.set("run.duration", 0.004).unwrap();
    assert_eq!(set.get("run.duration").unwrap(), 0.004);

    // The section's own part drives the generation: a change regenerates the body.
    let mut more = m.clone();
    more.set("row.count", 6.0).unwrap();
    assert_eq!(more.build().unwrap().particles().len(), 6);
    assert_ne!(more.physics_hash(), m.physics_hash());

    // An element picked by index cannot be overridden: refused, naming the path.
    let mut by_index = m.clone();
    let err = by_index.set("particles.0.radius", 0.0012).unwrap_err().to_string();
    assert!(err.contains("particles.0.radius") && err.contains("by name"), "{err}");
    assert_eq!(by_index.physics_hash(), m.physics_hash(), "a refused set leaves the model as it was");
}

const RECORDED: &str = r#"
[row]
count = 3
[output]
checkpoint_every = 40
[[stage]]
name = "fall"
steps = 100
[[stage]]
name = "rest"
steps = 60
[[record]]
name = "fall"
every = 10
stage = "fall"
quantities = ["kinetic_energy", "max_speed"]
[[record]]
name = "all"
every = 25
quantities = ["particles"]
"#;

#[test]
fn records_sample_their_stage_write_csv_and_are_whole_after_a_resume() {
    let dir = std::env::temp_dir().join(format!("dem-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut m = Model::from_toml(RECORDED, ".", &registry()).unwrap();
    m.set_value("output.dir", toml::Value::String(dir.join("a").display().to_string())).unwrap();
    let mut exp = Experiment::new(m.clone()).unwrap();
    exp.run(|_, _| {}).unwrap();
    let fall = &exp.records()[0];
    assert_eq!(fall.columns, ["time", "step", "kinetic_energy", "max_speed"]);
    // Steps 10, 20, ..., 100 of stage `fall` (100 steps): 10 rows.
    assert_eq!(fall.column("step").unwrap(), (1..=10).map(|k| (10 * k) as f64).collect::<Vec<_>>());
    // Free fall from rest (nothing below them within these 2 ms): max_speed = g t.
    let dt = exp.simulation().dt();
    for row in &fall.rows {
        let t = row[0];
        assert!((row[3] - 9.81 * t).abs() < 1e-9 + 1e-6 * 9.81 * t, "max_speed {} at t = {t} (dt {dt})", row[3]);
    }
    // Every stage: steps 25, 50, ..., 150 of 160.
    assert_eq!(exp.records()[1].rows.len(), 6);
    let csv = std::fs::read_to_string(dir.join("a").join("fall.csv")).unwrap();
    assert!(csv.starts_with("time,step,kinetic_energy,max_speed\n") && csv.lines().count() == 11, "{csv}");

    // Interrupted after step 120 (checkpoint at 120), resumed: the same series.
    let mut m2 = m.clone();
    m2.set_value("output.dir", toml::Value::String(dir.join("b").display().to_string())).unwrap();
    let interrupted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut first = Experiment::new(m2.clone()).unwrap();
        let _ = first.run(|s, _| {
            if s.step_count() == 130 {
                panic!("interrupted on purpose");
            }
        });
    }));
    assert!(interrupted.is_err());
    let mut second = Experiment::new(m2).unwrap();
    second.resume(&dir.join("b").join("checkpoint.ckpt")).unwrap();
    assert_eq!(second.simulation().step_count(), 120);
    second.run(|_, _| {}).unwrap();
    assert_eq!(second.records(), exp.records());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_record_of_a_quantity_nobody_measures_is_an_error_naming_it() {
    let text = RECORDED.replace("\"max_speed\"", "\"wall.top.force\"");
    let m = Model::from_toml(&text, ".", &registry()).unwrap();
    let err = Experiment::new(m).err().expect("refused").to_string();
    assert!(err.contains("record[0].quantities[1]") && err.contains("wall.top.force") && err.contains("kinetic_energy"), "{err}");
    let text = RECORDED.replace("stage = \"fall\"\nquantities", "stage = \"drop\"\nquantities");
    let err = Model::from_toml(&text, ".", &registry()).unwrap_err().to_string();
    assert!(err.contains("record[0].stage") && err.contains("fall, rest"), "{err}");
}
