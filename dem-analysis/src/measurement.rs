//! The measurement format: scalars, vectors and curves with uncertainties, grouped by
//! experiment. Simulated results are written in the same format, so [`crate::compare()`]
//! treats both sides alike and results from another code or a lab go through the same
//! path.
//!
//! # TOML
//!
//! ```toml
//! [[experiment]]
//! name = "cylinder_lift"
//! source = "Study Sec. 3.2 and Fig. 10: six contour fits on three photographs"
//!
//! [[experiment.observable]]          # a scalar: `value`
//! name = "stacking_angle"
//! kind = "stacking_angle"
//! unit = "deg"
//! value = 29.156
//! uncertainty = 1.0
//!
//! [[experiment.observable]]          # a vector: `values`, optional `labels`
//! name = "stacking_angle_per_slice"
//! kind = "stacking_angle"
//! unit = "deg"
//! labels = [0, 60, 120, 180, 240, 300]
//! values = [28.1, 29.9, 30.2, 28.7, 29.0, 29.0]
//! uncertainty = 1.0                  # one number for all points, or one per point
//!
//! [[experiment]]
//! name = "crush"
//!
//! [[experiment.observable]]          # a curve: `x` and `y`
//! name = "load"
//! kind = "load_displacement"
//! unit = "N"
//! x_unit = "m"
//! x = [0.0, 0.001, 0.002]
//! y = [0.0, 40.0, 75.0]
//! uncertainty = [0.5, 1.0, 1.5]
//! ```
//!
//! Fields of an observable: `name` (required, unique within its experiment), `kind`
//! (what is observed, e.g. `stacking_angle`, `load_displacement`, `break_onset`; default
//! `unspecified`), `unit`, `x_unit`, then exactly one of `value` (scalar), `values`
//! (vector, with optional `labels`, default `0, 1, ...`) or `x` + `y` (curve, `x` never
//! decreasing), and `uncertainty` (one standard deviation, a number or one per point;
//! default 0). Unknown fields are errors, to catch typos.
//!
//! # CSV
//!
//! One row per point, with a header; columns `experiment`, `observable`, `value`
//! (required) and `kind`, `unit`, `x_unit`, `label`, `x`, `uncertainty` (optional). Rows of
//! one observable share `experiment` and `observable`; a row with `x` is a curve point,
//! with `label` a vector element, with neither the single row of a scalar:
//!
//! ```text
//! experiment,observable,kind,unit,x_unit,label,x,value,uncertainty
//! cylinder_lift,stacking_angle,stacking_angle,deg,,,,29.156,1.0
//! cylinder_lift,stacking_angle_per_slice,stacking_angle,deg,,0,,28.1,1.0
//! cylinder_lift,stacking_angle_per_slice,stacking_angle,deg,,60,,29.9,1.0
//! crush,load,load_displacement,N,m,,0.0,0.0,0.5
//! crush,load,load_displacement,N,m,,0.001,40.0,1.0
//! ```
//!
//! JSON uses the TOML layout (`{"experiment": [{"name": ..., "observable": [...]}]}`).

use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::io::CsvTable;

/// What an observable holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ObservableData {
    /// One number (e.g. the mean stacking angle).
    Scalar {
        /// The value.
        value: f64,
        /// One standard deviation (0 when unknown).
        uncertainty: f64,
    },
    /// Labelled numbers compared element by element (e.g. the angle per slice).
    Vector {
        /// One label per element (unique).
        labels: Vec<String>,
        /// The values.
        values: Vec<f64>,
        /// One standard deviation per element.
        uncertainty: Vec<f64>,
    },
    /// A sampled curve, interpolated when the other side is sampled elsewhere
    /// (e.g. load versus displacement).
    Curve {
        /// Abscissae, never decreasing.
        x: Vec<f64>,
        /// Ordinates.
        y: Vec<f64>,
        /// One standard deviation per point, in `y`.
        uncertainty: Vec<f64>,
    },
}

/// One observed quantity of an experiment (measured or simulated).
#[derive(Clone, Debug, PartialEq)]
pub struct Observable {
    /// Name, unique within its experiment; measured and simulated observables are matched
    /// by experiment and name.
    pub name: String,
    /// What kind of quantity it is (`stacking_angle`, `load_displacement`, ...), for
    /// grouping and for the diagnosis to know what it looks at.
    pub kind: String,
    /// Unit of the values (`deg`, `N`, ...).
    pub unit: Option<String>,
    /// Unit of the curve abscissa or vector positions.
    pub x_unit: Option<String>,
    /// The data.
    pub data: ObservableData,
}

/// One experiment: a named set of observables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Name, unique within the set.
    pub name: String,
    /// Free description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Where the data come from (paper, figure, lab log, simulation run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// The observables (`observable` in files).
    #[serde(default, rename = "observable")]
    pub observables: Vec<Observable>,
}

/// Measurements or simulated results of one or several experiments.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawSet")]
pub struct MeasurementSet {
    /// The experiments (`experiment` in files).
    #[serde(rename = "experiment")]
    pub experiments: Vec<Experiment>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSet {
    #[serde(default)]
    experiment: Vec<Experiment>,
}

impl TryFrom<RawSet> for MeasurementSet {
    type Error = String;
    fn try_from(raw: RawSet) -> std::result::Result<Self, String> {
        let set = MeasurementSet { experiments: raw.experiment };
        set.validate().map_err(|e| e.to_string())?;
        Ok(set)
    }
}

/// A vector label written as text or as a number (`labels = [0, 60]` reads as `"0"`, `"60"`).
#[derive(Deserialize)]
#[serde(untagged)]
enum RawLabel {
    Text(String),
    Number(f64),
}

/// An uncertainty written as one number for all points or one per point.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum RawUncertainty {
    One(f64),
    PerPoint(Vec<f64>),
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObservable {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    kind: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    unit: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x_unit: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    value: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    labels: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    values: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    y: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    uncertainty: Option<RawUncertainty>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObservableIn {
    name: String,
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    unit: Option<String>,
    #[serde(default)]
    x_unit: Option<String>,
    #[serde(default)]
    value: Option<f64>,
    #[serde(default)]
    labels: Option<Vec<RawLabel>>,
    #[serde(default)]
    values: Option<Vec<f64>>,
    #[serde(default)]
    x: Option<Vec<f64>>,
    #[serde(default)]
    y: Option<Vec<f64>>,
    #[serde(default)]
    uncertainty: Option<RawUncertainty>,
}

/// Formats a numeric position as a label (`60.0` -> `"60"`), so labels written as
/// numbers and labels made from azimuths agree.
pub fn format_label(v: f64) -> String {
    format!("{v}")
}

fn expand_uncertainty(name: &str, u: Option<RawUncertainty>, n: usize) -> Result<Vec<f64>, String> {
    let v = match u {
        None => vec![0.0; n],
        Some(RawUncertainty::One(s)) => vec![s; n],
        Some(RawUncertainty::PerPoint(v)) => {
            if v.len() != n {
                return Err(format!(
                    "observable `{name}`: `uncertainty` has {} entries for {n} points; give one number or one per point",
                    v.len()
                ));
            }
            v
        }
    };
    if let Some(i) = v.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(format!("observable `{name}`: uncertainty[{i}] = {} is not a finite non-negative standard deviation", v[i]));
    }
    Ok(v)
}

fn check_values(name: &str, field: &str, v: &[f64]) -> Result<(), String> {
    if let Some(i) = v.iter().position(|a| !a.is_finite()) {
        return Err(format!("observable `{name}`: {field}[{i}] = {} is not a finite number", v[i]));
    }
    Ok(())
}

impl TryFrom<RawObservableIn> for Observable {
    type Error = String;
    fn try_from(r: RawObservableIn) -> std::result::Result<Self, String> {
        let name = r.name;
        if name.trim().is_empty() {
            return Err("an observable has an empty `name`; name every observable".into());
        }
        let given: Vec<&str> = [("value", r.value.is_some()), ("values", r.values.is_some()), ("x", r.x.is_some())]
            .iter()
            .filter(|(_, g)| *g)
            .map(|(f, _)| *f)
            .collect();
        if given.len() != 1 {
            return Err(format!(
                "observable `{name}`: give exactly one of `value` (scalar), `values` (vector) or `x` + `y` (curve); found {}",
                if given.is_empty() { "none".to_string() } else { given.join(", ") }
            ));
        }
        if r.labels.is_some() && r.values.is_none() {
            return Err(format!("observable `{name}`: `labels` belong to a vector (`values`)"));
        }
        if r.y.is_some() != r.x.is_some() {
            return Err(format!("observable `{name}`: a curve needs both `x` and `y`"));
        }
        let data = if let Some(value) = r.value {
            check_values(&name, "value", &[value])?;
            let u = match r.uncertainty {
                None => 0.0,
                Some(RawUncertainty::One(s)) => s,
                Some(RawUncertainty::PerPoint(v)) if v.len() == 1 => v[0],
                Some(RawUncertainty::PerPoint(_)) => {
                    return Err(format!("observable `{name}`: a scalar takes one `uncertainty` number"));
                }
            };
            if !(u.is_finite() && u >= 0.0) {
                return Err(format!("observable `{name}`: uncertainty {u} is not a finite non-negative standard deviation"));
            }
            ObservableData::Scalar { value, uncertainty: u }
        } else if let Some(values) = r.values {
            if values.is_empty() {
                return Err(format!("observable `{name}`: `values` is empty; a vector needs at least one value"));
            }
            check_values(&name, "values", &values)?;
            let labels: Vec<String> = match r.labels {
                None => (0..values.len()).map(|i| i.to_string()).collect(),
                Some(l) => l
                    .into_iter()
                    .map(|l| match l {
                        RawLabel::Text(s) => s,
                        RawLabel::Number(v) => format_label(v),
                    })
                    .collect(),
            };
            if labels.len() != values.len() {
                return Err(format!("observable `{name}`: {} labels for {} values", labels.len(), values.len()));
            }
            let mut seen = BTreeSet::new();
            for l in &labels {
                if !seen.insert(l.as_str()) {
                    return Err(format!("observable `{name}`: label `{l}` appears twice; labels must be unique"));
                }
            }
            let uncertainty = expand_uncertainty(&name, r.uncertainty, values.len())?;
            ObservableData::Vector { labels, values, uncertainty }
        } else {
            let x = r.x.unwrap_or_default();
            let y = r.y.unwrap_or_default();
            if x.len() != y.len() || x.is_empty() {
                return Err(format!(
                    "observable `{name}`: {} x values for {} y values; a curve needs equal, non-zero lengths",
                    x.len(),
                    y.len()
                ));
            }
            check_values(&name, "x", &x)?;
            check_values(&name, "y", &y)?;
            if let Some(i) = (1..x.len()).find(|&i| x[i] < x[i - 1]) {
                return Err(format!("observable `{name}`: x[{i}] = {} is below x[{}] = {}; sort the curve by x", x[i], i - 1, x[i - 1]));
            }
            let uncertainty = expand_uncertainty(&name, r.uncertainty, x.len())?;
            ObservableData::Curve { x, y, uncertainty }
        };
        Ok(Observable { name, kind: r.kind.unwrap_or_else(|| "unspecified".into()), unit: r.unit, x_unit: r.x_unit, data })
    }
}

fn compact_uncertainty(u: &[f64]) -> Option<RawUncertainty> {
    if u.iter().all(|&v| v == 0.0) {
        None
    } else if u.windows(2).all(|w| w[0] == w[1]) {
        u.first().map(|&v| RawUncertainty::One(v))
    } else {
        Some(RawUncertainty::PerPoint(u.to_vec()))
    }
}

impl From<&Observable> for RawObservable {
    fn from(o: &Observable) -> Self {
        let mut r = RawObservable {
            name: o.name.clone(),
            kind: Some(o.kind.clone()),
            unit: o.unit.clone(),
            x_unit: o.x_unit.clone(),
            value: None,
            labels: None,
            values: None,
            x: None,
            y: None,
            uncertainty: None,
        };
        match &o.data {
            ObservableData::Scalar { value, uncertainty } => {
                r.value = Some(*value);
                r.uncertainty = (*uncertainty != 0.0).then_some(RawUncertainty::One(*uncertainty));
            }
            ObservableData::Vector { labels, values, uncertainty } => {
                r.labels = Some(labels.clone());
                r.values = Some(values.clone());
                r.uncertainty = compact_uncertainty(uncertainty);
            }
            ObservableData::Curve { x, y, uncertainty } => {
                r.x = Some(x.clone());
                r.y = Some(y.clone());
                r.uncertainty = compact_uncertainty(uncertainty);
            }
        }
        r
    }
}

impl Serialize for Observable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        RawObservable::from(self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for Observable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let raw = RawObservableIn::deserialize(d)?;
        Observable::try_from(raw).map_err(serde::de::Error::custom)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl Observable {
    /// A scalar observable.
    pub fn scalar(name: &str, kind: &str, unit: &str, value: f64, uncertainty: f64) -> Self {
        Observable {
            name: name.into(),
            kind: kind.into(),
            unit: Some(unit.into()),
            x_unit: None,
            data: ObservableData::Scalar { value, uncertainty },
        }
    }

    /// A vector observable; errors on mismatched lengths.
    pub fn vector(name: &str, kind: &str, unit: &str, labels: Vec<String>, values: Vec<f64>, uncertainty: Vec<f64>) -> Result<Self> {
        let o = Observable {
            name: name.into(),
            kind: kind.into(),
            unit: Some(unit.into()),
            x_unit: None,
            data: ObservableData::Vector { labels, values, uncertainty },
        };
        o.validate()?;
        Ok(o)
    }

    /// A curve observable; errors on mismatched lengths or unsorted `x`.
    pub fn curve(name: &str, kind: &str, (x_unit, unit): (&str, &str), x: Vec<f64>, y: Vec<f64>, uncertainty: Vec<f64>) -> Result<Self> {
        let o = Observable {
            name: name.into(),
            kind: kind.into(),
            unit: Some(unit.into()),
            x_unit: Some(x_unit.into()),
            data: ObservableData::Curve { x, y, uncertainty },
        };
        o.validate()?;
        Ok(o)
    }

    /// Number of points (1 for a scalar).
    pub fn len(&self) -> usize {
        match &self.data {
            ObservableData::Scalar { .. } => 1,
            ObservableData::Vector { values, .. } => values.len(),
            ObservableData::Curve { x, .. } => x.len(),
        }
    }

    /// True when the observable holds no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `scalar`, `vector` or `curve`.
    pub fn shape(&self) -> &'static str {
        match self.data {
            ObservableData::Scalar { .. } => "scalar",
            ObservableData::Vector { .. } => "vector",
            ObservableData::Curve { .. } => "curve",
        }
    }

    /// Checks the same rules as reading a file (lengths, finite values, sorted curve,
    /// unique labels), for observables built in code.
    pub fn validate(&self) -> Result<()> {
        let mut raw = RawObservableIn {
            name: self.name.clone(),
            kind: Some(self.kind.clone()),
            unit: self.unit.clone(),
            x_unit: self.x_unit.clone(),
            value: None,
            labels: None,
            values: None,
            x: None,
            y: None,
            uncertainty: None,
        };
        match &self.data {
            ObservableData::Scalar { value, uncertainty } => {
                raw.value = Some(*value);
                raw.uncertainty = Some(RawUncertainty::One(*uncertainty));
            }
            ObservableData::Vector { labels, values, uncertainty } => {
                raw.labels = Some(labels.iter().cloned().map(RawLabel::Text).collect());
                raw.values = Some(values.clone());
                raw.uncertainty = Some(RawUncertainty::PerPoint(uncertainty.clone()));
            }
            ObservableData::Curve { x, y, uncertainty } => {
                raw.x = Some(x.clone());
                raw.y = Some(y.clone());
                raw.uncertainty = Some(RawUncertainty::PerPoint(uncertainty.clone()));
            }
        }
        Observable::try_from(raw)
            .map(|_| ())
            .map_err(|m| AnalysisError::invalid("measurement data", m, "correct the data before comparing or writing it"))
    }
}

impl MeasurementSet {
    /// A set with one experiment holding `observables` (the usual shape of a simulated
    /// result).
    pub fn single(experiment: &str, observables: Vec<Observable>) -> Self {
        MeasurementSet { experiments: vec![Experiment { name: experiment.into(), description: None, source: None, observables }] }
    }

    /// Checks uniqueness of experiment names and of observable names within each
    /// experiment, and every observable's data.
    pub fn validate(&self) -> Result<()> {
        let mut names = BTreeSet::new();
        for e in &self.experiments {
            if e.name.trim().is_empty() {
                return Err(AnalysisError::invalid("experiment.name", "an experiment has an empty name", "name every experiment"));
            }
            if !names.insert(e.name.as_str()) {
                return Err(AnalysisError::invalid(
                    format!("experiment `{}`", e.name),
                    "the name appears twice",
                    "merge the two experiments or rename one",
                ));
            }
            let mut obs = BTreeSet::new();
            for o in &e.observables {
                if !obs.insert(o.name.as_str()) {
                    return Err(AnalysisError::invalid(
                        format!("experiment `{}`, observable `{}`", e.name, o.name),
                        "the name appears twice in this experiment",
                        "rename one of them",
                    ));
                }
                o.validate()?;
            }
        }
        Ok(())
    }

    /// The observable `name` of experiment `experiment`.
    pub fn observable(&self, experiment: &str, name: &str) -> Option<&Observable> {
        self.experiments.iter().find(|e| e.name == experiment)?.observables.iter().find(|o| o.name == name)
    }

    /// Adds an observable to the named experiment (created when absent), for building
    /// result sets step by step.
    pub fn push(&mut self, experiment: &str, observable: Observable) {
        match self.experiments.iter_mut().find(|e| e.name == experiment) {
            Some(e) => e.observables.push(observable),
            None => self.experiments.push(Experiment {
                name: experiment.into(),
                description: None,
                source: None,
                observables: vec![observable],
            }),
        }
    }

    /// Parses the TOML format; `source` names the text in errors.
    ///
    /// ```
    /// let text = r#"
    /// [[experiment]]
    /// name = "cylinder_lift"
    /// [[experiment.observable]]
    /// name = "stacking_angle"
    /// kind = "stacking_angle"
    /// unit = "deg"
    /// value = 29.156
    /// uncertainty = 1.0
    /// "#;
    /// let set = dem_analysis::MeasurementSet::from_toml_str(text, "<memory>").unwrap();
    /// assert_eq!(set.observable("cylinder_lift", "stacking_angle").unwrap().len(), 1);
    /// ```
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| AnalysisError::Format {
            source_name: source.to_string(),
            line: e.span().map(|s| line_of(text, s.start)).unwrap_or(0),
            message: e.message().trim().to_string(),
            fix: "see the measurement format in the dem_analysis::measurement docs".into(),
        })
    }

    /// Parses the JSON form (the TOML layout); `source` names the text in errors.
    pub fn from_json_str(text: &str, source: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| AnalysisError::Format {
            source_name: source.to_string(),
            line: e.line(),
            message: e.to_string(),
            fix: "see the measurement format in the dem_analysis::measurement docs".into(),
        })
    }

    /// Parses the CSV format (one row per point); `source` names the text in errors.
    pub fn from_csv_str(text: &str, source: &str) -> Result<Self> {
        const ALLOWED: [&str; 9] = ["experiment", "observable", "kind", "unit", "x_unit", "label", "x", "value", "uncertainty"];
        let t = CsvTable::parse(text, source)?;
        t.only_columns(&ALLOWED)?;
        let what = "a measurement file";
        let ce = t.require("experiment", what)?;
        let co = t.require("observable", what)?;
        let cv = t.require("value", what)?;
        let col = |n: &str| t.column(n);
        let (ck, cu, cxu, cl, cx, cs) = (col("kind"), col("unit"), col("x_unit"), col("label"), col("x"), col("uncertainty"));
        // Group rows by (experiment, observable), keeping first-appearance order.
        struct Group {
            experiment: String,
            name: String,
            rows: Vec<usize>,
        }
        let mut groups: Vec<Group> = Vec::new();
        for (k, row) in t.rows.iter().enumerate() {
            let e = t.required_text(row, ce)?.to_string();
            let o = t.required_text(row, co)?.to_string();
            match groups.iter_mut().find(|g| g.experiment == e && g.name == o) {
                Some(g) => g.rows.push(k),
                None => groups.push(Group { experiment: e, name: o, rows: vec![k] }),
            }
        }
        let opt_text = |row: &crate::io::CsvRow, c: Option<usize>| -> Option<String> {
            c.and_then(|c| t.text(row, c)).filter(|s| !s.is_empty()).map(|s| s.to_string())
        };
        let mut set = MeasurementSet::default();
        for g in groups {
            let rows: Vec<&crate::io::CsvRow> = g.rows.iter().map(|&k| &t.rows[k]).collect();
            // Shared text fields must agree across the rows of one observable.
            let shared = |c: Option<usize>, field: &str| -> Result<Option<String>> {
                let mut v: Option<String> = None;
                for row in &rows {
                    if let Some(s) = opt_text(row, c) {
                        match &v {
                            Some(prev) if *prev != s => {
                                return Err(AnalysisError::parse(
                                    source,
                                    row.line,
                                    field,
                                    format!("`{s}` differs from `{prev}` given earlier for observable `{}`", g.name),
                                    "give one value per observable (or leave the later rows empty)",
                                ));
                            }
                            _ => v = Some(s),
                        }
                    }
                }
                Ok(v)
            };
            let kind = shared(ck, "kind")?;
            let unit = shared(cu, "unit")?;
            let x_unit = shared(cxu, "x_unit")?;
            let first = rows[0];
            let has_x = opt_text(first, cx).is_some();
            let has_label = opt_text(first, cl).is_some();
            if has_x && has_label {
                return Err(AnalysisError::parse(
                    source,
                    first.line,
                    "label",
                    "the row gives both `label` and `x`",
                    "a vector element has a `label`, a curve point an `x`; give one of them",
                ));
            }
            let mut values = Vec::new();
            let mut unc = Vec::new();
            let mut xs = Vec::new();
            let mut labels = Vec::new();
            for row in &rows {
                let row_x = opt_text(row, cx).is_some();
                let row_l = opt_text(row, cl).is_some();
                if row_x != has_x || row_l != has_label {
                    return Err(AnalysisError::parse(
                        source,
                        row.line,
                        if has_x || row_x { "x" } else { "label" },
                        format!("observable `{}` mixes rows with and without `x`/`label`", g.name),
                        "give every point of a curve an `x` and every vector element a `label`",
                    ));
                }
                values.push(t.number(row, cv)?);
                unc.push(t.optional_number(row, cs)?.unwrap_or(0.0));
                if has_x {
                    xs.push(t.optional_number(row, cx)?.unwrap_or(0.0));
                }
                if has_label {
                    labels.push(opt_text(row, cl).unwrap_or_default());
                }
            }
            let raw = RawObservableIn {
                name: g.name.clone(),
                kind,
                unit,
                x_unit,
                value: None,
                labels: None,
                values: None,
                x: None,
                y: None,
                uncertainty: Some(RawUncertainty::PerPoint(unc.clone())),
            };
            let raw = if has_x {
                RawObservableIn { x: Some(xs), y: Some(values), ..raw }
            } else if has_label {
                RawObservableIn { labels: Some(labels.into_iter().map(RawLabel::Text).collect()), values: Some(values), ..raw }
            } else {
                if rows.len() != 1 {
                    return Err(AnalysisError::parse(
                        source,
                        rows[1].line,
                        "observable",
                        format!("observable `{}` has {} rows but no `label` or `x`; a scalar has one row", g.name, rows.len()),
                        "label vector elements, give curve points an `x`, or rename the observable",
                    ));
                }
                RawObservableIn { value: Some(values[0]), uncertainty: Some(RawUncertainty::One(unc[0])), ..raw }
            };
            let o = Observable::try_from(raw)
                .map_err(|m| AnalysisError::parse(source, first.line, "observable", m, "correct the rows of this observable"))?;
            set.push(&g.experiment, o);
        }
        set.validate()?;
        Ok(set)
    }

    /// Reads a measurement file by extension: `.toml`, `.csv` or `.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        let name = path.display().to_string();
        let set = match ext(path).as_deref() {
            Some("toml") => Self::from_toml_str(&text, &name),
            Some("csv") => Self::from_csv_str(&text, &name),
            Some("json") => Self::from_json_str(&text, &name),
            _ => Err(AnalysisError::invalid(name.clone(), "unknown measurement file type", "use a .toml, .csv or .json file")),
        }?;
        // A file that holds nothing to compare with is a mistake (the wrong file, an
        // export that failed), not an empty comparison.
        if set.experiments.iter().all(|e| e.observables.is_empty()) {
            return Err(AnalysisError::invalid(
                name,
                "the file holds no observable",
                "give at least one [[experiment.observable]] (TOML, JSON) or one data row (CSV); see the measurement format in the dem_analysis::measurement docs",
            ));
        }
        Ok(set)
    }

    /// The set in the TOML format.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| AnalysisError::invalid("measurement set", e.to_string(), "check for non-finite values"))
    }

    /// The set in the JSON form.
    pub fn to_json_string(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| AnalysisError::invalid("measurement set", e.to_string(), "check for non-finite values"))
    }

    /// The set in the CSV format (one row per point, full precision).
    pub fn to_csv_string(&self) -> String {
        let mut out = String::from("experiment,observable,kind,unit,x_unit,label,x,value,uncertainty\n");
        for e in &self.experiments {
            for o in &e.observables {
                let head = format!(
                    "{},{},{},{},{}",
                    csv_field(&e.name),
                    csv_field(&o.name),
                    csv_field(&o.kind),
                    csv_field(o.unit.as_deref().unwrap_or("")),
                    csv_field(o.x_unit.as_deref().unwrap_or(""))
                );
                match &o.data {
                    ObservableData::Scalar { value, uncertainty } => {
                        out.push_str(&format!("{head},,,{value:?},{uncertainty:?}\n"));
                    }
                    ObservableData::Vector { labels, values, uncertainty } => {
                        for ((l, v), u) in labels.iter().zip(values).zip(uncertainty) {
                            out.push_str(&format!("{head},{},,{v:?},{u:?}\n", csv_field(l)));
                        }
                    }
                    ObservableData::Curve { x, y, uncertainty } => {
                        for ((a, b), u) in x.iter().zip(y).zip(uncertainty) {
                            out.push_str(&format!("{head},,{a:?},{b:?},{u:?}\n"));
                        }
                    }
                }
            }
        }
        out
    }

    /// Writes the set by extension: `.toml`, `.csv` or `.json`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = match ext(path).as_deref() {
            Some("toml") => self.to_toml_string()?,
            Some("csv") => self.to_csv_string(),
            Some("json") => self.to_json_string()?,
            _ => {
                return Err(AnalysisError::invalid(
                    path.display().to_string(),
                    "unknown measurement file type",
                    "use a .toml, .csv or .json file",
                ));
            }
        };
        crate::io::write_text(path, &text)
    }
}

fn ext(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase())
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = r#"
[[experiment]]
name = "cylinder_lift"
source = "Study Fig. 10"

[[experiment.observable]]
name = "stacking_angle"
kind = "stacking_angle"
unit = "deg"
value = 29.156
uncertainty = 1

[[experiment.observable]]
name = "per_slice"
kind = "stacking_angle"
unit = "deg"
labels = [0, 60, 120]
values = [28.0, 29.5, 30.0]
uncertainty = [1.0, 1.5, 1.0]

[[experiment]]
name = "crush"

[[experiment.observable]]
name = "load"
kind = "load_displacement"
unit = "N"
x_unit = "m"
x = [0.0, 0.001, 0.002]
y = [0.0, 40.0, 75.0]
uncertainty = 0.5
"#;

    #[test]
    fn toml_csv_json_round_trips_agree() {
        let set = MeasurementSet::from_toml_str(EXAMPLE, "ex.toml").unwrap();
        match &set.observable("cylinder_lift", "per_slice").unwrap().data {
            ObservableData::Vector { labels, .. } => assert_eq!(labels, &["0", "60", "120"]),
            d => panic!("wrong shape {d:?}"),
        }
        let toml_back = MeasurementSet::from_toml_str(&set.to_toml_string().unwrap(), "t").unwrap();
        assert_eq!(toml_back, set);
        let csv_back = MeasurementSet::from_csv_str(&set.to_csv_string(), "c").unwrap();
        assert_eq!(csv_back, set.clone().without_sources());
        let json_back = MeasurementSet::from_json_str(&set.to_json_string().unwrap(), "j").unwrap();
        assert_eq!(json_back, set);
    }

    impl MeasurementSet {
        fn without_sources(mut self) -> Self {
            for e in &mut self.experiments {
                e.source = None;
                e.description = None;
            }
            self
        }
    }

    #[test]
    fn toml_errors_name_line_and_field() {
        let bad = EXAMPLE.replace("x_unit = \"m\"", "x_units = \"m\"");
        let e = MeasurementSet::from_toml_str(&bad, "ex.toml").unwrap_err().to_string();
        assert!(e.contains("ex.toml: line") && e.contains("x_units"), "{e}");
        let bad = EXAMPLE.replace("uncertainty = [1.0, 1.5, 1.0]", "uncertainty = [1.0, 1.5]");
        let e = MeasurementSet::from_toml_str(&bad, "ex.toml").unwrap_err().to_string();
        assert!(e.contains("per_slice") && e.contains("2 entries for 3 points"), "{e}");
        let bad = EXAMPLE.replace("values = [28.0, 29.5, 30.0]", "values = []");
        let e = MeasurementSet::from_toml_str(&bad, "ex.toml").unwrap_err().to_string();
        assert!(e.contains("`values` is empty"), "{e}");
        let bad = EXAMPLE.replace("value = 29.156", "values = [1.0]\nvalue = 29.156");
        let e = MeasurementSet::from_toml_str(&bad, "ex.toml").unwrap_err().to_string();
        assert!(e.contains("exactly one of"), "{e}");
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let text = "experiment,observable,value,uncertainty\nA,s,1.0,0.1\nA,s,2.0,0.1\n";
        let e = MeasurementSet::from_csv_str(text, "m.csv").unwrap_err().to_string();
        assert!(e.contains("m.csv: line 3, column `observable`"), "{e}");
        let text = "experiment,observable,valu\nA,s,1.0\n";
        let e = MeasurementSet::from_csv_str(text, "m.csv").unwrap_err().to_string();
        assert!(e.contains("line 1, column `valu`") && e.contains("unknown column"), "{e}");
        let text = "experiment,observable,x,value\nA,c,0,1\nA,c,1\n";
        let e = MeasurementSet::from_csv_str(text, "m.csv").unwrap_err().to_string();
        assert!(e.contains("line 3, column `value`"), "{e}");
    }
}
