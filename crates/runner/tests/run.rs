//! The sweep runner on the smoke workflow: everything completes, a rerun does nothing, an
//! added frequency runs only the new tasks, a graceful stop resumes to identical bits.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use kappa_runner::run::{RunEvent, RunOptions, collect_results, run};
use kappa_runner::store::JobKind;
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

fn bytes(r: &kappa_store::StoredResult) -> Vec<u8> {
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
        // Every training block and stationarity snapshot records its plastic activity.
        assert!(
            r.result
                .training
                .iter()
                .chain([])
                .all(|t| t.activity.as_ref().is_some_and(|a| a.threshold == 0.05))
        );
        assert!(r.result.stationarity.iter().all(|s| s.activity.is_some()));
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
    let index = kappa_runner::store::Store::open(dir.path()).unwrap().index().unwrap();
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

/// One seed of the smoke sweep: one packing, the tasks at omega 2 and 4.
fn one_seed() -> kappa_sweep::validate::LoadedSweep {
    parse(Path::new("smoke.toml"), &smoke().replace("seeds = 2", "seeds = [1]")).unwrap()
}

/// Runs `loaded` on `dir`; returns the jobs started and the notices.
fn run_noting(loaded: &kappa_sweep::validate::LoadedSweep, o: &RunOptions) -> (Vec<JobKind>, Vec<String>) {
    let started = std::sync::Mutex::new(Vec::new());
    let notices = std::sync::Mutex::new(Vec::new());
    let s = run(loaded, o, &|e| match e {
        RunEvent::Started { kind, .. } => started.lock().unwrap().push(kind),
        RunEvent::Notice { message } => notices.lock().unwrap().push(message),
        _ => {}
    })
    .unwrap();
    assert_eq!(s.tasks_failed, 0, "{s:?}");
    (started.into_inner().unwrap(), notices.into_inner().unwrap())
}

fn quarantined(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir.join("quarantine"))
        .map(|rd| {
            rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| !n.ends_with(".why.txt"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// The reproductions of "results that lie" and "one damaged file blocks a sweep forever":
/// another task's result in a task's directory, a flipped bit in a stored fit, a truncated
/// result, a truncated packing, a corrupt index and a flipped bit in a checkpoint. Each used
/// to be believed (or to stop every later run); each is now moved to `quarantine/` with a
/// notice, its job is redone, and the store ends as a clean run leaves it, bit for bit.
#[test]
fn damaged_or_misplaced_files_are_set_aside_and_redone_to_the_same_bits() {
    let loaded = one_seed();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_eq!(run_noting(&loaded, &opts(d)).0.len(), 3);
    let reference = collect_results(&loaded, d).unwrap();
    let ids: Vec<String> = reference.keys().cloned().collect();
    let (a, b) = (&ids[0], &ids[1]);
    let result = |id: &str| d.join("tasks").join(id).join("result.h5");
    let same_as_reference = || {
        let now = collect_results(&loaded, d).unwrap();
        assert_eq!(now.len(), 2);
        for (id, r) in &reference {
            assert_eq!(bytes(&now[id]), bytes(r), "task {id}");
        }
    };

    // Another task's result in a's directory.
    std::fs::copy(result(b), result(a)).unwrap();
    let (started, notices) = run_noting(&loaded, &opts(d));
    assert_eq!(started, [JobKind::Task], "{notices:?}");
    assert!(notices.iter().any(|n| n.contains(&format!("it holds the result of task {b}"))), "{notices:?}");
    same_as_reference();

    // A flipped bit in a's stored kappa.
    let kappa = reference[a].result.fits[0].kappa.to_le_bytes();
    let mut bytes_a = std::fs::read(result(a)).unwrap();
    let at = bytes_a.windows(8).position(|w| w == kappa).expect("kappa stored raw");
    bytes_a[at + 7] ^= 0x40;
    std::fs::write(result(a), &bytes_a).unwrap();
    assert!(!collect_results(&loaded, d).unwrap().contains_key(a), "a damaged result is not believed");
    let (started, _) = run_noting(&loaded, &opts(d));
    assert_eq!(started, [JobKind::Task]);
    same_as_reference();

    // A truncated result, and a truncated packing under a missing result.
    let full = std::fs::read(result(a)).unwrap();
    std::fs::write(result(a), &full[..full.len() / 2]).unwrap();
    let (started, _) = run_noting(&loaded, &opts(d));
    assert_eq!(started, [JobKind::Task]);
    same_as_reference();
    let packing = std::fs::read_dir(d.join("packings"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
        .join("packing.h5");
    let full = std::fs::read(&packing).unwrap();
    std::fs::write(&packing, &full[..full.len() / 3]).unwrap();
    std::fs::remove_file(result(a)).unwrap();
    let (started, notices) = run_noting(&loaded, &opts(d));
    assert_eq!(started, [JobKind::Packing, JobKind::Task], "the packing is made again: {notices:?}");
    same_as_reference();

    // A corrupt index.
    std::fs::write(d.join("index.json"), b"{\"truncated").unwrap();
    let (started, notices) = run_noting(&loaded, &opts(d));
    assert!(started.is_empty());
    assert!(notices.iter().any(|n| n.contains("index.json")), "{notices:?}");
    let index = kappa_runner::store::Store::open(d).unwrap().index().unwrap();
    assert_eq!(index.len(), 3, "rebuilt from the files");
    assert!(index.values().all(|e| e.status == kappa_runner::store::JobStatus::Done), "{index:?}");

    // A flipped bit in a checkpoint: stop a's rerun at its first checkpoint, damage it.
    std::fs::remove_file(result(a)).unwrap();
    let o = opts(d);
    let stop = o.stop.clone();
    let s = run(&loaded, &o, &|e| {
        if let RunEvent::Started { kind: JobKind::Task, .. } = e {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert!(s.stopped && s.tasks_interrupted == 1, "{s:?}");
    let ckpt = d.join("tasks").join(a).join("checkpoint.bin");
    let mut c = std::fs::read(&ckpt).unwrap();
    let mid = c.len() / 2;
    c[mid] ^= 0x10;
    std::fs::write(&ckpt, &c).unwrap();
    let (started, _) = run_noting(&loaded, &opts(d));
    assert_eq!(started, [JobKind::Task]);
    same_as_reference();
    let log = std::fs::read_to_string(d.join("tasks").join(a).join("log.txt")).unwrap();
    assert!(log.contains("checkpoint refused"), "{log}");
    let q = quarantined(d);
    for what in ["index.json", "checkpoint.bin", "packing.h5"] {
        assert!(q.iter().any(|n| n.contains(what)), "{what} kept in quarantine/: {q:?}");
    }
    assert_eq!(q.iter().filter(|n| n.contains("result.h5")).count(), 3, "{q:?}");
}

/// Symbolic links planted in the results directory were followed (`log.txt` appended to
/// any file), and leaked temporaries stayed forever.
#[test]
fn planted_links_are_not_followed_and_leaked_temporaries_are_removed() {
    let loaded = one_seed().restrict(Some(1), Some(4.0)).unwrap();
    let graph = kappa_sweep::expand(&loaded).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let outside = tempfile::tempdir().unwrap();
    let d = dir.path();
    let victim = outside.path().join("victim.txt");
    std::fs::write(&victim, "untouched").unwrap();
    let task_dir = d.join("tasks").join(&graph.tasks[0].id);
    std::fs::create_dir_all(&task_dir).unwrap();
    std::os::unix::fs::symlink(&victim, task_dir.join("log.txt")).unwrap();
    let leaked = task_dir.join(".result.h5.tmp.4194303");
    std::fs::write(&leaked, "half a file").unwrap();
    let (started, notices) = run_noting(&loaded, &opts(d));
    assert_eq!(started.len(), 2);
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "untouched");
    assert!(!leaked.exists(), "{notices:?}");
    assert!(notices.iter().any(|n| n.contains("temporary")), "{notices:?}");
    // A `sweeps` directory that leads outside the store is refused before anything is written.
    let d2 = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(outside.path(), d2.path().join("sweeps")).unwrap();
    let e = run(&loaded, &opts(d2.path()), &|_| {}).unwrap_err().to_string();
    assert!(e.contains("outside"), "{e}");
    assert!(!outside.path().join("smoke.toml").exists());
}

/// A runner stopped with SIGSTOP made a second runner wait forever without a word; the
/// waiting runner now names the holder (pid, host, since when, last heartbeat). And `--jobs
/// 100000` started 100000 threads; it is capped with a notice.
#[test]
fn a_waiting_runner_names_the_holder_and_jobs_are_capped() {
    let loaded = one_seed().restrict(Some(1), Some(4.0)).unwrap();
    let graph = kappa_sweep::expand(&loaded).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = kappa_runner::store::Store::open(dir.path()).unwrap();
    let held = store.claim(JobKind::Packing, &graph.packings[0].id).unwrap().unwrap();
    let mut o = opts(dir.path());
    o.jobs = 100_000;
    let stop = o.stop.clone();
    let waiting = std::sync::Mutex::new(Vec::new());
    let notices = std::sync::Mutex::new(Vec::new());
    run(&loaded, &o, &|e| match e {
        RunEvent::Waiting { holder, .. } => {
            waiting.lock().unwrap().push(holder);
            stop.store(true, Ordering::SeqCst);
        }
        RunEvent::Notice { message } => notices.lock().unwrap().push(message),
        _ => {}
    })
    .unwrap();
    drop(held);
    let waiting = waiting.into_inner().unwrap();
    let who = waiting.first().expect("a Waiting event");
    assert!(
        who.contains(&format!("pid {}", std::process::id())) && who.contains(" since ") && who.contains("heartbeat"),
        "{who}"
    );
    let notices = notices.into_inner().unwrap();
    assert!(notices.iter().any(|n| n.starts_with("100000 jobs at once asked for; running")), "{notices:?}");
}

/// A static sweep with the smoke sweep's system: it shares the smoke sweep's packings (same
/// ids), runs one task per (seed, Delta) at omega 0, and stores the inflation's profile, both
/// static fits and its plastic activity; a frequency or a drive axis in it is refused.
#[test]
fn a_static_sweep_shares_the_packings_and_stores_profile_fits_and_activity() {
    let dynamic = smoke();
    let text = dynamic
        .replace("omega = [2.0, 4.0]\n", "")
        .replace("[sweep]\n", "[experiment]\nkind = \"static\"\n\n[sweep]\n")
        + "\n[sweep.axes]\n\"protocol.inflate\" = [0.1, 0.4]\n";
    let loaded = parse(Path::new("smoke-static.toml"), &text).unwrap_or_else(|e| panic!("{e}"));
    let graph = kappa_sweep::expand(&loaded).unwrap();
    let smoke_graph = kappa_sweep::expand(&parse(Path::new("smoke.toml"), &dynamic).unwrap()).unwrap();
    let ids = |g: &kappa_sweep::TaskGraph| g.packings.iter().map(|p| p.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&graph), ids(&smoke_graph), "the static sweep reuses the dynamic sweep's packings");
    assert_eq!(graph.tasks.len(), 4);
    assert!(graph.tasks.iter().all(|t| t.omega == 0.0 && !smoke_graph.tasks.iter().any(|d| d.id == t.id)));

    let dir = tempfile::tempdir().unwrap();
    let summary = run(&loaded, &opts(dir.path()), &|_| {}).unwrap();
    assert_eq!((summary.packings_done, summary.tasks_done, summary.tasks_failed), (2, 4, 0), "{summary:?}");
    let results = collect_results(&loaded, dir.path()).unwrap();
    for t in &graph.tasks {
        let r = &results[&t.id].result;
        let s = r.statics.as_ref().expect("a static task stores its /static group");
        assert_eq!(s.inflate, t.params.protocol.inflate);
        assert_eq!((s.chi.len(), s.u.len(), s.band_counts.len()), (6, 6, 6));
        // The inflated wall pushes the disks outward, most near it.
        assert!(s.u[0] > s.u[5] && s.u[0] > 0.0, "u {:?}", s.u);
        assert!(s.fit.kappa2.is_finite() && s.fit.dof == 3 && s.walls_fit.dof == 5);
        assert!(s.activity.threshold == 0.05 && s.activity.max > 0.0);
        assert!(r.profiles.is_none() && r.fits.is_empty() && r.particle_steps > 0);
    }

    for (bad, key) in [
        (text.replace("[sweep]\n", "[sweep]\nomega = [2.0]\n"), "sweep.omega"),
        (text.clone() + "\"protocol.amplitude\" = [0.01, 0.02]\n", "sweep.axes.protocol.amplitude"),
        (dynamic.replace("omega = [2.0, 4.0]\n", ""), "sweep"),
    ] {
        let e = parse(Path::new("bad.toml"), &bad).unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
}

/// A task's stored cost (`/cost`): one session with every phase when it runs through; a task
/// stopped at a checkpoint keeps its session's cost beside the checkpoint (`cost.json`), and
/// once resumed and finished stores two sessions whose counts are the uninterrupted run's,
/// the file beside the checkpoint gone. A packing stores its preparation and its moduli.
#[test]
fn a_stopped_and_resumed_task_stores_the_sum_of_its_sessions_with_the_counts_of_one_run() {
    use kappa_protocol::CostPhase;
    let one = parse(Path::new("smoke.toml"), &smoke()).unwrap().restrict(Some(1), Some(2.0)).unwrap();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run(&one, &opts(a.path()), &|_| {}).unwrap();
    let through = collect_results(&one, a.path()).unwrap().into_values().next().unwrap();
    let whole = through.cost.clone().expect("a new result has a cost");
    assert_eq!(whole.sessions, 1);
    let phases: Vec<CostPhase> = whole.phases.keys().copied().collect();
    assert_eq!(phases, CostPhase::ALL[2..7], "inflate, train, measure, stationarity, fit");
    assert_eq!(whole.particle_steps() + whole.force_evaluations() * 240, through.result.particle_steps);
    assert!(whole.wall_seconds >= whole.phases.values().map(|p| p.wall_seconds).sum::<f64>() && whole.wall_seconds > 0.0);
    assert!(whole.cpu_seconds() > 0.0, "CPU time is counted on Linux");
    let packing_dir = std::fs::read_dir(a.path().join("packings")).unwrap().next().unwrap().unwrap().path();
    let (rec, _, _) = kappa_store::read_packing(packing_dir.join("packing.h5")).unwrap();
    let pc = rec.cost.expect("a new packing has a cost");
    assert_eq!(pc.phases.keys().copied().collect::<Vec<_>>(), [CostPhase::Preparation, CostPhase::Moduli]);
    assert_eq!(pc.phases[&CostPhase::Preparation].force_evaluations, Some(rec.report.fire_iterations));
    assert_eq!(
        (pc.phases[&CostPhase::Moduli].force_evaluations, pc.phases[&CostPhase::Moduli].disks),
        (None, 200)
    );

    // Stopped at its first checkpoint inside a drive (asked as it starts), then resumed.
    let o = opts(b.path());
    let stop = o.stop.clone();
    let s = run(&one, &o, &|e| {
        if let RunEvent::Started { kind: JobKind::Task, .. } = e {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(s.tasks_interrupted, 1, "{s:?}");
    let task_dir = std::fs::read_dir(b.path().join("tasks")).unwrap().next().unwrap().unwrap().path();
    let kept: kappa_protocol::JobCost = serde_json::from_slice(&std::fs::read(task_dir.join("cost.json")).unwrap()).unwrap();
    assert_eq!(kept.sessions, 1);
    run(&one, &opts(b.path()), &|_| {}).unwrap();
    let resumed = collect_results(&one, b.path()).unwrap().into_values().next().unwrap();
    assert_eq!(bytes(&resumed), bytes(&through), "the cost changes no bit of the result");
    let cost = resumed.cost.unwrap();
    assert_eq!(cost.sessions, 2);
    assert_eq!(cost.counts(), whole.counts());
    assert!(!task_dir.join("cost.json").exists() && !task_dir.join("checkpoint.bin").exists());
}
