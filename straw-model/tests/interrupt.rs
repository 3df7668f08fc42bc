//! A clean Ctrl-C: `straw run` stopped by SIGINT, resumed, stopped again by SIGTERM and
//! resumed to the end gives the same frames, `.pvd`, stage checkpoints and records, byte
//! for byte, as the same run never stopped; each stop exits with 128 + the signal and
//! says how to resume.

#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// 400 beads poured into a box on a floor plate and left to settle: two stages, frames,
/// periodic checkpoints and a record, all that a resume must carry on exactly.
const SCENE: &str = r#"
seed = 7
gravity = [0.0, 0.0, -9.81]

[domain]
lo = [-0.02, -0.02, -0.002]
hi = [0.02, 0.02, 0.06]

[run]
dt = 5e-6
threads = 1

[output]
every = 1000
checkpoint_every = 500

[[material]]
name = "glass"
shear_modulus = 2e7
poisson = 0.25
density = 2500.0

[[particle_type]]
name = "bead"
material = "glass"

[[interaction]]
materials = ["glass", "glass"]
restitution = 0.5
static_friction = 0.5

[[particles]]
kind = "region"
type = "bead"
count = 400
radius = [0.0009, 0.0011]
region = { box = { lo = [-0.01, -0.01, 0.001], hi = [0.01, 0.01, 0.03] } }

[[wall]]
name = "floor"
material = "glass"
shape = { plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] } }

[[stage]]
name = "pour"
steps = 9000

[[stage]]
name = "settle"
steps = 5000

[[record]]
name = "energy"
every = 250
quantities = ["kinetic_energy"]
"#;

fn straw() -> Command {
    Command::new(env!("CARGO_BIN_EXE_straw"))
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("interrupt").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(model: &Path, out: &Path, resume: bool) -> Output {
    let mut c = straw();
    c.arg("run").arg(model).arg("--out").arg(out);
    if resume {
        c.arg("--resume");
    }
    c.output().expect("straw runs")
}

/// The step the runner state beside `checkpoint.ckpt` holds, once it is there.
fn checkpoint_step(out: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(out.join("checkpoint.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("step")?.as_u64()
}

/// Starts `straw run` into `out`, waits until it has written a checkpoint past `after`,
/// sends `signal` and waits for it to end; returns its output.
fn interrupt(model: &Path, out: &Path, resume: bool, after: u64, signal: &str) -> Output {
    let mut c = straw();
    c.arg("run").arg(model).arg("--out").arg(out).stdout(Stdio::piped()).stderr(Stdio::piped());
    if resume {
        c.arg("--resume");
    }
    let child = c.spawn().expect("straw starts");
    let started = Instant::now();
    while checkpoint_step(out).is_none_or(|s| s <= after) {
        assert!(started.elapsed() < Duration::from_secs(300), "no checkpoint past step {after} within 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Command::new("kill").arg(format!("-{signal}")).arg(child.id().to_string()).status().expect("kill runs");
    assert!(sent.success(), "kill -{signal} failed");
    child.wait_with_output().expect("straw ends")
}

/// Every file of `dir` (relative name, bytes), but the report and the periodic checkpoint,
/// which say when and how fast the run went and where the last call stopped.
fn results(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .filter(|(n, _)| !matches!(n.as_str(), "report.md" | "checkpoint.ckpt" | "checkpoint.json") && !n.starts_with('.'))
        .collect();
    files.sort();
    files
}

fn stderr_of(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn sigint_and_sigterm_stop_at_a_checkpoint_and_the_resumed_run_ends_byte_identical() {
    let base = fresh_dir("scene");
    let model = base.join("beads.toml");
    std::fs::write(&model, SCENE).unwrap();

    let straight = fresh_dir("straight");
    let o = run(&model, &straight, false);
    assert!(o.status.success(), "the straight run failed: {}", stderr_of(&o));

    let stopped = fresh_dir("stopped");
    let first = interrupt(&model, &stopped, false, 0, "INT");
    let err = stderr_of(&first);
    assert_eq!(first.status.code(), Some(130), "SIGINT gives 130; stderr:\n{err}");
    assert!(err.contains("interrupted (SIGINT) at step"), "{err}");
    assert!(err.contains("resume with:") && err.trim_end().ends_with("--resume"), "{err}");
    let at_int = checkpoint_step(&stopped).expect("the interrupted run left a checkpoint");
    assert!(err.contains(&format!("at step {at_int} ")), "the message names the checkpoint's step {at_int}:\n{err}");
    assert!(at_int < 14_000, "stopped before the end (step {at_int})");
    // The .pvd lists only frames that exist.
    let pvd = std::fs::read_to_string(stopped.join("frame.pvd")).unwrap();
    assert!(pvd.trim_end().ends_with("</VTKFile>"), "{pvd}");
    for file in pvd.split("file=\"").skip(1).map(|s| s.split('"').next().unwrap()) {
        assert!(stopped.join(file).exists(), "{file} listed but missing");
    }

    let second = interrupt(&model, &stopped, true, at_int, "TERM");
    let err = stderr_of(&second);
    assert_eq!(second.status.code(), Some(143), "SIGTERM gives 143; stderr:\n{err}");
    assert!(err.contains("interrupted (SIGTERM) at step"), "{err}");
    let at_term = checkpoint_step(&stopped).unwrap();
    assert!(at_term > at_int && at_term < 14_000, "the resumed run went on from {at_int} and stopped at {at_term}");

    let last = run(&model, &stopped, true);
    assert!(last.status.success(), "the last resume failed: {}", stderr_of(&last));

    let (a, b) = (results(&straight), results(&stopped));
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the same files");
    assert!(a.iter().any(|(n, _)| n == "after-settle.ckpt") && a.iter().any(|(n, _)| n == "energy.csv"));
    assert!(a.iter().filter(|(n, _)| n.ends_with(".vtu")).count() >= 14, "frames every 1000 steps");
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs between the straight and the twice-interrupted run");
    }
    // The last resume's report covers the whole run: its step count and energy drift
    // are the straight run's.
    let report = |dir: &Path| std::fs::read_to_string(dir.join("report.md")).unwrap();
    let (ra, rb) = (report(&straight), report(&stopped));
    let line = |r: &str, start: &str| {
        r.lines().find(|l| l.starts_with(start)).map(str::to_string).unwrap_or_else(|| panic!("no `{start}` in:\n{r}"))
    };
    assert_eq!(line(&ra, "| steps (whole run) |"), line(&rb, "| steps (whole run) |"));
    assert!(line(&rb, "| steps (this call, a resume) |") != line(&ra, "| steps (this call) |").replace("this call", "this call, a resume"));
    let drift =
        |r: &str| r.split("changed by ").nth(1).and_then(|t| t.split(' ').next()).map(str::to_string).unwrap_or_else(|| panic!("{r}"));
    assert_eq!(drift(&ra), drift(&rb), "the energy drift of the resumed run's report is not the whole run's");
}
