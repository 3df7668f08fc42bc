//! A bonded chain of 11 steel spheres clamped at one end, pulled sideways at the tip
//! until the root bond breaks: writes VTK frames (particles and bonds, colour the bonds
//! by `normal_stress` in ParaView) and the CSV log of broken bonds.
//!
//! `cargo run -p dem-bonds --example bonded_cantilever -- [output dir]`

use dem_bonds::{BondOptions, BondParams, BondSet, BondTable, SharedBonds};
use dem_core::{EffectRegistry, Scene, Simulation, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out/bonded_cantilever".into()));
    let positions: Vec<String> = (1..=10).map(|k| format!("[{:e}, 0.0, 0.0]", k as f64 * 2e-3)).collect();
    let scene = Scene::from_toml(&format!(
        r#"
        gravity = [0.0, 0.0, 0.0]
        [domain]
        lo = [-0.01, -0.03, -0.01]
        hi = [0.04, 0.03, 0.01]
        [run]
        dt = 4e-8
        [[material]]
        name = "steel"
        youngs_modulus = 2e11
        poisson = 0.3
        density = 7800.0
        [[particle_type]]
        name = "S"
        material = "steel"
        [[interaction]]
        materials = ["steel", "steel"]
        restitution = 0.5
        static_friction = 0.3
        [[particles]]
        kind = "list"
        type = "S"
        radius = 1e-3
        positions = [[0.0, 0.0, 0.0]]
        frozen = true
        [[particles]]
        kind = "list"
        type = "S"
        radius = 1e-3
        positions = [{}]
    "#,
        positions.join(", ")
    ))?;
    let mut sim = Simulation::from_scene(&scene, &EffectRegistry::with_core())?;
    // The worked example of physics reference 4.4 (sigma_c = tau_c = 1e7 Pa).
    let params = BondParams { sn: 5e13, st: 5e13 / 2.6, sigma_c: 1e7, tau_c: 1e7, radius: 1e-3 };
    let bonds = SharedBonds::new(BondSet::create(&sim, &BondTable::single("A", "S-S", params), &BondOptions::default())?);
    sim.add_provider(bonds.provider())?;
    // Drive the tip sideways at 0.05 m/s.
    for frame in 0..40 {
        for _ in 0..250 {
            sim.set_velocity(10, Vec3::new(0.0, 0.05, 0.0))?;
            sim.step()?;
        }
        sim.write_frame(&dir)?;
        let b = bonds.lock();
        println!(
            "frame {frame}: t = {:.3e} s, tip y = {:.3e} m, intact bonds {}",
            sim.time(),
            sim.particles().pos[sim.index_of(10).unwrap()].y,
            b.intact_count()
        );
    }
    bonds.lock().write_events_csv(&dir.join("broken_bonds.csv"))?;
    for e in bonds.lock().events() {
        println!("bond {} ({:?}) broke in {} at t = {:.4e} s", e.bond, e.ids, e.mode, e.time);
    }
    println!("frames: {}", sim.pvd_path().map(|p| p.display().to_string()).unwrap_or_default());
    Ok(())
}
