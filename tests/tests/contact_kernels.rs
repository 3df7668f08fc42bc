//! Kernel-level verification of the contact effects (no time integration):
//! HM-1 unit values, HM-2 time-step limits, the rolling models (constant torque and
//! EPSD2), and the static fast path against the dynamic effect list.
//!
//! Expected numbers: physics reference `/work/shared/reference/dem-physics.md`
//! sections 1.2 to 1.4 (HM-1, HM-2) and 2.1 to 2.3 (rolling).

use dem_core::contact::EffectSpec;
use dem_core::contact::batch::{BatchKernel, ContactBatch, LANES, PairInput, STATE_SLOTS};
use dem_core::{ContactKinematics, ContactLaw, ContactLoad, EffectRegistry, Interaction, LawSpec, PairProperties, Scene, Vec3};
use proptest::prelude::*;
use tests::*;

/// Glass-glass pair properties (reference 1.3).
fn glass_pair(restitution: f64, static_friction: f64, rolling_friction: f64) -> PairProperties {
    let g = GLASS.material();
    PairProperties::new(&g, &g, &Interaction::new("glass", "glass", restitution, static_friction, rolling_friction), false)
}

fn law(spec: &LawSpec, pair: &PairProperties) -> ContactLaw {
    ContactLaw::build(spec, pair, &EffectRegistry::with_core(), "test").expect("law builds")
}

/// Two glass spheres of R = 0.01 (reference 1.3): R* = 0.005, m* = m/2, I* = I/2.
struct GlassPair {
    r: f64,
    m_eff: f64,
    i_eff: f64,
}

impl GlassPair {
    fn new() -> Self {
        let r = 0.01;
        let m = GLASS.sphere_mass(r);
        GlassPair { r, m_eff: m / 2.0, i_eff: 0.4 * m * r * r / 2.0 }
    }

    /// Kinematics with normal +z, the given overlap, normal and tangential relative
    /// velocity, relative spin and time step.
    fn kin(&self, overlap: f64, v_n: f64, v_t: Vec3, omega_rel: Vec3, dt: f64) -> ContactKinematics {
        ContactKinematics {
            normal: Vec3::z(),
            overlap,
            r_eff: self.r / 2.0,
            m_eff: self.m_eff,
            i_eff: self.i_eff,
            lever_i: self.r - overlap / 2.0,
            lever_j: self.r - overlap / 2.0,
            v_n,
            v_t,
            omega_rel,
            // One velocity for both: kernel tests see no prediction.
            v_n_pred: v_n,
            v_t_pred: v_t,
            omega_rel_pred: omega_rel,
            dt,
            spring_dt: dt,
        }
    }
}

#[test]
fn hm1_hertz_mindlin_unit_values() {
    // HM-1 (reference 0 and 1.3): glass-glass, R = 0.01, delta = 1e-4, e = 0.5:
    // F_n = 2357.023 N, S_n = 3.535534e7 N/m, S_t = 3.142697e7 N/m, c_n = 179.1139 N s/m,
    // c_t = 168.8702 N s/m. Closed forms (1.2): F_n = 4/3 E* sqrt(R*) d^1.5,
    // S_n = 2 E* sqrt(R* d), S_t = 8 G* sqrt(R* d), c = 2 sqrt(5/6) |beta| sqrt(S m*).
    let p = GlassPair::new();
    let pair = glass_pair(0.5, 1.0, 0.0);
    assert!(rel_err(pair.e_eff, 2.5e10) < 1e-12, "E* = 2.5e10 (reference 1.3), got {:e}", pair.e_eff);
    assert!(rel_err(pair.g_eff, 5.555556e9) < 1e-6, "G* = 5.555556e9 (reference 1.3), got {:e}", pair.g_eff);
    assert!(rel_err(p.m_eff, 5.864306e-3) < 1e-6, "m* = 5.864306e-3 kg (reference 1.3), got {:e}", p.m_eff);
    let law = law(&LawSpec::default(), &pair);
    let delta = 1e-4;
    let r_eff: f64 = 0.005;

    // Static contact: elastic force and stiffnesses.
    let mut state = vec![0.0; law.state_len()];
    let load = law.evaluate(&p.kin(delta, 0.0, Vec3::zeros(), Vec3::zeros(), 1e-7), &mut state);
    assert!(load.active);
    let fn_closed = 4.0 / 3.0 * 2.5e10 * r_eff.sqrt() * delta.powf(1.5);
    assert!(rel_err(load.normal_elastic, 2357.023) < 1e-6, "F_n = 2357.023 N (HM-1), got {}", load.normal_elastic);
    assert!(rel_err(load.normal_elastic, fn_closed) < 1e-12, "F_n = 4/3 E* sqrt(R*) d^1.5 = {fn_closed}, got {}", load.normal_elastic);
    let sn_closed = 2.0 * 2.5e10 * (r_eff * delta).sqrt();
    assert!(rel_err(load.normal_stiffness, 3.535534e7) < 1e-6, "S_n = 3.535534e7 N/m (HM-1), got {:e}", load.normal_stiffness);
    assert!(rel_err(load.normal_stiffness, sn_closed) < 1e-12, "S_n = 2 E* sqrt(R* d) = {sn_closed:e}, got {:e}", load.normal_stiffness);
    let st_closed = 8.0 * pair.g_eff * (r_eff * delta).sqrt();
    assert!(rel_err(load.tangential_stiffness, 3.142697e7) < 1e-6, "S_t = 3.142697e7 N/m (HM-1), got {:e}", load.tangential_stiffness);
    assert!(
        rel_err(load.tangential_stiffness, st_closed) < 1e-12,
        "S_t = 8 G* sqrt(R* d) = {st_closed:e}, got {:e}",
        load.tangential_stiffness
    );
    assert!(
        rel_err(load.tangential_stiffness / load.normal_stiffness, 0.888889) < 1e-6,
        "S_t/S_n = 2(1-nu)/(2-nu) = 0.888889 (reference 1.3)"
    );
    assert_eq!(load.normal_damping, 0.0, "no damping force at v_n = 0");

    // Approaching at v_n = -1 m/s: damping force +c_n (repulsive while approaching).
    let v_n = -1.0;
    let mut state = vec![0.0; law.state_len()];
    let load = law.evaluate(&p.kin(delta, v_n, Vec3::zeros(), Vec3::zeros(), 1e-7), &mut state);
    let cn_closed = dashpot(0.5, sn_closed, p.m_eff);
    assert!(rel_err(beta(0.5), -0.215454) < 1e-5, "beta(0.5) = -0.215454 (reference 1.3)");
    assert!(
        rel_err(load.normal_damping, 179.1139) < 1e-6,
        "F_d = -c_n v_n = 179.1139 N at v_n = -1 m/s (HM-1 c_n), got {}",
        load.normal_damping
    );
    assert!(rel_err(load.normal_damping, -cn_closed * v_n) < 1e-12, "F_d = -c_n v_n = {}, got {}", -cn_closed * v_n, load.normal_damping);
    assert!(rel_err(load.normal_force(), 2357.0226 + 179.1139) < 1e-6, "total normal force = F_n + F_d");

    // Tangential dashpot alone: dt = 0 leaves the spring at zero, so F_t = -c_t v_t.
    let v_t = Vec3::new(0.01, -0.02, 0.0);
    let mut state = vec![0.0; law.state_len()];
    let load = law.evaluate(&p.kin(delta, 0.0, v_t, Vec3::zeros(), 0.0), &mut state);
    let ct = -load.tangential.dot(&v_t) / v_t.norm_squared();
    assert!(rel_err(ct, 168.8702) < 1e-6, "c_t = 168.8702 N s/m (reference 1.3), got {ct}");
    assert!((load.tangential + v_t * ct).norm() < 1e-12 * load.tangential.norm(), "F_t is antiparallel to v_t");
}

#[test]
fn hm1_tangential_spring_with_history() {
    // F_t = -S_t delta_t - c_t v_t with delta_t = sum v_t dt (reference 1.2); no cap when
    // |F_t| < mu F_n. After k steps at constant v_t: delta_t = k v_t dt.
    let p = GlassPair::new();
    let pair = glass_pair(0.5, 0.5, 0.0);
    let law = law(&LawSpec::default(), &pair);
    let (delta, dt): (f64, f64) = (1e-4, 1e-7);
    let v_t = Vec3::new(0.3, 0.1, 0.0);
    let mut state = vec![0.0; law.state_len()];
    let st = 8.0 * pair.g_eff * (0.005 * delta).sqrt();
    let ct = dashpot(0.5, st, p.m_eff);
    for k in 1..=10 {
        let load = law.evaluate(&p.kin(delta, 0.0, v_t, Vec3::zeros(), dt), &mut state);
        let expected = -v_t * (st * k as f64 * dt) - v_t * ct;
        assert!(
            (load.tangential - expected).norm() < 1e-10 * expected.norm(),
            "step {k}: F_t = -S_t k v_t dt - c_t v_t = {expected:?}, got {:?}",
            load.tangential
        );
        assert!(load.tangential.norm() < 0.5 * load.normal_force(), "below the Coulomb cap");
    }
    // Coulomb cap: a large slip saturates at mu F_n, and the spring carries the force alone.
    let fast = Vec3::new(50.0, 0.0, 0.0);
    for _ in 0..20 {
        let load = law.evaluate(&p.kin(delta, 0.0, fast, Vec3::zeros(), dt), &mut state);
        assert!(
            load.tangential.norm() <= 0.5 * load.normal_force() * (1.0 + 1e-12),
            "|F_t| <= mu_s F_n = {} (reference 1.2), got {}",
            0.5 * load.normal_force(),
            load.tangential.norm()
        );
    }
    let load = law.evaluate(&p.kin(delta, 0.0, fast, Vec3::zeros(), dt), &mut state);
    assert!(rel_err(load.tangential.norm(), 0.5 * load.normal_force()) < 1e-12, "fully sliding: |F_t| = mu_s F_n");
    let spring = Vec3::new(state[0], state[1], state[2]);
    assert!((spring * -st - load.tangential).norm() < 1e-9 * load.tangential.norm(), "sliding resets delta_t to F_t / S_t (reference 1.2)");
}

#[test]
fn frictionless_contact_dissipates_nothing() {
    // Reference 7, item 5 (energy bookkeeping): with mu_s = 0 the tangential force is zero,
    // so no work is done on the slip and the friction loss must be exactly 0. The Mindlin
    // stage caps the trial force at mu_s F_n = 0 and books the trial spring energy
    // 0.5 S_t |v_t dt|^2 instead (here 0.5 x 3.142697e7 x (1e-7)^2 = 1.571e-7 J per step).
    let p = GlassPair::new();
    let pair = glass_pair(1.0, 0.0, 0.0);
    let law = law(&LawSpec::default(), &pair);
    let mut state = vec![0.0; law.state_len()];
    for step in 0..3 {
        let load = law.evaluate(&p.kin(1e-4, 0.0, Vec3::new(1.0, 0.0, 0.0), Vec3::zeros(), 1e-7), &mut state);
        assert_eq!(load.tangential, Vec3::zeros(), "mu_s = 0: no tangential force");
        assert_eq!(load.friction_loss, 0.0, "step {step}: no force, no friction loss (F_t . v_t dt = 0)");
    }
}

#[test]
fn hm2_time_step_limits() {
    // HM-2 (reference 1.4): glass R = 0.01: T_R = 1.292840e-5 s.
    let t = dem_core::timestep::rayleigh_time(0.01, GLASS.density, GLASS.shear(), GLASS.poisson);
    assert!(rel_err(t, 1.292840e-5) < 1e-6, "T_R = 1.292840e-5 s (HM-2), got {t:e}");
    assert!(rel_err(t, rayleigh_time(&GLASS, 0.01)) < 1e-13, "T_R = pi R sqrt(rho/G)/(0.1631 nu + 0.8766)");

    // The simulation's limit: 0.2 x min(T_R, t_H(v_max)), t_H = 2.87 (m*^2/(R* E*^2 v))^(1/5).
    let sim = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.3, 0.0)
        .max_velocity(20.0)
        .sphere("glass", 0.01, [-0.02, 0.0, 0.0], [0.0; 3])
        .sphere("glass", 0.01, [0.02, 0.0, 0.0], [0.0; 3])
        .simulation();
    let limit = sim.time_step_limit();
    assert!(rel_err(limit.rayleigh, 1.292840e-5) < 1e-6, "simulation Rayleigh time = 1.292840e-5 s (HM-2), got {:e}", limit.rayleigh);
    let m = GLASS.sphere_mass(0.01);
    let th = hertz_time(m / 2.0, 0.005, 2.5e10, 20.0);
    assert!(rel_err(limit.hertz, th) < 1e-12, "Hertz time at 20 m/s = {th:e} s (reference 1.4), got {:e}", limit.hertz);
    let expected = 0.2 * th.min(1.292840e-5);
    assert!(rel_err(sim.dt(), expected) < 1e-6, "default dt = 0.2 x min(T_R, t_H) = {expected:e}, got {:e}", sim.dt());
}

/// Kinematics for the rolling tests: glass pair, delta = 1e-4, normal +z.
fn rolling_kin(omega_rel: Vec3, v_n: f64, dt: f64) -> ContactKinematics {
    GlassPair::new().kin(1e-4, v_n, Vec3::zeros(), omega_rel, dt)
}

#[test]
fn constant_torque_rolling_kernel() {
    // Reference 2.1 (type A, LIGGGHTS cdt): M_r = -mu_r R* F_n,el w_hat, rolling part of
    // w_rel only, elastic normal force only, a couple. mu_r = 0.1, R* = 0.005,
    // F_n,el = 2357.023 N -> |M_r| = 1.1785113 N m when fully mobilised.
    let mu_r = 0.1;
    let pair = glass_pair(0.5, 0.3, mu_r);
    let law = law(&LawSpec::with_rolling("constant_torque"), &pair);
    let fn_el = 4.0 / 3.0 * 2.5e10 * 0.005f64.sqrt() * 1e-4f64.powf(1.5);
    let full = mu_r * 0.005 * fn_el;
    assert!(rel_err(full, 1.1785113) < 1e-6);
    // Fully mobilised: |w| I*/dt far above mu_r R* F_n; a normal (twist) component and an
    // approach velocity (damping) must not change the torque.
    let w = Vec3::new(3.0, -4.0, 7.0); // rolling part (3, -4, 0), |.| = 5
    let mut state = vec![0.0; law.state_len()];
    let load = law.evaluate(&rolling_kin(w, -0.5, 1e-7), &mut state);
    assert!(load.normal_damping > 0.0, "damping is active (and must not enter the torque)");
    let expected = -Vec3::new(3.0, -4.0, 0.0) / 5.0 * full;
    assert!(
        (load.rolling_torque - expected).norm() < 1e-12 * full,
        "M_r = -mu_r R* F_n,el w_hat = {expected:?} (reference 2.1), got {:?}",
        load.rolling_torque
    );
    assert_eq!(load.rolling_torque.z, 0.0, "no torque about the normal (torsion off)");
    // The limit that prevents a reversal within one step: |M| <= |w_t| I* / dt.
    let i_eff = GlassPair::new().i_eff;
    let dt = 1e-5;
    let slow = Vec3::new(1e-3, 0.0, 0.0);
    assert!(slow.norm() * i_eff / dt < full, "the case is below full mobilisation");
    let load = law.evaluate(&rolling_kin(slow, 0.0, dt), &mut state);
    let capped = slow.norm() * i_eff / dt;
    assert!(
        rel_err(load.rolling_torque.norm(), capped) < 1e-12 && load.rolling_torque.x < 0.0,
        "slow spin: |M| = |w| I*/dt = {capped:e}, got {:?}",
        load.rolling_torque
    );
    // No spin, no torque.
    let load = law.evaluate(&rolling_kin(Vec3::new(0.0, 0.0, 5.0), 0.0, dt), &mut state);
    assert_eq!(load.rolling_torque, Vec3::zeros(), "a pure twist gives no rolling torque");
}

#[test]
fn epsd2_rolling_kernel() {
    // Reference 2.3: EPSD2 spring k_r = S_t R*^2 (S_t = 8 G* sqrt(R* d) = 3.142697e7 N/m at
    // d = 1e-4, so k_r = 785.674 N m/rad), M += -k_r w dt, capped at mu_r R* |F_n| =
    // 1.1785113 N m for mu_r = 0.1; no dashpot.
    let mu_r = 0.1;
    let pair = glass_pair(0.5, 0.3, mu_r);
    let law = law(&LawSpec::with_rolling("epsd2"), &pair);
    let st = 8.0 * pair.g_eff * (0.005f64 * 1e-4).sqrt();
    let kr = st * 0.005 * 0.005;
    assert!(rel_err(kr, 3.142697e7 * 2.5e-5) < 1e-6);
    let cap = mu_r * 0.005 * 4.0 / 3.0 * 2.5e10 * 0.005f64.sqrt() * 1e-4f64.powf(1.5);
    let (dt, w) = (1e-6, Vec3::new(2.0, 1.0, 9.0)); // rolling part (2, 1, 0)
    let wt = Vec3::new(2.0, 1.0, 0.0);
    let mut state = vec![0.0; law.state_len()];
    let mut k = 0;
    loop {
        k += 1;
        let load = law.evaluate(&rolling_kin(w, 0.0, dt), &mut state);
        let spring = -wt * (kr * dt * k as f64);
        if spring.norm() < cap {
            assert!(
                (load.rolling_torque - spring).norm() < 1e-9 * spring.norm(),
                "step {k}: M = -k_r w_t k dt = {spring:?} below the cap (reference 2.3), got {:?}",
                load.rolling_torque
            );
        } else {
            assert!(
                rel_err(load.rolling_torque.norm(), cap) < 1e-12,
                "step {k}: |M| capped at mu_r R* F_n = {cap} (reference 2.3), got {}",
                load.rolling_torque.norm()
            );
            assert!((load.rolling_torque.normalize() + wt.normalize()).norm() < 1e-12, "the capped torque opposes w_t");
            if k > 1000 {
                break;
            }
        }
        assert!(load.rolling_torque.norm() <= cap * (1.0 + 1e-12), "cap respected at step {k}");
        assert!(k < 10_000);
    }
    // Reversing the spin unloads the spring elastically (no dashpot): one step back.
    let before = Vec3::new(state[3], state[4], state[5]);
    let load = law.evaluate(&rolling_kin(-w, 0.0, dt), &mut state);
    assert!(
        (load.rolling_torque - (before + wt * (kr * dt))).norm() < 1e-9 * cap,
        "unloading: M = M_prev + k_r w_t dt, got {:?}",
        load.rolling_torque
    );
}

/// Bitwise equality of two loads (f64 `==` would equate 0.0 and -0.0 and reject NaN).
fn same_load(a: &ContactLoad, b: &ContactLoad) -> bool {
    let s = |l: &ContactLoad| {
        let mut v = vec![
            l.active as u64,
            l.normal_elastic.to_bits(),
            l.normal_damping.to_bits(),
            l.normal_cohesion.to_bits(),
            l.normal_stiffness.to_bits(),
            l.tangential_stiffness.to_bits(),
            l.damping_loss.to_bits(),
            l.friction_loss.to_bits(),
            l.friction_load_override.map_or(u64::MAX, f64::to_bits),
        ];
        v.extend(l.tangential.iter().chain(l.rolling_torque.iter()).map(|x| x.to_bits()));
        v
    };
    s(a) == s(b)
}

fn unit(a: f64, b: f64) -> Vec3 {
    // A unit vector from two angles.
    Vec3::new(a.cos() * b.sin(), a.sin() * b.sin(), b.cos())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// The fast path and the dynamic effect list give bit-identical loads and histories
    /// for random kinematics sequences (a rotating normal, approach and separation) and
    /// every core law variant.
    #[test]
    fn fast_path_equals_dynamic_path(
        variant in 0usize..6,
        restitution in 0.05f64..1.0,
        mu in 0.0f64..1.2,
        mu_r in 0.0f64..0.3,
        r_i in 1e-4f64..1e-2,
        r_j in 1e-4f64..1e-2,
        steps in proptest::collection::vec(
            (-0.02f64..0.05, -2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0, -50.0f64..50.0, -50.0f64..50.0, -50.0f64..50.0, 0.0f64..6.0, 0.0f64..3.0),
            1..40,
        ),
    ) {
        let limit_force = variant % 2 == 1;
        let mut spec = match variant / 2 {
            0 => LawSpec::default(),
            1 => LawSpec::with_rolling("constant_torque"),
            _ => LawSpec::with_rolling("epsd2"),
        };
        spec.damping = Some(EffectSpec::new("restitution").with("limit_force", limit_force));
        let pair = glass_pair(restitution, mu, mu_r);
        let fast = law(&spec, &pair);
        prop_assert!(fast.is_fast(), "the core law runs on the fast path");
        let slow = law(&spec, &pair).without_fast_path();
        prop_assert!(!slow.is_fast());
        let (m_i, m_j) = (GLASS.sphere_mass(r_i), GLASS.sphere_mass(r_j));
        let (mut sa, mut sb) = (vec![0.0; fast.state_len()], vec![0.0; slow.state_len()]);
        for (k, (rel, vn, vtx, vty, wx, wy, wz, a, b)) in steps.into_iter().enumerate() {
            let normal = unit(a * 0.01 + 0.3, b * 0.01 + 1.0); // slowly rotating contact
            let overlap = rel * r_i.min(r_j);
            let v = Vec3::new(vtx, vty, vn);
            let kin = ContactKinematics {
                normal,
                overlap,
                r_eff: reduced(r_i, r_j),
                m_eff: reduced(m_i, m_j),
                i_eff: reduced(0.4 * m_i * r_i * r_i, 0.4 * m_j * r_j * r_j),
                lever_i: r_i - overlap / 2.0,
                lever_j: r_j - overlap / 2.0,
                v_n: vn,
                v_t: v - normal * normal.dot(&v),
                omega_rel: Vec3::new(wx, wy, wz),
                v_n_pred: vn,
                v_t_pred: v - normal * normal.dot(&v),
                omega_rel_pred: Vec3::new(wx, wy, wz),
                dt: 1e-7,
                spring_dt: 1e-7,
            };
            let la = fast.evaluate(&kin, &mut sa);
            let lb = slow.evaluate(&kin, &mut sb);
            prop_assert!(same_load(&la, &lb), "step {}: fast {:?} != dynamic {:?}", k, la, lb);
            prop_assert!(sa.iter().zip(&sb).all(|(x, y)| x.to_bits() == y.to_bits()), "step {}: history differs", k);
            let (ea, eb) = (fast.stored_energy(&kin, &sa, &la), slow.stored_energy(&kin, &sb, &lb));
            prop_assert_eq!(ea.to_bits(), eb.to_bits(), "step {}: stored energy {} != {}", k, ea, eb);
            // Both energies at once (walls book them for every contact each step).
            let (stored, held) = fast.energies(&kin, &sa, &la);
            let hb = slow.history_energy(&kin, &sb, &lb);
            prop_assert_eq!(stored.to_bits(), ea.to_bits(), "step {}: energies() stored {} != {}", k, stored, ea);
            prop_assert_eq!(held.to_bits(), hb.to_bits(), "step {}: energies() held {} != {}", k, held, hb);
            let (es, hs) = slow.energies(&kin, &sb, &lb);
            prop_assert_eq!((es.to_bits(), hs.to_bits()), (eb.to_bits(), hb.to_bits()), "step {}: dynamic energies()", k);
        }
    }
}

#[test]
fn scene_laws_use_the_fast_path() {
    // The law a simulation builds for the default scene keyword set is the fast one.
    let scene: Scene = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.5, 0.3, 0.1)
        .law(LawSpec::with_rolling("epsd2"))
        .sphere("glass", 0.001, [0.0; 3], [0.0; 3])
        .build();
    let sim = simulation(&scene);
    assert!(sim.law(0, 0).expect("law of type 0 with itself").is_fast());
}

/// The batch kernel against the per-pair pipeline: forces, torques, histories, losses,
/// with the springs advancing over `spring_dt` (dt in a step, 0 at set-up), told to
/// expect a sliding lane or not (`ContactBatch::expect_sliding`: its full pass alone,
/// or the pass without the Coulomb branch first). Without `predicted`, the batch takes
/// the half-step velocities for the predicted ones (`ContactBatch::predict_velocities`),
/// its predicted lanes holding other numbers, unread, and the pipeline gets no
/// prediction (`ContactKinematics::between` alone, as the per-pair path then has it).
fn check_batch_against_pipeline(
    law: &ContactLaw,
    inputs: &[(PairInput, [f64; 6])],
    dt: f64,
    spring_dt: f64,
    expect_sliding: bool,
    predicted: bool,
) -> Result<(), TestCaseError> {
    let (params, rolling) = law.batch_params().expect("core laws batch");
    let mut batch = ContactBatch::default();
    for (l, (input, state)) in inputs.iter().enumerate() {
        batch.set_params(l, &params);
        batch.set(l, input, &state[..law.state_len()]);
    }
    batch.expect_sliding(expect_sliding);
    batch.predict_velocities(predicted);
    let unbooked = batch.clone();
    batch.evaluate_springs(rolling, dt, spring_dt);
    check_unbooked(unbooked, &batch, rolling, dt, spring_dt)?;
    for (l, (p, state)) in inputs.iter().enumerate() {
        let d = p.delta;
        let (v_i, w_i, w_j) = (p.dv, p.w_i, p.w_j);
        let mut kin =
            ContactKinematics::between(d, d.norm(), p.r_i, p.r_j, p.m_eff, 1.0 / p.inv_inertia_sum, &v_i, &Vec3::zeros(), &w_i, &w_j, dt);
        if predicted {
            kin = kin.with_prediction([&p.dv_pred, &Vec3::zeros(), &p.w_i_pred, &p.w_j_pred]);
        }
        kin.spring_dt = spring_dt;
        let mut st = state[..law.state_len()].to_vec();
        let load = law.evaluate(&kin, &mut st);
        prop_assert_eq!(batch.active[l], load.active, "lane {}: active", l);
        for (c, s) in st.iter().enumerate() {
            prop_assert_eq!(batch.state_out[c][l].to_bits(), s.to_bits(), "lane {}: history slot {}", l, c);
        }
        if !load.active {
            // A contact that ended: what its springs held, as the effects book it.
            let released = load.damping_loss + load.friction_loss;
            prop_assert_eq!(batch.released_energy(l, rolling, dt).to_bits(), released.to_bits(), "lane {}: released energy", l);
            continue;
        }
        prop_assert_eq!(batch.sliding[l], load.sliding, "lane {}: sliding", l);
        let f = kin.normal * load.normal_force() + load.tangential;
        let nxt = kin.normal.cross(&load.tangential);
        let (ti, tj) = (load.rolling_torque - nxt * kin.lever_i, -load.rolling_torque - nxt * kin.lever_j);
        let lane = |a: &[[f64; LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
        let bits = |v: Vec3| v.map(f64::to_bits);
        prop_assert_eq!(bits(lane(&batch.force)), bits(f), "lane {}: force", l);
        prop_assert_eq!(bits(lane(&batch.torque_i)), bits(ti), "lane {}: torque on i", l);
        prop_assert_eq!(bits(lane(&batch.torque_j)), bits(tj), "lane {}: torque on j", l);
        prop_assert_eq!(batch.damping_loss[l].to_bits(), load.damping_loss.to_bits(), "lane {}: damping loss", l);
        prop_assert_eq!(batch.friction_loss[l].to_bits(), load.friction_loss.to_bits(), "lane {}: friction loss", l);
    }
    Ok(())
}

/// `unbooked` (a batch as loaded) evaluated without booking its losses
/// ([`ContactBatch::book_losses`]) against `booked`, the same batch evaluated with them:
/// every lane's activity, sliding, history, force and torques the same bits, and no
/// loss booked. What the kernel skips then feeds only the losses.
fn check_unbooked(
    mut unbooked: ContactBatch,
    booked: &ContactBatch,
    kernel: BatchKernel,
    dt: f64,
    spring_dt: f64,
) -> Result<(), TestCaseError> {
    unbooked.book_losses(false);
    unbooked.evaluate_springs(kernel, dt, spring_dt);
    let bits = |a: &[[f64; LANES]; 3], l: usize| [a[0][l].to_bits(), a[1][l].to_bits(), a[2][l].to_bits()];
    for l in 0..LANES {
        prop_assert_eq!(unbooked.active[l], booked.active[l], "lane {}: active without the losses", l);
        prop_assert_eq!(unbooked.sliding[l], booked.sliding[l], "lane {}: sliding without the losses", l);
        for c in 0..STATE_SLOTS {
            prop_assert_eq!(
                unbooked.state_out[c][l].to_bits(),
                booked.state_out[c][l].to_bits(),
                "lane {}: history slot {} without the losses",
                l,
                c
            );
        }
        prop_assert_eq!(bits(&unbooked.force, l), bits(&booked.force, l), "lane {}: force without the losses", l);
        prop_assert_eq!(bits(&unbooked.torque_i, l), bits(&booked.torque_i, l), "lane {}: torque on i without the losses", l);
        prop_assert_eq!(bits(&unbooked.torque_j, l), bits(&booked.torque_j, l), "lane {}: torque on j without the losses", l);
        prop_assert!(unbooked.damping_loss[l] == 0.0 && unbooked.friction_loss[l] == 0.0, "lane {}: a loss booked without the losses", l);
    }
    Ok(())
}

/// Core law variant 0..6: rolling none, constant torque, EPSD2, each without and with
/// `limit_force`.
fn core_variant(variant: usize) -> LawSpec {
    let mut spec = match variant / 2 {
        0 => LawSpec::default(),
        1 => LawSpec::with_rolling("constant_torque"),
        _ => LawSpec::with_rolling("epsd2"),
    };
    spec.damping = Some(EffectSpec::new("restitution").with("limit_force", variant % 2 == 1));
    spec
}

/// The batch kernel against the pipeline for core law variant `variant` ([`core_variant`]).
fn check_variant(variant: usize, restitution: f64, mu: f64, mu_r: f64, inputs: &[(PairInput, [f64; 6])]) -> Result<(), TestCaseError> {
    let law = law(&core_variant(variant), &glass_pair(restitution, mu, mu_r));
    for (expect_sliding, predicted) in [(false, true), (true, true), (false, false), (true, false)] {
        check_batch_against_pipeline(&law, inputs, 1e-7, 1e-7, expect_sliding, predicted)?;
        check_batch_against_pipeline(&law, inputs, 1e-7, 0.0, expect_sliding, predicted)?;
    }
    Ok(())
}

fn vec3_in(r: f64) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A random pair: overlaps from -2 % to 5 % of the smaller radius (a quarter of them
/// 10,000 times closer to touching), any direction,
/// velocities and spins, and tangential and rolling histories each zero, small or large.
fn pair_input() -> impl Strategy<Value = (PairInput, [f64; 6])> {
    (
        (1e-4f64..1e-2, 1e-4f64..1e-2, -0.02f64..0.05, vec3_in(1.0), 0usize..4),
        (vec3_in(2.0), vec3_in(50.0), vec3_in(50.0), vec3_in(2.0), vec3_in(50.0), vec3_in(50.0)),
        (0usize..3, 0usize..3, vec3_in(1e-4), vec3_in(1e-3)),
    )
        .prop_map(|((r_i, r_j, rel, dir, near), (dv, w_i, w_j, dvp, wip, wjp), (h, hr, s, m))| {
            // One pair in four within a step's travel of touching: contacts that end there
            // release what their springs held with the stiffness of the last step.
            let rel = if near == 0 { rel * 1e-4 } else { rel };
            let dir = if dir.norm() > 1e-3 { dir.normalize() } else { Vec3::z() };
            let delta = dir * (r_i + r_j - rel * r_i.min(r_j));
            let (m_i, m_j) = (GLASS.sphere_mass(r_i), GLASS.sphere_mass(r_j));
            // Tangential and rolling histories scaled apart (either may be zero alone).
            let (scale, scale_r) = ([0.0, 1e-3, 1.0][h], [0.0, 1e-3, 1.0][hr]);
            let state = [s.x * scale, s.y * scale, s.z * scale, m.x * scale_r, m.y * scale_r, m.z * scale_r];
            let input = PairInput {
                delta,
                r_i,
                r_j,
                r_eff: r_i * r_j / (r_i + r_j),
                m_eff: 1.0 / (1.0 / m_i + 1.0 / m_j),
                inv_inertia_sum: 1.0 / (0.4 * m_i * r_i * r_i) + 1.0 / (0.4 * m_j * r_j * r_j),
                dv,
                w_i,
                w_j,
                dv_pred: dvp,
                w_i_pred: wip,
                w_j_pred: wjp,
            };
            (input, state)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Every lane of a full batch equals `ContactLaw::evaluate` on the same pair, bit for
    /// bit, for every core law variant (whichever SIMD level the CPU runs).
    #[test]
    fn batch_kernel_equals_pipeline(
        variant in 0usize..6,
        restitution in 0.05f64..1.0,
        mu in 0.0f64..1.2,
        mu_r in 0.0f64..0.3,
        inputs in proptest::collection::vec(pair_input(), LANES),
    ) {
        check_variant(variant, restitution, mu, mu_r, &inputs)?;
    }

    /// The same where no lane can slide (friction coefficient 1e3 to 1e4): the kernel's
    /// first pass, which leaves the Coulomb branch out, is then the result, and must be
    /// bit-identical too (above, most batches have a sliding lane and are redone in full).
    #[test]
    fn batch_kernel_equals_pipeline_when_nothing_slides(
        variant in 0usize..6,
        restitution in 0.05f64..1.0,
        mu in 1e3f64..1e4,
        mu_r in 0.0f64..0.3,
        inputs in proptest::collection::vec(pair_input(), LANES),
    ) {
        check_variant(variant, restitution, mu, mu_r, &inputs)?;
    }
}

/// One particle-wall contact before the law is known: radius, the distance from the
/// surface to the centre (as a fraction of the radius), the normal, the particle's
/// velocity, spin and their predictions, the wall's velocity at the contact and its
/// spin, the tangential and rolling histories, and whether a cohesion effect holds the
/// contact from the last step.
type WallLane = (f64, f64, Vec3, [Vec3; 4], Vec3, Vec3, [f64; 6], bool);

fn wall_lane() -> impl Strategy<Value = WallLane> {
    (
        (1e-4f64..1e-2, 0.95f64..1.02, vec3_in(1.0), 0usize..4),
        (vec3_in(2.0), vec3_in(50.0), vec3_in(2.0), vec3_in(50.0)),
        (vec3_in(0.5), vec3_in(5.0), 0usize..3, 0usize..3, vec3_in(1e-4), vec3_in(1e-3), any::<bool>()),
    )
        .prop_map(|((r, frac, dir, near), (v, w, vp, wp), (vc, ww, h, hr, s, m, held))| {
            // One in four within a step's travel of touching.
            let frac = if near == 0 { 1.0 - (1.0 - frac) * 1e-4 } else { frac };
            let n = if dir.norm() > 1e-3 { dir.normalize() } else { Vec3::z() };
            let (scale, scale_r) = ([0.0, 1e-3, 1.0][h], [0.0, 1e-3, 1.0][hr]);
            let state = [s.x * scale, s.y * scale, s.z * scale, m.x * scale_r, m.y * scale_r, m.z * scale_r];
            (r, frac, n, [v, w, vp, wp], vc, ww, state, held)
        })
}

/// A wall lane's history in the law's layout: with a cohesion slot first where the law
/// has one (JKR keeps R*^(1/3) there while the contact holds, 0 otherwise).
fn wall_history(law: &ContactLaw, lane: &WallLane) -> Vec<f64> {
    let (r, state, held) = (lane.0, lane.6, lane.7);
    match law.state_len() {
        7 => std::iter::once(if held { r.cbrt() } else { 0.0 }).chain(state).collect(),
        len => state[..len].to_vec(),
    }
}

/// The kernel on wall lanes ([`ContactBatch::evaluate_walls`], as the walls' flat pass
/// fills them) against `ContactLaw::evaluate` on `ContactKinematics::against_wall` with
/// its prediction, the per-contact path of the walls: every output bit for bit.
fn check_wall_lanes(law: &ContactLaw, lanes: &[WallLane], dt: f64, spring_dt: f64) -> Result<(), TestCaseError> {
    let (params, kernel) = law.batch_params().expect("core laws batch");
    let mut batch = ContactBatch::default();
    for (l, lane) in lanes.iter().enumerate() {
        let &(r, frac, n, [v, w, vp, wp], vc, ww, ..) = lane;
        let d = r * frac;
        let m = GLASS.sphere_mass(r);
        let input = PairInput {
            delta: n * d,
            r_i: r,
            r_j: 0.0,
            r_eff: r,
            m_eff: m,
            inv_inertia_sum: 1.0 / (0.4 * m * r * r),
            dv: v - vc,
            w_i: w,
            w_j: ww,
            dv_pred: vp - vc,
            w_i_pred: wp,
            w_j_pred: ww,
        };
        batch.set_params(l, &params);
        batch.set_wall(l, &input, d, &wall_history(law, lane));
    }
    batch.evaluate_walls(kernel, dt, spring_dt);
    let lane3 = |a: &[[f64; LANES]; 3], l: usize| Vec3::new(a[0][l], a[1][l], a[2][l]);
    let bits = |v: Vec3| v.map(f64::to_bits);
    for (l, lane) in lanes.iter().enumerate() {
        let &(r, frac, n, [v, w, vp, wp], vc, ww, ..) = lane;
        let d = r * frac;
        let m = GLASS.sphere_mass(r);
        let inv_inertia = 1.0 / (0.4 * m * r * r);
        let mut kin =
            ContactKinematics::against_wall(n * d, d, r, m, 1.0 / inv_inertia, &v, &w, &vc, &ww, dt).with_prediction([&vp, &vc, &wp, &ww]);
        kin.spring_dt = spring_dt;
        let mut st = wall_history(law, lane);
        let load = law.evaluate(&kin, &mut st);
        prop_assert_eq!(batch.active[l], load.active, "lane {}: active", l);
        for (c, s) in st.iter().enumerate() {
            prop_assert_eq!(batch.state_out[c][l].to_bits(), s.to_bits(), "lane {}: history slot {}", l, c);
        }
        if !load.active {
            continue;
        }
        prop_assert_eq!(batch.sliding[l], load.sliding, "lane {}: sliding", l);
        let f = kin.normal * load.normal_force() + load.tangential;
        let t = load.rolling_torque - kin.normal.cross(&load.tangential) * kin.lever_i;
        prop_assert_eq!(bits(lane3(&batch.force, l)), bits(f), "lane {}: force", l);
        prop_assert_eq!(bits(lane3(&batch.torque_i, l)), bits(t), "lane {}: torque", l);
        prop_assert_eq!(bits(lane3(&batch.rolling_torque, l)), bits(load.rolling_torque), "lane {}: rolling torque", l);
        prop_assert_eq!(batch.damping_loss[l].to_bits(), load.damping_loss.to_bits(), "lane {}: damping loss", l);
        prop_assert_eq!(batch.friction_loss[l].to_bits(), load.friction_loss.to_bits(), "lane {}: friction loss", l);
        prop_assert_eq!(batch.tangential_stiffness[l].to_bits(), load.tangential_stiffness.to_bits(), "lane {}: stiffness", l);
        prop_assert_eq!(batch.wall_overlap[l].to_bits(), kin.overlap.to_bits(), "lane {}: overlap", l);
        // The walls book the energies from the overlap, the radius, the stiffness and the
        // history alone: what the core law's energies read.
        let mut bare =
            ContactKinematics::against_wall(n * d, d, r, 0.0, 0.0, &Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros(), dt);
        (bare.normal, bare.overlap, bare.r_eff) = (Vec3::zeros(), batch.wall_overlap[l], r);
        let partial = ContactLoad { active: true, tangential_stiffness: batch.tangential_stiffness[l], ..ContactLoad::default() };
        let (e, eb) = (law.energies(&kin, &st, &load), law.energies(&bare, &st, &partial));
        prop_assert_eq!((e.0.to_bits(), e.1.to_bits()), (eb.0.to_bits(), eb.1.to_bits()), "lane {}: energies {:?} != {:?}", l, e, eb);
        // Both at once, as the two sums one at a time (cohesive laws have no static path).
        let one_by_one = (law.stored_energy(&kin, &st, &load), law.history_energy(&kin, &st, &load));
        prop_assert_eq!((e.0.to_bits(), e.1.to_bits()), (one_by_one.0.to_bits(), one_by_one.1.to_bits()), "lane {}: energies()", l);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Every lane of a batch of particle-wall contacts equals the law on one contact, bit
    /// for bit, for every core law variant, in a step and at set-up (springs held).
    #[test]
    fn wall_lanes_equal_the_law_on_one_wall_contact(
        variant in 0usize..6,
        restitution in 0.05f64..1.0,
        mu in 0.0f64..1.2,
        mu_r in 0.0f64..0.3,
        lanes in proptest::collection::vec(wall_lane(), LANES),
    ) {
        let mut pair = glass_pair(restitution, mu, mu_r);
        pair.wall = true;
        let law = law(&core_variant(variant), &pair);
        check_wall_lanes(&law, &lanes, 1e-7, 1e-7)?;
        check_wall_lanes(&law, &lanes, 1e-7, 0.0)?;
    }

    /// The same with a cohesion effect (`jkr`, contacts held apart on its necking branch
    /// included, or `sjkr`), on the soft material where JKR's reach is a visible part of
    /// the radius.
    #[test]
    fn wall_lanes_with_cohesion_equal_the_law_on_one_wall_contact(
        variant in 0usize..6,
        jkr in any::<bool>(),
        gamma in 0.0f64..2.0,
        k in 0.0f64..1e6,
        lanes in proptest::collection::vec(wall_lane(), LANES),
    ) {
        let mut pair = soft_pair(0.5, 0.5, 0.1);
        pair.wall = true;
        let law = cohesion_law(variant, jkr, gamma, k, &pair);
        check_wall_lanes(&law, &lanes, 1e-7, 1e-7)?;
        check_wall_lanes(&law, &lanes, 1e-7, 0.0)?;
    }
}

/// The soft material of the JKR reference example (physics reference 3.1): E = 1e7 Pa,
/// nu = 0.3, rho = 2500 kg/m^3, where the JKR reach is a visible fraction of the radius.
fn soft_pair(restitution: f64, static_friction: f64, rolling_friction: f64) -> PairProperties {
    let m = dem_core::Material::from_youngs("soft", 1e7, 0.3, 2500.0);
    PairProperties::new(&m, &m, &Interaction::new("soft", "soft", restitution, static_friction, rolling_friction), false)
}

/// One lane of a cohesion batch before the law is known: radii, overlap in units of the
/// JKR overlap unit, direction, whether the contact is attached, velocities, spins, and
/// tangential and rolling histories.
type CohesionLane = (f64, f64, f64, Vec3, bool, [Vec3; 6], Vec3, Vec3);

fn cohesion_lane() -> impl Strategy<Value = CohesionLane> {
    (
        (1e-4f64..2e-3, 1e-4f64..2e-3, 0usize..4, -0.7f64..6.0, vec3_in(1.0), any::<bool>()),
        (vec3_in(0.5), vec3_in(50.0), vec3_in(50.0), vec3_in(0.5), vec3_in(50.0), vec3_in(50.0)),
        (0usize..3, vec3_in(1e-5), vec3_in(1e-6)),
    )
        .prop_map(|((r_i, r_j, kind, u, dir, attached), (dv, w_i, w_j, dvp, wip, wjp), (h, s, m))| {
            // Overlaps in units of delta_u: the necking branch (-0.4725..0), just beyond
            // the separation (detaching), touching, and loaded; a few far into Hertz.
            let u = match kind {
                0 => -0.472_470_393_710_577 * (1.0 + (u - 2.65) * 1e-3), // about delta_c
                1 => u * 1e-9,                                           // about touching
                2 => u * 50.0,
                _ => u,
            };
            let scale = [0.0, 1e-3, 1.0][h];
            let dir = if dir.norm() > 1e-3 { dir.normalize() } else { Vec3::z() };
            (r_i, r_j, u, dir, attached, [dv, w_i, w_j, dvp, wip, wjp], s * scale, m * scale)
        })
}

/// Every lane of a batch of a law with a cohesion effect (`jkr` or `sjkr`) equals the
/// per-pair pipeline bit for bit: forces, torques, histories (with the attached flag),
/// losses and the energy released by contacts that end.
fn check_cohesion(law: &ContactLaw, gamma: f64, lanes: &[CohesionLane], dt: f64, spring_dt: f64) -> Result<(), TestCaseError> {
    check_batch_states(law, &cohesion_inputs(law, gamma, lanes), dt, spring_dt)
}

/// The lanes' inputs and histories for `law`, overlaps in JKR units of `gamma`.
fn cohesion_inputs(law: &ContactLaw, gamma: f64, lanes: &[CohesionLane]) -> Vec<(PairInput, [f64; STATE_SLOTS])> {
    let soft = dem_core::Material::from_youngs("soft", 1e7, 0.3, 2500.0);
    let jkr = dem_jkr::JkrCohesion::new(soft_pair(0.5, 0.5, 0.1).e_eff, gamma);
    let density = 2500.0;
    let mass = |r: f64| density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let _ = soft;
    let n = law.state_len();
    let cohesion_slots = n % 3; // jkr keeps one slot, sjkr none
    lanes
        .iter()
        .map(|&(r_i, r_j, u, dir, attached, [dv, w_i, w_j, dvp, wip, wjp], s, m)| {
            let r_eff = r_i * r_j / (r_i + r_j);
            let unit = jkr.overlap_unit(r_eff);
            let delta = dir * (r_i + r_j - u * unit);
            let (m_i, m_j) = (mass(r_i), mass(r_j));
            let input = PairInput {
                delta,
                r_i,
                r_j,
                r_eff,
                m_eff: 1.0 / (1.0 / m_i + 1.0 / m_j),
                inv_inertia_sum: 1.0 / (0.4 * m_i * r_i * r_i) + 1.0 / (0.4 * m_j * r_j * r_j),
                dv,
                w_i,
                w_j,
                dv_pred: dvp,
                w_i_pred: wip,
                w_j_pred: wjp,
            };
            let mut state = [0.0; STATE_SLOTS];
            if cohesion_slots == 1 && attached {
                state[0] = r_eff.cbrt(); // a held jkr contact keeps R*^(1/3)
            }
            let t = cohesion_slots;
            state[t..t + 3].copy_from_slice(s.as_slice());
            if n > t + 3 {
                state[t + 3..t + 6].copy_from_slice(m.as_slice());
            }
            (input, state)
        })
        .collect()
}

/// [`check_batch_against_pipeline`] for histories of any layout.
fn check_batch_states(law: &ContactLaw, inputs: &[(PairInput, [f64; STATE_SLOTS])], dt: f64, spring_dt: f64) -> Result<(), TestCaseError> {
    check_lanes_of_laws(&[law; LANES], inputs, dt, spring_dt)
}

/// [`check_batch_states`] with lane `l` of law `laws[l]` (laws of one kernel, as a batch
/// mixes the pairs of several particle types).
fn check_lanes_of_laws(
    laws: &[&ContactLaw; LANES],
    inputs: &[(PairInput, [f64; STATE_SLOTS])],
    dt: f64,
    spring_dt: f64,
) -> Result<(), TestCaseError> {
    let kernel = laws[0].batch_params().expect("the law batches").1;
    let mut batch = ContactBatch::default();
    for (l, (input, state)) in inputs.iter().enumerate() {
        let (params, lane_kernel) = laws[l].batch_params().expect("the law batches");
        prop_assert!(lane_kernel == kernel, "lane {}: the laws share a kernel", l);
        batch.set_params(l, &params);
        batch.set(l, input, &state[..laws[l].state_len()]);
    }
    let unbooked = batch.clone();
    batch.evaluate_springs(kernel, dt, spring_dt);
    check_unbooked(unbooked, &batch, kernel, dt, spring_dt)?;
    for (l, (p, state)) in inputs.iter().enumerate() {
        let law = laws[l];
        let d = p.delta;
        let mut kin = ContactKinematics::between(
            d,
            d.norm(),
            p.r_i,
            p.r_j,
            p.m_eff,
            1.0 / p.inv_inertia_sum,
            &p.dv,
            &Vec3::zeros(),
            &p.w_i,
            &p.w_j,
            dt,
        )
        .with_prediction([&p.dv_pred, &Vec3::zeros(), &p.w_i_pred, &p.w_j_pred]);
        kin.spring_dt = spring_dt;
        let mut st = state[..law.state_len()].to_vec();
        let load = law.evaluate(&kin, &mut st);
        prop_assert_eq!(batch.active[l], load.active, "lane {}: active (overlap {:e})", l, kin.overlap);
        for (c, s) in st.iter().enumerate() {
            prop_assert_eq!(batch.state_out[c][l].to_bits(), s.to_bits(), "lane {}: history slot {}", l, c);
        }
        if !load.active {
            let released = load.damping_loss + load.friction_loss;
            prop_assert_eq!(batch.released_energy(l, kernel, dt).to_bits(), released.to_bits(), "lane {}: released energy", l);
            continue;
        }
        prop_assert_eq!(batch.sliding[l], load.sliding, "lane {}: sliding", l);
        let f = kin.normal * load.normal_force() + load.tangential;
        let nxt = kin.normal.cross(&load.tangential);
        let (ti, tj) = (load.rolling_torque - nxt * kin.lever_i, -load.rolling_torque - nxt * kin.lever_j);
        let lane = |a: &[[f64; LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
        let bits = |v: Vec3| v.map(f64::to_bits);
        prop_assert_eq!(bits(lane(&batch.force)), bits(f), "lane {}: force (overlap {:e})", l, kin.overlap);
        prop_assert_eq!(bits(lane(&batch.torque_i)), bits(ti), "lane {}: torque on i", l);
        prop_assert_eq!(bits(lane(&batch.torque_j)), bits(tj), "lane {}: torque on j", l);
        prop_assert_eq!(batch.damping_loss[l].to_bits(), load.damping_loss.to_bits(), "lane {}: damping loss", l);
        prop_assert_eq!(batch.friction_loss[l].to_bits(), load.friction_loss.to_bits(), "lane {}: friction loss", l);
    }
    Ok(())
}

/// A core law variant (rolling none, constant torque, EPSD2; `limit_force` or not) with
/// `jkr` of surface energy `gamma` or `sjkr` of energy density `k`.
fn cohesion_law(variant: usize, jkr: bool, gamma: f64, k: f64, pair: &PairProperties) -> ContactLaw {
    let mut spec = core_variant(variant);
    spec.cohesion = Some(if jkr {
        EffectSpec::new("jkr").with("surface_energy", gamma)
    } else {
        EffectSpec::new("sjkr").with("cohesion_energy_density", k)
    });
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    ContactLaw::build(&spec, pair, &registry, "test").expect("law builds")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// JKR and SJKR laws on the batch kernel against the per-pair pipeline, for every
    /// core law variant: contacts on the necking branch (attached at negative overlap),
    /// detaching just beyond delta_c, approaching across the gap (not attached),
    /// touching and loaded; sliding and sticking; springs advancing or held.
    #[test]
    fn batch_kernel_with_cohesion_equals_pipeline(
        variant in 0usize..6,
        jkr in any::<bool>(),
        gamma in prop_oneof![Just(0.0), 1e-3f64..1.0],
        k in 1e3f64..1e6,
        restitution in 0.05f64..1.0,
        mu in prop_oneof![0.0f64..1.2, 1e3f64..1e4],
        mu_r in 0.0f64..0.3,
        lanes in proptest::collection::vec(cohesion_lane(), LANES),
    ) {
        let pair = soft_pair(restitution, mu, mu_r);
        let law = cohesion_law(variant, jkr, gamma, k, &pair);
        prop_assert!(!law.is_fast(), "a cohesion law runs the effect list pair by pair");
        let scale_gamma = if gamma > 0.0 { gamma } else { 0.1 };
        check_cohesion(&law, scale_gamma, &lanes, 1e-7, 1e-7)?;
        check_cohesion(&law, scale_gamma, &lanes, 1e-7, 0.0)?;
    }

    /// A batch mixing JKR lanes at zero surface energy (which do nothing, so that a batch
    /// of only those skips the stage) with lanes at `gamma` > 0, as the pairs of two
    /// particle types do: every lane equals its own law, whichever lanes act (none, some
    /// or all of them).
    #[test]
    fn batch_of_idle_and_acting_cohesion_lanes_equals_each_lane_law(
        variant in 0usize..6,
        gamma in 1e-3f64..1.0,
        acting in proptest::collection::vec(prop_oneof![1 => Just(true), 2 => Just(false)], LANES),
        lanes in proptest::collection::vec(cohesion_lane(), LANES),
    ) {
        let pair = soft_pair(0.5, 0.5, 0.1);
        let (idle, cohesive) = (cohesion_law(variant, true, 0.0, 0.0, &pair), cohesion_law(variant, true, gamma, 0.0, &pair));
        let laws: [&ContactLaw; LANES] = std::array::from_fn(|l| if acting[l] { &cohesive } else { &idle });
        let inputs = cohesion_inputs(&cohesive, gamma, &lanes);
        check_lanes_of_laws(&laws, &inputs, 1e-7, 1e-7)?;
        check_lanes_of_laws(&laws, &inputs, 1e-7, 0.0)?;
    }
}

#[test]
fn cohesion_laws_batch_with_their_own_kernel() {
    let pair = soft_pair(0.5, 0.5, 0.1);
    let (_, jkr) = cohesion_law(4, true, 0.5, 0.0, &pair).batch_params().expect("jkr batches");
    let (_, sjkr) = cohesion_law(4, false, 0.0, 1e5, &pair).batch_params().expect("sjkr batches");
    let (_, core) = law(&LawSpec::with_rolling("epsd2"), &pair).batch_params().unwrap();
    assert_eq!(jkr.cohesion.map(|c| c.keyword()), Some("jkr"));
    assert_eq!(sjkr.cohesion.map(|c| c.keyword()), Some("sjkr"));
    assert!(jkr != sjkr && jkr != core && core.cohesion.is_none());
    assert_eq!((jkr.slots(), sjkr.slots(), core.slots()), (7, 6, 6), "the law's history layout");
}

/// A law of the core effects without a damping stage, with rolling model `rolling`
/// (none, constant torque, EPSD2) and cohesion `cohesion` (none, `jkr`, `sjkr`).
fn undamped_law(rolling: usize, cohesion: usize, gamma: f64, k: f64, pair: &PairProperties) -> ContactLaw {
    let mut spec = match rolling {
        0 => LawSpec::default(),
        1 => LawSpec::with_rolling("constant_torque"),
        _ => LawSpec::with_rolling("epsd2"),
    };
    spec.damping = None;
    spec.cohesion = match cohesion {
        0 => None,
        1 => Some(EffectSpec::new("jkr").with("surface_energy", gamma)),
        _ => Some(EffectSpec::new("sjkr").with("cohesion_energy_density", k)),
    };
    let mut registry = EffectRegistry::with_core();
    dem_jkr::register(&mut registry);
    ContactLaw::build(&spec, pair, &registry, "test").expect("law builds")
}

#[test]
fn laws_without_damping_batch() {
    // The kernel is compiled for every combination of the core effects, a damping stage
    // left out included.
    let pair = soft_pair(0.5, 0.5, 0.1);
    let (_, plain) = undamped_law(2, 0, 0.0, 0.0, &pair).batch_params().expect("hertz + mindlin + epsd2 batches");
    let (_, jkr) = undamped_law(2, 1, 0.5, 0.0, &pair).batch_params().expect("with jkr too");
    let (_, damped) = law(&LawSpec::with_rolling("epsd2"), &pair).batch_params().unwrap();
    assert_eq!(plain.keywords(), ["hertz", "none", "mindlin", "epsd2"]);
    assert_eq!(damped.keywords(), ["hertz", "restitution", "mindlin", "epsd2"]);
    assert!(plain != damped && plain != jkr);
    assert_eq!((plain.slots(), jkr.slots()), (6, 7));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Laws without a damping stage, with and without cohesion, on the batch kernel
    /// against the per-pair pipeline, bit for bit (the lanes of the cohesion test).
    #[test]
    fn batch_kernel_without_damping_equals_pipeline(
        rolling in 0usize..3,
        cohesion in 0usize..3,
        gamma in prop_oneof![Just(0.0), 1e-3f64..1.0],
        k in 1e3f64..1e6,
        mu in prop_oneof![0.0f64..1.2, 1e3f64..1e4],
        mu_r in 0.0f64..0.3,
        lanes in proptest::collection::vec(cohesion_lane(), LANES),
    ) {
        let pair = soft_pair(0.5, mu, mu_r);
        let law = undamped_law(rolling, cohesion, gamma, k, &pair);
        prop_assert!(law.batch_params().is_some(), "the law batches");
        let scale_gamma = if gamma > 0.0 { gamma } else { 0.1 };
        check_cohesion(&law, scale_gamma, &lanes, 1e-7, 1e-7)?;
        check_cohesion(&law, scale_gamma, &lanes, 1e-7, 0.0)?;
    }
}
