//! SVG plots (plotters): the stacking-angle slices with their fitted lines (like the
//! study's Fig. 10/11), a top view of the pile with the slice directions, comparison
//! overlays with uncertainty bands, residual plots, load-displacement curves with their
//! drops, and bond-break series.
//!
//! Every function returns the SVG text, so callers decide where it goes (the report
//! writes files; tests inspect the string). PNG output would need plotters' bitmap
//! backend, which the workspace does not enable.

use dem_core::Snapshot;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::breaks::BreakSeries;
use crate::compare::Comparison;
use crate::curve::{Curve, CurveAnalysis};
use crate::error::{AnalysisError, Result};
use crate::stacking::StackingResult;
use crate::stacking::silhouette::SilhouetteResult;

/// Most particles drawn in a top view; larger piles are thinned evenly to keep the SVG
/// small.
pub const TOP_VIEW_MAX_PARTICLES: usize = 4000;

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1.0) };
    (lo - pad, hi + pad)
}

fn height_colour(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    RGBColor((40.0 + 215.0 * t) as u8, 90, (255.0 * (1.0 - t)) as u8)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// One profile panel: points `(radius, height, in_fit)`, the fitted line over its window,
/// and the top level out to the top radius (dashed grey).
struct Panel<'a> {
    caption: String,
    points: Vec<(f64, f64, bool)>,
    fit: &'a crate::stacking::LineFit,
    window: [f64; 2],
    top_radius: f64,
    top_height_abs: f64,
    base: f64,
}

fn draw_panel(area: &Area<'_>, p: &Panel<'_>, what: &str) -> Result<()> {
    let (x0, x1) = range(p.points.iter().map(|q| q.0).chain([0.0]));
    let (y0, y1) = range(p.points.iter().map(|q| q.1).chain([p.base]));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.caption, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| AnalysisError::plot(what, e))?;
    chart
        .configure_mesh()
        .x_desc("radius [m]")
        .y_desc("height [m]")
        .x_labels(5)
        .y_labels(5)
        .draw()
        .map_err(|e| AnalysisError::plot(what, e))?;
    chart
        .draw_series(p.points.iter().map(|&(x, y, fit)| {
            let c = if fit { BLUE.filled() } else { RGBColor(170, 170, 170).filled() };
            Circle::new((x, y), 2, c)
        }))
        .map_err(|e| AnalysisError::plot(what, e))?;
    if p.top_radius > 0.0 {
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, p.top_height_abs), (p.top_radius, p.top_height_abs)],
                4,
                3,
                RGBColor(90, 90, 90).stroke_width(1),
            ))
            .map_err(|e| AnalysisError::plot(what, e))?;
    }
    let f = |x: f64| p.fit.intercept + p.fit.slope * x;
    chart
        .draw_series(LineSeries::new([(p.window[0], f(p.window[0])), (p.window[1], f(p.window[1]))], RED.stroke_width(2)))
        .map_err(|e| AnalysisError::plot(what, e))?;
    Ok(())
}

fn panels_svg(panels: &[Panel<'_>], what: &str) -> Result<String> {
    let n = panels.len().max(1);
    let cols = n.min(3);
    let rows = n.div_ceil(cols);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (360 * cols as u32, 280 * rows as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let areas = root.split_evenly((rows, cols));
        for (area, p) in areas.iter().zip(panels) {
            draw_panel(area, p, what)?;
        }
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// Each slice's contour (fitted points blue, others grey), fitted line (red) and top
/// level out to the top radius (dashed), one panel per slice, as the study's Fig. 10/11
/// show them.
pub fn stacking_profiles_svg(result: &StackingResult) -> Result<String> {
    let panels: Vec<Panel<'_>> = result
        .slices
        .iter()
        .map(|s| Panel {
            caption: format!("{} deg: {:.2} deg (R2 = {:.3})", s.azimuth_deg, s.angle_deg, s.fit.r_squared),
            points: s.contour.iter().map(|p| (p.radial, p.height, p.in_fit)).collect(),
            fit: &s.fit,
            window: s.window,
            top_radius: s.top_radius,
            top_height_abs: result.base_height + s.top_height,
            base: result.base_height,
        })
        .collect();
    panels_svg(&panels, "stacking profiles")
}

/// Each silhouette half-profile with its flank line, one panel per flank (left and right
/// of each view), as the study's Fig. 10 shows the photographs' outlines.
pub fn silhouette_profiles_svg(result: &SilhouetteResult) -> Result<String> {
    let panels: Vec<Panel<'_>> = result
        .lines
        .iter()
        .map(|l| Panel {
            caption: format!("{}: {:.2} deg (R2 = {:.3})", l.label(), l.angle_deg, l.fit.r_squared),
            points: l.profile.iter().map(|p| (p.radial, p.height, p.in_fit)).collect(),
            fit: &l.fit,
            window: l.window,
            top_radius: l.top_radius,
            top_height_abs: result.base_height + l.top_height,
            base: result.base_height,
        })
        .collect();
    panels_svg(&panels, "silhouette profiles")
}

/// A top view of the pile (particles coloured by height, blue low to red high) with the
/// slice directions drawn from the axis out to each slice's toe radius.
pub fn stacking_top_view_svg(pile: &Snapshot, result: &StackingResult) -> Result<String> {
    let stride = pile.position.len().div_ceil(TOP_VIEW_MAX_PARTICLES).max(1);
    let points: Vec<[f64; 3]> = pile.position.iter().step_by(stride).copied().collect();
    stacking_top_view_points_svg(&points, result, None)
}

/// The top view from particle centres `points` (drawn as given; thin them beforehand):
/// slice directions out to each slice's toe radius (black, labelled with the angle), each
/// slice's top radius (a black dot), and, with a silhouette result, the directions its
/// flank lines face out to their toe radii (dashed green, labelled).
pub fn stacking_top_view_points_svg(points: &[[f64; 3]], result: &StackingResult, silhouette: Option<&SilhouetteResult>) -> Result<String> {
    let what = "stacking top view";
    let [ax, ay] = result.axis;
    let reach = result.slices.iter().map(|s| s.toe_radius).chain(silhouette.iter().flat_map(|v| v.lines.iter().map(|l| l.toe_radius)));
    let ends: Vec<[f64; 2]> =
        reach.map(|r| [ax + r, ay + r]).chain(result.slices.iter().map(|s| [ax - s.toe_radius, ay - s.toe_radius])).collect();
    let (xa, xb) = range(points.iter().map(|p| p[0]).chain(ends.iter().map(|e| e[0])));
    let (ya, yb) = range(points.iter().map(|p| p[1]).chain(ends.iter().map(|e| e[1])));
    // Square axes so angles look right.
    let half = 0.5 * (xb - xa).max(yb - ya);
    let (cx, cy) = (0.5 * (xa + xb), 0.5 * (ya + yb));
    let (zlo, zhi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[2]), b.max(p[2])));
    let span = (zhi - zlo).max(f64::MIN_POSITIVE);
    let caption = match silhouette {
        Some(v) => format!("top view: slices {:.2} deg, silhouettes {:.2} deg", result.mean_deg, v.mean_deg),
        None => format!("top view: mean {:.2} deg, std {:.2} deg", result.mean_deg, result.std_deg),
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (620, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart.configure_mesh().x_desc("x [m]").y_desc("y [m]").draw().map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .draw_series(points.iter().map(|p| Circle::new((p[0], p[1]), 2, height_colour((p[2] - zlo) / span).filled())))
            .map_err(|e| AnalysisError::plot(what, e))?;
        for s in &result.slices {
            let [ux, uy] = crate::stacking::slices::direction(s.azimuth_deg);
            let end = (ax + ux * s.toe_radius, ay + uy * s.toe_radius);
            chart.draw_series(LineSeries::new([(ax, ay), end], BLACK.stroke_width(2))).map_err(|e| AnalysisError::plot(what, e))?;
            chart
                .draw_series(std::iter::once(Circle::new((ax + ux * s.top_radius, ay + uy * s.top_radius), 4, BLACK.filled())))
                .map_err(|e| AnalysisError::plot(what, e))?;
            chart
                .draw_series(std::iter::once(Text::new(format!("{} deg: {:.1}", s.azimuth_deg, s.angle_deg), end, ("sans-serif", 13))))
                .map_err(|e| AnalysisError::plot(what, e))?;
        }
        if let Some(v) = silhouette {
            let green = RGBColor(0, 140, 60);
            for l in &v.lines {
                let [ux, uy] = crate::stacking::slices::direction(l.facing_deg);
                let end = (ax + ux * l.toe_radius, ay + uy * l.toe_radius);
                chart
                    .draw_series(DashedLineSeries::new([(ax, ay), end], 6, 4, green.stroke_width(2)))
                    .map_err(|e| AnalysisError::plot(what, e))?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{}: {:.1}", l.label(), l.angle_deg),
                        end,
                        ("sans-serif", 11).into_font().color(&green),
                    )))
                    .map_err(|e| AnalysisError::plot(what, e))?;
            }
        }
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// Positions along the horizontal axis of a comparison plot: curve abscissae, numeric
/// vector labels, or the point index.
fn positions(c: &Comparison) -> Vec<f64> {
    let numeric: Option<Vec<f64>> = c.points.iter().map(|p| p.x.or_else(|| p.label.trim().parse::<f64>().ok())).collect();
    numeric.unwrap_or_else(|| (0..c.points.len()).map(|i| i as f64).collect())
}

fn x_desc(c: &Comparison) -> String {
    match (&c.x_unit, c.shape.as_str()) {
        (Some(u), _) => format!("x [{u}]"),
        (None, "vector") => "element".into(),
        _ => "x".into(),
    }
}

fn band(xs: &[f64], lo: &[f64], hi: &[f64]) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = xs.iter().copied().zip(hi.iter().copied()).collect();
    pts.extend(xs.iter().copied().zip(lo.iter().copied()).rev());
    pts
}

/// Measured (black, with its uncertainty band in grey) against simulated (red, with its
/// band in light red); for vectors the bands become error bars.
pub fn comparison_overlay_svg(c: &Comparison) -> Result<String> {
    let what = "comparison overlay";
    let xs = positions(c);
    let m: Vec<f64> = c.points.iter().map(|p| p.measured).collect();
    let s: Vec<f64> = c.points.iter().map(|p| p.simulated).collect();
    let um: Vec<f64> = c.points.iter().map(|p| p.measured_uncertainty).collect();
    let us: Vec<f64> = c.points.iter().map(|p| p.simulated_uncertainty).collect();
    let (x0, x1) = range(xs.iter().copied());
    let (y0, y1) = range(m.iter().zip(&um).flat_map(|(v, u)| [v - u, v + u]).chain(s.iter().zip(&us).flat_map(|(v, u)| [v - u, v + u])));
    let curve = c.shape == "curve";
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{} / {}: measured vs simulated", c.experiment, c.observable), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .configure_mesh()
            .x_desc(x_desc(c))
            .y_desc(c.unit.clone().unwrap_or_default())
            .draw()
            .map_err(|e| AnalysisError::plot(what, e))?;
        let grey = RGBColor(190, 190, 190);
        let pink = RGBColor(250, 180, 180);
        if curve {
            let mlo: Vec<f64> = m.iter().zip(&um).map(|(v, u)| v - u).collect();
            let mhi: Vec<f64> = m.iter().zip(&um).map(|(v, u)| v + u).collect();
            let slo: Vec<f64> = s.iter().zip(&us).map(|(v, u)| v - u).collect();
            let shi: Vec<f64> = s.iter().zip(&us).map(|(v, u)| v + u).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band(&xs, &mlo, &mhi), grey.mix(0.5).filled())))
                .map_err(|e| AnalysisError::plot(what, e))?;
            chart
                .draw_series(std::iter::once(Polygon::new(band(&xs, &slo, &shi), pink.mix(0.5).filled())))
                .map_err(|e| AnalysisError::plot(what, e))?;
            chart
                .draw_series(LineSeries::new(xs.iter().copied().zip(m.iter().copied()), BLACK.stroke_width(2)))
                .map_err(|e| AnalysisError::plot(what, e))?
                .label("measured")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
            chart
                .draw_series(LineSeries::new(xs.iter().copied().zip(s.iter().copied()), RED.stroke_width(2)))
                .map_err(|e| AnalysisError::plot(what, e))?
                .label("simulated")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
        } else {
            let bars = |vals: &[f64], unc: &[f64], colour: RGBColor| -> Vec<PathElement<(f64, f64)>> {
                xs.iter()
                    .zip(vals.iter().zip(unc))
                    .map(|(&x, (&v, &u))| PathElement::new([(x, v - u), (x, v + u)], colour.stroke_width(2)))
                    .collect()
            };
            chart.draw_series(bars(&m, &um, grey)).map_err(|e| AnalysisError::plot(what, e))?;
            chart.draw_series(bars(&s, &us, pink)).map_err(|e| AnalysisError::plot(what, e))?;
            chart
                .draw_series(xs.iter().zip(&m).map(|(&x, &v)| Circle::new((x, v), 4, BLACK.filled())))
                .map_err(|e| AnalysisError::plot(what, e))?
                .label("measured")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
            chart
                .draw_series(xs.iter().zip(&s).map(|(&x, &v)| TriangleMarker::new((x, v), 5, RED.filled())))
                .map_err(|e| AnalysisError::plot(what, e))?
                .label("simulated")
                .legend(|(x, y)| TriangleMarker::new((x + 10, y), 5, RED.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| AnalysisError::plot(what, e))?;
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// The whitened residual `(measured - simulated) / sigma` (or the plain residual when no
/// uncertainty is known) with the failure threshold and the failing regions shaded.
pub fn comparison_residual_svg(c: &Comparison, threshold_sigma: f64) -> Result<String> {
    let what = "comparison residual";
    let xs = positions(c);
    let whitened: Option<Vec<f64>> = c.points.iter().map(|p| p.whitened_residual).collect();
    let (r, label, limit) = match &whitened {
        Some(w) => (w.clone(), "(measured - simulated) / sigma".to_string(), Some(threshold_sigma)),
        None => (
            c.points.iter().map(|p| p.measured - p.simulated).collect(),
            format!("measured - simulated [{}]", c.unit.clone().unwrap_or_default()),
            None,
        ),
    };
    let (x0, x1) = range(xs.iter().copied());
    let (y0, y1) = range(r.iter().copied().chain(limit.map(|l| [l, -l]).into_iter().flatten()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{} / {}: residual", c.experiment, c.observable), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart.configure_mesh().x_desc(x_desc(c)).y_desc(label).draw().map_err(|e| AnalysisError::plot(what, e))?;
        for reg in &c.failure.regions {
            let (a, b) = (xs[reg.start_index], xs[reg.end_index]);
            let w = if b > a { 0.0 } else { 0.01 * (x1 - x0) };
            chart
                .draw_series(std::iter::once(Rectangle::new([(a - w, y0), (b + w, y1)], RGBColor(255, 220, 120).mix(0.6).filled())))
                .map_err(|e| AnalysisError::plot(what, e))?;
        }
        chart.draw_series(LineSeries::new([(x0, 0.0), (x1, 0.0)], BLACK)).map_err(|e| AnalysisError::plot(what, e))?;
        if let Some(l) = limit {
            for y in [l, -l] {
                chart.draw_series(LineSeries::new([(x0, y), (x1, y)], RED.stroke_width(1))).map_err(|e| AnalysisError::plot(what, e))?;
            }
        }
        if c.shape == "curve" {
            chart
                .draw_series(LineSeries::new(xs.iter().copied().zip(r.iter().copied()), BLUE))
                .map_err(|e| AnalysisError::plot(what, e))?;
        }
        chart
            .draw_series(xs.iter().zip(&r).map(|(&x, &v)| Circle::new((x, v), 3, BLUE.filled())))
            .map_err(|e| AnalysisError::plot(what, e))?;
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// A load-displacement curve with its peak, its initial-stiffness line and its sharp
/// drops marked.
pub fn load_displacement_svg(curve: &Curve, analysis: &CurveAnalysis) -> Result<String> {
    let what = "load-displacement";
    let (x0, x1) = range(curve.x.iter().copied());
    let (y0, y1) = range(curve.y.iter().copied().chain([0.0]));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "peak {:.4} N, stiffness {:.4e} N/m, {} drop(s), work {:.4e} J",
                    analysis.peak.y,
                    analysis.initial_stiffness.slope,
                    analysis.drops.len(),
                    analysis.work
                ),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart.configure_mesh().x_desc("displacement [m]").y_desc("load [N]").draw().map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .draw_series(LineSeries::new(curve.x.iter().copied().zip(curve.y.iter().copied()), BLACK.stroke_width(2)))
            .map_err(|e| AnalysisError::plot(what, e))?;
        let k = analysis.initial_stiffness;
        let xe = if k.slope > 0.0 { ((analysis.peak.y - k.intercept) / k.slope).min(x1) } else { x1 };
        chart
            .draw_series(LineSeries::new(
                [(x0.max(0.0), k.intercept + k.slope * x0.max(0.0)), (xe, k.intercept + k.slope * xe)],
                BLUE.stroke_width(1),
            ))
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .draw_series(analysis.drops.iter().map(|d| PathElement::new([(d.x_start, d.y_start), (d.x_end, d.y_end)], RED.stroke_width(3))))
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .draw_series(std::iter::once(Circle::new((analysis.peak.x, analysis.peak.y), 5, RED.filled())))
            .map_err(|e| AnalysisError::plot(what, e))?;
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// Cumulative bond breaks per group over time, one line per group.
pub fn breaks_svg(series: &BreakSeries) -> Result<String> {
    breaks_svg_over(series, "time [s]")
}

/// Cumulative bond breaks per group over `series.time` read as the quantity `x_label`
/// (a crush test's platen displacement, say), one line per group.
pub fn breaks_svg_over(series: &BreakSeries, x_label: &str) -> Result<String> {
    let what = "bond breaks";
    let (x0, x1) = range(series.time.iter().copied());
    let ymax = series.counts.values().flat_map(|v| v.iter().copied()).max().unwrap_or(0) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("bond breaks per group", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..(ymax * 1.05).max(1.0))
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart.configure_mesh().x_desc(x_label).y_desc("broken bonds").draw().map_err(|e| AnalysisError::plot(what, e))?;
        for (i, (group, counts)) in series.counts.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(series.time.iter().copied().zip(counts.iter().map(|&c| c as f64)), colour.stroke_width(2)))
                .map_err(|e| AnalysisError::plot(what, e))?
                .label(group.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| AnalysisError::plot(what, e))?;
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}
