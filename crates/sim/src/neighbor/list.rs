//! The neighbour list itself: the half list of pairs, the incidence rows, the blocks' pair
//! ranges, the wall candidates and the reference positions of the last build, and what the
//! simulator asks of it (rows, row order, memory, whether it must be rebuilt).

use crate::kernel::ClassTable;
use crate::state::State;

/// Disks per block of the pair sums, and pairs per chunk of the pair kernel.
pub(crate) const BLOCK: usize = 256;

/// Whether a pass over `n` disks runs on two threads: when `parallel`, the pool has two or
/// more and there are at least two blocks.
pub(super) fn on_two_threads(parallel: bool, n: usize) -> bool {
    parallel && n >= 2 * BLOCK && rayon::current_num_threads() > 1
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
    pub(super) disk_class: Vec<u8>,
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
    pub(super) incidence: Vec<u32>,
    /// Whether the incidence holds `u16` window slots instead of `u32` slots.
    pub(super) narrow: bool,
    /// Whether the narrow entries are in rows of [`PAD`]: row `i`'s first [`PAD`] entries at
    /// `8 i..`, past its end the slot [`Self::zero_slot`] (which holds `-0.0`, and `x + -0.0`
    /// is `x`), its entries past the [`PAD`]th in [`Self::overflow`]. The sums then run a
    /// fixed number of adds per row instead of a loop whose end the processor mispredicts.
    pub(super) padded: bool,
    /// The smallest window (pairs) whose entries are padded, when not [`PAD_MIN_WINDOW`].
    pub pad_min_window: Option<usize>,
    /// The entries of padded rows past their [`PAD`]th, row after row.
    pub(super) overflow: Vec<u16>,
    /// Per block of [`BLOCK`] rows: where its rows' entries in [`Self::overflow`] start.
    pub(super) overflow_start: Vec<u32>,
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
    /// window, fit in [`Self::window`] (`crate::multistep` splits a sweep in halves then).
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
    pub(super) touched: Vec<u64>,
    /// Scratch of a build on two threads: the pairs whose partner entry the first half left.
    pub(super) cross: Vec<u32>,
    /// Per chunk of [`BLOCK`] pairs: the smallest storage index read by the pairs of this chunk
    /// and every later one (padding excluded).
    pub chunk_floor: Vec<u32>,
    /// Per chunk of [`BLOCK`] pairs: the largest storage index read by the pairs of this chunk
    /// and every earlier one (padding excluded).
    pub chunk_reach: Vec<u32>,
    /// Positions and inner-wall radius at the last build.
    pub(super) x0: Vec<f64>,
    pub(super) y0: Vec<f64>,
    /// An upper bound on every disk's displacement from `(x0, y0)` \[length\]: the drifts'
    /// lengths summed since the build or the last time the displacements were computed.
    pub(super) moved: f64,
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
    pub(super) r_in0: f64,
    pub(super) skin: f64,
    pub(super) built: bool,
    pub(super) last_sort_step: Option<u64>,
    pub builds: u64,
    pub sorts: u64,
    /// Wall-clock time spent in builds, re-sorts included \[s\].
    pub build_seconds: f64,
    // Cell-grid scratch: cell `c` holds `items[cell_start[c + 1]..cell_start[c + 2]]`, where
    // `items` is the memory of `pair_a` while the list is built (it is rebuilt afterwards).
    pub(super) cell_start: Vec<u32>,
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

    pub fn is_built_for(&self, n: usize) -> bool {
        self.built && self.x0.len() == n
    }

    pub fn invalidate(&mut self) {
        self.built = false;
    }
}
