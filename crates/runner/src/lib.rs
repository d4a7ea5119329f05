//! Running a sweep's task graph into a result store: packings first, then every protocol task
//! whose packing is done, then the summary; in parallel, resumable after any kill, safe with
//! several runners (and Slurm array elements) on one store.
//!
//! - [`store`]: the results directory as a shared store: format marker, claims (OS advisory
//!   locks), heartbeats, quarantine, and the index `kappa status` reads.
//! - [`persist`]: packing and result files read and written through the store, sealed
//!   checkpoints.
//! - [`run`](mod@run): the run loop (schedule, workers, events), job registration, the summary.
//! - [`context`]: the options, events and context every job shares.
//! - [`job`]: one packing or one protocol task under its claim; [`sink`]: a running task's
//!   checkpoints, progress and trajectory.
//! - [`plan`]: each sweep's plan, what the report reads of it.
//! - [`estimate`]: what the jobs of a plan will cost, from the stored costs or a calibration,
//!   and the wall time of `J` jobs at once.
//! - [`backfill`]: the affine and annulus moduli added to packings stored without them.

pub mod backfill;
pub mod context;
pub mod estimate;
pub mod job;
pub mod persist;
pub mod plan;
pub mod run;
pub mod sink;
pub mod store;

pub use run::{RunError, RunEvent, RunOptions, RunSummary, collect_results, run, verify_index};
pub use store::{JobKind, JobStatus, Store, StoreError};
