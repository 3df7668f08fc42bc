//! Property tests of the invariants of reference section 7 on small random clusters:
//! action-reaction (forces and torques), conservation of linear and angular momentum,
//! the Coulomb cone at every contact and step, bit-identical results for 1 and 2
//! threads and for any input order of the particles.

use dem_core::rng::SplitMix64;
use dem_core::{LawSpec, Simulation, Vec3};
use proptest::prelude::*;
use tests::*;

const R_GLASS: f64 = 1e-3;
const R_LIME: f64 = 0.9e-3;

/// A random cluster: glass (R = 1 mm) and limestone (R = 0.9 mm) spheres in a
/// checkerboard on a cubic lattice whose neighbours overlap by 0.1 % of the spacing,
/// with jitter, random velocities (+-0.5 m/s) and spins (+-100 rad/s).
#[derive(Clone, Debug)]
struct Cluster {
    n: usize,
    seed: u64,
    restitution: f64,
    friction: f64,
    rolling_friction: f64,
    rolling: usize,
}

/// One particle of a cluster: (is limestone, position, velocity, spin).
type Body = (bool, [f64; 3], [f64; 3], Vec3);

impl Cluster {
    fn bodies(&self) -> Vec<Body> {
        let mut rng = SplitMix64::new(self.seed);
        let k = (self.n as f64).cbrt().ceil() as usize;
        let spacing = (R_GLASS + R_LIME) * 0.999;
        let mut out = Vec::new();
        'fill: for iz in 0..k {
            for iy in 0..k {
                for ix in 0..k {
                    if out.len() == self.n {
                        break 'fill;
                    }
                    let lime = (ix + iy + iz) % 2 == 1;
                    let p = [ix, iy, iz].map(|i| (i as f64 - 0.5 * (k - 1) as f64) * spacing + rng.range(-1e-6, 1e-6));
                    let v = [0; 3].map(|_| rng.range(-0.5, 0.5));
                    let w = Vec3::new(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0), rng.range(-100.0, 100.0));
                    out.push((lime, p, v, w));
                }
            }
        }
        out
    }

    /// The simulation of the bodies taken in `order` (limestone source first when
    /// `lime_first`), with `threads` workers; returns it with the id of every body.
    fn simulation(&self, order: &[usize], lime_first: bool, threads: usize) -> (Simulation, Vec<u64>) {
        let bodies = self.bodies();
        let law = match self.rolling {
            0 => LawSpec::default(),
            1 => LawSpec::with_rolling("constant_torque"),
            _ => LawSpec::with_rolling("epsd2"),
        };
        let mut b = SceneBuilder::new()
            .material(&GLASS)
            .material(&LIMESTONE)
            .threads(threads)
            .law(law)
            .domain([-0.05; 3], [0.05; 3], [false; 3])
            .skin(4e-6); // a thin skin: the pair list is rebuilt (and histories carried over) every ~15 steps
        for (x, y) in [(&GLASS, &GLASS), (&GLASS, &LIMESTONE), (&LIMESTONE, &LIMESTONE)] {
            b = b.interaction(x.name, y.name, self.restitution, self.friction, self.rolling_friction);
        }
        let mut ids = vec![0u64; bodies.len()];
        let mut next = 0;
        let kinds = if lime_first { [true, false] } else { [false, true] };
        for lime in kinds {
            let members: Vec<usize> = order.iter().copied().filter(|&k| bodies[k].0 == lime).collect();
            if members.is_empty() {
                continue;
            }
            for &k in &members {
                ids[k] = next;
                next += 1;
            }
            let (name, r) = if lime { (LIMESTONE.name, R_LIME) } else { (GLASS.name, R_GLASS) };
            b = b.list(name, r, members.iter().map(|&k| bodies[k].1).collect(), members.iter().map(|&k| bodies[k].2).collect(), false);
        }
        let mut sim = b.simulation();
        for (k, body) in bodies.iter().enumerate() {
            sim.set_angular_velocity(ids[k], body.3).unwrap();
        }
        (sim, ids)
    }
}

fn cluster() -> impl Strategy<Value = Cluster> {
    (2usize..=30, any::<u64>(), 0.05f64..=1.0, 0.0f64..1.0, 0.0f64..0.3, 0usize..3).prop_map(
        |(n, seed, restitution, friction, rolling_friction, rolling)| Cluster { n, seed, restitution, friction, rolling_friction, rolling },
    )
}

/// Linear and angular momentum (about the origin) and their magnitude scales.
fn momenta(sim: &Simulation) -> (Vec3, Vec3, f64, f64) {
    let p = sim.particles();
    let (mut lin, mut ang, mut lin_s, mut ang_s) = (Vec3::zeros(), Vec3::zeros(), 0.0, 0.0);
    for i in 0..p.len() {
        let mv = p.vel[i] * p.mass[i];
        lin += mv;
        ang += p.pos[i].cross(&mv) + p.omega[i] * p.inertia(i);
        lin_s += mv.norm();
        ang_s += p.pos[i].norm() * mv.norm() + p.inertia(i) * p.omega[i].norm();
    }
    (lin, ang, lin_s, ang_s)
}

/// Bits of the state of the body with `id`.
fn bits(sim: &Simulation, id: u64) -> Vec<u64> {
    let i = sim.index_of(id).expect("id exists");
    let p = sim.particles();
    [p.pos[i], p.vel[i], p.omega[i], p.force[i], p.torque[i]]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        .collect()
}

const STEPS: u64 = 300;

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Reference 7, items 1-3 and 7: every step, sum F = 0 and sum (tau + x x F) = 0 to
    /// round-off (1e-12 of the summed contact forces, resp. their moments); linear
    /// momentum conserved within 1e-12 and angular momentum within 1e-9 of the summed
    /// magnitudes (velocity Verlet conserves both exactly when every step's forces balance,
    /// which the common contact point c_i + c_j = |x_i - x_j| and couple torques make
    /// exact; only round-off over 300 steps remains); |F_t| <= mu |F_n| at every contact
    /// (1e-12 relative); the forces `contacts()` evaluates again sum, per particle, to
    /// the force sums the step (or the set-up) applied (1e-12).
    #[test]
    fn cluster_invariants(c in cluster()) {
        let order: Vec<usize> = (0..c.n).collect();
        let (sim, _) = c.simulation(&order, false, 1);
        // Half the cases through the per-pair effect path, whose sliding marks
        // `contacts()` relies on as much as on the kernel's.
        let mut sim = if c.seed % 2 == 1 { sim.without_batching() } else { sim };
        let (lin0, ang0, lin_s, ang_s) = momenta(&sim);
        let mut touched = 0;
        for step in 0..=STEPS {
            if step > 0 {
                sim.step().unwrap();
            }
            let contacts = sim.contacts();
            prop_assert_eq!(sim.contact_count(), contacts.len());
            touched += contacts.len();
            let p = sim.particles();
            let x_max = p.pos.iter().map(|x| x.norm()).fold(0.0, f64::max) + R_GLASS;
            let f_scale: f64 = contacts.iter().map(|k| (k.normal_force + k.tangential_force).norm()).sum::<f64>() * 2.0;
            let t_scale: f64 = p.torque.iter().map(|t| t.norm()).sum::<f64>() + f_scale * x_max;
            let f_sum: Vec3 = p.force.iter().sum();
            let t_sum: Vec3 = (0..p.len()).map(|i| p.torque[i] + p.pos[i].cross(&p.force[i])).sum();
            prop_assert!(f_sum.norm() <= 1e-12 * f_scale, "step {}: sum F = {:?} (scale {:e})", step, f_sum, f_scale);
            prop_assert!(t_sum.norm() <= 1e-12 * t_scale, "step {}: sum tau + x x F = {:?} (scale {:e})", step, t_sum, t_scale);
            // `contacts()` evaluates each force again (none is stored): the particles'
            // sums of them are the force sums the step applied, to rounding.
            let mut sums = vec![Vec3::zeros(); p.len()];
            for k in &contacts {
                sums[k.index_i] += k.normal_force + k.tangential_force;
                sums[k.index_j] -= k.normal_force + k.tangential_force;
            }
            for (i, (s, f)) in sums.iter().zip(&p.force).enumerate() {
                prop_assert!((s - f).norm() <= 1e-12 * f_scale, "step {}: particle {}: contacts sum to {:?}, the step applied {:?}", step, i, s, f);
            }
            for k in &contacts {
                let (fn_, ft) = (k.normal_force.norm(), k.tangential_force.norm());
                prop_assert!(
                    ft <= c.friction * fn_ + 1e-12 * (fn_ + ft),
                    "step {}: contact {}-{}: |F_t| = {:e} > mu |F_n| = {:e}", step, k.i, k.j, ft, c.friction * fn_
                );
                prop_assert!(k.tangential_force.dot(&k.normal).abs() <= 1e-12 * (fn_ + ft), "F_t lies in the tangent plane");
            }
            let (lin, ang, _, _) = momenta(&sim);
            prop_assert!((lin - lin0).norm() <= 1e-12 * lin_s, "step {}: linear momentum {:?} -> {:?}", step, lin0, lin);
            prop_assert!((ang - ang0).norm() <= 1e-9 * ang_s, "step {}: angular momentum {:?} -> {:?} (scale {:e})", step, ang0, ang, ang_s);
        }
        prop_assert!(c.n < 2 || touched > 0, "the cluster has contacts");
        prop_assert!(sim.neighbour_search().builds > 3, "the pair list was rebuilt during the run");
    }

    /// Reference 7, items 10 and 15: the same cluster given in a random order (within and
    /// across the two sources), or run on 2 threads, ends bit-identical, body by body.
    #[test]
    fn cluster_is_independent_of_order_and_threads(c in cluster(), perm_seed in any::<u64>(), lime_first in any::<bool>()) {
        let order: Vec<usize> = (0..c.n).collect();
        let mut perm = order.clone();
        let mut rng = SplitMix64::new(perm_seed);
        for i in (1..perm.len()).rev() {
            perm.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        let (mut a, ids_a) = c.simulation(&order, false, 1);
        let (mut b, ids_b) = c.simulation(&perm, lime_first, 1);
        let (mut t, ids_t) = c.simulation(&order, false, 2);
        prop_assert_eq!(t.threads(), 2);
        for sim in [&mut a, &mut b, &mut t] {
            sim.run_steps(STEPS).unwrap();
        }
        for k in 0..c.n {
            prop_assert_eq!(bits(&a, ids_a[k]), bits(&b, ids_b[k]), "body {}: input order changed the result", k);
            prop_assert_eq!(bits(&a, ids_a[k]), bits(&t, ids_t[k]), "body {}: 2 threads changed the result", k);
        }
        prop_assert_eq!(a.energy(), b.energy());
        prop_assert_eq!(a.energy(), t.energy());
    }
}

/// A frictional gas of 1500 glass spheres in a periodic box (three blocks of rows and
/// pairs that wrap around the box, so every phase of the pair loop runs), after 150
/// steps.
fn periodic_gas(threads: usize, law: LawSpec, batched: bool) -> Simulation {
    let mut sim = periodic_gas_at_rest(threads, law, batched);
    sim.run_steps(150).unwrap();
    assert!(sim.contacts().len() > 50, "the gas collides");
    sim
}

/// The gas of [`periodic_gas`] before its first step.
fn periodic_gas_at_rest(threads: usize, law: LawSpec, batched: bool) -> Simulation {
    let mut rng = SplitMix64::new(7);
    let (n, spacing) = (12usize, 2.001e-3);
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for iz in 0..11 {
        for iy in 0..n {
            for ix in 0..n {
                if positions.len() < 1500 {
                    positions.push([ix, iy, iz].map(|i| (i as f64 + 0.5) * spacing + rng.range(-2e-6, 2e-6)));
                    velocities.push([0; 3].map(|_| rng.range(-1.0, 1.0)));
                }
            }
        }
    }
    let l = spacing * n as f64;
    let sim = SceneBuilder::new()
        .material(&GLASS)
        .interaction(GLASS.name, GLASS.name, 0.6, 0.4, 0.1)
        .law(law)
        .domain([0.0; 3], [l; 3], [true; 3])
        .threads(threads)
        .list("glass", 1e-3, positions, velocities, false)
        .simulation();
    if batched { sim } else { sim.without_batching() }
}

#[test]
fn drift_inside_the_pair_loop_equals_a_separate_pass() {
    // Most steps drift block by block inside the pair loop, trusting the last kick's
    // prediction that no list build is due. Changing the state between steps (here:
    // setting the same time step again) makes the next step drift in a pass of its own
    // and test the skin on the way: both give the same bits, with the list rebuilt at
    // the same steps, on the batched path and on the per-pair path.
    const STEPS: u64 = 1000;
    for batched in [true, false] {
        let mut a = periodic_gas_at_rest(2, LawSpec::with_rolling("epsd2"), batched);
        a.run_steps(STEPS).unwrap();
        let mut b = periodic_gas_at_rest(2, LawSpec::with_rolling("epsd2"), batched);
        for _ in 0..STEPS {
            let dt = b.dt();
            b.set_dt(dt).unwrap();
            b.step().unwrap();
        }
        let (ta, tb) = (a.timings(), b.timings());
        assert_eq!(tb.separate_drifts, STEPS, "every step of b drifts on its own");
        let builds = a.neighbour_search().builds;
        assert!(builds >= 3, "the list is rebuilt during the run ({builds} builds)");
        assert!(ta.separate_drifts < builds, "a drifts on its own only before list builds ({} of {STEPS})", ta.separate_drifts);
        assert_eq!(builds, b.neighbour_search().builds, "batched {batched}: list builds differ");
        for id in 0..1500 {
            assert_eq!(bits(&a, id), bits(&b, id), "batched {batched}: particle {id} differs");
        }
        assert_eq!(a.energy(), b.energy(), "batched {batched}: energy budgets differ");
    }
}

#[test]
fn many_blocks_bit_identical_for_any_thread_count() {
    // Reference 7, item 15, with enough particles for the parallel loops to split: 1, 2,
    // 3 and 4 threads (more threads than this machine's cores: odd blocks wait for busy
    // or descheduled neighbours) give bit-identical states and energy budgets.
    let a = periodic_gas(1, LawSpec::with_rolling("epsd2"), true);
    for threads in 2..=4 {
        let b = periodic_gas(threads, LawSpec::with_rolling("epsd2"), true);
        assert_eq!(b.threads(), threads);
        for id in 0..1500 {
            assert_eq!(bits(&a, id), bits(&b, id), "particle {id}: 1 and {threads} threads differ");
        }
        assert_eq!(a.energy(), b.energy(), "energy budgets differ at {threads} threads");
        // The pair loop's idle time: none on one thread; on k, between 0 and k times
        // the loop's wall time (thread-seconds).
        let (ta, tb) = (a.timings(), b.timings());
        assert_eq!(ta.pair_idle, 0.0, "one thread is never idle in the pair loop");
        assert!(
            tb.pair_idle >= 0.0 && tb.pair_idle <= threads as f64 * tb.pairs,
            "{threads} threads: idle {} s of a {} s pair loop",
            tb.pair_idle,
            tb.pairs
        );
    }
}

#[test]
fn batched_kernel_equals_the_effect_pipeline() {
    // The SIMD batch kernel mirrors the effect files operation by operation: whole runs
    // with and without batching end bit-identical, for every core law variant.
    for (rolling, limit_force) in [(None, false), (Some("constant_torque"), false), (Some("epsd2"), false), (Some("epsd2"), true)] {
        let mut law = rolling.map_or_else(LawSpec::default, LawSpec::with_rolling);
        law.damping = Some(dem_core::contact::EffectSpec::new("restitution").with("limit_force", limit_force));
        let (a, b) = (periodic_gas(1, law.clone(), true), periodic_gas(2, law, false));
        for id in 0..1500 {
            assert_eq!(bits(&a, id), bits(&b, id), "{rolling:?} limit_force {limit_force}: particle {id} differs");
        }
        assert_eq!(a.energy(), b.energy(), "{rolling:?}: energy budgets differ");
    }
}
