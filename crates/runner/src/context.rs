//! What every job of a run shares: the options, the events the runner emits, the context a
//! job runs in, and the labels and index entries it records.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use kappa_store::Provenance;
use kappa_sweep::expand::{ProtocolTask, TaskGraph};
use kappa_sweep::validate::LoadedSweep;

use crate::store::{IndexEntry, JobKind, JobStatus, Store, StoreError, now_unix};

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The results directory.
    pub results: PathBuf,
    /// Jobs at once (0: the sweep file's `execution.jobs`, and if that is 0, one per core).
    pub jobs: usize,
    /// Run failed tasks again.
    pub retry_failed: bool,
    /// Set to stop gracefully: running tasks stop at their next checkpoint, nothing new starts.
    pub stop: Arc<AtomicBool>,
}

/// What the runner reports while it works.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEvent {
    /// The plan: how many jobs, how many already done.
    Planned {
        /// Packing jobs.
        packings: usize,
        /// Protocol tasks.
        tasks: usize,
        /// Jobs already done.
        done: usize,
    },
    /// A job started (or resumed).
    Started {
        /// Kind.
        kind: JobKind,
        /// Content id.
        id: String,
        /// Human label.
        label: String,
    },
    /// A task's progress.
    Progress {
        /// Content id.
        id: String,
        /// Phase name.
        phase: String,
        /// Steps done in the phase.
        done: u64,
        /// Steps of the phase.
        total: u64,
    },
    /// A job ended.
    Finished {
        /// Kind.
        kind: JobKind,
        /// Content id.
        id: String,
        /// Human label.
        label: String,
        /// How it ended.
        status: JobStatus,
        /// Why, for failures and interruptions.
        message: Option<String>,
    },
    /// Something the user should know that changes nothing (results made by another kappa).
    Notice {
        /// The message.
        message: String,
    },
    /// Another runner holds a job; this one waits for it.
    Waiting {
        /// Content id.
        id: String,
        /// Who holds it and since when, with its last heartbeat, as far as the store says.
        holder: String,
    },
}

/// The source commit this kappa was built from (kappa-store's `build.rs`).
pub use kappa_store::layout::build_commit as git_commit;

pub fn label_task(t: &ProtocolTask) -> String {
    let mut s = if t.params.experiment.is_dynamic() {
        format!("seed {}, omega {}", t.seed, t.omega)
    } else {
        format!("seed {}, static", t.seed)
    };
    for (k, v) in &t.axes {
        s.push_str(&format!(", {k} {v}"));
    }
    s
}

/// A job's context: the graph, the store, the options, the sweep, where events go, and the
/// provenance its files carry.
pub struct Ctx<'a> {
    pub graph: &'a TaskGraph,
    pub store: &'a Store,
    pub opts: &'a RunOptions,
    pub loaded: &'a LoadedSweep,
    pub on_event: &'a (dyn Fn(RunEvent) + Sync),
    pub provenance: Provenance,
}

/// When one job (a packing, a task, the summary) started: the time of day its file records
/// and a monotonic clock for its duration, so each file's times are its own job's, not the
/// run's.
pub struct JobClock {
    started_unix: f64,
    start: Instant,
    cpu: f64,
}

impl JobClock {
    /// Starts the clock now.
    pub fn start() -> Self {
        Self {
            started_unix: now_unix(),
            start: Instant::now(),
            cpu: kappa_protocol::cost::job_cpu_seconds(),
        }
    }

    /// Wall-clock time since the start \[s\].
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// CPU time of the calling thread (and of its pool's) since the start \[s\]; meaningful
    /// on the thread that started the clock.
    pub fn cpu_elapsed(&self) -> f64 {
        kappa_protocol::cost::job_cpu_seconds() - self.cpu
    }

    /// The run's provenance with this job's `started_unix`, `finished_unix` (now) and
    /// `wall_seconds` (elapsed on the monotonic clock).
    pub fn provenance(&self, run: &Provenance) -> Provenance {
        Provenance {
            started_unix: self.started_unix,
            finished_unix: now_unix(),
            wall_seconds: self.start.elapsed().as_secs_f64(),
            ..run.clone()
        }
    }
}

/// "pid 4242 on node7 since 2026-12-24T14:03:11Z, last heartbeat 12 s ago".
pub fn describe_holder(store: &Store, kind: JobKind, id: &str) -> String {
    let Some(h) = store.holder(kind, id) else {
        return "a process that has not recorded itself yet".into();
    };
    let mut s = format!("pid {} on {} since {}", h.pid, h.host, utc_time(h.since_unix));
    if let Some(job) = &h.slurm_job {
        s.push_str(&format!(" (Slurm job {job})"));
    }
    if let Some(age) = store.heartbeat_age(kind, id) {
        s.push_str(&format!(", last heartbeat {age:.0} s ago"));
    }
    s
}

/// RFC 3339 time (UTC, seconds) of a Unix time.
fn utc_time(unix: f64) -> String {
    let t = std::time::UNIX_EPOCH + Duration::from_secs_f64(unix.max(0.0));
    humantime::format_rfc3339_seconds(t).to_string()
}

pub(crate) fn entry(kind: JobKind, status: JobStatus, label: &str, phase: &str, flags: u32, error: Option<String>) -> IndexEntry {
    IndexEntry {
        kind,
        status,
        label: label.to_owned(),
        phase: phase.to_owned(),
        flags,
        updated_unix: now_unix(),
        error,
    }
}

/// Errors that stop a run (a failing task does not: it is recorded and the rest continue).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The store.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The sweep file.
    #[error(transparent)]
    Sweep(#[from] kappa_sweep::SweepErrors),
}
