//! Synthetic measurements with a hidden effect (`straw synth`): the model run with the
//! hidden values set, on another packing seed set and another time step (and, if asked,
//! another particle count) than the fitted model uses, so a diagnosis of them is not an
//! "inverse crime"; the pile observables of the truth runs averaged, plus one
//! instrument-like error per value (about +-1 degree on angles, a fraction of a grain on
//! lengths), written in the measurement format.
//!
//! The uncertainty written with each value is `sqrt(noise^2 + s^2 / m)`: the instrument
//! noise and the pile-to-pile spread `s` of the `m` truth piles, what an experimenter
//! who repeated the test `m` times would report.

use std::path::PathBuf;

use dem_analysis::MeasurementSet;
use dem_analysis::measurement::{Observable, format_label};
use dem_analysis::pile_observables::{PileObservableConfig, profile_name, slice_name};
use dem_analysis::replicates::replicate_stats;
use dem_core::model::Model;
use serde::Serialize;

use crate::diagnose::{PlannedRun, run_plan};

/// How to make the measurements.
#[derive(Clone, Debug)]
pub struct SynthSettings {
    /// The hidden values: (path, value).
    pub hidden: Vec<(String, f64)>,
    /// Packing seeds of the truth runs (none of the fitted model's).
    pub seeds: Vec<u64>,
    /// Instrument noise on angles [deg].
    pub noise_deg: f64,
    /// Instrument noise on lengths (height, footprint, profile) [m].
    pub noise_length: f64,
    /// Time step of the truth runs as a factor of the document's.
    pub dt_factor: f64,
    /// Particle count of the truth runs as a factor of the document's (first source).
    pub count_factor: Option<f64>,
    /// Seed of the instrument noise.
    pub noise_seed: u64,
    /// Runs at once.
    pub jobs: usize,
    /// The run cache.
    pub cache_dir: Option<PathBuf>,
    /// How the piles are measured.
    pub observables: PileObservableConfig,
    /// Which observables to write: `angle.mean`, `angle.slices`, `pile.height`,
    /// `pile.footprint_radius`, `pile.profile` (default all).
    pub write: Vec<String>,
}

impl SynthSettings {
    /// Three truth seeds (1001-1003), 1 degree, 0.2 mm, 0.9 of the time step.
    pub fn for_model(model: &Model) -> Self {
        let c = crate::compare::CompareSettings::for_model(model);
        SynthSettings {
            hidden: Vec::new(),
            seeds: vec![1001, 1002, 1003],
            noise_deg: 1.0,
            noise_length: 2e-4,
            dt_factor: 0.9,
            count_factor: None,
            noise_seed: 1,
            jobs: c.jobs,
            cache_dir: None,
            observables: c.observables,
            write: ["angle.mean", "angle.slices", "pile.height", "pile.footprint_radius", "pile.profile"].map(String::from).to_vec(),
        }
    }
}

/// What [`synth_pile`] did.
#[derive(Clone, Debug, Serialize)]
pub struct SynthInfo {
    /// The truth model's hash (one seed).
    pub truth_hash: String,
    /// Truth seeds that gave a pile.
    pub seeds_ok: Vec<u64>,
    /// Time step of the truth runs [s].
    pub dt: f64,
    /// Runs done now.
    pub runs_done: usize,
}

fn normal(state: &mut u64) -> f64 {
    let mut next = || {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (((z ^ (z >> 31)) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u, v) = (next(), next());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Runs the truth and writes its measurements; see the [module docs](self).
pub fn synth_pile(base: &Model, settings: &SynthSettings, note: &(dyn Fn(&str) + Sync)) -> anyhow::Result<(MeasurementSet, SynthInfo)> {
    anyhow::ensure!(!settings.seeds.is_empty(), "no truth seed");
    let mut truth = base.clone();
    for (p, v) in &settings.hidden {
        if truth.get(p).is_err() && p == crate::pile::SURFACE_ENERGY {
            let (m, _, _) = crate::diagnose::jkr_surface_energy().prepare(&truth)?;
            truth = m;
        }
        truth.set(p, *v).map_err(|e| anyhow::anyhow!("hidden {p} = {v}: {e}"))?;
    }
    let dt = truth.get("run.dt")? * settings.dt_factor;
    truth.set("run.dt", dt)?;
    if let Some(f) = settings.count_factor {
        let n = truth.get("particles.0.count")?;
        truth.set("particles.0.count", (n * f).round())?;
    }
    let runs_dir = settings.cache_dir.as_ref().map(|d| d.join("runs"));
    let runs: Vec<PlannedRun> = settings
        .seeds
        .iter()
        .map(|&s| {
            let model = crate::compare::replicate_model(&truth, s, runs_dir.as_deref())?;
            let key = crate::compare::run_key(&model, &settings.observables);
            Ok(PlannedRun { what: "truth".into(), seed: s, model, key })
        })
        .collect::<anyhow::Result<_>>()?;
    let out = run_plan(&runs, settings.jobs, settings.cache_dir.as_deref(), &|_| true, &settings.observables, note)?;
    let ok: Vec<(u64, &crate::compare::PileRun)> =
        settings.seeds.iter().zip(&out).filter_map(|(s, o)| o.run.as_ref().map(|r| (*s, r))).collect();
    anyhow::ensure!(
        !ok.is_empty(),
        "no truth seed gave a pile: {}",
        out.iter().filter_map(|o| o.error.clone()).collect::<Vec<_>>().join("; ")
    );
    let stats = replicate_stats(&ok.iter().map(|(_, r)| r.observables.values.clone()).collect::<Vec<_>>());
    let m = ok.len() as f64;
    let mut rng = settings.noise_seed ^ 0x5eed;
    let mut value = |name: &str, noise: f64| -> Option<(f64, f64)> {
        let s = stats.iter().find(|s| s.name == name)?;
        Some((s.mean + noise * normal(&mut rng), (noise * noise + s.std * s.std / m).sqrt()))
    };
    let first = &ok[0].1.observables;
    let footprint = first.get("pile.footprint_radius").unwrap_or(f64::INFINITY);
    let mut obs = Vec::new();
    for w in &settings.write {
        match w.as_str() {
            "angle.mean" => {
                if let Some((v, u)) = value("angle.mean", settings.noise_deg) {
                    obs.push(Observable::scalar("angle.mean", "stacking_angle", "deg", v, u));
                }
            }
            "angle.slices" => {
                let vals: Option<Vec<(f64, f64)>> =
                    (0..first.azimuths_deg.len()).map(|k| value(&slice_name(k), settings.noise_deg)).collect();
                if let Some(vals) = vals {
                    let labels = first.azimuths_deg.iter().map(|a| format_label(*a)).collect();
                    obs.push(Observable::vector(
                        "angle.slices",
                        "stacking_angle",
                        "deg",
                        labels,
                        vals.iter().map(|v| v.0).collect(),
                        vals.iter().map(|v| v.1).collect(),
                    )?);
                }
            }
            "pile.height" | "pile.footprint_radius" => {
                let kind = if w == "pile.height" { "pile_height" } else { "footprint_radius" };
                if let Some((v, u)) = value(w, settings.noise_length) {
                    obs.push(Observable::scalar(w, kind, "m", v, u));
                }
            }
            "pile.profile" => {
                let mut radii: Vec<f64> = first.profile_radii.iter().copied().filter(|r| *r <= 1.5 * footprint).collect();
                radii.sort_by(f64::total_cmp);
                let vals: Option<Vec<(f64, f64)>> = radii.iter().map(|r| value(&profile_name(*r), settings.noise_length)).collect();
                if let Some(vals) = vals.filter(|v| !v.is_empty()) {
                    obs.push(Observable::curve(
                        "pile.profile",
                        "height_profile",
                        ("m", "m"),
                        radii,
                        vals.iter().map(|v| v.0).collect(),
                        vals.iter().map(|v| v.1).collect(),
                    )?);
                }
            }
            other => anyhow::bail!(
                "unknown observable to write `{other}`; known: angle.mean, angle.slices, pile.height, pile.footprint_radius, pile.profile"
            ),
        }
    }
    let mut set = MeasurementSet::single(crate::compare::EXPERIMENT, obs);
    set.experiments[0].source = Some(format!(
        "synthetic: {} with {} (hidden), truth seeds {:?}, dt {dt:e} s, instrument noise {} deg and {} m (straw synth)",
        base.file(),
        settings.hidden.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", "),
        ok.iter().map(|o| o.0).collect::<Vec<_>>(),
        settings.noise_deg,
        settings.noise_length
    ));
    let info = SynthInfo {
        truth_hash: runs[0].model.hash(),
        seeds_ok: ok.iter().map(|o| o.0).collect(),
        dt,
        runs_done: out.iter().filter(|o| !o.cached && o.run.is_some()).count(),
    };
    Ok((set, info))
}
