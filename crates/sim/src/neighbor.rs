//! Neighbour search linear in N: a cell grid, a full Verlet list with a skin, wall-candidate
//! lists, and periodic spatial re-sorting of the disks.
//!
//! Every row of the list is sorted by the neighbours' ids, and the wall-candidate lists too, so
//! that force sums run in an order fixed by the ids alone: the forces do not depend on when the
//! lists were rebuilt, on the storage order, or on the number of threads.

use crate::kernel::{ClassTable, PAIR_PAD, radius_class, slot};
use crate::state::{PosVel, State};

/// Disks per block of the pair sums, and pairs per chunk of the pair kernel.
pub(crate) const BLOCK: usize = 256;

/// Shrinks `v`'s capacity to its length, 1/16 and `extra` more when it holds over 1/8 and
/// `extra` more.
fn tighten<T>(v: &mut Vec<T>, extra: usize) {
    let len = v.len();
    if v.capacity() > len + len / 8 + extra {
        v.shrink_to(len + len / 16 + extra);
    }
}

/// The cell grid: `nc` x `nc` square cells of side `1 / inv_cell` over `[-half_box, half_box]^2`.
struct Grid {
    nc: usize,
    half_box: f64,
    inv_cell: f64,
    skin: f64,
    /// Rows of up to 8 sorted by [`sort8_avx512`].
    sort8: bool,
    /// Candidates tested 8 at a time by `search_rows_avx512` (the CPU has AVX-512F and VL,
    /// and every storage index times 4 fits an `i32`).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    simd: bool,
}

impl Grid {
    fn cell_of(&self, x: f64, y: f64) -> usize {
        let nc = self.nc as isize;
        let cx = (((x + self.half_box) * self.inv_cell) as isize).clamp(0, nc - 1) as usize;
        let cy = (((y + self.half_box) * self.inv_cell) as isize).clamp(0, nc - 1) as usize;
        cy * self.nc + cx
    }

    /// The candidates of a disk at `(x, y)`: the disks of the three rows of its 3 x 3 stencil of
    /// cells, each row's three cells consecutive in `items` (row-major cells; `cells[g]..cells[g
    /// + 1]` indexes cell `g`'s disks).
    #[inline(always)]
    fn stencil<'a>(&self, cells: &'a [u32], items: &'a [u32], x: f64, y: f64) -> impl Iterator<Item = &'a [u32]> + use<'a> {
        let nc = self.nc;
        let c = self.cell_of(x, y);
        let (cx, cy) = (c % nc, c / nc);
        let (gx0, gx1) = (cx.saturating_sub(1), (cx + 1).min(nc - 1));
        (cy.saturating_sub(1)..=(cy + 1).min(nc - 1)).map(move |gy| &items[cells[gy * nc + gx0] as usize..cells[gy * nc + gx1 + 1] as usize])
    }
}

/// Marks a searched row entry whose two disks touch (`|x_i - x_j| < R_i + R_j`) at the
/// search: a bit no storage index reaches.
const TOUCH: u32 = 1 << 30;

/// The rows of disks `first..first + lens.len()` (partners within `R_i + R_j + skin`, sorted by
/// id; [`TOUCH`] marks the partners that touch) one after another into `out`, each row's length
/// into `lens`; the number of entries, or `None` when `out` is too short. `cells[g]..cells[g +
/// 1]` indexes cell `g`'s disks in `items`.
fn search_rows(st: &State, grid: &Grid, cells: &[u32], items: &[u32], first: usize, lens: &mut [u32], out: &mut [u32]) -> Option<usize> {
    #[cfg(target_arch = "x86_64")]
    if grid.simd {
        // SAFETY: `simd` is set only where the CPU has AVX-512F and VL and `4 N < 2^31`.
        return unsafe { search_rows_avx512(st, grid, cells, items, first, lens, out) };
    }
    let (pv, radius) = (&st.pv[..st.len()], &st.radius[..st.len()]);
    let mut at = 0usize;
    for (k, len) in lens.iter_mut().enumerate() {
        let i = first + k;
        let [xi, yi, _, _] = pv[i].0;
        let ri = radius[i];
        let start = at;
        for candidates in grid.stencil(cells, items, xi, yi) {
            // Whether `j` is a partner, and the entry: `j`, with `TOUCH` when the two touch now.
            let partner = |j: u32| {
                let [xj, yj, _, _] = pv[j as usize].0;
                let dx = xi - xj;
                let dy = yi - yj;
                let (rsq, rs) = (dx * dx + dy * dy, ri + radius[j as usize]);
                let cut = rs + grid.skin;
                ((rsq < cut * cut) & (j as usize != i), j | (u32::from(rsq < rs * rs) * TOUCH))
            };
            if at + candidates.len() <= out.len() {
                // Every candidate is written and the cursor advances past the partners only:
                // no branch on the distance test.
                for &j in candidates {
                    let (yes, entry) = partner(j);
                    out[at] = entry;
                    at += usize::from(yes);
                }
            } else {
                for &j in candidates {
                    if let (true, entry) = partner(j) {
                        *out.get_mut(at)? = entry;
                        at += 1;
                    }
                }
            }
        }
        sort_row(&mut out[start..at], &st.id, grid.sort8);
        *len = (at - start) as u32;
    }
    Some(at)
}

/// [`search_rows`] with the candidates of a stencil row tested 8 at a time: their positions
/// and radii loaded (when they are consecutive disks) or gathered, the same operations as the
/// scalar test in each lane (no fused multiply–add), the partners' entries compressed into the
/// row. The same rows, bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,popcnt")]
unsafe fn search_rows_avx512(st: &State, grid: &Grid, cells: &[u32], items: &[u32], first: usize, lens: &mut [u32], out: &mut [u32]) -> Option<usize> {
    use std::arch::x86_64::*;
    let n = st.len();
    debug_assert!(4 * (n + 1) < i32::MAX as usize);
    let (pv, radius) = (&st.pv[..n], &st.radius[..n]);
    let (xs, rs_ptr) = (pv.as_ptr().cast::<f64>(), radius.as_ptr());
    let (skin, touch_bit, vn) = (_mm512_set1_pd(grid.skin), _mm256_set1_epi32(TOUCH as i32), _mm256_set1_epi32(n as i32));
    let mut at = 0usize;
    for (k, len) in lens.iter_mut().enumerate() {
        let i = first + k;
        let [xi, yi, _, _] = pv[i].0;
        let ri = radius[i];
        let (vxi, vyi, vri, vi) = (_mm512_set1_pd(xi), _mm512_set1_pd(yi), _mm512_set1_pd(ri), _mm256_set1_epi32(i as i32));
        let start = at;
        for candidates in grid.stencil(cells, items, xi, yi) {
            for group in candidates.chunks(8) {
                let valid: __mmask8 = (1u16 << group.len()).wrapping_sub(1) as u8;
                // SAFETY: the masked lanes are not read, and the others are checked to be disks
                // of the state: the loads and gathers stay inside `pv` and `radius`.
                unsafe {
                    let j = _mm256_maskz_loadu_epi32(valid, group.as_ptr().cast());
                    assert!(_mm256_mask_cmplt_epu32_mask(valid, j, vn) == valid, "a cell's disk past the {n} disks");
                    let j0 = group[0] as usize;
                    let run = _mm256_add_epi32(_mm256_set1_epi32(j0 as i32), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
                    let (xj, yj, rj) = if _mm256_mask_cmpeq_epi32_mask(valid, j, run) == valid {
                        // Consecutive disks (as the cells hold them after a re-sort): their
                        // records and radii are loaded, not gathered.
                        let rec = xs.add(4 * j0);
                        let two = |k: u32| -> __mmask8 { (((valid >> (2 * k)) & 1) * 0x0f) | (((valid >> (2 * k + 1)) & 1) * 0xf0) };
                        let r0 = _mm512_maskz_loadu_pd(two(0), rec);
                        let r1 = _mm512_maskz_loadu_pd(two(1), rec.wrapping_add(8));
                        let r2 = _mm512_maskz_loadu_pd(two(2), rec.wrapping_add(16));
                        let r3 = _mm512_maskz_loadu_pd(two(3), rec.wrapping_add(24));
                        let pairs = _mm512_setr_epi64(0, 1, 4, 5, 8, 9, 12, 13);
                        let (a, b) = (_mm512_permutex2var_pd(r0, pairs, r1), _mm512_permutex2var_pd(r2, pairs, r3));
                        let xj = _mm512_permutex2var_pd(a, _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14), b);
                        let yj = _mm512_permutex2var_pd(a, _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15), b);
                        (xj, yj, _mm512_maskz_loadu_pd(valid, rs_ptr.add(j0)))
                    } else {
                        let j4 = _mm256_slli_epi32::<2>(j);
                        let zero = _mm512_setzero_pd();
                        (
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j4, xs),
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j4, xs.add(1)),
                            _mm512_mask_i32gather_pd::<8>(zero, valid, j, rs_ptr),
                        )
                    };
                    let dx = _mm512_sub_pd(vxi, xj);
                    let dy = _mm512_sub_pd(vyi, yj);
                    let rsq = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
                    let rs = _mm512_add_pd(vri, rj);
                    let cut = _mm512_add_pd(rs, skin);
                    let partner = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(valid, rsq, _mm512_mul_pd(cut, cut)) & _mm256_cmpneq_epi32_mask(j, vi);
                    let touch = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(rsq, _mm512_mul_pd(rs, rs));
                    let entry = _mm256_mask_or_epi32(j, touch, j, touch_bit);
                    let count = partner.count_ones() as usize;
                    if at + count > out.len() {
                        return None;
                    }
                    _mm256_mask_compressstoreu_epi32(out.as_mut_ptr().add(at).cast(), partner, entry);
                    at += count;
                }
            }
        }
        sort_row(&mut out[start..at], &st.id, grid.sort8);
        *len = (at - start) as u32;
    }
    Some(at)
}

/// Whether a pass over `n` disks runs on two threads: when `parallel`, the pool has two or
/// more and there are at least two blocks.
fn on_two_threads(parallel: bool, n: usize) -> bool {
    parallel && n >= 2 * BLOCK && rayon::current_num_threads() > 1
}

/// A length of at least `sqrt(len2)` plus a position's rounding within `r_out` of the centre
/// ([`NeighborList::add_drift`]).
fn above(len2: f64, r_out: f64) -> f64 {
    len2.sqrt() * (1.0 + 1e-9) + 4.0 * f64::EPSILON * (r_out + 1.0)
}

/// Sorts a row's entries by their partners' ids: a row of up to 8 with a sorting network on
/// AVX-512 when `sort8` (the CPU has it and every id is below 2^32), else by comparisons.
#[inline]
fn sort_row(row: &mut [u32], id: &[u64], sort8: bool) {
    #[cfg(target_arch = "x86_64")]
    if sort8 && row.len() <= 8 {
        // SAFETY: `sort8` is set only where the CPU has AVX-512F.
        unsafe { sort8_avx512(row, id) };
        return;
    }
    let _ = sort8;
    row.sort_unstable_by_key(|&j| id[(j & !TOUCH) as usize]);
}

/// [`sort_row`] of at most 8 entries: keys `id << 32 | entry` (ids below 2^32, unique, so
/// the order is the ids'), padded with the largest key, through the 6 compare–exchange
/// layers of a bitonic network on one register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn sort8_avx512(row: &mut [u32], id: &[u64]) {
    use std::arch::x86_64::*;
    debug_assert!(row.len() <= 8);
    let m: __mmask8 = (1u16 << row.len()).wrapping_sub(1) as u8;
    // SAFETY: only the row's lanes are loaded, gathered and stored, and each entry (without its
    // touch bit) is checked to index `id` before the gather.
    let mut v = unsafe {
        let e = _mm256_maskz_loadu_epi32(m, row.as_ptr().cast());
        let j = _mm256_and_si256(e, _mm256_set1_epi32(!TOUCH as i32));
        let len = id.len().min(u32::MAX as usize) as u32;
        assert!(
            _mm256_mask_cmplt_epu32_mask(m, j, _mm256_set1_epi32(len as i32)) == m,
            "a row entry past the {len} disks"
        );
        let ids = _mm512_mask_i32gather_epi64::<8>(_mm512_setzero_si512(), m, j, id.as_ptr().cast());
        let keys = _mm512_or_si512(_mm512_slli_epi64::<32>(ids), _mm512_cvtepu32_epi64(e));
        _mm512_mask_mov_epi64(_mm512_set1_epi64(-1), m, keys)
    };
    // (Partner lane `i ^ d`, and the lanes that keep the larger key, per layer.)
    const LAYERS: [(i64, u8); 6] = [
        (1, 0b0110_0110),
        (2, 0b0011_1100),
        (1, 0b0101_1010),
        (4, 0b1111_0000),
        (2, 0b1100_1100),
        (1, 0b1010_1010),
    ];
    for (d, upper) in LAYERS {
        let idx = _mm512_xor_si512(_mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7), _mm512_set1_epi64(d));
        let p = _mm512_permutexvar_epi64(idx, v);
        v = _mm512_mask_blend_epi64(upper, _mm512_min_epu64(v, p), _mm512_max_epu64(v, p));
    }
    // SAFETY: the row's lanes to the row.
    unsafe { _mm256_mask_storeu_epi32(row.as_mut_ptr().cast(), m, _mm512_cvtepi64_epi32(v)) };
}

/// Scratch memory of the neighbour search. Rebuilt from the [`State`]; never serialized.
#[derive(Debug, Clone, Default)]
pub(crate) struct NeighborList {
    /// Row `i` of the full list is `incidence[offsets[i]..offsets[i+1]]` ([`Self::row`] gives
    /// the partners).
    pub offsets: Vec<u32>,
    /// Half list: pair `k` joins `pair_a[k]` and `pair_b[k]`, `id[pair_a] < id[pair_b]`,
    /// numbered block by block (of [`BLOCK`] disks) of the pairs' lower storage index, in a
    /// block those touching at the build first ([`Self::own`]).
    pub pair_a: Vec<u32>,
    pub pair_b: Vec<u32>,
    /// Effective mass of each pair when the masses differ (they change only through a
    /// rebuild); empty when every disk has the same mass, `uniform_meff`.
    pub pair_meff: Vec<f64>,
    pub uniform_meff: Option<f64>,
    /// The radius classes when the state has at most four distinct radii, and then each
    /// pair's classes ([`crate::kernel::RadiusClasses`]); set at the build.
    pub class_table: Option<ClassTable>,
    pub pair_class: Vec<u8>,
    /// Each disk's radius class (scratch of the build).
    disk_class: Vec<u8>,
    /// Number of real pairs; `pair_a`, `pair_b` are padded to a multiple of
    /// [`PAIR_PAD`] with pairs `(N - 1, N)` that never touch.
    pub pairs: usize,
    /// Per row entry: [`slot`]`(k, s)`, for the entry's pair `k` and `s = 1` when the disk is
    /// the pair's `b` (the partner has the lower id; the force counts negative): the slot of
    /// the pair forces that holds the force as this disk feels it ([`crate::pass::PairSums`]).
    /// A row is in partner-id order, so its entries with `s = 1` come first. After a build
    /// whose window of pair forces has at most 2^15 pairs the entries are [`Self::narrow`]:
    /// the memory holds them as `u16`, already reduced to their slot in the window, and
    /// mostly [`Self::padded`] ([`Self::entries`] reads every form, [`Self::full_slot`]
    /// restores `slot(k, s)`).
    incidence: Vec<u32>,
    /// Whether the incidence holds `u16` window slots instead of `u32` slots.
    narrow: bool,
    /// Whether the narrow entries are in rows of [`PAD`]: row `i`'s first [`PAD`] entries at
    /// `8 i..`, past its end the slot [`Self::zero_slot`] (which holds `-0.0`, and `x + -0.0`
    /// is `x`), its entries past the [`PAD`]th in [`Self::overflow`]. The sums then run a
    /// fixed number of adds per row instead of a loop whose end the processor mispredicts.
    padded: bool,
    /// The smallest window (pairs) whose entries are padded, when not [`PAD_MIN_WINDOW`].
    pub pad_min_window: Option<usize>,
    /// The entries of padded rows past their [`PAD`]th, row after row.
    overflow: Vec<u16>,
    /// Per block of [`BLOCK`] rows: where its rows' entries in [`Self::overflow`] start.
    overflow_start: Vec<u32>,
    /// Per block of [`BLOCK`] disks (in storage order): the smallest pair index its rows
    /// refer to and one past the largest (`[u32::MAX, 0]` for a block without partners).
    pub blocks: Vec<[u32; 2]>,
    /// Pair forces that must be held at once when the blocks are summed in order and the pairs
    /// computed in [`BLOCK`]-sized chunks as late as possible, a multiple of a chunk (and a
    /// power of two when the entries are wide), when smaller than the padded half list
    /// ([`Self::ring_mask`]), else the whole list rounded up to a chunk.
    pub window: usize,
    /// Per block: the smallest pair index of its rows and of every later block's
    /// (`u32::MAX` for none): what a pass down the blocks computes by the time it sums it.
    pub block_floor: Vec<u32>,
    /// Per block: one past the largest pair index its rows or an earlier block's refer to,
    /// rounded up to a chunk of [`BLOCK`] pairs (0 for none).
    pub block_top: Vec<u32>,
    /// Whether a pass down the blocks, computing the pairs in chunks as late as possible, and
    /// a pass up to a block below where it stopped, holding the pairs of the one before in its
    /// window, fit in [`Self::window`] (`crate::simulation` splits a sweep in halves then).
    pub window_fits_down: bool,
    /// Disks that may touch the inner / outer wall before the next rebuild, sorted by id.
    pub inner: Vec<u32>,
    pub outer: Vec<u32>,
    /// Both walls' candidates in storage order, as indices into `inner` followed by `outer`
    /// (a disk on both lists: inner first): where a force pass adds the wall forces, block by
    /// block, in the order the wall loops would.
    pub walls_by_index: Vec<u32>,
    /// Per block: its own pairs' first number and how many of them touched at the build
    /// (numbered first; [`NeighborList::build`]).
    pub own: Vec<[u32; 2]>,
    /// Bit `p` (in row order of the pairs, the order of numbering without the split): whether
    /// that pair touched at the build, so that a sum over the pairs can be taken in row order
    /// ([`NeighborList::row_order`]).
    touched: Vec<u64>,
    /// Scratch of a build on two threads: the pairs whose partner entry the first half left.
    cross: Vec<u32>,
    /// Per chunk of [`BLOCK`] pairs: the smallest storage index read by the pairs of this chunk
    /// and every later one (padding excluded).
    pub chunk_floor: Vec<u32>,
    /// Per chunk of [`BLOCK`] pairs: the largest storage index read by the pairs of this chunk
    /// and every earlier one (padding excluded).
    pub chunk_reach: Vec<u32>,
    /// Positions and inner-wall radius at the last build.
    x0: Vec<f64>,
    y0: Vec<f64>,
    /// An upper bound on every disk's displacement from `(x0, y0)` \[length\]: the drifts'
    /// lengths summed since the build or the last time the displacements were computed.
    moved: f64,
    /// How many times the displacements were computed (`Simulation::refresh_neighbors`).
    pub checks: u64,
    /// Computes the displacements every step instead of bounding them (tests).
    #[cfg(test)]
    pub exact_every_step: bool,
    /// Predicts every sweep of several steps clear of list checks (tests of the restarts).
    #[cfg(test)]
    pub predict_clear: bool,
    /// Builds at a long run's first step as a run with sweeps does, on single steps too
    /// (tests of the sweeps).
    #[cfg(test)]
    pub early_build: bool,
    /// Starts the second thread of a sweep's rounds only after the first is done, as when
    /// the pool has no thread free (tests of the sweeps).
    #[cfg(test)]
    pub second_late: bool,
    /// Runs every sweep on two threads in rounds, never split in halves (tests of both).
    #[cfg(test)]
    pub rounds_only: bool,
    /// Splits every sweep on two threads first at this block, and moves the middle up and
    /// back by turns instead of to balance the halves (tests).
    #[cfg(test)]
    pub split_middle: Option<usize>,
    r_in0: f64,
    skin: f64,
    built: bool,
    last_sort_step: Option<u64>,
    pub builds: u64,
    pub sorts: u64,
    /// Wall-clock time spent in builds, re-sorts included \[s\].
    pub build_seconds: f64,
    // Cell-grid scratch: cell `c` holds `items[cell_start[c + 1]..cell_start[c + 2]]`, where
    // `items` is the memory of `pair_a` while the list is built (it is rebuilt afterwards).
    cell_start: Vec<u32>,
}

impl NeighborList {
    /// Whether the list must be rebuilt, given the largest squared displacement since the last
    /// build: a disk or the inner wall has moved more than half the skin.
    pub fn needs_rebuild(&self, max_disp2: f64, r_in: f64) -> bool {
        // A hair under skin/2 so that round-off can never let a contact slip past the list.
        let half = 0.5 * self.skin * (1.0 - 1e-9);
        !self.built || max_disp2 > half * half || (r_in - self.r_in0).abs() > half
    }

    /// Largest squared displacement since the last build, and whether a position is not finite
    /// (over halves of the disks on two threads when `parallel`: the same max).
    pub fn max_displacement2(&self, state: &State, parallel: bool) -> (f64, bool) {
        let n = state.len();
        if !self.built || self.x0.len() != n {
            return (f64::INFINITY, state.xs().chain(state.ys()).any(|v| !v.is_finite()));
        }
        // As in the integrator: an integer max over the bits of `d2 >= 0` also catches NaN.
        let worst_of = |range: std::ops::Range<usize>| {
            let (pv, x0, y0) = (&state.pv[range.clone()], &self.x0[range.clone()], &self.y0[range]);
            pv.iter().zip(x0).zip(y0).fold(0u64, |worst, ((d, &x0), &y0)| {
                let [x, y, _, _] = d.0;
                let (dx, dy) = (x - x0, y - y0);
                worst.max((dx * dx + dy * dy).to_bits() & !(1u64 << 63))
            })
        };
        let worst = if on_two_threads(parallel, n) {
            let (a, b) = rayon::join(|| worst_of(0..n / 2), || worst_of(n / 2..n));
            a.max(b)
        } else {
            worst_of(0..n)
        };
        let worst = f64::from_bits(worst);
        (if worst.is_finite() { worst } else { 0.0 }, !worst.is_finite())
    }

    /// Heap memory held, in bytes, by part: the half list (pair ends, masses and radius classes), the
    /// incidence and its row offsets, the reference positions, the cell grid, the block
    /// ranges and the wall candidates.
    pub fn memory_parts(&self) -> [(&'static str, usize); 6] {
        fn cap<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        [
            (
                "half list",
                cap(&self.pair_a) + cap(&self.pair_b) + cap(&self.pair_meff) + cap(&self.pair_class) + cap(&self.disk_class),
            ),
            (
                "incidence",
                cap(&self.incidence) + cap(&self.offsets) + cap(&self.overflow) + cap(&self.overflow_start),
            ),
            ("reference positions", cap(&self.x0) + cap(&self.y0)),
            ("cell grid", cap(&self.cell_start)),
            (
                "blocks",
                cap(&self.blocks)
                    + cap(&self.block_floor)
                    + cap(&self.block_top)
                    + cap(&self.chunk_reach)
                    + cap(&self.chunk_floor)
                    + cap(&self.own)
                    + cap(&self.touched)
                    + cap(&self.cross),
            ),
            ("wall candidates", cap(&self.inner) + cap(&self.outer) + cap(&self.walls_by_index)),
        ]
    }

    /// The partners (storage indices) of disk `i`, in id order.
    pub fn row(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        (self.offsets[i] as usize..self.offsets[i + 1] as usize).map(move |e| {
            let (k, _) = crate::kernel::pair_of_slot(self.full_slot(i, e));
            let (a, b) = (self.pair_a[k] as usize, self.pair_b[k] as usize);
            if a == i { b } else { a }
        })
    }

    /// The pair numbers of block `b`'s own pairs in row order (the order they would have
    /// without the split of [`Self::own`]), modulo `r` (a window's length), for `f` in that
    /// order.
    pub fn row_order(&self, b: usize, r: usize, mut f: impl FnMut(usize)) {
        let [start, touching] = self.own[b];
        let end = self.own.get(b + 1).map_or(self.pairs, |o| o[0] as usize);
        if end == start as usize {
            // (Also when there are no pairs at all, and no window: `r` is 0.)
            return;
        }
        // The two parts' next numbers, modulo `r` (one division each per block).
        let (mut t, mut u) = (start as usize % r, (start + touching) as usize % r);
        let next = |k: &mut usize| {
            let now = *k;
            *k = if now + 1 == r { 0 } else { now + 1 };
            now
        };
        for p in start as usize..end {
            if self.touched[p / 64] >> (p % 64) & 1 == 1 {
                f(next(&mut t));
            } else {
                f(next(&mut u));
            }
        }
    }

    /// The row entries as the force pass reads them.
    pub fn entries(&self) -> Entries<'_> {
        let len = self.offsets.last().map_or(0, |&l| l as usize);
        if self.padded {
            let rows = self.offsets.len() - 1;
            // SAFETY: a padded incidence holds `PAD` u16 values per row at the start of its
            // buffer (`pad_incidence`: at least 4 u32 values per row), at a u32 alignment.
            let pad = unsafe { std::slice::from_raw_parts(self.incidence.as_ptr() as *const u16, PAD * rows) };
            Entries::Padded(Padded {
                off: &self.offsets,
                pad,
                overflow: &self.overflow,
                overflow_start: &self.overflow_start,
            })
        } else if self.narrow {
            // SAFETY: a narrow incidence holds `len` u16 values at the start of its buffer
            // (`narrow_incidence`), which has room for 2 len of them, at a u32 alignment.
            Entries::Narrow(unsafe { std::slice::from_raw_parts(self.incidence.as_ptr() as *const u16, len) })
        } else {
            Entries::Wide {
                inc: &self.incidence[..len],
                mask: self.ring_mask(),
            }
        }
    }

    /// Entry `e` (of row `i`) as `slot(k, s)` of its pair `k` and side `s`: a narrow entry is
    /// the slot of `k` modulo the window, and the pairs of `i`'s block span less than a window
    /// from the block's smallest, so `k` is that smallest plus the entry's distance from it
    /// modulo the window.
    pub fn full_slot(&self, i: usize, e: usize) -> usize {
        let v = match self.entries() {
            Entries::Wide { inc, .. } => return inc[e] as usize,
            Entries::Narrow(inc) => inc[e] as usize,
            Entries::Padded(p) => p.entry(i, e - self.offsets[i] as usize) as usize,
        };
        if self.ring_mask() == u32::MAX {
            // The window is the whole list: the entries are the slots.
            return v;
        }
        let (k, s) = crate::kernel::pair_of_slot(v);
        let (lo, w) = (self.blocks[i / BLOCK][0] as usize, self.window);
        slot(lo + (k + w - lo % w) % w, s)
    }

    /// Whether the entries are in padded rows ([`Self::padded`]).
    pub fn is_padded(&self) -> bool {
        self.padded
    }

    /// The slot after the window that holds `-0.0` for the padding of [`Self::padded`] rows
    /// (the windows have [`ZERO_SLOTS`] slots past their pairs').
    pub fn zero_slot(&self) -> usize {
        2 * self.window
    }

    /// Stores padded entries as unpadded narrow ones (for tests that compare the two).
    #[cfg(test)]
    pub fn use_unpadded_entries(&mut self) {
        let Entries::Padded(p) = self.entries() else { return };
        let n = self.offsets.len() - 1;
        let flat: Vec<u16> = (0..n)
            .flat_map(|i| (0..(self.offsets[i + 1] - self.offsets[i]) as usize).map(move |t| (i, t)))
            .map(|(i, t)| p.entry(i, t))
            .collect();
        // SAFETY: the buffer holds at least `flat.len()` u32 values, so twice as many u16.
        unsafe { std::ptr::copy_nonoverlapping(flat.as_ptr(), self.incidence.as_mut_ptr() as *mut u16, flat.len()) };
        self.padded = false;
    }

    /// Makes the window the whole list, with wide entries (for tests that compare the two).
    #[cfg(test)]
    pub fn use_whole_list(&mut self) {
        let n = self.offsets.len() - 1;
        let slots: Vec<u32> = (0..n)
            .flat_map(|i| (self.offsets[i] as usize..self.offsets[i + 1] as usize).map(move |e| (i, e)))
            .map(|(i, e)| self.full_slot(i, e) as u32)
            .collect();
        self.incidence = slots;
        self.narrow = false;
        self.padded = false;
        self.window = self.pair_a.len().div_ceil(BLOCK) * BLOCK;
    }

    /// Stores the entries as `u16` window slots when they fit, in place (each `u16` goes to
    /// the first half of the buffer, never over a `u32` not yet read): the force pass then
    /// reads half the bytes per entry and no mask. In rows of [`PAD`] when the zero slot
    /// fits too and the rows are long enough for that to be done in place
    /// ([`Self::pad_incidence`]).
    fn narrow_incidence(&mut self) {
        self.narrow = false;
        self.padded = false;
        if 2 * self.window > 1 << 16 {
            return;
        }
        let pad_from = self.pad_min_window.unwrap_or(PAD_MIN_WINDOW);
        if self.window >= pad_from && 2 * self.window < 1 << 16 && self.pad_incidence() {
            return;
        }
        let reduce = self.slot_in_window();
        let len = self.incidence.len();
        let p = self.incidence.as_mut_ptr();
        for t in 0..len {
            // SAFETY: `t < len` u32 values are in the buffer; the u16 at byte 2t ends at or
            // before byte 4t + 2 of the u32 just read, and every u32 before it has been read.
            unsafe {
                let v = reduce(*p.add(t));
                *(p as *mut u16).add(t) = v;
            }
        }
        self.narrow = true;
    }

    /// An entry `slot(k, s)` as its `u16` slot in the window: modulo the window's slots (the
    /// window need not be a power of two; an entry of the whole list is below them already),
    /// by two multiplications: with `m = floor(2^64 / d) + 1`, `e mod d` is the high half of
    /// `(m e mod 2^64) d` for every 32-bit `e` and `d` (Lemire, Kaser and Kurz, "Faster
    /// remainder by direct computation", 2019). For windows of at most 2^15 pairs.
    fn slot_in_window(&self) -> impl Fn(u32) -> u16 + use<> {
        let d = (2 * self.window).max(1) as u64;
        let m = (u64::MAX / d).wrapping_add(1);
        move |e| {
            let v = ((u128::from(m.wrapping_mul(u64::from(e))) * u128::from(d)) >> 64) as u16;
            debug_assert_eq!(u64::from(v), u64::from(e) % d);
            v
        }
    }

    /// The narrow entries in rows of [`PAD`] ([`Self::padded`]), in place, when the rows
    /// have at least 4 entries on average (else the padding would be most of the work).
    /// Row `i`'s `u16` values end at byte `16 (i + 1)`; the `u32` entries are first moved up
    /// by the largest `4 (i + 1) - offsets[i + 1]`, so that they never end past a `u32` of a
    /// later row (each row is read before it is written). Returns whether it did.
    fn pad_incidence(&mut self) -> bool {
        let n = self.offsets.len() - 1;
        let len = self.offsets[n] as usize;
        if len < 4 * n {
            return false;
        }
        let shift = self.offsets[1..]
            .iter()
            .enumerate()
            .map(|(i, &end)| (4 * (i + 1)).saturating_sub(end as usize))
            .max()
            .unwrap_or(0);
        self.incidence.truncate(len);
        self.incidence.resize(len + shift, 0);
        self.incidence.copy_within(0..len, shift);
        let reduce = self.slot_in_window();
        let zero = self.zero_slot() as u16;
        self.overflow.clear();
        self.overflow_start.clear();
        let p = self.incidence.as_mut_ptr();
        for i in 0..n {
            if i % BLOCK == 0 {
                self.overflow_start.push(self.overflow.len() as u32);
            }
            let (a, b) = (self.offsets[i] as usize + shift, self.offsets[i + 1] as usize + shift);
            let mut row = [zero; PAD];
            for (t, e) in (a..b).enumerate() {
                // SAFETY: `e < b <= len + shift`: a u32 of row `i`, not yet written over (the
                // rows before `i` end their u16 values at byte `16 i <= 4 a`).
                let v = reduce(unsafe { *p.add(e) });
                match row.get_mut(t) {
                    Some(slot) => *slot = v,
                    None => self.overflow.push(v),
                }
            }
            // SAFETY: bytes `16 i..16 (i + 1)` of the buffer, before the first u32 of row
            // `i + 1` (byte `4 b >= 16 (i + 1)` by the shift), so inside its `len + shift`
            // u32 values.
            unsafe { std::ptr::copy_nonoverlapping(row.as_ptr(), (p as *mut u16).add(PAD * i), PAD) };
        }
        self.narrow = true;
        self.padded = true;
        true
    }

    /// Adds a drift of squared length at most `drift2` of every disk to the bound on the
    /// displacements since the build (positions within `r_out` of the centre, so that each
    /// drift's rounding is below `4 eps (r_out + 1)`); returns whether the bound proves that
    /// no disk has moved half the skin (then [`Self::needs_rebuild`] would say no for the
    /// displacements themselves).
    pub fn add_drift(&mut self, drift2: f64, r_out: f64) -> bool {
        self.moved += above(drift2, r_out);
        #[cfg(test)]
        if self.exact_every_step {
            return false;
        }
        self.proves_clear(self.moved)
    }

    /// Whether a bound `moved` on every displacement proves them all within half the skin
    /// (with a margin for the round-off of `needs_rebuild`'s test; a NaN bound proves nothing).
    fn proves_clear(&self, moved: f64) -> bool {
        moved < 0.5 * self.skin * (1.0 - 1e-9) * (1.0 - 1e-9)
    }

    /// Restarts the bound on the displacements since the build from the largest squared one,
    /// `d2` ([`Self::max_displacement2`]).
    pub fn set_moved(&mut self, d2: f64, r_out: f64) {
        self.moved = above(d2, r_out);
    }

    /// Whether [`Self::add_drift`] would still prove every disk within half the skin after
    /// `steps` more drifts of squared length `drift2`.
    pub fn bound_clear_after(&self, steps: usize, drift2: f64, r_out: f64) -> bool {
        let mut moved = self.moved;
        for _ in 0..steps {
            moved += above(drift2, r_out);
        }
        #[cfg(test)]
        if self.predict_clear {
            return true;
        }
        self.proves_clear(moved)
    }

    /// The bound on every disk's displacement since the build \[length\] (tests).
    #[cfg(test)]
    pub(crate) fn moved_bound(&self) -> f64 {
        self.moved
    }

    /// The bound on the displacements as it is right after a build (zero).
    pub(crate) fn restart_bound(&mut self) {
        self.moved = 0.0;
    }

    /// The positions at the last build (storage order).
    pub(crate) fn build_positions(&self) -> (&[f64], &[f64]) {
        (&self.x0, &self.y0)
    }

    pub fn is_built_for(&self, n: usize) -> bool {
        self.built && self.x0.len() == n
    }

    pub fn invalidate(&mut self) {
        self.built = false;
    }

    /// Rebuilds everything from `state`, re-sorting the disks spatially first when
    /// `sort_interval` steps have passed since the last sort (0: never); the rows are searched
    /// on two threads when `parallel` (the same list).
    pub fn build(&mut self, state: &mut State, skin: f64, sort_interval: u64, parallel: bool) {
        let t0 = std::time::Instant::now();
        self.build_inner(state, skin, sort_interval, parallel);
        self.build_seconds += t0.elapsed().as_secs_f64();
    }

    fn build_inner(&mut self, state: &mut State, skin: f64, sort_interval: u64, parallel: bool) {
        let n = state.len();
        self.skin = skin;
        let rmax = state.radius.iter().copied().fold(0.0, f64::max);
        let half_box = state.r_out;
        let cutoff = 2.0 * rmax + skin;
        // At most about 4 cells per disk: a huge, nearly empty box must not allocate a huge grid
        // (larger cells stay correct, only slower).
        let max_side = ((4 * n) as f64).sqrt() as usize + 2;
        let nc = ((2.0 * half_box / cutoff).floor() as usize).clamp(1, max_side);
        let cell = 2.0 * half_box / nc as f64;
        let inv_cell = 1.0 / cell;
        let ncell = nc * nc;

        // Counting sort of the disks into cells (a disk's cell is recomputed from its position
        // where needed rather than stored). `cell_start[c + 1]` ends as the start of cell `c`:
        // the counts are summed into ends, then each disk, last to first, takes the place
        // before its cell's end (so a cell keeps its disks in storage order).
        #[cfg(target_arch = "x86_64")]
        let sort8 = std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") && state.id.iter().all(|&i| i < 1 << 32);
        #[cfg(target_arch = "x86_64")]
        let simd = std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") && 4 * (n + 1) < i32::MAX as usize;
        #[cfg(not(target_arch = "x86_64"))]
        let (sort8, simd) = (false, false);
        let grid = Grid {
            nc,
            half_box,
            inv_cell,
            skin,
            sort8,
            simd,
        };
        self.cell_start.clear();
        self.cell_start.resize(ncell + 2, 0);
        for i in 0..n {
            let [x, y, _, _] = state.pv[i].0;
            self.cell_start[grid.cell_of(x, y) + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_start[ncell + 1] = n as u32;
        // The disks of the cells in the memory of the half list, which is rebuilt below.
        let mut items = std::mem::take(&mut self.pair_a);
        items.clear();
        items.resize(n, 0);
        for i in (0..n).rev() {
            let [x, y, _, _] = state.pv[i].0;
            let end = &mut self.cell_start[grid.cell_of(x, y) + 1];
            *end -= 1;
            items[*end as usize] = i as u32;
        }
        let sort_due = sort_interval > 0 && self.last_sort_step.is_none_or(|s| state.step >= s + sort_interval);
        if sort_due {
            permute(state, &mut items);
            self.last_sort_step = Some(state.step);
            self.sorts += 1;
        }

        // Full list, per-pair cutoff R_i + R_j + skin, each row sorted by id: on two threads
        // (halves of the disks) when `parallel`, each into its own part of the incidence.
        // The incidence's memory is u32 scratch again (its narrow entries are not read).
        self.narrow = false;
        self.padded = false;
        let previous = if self.offsets.len() == n + 1 { self.offsets[n] as usize } else { 8 * n };
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        let margin = previous / 32 + 256;
        let want = previous + 2 * margin;
        if self.incidence.capacity() < want {
            // (With a 32nd more, which `tighten` keeps: a list that grows a little at every
            // build would otherwise be moved at every build.)
            self.incidence.reserve_exact(want + want / 32 - self.incidence.len());
        }
        let mut done = false;
        if on_two_threads(parallel, n) {
            let h = n / 2;
            let split = (previous * h / n + margin).min(self.incidence.capacity());
            self.incidence.resize(self.incidence.capacity(), 0);
            let (out1, out2) = self.incidence.split_at_mut(split);
            let (lens1, lens2) = self.offsets[1..].split_at_mut(h);
            let (cells, items, st) = (&self.cell_start[1..], &items[..], &*state);
            let (c1, c2) = rayon::join(
                || search_rows(st, &grid, cells, items, 0, lens1, out1),
                || search_rows(st, &grid, cells, items, h, lens2, out2),
            );
            if let (Some(c1), Some(c2)) = (c1, c2) {
                self.incidence.copy_within(split..split + c2, c1);
                self.incidence.truncate(c1 + c2);
                done = true;
            }
        }
        while !done {
            self.incidence.resize(self.incidence.capacity(), 0);
            let cells = &self.cell_start[1..];
            match search_rows(state, &grid, cells, &items, 0, &mut self.offsets[1..], &mut self.incidence) {
                Some(count) => {
                    self.incidence.truncate(count);
                    done = true;
                }
                None => self.incidence.reserve(self.incidence.len()),
            }
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }

        // Half list and incidence: pair numbers block by block of the lower storage index.
        items.clear();
        self.pair_a = items;
        self.pair_b.clear();
        // The rows hold partner indices; each entry becomes its pair's `slot(k, s)`, in place
        // (`s = 1` in the row of the pair's `b`). `DONE` marks the converted entries. A row's
        // new pairs are its partners of higher storage index (the list is symmetric, so there
        // are half as many pairs as entries): each block's new entries are gathered first, with
        // no branch on the entries, and then each converts its own entry and its partner's.
        debug_assert!(n < TOUCH as usize);
        let pairs = self.offsets[n] as usize / 2;
        self.pair_a.resize(pairs, 0);
        self.pair_b.resize(pairs, 0);
        let entries = self.incidence.len();
        self.incidence.resize(entries + SCAN, 0);
        // Per pair, also its effective mass (unless all disks have one mass) and its radius
        // classes (when there are at most four radii).
        let uniform = state.uniform_mass().is_some();
        self.uniform_meff = state.uniform_mass().map(|m0| crate::contact::effective_mass(m0, m0));
        self.pair_meff.clear();
        self.pair_meff.resize(if uniform { 0 } else { pairs }, 0.0);
        self.class_table = ClassTable::of_radii(&state.radius);
        self.disk_class.clear();
        self.pair_class.clear();
        if let Some(t) = &self.class_table {
            self.disk_class.extend(state.radius.iter().map(|&r| radius_class(&t.radius, r)));
            self.pair_class.resize(pairs, 0);
        }
        let disks = Disks {
            id: &state.id,
            mass: (!uniform).then(|| &state.mass_storage()[..]),
            class: self.class_table.map(|_| &self.disk_class[..]),
        };
        let (inc, off) = (&mut self.incidence[..], &self.offsets[..]);
        // Each block's own pairs (those of its rows' partners of higher storage index) are
        // numbered together, those touching at the build first, then the others, each in row
        // order: the kernels skip a group of pairs none of which touches, and most of the
        // others stay apart until the next build.
        // First each block's new pairs are counted, and those touching at the search (`TOUCH`,
        // the ordering hint: its test is the kernels' up to rounding), on two threads (halves of
        // the blocks) when `parallel`; then the numbering, on two threads the same way. The
        // first half leaves the partner entries of its pairs with the second half's rows, the
        // cross pairs, to be converted after both.
        let blocks = n.div_ceil(BLOCK);
        let split = if on_two_threads(parallel, n) { blocks / 2 } else { blocks };
        self.own.clear();
        self.own.resize(blocks, [0, 0]);
        {
            let (own1, own2) = self.own.split_at_mut(split);
            let inc = &*inc;
            if split < blocks {
                rayon::join(|| count_new(inc, off, 0, own1), || count_new(inc, off, split, own2));
            } else {
                count_new(inc, off, 0, own1);
            }
        }
        let mut base = 0u32;
        for own in &mut self.own {
            let total = own[0];
            own[0] = base;
            base += total;
        }
        debug_assert_eq!(base as usize, pairs);
        self.touched.clear();
        self.touched.resize(pairs.div_ceil(64), 0);
        let k_split = self.own.get(split).map_or(pairs, |o| o[0] as usize);
        let (e_split, w_split) = (off[(split * BLOCK).min(n)] as usize, k_split / 64);
        let (inc1, inc2) = inc.split_at_mut(e_split);
        let (out1, out2) = PairOut::split(&mut self.pair_a, &mut self.pair_b, &mut self.pair_meff, &mut self.pair_class, k_split);
        let (touched1, touched2) = self.touched.split_at_mut(w_split);
        let (own, cross) = (&self.own[..], &mut self.cross);
        // Room for as many cross pairs as twice the last build's, so that a build allocates
        // nothing unless the disks were mixed up.
        let last = cross.len();
        cross.clear();
        cross.reserve(2 * last + 64);
        let first = Numbering::new(0, 0, (split * BLOCK).min(n));
        let second = Numbering::new(k_split, e_split, n);
        let (first, second) = if split < blocks {
            rayon::join(
                || first.number(0..split, own, inc1, off, disks, out1, touched1, Some(cross)),
                || second.number(split..blocks, own, inc2, off, disks, out2, touched2, None),
            )
        } else {
            (first.number(0..split, own, inc1, off, disks, out1, touched1, None), second)
        };
        for at in [&first, &second] {
            if let Some(w) = self.touched.get_mut(at.word) {
                *w |= at.bits;
            }
        }
        for &k in &self.cross {
            let k = k as usize;
            let (a, b) = (self.pair_a[k] as usize, self.pair_b[k] as usize);
            let (i, j) = (a.min(b), a.max(b));
            let row = &mut self.incidence[off[j] as usize..off[j + 1] as usize];
            let f = row.iter().position(|&w| w & !TOUCH == i as u32).expect("the list is symmetric");
            row[f] = (slot(k, usize::from(i == a)) | DONE as usize) as u32;
        }
        // The rest: the list's tail (its done marks cleared, padding, block ranges, narrow
        // entries) and, on the other thread when `parallel`, the wall candidates and the
        // reference positions, which read only the state.
        let mut walls = WallLists {
            inner: std::mem::take(&mut self.inner),
            outer: std::mem::take(&mut self.outer),
            by_index: std::mem::take(&mut self.walls_by_index),
            x0: std::mem::take(&mut self.x0),
            y0: std::mem::take(&mut self.y0),
        };
        let st = &*state;
        if split < blocks {
            rayon::join(|| self.finish(entries, pairs), || walls.fill(st, skin));
        } else {
            self.finish(entries, pairs);
            walls.fill(st, skin);
        }
        self.inner = walls.inner;
        self.outer = walls.outer;
        self.walls_by_index = walls.by_index;
        self.x0 = walls.x0;
        self.y0 = walls.y0;
        self.moved = 0.0;
        self.r_in0 = state.r_in;
        self.built = true;
        self.builds += 1;
    }

    /// The list's tail once the pairs are numbered: the entries' done marks cleared, the
    /// padding pairs, the block ranges and window, the memory tightened, narrow entries.
    fn finish(&mut self, entries: usize, pairs: usize) {
        let n = self.offsets.len() - 1;
        self.incidence.truncate(entries);
        debug_assert!(self.incidence.iter().all(|&e| e & DONE != 0));
        self.incidence.iter_mut().for_each(|e| *e &= !DONE);
        self.pairs = pairs;
        while !self.pair_a.len().is_multiple_of(PAIR_PAD) {
            self.pair_a.push(n as u32 - 1);
            self.pair_b.push(n as u32);
            if self.uniform_meff.is_none() {
                self.pair_meff.push(1.0);
            }
            // (The padding pairs' `b`, the far record, has the last disk's radius.)
            if self.class_table.is_some() {
                self.pair_class.push(self.disk_class[n - 1] | self.disk_class[n - 1] << 2);
            }
        }
        self.index_blocks();
        // The lists grew by doubling: give back what is far beyond a few percent of headroom
        // (once, after the first build; later builds of a similar size reuse the memory).
        tighten(&mut self.incidence, 512);
        self.narrow_incidence();
        // (`pair_a` keeps room for the cells' N disks of the next build.)
        let room = 64 + n.saturating_sub(self.pair_a.len());
        tighten(&mut self.pair_a, room);
        tighten(&mut self.pair_b, 64);
        tighten(&mut self.pair_meff, 64);
        tighten(&mut self.pair_class, 64);
        tighten(&mut self.disk_class, 64);
    }

    /// The blocks' pair ranges and the window ([`Self::blocks`], [`Self::window`]). Pairs are
    /// numbered block by block of their lower storage index, so a block's largest pair index
    /// grows with the block, and its smallest lags behind by about the storage distance of
    /// spatial neighbours (a few rows of cells after a re-sort).
    fn index_blocks(&mut self) {
        let n = self.offsets.len() - 1;
        self.blocks.clear();
        let (mut reach, mut window) = (0usize, 0usize);
        for first in (0..n).step_by(BLOCK) {
            let entries = &self.incidence[self.offsets[first] as usize..self.offsets[(first + BLOCK).min(n)] as usize];
            let (lo, hi) = entries.iter().fold((u32::MAX, 0u32), |(lo, hi), &e| {
                let k = crate::kernel::pair_of_slot(e as usize).0 as u32;
                (lo.min(k), hi.max(k + 1))
            });
            self.blocks.push([lo, hi]);
            if hi > lo {
                reach = reach.max((hi as usize).div_ceil(BLOCK) * BLOCK);
                window = window.max(reach - lo as usize / BLOCK * BLOCK);
            }
        }
        self.chunk_reach.clear();
        let mut reach_disk = 0u32;
        for c0 in (0..self.pairs).step_by(BLOCK) {
            for k in c0..(c0 + BLOCK).min(self.pairs) {
                reach_disk = reach_disk.max(self.pair_a[k]).max(self.pair_b[k]);
            }
            self.chunk_reach.push(reach_disk);
        }
        self.chunk_floor.clear();
        self.chunk_floor.resize(self.chunk_reach.len(), u32::MAX);
        let mut floor = u32::MAX;
        for c in (0..self.chunk_reach.len()).rev() {
            for k in c * BLOCK..((c + 1) * BLOCK).min(self.pairs) {
                floor = floor.min(self.pair_a[k]).min(self.pair_b[k]);
            }
            self.chunk_floor[c] = floor;
        }
        let whole = self.pair_a.len().div_ceil(BLOCK) * BLOCK;
        // (Narrow entries are reduced at the build, so their window need be no power of two;
        // wide ones are masked as they are read.)
        let ring = if 2 * window <= 1 << 16 { window } else { window.next_power_of_two() };
        self.window = if ring < whole { ring } else { whole };
        // Down the blocks: at block `e` a pass has computed the chunks from the floor of `e`
        // up and holds them to the highest pair any block up to `e` refers to (that also
        // covers a pass up from below `e` that takes over the chunks from `e`'s floor on).
        self.block_floor.clear();
        self.block_floor.resize(self.blocks.len(), u32::MAX);
        let mut floor = u32::MAX;
        for (b, &[lo, hi]) in self.blocks.iter().enumerate().rev() {
            if hi > lo {
                floor = floor.min(lo);
            }
            self.block_floor[b] = floor;
        }
        let mut top = 0usize;
        let mut down = 0usize;
        self.block_top.clear();
        for (&[lo, hi], &floor) in self.blocks.iter().zip(&self.block_floor) {
            if hi > lo {
                top = top.max((hi as usize).div_ceil(BLOCK) * BLOCK);
            }
            self.block_top.push(top as u32);
            if floor != u32::MAX {
                down = down.max(top.saturating_sub(floor as usize / BLOCK * BLOCK));
            }
        }
        self.window_fits_down = down <= self.window;
    }

    /// The mask that maps an incidence entry `slot(k, s)` to its slot in a window of pair
    /// forces (two slots per pair, in groups of 8 pairs; all ones when the window is the whole
    /// list). A mask only when the window is a power of two, as it is when the entries are
    /// wide ([`Self::narrow_incidence`]).
    pub fn ring_mask(&self) -> u32 {
        if self.window < self.pair_a.len().div_ceil(BLOCK) * BLOCK {
            (2 * self.window - 1) as u32
        } else {
            u32::MAX
        }
    }
}

/// The row entries of a [`NeighborList`] as the force pass reads them: `slot(k, s)` under the
/// window's mask, or the same already reduced, as `u16`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Entries<'a> {
    Wide { inc: &'a [u32], mask: u32 },
    Narrow(&'a [u16]),
    Padded(Padded<'a>),
}

/// Entries per row of a padded incidence ([`NeighborList::padded`]): the most that the
/// packings' rows have, with few exceptions.
pub(crate) const PAD: usize = 8;

/// The smallest window of pair forces, in pairs, whose entries are padded by default: 64 KiB
/// of forces, more than an L1 data cache of 48 KiB. In smaller windows the slots the sums
/// read are in L1, a mispredicted row end costs little, and the padding's extra adds (8 per
/// row against 5.5 entries on average) are the larger cost: on the bench packings (Zen 5, one
/// thread) padding took N = 1e3 and 1e4 (windows of 1,280 and 1,536 pairs) from 6.7 and
/// 5.95 ns a particle-step to 7.2 and 6.4, and 1e5 and 1e6 (2,816 and 5,888) from 7.16 and
/// 8.3 to 6.84 and 7.25.
pub(crate) const PAD_MIN_WINDOW: usize = 2048;

/// Slots of a window of pair forces past its pairs' (the first holds `-0.0`,
/// [`NeighborList::zero_slot`]).
pub(crate) const ZERO_SLOTS: usize = 8;

/// A padded incidence ([`NeighborList::padded`]) with its row offsets.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Padded<'a> {
    pub off: &'a [u32],
    /// [`PAD`] narrow entries per row.
    pub pad: &'a [u16],
    pub overflow: &'a [u16],
    pub overflow_start: &'a [u32],
}

impl Padded<'_> {
    /// Where the entries of row `i` past its [`PAD`]th start in `overflow`.
    pub fn overflow_of(&self, i: usize) -> usize {
        let first = i / BLOCK * BLOCK;
        let before: usize = (first..i)
            .map(|r| (self.off[r + 1] - self.off[r]) as usize)
            .map(|l| l.saturating_sub(PAD))
            .sum();
        self.overflow_start[i / BLOCK] as usize + before
    }

    /// Entry `t` of row `i`.
    pub fn entry(&self, i: usize, t: usize) -> u16 {
        if t < PAD {
            self.pad[PAD * i + t]
        } else {
            self.overflow[self.overflow_of(i) + t - PAD]
        }
    }
}

/// How many entries of a block's new pairs are gathered before they are converted.
const GATHER: usize = 2048;
/// Marks a converted entry of the incidence while the pairs are numbered.
const DONE: u32 = 1 << 31;
/// Room after the incidence to read any row's first `SCAN` entries.
const SCAN: usize = 8;

/// The wall candidates of a build (storage indices, each wall's sorted by id, and all of
/// them in storage order as indices into `inner` followed by `outer`) and its reference
/// positions.
struct WallLists {
    inner: Vec<u32>,
    outer: Vec<u32>,
    by_index: Vec<u32>,
    x0: Vec<f64>,
    y0: Vec<f64>,
}

impl WallLists {
    /// From the state, for a list of skin `skin`.
    fn fill(&mut self, state: &State, skin: f64) {
        self.inner.clear();
        self.outer.clear();
        for i in 0..state.len() {
            let [x, y, _, _] = state.pv[i].0;
            let dist = (x * x + y * y).sqrt();
            let reach = state.radius[i] + skin;
            if dist < state.r_in + reach {
                self.inner.push(i as u32);
            }
            if dist > state.r_out - reach {
                self.outer.push(i as u32);
            }
        }
        let ids = &state.id;
        self.inner.sort_unstable_by_key(|&i| ids[i as usize]);
        self.outer.sort_unstable_by_key(|&i| ids[i as usize]);
        self.by_index.clear();
        self.by_index.extend(0..(self.inner.len() + self.outer.len()) as u32);
        let (inner, outer) = (&self.inner, &self.outer);
        self.by_index.sort_unstable_by_key(|&c| (wall_candidate(inner, outer, c), c));
        self.x0.clear();
        self.x0.extend(state.xs());
        self.y0.clear();
        self.y0.extend(state.ys());
    }
}

/// Each block's new pairs (partners of higher storage index) and the touching ones among
/// them, as `own[b - first] = [total, touching]`, from the raw rows (partner indices).
fn count_new(inc: &[u32], off: &[u32], first: usize, own: &mut [[u32; 2]]) {
    let n = off.len() - 1;
    for (b, own) in (first..).zip(own) {
        let (mut touching, mut total) = (0u32, 0u32);
        for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
            for &v in &inc[off[i] as usize..off[i + 1] as usize] {
                let new = (v & !TOUCH) as usize > i;
                total += u32::from(new);
                touching += u32::from(new & (v & TOUCH != 0));
            }
        }
        *own = [total, touching];
    }
}

/// What the numbering reads of each disk: its id, and its mass and radius class when the
/// pairs keep their own.
#[derive(Clone, Copy)]
struct Disks<'a> {
    id: &'a [u64],
    mass: Option<&'a [f64]>,
    class: Option<&'a [u8]>,
}

/// What the numbering writes of each pair of a range: its ends, and its effective mass and
/// radius classes (empty when not kept).
struct PairOut<'a> {
    a: &'a mut [u32],
    b: &'a mut [u32],
    meff: &'a mut [f64],
    class: &'a mut [u8],
}

impl<'a> PairOut<'a> {
    /// The pairs before `k` and the others.
    fn split(a: &'a mut [u32], b: &'a mut [u32], meff: &'a mut [f64], class: &'a mut [u8], k: usize) -> (Self, Self) {
        let (a1, a2) = a.split_at_mut(k);
        let (b1, b2) = b.split_at_mut(k);
        let (m1, m2) = meff.split_at_mut(k.min(meff.len()));
        let (c1, c2) = class.split_at_mut(k.min(class.len()));
        (
            PairOut {
                a: a1,
                b: b1,
                meff: m1,
                class: c1,
            },
            PairOut {
                a: a2,
                b: b2,
                meff: m2,
                class: c2,
            },
        )
    }

    /// Pair `k` of this range has ends `a` and `b`.
    #[inline]
    fn set(&mut self, k: usize, a: usize, b: usize, disks: Disks) {
        self.a[k] = a as u32;
        self.b[k] = b as u32;
        if let Some(m) = disks.mass {
            self.meff[k] = crate::contact::effective_mass(m[a], m[b]);
        }
        if let Some(c) = disks.class {
            self.class[k] = c[a] | c[b] << 2;
        }
    }
}

/// Where a numbering of the new pairs of consecutive blocks stands: the next numbers of a
/// touching and of an other pair, the row-order number of the next pair, and the touch bits
/// of the pairs `word * 64..` in row order, not yet stored. It holds the incidence from entry
/// `e0` on, the pair ends from pair `k0` on and the touch bits from word `w0` on, and the rows
/// below `rows`: a pair with a partner from `rows` on is a cross pair, whose partner entry is
/// left for later.
struct Numbering {
    kt: usize,
    kn: usize,
    o: usize,
    word: usize,
    bits: u64,
    e0: usize,
    k0: usize,
    w0: usize,
    rows: usize,
}

impl Numbering {
    /// A numbering from pair `k0` on (its touch bits from word `k0 / 64` on) over the
    /// incidence from entry `e0` on and the rows below `rows`.
    fn new(k0: usize, e0: usize, rows: usize) -> Self {
        Numbering {
            // (Set by each block.)
            kt: 0,
            kn: 0,
            o: k0,
            word: k0 / 64,
            bits: 0,
            e0,
            k0,
            w0: k0 / 64,
            rows,
        }
    }

    /// Numbers the new pairs of `blocks` (`own[b] = [first pair, touching pairs]`), the cross
    /// pairs' numbers into `cross`.
    #[allow(clippy::too_many_arguments)]
    fn number(
        mut self,
        blocks: std::ops::Range<usize>,
        own: &[[u32; 2]],
        inc: &mut [u32],
        off: &[u32],
        disks: Disks,
        mut out: PairOut,
        touched: &mut [u64],
        mut cross: Option<&mut Vec<u32>>,
    ) -> Self {
        let n = off.len() - 1;
        // The gathered new entries (entry, row) of part of a block.
        let mut gathered = [[0u32; 2]; GATHER];
        for b in blocks {
            let [base, touching] = own[b].map(|x| x as usize);
            debug_assert_eq!(self.o, base);
            (self.kt, self.kn) = (base, base + touching);
            let mut g = 0usize;
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                for e in off[i] as usize..off[i + 1] as usize {
                    let v = inc[e - self.e0];
                    let new = (v & DONE == 0) & ((v & !TOUCH) as usize > i);
                    gathered[g] = [e as u32, i as u32];
                    g += usize::from(new);
                    if g == GATHER {
                        self.convert(&gathered, inc, off, disks, &mut out, touched, &mut cross);
                        g = 0;
                    }
                }
            }
            self.convert(&gathered[..g], inc, off, disks, &mut out, touched, &mut cross);
            debug_assert_eq!(self.kt, base + touching);
            debug_assert!(own.get(b + 1).is_none_or(|o| o[0] as usize == self.kn));
        }
        self
    }

    /// Numbers the new pairs of the `gathered` (entry, row) in order: writes their ends and
    /// turns their two entries into `slot(k, s) | DONE` (a cross pair's own entry only).
    #[allow(clippy::too_many_arguments)]
    fn convert(
        &mut self,
        gathered: &[[u32; 2]],
        inc: &mut [u32],
        off: &[u32],
        disks: Disks,
        out: &mut PairOut,
        touched: &mut [u64],
        cross: &mut Option<&mut Vec<u32>>,
    ) {
        // Selects by masks (all ones or zero), so that no branch depends on the entries.
        let pick = |m: usize, yes: usize, no: usize| no ^ ((no ^ yes) & m);
        for &[e, i] in gathered {
            let (e, i) = (e as usize - self.e0, i as usize);
            let v = inc[e];
            let t = usize::from(v & TOUCH != 0).wrapping_neg();
            let j = (v & !TOUCH) as usize;
            let k = pick(t, self.kt, self.kn);
            let i_is_a = disks.id[i] < disks.id[j];
            let (a, b) = if i_is_a { (i, j) } else { (j, i) };
            out.set(k - self.k0, a, b, disks);
            inc[e] = (slot(k, usize::from(!i_is_a)) | DONE as usize) as u32;
            if j < self.rows {
                // The partner's entry for `i`: the one raw entry of row `j` equal to `i`.
                let (r0, len) = (off[j] as usize - self.e0, (off[j + 1] - off[j]) as usize);
                let mut f = e;
                if len <= SCAN && r0 + SCAN <= inc.len() {
                    let hits = inc[r0..r0 + SCAN]
                        .iter()
                        .enumerate()
                        .fold(0u32, |h, (t, &w)| h | u32::from(w & !TOUCH == i as u32) << t);
                    let t = (hits & ((1 << len) - 1) | 1 << SCAN).trailing_zeros() as usize;
                    f = pick(usize::from(t < SCAN).wrapping_neg(), r0 + t, e);
                } else if let Some(t) = inc[r0..r0 + len].iter().position(|&w| w & !TOUCH == i as u32) {
                    f = r0 + t;
                }
                debug_assert_ne!(f, e, "the list is symmetric");
                inc[f] = (slot(k, usize::from(i_is_a)) | DONE as usize) as u32;
            } else if let Some(cross) = cross {
                cross.push(k as u32);
            }
            if self.o / 64 != self.word {
                touched[self.word - self.w0] |= self.bits;
                (self.word, self.bits) = (self.o / 64, 0);
            }
            self.bits |= ((t & 1) as u64) << (self.o % 64);
            self.o += 1;
            self.kt += t & 1;
            self.kn += !t & 1;
        }
    }
}

/// The storage index of wall candidate `c` of `inner` followed by `outer`.
pub(crate) fn wall_candidate(inner: &[u32], outer: &[u32], c: u32) -> u32 {
    let c = c as usize;
    if c < inner.len() { inner[c] } else { outer[c - inner.len()] }
}

/// Reorders the disks of `state` into cell order (row-major cells, storage order within a
/// cell): new index `k` holds old disk `order[k]`, which becomes `k`.
/// In place, cycle by cycle (a permutation is a product of disjoint cycles), so no array
/// is copied; the top bit of `order` marks the places done (it ends as the identity).
fn permute(state: &mut State, order: &mut [u32]) {
    const DONE: u32 = 1 << 31;
    let n = state.len();
    let st = state;
    // (Equal masses are held once and need no moving.)
    let per_disk = st.uniform_mass().is_none();
    let take = |st: &State, k: usize| {
        let m = if per_disk { st.mass[k] } else { 0.0 };
        (st.pv[k], [st.fx[k], st.fy[k], st.radius[k], m], st.id[k])
    };
    let put = |st: &mut State, k: usize, (pv, v, id): (PosVel, [f64; 4], u64)| {
        st.pv[k] = pv;
        [st.fx[k], st.fy[k], st.radius[k]] = [v[0], v[1], v[2]];
        if per_disk {
            st.mass[k] = v[3];
        }
        st.id[k] = id;
    };
    for start in 0..n {
        if order[start] & DONE != 0 {
            continue;
        }
        let first = take(st, start);
        let mut k = start;
        loop {
            let src = order[k] as usize;
            order[k] |= DONE;
            if src == start {
                put(st, k, first);
                break;
            }
            let v = take(st, src);
            put(st, k, v);
            k = src;
        }
    }
    for (k, item) in order.iter_mut().enumerate().take(n) {
        *item = k as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` disks at random in an annulus of outer radius `r_out`, overlapping freely.
    fn disks(n: usize, r_out: f64, seed: u64) -> State {
        let mut rng = crate::rng::Rng::new(seed);
        let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        while x.len() < n {
            let (px, py) = ((2.0 * rng.uniform() - 1.0) * r_out, (2.0 * rng.uniform() - 1.0) * r_out);
            let d = px.hypot(py);
            if d > 2.0 + 0.8 && d < r_out - 0.8 {
                x.push(px);
                y.push(py);
                radius.push(if rng.uniform() < 0.5 { 0.7 } else { 0.5 });
            }
        }
        State::at_rest(x, y, radius, vec![1.0; n], 2.0, r_out).unwrap()
    }

    /// Every row entry as `slot(k, s)`.
    fn slots(nl: &NeighborList) -> Vec<u32> {
        let n = nl.offsets.len() - 1;
        (0..n)
            .flat_map(|i| (nl.offsets[i] as usize..nl.offsets[i + 1] as usize).map(move |e| nl.full_slot(i, e) as u32))
            .collect()
    }

    /// Offsets, incidence, pair ends, the blocks' own pairs, the touch bits, the pairs' masses
    /// and classes, the wall candidates and the reference positions, one after another.
    fn lists(nl: &NeighborList) -> Vec<u32> {
        let own: Vec<u32> = nl.own.iter().flatten().copied().collect();
        let touched: Vec<u32> = nl.touched.iter().flat_map(|&w| [w as u32, (w >> 32) as u32]).collect();
        let meff: Vec<u32> = nl.pair_meff.iter().flat_map(|m| [m.to_bits() as u32, (m.to_bits() >> 32) as u32]).collect();
        let class: Vec<u32> = nl.pair_class.iter().map(|&c| u32::from(c)).collect();
        let x0: Vec<u32> = nl
            .x0
            .iter()
            .chain(&nl.y0)
            .flat_map(|v| [v.to_bits() as u32, (v.to_bits() >> 32) as u32])
            .collect();
        let walls = [&nl.inner[..], &[u32::MAX], &nl.outer, &[u32::MAX], &nl.walls_by_index].concat();
        [
            &nl.offsets[..],
            &slots(nl)[..],
            &nl.pair_a,
            &nl.pair_b,
            &own,
            &touched,
            &meff,
            &class,
            &walls,
            &x0,
        ]
        .concat()
    }

    /// A re-sort moves every disk's values with it: per-disk masses, and equal masses held
    /// once stay so.
    #[test]
    fn resort_keeps_each_disks_values() {
        let base = disks(2000, 40.0, 7);
        let masses: Vec<f64> = (0..base.len()).map(|i| if i % 3 == 0 { 1.96 } else { 1.0 }).collect();
        let xs: Vec<f64> = base.xs().collect();
        let ys: Vec<f64> = base.ys().collect();
        let mixed = State::at_rest(xs, ys, base.radius.clone(), masses, base.r_in, base.r_out).unwrap();
        for state in [base, mixed] {
            let before = state.sorted_by_id();
            let mut moved = state.clone();
            let mut nl = NeighborList::default();
            nl.build(&mut moved, 0.3, 1, false);
            assert_eq!(nl.sorts, 1);
            assert_ne!(moved.id, state.id, "the disks were re-sorted");
            assert_eq!(moved.sorted_by_id(), before);
            assert_eq!(moved.uniform_mass(), state.uniform_mass());
        }
    }

    /// The half list numbers the pairs block by block of their lower storage index, in each
    /// block those touching first, each part in row order; each pair's `a` is the disk of
    /// lower id, each row entry names its pair's slot on its side, and `row_order` gives back
    /// the row order: against a numbering written out from brute-force rows, on states dense
    /// enough for rows longer than the numbering's scan. The entries are read back from
    /// their narrow form, in a window and in a whole list, each of a length that is not a
    /// power of two, padded and not.
    #[test]
    fn pairs_are_numbered_in_row_order() {
        let cases = [(1500, 28.0, false), (1200, 17.0, false), (250, 9.0, true)];
        for ((n, r_out, whole), padded) in cases.into_iter().flat_map(|c| [(c, false), (c, true)]) {
            let mut state = disks(n, r_out, 9);
            let mut nl = NeighborList {
                pad_min_window: Some(if padded { 0 } else { usize::MAX }),
                ..NeighborList::default()
            };
            nl.build(&mut state, 0.3, 1, false);
            // Narrow entries either way, a window (of a length that is no power of two) or
            // the whole list; in rows of 8 (the longer rows' rest apart) or not.
            assert!(nl.narrow);
            assert_eq!(nl.padded, padded);
            assert_eq!(nl.ring_mask() == u32::MAX, whole);
            assert!(whole || !nl.window.is_power_of_two(), "window {}", nl.window);
            let n = state.len();
            let rows: Vec<Vec<usize>> = (0..n)
                .map(|i| {
                    let [xi, yi] = state.position(i);
                    let mut row: Vec<usize> = (0..n)
                        .filter(|&j| {
                            let [xj, yj] = state.position(j);
                            let cut = state.radius[i] + state.radius[j] + 0.3;
                            j != i && (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < cut * cut
                        })
                        .collect();
                    row.sort_unstable_by_key(|&j| state.id[j]);
                    row
                })
                .collect();
            let (mut pa, mut pb, mut number, mut in_row_order) = (Vec::new(), Vec::new(), std::collections::HashMap::new(), Vec::new());
            let touch = |i: usize, j: usize| {
                let ([xi, yi], [xj, yj]) = (state.position(i), state.position(j));
                let rs = state.radius[i] + state.radius[j];
                (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < rs * rs
            };
            let mut split = 0;
            for b0 in (0..n).step_by(BLOCK) {
                let own: Vec<(usize, usize)> = (b0..(b0 + BLOCK).min(n))
                    .flat_map(|i| rows[i].iter().filter(move |&&j| j > i).map(move |&j| (i, j)))
                    .collect();
                let first = pa.len();
                for (i, j) in own
                    .iter()
                    .copied()
                    .filter(|&(i, j)| touch(i, j))
                    .chain(own.iter().copied().filter(|&(i, j)| !touch(i, j)))
                {
                    number.insert((i, j), pa.len());
                    let (a, b) = if state.id[i] < state.id[j] { (i, j) } else { (j, i) };
                    pa.push(a as u32);
                    pb.push(b as u32);
                }
                // Both parts non-empty somewhere, so that the split is tested.
                split += usize::from(own.iter().any(|&(i, j)| touch(i, j)) && own.iter().any(|&(i, j)| !touch(i, j)));
                in_row_order.extend(own.iter().map(|p| number[p]));
                let mut got = Vec::new();
                nl.row_order(b0 / BLOCK, usize::MAX, |k| got.push(k));
                assert_eq!(got, in_row_order[first..], "block {}", b0 / BLOCK);
            }
            assert!(split > 0);
            let longest = rows.iter().map(Vec::len).max().unwrap();
            assert!(whole || longest > 8, "longest row {longest}: the scan's fallback is not reached");
            assert_eq!(nl.pairs, pa.len());
            assert_eq!((&nl.pair_a[..nl.pairs], &nl.pair_b[..nl.pairs]), (&pa[..], &pb[..]));
            let incidence: Vec<u32> = rows
                .iter()
                .enumerate()
                .flat_map(|(i, row)| row.iter().map(move |&j| (i, j)))
                .map(|(i, j)| {
                    let k = number[&(i.min(j), i.max(j))];
                    slot(k, usize::from(pb[k] as usize == i)) as u32
                })
                .collect();
            assert_eq!(slots(&nl), incidence);
        }
    }

    /// The searched rows are every pair within `R_i + R_j + skin`, sorted by id, those touching
    /// marked, whatever the room left in the output: with room for every candidate (the
    /// unchecked path), with room for exactly the partners (the last rows take the checked
    /// path), and with one entry too few (`None`). The disks are in cell order (the vector
    /// search loads each candidate group's records), in random order (it gathers them), and in
    /// cell order with a third of them moved since (both).
    #[test]
    fn searched_rows_are_the_brute_force_rows() {
        let mut sorted = disks(1500, 28.0, 5);
        NeighborList::default().build(&mut sorted, 0.3, 1, false);
        let mut moved = sorted.clone();
        let mut rng = crate::rng::Rng::new(9);
        for i in (0..moved.len()).step_by(3) {
            let [x, y] = moved.position(i);
            moved.set_position(i, [x + 2.0 * (rng.uniform() - 0.5), y + 2.0 * (rng.uniform() - 0.5)]);
        }
        for state in [sorted, disks(1500, 28.0, 5), moved] {
            check_search(&state);
        }
    }

    fn check_search(state: &State) {
        let n = state.len();
        let mut want: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                let [xi, yi] = state.position(i);
                (0..n as u32)
                    .filter(|&j| {
                        let [xj, yj] = state.position(j as usize);
                        let cut = state.radius[i] + state.radius[j as usize] + 0.3;
                        j as usize != i && (xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < cut * cut
                    })
                    .collect()
            })
            .collect();
        for (i, row) in want.iter_mut().enumerate() {
            row.sort_unstable_by_key(|&j| state.id[j as usize]);
            // The partners that touch are marked.
            let [xi, yi] = state.position(i);
            for j in row.iter_mut() {
                let [xj, yj] = state.position(*j as usize);
                let rs = state.radius[i] + state.radius[*j as usize];
                *j |= u32::from((xi - xj) * (xi - xj) + (yi - yj) * (yi - yj) < rs * rs) * TOUCH;
            }
        }
        let total: usize = want.iter().map(Vec::len).sum();
        assert!(total > 4 * n, "{total} entries");
        let marked = want.iter().flatten().filter(|&&j| j & TOUCH != 0).count();
        assert!(marked > 0 && marked < total, "{marked} of {total} touch");
        // The grid of the build, with the disks of the cells in storage order (after its re-sort).
        let rmax = state.radius.iter().copied().fold(0.0, f64::max);
        let nc = ((2.0 * state.r_out / (2.0 * rmax + 0.3)).floor() as usize).clamp(1, ((4 * n) as f64).sqrt() as usize + 2);
        let grid = Grid {
            nc,
            half_box: state.r_out,
            inv_cell: nc as f64 / (2.0 * state.r_out),
            skin: 0.3,
            sort8: false,
            simd: false,
        };
        let mut cells = vec![0u32; nc * nc + 1];
        for i in 0..n {
            let [x, y] = state.position(i);
            cells[grid.cell_of(x, y) + 1] += 1;
        }
        for c in 0..nc * nc {
            cells[c + 1] += cells[c];
        }
        let mut fill = cells.clone();
        let mut items = vec![0u32; n];
        for i in 0..n {
            let [x, y] = state.position(i);
            let c = grid.cell_of(x, y);
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        // Candidates tested one by one and rows sorted by comparisons, and (where the CPU has
        // AVX-512) candidates tested 8 at a time and rows of up to 8 sorted by the network.
        #[cfg(target_arch = "x86_64")]
        let vectors: &[(bool, bool)] = if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") {
            &[(false, false), (true, false), (false, true), (true, true)]
        } else {
            &[(false, false)]
        };
        #[cfg(not(target_arch = "x86_64"))]
        let vectors: &[(bool, bool)] = &[(false, false)];
        for (&(sort8, simd), room) in vectors.iter().flat_map(|s| [(s, total + 100), (s, total)]) {
            let grid = Grid { sort8, simd, ..grid };
            let (mut lens, mut out) = (vec![0u32; n], vec![u32::MAX; room]);
            assert_eq!(search_rows(state, &grid, &cells, &items, 0, &mut lens, &mut out), Some(total));
            let mut at = 0;
            for (i, row) in want.iter().enumerate() {
                assert_eq!(lens[i] as usize, row.len(), "row {i}");
                assert_eq!(&out[at..at + row.len()], &row[..], "row {i}");
                at += row.len();
            }
        }
        for &(sort8, simd) in vectors {
            let grid = Grid { sort8, simd, ..grid };
            let (mut lens, mut out) = (vec![0u32; n], vec![0u32; total - 1]);
            assert_eq!(search_rows(state, &grid, &cells, &items, 0, &mut lens, &mut out), None);
        }
    }

    /// The rows searched on two threads are the serial ones, also when a build needs far more
    /// entries than the last (the halves' estimate overflows and the search falls back).
    #[test]
    fn two_thread_search_gives_the_serial_list() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let sparse = disks(3000, 60.0, 3);
            let mut dense = sparse.clone();
            for i in 0..dense.len() {
                // Pulled towards the middle of the annulus: about three times the partners.
                let [x, y] = dense.position(i);
                dense.set_position(i, [x * 0.6, y * 0.6]);
            }
            dense.r_out = 36.0;
            dense.r_in = 1.2;
            // Masses by area, so that each pair keeps its own effective mass.
            let by_area = |s: &State| {
                let mass = s.radius.iter().map(|r| r * r).collect();
                State::at_rest(s.xs().collect(), s.ys().collect(), s.radius.clone(), mass, s.r_in, s.r_out).unwrap()
            };
            let (heavy, uniform) = (by_area(&dense), sparse.uniform_mass().is_some());
            assert!(uniform && heavy.uniform_mass().is_none());
            // Unsorted (most pairs cross the halves) and sorted into cells (few do).
            for (state, sort) in [(&sparse, 0), (&heavy, 0), (&sparse, 1), (&heavy, 1)] {
                let (mut a, mut b) = (state.clone(), state.clone());
                let (mut serial, mut parallel) = (NeighborList::default(), NeighborList::default());
                serial.build(&mut a, 0.3, sort, false);
                parallel.build(&mut b, 0.3, sort, true);
                assert!(parallel.incidence.len() > 3000);
                assert!(!parallel.cross.is_empty());
                assert!(parallel.class_table.is_some() && !parallel.outer.is_empty());
                assert_eq!(lists(&serial), lists(&parallel));
                assert_eq!(a.id, b.id);
            }
            // One list, sparse then dense: the estimate from the sparse build is too small.
            let (mut a, mut b) = (sparse.clone(), dense.clone());
            let mut reused = NeighborList::default();
            reused.build(&mut a, 0.3, 0, true);
            let before = reused.incidence.len();
            reused.build(&mut b, 0.3, 0, true);
            assert!(reused.incidence.len() > 2 * before, "{before} -> {}", reused.incidence.len());
            let mut fresh = NeighborList::default();
            let mut c = dense.clone();
            fresh.build(&mut c, 0.3, 0, false);
            assert_eq!(lists(&fresh), lists(&reused));
        });
    }
}
