//! Bond-break time series per bond group, for the crush test's question "which group
//! breaks first" (the study reports layers separating, group D, before fibres split,
//! group B).
//!
//! ```
//! use dem_analysis::breaks::{BondBreak, BreakOptions, summarize};
//! let ev = |time: f64, group: &str| BondBreak { time, group: group.into(), bond: None };
//! let events = vec![ev(0.3, "B"), ev(0.1, "D"), ev(0.2, "D"), ev(0.4, "B")];
//! let s = summarize(&events, &BreakOptions::default()).unwrap();
//! assert_eq!(s.order, vec!["D".to_string(), "B".to_string()]);
//! assert_eq!(s.cumulative(&[0.25]).counts["D"], vec![2]);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};
use crate::measurement::{Observable, ObservableData};

/// One bond break, as a simulation event or a row of a CSV log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondBreak {
    /// Time of the break \[s\].
    pub time: f64,
    /// Bond group (e.g. `A`, `B`, `C`, `D` of the study's Table 2).
    pub group: String,
    /// Bond id, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bond: Option<u64>,
}

/// Settings for [`summarize`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BreakOptions {
    /// A group's onset is the time of its `onset_count`-th break. 1 (the default) is the
    /// first break; a larger count ignores a few premature breaks.
    pub onset_count: usize,
    /// Bonds per group at the start, when known, to report broken fractions.
    pub initial_bonds: BTreeMap<String, u64>,
}

impl Default for BreakOptions {
    fn default() -> Self {
        BreakOptions { onset_count: 1, initial_bonds: BTreeMap::new() }
    }
}

/// The breaks of one group.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupBreaks {
    /// Group name.
    pub group: String,
    /// Number of breaks.
    pub count: usize,
    /// Time of the first break \[s\].
    pub first_time: f64,
    /// Time of the last break \[s\].
    pub last_time: f64,
    /// Time of the `onset_count`-th break \[s\]; `None` when the group broke fewer times.
    pub onset_time: Option<f64>,
    /// Broken fraction `count / initial_bonds`, when the initial count was given.
    pub broken_fraction: Option<f64>,
    /// All break times, sorted \[s\].
    pub times: Vec<f64>,
}

/// Per-group breaks and the order in which the groups started to break.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BreakSummary {
    /// One entry per group, sorted by name.
    pub groups: Vec<GroupBreaks>,
    /// Group names by onset time, earliest first; groups that never reached the onset
    /// count come last, by name.
    pub order: Vec<String>,
    /// Total number of breaks.
    pub total: usize,
}

/// Cumulative break counts per group on a time grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BreakSeries {
    /// The time grid \[s\].
    pub time: Vec<f64>,
    /// For each group, the number of breaks at or before each grid time.
    pub counts: BTreeMap<String, Vec<usize>>,
}

/// Groups break events, sorts their times and orders the groups by onset.
///
/// Errors on a non-finite time or an empty group name (naming the event index) and on
/// `onset_count = 0`.
pub fn summarize(events: &[BondBreak], opts: &BreakOptions) -> Result<BreakSummary> {
    if opts.onset_count == 0 {
        return Err(AnalysisError::invalid("breaks.onset_count", "0", "count breaks from 1 (the first break)"));
    }
    let mut by_group: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (i, e) in events.iter().enumerate() {
        crate::error::check_finite(|| format!("bond break [{i}].time"), e.time)?;
        if e.group.trim().is_empty() {
            return Err(AnalysisError::invalid(
                format!("bond break [{i}].group"),
                "the group name is empty",
                "name the bond group of every break",
            ));
        }
        by_group.entry(e.group.clone()).or_default().push(e.time);
    }
    let groups: Vec<GroupBreaks> = by_group
        .into_iter()
        .map(|(group, mut times)| {
            times.sort_by(f64::total_cmp);
            GroupBreaks {
                count: times.len(),
                first_time: times[0],
                last_time: times[times.len() - 1],
                onset_time: times.get(opts.onset_count - 1).copied(),
                broken_fraction: opts.initial_bonds.get(&group).filter(|&&n| n > 0).map(|&n| times.len() as f64 / n as f64),
                group,
                times,
            }
        })
        .collect();
    let mut order: Vec<&GroupBreaks> = groups.iter().collect();
    order.sort_by(|a, b| match (a.onset_time, b.onset_time) {
        (Some(x), Some(y)) => x.total_cmp(&y).then_with(|| a.group.cmp(&b.group)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.group.cmp(&b.group),
    });
    Ok(BreakSummary { order: order.iter().map(|g| g.group.clone()).collect(), total: events.len(), groups })
}

impl BreakSummary {
    /// Cumulative counts per group at each time of `grid`.
    pub fn cumulative(&self, grid: &[f64]) -> BreakSeries {
        let counts = self
            .groups
            .iter()
            .map(|g| {
                let c = grid.iter().map(|&t| g.times.partition_point(|&v| v <= t)).collect();
                (g.group.clone(), c)
            })
            .collect();
        BreakSeries { time: grid.to_vec(), counts }
    }

    /// The onset times as a vector observable labelled by group (in name order), kind
    /// `break_onset`, unit `s`; groups without an onset are left out.
    pub fn onset_observable(&self, name: &str) -> Observable {
        let with: Vec<&GroupBreaks> = self.groups.iter().filter(|g| g.onset_time.is_some()).collect();
        Observable {
            name: name.to_string(),
            kind: "break_onset".into(),
            unit: Some("s".into()),
            x_unit: None,
            data: ObservableData::Vector {
                labels: with.iter().map(|g| g.group.clone()).collect(),
                values: with.iter().map(|g| g.onset_time.unwrap_or(0.0)).collect(),
                uncertainty: vec![0.0; with.len()],
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(time: f64, group: &str) -> BondBreak {
        BondBreak { time, group: group.into(), bond: None }
    }

    #[test]
    fn onset_count_skips_premature_breaks() {
        // B breaks once very early, then D breaks three times, then B many times.
        let events = vec![ev(0.01, "B"), ev(0.10, "D"), ev(0.11, "D"), ev(0.12, "D"), ev(0.20, "B"), ev(0.21, "B")];
        let first = summarize(&events, &BreakOptions::default()).unwrap();
        assert_eq!(first.order, vec!["B", "D"]);
        let opts = BreakOptions { onset_count: 2, ..Default::default() };
        let robust = summarize(&events, &opts).unwrap();
        // Second break: D at 0.11 s, B at 0.20 s.
        assert_eq!(robust.order, vec!["D", "B"]);
        assert_eq!(robust.groups[1].onset_time, Some(0.11));
    }

    #[test]
    fn fractions_and_bad_input() {
        let mut opts = BreakOptions::default();
        opts.initial_bonds.insert("D".into(), 4);
        let s = summarize(&[ev(1.0, "D")], &opts).unwrap();
        assert_eq!(s.groups[0].broken_fraction, Some(0.25));
        assert!(summarize(&[ev(f64::NAN, "D")], &opts).is_err());
        assert!(summarize(&[ev(1.0, " ")], &opts).is_err());
        assert_eq!(summarize(&[], &opts).unwrap().total, 0);
    }
}
