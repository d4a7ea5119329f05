//! The measurement protocol of one (seed, omega) task, as a serializable state machine.
//!
//! docs/physics.md §6: inflate the inner wall and equilibrate; train in `B` blocks (drive, then
//! equilibrate, recording how far each new equilibrium is from the previous one); measure
//! from the last equilibrium; minimize from `K` snapshots taken at random phases of the
//! measurement and check that each returns to the reference. [`phase`] holds the states and
//! the one pure transition function; the driver that runs each phase on the simulator builds
//! on it.

// `!(x <= tol)` and `!(x > 0.0)` are used on purpose: they are true for NaN, which must fail
// every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cost;
pub mod driver;
mod inflation;
pub mod params;
pub mod phase;
pub mod positions;
pub mod records;
pub mod statics;
pub mod stepping;

pub use cost::{CostMeter, CostPhase, JobCost, PhaseCost};
pub use driver::{CHECKPOINT_FORMAT, Checkpoint, Positions, Strobe, TaskEnd, TaskError, TaskEvent, TaskRunner, TaskSink, TaskSpec, Timing};
pub use params::{ProtocolParams, ProtocolParamsError};
pub use phase::{Failure, Flag, MinimizeSummary, Outcome, Phase, PhaseReport, Transition, TransitionError, fail, next};
pub use records::{FitRecord, ProfileRecord, StaticFitRecord, StaticRecord, StroboscopicRecord, TaskResult};
pub use statics::{StaticError, StaticOutcome, StaticParams, run_static, static_result};
pub use stepping::Stepping;
