//! The summary report of a kappa result store: the paper's figures redrawn from the run (and
//! its theory figures computed by kappa), with error bars, flags, tables and provenance.
//!
//! [`write_report`] reads a results directory (a finished sweep or one still running: what
//! is missing is listed at the top) and writes into the output directory:
//! - `index.html`: self-contained (figures inline as SVG data URIs; no network, no outside
//!   script or style);
//! - `report.md`: the same content in Markdown, deterministic for a given store apart from the
//!   wall-time, host and commit rows ([`tables::VOLATILE_ROWS`]);
//! - `figures/<id>.svg`, `figures/<id>.png` (twice the SVG's pixel size) and
//!   `figures/<id>.csv` (the plotted data) for every figure;
//! - `tables/*.csv`: per point, per task, trends, flags, cost, the closed form's deviation.
//!
//! The figures need a TrueType font for their text (see [`font`]): without one the report
//! fails with [`ReportError::NoFont`], naming the package to install.

pub mod answer;
pub mod document;
pub mod error;
pub mod figure;
pub mod findings;
pub mod flags;
pub mod font;
pub mod map;
pub mod measured;
pub mod plot;
pub mod reconcile;
pub mod store;
pub mod tables;
pub mod theory;
pub mod units;
pub mod wavenumber;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use error::ReportError;
pub use flags::{Problem, ProblemKind};

use document::{Answer, Contents, Digest, Part, RenderedFigure, Section};
use figure::Figure;

/// What [`write_report`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSummary {
    /// The output directory.
    pub out_dir: PathBuf,
    /// `index.html`.
    pub index_html: PathBuf,
    /// `report.md`.
    pub report_md: PathBuf,
    /// Every file written, in the order written.
    pub files: Vec<PathBuf>,
    /// Figures drawn (each as SVG, PNG and CSV).
    pub figures: usize,
    /// Tasks in the sweep.
    pub tasks_total: usize,
    /// Tasks that completed.
    pub tasks_done: usize,
    /// Tasks without a result yet.
    pub tasks_missing: usize,
    /// Tasks that failed.
    pub tasks_failed: usize,
    /// Problems by kind (`missing`, `not_stationary`, `contact_lost`, `poor_fit`, ...).
    pub flags: BTreeMap<String, usize>,
    /// Every problem listed in the report.
    pub problems: Vec<Problem>,
    /// What became of `summary.h5` ([`store::sync_summary`]); `None` for a report in another
    /// unit, which leaves it alone.
    pub summary_h5: Option<store::SummarySync>,
    /// The answer's verdict ([`answer::verdict`]).
    pub verdict: String,
}

/// The default output directory of a results directory: `RESULTS_DIR/report`.
pub fn default_out_dir(results_dir: &Path) -> PathBuf {
    results_dir.join("report")
}

struct Writer {
    files: Vec<PathBuf>,
}

impl Writer {
    fn write(&mut self, path: PathBuf, bytes: &[u8]) -> Result<(), ReportError> {
        std::fs::write(&path, bytes).map_err(|source| ReportError::Write { path: path.clone(), source })?;
        self.files.push(path);
        Ok(())
    }

    fn mkdir(path: &Path) -> Result<(), ReportError> {
        std::fs::create_dir_all(path).map_err(|source| ReportError::Write { path: path.to_owned(), source })
    }

    fn figure(&mut self, dir: &Path, fig: Figure) -> Result<RenderedFigure, ReportError> {
        let svg = plot::render_svg(&fig)?;
        self.write(dir.join(format!("{}.svg", fig.id)), svg.as_bytes())?;
        let png = dir.join(format!("{}.png", fig.id));
        plot::render_png(&fig, &png)?;
        self.files.push(png);
        self.write(dir.join(format!("{}.csv", fig.id)), fig.to_csv().as_bytes())?;
        Ok(RenderedFigure { figure: fig, svg })
    }
}

/// Writes the report of the result store `results_dir` into `out_dir` (created if needed),
/// and rewrites the store's `summary.h5` when it holds other statistics than the report's.
pub fn write_report(results_dir: &Path, out_dir: &Path) -> Result<ReportSummary, ReportError> {
    write_report_in(results_dir, out_dir, None)
}

/// The reconciling scale of several stores' measured frequencies together ([`reconcile`]),
/// written into `out_dir`: `reconcile.md`, Fig. 9 (SVG, PNG, CSV) in `figures/` and the tables
/// `tables/reconcile_*.csv`. The stores are read, never changed.
pub fn write_reconciliation(stores: &[&Path], out_dir: &Path) -> Result<reconcile::Reconciliation, ReportError> {
    font::ensure_registered()?;
    let mut sets = Vec::new();
    let mut inputs = reconcile::ConventionInputs::default();
    let mut names = Vec::new();
    for dir in stores {
        let store = store::read_store(dir)?;
        let points = wavenumber::points(&wavenumber::compute(&store));
        sets.push(reconcile::Measured::from_points(&points));
        inputs.add(&store, dir);
        names.push(dir.display().to_string());
    }
    let r = reconcile::reconcile(reconcile::merge(sets), inputs.conventions()).ok_or_else(|| ReportError::Store {
        path: stores.first().map(|p| p.to_path_buf()).unwrap_or_default(),
        message: "fewer than two frequencies with an exact-model wavenumber fit: nothing to scan".into(),
    })?;
    let (fig_dir, table_dir) = (out_dir.join("figures"), out_dir.join("tables"));
    Writer::mkdir(&fig_dir)?;
    Writer::mkdir(&table_dir)?;
    let mut w = Writer { files: Vec::new() };
    let fig = w.figure(&fig_dir, r.figure())?;
    for (rel, text) in r.csvs() {
        w.write(out_dir.join(rel), text.as_bytes())?;
    }
    let md = format!(
        "# The scale that reconciles the paper\n\nStores: {}.\n\n{}\n\n{}\n## Sound-speed conventions on the axis of s\n\n{}\n![Fig. 9](figures/{}.svg)\n\n{}\n",
        names.join(", "),
        r.answer(),
        r.paper_table().markdown(),
        r.conventions_table().markdown(),
        fig.figure.id,
        fig.figure.caption
    );
    w.write(out_dir.join("reconcile.md"), md.as_bytes())?;
    Ok(r)
}

/// `FINDINGS.md` of the regime map in `results_dir`, with the contact-loss scans of the
/// stores `contact`, written to `out` (the stores are read, never changed).
pub fn write_findings(results_dir: &Path, contact: &[&Path], strobe: &[&Path], out: &Path) -> Result<String, ReportError> {
    let map_of = |dir: &Path| -> Result<map::RegimeMap, ReportError> {
        let store = store::read_store(dir)?;
        map::RegimeMap::of(&store, &wavenumber::compute(&store)).ok_or_else(|| ReportError::Store {
            path: dir.to_owned(),
            message: "no regime map: its tasks vary none of system.phi, protocol.amplitude, protocol.blocks and it holds no static task".into(),
        })
    };
    let main = map_of(results_dir)?;
    let maps = |dirs: &[&Path]| {
        dirs.iter()
            .map(|d| {
                let store = store::read_store(d)?;
                Ok((d.display().to_string(), map::RegimeMap::of_all(&store, &wavenumber::compute(&store))))
            })
            .collect::<Result<Vec<_>, ReportError>>()
    };
    let text = findings::findings(&main, &results_dir.display().to_string(), &maps(contact)?, &maps(strobe)?);
    kappa_store::write_atomic(out, text.as_bytes()).map_err(|e| ReportError::Write {
        path: out.to_owned(),
        source: std::io::Error::other(e.to_string()),
    })?;
    Ok(text)
}

/// [`write_report`] in another unit of time (`Some`): every profile relabelled and refitted
/// ([`units::relabel`]); the store is not modified (`summary.h5` stays in the store's unit).
pub fn write_report_in(results_dir: &Path, out_dir: &Path, in_units: Option<units::ReportUnits>) -> Result<ReportSummary, ReportError> {
    font::ensure_registered()?;
    let mut store = store::read_store(results_dir)?;
    let relabel = match in_units {
        Some(u) => Some(units::relabel(&mut store, results_dir, u)?),
        None => None,
    };
    // One source of truth: summary.h5 gets the statistics shown here (in the store's own unit).
    let summary_h5 = in_units.is_none().then(|| store::sync_summary(results_dir, &mut store));
    let wave_tasks = wavenumber::compute(&store);
    let wave_points = wavenumber::points(&wave_tasks);
    let problems = flags::problems(&store, &wave_tasks);
    let (done, failed, missing) = store.counts();

    let fig_dir = out_dir.join("figures");
    let table_dir = out_dir.join("tables");
    Writer::mkdir(&fig_dir)?;
    Writer::mkdir(&table_dir)?;
    let mut w = Writer { files: Vec::new() };

    let (fig3b, deviations) = theory::fig_closed_vs_exact()?;
    let mut theory_figs = Vec::new();
    for fig in [theory::fig1()?, theory::fig2()?, theory::fig3()?, fig3b] {
        theory_figs.push(w.figure(&fig_dir, fig)?);
    }
    let answer_fig = w.figure(&fig_dir, measured::fig5(&store, &wave_points))?;
    let mut measured_figs = Vec::new();
    for fig in [
        measured::fig4(&store),
        measured::fig6(&store),
        measured::fig7(&store),
        wavenumber::figure(&wave_points),
    ] {
        measured_figs.push(w.figure(&fig_dir, fig)?);
    }
    // The scale is relative to the relaxed unit: a report in another unit has no such axis.
    let reconciliation = match in_units {
        None | Some(units::ReportUnits::Relaxed) => reconcile::from_store(&store, results_dir, &wave_points),
        Some(_) => None,
    };
    if let Some(r) = &reconciliation {
        measured_figs.push(w.figure(&fig_dir, r.figure())?);
    }
    let regime_map = map::RegimeMap::of(&store, &wave_tasks);
    let mut map_figs = Vec::new();
    for fig in regime_map.iter().flat_map(map::RegimeMap::figures) {
        map_figs.push(w.figure(&fig_dir, fig)?);
    }

    // The prepared packings' stored costs (a packing stored before costs were kept has none).
    let packing_costs: Vec<Option<kappa_store::cost_file::JobCost>> = store
        .graph
        .packings
        .iter()
        .map(|p| kappa_store::paths::packing_path(results_dir, &p.id))
        .filter(|path| path.is_file())
        .map(|path| kappa_store::read_cost_of(&path).ok().flatten())
        .collect();
    let cost = tables::cost(&store, &packing_costs);
    let mut csvs: Vec<(&str, String)> = vec![
        ("tables/points.csv", tables::points_csv(&store)),
        ("tables/tasks.csv", tables::tasks_csv(&store)),
        ("tables/trends.csv", tables::trends_csv(&store)),
        ("tables/wavenumber.csv", wavenumber::points_csv(&wave_points)),
        ("tables/wavenumber_tasks.csv", wavenumber::tasks_csv(&wave_tasks)),
        ("tables/flags.csv", flags::flags_csv(&problems)),
        ("tables/cost.csv", tables::cost_csv(&cost)),
        ("tables/closed_vs_exact.csv", tables::deviation_csv(&deviations)),
    ];
    if let Some(r) = &reconciliation {
        csvs.extend(r.csvs());
    }
    if let Some(m) = &regime_map {
        csvs.push(("tables/map_dynamic.csv", map::RegimeMap::csv(&m.dynamic_table())));
        csvs.push(("tables/map_static.csv", map::RegimeMap::csv(&m.static_table())));
        csvs.push(("tables/map_contact.csv", map::RegimeMap::csv(&m.contact_table())));
    }
    for (rel, text) in &csvs {
        w.write(out_dir.join(rel), text.as_bytes())?;
    }

    let names: Vec<String> = store.sweeps.iter().map(|s| s.name.clone()).collect();
    let title = format!("kappa report: sweep {}", names.join(", "));
    let status = format!(
        "{} of {} tasks done, {} failed, {} missing; {} of {} packings done. Profiles in units of r_out; ω = Ω t_c with t_c = r_out / c_d.{}",
        done,
        store.tasks.len(),
        failed,
        missing,
        store.packings_done,
        store.packings,
        if missing > 0 {
            " The sweep is incomplete: the figures and tables show the tasks done so far."
        } else {
            ""
        }
    ) + store.summary_note.as_deref().unwrap_or_default()
        + &relabel.as_ref().map(units::Relabel::sentence).unwrap_or_default();
    let section = |title: &str, intro: &str, table, csv: Option<&str>| Section {
        title: title.into(),
        intro: intro.into(),
        table,
        csv: csv.map(str::to_owned),
    };
    let model = answer::headline_model(&store);
    let verdict = answer::verdict(&wave_points, &model);
    let answer = Answer {
        verdict: verdict.clone(),
        figure: answer_fig,
        table: section(
            "Against the paper",
            &format!(
                "The paper's fits (its closed form) beside the run's nearest frequency within 5%: κ and γ₀ of the {model} model, mean ± standard deviation over configurations (the fits of Fig. 5 (a), (b), bounded at κ ≥ 0), and q / ω of the refits with ensemble errors (Fig. 5 (c)). The closed form's values are in the tables below."
            ),
            answer::paper_table(&store, &wave_points, &model),
            None,
        ),
    };
    // Sections between the answer and the flags, in order: a further section of the report (a
    // regime map, say) is pushed here.
    let mut after_answer: Vec<Part> = Vec::new();
    if let Some(m) = &regime_map {
        after_answer.push(Part {
            id: "map".into(),
            title: "The regime map".into(),
            intro: "Where, over packing fraction, drive amplitude and training, the profiles are screened, how much the packing rearranged, what one static inflation gives, and where the inner wall loses contact (each point over its configurations).".into(),
            figures: map_figs,
            tables: vec![
            section(
                "Regime map: the driven annulus",
                "Per point of the map (packing fraction φ, amplitude δ, training blocks B, frequency ω) over its configurations: q/ω and κ² = q² − ω² of the exact model's wavenumber fits (with ensemble band errors), mean ± standard error, and their significance (q/ω − 1 and κ² over the standard error, shown with three or more configurations); γ₀ω; configurations in which a stationarity snapshot minimized to another equilibrium (a disk moved by more than a tenth of the small radius), and with the ContactLost flag; the largest move of the last training block. See Figs. M1–M3.",
                m.dynamic_table(),
                Some("tables/map_dynamic.csv"),
            ),
            section(
                "Regime map: the static control",
                "Static tasks (one inflation Δ, no drive) per (φ, Δ): κ² of the free-amplitude static fit, mean ± standard error over configurations and its significance (with three or more); the mean of the fits' own significances (the fits' errors miss the spatially correlated non-affine field: the ensemble decides); the fraction of non-rattlers moved non-affinely beyond a tenth of the small radius. See Fig. M4.",
                m.static_table(),
                Some("tables/map_static.csv"),
            ),
            section(
                "Regime map: contact loss",
                "Per (φ, δ, B): the frequencies run and the lowest at which some configuration lost contact with the inner wall (the ContactLost flag: fewer than half the reference's wall contacts at some sample).",
                m.contact_table(),
                Some("tables/map_contact.csv"),
            ),
            ],
        });
    }
    let unjudged = flags::unjudged_points(&store, &wave_tasks);
    let mut note = format!(
        "Fit quality is judged against ensemble errors: each profile refitted with band errors from the spread over its frequency's configurations (the table \"Refits with ensemble errors\"), poor above χ²/dof = {}. The χ²/dof the tasks recorded use per-period errors, which measure the timing noise of one configuration's deterministic oscillation rather than the disorder the theory averages over; they are shown in the tables as what they are, not flagged. A fit's κ or γ₀ compatible with 0 is a result (the answer above), not a flag.",
        flags::POOR_FIT_CHI2_DOF
    );
    if !unjudged.is_empty() {
        note.push_str(&format!(
            " At ω = {} fewer than {} configurations are done: no ensemble errors, so the fits are not judged there.",
            tables::join_labels(&unjudged),
            wavenumber::MIN_ENSEMBLE
        ));
    }
    let digest = Digest {
        table: flags::digest_table(&store, &problems),
        problems: problems.clone(),
        tasks: store.tasks.len(),
        note,
    };
    let mut contents = Contents {
        title,
        status,
        answer,
        after_answer,
        digest,
        theory_table: section(
            "The closed form's deviation from the exact solution",
            "Relative deviation of the paper's closed form from the exact solution of the boundary-value problem over χ_in ≤ χ ≤ 1, for the curves of Figs. 2 and 3.",
            tables::deviation_table(&deviations),
            Some("tables/closed_vs_exact.csv"),
        ),
        theory: theory_figs,
        measured: measured_figs,
        tables: vec![
            section(
                "Per frequency",
                "Configurations done (of the sweep's), κ and γ₀ as mean ± standard deviation over configurations, mean χ²/dof of the tasks' fits, mean amplitude ratios, and the flags the tasks recorded (tasks per flag). The χ²/dof here use each task's per-period errors, the timing noise of a deterministic oscillation: they are large by construction and say nothing of the model; the refits with ensemble errors below judge it.",
                tables::points_table(&store),
                Some("tables/points.csv"),
            ),
            section(
                "Linear trends",
                "Weighted fits y = a + b ω of the per-frequency means (weights from the standard errors of the means, std / √n with the std floored at the series' median of the spreads above 1e-3 of its largest; errors scaled by χ²/dof; needs three frequencies).",
                tables::trends_table(&store),
                Some("tables/trends.csv"),
            ),
            section(
                "Refits with ensemble errors: what the profiles fix",
                "Each task's radial profile refitted, per model, with band errors taken from the spread over the configurations done at its frequency (the standard deviation per band, when at least three are done; the column says which): a continuum theory of the ensemble-averaged field can be held to that scatter, whereas the tasks' own per-period errors (used by the fits above) measure only the temporal noise of a stationary, deterministic oscillation and make χ²/dof huge. The spread includes the task's own profile, so a model that reproduces the ensemble mean has χ²/dof ≈ (n − 1)/n (0.67 for three configurations), and with few configurations the spreads are themselves uncertain: read χ²/dof as relative. κ, γ₀: the bounded fit (κ ≥ 0), mean ± standard deviation over configurations. q / ω, κ² = q² − ω² (with its sign: negative when the profile is longer than the elastic wave at the measured c_d, which the bounded fit reports as κ = 0) and γ₀ω: the wavenumber fit (at ω / 4, the same model values). The last columns are the factors by which c_d would have to be larger for κ = 0 or for the paper's κ = ω. See Fig. 8; per task in tables/wavenumber_tasks.csv.",
                wavenumber::table(&wave_points),
                Some("tables/wavenumber.csv"),
            ),
            section("Per task", "", tables::tasks_table(&store), Some("tables/tasks.csv")),
        ],
        cost: section("Cost", "", tables::cost_table(&cost), Some("tables/cost.csv")),
        provenance: section(
            "Provenance",
            "Of the finished tasks; the sweep files the store ran follow.",
            tables::provenance_table(&store),
            None,
        ),
        sweeps: store.sweeps.iter().map(|s| (s.relative_path.clone(), s.text.clone())).collect(),
        csv_files: csvs.iter().map(|(rel, _)| (*rel).to_owned()).collect(),
    };
    if let Some(r) = &reconciliation {
        // After the refits whose points it uses.
        let at = contents.tables.len().saturating_sub(1);
        contents.tables.insert(
            at,
            section(
                "The scale that reconciles the paper",
                &r.answer(),
                r.paper_table(),
                Some("tables/reconcile_paper.csv"),
            ),
        );
        contents.tables.insert(
            at + 1,
            section(
                "Sound-speed conventions on the axis of s",
                "s = the convention's c_d over the relaxed one (mean ± standard deviation over the configurations where it varies); χ² of the paper's figures in that unit, where s lies in the scanned range. See Fig. 9.",
                r.conventions_table(),
                Some("tables/reconcile_conventions.csv"),
            ),
        );
    }
    let report_md = out_dir.join("report.md");
    w.write(report_md.clone(), document::markdown(&contents).as_bytes())?;
    let index_html = out_dir.join("index.html");
    w.write(index_html.clone(), document::html(&contents).as_bytes())?;

    Ok(ReportSummary {
        out_dir: out_dir.to_owned(),
        index_html,
        report_md,
        files: w.files,
        figures: contents.theory.len() + contents.measured.len() + 1 + contents.after_answer.iter().map(|p| p.figures.len()).sum::<usize>(),
        tasks_total: store.tasks.len(),
        tasks_done: done,
        tasks_missing: missing,
        tasks_failed: failed,
        flags: flags::counts(&problems),
        problems,
        summary_h5,
        verdict,
    })
}
