//! Walls for dem-core: planes, cylinders, triangle meshes, moving geometry, load cells (parry3d-f64). Filled by its own issue.
#![warn(missing_docs)]
