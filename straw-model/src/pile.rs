//! The study's cylinder-lifting test (Zhang, Jiang and Wang, Sec. 4.3): crushed straw
//! fills a tube on a Q235 plate, the tube rises, the material spreads into a pile, and
//! the pile's stacking angle is measured by six radial slices (dem-analysis).
//!
//! The set-up is the model document `scenes/pile.toml`, fixed once and documented
//! there; every value can be changed by path (`--set`) or by giving another document.
//! [`run_pile`] runs it through its stages (fill, lift, settle) with the experiment
//! runner of dem-core and measures the pile; [`sweep`] runs the single-factor
//! experiment of the study's Table 3 over surface energies, filling the tube once per
//! seed and branching every surface energy from that settled fill.

use dem_analysis::stacking::{AngleConfig, BothResult, SilhouetteConfig, StackingConfig};
use dem_core::jobs::parallel;
use dem_core::model::{Experiment, ExperimentSummary, Model, ModelRegistry};
use dem_core::{ConfigError, RunError, Simulation, Snapshot};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The default pile document.
pub const PILE_TOML: &str = include_str!("../scenes/pile.toml");

/// The path of the surface energy in the pile document.
pub const SURFACE_ENERGY: &str = "contact.default.cohesion.surface_energy";

/// The study's stacking angles (Table 3 and the text), as `data/seed-tables.toml`
/// transcribes them.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct StudyAngles {
    /// The physical experiment's mean of six contour fits [deg] (29.156).
    pub measured_mean_deg: f64,
    /// The study's EDEM results per surface energy.
    pub simulated: Vec<StudyPoint>,
}

/// One row of the study's Table 3.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct StudyPoint {
    /// Surface energy [J/m^2].
    pub surface_energy_j_m2: f64,
    /// Angle per slice, 0 to 300 degrees [deg].
    pub slices_deg: Vec<f64>,
    /// Mean [deg].
    pub mean_deg: f64,
    /// Relative error against the measurement [%].
    pub relative_error_pct: f64,
}

/// The study's angles, read from the shipped transcription of its tables.
pub fn study_angles() -> StudyAngles {
    #[derive(serde::Deserialize)]
    struct Tables {
        stacking_angle: StudyAngles,
    }
    let t: Tables = toml::from_str(include_str!("../data/seed-tables.toml")).expect("the shipped seed tables hold [stacking_angle]");
    t.stacking_angle
}

/// The default pile model (relative paths from the working directory).
pub fn default_model(registry: &ModelRegistry) -> Result<Model, ConfigError> {
    Model::from_toml(PILE_TOML, ".", registry)
}

/// A finished pile: what the runner did, the final particles and the measured angle.
#[derive(Clone, Debug, Serialize)]
pub struct PileOutcome {
    /// The stages, energy and timing.
    pub summary: ExperimentSummary,
    /// The particles of the pile.
    #[serde(skip)]
    pub pile: Snapshot,
    /// The stacking angle by radial slices (`angle.slices`) and by the study's three
    /// side views (`angle.silhouette`).
    pub angle: BothResult,
    /// Particles removed beyond the apron cut (and leaving the domain).
    pub removed: u64,
}

/// How the pile is measured: six slices and three side views about the tube's axis,
/// from the plate (dem-analysis's defaults for everything else: the flank detected
/// between toe and shoulder).
pub fn stacking_config(model: &Model) -> AngleConfig {
    let axis =
        model.get("wall.tube.shape.cylinder.point.0").ok().zip(model.get("wall.tube.shape.cylinder.point.1").ok()).map(|(x, y)| [x, y]);
    let base_height = model.get("wall.plate.shape.plane.point.2").ok();
    AngleConfig {
        slices: StackingConfig { axis, base_height, ..StackingConfig::default() },
        silhouette: SilhouetteConfig { axis, base_height, ..SilhouetteConfig::default() },
    }
}

/// Measures the pile of a finished simulation.
pub fn measure(sim: &Simulation, config: &AngleConfig) -> Result<(Snapshot, BothResult), RunError> {
    let pile = sim.particles().snapshot(sim.time());
    let angle = dem_analysis::stacking::measure_both(&pile, config)
        .map_err(|e| RunError::Config(ConfigError::invalid("pile", "measurement", e.to_string())))?;
    Ok((pile, angle))
}

/// Runs `f` on the experiment inside its simulation's worker pool: the runner steps
/// one step at a time, and each `Simulation::step` called from outside the pool hands
/// the step to a pool thread and waits for it. On the 6,000-particle pile that
/// hand-over was a third of the wall time on a loaded 2-core machine (about 100 ns per
/// particle-step beside 250 in the step); inside the pool the steps run on the calling
/// pool thread. The results are the same bits (the same code runs in the same pool).
pub fn in_pool<T: Send>(exp: &mut Experiment, f: impl FnOnce(&mut Experiment) -> T + Send) -> T {
    let pool = exp.simulation().thread_pool();
    pool.install(|| f(exp))
}

/// Runs the experiment's remaining stages and measures the pile.
pub fn run_pile(exp: &mut Experiment, progress: impl FnMut(&Simulation, &str) + Send) -> Result<PileOutcome, RunError> {
    let summary = in_pool(exp, |exp| exp.run(progress))?;
    let (pile, angle) = measure(exp.simulation(), &stacking_config(exp.model()))?;
    Ok(PileOutcome { summary, pile, angle, removed: exp.simulation().removed_count() })
}

/// Writes a pile's results into `dir`: `pile.csv` (id,x,y,z,radius) and the
/// angle's table (CSV, JSON) and plots (slices, silhouettes, top view; SVG).
pub fn write_pile(dir: &Path, outcome: &PileOutcome) -> Result<Vec<PathBuf>, RunError> {
    let out = |e: dem_analysis::AnalysisError| RunError::Config(ConfigError::invalid("pile output", dir.display(), e.to_string()));
    let csv = dir.join("pile.csv");
    dem_analysis::io::write_particles_csv(&outcome.pile, &csv).map_err(out)?;
    let mut files = vec![csv];
    files.extend(dem_analysis::stacking::write_report(dir, &outcome.angle).map_err(out)?);
    Ok(files)
}

/// One point of a sweep: its surface energy, seed, and the angle or why it failed.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    /// Surface energy [J/m^2].
    pub surface_energy: f64,
    /// Replicate seed.
    pub seed: u64,
    /// Per-slice angles [deg] (empty when the point failed).
    pub slices_deg: Vec<f64>,
    /// Mean angle [deg] (NaN when the point failed).
    pub mean_deg: f64,
    /// Mean of the six silhouette flank lines [deg] (NaN when the point failed).
    pub silhouette_mean_deg: f64,
    /// Why the point failed, if it did.
    pub error: Option<String>,
    /// Wall-clock seconds of the point (its lift and settle).
    pub seconds: f64,
}

/// The surface energies `a:b:step` (inclusive), e.g. `0:0.9:0.1`, or a comma list.
pub fn parse_values(spec: &str) -> Result<Vec<f64>, String> {
    let bad = |what: &str| format!("`{spec}`: {what}; write START:STOP:STEP (e.g. 0:0.9:0.1) or a comma list");
    if let Some((a, rest)) = spec.split_once(':') {
        let (b, step) = rest.split_once(':').ok_or_else(|| bad("a range needs three numbers"))?;
        let num = |s: &str| s.trim().parse::<f64>().map_err(|_| bad(&format!("`{s}` is not a number")));
        let (a, b, step) = (num(a)?, num(b)?, num(step)?);
        if !(step > 0.0 && b >= a && a.is_finite() && b.is_finite()) {
            return Err(bad("the step must be positive and STOP >= START"));
        }
        let n = ((b - a) / step + 1e-9).floor() as usize;
        if n > 10_000 {
            return Err(bad("more than 10,000 points"));
        }
        // Values as a + k step, rounded to the step's decimals so 0.1 * 3 reads 0.3.
        Ok((0..=n).map(|k| ((a + k as f64 * step) * 1e9).round() / 1e9).collect())
    } else {
        spec.split(',').map(|s| s.trim().parse::<f64>().map_err(|_| bad(&format!("`{s}` is not a number")))).collect()
    }
}

/// Runs the single-factor experiment: for each seed the tube is filled once (the
/// document's stages up to `fill`, with its surface energy, 0 by default) and every
/// surface energy in `values` branches from that settled fill through the lift and the
/// settling (the cohesion acts where the pile forms; the packing in the tube is common
/// to all points of a seed, so the points differ by the surface energy alone). Points
/// run `jobs` at a time, one thread each; a point that fails is recorded with its
/// reason and the sweep goes on. Each point writes its pile into
/// `out/gamma-<value>/seed-<seed>/`.
pub fn sweep(
    base: &Model,
    values: &[f64],
    seeds: &[u64],
    out: &Path,
    jobs: usize,
    note: &(dyn Fn(&str) + Sync),
) -> Result<Vec<SweepPoint>, RunError> {
    let mut single = base.clone();
    single.set("run.threads", 1.0)?;
    single.set("output.every", 0.0)?;
    let fill_stage = single.scene().stages.first().map(|s| s.name.clone()).unwrap_or_else(|| "run".into());
    // The fills, one per seed.
    let fills: Vec<Result<(Model, PathBuf), String>> = parallel(seeds.len(), jobs, |k| {
        let mut m = single.clone();
        m.set_seed(seeds[k]).map_err(|e| e.to_string())?;
        let dir = out.join(format!("fill-seed-{}", seeds[k]));
        m.set_value("output.dir", toml::Value::String(dir.display().to_string())).map_err(|e| e.to_string())?;
        let mut exp = Experiment::new(m.clone()).map_err(|e| e.to_string())?;
        in_pool(&mut exp, |exp| exp.run_through(Some(&fill_stage), |_, _| {})).map_err(|e| e.to_string())?;
        note(&format!("seed {}: filled", seeds[k]));
        Ok((m, dir.join(format!("after-{fill_stage}.ckpt"))))
    });
    let tasks: Vec<(usize, f64)> = (0..seeds.len()).flat_map(|s| values.iter().map(move |&v| (s, v))).collect();
    let points = parallel(tasks.len(), jobs, |t| {
        let (s, value) = tasks[t];
        let started = std::time::Instant::now();
        let mut point = SweepPoint {
            surface_energy: value,
            seed: seeds[s],
            slices_deg: Vec::new(),
            mean_deg: f64::NAN,
            silhouette_mean_deg: f64::NAN,
            error: None,
            seconds: 0.0,
        };
        let run = || -> Result<PileOutcome, String> {
            let (fill_model, state) = fills[s].as_ref().map_err(|e| format!("the fill failed: {e}"))?;
            let mut m = fill_model.clone();
            m.set(SURFACE_ENERGY, value).map_err(|e| e.to_string())?;
            let dir = out.join(format!("gamma-{value}")).join(format!("seed-{}", seeds[s]));
            m.set_value("output.dir", toml::Value::String(dir.display().to_string())).map_err(|e| e.to_string())?;
            let mut exp = Experiment::new(m).map_err(|e| e.to_string())?;
            exp.branch(state).map_err(|e| e.to_string())?;
            let outcome = run_pile(&mut exp, |_, _| {}).map_err(|e| e.to_string())?;
            write_pile(&dir, &outcome).map_err(|e| e.to_string())?;
            Ok(outcome)
        };
        match run() {
            Ok(o) => {
                point.slices_deg = o.angle.slices.slices.iter().map(|s| s.angle_deg).collect();
                point.mean_deg = o.angle.slices.mean_deg;
                point.silhouette_mean_deg = o.angle.silhouette.mean_deg;
            }
            Err(e) => point.error = Some(e),
        }
        point.seconds = started.elapsed().as_secs_f64();
        note(&format!(
            "surface energy {value} J/m^2, seed {}: {}",
            seeds[s],
            point.error.as_deref().map_or_else(|| format!("{:.2} deg", point.mean_deg), |e| format!("failed: {e}"))
        ));
        point
    });
    Ok(points)
}

/// The sweep as the study's Table 3: per surface energy the slice angles (first
/// seed), the mean over seeds, their spread, the relative error against the
/// measurement and the study's simulated mean. CSV text.
pub fn sweep_table(points: &[SweepPoint]) -> String {
    let study = study_angles();
    // Points come seed by seed: sort before dropping repeats, one row per value.
    let mut values: Vec<f64> = points.iter().map(|p| p.surface_energy).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    let mut out = String::from(
        "surface_energy_j_m2,slice_0,slice_60,slice_120,slice_180,slice_240,slice_300,mean_deg,seed_std_deg,silhouette_mean_deg,seeds,failed,relative_error_pct,study_mean_deg\n",
    );
    for v in values {
        let at: Vec<&SweepPoint> = points.iter().filter(|p| p.surface_energy == v).collect();
        let ok: Vec<f64> = at.iter().filter(|p| p.error.is_none()).map(|p| p.mean_deg).collect();
        let mean = ok.iter().sum::<f64>() / ok.len().max(1) as f64;
        let std = if ok.len() > 1 { (ok.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (ok.len() - 1) as f64).sqrt() } else { 0.0 };
        let slices = at.iter().find(|p| p.error.is_none()).map(|p| p.slices_deg.clone()).unwrap_or_default();
        let sil: Vec<f64> = at.iter().filter(|p| p.error.is_none()).map(|p| p.silhouette_mean_deg).collect();
        let sil = if sil.is_empty() { String::new() } else { format!("{:.3}", sil.iter().sum::<f64>() / sil.len() as f64) };
        let slice = |k: usize| slices.get(k).map_or(String::new(), |a| format!("{a:.3}"));
        let study_mean = study
            .simulated
            .iter()
            .find(|s| (s.surface_energy_j_m2 - v).abs() < 1e-9)
            .map_or(String::new(), |s| format!("{:.3}", s.mean_deg));
        let (mean_s, err_s) = if ok.is_empty() {
            (String::new(), String::new())
        } else {
            (format!("{mean:.3}"), format!("{:.3}", 100.0 * (mean - study.measured_mean_deg).abs() / study.measured_mean_deg))
        };
        out.push_str(&format!(
            "{v},{},{},{},{},{},{},{mean_s},{std:.3},{sil},{},{},{err_s},{study_mean}\n",
            slice(0),
            slice(1),
            slice(2),
            slice(3),
            slice(4),
            slice(5),
            ok.len(),
            at.len() - ok.len()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registry() -> ModelRegistry {
        let mut r = ModelRegistry::with_core();
        dem_jkr::register(r.effects_mut());
        dem_geometry::register(&mut r);
        dem_bonds::register(&mut r);
        r
    }

    #[test]
    fn the_shipped_pile_document_reads_with_its_stages_and_surface_energy() {
        let m = default_model(&registry()).unwrap();
        let stages: Vec<&str> = m.scene().stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(stages, ["fill", "lift", "settle"]);
        assert_eq!(m.get(SURFACE_ENERGY).unwrap(), 0.0);
        assert!(m.params().iter().any(|p| p.path == SURFACE_ENERGY && p.info.max >= 0.9));
        let mut sticky = m.clone();
        sticky.set(SURFACE_ENERGY, 0.9).unwrap();
        assert_ne!(sticky.hash(), m.hash());
        // The sweep moves the grains' surface energy, not the tube's: the tube holds a
        // law of its own, listed by path and settable like any other.
        let tube = "wall.tube.contact.cohesion.surface_energy";
        assert_eq!((sticky.get(tube).unwrap(), m.params().iter().filter(|p| p.path == tube).count()), (0.0, 1));
        sticky.set(tube, 0.05).unwrap();
        assert_eq!(sticky.get(tube).unwrap(), 0.05);
        // The slices measure about the tube's axis, from the plate.
        let c = stacking_config(&m);
        assert_eq!(c.slices.axis, Some([0.0, 0.0]));
        assert_eq!(c.slices.base_height, Some(0.0));
    }

    #[test]
    fn the_study_angles_come_from_the_shipped_tables() {
        let s = study_angles();
        assert_eq!(s.measured_mean_deg, 29.156);
        assert_eq!(s.simulated.len(), 10);
        assert_eq!((s.simulated[9].surface_energy_j_m2, s.simulated[9].mean_deg), (0.9, 27.614));
    }

    #[test]
    fn sweep_values_parse_as_ranges_and_lists() {
        assert_eq!(parse_values("0:0.9:0.1").unwrap(), vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]);
        assert_eq!(parse_values("0.2, 0.5").unwrap(), vec![0.2, 0.5]);
        assert!(parse_values("0:1:0").unwrap_err().contains("START:STOP:STEP"));
        assert!(parse_values("a,b").is_err());
    }
}
