//! The task's link to the store and the runner while it runs: checkpoints written sealed
//! and atomically, progress and phase changes recorded in the index, trajectories (MCAP, LAMMPS
//! dumps).

use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use kappa_protocol::cost::JobCost;
use kappa_protocol::{Checkpoint, TaskError, TaskEvent, TaskSink};
use kappa_sim::Simulation;

use crate::context::{Ctx, JobClock, RunEvent, entry};
use crate::persist;
use crate::store::{Claim, JobKind, JobStatus};

/// The task's link to the store and the runner while it runs.
pub(crate) struct StoreSink<'a> {
    pub(crate) ctx: &'a Ctx<'a>,
    pub(crate) claim: &'a Claim,
    pub(crate) id: String,
    pub(crate) label: String,
    pub(crate) phase: String,
    pub(crate) last_progress: Instant,
    /// The open trajectory segment (closed at every checkpoint).
    pub(crate) trajectory: Option<kappa_store::TrajectoryWriter>,
    pub(crate) trajectory_error: Option<String>,
    /// This session's clock: its wall time is the session's in the cost.
    pub(crate) clock: &'a JobClock,
    /// The cost of the sessions before this one (a resumed task's; nothing for a new one).
    pub(crate) cost_before: JobCost,
}

impl StoreSink<'_> {
    /// The driver's cost of this session, with the session's own wall time (its phases, and
    /// loading the packing and the checkpoint, writing files) from its clock.
    pub(crate) fn session_cost(clock: &JobClock, driver: &JobCost) -> JobCost {
        JobCost {
            wall_seconds: clock.elapsed(),
            ..driver.clone()
        }
    }

    pub(crate) fn close_segment(&mut self) {
        if let Some(w) = self.trajectory.take()
            && let Err(e) = w.finish()
        {
            self.trajectory_error.get_or_insert(e.to_string());
        }
    }

    fn record_trajectory(&mut self, phase: &kappa_protocol::Phase, sim: &Simulation) -> Result<(), kappa_store::StoreError> {
        let exec = &self.ctx.loaded.file.execution;
        let st = sim.state();
        let step = st.step;
        let scalars_due = step.is_multiple_of(exec.trajectory_stride.max(1));
        let frame_due = step.is_multiple_of(exec.frame_stride.max(1));
        if !(scalars_due || frame_due) {
            return Ok(());
        }
        if self.trajectory.is_none() {
            let path = self
                .ctx
                .store
                .job_dir(JobKind::Task, &self.id)
                .join("trajectory")
                .join(format!("{:012}-{}", step, phase.name()));
            let mut meta = BTreeMap::new();
            meta.insert("task_id".to_owned(), self.id.clone());
            meta.insert("label".to_owned(), self.label.clone());
            meta.insert("phase".to_owned(), phase.name().to_owned());
            self.trajectory = Some(kappa_store::TrajectoryWriter::create_segment(path, &meta, exec.trajectory)?);
        }
        let w = self.trajectory.as_mut().expect("opened above");
        let time = step as f64 * sim.params().dt;
        if scalars_due {
            let loads = sim.wall_loads();
            // The energy on a copy: evaluating it on the running simulator would move its
            // neighbour-list rebuilds and so its bits.
            let potential = sim.clone().potential_energy().unwrap_or(f64::NAN);
            w.write_scalars(&kappa_store::Scalars {
                step,
                time,
                r_in: st.r_in,
                force_inner: loads.inner.normal,
                force_outer: loads.outer.normal,
                contacts_inner: loads.inner.contacts,
                contacts_outer: loads.outer.contacts,
                kinetic: st.kinetic_energy(),
                potential,
                max_force: st.max_force(),
            })?;
        }
        if frame_due {
            let (x, y): (Vec<f64>, Vec<f64>) = (st.xs().collect(), st.ys().collect());
            // Velocities only for a LAMMPS dump, the one format that holds them.
            let (vx, vy): (Vec<f64>, Vec<f64>) = if exec.trajectory.lammps_dump() {
                (st.vxs().collect(), st.vys().collect())
            } else {
                (Vec::new(), Vec::new())
            };
            w.write_frame(&kappa_store::DiskFrame {
                time,
                x: &x,
                y: &y,
                radius: &st.radius,
                r_in: st.r_in,
                r_out: st.r_out,
                colouring: kappa_store::Colouring::Species,
                motion: exec.trajectory.lammps_dump().then_some(kappa_store::Motion {
                    step,
                    id: &st.id,
                    vx: &vx,
                    vy: &vy,
                    fx: &st.fx,
                    fy: &st.fy,
                }),
            })?;
        }
        Ok(())
    }
}

impl TaskSink for StoreSink<'_> {
    fn checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), TaskError> {
        let path = persist::checkpoint_path(self.ctx.store, &self.id);
        kappa_store::write_atomic(&path, &persist::seal_checkpoint(&self.id, &checkpoint.to_bytes())).map_err(|e| TaskError::Io {
            task: self.id.clone(),
            message: e.to_string(),
        })?;
        self.claim.heartbeat();
        self.close_segment();
        let phase = checkpoint.phase.name().to_owned();
        if phase != self.phase {
            self.phase = phase.clone();
            let _ = self.ctx.store.record(
                &self.id,
                entry(
                    JobKind::Task,
                    JobStatus::Running,
                    &self.label,
                    &phase,
                    checkpoint.result.flags.len() as u32,
                    None,
                ),
            );
        }
        Ok(())
    }

    fn event(&mut self, event: TaskEvent) {
        match event {
            TaskEvent::PhaseStarted { phase, done, total } => {
                self.phase = phase.name().to_owned();
                self.ctx
                    .store
                    .log(JobKind::Task, &self.id, &format!("phase {phase:?} from step {done} of {total}"));
                (self.ctx.on_event)(RunEvent::Progress {
                    id: self.id.clone(),
                    phase: self.phase.clone(),
                    done,
                    total,
                });
            }
            TaskEvent::Steps { done, total } => {
                if self.last_progress.elapsed() > Duration::from_millis(200) {
                    self.last_progress = Instant::now();
                    (self.ctx.on_event)(RunEvent::Progress {
                        id: self.id.clone(),
                        phase: self.phase.clone(),
                        done,
                        total,
                    });
                }
            }
            TaskEvent::Checkpointed => {}
        }
    }

    fn cost(&mut self, session: &JobCost) {
        // Beside the checkpoint just written: what a resumed session adds itself to.
        let mut cost = self.cost_before.clone();
        cost.add(&Self::session_cost(self.clock, session));
        if let Err(e) = persist::save_session_cost(self.ctx.store, &self.id, &cost) {
            self.ctx
                .store
                .log(JobKind::Task, &self.id, &format!("cost not kept beside the checkpoint: {e}"));
        }
    }

    fn stop_requested(&self) -> bool {
        self.ctx.opts.stop.load(Ordering::SeqCst)
    }

    fn observe_every(&self) -> Option<u64> {
        // Every step a scalar or a frame is due at: the strides' greatest common divisor.
        let exec = &self.ctx.loaded.file.execution;
        let (mut a, mut b) = (exec.trajectory_stride.max(1), exec.frame_stride.max(1));
        while b != 0 {
            (a, b) = (b, a % b);
        }
        (exec.trajectory.records() && self.trajectory_error.is_none()).then_some(a)
    }

    fn observe(&mut self, phase: &kappa_protocol::Phase, sim: &Simulation) {
        if self.ctx.loaded.file.execution.trajectory.records()
            && self.trajectory_error.is_none()
            && let Err(e) = self.record_trajectory(phase, sim)
        {
            // A trajectory is a diagnostic: losing it is logged, never fatal to the task.
            self.trajectory_error = Some(e.to_string());
        }
    }
}
