//! `kappa slurm` against a real Slurm: each test starts a single-node cluster on localhost
//! (munged, slurmctld, slurmd from Debian's `slurm-wlm` and `munge`, configured from
//! tests/slurm/slurm.conf.in in a scratch directory), submits sweeps through `kappa slurm
//! submit`, and stops the daemons by their pids when it ends, passed or failed.
//!
//! Without the daemons (or without root, which slurmd needs) the tests skip with a note,
//! unless KAPPA_REQUIRE_TOOLS=1 (CI), where they fail.

use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn require_tools() -> bool {
    std::env::var("KAPPA_REQUIRE_TOOLS").as_deref() == Ok("1")
}

/// A program on PATH or in the sbin directories (not always on a non-login PATH).
fn tool(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/usr/bin", "/sbin"].iter().map(PathBuf::from))
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The daemons of one test's cluster; dropping it cancels every job and stops them by pid.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// Starts the cluster, or says why it cannot (`None`: skip).
    fn start() -> Option<Cluster> {
        let missing: Vec<&str> = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scancel"]
            .into_iter()
            .filter(|t| tool(t).is_none())
            .collect();
        let why = if !missing.is_empty() {
            Some(format!(
                "{} not found (apt-get install slurm-wlm munge; tests/setup.sh does it)",
                missing.join(", ")
            ))
        } else if !is_root() {
            Some("slurmd must run as root".to_owned())
        } else {
            None
        };
        if let Some(why) = why {
            assert!(!require_tools(), "KAPPA_REQUIRE_TOOLS=1 but the Slurm test cluster cannot start: {why}");
            eprintln!("skipping the Slurm tests: {why}");
            return None;
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // munged insists that every directory on its socket's path be searchable by all.
        std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o755)).unwrap();
        for sub in ["state", "spool", "log", "munge-socket"] {
            std::fs::create_dir(d.join(sub)).unwrap();
            std::fs::set_permissions(d.join(sub), std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        std::fs::create_dir(d.join("munge")).unwrap();
        std::fs::set_permissions(d.join("munge"), std::fs::Permissions::from_mode(0o700)).unwrap();
        let mut key = vec![0u8; 1024];
        std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut key)).unwrap();
        let key_path = d.join("munge/munge.key");
        std::fs::write(&key_path, &key).unwrap();
        std::fs::set_permissions(&key_path, std::fs::Permissions::from_mode(0o400)).unwrap();
        let template = std::fs::read_to_string(repo("tests/slurm/slurm.conf.in")).unwrap();
        let conf_text = template
            .replace("@DIR@", d.to_str().unwrap())
            .replace("@CTLD_PORT@", &free_port().to_string())
            .replace("@SLURMD_PORT@", &free_port().to_string());
        let conf = d.join("slurm.conf");
        std::fs::write(&conf, conf_text).unwrap();
        let mut cluster = Cluster {
            conf: conf.clone(),
            daemons: Vec::new(),
            dir,
        };
        let d = cluster.dir.path().to_owned();
        let log = |name: &str| std::fs::File::create(d.join("log").join(name)).unwrap();
        let socket = d.join("munge-socket/munge.socket");
        let munged = Command::new(tool("munged").unwrap())
            .arg("-F")
            .arg(format!("--key-file={}", key_path.display()))
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--pid-file={}", d.join("munge/munged.pid").display()))
            .arg(format!("--log-file={}", d.join("log/munged.log").display()))
            .arg(format!("--seed-file={}", d.join("munge/munged.seed").display()))
            .stdout(log("munged.out"))
            .stderr(log("munged.err"))
            .spawn()
            .expect("munged starts");
        cluster.daemons.push(("munged", munged));
        cluster.wait("munged's socket", Duration::from_secs(20), || socket.exists());
        let ctld = Command::new(tool("slurmctld").unwrap())
            .args(["-D", "-i", "-f"])
            .arg(&conf)
            .env("SLURM_CONF", &conf)
            .stdout(log("slurmctld.out"))
            .stderr(log("slurmctld.err"))
            .spawn()
            .expect("slurmctld starts");
        cluster.daemons.push(("slurmctld", ctld));
        let slurmd = Command::new(tool("slurmd").unwrap())
            .args(["-D", "-N", "localhost", "-f"])
            .arg(&conf)
            .env("SLURM_CONF", &conf)
            .stdout(log("slurmd.out"))
            .stderr(log("slurmd.err"))
            .spawn()
            .expect("slurmd starts");
        cluster.daemons.push(("slurmd", slurmd));
        let started = Instant::now();
        cluster.wait("the node to be idle in sinfo", Duration::from_secs(60), || {
            cluster_cmd(&conf, "sinfo", &["-h", "-o", "%T"]).is_some_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        eprintln!("slurm test cluster up in {:.1} s ({})", started.elapsed().as_secs_f64(), d.display());
        Some(cluster)
    }

    fn wait(&mut self, what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
        let start = Instant::now();
        while !cond() {
            for (name, child) in &mut self.daemons {
                if let Ok(Some(status)) = child.try_wait() {
                    panic!("{name} exited ({status}) while waiting for {what}");
                }
            }
            assert!(start.elapsed() < timeout, "timed out after {timeout:?} waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A command with this cluster's configuration.
    fn cmd(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn kappa(&self, args: &[&str]) -> Output {
        let out = self
            .cmd(env!("CARGO_BIN_EXE_kappa"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "kappa {args:?} failed: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        out
    }

    /// Every job in the queue, one line per array element: `jobid|index|state`.
    fn queue(&self) -> Vec<String> {
        let out = cluster_cmd(&self.conf, "squeue", &["-h", "-r", "-o", "%F|%K|%T"]).expect("squeue runs");
        String::from_utf8_lossy(&out.stdout).lines().map(str::to_owned).collect()
    }

    fn wait_queue_empty(&mut self, timeout: Duration) {
        let conf = self.conf.clone();
        self.wait("the queue to empty", timeout, || {
            cluster_cmd(&conf, "squeue", &["-h", "-o", "%i"]).is_some_and(|o| o.stdout.iter().all(u8::is_ascii_whitespace))
        });
    }
}

fn cluster_cmd(conf: &Path, program: &str, args: &[&str]) -> Option<Output> {
    let out = Command::new(tool(program)?).args(args).env("SLURM_CONF", conf).output().ok()?;
    out.status.success().then_some(out)
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first: their processes are not the daemons' children.
        let _ = cluster_cmd(&self.conf, "scancel", &["--me"]);
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(15) {
            match cluster_cmd(&self.conf, "squeue", &["-h", "-o", "%i"]) {
                Some(o) if o.stdout.iter().all(u8::is_ascii_whitespace) => break,
                None => break,
                _ => std::thread::sleep(Duration::from_millis(200)),
            }
        }
        if std::thread::panicking() {
            for name in ["slurmctld.log", "slurmd.log", "munged.log"] {
                let text = std::fs::read_to_string(self.dir.path().join("log").join(name)).unwrap_or_default();
                let tail: Vec<&str> = text.lines().rev().take(30).collect();
                eprintln!("--- last lines of {name} ---");
                for l in tail.into_iter().rev() {
                    eprintln!("{l}");
                }
            }
        }
        // Each daemon by its pid: SIGTERM, then SIGKILL if it lingers.
        for (_, child) in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(10) {
                if let Ok(Some(_)) = child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// One cluster at a time: the machine has two cores, and so has the test node.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Every task's result (without provenance), as text that round-trips its floats exactly.
fn results(sweep: &Path, results: &Path) -> Vec<(String, String)> {
    let loaded = kappa_sweep::load(sweep).unwrap();
    let map = kappa_runner::run::collect_results(&loaded, results).unwrap();
    map.into_iter().map(|(id, r)| (id, format!("{:?}", r.result))).collect()
}

fn local_run(sweep: &Path, dir: &Path) -> Vec<(String, String)> {
    let out = Command::new(env!("CARGO_BIN_EXE_kappa"))
        .args(["run", sweep.to_str().unwrap(), "--results", dir.to_str().unwrap(), "--jobs", "2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "kappa run failed: {}", String::from_utf8_lossy(&out.stderr));
    results(sweep, dir)
}

fn smoke_reference() -> &'static Vec<(String, String)> {
    static REF: OnceLock<Vec<(String, String)>> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let r = local_run(&repo("workflows/smoke.toml"), dir.path());
        assert_eq!(r.len(), 4, "the smoke sweep has four tasks");
        r
    })
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn smoke_sweep_on_slurm_matches_a_local_run() {
    let _serial = serial();
    let Some(mut cluster) = Cluster::start() else { return };
    let want = smoke_reference();
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().to_str().unwrap();
    let sweep = repo("workflows/smoke.toml");
    let started = Instant::now();
    let out = cluster.kappa(&[
        "slurm",
        "submit",
        sweep.to_str().unwrap(),
        "--results",
        store,
        "--max-running",
        "2",
        "--time",
        "10",
    ]);
    let text = stdout(&out);
    assert!(text.contains("4 array(s) submitted"), "{text}");
    cluster.wait_queue_empty(Duration::from_secs(300));
    eprintln!("smoke sweep on Slurm: {:.1} s", started.elapsed().as_secs_f64());
    assert_eq!(&results(&sweep, dir.path()), want, "Slurm's results are a local run's, bit for bit");
    assert!(dir.path().join("summary.h5").exists(), "the summary job wrote summary.h5");
    let manifest = dir.path().join("slurm/submissions/0001/manifest.json");
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    assert_eq!(m["arrays"].as_array().unwrap().len(), 4, "packings, two task arrays (one per omega), summary");
    let subs: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("slurm/submissions.json")).unwrap()).unwrap();
    assert!(
        subs["submissions"][0]["arrays"]
            .as_array()
            .unwrap()
            .iter()
            .all(|a| a["slurm_job"].as_str().is_some_and(|j| !j.is_empty()))
    );
    let status = stdout(&cluster.kappa(&["slurm", "status", store]));
    assert!(status.contains("6 jobs: 6 done"), "{status}");
    // Every worker ran inside Slurm: the holders name their Slurm jobs.
    for e in std::fs::read_dir(dir.path().join("tasks")).unwrap().flatten() {
        let holder: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(e.path().join("holder.json")).unwrap()).unwrap();
        assert!(holder["slurm_job"].as_str().is_some(), "{holder}");
    }
    let again = stdout(&cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store]));
    assert!(again.contains("nothing to submit (6 job(s) finished"), "{again}");
}

/// A results path with spaces, quotes, `$()`, backticks, `;` and `#` used to go into the
/// scripts unquoted (`--chdir`, `--output`): sbatch split it, and the shell ran what it held.
/// Now Slurm runs the sweep there, to a local run's results, and nothing in the path runs.
#[test]
fn a_results_path_full_of_shell_syntax_is_only_a_path() {
    let _serial = serial();
    let Some(mut cluster) = Cluster::start() else { return };
    let want = smoke_reference();
    let scratch = tempfile::tempdir().unwrap();
    std::fs::set_permissions(scratch.path(), std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let store = scratch.path().join("we ird 'q\" $(touch pwned1) `touch pwned2`; touch pwned3 #x");
    let sweep = repo("workflows/smoke.toml");
    let out = cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store.to_str().unwrap(), "--time", "10"]);
    assert!(stdout(&out).contains("4 array(s) submitted"), "{}", stdout(&out));
    cluster.wait_queue_empty(Duration::from_secs(300));
    assert_eq!(&results(&sweep, &store), want);
    let logs = store.join("slurm/submissions/0001/logs");
    assert_eq!(
        std::fs::read_dir(&logs).unwrap().count(),
        7,
        "one log per element (2 packings, 4 tasks) and the summary's"
    );
    for dir in [scratch.path(), store.as_path(), Path::new("/")] {
        for n in 1..=3 {
            assert!(!dir.join(format!("pwned{n}")).exists(), "pwned{n} created in {}", dir.display());
        }
    }
}

/// A sweep of one task long enough (about 10 s of driving) to be caught mid-task.
fn slow_sweep(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo("workflows/smoke.toml"))
        .unwrap()
        .replace("name = \"smoke\"", "name = \"slow\"")
        .replace("measure_cycles = 3", "measure_cycles = 150")
        .replace("omega = [2.0, 4.0]", "omega = [2.0]")
        .replace("seeds = 2", "seeds = 1");
    let path = dir.join("slow.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_worker_cancelled_mid_task_resumes_from_its_checkpoint_on_resubmission() {
    let _serial = serial();
    let Some(mut cluster) = Cluster::start() else { return };
    let scratch = tempfile::tempdir().unwrap();
    let sweep = slow_sweep(scratch.path());
    let want = local_run(&sweep, &scratch.path().join("local"));
    assert_eq!(want.len(), 1);
    let task_id = want[0].0.clone();
    let store_dir = scratch.path().join("slurm-results");
    let store = store_dir.to_str().unwrap();
    cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store, "--time", "10"]);
    let task_dir = store_dir.join("tasks").join(&task_id);
    let conf = cluster.conf.clone();
    // Mid-task: a checkpoint written and the worker still running in Slurm.
    let mut job = String::new();
    cluster.wait("a checkpoint of the running task", Duration::from_secs(240), || {
        if !task_dir.join("checkpoint.bin").exists() {
            return false;
        }
        let Ok(text) = std::fs::read_to_string(task_dir.join("holder.json")) else {
            return false;
        };
        let Ok(h) = serde_json::from_str::<serde_json::Value>(&text) else {
            return false;
        };
        job = h["slurm_job"].as_str().unwrap_or("").to_owned();
        !job.is_empty()
    });
    let out = cluster_cmd(&conf, "scancel", &[&job]).expect("scancel runs");
    assert!(out.status.success());
    cluster.wait_queue_empty(Duration::from_secs(120));
    let log = std::fs::read_to_string(task_dir.join("log.txt")).unwrap();
    assert!(log.contains("interrupted at a checkpoint"), "the worker checkpointed on SIGTERM:\n{log}");
    assert!(task_dir.join("checkpoint.bin").exists() && !task_dir.join("result.h5").exists());
    let status = stdout(&cluster.kappa(&["slurm", "status", store]));
    assert!(status.contains("1 interrupted"), "{status}");
    // Resubmission: the packing is done, so only the task (and the summary) go in.
    let text = stdout(&cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store, "--time", "10"]));
    assert!(text.contains("2 array(s) submitted; 1 job(s) finished"), "{text}");
    cluster.wait_queue_empty(Duration::from_secs(240));
    let log = std::fs::read_to_string(task_dir.join("log.txt")).unwrap();
    assert!(log.contains("resuming from checkpoint"), "the resubmitted worker resumed:\n{log}");
    assert_eq!(log.matches("finished:").count(), 1, "{log}");
    assert_eq!(results(&sweep, &store_dir), want, "the resumed result is an uninterrupted run's, bit for bit");
}

#[test]
fn submitting_twice_queues_each_job_once_and_cancel_keeps_what_is_done() {
    let _serial = serial();
    let Some(mut cluster) = Cluster::start() else { return };
    let want = smoke_reference();
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().to_str().unwrap();
    let sweep = repo("workflows/smoke.toml");
    let first = stdout(&cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store]));
    assert!(first.contains("4 array(s) submitted"), "{first}");
    let queued_before = cluster.queue();
    let second = stdout(&cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store]));
    let queued_after = cluster.queue();
    assert!(second.contains("nothing to submit"), "{second}");
    assert!(
        queued_after.len() <= queued_before.len(),
        "no new elements: {queued_before:?} then {queued_after:?}"
    );
    let mut elements = queued_after.clone();
    elements.sort();
    elements.dedup();
    assert_eq!(elements.len(), queued_after.len(), "each element once: {queued_after:?}");
    let subs: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("slurm/submissions.json")).unwrap()).unwrap();
    assert_eq!(subs["submissions"].as_array().unwrap().len(), 1, "one submission recorded");
    // `kappa slurm cancel` empties the queue and keeps what was done; a third submission
    // (the only way to run the rest) then completes the sweep.
    let cancelled = stdout(&cluster.kappa(&["slurm", "cancel", store]));
    assert!(cancelled.contains("cancelled Slurm job(s)"), "{cancelled}");
    cluster.wait_queue_empty(Duration::from_secs(120));
    let status = stdout(&cluster.kappa(&["slurm", "status", store]));
    assert!(!status.contains(" queued ") && !status.contains(" running "), "{status}");
    let third = stdout(&cluster.kappa(&["slurm", "submit", sweep.to_str().unwrap(), "--results", store]));
    assert!(third.contains("submitted"), "{third}");
    cluster.wait_queue_empty(Duration::from_secs(300));
    assert_eq!(&results(&sweep, dir.path()), want);
    for kind in ["tasks", "packings"] {
        for e in std::fs::read_dir(dir.path().join(kind)).unwrap().flatten() {
            let log = std::fs::read_to_string(e.path().join("log.txt")).unwrap();
            let runs = log.matches("finished:").count() + log.matches("packing started").count();
            assert_eq!(runs, 1, "{kind} {:?} ran once:\n{log}", e.file_name());
        }
    }
}
