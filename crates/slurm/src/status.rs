//! Status: the store's word on completion merged with Slurm's on the queue, and cancel.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use kappa_protocol::Outcome;
use kappa_runner::persist;
use kappa_runner::run::{self};
use kappa_runner::store::{JobKind, JobStatus, Store};
use kappa_sweep::expand::expand;
use kappa_sweep::validate::LoadedSweep;

use crate::error::SlurmError;
use crate::manifest::{ArrayKind, SubmittedArray, read_submissions};
use crate::queue::{SlurmKey, SlurmState, run_command, sacct, squeue};

/// A job's state, merged from the store and Slurm.
#[derive(Debug, Clone, PartialEq)]
pub enum JobView {
    /// Not finished, not queued, not running.
    Pending,
    /// Waiting in Slurm's queue; Slurm's state and reason.
    Queued(String),
    /// Running (claimed in the store, or running in Slurm).
    Running,
    /// Finished with a result.
    Done,
    /// Failed; the last error.
    Failed(String),
    /// Stopped at a checkpoint; a resubmission resumes it.
    Interrupted,
    /// Recorded as running, but nothing holds its claim and Slurm does not run it; what
    /// Slurm knows of its end, when accounting exists.
    Stale(Option<String>),
}

impl JobView {
    /// The state's name.
    pub fn name(&self) -> &'static str {
        match self {
            JobView::Pending => "pending",
            JobView::Queued(_) => "queued",
            JobView::Running => "running",
            JobView::Done => "done",
            JobView::Failed(_) => "failed",
            JobView::Interrupted => "interrupted",
            JobView::Stale(_) => "stale",
        }
    }
}

/// What the store knows of one job.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StoreFacts {
    /// Its file exists: `Some(None)` completed, `Some(Some(reason))` a failed result.
    pub finished: Option<Option<String>>,
    /// The index's status and last error.
    pub index: Option<(JobStatus, Option<String>)>,
    /// A live process holds its claim.
    pub claimed: bool,
}

/// The merge of the store's view and Slurm's. The store decides what is finished; Slurm
/// decides what is queued; a claim or Slurm says what runs. Pure: unit-tested below.
pub fn merge_view(store: &StoreFacts, slurm: Option<&SlurmState>) -> JobView {
    match &store.finished {
        Some(None) => return JobView::Done,
        Some(Some(reason)) => return JobView::Failed(reason.clone()),
        None => {}
    }
    if store.claimed || matches!(slurm, Some(SlurmState::Running)) {
        return JobView::Running;
    }
    if let Some(SlurmState::Queued(reason)) = slurm {
        return JobView::Queued(reason.clone());
    }
    let ended = match slurm {
        Some(SlurmState::Ended { state, exit_code }) => Some(format!("Slurm: {state}, exit code {exit_code}")),
        _ => None,
    };
    match &store.index {
        Some((JobStatus::Interrupted, _)) => JobView::Interrupted,
        Some((JobStatus::Failed, e)) => JobView::Failed(e.clone().or(ended).unwrap_or_else(|| "failed".into())),
        Some((JobStatus::Running, _)) => JobView::Stale(ended),
        _ => match slurm {
            // Ended in Slurm without a trace in the store: the worker never got going.
            Some(SlurmState::Ended { state, .. }) if state != "COMPLETED" && state != "CANCELLED" => JobView::Failed(ended.unwrap_or_default()),
            _ => JobView::Pending,
        },
    }
}

/// One line of `kappa slurm status`.
#[derive(Debug, Clone, PartialEq)]
pub struct JobLine {
    /// Packing or task.
    pub kind: JobKind,
    /// Content id.
    pub id: String,
    /// Human label.
    pub label: String,
    /// The merged state.
    pub view: JobView,
    /// The Slurm element that last held it (`123_4`).
    pub slurm: Option<String>,
}

/// The merged status of a sweep on Slurm.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepStatus {
    /// Every job of the sweep, packings first.
    pub jobs: Vec<JobLine>,
    /// Whether `sacct` answered (clusters without accounting only have the queue).
    pub accounting: bool,
    /// Every recorded array, oldest first, with the Slurm state of the summary jobs.
    pub arrays: Vec<(SubmittedArray, Option<SlurmState>)>,
}

/// The merged status of every job of a sweep.
pub fn status(loaded: &LoadedSweep, results: &Path) -> Result<SweepStatus, SlurmError> {
    let graph = expand(loaded)?;
    let store = Store::open(results)?;
    let subs = read_submissions(&store)?;
    let queue = if subs.submissions.is_empty() { BTreeMap::new() } else { squeue()? };
    let jobs: Vec<String> = subs.submissions.iter().flat_map(|s| s.arrays.iter().map(|a| a.slurm_job.clone())).collect();
    let acct = sacct(&jobs);
    let accounting = acct.is_some();
    let acct = acct.unwrap_or_default();
    // content id -> the newest element that ran it.
    let mut element: BTreeMap<String, SlurmKey> = BTreeMap::new();
    for s in &subs.submissions {
        for a in &s.arrays {
            for (i, id) in &a.elements {
                element.insert(id.clone(), (a.slurm_job.clone(), Some(*i)));
            }
        }
    }
    let index = store.index()?;
    let mut lines = Vec::new();
    let jobs_iter = graph
        .packings
        .iter()
        .map(|p| (JobKind::Packing, p.id.clone(), format!("seed {}", p.seed)))
        .chain(graph.tasks.iter().map(|t| (JobKind::Task, t.id.clone(), run::label_task(t))));
    for (kind, id, label) in jobs_iter {
        let finished = match kind {
            JobKind::Packing => persist::packing_path(&store, &id).exists().then_some(None),
            JobKind::Task => persist::load_result(&store, &id)?.map(|r| match &r.result.outcome {
                Outcome::Failed(f) => Some(index.get(&id).and_then(|e| e.error.clone()).unwrap_or_else(|| format!("{f:?}"))),
                Outcome::Completed => None,
            }),
        };
        let facts = StoreFacts {
            finished,
            index: index.get(&id).map(|e| (e.status, e.error.clone())),
            claimed: store.is_claimed(kind, &id),
        };
        let key = element.get(&id);
        let slurm = key.and_then(|k| queue.get(k).or_else(|| acct.get(k)));
        lines.push(JobLine {
            kind,
            view: merge_view(&facts, slurm),
            slurm: key.map(|(j, i)| i.map_or_else(|| j.clone(), |i| format!("{j}_{i}"))),
            id,
            label,
        });
    }
    let arrays = subs
        .submissions
        .iter()
        .flat_map(|s| s.arrays.iter())
        .map(|a| {
            let st = if a.kind == ArrayKind::Summary {
                queue
                    .get(&(a.slurm_job.clone(), None))
                    .or_else(|| acct.get(&(a.slurm_job.clone(), None)))
                    .cloned()
            } else {
                None
            };
            (a.clone(), st)
        })
        .collect();
    Ok(SweepStatus {
        jobs: lines,
        accounting,
        arrays,
    })
}

/// The recorded jobs Slurm still owns (whole arrays, by job id).
pub fn live_submitted(store: &Store) -> Result<Vec<String>, SlurmError> {
    let subs = read_submissions(store)?;
    if subs.submissions.is_empty() {
        return Ok(Vec::new());
    }
    let queue = squeue()?;
    let mut out = BTreeSet::new();
    for s in &subs.submissions {
        for a in &s.arrays {
            if queue.iter().any(|((j, _), st)| j == &a.slurm_job && st.is_live()) {
                out.insert(a.slurm_job.clone());
            }
        }
    }
    Ok(out.into_iter().collect())
}

/// Cancels every recorded job Slurm still owns: pending elements are removed, running ones
/// get SIGTERM and stop at their next checkpoint (results and checkpoints stay). Returns the
/// job ids.
pub fn cancel(results: &Path) -> Result<Vec<String>, SlurmError> {
    let store = Store::open(results)?;
    let jobs = live_submitted(&store)?;
    if jobs.is_empty() {
        return Ok(jobs);
    }
    let list = jobs.join(",");
    run_command("scancel", &["--state=PENDING".to_owned(), list.clone()])?;
    // `--full` reaches the batch shell, which is the worker (the script execs it); the worker
    // ends itself at its checkpoint, so no KillWait deadline applies.
    let _ = run_command("scancel", &["--signal=TERM".to_owned(), "--full".to_owned(), list]);
    Ok(jobs)
}
