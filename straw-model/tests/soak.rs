//! Long runs and interrupted runs (issue 18).
//!
//! - `straw run`, `straw pile` and `straw crush`, each killed (SIGKILL) after its first
//!   checkpoint and started again with `--resume`, end with every file byte-identical
//!   to a run that was never stopped (the default run, about 30 s in all).
//! - The soak test (`--ignored`): a settled bed for one million steps keeps its energy
//!   budget balanced and loses no particle, and a kill at a random moment followed by
//!   `--resume` ends byte-identical to the uninterrupted run:
//!   `cargo test --release -p straw-model --test soak -- --ignored --nocapture`.

use dem_core::model::{Experiment, Model};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("straw-soak-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A bed of `n` x `n` x `layers` straw spheres dropped on a frozen layer in a box
/// periodic in x and y: a `fall` stage of `fall` steps, then `rest` of `rest` steps;
/// frames every `every` steps and a checkpoint every `checkpoint` steps.
fn bed(n: u32, layers: u32, fall: u64, rest: u64, every: u64, checkpoint: u64) -> String {
    let (r, s) = (0.001, 0.00205);
    let half = 0.5 * n as f64 * s;
    format!(
        r#"seed = 3
gravity = [0.0, 0.0, -9.81]

[domain]
lo = [{lo}, {lo}, -0.002]
hi = [{half}, {half}, {top}]
periodic = [true, true, false]

[run]
dt = 2e-6

[output]
every = {every}
checkpoint_every = {checkpoint}
prefix = "bed"

[[material]]
name = "straw"
shear_modulus = 3.447e6
poisson = 0.27
density = 1647.0

[[particle_type]]
name = "floor"
material = "straw"

[[particle_type]]
name = "straw"
material = "straw"

[[interaction]]
materials = ["straw", "straw"]
restitution = 0.437
static_friction = 0.579
rolling_friction = 0.05

[contact.default]
normal = {{ model = "hertz" }}
damping = {{ model = "restitution" }}
tangential = {{ model = "mindlin" }}
rolling = {{ model = "epsd2" }}

[[particles]]
kind = "lattice"
type = "floor"
radius = {r}
origin = [{o}, {o}, 0.0]
spacing = {s}
counts = [{n}, {n}, 1]
frozen = true

[[particles]]
kind = "lattice"
type = "straw"
radius = {r}
origin = [{o2}, {o2}, 0.0025]
spacing = {s}
counts = [{n}, {n}, {layers}]
jitter = 0.00002

[[stage]]
name = "fall"
steps = {fall}

[[stage]]
name = "rest"
steps = {rest}
"#,
        lo = -half,
        top = 0.004 + layers as f64 * 0.0025,
        o = -half + 0.5 * s,
        o2 = -half + 0.5 * s + 0.0005,
    )
}

/// Every file under `dir` (relative path -> bytes), the run report (wall times) left out.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                if rel != "report.md" {
                    out.insert(rel, std::fs::read(&p).unwrap());
                }
            }
        }
    }
    out
}

/// `straw ARGS --out OUT --threads 1 [--resume]`.
fn straw(args: &[&str], out: &Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_straw"));
    c.args(args).args(["--out", out.to_str().unwrap(), "--threads", "1"]);
    if resume {
        c.arg("--resume");
    }
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

fn run_to_end(mut c: Command) {
    let out = c.output().unwrap();
    assert!(out.status.success(), "straw failed ({:?}): {}", out.status, String::from_utf8_lossy(&out.stderr));
}

/// Runs `straw ARGS` straight through into `dir/straight`, and again into
/// `dir/killed`, killed with SIGKILL `delay` after its first checkpoint appeared and
/// resumed with `--resume`; the two output trees must be byte-identical (the report,
/// with its wall times, aside) and hold every file of `expect`. Returns the line where
/// the resumed run says the step it started from.
fn kill_and_resume(args: &[&str], dir: &Path, delay: Duration, expect: &[&str]) -> String {
    let (straight, killed) = (dir.join("straight"), dir.join("killed"));
    let t = Instant::now();
    run_to_end(straw(args, &straight, false));
    let full = t.elapsed();
    let mut child = straw(args, &killed, false).spawn().unwrap();
    let checkpoint = killed.join("checkpoint.ckpt");
    let t = Instant::now();
    while !checkpoint.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first checkpoint");
        assert!(t.elapsed() < Duration::from_secs(600), "no checkpoint after 10 minutes");
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(delay);
    let finished_first = child.try_wait().unwrap().is_some();
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(
        !finished_first,
        "the run finished before it was killed ({:?} after its first checkpoint; the whole run takes {full:?})",
        delay
    );
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), Some(9), "killed by SIGKILL: {status:?}");
    }
    let resumed = straw(args, &killed, true).stdout(Stdio::piped()).output().unwrap();
    let stdout = String::from_utf8_lossy(&resumed.stdout).into_owned();
    assert!(resumed.status.success(), "the resumed run failed: {}\n{}", stdout, String::from_utf8_lossy(&resumed.stderr));
    let from = stdout.lines().find(|l| l.starts_with("resumed from")).expect("the resumed run says where it started").to_string();
    let (a, b) = (files(&straight), files(&killed));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "the two runs wrote different files");
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs between the straight and the killed-and-resumed run ({from})");
    }
    assert!(a.keys().any(|k| k.ends_with(".vtu")), "no frame written: {:?}", a.keys());
    for name in expect {
        assert!(a.contains_key(*name), "{name} not written: {:?}", a.keys());
    }
    assert!(!from.contains("at step 0"), "{from}");
    from
}

/// `straw run DOC`.
fn run_args(doc: &Path) -> [&str; 2] {
    ["run", doc.to_str().unwrap()]
}

#[test]
fn straw_run_killed_after_its_first_checkpoint_resumes_byte_identically() {
    let dir = scratch("kill");
    let doc = dir.join("bed.toml");
    // 50 free spheres over 25 frozen ones, 30,000 steps in two stages (about 2 s on a
    // quiet core): a checkpoint every 1,000 steps, frames every 5,000.
    std::fs::write(&doc, bed(5, 2, 15_000, 15_000, 5_000, 1_000)).unwrap();
    kill_and_resume(&run_args(&doc), &dir, Duration::from_millis(0), &["after-rest.ckpt"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A shipped scene, by its path under straw-model/.
fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name).display().to_string()
}

#[test]
fn straw_pile_killed_after_its_first_checkpoint_resumes_byte_identically() {
    let dir = scratch("kill-pile");
    // The small pile (1,000 grains, 10-12 s of one core): its fill comes to rest at
    // step 12,300, so the first checkpoint (13,000) and the kill fall in the lift, with
    // the tube moving; frames every 10,000 steps.
    let scene = shipped("scenes/pile-small.toml");
    let args = ["pile", "--scene", &scene, "--set", "output.checkpoint_every=13000", "--set", "output.every=10000"];
    kill_and_resume(&args, &dir, Duration::from_millis(0), &["pile.csv", "stacking_angle.csv", "after-lift.ckpt"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn straw_crush_killed_after_its_first_checkpoint_resumes_byte_identically() {
    let dir = scratch("kill-crush");
    // Four axial layers of the shipped section crushed by 1.2 mm: a checkpoint every
    // 500 steps.
    let args =
        ["crush", "--set", "stem.axial_layers=4", "--set", "stage.crush.until.0.above=0.0012", "--set", "output.checkpoint_every=500"];
    kill_and_resume(&args, &dir, Duration::from_millis(0), &["crush.csv", "load-displacement.csv", "breaks.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Run length of the soak's bed stage.
const SOAK_STEPS: u64 = 1_000_000;

#[test]
#[ignore = "soak: minutes in release; cargo test --release -p straw-model --test soak -- --ignored --nocapture"]
fn soak_a_settled_bed_for_a_million_steps() {
    let dir = scratch("soak");
    let doc = dir.join("bed.toml");
    // 288 free spheres over 144 frozen ones: settle for 100,000 steps (0.2 s), then
    // one million steps at rest.
    std::fs::write(&doc, bed(12, 2, 100_000, SOAK_STEPS, 100_000, 50_000)).unwrap();
    let model = Model::from_file(&doc, &straw_model::registry()).unwrap();
    let mut exp = Experiment::new(model).unwrap();
    let n0 = exp.simulation().particles().len();
    let t = Instant::now();
    exp.simulation_mut().run_steps(100_000).unwrap();
    let sim = exp.simulation_mut();
    let e0 = sim.energy();
    // The energy scale: lifting every free sphere by one radius.
    let scale: f64 = {
        let p = sim.particles();
        (0..p.len()).filter(|&i| p.inv_mass[i] > 0.0).map(|i| p.mass[i] * 9.81 * p.radius[i]).sum()
    };
    let mut worst: f64 = 0.0;
    for _ in 0..SOAK_STEPS / 10_000 {
        sim.run_steps(10_000).unwrap();
        worst = worst.max((sim.energy().total() - e0.total()).abs() / scale);
    }
    let e1 = sim.energy();
    println!(
        "soak: {n0} particles, {} steps in {:.1} s; energy total drifted by at most {worst:.3e} of m g r (kinetic at the end {:.3e} J, dissipated in the soak {:.3e} J)",
        SOAK_STEPS + 100_000,
        t.elapsed().as_secs_f64(),
        e1.kinetic(),
        (e1.dissipated_damping + e1.dissipated_friction) - (e0.dissipated_damping + e0.dissipated_friction)
    );
    assert_eq!(sim.particles().len(), n0, "no particle lost");
    assert_eq!(e1.removed, 0.0, "nothing removed");
    assert!(worst < 1e-3, "energy budget out of balance by {worst:e} of m g r");
    // The kill: at a random moment of the run (after its first checkpoint).
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos() as u64;
    let per_step = t.elapsed().as_secs_f64() / (SOAK_STEPS + 100_000) as f64;
    let delay = Duration::from_secs_f64(per_step * (nanos % SOAK_STEPS) as f64);
    println!("soak: killing {delay:?} after the first checkpoint");
    let from = kill_and_resume(&run_args(&doc), &dir, delay, &["after-rest.ckpt"]);
    println!("soak: {from}; every file byte-identical to the uninterrupted run");
    let _ = std::fs::remove_dir_all(&dir);
}
