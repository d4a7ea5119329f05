//! A sweep on two threads split in halves of the blocks, one thread up the lower half, the
//! other down the upper half, and the gap between them filled.

use super::settings::{MAX_MIDDLE_SHIFT, MAX_STEPS_PER_SWEEP, MAX_SWEEP_STEPS};
use super::waves::{DownWave, SweepInputs, Wave, back_off};
use crate::neighbor::{BLOCK, NeighborList};
use crate::walls::WallSide;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A sweep on two threads split in halves of the blocks, in passes of a few steps: the
/// calling thread takes the lower half up the blocks, another the upper half down, neither
/// reading what the other writes; then the calling thread fills in the gap that both leave
/// around the middle (its disks were the halves' partners at the step before), while the
/// other goes on with the next pass's upper half, down to where the gap starts until it is
/// filled. The calling thread moves the middle between passes so that the halves take as
/// long, its own with the fill.
pub(crate) struct Halves<'w> {
    /// The lower half's steps, `steps` in passes of `per_pass`.
    pub(crate) waves: Mutex<&'w mut [Wave]>,
    pub(crate) steps: usize,
    pub(crate) per_pass: usize,
    pub(crate) passes: usize,
    /// The upper half's side: its windows, and of its last pass its steps where they
    /// stopped and its time, and the copies of its windows that the fill reads. (One of
    /// each: the upper half's next pass ends only after the fill of this one.)
    pub(crate) upper: Mutex<&'w mut [Vec<[f64; 2]>]>,
    pub(crate) result: Mutex<UpperPass>,
    pub(crate) copies: Mutex<&'w mut [Vec<[f64; 2]>]>,
    /// Each step's walls (as [`Wave::walls`]).
    pub(crate) walls: [Option<[WallSide; 2]>; MAX_SWEEP_STEPS],
    /// Passes the upper half has done (its results published), and passes filled.
    pub(crate) upper_done: AtomicUsize,
    pub(crate) filled: AtomicUsize,
    /// The middle block of each pass (set before the pass before is marked filled).
    pub(crate) middle: [AtomicUsize; MAX_SWEEP_STEPS],
    /// Whether the upper half runs on the other thread (claimed by it on starting) or here
    /// (claimed here, when it had not started by the time its first pass was wanted).
    pub(crate) claimed: AtomicBool,
    /// The middle block of the passes after the first, and how many blocks above it the
    /// first pass's is (as the last sweep left them).
    pub(crate) base: usize,
    pub(crate) lead: isize,
    pub(crate) blocks: usize,
    /// Whether the middle, instead of balancing the halves, goes by turns from where it was
    /// first to the most above it and back (tests).
    pub(crate) fixed: bool,
}

/// The middle block at which every split sweep is split, when fixed (tests).
pub(crate) fn fixed_middle(nl: &NeighborList) -> Option<usize> {
    #[cfg(test)]
    return nl.split_middle;
    #[cfg(not(test))]
    {
        let _ = nl;
        None
    }
}

/// What the upper half of one pass of a split sweep left.
#[derive(Clone, Copy)]
pub(crate) struct UpperPass {
    pub(crate) waves: [DownWave; MAX_STEPS_PER_SWEEP],
    /// Its time, without the waits for the fill \[s\], and when it ended.
    pub(crate) busy: f64,
    pub(crate) ended: Option<std::time::Instant>,
}

impl<'w> Halves<'w> {
    /// The `waves` in passes of `per_pass` steps over `blocks` blocks, the upper half with the
    /// windows `upper` (at least `per_pass`) and `copies` (grown to `per_pass`), the middle
    /// at `base` but in the first pass `lead` blocks above it.
    pub(crate) fn new(
        waves: &'w mut [Wave],
        per_pass: usize,
        upper: &'w mut [Vec<[f64; 2]>],
        copies: &'w mut Vec<Vec<[f64; 2]>>,
        (base, lead): (usize, isize),
        blocks: usize,
        fixed: bool,
    ) -> Self {
        let mut walls = [None; MAX_SWEEP_STEPS];
        for (w, wave) in walls.iter_mut().zip(waves.iter()) {
            *w = wave.walls;
        }
        let passes = waves.len().div_ceil(per_pass);
        if copies.len() < per_pass {
            copies.resize_with(per_pass, Vec::new);
        }
        let none = UpperPass {
            waves: [DownWave::default(); MAX_STEPS_PER_SWEEP],
            busy: 0.0,
            ended: None,
        };
        let halves = Halves {
            steps: waves.len(),
            waves: Mutex::new(waves),
            per_pass,
            passes,
            upper: Mutex::new(&mut upper[..per_pass]),
            result: Mutex::new(none),
            copies: Mutex::new(&mut copies[..per_pass]),
            walls,
            upper_done: AtomicUsize::new(0),
            filled: AtomicUsize::new(0),
            middle: std::array::from_fn(|_| AtomicUsize::new(0)),
            claimed: AtomicBool::new(false),
            base,
            lead,
            blocks,
            fixed,
        };
        halves.middle[0].store(base.saturating_add_signed(lead).clamp(blocks / 8, blocks - blocks / 8), Ordering::Relaxed);
        halves
    }

    /// The steps of pass `p`.
    pub(crate) fn steps(&self, p: usize) -> std::ops::Range<usize> {
        p * self.per_pass..((p + 1) * self.per_pass).min(self.steps)
    }

    /// The upper half of pass `p`, from the last block down, then its results and copies.
    pub(crate) fn upper_pass(&self, inputs: &SweepInputs, p: usize, abort: &AtomicBool) {
        let t0 = std::time::Instant::now();
        let top = inputs.pairs.pa.len().div_ceil(BLOCK) * BLOCK;
        let steps = self.steps(p);
        let mut down = [DownWave {
            next: self.blocks,
            end: top,
            wc: inputs.walls.order.len(),
            ..DownWave::default()
        }; MAX_STEPS_PER_SWEEP];
        for (d, w) in down.iter_mut().zip(&self.walls[steps.clone()]) {
            d.walls = *w;
        }
        let down = &mut down[..steps.len()];
        // Before the pass before is filled, the first step goes no lower than where that
        // pass's last step of this half stopped (what lies below is the gap), nor than this
        // pass's middle may be (it is set with the fill).
        let floor = if p == 0 {
            0
        } else {
            let r = self.result.lock().unwrap_or_else(|e| e.into_inner());
            let stopped = r.waves[..self.steps(p - 1).len()].iter().map(|d| d.next).max().unwrap_or(0);
            stopped.max(self.middle[p - 1].load(Ordering::Relaxed) + MAX_MIDDLE_SHIFT)
        };
        let mut rings = self.upper.lock().unwrap_or_else(|e| e.into_inner());
        let limit = || {
            if self.filled.load(Ordering::Acquire) >= p {
                (self.middle[p].load(Ordering::Relaxed), true)
            } else {
                (floor, false)
            }
        };
        let waited = inputs.run_upper(down, &mut rings, limit, abort);
        {
            let mut copies = self.copies.lock().unwrap_or_else(|e| e.into_inner());
            for ((d, ring), copy) in down.iter().zip(rings.iter()).zip(copies.iter_mut()) {
                inputs.copy_for_fill(d, ring, copy);
            }
        }
        let mut r = self.result.lock().unwrap_or_else(|e| e.into_inner());
        r.waves[..down.len()].copy_from_slice(down);
        r.busy = t0.elapsed().as_secs_f64() - waited;
        r.ended = Some(std::time::Instant::now());
        drop(r);
        // (Release: the records this pass advanced are visible to whoever sees it.)
        self.upper_done.store(p + 1, Ordering::Release);
    }

    /// Runs the passes with the lower half's windows `rings`; with `late`, the other thread
    /// starts only after this one is done (tests). Returns the middle and the first pass's
    /// offset for the next sweep.
    pub(crate) fn run(&self, inputs: &SweepInputs, rings: &mut [Vec<[f64; 2]>], abort: &AtomicBool, late: bool) -> (usize, isize) {
        let blocks = self.blocks;
        let first_done = AtomicBool::new(false);
        let (mut base, mut lead) = (self.base, self.lead);
        rayon::join(
            || {
                let mut waves = self.waves.lock().unwrap_or_else(|e| e.into_inner());
                let mut here = false;
                for p in 0..self.passes {
                    let t0 = std::time::Instant::now();
                    let h = self.middle[p].load(Ordering::Relaxed);
                    let steps = self.steps(p);
                    inputs.run_lower(&mut waves[steps.clone()], rings, h, abort);
                    let lower = t0.elapsed().as_secs_f64();
                    let lower_ended = std::time::Instant::now();
                    // The upper half of this pass: done on the other thread, or here when
                    // that thread has not started (then every pass's is done here).
                    if !here && self.upper_done.load(Ordering::Acquire) <= p && !self.claimed.swap(true, Ordering::AcqRel) {
                        here = true;
                    }
                    if here && !abort.load(Ordering::Relaxed) {
                        self.upper_pass(inputs, p, abort);
                    }
                    let mut idle = 0u32;
                    while self.upper_done.load(Ordering::Acquire) <= p && !abort.load(Ordering::Relaxed) {
                        back_off(&mut idle);
                    }
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                    let t1 = std::time::Instant::now();
                    let (down, busy, ended) = {
                        let r = self.result.lock().unwrap_or_else(|e| e.into_inner());
                        (r.waves, r.busy, r.ended)
                    };
                    let down = &down[..steps.len()];
                    {
                        let copies = self.copies.lock().unwrap_or_else(|e| e.into_inner());
                        inputs.fill(&mut waves[steps.clone()], rings, down, &copies);
                    }
                    for (w, d) in waves[steps.clone()].iter_mut().zip(down) {
                        w.worst = w.worst.max(d.worst);
                        w.failed |= d.failed;
                        if w.failed {
                            abort.store(true, Ordering::Relaxed);
                        }
                    }
                    // The next middle: a block moves from the slower half's side per
                    // difference in time of about a block's steps on both. After the first
                    // pass the upper half starts each pass while this thread fills the gap of
                    // the one before, and those passes set the middle (`base`). The first,
                    // which the upper half starts with no such lead and later, has its own
                    // offset from it (`lead`), set by when the two halves ended.
                    let mine = lower + t1.elapsed().as_secs_f64();
                    // (Moving the middle by a block moves a block's steps from one half's time
                    // to the other's: about twice their time over the difference.)
                    let per_block = (2.0 * (mine + busy) / blocks as f64).max(1e-12);
                    let most = MAX_MIDDLE_SHIFT as isize;
                    if p == 0 {
                        if let (Some(ended), false) = (ended, here) {
                            let late = ended.saturating_duration_since(lower_ended).as_secs_f64() - lower_ended.saturating_duration_since(ended).as_secs_f64();
                            lead = (lead + (late / per_block).round() as isize).clamp(-most, (blocks / 8) as isize);
                        }
                    } else {
                        base = base
                            .saturating_add_signed(((busy - mine) / per_block).round() as isize)
                            .clamp(h.saturating_sub(MAX_MIDDLE_SHIFT), h + MAX_MIDDLE_SHIFT);
                    }
                    base = base.clamp(blocks / 4, blocks - blocks / 4);
                    let next = if self.fixed {
                        // (Up and back, the most it may move.)
                        if p % 2 == 0 {
                            h + MAX_MIDDLE_SHIFT
                        } else {
                            h.saturating_sub(MAX_MIDDLE_SHIFT)
                        }
                    } else {
                        base
                    };
                    debug_assert!(next <= h + MAX_MIDDLE_SHIFT);
                    if p + 1 < self.passes {
                        self.middle[p + 1].store(next, Ordering::Relaxed);
                    }
                    // (Release: the gap's records are visible to the upper half's next pass.)
                    self.filled.store(p + 1, Ordering::Release);
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                }
                first_done.store(true, Ordering::Release);
            },
            || {
                if late {
                    while !first_done.load(Ordering::Acquire) {
                        std::hint::spin_loop();
                    }
                }
                if self.claimed.swap(true, Ordering::AcqRel) {
                    return;
                }
                for p in 0..self.passes {
                    if abort.load(Ordering::Relaxed) {
                        break;
                    }
                    self.upper_pass(inputs, p, abort);
                }
            },
        );
        (base, lead)
    }
}
