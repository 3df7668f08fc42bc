//! File input and output: particle CSV (`id,x,y,z,radius`), curve and bond-break CSV, and
//! our own VTK frames, so a pile or a curve exported from another code (EDEM, LIGGGHTS),
//! a scan or a lab goes through the same functions as our results.
//!
//! CSV conventions shared by every reader here: the first non-comment line is a header
//! of column names (case and surrounding spaces ignored); lines starting with `#` and
//! blank lines are skipped; fields are separated by commas and may be double-quoted
//! (`""` inside quotes is a literal quote). Errors name the file, the 1-based line and the
//! column.
//!
//! Particle CSV (metres):
//!
//! ```text
//! id,x,y,z,radius
//! 0,0.0,0.0,0.0115,0.001
//! 1,0.002,0.0,0.0103,0.001
//! ```
//!
//! An optional `kind` (or `type`) column gives the particle type; other columns (velocity
//! and the like from other codes) are ignored.
//!
//! VTK frames (`.vtu`, one particle per point, a `radius` point field) are read through
//! `dem-core`'s reader, see [`read_particles_vtu`].

use std::path::Path;

use dem_core::Snapshot;

use crate::breaks::BondBreak;
use crate::curve::Curve;
use crate::error::{AnalysisError, Result};

/// One data line of a CSV file.
#[derive(Clone, Debug)]
pub(crate) struct CsvRow {
    /// 1-based line number in the file.
    pub line: usize,
    /// Trimmed fields.
    pub fields: Vec<String>,
}

/// A parsed CSV file: header plus rows, with the source name for error messages.
#[derive(Clone, Debug)]
pub(crate) struct CsvTable {
    pub source: String,
    pub header_line: usize,
    pub header: Vec<String>,
    pub rows: Vec<CsvRow>,
}

fn split_csv_line(text: &str, source: &str, line: usize) -> Result<Vec<String>> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut chars = text.chars().peekable();
    let mut in_quotes = false;
    while let Some(c) = chars.next() {
        if in_quotes {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    cur.push('"');
                    chars.next();
                } else {
                    in_quotes = false;
                }
            } else {
                cur.push(c);
            }
        } else if c == '"' {
            in_quotes = true;
        } else if c == ',' {
            fields.push(cur.trim().to_string());
            cur.clear();
        } else {
            cur.push(c);
        }
    }
    if in_quotes {
        return Err(AnalysisError::parse(
            source,
            line,
            format!("field {}", fields.len() + 1),
            "a quoted field is not closed",
            "close the double quote (write \"\" for a literal quote)",
        ));
    }
    fields.push(cur.trim().to_string());
    Ok(fields)
}

impl CsvTable {
    /// Parses CSV text; `source` names the file in errors.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let mut header: Option<(usize, Vec<String>)> = None;
        let mut rows = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let t = raw.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            if let Some(c) = t.chars().find(|c| c.is_control() && *c != '\t') {
                return Err(AnalysisError::parse(
                    source,
                    line,
                    "line",
                    format!("the line holds the control character {:?}: this is not a text CSV file", c),
                    "export the data as text CSV (UTF-8)",
                ));
            }
            let fields = split_csv_line(t, source, line)?;
            if let Some((_, h)) = &header
                && fields.len() > h.len()
                && fields[h.len()..].iter().any(|f| !f.is_empty())
            {
                return Err(AnalysisError::parse(
                    source,
                    line,
                    format!("field {}", h.len() + 1),
                    format!("the line has {} fields but the header names {} columns", fields.len(), h.len()),
                    "give every line one field per header column (quote a field that holds a comma)",
                ));
            }
            if header.is_none() {
                header = Some((line, fields.iter().map(|f| f.trim().to_ascii_lowercase()).collect()));
            } else {
                rows.push(CsvRow { line, fields });
            }
        }
        let Some((header_line, header)) = header else {
            return Err(AnalysisError::parse(
                source,
                1,
                "header",
                "the file has no header line",
                "start the file with a header of column names",
            ));
        };
        for (k, h) in header.iter().enumerate() {
            if header[..k].contains(h) {
                return Err(AnalysisError::parse(
                    source,
                    header_line,
                    h.clone(),
                    "the column appears twice in the header",
                    "keep one column of each name",
                ));
            }
        }
        Ok(CsvTable { source: source.to_string(), header_line, header, rows })
    }

    /// Index of an optional column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Index of a required column; the error names it and lists the header found.
    pub fn require(&self, name: &str, what: &str) -> Result<usize> {
        self.column(name).ok_or_else(|| {
            AnalysisError::parse(
                &self.source,
                self.header_line,
                name,
                format!("the header has no `{name}` column (found: {})", self.header.join(",")),
                format!("{what} needs a `{name}` column; add it to the header"),
            )
        })
    }

    /// Rejects columns outside `allowed` (catches typos in strict formats).
    pub fn only_columns(&self, allowed: &[&str]) -> Result<()> {
        for h in &self.header {
            if !allowed.contains(&h.as_str()) {
                return Err(AnalysisError::parse(
                    &self.source,
                    self.header_line,
                    h.clone(),
                    "unknown column",
                    format!("allowed columns are: {}", allowed.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// The raw text of `row`'s field in column `col` (`None` when the row is short).
    pub fn text<'a>(&self, row: &'a CsvRow, col: usize) -> Option<&'a str> {
        row.fields.get(col).map(|s| s.as_str())
    }

    /// A required text field; a short row is an error naming the line and column.
    pub fn required_text<'a>(&self, row: &'a CsvRow, col: usize) -> Result<&'a str> {
        match row.fields.get(col) {
            Some(s) if !s.is_empty() => Ok(s),
            Some(_) => {
                Err(AnalysisError::parse(&self.source, row.line, self.header[col].clone(), "the value is empty", "fill in the value"))
            }
            None => Err(AnalysisError::parse(
                &self.source,
                row.line,
                self.header[col].clone(),
                format!("the line has {} field(s) but the header has {}, so this column is missing", row.fields.len(), self.header.len()),
                "give every line one field per header column",
            )),
        }
    }

    /// A required finite number.
    pub fn number(&self, row: &CsvRow, col: usize) -> Result<f64> {
        let t = self.required_text(row, col)?;
        self.parse_number(row, col, t)
    }

    /// An optional number: empty or missing gives `None`.
    pub fn optional_number(&self, row: &CsvRow, col: Option<usize>) -> Result<Option<f64>> {
        let Some(col) = col else { return Ok(None) };
        match row.fields.get(col) {
            None => Ok(None),
            Some(t) if t.is_empty() => Ok(None),
            Some(t) => self.parse_number(row, col, t).map(Some),
        }
    }

    fn parse_number(&self, row: &CsvRow, col: usize, t: &str) -> Result<f64> {
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => Err(AnalysisError::parse(
                &self.source,
                row.line,
                self.header[col].clone(),
                format!("`{t}` reads as {v}, which is not a finite number"),
                "remove the line or give a finite value",
            )),
            Err(_) => Err(AnalysisError::parse(
                &self.source,
                row.line,
                self.header[col].clone(),
                format!("`{t}` is not a number"),
                "write a plain decimal number (SI units), e.g. 0.0125 or 1.25e-2",
            )),
        }
    }
}

/// Reads a whole file to a string with an error naming the file.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| AnalysisError::io(path, e))
}

/// Writes a string to a file with an error naming the file.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| AnalysisError::io(path, e))
}

/// Parses particle CSV text (`id,x,y,z,radius`, optional `kind`/`type`) into a snapshot.
///
/// `source` names the text in errors (a file name, or `<memory>`).
///
/// ```
/// let text = "id,x,y,z,radius\n0,0,0,0.001,0.001\n1,0.002,0,0.001,0.001\n";
/// let s = dem_analysis::io::parse_particles_csv(text, "<memory>").unwrap();
/// assert_eq!(s.len(), 2);
/// let bad = dem_analysis::io::parse_particles_csv("id,x,y,radius\n0,0,0,1\n", "pile.csv");
/// assert!(bad.unwrap_err().to_string().contains("`z`"));
/// ```
pub fn parse_particles_csv(text: &str, source: &str) -> Result<Snapshot> {
    let t = CsvTable::parse(text, source)?;
    let what = "a particle file";
    let cid = t.require("id", what)?;
    let cx = t.require("x", what)?;
    let cy = t.require("y", what)?;
    let cz = t.require("z", what)?;
    let cr = t.require("radius", what)?;
    let ck = t.column("kind").or_else(|| t.column("type"));
    let n = t.rows.len();
    if n == 0 {
        return Err(AnalysisError::parse(
            source,
            t.header_line,
            "id",
            "the file holds no particle (a header and no data lines)",
            "export the particles below the header, one per line",
        ));
    }
    let mut seen: std::collections::HashMap<u64, usize> = std::collections::HashMap::with_capacity(n);
    let mut id = Vec::with_capacity(n);
    let mut kind = Vec::with_capacity(n);
    let mut position = Vec::with_capacity(n);
    let mut radius = Vec::with_capacity(n);
    for row in &t.rows {
        let id_text = t.required_text(row, cid)?;
        let pid = id_text.parse::<u64>().map_err(|_| {
            AnalysisError::parse(
                source,
                row.line,
                "id",
                format!("`{id_text}` is not a non-negative integer id"),
                "give each particle an integer id (0, 1, 2, ...)",
            )
        })?;
        if let Some(first) = seen.insert(pid, row.line) {
            return Err(AnalysisError::parse(
                source,
                row.line,
                "id",
                format!("id {pid} was given already on line {first}"),
                "give each particle its own id",
            ));
        }
        let r = t.number(row, cr)?;
        if r <= 0.0 {
            return Err(AnalysisError::parse(
                source,
                row.line,
                "radius",
                format!("radius {r} is not positive"),
                "give the radius (not the diameter) in metres",
            ));
        }
        let k = match ck {
            None => 0,
            Some(c) => match t.text(row, c) {
                None | Some("") => 0,
                Some(s) => s.parse::<u16>().map_err(|_| {
                    AnalysisError::parse(
                        source,
                        row.line,
                        t.header[c].clone(),
                        format!("`{s}` is not a particle type index (0 to 65535)"),
                        "give the type as a small integer",
                    )
                })?,
            },
        };
        id.push(pid);
        kind.push(k);
        position.push([t.number(row, cx)?, t.number(row, cy)?, t.number(row, cz)?]);
        radius.push(r);
    }
    let mut s = Snapshot::from_positions(position, radius);
    s.id = id;
    s.kind = kind;
    Ok(s)
}

/// Reads a particle CSV file; see [`parse_particles_csv`].
pub fn read_particles_csv(path: &Path) -> Result<Snapshot> {
    parse_particles_csv(&read_text(path)?, &path.display().to_string())
}

/// The snapshot as particle CSV text (`id,x,y,z,radius,kind`), the form other tools can
/// read back (full precision, so a round trip is exact).
pub fn particles_csv_string(s: &Snapshot) -> String {
    let mut out = String::from("id,x,y,z,radius,kind\n");
    for i in 0..s.position.len() {
        let p = s.position[i];
        out.push_str(&format!(
            "{},{:?},{:?},{:?},{:?},{}\n",
            s.id.get(i).copied().unwrap_or(i as u64),
            p[0],
            p[1],
            p[2],
            s.radius.get(i).copied().unwrap_or(f64::NAN),
            s.kind.get(i).copied().unwrap_or(0)
        ));
    }
    out
}

/// Writes the snapshot as particle CSV; see [`particles_csv_string`].
pub fn write_particles_csv(s: &Snapshot, path: &Path) -> Result<()> {
    write_text(path, &particles_csv_string(s))
}

/// Reads a pile from a file, chosen by extension: `.csv` (particle CSV) or `.vtu` (a VTK
/// frame written by `dem-core`).
pub fn read_particles(path: &Path) -> Result<Snapshot> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("csv") | Some("txt") => read_particles_csv(path),
        Some("vtu") => read_particles_vtu(path),
        _ => Err(AnalysisError::invalid(
            path.display().to_string(),
            "unknown particle file type",
            "use a .csv file (id,x,y,z,radius) or a .vtu frame",
        )),
    }
}

/// Reads a particle VTK frame (`.vtu`): one particle per point with a `radius` point
/// field (optional `id`, `type`), as `dem-core` writes it or ParaView saves it from another
/// code. Delegates to `dem_core::output::vtk::{read_vtu, snapshot_from_frame}`; the frame
/// carries no time, so the snapshot's time is 0 (the `.pvd` index holds it).
pub fn read_particles_vtu(path: &Path) -> Result<Snapshot> {
    let frame = dem_core::output::vtk::read_vtu(path)?;
    let snapshot = dem_core::output::vtk::snapshot_from_frame(&frame, 0.0).map_err(|e| e.with_path(path))?;
    Ok(snapshot)
}

/// Parses a two-column curve from CSV text: columns `x_column` and `y_column` (header
/// names), for lab curves that are not in the measurement format.
///
/// ```
/// let text = "displacement,load\n0,0\n0.001,10\n";
/// let c = dem_analysis::io::parse_curve_csv(text, "<memory>", "displacement", "load").unwrap();
/// assert_eq!(c.y, vec![0.0, 10.0]);
/// ```
pub fn parse_curve_csv(text: &str, source: &str, x_column: &str, y_column: &str) -> Result<Curve> {
    let t = CsvTable::parse(text, source)?;
    let cx = t.require(&x_column.to_ascii_lowercase(), "a curve file")?;
    let cy = t.require(&y_column.to_ascii_lowercase(), "a curve file")?;
    let mut x = Vec::with_capacity(t.rows.len());
    let mut y = Vec::with_capacity(t.rows.len());
    for row in &t.rows {
        x.push(t.number(row, cx)?);
        y.push(t.number(row, cy)?);
    }
    Curve::new(x, y)
}

/// Reads a curve CSV file; see [`parse_curve_csv`].
pub fn read_curve_csv(path: &Path, x_column: &str, y_column: &str) -> Result<Curve> {
    parse_curve_csv(&read_text(path)?, &path.display().to_string(), x_column, y_column)
}

/// Parses bond-break events from CSV (`time,group`, optional `bond`).
pub fn parse_breaks_csv(text: &str, source: &str) -> Result<Vec<BondBreak>> {
    let t = CsvTable::parse(text, source)?;
    let ct = t.require("time", "a bond-break file")?;
    let cg = t.require("group", "a bond-break file")?;
    let cb = t.column("bond");
    let mut out = Vec::with_capacity(t.rows.len());
    for row in &t.rows {
        let bond = match cb.and_then(|c| t.text(row, c)).filter(|s| !s.is_empty()) {
            None => None,
            Some(s) => Some(s.parse::<u64>().map_err(|_| {
                AnalysisError::parse(
                    source,
                    row.line,
                    "bond",
                    format!("`{s}` is not an integer bond id"),
                    "give the bond id as an integer or leave the field empty",
                )
            })?),
        };
        out.push(BondBreak { time: t.number(row, ct)?, group: t.required_text(row, cg)?.to_string(), bond });
    }
    Ok(out)
}

/// Reads a bond-break CSV file; see [`parse_breaks_csv`].
pub fn read_breaks_csv(path: &Path) -> Result<Vec<BondBreak>> {
    parse_breaks_csv(&read_text(path)?, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_field_names_line_and_column() {
        let text = "# pile\nid,x,y,z,radius\n0,0,0,0,0.001\n1,0,0,0.002\n";
        let e = parse_particles_csv(text, "pile.csv").unwrap_err().to_string();
        assert!(e.contains("pile.csv: line 4, column `radius`"), "{e}");
    }

    #[test]
    fn nan_and_text_are_rejected() {
        let e = parse_particles_csv("id,x,y,z,radius\n0,NaN,0,0,1\n", "a.csv").unwrap_err().to_string();
        assert!(e.contains("line 2, column `x`") && e.contains("finite"), "{e}");
        let e = parse_particles_csv("id,x,y,z,radius\n0,0,zero,0,1\n", "a.csv").unwrap_err().to_string();
        assert!(e.contains("column `y`") && e.contains("not a number"), "{e}");
    }

    #[test]
    fn quoted_fields_and_extra_columns() {
        let text = "ID, X ,y,z,radius,\"vel, x\",type\n7,1,2,3,0.5,9,2\n";
        let s = parse_particles_csv(text, "<memory>").unwrap();
        assert_eq!(s.id, vec![7]);
        assert_eq!(s.kind, vec![2]);
        assert_eq!(s.position[0], [1.0, 2.0, 3.0]);
    }

    #[test]
    fn csv_round_trip_is_exact() {
        let mut s = Snapshot::from_positions(vec![[0.1, 1.0 / 3.0, 2e-7]], vec![0.00095]);
        s.id = vec![42];
        let back = parse_particles_csv(&particles_csv_string(&s), "<memory>").unwrap();
        assert_eq!(back.position, s.position);
        assert_eq!(back.radius, s.radius);
        assert_eq!(back.id, s.id);
    }
}
