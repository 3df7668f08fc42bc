//! Property tests of the bond model (physics reference 7, items 1, 2, 5 and 12):
//! action-reaction for every bond, momentum conservation, a bonded body under rigid
//! rotation and translation stays stress-free, broken bonds never come back, and the
//! energy never rises without external work.

use dem_bonds::BondParams;
use dem_core::Vec3;
use proptest::prelude::*;
use tests::bonds::*;

/// A 2 x 2 x 2 cube of touching spheres (12 bonds), velocities from `v` and `w`.
fn cube(v: &[[f64; 3]], w: &[[f64; 3]], params: BondParams, dt: f64) -> (dem_core::Simulation, dem_bonds::SharedBonds) {
    let mut bodies = Vec::new();
    for (k, vk) in v.iter().enumerate().take(8) {
        let p = [(k & 1) as f64 * L, ((k >> 1) & 1) as f64 * L, ((k >> 2) & 1) as f64 * L];
        bodies.push(Body { vel: *vk, ..Body::at(p) });
    }
    let (mut sim, bonds) = bonded(&bodies, dt, 1, params, 0.0);
    for (k, wk) in w.iter().enumerate() {
        sim.set_angular_velocity(k as u64, Vec3::from(*wk)).unwrap();
    }
    assert_eq!(bonds.lock().len(), 12);
    (sim, bonds)
}

fn vecs(scale: f64) -> impl Strategy<Value = Vec<[f64; 3]>> {
    prop::collection::vec(prop::array::uniform3(-scale..scale), 8)
}

fn momentum(sim: &dem_core::Simulation) -> (Vec3, Vec3) {
    let p = sim.particles();
    let (mut lin, mut ang) = (Vec3::zeros(), Vec3::zeros());
    for i in 0..p.len() {
        lin += p.vel[i] * p.mass[i];
        ang += p.pos[i].cross(&(p.vel[i] * p.mass[i])) + p.omega[i] * p.inertia(i);
    }
    (lin, ang)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    #[test]
    fn action_reaction_and_momentum(v in vecs(1e-2), w in vecs(10.0)) {
        let (mut sim, _b) = cube(&v, &w, strong_params(), 2e-8);
        let (lin0, ang0) = momentum(&sim);
        for _ in 0..200 {
            sim.step().unwrap();
            let p = sim.particles();
            let (mut f, mut t, mut scale) = (Vec3::zeros(), Vec3::zeros(), 0.0);
            for i in 0..p.len() {
                f += p.force[i];
                t += p.pos[i].cross(&p.force[i]) + p.torque[i];
                scale += p.force[i].norm();
            }
            prop_assert!(f.norm() <= 1e-12 * scale.max(1e-30), "net force {f:?} of {scale}");
            prop_assert!(t.norm() <= 1e-12 * scale.max(1e-30) * 1e-2, "net torque {t:?}");
        }
        let (lin, ang) = momentum(&sim);
        let pscale = 8.0 * MASS * 1e-2;
        prop_assert!((lin - lin0).norm() <= 1e-12 * pscale, "momentum {lin:?} vs {lin0:?}");
        // Angular momentum (about the origin) up to the integrator's error.
        prop_assert!((ang - ang0).norm() <= 1e-6 * (ang0.norm() + pscale * 1e-2), "angular momentum {ang:?} vs {ang0:?}");
    }

    #[test]
    fn rigid_motion_stays_stress_free(vel in prop::array::uniform3(-1e-2..1e-2f64), spin in prop::array::uniform3(-5.0..5.0f64)) {
        let (vel, spin) = (Vec3::from(vel), Vec3::from(spin));
        let c = Vec3::new(0.5 * L, 0.5 * L, 0.5 * L);
        let mut v = Vec::new();
        for k in 0..8 {
            let x = Vec3::new((k & 1) as f64 * L, ((k >> 1) & 1) as f64 * L, ((k >> 2) & 1) as f64 * L);
            let u = vel + spin.cross(&(x - c));
            v.push([u.x, u.y, u.z]);
        }
        let w = vec![[spin.x, spin.y, spin.z]; 8];
        let (mut sim, bonds) = cube(&v, &w, strong_params(), 2e-8);
        sim.run_steps(500).unwrap();
        // The only load a rigid rotation needs is the centripetal one, m |spin|^2 r:
        // a few Pa at most, against 1e7 Pa strengths.
        let bound = 10.0 * MASS * spin.norm_squared() * L / worked_params().area() + 1e-6;
        for l in bonds.lock().loads(sim.particles()) {
            prop_assert!(l.normal_stress.abs() <= bound && l.shear_stress <= bound, "stress {} {} > {bound}", l.normal_stress, l.shear_stress);
        }
    }

    #[test]
    fn broken_bonds_never_come_back_and_energy_never_rises(v in vecs(0.3), w in vecs(300.0), strength in 1e5..3e6f64) {
        let params = BondParams { sigma_c: strength, tau_c: strength, ..worked_params() };
        let (mut sim, bonds) = cube(&v, &w, params, 1e-8);
        let e0 = sim.energy().total();
        let mut intact: Vec<bool> = (0..12).map(|k| bonds.lock().is_intact(k)).collect();
        let mut events = 0;
        for _ in 0..1500 {
            sim.step().unwrap();
            let b = bonds.lock();
            for (k, was) in intact.iter_mut().enumerate() {
                let now = b.is_intact(k);
                prop_assert!(*was || !now, "bond {k} came back");
                *was = now;
            }
            prop_assert!(b.events().len() >= events);
            events = b.events().len();
            prop_assert_eq!(events, 12 - b.intact_count());
            drop(b);
            let e = sim.energy();
            prop_assert!(e.total() <= e0 * (1.0 + 1e-3) + 1e-15, "energy rose: {} > {e0}\n{e}", e.total());
        }
    }
}
