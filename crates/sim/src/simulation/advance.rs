//! The integrator's per-disk pass as a force pass calls it: the kicks and drift of a chunk of
//! disks ([`crate::pass::kick_drift`]) and the records it writes.

use crate::kernel::Kernel;
use crate::pass::{DiskChunk, Step};
use crate::state::PosVel;

pub(crate) const CHUNK: usize = 256;

/// The largest squared drift and whether it is not finite, from its bits as the integrator
/// returns them ([`crate::pass::kick_drift`]).
pub(crate) fn drift(worst: u64) -> (f64, bool) {
    let worst = f64::from_bits(worst);
    (if worst.is_finite() { worst } else { 0.0 }, !worst.is_finite())
}

/// What the integrator's per-disk pass reads besides the disks' records and forces.
pub(crate) struct Kick<'a> {
    pub(crate) step: Step,
    pub(crate) kernel: Kernel,
    /// Per-disk masses, empty when all are equal.
    pub(crate) m: &'a [f64],
}

impl<'a> Kick<'a> {
    /// With the masses as the state stores them (one when all are equal).
    pub(crate) fn new(step: Step, kernel: Kernel, mass: &'a [f64]) -> Self {
        let m = if step.uniform_mass.is_some() { &[][..] } else { mass };
        Kick { step, kernel, m }
    }

    /// [`crate::pass::kick_drift`] on the disks `first..first + pv.len()`; returns the largest
    /// squared drift as bits.
    pub(crate) fn run<const FINISH: bool>(&self, pv: &mut [PosVel], fx: &mut [f64], fy: &mut [f64], first: usize) -> u64 {
        let m = if self.m.is_empty() { self.m } else { &self.m[first..first + pv.len()] };
        crate::pass::kick_drift::<FINISH>(self.kernel, DiskChunk { pv, fx, fy, m }, self.step)
    }
}

/// What a force pass needs to advance the disks once their forces are complete: the drag and
/// both half kicks and the drift ([`Kick::run`] with `FINISH`), on the records behind `pv`.
pub(crate) struct Advance<'a> {
    pub(crate) kick: Kick<'a>,
    /// The records of all disks (written only where no pair reads them at the same time).
    pub(crate) pv: *mut PosVel,
}

// SAFETY: `pv` is written only through disjoint slices, each by one thread, and never where a
// pair reads it at the same time (`Simulation::evaluate_contacts`); the rest is shared references.
unsafe impl Sync for Advance<'_> {}

impl Advance<'_> {
    /// Advances the disks `r`, whose forces are in `fx`, `fy`.
    ///
    /// # Safety
    /// No other reference to the records `r` is alive and no other thread reads them.
    pub(crate) unsafe fn advance(&self, r: std::ops::Range<usize>, fx: &mut [f64], fy: &mut [f64]) -> u64 {
        // SAFETY: as the caller guarantees; `r` is inside the records (it indexes fx, fy too).
        let pv = unsafe { std::slice::from_raw_parts_mut(self.pv.add(r.start), r.len()) };
        self.kick.run::<true>(pv, fx, fy, r.start)
    }
}
