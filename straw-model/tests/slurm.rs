//! `straw diagnose --emit-slurm` through a real single-node Slurm (ignored: it needs
//! Debian's `slurm-wlm` and root, and starts its own `slurmctld` and `slurmd`):
//!
//! ```text
//! apt-get install -y slurm-wlm
//! cargo test -p straw-model --test slurm -- --ignored --nocapture
//! ```
//!
//! The test writes a `slurm.conf` for this host alone in a temporary directory
//! (`AuthType=auth/none`, `CredType=cred/none`: no munge; `proctrack/linuxproc`,
//! `task/none`: no cgroups), starts both daemons on their own ports, submits the emitted
//! job array (three tasks over the six runs of a tiny diagnosis: two seeds, two
//! candidates on `scenes/pile-tiny.toml`) and the final job after it, and checks the
//! final job's diagnosis equals the one of a single process. Where Slurm is not
//! installed or does not start, it prints why and returns.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The daemons of a test cluster, stopped (by their pid files) when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for pid in ["slurmd.pid", "slurmctld.pid"] {
            if let Ok(p) = std::fs::read_to_string(self.dir.join(pid)) {
                let _ = Command::new("kill").arg(p.trim()).status();
            }
        }
    }
}

fn have(tool: &str) -> bool {
    Command::new("sh").arg("-c").arg(format!("command -v {tool}")).output().is_ok_and(|o| o.status.success())
}

fn text(out: &std::process::Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// A single-node cluster on this host, or why not.
fn start(dir: &Path) -> Result<Cluster, String> {
    for tool in ["sbatch", "squeue", "sinfo", "slurmctld", "slurmd"] {
        if !have(tool) {
            return Err(format!("`{tool}` not found (install Debian's slurm-wlm)"));
        }
    }
    let uid = Command::new("id").arg("-u").output().map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string()).unwrap_or_default();
    if uid != "0" {
        return Err("slurmd must run as root here (it starts the jobs' processes); run the test as root".into());
    }
    let host =
        Command::new("hostname").arg("-s").output().map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string()).unwrap_or_default();
    if host.is_empty() {
        return Err("no host name".into());
    }
    let port = 20000 + 2 * (std::process::id() % 10000);
    std::fs::create_dir_all(dir.join("state")).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(dir.join("spool")).map_err(|e| e.to_string())?;
    let d = dir.display();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let conf = format!(
        "ClusterName=strawtest\nSlurmctldHost={host}(127.0.0.1)\nAuthType=auth/none\nCredType=cred/none\nSlurmUser=root\nSlurmdUser=root\n\
         StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldPort={port}\nSlurmdPort={}\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\nSchedulerType=sched/builtin\nSelectType=select/cons_tres\n\
         SelectTypeParameters=CR_CPU\nReturnToService=2\nMpiDefault=none\nSlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
         NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\nPartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
        port + 1
    );
    let path = dir.join("slurm.conf");
    std::fs::write(&path, conf).map_err(|e| e.to_string())?;
    let cluster = Cluster { dir: dir.to_path_buf(), conf: path.clone() };
    for (daemon, args) in [("slurmctld", vec!["-c"]), ("slurmd", vec![])] {
        let out = Command::new(daemon).args(&args).env("SLURM_CONF", &path).output().map_err(|e| format!("{daemon}: {e}"))?;
        if !out.status.success() {
            return Err(format!("{daemon} did not start: {}", text(&out)));
        }
    }
    let started = Instant::now();
    loop {
        let out = Command::new("sinfo").args(["-h", "-o", "%T"]).env("SLURM_CONF", &path).output().map_err(|e| e.to_string())?;
        let state = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if state == "idle" {
            return Ok(cluster);
        }
        if started.elapsed() > Duration::from_secs(30) {
            let log = std::fs::read_to_string(dir.join("slurmd.log")).unwrap_or_default();
            return Err(format!("the node is `{state}` after 30 s, not idle; slurmd.log:\n{log}"));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn straw(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_straw")).args(args).output().unwrap();
    assert!(out.status.success(), "straw {args:?} failed:\n{}", text(&out));
    text(&out)
}

fn diagnosis(dir: &Path) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("diagnose.json")).unwrap()).unwrap();
    v["diagnosis"].clone()
}

#[test]
#[ignore = "needs Slurm (apt-get install -y slurm-wlm) and root; starts a single-node slurmctld and slurmd"]
fn the_emitted_job_array_through_slurm_gives_the_one_process_diagnosis() {
    let root = std::env::temp_dir().join(format!("straw-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let cluster = match start(&root.join("cluster")) {
        Ok(c) => c,
        Err(why) => {
            eprintln!("skipped: Slurm cannot start here: {why}");
            return;
        }
    };
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = manifest.join("scenes/pile-tiny.toml");
    let meas = manifest.join("data/measurements/pile-study.toml");
    let p = |s: &str| root.join(s).to_str().unwrap().to_string();
    let common: Vec<String> =
        ["diagnose", "--scene", scene.to_str().unwrap(), "--measurements", meas.to_str().unwrap(), "--candidates", "restitution,friction"]
            .iter()
            .chain(&["--seeds", "1,2", "--jobs", "1"])
            .map(|s| s.to_string())
            .collect();
    let with = |extra: &[&str]| -> Vec<String> { common.iter().cloned().chain(extra.iter().map(|s| s.to_string())).collect() };
    let run = |a: Vec<String>| straw(&a.iter().map(String::as_str).collect::<Vec<_>>());

    let emitted =
        run(with(&["--cache", &p("cache"), "--out", &p("out-slurm"), "--emit-slurm", &p("jobs/diagnose.sbatch"), "--slurm-tasks", "3"]));
    eprintln!("{emitted}");
    let submit = emitted.lines().find_map(|l| l.strip_prefix("submit: ")).expect("the submit command").to_string();
    assert!(!root.join("cache").exists(), "--emit-slurm ran something");
    let out = Command::new("bash").arg("-c").arg(&submit).current_dir(&root).env("SLURM_CONF", &cluster.conf).output().unwrap();
    assert!(out.status.success(), "{submit}: {}", text(&out));

    let started = Instant::now();
    while !root.join("out-slurm/diagnose.json").exists() {
        assert!(started.elapsed() < Duration::from_secs(900), "the final job wrote no diagnosis in 15 minutes; logs in {}", root.display());
        std::thread::sleep(Duration::from_secs(1));
    }
    // The final job writes report.md then diagnose.json (atomic); wait for the queue to empty.
    while Command::new("squeue").args(["-h"]).env("SLURM_CONF", &cluster.conf).output().is_ok_and(|o| !o.stdout.is_empty()) {
        std::thread::sleep(Duration::from_millis(500));
    }
    let logs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "out"))
        .collect();
    assert_eq!(logs.len(), 4, "three task logs and the final one: {logs:?}");
    let final_log = logs.iter().find(|l| l.to_string_lossy().contains("final")).unwrap();
    let final_text = std::fs::read_to_string(final_log).unwrap();
    assert!(final_text.contains("0 run now, 6 read from the cache"), "{final_text}");
    for l in logs.iter().filter(|l| !l.to_string_lossy().contains("final")) {
        let t = std::fs::read_to_string(l).unwrap();
        assert!(t.contains("shard finished: 2 run(s) now"), "{}:\n{t}", l.display());
    }

    let one = run(with(&["--cache", &p("one"), "--out", &p("out-one")]));
    assert!(one.contains("6 run now"), "{one}");
    assert_eq!(diagnosis(&root.join("out-one")), diagnosis(&root.join("out-slurm")));
    eprintln!("the Slurm job array's diagnosis equals the one-process diagnosis:\n{final_text}");
    drop(cluster);
    let _ = std::fs::remove_dir_all(&root);
}
