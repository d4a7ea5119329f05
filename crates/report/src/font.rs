//! The font the figures' text is laid out and rasterized with.
//!
//! plotters' `ab_glyph` text backend reads a font registered from bytes, so no system
//! library is linked; the bytes come from a TrueType file found at run time: the file named by
//! `KAPPA_REPORT_FONT`, else DejaVu Sans where Debian's `fonts-dejavu-core` (or another
//! distribution's package) puts it. The SVG files name the family `sans-serif` and leave the
//! glyphs to the viewer; the layout (label widths, margins) still uses these metrics.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::error::ReportError;

/// The family name the figures use.
pub const FAMILY: &str = "sans-serif";

/// Where DejaVu Sans (or a close substitute) lives on common systems.
const CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
];

/// The font files tried, in order: `override_path` (from `KAPPA_REPORT_FONT`) first.
pub fn candidates(override_path: Option<&Path>) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = override_path.map(Path::to_owned).into_iter().collect();
    out.extend(CANDIDATES.iter().map(PathBuf::from));
    out
}

/// The first readable candidate and its bytes.
pub fn find(candidates: &[PathBuf]) -> Result<(PathBuf, Vec<u8>), ReportError> {
    for path in candidates {
        if let Ok(bytes) = std::fs::read(path) {
            return Ok((path.clone(), bytes));
        }
    }
    let tried = candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
    Err(ReportError::NoFont { tried })
}

/// Why registration failed, kept so that every later call reports the first failure.
#[derive(Debug, Clone)]
enum Failure {
    NoFont(String),
    BadFont(PathBuf),
}

/// The font registered for this process (once: plotters keeps a global font table).
static REGISTERED: OnceLock<Result<PathBuf, Failure>> = OnceLock::new();

/// Finds and registers the figures' font; later calls return the first call's outcome.
pub fn ensure_registered() -> Result<PathBuf, ReportError> {
    let outcome = REGISTERED.get_or_init(|| {
        let env = std::env::var_os("KAPPA_REPORT_FONT").map(PathBuf::from);
        let (path, bytes) = match find(&candidates(env.as_deref())) {
            Ok(found) => found,
            Err(ReportError::NoFont { tried }) => return Err(Failure::NoFont(tried)),
            Err(_) => return Err(Failure::NoFont(String::new())),
        };
        // plotters keeps `&'static` font bytes; one font per process, so leaking it is bounded.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, bytes).map_err(|_| Failure::BadFont(path.clone()))?;
        Ok(path)
    });
    match outcome {
        Ok(path) => Ok(path.clone()),
        Err(Failure::NoFont(tried)) => Err(ReportError::NoFont { tried: tried.clone() }),
        Err(Failure::BadFont(path)) => Err(ReportError::BadFont { path: path.clone() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_font_is_an_error_naming_the_package() {
        let err = find(&[PathBuf::from("/nonexistent/a.ttf"), PathBuf::from("/nonexistent/b.ttf")]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("/nonexistent/a.ttf") && text.contains("fonts-dejavu-core"), "{text}");
    }
}
