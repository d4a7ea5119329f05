//! The error type of kappa-analysis: every bad input and every numerical failure is a variant
//! carrying the context needed to act on it.

/// Errors of kappa-analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// A scalar parameter is out of its valid range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name as in the docs (`omega`, `chi_in`, ...).
        name: &'static str,
        /// The value given.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// Two inputs that must have the same length do not.
    #[error("length mismatch in {what}: expected {expected}, got {got}")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A NaN or infinite value in an input array.
    #[error("non-finite value in {what} at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Position of the first offending element.
        index: usize,
    },
    /// Particle ids of a sample do not match the reference's.
    #[error("particle ids do not match the reference: {detail}")]
    IdMismatch {
        /// The first mismatch found.
        detail: String,
    },
    /// Band edges are not strictly increasing or not inside (0, infinity).
    #[error("invalid band specification: {detail}")]
    InvalidBands {
        /// What is wrong.
        detail: String,
    },
    /// A band holds no disk: its average is undefined.
    #[error("band {band} (chi in [{lo}, {hi})) holds no disk")]
    EmptyBand {
        /// Band index, 0 = innermost.
        band: usize,
        /// Lower edge in chi.
        lo: f64,
        /// Upper edge in chi.
        hi: f64,
    },
    /// Sample times are not strictly increasing.
    #[error("sample times must increase strictly: sample {index} at t = {t} after t = {previous}")]
    NonIncreasingTime {
        /// Index of the offending sample.
        index: usize,
        /// Its time.
        t: f64,
        /// The previous sample's time.
        previous: f64,
    },
    /// Sample times are not evenly spaced, so the lock-in over whole periods is not exact.
    #[error("sample times are not evenly spaced: intervals range over [{min_dt}, {max_dt}]")]
    NonUniformSampling {
        /// Shortest interval.
        min_dt: f64,
        /// Longest interval.
        max_dt: f64,
    },
    /// The samples cover less than one drive period.
    #[error("the samples cover {periods:.6} periods of the drive; at least one is needed")]
    TooFewPeriods {
        /// Periods covered (`samples * dt * omega / (2 pi t_c)`).
        periods: f64,
    },
    /// The samples do not cover an integer number of drive periods.
    #[error(
        "the samples cover {periods:.6} periods of the drive, not an integer number; \
         choose the sample count so that samples * dt is a whole number of periods"
    )]
    NotIntegerPeriods {
        /// Periods covered.
        periods: f64,
    },
    /// Too few samples per period to separate `c`, `sin` and `cos` at `2 omega`.
    #[error("{samples_per_period:.3} samples per period; at least 5 are needed to resolve 2 omega")]
    TooFewSamplesPerPeriod {
        /// Samples per drive period.
        samples_per_period: f64,
    },
    /// A complex Bessel function evaluation failed.
    #[error("Bessel {which}({re} + {im} i) failed: {reason}")]
    Bessel {
        /// `J1` or `Y1`.
        which: &'static str,
        /// Real part of the argument.
        re: f64,
        /// Imaginary part of the argument.
        im: f64,
        /// The library's reason.
        reason: String,
    },
    /// The boundary-value problem is (numerically) resonant: the solution vanishing at
    /// `chi = 1` also vanishes at `chi_in`, so no profile meets both boundary conditions.
    #[error("boundary-value problem is resonant (relative denominator {relative:e}); no unique profile")]
    Resonant {
        /// |denominator| relative to the size of its terms.
        relative: f64,
    },
    /// The BVP integrator did not reach the requested tolerance.
    #[error("BVP solver did not converge: error estimate {estimate:e} > tolerance {tol:e} with {steps} steps")]
    BvpNotConverged {
        /// Relative error estimate reached.
        estimate: f64,
        /// Tolerance asked for.
        tol: f64,
        /// Steps of the finest grid tried.
        steps: usize,
    },
    /// Not enough data points for the parameters fitted.
    #[error("{points} residuals for {parameters} free parameters: no degrees of freedom left")]
    TooFewPoints {
        /// Residuals available.
        points: usize,
        /// Free parameters.
        parameters: usize,
    },
    /// An uncertainty is zero or negative where a positive one is needed.
    #[error("error bar {what}[{index}] = {value} must be positive")]
    NonPositiveError {
        /// Which array.
        what: &'static str,
        /// Index.
        index: usize,
        /// Value given.
        value: f64,
    },
    /// A model name that is not one of the three.
    #[error("unknown model `{name}` (valid: elastic, closed, exact)")]
    UnknownModel {
        /// The name given.
        name: String,
    },
    /// Every start of the multi-start fit failed to evaluate the model.
    #[error("no fit start could be evaluated; last error: {last}")]
    NoValidStart {
        /// The error of the last start.
        last: Box<AnalysisError>,
    },
    /// Too few values for a statistic.
    #[error("{what} needs at least {needed} values, got {got}")]
    TooFewValues {
        /// Which statistic.
        what: &'static str,
        /// Minimum count.
        needed: usize,
        /// Count given.
        got: usize,
    },
    /// A linear system that must be solved is singular.
    #[error("singular system in {what}")]
    Singular {
        /// Where.
        what: &'static str,
    },
}

/// Checks that every element is finite.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<(), AnalysisError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Checks that two lengths agree.
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), AnalysisError> {
    if expected == got {
        Ok(())
    } else {
        Err(AnalysisError::LengthMismatch { what, expected, got })
    }
}
