//! One sweep of several steps over the disks, on one thread or two (in rounds or in halves),
//! and the settings that choose its length.

use super::halves::{Halves, fixed_middle};
use super::rounds::Rounds;
use super::settings::{
    EARLY_BUILD_MIN_STEPS, MAX_STEPS_PER_SWEEP, MAX_SWEEP_STEPS, SPLIT_MIN_BLOCKS, SWEEP_DRIFT_GROWTH, SplitPoint, SweepSettings, SweepStats, TWO_THREAD_SWEEPS,
};
use super::waves::{SweepInputs, Wave};
use crate::error::{Result, SimError, Wall};
use crate::neighbor::BLOCK;
use crate::pass::Step;
use crate::simulation::advance::{Advance, Kick};
use crate::simulation::api::Simulation;
use crate::simulation::slab::{pair_inputs, sums_of, wall_adds};
use crate::simulation::window::ensure_rings;
use crate::walls::WallSide;
use std::sync::atomic::{AtomicBool, Ordering};

impl Simulation {
    /// Sets how many steps one sweep over the disks may advance in [`Simulation::run_steps`]
    /// (1 to [`MAX_STEPS_PER_SWEEP`]; on two threads a sweep takes up to four times as many,
    /// in rounds) and from how many disks on; the defaults are [`STEPS_PER_SWEEP`](crate::simulation::STEPS_PER_SWEEP) and
    /// [`SWEEP_MIN_DISKS`](crate::simulation::SWEEP_MIN_DISKS). Only speed depends on it, never a bit of the results.
    pub fn set_steps_per_sweep(&mut self, steps: usize, min_disks: usize) -> Result<()> {
        if !(1..=MAX_STEPS_PER_SWEEP).contains(&steps) {
            return Err(SimError::BadParam {
                name: "steps per sweep",
                value: steps as f64,
                valid: "1 to 8 (MAX_STEPS_PER_SWEEP)",
            });
        }
        self.sweep_settings = SweepSettings { steps, min_disks };
        Ok(())
    }

    /// What the sweeps of several steps did so far.
    pub fn sweep_stats(&self) -> SweepStats {
        self.sweeps
    }

    /// Steps per sweep for this state: several from the size on where the state no longer
    /// fits in the caches, else one.
    pub(crate) fn steps_per_sweep(&self) -> usize {
        let SweepSettings { steps, min_disks } = self.sweep_settings;
        if self.state.len() < min_disks.max(1) { 1 } else { steps }
    }

    /// The threads a sweep runs on: two when the force pass is parallel and the pool has two
    /// or more, else one.
    pub(crate) fn sweep_threads(&self) -> usize {
        if self.parallel() && rayon::current_num_threads() >= 2 { 2 } else { 1 }
    }

    /// Whether a run of `steps` steps, `per_sweep` per sweep, builds the list at its first
    /// step ([`EARLY_BUILD_MIN_STEPS`]).
    pub(crate) fn builds_early(&self, per_sweep: usize, steps: u64) -> bool {
        #[cfg(test)]
        let per_sweep = if self.nl.early_build { per_sweep.max(2) } else { per_sweep };
        per_sweep > 1 && steps >= EARLY_BUILD_MIN_STEPS
    }

    /// Whether the list's bound on the displacements is sure, with room to spare, to stay
    /// below half the skin over `steps` more drifts like the last (`drift2`), so that a sweep
    /// of `steps + 1` steps is unlikely to cross a check.
    pub(crate) fn sweep_looks_clear(&self, steps: usize, drift2: f64) -> bool {
        // Each drift taken as SWEEP_DRIFT_GROWTH times as long as the last.
        const G2: f64 = SWEEP_DRIFT_GROWTH * SWEEP_DRIFT_GROWTH;
        self.nl.bound_clear_after(steps, G2 * drift2, self.state.r_out)
    }

    /// Steps `k` = `walls.len() + 1` steps in one sweep over the disks: the forces of this
    /// step (the state's walls), the drag, kicks and drift of each, and the forces of the
    /// next `k - 1` steps at the walls `walls` (their `(r_in, v_in)`), each step's blocks
    /// following the previous step's as soon as every record they read has moved on. Each
    /// disk gets the operations of `k` fused steps in their order, so the bits are those of
    /// `k` force passes, provided no list check falls between them (the caller's to verify).
    /// Returns each step's largest squared drift as bits, or `None` when a step found a
    /// coincident touching pair or a crossed wall (the caller restarts; the state is then
    /// partly advanced).
    pub(crate) fn sweep(&mut self, walls: &[(f64, f64)], advance: Step) -> Result<Option<[u64; MAX_SWEEP_STEPS]>> {
        let k = walls.len() + 1;
        let per_sweep = self.steps_per_sweep();
        let two = self.sweep_threads() == 2;
        debug_assert!(k <= if two { TWO_THREAD_SWEEPS * per_sweep } else { per_sweep });
        self.wall_forces::<true, false>()?;
        let model = self.params.wall_model;
        let r_out = self.state.r_out;
        // The windows: one per step, or on two threads at most one per step of a sweep of
        // `per_sweep` steps (each thread's rounds use its half in turn).
        let (first, second) = if !two {
            (k, 0)
        } else if k <= per_sweep {
            (k / 2, k - k / 2)
        } else {
            (per_sweep / 2, per_sweep - per_sweep / 2)
        };
        ensure_rings(&mut self.scratch.rings, first + second, self.nl.window);
        let st = &mut self.state;
        let pv = st.pv.as_mut_ptr();
        let nl = &self.nl;
        let inputs = SweepInputs {
            kernel: self.kernel,
            pairs: pair_inputs(pv, &st.radius, nl, self.coeffs),
            sums: sums_of(nl),
            nl,
            n: st.len(),
            walls: wall_adds(nl, &self.scratch.wall_f),
            adv: Advance {
                kick: Kick::new(advance, self.kernel, &st.mass),
                pv,
            },
        };
        let mut waves = [Wave::default(); MAX_SWEEP_STEPS];
        for (w, &(r_in, v_in)) in waves[1..k].iter_mut().zip(walls) {
            w.walls = Some([WallSide::new(model, Wall::Inner, r_in, v_in), WallSide::new(model, Wall::Outer, r_out, v_in)]);
        }
        // Each step takes its next block when the step before has advanced every record the
        // block reads (a step's pairs read only disks from their block on, so the later steps'
        // advances never touch what an earlier step still reads). On two threads or more, the
        // sweep is split in halves of the blocks ([`super::halves::Halves`]), or where the list's window does
        // not allow that, the steps go in rounds: the first on this thread, the next on
        // another, following it, and so on in turn (the records pass from one core to the
        // other once a round).
        let abort = AtomicBool::new(false);
        let (ring0, ring1) = self.scratch.rings[..first + second].split_at_mut(first);
        #[cfg(test)]
        let (late, rounds_only) = (self.nl.second_late, self.nl.rounds_only);
        #[cfg(not(test))]
        let (late, rounds_only) = (false, false);
        let blocks = inputs.n.div_ceil(BLOCK);
        if !two {
            inputs.run_group(&mut waves[..k], ring0, None, None, &abort);
        } else if nl.window_fits_down && blocks >= SPLIT_MIN_BLOCKS && !rounds_only {
            let (mut copies, mut split) = (std::mem::take(&mut self.scratch.fill_copies), self.scratch.split);
            if split.blocks != blocks {
                split = SplitPoint {
                    blocks,
                    middle: blocks / 2,
                    lead: 0,
                };
            }
            let fixed = fixed_middle(nl);
            let start = fixed.map_or((split.middle, split.lead), |m| (m, 0));
            let halves = Halves::new(&mut waves[..k], first, ring1, &mut copies, start, blocks, fixed.is_some());
            (split.middle, split.lead) = halves.run(&inputs, ring0, &abort, late);
            self.sweeps.split_passes += halves.passes as u64;
            self.scratch.split = split;
            self.scratch.fill_copies = copies;
        } else {
            Rounds::new(&mut waves[..k], [first, second]).run(&inputs, [ring0, ring1], &abort, late);
        }
        if abort.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let mut worst = [0u64; MAX_SWEEP_STEPS];
        for (w, wave) in worst.iter_mut().zip(&waves[..k]) {
            *w = wave.worst;
        }
        Ok(Some(worst))
    }
}
