//! What a report reads from a result store: the sweep files the store ran, their merged task
//! graph, the results present, and the index's word on the tasks without a result (pending,
//! running, interrupted). A store whose sweep is still running is read as it stands.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kappa_protocol::Outcome;
use kappa_runner::store::{IndexEntry, JobKind, JobStatus, Store};
use kappa_sweep::validate::{LoadedSweep, parse};
use kappa_sweep::{ProtocolTask, TaskGraph, expand};
use {kappa_runner::run::collect_results, kappa_store::StoredResult};
use {kappa_runner::run::summarize_sweep, kappa_store::Summary};

use crate::error::ReportError;

/// A task's state as the report sees it.
#[derive(Debug, Clone)]
pub enum TaskState {
    /// Finished with a result (flags may still qualify it).
    Done(Box<StoredResult>),
    /// Finished with a failure; the result says why.
    Failed(Box<StoredResult>),
    /// No result yet; the index's status and phase when it has them.
    Missing {
        /// Index status (`None`: not in the index yet).
        status: Option<JobStatus>,
        /// Last phase recorded.
        phase: Option<String>,
        /// Last error recorded.
        error: Option<String>,
    },
}

/// One task of the merged graph with its state.
#[derive(Debug, Clone)]
pub struct TaskEntry {
    /// The task.
    pub task: ProtocolTask,
    /// Its state.
    pub state: TaskState,
}

impl TaskEntry {
    /// `seed 3, omega 1.9` (and further axes).
    pub fn label(&self) -> String {
        let mut s = format!("seed {}, ω = {}", self.task.seed, self.task.omega);
        for (k, v) in &self.task.axes {
            s.push_str(&format!(", {k} = {v}"));
        }
        s
    }

    /// The stored result of a finished (done or failed) task.
    pub fn result(&self) -> Option<&StoredResult> {
        match &self.state {
            TaskState::Done(r) | TaskState::Failed(r) => Some(r),
            TaskState::Missing { .. } => None,
        }
    }

    /// The result of a task that completed.
    pub fn done(&self) -> Option<&StoredResult> {
        match &self.state {
            TaskState::Done(r) => Some(r),
            _ => None,
        }
    }
}

/// A sweep file kept by the store.
#[derive(Debug, Clone)]
pub struct SweepSource {
    /// Its path relative to the store (`sweeps/NAME.toml`).
    pub relative_path: String,
    /// The sweep's name.
    pub name: String,
    /// Its text.
    pub text: String,
}

/// Everything the report is made from.
#[derive(Debug, Clone)]
pub struct StoreContents {
    /// The sweep files, in file-name order.
    pub sweeps: Vec<SweepSource>,
    /// The merged task graph.
    pub graph: TaskGraph,
    /// Every task, in graph order.
    pub tasks: Vec<TaskEntry>,
    /// Packings in the graph.
    pub packings: usize,
    /// Packings the index records as done.
    pub packings_done: usize,
    /// Per-point statistics and trends over the completed tasks.
    pub summary: Summary,
}

impl StoreContents {
    /// Tasks that completed.
    pub fn done(&self) -> impl Iterator<Item = &TaskEntry> {
        self.tasks.iter().filter(|t| matches!(t.state, TaskState::Done(_)))
    }

    /// Counts of (done, failed, missing) tasks.
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for t in &self.tasks {
            match t.state {
                TaskState::Done(_) => c.0 += 1,
                TaskState::Failed(_) => c.1 += 1,
                TaskState::Missing { .. } => c.2 += 1,
            }
        }
        c
    }
}

fn store_err(path: &Path) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Store {
        path: path.to_owned(),
        message,
    }
}

fn merge(into: &mut TaskGraph, g: TaskGraph) {
    for p in g.packings {
        if !into.packings.iter().any(|q| q.id == p.id) {
            into.packings.push(p);
        }
    }
    for t in g.tasks {
        if !into.tasks.iter().any(|q| q.id == t.id) {
            into.tasks.push(t);
        }
    }
    for a in g.aggregates {
        if !into.aggregates.iter().any(|q| q.id == a.id) {
            into.aggregates.push(a);
        }
    }
}

/// Reads a result store (it must exist; nothing is created or changed in it).
pub fn read_store(results: &Path) -> Result<StoreContents, ReportError> {
    if !results.join("kappa-store.json").is_file() {
        return Err(ReportError::NotAStore { path: results.to_owned() });
    }
    let sweeps_dir = results.join("sweeps");
    let mut files: Vec<PathBuf> = match std::fs::read_dir(&sweeps_dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect(),
        Err(_) => Vec::new(),
    };
    files.sort();
    if files.is_empty() {
        return Err(ReportError::NoSweep { path: sweeps_dir });
    }
    let mut sweeps = Vec::new();
    let mut loaded: Vec<LoadedSweep> = Vec::new();
    for path in &files {
        let text = std::fs::read_to_string(path).map_err(|e| ReportError::Store {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let l = parse(Path::new(&name), &text).map_err(|e| ReportError::Sweep {
            path: path.clone(),
            message: e.to_string(),
        })?;
        sweeps.push(SweepSource {
            relative_path: format!("sweeps/{name}"),
            name: l.name(),
            text,
        });
        loaded.push(l);
    }
    let mut graph = TaskGraph {
        packings: Vec::new(),
        tasks: Vec::new(),
        aggregates: Vec::new(),
    };
    let mut results_by_id: BTreeMap<String, StoredResult> = BTreeMap::new();
    for l in &loaded {
        let g = expand(l).map_err(|e| ReportError::Sweep {
            path: PathBuf::from(&l.path),
            message: e.to_string(),
        })?;
        merge(&mut graph, g);
        results_by_id.extend(collect_results(l, results).map_err(|e| store_err(results)(e.to_string()))?);
    }
    // Points are ordered by omega (then further axes) whatever the sweep files' order.
    graph
        .aggregates
        .sort_by(|a, b| a.omega.total_cmp(&b.omega).then_with(|| format!("{:?}", a.axes).cmp(&format!("{:?}", b.axes))));
    let index: BTreeMap<String, IndexEntry> = Store::open(results).and_then(|s| s.index()).map_err(|e| store_err(results)(e.to_string()))?;
    let tasks = graph
        .tasks
        .iter()
        .map(|t| {
            let state = match results_by_id.get(&t.id) {
                Some(r) if matches!(r.result.outcome, Outcome::Failed(_)) => TaskState::Failed(Box::new(r.clone())),
                Some(r) => TaskState::Done(Box::new(r.clone())),
                None => {
                    let e = index.get(&t.id);
                    TaskState::Missing {
                        status: e.map(|e| e.status),
                        phase: e.map(|e| e.phase.clone()),
                        error: e.and_then(|e| e.error.clone()),
                    }
                }
            };
            TaskEntry { task: t.clone(), state }
        })
        .collect();
    let packings_done = graph
        .packings
        .iter()
        .filter(|p| index.get(&p.id).is_some_and(|e| e.kind == JobKind::Packing && e.status == JobStatus::Done))
        .count();
    let summary = summarize_sweep(&graph, &results_by_id);
    Ok(StoreContents {
        sweeps,
        packings: graph.packings.len(),
        packings_done,
        summary,
        tasks,
        graph,
    })
}
