//! `straw angle` on a pile from outside the workspace: a particle CSV of a 30 degree
//! cone of touching 1 mm spheres, the kind of file another DEM code exports.

use std::process::Command;

#[test]
fn straw_angle_reads_a_csv_pile_and_prints_its_mean() {
    let dir = std::env::temp_dir().join(format!("straw-angle-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Spheres of radius 1 mm tangent under a cone of 30 degrees (apex 40 mm high).
    let (r, h, tan) = (0.001f64, 0.04f64, 30f64.to_radians().tan());
    let mut csv = String::from("id,x,y,z,radius\n");
    let mut id = 0;
    for ray in 0..120 {
        let phi = (3.0 * ray as f64).to_radians();
        for k in 0..40 {
            let s = 0.002 * k as f64;
            let z = h - s * tan - r / 30f64.to_radians().cos();
            if z > r {
                csv.push_str(&format!("{id},{},{},{z},{r}\n", s * phi.cos(), s * phi.sin()));
                id += 1;
            }
        }
    }
    let file = dir.join("cone.csv");
    std::fs::write(&file, csv).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_straw"))
        .args(["angle", "--particles", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--axis", "0,0"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let mean: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("mean: ").and_then(|v| v.strip_suffix(" deg")))
        .expect("a line `mean: X deg`")
        .parse()
        .unwrap();
    assert!((mean - 30.0).abs() < 0.5, "mean {mean}");
    assert!(dir.join("out/stacking_angle.csv").exists() && dir.join("out/stacking_slices.svg").exists());
    // A bad file is an error naming it, not a panic.
    std::fs::write(dir.join("bad.csv"), "id,x,y\n0,1,2\n").unwrap();
    let bad =
        Command::new(env!("CARGO_BIN_EXE_straw")).args(["angle", "--particles", dir.join("bad.csv").to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("bad.csv"), "{}", String::from_utf8_lossy(&bad.stderr));
}
