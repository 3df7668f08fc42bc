//! Model versus measurement on synthetic data whose errors are known exactly, the study's
//! Table 3, and the report files.

use dem_analysis::compare::Direction;
use dem_analysis::{CompareOptions, ComparisonReport, MeasurementSet, Observable, compare};

fn curve(name: &str, x: Vec<f64>, y: Vec<f64>, sigma: f64) -> Observable {
    let n = x.len();
    Observable::curve(name, "load_displacement", ("m", "N"), x, y, vec![sigma; n]).unwrap()
}

fn one(exp: &str, o: Observable) -> MeasurementSet {
    MeasurementSet::single(exp, vec![o])
}

#[test]
fn table3_relative_errors_reproduced() {
    // Table 3 of the study: mean simulated angle per surface energy and its relative error
    // against the measured 29.156 deg. The table rounds both to 3 decimals and the study
    // computed the error from unrounded means, so agreement is to the rounding:
    // 0.0005 / 29.156 * 100 = 0.0017 points from the mean plus 0.0005 from the error.
    let rows = [
        (6.268, 78.503),
        (9.620, 67.006),
        (11.537, 60.431),
        (13.591, 53.384),
        (15.623, 46.415),
        (17.742, 39.148),
        (20.583, 29.404),
        (22.846, 21.644),
        (25.458, 12.682),
        (27.614, 5.288),
    ];
    let measured = one("cylinder_lift", Observable::scalar("angle", "stacking_angle", "deg", 29.156, 1.0));
    for (mean, err) in rows {
        let sim = one("cylinder_lift", Observable::scalar("angle", "stacking_angle", "deg", mean, 0.0));
        let r = compare(&measured, &sim, &CompareOptions::default()).unwrap();
        let p = &r.comparisons[0].points[0];
        assert!((p.relative_error_pct.unwrap() - err).abs() < 0.0022, "{mean}: {:?}", p.relative_error_pct);
        assert!((p.error - (mean - 29.156)).abs() < 1e-12);
        // sigma = 1 deg: chi2/dof = error^2.
        assert!((r.comparisons[0].summary.chi2_per_dof.unwrap() - (mean - 29.156f64).powi(2)).abs() < 1e-9);
    }
}

#[test]
fn example_files_compare_as_in_the_study() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../dem-analysis/examples/data");
    let measured = MeasurementSet::read(&dir.join("study_measured.toml")).unwrap();
    let simulated = MeasurementSet::read(&dir.join("study_simulated_0.9.toml")).unwrap();
    let r = compare(&measured, &simulated, &CompareOptions::default()).unwrap();
    let c = r.get("cylinder_lift", "stacking_angle").unwrap();
    // 100 * |27.614 - 29.156| / 29.156 = 5.2888 % (Table 3: 5.288).
    assert!((c.points[0].relative_error_pct.unwrap() - 5.288_79).abs() < 1e-4);
    // 1.542 deg off with sigma 1 deg: beyond 2 sigma? No (1.54 sigma), so consistent.
    assert!(c.failure.consistent);
    assert_eq!(r.unmatched_simulated, vec!["cylinder_lift/stacking_angle_per_slice"]);
}

#[test]
fn shifted_line_gives_exact_errors() {
    // Measured y = 2x + 1 at x = 0, 0.1, ..., 1 (sigma 0.1); simulated y = 2x + 1.05 on a
    // twice finer grid (interpolation of a line is exact): error 0.05 everywhere.
    let xm: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
    let xs: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
    let m = one("e", curve("c", xm.clone(), xm.iter().map(|x| 2.0 * x + 1.0).collect(), 0.1));
    let s = one("e", curve("c", xs.clone(), xs.iter().map(|x| 2.0 * x + 1.05).collect(), 0.0));
    let r = compare(&m, &s, &CompareOptions::default()).unwrap();
    let c = &r.comparisons[0];
    assert_eq!(c.points.len(), 11);
    for p in &c.points {
        assert!((p.error - 0.05).abs() < 1e-12);
        assert!((p.whitened_residual.unwrap() + 0.5).abs() < 1e-10);
        // 100 * 0.05 / (2x + 1)
        let x = p.x.unwrap();
        assert!((p.relative_error_pct.unwrap() - 5.0 / (2.0 * x + 1.0)).abs() < 1e-9);
    }
    assert!((c.summary.rmse - 0.05).abs() < 1e-12);
    assert!((c.summary.mean_error - 0.05).abs() < 1e-12);
    // chi2/dof = (0.05 / 0.1)^2 = 0.25.
    assert!((c.summary.chi2_per_dof.unwrap() - 0.25).abs() < 1e-10);
    // Shift 0.05 with standard error 0.1 / sqrt(11) = 0.0302: z = 1.658 < 2, so no finding;
    // nothing is left after removing it.
    let sh = &c.failure.shift;
    assert!((sh.shift - 0.05).abs() < 1e-12);
    assert!((sh.z.unwrap() - 0.05 / (0.1 / 11f64.sqrt())).abs() < 1e-9);
    assert!(!sh.significant);
    assert!(sh.chi2_after_shift.unwrap() < 1e-20);
    assert!(c.failure.consistent && c.failure.regions.is_empty());
    // Adding a simulation sigma of 0.1 * sqrt(3) doubles the combined sigma: chi2/dof 0.0625.
    let s2 = one("e", curve("c", xs.clone(), xs.iter().map(|x| 2.0 * x + 1.05).collect(), 0.1 * 3f64.sqrt()));
    let r2 = compare(&m, &s2, &CompareOptions::default()).unwrap();
    assert!((r2.comparisons[0].summary.chi2_per_dof.unwrap() - 0.0625).abs() < 1e-10);
}

fn sine(n: usize) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let y = x.iter().map(|x| (std::f64::consts::TAU * x).sin()).collect();
    (x, y)
}

#[test]
fn injected_step_is_located() {
    // Measured sin(2 pi x) at 101 points (sigma 0.05); the model equals it except for a
    // step of +0.5 (10 sigma) over points 40..=60, i.e. x = 0.4 to 0.6.
    let (x, y) = sine(101);
    let ys: Vec<f64> = y.iter().enumerate().map(|(i, v)| if (40..=60).contains(&i) { v + 0.5 } else { *v }).collect();
    let m = one("crush", curve("load", x.clone(), y, 0.05));
    let s = one("crush", curve("load", x, ys, 0.0));
    let r = compare(&m, &s, &CompareOptions::default()).unwrap();
    let c = &r.comparisons[0];
    assert_eq!(c.failure.regions.len(), 1, "{:?}", c.failure.regions);
    let reg = &c.failure.regions[0];
    assert_eq!((reg.start_index, reg.end_index, reg.points), (40, 60, 21));
    assert_eq!((reg.x_from, reg.x_to), (Some(0.4), Some(0.6)));
    assert_eq!(reg.direction, Direction::ModelAbove);
    assert!((reg.mean_error - 0.5).abs() < 1e-12);
    assert!((reg.max_abs_whitened.unwrap() - 10.0).abs() < 1e-9);
    // chi2 = 21 * 10^2 over 101 points.
    assert!((c.summary.chi2_per_dof.unwrap() - 2100.0 / 101.0).abs() < 1e-9);
    // With the mean shift (0.5 * 21 / 101) removed the residual is + inside the step and
    // - outside: 3 sign runs where 2*21*80/101 + 1 = 34.3 are expected for noise.
    let st = &c.failure.structure;
    assert_eq!(st.runs, Some(3));
    assert!((st.expected_runs.unwrap() - (2.0 * 21.0 * 80.0 / 101.0 + 1.0)).abs() < 1e-9);
    assert!(st.structured && st.runs_z.unwrap() < -2.0);
    assert!(c.failure.findings[0].contains("model above the measurement beyond 2 sigma at x = 0.4000 to 0.6000"));
    // The residual plot shades the region.
    let svg = dem_analysis::plot::comparison_residual_svg(c, 2.0).unwrap();
    assert!(svg.starts_with("<svg"));
}

#[test]
fn injected_shift_is_a_shift_not_a_region() {
    // A uniform offset of +0.03 (0.6 sigma) stays inside 2 sigma at every point, but over
    // 101 points its standard error is 0.05 / sqrt(101) = 0.004975: z = 6.03.
    let (x, y) = sine(101);
    let ys: Vec<f64> = y.iter().map(|v| v + 0.03).collect();
    let m = one("crush", curve("load", x.clone(), y, 0.05));
    let s = one("crush", curve("load", x, ys, 0.0));
    let c = compare(&m, &s, &CompareOptions::default()).unwrap().comparisons.remove(0);
    assert!(c.failure.regions.is_empty());
    let sh = &c.failure.shift;
    assert!((sh.shift - 0.03).abs() < 1e-12);
    assert!((sh.z.unwrap() - 0.03 / (0.05 / 101f64.sqrt())).abs() < 1e-8);
    assert!(sh.significant);
    // Nothing but the shift: the rest is zero, so no structure is claimed.
    assert!(sh.chi2_after_shift.unwrap() < 1e-18);
    assert!(!c.failure.structure.structured);
    assert!(!c.failure.consistent);
    assert!(c.failure.findings.iter().any(|f| f.starts_with("systematic shift: model higher by 0.0300")));
}

#[test]
fn per_slice_vector_names_the_failing_slices() {
    // Study Table 3, experiment 10 (0.9 J/m^2) per slice against a flat measurement of
    // 29.156 +- 1 deg per slice: errors -1.300, -3.888, -3.370, +0.188, -3.393, +2.270.
    let sim = [27.856, 25.268, 25.786, 29.344, 25.763, 31.426];
    let labels: Vec<String> = (0..6).map(|k| (60 * k).to_string()).collect();
    let m =
        one("cylinder_lift", Observable::vector("slices", "stacking_angle", "deg", labels.clone(), vec![29.156; 6], vec![1.0; 6]).unwrap());
    let s = one("cylinder_lift", Observable::vector("slices", "stacking_angle", "deg", labels, sim.to_vec(), vec![0.0; 6]).unwrap());
    let c = compare(&m, &s, &CompareOptions::default()).unwrap().comparisons.remove(0);
    let regions: Vec<(String, String, Direction)> =
        c.failure.regions.iter().map(|r| (r.from_label.clone(), r.to_label.clone(), r.direction)).collect();
    assert_eq!(
        regions,
        vec![
            ("60".into(), "120".into(), Direction::ModelBelow),
            ("240".into(), "240".into(), Direction::ModelBelow),
            ("300".into(), "300".into(), Direction::ModelAbove),
        ]
    );
    let chi2: f64 = sim.iter().map(|v| (v - 29.156f64).powi(2)).sum();
    assert!((c.summary.chi2.unwrap() - chi2).abs() < 1e-9);
    // Mean of the six slices is 27.5738 (the table prints 27.614): 5.4267 % off.
    let mean = sim.iter().sum::<f64>() / 6.0;
    assert!((c.summary.relative_error_of_mean_pct.unwrap() - 100.0 * (29.156 - mean) / 29.156).abs() < 1e-9);
    assert_eq!(c.summary.max_abs_error_at, "60");
}

#[test]
fn comparison_is_symmetric_and_survives_the_file_formats() {
    let (x, y) = sine(41);
    let ys: Vec<f64> = y.iter().map(|v| 1.1 * v + 0.01).collect();
    let m = one("crush", curve("load", x.clone(), y, 0.05));
    let s = one("crush", curve("load", x, ys, 0.02));
    let opts = CompareOptions::default();
    let ab = compare(&m, &s, &opts).unwrap();
    let ba = compare(&s, &m, &opts).unwrap();
    // Same points, opposite errors, same chi2 (sigma is combined in quadrature).
    for (p, q) in ab.comparisons[0].points.iter().zip(&ba.comparisons[0].points) {
        assert!((p.error + q.error).abs() < 1e-15);
    }
    assert!((ab.overall.chi2.unwrap() - ba.overall.chi2.unwrap()).abs() < 1e-9);
    // Writing the simulated side as TOML, CSV or JSON and reading it back changes nothing.
    let via_toml = MeasurementSet::from_toml_str(&s.to_toml_string().unwrap(), "s.toml").unwrap();
    let via_csv = MeasurementSet::from_csv_str(&s.to_csv_string(), "s.csv").unwrap();
    let via_json = MeasurementSet::from_json_str(&s.to_json_string().unwrap(), "s.json").unwrap();
    for back in [via_toml, via_csv, via_json] {
        assert_eq!(compare(&m, &back, &opts).unwrap(), ab);
    }
}

#[test]
fn residuals_and_weights_for_the_diagnosis() {
    let m = one("e", Observable::vector("v", "k", "u", vec!["a".into(), "b".into()], vec![1.0, 2.0], vec![0.3, 0.4]).unwrap());
    let s = one("e", Observable::vector("v", "k", "u", vec!["b".into(), "a".into()], vec![2.5, 0.0], vec![0.3, 0.4]).unwrap());
    let r = compare(&m, &s, &CompareOptions::default()).unwrap();
    let c = &r.comparisons[0];
    // Matched by label: a: 1 - 0 = 1, sigma sqrt(0.09 + 0.16) = 0.5; b: 2 - 2.5 = -0.5, sigma 0.5.
    assert_eq!(c.residuals(), vec![1.0, -0.5]);
    assert_eq!(c.uncertainties(), vec![0.5, 0.5]);
    assert_eq!(c.weights().unwrap(), vec![2.0, 2.0]);
    assert_eq!(c.whitened_residuals().unwrap(), vec![2.0, -1.0]);
    assert_eq!(r.whitened_residuals().unwrap(), vec![2.0, -1.0]);
    assert_eq!(r.residual_vector()[1].label, "b");
    // Without any uncertainty the residual cannot be whitened; the error names the point.
    let m0 = one("e", Observable::scalar("x", "k", "u", 1.0, 0.0));
    let s0 = one("e", Observable::scalar("x", "k", "u", 1.2, 0.0));
    let r0 = compare(&m0, &s0, &CompareOptions::default()).unwrap();
    let e = r0.whitened_residuals().unwrap_err().to_string();
    assert!(e.contains("observable `x`") && e.contains("uncertainty"), "{e}");
    // 20 % off with no uncertainty: fails by the 5 % relative tolerance.
    assert!(r0.comparisons[0].points[0].fails);
}

#[test]
fn mismatches_are_errors_or_listed() {
    let m = one("e", Observable::scalar("x", "k", "u", 1.0, 0.1));
    let s = one("e", curve("x", vec![0.0, 1.0], vec![0.0, 1.0], 0.0));
    let e = compare(&m, &s, &CompareOptions::default()).unwrap_err().to_string();
    assert!(e.contains("observable `x`") && e.contains("scalar") && e.contains("curve"), "{e}");
    let other = one("f", Observable::scalar("x", "k", "u", 1.0, 0.1));
    let r = compare(&m, &other, &CompareOptions::default()).unwrap();
    assert!(r.comparisons.is_empty());
    assert_eq!(r.unmatched_measured, vec!["e/x"]);
    assert_eq!(r.unmatched_simulated, vec!["f/x"]);
    // Curves that do not overlap.
    let a = one("e", curve("c", vec![0.0, 1.0], vec![0.0, 1.0], 0.1));
    let b = one("e", curve("c", vec![2.0, 3.0], vec![0.0, 1.0], 0.1));
    assert!(compare(&a, &b, &CompareOptions::default()).unwrap_err().to_string().contains("do not overlap"));
}

#[test]
fn report_files_markdown_and_json() {
    let (x, y) = sine(101);
    let ys: Vec<f64> = y.iter().enumerate().map(|(i, v)| if (40..=60).contains(&i) { v + 0.5 } else { *v }).collect();
    let mut m = one("crush", curve("load", x.clone(), y, 0.05));
    let mut s = one("crush", curve("load", x, ys, 0.0));
    m.push("cylinder_lift", Observable::scalar("stacking_angle", "stacking_angle", "deg", 29.156, 1.0));
    s.push("cylinder_lift", Observable::scalar("stacking_angle", "stacking_angle", "deg", 27.614, 0.0));
    let r = compare(&m, &s, &CompareOptions::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("dem-analysis-report-{}", std::process::id()));
    let files = r.write(&dir, "report", "Model versus measurement").unwrap();
    let md = std::fs::read_to_string(&files.markdown).unwrap();
    assert!(md.starts_with("# Model versus measurement"));
    assert!(md.contains("| crush | load | load_displacement | 101 |"));
    assert!(md.contains("fails in regions"));
    assert!(
        md.contains("| cylinder_lift | stacking_angle | stacking_angle | 1 | 29.1560 | 27.6140 | -1.5420 | 5.289 | 2.378 | consistent |"),
        "{md}"
    );
    assert!(md.contains("![load overlay](report-crush-load-overlay.svg)"));
    assert_eq!(files.plots.len(), 2);
    for p in &files.plots {
        assert!(std::fs::read_to_string(p).unwrap().starts_with("<svg"));
    }
    let json: ComparisonReport = serde_json::from_str(&std::fs::read_to_string(&files.json).unwrap()).unwrap();
    assert_eq!(json, r);
    std::fs::remove_dir_all(&dir).ok();
}
