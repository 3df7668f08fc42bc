//! Stacking angle by radial slices on synthetic particle piles of known angle.
//!
//! Every pile is a real particle cloud (see `analysis_support`): spheres of random radius
//! (1 mm +- 20 %) adsorbed tangent under a cone surface, a sub-surface shell filling the
//! gaps, and a lattice-filled interior; footprint radius 100 particle radii. The issue asks
//! for each slice's angle within 0.5 degree of the design angle, with and without noise.

mod analysis_support;

use analysis_support::ConeSpec;
use dem_analysis::AnalysisError;
use dem_analysis::stacking::{FlankWindow, StackingConfig, measure, measure_file};
use dem_core::Snapshot;

const ANGLES: [f64; 4] = [10.0, 20.0, 30.0, 45.0];

/// Checks every slice within 0.5 degree (the requirement) and the mean of the six
/// within 0.2 degree (six slices with independent errors shrink the error by sqrt(6):
/// 0.5 / sqrt(6) = 0.204).
fn check_slices(spec: &ConeSpec, cfg: &StackingConfig, what: &str) -> dem_analysis::StackingResult {
    let pile = spec.build();
    let res = measure(&pile, cfg).unwrap();
    assert_eq!(res.slices.len(), 6);
    let mut mean_design = 0.0;
    for s in &res.slices {
        let design = spec.angle_at(s.azimuth_deg);
        mean_design += design / 6.0;
        assert!((s.angle_deg - design).abs() < 0.5, "{what}: slice {} deg measured {:.3}, built {design}", s.azimuth_deg, s.angle_deg);
    }
    assert!((res.mean_deg - mean_design).abs() < 0.2, "{what}: mean {:.3}, built {mean_design}", res.mean_deg);
    res
}

#[test]
fn noise_free_cones_recovered_per_slice() {
    for (k, &angle) in ANGLES.iter().enumerate() {
        let spec = ConeSpec::new(angle, 100 + k as u64);
        let res = check_slices(&spec, &StackingConfig::default(), &format!("{angle} deg cone"));
        // The envelope of tangent spheres departs from the cone by a fraction of a radius
        // over a flank tens of radii long, so the line explains almost everything.
        for s in &res.slices {
            assert!(s.fit.r_squared > 0.99, "{angle} deg slice {}: R2 {}", s.azimuth_deg, s.fit.r_squared);
            assert!(s.fit.n >= 20, "{angle} deg slice {}: {} fit points", s.azimuth_deg, s.fit.n);
        }
    }
}

#[test]
fn noisy_cones_with_loose_particles_recovered_per_slice() {
    // Depth noise +-0.3 radius along the normal, and 300 loose particles on the plate
    // beyond the toe, which the toe rule must ignore.
    for (k, &angle) in ANGLES.iter().enumerate() {
        let mut spec = ConeSpec::new(angle, 200 + k as u64);
        spec.noise = 0.3;
        spec.strays = 300;
        check_slices(&spec, &StackingConfig::default(), &format!("noisy {angle} deg cone"));
    }
}

#[test]
fn skewed_pile_per_slice_differences_recovered() {
    // theta(phi) = 30 + 10 cos(phi): 40 deg at 0, 35 at 60/300, 25 at 120/240, 20 at 180.
    for noise in [0.0, 0.3] {
        let mut spec = ConeSpec::new(30.0, 300);
        spec.skew_deg = 10.0;
        spec.noise = noise;
        let res = check_slices(&spec, &StackingConfig::default(), &format!("skewed pile, noise {noise}"));
        let a: Vec<f64> = res.slices.iter().map(|s| s.angle_deg).collect();
        // The steep-minus-shallow difference is built as 20 deg; each slice is within 0.5.
        assert!((a[0] - a[3] - 20.0).abs() < 1.0, "0 - 180 deg: {}", a[0] - a[3]);
        assert!(a[0] > a[1] && a[1] > a[2] && a[2] > a[3], "{a:?}");
        assert!(a[5] > a[4] && a[4] > a[3], "{a:?}");
        // Sample std of the built angles {40, 35, 25, 20, 25, 35} is sqrt(300 / 5) = 7.746.
        assert!((res.std_deg - 60f64.sqrt()).abs() < 0.5, "std {}", res.std_deg);
        // Given the true axis, the same holds.
        let given = StackingConfig { axis: Some(spec.axis), ..Default::default() };
        check_slices(&spec, &given, "skewed pile, axis given");
    }
}

#[test]
fn axis_found_from_the_crest() {
    // The true axis is (13, -21) mm. The crest band holds a handful of particles, so the
    // found axis is good to about a particle radius (1 mm).
    for (k, &angle) in ANGLES.iter().enumerate() {
        let spec = ConeSpec::new(angle, 400 + k as u64);
        let res = measure(&spec.build(), &StackingConfig::default()).unwrap();
        assert!(res.axis_found);
        let off = ((res.axis[0] - spec.axis[0]).powi(2) + (res.axis[1] - spec.axis[1]).powi(2)).sqrt();
        assert!(off < 1e-3, "{angle} deg: axis off by {off} m");
        // The base is the lowest particle bottom, on the plate at z = 0.05 m; the radius
        // spread puts it within 1e-6 m of the plate for these clouds.
        assert!((res.base_height - spec.base).abs() < 1e-6, "base {}", res.base_height);
    }
}

#[test]
fn height_window_agrees() {
    // The reference notes' 20-80 % of crest height window on a noisy 30 deg cone.
    let mut spec = ConeSpec::new(30.0, 500);
    spec.noise = 0.3;
    let cfg = StackingConfig { flank: FlankWindow::Height { lower: 0.2, upper: 0.8 }, ..Default::default() };
    check_slices(&spec, &cfg, "height window");
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dem-analysis-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn pile_from_csv_file_measures_the_same() {
    let spec = ConeSpec::new(25.0, 600);
    let pile = spec.build();
    let dir = temp_dir("csv");
    let path = dir.join("pile.csv");
    dem_analysis::io::write_particles_csv(&pile, &path).unwrap();
    let from_file = measure_file(&path, &StackingConfig::default()).unwrap();
    let from_memory = measure(&pile, &StackingConfig::default()).unwrap();
    // The CSV keeps full precision, so the results are identical, not just close.
    assert_eq!(from_file, from_memory);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn pile_from_vtk_frame_measures_the_same() {
    // Our own VTK frame (dem-core's writer, Float64 binary arrays) reads back bit for bit.
    let spec = ConeSpec::new(35.0, 650);
    let pile = spec.build();
    let dir = temp_dir("vtu");
    let path = dir.join("pile.vtu");
    dem_core::output::vtk::write_vtu(&path, &dem_core::output::vtk::snapshot_frame(&pile)).unwrap();
    let from_file = measure_file(&path, &StackingConfig::default()).unwrap();
    assert_eq!(from_file, measure(&pile, &StackingConfig::default()).unwrap());
    // A frame without radii is an error that names the missing field.
    let mut frame = dem_core::output::vtk::snapshot_frame(&pile);
    frame.point_fields.retain(|f| f.name != "radius");
    let bad = dir.join("no_radius.vtu");
    dem_core::output::vtk::write_vtu(&bad, &frame).unwrap();
    let e = measure_file(&bad, &StackingConfig::default()).unwrap_err().to_string();
    assert!(e.contains("radius"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_piles_and_configs_are_errors() {
    let cfg = StackingConfig::default();
    let empty = Snapshot::default();
    assert!(matches!(measure(&empty, &cfg), Err(AnalysisError::Invalid { .. })));

    let mut nan = ConeSpec::new(30.0, 700).build();
    nan.position[5][2] = f64::NAN;
    let e = measure(&nan, &cfg).unwrap_err().to_string();
    assert!(e.contains("position[5][2]") && e.contains("finite"), "{e}");

    let mut zero = ConeSpec::new(30.0, 700).build();
    zero.radius[3] = 0.0;
    let e = measure(&zero, &cfg).unwrap_err().to_string();
    assert!(e.contains("radius[3]"), "{e}");

    // An axis 1 m on the +x side of the pile: the 0 deg slice (pointing along +x, away
    // from the pile, and measured first) holds no particle; the error names that slice.
    let pile = ConeSpec::new(30.0, 700).build();
    let far = StackingConfig { axis: Some([1.0, -0.021]), ..Default::default() };
    let e = measure(&pile, &far).unwrap_err().to_string();
    assert!(e.contains("slice at 0 deg") && e.contains("no particle"), "{e}");

    let swapped = StackingConfig { flank: FlankWindow::Radius { inner: 0.8, outer: 0.2 }, ..Default::default() };
    let e = measure(&pile, &swapped).unwrap_err().to_string();
    assert!(e.contains("stacking.flank"), "{e}");

    // A single flat layer is no pile: its crest is below the toe height.
    let layer: Vec<[f64; 3]> = (0..400).map(|i| [0.002 * (i % 20) as f64, 0.002 * (i / 20) as f64, 0.001]).collect();
    let flat = Snapshot::from_positions(layer, vec![0.001; 400]);
    let e = measure(&flat, &cfg).unwrap_err().to_string();
    assert!(e.contains("toe height"), "{e}");

    // A particle file with a missing column names the line and column.
    let dir = temp_dir("badcsv");
    let path = dir.join("scan.csv");
    std::fs::write(&path, "id,x,y,z,radius\n0,0,0,0.001,0.001\n1,0.002,0,0.001\n").unwrap();
    let e = measure_file(&path, &cfg).unwrap_err().to_string();
    assert!(e.contains("line 3, column `radius`"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plots_draw_every_slice() {
    let spec = ConeSpec::new(30.0, 800);
    let pile = spec.build();
    let res = measure(&pile, &StackingConfig::default()).unwrap();
    let profiles = dem_analysis::plot::stacking_profiles_svg(&res).unwrap();
    assert!(profiles.starts_with("<svg"));
    for az in [0, 60, 120, 180, 240, 300] {
        assert!(profiles.contains(&format!("{az} deg: ")), "no panel for {az} deg");
    }
    let top = dem_analysis::plot::stacking_top_view_svg(&pile, &res).unwrap();
    assert!(top.contains("top view") && top.contains("300 deg: "));
}
