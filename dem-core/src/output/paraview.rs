//! A `pvpython` script written next to every `.pvd` series (`open_in_paraview.py`): it
//! opens the series with the particles as spheres of their own radius, bonds and
//! contacts as lines, walls as surfaces, coloured by speed, and with `--png FILE` it
//! renders the last frame to a picture without a window (`pvbatch`).
//!
//! The script reads the `.pvd` it sits beside at run time, so it needs no update as
//! frames are added and works for any set of parts (`particles`, `bonds`, `contacts`,
//! `walls`, `platens`, ...): parts whose frames have a `radius` point array are drawn as
//! spheres, parts with line cells as lines, the others as surfaces.

use std::path::{Path, PathBuf};

use super::{OutputError, atomic::write_atomic};

/// File name of the script, in the directory of its `.pvd`.
pub const SCRIPT_NAME: &str = "open_in_paraview.py";

/// The script's text for the index `pvd_name` (a file name in the script's directory).
///
/// ```
/// let text = dem_core::output::paraview::script("frame.pvd");
/// assert!(text.contains("PVD = \"frame.pvd\""));
/// assert!(text.contains("Glyph("));
/// ```
pub fn script(pvd_name: &str) -> String {
    let quoted = pvd_name.replace('\\', "\\\\").replace('"', "\\\"");
    SCRIPT.replace("@PVD@", &quoted)
}

/// Writes [`script`] for `pvd` (a `.pvd` path) beside it, atomically; returns its path.
pub fn write_script(pvd: &Path) -> Result<PathBuf, OutputError> {
    let name = pvd.file_name().and_then(|n| n.to_str()).ok_or_else(|| OutputError::Pvd {
        path: pvd.to_path_buf(),
        message: "has no UTF-8 file name, so no ParaView script can name it".into(),
    })?;
    let path = pvd.with_file_name(SCRIPT_NAME);
    write_atomic(&path, script(name).as_bytes())?;
    Ok(path)
}

const SCRIPT: &str = r#"# Opens the DEM frames of this directory in ParaView: particles as spheres of their
# own radius, bonds and contacts as lines, walls as surfaces, all coloured by speed
# (velocity magnitude). Written by dem-core next to the .pvd index it opens.
#
#   pvpython open_in_paraview.py               # opens a window (or: ParaView, View >
#                                              # Python Shell > Run Script)
#   pvbatch open_in_paraview.py --png view.png # renders the last frame, no window
import os
import sys
import xml.etree.ElementTree as ET

from paraview.simple import *  # noqa: F401,F403 (ParaView's own scripting module)

PVD = "@PVD@"
HERE = os.path.dirname(os.path.abspath(__file__))


def parts(pvd):
    """Part names in the order of their index in the .pvd (our `name` attribute)."""
    names = []
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        name = ds.get("name") or ds.get("part")
        if name not in names:
            names.append(name)
    return names


def extract(reader, names, name):
    """One part of the multiblock the .pvd reader gives (one block per part)."""
    block = ExtractBlock(Input=reader)
    try:
        block.Selectors = ["/Root/" + name]  # ParaView 5.10 and later
    except AttributeError:
        block.BlockIndices = [names.index(name) + 1]  # older: flat index, 0 is the root
    return MergeBlocks(Input=block)


def point_arrays(source):
    source.UpdatePipeline()
    return [source.PointData.GetArray(i).Name for i in range(source.PointData.GetNumberOfArrays())]


def colour_by_speed(display, source, view):
    arrays = point_arrays(source)
    if "velocity" in arrays:
        ColorBy(display, ("POINTS", "velocity", "Magnitude"))
        display.RescaleTransferFunctionToDataRange(True, False)
        display.SetScalarBarVisibility(view, True)
        bar = GetScalarBar(GetColorTransferFunction("velocity"), view)
        bar.Title = "speed [m/s]"
        bar.ComponentTitle = ""
        bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
        bar.TitleFontSize = 14
        bar.LabelFontSize = 12
        return True
    ColorBy(display, None)
    return False


def main(argv):
    png = argv[argv.index("--png") + 1] if "--png" in argv else None
    pvd = os.path.join(HERE, PVD)
    names = parts(pvd)
    reader = PVDReader(FileName=pvd)
    reader.UpdatePipelineInformation()
    view = GetActiveViewOrCreate("RenderView")
    view.Background = [1.0, 1.0, 1.0]
    try:
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    view.OrientationAxesVisibility = 1
    # The last frame first, so that colour ranges are those of the state shown.
    scene = GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = reader.TimestepValues[-1] if reader.TimestepValues else 0.0
    coloured = []
    for name in names:
        part = extract(reader, names, name)
        arrays = point_arrays(part)
        if "radius" in arrays:
            # Spheres: the glyph's radius 0.5 scaled by the radius array times 2.
            shown = Glyph(Input=part, GlyphType="Sphere")
            shown.OrientationArray = ["POINTS", "No orientation array"]
            shown.ScaleArray = ["POINTS", "radius"]
            shown.ScaleFactor = 2.0
            shown.GlyphMode = "All Points"
            shown.GlyphType.ThetaResolution = 16
            shown.GlyphType.PhiResolution = 12
            display = Show(shown, view)
            if colour_by_speed(display, part, view):
                coloured.append(display)
        else:
            display = Show(part, view)
            if name in ("bonds", "contacts"):
                display.SetRepresentationType("Wireframe")
                display.LineWidth = 1.5
                display.AmbientColor = display.DiffuseColor = [0.2, 0.2, 0.2]
                ColorBy(display, None)
            else:
                display.SetRepresentationType("Surface")
                display.Opacity = 0.35
                display.DiffuseColor = [0.6, 0.6, 0.65]
                ColorBy(display, None)
        RenameSource(name, shown if "radius" in arrays else part)
    for display in coloured:
        display.RescaleTransferFunctionToDataRange(False, True)
    view.CameraPosition = [0.0, -1.0, 0.35]
    view.CameraFocalPoint = [0.0, 0.0, 0.0]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.ResetCamera()
    Render(view)
    if png:
        SaveScreenshot(png, view, ImageResolution=[1200, 800])
        print("wrote " + png)
    else:
        try:
            Interact(view)  # pvpython: a window until it is closed
        except Exception:  # pvbatch has no window
            pass


if __name__ == "__main__":
    main(sys.argv[1:])
"#;

#[cfg(test)]
mod tests {
    #[test]
    fn a_pvd_name_with_a_quote_stays_one_python_string() {
        let s = super::script("a\"b.pvd");
        assert!(s.contains(r#"PVD = "a\"b.pvd""#));
    }
}
