//! The stem for ParaView and other codes: VTK (`.vtu` + `.pvd`), CSV and a LAMMPS data
//! file.
//!
//! * `particles.csv`: `id,type,x,y,z,radius,density` (type by name, `P1` ...; SI units).
//! * `bonds.csv`: `id_i,id_j,group,type,radius,sn,st,sigma_c,tau_c` (type by name,
//!   `P1-P18`; the parameters each bond got, radial scale included).
//! * `stem.data`: a LAMMPS data file for `atom_style hybrid sphere bond`: Atoms lines
//!   `atom-ID atom-type x y z diameter density molecule-ID` (LAMMPS' hybrid order: the
//!   common fields, then sphere's diameter and density, then bond's molecule-ID),
//!   ids from 1 (our id + 1), atom type k = P_k, one molecule; a Masses section (one
//!   particle's mass per type, which the bond sub-style's per-type masses want); Bonds
//!   lines `bond-ID bond-type atom1 atom2` with the bond type numbered in Table 2 order
//!   (1 = P1-P1 ... 57 = P16-P17; the header comments list them). Bond coefficients are
//!   left to the input script (their form depends on the bond style chosen there); in
//!   SI units (`units si`).
//!
//! Numbers are written in Rust's shortest round-trip form, so they read back bit for bit.

use super::{Stem, StemError};
use dem_bonds::{BondParams, BondSet};
use dem_core::output::{Cells, Field, FieldData, Frame, FrameSeries, write_atomic_with};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// One bond as exported.
#[derive(Clone, Debug, PartialEq)]
pub struct BondRecord {
    /// First particle's id (the smaller).
    pub id_i: u64,
    /// Second particle's id.
    pub id_j: u64,
    /// Group name (A-D).
    pub group: String,
    /// Group index in the table's order (A = 0).
    pub group_index: u8,
    /// Bond type name (`P1-P18`).
    pub kind: String,
    /// Bond type number, 1-based in the table's order (LAMMPS' bond type).
    pub type_number: usize,
    /// Its parameters.
    pub params: BondParams,
}

/// The bonds of a set as records, in bond order.
pub fn bond_records(set: &BondSet) -> Vec<BondRecord> {
    let number: HashMap<&str, usize> = set.types().iter().enumerate().map(|(k, t)| (t.name.as_str(), k + 1)).collect();
    (0..set.len())
        .map(|k| {
            let (i, j) = set.ids(k);
            let t = set.bond_type(k);
            BondRecord {
                id_i: i,
                id_j: j,
                group: set.group(k).to_string(),
                group_index: t.group,
                kind: t.name.clone(),
                type_number: number[t.name.as_str()],
                params: *set.params(k),
            }
        })
        .collect()
}

/// What [`write_vtk`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSummary {
    /// The `.pvd` index.
    pub pvd: PathBuf,
    /// The `.vtu` files.
    pub files: Vec<PathBuf>,
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> StemError {
    StemError::new(format!("cannot write {}: {e}", path.display()))
}

/// Writes `particles.csv`.
pub fn write_particles_csv(stem: &Stem, path: &Path) -> Result<(), StemError> {
    let r = stem.spec.geometry.particle_radius;
    write_atomic_with(path, |w| {
        writeln!(w, "id,type,x,y,z,radius,density")?;
        for (id, p) in stem.particles.iter().enumerate() {
            let [x, y, z] = p.pos;
            writeln!(w, "{id},{},{x},{y},{z},{r},{}", stem.spec.types.names[p.kind as usize], stem.density(p.kind))?;
        }
        Ok(())
    })
    .map_err(|e| io_err(path, e))
}

/// Writes `bonds.csv`.
pub fn write_bonds_csv(bonds: &[BondRecord], path: &Path) -> Result<(), StemError> {
    write_atomic_with(path, |w| {
        writeln!(w, "id_i,id_j,group,type,radius,sn,st,sigma_c,tau_c")?;
        for b in bonds {
            let q = &b.params;
            writeln!(w, "{},{},{},{},{},{},{},{},{}", b.id_i, b.id_j, b.group, b.kind, q.radius, q.sn, q.st, q.sigma_c, q.tau_c)?;
        }
        Ok(())
    })
    .map_err(|e| io_err(path, e))
}

/// Writes the LAMMPS data file (format in the module documentation).
pub fn write_lammps_data(stem: &Stem, set: &BondSet, bonds: &[BondRecord], path: &Path) -> Result<(), StemError> {
    let scene = stem.scene()?;
    let (lo, hi) = (scene.domain.lo, scene.domain.hi);
    let r = stem.spec.geometry.particle_radius;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let names = &stem.spec.types.names;
    write_atomic_with(path, |w| {
        writeln!(w, "LAMMPS data file: {} (straw build; atom_style hybrid sphere bond, units si)", stem.spec.name)?;
        writeln!(w)?;
        writeln!(w, "{} atoms", stem.particles.len())?;
        writeln!(w, "{} atom types", names.len())?;
        writeln!(w, "{} bonds", bonds.len())?;
        writeln!(w, "{} bond types", set.types().len())?;
        writeln!(w)?;
        for (a, name) in ["x", "y", "z"].iter().enumerate() {
            writeln!(w, "{} {} {name}lo {name}hi", lo[a], hi[a])?;
        }
        writeln!(w)?;
        writeln!(w, "Masses")?;
        writeln!(w)?;
        for (k, name) in names.iter().enumerate() {
            writeln!(w, "{} {} # {name}", k + 1, stem.density(k as u16) * volume)?;
        }
        writeln!(w)?;
        writeln!(w, "Atoms # hybrid sphere bond: atom-ID atom-type x y z diameter density molecule-ID")?;
        writeln!(w)?;
        for (id, p) in stem.particles.iter().enumerate() {
            let [x, y, z] = p.pos;
            writeln!(w, "{} {} {x} {y} {z} {} {} 1", id + 1, p.kind + 1, 2.0 * r, stem.density(p.kind))?;
        }
        writeln!(w)?;
        let types: Vec<String> = set.types().iter().enumerate().map(|(k, t)| format!("{}={}", k + 1, t.name)).collect();
        writeln!(w, "Bonds # bond types: {}", types.join(" "))?;
        writeln!(w)?;
        for (k, b) in bonds.iter().enumerate() {
            writeln!(w, "{} {} {} {}", k + 1, b.type_number, b.id_i + 1, b.id_j + 1)?;
        }
        Ok(())
    })
    .map_err(|e| io_err(path, e))
}

/// Writes the stem as one VTK frame in `dir`: part `particles` (vertices with `id`,
/// `type` (1 = P1), `radius`, `density`, `layer`, `sheath`, `axial_layer`) and part
/// `bonds` (line cells between the particle centres with `group` (0 = A), `type` (the
/// 1-based table number), `radius`, `sn`, `sigma_c`), indexed by `<prefix>.pvd`.
pub fn write_vtk(stem: &Stem, bonds: &[BondRecord], dir: &Path, prefix: &str) -> Result<ExportSummary, StemError> {
    let e = |x: dem_core::output::OutputError| StemError::new(x.to_string());
    let points: Vec<[f64; 3]> = stem.particles.iter().map(|p| p.pos).collect();
    let ints = |f: &dyn Fn(&super::StemParticle) -> i64| FieldData::Ints(stem.particles.iter().map(f).collect());
    let layers = &stem.spec.layers;
    let particles = Frame {
        points: points.clone(),
        cells: Cells::Vertices,
        point_fields: vec![
            Field::new("id", FieldData::Ints((0..stem.particles.len() as i64).collect())),
            Field::new("type", ints(&|p| p.kind as i64 + 1)),
            Field::new("radius", FieldData::Scalars(vec![stem.spec.geometry.particle_radius; points.len()])),
            Field::new("density", FieldData::Scalars(stem.particles.iter().map(|p| stem.density(p.kind)).collect())),
            Field::new("layer", ints(&|p| p.layer as i64)),
            Field::new("sheath", ints(&|p| layers[p.layer as usize].sheath as i64)),
            Field::new("axial_layer", ints(&|p| p.axial as i64)),
        ],
        cell_fields: vec![],
    };
    let bond_frame = Frame {
        points,
        cells: Cells::Lines(bonds.iter().map(|b| [b.id_i as u32, b.id_j as u32]).collect()),
        point_fields: vec![],
        cell_fields: vec![
            Field::new("group", FieldData::Ints(bonds.iter().map(|b| b.group_index as i64).collect())),
            Field::new("type", FieldData::Ints(bonds.iter().map(|b| b.type_number as i64).collect())),
            Field::new("radius", FieldData::Scalars(bonds.iter().map(|b| b.params.radius).collect())),
            Field::new("sn", FieldData::Scalars(bonds.iter().map(|b| b.params.sn).collect())),
            Field::new("sigma_c", FieldData::Scalars(bonds.iter().map(|b| b.params.sigma_c).collect())),
        ],
    };
    let mut series = FrameSeries::create(dir, prefix).map_err(e)?;
    let files = series.write_frame(0.0, &[("particles", &particles), ("bonds", &bond_frame)]).map_err(e)?;
    Ok(ExportSummary { pvd: series.pvd_path().to_path_buf(), files })
}
