//! The fused force pass over one slab of blocks: pair forces computed into a window just
//! before the block sums them, the wall forces added, and the disks advanced as soon as their
//! forces are complete; and the layout of the slabs.

use super::advance::Advance;
use super::window::ring_pairs;
use crate::contact::Coefficients;
use crate::kernel::{Kernel, PairInputs, PairMass, RadiusClasses, pair_forces};
use crate::neighbor::{BLOCK, NeighborList, wall_candidate};
use crate::pass::PairSums;
use crate::state::PosVel;

/// The wall forces a force pass adds, candidate by candidate in storage order.
#[derive(Clone, Copy)]
pub(crate) struct WallAdds<'a> {
    /// `NeighborList::walls_by_index`: indices into `inner` followed by `outer`.
    pub(crate) order: &'a [u32],
    pub(crate) inner: &'a [u32],
    pub(crate) outer: &'a [u32],
    /// Per candidate (the same indices): its wall force, `None` apart.
    pub(crate) f: &'a [Option<[f64; 2]>],
}

impl WallAdds<'_> {
    /// Adds to `bx`, `by` (the forces of the disks `first_disk..first_disk + bx.len()`) the
    /// wall forces of their candidates from the cursor `wc` on, inner wall first, as adding
    /// them after all pairs; `force(c, i)` gives candidate `c`'s force on disk `i`.
    #[inline(always)]
    pub(crate) fn add_block(&self, wc: &mut usize, first_disk: usize, bx: &mut [f64], by: &mut [f64], mut force: impl FnMut(u32, usize) -> Option<[f64; 2]>) {
        let last_disk = first_disk + bx.len();
        while let Some(&c) = self.order.get(*wc) {
            let i = wall_candidate(self.inner, self.outer, c) as usize;
            if i >= last_disk {
                break;
            }
            if let Some([wx, wy]) = force(c, i) {
                bx[i - first_disk] += wx;
                by[i - first_disk] += wy;
            }
            *wc += 1;
        }
    }
}

/// How many slabs of whole blocks a force pass runs (one per thread when `parallel`), and
/// their size in disks.
pub(crate) fn slab_layout(nl: &NeighborList, parallel: bool) -> (usize, usize) {
    let blocks = nl.blocks.len();
    let slabs = if parallel { rayon::current_num_threads().clamp(1, blocks.max(1)) } else { 1 };
    (slabs, blocks.div_ceil(slabs).max(1) * BLOCK)
}

/// The disks a fused pass on `slabs` slabs advances after them, because another slab's pairs
/// read them ([`kick_range`]): nonempty ranges of storage indices.
pub(crate) fn deferred_ranges(nl: &NeighborList, n: usize, slabs: usize, slab_disks: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    (0..slabs)
        .flat_map(move |s| {
            let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
            let kick = kick_range(nl, n, slab_disks, slabs, s);
            [slab.start..kick.start, kick.end..slab.end]
        })
        .filter(|r| r.start < r.end)
}

/// The incidence rows of the pair sums (the window of forces given per slab).
pub(crate) fn sums_of(nl: &NeighborList) -> PairSums<'_> {
    PairSums {
        off: &nl.offsets,
        inc: nl.entries(),
        pf: &[],
    }
}

/// The wall forces `f` of the list's candidates, as a force pass adds them.
pub(crate) fn wall_adds<'a>(nl: &'a NeighborList, f: &'a [Option<[f64; 2]>]) -> WallAdds<'a> {
    WallAdds {
        order: &nl.walls_by_index,
        inner: &nl.inner,
        outer: &nl.outer,
        f,
    }
}

/// What the pair kernels read: the records behind `rec`, the radii and the list's pairs.
pub(crate) fn pair_inputs<'a>(rec: *mut PosVel, radius: &'a [f64], nl: &'a NeighborList, c: Coefficients) -> PairInputs<'a> {
    PairInputs {
        rec,
        radius,
        pa: &nl.pair_a,
        pb: &nl.pair_b,
        mass: match nl.uniform_meff {
            Some(m) => PairMass::Uniform(m),
            None => PairMass::PerPair(&nl.pair_meff),
        },
        c,
        classes: nl.class_table.map(|table| RadiusClasses { pair: &nl.pair_class, table }),
    }
}

/// The disks of slab `s` (of `slabs`, `slab_disks` each) that no other slab's pairs read, so
/// that it may advance them during the pass: the slab without the disks up to the largest
/// index the earlier slabs' pairs read ([`NeighborList::chunk_reach`]), and without those from
/// the smallest storage index that the later slabs' pairs read ([`NeighborList::chunk_floor`]). The
/// padding pairs read the last disk, so with more than one slab it is left to the end too.
pub(crate) fn kick_range(nl: &NeighborList, n: usize, slab_disks: usize, slabs: usize, s: usize) -> std::ops::Range<usize> {
    let slab = (s * slab_disks).min(n)..((s + 1) * slab_disks).min(n);
    if slabs == 1 {
        return slab;
    }
    let mut start = slab.start;
    let before = &nl.blocks[..slab.start / BLOCK];
    if let Some(hi) = before.iter().filter(|b| b[1] > b[0]).map(|b| b[1] as usize).max() {
        let chunk = (hi.div_ceil(BLOCK) - 1).min(nl.chunk_reach.len() - 1);
        start = start.max(nl.chunk_reach[chunk] as usize + 1);
    }
    let mut end = slab.end.min(n - 1);
    let after = &nl.blocks[slab.end.div_ceil(BLOCK).min(nl.blocks.len())..];
    if let Some(lo) = after.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min() {
        // The later slab reads the pairs from the chunk of `lo` on.
        if let Some(&floor) = nl.chunk_floor.get(lo / BLOCK) {
            end = end.min(floor as usize);
        }
    }
    start.min(slab.end)..end.max(start.min(slab.end))
}

/// Pair forces and their sums for the disks `first..first + fx.len()` (whole blocks from a
/// block boundary): each block's pairs are computed in [`BLOCK`]-sized chunks just before the
/// block needs them, into `ring` (a window of the pair forces, [`NeighborList::window`]), and
/// the block's sums read them there; then the block's wall forces are added, and with
/// `advance` its disks in the given range are advanced (until a coincident pair is found).
/// The forces go to `fx`, `fy` except those of the disks advanced here.
/// The forces and the order of every sum are those of computing all pairs first: a pair's
/// force does not depend on where it is stored. With `ENERGY` (one slab, from disk 0) the
/// energies are summed in pair order into `energy`, and every chunk a block needs is computed exactly
/// once. Returns whether a touching pair has coincident centres, and the advanced disks'
/// largest squared drift as bits.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fused_slab<const DAMPED: bool, const ENERGY: bool>(
    kernel: Kernel,
    inputs: &PairInputs<'_>,
    sums: PairSums<'_>,
    nl: &NeighborList,
    first: usize,
    fx: &mut [f64],
    fy: &mut [f64],
    ring: &mut [[f64; 2]],
    (energy, eng): (&mut f64, &mut [f64]),
    walls: WallAdds<'_>,
    advance: Option<(&Advance<'_>, std::ops::Range<usize>)>,
) -> (bool, u64) {
    let blocks = &nl.blocks[..];
    let np = inputs.pa.len();
    // Pairs in the window (two slots each).
    let r = ring_pairs(ring);
    debug_assert!(!ENERGY || eng.len() == r);
    let mut ec = [0.0f64; BLOCK];
    let mut bad = false;
    let mut compute = |end: &mut usize, ring: &mut [[f64; 2]], eng: &mut [f64], bad: &mut bool| {
        let len = BLOCK.min(np - *end);
        let slot = 2 * (*end % r);
        let out = &mut ring[slot..slot + 2 * len];
        if ENERGY {
            let ec = &mut ec[..len];
            *bad |= pair_forces::<DAMPED, true>(kernel, inputs, *end, out, ec);
            eng[*end % r..*end % r + len].copy_from_slice(ec);
        } else {
            *bad |= pair_forces::<DAMPED, false>(kernel, inputs, *end, out, &mut []);
        }
        *end += len;
    };
    // The slab's first pair: the smallest that any of its blocks needs.
    let mine = &blocks[first / BLOCK..(first + fx.len()).div_ceil(BLOCK)];
    let mut end = mine.iter().filter(|b| b[1] > b[0]).map(|b| b[0] as usize).min().unwrap_or(0) / BLOCK * BLOCK;
    let mut wc = walls.order.partition_point(|&c| (wall_candidate(walls.inner, walls.outer, c) as usize) < first);
    let mut worst = 0u64;
    // A block's forces are summed here; with `advance` only the disks advanced after the pass
    // go to `fx`, `fy` (the others' forces are not needed after their advance, so the force
    // arrays are not streamed through memory every step).
    let (mut bx, mut by) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
    for (b, (fxb, fyb)) in fx.chunks_mut(BLOCK).zip(fy.chunks_mut(BLOCK)).enumerate() {
        let first_disk = first + b * BLOCK;
        let len = fxb.len();
        let last_disk = first_disk + len;
        let (bx, by) = (&mut bx[..len], &mut by[..len]);
        let [lo, hi] = blocks[first_disk / BLOCK];
        if hi > lo {
            while end < hi as usize {
                compute(&mut end, ring, eng, &mut bad);
            }
        }
        if ENERGY {
            // The block's own pairs are computed (its rows name them all): their energies in
            // row order, the order of summing all pairs in their numbering without the split.
            nl.row_order(first_disk / BLOCK, r, |k| *energy += eng[k]);
        }
        crate::pass::pair_sums(kernel, PairSums { pf: ring, ..sums }, first_disk, bx, by);
        // The block's wall forces, inner wall first: as adding them after all pairs.
        walls.add_block(&mut wc, first_disk, bx, by, |c, _| walls.f[c as usize]);
        // The disks advanced now: `first_disk + kept`.
        let mut kept = 0..0;
        if let Some((adv, kick)) = &advance {
            let (lo, hi) = (first_disk.max(kick.start), last_disk.min(kick.end));
            if lo < hi && !bad {
                kept = lo - first_disk..hi - first_disk;
                // SAFETY: these records are this slab's and no pair reads them any more (see
                // `Simulation::evaluate_contacts`); no other reference to them is alive.
                worst = worst.max(unsafe { adv.advance(lo..hi, &mut bx[kept.clone()], &mut by[kept.clone()]) });
            }
        }
        for r in [0..kept.start, kept.end..len] {
            fxb[r.clone()].copy_from_slice(&bx[r.clone()]);
            fyb[r.clone()].copy_from_slice(&by[r]);
        }
    }
    debug_assert!(!ENERGY || first == 0);
    (bad, worst)
}
