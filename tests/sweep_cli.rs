//! `kappa run` as a process: killed with SIGKILL at an arbitrary moment and rerun, stopped
//! with Ctrl-C (SIGINT) and rerun, and run twice at once on one results directory; every time
//! the results are those of an uninterrupted run, bit for bit, and no task runs twice.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn spawn_run(results: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args([
            "run",
            repo("workflows/smoke.toml").to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
            "--jobs",
            "2",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("kappa runs")
}

fn run_to_end(results: &Path) -> std::process::Output {
    let out = spawn_run(results).wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "kappa run failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every task's result (without provenance), as text that round-trips its floats exactly.
fn results(results: &Path) -> Vec<(String, String)> {
    let loaded = kappa_sweep::load(repo("workflows/smoke.toml")).unwrap();
    let map = kappa_runner::run::collect_results(&loaded, results).unwrap();
    map.into_iter().map(|(id, r)| (id, format!("{:?}", r.result))).collect()
}

fn reference() -> &'static Vec<(String, String)> {
    static REF: OnceLock<Vec<(String, String)>> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        run_to_end(dir.path());
        let r = results(dir.path());
        assert_eq!(r.len(), 4, "the smoke sweep has four tasks");
        r
    })
}

fn wait_for(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn any_checkpoint(results: &Path) -> bool {
    std::fs::read_dir(results.join("tasks"))
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| e.path().join("checkpoint.bin").exists())
}

/// Starts a run, sends it `signal` (`-INT`: Ctrl-C) once a first checkpoint is written, and
/// returns what it printed when it stopped.
fn signal_at_first_checkpoint(results: &Path, signal: &str) -> std::process::Output {
    let child = spawn_run(results);
    let pid = child.id().to_string();
    wait_for("a first checkpoint", Duration::from_secs(120), || any_checkpoint(results));
    assert!(Command::new("kill").args([signal, &pid]).status().unwrap().success());
    child.wait_with_output().unwrap()
}

fn interrupt_at_first_checkpoint(results: &Path) -> std::process::Output {
    signal_at_first_checkpoint(results, "-INT")
}

/// An interrupted run exits 128 + the signal (unless nothing was left to do when it stopped).
fn stopped_or_done(out: &std::process::Output, code: i32) -> bool {
    out.status.success() || out.status.code() == Some(code)
}

#[test]
fn sigkill_at_arbitrary_moments_then_rerun_gives_identical_results() {
    let want = reference();
    // Moments spread over the run: during packing, early and late in the tasks.
    for delay_ms in [700u64, 2500, 5000] {
        let dir = tempfile::tempdir().unwrap();
        let mut child = spawn_run(dir.path());
        std::thread::sleep(Duration::from_millis(delay_ms));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        run_to_end(dir.path());
        assert_eq!(&results(dir.path()), want, "killed after {delay_ms} ms, then resumed");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("tasks"))
            .unwrap()
            .flatten()
            .filter(|e| e.path().join("checkpoint.bin").exists())
            .collect();
        assert!(leftovers.is_empty(), "finished tasks keep no checkpoint");
    }
}

#[test]
fn ctrl_c_stops_at_a_checkpoint_and_the_rerun_completes() {
    let want = reference();
    let dir = tempfile::tempdir().unwrap();
    let out = interrupt_at_first_checkpoint(dir.path());
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    // It used to exit 0 with the sweep unfinished.
    assert_eq!(out.status.code(), Some(130), "a run stopped by SIGINT exits 130: {stdout}\n{stderr}");
    assert!(stderr.contains("resume with `kappa run"), "{stderr}");
    let status = Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args(["status", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(status.status.success());
    run_to_end(dir.path());
    assert_eq!(&results(dir.path()), want);
}

/// A checkpoint this kappa cannot resume (here: damaged, or of an older format) only costs the
/// time it saved: the task starts over, says so in its log, and ends with the uninterrupted
/// run's result instead of failing.
#[test]
fn an_unreadable_checkpoint_restarts_its_task() {
    let want = reference();
    // A task can still finish between its first checkpoint and the stop (then it keeps no
    // checkpoint): interrupt fresh runs until one stops with a checkpoint left.
    let dir = (0..10)
        .map(|_| {
            let dir = tempfile::tempdir().unwrap();
            assert!(stopped_or_done(&interrupt_at_first_checkpoint(dir.path()), 130));
            dir
        })
        .find(|dir| any_checkpoint(dir.path()))
        .expect("an interrupted run that leaves a checkpoint");
    let mut spoiled = 0;
    for (k, e) in std::fs::read_dir(dir.path().join("tasks")).unwrap().flatten().enumerate() {
        let ckpt = e.path().join("checkpoint.bin");
        if ckpt.exists() {
            // An older format number, or bytes that are not a checkpoint at all.
            let bytes: &[u8] = if k % 2 == 0 { &[2, 0, 0, 0, 7, 7] } else { b"not a checkpoint" };
            std::fs::write(&ckpt, bytes).unwrap();
            spoiled += 1;
        }
    }
    assert!(spoiled > 0);
    run_to_end(dir.path());
    assert_eq!(&results(dir.path()), want);
    let logs: String = std::fs::read_dir(dir.path().join("tasks"))
        .unwrap()
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.path().join("log.txt")).ok())
        .collect();
    assert_eq!(logs.matches("checkpoint not resumable").count(), spoiled, "{logs}");
}

/// SIGTERM (a scheduler's stop) used to end the run with exit 0 and the sweep unfinished.
#[test]
fn sigterm_stops_at_a_checkpoint_exits_143_and_says_how_to_resume() {
    let want = reference();
    let dir = tempfile::tempdir().unwrap();
    let out = signal_at_first_checkpoint(dir.path(), "-TERM");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert!(
        stderr.contains("resume with `kappa run") && stderr.contains(dir.path().to_str().unwrap()),
        "{stderr}"
    );
    run_to_end(dir.path());
    assert_eq!(&results(dir.path()), want);
}

#[test]
fn two_runners_on_one_store_share_the_work_and_never_run_a_task_twice() {
    let want = reference();
    let dir = tempfile::tempdir().unwrap();
    let a = spawn_run(dir.path());
    let b = spawn_run(dir.path());
    for child in [a, b] {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(&results(dir.path()), want);
    for entry in std::fs::read_dir(dir.path().join("tasks")).unwrap().flatten() {
        let log = std::fs::read_to_string(entry.path().join("log.txt")).unwrap();
        assert_eq!(log.matches("finished:").count(), 1, "task {:?} ran once:\n{log}", entry.file_name());
    }
    for entry in std::fs::read_dir(dir.path().join("packings")).unwrap().flatten() {
        let log = std::fs::read_to_string(entry.path().join("log.txt")).unwrap();
        assert_eq!(log.matches("packing started").count(), 1, "packing prepared once:\n{log}");
    }
}

#[test]
fn a_failing_task_is_recorded_with_its_reason_and_the_rest_complete() {
    // omega = 900 passes the file's checks, but with this packing's time step its period is
    // shorter than the contact time: the task refuses to start, and says why.
    let text = std::fs::read_to_string(repo("workflows/smoke.toml"))
        .unwrap()
        .replace("omega = [2.0, 4.0]", "omega = [2.0, 900.0]")
        .replace("seeds = 2", "seeds = 1");
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("failing.toml");
    std::fs::write(&sweep, text).unwrap();
    let results = dir.path().join("results");
    let run = |extra: &[&str]| {
        let mut args = vec!["run", sweep.to_str().unwrap(), "--results", results.to_str().unwrap()];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_kappa")).args(&args).output().unwrap()
    };
    let out = run(&[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(4), "a failed task makes the run exit 4: {stdout}");
    assert!(stdout.contains("1/2 tasks done, 1 failed"), "{stdout}");
    assert!(stdout.contains("shorter than 50 time steps"), "the failure says why: {stdout}");
    let status = Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args(["status", results.to_str().unwrap()])
        .output()
        .unwrap();
    let status = String::from_utf8_lossy(&status.stdout);
    assert!(status.contains("1 failed") && status.contains("last error"), "{status}");
    // A refusal to start writes no result, so a rerun tries it again, as --retry-failed does;
    // both report it the same way.
    let out = run(&[]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 interrupted"));
    let out = run(&["--retry-failed"]);
    assert_eq!(out.status.code(), Some(4));
}

/// Copies the files a results repository keeps (store marker, sweep files, packings and task
/// results; no index, checkpoints, heartbeats, holders or locks) from `from` to `to`.
fn copy_results_only(from: &Path, to: &Path) {
    std::fs::copy(from.join("kappa-store.json"), to.join("kappa-store.json")).unwrap();
    for dir in ["sweeps", "packings", "tasks"] {
        for e in std::fs::read_dir(from.join(dir)).unwrap().flatten() {
            let p = e.path();
            if p.is_file() {
                std::fs::create_dir_all(to.join(dir)).unwrap();
                std::fs::copy(&p, to.join(dir).join(e.file_name())).unwrap();
                continue;
            }
            for name in ["packing.h5", "result.h5", "log.txt"] {
                if p.join(name).exists() {
                    let d = to.join(dir).join(e.file_name());
                    std::fs::create_dir_all(&d).unwrap();
                    std::fs::copy(p.join(name), d.join(name)).unwrap();
                }
            }
        }
    }
}

#[test]
fn a_store_copied_without_its_scratch_is_done_and_reruns_nothing() {
    let a = tempfile::tempdir().unwrap();
    run_to_end(a.path());
    let bytes = |dir: &Path| -> Vec<Vec<u8>> {
        let mut v: Vec<_> = std::fs::read_dir(dir.join("tasks"))
            .unwrap()
            .flatten()
            .map(|e| e.path().join("result.h5"))
            .collect();
        v.sort();
        v.iter().map(|p| std::fs::read(p).unwrap()).collect()
    };
    // Without an index, and with a stale one that calls every job pending (results merged into a
    // store whose index predates them).
    for stale_index in [false, true] {
        let b = tempfile::tempdir().unwrap();
        copy_results_only(a.path(), b.path());
        if stale_index {
            let index = std::fs::read_to_string(a.path().join("index.json")).unwrap();
            assert!(index.contains(r#""status":"done""#), "{index}");
            std::fs::write(b.path().join("index.json"), index.replace(r#""status":"done""#, r#""status":"pending""#)).unwrap();
        }
        let before = bytes(b.path());
        run_to_end(b.path());
        assert_eq!(bytes(b.path()), before, "no task ran again: every result file is unchanged");
        assert_eq!(results(b.path()), results(a.path()));
        let status = Command::new(env!("CARGO_BIN_EXE_kappa"))
            .args(["status", b.path().to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&status.stdout);
        assert!(status.status.success(), "{text}");
        assert!(
            text.contains("6 jobs: 6 done"),
            "two packings and four tasks done (stale index: {stale_index}): {text}"
        );
    }
}

fn kappa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kappa")).args(args).output().unwrap()
}

/// A truncated `result.h5` used to show as done in `status` and to stop every later `run`
/// (exit 4); a corrupt `index.json` stopped `status`, `run` and `report` until deleted by
/// hand; `clean` left the temporaries of interrupted writes in the root. Now `status` sets
/// the damaged file aside and says so, the index is rebuilt, `run` redoes the task to the
/// same bits, and `clean` removes the leaked temporary.
#[test]
fn status_run_and_clean_get_past_damaged_files() {
    let want = reference();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    run_to_end(dir.path());
    let task = std::fs::read_dir(dir.path().join("tasks")).unwrap().next().unwrap().unwrap().path();
    let full = std::fs::read(task.join("result.h5")).unwrap();
    std::fs::write(task.join("result.h5"), &full[..full.len() / 2]).unwrap();
    std::fs::write(dir.path().join("index.json"), b"{\"truncated").unwrap();
    let status = kappa(&["status", d]);
    let (stdout, stderr) = (String::from_utf8_lossy(&status.stdout), String::from_utf8_lossy(&status.stderr));
    assert!(status.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("6 jobs: 5 done, 1 pending"), "{stdout}\n{stderr}");
    assert!(stderr.contains("result.h5 is damaged") && stderr.contains("index.json is damaged"), "{stderr}");
    run_to_end(dir.path());
    assert_eq!(&results(dir.path()), want);
    assert!(String::from_utf8_lossy(&kappa(&["status", d]).stdout).contains("6 jobs: 6 done"));
    let leaked = dir.path().join(".index.json.tmp.4194302");
    std::fs::write(&leaked, b"{").unwrap();
    let clean = kappa(&["clean", d]);
    assert!(clean.status.success(), "{}", String::from_utf8_lossy(&clean.stderr));
    assert!(!leaked.exists(), "{}", String::from_utf8_lossy(&clean.stdout));
}

/// `git_commit` was read at run time by asking git in the source directory: a binary run
/// elsewhere, or without git, recorded another commit or none. It is now the commit the
/// binary was built from, whatever PATH holds when it runs.
#[test]
fn provenance_carries_the_commit_the_binary_was_built_from() {
    let head = Command::new("git").args(["rev-parse", "HEAD"]).current_dir(repo(".")).output().unwrap();
    let head = String::from_utf8_lossy(&head.stdout).trim().to_owned();
    assert_eq!(head.len(), 40, "the tests run in a git checkout");
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args([
            "task",
            repo("workflows/smoke.toml").to_str().unwrap(),
            "--seed",
            "0",
            "--omega",
            "4",
            "--results",
            dir.path().to_str().unwrap(),
        ])
        .env("PATH", "")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let task = std::fs::read_dir(dir.path().join("tasks")).unwrap().next().unwrap().unwrap().path();
    let stored = kappa_store::read_stored_result(task.join("result.h5")).unwrap();
    assert_eq!(stored.provenance.git_commit.as_deref(), Some(head.as_str()));
}

/// A task stopped at a checkpoint keeps the cost of its session beside it (`cost.json`);
/// `kappa clean --checkpoints` removes both, and the tasks then start over, their stored
/// costs of one session each.
#[test]
fn clean_checkpoints_removes_the_session_costs_beside_them_and_tasks_count_from_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = interrupt_at_first_checkpoint(dir.path());
    assert!(stopped_or_done(&out, 130), "{}", String::from_utf8_lossy(&out.stderr));
    let task_dirs: Vec<std::path::PathBuf> = std::fs::read_dir(dir.path().join("tasks")).unwrap().flatten().map(|e| e.path()).collect();
    let stopped: Vec<&std::path::PathBuf> = task_dirs.iter().filter(|d| d.join("checkpoint.bin").exists()).collect();
    for d in &stopped {
        assert!(d.join("cost.json").exists(), "{} has a checkpoint and no cost.json", d.display());
    }
    let clean = kappa(&["clean", dir.path().to_str().unwrap(), "--checkpoints"]);
    assert!(clean.status.success(), "{}", String::from_utf8_lossy(&clean.stderr));
    assert!(task_dirs.iter().all(|d| !d.join("cost.json").exists() && !d.join("checkpoint.bin").exists()));
    run_to_end(dir.path());
    let loaded = kappa_sweep::load(repo("workflows/smoke.toml")).unwrap();
    for (id, r) in kappa_runner::run::collect_results(&loaded, dir.path()).unwrap() {
        assert_eq!(r.cost.map(|c| c.sessions), Some(1), "task {id}");
    }
}
