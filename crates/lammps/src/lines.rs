//! Line-numbered reading shared by the parsers.

use std::io::BufRead;
use std::path::{Path, PathBuf};

use crate::error::{LammpsError, ParseErrorKind};
use crate::number::{NumberProblem, parse_finite};

/// Most atoms a dump frame or a data file may declare (the largest `system.n` of a sweep):
/// counts are checked against it before anything is allocated for them.
pub const MAX_ATOMS: usize = 50_000_000;

/// Entries allocated ahead for a declared count: the rest grows as lines are read, so a
/// count the file does not live up to costs nothing.
pub(crate) fn preallocation(n: usize) -> usize {
    n.min(1 << 16)
}

/// A reader that keeps the current 1-based line number and one reusable line buffer.
pub(crate) struct LineSource<R> {
    reader: R,
    path: PathBuf,
    /// Number of the line in `buf` (0 before the first read).
    pub line_no: usize,
    /// The current line, without its line terminator.
    pub buf: String,
}

impl<R: BufRead> LineSource<R> {
    pub fn new(reader: R, path: &Path) -> Self {
        Self {
            reader,
            path: path.to_path_buf(),
            line_no: 0,
            buf: String::new(),
        }
    }

    /// Reads the next line into `buf`; `Ok(false)` at the end of the file.
    pub fn advance(&mut self) -> Result<bool, LammpsError> {
        self.buf.clear();
        let n = self.reader.read_line(&mut self.buf).map_err(|source| LammpsError::Io {
            path: self.path.clone(),
            source,
        })?;
        if n == 0 {
            return Ok(false);
        }
        self.line_no += 1;
        while self.buf.ends_with('\n') || self.buf.ends_with('\r') {
            self.buf.pop();
        }
        Ok(true)
    }

    /// An error at the current line.
    pub fn err(&self, kind: ParseErrorKind) -> LammpsError {
        self.err_at(self.line_no, kind)
    }

    /// An error at a given line.
    pub fn err_at(&self, line: usize, kind: ParseErrorKind) -> LammpsError {
        LammpsError::Parse {
            path: self.path.clone(),
            line,
            kind,
        }
    }

    /// Parses a finite float token of the current line.
    pub fn float(&self, token: &str, field: &'static str) -> Result<f64, LammpsError> {
        parse_finite(token).map_err(|p| {
            let text = token.to_string();
            self.err(match p {
                NumberProblem::Syntax => ParseErrorKind::BadNumber { field, text },
                NumberProblem::NotFinite => ParseErrorKind::NotFinite { field, text },
            })
        })
    }

    /// Parses an integer token of the current line.
    pub fn int<T: std::str::FromStr>(&self, token: &str, field: &'static str) -> Result<T, LammpsError> {
        token.parse().map_err(|_| {
            self.err(ParseErrorKind::BadNumber {
                field,
                text: token.to_string(),
            })
        })
    }

    /// Parses an atom count of the current line, at most [`MAX_ATOMS`].
    pub fn atom_count(&self, token: &str, field: &'static str) -> Result<usize, LammpsError> {
        let n: u64 = self.int(token, field)?;
        if n > MAX_ATOMS as u64 {
            return Err(self.err(ParseErrorKind::TooMany {
                field,
                found: n,
                limit: MAX_ATOMS as u64,
            }));
        }
        Ok(n as usize)
    }

    /// Parses an atom id (a positive integer) of the current line.
    pub fn atom_id(&self, token: &str) -> Result<u64, LammpsError> {
        match token.parse::<u64>() {
            Ok(id) if id > 0 => Ok(id),
            _ => Err(self.err(ParseErrorKind::BadId(token.to_string()))),
        }
    }
}

/// The part of a line before a `#` comment.
pub(crate) fn strip_comment(line: &str) -> &str {
    line.split_once('#').map_or(line, |(content, _)| content)
}
