//! `straw diagnose --shard k/n` as separate processes, each writing its share of the runs
//! into its own cache, `straw merge` collecting them, and the diagnosis of the merged
//! cache (which runs nothing) equal to the one of a single process. Tiny: the study's
//! mean angle, two seeds, one candidate (4 runs of `scenes/pile-tiny.toml`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn straw(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_straw")).args(args).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "straw {args:?} failed:\n{text}");
    text
}

fn ranking(dir: &Path) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("diagnose.json")).unwrap()).unwrap();
    v["diagnosis"].clone()
}

#[test]
fn shards_merged_give_the_one_process_diagnosis() {
    let root = std::env::temp_dir().join(format!("straw-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = manifest.join("scenes/pile-tiny.toml");
    let meas = manifest.join("data/measurements/pile-study.toml");
    let (scene, meas) = (scene.to_str().unwrap(), meas.to_str().unwrap());
    let p = |s: &str| root.join(s).to_str().unwrap().to_string();
    let common = ["diagnose", "--scene", scene, "--measurements", meas, "--candidates", "restitution", "--seeds", "1,2", "--jobs", "2"];
    let with =
        |extra: &[&str]| -> Vec<String> { common.iter().map(|s| s.to_string()).chain(extra.iter().map(|s| s.to_string())).collect() };
    let run = |a: Vec<String>| straw(&a.iter().map(String::as_str).collect::<Vec<_>>());

    let one = run(with(&["--cache", &p("one"), "--out", &p("out-one")]));
    assert!(one.contains("4 run now"), "{one}");
    let s1 = run(with(&["--cache", &p("shard1"), "--out", &p("out-s1"), "--shard", "1/2"]));
    assert!(s1.contains("shard finished: 2 run(s) now"), "{s1}");
    let s2 = run(with(&["--cache", &p("shard2"), "--out", &p("out-s2"), "--shard", "2/2"]));
    assert!(s2.contains("shard finished: 2 run(s) now"), "{s2}");
    let merged = straw(&["merge", "--cache", &p("merged"), "--from", &p("shard1"), "--from", &p("shard2")]);
    assert!(merged.contains("2 copied"), "{merged}");
    let again = run(with(&["--cache", &p("merged"), "--out", &p("out-merged")]));
    assert!(again.contains("0 run now, 4 read from the cache"), "{again}");
    assert_eq!(ranking(&root.join("out-one")), ranking(&root.join("out-merged")));
    let _ = std::fs::remove_dir_all(&root);
}
