//! The one error type of the planner library.
//!
//! Every fallible function of the design-of-experiments modules returns
//! [`DoeError`]; its variants carry the offending values so that a caller (the
//! CLI, the study planner) can report exactly what was wrong.

use thiserror::Error;

/// Everything that can go wrong while building, selecting or checking a design.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DoeError {
    /// A parameter is outside what the function accepts.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidParameter {
        /// Which parameter.
        field: &'static str,
        /// Its value, rendered.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The field order is not a prime power this library has arithmetic for.
    #[error("no finite field GF({q}) available: {reason}")]
    UnsupportedField {
        /// The requested order.
        q: usize,
        /// Why.
        reason: String,
    },
    /// The requested catalogue array does not exist.
    #[error("unknown orthogonal array {name:?}; known arrays: {known}")]
    UnknownArray {
        /// The name asked for.
        name: String,
        /// The catalogue's full names, comma separated.
        known: String,
    },
    /// No catalogue array can hold the requested factors.
    #[error("no catalogue array fits factors with levels {levels:?}: {reason}")]
    NoFittingArray {
        /// The level counts asked for.
        levels: Vec<usize>,
        /// Why none fits.
        reason: String,
    },
    /// A pair of columns is not orthogonal (strength 2 fails).
    #[error("array {name}: columns {first} and {second} are not orthogonal: {detail}")]
    NotOrthogonal {
        /// Array or design name.
        name: String,
        /// First column (0-based).
        first: usize,
        /// Second column (0-based).
        second: usize,
        /// Which level pair is off.
        detail: String,
    },
    /// The rows of an array are malformed (ragged, codes out of range, ...).
    #[error("array {name} is malformed: {reason}")]
    Malformed {
        /// Array name.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

impl DoeError {
    /// Shorthand for [`DoeError::InvalidParameter`].
    pub(crate) fn invalid(
        field: &'static str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Self::InvalidParameter {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
