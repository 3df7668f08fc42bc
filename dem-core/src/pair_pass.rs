//! The pair loop: contact forces of every pair of the list, added straight into the
//! particles' force and torque sums, in an order that does not depend on the number of
//! threads.
//!
//! Rows of the half list (all j > i) are cut into blocks at every list build so that
//! the pairs of block b reach no further than the end of block b + 1 ([`Schedule`]).
//! Blocks of even index then run in parallel (block b writes only to particles of
//! blocks b and b + 1, so no two of them touch the same particle), and the odd ones
//! each as soon as its two even neighbours are done; then, on one thread, the few
//! "far" pairs that reach beyond (periodic wrap-around, very large particles). Every
//! particle gets its even block's pairs before its odd block's, whatever the number of
//! threads, so the sums are bit-identical for any thread count, with no per-pair
//! results to gather in a second pass. Nor is any pair's force kept: storing it cost
//! 6 % of a million-particle step (`Simulation::contacts` evaluates it again when asked).
//!
//! Contacts of the core law, with or without a batched cohesion effect, are evaluated
//! [`LANES`] at a time through [`ContactBatch`]; any other law goes through its effect
//! list pair by pair. With AVX-512 the batched loop also tests the listed pairs and
//! fills the batches' lanes eight at a time by vector gathers (the same operations on
//! the same numbers as the scalar code, so the same bits).

use crate::contact::batch::{BatchKernel, BatchParams, ContactBatch, LANES, LaneSources, PairInput, STATE_SLOTS, effective};
use crate::contact::{ContactKinematics, ContactLaw};
use crate::integrate::Drift;
use crate::math::Vec3;
use crate::neighbour::{BLOCK, PairList};
use rayon::prelude::*;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Raw views of the particle arrays, shared by the block tasks of the pair loop; which
/// task may touch which particles, and when, is decided by the schedule
/// ([`PairContext::run`]). All arrays have `len` entries.
pub(crate) struct Arrays {
    pub len: usize,
    pub pos: *mut Vec3,
    pub vel: *mut Vec3,
    pub omega: *mut Vec3,
    pub vel_pred: *mut Vec3,
    pub omega_pred: *mut Vec3,
    pub force: *mut Vec3,
    pub torque: *mut Vec3,
    pub coordination: *mut u32,
    pub radius: *const f64,
    pub kind: *const u16,
    pub inv_mass: *const f64,
    pub inv_inertia: *const f64,
    /// Whether the drifts predict the velocities at the force time ([`Drift::predict`]).
    pub predict: bool,
}

// SAFETY: the pointers are only turned into slices by the methods below, whose callers
// guarantee that no slice that writes overlaps any other live slice.
unsafe impl Sync for Arrays {}

impl Arrays {
    /// The arrays of `p` (with the predicted velocities), which must all be as long as
    /// `p.pos` and stay borrowed, untouched, for as long as the views live; `predict`:
    /// whether the drifts predict the velocities ([`Drift::predict`]).
    pub fn new(p: &mut crate::particles::Particles, vel_pred: &mut [Vec3], omega_pred: &mut [Vec3], predict: bool) -> Self {
        let len = p.pos.len();
        let vecs = [p.vel.len(), p.omega.len(), vel_pred.len(), omega_pred.len(), p.force.len(), p.torque.len()];
        let others = [p.coordination.len(), p.radius.len(), p.kind.len(), p.inv_mass.len(), p.inv_inertia.len()];
        assert!(vecs.iter().chain(&others).all(|&l| l == len), "every particle array has one entry per particle");
        Arrays {
            len,
            pos: p.pos.as_mut_ptr(),
            vel: p.vel.as_mut_ptr(),
            omega: p.omega.as_mut_ptr(),
            vel_pred: vel_pred.as_mut_ptr(),
            omega_pred: omega_pred.as_mut_ptr(),
            force: p.force.as_mut_ptr(),
            torque: p.torque.as_mut_ptr(),
            coordination: p.coordination.as_mut_ptr(),
            radius: p.radius.as_ptr(),
            kind: p.kind.as_ptr(),
            inv_mass: p.inv_mass.as_ptr(),
            inv_inertia: p.inv_inertia.as_ptr(),
            predict,
        }
    }

    /// The sums of particles `lo..hi`.
    ///
    /// # Safety
    /// `lo <= hi <= len`, and no other live view covers any of `lo..hi`.
    unsafe fn sink(&self, lo: usize, hi: usize) -> Sink<'_> {
        debug_assert!(lo <= hi && hi <= self.len);
        let n = hi - lo;
        // SAFETY: the caller's contract.
        unsafe {
            Sink {
                base: lo,
                force: std::slice::from_raw_parts_mut(self.force.add(lo), n),
                torque: std::slice::from_raw_parts_mut(self.torque.add(lo), n),
                coordination: std::slice::from_raw_parts_mut(self.coordination.add(lo), n),
            }
        }
    }

    /// The state of particles `lo..hi`, read-only.
    ///
    /// # Safety
    /// `lo <= hi <= len`, and no live view that writes covers any of `lo..hi` (a sink
    /// may: it holds only the sums, which bodies do not).
    unsafe fn bodies(&self, lo: usize, hi: usize) -> Bodies<'_> {
        debug_assert!(lo <= hi && hi <= self.len);
        let n = hi - lo;
        // SAFETY: the caller's contract.
        unsafe {
            let v = |a: *mut Vec3| std::slice::from_raw_parts(a.add(lo), n);
            let f = |a: *const f64| std::slice::from_raw_parts(a.add(lo), n);
            Bodies {
                base: lo,
                pos: v(self.pos),
                vel: v(self.vel),
                omega: v(self.omega),
                vel_pred: v(self.vel_pred),
                omega_pred: v(self.omega_pred),
                radius: f(self.radius),
                kind: std::slice::from_raw_parts(self.kind.add(lo), n),
                inv_mass: f(self.inv_mass),
                inv_inertia: f(self.inv_inertia),
            }
        }
    }

    /// First half kick and drift of particles `lo..hi` ([`Drift::drift`]), and their
    /// coordination counts set to zero for the pair loop.
    ///
    /// # Safety
    /// `lo <= hi <= len`, and no other live view covers any of `lo..hi`.
    unsafe fn drift(&self, lo: usize, hi: usize, half: f64, dt: f64) {
        debug_assert!(lo <= hi && hi <= self.len);
        let n = hi - lo;
        // SAFETY: the caller's contract.
        unsafe {
            let m = |a: *mut Vec3| std::slice::from_raw_parts_mut(a.add(lo), n);
            Drift {
                pos: m(self.pos),
                vel: m(self.vel),
                omega: m(self.omega),
                vel_pred: m(self.vel_pred),
                omega_pred: m(self.omega_pred),
                force: m(self.force),
                torque: m(self.torque),
                inv_mass: std::slice::from_raw_parts(self.inv_mass.add(lo), n),
                inv_inertia: std::slice::from_raw_parts(self.inv_inertia.add(lo), n),
                reference: &[],
                predict: self.predict,
            }
            .drift(half, dt);
            std::slice::from_raw_parts_mut(self.coordination.add(lo), n).fill(0);
        }
    }
}

/// Read-only particle arrays the pair loop needs: those of particles `base..base +
/// pos.len()`.
pub(crate) struct Bodies<'a> {
    pub base: usize,
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub vel_pred: &'a [Vec3],
    pub omega_pred: &'a [Vec3],
    pub radius: &'a [f64],
    pub kind: &'a [u16],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
}

/// The force, torque and coordination sums of particles `base..base + force.len()`.
pub(crate) struct Sink<'a> {
    pub base: usize,
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    pub coordination: &'a mut [u32],
}

impl Sink<'_> {
    /// [`add`](Self::add) without index checks.
    ///
    /// # Safety
    /// `i` and `j` lie in `base..base + force.len()`, and `torque` and `coordination`
    /// are as long as `force` (the schedule gives every block the particles its pairs
    /// reach: `Schedule` tests that invariant; far pairs get all particles).
    #[inline(always)]
    unsafe fn add_unchecked(&mut self, i: usize, j: usize, f: Vec3, ti: Vec3, tj: Vec3) {
        let (i, j) = (i - self.base, j - self.base);
        debug_assert!(i < self.force.len() && j < self.force.len());
        debug_assert!(self.torque.len() == self.force.len() && self.coordination.len() == self.force.len());
        // SAFETY: the caller's contract.
        unsafe {
            *self.force.get_unchecked_mut(i) += f;
            *self.force.get_unchecked_mut(j) -= f;
            *self.torque.get_unchecked_mut(i) += ti;
            *self.torque.get_unchecked_mut(j) += tj;
            *self.coordination.get_unchecked_mut(i) += 1;
            *self.coordination.get_unchecked_mut(j) += 1;
        }
    }

    #[inline(always)]
    fn add(&mut self, i: usize, j: usize, f: Vec3, ti: Vec3, tj: Vec3) {
        let (i, j) = (i - self.base, j - self.base);
        self.force[i] += f;
        self.force[j] -= f;
        self.torque[i] += ti;
        self.torque[j] += tj;
        self.coordination[i] += 1;
        self.coordination[j] += 1;
    }
}

/// A pair's `touch` value: apart at its last evaluation.
pub(crate) const APART: u8 = 0;
/// In contact, the tangential force inside the Coulomb cone.
pub(crate) const STICKING: u8 = 1;
/// In contact, the tangential force on the cap
/// ([`ContactLoad::sliding`](crate::contact::ContactLoad::sliding)).
pub(crate) const SLIDING: u8 = 2;

/// The `touch` value of a contact that carries load.
#[inline(always)]
fn touch_value(sliding: bool) -> u8 {
    if sliding { SLIDING } else { STICKING }
}

/// Energy dissipated in a pass over pairs [J]: by the dashpots, by friction, and what
/// the springs of contacts that ended held, summed apart so that every path (batched or
/// pair by pair) adds the same terms in the same order. (Not quite always: a contact
/// the batched loop's distance test keeps but the kernel finds apart, a rounding case,
/// adds its term at its batch's flush, after the ended pairs of later segments.)
#[derive(Clone, Copy, Debug, Default)]
struct Losses {
    damping: f64,
    friction: f64,
    released: f64,
}

impl Losses {
    /// (damping, friction) with the released energy counted as friction.
    fn total(self) -> (f64, f64) {
        (self.damping, self.friction + self.released)
    }
}

/// The per-pair arrays of a range of pairs starting at pair `base`.
pub(crate) struct PairData<'a> {
    pub base: usize,
    /// [`APART`], [`STICKING`] or [`SLIDING`] at the pair's last evaluation.
    pub touch: &'a mut [u8],
    /// Contact history, `stride` slots per pair.
    pub state: &'a mut [f64],
}

/// What [`PairContext::run`] returns.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PassSums {
    /// Energy dissipated by the dashpots [J].
    pub damping_loss: f64,
    /// Energy dissipated by friction (sliding and rolling) [J].
    pub friction_loss: f64,
    /// Time the threads spent idle [thread-seconds]: waiting for a neighbour block,
    /// done while another thread still worked, or waiting while one thread ran the far
    /// pairs (0 on one thread).
    pub idle: f64,
}

/// How the rows are cut into blocks, derived from the list at every build.
#[derive(Clone, Debug, Default)]
pub(crate) struct Schedule {
    /// Block b holds rows `starts[b]..starts[b + 1]`.
    starts: Vec<u32>,
    /// Pairs `offsets[i]..near_end[i]` of row i stay within its block and the next; the
    /// rest of the row are far pairs.
    near_end: Vec<u32>,
    /// Rows with far pairs, ascending.
    far_rows: Vec<u32>,
    /// The first particle (row) of every pair of the list.
    firsts: Vec<u32>,
}

impl Schedule {
    /// Cuts the rows of `list` into blocks of at least [`BLOCK`] rows, each ending where
    /// the pairs of the block before it end (but at most a quarter of the rows long, so
    /// that there are blocks for two threads; pairs beyond become far pairs).
    pub fn new(list: &PairList) -> Self {
        let n = list.offsets.len().saturating_sub(1);
        let max_rows = BLOCK.max(n / 4);
        let last_j =
            |i: usize| if list.offsets[i + 1] > list.offsets[i] { list.neighbours[list.offsets[i + 1] as usize - 1] as usize } else { i };
        let mut starts = vec![0u32];
        let mut next = BLOCK.min(n);
        let mut near_end = vec![0u32; n];
        let mut far_rows = Vec::new();
        while (*starts.last().unwrap() as usize) < n {
            let (s0, s1) = (*starts.last().unwrap() as usize, next);
            // The block after this one must hold every j of this block's rows.
            let reach = (s0..s1).map(last_j).max().unwrap_or(s0) + 1;
            let s2 = reach.clamp(s1 + BLOCK, s1 + max_rows).min(n);
            for (i, end) in near_end.iter_mut().enumerate().take(s1).skip(s0) {
                let row = &list.neighbours[list.offsets[i] as usize..list.offsets[i + 1] as usize];
                let near = row.partition_point(|&j| (j as usize) < s2);
                *end = list.offsets[i] + near as u32;
                if near < row.len() {
                    far_rows.push(i as u32);
                }
            }
            starts.push(s1 as u32);
            next = s2;
        }
        Schedule { starts, near_end, far_rows, firsts: list.firsts() }
    }

    /// Number of blocks.
    pub fn blocks(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// Number of far pairs (evaluated on one thread).
    pub fn far_pairs(&self, list: &PairList) -> usize {
        self.far_rows.iter().map(|&i| (list.offsets[i as usize + 1] - self.near_end[i as usize]) as usize).sum()
    }

    /// Bytes held per particle.
    pub fn bytes_per_particle(&self) -> f64 {
        let words = self.starts.len() + self.near_end.len() + self.far_rows.len() + self.firsts.len();
        4.0 * words as f64 / self.near_end.len().max(1) as f64
    }
}

/// What the pair loop reads besides the particles.
pub(crate) struct PairContext<'a> {
    pub list: &'a PairList,
    pub schedule: &'a Schedule,
    pub shifts: [Vec3; 27],
    pub laws: &'a [ContactLaw],
    /// Batch constants per law (`None`: the law runs pair by pair).
    pub batch: &'a [Option<BatchParams>],
    /// The kernel of the batched laws (rolling model and cohesion effect).
    pub rolling: BatchKernel,
    pub law_index: &'a [u16],
    pub ntypes: usize,
    pub stride: usize,
    pub periodic: bool,
    pub dt: f64,
    /// How far the springs advance ([`ContactKinematics::spring_dt`]): `dt` in a step,
    /// 0 at set-up.
    pub spring_dt: f64,
    /// Largest reach of any law [m].
    pub reach: f64,
    /// Whether the batched pairs book their losses ([`ContactBatch::book_losses`]).
    pub book_losses: bool,
    /// Whether the pairs take the velocity-dependent forces at the predicted velocities
    /// ([`ContactBatch::predict_velocities`]); without, the predicted arrays hold the
    /// half-step velocities, which the batched lanes then read from the velocities.
    pub predicts: bool,
}

/// Pairs waiting in a batch.
struct Pending {
    batch: ContactBatch,
    /// Each lane's pair, as an index into the block's pair arrays.
    pair: [u32; LANES],
    /// Each lane's particles i and j, as indices into the bodies the batch reads.
    i: [u32; LANES],
    j: [u32; LANES],
    /// The law whose constants each lane holds.
    lane_law: [u32; LANES],
    len: usize,
    /// Whether some lane's contact slid at the last step ([`ContactBatch::expect_sliding`]).
    slid: bool,
}

impl Pending {
    fn new() -> Self {
        Pending {
            batch: ContactBatch::default(),
            pair: [0; LANES],
            i: [0; LANES],
            j: [0; LANES],
            lane_law: [u32::MAX; LANES],
            len: 0,
            slid: false,
        }
    }
}

/// Pairs per segment of the batched loop's two passes.
const SEGMENT: usize = 256;
/// Room for a segment's pairs and a batch more (the vector pass stores 8 lanes at once).
const FOUND: usize = SEGMENT + LANES;

/// The pairs of one segment of the list that pass 1 of the batched loop found in
/// contact (packed, in list order), and those whose contact ended.
struct Found {
    /// Index in the block's pair arrays.
    pair: [u32; FOUND],
    /// The particles (global indices).
    i: [u32; FOUND],
    j: [u32; FOUND],
    /// x_i - x_j, minimum-imaged.
    dx: [f64; FOUND],
    dy: [f64; FOUND],
    dz: [f64; FOUND],
    /// Index in the block's pair arrays of each contact that ended.
    ended: [u32; FOUND],
}

impl Found {
    fn new() -> Self {
        Found { pair: [0; FOUND], i: [0; FOUND], j: [0; FOUND], dx: [0.0; FOUND], dy: [0.0; FOUND], dz: [0.0; FOUND], ended: [0; FOUND] }
    }

    #[inline(always)]
    fn set(&mut self, c: usize, pair: usize, i: usize, j: usize, d: &Vec3) {
        (self.pair[c], self.i[c], self.j[c]) = (pair as u32, i as u32, j as u32);
        (self.dx[c], self.dy[c], self.dz[c]) = (d.x, d.y, d.z);
    }
}

/// The list's arrays and the block's `touch` values as pass 1 reads them: pair k is
/// (`firsts[k]`, `neighbours[k]`) with image `images[k]` (periodic lists) and touch
/// value `touch[k - base]`.
#[cfg(target_arch = "x86_64")]
struct PairArrays<'a> {
    firsts: &'a [u32],
    neighbours: &'a [u32],
    images: &'a [u8],
    touch: &'a [u8],
    base: usize,
}

impl PairContext<'_> {
    /// Pass 1 of [`pairs_batched`](Self::pairs_batched) on the pairs `range`, eight at
    /// a time with AVX-512 (gathers of the positions and radii, the contact test as a
    /// mask, the contacts and the ended ones packed by compression), in the operations
    /// of the scalar loop there, so with the same outcome: `(contacts, ended, k)`, where
    /// `k` is the first pair left for the scalar loop (fewer than eight remain).
    ///
    /// # Safety
    /// The CPU has AVX-512F; `range` lies within the list's arrays (and `images` for a
    /// periodic list) and `base..base + touch.len()`; every pair's first particle lies in
    /// `p.base..limit` and `limit <= p.base + p.pos.len()`; `3 * p.pos.len()` fits an
    /// `i32`; `range.len() <= SEGMENT`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn test_pairs_avx512<const PERIODIC: bool>(
        &self,
        p: &Bodies,
        pairs: &PairArrays,
        range: std::ops::Range<usize>,
        limit: usize,
        found: &mut Found,
    ) -> (usize, usize, usize) {
        use std::arch::x86_64::*;
        debug_assert!(range.len() <= SEGMENT && range.end <= pairs.firsts.len() && range.end <= pairs.base + pairs.touch.len());
        let (mut c, mut e, mut k) = (0usize, 0usize, range.start);
        // SAFETY: the caller's contract; every store is of 8 lanes at c or e <= SEGMENT.
        unsafe {
            macro_rules! gather {
                ($a:expr, $idx:expr, $c:expr) => {
                    _mm512_i32gather_pd::<8>($idx, ($a.as_ptr() as *const f64).add($c))
                };
            }
            // Eight u32 packed by `mask` and stored at `out` (16-lane compression, AVX-512F).
            macro_rules! pack_u32 {
                ($out:expr, $mask:expr, $v:expr) => {
                    _mm256_storeu_si256(
                        $out.as_mut_ptr().cast(),
                        _mm512_castsi512_si256(_mm512_maskz_compress_epi32($mask as u16, _mm512_castsi256_si512($v))),
                    )
                };
            }
            let lo = _mm256_set1_epi32(p.base as i32);
            let three = _mm256_set1_epi32(3);
            let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let limit_v = _mm512_set1_epi32(limit as i32);
            let reach = _mm512_set1_pd(self.reach);
            while k + LANES <= range.end {
                let vi = _mm256_loadu_si256(pairs.firsts.as_ptr().add(k).cast());
                let vj = _mm256_loadu_si256(pairs.neighbours.as_ptr().add(k).cast());
                // Indices are below 2^31 (3 n fits an i32), so signed compares order them.
                let near = _mm512_cmplt_epi32_mask(_mm512_castsi256_si512(vj), limit_v) as u8;
                // A pair beyond the limit is read as (i, i), as in the scalar loop.
                let vjn = _mm256_blendv_epi8(vi, vj, _mm256_cmpgt_epi32(_mm256_set1_epi32(limit as i32), vj));
                let (li, lj) = (_mm256_sub_epi32(vi, lo), _mm256_sub_epi32(vjn, lo));
                let (li3, lj3) = (_mm256_mullo_epi32(li, three), _mm256_mullo_epi32(lj, three));
                let mut dx = _mm512_sub_pd(gather!(p.pos, li3, 0), gather!(p.pos, lj3, 0));
                let mut dy = _mm512_sub_pd(gather!(p.pos, li3, 1), gather!(p.pos, lj3, 1));
                let mut dz = _mm512_sub_pd(gather!(p.pos, li3, 2), gather!(p.pos, lj3, 2));
                if PERIODIC {
                    let img = _mm256_cvtepu8_epi32(_mm_loadl_epi64(pairs.images.as_ptr().add(k).cast()));
                    let img3 = _mm256_mullo_epi32(img, three);
                    dx = _mm512_add_pd(dx, gather!(self.shifts, img3, 0));
                    dy = _mm512_add_pd(dy, gather!(self.shifts, img3, 1));
                    dz = _mm512_add_pd(dz, gather!(self.shifts, img3, 2));
                }
                let rs = _mm512_add_pd(_mm512_add_pd(gather!(p.radius, li, 0), gather!(p.radius, lj, 0)), reach);
                // |d|^2 as nalgebra's `norm_squared` sums it: (x x + y y) + z z.
                let d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
                let touching = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d2, _mm512_mul_pd(rs, rs)) & near;
                let t = _mm256_cvtepu8_epi32(_mm_loadl_epi64(pairs.touch.as_ptr().add(k - pairs.base).cast()));
                let was = _mm512_cmpneq_epi32_mask(_mm512_castsi256_si512(t), _mm512_setzero_si512()) as u8;
                let ended = was & !touching & near;
                let lk = _mm256_add_epi32(_mm256_set1_epi32((k - pairs.base) as i32), lanes);
                pack_u32!(found.pair[c..], touching, lk);
                pack_u32!(found.i[c..], touching, vi);
                pack_u32!(found.j[c..], touching, vj);
                _mm512_storeu_pd(found.dx[c..].as_mut_ptr(), _mm512_maskz_compress_pd(touching, dx));
                _mm512_storeu_pd(found.dy[c..].as_mut_ptr(), _mm512_maskz_compress_pd(touching, dy));
                _mm512_storeu_pd(found.dz[c..].as_mut_ptr(), _mm512_maskz_compress_pd(touching, dz));
                pack_u32!(found.ended[e..], ended, lk);
                c += touching.count_ones() as usize;
                e += ended.count_ones() as usize;
                k += LANES;
            }
        }
        (c, e, k)
    }

    /// Contact forces of every pair, added into the sums of `arrays`, which must start
    /// at zero. Returns the energy dissipated by damping and by friction, and how long
    /// the threads were idle ([`PassSums`]).
    ///
    /// With `drift = Some((dt / 2, dt))` the first half kick and drift of the step
    /// ([`Drift::drift`], which zeroes the sums) is done here too: block by block just
    /// before the first pairs that read the block, while its particles are still in the
    /// caches (or in one pass first, when some law does not batch). The caller must know
    /// that no particle drifts beyond half the skin (no list build is due): the last
    /// kick predicted it exactly (`Kick::run`).
    ///
    /// Even blocks come first, then odd ones; an odd block b waits only for its even
    /// neighbours b - 1 and b + 1 (the only blocks whose particles it shares), not for
    /// every even block, so no thread idles at a barrier between the two halves. Every
    /// particle still receives its sums in the same order (its even block's pairs before
    /// its odd block's), so the result is the same for any thread count. Each even block
    /// b drifts blocks b and b + 1, the particles its pairs read.
    pub fn run(&self, arrays: &Arrays, pairs: PairData, drift: Option<(f64, f64)>) -> PassSums {
        let PairData { touch, state, .. } = pairs;
        let offsets = &self.list.offsets;
        let starts = &self.schedule.starts;
        let nb = self.schedule.blocks();
        let uniform = self.uniform_slots();
        let n = arrays.len;
        assert!(n + 1 >= offsets.len() && (nb == 0 || starts[nb] as usize == n));
        let drift = match (drift, uniform) {
            (Some((half, dt)), None) => {
                // SAFETY: one view per BLOCK rows, disjoint, nothing else live.
                (0..n.div_ceil(BLOCK))
                    .into_par_iter()
                    .for_each(|c| unsafe { arrays.drift(c * BLOCK, (c * BLOCK + BLOCK).min(n), half, dt) });
                None
            }
            (drift, _) => drift,
        };
        if let (Some((half, dt)), 0) = (drift, nb) {
            // No blocks (no particles, or a list not built yet): the drift alone.
            // SAFETY: the only view.
            unsafe { arrays.drift(0, n, half, dt) };
        }
        // Each block's pair arrays (disjoint), split up front; the task of the block takes
        // them (the lock is never contended).
        let mut blocks = Vec::with_capacity(nb);
        let (mut t, mut s) = (&mut touch[..], &mut state[..]);
        for b in 0..nb {
            let (r0, r1) = (starts[b] as usize, starts[b + 1] as usize);
            let len = (offsets[r1] - offsets[r0]) as usize;
            let (t0, t1) = std::mem::take(&mut t).split_at_mut(len);
            let (s0, s1) = std::mem::take(&mut s).split_at_mut(len * self.stride);
            (t, s) = (t1, s1);
            blocks.push(Mutex::new((PairData { base: offsets[r0] as usize, touch: t0, state: s0 }, (0.0, 0.0))));
        }
        let order: Vec<usize> = (0..nb).step_by(2).chain((1..nb).step_by(2)).collect();
        let next = AtomicUsize::new(0);
        let done: Vec<AtomicBool> = (0..nb).map(|_| AtomicBool::new(false)).collect();
        let started = Instant::now();
        // Each thread's busy time [s]: from its start to its end, less its waits.
        let worker = || {
            let start = started.elapsed().as_secs_f64();
            let mut waited = 0.0;
            loop {
                let slot = next.fetch_add(1, Ordering::Relaxed);
                let Some(&b) = order.get(slot) else { break };
                if b % 2 == 1 {
                    // Every even block was handed out before any odd one, so these are
                    // running or done: the wait is short and cannot deadlock.
                    let wait = Instant::now();
                    for n in [b - 1, b + 1] {
                        let mut spins = 0u32;
                        while n < nb && !done[n].load(Ordering::Acquire) {
                            // Spin briefly, then let a descheduled neighbour's thread run.
                            spins += 1;
                            if spins < 1 << 10 {
                                std::hint::spin_loop();
                            } else {
                                std::thread::yield_now();
                            }
                        }
                    }
                    waited += wait.elapsed().as_secs_f64();
                } else if let Some((half, dt)) = drift {
                    for c in [b, b + 1].into_iter().filter(|&c| c < nb) {
                        // SAFETY: blocks b and b + 1 are touched by no other task until
                        // this one is done (see below).
                        unsafe { arrays.drift(starts[c] as usize, starts[c + 1] as usize, half, dt) };
                    }
                }
                let (r0, r1) = (starts[b] as usize, starts[b + 1] as usize);
                // Particles of blocks b and b + 1.
                let end = starts[(b + 2).min(nb)] as usize;
                // SAFETY: the particles r0..end are written by this block and by its
                // neighbours b - 1 and b + 1 only; same-parity blocks never share particles,
                // and an odd block starts only after both even neighbours are done (the
                // Acquire above pairs with their Release below). The drifts of an even
                // block are over before its views are made; every far pair waits for all.
                let mut sink = unsafe { arrays.sink(r0, end) };
                let mut guard = blocks[b].lock().expect("a block's task never panics while holding it");
                let (data, losses) = &mut *guard;
                *losses = match uniform {
                    Some(slots) => {
                        let bodies = unsafe { arrays.bodies(r0, end) };
                        let pairs = std::iter::once(offsets[r0] as usize..offsets[r1] as usize);
                        self.block_batched(slots, &bodies, pairs, end, data, &mut sink)
                    }
                    None => {
                        // Drifted up front (above), so every particle may be read.
                        let bodies = unsafe { arrays.bodies(0, n) };
                        let rows = (r0..r1).map(|i| (i, offsets[i] as usize..self.schedule.near_end[i] as usize));
                        self.rows_mixed(&bodies, rows, data, &mut sink)
                    }
                };
                drop(guard);
                done[b].store(true, Ordering::Release);
            }
            started.elapsed().as_secs_f64() - start - waited
        };
        let threads = rayon::current_num_threads().min(nb.div_ceil(2)).max(1);
        let busy: Vec<f64> = (0..threads).into_par_iter().map(|_| worker()).collect();
        let span = started.elapsed().as_secs_f64();
        let idle = if threads > 1 { busy.iter().map(|b| (span - b).max(0.0)).sum() } else { 0.0 };
        // The losses in block order (even, then odd), then the far pairs'.
        let mut losses = (0.0, 0.0);
        let mut blocks: Vec<_> = blocks.into_iter().map(|m| m.into_inner().expect("no task panicked")).collect();
        for &b in &order {
            losses.0 += blocks[b].1.0;
            losses.1 += blocks[b].1.1;
        }
        drop(blocks.drain(..));
        let far = Instant::now();
        if !self.schedule.far_rows.is_empty() {
            let tail = |&i: &u32| self.schedule.near_end[i as usize] as usize..offsets[i as usize + 1] as usize;
            let mut data = PairData { base: 0, touch, state };
            // SAFETY: every task is done; these are the only views.
            let (bodies, mut sink) = unsafe { (arrays.bodies(0, n), arrays.sink(0, n)) };
            let (dl, fl) = match uniform {
                Some(slots) => self.block_batched(slots, &bodies, self.schedule.far_rows.iter().map(tail), n, &mut data, &mut sink),
                None => self.rows_mixed(&bodies, self.schedule.far_rows.iter().map(|i| (*i as usize, tail(i))), &mut data, &mut sink),
            };
            losses.0 += dl;
            losses.1 += fl;
        }
        // The far pairs run on one thread while the others wait.
        let idle = idle + (threads - 1) as f64 * far.elapsed().as_secs_f64();
        PassSums { damping_loss: losses.0, friction_loss: losses.1, idle }
    }

    /// History slots per pair when every law batches (with the same kernel): the pair
    /// loop then needs no law dispatch per pair. Laws that act beyond touching (JKR)
    /// batch every pair within the largest reach; the kernel tells which of them hold.
    fn uniform_slots(&self) -> Option<usize> {
        let slots = self.rolling.slots();
        let uniform = !self.laws.is_empty()
            && self.batch.iter().all(Option::is_some)
            && self.laws.iter().all(|l| l.state_len() == slots)
            && self.stride == slots;
        uniform.then_some(slots)
    }

    /// The pairs in `pairs` (ranges of the list, ascending) whose second particle is
    /// below `limit`, when every law batches: [`pairs_batched`](Self::pairs_batched) on
    /// the CPU's widest SIMD.
    fn block_batched(
        &self,
        slots: usize,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::contact::batch::{SimdLevel, simd_level};
            match simd_level() {
                // SAFETY: the CPU has the instruction set (checked at run time).
                SimdLevel::Avx512 => return unsafe { self.pairs_batched_avx512(slots, p, pairs, limit, data, sink) },
                SimdLevel::Avx2 => return unsafe { self.pairs_batched_avx2(slots, p, pairs, limit, data, sink) },
                SimdLevel::Portable => {}
            }
        }
        self.pairs_batched_any(slots, p, pairs, limit, data, sink)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn pairs_batched_avx512(
        &self,
        slots: usize,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        self.pairs_batched_any(slots, p, pairs, limit, data, sink)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn pairs_batched_avx2(
        &self,
        slots: usize,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        self.pairs_batched_any(slots, p, pairs, limit, data, sink)
    }

    #[inline(always)]
    fn pairs_batched_any(
        &self,
        slots: usize,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        match slots {
            3 => self.pairs_batched_slots::<3>(p, pairs, limit, data, sink),
            4 => self.pairs_batched_slots::<4>(p, pairs, limit, data, sink),
            6 => self.pairs_batched_slots::<6>(p, pairs, limit, data, sink),
            7 => self.pairs_batched_slots::<7>(p, pairs, limit, data, sink),
            _ => unreachable!("a batch lane holds 3, 4, 6 or 7 history slots, not {slots}"),
        }
    }

    /// [`pairs_batched`](Self::pairs_batched) for a periodic list or not, with the
    /// predicted velocities or not (each its own loop: a test per lane fill cost 4 %
    /// of a step's instructions).
    #[inline(always)]
    fn pairs_batched_slots<const SLOTS: usize>(
        &self,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        match (self.periodic, self.predicts) {
            (false, true) => self.pairs_batched::<SLOTS, false, true>(p, pairs, limit, data, sink),
            (true, true) => self.pairs_batched::<SLOTS, true, true>(p, pairs, limit, data, sink),
            (false, false) => self.pairs_batched::<SLOTS, false, false>(p, pairs, limit, data, sink),
            (true, false) => self.pairs_batched::<SLOTS, true, false>(p, pairs, limit, data, sink),
        }
    }

    /// The pairs in `pairs` (ranges of the list, ascending) whose second particle is
    /// below `limit`, when every law batches, in list order: the same sums in the same
    /// order as [`rows_mixed`](Self::rows_mixed). Two passes per segment of the list keep
    /// branches independent of the data: the first tests every pair and packs the
    /// touching ones (each pair written to the next slot, the slot counter moving on only
    /// for contacts), the second queues the packed contacts into batches. A loop over
    /// rows (about 4 pairs each) with a branch per pair mispredicted about three times
    /// per particle and step; this is 5 % faster on the settled bed. Without
    /// `PREDICTED` the lanes get no predicted velocities ([`PairContext::predicts`]).
    #[inline(always)]
    fn pairs_batched<const SLOTS: usize, const PERIODIC: bool, const PREDICTED: bool>(
        &self,
        p: &Bodies,
        pairs: impl Iterator<Item = std::ops::Range<usize>>,
        limit: usize,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        let mut losses = Losses::default();
        let mut queue = [Pending::new(), Pending::new()];
        let mut cur = 0;
        let n = p.pos.len();
        let bodies = [p.vel.len(), p.omega.len(), p.vel_pred.len(), p.omega_pred.len()];
        let scalars = [p.radius.len(), p.kind.len(), p.inv_mass.len(), p.inv_inertia.len()];
        assert!(bodies.iter().chain(&scalars).all(|&len| len == n));
        let npairs = data.touch.len();
        assert!(data.state.len() == npairs * SLOTS);
        let (neighbours, images, firsts) = (&self.list.neighbours[..], &self.list.images[..], &self.schedule.firsts[..]);
        let reads_inertia = self.rolling.reads_inertia();
        let sources = LaneSources {
            vel: p.vel,
            omega: p.omega,
            vel_pred: p.vel_pred,
            omega_pred: p.omega_pred,
            radius: p.radius,
            inv_mass: p.inv_mass,
            inv_inertia: p.inv_inertia,
        };
        // Lanes gathered eight at a time (AVX-512), where the offsets fit the gathers'
        // 32-bit indices; otherwise filled lane by lane as the contacts are queued (the
        // batch is evaluated a batch later, once those scalar stores have reached the
        // cache: vector loads cannot take them from the store buffer).
        #[cfg(target_arch = "x86_64")]
        let gathers = crate::contact::batch::simd_level() == crate::contact::batch::SimdLevel::Avx512
            && 3 * n < i32::MAX as usize
            && data.state.len() < i32::MAX as usize;
        #[cfg(not(target_arch = "x86_64"))]
        let gathers = false;
        // Pairs within the largest reach of a law go to the kernel (0: touching pairs).
        let reach = self.reach;
        // SAFETY (all unchecked reads below): k lies in a range checked below against the
        // list, the firsts and this block's pair arrays; particles are read at i - lo and
        // j - lo, where i lies in lo..limit (checked per range below) and j is replaced by
        // i unless it is below the limit (j > i in the half list), so both are below n;
        // images are below 27 (built so, checked when a list is restored from a
        // checkpoint); every body array has length n; kinds are below ntypes (checked
        // when particles are created).
        let at = |a: &[Vec3], j: usize| unsafe { *a.get_unchecked(j) };
        let at_f = |a: &[f64], j: usize| unsafe { *a.get_unchecked(j) };
        let mut found = Found::new();
        let base = data.base;
        // Particles are read as p.x[i - lo]: the bodies may cover only this block's.
        let lo = p.base;
        assert!(limit <= lo + n, "the bodies hold every particle below the limit");
        let segments = pairs.flat_map(|r| {
            assert!(r.start >= base && r.end <= base + npairs, "pairs within the block's arrays");
            assert!(r.end <= neighbours.len() && r.end <= firsts.len() && (!PERIODIC || r.end <= images.len()));
            // Rows ascend, so every first particle of the range lies in lo..limit.
            assert!(r.is_empty() || (firsts[r.start] as usize >= lo && (firsts[r.end - 1] as usize) < limit));
            r.clone().step_by(SEGMENT).map(move |k0| k0..(k0 + SEGMENT).min(r.end))
        });
        for segment in segments {
            let (k0, k1) = (segment.start, segment.end);
            // Pass 1: which pairs touch (eight at a time with AVX-512, the rest one by one).
            let (mut c, mut e, mut k) = (0, 0, k0);
            #[cfg(target_arch = "x86_64")]
            if gathers {
                let pairs = PairArrays { firsts, neighbours, images, touch: data.touch, base };
                // SAFETY: the CPU has AVX-512 (`gathers`); k0..k1 lies in the checked range
                // of the list and the block's pair arrays, and the pairs' particles in the
                // bodies as above (the offsets fit an i32: `gathers`).
                (c, e, k) = unsafe { self.test_pairs_avx512::<PERIODIC>(p, &pairs, k0..k1, limit, &mut found) };
            }
            for k in k..k1 {
                let (i, j) = unsafe { (*firsts.get_unchecked(k) as usize, *neighbours.get_unchecked(k) as usize) };
                let lk = k - data.base;
                let near = j < limit;
                // A pair beyond the limit is read as (i, i), outside the contact test: its
                // second particle may lie outside the bodies (and be drifting).
                let (li, lj) = (i - lo, if near { j } else { i } - lo);
                let mut d = at(p.pos, li) - at(p.pos, lj);
                if PERIODIC {
                    d += unsafe { *self.shifts.get_unchecked(*images.get_unchecked(k) as usize) };
                }
                let rs = at_f(p.radius, li) + at_f(p.radius, lj) + reach;
                let touching = (d.norm_squared() < rs * rs) & near;
                let touch = unsafe { *data.touch.get_unchecked(lk) };
                found.set(c, lk, i, j, &d);
                c += usize::from(touching);
                // Contacts that ended are packed too (a test here became a branch on the
                // distance, mispredicted as often as the contact test).
                found.ended[e] = lk as u32;
                e += usize::from((touch != APART) & !touching & near);
            }
            // Apart: the contacts that ended drop their history (rare).
            for &lk in &found.ended[..e] {
                let lk = lk as usize;
                let k = lk + base;
                let (i, j) = (firsts[k] as usize, neighbours[k] as usize);
                data.touch[lk] = APART;
                losses.released += self.end_contact(p, k, i, j, &mut data.state[lk * SLOTS..lk * SLOTS + SLOTS]);
            }
            // Pass 2: the contacts into batches.
            for f in 0..c {
                // Contacts are near pairs: both particles lie in lo..limit.
                let (lk, i, j) = (found.pair[f] as usize, found.i[f] as usize - lo, found.j[f] as usize - lo);
                let d = Vec3::new(found.dx[f], found.dy[f], found.dz[f]);
                let (ki, kj) = unsafe { (*p.kind.get_unchecked(i) as usize, *p.kind.get_unchecked(j) as usize) };
                let li = unsafe { *self.law_index.get_unchecked(ki * self.ntypes + kj) } as u32;
                let pending = &mut queue[cur];
                // The queue is flushed when it holds LANES pairs, so len < LANES here.
                let l = pending.len & (LANES - 1);
                if pending.lane_law[l] != li {
                    let params = self.batch[li as usize].as_ref().expect("every law batches (uniform_slots)");
                    pending.batch.set_params(l, params);
                    pending.lane_law[l] = li;
                }
                if gathers {
                    // The rest is gathered eight lanes at a time when the batch is flushed.
                    pending.batch.set_delta(l, &d);
                } else {
                    let input = unsafe { sources.pair_input(i, j, d, reads_inertia, PREDICTED) };
                    let state = unsafe { &*(data.state.as_ptr().add(lk * SLOTS) as *const [f64; SLOTS]) };
                    pending.batch.set_array(l, &input, state, PREDICTED);
                }
                (pending.pair[l], pending.i[l], pending.j[l]) = (lk as u32, i as u32, j as u32);
                // SAFETY: lk is a pair of this block's arrays (checked with the segment).
                pending.slid |= unsafe { *data.touch.get_unchecked(lk) } == SLIDING;
                pending.len += 1;
                if pending.len == LANES {
                    cur = 1 - cur;
                    self.flush_batched::<SLOTS>(&mut queue[cur], gathers.then_some(&sources), lo, data, sink, &mut losses);
                }
            }
        }
        let sources = gathers.then_some(&sources);
        self.flush_batched::<SLOTS>(&mut queue[1 - cur], sources, lo, data, sink, &mut losses);
        self.flush_batched::<SLOTS>(&mut queue[cur], sources, lo, data, sink, &mut losses);
        losses.total()
    }

    /// [`flush`](Self::flush) for [`pairs_batched`](Self::pairs_batched): with
    /// `sources`, the lanes are gathered from them first (the queue set only their
    /// separations). Lane particles are indices into the bodies, which start at
    /// particle `lo`.
    #[inline(always)]
    fn flush_batched<const SLOTS: usize>(
        &self,
        pending: &mut Pending,
        sources: Option<&LaneSources>,
        lo: usize,
        data: &mut PairData,
        sink: &mut Sink,
        losses: &mut Losses,
    ) {
        let len = pending.len.min(LANES);
        if len == 0 {
            return;
        }
        let b = &mut pending.batch;
        if let Some(sources) = sources {
            // Lanes left over name the first lane's pair, so every gather reads in bounds.
            for l in len..LANES {
                (pending.pair[l], pending.i[l], pending.j[l]) = (pending.pair[0], pending.i[0], pending.j[0]);
            }
            // SAFETY: the lanes were queued with pairs of this block's arrays (SLOTS
            // slots each) and particles of the bodies (`pairs_batched`), whose sizes
            // `pairs_batched` checked against the gathers' offsets.
            unsafe { b.gather::<SLOTS>(sources, &pending.i, &pending.j, &pending.pair, data.state, self.rolling.reads_inertia()) };
        }
        b.expect_sliding(std::mem::take(&mut pending.slid));
        b.book_losses(self.book_losses);
        b.predict_velocities(self.predicts);
        b.evaluate_springs(self.rolling, self.dt, self.spring_dt);
        for l in 0..len {
            let (lk, i, j) = (pending.pair[l], pending.i[l] as usize + lo, pending.j[l] as usize + lo);
            let lk = lk as usize;
            // SAFETY: the pair index was checked against this block's pair arrays when
            // the lane was filled (`pairs_batched`), where state has SLOTS slots per pair.
            let (state, touch) =
                unsafe { (&mut *(data.state.as_mut_ptr().add(lk * SLOTS) as *mut [f64; SLOTS]), data.touch.get_unchecked_mut(lk)) };
            for (c, s) in state.iter_mut().enumerate().take(STATE_SLOTS) {
                *s = b.state_out[c][l];
            }
            if !b.active[l] {
                *touch = APART;
                losses.released += b.released_energy(l, self.rolling, self.dt);
                continue;
            }
            let v = |a: &[[f64; LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
            let f = v(&b.force);
            // SAFETY: i and j are the pair's particles, both in this block's sink.
            unsafe { sink.add_unchecked(i, j, f, v(&b.torque_i), v(&b.torque_j)) };
            *touch = touch_value(b.sliding[l]);
            losses.damping += b.damping_loss[l];
            losses.friction += b.friction_loss[l];
        }
        pending.len = 0;
    }

    /// Contact forces of the pairs `k` of each row `(i, k range)`, in order, with a law
    /// looked up per pair: any mix of batched and per-pair laws, and laws with a reach.
    fn rows_mixed(
        &self,
        p: &Bodies,
        rows: impl Iterator<Item = (usize, std::ops::Range<usize>)>,
        data: &mut PairData,
        sink: &mut Sink,
    ) -> (f64, f64) {
        let stride = self.stride;
        let mut losses = Losses::default();
        // Two batches: one fills while the other, full, waits. A batch is evaluated only
        // once the next one is full, when the scalar stores that filled it have long
        // reached the cache (vector loads cannot take them from the store buffer).
        let mut queue = [Pending::new(), Pending::new()];
        let mut cur = 0;
        let n = p.pos.len();
        assert!(
            [
                p.vel.len(),
                p.omega.len(),
                p.vel_pred.len(),
                p.omega_pred.len(),
                p.radius.len(),
                p.kind.len(),
                p.inv_mass.len(),
                p.inv_inertia.len()
            ]
            .iter()
            .all(|&len| len == n)
        );
        // SAFETY: every neighbour index of the list is below n (built so, checked when a
        // list is restored from a checkpoint), and every body array has length n.
        let at = |a: &[Vec3], j: usize| unsafe { *a.get_unchecked(j) };
        let at_f = |a: &[f64], j: usize| unsafe { *a.get_unchecked(j) };
        let zero_reach = self.reach == 0.0;
        assert_eq!(p.base, 0, "the mixed path reads particles by their index");
        for (i, range) in rows {
            let (xi, ri, ki) = (p.pos[i], p.radius[i], p.kind[i] as usize);
            let (vi, wi, vpi, wpi, iii) = (p.vel[i], p.omega[i], p.vel_pred[i], p.omega_pred[i], p.inv_inertia[i]);
            let law_row = &self.law_index[ki * self.ntypes..(ki + 1) * self.ntypes];
            for k in range {
                let j = self.list.neighbours[k] as usize;
                debug_assert!(j < n);
                let lk = k - data.base;
                let mut d = xi - at(p.pos, j);
                if self.periodic {
                    d += self.shifts[self.list.images[k] as usize];
                }
                let d2 = d.norm_squared();
                let rj = at_f(p.radius, j);
                let rs = ri + rj;
                // Out of range of every law: the contact (if any) ended, drop its history.
                // `touch` says whether it was in contact at the last evaluation.
                if d2 >= (rs + self.reach) * (rs + self.reach) {
                    if data.touch[lk] != APART {
                        data.touch[lk] = APART;
                        losses.released += self.end_contact(p, k, i, j, &mut data.state[lk * stride..(lk + 1) * stride]);
                    }
                    continue;
                }
                // SAFETY: kinds are below ntypes (checked when particles are created).
                let li = law_row[unsafe { *p.kind.get_unchecked(j) } as usize] as usize;
                let law = &self.laws[li];
                if !zero_reach {
                    let reach = if law.has_reach() { law.reach(ri * rj / rs) } else { 0.0 };
                    if d2 >= (rs + reach) * (rs + reach) {
                        if data.touch[lk] != APART {
                            data.touch[lk] = APART;
                            losses.released += self.end_contact(p, k, i, j, &mut data.state[lk * stride..(lk + 1) * stride]);
                        }
                        continue;
                    }
                }
                let (r_eff, m_eff) = effective(ri, rj, p.inv_mass[i], p.inv_mass[j]);
                if let Some(params) = &self.batch[li] {
                    let input = PairInput {
                        delta: d,
                        r_i: ri,
                        r_j: rj,
                        r_eff,
                        m_eff,
                        inv_inertia_sum: iii + at_f(p.inv_inertia, j),
                        dv: vi - at(p.vel, j),
                        w_i: wi,
                        w_j: at(p.omega, j),
                        dv_pred: vpi - at(p.vel_pred, j),
                        w_i_pred: wpi,
                        w_j_pred: at(p.omega_pred, j),
                    };
                    let pending = &mut queue[cur];
                    let l = pending.len;
                    if pending.lane_law[l] != li as u32 {
                        pending.batch.set_params(l, params);
                        pending.lane_law[l] = li as u32;
                    }
                    pending.batch.set(l, &input, &data.state[lk * stride..lk * stride + law.state_len()]);
                    (pending.pair[l], pending.i[l], pending.j[l]) = (lk as u32, i as u32, j as u32);
                    pending.slid |= data.touch[lk] == SLIDING;
                    pending.len += 1;
                    if pending.len == LANES {
                        cur = 1 - cur;
                        self.flush(&mut queue[cur], data, sink, &mut losses);
                    }
                    continue;
                }
                let st = &mut data.state[lk * stride..lk * stride + law.state_len()];
                let kin = self.kinematics(p, i, j, d, d2.sqrt());
                let load = law.evaluate(&kin, st);
                if !load.active {
                    // Ended: what the history held is lost (booked by the effects).
                    data.touch[lk] = APART;
                    losses.released += load.damping_loss + load.friction_loss;
                    continue;
                }
                let f = kin.normal * load.normal_force() + load.tangential;
                let nxt = kin.normal.cross(&load.tangential);
                sink.add(i, j, f, load.rolling_torque - nxt * kin.lever_i, -load.rolling_torque - nxt * kin.lever_j);
                data.touch[lk] = touch_value(load.sliding);
                losses.damping += load.damping_loss;
                losses.friction += load.friction_loss;
            }
        }
        self.flush(&mut queue[1 - cur], data, sink, &mut losses);
        self.flush(&mut queue[cur], data, sink, &mut losses);
        losses.total()
    }

    /// Drops the history `state` of the pair `k` = (i, j), whose contact ended (its
    /// particles out of reach of its law), and returns the energy it held: the law is
    /// evaluated once more, inactive, so that each effect books what its history held
    /// (a sliding spring with a dashpot keeps a finite energy down to zero overlap).
    #[cold]
    fn end_contact(&self, p: &Bodies, k: usize, i: usize, j: usize, state: &mut [f64]) -> f64 {
        let (li, lj) = (i - p.base, j - p.base);
        let mut d = p.pos[li] - p.pos[lj];
        if self.periodic {
            d += self.shifts[self.list.images[k] as usize];
        }
        let law = &self.laws[self.law_index[p.kind[li] as usize * self.ntypes + p.kind[lj] as usize] as usize];
        let kin = self.kinematics(p, li, lj, d, d.norm());
        let st = &mut state[..law.state_len()];
        let load = law.evaluate(&kin, st);
        // Active only where rounding puts the pair on both sides of touching (the cut
        // here against the law's own test): what the history holds is dropped anyway.
        let released = if load.active { law.history_energy(&kin, st, &load) } else { load.damping_loss + load.friction_loss };
        state.fill(0.0);
        released
    }

    /// The kinematics of the bodies `li` and `lj` (indices into `p`) at separation `d`
    /// (length `dist`), with the predicted velocities and this pass's spring advance:
    /// what the per-pair path hands a law.
    #[inline(always)]
    fn kinematics(&self, p: &Bodies, li: usize, lj: usize, d: Vec3, dist: f64) -> ContactKinematics {
        let (ri, rj) = (p.radius[li], p.radius[lj]);
        let (_, m_eff) = effective(ri, rj, p.inv_mass[li], p.inv_mass[lj]);
        let i_eff = 1.0 / (p.inv_inertia[li] + p.inv_inertia[lj]);
        let mut kin =
            ContactKinematics::between(d, dist, ri, rj, m_eff, i_eff, &p.vel[li], &p.vel[lj], &p.omega[li], &p.omega[lj], self.dt)
                .with_prediction([&p.vel_pred[li], &p.vel_pred[lj], &p.omega_pred[li], &p.omega_pred[lj]]);
        kin.spring_dt = self.spring_dt;
        kin
    }

    /// Evaluates the pending batch and adds its contacts' forces, in lane order.
    #[inline(always)]
    fn flush(&self, pending: &mut Pending, data: &mut PairData, sink: &mut Sink, losses: &mut Losses) {
        if pending.len == 0 {
            return;
        }
        let b = &mut pending.batch;
        b.expect_sliding(std::mem::take(&mut pending.slid));
        b.book_losses(self.book_losses);
        b.predict_velocities(self.predicts);
        b.evaluate_springs(self.rolling, self.dt, self.spring_dt);
        let slots = self.rolling.slots();
        for l in 0..pending.len {
            let (lk, i, j) = (pending.pair[l] as usize, pending.i[l], pending.j[l]);
            let st = &mut data.state[lk * self.stride..lk * self.stride + slots];
            for (c, s) in st.iter_mut().enumerate() {
                *s = b.state_out[c][l];
            }
            if !b.active[l] {
                data.touch[lk] = APART;
                losses.released += b.released_energy(l, self.rolling, self.dt);
                continue;
            }
            let v = |a: &[[f64; LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
            let f = v(&b.force);
            sink.add(i as usize, j as usize, f, v(&b.torque_i), v(&b.torque_j));
            data.touch[lk] = touch_value(b.sliding[l]);
            losses.damping += b.damping_loss[l];
            losses.friction += b.friction_loss[l];
        }
        pending.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::neighbour::NeighbourSearch;
    use crate::rng::SplitMix64;

    /// A list of `n` polydisperse spheres (1:3) in a box, periodic or not.
    fn list(n: usize, periodic: bool, seed: u64) -> PairList {
        let mut rng = SplitMix64::new(seed);
        let l = 0.004 * (n as f64).cbrt();
        let domain = Domain { lo: [0.0; 3], hi: [l; 3], periodic: [periodic; 3] };
        let pos: Vec<Vec3> = (0..n).map(|_| Vec3::new(rng.range(0.0, l), rng.range(0.0, l), rng.range(0.0, l))).collect();
        let radius: Vec<f64> = (0..n).map(|_| rng.range(1e-3, 3e-3)).collect();
        let mut search = NeighbourSearch::new(2e-4, 0.0);
        let (grid, order) = search.plan(&domain, &pos, 3e-3).unwrap();
        let pos: Vec<Vec3> = order.iter().map(|&o| pos[o as usize]).collect();
        let radius: Vec<f64> = order.iter().map(|&o| radius[o as usize]).collect();
        search.build(&grid, &domain, &pos, &radius, &vec![false; n]);
        search.list
    }

    #[test]
    fn every_pair_is_near_or_far_once_and_near_pairs_stay_in_the_next_block() {
        for (n, periodic, seed) in [(0, false, 1), (1, false, 1), (300, false, 2), (3000, false, 3), (3000, true, 4), (9000, true, 5)] {
            let list = list(n, periodic, seed);
            let s = Schedule::new(&list);
            let nb = s.blocks();
            assert_eq!(s.starts.first(), Some(&0));
            assert_eq!(*s.starts.last().unwrap() as usize, n);
            assert!(s.starts.windows(2).all(|w| w[0] < w[1]) || n == 0, "blocks are not empty");
            let mut far = 0;
            for b in 0..nb {
                let end = s.starts[(b + 2).min(nb)];
                for i in s.starts[b] as usize..s.starts[b + 1] as usize {
                    let (lo, mid, hi) = (list.offsets[i] as usize, s.near_end[i] as usize, list.offsets[i + 1] as usize);
                    assert!(lo <= mid && mid <= hi);
                    assert!(list.neighbours[lo..mid].iter().all(|&j| j < end), "near pairs of block {b} end in block {}", b + 1);
                    assert!(list.neighbours[mid..hi].iter().all(|&j| j >= end));
                    assert_eq!(
                        mid < hi,
                        s.far_rows.binary_search(&(i as u32)).is_ok(),
                        "row {i} is listed as far exactly when it has far pairs"
                    );
                    far += hi - mid;
                }
            }
            assert_eq!(far, s.far_pairs(&list));
            if n >= 3000 {
                assert!(nb >= 3, "{n} particles give several blocks ({nb})");
                assert!(far * 10 < list.len(), "far pairs are few ({far} of {})", list.len());
            }
        }
    }
}
