//! The banana pseudostem as data: a stem description file (`stems/banana.toml`) turned
//! into particles (stable ids, the 18 types P1..P18) and bonds made with dem-bonds.
//!
//! # How the study's model is read (Zhang, Jiang and Wang)
//!
//! The study describes its EDEM model in words and figures only. Every number it fixes
//! and every reading below lives in the stem file, with comments; nothing of the layout
//! is a constant in this code.
//!
//! * **Sizes.** Particles of radius 0.95 mm ("a size of 0.95 mm"); 18 radial layers
//!   share the 36 mm radius evenly (2.0 mm per layer, ring k at 35 - 2k mm, 0.1 mm
//!   gaps between rings); 400 axial layers of 1.9 mm make the 760 mm length, axial
//!   columns touching. The axis is x.
//! * **Rings.** Each ring holds as many particles as fit without overlap, rounded down
//!   to a multiple of its alternating types; site 0 at angle 0. The innermost ring
//!   (1 mm) holds two.
//! * **Layer table.** "Every four radial layers ... represented a layer of leaf
//!   sheath": a sheath is an outer epidermis, two layers of porous tissue (P18) and
//!   an inner epidermis. Four sheaths (P1/P2 ... P15/P16, outermost first, because
//!   group A strengths fall from P1 to P17 and bonds weaken toward the centre), then
//!   P17 (the one epidermis type without a B partner: the core's skin), then a porous
//!   core: 18 layers. In an epidermis ring the two types alternate (neighbouring
//!   fibres): group B joins them around the ring, group A joins each fibre to itself
//!   along the axis, group D joins one sheath's inner epidermis to the next sheath's
//!   outer one, group C joins every epidermis to the porous tissue beside it.
//! * **Porous structure.** "One layer closely arranged particles and four layers of
//!   particles with voids": an axial period of 5; in the four void layers a fraction
//!   (0.75) of the P18 sites is left empty, spread evenly around each ring, the same
//!   sites in all four (air chambers crossed by axial strands). The fraction is chosen
//!   so that the count-weighted particle density comes near the study's 1647.259 kg/m^3.
//! * **Bonds.** Made between neighbours closer than `distance_factor` (1.2) x the sum
//!   of radii whose pair of types Table 2 lists (dem-bonds' [`BondSet::create`]); the
//!   type is looked up from the two particle types. `[bonds.radial_scale]` scales each
//!   bond's strength and stiffness linearly from 1 at the surface to a factor on the
//!   axis (off by default), applied with [`BondSet::map_params`].
//!
//! # Use
//!
//! ```
//! use straw_model::stem::{Stem, StemSpec};
//! let spec = StemSpec::banana()?.with_axial_layers(2)?;
//! let stem = Stem::generate(&spec)?;
//! let counts = stem.analytic_counts();
//! assert_eq!(counts.particles.iter().sum::<usize>(), stem.particles.len());
//! let sim = stem.simulation(&dem_core::EffectRegistry::with_core())?;
//! let bonds = stem.bonds(&sim)?;
//! assert_eq!(bonds.len(), counts.bonds.iter().sum::<usize>());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod export;
mod layout;
mod section;
mod spec;

pub use export::{BondRecord, ExportSummary, bond_records, write_bonds_csv, write_lammps_data, write_particles_csv, write_vtk};
pub use layout::{Counts, Ring, analytic_counts, is_dense_layer, is_void_site, pair_types, rings, site_present, site_type};
pub use section::{StemPart, StemSection, register};
pub use spec::{BondRule, Coefficients, Elastic, Geometry, Interactions, Layer, Materials, Porous, RadialScale, Solid, StemSpec, Types};

use dem_bonds::{BondOptions, BondSet, BondTable};
use dem_core::model::{Model, ModelRegistry};
use dem_core::scene::ParticleSource;
use dem_core::{EffectRegistry, Scene, Simulation};
use std::fmt;

/// What went wrong with a stem: the key path in the stem file where there is one, and
/// the fix.
#[derive(Clone, Debug, PartialEq)]
pub struct StemError(String);

impl StemError {
    /// An error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        StemError(message.into())
    }

    /// `field` = `value` is wrong; `fix` says what to do.
    pub fn invalid(field: impl fmt::Display, value: impl fmt::Display, fix: impl fmt::Display) -> Self {
        StemError(format!("`{field}` = {value}: {fix}"))
    }
}

impl fmt::Display for StemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StemError {}

/// One particle of the stem; its id is its index in [`Stem::particles`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StemParticle {
    /// Type index (of `types.names`: 0 = P1).
    pub kind: u16,
    /// Centre [m].
    pub pos: [f64; 3],
    /// Axial layer.
    pub axial: u32,
    /// Radial layer (0 = outermost).
    pub layer: u16,
    /// Site around the ring.
    pub site: u32,
}

/// A generated stem: its description, bond table and particles.
#[derive(Clone, Debug)]
pub struct Stem {
    /// The description it was made from.
    pub spec: StemSpec,
    /// The bond table (`bonds.table`).
    pub table: BondTable,
    /// Particles in id order: by type (P1 first), then axial layer, ring and site, so
    /// that the scene's one list source per type gives the same ids.
    pub particles: Vec<StemParticle>,
}

impl Stem {
    /// Places the particles of `spec` and reads its bond table.
    pub fn generate(spec: &StemSpec) -> Result<Stem, StemError> {
        spec.validate()?;
        let path = spec.table_path();
        let table = BondTable::from_file(&path).map_err(|e| StemError::invalid("bonds.table", &spec.bonds.table, e))?;
        let rings = rings(spec);
        let s_ax = spec.axial_spacing();
        let rp = spec.geometry.particle_radius;
        let mut particles = Vec::new();
        for a in 0..spec.geometry.axial_layers {
            let x = rp.max(0.5 * s_ax) + a as f64 * s_ax;
            for ring in &rings {
                for j in 0..ring.count {
                    if !site_present(spec, ring, a, j) {
                        continue;
                    }
                    let theta = 2.0 * std::f64::consts::PI * j as f64 / ring.count as f64;
                    let (y, z) = (ring.radius * theta.cos(), ring.radius * theta.sin());
                    particles.push(StemParticle {
                        kind: site_type(spec, ring, j),
                        pos: [x, y, z],
                        axial: a,
                        layer: ring.layer as u16,
                        site: j as u32,
                    });
                }
            }
        }
        particles.sort_by_key(|p| p.kind);
        Ok(Stem { spec: spec.clone(), table, particles })
    }

    /// Counts from the layer table alone ([`analytic_counts`]).
    pub fn analytic_counts(&self) -> Counts {
        analytic_counts(&self.spec, &self.table)
    }

    /// Particles per type index.
    pub fn particles_per_type(&self) -> Vec<usize> {
        let mut n = vec![0; self.spec.types.names.len()];
        for p in &self.particles {
            n[p.kind as usize] += 1;
        }
        n
    }

    /// Density of type `kind` [kg/m^3].
    pub fn density(&self, kind: u16) -> f64 {
        self.spec.density[&self.spec.types.names[kind as usize]]
    }

    /// The particles' mean density, count-weighted (equal radii: total mass over total
    /// volume, as the study computes its 1647.259 kg/m^3).
    pub fn mean_density(&self) -> f64 {
        let per = self.particles_per_type();
        let total: usize = per.iter().sum();
        per.iter().enumerate().map(|(k, &n)| n as f64 * self.density(k as u16)).sum::<f64>() / total.max(1) as f64
    }

    /// The material of type `kind`: one straw material per distinct density, named
    /// after the first type that has it (`straw_P1`, `straw_P3`, `straw_P18`).
    fn material_of(&self, kind: u16) -> String {
        let rho = self.density(kind);
        let first = self.spec.types.names.iter().find(|t| self.spec.density[*t] == rho).expect("the type itself");
        format!("straw_{first}")
    }

    /// The document's scene part without particles, as a TOML table: gravity, domain
    /// (the stem's box grown by one stem radius on every side), the straw materials and
    /// Q235, the 18 particle types, the Table 1 interactions between all of them and
    /// the Hertz-Mindlin law with EPSD2 rolling friction.
    pub(crate) fn header(&self) -> toml::Table {
        let s = &self.spec;
        let (big_r, len) = (s.geometry.stem_radius, s.geometry.stem_length);
        let mut materials: Vec<String> = Vec::new();
        for k in 0..s.types.names.len() {
            let m = self.material_of(k as u16);
            if !materials.contains(&m) {
                materials.push(m);
            }
        }
        let mut t = String::new();
        t.push_str(&format!(
            "gravity = [0.0, 0.0, -9.81]\n[domain]\nlo = [{:?}, {:?}, {:?}]\nhi = [{:?}, {:?}, {:?}]\n[run]\nthreads = 0\n",
            -big_r,
            -2.0 * big_r,
            -2.0 * big_r,
            len + big_r,
            2.0 * big_r,
            2.0 * big_r
        ));
        let straw = &s.material.straw;
        for m in &materials {
            let first = m.trim_start_matches("straw_");
            t.push_str(&format!(
                "[[material]]\nname = {m:?}\nshear_modulus = {:?}\npoisson = {:?}\ndensity = {:?}\n",
                straw.shear_modulus, straw.poisson, s.density[first]
            ));
        }
        let q = &s.material.q235;
        t.push_str(&format!(
            "[[material]]\nname = \"q235\"\nshear_modulus = {:?}\npoisson = {:?}\ndensity = {:?}\n",
            q.shear_modulus, q.poisson, q.density
        ));
        for (k, name) in s.types.names.iter().enumerate() {
            t.push_str(&format!("[[particle_type]]\nname = {name:?}\nmaterial = {:?}\n", self.material_of(k as u16)));
        }
        let inter = |t: &mut String, a: &str, b: &str, c: &Coefficients| {
            t.push_str(&format!(
                "[[interaction]]\nmaterials = [{a:?}, {b:?}]\nrestitution = {:?}\nstatic_friction = {:?}\nrolling_friction = {:?}\n",
                c.restitution, c.static_friction, c.rolling_friction
            ));
        };
        for (i, a) in materials.iter().enumerate() {
            for b in &materials[i..] {
                inter(&mut t, a, b, &s.interaction.straw_straw);
            }
            inter(&mut t, a, "q235", &s.interaction.straw_q235);
        }
        t.push_str(
            "[contact.default]\nnormal = { model = \"hertz\" }\ndamping = { model = \"restitution\" }\ntangential = { model = \"mindlin\" }\nrolling = { model = \"epsd2\" }\n",
        );
        toml::from_str(&t).expect("the header is valid TOML")
    }

    /// One list source per type, in type order (so ids are the indices of
    /// [`Stem::particles`]).
    pub(crate) fn sources(&self) -> Vec<ParticleSource> {
        let mut out = Vec::new();
        let mut start = 0;
        while start < self.particles.len() {
            let kind = self.particles[start].kind;
            let end = start + self.particles[start..].iter().take_while(|p| p.kind == kind).count();
            out.push(ParticleSource::List {
                kind: self.spec.types.names[kind as usize].clone(),
                radius: self.spec.geometry.particle_radius,
                positions: self.particles[start..end].iter().map(|p| p.pos).collect(),
                velocities: Vec::new(),
                frozen: false,
            });
            start = end;
        }
        out
    }

    /// The stem's scene (see [`Stem::model_toml`] for what it holds).
    pub fn scene(&self) -> Result<Scene, StemError> {
        let mut scene: Scene = toml::Value::Table(self.header())
            .try_into()
            .map_err(|e| StemError::new(format!("the stem's scene does not read as a scene: {e}")))?;
        scene.particles = self.sources();
        Ok(scene)
    }

    /// A simulation of the stem's scene (no bonds yet: [`Stem::bonds`]).
    pub fn simulation(&self, registry: &EffectRegistry) -> Result<Simulation, StemError> {
        let scene = self.scene()?;
        Simulation::from_scene(&scene, registry).map_err(|e| StemError::new(format!("the stem's scene: {e}")))
    }

    /// The bonds of `sim` (a simulation of [`Stem::scene`]): dem-bonds' [`BondSet::create`]
    /// with the stem's bond table and `distance_factor`, then the radial scale.
    pub fn bonds(&self, sim: &Simulation) -> Result<BondSet, StemError> {
        let options = BondOptions { gap_factor: self.spec.bonds.distance_factor, ..BondOptions::default() };
        let mut set = BondSet::create(sim, &self.table, &options).map_err(|e| StemError::invalid("bonds", &self.spec.bonds.table, e))?;
        let scale = self.radial_scale();
        if !scale.is_off() {
            set.apply_radial_scale(sim.particles(), &scale).map_err(|e| StemError::invalid("bonds.radial_scale", "?", e))?;
        }
        Ok(set)
    }

    /// The stem file's radial bond profile as dem-bonds' [`dem_bonds::RadialScale`]
    /// (axis x through the origin, radius the stem's).
    pub fn radial_scale(&self) -> dem_bonds::RadialScale {
        let r = self.spec.bonds.radial_scale;
        dem_bonds::RadialScale {
            origin: [0.0; 3],
            axis: [1.0, 0.0, 0.0],
            radius: self.spec.geometry.stem_radius,
            strength_at_centre: r.strength_at_centre,
            stiffness_at_centre: r.stiffness_at_centre,
        }
    }

    /// A time step for runs of the stem with its bonds [s]: the scene's own (its
    /// safety factor times the contact limit) or 0.95 x safety x the bonds' stable step
    /// ([`BondSet::critical_time_step`], a bound over the whole bonded network),
    /// whichever is smaller. The bonds are far stiffer than the contacts, so they set it.
    pub fn stable_dt(sim: &Simulation, bonds: &BondSet) -> f64 {
        let safety = sim.scene().run.safety;
        match bonds.critical_time_step(sim.particles()) {
            Some((crit, _)) => sim.dt().min(0.95 * safety * crit),
            None => sim.dt(),
        }
    }

    /// The stem as a model document (TOML): the scene of [`Stem::scene`] (gravity, a
    /// domain around the stem, one straw material per distinct Table 1 density plus
    /// Q235, the particle types, the Table 1 interactions, Hertz-Mindlin with EPSD2
    /// rolling friction, one `kind = "list"` source per type), `run.dt` = `dt` (see
    /// [`Stem::stable_dt`]) and a `[bonds]` section with `table` = `table_path` (as the
    /// document will find it) and `gap_factor` = `distance_factor`. No stages: an
    /// experiment adds its walls and stages.
    /// The radial bond profile, when on, is written as `[bonds.radial_scale]`.
    pub fn model_toml(&self, table_path: &str, dt: f64) -> Result<String, StemError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StemError::invalid("run.dt", dt, "give a finite time step > 0 (Stem::stable_dt)"));
        }
        let mut doc = self.header();
        if let Some(toml::Value::Table(run)) = doc.get_mut("run") {
            run.insert("dt".into(), toml::Value::Float(dt));
        }
        let sources = toml::Value::try_from(self.sources()).map_err(|e| StemError::new(format!("particles: {e}")))?;
        doc.insert("particles".into(), sources);
        let mut bonds = toml::Table::new();
        bonds.insert("table".into(), toml::Value::String(table_path.into()));
        bonds.insert("gap_factor".into(), toml::Value::Float(self.spec.bonds.distance_factor));
        if !self.spec.bonds.radial_scale.is_off() {
            let scale = toml::Value::try_from(self.radial_scale()).map_err(|e| StemError::new(format!("bonds.radial_scale: {e}")))?;
            bonds.insert("radial_scale".into(), scale);
        }
        doc.insert("bonds".into(), toml::Value::Table(bonds));
        toml::to_string(&doc).map_err(|e| StemError::new(format!("cannot write the model document: {e}")))
    }

    /// The stem as a [`Model`] (the document of [`Stem::model_toml`], its bond table
    /// path the stem file's, relative to the stem file's directory, its time step
    /// [`Stem::stable_dt`] of the stem's own bonds).
    pub fn model(&self, registry: &ModelRegistry) -> Result<Model, StemError> {
        let sim = self.simulation(registry.effects())?;
        let dt = Self::stable_dt(&sim, &self.bonds(&sim)?);
        drop(sim);
        let text = self.model_toml(&self.spec.bonds.table, dt)?;
        Model::from_toml(&text, &self.spec.base_dir, registry).map_err(|e| StemError::new(format!("the stem's model document: {e}")))
    }
}
