//! `kappa explain`: why a task or packing is, or is not, considered done.

use std::collections::BTreeMap;
use std::path::PathBuf;

use kappa_runner::store::{JobKind, Store};
use kappa_sweep::validate::LoadedSweep;

use crate::exit::{Fail, Failure, failure};
use crate::output;

use super::load::target_sweeps;
use super::status::HolderJson;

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
