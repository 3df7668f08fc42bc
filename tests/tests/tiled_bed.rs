//! A bed tiled from a settled one (`dem_core::bench_scenes::tiled_settled_bed`, the
//! million-particle benchmark) starts in the state of its source: every copy keeps
//! the contacts and their tangential and rolling histories.

use dem_core::bench_scenes::{tiled_bed, tiled_settled_bed};
use dem_core::{EffectRegistry, Simulation};
use tests::*;

#[test]
fn tiled_bed_keeps_the_contacts_and_histories_of_its_source() {
    // The periodic pile after its upper layers have landed: contacts with tangential
    // and rolling springs loaded.
    let mut source = simulation(&periodic_pile());
    source.run_steps(500).unwrap();
    while source.contacts().len() < 40 {
        assert!(source.step_count() < 3000, "the layers collide");
        source.run_steps(50).unwrap();
    }
    let (contacts, elastic) = (source.contacts().len(), source.energy().contact_elastic);
    for tiles in [1u32, 2] {
        let copies = (tiles * tiles) as usize;
        let tiled = tiled_settled_bed(&source, tiles, 1);
        assert_eq!(tiled.particles().len(), copies * source.particles().len());
        assert_eq!(tiled.contacts().len(), copies * contacts, "{tiles} x {tiles}: every copy has the contacts of the source");
        // Elastic energy of the contacts (normal, tangential and rolling springs): the
        // copies' sum. One copy sits where the source does, so only the order of the sum
        // differs (1e-12). Shifted copies sit at x + a L, rounded by up to an ulp of the
        // 16 mm box (3.5e-18 m) against overlaps of a few nm: 1e-9 of the overlap, and
        // a few times that of the energy (Hertz: overlap^2.5), so 1e-8.
        let e = tiled.energy().contact_elastic;
        let tolerance = if tiles == 1 { 1e-12 } else { 1e-8 };
        assert!(rel_err(e, copies as f64 * elastic) < tolerance, "{tiles} x {tiles}: {e:e} J against {copies} x {elastic:e} J");
        // Without the histories only the normal springs would store energy.
        let fresh = Simulation::from_scene(&tiled_bed(&source, tiles), &EffectRegistry::with_core()).unwrap();
        let unloaded = fresh.energy().contact_elastic;
        assert!(unloaded < e * (1.0 - 1e-6), "{tiles} x {tiles}: the springs are loaded ({e:e} J against {unloaded:e} J unloaded)");
    }
}
