//! `straw pile` and `straw sweep`: the cylinder-lifting test and the surface-energy
//! sweep of the study's Table 3, with their reports.

use anyhow::{Context, Result};
use dem_core::model::{Experiment, Model, ModelRegistry};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use straw_model::pile::{self, PileOutcome, SURFACE_ENERGY, SweepPoint};

/// The pile document: `scene` or the shipped default, with `--set` values.
pub fn pile_model(registry: &ModelRegistry, scene: Option<&Path>, set: &[String]) -> Result<Model> {
    let mut m = match scene {
        Some(p) => Model::from_file(p, registry)?,
        None => pile::default_model(registry)?,
    };
    m.apply_settings(set)?;
    Ok(m)
}

/// `straw pile`.
pub fn run_pile(mut model: Model, out: &Path, resume: bool) -> Result<()> {
    model.set_value("output.dir", toml::Value::String(out.display().to_string()))?;
    let mut exp = straw_model::experiment_of(model)?;
    if resume {
        let checkpoint = out.join("checkpoint.ckpt");
        exp.resume(&checkpoint)?;
        println!("resumed from {} at step {}", checkpoint.display(), exp.simulation().step_count());
    }
    let sim = exp.simulation();
    let total: u64 = exp.stages().iter().map(|s| s.steps.unwrap_or_else(|| (s.duration.unwrap_or(0.0) / sim.dt()).round() as u64)).sum();
    println!(
        "pile: {} particles, surface energy {} J/m^2, dt {:.2e} s, stages {}, {} threads",
        sim.particles().len(),
        exp.model().get(SURFACE_ENERGY).map_or("-".into(), |g| format!("{g}")),
        sim.dt(),
        exp.stages().iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(" -> "),
        sim.threads()
    );
    let bar = ProgressBar::new(total.max(1));
    bar.set_style(ProgressStyle::with_template("{msg:>8} {bar:40} {pos}/{len} steps  eta {eta}").expect("valid template"));
    let outcome = pile::run_pile(&mut exp, |s, stage| {
        if s.step_count() % 200 == 0 {
            bar.set_message(stage.to_string());
            bar.set_position(s.step_count());
        }
    });
    bar.finish_and_clear();
    let outcome = outcome?;
    let mut files = pile::write_pile(out, &outcome)?;
    let end = exp.simulation().particles().snapshot(exp.simulation().time());
    files.extend(dem_analysis::views::write_views(&end, &dem_analysis::views::Colouring::speed(&end), "the pile", out)?);
    let report = out.join("report.md");
    dem_core::output::write_atomic(&report, pile_report(&exp, &outcome).as_bytes())?;
    print!("{}", dem_analysis::stacking::both::format_table(&outcome.angle));
    println!("removed beyond the apron cut: {}", outcome.removed);
    for f in files.iter().chain([&report]) {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn pile_report(exp: &Experiment, o: &PileOutcome) -> String {
    let a = &o.angle.slices;
    let mut t = format!(
        "# Pile report\n\n**Stacking angle {:.1} deg** (mean of {} radial slices, spread {:.1} deg; {:.1} deg by the study's three side views); the study measured {:.3} deg.\n\n",
        a.mean_deg,
        a.slices.len(),
        a.std_deg,
        o.angle.silhouette.mean_deg,
        pile::study_angles().measured_mean_deg
    );
    t.push_str("![the pile, side view, coloured by speed](view-side.svg) ![top view](view-top.svg)\n\n");
    t.push_str(&format!(
        "Surface energy {} J/m^2; {} particles in the pile, {} removed beyond the apron cut.\n\n",
        exp.model().get(SURFACE_ENERGY).map_or("-".into(), |g| format!("{g}")),
        o.pile.id.len(),
        o.removed
    ));
    t.push_str("| slice [deg] | angle [deg] | R^2 | top radius [mm] | top height [mm] | toe radius [mm] |\n|---|---|---|---|---|---|\n");
    for s in &a.slices {
        t.push_str(&format!(
            "| {:.0} | {:.2} | {:.3} | {:.1} | {:.1} | {:.1} |\n",
            s.azimuth_deg,
            s.angle_deg,
            s.fit.r_squared,
            1e3 * s.top_radius,
            1e3 * s.top_height,
            1e3 * s.toe_radius
        ));
    }
    t.push_str("\n![slices](stacking_slices.svg) ![silhouettes](stacking_silhouettes.svg) ![top view](stacking_top_view.svg)\n\n## Run\n\n| stage | from [s] | to [s] | steps | ended by | removed |\n|---|---|---|---|---|---|\n");
    for s in &o.summary.stages {
        let removed = s.removed.iter().map(|(r, n)| format!("{n} ({r})")).collect::<Vec<_>>().join(", ");
        t.push_str(&format!("| {} | {:.3} | {:.3} | {} | {} | {} |\n", s.name, s.start_time, s.end_time, s.steps, s.ended_by, removed));
    }
    t.push_str(&format!(
        "\n{:.0} s of wall time, {:.2e} particle-steps/s; model hash `{}`. Frames: `{}` (ParaView).\n",
        o.summary.seconds,
        o.summary.particle_steps_per_second,
        o.summary.model_hash,
        o.summary.pvd.as_ref().map(|p| p.display().to_string()).unwrap_or_default()
    ));
    t
}

/// `straw sweep`.
pub fn run_sweep(model: Model, out: &Path, values: &str, seeds: &str, jobs: Option<usize>) -> Result<()> {
    let values = pile::parse_values(values).map_err(anyhow::Error::msg).context("--surface-energy")?;
    let seeds: Vec<u64> = seeds
        .split(',')
        .map(|s| s.trim().parse::<u64>().with_context(|| format!("--seeds: `{s}` is not a whole number >= 0")))
        .collect::<Result<_>>()?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    println!("sweep: {} surface energies x {} seeds, {jobs} at a time, into {}", values.len(), seeds.len(), out.display());
    let started = std::time::Instant::now();
    let points = pile::sweep(&model, &values, &seeds, out, jobs, &|line| println!("  {line}"))?;
    let table = pile::sweep_table(&points);
    std::fs::create_dir_all(out)?;
    let files: Vec<PathBuf> = vec![out.join("sweep.csv"), out.join("sweep.json"), out.join("sweep.svg"), out.join("report.md")];
    dem_core::output::write_atomic(&files[0], table.as_bytes())?;
    dem_core::output::write_atomic(&files[1], serde_json::to_string_pretty(&points)?.as_bytes())?;
    dem_core::output::write_atomic(&files[2], sweep_svg(&points)?.as_bytes())?;
    let seconds = started.elapsed().as_secs_f64();
    dem_core::output::write_atomic(&files[3], sweep_report(&points, &table, seconds).as_bytes())?;
    print!("{table}");
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn sweep_report(points: &[SweepPoint], table: &str, seconds: f64) -> String {
    let failed: Vec<&SweepPoint> = points.iter().filter(|p| p.error.is_some()).collect();
    let mut t = String::from("# Surface-energy sweep (the study's Table 3)\n\n![sweep](sweep.svg)\n\n");
    t.push_str("Our mean angle per surface energy (seed spread), beside the study's EDEM values and its measurement; nothing here is tuned to match them.\n\n```\n");
    t.push_str(table);
    t.push_str("```\n\n");
    for p in &failed {
        t.push_str(&format!("- failed: {} J/m^2, seed {}: {}\n", p.surface_energy, p.seed, p.error.as_deref().unwrap_or_default()));
    }
    t.push_str(&format!("\n{} points in {seconds:.0} s of wall time.\n", points.len()));
    t
}

fn sweep_svg(points: &[SweepPoint]) -> Result<String> {
    use plotters::prelude::*;
    let study = pile::study_angles();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let top = points.iter().filter(|p| p.mean_deg.is_finite()).map(|p| p.mean_deg).fold(study.measured_mean_deg, f64::max) * 1.15;
        let gmax = points.iter().map(|p| p.surface_energy).fold(0.9, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .caption("stacking angle against surface energy", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..gmax * 1.05, 0.0..top)?;
        chart.configure_mesh().x_desc("JKR surface energy [J/m^2]").y_desc("stacking angle [deg]").draw()?;
        let ours: Vec<(f64, f64)> = points.iter().filter(|p| p.mean_deg.is_finite()).map(|p| (p.surface_energy, p.mean_deg)).collect();
        chart
            .draw_series(ours.iter().map(|&(x, y)| Circle::new((x, y), 3, BLUE.filled())))?
            .label("this model (each seed)")
            .legend(|(x, y)| Circle::new((x, y), 3, BLUE.filled()));
        let table: Vec<(f64, f64)> = study.simulated.iter().map(|s| (s.surface_energy_j_m2, s.mean_deg)).collect();
        chart
            .draw_series(LineSeries::new(table, RED))?
            .label("study, EDEM (Table 3)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED));
        let m = study.measured_mean_deg;
        chart
            .draw_series(LineSeries::new(vec![(0.0, m), (gmax * 1.05, m)], BLACK))?
            .label("measured 29.156 deg")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK));
        chart.configure_series_labels().background_style(WHITE).border_style(BLACK).draw()?;
        root.present()?;
    }
    Ok(svg)
}

/// Options of `straw angle`.
pub struct AngleOptions {
    /// Pile axis `x,y` [m] (found from the data when absent).
    pub axis: Option<[f64; 2]>,
    /// Number of radial slices, evenly spaced from 0 degrees.
    pub slices: Option<usize>,
    /// Full width of each slice [m].
    pub slice_width: Option<f64>,
    /// Height of the floor [m].
    pub floor: Option<f64>,
    /// Particles farther than this from the axis are left out [m].
    pub apron: Option<f64>,
    /// How the axis is found when it is not given.
    pub axis_rule: dem_analysis::stacking::AxisRule,
}

/// `straw angle`: the stacking angle of any pile (particle CSV or our VTK), by both
/// estimators.
pub fn run_angle(particles: &Path, out: &Path, o: &AngleOptions) -> Result<()> {
    let mut snap = dem_analysis::io::read_particles(particles)?;
    let mut config = dem_analysis::stacking::AngleConfig::default();
    if let Some(n) = o.slices {
        anyhow::ensure!((1..=360).contains(&n), "--slices {n}: give 1 to 360 slices");
        config.slices.azimuths_deg = (0..n).map(|k| 360.0 * k as f64 / n as f64).collect();
    }
    config.slices.slice_thickness = o.slice_width;
    for (axis, base) in
        [(&mut config.slices.axis, &mut config.slices.base_height), (&mut config.silhouette.axis, &mut config.silhouette.base_height)]
    {
        *axis = o.axis;
        *base = o.floor;
    }
    (config.slices.axis_rule, config.silhouette.axis_rule) = (o.axis_rule, o.axis_rule);
    if let Some(r) = o.apron {
        anyhow::ensure!(r > 0.0 && r.is_finite(), "--apron {r}: give a radius > 0 [m]");
        let [cx, cy] = o.axis.unwrap_or_else(|| {
            let n = snap.position.len().max(1) as f64;
            [snap.position.iter().map(|p| p[0]).sum::<f64>() / n, snap.position.iter().map(|p| p[1]).sum::<f64>() / n]
        });
        let keep: Vec<usize> =
            (0..snap.position.len()).filter(|&i| (snap.position[i][0] - cx).hypot(snap.position[i][1] - cy) <= r).collect();
        let before = snap.position.len();
        snap = dem_core::Snapshot::from_positions(
            keep.iter().map(|&i| snap.position[i]).collect(),
            keep.iter().map(|&i| snap.radius[i]).collect(),
        );
        println!("apron cut at {r} m: {} of {before} particles kept", snap.position.len());
    }
    let both = dem_analysis::stacking::measure_both(&snap, &config)?;
    print!("{}", dem_analysis::stacking::both::format_table(&both));
    for f in dem_analysis::stacking::write_report(out, &both)? {
        println!("wrote {}", f.display());
    }
    println!("{}", both.mean_line());
    Ok(())
}
