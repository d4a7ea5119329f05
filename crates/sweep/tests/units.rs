//! `[units] c_d`: the named conventions and a value, and what they do to identities.

use std::path::Path;

use kappa_sweep::schema::SoundSpeed;
use kappa_sweep::validate::parse;

const BASE: &str = r#"
version = 1
name = "t"

[system]
n = 500
phi = 0.88

[protocol]
blocks = 2
train_cycles = 3

[sweep]
omega = [1.9, 4.44]
seeds = 2
"#;

fn graph(text: &str) -> kappa_sweep::TaskGraph {
    let loaded = parse(Path::new("t.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    kappa_sweep::expand(&loaded).unwrap()
}

fn with_units(units: &str) -> String {
    format!("{BASE}\n[units]\n{units}\n")
}

fn ids(g: &kappa_sweep::TaskGraph) -> (Vec<String>, Vec<String>) {
    (g.packings.iter().map(|p| p.id.clone()).collect(), g.tasks.iter().map(|t| t.id.clone()).collect())
}

#[test]
fn relaxed_spelled_out_keeps_every_id_of_the_default() {
    assert_eq!(ids(&graph(&with_units("c_d = \"relaxed\""))), ids(&graph(BASE)));
}

#[test]
fn affine_makes_new_tasks_on_the_same_packings() {
    let (packings, tasks) = ids(&graph(BASE));
    let (affine_packings, affine_tasks) = ids(&graph(&with_units("c_d = \"affine\"")));
    assert_eq!(affine_packings, packings, "a packing stores every measured convention");
    assert!(affine_tasks.iter().all(|t| !tasks.contains(t)), "another unit is another drive frequency");
    assert_eq!(graph(&with_units("c_d = \"affine\"")).tasks[0].params.units.c_d, SoundSpeed::Affine);
}

#[test]
fn a_value_makes_new_packings_and_tasks_and_an_integer_is_a_value() {
    let (packings, tasks) = ids(&graph(BASE));
    let (value_packings, value_tasks) = ids(&graph(&with_units("c_d = 45.0")));
    assert!(value_packings.iter().all(|p| !packings.contains(p)), "nothing is measured for a given c_d");
    assert!(value_tasks.iter().all(|t| !tasks.contains(t)));
    assert_eq!(ids(&graph(&with_units("c_d = 45"))), (value_packings, value_tasks));
}

#[test]
fn unknown_and_annulus_conventions_are_errors_that_say_what_is_allowed() {
    for (value, fragment) in [("\"afine\"", "relaxed"), ("\"annulus\"", "kappa moduli --packing"), ("true", "a sound speed")] {
        let e = parse(Path::new("u.toml"), &with_units(&format!("c_d = {value}"))).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("u.toml:") && text.contains("units.c_d") && text.contains(fragment), "{value}: {text}");
    }
    let e = parse(Path::new("u.toml"), &with_units("c_d = -3.0")).unwrap_err().to_string();
    assert!(e.contains("units.c_d"), "{e}");
}
