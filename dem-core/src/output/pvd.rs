//! The ParaView time-series index (`.pvd`) and a numbered series of frames.
//!
//! A `.pvd` file lists `(time, part, file)` entries. ParaView groups the entries of one time
//! step into a multiblock data set with one block per part (`particles`, `contacts`, `walls`,
//! `bonds`, ...), each part keeping its own `part` index and `name`, and animates over the
//! time steps. [`PvdIndex`] keeps such a list and writes it atomically; [`FrameSeries`] names
//! the files `<dir>/<prefix>_<part>_<frame:06>.vtu`, writes them and rewrites the index after
//! every frame, so an interrupted run still leaves a complete, openable series.

use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::vtk::{Frame, write_vtu, xml_attr};
use super::{OutputError, atomic::write_atomic};

/// One `<DataSet>` line of a `.pvd` index.
///
/// Serialisable, so that a checkpoint can store the state of a series and
/// [`FrameSeries::resume`] can continue it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PvdEntry {
    /// Simulation time of the frame, in seconds.
    pub time: f64,
    /// Part name (`particles`, `contacts`, ...), written as the `name` attribute; the `part`
    /// attribute is the index of this name in order of first appearance.
    pub part: String,
    /// The data file, relative to the directory of the `.pvd` file (or absolute).
    pub file: PathBuf,
}

/// A ParaView `.pvd` collection: time steps with several parts each.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdIndex {
    path: PathBuf,
    entries: Vec<PvdEntry>,
}

impl PvdIndex {
    /// An empty index to be written at `path` (nothing is written until [`write`](Self::write)).
    ///
    /// Start here for a custom file layout; [`FrameSeries`] does it for the usual one.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        PvdIndex { path: path.into(), entries: Vec::new() }
    }

    /// An index at `path` holding `entries`, as stored by a checkpoint.
    ///
    /// Lets a restarted run continue the index it had at the checkpoint.
    pub fn from_entries(path: impl Into<PathBuf>, entries: Vec<PvdEntry>) -> Self {
        PvdIndex { path: path.into(), entries }
    }

    /// Parses an existing `.pvd` file (ours or another code's).
    ///
    /// Lets a run continue a series whose state was not checkpointed. Entries without a
    /// `name` attribute take their `part` number as the part name.
    pub fn read(path: impl Into<PathBuf>) -> Result<Self, OutputError> {
        let path = path.into();
        let text = std::fs::read_to_string(&path).map_err(|e| OutputError::io(&path, e))?;
        let bad = |message: String| OutputError::Pvd { path: path.clone(), message };
        if !text.contains("<Collection") {
            return Err(bad("has no <Collection> element; it is not a ParaView .pvd index".to_string()));
        }
        let mut entries = Vec::new();
        let mut rest = text.as_str();
        while let Some(k) = rest.find("<DataSet") {
            rest = &rest[k + "<DataSet".len()..];
            let end = rest.find('>').ok_or_else(|| bad("a <DataSet> element is not closed".to_string()))?;
            let tag = &rest[..end];
            let n = entries.len();
            let time = xml_attr(tag, "timestep").ok_or_else(|| bad(format!("<DataSet> number {n} has no `timestep`")))?;
            let time: f64 = time.trim().parse().map_err(|_| bad(format!("<DataSet> number {n} has timestep {time:?}, not a number")))?;
            let file = xml_attr(tag, "file").ok_or_else(|| bad(format!("<DataSet> number {n} has no `file`")))?;
            let part = xml_attr(tag, "name").or_else(|| xml_attr(tag, "part")).unwrap_or_else(|| "0".to_string());
            entries.push(PvdEntry { time, part, file: PathBuf::from(file) });
        }
        Ok(PvdIndex { path, entries })
    }

    /// Where the index is written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds one part of one time step.
    ///
    /// `file` is taken like any path (absolute, or relative to the current directory) and
    /// stored relative to the `.pvd`'s directory, so the output folder can be moved as a whole.
    /// Call [`write`](Self::write) afterwards; nothing is checked until then.
    pub fn add(&mut self, time: f64, part: &str, file: &Path) {
        let base = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        self.entries.push(PvdEntry { time, part: part.to_string(), file: relative_to(base, file) });
    }

    /// All entries, in the order they were added.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Distinct part names in order of first appearance (their position is the `part` index).
    pub fn parts(&self) -> Vec<&str> {
        let mut parts: Vec<&str> = Vec::new();
        for e in &self.entries {
            if !parts.contains(&e.part.as_str()) {
                parts.push(&e.part);
            }
        }
        parts
    }

    /// Distinct times in order of first appearance.
    pub fn times(&self) -> Vec<f64> {
        let mut times: Vec<f64> = Vec::new();
        for e in &self.entries {
            if !times.iter().any(|t| t.to_bits() == e.time.to_bits()) {
                times.push(e.time);
            }
        }
        times
    }

    /// The `.pvd` XML text.
    ///
    /// Exposed for tests and for writing the index somewhere else.
    pub fn to_xml(&self) -> Result<String, OutputError> {
        let bad = |message: String| OutputError::Pvd { path: self.path.clone(), message };
        let parts = self.parts();
        let mut out = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  \
             <Collection>\n",
        );
        for (n, e) in self.entries.iter().enumerate() {
            if !e.time.is_finite() {
                return Err(bad(format!("entry {n} (part {:?}) has time {}; times must be finite", e.part, e.time)));
            }
            let file = path_to_xml(&e.file)
                .ok_or_else(|| bad(format!("entry {n} has a file name that is not valid UTF-8: {}", e.file.display())))?;
            let index = parts.iter().position(|p| *p == e.part).unwrap_or(0);
            out.push_str(&format!(
                "    <DataSet timestep=\"{:?}\" group=\"\" part=\"{index}\" name=\"{}\" file=\"{}\"/>\n",
                e.time,
                xml_escape(&e.part),
                xml_escape(&file),
            ));
        }
        out.push_str("  </Collection>\n</VTKFile>\n");
        Ok(out)
    }

    /// Writes the index atomically.
    ///
    /// Call it after every frame: ParaView (or a restart) then always finds a complete index
    /// that lists only complete files.
    pub fn write(&self) -> Result<(), OutputError> {
        let xml = self.to_xml()?;
        write_atomic(&self.path, xml.as_bytes())
    }
}

/// `file` relative to `base` (both taken relative to the current directory), falling back to
/// `file` itself where no relative path exists (another drive on Windows).
fn relative_to(base: &Path, file: &Path) -> PathBuf {
    let (Some(base), Some(target)) = (absolute_clean(base), absolute_clean(file)) else {
        return file.to_path_buf();
    };
    let b: Vec<Component> = base.components().collect();
    let t: Vec<Component> = target.components().collect();
    if b.first() != t.first() {
        return target;
    }
    let common = b.iter().zip(&t).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &t[common..] {
        rel.push(c.as_os_str());
    }
    if rel.as_os_str().is_empty() {
        rel.push(".");
    }
    rel
}

/// An absolute path with `.` and `..` resolved lexically (symbolic links are not followed).
fn absolute_clean(p: &Path) -> Option<PathBuf> {
    let abs = std::path::absolute(p).ok()?;
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    Some(out)
}

/// The path with `/` separators, as VTK expects on every platform.
fn path_to_xml(p: &Path) -> Option<String> {
    if p.is_absolute() {
        return p.to_str().map(str::to_string);
    }
    let parts: Option<Vec<&str>> = p.components().map(|c| c.as_os_str().to_str()).collect();
    Some(parts?.join("/"))
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// A numbered series of multi-part frames with its `.pvd` index.
///
/// Files are named `<dir>/<prefix>_<part>_<frame:06>.vtu` and the index `<dir>/<prefix>.pvd`
/// is rewritten after every frame.
///
/// ```
/// use dem_core::Snapshot;
/// use dem_core::output::{Cells, FrameSeries, Frame, snapshot_frame};
///
/// let dir = std::env::temp_dir().join(format!("dem_series_doc_{}", std::process::id()));
/// let mut series = FrameSeries::create(&dir, "run")?;
/// let particles = snapshot_frame(&Snapshot::from_positions(
///     vec![[0.0, 0.0, 0.0], [0.002, 0.0, 0.0]],
///     vec![0.001, 0.001],
/// ));
/// let contacts = Frame {
///     points: particles.points.clone(),
///     cells: Cells::Lines(vec![[0, 1]]),
///     ..Frame::default()
/// };
/// let files = series.write_frame(0.0, &[("particles", &particles), ("contacts", &contacts)])?;
/// assert_eq!(files[0], dir.join("run_particles_000000.vtu"));
/// assert_eq!(series.frames_written(), 1);
/// assert!(series.pvd_path().exists());
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok::<(), dem_core::output::OutputError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSeries {
    dir: PathBuf,
    prefix: String,
    frames_written: usize,
    index: PvdIndex,
}

impl FrameSeries {
    /// Starts a new series in `dir` (created if needed), replacing any index of the same prefix.
    ///
    /// An empty index is written at once, so an unwritable output directory fails at the start
    /// of a run rather than after the first hour, and with it `open_in_paraview.py`
    /// ([`paraview`](super::paraview)), which opens the series in ParaView.
    pub fn create(dir: &Path, prefix: &str) -> Result<Self, OutputError> {
        check_name("prefix", prefix)?;
        std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
        let series = Self::resume(dir, prefix, 0, Vec::new());
        series.index.write()?;
        super::paraview::write_script(series.pvd_path())?;
        Ok(series)
    }

    /// Continues a series from a checkpointed state: the next frame gets number
    /// `frames_written` and the index holds `entries` (see [`entries`](Self::entries)).
    ///
    /// Nothing is written until the next frame; files of later frames left by the interrupted
    /// run are overwritten as the numbering reaches them.
    pub fn resume(dir: &Path, prefix: &str, frames_written: usize, entries: Vec<PvdEntry>) -> Self {
        let pvd = dir.join(format!("{prefix}.pvd"));
        FrameSeries { dir: dir.to_path_buf(), prefix: prefix.to_string(), frames_written, index: PvdIndex::from_entries(pvd, entries) }
    }

    /// Continues the series whose index `<dir>/<prefix>.pvd` exists, parsing it.
    ///
    /// For restarts without a stored series state: numbering continues after the highest
    /// frame number found in the file names (or after the number of time steps listed).
    pub fn open(dir: &Path, prefix: &str) -> Result<Self, OutputError> {
        check_name("prefix", prefix)?;
        let index = PvdIndex::read(dir.join(format!("{prefix}.pvd")))?;
        let numbered: Vec<Option<usize>> = index.entries().iter().map(|e| frame_number(&e.file, prefix, &e.part)).collect();
        let frames_written = if !numbered.is_empty() && numbered.iter().all(Option::is_some) {
            numbered.iter().flatten().max().map_or(0, |m| m + 1)
        } else {
            index.times().len()
        };
        let entries = index.entries().to_vec();
        Ok(Self::resume(dir, prefix, frames_written, entries))
    }

    /// Writes one frame: each `(part, frame)` to its `.vtu` file, then the updated index.
    ///
    /// Everything is validated before the first file is written, so a bad part (named in the
    /// error) leaves neither a partial frame nor a changed index. Returns the files written,
    /// in the order of `parts`.
    pub fn write_frame(&mut self, time: f64, parts: &[(&str, &Frame)]) -> Result<Vec<PathBuf>, OutputError> {
        if !time.is_finite() {
            return Err(OutputError::InvalidFrame {
                path: None,
                field: "time".to_string(),
                reason: format!("is {time}; the frame time must be finite"),
            });
        }
        if parts.is_empty() {
            return Err(OutputError::InvalidFrame {
                path: None,
                field: "parts".to_string(),
                reason: "is empty; give at least one (part name, frame) pair".to_string(),
            });
        }
        let frame_no = self.frames_written;
        let mut files = Vec::with_capacity(parts.len());
        for (k, (part, frame)) in parts.iter().enumerate() {
            check_name("part", part)?;
            if parts[..k].iter().any(|(p, _)| p == part) {
                return Err(OutputError::InvalidName {
                    what: "part",
                    name: part.to_string(),
                    reason: "is given twice in the same frame; give each part once".to_string(),
                });
            }
            let file = self.frame_path(part, frame_no);
            frame.validate().map_err(|e| e.with_path(&file))?;
            files.push(file);
        }
        std::fs::create_dir_all(&self.dir).map_err(|e| OutputError::io(&self.dir, e))?;
        for ((_, frame), file) in parts.iter().zip(&files) {
            write_vtu(file, frame)?;
        }
        let before = self.index.entries.len();
        for ((part, _), file) in parts.iter().zip(&files) {
            self.index.add(time, part, file);
        }
        if let Err(e) = self.index.write() {
            self.index.entries.truncate(before);
            return Err(e);
        }
        self.frames_written += 1;
        Ok(files)
    }

    /// The file that `part` of frame number `frame` goes to.
    pub fn frame_path(&self, part: &str, frame: usize) -> PathBuf {
        self.dir.join(format!("{}_{}_{:06}.vtu", self.prefix, part, frame))
    }

    /// The `.pvd` index to open in ParaView.
    pub fn pvd_path(&self) -> &Path {
        self.index.path()
    }

    /// Number of frames written so far (the number the next frame gets); store it in a
    /// checkpoint together with [`entries`](Self::entries).
    pub fn frames_written(&self) -> usize {
        self.frames_written
    }

    /// The index entries so far; store them in a checkpoint to [`resume`](Self::resume).
    pub fn entries(&self) -> &[PvdEntry] {
        self.index.entries()
    }

    /// The index itself.
    pub fn index(&self) -> &PvdIndex {
        &self.index
    }

    /// The output directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file name prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }
}

/// A prefix or part name must make a plain file name on every platform.
fn check_name(what: &'static str, name: &str) -> Result<(), OutputError> {
    let ok = !name.is_empty() && !name.starts_with('.') && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(OutputError::InvalidName {
            what,
            name: name.to_string(),
            reason: "use a non-empty name of ASCII letters, digits, `_`, `-` or `.` that does not \
                     start with `.`"
                .to_string(),
        })
    }
}

/// The frame number in `<prefix>_<part>_<NNNNNN>.vtu`, if the file is named that way.
fn frame_number(file: &Path, prefix: &str, part: &str) -> Option<usize> {
    let name = file.file_name()?.to_str()?;
    let digits = name.strip_prefix(prefix)?.strip_prefix('_')?.strip_prefix(part)?.strip_prefix('_')?.strip_suffix(".vtu")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}
