//! The profile CSV that `kappa fit` reads: a header naming the columns `chi,f,g` and optionally
//! `f_err,g_err` (any order), then one row per band. Blank lines and lines starting with `#`
//! are skipped. Every error names the file, the line and the column.

use std::fmt;
use std::path::{Path, PathBuf};

use kappa_analysis::ProfileData;

/// A profile CSV that cannot be used.
#[derive(Debug)]
pub struct CsvError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line (0 for the file as a whole).
    pub line: usize,
    /// What is wrong and what would be valid.
    pub reason: String,
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.path.display(), self.reason)
        } else {
            write!(f, "{}:{}: {}", self.path.display(), self.line, self.reason)
        }
    }
}

impl std::error::Error for CsvError {}

const COLUMNS: [&str; 5] = ["chi", "f", "g", "f_err", "g_err"];

/// Most data rows a profile may have: the fit's time grows faster than the rows (1000 rows
/// take about 1.4 s, 10000 about 50 s), and a radial profile has far fewer bands.
pub const MAX_ROWS: usize = 2_000;

/// Reads a profile CSV file.
pub fn read(path: &Path) -> Result<ProfileData, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|e| CsvError {
        path: path.to_path_buf(),
        line: 0,
        reason: format!("cannot read: {e}"),
    })?;
    parse(&text, path)
}

/// Parses profile CSV text; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<ProfileData, CsvError> {
    let err = |line: usize, reason: String| CsvError {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = rows.next() else {
        return Err(err(0, "empty file: expected a header line `chi,f,g` (optionally `,f_err,g_err`)".into()));
    };
    // Column slot (index into COLUMNS) of each field of the header.
    let mut slots = Vec::new();
    for (k, name) in header.split(',').map(str::trim).enumerate() {
        let Some(slot) = COLUMNS.iter().position(|c| *c == name) else {
            return Err(err(
                header_line,
                format!("header field {} is `{name}`; valid column names are chi, f, g, f_err, g_err", k + 1),
            ));
        };
        if slots.contains(&slot) {
            return Err(err(header_line, format!("column `{name}` appears twice in the header")));
        }
        slots.push(slot);
    }
    for required in ["chi", "f", "g"] {
        if !slots.iter().any(|&s| COLUMNS[s] == required) {
            return Err(err(
                header_line,
                format!("the header lacks the column `{required}` (need chi, f, g; optionally f_err, g_err)"),
            ));
        }
    }
    let has = |name: &str| slots.iter().any(|&s| COLUMNS[s] == name);
    if has("f_err") != has("g_err") {
        return Err(err(header_line, "give both f_err and g_err, or neither".into()));
    }
    let mut cols: [Vec<f64>; 5] = Default::default();
    for (line, row) in rows {
        if cols[0].len() == MAX_ROWS {
            return Err(err(
                line,
                format!(
                    "more than {MAX_ROWS} data rows: the fit stays interactive up to that many (10000 rows take about a minute); average neighbouring rows"
                ),
            ));
        }
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != slots.len() {
            return Err(err(line, format!("{} fields, the header has {} ({})", fields.len(), slots.len(), header)));
        }
        for (k, (&slot, text)) in slots.iter().zip(&fields).enumerate() {
            let name = COLUMNS[slot];
            let v: f64 = text
                .parse()
                .map_err(|_| err(line, format!("column {} ({name}): expected a number, found `{text}`", k + 1)))?;
            if !v.is_finite() {
                return Err(err(
                    line,
                    format!("column {} ({name}): `{text}` is not finite; NaN and infinities are not allowed", k + 1),
                ));
            }
            if slot >= 3 && v <= 0.0 {
                return Err(err(line, format!("column {} ({name}): error bar {v} must be > 0", k + 1)));
            }
            if slot == 0 && !(v > 0.0) {
                return Err(err(line, format!("column {} (chi): {v} must be > 0 (chi = r / r_out)", k + 1)));
            }
            if slot == 0 && cols[0].last().is_some_and(|&prev| v <= prev) {
                return Err(err(
                    line,
                    format!(
                        "column {} (chi): {v} does not increase on the previous row's {}; rows must go outward",
                        k + 1,
                        cols[0][cols[0].len() - 1]
                    ),
                ));
            }
            cols[slot].push(v);
        }
    }
    if cols[0].is_empty() {
        return Err(err(header_line, "no data rows after the header".into()));
    }
    let [chi, f, g, f_err, g_err] = cols;
    let with_errors = has("f_err");
    Ok(ProfileData {
        chi,
        f,
        g,
        f_err: with_errors.then_some(f_err),
        g_err: with_errors.then_some(g_err),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<ProfileData, CsvError> {
        parse(text, Path::new("p.csv"))
    }

    #[test]
    fn reads_any_column_order_and_comments() {
        let d = p("# a profile\ng,chi,f\n0.1,0.2,-0.1\n\n0.05,0.3,-0.02\n").unwrap();
        assert_eq!(d.chi, vec![0.2, 0.3]);
        assert_eq!(d.f, vec![-0.1, -0.02]);
        assert_eq!(d.g, vec![0.1, 0.05]);
        assert!(d.f_err.is_none());
        let d = p("chi,f,g,f_err,g_err\r\n0.2,1,2,0.1,0.2\r\n").unwrap();
        assert_eq!(d.g_err, Some(vec![0.2]));
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = p("chi,f,g\n0.2,1,2\n0.3,x,2\n").unwrap_err().to_string();
        assert_eq!(e, "p.csv:3: column 2 (f): expected a number, found `x`");
        assert!(p("chi,f\n0.2,1\n").unwrap_err().to_string().contains("lacks the column `g`"));
        assert!(p("chi,f,g,f_err\n").unwrap_err().to_string().contains("both f_err and g_err"));
        assert!(p("chi,f,g\n0.2,1\n").unwrap_err().to_string().starts_with("p.csv:2: 2 fields"));
        assert!(p("chi,f,h\n").unwrap_err().to_string().contains("valid column names"));
        assert!(p("chi,f,g\n0.3,1,1\n0.2,1,1\n").unwrap_err().to_string().contains("does not increase"));
        assert!(p("chi,f,g\n0.3,nan,1\n").unwrap_err().to_string().contains("not finite"));
        assert!(p("").unwrap_err().to_string().contains("empty file"));
    }
}
