//! From a validated sweep file to points (one per combination of axis values) and to the
//! task graph: one packing per seed, one protocol task per point, one aggregation per point
//! without its seed.

use std::collections::BTreeMap;

use kappa_protocol::ProtocolParams;
use serde::Serialize;

use crate::error::{SweepError, SweepErrors};
use crate::id::content_id;
use crate::loaded::LoadedSweep;
use crate::point::check_point;
use crate::schema::{Analysis, Packing, SoundSpeed, System, Units};

/// A value of one dimension of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AxisValue {
    Seed(u64),
    Number(f64),
}

/// A point's aggregation while the graph is built: `omega`, its further axes, its
/// parameters and its members' task ids.
type Group = (f64, BTreeMap<String, f64>, PointParams, Vec<String>);

pub use crate::point::{PointParams, axis_paths, check_axis_path};

/// One combination of axis values.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Configuration seed.
    pub seed: u64,
    /// Dimensionless frequency `omega`.
    pub omega: f64,
    /// Values of the further axes, by path.
    pub axes: BTreeMap<String, f64>,
    /// The resolved parameters.
    pub params: PointParams,
}

/// Preparing one seed's packing and measuring its moduli.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PackingTask {
    /// Content id of the packing (system, packing, seed).
    pub id: String,
    /// Content id of the moduli measurement (packing id, units).
    pub moduli_id: String,
    /// The seed.
    pub seed: u64,
    /// The material.
    pub system: System,
    /// Preparation.
    pub packing: Packing,
    /// Units.
    pub units: Units,
}

/// One (seed, omega, ...) protocol task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolTask {
    /// Content id.
    pub id: String,
    /// The packing it starts from.
    pub packing_id: String,
    /// The seed.
    pub seed: u64,
    /// Dimensionless frequency.
    pub omega: f64,
    /// Further axis values.
    pub axes: BTreeMap<String, f64>,
    /// Resolved parameters.
    pub params: PointParams,
}

/// The ensemble of one point over its seeds (the summary groups results by it).
pub use kappa_store::AggregateTask;

/// The whole graph, in a deterministic order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskGraph {
    /// Packings, by seed.
    pub packings: Vec<PackingTask>,
    /// Protocol tasks, seed-major then in axis order.
    pub tasks: Vec<ProtocolTask>,
    /// Aggregations, in axis order.
    pub aggregates: Vec<AggregateTask>,
}

#[derive(Serialize)]
struct PackingKey<'a> {
    seed: u64,
    system: &'a System,
    packing: &'a Packing,
    units: &'a Units,
}

#[derive(Serialize)]
struct ModuliKey<'a> {
    packing: &'a str,
    units: &'a Units,
}

#[derive(Serialize)]
struct TaskKey<'a> {
    packing: &'a str,
    omega: f64,
    units: &'a Units,
    protocol: &'a ProtocolParams,
    analysis: &'a Analysis,
}

/// What a static task's result depends on besides its packing (`used_by_static`).
#[derive(Serialize)]
struct StaticKey {
    inflate: f64,
    fire_round_off: f64,
    /// Left out at 0, as in the protocol's own serialization (the ids of before).
    #[serde(skip_serializing_if = "is_zero")]
    fire_plateau_checks: u64,
    bands: u32,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

#[derive(Serialize)]
struct AggregateKey<'a> {
    omega: f64,
    params: &'a PointParams,
    members: &'a [String],
}

fn apply_override(params: &PointParams, path: &str, value: f64) -> Result<PointParams, String> {
    let mut v = serde_json::to_value(params).map_err(|e| e.to_string())?;
    let pointer = format!("/{}", path.replace('.', "/"));
    let slot = v.pointer_mut(&pointer).ok_or_else(|| format!("no parameter `{path}`"))?;
    *slot = if slot.is_u64() || slot.is_i64() {
        if value.fract() != 0.0 || value < 0.0 || value > u32::MAX as f64 {
            return Err(format!("`{path}` takes non-negative integers, not {value}"));
        }
        serde_json::Value::from(value as u64)
    } else {
        serde_json::Value::from(value)
    };
    serde_json::from_value(v).map_err(|e| format!("`{path}` = {value}: {e}"))
}

/// The points of the sweep, seed-major, then `omega`, then the further axes in path order.
pub fn points(loaded: &LoadedSweep) -> Result<Vec<Point>, SweepErrors> {
    let f = &loaded.file;
    let base = PointParams {
        system: f.system.clone(),
        packing: f.packing.clone(),
        units: f.units.clone(),
        protocol: f.protocol.clone(),
        analysis: f.analysis.clone(),
        experiment: f.experiment,
    };
    // Each dimension is a list of assignments; a zip group is one dimension.
    let mut names: Vec<String> = vec!["seeds".into(), "omega".into()];
    names.extend(f.sweep.axes.keys().cloned());
    let values_of = |name: &str| -> Vec<AxisValue> {
        match name {
            "seeds" => f.sweep.seeds.values().into_iter().map(AxisValue::Seed).collect(),
            // A static experiment's one point per combination stands at omega = 0, its limit.
            "omega" if !f.experiment.is_dynamic() => vec![AxisValue::Number(0.0)],
            "omega" => f.sweep.omega.values().into_iter().map(AxisValue::Number).collect(),
            other => f
                .sweep
                .axes
                .get(other)
                .map(|a| a.values())
                .unwrap_or_default()
                .into_iter()
                .map(AxisValue::Number)
                .collect(),
        }
    };
    let mut dims: Vec<Vec<Vec<(String, AxisValue)>>> = Vec::new();
    let mut placed = std::collections::BTreeSet::new();
    for name in &names {
        if placed.contains(name) {
            continue;
        }
        let group: Vec<String> = f.sweep.zip.iter().find(|g| g.contains(name)).cloned().unwrap_or_else(|| vec![name.clone()]);
        let cols: Vec<Vec<AxisValue>> = group.iter().map(|g| values_of(g)).collect();
        let len = cols.iter().map(Vec::len).min().unwrap_or(0);
        dims.push((0..len).map(|i| group.iter().zip(&cols).map(|(g, c)| (g.clone(), c[i])).collect()).collect());
        placed.extend(group);
    }
    let mut out = Vec::new();
    let mut errors: BTreeMap<(String, String), SweepError> = BTreeMap::new();
    let mut index = vec![0usize; dims.len()];
    if dims.iter().any(Vec::is_empty) {
        return Ok(out);
    }
    loop {
        let mut seed = 0;
        let mut omega = 0.0;
        let mut axes = BTreeMap::new();
        let mut params = base.clone();
        let mut bad = false;
        for (d, &i) in dims.iter().zip(&index) {
            for (name, value) in &d[i] {
                let value = match (name.as_str(), *value) {
                    (_, AxisValue::Seed(s)) => {
                        seed = s;
                        continue;
                    }
                    ("omega", AxisValue::Number(w)) => {
                        omega = w;
                        continue;
                    }
                    (_, AxisValue::Number(v)) => v,
                };
                let path = name.as_str();
                axes.insert(path.to_owned(), value);
                match apply_override(&params, path, value) {
                    Ok(p) => params = p,
                    Err(msg) => {
                        let key = format!("sweep.axes.{path}");
                        errors.entry((key.clone(), msg.clone())).or_insert_with(|| loaded.error(&key, msg, None));
                        bad = true;
                    }
                }
            }
        }
        if !bad {
            for p in check_point(&params) {
                // A problem in a parameter that an axis sets points at the axis.
                let at = if axes.contains_key(&p.path) {
                    format!("sweep.axes.{}", p.path)
                } else {
                    p.path.clone()
                };
                let message = if axes.contains_key(&p.path) {
                    format!("{} (at axis value {})", p.message, axes[&p.path])
                } else {
                    p.message.clone()
                };
                errors
                    .entry((at.clone(), p.message.clone()))
                    .or_insert_with(|| loaded.error(&at, message, p.help.clone()));
            }
            out.push(Point { seed, omega, axes, params });
        }
        // Odometer over the dimensions, last fastest.
        let mut d = dims.len();
        loop {
            if d == 0 {
                if errors.is_empty() {
                    return Ok(out);
                }
                return Err(SweepErrors {
                    errors: errors.into_values().collect(),
                });
            }
            d -= 1;
            index[d] += 1;
            if index[d] < dims[d].len() {
                break;
            }
            index[d] = 0;
        }
    }
}

/// The task graph of a validated sweep.
pub fn expand(loaded: &LoadedSweep) -> Result<TaskGraph, SweepErrors> {
    let pts = points(loaded)?;
    let mut packings: Vec<PackingTask> = Vec::new();
    let mut tasks = Vec::new();
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    let mut group_order = Vec::new();
    for p in pts {
        // The packing file also holds the moduli, so [units] is part of its identity; not
        // the convention a task takes from them (every measured one is stored).
        let packing_units = Units {
            c_d: p.params.units.c_d.packing_key(),
            annulus: p.params.units.annulus || p.params.units.c_d == SoundSpeed::Annulus,
            ..p.params.units.clone()
        };
        let packing_id = content_id(
            "packing",
            &PackingKey {
                seed: p.seed,
                system: &p.params.system,
                packing: &p.params.packing,
                units: &packing_units,
            },
        );
        if !packings.iter().any(|k| k.id == packing_id) {
            let moduli_id = content_id(
                "moduli",
                &ModuliKey {
                    packing: &packing_id,
                    units: &packing_units,
                },
            );
            packings.push(PackingTask {
                id: packing_id.clone(),
                moduli_id,
                seed: p.seed,
                system: p.params.system.clone(),
                packing: p.params.packing.clone(),
                units: packing_units,
            });
        }
        let id = if p.params.experiment.is_dynamic() {
            content_id(
                "task",
                &TaskKey {
                    packing: &packing_id,
                    omega: p.omega,
                    units: &p.params.units,
                    protocol: &p.params.protocol,
                    analysis: &p.params.analysis,
                },
            )
        } else {
            content_id(
                "static",
                &(
                    &packing_id,
                    StaticKey {
                        inflate: p.params.protocol.inflate,
                        fire_round_off: p.params.protocol.fire_round_off,
                        fire_plateau_checks: p.params.protocol.fire_plateau_checks,
                        bands: p.params.analysis.bands,
                    },
                ),
            )
        };
        let group_key = serde_json::to_string(&(p.omega, &p.axes, &p.params)).expect("serializable");
        let entry = groups.entry(group_key.clone()).or_insert_with(|| {
            group_order.push(group_key.clone());
            (p.omega, p.axes.clone(), p.params.clone(), Vec::new())
        });
        entry.3.push(id.clone());
        tasks.push(ProtocolTask {
            id,
            packing_id,
            seed: p.seed,
            omega: p.omega,
            axes: p.axes,
            params: p.params,
        });
    }
    // Aggregations in the order their first member appeared.
    let aggregates = group_order
        .into_iter()
        .map(|k| {
            let (omega, axes, params, members) = groups.remove(&k).expect("present");
            let id = content_id(
                "aggregate",
                &AggregateKey {
                    omega,
                    params: &params,
                    members: &members,
                },
            );
            AggregateTask { id, omega, axes, members }
        })
        .collect();
    Ok(TaskGraph { packings, tasks, aggregates })
}
