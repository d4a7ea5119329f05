//! The two documents: `report.md` (deterministic for a given store, apart from the cost and
//! provenance rows named in [`crate::tables::VOLATILE_ROWS`]) and the self-contained
//! `index.html` (figures inline as SVG data URIs, no script or style from outside).
//!
//! Both read in the same order, the answer first: the status line, the answer (the verdict,
//! Fig. 5 with `q / omega`, the table against the paper), the further sections of
//! [`Contents::after_answer`], the flag digest (details folded), the profiles and the run's
//! other figures, the tables, the theory figures, cost and provenance.

use std::fmt::Write as _;

use base64::Engine as _;

use crate::figure::Figure;
use crate::flags::{Problem, ProblemKind};
use crate::tables::{Table, html_escape};

/// A figure with its rendered SVG.
#[derive(Debug, Clone)]
pub struct RenderedFigure {
    /// The figure.
    pub figure: Figure,
    /// Its SVG text.
    pub svg: String,
}

/// A titled table.
#[derive(Debug, Clone)]
pub struct Section {
    /// Heading.
    pub title: String,
    /// Text before the table.
    pub intro: String,
    /// The table.
    pub table: Table,
    /// Its CSV file, relative to the report.
    pub csv: Option<String>,
}

/// The first screen: what the run says about the paper's question.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The verdict, one paragraph computed from the numbers ([`crate::answer::verdict`]).
    pub verdict: String,
    /// `kappa(omega)`, `gamma0(omega)` and `q / omega` (Fig. 5).
    pub figure: RenderedFigure,
    /// The run beside the paper's fits.
    pub table: Section,
}

/// A section of its own between the answer and the flags (a regime map, say): a heading, a
/// paragraph, figures and tables.
#[derive(Debug, Clone)]
pub struct Part {
    /// Anchor of the section in index.html.
    pub id: String,
    /// Heading.
    pub title: String,
    /// Text before the figures.
    pub intro: String,
    /// Figures.
    pub figures: Vec<RenderedFigure>,
    /// Tables, after the figures.
    pub tables: Vec<Section>,
}

/// The flags as a digest: counts per point and kind, each kind in a line, details folded.
#[derive(Debug, Clone)]
pub struct Digest {
    /// Every problem, by kind.
    pub problems: Vec<Problem>,
    /// Tasks in the sweep.
    pub tasks: usize,
    /// Counts per point (rows) and kind (columns) ([`crate::flags::digest_table`]).
    pub table: Table,
    /// How the fits are judged, and where they cannot be.
    pub note: String,
}

/// Everything the documents show, in order.
#[derive(Debug, Clone)]
pub struct Contents {
    /// Title.
    pub title: String,
    /// One-paragraph status line.
    pub status: String,
    /// The answer, first.
    pub answer: Answer,
    /// Sections shown after the answer and before the flags, in order.
    pub after_answer: Vec<Part>,
    /// The flags.
    pub digest: Digest,
    /// Theory figures.
    pub theory: Vec<RenderedFigure>,
    /// Table beside the theory figures (closed form against exact).
    pub theory_table: Section,
    /// Figures of the run after the answer's: the profiles first.
    pub measured: Vec<RenderedFigure>,
    /// Result tables.
    pub tables: Vec<Section>,
    /// Cost.
    pub cost: Section,
    /// Provenance.
    pub provenance: Section,
    /// The sweep files: relative path and text.
    pub sweeps: Vec<(String, String)>,
    /// The CSV files written, relative to the report.
    pub csv_files: Vec<String>,
}

fn grouped(problems: &[Problem]) -> Vec<(ProblemKind, Vec<&Problem>)> {
    let mut out: Vec<(ProblemKind, Vec<&Problem>)> = Vec::new();
    for p in problems {
        match out.last_mut() {
            Some((k, v)) if *k == p.kind => v.push(p),
            _ => out.push((p.kind, vec![p])),
        }
    }
    out
}

/// Problems listed in full up to this many per kind; the rest are counted (all are in flags.csv).
const LIST_MAX: usize = 25;

fn flag_summary(d: &Digest) -> String {
    if d.problems.is_empty() {
        return "No flags: every task of the sweep finished, stationary, in contact with the inner wall, with fits that converged and follow the ensemble's profiles.".into();
    }
    let mut tasks: Vec<&str> = d.problems.iter().map(|p| p.task_id.as_str()).collect();
    tasks.sort_unstable();
    tasks.dedup();
    let kinds = grouped(&d.problems)
        .iter()
        .map(|(k, v)| format!("{} {}", v.len(), k.name().replace('_', " ")))
        .collect::<Vec<_>>()
        .join(", ");
    format!("{} of {} tasks flagged: {kinds}.", tasks.len(), d.tasks)
}

/// The kinds present, each with its one-line meaning.
fn kinds_explained(d: &Digest) -> Vec<(ProblemKind, &'static str)> {
    grouped(&d.problems).iter().map(|(k, _)| (*k, k.explain())).collect()
}

fn figure_md(out: &mut String, r: &RenderedFigure) {
    let f = &r.figure;
    let _ = writeln!(out, "### Fig. {}: {}\n", f.number, f.title);
    let _ = writeln!(out, "![Fig. {}](figures/{}.svg)\n", f.number, f.id);
    let _ = writeln!(out, "{}\n", f.caption);
    let _ = writeln!(out, "Files: [SVG](figures/{0}.svg), [PNG](figures/{0}.png), [data](figures/{0}.csv).\n", f.id);
}

fn section_md(out: &mut String, s: &Section, level: &str) {
    let _ = writeln!(out, "{level} {}\n", s.title);
    if !s.intro.is_empty() {
        let _ = writeln!(out, "{}\n", s.intro);
    }
    if s.table.rows.is_empty() {
        out.push_str("(none yet)\n\n");
    } else {
        out.push_str(&s.table.markdown());
        out.push('\n');
    }
    if let Some(csv) = &s.csv {
        let _ = writeln!(out, "CSV: [{csv}]({csv}).\n");
    }
}

/// A code fence longer than any run of backticks in `text` (at least three), so that nothing
/// in a sweep file's text (a comment holding ``` and then HTML, say) can end the block early:
/// the text is shown as text, never rendered.
fn code_fence(text: &str) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    "`".repeat(longest.max(2) + 1)
}

fn part_md(out: &mut String, p: &Part) {
    let _ = writeln!(out, "## {}\n", p.title);
    if !p.intro.is_empty() {
        let _ = writeln!(out, "{}\n", p.intro);
    }
    for f in &p.figures {
        figure_md(out, f);
    }
    for s in &p.tables {
        section_md(out, s, "###");
    }
}

/// `report.md`.
pub fn markdown(c: &Contents) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# {}\n", c.title);
    let _ = writeln!(out, "{}\n", c.status);
    out.push_str("## The answer\n\n");
    let _ = writeln!(out, "{}\n", c.answer.verdict);
    figure_md(&mut out, &c.answer.figure);
    section_md(&mut out, &c.answer.table, "###");
    for p in &c.after_answer {
        part_md(&mut out, p);
    }
    let d = &c.digest;
    out.push_str("## Flags\n\n");
    let _ = writeln!(out, "{}\n", flag_summary(d));
    if !d.problems.is_empty() {
        out.push_str(&d.table.markdown());
        out.push('\n');
        for (k, what) in kinds_explained(d) {
            let _ = writeln!(out, "- **{}**: {what}", k.name().replace('_', " "));
        }
        out.push('\n');
    }
    if !d.note.is_empty() {
        let _ = writeln!(out, "{}\n", d.note);
    }
    if !d.problems.is_empty() {
        let _ = writeln!(out, "<details><summary>Every flag, task by task ({})</summary>\n", d.problems.len());
        for (kind, list) in grouped(&d.problems) {
            let _ = writeln!(out, "#### {} ({})\n", kind.heading(), list.len());
            for p in list.iter().take(LIST_MAX) {
                let _ = writeln!(out, "- {}: {}", p.label, p.detail);
            }
            if list.len() > LIST_MAX {
                let _ = writeln!(out, "- … and {} more (tables/flags.csv)", list.len() - LIST_MAX);
            }
            out.push('\n');
        }
        out.push_str("</details>\n\n");
    }
    out.push_str("## The profiles and the rest of the run\n\n");
    for f in &c.measured {
        figure_md(&mut out, f);
    }
    out.push_str("## Tables\n\n");
    for s in &c.tables {
        section_md(&mut out, s, "###");
    }
    out.push_str("## Theory\n\n");
    for f in &c.theory {
        figure_md(&mut out, f);
    }
    section_md(&mut out, &c.theory_table, "###");
    section_md(&mut out, &c.cost, "##");
    section_md(&mut out, &c.provenance, "##");
    for (path, text) in &c.sweeps {
        let fence = code_fence(text);
        let _ = writeln!(out, "### {path}\n\n{fence}toml\n{}\n{fence}\n", text.trim_end());
    }
    out.push_str("## Files\n\n");
    for f in &c.csv_files {
        let _ = writeln!(out, "- [{f}]({f})");
    }
    out
}

const STYLE: &str = r#"
body { font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif; color: #1a1a1a; max-width: 1180px; margin: 0 auto; padding: 16px 24px 48px; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: 4px; margin-top: 2em; }
h3 { margin-bottom: 0.3em; }
.status { color: #333; }
.verdict { font-size: 1.05em; background: #f4f7fb; border-left: 4px solid #1f50b4; padding: 8px 14px; margin: 8px 0 12px; }
#answer figure { margin: 8px 0 12px; }
#answer h2 { margin-top: 0.6em; }
.flags { border: 2px solid; border-radius: 6px; padding: 10px 16px; margin: 16px 0 24px; }
.flags.bad { border-color: #c62828; background: #fdecea; }
.flags.some { border-color: #b08400; background: #fdf8e6; }
.flags.ok { border-color: #2e7d32; background: #edf7ed; }
.flags details { margin-top: 8px; }
.flags summary { cursor: pointer; font-weight: bold; }
.flags h2 { border: none; margin: 0 0 6px; font-size: 1.2em; }
.flags h3 { font-size: 1em; margin: 10px 0 2px; }
.flags ul { margin: 2px 0; padding-left: 22px; }
.flags li { font-size: 0.92em; }
figure { margin: 18px 0 30px; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #e3e3e3; }
figure img.single { width: 680px; }
figcaption { font-size: 0.92em; color: #333; margin-top: 6px; }
figcaption .files { color: #666; }
table { border-collapse: collapse; font-size: 0.82em; margin: 8px 0 16px; }
th, td { border: 1px solid #d0d0d0; padding: 3px 6px; text-align: left; vertical-align: top; }
td { white-space: nowrap; }
td:last-child { white-space: normal; min-width: 14em; }
.table-wrap { overflow-x: auto; }
th { background: #f3f3f3; }
tbody tr:nth-child(even) { background: #fafafa; }
pre { background: #f6f6f6; border: 1px solid #ddd; padding: 8px 12px; overflow-x: auto; font-size: 0.85em; }
nav a { margin-right: 12px; }
"#;

/// Sets `data-figures-ok`, `data-figures-broken` and `data-errors` on `<body>` once the page
/// has loaded, so that a headless browser (or a person's console) can tell the figures decoded.
const SCRIPT: &str = r#"
window.kappaErrors = [];
window.addEventListener('error', function (e) { window.kappaErrors.push(String(e.message || e)); }, true);
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.figure'));
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0 && i.naturalHeight > 0; });
  document.body.setAttribute('data-figures-ok', String(ok.length));
  document.body.setAttribute('data-figures-broken', String(imgs.length - ok.length));
  document.body.setAttribute('data-errors', String(window.kappaErrors.length));
  document.body.setAttribute('data-report-ready', 'yes');
});
"#;

fn figure_html(out: &mut String, r: &RenderedFigure) {
    let f = &r.figure;
    let data = base64::engine::general_purpose::STANDARD.encode(r.svg.as_bytes());
    let _ = writeln!(
        out,
        "<figure id=\"{id}\"><h3>Fig. {n}: {t}</h3><img class=\"figure{single}\" data-figure=\"{id}\" alt=\"Fig. {n}: {t}\" src=\"data:image/svg+xml;base64,{data}\"><figcaption>{c} <span class=\"files\">Files: <a href=\"figures/{id}.svg\">SVG</a> · <a href=\"figures/{id}.png\">PNG</a> · <a href=\"figures/{id}.csv\">data</a></span></figcaption></figure>",
        id = f.id,
        n = html_escape(&f.number),
        t = html_escape(&f.title),
        c = html_escape(&f.caption),
        single = if f.panels.len() == 1 { " single" } else { "" },
    );
}

fn section_html(out: &mut String, s: &Section, level: &str) {
    let _ = write!(out, "<{level}>{}</{level}>", html_escape(&s.title));
    if !s.intro.is_empty() {
        let _ = write!(out, "<p>{}</p>", html_escape(&s.intro));
    }
    if s.table.rows.is_empty() {
        out.push_str("<p>(none yet)</p>");
    } else {
        out.push_str(&s.table.html());
    }
    if let Some(csv) = &s.csv {
        let _ = write!(out, "<p class=\"files\">CSV: <a href=\"{0}\">{0}</a></p>", html_escape(csv));
    }
    out.push('\n');
}

fn part_html(out: &mut String, p: &Part) {
    let _ = write!(out, "<section id=\"{}\"><h2>{}</h2>", html_escape(&p.id), html_escape(&p.title));
    if !p.intro.is_empty() {
        let _ = write!(out, "<p>{}</p>", html_escape(&p.intro));
    }
    for f in &p.figures {
        figure_html(out, f);
    }
    for s in &p.tables {
        section_html(out, s, "h3");
    }
    out.push_str("</section>\n");
}

fn digest_html(out: &mut String, d: &Digest) {
    // Red when tasks are missing or failed (the sweep is not whole), amber for other flags.
    let class = if d.problems.is_empty() {
        "ok"
    } else if d.problems.iter().any(|p| matches!(p.kind, ProblemKind::Missing | ProblemKind::Failed)) {
        "bad"
    } else {
        "some"
    };
    let _ = write!(
        out,
        "<section class=\"flags {class}\" id=\"flags\"><h2>Flags</h2><p><strong>{}</strong></p>",
        html_escape(&flag_summary(d))
    );
    if !d.problems.is_empty() {
        out.push_str(&d.table.html());
        out.push_str("<ul>");
        for (k, what) in kinds_explained(d) {
            let _ = write!(
                out,
                "<li><strong>{}</strong>: {}</li>",
                html_escape(&k.name().replace('_', " ")),
                html_escape(what)
            );
        }
        out.push_str("</ul>");
    }
    if !d.note.is_empty() {
        let _ = write!(out, "<p>{}</p>", html_escape(&d.note));
    }
    if !d.problems.is_empty() {
        let _ = write!(out, "<details><summary>Every flag, task by task ({})</summary>", d.problems.len());
        for (kind, list) in grouped(&d.problems) {
            let _ = write!(out, "<h3>{} ({})</h3><ul>", html_escape(kind.heading()), list.len());
            for p in list.iter().take(LIST_MAX) {
                let _ = write!(out, "<li><strong>{}</strong>: {}</li>", html_escape(&p.label), html_escape(&p.detail));
            }
            if list.len() > LIST_MAX {
                let _ = write!(out, "<li>… and {} more (tables/flags.csv)</li>", list.len() - LIST_MAX);
            }
            out.push_str("</ul>");
        }
        out.push_str("</details>");
    }
    out.push_str("</section>\n");
}

/// `index.html`.
pub fn html(c: &Contents) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{}</title><style>{STYLE}</style><script>{SCRIPT}</script></head><body>\n",
        html_escape(&c.title)
    );
    let _ = writeln!(out, "<h1>{}</h1><p class=\"status\">{}</p>", html_escape(&c.title), html_escape(&c.status));
    out.push_str("<section id=\"answer\"><h2>The answer</h2>");
    let _ = write!(out, "<p class=\"verdict\">{}</p>", html_escape(&c.answer.verdict));
    figure_html(&mut out, &c.answer.figure);
    section_html(&mut out, &c.answer.table, "h3");
    out.push_str("</section>\n");
    let mut nav = vec![("answer".to_owned(), "The answer".to_owned())];
    nav.extend(c.after_answer.iter().map(|p| (p.id.clone(), p.title.clone())));
    for (id, name) in [
        ("flags", "Flags"),
        ("run", "The profiles"),
        ("tables", "Tables"),
        ("theory", "Theory"),
        ("cost", "Cost"),
        ("provenance", "Provenance"),
    ] {
        nav.push((id.into(), name.into()));
    }
    out.push_str("<nav>");
    for (id, name) in &nav {
        let _ = write!(out, "<a href=\"#{}\">{}</a>", html_escape(id), html_escape(name));
    }
    out.push_str("</nav>\n");
    for p in &c.after_answer {
        part_html(&mut out, p);
    }
    digest_html(&mut out, &c.digest);
    out.push_str("<h2 id=\"run\">The profiles and the rest of the run</h2>\n");
    for f in &c.measured {
        figure_html(&mut out, f);
    }
    out.push_str("<h2 id=\"tables\">Tables</h2>\n");
    for s in &c.tables {
        section_html(&mut out, s, "h3");
    }
    out.push_str("<h2 id=\"theory\">Theory</h2>\n");
    for f in &c.theory {
        figure_html(&mut out, f);
    }
    section_html(&mut out, &c.theory_table, "h3");
    out.push_str("<div id=\"cost\"></div>");
    section_html(&mut out, &c.cost, "h2");
    out.push_str("<div id=\"provenance\"></div>");
    section_html(&mut out, &c.provenance, "h2");
    for (path, text) in &c.sweeps {
        let _ = writeln!(out, "<h3>{}</h3><pre>{}</pre>", html_escape(path), html_escape(text.trim_end()));
    }
    out.push_str("<h2>Files</h2><ul>");
    for f in &c.csv_files {
        let _ = write!(out, "<li><a href=\"{0}\">{0}</a></li>", html_escape(f));
    }
    out.push_str("</ul></body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_text_holding_a_fence_and_html_stays_inside_its_code_block() {
        let text = "# note: ```\n# <script>alert(1)</script>\nversion = 1\n";
        let fence = code_fence(text);
        assert_eq!(fence, "````");
        // No line of the text is the fence or longer: CommonMark closes a block only there.
        assert!(text.lines().all(|l| !l.trim_start().starts_with(&fence)));
        assert_eq!(code_fence("version = 1"), "```");
        assert_eq!(code_fence("a `b` ``c``````"), "```````");
    }
}
