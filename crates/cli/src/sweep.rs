//! Sweep commands: `check`, `plan`, `run`, `status`, `explain`, `export csv`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Mutex};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use kappa_runner::run::{RunEvent, RunOptions};
use kappa_runner::store::{JobKind, JobStatus, Store};
use kappa_sweep::validate::LoadedSweep;

use crate::exit::{Fail, Failure, StopSignal, failure};
use crate::output;

/// Validate a sweep file: every problem with its file, line, column, key and what is allowed.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
}

/// Dry run: the task graph, what is done, and the estimated cost.
///
/// Given a results directory, the plan of every sweep run into it (its `sweeps/*.toml`).
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    /// A sweep file (TOML) or a results directory.
    pub target: PathBuf,
    /// Results directory, when TARGET is a sweep file (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Print the plan as JSON (schema: docs/cli-json.md).
    #[arg(long)]
    pub json: bool,
}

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

/// Status of a sweep's jobs, from the store's index.
#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// A sweep file (its default results directory) or a results directory.
    pub target: PathBuf,
    /// Results directory, when TARGET is a sweep file stored elsewhere.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Heartbeat age [s] after which a running job whose claim is gone counts as stale.
    #[arg(long, default_value_t = 300.0)]
    pub stale_after: f64,
    /// One line per job.
    #[arg(long)]
    pub verbose: bool,
    /// Print the status as JSON, every job included (schema: docs/cli-json.md).
    #[arg(long)]
    pub json: bool,
}

/// Why a task is, or is not, considered done.
#[derive(clap::Args, Debug)]
pub struct ExplainArgs {
    /// A sweep file or a results directory (then the job is looked for in every sweep run
    /// into it).
    pub target: PathBuf,
    /// A task or packing id (a unique prefix is enough).
    pub task: String,
    /// Results directory, when TARGET is a sweep file (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Print the explanation as JSON (schema: docs/cli-json.md).
    #[arg(long)]
    pub json: bool,
}

/// Export results as CSV tables.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    #[command(subcommand)]
    pub format: ExportFormat,
}

/// Export formats.
#[derive(clap::Subcommand, Debug)]
pub enum ExportFormat {
    /// `tasks.csv` (one row per task and model) and `points.csv` (one row per point and model).
    Csv {
        /// The results directory.
        results: PathBuf,
        /// Output directory (default: the results directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn draw_target() -> indicatif::ProgressDrawTarget {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    }
}

/// Loads a sweep file, rendering each problem with its snippet on stderr.
pub(crate) fn load(path: &Path) -> anyhow::Result<LoadedSweep> {
    kappa_sweep::load(path).map_err(|errors| {
        // The rendered snippets go to stderr; the exit code says "bad input".
        let handler = miette::GraphicalReportHandler::new();
        let mut text = String::new();
        for e in &errors.errors {
            let _ = handler.render_report(&mut text, e);
        }
        eprint!("{text}");
        failure(
            Failure::Input,
            format!("{}: {} problem(s) in the sweep file", path.display(), errors.errors.len()),
        )
    })
}

/// The results directory: the one given, else `results/<sweep name>`.
pub(crate) fn results_dir(loaded: &LoadedSweep, explicit: &Option<PathBuf>) -> PathBuf {
    explicit.clone().unwrap_or_else(|| PathBuf::from("results").join(loaded.name()))
}

/// The sweep files a results directory has run (its `sweeps/*.toml`), loaded, in name order.
pub(crate) fn stored_sweeps(results: &Path) -> anyhow::Result<Vec<LoadedSweep>> {
    let sweeps = results.join("sweeps");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&sweeps)
        .fail(
            Failure::Input,
            format!("{} has no sweeps/ directory: not a kappa results directory", results.display()),
        )?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files.iter().map(|f| load(f)).collect()
}

/// The sweeps a command works on and their results directory: a sweep file's own sweep, or
/// every sweep a results directory has run.
fn target_sweeps(target: &Path, results: &Option<PathBuf>) -> anyhow::Result<(Vec<LoadedSweep>, PathBuf)> {
    if target.is_dir()
        && let Some(r) = results
        && r != target
    {
        return Err(failure(
            Failure::Usage,
            format!("{} is a results directory: --results {} names another one", target.display(), r.display()),
        ));
    }
    sweeps_at(target, results)
}

/// The sweeps a TARGET names and their results directory, `--results` taken only with a sweep
/// file (`target_sweeps` above also refuses one that names another results directory; `kappa
/// slurm` calls this directly and ignores it).
pub(crate) fn sweeps_at(target: &Path, results: &Option<PathBuf>) -> anyhow::Result<(Vec<LoadedSweep>, PathBuf)> {
    if target.is_dir() {
        return Ok((stored_sweeps(target)?, target.to_owned()));
    }
    let loaded = load(target)?;
    let dir = results_dir(&loaded, results);
    Ok((vec![loaded], dir))
}

/// `kappa check`.
pub fn check(args: &CheckArgs) -> anyhow::Result<()> {
    let loaded = load(&args.sweep)?;
    let graph = kappa_sweep::expand(&loaded).fail(Failure::Input, "expanding the sweep")?;
    output::print_line(&format!(
        "{}: ok: {} packing(s), {} task(s), {} point(s)",
        args.sweep.display(),
        graph.packings.len(),
        graph.tasks.len(),
        graph.aggregates.len()
    ))
}

/// `kappa plan --json`: what `kappa plan` prints, as data (docs/cli-json.md).
#[derive(serde::Serialize)]
struct PlanJson {
    results: PathBuf,
    sweeps: Vec<SweepPlanJson>,
    tasks: usize,
    tasks_done: usize,
    particle_steps: f64,
    particle_steps_to_do: f64,
    /// This machine's calibrated particle-steps per second of one job (null if unmeasured).
    particle_steps_per_s: Option<f64>,
    seconds_to_do: Option<f64>,
}

#[derive(serde::Serialize)]
struct SweepPlanJson {
    name: String,
    file: PathBuf,
    packings: Vec<PackingPlanJson>,
    tasks: Vec<TaskPlanJson>,
}

#[derive(serde::Serialize)]
struct PackingPlanJson {
    id: String,
    seed: u64,
    n: u32,
    done: bool,
}

#[derive(serde::Serialize)]
struct TaskPlanJson {
    id: String,
    packing_id: String,
    seed: u64,
    omega: f64,
    axes: BTreeMap<String, f64>,
    label: String,
    particle_steps: f64,
    done: bool,
}

/// A finite number, else `None` (JSON has no NaN).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// `kappa plan`.
pub fn plan(args: &PlanArgs) -> anyhow::Result<()> {
    let (sweeps, dir) = target_sweeps(&args.target, &args.results)?;
    let store = if dir.exists() {
        Some(Store::open(&dir).fail(Failure::Input, "opening the results")?)
    } else {
        None
    };
    let mut plans = Vec::new();
    for loaded in &sweeps {
        let graph = kappa_sweep::expand(loaded).fail(Failure::Input, format!("expanding the sweep {}", loaded.path.display()))?;
        let packings = graph
            .packings
            .iter()
            .map(|p| PackingPlanJson {
                id: p.id.clone(),
                seed: p.seed,
                n: p.system.n,
                done: store.as_ref().is_some_and(|s| kappa_runner::persist::packing_path(s, &p.id).exists()),
            })
            .collect();
        let tasks = graph
            .tasks
            .iter()
            .map(|t| {
                let packing = store
                    .as_ref()
                    .and_then(|s| kappa_runner::persist::load_packing(s, &t.packing_id).ok().flatten());
                TaskPlanJson {
                    id: t.id.clone(),
                    packing_id: t.packing_id.clone(),
                    seed: t.seed,
                    omega: t.omega,
                    axes: t.axes.clone(),
                    label: label(t),
                    particle_steps: estimate_particle_steps(t, packing.as_ref()),
                    done: store.as_ref().is_some_and(|s| kappa_runner::persist::result_path(s, &t.id).exists()),
                }
            })
            .collect();
        plans.push(SweepPlanJson {
            name: loaded.name(),
            file: loaded.path.clone(),
            packings,
            tasks,
        });
    }
    let all = || plans.iter().flat_map(|p| &p.tasks);
    let particle_steps: f64 = all().map(|t| t.particle_steps).sum();
    let to_do: f64 = all().filter(|t| !t.done).map(|t| t.particle_steps).sum();
    let rate = finite(calibrate_rate());
    let plan = PlanJson {
        results: dir,
        tasks: all().count(),
        tasks_done: all().filter(|t| t.done).count(),
        particle_steps,
        particle_steps_to_do: to_do,
        particle_steps_per_s: rate,
        seconds_to_do: rate.and_then(|r| finite(to_do / r)),
        sweeps: plans,
    };
    if args.json {
        return output::print_json(&plan);
    }
    let state = |done: bool| if done { "done" } else { "to do" };
    let mut out = String::new();
    for p in &plan.sweeps {
        out.push_str(&format!("sweep {} -> {}\n", p.name, plan.results.display()));
        for k in &p.packings {
            out.push_str(&format!("  packing {}  seed {:<6} N {}  {}\n", &k.id[..12], k.seed, k.n, state(k.done)));
        }
        for t in &p.tasks {
            out.push_str(&format!(
                "  task    {}  {:<28} ~{:.2e} particle-steps  {}\n",
                &t.id[..12],
                t.label,
                t.particle_steps,
                state(t.done)
            ));
        }
    }
    out.push_str(&format!(
        "{} of {} tasks done; about {:.2e} particle-steps to do of {:.2e} (drives only; minimizations add to it)\n",
        plan.tasks_done, plan.tasks, plan.particle_steps_to_do, plan.particle_steps
    ));
    out.push_str(&format!(
        "at the calibrated {:.2e} particle-steps/s per job: about {} of compute for the drives\n",
        plan.particle_steps_per_s.unwrap_or(f64::NAN),
        human_time(plan.seconds_to_do.unwrap_or(f64::NAN))
    ));
    let statics = plan.sweeps.iter().flat_map(|p| &p.tasks).filter(|t| t.label.contains(" static")).count();
    if statics > 0 {
        out.push_str(&format!(
            "{statics} static task(s) are minimizations only, not estimated (seconds to a few minutes each at 10,000 disks)\n"
        ));
    }
    output::print(&out)
}

fn label(t: &kappa_sweep::ProtocolTask) -> String {
    let mut s = if t.params.experiment.is_dynamic() {
        format!("seed {} omega {}", t.seed, t.omega)
    } else {
        format!("seed {} static", t.seed)
    };
    for (k, v) in &t.axes {
        s.push_str(&format!(" {k}={v}"));
    }
    s
}

fn human_time(s: f64) -> String {
    if !s.is_finite() {
        return "unknown".into();
    }
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// Drive steps of a task times its disks; from its packing's `c_d` and `dt` when prepared,
/// else from the defaults (`c_d` about 40, `dt` 1e-3 for the paper's material).
fn estimate_particle_steps(t: &kappa_sweep::ProtocolTask, packing: Option<&kappa_store::PackingRecord>) -> f64 {
    // A static task has no drive: only minimizations, which the estimate leaves out.
    if !t.params.experiment.is_dynamic() {
        return 0.0;
    }
    let s = &t.params.system;
    let r_out = kappa_sim::outer_radius(s.n as usize, s.phi, s.radius_small, s.radius_large, s.r0);
    let (c_d, dt) = match packing {
        Some(p) => (p.units.c_d, p.dt_max),
        None => (t.params.units.c_d.value().unwrap_or(40.0), s.dt.unwrap_or(1e-3)),
    };
    let period = kappa_protocol::driver::drive_period(t.omega, r_out, c_d);
    let p = &t.params.protocol;
    let cycles = f64::from(p.blocks * p.train_cycles + p.measure_cycles);
    cycles * period / dt * f64::from(s.n)
}

/// A two-second drive of a 1000-disk packing: this machine's particle-steps/s for one job.
fn calibrate_rate() -> f64 {
    kappa_sim::bench_drive(1000, 0.88, 2000, 1).map(|b| b.particle_steps_per_s).unwrap_or(f64::NAN)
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
fn run_loaded(loaded: &LoadedSweep, dir: PathBuf, jobs: usize, retry_failed: bool, resume: &str) -> anyhow::Result<()> {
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

fn status_dir(args: &StatusArgs) -> anyhow::Result<PathBuf> {
    if args.target.is_dir() {
        return Ok(args.target.clone());
    }
    let loaded = load(&args.target)?;
    Ok(results_dir(&loaded, &args.results))
}

/// Who holds a running job, in `--json` output.
#[derive(serde::Serialize)]
struct HolderJson {
    pid: u32,
    host: String,
}

impl From<kappa_runner::store::Holder> for HolderJson {
    fn from(h: kappa_runner::store::Holder) -> Self {
        Self { pid: h.pid, host: h.host }
    }
}

/// `kappa status --json` (docs/cli-json.md).
#[derive(serde::Serialize)]
struct StatusJson {
    results: PathBuf,
    total: usize,
    counts: BTreeMap<&'static str, usize>,
    unverified: usize,
    jobs: Vec<JobJson>,
}

#[derive(serde::Serialize)]
struct JobJson {
    id: String,
    kind: &'static str,
    state: &'static str,
    label: String,
    phase: String,
    flags: u32,
    holder: Option<HolderJson>,
    error: Option<String>,
}

fn kind_name(kind: JobKind) -> &'static str {
    if kind == JobKind::Packing { "packing" } else { "task" }
}

/// `kappa status`.
pub fn status(args: &StatusArgs) -> anyhow::Result<()> {
    let dir = status_dir(args)?;
    if !dir.join("kappa-store.json").exists() {
        return Err(failure(
            Failure::Input,
            format!("{} is not a kappa results directory (nothing has run there yet)", dir.display()),
        ));
    }
    let store = Store::open(&dir).fail(Failure::Input, "opening the results")?;
    // Finished jobs are believed only once their files verify; damaged ones are set aside.
    let unverified = kappa_runner::run::verify_index(&store).fail(Failure::Input, "checking the results")?;
    for notice in store.take_notices() {
        eprintln!("note: {notice}");
    }
    let index = store.index().fail(Failure::Input, "reading the index")?;
    let mut counts: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut jobs = Vec::new();
    for (id, e) in &index {
        let mut state = match e.status {
            JobStatus::Pending => "pending",
            JobStatus::Running => "running",
            JobStatus::Interrupted => "interrupted",
            JobStatus::Done => "done",
            JobStatus::Failed => "failed",
        };
        if e.status == JobStatus::Running && !store.is_claimed(e.kind, id) {
            // No heartbeat file at all: the store was copied or cloned from where the job ran
            // (heartbeats are machine-local scratch); the job resumes on the next run.
            state = match store.heartbeat_age(e.kind, id) {
                Some(age) if age > args.stale_after => "stale",
                _ => "interrupted",
            };
        }
        *counts.entry(state).or_default() += 1;
        jobs.push(JobJson {
            id: id.clone(),
            kind: kind_name(e.kind),
            state,
            label: e.label.clone(),
            phase: e.phase.clone(),
            flags: e.flags,
            holder: if state == "running" {
                store.holder(e.kind, id).map(HolderJson::from)
            } else {
                None
            },
            error: e.error.clone(),
        });
    }
    let status = StatusJson {
        results: dir,
        total: counts.values().sum(),
        counts,
        unverified,
        jobs,
    };
    if args.json {
        return output::print_json(&status);
    }
    let mut lines = String::new();
    for j in status.jobs.iter().filter(|j| args.verbose || matches!(j.state, "failed" | "stale" | "running")) {
        lines.push_str(&format!(
            "  {:<11} {} {:<8} {:<30} phase {:<12} flags {}{}{}\n",
            j.state,
            &j.id[..12.min(j.id.len())],
            j.kind,
            j.label,
            j.phase,
            j.flags,
            j.holder.as_ref().map(|h| format!(" [pid {} on {}]", h.pid, h.host)).unwrap_or_default(),
            j.error.as_ref().map(|m| format!("\n              last error: {m}")).unwrap_or_default()
        ));
    }
    let summary = status.counts.iter().map(|(k, v)| format!("{v} {k}")).collect::<Vec<_>>().join(", ");
    let unverified = if status.unverified > 0 {
        format!(" ({} finished job(s) written without a checksum: read, not verified)", status.unverified)
    } else {
        String::new()
    };
    output::print(&format!("{}: {} jobs: {summary}{unverified}\n{lines}", status.results.display(), status.total))
}

/// `kappa explain --json` (docs/cli-json.md).
#[derive(serde::Serialize)]
struct ExplainJson {
    sweep: String,
    results: PathBuf,
    kind: &'static str,
    id: String,
    seed: u64,
    /// What the id is a hash of.
    identity: String,
    /// `done`, `resumable` (a checkpoint exists) or `not started`.
    state: &'static str,
    /// Where the result (`result.h5`, `packing.h5`) is or will be.
    result: PathBuf,
    checkpoint: Option<PathBuf>,
    packing_id: Option<String>,
    omega: Option<f64>,
    axes: Option<BTreeMap<String, f64>>,
    params: Option<serde_json::Value>,
    outcome: Option<String>,
    flags: Option<usize>,
    made_by: Option<MadeByJson>,
    running: Option<HolderJson>,
}

#[derive(serde::Serialize)]
struct MadeByJson {
    kappa_version: String,
    git_commit: Option<String>,
    host: String,
    /// Made by another kappa version: reused all the same (identity is the parameters).
    other_version: bool,
}

/// `kappa explain`.
pub fn explain(args: &ExplainArgs) -> anyhow::Result<()> {
    let (sweeps, dir) = target_sweeps(&args.target, &args.results)?;
    let store = Store::open(&dir).fail(Failure::Input, "opening the results")?;
    // A job may belong to several sweeps of one store: it is the same job (same id).
    let mut found: BTreeMap<String, (&LoadedSweep, Option<kappa_sweep::ProtocolTask>, Option<kappa_sweep::PackingTask>)> = BTreeMap::new();
    for loaded in &sweeps {
        let graph = kappa_sweep::expand(loaded).fail(Failure::Input, format!("expanding the sweep {}", loaded.path.display()))?;
        for t in graph.tasks.into_iter().filter(|t| t.id.starts_with(&args.task)) {
            found.entry(t.id.clone()).or_insert((loaded, Some(t), None));
        }
        for p in graph.packings.into_iter().filter(|p| p.id.starts_with(&args.task)) {
            found.entry(p.id.clone()).or_insert((loaded, None, Some(p)));
        }
    }
    if found.len() != 1 {
        let whose = if sweeps.len() == 1 { "this sweep" } else { "the sweeps of this store" };
        return Err(failure(
            Failure::Usage,
            format!(
                "`{}` matches {} jobs of {whose}; give a longer id prefix (see `kappa plan`)",
                args.task,
                found.len()
            ),
        ));
    }
    let (_, (loaded, task, packing)) = found.into_iter().next().expect("one match");
    let e = match (task, packing) {
        (_, Some(p)) => {
            let path = kappa_runner::persist::packing_path(&store, &p.id);
            ExplainJson {
                sweep: loaded.name(),
                results: dir.clone(),
                kind: "packing",
                id: p.id.clone(),
                seed: p.seed,
                identity: "the resolved [system] and [packing] values and the seed".into(),
                state: if path.exists() { "done" } else { "not started" },
                result: path,
                checkpoint: None,
                packing_id: None,
                omega: None,
                axes: None,
                params: None,
                outcome: None,
                flags: None,
                made_by: None,
                running: store
                    .is_claimed(JobKind::Packing, &p.id)
                    .then(|| store.holder(JobKind::Packing, &p.id))
                    .flatten()
                    .map(HolderJson::from),
            }
        }
        (Some(t), None) => {
            let result = kappa_runner::persist::result_path(&store, &t.id);
            let ckpt = kappa_runner::persist::checkpoint_path(&store, &t.id);
            let stored = kappa_runner::persist::load_result(&store, &t.id).fail(Failure::Input, "reading the result")?;
            let this_version = format!("kappa {}", env!("CARGO_PKG_VERSION"));
            ExplainJson {
                sweep: loaded.name(),
                results: dir.clone(),
                kind: "task",
                id: t.id.clone(),
                seed: t.seed,
                identity: format!("its packing {}, omega, [units], [protocol], [analysis]", t.packing_id),
                state: match &stored {
                    Some(_) => "done",
                    None if ckpt.exists() => "resumable",
                    None => "not started",
                },
                result,
                checkpoint: (stored.is_none() && ckpt.exists()).then_some(ckpt),
                packing_id: Some(t.packing_id.clone()),
                omega: Some(t.omega),
                axes: Some(t.axes.clone()),
                params: Some(serde_json::to_value(&t.params).fail(Failure::Output, "rendering the parameters")?),
                outcome: stored.as_ref().map(|r| format!("{:?}", r.result.outcome)),
                flags: stored.as_ref().map(|r| r.result.flags.len()),
                made_by: stored.as_ref().map(|r| MadeByJson {
                    kappa_version: r.provenance.kappa_version.clone(),
                    git_commit: r.provenance.git_commit.clone(),
                    host: r.provenance.host.clone(),
                    other_version: r.provenance.kappa_version != this_version,
                }),
                running: store
                    .is_claimed(JobKind::Task, &t.id)
                    .then(|| store.holder(JobKind::Task, &t.id))
                    .flatten()
                    .map(HolderJson::from),
            }
        }
        (None, None) => unreachable!("every match is a task or a packing"),
    };
    if args.json {
        return output::print_json(&e);
    }
    let mut out = String::new();
    if e.kind == "packing" {
        out.push_str(&format!("packing {} (seed {}): identity = {}\n", e.id, e.seed, e.identity));
        out.push_str(&if e.state == "done" {
            format!("done: {} exists\n", e.result.display())
        } else {
            format!("not done: {} does not exist\n", e.result.display())
        });
    } else {
        let mut label = format!("seed {} omega {}", e.seed, e.omega.unwrap_or(f64::NAN));
        for (k, v) in e.axes.iter().flatten() {
            label.push_str(&format!(" {k}={v}"));
        }
        out.push_str(&format!("task {} ({label}): identity = {}\n", e.id, e.identity));
        out.push_str(&format!(
            "resolved parameters: {}\n",
            e.params.as_ref().map(|p| p.to_string()).unwrap_or_default()
        ));
        match (&e.made_by, &e.checkpoint) {
            (Some(m), _) => {
                out.push_str(&format!(
                    "done: {} holds its result ({}, {} flag(s)), made by {} on {}\n",
                    e.result.display(),
                    e.outcome.as_deref().unwrap_or(""),
                    e.flags.unwrap_or(0),
                    m.kappa_version,
                    m.host
                ));
                if m.other_version {
                    out.push_str("note: made by another kappa version; identity is the parameters only, so it is reused\n");
                }
            }
            (None, Some(ckpt)) => out.push_str(&format!("not done: resumes from {}\n", ckpt.display())),
            (None, None) => out.push_str(&format!("not done: no result at {} and no checkpoint\n", e.result.display())),
        }
    }
    if let Some(h) = &e.running {
        out.push_str(&format!("running now: pid {} on {}\n", h.pid, h.host));
    }
    output::print(&out)
}

/// `kappa export csv`.
pub fn export(args: &ExportArgs) -> anyhow::Result<()> {
    let ExportFormat::Csv { results, out } = &args.format;
    let out = out.clone().unwrap_or_else(|| results.clone());
    let mut tasks = String::from("task_id,seed,omega,outcome,model,kappa,kappa_err,gamma0,gamma0_err,chi2_dof,converged,c_d,t_c,flags\n");
    let mut points = String::from(
        "point_id,omega,model,count,kappa_mean,kappa_std,kappa_ci95_lo,kappa_ci95_hi,gamma0_mean,gamma0_std,gamma0_ci95_lo,gamma0_ci95_hi,chi2_dof,done,failed,members\n",
    );
    for loaded in stored_sweeps(results)? {
        let graph = kappa_sweep::expand(&loaded).fail(Failure::Input, "expanding the sweep")?;
        let results_map = kappa_runner::run::collect_results(&loaded, results).fail(Failure::Input, "reading results")?;
        for t in &graph.tasks {
            let Some(r) = results_map.get(&t.id) else { continue };
            let flags: Vec<String> = r
                .result
                .flags
                .iter()
                .map(|f| format!("{f:?}").split([' ', '{']).next().unwrap_or("").to_owned())
                .collect();
            let outcome = if matches!(r.result.outcome, kappa_protocol::Outcome::Completed) {
                "completed"
            } else {
                "failed"
            };
            for fit in &r.result.fits {
                tasks.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    t.id,
                    t.seed,
                    t.omega,
                    outcome,
                    fit.model,
                    fit.kappa,
                    fit.kappa_err,
                    fit.gamma0,
                    fit.gamma0_err,
                    fit.chi2_dof,
                    fit.converged,
                    r.result.c_d,
                    r.result.t_c,
                    flags.join(";")
                ));
            }
        }
        let summary = kappa_runner::run::summarize_sweep(&graph, &results_map);
        for p in &summary.points {
            for (m, s) in &p.models {
                points.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    p.id,
                    p.omega,
                    m,
                    s.kappa.count,
                    s.kappa.mean,
                    s.kappa.std,
                    s.kappa.ci95_lo,
                    s.kappa.ci95_hi,
                    s.gamma0.mean,
                    s.gamma0.std,
                    s.gamma0.ci95_lo,
                    s.gamma0.ci95_hi,
                    s.chi2_dof,
                    p.done,
                    p.failed,
                    p.members
                ));
            }
        }
    }
    std::fs::create_dir_all(&out).fail(Failure::Output, format!("cannot create {}", out.display()))?;
    for (name, text) in [("tasks.csv", &tasks), ("points.csv", &points)] {
        let path = out.join(name);
        kappa_store::write_atomic(&path, text.as_bytes()).fail(Failure::Output, format!("cannot write {}", path.display()))?;
    }
    let mut w = std::io::stdout().lock();
    writeln!(w, "wrote {} and {}", out.join("tasks.csv").display(), out.join("points.csv").display()).fail(Failure::Output, "stdout")
}

/// Run one task (one seed, one frequency) in the foreground, with progress per phase, then
/// print its outcome, flags, profile and fits. Resumes from its checkpoint when one exists.
#[derive(clap::Args, Debug)]
pub struct TaskArgs {
    /// A sweep file (TOML); without one, a task of the paper's material from the flags below.
    pub sweep: Option<PathBuf>,
    /// Configuration seed (required when the sweep has several).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Dimensionless frequency omega (required when the sweep has several).
    #[arg(long)]
    pub omega: Option<f64>,
    /// Disks N, without a sweep file (default 1000).
    #[arg(long, default_value_t = 1000)]
    pub n: u32,
    /// Packing fraction, without a sweep file (default 0.88).
    #[arg(long, default_value_t = 0.88)]
    pub phi: f64,
    /// Results directory (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Require a checkpoint to resume from (error if there is none).
    #[arg(long)]
    pub resume: bool,
}

/// `kappa task`.
pub fn task(args: &TaskArgs) -> anyhow::Result<()> {
    let loaded = match &args.sweep {
        Some(p) => load(p)?,
        None => {
            let omega = args.omega.unwrap_or(1.9);
            let seed = args.seed.unwrap_or(0);
            let text = format!(
                "version = 1\nname = \"task\"\n[system]\nn = {}\nphi = {}\n[sweep]\nomega = [{omega:?}]\nseeds = [{seed}]\n",
                args.n, args.phi
            );
            kappa_sweep::validate::parse(Path::new("(flags)"), &text).map_err(|e| failure(Failure::Usage, e.to_string()))?
        }
    };
    let one = loaded.restrict(args.seed, args.omega).map_err(|e| failure(Failure::Usage, e))?;
    let graph = kappa_sweep::expand(&one).fail(Failure::Input, "expanding the sweep")?;
    let t = graph.tasks.first().ok_or_else(|| failure(Failure::Usage, "the sweep has no task"))?.clone();
    let dir = results_dir(&loaded, &args.results);
    if args.resume {
        let store = Store::open(&dir).fail(Failure::Input, "opening the results")?;
        if !kappa_runner::persist::checkpoint_path(&store, &t.id).exists() {
            return Err(failure(
                Failure::Input,
                format!("--resume: task {} has no checkpoint in {}", t.id, dir.display()),
            ));
        }
    }
    let outcome = run_loaded(
        &one,
        dir.clone(),
        1,
        false,
        "the same `kappa task` command (with --resume to insist on the checkpoint)",
    );
    let results = kappa_runner::run::collect_results(&one, &dir).fail(Failure::Input, "reading the result")?;
    if let Some(r) = results.get(&t.id) {
        output::print(&describe(&t, r))?;
    }
    outcome
}

/// A task's result, for a person.
fn describe(t: &kappa_sweep::ProtocolTask, r: &kappa_store::StoredResult) -> String {
    let res = &r.result;
    let mut s = format!(
        "task {} ({})
outcome: {:?}
",
        t.id,
        label(t),
        res.outcome
    );
    s.push_str(&format!(
        "units: c_d {:.4} t_c {:.4} omega {} -> Omega {:.5}; dt {:.3e}, {} steps per period
",
        res.c_d, res.t_c, res.omega, res.omega_phys, res.dt, res.steps_per_period
    ));
    for tr in &res.training {
        s.push_str(&format!(
            "training block {:>2}: max displacement {:.3e}, rms {:.3e}, FIRE {} iterations
",
            tr.block, tr.max_displacement, tr.rms_displacement, tr.fire.iterations
        ));
    }
    for st in &res.stationarity {
        s.push_str(&format!(
            "stationarity snapshot {} (drive phase {:.2} rad): max distance {:.3e}, rms {:.3e}
",
            st.snapshot, st.drive_phase, st.max_distance, st.rms_distance
        ));
    }
    let min_c = res.periods.iter().map(|p| p.min_inner_contacts).min().unwrap_or(0);
    s.push_str(&format!(
        "inner wall: {} contacts at rest, fewest {} while driven
",
        res.reference_inner_contacts, min_c
    ));
    s.push_str(&format!(
        "2 omega / omega = {:.3}, azimuthal / radial = {:.3}
",
        res.harmonic_ratio, res.azimuthal_ratio
    ));
    if let Some(p) = &res.profiles {
        s.push_str(
            "     chi          f      f_err          g      g_err   disks
",
        );
        for i in 0..p.chi.len() {
            s.push_str(&format!(
                "{:8.4} {:10.3e} {:10.2e} {:10.3e} {:10.2e} {:7}
",
                p.chi[i], p.radial.f[i], p.radial.f_err[i], p.radial.g[i], p.radial.g_err[i], p.count[i]
            ));
        }
    }
    for f in &res.fits {
        s.push_str(&format!(
            "fit {:<6}: kappa {:.3} +- {:.3}, gamma0 {:.3} +- {:.3}, chi2/dof {:.2}{}
",
            f.model,
            f.kappa,
            f.kappa_err,
            f.gamma0,
            f.gamma0_err,
            f.chi2_dof,
            if f.converged {
                String::new()
            } else {
                format!(" (not converged: {})", f.notes.join("; "))
            }
        ));
    }
    if res.flags.is_empty() {
        s.push_str(
            "flags: none
",
        );
    }
    for f in &res.flags {
        s.push_str(&format!(
            "flag: {f:?}
"
        ));
    }
    s.push_str(&format!(
        "cost: {:.3e} particle-steps in {:.1} s
",
        res.particle_steps as f64, r.provenance.wall_seconds
    ));
    s
}

/// Write the summary report of a results directory: index.html (self-contained), report.md,
/// every figure as SVG and PNG, CSV tables. Works on a sweep still running, and says what is
/// missing.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The results directory (or a sweep file: its default results directory).
    pub results: PathBuf,
    /// Output directory (default: RESULTS/report, or RESULTS/report-UNITS with --units).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the report in another unit of time, without rerunning or changing the store:
    /// `relaxed` (each packing's relaxed c_d: what a default sweep drives with), `affine`
    /// (its affine c_d), or `scale:S` (S times the c_d each task ran with, omega' = omega / S).
    /// Every profile is relabelled and refitted.
    #[arg(long, value_name = "UNITS", value_parser = clap::builder::ValueParser::new(|s: &str| s.parse::<kappa_report::units::ReportUnits>()))]
    pub units: Option<kappa_report::units::ReportUnits>,
}

/// `kappa report`.
pub fn report(args: &ReportArgs) -> anyhow::Result<()> {
    let dir = if args.results.is_dir() {
        args.results.clone()
    } else {
        results_dir(&load(&args.results)?, &None)
    };
    let out = args.out.clone().unwrap_or_else(|| match args.units {
        None => dir.join("report"),
        Some(u) => dir.join(format!("report-{}", u.name().replace(':', "-"))),
    });
    // A store kept before sweep plans existed gets them from its sweep texts (the report reads
    // the plans only).
    kappa_runner::plan::ensure_plans(&dir).fail(Failure::Compute, format!("reading the sweeps kept in {}", dir.display()))?;
    let summary = crate::progress::with_spinner("writing the report", || kappa_report::write_report_in(&dir, &out, args.units))
        .fail(Failure::Compute, format!("writing the report of {}", dir.display()))?;
    output::print_line(&format!(
        "report: {} ({} figures; {} of {} tasks done, {} failed, {} missing)",
        summary.index_html.display(),
        summary.figures,
        summary.tasks_done,
        summary.tasks_total,
        summary.tasks_failed,
        summary.tasks_missing
    ))
}

/// Delete what a results directory can do without: never results, only what is named.
/// Stopping a run (Ctrl-C, `kappa slurm cancel`) keeps everything; deleting is this command.
#[derive(clap::Args, Debug)]
pub struct CleanArgs {
    /// The results directory.
    pub results: PathBuf,
    /// Checkpoints of unfinished tasks (they restart from the beginning).
    #[arg(long)]
    pub checkpoints: bool,
    /// MCAP trajectories.
    #[arg(long)]
    pub trajectories: bool,
    /// Failed tasks' results (they run again).
    #[arg(long)]
    pub failed: bool,
    /// Show what would be deleted, delete nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// `kappa clean`: always removes the temporaries that a killed writer leaves (`.*.tmp.*`).
pub fn clean(args: &CleanArgs) -> anyhow::Result<()> {
    if !args.results.join("kappa-store.json").exists() {
        return Err(failure(Failure::Input, format!("{} is not a kappa results directory", args.results.display())));
    }
    let store = Store::open(&args.results).fail(Failure::Input, "opening the results")?;
    let mut doomed: Vec<PathBuf> = Vec::new();
    for kind in [JobKind::Packing, JobKind::Task] {
        let dir = args.results.join(if kind == JobKind::Packing { "packings" } else { "tasks" });
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for job in entries.flatten() {
            let id = job.file_name().to_string_lossy().into_owned();
            if store.is_claimed(kind, &id) {
                eprintln!("skipping {id}: a running job holds it");
                continue;
            }
            for f in std::fs::read_dir(job.path()).into_iter().flatten().flatten() {
                let name = f.file_name().to_string_lossy().into_owned();
                let path = f.path();
                let checkpoint = args.checkpoints && name == "checkpoint.bin";
                let trajectory = args.trajectories && name == "trajectory";
                let failed = args.failed
                    && name == "result.h5"
                    && kappa_runner::persist::load_result(&store, &id)
                        .ok()
                        .flatten()
                        .is_some_and(|r| matches!(r.result.outcome, kappa_protocol::Outcome::Failed(_)));
                if checkpoint || trajectory || failed {
                    doomed.push(path);
                }
            }
        }
    }
    // Temporaries of writers that are gone, wherever the store keeps files.
    doomed.extend(store.leaked_temporaries());
    let mut text = String::new();
    for p in &doomed {
        text.push_str(&format!("{} {}\n", if args.dry_run { "would delete" } else { "deleting" }, p.display()));
        if !args.dry_run {
            let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
            r.fail(Failure::Output, format!("cannot delete {}", p.display()))?;
        }
    }
    text.push_str(&format!("{} item(s){}\n", doomed.len(), if args.dry_run { " (dry run)" } else { "" }));
    output::print(&text)
}
