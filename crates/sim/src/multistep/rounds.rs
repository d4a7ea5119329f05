//! A sweep on two threads in rounds: consecutive steps taken in turn by the two threads.

use super::settings::MAX_ROUNDS;
use super::waves::{SweepInputs, Wave};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The rounds of a sweep on two threads: consecutive steps, taken in turn by the calling
/// thread (even rounds, the first of the windows) and another (odd rounds, the rest), each
/// round following the one before through its progress counter.
pub(crate) struct Rounds<'w> {
    pub(crate) waves: [Mutex<&'w mut [Wave]>; MAX_ROUNDS],
    pub(crate) count: usize,
    /// A round is run by the thread that claims it: the other thread claims its rounds in
    /// order and stops at the first it finds taken; this thread takes any round the other
    /// has not claimed when it gets there (so that it never waits for a thread that is not
    /// running, when the pool has none free), and then all the rest.
    pub(crate) claimed: [AtomicBool; MAX_ROUNDS],
    pub(crate) progress: [AtomicUsize; MAX_ROUNDS],
}

impl<'w> Rounds<'w> {
    /// The steps of `waves` in rounds of `sizes[0]`, `sizes[1]`, `sizes[0]`, ... steps.
    pub(crate) fn new(mut waves: &'w mut [Wave], sizes: [usize; 2]) -> Self {
        let mut rounds: [Mutex<&'w mut [Wave]>; MAX_ROUNDS] = Default::default();
        let mut count = 0;
        debug_assert!(sizes[0] > 0 && sizes[1] > 0 && waves.len() <= MAX_ROUNDS / 2 * (sizes[0] + sizes[1]));
        while !waves.is_empty() {
            let (round, rest) = waves.split_at_mut(sizes[count % 2].min(waves.len()));
            rounds[count] = Mutex::new(round);
            waves = rest;
            count += 1;
        }
        Rounds {
            waves: rounds,
            count,
            claimed: Default::default(),
            progress: Default::default(),
        }
    }

    /// Runs the rounds, round `r` with the windows `rings[r % 2]`; with `late`, the other
    /// thread starts only after this one is done (tests).
    pub(crate) fn run(&self, inputs: &SweepInputs, rings: [&mut [Vec<[f64; 2]>]; 2], abort: &AtomicBool, late: bool) {
        let rings = rings.map(Mutex::new);
        let round = |r: usize| {
            // (Uncontended: a round runs after the one before it on the same windows is done,
            // as its last block waits for the whole step before it.)
            let mut waves = self.waves[r].lock().unwrap_or_else(|e| e.into_inner());
            let mut rings = rings[r % 2].lock().unwrap_or_else(|e| e.into_inner());
            let after = r.checked_sub(1).map(|q| &self.progress[q]);
            let publish = (r + 1 < self.count).then(|| &self.progress[r]);
            inputs.run_group(&mut waves, &mut rings, after, publish, abort);
        };
        let claim = |r: usize| self.claimed[r].compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire).is_ok();
        let first_done = AtomicBool::new(false);
        // (`join` runs the first here; the second runs on another thread when one is free,
        // else here after the first, when it finds every round taken.)
        rayon::join(
            || {
                for r in 0..self.count {
                    if r % 2 == 0 || claim(r) {
                        round(r);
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
                for r in (1..self.count).step_by(2) {
                    if !claim(r) {
                        break;
                    }
                    round(r);
                }
            },
        );
    }
}
