//! Provenance times are each job's own: every packing, task and summary file records when its
//! job started and how long it took, not the run's start and zero.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use kappa_runner::run::{RunOptions, run};
use kappa_store::{Provenance, paths};
use kappa_sweep::validate::parse;

#[test]
fn each_packing_task_and_summary_records_its_own_start_and_nonzero_wall_seconds() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../workflows/smoke.toml")).unwrap();
    let loaded = parse(Path::new("smoke.toml"), &text).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // One job at a time: the second packing starts after the first has ended.
    let opts = RunOptions {
        results: dir.path().to_owned(),
        jobs: 1,
        retry_failed: false,
        stop: Arc::new(AtomicBool::new(false)),
    };
    let summary = run(&loaded, &opts, &|_| {}).unwrap();
    assert_eq!((summary.packings_done, summary.tasks_done), (2, 4), "{summary:?}");
    let graph = kappa_sweep::expand(&loaded).unwrap();
    let packings: Vec<Provenance> = graph
        .packings
        .iter()
        .map(|p| kappa_store::read_packing(paths::packing_path(dir.path(), &p.id)).unwrap().1)
        .collect();
    let tasks: Vec<Provenance> = graph
        .tasks
        .iter()
        .map(|t| kappa_store::read_stored_result(paths::result_path(dir.path(), &t.id)).unwrap().provenance)
        .collect();
    let (_, summary) = kappa_store::read_summary(paths::summary_path(dir.path())).unwrap();
    for p in packings.iter().chain(&tasks).chain([&summary]) {
        assert!(p.wall_seconds > 0.0, "{p:?}");
        assert!(
            p.started_unix <= p.finished_unix && p.finished_unix - p.started_unix <= p.wall_seconds + 0.1,
            "{p:?}"
        );
    }
    for jobs in [&packings, &tasks] {
        let mut starts: Vec<f64> = jobs.iter().map(|p| p.started_unix).collect();
        starts.sort_by(f64::total_cmp);
        starts.dedup();
        assert_eq!(starts.len(), jobs.len(), "jobs of one run share a start time: {jobs:?}");
    }
    // Sequential jobs: the second packing starts once the first is written.
    assert!(packings[1].started_unix >= packings[0].finished_unix || packings[0].started_unix >= packings[1].finished_unix);
    let last = packings.iter().chain(&tasks).map(|p| p.finished_unix).fold(f64::MIN, f64::max);
    assert!(summary.started_unix >= last, "the summary starts after the last job ended");
}
