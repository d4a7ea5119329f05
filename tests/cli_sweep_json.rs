//! `kappa check` reports every problem of a file in one run; `kappa status`, `plan` and
//! `explain` print JSON with `--json` (the schemas of docs/cli-json.md) and take a results
//! directory as well as a sweep file.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn kappa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kappa")).args(args).output().expect("run kappa")
}

fn json(args: &[&str]) -> Value {
    let out = kappa(args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "`kappa {}` failed:\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("`kappa {}` printed no JSON ({e}):\n{stdout}", args.join(" ")))
}

/// The smoke sweep, run once into a store shared by the tests below.
fn store() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = kappa(&["run", repo("workflows/smoke.toml").to_str().unwrap(), "--results", dir.path().to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        dir
    })
    .path()
}

/// A bad value, an unknown key and a NaN, in three sections: one `kappa check` used to show
/// the first only; now each comes with its file, line, column, key and what is allowed.
#[test]
fn check_reports_three_independent_problems_in_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("workflows/smoke.toml"))
        .unwrap()
        .replace("phi = 0.88", "phi = nan")
        .replace("blocks = 2", "blokcs = 2")
        .replace("bands = 6", "bands = \"six\"");
    let file = dir.path().join("three.toml");
    std::fs::write(&file, &text).unwrap();
    let line_of = |needle: &str| text.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    let out = kappa(&["check", file.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("3 problem(s) in the sweep file"), "{stderr}");
    for (line, column, key, help) in [
        (line_of("phi"), 7, "system.phi: packing fraction NaN", "a packing fraction in (0.80, 0.9069)"),
        (line_of("blokcs"), 1, "protocol.blokcs: unknown key", "did you mean `blocks`?"),
        (line_of("bands"), 9, "analysis.bands: invalid type", "expected a non-negative integer"),
    ] {
        let at = format!("three.toml:{line}:{column}: {key}");
        assert!(stderr.contains(&at), "no `{at}`:\n{stderr}");
        assert!(stderr.contains(help), "no `{help}`:\n{stderr}");
    }
}

#[test]
fn status_json_lists_every_job_with_its_state() {
    let d = store().to_str().unwrap();
    let s = json(&["status", d, "--json"]);
    assert_eq!(s["results"], d);
    assert_eq!(s["total"], 6, "{s:#}");
    assert_eq!(s["counts"]["done"], 6, "{s:#}");
    assert_eq!(s["unverified"], 0);
    let jobs = s["jobs"].as_array().unwrap();
    assert_eq!(jobs.len(), 6, "every job, not only the failed and running ones");
    let kinds: Vec<&str> = jobs.iter().map(|j| j["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds.iter().filter(|k| **k == "packing").count(), 2, "{kinds:?}");
    for j in jobs {
        assert_eq!(j["id"].as_str().unwrap().len(), 32, "{j}");
        assert_eq!(j["state"], "done", "{j}");
        assert!(j["holder"].is_null() && j["error"].is_null(), "{j}");
        assert!(j["flags"].is_u64() && j["label"].is_string() && j["phase"].is_string(), "{j}");
        assert_eq!(j["cost"]["sessions"], 1, "{j}");
        assert!(j["cost"]["cpu_seconds"].as_f64().is_some_and(|s| s > 0.0), "{j}");
    }
    // What the six jobs cost, in total and per phase.
    let cost = &s["cost"];
    assert_eq!((&cost["jobs_with_cost"], &cost["jobs_without_cost"]), (&6.into(), &0.into()), "{cost:#}");
    let phases: Vec<&String> = cost["phases"].as_object().unwrap().keys().collect();
    for p in ["preparation", "moduli", "inflate", "train", "measure", "stationarity", "fit"] {
        assert!(phases.iter().any(|q| *q == p), "{p} in {phases:?}");
    }
    let sum: f64 = cost["phases"].as_object().unwrap().values().map(|p| p["cpu_seconds"].as_f64().unwrap()).sum();
    assert!((sum - cost["cpu_seconds"].as_f64().unwrap()).abs() < 1e-9, "{cost:#}");
    assert!(cost["particle_steps"].as_u64().unwrap() > 0 && cost["force_evaluations"].as_u64().unwrap() > 0);
    let text = String::from_utf8_lossy(&kappa(&["status", d]).stdout).into_owned();
    assert!(
        text.contains("cost of 6 finished job(s)") && text.contains("per phase, wall / CPU s: preparation"),
        "{text}"
    );
}

#[test]
fn plan_json_of_a_results_directory_equals_that_of_its_sweep_file() {
    let d = store().to_str().unwrap();
    let from_dir = json(&["plan", d, "--json"]);
    let from_file = json(&["plan", repo("workflows/smoke.toml").to_str().unwrap(), "--results", d, "--json"]);
    for p in [&from_dir, &from_file] {
        assert_eq!(p["tasks"], 4, "{p:#}");
        assert_eq!(p["tasks_done"], 4, "{p:#}");
        assert_eq!(p["particle_steps_to_do"], 0.0, "{p:#}");
        assert!(p["particle_steps"].as_f64().unwrap() > 0.0);
        assert!(p["particle_steps_per_s"].as_f64().is_some_and(|r| r > 0.0), "{p:#}");
        // Calibrated on the stored costs of its own finished jobs; nothing left to do.
        let c = &p["calibration"];
        assert_eq!(
            (&c["source"], &c["tasks_with_cost"], &c["packings_with_cost"]),
            (&"stored".into(), &4.into(), &2.into()),
            "{c:#}"
        );
        for rate in ["measure", "train", "fire"] {
            assert_eq!(c[rate]["source"], "stored", "{c:#}");
            assert!(c[rate]["per_cpu_second"].as_f64().is_some_and(|r| r > 0.0), "{c:#}");
        }
        assert_eq!((&p["cpu_seconds_to_do"], &p["wall_seconds_to_do"]), (&0.0.into(), &0.0.into()), "{p:#}");
        let sweeps = p["sweeps"].as_array().unwrap();
        assert_eq!(sweeps.len(), 1);
        assert_eq!(sweeps[0]["name"], "smoke");
        assert_eq!(sweeps[0]["packings"].as_array().unwrap().len(), 2);
        for t in sweeps[0]["tasks"].as_array().unwrap() {
            assert_eq!(t["done"], true, "{t}");
            assert!(t["omega"] == 2.0 || t["omega"] == 4.0, "{t}");
            assert!(t["axes"].as_object().unwrap().is_empty());
        }
    }
    assert_eq!(from_dir["sweeps"][0]["tasks"], from_file["sweeps"][0]["tasks"]);
    assert_eq!(from_dir["sweeps"][0]["file"], format!("{d}/sweeps/smoke.toml"));
    // Against a store that does not exist yet, everything is to do.
    let fresh = tempfile::tempdir().unwrap();
    let none = fresh.path().join("none");
    let sweep = repo("workflows/smoke.toml");
    let plan_fresh = |extra: &[&str]| {
        let mut args = vec!["plan", sweep.to_str().unwrap(), "--results", none.to_str().unwrap(), "--json"];
        args.extend_from_slice(extra);
        json(&args)
    };
    let p = plan_fresh(&[]);
    assert_eq!(p["tasks_done"], 0);
    assert_eq!(p["particle_steps_to_do"], p["particle_steps"]);
    assert_eq!(p["calibration"]["source"], "this machine", "{p:#}");
    let cpu = p["cpu_seconds_to_do"].as_f64().unwrap();
    assert!(cpu > 0.0 && p["cpu_seconds_to_do_by_phase"]["moduli"].as_f64().unwrap() > 0.0, "{p:#}");
    assert!(p["wall_seconds_to_do"].as_f64().unwrap() <= cpu, "{p:#}");
    for t in p["sweeps"][0]["tasks"].as_array().unwrap() {
        assert!(t["cpu_seconds"].as_f64().is_some_and(|s| s > 0.0), "{t}");
    }
    // One job at a time: the wall time is the CPU time of everything to do.
    let one = plan_fresh(&["--jobs", "1"]);
    let (wall, cpu) = (one["wall_seconds_to_do"].as_f64().unwrap(), one["cpu_seconds_to_do"].as_f64().unwrap());
    assert!((wall - cpu).abs() < 1e-9 * cpu && one["jobs"] == 1, "{one:#}");
}

/// A store written before costs were kept (its files without `/cost`): `status` shows the
/// cost as "—" (null in JSON), `plan` calibrates on this machine, nothing fails.
#[test]
fn a_store_without_costs_shows_them_as_absent_and_plans_on_this_machine() {
    let copy = tempfile::tempdir().unwrap();
    let d = copy.path().join("store");
    assert!(Command::new("cp").arg("-a").arg(store()).arg(&d).status().unwrap().success());
    let d = d.as_path();
    for kind in ["tasks", "packings"] {
        for e in std::fs::read_dir(d.join(kind)).unwrap() {
            let dir = e.unwrap().path();
            if kind == "tasks" {
                let path = dir.join("result.h5");
                let mut r = kappa_store::read_stored_result(&path).unwrap();
                r.cost = None;
                kappa_store::write_stored_result(&path, &r).unwrap();
            } else {
                let path = dir.join("packing.h5");
                let (mut p, prov, params) = kappa_store::read_packing(&path).unwrap();
                p.cost = None;
                kappa_store::write_packing(&path, &p, &prov, &params).unwrap();
            }
        }
    }
    let d = d.to_str().unwrap();
    let s = json(&["status", d, "--json"]);
    assert_eq!(s["counts"]["done"], 6, "{s:#}");
    assert!(s["cost"].is_null(), "{s:#}");
    assert!(s["jobs"].as_array().unwrap().iter().all(|j| j["cost"].is_null()), "{s:#}");
    let text = String::from_utf8_lossy(&kappa(&["status", d]).stdout).into_owned();
    assert!(text.contains("cost: — (6 finished job(s), stored before costs were kept)"), "{text}");
    let p = json(&["plan", d, "--json"]);
    assert_eq!((&p["calibration"]["source"], &p["tasks_done"]), (&"this machine".into(), &4.into()), "{p:#}");
}

#[test]
fn explain_json_finds_a_job_by_prefix_in_a_results_directory() {
    let d = store().to_str().unwrap();
    let plan = json(&["plan", d, "--json"]);
    let task = &plan["sweeps"][0]["tasks"][0];
    let id = task["id"].as_str().unwrap();
    let e = json(&["explain", d, &id[..10], "--json"]);
    assert_eq!(e["kind"], "task");
    assert_eq!(e["id"], id);
    assert_eq!(e["sweep"], "smoke");
    assert_eq!(e["state"], "done");
    assert_eq!(e["packing_id"], task["packing_id"]);
    assert_eq!(e["params"]["system"]["n"], 240, "{e:#}");
    assert_eq!(e["outcome"], "Completed", "{e:#}");
    assert!(e["result"].as_str().unwrap().ends_with(&format!("{id}/result.h5")), "{e:#}");
    assert!(e["checkpoint"].is_null() && e["running"].is_null());
    assert_eq!(e["made_by"]["other_version"], false, "{e:#}");
    let same = json(&["explain", repo("workflows/smoke.toml").to_str().unwrap(), id, "--results", d, "--json"]);
    assert_eq!(same, e);
    let packing = json(&["explain", d, task["packing_id"].as_str().unwrap(), "--json"]);
    assert_eq!((&packing["kind"], &packing["state"]), (&"packing".into(), &"done".into()), "{packing:#}");
    assert!(packing["params"].is_null());
    // The text output is the same explanation.
    let text = String::from_utf8_lossy(&kappa(&["explain", d, id]).stdout).into_owned();
    assert!(text.contains(&format!("task {id}")) && text.contains("done: "), "{text}");
    // An ambiguous prefix (every id starts with some hex digit) is a usage error.
    let out = kappa(&["explain", d, "", "--json"]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("matches 6 jobs of this sweep"));
}
