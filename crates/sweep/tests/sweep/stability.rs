//! `kappa check` used to accept a time step that `kappa run` then refused: the simulator's
//! stability bound was first met when a packing or its first task started. The check now
//! holds `dt` (given or the defaults) to that bound on probe packings.

use std::path::Path;

use kappa_sim::{SimError, SimParams, Simulation, contact_time, default_time_step, prepare_packing};
use kappa_sweep::resolve::{packing_params, sim_params};
use kappa_sweep::stability::probe;
use kappa_sweep::validate::parse;

use crate::BASE;

/// The bound `check` holds the packings of `text` to.
fn bound(text: &str) -> f64 {
    let without_dt = parse(Path::new("t.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    let g = kappa_sweep::expand(&without_dt).unwrap();
    let seeds: Vec<u64> = g.packings.iter().map(|p| p.seed).collect();
    probe(&g.packings[0], &seeds).expect("a probe").limit()
}

#[test]
fn a_dt_above_the_bound_fails_check_at_its_key_naming_the_bound() {
    let limit = bound(BASE);
    let text = BASE.replace("phi = 0.88", "phi = 0.88\ndt = 0.01");
    let e = parse(Path::new("bad.toml"), &text).unwrap_err();
    assert_eq!(e.errors.len(), 1, "{e}");
    let e = &e.errors[0];
    assert_eq!((e.key.as_str(), e.line, e.column), ("system.dt", 8, 6), "{e}");
    let shown = format!("{limit:.4e}");
    assert!(e.to_string().starts_with("bad.toml:8:6: system.dt: dt = 0.01 is not below"), "{e}");
    assert!(
        e.message.contains(&shown) && e.help.as_deref().is_some_and(|h| h.contains("below")),
        "{shown} in {e} ({:?})",
        e.help
    );
}

#[test]
fn a_dt_on_an_axis_fails_at_the_axis_naming_the_value() {
    let text = BASE.replace("seeds = 3", "seeds = 3\n[sweep.axes]\n\"system.dt\" = [1e-4, 0.02]");
    let e = parse(Path::new("bad.toml"), &text).unwrap_err();
    assert_eq!(e.errors.len(), 1, "only 0.02 is refused: {e}");
    assert_eq!((e.errors[0].key.as_str(), e.errors[0].line), ("sweep.axes.system.dt", 17), "{e}");
    assert!(e.errors[0].message.starts_with("dt = 0.02 is not below"), "{e}");
    // Another axis of the geometry is named.
    let text = text.replace("[1e-4, 0.02]", "[1e-4, 0.02]\n\"system.phi\" = [0.86, 0.88]");
    let e = parse(Path::new("bad.toml"), &text).unwrap_err();
    assert_eq!(e.errors.len(), 2, "{e}");
    assert!(e.errors.iter().all(|e| e.message.contains("(at system.phi = 0.8")), "{e}");
}

/// Never accepts what run refuses: the bound is below that of every packing a run prepares,
/// for the probed seeds and the others, and a dt just below it runs.
#[test]
fn the_bound_is_below_every_packings_own_and_a_dt_under_it_runs() {
    let base = BASE
        .replace("n = 500", "n = 240")
        .replace("phi = 0.88", "phi = 0.9")
        .replace("seeds = 3", "seeds = 6");
    let limit = bound(&base);
    let text = base.replace("phi = 0.9", &format!("phi = 0.9\ndt = {}", 0.99 * limit));
    let loaded = parse(Path::new("t.toml"), &text).unwrap_or_else(|e| panic!("just below the bound: {e}"));
    for p in kappa_sweep::expand(&loaded).unwrap().packings {
        let sim = sim_params(&p.system);
        let (state, _) = prepare_packing(&packing_params(&p), &sim).unwrap();
        let own = contact_time(&Simulation::new(state.clone(), SimParams { dt: 1e-12, ..sim.clone() }).unwrap()).dt_limit;
        assert!(limit < own, "seed {}: check's bound {limit} is not below the packing's {own}", p.seed);
        assert!(Simulation::new(state, sim).is_ok(), "seed {}: dt {} refused", p.seed, 0.99 * limit);
    }
}

/// Without `dt`, a packing is prepared at the simulator's default 1e-3: a stiffness that puts
/// that beyond the placement's bound made every packing fail as it started.
#[test]
fn without_dt_a_stiffness_beyond_the_default_steps_bound_is_refused() {
    let text = BASE.replace("phi = 0.88", "phi = 0.88\nkn = 1e9");
    let e = parse(Path::new("bad.toml"), &text).unwrap_err();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert_eq!(e.errors[0].key, "system.dt", "{e}");
    assert!(e.errors[0].message.contains("a packing is prepared at dt = 0.001"), "{e}");
    // As the run's packing job would refuse it.
    let loaded = parse(Path::new("ok.toml"), &text.replace("kn = 1e9", "kn = 1e9\ndt = 1e-5")).unwrap_or_else(|e| panic!("{e}"));
    let p = &kappa_sweep::expand(&loaded).unwrap().packings[0];
    let sim = SimParams {
        dt: SimParams::default().dt,
        ..sim_params(&p.system)
    };
    let refused = prepare_packing(&packing_params(p), &sim);
    assert!(matches!(refused, Err(SimError::UnstableTimeStep { .. })), "{refused:?}");
}

/// Without `dt`, the tasks run at t_c / 50 of their packing: ten times the paper's damping
/// puts that beyond the bound, and every task of the sweep failed as it started.
#[test]
fn without_dt_a_damping_beyond_the_default_steps_bound_is_refused() {
    let text = BASE.replace("phi = 0.88", "phi = 0.88\ngamma_n = 5000").replace("seeds = 3", "seeds = 1");
    let e = parse(Path::new("bad.toml"), &text).unwrap_err();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(
        e.errors[0].message.contains("t_c / 50") && e.errors[0].help.as_deref().is_some_and(|h| h.contains("gamma_n")),
        "{e}"
    );
    // As the run would: the packing is prepared, its default step refused by its first task.
    let loaded = parse(Path::new("ok.toml"), &text.replace("gamma_n = 5000", "gamma_n = 5000\ndt = 1e-4")).unwrap_or_else(|e| panic!("{e}"));
    let p = &kappa_sweep::expand(&loaded).unwrap().packings[0];
    let sim = sim_params(&p.system);
    let (state, _) = prepare_packing(
        &packing_params(p),
        &SimParams {
            dt: SimParams::default().dt,
            ..sim.clone()
        },
    )
    .unwrap();
    let dt_max = default_time_step(&Simulation::new(state.clone(), SimParams { dt: 1e-12, ..sim.clone() }).unwrap());
    let refused = Simulation::new(state, SimParams { dt: dt_max, ..sim });
    assert!(matches!(refused, Err(SimError::UnstableTimeStep { .. })), "{refused:?}");
}

#[test]
fn every_workflow_still_passes_check() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../workflows");
    let mut n = 0;
    for f in std::fs::read_dir(&dir).unwrap() {
        let f = f.unwrap().path();
        if f.extension().is_some_and(|x| x == "toml") {
            kappa_sweep::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            n += 1;
        }
    }
    assert!(n >= 8, "read the workflows in {}", dir.display());
}
