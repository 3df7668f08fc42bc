//! The pseudostem generator and `straw build`: counts against the layer table's
//! analytic counts, bond types against the table, the exported files read back, the
//! model document, the radial bond scale and errors that name the key.
//!
//! The full stem (400 axial layers) runs only on request:
//!
//! ```text
//! cargo test --release -p straw-model --test stem -- --ignored
//! ```

use dem_core::EffectRegistry;
use dem_core::model::ModelRegistry;
use dem_core::output::{Cells, FieldData, read_vtu};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use straw_model::stem::{BondRecord, Stem, StemSpec, bond_records};

/// A fresh scratch directory, removed when the test passes.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("straw_stem_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

fn preset(name: &str) -> Stem {
    Stem::generate(&StemSpec::banana().unwrap().preset(name).unwrap()).unwrap()
}

/// Builds the simulation and bonds and checks every count against the analytic one.
fn check_counts(stem: &Stem) -> (dem_core::Simulation, dem_bonds::BondSet) {
    let counts = stem.analytic_counts();
    assert_eq!(stem.particles_per_type(), counts.particles, "particles per type");
    let sim = stem.simulation(&EffectRegistry::with_core()).unwrap();
    assert_eq!(sim.particles().len(), stem.particles.len());
    let bonds = stem.bonds(&sim).unwrap();
    let s = bonds.summary();
    assert_eq!(s.per_type.len(), 57, "all 57 table types are listed");
    for ((name, n), want) in s.per_type.iter().zip(&counts.bonds) {
        assert_eq!(n, want, "bonds of type {name}");
    }
    assert_eq!(s.unbonded_pairs, counts.unbonded_pairs, "neighbour pairs without a bond type");
    let mut group_want: HashMap<String, usize> = HashMap::new();
    for (t, n) in stem.table.types().iter().zip(&counts.bonds) {
        *group_want.entry(stem.table.groups()[t.group as usize].clone()).or_default() += n;
    }
    for (g, n) in &s.per_group {
        assert_eq!(*n, group_want[g], "bonds of group {g}");
    }
    (sim, bonds)
}

#[test]
fn section_20_counts_equal_the_analytic_counts() {
    let stem = preset("section-20");
    let (sim, bonds) = check_counts(&stem);
    // Every group is present, and the scene's ids are the generator's.
    assert!(bonds.summary().per_group.iter().all(|(_, n)| *n > 0));
    let p = sim.particles();
    for i in 0..p.len() {
        let q = &stem.particles[p.id[i] as usize];
        assert_eq!([p.pos[i].x, p.pos[i].y, p.pos[i].z], q.pos, "particle {}", p.id[i]);
        assert_eq!(p.kind[i], q.kind);
    }
}

#[test]
fn section_40_and_a_partial_period_count_as_the_analytic_counts() {
    check_counts(&preset("section-40"));
    let odd = StemSpec::banana().unwrap().with_axial_layers(7).unwrap();
    check_counts(&Stem::generate(&odd).unwrap());
}

#[test]
fn every_bond_has_the_table_type_of_its_particle_types() {
    let stem = preset("section-20");
    let sim = stem.simulation(&EffectRegistry::with_core()).unwrap();
    let bonds = stem.bonds(&sim).unwrap();
    let mut by_pair: HashMap<(String, String), (String, String)> = HashMap::new();
    let groups = stem.table.groups();
    for t in stem.table.types() {
        let (a, b) = t.name.split_once('-').unwrap();
        let v = (t.name.clone(), groups[t.group as usize].clone());
        by_pair.insert((a.into(), b.into()), v.clone());
        by_pair.insert((b.into(), a.into()), v);
    }
    let names = &stem.spec.types.names;
    for b in bond_records(&bonds) {
        let ta = &names[stem.particles[b.id_i as usize].kind as usize];
        let tb = &names[stem.particles[b.id_j as usize].kind as usize];
        let (kind, group) = &by_pair[&(ta.clone(), tb.clone())];
        assert_eq!((&b.kind, &b.group), (kind, group), "bond {}-{} of types {ta}, {tb}", b.id_i, b.id_j);
        let entry = stem.table.types().into_iter().find(|t| &t.name == kind).unwrap();
        assert_eq!(b.params, entry.params, "radial scale off: the table's parameters");
    }
}

fn parse<T: std::str::FromStr>(s: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    s.trim().parse().unwrap_or_else(|e| panic!("cannot parse {s:?}: {e:?}"))
}

/// `particles.csv` rows: (id, type, position, radius, density).
fn read_particles_csv(path: &Path) -> Vec<(u64, String, [f64; 3], f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("id,type,x,y,z,radius,density"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 7, "{l}");
            (parse(f[0]), f[1].to_string(), [parse(f[2]), parse(f[3]), parse(f[4])], parse(f[5]), parse(f[6]))
        })
        .collect()
}

/// `bonds.csv` rows.
fn read_bonds_csv(path: &Path) -> Vec<(u64, u64, String, String, [f64; 5])> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("id_i,id_j,group,type,radius,sn,st,sigma_c,tau_c"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 9, "{l}");
            (parse(f[0]), parse(f[1]), f[2].into(), f[3].into(), [parse(f[4]), parse(f[5]), parse(f[6]), parse(f[7]), parse(f[8])])
        })
        .collect()
}

/// What a LAMMPS data file holds: header counts, masses, atoms, bonds.
#[derive(Default)]
struct LammpsData {
    header: HashMap<String, usize>,
    masses: Vec<(usize, f64)>,
    /// (id, type, x, y, z, diameter, density, molecule)
    atoms: Vec<(u64, usize, [f64; 3], f64, f64, u64)>,
    /// (id, type, atom1, atom2)
    bonds: Vec<(u64, usize, u64, u64)>,
}

/// A small reader of the sections `straw build` writes (the read_data rules: a header,
/// then sections whose keyword line is followed by a blank line; `#` starts a comment).
fn read_lammps(path: &Path) -> LammpsData {
    let text = std::fs::read_to_string(path).unwrap();
    let mut d = LammpsData::default();
    let mut section = String::from("header");
    for (k, raw) in text.lines().enumerate() {
        if k == 0 {
            continue; // the title line
        }
        let line = raw.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        if ["Masses", "Atoms", "Bonds"].contains(&line) {
            section = line.to_string();
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        match section.as_str() {
            "header" if f.len() == 4 && f[2].ends_with("lo") => {}
            "header" => {
                d.header.insert(f[1..].join(" "), parse(f[0]));
            }
            "Masses" => d.masses.push((parse(f[0]), parse(f[1]))),
            "Atoms" => {
                assert_eq!(f.len(), 8, "hybrid sphere bond: id type x y z diameter density molecule: {line}");
                d.atoms.push((parse(f[0]), parse(f[1]), [parse(f[2]), parse(f[3]), parse(f[4])], parse(f[5]), parse(f[6]), parse(f[7])));
            }
            "Bonds" => d.bonds.push((parse(f[0]), parse(f[1]), parse(f[2]), parse(f[3]))),
            other => panic!("unexpected section {other}"),
        }
    }
    d
}

#[test]
fn straw_build_writes_files_that_read_back_to_the_stem() {
    let dir = scratch("build");
    let out = Command::new(env!("CARGO_BIN_EXE_straw"))
        .args(["build", "--preset", "section-20", "--out"])
        .arg(&dir.0)
        .output()
        .expect("run straw build");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "straw build failed: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    for needle in ["group A:", "group D:", "P16-P17", "bond length [mm]: min", "peak memory", "time:"] {
        assert!(stdout.contains(needle), "the summary lacks {needle:?}:\n{stdout}");
    }

    let stem = preset("section-20");
    let sim = stem.simulation(&EffectRegistry::with_core()).unwrap();
    let set = stem.bonds(&sim).unwrap();
    let bonds: Vec<BondRecord> = bond_records(&set);
    let names = &stem.spec.types.names;
    let r = stem.spec.geometry.particle_radius;

    let particles = read_particles_csv(&dir.0.join("particles.csv"));
    assert_eq!(particles.len(), stem.particles.len());
    for (k, (id, t, pos, radius, rho)) in particles.iter().enumerate() {
        let p = &stem.particles[k];
        assert_eq!((*id, t, *pos, *radius, *rho), (k as u64, &names[p.kind as usize], p.pos, r, stem.density(p.kind)));
    }
    let csv = read_bonds_csv(&dir.0.join("bonds.csv"));
    assert_eq!(csv.len(), bonds.len());
    for (row, b) in csv.iter().zip(&bonds) {
        let q = &b.params;
        assert_eq!(row, &(b.id_i, b.id_j, b.group.clone(), b.kind.clone(), [q.radius, q.sn, q.st, q.sigma_c, q.tau_c]));
    }

    let data = read_lammps(&dir.0.join("stem.data"));
    assert_eq!(data.header["atoms"], stem.particles.len());
    assert_eq!(data.header["atom types"], 18);
    assert_eq!(data.header["bonds"], bonds.len());
    assert_eq!(data.header["bond types"], 57);
    assert_eq!(data.masses.len(), 18);
    assert_eq!(data.atoms.len(), stem.particles.len());
    for (k, (id, t, pos, diameter, rho, mol)) in data.atoms.iter().enumerate() {
        let p = &stem.particles[k];
        assert_eq!((*id, *t, *pos, *diameter, *rho, *mol), (k as u64 + 1, p.kind as usize + 1, p.pos, 2.0 * r, stem.density(p.kind), 1));
    }
    let table_types = stem.table.types();
    assert_eq!(data.bonds.len(), bonds.len());
    for (k, ((id, t, a, b), rec)) in data.bonds.iter().zip(&bonds).enumerate() {
        assert_eq!((*id, *a, *b), (k as u64 + 1, rec.id_i + 1, rec.id_j + 1));
        assert_eq!(table_types[*t - 1].name, rec.kind, "bond type number {t}");
    }

    // VTK: XML UnstructuredGrid files, as the rest of the workspace writes them.
    let pvd = std::fs::read_to_string(dir.0.join("stem.pvd")).unwrap();
    assert!(pvd.contains("type=\"Collection\"") && pvd.contains("stem_particles_000000.vtu") && pvd.contains("stem_bonds_000000.vtu"));
    for part in ["particles", "bonds"] {
        let path = dir.0.join(format!("stem_{part}_000000.vtu"));
        let head = std::fs::read_to_string(&path).unwrap();
        assert!(head.starts_with("<?xml") && head.contains("<VTKFile type=\"UnstructuredGrid\""), "{part}");
    }
    let pf = read_vtu(&dir.0.join("stem_particles_000000.vtu")).unwrap();
    assert_eq!(pf.points, stem.particles.iter().map(|p| p.pos).collect::<Vec<_>>());
    assert_eq!(pf.point_field("type").unwrap().data, FieldData::Ints(stem.particles.iter().map(|p| p.kind as i64 + 1).collect()));
    assert_eq!(pf.point_field("radius").unwrap().data, FieldData::Scalars(vec![r; stem.particles.len()]));
    let bf = read_vtu(&dir.0.join("stem_bonds_000000.vtu")).unwrap();
    assert_eq!(bf.cells, Cells::Lines(bonds.iter().map(|b| [b.id_i as u32, b.id_j as u32]).collect()));
    assert_eq!(bf.cell_field("group").unwrap().data, FieldData::Ints(bonds.iter().map(|b| b.group_index as i64).collect()));
    assert_eq!(bf.cell_field("type").unwrap().data, FieldData::Ints(bonds.iter().map(|b| b.type_number as i64).collect()));

    // The model document beside them reads and builds, with the same bonds.
    let mut registry = ModelRegistry::with_core();
    dem_bonds::register(&mut registry);
    let model = dem_core::model::Model::from_file(&dir.0.join("model.toml"), &registry).unwrap();
    let sim = model.build().unwrap();
    assert_eq!(sim.particles().len(), stem.particles.len());
    assert_eq!(sim.observe("bonds.intact"), Some(bonds.len() as f64));
}

#[test]
fn the_stem_is_a_model_document() {
    let stem = Stem::generate(&StemSpec::banana().unwrap().with_axial_layers(3).unwrap()).unwrap();
    let mut registry = ModelRegistry::with_core();
    dem_bonds::register(&mut registry);
    let model = stem.model(&registry).unwrap();
    assert_eq!(model.scene().particle_types.len(), 18);
    // Three straw materials (one per Table 1 density) and Q235; all pairs interact.
    assert_eq!(model.scene().materials.len(), 4);
    assert_eq!(model.scene().interactions.len(), 6 + 3);
    let sim = model.build().unwrap();
    let direct = stem.bonds(&stem.simulation(&EffectRegistry::with_core()).unwrap()).unwrap();
    assert_eq!(sim.observe("bonds.intact"), Some(direct.len() as f64));
    assert!(model.params().iter().any(|p| p.path == "interaction.straw_P1.straw_P18.static_friction"));
}

#[test]
fn the_radial_scale_weakens_bonds_toward_the_centre() {
    let mut spec = StemSpec::banana().unwrap().with_axial_layers(2).unwrap();
    spec.bonds.radial_scale.strength_at_centre = 0.5;
    spec.bonds.radial_scale.stiffness_at_centre = 0.8;
    let stem = Stem::generate(&spec).unwrap();
    let sim = stem.simulation(&EffectRegistry::with_core()).unwrap();
    let set = stem.bonds(&sim).unwrap();
    let types = stem.table.types();
    let big_r = spec.geometry.stem_radius;
    for b in bond_records(&set) {
        let base = types.iter().find(|t| t.name == b.kind).unwrap().params;
        let (p, q) = (stem.particles[b.id_i as usize].pos, stem.particles[b.id_j as usize].pos);
        let (y, z) = (0.5 * (p[1] + q[1]), 0.5 * (p[2] + q[2]));
        let w = 1.0 - (y * y + z * z).sqrt() / big_r;
        let (fs, fk) = (1.0 - 0.5 * w, 1.0 - 0.2 * w);
        assert!((b.params.sigma_c / base.sigma_c - fs).abs() < 1e-12 && (b.params.tau_c / base.tau_c - fs).abs() < 1e-12);
        assert!((b.params.sn / base.sn - fk).abs() < 1e-12 && (b.params.st / base.st - fk).abs() < 1e-12);
        assert_eq!(b.params.radius, base.radius);
    }
    // A model document holds it as dem-bonds' `[bonds.radial_scale]`: the document's
    // bonds carry the same parameters, bond for bond.
    let text = stem.model_toml("t.toml", 1e-7).unwrap();
    assert!(text.contains("radial_scale"), "{text}");
    let mut registry = ModelRegistry::with_core();
    dem_bonds::register(&mut registry);
    let model = stem.model(&registry).unwrap();
    assert_eq!(model.get("bonds.radial_scale.strength_at_centre").unwrap(), 0.5);
    let built = model.build().unwrap();
    assert_eq!(built.observe("bonds.intact"), Some(set.len() as f64));
    // The network's stable step depends on every bond's stiffness: the same.
    let (direct, _) = set.critical_time_step(sim.particles()).unwrap();
    let from_doc = built.providers().iter().find_map(|p| p.stable_time_step(built.particles())).unwrap().0;
    assert_eq!(from_doc, direct);
}

#[test]
fn bad_stem_files_name_the_key_and_the_fix() {
    let text = std::fs::read_to_string(StemSpec::banana_path()).unwrap();
    let base = StemSpec::banana_path().parent().unwrap().to_path_buf();
    let cases = [
        ("distance_factor = 1.2", "distance_factor = 1.5", "bonds.distance_factor"),
        ("void_fraction = 0.75", "void_fraction = 1.5", "porous.void_fraction"),
        ("types = [\"P3\", \"P4\"]", "types = [\"P3\", \"P44\"]", "layer[3].types[1]"),
        ("P18 = 1057.62", "P18 = -1.0", "density.P18"),
        ("stem_radius = 36e-3", "stem_radius = 30e-3", "geometry.stem_radius"),
        ("table = \"../data/seed-tables.toml\"", "table = \"missing.toml\"", "bonds.table"),
    ];
    for (from, to, key) in cases {
        assert!(text.contains(from), "{from}");
        let bad = text.replacen(from, to, 1);
        let err = StemSpec::from_toml(&bad, &base).and_then(|s| Stem::generate(&s)).unwrap_err().to_string();
        assert!(err.contains(key), "{key}: {err}");
    }
    let err = StemSpec::banana().unwrap().preset("section-7").unwrap_err().to_string();
    assert!(err.contains("presets") && err.contains("section-20"), "{err}");
}

/// The full stem (400 axial layers, 760 mm): counts against the analytic counts, and
/// `straw build --preset full` within the goal of 30 s and 2 GiB on two cores (the
/// printed figures; the test checks a generous bound only).
#[test]
#[ignore = "the full stem: cargo test --release -p straw-model --test stem -- --ignored"]
fn full_stem_builds_with_the_analytic_counts() {
    let stem = preset("full");
    let (_sim, bonds) = check_counts(&stem);
    println!("full stem: {} particles, {} bonds", stem.particles.len(), bonds.len());
    drop((_sim, bonds));
    let dir = scratch("full");
    let t = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_straw"))
        .args(["build", "--preset", "full", "--out"])
        .arg(&dir.0)
        .output()
        .expect("run straw build");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "straw build failed: {}", String::from_utf8_lossy(&out.stderr));
    println!("{stdout}");
    assert!(t.elapsed().as_secs_f64() < 120.0, "straw build --preset full took {:.1} s", t.elapsed().as_secs_f64());
    let lines = std::fs::read_to_string(dir.0.join("particles.csv")).unwrap().lines().count();
    assert_eq!(lines, stem.particles.len() + 1);
}

/// VTK 9.1 or a later 9.x (Debian's python3-vtk9 for /usr/bin/python3) opens what `straw build` writes:
/// the `.pvd` index, the particles with type and radius, the bonds as lines with group
/// and type. Without python3-vtk9 the test says so and passes (CI installs it).
#[test]
fn stem_vtk_files_open_in_vtk_9_1() {
    const PYTHON: &str = "/usr/bin/python3";
    let has_vtk = Command::new(PYTHON).args(["-c", "import vtkmodules.vtkIOXML"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !has_vtk {
        eprintln!("skipped: install python3-vtk9 for /usr/bin/python3 to read the stem with VTK 9.1");
        return;
    }
    let dir = scratch("vtk9");
    let out = Command::new(env!("CARGO_BIN_EXE_straw")).args(["build", "--preset", "section-20", "--out"]).arg(&dir.0).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let script = r#"
import os, sys, xml.etree.ElementTree as ET
from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow, vtkVersion
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
log = vtkStringOutputWindow(); vtkOutputWindow.SetInstance(log)
pvd = sys.argv[1]
for ds in ET.parse(pvd).getroot().iter("DataSet"):
    r = vtkXMLUnstructuredGridReader(); r.SetFileName(os.path.join(os.path.dirname(pvd), ds.get("file"))); r.Update()
    g = r.GetOutput()
    pd = [g.GetPointData().GetArrayName(i) for i in range(g.GetPointData().GetNumberOfArrays())]
    cd = [g.GetCellData().GetArrayName(i) for i in range(g.GetCellData().GetNumberOfArrays())]
    line_cells = sum(1 for c in range(g.GetNumberOfCells()) if g.GetCellType(c) == 3)
    print(ds.get("name"), r.GetErrorCode(), g.GetNumberOfPoints(), g.GetNumberOfCells(), line_cells, ",".join(pd), ",".join(cd))
print("version", vtkVersion.GetVTKVersion(), "log", repr(log.GetOutput()))
"#;
    let run = Command::new(PYTHON).arg("-c").arg(script).arg(dir.0.join("stem.pvd")).output().unwrap();
    let text = String::from_utf8_lossy(&run.stdout).to_string();
    assert!(run.status.success(), "{text}\n{}", String::from_utf8_lossy(&run.stderr));
    let stem = preset("section-20");
    let bonds = stem.bonds(&stem.simulation(&EffectRegistry::with_core()).unwrap()).unwrap().len();
    let n = stem.particles.len();
    let lines: Vec<&str> = text.lines().collect();
    let part = lines.iter().find(|l| l.starts_with("particles ")).unwrap_or_else(|| panic!("{text}"));
    let f: Vec<&str> = part.split(' ').collect();
    assert_eq!((f[1], f[2].parse::<usize>().unwrap()), ("0", n), "{part}");
    assert!(f[5].split(',').any(|a| a == "type") && f[5].split(',').any(|a| a == "radius"), "{part}");
    let bond = lines.iter().find(|l| l.starts_with("bonds ")).unwrap_or_else(|| panic!("{text}"));
    let f: Vec<&str> = bond.split(' ').collect();
    assert_eq!(
        (f[1], f[2].parse::<usize>().unwrap(), f[3].parse::<usize>().unwrap(), f[4].parse::<usize>().unwrap()),
        ("0", n, bonds, bonds),
        "{bond}"
    );
    assert!(f[6].split(',').any(|a| a == "group") && f[6].split(',').any(|a| a == "type"), "{bond}");
    // The reader is VTK 9.1 where Debian ships it, 9.2 on newer images (CI's): both must
    // read the files with an empty error log.
    let version = lines.iter().find_map(|l| l.strip_prefix("version ")).unwrap_or_else(|| panic!("{text}"));
    let mut parts = version.split(['.', ' ']).map(|p| p.parse::<u32>().unwrap_or(0));
    let (major, minor) = (parts.next().unwrap_or(0), parts.next().unwrap_or(0));
    assert!(major == 9 && minor >= 1, "VTK {version}: the files are checked against VTK 9.1 or a later 9.x");
    assert!(text.contains("log ''"), "VTK {version} logged warnings or errors reading the stem: {text}");
}
