//! `kappa status`: the state of a sweep's jobs, from the store's index.

use std::collections::BTreeMap;
use std::path::PathBuf;

use kappa_protocol::cost::{CostPhase, JobCost};
use kappa_runner::store::{JobKind, JobStatus, Store};

use crate::exit::{Fail, Failure, failure};
use crate::output;

use super::load::{load, results_dir};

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

fn status_dir(args: &StatusArgs) -> anyhow::Result<PathBuf> {
    if args.target.is_dir() {
        return Ok(args.target.clone());
    }
    let loaded = load(&args.target)?;
    Ok(results_dir(&loaded, &args.results))
}

/// Who holds a running job, in `--json` output.
#[derive(serde::Serialize)]
pub(super) struct HolderJson {
    pub(super) pid: u32,
    pub(super) host: String,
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
    /// What the finished jobs cost, summed (null when none has a stored cost).
    cost: Option<CostJson>,
    jobs: Vec<JobJson>,
}

/// The finished jobs' costs, summed over jobs and per phase.
#[derive(serde::Serialize)]
struct CostJson {
    jobs_with_cost: usize,
    /// Finished jobs stored before costs were kept.
    jobs_without_cost: usize,
    wall_seconds: Option<f64>,
    cpu_seconds: Option<f64>,
    particle_steps: u64,
    force_evaluations: u64,
    phases: BTreeMap<&'static str, PhaseCostJson>,
}

#[derive(serde::Serialize)]
struct PhaseCostJson {
    wall_seconds: Option<f64>,
    cpu_seconds: Option<f64>,
    particle_steps: u64,
    force_evaluations: Option<u64>,
}

/// One job's cost, in `--json` output.
#[derive(serde::Serialize)]
struct JobCostJson {
    sessions: u32,
    wall_seconds: Option<f64>,
    cpu_seconds: Option<f64>,
}

/// A finite number, else `None` (JSON has no NaN).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl CostJson {
    fn of(total: &JobCost, with: usize, without: usize) -> Self {
        Self {
            jobs_with_cost: with,
            jobs_without_cost: without,
            wall_seconds: finite(total.wall_seconds),
            cpu_seconds: finite(total.cpu_seconds()),
            particle_steps: total.particle_steps(),
            force_evaluations: total.force_evaluations(),
            phases: total
                .phases
                .iter()
                .map(|(p, c)| {
                    (
                        p.name(),
                        PhaseCostJson {
                            wall_seconds: finite(c.wall_seconds),
                            cpu_seconds: finite(c.cpu_seconds),
                            particle_steps: c.particle_steps,
                            force_evaluations: c.force_evaluations,
                        },
                    )
                })
                .collect(),
        }
    }

    /// Two lines for a person: the totals, then each phase's wall and CPU seconds.
    fn render(&self) -> String {
        let s = |x: Option<f64>| x.map_or_else(|| "—".to_owned(), |v| format!("{v:.1}"));
        let mut out = format!(
            "cost of {} finished job(s): {} s wall (summed over jobs), {} s CPU, {:.3e} particle-steps of driving, {:.3e} FIRE force evaluations",
            self.jobs_with_cost,
            s(self.wall_seconds),
            s(self.cpu_seconds),
            self.particle_steps as f64,
            self.force_evaluations as f64
        );
        if self.jobs_without_cost > 0 {
            out.push_str(&format!(" ({} more stored before costs were kept: —)", self.jobs_without_cost));
        }
        let phases: Vec<String> = CostPhase::ALL
            .iter()
            .filter_map(|p| {
                self.phases
                    .get(p.name())
                    .map(|c| format!("{} {} / {}", p.name(), s(c.wall_seconds), s(c.cpu_seconds)))
            })
            .collect();
        out.push_str(&format!("\n  per phase, wall / CPU s: {}\n", phases.join(", ")));
        out
    }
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
    /// A finished job's stored cost (null while unfinished, or stored before costs were kept).
    cost: Option<JobCostJson>,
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
    let (mut total, mut with_cost, mut without_cost) = (JobCost::default(), 0, 0);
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
        // A finished job's cost, from its file (verified above); none in files from before.
        let cost = if matches!(e.status, JobStatus::Done | JobStatus::Failed) {
            let path = match e.kind {
                JobKind::Task => kappa_runner::persist::result_path(&store, id),
                JobKind::Packing => kappa_runner::persist::packing_path(&store, id),
            };
            match kappa_store::read_cost_of(&path) {
                Ok(Some(c)) => {
                    total.add(&c);
                    with_cost += 1;
                    Some(c)
                }
                Ok(None) => {
                    without_cost += 1;
                    None
                }
                Err(e) => {
                    eprintln!("note: the cost in {} could not be read: {e}", path.display());
                    without_cost += 1;
                    None
                }
            }
        } else {
            None
        };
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
            cost: cost.map(|c| JobCostJson {
                sessions: c.sessions,
                wall_seconds: finite(c.wall_seconds),
                cpu_seconds: finite(c.cpu_seconds()),
            }),
        });
    }
    let status = StatusJson {
        results: dir,
        total: counts.values().sum(),
        counts,
        unverified,
        cost: (with_cost > 0).then(|| CostJson::of(&total, with_cost, without_cost)),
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
    let cost = match &status.cost {
        Some(c) => c.render(),
        None if without_cost > 0 => format!("cost: — ({without_cost} finished job(s), stored before costs were kept)\n"),
        None => String::new(),
    };
    output::print(&format!(
        "{}: {} jobs: {summary}{unverified}\n{cost}{lines}",
        status.results.display(),
        status.total
    ))
}
