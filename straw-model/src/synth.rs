//! Synthetic measurements with a hidden effect (`straw synth`): the model run with the
//! hidden values set, on another seed set and another time step (and, if asked,
//! another particle count) than the fitted model uses, so a diagnosis of them is not an
//! "inverse crime"; the observables of the truth runs averaged, plus one
//! instrument-like error per value, written in the measurement format.
//!
//! - **Piles** ([`crate::compare::EXPERIMENT`]): other packing seeds; about +-1 degree
//!   on angles, a fraction of a grain on lengths. The uncertainty written with each
//!   value is `sqrt(noise^2 + s^2 / m)`: the instrument noise and the pile-to-pile
//!   spread `s` of the `m` truth piles, what an experimenter who repeated the test `m`
//!   times would report.
//! - **Crushes** ([`crate::observed::CRUSH_EXPERIMENT`]): other seeds (in a crush the
//!   seed draws the bonds' strengths from the table's spreads, `bonds.sample_spread`);
//!   a load cell with an offset `load_offset` added to every load (a tare error, the
//!   same on every point) and independent noise `noise_load` per reading, and a
//!   displacement transducer with noise `noise_displacement`: a control point's load is
//!   read off by the slope of the mean curve there times a displacement error, and
//!   every displacement (peak, first breaks) gets one. The initial stiffness gets a
//!   relative error `noise_stiffness`. The uncertainty written is the root sum of
//!   squares of the instrument terms (the offset included, as a calibrated load cell's
//!   stated tare uncertainty) and `s^2 / m`.
//!
//! The time step of the truth runs is `dt_factor` times the document's: its `run.dt`,
//! or, for a document whose time step is derived (`run.safety` x the stable limit, as
//! the crush's), its `run.safety`.

use std::path::PathBuf;

use dem_analysis::MeasurementSet;
use dem_analysis::crush_observables::{CrushObservableConfig, curve_point_name, first_break_name};
use dem_analysis::measurement::{Observable, format_label};
use dem_analysis::pile_observables::{PileObservableConfig, profile_name, slice_name};
use dem_analysis::replicates::{ReplicateStat, replicate_stats};
use dem_core::model::Model;
use serde::Serialize;

use crate::diagnose::{PlannedRun, run_plan};
use crate::observed::{ExperimentKind, Measure, Observed};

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
    /// How the crushes are measured.
    pub crush: CrushObservableConfig,
    /// Load-cell noise per reading (crush) [N].
    pub noise_load: f64,
    /// Load-cell offset added to every load (crush) [N].
    pub load_offset: f64,
    /// Displacement noise (crush) [m].
    pub noise_displacement: f64,
    /// Relative noise on the initial stiffness (crush).
    pub noise_stiffness: f64,
    /// Which observables to write. Piles: `angle.mean`, `angle.slices`, `pile.height`,
    /// `pile.footprint_radius`, `pile.profile` (default all). Crushes: `load.curve`,
    /// `load.peak`, `load.peak_displacement`, `load.stiffness`, `load.drop.largest`,
    /// `break.first` (every group) or `break.first.<G>` (default `load.curve`,
    /// `load.peak`, `load.stiffness`, `break.first`).
    pub write: Vec<String>,
}

impl SynthSettings {
    /// Three truth seeds (1001-1003), 0.9 of the time step; piles: 1 degree, 0.2 mm;
    /// crushes: a load cell of 0.05 N noise and a 0.05 N offset, 5 um on
    /// displacements, 3 % on the stiffness.
    pub fn for_model(model: &Model) -> Self {
        let c = crate::compare::CompareSettings::for_model(model);
        let write: &[&str] = match ExperimentKind::of(model) {
            ExperimentKind::Pile => &["angle.mean", "angle.slices", "pile.height", "pile.footprint_radius", "pile.profile"],
            ExperimentKind::Crush => &["load.curve", "load.peak", "load.stiffness", "break.first"],
        };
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
            crush: c.crush,
            noise_load: 0.05,
            load_offset: 0.05,
            noise_displacement: 5e-6,
            noise_stiffness: 0.03,
            write: write.iter().map(|w| w.to_string()).collect(),
        }
    }
}

/// What [`synth_pile`] did.
#[derive(Clone, Debug, Serialize)]
pub struct SynthInfo {
    /// The truth model's hash (one seed).
    pub truth_hash: String,
    /// Truth seeds that gave a result.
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

/// [`synth_model`] under its first name (it makes crush measurements too).
pub fn synth_pile(base: &Model, settings: &SynthSettings, note: &(dyn Fn(&str) + Sync)) -> anyhow::Result<(MeasurementSet, SynthInfo)> {
    synth_model(base, settings, note)
}

/// Runs the truth and writes its measurements; see the [module docs](self).
pub fn synth_model(base: &Model, settings: &SynthSettings, note: &(dyn Fn(&str) + Sync)) -> anyhow::Result<(MeasurementSet, SynthInfo)> {
    anyhow::ensure!(!settings.seeds.is_empty(), "no truth seed");
    let mut truth = base.clone();
    let library = crate::diagnose::CandidateLibrary::shipped();
    for (p, v) in &settings.hidden {
        if truth.get(p).is_err()
            && let Some(c) = library.candidates.iter().find(|c| &c.path == p && c.enable.is_some())
        {
            let (m, _, _) = c.prepare(&truth)?;
            truth = m;
        }
        truth.set(p, *v).map_err(|e| anyhow::anyhow!("hidden {p} = {v}: {e}"))?;
    }
    let dt = match truth.get("run.dt") {
        Ok(dt) => {
            let dt = dt * settings.dt_factor;
            truth.set("run.dt", dt)?;
            dt
        }
        Err(_) => {
            // A derived time step: scale its safety factor.
            let safety = truth.get("run.safety").map_err(|e| anyhow::anyhow!("the time step of the truth runs: {e}"))?;
            truth.set("run.safety", safety * settings.dt_factor)?;
            truth.build().map_err(|e| anyhow::anyhow!("the truth model: {e}"))?.dt()
        }
    };
    if let Some(f) = settings.count_factor {
        let n = truth.get("particles.0.count")?;
        truth.set("particles.0.count", (n * f).round())?;
    }
    let measure = Measure::choose(&truth, &settings.observables, &settings.crush);
    let runs_dir = settings.cache_dir.as_ref().map(|d| d.join("runs"));
    let runs: Vec<PlannedRun> = settings
        .seeds
        .iter()
        .map(|&s| {
            let model = crate::compare::replicate_model(&truth, s, runs_dir.as_deref())?;
            let key = measure.key(&model);
            Ok(PlannedRun { what: "truth".into(), seed: s, model, key })
        })
        .collect::<anyhow::Result<_>>()?;
    let out = run_plan(&runs, settings.jobs, settings.cache_dir.as_deref(), &|_| true, measure, note)?;
    let ok: Vec<(u64, &Observed)> = settings.seeds.iter().zip(&out).filter_map(|(s, o)| o.run.as_ref().map(|r| (*s, r))).collect();
    anyhow::ensure!(
        !ok.is_empty(),
        "no truth seed gave a {}: {}",
        measure.kind().word(),
        out.iter().filter_map(|o| o.error.clone()).collect::<Vec<_>>().join("; ")
    );
    let stats = replicate_stats(&ok.iter().map(|(_, r)| r.values().to_vec()).collect::<Vec<_>>());
    let info = SynthInfo {
        truth_hash: runs[0].model.hash(),
        seeds_ok: ok.iter().map(|o| o.0).collect(),
        dt,
        runs_done: out.iter().filter(|o| !o.cached && o.run.is_some()).count(),
    };
    let hidden = settings.hidden.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", ");
    if let Some(first) = ok[0].1.crush() {
        let set = crush_set(base, settings, &stats, ok.len(), first, &hidden, &info)?;
        return Ok((set, info));
    }
    let Some(first) = ok[0].1.pile() else { anyhow::bail!("a truth run of another experiment than the first") };
    let m = ok.len() as f64;
    let mut rng = settings.noise_seed ^ 0x5eed;
    let mut value = |name: &str, noise: f64| -> Option<(f64, f64)> {
        let s = stats.iter().find(|s| s.name == name)?;
        Some((s.mean + noise * normal(&mut rng), (noise * noise + s.std * s.std / m).sqrt()))
    };
    let first = &first.observables;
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
        hidden,
        ok.iter().map(|o| o.0).collect::<Vec<_>>(),
        settings.noise_deg,
        settings.noise_length
    ));
    Ok((set, info))
}

/// The crush's measurements from the truth runs' statistics (module docs).
fn crush_set(
    base: &Model,
    settings: &SynthSettings,
    stats: &[ReplicateStat],
    runs: usize,
    first: &crate::observed::CrushObserved,
    hidden: &str,
    info: &SynthInfo,
) -> anyhow::Result<MeasurementSet> {
    let m = runs as f64;
    let mut rng = settings.noise_seed ^ 0x5eed;
    let stat = |name: &str| stats.iter().find(|s| s.name == name);
    let (nl, off, nd) = (settings.noise_load, settings.load_offset, settings.noise_displacement);
    let rss = |terms: &[f64]| terms.iter().map(|t| t * t).sum::<f64>().sqrt();
    let first = &first.observables;
    let mut obs = Vec::new();
    for w in &settings.write {
        match w.as_str() {
            "load.curve" => {
                let d = &first.control_points;
                let mean: Option<Vec<&ReplicateStat>> = d.iter().map(|&x| stat(&curve_point_name(x))).collect();
                let Some(mean) = mean.filter(|v| v.len() >= 2) else { continue };
                let mut y = Vec::new();
                let mut u = Vec::new();
                for k in 0..d.len() {
                    // The mean curve's slope at the point (central difference inside).
                    let (a, b) = (k.saturating_sub(1), (k + 1).min(d.len() - 1));
                    let slope = (mean[b].mean - mean[a].mean) / (d[b] - d[a]);
                    let e = nd * normal(&mut rng);
                    y.push(mean[k].mean + slope * e + off + nl * normal(&mut rng));
                    u.push(rss(&[nl, off, slope * nd, mean[k].std / m.sqrt()]));
                }
                obs.push(Observable::curve("load.curve", "load", ("m", "N"), d.clone(), y, u)?);
            }
            "load.peak" | "load.drop.largest" => {
                if let Some(s) = stat(w) {
                    let kind = if w == "load.peak" { "peak_load" } else { "load_drop" };
                    // The offset moves a peak's reading, not a drop's size.
                    let o = if w == "load.peak" { off } else { 0.0 };
                    obs.push(Observable::scalar(w, kind, "N", s.mean + o + nl * normal(&mut rng), rss(&[nl, o, s.std / m.sqrt()])));
                }
            }
            "load.stiffness" => {
                if let Some(s) = stat(w) {
                    let e = settings.noise_stiffness * s.mean.abs();
                    obs.push(Observable::scalar(w, "initial_stiffness", "N/m", s.mean + e * normal(&mut rng), rss(&[e, s.std / m.sqrt()])));
                }
            }
            "load.peak_displacement" => {
                if let Some(s) = stat(w) {
                    obs.push(Observable::scalar(w, "peak_displacement", "m", s.mean + nd * normal(&mut rng), rss(&[nd, s.std / m.sqrt()])));
                }
            }
            "break.first" => {
                for g in &first.groups {
                    let name = first_break_name(g);
                    if let Some(s) = stat(&name) {
                        let v = s.mean + nd * normal(&mut rng);
                        obs.push(Observable::scalar(&name, "first_break_displacement", "m", v, rss(&[nd, s.std / m.sqrt()])));
                    }
                }
            }
            other if other.starts_with("break.first.") => {
                let s = stat(other)
                    .ok_or_else(|| anyhow::anyhow!("no `{other}` in the truth runs: their groups are {}", first.groups.join(", ")))?;
                let v = s.mean + nd * normal(&mut rng);
                obs.push(Observable::scalar(other, "first_break_displacement", "m", v, rss(&[nd, s.std / m.sqrt()])));
            }
            other => anyhow::bail!(
                "unknown crush observable to write `{other}`; known: load.curve, load.peak, load.peak_displacement, load.stiffness, load.drop.largest, break.first, break.first.<G>"
            ),
        }
    }
    let mut set = MeasurementSet::single(crate::observed::CRUSH_EXPERIMENT, obs);
    set.experiments[0].source = Some(format!(
        "synthetic: {} with {} (hidden), truth seeds {:?}, dt {:e} s, load cell noise {} N and offset {} N, displacement noise {} m, stiffness noise {} (straw synth)",
        base.file(),
        hidden,
        info.seeds_ok,
        info.dt,
        nl,
        off,
        nd,
        settings.noise_stiffness
    ));
    Ok(set)
}
