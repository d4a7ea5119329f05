//! Running a sweep: packings first, then every protocol task whose packing is done, then the
//! aggregates; in parallel, resumable after any kill, safe with several runners on one store.
//!
//! Completion is a per-job record written atomically in the store (the packing file, the
//! task's result file), keyed by the job's content id, so a runner that dies loses at most the
//! work since the job's last checkpoint, and the next run picks up exactly what is missing.
//! Claims are OS advisory locks: two runners never run the same job, and a killed runner
//! leaves nothing to unlock by hand.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use kappa_protocol::{Checkpoint, Outcome, TaskEnd, TaskError, TaskEvent, TaskRunner, TaskSink};
use kappa_sim::{Simulation, default_time_step, prepare_packing};

use crate::expand::{PackingTask, ProtocolTask, TaskGraph, expand};
use crate::resolve;
use crate::store::{Claim, IndexEntry, JobKind, JobStatus, Store, StoreError, now_unix};
use crate::validate::LoadedSweep;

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

/// Errors that stop a run (a failing task does not: it is recorded and the rest continue).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The store.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The sweep file.
    #[error(transparent)]
    Sweep(#[from] crate::error::SweepErrors),
}

pub use crate::layout::{PackingRecord, Provenance, StoredResult};

/// Persistence of packings and results: the HDF5 files of [`crate::layout`], written
/// atomically; checkpoints are postcard files beside them.
pub mod persist {
    use super::*;
    use crate::layout;

    /// The packing file's path.
    pub fn packing_path(store: &Store, id: &str) -> PathBuf {
        layout::packing_path(store.root(), id)
    }

    /// The task result's path.
    pub fn result_path(store: &Store, id: &str) -> PathBuf {
        layout::result_path(store.root(), id)
    }

    /// The task checkpoint's path.
    pub fn checkpoint_path(store: &Store, id: &str) -> PathBuf {
        store.job_dir(JobKind::Task, id).join("checkpoint.bin")
    }

    fn layout_err(path: &std::path::Path, e: layout::LayoutError) -> StoreError {
        StoreError::Corrupt {
            path: path.to_owned(),
            message: e.to_string(),
        }
    }

    /// Writes a packing file.
    pub fn save_packing(store: &Store, rec: &PackingRecord, provenance: &Provenance, params_json: &str) -> Result<(), StoreError> {
        let path = packing_path(store, &rec.id);
        layout::write_packing(&path, rec, provenance, params_json).map_err(|e| layout_err(&path, e))
    }

    /// Whether a failure to read a store file means the file is damaged (and is to be set
    /// aside and its job redone) rather than unreadable for a reason of its own: a newer
    /// format is never touched, and an I/O error (permissions, a full disk) is reported.
    fn is_damage(e: &layout::LayoutError) -> bool {
        !matches!(
            e,
            layout::LayoutError::H5(kappa_store::h5::H5Error::NewerFormat { .. } | kappa_store::h5::H5Error::Io { .. })
        )
    }

    /// Reads a file with `read`, checks what it says it is with `identity`, and on damage
    /// (a checksum that fails, a truncated file, another job's file) quarantines it: the
    /// job then reads as not done, so that it runs again.
    fn load_checked<T>(
        store: &Store,
        id: &str,
        path: &std::path::Path,
        read: impl FnOnce(&std::path::Path) -> Result<T, layout::LayoutError>,
        identity: impl FnOnce(&T) -> Option<String>,
    ) -> Result<Option<T>, StoreError> {
        if !path.exists() {
            return Ok(None);
        }
        let reason = match read(path) {
            Ok(v) => match identity(&v) {
                None => return Ok(Some(v)),
                Some(other) => other,
            },
            Err(e) if is_damage(&e) => e.to_string(),
            Err(e) => return Err(layout_err(path, e)),
        };
        store.quarantine(id, path, &reason)?;
        Ok(None)
    }

    /// Reads a packing file, if present and sound (see [`load_result`]).
    pub fn load_packing(store: &Store, id: &str) -> Result<Option<PackingRecord>, StoreError> {
        let path = packing_path(store, id);
        load_checked(
            store,
            id,
            &path,
            |p| layout::read_packing(p).map(|(rec, _, _)| rec),
            |rec| (rec.id != id).then(|| format!("it holds packing {} (seed {}), not {id}", rec.id, rec.seed)),
        )
    }

    /// Writes a task result file.
    pub fn save_result(store: &Store, id: &str, rec: &StoredResult) -> Result<(), StoreError> {
        let path = result_path(store, id);
        layout::write_stored_result(&path, rec).map_err(|e| layout_err(&path, e))
    }

    /// Reads a task result file, if present and sound: its checksum holds (or it predates
    /// checksums) and it is the result of task `id`. A damaged or misplaced file is moved to
    /// `quarantine/` (a store notice says so) and reads as absent, so the task runs again.
    pub fn load_result(store: &Store, id: &str) -> Result<Option<StoredResult>, StoreError> {
        let path = result_path(store, id);
        load_checked(
            store,
            id,
            &path,
            |p| layout::read_stored_result(p),
            |r| (r.result.task_id != id).then(|| format!("it holds the result of task {} (omega {}), not of {id}", r.result.task_id, r.result.omega)),
        )
    }

    /// Magic opening a checkpoint file that carries its task id and checksum.
    const CHECKPOINT_MAGIC: &[u8; 24] = b"kappa checkpoint sha256\n";

    fn checkpoint_digest(id: &str, payload: &[u8]) -> [u8; 32] {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        h.update((id.len() as u64).to_le_bytes());
        h.update(id.as_bytes());
        h.update(payload);
        h.finalize().into()
    }

    /// A checkpoint's bytes as stored: the magic, the SHA-256 of the task id and the payload,
    /// the id's length (u32 LE) and the id, then the payload.
    pub fn seal_checkpoint(id: &str, payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(payload.len() + 64 + id.len());
        out.extend_from_slice(CHECKPOINT_MAGIC);
        out.extend_from_slice(&checkpoint_digest(id, payload));
        out.extend_from_slice(&(id.len() as u32).to_le_bytes());
        out.extend_from_slice(id.as_bytes());
        out.extend_from_slice(payload);
        out
    }

    /// The payload of a stored checkpoint of task `id`, its checksum and id checked; a
    /// checkpoint from before checksums (no magic) is returned as it is, unverified.
    pub fn open_checkpoint<'a>(id: &str, bytes: &'a [u8]) -> Result<(&'a [u8], kappa_store::h5::Integrity), String> {
        let Some(rest) = bytes.strip_prefix(CHECKPOINT_MAGIC.as_slice()) else {
            return Ok((bytes, kappa_store::h5::Integrity::Unverified));
        };
        let truncated = || "truncated checkpoint".to_owned();
        let (digest, rest) = rest.split_at_checked(32).ok_or_else(truncated)?;
        let (len, rest) = rest.split_at_checked(4).ok_or_else(truncated)?;
        let len = u32::from_le_bytes(len.try_into().expect("4 bytes")) as usize;
        let (stored_id, payload) = rest.split_at_checked(len).ok_or_else(truncated)?;
        if stored_id != id.as_bytes() {
            return Err(format!("the checkpoint of task {}, not of {id}", String::from_utf8_lossy(stored_id)));
        }
        if digest != checkpoint_digest(id, payload) {
            return Err("its content does not match its checksum (damaged)".into());
        }
        Ok((payload, kappa_store::h5::Integrity::Verified))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Todo,
    Running,
    Done,
    Failed,
    /// Claimed by another runner; look again later.
    Elsewhere,
    /// Stopped at a checkpoint on request; left to the next run.
    Interrupted,
}

struct Schedule {
    packings: Vec<Slot>,
    tasks: Vec<Slot>,
}

enum Job {
    Packing(usize),
    Task(usize),
}

/// The source commit this kappa was built from (`build.rs`; `None` outside a git checkout).
pub(crate) fn git_commit() -> Option<String> {
    option_env!("KAPPA_GIT_COMMIT").filter(|c| !c.is_empty()).map(str::to_owned)
}

/// Most jobs at once per core: more only adds memory and contention (a job is one task's
/// threads at full speed).
pub const MAX_JOBS_PER_CORE: usize = 4;

pub(crate) fn label_task(t: &ProtocolTask) -> String {
    let mut s = format!("seed {}, omega {}", t.seed, t.omega);
    for (k, v) in &t.axes {
        s.push_str(&format!(", {k} {v}"));
    }
    s
}

/// Runs every job of the sweep that is not done; returns when all are done, failed, or the
/// stop flag is set and the running ones have checkpointed.
pub fn run(loaded: &LoadedSweep, opts: &RunOptions, on_event: &(dyn Fn(RunEvent) + Sync)) -> Result<RunSummary, RunError> {
    let graph = expand(loaded)?;
    let store = Store::open(&opts.results)?;
    store_sweep_copy(loaded, &store)?;
    let leaked = store.remove_leaked_temporaries();
    if leaked > 0 {
        on_event(RunEvent::Notice {
            message: format!("removed {leaked} temporary file(s) left by an interrupted write"),
        });
    }
    let mut schedule = Schedule {
        packings: vec![Slot::Todo; graph.packings.len()],
        tasks: vec![Slot::Todo; graph.tasks.len()],
    };
    let mut done = 0;
    for (i, p) in graph.packings.iter().enumerate() {
        if persist::load_packing(&store, &p.id)?.is_some() {
            schedule.packings[i] = Slot::Done;
            done += 1;
        }
    }
    let this_version = format!("kappa {}", env!("CARGO_PKG_VERSION"));
    let this_commit = git_commit();
    let mut other_code = 0usize;
    for (i, t) in graph.tasks.iter().enumerate() {
        if let Some(r) = persist::load_result(&store, &t.id)? {
            if r.provenance.kappa_version != this_version
                || (this_commit.is_some() && r.provenance.git_commit.is_some() && r.provenance.git_commit != this_commit)
            {
                other_code += 1;
            }
            let failed = matches!(r.result.outcome, Outcome::Failed(_));
            if failed && opts.retry_failed {
                let _ = std::fs::remove_file(persist::result_path(&store, &t.id));
                let _ = std::fs::remove_file(persist::checkpoint_path(&store, &t.id));
            } else {
                schedule.tasks[i] = if failed { Slot::Failed } else { Slot::Done };
                done += 1;
            }
        }
    }
    register_jobs(&graph, &store)?;
    for message in store.take_notices() {
        on_event(RunEvent::Notice { message });
    }
    if other_code > 0 {
        // Identity is the parameters only: results are reused, and the user is told.
        on_event(RunEvent::Notice {
            message: format!(
                "{other_code} finished task(s) were made by another kappa version or commit; they are reused (a task's identity is its parameters; `kappa explain` shows each one's provenance)"
            ),
        });
    }
    on_event(RunEvent::Planned {
        packings: graph.packings.len(),
        tasks: graph.tasks.len(),
        done,
    });
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let asked = match (opts.jobs, loaded.file.execution.jobs) {
        (0, 0) => cores,
        (0, j) => j as usize,
        (j, _) => j,
    };
    let jobs = asked.min(MAX_JOBS_PER_CORE * cores);
    if jobs < asked {
        on_event(RunEvent::Notice {
            message: format!("{asked} jobs at once asked for; running {jobs} ({MAX_JOBS_PER_CORE} per core on {cores} cores)"),
        });
    }
    let shared = (Mutex::new(schedule), Condvar::new());
    let provenance = Provenance {
        kappa_version: format!("kappa {}", env!("CARGO_PKG_VERSION")),
        git_commit: git_commit(),
        host: crate::store::host_name(),
        sweep_file: loaded.path.display().to_string(),
        sweep_text: loaded.text.clone(),
        started_unix: now_unix(),
        finished_unix: 0.0,
        wall_seconds: 0.0,
    };
    let ctx_provenance = provenance.clone();
    let ctx = Ctx {
        graph: &graph,
        store: &store,
        opts,
        loaded,
        on_event,
        provenance,
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| worker(&ctx, &shared));
        }
    });
    let schedule = shared.0.into_inner().unwrap_or_else(|e| e.into_inner());
    write_summary(&graph, &store, &ctx_provenance)?;
    for message in store.take_notices() {
        on_event(RunEvent::Notice { message });
    }
    Ok(RunSummary {
        packings_done: schedule.packings.iter().filter(|s| **s == Slot::Done).count(),
        tasks_done: schedule.tasks.iter().filter(|s| **s == Slot::Done).count(),
        tasks_failed: schedule.tasks.iter().filter(|s| **s == Slot::Failed).count(),
        tasks_interrupted: schedule.tasks.iter().filter(|s| **s == Slot::Interrupted).count(),
        packings: graph.packings.len(),
        tasks: graph.tasks.len(),
        stopped: opts.stop.load(Ordering::SeqCst),
    })
}

/// Keeps the sweep's text as `sweeps/<name>.toml` in the store (the name is one safe path
/// component, and the path is checked to stay inside the store).
pub(crate) fn store_sweep_copy(loaded: &LoadedSweep, store: &Store) -> Result<(), StoreError> {
    let path = store.contained(&store.root().join("sweeps").join(format!("{}.toml", loaded.name())))?;
    kappa_store::write_atomic(&path, loaded.text.as_bytes()).map_err(|e| StoreError::Corrupt {
        path: path.clone(),
        message: e.to_string(),
    })
}

/// Adds a pending index entry for every job of `graph` the index does not know yet, and
/// records as finished every job whose result file is there while the index says otherwise and
/// nobody holds its claim: results merged or copied in from elsewhere (ids are content
/// hashes), or a store cloned with its index.
pub(crate) fn register_jobs(graph: &TaskGraph, store: &Store) -> Result<(), StoreError> {
    let known = store.index()?;
    let unsettled = |kind: JobKind, id: &str| match known.get(id) {
        None => true,
        Some(e) => !matches!(e.status, JobStatus::Done | JobStatus::Failed) && !store.is_claimed(kind, id),
    };
    let packing_done: Vec<bool> = graph
        .packings
        .iter()
        .map(|p| unsettled(JobKind::Packing, &p.id) && matches!(persist::load_packing(store, &p.id), Ok(Some(_))))
        .collect();
    let task_outcome: Vec<Option<(JobStatus, u32, Option<String>)>> = graph
        .tasks
        .iter()
        .map(|t| match unsettled(JobKind::Task, &t.id).then(|| persist::load_result(store, &t.id)) {
            Some(Ok(Some(r))) => Some(match &r.result.outcome {
                Outcome::Failed(f) => (JobStatus::Failed, r.result.flags.len() as u32, Some(format!("{f:?}"))),
                _ => (JobStatus::Done, r.result.flags.len() as u32, None),
            }),
            _ => None,
        })
        .collect();
    store.update_index(|index| {
        for (p, done) in graph.packings.iter().zip(packing_done) {
            let entry = IndexEntry {
                kind: JobKind::Packing,
                status: if done { JobStatus::Done } else { JobStatus::Pending },
                label: format!("seed {}", p.seed),
                phase: if done { "done" } else { "packing" }.into(),
                flags: 0,
                updated_unix: now_unix(),
                error: None,
            };
            if done {
                index.insert(p.id.clone(), entry);
            } else {
                index.entry(p.id.clone()).or_insert(entry);
            }
        }
        for (t, outcome) in graph.tasks.iter().zip(task_outcome) {
            let finished = outcome.is_some();
            let (status, flags, error) = outcome.unwrap_or((JobStatus::Pending, 0, None));
            let entry = IndexEntry {
                kind: JobKind::Task,
                status,
                label: label_task(t),
                phase: if finished { "done" } else { "pending" }.into(),
                flags,
                updated_unix: now_unix(),
                error,
            };
            if finished {
                index.insert(t.id.clone(), entry);
            } else {
                index.entry(t.id.clone()).or_insert(entry);
            }
        }
    })
}

/// Makes the index say what the files say: rebuilt from the sweeps kept in the store when it
/// is missing or was damaged, and every job it records as finished checked against its file
/// ([`persist::load_result`], [`persist::load_packing`]: a damaged file is quarantined and
/// its job marked pending). For `kappa status`, which reads nothing else.
/// Returns how many finished jobs' files predate checksums (read, but not verifiable).
pub fn verify_index(store: &Store) -> Result<usize, RunError> {
    let index = store.index()?;
    if index.is_empty() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(store.root().join("sweeps"))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        for f in files {
            register_jobs(&expand(&crate::validate::load(&f)?)?, store)?;
        }
    }
    let mut unverified = 0;
    for (id, e) in store.index()? {
        if matches!(e.status, JobStatus::Done | JobStatus::Failed) {
            let (sound, path) = match e.kind {
                JobKind::Task => (persist::load_result(store, &id)?.is_some(), persist::result_path(store, &id)),
                JobKind::Packing => (persist::load_packing(store, &id)?.is_some(), persist::packing_path(store, &id)),
            };
            let checksummed = || {
                kappa_store::h5::H5Reader::open(&path, u64::from(crate::id::STORE_FORMAT_VERSION))
                    .and_then(|r| r.root())
                    .is_ok_and(|root| root.has_attr(kappa_store::h5::DIGEST_ATTR))
            };
            if sound && !checksummed() {
                unverified += 1;
            }
        }
    }
    Ok(unverified)
}

/// What a run achieved.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Packings in the sweep.
    pub packings: usize,
    /// Packings done.
    pub packings_done: usize,
    /// Tasks in the sweep.
    pub tasks: usize,
    /// Tasks done.
    pub tasks_done: usize,
    /// Tasks failed.
    pub tasks_failed: usize,
    /// Tasks stopped at a checkpoint (resumed by the next run).
    pub tasks_interrupted: usize,
    /// Whether the run was stopped before the end.
    pub stopped: bool,
}

pub(crate) struct Ctx<'a> {
    pub(crate) graph: &'a TaskGraph,
    pub(crate) store: &'a Store,
    pub(crate) opts: &'a RunOptions,
    pub(crate) loaded: &'a LoadedSweep,
    pub(crate) on_event: &'a (dyn Fn(RunEvent) + Sync),
    pub(crate) provenance: Provenance,
}

fn next_job(graph: &TaskGraph, s: &mut Schedule) -> Option<Job> {
    // Tasks whose packing is done first (they free the packing's seed soonest), then packings.
    for (i, t) in graph.tasks.iter().enumerate() {
        if s.tasks[i] == Slot::Todo {
            let p = graph.packings.iter().position(|p| p.id == t.packing_id).expect("every task has its packing");
            if s.packings[p] == Slot::Done {
                s.tasks[i] = Slot::Running;
                return Some(Job::Task(i));
            }
        }
    }
    for i in 0..s.packings.len() {
        if s.packings[i] == Slot::Todo {
            s.packings[i] = Slot::Running;
            return Some(Job::Packing(i));
        }
    }
    None
}

fn worker(ctx: &Ctx<'_>, shared: &(Mutex<Schedule>, Condvar)) {
    let (lock, cvar) = shared;
    loop {
        if ctx.opts.stop.load(Ordering::SeqCst) {
            cvar.notify_all();
            return;
        }
        let job = {
            let mut s = lock.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if let Some(job) = next_job(ctx.graph, &mut s) {
                    break Some(job);
                }
                // Nothing runnable and nothing running here or elsewhere: what is left (tasks
                // of a failed packing) cannot run in this pass.
                let busy = s.packings.iter().chain(&s.tasks).any(|x| matches!(x, Slot::Running | Slot::Elsewhere));
                if !busy {
                    break None;
                }
                // Jobs held elsewhere are looked at again after a pause.
                let (g, _) = cvar.wait_timeout(s, Duration::from_millis(500)).unwrap_or_else(|e| e.into_inner());
                s = g;
                if ctx.opts.stop.load(Ordering::SeqCst) {
                    break None;
                }
                let sched = &mut *s;
                for slot in sched.packings.iter_mut().chain(sched.tasks.iter_mut()) {
                    if *slot == Slot::Elsewhere {
                        *slot = Slot::Todo;
                    }
                }
            }
        };
        let Some(job) = job else {
            cvar.notify_all();
            return;
        };
        let outcome = match job {
            Job::Packing(i) => run_packing(ctx, &ctx.graph.packings[i]),
            Job::Task(i) => run_task(ctx, &ctx.graph.tasks[i]),
        };
        let mut s = lock.lock().unwrap_or_else(|e| e.into_inner());
        let slot = match outcome {
            JobOutcome::Done => Slot::Done,
            JobOutcome::Failed => Slot::Failed,
            JobOutcome::Elsewhere => Slot::Elsewhere,
            JobOutcome::Interrupted => Slot::Interrupted,
        };
        match job {
            Job::Packing(i) => s.packings[i] = slot,
            Job::Task(i) => s.tasks[i] = slot,
        }
        if slot == Slot::Failed
            && let Job::Packing(i) = job
        {
            // A packing that failed dooms its tasks in this run.
            let id = &ctx.graph.packings[i].id;
            for (k, t) in ctx.graph.tasks.iter().enumerate() {
                if &t.packing_id == id && s.tasks[k] == Slot::Todo {
                    s.tasks[k] = Slot::Failed;
                }
            }
        }
        cvar.notify_all();
    }
}

pub(crate) enum JobOutcome {
    Done,
    Failed,
    Interrupted,
    Elsewhere,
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

fn entry(kind: JobKind, status: JobStatus, label: &str, phase: &str, flags: u32, error: Option<String>) -> IndexEntry {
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

pub(crate) fn run_packing(ctx: &Ctx<'_>, p: &PackingTask) -> JobOutcome {
    let label = format!("seed {}", p.seed);
    let claim = match ctx.store.claim(JobKind::Packing, &p.id) {
        Ok(Some(c)) => c,
        Ok(None) => {
            (ctx.on_event)(RunEvent::Waiting {
                id: p.id.clone(),
                holder: describe_holder(ctx.store, JobKind::Packing, &p.id),
            });
            return JobOutcome::Elsewhere;
        }
        Err(e) => return fail_job(ctx, JobKind::Packing, &p.id, &label, e.to_string()),
    };
    // Another runner may have finished it between our check and our claim.
    if persist::packing_path(ctx.store, &p.id).exists() {
        return JobOutcome::Done;
    }
    (ctx.on_event)(RunEvent::Started {
        kind: JobKind::Packing,
        id: p.id.clone(),
        label: label.clone(),
    });
    let _ = ctx.store.record(&p.id, entry(JobKind::Packing, JobStatus::Running, &label, "packing", 0, None));
    ctx.store.log(JobKind::Packing, &p.id, "packing started");
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<PackingRecord, String> {
        let sim_params = resolve::sim_params(&p.system);
        let (state, report) = prepare_packing(&resolve::packing_params(p), &sim_params).map_err(|e| e.to_string())?;
        let dt_max = match p.system.dt {
            Some(dt) => dt,
            None => default_time_step(&Simulation::new(state.clone(), sim_params).map_err(|e| e.to_string())?),
        };
        let mut units = resolve::units(p).map_err(|e| format!("moduli: {e}"))?;
        if p.units.annulus {
            units.annulus = Some(resolve::annulus_units(p, &state, dt_max).map_err(|e| format!("annulus moduli: {e}"))?);
        }
        Ok(PackingRecord {
            id: p.id.clone(),
            seed: p.seed,
            state,
            report,
            units,
            dt_max,
        })
    }));
    // The claim is held until the record is in place.
    let _claim = claim;
    match result {
        Ok(Ok(rec)) => {
            let params_json = serde_json::to_string(&(&p.system, &p.packing, &p.units)).expect("serializable");
            let provenance = Provenance {
                finished_unix: now_unix(),
                ..ctx.provenance.clone()
            };
            if let Err(e) = persist::save_packing(ctx.store, &rec, &provenance, &params_json) {
                return fail_job(ctx, JobKind::Packing, &p.id, &label, e.to_string());
            }
            ctx.store
                .log(JobKind::Packing, &p.id, &format!("packing done: c_d {} dt_max {}", rec.units.c_d, rec.dt_max));
            let _ = ctx.store.record(&p.id, entry(JobKind::Packing, JobStatus::Done, &label, "done", 0, None));
            (ctx.on_event)(RunEvent::Finished {
                kind: JobKind::Packing,
                id: p.id.clone(),
                label,
                status: JobStatus::Done,
                message: None,
            });
            JobOutcome::Done
        }
        Ok(Err(msg)) => fail_job(ctx, JobKind::Packing, &p.id, &label, msg),
        Err(panic) => fail_job(ctx, JobKind::Packing, &p.id, &label, panic_message(&panic)),
    }
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    let text = panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_default();
    format!("internal error (panic): {text}")
}

fn fail_job(ctx: &Ctx<'_>, kind: JobKind, id: &str, label: &str, message: String) -> JobOutcome {
    ctx.store.log(kind, id, &format!("failed: {message}"));
    let _ = ctx.store.record(id, entry(kind, JobStatus::Failed, label, "failed", 0, Some(message.clone())));
    (ctx.on_event)(RunEvent::Finished {
        kind,
        id: id.to_owned(),
        label: label.to_owned(),
        status: JobStatus::Failed,
        message: Some(message),
    });
    JobOutcome::Failed
}

/// The task's link to the store and the runner while it runs.
struct StoreSink<'a> {
    ctx: &'a Ctx<'a>,
    claim: &'a Claim,
    id: String,
    label: String,
    phase: String,
    last_progress: Instant,
    /// The open trajectory segment (closed at every checkpoint).
    trajectory: Option<kappa_store::TrajectoryWriter>,
    trajectory_error: Option<String>,
}

impl StoreSink<'_> {
    fn close_segment(&mut self) {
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
                .join(format!("{:012}-{}.mcap", step, phase.name()));
            let mut meta = BTreeMap::new();
            meta.insert("task_id".to_owned(), self.id.clone());
            meta.insert("label".to_owned(), self.label.clone());
            meta.insert("phase".to_owned(), phase.name().to_owned());
            self.trajectory = Some(kappa_store::TrajectoryWriter::create(path, &meta)?);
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
            w.write_frame(&kappa_store::DiskFrame {
                time,
                x: &x,
                y: &y,
                radius: &st.radius,
                r_in: st.r_in,
                r_out: st.r_out,
                colouring: kappa_store::Colouring::Species,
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
        (exec.trajectory && self.trajectory_error.is_none()).then_some(a)
    }

    fn observe(&mut self, phase: &kappa_protocol::Phase, sim: &Simulation) {
        if self.ctx.loaded.file.execution.trajectory
            && self.trajectory_error.is_none()
            && let Err(e) = self.record_trajectory(phase, sim)
        {
            // A trajectory is a diagnostic: losing it is logged, never fatal to the task.
            self.trajectory_error = Some(e.to_string());
        }
    }
}

pub(crate) fn run_task(ctx: &Ctx<'_>, t: &ProtocolTask) -> JobOutcome {
    let label = label_task(t);
    let claim = match ctx.store.claim(JobKind::Task, &t.id) {
        Ok(Some(c)) => c,
        Ok(None) => {
            (ctx.on_event)(RunEvent::Waiting {
                id: t.id.clone(),
                holder: describe_holder(ctx.store, JobKind::Task, &t.id),
            });
            return JobOutcome::Elsewhere;
        }
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string()),
    };
    if persist::result_path(ctx.store, &t.id).exists() {
        return JobOutcome::Done;
    }
    let packing = match persist::load_packing(ctx.store, &t.packing_id) {
        Ok(Some(p)) => p,
        Ok(None) => return fail_job(ctx, JobKind::Task, &t.id, &label, format!("packing {} is missing", t.packing_id)),
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string()),
    };
    (ctx.on_event)(RunEvent::Started {
        kind: JobKind::Task,
        id: t.id.clone(),
        label: label.clone(),
    });
    let started = now_unix();
    let c_d = match packing.units.c_d_for(t.params.units.c_d) {
        Ok(c_d) => c_d,
        Err(e) => return fail_job(ctx, JobKind::Task, &t.id, &label, e),
    };
    let spec = resolve::task_spec(t, c_d, packing.dt_max, &ctx.loaded.file.execution);
    let threads = ctx.loaded.file.execution.threads_per_task.max(1) as usize;
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<TaskEnd, String> {
        // A checkpoint only saves time: one this kappa cannot resume (another format, another
        // resolved spec, damage) is set aside and the task starts over, which gives the same
        // result, rather than failing the task.
        // A checkpoint whose checksum fails is quarantined (kept for inspection), never resumed.
        let ckpt_path = persist::checkpoint_path(ctx.store, &t.id);
        let resumed = match std::fs::read(&ckpt_path) {
            Ok(bytes) => match persist::open_checkpoint(&t.id, &bytes) {
                Err(why) => {
                    ctx.store.log(JobKind::Task, &t.id, &format!("checkpoint refused ({why}): starting over"));
                    let _ = ctx.store.quarantine_file(&ckpt_path, &why);
                    None
                }
                Ok((payload, integrity)) => match Checkpoint::from_bytes(payload).and_then(|ckpt| {
                    let phase = ckpt.phase.name().to_owned();
                    TaskRunner::resume(&spec, ckpt).map(|r| (r, phase))
                }) {
                    Ok((runner, phase)) => {
                        let unverified = if integrity == kappa_store::h5::Integrity::Unverified {
                            " (written without a checksum: unverified)"
                        } else {
                            ""
                        };
                        ctx.store
                            .log(JobKind::Task, &t.id, &format!("resuming from checkpoint in phase {phase}{unverified}"));
                        Some(runner)
                    }
                    Err(e) => {
                        ctx.store.log(JobKind::Task, &t.id, &format!("checkpoint not resumable ({e}): starting over"));
                        None
                    }
                },
            },
            Err(_) => None,
        };
        let mut runner = match resumed {
            Some(runner) => runner,
            None => TaskRunner::start(spec.clone(), packing.state.clone()).map_err(|e| e.to_string())?,
        };
        let mut sink = StoreSink {
            ctx,
            claim: &claim,
            id: t.id.clone(),
            label: label.clone(),
            phase: runner.phase().name().to_owned(),
            last_progress: Instant::now(),
            trajectory: None,
            trajectory_error: None,
        };
        // Running from now on in the index, not only from its first checkpoint: a first phase
        // can be a long minimization, and `kappa status` would show the task as pending.
        let flags = runner.flags_so_far() as u32;
        let _ = ctx
            .store
            .record(&t.id, entry(JobKind::Task, JobStatus::Running, &label, &sink.phase, flags, None));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let end = pool.install(|| runner.run(&mut sink)).map_err(|e| e.to_string());
        sink.close_segment();
        if let Some(e) = &sink.trajectory_error {
            ctx.store.log(JobKind::Task, &t.id, &format!("trajectory not recorded: {e}"));
        }
        end
    }));
    match outcome {
        Ok(Ok(TaskEnd::Finished(result))) => {
            let finished = now_unix();
            let failed = match &result.outcome {
                Outcome::Failed(f) => Some(format!("{f:?}")),
                Outcome::Completed => None,
            };
            let params_json = serde_json::to_string(&t.params).expect("serializable");
            let stored = StoredResult {
                result: *result,
                provenance: Provenance {
                    started_unix: started,
                    finished_unix: finished,
                    wall_seconds: finished - started,
                    ..ctx.provenance.clone()
                },
                seed: t.seed,
                params_json,
            };
            if let Err(e) = persist::save_result(ctx.store, &t.id, &stored) {
                return fail_job(ctx, JobKind::Task, &t.id, &label, e.to_string());
            }
            let _ = std::fs::remove_file(persist::checkpoint_path(ctx.store, &t.id));
            let flags = stored.result.flags.len() as u32;
            let status = if failed.is_some() { JobStatus::Failed } else { JobStatus::Done };
            ctx.store
                .log(JobKind::Task, &t.id, &format!("finished: {status:?} {}", failed.clone().unwrap_or_default()));
            let _ = ctx.store.record(&t.id, entry(JobKind::Task, status, &label, "done", flags, failed.clone()));
            (ctx.on_event)(RunEvent::Finished {
                kind: JobKind::Task,
                id: t.id.clone(),
                label,
                status,
                message: failed.clone(),
            });
            if failed.is_some() { JobOutcome::Failed } else { JobOutcome::Done }
        }
        Ok(Ok(TaskEnd::Interrupted)) => {
            ctx.store.log(JobKind::Task, &t.id, "interrupted at a checkpoint");
            let _ = ctx
                .store
                .record(&t.id, entry(JobKind::Task, JobStatus::Interrupted, &label, "interrupted", 0, None));
            (ctx.on_event)(RunEvent::Finished {
                kind: JobKind::Task,
                id: t.id.clone(),
                label,
                status: JobStatus::Interrupted,
                message: None,
            });
            JobOutcome::Interrupted
        }
        Ok(Err(msg)) => fail_job(ctx, JobKind::Task, &t.id, &label, msg),
        Err(panic) => fail_job(ctx, JobKind::Task, &t.id, &label, panic_message(&panic)),
    }
}

/// Writes `summary.h5` from the results present (a sweep still running gets a partial one).
pub(crate) fn write_summary(graph: &TaskGraph, store: &Store, provenance: &Provenance) -> Result<(), RunError> {
    let mut groups = Vec::new();
    for agg in &graph.aggregates {
        let mut results = Vec::new();
        for id in &agg.members {
            if let Some(r) = persist::load_result(store, id)? {
                results.push(r.result);
            }
        }
        groups.push((agg.clone(), results));
    }
    let path = crate::layout::summary_path(store.root());
    let provenance = Provenance {
        finished_unix: now_unix(),
        ..provenance.clone()
    };
    crate::layout::write_summary(&path, &groups, &provenance).map_err(|e| StoreError::Corrupt { path, message: e.to_string() })?;
    Ok(())
}

/// Results of the finished tasks of a sweep, by task id.
pub fn collect_results(loaded: &LoadedSweep, results: &std::path::Path) -> Result<BTreeMap<String, StoredResult>, RunError> {
    let graph = expand(loaded)?;
    let store = Store::open(results)?;
    let mut out = BTreeMap::new();
    for t in &graph.tasks {
        if let Some(r) = persist::load_result(&store, &t.id)? {
            out.insert(t.id.clone(), r);
        }
    }
    Ok(out)
}
