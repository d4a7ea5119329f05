//! `kappa slurm`: submit a sweep as job arrays, the array-element worker, status, cancel.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use kappa_runner::run::RunEvent;
use kappa_slurm::{self as slurm, ElementOutcome, JobView, SubmitOptions};

use crate::exit::{Fail, Failure, failure};
use crate::output;
use crate::sweep::{load, results_dir, sweeps_at};

/// Exit code of a worker stopped at a checkpoint by SIGTERM (sysexits' EX_TEMPFAIL: retry).
const EXIT_INTERRUPTED: i32 = 75;

/// Run a sweep on a Slurm cluster with job arrays.
///
/// The results directory must be on a filesystem shared by the login and compute nodes,
/// with POSIX advisory locks across nodes and atomic rename within a directory.
#[derive(clap::Args, Debug)]
pub struct SlurmArgs {
    #[command(subcommand)]
    pub command: SlurmCommand,
}

/// The `kappa slurm` commands.
#[derive(clap::Subcommand, Debug)]
pub enum SlurmCommand {
    Submit(SubmitArgs),
    Worker(WorkerArgs),
    Status(SlurmStatusArgs),
    Cancel(CancelArgs),
}

/// Submit the jobs not done: a job array of packings, one array of tasks per point (element i
/// starts when the packing of element i is done: `aftercorr`), then the summary and report.
///
/// Idempotent: a job queued or running in Slurm is never submitted again.
#[derive(clap::Args, Debug)]
pub struct SubmitArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
    /// Results directory, shared with the compute nodes (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Slurm partition (default: the cluster's default).
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit of each array element (`MM`, `HH:MM:SS`, `D-HH:MM`); size it from `kappa plan`.
    #[arg(long)]
    pub time: Option<String>,
    /// CPUs per element (default: the sweep's `execution.threads_per_task`).
    #[arg(long)]
    pub cpus_per_task: Option<u32>,
    /// Elements of one array running at once (`%M`; each array, packings and each point's
    /// tasks, has its own limit).
    #[arg(long)]
    pub max_running: Option<u32>,
    /// Seconds before the time limit at which a worker gets SIGTERM and checkpoints.
    #[arg(long, default_value_t = 120)]
    pub signal_before: u32,
    /// A further `#SBATCH` option, verbatim (repeatable): `--sbatch-arg=--account=proj`.
    #[arg(long = "sbatch-arg", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// The kappa binary the jobs run (default: this one; it must exist on the compute nodes).
    #[arg(long)]
    pub kappa: Option<PathBuf>,
    /// Print the scripts and the sbatch commands; submit nothing, write no script.
    #[arg(long)]
    pub dry_run: bool,
}

/// The entry point of one array element (run by the generated scripts): claims its job,
/// runs or resumes it, writes the result. SIGTERM: stop at the next checkpoint and exit 75.
///
/// Exit codes: 0 done, 4 the job failed, 75 interrupted at a checkpoint (resubmit to resume).
#[derive(clap::Args, Debug)]
pub struct WorkerArgs {
    /// The submission's manifest.json.
    #[arg(long)]
    pub manifest: PathBuf,
    /// The array's name in the manifest (`packings`, `tasks-000`, `summary`).
    #[arg(long)]
    pub array: String,
    /// The element (default: $SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    pub index: Option<u32>,
    /// Results directory (default: the manifest's).
    #[arg(long)]
    pub results: Option<PathBuf>,
}

/// Status of a sweep on Slurm: the store's index merged with squeue and sacct (when the
/// cluster keeps accounting): pending, queued, running, done, failed, interrupted, stale.
#[derive(clap::Args, Debug)]
pub struct SlurmStatusArgs {
    /// A sweep file, or a results directory (its sweeps/*.toml).
    pub target: PathBuf,
    /// Results directory, when TARGET is a sweep file stored elsewhere.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// One line per job (default: only the jobs not done).
    #[arg(long)]
    pub verbose: bool,
}

/// Cancel the recorded Slurm jobs of a sweep: queued elements are removed, running ones
/// stop at their next checkpoint. Results and checkpoints are kept.
#[derive(clap::Args, Debug)]
pub struct CancelArgs {
    /// A sweep file, or a results directory.
    pub target: PathBuf,
    /// Results directory, when TARGET is a sweep file stored elsewhere.
    #[arg(long)]
    pub results: Option<PathBuf>,
}

/// `kappa slurm ...`.
pub fn run(args: &SlurmArgs) -> anyhow::Result<()> {
    match &args.command {
        SlurmCommand::Submit(a) => submit(a),
        SlurmCommand::Worker(a) => worker(a),
        SlurmCommand::Status(a) => status(a),
        SlurmCommand::Cancel(a) => cancel(a),
    }
}

fn slurm_failure(e: slurm::SlurmError, what: &str) -> anyhow::Error {
    let class = match &e {
        slurm::SlurmError::Command { .. } => Failure::Tool,
        slurm::SlurmError::Io { .. } => Failure::Output,
        slurm::SlurmError::NoArrayIndex(_) => Failure::Usage,
        _ => Failure::Input,
    };
    match Err::<(), _>(e).fail(class, what) {
        Err(e) => e,
        Ok(()) => failure(class, what),
    }
}

/// `kappa slurm submit`.
pub fn submit(args: &SubmitArgs) -> anyhow::Result<()> {
    let loaded = load(&args.sweep)?;
    if args.max_running == Some(0) {
        return Err(failure(Failure::Usage, "--max-running must be at least 1"));
    }
    if args.cpus_per_task == Some(0) {
        return Err(failure(Failure::Usage, "--cpus-per-task must be at least 1"));
    }
    let results = results_dir(&loaded, &args.results);
    let kappa = match &args.kappa {
        Some(k) => k.clone(),
        None => std::env::current_exe().fail(Failure::Usage, "cannot find this kappa binary; pass --kappa")?,
    };
    let opts = SubmitOptions {
        results: results.clone(),
        partition: args.partition.clone(),
        time: args.time.clone(),
        cpus_per_task: args.cpus_per_task.unwrap_or(loaded.file.execution.threads_per_task.max(1)),
        max_running: args.max_running,
        signal_before_s: args.signal_before,
        sbatch_args: args.sbatch_args.clone(),
        kappa,
        dry_run: args.dry_run,
    };
    let report = slurm::submit(&loaded, &opts).map_err(|e| slurm_failure(e, "submitting to Slurm"))?;
    let mut out = String::new();
    if args.dry_run {
        for (path, text, cmd) in &report.scripts {
            out.push_str(&format!("# ---- {} ----\n{text}# submit with: {cmd}\n\n", path.display()));
        }
    }
    if report.arrays.is_empty() {
        out.push_str(&format!(
            "{}: nothing to submit ({} job(s) finished, {} queued or running in Slurm)\n",
            loaded.name(),
            report.finished,
            report.already_queued
        ));
        return output::print(&out);
    }
    for (a, job) in &report.arrays {
        let what = match a.kind {
            slurm::ArrayKind::Summary => "summary and report".to_owned(),
            _ => format!("{} element(s)", a.elements.len()),
        };
        out.push_str(&format!("{:<10} {:<12} {what}\n", a.name, job.clone().unwrap_or_else(|| "(dry run)".into())));
    }
    out.push_str(&format!(
        "{}: {} array(s) {}; {} job(s) finished, {} already queued or running{}\n",
        loaded.name(),
        report.arrays.len(),
        if args.dry_run { "would be submitted" } else { "submitted" },
        report.finished,
        report.already_queued,
        report
            .dir
            .as_ref()
            .map(|d| format!("; scripts and logs in {}", d.display()))
            .unwrap_or_default()
    ));
    output::print(&out)
}

/// `kappa slurm worker`.
pub fn worker(args: &WorkerArgs) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let count = AtomicUsize::new(0);
    // SIGTERM (time limit, scancel, preemption) and SIGINT: stop at the next checkpoint;
    // a second one exits at once (still resumable from the last checkpoint).
    let _ = ctrlc::set_handler(move || {
        if count.fetch_add(1, Ordering::SeqCst) == 0 {
            flag.store(true, Ordering::SeqCst);
            eprintln!("kappa worker: signal received: stopping at the next checkpoint");
        } else {
            std::process::exit(EXIT_INTERRUPTED);
        }
    });
    let on_event = |e: RunEvent| match e {
        RunEvent::Started { kind, id, label } => eprintln!("started {kind:?} {id} ({label})"),
        RunEvent::Finished { kind, id, status, message, .. } => eprintln!("finished {kind:?} {id}: {status:?} {}", message.unwrap_or_default()),
        RunEvent::Waiting { id, holder } => eprintln!("waiting: {id} is held by {holder}"),
        _ => {}
    };
    let outcome = slurm::run_element(&args.manifest, &args.array, args.index, args.results.as_deref(), stop, &on_event)
        .map_err(|e| slurm_failure(e, "running the array element"))?;
    match outcome {
        ElementOutcome::Done => Ok(()),
        ElementOutcome::Failed(m) => Err(failure(Failure::Compute, format!("the job failed: {m}"))),
        ElementOutcome::Interrupted => {
            eprintln!("interrupted at a checkpoint: resubmit (`kappa slurm submit`) to resume");
            std::process::exit(EXIT_INTERRUPTED);
        }
    }
}

/// `kappa slurm status`.
pub fn status(args: &SlurmStatusArgs) -> anyhow::Result<()> {
    let (sweeps, dir) = sweeps_at(&args.target, &args.results)?;
    let mut out = String::new();
    let mut accounting = true;
    let mut arrays_seen = false;
    for loaded in &sweeps {
        let slurm::SweepStatus {
            jobs: lines,
            accounting: acct,
            arrays,
        } = slurm::status(loaded, &dir).map_err(|e| slurm_failure(e, "reading the status"))?;
        accounting &= acct;
        let mut counts: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
        let mut text = String::new();
        for l in &lines {
            *counts.entry(l.view.name()).or_default() += 1;
            if !args.verbose && l.view == JobView::Done {
                continue;
            }
            let detail = match &l.view {
                JobView::Queued(r) => r.clone(),
                JobView::Failed(e) => format!("error: {e}"),
                JobView::Stale(Some(e)) => e.clone(),
                _ => String::new(),
            };
            text.push_str(&format!(
                "  {:<7} {}  {:<28} {:<11} {:<10} {detail}\n",
                format!("{:?}", l.kind).to_lowercase(),
                &l.id[..12.min(l.id.len())],
                l.label,
                l.view.name(),
                l.slurm.clone().unwrap_or_else(|| "-".into())
            ));
        }
        let summary = counts.iter().map(|(k, v)| format!("{v} {k}")).collect::<Vec<_>>().join(", ");
        out.push_str(&format!("{} ({}): {} jobs: {summary}\n{text}", loaded.name(), dir.display(), lines.len()));
        if !arrays_seen && !arrays.is_empty() {
            arrays_seen = true;
            let jobs: Vec<String> = arrays
                .iter()
                .map(|(a, st)| match (a.kind, st) {
                    (slurm::ArrayKind::Summary, Some(s)) => format!("{} {} ({s})", a.name, a.slurm_job),
                    _ => format!("{} {}", a.name, a.slurm_job),
                })
                .collect();
            out.push_str(&format!("  slurm jobs: {}\n", jobs.join(", ")));
        }
    }
    if !accounting {
        out.push_str("  (no Slurm accounting here: ended jobs are known from the store only)\n");
    }
    output::print(&out)
}

/// `kappa slurm cancel`.
pub fn cancel(args: &CancelArgs) -> anyhow::Result<()> {
    let (_, dir) = sweeps_at(&args.target, &args.results)?;
    let jobs = slurm::cancel(&dir).map_err(|e| slurm_failure(e, "cancelling"))?;
    if jobs.is_empty() {
        return output::print_line(&format!("{}: no queued or running Slurm jobs", dir.display()));
    }
    output::print_line(&format!(
        "{}: cancelled Slurm job(s) {}; running elements stop at their next checkpoint; results and checkpoints are kept",
        dir.display(),
        jobs.join(", ")
    ))
}
