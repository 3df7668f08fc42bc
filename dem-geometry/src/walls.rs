//! Walls as one `dem_core::ForceProvider`: shapes, their contact laws, history, load
//! cells, output and checkpoints.

mod flat;

use crate::error::GeometryError;
use crate::mesh::{Feature, Touch, TriMesh, Units};
use crate::motion::{Motion, Pose};
use dem_core::contact::batch::{BatchKernel, ContactBatch};
use dem_core::math::{arr3, vec3};
use dem_core::output::{Cells, Field, FieldData, Frame, OutputError, write_atomic};
use dem_core::provider::{ForceProvider, ProviderEnergy, StepContext};
use dem_core::{
    ContactKinematics, ContactLaw, EffectRegistry, LawSpec, MaterialTable, PairProperties, Particles, RunError, Simulation, Vec3,
};
use nalgebra::{Rotation3, Unit};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// Largest per-contact history a wall law may need (f64 slots).
pub const MAX_STATE: usize = 12;

/// Particles per work unit of the wall force pass (fixed, so sums never depend on threads).
const CHUNK: usize = 512;

/// The geometry of a wall, in its initial position.
#[derive(Clone, Debug)]
pub enum Shape {
    /// Infinite plane through `point` with unit `normal` (particles on the normal side);
    /// drawn as a square of side `size`.
    Plane {
        /// A point of the plane [m].
        point: Vec3,
        /// Unit normal towards the particles.
        normal: Vec3,
        /// Side of the square drawn in VTK output [m].
        size: f64,
    },
    /// Analytic cylinder (open tube) of `radius` about the axis through `point` along
    /// `axis`, `length` long from `point` (infinite when `None`); contact on the inside
    /// (`inside = true`) or the outside. The rims are not contact features.
    Cylinder {
        /// A point on the axis (start of the tube) [m].
        point: Vec3,
        /// Unit axis.
        axis: Vec3,
        /// Radius [m].
        radius: f64,
        /// Length from `point` [m], or unbounded.
        length: Option<f64>,
        /// Particles inside the tube (true) or outside.
        inside: bool,
    },
    /// Triangle mesh (two-sided), e.g. a finite box, a tessellated cylinder or an STL/OBJ file.
    Mesh(Box<TriMesh>),
}

impl Shape {
    /// A reference point of the shape: the torque of the load cell is taken about it
    /// (moving with the wall) unless the motion is a rotation about an axis.
    pub fn centre(&self) -> Vec3 {
        match self {
            Shape::Plane { point, .. } => *point,
            Shape::Cylinder { point, axis, length, .. } => point + axis * length.unwrap_or(0.0) * 0.5,
            Shape::Mesh(m) => {
                let (lo, hi) = m.bounds();
                (lo + hi) * 0.5
            }
        }
    }
}

/// A wall: a shape, its material, how it moves.
#[derive(Clone, Debug)]
pub struct Wall {
    /// Name (load cells, output).
    pub name: String,
    /// Geometry at t = 0.
    pub shape: Shape,
    /// Material name (a `[[material]]` of the scene).
    pub material: String,
    /// Motion.
    pub motion: Motion,
    /// Rigid wall: the effective moduli are the particle's alone (E* = E/(1 - nu^2),
    /// G* = G/(2 - nu), physics reference 1.1); otherwise the wall's material enters
    /// E* and G* like a second body.
    pub rigid: bool,
    /// Contact law of this wall (default: the scene's `[contact.default]`).
    pub contact: Option<LawSpec>,
    /// The stage at whose start the motion's clock starts (none: at t = 0).
    pub start: Option<String>,
    /// The stage at whose start the wall stops where it is.
    pub stop: Option<String>,
}

impl Wall {
    /// A fixed, non-rigid wall with the scene's default law.
    pub fn new(name: &str, shape: Shape, material: &str) -> Self {
        Wall {
            name: name.into(),
            shape,
            material: material.into(),
            motion: Motion::Fixed,
            rigid: false,
            contact: None,
            start: None,
            stop: None,
        }
    }

    /// The same wall with motion `m`.
    pub fn with_motion(mut self, m: Motion) -> Self {
        self.motion = m;
        self
    }

    /// The same wall, rigid (see [`Wall::rigid`]).
    pub fn rigid(mut self) -> Self {
        self.rigid = true;
        self
    }

    /// An infinite plane.
    pub fn plane(name: &str, material: &str, point: [f64; 3], normal: [f64; 3]) -> Self {
        Wall::new(name, Shape::Plane { point: vec3(point), normal: vec3(normal).normalize(), size: 0.0 }, material)
    }
}

/// `[[wall]]` in a walls TOML file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Wall name.
    pub name: String,
    /// Material name.
    pub material: String,
    /// Shape.
    pub shape: ShapeSpec,
    /// Motion (default fixed).
    #[serde(default)]
    pub motion: Motion,
    /// Rigid wall (see [`Wall::rigid`]).
    #[serde(default)]
    pub rigid: bool,
    /// Contact law override.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<LawSpec>,
    /// Stage at whose start the motion begins (its clock starts then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    /// Stage at whose start the wall stops.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<String>,
}

/// `shape = { plane = {...} }` and friends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// `{ plane = { point, normal, size } }`.
    Plane {
        /// A point of the plane [m].
        point: [f64; 3],
        /// Normal towards the particles.
        normal: [f64; 3],
        /// Side of the drawn square [m] (default: the largest domain length).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        size: Option<f64>,
    },
    /// `{ box = { lo, hi } }`: a closed box as a 12-triangle mesh.
    Box {
        /// Lower corner [m].
        lo: [f64; 3],
        /// Upper corner [m].
        hi: [f64; 3],
    },
    /// `{ cylinder = { point, axis, radius, length, inside, segments } }`; with
    /// `segments` it is tessellated into a mesh (needs `length`).
    Cylinder {
        /// Axis point (start) [m].
        point: [f64; 3],
        /// Axis direction.
        axis: [f64; 3],
        /// Radius [m].
        radius: f64,
        /// Length [m] (unbounded when absent).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        length: Option<f64>,
        /// Contact on the inside (default true).
        #[serde(default = "yes")]
        inside: bool,
        /// Facets around, to use a triangle mesh instead of the analytic surface.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        segments: Option<usize>,
    },
    /// `{ mesh = { file, units } }`: STL (ASCII/binary) or OBJ.
    Mesh {
        /// Path (relative to the walls file's directory).
        file: String,
        /// Units of the file's coordinates (`m`, `cm`, `mm`).
        #[serde(default)]
        units: Units,
    },
}

fn yes() -> bool {
    true
}

/// `[load_cells]`: how often samples are recorded.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadCellSpec {
    /// Record a sample of every wall every `every` steps (0: never).
    #[serde(default)]
    pub every: u64,
}

/// A walls TOML file: `[[wall]]` tables and `[load_cells]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSpec {
    /// The walls.
    #[serde(rename = "wall", default)]
    pub walls: Vec<WallSpec>,
    /// Load-cell recording.
    #[serde(default)]
    pub load_cells: LoadCellSpec,
}

impl WallsSpec {
    /// Parses a walls TOML text.
    pub fn from_toml(text: &str) -> Result<Self, GeometryError> {
        toml::from_str(text).map_err(|e| GeometryError::Parse(e.to_string()))
    }

    /// Turns the specs into walls, reading mesh files relative to `base_dir`;
    /// `default_size` is the drawn size of planes without one.
    pub fn walls(&self, base_dir: &Path, default_size: f64) -> Result<Vec<Wall>, GeometryError> {
        let mut out = Vec::new();
        for (k, w) in self.walls.iter().enumerate() {
            let f = format!("wall[{k}]");
            let fin = |name: &str, v: &[f64]| -> Result<(), GeometryError> {
                if v.iter().all(|x| x.is_finite()) {
                    Ok(())
                } else {
                    Err(GeometryError::invalid(format!("{f}.shape.{name}"), format!("{v:?}"), "must be finite numbers"))
                }
            };
            let unit = |name: &str, v: [f64; 3]| -> Result<Vec3, GeometryError> {
                fin(name, &v)?;
                let n = vec3(v);
                if n.norm() > 0.0 {
                    Ok(n.normalize())
                } else {
                    Err(GeometryError::invalid(format!("{f}.shape.{name}"), format!("{v:?}"), "must be a non-zero vector"))
                }
            };
            let shape = match &w.shape {
                ShapeSpec::Plane { point, normal, size } => {
                    fin("plane.point", point)?;
                    let size = size.unwrap_or(default_size);
                    if !(size > 0.0 && size.is_finite()) {
                        return Err(GeometryError::invalid(format!("{f}.shape.plane.size"), size, "must be > 0 [m]"));
                    }
                    Shape::Plane { point: vec3(*point), normal: unit("plane.normal", *normal)?, size }
                }
                ShapeSpec::Box { lo, hi } => {
                    fin("box.lo", lo)?;
                    fin("box.hi", hi)?;
                    if (0..3).any(|a| hi[a] <= lo[a]) {
                        return Err(GeometryError::invalid(
                            format!("{f}.shape.box.hi"),
                            format!("{hi:?}"),
                            "must exceed `lo` on every axis",
                        ));
                    }
                    Shape::Mesh(Box::new(TriMesh::cuboid(vec3(*lo), vec3(*hi))))
                }
                ShapeSpec::Cylinder { point, axis, radius, length, inside, segments } => {
                    fin("cylinder.point", point)?;
                    let axis = unit("cylinder.axis", *axis)?;
                    if !(*radius > 0.0 && radius.is_finite()) {
                        return Err(GeometryError::invalid(format!("{f}.shape.cylinder.radius"), radius, "must be > 0 [m]"));
                    }
                    if let Some(l) = length
                        && !(*l > 0.0 && l.is_finite())
                    {
                        return Err(GeometryError::invalid(format!("{f}.shape.cylinder.length"), l, "must be > 0 [m]"));
                    }
                    match segments {
                        Some(s) => {
                            let Some(l) = length else {
                                return Err(GeometryError::invalid(
                                    format!("{f}.shape.cylinder.length"),
                                    "missing",
                                    "a tessellated cylinder (`segments`) needs a `length`",
                                ));
                            };
                            if *s < 3 {
                                return Err(GeometryError::invalid(format!("{f}.shape.cylinder.segments"), s, "must be >= 3"));
                            }
                            let rings = ((*l / (2.0 * std::f64::consts::PI * radius / *s as f64)).round() as usize).clamp(1, 10_000);
                            Shape::Mesh(Box::new(TriMesh::tube(vec3(*point), axis, *radius, *l, *s, rings)))
                        }
                        None => Shape::Cylinder { point: vec3(*point), axis, radius: *radius, length: *length, inside: *inside },
                    }
                }
                ShapeSpec::Mesh { file, units } => Shape::Mesh(Box::new(TriMesh::load(&base_dir.join(file), *units)?)),
            };
            w.motion.validate(&format!("{f}.motion"))?;
            out.push(Wall {
                name: w.name.clone(),
                shape,
                material: w.material.clone(),
                motion: w.motion.clone(),
                rigid: w.rigid,
                contact: w.contact.clone(),
                start: w.start.clone(),
                stop: w.stop.clone(),
            });
        }
        Ok(out)
    }
}

/// Force and torque on one wall in the last step (the reactions of its contacts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LoadCell {
    /// Force the particles exert on the wall [N].
    pub force: Vec3,
    /// Torque the particles exert on the wall about its reference point [N m]
    /// (rotation origin, else the moved shape centre).
    pub torque: Vec3,
    /// Number of contacts.
    pub contacts: usize,
}

/// One load-cell sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoadSample {
    /// Time [s].
    pub time: f64,
    /// Wall index.
    pub wall: usize,
    /// Wall displacement [m].
    pub displacement: Vec3,
    /// Wall rotation angle [rad].
    pub angle: f64,
    /// The load.
    pub load: LoadCell,
}

#[derive(Debug, Default)]
struct Shared {
    names: Vec<String>,
    loads: Vec<LoadCell>,
    poses: Vec<Pose>,
    samples: Vec<LoadSample>,
}

/// A handle on the walls' load cells and poses that stays usable after the walls were
/// given to the simulation (`Simulation::add_provider` takes them by value).
#[derive(Clone, Debug)]
pub struct WallsHandle(Arc<Mutex<Shared>>);

impl WallsHandle {
    fn with<T>(&self, f: impl FnOnce(&Shared) -> T) -> T {
        f(&self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }

    fn index(s: &Shared, name: &str) -> Option<usize> {
        s.names.iter().position(|n| n == name)
    }

    /// The load cell of wall `name` after the last step.
    pub fn load(&self, name: &str) -> Option<LoadCell> {
        self.with(|s| Self::index(s, name).and_then(|k| s.loads.get(k).copied()))
    }

    /// The pose of wall `name` after the last step.
    pub fn pose(&self, name: &str) -> Option<Pose> {
        self.with(|s| Self::index(s, name).and_then(|k| s.poses.get(k).copied()))
    }

    /// All recorded samples.
    pub fn samples(&self) -> Vec<LoadSample> {
        self.with(|s| s.samples.clone())
    }

    /// Writes the samples as CSV (atomically): time, wall, displacement, angle, force,
    /// torque, contacts; one row per wall and sample: the load-displacement curve.
    pub fn write_csv(&self, path: &Path) -> Result<(), OutputError> {
        let text = self.with(|s| {
            let mut t = String::from("time,wall,dx,dy,dz,angle,fx,fy,fz,tx,ty,tz,contacts\n");
            for x in &s.samples {
                let (d, f, m) = (x.displacement, x.load.force, x.load.torque);
                t += &format!(
                    "{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}\n",
                    x.time, s.names[x.wall], d.x, d.y, d.z, x.angle, f.x, f.y, f.z, m.x, m.y, m.z, x.load.contacts
                );
            }
            t
        });
        write_atomic(path, text.as_bytes())
    }
}

/// History of one particle-wall contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Hist {
    wall: u32,
    used: bool,
    normal: Vec3,
    state: [f64; MAX_STATE],
    /// Energy the history held after its last evaluation [J] (`ContactLaw::history_energy`),
    /// lost when the contact ends and the history is dropped.
    #[serde(default)]
    held: f64,
}

struct WallRt {
    wall: Wall,
    /// Law per particle type (None when the type has no particles).
    laws: Vec<Option<ContactLaw>>,
    e_eff: Vec<f64>,
    origin: Vec3,
    centre0: Vec3,
    pose: Pose,
    rot: Rotation3<f64>,
    tr: Vec3,
    /// The centre and, for a plane, its point and normal in the world frame at the
    /// current pose (computed once per step, not per particle).
    centre: Vec3,
    plane: Option<(Vec3, Vec3)>,
    /// When the motion's clock started (`None`: not yet), and whether it stopped.
    clock: (Option<f64>, bool),
}

impl WallRt {
    /// Moves the wall to time `t` on its own clock; before its start and after its
    /// stop it rests where it is.
    fn advance(&mut self, t: f64) {
        match self.clock {
            (Some(t0), false) => self.wall.motion.advance(&mut self.pose, t - t0),
            _ => {
                self.pose.velocity = Vec3::zeros();
                self.pose.omega = Vec3::zeros();
            }
        }
    }

    fn update_transform(&mut self) {
        self.rot = if self.pose.angle != 0.0 {
            Rotation3::from_axis_angle(&Unit::new_normalize(self.wall.motion.axis()), self.pose.angle)
        } else {
            Rotation3::identity()
        };
        self.tr = self.origin + self.pose.displacement - self.rot * self.origin;
        self.centre = self.rot * self.centre0 + self.tr;
        if let Shape::Plane { point, normal, .. } = &self.wall.shape {
            self.plane = Some((self.rot * point + self.tr, self.rot * normal));
        }
    }

    fn centre(&self) -> Vec3 {
        self.centre
    }

    /// A world point in the shape's own frame. A wall that has not turned skips the
    /// rotation: the identity's products give the same values, but for the sign of
    /// an exact zero (+0 where the component is -0), which no force depends on.
    #[inline]
    fn to_shape(&self, x: &Vec3) -> Vec3 {
        if self.pose.angle != 0.0 { self.rot.inverse() * (x - self.tr) } else { x - self.tr }
    }

    /// A point of the shape's frame in the world.
    #[inline]
    fn point_to_world(&self, p: &Vec3) -> Vec3 {
        if self.pose.angle != 0.0 { self.rot * p + self.tr } else { p + self.tr }
    }

    /// A direction of the shape's frame in the world.
    #[inline]
    fn direction_to_world(&self, n: &Vec3) -> Vec3 {
        if self.pose.angle != 0.0 { self.rot * n } else { *n }
    }

    /// Point and normal (world frame) of a plane whose laws act only on touching: the
    /// walls that the cheap skip tests may pass over.
    fn contact_only_plane(&self) -> Option<(Vec3, Vec3)> {
        self.plane.filter(|_| self.laws.iter().flatten().all(|l| !l.has_reach()))
    }

    /// Whether the wall keeps its orientation whatever happens (fixed or translating:
    /// every point of it moves by the displacement), so that a sphere that stays
    /// farther from it than the relative motion since a test cannot touch it.
    fn translates_only(&self) -> bool {
        matches!(self.wall.motion, Motion::Fixed | Motion::Linear { .. } | Motion::Schedule { .. } | Motion::Servo { .. })
            && self.pose.angle == 0.0
    }

    /// Whether a sphere of radius (plus reach) `r` at `x` could give a contact
    /// ([`touches`](Self::touches) not empty) after it and the wall moved, relative to
    /// each other, by at most `margin` (the wall without rotating). Conservative: true
    /// where unsure (meshes always).
    fn may_touch(&self, x: &Vec3, r: f64, margin: f64) -> bool {
        match &self.wall.shape {
            Shape::Plane { .. } => {
                let (p, n) = self.plane.expect("set by update_transform");
                (x - p).dot(&n) < r + margin
            }
            Shape::Cylinder { point, axis, radius, length, inside } => {
                // The axial position, the distance from the axis and so the distance to
                // the surface change by at most the motion (1-Lipschitz).
                let rel = self.to_shape(x) - point;
                let ax = rel.dot(axis);
                if let Some(l) = length
                    && (ax < -margin || ax > *l + margin)
                {
                    return false;
                }
                let rho = (rel - axis * ax).norm();
                let d = if *inside { radius - rho } else { rho - radius };
                d > -margin && d < r + margin
            }
            Shape::Mesh(_) => true,
        }
    }

    /// The contact of a sphere of radius `r` at `x` with the plane through `p` of normal
    /// `n` (world frame), if they touch.
    #[inline]
    fn plane_touch(p: &Vec3, n: &Vec3, x: &Vec3, r: f64) -> Option<Touch> {
        let mut d = (x - p).dot(n);
        if d >= r {
            return None;
        }
        if d.abs() < 1e-12 * r {
            d = 1e-12 * r;
        }
        Some(Touch { feature: Feature::Face(0), point: x - n * d, normal: *n, distance: d })
    }

    /// The contact of a sphere (world frame) with a plane or a cylinder, the shapes that
    /// give at most one (`None` for a mesh too).
    #[inline]
    fn one_touch(&self, x: &Vec3, r: f64) -> Option<Touch> {
        match &self.wall.shape {
            Shape::Plane { .. } => {
                let (p, n) = self.plane.expect("set by update_transform");
                Self::plane_touch(&p, &n, x, r)
            }
            Shape::Cylinder { point, axis, radius, length, inside } => {
                let rel = self.to_shape(x) - point;
                let ax = rel.dot(axis);
                if let Some(l) = length
                    && (ax < 0.0 || ax > *l)
                {
                    return None;
                }
                let perp = rel - axis * ax;
                let rho = perp.norm();
                if rho < 1e-12 * radius {
                    return None;
                }
                let radial = perp / rho;
                let (d, n) = if *inside { (radius - rho, -radial) } else { (rho - radius, radial) };
                if d >= r || d <= 1e-12 * r {
                    return None;
                }
                let c = point + axis * ax + radial * *radius;
                Some(Touch { feature: Feature::Face(0), point: self.point_to_world(&c), normal: self.direction_to_world(&n), distance: d })
            }
            Shape::Mesh(_) => None,
        }
    }

    /// Contacts of a sphere (world frame).
    fn touches(&self, x: &Vec3, r: f64, out: &mut Vec<Touch>) {
        match &self.wall.shape {
            Shape::Plane { .. } => {
                let (p, n) = self.plane.expect("set by update_transform");
                out.extend(Self::plane_touch(&p, &n, x, r));
            }
            Shape::Cylinder { .. } => out.extend(self.one_touch(x, r)),
            Shape::Mesh(m) => {
                let first = out.len();
                m.touches(&self.to_shape(x), r, out);
                for t in &mut out[first..] {
                    t.point = self.point_to_world(&t.point);
                    t.normal = self.direction_to_world(&t.normal);
                }
            }
        }
    }

    /// Triangles for output (world frame).
    fn draw(&self, size: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (v, t) = match &self.wall.shape {
            Shape::Plane { point, normal, size: s } => {
                let h = 0.5 * if *s > 0.0 { *s } else { size };
                let (u, w) = crate::mesh::perpendiculars(normal);
                let v = vec![point - u * h - w * h, point + u * h - w * h, point + u * h + w * h, point - u * h + w * h];
                (v, vec![[0, 1, 2], [0, 2, 3]])
            }
            Shape::Cylinder { point, axis, radius, length, .. } => {
                let l = length.unwrap_or(size);
                let base = if length.is_some() { *point } else { point - axis * (0.5 * l) };
                let m = TriMesh::tube(base, *axis, *radius, l, 48, 1);
                (m.vertices().to_vec(), m.triangles().to_vec())
            }
            Shape::Mesh(m) => (m.vertices().to_vec(), m.triangles().to_vec()),
        };
        (v.iter().map(|p| self.rot * p + self.tr).collect(), t)
    }
}

/// Per-chunk sums of the wall force pass.
#[derive(Clone, Default)]
struct Acc {
    force: Vec<Vec3>,
    torque: Vec<Vec3>,
    contacts: Vec<usize>,
    power: f64,
    dissipated: f64,
    stored: f64,
}

#[derive(Serialize, Deserialize)]
struct State {
    poses: Vec<Pose>,
    hist: Vec<Vec<Hist>>,
    energy: ProviderEnergy,
    last_step: u64,
    loads: Vec<LoadCell>,
    samples: Vec<LoadSample>,
    /// Each wall's clock: when its motion started, and whether it stopped.
    #[serde(default)]
    clocks: Vec<(Option<f64>, bool)>,
}

/// All walls of a simulation, as one force provider.
///
/// Contact: each wall yields at most one contact per smooth or convex region (see
/// [`crate::mesh`]), built into `dem_core::ContactKinematics::against_wall` (normal from
/// the surface point to the centre, lever arm = centre-to-surface distance, wall velocity
/// at the contact point including its spin) and run through the same `ContactLaw` as
/// particle pairs, built per (particle type, wall) from the pair table. History is kept
/// per (particle, wall, contact), matched from step to step by the contact normal (the
/// closest previous normal within 60 degrees), so it carries across mesh edges; it
/// follows particles through reorders and checkpoints. Forces are summed per particle and
/// in fixed chunks, so 1 and 2 threads give identical results.
///
/// The force pass: where every wall is a plane or a cylinder that keeps its orientation,
/// the particles that may reach a wall before the next list build get one entry per
/// (particle, wall) that holds the history (the flat pass), and the contacts go eight
/// at a time through the core's batch kernel where the law batches; otherwise each
/// particle's histories are matched and evaluated one contact at a time. Both give the
/// same bits.
///
/// Neighbour search: planes and cylinders are tested analytically (O(1) per particle);
/// a mesh keeps a uniform grid in its own frame (it moves rigidly with the wall, so it is
/// built once) whose cells list every triangle within the largest particle radius, so one
/// cell lookup per particle and step finds all candidates and no skin is needed.
///
/// Velocities: positions and the elastic/history terms use the step's half-kicked
/// velocities; dashpots and energy booking use the velocities predicted at the force time
/// from the last step's total force (v + F dt / 2m), the core's prediction
/// ([`StepContext::vel_pred`]), as for pairs.
pub struct Walls {
    walls: Vec<WallRt>,
    hist: Vec<Vec<Hist>>,
    energy: ProviderEnergy,
    last_step: u64,
    loads: Vec<LoadCell>,
    record_every: u64,
    draw_size: f64,
    max_velocity: f64,
    shared: Arc<Mutex<Shared>>,
    /// Per particle, which walls it may touch before the next pair-list build or
    /// before a wall has moved more than the list's margin (set at list builds when
    /// every wall is a plane or an analytic cylinder that translates at most; `None`
    /// otherwise, and then every particle takes the test of every wall each step).
    near: Option<Near>,
    /// The near particles' entries, one per (particle, wall), holding the histories
    /// instead of `hist` between list builds, when every wall is a plane or a cylinder
    /// (see [`flat`]); `None` otherwise.
    flat: Option<flat::Flat>,
    /// Whether `flat` is used (turned off to check one pass against the other).
    flat_pass: bool,
    /// The kernel and lane constants of the (wall, particle type) laws whose contacts
    /// batch on the flat pass ([`batch_plan`]).
    batched: Option<(BatchKernel, flat::Batched)>,
}

/// The particles that may touch a wall (see [`Walls::near`]): which, and the margins
/// they were marked with.
#[derive(Clone, Debug)]
struct Near {
    /// Per particle, the walls it may touch ([`wall_bit`]; 0: none).
    near: Vec<u8>,
    /// Each wall's displacement when they were marked [m].
    displacement: Vec<Vec3>,
    /// How far a wall may move from there before they are marked again [m].
    wall_margin: f64,
    /// How far a particle moves at most from its position at the last list build
    /// (half the skin) [m].
    max_move: f64,
}

impl Walls {
    /// Builds the walls for `sim`: checks each wall material against the scene's
    /// materials and interactions and builds its law for every particle type present.
    pub fn new(mut walls: Vec<Wall>, sim: &Simulation, registry: &EffectRegistry) -> Result<Self, GeometryError> {
        let scene = sim.scene();
        let table = MaterialTable::new(scene.materials.clone(), scene.interactions.clone())?;
        let p = sim.particles();
        let ntypes = scene.particle_types.len();
        let r_max = p.radius.iter().copied().fold(0.0, f64::max);
        let mut rts = Vec::new();
        for (k, w) in walls.drain(..).enumerate() {
            let f = format!("wall[{k}] ({})", w.name);
            let wm = table.index(&format!("{f}.material"), &w.material)?;
            w.motion.validate(&format!("{f}.motion"))?;
            let spec = w.contact.clone().unwrap_or_else(|| scene.contact.default.clone());
            let mut laws = Vec::new();
            let mut e_eff = Vec::new();
            for (t, ty) in scene.particle_types.iter().enumerate() {
                if !sim.type_in_use(t as u16) {
                    laws.push(None);
                    e_eff.push(f64::NAN);
                    continue;
                }
                let pm = table.index(&format!("particle_type[{t}].material"), &ty.material)?;
                let inter = table.interaction(pm, wm)?;
                let (a, b) = (&table.materials()[pm], &table.materials()[wm]);
                let pair = if w.rigid {
                    PairProperties {
                        e_eff: a.youngs() / (1.0 - a.poisson * a.poisson),
                        g_eff: a.shear() / (2.0 - a.poisson),
                        restitution: inter.restitution,
                        static_friction: inter.static_friction,
                        rolling_friction: inter.rolling_friction,
                        wall: true,
                    }
                } else {
                    PairProperties::new(a, b, inter, true)
                };
                let law = ContactLaw::build(&spec, &pair, registry, &format!("{f} contact (type {})", ty.name))?;
                if law.state_len() > MAX_STATE {
                    return Err(GeometryError::invalid(
                        format!("{f}.contact"),
                        law.state_len(),
                        format!("wall contacts hold at most {MAX_STATE} history slots; use a law with less history"),
                    ));
                }
                e_eff.push(pair.e_eff);
                laws.push(Some(law));
            }
            debug_assert_eq!(laws.len(), ntypes);
            let reach = laws.iter().flatten().map(|l| l.reach(r_max)).fold(0.0, f64::max);
            let mut wall = w;
            if let Shape::Mesh(m) = &mut wall.shape {
                m.build_grid((r_max + reach) * 1.0001);
            }
            let origin = wall.motion.origin().unwrap_or_else(|| wall.shape.centre());
            let wall_starts_now = wall.start.is_none();
            let mut rt = WallRt {
                centre0: origin,
                origin,
                wall,
                laws,
                e_eff,
                pose: Pose::default(),
                rot: Rotation3::identity(),
                tr: Vec3::zeros(),
                centre: Vec3::zeros(),
                plane: None,
                clock: (if wall_starts_now { Some(0.0) } else { None }, false),
            };
            rt.update_transform();
            rts.push(rt);
        }
        let d = sim.domain();
        let draw_size = (0..3).map(|a| d.hi[a] - d.lo[a]).fold(0.0, f64::max);
        let batched = batch_plan(&rts);
        let shared = Shared {
            names: rts.iter().map(|w| w.wall.name.clone()).collect(),
            loads: vec![LoadCell::default(); rts.len()],
            poses: rts.iter().map(|w| w.pose).collect(),
            samples: Vec::new(),
        };
        Ok(Walls {
            loads: vec![LoadCell::default(); rts.len()],
            walls: rts,
            hist: vec![Vec::new(); p.len()],
            energy: ProviderEnergy::default(),
            last_step: 0,
            record_every: 0,
            draw_size,
            max_velocity: scene.run.max_velocity,
            shared: Arc::new(Mutex::new(shared)),
            near: None,
            flat: None,
            flat_pass: true,
            batched,
        })
    }

    /// Builds walls from a walls TOML text (mesh paths relative to `base_dir`).
    pub fn from_toml(text: &str, sim: &Simulation, registry: &EffectRegistry, base_dir: &Path) -> Result<Self, GeometryError> {
        let spec = WallsSpec::from_toml(text)?;
        let d = sim.domain();
        let size = (0..3).map(|a| d.hi[a] - d.lo[a]).fold(0.0, f64::max);
        let every = spec.load_cells.every;
        Ok(Self::new(spec.walls(base_dir, size)?, sim, registry)?.record_every(every))
    }

    /// Evaluates every wall contact one at a time by its law, never eight at a time by the
    /// core's kernel (to check one against the other: the results are the same bits).
    pub fn without_batching(mut self) -> Self {
        self.batched = None;
        self
    }

    /// Keeps the wall histories per particle and visits every particle near a wall, never
    /// the flat list of (particle, wall) entries (to check one pass against the other:
    /// the forces, torques and histories are the same bits).
    pub fn without_flat_pass(mut self) -> Self {
        self.flat_pass = false;
        self
    }

    /// Records a load-cell sample of every wall every `n` steps (0: never).
    pub fn record_every(mut self, n: u64) -> Self {
        self.record_every = n;
        self
    }

    /// A handle on load cells and poses, usable after the walls are added to the simulation.
    pub fn handle(&self) -> WallsHandle {
        WallsHandle(self.shared.clone())
    }

    /// Number of walls.
    pub fn len(&self) -> usize {
        self.walls.len()
    }

    /// True when there are no walls.
    pub fn is_empty(&self) -> bool {
        self.walls.is_empty()
    }

    /// The load cells after the last force pass, in wall order.
    pub fn loads(&self) -> &[LoadCell] {
        &self.loads
    }

    /// Current contacts of a particle (dense index `i`) with all walls, for diagnostics:
    /// (wall index, surface point, normal, distance).
    pub fn touches_of(&self, particles: &Particles, i: usize) -> Vec<(usize, Touch)> {
        let mut out = Vec::new();
        let mut buf = Vec::new();
        for (k, w) in self.walls.iter().enumerate() {
            buf.clear();
            w.touches(&particles.pos[i], particles.radius[i], &mut buf);
            out.extend(buf.iter().map(|t| (k, *t)));
        }
        out
    }
}

impl Walls {
    /// Moves the flat entries' histories back into the per-particle lists (before
    /// anything reads, reorders or re-marks them).
    fn end_flat(&mut self) {
        if let Some(f) = self.flat.take() {
            self.energy.stored = self.stored_energy(Some(&f));
            self.hist.resize(f.n.max(self.hist.len()), Vec::new());
            f.write_hist(&self.walls, &mut self.hist);
        }
    }

    /// The elastic energy the wall contacts store after the last evaluation [J]: the
    /// flat entries' where they were evaluated since they were made (`flat`'s energies
    /// are computed when asked), otherwise the sum the last evaluation booked.
    fn stored_energy(&self, flat: Option<&flat::Flat>) -> f64 {
        match flat {
            Some(f) if f.evaluated => f.stored(&self.walls),
            _ => self.energy.stored,
        }
    }

    /// The flat entries for the particles marked near, after new marks, when every wall
    /// is a plane or a cylinder (at most one contact per particle) and the marks are for
    /// these particles: the histories carried over from the entries before (`old`, of
    /// the same particles) or moved in from the per-particle lists.
    fn next_flat(&mut self, particles: &Particles, old: Option<flat::Flat>) {
        let n = particles.len();
        let marked = self.near.as_ref().is_some_and(|nr| nr.near.len() == n);
        let allowed = marked && self.flat_pass && !self.walls.iter().any(|w| matches!(w.wall.shape, Shape::Mesh(_)));
        self.flat = old;
        if !allowed || self.flat.as_ref().is_some_and(|f| f.n != n) {
            self.end_flat();
        }
        if !allowed {
            return;
        }
        let near = &self.near.as_ref().expect("marked").near;
        self.flat = Some(match self.flat.take() {
            Some(f) => f.rebuild(&self.walls, particles, near),
            None => {
                self.hist.resize(n, Vec::new());
                flat::Flat::build(&self.walls, particles, near, &mut self.hist)
            }
        });
    }

    /// The particles that may touch some wall while each moves at most `particle_move`
    /// from where it is now and each wall at most `wall_margin` from its current pose
    /// (`max_move`: the list's bound, kept for marking again). `None` when a wall may
    /// rotate or is a mesh: then every particle takes every wall's test.
    fn mark_near(&self, particles: &Particles, particle_move: f64, wall_margin: f64, max_move: f64) -> Option<Near> {
        if !self.walls.iter().all(|w| w.translates_only() && !matches!(w.wall.shape, Shape::Mesh(_))) {
            return None;
        }
        let margin = (particle_move + wall_margin) * (1.0 + 1e-9);
        let near = (0..particles.len())
            .map(|i| {
                let (x, r, kind) = (particles.pos[i], particles.radius[i], particles.kind[i] as usize);
                let mut mask = 0;
                for (k, w) in self.walls.iter().enumerate() {
                    let Some(law) = w.laws.get(kind).and_then(|l| l.as_ref()) else { continue };
                    let reach = if law.has_reach() { law.reach(r) } else { 0.0 };
                    if w.may_touch(&x, r + reach + 1e-9 * r, margin) {
                        mask |= wall_bit(k);
                    }
                }
                mask
            })
            .collect();
        Some(Near { near, displacement: self.walls.iter().map(|w| w.pose.displacement).collect(), wall_margin, max_move })
    }
}

/// Wall `k`'s bit in a mask of walls: one bit for each of the first seven, and the
/// last for all the others together.
#[inline(always)]
fn wall_bit(k: usize) -> u8 {
    if k < 7 { 1 << k } else { 0x80 }
}

/// Which (wall, particle type) laws batch on the flat pass, and with which kernel: those
/// with the kernel of the first that batches (a core law, with or without a batched
/// cohesion effect), on CPUs where the kernel is vectorised. The others go one at a time.
fn batch_plan(walls: &[WallRt]) -> Option<(BatchKernel, flat::Batched)> {
    if !ContactBatch::accelerated() {
        return None;
    }
    let kernel = walls.iter().flat_map(|w| w.laws.iter().flatten()).find_map(|l| l.batch_params()).map(|(_, k)| k)?;
    let of = |l: &ContactLaw| l.batch_params().filter(|(_, k)| *k == kernel).map(|(p, _)| p);
    Some((kernel, walls.iter().map(|w| w.laws.iter().map(|l| l.as_ref().and_then(of)).collect()).collect()))
}

/// The kinematics of particle `i`'s contact `t` with wall `w`, whose surface moves with
/// `vc` there: the half-step velocities, those predicted at the force time (`pred`: the
/// particle's velocity and spin), and the springs advancing over the step's `spring_dt`.
#[inline]
fn contact_kinematics(
    p: &Particles,
    i: usize,
    t: &Touch,
    vc: &Vec3,
    w: &WallRt,
    pred: (Vec3, Vec3),
    ctx: &StepContext,
) -> ContactKinematics {
    let (v_pred, w_pred) = pred;
    let mut kin = ContactKinematics::against_wall(
        t.normal * t.distance,
        t.distance,
        p.radius[i],
        p.mass[i],
        1.0 / p.inv_inertia[i],
        &p.vel[i],
        &p.omega[i],
        vc,
        &w.pose.omega,
        ctx.dt,
    )
    .with_prediction([&v_pred, vc, &w_pred, &w.pose.omega]);
    kin.spring_dt = ctx.spring_dt;
    kin
}

/// The wall forces on particle `i`, from the walls in `mask` ([`wall_bit`]; those it
/// has a history with are added) in wall order.
#[allow(clippy::too_many_arguments)]
#[inline]
fn particle_walls(
    walls: &[WallRt],
    p: &Particles,
    i: usize,
    ctx: &StepContext,
    pred: Option<(Vec3, Vec3)>,
    mask: u8,
    f: &mut Vec3,
    tq: &mut Vec3,
    hist: &mut Vec<Hist>,
    acc: &mut Acc,
    buf: &mut Vec<Touch>,
) {
    if p.inv_mass[i] == 0.0 {
        hist.clear();
        return;
    }
    let (x, r, kind) = (p.pos[i], p.radius[i], p.kind[i] as usize);
    // Velocities predicted at the force time (v + F_last dt / 2m), as the core's pairs use
    // for velocity-dependent forces.
    let (v_pred, w_pred) = pred.unwrap_or((p.vel[i], p.omega[i]));
    let mut mask = mask;
    for h in hist.iter_mut() {
        h.used = false;
        mask |= wall_bit(h.wall as usize);
    }
    // The walls of the mask, in order: one per set bit of the first seven, then every
    // other wall if the last bit is set.
    let mut low = mask & 0x7f;
    let first = std::iter::from_fn(move || {
        let k = low.trailing_zeros() as usize;
        low &= low.wrapping_sub(1);
        (k < 7).then_some(k)
    });
    let rest = 7..if mask & 0x80 != 0 { walls.len() } else { 7 };
    for wi in first.take_while(|&k| k < walls.len()).chain(rest) {
        let w = &walls[wi];
        let Some(law) = w.laws.get(kind).and_then(|l| l.as_ref()) else { continue };
        // Effects acting beyond touching (cohesion) widen the search by their reach.
        let reach = if law.has_reach() { law.reach(r) } else { 0.0 };
        let one;
        let touches: &[Touch] = if let Some((point, normal)) = &w.plane {
            // A plane: its one contact here, without the general list.
            let Some(t) = WallRt::plane_touch(point, normal, &x, r + reach) else { continue };
            one = [t];
            &one
        } else {
            buf.clear();
            w.touches(&x, r + reach, buf);
            if buf.is_empty() {
                continue;
            }
            buf
        };
        let centre = w.centre();
        for t in touches {
            let mut best = None;
            let mut best_dot = 0.5;
            for (k, h) in hist.iter().enumerate() {
                if h.wall == wi as u32 && !h.used {
                    let d = h.normal.dot(&t.normal);
                    if d > best_dot {
                        best_dot = d;
                        best = Some(k);
                    }
                }
            }
            let k = best.unwrap_or_else(|| {
                hist.push(Hist { wall: wi as u32, used: false, normal: t.normal, state: [0.0; MAX_STATE], held: 0.0 });
                hist.len() - 1
            });
            let h = &mut hist[k];
            h.normal = t.normal;
            let vc = w.pose.velocity + w.pose.omega.cross(&(t.point - centre));
            let kin = contact_kinematics(p, i, t, &vc, w, (v_pred, w_pred), ctx);
            // A fixed-state evaluation (set-up) holds the springs, and keeps the history
            // as it was where the cap clips a spring for the force (as the pairs do).
            let kept = (ctx.spring_dt == 0.0).then_some(h.state);
            let st = &mut h.state[..law.state_len()];
            let load = law.evaluate(&kin, st);
            if !load.active {
                // Apart (a law with reach): the history is zeroed, and what it held is
                // lost now, not when the entry is dropped (another touch may take it).
                acc.dissipated += std::mem::take(&mut h.held);
                continue;
            }
            if let Some(kept) = kept {
                h.state = kept;
            }
            let st = &h.state[..law.state_len()];
            h.used = true;
            let fc = kin.normal * load.normal_force() + load.tangential;
            let nxt = kin.normal.cross(&load.tangential);
            let tc = load.rolling_torque - nxt * kin.lever_i;
            *f += fc;
            *tq += tc;
            acc.force[wi] -= fc;
            acc.torque[wi] += (t.point - centre).cross(&(-fc)) - load.rolling_torque;
            acc.contacts[wi] += 1;
            acc.power += fc.dot(&vc) + load.rolling_torque.dot(&w.pose.omega);
            acc.dissipated += load.damping_loss + load.friction_loss;
            let (stored, held) = law.energies(&kin, st, &load);
            acc.stored += stored;
            h.held = held;
        }
    }
    // Contacts that ended: what their springs held at the last step is lost.
    acc.dissipated += hist.iter().filter(|h| !h.used).map(|h| h.held).sum::<f64>();
    hist.retain(|h| h.used);
}

impl ForceProvider for Walls {
    fn name(&self) -> &str {
        "walls"
    }

    fn on_reorder(&mut self, order: &[u32], _particles: &Particles) {
        self.end_flat();
        self.near = None;
        // Moved, not copied (`order` names each kept particle once).
        let mut old = std::mem::take(&mut self.hist);
        self.hist = order.iter().map(|&o| old.get_mut(o as usize).map(std::mem::take).unwrap_or_default()).collect();
    }

    /// Marks the particles that may reach a wall before the next list build, or before
    /// a wall has moved `max_move` from where it is now: those closer to some wall than
    /// their radius, their law's reach and the motion of both (`max_move` each, and a
    /// relative margin for rounding). The others need no test at all until then
    /// (LIGGGHTS keeps a neighbour list for its walls the same way). For planes and
    /// analytic cylinders, fixed or translating (a tube that lifts); a wall that has
    /// moved farther has the particles marked again in `add_forces`.
    fn on_list_build(&mut self, particles: &Particles, max_move: f64) {
        let old = self.flat.take();
        for w in &mut self.walls {
            w.update_transform();
        }
        self.near = self.mark_near(particles, max_move, max_move, max_move);
        self.next_flat(particles, old);
    }

    fn stable_time_step(&self, particles: &Particles) -> Option<(f64, String)> {
        let mut best: Option<(f64, String)> = None;
        for w in &self.walls {
            for i in 0..particles.len() {
                let e = w.e_eff.get(particles.kind[i] as usize).copied().unwrap_or(f64::NAN);
                if !e.is_finite() || particles.inv_mass[i] == 0.0 {
                    continue;
                }
                let t = dem_core::timestep::hertz_time(particles.mass[i], particles.radius[i], e, self.max_velocity);
                if best.as_ref().is_none_or(|b| t < b.0) {
                    best = Some((t, format!("Hertz collision time against wall `{}`", w.wall.name)));
                }
            }
        }
        best
    }

    fn add_forces(&mut self, ctx: &StepContext, particles: &Particles, force: &mut [Vec3], torque: &mut [Vec3]) -> Result<(), RunError> {
        for w in &mut self.walls {
            w.advance(ctx.time);
            w.update_transform();
        }
        // A wall that moved farther than the margin the particles were marked with:
        // mark them again from here. Each particle is within `max_move` of where it was
        // at the list build and stays so until the next, so within twice that of here.
        if let Some(nr) = &self.near
            && self
                .walls
                .iter()
                .zip(&nr.displacement)
                .any(|(w, d0)| !w.translates_only() || (w.pose.displacement - d0).norm() > nr.wall_margin)
        {
            let (m, wall) = (nr.max_move, nr.wall_margin);
            let old = self.flat.take();
            self.near = self.mark_near(particles, 2.0 * m, wall, m);
            self.next_flat(particles, old);
        }
        let n = particles.len();
        if self.flat.as_ref().is_some_and(|f| f.n != n) {
            self.end_flat();
        }
        self.hist.resize(n, Vec::new());
        let nw = self.walls.len();
        let walls = &self.walls;
        let dt = ctx.dt;
        let (vp, wp) = (ctx.vel_pred, ctx.omega_pred);
        let have_pred = vp.len() == n && wp.len() == n;
        let zero = Acc { force: vec![Vec3::zeros(); nw], torque: vec![Vec3::zeros(); nw], contacts: vec![0; nw], ..Default::default() };
        let accs: Vec<Acc> = if let Some(fl) = self.flat.as_mut() {
            // The flat entries (every wall a plane or a cylinder): see `flat`.
            let batched = self.batched.as_ref().map(|(k, b)| (*k, b));
            let pred = have_pred.then_some((vp, wp));
            force
                .par_chunks_mut(CHUNK)
                .zip(torque.par_chunks_mut(CHUNK))
                .zip(fl.chunks.par_iter_mut())
                .enumerate()
                .with_max_len(1)
                .map(|(b, ((fs, ts), chunk))| {
                    let pass = flat::ChunkPass {
                        walls,
                        p: particles,
                        ctx,
                        pred,
                        first: b * CHUNK,
                        force: fs,
                        torque: ts,
                        acc: zero.clone(),
                        batched,
                    };
                    pass.run(chunk)
                })
                .collect()
        } else {
            // When every wall is a plane with a contact-only law, a particle without wall
            // history that is farther than its radius from every plane has nothing to do:
            // that test, in one tight loop, skips most particles.
            let planes: Option<Vec<(Vec3, Vec3)>> = walls.iter().map(WallRt::contact_only_plane).collect();
            let (pos, radius) = (&particles.pos, &particles.radius);
            let near = self.near.as_ref().map(|v| v.near.as_slice()).filter(|v| v.len() == n);
            force
                .par_chunks_mut(CHUNK)
                .zip(torque.par_chunks_mut(CHUNK))
                .zip(self.hist.par_chunks_mut(CHUNK))
                .enumerate()
                .with_max_len(1)
                .map(|(b, ((fs, ts), hs))| {
                    let mut acc = zero.clone();
                    let mut buf = Vec::new();
                    // The chunk's positions and radii as slices of its length, and the plane test
                    // before the history test: no index checks in the test every particle takes
                    // (17 % fewer instructions in the wall pass of the five-plane bed).
                    let rows = b * CHUNK..b * CHUNK + fs.len();
                    let near = near.map(|v| &v[rows.clone()]);
                    let (pos, radius) = (&pos[rows.clone()], &radius[rows]);
                    for o in 0..fs.len() {
                        let i = b * CHUNK + o;
                        let mut mask = u8::MAX;
                        if let Some(near) = near {
                            // Far from every wall since the last list build: nothing to do.
                            mask = near[o];
                            if mask == 0 && hs[o].is_empty() {
                                continue;
                            }
                        } else if let Some(planes) = &planes {
                            let (x, r) = (pos[o], radius[o]);
                            if planes.iter().all(|(point, normal)| (x - point).dot(normal) >= r) && hs[o].is_empty() {
                                continue;
                            }
                        }
                        let pred = if have_pred { Some((vp[i], wp[i])) } else { None };
                        particle_walls(walls, particles, i, ctx, pred, mask, &mut fs[o], &mut ts[o], &mut hs[o], &mut acc, &mut buf);
                    }
                    acc
                })
                .collect()
        };
        let mut total = zero;
        for a in &accs {
            for k in 0..nw {
                total.force[k] += a.force[k];
                total.torque[k] += a.torque[k];
                total.contacts[k] += a.contacts[k];
            }
            total.power += a.power;
            total.dissipated += a.dissipated;
            total.stored += a.stored;
        }
        for k in 0..nw {
            self.loads[k] = LoadCell { force: total.force[k], torque: total.torque[k], contacts: total.contacts[k] };
        }
        // On the flat pass the stored energy is the entries', computed when asked.
        self.energy.stored = total.stored;
        if let Some(f) = self.flat.as_mut() {
            (f.evaluated, f.dt) = (true, dt);
        }
        // Losses and work are booked once per step, by the evaluation that advances it
        // (not by one at a fixed state: set-up, a provider added, a particle moved).
        if ctx.spring_dt > 0.0 && ctx.step > self.last_step {
            self.last_step = ctx.step;
            self.energy.work_in += total.power * dt;
            self.energy.dissipated += total.dissipated;
        }
        Ok(())
    }

    fn after_step(&mut self, ctx: &StepContext, _particles: &Particles) -> Result<(), RunError> {
        for (k, w) in self.walls.iter_mut().enumerate() {
            w.wall.motion.servo_update(&mut w.pose, &self.loads[k].force);
        }
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.loads.clone_from(&self.loads);
        s.poses = self.walls.iter().map(|w| w.pose).collect();
        if self.record_every > 0 && ctx.step.is_multiple_of(self.record_every) {
            for (k, w) in self.walls.iter().enumerate() {
                s.samples.push(LoadSample {
                    time: ctx.time,
                    wall: k,
                    displacement: w.pose.displacement,
                    angle: w.pose.angle,
                    load: self.loads[k],
                });
            }
        }
        Ok(())
    }

    fn energy(&self) -> ProviderEnergy {
        ProviderEnergy { stored: self.stored_energy(self.flat.as_ref()), ..self.energy }
    }

    fn on_stage(&mut self, stage: &str, time: f64) {
        for w in &mut self.walls {
            if w.wall.start.as_deref() == Some(stage) {
                w.clock.0 = Some(time);
            }
            if w.wall.stop.as_deref() == Some(stage) {
                w.clock.1 = true;
            }
        }
    }

    /// `wall.<name>.displacement` (its norm, [m]), `.displacement_x|y|z`, `.force`
    /// (the load's norm, [N]), `.force_x|y|z` and `.contacts`.
    fn observe(&self, quantity: &str) -> Option<f64> {
        let rest = quantity.strip_prefix("wall.")?;
        let (name, what) = rest.rsplit_once('.')?;
        let k = self.walls.iter().position(|w| w.wall.name == name)?;
        let (d, f) = (self.walls[k].pose.displacement, self.loads[k].force);
        Some(match what {
            "displacement" => d.norm(),
            "displacement_x" => d.x,
            "displacement_y" => d.y,
            "displacement_z" => d.z,
            "force" => f.norm(),
            "force_x" => f.x,
            "force_y" => f.y,
            "force_z" => f.z,
            "contacts" => self.loads[k].contacts as f64,
            _ => return None,
        })
    }

    fn observables(&self) -> Vec<String> {
        let parts =
            ["displacement", "displacement_x", "displacement_y", "displacement_z", "force", "force_x", "force_y", "force_z", "contacts"];
        self.walls.iter().flat_map(|w| parts.iter().map(move |p| format!("wall.{}.{p}", w.wall.name))).collect()
    }

    fn frames(&self, _particles: &Particles) -> Vec<(String, Frame)> {
        let mut points = Vec::new();
        let mut tris = Vec::new();
        let (mut wall_id, mut wall_force) = (Vec::new(), Vec::new());
        for (k, w) in self.walls.iter().enumerate() {
            let (v, t) = w.draw(self.draw_size);
            let base = points.len() as u32;
            points.extend(v.iter().map(arr3));
            for tri in t {
                tris.push(tri.map(|i| i + base));
                wall_id.push(k as f64);
                wall_force.push(arr3(&self.loads[k].force));
            }
        }
        let frame = Frame {
            points,
            cells: Cells::Triangles(tris),
            point_fields: Vec::new(),
            cell_fields: vec![Field::new("wall", FieldData::Scalars(wall_id)), Field::new("wall_force", FieldData::Vectors(wall_force))],
        };
        vec![("walls".into(), frame)]
    }

    fn checkpoint(&self) -> Result<dem_core::provider::ProviderState, String> {
        let mut hist = self.hist.clone();
        if let Some(f) = &self.flat {
            hist.resize(f.n, Vec::new());
            f.write_hist(&self.walls, &mut hist);
        }
        let s = State {
            poses: self.walls.iter().map(|w| w.pose).collect(),
            hist,
            energy: self.energy(),
            last_step: self.last_step,
            loads: self.loads.clone(),
            samples: self.handle().samples(),
            clocks: self.walls.iter().map(|w| w.clock).collect(),
        };
        dem_core::provider::ProviderState::encode(&s).map_err(|e| format!("walls state: {e}"))
    }

    fn restore(&mut self, state: &dem_core::provider::ProviderState, particles: &Particles) -> Result<(), String> {
        let s: State =
            state.decode().map_err(|e| format!("walls state unreadable ({e}); the checkpoint is damaged or from another version"))?;
        let (nw, n) = (self.walls.len(), particles.len());
        if s.poses.len() != nw || s.loads.len() != nw {
            return Err(format!(
                "checkpoint has {} wall poses and {} load cells, this simulation {nw} walls; add the same walls before restoring",
                s.poses.len(),
                s.loads.len()
            ));
        }
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        if let Some(k) = s.poses.iter().position(|p| {
            ![p.time, p.angle].iter().all(|c| c.is_finite()) || !finite(&p.displacement) || !finite(&p.velocity) || !finite(&p.omega)
        }) {
            return Err(format!("wall {k} has a pose that is not finite: the checkpoint is damaged"));
        }
        if s.hist.len() != n {
            return Err(format!(
                "wall contact histories for {} particles, the checkpoint holds {n}: the checkpoint is damaged",
                s.hist.len()
            ));
        }
        for (i, hs) in s.hist.iter().enumerate() {
            if let Some(h) = hs
                .iter()
                .find(|h| h.wall as usize >= nw || !finite(&h.normal) || !h.state.iter().all(|x| x.is_finite()) || !h.held.is_finite())
            {
                return Err(format!(
                    "the wall history of particle index {i} names wall {} of {nw} or holds a value that is not finite: the checkpoint is damaged",
                    h.wall
                ));
            }
        }
        if ![s.energy.stored, s.energy.dissipated, s.energy.work_in].iter().all(|x| x.is_finite()) {
            return Err("walls energy is not finite: the checkpoint is damaged".into());
        }
        if !(s.clocks.is_empty() || s.clocks.len() == nw) {
            return Err(format!("checkpoint has {} wall clocks for {nw} walls: the checkpoint is damaged", s.clocks.len()));
        }
        for (w, c) in self.walls.iter_mut().zip(&s.clocks) {
            w.clock = *c;
        }
        for (w, p) in self.walls.iter_mut().zip(&s.poses) {
            w.pose = *p;
            w.update_transform();
        }
        // Which particles are near is known again at the next list build.
        self.near = None;
        self.flat = None;
        self.hist = s.hist;
        self.energy = s.energy;
        self.last_step = s.last_step;
        self.loads = s.loads;
        let mut sh = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        sh.samples = s.samples;
        sh.loads.clone_from(&self.loads);
        sh.poses = self.walls.iter().map(|w| w.pose).collect();
        Ok(())
    }
}
