//! The Verlet list holds exactly the pairs closer than r_i + r_j + reach + skin, for
//! polydisperse packings (radius ratio 1:3), with and without periodic axes, checked
//! against brute force over all pairs.

use dem_core::Vec3;
use dem_core::domain::Domain;
use dem_core::neighbour::NeighbourSearch;
use dem_core::rng::SplitMix64;
use std::collections::BTreeSet;

fn cloud(n: usize, l: [f64; 3], r_min: f64, r_max: f64, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
    let mut rng = SplitMix64::new(seed);
    let pos = (0..n).map(|_| Vec3::new(rng.range(0.0, l[0]), rng.range(0.0, l[1]), rng.range(0.0, l[2]))).collect();
    let radius = (0..n).map(|_| rng.range(r_min, r_max)).collect();
    (pos, radius)
}

fn brute_force(domain: &Domain, pos: &[Vec3], radius: &[f64], extra: f64) -> BTreeSet<(usize, usize)> {
    let mut set = BTreeSet::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let mut d = pos[i] - pos[j];
            domain.minimum_image(&mut d);
            let cut = radius[i] + radius[j] + extra;
            if d.norm_squared() < cut * cut {
                set.insert((i, j));
            }
        }
    }
    set
}

fn check(periodic: [bool; 3], reach: f64, seed: u64) {
    check_box(periodic, reach, seed, [0.05; 3]);
}

/// As `check`, in a box of sides `l`.
fn check_box(periodic: [bool; 3], reach: f64, seed: u64, l: [f64; 3]) {
    let domain = Domain { lo: [0.0; 3], hi: l, periodic };
    // Radii 1 mm to 3 mm (1:3), 600 particles: the cell size follows the largest.
    let (pos, radius) = cloud(600, l, 1e-3, 3e-3, seed);
    check_list(&domain, &pos, &radius, reach);
}

/// The list of the particles `pos` (radii `radius`, the largest below 3 mm) in `domain`
/// against brute force; returns the grid.
fn check_list(domain: &Domain, pos: &[Vec3], radius: &[f64], reach: f64) -> dem_core::neighbour::CellGrid {
    let periodic = domain.periodic;
    let skin = 4e-4;
    let mut search = NeighbourSearch::new(skin, reach);
    let (grid, order) = search.plan(domain, pos, 3e-3).unwrap();
    let sorted: Vec<Vec3> = order.iter().map(|&o| pos[o as usize]).collect();
    let sorted_r: Vec<f64> = order.iter().map(|&o| radius[o as usize]).collect();
    search.build(&grid, domain, &sorted, &sorted_r, &vec![false; pos.len()]);
    let firsts = search.list.firsts();
    let listed: BTreeSet<(usize, usize)> = firsts
        .iter()
        .zip(&search.list.neighbours)
        .map(|(&a, &b)| {
            let (a, b) = (order[a as usize] as usize, order[b as usize] as usize);
            (a.min(b), a.max(b))
        })
        .collect();
    assert_eq!(listed.len(), search.list.len(), "no pair listed twice");
    let expected = brute_force(domain, pos, radius, reach + skin);
    assert!(!expected.is_empty());
    assert_eq!(listed, expected, "the list equals the brute-force pair set (periodic {periodic:?}, reach {reach})");
    // Rows are sorted and every j is above its row (the half list the pair loop relies on).
    assert!(firsts.iter().zip(&search.list.neighbours).all(|(&i, &j)| j > i));
    for i in 0..pos.len() {
        let row = &search.list.neighbours[search.list.offsets[i] as usize..search.list.offsets[i + 1] as usize];
        assert!(row.windows(2).all(|w| w[0] < w[1]), "row {i} is sorted");
    }
    // Periodic images: x_i - x_j + shift is the minimum image.
    if domain.any_periodic() {
        let shifts = domain.image_shifts();
        for (k, (&i, &j)) in firsts.iter().zip(&search.list.neighbours).enumerate() {
            let raw = sorted[i as usize] - sorted[j as usize];
            let mut d = raw;
            domain.minimum_image(&mut d);
            assert!((raw + shifts[search.list.images[k] as usize] - d).norm() < 1e-15);
        }
    }
    grid
}

#[test]
fn a_small_cloud_in_a_large_domain_keeps_only_its_cells() {
    // 600 spheres in a 5 cm cube high in a domain 1 m tall and 20 cm wide (a pile's tall
    // domain): the grid keeps the box of cells they occupy (8 or 9 a side of 31 x 31 x 156),
    // and the list is still exact. With periodic sides the box spans those axes whole.
    for (k, periodic) in [[false; 3], [true, true, false]].into_iter().enumerate() {
        let domain = Domain { lo: [-0.1, -0.1, 0.0], hi: [0.1, 0.1, 1.0], periodic };
        let (pos, radius) = cloud(600, [0.05; 3], 1e-3, 3e-3, 30 + k as u64);
        let pos: Vec<Vec3> = pos.iter().map(|x| x + Vec3::new(-0.02, 0.03, 0.61)).collect();
        let grid = check_list(&domain, &pos, &radius, 0.0);
        let (full, kept) = (grid.dims(), grid.box_dims());
        assert_eq!(full, [31, 31, 156], "cells of 2 r_max + skin = 6.4 mm");
        for a in 0..3 {
            let expected = if periodic[a] { full[a] } else { 9 };
            assert!(kept[a] <= expected && kept[a] >= 8, "axis {a}: {kept:?} of {full:?}");
        }
    }
    // Particles beyond a wall that is not periodic (the list build clamps them into the
    // edge cells) are listed too.
    let domain = Domain { lo: [0.0; 3], hi: [0.05; 3], periodic: [false; 3] };
    let (mut pos, radius) = cloud(600, [0.05; 3], 1e-3, 3e-3, 40);
    for x in pos.iter_mut().take(50) {
        x.z += 0.052;
    }
    check_list(&domain, &pos, &radius, 0.0);
}

#[test]
fn polydisperse_pairs_match_brute_force() {
    check([false; 3], 0.0, 1);
    check([true, true, false], 0.0, 2);
    check([true; 3], 0.0, 3);
}

#[test]
fn boxes_of_every_shape_match_brute_force() {
    // The cell order puts the axis with the most cells slowest: long boxes along each
    // axis, and one with all three lengths different, in every order.
    for (k, l) in [[0.12, 0.03, 0.03], [0.03, 0.12, 0.03], [0.04, 0.05, 0.1], [0.1, 0.04, 0.06]].into_iter().enumerate() {
        check_box([true, true, false], 0.0, 10 + k as u64, l);
        check_box([false; 3], 0.0, 20 + k as u64, l);
    }
}

#[test]
fn reach_widens_the_search() {
    // An effect acting 0.5 mm beyond touching (JKR-like): those pairs are listed too.
    check([true, false, true], 5e-4, 4);
}

#[test]
fn rebuild_only_after_half_the_skin() {
    let domain = Domain { lo: [0.0; 3], hi: [0.05; 3], periodic: [false; 3] };
    let (pos, radius) = cloud(100, [0.05; 3], 1e-3, 2e-3, 5);
    let mut search = NeighbourSearch::new(4e-4, 0.0);
    let (grid, order) = search.plan(&domain, &pos, 2e-3).unwrap();
    let sorted: Vec<Vec3> = order.iter().map(|&o| pos[o as usize]).collect();
    let sorted_r: Vec<f64> = order.iter().map(|&o| radius[o as usize]).collect();
    search.build(&grid, &domain, &sorted, &sorted_r, &[false; 100]);
    let mut moved = sorted.clone();
    moved[7].x += 1.99e-4; // just under skin / 2
    assert!(!search.needs_rebuild(&moved));
    moved[7].x += 2e-6; // just over
    assert!(search.needs_rebuild(&moved));
}
