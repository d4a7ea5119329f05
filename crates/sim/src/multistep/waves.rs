//! One step of a sweep going up or down the blocks ([`Wave`], [`DownWave`]) and what its
//! blocks read ([`SweepInputs`]): each block's pairs, sums, wall forces and advance, gated on
//! what the step before has advanced.

use super::settings::MAX_STEPS_PER_SWEEP;
use crate::kernel::{Kernel, PairInputs, pair_forces};
use crate::neighbor::{BLOCK, NeighborList, wall_candidate};
use crate::pass::PairSums;
use crate::simulation::advance::Advance;
use crate::simulation::slab::WallAdds;
use crate::simulation::window::{reserve_window, ring_pairs};
use crate::walls::WallSide;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// One step of a sweep (its window of pair forces is kept beside it): the next pair to
/// compute, the next wall candidate, the next block, and what it found.
#[derive(Clone, Copy, Default)]
pub(crate) struct Wave {
    pub(crate) end: usize,
    pub(crate) wc: usize,
    pub(crate) next: usize,
    /// The walls of this step (for every step of the sweep but the first, whose wall forces
    /// are computed before it).
    pub(crate) walls: Option<[WallSide; 2]>,
    pub(crate) worst: u64,
    /// A coincident touching pair or a crossed wall.
    pub(crate) failed: bool,
}

/// One step of a sweep's upper half on two threads, going down the blocks: the blocks from
/// `next` on are done, and the pairs from `end` (a chunk's start) on are computed.
#[derive(Clone, Copy, Default)]
pub(crate) struct DownWave {
    pub(crate) next: usize,
    pub(crate) end: usize,
    /// The first wall candidate of the blocks done ([`crate::simulation::slab::WallAdds::order`]).
    pub(crate) wc: usize,
    /// As [`Wave::walls`].
    pub(crate) walls: Option<[WallSide; 2]>,
    pub(crate) worst: u64,
    pub(crate) failed: bool,
}

/// What a sweep's blocks read.
pub(crate) struct SweepInputs<'a> {
    pub(crate) kernel: Kernel,
    pub(crate) pairs: PairInputs<'a>,
    pub(crate) sums: PairSums<'a>,
    pub(crate) nl: &'a NeighborList,
    pub(crate) n: usize,
    pub(crate) walls: WallAdds<'a>,
    pub(crate) adv: Advance<'a>,
}

/// One more wait of a thread for another (`idle` of them in a row): a spin, or from the
/// 4096th on, the core handed to the system.
pub(crate) fn back_off(idle: &mut u32) {
    *idle += 1;
    if *idle < 1 << 12 {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

impl SweepInputs<'_> {
    /// The largest storage index (plus one) that `w`'s next block reads: its disks, and the
    /// partners of every pair computed up to the end of its own.
    pub(crate) fn reach(&self, w: &Wave) -> usize {
        let b = w.next;
        let last = ((b + 1) * BLOCK).min(self.n);
        let [lo, hi] = self.nl.blocks[b];
        let upto = if hi > lo { (hi as usize).max(w.end) } else { w.end };
        let reach = &self.nl.chunk_reach;
        if upto.div_ceil(BLOCK) * BLOCK > self.nl.pairs {
            // The chunks computed by then include the padding pairs, which read the last disk.
            return self.n;
        }
        let r = if upto == 0 || reach.is_empty() {
            0
        } else {
            reach[((upto - 1) / BLOCK).min(reach.len() - 1)] as usize + 1
        };
        r.max(last)
    }

    /// Runs the steps `waves` (with their windows `rings`) over every block, each step's next
    /// block as soon as the step before has advanced what it reads: the step before the first
    /// is another thread's, whose progress (blocks done) is `after`; this group's last step
    /// publishes its progress in `publish`. A step that fails sets `abort`, which stops all.
    pub(crate) fn run_group(
        &self,
        waves: &mut [Wave],
        rings: &mut [Vec<[f64; 2]>],
        after: Option<&AtomicUsize>,
        publish: Option<&AtomicUsize>,
        abort: &AtomicBool,
    ) {
        let blocks = self.n.div_ceil(BLOCK);
        let m = waves.len();
        let mut idle = 0u32;
        while waves[m - 1].next < blocks {
            if abort.load(Ordering::Relaxed) {
                break;
            }
            let mut moved = false;
            for j in 0..m {
                if waves[j].next >= blocks {
                    continue;
                }
                let ahead = if j > 0 {
                    Some(waves[j - 1].next)
                } else {
                    after.map(|p| p.load(Ordering::Acquire))
                };
                if let Some(ahead) = ahead
                    && ahead < blocks
                    && self.reach(&waves[j]) > (ahead * BLOCK).min(self.n)
                {
                    continue;
                }
                self.block(&mut waves[j], &mut rings[j]);
                moved = true;
                if waves[j].failed {
                    abort.store(true, Ordering::Relaxed);
                    break;
                }
                if j == m - 1
                    && let Some(p) = publish
                {
                    // (Release: the records this block advanced are visible to whoever sees it.)
                    p.store(waves[j].next, Ordering::Release);
                }
            }
            if moved {
                idle = 0;
            } else {
                // Waiting for the other thread's step.
                back_off(&mut idle);
            }
        }
        if let Some(p) = publish {
            // Done (or stopped): the other thread never waits past this.
            p.store(blocks, Ordering::Release);
        }
    }

    /// `w`'s next block: its pairs, sums, wall forces and advance, as [`crate::simulation::slab::fused_slab`] does it.
    pub(crate) fn block(&self, w: &mut Wave, ring: &mut [[f64; 2]]) {
        self.block_taking(w, ring, None);
    }

    /// [`Self::block`], but the chunks of pairs from `from.1` on are copied from `from.0`
    /// (their slots from pair `from.1` on, where a step going down the blocks computed them)
    /// instead of computed.
    #[inline(always)]
    pub(crate) fn block_taking(&self, w: &mut Wave, ring: &mut [[f64; 2]], from: Option<(&[[f64; 2]], usize)>) {
        let np = self.pairs.pa.len();
        let r = ring_pairs(ring);
        let b = w.next;
        w.next += 1;
        let [lo, hi] = self.nl.blocks[b];
        if hi > lo {
            while w.end < hi as usize {
                let l = BLOCK.min(np - w.end);
                let slot = 2 * (w.end % r);
                match from {
                    Some((src, start)) if w.end >= start => {
                        // (A copy too short cannot be, by `NeighborList::window_fits_down`; it
                        // would fail the sweep, which the run then undoes.)
                        let at = 2 * (w.end - start);
                        match src.get(at..at + 2 * l) {
                            Some(src) => ring[slot..slot + 2 * l].copy_from_slice(src),
                            None => w.failed = true,
                        }
                    }
                    _ => w.failed |= pair_forces::<true, false>(self.kernel, &self.pairs, w.end, &mut ring[slot..slot + 2 * l], &mut []),
                }
                w.end += l;
            }
        }
        self.sum_and_advance(b, ring, &mut w.wc, w.walls, &mut w.failed, &mut w.worst);
    }

    /// The smallest storage index that a step going down, `w`, reads at its next block
    /// (`w.next - 1`): its disks, and the partners of the pairs it computes there.
    pub(crate) fn floor_read(&self, w: &DownWave) -> usize {
        let b = w.next - 1;
        let first = b * BLOCK;
        let floor = self.nl.block_floor[b];
        let start = if floor == u32::MAX { w.end } else { floor as usize / BLOCK * BLOCK };
        if start < w.end {
            (self.nl.chunk_floor[start / BLOCK] as usize).min(first)
        } else {
            first
        }
    }

    /// `w`'s next block going down (`w.next - 1`): the chunks of pairs down to the block's
    /// floor ([`NeighborList::block_floor`]: every pair of its rows is then computed), its
    /// sums, wall forces and advance.
    pub(crate) fn block_down(&self, w: &mut DownWave, ring: &mut [[f64; 2]]) {
        let np = self.pairs.pa.len();
        let r = ring_pairs(ring);
        let b = w.next - 1;
        w.next = b;
        let floor = self.nl.block_floor[b];
        if floor != u32::MAX {
            let start = floor as usize / BLOCK * BLOCK;
            while w.end > start {
                let c = w.end - BLOCK;
                let l = BLOCK.min(np - c);
                let slot = 2 * (c % r);
                w.failed |= pair_forces::<true, false>(self.kernel, &self.pairs, c, &mut ring[slot..slot + 2 * l], &mut []);
                w.end = c;
            }
        }
        // (The wall candidates' cursor moves down to the block's first candidate.)
        let walls = &self.walls;
        while w.wc > 0 && wall_candidate(walls.inner, walls.outer, walls.order[w.wc - 1]) as usize >= b * BLOCK {
            w.wc -= 1;
        }
        let mut wc = w.wc;
        self.sum_and_advance(b, ring, &mut wc, w.walls, &mut w.failed, &mut w.worst);
    }

    /// Block `b`'s pair sums (from the window `ring`), wall forces (its candidates from the
    /// cursor `wc` on; the precomputed ones when `sides` is `None`, the sweep's first step)
    /// and advance; a crossed wall sets `failed`, and then nothing is advanced.
    #[inline(always)]
    pub(crate) fn sum_and_advance(&self, b: usize, ring: &[[f64; 2]], wc: &mut usize, sides: Option<[WallSide; 2]>, failed: &mut bool, worst: &mut u64) {
        let first_disk = b * BLOCK;
        let last_disk = (first_disk + BLOCK).min(self.n);
        let len = last_disk - first_disk;
        let (mut bx, mut by) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        let (bx, by) = (&mut bx[..len], &mut by[..len]);
        crate::pass::pair_sums(self.kernel, PairSums { pf: ring, ..self.sums }, first_disk, bx, by);
        let walls = self.walls;
        walls.add_block(wc, first_disk, bx, by, |c, i| match &sides {
            None => walls.f[c as usize],
            Some(sides) => {
                let side = &sides[usize::from(c as usize >= walls.inner.len())];
                let kick = &self.adv.kick;
                let m = kick.step.uniform_mass.unwrap_or_else(|| kick.m[i]);
                // SAFETY: `i` is a disk of the state; its record is not being written.
                let rec = unsafe { (*self.adv.pv.add(i)).0 };
                match side.contact::<true>(rec, self.pairs.radius[i], m, &self.pairs.c) {
                    Ok(c) => c.map(|c| c.f),
                    Err(_) => {
                        *failed = true;
                        None
                    }
                }
            }
        });
        if !*failed {
            // SAFETY: no pair of this or a later step still to be computed reads these
            // records at their current step (the waves' gating in `Simulation::sweep`).
            *worst = (*worst).max(unsafe { self.adv.advance(first_disk..last_disk, bx, by) });
        }
    }

    /// The steps `waves` of a split sweep's lower half: up the blocks below `h`, each step's
    /// next block as soon as the step before has advanced what it reads, and each stopping
    /// where it would read what the step before did not advance (the first: block `h` on).
    pub(crate) fn run_lower(&self, waves: &mut [Wave], rings: &mut [Vec<[f64; 2]>], h: usize, abort: &AtomicBool) {
        let m = waves.len();
        let mut done = [false; MAX_STEPS_PER_SWEEP];
        while !done[m - 1] && !abort.load(Ordering::Relaxed) {
            for j in 0..m {
                if done[j] {
                    continue;
                }
                let (ahead, before_done) = if j == 0 { (h, true) } else { (waves[j - 1].next, done[j - 1]) };
                if waves[j].next < ahead && self.reach(&waves[j]) <= ahead * BLOCK {
                    self.block(&mut waves[j], &mut rings[j]);
                    if waves[j].failed {
                        abort.store(true, Ordering::Relaxed);
                        return;
                    }
                } else if before_done {
                    done[j] = true;
                }
            }
        }
    }

    /// The steps `waves` of a split sweep's upper half: down the blocks from the last, as
    /// [`Self::run_lower`] goes up. The first step reads nothing below the block `limit()`
    /// gives, which may move down until it says it is final; it stops only there.
    pub(crate) fn run_upper(&self, waves: &mut [DownWave], rings: &mut [Vec<[f64; 2]>], limit: impl Fn() -> (usize, bool), abort: &AtomicBool) -> f64 {
        let m = waves.len();
        let mut done = [false; MAX_STEPS_PER_SWEEP];
        let mut idle = 0u32;
        let (mut waited, mut since) = (0.0, None::<std::time::Instant>);
        while !done[m - 1] && !abort.load(Ordering::Relaxed) {
            let mut moved = false;
            for j in 0..m {
                if done[j] {
                    continue;
                }
                let (ahead, before_done) = if j == 0 { limit() } else { (waves[j - 1].next, done[j - 1]) };
                if waves[j].next > ahead && self.floor_read(&waves[j]) >= ahead * BLOCK {
                    self.block_down(&mut waves[j], &mut rings[j]);
                    moved = true;
                    if waves[j].failed {
                        abort.store(true, Ordering::Relaxed);
                        return waited;
                    }
                } else if before_done {
                    done[j] = true;
                    moved = true;
                }
            }
            if moved {
                idle = 0;
                if let Some(t) = since.take() {
                    waited += t.elapsed().as_secs_f64();
                }
            } else {
                // Waiting for the other half's gap to be filled.
                since.get_or_insert_with(std::time::Instant::now);
                back_off(&mut idle);
            }
        }
        if let Some(t) = since {
            waited += t.elapsed().as_secs_f64();
        }
        waited
    }

    /// Completes a split sweep's steps between where its halves stopped: step by step (each
    /// complete before the next), up the blocks from where the lower half's step `up[j]`
    /// stopped to where the upper half's `down[j]` did. The pairs below come from the lower
    /// half's windows `rings` (the step goes on in them), those the upper half computed from
    /// `copies[j]` (its window's slots from pair `down[j].end` on); the rest, between the two,
    /// join only disks of the gap.
    pub(crate) fn fill(&self, up: &mut [Wave], rings: &mut [Vec<[f64; 2]>], down: &[DownWave], copies: &[Vec<[f64; 2]>]) {
        for ((w, ring), (d, copy)) in up.iter_mut().zip(rings.iter_mut()).zip(down.iter().zip(copies)) {
            debug_assert!(w.next <= d.next && w.end <= d.end);
            while w.next < d.next && !w.failed {
                self.block_taking(w, ring, Some((copy, d.end)));
            }
        }
    }

    /// Copies from the window `ring` of the upper half's step `d` what the gap below it will
    /// read ([`Self::fill`]): the slots of the pairs from `d.end` to the highest that a block
    /// below `d.next` refers to.
    pub(crate) fn copy_for_fill(&self, d: &DownWave, ring: &[[f64; 2]], copy: &mut Vec<[f64; 2]>) {
        copy.clear();
        if d.next == 0 || d.next * BLOCK >= self.n {
            return;
        }
        let r = ring_pairs(ring);
        let np = self.pairs.pa.len();
        let need = (self.nl.block_top[d.next - 1] as usize).min(np).min(d.end + r);
        // (The copies are held between sweeps, and grow as the windows do.)
        reserve_window(copy, 2 * need.saturating_sub(d.end));
        let mut c = d.end;
        while c < need {
            let l = BLOCK.min(np - c);
            let slot = 2 * (c % r);
            copy.extend_from_slice(&ring[slot..slot + 2 * l]);
            c += l;
        }
    }
}
