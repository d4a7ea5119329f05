//! Sweep files: expansion, content ids, the messages for malformed files (and, in
//! `check_all`, all of them in one pass), and the time step held to the run's bound
//! (`stability`).

mod check_all;
mod stability;

use std::path::Path;

use kappa_sweep::validate::parse;

/// The sweep every test varies: 500 disks at the paper's phi, two frequencies, three seeds.
pub(crate) const BASE: &str = r#"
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
seeds = 3
"#;

fn graph(text: &str) -> kappa_sweep::TaskGraph {
    let loaded = parse(Path::new("t.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    kappa_sweep::expand(&loaded).unwrap()
}

#[test]
fn one_packing_per_seed_one_task_per_point_one_aggregate_per_omega() {
    let g = graph(BASE);
    assert_eq!(g.packings.len(), 3);
    assert_eq!(g.tasks.len(), 6);
    assert_eq!(g.aggregates.len(), 2);
    // Seed-major order; each task points at its own seed's packing.
    let order: Vec<(u64, f64)> = g.tasks.iter().map(|t| (t.seed, t.omega)).collect();
    assert_eq!(order, vec![(0, 1.9), (0, 4.44), (1, 1.9), (1, 4.44), (2, 1.9), (2, 4.44)]);
    for t in &g.tasks {
        let p = g.packings.iter().find(|p| p.id == t.packing_id).unwrap();
        assert_eq!(p.seed, t.seed);
    }
    assert_eq!(g.aggregates[0].members.len(), 3);
    let mut ids: Vec<&String> = g.tasks.iter().map(|t| &t.id).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 6, "ids are distinct");
}

#[test]
fn adding_a_frequency_or_seed_reuses_ids_and_physics_changes_them() {
    let g = graph(BASE);
    let more = graph(
        &BASE
            .replace("omega = [1.9, 4.44]", "omega = [1.9, 4.44, 6.34]")
            .replace("seeds = 3", "seeds = 4"),
    );
    for t in &g.tasks {
        assert!(more.tasks.iter().any(|m| m.id == t.id), "task {} reused", t.id);
    }
    for p in &g.packings {
        assert!(more.packings.iter().any(|m| m.id == p.id));
    }
    assert_eq!(more.tasks.len(), 12);
    let execution = graph(&format!("{BASE}\n[execution]\njobs = 7\ncheckpoint_every = 5\n"));
    assert_eq!(execution.tasks, g.tasks, "execution settings never change identity");
    let physics = graph(&BASE.replace("phi = 0.88", "phi = 0.87"));
    for t in &g.tasks {
        assert!(!physics.tasks.iter().any(|m| m.id == t.id), "a physical change makes new tasks");
    }
    // A protocol change keeps the packings but not the tasks.
    let protocol = graph(&BASE.replace("blocks = 2", "blocks = 3"));
    assert_eq!(
        protocol.packings.iter().map(|p| &p.id).collect::<Vec<_>>(),
        g.packings.iter().map(|p| &p.id).collect::<Vec<_>>()
    );
    assert!(protocol.tasks.iter().all(|t| !g.tasks.iter().any(|m| m.id == t.id)));
}

#[test]
fn spelled_out_defaults_give_the_same_ids() {
    let explicit = BASE.replace("phi = 0.88", "phi = 0.88\nr0 = 4.0\nkn = 2e4\ngamma_n = 500\nnu = 0.9\nwall_model = \"lammps\"");
    assert_eq!(graph(&explicit).tasks, graph(BASE).tasks);
}

#[test]
fn content_ids_are_pinned() {
    // If this changes, every existing result store is orphaned: change it only with a new
    // STORE_FORMAT_VERSION.
    let g = graph(BASE);
    assert_eq!(g.packings[0].id, PINNED_PACKING, "packing id of seed 0");
    assert_eq!(g.tasks[0].id, PINNED_TASK, "task id of (seed 0, omega 1.9)");
}
const PINNED_PACKING: &str = "3f660a3c117bb0296bb2b54514dba59b";
const PINNED_TASK: &str = "84dacc8afab73bc6a21933f195098ab0";

#[test]
fn ranges_zip_and_extra_axes() {
    let text = BASE
        .replace(
            "omega = [1.9, 4.44]",
            "omega = { start = 1.0, stop = 2.0, num = 3 }\nzip = [[\"omega\", \"protocol.amplitude\"]]",
        )
        .replace(
            "seeds = 3",
            "seeds = [5, 9]\n[sweep.axes]\n\"protocol.amplitude\" = [0.01, 0.02, 0.03]\n\"analysis.bands\" = [10, 20]",
        );
    let g = graph(&text);
    assert_eq!(g.packings.len(), 2);
    assert_eq!(g.tasks.len(), 2 * 3 * 2);
    let t = &g.tasks[0];
    assert_eq!((t.seed, t.omega, t.params.protocol.amplitude, t.params.analysis.bands), (5, 1.0, 0.01, 10));
    let t = &g.tasks[3];
    assert_eq!((t.seed, t.omega, t.params.protocol.amplitude, t.params.analysis.bands), (5, 1.5, 0.02, 20));
    assert_eq!(g.aggregates.len(), 6);
    let r = graph(&BASE.replace("omega = [1.9, 4.44]", "omega = { start = 1.0, stop = 2.0, step = 0.25 }"));
    let omegas: Vec<f64> = r.tasks.iter().filter(|t| t.seed == 0).map(|t| t.omega).collect();
    assert_eq!(omegas, vec![1.0, 1.25, 1.5, 1.75, 2.0]);
}

/// (file text, expected line, expected column, expected key, a fragment of message or help):
/// one case a row, alike in shape by design.
fn bad_cases() -> Vec<(String, usize, usize, &'static str, &'static str)> {
    vec![
        (BASE.replace("phi = 0.88", "phii = 0.88"), 7, 1, "system.phii", "did you mean `phi`"),
        (BASE.replace("phi = 0.88", "phi = \"high\""), 7, 7, "system.phi", "invalid type"),
        (BASE.replace("phi = 0.88", "phi = 0.95"), 7, 7, "system.phi", "0.9069"),
        (BASE.replace("phi = 0.88", "phi = 0.5"), 7, 7, "system.phi", "not a solid"),
        (BASE.replace("n = 500", "n = -3"), 6, 5, "system.n", "invalid value"),
        (
            BASE.replace("[protocol]", "[protocol]\ninflate = 0.1\namplitude = 0.2"),
            11,
            13,
            "protocol.amplitude",
            "less than `inflate`",
        ),
        (
            BASE.replace("train_cycles = 3", "train_cycles = 0"),
            11,
            16,
            "protocol.train_cycles",
            "at least 1",
        ),
        (
            BASE.replace("[protocol]", "[protocol]\ninflate = 40.0"),
            10,
            11,
            "protocol.inflate",
            "outer wall",
        ),
        (BASE.replace("omega = [1.9, 4.44]", "omega = [1.9, -1.0]"), 14, 9, "sweep.omega", "(0, 1000)"),
        (
            BASE.replace("omega = [1.9, 4.44]", "omega = { start = 1.0, stop = 2.0 }"),
            14,
            9,
            "sweep.omega",
            "not a valid axis",
        ),
        (BASE.replace("seeds = 3", "seeds = 0"), 15, 9, "sweep.seeds", "0 seeds"),
        (
            BASE.replace("seeds = 3", "seeds = 3\n[sweep.axes]\n\"protocol.amplitud\" = [0.1]"),
            17,
            23,
            "sweep.axes.protocol.amplitud",
            "did you mean `protocol.amplitude`",
        ),
        (
            BASE.replace("seeds = 3", "seeds = 3\nzip = [[\"omega\", \"seeds\"]]"),
            16,
            7,
            "sweep.zip",
            "equal length",
        ),
        (BASE.replace("version = 1", "version = 2"), 2, 11, "version", "reads version 1"),
        (
            BASE.replace("[sweep]\nomega = [1.9, 4.44]\n", "[sweep]\n"),
            13,
            1,
            "sweep",
            "missing required key `omega`",
        ),
        (
            BASE.replace("seeds = 3", "seeds = 3\n[sweep.axes]\n\"protocol.blocks\" = [1.5]"),
            17,
            21,
            "sweep.axes.protocol.blocks",
            "non-negative integers",
        ),
        (
            BASE.replace("seeds = 3", "seeds = 3\n[sweep.axes]\n\"system.phi\" = [0.88, 0.99]"),
            17,
            16,
            "sweep.axes.system.phi",
            "at axis value 0.99",
        ),
        (
            BASE.replace("[protocol]", "[analysis]\nbands = 100\n[protocol]"),
            10,
            9,
            "analysis.bands",
            "10 disks per band",
        ),
        (
            BASE.replace("[protocol]", "[analysis]\nmodels = [\"elastic\"]\n[protocol]"),
            10,
            10,
            "analysis.models",
            "a list from [\"exact\", \"closed\"]",
        ),
        (
            BASE.replace("[protocol]", "[analysis]\nmodels = [\"bvp\"]\n[protocol]"),
            10,
            10,
            "analysis.models",
            "unknown model `bvp`",
        ),
        (
            BASE.replace("name = \"t\"", "name = \"t\"\n[execution]\nthreads_per_task = 0"),
            5,
            20,
            "execution.threads_per_task",
            "at least 1",
        ),
        (format!("{BASE}\n[system]\nn = 3\n"), 17, 2, "(file)", "duplicate key"),
        (BASE.replace("phi = 0.88", "phi = nan"), 7, 7, "system.phi", "not a number (NaN)"),
        (BASE.replace("phi = 0.88", "phi = 0.91"), 7, 7, "system.phi", "triangular close packing"),
        (BASE.replace("name = \"t\"", "name = \"/tmp/x/victim\""), 3, 8, "name", "not a valid sweep name"),
        (
            BASE.replace("name = \"t\"", "name = \"../../../escaped\""),
            3,
            8,
            "name",
            "starting with a letter or a digit",
        ),
        (
            BASE.replace("omega = [1.9, 4.44]", "omega = { start = 1.0, stop = 2.0, num = 1000000000 }"),
            14,
            9,
            "sweep.omega",
            "more than 100000 values",
        ),
        (
            BASE.replace(
                "seeds = 3",
                "seeds = 3\n[sweep.axes]\n\"system.r0\" = { start = 1.0, stop = 2.0, step = 1e-12 }",
            ),
            17,
            15,
            "sweep.axes.system.r0",
            "at most 100000 values",
        ),
        (
            BASE.replace("omega = [1.9, 4.44]", "omega = { start = 1.0, stop = 2.0, num = 100000 }")
                .replace("seeds = 3", "seeds = 100"),
            13,
            1,
            "sweep",
            "at most 1000000 tasks",
        ),
    ]
}

#[test]
fn malformed_files_name_line_column_key_and_the_fix() {
    for (i, (text, line, column, key, fragment)) in bad_cases().into_iter().enumerate() {
        let errors = match parse(Path::new("bad.toml"), &text) {
            Ok(_) => panic!("case {i} was accepted:\n{text}"),
            Err(e) => e,
        };
        let e = errors
            .errors
            .iter()
            .find(|e| e.key == key)
            .unwrap_or_else(|| panic!("case {i}: no error at `{key}`: {errors}"));
        let full = format!("{e} {}", e.help.clone().unwrap_or_default());
        assert!(full.contains(fragment), "case {i}: `{fragment}` not in: {full}");
        assert_eq!((e.line, e.column), (line, column), "case {i} ({key}): {full}");
        assert!(full.starts_with("bad.toml:"), "case {i}: names the file: {full}");
    }
}

/// Names that are not one safe path component: each used to pass `check` and then write
/// `sweeps/<name>.toml` outside the results directory, break the report, or fail mid-run
/// with ENAMETOOLONG.
#[test]
fn a_sweep_name_is_one_safe_path_component() {
    let long = "a".repeat(300);
    for bad in [
        "/tmp/x/victim",
        "../../../escaped",
        "..",
        ".hidden",
        "a/b",
        "a b",
        "x\ntouch /tmp/x",
        "$(id)",
        "`id`",
        "a;b",
        "",
        long.as_str(),
    ] {
        let text = BASE.replace("name = \"t\"", &format!("name = {}", toml_string(bad)));
        let e = parse(Path::new("bad.toml"), &text).err().unwrap_or_else(|| panic!("{bad:?} was accepted"));
        assert!(e.errors.iter().any(|e| e.key == "name"), "{bad:?}: {e}");
    }
    for good in ["paper", "paper-linearity", "run_2.b", "A1"] {
        let text = BASE.replace("name = \"t\"", &format!("name = {}", toml_string(good)));
        assert!(parse(Path::new("good.toml"), &text).is_ok(), "{good:?} was refused");
    }
    // Without `name`, the file's stem is the name: it is held to the same rule.
    let unnamed = BASE.replace("name = \"t\"\n", "");
    assert!(parse(Path::new("dir/good-stem.toml"), &unnamed).is_ok());
    let e = parse(Path::new("dir/bad stem.toml"), &unnamed).unwrap_err();
    assert!(e.to_string().contains("add `name"), "{e}");
}

fn toml_string(s: &str) -> String {
    format!("\"{}\"", s.escape_default())
}

/// `num = 1e9` used to allocate 8 GB while the file was being checked; now the size is
/// refused before anything is built, quickly.
#[test]
fn a_billion_omegas_are_refused_before_they_are_built() {
    let text = BASE.replace("omega = [1.9, 4.44]", "omega = { start = 1.0, stop = 2.0, num = 4000000000 }");
    let started = std::time::Instant::now();
    let e = parse(Path::new("big.toml"), &text).unwrap_err();
    assert!(e.to_string().contains("more than 100000 values"), "{e}");
    assert!(started.elapsed() < std::time::Duration::from_secs(5), "the check built the axis");
}

/// The regime map's packing at phi = 0.845, seed 1: its first 2000-disk moduli box has a
/// negative pure-shear modulus (-8.7 both ways at strain 1e-7). The measurement draws the next
/// box of the seed stream instead of refusing the packing, and the next box is linear.
#[test]
fn a_moduli_box_unstable_near_jamming_is_replaced_by_the_next_draw() {
    let text = BASE.replace("phi = 0.88", "phi = 0.845") + "\n[units]\nmoduli_n = 2000\n";
    let loaded = parse(Path::new("t.toml"), &text).unwrap_or_else(|e| panic!("{e}"));
    let system = &loaded.file.system;
    let units = &loaded.file.units;
    // The first draw alone is refused as not linear.
    let mut first = kappa_moduli::random_packing(
        units.moduli_n as usize,
        system.phi,
        (system.radius_small, system.radius_large),
        system.kn,
        kappa_sweep::resolve::moduli_box_seed(1, 0),
    )
    .unwrap();
    let params = kappa_moduli::MeasureParams {
        strain: units.moduli_strain,
        ..kappa_moduli::MeasureParams::default()
    };
    let refused = kappa_moduli::measure_moduli(&mut first, &params);
    assert!(matches!(refused, Err(kappa_moduli::ModuliError::NotLinear { .. })), "{refused:?}");
    // The packing's units come from a later draw, with positive moduli.
    let u = kappa_sweep::resolve::units_of(system, units, 1).unwrap();
    assert!(u.mu > 0.0 && u.bulk > u.mu, "mu {} K {}", u.mu, u.bulk);
    assert!(u.c_d.is_finite() && u.c_d > 0.0);
}

/// A refused value's help gives its unit from the store's one table of units (gamma_n was
/// written three ways before there was one).
#[test]
fn a_refused_values_unit_is_the_unit_tables() {
    let text = BASE.replace("phi = 0.88", "phi = 0.88\ngamma_n = -1.0\nkn = -2.0");
    let e = parse(Path::new("t.toml"), &text).unwrap_err().to_string();
    for key in ["system.gamma_n", "system.kn"] {
        let unit = kappa_store::units::units_of(key).unwrap();
        assert!(e.contains(&format!("[{unit}]")), "{key}: [{unit}] not in {e}");
    }
}

/// The static control's packing at phi = 0.90, seed 3: its first 2000-disk moduli box does not
/// relax within FIRE's cap (max |F| 5e-8 against 1e-9 after 5e5 iterations). The measurement
/// draws the next box instead of refusing the packing.
#[test]
fn a_moduli_box_that_does_not_relax_is_replaced_by_the_next_draw() {
    let text = BASE.replace("phi = 0.88", "phi = 0.9") + "\n[units]\nmoduli_n = 2000\n";
    let loaded = parse(Path::new("t.toml"), &text).unwrap_or_else(|e| panic!("{e}"));
    let (system, units) = (&loaded.file.system, &loaded.file.units);
    let mut first = kappa_moduli::random_packing(
        units.moduli_n as usize,
        system.phi,
        (system.radius_small, system.radius_large),
        system.kn,
        kappa_sweep::resolve::moduli_box_seed(3, 0),
    )
    .unwrap();
    let params = kappa_moduli::MeasureParams {
        strain: units.moduli_strain,
        ..kappa_moduli::MeasureParams::default()
    };
    let refused = kappa_moduli::measure_moduli(&mut first, &params);
    assert!(matches!(refused, Err(kappa_moduli::ModuliError::NotRelaxed { .. })), "{refused:?}");
    let u = kappa_sweep::resolve::units_of(system, units, 3).unwrap();
    assert!(u.mu > 0.0 && u.bulk > u.mu && u.c_d.is_finite(), "{u:?}");
}
