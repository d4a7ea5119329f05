//! Velocity Verlet in the order of LAMMPS `fix nve/sphere`: one step, and the first half kick
//! and drift that a run's steps begin with.

use super::advance::{CHUNK, Kick, drift};
use super::api::{Simulation, check_inner_wall};
use crate::error::Result;
use crate::pass::Step;
use crate::state::PosVel;
use rayon::prelude::*;

/// One chunk of the records, fx and fy.
type DiskChunks<'a> = ((&'a mut [PosVel], &'a mut [f64]), &'a mut [f64]);

impl Simulation {
    /// One velocity-Verlet step in LAMMPS `fix nve/sphere` order: half kick, drift, the inner
    /// wall moves to `r_in` (velocity `v_in`) for the new time, forces (all damping sees the
    /// half-step velocity), half kick.
    pub fn step(&mut self, r_in: f64, v_in: f64) -> Result<()> {
        check_inner_wall(r_in, v_in, self.state.r_out)?;
        let dt = self.params.dt;
        let dtf = 0.5 * dt;
        let parallel = self.parallel();
        let (drift2, nonfinite) = self.initial_integrate(dt, dtf, parallel);
        self.state.step += 1;
        self.state.r_in = r_in;
        self.state.v_in = v_in;
        self.ensure_neighbors(drift2, nonfinite)?;
        self.evaluate_contacts::<true, false>(None)?;
        self.viscous_and_kick(Some(dtf));
        Ok(())
    }

    /// First half kick and drift of `fix nve/sphere`; returns the largest squared drift (a max:
    /// the same whatever the chunking) and whether it is not finite; when the list is not built
    /// for this state, infinity and whether a position is not finite.
    pub(crate) fn initial_integrate(&mut self, dt: f64, dtf: f64, parallel: bool) -> (f64, bool) {
        if self.nl.is_built_for(self.state.len()) {
            return self.first_kick_drift(dt, dtf, parallel);
        }
        let st = &mut self.state;
        let n = st.len();
        for i in 0..n {
            let dtfm = dtf / st.mass(i);
            let d = &mut st.pv[i].0;
            d[2] += dtfm * st.fx[i];
            d[3] += dtfm * st.fy[i];
            d[0] += dt * d[2];
            d[1] += dt * d[3];
        }
        let bad = st.pv[..n].iter().any(|d| !(d.0[0].is_finite() && d.0[1].is_finite()));
        (f64::INFINITY, bad)
    }

    /// The integrator's constants for a step of `dt` (`dtf = dt / 2`).
    pub(crate) fn integrator_step(&self, dt: f64, dtf: f64) -> Step {
        Step {
            nu: self.params.nu,
            dt,
            dtf,
            uniform_mass: self.state.uniform_mass(),
        }
    }

    /// The first half kick and drift ([`crate::pass::kick_drift`] without `FINISH`) over all
    /// disks, in chunks (in parallel when `parallel`).
    pub(crate) fn first_kick_drift(&mut self, dt: f64, dtf: f64, parallel: bool) -> (f64, bool) {
        let step = self.integrator_step(dt, dtf);
        let st = &mut self.state;
        let n = st.len();
        let kick = Kick::new(step, self.kernel, &st.mass);
        let body = |(c, ((pv, fx), fy)): (usize, DiskChunks<'_>)| kick.run::<false>(pv, fx, fy, c * CHUNK);
        let pv = &mut st.pv[..n];
        let worst = if parallel {
            pv.par_chunks_mut(CHUNK)
                .zip(st.fx.par_chunks_mut(CHUNK))
                .zip(st.fy.par_chunks_mut(CHUNK))
                .enumerate()
                .map(body)
                .reduce(|| 0, u64::max)
        } else {
            let mut worst = 0;
            for chunk in pv.chunks_mut(CHUNK).zip(st.fx.chunks_mut(CHUNK)).zip(st.fy.chunks_mut(CHUNK)).enumerate() {
                worst = worst.max(body(chunk));
            }
            worst
        };
        drift(worst)
    }
}
