//! kappa-analysis errors as Python exceptions (the classes live in `kappa/errors.py`), with
//! the message the command line prints for the same failure, its layers joined by `: `.

use kappa_analysis::AnalysisError;
use pyo3::PyErr;

pyo3::import_exception!(kappa.errors, InvalidInputError);
pyo3::import_exception!(kappa.errors, ComputationError);

/// What a failure is to a caller: fix the input, or the computation itself failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// A value out of range, a bad array: `InvalidInputError` (a `ValueError`).
    Input,
    /// The numbers did not work out (a resonant BVP, no fit start): `ComputationError`.
    Computation,
}

/// The class of a library error.
pub fn class(e: &AnalysisError) -> Class {
    match e {
        AnalysisError::InvalidParameter { .. }
        | AnalysisError::LengthMismatch { .. }
        | AnalysisError::NonFinite { .. }
        | AnalysisError::NonPositiveError { .. }
        | AnalysisError::UnknownModel { .. }
        | AnalysisError::TooFewPoints { .. }
        | AnalysisError::InvalidBands { .. } => Class::Input,
        _ => Class::Computation,
    }
}

/// `context: error`, as the command line's `error: context` / `caused by: error` lines.
pub fn message(context: &str, e: &AnalysisError) -> String {
    format!("{context}: {e}")
}

/// The Python exception of `e` under `context`.
pub fn to_py(context: &str, e: &AnalysisError) -> PyErr {
    let text = message(context, e);
    match class(e) {
        Class::Input => InvalidInputError::new_err(text),
        Class::Computation => ComputationError::new_err(text),
    }
}

/// An input error of the bindings' own (a missing argument the command line also demands).
pub fn input(text: String) -> PyErr {
    InvalidInputError::new_err(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_are_input_errors_and_a_resonance_is_a_computation_error() {
        let bad = AnalysisError::InvalidParameter {
            name: "omega",
            value: -1.0,
            reason: "must be finite and > 0",
        };
        assert_eq!(class(&bad), Class::Input);
        assert_eq!(class(&AnalysisError::UnknownModel { name: "x".into() }), Class::Input);
        assert_eq!(class(&AnalysisError::Resonant { relative: 1e-14 }), Class::Computation);
        let none = AnalysisError::NoValidStart { last: Box::new(bad.clone()) };
        assert_eq!(class(&none), Class::Computation);
    }

    #[test]
    fn message_joins_context_and_error_as_the_cli_lines() {
        let bad = AnalysisError::InvalidParameter {
            name: "omega",
            value: -1.0,
            reason: "must be finite and > 0",
        };
        assert_eq!(
            message("cannot evaluate the exact model", &bad),
            "cannot evaluate the exact model: invalid parameter `omega` = -1: must be finite and > 0"
        );
    }
}
