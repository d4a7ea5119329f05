//! Running a sweep on a Slurm cluster with job arrays, sharing the store of [`crate::run`].
//!
//! A submission is one job array for the packings, one job array per point of the sweep for
//! the protocol tasks, and one job for the summary and the report. A task array is indexed like
//! the array that prepares its packings (element `i` of every task array runs the task of the
//! packing at element `i`), so `--dependency=aftercorr` starts each task as soon as its own
//! seed's packing is done. The manifest (array, index -> content id) is written atomically
//! before anything is submitted; the Slurm job ids are recorded in
//! `RESULTS/slurm/submissions.json`. Each array element is a [`run_element`] call, which claims
//! its job in the store exactly as the local runner does, so Slurm workers and `kappa run`
//! can share one results directory.
//!
//! Nothing here decides completion: a job is done when its file is in the store. Slurm's view
//! (`squeue`, `sacct`) only says what is queued or running, and so what must not be submitted
//! again.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::OpenOptions;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use kappa_protocol::Outcome;
use serde::{Deserialize, Serialize};

use crate::expand::{TaskGraph, expand};
use crate::run::{self, JobOutcome, Provenance, RunEvent, RunOptions, persist};
use crate::store::{JobKind, JobStatus, Store, StoreError, now_unix};
use crate::validate::LoadedSweep;

/// Format of the manifest and of `submissions.json`.
pub const SLURM_FORMAT_VERSION: u32 = 1;

/// Errors of the Slurm layer.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// The store.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The sweep file.
    #[error(transparent)]
    Sweep(#[from] crate::error::SweepErrors),
    /// A file operation failed.
    #[error("{op} {path}: {source}")]
    Io {
        /// What was being done.
        op: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A manifest or record that does not parse, or is of a newer format.
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The manifest has no such array or element.
    #[error("{manifest}: no element {index:?} in array `{array}` (arrays: {known})")]
    NoElement {
        /// The manifest.
        manifest: PathBuf,
        /// The array asked for.
        array: String,
        /// The index asked for.
        index: Option<u32>,
        /// The arrays it has.
        known: String,
    },
    /// A manifest entry whose id the sweep does not produce (the sweep copy was edited).
    #[error("{manifest}: job {id} is not in the sweep {sweep}")]
    NotInSweep {
        /// The manifest.
        manifest: PathBuf,
        /// The content id.
        id: String,
        /// The sweep file.
        sweep: PathBuf,
    },
    /// No array index given and `SLURM_ARRAY_TASK_ID` unset or not a number.
    #[error("no array index: pass --index or run inside a Slurm job array (SLURM_ARRAY_TASK_ID is {0:?})")]
    NoArrayIndex(Option<String>),
    /// A value that cannot be written into a batch script safely (a control character:
    /// a newline would end the `#SBATCH` block and start a shell command).
    #[error("{what} {value:?} cannot go into a Slurm script: it holds a control character (a newline, a tab, ...); {fix}")]
    Unscriptable {
        /// What the value is (`the results directory`, `--sbatch-arg`).
        what: &'static str,
        /// The value.
        value: String,
        /// What to do instead.
        fix: &'static str,
    },
    /// A Slurm command could not be run or failed.
    #[error("`{command}` failed: {message}")]
    Command {
        /// The command line.
        command: String,
        /// Its error output, or why it did not start.
        message: String,
    },
}

fn io<'a>(op: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> SlurmError + 'a {
    move |source| SlurmError::Io {
        op,
        path: path.to_owned(),
        source,
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SlurmError> {
    kappa_store::write_atomic(path, bytes).map_err(|e| SlurmError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// What an array runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArrayKind {
    /// Packings and their moduli, one per element.
    Packings,
    /// Protocol tasks, one per element.
    Tasks,
    /// The summary (`summary.h5`) and the report: a single job, not an array.
    Summary,
}

/// What an array waits for before it starts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dependency {
    /// Nothing.
    None,
    /// Element `i` waits for element `i` of another array (`aftercorr`).
    Corresponding(Upstream),
    /// Waits until every listed array has ended, however (`afterany`).
    AllEnded(Vec<Upstream>),
}

/// An array this submission depends on.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Upstream {
    /// An array of this submission, by name.
    New(String),
    /// A job of an earlier submission still queued or running, by Slurm job id.
    Queued(String),
}

/// One array of a submission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedArray {
    /// Name (`packings`, `tasks-000`, ..., `summary`); also the script's file stem.
    pub name: String,
    /// What it runs.
    pub kind: ArrayKind,
    /// Array index -> content id (empty for the summary job).
    pub elements: BTreeMap<u32, String>,
    /// What it waits for.
    pub dependency: Dependency,
}

/// `manifest.json` of a submission: what each array element runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`SLURM_FORMAT_VERSION`].
    pub format: u32,
    /// The submission's number in the store.
    pub submission: u32,
    /// The copy of the sweep file the workers read (editing the original changes nothing).
    pub sweep: PathBuf,
    /// The results directory (absolute).
    pub results: PathBuf,
    /// The arrays, in submission order.
    pub arrays: Vec<PlannedArray>,
}

/// One submitted array, as recorded in `submissions.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmittedArray {
    /// Its name in the manifest.
    pub name: String,
    /// What it runs.
    pub kind: ArrayKind,
    /// The Slurm job id (of the whole array).
    pub slurm_job: String,
    /// Array index -> content id.
    pub elements: BTreeMap<u32, String>,
}

/// One `kappa slurm submit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// 1, 2, ... in the order of submission.
    pub number: u32,
    /// Its directory (manifest, scripts, logs).
    pub dir: PathBuf,
    /// When [Unix seconds].
    pub submitted_unix: f64,
    /// What was submitted (arrays whose `sbatch` succeeded).
    pub arrays: Vec<SubmittedArray>,
}

/// `RESULTS/slurm/submissions.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Submissions {
    /// [`SLURM_FORMAT_VERSION`].
    pub format: u32,
    /// Every submission, oldest first.
    pub submissions: Vec<Submission>,
}

/// The Slurm directory of a store.
pub fn slurm_dir(store: &Store) -> PathBuf {
    store.root().join("slurm")
}

fn submissions_path(store: &Store) -> PathBuf {
    slurm_dir(store).join("submissions.json")
}

/// Reads `submissions.json` (empty when absent; a newer format is refused).
pub fn read_submissions(store: &Store) -> Result<Submissions, SlurmError> {
    let path = submissions_path(store);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let s: Submissions = serde_json::from_str(&text).map_err(|e| SlurmError::Corrupt {
                path: path.clone(),
                message: e.to_string(),
            })?;
            if s.format > SLURM_FORMAT_VERSION {
                return Err(SlurmError::Corrupt {
                    path,
                    message: format!("format {} is newer than this kappa's {SLURM_FORMAT_VERSION}", s.format),
                });
            }
            Ok(s)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Submissions {
            format: SLURM_FORMAT_VERSION,
            submissions: Vec::new(),
        }),
        Err(e) => Err(SlurmError::Io {
            op: "reading",
            path,
            source: e,
        }),
    }
}

fn write_submissions(store: &Store, s: &Submissions) -> Result<(), SlurmError> {
    write_atomic(&submissions_path(store), serde_json::to_string_pretty(s).expect("serializable").as_bytes())
}

/// Reads a manifest.
pub fn read_manifest(path: &Path) -> Result<Manifest, SlurmError> {
    let text = std::fs::read_to_string(path).map_err(io("reading", path))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| SlurmError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    if m.format > SLURM_FORMAT_VERSION {
        return Err(SlurmError::Corrupt {
            path: path.to_owned(),
            message: format!("format {} is newer than this kappa's {SLURM_FORMAT_VERSION}", m.format),
        });
    }
    Ok(m)
}

// ---------------------------------------------------------------------------------------
// Slurm's view.

/// A job state as Slurm reports it (`squeue %T`, `sacct State`), reduced to what matters here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SlurmState {
    /// Waiting (PENDING, REQUEUED, SUSPENDED, ...), with Slurm's reason.
    Queued(String),
    /// RUNNING, CONFIGURING, COMPLETING.
    Running,
    /// Ended (from `sacct`): COMPLETED, FAILED, CANCELLED, TIMEOUT, OUT_OF_MEMORY, ...; with
    /// the exit code.
    Ended {
        /// Slurm's state name.
        state: String,
        /// `exit:signal`.
        exit_code: String,
    },
}

impl SlurmState {
    /// Queued or running: Slurm still owns it, so it must not be submitted again.
    pub fn is_live(&self) -> bool {
        matches!(self, SlurmState::Queued(_) | SlurmState::Running)
    }

    fn from_squeue(state: &str, reason: &str) -> Self {
        match state {
            "RUNNING" | "CONFIGURING" | "COMPLETING" | "STAGE_OUT" | "SIGNALING" => SlurmState::Running,
            _ => SlurmState::Queued(if reason.is_empty() || reason == "None" {
                state.to_owned()
            } else {
                format!("{state} ({reason})")
            }),
        }
    }
}

impl std::fmt::Display for SlurmState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SlurmState::Queued(r) => f.write_str(r),
            SlurmState::Running => f.write_str("RUNNING"),
            SlurmState::Ended { state, exit_code } => write!(f, "{state}, exit code {exit_code}"),
        }
    }
}

/// Where a Slurm state is known: (array job id, element index; `None` for a plain job).
pub type SlurmKey = (String, Option<u32>);

fn run_command(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let command = format!("{program} {}", args.join(" "));
    let out = Command::new(program).args(args).output().map_err(|e| SlurmError::Command {
        command: command.clone(),
        message: e.to_string(),
    })?;
    if !out.status.success() {
        let mut message = String::from_utf8_lossy(&out.stderr).trim().to_owned();
        if message.is_empty() {
            message = format!("exit status {}", out.status);
        }
        return Err(SlurmError::Command { command, message });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Parses `squeue -h -r -o '%F|%K|%T|%r'` output.
pub fn parse_squeue(text: &str) -> BTreeMap<SlurmKey, SlurmState> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 3 {
            continue;
        }
        let index = f[1].parse::<u32>().ok();
        out.insert((f[0].to_owned(), index), SlurmState::from_squeue(f[2], f.get(3).copied().unwrap_or("")));
    }
    out
}

/// The current user's queued and running jobs, one entry per array element.
pub fn squeue() -> Result<BTreeMap<SlurmKey, SlurmState>, SlurmError> {
    let args: Vec<String> = ["-h", "-r", "--me", "-o", "%F|%K|%T|%r"].iter().map(|s| (*s).to_owned()).collect();
    Ok(parse_squeue(&run_command("squeue", &args)?))
}

/// Parses `sacct -n -P -X -o JobID,State,ExitCode` output.
pub fn parse_sacct(text: &str) -> BTreeMap<SlurmKey, SlurmState> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 3 {
            continue;
        }
        let (job, index) = match f[0].split_once('_') {
            Some((j, i)) => match i.parse::<u32>() {
                Ok(i) => (j.to_owned(), Some(i)),
                // `123_[0-5%2]`: the pending rest of an array; squeue reports those.
                Err(_) => continue,
            },
            None => (f[0].to_owned(), None),
        };
        // "CANCELLED by 0" -> "CANCELLED".
        let state = f[1].split_whitespace().next().unwrap_or("").to_owned();
        let st = match state.as_str() {
            "PENDING" | "REQUEUED" | "SUSPENDED" => SlurmState::Queued(state.clone()),
            "RUNNING" | "COMPLETING" => SlurmState::Running,
            _ => SlurmState::Ended {
                state,
                exit_code: f[2].to_owned(),
            },
        };
        out.insert((job, index), st);
    }
    out
}

/// The accounting view of some jobs; `None` when the cluster keeps no accounting.
pub fn sacct(jobs: &[String]) -> Option<BTreeMap<SlurmKey, SlurmState>> {
    if jobs.is_empty() {
        return Some(BTreeMap::new());
    }
    let args = vec![
        "-n".into(),
        "-P".into(),
        "-X".into(),
        "-o".into(),
        "JobID,State,ExitCode".into(),
        "-j".into(),
        jobs.join(","),
    ];
    run_command("sacct", &args).ok().map(|t| parse_sacct(&t))
}

/// Which store jobs Slurm still owns: content id -> (array job id, index), for every recorded
/// element that `squeue` lists as queued or running (the newest submission wins).
pub fn live_jobs(subs: &Submissions, queue: &BTreeMap<SlurmKey, SlurmState>) -> BTreeMap<String, (String, u32)> {
    let mut out = BTreeMap::new();
    for sub in &subs.submissions {
        for a in &sub.arrays {
            for (i, id) in &a.elements {
                if queue.get(&(a.slurm_job.clone(), Some(*i))).is_some_and(SlurmState::is_live) {
                    out.insert(id.clone(), (a.slurm_job.clone(), *i));
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Planning a submission.

/// What the store says is finished.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Finished {
    /// Packings whose file exists.
    pub packings: BTreeSet<String>,
    /// Tasks whose result exists (completed or failed).
    pub tasks: BTreeSet<String>,
}

/// Reads which jobs of the graph are finished.
pub fn finished(graph: &TaskGraph, store: &Store) -> Finished {
    let mut f = Finished::default();
    for p in &graph.packings {
        if persist::packing_path(store, &p.id).exists() {
            f.packings.insert(p.id.clone());
        }
    }
    for t in &graph.tasks {
        if persist::result_path(store, &t.id).exists() {
            f.tasks.insert(t.id.clone());
        }
    }
    f
}

/// The arrays to submit for what is neither finished nor owned by Slurm (`live`, from
/// [`live_jobs`]). Empty when there is nothing to do. Pure: unit-tested below.
pub fn plan_arrays(graph: &TaskGraph, finished: &Finished, live: &BTreeMap<String, (String, u32)>) -> Vec<PlannedArray> {
    let mut arrays = Vec::new();
    let mut packings = BTreeMap::new();
    for (i, p) in graph.packings.iter().enumerate() {
        if !finished.packings.contains(&p.id) && !live.contains_key(&p.id) {
            packings.insert(i as u32, p.id.clone());
        }
    }
    let packing_index: BTreeMap<&str, u32> = graph.packings.iter().enumerate().map(|(i, p)| (p.id.as_str(), i as u32)).collect();
    let point_of: BTreeMap<&str, usize> = graph
        .aggregates
        .iter()
        .enumerate()
        .flat_map(|(k, a)| a.members.iter().map(move |m| (m.as_str(), k)))
        .collect();
    // (point, upstream) -> groups; an index already used in a group opens the next one.
    type Elements = BTreeMap<u32, String>;
    let mut groups: BTreeMap<(usize, Option<Upstream>), Vec<Elements>> = BTreeMap::new();
    for t in &graph.tasks {
        if finished.tasks.contains(&t.id) || live.contains_key(&t.id) {
            continue;
        }
        let (upstream, index) = if let Some((job, i)) = live.get(&t.packing_id) {
            (Some(Upstream::Queued(job.clone())), *i)
        } else {
            let i = packing_index.get(t.packing_id.as_str()).copied().unwrap_or(0);
            if packings.contains_key(&i) {
                (Some(Upstream::New("packings".into())), i)
            } else {
                (None, i)
            }
        };
        let point = point_of.get(t.id.as_str()).copied().unwrap_or(usize::MAX);
        let list = groups.entry((point, upstream)).or_default();
        match list.iter_mut().find(|g| !g.contains_key(&index)) {
            Some(g) => {
                g.insert(index, t.id.clone());
            }
            None => list.push(BTreeMap::from([(index, t.id.clone())])),
        }
    }
    if !packings.is_empty() {
        arrays.push(PlannedArray {
            name: "packings".into(),
            kind: ArrayKind::Packings,
            elements: packings,
            dependency: Dependency::None,
        });
    }
    let mut n = 0;
    for ((_, upstream), list) in groups {
        for elements in list {
            let dependency = match &upstream {
                Some(u) => Dependency::Corresponding(u.clone()),
                None => Dependency::None,
            };
            arrays.push(PlannedArray {
                name: format!("tasks-{n:03}"),
                kind: ArrayKind::Tasks,
                elements,
                dependency,
            });
            n += 1;
        }
    }
    if arrays.is_empty() {
        return arrays;
    }
    let mut after: Vec<Upstream> = arrays.iter().map(|a| Upstream::New(a.name.clone())).collect();
    let queued: BTreeSet<&String> = live.values().map(|(j, _)| j).collect();
    after.extend(queued.into_iter().map(|j| Upstream::Queued(j.clone())));
    arrays.push(PlannedArray {
        name: "summary".into(),
        kind: ArrayKind::Summary,
        elements: BTreeMap::new(),
        dependency: Dependency::AllEnded(after),
    });
    arrays
}

/// `0-3,5,7-9`: Slurm's array index list.
pub fn index_list(indices: impl IntoIterator<Item = u32>) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut run: Option<(u32, u32)> = None;
    for i in indices {
        run = match run {
            Some((a, b)) if i == b + 1 => Some((a, i)),
            Some((a, b)) => {
                parts.push(if a == b { a.to_string() } else { format!("{a}-{b}") });
                Some((i, i))
            }
            None => Some((i, i)),
        };
    }
    if let Some((a, b)) = run {
        parts.push(if a == b { a.to_string() } else { format!("{a}-{b}") });
    }
    parts.join(",")
}

/// How to submit: every value explicit (the CLI resolves the defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct SubmitOptions {
    /// The results directory.
    pub results: PathBuf,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` of each array element (Slurm's formats: `MM`, `HH:MM:SS`, `D-HH`).
    pub time: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: u32,
    /// `%M`: elements of one array running at once.
    pub max_running: Option<u32>,
    /// Seconds before the time limit at which the worker gets SIGTERM (`--signal=B:TERM@s`).
    pub signal_before_s: u32,
    /// Further `#SBATCH` options, verbatim (`--account=x`).
    pub sbatch_args: Vec<String>,
    /// The kappa binary the scripts run (it must exist at this path on the compute nodes).
    pub kappa: PathBuf,
    /// Print the scripts; submit nothing, write no script, manifest or record.
    pub dry_run: bool,
}

/// What a submission did (or would do).
#[derive(Debug, Clone, PartialEq)]
pub struct SubmitReport {
    /// The arrays, with their Slurm job ids (`None` in a dry run).
    pub arrays: Vec<(PlannedArray, Option<String>)>,
    /// The scripts: (path, text, the `sbatch` command line).
    pub scripts: Vec<(PathBuf, String, String)>,
    /// Jobs skipped because Slurm already owns them.
    pub already_queued: usize,
    /// Jobs finished already.
    pub finished: usize,
    /// The submission's directory (`None` when nothing was submitted).
    pub dir: Option<PathBuf>,
}

/// `s` as one word for a POSIX shell: as it is when it holds only characters no shell reads
/// specially, else in single quotes (each `'` written `'\\''`).
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-=:,@%+".contains(c)) {
        s.to_owned()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Refuses a value holding a control character: none may reach a script.
fn scriptable(what: &'static str, value: &str, fix: &'static str) -> Result<(), SlurmError> {
    if value.chars().any(char::is_control) {
        return Err(SlurmError::Unscriptable {
            what,
            value: value.to_owned(),
            fix,
        });
    }
    Ok(())
}

/// One `#SBATCH` argument as sbatch reads it back: in double quotes (whitespace kept), with
/// `\`, `"`, `'` and `#` escaped by a backslash (sbatch's parser reads `#` as a comment and
/// newer versions `'` as a quote). The caller has refused control characters.
fn sbatch_arg(arg: &str) -> String {
    let mut out = String::with_capacity(arg.len() + 2);
    out.push('"');
    for c in arg.chars() {
        if matches!(c, '\\' | '"' | '\'' | '#') {
            out.push('\\');
        }
        out.push(c);
    }
    out.push('"');
    out
}

/// A path for `--output`, whose `%` are Slurm's filename patterns: a literal one is `%%`.
fn slurm_filename(path: &Path) -> String {
    path.display().to_string().replace('%', "%%")
}

fn upstream_id(u: &Upstream, submitted: &BTreeMap<String, String>) -> String {
    match u {
        Upstream::New(name) => submitted
            .get(name)
            .cloned()
            .unwrap_or_else(|| format!("${{{}}}", name.replace('-', "_").to_uppercase())),
        Upstream::Queued(j) => j.clone(),
    }
}

fn dependency_arg(d: &Dependency, submitted: &BTreeMap<String, String>) -> Option<String> {
    match d {
        Dependency::None => None,
        Dependency::Corresponding(u) => Some(format!("--dependency=aftercorr:{}", upstream_id(u, submitted))),
        Dependency::AllEnded(us) if us.is_empty() => None,
        Dependency::AllEnded(us) => Some(format!(
            "--dependency=afterany:{}",
            us.iter().map(|u| upstream_id(u, submitted)).collect::<Vec<_>>().join(":")
        )),
    }
}

fn script(a: &PlannedArray, name: &str, opts: &SubmitOptions, dir: &Path, manifest: &Path, results: &Path) -> Result<String, SlurmError> {
    const PATH_FIX: &str = "use a directory whose path has none";
    scriptable("the results directory", &results.display().to_string(), PATH_FIX)?;
    scriptable("the submission directory", &dir.display().to_string(), PATH_FIX)?;
    scriptable("the kappa binary", &opts.kappa.display().to_string(), PATH_FIX)?;
    for (what, v) in [("--partition", &opts.partition), ("--time", &opts.time)] {
        if let Some(v) = v {
            scriptable(what, v, "give the value alone")?;
        }
    }
    for extra in &opts.sbatch_args {
        scriptable("--sbatch-arg", extra, "give one option per --sbatch-arg")?;
    }
    let mut s = String::from("#!/bin/bash\n");
    // The comment is a single line whatever the name holds (it is checked, but a script
    // never relies on that).
    s.push_str(&format!(
        "# kappa sweep {}: {}; generated by `kappa slurm submit`.\n",
        name.escape_debug(),
        match a.kind {
            ArrayKind::Packings => "packings and moduli, one per element",
            ArrayKind::Tasks => "protocol tasks, one per element; element i runs on the packing of element i",
            ArrayKind::Summary => "the summary and the report",
        }
    ));
    let mut directive = |arg: String| s.push_str(&format!("#SBATCH {}\n", sbatch_arg(&arg)));
    directive(format!("--job-name=kappa-{}-{}", name.escape_debug(), a.name));
    if a.kind != ArrayKind::Summary {
        let throttle = opts.max_running.map(|m| format!("%{m}")).unwrap_or_default();
        directive(format!("--array={}{throttle}", index_list(a.elements.keys().copied())));
        directive(format!("--output={}/{}-%A_%a.out", slurm_filename(&dir.join("logs")), a.name));
        directive(format!("--cpus-per-task={}", opts.cpus_per_task.max(1)));
    } else {
        directive(format!("--output={}/summary-%j.out", slurm_filename(&dir.join("logs"))));
        directive("--cpus-per-task=1".into());
    }
    directive("--ntasks=1".into());
    directive(format!("--chdir={}", results.display()));
    if let Some(p) = &opts.partition {
        directive(format!("--partition={p}"));
    }
    if let Some(t) = &opts.time {
        directive(format!("--time={t}"));
    }
    // SIGTERM to the worker (the shell execs it) before the time limit: it checkpoints.
    directive(format!("--signal=B:TERM@{}", opts.signal_before_s));
    for extra in &opts.sbatch_args {
        directive(extra.clone());
    }
    let kappa = sh_quote(&opts.kappa.display().to_string());
    let manifest = sh_quote(&manifest.display().to_string());
    match a.kind {
        ArrayKind::Summary => {
            s.push_str("set -e\n");
            s.push_str(&format!("{kappa} slurm worker --manifest {manifest} --array summary\n"));
            s.push_str(&format!("exec {kappa} report {}\n", sh_quote(&results.display().to_string())));
        }
        _ => s.push_str(&format!("exec {kappa} slurm worker --manifest {manifest} --array {}\n", sh_quote(&a.name))),
    }
    Ok(s)
}

fn index_entries(loaded: &LoadedSweep, graph: &TaskGraph, store: &Store) -> Result<(), SlurmError> {
    run::store_sweep_copy(loaded, store)?;
    run::register_jobs(graph, store)?;
    Ok(())
}

/// Submits what is neither finished nor queued: writes the scripts and the manifest, then
/// `sbatch`es the arrays in order, recording each job id as soon as it is known. Holds
/// `RESULTS/slurm/submit.lock` throughout, so two submissions never race.
pub fn submit(loaded: &LoadedSweep, opts: &SubmitOptions) -> Result<SubmitReport, SlurmError> {
    let graph = expand(loaded)?;
    let results = std::path::absolute(&opts.results).map_err(io("resolving", &opts.results))?;
    let store = Store::open(&results)?;
    let sdir = slurm_dir(&store);
    let lock = if opts.dry_run {
        None
    } else {
        std::fs::create_dir_all(&sdir).map_err(io("creating", &sdir))?;
        let lock_path = sdir.join("submit.lock");
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io("opening", &lock_path))?;
        lock.lock().map_err(io("locking", &lock_path))?;
        Some(lock)
    };
    let mut subs = read_submissions(&store)?;
    let queue = if subs.submissions.is_empty() && opts.dry_run {
        BTreeMap::new()
    } else {
        squeue()?
    };
    let live = live_jobs(&subs, &queue);
    let fin = finished(&graph, &store);
    let arrays = plan_arrays(&graph, &fin, &live);
    let already_queued = graph
        .packings
        .iter()
        .map(|p| &p.id)
        .chain(graph.tasks.iter().map(|t| &t.id))
        .filter(|id| live.contains_key(*id))
        .count();
    let finished_count = fin.packings.len() + fin.tasks.len();
    let mut report = SubmitReport {
        arrays: Vec::new(),
        scripts: Vec::new(),
        already_queued,
        finished: finished_count,
        dir: None,
    };
    if arrays.is_empty() {
        return Ok(report);
    }
    let number = subs.submissions.iter().map(|s| s.number).max().unwrap_or(0) + 1;
    let dir = sdir.join("submissions").join(format!("{number:04}"));
    let manifest_path = dir.join("manifest.json");
    let sweep_copy = dir.join("sweep.toml");
    let name = loaded.name();
    let scripts: Vec<(PathBuf, String)> = arrays
        .iter()
        .map(|a| Ok((dir.join(format!("{}.sbatch", a.name)), script(a, &name, opts, &dir, &manifest_path, &results)?)))
        .collect::<Result<_, SlurmError>>()?;
    if opts.dry_run {
        let none = BTreeMap::new();
        for (a, (path, text)) in arrays.iter().zip(scripts) {
            let cmd = sbatch_line(a, &path, &none);
            report.scripts.push((path, text, cmd));
            report.arrays.push((a.clone(), None));
        }
        return Ok(report);
    }
    std::fs::create_dir_all(dir.join("logs")).map_err(io("creating", &dir))?;
    write_atomic(&sweep_copy, loaded.text.as_bytes())?;
    let manifest = Manifest {
        format: SLURM_FORMAT_VERSION,
        submission: number,
        sweep: sweep_copy,
        results: results.clone(),
        arrays: arrays.clone(),
    };
    // The manifest is in place before any element can start.
    write_atomic(&manifest_path, serde_json::to_string_pretty(&manifest).expect("serializable").as_bytes())?;
    for (path, text) in &scripts {
        write_atomic(path, text.as_bytes())?;
    }
    index_entries(loaded, &graph, &store)?;
    subs.format = SLURM_FORMAT_VERSION;
    subs.submissions.push(Submission {
        number,
        dir: dir.clone(),
        submitted_unix: now_unix(),
        arrays: Vec::new(),
    });
    write_submissions(&store, &subs)?;
    report.dir = Some(dir.clone());
    let mut submitted: BTreeMap<String, String> = BTreeMap::new();
    for (a, (path, text)) in arrays.iter().zip(scripts) {
        let cmd = sbatch_line(a, &path, &submitted);
        let mut args = vec!["--parsable".to_owned()];
        if let Some(d) = dependency_arg(&a.dependency, &submitted) {
            args.push(d);
        }
        args.push(path.display().to_string());
        let out = run_command("sbatch", &args)?;
        let job = out.trim().split(';').next().unwrap_or("").trim().to_owned();
        if job.is_empty() || !job.chars().all(|c| c.is_ascii_digit()) {
            return Err(SlurmError::Command {
                command: cmd,
                message: format!("unexpected output {out:?}"),
            });
        }
        submitted.insert(a.name.clone(), job.clone());
        if let Some(last) = subs.submissions.last_mut() {
            last.arrays.push(SubmittedArray {
                name: a.name.clone(),
                kind: a.kind,
                slurm_job: job.clone(),
                elements: a.elements.clone(),
            });
        }
        write_submissions(&store, &subs)?;
        report.scripts.push((path, text, cmd));
        report.arrays.push((a.clone(), Some(job)));
    }
    drop(lock);
    Ok(report)
}

fn sbatch_line(a: &PlannedArray, path: &Path, submitted: &BTreeMap<String, String>) -> String {
    let mut s = String::from("sbatch --parsable");
    if let Some(d) = dependency_arg(&a.dependency, submitted) {
        s.push(' ');
        s.push_str(&d);
    }
    s.push(' ');
    s.push_str(&sh_quote(&path.display().to_string()));
    s
}

// ---------------------------------------------------------------------------------------
// The worker.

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
    let loaded = crate::validate::load(&manifest.sweep)?;
    let graph = expand(&loaded)?;
    let results = results.map(Path::to_owned).unwrap_or_else(|| manifest.results.clone());
    let store = Store::open(&results)?;
    let provenance = Provenance {
        kappa_version: format!("kappa {}", env!("CARGO_PKG_VERSION")),
        git_commit: run::git_commit(),
        host: crate::store::host_name(),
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
            ArrayKind::Packings => run::run_packing(&ctx, graph.packings.iter().find(|p| &p.id == id).ok_or_else(not_in_sweep)?),
            _ => run::run_task(&ctx, graph.tasks.iter().find(|t| &t.id == id).ok_or_else(not_in_sweep)?),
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

// ---------------------------------------------------------------------------------------
// Status.

/// A job's state, merged from the store and Slurm.
#[derive(Debug, Clone, PartialEq)]
pub enum JobView {
    /// Not finished, not queued, not running.
    Pending,
    /// Waiting in Slurm's queue; Slurm's state and reason.
    Queued(String),
    /// Running (claimed in the store, or running in Slurm).
    Running,
    /// Finished with a result.
    Done,
    /// Failed; the last error.
    Failed(String),
    /// Stopped at a checkpoint; a resubmission resumes it.
    Interrupted,
    /// Recorded as running, but nothing holds its claim and Slurm does not run it; what
    /// Slurm knows of its end, when accounting exists.
    Stale(Option<String>),
}

impl JobView {
    /// The state's name.
    pub fn name(&self) -> &'static str {
        match self {
            JobView::Pending => "pending",
            JobView::Queued(_) => "queued",
            JobView::Running => "running",
            JobView::Done => "done",
            JobView::Failed(_) => "failed",
            JobView::Interrupted => "interrupted",
            JobView::Stale(_) => "stale",
        }
    }
}

/// What the store knows of one job.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StoreFacts {
    /// Its file exists: `Some(None)` completed, `Some(Some(reason))` a failed result.
    pub finished: Option<Option<String>>,
    /// The index's status and last error.
    pub index: Option<(JobStatus, Option<String>)>,
    /// A live process holds its claim.
    pub claimed: bool,
}

/// The merge of the store's view and Slurm's. The store decides what is finished; Slurm
/// decides what is queued; a claim or Slurm says what runs. Pure: unit-tested below.
pub fn merge_view(store: &StoreFacts, slurm: Option<&SlurmState>) -> JobView {
    match &store.finished {
        Some(None) => return JobView::Done,
        Some(Some(reason)) => return JobView::Failed(reason.clone()),
        None => {}
    }
    if store.claimed || matches!(slurm, Some(SlurmState::Running)) {
        return JobView::Running;
    }
    if let Some(SlurmState::Queued(reason)) = slurm {
        return JobView::Queued(reason.clone());
    }
    let ended = match slurm {
        Some(SlurmState::Ended { state, exit_code }) => Some(format!("Slurm: {state}, exit code {exit_code}")),
        _ => None,
    };
    match &store.index {
        Some((JobStatus::Interrupted, _)) => JobView::Interrupted,
        Some((JobStatus::Failed, e)) => JobView::Failed(e.clone().or(ended).unwrap_or_else(|| "failed".into())),
        Some((JobStatus::Running, _)) => JobView::Stale(ended),
        _ => match slurm {
            // Ended in Slurm without a trace in the store: the worker never got going.
            Some(SlurmState::Ended { state, .. }) if state != "COMPLETED" && state != "CANCELLED" => JobView::Failed(ended.unwrap_or_default()),
            _ => JobView::Pending,
        },
    }
}

/// One line of `kappa slurm status`.
#[derive(Debug, Clone, PartialEq)]
pub struct JobLine {
    /// Packing or task.
    pub kind: JobKind,
    /// Content id.
    pub id: String,
    /// Human label.
    pub label: String,
    /// The merged state.
    pub view: JobView,
    /// The Slurm element that last held it (`123_4`).
    pub slurm: Option<String>,
}

/// The merged status of a sweep on Slurm.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepStatus {
    /// Every job of the sweep, packings first.
    pub jobs: Vec<JobLine>,
    /// Whether `sacct` answered (clusters without accounting only have the queue).
    pub accounting: bool,
    /// Every recorded array, oldest first, with the Slurm state of the summary jobs.
    pub arrays: Vec<(SubmittedArray, Option<SlurmState>)>,
}

/// The merged status of every job of a sweep.
pub fn status(loaded: &LoadedSweep, results: &Path) -> Result<SweepStatus, SlurmError> {
    let graph = expand(loaded)?;
    let store = Store::open(results)?;
    let subs = read_submissions(&store)?;
    let queue = if subs.submissions.is_empty() { BTreeMap::new() } else { squeue()? };
    let jobs: Vec<String> = subs.submissions.iter().flat_map(|s| s.arrays.iter().map(|a| a.slurm_job.clone())).collect();
    let acct = sacct(&jobs);
    let accounting = acct.is_some();
    let acct = acct.unwrap_or_default();
    // content id -> the newest element that ran it.
    let mut element: BTreeMap<String, SlurmKey> = BTreeMap::new();
    for s in &subs.submissions {
        for a in &s.arrays {
            for (i, id) in &a.elements {
                element.insert(id.clone(), (a.slurm_job.clone(), Some(*i)));
            }
        }
    }
    let index = store.index()?;
    let mut lines = Vec::new();
    let jobs_iter = graph
        .packings
        .iter()
        .map(|p| (JobKind::Packing, p.id.clone(), format!("seed {}", p.seed)))
        .chain(graph.tasks.iter().map(|t| (JobKind::Task, t.id.clone(), run::label_task(t))));
    for (kind, id, label) in jobs_iter {
        let finished = match kind {
            JobKind::Packing => persist::packing_path(&store, &id).exists().then_some(None),
            JobKind::Task => persist::load_result(&store, &id)?.map(|r| match &r.result.outcome {
                Outcome::Failed(f) => Some(index.get(&id).and_then(|e| e.error.clone()).unwrap_or_else(|| format!("{f:?}"))),
                Outcome::Completed => None,
            }),
        };
        let facts = StoreFacts {
            finished,
            index: index.get(&id).map(|e| (e.status, e.error.clone())),
            claimed: store.is_claimed(kind, &id),
        };
        let key = element.get(&id);
        let slurm = key.and_then(|k| queue.get(k).or_else(|| acct.get(k)));
        lines.push(JobLine {
            kind,
            view: merge_view(&facts, slurm),
            slurm: key.map(|(j, i)| i.map_or_else(|| j.clone(), |i| format!("{j}_{i}"))),
            id,
            label,
        });
    }
    let arrays = subs
        .submissions
        .iter()
        .flat_map(|s| s.arrays.iter())
        .map(|a| {
            let st = if a.kind == ArrayKind::Summary {
                queue
                    .get(&(a.slurm_job.clone(), None))
                    .or_else(|| acct.get(&(a.slurm_job.clone(), None)))
                    .cloned()
            } else {
                None
            };
            (a.clone(), st)
        })
        .collect();
    Ok(SweepStatus {
        jobs: lines,
        accounting,
        arrays,
    })
}

/// The recorded jobs Slurm still owns (whole arrays, by job id).
pub fn live_submitted(store: &Store) -> Result<Vec<String>, SlurmError> {
    let subs = read_submissions(store)?;
    if subs.submissions.is_empty() {
        return Ok(Vec::new());
    }
    let queue = squeue()?;
    let mut out = BTreeSet::new();
    for s in &subs.submissions {
        for a in &s.arrays {
            if queue.iter().any(|((j, _), st)| j == &a.slurm_job && st.is_live()) {
                out.insert(a.slurm_job.clone());
            }
        }
    }
    Ok(out.into_iter().collect())
}

/// Cancels every recorded job Slurm still owns: pending elements are removed, running ones
/// get SIGTERM and stop at their next checkpoint (results and checkpoints stay). Returns the
/// job ids.
pub fn cancel(results: &Path) -> Result<Vec<String>, SlurmError> {
    let store = Store::open(results)?;
    let jobs = live_submitted(&store)?;
    if jobs.is_empty() {
        return Ok(jobs);
    }
    let list = jobs.join(",");
    run_command("scancel", &["--state=PENDING".to_owned(), list.clone()])?;
    // `--full` reaches the batch shell, which is the worker (the script execs it); the worker
    // ends itself at its checkpoint, so no KillWait deadline applies.
    let _ = run_command("scancel", &["--signal=TERM".to_owned(), "--full".to_owned(), list]);
    Ok(jobs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_lists_compress_runs() {
        assert_eq!(index_list([0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
        assert_eq!(index_list([4]), "4");
        assert_eq!(index_list([]), "");
    }

    fn smoke_graph() -> TaskGraph {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../workflows/smoke.toml")).unwrap();
        expand(&crate::validate::parse(Path::new("smoke.toml"), &text).unwrap()).unwrap()
    }

    #[test]
    fn a_plan_ties_each_task_to_its_own_packing_and_skips_what_slurm_owns() {
        let g = smoke_graph();
        let plan = plan_arrays(&g, &Finished::default(), &BTreeMap::new());
        let names: Vec<&str> = plan.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, ["packings", "tasks-000", "tasks-001", "summary"]);
        for a in &plan[1..3] {
            assert_eq!(a.dependency, Dependency::Corresponding(Upstream::New("packings".into())));
            for (i, id) in &a.elements {
                let t = g.tasks.iter().find(|t| &t.id == id).unwrap();
                assert_eq!(g.packings[*i as usize].id, t.packing_id, "element i runs on the packing of element i");
            }
        }
        // Packing 1 queued in an earlier submission as element 7; packing 0 done; one task done.
        let mut fin = Finished::default();
        fin.packings.insert(g.packings[0].id.clone());
        fin.tasks.insert(g.tasks[0].id.clone());
        let live = BTreeMap::from([(g.packings[1].id.clone(), ("41".to_owned(), 7))]);
        let plan = plan_arrays(&g, &fin, &live);
        assert!(plan.iter().all(|a| a.kind != ArrayKind::Packings), "nothing left to pack");
        let tasks: Vec<&PlannedArray> = plan.iter().filter(|a| a.kind == ArrayKind::Tasks).collect();
        assert_eq!(tasks.iter().map(|a| a.elements.len()).sum::<usize>(), 3);
        for a in &tasks {
            for (i, id) in &a.elements {
                let t = g.tasks.iter().find(|t| &t.id == id).unwrap();
                if t.packing_id == g.packings[1].id {
                    assert_eq!((*i, &a.dependency), (7, &Dependency::Corresponding(Upstream::Queued("41".into()))));
                } else {
                    assert_eq!(a.dependency, Dependency::None);
                }
            }
        }
        let Some(PlannedArray {
            dependency: Dependency::AllEnded(after),
            ..
        }) = plan.last()
        else {
            panic!("summary last")
        };
        assert!(after.contains(&Upstream::Queued("41".into())));
        // Everything finished or queued: nothing at all.
        let mut all: BTreeMap<String, (String, u32)> = g.tasks.iter().enumerate().map(|(i, t)| (t.id.clone(), ("50".to_owned(), i as u32))).collect();
        all.extend(live);
        assert!(plan_arrays(&g, &fin, &all).is_empty());
    }

    #[test]
    fn squeue_and_sacct_lines_parse() {
        let q = parse_squeue("12|0|RUNNING|None\n12|1|PENDING|Dependency\n14|N/A|PENDING|Priority\nbad\n");
        assert_eq!(q[&("12".into(), Some(0))], SlurmState::Running);
        assert_eq!(q[&("12".into(), Some(1))], SlurmState::Queued("PENDING (Dependency)".into()));
        assert!(q[&("14".into(), None)].is_live());
        let a = parse_sacct("12_0|COMPLETED|0:0\n12_1|CANCELLED by 0|0:15\n12_[2-4]|PENDING|0:0\n13|TIMEOUT|0:0\n");
        assert_eq!(
            a[&("12".into(), Some(1))],
            SlurmState::Ended {
                state: "CANCELLED".into(),
                exit_code: "0:15".into()
            }
        );
        assert_eq!(a.len(), 3);
    }

    #[test]
    fn merge_prefers_the_store_for_completion_and_slurm_for_the_queue() {
        let done = StoreFacts {
            finished: Some(None),
            ..Default::default()
        };
        assert_eq!(merge_view(&done, Some(&SlurmState::Running)), JobView::Done);
        let fresh = StoreFacts::default();
        assert_eq!(merge_view(&fresh, None), JobView::Pending);
        assert_eq!(
            merge_view(&fresh, Some(&SlurmState::Queued("PENDING".into()))),
            JobView::Queued("PENDING".into())
        );
        assert_eq!(merge_view(&fresh, Some(&SlurmState::Running)), JobView::Running);
        let oom = SlurmState::Ended {
            state: "OUT_OF_MEMORY".into(),
            exit_code: "0:125".into(),
        };
        assert!(matches!(merge_view(&fresh, Some(&oom)), JobView::Failed(m) if m.contains("OUT_OF_MEMORY")));
        let running = StoreFacts {
            index: Some((JobStatus::Running, None)),
            ..Default::default()
        };
        assert!(
            matches!(merge_view(&running, Some(&SlurmState::Ended { state: "TIMEOUT".into(), exit_code: "0:0".into() })), JobView::Stale(Some(m)) if m.contains("TIMEOUT"))
        );
        assert_eq!(
            merge_view(
                &StoreFacts {
                    claimed: true,
                    ..running.clone()
                },
                None
            ),
            JobView::Running
        );
        let stopped = StoreFacts {
            index: Some((JobStatus::Interrupted, None)),
            ..Default::default()
        };
        assert_eq!(merge_view(&stopped, None), JobView::Interrupted);
        let failed = StoreFacts {
            index: Some((JobStatus::Failed, Some("NaN".into()))),
            ..Default::default()
        };
        assert_eq!(merge_view(&failed, None), JobView::Failed("NaN".into()));
    }
}
