//! `[units] c_d`: the named conventions and a value, and what they do to identities.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use kappa_runner::backfill::{self, Added};
use kappa_runner::run::{RunEvent, RunOptions, collect_results, run};
use kappa_runner::store::JobKind;
use kappa_store::paths;
use kappa_sweep::schema::SoundSpeed;
use kappa_sweep::validate::parse;

fn graph(text: &str) -> kappa_sweep::TaskGraph {
    let loaded = parse(Path::new("t.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    kappa_sweep::expand(&loaded).unwrap()
}

fn with_units(units: &str) -> String {
    smoke_with(units)
}

fn ids(g: &kappa_sweep::TaskGraph) -> (Vec<String>, Vec<String>) {
    (
        g.packings.iter().map(|p| p.id.clone()).collect(),
        g.tasks.iter().map(|t| t.id.clone()).collect(),
    )
}

#[test]
fn relaxed_spelled_out_keeps_every_id_of_the_default() {
    assert_eq!(ids(&graph(&with_units("c_d = \"relaxed\""))), ids(&graph(&smoke_with(""))));
}

#[test]
fn affine_makes_new_tasks_on_the_same_packings() {
    let (packings, tasks) = ids(&graph(&smoke_with("")));
    let (affine_packings, affine_tasks) = ids(&graph(&with_units("c_d = \"affine\"")));
    assert_eq!(affine_packings, packings, "a packing stores every measured convention");
    assert!(affine_tasks.iter().all(|t| !tasks.contains(t)), "another unit is another drive frequency");
    assert_eq!(graph(&with_units("c_d = \"affine\"")).tasks[0].params.units.c_d, SoundSpeed::Affine);
}

#[test]
fn a_value_makes_new_packings_and_tasks_and_an_integer_is_a_value() {
    let (packings, tasks) = ids(&graph(&smoke_with("")));
    let (value_packings, value_tasks) = ids(&graph(&with_units("c_d = 45.0")));
    assert!(value_packings.iter().all(|p| !packings.contains(p)), "nothing is measured for a given c_d");
    assert!(value_tasks.iter().all(|t| !tasks.contains(t)));
    assert_eq!(ids(&graph(&with_units("c_d = 45"))), (value_packings, value_tasks));
}

#[test]
fn unknown_conventions_are_errors_that_say_what_is_allowed() {
    for (value, fragment) in [("\"afine\"", "annulus"), ("true", "a sound speed")] {
        let e = parse(Path::new("u.toml"), &with_units(&format!("c_d = {value}"))).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("u.toml:") && text.contains("units.c_d") && text.contains(fragment),
            "{value}: {text}"
        );
    }
    let e = parse(Path::new("u.toml"), &with_units("c_d = -3.0")).unwrap_err().to_string();
    assert!(e.contains("units.c_d"), "{e}");
}

fn smoke_with(units: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../workflows/smoke.toml")).unwrap();
    text.replace("[units]\nmoduli_n = 200", &format!("[units]\nmoduli_n = 200\n{units}"))
        .replace("omega = [2.0, 4.0]\nseeds = 2", "omega = [2.0]\nseeds = 1")
}

fn run_quietly(loaded: &kappa_sweep::validate::LoadedSweep, dir: &Path) -> Vec<JobKind> {
    let started = std::sync::Mutex::new(Vec::new());
    let opts = RunOptions {
        results: dir.to_owned(),
        jobs: 1,
        retry_failed: false,
        stop: Arc::new(AtomicBool::new(false)),
    };
    let summary = run(loaded, &opts, &|e| {
        if let RunEvent::Started { kind, .. } = e {
            started.lock().unwrap().push(kind);
        }
    })
    .unwrap();
    assert_eq!(summary.tasks_failed, 0, "{summary:?}");
    started.into_inner().unwrap()
}

#[test]
fn an_affine_sweep_drives_at_the_affine_c_d_of_a_packing_the_relaxed_sweep_shares() {
    let dir = tempfile::tempdir().unwrap();
    let affine = parse(Path::new("smoke.toml"), &smoke_with("c_d = \"affine\"")).unwrap();
    assert_eq!(run_quietly(&affine, dir.path()), vec![JobKind::Packing, JobKind::Task]);
    let graph = kappa_sweep::expand(&affine).unwrap();
    let (packing, _, _) = kappa_store::read_packing(paths::packing_path(dir.path(), &graph.packings[0].id)).unwrap();
    let stored_affine = packing.units.affine.expect("a measured packing stores its affine moduli");
    assert!(
        stored_affine.c_d > packing.units.c_d,
        "affine {} relaxed {}",
        stored_affine.c_d,
        packing.units.c_d
    );
    let results = collect_results(&affine, dir.path()).unwrap();
    let result = results.values().next().unwrap();
    assert_eq!(result.result.c_d.to_bits(), stored_affine.c_d.to_bits(), "the task's unit is the affine c_d");

    // The relaxed sweep reuses the packing and runs its own task at the relaxed c_d.
    let relaxed = parse(Path::new("smoke.toml"), &smoke_with("")).unwrap();
    assert_eq!(run_quietly(&relaxed, dir.path()), vec![JobKind::Task]);
    let results = collect_results(&relaxed, dir.path()).unwrap();
    assert_eq!(results.values().next().unwrap().result.c_d.to_bits(), packing.units.c_d.to_bits());
}

#[test]
fn add_affine_restores_the_affine_moduli_of_an_old_packing_once_and_refuses_a_different_box() {
    let dir = tempfile::tempdir().unwrap();
    let loaded = parse(Path::new("smoke.toml"), &smoke_with("")).unwrap();
    run_quietly(&loaded, dir.path());
    let graph = kappa_sweep::expand(&loaded).unwrap();
    let path = paths::packing_path(dir.path(), &graph.packings[0].id);
    let (measured, provenance, params_json) = kappa_store::read_packing(&path).unwrap();
    // A packing as stored before the affine moduli were measured.
    let mut old = measured.clone();
    old.units.affine = None;
    kappa_store::write_packing(&path, &old, &provenance, &params_json).unwrap();
    assert_eq!(backfill::packing_files(dir.path()).unwrap(), vec![path.clone()]);

    let Added::Stored { c_d, relaxed, relaxed_drift } = backfill::add_affine(&path).unwrap() else {
        panic!("not added")
    };
    assert_eq!(relaxed_drift, Some(0.0), "the same box, measured again bit for bit");
    assert_eq!(relaxed.to_bits(), measured.units.c_d.to_bits());
    let (back, provenance_back, params_back) = kappa_store::read_packing(&path).unwrap();
    assert_eq!(back.units.affine, measured.units.affine, "the same affine moduli as measured with the packing");
    assert_eq!(c_d.to_bits(), measured.units.affine.unwrap().c_d.to_bits());
    assert!(back.units.affine_added.as_deref().unwrap().contains("kappa moduli --add-affine"));
    assert_eq!((back.state, provenance_back, params_back), (measured.state, provenance, params_json.clone()));
    assert_eq!(backfill::add_affine(&path).unwrap(), Added::Present, "idempotent");

    // A stored c_d that the box does not give back: refused, and the file is left as it was.
    let mut tampered = old.clone();
    tampered.units.c_d *= 1.01;
    kappa_store::write_packing(&path, &tampered, &kappa_store::read_packing(&path).unwrap().1, &params_json).unwrap();
    let e = backfill::add_affine(&path).unwrap_err().to_string();
    assert!(e.contains("differs from the stored") && e.contains("packing.h5"), "{e}");
    assert_eq!(kappa_store::read_packing(&path).unwrap().0.units.affine, None);
}

#[test]
fn an_annulus_sweep_stores_the_annulus_moduli_and_drives_at_their_c_d() {
    let dir = tempfile::tempdir().unwrap();
    let annulus = parse(Path::new("smoke.toml"), &smoke_with("c_d = \"annulus\"\nannulus_inflate = 0.3")).unwrap();
    run_quietly(&annulus, dir.path());
    let graph = kappa_sweep::expand(&annulus).unwrap();
    assert!(graph.packings[0].units.annulus, "c_d = \"annulus\" implies measuring it");
    let relaxed = kappa_sweep::expand(&parse(Path::new("smoke.toml"), &smoke_with("")).unwrap()).unwrap();
    assert_ne!(graph.packings[0].id, relaxed.packings[0].id, "a packing that holds more is another packing");
    let (packing, _, _) = kappa_store::read_packing(paths::packing_path(dir.path(), &graph.packings[0].id)).unwrap();
    let a = packing.units.annulus.expect("the annulus moduli are stored");
    assert_eq!(a.inflate, 0.3);
    // The annulus' c_d is the box's within the measurement's scatter at this small size.
    assert!(
        a.c_d > 0.5 * packing.units.c_d && a.c_d < 2.0 * packing.units.c_d,
        "annulus {a:?} box {}",
        packing.units.c_d
    );
    let results = collect_results(&annulus, dir.path()).unwrap();
    assert_eq!(results.values().next().unwrap().result.c_d.to_bits(), a.c_d.to_bits());
}

#[test]
fn add_annulus_gives_an_old_packing_what_the_packing_stage_would_have_stored() {
    let dir = tempfile::tempdir().unwrap();
    let relaxed = parse(Path::new("smoke.toml"), &smoke_with("")).unwrap();
    let annulus = parse(Path::new("smoke.toml"), &smoke_with("annulus = true\nannulus_inflate = 0.3")).unwrap();
    run_quietly(&relaxed, dir.path());
    run_quietly(&annulus, dir.path());
    let id = |l: &kappa_sweep::validate::LoadedSweep| kappa_sweep::expand(l).unwrap().packings[0].id.clone();
    let (old, new) = (paths::packing_path(dir.path(), &id(&relaxed)), paths::packing_path(dir.path(), &id(&annulus)));
    let measured = kappa_store::read_packing(&new).unwrap().0.units.annulus.expect("measured in the packing stage");
    assert!(matches!(backfill::add_annulus(&old, 0.3).unwrap(), Added::Stored { relaxed_drift: None, .. }));
    assert_eq!(
        kappa_store::read_packing(&old).unwrap().0.units.annulus,
        Some(measured),
        "the same state, the same measurement"
    );
    assert_eq!(backfill::add_annulus(&old, 0.3).unwrap(), Added::Present, "idempotent");
}
