//! How a run advances several steps per sweep over the disks: its settings, its statistics and
//! the limits that size the sweeps' fixed arrays.

/// What the sweeps of several steps of a simulation did ([`Simulation::sweep_stats`](crate::Simulation::sweep_stats)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SweepStats {
    /// Sweeps of several steps taken.
    pub sweeps: u64,
    /// Steps they advanced (those of the sweeps undone not counted).
    pub steps: u64,
    /// Sweeps that crossed a list check and were undone (the run went back to its last build
    /// and on in single steps).
    pub restarts: u64,
    /// Lists built at a run's first step (of at least [`EARLY_BUILD_MIN_STEPS`]) so that its
    /// sweeps start there, when the list was not due for a rebuild.
    pub early_builds: u64,
    /// Passes of sweeps on two threads split in halves of the blocks, one per thread (the
    /// rest went in rounds, when the list's window does not allow the split).
    pub split_passes: u64,
}

/// From this many disks on a run advances several steps per sweep over the disks (below,
/// the state fits in the caches and one step per sweep is as fast).
pub const SWEEP_MIN_DISKS: usize = 50_000;

/// A sweep of several steps is taken when the displacements' bound stays clear of a list
/// check with each drift this many times as long as the last (the drifts change little from
/// step to step; a sweep that crosses a check anyway is undone, which costs time, not bits).
pub(crate) const SWEEP_DRIFT_GROWTH: f64 = 1.5;

/// A run of at least this many steps with several steps per sweep rebuilds the list at its
/// first step (unless that step rebuilds it anyway): the sweeps start from a build of the
/// run, and the list's own next build may be a few hundred steps away. A build costs about
/// as much as the time the sweeps save over a few dozen steps; where the list is built
/// changes no bit.
pub const EARLY_BUILD_MIN_STEPS: u64 = 100;

/// Steps per sweep by default ([`Simulation::set_steps_per_sweep`](crate::Simulation::set_steps_per_sweep)).
pub const STEPS_PER_SWEEP: usize = 6;

/// The most steps one sweep over the disks advances ([`Simulation::set_steps_per_sweep`](crate::Simulation::set_steps_per_sweep)).
pub const MAX_STEPS_PER_SWEEP: usize = 8;

/// On two threads a sweep may take this many times the steps per sweep, in rounds of about
/// half the steps per sweep: the threads take turns, each with its half of the windows, so
/// that one thread starts its next round while the other finishes its last, and the threads
/// wait for each other at the end of a sweep once per so many steps.
pub(crate) const TWO_THREAD_SWEEPS: usize = 4;

/// From this many blocks on a sweep on two threads may be split in halves of the blocks.
pub(crate) const SPLIT_MIN_BLOCKS: usize = 8;

/// The most blocks by which a split sweep's middle moves from one pass to the next.
pub(crate) const MAX_MIDDLE_SHIFT: usize = 4;

/// The most steps of a sweep.
pub(crate) const MAX_SWEEP_STEPS: usize = TWO_THREAD_SWEEPS * MAX_STEPS_PER_SWEEP;

/// The most rounds of a sweep on two threads.
pub(crate) const MAX_ROUNDS: usize = 2 * TWO_THREAD_SWEEPS;

/// How many steps a sweep advances, and from how many disks on
/// ([`crate::Simulation::set_steps_per_sweep`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SweepSettings {
    /// Steps per sweep (1 to [`MAX_STEPS_PER_SWEEP`]).
    pub(crate) steps: usize,
    /// The fewest disks for more than one step per sweep.
    pub(crate) min_disks: usize,
}

/// Where a split sweep on two threads splits the blocks ([`crate::multistep::halves::Halves`]),
/// as the last one left it for the next: a sweep over another number of blocks starts again
/// from the middle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct SplitPoint {
    /// The blocks of the sweep that set it (0: none yet).
    pub(crate) blocks: usize,
    /// The middle block of the passes after the first.
    pub(crate) middle: usize,
    /// How many blocks above `middle` the first pass's middle is.
    pub(crate) lead: isize,
}
