//! The bonded chain as a beam (physics reference 4.4): cantilever under a tip load
//! (BPM-2) and torsion (BPM-3), at static equilibrium reached with global damping.

use dem_core::Vec3;
use tests::bonds::*;

#[test]
fn cantilever_tip_deflection_bpm2() {
    // N = 10, P = 0.1 N: Euler-Bernoulli 3.395305e-6 m; discrete chain (bending + shear)
    // 3.403369e-6 m.
    let n = 10;
    let p = 0.1;
    let (mut sim, bonds) = bonded(&chain(n), 5e-8, 1, strong_params(), 0.0);
    let loads = Loads { items: vec![(n as u64, Vec3::new(0.0, p, 0.0), Vec3::zeros())], ramp_time: 0.0, alpha: 4.0e4 };
    sim.add_provider(Box::new(loads)).unwrap();
    sim.run_steps(30_000).unwrap();
    let y = pos(&sim, n as u64).y;
    let (eb, discrete) = (3.395305e-6, 3.403369e-6);
    eprintln!("BPM-2 tip deflection {y:e} m (EB {eb:e}, discrete {discrete:e})");
    assert!((y / eb - 1.0).abs() < 0.05, "tip {y:e} vs Euler-Bernoulli {eb:e}");
    assert!((y / discrete - 1.0).abs() < 1e-4, "tip {y:e} vs discrete chain {discrete:e}");
    // Root bond: shear P, bending moment P L (N - 1/2).
    let b = bonds.lock();
    let root = (0..b.len()).find(|&k| b.ids(k) == (0, 1)).unwrap();
    let load = b.load(root, sim.particles());
    let m_root = p * L * (n as f64 - 0.5);
    assert!((load.shear_force.norm() / p - 1.0).abs() < 1e-3, "root shear {:e}", load.shear_force.norm());
    assert!((load.bending_moment.norm() / m_root - 1.0).abs() < 1e-3, "root moment {:e} vs {m_root:e}", load.bending_moment.norm());
}

#[test]
fn chain_torsion_bpm3() {
    // T = 1e-3 N m at the tip: twist N T / (S_t J) = 3.310423e-4 rad.
    let n = 10;
    let t = 1e-3;
    let dt = 5e-8;
    let (mut sim, bonds) = bonded(&chain(n), dt, 1, strong_params(), 0.0);
    let loads = Loads { items: vec![(n as u64, Vec3::zeros(), Vec3::new(t, 0.0, 0.0))], ramp_time: 0.0, alpha: 4.5e5 };
    sim.add_provider(Box::new(loads)).unwrap();
    let mut angle = 0.0;
    for _ in 0..8000 {
        sim.step().unwrap();
        let p = sim.particles();
        let i = sim.index_of(n as u64).unwrap();
        // The drift uses the mid-step angular velocity w(n+1/2) = w(n+1) - T I^-1 dt/2.
        angle += (p.omega[i].x - p.torque[i].x * p.inv_inertia[i] * 0.5 * dt) * dt;
    }
    let expected = 3.310423e-4;
    eprintln!("BPM-3 twist {angle:e} rad (expected {expected:e})");
    assert!((angle / expected - 1.0).abs() < 1e-6, "twist {angle:e} vs {expected:e}");
    let b = bonds.lock();
    for k in 0..b.len() {
        let l = b.load(k, sim.particles());
        assert!((l.twist_moment.abs() / t - 1.0).abs() < 1e-4, "bond {k} twist moment {:e}", l.twist_moment);
    }
}
