//! The wire types: `#[repr(C)]`, no heap, no pointers, versioned type names.
//!
//! Enumerations travel as `u32` codes (constants next to each field) so an
//! unknown code from a corrupt or foreign peer is a value to reject, not
//! undefined behaviour. Text travels in fixed-capacity `StaticString`s.

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_container::string::{StaticString, String as _};

/// Capacity of error messages on the wire: room for what went wrong with a
/// job, its inputs and the last lines of an external model's stderr.
pub const MESSAGE_CAPACITY: usize = 1024;
/// Capacity of a candidate name on the wire.
pub const NAME_CAPACITY: usize = 32;
/// Room for candidates in a [`DecisionWire`]: at least the study's own
/// limit (`railopt_study::study::MAX_CANDIDATES`, checked at compile time
/// where the two meet).
pub const DECISION_CAPACITY: usize = 4;
/// Room for control-factor values in a [`CandidateWire`]: at least the
/// study's own limit (`railopt_study::factors::MAX_CONTROL_FACTORS`,
/// checked at compile time where the two meet).
pub const CONTROL_CAPACITY: usize = 16;
/// Capacity of an encoded surrogate model: room for 512 centres in
/// 8 dimensions with their metrics (about 150 KiB of JSON).
pub const MAX_MODEL_BYTES: usize = 256 * 1024;

/// Fixed-capacity text for messages.
pub type WireText = StaticString<MESSAGE_CAPACITY>;

/// Puts `text` into a wire string. `StaticString` holds ASCII only, so every
/// other character (and NUL) becomes `?`, and the text is cut at the
/// capacity rather than failing: an error message must always get through.
pub fn wire_text<const N: usize>(text: &str) -> StaticString<N> {
    let bytes: Vec<u8> = text
        .chars()
        .map(|c| {
            if c.is_ascii() && c != '\0' {
                c as u8
            } else {
                b'?'
            }
        })
        .take(N)
        .collect();
    StaticString::from_bytes(&bytes).unwrap_or_default()
}

/// Reads a wire string; invalid UTF-8 from a foreign peer becomes lossy text.
pub fn text_of<const N: usize>(text: &StaticString<N>) -> std::string::String {
    std::string::String::from_utf8_lossy(text.as_bytes()).into_owned()
}

/// A worker's "ready for work" request.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/WorkRequest/v1")]
pub struct WorkRequest {
    /// The worker's iceoryx2 node id: the lease key the planner uses to
    /// re-queue the job when this node is found dead.
    pub node_id: u128,
    /// The worker's listener on the work-reply event, so the planner wakes
    /// only this worker when it answers.
    pub listener_id: u128,
    /// The worker's process id (for logs).
    pub pid: u32,
    /// Jobs this worker finished so far (for logs).
    pub jobs_done: u32,
}

/// What a [`WorkReply`] says.
pub mod reply_kind {
    /// The reply carries a job.
    pub const JOB: u32 = 1;
    /// No more work: the study is over; the worker exits.
    pub const SHUTDOWN: u32 = 2;
}

/// The planner's answer to one [`WorkRequest`]: one job or "shutdown".
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/WorkReply/v5")]
pub struct WorkReply {
    /// One of [`reply_kind`].
    pub kind: u32,
    /// Stage code of the job (planner-defined, carried back for logs).
    pub stage: u32,
    /// Unique, deterministic job id.
    pub job_id: u64,
    /// The whole simulation case: a worker needs nothing else.
    pub case: CaseWire,
}

/// Codes of the enumerations inside [`CaseWire`].
pub mod codes {
    /// `Load::No`, `Half`, `Full`.
    pub const LOAD_NO: u32 = 0;
    /// Half load.
    pub const LOAD_HALF: u32 = 1;
    /// Full load.
    pub const LOAD_FULL: u32 = 2;
    /// `ModelKind::Rigid`.
    pub const MODEL_RIGID: u32 = 0;
    /// `ModelKind::Flexible`.
    pub const MODEL_FLEXIBLE: u32 = 1;
    /// `SolverKind::Time`.
    pub const SOLVER_TIME: u32 = 0;
    /// `SolverKind::Freq`.
    pub const SOLVER_FREQ: u32 = 1;
    /// `SolverKind::Hybrid`.
    pub const SOLVER_HYBRID: u32 = 2;
    /// `Spectrum::GermanHigh`.
    pub const SPECTRUM_GERMAN_HIGH: u32 = 0;
    /// `Spectrum::GermanLow`.
    pub const SPECTRUM_GERMAN_LOW: u32 = 1;
    /// `RideMethod::Gb5599`.
    pub const RIDE_GB5599: u32 = 0;
    /// `RideMethod::Filter`.
    pub const RIDE_FILTER: u32 = 1;
    /// `Window::Hann`.
    pub const WINDOW_HANN: u32 = 0;
    /// `Window::Rect`.
    pub const WINDOW_RECT: u32 = 1;
    /// `RideStatistic::Max`.
    pub const STATISTIC_MAX: u32 = 0;
    /// `RideStatistic::Mean`.
    pub const STATISTIC_MEAN: u32 = 1;
    /// `RideStatistic::P95`.
    pub const STATISTIC_P95: u32 = 2;
    /// `AirSpring::ConstantStiffness`.
    pub const AIR_SPRING_CONSTANT_STIFFNESS: u32 = 0;
    /// `AirSpring::ConstantFrequency`.
    pub const AIR_SPRING_CONSTANT_FREQUENCY: u32 = 1;
}

/// A complete simulation case, flattened: every field of
/// `railopt_simulator::SimulationCase` (vehicle, suspension, condition,
/// settings) in the units of the config. Floats first, then integers, so
/// the layout has no padding.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize,
)]
#[repr(C)]
#[type_name("railopt/CaseWire/v6")]
#[allow(missing_docs)] // field names mirror `SimulationCase` one to one
pub struct CaseWire {
    // vehicle
    pub car_body_mass_t: f64,
    pub car_body_pitch_inertia_t_m2: f64,
    pub car_body_roll_inertia_t_m2: f64,
    pub bogie_mass_t: f64,
    pub bogie_pitch_inertia_t_m2: f64,
    pub bogie_roll_inertia_t_m2: f64,
    pub wheelset_mass_t: f64,
    pub bogie_centre_distance_m: f64,
    pub wheelbase_m: f64,
    pub wheel_diameter_m: f64,
    pub primary_lateral_semi_spacing_m: f64,
    pub secondary_lateral_semi_spacing_m: f64,
    pub contact_semi_spacing_m: f64,
    pub sensor_lateral_offset_m: f64,
    pub car_body_length_m: f64,
    pub car_body_width_m: f64,
    pub car_body_cg_height_m: f64,
    pub secondary_height_m: f64,
    pub mass_per_passenger_kg: f64,
    pub bending_frequency_hz: f64,
    pub bending_damping_ratio: f64,
    pub anti_roll_bar_knm_per_rad: f64,
    // suspension
    pub kpz_kn_per_m: f64,
    pub cpz_kns_per_m: f64,
    pub ksz_kn_per_m: f64,
    pub csz_kns_per_m: f64,
    // condition
    pub speed_kmh: f64,
    /// Curve radius; meaningful only when `has_radius` is 1.
    pub radius_m: f64,
    // settings.track
    pub min_wavelength_m: f64,
    pub max_wavelength_m: f64,
    pub section_length_m: f64,
    // settings.curve
    pub design_speed_kmh: f64,
    pub max_cant_mm: f64,
    pub max_cant_rate_mm_per_s: f64,
    pub tangent_length_m: f64,
    // settings.ride
    pub ride_window_s: f64,
    pub ride_overlap: f64,
    pub ride_min_frequency_hz: f64,
    pub ride_max_frequency_hz: f64,
    // settings
    pub sample_rate_hz: f64,
    pub time_step_s: f64,
    pub warmup_s: f64,
    pub record_s: f64,
    pub wheel_load_max_frequency_hz: f64,
    /// settings.track.quality (after the other floats: v5 appended it).
    pub track_quality: f64,
    // integers
    pub track_seed: u64,
    pub passenger_capacity: u32,
    /// [`codes`] `LOAD_*`.
    pub load: u32,
    /// 1 for a curve, 0 for straight track.
    pub has_radius: u32,
    /// [`codes`] `MODEL_*`.
    pub model: u32,
    /// [`codes`] `SOLVER_*`.
    pub solver: u32,
    /// [`codes`] `SPECTRUM_*`.
    pub spectrum: u32,
    /// [`codes`] `RIDE_*`.
    pub ride_method: u32,
    /// [`codes`] `WINDOW_*`.
    pub ride_window: u32,
    /// 1 to apply the unbalanced-acceleration roll moment in curves.
    pub unbalanced_roll_moment: u32,
    /// [`codes`] `STATISTIC_*`.
    pub ride_statistic: u32,
    /// [`codes`] `AIR_SPRING_*`.
    pub air_spring: u32,
    /// Valid entries of `factors` (v6 appended them).
    pub factor_count: u32,
    /// Every factor's value for this job, in the study's order (a load as
    /// its share): what a `railopt-job/2` job states by name, the names
    /// coming once per study with the [`SimulatorWire`].
    pub factors: [f64; MAX_FACTOR_VALUES],
}

/// Room for a job's factor values in a [`CaseWire`]: at least the study's
/// control and noise factors together (`railopt_study::factors`, checked
/// at compile time where the two meet).
pub const MAX_FACTOR_VALUES: usize = 32;

/// Outcome codes of a [`JobResult`].
pub mod status {
    /// The simulation ran; the outputs are valid.
    pub const OK: u32 = 0;
    /// The job was rejected before running (non-finite, out of range,
    /// unknown enumeration code); `message` says which field and why.
    pub const INVALID_INPUT: u32 = 1;
    /// The simulation itself failed; `message` says why.
    pub const FAILED: u32 = 2;
}

/// Most named outputs a run may report beside `w` (the built-in model
/// reports eleven; an external model up to this many).
pub const MAX_EXTRA_OUTPUTS: usize = 32;
/// Capacity of an output's name on the wire.
pub const OUTPUT_NAME_CAPACITY: usize = 32;

/// Scalar outputs of one run: the ride index `w` the study optimises, and
/// named further outputs (`w_front`, r.m.s. accelerations, or whatever an
/// external model reports), the first `extra_count` entries of the arrays.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/RunOutputs/v3")]
pub struct RunOutputs {
    /// Ride index the study optimises.
    pub w: f64,
    /// Valid entries in `extra_names` / `extra_values`.
    pub extra_count: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// Names of the further outputs (ASCII).
    pub extra_names: [StaticString<OUTPUT_NAME_CAPACITY>; MAX_EXTRA_OUTPUTS],
    /// Values of the further outputs.
    pub extra_values: [f64; MAX_EXTRA_OUTPUTS],
}

impl RunOutputs {
    /// The further output called `name`, if the run reported it.
    pub fn value(&self, name: &str) -> Option<f64> {
        let count = (self.extra_count as usize).min(MAX_EXTRA_OUTPUTS);
        self.extra_names[..count]
            .iter()
            .zip(&self.extra_values[..count])
            .find(|(candidate, _)| candidate.as_bytes() == name.as_bytes())
            .map(|(_, value)| *value)
    }
}

/// The result of one job, published by a worker and re-published by the
/// planner once accepted.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/JobResult/v3")]
pub struct JobResult {
    /// The node that ran the job.
    pub worker_node_id: u128,
    /// The job id.
    pub job_id: u64,
    /// Wall time of the run in nanoseconds (diagnostics only; never journaled
    /// into anything that must be reproducible).
    pub elapsed_ns: u64,
    /// One of [`status`].
    pub status: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// Outputs (all zero unless `status == OK`).
    pub outputs: RunOutputs,
    /// Error message (empty when `status == OK`).
    pub message: WireText,
}

/// One candidate suspension of a decision.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/CandidateWire/v2")]
pub struct CandidateWire {
    /// Name (`initial`, `taguchi`, `continuous`, …).
    pub name: StaticString<NAME_CAPACITY>,
    /// Number of valid entries in `control`: the study's control factors.
    pub len: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// The control factors' values in the study's order (v1 held the
    /// paper's four suspension parameters as fields); entries at and after
    /// `len` are zero.
    pub control: [f64; CONTROL_CAPACITY],
}

/// The robust-design decision: the candidate suspensions that phase two
/// validates on the simulator.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/DecisionWire/v2")]
pub struct DecisionWire {
    /// Number of valid entries in `candidates`.
    pub len: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// The candidates; entries at and after `len` are ignored.
    pub candidates: [CandidateWire; DECISION_CAPACITY],
}

/// The fitted surrogates as one fixed-capacity payload: W's model and one
/// per constrained output (each its kernel, shape, scaling box, centres,
/// weights, tail, metrics) as JSON with round-trip floats, so the analyzer
/// rebuilds them bit for bit. A set whose encoding exceeds
/// [`MAX_MODEL_BYTES`] is rejected by the fitter with an error instead of
/// being cut. v3: the payload became the set (v2 carried W's model alone).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/ModelWire/v3")]
pub struct ModelWire {
    /// 1 if the model is valid; 0 if the fit failed (`message` says why).
    pub ok: u32,
    /// Valid bytes in `bytes`.
    pub len: u32,
    /// Why the fit failed (empty on success).
    pub message: WireText,
    /// The encoded model.
    pub bytes: [u8; MAX_MODEL_BYTES],
}

/// Capacity of an encoded fit task: the training and hold-out inputs of a
/// few hundred jobs (the default study's task is about 8 KiB of JSON).
pub const MAX_FIT_TASK_BYTES: usize = 256 * 1024;

/// The fitter's task, published once by the planner from the study plan
/// (history 1, so a fitter started later still receives it): training and
/// hold-out job ids with their surrogate inputs, the training box and the
/// `[surrogate]` options and the constrained outputs to fit beside W, as
/// JSON with round-trip floats. Sent once per study, so a text encoding
/// costs nothing on any hot path. v2: the task names the outputs.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/FitTaskWire/v2")]
pub struct FitTaskWire {
    /// Valid bytes in `bytes`.
    pub len: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// The encoded task.
    pub bytes: [u8; MAX_FIT_TASK_BYTES],
}

/// Capacity of an external model's command (its argv as a JSON array).
pub const MAX_COMMAND_BYTES: usize = 8 * 1024;
/// Capacity of a study's factor names in a [`SimulatorWire`] (a JSON
/// array: 32 names of up to 60 bytes).
pub const MAX_FACTOR_NAME_BYTES: usize = 2 * 1024;

/// Job protocols an external model speaks.
pub mod job_protocol {
    /// `railopt-job/1`.
    pub const V1: u32 = 1;
    /// `railopt-job/2`.
    pub const V2: u32 = 2;
}

/// Kinds of simulator a study runs ([`SimulatorWire::kind`]).
pub mod simulator_kind {
    /// railopt's own linear vehicle model, in the worker process.
    pub const BUILTIN: u32 = 0;
    /// A user's model, run as a child process through the job protocol.
    pub const EXTERNAL: u32 = 1;
}

/// How an external model's processes serve jobs ([`SimulatorWire::mode`]).
pub mod simulator_mode {
    /// One process per job: the job on stdin, the result on stdout.
    pub const PER_JOB: u32 = 0;
    /// One process per worker: one job per line in, one result per line out.
    pub const PERSISTENT: u32 = 1;
}

/// The study's simulator, published once by the planner (history 1) so
/// that a worker needs nothing but the study id: which model, and for an
/// external one its command (absolute paths, as JSON), mode, per-job
/// timeout and retries.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/SimulatorWire/v2")]
pub struct SimulatorWire {
    /// One of [`simulator_kind`].
    pub kind: u32,
    /// One of [`simulator_mode`].
    pub mode: u32,
    /// Per-job timeout in milliseconds.
    pub timeout_ms: u64,
    /// Further attempts after a failed one.
    pub retries: u32,
    /// Valid bytes in `command`.
    pub command_len: u32,
    /// The command's argv as a JSON array of strings (UTF-8).
    pub command: [u8; MAX_COMMAND_BYTES],
    /// One of [`job_protocol`] (v2 appended it and the factor names).
    pub protocol: u32,
    /// Valid bytes in `factors`.
    pub factors_len: u32,
    /// The study's factor names in study order, a JSON array of strings:
    /// what the values of a [`CaseWire`]'s `factors` are called.
    pub factors: [u8; MAX_FACTOR_NAME_BYTES],
}

/// The analyzer's "report written" signal to the planner.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/Completion/v2")]
pub struct Completion {
    /// 1 if the study succeeded.
    pub ok: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// What went wrong (empty on success).
    pub message: WireText,
}

/// States of a [`StudyStatus`].
pub mod study_state {
    /// Jobs are being run.
    pub const RUNNING: u32 = 1;
    /// The report is written; every node exits 0.
    pub const FINISHED: u32 = 2;
    /// The study failed (or was interrupted); every node exits.
    pub const FAILED: u32 = 3;
}

/// What a study is busy with, as [`StudyStatus::stage`] reports it: the
/// stage of the lowest job not yet done, or what the study waits for once
/// every planned job is done. Codes index [`study_stage::NAMES`]; a code
/// outside it comes from a newer or foreign peer.
pub mod study_stage {
    /// Jobs of a plan whose jobs name no stage (test and benchmark plans).
    pub const JOBS: u32 = 0;
    /// Training runs of the surrogate.
    pub const TRAINING: u32 = 1;
    /// Hold-out runs that judge the surrogate.
    pub const HOLDOUT: u32 = 2;
    /// The crossed design re-simulated to check the surrogate's ranking.
    pub const TRUTH_CHECK: u32 = 3;
    /// The initial suspension's validation runs: the outer-design
    /// conditions, the second set of conditions, the noise sweeps.
    pub const VALIDATION: u32 = 4;
    /// Every planned job is done; the fitter and the analyzer decide.
    pub const DECISION: u32 = 5;
    /// The candidates' validation runs, candidate by candidate.
    pub const CANDIDATE_VALIDATION: u32 = 6;
    /// The Monte Carlo stage: every parameter set at sampled conditions.
    pub const MONTE_CARLO: u32 = 7;
    /// Every job is done; the analyzer writes the report.
    pub const REPORT: u32 = 8;

    /// The name of each code, indexed by code.
    pub const NAMES: [&str; 9] = [
        "jobs",
        "training",
        "hold-out",
        "truth check",
        "validation",
        "fit and decision",
        "candidate validation",
        "monte carlo",
        "report",
    ];

    /// The name of `code`, `None` for a code this version does not know.
    pub fn name(code: u32) -> Option<&'static str> {
        NAMES.get(usize::try_from(code).ok()?).copied()
    }
}

/// The planner's progress broadcast (latest wins).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("railopt/StudyStatus/v5")]
pub struct StudyStatus {
    /// Jobs accepted so far (both phases, replayed ones included).
    pub done: u64,
    /// Jobs in the study: phase one, plus phase two as predicted from the
    /// number of candidates the config asks for until the decision plans
    /// it, exactly from then on (fewer when candidates coincide).
    pub total: u64,
    /// Jobs replayed from a journal on resume.
    pub replayed: u64,
    /// Jobs re-queued after their worker died or their lease expired.
    pub requeued: u64,
    /// Duplicate results dropped.
    pub duplicates: u64,
    /// Results dropped because their sender did not hold the job's lease.
    pub not_leased: u64,
    /// Results from the lease holder that lacked an output the study
    /// needs: failed attempts, their jobs queued again.
    pub incomplete: u64,
    /// 1 or 2.
    pub phase: u32,
    /// One of [`study_state`].
    pub state: u32,
    /// One of [`study_stage`].
    pub stage: u32,
    /// Padding made explicit.
    pub reserved: u32,
    /// Why the study failed (empty otherwise).
    pub message: WireText,
}

impl Default for StudyStatus {
    fn default() -> Self {
        Self {
            done: 0,
            total: 0,
            replayed: 0,
            requeued: 0,
            duplicates: 0,
            not_leased: 0,
            incomplete: 0,
            phase: 1,
            state: study_state::RUNNING,
            stage: study_stage::JOBS,
            reserved: 0,
            message: WireText::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_text_replaces_non_ascii_and_truncates() {
        let text: WireText = wire_text("W = 2.5 ± 0.1");
        assert_eq!(text_of(&text), "W = 2.5 ? 0.1");
        let long = "é".repeat(MESSAGE_CAPACITY + 44);
        let text: WireText = wire_text(&long);
        assert_eq!(text_of(&text), "?".repeat(MESSAGE_CAPACITY));
    }
}
