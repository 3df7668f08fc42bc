//! JKR cohesion (surface energy) as a dem-core contact effect. Filled by its own issue.
#![warn(missing_docs)]
