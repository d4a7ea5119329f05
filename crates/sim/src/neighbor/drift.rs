//! The bound on the disks' displacements since the last build, from the drifts of the steps,
//! so that the displacements themselves are computed only when the bound cannot rule a
//! rebuild out.

use super::list::NeighborList;

/// A length of at least `sqrt(len2)` plus a position's rounding within `r_out` of the centre
/// ([`NeighborList::add_drift`]).
pub(super) fn above(len2: f64, r_out: f64) -> f64 {
    len2.sqrt() * (1.0 + 1e-9) + 4.0 * f64::EPSILON * (r_out + 1.0)
}

impl NeighborList {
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
    pub(super) fn proves_clear(&self, moved: f64) -> bool {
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
}
