//! Each sweep's plan (`kappa_store::plan`) from its task graph: written with the sweep's text
//! whenever the runner keeps it, and made from that text for a store that predates plans.

use std::path::Path;

use kappa_store::plan::{PLAN_FORMAT_VERSION, PlannedPacking, PlannedTask, SweepPlan, read_plan, sweep_names, sweep_text_path, write_plan};
use kappa_sweep::expand::{TaskGraph, expand};
use kappa_sweep::resolve::fit_settings;
use kappa_sweep::validate::parse;

use crate::context::RunError;
use crate::store::StoreError;

/// The plan of sweep `name` whose task graph is `graph`.
pub fn plan_of(name: &str, graph: &TaskGraph) -> SweepPlan {
    SweepPlan {
        format: PLAN_FORMAT_VERSION,
        name: name.to_owned(),
        packings: graph
            .packings
            .iter()
            .map(|p| PlannedPacking {
                id: p.id.clone(),
                seed: p.seed,
            })
            .collect(),
        tasks: graph
            .tasks
            .iter()
            .map(|t| PlannedTask {
                id: t.id.clone(),
                packing_id: t.packing_id.clone(),
                seed: t.seed,
                omega: t.omega,
                axes: t.axes.clone(),
                models: t.params.analysis.models.clone(),
                fit: fit_settings(&t.params.analysis),
            })
            .collect(),
        aggregates: graph.aggregates.clone(),
    }
}

/// The plans of every sweep the store at `root` keeps, in name order: each read from its
/// plan file, or, for a sweep kept before plans existed, made from its text and written
/// (where the store can be written; otherwise it is used as made).
pub fn ensure_plans(root: &Path) -> Result<Vec<SweepPlan>, RunError> {
    let mut plans = Vec::new();
    for name in sweep_names(root) {
        if let Some(plan) = read_plan(root, &name).map_err(|message| StoreError::Corrupt {
            path: kappa_store::plan::plan_path(root, &name),
            message,
        })? {
            plans.push(plan);
            continue;
        }
        let path = sweep_text_path(root, &name);
        let text = std::fs::read_to_string(&path).map_err(|source| StoreError::Io {
            op: "reading",
            path: path.clone(),
            source,
        })?;
        let file_name = format!("{name}.toml");
        let graph = expand(&parse(Path::new(&file_name), &text)?)?;
        let plan = plan_of(&name, &graph);
        let _ = write_plan(root, &plan);
        plans.push(plan);
    }
    Ok(plans)
}
