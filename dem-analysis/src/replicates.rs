//! Replicate runs (the same model, other packing seeds): per named scalar the values,
//! their mean, the seed spread and the standard error of the mean, and the simulated
//! side of a comparison built from them.
//!
//! The simulated uncertainty of a mean over `R` seeds is its standard error
//! `s / sqrt(R)` (`s` the sample standard deviation over the seeds), so
//! [`crate::compare()`] weighs residuals with `sigma^2 = sigma_m^2 + s^2 / R`, the
//! `S_m + S_s / R` of the diagnosis design. One seed gives no spread (0).
//!
//! ```
//! use dem_analysis::replicates::{ObservableValue, replicate_stats};
//! let run = |v: f64| vec![ObservableValue { name: "angle.mean".into(), kind: "stacking_angle".into(), unit: "deg".into(), value: v }];
//! let stats = replicate_stats(&[run(28.0), run(30.0), run(29.0)]);
//! assert_eq!(stats[0].mean, 29.0);
//! assert_eq!(stats[0].std, 1.0);
//! assert!((stats[0].std_error - 1.0 / 3f64.sqrt()).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

use crate::measurement::Observable;

/// One named scalar of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservableValue {
    /// Name (`angle.mean`, `pile.profile.r10`, ...).
    pub name: String,
    /// Kind (`stacking_angle`, `pile_height`, ...).
    pub kind: String,
    /// Unit (`deg`, `m`).
    pub unit: String,
    /// The value.
    pub value: f64,
}

/// One named scalar over replicate runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplicateStat {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: String,
    /// Unit.
    pub unit: String,
    /// The value of each run that has it, in run order.
    pub values: Vec<f64>,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation over the runs (the seed noise of one run; 0 for one run).
    pub std: f64,
    /// Standard error of the mean, `std / sqrt(n)`.
    pub std_error: f64,
    /// Number of runs.
    pub n: usize,
}

/// The statistics of every name over `runs` (each a run's values), in the order the
/// names first appear; a name missing from some runs counts the runs that have it.
pub fn replicate_stats(runs: &[Vec<ObservableValue>]) -> Vec<ReplicateStat> {
    let mut out: Vec<ReplicateStat> = Vec::new();
    for run in runs {
        for v in run {
            match out.iter_mut().find(|s| s.name == v.name) {
                Some(s) => s.values.push(v.value),
                None => out.push(ReplicateStat {
                    name: v.name.clone(),
                    kind: v.kind.clone(),
                    unit: v.unit.clone(),
                    values: vec![v.value],
                    mean: 0.0,
                    std: 0.0,
                    std_error: 0.0,
                    n: 0,
                }),
            }
        }
    }
    for s in &mut out {
        let n = s.values.len();
        s.n = n;
        s.mean = s.values.iter().sum::<f64>() / n as f64;
        s.std = if n > 1 { (s.values.iter().map(|v| (v - s.mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
        s.std_error = s.std / (n as f64).sqrt();
    }
    out
}

/// The statistics as scalar observables: value = mean, uncertainty = standard error.
pub fn stats_observables(stats: &[ReplicateStat]) -> Vec<Observable> {
    stats.iter().map(|s| Observable::scalar(&s.name, &s.kind, &s.unit, s.mean, s.std_error)).collect()
}
