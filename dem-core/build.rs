//! Records the git revision the crate is built from (empty outside a checkout), for
//! `dem_core::model::code_version`: a run cache must not trust results of other code.

use std::path::Path;
use std::process::Command;

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let rev = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(&dir)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=DEM_GIT_REVISION={rev}");
    // Rebuild when HEAD moves (a commit, a checkout).
    let git = Path::new(&dir).join("../.git");
    if git.is_dir() {
        println!("cargo:rerun-if-changed={}", git.join("HEAD").display());
        if let Ok(head) = std::fs::read_to_string(git.join("HEAD"))
            && let Some(r) = head.strip_prefix("ref: ")
        {
            let r = git.join(r.trim());
            // A packed ref has no file of its own: watch the pack instead.
            let watched = if r.exists() { r } else { git.join("packed-refs") };
            println!("cargo:rerun-if-changed={}", watched.display());
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
