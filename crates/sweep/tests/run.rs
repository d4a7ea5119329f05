//! The sweep runner on the smoke workflow: everything completes, a rerun does nothing, an
//! added frequency runs only the new tasks, a graceful stop resumes to identical bits.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use kappa_sweep::run::{RunEvent, RunOptions, collect_results, run};
use kappa_sweep::store::JobKind;
use kappa_sweep::validate::parse;

fn smoke() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../workflows/smoke.toml")).unwrap()
}

fn opts(dir: &Path) -> RunOptions {
    RunOptions {
        results: dir.to_owned(),
        jobs: 2,
        retry_failed: false,
        stop: Arc::new(AtomicBool::new(false)),
    }
}

fn bytes(r: &kappa_sweep::run::StoredResult) -> Vec<u8> {
    postcard::to_stdvec(&r.result).unwrap()
}

#[test]
fn smoke_sweep_runs_resumes_and_extends() {
    let text = smoke();
    let loaded = parse(Path::new("smoke.toml"), &text).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let started = AtomicUsize::new(0);
    let summary = run(&loaded, &opts(dir.path()), &|e| {
        if let RunEvent::Started { .. } = e {
            started.fetch_add(1, Ordering::SeqCst);
        }
        if let RunEvent::Finished { status, message, .. } = &e {
            eprintln!("{status:?} {message:?}");
        }
    })
    .unwrap();
    assert_eq!((summary.packings_done, summary.tasks_done, summary.tasks_failed), (2, 4, 0), "{summary:?}");
    assert_eq!(started.load(Ordering::SeqCst), 6);
    let first = collect_results(&loaded, dir.path()).unwrap();
    assert_eq!(first.len(), 4);
    for r in first.values() {
        assert!(r.result.profiles.is_some());
        assert_eq!(r.result.fits.len(), 2);
        assert!(r.result.c_d > 1.0 && r.result.c_d < 1000.0, "measured c_d {}", r.result.c_d);
    }
    // Nothing left to do.
    let started = AtomicUsize::new(0);
    run(&loaded, &opts(dir.path()), &|e| {
        if let RunEvent::Started { .. } = e {
            started.fetch_add(1, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(started.load(Ordering::SeqCst), 0, "a rerun redoes nothing");
    // One more frequency: only its two tasks run.
    let more = parse(Path::new("smoke.toml"), &text.replace("omega = [2.0, 4.0]", "omega = [2.0, 3.0, 4.0]")).unwrap();
    let started = std::sync::Mutex::new(Vec::new());
    run(&more, &opts(dir.path()), &|e| {
        if let RunEvent::Started { kind, .. } = e {
            started.lock().unwrap().push(kind);
        }
    })
    .unwrap();
    assert_eq!(*started.lock().unwrap(), vec![JobKind::Task, JobKind::Task]);
    let index = kappa_sweep::store::Store::open(dir.path()).unwrap().index().unwrap();
    assert_eq!(index.len(), 2 + 6);

    // A graceful stop in the middle, then a resume, gives the same bits.
    let dir2 = tempfile::tempdir().unwrap();
    let o = opts(dir2.path());
    let stop = o.stop.clone();
    let finished = AtomicUsize::new(0);
    let s = run(&loaded, &o, &|e| {
        if let RunEvent::Finished { kind: JobKind::Task, .. } = e
            && finished.fetch_add(1, Ordering::SeqCst) == 0
        {
            stop.store(true, Ordering::SeqCst);
        }
        if let RunEvent::Progress { done, .. } = e
            && done > 0
            && finished.load(Ordering::SeqCst) == 0
        {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert!(s.stopped && s.tasks_done < 4, "{s:?}");
    run(&loaded, &opts(dir2.path()), &|_| {}).unwrap();
    let second = collect_results(&loaded, dir2.path()).unwrap();
    assert_eq!(second.len(), 4);
    for (id, r) in &first {
        assert_eq!(bytes(&second[id]), bytes(r), "task {id} identical after stop and resume");
    }
}

#[test]
fn trajectories_are_recorded_in_segments_and_change_no_bit() {
    let text = smoke();
    let plain = parse(Path::new("smoke.toml"), &text).unwrap().restrict(Some(1), Some(4.0)).unwrap();
    let traced_text = text.replace(
        "checkpoint_every = 400",
        "checkpoint_every = 400\ntrajectory = true\ntrajectory_stride = 50\nframe_stride = 300",
    );
    let traced = parse(Path::new("smoke.toml"), &traced_text).unwrap().restrict(Some(1), Some(4.0)).unwrap();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run(&plain, &opts(a.path()), &|_| {}).unwrap();
    run(&traced, &opts(b.path()), &|_| {}).unwrap();
    let ra = collect_results(&plain, a.path()).unwrap();
    let rb = collect_results(&traced, b.path()).unwrap();
    assert_eq!(ra.len(), 1);
    let id = ra.keys().next().unwrap();
    assert_eq!(bytes(&ra[id]), bytes(&rb[id]), "recording a trajectory changes no result");
    let seg_dir = b.path().join("tasks").join(id).join("trajectory");
    let segments: Vec<_> = std::fs::read_dir(&seg_dir).unwrap().map(|e| e.unwrap().path()).collect();
    assert!(segments.len() > 3, "one segment per checkpoint interval: {segments:?}");
    assert!(
        segments
            .iter()
            .all(|p| p.extension().is_some_and(|e| e == "mcap") && std::fs::metadata(p).unwrap().len() > 100)
    );
    assert!(!a.path().join("tasks").join(id).join("trajectory").exists());
}
