//! Measure a pile's stacking angle by the study's radial slices, compare it with the
//! study's measurement, and write a report.
//!
//! ```text
//! cargo run -p dem-analysis --example stacking_and_compare -- [OUTPUT_DIR] [PILE.csv|PILE.vtu]
//! ```
//!
//! Without a pile file it builds one: 1 mm particles lying under a cone whose flank angle
//! varies around the pile (28 deg +- 3 deg), the kind of asymmetry a lifted tube leaves.
//! The measurement is `examples/data/study_measured.toml` (29.156 deg, the study's value).

use std::path::{Path, PathBuf};

use dem_analysis::stacking::{StackingConfig, measure};
use dem_analysis::{CompareOptions, MeasurementSet, compare, io, plot};
use dem_core::Snapshot;

fn synthetic_pile() -> Snapshot {
    let r = 0.001;
    let height = 0.045;
    let mut pos = Vec::new();
    for ray in 0..360 {
        let phi = (ray as f64).to_radians();
        let angle = (28.0 + 3.0 * phi.cos()).to_radians();
        // Particles tangent under the flank every 2 mm along the ray, two layers deep.
        for k in 0..200 {
            let s = 0.002 * k as f64 + 0.001 * (ray % 2) as f64;
            for layer in 0..2 {
                let z = height - s * angle.tan() - r / angle.cos() - 2.0 * r * layer as f64;
                if z > r {
                    pos.push([s * phi.cos(), s * phi.sin(), z]);
                }
            }
        }
    }
    let n = pos.len();
    Snapshot::from_positions(pos, vec![r; n])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().map(String::as_str).unwrap_or("target/stacking-report"));
    std::fs::create_dir_all(&out)?;
    let pile = match args.get(1) {
        Some(file) => io::read_particles(Path::new(file))?,
        None => {
            let pile = synthetic_pile();
            io::write_particles_csv(&pile, &out.join("pile.csv"))?;
            pile
        }
    };

    let result = measure(&pile, &StackingConfig::default())?;
    println!("{} particles, axis ({:.4}, {:.4}) m", result.particles, result.axis[0], result.axis[1]);
    for s in &result.slices {
        println!(
            "  slice {:>5.1} deg: {:6.3} deg (R2 {:.4}, {} points, flank {:.4}-{:.4} m)",
            s.azimuth_deg, s.angle_deg, s.fit.r_squared, s.fit.n, s.window[0], s.window[1]
        );
    }
    println!("stacking angle {:.3} +- {:.3} deg", result.mean_deg, result.std_deg);
    std::fs::write(out.join("slices.svg"), plot::stacking_profiles_svg(&result)?)?;
    std::fs::write(out.join("top_view.svg"), plot::stacking_top_view_svg(&pile, &result)?)?;

    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data");
    let measured = MeasurementSet::read(&data.join("study_measured.toml"))?;
    let simulated = MeasurementSet::single("cylinder_lift", result.observables("stacking_angle"));
    simulated.write(&out.join("simulated.toml"))?;
    let report = compare(&measured, &simulated, &CompareOptions::default())?;
    let files = report.write(&out, "report", "Stacking angle versus the study's measurement")?;
    let c = &report.comparisons[0];
    println!(
        "measured {:.3} deg, simulated {:.3} deg, relative error {:.3} %: {}",
        c.points[0].measured,
        c.points[0].simulated,
        c.points[0].relative_error_pct.unwrap_or(f64::NAN),
        c.failure.findings.join("; ")
    );
    println!("report: {}", files.markdown.display());
    Ok(())
}
