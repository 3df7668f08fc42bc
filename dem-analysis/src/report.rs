//! The comparison report: Markdown for people (tables, findings, SVG plots) and the same
//! content as JSON for scripts.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::compare::{Comparison, ComparisonReport};
use crate::error::{AnalysisError, Result};

/// Points listed per observable in the Markdown tables; longer curves are summarised
/// (the JSON has every point).
pub const MARKDOWN_MAX_POINTS: usize = 30;

/// The files [`ComparisonReport::write`] produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportFiles {
    /// The Markdown report.
    pub markdown: PathBuf,
    /// The JSON report.
    pub json: PathBuf,
    /// The SVG plots (overlay and residual per vector or curve observable).
    pub plots: Vec<PathBuf>,
}

/// Plot file names per comparison, relative to the report (for the Markdown links).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotLinks {
    /// `(overlay, residual)` per comparison, in report order; `None` for scalars.
    pub per_comparison: Vec<Option<(String, String)>>,
}

/// `v` rounded to `digits` significant digits (at least 1), in plain notation from 1e-3
/// to 1e6 and in scientific notation outside: for report numbers that say no more than
/// they mean (a bed height of 12.3 mm, a time step of 2.00e-6 s).
///
/// ```
/// use dem_analysis::report::sig;
/// assert_eq!(sig(12.3456, 3), "12.3");
/// assert_eq!(sig(0.59312, 2), "0.59");
/// assert_eq!(sig(2.0000000000000002e-6, 3), "2.00e-6");
/// assert_eq!(sig(1234567.0, 3), "1.23e6");
/// assert_eq!(sig(0.0, 3), "0");
/// ```
pub fn sig(v: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let exponent = v.abs().log10().floor() as i32;
    if !(-3..6).contains(&exponent) {
        return format!("{v:.*e}", digits - 1);
    }
    // Round first: 9.996 to 3 digits is 10.0, whose exponent is one more.
    let scale = 10f64.powi(digits as i32 - 1 - exponent);
    let rounded = (v * scale).round() / scale;
    let exponent = if rounded == 0.0 { exponent } else { rounded.abs().log10().floor() as i32 };
    let decimals = (digits as i32 - 1 - exponent).max(0) as usize;
    format!("{rounded:.decimals$}")
}

fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e5 || v.abs() < 1e-3 {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$}")).unwrap_or_else(|| "-".into())
}

fn verdict(c: &Comparison) -> &'static str {
    let f = &c.failure;
    if f.consistent {
        "consistent"
    } else if !f.regions.is_empty() {
        "fails in regions"
    } else if f.shift.significant {
        "shifted"
    } else {
        "structured"
    }
}

fn safe(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

impl ComparisonReport {
    /// The report in Markdown: an overview table (one row per observable, relative error
    /// of the mean as in the study's Table 3), then per observable its points, findings
    /// and, when `plots` is given, links to its overlay and residual plots.
    pub fn to_markdown(&self, title: &str, plots: Option<&PlotLinks>) -> String {
        let mut md = format!("# {title}\n\n");
        let o = &self.overall;
        md.push_str(&format!(
            "{} observable(s), {} point(s) compared; overall chi2/dof = {}; {} observable(s) with findings.\n\n",
            self.comparisons.len(),
            o.points,
            opt(o.chi2_per_dof, 3),
            o.observables_failing
        ));
        md.push_str(
            "Error = simulated - measured; relative error = 100 |error| / |measured| (of the means for vectors and curves); \
             chi2 uses sigma^2 = sigma_measured^2 + sigma_simulated^2.\n\n",
        );
        md.push_str(
            "| experiment | observable | kind | points | measured | simulated | error | relative error (%) | chi2/dof | verdict |\n",
        );
        md.push_str("|---|---|---|---:|---:|---:|---:|---:|---:|---|\n");
        for c in &self.comparisons {
            let s = &c.summary;
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                c.experiment,
                c.observable,
                c.kind,
                s.points,
                num(s.mean_measured),
                num(s.mean_simulated),
                num(s.mean_simulated - s.mean_measured),
                opt(s.relative_error_of_mean_pct, 3),
                opt(s.chi2_per_dof, 3),
                verdict(c)
            ));
        }
        if !self.unmatched_measured.is_empty() {
            md.push_str(&format!("\nMeasured but not simulated: {}.\n", self.unmatched_measured.join(", ")));
        }
        if !self.unmatched_simulated.is_empty() {
            md.push_str(&format!("\nSimulated but not measured: {}.\n", self.unmatched_simulated.join(", ")));
        }
        for (k, c) in self.comparisons.iter().enumerate() {
            let unit = c.unit.as_deref().map(|u| format!(" [{u}]")).unwrap_or_default();
            let u = c.unit.as_deref().map(|u| format!(" {u}")).unwrap_or_default();
            md.push_str(&format!("\n## {} / {}\n\n", c.experiment, c.observable));
            let s = &c.summary;
            md.push_str(&format!(
                "Kind `{}`, {} ({} point(s){}). RMSE {}{u}, mean error {}{u}, largest |error| {}{u} at `{}`, mean relative error {} %, chi2/dof {}.\n\n",
                c.kind,
                c.shape,
                s.points,
                if c.dropped_points > 0 {
                    format!(", {} measured point(s) outside the simulated range left out", c.dropped_points)
                } else {
                    String::new()
                },
                num(s.rmse),
                num(s.mean_error),
                num(s.max_abs_error),
                s.max_abs_error_at,
                opt(s.mean_abs_relative_error_pct, 3),
                opt(s.chi2_per_dof, 3)
            ));
            md.push_str("Findings:\n\n");
            for f in &c.failure.findings {
                md.push_str(&format!("- {f}\n"));
            }
            md.push('\n');
            if c.points.len() <= MARKDOWN_MAX_POINTS {
                md.push_str(&format!(
                    "| point | measured{unit} | simulated{unit} | error | relative error (%) | (meas - sim) / sigma | fails |\n"
                ));
                md.push_str("|---|---:|---:|---:|---:|---:|---|\n");
                for p in &c.points {
                    md.push_str(&format!(
                        "| {} | {} ± {} | {} ± {} | {} | {} | {} | {} |\n",
                        p.label,
                        num(p.measured),
                        num(p.measured_uncertainty),
                        num(p.simulated),
                        num(p.simulated_uncertainty),
                        num(p.error),
                        opt(p.relative_error_pct, 3),
                        opt(p.whitened_residual, 2),
                        if p.fails { "yes" } else { "" }
                    ));
                }
                md.push('\n');
            } else {
                md.push_str(&format!("{} points; the JSON report lists each one.\n\n", c.points.len()));
            }
            if let Some(Some((overlay, residual))) = plots.and_then(|p| p.per_comparison.get(k)) {
                md.push_str(&format!("![{0} overlay]({1})\n\n![{0} residual]({2})\n", c.observable, overlay, residual));
            }
        }
        md
    }

    /// The whole report as pretty JSON (every point, every test figure).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| AnalysisError::invalid("comparison report", e.to_string(), "report non-finite values as null"))
    }

    /// Writes `<stem>.md`, `<stem>.json` and, per vector or curve observable,
    /// `<stem>-<experiment>-<observable>-overlay.svg` and `...-residual.svg` into `dir`
    /// (created when missing).
    pub fn write(&self, dir: &Path, stem: &str, title: &str) -> Result<ReportFiles> {
        std::fs::create_dir_all(dir).map_err(|e| AnalysisError::io(dir, e))?;
        let mut links = PlotLinks::default();
        let mut plots = Vec::new();
        for c in &self.comparisons {
            if c.shape == "scalar" {
                links.per_comparison.push(None);
                continue;
            }
            let base = format!("{}-{}-{}", safe(stem), safe(&c.experiment), safe(&c.observable));
            let overlay = format!("{base}-overlay.svg");
            let residual = format!("{base}-residual.svg");
            let po = dir.join(&overlay);
            let pr = dir.join(&residual);
            crate::io::write_text(&po, &crate::plot::comparison_overlay_svg(c)?)?;
            crate::io::write_text(&pr, &crate::plot::comparison_residual_svg(c, self.options.threshold_sigma)?)?;
            plots.push(po);
            plots.push(pr);
            links.per_comparison.push(Some((overlay, residual)));
        }
        let markdown = dir.join(format!("{stem}.md"));
        crate::io::write_text(&markdown, &self.to_markdown(title, Some(&links)))?;
        let json = dir.join(format!("{stem}.json"));
        crate::io::write_text(&json, &self.to_json()?)?;
        Ok(ReportFiles { markdown, json, plots })
    }
}
