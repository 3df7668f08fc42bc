//! The study's crush test (Zhang, Jiang and Wang, Figs. 7-8): a section of the
//! pseudostem between two Q235 platens, the top one coming down at a set speed, its
//! load recorded against its travel; the bonds break group by group.
//!
//! The set-up is the model document `scenes/crush.toml` (the stem by its `[stem]`
//! section, the platens as dem-geometry walls, the stages, a `[[record]]` named
//! `crush` of the platen's travel and load, the energies and the breaks per group and
//! mode). [`run_crush`] runs it with dem-core's experiment runner and [`analyse`]
//! turns the record into what a scientist reads first: the load curve (peak, initial
//! stiffness, sharp drops, dem-analysis), the first break of each group, the order the
//! groups start to break in, and the quasi-static proof (kinetic over stored bond
//! energy).
//!
//! # The loading rate
//!
//! The study crushes for about 30 s. At the bonded network's time step (about 1 us)
//! that is 3e7 steps for a section: the run is scaled to a platen speed of 0.2 m/s.
//! The stem's rings ovalise under the platens, a compliant, bending-dominated
//! structure whose slowest modes take milliseconds, so the speed is set by them, not
//! by the bonds' wave speed: at 0.5 m/s the kinetic energy before the first fracture
//! is a quarter of the stored elastic energy, at 0.2 m/s 4 % (it falls as the square
//! of the speed). The report gives the ratio over the crush (median, mean, largest)
//! and `straw crush --check-rate` crushes again at half the speed and compares peak
//! load, work, break order and the curves.

use dem_analysis::breaks::BreakSeries;
use dem_analysis::report::sig;
use dem_analysis::{Curve, CurveAnalysis, CurveOptions};
use dem_core::model::{Experiment, ExperimentSummary, Model, ModelRegistry};
use dem_core::stage::Series;
use dem_core::{ConfigError, RunError, Simulation};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The default crush document.
pub const CRUSH_TOML: &str = include_str!("../scenes/crush.toml");

/// The name of the `[[record]]` the analysis reads.
pub const RECORD: &str = "crush";

/// The platen wall that moves (its `wall.<name>.*` quantities are the load cell).
pub const PLATEN: &str = "top";

/// The path of the platen's speed (its velocity's z component, negative: down).
pub const PLATEN_VELOCITY: &str = "wall.top.motion.linear.velocity.2";

/// The default crush model (its stem file found beside the shipped scenes).
pub fn default_model(registry: &ModelRegistry) -> Result<Model, ConfigError> {
    Model::from_toml(CRUSH_TOML, Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"), registry)
}

/// A crush model: `scene` or the default, with `settings` (`PATH=VALUE`) applied.
pub fn model(registry: &ModelRegistry, scene: Option<&Path>, settings: &[String]) -> Result<Model, ConfigError> {
    let mut m = match scene {
        Some(p) => Model::from_file(p, registry)?,
        None => default_model(registry)?,
    };
    m.apply_settings(settings)?;
    Ok(m)
}

/// The same crush at `factor` x the platen speed, the crush stage's length scaled so
/// the platen travels as far (the rate check).
pub fn at_speed(model: &Model, factor: f64) -> Result<Model, ConfigError> {
    let mut m = model.clone();
    let v = m.get(PLATEN_VELOCITY)?;
    m.set(PLATEN_VELOCITY, v * factor)?;
    let d = m.get("stage.crush.duration")?;
    m.set("stage.crush.duration", d / factor)?;
    Ok(m)
}

/// Breaks of one bond group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupBreaks {
    /// Group name (A-D).
    pub group: String,
    /// Bonds of the group broken in tension by the end.
    pub tension: u64,
    /// Broken in shear.
    pub shear: u64,
    /// Platen displacement at the group's first break [m] (`None`: it never broke).
    pub first_break_displacement: Option<f64>,
}

/// The quasi-static proof: kinetic over stored elastic energy (bonds and contacts).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QuasiStatic {
    /// Largest ratio once the stem is seated: the bottom platen's load has caught up
    /// with the top's and the stem's motion has died down (before that the top
    /// platen pushes the stem along on the few soft contacts under it).
    pub max_ratio: f64,
    /// Mean ratio over the same samples.
    pub mean_ratio: f64,
    /// Median ratio over the same samples: the loading's own kinetic energy, which
    /// falls as the square of the platen speed; the largest ratios are the bursts of
    /// fracture, which release stored energy at any speed.
    pub median_ratio: f64,
    /// Displacement at the largest ratio [m].
    pub max_ratio_at: f64,
    /// Displacement from which the ratio is taken [m].
    pub from: f64,
}

/// What a crush gave, from its `crush` record.
#[derive(Clone, Debug, Serialize)]
pub struct CrushAnalysis {
    /// Load [N] over platen displacement [m].
    pub curve: Curve,
    /// Peak, initial stiffness, sharp drops, work (dem-analysis).
    pub analysis: CurveAnalysis,
    /// Per group, sorted by name.
    pub groups: Vec<GroupBreaks>,
    /// Groups in the order they first broke (those that never broke left out).
    pub order: Vec<String>,
    /// Kinetic / stored bond energy.
    pub quasi_static: QuasiStatic,
    /// Cumulative breaks per group over displacement (for the plot).
    pub breaks: BreakSeries,
}

fn column(series: &Series, name: &str) -> Result<Vec<f64>, ConfigError> {
    series.column(name).ok_or_else(|| {
        ConfigError::invalid(
            format!("record.{}.quantities", series.name),
            series.columns.join(", "),
            format!("the crush analysis needs `{name}`; add it to the record"),
        )
    })
}

/// Analyses a crush record (columns `wall.top.displacement`, `wall.top.force_z`,
/// `wall.bottom.force_z`, `kinetic_energy`, `bonds.energy`, `contact_energy`,
/// `bonds.broken.<G>.tension|shear`).
pub fn analyse(series: &Series, options: &CurveOptions) -> Result<CrushAnalysis, ConfigError> {
    let d = column(series, &format!("wall.{PLATEN}.displacement"))?;
    let f = column(series, &format!("wall.{PLATEN}.force_z"))?;
    let ke = column(series, "kinetic_energy")?;
    let eb = column(series, "bonds.energy")?;
    let bad = |e: dem_analysis::AnalysisError| ConfigError::invalid(format!("record.{}", series.name), "?", e.to_string());
    // The particles push the top platen up: the load is +force_z.
    let curve = Curve::new(d.clone(), f).map_err(bad)?;
    let analysis = curve.analyse(options).map_err(bad)?;
    let mut per: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for c in &series.columns {
        if let Some(rest) = c.strip_prefix("bonds.broken.")
            && let Some((g, mode)) = rest.rsplit_once('.')
        {
            let v = column(series, c)?;
            let e = per.entry(g.to_string()).or_default();
            match mode {
                "tension" => e.0 = v,
                "shear" => e.1 = v,
                _ => {}
            }
        }
    }
    let mut groups = Vec::new();
    let mut counts = BTreeMap::new();
    for (g, (t, s)) in &per {
        let total: Vec<usize> =
            (0..d.len()).map(|i| (t.get(i).copied().unwrap_or(0.0) + s.get(i).copied().unwrap_or(0.0)) as usize).collect();
        let first = total.iter().position(|&n| n > 0).map(|i| d[i]);
        groups.push(GroupBreaks {
            group: g.clone(),
            tension: t.last().copied().unwrap_or(0.0) as u64,
            shear: s.last().copied().unwrap_or(0.0) as u64,
            first_break_displacement: first,
        });
        counts.insert(g.clone(), total);
    }
    let mut order: Vec<&GroupBreaks> = groups.iter().filter(|g| g.first_break_displacement.is_some()).collect();
    order.sort_by(|a, b| a.first_break_displacement.partial_cmp(&b.first_break_displacement).unwrap_or(std::cmp::Ordering::Equal));
    let order = order.iter().map(|g| g.group.clone()).collect();
    let ec = column(series, "contact_energy")?;
    // Seated: at first the top platen pushes the stem along on the few soft contacts
    // under it, until the bottom platen's load catches up with the top's (the stem's
    // speed is then largest) and the stem's motion has died down (the kinetic energy's
    // next minimum). The ratio is taken from there.
    let bottom = column(series, "wall.bottom.force_z")?;
    let caught_up = (0..d.len()).position(|i| curve.y[i] >= 0.05 * analysis.peak.y && -bottom[i] >= curve.y[i]).unwrap_or(0);
    let mut seated = caught_up;
    while seated + 1 < d.len() && ke[seated + 1] < ke[seated] {
        seated += 1;
    }
    let mut qs =
        QuasiStatic { max_ratio: 0.0, mean_ratio: 0.0, median_ratio: 0.0, max_ratio_at: 0.0, from: d.get(seated).copied().unwrap_or(0.0) };
    let mut n = 0;
    let mut ratios = Vec::new();
    for i in seated..d.len() {
        let stored = eb[i] + ec[i];
        if stored > 0.0 {
            let r = ke[i] / stored;
            if r > qs.max_ratio {
                qs.max_ratio = r;
                qs.max_ratio_at = d[i];
            }
            qs.mean_ratio += r;
            ratios.push(r);
            n += 1;
        }
    }
    qs.mean_ratio /= n.max(1) as f64;
    ratios.sort_by(f64::total_cmp);
    qs.median_ratio = ratios.get(ratios.len() / 2).copied().unwrap_or(0.0);
    let breaks = BreakSeries { time: d.iter().map(|x| x * 1e3).collect(), counts };
    Ok(CrushAnalysis { curve, analysis, groups, order, quasi_static: qs, breaks })
}

/// The relative difference of two load curves: the RMS of their difference on the
/// common displacement range over the RMS of the first (the rate check's number).
pub fn curve_difference(a: &Curve, b: &Curve) -> Option<f64> {
    let hi = a.x.last()?.min(*b.x.last()?);
    let lo = a.x.first()?.max(*b.x.first()?);
    if hi <= lo {
        return None;
    }
    let n = 200;
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..=n {
        let x = lo + (hi - lo) * k as f64 / n as f64;
        let (ya, yb) = (a.interpolate(x)?, b.interpolate(x)?);
        num += (ya - yb).powi(2);
        den += ya * ya;
    }
    (den > 0.0).then(|| (num / den).sqrt())
}

/// A finished (or resumed and finished) crush.
pub struct CrushRun {
    /// The experiment, at its end.
    pub experiment: Experiment,
    /// The runner's summary.
    pub summary: ExperimentSummary,
    /// The `crush` record.
    pub series: Series,
}

/// Runs a crush model into `out` (frames, `after-<stage>.ckpt`, `crush.csv`), from
/// `out/checkpoint.ckpt` when `resume`; `progress(sim, stage)` after every step.
pub fn run_crush(mut model: Model, out: &Path, resume: bool, progress: impl FnMut(&Simulation, &str) + Send) -> Result<CrushRun, RunError> {
    model.set_value("output.dir", toml::Value::String(out.display().to_string()))?;
    if !model.scene().record.iter().any(|r| r.name == RECORD) {
        return Err(ConfigError::invalid(
            "record",
            "?",
            format!("a crush document needs a [[record]] named `{RECORD}` (see scenes/crush.toml)"),
        )
        .into());
    }
    let mut exp = Experiment::new(model)?;
    if resume {
        exp.resume(&out.join("checkpoint.ckpt"))?;
    }
    let summary = exp.run(progress)?;
    let series = exp.records().iter().find(|s| s.name == RECORD).cloned().unwrap_or_default();
    Ok(CrushRun { experiment: exp, summary, series })
}

/// Writes the load curve and breaks as CSV and SVG into `out`; returns the files.
pub fn write_outputs(a: &CrushAnalysis, out: &Path) -> Result<Vec<PathBuf>, RunError> {
    let io = |e: dem_analysis::AnalysisError| {
        RunError::Output(dem_core::output::OutputError::Io {
            path: out.to_path_buf(),
            source: std::io::Error::other(format!("crush plots: {e}")),
        })
    };
    let mut files = Vec::new();
    let mut csv = String::from("displacement_mm,load_n\n");
    for (x, y) in a.curve.x.iter().zip(&a.curve.y) {
        csv.push_str(&format!("{:e},{:e}\n", x * 1e3, y));
    }
    let mut put = |name: &str, bytes: &[u8]| -> Result<(), RunError> {
        let p = out.join(name);
        dem_core::output::write_atomic(&p, bytes)?;
        files.push(p);
        Ok(())
    };
    put("load-displacement.csv", csv.as_bytes())?;
    let mut b = String::from("displacement_mm");
    for g in a.breaks.counts.keys() {
        b.push_str(&format!(",broken_{g}"));
    }
    b.push('\n');
    for (i, x) in a.breaks.time.iter().enumerate() {
        b.push_str(&format!("{x:e}"));
        for c in a.breaks.counts.values() {
            b.push_str(&format!(",{}", c[i]));
        }
        b.push('\n');
    }
    put("breaks.csv", b.as_bytes())?;
    let mm = Curve { x: a.curve.x.iter().map(|x| x * 1e3).collect(), y: a.curve.y.clone() };
    let mut shown = a.analysis.clone();
    shown.peak.x *= 1e3;
    shown.initial_stiffness.slope *= 1e-3;
    for d in &mut shown.drops {
        d.x_start *= 1e3;
        d.x_end *= 1e3;
    }
    let svg = dem_analysis::plot::load_displacement_svg(&mm, &shown)
        .map_err(io)?
        .replace("displacement [m]", "displacement [mm]")
        .replace(" N/m,", " N/mm,");
    put("load-displacement.svg", svg.as_bytes())?;
    let svg = dem_analysis::plot::breaks_svg_over(&a.breaks, "platen displacement [mm]").map_err(io)?;
    put("breaks.svg", svg.as_bytes())?;
    put("analysis.json", serde_json::to_string_pretty(a).unwrap_or_default().as_bytes())?;
    Ok(files)
}

/// Writes the side and top views of the crushed stem at the end (`view-side.svg`,
/// `view-top.svg`), particles coloured by type; returns the files.
pub fn write_views(run: &CrushRun, out: &Path) -> Result<Vec<PathBuf>, RunError> {
    let sim = run.experiment.simulation();
    let snapshot = sim.particles().snapshot(sim.time());
    let names: Vec<String> = sim.scene().particle_types.iter().map(|t| t.name.clone()).collect();
    let colouring = dem_analysis::views::Colouring::types(&snapshot, &names);
    dem_analysis::views::write_views(&snapshot, &colouring, "the stem after the crush", out)
        .map_err(|e| RunError::Config(ConfigError::invalid("crush views", out.display(), e.to_string())))
}

/// The report's text, result first.
pub fn report(a: &CrushAnalysis, run: &CrushRun, rate: Option<(f64, &CrushAnalysis)>) -> String {
    let sim = run.experiment.simulation();
    let k = &a.analysis;
    let mut s = String::from("# Crush test\n\n");
    s.push_str(&format!(
        "**Peak load {} N at {} mm; initial stiffness {} N/mm; {} sharp load drop(s); groups broke in the order {}.**\n\n",
        sig(k.peak.y, 3),
        sig(k.peak.x * 1e3, 3),
        sig(k.initial_stiffness.slope * 1e-3, 3),
        k.drops.len(),
        if a.order.is_empty() { "(none broke)".to_string() } else { a.order.join(" -> ") }
    ));
    s.push_str("![load against platen travel](load-displacement.svg)\n\n![the stem after the crush, side view, coloured by particle type](view-side.svg) ![top view](view-top.svg)\n\n");
    s.push_str("The study (Figs. 7-8) gives the curve only qualitatively: the load rises overall with sharp drops where the envelope fractures; the bonds between the sheath layers (group D) break first, then the splitting along the fibres (group B); A and C almost never.\n\n");
    s.push_str(
        "## First break per bond group\n\n| group | first break at [mm] | broken in tension | broken in shear |\n|---|---|---|---|\n",
    );
    for g in &a.groups {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            g.group,
            g.first_break_displacement.map(|x| format!("{:.3}", x * 1e3)).unwrap_or_else(|| "never".into()),
            g.tension,
            g.shear
        ));
    }
    s.push_str(
        "\n## Sharp load drops\n\n| from [mm] | to [mm] | load before [N] | after [N] | drop [% of peak] |\n|---|---|---|---|---|\n",
    );
    for d in &k.drops {
        s.push_str(&format!(
            "| {:.3} | {:.3} | {:.3} | {:.3} | {:.1} |\n",
            d.x_start * 1e3,
            d.x_end * 1e3,
            d.y_start,
            d.y_end,
            100.0 * d.relative_size
        ));
    }
    let q = &a.quasi_static;
    s.push_str(&format!(
        "\n## Quasi-static\n\nKinetic over stored elastic energy (bonds and contacts), from {:.3} mm on (seated: before that the top platen pushes the stem along on the few soft contacts under it, until the bottom platen's load catches up): median {:.3e}, mean {:.3e}, largest {:.3e} (at {:.3} mm). The median is the loading's own kinetic energy (it falls as the square of the platen speed); the largest are bursts of fracture, which release stored energy at any speed.\n",
        q.from * 1e3,
        q.median_ratio,
        q.mean_ratio,
        q.max_ratio,
        q.max_ratio_at * 1e3,
    ));
    match rate {
        Some((diff, half)) => s.push_str(&format!(
            "At half the platen speed: peak load {:.3} N ({:+.1} %), work {:.4e} J ({:+.1} %), groups broke in the order {}, first D break at {}; the load curves differ by {:.1} % (RMS of the difference over RMS of the load: the drops come at slightly other places).\n",
            half.analysis.peak.y,
            100.0 * (half.analysis.peak.y / k.peak.y - 1.0),
            half.analysis.work,
            100.0 * (half.analysis.work / k.work - 1.0),
            half.order.join(" -> "),
            half.groups.iter().find(|g| g.group == "D").and_then(|g| g.first_break_displacement).map(|x| format!("{:.3} mm", x * 1e3)).unwrap_or_else(|| "never".into()),
            100.0 * diff,
        )),
        None => s.push_str("(`straw crush --check-rate` also runs the crush at half the speed and compares the curves.)\n"),
    }
    s.push_str(&format!(
        "\n## Run\n\n| quantity | value |\n|---|---|\n| particles | {} |\n| bonds broken / in all | {:.0} / {:.0} |\n| time step | {} s ({}) |\n| steps (whole run) | {} |\n| steps (this call) | {} |\n| wall time (this call) | {} s |\n| throughput | {} particle-steps/s |\n| threads | {} |\n| model hash | `{}` |\n\n",
        sim.particles().len(),
        sim.observe("bonds.broken").unwrap_or(0.0),
        sim.observe("bonds.broken").unwrap_or(0.0) + sim.observe("bonds.intact").unwrap_or(0.0),
        sig(sim.dt(), 3),
        sim.time_step_limit().reason(),
        run.summary.run_steps,
        run.summary.steps,
        sig(run.summary.seconds, 2),
        sig(run.summary.particle_steps_per_second, 2),
        sim.threads(),
        run.summary.model_hash
    ));
    s.push_str(&format!("## Energy budget [J] at the end\n\n```\n{}\n```\n\n", run.summary.energy));
    s.push_str("Files: `load-displacement.csv|svg`, `breaks.csv|svg`, `crush.csv` (the whole record), `analysis.json`, `view-side.svg`, `view-top.svg`, the frames `frame.pvd` (particles, bonds with stress and intact flag, platens: open in ParaView, or `pvpython open_in_paraview.py`), `after-<stage>.ckpt`.\n");
    s
}
