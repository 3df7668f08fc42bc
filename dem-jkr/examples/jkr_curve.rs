//! Prints the JKR force-overlap curve of the physics reference's example (R* = 0.5 mm,
//! E* = 5.494505e6 Pa, gamma = 0.1 J/m^2): `cargo run -p dem-jkr --example jkr_curve`.

use dem_jkr::JkrCohesion;

fn main() {
    let (r_eff, jkr) = (5e-4, JkrCohesion::new(5.494505e6, 0.1));
    let dc = jkr.separation_overlap(r_eff);
    println!("pull-off scale P_c = {:e} N, separation overlap {:e} m", jkr.pull_off(r_eff), dc);
    println!("{:>14} {:>14}", "overlap [m]", "force [N]");
    for k in 0..=20 {
        let overlap = dc + (3e-6 - dc) * k as f64 / 20.0;
        let a = jkr.contact_radius(overlap, r_eff);
        let (rep, adh) = jkr.force_parts(a, r_eff);
        println!("{overlap:>14.6e} {:>14.6e}", rep + adh);
    }
}
