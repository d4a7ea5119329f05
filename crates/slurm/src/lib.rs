//! Running a sweep on a Slurm cluster with job arrays, sharing the store of `kappa-runner`.
//!
//! A submission is one job array for the packings, one job array per point of the sweep for
//! the protocol tasks, and one job for the summary and the report. A task array is indexed like
//! the array that prepares its packings (element `i` of every task array runs the task of the
//! packing at element `i`), so `--dependency=aftercorr` starts each task as soon as its own
//! seed's packing is done. The manifest (array, index -> content id) is written atomically
//! before anything is submitted; the Slurm job ids are recorded in
//! `RESULTS/slurm/submissions.json`. Each array element is a [`run_element`] call, which claims
//! its job in the store exactly as the local runner does, so Slurm workers and `kappa run`
//! can share one results directory.
//!
//! Nothing here decides completion: a job is done when its file is in the store. Slurm's view
//! (`squeue`, `sacct`) only says what is queued or running, and so what must not be submitted
//! again.

pub mod element;
pub mod error;
pub mod manifest;
pub mod plan;
pub mod queue;
pub mod status;
pub mod submit;

pub use element::{ElementOutcome, array_index, run_element};
pub use error::SlurmError;
pub use manifest::{
    ArrayKind, Dependency, Manifest, PlannedArray, SLURM_FORMAT_VERSION, Submission, Submissions, SubmittedArray, Upstream, read_manifest, read_submissions,
    slurm_dir,
};
pub use plan::{Finished, finished, index_list, plan_arrays};
pub use queue::{SlurmKey, SlurmState, live_jobs, parse_sacct, parse_squeue, sacct, squeue};
pub use status::{JobLine, JobView, StoreFacts, SweepStatus, cancel, live_submitted, merge_view, status};
pub use submit::{SubmitOptions, SubmitReport, sh_quote, submit};

#[cfg(test)]
mod tests;
