//! What a report reads from a result store: the sweeps the store ran (their text and the
//! plans the runner kept of them: packings, tasks, points), the results present, the index's
//! word on the tasks without a result (pending, running, interrupted), and `summary.h5`. A
//! store whose sweep is still running is read as it stands. [`sync_summary`] rewrites
//! `summary.h5` from the statistics the report shows when it holds others, so that the two
//! never disagree.

use std::collections::BTreeMap;
use std::path::Path;

use kappa_store::index::{IndexEntry, JobKind, JobStatus, read_index};
use kappa_store::plan::{PlannedPacking, PlannedTask, SweepPlan, read_plan, sweep_names, sweep_text_path};
use kappa_store::records::{Outcome, TaskResult};
use kappa_store::{AggregateTask, Provenance, StoredResult, Summary, paths, read_stored_result, read_summary, summarize_points, write_summary};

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
    /// The task, as its sweep's plan has it.
    pub task: PlannedTask,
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
    /// The sweeps' packings, tasks and points, merged.
    pub graph: Graph,
    /// Every task, in graph order.
    pub tasks: Vec<TaskEntry>,
    /// Packings in the graph.
    pub packings: usize,
    /// Packings the index records as done.
    pub packings_done: usize,
    /// Per-point statistics and trends over the completed tasks.
    pub summary: Summary,
    /// Why these statistics differ from `summary.h5`'s (it was written before some of the
    /// results present, or from others); `None` when they agree or there is none.
    pub summary_note: Option<String>,
    /// `summary.h5` as read: `None` when there is none or it could not be read.
    pub stored_summary: Option<Summary>,
}

/// The packings, tasks and points of every sweep of a store, each once.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    /// Packings.
    pub packings: Vec<PlannedPacking>,
    /// Protocol tasks.
    pub tasks: Vec<PlannedTask>,
    /// Points (omega and further axes) with their member tasks, in the plans' order.
    pub aggregates: Vec<AggregateTask>,
}

impl Graph {
    /// The summary of the results present ([`summarize_points`], the runner's computation), in
    /// the plans' order of the points as the runner's is (the trends' sums, hence their bits,
    /// follow it); its points are then ordered by omega (then further axes) for the report.
    pub fn summarize(&self, results: &BTreeMap<String, StoredResult>) -> Summary {
        let points: Vec<(&AggregateTask, Vec<&TaskResult>)> = self
            .aggregates
            .iter()
            .map(|agg| (agg, agg.members.iter().filter_map(|id| results.get(id)).map(|r| &r.result).collect()))
            .collect();
        let mut summary = summarize_points(&points);
        summary
            .points
            .sort_by(|a, b| a.omega.total_cmp(&b.omega).then_with(|| format!("{:?}", a.axes).cmp(&format!("{:?}", b.axes))));
        summary
    }
}

impl StoreContents {
    /// Tasks that completed.
    pub fn done(&self) -> impl Iterator<Item = &TaskEntry> {
        self.tasks.iter().filter(|t| matches!(t.state, TaskState::Done(_)))
    }

    /// Counts of (done, failed, missing) tasks. A task the index calls failed without a
    /// result file (an error the protocol does not record as an outcome) is failed, not
    /// missing: the next run does not redo it unless asked to.
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for t in &self.tasks {
            match t.state {
                TaskState::Done(_) => c.0 += 1,
                TaskState::Failed(_)
                | TaskState::Missing {
                    status: Some(JobStatus::Failed),
                    ..
                } => c.1 += 1,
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

fn merge(into: &mut Graph, plan: SweepPlan) {
    for p in plan.packings {
        if !into.packings.iter().any(|q| q.id == p.id) {
            into.packings.push(p);
        }
    }
    for t in plan.tasks {
        if !into.tasks.iter().any(|q| q.id == t.id) {
            into.tasks.push(t);
        }
    }
    for a in plan.aggregates {
        if !into.aggregates.iter().any(|q| q.id == a.id) {
            into.aggregates.push(a);
        }
    }
}

/// `summary.h5` as stored, and where its statistics differ from `ours` (`None`: they agree).
fn disagreement(results: &Path, ours: &Summary) -> (Option<Summary>, Option<String>) {
    let path = paths::summary_path(results);
    if !path.is_file() {
        return (None, None);
    }
    let stored = match read_summary(&path) {
        Ok((s, _)) => s,
        Err(e) => {
            return (
                None,
                Some(format!(" summary.h5 could not be read ({e}); the statistics here are of the results present.")),
            );
        }
    };
    // The members counted and the statistics of kappa and gamma0 (what every summary.h5 holds).
    let key = |p: &kappa_store::PointSummary| {
        let stats: Vec<_> = p.models.iter().map(|(m, s)| (m, s.kappa, s.gamma0)).collect();
        format!("{:?}", (&p.done_ids, &p.failed_ids, stats))
    };
    let differ = stored
        .points
        .iter()
        .filter(|s| ours.points.iter().find(|p| p.id == s.id).is_none_or(|p| key(p) != key(s)))
        .count();
    let note = (differ > 0).then(|| {
        format!(" summary.h5 disagrees at {differ} of its {} points (written before some of the results present, or from others); the statistics here are of the results present.", stored.points.len())
    });
    (Some(stored), note)
}

/// Whether two summaries hold the same statistics and trends, to the bit, whatever the order of
/// their points and series.
pub fn same_summary(a: &Summary, b: &Summary) -> bool {
    let points = |s: &Summary| {
        let mut v: Vec<String> = s.points.iter().map(|p| format!("{p:?}")).collect();
        v.sort();
        v
    };
    let trends = |s: &Summary| {
        let mut v: Vec<String> = s.trends.iter().map(|t| format!("{t:?}")).collect();
        v.sort();
        v
    };
    points(a) == points(b) && trends(a) == trends(b)
}

/// What [`sync_summary`] did to `summary.h5`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SummarySync {
    /// It already held these statistics: left as it was.
    Agreed,
    /// Written (it was missing, unreadable, or held other statistics).
    Rewritten,
    /// It could not be written (a read-only store, say): why.
    Failed(String),
}

/// The report's own provenance for a `summary.h5` it writes: this kappa (and the commit it was
/// built from), this host, the store's sweep files, and the time the summary took.
fn summary_provenance(store: &StoreContents, started_unix: f64) -> Provenance {
    let now = now_unix();
    let text = match store.sweeps.as_slice() {
        [one] => one.text.clone(),
        many => many.iter().map(|s| format!("# {}\n{}", s.relative_path, s.text)).collect::<Vec<_>>().join("\n"),
    };
    Provenance {
        kappa_version: format!("kappa {}", env!("CARGO_PKG_VERSION")),
        git_commit: kappa_store::layout::build_commit(),
        host: kappa_store::layout::host_name(),
        sweep_file: store.sweeps.iter().map(|s| s.relative_path.clone()).collect::<Vec<_>>().join(", "),
        sweep_text: text,
        started_unix,
        finished_unix: now,
        wall_seconds: (now - started_unix).max(0.0),
    }
}

fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Makes `summary.h5` hold the statistics the report shows: when it is missing, unreadable or
/// differs from [`StoreContents::summary`], it is written again (atomically, by
/// [`kappa_store::write_summary`], from the same aggregates and results), and
/// [`StoreContents::summary_note`] says so. One summary, whatever wrote it last: the runner at the
/// end of a run, or the report after a change of the results or of the analysis.
pub fn sync_summary(results: &Path, store: &mut StoreContents) -> SummarySync {
    if store.stored_summary.as_ref().is_some_and(|s| same_summary(s, &store.summary)) {
        return SummarySync::Agreed;
    }
    let started = now_unix();
    let by_id: BTreeMap<&str, &TaskResult> = store.tasks.iter().filter_map(|t| Some((t.task.id.as_str(), &t.result()?.result))).collect();
    let inputs: Vec<(AggregateTask, Vec<TaskResult>)> = store
        .graph
        .aggregates
        .iter()
        .map(|a| {
            (
                a.clone(),
                a.members.iter().filter_map(|m| by_id.get(m.as_str()).map(|r| (*r).clone())).collect(),
            )
        })
        .collect();
    let path = paths::summary_path(results);
    let why = match (&store.stored_summary, &store.summary_note) {
        (None, None) => "it was missing".to_owned(),
        (_, Some(note)) => note
            .trim()
            .trim_end_matches('.')
            .replace("; the statistics here are of the results present", "")
            .to_owned(),
        (Some(_), None) => "it held other trends or fit statistics, from another version of the analysis or of the store's format".to_owned(),
    };
    match write_summary(&path, &inputs, &summary_provenance(store, started)) {
        Ok(written) if same_summary(&written, &store.summary) => {
            store.summary_note = Some(format!(" summary.h5 was rewritten from the results present ({why})."));
            store.stored_summary = Some(written);
            SummarySync::Rewritten
        }
        Ok(_) => {
            let message = "the summary written differs from the report's (aggregates in another order)".to_owned();
            store.summary_note = Some(format!(" summary.h5 was rewritten, but {message}."));
            SummarySync::Failed(message)
        }
        Err(e) => {
            let message = e.to_string();
            let before = store.summary_note.clone().unwrap_or_default();
            store.summary_note = Some(format!("{before} summary.h5 could not be rewritten ({message})."));
            SummarySync::Failed(message)
        }
    }
}

/// Reads a result store (it must exist; nothing is created or changed in it: [`sync_summary`]
/// is what writes).
pub fn read_store(results: &Path) -> Result<StoreContents, ReportError> {
    if !results.join("kappa-store.json").is_file() {
        return Err(ReportError::NotAStore { path: results.to_owned() });
    }
    let names = sweep_names(results);
    if names.is_empty() {
        return Err(ReportError::NoSweep {
            path: results.join(kappa_store::plan::SWEEPS_DIR),
        });
    }
    let mut sweeps = Vec::new();
    let mut graph = Graph::default();
    for name in &names {
        let path = sweep_text_path(results, name);
        let text = std::fs::read_to_string(&path).map_err(|e| store_err(&path)(e.to_string()))?;
        let plan = read_plan(results, name)
            .map_err(|message| ReportError::Sweep { path: path.clone(), message })?
            .ok_or_else(|| ReportError::NoPlan {
                path: kappa_store::plan::plan_path(results, name),
            })?;
        sweeps.push(SweepSource {
            relative_path: format!("{}/{name}.toml", kappa_store::plan::SWEEPS_DIR),
            name: name.clone(),
            text,
        });
        merge(&mut graph, plan);
    }
    let mut results_by_id: BTreeMap<String, StoredResult> = BTreeMap::new();
    let mut unreadable: BTreeMap<String, String> = BTreeMap::new();
    for t in &graph.tasks {
        let path = paths::result_path(results, &t.id);
        if !path.is_file() {
            continue;
        }
        match read_stored_result(&path) {
            Ok(r) if r.result.task_id == t.id => {
                results_by_id.insert(t.id.clone(), r);
            }
            Ok(r) => {
                unreadable.insert(t.id.clone(), format!("{} holds the result of task {}", path.display(), r.result.task_id));
            }
            Err(e) => {
                unreadable.insert(t.id.clone(), e.to_string());
            }
        }
    }
    let index: BTreeMap<String, IndexEntry> = read_index(results).map_err(store_err(results))?;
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
                        error: unreadable.get(&t.id).cloned().or_else(|| e.and_then(|e| e.error.clone())),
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
    let summary = graph.summarize(&results_by_id);
    let (stored_summary, summary_note) = disagreement(results, &summary);
    Ok(StoreContents {
        sweeps,
        packings: graph.packings.len(),
        packings_done,
        summary,
        summary_note,
        stored_summary,
        tasks,
        graph,
    })
}
