//! VTK output: `.vtu` round trips, snapshot conversion, atomic writes, the `.pvd` index, and a
//! check that the files are read by the real VTK 9.1 readers.
//!
//! The real-reader check needs Debian's `python3-vtk9` for `/usr/bin/python3`
//! (`apt-get install -y python3-vtk9`). Without it `vtk9_reads_our_files` prints
//! "skipped: install python3-vtk9" to stderr and passes; the strict copy fails instead:
//!
//! ```text
//! cargo test -p tests --test vtk_output -- --ignored
//! ```

use std::path::{Path, PathBuf};
use std::process::Command;

use dem_core::Snapshot;
use dem_core::output::{
    Cells, Field, FieldData, Frame, FrameSeries, OutputError, PvdEntry, PvdIndex, read_snapshot, read_vtu, snapshot_frame,
    snapshot_from_frame, write_atomic, write_atomic_with, write_vtu,
};

/// A fresh, empty scratch directory for one test, removed when the test passes (kept for
/// inspection when it fails).
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn scratch(name: &str) -> Scratch {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dem_vtk_output_{}_{n}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

fn dir_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// Awkward values: negative zero, subnormals, values without a short decimal form, extremes.
fn awkward_snapshot() -> Snapshot {
    let n = 7;
    let tricky = [
        0.1,
        -0.0,
        1.0 / 3.0,
        f64::MIN_POSITIVE / 4.0, // subnormal
        f64::MAX,
        -1.234_567_890_123_456_7e-300,
        std::f64::consts::PI * 1e-3,
    ];
    Snapshot {
        time: 0.125,
        id: vec![0, 1, 42, u64::MAX, 1 << 63, (1 << 53) + 1, 7],
        kind: vec![0, 1, 2, u16::MAX, 0, 3, 1],
        position: (0..n).map(|i| [tricky[i], -tricky[(i + 1) % n], tricky[(i + 2) % n] * 0.5]).collect(),
        radius: (0..n).map(|i| 1e-3 + 1e-4 / (i as f64 + 3.0)).collect(),
        velocity: (0..n).map(|i| [tricky[(i + 3) % n], 1.0, -tricky[i]]).collect(),
        angular_velocity: (0..n).map(|i| [i as f64, -0.0, 1e-17 * i as f64]).collect(),
        force: (0..n).map(|i| [tricky[(i + 5) % n], 2.5, 0.0]).collect(),
        coordination: vec![0, 1, 2, 3, u32::MAX, 5, 6],
    }
}

fn lines_frame() -> Frame {
    Frame {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        cells: Cells::Lines(vec![[0, 1], [1, 2], [2, 3]]),
        point_fields: vec![Field::new("radius", FieldData::Scalars(vec![0.5, 0.25, 0.125, 0.1]))],
        cell_fields: vec![
            Field::new("normal_force", FieldData::Scalars(vec![1.0 / 3.0, 2e-9, -0.0])),
            Field::new("branch", FieldData::Vectors(vec![[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])),
            Field::new("pair_id", FieldData::Ints(vec![i64::MIN, -1, i64::MAX])),
        ],
    }
}

fn triangles_frame() -> Frame {
    Frame {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
        cells: Cells::Triangles(vec![[0, 1, 2], [0, 2, 3]]),
        point_fields: vec![],
        cell_fields: vec![Field::new("wall", FieldData::Ints(vec![3, 3]))],
    }
}

fn bits3(v: &[[f64; 3]]) -> Vec<[u64; 3]> {
    v.iter().map(|p| [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()]).collect()
}

fn field_bits(f: &FieldData) -> Vec<u64> {
    match f {
        FieldData::Scalars(v) => v.iter().map(|x| x.to_bits()).collect(),
        FieldData::Vectors(v) => v.iter().flatten().map(|x| x.to_bits()).collect(),
        FieldData::Ints(v) => v.iter().map(|&x| x as u64).collect(),
    }
}

/// Equal bit for bit (so that -0.0 differs from 0.0), field kinds and order included.
fn assert_frames_identical(a: &Frame, b: &Frame) {
    assert_eq!(bits3(&a.points), bits3(&b.points), "points");
    assert_eq!(a.cells, b.cells, "cells");
    for (fa, fb) in [(&a.point_fields, &b.point_fields), (&a.cell_fields, &b.cell_fields)] {
        assert_eq!(fa.len(), fb.len());
        for (x, y) in fa.iter().zip(fb) {
            assert_eq!(x.name, y.name);
            assert_eq!(std::mem::discriminant(&x.data), std::mem::discriminant(&y.data), "kind of {}", x.name);
            assert_eq!(field_bits(&x.data), field_bits(&y.data), "values of {}", x.name);
        }
    }
}

#[test]
fn vtu_round_trip_is_bit_exact() {
    let dir = scratch("roundtrip");
    let frames = [
        ("particles", snapshot_frame(&awkward_snapshot())),
        ("lines", lines_frame()),
        ("triangles", triangles_frame()),
        ("empty", Frame::default()),
        ("no_bonds", no_bonds_frame()),
    ];
    for (name, frame) in &frames {
        let path = dir.join(format!("{name}.vtu"));
        write_vtu(&path, frame).unwrap();
        let back = read_vtu(&path).unwrap();
        assert_frames_identical(frame, &back);
        // Writing what was read gives the same bytes.
        let again = dir.join(format!("{name}_again.vtu"));
        write_vtu(&again, &back).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap());
    }
    let text = std::fs::read_to_string(dir.join("particles.vtu")).unwrap();
    assert!(text.starts_with("<?xml"));
    assert!(text.contains(r#"type="UnstructuredGrid""#));
    assert!(text.contains(r#"byte_order="LittleEndian""#));
    assert!(text.contains(r#"header_type="UInt64""#));
    assert!(text.contains(r#"format="binary""#));
    assert!(!text.contains(r#"format="ascii""#) && !text.contains("AppendedData"));
    assert!(text.contains(r#"type="Float64" Name="Points""#));
    assert!(text.contains(r#"type="Int64" Name="id""#));
    assert_eq!(dir_names(&dir).iter().filter(|n| n.contains(".tmp")).count(), 0);
}

#[test]
fn snapshot_frame_snapshot_round_trip() {
    let dir = scratch("snapshot");
    let s = awkward_snapshot();
    let frame = snapshot_frame(&s);
    let names: Vec<&str> = frame.point_fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["id", "type", "radius", "velocity", "angular_velocity", "force", "coordination"]);
    assert_eq!(frame.cells, Cells::Vertices);
    assert_eq!(frame.num_cells(), s.len());

    let back = snapshot_from_frame(&frame, s.time).unwrap();
    assert_eq!(back, s);
    assert_eq!(bits3(&back.position), bits3(&s.position));

    let path = dir.join("pile.vtu");
    write_vtu(&path, &frame).unwrap();
    let read = read_snapshot(&path, 0.125).unwrap();
    assert_eq!(read, s);
    assert_eq!(bits3(&read.velocity), bits3(&s.velocity));
    assert_eq!(bits3(&read.angular_velocity), bits3(&s.angular_velocity));
    assert_eq!(read.id[3], u64::MAX);

    // Only radius is required: defaults for the rest.
    let minimal = Frame {
        points: vec![[0.0; 3], [1.0, 0.0, 0.0]],
        point_fields: vec![Field::new("radius", FieldData::Scalars(vec![0.5, 0.5]))],
        ..Frame::default()
    };
    let m = snapshot_from_frame(&minimal, 2.0).unwrap();
    assert_eq!(m, Snapshot { time: 2.0, ..Snapshot::from_positions(minimal.points.clone(), vec![0.5, 0.5]) });
}

#[test]
fn pile_from_another_code_reads() {
    // ASCII .vtu as other codes write it: Float32 points, Int32 connectivity, float ids,
    // LIGGGHTS-style names and a tensor field that a Frame cannot hold (skipped).
    let dir = scratch("foreign");
    let path = dir.join("liggghts.vtu");
    std::fs::write(
        &path,
        r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <UnstructuredGrid>
    <Piece NumberOfPoints="3" NumberOfCells="3">
      <PointData Scalars="radius">
        <DataArray type="Float32" Name="radius" format="ascii">0.5 0.25 0.125</DataArray>
        <DataArray type="Float64" Name="id" format="ascii">10 11 12</DataArray>
        <DataArray type="Int32" Name="type" format="ascii">1 2 1</DataArray>
        <DataArray type="Float64" Name="v" NumberOfComponents="3" format="ascii">1 2 3 4 5 6 7 8 9</DataArray>
        <DataArray type="Float64" Name="stress" NumberOfComponents="9" format="ascii">
          0 0 0 0 0 0 0 0 0  0 0 0 0 0 0 0 0 0  0 0 0 0 0 0 0 0 0
        </DataArray>
      </PointData>
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray>
      </Points>
      <Cells>
        <DataArray type="Int32" Name="connectivity" format="ascii">0 1 2</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">1 2 3</DataArray>
        <DataArray type="UInt8" Name="types" format="ascii">1 1 1</DataArray>
      </Cells>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"#,
    )
    .unwrap();
    let frame = read_vtu(&path).unwrap();
    assert_eq!(frame.cells, Cells::Vertices);
    assert!(frame.point_field("stress").is_none());
    let s = read_snapshot(&path, 1.5).unwrap();
    assert_eq!(s.time, 1.5);
    assert_eq!(s.id, [10, 11, 12]);
    assert_eq!(s.kind, [1, 2, 1]);
    assert_eq!(s.radius, [0.5, 0.25, 0.125]);
    assert_eq!(s.velocity[2], [7.0, 8.0, 9.0]);
    assert_eq!(s.force, vec![[0.0; 3]; 3]);
    assert_eq!(s.position[1], [1.0, 0.0, 0.0]);
}

#[test]
fn bad_files_give_errors_not_panics() {
    let dir = scratch("badfiles");
    let good = dir.join("good.vtu");
    write_vtu(&good, &snapshot_frame(&awkward_snapshot())).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let garbage = dir.join("garbage.vtu");
    std::fs::write(&garbage, b"this is not xml").unwrap();
    let truncated = dir.join("truncated.vtu");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // Inputs on which vtkio itself panics (unwrap on a missing <Points>, an empty array).
    let no_points = dir.join("no_points.vtu");
    std::fs::write(
        &no_points,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
           <UnstructuredGrid><Piece NumberOfPoints="2" NumberOfCells="0"></Piece></UnstructuredGrid>
           </VTKFile>"#,
    )
    .unwrap();
    let empty_array = dir.join("empty_array.vtu");
    std::fs::write(
        &empty_array,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
           <UnstructuredGrid><Piece NumberOfPoints="1" NumberOfCells="0">
           <Points><DataArray type="Float64" NumberOfComponents="3" format="binary"></DataArray></Points>
           </Piece></UnstructuredGrid></VTKFile>"#,
    )
    .unwrap();
    let polydata = dir.join("poly.vtu");
    std::fs::write(
        &polydata,
        r#"<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
           <PolyData><Piece NumberOfPoints="1"><Points>
           <DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0</DataArray>
           </Points></Piece></PolyData></VTKFile>"#,
    )
    .unwrap();
    for p in [&garbage, &truncated, &no_points, &empty_array, &polydata] {
        let e = read_vtu(p).unwrap_err();
        assert!(matches!(e, OutputError::Vtk { .. }), "{e}");
        assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    }

    // A damaged data array (vtkio alone would drop it silently) is reported by name:
    // 16 base64 characters (12 bytes) cut out of the radius values.
    let text = String::from_utf8(bytes).unwrap();
    let start = text.find(r#"Name="radius""#).unwrap();
    let data = start + text[start..].find('>').unwrap() + 1;
    let mut damaged = text.clone();
    damaged.replace_range(data + 12..data + 28, "");
    let damaged_path = dir.join("damaged.vtu");
    std::fs::write(&damaged_path, damaged).unwrap();
    let e = read_vtu(&damaged_path).unwrap_err();
    assert!(e.to_string().contains("`radius`"), "{e}");

    let missing = read_vtu(&dir.join("does_not_exist.vtu")).unwrap_err();
    assert!(matches!(missing, OutputError::Io { .. }), "{missing}");
    assert!(missing.to_string().contains("does_not_exist.vtu"));

    // No radius: the error names the field and the file.
    let no_radius = dir.join("no_radius.vtu");
    write_vtu(&no_radius, &lines_frame_without_radius()).unwrap();
    let e = read_snapshot(&no_radius, 0.0).unwrap_err();
    assert!(matches!(e, OutputError::MissingField { .. }), "{e}");
    assert!(e.to_string().contains("`radius`") && e.to_string().contains("no_radius.vtu"));
}

/// Points but no cells: a bond part once every bond has broken.
fn no_bonds_frame() -> Frame {
    Frame { cells: Cells::Lines(vec![]), cell_fields: vec![], ..lines_frame() }
}

fn lines_frame_without_radius() -> Frame {
    Frame { point_fields: vec![], ..lines_frame() }
}

#[test]
fn malformed_frames_are_refused_naming_the_field() {
    let dir = scratch("malformed");
    let path = dir.join("bad.vtu");
    let mut wrong_len = snapshot_frame(&awkward_snapshot());
    if let FieldData::Vectors(v) = &mut wrong_len.point_fields[3].data {
        v.pop();
    }
    let mut short_snapshot = awkward_snapshot();
    short_snapshot.radius.pop();
    let mut nan_point = lines_frame();
    nan_point.points[1][2] = f64::NAN;
    let mut inf_field = lines_frame();
    inf_field.cell_fields[0].data = FieldData::Scalars(vec![1.0, f64::INFINITY, 0.0]);
    let mut out_of_range = lines_frame();
    out_of_range.cells = Cells::Lines(vec![[0, 1], [1, 4]]);
    out_of_range.cell_fields.clear();
    let mut duplicate = lines_frame();
    duplicate.cell_fields[1].name = "normal_force".to_string();
    let mut cell_len = triangles_frame();
    cell_len.cell_fields[0].data = FieldData::Ints(vec![1, 2, 3]);
    let mut bad_name = lines_frame();
    bad_name.point_fields[0].name = "a<b".to_string();

    let cases: Vec<(Frame, &str)> = vec![
        (wrong_len, "`velocity`"),
        (snapshot_frame(&short_snapshot), "`radius`"),
        (nan_point, "`points`"),
        (inf_field, "`normal_force`"),
        (out_of_range, "`cells`"),
        (duplicate, "`normal_force`"),
        (cell_len, "`wall`"),
        (bad_name, "`a<b`"),
    ];
    for (frame, field) in cases {
        let e = frame.validate().unwrap_err();
        assert!(matches!(e, OutputError::InvalidFrame { .. }), "{e}");
        assert!(e.to_string().contains(field), "{e} should name {field}");
        let e = write_vtu(&path, &frame).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
        assert!(e.to_string().contains("bad.vtu"), "{e} should name the file");
        assert!(!path.exists(), "nothing is written for an invalid frame");
    }
    let e = write_vtu(&path, &{
        let mut f = lines_frame();
        f.point_fields[0].data = FieldData::Scalars(vec![1.0]);
        f
    })
    .unwrap_err();
    assert!(e.to_string().contains("has 1 values but the frame has 4 points"), "{e}");

    // A snapshot field of the wrong kind or length.
    let mut f = snapshot_frame(&awkward_snapshot());
    f.point_fields[3].data = FieldData::Scalars(vec![0.0; 7]);
    let e = snapshot_from_frame(&f, 0.0).unwrap_err();
    assert!(e.to_string().contains("`velocity`"), "{e}");
    let mut f = snapshot_frame(&awkward_snapshot());
    f.point_fields[1].data = FieldData::Ints(vec![70000; 7]);
    let e = snapshot_from_frame(&f, 0.0).unwrap_err();
    assert!(e.to_string().contains("`type`"), "{e}");
    assert_eq!(dir_names(&dir), Vec::<String>::new());
}

#[test]
fn atomic_writes_leave_no_temp_and_no_partial_file() {
    let dir = scratch("atomic");
    let path = dir.join("result.txt");
    write_atomic(&path, b"first complete version").unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"first complete version");
    assert_eq!(dir_names(&dir), ["result.txt"]);

    write_atomic_with(&path, |w| {
        w.write_all(b"second ")?;
        w.write_all(b"version")
    })
    .unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"second version");
    assert_eq!(dir_names(&dir), ["result.txt"]);

    // A writer that fails half-way: the old file stays, no temporary remains.
    let big = vec![b'x'; 1 << 20];
    let e = write_atomic_with(&path, |w| {
        w.write_all(&big)?;
        Err(std::io::Error::other("disk full (simulated)"))
    })
    .unwrap_err();
    assert!(e.to_string().contains("result.txt") && e.to_string().contains("disk full"));
    assert_eq!(std::fs::read(&path).unwrap(), b"second version");
    assert_eq!(dir_names(&dir), ["result.txt"]);

    // A writer that panics half-way: the same.
    let r = std::panic::catch_unwind(|| {
        let _ = write_atomic_with(&path, |w| {
            w.write_all(&big)?;
            panic!("writer panicked (simulated)")
        });
    });
    assert!(r.is_err());
    assert_eq!(std::fs::read(&path).unwrap(), b"second version");
    assert_eq!(dir_names(&dir), ["result.txt"]);

    // A missing directory is an I/O error naming the file.
    let e = write_atomic(&dir.join("no_such_dir").join("x.txt"), b"x").unwrap_err();
    assert!(matches!(e, OutputError::Io { .. }));
    assert!(e.to_string().contains("x.txt"), "{e}");

    // A reader never sees a partial file while writes go on.
    let stop = std::sync::atomic::AtomicBool::new(false);
    let a = vec![b'a'; 200_000];
    let b = vec![b'b'; 300_000];
    std::thread::scope(|s| {
        s.spawn(|| {
            for i in 0..40 {
                write_atomic(&path, if i % 2 == 0 { &a } else { &b }).unwrap();
            }
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        while !stop.load(std::sync::atomic::Ordering::SeqCst) {
            let got = std::fs::read(&path).unwrap();
            assert!(got == b"second version" || got == a || got == b, "partial file of {} bytes", got.len());
        }
    });
    assert_eq!(dir_names(&dir), ["result.txt"]);
}

/// `(timestep, part, name, file)` of every `<DataSet>` in a `.pvd` text.
fn pvd_datasets(text: &str) -> Vec<(String, String, String, String)> {
    let attr = |tag: &str, key: &str| {
        let k = tag.find(&format!(" {key}=\"")).unwrap() + key.len() + 3;
        tag[k..k + tag[k..].find('"').unwrap()].to_string()
    };
    text.split("<DataSet")
        .skip(1)
        .map(|t| {
            let tag = &t[..t.find("/>").unwrap()];
            (attr(tag, "timestep"), attr(tag, "part"), attr(tag, "name"), attr(tag, "file"))
        })
        .collect()
}

#[test]
fn frame_series_lists_parts_and_times() {
    let dir = scratch("series");
    let out = dir.join("out");
    let mut series = FrameSeries::create(&out, "run").unwrap();
    assert_eq!(series.pvd_path(), out.join("run.pvd"));
    assert!(series.pvd_path().exists(), "an empty index is written at once");
    assert!(pvd_datasets(&std::fs::read_to_string(series.pvd_path()).unwrap()).is_empty());

    let particles = snapshot_frame(&awkward_snapshot());
    let contacts = lines_frame();
    let walls = triangles_frame();
    let times = [0.0, 1e-7, 2.5e-3];
    for (k, &t) in times.iter().enumerate() {
        let parts: Vec<(&str, &Frame)> = if k == 1 {
            vec![("particles", &particles), ("contacts", &contacts)]
        } else {
            vec![("particles", &particles), ("contacts", &contacts), ("walls", &walls)]
        };
        let files = series.write_frame(t, &parts).unwrap();
        assert_eq!(files.len(), parts.len());
        assert_eq!(files[0], out.join(format!("run_particles_{k:06}.vtu")));
        assert_eq!(series.frames_written(), k + 1);
        // After every frame the index is complete and lists only existing files.
        let listed = pvd_datasets(&std::fs::read_to_string(series.pvd_path()).unwrap());
        assert!(listed.iter().all(|d| out.join(&d.3).exists()));
    }
    let text = std::fs::read_to_string(series.pvd_path()).unwrap();
    assert!(text.contains(r#"<VTKFile type="Collection""#));
    let listed = pvd_datasets(&text);
    assert_eq!(listed.len(), 8);
    assert_eq!(listed[0], ("0.0".into(), "0".into(), "particles".into(), "run_particles_000000.vtu".into()));
    assert_eq!(listed[4], ("1e-7".into(), "1".into(), "contacts".into(), "run_contacts_000001.vtu".into()));
    assert_eq!(listed[7], ("0.0025".into(), "2".into(), "walls".into(), "run_walls_000002.vtu".into()));
    let index = series.index();
    assert_eq!(index.parts(), ["particles", "contacts", "walls"]);
    assert_eq!(index.times(), times);
    assert_eq!(read_vtu(&out.join("run_walls_000002.vtu")).unwrap(), walls);
    assert_eq!(dir_names(&out).iter().filter(|n| n.contains(".tmp")).count(), 0);

    // The index parses back to the same entries.
    let parsed = PvdIndex::read(series.pvd_path()).unwrap();
    assert_eq!(parsed.entries(), series.entries());

    // A bad part leaves neither files nor index changes.
    let mut bad = lines_frame();
    bad.cell_fields[2].data = FieldData::Ints(vec![1]);
    let before = dir_names(&out);
    let e = series.write_frame(3.0, &[("particles", &particles), ("contacts", &bad)]).unwrap_err();
    assert!(e.to_string().contains("`pair_id`"), "{e}");
    assert!(e.to_string().contains("run_contacts_000003.vtu"), "{e}");
    assert_eq!(dir_names(&out), before);
    assert_eq!(series.frames_written(), 3);
    assert_eq!(std::fs::read_to_string(series.pvd_path()).unwrap(), text);
    for (t, parts) in [
        (f64::NAN, vec![("particles", &particles)]),
        (1.0, vec![("a/b", &particles)]),
        (1.0, vec![("p", &particles), ("p", &particles)]),
        (1.0, vec![]),
    ] {
        assert!(series.write_frame(t, &parts).is_err());
    }
    assert!(FrameSeries::create(&out, "../escape").is_err());
    assert_eq!(dir_names(&out), before);
}

#[test]
fn frame_series_resumes_after_restart() {
    let dir = scratch("resume");
    let frame = snapshot_frame(&awkward_snapshot());
    let mut series = FrameSeries::create(&dir, "sim").unwrap();
    series.write_frame(0.0, &[("particles", &frame)]).unwrap();
    series.write_frame(0.5, &[("particles", &frame)]).unwrap();

    // A checkpoint stores the counter and the entries (serde).
    let stored = serde_json::to_string(&(series.frames_written(), series.entries())).unwrap();
    series.write_frame(1.0, &[("particles", &frame)]).unwrap(); // after the checkpoint
    drop(series);

    let (n, entries): (usize, Vec<PvdEntry>) = serde_json::from_str(&stored).unwrap();
    let mut resumed = FrameSeries::resume(&dir, "sim", n, entries);
    assert_eq!(resumed.frames_written(), 2);
    let files = resumed.write_frame(0.75, &[("particles", &frame)]).unwrap();
    assert_eq!(files, [dir.join("sim_particles_000002.vtu")]);
    assert_eq!(resumed.index().times(), [0.0, 0.5, 0.75]);
    let on_disk = PvdIndex::read(resumed.pvd_path()).unwrap();
    assert_eq!(on_disk.times(), [0.0, 0.5, 0.75]);

    // Without a stored state: parse the existing index and continue the numbering.
    let mut opened = FrameSeries::open(&dir, "sim").unwrap();
    assert_eq!(opened.frames_written(), 3);
    assert_eq!(opened.entries(), resumed.entries());
    let files = opened.write_frame(1.0, &[("particles", &frame)]).unwrap();
    assert_eq!(files, [dir.join("sim_particles_000003.vtu")]);
    assert!(FrameSeries::open(&dir, "nothing_here").is_err());
}

#[test]
fn pvd_index_stores_files_relative_to_its_directory() {
    let dir = scratch("pvdrel");
    std::fs::create_dir_all(dir.join("vtu")).unwrap();
    let mut index = PvdIndex::new(dir.join("index").join("all.pvd"));
    index.add(0.0, "particles", &dir.join("vtu").join("p_0.vtu"));
    index.add(0.0, "walls", &dir.join("index").join("./w_0.vtu"));
    index.add(1.0, "particles", &dir.join("vtu").join("p_1.vtu"));
    assert_eq!(index.entries()[0].file, Path::new("../vtu/p_0.vtu"));
    assert_eq!(index.entries()[1].file, Path::new("w_0.vtu"));
    std::fs::create_dir_all(dir.join("index")).unwrap();
    index.write().unwrap();
    let listed = pvd_datasets(&std::fs::read_to_string(index.path()).unwrap());
    assert_eq!(listed[0].3, "../vtu/p_0.vtu");
    assert_eq!(listed[2].1, "0");
    assert_eq!(listed[1].1, "1");
    let mut bad = index.clone();
    bad.add(f64::INFINITY, "particles", Path::new("x.vtu"));
    let e = bad.write().unwrap_err();
    assert!(e.to_string().contains("all.pvd"), "{e}");
}

// ---------------------------------------------------------------------------------------
// The real reader: VTK 9.1 through Debian's python3-vtk9.
// ---------------------------------------------------------------------------------------

const PYTHON: &str = "/usr/bin/python3";

/// Reads every `.pvd` given (parsing it, then reading each listed file with
/// vtkXMLUnstructuredGridReader) and every `.vtu` given, and prints what VTK saw as JSON.
const VTK_READER_SCRIPT: &str = r#"
import json, os, sys
import xml.etree.ElementTree as ET
from vtkmodules.vtkCommonCore import vtkIdList, vtkOutputWindow, vtkStringOutputWindow, vtkVersion
from vtkmodules.vtkIOXML import vtkXMLGenericDataObjectReader, vtkXMLUnstructuredGridReader

log = vtkStringOutputWindow()
vtkOutputWindow.SetInstance(log)

def arrays(data):
    out = []
    for i in range(data.GetNumberOfArrays()):
        a = data.GetArray(i)
        n = a.GetNumberOfTuples() * a.GetNumberOfComponents()
        out.append({"name": a.GetName(), "type": a.GetDataTypeAsString(),
                    "components": a.GetNumberOfComponents(),
                    "values": [a.GetValue(k) for k in range(n)]})
    return out

def read_vtu(path):
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    ids = vtkIdList()
    cells = []
    for c in range(g.GetNumberOfCells()):
        g.GetCellPoints(c, ids)
        cells.append([g.GetCellType(c)] + [ids.GetId(k) for k in range(ids.GetNumberOfIds())])
    pts = g.GetPoints()
    points = [list(pts.GetPoint(p)) for p in range(g.GetNumberOfPoints())] if pts else []
    generic = vtkXMLGenericDataObjectReader()
    generic.SetFileName(path)
    generic.Update()
    out = generic.GetOutput()
    return {"error_code": r.GetErrorCode(), "points": points, "cells": cells,
            "points_type": pts.GetData().GetDataTypeAsString() if pts else None,
            "point_data": arrays(g.GetPointData()), "cell_data": arrays(g.GetCellData()),
            "generic_class": out.GetClassName() if out else None,
            "generic_points": out.GetNumberOfPoints() if out else None}

result = {"vtk_version": vtkVersion.GetVTKVersion(), "files": {}, "pvd": {}}
for path in sys.argv[1:]:
    if path.endswith(".pvd"):
        root = ET.parse(path).getroot()
        assert root.get("type") == "Collection", root.get("type")
        entries = []
        for ds in root.iter("DataSet"):
            f = os.path.join(os.path.dirname(path), ds.get("file"))
            entries.append({"timestep": float(ds.get("timestep")), "part": int(ds.get("part")),
                            "name": ds.get("name"), "file": ds.get("file"), "data": read_vtu(f)})
        result["pvd"][path] = entries
    else:
        result["files"][path] = read_vtu(path)
result["log"] = log.GetOutput()
print(json.dumps(result))
"#;

fn python_has_vtk() -> bool {
    Command::new(PYTHON).args(["-c", "import vtkmodules.vtkIOXML"]).output().map(|o| o.status.success()).unwrap_or(false)
}

fn run_vtk_reader(paths: &[&Path]) -> serde_json::Value {
    let out = Command::new(PYTHON).arg("-c").arg(VTK_READER_SCRIPT).args(paths).output().expect("run /usr/bin/python3");
    // VTK reports through its output window (captured in "log") or its logger (stderr).
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the VTK reader script failed:\n{stderr}");
    assert!(!stderr.contains("ERR") && !stderr.contains("WARN"), "VTK complained:\n{stderr}");
    serde_json::from_slice(&out.stdout).expect("JSON from the VTK reader script")
}

fn as_f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// What VTK read for one file equals the frame, value for value (bit for bit for reals).
fn assert_vtk_saw(seen: &serde_json::Value, frame: &Frame) {
    assert_eq!(seen["error_code"], 0, "{seen}");
    assert_eq!(seen["generic_class"], "vtkUnstructuredGrid");
    assert_eq!(seen["generic_points"], frame.points.len());
    assert_eq!(seen["points_type"], "double");
    let pts: Vec<[f64; 3]> = seen["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = as_f64s(p);
            [p[0], p[1], p[2]]
        })
        .collect();
    assert_eq!(bits3(&pts), bits3(&frame.points));

    let cells: Vec<Vec<u64>> =
        seen["cells"].as_array().unwrap().iter().map(|c| c.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect()).collect();
    let expected: Vec<Vec<u64>> = match &frame.cells {
        Cells::Vertices => (0..frame.points.len() as u64).map(|i| vec![1, i]).collect(),
        Cells::Lines(l) => l.iter().map(|&[a, b]| vec![3, a.into(), b.into()]).collect(),
        Cells::Triangles(t) => t.iter().map(|&[a, b, c]| vec![5, a.into(), b.into(), c.into()]).collect(),
    };
    assert_eq!(cells, expected);

    for (key, fields) in [("point_data", &frame.point_fields), ("cell_data", &frame.cell_fields)] {
        let arrays = seen[key].as_array().unwrap();
        assert_eq!(arrays.len(), fields.len(), "{key}");
        for (a, f) in arrays.iter().zip(fields) {
            assert_eq!(a["name"], f.name.as_str());
            match &f.data {
                FieldData::Scalars(_) => {
                    assert_eq!((&a["type"], &a["components"]), (&"double".into(), &1.into()));
                    let got: Vec<u64> = as_f64s(&a["values"]).iter().map(|x| x.to_bits()).collect();
                    assert_eq!(got, field_bits(&f.data), "{}", f.name);
                }
                FieldData::Vectors(_) => {
                    assert_eq!((&a["type"], &a["components"]), (&"double".into(), &3.into()));
                    let got: Vec<u64> = as_f64s(&a["values"]).iter().map(|x| x.to_bits()).collect();
                    assert_eq!(got, field_bits(&f.data), "{}", f.name);
                }
                FieldData::Ints(v) => {
                    assert_eq!(a["components"], 1);
                    let t = a["type"].as_str().unwrap();
                    assert!(t == "long" || t == "long long" || t == "vtkTypeInt64", "{t}");
                    let got: Vec<i64> = a["values"].as_array().unwrap().iter().map(|x| x.as_i64().unwrap()).collect();
                    assert_eq!(&got, v, "{}", f.name);
                }
            }
        }
    }
}

fn check_vtk9_reads_our_files() {
    let dir = scratch("vtk9");
    let particles = snapshot_frame(&awkward_snapshot());
    let contacts = lines_frame();
    let walls = triangles_frame();
    let mut series = FrameSeries::create(&dir, "run").unwrap();
    series.write_frame(0.0, &[("particles", &particles), ("contacts", &contacts), ("walls", &walls)]).unwrap();
    let no_bonds = no_bonds_frame();
    series.write_frame(2.5e-3, &[("particles", &particles), ("walls", &walls), ("bonds", &no_bonds)]).unwrap();
    let empty = dir.join("empty.vtu");
    write_vtu(&empty, &Frame::default()).unwrap();

    let seen = run_vtk_reader(&[series.pvd_path(), &empty]);
    assert!(seen["vtk_version"].as_str().unwrap().starts_with("9."), "{seen}");
    assert_eq!(seen["log"], "", "VTK printed errors or warnings");
    assert_vtk_saw(&seen["files"][empty.to_str().unwrap()], &Frame::default());

    let entries = seen["pvd"][series.pvd_path().to_str().unwrap()].as_array().unwrap();
    let expected: [(f64, u64, &str, &Frame); 6] = [
        (0.0, 0, "particles", &particles),
        (0.0, 1, "contacts", &contacts),
        (0.0, 2, "walls", &walls),
        (2.5e-3, 0, "particles", &particles),
        (2.5e-3, 2, "walls", &walls),
        (2.5e-3, 3, "bonds", &no_bonds),
    ];
    assert_eq!(entries.len(), expected.len());
    for (e, (t, part, name, frame)) in entries.iter().zip(expected) {
        assert_eq!(e["timestep"].as_f64().unwrap(), t);
        assert_eq!(e["part"], part);
        assert_eq!(e["name"], name);
        assert_vtk_saw(&e["data"], frame);
    }
}

/// Has VTK re-save `src` as `<dir>/<mode>.vtu` in each of VTK's XML writer modes.
const VTK_WRITER_SCRIPT: &str = r#"
import os, sys
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader, vtkXMLUnstructuredGridWriter
src, out = sys.argv[1], sys.argv[2]
r = vtkXMLUnstructuredGridReader()
r.SetFileName(src)
r.Update()
for mode in ["binary", "ascii", "appended_base64", "appended_raw", "binary_zlib"]:
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(r.GetOutput())
    w.SetFileName(os.path.join(out, mode + ".vtu"))
    w.SetCompressorTypeToNone()
    if mode == "binary":
        w.SetDataModeToBinary()
    elif mode == "ascii":
        w.SetDataModeToAscii()
    elif mode == "appended_base64":
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOn()
    elif mode == "appended_raw":
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOff()
    else:
        w.SetDataModeToBinary()
        w.SetCompressorTypeToZLib()
    assert w.Write() == 1, mode
"#;

/// Files that VTK itself writes: read exactly in the modes vtkio supports, refused with an
/// error naming the file (no panic) in the others.
fn check_we_read_vtk9_files() {
    let dir = scratch("vtk9_written");
    let original = lines_frame();
    let src = dir.join("ours.vtu");
    write_vtu(&src, &original).unwrap();
    let out = Command::new(PYTHON).arg("-c").arg(VTK_WRITER_SCRIPT).arg(&src).arg(&*dir).output().expect("run /usr/bin/python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for mode in ["binary", "ascii", "appended_base64"] {
        let frame = read_vtu(&dir.join(format!("{mode}.vtu"))).unwrap_or_else(|e| panic!("{mode}: {e}"));
        if mode == "ascii" {
            assert_eq!(frame, original, "{mode}"); // VTK's ASCII keeps ~17 digits
        } else {
            assert_frames_identical(&frame, &original);
        }
    }
    for mode in ["appended_raw", "binary_zlib"] {
        let path = dir.join(format!("{mode}.vtu"));
        let e = read_vtu(&path).unwrap_err();
        assert!(e.to_string().contains(&format!("{mode}.vtu")), "{e}");
    }
}

/// VTK 9.1's own XML readers read our `.vtu` files and `.pvd` index exactly; skipped (with a
/// message on stderr) where `/usr/bin/python3` has no `vtk` module.
#[test]
fn vtk9_reads_our_files() {
    if !python_has_vtk() {
        // Written to the stderr handle itself: the test harness captures `eprintln!`.
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr().lock(),
            "vtk9_reads_our_files skipped: install python3-vtk9 (apt-get install -y python3-vtk9) \
             so that /usr/bin/python3 can import vtk; then this test checks our files with VTK 9.1"
        );
        return;
    }
    check_vtk9_reads_our_files();
    check_we_read_vtk9_files();
}

/// The same check, failing instead of skipping when VTK is missing:
/// `cargo test -p tests --test vtk_output -- --ignored`.
#[test]
#[ignore = "needs python3-vtk9; run with `cargo test -p tests --test vtk_output -- --ignored`"]
fn vtk9_reads_our_files_strict() {
    assert!(python_has_vtk(), "/usr/bin/python3 cannot import vtk: install python3-vtk9 (apt-get install -y python3-vtk9)");
    check_vtk9_reads_our_files();
    check_we_read_vtk9_files();
}
