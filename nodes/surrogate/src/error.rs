//! The one error type of the fitter library.

use thiserror::Error;

/// Everything that can go wrong while fitting, loading or evaluating a surrogate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    /// Fewer samples than the kernel (and its polynomial tail) need.
    #[error("too few points: {got} given, at least {needed} needed for {reason}")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Number of points given.
        got: usize,
        /// Why that many are needed.
        reason: &'static str,
    },
    /// A point (or a bounds vector) has the wrong number of coordinates.
    #[error("dimension mismatch in {what} {index}: expected {expected} coordinates, got {got}")]
    DimensionMismatch {
        /// What was being checked ("point", "bounds", "prediction input").
        what: &'static str,
        /// Row index (0-based).
        index: usize,
        /// Expected number of coordinates.
        expected: usize,
        /// Number found.
        got: usize,
    },
    /// The number of values differs from the number of points.
    #[error("{points} points but {values} values")]
    LengthMismatch {
        /// Number of points.
        points: usize,
        /// Number of values.
        values: usize,
    },
    /// NaN or infinity in the input.
    #[error("non-finite {what} at row {index}")]
    NonFinite {
        /// "coordinate", "value", "bound".
        what: &'static str,
        /// Row index (0-based).
        index: usize,
    },
    /// Two training points coincide: the interpolation matrix is singular.
    #[error("duplicate points: rows {first} and {second} coincide")]
    DuplicatePoints {
        /// First row (0-based).
        first: usize,
        /// Second row (0-based).
        second: usize,
    },
    /// A factor takes a single value in the training data; the surrogate cannot learn it.
    #[error("column {dim} is constant ({value}) in the training data")]
    ConstantColumn {
        /// Column index (0-based).
        dim: usize,
        /// Its only value.
        value: f64,
    },
    /// The scaling box is empty, inverted, or does not contain the training points.
    #[error("invalid bounds for dimension {dim}: [{lower}, {upper}]: {reason}")]
    InvalidBounds {
        /// Dimension (0-based).
        dim: usize,
        /// Lower bound given.
        lower: f64,
        /// Upper bound given.
        upper: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// A fitting option is out of range.
    #[error("invalid option {field} = {value}: {reason}")]
    InvalidParameter {
        /// Option name.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// The interpolation system could not be factorised.
    #[error("singular interpolation matrix (shape c = {shape}){hint}")]
    Singular {
        /// Shape parameter at which it happened.
        shape: f64,
        /// Extra explanation, empty or starting with ": ".
        hint: &'static str,
    },
    /// The interpolation system is too ill-conditioned to trust.
    #[error(
        "interpolation matrix too ill-conditioned at shape c = {shape}: condition number {condition_number:.3e} > {max_condition:.3e}"
    )]
    IllConditioned {
        /// Shape parameter.
        shape: f64,
        /// Estimated 1-norm condition number.
        condition_number: f64,
        /// The limit from the options.
        max_condition: f64,
    },
    /// No candidate shape parameter gave a usable system.
    #[error(
        "no shape parameter in [{min}, {max}] gives a usable system (all singular or too ill-conditioned)"
    )]
    NoValidShape {
        /// Lower end of the search range.
        min: f64,
        /// Upper end of the search range.
        max: f64,
    },
    /// A stored model is inconsistent or unreadable.
    #[error("invalid model: {reason}")]
    InvalidModel {
        /// What is wrong.
        reason: String,
    },
    /// A job of a fit task has no result yet.
    #[error("job {job_id} has no result")]
    MissingResult {
        /// The job.
        job_id: u64,
    },
    /// A training or hold-out run did not report an output the task fits
    /// (a constrained output that the model does not give).
    #[error(
        "job {job_id} did not report the output `{output}`, which the study's [objective] or [constraints] name; the model must report it, or the study name another"
    )]
    MissingOutput {
        /// The job.
        job_id: u64,
        /// The output.
        output: String,
    },
    /// A training or hold-out simulation of a fit task failed.
    #[error("training/hold-out job {job_id} failed: {message}")]
    JobFailed {
        /// The job.
        job_id: u64,
        /// The worker's message.
        message: String,
    },
}
