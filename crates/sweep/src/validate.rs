//! Loading a sweep file: parse, then check every value and combination, reporting each
//! problem at its key with what would be valid. No run starts on a file with any problem.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{SweepError, SweepErrors};
use crate::schema::{Axis, SWEEP_FORMAT_VERSION, Seeds, SweepFile};
use crate::spans::SpanMap;

pub use crate::loaded::LoadedSweep;
use crate::point::problem;
pub use crate::point::{Problem, check_point};

/// Reads, parses and validates `path`.
pub fn load(path: impl AsRef<Path>) -> Result<LoadedSweep, SweepErrors> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| SweepError::file_level(path, format!("cannot read the sweep file: {e}")))?;
    parse(path, &text)
}

/// Most keys set aside in one pass over a file before its other problems are looked for.
const MAX_KEY_ERRORS: usize = 32;

/// Deserializes `text`, collecting every key-level problem (a bad value, an unknown key) in one
/// pass: each offending key, with its value and any table under it, is blanked out (spaces, so
/// every other key keeps its line and column) and the text is read again, the key taking its
/// default; a required key takes a placeholder instead. `None` when a problem leaves nothing to
/// read on (a syntax error, a table that cannot be set aside).
fn deserialize_all(path: &Path, text: &str, spans: &SpanMap, errors: &mut Vec<SweepError>) -> Option<SweepFile> {
    let mut current = text.to_owned();
    let mut blanked: Vec<(String, std::ops::Range<usize>)> = Vec::new();
    for _ in 0..MAX_KEY_ERRORS {
        let e = match toml::from_str::<SweepFile>(&current) {
            Ok(file) => return Some(file),
            Err(e) => e,
        };
        // A required key is missing because its bad value was blanked (and already reported):
        // a valid placeholder goes where it was, so that the rest can still be read.
        if let Some(name) = e.message().strip_prefix("missing field `").and_then(|r| r.split('`').next())
            && let Some((key, lines)) = blanked.iter().find(|(b, _)| b == name || b.ends_with(&format!(".{name}")))
        {
            let stand_in = REQUIRED_PLACEHOLDERS.iter().find(|(k, _)| k == key).map(|(_, v)| *v)?;
            if stand_in.len() > lines.len() || current[lines.clone()].contains('=') {
                return None;
            }
            current.replace_range(lines.start..lines.start + stand_in.len(), stand_in);
            continue;
        }
        let span = e.span().unwrap_or(0..0);
        let key = spans.path_at(span.start);
        errors.extend(parse_error(path, text, spans, &e).errors);
        let extent = key.as_deref().and_then(|k| key_extent(&current, k))?;
        let lines = blank_lines(&mut current, extent);
        blanked.push((key.expect("an extent has a key"), lines));
    }
    None
}

/// What a required key reads as once its bad value is set aside (short enough to fit the line
/// it replaces).
const REQUIRED_PLACEHOLDERS: [(&str, &str); 2] = [("version", "version=1"), ("sweep.omega", "omega=[1]")];

/// The bytes `path` occupies in `text`: from its key to the end of its value and of every key
/// and value under it (a `[table]` ends where its last key does).
fn key_extent(text: &str, path: &str) -> Option<std::ops::Range<usize>> {
    fn end_of(v: &toml::Spanned<toml::de::DeValue<'_>>) -> usize {
        match v.get_ref() {
            toml::de::DeValue::Table(t) => t.iter().map(|(k, v)| k.span().end.max(end_of(v))).fold(v.span().end, usize::max),
            _ => v.span().end,
        }
    }
    fn find(table: &toml::de::DeTable<'_>, rest: &str) -> Option<std::ops::Range<usize>> {
        table.iter().find_map(|(k, v)| {
            let name = k.get_ref();
            if rest == name.as_ref() {
                Some(k.span().start..end_of(v).max(k.span().end))
            } else if let (Some(deeper), toml::de::DeValue::Table(t)) = (rest.strip_prefix(&format!("{name}.")), v.get_ref()) {
                find(t, deeper)
            } else {
                None
            }
        })
    }
    let doc = toml::de::DeTable::parse(text).ok()?;
    find(doc.get_ref(), path)
}

/// Replaces the whole lines covering `range` with spaces, newlines kept; returns those lines.
fn blank_lines(text: &mut String, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
    let start = text[..range.start].rfind('\n').map_or(0, |i| i + 1);
    let end = text[range.end.max(range.start)..]
        .find('\n')
        .map_or(text.len(), |i| range.end.max(range.start) + i);
    // One byte per byte, so that every later offset stays put.
    let blank: String = text.as_bytes()[start..end].iter().map(|&b| if b == b'\n' { '\n' } else { ' ' }).collect();
    text.replace_range(start..end, &blank);
    start..end
}

/// Parses and validates `text` as the content of `path`, reporting every problem in one pass:
/// those of keys (bad values, unknown keys), of the file, and of each point's parameters.
pub fn parse(path: &Path, text: &str) -> Result<LoadedSweep, SweepErrors> {
    let spans = SpanMap::new(text);
    let mut errors = Vec::new();
    let Some(file) = deserialize_all(path, text, &spans, &mut errors) else {
        return Err(SweepErrors { errors });
    };
    let loaded = LoadedSweep {
        path: path.to_owned(),
        text: text.to_owned(),
        file,
        spans,
    };
    let mut problems = check_file(&loaded.file);
    // A bad `omega` already reported and set aside reads as absent: not missing as well.
    if errors.iter().any(|e| e.key == "sweep.omega") {
        problems.retain(|p| !(p.path == "sweep" && p.message.contains("`omega`")));
    }
    if loaded.file.name.is_none()
        && let Err(message) = check_name(&loaded.name())
    {
        problems.push(problem(
            "name",
            format!("the file's stem is the sweep's name, and {message}"),
            format!("add `name = \"...\"` ({NAME_RULE}) or rename the file"),
        ));
    }
    errors.extend(problems.into_iter().map(|p| loaded.error(&p.path, p.message, p.help)));
    // The axes are expanded once here so that every point's parameters are checked too, as
    // long as they are small enough to materialize.
    if axes_bounded(&loaded.file)
        && let Err(e) = crate::expand::expand(&loaded)
    {
        errors.extend(e.errors);
    }
    if errors.is_empty() {
        Ok(loaded)
    } else {
        errors.sort_by_key(|e| (e.line, e.column));
        // A key set aside and then checked at its default can be named twice.
        errors.dedup_by(|a, b| (a.line, a.column, &a.key, &a.message) == (b.line, b.column, &b.key, &b.message));
        Err(SweepErrors { errors })
    }
}

fn parse_error(path: &Path, text: &str, spans: &SpanMap, e: &toml::de::Error) -> SweepErrors {
    let span = e.span().unwrap_or(0..0);
    let raw = e.message().trim().to_owned();
    let key = spans.path_at(span.start).unwrap_or_else(|| "(file)".into());
    let (message, help) = explain_serde_message(&raw);
    SweepError::at(path, text, span, key, message, help).into()
}

/// Rewrites serde's messages into what to change: the nearest valid key for an unknown one.
fn explain_serde_message(raw: &str) -> (String, Option<String>) {
    if let Some(rest) = raw.strip_prefix("unknown field `") {
        let (name, tail) = rest.split_once('`').unwrap_or((rest, ""));
        let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        let nearest = expected
            .iter()
            .map(|cand| (strsim::damerau_levenshtein(name, cand), *cand))
            .min()
            .filter(|(d, cand)| *d <= 3.max(cand.len() / 3));
        let valid = expected.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ");
        let help = match nearest {
            Some((_, cand)) => format!("did you mean `{cand}`? valid keys here: {valid}"),
            None => format!("valid keys here: {valid}"),
        };
        return (format!("unknown key `{name}`"), Some(help));
    }
    if let Some(rest) = raw.strip_prefix("missing field `") {
        let name = rest.split('`').next().unwrap_or(rest);
        return (
            format!("missing required key `{name}`"),
            Some(format!("add `{name} = ...`; see the README's sweep-file reference")),
        );
    }
    if raw.starts_with("data did not match any variant of untagged enum Axis") {
        return (
            "not a valid axis".into(),
            Some("write a list `[1.0, 2.0]`, `{ start = 1.0, stop = 6.0, num = 8 }` or `{ start = 1.0, stop = 6.0, step = 0.5 }`".into()),
        );
    }
    if raw.starts_with("data did not match any variant of untagged enum Seeds") {
        return (
            "not a valid seed list".into(),
            Some("write a count `10` or a list of non-negative integers `[0, 3, 7]`".into()),
        );
    }
    if let Some(rest) = raw.strip_prefix("invalid type: ")
        && let Some((found, expected)) = rest.split_once(", expected ")
    {
        let valid = match expected {
            "u32" | "u64" | "usize" => "a non-negative integer",
            "f64" | "f32" => "a number",
            "a boolean" => "`true` or `false`",
            "a string" => "a quoted string",
            "a sequence" => "a list `[...]`",
            other => other,
        };
        return (format!("invalid type: {found}"), Some(format!("expected {valid}")));
    }
    (raw.to_owned(), None)
}

/// Most values one axis may have: the axes are materialized when a file is checked, and a
/// sweep of more frequencies than this is a typo, not a plan.
pub const MAX_AXIS_VALUES: usize = 100_000;

/// Most tasks (points of the product of the axes) one sweep may have.
pub const MAX_TASKS: usize = 1_000_000;

/// How many values `axis` has, computed without materializing them (`None`: more than
/// [`MAX_AXIS_VALUES`], or a range that is not finite).
pub fn axis_len(axis: &Axis) -> Option<usize> {
    let n = match *axis {
        Axis::List(ref v) => v.len(),
        Axis::Linspace { num, .. } => num as usize,
        Axis::Range { start, stop, step } => {
            let count = (stop - start) / step;
            if !(count.is_finite() && count < MAX_AXIS_VALUES as f64) {
                return None;
            }
            // The exact count is the schema's; the range is small enough to build.
            axis.values().len()
        }
    };
    (n <= MAX_AXIS_VALUES).then_some(n)
}

/// The number of points of the axes of `lengths` (by name) with `zip`'s groups advancing
/// together (a group counts as its longest member), `None` on overflow.
fn task_count(lengths: &BTreeMap<String, usize>, zip: &[Vec<String>]) -> Option<usize> {
    let mut free = lengths.clone();
    let mut count = 1usize;
    for group in zip {
        let longest = group.iter().filter_map(|name| free.remove(name)).max().unwrap_or(1);
        count = count.checked_mul(longest.max(1))?;
    }
    free.values().try_fold(count, |acc, &n| acc.checked_mul(n.max(1)))
}

/// The number of values of each axis (`omega`, `seeds` and the further ones), `None` when one
/// is too long to materialize.
fn axis_lengths(f: &SweepFile) -> Option<BTreeMap<String, usize>> {
    let mut lengths = BTreeMap::new();
    for (name, axis) in std::iter::once(("omega", &f.sweep.omega)).chain(f.sweep.axes.iter().map(|(k, a)| (k.as_str(), a))) {
        lengths.insert(name.to_owned(), axis_len(axis)?);
    }
    // A static sweep has one (absent) frequency per point.
    if !f.experiment.is_dynamic() {
        lengths.insert("omega".to_owned(), 1);
    }
    let seeds = match &f.sweep.seeds {
        Seeds::Count(n) => usize::try_from(*n).unwrap_or(usize::MAX),
        Seeds::List(v) => v.len(),
    };
    lengths.insert("seeds".to_owned(), seeds);
    Some(lengths)
}

/// Whether the sweep's points are few enough to expand (and so to check one by one).
fn axes_bounded(f: &SweepFile) -> bool {
    axis_lengths(f).and_then(|l| task_count(&l, &f.sweep.zip)).is_some_and(|n| n <= MAX_TASKS)
}

fn check_axis(path: &str, axis: &Axis, out: &mut Vec<Problem>) {
    if let Axis::Linspace { num, .. } = *axis
        && num as usize > MAX_AXIS_VALUES
    {
        out.push(problem(
            path,
            format!("`num` = {num}: more than {MAX_AXIS_VALUES} values"),
            format!("at most {MAX_AXIS_VALUES} values per axis (split the sweep into several files)"),
        ));
        return;
    }
    match *axis {
        Axis::Linspace { start, stop, num } => {
            if num < 1 {
                out.push(problem(path, "`num` = 0", "at least 1 value"));
            }
            if !(start.is_finite() && stop.is_finite()) {
                out.push(problem(path, "non-finite range", "finite `start` and `stop`"));
            }
        }
        Axis::Range { start, stop, step } => {
            if !(step.is_finite() && step > 0.0) {
                out.push(problem(path, format!("`step` = {step}"), "a step > 0"));
            } else if !(start.is_finite() && stop.is_finite() && stop >= start) {
                out.push(problem(path, format!("`start` = {start}, `stop` = {stop}"), "finite values with stop >= start"));
            } else if axis_len(axis).is_none() {
                out.push(problem(
                    path,
                    format!("more than {MAX_AXIS_VALUES} values"),
                    format!("a coarser step: at most {MAX_AXIS_VALUES} values per axis"),
                ));
                return;
            }
        }
        Axis::List(ref v) => {
            if v.is_empty() {
                out.push(problem(path, "an empty list", "at least one value"));
            }
        }
    }
    let values = axis.values();
    if values.iter().any(|v| !v.is_finite()) {
        out.push(problem(path, "a value is not finite", "finite numbers"));
    }
    let mut sorted = values.clone();
    sorted.sort_by(f64::total_cmp);
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        out.push(problem(
            path,
            "a value appears twice",
            "distinct values (a repeated value would be the same task)",
        ));
    }
}

/// Longest sweep name: it becomes a file name (`sweeps/<name>.toml`) and part of Slurm job
/// names, well inside every filesystem's 255 bytes.
pub const MAX_NAME_LEN: usize = 64;

/// What a sweep name may be, for error messages.
pub const NAME_RULE: &str = "1 to 64 ASCII letters, digits, `.`, `_` or `-`, starting with a letter or a digit";

/// Checks that `name` is a single safe path component: it names `sweeps/<name>.toml` in the
/// results directory and Slurm jobs, so no separator, no `..`, nothing a shell or an
/// `#SBATCH` line would read specially.
pub fn check_name(name: &str) -> Result<(), String> {
    let first_ok = name.chars().next().is_some_and(|c| c.is_ascii_alphanumeric());
    let chars_ok = name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if !first_ok || !chars_ok || name.len() > MAX_NAME_LEN {
        return Err(format!("{name:?} is not a valid sweep name"));
    }
    Ok(())
}

/// The frequency axis and the other axes against the experiment's kind: a dynamic experiment
/// needs frequencies, a static one has none and varies only what it uses.
fn check_experiment(f: &SweepFile, out: &mut Vec<Problem>) {
    if f.experiment.is_dynamic() {
        if !f.sweep.has_omega() {
            out.push(problem(
                "sweep",
                "missing required key `omega`",
                "a dynamic experiment needs `omega = [...]` in [sweep] (or `kind = \"static\"` in [experiment])",
            ));
        }
        return;
    }
    if f.sweep.has_omega() {
        out.push(problem(
            "sweep.omega",
            "a static experiment has no frequency",
            "leave `omega` out of a sweep whose [experiment] kind is \"static\"",
        ));
    }
    for name in f.sweep.axes.keys().filter(|n| !crate::point::used_by_static(n)) {
        out.push(problem(
            &format!("sweep.axes.{name}"),
            format!("a static experiment does not use `{name}`"),
            format!(
                "a static sweep varies [system], [packing], [units] or {}",
                crate::point::STATIC_PARAMETERS.join(", ")
            ),
        ));
    }
}

/// Checks the parts of a file that are not the parameters of one point.
pub fn check_file(f: &SweepFile) -> Vec<Problem> {
    let mut out = Vec::new();
    if let Some(name) = &f.name
        && let Err(message) = check_name(name)
    {
        out.push(problem("name", message, NAME_RULE));
    }
    if f.version != SWEEP_FORMAT_VERSION {
        out.push(problem(
            "version",
            format!("sweep-file version {}", f.version),
            format!("this kappa reads version {SWEEP_FORMAT_VERSION}"),
        ));
    }
    // `check_experiment` says whether an absent `omega` is allowed.
    if f.sweep.has_omega() {
        check_axis("sweep.omega", &f.sweep.omega, &mut out);
    }
    check_experiment(f, &mut out);
    for (name, axis) in &f.sweep.axes {
        check_axis(&format!("sweep.axes.{name}"), axis, &mut out);
    }
    // Everything below materializes the axes: not before their sizes are known to be bounded.
    let Some(lengths) = axis_lengths(f) else {
        return out;
    };
    if task_count(&lengths, &f.sweep.zip).is_none_or(|n| n > MAX_TASKS) {
        out.push(problem(
            "sweep",
            "more tasks than one sweep file may hold (the product of its axes)",
            format!("at most {MAX_TASKS} tasks per sweep file (split the sweep into several files)"),
        ));
        return out;
    }
    for v in f.sweep.omega.values() {
        if !(v > 0.0 && v < 1e3) {
            out.push(problem("sweep.omega", format!("omega = {v}"), "dimensionless frequencies in (0, 1000)"));
            break;
        }
    }
    match &f.sweep.seeds {
        Seeds::Count(0) => out.push(problem("sweep.seeds", "0 seeds", "a count >= 1 or a non-empty list")),
        Seeds::Count(n) if *n > 100_000 => out.push(problem("sweep.seeds", format!("{n} seeds"), "at most 100000")),
        Seeds::List(v) => {
            let mut s = v.clone();
            s.sort();
            s.dedup();
            if v.is_empty() {
                out.push(problem("sweep.seeds", "an empty list", "a count >= 1 or a non-empty list"));
            } else if s.len() != v.len() {
                out.push(problem("sweep.seeds", "a seed appears twice", "distinct seeds"));
            }
        }
        _ => {}
    }
    for name in f.sweep.axes.keys() {
        let path = format!("sweep.axes.{name}");
        if let Err(help) = crate::point::check_axis_path(name) {
            out.push(Problem {
                path: path.clone(),
                message: format!("`{name}` is not a scalar parameter"),
                help: Some(help),
            });
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for (g, group) in f.sweep.zip.iter().enumerate() {
        let path = "sweep.zip";
        if group.len() < 2 {
            out.push(problem(
                path,
                format!("group {} has {} axis", g + 1, group.len()),
                "at least two axes per group",
            ));
        }
        let mut len = None;
        for name in group {
            let n = match name.as_str() {
                "omega" => Some(f.sweep.omega.values().len()),
                "seeds" => Some(f.sweep.seeds.values().len()),
                other => f.sweep.axes.get(other).map(|a| a.values().len()),
            };
            let Some(n) = n else {
                let known: Vec<String> = ["omega".to_owned(), "seeds".to_owned()]
                    .into_iter()
                    .chain(f.sweep.axes.keys().cloned())
                    .collect();
                out.push(problem(
                    path,
                    format!("`{name}` is not an axis of this sweep"),
                    format!("one of {}", known.join(", ")),
                ));
                continue;
            };
            if !seen.insert(name.clone()) {
                out.push(problem(path, format!("`{name}` is in two zip groups"), "each axis in at most one group"));
            }
            match len {
                None => len = Some((name.clone(), n)),
                Some((ref first, m)) if m != n => {
                    out.push(problem(
                        path,
                        format!("`{name}` has {n} values but `{first}` has {m}"),
                        "zipped axes of equal length",
                    ));
                }
                _ => {}
            }
        }
    }
    let e = &f.execution;
    if e.threads_per_task == 0 {
        out.push(problem("execution.threads_per_task", "0 threads", "at least 1"));
    }
    if e.checkpoint_every == 0 {
        out.push(problem("execution.checkpoint_every", "0 steps", "at least 1 step"));
    }
    if e.trajectory_stride == 0 {
        out.push(problem("execution.trajectory_stride", "0 steps", "at least 1 step"));
    }
    if e.frame_stride == 0 {
        out.push(problem("execution.frame_stride", "0 steps", "at least 1 step"));
    }
    out
}
