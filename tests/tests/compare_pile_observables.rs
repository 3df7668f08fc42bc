//! The pile observables of `dem_analysis::pile_observables` on the synthetic piles of
//! known geometry that the stacking tests use (`analysis_support`: spheres of 1 mm
//! +- 20 % tangent under the surface over a filled interior): slice angles, height,
//! radial profile against the built surface, and a footprint that a monolayer apron or
//! loose grains rolled across the plate do not move.

mod analysis_support;

use analysis_support::{ConeSpec, PileSpec};
use dem_analysis::pile_observables::{PileObservableConfig, measure, profile_name};
use dem_analysis::stacking::StackingConfig;

fn config(axis: [f64; 2], base: f64) -> PileObservableConfig {
    PileObservableConfig {
        stacking: StackingConfig { axis: Some(axis), base_height: Some(base), ..Default::default() },
        profile_radii: (0..=12).map(|k| 0.01 * k as f64).collect(),
        ..Default::default()
    }
}

/// Mean of the built surface height over the annulus `[a, b]` (area weighted).
fn annulus_surface(spec: &PileSpec, a: f64, b: f64) -> f64 {
    let tan = spec.angle_deg.to_radians().tan();
    let z = |s: f64| (spec.height.min(spec.height + spec.top_radius * tan - s * tan)).max(0.0);
    let n = 2000;
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let s = a + (b - a) * (k as f64 + 0.5) / n as f64;
        num += z(s) * s;
        den += s;
    }
    num / den
}

#[test]
fn cones_and_a_frustum_read_their_built_geometry() {
    let piles = [PileSpec::cone(20.0, 1), PileSpec::cone(30.0, 2), PileSpec::frustum(30.0, 0.03, 0.03, 3)];
    for spec in piles {
        let what = format!("{} deg, top radius {}", spec.angle_deg, spec.top_radius);
        let o = measure(&spec.build(), &config(spec.axis, spec.base)).unwrap();
        for k in 0..6 {
            let a = o.get(&format!("angle.slice.{k}")).unwrap();
            assert!((a - spec.angle_deg).abs() < 0.5, "{what}: slice {k} reads {a}");
        }
        assert!((o.get("angle.mean").unwrap() - spec.angle_deg).abs() < 0.2, "{what}");
        assert!(o.get("angle.scatter").unwrap() < 0.5, "{what}");
        // The highest top lies within a (largest) radius under the built top.
        let h = o.get("pile.height").unwrap();
        assert!(h <= spec.height + 1e-12 && h > spec.height - 1.5 * spec.r_mean, "{what}: height {h}");
        // The profile: within 2 mean radii of the built surface averaged over the same
        // annulus (tangent spheres sit r (1/cos - 1) low, the window reads up to
        // d/2 tan high), away from the toe where the surface meets the plate.
        let w = 4.0 * spec.r_mean;
        for &r in &o.profile_radii {
            // At a cone's sharp apex the few grains of the tip leave gaps: 3 radii there.
            let tol = if r < w && spec.top_radius == 0.0 { 3.0 } else { 2.0 } * spec.r_mean;
            if r + w < spec.foot_radius() - 2.0 * spec.r_mean {
                let want = annulus_surface(&spec, (r - w / 2.0).max(0.0), r + w / 2.0);
                let got = o.get(&profile_name(r)).unwrap();
                assert!((got - want).abs() < tol, "{what}: profile at {r} m reads {got}, built {want}");
            }
            if r - w / 2.0 > spec.foot_radius() + 2.0 * spec.r_mean {
                assert_eq!(o.get(&profile_name(r)), Some(0.0), "{what}: bare plate at {r}");
            }
        }
        // Footprint: inside the foot, and most of it (95 % of a cone's volume lies
        // within 0.865 of its base radius, of a frustum's more).
        let f = o.get("pile.footprint_radius").unwrap();
        assert!(f < spec.foot_radius() && f > 0.75 * spec.foot_radius(), "{what}: footprint {f}, foot {}", spec.foot_radius());
    }
}

#[test]
fn an_apron_and_rolled_out_grains_do_not_move_the_footprint() {
    let bare = PileSpec::frustum(30.0, 0.02, 0.03, 7);
    let apron = PileSpec { apron_width: 0.03, ..bare.clone() };
    let a = measure(&bare.build(), &config(bare.axis, bare.base)).unwrap();
    let b = measure(&apron.build(), &config(apron.axis, apron.base)).unwrap();
    assert!(b.particles > a.particles + 500, "{} against {}", b.particles, a.particles);
    let (fa, fb) = (a.get("pile.footprint_radius").unwrap(), b.get("pile.footprint_radius").unwrap());
    assert!((fa - fb).abs() < bare.r_mean, "footprint {fa} bare, {fb} with the apron");
    // 300 loose grains on the plate 3 to 30 radii beyond the toe of a cone.
    let clean = ConeSpec::new(30.0, 11);
    let strays = ConeSpec { strays: 300, ..clean.clone() };
    let c = measure(&clean.build(), &config(clean.axis, clean.base)).unwrap();
    let d = measure(&strays.build(), &config(strays.axis, strays.base)).unwrap();
    assert_eq!(d.particles, c.particles + 300);
    assert_eq!(d.get("pile.footprint_radius"), c.get("pile.footprint_radius"));
    assert_eq!(d.get("pile.height"), c.get("pile.height"));
}
