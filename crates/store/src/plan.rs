//! `sweeps/<name>.plan.json`: what a sweep asks of the store, as the runner expanded it (its
//! packings, its protocol tasks with the settings their fits were made with, its points), so
//! that the store describes itself: the report reads this, never the sweep file.
//!
//! The runner writes it beside the sweep's text (`sweeps/<name>.toml`) whenever it keeps that
//! text; a store written before plans existed gets them from the runner on its next run or
//! `kappa status` or `kappa report`, from the sweep text it kept.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kappa_analysis::{FitSettings, ModelKind};
use serde::{Deserialize, Serialize};

use crate::summary::AggregateTask;

/// Directory of the sweeps a store ran (their text and their plans), under the results root.
pub const SWEEPS_DIR: &str = "sweeps";

/// Version of the plan file's layout.
pub const PLAN_FORMAT_VERSION: u32 = 1;

/// A prepared packing the sweep needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedPacking {
    /// Content id.
    pub id: String,
    /// Configuration seed.
    pub seed: u64,
}

/// A protocol task of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedTask {
    /// Content id.
    pub id: String,
    /// The packing it starts from.
    pub packing_id: String,
    /// Configuration seed.
    pub seed: u64,
    /// Dimensionless frequency `omega`.
    pub omega: f64,
    /// Further axis values, by parameter path.
    pub axes: BTreeMap<String, f64>,
    /// The models it fits, in order (`[analysis] models`).
    pub models: Vec<ModelKind>,
    /// The settings of its fits (`[analysis]`).
    pub fit: FitSettings,
}

/// One sweep's plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// [`PLAN_FORMAT_VERSION`].
    pub format: u32,
    /// The sweep's name (`sweeps/<name>.toml`).
    pub name: String,
    /// Its packings, by seed.
    pub packings: Vec<PlannedPacking>,
    /// Its tasks, seed-major then in axis order.
    pub tasks: Vec<PlannedTask>,
    /// Its points, in axis order.
    pub aggregates: Vec<AggregateTask>,
}

/// `<root>/sweeps/<name>.toml`: the text of sweep `name` as the store keeps it.
pub fn sweep_text_path(root: &Path, name: &str) -> PathBuf {
    root.join(SWEEPS_DIR).join(format!("{name}.toml"))
}

/// `<root>/sweeps/<name>.plan.json`: the plan of sweep `name`.
pub fn plan_path(root: &Path, name: &str) -> PathBuf {
    root.join(SWEEPS_DIR).join(format!("{name}.plan.json"))
}

/// The names of the sweeps a store keeps the text of (`sweeps/*.toml`), in name order.
pub fn sweep_names(root: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root.join(SWEEPS_DIR))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

/// Reads the plan of sweep `name`; `Ok(None)` when the store has none (written before plans).
pub fn read_plan(root: &Path, name: &str) -> Result<Option<SweepPlan>, String> {
    let path = plan_path(root, name);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("reading {}: {e}", path.display())),
    };
    let plan: SweepPlan = serde_json::from_str(&text).map_err(|e| format!("{}: not a sweep plan: {e}", path.display()))?;
    if plan.format > PLAN_FORMAT_VERSION {
        return Err(format!(
            "{}: plan format {}; this kappa reads format {PLAN_FORMAT_VERSION} (upgrade kappa)",
            path.display(),
            plan.format
        ));
    }
    Ok(Some(plan))
}

/// Writes the plan of its sweep atomically.
pub fn write_plan(root: &Path, plan: &SweepPlan) -> Result<(), crate::StoreError> {
    let text = serde_json::to_string_pretty(plan).expect("a plan always serializes");
    crate::write_atomic(plan_path(root, &plan.name), text.as_bytes())
}
