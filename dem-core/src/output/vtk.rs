//! Frames (points, cells and fields) as VTK XML UnstructuredGrid files (`.vtu`).
//!
//! A [`Frame`] is the plain in-memory form of one `.vtu` file: points, one kind of cell
//! ([`Cells`]), and named point and cell fields ([`Field`]). [`write_vtu`] writes it with
//! `vtkio`, atomically; [`read_vtu`] reads it back (and reads single-piece `.vtu` files from
//! other codes, as long as their data arrays are ASCII or base64 binary and uncompressed).
//!
//! Encoding: `format="binary"` data arrays (base64 inline, little-endian, `UInt64` headers, no
//! compression); coordinates and [`FieldData::Scalars`]/[`FieldData::Vectors`] as `Float64`,
//! [`FieldData::Ints`] as `Int64`, connectivity and offsets as `UInt64`, cell types as `UInt8`.
//! Values therefore read back bit for bit.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use vtkio::model as vm;

use super::{OutputError, atomic::write_atomic};
use crate::snapshot::Snapshot;

/// The values of one field, one entry per point (or per cell).
#[derive(Clone, Debug, PartialEq)]
pub enum FieldData {
    /// One real number per entry (written as `Float64`, 1 component).
    Scalars(Vec<f64>),
    /// One 3-vector per entry (written as `Float64`, 3 components).
    Vectors(Vec<[f64; 3]>),
    /// One integer per entry (written as `Int64`, 1 component): ids, types, counts.
    Ints(Vec<i64>),
}

impl FieldData {
    /// Number of entries (points or cells) the field covers.
    pub fn len(&self) -> usize {
        match self {
            FieldData::Scalars(v) => v.len(),
            FieldData::Vectors(v) => v.len(),
            FieldData::Ints(v) => v.len(),
        }
    }

    /// True when the field has no entry.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// "scalars", "vectors" or "ints", for messages.
    fn kind(&self) -> &'static str {
        match self {
            FieldData::Scalars(_) => "scalars",
            FieldData::Vectors(_) => "vectors",
            FieldData::Ints(_) => "ints",
        }
    }
}

/// A named field: a VTK data array attached to the points or to the cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The array's name as ParaView shows it (letters, digits, `_`, `-`, `.`, spaces inside).
    pub name: String,
    /// The values.
    pub data: FieldData,
}

impl Field {
    /// A field from a name and values, the short way to build `Frame::point_fields`.
    pub fn new(name: impl Into<String>, data: FieldData) -> Self {
        Field { name: name.into(), data }
    }
}

/// The cells of a frame: all of one kind.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Cells {
    /// One `VTK_VERTEX` cell per point, in point order (particles).
    #[default]
    Vertices,
    /// `VTK_LINE` cells between two points each (contacts, bonds).
    Lines(Vec<[u32; 2]>),
    /// `VTK_TRIANGLE` cells (wall and geometry surfaces).
    Triangles(Vec<[u32; 3]>),
}

impl Cells {
    /// Number of cells for a frame of `num_points` points.
    pub fn count(&self, num_points: usize) -> usize {
        match self {
            Cells::Vertices => num_points,
            Cells::Lines(l) => l.len(),
            Cells::Triangles(t) => t.len(),
        }
    }
}

/// One `.vtu` file's content: points, cells and fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Point coordinates, in metres.
    pub points: Vec<[f64; 3]>,
    /// The cells connecting the points.
    pub cells: Cells,
    /// Fields with one entry per point.
    pub point_fields: Vec<Field>,
    /// Fields with one entry per cell.
    pub cell_fields: Vec<Field>,
}

impl Frame {
    /// Number of cells (the number of points for [`Cells::Vertices`]).
    pub fn num_cells(&self) -> usize {
        self.cells.count(self.points.len())
    }

    /// The point field called `name`, to pick values out of a frame read from a file.
    pub fn point_field(&self, name: &str) -> Option<&Field> {
        self.point_fields.iter().find(|f| f.name == name)
    }

    /// The cell field called `name`, to pick values out of a frame read from a file.
    pub fn cell_field(&self, name: &str) -> Option<&Field> {
        self.cell_fields.iter().find(|f| f.name == name)
    }

    /// Checks that the frame can be written: every point field has one value per point and
    /// every cell field one per cell, cell indices are in range, coordinates and real values
    /// are finite, field names are usable and unique.
    ///
    /// [`write_vtu`] calls it, so a bad frame is refused with an error naming the field
    /// instead of producing a file that ParaView misreads.
    pub fn validate(&self) -> Result<(), OutputError> {
        let n = self.points.len();
        if u32::try_from(n).is_err() {
            return Err(invalid("points", format!("has {n} points, more than a .vtu piece can hold (2^32 - 1); split the frame")));
        }
        if let Some((i, p)) = self.points.iter().enumerate().find(|(_, p)| !p.iter().all(|x| x.is_finite())) {
            return Err(invalid(
                "points",
                format!(
                    "point {i} is {p:?}; coordinates must be finite (a diverging simulation: \
                     reduce the time step or check the contact parameters)"
                ),
            ));
        }
        let num_cells = self.num_cells();
        if u32::try_from(num_cells).is_err() {
            return Err(invalid("cells", format!("has {num_cells} cells, more than a .vtu piece can hold; split the frame")));
        }
        match &self.cells {
            Cells::Vertices => {}
            Cells::Lines(lines) => check_indices("line", lines, n)?,
            Cells::Triangles(tris) => check_indices("triangle", tris, n)?,
        }
        check_fields(&self.point_fields, n, "point", "points")?;
        check_fields(&self.cell_fields, num_cells, "cell", "cells")?;
        Ok(())
    }
}

/// An [`OutputError::InvalidFrame`] without a file (yet).
fn invalid(field: &str, reason: String) -> OutputError {
    OutputError::InvalidFrame { path: None, field: field.to_string(), reason }
}

fn check_indices<const K: usize>(what: &str, cells: &[[u32; K]], num_points: usize) -> Result<(), OutputError> {
    for (c, cell) in cells.iter().enumerate() {
        if let Some(&bad) = cell.iter().find(|&&i| i as usize >= num_points) {
            return Err(invalid(
                "cells",
                format!(
                    "{what} {c} refers to point {bad} but the frame has {num_points} points; \
                     cell indices must be < the number of points"
                ),
            ));
        }
    }
    Ok(())
}

fn check_fields(fields: &[Field], expected: usize, per: &str, what: &str) -> Result<(), OutputError> {
    for (k, f) in fields.iter().enumerate() {
        check_field_name(&f.name)?;
        if fields[..k].iter().any(|g| g.name == f.name) {
            return Err(invalid(&f.name, format!("appears twice among the {per} fields; give each field a distinct name")));
        }
        if f.data.len() != expected {
            return Err(invalid(
                &f.name,
                format!(
                    "has {} values but the frame has {expected} {what}; a {per} field needs \
                     exactly one value per {per}",
                    f.data.len()
                ),
            ));
        }
        let bad = match &f.data {
            FieldData::Scalars(v) => v.iter().position(|x| !x.is_finite()).map(|i| (i, format!("{:?}", v[i]))),
            FieldData::Vectors(v) => v.iter().position(|x| !x.iter().all(|c| c.is_finite())).map(|i| (i, format!("{:?}", v[i]))),
            FieldData::Ints(_) => None,
        };
        if let Some((i, value)) = bad {
            return Err(invalid(
                &f.name,
                format!(
                    "value {i} is {value}; field values must be finite (a diverging simulation: \
                     reduce the time step or check the contact parameters)"
                ),
            ));
        }
    }
    Ok(())
}

fn check_field_name(name: &str) -> Result<(), OutputError> {
    let reason = if name.is_empty() {
        Some("is an empty name; give every field a name")
    } else if name.trim() != name {
        Some("starts or ends with white space; remove it")
    } else if name.chars().any(|c| c.is_control() || matches!(c, '<' | '>' | '&' | '"' | '\'')) {
        Some("contains a control character or one of < > & \" '; use letters, digits, _ - . or spaces")
    } else {
        None
    };
    match reason {
        Some(r) => Err(invalid(name, r.to_string())),
        None => Ok(()),
    }
}

/// Writes `frame` to `path` as a VTK XML UnstructuredGrid (`.vtu`), atomically.
///
/// This is the one way result geometry reaches ParaView: the frame is validated first (an
/// error names the offending field), encoded as binary base64 `Float64`/`Int64` arrays, and
/// the file appears complete or not at all.
///
/// ```
/// use dem_core::output::{Cells, Field, FieldData, Frame, write_vtu};
///
/// let frame = Frame {
///     points: vec![[0.0, 0.0, 0.0], [0.002, 0.0, 0.0]],
///     cells: Cells::Vertices,
///     point_fields: vec![Field::new("radius", FieldData::Scalars(vec![0.001, 0.001]))],
///     cell_fields: vec![],
/// };
/// let path = std::env::temp_dir().join(format!("dem_write_vtu_doc_{}.vtu", std::process::id()));
/// write_vtu(&path, &frame)?;
/// let text = std::fs::read_to_string(&path).unwrap();
/// assert!(text.contains(r#"type="UnstructuredGrid""#) && text.contains(r#"format="binary""#));
/// # std::fs::remove_file(&path).ok();
/// # Ok::<(), dem_core::output::OutputError>(())
/// ```
pub fn write_vtu(path: &Path, frame: &Frame) -> Result<(), OutputError> {
    let bytes = encode_vtu(frame).map_err(|e| e.with_path(path))?;
    write_atomic(path, &bytes)
}

/// The bytes of the `.vtu` file for `frame` (validated), built in memory so that no vtkio
/// writer ever touches the target file (vtkio 0.7.0-rc2 drops its `BufWriter` without
/// checking the final flush).
fn encode_vtu(frame: &Frame) -> Result<Vec<u8>, OutputError> {
    frame.validate()?;
    let n = frame.points.len() as u64;
    let (connectivity, offsets, types): (Vec<u64>, Vec<u64>, Vec<vm::CellType>) = match &frame.cells {
        Cells::Vertices => ((0..n).collect(), (1..=n).collect(), vec![vm::CellType::Vertex; n as usize]),
        Cells::Lines(l) => (
            l.iter().flatten().map(|&i| u64::from(i)).collect(),
            (1..=l.len() as u64).map(|k| 2 * k).collect(),
            vec![vm::CellType::Line; l.len()],
        ),
        Cells::Triangles(t) => (
            t.iter().flatten().map(|&i| u64::from(i)).collect(),
            (1..=t.len() as u64).map(|k| 3 * k).collect(),
            vec![vm::CellType::Triangle; t.len()],
        ),
    };
    let piece = vm::UnstructuredGridPiece {
        points: vm::IOBuffer::F64(frame.points.iter().flatten().copied().collect()),
        cells: vm::Cells { cell_verts: vm::VertexNumbers::XML { connectivity, offsets }, types },
        data: vm::Attributes {
            point: frame.point_fields.iter().map(to_attribute).collect(),
            cell: frame.cell_fields.iter().map(to_attribute).collect(),
        },
    };
    let vtk = vm::Vtk {
        version: vm::Version::new_xml(1, 0),
        title: String::new(),
        byte_order: vm::ByteOrder::LittleEndian,
        data: vm::DataSet::inline(piece),
        file_path: None,
    };
    let mut xml = Vec::new();
    vtk.write_xml(&mut xml)
        .map_err(|e| OutputError::Vtk { path: Default::default(), message: format!("vtkio could not encode the frame: {e}") })?;
    let xml = String::from_utf8(xml)
        .map_err(|_| OutputError::Vtk { path: Default::default(), message: "vtkio produced text that is not UTF-8".to_string() })?;
    let mut out = String::with_capacity(xml.len() + 64);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str(&with_zero_counts(&xml));
    out.push('\n');
    Ok(out.into_bytes())
}

/// vtkio 0.7.0-rc2 leaves `NumberOfPoints`/`NumberOfCells` out of `<Piece>` when they are
/// zero, and VTK 9 then refuses the file ("Piece 0 is missing its NumberOfPoints attribute");
/// this puts them back (an empty contact or bond frame is common).
fn with_zero_counts(xml: &str) -> String {
    let Some(start) = xml.find("<Piece") else {
        return xml.to_string();
    };
    let tag_start = start + "<Piece".len();
    let tag_end = tag_start + xml[tag_start..].find('>').unwrap_or(0);
    let tag = &xml[tag_start..tag_end];
    let mut extra = String::new();
    for key in ["NumberOfPoints", "NumberOfCells"] {
        if xml_attr(tag, key).is_none() {
            extra.push_str(&format!(" {key}=\"0\""));
        }
    }
    format!("{}{}{}", &xml[..tag_start], extra, &xml[tag_start..])
}

fn to_attribute(f: &Field) -> vm::Attribute {
    let (elem, data) = match &f.data {
        FieldData::Scalars(v) => (vm::ElementType::Scalars { num_comp: 1, lookup_table: None }, vm::IOBuffer::F64(v.clone())),
        FieldData::Vectors(v) => (vm::ElementType::Vectors, vm::IOBuffer::F64(v.iter().flatten().copied().collect())),
        FieldData::Ints(v) => (vm::ElementType::Generic(1), vm::IOBuffer::I64(v.clone())),
    };
    vm::Attribute::DataArray(vm::DataArray { name: f.name.clone(), elem, data })
}

/// Reads a `.vtu` file back into a [`Frame`].
///
/// Use it to check written results, to post-process them, or to load a pile exported by
/// another code. It reads what [`write_vtu`] writes bit for bit, and single-piece
/// UnstructuredGrid files with ASCII or base64-binary uncompressed arrays in general
/// (`Float32` and any integer type are converted). Fields with other than 1 or 3 components
/// are skipped. Vertex cells read as [`Cells::Vertices`]; a file with points but no cells
/// reads as `Cells::Lines(vec![])`. Values are not checked for finiteness here.
pub fn read_vtu(path: &Path) -> Result<Frame, OutputError> {
    let bytes = std::fs::read(path).map_err(|e| OutputError::io(path, e))?;
    decode_vtu(&bytes).map_err(|e| e.with_path(path))
}

/// A [`OutputError::Vtk`] whose path is filled in by the caller.
fn bad_file(message: impl Into<String>) -> OutputError {
    OutputError::Vtk { path: Default::default(), message: format!("cannot be read as a VTK XML UnstructuredGrid: {}", message.into()) }
}

fn decode_vtu(bytes: &[u8]) -> Result<Frame, OutputError> {
    // vtkio 0.7.0-rc2 indexes and unwraps on malformed input (missing <Points>, truncated
    // base64), so a panic inside it is turned into an error here.
    let parsed = catch_unwind(AssertUnwindSafe(|| vtkio::Vtk::parse_xml(bytes)));
    let vtk = match parsed {
        Ok(Ok(vtk)) => vtk,
        Ok(Err(e)) => {
            return Err(bad_file(format!(
                "{e}. If it is a valid .vtu, note that only uncompressed ASCII or base64 arrays \
                 can be read (not raw appended data, VTK's default): re-save it in ParaView with \
                 Data Mode `Binary` or `Ascii` and Compressor Type `None`"
            )));
        }
        Err(_) => {
            return Err(bad_file(
                "vtkio failed while decoding it (the file is probably truncated or malformed); \
                 re-export it",
            ));
        }
    };
    let pieces = match vtk.data {
        vm::DataSet::UnstructuredGrid { pieces, .. } => pieces,
        other => {
            let kind = match other {
                vm::DataSet::ImageData { .. } => "ImageData (.vti)",
                vm::DataSet::StructuredGrid { .. } => "StructuredGrid (.vts)",
                vm::DataSet::RectilinearGrid { .. } => "RectilinearGrid (.vtr)",
                vm::DataSet::PolyData { .. } => "PolyData (.vtp)",
                _ => "field data",
            };
            return Err(bad_file(format!("it holds {kind}, not an UnstructuredGrid; convert it in ParaView and save as .vtu")));
        }
    };
    if pieces.len() != 1 {
        return Err(bad_file(format!(
            "it has {} pieces; only single-piece files are read (merge them in ParaView with \
             `Merge Blocks` and save again)",
            pieces.len()
        )));
    }
    let piece = match pieces.into_iter().next() {
        Some(vm::Piece::Inline(p)) => *p,
        _ => {
            return Err(bad_file(
                "its piece refers to another file (parallel format); read the piece files \
                 (.vtu) directly",
            ));
        }
    };

    // vtkio silently drops arrays it cannot decode; compare with the names the file declares.
    let text = String::from_utf8_lossy(bytes);
    for (section, attrs) in [("PointData", &piece.data.point), ("CellData", &piece.data.cell)] {
        for name in declared_arrays(&text, section) {
            if !attrs.iter().any(|a| a.name() == name) {
                return Err(invalid(
                    &name,
                    format!(
                        "is declared in <{section}> but could not be decoded (wrong length, \
                         unknown type or compression); re-export the file"
                    ),
                ));
            }
        }
    }

    let coords: Vec<f64> =
        piece.points.cast_into::<f64>().ok_or_else(|| invalid("points", "are not numbers that convert to f64".into()))?;
    if !coords.len().is_multiple_of(3) {
        return Err(invalid("points", format!("has {} coordinates, not a multiple of 3", coords.len())));
    }
    let points: Vec<[f64; 3]> = coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let n = points.len();

    let file_cells = piece.cells.types.len();
    let point_fields = fields_from_attributes(piece.data.point, n)?;
    let cell_fields = fields_from_attributes(piece.data.cell, file_cells)?;
    let cells = cells_from_model(piece.cells, n, !cell_fields.is_empty())?;
    Ok(Frame { points, cells, point_fields, cell_fields })
}

/// Names of the `<DataArray>`s declared inside the (single) `<section>` element of a piece.
fn declared_arrays(xml: &str, section: &str) -> Vec<String> {
    let open = format!("<{section}");
    let Some(start) = xml.find(&open) else {
        return Vec::new();
    };
    let rest = &xml[start + open.len()..];
    let Some(tag_end) = rest.find('>') else {
        return Vec::new();
    };
    if rest[..tag_end].ends_with('/') {
        return Vec::new();
    }
    let body = &rest[tag_end + 1..];
    let body = &body[..body.find(&format!("</{section}")).unwrap_or(body.len())];
    let mut names = Vec::new();
    let mut s = body;
    while let Some(k) = s.find("<DataArray") {
        s = &s[k + "<DataArray".len()..];
        let tag = &s[..s.find('>').unwrap_or(s.len())];
        if let Some(name) = xml_attr(tag, "Name") {
            names.push(name);
        }
    }
    names
}

/// The unescaped value of attribute `key` in the inside of an XML start tag.
pub(crate) fn xml_attr(tag: &str, key: &str) -> Option<String> {
    let mut s = tag;
    loop {
        let k = s.find(key)?;
        let before_ok = k == 0 || s[..k].ends_with(|c: char| c.is_whitespace());
        let after = s[k + key.len()..].trim_start();
        if before_ok && let Some(after_eq) = after.strip_prefix('=') {
            let after_eq = after_eq.trim_start();
            let quote = after_eq.chars().next()?;
            if quote == '"' || quote == '\'' {
                let value = &after_eq[1..];
                let end = value.find(quote)?;
                return Some(xml_unescape(&value[..end]));
            }
        }
        s = &s[k + key.len()..];
    }
}

/// Undoes the five predefined XML entity escapes.
pub(crate) fn xml_unescape(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&apos;", "'").replace("&amp;", "&")
}

fn fields_from_attributes(attrs: Vec<vm::Attribute>, expected: usize) -> Result<Vec<Field>, OutputError> {
    let mut out = Vec::new();
    for attr in attrs {
        let vm::Attribute::DataArray(array) = attr else {
            continue; // legacy-only field attributes
        };
        let num_comp = array.elem.num_comp() as usize;
        let name = array.name;
        let buf = array.data;
        if buf.len() != num_comp * expected {
            return Err(invalid(
                &name,
                format!(
                    "has {} values for {expected} entries with {num_comp} components; the file \
                     is inconsistent, re-export it",
                    buf.len()
                ),
            ));
        }
        let not_numbers = || invalid(&name, "holds values that do not convert".to_string());
        let data = match num_comp {
            1 if is_integer(&buf) => {
                FieldData::Ints(buf.cast_into::<i64>().ok_or_else(|| invalid(&name, "holds integers beyond the i64 range".to_string()))?)
            }
            1 => FieldData::Scalars(buf.cast_into::<f64>().ok_or_else(not_numbers)?),
            3 => {
                let v = buf.cast_into::<f64>().ok_or_else(not_numbers)?;
                FieldData::Vectors(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
            }
            _ => continue, // tensors, colours, ...: not representable in a Frame
        };
        out.push(Field { name, data });
    }
    Ok(out)
}

fn is_integer(buf: &vm::IOBuffer) -> bool {
    !matches!(buf, vm::IOBuffer::F32(_) | vm::IOBuffer::F64(_))
}

fn cells_from_model(cells: vm::Cells, num_points: usize, has_cell_fields: bool) -> Result<Cells, OutputError> {
    let vm::Cells { cell_verts, types } = cells;
    let vm::VertexNumbers::XML { connectivity, mut offsets } = cell_verts else {
        return Err(invalid("cells", "are in the legacy layout".into()));
    };
    if offsets.len() == types.len() + 1 && offsets.first() == Some(&0) {
        offsets.remove(0);
    }
    if offsets.len() != types.len() {
        return Err(invalid("cells", format!("have {} offsets for {} cell types; the file is inconsistent", offsets.len(), types.len())));
    }
    if types.is_empty() {
        return Ok(if num_points == 0 { Cells::Vertices } else { Cells::Lines(Vec::new()) });
    }
    // Point lists of every cell, checked against the connectivity and point count.
    let mut lists: Vec<&[u64]> = Vec::with_capacity(types.len());
    let mut start = 0usize;
    for (c, &end) in offsets.iter().enumerate() {
        let end = usize::try_from(end).unwrap_or(usize::MAX);
        if end < start || end > connectivity.len() {
            return Err(invalid("cells", format!("cell {c} has offset {end} outside the connectivity array")));
        }
        let list = &connectivity[start..end];
        if let Some(&bad) = list.iter().find(|&&i| i >= num_points as u64) {
            return Err(invalid("cells", format!("cell {c} refers to point {bad} but the file has {num_points} points")));
        }
        lists.push(list);
        start = end;
    }
    use vm::CellType as T;
    let first = types[0];
    if let Some((c, t)) = types.iter().enumerate().find(|(_, t)| {
        let same_family = match first {
            T::Vertex | T::PolyVertex => matches!(t, T::Vertex | T::PolyVertex),
            _ => **t == first,
        };
        !same_family
    }) {
        return Err(invalid(
            "cells",
            format!(
                "mix {first:?} and {t:?} cells (cell {c}); a Frame holds one kind of cell, \
                 split the file in ParaView (Extract Cells By Type)"
            ),
        ));
    }
    match first {
        T::Vertex | T::PolyVertex => {
            let identity = types.len() == num_points && lists.iter().enumerate().all(|(i, l)| l.len() == 1 && l[0] == i as u64);
            if identity || !has_cell_fields {
                Ok(Cells::Vertices)
            } else {
                Err(invalid(
                    "cells",
                    "are vertex cells that are not one per point in point order, and cell \
                     fields depend on them; such files are not supported"
                        .into(),
                ))
            }
        }
        T::Line | T::PolyLine => {
            let mut out = Vec::with_capacity(lists.len());
            for (c, l) in lists.iter().enumerate() {
                match **l {
                    [a, b] => out.push([a as u32, b as u32]),
                    _ => {
                        return Err(invalid("cells", format!("line cell {c} has {} points instead of 2", l.len())));
                    }
                }
            }
            Ok(Cells::Lines(out))
        }
        T::Triangle => {
            let mut out = Vec::with_capacity(lists.len());
            for (c, l) in lists.iter().enumerate() {
                match **l {
                    [a, b, d] => out.push([a as u32, b as u32, d as u32]),
                    _ => {
                        return Err(invalid("cells", format!("triangle cell {c} has {} points instead of 3", l.len())));
                    }
                }
            }
            Ok(Cells::Triangles(out))
        }
        other => Err(invalid(
            "cells",
            format!(
                "are {other:?} cells; only vertex, line and triangle cells can be read \
                 (triangulate surfaces in ParaView first)"
            ),
        )),
    }
}

/// The particle frame of a snapshot: one vertex cell per particle and the point fields
/// `id`, `type`, `radius`, `velocity`, `angular_velocity`, `force` and `coordination`.
///
/// This is what the particle part of every output frame is made of; ids are stored as `Int64`
/// bit patterns (ids above 2^63 show as negative in ParaView but read back exactly). Arrays of
/// the wrong length are carried over as they are, so that [`write_vtu`] names them.
pub fn snapshot_frame(s: &Snapshot) -> Frame {
    Frame {
        points: s.position.clone(),
        cells: Cells::Vertices,
        point_fields: vec![
            Field::new("id", FieldData::Ints(s.id.iter().map(|&i| i as i64).collect())),
            Field::new("type", FieldData::Ints(s.kind.iter().map(|&k| i64::from(k)).collect())),
            Field::new("radius", FieldData::Scalars(s.radius.clone())),
            Field::new("velocity", FieldData::Vectors(s.velocity.clone())),
            Field::new("angular_velocity", FieldData::Vectors(s.angular_velocity.clone())),
            Field::new("force", FieldData::Vectors(s.force.clone())),
            Field::new("coordination", FieldData::Ints(s.coordination.iter().map(|&c| i64::from(c)).collect())),
        ],
        cell_fields: Vec::new(),
    }
}

/// Names accepted for each snapshot field, ours first, then those other codes use
/// (LIGGGHTS/LAMMPS dumps: `v`, `omega`, `f`).
const ID: &[&str] = &["id"];
const TYPE: &[&str] = &["type"];
const RADIUS: &[&str] = &["radius"];
const VELOCITY: &[&str] = &["velocity", "v"];
const ANGULAR_VELOCITY: &[&str] = &["angular_velocity", "omega"];
const FORCE: &[&str] = &["force", "f"];
const COORDINATION: &[&str] = &["coordination"];

/// A snapshot at `time` from a particle frame (one particle per point).
///
/// Use it to analyse our own output again or a pile from another code: only `radius` is
/// required; `id` (default 0, 1, ...), `type` (default 0), `velocity`/`v`,
/// `angular_velocity`/`omega`, `force`/`f` (default zero) and `coordination` (default 0) are
/// optional. Integer fields may also be stored as integral reals. Errors name the field.
pub fn snapshot_from_frame(frame: &Frame, time: f64) -> Result<Snapshot, OutputError> {
    let n = frame.points.len();
    let radius = match find(frame, RADIUS, n)? {
        Some(f) => match &f.data {
            FieldData::Scalars(v) => v.clone(),
            FieldData::Ints(v) => v.iter().map(|&x| x as f64).collect(),
            FieldData::Vectors(_) => return Err(wrong_kind(f, "scalars")),
        },
        None => {
            return Err(OutputError::MissingField { path: None, field: "radius".to_string() });
        }
    };
    let id = match find(frame, ID, n)? {
        Some(f) => match &f.data {
            FieldData::Ints(v) => v.iter().map(|&x| x as u64).collect(),
            _ => integers(f, u64::MAX as f64)?,
        },
        None => (0..n as u64).collect(),
    };
    let kind = match find(frame, TYPE, n)? {
        Some(f) => integers(f, f64::from(u16::MAX))?.into_iter().map(|x| x as u16).collect(),
        None => vec![0; n],
    };
    let coordination = match find(frame, COORDINATION, n)? {
        Some(f) => integers(f, f64::from(u32::MAX))?.into_iter().map(|x| x as u32).collect(),
        None => vec![0; n],
    };
    Ok(Snapshot {
        time,
        id,
        kind,
        position: frame.points.clone(),
        radius,
        velocity: vectors(frame, VELOCITY, n)?,
        angular_velocity: vectors(frame, ANGULAR_VELOCITY, n)?,
        force: vectors(frame, FORCE, n)?,
        coordination,
    })
}

/// Reads a particle `.vtu` file straight into a snapshot at `time`.
///
/// The one-call way to load a pile exported by another code (see [`snapshot_from_frame`] for
/// the fields used); errors name the file.
pub fn read_snapshot(path: &Path, time: f64) -> Result<Snapshot, OutputError> {
    let frame = read_vtu(path)?;
    snapshot_from_frame(&frame, time).map_err(|e| e.with_path(path))
}

/// The first point field with one of `names`, checked to have `n` entries.
fn find<'a>(frame: &'a Frame, names: &[&str], n: usize) -> Result<Option<&'a Field>, OutputError> {
    let Some(f) = names.iter().find_map(|name| frame.point_field(name)) else {
        return Ok(None);
    };
    if f.data.len() != n {
        return Err(invalid(&f.name, format!("has {} values but the frame has {n} points; give it one value per particle", f.data.len())));
    }
    Ok(Some(f))
}

fn wrong_kind(f: &Field, expected: &str) -> OutputError {
    invalid(&f.name, format!("holds {} but {expected} are expected for this particle field", f.data.kind()))
}

/// Non-negative integer values of `f` up to `max`, from ints or integral reals.
fn integers(f: &Field, max: f64) -> Result<Vec<u64>, OutputError> {
    let out_of_range = |i: usize, x: String| invalid(&f.name, format!("value {i} is {x}; a whole number between 0 and {max} is expected"));
    match &f.data {
        FieldData::Ints(v) => v
            .iter()
            .enumerate()
            .map(|(i, &x)| if x >= 0 && (x as f64) <= max { Ok(x as u64) } else { Err(out_of_range(i, x.to_string())) })
            .collect(),
        FieldData::Scalars(v) => {
            v.iter()
                .enumerate()
                .map(|(i, &x)| {
                    if x.is_finite() && x.fract() == 0.0 && x >= 0.0 && x <= max {
                        Ok(x as u64)
                    } else {
                        Err(out_of_range(i, x.to_string()))
                    }
                })
                .collect()
        }
        FieldData::Vectors(_) => Err(wrong_kind(f, "integers")),
    }
}

/// The vector field with one of `names`, or zeros when the frame has none.
fn vectors(frame: &Frame, names: &[&str], n: usize) -> Result<Vec<[f64; 3]>, OutputError> {
    match find(frame, names, n)? {
        Some(f) => match &f.data {
            FieldData::Vectors(v) => Ok(v.clone()),
            _ => Err(wrong_kind(f, "vectors")),
        },
        None => Ok(vec![[0.0; 3]; n]),
    }
}
