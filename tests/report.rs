//! The report on the smoke sweep's store: every promised file, a pinned report.md, a store
//! with a task missing, and index.html rendered in headless Chromium.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

use kappa_report::tables::VOLATILE_ROWS;
use kappa_runner::run::{RunOptions, run};
use kappa_sweep::validate::parse;

const FIGURES: [&str; 10] = [
    "fig1_elastic",
    "fig2_screened_kappa",
    "fig3_screened_omega",
    "fig3b_closed_vs_exact",
    "fig4_measured_vs_fit",
    "fig5_kappa_gamma0",
    "fig6_azimuthal",
    "fig7_harmonic",
    "fig8_wavenumber",
    "fig9_reconciling_scale",
];

fn scratch() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("kappa-report")
}

/// The smoke sweep run once per test binary into a fresh store (about 10–20 s).
fn smoke_store() -> &'static Path {
    static STORE: OnceLock<PathBuf> = OnceLock::new();
    STORE.get_or_init(|| {
        let dir = scratch().join("smoke-store");
        let _ = std::fs::remove_dir_all(&dir);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("workflows/smoke.toml");
        let text = std::fs::read_to_string(&path).expect("workflows/smoke.toml");
        let loaded = parse(Path::new("workflows/smoke.toml"), &text).expect("the smoke sweep validates");
        let opts = RunOptions {
            results: dir.clone(),
            jobs: 2,
            retry_failed: false,
            stop: Arc::new(AtomicBool::new(false)),
        };
        let summary = run(&loaded, &opts, &|_| {}).expect("the smoke sweep runs");
        assert_eq!((summary.tasks_done, summary.tasks_failed), (4, 0), "{summary:?}");
        dir
    })
}

/// The report, or `None` (a skip, with a note) when the machine has no font for the figures
/// and `KAPPA_REQUIRE_TOOLS` is not 1 (tests/setup.sh installs fonts-dejavu-core).
fn report(results: &Path, out: &Path) -> Option<kappa_report::ReportSummary> {
    report_with(results, out, None)
}

/// [`report`] in the unit `units` (`kappa report --units`).
fn report_in(results: &Path, out: &Path, units: &str) -> Option<kappa_report::ReportSummary> {
    report_with(results, out, Some(units.parse().unwrap()))
}

fn report_with(results: &Path, out: &Path, units: Option<kappa_report::units::ReportUnits>) -> Option<kappa_report::ReportSummary> {
    match kappa_report::write_report_in(results, out, units) {
        Ok(s) => Some(s),
        Err(e @ kappa_report::ReportError::NoFont { .. }) if std::env::var_os("KAPPA_REQUIRE_TOOLS").is_none_or(|v| v != "1") => {
            eprintln!("SKIPPED: {e}");
            None
        }
        Err(e) => panic!("report of {} in {units:?}: {e}", results.display()),
    }
}

fn out_dir(name: &str) -> PathBuf {
    let d = scratch().join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn the_report_writes_every_promised_file() {
    let out = out_dir("report-files");
    let Some(s) = report(smoke_store(), &out) else { return };
    assert_eq!(s.figures, FIGURES.len());
    assert_eq!((s.tasks_total, s.tasks_done, s.tasks_failed, s.tasks_missing), (4, 4, 0, 0));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for id in FIGURES {
        let svg = std::fs::read_to_string(out.join(format!("figures/{id}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 2000, "{id}.svg is empty");
        let png = std::fs::read(out.join(format!("figures/{id}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 5000, "{id}.png is empty");
        let csv = std::fs::read_to_string(out.join(format!("figures/{id}.csv"))).unwrap();
        assert!(csv.lines().count() > 2, "{id}.csv has no data");
        assert!(
            html.contains(&format!("data-figure=\"{id}\"")) && html.contains(&format!("figures/{id}.png")),
            "{id} not in index.html"
        );
        assert!(md.contains(&format!("figures/{id}.svg")), "{id} not in report.md");
    }
    for t in [
        "points",
        "tasks",
        "trends",
        "wavenumber",
        "wavenumber_tasks",
        "flags",
        "cost",
        "closed_vs_exact",
    ] {
        let p = out.join(format!("tables/{t}.csv"));
        assert!(std::fs::metadata(&p).is_ok_and(|m| m.len() > 0), "{}", p.display());
        assert!(md.contains(&format!("tables/{t}.csv")));
    }
    // Self-contained: nothing is fetched from elsewhere.
    for bad in ["http://", "https://", "<link", "src=\"http", "<script src"] {
        assert!(!html.contains(bad), "index.html contains {bad}");
    }
    for p in &s.files {
        assert!(p.starts_with(&out), "{} written outside the output directory", p.display());
    }
}

/// report.md with the rows that differ between runs (wall time, host, commit) masked.
fn normalise(md: &str) -> String {
    md.lines()
        .map(|l| match VOLATILE_ROWS.iter().find(|r| l.starts_with(&format!("| {r} |"))) {
            Some(r) => format!("| {r} | (varies) |"),
            None => l.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

#[test]
fn report_md_is_pinned_for_the_smoke_store() {
    let out = out_dir("report-snapshot");
    if report(smoke_store(), &out).is_none() {
        return;
    }
    let got = normalise(&std::fs::read_to_string(out.join("report.md")).unwrap());
    let expected_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/report/report_smoke.md");
    if std::env::var_os("KAPPA_UPDATE_SNAPSHOTS").is_some_and(|v| v == "1") {
        std::fs::write(&expected_path, &got).unwrap();
        eprintln!("updated {}", expected_path.display());
        return;
    }
    let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
    if got != expected {
        let actual = out.join("report.md.normalised");
        std::fs::write(&actual, &got).unwrap();
        let first = got
            .lines()
            .zip(expected.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(got.lines().count().min(expected.lines().count()));
        panic!(
            "report.md differs from {} from line {} on (got {}); rerun with KAPPA_UPDATE_SNAPSHOTS=1 to accept.\n got: {:?}\nwant: {:?}",
            expected_path.display(),
            first + 1,
            actual.display(),
            got.lines().nth(first),
            expected.lines().nth(first)
        );
    }
    assert!(!got.contains(env!("CARGO_TARGET_TMPDIR")), "report.md names the test machine's paths");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// A copy of the smoke store (in `name`) whose last task's result file is removed, and that
/// task's id.
fn smoke_store_without_its_last_result(name: &str) -> (PathBuf, String) {
    let partial = out_dir(name);
    copy_dir(smoke_store(), &partial);
    let text = std::fs::read_to_string(partial.join("sweeps/smoke.toml")).unwrap();
    let graph = kappa_sweep::expand(&parse(Path::new("smoke.toml"), &text).unwrap()).unwrap();
    let store = kappa_runner::store::Store::open(&partial).unwrap();
    let last = graph.tasks.last().unwrap();
    std::fs::remove_file(kappa_runner::persist::result_path(&store, &last.id)).unwrap();
    (partial, last.id.clone())
}

#[test]
fn a_store_with_a_task_missing_says_so_and_its_summary_h5_is_rewritten_without_it() {
    // The last task's result removed, as if it were still running.
    let (partial, _) = smoke_store_without_its_last_result("partial-store");
    let out = partial.join("report");
    let Some(s) = report(&partial, &out) else { return };
    assert_eq!((s.tasks_done, s.tasks_missing), (3, 1));
    assert_eq!(s.flags.get("missing"), Some(&1));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Missing tasks (no result yet) (1)") && md.contains("1 missing"), "{md}");
    // summary.h5 was written with the result now gone: the report says so and rewrites it.
    assert!(
        md.contains("summary.h5 was rewritten from the results present (summary.h5 disagrees at 1 of its 2 points"),
        "{md}"
    );
    assert_eq!(s.summary_h5, Some(kappa_report::store::SummarySync::Rewritten));
    let (stored, _) = kappa_store::read_summary(partial.join("summary.h5")).unwrap();
    let counted: usize = stored.points.iter().map(|p| p.done).sum();
    assert_eq!(counted, 3, "summary.h5 counts the three results present");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("class=\"flags bad\""));
}

/// A task the index calls failed, without a result file (an error outside the protocol's
/// outcomes, as when a disk crosses the returning wall), is counted as failed in the
/// report's status line and summary, not as missing.
#[test]
fn a_task_failed_per_the_index_without_a_result_counts_as_failed_not_missing() {
    let (partial, last) = smoke_store_without_its_last_result("failed-store");
    let index_path = partial.join("index.json");
    let mut index: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&index_path).unwrap()).unwrap();
    let entry = index.get_mut(&last).expect("the task is in the index");
    entry["status"] = serde_json::json!("failed");
    entry["error"] = serde_json::json!("checkpoint: disk id 7 has crossed the inner wall");
    std::fs::write(&index_path, serde_json::to_string_pretty(&index).unwrap()).unwrap();
    let out = partial.join("report");
    let Some(s) = report(&partial, &out) else { return };
    assert_eq!((s.tasks_done, s.tasks_failed, s.tasks_missing), (3, 1, 0));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("3 of 4 tasks done, 1 failed, 0 missing"), "{md}");
    assert!(md.contains("has crossed the inner wall"), "the failure's reason is shown");
}

/// The points and trends of a summary, each as text, sorted: two summaries agree when these do.
fn summary_text(s: &kappa_store::Summary) -> (Vec<String>, Vec<String>) {
    let mut points: Vec<String> = s.points.iter().map(|p| format!("{p:?}")).collect();
    let mut trends: Vec<String> = s.trends.iter().map(|t| format!("{t:?}")).collect();
    points.sort();
    trends.sort();
    (points, trends)
}

/// A summary.h5 written from other inputs than the store's results: every exact-model kappa
/// of the first point's results raised by 0.5, as an older analysis (another trend weighting,
/// another fit) would have left it.
fn write_stale_summary(dir: &Path) {
    let contents = kappa_report::store::read_store(dir).unwrap();
    let first = contents.graph.aggregates.first().unwrap().id.clone();
    let inputs: Vec<(kappa_store::AggregateTask, Vec<kappa_store::records::TaskResult>)> = contents
        .graph
        .aggregates
        .iter()
        .map(|a| {
            let mut results: Vec<_> = a
                .members
                .iter()
                .filter_map(|m| contents.tasks.iter().find(|t| &t.task.id == m)?.result().map(|r| r.result.clone()))
                .collect();
            if a.id == first {
                for r in &mut results {
                    for f in r.fits.iter_mut().filter(|f| f.model == "exact") {
                        f.kappa += 0.5;
                    }
                }
            }
            (a.clone(), results)
        })
        .collect();
    let provenance = kappa_store::Provenance {
        kappa_version: "kappa 0.0.0".into(),
        git_commit: None,
        host: "elsewhere".into(),
        sweep_file: "sweeps/smoke.toml".into(),
        sweep_text: String::new(),
        started_unix: 0.0,
        finished_unix: 0.0,
        wall_seconds: 0.0,
    };
    kappa_store::write_summary(dir.join("summary.h5"), &inputs, &provenance).unwrap();
}

#[test]
fn after_a_change_of_the_aggregate_inputs_the_report_and_summary_h5_agree() {
    let dir = out_dir("stale-summary-store");
    copy_dir(smoke_store(), &dir);
    write_stale_summary(&dir);
    let (stale, _) = kappa_store::read_summary(dir.join("summary.h5")).unwrap();
    let fresh = kappa_report::store::read_store(&dir).unwrap().summary;
    assert_ne!(summary_text(&stale), summary_text(&fresh), "the stale summary differs from the results");

    let out = dir.join("report");
    let Some(s) = report(&dir, &out) else { return };
    assert_eq!(s.summary_h5, Some(kappa_report::store::SummarySync::Rewritten));
    let (stored, provenance) = kappa_store::read_summary(dir.join("summary.h5")).unwrap();
    assert_eq!(summary_text(&stored), summary_text(&fresh), "summary.h5 holds the report's statistics");
    assert_ne!(provenance.host, "elsewhere", "the rewritten file carries the report's provenance");
    assert!(provenance.finished_unix >= provenance.started_unix && provenance.started_unix > 0.0);
    // What the report shows is what summary.h5 now holds: every point's kappa and gamma0 per
    // model (the smoke sweep's two frequencies are too few for a trend).
    let mut compared = 0;
    for r in csv_rows(&out.join("tables/points.csv")) {
        let omega: f64 = r[0].parse().unwrap();
        let p = stored.points.iter().find(|p| p.omega == omega).expect("the point is in summary.h5");
        let m = &p.models[&r[2]];
        // The CSV's ten significant digits.
        let num = kappa_report::figure::num;
        assert_eq!(
            (r[7].as_str(), r[11].as_str()),
            (num(m.kappa.mean).as_str(), num(m.gamma0.mean).as_str()),
            "{r:?}"
        );
        compared += 1;
    }
    assert!(compared >= 4, "{compared} rows compared");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("summary.h5 was rewritten from the results present"), "{md}");

    // A second report finds them in agreement and leaves the file as it is.
    let bytes = std::fs::read(dir.join("summary.h5")).unwrap();
    let again = report(&dir, &dir.join("report-again")).unwrap();
    assert_eq!(again.summary_h5, Some(kappa_report::store::SummarySync::Agreed));
    assert_eq!(std::fs::read(dir.join("summary.h5")).unwrap(), bytes, "an agreeing summary.h5 is not rewritten");
}

#[test]
fn a_report_in_another_unit_leaves_a_stale_summary_h5_alone() {
    let dir = out_dir("stale-summary-units");
    copy_dir(smoke_store(), &dir);
    write_stale_summary(&dir);
    let bytes = std::fs::read(dir.join("summary.h5")).unwrap();
    let Some(s) = report_in(&dir, &dir.join("report-scale"), "scale:2") else {
        return;
    };
    assert_eq!(s.summary_h5, None);
    assert_eq!(
        std::fs::read(dir.join("summary.h5")).unwrap(),
        bytes,
        "summary.h5 stays in the store's own unit"
    );
}

#[test]
fn the_first_screen_shows_the_answer_before_the_profiles_and_the_flag_digest() {
    let Some(dir) = default_report() else { return };
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let at = |needle: &str| html.find(needle).unwrap_or_else(|| panic!("{needle} not in index.html"));
    let (verdict, answer_fig, flags, profiles, theory) = (
        at("<p class=\"verdict\">"),
        at("data-figure=\"fig5_kappa_gamma0\""),
        at("id=\"flags\""),
        at("data-figure=\"fig4_measured_vs_fit\""),
        at("data-figure=\"fig1_elastic\""),
    );
    assert!(verdict < answer_fig, "the verdict leads");
    assert!(answer_fig < flags, "kappa(omega), gamma0(omega) come before the flag digest");
    assert!(answer_fig < profiles, "and before the profiles");
    assert!(flags < profiles && profiles < theory, "then the flags, the profiles, the theory");
    // The table against the paper follows the figure, before the flags.
    let paper = at("<h3>Against the paper</h3>");
    assert!(answer_fig < paper && paper < flags);
    // The flags' details are folded.
    let details = html[flags..].find("<details>").map(|i| i + flags);
    if let Some(d) = details {
        assert!(d < profiles, "the details belong to the digest");
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let at_md = |needle: &str| md.find(needle).unwrap_or_else(|| panic!("{needle} not in report.md"));
    assert!(at_md("## The answer") < at_md("figures/fig5_kappa_gamma0.svg"));
    assert!(at_md("figures/fig5_kappa_gamma0.svg") < at_md("## Flags"));
    assert!(at_md("## Flags") < at_md("figures/fig4_measured_vs_fit.svg"));
    assert!(at_md("figures/fig4_measured_vs_fit.svg") < at_md("## Theory"));
}

#[test]
fn no_task_is_flagged_for_its_per_period_chi2_alone() {
    let Some(dir) = default_report() else { return };
    // Every task's own chi^2/dof is far above 10 (per-period errors): none of that is a flag.
    let tasks = std::fs::read_to_string(dir.join("tables/tasks.csv")).unwrap();
    let huge = tasks
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(14).and_then(|c| c.parse::<f64>().ok()).is_some_and(|c| c > 10.0))
        .count();
    assert!(huge > 0, "the smoke store's per-period chi^2 are large (the premise)");
    let flags = std::fs::read_to_string(dir.join("tables/flags.csv")).unwrap();
    for l in flags.lines().skip(1).filter(|l| l.starts_with("poor_fit,")) {
        assert!(l.contains("against ensemble errors"), "a poor fit is judged against ensemble errors: {l}");
    }
    assert!(!flags.contains("κ compatible with 0"), "a kappa at 0 is a result, not a flag");
}

#[test]
fn the_reports_statistics_are_those_of_summary_h5_on_a_finished_store() {
    let contents = kappa_report::store::read_store(smoke_store()).unwrap();
    assert_eq!(contents.summary_note, None);
    let (stored, _) = kappa_store::read_summary(smoke_store().join("summary.h5")).unwrap();
    for p in &stored.points {
        let ours = contents
            .summary
            .points
            .iter()
            .find(|q| q.id == p.id)
            .expect("every stored point is in the report");
        assert_eq!(format!("{:?}", ours), format!("{:?}", p), "point {}", p.id);
    }
}

#[test]
fn a_store_kept_before_plans_is_refused_by_the_report_and_planned_again_by_the_runner() {
    let old = out_dir("store-without-plans");
    copy_dir(smoke_store(), &old);
    let plan = old.join("sweeps/smoke.plan.json");
    let written_by_the_run = std::fs::read_to_string(&plan).unwrap();
    std::fs::remove_file(&plan).unwrap();
    let err = kappa_report::write_report(&old, &old.join("report")).unwrap_err();
    assert!(
        err.to_string().contains("smoke.plan.json is missing") && err.to_string().contains("kappa status"),
        "{err}"
    );
    let plans = kappa_runner::plan::ensure_plans(&old).unwrap();
    assert_eq!(plans.len(), 1);
    assert_eq!(
        std::fs::read_to_string(&plan).unwrap(),
        written_by_the_run,
        "the plan made from the kept text is the run's"
    );
}

#[test]
fn a_directory_that_is_no_store_is_refused() {
    let dir = out_dir("not-a-store");
    std::fs::create_dir_all(&dir).unwrap();
    let err = kappa_report::write_report(&dir, &dir.join("report")).unwrap_err();
    assert!(err.to_string().contains("not a kappa result store"), "{err}");
    assert!(!dir.join("kappa-store.json").exists(), "reading must not create a store");
}

fn chromium() -> Option<PathBuf> {
    let candidates = [
        std::env::var_os("KAPPA_CHROMIUM").map(PathBuf::from),
        Some("/usr/bin/chromium".into()),
        Some("/usr/bin/chromium-browser".into()),
    ];
    candidates.into_iter().flatten().find(|p| p.is_file())
}

fn chromium_cmd(exe: &Path, profile: &Path) -> Command {
    let mut c = Command::new(exe);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(["--enable-logging=stderr", "--v=0", "--virtual-time-budget=15000"]);
    c
}

fn body_attr(dom: &str, name: &str) -> Option<String> {
    let body = &dom[dom.find("<body")?..];
    let tag = &body[..body.find('>')?];
    let at = tag.find(&format!("{name}=\""))? + name.len() + 2;
    Some(tag[at..].split('"').next()?.to_owned())
}

#[test]
fn index_html_renders_in_headless_chromium() {
    let Some(exe) = chromium() else {
        if std::env::var_os("KAPPA_REQUIRE_TOOLS").is_some_and(|v| v == "1") {
            panic!("chromium is not installed and KAPPA_REQUIRE_TOOLS=1 (apt-get install chromium)");
        }
        eprintln!("SKIPPED: chromium not found (apt-get install chromium, or set KAPPA_CHROMIUM)");
        return;
    };
    let out = out_dir("report-chromium");
    if report(smoke_store(), &out).is_none() {
        return;
    }
    let url = format!("file://{}", out.join("index.html").canonicalize().unwrap().display());

    let profile = tempfile::tempdir().unwrap();
    let dump = chromium_cmd(&exe, profile.path()).arg("--dump-dom").arg(&url).output().expect("run chromium");
    assert!(dump.status.success(), "chromium --dump-dom failed: {}", String::from_utf8_lossy(&dump.stderr));
    let dom = String::from_utf8_lossy(&dump.stdout);
    let log = String::from_utf8_lossy(&dump.stderr);
    assert_eq!(
        body_attr(&dom, "data-report-ready").as_deref(),
        Some("yes"),
        "the page's load handler did not run"
    );
    assert_eq!(
        body_attr(&dom, "data-figures-ok").as_deref(),
        Some(FIGURES.len().to_string().as_str()),
        "figures that decoded"
    );
    assert_eq!(body_attr(&dom, "data-figures-broken").as_deref(), Some("0"));
    assert_eq!(body_attr(&dom, "data-errors").as_deref(), Some("0"), "script errors on the page");
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE(") || l.contains("Uncaught")).collect();
    assert!(console.is_empty(), "console output: {console:#?}");
    for id in FIGURES {
        assert!(dom.contains(&format!("data-figure=\"{id}\"")), "{id} missing from the rendered DOM");
    }

    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).parent().unwrap().join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let profile = tempfile::tempdir().unwrap();
    let r = chromium_cmd(&exe, profile.path())
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1280,4000")
        .arg(&url)
        .output()
        .expect("run chromium");
    assert!(r.status.success(), "chromium --screenshot failed: {}", String::from_utf8_lossy(&r.stderr));
    let png = std::fs::read(&shot).expect("screenshot written");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 50_000, "screenshot is empty ({} bytes)", png.len());
    println!("screenshot of index.html: {}", shot.display());
    eprintln!("screenshot of index.html: {}", shot.display());
}

/// The default report of the smoke store, written once per test binary (`None`: no font).
fn default_report() -> Option<PathBuf> {
    static DIR: OnceLock<Option<PathBuf>> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = out_dir("units-default");
        report(smoke_store(), &out).map(|_| out)
    })
    .clone()
}

/// The rows of a CSV table as fields (the tables quote only their last field).
fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn a_report_in_relaxed_units_refits_every_task_to_the_default_reports_bits() {
    let relaxed = out_dir("units-relaxed");
    let Some(default) = default_report() else { return };
    report_in(smoke_store(), &relaxed, "relaxed").unwrap();
    for dir in ["tables", "figures"] {
        let mut names: Vec<_> = std::fs::read_dir(default.join(dir)).unwrap().map(|e| e.unwrap().file_name()).collect();
        names.sort();
        assert!(names.len() > 8, "{dir}: {names:?}");
        for name in names {
            let (a, b) = (default.join(dir).join(&name), relaxed.join(dir).join(&name));
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{} differs from {}",
                b.display(),
                a.display()
            );
        }
    }
    let (a, b) = (
        std::fs::read_to_string(default.join("report.md")).unwrap(),
        std::fs::read_to_string(relaxed.join("report.md")).unwrap(),
    );
    let sentence = " Unit: c_d from each packing's relaxed moduli (`--units relaxed`): every profile relabelled ω' = 1.0000 ω and refitted (the configurations' own factors spread by at most 0.0000); the store is unchanged.";
    assert!(b.contains(sentence), "the unit is stated");
    assert_eq!(normalise(&b.replace(sentence, "")), normalise(&a));
}

#[test]
fn a_report_at_scale_s_puts_every_point_at_omega_over_s_with_the_same_wavenumbers() {
    let scaled = out_dir("units-scale-2");
    let Some(default) = default_report() else { return };
    report_in(smoke_store(), &scaled, "scale:2").unwrap();
    let omegas = |dir: &Path| {
        csv_rows(&dir.join("tables/points.csv"))
            .iter()
            .map(|r| r[0].parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    let (before, after) = (omegas(default.as_path()), omegas(&scaled));
    assert_eq!(after, before.iter().map(|w| w * 0.5).collect::<Vec<_>>());
    // The models see kappa and omega only through q^2 = kappa^2 + omega^2 and gamma0 only
    // through gamma0 omega: the profile fixes q and gamma0 omega whatever the unit.
    // (Fits that resolve no damping, gamma0 omega < 1e-3, or whose q sits at the search's lower
    // bound, which is set in units of omega (q / omega < 0.1), are left out.)
    let waves = |dir: &Path| csv_rows(&dir.join("tables/wavenumber_tasks.csv"));
    let mut compared = 0;
    for (a, b) in waves(default.as_path()).iter().zip(waves(&scaled)) {
        assert_eq!((&a[0], &a[3]), (&b[0], &b[3]), "the same task and model");
        let degenerate = |r: &[String]| {
            let v = |c: usize| r[c].parse::<f64>().unwrap();
            v(14) < 1e-3 || v(10) < 0.1 * v(1)
        };
        if degenerate(a) || degenerate(&b) {
            continue;
        }
        for col in [10, 14] {
            let (x, y) = (a[col].parse::<f64>().unwrap(), b[col].parse::<f64>().unwrap());
            assert!((x - y).abs() <= 1e-5 * x.abs(), "column {col} of task {:?}: {x} vs {y}", &a[..4]);
        }
        compared += 1;
    }
    assert!(compared >= 4, "only {compared} fits compared");
    // The bounded fits are redone at omega / 2, not carried over.
    let kappa = |dir: &Path| csv_rows(&dir.join("tables/points.csv")).iter().map(|r| r[7].clone()).collect::<Vec<_>>();
    assert_ne!(kappa(default.as_path()), kappa(&scaled));
}

#[test]
fn a_report_in_affine_units_relabels_by_each_packings_affine_c_d() {
    let affine = out_dir("units-affine");
    let Some(default) = default_report() else { return };
    report_in(smoke_store(), &affine, "affine").unwrap();
    let md = std::fs::read_to_string(affine.join("report.md")).unwrap();
    assert!(md.contains("affine (Born) moduli (`--units affine`)"), "the unit is stated");
    let omegas = |dir: &Path| {
        csv_rows(&dir.join("tables/points.csv"))
            .iter()
            .map(|r| r[0].parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    for (w, w_aff) in omegas(default.as_path()).into_iter().zip(omegas(&affine)) {
        // Affine moduli are stiffer: c_d is larger, t_c shorter, so every label is smaller.
        assert!(w_aff < w && w_aff > 0.5 * w, "{w} -> {w_aff}");
    }
    assert!("scale:0".parse::<kappa_report::units::ReportUnits>().unwrap_err().contains("scale:S"));
    // The smoke sweep does not measure the annulus: refused, saying how to get it.
    let e = kappa_report::write_report_in(smoke_store(), &out_dir("units-annulus"), Some("annulus".parse().unwrap())).unwrap_err();
    assert!(e.to_string().contains("[units] annulus = true"), "{e}");
}

#[test]
fn figure_csvs_hold_the_true_frequencies_not_the_display_offsets() {
    let Some(default) = default_report() else { return };
    let omegas: Vec<String> = csv_rows(&default.join("tables/points.csv")).iter().map(|r| r[0].clone()).collect();
    for fig in ["fig5_kappa_gamma0", "fig8_wavenumber"] {
        // Rows `panel,series,x,y,y_err`; the series label is quoted and holds a comma, so the
        // abscissa is read from the end.
        let rows = csv_rows(&default.join(format!("figures/{fig}.csv")));
        let points: Vec<&Vec<String>> = rows.iter().filter(|r| r.iter().any(|f| f.contains("mean ± std"))).collect();
        assert!(points.len() >= 4, "{fig}: {points:?}");
        for r in points {
            let x = &r[r.len() - 3];
            assert!(omegas.contains(x), "{fig}: x = {x} is not a measured omega ({omegas:?})");
        }
    }
}
