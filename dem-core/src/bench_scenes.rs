//! Scenes of the benchmark cases, shared by benches, examples and tests.

use crate::scene::Scene;

/// The settled-bed benchmark (`shared/reference/liggghts-bed`): `nx` x `nx` x `nz`
/// spheres of radius 0.95 mm on a simple-cubic lattice (spacing 2.1 mm, jitter
/// +-50 um), straw material of the study's Table 1 (E = 8.76 MPa, nu = 0.27,
/// rho = 1647 kg/m^3, e = 0.437, mu = 0.579, EPSD2 mu_r = 0.00192).
///
/// Until walls exist, the box has periodic sides and a floor of frozen spheres of the
/// same material (one lattice layer at z = 0) instead of the LIGGGHTS deck's five
/// planes. `nx = 27, nz = 28` is the 20,412-particle case.
pub fn settled_bed(nx: u32, nz: u32, dt: f64) -> Scene {
    let sp = 0.0021;
    let half = (nx as f64 + 1.0) * sp / 2.0 + 0.0001;
    let height = (nz as f64 + 3.0) * sp;
    let text = format!(
        r#"
gravity = [0.0, 0.0, -9.81]
[domain]
lo = [{lo}, {lo}, -0.002]
hi = [{hi}, {hi}, {height}]
periodic = [true, true, false]
[run]
dt = {dt:e}
skin = 0.0002
[[material]]
name = "straw"
youngs_modulus = 8.76e6
poisson = 0.27
density = 1647.0
[[particle_type]]
name = "straw"
material = "straw"
[[particle_type]]
name = "floor"
material = "straw"
[[interaction]]
materials = ["straw", "straw"]
restitution = 0.437
static_friction = 0.579
rolling_friction = 0.00192
[contact.default]
normal = {{ model = "hertz" }}
damping = {{ model = "restitution" }}
tangential = {{ model = "mindlin" }}
rolling = {{ model = "epsd2" }}
[[particles]]
kind = "lattice"
type = "floor"
radius = 0.00095
origin = [{fo}, {fo}, 0.0]
spacing = {fsp}
counts = [{nf}, {nf}, 1]
frozen = true
[[particles]]
kind = "lattice"
type = "straw"
radius = 0.00095
origin = [{xl}, {xl}, {zl}]
spacing = {sp}
counts = [{nx}, {nx}, {nz}]
jitter = 0.00005
seed = 15485863
"#,
        lo = -half,
        hi = half,
        height = height,
        dt = dt,
        nf = ((2.0 * half) / 0.0019).floor() as u32,
        fsp = 2.0 * half / ((2.0 * half) / 0.0019).floor(),
        fo = -half + 0.5 * (2.0 * half / ((2.0 * half) / 0.0019).floor()),
        xl = -(nx as f64 - 1.0) * sp / 2.0,
        zl = sp,
        sp = sp,
        nx = nx,
        nz = nz,
    );
    Scene::from_toml(&text).expect("the bed scene is valid")
}

/// Copies of a settled periodic bed side by side: `tiles` x `tiles` copies of the
/// particles of `sim` (which must have periodic x and y sides), with their velocities,
/// in a box `tiles` times wider. Because the sides are periodic, the copies fit
/// together as one settled bed; contact histories start from zero (see
/// [`tiled_settled_bed`] for a bed that keeps them). 7 x 7 copies of the 20k bed give
/// about a million particles.
pub fn tiled_bed(sim: &crate::Simulation, tiles: u32) -> Scene {
    tiles_of(sim, tiles).0
}

/// [`tiled_bed`] as a simulation on `threads` threads at the time step of `sim`, with
/// the angular velocities and the contact histories of `sim` as well, so that it starts
/// as settled as `sim` (a tiled bed with unloaded springs takes thousands of steps to
/// settle again, and runs slower meanwhile).
pub fn tiled_settled_bed(sim: &crate::Simulation, tiles: u32, threads: usize) -> crate::Simulation {
    let (mut scene, origin) = tiles_of(sim, tiles);
    scene.run.threads = threads;
    scene.run.dt = Some(sim.dt());
    let mut tiled = crate::Simulation::from_scene(&scene, &crate::EffectRegistry::with_core()).expect("a tiled bed is valid");
    for (id, &o) in origin.iter().enumerate() {
        let i = sim.index_of(o).expect("origins are particles of the source");
        if !sim.particles().is_frozen(i) {
            tiled.set_angular_velocity(id as u64, sim.particles().omega[i]).expect("a moving particle of the tiled bed");
        }
    }
    tiled.adopt_contact_history(sim, &origin).expect("same types and laws");
    tiled
}

/// The tiled scene, and the id in `sim` of the particle each tiled particle copies.
fn tiles_of(sim: &crate::Simulation, tiles: u32) -> (Scene, Vec<crate::ParticleId>) {
    use crate::scene::ParticleSource;
    let mut scene = sim.scene().clone();
    let d = *sim.domain();
    let (lx, ly) = (d.length(0), d.length(1));
    scene.domain.hi[0] = d.lo[0] + lx * tiles as f64;
    scene.domain.hi[1] = d.lo[1] + ly * tiles as f64;
    let p = sim.particles();
    let mut sources = Vec::new();
    let mut origin = Vec::new();
    for (t, ty) in scene.particle_types.iter().enumerate() {
        for frozen in [false, true] {
            let (mut positions, mut velocities) = (Vec::new(), Vec::new());
            let mut radius = 0.0;
            for i in 0..p.len() {
                if p.kind[i] as usize != t || p.is_frozen(i) != frozen {
                    continue;
                }
                radius = p.radius[i];
                let mut x = p.pos[i];
                d.wrap(&mut x);
                for a in 0..tiles {
                    for b in 0..tiles {
                        positions.push([x.x + lx * a as f64, x.y + ly * b as f64, x.z]);
                        velocities.push(crate::math::arr3(&p.vel[i]));
                        origin.push(p.id[i]);
                    }
                }
            }
            if !positions.is_empty() {
                sources.push(ParticleSource::List { kind: ty.name.clone(), radius, positions, velocities, frozen });
            }
        }
    }
    scene.particles = sources;
    (scene, origin)
}

/// The settled 20k bed: settles it (30,000 steps at dt = 1e-5 s, as the LIGGGHTS
/// deck) the first time and caches the checkpoint in `cache_dir`; later calls load it.
/// The returned simulation runs at dt = 2e-6 s on `threads` threads.
pub fn settled_bed_cached(cache_dir: &std::path::Path, threads: usize) -> crate::Simulation {
    let registry = crate::EffectRegistry::with_core();
    let mut scene = settled_bed(27, 28, 1e-5);
    scene.run.threads = threads;
    let mut sim = crate::Simulation::from_scene(&scene, &registry).expect("bed scene");
    let cache = cache_dir.join("settled_bed_27x27x28.json");
    if sim.restore_checkpoint(&cache).is_err() {
        eprintln!("settling the 20k bed once (30,000 steps); cached in {}", cache.display());
        sim.run_steps(30_000).expect("the bed settles");
        std::fs::create_dir_all(cache_dir).expect("cache dir");
        sim.save_checkpoint(&cache).expect("cache the settled bed");
    }
    sim.set_dt(2e-6).expect("2e-6 s is below the limit");
    sim
}

/// Times `steps` steps of `sim` in chunks of `chunk` steps and returns seconds per
/// step of the fastest chunk and of the median one. Other jobs share the benchmark
/// machines, so the fastest chunk is the figure they disturb least; the median shows
/// how much they did.
///
/// ```
/// use dem_core::bench_scenes::{settled_bed, time_steps};
/// use dem_core::{EffectRegistry, Simulation};
/// let mut sim = Simulation::from_scene(&settled_bed(3, 2, 1e-5), &EffectRegistry::with_core()).unwrap();
/// let (best, median) = time_steps(&mut sim, 20, 5).unwrap();
/// assert!(best > 0.0 && best <= median && sim.step_count() == 20);
/// ```
pub fn time_steps(sim: &mut crate::Simulation, steps: u64, chunk: u64) -> Result<(f64, f64), crate::RunError> {
    let mut chunks = Vec::new();
    for _ in 0..steps.div_ceil(chunk) {
        let clock = std::time::Instant::now();
        sim.run_steps(chunk)?;
        chunks.push(clock.elapsed().as_secs_f64() / chunk as f64);
    }
    chunks.sort_by(f64::total_cmp);
    Ok((chunks[0], chunks[chunks.len() / 2]))
}

/// An FNV-1a hash of every particle's position, velocity and spin bits, in storage
/// order: equal hashes mean bit-identical trajectories (the benchmarks print it, so
/// that two builds' runs show whether a change kept the bits).
///
/// ```
/// use dem_core::{EffectRegistry, Simulation, bench_scenes::{settled_bed, state_hash}};
/// let build = || Simulation::from_scene(&settled_bed(2, 2, 1e-5), &EffectRegistry::with_core()).unwrap();
/// let (mut a, b) = (build(), build());
/// assert_eq!(state_hash(&a), state_hash(&b));
/// a.run_steps(1).unwrap();
/// assert_ne!(state_hash(&a), state_hash(&b));
/// ```
pub fn state_hash(sim: &crate::Simulation) -> u64 {
    let p = sim.particles();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for k in 0..p.len() {
        for v in [p.pos[k], p.vel[k], p.omega[k]] {
            for c in 0..3 {
                h = (h ^ v[c].to_bits()).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    h
}

/// Whether a benchmark books the contacts' dissipation: unless `DEM_TRACK_DISSIPATION=0`
/// ([`RunSettings::track_dissipation`](crate::scene::RunSettings::track_dissipation)).
///
/// ```
/// let set = std::env::var("DEM_TRACK_DISSIPATION").ok();
/// assert_eq!(dem_core::bench_scenes::dissipation_tracked_from_env(), set.as_deref() != Some("0"));
/// ```
pub fn dissipation_tracked_from_env() -> bool {
    std::env::var("DEM_TRACK_DISSIPATION").map_or(true, |v| v != "0")
}

/// Whether a benchmark takes the contacts' dashpots at predicted velocities: unless
/// `DEM_PREDICT_VELOCITIES=0`
/// ([`RunSettings::predict_velocities`](crate::scene::RunSettings::predict_velocities)).
///
/// ```
/// let set = std::env::var("DEM_PREDICT_VELOCITIES").ok();
/// assert_eq!(dem_core::bench_scenes::velocities_predicted_from_env(), set.as_deref() != Some("0"));
/// ```
pub fn velocities_predicted_from_env() -> bool {
    std::env::var("DEM_PREDICT_VELOCITIES").map_or(true, |v| v != "0")
}

/// The machine a benchmark figure was measured on, printed beside every figure: the
/// CPU's model name (from `/proc/cpuinfo` where there is one), the logical cores this
/// process may use, and the instruction set the contact kernel runs on (AVX-512, AVX2
/// or portable: picked at run time, capped by `DEM_SIMD`).
///
/// ```
/// let host = dem_core::bench_scenes::host();
/// assert!(host.contains("logical cores") && host.contains("kernel"));
/// ```
pub fn host() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    // The first processor's value of a field (virtual machines often name no model, so
    // the family, model number and cache size are kept beside the name).
    let field = |name: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let mut cpu = field("model name").unwrap_or_else(|| std::env::consts::ARCH.to_string());
    if let (Some(family), Some(model)) = (field("cpu family"), field("model")) {
        cpu += &format!(" (family {family} model {model}");
        if let Some(cache) = field("cache size") {
            cpu += &format!(", cache {cache}");
        }
        cpu += ")";
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    #[cfg(target_arch = "x86_64")]
    let kernel = match crate::contact::batch::simd_level() {
        crate::contact::batch::SimdLevel::Avx512 => "AVX-512",
        crate::contact::batch::SimdLevel::Avx2 => "AVX2",
        crate::contact::batch::SimdLevel::Portable => "portable",
    };
    #[cfg(not(target_arch = "x86_64"))]
    let kernel = "portable";
    format!("{cpu}, {cores} logical cores, kernel {kernel}")
}
