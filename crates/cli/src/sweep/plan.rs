//! `kappa plan`: the task graph, what is done, and the estimated cost.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use kappa_protocol::cost::CostPhase;
use kappa_runner::estimate::{Estimator, Finished, PlannedJob, Rate, RateSource, packing_work, task_work};
use kappa_runner::store::Store;

use crate::exit::{Fail, Failure};
use crate::output;

use super::load::{label, target_sweeps};

/// Dry run: the task graph, what is done, and the estimated cost.
///
/// Given a results directory, the plan of every sweep run into it (its `sweeps/*.toml`). The
/// estimate is per phase, at the rates of the jobs already finished there (their stored costs),
/// else of a few seconds' calibration on this machine; the output says which.
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    /// A sweep file (TOML) or a results directory.
    pub target: PathBuf,
    /// Results directory, when TARGET is a sweep file (default: results/<sweep name>).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Jobs at once the wall time is estimated for (default: the file's `execution.jobs`, else
    /// one per core, as `kappa run`).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Print the plan as JSON (schema: docs/cli-json.md).
    #[arg(long)]
    pub json: bool,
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
    /// The measurement's disk-steps per CPU second of one job (null if unmeasured).
    particle_steps_per_s: Option<f64>,
    /// CPU seconds of everything to do (packings, minimizations, drives, fits).
    seconds_to_do: Option<f64>,
    cpu_seconds_to_do: Option<f64>,
    cpu_seconds_to_do_by_phase: BTreeMap<&'static str, Option<f64>>,
    jobs: usize,
    cores: usize,
    wall_seconds_to_do: Option<f64>,
    /// This machine's load average over the last minute (null where unknown).
    load_average: Option<f64>,
    /// The wall time beside that load, the cores shared evenly with it.
    wall_seconds_to_do_at_load: Option<f64>,
    calibration: CalibrationJson,
}

#[derive(serde::Serialize)]
struct CalibrationJson {
    /// `stored`, `this machine` or `stored and this machine`.
    source: &'static str,
    tasks_with_cost: usize,
    packings_with_cost: usize,
    measure: RateJson,
    train: RateJson,
    fire: RateJson,
}

#[derive(serde::Serialize)]
struct RateJson {
    per_cpu_second: Option<f64>,
    /// `stored` or `this machine`.
    source: &'static str,
}

impl From<Rate> for RateJson {
    fn from(r: Rate) -> Self {
        Self {
            per_cpu_second: finite(r.per_cpu_second),
            source: source_name(r.source),
        }
    }
}

fn source_name(s: RateSource) -> &'static str {
    match s {
        RateSource::Stored(_) => "stored",
        RateSource::ThisMachine => "this machine",
    }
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
    /// Estimated CPU seconds (null when done).
    cpu_seconds: Option<f64>,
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
    /// Estimated CPU seconds (null when done).
    cpu_seconds: Option<f64>,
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
    let graphs = sweeps
        .iter()
        .map(|loaded| kappa_sweep::expand(loaded).fail(Failure::Input, format!("expanding the sweep {}", loaded.path.display())))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // What is done, with the costs stored with it (each job once, whatever sweeps share it).
    let mut finished = Finished::default();
    let mut packings_done = BTreeSet::new();
    let mut tasks_done = BTreeSet::new();
    let mut packing_records = BTreeMap::new();
    // A job's file seen for the first time: `Some` of its stored cost (itself `None` in a
    // file from before costs were kept).
    let first_done = |seen: &mut BTreeSet<String>, id: &str, path: &std::path::Path| {
        (path.exists() && seen.insert(id.to_owned())).then(|| kappa_store::read_cost_of(path).ok().flatten())
    };
    if let Some(s) = &store {
        for p in graphs.iter().flat_map(|g| &g.packings) {
            let Some(cost) = first_done(&mut packings_done, &p.id, &kappa_runner::persist::packing_path(s, &p.id)) else {
                continue;
            };
            finished.packings.extend(cost.map(|c| (packing_work(p), c)));
            if let Ok(Some(rec)) = kappa_runner::persist::load_packing(s, &p.id) {
                packing_records.insert(p.id.clone(), rec);
            }
        }
        for t in graphs.iter().flat_map(|g| &g.tasks) {
            let Some(cost) = first_done(&mut tasks_done, &t.id, &kappa_runner::persist::result_path(s, &t.id)) else {
                continue;
            };
            finished.tasks.extend(cost.map(|c| (task_work(t, packing_records.get(&t.packing_id)), c)));
        }
    }
    let (tasks_with_cost, packings_with_cost) = (finished.tasks.len(), finished.packings.len());
    let estimator = Estimator::new(finished, || {
        crate::progress::with_spinner("calibrating on this machine", kappa_runner::estimate::calibrate_this_machine)
            .map_err(|e| eprintln!("note: calibration on this machine failed: {e}"))
            .ok()
    });
    let mut by_phase: BTreeMap<CostPhase, f64> = BTreeMap::new();
    let mut scheduled: Vec<PlannedJob> = Vec::new();
    let mut packing_index: BTreeMap<String, usize> = BTreeMap::new();
    let mut scheduled_tasks: BTreeSet<String> = BTreeSet::new();
    let mut plans = Vec::new();
    for (loaded, graph) in sweeps.iter().zip(&graphs) {
        let mut packings = Vec::new();
        for p in &graph.packings {
            let done = packings_done.contains(&p.id);
            let cost = estimator.packing(&packing_work(p));
            let seconds: f64 = cost.values().sum();
            if !packing_index.contains_key(&p.id) {
                packing_index.insert(p.id.clone(), packing_index.len());
                scheduled.push(PlannedJob::Packing { cpu_seconds: seconds, done });
                if !done {
                    add_phases(&mut by_phase, &cost);
                }
            }
            packings.push(PackingPlanJson {
                id: p.id.clone(),
                seed: p.seed,
                n: p.system.n,
                done,
                cpu_seconds: if done { None } else { finite(seconds) },
            });
        }
        let mut tasks = Vec::new();
        // The inflations a run of this sweep shares (a process's: another sweep's run makes
        // its own).
        let mut inflations: BTreeSet<String> = BTreeSet::new();
        for t in &graph.tasks {
            let done = tasks_done.contains(&t.id);
            let work = task_work(t, packing_records.get(&t.packing_id));
            let mut cost = estimator.task(&work);
            // A shared inflation is made by the first task of the sweep's run that needs it.
            if let Some(key) = &work.shared_inflation
                && !done
                && !inflations.insert(key.clone())
            {
                cost.insert(CostPhase::Inflate, 0.0);
            }
            let seconds: f64 = cost.values().sum();
            if scheduled_tasks.insert(t.id.clone()) {
                scheduled.push(PlannedJob::Task {
                    packing: packing_index[&t.packing_id],
                    cpu_seconds: seconds,
                    done,
                });
                if !done {
                    add_phases(&mut by_phase, &cost);
                }
            }
            tasks.push(TaskPlanJson {
                id: t.id.clone(),
                packing_id: t.packing_id.clone(),
                seed: t.seed,
                omega: t.omega,
                axes: t.axes.clone(),
                label: label(t),
                particle_steps: work.train_particle_steps + work.measure_particle_steps,
                done,
                cpu_seconds: if done { None } else { finite(seconds) },
            });
        }
        plans.push(SweepPlanJson {
            name: loaded.name(),
            file: loaded.path.clone(),
            packings,
            tasks,
        });
    }
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let asked = match (args.jobs, sweeps.first().map_or(0, |s| s.file.execution.jobs)) {
        (0, 0) => cores,
        (0, j) => j as usize,
        (j, _) => j,
    };
    let jobs = asked.min(kappa_runner::run::MAX_JOBS_PER_CORE * cores);
    let all = || plans.iter().flat_map(|p| &p.tasks);
    // Sums from +0 (an empty f64 sum is -0, printed as such).
    let particle_steps = all().map(|t| t.particle_steps).fold(0.0, |a, b| a + b);
    let to_do = all().filter(|t| !t.done).map(|t| t.particle_steps).fold(0.0, |a, b| a + b);
    let cpu_to_do = finite(by_phase.values().fold(0.0, |a, b| a + b));
    let load_average: Option<f64> = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()));
    let stored = |r: Rate| matches!(r.source, RateSource::Stored(_));
    let rates = [estimator.measure_drive, estimator.train_drive, estimator.fire];
    let source = match (rates.iter().all(|r| stored(*r)) && packings_with_cost > 0, rates.iter().any(|r| stored(*r))) {
        (true, _) => "stored",
        (false, true) => "stored and this machine",
        (false, false) => "this machine",
    };
    let plan = PlanJson {
        results: dir,
        tasks: all().count(),
        tasks_done: all().filter(|t| t.done).count(),
        particle_steps,
        particle_steps_to_do: to_do,
        particle_steps_per_s: finite(estimator.measure_drive.per_cpu_second),
        seconds_to_do: cpu_to_do,
        cpu_seconds_to_do: cpu_to_do,
        cpu_seconds_to_do_by_phase: by_phase.iter().map(|(p, s)| (p.name(), finite(*s))).collect(),
        jobs,
        cores,
        wall_seconds_to_do: finite(kappa_runner::estimate::wall_seconds(&scheduled, jobs, cores as f64)),
        load_average,
        wall_seconds_to_do_at_load: load_average.and_then(|load| {
            finite(kappa_runner::estimate::wall_seconds(
                &scheduled,
                jobs,
                kappa_runner::estimate::cores_left(cores, jobs, load),
            ))
        }),
        calibration: CalibrationJson {
            source,
            tasks_with_cost,
            packings_with_cost,
            measure: estimator.measure_drive.into(),
            train: estimator.train_drive.into(),
            fire: estimator.fire.into(),
        },
        sweeps: plans,
    };
    if args.json {
        return output::print_json(&plan);
    }
    output::print(&render(&plan))
}

/// Adds a job's CPU seconds per phase to the totals.
fn add_phases(totals: &mut BTreeMap<CostPhase, f64>, job: &BTreeMap<CostPhase, f64>) {
    for (phase, s) in job {
        *totals.entry(*phase).or_default() += s;
    }
}

/// The plan for a person.
fn render(plan: &PlanJson) -> String {
    let state = |done: bool, seconds: Option<f64>| {
        if done {
            "done".to_owned()
        } else {
            format!("to do, ~{}", human_time(seconds.unwrap_or(f64::NAN)))
        }
    };
    let mut out = String::new();
    for p in &plan.sweeps {
        out.push_str(&format!("sweep {} -> {}\n", p.name, plan.results.display()));
        for k in &p.packings {
            out.push_str(&format!(
                "  packing {}  seed {:<6} N {}  {}\n",
                &k.id[..12],
                k.seed,
                k.n,
                state(k.done, k.cpu_seconds)
            ));
        }
        for t in &p.tasks {
            out.push_str(&format!(
                "  task    {}  {:<28} ~{:.2e} particle-steps  {}\n",
                &t.id[..12],
                t.label,
                t.particle_steps,
                state(t.done, t.cpu_seconds)
            ));
        }
    }
    out.push_str(&format!(
        "{} of {} tasks done; about {:.2e} particle-steps of driving to do of {:.2e}\n",
        plan.tasks_done, plan.tasks, plan.particle_steps_to_do, plan.particle_steps
    ));
    let phases = CostPhase::ALL
        .iter()
        .filter_map(|p| {
            plan.cpu_seconds_to_do_by_phase
                .get(p.name())
                .map(|s| format!("{} {}", p.name(), human_time(s.unwrap_or(f64::NAN))))
        })
        .collect::<Vec<_>>()
        .join(", ");
    out.push_str(&format!(
        "to do: about {} of CPU for one job ({})\n",
        human_time(plan.cpu_seconds_to_do.unwrap_or(f64::NAN)),
        if phases.is_empty() { "nothing".to_owned() } else { phases }
    ));
    out.push_str(&format!(
        "with {} job(s) at once on {} core(s): about {} of wall time on an otherwise idle machine\n",
        plan.jobs,
        plan.cores,
        human_time(plan.wall_seconds_to_do.unwrap_or(f64::NAN))
    ));
    if let (Some(load), Some(wall)) = (plan.load_average.filter(|l| *l > 0.5), plan.wall_seconds_to_do_at_load) {
        out.push_str(&format!(
            "at this machine's load now ({load:.1} other runnable threads, the cores shared evenly): about {}\n",
            human_time(wall)
        ));
    }
    let c = &plan.calibration;
    let rate = |r: &RateJson| {
        format!(
            "{} ({})",
            r.per_cpu_second.map_or_else(|| "unknown".to_owned(), |v| format!("{v:.2e}")),
            r.source
        )
    };
    let whence = match c.source {
        "stored" => format!(
            "the costs stored with {} finished task(s) and {} packing(s) in {}",
            c.tasks_with_cost,
            c.packings_with_cost,
            plan.results.display()
        ),
        "this machine" => format!(
            "this machine, measured now (no finished job in {} has a cost): a drive of 1000 disks, a packing of 240 with a moduli box of 200, minimizations assumed ({:.0} force evaluations at 1000 disks)",
            plan.results.display(),
            kappa_runner::estimate::assumed_evaluations(1000)
        ),
        _ => format!(
            "the costs of {} finished task(s) and {} packing(s) in {}, and this machine for the rest (measured now)",
            c.tasks_with_cost,
            c.packings_with_cost,
            plan.results.display()
        ),
    };
    out.push_str(&format!(
        "calibration: {whence}; per CPU second: measurement {} disk-steps, training {}, FIRE {} disk force evaluations\n",
        rate(&c.measure),
        rate(&c.train),
        rate(&c.fire)
    ));
    out
}

fn human_time(s: f64) -> String {
    if !s.is_finite() {
        return "unknown".into();
    }
    if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}
