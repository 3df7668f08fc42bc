//! The banana pseudostem model (Zhang, Jiang and Wang): scenes, experiments and the `straw` command line.
#![warn(missing_docs)]
