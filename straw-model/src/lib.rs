//! The banana pseudostem model (Zhang, Jiang and Wang): scenes, experiments and the `straw` command line.
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod pile;
pub mod stem;
