//! Submitting: the scripts, the manifest and the `sbatch` calls, under the submission lock.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::path::{Path, PathBuf};

use kappa_runner::run::{self};
use kappa_runner::store::{Store, now_unix};
use kappa_sweep::expand::{TaskGraph, expand};
use kappa_sweep::validate::LoadedSweep;

use crate::error::{SlurmError, io, write_atomic};
use crate::manifest::{
    ArrayKind, Dependency, Manifest, PlannedArray, SLURM_FORMAT_VERSION, Submission, SubmittedArray, Upstream, read_submissions, slurm_dir, write_submissions,
};
use crate::plan::{finished, index_list, plan_arrays};
use crate::queue::{live_jobs, run_command, squeue};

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
    run::store_sweep_copy(loaded, graph, store)?;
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
