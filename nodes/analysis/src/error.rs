//! The one error type of the analyzer library.

use thiserror::Error;

/// Everything that can go wrong in a Taguchi, validation or rank analysis.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AnalysisError {
    /// An input that must not be empty is.
    #[error("{what} is empty")]
    Empty {
        /// What is empty.
        what: &'static str,
    },
    /// Two inputs that must agree in length do not.
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// What was checked.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        got: usize,
    },
    /// NaN or infinity in the input.
    #[error("non-finite {what} at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Index of the offending entry (run index for nested inputs).
        index: usize,
    },
    /// An array code outside the factor's levels.
    #[error(
        "run {run}, factor {factor}: code {code} is not a level of a {levels}-level factor (codes are 0-based)"
    )]
    InvalidCode {
        /// Run (0-based).
        run: usize,
        /// Factor (0-based).
        factor: usize,
        /// The code found.
        code: usize,
        /// Number of levels of that factor.
        levels: usize,
    },
    /// A level of a factor never occurs in the array: its mean is undefined.
    #[error("factor {factor} level {level} (0-based) occurs in no run")]
    MissingLevel {
        /// Factor (0-based).
        factor: usize,
        /// Level (0-based).
        level: usize,
    },
    /// A parameter is out of range.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// The data admit no answer (zero variance, all values tied, …).
    #[error("degenerate {what}: {reason}")]
    Degenerate {
        /// What was being computed.
        what: &'static str,
        /// Why it is undefined.
        reason: &'static str,
    },
    /// The surrogate could not predict.
    #[error("surrogate: {reason}")]
    Surrogate {
        /// The surrogate's message.
        reason: String,
    },
    /// The study plan rejected a request.
    #[error("study: {reason}")]
    Study {
        /// The plan's message.
        reason: String,
    },
    /// A result the analysis needs has not arrived.
    #[error("no result for job {job}")]
    MissingResult {
        /// Job id.
        job: u64,
    },
    /// A simulation the analysis cannot do without failed.
    #[error("job {job} failed: {reason}")]
    FailedJob {
        /// Job id.
        job: u64,
        /// The worker's message.
        reason: String,
    },
}

impl From<railopt_surrogate::FitError> for AnalysisError {
    fn from(error: railopt_surrogate::FitError) -> Self {
        Self::Surrogate {
            reason: error.to_string(),
        }
    }
}
