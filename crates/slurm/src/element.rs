//! The worker: one element of a submitted array, run through the runner in the shared store.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use kappa_protocol::Outcome;
use kappa_runner::job::JobOutcome;
use kappa_runner::persist;
use kappa_runner::run::{self, RunEvent, RunOptions};
use kappa_runner::store::{JobKind, Store, now_unix};
use kappa_store::Provenance;
use kappa_sweep::expand::expand;

use crate::error::SlurmError;
use crate::manifest::{ArrayKind, read_manifest};

/// How one array element ended.
#[derive(Debug, Clone, PartialEq)]
pub enum ElementOutcome {
    /// The job's file is in the store (or the summary was written).
    Done,
    /// The job failed; its reason.
    Failed(String),
    /// Stopped at a checkpoint on SIGTERM; a resubmission resumes it.
    Interrupted,
}

/// The array index of this process: `index`, else `$SLURM_ARRAY_TASK_ID`.
pub fn array_index(index: Option<u32>) -> Result<u32, SlurmError> {
    if let Some(i) = index {
        return Ok(i);
    }
    let v = std::env::var("SLURM_ARRAY_TASK_ID").ok();
    v.as_deref().and_then(|s| s.trim().parse().ok()).ok_or(SlurmError::NoArrayIndex(v))
}

/// Runs one element of a submitted array: claims its job, runs or resumes it, writes its
/// result atomically. A job held by another process is waited for (it ends done, or free to
/// claim). `stop` (set on SIGTERM) makes a running task stop at its next checkpoint.
pub fn run_element(
    manifest_path: &Path,
    array: &str,
    index: Option<u32>,
    results: Option<&Path>,
    stop: Arc<AtomicBool>,
    on_event: &(dyn Fn(RunEvent) + Sync),
) -> Result<ElementOutcome, SlurmError> {
    let manifest = read_manifest(manifest_path)?;
    let known = || manifest.arrays.iter().map(|a| a.name.clone()).collect::<Vec<_>>().join(", ");
    let Some(a) = manifest.arrays.iter().find(|a| a.name == array) else {
        return Err(SlurmError::NoElement {
            manifest: manifest_path.to_owned(),
            array: array.to_owned(),
            index,
            known: known(),
        });
    };
    let loaded = kappa_sweep::validate::load(&manifest.sweep)?;
    let graph = expand(&loaded)?;
    let results = results.map(Path::to_owned).unwrap_or_else(|| manifest.results.clone());
    let store = Store::open(&results)?;
    let provenance = Provenance {
        kappa_version: format!("kappa {}", env!("CARGO_PKG_VERSION")),
        git_commit: run::git_commit(),
        host: kappa_runner::store::host_name(),
        sweep_file: manifest.sweep.display().to_string(),
        sweep_text: loaded.text.clone(),
        started_unix: now_unix(),
        finished_unix: 0.0,
        wall_seconds: 0.0,
    };
    if a.kind == ArrayKind::Summary {
        run::write_summary(&graph, &store, &provenance).map_err(|e| match e {
            run::RunError::Store(s) => SlurmError::Store(s),
            run::RunError::Sweep(s) => SlurmError::Sweep(s),
        })?;
        return Ok(ElementOutcome::Done);
    }
    let i = array_index(index)?;
    let Some(id) = a.elements.get(&i) else {
        return Err(SlurmError::NoElement {
            manifest: manifest_path.to_owned(),
            array: array.to_owned(),
            index: Some(i),
            known: known(),
        });
    };
    let opts = RunOptions {
        results: results.clone(),
        jobs: 1,
        retry_failed: false,
        stop: stop.clone(),
    };
    let ctx = run::Ctx {
        graph: &graph,
        store: &store,
        opts: &opts,
        loaded: &loaded,
        on_event,
        provenance,
    };
    let not_in_sweep = || SlurmError::NotInSweep {
        manifest: manifest_path.to_owned(),
        id: id.clone(),
        sweep: manifest.sweep.clone(),
    };
    loop {
        let outcome = match a.kind {
            ArrayKind::Packings => kappa_runner::job::run_packing(&ctx, graph.packings.iter().find(|p| &p.id == id).ok_or_else(not_in_sweep)?),
            _ => kappa_runner::job::run_task(&ctx, graph.tasks.iter().find(|t| &t.id == id).ok_or_else(not_in_sweep)?),
        };
        let kind = if a.kind == ArrayKind::Packings { JobKind::Packing } else { JobKind::Task };
        match outcome {
            JobOutcome::Done => {
                // "Done" also covers a result found in place: a failed one is still a failure.
                if kind == JobKind::Task
                    && let Some(r) = persist::load_result(&store, id)?
                    && let Outcome::Failed(f) = &r.result.outcome
                {
                    return Ok(ElementOutcome::Failed(format!("{f:?}")));
                }
                return Ok(ElementOutcome::Done);
            }
            JobOutcome::Failed => {
                let message = store
                    .index()?
                    .get(id)
                    .and_then(|e| e.error.clone())
                    .unwrap_or_else(|| "failed (see the job's log)".into());
                return Ok(ElementOutcome::Failed(message));
            }
            JobOutcome::Interrupted => return Ok(ElementOutcome::Interrupted),
            JobOutcome::Elsewhere => {
                // Held by another runner: wait for it to finish or let go.
                for _ in 0..20 {
                    if stop.load(Ordering::SeqCst) {
                        return Ok(ElementOutcome::Interrupted);
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }
}
