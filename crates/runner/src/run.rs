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
use std::sync::atomic::Ordering;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use kappa_protocol::Outcome;
use kappa_store::{Provenance, StoredResult};
use kappa_sweep::expand::{TaskGraph, expand};
use kappa_sweep::validate::LoadedSweep;

pub use crate::context::{Ctx, RunError, RunEvent, RunOptions, describe_holder, git_commit, label_task};
use crate::job::{JobOutcome, run_packing, run_task};
use crate::persist;
use crate::store::{IndexEntry, JobKind, JobStatus, Store, StoreError, now_unix};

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

/// Most jobs at once per core: more only adds memory and contention (a job is one task's
/// threads at full speed).
pub const MAX_JOBS_PER_CORE: usize = 4;

/// Runs every job of the sweep that is not done; returns when all are done, failed, or the
/// stop flag is set and the running ones have checkpointed.
pub fn run(loaded: &LoadedSweep, opts: &RunOptions, on_event: &(dyn Fn(RunEvent) + Sync)) -> Result<RunSummary, RunError> {
    let graph = expand(loaded)?;
    let store = Store::open(&opts.results)?;
    store_sweep_copy(loaded, &graph, &store)?;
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

/// Keeps the sweep's text as `sweeps/<name>.toml` in the store, and its plan (what the report
/// reads) as `sweeps/<name>.plan.json` (the name is one safe path component, and the paths
/// are checked to stay inside the store).
pub fn store_sweep_copy(loaded: &LoadedSweep, graph: &TaskGraph, store: &Store) -> Result<(), StoreError> {
    let name = loaded.name();
    let path = store.contained(&kappa_store::plan::sweep_text_path(store.root(), &name))?;
    let corrupt = |path: &std::path::Path| {
        let path = path.to_owned();
        move |e: kappa_store::StoreError| StoreError::Corrupt { path, message: e.to_string() }
    };
    kappa_store::write_atomic(&path, loaded.text.as_bytes()).map_err(corrupt(&path))?;
    let plan_path = store.contained(&kappa_store::plan::plan_path(store.root(), &name))?;
    kappa_store::plan::write_plan(store.root(), &crate::plan::plan_of(&name, graph)).map_err(corrupt(&plan_path))
}

/// Adds a pending index entry for every job of `graph` the index does not know yet, and
/// records as finished every job whose result file is there while the index says otherwise and
/// nobody holds its claim: results merged or copied in from elsewhere (ids are content
/// hashes), or a store cloned with its index.
pub fn register_jobs(graph: &TaskGraph, store: &Store) -> Result<(), StoreError> {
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
    crate::plan::ensure_plans(store.root())?;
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
            register_jobs(&expand(&kappa_sweep::validate::load(&f)?)?, store)?;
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
                kappa_store::h5::H5Reader::open(&path, u64::from(kappa_store::STORE_FORMAT_VERSION))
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

/// Writes `summary.h5` from the results present (a sweep still running gets a partial one).
pub fn write_summary(graph: &TaskGraph, store: &Store, provenance: &Provenance) -> Result<(), RunError> {
    let clock = crate::context::JobClock::start();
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
    let path = kappa_store::paths::summary_path(store.root());
    let provenance = clock.provenance(provenance);
    kappa_store::write_summary(&path, &groups, &provenance).map_err(|e| StoreError::Corrupt { path, message: e.to_string() })?;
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

/// Summarizes the results present for `graph` ([`kappa_store::summarize_points`] over its
/// aggregates).
pub fn summarize_sweep(graph: &TaskGraph, results: &BTreeMap<String, StoredResult>) -> kappa_store::Summary {
    let points: Vec<(&kappa_store::AggregateTask, Vec<&kappa_protocol::TaskResult>)> = graph
        .aggregates
        .iter()
        .map(|agg| (agg, agg.members.iter().filter_map(|id| results.get(id)).map(|r| &r.result).collect()))
        .collect();
    kappa_store::summarize_points(&points)
}
