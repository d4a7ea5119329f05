//! Where command output goes: stdout or a file given with `--out`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::exit::{Fail, Failure};

/// A buffered writer to `path`, or to stdout without one.
pub fn sink(path: Option<&Path>) -> anyhow::Result<Box<dyn Write>> {
    Ok(match path {
        Some(p) => Box::new(BufWriter::new(File::create(p).fail(Failure::Output, format!("cannot create {}", p.display()))?)),
        None => Box::new(BufWriter::new(std::io::stdout().lock())),
    })
}

/// Writes `text` to stdout.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .fail(Failure::Output, "cannot write to stdout")
}

/// Writes `line` and a newline to stdout.
pub fn print_line(line: &str) -> anyhow::Result<()> {
    print(&format!("{line}\n"))
}

/// Writes a value as pretty JSON and a newline to stdout.
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value).fail(Failure::Output, "cannot render JSON")?;
    print_line(&text)
}

/// Finishes a sink (flushes it), naming the destination on failure.
pub fn finish(mut w: Box<dyn Write>, path: Option<&Path>) -> anyhow::Result<()> {
    let name = path.map_or_else(|| "stdout".to_string(), |p| p.display().to_string());
    w.flush().fail(Failure::Output, format!("cannot write {name}"))
}
