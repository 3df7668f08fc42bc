//! Which missing effect explains a residual: the middle step of the missing-effect loop
//! (design: `shared/design/diagnosis.md`, steps 1 and 3 to 7 and 10).
//!
//! Generic: observables are named numbers, runs are vectors of them. The caller runs
//!
//! - the baseline at `R` replicate seeds ([`DiagnosisInput::baseline`], one row per seed);
//! - every candidate effect at its probe amplitude `h` with the **same seeds** (common
//!   random numbers: row `s` of [`Probe::plus`] has the packing of baseline row `s`);
//! - every baseline parameter (what re-tuning can absorb) the same way, at `+h` and
//!   optionally `-h` (a central difference).
//!
//! and [`diagnose`] does the rest:
//!
//! 1. **Noise.** Per measured observable `sigma_i^2 = sigma_m,i^2 + s_i^2 / R` (`s_i` the
//!    seed spread of one baseline run); the whitened residual `r0 = (y - mean M0) / sigma`.
//! 2. **Signatures.** `w_k = mean_s (M_k,s - M0,s) / h_k / sigma` (per seed differences,
//!    so the packing noise mostly cancels), and the same for the baseline parameters,
//!    the columns of `J`.
//! 3. **What re-tuning absorbs.** `P = I - J J^+` (an orthonormal basis of `J`'s span by
//!    modified Gram-Schmidt); `chi2_unabsorbed = |P r0|^2` is what no re-tuning of the
//!    baseline parameters can remove.
//! 4. **Score.** `w'_k = P w_k`, `g_k = w'_k . r0`, the step `theta_k = g_k / |w'_k|^2`
//!    clipped to what the bounds allow from the current value (an effect that is off sits
//!    at its lower bound, so it can only be switched on: one-sided). An effect whose
//!    allowed direction cannot produce the residual's direction scores zero. The score
//!    `z_k = |g_k| / |w'_k|` is the standard score of the chi^2 drop: under noise alone
//!    it is a standard normal's absolute value. A candidate is **claimed** when `z_k`
//!    reaches [`DiagnoseOptions::claim_z`], the unabsorbed residual is beyond noise, its
//!    own signature is beyond the seed noise (a probe that moved nothing but noise
//!    points in a random direction, and a large residual has a large projection on any
//!    direction). (Requiring the explained interval of step 5 to exclude zero as well was
//!    tried: it unclaims true effects near `claim_z`, whose one-sided bootstrap fits
//!    reach zero often.)
//!    The explained fraction is the predicted chi^2 drop `2 theta g - theta^2 |w'|^2`
//!    over `chi2_unabsorbed`.
//! 5. **Intervals.** A parametric bootstrap over the noise the data carry: the
//!    measurement (`sigma_m`), the baseline mean (`s / sqrt R`) and every signature (its
//!    per-seed spread over `sqrt R`) are redrawn; percentile intervals of the parameter
//!    and of the explained fraction, moved so that the replicates' median falls on the
//!    point estimate (the basic bootstrap's bias correction: a replicate adds noise to
//!    data that already carry it, which inflates its residual and biases its explained
//!    fraction low, so plain percentiles could end below their own point). Ties are
//!    called where the top intervals overlap.
//! 6. **Several effects.** Greedy forward selection over the projected signatures of the
//!    candidates whose signature is beyond the seed noise, each step a joint
//!    least-squares fit of the selected effects, while the next one's drop reaches
//!    `claim_z^2` and the bounds hold.
//! 7. **Identifiability.** Cosines between signatures (over the measured observables,
//!    whitened): a candidate nearly collinear with a baseline parameter is *confounded*;
//!    two nearly collinear candidates *cannot be told apart*. Each warning names the
//!    computed but unmeasured observable that would separate them most (whitened by one
//!    run's seed spread), or says no computed observable does.
//! 8. **Nothing explains it.** When the unabsorbed residual is beyond noise and what the
//!    selected effects leave still is, the answer is "unexplained, structured along" the
//!    observables that keep the largest residual, with the direction a new effect would
//!    have to push them.
//!
//! ```
//! use dem_analysis::diagnose::{DiagnoseOptions, DiagnosisInput, ObservableSpec, Probe, diagnose};
//! // Two observables; the truth has an effect that raises both by 2 per unit.
//! let obs = vec![ObservableSpec::measured("a", "deg", 12.0, 0.5), ObservableSpec::measured("b", "m", 4.0, 0.5)];
//! let baseline = vec![vec![10.0, 2.0], vec![10.2, 2.1], vec![9.8, 1.9]];
//! let plus: Vec<Vec<f64>> = baseline.iter().map(|r| vec![r[0] + 0.2, r[1] + 0.2]).collect();
//! let effect = Probe::new("effect", "x.y", "1", 0.0, (0.0, 10.0), 0.1, plus);
//! let input = DiagnosisInput { observables: obs, baseline, baseline_params: vec![], candidates: vec![effect] };
//! let d = diagnose(&input, &DiagnoseOptions::default()).unwrap();
//! assert_eq!(d.ranking[0].name, "effect");
//! assert!(d.ranking[0].claimed);
//! assert!((d.ranking[0].value_after - 1.0).abs() < 1e-9);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// One observable: a name, a unit and, when measured, the value and its standard
/// uncertainty. Unmeasured observables are computed by every run but enter only the
/// separation advice of the identifiability warnings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservableSpec {
    /// Name (`angle.mean`, `pile.profile.r10`).
    pub name: String,
    /// Unit.
    pub unit: String,
    /// The measured value and its standard uncertainty, when measured.
    pub measured: Option<(f64, f64)>,
}

impl ObservableSpec {
    /// A measured observable.
    pub fn measured(name: &str, unit: &str, value: f64, uncertainty: f64) -> Self {
        ObservableSpec { name: name.into(), unit: unit.into(), measured: Some((value, uncertainty)) }
    }
    /// A computed, unmeasured observable.
    pub fn computed(name: &str, unit: &str) -> Self {
        ObservableSpec { name: name.into(), unit: unit.into(), measured: None }
    }
}

/// A parameter probed at `value + amplitude` (and optionally `value - amplitude`) with
/// the baseline's seeds, one row per seed in the baseline's order, one column per
/// observable. A failed run is a row of NaN (that seed is left out of this signature).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// The effect's or parameter's name.
    pub name: String,
    /// Its parameter path.
    pub path: String,
    /// Units of the parameter.
    pub units: String,
    /// The parameter's value in the baseline (its lower bound for an effect that is off).
    pub value: f64,
    /// Bounds (min, max).
    pub bounds: (f64, f64),
    /// The probe amplitude `h` (> 0).
    pub amplitude: f64,
    /// Runs at `value + h`.
    pub plus: Vec<Vec<f64>>,
    /// Runs at `value - h` (a central difference), if any.
    pub minus: Option<Vec<Vec<f64>>>,
}

impl Probe {
    /// A probe with runs at `value + amplitude` only.
    pub fn new(name: &str, path: &str, units: &str, value: f64, bounds: (f64, f64), amplitude: f64, plus: Vec<Vec<f64>>) -> Self {
        Probe { name: name.into(), path: path.into(), units: units.into(), value, bounds, amplitude, plus, minus: None }
    }
}

/// What [`diagnose`] works on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagnosisInput {
    /// The observables, in the column order of every run.
    pub observables: Vec<ObservableSpec>,
    /// The baseline at the replicate seeds (rows: seeds).
    pub baseline: Vec<Vec<f64>>,
    /// Parameters of the baseline that re-tuning may move (their signatures span what
    /// re-tuning can absorb).
    pub baseline_params: Vec<Probe>,
    /// The candidate effects.
    pub candidates: Vec<Probe>,
}

/// Thresholds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DiagnoseOptions {
    /// Standard score from which a candidate is claimed (and the residual called beyond
    /// noise: `chi2 > dof + claim_z sqrt(2 dof)`). Default 3.
    pub claim_z: f64,
    /// |cosine| above which two signatures cannot be told apart. Default 0.95.
    pub collinear: f64,
    /// Bootstrap replicates for the intervals. Default 400.
    pub bootstrap: usize,
    /// Seed of the bootstrap's random numbers.
    pub rng_seed: u64,
    /// Confidence of the intervals. Default 0.95.
    pub confidence: f64,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions { claim_z: 3.0, collinear: 0.95, bootstrap: 400, rng_seed: 17, confidence: 0.95 }
    }
}

/// One measured observable as the diagnosis sees it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservableResidual {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Measured value.
    pub measured: f64,
    /// Measurement uncertainty.
    pub measured_uncertainty: f64,
    /// Baseline mean over the seeds.
    pub baseline: f64,
    /// Seed spread of one baseline run.
    pub seed_std: f64,
    /// `sqrt(sigma_m^2 + s^2 / R)`.
    pub sigma: f64,
    /// `(measured - baseline) / sigma`.
    pub whitened: f64,
    /// What is left of it after re-tuning the baseline parameters (`P r0`).
    pub unabsorbed: f64,
}

/// A candidate's effect on one measured observable at its estimated parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservableEffect {
    /// Observable name.
    pub observable: String,
    /// Unit.
    pub unit: String,
    /// The change the effect makes at its estimated step [observable unit].
    pub change: f64,
    /// Whitened residual before (baseline as it is).
    pub before: f64,
    /// Whitened residual after the effect and a re-tuning of the baseline parameters.
    pub after: f64,
}

/// One candidate's score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CandidateScore {
    /// Name.
    pub name: String,
    /// Parameter path.
    pub path: String,
    /// Parameter units.
    pub units: String,
    /// Value in the baseline.
    pub value: f64,
    /// Bounds.
    pub bounds: (f64, f64),
    /// Probe amplitude.
    pub amplitude: f64,
    /// Seeds whose pairs were usable.
    pub pairs: usize,
    /// Standard score of the chi^2 drop (0 when the allowed direction cannot help).
    pub z: f64,
    /// Whether the allowed direction of the parameter can produce the residual's.
    pub feasible: bool,
    /// Claimed as explaining the residual.
    pub claimed: bool,
    /// Predicted chi^2 drop at the estimated step (linear).
    pub chi2_drop: f64,
    /// `chi2_drop / chi2_unabsorbed`.
    pub explained_fraction: f64,
    /// Interval of the explained fraction.
    pub explained_interval: (f64, f64),
    /// The parameter's estimated value (linear, clipped to the bounds).
    pub value_after: f64,
    /// Its interval.
    pub value_interval: (f64, f64),
    /// Part of the signature's norm^2 that re-tuning absorbs (1: all of it).
    pub absorbed_fraction: f64,
    /// How much correlations between the observables inflate the noise along this
    /// signature (1: independent): the variance over the baseline seeds of the projection
    /// of each run onto the whitened, re-tuned signature, against what independent
    /// observables would give (at least 1). `z` is divided by its square root and the
    /// intervals widened by it (the slices and their mean, or neighbouring profile points,
    /// move together and must not count as independent evidence).
    pub design_effect: f64,
    /// The signature's standard score against its own seed noise (how clearly the probe
    /// moved anything; `None` with one seed).
    pub signature_z: Option<f64>,
    /// The signature per measured observable [unit per parameter unit], not whitened.
    pub signature: Vec<f64>,
    /// Per measured observable: change, residual before and after.
    pub breakdown: Vec<ObservableEffect>,
}

/// A warning of the diagnosis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Warning {
    /// A candidate's signature nearly collinear with a baseline parameter's.
    Confounded {
        /// The candidate.
        candidate: String,
        /// The baseline parameter.
        parameter: String,
        /// |cosine|.
        cosine: f64,
        /// The computed observable that would separate them, if any.
        separated_by: Option<String>,
        /// The sentence.
        message: String,
    },
    /// Two candidates' signatures nearly collinear.
    Indistinguishable {
        /// One candidate.
        a: String,
        /// The other.
        b: String,
        /// |cosine|.
        cosine: f64,
        /// The computed observable that would separate them, if any.
        separated_by: Option<String>,
        /// The sentence.
        message: String,
    },
    /// The residual is beyond noise and no candidate (or selection) explains it.
    Unexplained {
        /// The observables that keep the largest residual, with their whitened value.
        along: Vec<(String, f64)>,
        /// The sentence.
        message: String,
    },
    /// Anything else worth saying (one seed, a probe that moved nothing, ties).
    Note {
        /// The sentence.
        message: String,
    },
}

impl Warning {
    /// The sentence.
    pub fn message(&self) -> &str {
        match self {
            Warning::Confounded { message, .. }
            | Warning::Indistinguishable { message, .. }
            | Warning::Unexplained { message, .. }
            | Warning::Note { message } => message,
        }
    }
}

/// An effect of the forward selection with its jointly fitted value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selected {
    /// Name.
    pub name: String,
    /// Parameter path.
    pub path: String,
    /// Jointly fitted value (linear).
    pub value: f64,
    /// chi^2 left after this step (with re-tuning).
    pub chi2_after: f64,
}

/// The result of [`diagnose`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// Replicate seeds of the baseline.
    pub seeds: usize,
    /// The measured observables.
    pub observables: Vec<ObservableResidual>,
    /// `|r0|^2`.
    pub chi2: f64,
    /// Measured observables.
    pub dof: usize,
    /// `|P r0|^2`.
    pub chi2_unabsorbed: f64,
    /// Degrees of freedom left after re-tuning (observables - rank of J).
    pub dof_unabsorbed: usize,
    /// Whether the unabsorbed residual is beyond noise.
    pub beyond_noise: bool,
    /// Candidates, best first (by chi^2 drop).
    pub ranking: Vec<CandidateScore>,
    /// The forward selection (claimed effects, jointly fitted).
    pub selection: Vec<Selected>,
    /// chi^2 left after the selection.
    pub chi2_after_selection: f64,
    /// |cosine| between candidate signatures (after projection), ranking order.
    pub cosines: Vec<Vec<f64>>,
    /// Warnings.
    pub warnings: Vec<Warning>,
    /// One sentence: what the diagnosis found.
    pub verdict: String,
}

fn invalid(what: &str, problem: String, fix: &str) -> AnalysisError {
    AnalysisError::Invalid { what: what.into(), problem, fix: fix.into() }
}

/// Mean and sample standard deviation of the finite values.
fn mean_std(v: impl Iterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, 0.0, 0);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let s = if n > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
    (m, s, n)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm2(a: &[f64]) -> f64 {
    dot(a, a)
}

/// An orthonormal basis of the span of `cols` (modified Gram-Schmidt; a column whose
/// remainder is below 1e-9 of its norm adds nothing).
fn basis(cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut q: Vec<Vec<f64>> = Vec::new();
    for c in cols {
        let n0 = norm2(c).sqrt();
        if n0 == 0.0 || !n0.is_finite() {
            continue;
        }
        let mut v = c.clone();
        for _ in 0..2 {
            for b in &q {
                let p = dot(&v, b);
                v.iter_mut().zip(b).for_each(|(x, y)| *x -= p * y);
            }
        }
        let n = norm2(&v).sqrt();
        if n > 1e-9 * n0 {
            q.push(v.into_iter().map(|x| x / n).collect());
        }
    }
    q
}

/// `x - Q Q^T x`.
fn project_out(q: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    let mut v = x.to_vec();
    for b in q {
        let p = dot(&v, b);
        v.iter_mut().zip(b).for_each(|(x, y)| *x -= p * y);
    }
    v
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let d = (norm2(a) * norm2(b)).sqrt();
    if d > 0.0 { dot(a, b) / d } else { 0.0 }
}

/// splitmix64 with Box-Muller normals (deterministic, no dependency).
struct Rng(u64, Option<f64>);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        if let Some(z) = self.1.take() {
            return z;
        }
        let (u, v) = (self.uniform(), self.uniform());
        let r = (-2.0 * u.ln()).sqrt();
        let t = std::f64::consts::TAU * v;
        self.1 = Some(r * t.sin());
        r * t.cos()
    }
}

/// A probe's per-observable signature (mean over seed pairs, per unit of parameter),
/// its standard error and the number of usable pairs.
fn signature(p: &Probe, baseline: &[Vec<f64>], n: usize) -> Result<(Vec<f64>, Vec<f64>, usize)> {
    let what = format!("probe `{}`", p.name);
    if !(p.amplitude > 0.0 && p.amplitude.is_finite()) {
        return Err(invalid(&what, format!("amplitude {} is not positive", p.amplitude), "give a probe amplitude > 0"));
    }
    if p.plus.len() != baseline.len() || p.minus.as_ref().is_some_and(|m| m.len() != baseline.len()) {
        return Err(invalid(
            &what,
            format!("{} rows for {} baseline seeds", p.plus.len(), baseline.len()),
            "run every probe at every baseline seed (common random numbers)",
        ));
    }
    let mut per_seed: Vec<Vec<f64>> = Vec::new();
    for s in 0..baseline.len() {
        let plus = &p.plus[s];
        if plus.len() != n {
            return Err(invalid(&what, format!("row {s} has {} values for {n} observables", plus.len()), "one value per observable"));
        }
        let d: Vec<f64> = match &p.minus {
            Some(m) => (0..n).map(|i| (plus[i] - m[s][i]) / (2.0 * p.amplitude)).collect(),
            None => (0..n).map(|i| (plus[i] - baseline[s][i]) / p.amplitude).collect(),
        };
        if d.iter().all(|x| x.is_finite()) {
            per_seed.push(d);
        }
    }
    let pairs = per_seed.len();
    if pairs == 0 {
        return Err(invalid(&what, "no seed has both runs".into(), "check the failed runs of this probe"));
    }
    let mut mean = vec![0.0; n];
    let mut se = vec![0.0; n];
    for i in 0..n {
        let (m, s, k) = mean_std(per_seed.iter().map(|r| r[i]));
        mean[i] = m;
        se[i] = s / (k as f64).sqrt();
    }
    Ok((mean, se, pairs))
}

/// The design effect of the whitened direction `a` over the used observables (see
/// [`CandidateScore::design_effect`]); 1 with fewer than three seeds.
fn design_effect(baseline: &[Vec<f64>], used: &[usize], sigma: &[f64], a: &[f64], obs: &[ObservableResidual]) -> f64 {
    let t: Vec<f64> = baseline
        .iter()
        .map(|row| used.iter().zip(sigma).zip(a).map(|((&i, s), ai)| ai * row[i] / s).sum::<f64>())
        .filter(|v| v.is_finite())
        .collect();
    let r = t.len();
    if r < 3 {
        return 1.0;
    }
    let m = t.iter().sum::<f64>() / r as f64;
    let var = t.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (r - 1) as f64;
    let indep: f64 = a.iter().zip(obs).map(|(ai, o)| (ai * o.seed_std / o.sigma).powi(2)).sum();
    if indep > 0.0 && var.is_finite() { (var / indep).max(1.0) } else { 1.0 }
}

/// The linear fit of one projected signature against a residual.
struct Fit {
    step: f64,
    drop: f64,
    z: f64,
    feasible: bool,
}

fn fit_one(wp: &[f64], r: &[f64], lo: f64, hi: f64) -> Fit {
    let n2 = norm2(wp);
    let g = dot(wp, r);
    if n2 <= 0.0 || !n2.is_finite() {
        return Fit { step: 0.0, drop: 0.0, z: 0.0, feasible: false };
    }
    let step = (g / n2).clamp(lo, hi);
    let feasible = step != 0.0;
    let drop = (2.0 * step * g - step * step * n2).max(0.0);
    Fit { step, drop, z: if feasible { g.abs() / n2.sqrt() } else { 0.0 }, feasible }
}

/// The `qa` and `qb` percentiles of `v`, moved by `at` minus its median.
fn centred_percentiles(v: &mut [f64], at: f64, qa: f64, qb: f64) -> (f64, f64) {
    let shift = at - percentile(v, 0.5);
    (percentile(v, qa) + shift, percentile(v, qb) + shift)
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let k = (q * (v.len() - 1) as f64).round() as usize;
    v[k.min(v.len() - 1)]
}

/// Runs the diagnosis; see the [module docs](self).
///
/// Errors when no observable is measured, the runs have the wrong shape, or a probe has
/// no usable seed pair.
pub fn diagnose(input: &DiagnosisInput, opts: &DiagnoseOptions) -> Result<Diagnosis> {
    let n = input.observables.len();
    let r_seeds = input.baseline.len();
    if r_seeds == 0 {
        return Err(invalid("baseline", "no run".into(), "run the baseline at one seed at least (three or more for the seed noise)"));
    }
    for (s, row) in input.baseline.iter().enumerate() {
        if row.len() != n {
            return Err(invalid("baseline", format!("row {s} has {} values for {n} observables", row.len()), "one value per observable"));
        }
    }
    let meas: Vec<usize> = (0..n).filter(|&i| input.observables[i].measured.is_some()).collect();
    let mut warnings = Vec::new();
    // Baseline statistics over all observables.
    let stats: Vec<(f64, f64, usize)> = (0..n).map(|i| mean_std(input.baseline.iter().map(|r| r[i]))).collect();
    let mut observables = Vec::new();
    let mut used = Vec::new();
    for &i in &meas {
        let o = &input.observables[i];
        let (y, sm) = o.measured.unwrap_or_default();
        let (m, s, k) = stats[i];
        let sigma = (sm * sm + s * s / k.max(1) as f64).sqrt();
        if !(sigma > 0.0 && m.is_finite() && y.is_finite()) {
            warnings.push(Warning::Note {
                message: format!("{} left out: no uncertainty (measurement and seed noise both 0) or no finite baseline value", o.name),
            });
            continue;
        }
        used.push(i);
        observables.push(ObservableResidual {
            name: o.name.clone(),
            unit: o.unit.clone(),
            measured: y,
            measured_uncertainty: sm,
            baseline: m,
            seed_std: s,
            sigma,
            whitened: (y - m) / sigma,
            unabsorbed: 0.0,
        });
    }
    if used.is_empty() {
        return Err(invalid(
            "measurements",
            "no measured observable is among the computed ones".into(),
            "measure at least one observable the runs compute",
        ));
    }
    if r_seeds < 2 {
        warnings.push(Warning::Note {
            message: "one seed: no seed noise is known; intervals hold the measurement noise only (run 3 or more seeds)".into(),
        });
    }
    let sig_of: Vec<f64> = observables.iter().map(|o| o.sigma).collect();
    let r0: Vec<f64> = observables.iter().map(|o| o.whitened).collect();
    let whiten = |v: &[f64]| -> Vec<f64> { used.iter().zip(&sig_of).map(|(&i, s)| v[i] / s).collect() };
    // Scale of every computed observable for the separation advice: one run's seed
    // spread, or the measurement's sigma where measured.
    let scale: Vec<f64> = (0..n)
        .map(|i| match used.iter().position(|&u| u == i) {
            Some(k) => sig_of[k],
            None => stats[i].1.max(1e-12 * stats[i].0.abs()).max(f64::MIN_POSITIVE),
        })
        .collect();

    let base_sigs: Vec<(Vec<f64>, Vec<f64>, usize)> =
        input.baseline_params.iter().map(|p| signature(p, &input.baseline, n)).collect::<Result<_>>()?;
    let cand_sigs: Vec<(Vec<f64>, Vec<f64>, usize)> =
        input.candidates.iter().map(|p| signature(p, &input.baseline, n)).collect::<Result<_>>()?;
    let j: Vec<Vec<f64>> = base_sigs.iter().map(|(m, _, _)| whiten(m)).collect();
    let q = basis(&j);
    let pr0 = project_out(&q, &r0);
    for (o, u) in observables.iter_mut().zip(&pr0) {
        o.unabsorbed = *u;
    }
    let chi2 = norm2(&r0);
    let chi2_unabsorbed = norm2(&pr0);
    let dof = used.len();
    let dof_unabsorbed = dof.saturating_sub(q.len());
    let beyond = |c: f64, d: usize| d > 0 && c > d as f64 + opts.claim_z * (2.0 * d as f64).sqrt();
    let beyond_noise = beyond(chi2_unabsorbed, dof_unabsorbed);

    // Scores.
    let wk: Vec<Vec<f64>> = cand_sigs.iter().map(|(m, _, _)| whiten(m)).collect();
    let wpk: Vec<Vec<f64>> = wk.iter().map(|w| project_out(&q, w)).collect();
    let range = |p: &Probe| (p.bounds.0 - p.value, p.bounds.1 - p.value);
    let fits: Vec<Fit> = input
        .candidates
        .iter()
        .zip(&wpk)
        .map(|(p, wp)| {
            let (lo, hi) = range(p);
            fit_one(wp, &pr0, lo, hi)
        })
        .collect();

    // Parametric bootstrap.
    let mut rng = Rng(opts.rng_seed, None);
    let nc = input.candidates.len();
    let mut boot_value: Vec<Vec<f64>> = vec![Vec::new(); nc];
    let mut boot_frac: Vec<Vec<f64>> = vec![Vec::new(); nc];
    for _ in 0..opts.bootstrap {
        let rb: Vec<f64> = observables
            .iter()
            .map(|o| {
                let noise_m = rng.normal() * o.measured_uncertainty;
                let noise_s = rng.normal() * o.seed_std / (r_seeds as f64).sqrt();
                (o.measured + noise_m - o.baseline - noise_s) / o.sigma
            })
            .collect();
        let jb: Vec<Vec<f64>> = base_sigs
            .iter()
            .map(|(m, se, _)| used.iter().zip(&sig_of).map(|(&i, s)| (m[i] + rng.normal() * se[i]) / s).collect())
            .collect();
        let qb = basis(&jb);
        let prb = project_out(&qb, &rb);
        let cb = norm2(&prb).max(f64::MIN_POSITIVE);
        for (k, p) in input.candidates.iter().enumerate() {
            let (m, se, _) = &cand_sigs[k];
            let w: Vec<f64> = used.iter().zip(&sig_of).map(|(&i, s)| (m[i] + rng.normal() * se[i]) / s).collect();
            let (lo, hi) = range(p);
            let f = fit_one(&project_out(&qb, &w), &prb, lo, hi);
            boot_value[k].push(p.value + f.step);
            boot_frac[k].push(f.drop / cb);
        }
    }
    let (qa, qb) = ((1.0 - opts.confidence) / 2.0, 1.0 - (1.0 - opts.confidence) / 2.0);

    // How far each probe's signature lies beyond the seed noise of its per-seed
    // differences (chi^2 with dof = observables, as a standard score; none with one seed).
    let sig_zs: Vec<Option<f64>> = cand_sigs
        .iter()
        .map(|(m, se, _)| {
            (r_seeds > 1).then(|| {
                let c: f64 = used
                    .iter()
                    .map(|&i| {
                        if se[i] > 0.0 {
                            (m[i] / se[i]).powi(2)
                        } else if m[i] != 0.0 {
                            1e6
                        } else {
                            0.0
                        }
                    })
                    .sum();
                (c - used.len() as f64) / (2.0 * used.len() as f64).sqrt()
            })
        })
        .collect();
    let signature_beyond_noise = |k: usize| sig_zs[k].is_none_or(|z| z > opts.claim_z);

    let mut ranking: Vec<CandidateScore> = Vec::new();
    for (k, p) in input.candidates.iter().enumerate() {
        let (m, _, pairs) = &cand_sigs[k];
        let f = &fits[k];
        let sig_z = sig_zs[k];
        let nw = norm2(&wk[k]);
        let after = project_out(&q, &r0.iter().zip(&wk[k]).map(|(r, w)| r - f.step * w).collect::<Vec<_>>());
        let breakdown = observables
            .iter()
            .enumerate()
            .map(|(t, o)| ObservableEffect {
                observable: o.name.clone(),
                unit: o.unit.clone(),
                change: f.step * m[used[t]],
                before: o.whitened,
                after: after[t],
            })
            .collect();
        let (mut bv, mut bf) = (boot_value[k].clone(), boot_frac[k].clone());
        let de = design_effect(&input.baseline, &used, &sig_of, &wpk[k], &observables);
        let z = f.z / de.sqrt();
        let widen = |(lo, hi): (f64, f64), at: f64, clip: (f64, f64)| {
            ((at - de.sqrt() * (at - lo)).max(clip.0), (at + de.sqrt() * (hi - at)).min(clip.1))
        };
        let frac = if chi2_unabsorbed > 0.0 { f.drop / chi2_unabsorbed } else { 0.0 };
        let explained_interval =
            if bf.is_empty() { (f64::NAN, f64::NAN) } else { widen(centred_percentiles(&mut bf, frac, qa, qb), frac, (0.0, 1.0)) };
        let claimed = beyond_noise && z >= opts.claim_z && signature_beyond_noise(k);
        let value_after = p.value + f.step;
        ranking.push(CandidateScore {
            name: p.name.clone(),
            path: p.path.clone(),
            units: p.units.clone(),
            value: p.value,
            bounds: p.bounds,
            amplitude: p.amplitude,
            pairs: *pairs,
            z,
            feasible: f.feasible,
            claimed,
            chi2_drop: f.drop,
            explained_fraction: frac,
            explained_interval,
            value_after,
            value_interval: if bv.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                widen(centred_percentiles(&mut bv, value_after, qa, qb), value_after, p.bounds)
            },
            design_effect: de,
            absorbed_fraction: if nw > 0.0 { 1.0 - norm2(&wpk[k]) / nw } else { 0.0 },
            signature_z: sig_z,
            signature: used.iter().map(|&i| m[i]).collect(),
            breakdown,
        });
    }
    let mut order: Vec<usize> = (0..nc).collect();
    order.sort_by(|&a, &b| ranking[b].chi2_drop.total_cmp(&ranking[a].chi2_drop).then(ranking[b].z.total_cmp(&ranking[a].z)));
    let ranking: Vec<CandidateScore> = order.iter().map(|&k| ranking[k].clone()).collect();
    let wpk_r: Vec<&Vec<f64>> = order.iter().map(|&k| &wpk[k]).collect();
    let cosines: Vec<Vec<f64>> = wpk_r.iter().map(|a| wpk_r.iter().map(|b| cosine(a, b).abs()).collect()).collect();

    // Which unmeasured observable separates two signatures (full, unwhitened means).
    let separator = |a: &[f64], b: &[f64]| -> Option<(String, f64)> {
        let wa: Vec<f64> = used.iter().map(|&i| a[i] / scale[i]).collect();
        let wb: Vec<f64> = used.iter().map(|&i| b[i] / scale[i]).collect();
        let mut best: Option<(String, f64)> = None;
        for i in 0..n {
            if used.contains(&i) {
                continue;
            }
            let (mut xa, mut xb) = (wa.clone(), wb.clone());
            xa.push(a[i] / scale[i]);
            xb.push(b[i] / scale[i]);
            let c = cosine(&xa, &xb).abs();
            if c < opts.collinear && best.as_ref().is_none_or(|(_, bc)| c < *bc) {
                best = Some((input.observables[i].name.clone(), c));
            }
        }
        best
    };
    let significant = |c: &CandidateScore| c.signature_z.is_none_or(|z| z > opts.claim_z);
    // Confounded with a baseline parameter.
    for c in &ranking {
        let k = input.candidates.iter().position(|p| p.name == c.name).unwrap_or(0);
        for (b, p) in input.baseline_params.iter().enumerate() {
            let cs = cosine(&wk[k], &j[b]).abs();
            if cs > opts.collinear && significant(c) {
                let sep = separator(&cand_sigs[k].0, &base_sigs[b].0);
                let message = format!(
                    "{} is confounded with existing parameter {} (|cos| = {cs:.3} over the measured observables): re-tuning {} absorbs {:.0} % of its signature; {}",
                    c.name,
                    p.path,
                    p.path,
                    100.0 * c.absorbed_fraction,
                    match &sep {
                        Some((o, cc)) => format!("measuring {o} would separate them (|cos| {cc:.2} with it)"),
                        None => "none of the computed observables separates them: another experiment is needed".into(),
                    }
                );
                warnings.push(Warning::Confounded {
                    candidate: c.name.clone(),
                    parameter: p.path.clone(),
                    cosine: cs,
                    separated_by: sep.map(|s| s.0),
                    message,
                });
            }
        }
    }
    // Candidates that cannot be told apart.
    for a in 0..nc {
        for b in a + 1..nc {
            let (ca, cb) = (&ranking[a], &ranking[b]);
            if cosines[a][b] > opts.collinear && significant(ca) && significant(cb) && (ca.chi2_drop > 0.0 || cb.chi2_drop > 0.0) {
                let (ka, kb) = (order[a], order[b]);
                let sep = separator(&cand_sigs[ka].0, &cand_sigs[kb].0);
                let message = format!(
                    "{} and {} cannot be told apart with these observables (|cos| = {:.3}); {}",
                    ca.name,
                    cb.name,
                    cosines[a][b],
                    match &sep {
                        Some((o, cc)) => format!("measuring {o} would separate them (|cos| {cc:.2} with it)"),
                        None => "none of the computed observables separates them: another experiment is needed".into(),
                    }
                );
                warnings.push(Warning::Indistinguishable {
                    a: ca.name.clone(),
                    b: cb.name.clone(),
                    cosine: cosines[a][b],
                    separated_by: sep.map(|s| s.0),
                    message,
                });
            }
        }
    }
    for c in &ranking {
        if c.signature_z.is_some_and(|z| z <= opts.claim_z) && c.chi2_drop > 0.0 {
            warnings.push(Warning::Note {
                message: format!(
                    "{}: the probe of {}{} moved the measured observables by little more than the seed noise (signature z = {:.1}); not claimed (probe larger or run more seeds)",
                    c.name,
                    c.amplitude,
                    if c.units == "1" { String::new() } else { format!(" {}", c.units) },
                    c.signature_z.unwrap_or(0.0)
                ),
            });
        }
    }
    if ranking.len() > 1 && ranking[0].claimed && ranking[1].claimed {
        let (a, b) = (&ranking[0], &ranking[1]);
        if a.explained_interval.0 <= b.explained_interval.1 {
            warnings.push(Warning::Note {
                message: format!(
                    "tie: {} and {} explain overlapping parts of the residual ({:.0}-{:.0} % and {:.0}-{:.0} %)",
                    a.name,
                    b.name,
                    100.0 * a.explained_interval.0,
                    100.0 * a.explained_interval.1,
                    100.0 * b.explained_interval.0,
                    100.0 * b.explained_interval.1
                ),
            });
        }
    }

    // Forward selection (with re-tuning: the basis grows by each selected signature).
    let mut selection = Vec::new();
    let mut chosen: Vec<usize> = Vec::new();
    let mut resid = pr0.clone();
    if beyond_noise {
        loop {
            let qs = basis(&j.iter().cloned().chain(chosen.iter().map(|&k| wk[k].clone())).collect::<Vec<_>>());
            let mut best: Option<(usize, Fit)> = None;
            for (k, p) in input.candidates.iter().enumerate() {
                if chosen.contains(&k) || !signature_beyond_noise(k) {
                    continue;
                }
                let (lo, hi) = range(p);
                let wq = project_out(&qs, &wk[k]);
                let f = fit_one(&wq, &resid, lo, hi);
                let z = f.z / design_effect(&input.baseline, &used, &sig_of, &wq, &observables).sqrt();
                if z >= opts.claim_z && best.as_ref().is_none_or(|(_, b)| f.drop > b.drop) {
                    best = Some((k, f));
                }
            }
            let Some((k, _)) = best else { break };
            // Joint least squares of the chosen effects after re-tuning.
            let mut trial = chosen.clone();
            trial.push(k);
            let Some(steps) = joint_fit(&q, &trial.iter().map(|&t| wk[t].clone()).collect::<Vec<_>>(), &r0) else { break };
            let ok = trial.iter().zip(&steps).all(|(&t, s)| {
                let (lo, hi) = range(&input.candidates[t]);
                *s >= lo - 1e-12 && *s <= hi + 1e-12
            });
            if !ok {
                break;
            }
            chosen = trial;
            let mut model = r0.clone();
            for (&t, s) in chosen.iter().zip(&steps) {
                model.iter_mut().zip(&wk[t]).for_each(|(m, w)| *m -= s * w);
            }
            resid = project_out(&q, &model);
            selection = chosen
                .iter()
                .zip(&steps)
                .map(|(&t, s)| Selected {
                    name: input.candidates[t].name.clone(),
                    path: input.candidates[t].path.clone(),
                    value: input.candidates[t].value + s,
                    chi2_after: norm2(&resid),
                })
                .collect();
            if chosen.len() == nc {
                break;
            }
        }
    }
    let chi2_after_selection = norm2(&resid);
    let dof_left = dof_unabsorbed.saturating_sub(chosen.len());
    if beyond_noise && (chosen.is_empty() || beyond(chi2_after_selection, dof_left)) {
        let mut idx: Vec<usize> = (0..resid.len()).collect();
        idx.sort_by(|&a, &b| resid[b].abs().total_cmp(&resid[a].abs()));
        let along: Vec<(String, f64)> =
            idx.iter().take(3).filter(|&&t| resid[t].abs() > 1.0).map(|&t| (observables[t].name.clone(), resid[t])).collect();
        let words: Vec<String> = along
            .iter()
            .map(|(o, z)| format!("{o} (model {} the measurement by {:.1} sigma)", if *z > 0.0 { "below" } else { "above" }, z.abs()))
            .collect();
        let message = format!(
            "unexplained{}: chi2 {:.1} over {} dof is left after {}, structured along {}; a new effect would have to {}",
            if chosen.is_empty() { " discrepancy" } else { " remainder" },
            chi2_after_selection,
            dof_left,
            if chosen.is_empty() {
                "re-tuning, and no candidate in the library explains it".to_string()
            } else {
                format!("{} and re-tuning", selection.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(" + "))
            },
            words.join(", "),
            along.iter().map(|(o, z)| format!("{} {o}", if *z > 0.0 { "raise" } else { "lower" })).collect::<Vec<_>>().join(" and ")
        );
        warnings.push(Warning::Unexplained { along, message });
    }
    let verdict = if !beyond_noise {
        format!(
            "no effect claimed: the residual left after re-tuning (chi2 {chi2_unabsorbed:.2} over {dof_unabsorbed} dof) is within the noise"
        )
    } else if selection.is_empty() {
        format!("unexplained: chi2 {chi2_unabsorbed:.2} over {dof_unabsorbed} dof is beyond the noise and no candidate explains it")
    } else {
        let top = &ranking[0];
        format!(
            "{} explains {:.0} % of the residual ({:.0}-{:.0} %), {} = {} [{}, {}] {}{}",
            top.name,
            100.0 * top.explained_fraction,
            100.0 * top.explained_interval.0,
            100.0 * top.explained_interval.1,
            top.path,
            num(top.value_after),
            num(top.value_interval.0),
            num(top.value_interval.1),
            top.units,
            if selection.len() > 1 {
                format!(
                    "; selected together: {}",
                    selection.iter().map(|s| format!("{} = {}", s.name, num(s.value))).collect::<Vec<_>>().join(", ")
                )
            } else {
                String::new()
            }
        )
    };
    Ok(Diagnosis {
        seeds: r_seeds,
        observables,
        chi2,
        dof,
        chi2_unabsorbed,
        dof_unabsorbed,
        beyond_noise,
        ranking,
        selection,
        chi2_after_selection,
        cosines,
        warnings,
        verdict,
    })
}

/// Least squares of `r` on the columns `cols` after projecting everything off `q`
/// (normal equations, small); `None` when singular.
fn joint_fit(q: &[Vec<f64>], cols: &[Vec<f64>], r: &[f64]) -> Option<Vec<f64>> {
    let a: Vec<Vec<f64>> = cols.iter().map(|c| project_out(q, c)).collect();
    let b = project_out(q, r);
    let m = a.len();
    let n: Vec<Vec<f64>> = (0..m).map(|i| (0..m).map(|k| dot(&a[i], &a[k])).collect()).collect();
    let rhs: Vec<f64> = (0..m).map(|i| dot(&a[i], &b)).collect();
    solve_dense(&n, &rhs, 1e-12)
}

/// Solves a small dense system `a x = b` by Gauss-Jordan elimination with partial
/// pivoting; `None` when a pivot falls below `rel_tol` x (1 + the diagonal entry).
pub fn solve_dense(a: &[Vec<f64>], b: &[f64], rel_tol: f64) -> Option<Vec<f64>> {
    let m = b.len();
    let mut n: Vec<Vec<f64>> = a.iter().zip(b).map(|(r, v)| r.iter().copied().chain([*v]).collect()).collect();
    for c in 0..m {
        let p = (c..m).max_by(|&x, &y| n[x][c].abs().total_cmp(&n[y][c].abs()))?;
        if n[p][c].abs() < rel_tol * (1.0 + n[c][c].abs()) {
            return None;
        }
        n.swap(c, p);
        let pivot = n[c].clone();
        for (i, row) in n.iter_mut().enumerate() {
            if i != c {
                let f = row[c] / pivot[c];
                for (v, q) in row.iter_mut().zip(&pivot).skip(c) {
                    *v -= f * q;
                }
            }
        }
    }
    Some((0..m).map(|i| n[i][m] / n[i][i]).collect())
}

/// Five significant digits; scientific below 1e-3 and from 1e5.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if v.abs() >= 1e5 || v.abs() < 1e-3 {
        format!("{v:.4e}")
    } else {
        let decimals = (4 - v.abs().log10().floor() as i64).max(0) as usize;
        format!("{v:.decimals$}")
    }
}

impl Diagnosis {
    /// The candidate `name`.
    pub fn candidate(&self, name: &str) -> Option<&CandidateScore> {
        self.ranking.iter().find(|c| c.name == name)
    }

    /// Claimed candidates, best first.
    pub fn claimed(&self) -> Vec<&CandidateScore> {
        self.ranking.iter().filter(|c| c.claimed).collect()
    }

    /// Whether an "unexplained" warning was raised.
    pub fn unexplained(&self) -> bool {
        self.warnings.iter().any(|w| matches!(w, Warning::Unexplained { .. }))
    }

    /// Result first: the verdict, the ranking table with intervals, the warnings.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "diagnose: {}\n  residual: chi2 {:.2} over {} observable(s); {:.2} over {} dof left after re-tuning the baseline parameters ({}); {} seed(s)\n",
            self.verdict,
            self.chi2,
            self.dof,
            self.chi2_unabsorbed,
            self.dof_unabsorbed,
            if self.beyond_noise { "beyond the noise" } else { "within the noise" },
            self.seeds
        );
        s.push_str(&format!(
            "  {:<4} {:<26} {:>7} {:>18} {:>34} {:>9} {:>6}  claimed\n",
            "rank", "candidate", "z", "explained [95%]", "value [95%]", "absorbed", "deff"
        ));
        for (k, c) in self.ranking.iter().enumerate() {
            s.push_str(&format!(
                "  {:<4} {:<26} {:>7.2} {:>18} {:>34} {:>8.0}% {:>6.2}  {}\n",
                k + 1,
                c.name,
                c.z,
                format!(
                    "{:.0}% [{:.0}, {:.0}]",
                    100.0 * c.explained_fraction,
                    100.0 * c.explained_interval.0,
                    100.0 * c.explained_interval.1
                ),
                format!("{} [{}, {}] {}", num(c.value_after), num(c.value_interval.0), num(c.value_interval.1), c.units),
                100.0 * c.absorbed_fraction,
                c.design_effect,
                if c.claimed {
                    "yes"
                } else if !c.feasible {
                    "no (cannot act in the residual's direction)"
                } else {
                    "no"
                }
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("  warning: {}\n", w.message()));
        }
        s
    }

    /// Markdown: the summary, the residual table, the per-observable breakdown of every
    /// candidate, the cosine table.
    pub fn to_markdown(&self, title: &str) -> String {
        let mut md = format!("# {title}\n\n```\n{}```\n\n## Residual\n\n", self.summary());
        md.push_str("| observable | unit | measured | +- | baseline | seed std | sigma | z | z after re-tuning |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
        for o in &self.observables {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} |\n",
                o.name,
                o.unit,
                num(o.measured),
                num(o.measured_uncertainty),
                num(o.baseline),
                num(o.seed_std),
                num(o.sigma),
                o.whitened,
                o.unabsorbed
            ));
        }
        md.push_str("\n## Ranking\n\n| rank | candidate | path | z | explained | interval | value | interval | absorbed | claimed |\n|---:|---|---|---:|---:|---|---:|---|---:|---|\n");
        for (k, c) in self.ranking.iter().enumerate() {
            md.push_str(&format!(
                "| {} | {} | `{}` | {:.2} | {:.1} % | {:.1} - {:.1} % | {} {} | {} - {} | {:.0} % | {} |\n",
                k + 1,
                c.name,
                c.path,
                c.z,
                100.0 * c.explained_fraction,
                100.0 * c.explained_interval.0,
                100.0 * c.explained_interval.1,
                num(c.value_after),
                c.units,
                num(c.value_interval.0),
                num(c.value_interval.1),
                100.0 * c.absorbed_fraction,
                if c.claimed { "yes" } else { "" }
            ));
        }
        if !self.selection.is_empty() {
            md.push_str("\n## Forward selection\n\n| step | effect | value | chi2 after |\n|---:|---|---:|---:|\n");
            for (k, s) in self.selection.iter().enumerate() {
                md.push_str(&format!("| {} | {} | {} | {:.2} |\n", k + 1, s.name, num(s.value), s.chi2_after));
            }
        }
        md.push_str("\n## Per-observable breakdown\n\nThe change each candidate makes at its estimated value, and the whitened residual before (baseline) and after (the effect plus a re-tuning of the baseline parameters). An effect that fixes one observable and spoils another shows it here.\n");
        for c in &self.ranking {
            md.push_str(&format!("\n### {}\n\n| observable | change | z before | z after |\n|---|---:|---:|---:|\n", c.name));
            for b in &c.breakdown {
                md.push_str(&format!("| {} | {} {} | {:.2} | {:.2} |\n", b.observable, num(b.change), b.unit, b.before, b.after));
            }
        }
        md.push_str("\n## Collinearity\n\n|cos| between the candidates' signatures after re-tuning (over the measured observables, whitened).\n\n| |");
        for c in &self.ranking {
            md.push_str(&format!(" {} |", c.name));
        }
        md.push_str("\n|---|");
        md.push_str(&"---:|".repeat(self.ranking.len()));
        md.push('\n');
        for (a, row) in self.cosines.iter().enumerate() {
            md.push_str(&format!("| {} |", self.ranking[a].name));
            for v in row {
                md.push_str(&format!(" {v:.3} |"));
            }
            md.push('\n');
        }
        if !self.warnings.is_empty() {
            md.push_str("\n## Warnings\n\n");
            for w in &self.warnings {
                md.push_str(&format!("- {}\n", w.message()));
            }
        }
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear model: observables = base + sum_k theta_k a_k + seed noise (the same
    /// noise for every run of one seed: common random numbers).
    struct Linear {
        base: Vec<f64>,
        effects: Vec<Vec<f64>>,
        noise: Vec<Vec<f64>>,
    }

    impl Linear {
        fn new(base: Vec<f64>, effects: Vec<Vec<f64>>, seeds: usize, noise: f64) -> Self {
            let mut rng = Rng(5, None);
            let n = base.len();
            Linear { base, effects, noise: (0..seeds).map(|_| (0..n).map(|_| noise * rng.normal()).collect()).collect() }
        }
        fn run(&self, seed: usize, theta: &[f64]) -> Vec<f64> {
            (0..self.base.len())
                .map(|i| self.base[i] + self.noise[seed][i] + theta.iter().zip(&self.effects).map(|(t, a)| t * a[i]).sum::<f64>())
                .collect()
        }
        fn runs(&self, theta: &[f64]) -> Vec<Vec<f64>> {
            (0..self.noise.len()).map(|s| self.run(s, theta)).collect()
        }
        fn probe(&self, k: usize, name: &str, h: f64) -> Probe {
            let mut t = vec![0.0; self.effects.len()];
            t[k] = h;
            Probe::new(name, &format!("p.{name}"), "1", 0.0, (0.0, 10.0), h, self.runs(&t))
        }
    }

    fn spec(names: &[&str], measured: &[f64], sigma: f64) -> Vec<ObservableSpec> {
        names.iter().zip(measured).map(|(n, &v)| ObservableSpec::measured(n, "u", v, sigma)).collect()
    }

    const NAMES: [&str; 4] = ["a", "b", "c", "d"];

    fn model() -> Linear {
        Linear::new(
            vec![10.0, 5.0, 3.0, 1.0],
            vec![vec![2.0, 0.0, 1.0, 0.0], vec![0.0, 1.5, 0.0, -1.0], vec![1.0, 1.0, 1.0, 1.0], vec![-1.0, 0.0, 0.0, 0.5]],
            4,
            0.05,
        )
    }

    fn input(m: &Linear, truth: &[f64], base_params: &[usize]) -> DiagnosisInput {
        let y = Linear { base: m.base.clone(), effects: m.effects.clone(), noise: vec![vec![0.0; 4]] }.run(0, truth);
        let names = ["first", "second", "third", "fourth"];
        DiagnosisInput {
            observables: spec(&NAMES, &y, 0.1),
            baseline: m.runs(&[0.0; 4]),
            baseline_params: base_params.iter().map(|&k| m.probe(k, names[k], 0.1)).collect(),
            candidates: (0..4).filter(|k| !base_params.contains(k)).map(|k| m.probe(k, names[k], 0.1)).collect(),
        }
    }

    #[test]
    fn the_true_effect_ranks_first_with_its_value() {
        let m = model();
        let d = diagnose(&input(&m, &[0.0, 1.2, 0.0, 0.0], &[]), &DiagnoseOptions::default()).unwrap();
        assert_eq!(d.ranking[0].name, "second", "{}", d.summary());
        assert!(d.ranking[0].claimed);
        let c = &d.ranking[0];
        assert!((c.value_after - 1.2).abs() < 0.1, "{}", d.summary());
        assert!(c.value_interval.0 <= 1.2 && 1.2 <= c.value_interval.1, "{}", d.summary());
        assert!(c.explained_fraction > 0.9);
        assert_eq!(d.selection.len(), 1, "{}", d.summary());
        assert!(!d.unexplained());
    }

    #[test]
    fn every_interval_holds_its_own_point_estimate() {
        // The replicates' explained fractions sit below the point (their residuals
        // carry the seed noise twice); the centring puts the point inside.
        let m = model();
        for truth in [[0.0, 1.2, 0.0, 0.0], [0.4, 0.0, 0.0, 0.3], [0.0; 4]] {
            let d = diagnose(&input(&m, &truth, &[]), &DiagnoseOptions::default()).unwrap();
            for c in &d.ranking {
                let (e, v) = (c.explained_interval, c.value_interval);
                assert!(e.0 <= c.explained_fraction && c.explained_fraction <= e.1, "{}: explained {:?}\n{}", c.name, e, d.summary());
                assert!(v.0 <= c.value_after && c.value_after <= v.1, "{}: value {:?}\n{}", c.name, v, d.summary());
            }
        }
    }

    #[test]
    fn nothing_is_claimed_without_an_effect() {
        let m = model();
        let d = diagnose(&input(&m, &[0.0; 4], &[]), &DiagnoseOptions::default()).unwrap();
        assert!(!d.beyond_noise, "{}", d.summary());
        assert!(d.claimed().is_empty());
        assert!(d.selection.is_empty());
        assert!(d.verdict.starts_with("no effect claimed"));
    }

    #[test]
    fn an_effect_that_can_only_act_the_other_way_scores_zero() {
        let m = model();
        // The truth lowers a and c (theta = -1 of the first effect); the first effect can
        // only be switched on (theta >= 0).
        let d = diagnose(&input(&m, &[-1.0, 0.0, 0.0, 0.0], &[]), &DiagnoseOptions::default()).unwrap();
        let first = d.candidate("first").unwrap();
        assert_eq!(first.z, 0.0);
        assert!(!first.feasible && !first.claimed);
        assert_eq!(first.value_after, 0.0);
    }

    #[test]
    fn re_tuning_absorbs_and_a_confounded_candidate_is_named() {
        // The third effect is a baseline parameter; a candidate equal to it (scaled) is
        // confounded and explains nothing beyond it.
        let mut m = model();
        m.effects.push(vec![2.0, 2.0, 2.0, 2.0]);
        let mut inp = input(&m, &[0.0, 0.0, 0.5, 0.0], &[2]);
        let mut t = vec![0.0; 5];
        t[4] = 0.1;
        inp.candidates.push(Probe::new("copy", "p.copy", "1", 0.0, (0.0, 10.0), 0.1, m.runs(&t)));
        let d = diagnose(&inp, &DiagnoseOptions::default()).unwrap();
        assert!(!d.beyond_noise, "re-tuning the third absorbs the residual: {}", d.summary());
        let copy = d.candidate("copy").unwrap();
        assert!(copy.absorbed_fraction > 0.99);
        assert!(
            d.warnings
                .iter()
                .any(|w| matches!(w, Warning::Confounded { candidate, parameter, .. } if candidate == "copy" && parameter == "p.third")),
            "{}",
            d.summary()
        );
    }

    #[test]
    fn collinear_candidates_are_flagged_with_the_observable_that_separates_them() {
        // Two effects that act alike on a and b, differently on c (not measured).
        let m = Linear::new(vec![10.0, 5.0, 3.0], vec![vec![1.0, 1.0, 1.0], vec![1.0, 1.02, -1.0]], 4, 0.02);
        let y = [11.0, 6.0];
        let mut obs = spec(&["a", "b"], &y, 0.1);
        obs.push(ObservableSpec::computed("c", "u"));
        let probe = |k: usize, name: &str| {
            let mut t = vec![0.0; 2];
            t[k] = 0.1;
            Probe::new(name, name, "1", 0.0, (0.0, 10.0), 0.1, m.runs(&t))
        };
        let inp = DiagnosisInput {
            observables: obs,
            baseline: m.runs(&[0.0, 0.0]),
            baseline_params: vec![],
            candidates: vec![probe(0, "x"), probe(1, "y")],
        };
        let d = diagnose(&inp, &DiagnoseOptions::default()).unwrap();
        let w = d.warnings.iter().find_map(|w| match w {
            Warning::Indistinguishable { separated_by, message, .. } => Some((separated_by.clone(), message.clone())),
            _ => None,
        });
        let (sep, msg) = w.unwrap_or_else(|| panic!("no warning: {}", d.summary()));
        assert_eq!(sep.as_deref(), Some("c"), "{msg}");
        assert!(msg.contains("cannot be told apart"));
        assert!(msg.contains("measuring c would separate them"));
        // Without c computed, no observable separates them.
        let mut inp2 = inp.clone();
        inp2.observables.pop();
        for r in inp2.baseline.iter_mut().chain(inp2.candidates.iter_mut().flat_map(|c| c.plus.iter_mut())) {
            r.pop();
        }
        let d2 = diagnose(&inp2, &DiagnoseOptions::default()).unwrap();
        assert!(d2.warnings.iter().any(|w| w.message().contains("none of the computed observables separates them")), "{}", d2.summary());
    }

    #[test]
    fn a_residual_no_candidate_explains_is_unexplained_and_located() {
        let m = model();
        let mut inp = input(&m, &[0.0; 4], &[]);
        // Only the first two candidates, and a residual on d alone that neither makes.
        inp.candidates.truncate(1);
        inp.observables[3].measured = Some((m.base[3] + 2.0, 0.1));
        let d = diagnose(&inp, &DiagnoseOptions::default()).unwrap();
        assert!(d.beyond_noise);
        assert!(d.unexplained(), "{}", d.summary());
        let along = d.warnings.iter().find_map(|w| match w {
            Warning::Unexplained { along, .. } => Some(along.clone()),
            _ => None,
        });
        assert_eq!(along.unwrap()[0].0, "d");
        assert!(d.summary().contains("structured along d"));
    }

    /// A probe that moved the observables by seed noise only (its runs redraw the noise:
    /// no common random numbers, no effect) has a signature pointing in a random
    /// direction; against a residual of 20 sigma its score alone would pass `claim_z`
    /// (the residual's projection on almost any direction does). It is not claimed,
    /// and the residual is unexplained.
    #[test]
    fn a_probe_within_the_seed_noise_is_never_claimed() {
        let m = model();
        let mut inp = input(&m, &[0.0; 4], &[]);
        let mut rng = Rng(11, None);
        let plus: Vec<Vec<f64>> = inp.baseline.iter().map(|row| row.iter().map(|v| v + 0.05 * rng.normal()).collect()).collect();
        inp.candidates = vec![Probe::new("noise-only", "p.noise", "1", 0.0, (-10.0, 10.0), 0.1, plus)];
        for (o, shift) in inp.observables.iter_mut().zip([2.0, -2.0, 2.0, -2.0]) {
            let (v, u) = o.measured.unwrap();
            o.measured = Some((v + shift, u));
        }
        let d = diagnose(&inp, &DiagnoseOptions::default()).unwrap();
        let c = &d.ranking[0];
        assert!(c.signature_z.unwrap() < 3.0, "{}", d.summary());
        assert!(c.z >= 3.0, "the test needs a score that alone would pass claim_z:\n{}", d.summary());
        assert!(!c.claimed, "{}", d.summary());
        assert!(d.selection.is_empty() && d.unexplained(), "{}", d.summary());
    }

    #[test]
    fn two_hidden_effects_are_selected_together() {
        let m = model();
        let d = diagnose(&input(&m, &[1.0, 0.8, 0.0, 0.0], &[]), &DiagnoseOptions::default()).unwrap();
        let names: Vec<&str> = d.selection.iter().map(|s| s.name.as_str()).collect();
        assert!(names.contains(&"first") && names.contains(&"second"), "{}", d.summary());
        for s in &d.selection {
            let truth = if s.name == "first" { 1.0 } else { 0.8 };
            assert!((s.value - truth).abs() < 0.1, "{}", d.summary());
        }
        assert!(!d.unexplained(), "{}", d.summary());
        let md = d.to_markdown("test");
        assert!(md.contains("## Ranking") && md.contains("## Forward selection"));
    }
}
