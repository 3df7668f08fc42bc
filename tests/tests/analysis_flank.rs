//! Flank detection, the data-found axis and the silhouette estimator on synthetic piles
//! of known geometry (see `analysis_support::PileSpec`): spheres of radius 1 mm +- 20 %
//! lying under the surface of cones of 10 to 50 degrees, a frustum whose flat top covers
//! half its radius, a low cone ringed by a monolayer apron, and a 55 degree column under
//! a flat cap. Each is measured by both estimators with their defaults (axis found from
//! the data); every slice angle and every silhouette flank line must be within 0.5 degree
//! of the built flank angle, the frustum's top radius within a particle diameter (2 mm)
//! and the axis within half a diameter (1 mm).

mod analysis_support;

use analysis_support::PileSpec;
use dem_analysis::stacking::{AngleConfig, BothResult, measure_both};

/// Half a particle diameter: the axis tolerance.
const AXIS_TOL: f64 = 0.001;
/// One particle diameter: the top-radius tolerance.
const TOP_TOL: f64 = 0.002;

fn off_axis(spec: &PileSpec, axis: [f64; 2]) -> f64 {
    ((axis[0] - spec.axis[0]).powi(2) + (axis[1] - spec.axis[1]).powi(2)).sqrt()
}

/// Measures `spec` by both estimators and checks every angle and the axes; returns the
/// result for further checks.
fn check(spec: &PileSpec, what: &str) -> BothResult {
    let both = measure_both(&spec.build(), &AngleConfig::default()).unwrap();
    let (s, v) = (&both.slices, &both.silhouette);
    let slice_angles: Vec<f64> = s.slices.iter().map(|x| x.angle_deg).collect();
    let line_angles: Vec<f64> = v.lines.iter().map(|x| x.angle_deg).collect();
    // The recovered numbers, for the record (`cargo test -- --nocapture`).
    eprintln!(
        "{what}: built {} deg; slices {:?} mean {:.3}; silhouette {:?} mean {:.3}; top r {:.2}/{:.2} mm h {:.2}/{:.2} mm; axis off {:.3} mm",
        spec.angle_deg,
        slice_angles.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>(),
        s.mean_deg,
        line_angles.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>(),
        v.mean_deg,
        1e3 * s.top_radius,
        1e3 * v.top_radius,
        1e3 * s.top_height,
        1e3 * v.top_height,
        1e3 * off_axis(spec, s.axis)
    );
    assert_eq!(s.slices.len(), 6);
    assert_eq!(v.lines.len(), 6);
    assert!(s.axis_found && v.axis_found);
    assert!(off_axis(spec, s.axis) < AXIS_TOL, "{what}: axis off by {} m", off_axis(spec, s.axis));
    for x in &s.slices {
        assert!(
            (x.angle_deg - spec.angle_deg).abs() < 0.5,
            "{what}: slice {} deg measured {:.3}, built {}",
            x.azimuth_deg,
            x.angle_deg,
            spec.angle_deg
        );
    }
    for l in &v.lines {
        assert!((l.angle_deg - spec.angle_deg).abs() < 0.5, "{what}: {} measured {:.3}, built {}", l.label(), l.angle_deg, spec.angle_deg);
    }
    both
}

#[test]
fn cones_10_to_50_degrees() {
    for (k, angle) in [10.0, 20.0, 30.0, 40.0, 50.0].into_iter().enumerate() {
        let spec = PileSpec::cone(angle, 1000 + k as u64);
        check(&spec, &format!("{angle} deg cone"));
    }
}

#[test]
fn frustum_flat_top_over_half_its_radius() {
    // Foot radius 100 mm, top radius 50 mm, flank 30 deg: height 50 tan 30 = 28.87 mm.
    for noise in [0.0, 0.3] {
        let mut spec = PileSpec::frustum(30.0, 0.05, 0.05 * 30f64.to_radians().tan(), 2000 + (10.0 * noise) as u64);
        spec.noise = noise;
        let both = check(&spec, &format!("frustum, noise {noise}"));
        // The sphere tops on the flank sit r (1 / cos 30 - 1) = 0.155 mm below the surface
        // they touch, the plateau tops on it, so the fitted flank meets the top level
        // r tan(15 deg) = 0.27 mm inside the surface corner at 50 mm: 49.73 mm.
        for x in &both.slices.slices {
            assert!((x.top_radius - 0.05).abs() < TOP_TOL, "slice {}: top radius {}", x.azimuth_deg, x.top_radius);
            assert!((x.top_height - spec.height).abs() < TOP_TOL, "slice {}: top height {}", x.azimuth_deg, x.top_height);
        }
        for l in &both.silhouette.lines {
            assert!((l.top_radius - 0.05).abs() < TOP_TOL, "{}: top radius {}", l.label(), l.top_radius);
            assert!((l.top_height - spec.height).abs() < TOP_TOL, "{}: top height {}", l.label(), l.top_height);
        }
        assert!((both.slices.top_radius - 0.05).abs() < TOP_TOL && (both.silhouette.top_radius - 0.05).abs() < TOP_TOL);
    }
}

#[test]
fn fixed_radius_window_is_biased_on_flat_tops() {
    // Why detection is the default: the old window (20-80 % of the toe radius) fits mostly
    // the plateau of the frustum (it starts at 20 mm, the plateau ends at 50 mm), so the
    // line through plateau and flank reads far below 30 deg (13.9 deg on this pile); the
    // detected flank reads 30 within 0.5 (checked above). Kept as an option.
    use dem_analysis::stacking::{FlankWindow, StackingConfig, measure};
    let pile = PileSpec::frustum(30.0, 0.05, 0.05 * 30f64.to_radians().tan(), 2000).build();
    let old = StackingConfig { flank: FlankWindow::Radius { inner: 0.2, outer: 0.8 }, ..Default::default() };
    let res = measure(&pile, &old).unwrap();
    assert!(res.mean_deg < 20.0, "old window: {}", res.mean_deg);
    // The old window's top is the crest: its line reaches the crest level inside the
    // plateau edge, not at it.
    assert!(res.top_radius < 0.04, "old window top radius {}", res.top_radius);
}

#[test]
fn low_cone_with_a_monolayer_apron() {
    // 30 mm of one loose layer around the 100 mm toe of a 17.6 mm high heap: the apron's
    // top (2 mm) is what the toe piece of the detection fits, so it neither enters the
    // flank nor moves the toe outward.
    for noise in [0.0, 0.3] {
        let mut spec = PileSpec::cone(10.0, 3000 + (10.0 * noise) as u64);
        spec.apron_width = 0.03;
        spec.noise = noise;
        let both = check(&spec, &format!("10 deg cone with apron, noise {noise}"));
        for x in &both.slices.slices {
            // The flank of tangent 1 mm spheres reaches the plate 2 / tan 10 = 11 mm inside
            // the 100 mm foot; the toe is read there, not at the apron's 130 mm edge.
            assert!(x.toe_radius > 0.08 && x.toe_radius < 0.1, "slice {}: toe at {}", x.azimuth_deg, x.toe_radius);
        }
    }
}

#[test]
fn column_55_degrees_under_a_flat_cap() {
    // Cap radius 40 mm, 60 mm high: the flank spans only 42 mm horizontally.
    for noise in [0.0, 0.3] {
        let mut spec = PileSpec::frustum(55.0, 0.04, 0.06, 4000 + (10.0 * noise) as u64);
        spec.noise = noise;
        let both = check(&spec, &format!("55 deg column, noise {noise}"));
        assert!((both.slices.top_radius - 0.04).abs() < TOP_TOL, "top radius {}", both.slices.top_radius);
        assert!((both.silhouette.top_radius - 0.04).abs() < TOP_TOL, "top radius {}", both.silhouette.top_radius);
    }
}

/// Nearly standing columns, as a cohesive plug left by the lifted tube: sides of 75 and
/// 85 degrees under a flat cap of 20 mm radius, 40 mm high. By radius their flanks
/// span 10.7 and 3.5 mm, five and two bins; both estimators read them by height
/// (`flank::choose`).
#[test]
fn nearly_standing_columns_are_read_by_height() {
    for (angle, seed) in [(75.0, 7500), (85.0, 8500)] {
        let spec = PileSpec::frustum(angle, 0.02, 0.04, seed);
        let both = check(&spec, &format!("{angle} deg column"));
        assert!(both.slices.slices.iter().all(|s| s.side_fit.is_some()), "{angle} deg: every slice read by height");
        assert!(both.silhouette.lines.iter().all(|l| l.side_fit.is_some()), "{angle} deg: every flank line read by height");
        assert!((both.slices.top_radius - 0.02).abs() < TOP_TOL, "top radius {}", both.slices.top_radius);
        assert!((both.silhouette.top_radius - 0.02).abs() < TOP_TOL, "top radius {}", both.silhouette.top_radius);
    }
}

/// A cohesive plug's top is uneven: here a clump of 3 x 3 x 3 spheres 12 mm off the axis
/// on the flat cap of an 85 degree column. The top band then holds the clump alone and
/// the default axis (top area) lands on it; the volume rule stays on the column's axis,
/// and with it both estimators read the sides.
#[test]
fn the_volume_axis_holds_on_a_plug_with_a_clump_on_top() {
    use dem_analysis::stacking::AxisRule;
    let spec = PileSpec::frustum(85.0, 0.02, 0.04, 8600);
    let built = spec.build();
    let (mut pos, mut rad) = (built.position.clone(), built.radius.clone());
    for (i, j, k) in (0..27).map(|n| (n % 3, (n / 3) % 3, n / 9)) {
        pos.push([
            spec.axis[0] + 0.012 + 0.002 * i as f64,
            spec.axis[1] + 0.002 * j as f64,
            spec.base + spec.height + 0.001 + 0.002 * k as f64,
        ]);
        rad.push(0.001);
    }
    let pile = dem_core::Snapshot::from_positions(pos, rad);
    let mut config = AngleConfig::default();
    let top_area = measure_both(&pile, &config).unwrap();
    assert!(off_axis(&spec, top_area.slices.axis) > 0.005, "the top band holds the clump: {:?}", top_area.slices.axis);
    (config.slices.axis_rule, config.silhouette.axis_rule) = (AxisRule::Volume, AxisRule::Volume);
    let both = measure_both(&pile, &config).unwrap();
    assert!(off_axis(&spec, both.slices.axis) < AXIS_TOL, "volume axis off by {} m", off_axis(&spec, both.slices.axis));
    // Both means within 0.5 degree. The slice at 0 degrees runs through the clump, which
    // stands on its rim and raises the top it reads by 2 mm: 84.2 degrees there.
    for (what, mean) in [("slices", both.slices.mean_deg), ("silhouettes", both.silhouette.mean_deg)] {
        assert!((mean - 85.0).abs() < 0.5, "{what}: {mean}");
    }
}

#[test]
fn skewed_pile_silhouette_reads_the_outer_envelope() {
    // theta(phi) = 30 + 10 cos(phi) around an apex on the axis. A slice reads its own
    // azimuth's angle; a silhouette flank facing psi is the outermost of all profiles of
    // its half-space, of slope min over phi in (psi - 90, psi + 90) of
    // tan(theta(phi)) / cos(phi - psi): 28.00 deg facing 90 and 270 (the shallow side
    // shows beside the 30 deg meridian), 37.9 facing 30 and 330, 20.9 facing 150 and 210.
    let mut spec = analysis_support::ConeSpec::new(30.0, 300);
    spec.skew_deg = 10.0;
    let both = measure_both(&spec.build(), &AngleConfig::default()).unwrap();
    for x in &both.slices.slices {
        assert!((x.angle_deg - spec.angle_at(x.azimuth_deg)).abs() < 0.5, "slice {}: {}", x.azimuth_deg, x.angle_deg);
    }
    for l in &both.silhouette.lines {
        let psi = l.facing_deg.to_radians();
        let slope = (1..18000)
            .map(|k| {
                let phi = psi - std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 18000.0;
                spec.angle_at(phi.to_degrees()).to_radians().tan() / (phi - psi).cos()
            })
            .fold(f64::INFINITY, f64::min);
        let envelope = slope.atan().to_degrees();
        assert!(
            (l.angle_deg - envelope).abs() < 0.5,
            "{} (facing {}): {:.3}, envelope {envelope:.3}",
            l.label(),
            l.facing_deg,
            l.angle_deg
        );
        if l.facing_deg == 90.0 || l.facing_deg == 270.0 {
            assert!((envelope - 28.0).abs() < 0.05, "{envelope}");
        }
    }
}

#[test]
fn report_rows_files_and_mean_line() {
    let spec = PileSpec::frustum(30.0, 0.05, 0.05 * 30f64.to_radians().tan(), 5000);
    let pile = spec.build();
    let dir = std::env::temp_dir().join(format!("dem-analysis-flank-report-{}", std::process::id()));
    let csv = dir.join("pile.csv");
    std::fs::create_dir_all(&dir).unwrap();
    dem_analysis::io::write_particles_csv(&pile, &csv).unwrap();
    let from_file = dem_analysis::stacking::measure_both_file(&csv, &AngleConfig::default()).unwrap();
    let both = measure_both(&pile, &AngleConfig::default()).unwrap();
    assert_eq!(from_file, both);
    let rows = dem_analysis::stacking::table_rows(&both);
    assert_eq!(rows.len(), 7);
    assert_eq!(rows[0].slice.as_deref(), Some("0 deg"));
    assert_eq!(rows[0].silhouette.as_deref(), Some("view 0 deg left"));
    assert_eq!(rows[6].row, "mean");
    assert_eq!(rows[6].slice_angle_deg, Some(both.slices.mean_deg));
    assert_eq!(rows[6].silhouette_angle_deg, Some(both.silhouette.mean_deg));
    let line = both.mean_line();
    assert_eq!(line, format!("mean: {:.3} deg", both.slices.mean_deg));
    let mean: f64 = line.trim_start_matches("mean: ").trim_end_matches(" deg").parse().unwrap();
    assert!((mean - 30.0).abs() < 0.5, "{line}");
    let table = dem_analysis::stacking::both::format_table(&both);
    assert!(table.contains("view 240 deg right") && table.contains(&line), "{table}");
    let out = dir.join("report");
    let files = dem_analysis::stacking::write_report(&out, &both).unwrap();
    let names: Vec<String> = files.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(
        names,
        ["stacking_angle.csv", "stacking_angle.json", "stacking_slices.svg", "stacking_silhouettes.svg", "stacking_top_view.svg"]
    );
    let csv_text = std::fs::read_to_string(&files[0]).unwrap();
    assert!(csv_text.starts_with("row,slice,slice_angle_deg,"));
    assert_eq!(csv_text.lines().count(), 8);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&files[1]).unwrap()).unwrap();
    assert_eq!(json["silhouette"]["lines"].as_array().unwrap().len(), 6);
    assert!((json["slices"]["mean_deg"].as_f64().unwrap() - both.slices.mean_deg).abs() < 1e-12);
    let sil = std::fs::read_to_string(&files[3]).unwrap();
    assert!(sil.starts_with("<svg") && sil.contains("view 120 deg right: "));
    let top = std::fs::read_to_string(&files[4]).unwrap();
    assert!(top.contains("silhouettes") && top.contains("300 deg: "));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn degenerate_piles_are_errors_naming_the_view() {
    use dem_analysis::stacking::silhouette::{SilhouetteConfig, measure};
    // A single flat layer: the silhouette holds no pile above the toe height.
    let layer: Vec<[f64; 3]> = (0..400).map(|i| [0.002 * (i % 20) as f64, 0.002 * (i / 20) as f64, 0.001]).collect();
    let flat = dem_core::Snapshot::from_positions(layer, vec![0.001; 400]);
    let e = measure(&flat, &SilhouetteConfig::default()).unwrap_err().to_string();
    assert!(e.contains("silhouette viewed from 0 deg, left flank") && e.contains("toe height"), "{e}");
    // An axis 1 m off along -y: seen from 0 deg (whose right is +y) the whole pile lies
    // right of it and the left half of the image is empty; the error names that side.
    let pile = PileSpec::cone(30.0, 6000).build();
    let far = SilhouetteConfig { axis: Some([0.013, -1.0]), ..Default::default() };
    let e = measure(&pile, &far).unwrap_err().to_string();
    assert!(e.contains("silhouette viewed from 0 deg, left flank") && e.contains("no particle"), "{e}");
    let bad = SilhouetteConfig { views_deg: vec![], ..Default::default() };
    assert!(measure(&pile, &bad).unwrap_err().to_string().contains("silhouette.views_deg"));
    assert!(measure(&dem_core::Snapshot::default(), &SilhouetteConfig::default()).is_err());
}
