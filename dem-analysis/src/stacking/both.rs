//! Both estimators on one pile, side by side: the slices (the study's simulated side) and
//! the silhouettes (its photographs), with the table rows, the summary line and the
//! report files (CSV, JSON, SVG) a command-line tool prints and writes.
//!
//! ```no_run
//! use dem_analysis::stacking::{AngleConfig, measure_both, write_report};
//! let pile = dem_analysis::io::read_particles(std::path::Path::new("pile.csv"))?;
//! let both = measure_both(&pile, &AngleConfig::default())?;
//! println!("{}", both.mean_line()); // "mean: 29.156 deg"
//! print!("{}", dem_analysis::stacking::both::format_table(&both));
//! let files = write_report(std::path::Path::new("out"), &both)?;
//! # Ok::<(), dem_analysis::AnalysisError>(())
//! ```

use std::path::{Path, PathBuf};

use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

use super::silhouette::{self, SilhouetteConfig, SilhouetteResult};
use super::{StackingConfig, StackingResult};
use crate::error::{AnalysisError, Result};
use crate::pile::Pile;

/// The configuration of both estimators (TOML/JSON: `[slices]` and `[silhouette]` tables,
/// each optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AngleConfig {
    /// The radial-slice estimator.
    pub slices: StackingConfig,
    /// The silhouette estimator.
    pub silhouette: SilhouetteConfig,
}

/// Both measurements of one pile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BothResult {
    /// The radial-slice measurement (six slices by default).
    pub slices: StackingResult,
    /// The silhouette measurement (three views, six flank lines by default).
    pub silhouette: SilhouetteResult,
    /// An evenly thinned sample of particle centres (at most
    /// [`crate::plot::TOP_VIEW_MAX_PARTICLES`]) for the top view; not serialised.
    #[serde(skip)]
    pub top_view: Vec<[f64; 3]>,
}

/// Measures the pile by slices and by silhouettes.
pub fn measure_both(snapshot: &Snapshot, config: &AngleConfig) -> Result<BothResult> {
    let pile = Pile::from_snapshot(snapshot)?;
    let slices = super::measure_pile(&pile, &config.slices)?;
    let silhouette = silhouette::measure_pile(&pile, &config.silhouette)?;
    let stride = pile.len().div_ceil(crate::plot::TOP_VIEW_MAX_PARTICLES).max(1);
    let top_view = pile.position.iter().step_by(stride).copied().collect();
    Ok(BothResult { slices, silhouette, top_view })
}

/// [`measure_both`] on a particle file (CSV or VTK frame, see [`crate::io::read_particles`]).
pub fn measure_both_file(path: &Path, config: &AngleConfig) -> Result<BothResult> {
    measure_both(&crate::io::read_particles(path)?, config)
}

impl BothResult {
    /// `mean: X deg`, X the mean of the slice angles (the study's stacking angle of a
    /// simulated pile), three decimals.
    pub fn mean_line(&self) -> String {
        format!("mean: {:.3} deg", self.slices.mean_deg)
    }

    /// The summary printed under the table: the slice mean (`mean: X deg`), the silhouette
    /// mean, and the top of the pile by each.
    pub fn summary_lines(&self) -> Vec<String> {
        let (s, v) = (&self.slices, &self.silhouette);
        vec![
            self.mean_line(),
            format!("std: {:.3} deg over {} slices", s.std_deg, s.slices.len()),
            format!("silhouette mean: {:.3} deg (std {:.3} deg over {} flank lines)", v.mean_deg, v.std_deg, v.lines.len()),
            format!(
                "top: radius {:.2} mm, height {:.2} mm (slices); radius {:.2} mm, height {:.2} mm (silhouettes)",
                1e3 * s.top_radius,
                1e3 * s.top_height,
                1e3 * v.top_radius,
                1e3 * v.top_height
            ),
            format!(
                "axis: ({:.2}, {:.2}) mm ({}), base at {:.2} mm",
                1e3 * s.axis[0],
                1e3 * s.axis[1],
                if s.axis_found { "found" } else { "given" },
                1e3 * s.base_height
            ),
        ]
    }
}

/// One row of the side-by-side table: the k-th slice next to the k-th silhouette line,
/// then a final `mean` row. Lengths in metres, heights above the base; `None` where one
/// estimator has fewer entries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngleTableRow {
    /// `1`, `2`, ... or `mean`.
    pub row: String,
    /// `0 deg` and the like.
    pub slice: Option<String>,
    /// Slice angle \[degrees\] (for `mean`: the mean).
    pub slice_angle_deg: Option<f64>,
    /// Slice top radius \[m\].
    pub slice_top_radius: Option<f64>,
    /// Slice top height above the base \[m\].
    pub slice_top_height: Option<f64>,
    /// `view 0 deg left` and the like.
    pub silhouette: Option<String>,
    /// Silhouette flank angle \[degrees\].
    pub silhouette_angle_deg: Option<f64>,
    /// Silhouette top radius \[m\].
    pub silhouette_top_radius: Option<f64>,
    /// Silhouette top height above the base \[m\].
    pub silhouette_top_height: Option<f64>,
}

/// The column names of [`AngleTableRow::cells`] and of the report CSV.
pub const TABLE_HEADER: [&str; 9] = [
    "row",
    "slice",
    "slice_angle_deg",
    "slice_top_radius_m",
    "slice_top_height_m",
    "silhouette",
    "silhouette_angle_deg",
    "silhouette_top_radius_m",
    "silhouette_top_height_m",
];

impl AngleTableRow {
    /// The row as text cells in [`TABLE_HEADER`] order (full precision; empty for `None`).
    pub fn cells(&self) -> Vec<String> {
        let t = |v: &Option<String>| v.clone().unwrap_or_default();
        let f = |v: Option<f64>| v.map(|v| format!("{v:?}")).unwrap_or_default();
        vec![
            self.row.clone(),
            t(&self.slice),
            f(self.slice_angle_deg),
            f(self.slice_top_radius),
            f(self.slice_top_height),
            t(&self.silhouette),
            f(self.silhouette_angle_deg),
            f(self.silhouette_top_radius),
            f(self.silhouette_top_height),
        ]
    }
}

/// The table rows: one per slice / flank line, side by side, then the `mean` row.
pub fn table_rows(result: &BothResult) -> Vec<AngleTableRow> {
    let (s, v) = (&result.slices, &result.silhouette);
    let n = s.slices.len().max(v.lines.len());
    let mut rows: Vec<AngleTableRow> = (0..n)
        .map(|k| {
            let a = s.slices.get(k);
            let b = v.lines.get(k);
            AngleTableRow {
                row: (k + 1).to_string(),
                slice: a.map(|a| format!("{} deg", crate::measurement::format_label(a.azimuth_deg))),
                slice_angle_deg: a.map(|a| a.angle_deg),
                slice_top_radius: a.map(|a| a.top_radius),
                slice_top_height: a.map(|a| a.top_height),
                silhouette: b.map(|b| b.label()),
                silhouette_angle_deg: b.map(|b| b.angle_deg),
                silhouette_top_radius: b.map(|b| b.top_radius),
                silhouette_top_height: b.map(|b| b.top_height),
            }
        })
        .collect();
    rows.push(AngleTableRow {
        row: "mean".into(),
        slice: Some(format!("{} slices", s.slices.len())),
        slice_angle_deg: Some(s.mean_deg),
        slice_top_radius: Some(s.top_radius),
        slice_top_height: Some(s.top_height),
        silhouette: Some(format!("{} lines", v.lines.len())),
        silhouette_angle_deg: Some(v.mean_deg),
        silhouette_top_radius: Some(v.top_radius),
        silhouette_top_height: Some(v.top_height),
    });
    rows
}

/// The table as aligned text for a terminal (angles in degrees to 0.01, tops in mm),
/// followed by the [`BothResult::summary_lines`].
pub fn format_table(result: &BothResult) -> String {
    let mut out = format!(
        "{:<5} {:<10} {:>9} {:>9} {:>9}   {:<20} {:>9} {:>9} {:>9}\n",
        "", "slice", "angle", "top r", "top h", "silhouette", "angle", "top r", "top h"
    );
    out.push_str(&format!(
        "{:<5} {:<10} {:>9} {:>9} {:>9}   {:<20} {:>9} {:>9} {:>9}\n",
        "", "", "[deg]", "[mm]", "[mm]", "", "[deg]", "[mm]", "[mm]"
    ));
    let a = |v: Option<f64>| v.map(|v| format!("{v:.2}")).unwrap_or_default();
    let mm = |v: Option<f64>| v.map(|v| format!("{:.2}", 1e3 * v)).unwrap_or_default();
    for r in table_rows(result) {
        out.push_str(&format!(
            "{:<5} {:<10} {:>9} {:>9} {:>9}   {:<20} {:>9} {:>9} {:>9}\n",
            r.row,
            r.slice.clone().unwrap_or_default(),
            a(r.slice_angle_deg),
            mm(r.slice_top_radius),
            mm(r.slice_top_height),
            r.silhouette.clone().unwrap_or_default(),
            a(r.silhouette_angle_deg),
            mm(r.silhouette_top_radius),
            mm(r.silhouette_top_height),
        ));
    }
    for l in result.summary_lines() {
        out.push_str(&l);
        out.push('\n');
    }
    out
}

/// The table as CSV text ([`TABLE_HEADER`], full precision).
pub fn table_csv(result: &BothResult) -> String {
    let mut out = TABLE_HEADER.join(",");
    out.push('\n');
    for r in table_rows(result) {
        out.push_str(&r.cells().join(","));
        out.push('\n');
    }
    out
}

/// Writes into `dir` (created if missing): `stacking_angle.csv` (the table),
/// `stacking_angle.json` (the whole result), `stacking_slices.svg` (every slice's
/// contour and line), `stacking_silhouettes.svg` (every view's outline and its two
/// lines) and `stacking_top_view.svg`. Returns the paths in that order.
pub fn write_report(dir: &Path, result: &BothResult) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| AnalysisError::io(dir, e))?;
    let json = serde_json::to_string_pretty(result)
        .map_err(|e| AnalysisError::invalid("stacking result", format!("cannot be written as JSON: {e}"), "report this as a bug"))?;
    let files = [
        ("stacking_angle.csv", table_csv(result)),
        ("stacking_angle.json", json),
        ("stacking_slices.svg", crate::plot::stacking_profiles_svg(&result.slices)?),
        ("stacking_silhouettes.svg", crate::plot::silhouette_profiles_svg(&result.silhouette)?),
        ("stacking_top_view.svg", crate::plot::stacking_top_view_points_svg(&result.top_view, &result.slices, Some(&result.silhouette))?),
    ];
    let mut out = Vec::new();
    for (name, text) in files {
        let p = dir.join(name);
        crate::io::write_text(&p, &text)?;
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stacking::FlankWindow;

    #[test]
    fn config_reads_from_toml_old_windows_included() {
        let c: AngleConfig =
            toml::from_str("[slices]\nflank = { by = \"radius\", inner = 0.2, outer = 0.8 }\n[silhouette]\nviews_deg = [0, 90]\n").unwrap();
        assert_eq!(c.slices.flank, FlankWindow::Radius { inner: 0.2, outer: 0.8 });
        assert_eq!(c.silhouette.views_deg, vec![0.0, 90.0]);
        let c: AngleConfig = toml::from_str("[slices.flank]\nby = \"detect\"\nedge_margin = 0.001\n").unwrap();
        assert_eq!(c.slices.flank, FlankWindow::Detect { edge_margin: Some(0.001) });
        let d: AngleConfig = toml::from_str("").unwrap();
        assert_eq!(d, AngleConfig::default());
        assert_eq!(d.slices.flank, FlankWindow::Detect { edge_margin: None });
        assert!(toml::from_str::<AngleConfig>("[slices]\nflank_window = 1\n").is_err());
    }
}
