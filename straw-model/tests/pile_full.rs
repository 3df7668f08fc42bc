//! The full-size pile (`scenes/pile.toml`, 6,000 particles) and the study's whole
//! surface-energy sweep (Table 3: 0 to 0.9 J/m^2 in steps of 0.1), on request only:
//!
//! ```text
//! cargo test --release -p straw-model --test pile_full -- --ignored --nocapture
//! ```
//!
//! They print what they measure (the sweep also its table) and assert the issue's goal
//! for the trend: the angle rises with surface energy. Nothing is tuned to Table 3.

use straw_model::pile;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("straw_pile_full_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
#[ignore = "minutes: the shipped 6,000-particle pile at surface energy 0"]
fn the_shipped_pile_stands_as_a_low_heap_at_zero_surface_energy() {
    let mut m = pile::default_model(&straw_model::registry()).unwrap();
    m.set(pile::SURFACE_ENERGY, 0.0).unwrap();
    m.set_value("output.dir", toml::Value::String(scratch("one").display().to_string())).unwrap();
    let mut exp = dem_core::model::Experiment::new(m).unwrap();
    let o = pile::run_pile(&mut exp, |_, _| {}).unwrap();
    let a = &o.angle.slices;
    println!(
        "angle {:.2} deg (slices {:?}), {} removed, {:.0} s",
        a.mean_deg,
        a.slices.iter().map(|s| s.angle_deg).collect::<Vec<_>>(),
        o.removed,
        o.summary.seconds
    );
    // The study's loose, nearly frictionless spheres spread into a low heap (its EDEM
    // run: 6.3 degrees at 0 J/m^2); six slices fitted.
    assert_eq!(a.slices.len(), 6);
    assert!(a.mean_deg > 2.0 && a.mean_deg < 20.0, "{}", a.mean_deg);
}

#[test]
#[ignore = "tens of minutes: the study's 10-point surface-energy sweep, one seed"]
fn the_full_sweep_rises_with_surface_energy() {
    let base = pile::default_model(&straw_model::registry()).unwrap();
    let values = pile::parse_values("0:0.9:0.1").unwrap();
    let out = scratch("sweep");
    let points = pile::sweep(&base, &values, &[1], &out, 2, &|s| println!("{s}")).unwrap();
    print!("{}", pile::sweep_table(&points));
    let means: Vec<f64> = values.iter().map(|v| points.iter().find(|p| p.surface_energy == *v).map_or(f64::NAN, |p| p.mean_deg)).collect();
    assert!(means.iter().all(|m| m.is_finite()), "every point measured: {means:?}");
    assert!(
        means.windows(2).all(|w| w[1] >= w[0] - 1.0),
        "the angle rises with surface energy (1 degree of seed noise allowed): {means:?}"
    );
    assert!(means[9] > means[0] + 5.0, "{means:?}");
}
