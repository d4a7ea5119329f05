//! Unit tests of the planning and the merged view.

use std::collections::BTreeMap;
use std::path::Path;

use kappa_runner::store::JobStatus;
use kappa_sweep::expand::{TaskGraph, expand};

use crate::{
    ArrayKind, Dependency, Finished, JobView, PlannedArray, SlurmState, StoreFacts, Upstream, index_list, merge_view, parse_sacct, parse_squeue, plan_arrays,
};

#[test]
fn index_lists_compress_runs() {
    assert_eq!(index_list([0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
    assert_eq!(index_list([4]), "4");
    assert_eq!(index_list([]), "");
}

fn smoke_graph() -> TaskGraph {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../workflows/smoke.toml")).unwrap();
    expand(&kappa_sweep::validate::parse(Path::new("smoke.toml"), &text).unwrap()).unwrap()
}

#[test]
fn a_plan_ties_each_task_to_its_own_packing_and_skips_what_slurm_owns() {
    let g = smoke_graph();
    let plan = plan_arrays(&g, &Finished::default(), &BTreeMap::new());
    let names: Vec<&str> = plan.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["packings", "tasks-000", "tasks-001", "summary"]);
    for a in &plan[1..3] {
        assert_eq!(a.dependency, Dependency::Corresponding(Upstream::New("packings".into())));
        for (i, id) in &a.elements {
            let t = g.tasks.iter().find(|t| &t.id == id).unwrap();
            assert_eq!(g.packings[*i as usize].id, t.packing_id, "element i runs on the packing of element i");
        }
    }
    // Packing 1 queued in an earlier submission as element 7; packing 0 done; one task done.
    let mut fin = Finished::default();
    fin.packings.insert(g.packings[0].id.clone());
    fin.tasks.insert(g.tasks[0].id.clone());
    let live = BTreeMap::from([(g.packings[1].id.clone(), ("41".to_owned(), 7))]);
    let plan = plan_arrays(&g, &fin, &live);
    assert!(plan.iter().all(|a| a.kind != ArrayKind::Packings), "nothing left to pack");
    let tasks: Vec<&PlannedArray> = plan.iter().filter(|a| a.kind == ArrayKind::Tasks).collect();
    assert_eq!(tasks.iter().map(|a| a.elements.len()).sum::<usize>(), 3);
    for a in &tasks {
        for (i, id) in &a.elements {
            let t = g.tasks.iter().find(|t| &t.id == id).unwrap();
            if t.packing_id == g.packings[1].id {
                assert_eq!((*i, &a.dependency), (7, &Dependency::Corresponding(Upstream::Queued("41".into()))));
            } else {
                assert_eq!(a.dependency, Dependency::None);
            }
        }
    }
    let Some(PlannedArray {
        dependency: Dependency::AllEnded(after),
        ..
    }) = plan.last()
    else {
        panic!("summary last")
    };
    assert!(after.contains(&Upstream::Queued("41".into())));
    // Everything finished or queued: nothing at all.
    let mut all: BTreeMap<String, (String, u32)> = g.tasks.iter().enumerate().map(|(i, t)| (t.id.clone(), ("50".to_owned(), i as u32))).collect();
    all.extend(live);
    assert!(plan_arrays(&g, &fin, &all).is_empty());
}

#[test]
fn squeue_and_sacct_lines_parse() {
    let q = parse_squeue("12|0|RUNNING|None\n12|1|PENDING|Dependency\n14|N/A|PENDING|Priority\nbad\n");
    assert_eq!(q[&("12".into(), Some(0))], SlurmState::Running);
    assert_eq!(q[&("12".into(), Some(1))], SlurmState::Queued("PENDING (Dependency)".into()));
    assert!(q[&("14".into(), None)].is_live());
    let a = parse_sacct("12_0|COMPLETED|0:0\n12_1|CANCELLED by 0|0:15\n12_[2-4]|PENDING|0:0\n13|TIMEOUT|0:0\n");
    assert_eq!(
        a[&("12".into(), Some(1))],
        SlurmState::Ended {
            state: "CANCELLED".into(),
            exit_code: "0:15".into()
        }
    );
    assert_eq!(a.len(), 3);
}

#[test]
fn merge_prefers_the_store_for_completion_and_slurm_for_the_queue() {
    let done = StoreFacts {
        finished: Some(None),
        ..Default::default()
    };
    assert_eq!(merge_view(&done, Some(&SlurmState::Running)), JobView::Done);
    let fresh = StoreFacts::default();
    assert_eq!(merge_view(&fresh, None), JobView::Pending);
    assert_eq!(
        merge_view(&fresh, Some(&SlurmState::Queued("PENDING".into()))),
        JobView::Queued("PENDING".into())
    );
    assert_eq!(merge_view(&fresh, Some(&SlurmState::Running)), JobView::Running);
    let oom = SlurmState::Ended {
        state: "OUT_OF_MEMORY".into(),
        exit_code: "0:125".into(),
    };
    assert!(matches!(merge_view(&fresh, Some(&oom)), JobView::Failed(m) if m.contains("OUT_OF_MEMORY")));
    let running = StoreFacts {
        index: Some((JobStatus::Running, None)),
        ..Default::default()
    };
    assert!(
        matches!(merge_view(&running, Some(&SlurmState::Ended { state: "TIMEOUT".into(), exit_code: "0:0".into() })), JobView::Stale(Some(m)) if m.contains("TIMEOUT"))
    );
    assert_eq!(
        merge_view(
            &StoreFacts {
                claimed: true,
                ..running.clone()
            },
            None
        ),
        JobView::Running
    );
    let stopped = StoreFacts {
        index: Some((JobStatus::Interrupted, None)),
        ..Default::default()
    };
    assert_eq!(merge_view(&stopped, None), JobView::Interrupted);
    let failed = StoreFacts {
        index: Some((JobStatus::Failed, Some("NaN".into()))),
        ..Default::default()
    };
    assert_eq!(merge_view(&failed, None), JobView::Failed("NaN".into()));
}
