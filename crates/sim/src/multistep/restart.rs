//! Going back to the last build when a sweep of several steps crossed a list check.

use crate::simulation::api::Simulation;
use crate::simulation::slab::{deferred_ranges, slab_layout};

/// Where a run can restart from when a sweep of several steps turns out to have crossed a
/// list check ([`Simulation::run_steps`]): the last build, whose positions the list keeps
/// (`x0`, `y0`), with the velocities then (held in the state's force arrays, which a fused
/// run does not use between its first and last step, but for the disks a pass on several
/// slabs advances after them: theirs are kept aside, `Simulation::restart_aside`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Restart {
    /// The run's step index and the state's step count at the build.
    pub(crate) s: u64,
    pub(crate) step: u64,
    pub(crate) r_in: f64,
    pub(crate) v_in: f64,
    pub(crate) checks: u64,
}

impl Simulation {
    /// The state of the last build for a restart of a run from it (the velocities go to the
    /// force arrays).
    pub(crate) fn keep_restart(&mut self, s: u64) -> Restart {
        let st = &mut self.state;
        let n = st.len();
        for (i, d) in st.pv[..n].iter().enumerate() {
            st.fx[i] = d.0[2];
            st.fy[i] = d.0[3];
        }
        // The disks a force pass on several slabs advances after it keep their forces in the
        // force arrays meanwhile: their velocities are kept aside.
        let mut ranges = std::mem::take(&mut self.scratch.restart_ranges);
        self.deferred_disks(&mut ranges);
        self.scratch.restart_aside.clear();
        for r in &ranges {
            self.scratch.restart_aside.extend(r.clone().map(|i| [self.state.fx[i], self.state.fy[i]]));
        }
        self.scratch.restart_ranges = ranges;
        Restart {
            s,
            step: self.state.step,
            r_in: self.state.r_in,
            v_in: self.state.v_in,
            checks: self.nl.checks,
        }
    }

    /// The disks that a fused force pass (`Simulation::evaluate_contacts` with an advance)
    /// advances after its slabs, when it runs several: at most two ranges per slab.
    pub(crate) fn deferred_disks(&self, out: &mut Vec<std::ops::Range<usize>>) {
        let (slabs, slab_disks) = slab_layout(&self.nl, self.parallel());
        out.clear();
        out.extend(deferred_ranges(&self.nl, self.state.len(), slabs, slab_disks));
    }

    /// Puts the state back to the build kept in `r`.
    pub(crate) fn restart(&mut self, r: &Restart) {
        // (The same disks as when kept: the list and the slabs are the same.)
        let mut aside = self.scratch.restart_aside.iter();
        for range in &self.scratch.restart_ranges {
            for i in range.clone() {
                let [vx, vy] = *aside.next().unwrap_or_else(|| unreachable!("kept for the same disks"));
                self.state.fx[i] = vx;
                self.state.fy[i] = vy;
            }
        }
        let st = &mut self.state;
        let (x0, y0) = self.nl.build_positions();
        let n = st.len();
        for (i, d) in st.pv[..n].iter_mut().enumerate() {
            d.0 = [x0[i], y0[i], st.fx[i], st.fy[i]];
        }
        st.step = r.step;
        st.r_in = r.r_in;
        st.v_in = r.v_in;
        self.nl.restart_bound();
        self.nl.checks = r.checks;
    }
}
