//! Stacking angle by radial slices, load-displacement curves, and model-versus-measurement comparison. Filled by its own issue.
#![warn(missing_docs)]
