//! Errors in sweep files: each names the file, line, column and key, says what is allowed,
//! and renders with the offending snippet (miette).

use std::fmt;
use std::path::{Path, PathBuf};

use miette::{Diagnostic, NamedSource, SourceSpan};

use crate::spans::line_column;

/// One problem in a sweep file.
#[derive(Debug, thiserror::Error, Diagnostic)]
#[error("{file}:{line}:{column}: {key}: {message}", file = .file.display())]
pub struct SweepError {
    /// The sweep file.
    pub file: PathBuf,
    /// 1-based line of the offending text.
    pub line: usize,
    /// 1-based column of the offending text.
    pub column: usize,
    /// Dotted key path (`system.phi`), or `(file)` for a document-level error.
    pub key: String,
    /// What is wrong.
    pub message: String,
    /// What would be valid.
    #[help]
    pub help: Option<String>,
    #[source_code]
    source_code: NamedSource<String>,
    #[label("here")]
    span: SourceSpan,
}

impl SweepError {
    /// An error at byte range `span` of `text`.
    pub fn at(file: &Path, text: &str, span: std::ops::Range<usize>, key: impl Into<String>, message: impl Into<String>, help: Option<String>) -> Self {
        let (line, column) = line_column(text, span.start);
        Self {
            file: file.to_owned(),
            line,
            column,
            key: key.into(),
            message: message.into(),
            help,
            source_code: NamedSource::new(file.display().to_string(), text.to_owned()),
            span: (span.start, span.end.saturating_sub(span.start)).into(),
        }
    }

    /// An error about the file as a whole (it cannot be read, say).
    pub fn file_level(file: &Path, message: impl Into<String>) -> Self {
        Self::at(file, "", 0..0, "(file)", message, None)
    }
}

/// Every problem found in one sweep file (never empty).
#[derive(Debug, thiserror::Error, Diagnostic)]
pub struct SweepErrors {
    /// The problems, in the order of the file.
    #[related]
    pub errors: Vec<SweepError>,
}

impl fmt::Display for SweepErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
            if let Some(h) = &e.help {
                write!(f, " ({h})")?;
            }
        }
        Ok(())
    }
}

impl From<SweepError> for SweepErrors {
    fn from(e: SweepError) -> Self {
        Self { errors: vec![e] }
    }
}
