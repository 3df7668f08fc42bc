//! Neighbour search: a linked-cell grid feeding a Verlet (half) pair list with a skin.
//!
//! The list holds every pair closer than r_i + r_j + reach + skin and is rebuilt only
//! when some particle has moved more than half the skin since the last build, so no
//! contact (or still-attached cohesive contact, via `reach`) can be missed in between.
//! At each build the particles are put in cell order (ties broken by position), which
//! keeps memory access local at a million particles and makes the pair order, and so
//! every floating-point sum, independent of the order the particles were given in.

use crate::domain::Domain;
use crate::error::ConfigError;
use crate::math::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Particles per parallel block (fixed, so results do not depend on the thread count).
pub const BLOCK: usize = 512;

/// Most cells a grid may have; beyond it cells are enlarged.
const MAX_CELLS: usize = 1 << 26;

/// One block's row lengths and (neighbour, periodic image) entries.
type BlockRows = (Vec<u32>, Vec<(u32, u8)>);

/// A linked-cell grid over the domain, with particles sorted by cell. Only the box of
/// cells that holds particles is stored (on the axes that are not periodic): a pile in
/// a tall domain fills a few percent of its cells, and a list build would otherwise sweep
/// and allocate all of them. The box's cells are ordered as the whole grid's, so the
/// particle order and the list do not depend on it.
#[derive(Clone, Debug)]
pub struct CellGrid {
    lo: [f64; 3],
    inv_cell: [f64; 3],
    /// The domain's cells per axis.
    dims: [usize; 3],
    /// The first cell of the box per axis, and the box's cells per axis.
    origin: [usize; 3],
    box_dims: [usize; 3],
    periodic: [bool; 3],
    /// The axes from slowest to fastest in the cell order: the axis with the most cells
    /// is the slowest, so that the cells of one step along it (the farthest a neighbour
    /// lies in the order) are as few as possible. On the bed tiled to a million
    /// particles (189 x 196 x 28 cells) that is 5,300 cells instead of 37,000: the
    /// particles a pair reaches stay in the caches.
    axes: [usize; 3],
    /// `start[c]..start[c + 1]` are the (sorted) particles of cell c.
    start: Vec<u32>,
}

impl CellGrid {
    /// The cell of the domain's grid that holds `x` (the edge cell beyond a wall that
    /// is not periodic).
    fn domain_cell_of(&self, x: &Vec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let f = ((x[a] - self.lo[a]) * self.inv_cell[a]).floor();
            let n = self.dims[a] as i64;
            let i = f as i64;
            c[a] = if self.periodic[a] { i.rem_euclid(n) as usize } else { i.clamp(0, n - 1) as usize };
        }
        c
    }

    /// The cell of the box that holds `x`, which must lie in the box.
    fn cell_of(&self, x: &Vec3) -> [usize; 3] {
        let c = self.domain_cell_of(x);
        [0, 1, 2].map(|a| c[a] - self.origin[a])
    }

    #[inline]
    fn flat(&self, c: [usize; 3]) -> usize {
        let [slow, mid, fast] = self.axes;
        (c[slow] * self.box_dims[mid] + c[mid]) * self.box_dims[fast] + c[fast]
    }

    /// Grid dimensions (of the domain; [`box_dims`](Self::box_dims) are the stored box's).
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Dimensions of the box of cells that holds the particles.
    pub fn box_dims(&self) -> [usize; 3] {
        self.box_dims
    }
}

/// The half pair list (i < j in the current dense order) in compressed rows, each row
/// sorted by j.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairList {
    /// Row `i` is `neighbours[offsets[i]..offsets[i + 1]]` (all j > i).
    pub offsets: Vec<u32>,
    /// Second particle of each pair.
    pub neighbours: Vec<u32>,
    /// Periodic image of each pair (empty without periodic axes): x_i - x_j +
    /// `Domain::image_shift(images[k])` is the pair's shortest separation. Positions are
    /// wrapped only at builds, so the image found at a build stays right until the next.
    #[serde(default)]
    pub images: Vec<u8>,
}

impl PairList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.neighbours.len()
    }

    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.neighbours.is_empty()
    }

    /// Recomputes the periodic image of every pair from the positions (for lists
    /// restored from checkpoints written before images were stored).
    pub fn recompute_images(&mut self, domain: &Domain, pos: &[Vec3]) {
        self.images.clear();
        if !domain.any_periodic() {
            return;
        }
        for (i, &j) in self.firsts().iter().zip(&self.neighbours) {
            let raw = pos[*i as usize] - pos[j as usize];
            let mut d = raw;
            domain.minimum_image(&mut d);
            self.images.push(domain.image_code(&raw, &d));
        }
    }

    /// Whether the list is well formed for `n` particles: n + 1 ascending offsets ending
    /// at the number of pairs, every j above its row and below n, rows strictly
    /// ascending (the pair loop relies on it; checked when a list comes from a file).
    pub fn is_consistent(&self, n: usize) -> bool {
        self.check(n).is_ok()
    }

    /// As [`is_consistent`](Self::is_consistent), saying what is wrong: the number of
    /// offsets, where they stop ascending, which pair names a particle out of range
    /// (never a panic, whatever the arrays hold).
    pub fn check(&self, n: usize) -> Result<(), String> {
        if self.offsets.len() != n + 1 {
            return Err(format!("pair list has {} row offsets for {n} particles (needs {})", self.offsets.len(), n + 1));
        }
        if self.offsets[0] != 0 {
            return Err(format!("pair list starts at offset {}, not 0", self.offsets[0]));
        }
        if let Some(i) = self.offsets.windows(2).position(|w| w[0] > w[1]) {
            return Err(format!("pair list offsets descend at row {i} ({} > {})", self.offsets[i], self.offsets[i + 1]));
        }
        if self.offsets[n] as usize != self.neighbours.len() {
            return Err(format!("pair list offsets end at {}, but it holds {} pairs", self.offsets[n], self.neighbours.len()));
        }
        if !(self.images.is_empty() || self.images.len() == self.neighbours.len()) {
            return Err(format!("pair list has {} periodic images for {} pairs", self.images.len(), self.neighbours.len()));
        }
        if let Some(k) = self.images.iter().position(|&c| c >= 27) {
            return Err(format!("pair {k} has periodic image code {}, not below 27", self.images[k]));
        }
        for i in 0..n {
            let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            if let Some(k) = (lo..hi).find(|&k| {
                let j = self.neighbours[k] as usize;
                j <= i || j >= n || (k > lo && self.neighbours[k - 1] as usize >= j)
            }) {
                return Err(format!(
                    "pair {k} joins particle index {i} to index {}, out of range or out of order (must lie above {i}, \
                     below {n} and above the row's previous pair)",
                    self.neighbours[k]
                ));
            }
        }
        Ok(())
    }

    /// First particle of every pair (expanded from the rows).
    pub fn firsts(&self) -> Vec<u32> {
        let mut f = Vec::with_capacity(self.len());
        for i in 0..self.offsets.len().saturating_sub(1) {
            f.extend(std::iter::repeat_n(i as u32, (self.offsets[i + 1] - self.offsets[i]) as usize));
        }
        f
    }
}

/// Verlet-list neighbour search with a skin.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NeighbourSearch {
    /// Skin added to every pair's cut-off [m].
    pub skin: f64,
    /// Largest distance beyond touching at which any effect acts [m].
    pub reach: f64,
    /// The current pair list.
    pub list: PairList,
    /// Positions at the last build.
    pub ref_pos: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
}

impl NeighbourSearch {
    /// A search with the given skin and reach.
    pub fn new(skin: f64, reach: f64) -> Self {
        NeighbourSearch { skin, reach, ..Default::default() }
    }

    /// True when some particle has moved more than half the skin since the last build
    /// (or the particle count changed).
    pub fn needs_rebuild(&self, pos: &[Vec3]) -> bool {
        if self.ref_pos.len() != pos.len() {
            return true;
        }
        // Positions are wrapped only at builds, so x - x_ref is the true displacement.
        let limit = 0.25 * self.skin * self.skin;
        pos.par_chunks(BLOCK).zip(self.ref_pos.par_chunks(BLOCK)).any(|(p, r)| p.iter().zip(r).any(|(a, b)| (a - b).norm_squared() > limit))
    }

    /// Sorts particles into cells: returns the grid and the order (new index k holds
    /// old index `order[k]`). `r_max` is the largest radius.
    pub fn plan(&self, domain: &Domain, pos: &[Vec3], r_max: f64) -> Result<(CellGrid, Vec<u32>), ConfigError> {
        let mut h = 2.0 * r_max + self.reach + self.skin;
        if !(h.is_finite() && h > 0.0) {
            // No particles (and no reach): one cell per axis.
            h = (0..3).map(|a| domain.length(a)).fold(f64::MIN_POSITIVE, f64::max);
        }
        let mut dims = [1usize; 3];
        loop {
            for (a, dim) in dims.iter_mut().enumerate() {
                let l = domain.length(a);
                *dim = ((l / h).floor() as usize).max(1);
                if domain.periodic[a] && *dim < 3 {
                    return Err(ConfigError::invalid(
                        format!("domain.hi[{a}]"),
                        domain.hi[a],
                        format!(
                            "a periodic axis must be at least 3 cut-offs long ({:e} m); enlarge the domain or switch periodic[{a}] off",
                            3.0 * h
                        ),
                    ));
                }
            }
            if dims.iter().fold(1usize, |n, &d| n.saturating_mul(d)) <= MAX_CELLS {
                break;
            }
            h *= 1.5;
        }
        let inv_cell = [0, 1, 2].map(|a| dims[a] as f64 / domain.length(a));
        // Most cells first; ties keep z, y, x (the order of a tall box).
        let mut axes = [2, 1, 0];
        axes.sort_by_key(|&a| std::cmp::Reverse(dims[a]));
        let mut grid =
            CellGrid { lo: domain.lo, inv_cell, dims, origin: [0; 3], box_dims: dims, periodic: domain.periodic, axes, start: Vec::new() };
        // The box of cells that holds the particles, on the axes that are not periodic
        // (each particle's cell is found again below rather than kept: 24 bytes a
        // particle at the build's memory peak against a few operations).
        let (first, last) = pos
            .par_iter()
            .map(|x| {
                let c = grid.domain_cell_of(x);
                (c, c)
            })
            .reduce(
                || ([usize::MAX; 3], [0; 3]),
                |(a0, a1), (b0, b1)| ([0, 1, 2].map(|a| a0[a].min(b0[a])), [0, 1, 2].map(|a| a1[a].max(b1[a]))),
            );
        for a in (0..3).filter(|&a| !domain.periodic[a]) {
            (grid.origin[a], grid.box_dims[a]) = if pos.is_empty() { (0, 1) } else { (first[a], last[a] - first[a] + 1) };
        }
        let ncell = grid.box_dims.iter().product::<usize>();
        let cell: Vec<u32> = pos.par_iter().map(|x| grid.flat(grid.cell_of(x)) as u32).collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cell {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        // Counting sort, with `start` as the fill cursor (no copy of the grid-sized
        // array: in a mostly empty domain it is the build's largest allocation). After
        // the fill, `start[c]` holds cell c's end, which is cell c + 1's start.
        let mut order = vec![0u32; pos.len()];
        for (i, &c) in cell.iter().enumerate() {
            order[start[c as usize] as usize] = i as u32;
            start[c as usize] += 1;
        }
        start.copy_within(0..ncell, 1);
        start[0] = 0;
        // Canonical order inside each cell: by position, so input order cannot matter.
        for c in 0..ncell {
            let s = &mut order[start[c] as usize..start[c + 1] as usize];
            if s.len() > 1 {
                s.sort_unstable_by(|a, b| {
                    let (pa, pb) = (&pos[*a as usize], &pos[*b as usize]);
                    pa.x.total_cmp(&pb.x).then(pa.y.total_cmp(&pb.y)).then(pa.z.total_cmp(&pb.z))
                });
            }
        }
        grid.start = start;
        Ok((grid, order))
    }

    /// Builds the pair list for particles already sorted by `grid` (see [`plan`](Self::plan)).
    /// Pairs of two frozen particles are left out: they never exert force on each other.
    pub fn build(&mut self, grid: &CellGrid, domain: &Domain, pos: &[Vec3], radius: &[f64], frozen: &[bool]) {
        let n = pos.len();
        let extra = self.reach + self.skin;
        // The box's cells (on periodic axes, the domain's).
        let dims = grid.box_dims;
        let periodic = domain.any_periodic();
        let [slow, mid, fast] = grid.axes;
        // The cell `d` steps from `c` along axis `a`, if the box has one there.
        let step = |a: usize, c: usize, d: i64| -> Option<usize> {
            let (v, m) = (c as i64 + d, dims[a] as i64);
            if grid.periodic[a] { Some(v.rem_euclid(m) as usize) } else { (0..m).contains(&v).then_some(v as usize) }
        };
        let block_rows = |b: usize| -> BlockRows {
            let mut lens = Vec::with_capacity(BLOCK);
            let mut nb: Vec<(u32, u8)> = Vec::with_capacity(BLOCK * 8);
            let mut cells = [0usize; 27];
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let before = nb.len();
                let ci = grid.cell_of(&pos[i]);
                // The 27 cells around, in ascending order: the slowest axis outermost,
                // and sorted where a periodic axis wrapped. They are distinct (a
                // periodic axis has at least 3 cells, `plan`), and each holds a run of
                // particles after the runs of the cells before it, so the row comes out
                // sorted by j.
                let mut ncells = 0;
                for ds in -1..=1 {
                    let Some(s) = step(slow, ci[slow], ds) else { continue };
                    for dm in -1..=1 {
                        let Some(m) = step(mid, ci[mid], dm) else { continue };
                        for df in -1..=1 {
                            let Some(f) = step(fast, ci[fast], df) else { continue };
                            cells[ncells] = (s * dims[mid] + m) * dims[fast] + f;
                            ncells += 1;
                        }
                    }
                }
                let cells = &mut cells[..ncells];
                if periodic {
                    cells.sort_unstable();
                }
                let (xi, frozen_i) = (pos[i], frozen[i]);
                for &c in cells.iter() {
                    // Only j > i: a half list.
                    let run = grid.start[c] as usize..grid.start[c + 1] as usize;
                    for j in run.start.max(i + 1)..run.end {
                        if frozen_i && frozen[j] {
                            continue;
                        }
                        let raw = xi - pos[j];
                        let mut d = raw;
                        if periodic {
                            domain.minimum_image(&mut d);
                        }
                        let cut = radius[i] + radius[j] + extra;
                        if d.norm_squared() < cut * cut {
                            // Images are kept only where an axis is periodic.
                            let image = if periodic { domain.image_code(&raw, &d) } else { 0 };
                            nb.push((j as u32, image));
                        }
                    }
                }
                debug_assert!(nb[before..].is_sorted(), "a row in ascending j");
                lens.push((nb.len() - before) as u32);
            }
            (lens, nb)
        };
        let list = &mut self.list;
        list.offsets.clear();
        list.offsets.reserve(n + 1);
        list.offsets.push(0);
        list.neighbours.clear();
        list.images.clear();
        // A few blocks per thread at a time, each group appended before the next is
        // found: the blocks' rows are never all held beside the list (on the five-plane
        // bed they were 0.7 MB of a rebuild's memory peak).
        let blocks = n.div_ceil(BLOCK);
        let group = 4 * rayon::current_num_threads().max(1);
        for first in (0..blocks).step_by(group) {
            let rows: Vec<BlockRows> = (first..(first + group).min(blocks)).into_par_iter().map(block_rows).collect();
            for (lens, nb) in &rows {
                for &l in lens {
                    let last = *list.offsets.last().unwrap();
                    list.offsets.push(last + l);
                }
                list.neighbours.extend(nb.iter().map(|p| p.0));
                if periodic {
                    list.images.extend(nb.iter().map(|p| p.1));
                }
            }
        }
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.builds += 1;
    }
}
