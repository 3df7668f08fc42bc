//! Triangle meshes: loading (STL ASCII and binary, OBJ), welding, topology, a uniform
//! grid for neighbour search, and the sphere-mesh contact rule.
//!
//! # Contact rule (one contact per smooth or convex region)
//!
//! For a sphere, every triangle of the grid cell holding its centre is projected on with
//! parry (`Triangle::project_local_point_and_get_location`), which also says whether the
//! closest point lies inside the face, on an edge or on a vertex. A face contact is always
//! kept. An edge or vertex contact is kept only when it is a *local minimum* of the
//! distance over the whole mesh, i.e. when the sphere centre lies in the feature's outer
//! normal cone (the idea of Hu et al. 2013 and of Kremmer & Favier 2001, as LIGGGHTS
//! handles meshes):
//!
//! * edge: for every other triangle sharing the edge, the direction from the closest point
//!   to the centre must not point into that triangle (n . w <= 0, w the in-plane unit
//!   vector perpendicular to the edge pointing into the triangle);
//! * vertex: the direction must not point along any edge leaving the vertex (n . u <= 0).
//!
//! Several triangles reporting the same edge or vertex give one contact, and contacts
//! whose points coincide (within 1e-7 r) are merged. So a sphere over two coplanar
//! triangles, an edge or a vertex of a flat or convex region gets exactly one contact with
//! the same normal and overlap as on the analytic plane, while a sphere in a concave
//! corner gets one contact per face it touches.

use crate::error::GeometryError;
use dem_core::Vec3;
use parry3d_f64::query::PointQueryWithLocation;
use parry3d_f64::shape::{Triangle, TrianglePointLocation};
use std::collections::HashMap;
use std::path::Path;

/// Units of the coordinates of a mesh file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Metres.
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl Units {
    /// Metres per unit.
    pub fn scale(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }
}

/// Which feature of the mesh a contact point lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Feature {
    /// Inside triangle `t`.
    Face(u32),
    /// On edge `e` (welded edge index).
    Edge(u32),
    /// On vertex `v` (welded vertex index).
    Vertex(u32),
}

/// One contact candidate between a sphere and a surface (in the surface's frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    /// The feature the closest point lies on (meshes; `Face(0)` for analytic shapes).
    pub feature: Feature,
    /// Closest surface point [m].
    pub point: Vec3,
    /// Unit normal from the surface to the sphere centre.
    pub normal: Vec3,
    /// Distance from the surface point to the centre [m].
    pub distance: f64,
}

/// A uniform grid of triangle indices (CSR), each triangle listed in every cell its
/// bounding box expanded by `margin` overlaps, so one cell lookup finds every triangle
/// within `margin` of a point.
#[derive(Clone, Debug, Default)]
struct TriGrid {
    lo: Vec3,
    h: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    margin: f64,
}

impl TriGrid {
    fn cell_of(&self, x: &Vec3) -> Option<usize> {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let f = ((x[a] - self.lo[a]) / self.h).floor();
            if !(f >= 0.0 && f < self.dims[a] as f64) {
                return None;
            }
            c[a] = f as usize;
        }
        Some((c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0])
    }

    fn query(&self, x: &Vec3) -> &[u32] {
        match self.cell_of(x) {
            Some(c) => &self.items[self.start[c] as usize..self.start[c + 1] as usize],
            None => &[],
        }
    }
}

/// A triangle mesh with welded vertices, edge and vertex adjacency and a search grid.
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    vertices: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    /// Per triangle, the welded edge of its local edges AB, BC, AC (parry's order).
    tri_edges: Vec<[u32; 3]>,
    /// Per triangle and local edge, the in-plane unit vector perpendicular to the edge,
    /// pointing into the triangle.
    inward: Vec<[Vec3; 3]>,
    /// Triangles of each edge (CSR).
    edge_start: Vec<u32>,
    edge_tris: Vec<u32>,
    /// Neighbour vertices of each vertex (CSR).
    vert_start: Vec<u32>,
    vert_nbrs: Vec<u32>,
    /// Bounding box of each triangle, for a cheap rejection before the projection.
    tri_lo: Vec<Vec3>,
    tri_hi: Vec<Vec3>,
    grid: TriGrid,
}

const EDGE_LOCAL: [[usize; 2]; 3] = [[0, 1], [1, 2], [0, 2]];

impl TriMesh {
    /// Builds a mesh from triangle corner positions [m]. Identical positions are welded;
    /// degenerate (zero-area) triangles are dropped.
    pub fn from_triangles(tris: &[[Vec3; 3]]) -> Self {
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for t in tris {
            let area2 = (t[1] - t[0]).cross(&(t[2] - t[0])).norm();
            let scale = (t[1] - t[0]).norm().max((t[2] - t[0]).norm()).max(f64::MIN_POSITIVE);
            if !area2.is_finite() || area2 <= 1e-12 * scale * scale {
                continue;
            }
            let mut ids = [0u32; 3];
            for (k, p) in t.iter().enumerate() {
                let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
                ids[k] = *index.entry(key).or_insert_with(|| {
                    vertices.push(*p);
                    (vertices.len() - 1) as u32
                });
            }
            if ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2] {
                triangles.push(ids);
            }
        }
        Self::indexed(vertices, triangles)
    }

    /// Builds a mesh from vertices [m] and triangles (indices into `vertices`). An index
    /// out of range, a non-finite vertex or a degenerate (zero-area) triangle, which
    /// would have no normal, is an error naming it.
    ///
    /// ```
    /// use dem_geometry::TriMesh;
    /// use dem_core::Vec3;
    /// let v = vec![Vec3::zeros(), Vec3::x(), Vec3::y()];
    /// assert!(TriMesh::from_indexed(v.clone(), vec![[0, 1, 2]]).is_ok());
    /// assert!(TriMesh::from_indexed(v.clone(), vec![[0, 1, 3]]).unwrap_err().to_string().contains("triangles[0]"));
    /// assert!(TriMesh::from_indexed(v, vec![[0, 1, 1]]).is_err());
    /// ```
    pub fn from_indexed(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self, GeometryError> {
        for (k, v) in vertices.iter().enumerate() {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(GeometryError::invalid(format!("vertices[{k}]"), format!("{:?}", [v.x, v.y, v.z]), "must be finite"));
            }
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= vertices.len()) {
                return Err(GeometryError::invalid(
                    format!("triangles[{t}]"),
                    format!("{tri:?}"),
                    format!("index {i} is out of range: there are {} vertices (indices from 0)", vertices.len()),
                ));
            }
            let p = tri.map(|i| vertices[i as usize]);
            let area2 = (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
            let scale = (p[1] - p[0]).norm().max((p[2] - p[0]).norm());
            if area2.is_nan() || area2 <= 1e-12 * scale * scale {
                return Err(GeometryError::invalid(
                    format!("triangles[{t}]"),
                    format!("{tri:?}"),
                    "is degenerate (zero area: repeated or collinear corners) and has no normal; drop it",
                ));
            }
        }
        Ok(Self::indexed(vertices, triangles))
    }

    /// [`from_indexed`](Self::from_indexed) for triangles known to be valid.
    fn indexed(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        let nv = vertices.len();
        let mut normals = Vec::with_capacity(triangles.len());
        let mut inward = Vec::with_capacity(triangles.len());
        let mut edge_map: HashMap<(u32, u32), u32> = HashMap::new();
        let mut tri_edges = Vec::with_capacity(triangles.len());
        let mut edge_list: Vec<Vec<u32>> = Vec::new();
        let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); nv];
        for (t, tri) in triangles.iter().enumerate() {
            let p = tri.map(|i| vertices[i as usize]);
            let n = (p[1] - p[0]).cross(&(p[2] - p[0])).normalize();
            normals.push(n);
            let mut w = [Vec3::zeros(); 3];
            let mut ids = [0u32; 3];
            for (k, [a, b]) in EDGE_LOCAL.iter().enumerate() {
                let opp = 3 - a - b;
                let e = (p[*b] - p[*a]).normalize();
                let d = p[opp] - p[*a];
                w[k] = (d - e * e.dot(&d)).normalize();
                let (va, vb) = (tri[*a].min(tri[*b]), tri[*a].max(tri[*b]));
                let id = *edge_map.entry((va, vb)).or_insert_with(|| {
                    edge_list.push(Vec::new());
                    nbrs[va as usize].push(vb);
                    nbrs[vb as usize].push(va);
                    (edge_list.len() - 1) as u32
                });
                edge_list[id as usize].push(t as u32);
                ids[k] = id;
            }
            inward.push(w);
            tri_edges.push(ids);
        }
        let (edge_start, edge_tris) = csr(&edge_list);
        let (vert_start, vert_nbrs) = csr(&nbrs);
        let tri_lo = triangles.iter().map(|t| t.map(|i| vertices[i as usize])).map(|p| p[0].inf(&p[1]).inf(&p[2])).collect();
        let tri_hi = triangles.iter().map(|t| t.map(|i| vertices[i as usize])).map(|p| p[0].sup(&p[1]).sup(&p[2])).collect();
        TriMesh {
            vertices,
            triangles,
            normals,
            tri_edges,
            inward,
            edge_start,
            edge_tris,
            vert_start,
            vert_nbrs,
            tri_lo,
            tri_hi,
            grid: TriGrid::default(),
        }
    }

    /// Reads an STL (ASCII or binary) or OBJ file, by extension, scaling by `units`.
    /// Errors name the file and the line.
    pub fn load(path: &Path, units: Units) -> Result<Self, GeometryError> {
        let bytes = std::fs::read(path).map_err(|source| GeometryError::Io { path: path.into(), source })?;
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let tris = match ext.as_str() {
            "stl" => parse_stl(&bytes, path)?,
            "obj" => parse_obj(&bytes, path)?,
            _ => {
                return Err(GeometryError::Mesh {
                    path: path.into(),
                    line: 0,
                    message: "unknown mesh format: use a .stl (ASCII or binary) or .obj file".into(),
                });
            }
        };
        let s = units.scale();
        let tris: Vec<[Vec3; 3]> = tris.iter().map(|t| t.map(|p| p * s)).collect();
        let mesh = Self::from_triangles(&tris);
        if mesh.triangles.is_empty() {
            return Err(GeometryError::Mesh { path: path.into(), line: 0, message: "the file holds no (non-degenerate) triangle".into() });
        }
        Ok(mesh)
    }

    /// A flat rectangular plate in the plane z = `z`, from `lo` to `hi` in x and y,
    /// split into `nx` x `ny` squares of two triangles each (normal +z).
    pub fn plate(lo: [f64; 2], hi: [f64; 2], z: f64, nx: usize, ny: usize) -> Self {
        let (nx, ny) = (nx.max(1), ny.max(1));
        let mut v = Vec::new();
        for j in 0..=ny {
            for i in 0..=nx {
                let x = lo[0] + (hi[0] - lo[0]) * i as f64 / nx as f64;
                let y = lo[1] + (hi[1] - lo[1]) * j as f64 / ny as f64;
                v.push(Vec3::new(x, y, z));
            }
        }
        let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
        let mut t = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        Self::indexed(v, t)
    }

    /// An open tube (no end caps): axis from `base` along unit `axis`, `radius`,
    /// `length`, `segments` around and `rings` along.
    pub fn tube(base: Vec3, axis: Vec3, radius: f64, length: f64, segments: usize, rings: usize) -> Self {
        let a = axis.normalize();
        let (u, w) = perpendiculars(&a);
        let (segments, rings) = (segments.max(3), rings.max(1));
        let mut v = Vec::new();
        for r in 0..=rings {
            for s in 0..segments {
                let phi = 2.0 * std::f64::consts::PI * s as f64 / segments as f64;
                v.push(base + a * (length * r as f64 / rings as f64) + (u * phi.cos() + w * phi.sin()) * radius);
            }
        }
        let id = |r: usize, s: usize| (r * segments + s % segments) as u32;
        let mut t = Vec::new();
        for r in 0..rings {
            for s in 0..segments {
                t.push([id(r, s), id(r, s + 1), id(r + 1, s + 1)]);
                t.push([id(r, s), id(r + 1, s + 1), id(r + 1, s)]);
            }
        }
        Self::indexed(v, t)
    }

    /// A closed box from `lo` to `hi` (12 triangles, outward normals).
    pub fn cuboid(lo: Vec3, hi: Vec3) -> Self {
        let c = |i: usize| {
            Vec3::new(if i & 1 == 0 { lo.x } else { hi.x }, if i & 2 == 0 { lo.y } else { hi.y }, if i & 4 == 0 { lo.z } else { hi.z })
        };
        let v: Vec<Vec3> = (0..8).map(c).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        Self::indexed(v, t)
    }

    /// Welded vertices [m].
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// Triangles (vertex indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of welded edges.
    pub fn num_edges(&self) -> usize {
        self.edge_start.len().saturating_sub(1)
    }

    /// Unit normal of triangle `t` (right-hand rule on its corners).
    pub fn normal(&self, t: usize) -> Vec3 {
        self.normals[t]
    }

    /// Axis-aligned bounds (lo, hi) [m].
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }

    /// Builds the search grid for spheres of radius up to `margin` [m].
    pub fn build_grid(&mut self, margin: f64) {
        let (lo, hi) = self.bounds();
        let lo = lo - Vec3::repeat(margin * 1.01);
        let hi = hi + Vec3::repeat(margin * 1.01);
        let mean_extent = if self.triangles.is_empty() {
            1.0
        } else {
            self.triangles
                .iter()
                .map(|t| {
                    let p = t.map(|i| self.vertices[i as usize]);
                    (p[0].sup(&p[1]).sup(&p[2]) - p[0].inf(&p[1]).inf(&p[2])).max()
                })
                .sum::<f64>()
                / self.triangles.len() as f64
        };
        let mut h = (0.5 * mean_extent).max(margin).max(1e-9);
        let dims = |h: f64| [0, 1, 2].map(|a| (((hi[a] - lo[a]) / h).ceil() as usize).max(1));
        let mut d = dims(h);
        while (d[0] as f64) * (d[1] as f64) * (d[2] as f64) > 4.0e6 {
            h *= 1.25;
            d = dims(h);
        }
        let ncell = d[0] * d[1] * d[2];
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); ncell];
        for (t, tri) in self.triangles.iter().enumerate() {
            let p = tri.map(|i| self.vertices[i as usize]);
            let tlo = p[0].inf(&p[1]).inf(&p[2]) - Vec3::repeat(margin);
            let thi = p[0].sup(&p[1]).sup(&p[2]) + Vec3::repeat(margin);
            let c0 = [0, 1, 2].map(|a| (((tlo[a] - lo[a]) / h).floor().max(0.0) as usize).min(d[a] - 1));
            let c1 = [0, 1, 2].map(|a| (((thi[a] - lo[a]) / h).floor().max(0.0) as usize).min(d[a] - 1));
            for z in c0[2]..=c1[2] {
                for y in c0[1]..=c1[1] {
                    for x in c0[0]..=c1[0] {
                        lists[(z * d[1] + y) * d[0] + x].push(t as u32);
                    }
                }
            }
        }
        let (start, items) = csr(&lists);
        self.grid = TriGrid { lo, h, dims: d, start, items, margin };
    }

    /// The contacts of a sphere (centre `x`, radius `r`, in the mesh frame) under the
    /// rule of the module documentation, appended to `out`.
    pub fn touches(&self, x: &Vec3, r: f64, out: &mut Vec<Touch>) {
        let first = out.len();
        let all: Vec<u32>;
        let cands: &[u32] = if self.grid.start.is_empty() || r > self.grid.margin {
            all = (0..self.triangles.len() as u32).collect();
            &all
        } else {
            self.grid.query(x)
        };
        const TOL: f64 = 1e-8;
        let px = parry3d_f64::math::Point::from(*x);
        for &t in cands {
            let (lo, hi) = (&self.tri_lo[t as usize], &self.tri_hi[t as usize]);
            if (0..3).any(|a| x[a] < lo[a] - r || x[a] > hi[a] + r) {
                continue;
            }
            let tri = self.triangles[t as usize];
            let p = tri.map(|i| self.vertices[i as usize]);
            let n = self.normals[t as usize];
            if (x - p[0]).dot(&n).abs() >= r {
                continue;
            }
            let shape = Triangle::new(p[0].into(), p[1].into(), p[2].into());
            let (proj, loc) = shape.project_local_point_and_get_location(&px, false);
            let c = proj.point.coords;
            let d = (x - c).norm();
            if d >= r || d <= 1e-12 * r {
                continue;
            }
            let nrm = (x - c) / d;
            let feature = match loc {
                TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => Feature::Face(t),
                TrianglePointLocation::OnEdge(k, _) => {
                    let e = self.tri_edges[t as usize][k as usize];
                    let ok = self.edge_tris[self.edge_start[e as usize] as usize..self.edge_start[e as usize + 1] as usize]
                        .iter()
                        .filter(|&&o| o != t)
                        .all(|&o| {
                            let kk = self.tri_edges[o as usize].iter().position(|&x| x == e).unwrap_or(0);
                            nrm.dot(&self.inward[o as usize][kk]) <= TOL
                        });
                    if !ok {
                        continue;
                    }
                    Feature::Edge(e)
                }
                TrianglePointLocation::OnVertex(k) => {
                    let v = tri[k as usize] as usize;
                    let ok = self.vert_nbrs[self.vert_start[v] as usize..self.vert_start[v + 1] as usize].iter().all(|&u| {
                        let dir = (self.vertices[u as usize] - self.vertices[v]).normalize();
                        nrm.dot(&dir) <= TOL
                    });
                    if !ok {
                        continue;
                    }
                    Feature::Vertex(v as u32)
                }
            };
            out.push(Touch { feature, point: c, normal: nrm, distance: d });
        }
        // Same feature from several triangles, or coincident points: one contact.
        let found = &mut out[first..];
        found.sort_by_key(|a| a.feature);
        let mut kept: Vec<Touch> = Vec::with_capacity(found.len());
        for t in found.iter() {
            if kept.iter().any(|k| k.feature == t.feature || (k.point - t.point).norm() < 1e-7 * r) {
                continue;
            }
            kept.push(*t);
        }
        out.truncate(first);
        out.extend(kept);
    }
}

fn csr(lists: &[Vec<u32>]) -> (Vec<u32>, Vec<u32>) {
    let mut start = Vec::with_capacity(lists.len() + 1);
    let mut items = Vec::new();
    start.push(0);
    for l in lists {
        items.extend_from_slice(l);
        start.push(items.len() as u32);
    }
    (start, items)
}

/// Two unit vectors perpendicular to unit `a` and to each other.
pub(crate) fn perpendiculars(a: &Vec3) -> (Vec3, Vec3) {
    let t = if a.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let u = a.cross(&t).normalize();
    (u, a.cross(&u))
}

fn mesh_err(path: &Path, line: usize, message: impl Into<String>) -> GeometryError {
    GeometryError::Mesh { path: path.into(), line, message: message.into() }
}

fn parse_f(tok: Option<&str>, path: &Path, line: usize, what: &str) -> Result<f64, GeometryError> {
    let s = tok.ok_or_else(|| mesh_err(path, line, format!("{what}: expected three coordinates")))?;
    let v: f64 = s.parse().map_err(|_| mesh_err(path, line, format!("{what}: {} is not a number", shown(s))))?;
    if !v.is_finite() {
        return Err(mesh_err(path, line, format!("{what}: {} is not finite", shown(s))));
    }
    Ok(v)
}

/// A token of a file for a message: quoted, control characters (NUL ...) escaped, and
/// cut after 40 characters.
fn shown(s: &str) -> String {
    let mut out: String = s.chars().take(40).flat_map(char::escape_debug).collect();
    if s.chars().count() > 40 {
        out.push_str("...");
    }
    format!("`{out}`")
}

/// Parses STL, binary or ASCII (binary when the size matches 84 + 50 n bytes).
pub fn parse_stl(bytes: &[u8], path: &Path) -> Result<Vec<[Vec3; 3]>, GeometryError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        let binary = bytes.len() == 84 + 50 * n;
        if binary && !(bytes.starts_with(b"solid") && std::str::from_utf8(bytes).is_ok_and(|s| s.contains("facet"))) {
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let b = &bytes[84 + 50 * k..84 + 50 * (k + 1)];
                let f = |o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]) as f64;
                let p = |v: usize| Vec3::new(f(12 + 12 * v), f(16 + 12 * v), f(20 + 12 * v));
                let t = [p(0), p(1), p(2)];
                if !t.iter().all(|v| v.iter().all(|c| c.is_finite())) {
                    return Err(mesh_err(path, 0, format!("binary STL triangle {k} has a non-finite coordinate")));
                }
                out.push(t);
            }
            return Ok(out);
        }
        if !bytes.starts_with(b"solid") {
            return Err(mesh_err(
                path,
                0,
                format!(
                    "a binary STL (it does not start with `solid`) whose header counts {n} triangles, which take {} bytes, but the file has {}: it is truncated or not an STL; re-export it",
                    84 + 50 * n as u64,
                    bytes.len()
                ),
            ));
        }
    }
    let text = std::str::from_utf8(bytes)
        .ok()
        .filter(|t| !t.contains(|c: char| c.is_control() && !c.is_whitespace()))
        .ok_or_else(|| {
            mesh_err(
                path,
                0,
                format!(
                    "neither a binary STL (at least 84 bytes, 84 + 50 x the triangle count; this one has {}) nor ASCII text (it holds bytes that are not text); re-export the file",
                    bytes.len()
                ),
            )
        })?;
    let mut out = Vec::new();
    let mut cur: Vec<Vec3> = Vec::new();
    let mut in_loop = false;
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("vertex") => {
                if !in_loop {
                    return Err(mesh_err(path, ln, "`vertex` outside an `outer loop`"));
                }
                let x = parse_f(tok.next(), path, ln, "vertex")?;
                let y = parse_f(tok.next(), path, ln, "vertex")?;
                let z = parse_f(tok.next(), path, ln, "vertex")?;
                cur.push(Vec3::new(x, y, z));
            }
            Some("outer") => {
                in_loop = true;
                cur.clear();
            }
            Some("endloop") => {
                if cur.len() != 3 {
                    return Err(mesh_err(path, ln, format!("a facet needs exactly 3 vertices, found {}", cur.len())));
                }
                out.push([cur[0], cur[1], cur[2]]);
                in_loop = false;
            }
            Some("solid") | Some("facet") | Some("endfacet") | Some("endsolid") | None => {}
            Some(other) => {
                return Err(mesh_err(
                    path,
                    ln,
                    format!(
                        "unexpected {} in an ASCII STL (known: solid, facet, outer loop, vertex, endloop, endfacet, endsolid)",
                        shown(other)
                    ),
                ));
            }
        }
    }
    if in_loop {
        return Err(mesh_err(path, text.lines().count(), "file ends inside a facet (missing `endloop`)"));
    }
    Ok(out)
}

/// Parses Wavefront OBJ (`v` and `f` records; polygons are fanned into triangles,
/// negative indices count from the end; other records are ignored).
pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Vec<[Vec3; 3]>, GeometryError> {
    let text = std::str::from_utf8(bytes).map_err(|_| mesh_err(path, 0, "an OBJ file must be text (UTF-8)"))?;
    let mut v: Vec<Vec3> = Vec::new();
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let x = parse_f(tok.next(), path, ln, "v")?;
                let y = parse_f(tok.next(), path, ln, "v")?;
                let z = parse_f(tok.next(), path, ln, "v")?;
                v.push(Vec3::new(x, y, z));
            }
            Some("f") => {
                let mut idx = Vec::new();
                for t in tok {
                    let s = t.split('/').next().unwrap_or("");
                    let i: i64 = s.parse().map_err(|_| mesh_err(path, ln, format!("face index {} is not an integer", shown(t))))?;
                    let k = if i > 0 { i - 1 } else { v.len() as i64 + i };
                    if i == 0 || k < 0 || k >= v.len() as i64 {
                        return Err(mesh_err(path, ln, format!("face index {i} is out of range (1..={} vertices so far)", v.len())));
                    }
                    idx.push(k as usize);
                }
                if idx.len() < 3 {
                    return Err(mesh_err(path, ln, "a face needs at least 3 vertices"));
                }
                for k in 1..idx.len() - 1 {
                    out.push([v[idx[0]], v[idx[k]], v[idx[k + 1]]]);
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Writes triangles as an ASCII STL (for tests and examples).
pub fn write_ascii_stl(tris: &[[Vec3; 3]], name: &str) -> String {
    let mut s = format!("solid {name}\n");
    for t in tris {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
        s += &format!("  facet normal {:e} {:e} {:e}\n    outer loop\n", n.x, n.y, n.z);
        for p in t {
            s += &format!("      vertex {:e} {:e} {:e}\n", p.x, p.y, p.z);
        }
        s += "    endloop\n  endfacet\n";
    }
    s += &format!("endsolid {name}\n");
    s
}

/// Writes triangles as a binary STL (for tests and examples).
pub fn write_binary_stl(tris: &[[Vec3; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
        for v in std::iter::once(&n).chain(t.iter()) {
            for c in v.iter() {
                b.extend_from_slice(&(*c as f32).to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

impl TriMesh {
    /// The triangles as corner positions.
    pub fn corner_positions(&self) -> Vec<[Vec3; 3]> {
        self.triangles.iter().map(|t| t.map(|i| self.vertices[i as usize])).collect()
    }
}
