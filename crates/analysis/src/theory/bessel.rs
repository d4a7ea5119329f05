//! Bessel functions `J1`, `Y1` of complex argument, from the pure-Rust AMOS port
//! `complex-bessel` (pinned; its agreement with SciPy to 1e-12 relative over |zeta| <= 100 is
//! checked by the integration test `bessel_matches_scipy`).

use crate::C64;
use crate::error::AnalysisError;

fn wrap(which: &'static str, z: C64, r: Result<C64, complex_bessel::Error>) -> Result<C64, AnalysisError> {
    match r {
        Ok(v) if v.re.is_finite() && v.im.is_finite() => Ok(v),
        Ok(_) => Err(AnalysisError::Bessel {
            which,
            re: z.re,
            im: z.im,
            reason: "non-finite result".into(),
        }),
        Err(e) => Err(AnalysisError::Bessel {
            which,
            re: z.re,
            im: z.im,
            reason: e.to_string(),
        }),
    }
}

/// Bessel function of the first kind `J1(z)`, principal branch.
pub fn j1(z: C64) -> Result<C64, AnalysisError> {
    wrap("J1", z, complex_bessel::besselj(1.0, z))
}

/// Bessel function of the second kind `Y1(z)`, principal branch (cut along the negative real
/// axis).
pub fn y1(z: C64) -> Result<C64, AnalysisError> {
    wrap("Y1", z, complex_bessel::bessely(1.0, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_real_values() {
        // J1(1), Y1(1) from Abramowitz & Stegun table 9.1.
        let j = j1(C64::new(1.0, 0.0)).unwrap();
        let y = y1(C64::new(1.0, 0.0)).unwrap();
        assert!((j.re - 0.440_050_585_744_933_5).abs() < 1e-15);
        assert!((y.re + 0.781_212_821_300_288_7).abs() < 1e-15);
    }

    #[test]
    fn zero_argument_of_y1_is_an_error() {
        assert!(y1(C64::new(0.0, 0.0)).is_err());
    }
}
