//! The `kappa` binary end to end: every command with one run that works and one that must
//! fail with a clear message and the documented exit code, LAMMPS parity of `kappa lammps
//! forces`/`run` (against the checked-in golden dump always, against `lmp` where it is
//! installed), and a snapshot of `kappa --help` (regenerate with KAPPA_UPDATE_SNAPSHOTS=1).
//!
//! Vocabulary: [`kappa`] runs the binary; [`Run::ok`] / [`Run::fails`] check the outcome;
//! [`scratch`] is a temporary directory; [`repo`] a path in the repository.

use std::path::{Path, PathBuf};
use std::process::Command;

use kappa_lammps::runner::{lmp_for_test, run_deck};
use kappa_lammps::{BoxBounds, DataFile, DeckParams, DeckRun, DiskTable, DumpReader, Frame};
use serde_json::Value;

/// Exit codes of the CLI (crates/cli/src/exit.rs).
const USAGE: i32 = 2;
const INPUT: i32 = 3;
const OUTPUT: i32 = 6;

/// The outcome of one `kappa` invocation.
#[derive(Debug)]
struct Run {
    args: String,
    code: i32,
    stdout: String,
    stderr: String,
}

impl Run {
    /// Asserts success; returns stdout.
    fn ok(self) -> String {
        assert_eq!(self.code, 0, "`kappa {}` failed with {}:\n{}", self.args, self.code, self.stderr);
        self.stdout
    }

    /// Asserts success and parses stdout as JSON.
    fn json(self) -> Value {
        let args = self.args.clone();
        let out = self.ok();
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("`kappa {args}` printed no JSON ({e}):\n{out}"))
    }

    /// Asserts exit code `code` and an `error:` message on stderr containing every `needle`;
    /// a failure never panics (no "panicked" on stderr).
    fn fails(self, code: i32, needles: &[&str]) -> String {
        assert_eq!(
            self.code, code,
            "`kappa {}`: exit code {} (expected {code}); stderr:\n{}",
            self.args, self.code, self.stderr
        );
        assert!(
            self.stderr.starts_with("error:"),
            "`kappa {}`: stderr does not start with `error:`:\n{}",
            self.args,
            self.stderr
        );
        assert!(!self.stderr.contains("panicked"), "`kappa {}` panicked:\n{}", self.args, self.stderr);
        for n in needles {
            assert!(self.stderr.contains(n), "`kappa {}`: stderr lacks `{n}`:\n{}", self.args, self.stderr);
        }
        self.stderr
    }
}

/// Runs the built `kappa` with `args`.
fn kappa<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_kappa")).args(args).output().expect("run kappa");
    Run {
        args: args.iter().map(|a| a.as_ref().to_string_lossy().into_owned()).collect::<Vec<_>>().join(" "),
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("kappa-cli-test").tempdir().expect("a temporary directory")
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Largest differences of positions, velocities and forces, and the largest force.
fn deviation(a: &DiskTable, b: &DiskTable) -> (f64, f64, f64, f64) {
    assert_eq!(a.id, b.id, "same ids in the same order");
    let max = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    let fmax = b.fx.iter().chain(&b.fy).map(|f| f.abs()).fold(0.0, f64::max);
    (
        max(&a.x, &b.x).max(max(&a.y, &b.y)),
        max(&a.vx, &b.vx).max(max(&a.vy, &b.vy)),
        max(&a.fx, &b.fx).max(max(&a.fy, &b.fy)),
        fmax,
    )
}

fn last_frame(dump: &Path) -> DiskTable {
    let last = DumpReader::open(dump)
        .expect("open the dump")
        .map(|f| f.expect("a frame"))
        .last()
        .expect("a frame");
    DiskTable::from_frame(&last).expect("vx vy fx fy in the dump")
}

fn table(text: &str) -> DiskTable {
    DiskTable::from_reader(text.as_bytes(), "kappa output").expect("kappa prints a valid table")
}

// ---------------------------------------------------------------------------------------------
// --help

#[test]
fn help_matches_the_snapshot() {
    let help = kappa(&["--help"]).ok();
    let path = repo("tests/cli/kappa-help.txt");
    if std::env::var("KAPPA_UPDATE_SNAPSHOTS").as_deref() == Ok("1") {
        std::fs::write(&path, &help).expect("write the snapshot");
    }
    let want = std::fs::read_to_string(&path).expect("tests/cli/kappa-help.txt (KAPPA_UPDATE_SNAPSHOTS=1 writes it)");
    // clap wraps help to the terminal it finds (or to 100 columns without one): compare the
    // words, not where the lines break.
    let words = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    assert_eq!(
        words(&help),
        words(&want),
        "`kappa --help` changed; rerun with KAPPA_UPDATE_SNAPSHOTS=1 if intended"
    );
}

#[test]
fn every_command_has_help_with_units() {
    for (cmd, needle) in [
        (&["demo"][..], "[length]"),
        (&["lammps", "export"], "[1/time]"),
        (&["lammps", "forces"], "[length]"),
        (&["lammps", "run"], "[time]"),
        (&["bench"], "Particle-steps"),
        (&["theory"], "omega = Omega t_c"),
        (&["fit"], "PROFILE.csv"),
        (&["analyze"], "[time]"),
    ] {
        let mut args = cmd.to_vec();
        args.push("--help");
        let out = kappa(&args).ok();
        assert!(out.contains(needle), "`kappa {}` lacks `{needle}`:\n{out}", args.join(" "));
    }
    assert!(kappa(&["version"]).ok().starts_with("kappa "));
    kappa(&["no-such-command"]).fails(USAGE, &["no-such-command"]);
}

// ---------------------------------------------------------------------------------------------
// kappa lammps

/// The checked-in golden: LAMMPS's step-0 dump of five disks touching both walls.
#[test]
fn forces_match_the_golden_lammps_dump() {
    let dir = repo("tests/lammps/five_disks");
    let out = kappa(&["lammps", "forces", "--data", &s(&dir.join("state.data")), "--r-in", "4", "--r-out", "10"]).ok();
    assert!(out.lines().all(|l| l.split('\t').count() == 7), "tab-separated id x y vx vy fx fy:\n{out}");
    let (dx, dv, df, fmax) = deviation(&table(&out), &last_frame(&dir.join("traj.dump")));
    eprintln!("five disks: max |dF| = {df:.3e} of max |F| = {fmax:.3e}");
    assert_eq!((dx, dv), (0.0, 0.0), "positions and velocities are echoed exactly");
    assert!(df <= 1e-12 * fmax, "forces differ by {:.3e} of the largest", df / fmax);
}

/// A kappa export run by `lmp` and by `kappa lammps run`/`forces` on the same data file.
#[test]
fn forces_and_run_match_lmp() {
    let Some(lmp) = lmp_for_test("forces_and_run_match_lmp") else { return };
    let dir = scratch();
    let exp = dir.path().join("exp");
    let steps = 500;
    let e = kappa(&[
        "lammps",
        "export",
        "--n",
        "300",
        "--phi",
        "0.85",
        "--seed",
        "3",
        "--out",
        &s(&exp),
        "--steps",
        &steps.to_string(),
        "--dump-every",
        "250",
        "--delta",
        "0.05",
        "--omega-phys",
        "5",
        "--json",
    ])
    .json();
    let (r_in, r_out, dt) = (e["r_in"].as_f64().unwrap(), e["r_out"].as_f64().unwrap(), e["dt"].as_f64().unwrap());
    assert!(e["packing"]["contacts"]["mean_contacts"].as_f64().unwrap() > 3.0);
    run_deck(&lmp, &exp.join("in.kappa")).expect("LAMMPS runs the exported deck");
    let data = s(&exp.join("state.data"));
    let g = |v: f64| format!("{v:?}");
    let run = kappa(&[
        "lammps",
        "run",
        "--data",
        &data,
        "--r-in",
        &g(r_in),
        "--r-out",
        &g(r_out),
        "--delta",
        "0.05",
        "--omega-phys",
        "5",
        "--dt",
        &g(dt),
        "--steps",
        &steps.to_string(),
    ])
    .ok();
    let (dx, dv, df, fmax) = deviation(&table(&run), &last_frame(&exp.join("traj.dump")));
    eprintln!("after {steps} drive steps: max |dx| = {dx:.3e}, |dv| = {dv:.3e}, |dF| = {df:.3e} (max |F| {fmax:.3e})");
    assert!(dx <= 1e-11 && dv <= 1e-10, "positions {dx:.3e}, velocities {dv:.3e} off LAMMPS");

    // Step-0 forces with the inner wall pressed into the packing (so that net forces are of the
    // size of contact forces, not equilibrium residuals).
    let pressed = r_in + 0.02;
    let deck = DeckParams {
        kn: 2e4,
        gamma_n: 500.0,
        limit_damping: false,
        nu: 0.9,
        dt,
        r_in0: pressed,
        r_out,
        delta: 0.0,
        period: 1.0,
        skin: 0.3,
        thermo_every: 0,
        data_file: "state.data".into(),
        dump_file: "forces.dump".into(),
        run: DeckRun::ForcesOnly,
    };
    deck.write(exp.join("forces.in")).unwrap();
    run_deck(&lmp, &exp.join("forces.in")).expect("LAMMPS computes the forces");
    let out_file = dir.path().join("forces.tsv");
    kappa(&[
        "lammps",
        "forces",
        "--data",
        &data,
        "--r-in",
        &g(pressed),
        "--r-out",
        &g(r_out),
        "--out",
        &s(&out_file),
    ])
    .ok();
    let kappa_forces = DiskTable::read(&out_file).expect("kappa wrote the table");
    let (dx, _, df, fmax) = deviation(&kappa_forces, &last_frame(&exp.join("forces.dump")));
    eprintln!("pressed step-0 forces: max |dF| = {:.3e} of max |F| = {fmax:.3e}", df / fmax);
    assert_eq!(dx, 0.0);
    assert!(df <= 1e-12 * fmax, "forces differ by {:.3e} of the largest", df / fmax);
}

#[test]
fn lammps_commands_reject_bad_input() {
    let dir = scratch();
    let good = repo("tests/lammps/five_disks/state.data");
    let text = std::fs::read_to_string(&good).unwrap();
    let truncated = dir.path().join("truncated.data");
    std::fs::write(&truncated, text.lines().take(14).collect::<Vec<_>>().join("\n")).unwrap();
    kappa(&["lammps", "forces", "--data", &s(&truncated), "--r-in", "4", "--r-out", "10"]).fails(INPUT, &["truncated.data", "file ends after"]);
    let garbled = dir.path().join("garbled.data");
    std::fs::write(&garbled, text.replace("4.4500000000000002", "4.45x")).unwrap();
    kappa(&["lammps", "forces", "--data", &s(&garbled), "--r-in", "4", "--r-out", "10"]).fails(INPUT, &["garbled.data:14", "4.45x"]);
    kappa(&["lammps", "forces", "--data", "/no/such/file.data", "--r-in", "4", "--r-out", "10"]).fails(INPUT, &["/no/such/file.data"]);
    kappa(&["lammps", "forces", "--data", &s(&good), "--r-in", "4", "--r-out", "3"]).fails(INPUT, &["need 0 < r_in < r_out"]);
    kappa(&["lammps", "forces", "--data", &s(&good), "--r-in", "4.5", "--r-out", "10"]).fails(INPUT, &["crossed the inner wall"]);
    kappa(&["lammps", "forces", "--data", &s(&good), "--r-in", "nan", "--r-out", "10"]).fails(INPUT, &["not finite"]);
    kappa(&["lammps", "forces", "--data", &s(&good), "--r-out", "10"]).fails(USAGE, &["--r-in"]);
    let unwritable = dir.path().join("no/such/dir/forces.tsv");
    kappa(&[
        "lammps",
        "forces",
        "--data",
        &s(&good),
        "--r-in",
        "4",
        "--r-out",
        "10",
        "--out",
        &s(&unwritable),
    ])
    .fails(OUTPUT, &["cannot create", "forces.tsv"]);
    let run = [
        "lammps",
        "run",
        "--data",
        &s(&good),
        "--r-in",
        "4",
        "--r-out",
        "10",
        "--delta",
        "0.05",
        "--omega-phys",
        "3",
        "--steps",
        "10",
    ];
    kappa(&[&run[..], &["--dt", "1"]].concat()).fails(USAGE, &["beyond stability", "suggested default"]);
    kappa(&[&run[..], &["--dt", "-1e-4"]].concat()).fails(USAGE, &["dt"]);
    let drive = kappa(&[&run[..], &["--dt", "1e-4"]].concat()).ok();
    assert_eq!(table(&drive).len(), 5);
    kappa(&[
        "lammps",
        "export",
        "--n",
        "100",
        "--phi",
        "0.95",
        "--seed",
        "1",
        "--out",
        &s(&dir.path().join("x")),
    ])
    .fails(USAGE, &["phi = 0.95", "cannot be reached"]);
    kappa(&[
        "lammps",
        "export",
        "--n",
        "0",
        "--phi",
        "0.8",
        "--seed",
        "1",
        "--out",
        &s(&dir.path().join("x")),
    ])
    .fails(USAGE, &["N must be at least 1"]);
}

#[test]
fn export_writes_a_data_file_and_deck() {
    let dir = scratch();
    let out = kappa(&[
        "lammps",
        "export",
        "--n",
        "100",
        "--phi",
        "0.8",
        "--seed",
        "2",
        "--out",
        &s(dir.path()),
        "--steps",
        "200",
    ])
    .ok();
    assert!(out.contains("lmp -in in.kappa") && out.contains("rattlers"), "{out}");
    let data = DataFile::read(dir.path().join("state.data")).expect("a readable data file");
    assert_eq!(data.atoms.len(), 100);
    assert!(data.atoms.iter().all(|a| a.velocity == [0.0; 3]), "exported at rest");
    let deck = std::fs::read_to_string(dir.path().join("in.kappa")).unwrap();
    assert!(deck.contains("read_data state.data") && deck.contains("run 200"), "{deck}");
}

// ---------------------------------------------------------------------------------------------
// kappa bench

#[test]
fn bench_reports_particle_steps_per_second() {
    let b = kappa(&["bench", "--n", "200", "--phi", "0.85", "--steps", "200", "--repeats", "3", "--json"]).json();
    for key in ["n", "steps", "threads", "seconds", "particle_steps_per_s"] {
        assert!(b[key].is_number(), "bench JSON lacks {key}: {b}");
    }
    assert_eq!(b["n"], 200);
    assert_eq!(b["runs"].as_array().unwrap().len(), 3);
    assert!(b["particle_steps_per_s"].as_f64().unwrap() > 1e4);
    assert!(b.get("lammps").is_none());
    kappa(&["bench", "--n", "0", "--steps", "10"]).fails(USAGE, &["N must be at least 1"]);
    kappa(&["bench", "--n", "100", "--steps", "0"]).fails(USAGE, &["--steps"]);
}

#[test]
fn bench_compares_with_lammps() {
    if lmp_for_test("bench_compares_with_lammps").is_none() {
        return;
    }
    let b = kappa(&["bench", "--n", "300", "--phi", "0.85", "--steps", "300", "--compare-lammps", "--json"]).json();
    assert!(b["lammps_particle_steps_per_s"].is_number() && b["ratio"].is_number(), "{b}");
    let l = &b["lammps"];
    for key in ["particle_steps_per_s", "seconds", "ratio"] {
        assert!(l[key].as_f64().is_some_and(|v| v > 0.0), "bench JSON lacks lammps.{key}: {b}");
    }
    let text = kappa(&["bench", "--n", "200", "--steps", "100", "--compare-lammps"]).ok();
    assert!(text.contains("ratio kappa / LAMMPS"), "{text}");
}

// ---------------------------------------------------------------------------------------------
// kappa theory and kappa fit

const THEORY: [&str; 14] = [
    "theory", "--omega", "1.9", "--kappa", "1.8", "--gamma0", "0.75", "--chi-in", "0.2", "--delta1", "0.002", "--delta2", "0.0005", "--eps",
];

#[test]
fn theory_prints_profiles_with_boundary_values() {
    let j = kappa(&[&THEORY[..], &["0.5", "--model", "exact", "--points", "9", "--format", "json"]].concat()).json();
    let (chi, f, g) = (j["chi"].as_array().unwrap(), j["f"].as_array().unwrap(), j["g"].as_array().unwrap());
    assert_eq!((chi.len(), f.len(), g.len()), (9, 9, 9));
    assert_eq!(j["model"], "exact");
    assert_eq!(j["kappa"], 1.8);
    assert!(
        (f[0].as_f64().unwrap() + 0.002).abs() < 1e-12 && (g[0].as_f64().unwrap() - 0.0005).abs() < 1e-12,
        "z(chi_in) = delta2 - i delta1"
    );
    assert!(f[8].as_f64().unwrap().abs() < 1e-12 && g[8].as_f64().unwrap().abs() < 1e-12, "z(1) = 0");
    let csv = kappa(&[&THEORY[..], &["0.5", "--model", "closed", "--chi", "0.3,0.6"]].concat()).ok();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.starts_with("chi,f,g\n0.3,"), "{csv}");
    // Elastic needs neither kappa nor gamma0, and ignores them when given.
    let bare = [
        "theory", "--model", "elastic", "--omega", "1.9", "--chi-in", "0.2", "--delta1", "0.002", "--delta2", "0.0005", "--chi", "0.5",
    ];
    assert_eq!(kappa(&bare).ok(), kappa(&[&bare[..], &["--kappa", "3", "--gamma0", "1"]].concat()).ok());
}

#[test]
fn theory_rejects_bad_parameters() {
    let base = ["theory", "--omega", "1.9", "--chi-in", "0.2", "--delta1", "0.002", "--delta2", "0.0005"];
    kappa(&[&base[..], &["--model", "exact", "--points", "5"]].concat()).fails(USAGE, &["--kappa is required"]);
    kappa(&[&base[..], &["--model", "elastic"]].concat()).fails(USAGE, &["--chi"]);
    kappa(&[&base[..], &["--model", "elastic", "--points", "5", "--chi", "0.3"]].concat()).fails(USAGE, &["cannot be used with"]);
    kappa(&[&base[..], &["--model", "bogus", "--points", "5"]].concat()).fails(USAGE, &["elastic", "closed", "exact"]);
    kappa(&[&base[..], &["--model", "elastic", "--chi", "0.3,-1"]].concat()).fails(USAGE, &["-1"]);
    kappa(&[
        "theory", "--omega", "1.9", "--chi-in", "1.5", "--delta1", "0.002", "--delta2", "0", "--model", "elastic", "--points", "3",
    ])
    .fails(USAGE, &["chi_in", "(0, 1)"]);
    kappa(&[&base[..], &["--model", "elastic", "--points", "1"]].concat()).fails(USAGE, &["at least 2"]);
}

/// `--eps 100` used to hang the exact model's solver, and `--points 1e12` to allocate.
#[test]
fn theory_refuses_sizes_that_would_hang_or_exhaust_memory() {
    let base = [
        "theory", "--omega", "1.9", "--chi-in", "0.2", "--delta1", "0.002", "--delta2", "0.0005", "--kappa", "1", "--gamma0", "1",
    ];
    kappa(&[&base[..], &["--eps", "100", "--points", "5"]].concat()).fails(USAGE, &["--eps 100", "[-5, 5]"]);
    kappa(&[&base[..], &["--points", "1000000000000"]].concat()).fails(USAGE, &["at most 100000"]);
}

#[test]
fn fit_recovers_the_parameters_of_a_theory_profile() {
    let dir = scratch();
    let csv = kappa(&[&THEORY[..], &["0.5", "--model", "exact", "--points", "21"]].concat()).ok();
    let profile = dir.path().join("profile.csv");
    std::fs::write(&profile, &csv).unwrap();
    let j = kappa(&["fit", &s(&profile), "--omega", "1.9", "--json"]).json();
    for key in ["kappa", "gamma0", "kappa_err", "gamma0_err", "chi2_dof"] {
        assert!(j[key].is_number(), "fit JSON lacks {key}: {j}");
    }
    assert_eq!(j["converged"], true, "{j}");
    assert!(
        (j["kappa"].as_f64().unwrap() - 1.8).abs() < 1e-6 && (j["gamma0"].as_f64().unwrap() - 0.75).abs() < 1e-6,
        "{j}"
    );
    let free = kappa(&["fit", &s(&profile), "--omega", "1.9", "--free-deltas", "--free-eps", "--eps", "0.3", "--json"]).json();
    assert!((free["eps"].as_f64().unwrap() - 0.5).abs() < 1e-4 && free["eps_err"].is_number(), "{free}");
    assert_eq!(free["deltas"], "free");
    let text = kappa(&["fit", &s(&profile), "--omega", "1.9", "--model", "closed"]).ok();
    assert!(text.contains("kappa  =") && text.contains("model closed"), "{text}");
}

#[test]
fn fit_rejects_bad_csv() {
    let dir = scratch();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        s(&p)
    };
    let bad = write("bad.csv", "chi,f,g\n0.2,-0.002,0.0005\n0.3,oops,0.0004\n");
    kappa(&["fit", &bad, "--omega", "1.9"]).fails(INPUT, &["bad.csv:3: column 2 (f): expected a number, found `oops`"]);
    let short = write("short.csv", "chi,f,g\n0.2,-0.002\n");
    kappa(&["fit", &short, "--omega", "1.9"]).fails(INPUT, &["short.csv:2", "2 fields"]);
    let header = write("header.csv", "chi,f,q\n");
    kappa(&["fit", &header, "--omega", "1.9"]).fails(INPUT, &["header.csv:1", "`q`", "valid column names"]);
    let nan = write("nan.csv", "chi,f,g,f_err,g_err\n0.2,-0.002,0.0005,1e-5,1e-5\n0.3,NaN,0,1e-5,1e-5\n");
    kappa(&["fit", &nan, "--omega", "1.9"]).fails(INPUT, &["nan.csv:3", "(f)", "not finite"]);
    kappa(&["fit", &s(&dir.path().join("missing.csv")), "--omega", "1.9"]).fails(INPUT, &["missing.csv", "cannot read"]);
    let few = write("few.csv", "chi,f,g\n0.2,-0.002,0.0005\n0.5,-0.001,0.0002\n");
    kappa(&["fit", &few, "--omega", "1.9"]).fails(4, &["degrees of freedom"]);
    kappa(&["fit", &few, "--omega", "-1"]).fails(USAGE, &["omega"]);
    // 1e5 rows used to run for minutes; past 2000 the file is refused at the first extra row.
    let rows: String = (0..2001).map(|k| format!("{},-0.001,0.0002\n", 0.2 + 0.0001 * f64::from(k))).collect();
    let many = write("many.csv", &format!("chi,f,g\n{rows}"));
    kappa(&["fit", &many, "--omega", "1.9"]).fails(INPUT, &["many.csv:2002", "more than 2000 data rows"]);
}

// ---------------------------------------------------------------------------------------------
// kappa analyze

/// A synthetic trajectory: disks on rings between radius 4 and 20 (r_out = 20), displaced by
/// u_r = r_out (A(chi) sin(Omega t) + B(chi) cos(Omega t)), u_t = r_out C sin(Omega t) with A,
/// B linear in chi (so a band's average is the value at its mean chi); Omega = 2 pi, frames
/// every 0.1 time units (10 per period) at time steps 0, 10, ..., `last` with dt = 0.01.
struct Synthetic {
    dir: tempfile::TempDir,
    dump: PathBuf,
    reference: PathBuf,
}

const R_OUT: f64 = 20.0;

fn a_of(chi: f64) -> f64 {
    -0.002 * (1.0 - chi) / 0.8
}

fn b_of(chi: f64) -> f64 {
    0.0005 + 0.001 * chi
}

fn synthetic(last: u64, drop_row_at: Option<u64>) -> Synthetic {
    let dir = scratch();
    let (mut id, mut x, mut y, mut radius) = (vec![], vec![], vec![], vec![]);
    for ring in 0..40 {
        let r = 4.2 + ring as f64 * 0.39;
        let count = (2.0 * std::f64::consts::PI * r / 1.2) as usize;
        for k in 0..count {
            let th = 2.0 * std::f64::consts::PI * (k as f64 + 0.5 * (ring % 2) as f64) / count as f64;
            id.push(id.len() as u64 + 1);
            x.push(r * th.cos());
            y.push(r * th.sin());
            radius.push(0.5);
        }
    }
    let n = id.len();
    let disks = kappa_lammps::Disks {
        id: id.clone(),
        x: x.clone(),
        y: y.clone(),
        vx: vec![0.0; n],
        vy: vec![0.0; n],
        radius,
    };
    let reference = dir.path().join("reference.data");
    DataFile::from_disks(&disks, R_OUT, "synthetic reference").unwrap().write(&reference).unwrap();
    let dump = dir.path().join("traj.dump");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&dump).unwrap());
    for step in (0..=last).step_by(10) {
        let t = step as f64 * 0.01;
        let (s, c) = ((2.0 * std::f64::consts::PI * t).sin(), (2.0 * std::f64::consts::PI * t).cos());
        // Rows in reverse id order: the reader must not rely on the dump's row order.
        let mut f = Frame {
            timestep: step,
            time: None,
            bounds: BoxBounds::default(),
            walls: None,
            id: vec![],
            atom_type: None,
            radius: None,
            x: vec![],
            y: vec![],
            vx: None,
            vy: None,
            fx: None,
            fy: None,
        };
        for i in (0..n).rev() {
            if drop_row_at == Some(step) && i == 7 {
                continue;
            }
            let r = x[i].hypot(y[i]);
            let chi = r / R_OUT;
            let (cx, sy) = (x[i] / r, y[i] / r);
            let ur = R_OUT * (a_of(chi) * s + b_of(chi) * c);
            let ut = R_OUT * 0.0003 * s;
            f.id.push(id[i]);
            f.x.push(x[i] + ur * cx - ut * sy);
            f.y.push(y[i] + ur * sy + ut * cx);
        }
        f.write_to(&mut w).unwrap();
    }
    drop(w);
    Synthetic { dir, dump, reference }
}

fn analyze_args(t: &Synthetic) -> Vec<String> {
    [
        "analyze",
        "--lammps-dump",
        &s(&t.dump),
        "--reference",
        &s(&t.reference),
        "--r-out",
        "20",
        "--omega-phys",
        "6.283185307179586",
        "--t-c",
        "0.5",
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn analyze_recovers_an_imposed_displacement_field() {
    let t = synthetic(300, None);
    let mut args = analyze_args(&t);
    args.extend(["--dt", "0.01", "--bands", "8", "--no-fit", "--json"].map(String::from));
    let j = kappa(&args).json();
    assert_eq!(j["frames_in_dump"], 31);
    assert_eq!(j["samples"], 30, "the last three whole periods");
    assert_eq!(j["first_timestep"], 10);
    assert!((j["omega"].as_f64().unwrap() - std::f64::consts::PI).abs() < 1e-12, "omega = Omega t_c");
    let mean_chi = j["band_mean_chi"].as_array().unwrap();
    assert_eq!(mean_chi.len(), 8);
    for (k, chi) in mean_chi.iter().enumerate() {
        let chi = chi.as_f64().unwrap();
        let (f, g) = (j["f"][k].as_f64().unwrap(), j["g"][k].as_f64().unwrap());
        assert!(
            (f - a_of(chi)).abs() < 1e-12 && (g - b_of(chi)).abs() < 1e-12,
            "band {k}: f {f} vs {}, g {g} vs {}",
            a_of(chi),
            b_of(chi)
        );
        let az = &j["azimuthal"];
        assert!((az["f"][k].as_f64().unwrap() - 0.0003).abs() < 1e-12 && az["g"][k].as_f64().unwrap().abs() < 1e-12);
        assert!(j["radial_2w"]["f"][k].as_f64().unwrap().abs() < 1e-12, "no 2 omega harmonic was imposed");
    }
    // With a fit: the text output shows the profile and a fit, or a fit warning.
    let mut args = analyze_args(&t);
    args.extend(["--dt", "0.01", "--bands", "8", "--model", "closed"].map(String::from));
    let out = kappa(&args).ok();
    assert!(out.contains("chi") && out.contains("f_err") && out.contains("30 samples"), "{out}");
}

#[test]
fn analyze_rejects_bad_input() {
    let t = synthetic(300, Some(150));
    let mut args = analyze_args(&t);
    args.extend(["--dt", "0.01", "--no-fit"].map(String::from));
    kappa(&args).fails(INPUT, &["time step 150", "reference's atoms"]);
    let short = synthetic(50, None);
    let mut args = analyze_args(&short);
    args.extend(["--dt", "0.01"].map(String::from));
    kappa(&args).fails(INPUT, &["less than one whole drive period"]);
    kappa(&analyze_args(&short)).fails(USAGE, &["no ITEM: TIME", "--dt"]);
    let mut args = analyze_args(&short);
    args.extend(["--dt", "0.003"].map(String::from));
    kappa(&args).fails(INPUT, &["do not divide the drive period"]);
    let mut args = analyze_args(&t);
    args.extend(["--dt", "0.01", "--bands", "2000"].map(String::from));
    kappa(&args).fails(USAGE, &["holds no disk"]);
    let garbled = t.dir.path().join("garbled.dump");
    std::fs::write(&garbled, "ITEM: TIMESTEP\nzero\n").unwrap();
    let mut args = analyze_args(&t);
    args[2] = s(&garbled);
    args.extend(["--dt", "0.01"].map(String::from));
    kappa(&args).fails(INPUT, &["garbled.dump:2"]);
    // An atom at x = 1e300 in the last frame used to give a band amplitude of 8e294 with
    // error 0 and exit 0.
    let t = synthetic(300, None);
    let text = std::fs::read_to_string(&t.dump).unwrap();
    let atoms = text.rfind("ITEM: ATOMS").unwrap();
    let line_start = atoms + text[atoms..].find('\n').unwrap() + 1;
    let line_end = line_start + text[line_start..].find('\n').unwrap();
    let mut fields: Vec<&str> = text[line_start..line_end].split_whitespace().collect();
    let header: Vec<&str> = text[atoms..line_start].split_whitespace().skip(2).collect();
    let x = header.iter().position(|c| *c == "x").unwrap();
    fields[x] = "1e300";
    let far = t.dir.path().join("far.dump");
    std::fs::write(&far, format!("{}{}{}", &text[..line_start], fields.join(" "), &text[line_end..])).unwrap();
    let mut args = analyze_args(&t);
    args[2] = s(&far);
    args.extend(["--dt", "0.01", "--no-fit"].map(String::from));
    kappa(&args).fails(INPUT, &["far.dump", "outside the annulus", "1e300"]);
}

/// A real LAMMPS trajectory: a kappa export run by `lmp`, analyzed by `kappa analyze`.
#[test]
fn analyze_reads_a_lammps_trajectory() {
    let Some(lmp) = lmp_for_test("analyze_reads_a_lammps_trajectory") else {
        return;
    };
    let dir = scratch();
    let exp = dir.path().join("exp");
    let e = kappa(&[
        "lammps",
        "export",
        "--n",
        "400",
        "--phi",
        "0.86",
        "--seed",
        "5",
        "--out",
        &s(&exp),
        "--steps",
        "3000",
        "--dump-every",
        "40",
        "--delta",
        "0.05",
        "--omega-phys",
        "6.283185307179586",
        "--dt",
        "0.001",
        "--json",
    ])
    .json();
    run_deck(&lmp, &exp.join("in.kappa")).expect("LAMMPS runs the exported deck");
    let r_out = e["r_out"].as_f64().unwrap();
    let j = kappa(&[
        "analyze",
        "--lammps-dump",
        &s(&exp.join("traj.dump")),
        "--reference",
        &s(&exp.join("state.data")),
        "--r-out",
        &format!("{r_out:?}"),
        "--omega-phys",
        "6.283185307179586",
        "--t-c",
        "1",
        "--dt",
        "0.001",
        "--bands",
        "6",
        "--skip-periods",
        "1",
        "--no-fit",
        "--json",
    ])
    .json();
    assert_eq!(j["frames_in_dump"], 76);
    assert_eq!(j["samples"], 50, "two whole periods after the first");
    assert_eq!(j["last_timestep"], 3000);
    let f: Vec<f64> = j["f"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    // The wall moves inward first (f < 0), by at most delta; the response decays outward.
    assert!(f[0] < 0.0 && f[0] > -0.05 / r_out, "f(chi_1) = {} vs -delta / r_out = {}", f[0], -0.05 / r_out);
    assert!(f[5].abs() < f[0].abs(), "{f:?}");
}

// ---------------------------------------------------------------------------------------------
// kappa demo

#[test]
fn demo_prints_packing_and_drive_summaries() {
    let out = kappa(&["demo", "--n", "200", "--phi", "0.85", "--steps", "500"]).ok();
    for needle in [
        "mean contact number",
        "rattlers",
        "isostaticity",
        "500 steps",
        "particle-steps/s",
        "inner wall",
        "outer wall",
        "energy: kinetic",
    ] {
        assert!(out.contains(needle), "demo output lacks `{needle}`:\n{out}");
    }
    kappa(&["demo", "--phi", "0.95"]).fails(USAGE, &["phi = 0.95", "cannot be reached"]);
    kappa(&["demo", "--n", "100", "--dt", "5"]).fails(USAGE, &["--dt 5", "beyond stability"]);
}

#[test]
fn moduli_json_gives_the_relaxed_and_affine_box_side_by_side_and_no_annulus_without_it() {
    let v = kappa(&["moduli", "--phi", "0.88", "--no-annulus", "--box-n", "300", "--json"]).json();
    let (relaxed, affine) = (&v["relaxed"], &v["affine"]);
    for key in ["lambda", "mu", "c_d"] {
        assert!(relaxed[key].as_f64().unwrap() > 0.0 && affine[key].as_f64().unwrap() > 0.0, "{key}: {v}");
    }
    // The same box at the same state: the same pressure, and stiffer without relaxation.
    assert_eq!(relaxed["pressure"], affine["pressure"]);
    assert!(affine["c_d"].as_f64().unwrap() > relaxed["c_d"].as_f64().unwrap());
    assert!(v["annulus"].is_null() && v["box_at_pressure"].is_null() && v["annulus_measurement"].is_null());
    // --box-at-pressure needs the annulus measurement; --add-affine needs a store.
    kappa(&["moduli", "--no-annulus", "--box-at-pressure"]).fails(USAGE, &["--box-at-pressure"]);
    let dir = scratch();
    kappa(&["moduli", "--add-affine", dir.path().to_str().unwrap()]).fails(INPUT, &["cannot list its packings"]);
}

// ---------------------------------------------------------------------------------------------
// kappa check on hostile sweep files

/// `name = "/tmp/x/victim"` and `"../../../escaped"` passed `kappa check` (and `run` then wrote
/// outside the store); `num = 1e9` aborted `check` on an 8 GB allocation. Each now fails
/// cleanly, at its line, with exit 3.
#[test]
fn check_refuses_escaping_names_and_huge_axes() {
    let dir = scratch();
    let smoke = std::fs::read_to_string(repo("workflows/smoke.toml")).unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        s(&p)
    };
    // Sweep-file errors render with their snippet (miette), not as `error: ...`.
    let refused = |f: &str, needles: &[&str]| {
        let r = kappa(&["check", f]);
        assert_eq!(r.code, INPUT, "{r:?}");
        assert!(!r.stderr.contains("panicked"), "{r:?}");
        for n in needles {
            assert!(r.stderr.contains(n), "stderr lacks `{n}`: {}", r.stderr);
        }
    };
    for bad in ["/tmp/x/victim", "../../../escaped"] {
        let f = write("named.toml", smoke.replace("name = \"smoke\"", &format!("name = {bad:?}")));
        refused(&f, &["named.toml:4", "name", "not a valid sweep name"]);
    }
    let f = write(
        "huge.toml",
        smoke.replace("omega = [2.0, 4.0]", "omega = { start = 1.0, stop = 2.0, num = 1000000000 }"),
    );
    let started = std::time::Instant::now();
    refused(&f, &["huge.toml", "sweep.omega", "more than 100000 values"]);
    assert!(started.elapsed() < std::time::Duration::from_secs(10));
    let f = write("nan.toml", smoke.replace("phi = 0.88", "phi = nan"));
    refused(&f, &["system.phi", "NaN"]);
}
