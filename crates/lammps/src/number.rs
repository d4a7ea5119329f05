//! Exact float formatting and checked number parsing shared by every format in the crate.

use std::fmt::Write as _;

/// Formats `v` exactly as C's `printf("%.17g", v)` does (the format LAMMPS dumps use with
/// `dump_modify format float %.17g`).
///
/// Seventeen significant digits make every finite `f64` round-trip through its text exactly,
/// and matching C byte for byte lets kappa's output be compared with LAMMPS's as text.
/// Non-finite values print as `nan`, `inf`, `-inf` (as glibc does); the readers reject them.
pub fn format_g17(v: f64) -> String {
    let mut s = String::with_capacity(24);
    push_g17(&mut s, v);
    s
}

/// Appends [`format_g17`]`(v)` to `out` without allocating a new string.
pub fn push_g17(out: &mut String, v: f64) {
    const P: i32 = 17;
    if v.is_nan() {
        out.push_str(if v.is_sign_negative() { "-nan" } else { "nan" });
        return;
    }
    if v.is_infinite() {
        out.push_str(if v < 0.0 { "-inf" } else { "inf" });
        return;
    }
    // Rust's precision formatting is correctly rounded, as glibc's printf is; the exponent
    // is taken after rounding to P digits, which is what C's %g rule uses.
    let sci = format!("{:.*e}", (P - 1) as usize, v);
    let (mantissa, exp) = sci.split_once('e').expect("`{:e}` output always has an exponent");
    let exp: i32 = exp.parse().expect("`{:e}` exponent is an integer");
    if !(-4..P).contains(&exp) {
        out.push_str(strip_fraction_zeros(mantissa));
        out.push('e');
        out.push(if exp < 0 { '-' } else { '+' });
        let _ = write!(out, "{:02}", exp.abs());
    } else {
        let fixed = format!("{:.*}", (P - 1 - exp) as usize, v);
        out.push_str(strip_fraction_zeros(&fixed));
    }
}

/// Drops trailing zeros of a fraction, and the point itself when nothing is left after it.
fn strip_fraction_zeros(s: &str) -> &str {
    if !s.contains('.') {
        return s;
    }
    let s = s.trim_end_matches('0');
    s.strip_suffix('.').unwrap_or(s)
}

/// Why a token is not an acceptable number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NumberProblem {
    /// Not a number at all.
    Syntax,
    /// A NaN or an infinity.
    NotFinite,
}

/// Parses a finite `f64`; NaN and infinities are rejected.
pub(crate) fn parse_finite(token: &str) -> Result<f64, NumberProblem> {
    let v: f64 = token.parse().map_err(|_| NumberProblem::Syntax)?;
    if v.is_finite() { Ok(v) } else { Err(NumberProblem::NotFinite) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected strings are glibc's `%.17g` of the same values.
    #[test]
    fn matches_c_printf() {
        let cases: [(f64, &str); 15] = [
            (0.1, "0.10000000000000001"),
            (1.0 / 3.0, "0.33333333333333331"),
            (1e-5, "1.0000000000000001e-05"),
            (0.00015, "0.00014999999999999999"),
            (1e16, "10000000000000000"),
            (1e17, "1e+17"),
            (123456789012345678.0, "1.2345678901234568e+17"),
            (0.0, "0"),
            (-0.0, "-0"),
            (9.999999999999998e16, "99999999999999984"),
            (2.5, "2.5"),
            (100.0, "100"),
            (1e300, "1.0000000000000001e+300"),
            (5e-324, "4.9406564584124654e-324"),
            (-1.0000000000000002, "-1.0000000000000002"),
        ];
        for (v, want) in cases {
            assert_eq!(format_g17(v), want, "value {v:?}");
        }
    }

    #[test]
    fn round_trips_exactly() {
        // A portable LCG over bit patterns: covers every exponent range and sign.
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..20_000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let v = f64::from_bits(s);
            if !v.is_finite() {
                continue;
            }
            let text = format_g17(v);
            let back: f64 = text.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?} printed as {text}");
        }
    }

    #[test]
    fn rejects_non_finite_and_garbage() {
        assert_eq!(parse_finite("1.5e3"), Ok(1500.0));
        assert_eq!(parse_finite("nan"), Err(NumberProblem::NotFinite));
        assert_eq!(parse_finite("-inf"), Err(NumberProblem::NotFinite));
        assert_eq!(parse_finite("1.2.3"), Err(NumberProblem::Syntax));
    }
}
