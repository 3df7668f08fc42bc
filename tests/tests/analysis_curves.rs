//! Load-displacement curves and bond-break series on synthetic data with known answers.

mod analysis_support;

use analysis_support::SplitMix64;
use dem_analysis::breaks::{BondBreak, BreakOptions, summarize};
use dem_analysis::curve::{Curve, CurveOptions, WallForceRecord, common_grid, load_displacement};

/// A crush-like curve sampled every 0.1 mm from 0 to 20 mm: 5000 N/m up to 40 N at 8 mm,
/// a drop to 24 N within one sample, 3000 N/m up to 41.7 N at 14 mm, a drop to 20 N, then
/// 2000 N/m up to 31.8 N at 20 mm.
fn crush_curve() -> Curve {
    let x: Vec<f64> = (0..=200).map(|i| i as f64 * 1e-4).collect();
    let y = (0..=200)
        .map(|i| {
            let xi = i as f64 * 1e-4;
            if i <= 80 {
                5000.0 * xi
            } else if i <= 140 {
                24.0 + 3000.0 * (xi - 0.0081)
            } else {
                20.0 + 2000.0 * (xi - 0.0141)
            }
        })
        .collect();
    Curve::new(x, y).unwrap()
}

#[test]
fn crush_curve_peak_stiffness_drops_and_work() {
    let c = crush_curve();
    let a = c.analyse(&CurveOptions::default()).unwrap();
    // Peak: 24 + 3000 * 0.0059 = 41.7 N at sample 140 (14 mm).
    assert_eq!(a.peak.index, 140);
    assert!((a.peak.y - 41.7).abs() < 1e-9);
    // Stiffness window 10-50 % of 41.7 N lies on the first, exactly linear branch.
    assert!((a.initial_stiffness.slope - 5000.0).abs() < 1e-6, "{}", a.initial_stiffness.slope);
    assert!(a.initial_stiffness.intercept.abs() < 1e-9);
    // Two drops: 40 -> 24 N (16 N) at 8.0-8.1 mm and 41.7 -> 20 N (21.7 N) at 14.0-14.1 mm.
    assert_eq!(a.drops.len(), 2, "{:?}", a.drops);
    assert_eq!((a.drops[0].start_index, a.drops[0].end_index), (80, 81));
    assert!((a.drops[0].size - 16.0).abs() < 1e-9);
    assert_eq!((a.drops[1].start_index, a.drops[1].end_index), (140, 141));
    assert!((a.drops[1].size - 21.7).abs() < 1e-9);
    assert!((a.drops[1].relative_size - 21.7 / 41.7).abs() < 1e-12);
    // Work: the trapezoidal rule is exact on piecewise-linear samples:
    // 0.5*40*0.008 + 0.5*(40+24)*1e-4 + 0.5*(24+41.7)*0.0059 + 0.5*(41.7+20)*1e-4
    // + 0.5*(20+31.8)*0.0059 = 0.51291 J.
    assert!((a.work - 0.51291).abs() < 1e-12, "{}", a.work);
}

#[test]
fn drops_survive_load_cell_noise() {
    // +-0.1 N of noise (below the 1 % rise tolerance of 0.417 N) leaves both drops in
    // place: same start and end samples, sizes within 0.2 N (two noise amplitudes).
    let mut c = crush_curve();
    let mut rng = SplitMix64::new(7);
    for y in &mut c.y {
        *y += rng.range(-0.1, 0.1);
    }
    let drops = c.load_drops(&CurveOptions::default()).unwrap();
    assert_eq!(drops.len(), 2, "{drops:?}");
    assert_eq!((drops[0].start_index, drops[0].end_index), (80, 81));
    assert_eq!((drops[1].start_index, drops[1].end_index), (140, 141));
    assert!((drops[0].size - 16.0).abs() < 0.2);
    assert!((drops[1].size - 21.7).abs() < 0.2);
}

#[test]
fn slow_softening_is_not_a_sharp_drop() {
    // A fall from 50 to 0 over half the displacement range (0..100) is far above the
    // 5 % drop threshold but spans 50, not the 5 allowed for a sharp drop.
    let x: Vec<f64> = (0..=100).map(f64::from).collect();
    let y: Vec<f64> = x.iter().map(|&v| if v <= 50.0 { v } else { 100.0 - v }).collect();
    let c = Curve::new(x, y).unwrap();
    assert!(c.load_drops(&CurveOptions::default()).unwrap().is_empty());
    let loose = CurveOptions { max_drop_span: Some(60.0), ..Default::default() };
    let d = c.load_drops(&loose).unwrap();
    assert_eq!(d.len(), 1);
    // From 50 at x = 50 to 0 at x = 100; the load is within the 0.5 tolerance of 0 from
    // x = 100 on, so the span is 50.
    assert_eq!((d[0].start_index, d[0].end_index), (50, 100));
    assert!((d[0].size - 50.0).abs() < 1e-12 && (d[0].span - 50.0).abs() < 1e-12);
}

#[test]
fn finely_sampled_drop_is_one_drop() {
    // A fall from 40 to 24 N in 64 steps of 0.25 N (each below the 0.4 N rise tolerance,
    // 1 % of the peak) 1 um apart, after a 5000 N/m ramp to 40 N at 8 mm: one drop of 16 N.
    let mut x: Vec<f64> = (0..=80).map(|i| i as f64 * 1e-4).collect();
    let mut y: Vec<f64> = x.iter().map(|v| 5000.0 * v).collect();
    for k in 1..=64 {
        x.push(0.008 + 1e-6 * k as f64);
        y.push(40.0 - 0.25 * k as f64);
    }
    for k in 1..=20 {
        x.push(0.008064 + 1e-4 * k as f64);
        y.push(24.0 + 0.5 * k as f64);
    }
    let c = Curve::new(x, y).unwrap();
    let d = c.load_drops(&CurveOptions::default()).unwrap();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!((d[0].start_index, d[0].end_index), (80, 144));
    assert!((d[0].size - 16.0).abs() < 1e-9);
    // Settled at 24.25 N (the first load within 0.4 N of 24 N), 63 steps of 1 um in.
    assert!((d[0].span - 63e-6).abs() < 1e-12, "{}", d[0].span);
}

#[test]
fn curves_resampled_onto_a_common_grid() {
    // y = 3x + 1 sampled on [0, 10] every 1 and on [2, 12] every 0.5: the common range is
    // [2, 10]; linear interpolation of a straight line is exact.
    let f = |x: f64| 3.0 * x + 1.0;
    let a = Curve::new((0..=10).map(f64::from).collect(), (0..=10).map(|i| f(i as f64)).collect()).unwrap();
    let xb: Vec<f64> = (4..=24).map(|i| i as f64 * 0.5).collect();
    let b = Curve::new(xb.clone(), xb.iter().map(|&x| f(x)).collect()).unwrap();
    let grid = common_grid(&[&a, &b], 17).unwrap();
    assert_eq!(grid.first(), Some(&2.0));
    assert_eq!(grid.last(), Some(&10.0));
    assert!((grid[1] - 2.5).abs() < 1e-15);
    for c in [&a, &b] {
        let r = c.resample(&grid).unwrap();
        for (x, y) in r.x.iter().zip(&r.y) {
            assert!((y - f(*x)).abs() < 1e-12);
        }
    }
    assert!(a.resample(&[11.0]).is_err());
    let unsorted = Curve::new(vec![0.0, 2.0, 1.0], vec![0.0; 3]).unwrap();
    assert!(unsorted.resample(&[0.5]).unwrap_err().to_string().contains("curve.x[2]"));
    assert_eq!(unsorted.sorted().x, vec![0.0, 1.0, 2.0]);
}

#[test]
fn wall_records_give_the_load_displacement_curve() {
    // The top platen moves down 0.01 mm per record; the particles push it up with
    // 2000 N/m times its travel, plus a sideways force that must not count.
    let records: Vec<WallForceRecord> = (0..=50)
        .map(|k| {
            let travel = 1e-5 * k as f64;
            WallForceRecord { time: 1e-3 * k as f64, position: [0.0, 0.0, 0.03 - travel], force: [0.7, -0.2, 2000.0 * travel] }
        })
        .collect();
    let c = load_displacement(&records, [0.0, 0.0, -1.0]).unwrap();
    for k in 0..=50 {
        assert!((c.x[k] - 1e-5 * k as f64).abs() < 1e-15);
        assert!((c.y[k] - 2000.0 * 1e-5 * k as f64).abs() < 1e-12);
    }
    let a = c.analyse(&CurveOptions::default()).unwrap();
    assert!((a.initial_stiffness.slope - 2000.0).abs() < 1e-6);
    // Work of a linear spring: 0.5 * 2000 * (5e-4)^2 = 2.5e-4 J.
    assert!((a.work - 2.5e-4).abs() < 1e-15);
    let svg = dem_analysis::plot::load_displacement_svg(&c, &a).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("0 drop(s)"));
}

#[test]
fn bond_groups_ordered_by_first_break() {
    // The study's expected crush sequence: D (layers separate) before B (fibres split);
    // A and C never break.
    let mut events = Vec::new();
    for k in 0..5 {
        events.push(BondBreak { time: 0.010 + 0.001 * k as f64, group: "D".into(), bond: Some(k) });
    }
    for k in 0..3 {
        events.push(BondBreak { time: 0.020 + 0.002 * k as f64, group: "B".into(), bond: Some(100 + k) });
    }
    let s = summarize(&events, &BreakOptions::default()).unwrap();
    assert_eq!(s.order, vec!["D", "B"]);
    assert_eq!(s.total, 8);
    let d = s.groups.iter().find(|g| g.group == "D").unwrap();
    assert_eq!((d.count, d.first_time, d.last_time), (5, 0.010, 0.014));
    let series = s.cumulative(&[0.0, 0.012, 0.021, 0.03]);
    // Breaks at or before each time: D at 0.010, 0.011, 0.012 by 0.012 s; B at 0.020 by 0.021 s.
    assert_eq!(series.counts["D"], vec![0, 3, 5, 5]);
    assert_eq!(series.counts["B"], vec![0, 0, 1, 3]);
    let onset = s.onset_observable("break_onset");
    assert_eq!(onset.kind, "break_onset");
    assert!(dem_analysis::plot::breaks_svg(&series).unwrap().contains("bond breaks per group"));

    // The same events from a CSV log.
    let mut csv = String::from("time,group,bond\n");
    for e in &events {
        csv.push_str(&format!("{},{},{}\n", e.time, e.group, e.bond.unwrap()));
    }
    assert_eq!(dem_analysis::io::parse_breaks_csv(&csv, "breaks.csv").unwrap(), events);
    let e = dem_analysis::io::parse_breaks_csv("time,group\n0.1\n", "breaks.csv").unwrap_err();
    assert!(e.to_string().contains("line 2, column `group`"), "{e}");
}
