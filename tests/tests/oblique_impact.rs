//! Oblique impacts with friction between two spheres (walls do not exist yet).
//!
//! Rigid-body impulse theory for two solid spheres of equal radius R (masses m_0, m_1,
//! m* = m_0 m_1/(m_0 + m_1)), normal impulse P_n and tangential impulse P_t on sphere 0:
//!
//! * relative centre velocity: dV_n = -(1 + e) V_n, dV_t = -P_t / m*;
//! * spins: each sphere receives the angular impulse R P_t, dw_k = R P_t / I_k with
//!   I_k = (2/5) m_k R^2, both about the same axis, so the contact-point slip
//!   s = V_t + R (w_0 + w_1) (about n x t) changes by P_t (1/m* + R^2/I_0 + R^2/I_1) =
//!   3.5 P_t / m*, exactly the factor of a sphere on a plane (where m* = m);
//! * hence gross sliding throughout the impact iff tan(theta) >= 3.5 mu (1 + e), with
//!   P_t = mu (1 + e) m* V_n and: e_t = V'_t/V_t = 1 - mu (1 + e)/tan(theta),
//!   R (w_0 + w_1) = -(5/2) mu (1 + e) V_n (each sphere half of that when the masses are
//!   equal), and the contact-patch rebound angle tan(theta') = (tan(theta) - 3.5 mu (1 + e))/e.
//!
//! These are the sphere-plane formulas of reference section 5.2 with the plane's spin
//! replaced by the sum of the two spins. More: for two identical spheres the
//! Hertz-Mindlin equations of the relative motion (normal m* d'' = -F_n, slip
//! (m*/3.5) s'' = F_t, S_t/S_n = 4 G*/E* = 2(1-nu)/(2-nu), dashpots sqrt(S m*)) are the
//! same, after scaling time and length, as those of a sphere of that material on a
//! rigid plane (m* -> m, E* -> E/(1-nu^2), G* -> G/(2-nu), same ratio). So the elastic
//! sticking-regime curves of Chung & Ooi Test 4 (sphere on plane, reference 5.2 table,
//! "ref" columns) apply to two identical Al oxide spheres with the relative impact
//! velocity, with w' -> w_0 + w_1. The sphere-wall numbers themselves will be tested
//! with walls later (dem-geometry).

use dem_core::Vec3;
use tests::*;

/// Chung & Ooi Test 4 inputs (reference 5 table): Al oxide, R = 0.0025 m, impact speed
/// 3.9 m/s, mu = 0.092, e = 0.98.
const R: f64 = 0.0025;
const SPEED: f64 = 3.9;
const MU: f64 = 0.092;
const E: f64 = 0.98;

/// Outcome of an oblique impact, in the frame of the normal at the largest overlap
/// (the line of centres turns by ~V_t t_c / 2R ~ 4e-3 rad during the contact).
#[derive(Debug)]
struct Oblique {
    tan_theta: f64,
    v_n: f64,
    e_n: f64,
    e_t: f64,
    spin: [f64; 2],
    rebound_deg: f64,
}

/// Two equal Al oxide spheres, sphere 0 at -x moving (V_n/2, V_t/2), sphere 1 at +x
/// moving the opposite way, relative speed `SPEED` at `theta_deg` from the normal.
fn oblique(theta_deg: f64) -> Oblique {
    let th = theta_deg.to_radians();
    let (vn, vt) = (SPEED * th.cos(), SPEED * th.sin());
    let m_eff = AL_OXIDE.sphere_mass(R) / 2.0;
    let t_c = hertz_contact_duration(m_eff, R / 2.0, e_eff(&AL_OXIDE, &AL_OXIDE), vn);
    let dt = t_c / 300.0;
    let gap = 4.41 * dt * vn;
    let mut sim = SceneBuilder::new()
        .material(&AL_OXIDE)
        .interaction(AL_OXIDE.name, AL_OXIDE.name, E, MU, 0.0)
        .dt(dt)
        .max_velocity(SPEED)
        .sphere(AL_OXIDE.name, R, [-(R + gap / 2.0), 0.0, 0.0], [vn / 2.0, vt / 2.0, 0.0])
        .sphere(AL_OXIDE.name, R, [R + gap / 2.0, 0.0, 0.0], [-vn / 2.0, -vt / 2.0, 0.0])
        .simulation();
    let rec = run_impact(&mut sim, 2000);
    let n = -rec.normal_at_max; // from 0 to 1
    let t = Vec3::z().cross(&n);
    let (vi, vo) = (rec.v_before[0] - rec.v_before[1], rec.v_after[0] - rec.v_after[1]);
    let (vn_in, vt_in) = (vi.dot(&n), vi.dot(&t));
    let (vn_out, vt_out) = (-vo.dot(&n), vo.dot(&t));
    let slip = vo + (rec.w_after[0] + rec.w_after[1]).cross(&n) * R;
    for w in rec.w_after {
        assert!(w.x.abs() + w.y.abs() < 1e-9 * w.z.abs().max(1.0), "spin stays about z, got {w:?}");
    }
    Oblique {
        tan_theta: vt_in / vn_in,
        v_n: vn_in,
        e_n: vn_out / vn_in,
        e_t: vt_out / vt_in,
        spin: [rec.w_after[0].z, rec.w_after[1].z],
        rebound_deg: (slip.dot(&t) / vn_out).atan().to_degrees(),
    }
}

#[test]
fn chung_ooi_test7_counter_spinning_spheres_do_not_slip() {
    // Reference 5.3, Test 7 as in Kratos: two identical Al alloy spheres, R = 0.1 m,
    // +-0.2 m/s head-on, mu = 0.4, e = 0.5, spins w and -w about the same axis, w = (v_n/R)
    // tan(theta) (theta = 30 deg: 1.154701 rad/s). The contact points move together (zero
    // slip), so w' = w and v'_t = 0 exactly (bitwise), and e_n = 0.5 (within 1 %).
    let (r, v) = (0.1, 0.2);
    let w = v / r * 30f64.to_radians().tan();
    let m_eff = AL_ALLOY.sphere_mass(r) / 2.0;
    let t_c = hertz_contact_duration(m_eff, r / 2.0, e_eff(&AL_ALLOY, &AL_ALLOY), 2.0 * v);
    let dt = t_c / 300.0;
    let gap = 3.3 * dt * 2.0 * v;
    let mut sim = SceneBuilder::new()
        .material(&AL_ALLOY)
        .interaction(AL_ALLOY.name, AL_ALLOY.name, 0.5, 0.4, 0.0)
        .domain([-1.0; 3], [1.0; 3], [false; 3])
        .dt(dt)
        .sphere(AL_ALLOY.name, r, [-(r + gap / 2.0), 0.0, 0.0], [v, 0.0, 0.0])
        .sphere(AL_ALLOY.name, r, [r + gap / 2.0, 0.0, 0.0], [-v, 0.0, 0.0])
        .simulation();
    sim.set_angular_velocity(0, Vec3::new(0.0, 0.0, w)).unwrap();
    sim.set_angular_velocity(1, Vec3::new(0.0, 0.0, -w)).unwrap();
    let rec = run_impact(&mut sim, 2000);
    assert!(rec.contact_steps > 200, "the impact was resolved ({} steps)", rec.contact_steps);
    assert_eq!(rec.w_after[0], Vec3::new(0.0, 0.0, w), "w' = w exactly (reference 5.3, Test 7)");
    assert_eq!(rec.w_after[1], Vec3::new(0.0, 0.0, -w), "w' = -w exactly (reference 5.3, Test 7)");
    for k in 0..2 {
        assert_eq!(rec.v_after[k].y, 0.0, "v'_t = 0 exactly (reference 5.3, Test 7)");
        assert_eq!(rec.v_after[k].z, 0.0, "v'_t = 0 exactly (reference 5.3, Test 7)");
    }
    assert!(rel_err(rec.restitution(), 0.5) < 0.01, "e_n = 0.5 within 1 %, got {}", rec.restitution());
}

#[test]
fn gross_sliding_oblique_impact_matches_rigid_body_theory() {
    // Chung & Ooi Test 4 inputs as two identical Al oxide spheres: theta_c =
    // atan(3.5 mu (1+e)) = 32.52 deg (reference 5.2). Above it, per the module docs:
    // e_t = 1 - mu(1+e)/tan(theta), w_0 + w_1 = -(5/2) mu (1+e) V_n / R (each half),
    // tan(theta') = (tan(theta) - 3.5 mu(1+e))/e. Table values (5.2, the sphere-plane
    // "rigid" columns, identical formulas): 40 deg: e_t 0.7829, w' -544.2 rad/s, 11.62 deg;
    // 50 deg (HM-6): 0.8471, -456.7, 29.49; 60: 0.8948, -355.2, 48.16; 70: 0.9337,
    // -243.0, 65.09; 80: 0.9679, -123.4, 78.98. Band: 1 % (HM-6); the rebound angle also
    // 1 % of its value.
    assert!(rel_err((3.5 * MU * (1.0 + E)).atan().to_degrees(), 32.52) < 1e-4, "theta_c = 32.52 deg");
    let table = [
        (40.0f64, 0.7829, -544.2, 11.62),
        (50.0, 0.8471, -456.7, 29.49),
        (60.0, 0.8948, -355.2, 48.16),
        (70.0, 0.9337, -243.0, 65.09),
        (80.0, 0.9679, -123.4, 78.98),
    ];
    for (theta, et_table, w_table, reb_table) in table {
        // The closed forms reproduce the table.
        let th = theta.to_radians();
        let nominal = sliding_impact(th.tan(), MU, E, SPEED * th.cos(), R);
        assert!((nominal.e_t - et_table).abs() < 1e-4, "theta {theta}: rigid e_t {} vs table {et_table}", nominal.e_t);
        assert!((nominal.spin_sum + w_table).abs() < 0.1, "theta {theta}: rigid w' {} vs table {w_table}", nominal.spin_sum);
        assert!(
            (nominal.rebound_deg - reb_table).abs() < 0.01,
            "theta {theta}: rigid rebound {} vs table {reb_table}",
            nominal.rebound_deg
        );

        let o = oblique(theta);
        // Theory for the impact as it happened (in the frame of the mid-contact normal).
        let rigid = sliding_impact(o.tan_theta, MU, E, o.v_n, R);
        eprintln!(
            "theta {theta}: e_n {:.5} e_t {:.5} (rigid {:.5}) spins {:.2} {:.2} (sum rigid -{:.2}) rebound {:.3} deg (rigid {:.3})",
            o.e_n, o.e_t, rigid.e_t, o.spin[0], o.spin[1], rigid.spin_sum, o.rebound_deg, rigid.rebound_deg
        );
        assert!(rel_err(o.e_n, E) < 0.01, "theta {theta}: e_n = {E} within 1 %, got {}", o.e_n);
        assert!(rel_err(o.e_t, rigid.e_t) < 0.01, "theta {theta}: e_t = {} (rigid sliding) within 1 %, got {}", rigid.e_t, o.e_t);
        for (k, w) in o.spin.into_iter().enumerate() {
            assert!(
                rel_err(w, -rigid.spin_sum / 2.0) < 0.01,
                "theta {theta}: spin of sphere {k} = -(5/4) mu (1+e) V_n / R = {} rad/s within 1 %, got {w}",
                -rigid.spin_sum / 2.0
            );
        }
        assert!(rel_err(o.spin[0], o.spin[1]) < 1e-9, "equal spheres get equal spins");
        assert!(
            rel_err(o.rebound_deg, rigid.rebound_deg) < 0.01,
            "theta {theta}: rebound angle = {} deg (rigid sliding) within 1 %, got {}",
            rigid.rebound_deg,
            o.rebound_deg
        );
    }
}

#[test]
fn sticking_regime_matches_chung_ooi_test4_reference_curves() {
    // By the equivalence in the module docs, two identical Al oxide spheres reproduce the
    // elastic sphere-plane curves of Chung & Ooi Test 4 (reference 5.2 "ref" columns,
    // digitised): e_t and the contact-patch rebound angle directly, w_0 + w_1 for w'.
    // Pass criterion of reference 5.2 (Kratos): L1-normalised relative error
    // sum |dem - ref| / sum |ref| below 5 % per curve over the table (5 to 85 deg).
    // Below theta_c = 32.52 deg the elastic reference undercuts rigid rolling (e_t < 5/7)
    // and the tangential velocity reverses (negative rebound angle) from 10 to 30 deg;
    // asserted pointwise.
    let reference = [
        (5.0, 0.948, -19.3, 3.76),
        (10.0, 0.687, -213.0, -1.56),
        (15.0, 0.624, -377.8, -5.54),
        (20.0, 0.616, -510.6, -7.54),
        (25.0, 0.634, -599.4, -7.54),
        (30.0, 0.684, -616.5, -3.55),
        (35.0, 0.737, -582.3, 3.43),
        (40.0, 0.781, -544.8, 11.57),
        (50.0, 0.845, -457.0, 29.35),
        (60.0, 0.893, -357.5, 47.79),
        (70.0, 0.932, -246.2, 64.58),
        (80.0, 0.966, -126.3, 78.70),
        (85.0, 0.983, -63.1, 84.52),
    ];
    let mut l1 = [[0.0f64; 2]; 3]; // per curve: [sum |dem - ref|, sum |ref|]
    for (theta, et_ref, w_ref, reb_ref) in reference {
        let o = oblique(theta);
        let w_sum = o.spin[0] + o.spin[1];
        eprintln!(
            "theta {theta}: e_t {:.4} (ref {et_ref}) w0+w1 {:.1} (ref {w_ref}) rebound {:.2} deg (ref {reb_ref})",
            o.e_t, w_sum, o.rebound_deg
        );
        for (c, (dem, r)) in [(o.e_t, et_ref), (w_sum, w_ref), (o.rebound_deg, reb_ref)].into_iter().enumerate() {
            l1[c][0] += (dem - r).abs();
            l1[c][1] += r.abs();
        }
        if (10.0..=30.0).contains(&theta) {
            assert!(o.e_t < 5.0 / 7.0, "theta {theta}: elastic e_t below the rigid rolling value 5/7 (reference 5.2), got {}", o.e_t);
            assert!(
                o.rebound_deg < 0.0,
                "theta {theta}: tangential velocity reversal, rebound angle < 0 (ref {reb_ref}), got {}",
                o.rebound_deg
            );
        }
        // Rigid-body bound: the tangential impulse never exceeds mu (1+e) m* V_n.
        assert!(1.0 - o.e_t <= MU * (1.0 + E) / o.tan_theta * (1.0 + 1e-3), "theta {theta}: Coulomb bound on the tangential impulse");
    }
    for (name, [err, norm]) in ["e_t", "w'", "rebound angle"].into_iter().zip(l1) {
        eprintln!("{name}: L1-normalised error {:.4}", err / norm);
        assert!(
            err / norm < 0.05,
            "{name}: L1-normalised error against the Chung & Ooi T4 reference below 5 % (reference 5.2), got {}",
            err / norm
        );
    }
}
