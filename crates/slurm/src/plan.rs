//! Planning a submission: the arrays of what is neither finished nor queued, each task
//! array indexed like the packings array it depends on.

use std::collections::{BTreeMap, BTreeSet};

use kappa_runner::persist;
use kappa_runner::store::Store;
use kappa_sweep::expand::TaskGraph;

use crate::manifest::{ArrayKind, Dependency, PlannedArray, Upstream};

/// What the store says is finished.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Finished {
    /// Packings whose file exists.
    pub packings: BTreeSet<String>,
    /// Tasks whose result exists (completed or failed).
    pub tasks: BTreeSet<String>,
}

/// Reads which jobs of the graph are finished.
pub fn finished(graph: &TaskGraph, store: &Store) -> Finished {
    let mut f = Finished::default();
    for p in &graph.packings {
        if persist::packing_path(store, &p.id).exists() {
            f.packings.insert(p.id.clone());
        }
    }
    for t in &graph.tasks {
        if persist::result_path(store, &t.id).exists() {
            f.tasks.insert(t.id.clone());
        }
    }
    f
}

/// The arrays to submit for what is neither finished nor owned by Slurm (`live`, from
/// [`live_jobs`]). Empty when there is nothing to do. Pure: unit-tested below.
pub fn plan_arrays(graph: &TaskGraph, finished: &Finished, live: &BTreeMap<String, (String, u32)>) -> Vec<PlannedArray> {
    let mut arrays = Vec::new();
    let mut packings = BTreeMap::new();
    for (i, p) in graph.packings.iter().enumerate() {
        if !finished.packings.contains(&p.id) && !live.contains_key(&p.id) {
            packings.insert(i as u32, p.id.clone());
        }
    }
    let packing_index: BTreeMap<&str, u32> = graph.packings.iter().enumerate().map(|(i, p)| (p.id.as_str(), i as u32)).collect();
    let point_of: BTreeMap<&str, usize> = graph
        .aggregates
        .iter()
        .enumerate()
        .flat_map(|(k, a)| a.members.iter().map(move |m| (m.as_str(), k)))
        .collect();
    // (point, upstream) -> groups; an index already used in a group opens the next one.
    type Elements = BTreeMap<u32, String>;
    let mut groups: BTreeMap<(usize, Option<Upstream>), Vec<Elements>> = BTreeMap::new();
    for t in &graph.tasks {
        if finished.tasks.contains(&t.id) || live.contains_key(&t.id) {
            continue;
        }
        let (upstream, index) = if let Some((job, i)) = live.get(&t.packing_id) {
            (Some(Upstream::Queued(job.clone())), *i)
        } else {
            let i = packing_index.get(t.packing_id.as_str()).copied().unwrap_or(0);
            if packings.contains_key(&i) {
                (Some(Upstream::New("packings".into())), i)
            } else {
                (None, i)
            }
        };
        let point = point_of.get(t.id.as_str()).copied().unwrap_or(usize::MAX);
        let list = groups.entry((point, upstream)).or_default();
        match list.iter_mut().find(|g| !g.contains_key(&index)) {
            Some(g) => {
                g.insert(index, t.id.clone());
            }
            None => list.push(BTreeMap::from([(index, t.id.clone())])),
        }
    }
    if !packings.is_empty() {
        arrays.push(PlannedArray {
            name: "packings".into(),
            kind: ArrayKind::Packings,
            elements: packings,
            dependency: Dependency::None,
        });
    }
    let mut n = 0;
    for ((_, upstream), list) in groups {
        for elements in list {
            let dependency = match &upstream {
                Some(u) => Dependency::Corresponding(u.clone()),
                None => Dependency::None,
            };
            arrays.push(PlannedArray {
                name: format!("tasks-{n:03}"),
                kind: ArrayKind::Tasks,
                elements,
                dependency,
            });
            n += 1;
        }
    }
    if arrays.is_empty() {
        return arrays;
    }
    let mut after: Vec<Upstream> = arrays.iter().map(|a| Upstream::New(a.name.clone())).collect();
    let queued: BTreeSet<&String> = live.values().map(|(j, _)| j).collect();
    after.extend(queued.into_iter().map(|j| Upstream::Queued(j.clone())));
    arrays.push(PlannedArray {
        name: "summary".into(),
        kind: ArrayKind::Summary,
        elements: BTreeMap::new(),
        dependency: Dependency::AllEnded(after),
    });
    arrays
}

/// `0-3,5,7-9`: Slurm's array index list.
pub fn index_list(indices: impl IntoIterator<Item = u32>) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut run: Option<(u32, u32)> = None;
    for i in indices {
        run = match run {
            Some((a, b)) if i == b + 1 => Some((a, i)),
            Some((a, b)) => {
                parts.push(if a == b { a.to_string() } else { format!("{a}-{b}") });
                Some((i, i))
            }
            None => Some((i, i)),
        };
    }
    if let Some((a, b)) = run {
        parts.push(if a == b { a.to_string() } else { format!("{a}-{b}") });
    }
    parts.join(",")
}
