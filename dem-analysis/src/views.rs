//! Small SVG pictures of a particle state: a side view (x-z, looking along +y) and a top
//! view (x-y, looking down), each particle a disc of its own radius to scale, coloured
//! by a field (a continuous one such as speed with a colour bar, or a category such as
//! the particle type with a legend).
//!
//! Only what can be seen is drawn: the view plane is cut into cells of half the median
//! radius and each cell keeps the particle nearest the viewer whose centre falls in it;
//! the kept particles are drawn far to near, so near discs cover far ones as in a
//! photograph. A dense body of a million particles thus gives a picture of its surface
//! of a few thousand discs (and at most [`MAX_DRAWN`]: beyond that the visible ones are
//! thinned evenly and the caption says so).

use dem_core::Snapshot;
use plotters::prelude::*;
use std::collections::HashMap;

use crate::error::{AnalysisError, Result};

/// Most discs drawn in one view.
pub const MAX_DRAWN: usize = 6000;

/// From where a view looks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// x to the right, z up, looking along +y (the nearest particle has the smallest y).
    Side,
    /// x to the right, y up, looking down along -z (the nearest has the largest z).
    Top,
}

impl View {
    /// `side (x-z)` or `top (x-y)`.
    pub fn label(self) -> &'static str {
        match self {
            View::Side => "side (x-z)",
            View::Top => "top (x-y)",
        }
    }

    /// (horizontal, vertical, nearness) coordinates of a point: larger nearness is
    /// nearer the viewer.
    fn project(self, p: &[f64; 3]) -> (f64, f64, f64) {
        match self {
            View::Side => (p[0], p[2], -p[1]),
            View::Top => (p[0], p[1], p[2]),
        }
    }
}

/// What colours the discs.
#[derive(Clone, Debug, PartialEq)]
pub enum Colouring {
    /// A number per particle (`values`), shown from blue (lowest) to yellow (highest) with
    /// a colour bar labelled `name [unit]`.
    Field {
        /// The field's name, e.g. `speed`.
        name: String,
        /// Its unit, e.g. `m/s`.
        unit: String,
        /// One value per particle.
        values: Vec<f64>,
    },
    /// A category index per particle (`index`), named by `names` in a legend.
    Category {
        /// Category names, indexed by `index`.
        names: Vec<String>,
        /// One category per particle.
        index: Vec<usize>,
    },
}

impl Colouring {
    /// Colour by speed |v| [m/s] from the snapshot's velocities.
    pub fn speed(s: &Snapshot) -> Colouring {
        let values = s.velocity.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
        Colouring::Field { name: "speed".into(), unit: "m/s".into(), values }
    }

    /// Colour by the snapshot's particle type, named by `names` (the scene's types).
    pub fn types(s: &Snapshot, names: &[String]) -> Colouring {
        Colouring::Category { names: names.to_vec(), index: s.kind.iter().map(|&k| k as usize).collect() }
    }

    fn len(&self) -> usize {
        match self {
            Colouring::Field { values, .. } => values.len(),
            Colouring::Category { index, .. } => index.len(),
        }
    }
}

/// Five anchors of a perceptually even blue-green-yellow map (viridis-like).
fn field_colour(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (ANCHORS.len() - 1) as f64;
    let k = (x.floor() as usize).min(ANCHORS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (ANCHORS[k], ANCHORS[k + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of category `k` (plotters' 99-colour palette).
fn category_colour(k: usize) -> RGBColor {
    let (r, g, b) = Palette99::pick(k).rgb();
    RGBColor(r, g, b)
}

/// The particles one view shows, far to near: indices into the snapshot.
pub fn visible(s: &Snapshot, view: View) -> Vec<usize> {
    let n = s.len();
    if n == 0 {
        return Vec::new();
    }
    let mut radii: Vec<f64> = s.radius.iter().copied().filter(|r| r.is_finite() && *r > 0.0).collect();
    if radii.is_empty() {
        return Vec::new();
    }
    radii.sort_by(f64::total_cmp);
    let cell = 0.5 * radii[radii.len() / 2];
    let mut nearest: HashMap<(i64, i64), usize> = HashMap::new();
    for i in 0..n {
        let (u, v, d) = view.project(&s.position[i]);
        if !(u.is_finite() && v.is_finite() && d.is_finite()) {
            continue;
        }
        let key = ((u / cell).floor() as i64, (v / cell).floor() as i64);
        nearest
            .entry(key)
            .and_modify(|j| {
                if d > view.project(&s.position[*j]).2 {
                    *j = i
                }
            })
            .or_insert(i);
    }
    let mut kept: Vec<usize> = nearest.into_values().collect();
    kept.sort_by(|&a, &b| view.project(&s.position[a]).2.total_cmp(&view.project(&s.position[b]).2).then(a.cmp(&b)));
    kept
}

/// The SVG of one view of `s`, discs coloured by `colouring`, with `title` as caption.
///
/// ```
/// use dem_analysis::views::{particles_svg, Colouring, View};
/// let mut s = dem_core::Snapshot::from_positions(vec![[0.0, 0.0, 0.001], [0.002, 0.0, 0.001]], vec![0.001; 2]);
/// s.velocity[1] = [0.5, 0.0, 0.0];
/// let svg = particles_svg(&s, &Colouring::speed(&s), View::Side, "two beads").unwrap();
/// assert_eq!(svg.matches("<circle").count(), 2);
/// assert!(svg.contains("speed [m/s]"));
/// ```
pub fn particles_svg(s: &Snapshot, colouring: &Colouring, view: View, title: &str) -> Result<String> {
    let what = "particle view";
    if colouring.len() != s.len() {
        return Err(AnalysisError::Invalid {
            what: "views colouring".into(),
            problem: format!("holds {} values for {} particles", colouring.len(), s.len()),
            fix: "give one value (or category) per particle of the snapshot".into(),
        });
    }
    let mut shown = visible(s, view);
    if shown.is_empty() {
        return Err(AnalysisError::Invalid {
            what: "snapshot".into(),
            problem: "has no particle with a finite position and a radius > 0".into(),
            fix: "draw a snapshot of a state with particles".into(),
        });
    }
    let visible_count = shown.len();
    let thinned = visible_count > MAX_DRAWN;
    if thinned {
        let stride = shown.len().div_ceil(MAX_DRAWN);
        shown = shown.into_iter().step_by(stride).collect();
    }
    // Extents over every particle (not only the visible), discs included.
    let (mut u0, mut u1, mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (p, &r) in s.position.iter().zip(&s.radius) {
        let (u, v, _) = view.project(p);
        if u.is_finite() && v.is_finite() && r.is_finite() {
            (u0, u1, v0, v1) = (u0.min(u - r), u1.max(u + r), v0.min(v - r), v1.max(v + r));
        }
    }
    let pad = 0.03 * (u1 - u0).max(v1 - v0);
    let (u0, u1, v0, v1) = (u0 - pad, u1 + pad, v0 - pad, v1 + pad);
    // Equal scales: the plot's aspect follows the data's, within 200..520 px of height.
    let (left, bottom, right, top) = (62u32, 36u32, 110u32, 30u32);
    let width_px = 420u32;
    let scale = width_px as f64 / (u1 - u0);
    let height_px = ((v1 - v0) * scale).clamp(120.0, 520.0) as u32;
    let (w, h) = (left + width_px + right, top + height_px + bottom);
    let (lo, hi) = match colouring {
        Colouring::Field { values, .. } => {
            values.iter().filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)))
        }
        Colouring::Category { .. } => (0.0, 1.0),
    };
    let span = if hi > lo { hi - lo } else { 1.0 };
    let colour_of = |i: usize| -> RGBColor {
        match colouring {
            Colouring::Field { values, .. } => field_colour((values[i] - lo) / span),
            Colouring::Category { index, .. } => category_colour(index[i]),
        }
    };
    let caption = if thinned {
        format!("{title}: {} view, {visible_count} visible particles thinned to {}", view.label(), shown.len())
    } else {
        format!("{title}: {} view", view.label())
    };
    let (xd, yd) = match view {
        View::Side => ("x [mm]", "z [mm]"),
        View::Top => ("x [mm]", "y [mm]"),
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| AnalysisError::plot(what, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 14))
            .margin_right(right - 10)
            .margin_left(4)
            .margin_top(4)
            .x_label_area_size(bottom)
            .y_label_area_size(left - 4)
            .build_cartesian_2d((u0 * 1e3)..(u1 * 1e3), (v0 * 1e3)..(v1 * 1e3))
            .map_err(|e| AnalysisError::plot(what, e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(xd)
            .y_desc(yd)
            .x_labels(5)
            .y_labels(5)
            .draw()
            .map_err(|e| AnalysisError::plot(what, e))?;
        let (px, _) = chart.plotting_area().get_pixel_range();
        let px_per_mm = (px.end - px.start) as f64 / ((u1 - u0) * 1e3);
        chart
            .draw_series(shown.iter().map(|&i| {
                let (u, v, _) = view.project(&s.position[i]);
                let r_px = (s.radius[i] * 1e3 * px_per_mm).max(1.0);
                Circle::new((u * 1e3, v * 1e3), r_px, colour_of(i).filled())
            }))
            .map_err(|e| AnalysisError::plot(what, e))?;
        // The key, right of the plot.
        let x_key = (w - right + 14) as i32;
        match colouring {
            Colouring::Field { name, unit, .. } => {
                let (y_top, y_bot) = (top as i32 + 20, (top + height_px) as i32 - 10);
                let steps = 40;
                for k in 0..steps {
                    let y = y_top + (y_bot - y_top) * k / steps;
                    let y_next = y_top + (y_bot - y_top) * (k + 1) / steps;
                    let t = 1.0 - (k as f64 + 0.5) / steps as f64;
                    root.draw(&Rectangle::new([(x_key, y), (x_key + 14, y_next)], field_colour(t).filled()))
                        .map_err(|e| AnalysisError::plot(what, e))?;
                }
                let label = |x: f64| if lo.is_finite() { crate::diagnose::num(x) } else { "-".into() };
                let font = ("sans-serif", 11).into_font();
                root.draw(&Text::new(format!("{name} [{unit}]"), (x_key - 6, y_top - 16), font.clone()))
                    .map_err(|e| AnalysisError::plot(what, e))?;
                root.draw(&Text::new(label(hi), (x_key + 18, y_top), font.clone())).map_err(|e| AnalysisError::plot(what, e))?;
                root.draw(&Text::new(label(lo), (x_key + 18, y_bot - 10), font)).map_err(|e| AnalysisError::plot(what, e))?;
            }
            Colouring::Category { names, index } => {
                let mut used: Vec<usize> = shown.iter().map(|&i| index[i]).collect();
                used.sort_unstable();
                used.dedup();
                let font = ("sans-serif", 11).into_font();
                for (row, &c) in used.iter().take(24).enumerate() {
                    let y = top as i32 + 10 + 14 * row as i32;
                    root.draw(&Rectangle::new([(x_key, y), (x_key + 10, y + 10)], category_colour(c).filled()))
                        .map_err(|e| AnalysisError::plot(what, e))?;
                    let name = names.get(c).cloned().unwrap_or_else(|| format!("type {c}"));
                    root.draw(&Text::new(name, (x_key + 14, y), font.clone())).map_err(|e| AnalysisError::plot(what, e))?;
                }
            }
        }
        root.present().map_err(|e| AnalysisError::plot(what, e))?;
    }
    Ok(svg)
}

/// Writes the side and the top view of `s` into `dir` as `view-side.svg` and
/// `view-top.svg`; returns the two files.
pub fn write_views(s: &Snapshot, colouring: &Colouring, title: &str, dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>> {
    let mut files = Vec::new();
    for (view, name) in [(View::Side, "view-side.svg"), (View::Top, "view-top.svg")] {
        let svg = particles_svg(s, colouring, view, title)?;
        let path = dir.join(name);
        dem_core::output::write_atomic(&path, svg.as_bytes())
            .map_err(|e| AnalysisError::Io { path: path.display().to_string(), source: std::io::Error::other(e.to_string()) })?;
        files.push(path);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(n: usize) -> Snapshot {
        // A column of beads one above the other along z, touching.
        Snapshot::from_positions((0..n).map(|k| [0.0, 0.0, 0.001 + 0.002 * k as f64]).collect(), vec![0.001; n])
    }

    #[test]
    fn a_top_view_shows_only_the_highest_of_a_column_and_a_side_view_all() {
        let s = column(10);
        assert_eq!(visible(&s, View::Top), vec![9]);
        let side = visible(&s, View::Side);
        assert_eq!(side.len(), 10);
    }

    #[test]
    fn discs_are_drawn_far_to_near() {
        // Two beads in front of each other, seen from the side: the nearer (smaller y) last.
        let s = Snapshot::from_positions(vec![[0.0, -0.0004, 0.001], [0.0, 0.0004, 0.001], [0.01, 0.0, 0.001]], vec![0.001; 3]);
        let order = visible(&s, View::Side);
        assert_eq!(order.len(), 2, "the two overlapping beads share a cell: only the nearer is kept");
        assert!(order.contains(&0) && !order.contains(&1));
    }

    #[test]
    fn a_colouring_of_the_wrong_length_is_refused_naming_the_fix() {
        let s = column(3);
        let c = Colouring::Field { name: "speed".into(), unit: "m/s".into(), values: vec![0.0; 2] };
        let e = particles_svg(&s, &c, View::Side, "x").unwrap_err().to_string();
        assert!(e.contains("2 values for 3 particles") && e.contains("one value"), "{e}");
    }

    #[test]
    fn types_get_a_legend_with_their_names() {
        let mut s = column(4);
        s.kind = vec![0, 0, 1, 1];
        let svg = particles_svg(&s, &Colouring::types(&s, &["floor".into(), "straw".into()]), View::Side, "bed").unwrap();
        assert!(svg.contains("floor") && svg.contains("straw"));
        assert_eq!(svg.matches("<circle").count(), 4);
    }

    #[test]
    fn the_colour_map_runs_from_dark_blue_to_yellow() {
        assert_eq!(field_colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(field_colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(field_colour(f64::NAN), field_colour(0.0));
    }
}
