//! `kappa plan`: the task graph, what is done, and the estimated cost.

use std::collections::BTreeMap;
use std::path::PathBuf;

use kappa_runner::store::Store;

use crate::exit::{Fail, Failure};
use crate::output;

use super::load::{label, target_sweeps};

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
