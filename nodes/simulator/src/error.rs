//! The one error type of the simulator library.
//!
//! Every variant is structured so that a caller (CLI, worker node, study
//! planner) can react to it without parsing text; `Display` is one line.

use thiserror::Error;

/// Everything that can go wrong when checking or running a simulation.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SimError {
    /// A parameter is out of its physical or numerical range.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted path of the field, e.g. `suspension.kpz_kn_per_m`.
        field: String,
        /// The offending value (NaN and infinities are reported as such).
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A name that is not a parameter of the built-in model.
    #[error("the built-in model has no parameter `{name}`; it has {known}")]
    UnknownParameter {
        /// The name asked for.
        name: String,
        /// Every name it has, comma-separated.
        known: String,
    },
    /// The car body's weight above the air springs rolls it over faster
    /// than the suspension holds it: the roll stiffness of the secondary
    /// and primary suspensions in series does not exceed `m g h`.
    #[error(
        "the car body is unstable in roll: the secondary and primary roll stiffness in series, {suspension_mn_m_per_rad:.3} MN·m/rad, must exceed the gravity term m·g·(h_cg − h_s), {gravity_mn_m_per_rad:.3} MN·m/rad (raise vehicle.anti_roll_bar_knm_per_rad or suspension.ksz_kn_per_m)"
    )]
    RollUnstable {
        /// `S P / (S + P)`, S the secondary and P the primary roll
        /// stiffness of the car (MN·m/rad).
        suspension_mn_m_per_rad: f64,
        /// `m g (h_cg − h_s)` (MN·m/rad).
        gravity_mn_m_per_rad: f64,
    },
    /// The frequency-domain solver needs a periodic (straight) track.
    #[error(
        "the frequency-domain solver handles straight track only (radius {radius_m} m given); use the time-domain solver for curves"
    )]
    SolverNeedsStraightTrack {
        /// The curve radius that was asked for.
        radius_m: f64,
    },
    /// The dynamic stiffness matrix is singular at a frequency (an undamped
    /// resonance hit exactly, or a degenerate model).
    #[error("the dynamic stiffness matrix is singular at {freq_hz} Hz")]
    SingularSystem {
        /// The frequency of the failed solve (0 for the static problem).
        freq_hz: f64,
    },
    /// The signal does not hold one analysis window.
    #[error("signal too short: {samples} samples, but one {window_s} s window needs {needed}")]
    SignalTooShort {
        /// Samples given.
        samples: usize,
        /// Samples one window needs.
        needed: usize,
        /// Window length (s).
        window_s: f64,
    },
    /// A signal sample is NaN or infinite.
    #[error("signal sample {index} is not finite ({value})")]
    NonFiniteSample {
        /// Index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The run would need more work or memory than the simulator accepts.
    #[error("run too large: {what} = {count} exceeds the limit {limit}")]
    TooLarge {
        /// What is counted (time steps, samples, track points).
        what: &'static str,
        /// How many the run would need.
        count: u64,
        /// The limit.
        limit: u64,
    },
    /// The `[simulator]` section is invalid.
    #[error("study config field `simulator.{field}`: {reason}")]
    Simulator {
        /// The field inside `[simulator]`.
        field: &'static str,
        /// Why it is wrong.
        reason: String,
    },
    /// A job or a result does not follow the job protocol.
    #[error("{reason}")]
    Protocol {
        /// What is wrong with it.
        reason: String,
    },
    /// The numbers went non-finite during a solve (should not happen for a
    /// checked case; reported rather than returned as NaN).
    #[error("numerical failure in {stage}")]
    Numerical {
        /// Where it happened.
        stage: &'static str,
    },
}

impl SimError {
    /// Shorthand for [`SimError::InvalidParameter`].
    pub fn invalid(field: impl Into<String>, value: f64, reason: &'static str) -> Self {
        SimError::InvalidParameter {
            field: field.into(),
            value,
            reason,
        }
    }
}
