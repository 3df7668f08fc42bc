//! # dem-jkr
//!
//! Cohesion for `dem-core` contact laws, added without touching dem-core: register the
//! effects, then name them in a scene's cohesion stage.
//!
//! - `jkr`: the JKR theory (Johnson, Kendall and Roberts 1971) in the hysteretic form of
//!   EDEM's "Hertz-Mindlin with JKR" V2 and of Eidevag et al. (2019): the contact forms
//!   on touch, follows the JKR force-overlap curve and stays attached across a gap until
//!   the classical separation overlap.
//! - `sjkr`: LIGGGHTS' simplified JKR, a cohesion energy density times the contact
//!   area, acting only while the spheres overlap: a cheaper, interchangeable model.
//!
//! ```
//! use dem_core::{EffectRegistry, LawSpec, Material, Interaction, PairProperties, ContactLaw};
//! use dem_core::contact::EffectSpec;
//! let mut registry = EffectRegistry::with_core();
//! dem_jkr::register(&mut registry);
//! let law = LawSpec { cohesion: Some(EffectSpec::new("jkr").with("surface_energy", 0.1)), ..LawSpec::default() };
//! let m = Material::from_youngs("soft", 1e7, 0.3, 2500.0);
//! let pair = PairProperties::new(&m, &m, &Interaction::new("soft", "soft", 1.0, 0.0, 0.0), false);
//! let law = ContactLaw::build(&law, &pair, &registry, "contact.default").unwrap();
//! assert!(law.reach(0.5e-3) > 0.0); // acts across a gap, so the neighbour search reaches further
//! ```
#![warn(missing_docs)]
// Units are written in brackets, `[m]`, `[N]`, as in the physics literature, not as links.
#![allow(rustdoc::broken_intra_doc_links)]

// The README's program runs as a doc test, so the crate's front page stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;

pub mod jkr;
pub mod sjkr;

pub use jkr::{FrictionLoad, JkrCohesion};
pub use sjkr::SjkrCohesion;

/// Registers `jkr` and `sjkr`, each with its lane-wise form: laws of the core effects
/// with either of them run on dem-core's batched SIMD kernel.
pub fn register(r: &mut dem_core::EffectRegistry) {
    r.add_batched::<JkrCohesion>();
    r.add_batched::<SjkrCohesion>();
}
