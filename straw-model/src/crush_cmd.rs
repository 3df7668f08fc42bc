//! `straw crush`: the crush test's command (see `straw_model::crush`).

use anyhow::{Context, Result};
use dem_core::model::Model;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use straw_model::crush;

/// Options of `straw crush` beyond the model.
pub struct CrushOptions {
    /// VTK frames over the whole run.
    pub frames: u64,
    /// Also run at half the platen speed and compare.
    pub check_rate: bool,
    /// Resume from `out/checkpoint.ckpt`.
    pub resume: bool,
}

/// Steps the model's stages will take at most.
fn planned_steps(model: &Model) -> Result<(u64, f64)> {
    let sim = model.build().map_err(|e| anyhow::anyhow!("scene: {}: {e}", model.file()))?;
    let dt = sim.dt();
    let steps = model.scene().stages.iter().map(|s| s.steps.unwrap_or_else(|| (s.duration.unwrap_or(0.0) / dt).round() as u64)).sum();
    Ok((steps, dt))
}

/// Runs one crush into `out` with a progress bar; returns the run and its analysis.
fn crush_once(mut model: Model, out: &Path, opts: &CrushOptions, label: &str) -> Result<(crush::CrushRun, crush::CrushAnalysis)> {
    let (total, dt) = planned_steps(&model)?;
    if let Some(every) = total.checked_div(opts.frames) {
        model.set("output.every", every.max(1) as f64)?;
    }
    if model.scene().output.checkpoint_every == 0 {
        model.set("output.checkpoint_every", (total / 10).max(1000) as f64)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    println!(
        "{label}: {} steps at most, dt = {dt:.3e} s, platen {} m/s, model {}",
        total,
        -model.get(crush::PLATEN_VELOCITY)?,
        model.hash()
    );
    let bar = ProgressBar::new(total.max(1));
    bar.set_style(ProgressStyle::with_template("{msg:>8} {bar:40} {pos}/{len} steps  {per_sec}  eta {eta}").expect("valid template"));
    let run = crush::run_crush(model, out, opts.resume, |s, stage| {
        if s.step_count() % 200 == 0 {
            bar.set_message(stage.to_string());
            bar.set_position(s.step_count());
        }
    });
    bar.finish_and_clear();
    let run = run?;
    if opts.resume {
        let from = run.summary.run_steps.saturating_sub(run.summary.steps);
        println!("resumed from {} at step {from}", out.join("checkpoint.ckpt").display());
    }
    dem_core::output::write_atomic(&out.join("crush.csv"), run.series.to_csv().as_bytes())?;
    let analysis = crush::analyse(&run.series, &dem_analysis::CurveOptions::default())?;
    crush::write_outputs(&analysis, out)?;
    crush::write_views(&run, out)?;
    Ok((run, analysis))
}

/// `straw crush`.
pub fn run(model: Model, out: &Path, opts: &CrushOptions) -> Result<()> {
    let half = if opts.check_rate { Some(crush::at_speed(&model, 0.5)?) } else { None };
    let (run, a) = crush_once(model, out, opts, "crush")?;
    let rate = match half {
        Some(m) => {
            let dir = out.join("half-speed");
            let (_, h) = crush_once(m, &dir, opts, "crush at half speed")?;
            Some((crush::curve_difference(&a.curve, &h.curve).unwrap_or(f64::NAN), h))
        }
        None => None,
    };
    let text = crush::report(&a, &run, rate.as_ref().map(|(d, h)| (*d, h)));
    let report = out.join("report.md");
    dem_core::output::write_atomic(&report, text.as_bytes())?;
    println!("{text}");
    println!("report: {}", report.display());
    if let Some(p) = run.summary.pvd {
        println!("frames: {} (open in ParaView)", p.display());
    }
    Ok(())
}
