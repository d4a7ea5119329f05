//! `kappa run`: run a sweep with progress, stop on signals, resume.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Mutex};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use kappa_runner::run::{RunEvent, RunOptions};
use kappa_runner::store::{JobKind, JobStatus};
use kappa_sweep::validate::LoadedSweep;

use crate::exit::{Fail, Failure, StopSignal, failure};
use crate::output;

use super::load::{load, results_dir};

/// Run a sweep: every job not done, in parallel, resuming whatever is there.
///
/// First Ctrl-C: running tasks stop at their next checkpoint and the run exits cleanly;
/// second Ctrl-C: exit at once (still resumable from the last checkpoints).
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
    /// Results directory (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Jobs at once (default: the file's `execution.jobs`, else one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Run failed tasks again.
    #[arg(long)]
    pub retry_failed: bool,
}

fn draw_target() -> indicatif::ProgressDrawTarget {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    }
}

/// The signal that asked the run to stop (0: none yet; else its number).
static STOPPED_BY: AtomicI32 = AtomicI32::new(0);

/// Installs the SIGINT / SIGTERM handler: the first signal sets `stop` (and is remembered for
/// the exit code), a second exits at once with 128 + its number.
fn install_stop_handler(stop: Arc<AtomicBool>) {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        for sig in signals.forever() {
            if STOPPED_BY.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst).is_ok() {
                stop.store(true, Ordering::SeqCst);
                eprintln!("\nstopping: running tasks finish their current checkpoint interval (Ctrl-C again to exit now)");
            } else {
                eprintln!("\nexiting now; the run resumes from the last checkpoints");
                std::process::exit(128 + sig);
            }
        }
    });
}

/// The signal that stopped the run, if one did.
fn stop_signal() -> Option<StopSignal> {
    match STOPPED_BY.load(Ordering::SeqCst) {
        signal_hook::consts::SIGINT => Some(StopSignal::Interrupt),
        signal_hook::consts::SIGTERM => Some(StopSignal::Terminate),
        _ => None,
    }
}

/// `kappa run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let loaded = load(&args.sweep)?;
    let dir = results_dir(&loaded, &args.results);
    let resume = format!(
        "kappa run {} --results {}",
        kappa_slurm::sh_quote(&args.sweep.display().to_string()),
        kappa_slurm::sh_quote(&dir.display().to_string())
    );
    run_loaded(&loaded, dir, args.jobs, args.retry_failed, &resume)
}

/// Runs a sweep with progress on stderr; `resume` is the command that continues it.
pub(super) fn run_loaded(loaded: &LoadedSweep, dir: PathBuf, jobs: usize, retry_failed: bool, resume: &str) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    install_stop_handler(stop.clone());
    let opts = RunOptions {
        results: dir.clone(),
        jobs,
        retry_failed,
        stop,
    };
    let multi = MultiProgress::with_draw_target(draw_target());
    let overall = multi.add(ProgressBar::new(0));
    overall.set_style(
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} jobs ({elapsed}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    overall.set_message(loaded.name());
    let bars: Mutex<BTreeMap<String, ProgressBar>> = Mutex::new(BTreeMap::new());
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let waited: Mutex<std::collections::BTreeSet<String>> = Mutex::default();
    let started = std::time::Instant::now();
    let summary = kappa_runner::run::run(loaded, &opts, &|e| match e {
        RunEvent::Planned { packings, tasks, done } => {
            overall.set_length((packings + tasks) as u64);
            overall.set_position(done as u64);
        }
        RunEvent::Started { id, label, kind } => {
            let pb = multi.insert_before(&overall, ProgressBar::new(1));
            pb.set_style(
                ProgressStyle::with_template("  {msg:40} [{bar:25}] {pos}/{len} steps ({per_sec}, eta {eta})")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            pb.set_message(format!("{} {label}", if kind == JobKind::Packing { "packing" } else { "task" }));
            bars.lock().unwrap_or_else(|e| e.into_inner()).insert(id, pb);
        }
        RunEvent::Progress { id, phase, done, total } => {
            if let Some(pb) = bars.lock().unwrap_or_else(|e| e.into_inner()).get(&id) {
                pb.set_length(total.max(1));
                pb.set_position(done);
                let msg = pb.message();
                let base = msg.split(" | ").next().unwrap_or("").to_owned();
                pb.set_message(format!("{base} | {phase}"));
            }
        }
        RunEvent::Finished {
            id, label, status, message, ..
        } => {
            if let Some(pb) = bars.lock().unwrap_or_else(|e| e.into_inner()).remove(&id) {
                pb.finish_and_clear();
            }
            if status != JobStatus::Interrupted {
                overall.inc(1);
            }
            if status == JobStatus::Failed {
                let line = format!("failed: {label} ({}): {}", &id[..12], message.unwrap_or_default());
                let _ = multi.println(&line);
                failures.lock().unwrap_or_else(|e| e.into_inner()).push(line);
            }
        }
        RunEvent::Notice { message } => {
            let _ = multi.println(format!("note: {message}"));
        }
        RunEvent::Waiting { id, holder } => {
            // Said once per job: the runner looks again every half second.
            if waited.lock().unwrap_or_else(|e| e.into_inner()).insert(id.clone()) {
                let _ = multi.println(format!("waiting: job {} is held by {holder}", &id[..12.min(id.len())]));
            }
        }
    })
    .fail(Failure::Compute, "running the sweep")?;
    overall.finish_and_clear();
    let mut text = format!(
        "{}: {}/{} packings, {}/{} tasks done, {} failed, {} interrupted, in {:.1} s; results in {}\n",
        loaded.name(),
        summary.packings_done,
        summary.packings,
        summary.tasks_done,
        summary.tasks,
        summary.tasks_failed,
        summary.tasks_interrupted,
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    for f in failures.into_inner().unwrap_or_default() {
        text.push_str(&f);
        text.push('\n');
    }
    output::print(&text)?;
    let unfinished = (summary.packings - summary.packings_done) + (summary.tasks - summary.tasks_done - summary.tasks_failed);
    if summary.stopped && unfinished > 0 {
        let why = format!("stopped before the end ({unfinished} job(s) not done, kept at their last checkpoints); resume with `{resume}`");
        return Err(match stop_signal() {
            Some(sig) => failure(Failure::Interrupted(sig), why),
            None => failure(Failure::Compute, why),
        });
    }
    if summary.tasks_failed > 0 {
        return Err(failure(
            Failure::Compute,
            format!(
                "{} task(s) failed; see `kappa status {}` and the task logs",
                summary.tasks_failed,
                dir.display()
            ),
        ));
    }
    Ok(())
}
