//! Runs one task's phases on the simulator, checkpointing at every phase boundary and every
//! `checkpoint_every` steps inside drives.
//!
//! # Resume gives the same bits
//! The checkpoint holds the simulator's [`State`] (positions, velocities, the last forces, in
//! the current storage order) and the protocol's progress. At every checkpoint the running
//! task rebuilds its simulator from exactly the state it writes ([`Simulation::new`]), which is
//! what a resumed task does after reading it, so the scratch memory (neighbour lists, the
//! spatial order of disks) is the same on both paths and so is every later bit.
//!
//! # Time step
//! The drive period `P = 2 pi / Omega` is made an exact multiple of the sampling interval:
//! with `S` samples per period and the largest allowed step `dt_max`, `m = ceil(P / (S dt_max))`
//! steps separate samples and `dt = P / (S m) <= dt_max`, so every phase is an integer number
//! of steps and the lock-in sees exactly evenly spaced samples over whole periods.

use std::f64::consts::PI;

use kappa_analysis::{BandSpec, IdMap, LockInParams, ModelKind, ProfileBuilder};
use kappa_sim::{FireParams, ForceMode, OscillatingDrive, SimError, SimParams, Simulation, State, WallLoads};
use serde::{Deserialize, Serialize};

use crate::cost::{CostMeter, CostPhase, JobCost};
use crate::params::ProtocolParams;
use crate::phase::{Failure, Flag, MinimizeSummary, Outcome, Phase, PhaseReport, fail, next};
pub use crate::positions::{Positions, Strobe};
use crate::records::{FireSummary, PeriodRecord, ProfileRecord, StationarityRecord, TaskResult, TrainRecord};
use crate::stepping::{Stepping, Watch, advance};

/// Version of the checkpoint format; a checkpoint of another version is refused (and the
/// sweep runner starts that task over). 3: `FireParams::round_off_factor` and
/// `ProtocolParams::fire_round_off` added. 4: plastic activity of the training blocks and
/// stationarity snapshots, `TaskResult::statics`. 5: the stroboscopic comparison
/// (`TaskResult::stroboscopic`, `MeasureProgress::strobe`). 6: `FireParams::plateau_checks`
/// and `ProtocolParams::fire_plateau_checks`. 7: `ProtocolParams::share_inflation`.
pub const CHECKPOINT_FORMAT: u32 = 7;

/// Measurement steps between progress events.
const PROGRESS_EVERY: u64 = 4096;

/// Everything that defines one task, resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSpec {
    /// Content id (names checkpoints and results).
    pub task_id: String,
    /// Configuration seed (also seeds the choice of stationarity snapshots).
    pub seed: u64,
    /// Dimensionless frequency `omega = Omega t_c`.
    pub omega: f64,
    /// Dilatational speed `c_d` [length/time] of the packing.
    pub c_d: f64,
    /// Force field; `sim.dt` is the largest time step allowed \[time\].
    pub sim: SimParams,
    /// The protocol.
    pub protocol: ProtocolParams,
    /// Radial bands of the profiles.
    pub bands: usize,
    /// Models fitted, headline first (serialized as their names, as the strings they replaced).
    pub models: Vec<ModelKind>,
    /// Exponent `eps` of `gamma(chi)`.
    pub eps: f64,
    /// Fit `eps` too.
    pub fit_eps: bool,
    /// Fit `delta1`, `delta2` instead of taking them from the first band.
    pub free_deltas: bool,
    /// Minimizations of the equilibrations.
    pub fire: FireParams,
    /// Steps between checkpoints inside drives.
    pub checkpoint_every: u64,
}

impl TaskSpec {
    /// The `[analysis]` settings its fits are made with.
    pub fn fit_settings(&self) -> kappa_analysis::FitSettings {
        kappa_analysis::FitSettings {
            eps: self.eps,
            fit_eps: self.fit_eps,
            free_deltas: self.free_deltas,
        }
    }
}

/// Errors that stop the driver itself (as opposed to a task that fails, which is a result).
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The task cannot start with these parameters.
    #[error("task {task}: {message}")]
    Invalid {
        /// Task id.
        task: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// Writing a checkpoint or result failed.
    #[error("task {task}: {message}")]
    Io {
        /// Task id.
        task: String,
        /// What failed.
        message: String,
    },
    /// A checkpoint that does not belong to this task or this kappa.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

/// Progress inside the measurement that a checkpoint must carry.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasureProgress {
    /// Measurement steps (from its start) at which the stationarity snapshots are taken.
    pub snapshot_steps: Vec<u64>,
    /// The snapshots taken so far.
    pub snapshots: Vec<State>,
    /// The lock-in sums so far (while the measurement runs).
    pub profile: Option<ProfileBuilder>,
    /// The inner wall over the current, unfinished period.
    pub period: PeriodAcc,
    /// The finished periods.
    pub periods: Vec<PeriodRecord>,
    /// Fewest inner-wall contacts so far.
    pub min_contacts: u32,
    /// Inner-wall contacts of the reference.
    pub reference_contacts: u32,
    /// The configuration at the start of the current analysed period (`None` before the
    /// transient ends).
    pub strobe: Option<Strobe>,
}

/// A task's saved progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: u32,
    /// The task's spec (a resumed run checks it is the same task).
    pub spec: TaskSpec,
    /// The phase being run.
    pub phase: Phase,
    /// Steps done inside the phase.
    pub phase_step: u64,
    /// The simulator's state.
    pub state: State,
    /// The last equilibrium (the reference of the next phase).
    pub reference: Option<Positions>,
    /// Results so far.
    pub result: TaskResult,
    /// Measurement bookkeeping.
    pub measure: MeasureProgress,
}

impl Checkpoint {
    /// Serializes with postcard.
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_stdvec(self).expect("checkpoint types always serialize")
    }

    /// Deserializes, refusing another format version.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, TaskError> {
        // The format number leads the encoding: check it before decoding the rest.
        let (format, _) = postcard::take_from_bytes::<u32>(bytes).map_err(|e| TaskError::Checkpoint(format!("unreadable: {e}")))?;
        if format != CHECKPOINT_FORMAT {
            return Err(TaskError::Checkpoint(format!("format {format}, this kappa reads {CHECKPOINT_FORMAT}")));
        }
        postcard::from_bytes(bytes).map_err(|e| TaskError::Checkpoint(format!("corrupt: {e}")))
    }
}

/// What the driver tells its caller while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskEvent {
    /// A phase starts (or resumes) with `total` steps of drive (0 for a minimization).
    PhaseStarted {
        /// The phase.
        phase: Phase,
        /// Steps done already (non-zero when resumed).
        done: u64,
        /// Drive steps of the phase.
        total: u64,
    },
    /// Drive progress.
    Steps {
        /// Steps done in the phase.
        done: u64,
        /// Drive steps of the phase.
        total: u64,
    },
    /// A checkpoint was written.
    Checkpointed,
}

/// The driver's environment: where checkpoints go, who listens, when to stop.
pub trait TaskSink {
    /// Persists a checkpoint (atomically).
    fn checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), TaskError>;
    /// Progress.
    fn event(&mut self, _event: TaskEvent) {}
    /// Whether to stop at the next checkpoint (a first Ctrl-C, SIGTERM).
    fn stop_requested(&self) -> bool {
        false
    }
    /// The drive steps [`TaskSink::observe`] is called after: those whose step count (the
    /// state's) is a multiple of this; `None` (the default), none, so that drives run from one
    /// checkpoint to the next without stopping.
    fn observe_every(&self) -> Option<u64> {
        None
    }
    /// Called after the drive steps [`TaskSink::observe_every`] asks for; trajectories sample
    /// here.
    fn observe(&mut self, _phase: &Phase, _sim: &Simulation) {}
    /// After every checkpoint: what this session has cost so far (since the task started or
    /// resumed), per phase. Kept apart from the checkpoint, which must not depend on timing
    /// ([`crate::cost`]).
    fn cost(&mut self, _session: &JobCost) {}
}

/// How a run of the driver ended.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskEnd {
    /// The task reached `Done`; its result.
    Finished(Box<TaskResult>),
    /// Stopped at a checkpoint on request; resume from it.
    Interrupted,
}

/// Timing derived from the spec: the step and the phases' lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// `t_c = r_out / c_d` \[time\].
    pub t_c: f64,
    /// `Omega = omega / t_c` [1/time].
    pub omega_phys: f64,
    /// Drive period \[time\].
    pub period: f64,
    /// Time step \[time\].
    pub dt: f64,
    /// Steps between samples.
    pub sample_every: u64,
    /// Steps per period.
    pub steps_per_period: u64,
}

/// The drive period `2 pi / Omega` \[time\] of the dimensionless frequency `omega` in an
/// annulus of outer radius `r_out` at sound speed `c_d` (`Omega = omega / t_c`, `t_c = r_out /
/// c_d`).
pub fn drive_period(omega: f64, r_out: f64, c_d: f64) -> f64 {
    let t_c = r_out / c_d;
    2.0 * PI / (omega / t_c)
}

impl Timing {
    /// Derives the timing of `spec` in an annulus of outer radius `r_out`.
    pub fn new(spec: &TaskSpec, r_out: f64) -> Result<Self, TaskError> {
        let invalid = |message: String| TaskError::Invalid {
            task: spec.task_id.clone(),
            message,
        };
        if !(spec.c_d.is_finite() && spec.c_d > 0.0) {
            return Err(invalid(format!("c_d = {}: need a finite sound speed > 0", spec.c_d)));
        }
        if !(spec.omega.is_finite() && spec.omega > 0.0) {
            return Err(invalid(format!("omega = {}: need a finite frequency > 0", spec.omega)));
        }
        let t_c = r_out / spec.c_d;
        let omega_phys = spec.omega / t_c;
        let period = drive_period(spec.omega, r_out, spec.c_d);
        let dt_max = spec.sim.dt;
        // The Hertz contact time is about 50 steps of the default dt: a period shorter than
        // that drives faster than a disk can respond.
        if period < 50.0 * dt_max {
            return Err(invalid(format!(
                "omega = {} gives a drive period {period:.4e} shorter than 50 time steps ({:.4e}): beyond what the contact dynamics resolve; lower omega",
                spec.omega,
                50.0 * dt_max
            )));
        }
        let s = u64::from(spec.protocol.samples_per_period);
        let m = ((period / (s as f64 * dt_max)) * (1.0 - 1e-12)).ceil().max(1.0) as u64;
        let steps_per_period = s * m;
        let total = steps_per_period as f64 * f64::from(spec.protocol.blocks * spec.protocol.train_cycles + spec.protocol.measure_cycles);
        if total > 1e13 {
            return Err(invalid(format!(
                "omega = {} needs {total:.3e} steps: lower the cycle counts or raise omega",
                spec.omega
            )));
        }
        Ok(Self {
            t_c,
            omega_phys,
            period,
            dt: period / steps_per_period as f64,
            sample_every: m,
            steps_per_period,
        })
    }
}

/// One task on one simulator.
pub struct TaskRunner {
    ckpt: Checkpoint,
    sim: Simulation,
    timing: Timing,
    rin0: f64,
    stepping: Stepping,
    /// This session's cost, outside the checkpoint.
    meter: CostMeter,
}

/// Why a phase stopped before its end.
#[derive(Debug)]
enum PhaseError {
    /// The simulation failed: the task fails.
    Sim(SimError),
    /// The analysis refused the samples: the task fails.
    Analysis(kappa_analysis::AnalysisError),
    /// The driver's own failure (a checkpoint could not be written): the run stops.
    Task(TaskError),
}

impl From<SimError> for PhaseError {
    fn from(e: SimError) -> Self {
        Self::Sim(e)
    }
}

impl From<kappa_analysis::AnalysisError> for PhaseError {
    fn from(e: kappa_analysis::AnalysisError) -> Self {
        Self::Analysis(e)
    }
}

impl From<TaskError> for PhaseError {
    fn from(e: TaskError) -> Self {
        Self::Task(e)
    }
}

type PhaseResult<T> = Result<T, PhaseError>;

fn failure(phase: &Phase, e: &PhaseError) -> Option<Failure> {
    let name = phase.name().to_owned();
    match e {
        PhaseError::Sim(e @ SimError::WallCrossed { .. }) => Some(Failure::WallCrossed {
            phase: name,
            message: e.to_string(),
        }),
        PhaseError::Sim(e) => Some(Failure::Diverged {
            phase: name,
            message: e.to_string(),
        }),
        PhaseError::Analysis(e) => Some(Failure::Analysis {
            phase: name,
            message: e.to_string(),
        }),
        PhaseError::Task(_) => None,
    }
}

/// One minimization of `sim` with `fire` at `ftol` (`fire`'s when `None`), its force
/// evaluations counted in the task's `result` and in this session's cost of `phase`.
fn minimize_counted(
    sim: &mut Simulation,
    fire: &FireParams,
    ftol: Option<f64>,
    result: &mut TaskResult,
    meter: &mut CostMeter,
    phase: CostPhase,
) -> Result<kappa_sim::FireReport, SimError> {
    let report = crate::inflation::minimize_at(sim, fire, ftol)?;
    result.particle_steps += report.force_evaluations * sim.state().len() as u64;
    meter.minimize(phase, report.force_evaluations);
    Ok(report)
}

impl TaskRunner {
    /// Starts `spec` from a prepared packing (walls at `r0` and `r_out`, in equilibrium).
    pub fn start(spec: TaskSpec, packing: State) -> Result<Self, TaskError> {
        let invalid = |message: String| TaskError::Invalid {
            task: spec.task_id.clone(),
            message,
        };
        spec.protocol.validate().map_err(|e| invalid(e.to_string()))?;
        let rmin = packing.radius.iter().copied().fold(f64::INFINITY, f64::min);
        if spec.protocol.amplitude >= rmin {
            return Err(invalid(format!(
                "amplitude delta = {} is not smaller than the smallest disk radius {rmin}: the receding wall would leave the first layer of disks behind",
                spec.protocol.amplitude
            )));
        }
        let rin0 = packing.r_in + spec.protocol.inflate;
        if rin0 + spec.protocol.amplitude >= packing.r_out - 4.0 * rmin {
            return Err(invalid(format!("r0 + inflate = {rin0} reaches the outer wall at {}", packing.r_out)));
        }
        if spec.bands < 3 {
            return Err(invalid(format!("{} bands: at least 3", spec.bands)));
        }
        if let Some(m) = spec.models.iter().find(|m| !m.is_fitted()) {
            return Err(invalid(format!("model `{m}` is not fitted by tasks")));
        }
        let timing = Timing::new(&spec, packing.r_out)?;
        let mut sim_params = spec.sim.clone();
        sim_params.dt = timing.dt;
        let r_out = packing.r_out;
        let result = TaskResult {
            omega: spec.omega,
            omega_phys: timing.omega_phys,
            c_d: spec.c_d,
            t_c: timing.t_c,
            r_out,
            r_in_ref: rin0,
            dt: timing.dt,
            steps_per_period: timing.steps_per_period,
            ..TaskResult::new(&spec.task_id)
        };
        let mut state = packing;
        state.step = 0;
        let task = spec.task_id.clone();
        let ckpt = Checkpoint {
            format: CHECKPOINT_FORMAT,
            spec,
            phase: Phase::Inflate,
            phase_step: 0,
            state,
            reference: None,
            result,
            measure: MeasureProgress::default(),
        };
        Self::assemble(ckpt, timing, sim_params, rin0).map_err(|e| TaskError::Invalid { task, message: e.to_string() })
    }

    /// Resumes from a checkpoint; `spec` must be the checkpoint's.
    pub fn resume(spec: &TaskSpec, ckpt: Checkpoint) -> Result<Self, TaskError> {
        if ckpt.spec != *spec {
            return Err(TaskError::Checkpoint(format!(
                "belongs to another task (or other parameters) than {}",
                spec.task_id
            )));
        }
        let timing = Timing::new(spec, ckpt.state.r_out)?;
        let mut sim_params = spec.sim.clone();
        sim_params.dt = timing.dt;
        let rin0 = ckpt.result.r_in_ref;
        Self::assemble(ckpt, timing, sim_params, rin0).map_err(|e| TaskError::Checkpoint(e.to_string()))
    }

    /// A runner of `ckpt`, its simulator built from the checkpoint's state, with the default
    /// stepping.
    fn assemble(ckpt: Checkpoint, timing: Timing, params: SimParams, rin0: f64) -> Result<Self, SimError> {
        let stepping = Stepping::default();
        let sim = stepping.simulation(ckpt.state.clone(), params)?;
        let meter = CostMeter::start(ckpt.state.len() as u64);
        Ok(Self {
            ckpt,
            sim,
            timing,
            rin0,
            stepping,
            meter,
        })
    }

    /// The same runner with its drives advanced by `stepping` (the default: runs of steps on
    /// the multi-step engine); the results have the same bits whichever it is.
    pub fn with_stepping(mut self, stepping: Stepping) -> Result<Self, TaskError> {
        self.stepping = stepping;
        let (state, params) = (self.sim.state().clone(), self.sim.params().clone());
        self.sim = stepping.simulation(state, params).map_err(|e| TaskError::Invalid {
            task: self.ckpt.spec.task_id.clone(),
            message: e.to_string(),
        })?;
        Ok(self)
    }

    /// The timing in force.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// Flags the task has raised so far (those of the phases done).
    pub fn flags_so_far(&self) -> usize {
        self.ckpt.result.flags.len()
    }

    /// The current phase.
    pub fn phase(&self) -> &Phase {
        &self.ckpt.phase
    }

    /// What this session (since the runner was started or resumed) has cost, per phase.
    pub fn cost(&self) -> JobCost {
        self.meter.session()
    }

    /// Saves progress: the state goes into the checkpoint and the simulator is rebuilt from
    /// it, exactly as a resumed run would build it.
    fn save(&mut self, sink: &mut dyn TaskSink) -> Result<(), TaskError> {
        self.ckpt.state = self.sim.state().clone();
        let params = self.sim.params().clone();
        self.sim = self
            .stepping
            .simulation(self.ckpt.state.clone(), params)
            .map_err(|e| TaskError::Checkpoint(e.to_string()))?;
        self.meter.charge(CostPhase::of(&self.ckpt.phase));
        sink.checkpoint(&self.ckpt)?;
        sink.cost(&self.meter.session());
        sink.event(TaskEvent::Checkpointed);
        Ok(())
    }

    /// Runs until `Done` or until the sink asks to stop.
    pub fn run(&mut self, sink: &mut dyn TaskSink) -> Result<TaskEnd, TaskError> {
        // The CPU clock is the running thread's: start counting on it.
        self.meter.mark();
        loop {
            let phase = self.ckpt.phase.clone();
            let outcome = match &phase {
                Phase::Done(_) => {
                    let result = self.finish();
                    self.meter.charge(CostPhase::Fit);
                    return Ok(TaskEnd::Finished(Box::new(result)));
                }
                Phase::Inflate => self.inflate(sink),
                Phase::Train { block } => self.train(*block, sink),
                Phase::Measure => self.measure(sink),
                Phase::Stationarity { snapshot } => self.stationarity(*snapshot, sink),
            };
            // The phase's time up to here is its own, not the next phase's.
            self.meter.charge(CostPhase::of(&phase));
            let transition = match outcome {
                Ok(Some(report)) => next(&phase, &report, &self.ckpt.spec.protocol).map_err(|e| TaskError::Invalid {
                    task: self.ckpt.spec.task_id.clone(),
                    message: e.to_string(),
                })?,
                Ok(None) => return Ok(TaskEnd::Interrupted),
                Err(PhaseError::Task(e)) => return Err(e),
                Err(e) => fail(failure(&phase, &e).expect("simulation and analysis errors are task failures")),
            };
            self.ckpt.result.flags.extend(transition.flags);
            self.ckpt.phase = transition.next;
            self.ckpt.phase_step = 0;
            self.save(sink)?;
        }
    }

    fn count(&mut self, steps: u64) {
        self.ckpt.result.particle_steps += steps * self.sim.state().len() as u64;
    }

    /// Counts `steps` drive steps, in the result and in this session's cost.
    fn drove(&mut self, steps: u64) {
        self.count(steps);
        self.meter.drive(CostPhase::of(&self.ckpt.phase), steps);
    }

    fn relax(&mut self, ftol: Option<f64>) -> Result<kappa_sim::FireReport, SimError> {
        let phase = CostPhase::of(&self.ckpt.phase);
        minimize_counted(&mut self.sim, &self.ckpt.spec.fire, ftol, &mut self.ckpt.result, &mut self.meter, phase)
    }

    fn summary(r: &kappa_sim::FireReport) -> MinimizeSummary {
        MinimizeSummary {
            converged: r.converged(),
            max_force: r.max_force,
        }
    }

    /// The inflation phase ([`crate::inflation`]). `kappa_moduli::annulus::inflate` steps the
    /// same way but stays a separate copy on purpose, as calling it would change the stored
    /// bits: this phase minimizes once more at full tolerance after the last step and records
    /// that minimization (the moduli's records the last step's, with every step's force
    /// evaluations), keeps going when a minimization does not converge (the moduli's fails),
    /// and runs on the task's own `Simulation` rather than on a new one built from the state.
    /// With `share_inflation` the packing's inflation comes from [`crate::inflation::shared`]
    /// instead (on a `Simulation` of its own, FIRE starting from the packing's largest time
    /// step); the task counts its force evaluations in its result whether or not it computed
    /// it, and in its cost only if it did.
    fn inflate(&mut self, sink: &mut dyn TaskSink) -> PhaseResult<Option<PhaseReport>> {
        sink.event(TaskEvent::PhaseStarted {
            phase: Phase::Inflate,
            done: 0,
            total: 0,
        });
        let (inflate_by, rin) = (self.ckpt.spec.protocol.inflate, self.rin0);
        let report = if self.ckpt.spec.protocol.share_inflation {
            let spec = &self.ckpt.spec;
            let (inflated, computed) = crate::inflation::shared(self.sim.state(), &spec.sim, inflate_by, rin, &spec.fire)?;
            self.sim = self.stepping.simulation(inflated.state.clone(), self.sim.params().clone())?;
            self.count(inflated.force_evaluations);
            if computed {
                self.meter.minimize(CostPhase::Inflate, inflated.force_evaluations);
            }
            inflated.report
        } else {
            let Self { sim, ckpt, meter, .. } = self;
            let (fire, result) = (&ckpt.spec.fire, &mut ckpt.result);
            let mut relax = |sim: &mut Simulation, ftol| minimize_counted(sim, fire, ftol, result, meter, CostPhase::Inflate);
            crate::inflation::inflate(sim, inflate_by, rin, fire.ftol, &mut relax)?
        };
        self.ckpt.result.inflate = Some(FireSummary::from(&report));
        self.ckpt.reference = Some(Positions::of(&mut self.sim)?);
        Ok(Some(PhaseReport::Inflated {
            minimize: Self::summary(&report),
        }))
    }

    fn drive(&self) -> Result<OscillatingDrive, SimError> {
        let origin = self.sim.state().step - self.ckpt.phase_step;
        OscillatingDrive::from_period(self.rin0, self.ckpt.spec.protocol.amplitude, self.timing.period, self.timing.dt, origin)
    }

    /// Drives until `total` phase steps, checkpointing on the way; `None` when interrupted.
    fn drive_to(&mut self, total: u64, sink: &mut dyn TaskSink) -> PhaseResult<Option<()>> {
        let drive = self.drive()?;
        let every = self.ckpt.spec.checkpoint_every.max(1);
        let phase = self.ckpt.phase.clone();
        while self.ckpt.phase_step < total {
            let chunk = (every - self.ckpt.phase_step % every).min(total - self.ckpt.phase_step);
            let observe_every = sink.observe_every().map(|e| e.max(1));
            let mut watch = Watch {
                phase: &phase,
                every: observe_every,
                observe: &mut |p, sim| sink.observe(p, sim),
                loads: None,
            };
            advance(&mut self.sim, self.stepping, &drive, chunk, &mut watch)?;
            self.ckpt.phase_step += chunk;
            self.drove(chunk);
            sink.event(TaskEvent::Steps {
                done: self.ckpt.phase_step,
                total,
            });
            if self.ckpt.phase_step < total && self.ckpt.phase_step.is_multiple_of(every) {
                self.save(sink)?;
                if sink.stop_requested() {
                    return Ok(None);
                }
            }
        }
        Ok(Some(()))
    }

    fn stop_drive(&mut self) -> Result<(), SimError> {
        let r = self.rin0;
        self.sim.set_inner_wall(r, 0.0)
    }

    fn train(&mut self, block: u32, sink: &mut dyn TaskSink) -> PhaseResult<Option<PhaseReport>> {
        let total = self.timing.steps_per_period * u64::from(self.ckpt.spec.protocol.train_cycles);
        sink.event(TaskEvent::PhaseStarted {
            phase: Phase::Train { block },
            done: self.ckpt.phase_step,
            total,
        });
        if self.ckpt.phase_step == 0 {
            self.sim.setup_forces()?;
        }
        if self.drive_to(total, sink)?.is_none() {
            return Ok(None);
        }
        self.stop_drive()?;
        let report = self.relax(None)?;
        let reference = self.ckpt.reference.as_ref().expect("training follows an equilibrium");
        let (max_displacement, rms_displacement) = reference.distance(self.sim.state());
        let activity = reference.activity(self.sim.state());
        self.ckpt.reference = Some(Positions::of(&mut self.sim)?);
        self.ckpt.result.training.push(TrainRecord {
            block,
            max_displacement,
            rms_displacement,
            activity,
            fire: FireSummary::from(&report),
        });
        Ok(Some(PhaseReport::Trained {
            block,
            max_displacement,
            rms_displacement,
            minimize: Self::summary(&report),
        }))
    }

    fn inner_contacts(&mut self) -> Result<u32, SimError> {
        self.sim.compute_forces(ForceMode::Conservative)?;
        Ok(self.sim.wall_loads().inner.contacts)
    }

    fn measure(&mut self, sink: &mut dyn TaskSink) -> PhaseResult<Option<PhaseReport>> {
        let p = self.ckpt.spec.protocol.clone();
        let spp = self.timing.steps_per_period;
        let total = spp * u64::from(p.measure_cycles);
        let start = spp * u64::from(p.transient_cycles);
        let m = self.timing.sample_every;
        let n_samples = (total - start) / m;
        let every = self.ckpt.spec.checkpoint_every.max(1);
        let reference = self.ckpt.reference.clone().expect("measurement follows an equilibrium");
        sink.event(TaskEvent::PhaseStarted {
            phase: Phase::Measure,
            done: self.ckpt.phase_step,
            total,
        });
        if self.ckpt.phase_step == 0 {
            let reference_contacts = self.inner_contacts()?;
            // Snapshot samples: K distinct indices drawn from the seed, in increasing order.
            let mut rng = kappa_sim::rng::Rng::new(self.ckpt.spec.seed ^ 0x5354_4154_494f_4e41);
            let mut picks: Vec<u64> = Vec::new();
            let k = u64::from(p.stationarity_snapshots).min(n_samples);
            while (picks.len() as u64) < k {
                let s = ((rng.uniform() * n_samples as f64) as u64).min(n_samples - 1);
                if !picks.contains(&s) {
                    picks.push(s);
                }
            }
            picks.sort_unstable();
            let lock_in = LockInParams {
                omega: self.ckpt.spec.omega,
                t_c: self.timing.t_c,
                t_origin: 0.0,
                r_out: self.sim.state().r_out,
                bands: BandSpec::Uniform {
                    count: self.ckpt.spec.bands,
                    chi_inner: self.rin0 / self.sim.state().r_out,
                },
            };
            self.ckpt.measure = MeasureProgress {
                snapshot_steps: picks.iter().map(|s| start + s * m).collect(),
                snapshots: Vec::new(),
                profile: Some(ProfileBuilder::new(&reference.x, &reference.y, lock_in)?),
                period: PeriodAcc::default(),
                periods: Vec::new(),
                min_contacts: u32::MAX,
                reference_contacts,
                strobe: None,
            };
            self.ckpt.result.reference_inner_contacts = reference_contacts;
            self.sim.setup_forces()?;
        }
        let ids = IdMap::new(&reference.id)?;
        let small = self.sim.state().radius.iter().copied().fold(f64::INFINITY, f64::min);
        let (mut bx, mut by) = (Vec::new(), Vec::new());
        let drive = self.drive()?;
        let phase = Phase::Measure;
        let origin = drive.origin_step;
        let mut step = self.ckpt.phase_step;
        loop {
            if step >= start && (step - start).is_multiple_of(m) && step < total {
                let st = self.sim.state();
                ids.reorder_points(&st.id, |row| st.position(row), &mut bx, &mut by)?;
                let profile = self.ckpt.measure.profile.as_mut().expect("set up at the start of the measurement");
                profile.add_sample(step as f64 * self.timing.dt, &bx, &by)?;
                if self.ckpt.measure.snapshot_steps.contains(&step) {
                    self.ckpt.measure.snapshots.push(st.clone());
                }
            }
            // The stroboscopic comparison at each analysed period's end, the last included.
            if step >= start && (step - start).is_multiple_of(spp) {
                if step == total {
                    let st = self.sim.state();
                    ids.reorder_points(&st.id, |row| st.position(row), &mut bx, &mut by)?;
                }
                let strobe = Strobe { x: bx.clone(), y: by.clone() };
                if let Some(earlier) = self.ckpt.measure.strobe.replace(strobe) {
                    let period = self.ckpt.result.stroboscopic.len() as u32;
                    let record = reference.stroboscopic(&earlier, &bx, &by, small, period, step);
                    self.ckpt.result.stroboscopic.push(record);
                }
            }
            if step == total {
                break;
            }
            // On to the next sample, checkpoint, progress report or the end, whichever is first.
            let next_sample = if step < start { start } else { step + m - (step - start) % m };
            let to = next_sample
                .min((step / every + 1) * every)
                .min((step / PROGRESS_EVERY + 1) * PROGRESS_EVERY)
                .min(total);
            // Each step's inner-wall contacts, once past the transient (`to <= start` before).
            let mp = &mut self.ckpt.measure;
            let mut wall = |state_step: u64, loads: &WallLoads| {
                let s = state_step - origin;
                let inner = loads.inner;
                mp.min_contacts = mp.min_contacts.min(inner.contacts);
                mp.period.add(inner.contacts, inner.normal);
                if (s - start).is_multiple_of(spp) {
                    let record = mp.period.finish(mp.periods.len() as u32);
                    mp.periods.push(record);
                    mp.period = PeriodAcc::default();
                }
            };
            let observe_every = sink.observe_every().map(|e| e.max(1));
            let mut watch = Watch {
                phase: &phase,
                every: observe_every,
                observe: &mut |p, sim| sink.observe(p, sim),
                loads: if to > start { Some(&mut wall) } else { None },
            };
            advance(&mut self.sim, self.stepping, &drive, to - step, &mut watch)?;
            self.drove(to - step);
            step = to;
            if step.is_multiple_of(PROGRESS_EVERY) {
                sink.event(TaskEvent::Steps { done: step, total });
            }
            if step < total && step.is_multiple_of(every) {
                self.ckpt.phase_step = step;
                self.save(sink)?;
                if sink.stop_requested() {
                    return Ok(None);
                }
            }
        }
        self.ckpt.phase_step = total;
        let mp = std::mem::take(&mut self.ckpt.measure);
        let measured = mp.profile.as_ref().expect("set up at the start of the measurement").finish()?;
        let record = ProfileRecord::from_measured(&measured);
        let fundamental = record.radial.norm();
        let harmonic_ratio = record.radial_2w.norm() / fundamental;
        let azimuthal_ratio = record.azimuthal.norm() / fundamental;
        self.ckpt.result.profiles = Some(record);
        self.ckpt.result.periods = mp.periods;
        self.ckpt.result.harmonic_ratio = harmonic_ratio;
        self.ckpt.result.azimuthal_ratio = azimuthal_ratio;
        let reference_contacts = mp.reference_contacts;
        let min_contacts = if mp.min_contacts == u32::MAX { reference_contacts } else { mp.min_contacts };
        // The snapshots stay for the stationarity phases; the lock-in sums are done with.
        self.ckpt.measure = MeasureProgress {
            snapshot_steps: mp.snapshot_steps,
            snapshots: mp.snapshots,
            reference_contacts,
            min_contacts,
            ..MeasureProgress::default()
        };
        // The wall back at its rest radius: the state after the measurement is not used again.
        self.stop_drive()?;
        Ok(Some(PhaseReport::Measured {
            min_inner_contacts: min_contacts,
            reference_inner_contacts: reference_contacts,
            harmonic_ratio,
            azimuthal_ratio,
        }))
    }

    fn stationarity(&mut self, snapshot: u32, sink: &mut dyn TaskSink) -> PhaseResult<Option<PhaseReport>> {
        sink.event(TaskEvent::PhaseStarted {
            phase: Phase::Stationarity { snapshot },
            done: 0,
            total: 0,
        });
        let state = self.ckpt.measure.snapshots[snapshot as usize].clone();
        let measure_step = self.ckpt.measure.snapshot_steps[snapshot as usize];
        let params = self.sim.params().clone();
        self.sim = self.stepping.simulation(state, params)?;
        // "Stopping the oscillations at any point": the wall returns to its rest radius and the
        // packing is minimized; it must come back to the reference equilibrium.
        self.stop_drive()?;
        let report = self.relax(None)?;
        let reference = self.ckpt.reference.as_ref().expect("stationarity follows the measurement");
        let (max_distance, rms_distance) = reference.distance(self.sim.state());
        let activity = reference.activity(self.sim.state());
        let drive_phase = (2.0 * PI * measure_step as f64 / self.timing.steps_per_period as f64) % (2.0 * PI);
        self.ckpt.result.stationarity.push(StationarityRecord {
            snapshot,
            measure_step,
            drive_phase,
            max_distance,
            rms_distance,
            activity,
            fire: FireSummary::from(&report),
        });
        Ok(Some(PhaseReport::StationarityChecked {
            snapshot,
            max_distance,
            minimize: Self::summary(&report),
        }))
    }

    fn finish(&mut self) -> TaskResult {
        let mut result = self.ckpt.result.clone();
        if let Phase::Done(outcome) = &self.ckpt.phase {
            result.outcome = outcome.clone();
        }
        if result.outcome == Outcome::Completed
            && result.fits.is_empty()
            && let Some(profiles) = &result.profiles
        {
            let data = profiles.radial_data();
            for name in &self.ckpt.spec.models {
                let fit = kappa_analysis::fit_model(&data, *name, self.ckpt.spec.omega, &self.ckpt.spec.fit_settings());
                if !fit.converged {
                    result.flags.push(Flag::FitNotConverged {
                        model: name.name().to_owned(),
                        notes: fit.notes.join("; "),
                    });
                }
                result.fits.push(fit);
            }
        }
        result
    }
}

/// Running figures of the inner wall over one period.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PeriodAcc {
    steps: u64,
    min_c: u32,
    max_c: u32,
    min_f: f64,
    max_f: f64,
    sum_f: f64,
}

impl PeriodAcc {
    fn add(&mut self, contacts: u32, force: f64) {
        if self.steps == 0 {
            (self.min_c, self.max_c, self.min_f, self.max_f) = (contacts, contacts, force, force);
        }
        self.min_c = self.min_c.min(contacts);
        self.max_c = self.max_c.max(contacts);
        self.min_f = self.min_f.min(force);
        self.max_f = self.max_f.max(force);
        self.sum_f += force;
        self.steps += 1;
    }

    fn finish(&self, period: u32) -> PeriodRecord {
        PeriodRecord {
            period,
            min_inner_contacts: self.min_c,
            max_inner_contacts: self.max_c,
            min_inner_force: self.min_f,
            max_inner_force: self.max_f,
            mean_inner_force: self.sum_f / self.steps.max(1) as f64,
        }
    }
}
