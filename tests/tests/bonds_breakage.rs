//! Breakage at the analytic loads of physics reference 4.4 (BPM-4, sigma_c = tau_c =
//! 1e7 Pa): tension 31.416 N, shear 31.416 N, bending 7.8540e-3 N m, each under a
//! kinematic ramp (a heavy sphere driven at constant speed against a clamped one), so
//! the load at each step is known exactly; the bond breaks in the first step whose
//! load exceeds the critical one (within one step's increment). Then: the event log,
//! no re-forming, and contact after breakage.

use dem_bonds::BreakMode;
use dem_core::Vec3;
use tests::bonds::*;

/// Runs until the first break and returns (step, event).
fn run_to_break(sim: &mut dem_core::Simulation, bonds: &dem_bonds::SharedBonds, max: u64) -> (u64, dem_bonds::BondBroken) {
    for _ in 0..max {
        sim.step().unwrap();
        if let Some(e) = bonds.lock().events().first() {
            return (sim.step_count(), e.clone());
        }
    }
    panic!("no break in {max} steps");
}

/// The first step s with rate * s * dt > critical.
fn analytic_step(critical: f64, rate: f64, dt: f64) -> f64 {
    (critical / (rate * dt)).floor() + 1.0
}

#[test]
fn breaks_in_tension_at_sigma_c_a() {
    let (v, dt) = (1e-2, 1e-8);
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { vel: [v, 0.0, 0.0], heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (mut sim, bonds) = bonded(&bodies, dt, 1, worked_params(), 0.0);
    let q = worked_params();
    let f_c = q.sigma_c * q.area();
    assert!((f_c - 31.416).abs() < 1e-3);
    let (step, e) = run_to_break(&mut sim, &bonds, 10_000);
    let expected = analytic_step(f_c, q.k_axial() * v, dt);
    assert!((step as f64 - expected).abs() <= 1.0, "broke at step {step}, analytic {expected}");
    assert_eq!(e.mode, BreakMode::Tension);
    assert_eq!((e.ids, e.kind.as_str(), e.group.as_str(), e.bond), ((0, 1), "S-H", "A", 0));
    assert!(e.normal_stress > q.sigma_c && e.normal_stress < q.sigma_c * (1.0 + 2.0 * v * dt * q.k_axial() / f_c));
    assert!((e.time - step as f64 * dt).abs() < 1e-3 * dt);
    // The CSV log.
    let dir = std::env::temp_dir().join(format!("bonds_breakage_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("breaks.csv");
    bonds.lock().write_events_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time,step,bond,id_a,id_b,type,group,mode,normal_stress,shear_stress");
    assert_eq!(lines.len(), 2);
    assert!(lines[1].contains(",0,0,1,S-H,A,tension,"), "{}", lines[1]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn breaks_in_shear_at_tau_c_a() {
    let (v, dt) = (1e-2, 1e-8);
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { vel: [0.0, v, 0.0], heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (mut sim, bonds) = bonded(&bodies, dt, 1, worked_params(), 0.0);
    let q = worked_params();
    let f_c = q.tau_c * q.area();
    let (step, e) = run_to_break(&mut sim, &bonds, 20_000);
    let expected = analytic_step(f_c, q.k_shear() * v, dt);
    assert!((step as f64 - expected).abs() <= 1.0, "broke at step {step}, analytic {expected}");
    assert_eq!(e.mode, BreakMode::Shear);
    assert!(e.shear_stress > q.tau_c && e.normal_stress < 1e-3 * q.sigma_c);
}

#[test]
fn breaks_in_bending_at_sigma_c_i_over_rb() {
    let (w, dt) = (10.0, 1e-8);
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (mut sim, bonds) = bonded(&bodies, dt, 1, worked_params(), 0.0);
    sim.set_angular_velocity(1, Vec3::new(0.0, 0.0, w)).unwrap();
    let q = worked_params();
    let m_c = q.sigma_c * q.inertia() / q.radius;
    assert!((m_c - 7.8540e-3).abs() < 1e-7);
    let (step, e) = run_to_break(&mut sim, &bonds, 10_000);
    let expected = analytic_step(m_c, q.k_bend() * w, dt);
    assert!((step as f64 - expected).abs() <= 1.0, "broke at step {step}, analytic {expected}");
    assert_eq!(e.mode, BreakMode::Tension, "bending fails by the normal stress");
    assert!(e.shear_stress < q.tau_c);
}

#[test]
fn broken_bond_never_reforms_and_contact_takes_over() {
    let (v, dt) = (1e-2, 1e-8);
    let bodies = [Body { frozen: true, ..Body::at([0.0; 3]) }, Body { vel: [v, 0.0, 0.0], heavy: true, ..Body::at([L, 0.0, 0.0]) }];
    let (mut sim, bonds) = bonded(&bodies, dt, 1, worked_params(), 0.0);
    run_to_break(&mut sim, &bonds, 10_000);
    // Push the heavy sphere back into contact.
    sim.set_velocity(1, Vec3::new(-v, 0.0, 0.0)).unwrap();
    let mut touched = false;
    for _ in 0..8000 {
        sim.step().unwrap();
        let b = bonds.lock();
        assert_eq!(b.intact_count(), 0);
        assert_eq!(b.events().len(), 1);
        let l = b.load(0, sim.particles());
        assert!(!l.intact && l.normal_force == 0.0);
        if pos(&sim, 1).x < L - 1e-7 {
            touched = true;
            // Only the (Hertz) contact acts now: a repulsive force along +x.
            assert!(sim.particles().force[sim.index_of(1).unwrap()].x > 0.0);
            assert_eq!(sim.contacts().len(), 1);
        }
    }
    assert!(touched);
}

/// Cantilever of N = 10 bonds under a slowly ramped tip load (quasi-static, global
/// damping): the root bond (moment P L (N - 1/2)) fails first, in tension (bending),
/// between 0.99 and 1.01 of P_break = sigma_c I / (R_B L (N - 1/2)) = 0.41337 N.
#[test]
fn cantilever_root_breaks_at_bpm4_load() {
    let q = worked_params();
    let n = 10;
    let p_break = q.sigma_c * q.inertia() / (q.radius * L * (n as f64 - 0.5));
    assert!((p_break - 0.41337).abs() < 1e-5, "P_break = {p_break}");
    for (factor, breaks) in [(0.99, false), (1.01, true)] {
        let (mut sim, bonds) = bonded(&chain(n), 5e-8, 1, q, 0.0);
        let loads = Loads { items: vec![(n as u64, Vec3::new(0.0, factor * p_break, 0.0), Vec3::zeros())], ramp_time: 1e-3, alpha: 4.0e4 };
        sim.add_provider(Box::new(loads)).unwrap();
        sim.run_steps(50_000).unwrap();
        let b = bonds.lock();
        assert_eq!(!b.events().is_empty(), breaks, "load {factor} x P_break: {:?}", b.events().first());
        if let Some(e) = b.events().first() {
            assert_eq!((e.ids, e.mode), ((0, 1), BreakMode::Tension));
        }
    }
}
