//! The simulator worker node: asks the planner for work, runs each job on
//! the simulator, publishes the result with the job id.
//!
//! Pull model (see `railopt_messages`): the worker sends "ready"
//! [`WorkRequest`]s carrying its node id and the id of its reply listener,
//! sleeps in a `WaitSet` until the planner fires that listener, and gets
//! exactly one [`WorkReply`] per request: a job or "shutdown". A worker asks
//! only for the job it runs next and one ahead, so load balances itself and
//! a worker that joins mid-study just starts asking.
//!
//! A worker is stateless: a job carries the whole [`SimulationCase`], so a
//! worker joins a study with nothing but the study id. A job that fails
//! validation (non-finite, out of range, unknown code) or whose run fails
//! gets an error result; a panic inside the simulator is caught and reported
//! the same way. The worker keeps serving in every case.

use std::collections::VecDeque;
use std::panic::AssertUnwindSafe;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{CallbackProgression, EventId, SynchronousMultiplexing, WaitSetBuilder};
use iceoryx2::service::Service;
use iceoryx2::waitset::WaitSetRunResult;
use railopt_messages::{
    self as msg, CaseWire, JobResult, MessageError, RunOutputs, StudyStatus, WorkReply,
    WorkRequest, codes, event_id, fail, reply_kind, status, study_state, wire_text,
};

use crate::{
    CurveSettings, Load, ModelKind, RideMethod, RideSettings, RunCondition, RunOutput, SimError,
    SimSettings, SimulationCase, SolverKind, Spectrum, Suspension, TrackSettings, VehicleParams,
    Window,
};

/// How long a worker waits for a planner to appear before giving up.
pub const ORPHAN_TIMEOUT: Duration = Duration::from_secs(15);

/// Flattens a case into its wire form (every field; nothing is defaulted).
pub fn encode_case(case: &SimulationCase) -> CaseWire {
    let v = &case.vehicle;
    let s = &case.suspension;
    let c = &case.condition;
    let t = &case.settings.track;
    let k = &case.settings.curve;
    let r = &case.settings.ride;
    CaseWire {
        car_body_mass_t: v.car_body_mass_t,
        car_body_pitch_inertia_t_m2: v.car_body_pitch_inertia_t_m2,
        car_body_roll_inertia_t_m2: v.car_body_roll_inertia_t_m2,
        bogie_mass_t: v.bogie_mass_t,
        bogie_pitch_inertia_t_m2: v.bogie_pitch_inertia_t_m2,
        bogie_roll_inertia_t_m2: v.bogie_roll_inertia_t_m2,
        wheelset_mass_t: v.wheelset_mass_t,
        bogie_centre_distance_m: v.bogie_centre_distance_m,
        wheelbase_m: v.wheelbase_m,
        wheel_diameter_m: v.wheel_diameter_m,
        primary_lateral_semi_spacing_m: v.primary_lateral_semi_spacing_m,
        secondary_lateral_semi_spacing_m: v.secondary_lateral_semi_spacing_m,
        contact_semi_spacing_m: v.contact_semi_spacing_m,
        sensor_lateral_offset_m: v.sensor_lateral_offset_m,
        car_body_length_m: v.car_body_length_m,
        car_body_width_m: v.car_body_width_m,
        car_body_cg_height_m: v.car_body_cg_height_m,
        secondary_height_m: v.secondary_height_m,
        mass_per_passenger_kg: v.mass_per_passenger_kg,
        bending_frequency_hz: v.bending_frequency_hz,
        bending_damping_ratio: v.bending_damping_ratio,
        kpz_kn_per_m: s.kpz_kn_per_m,
        cpz_kns_per_m: s.cpz_kns_per_m,
        ksz_kn_per_m: s.ksz_kn_per_m,
        csz_kns_per_m: s.csz_kns_per_m,
        speed_kmh: c.speed_kmh,
        radius_m: c.radius_m.unwrap_or(0.0),
        min_wavelength_m: t.min_wavelength_m,
        max_wavelength_m: t.max_wavelength_m,
        section_length_m: t.section_length_m,
        design_speed_kmh: k.design_speed_kmh,
        max_cant_mm: k.max_cant_mm,
        max_cant_rate_mm_per_s: k.max_cant_rate_mm_per_s,
        tangent_length_m: k.tangent_length_m,
        ride_window_s: r.window_s,
        ride_overlap: r.overlap,
        ride_min_frequency_hz: r.min_frequency_hz,
        ride_max_frequency_hz: r.max_frequency_hz,
        sample_rate_hz: case.settings.sample_rate_hz,
        time_step_s: case.settings.time_step_s,
        warmup_s: case.settings.warmup_s,
        track_seed: t.seed,
        passenger_capacity: v.passenger_capacity,
        load: match c.load {
            Load::No => codes::LOAD_NO,
            Load::Half => codes::LOAD_HALF,
            Load::Full => codes::LOAD_FULL,
        },
        has_radius: u32::from(c.radius_m.is_some()),
        model: match case.settings.model {
            ModelKind::Rigid => codes::MODEL_RIGID,
            ModelKind::Flexible => codes::MODEL_FLEXIBLE,
        },
        solver: match case.settings.solver {
            SolverKind::Time => codes::SOLVER_TIME,
            SolverKind::Freq => codes::SOLVER_FREQ,
        },
        spectrum: match t.spectrum {
            Spectrum::GermanHigh => codes::SPECTRUM_GERMAN_HIGH,
            Spectrum::GermanLow => codes::SPECTRUM_GERMAN_LOW,
        },
        ride_method: match r.method {
            RideMethod::Gb5599 => codes::RIDE_GB5599,
            RideMethod::Filter => codes::RIDE_FILTER,
        },
        ride_window: match r.window {
            Window::Hann => codes::WINDOW_HANN,
            Window::Rect => codes::WINDOW_RECT,
        },
        unbalanced_roll_moment: u32::from(k.unbalanced_roll_moment),
    }
}

fn code<T>(field: &'static str, value: u32, options: &[(u32, T)]) -> Result<T, SimError>
where
    T: Copy,
{
    options
        .iter()
        .find(|(c, _)| *c == value)
        .map(|(_, t)| *t)
        .ok_or_else(|| SimError::invalid(field, f64::from(value), "unknown code on the wire"))
}

fn flag(field: &'static str, value: u32) -> Result<bool, SimError> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(SimError::invalid(field, f64::from(other), "must be 0 or 1")),
    }
}

/// Rebuilds a case from its wire form. Unknown enumeration codes are an
/// error (a corrupt or foreign peer); value ranges are left to
/// [`SimulationCase::check`].
pub fn decode_case(w: &CaseWire) -> Result<SimulationCase, SimError> {
    let load = code(
        "condition.load",
        w.load,
        &[
            (codes::LOAD_NO, Load::No),
            (codes::LOAD_HALF, Load::Half),
            (codes::LOAD_FULL, Load::Full),
        ],
    )?;
    let unbalanced_roll_moment = flag(
        "settings.curve.unbalanced_roll_moment",
        w.unbalanced_roll_moment,
    )?;
    let radius_m = flag("condition.has_radius", w.has_radius)?.then_some(w.radius_m);
    let model = code(
        "settings.model",
        w.model,
        &[
            (codes::MODEL_RIGID, ModelKind::Rigid),
            (codes::MODEL_FLEXIBLE, ModelKind::Flexible),
        ],
    )?;
    let solver = code(
        "settings.solver",
        w.solver,
        &[
            (codes::SOLVER_TIME, SolverKind::Time),
            (codes::SOLVER_FREQ, SolverKind::Freq),
        ],
    )?;
    let spectrum = code(
        "settings.track.spectrum",
        w.spectrum,
        &[
            (codes::SPECTRUM_GERMAN_HIGH, Spectrum::GermanHigh),
            (codes::SPECTRUM_GERMAN_LOW, Spectrum::GermanLow),
        ],
    )?;
    let method = code(
        "settings.ride.method",
        w.ride_method,
        &[
            (codes::RIDE_GB5599, RideMethod::Gb5599),
            (codes::RIDE_FILTER, RideMethod::Filter),
        ],
    )?;
    let window = code(
        "settings.ride.window",
        w.ride_window,
        &[
            (codes::WINDOW_HANN, Window::Hann),
            (codes::WINDOW_RECT, Window::Rect),
        ],
    )?;
    Ok(SimulationCase {
        vehicle: VehicleParams {
            car_body_mass_t: w.car_body_mass_t,
            car_body_pitch_inertia_t_m2: w.car_body_pitch_inertia_t_m2,
            car_body_roll_inertia_t_m2: w.car_body_roll_inertia_t_m2,
            bogie_mass_t: w.bogie_mass_t,
            bogie_pitch_inertia_t_m2: w.bogie_pitch_inertia_t_m2,
            bogie_roll_inertia_t_m2: w.bogie_roll_inertia_t_m2,
            wheelset_mass_t: w.wheelset_mass_t,
            bogie_centre_distance_m: w.bogie_centre_distance_m,
            wheelbase_m: w.wheelbase_m,
            wheel_diameter_m: w.wheel_diameter_m,
            primary_lateral_semi_spacing_m: w.primary_lateral_semi_spacing_m,
            secondary_lateral_semi_spacing_m: w.secondary_lateral_semi_spacing_m,
            contact_semi_spacing_m: w.contact_semi_spacing_m,
            sensor_lateral_offset_m: w.sensor_lateral_offset_m,
            car_body_length_m: w.car_body_length_m,
            car_body_width_m: w.car_body_width_m,
            car_body_cg_height_m: w.car_body_cg_height_m,
            secondary_height_m: w.secondary_height_m,
            passenger_capacity: w.passenger_capacity,
            mass_per_passenger_kg: w.mass_per_passenger_kg,
            bending_frequency_hz: w.bending_frequency_hz,
            bending_damping_ratio: w.bending_damping_ratio,
        },
        suspension: Suspension {
            kpz_kn_per_m: w.kpz_kn_per_m,
            cpz_kns_per_m: w.cpz_kns_per_m,
            ksz_kn_per_m: w.ksz_kn_per_m,
            csz_kns_per_m: w.csz_kns_per_m,
        },
        condition: RunCondition {
            speed_kmh: w.speed_kmh,
            load,
            radius_m,
        },
        settings: SimSettings {
            model,
            solver,
            track: TrackSettings {
                spectrum,
                min_wavelength_m: w.min_wavelength_m,
                max_wavelength_m: w.max_wavelength_m,
                section_length_m: w.section_length_m,
                seed: w.track_seed,
            },
            curve: CurveSettings {
                design_speed_kmh: w.design_speed_kmh,
                max_cant_mm: w.max_cant_mm,
                max_cant_rate_mm_per_s: w.max_cant_rate_mm_per_s,
                tangent_length_m: w.tangent_length_m,
                unbalanced_roll_moment,
            },
            ride: RideSettings {
                method,
                window,
                window_s: w.ride_window_s,
                overlap: w.ride_overlap,
                min_frequency_hz: w.ride_min_frequency_hz,
                max_frequency_hz: w.ride_max_frequency_hz,
            },
            sample_rate_hz: w.sample_rate_hz,
            time_step_s: w.time_step_s,
            warmup_s: w.warmup_s,
        },
    })
}

/// The scalar outputs that travel on the wire.
pub fn encode_output(output: &RunOutput) -> RunOutputs {
    RunOutputs {
        w: output.w,
        w_front: output.w_front,
        w_rear: output.w_rear,
        w_centre: output.w_centre,
        rms_front_m_s2: output.rms_front_m_s2,
        rms_centre_m_s2: output.rms_centre_m_s2,
        rms_rear_m_s2: output.rms_rear_m_s2,
    }
}

/// Outcome of one job as the worker reports it.
pub type JobOutcome = Result<RunOutputs, (u32, String)>;

/// Runs one wire job on the simulator: decode, check, run. Invalid input
/// gives `status::INVALID_INPUT`, a failed run `status::FAILED`.
pub fn simulate(case: &CaseWire) -> JobOutcome {
    let case = decode_case(case).map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
    let checked = case
        .check()
        .map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
    let output = checked.run().map_err(|e| (status::FAILED, e.to_string()))?;
    Ok(encode_output(&output))
}

/// Knobs of a worker (the defaults are what the binary uses).
#[derive(Debug, Clone, Default)]
pub struct WorkerOptions {
    /// Node name suffix for logs.
    pub name: Option<String>,
    /// Test hook: after this many finished jobs, take one more job and
    /// vanish without answering it (as a crashed worker would, except
    /// that the node is released).
    pub abandon_after: Option<u64>,
    /// Test hook: after this many finished jobs, hold the next one this
    /// long before running it, alive but silent, as a hung simulation
    /// would; then carry on (its result arrives late).
    pub stall: Option<(u64, Duration)>,
}

/// What a worker did.
#[derive(Debug, Clone, Default)]
pub struct WorkerSummary {
    /// Ids of the jobs it finished, in the order it ran them.
    pub jobs: Vec<u64>,
    /// Why it stopped.
    pub stop: WorkerStop,
}

/// Why a worker stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum WorkerStop {
    /// The planner said the study is over.
    #[default]
    Shutdown,
    /// SIGINT/SIGTERM.
    Signal,
    /// The abandon test hook fired.
    Abandoned,
    /// The planner vanished while this worker ran a job; the result was
    /// not delivered (and is not journaled, so a resume re-runs it).
    PlannerGone,
}

/// Worker failures.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// Messaging failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// The planner is gone or never came.
    #[error("{0}")]
    NoPlanner(String),
    /// The study failed.
    #[error("the study failed: {0}")]
    StudyFailed(String),
}

type Asked<S> = PendingResponse<S, WorkRequest, (), WorkReply, ()>;

/// Runs a worker in the domain of `config` until the planner sends
/// "shutdown", a signal arrives, or the study ends. `exec` runs one job
/// (the binary passes [`simulate`]); it may panic, which is reported as a
/// failed job.
pub fn run_worker<S: Service>(
    config: &Config,
    options: &WorkerOptions,
    mut exec: impl FnMut(&CaseWire) -> JobOutcome,
) -> Result<WorkerSummary, WorkerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let name = options
        .name
        .clone()
        .unwrap_or_else(|| "railopt-worker".into());
    let node: Node<S> = msg::join_study::<S>(config, &name)?;
    let node_id = node.id().value();

    let work = msg::open_work(&node)?;
    let client = work
        .client_builder()
        .create()
        .map_err(fail(msg::WORK, "creating a client"))?;
    let reply_event = msg::open_event(&node, msg::WORK_REPLY_EVENT)?;
    let listener: Listener<S> = reply_event
        .listener_builder()
        .create()
        .map_err(fail(msg::WORK_REPLY_EVENT, "creating a listener"))?;
    let work_event = msg::open_event(&node, msg::WORK_EVENT)?;
    let work_notifier = work_event
        .notifier_builder()
        .create()
        .map_err(fail(msg::WORK_EVENT, "creating a notifier"))?;
    let results = msg::open_pubsub::<S, JobResult>(&node, &msg::RESULTS_SPEC)?;
    let publisher = msg::blocking_publisher(&results, msg::RESULTS)?;
    let status_service = msg::open_pubsub::<S, StudyStatus>(&node, &msg::STATUS_SPEC)?;
    let status_sub = status_service
        .subscriber_builder()
        .create()
        .map_err(fail(msg::STATUS, "creating a subscriber"))?;

    let waitset = WaitSetBuilder::new()
        .create::<S>()
        .map_err(fail("waitset", "creating"))?;
    let _reply_guard = waitset
        .attach_notification(&listener)
        .map_err(fail("waitset", "attaching"))?;
    let _tick = waitset
        .attach_interval(msg::IDLE_CHECK_INTERVAL)
        .map_err(fail("waitset", "attaching"))?;

    let request = WorkRequest {
        node_id,
        listener_id: listener.id().value(),
        pid: std::process::id(),
        jobs_done: 0,
    };
    let mut summary = WorkerSummary::default();
    // Requests out, oldest first: one for the next job and one ahead, so
    // that the planner's answer is usually there when a job ends.
    let mut pending: VecDeque<Asked<S>> = VecDeque::new();
    // Requests or results sent since the planner was last woken.
    let mut owe_wake = false;
    let mut last_planner_seen = Instant::now();
    let mut last_state = study_state::RUNNING;
    let mut last_message = String::new();
    loop {
        while pending.len() < msg::WORK_REQUESTS_AHEAD {
            let mut req = request;
            req.jobs_done = u32::try_from(summary.jobs.len()).unwrap_or(u32::MAX);
            pending.push_back(
                client
                    .send_copy(req)
                    .map_err(fail(msg::WORK, "sending a request"))?,
            );
            owe_wake = true;
        }
        // Holding a reply already, the worker lets the planner sleep on and
        // wakes it when it runs dry: one wake-up for the results and
        // requests of several jobs. A request sent before the planner's
        // server exists reaches nobody; it is re-sent after the next tick.
        let in_hand = pending.iter().any(|p| p.has_response());
        if !in_hand {
            if owe_wake {
                work_notifier
                    .notify_with_custom_event_id(EventId::new(event_id::REQUEST))
                    .map_err(fail(msg::WORK_EVENT, "notifying"))?;
                owe_wake = false;
            }
            let outcome = waitset
                .wait_and_process_once(|_| CallbackProgression::Continue)
                .map_err(fail("waitset", "waiting"))?;
            if matches!(
                outcome,
                WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
            ) {
                summary.stop = WorkerStop::Signal;
                return Ok(summary);
            }
            // Drain the wake-ups; the data is in the pending responses.
            let _ = listener.try_wait(|_| {});
            while let Some(sample) = status_sub
                .receive()
                .map_err(fail(msg::STATUS, "receiving"))?
            {
                last_state = sample.state;
                last_message = msg::text_of(&sample.message);
            }
        } else if node.wait(Duration::ZERO).is_err() {
            // Jobs in hand keep it from the WaitSet, which is where signals
            // are seen: SIGINT/SIGTERM must stop a busy worker too.
            summary.stop = WorkerStop::Signal;
            return Ok(summary);
        }
        let mut reply = None;
        for index in 0..pending.len() {
            let received = pending[index]
                .receive()
                .map_err(fail(msg::WORK, "receiving a reply"))?
                .map(|sample| *sample);
            if received.is_some() {
                // Answered: release the request before the next is sent.
                drop(pending.remove(index));
                reply = received;
                break;
            }
        }
        let Some(reply) = reply else {
            // Requests nobody (or nobody any more) serves are dropped and
            // asked again; with none left, leave if the study is over or
            // never starts.
            pending.retain(|p| {
                p.has_response() || (p.number_of_server_connections() > 0 && p.is_connected())
            });
            if !pending.is_empty() {
                last_planner_seen = Instant::now();
                continue;
            }
            if last_state == study_state::FINISHED {
                return Ok(summary);
            }
            if last_state == study_state::FAILED {
                return Err(WorkerError::StudyFailed(last_message));
            }
            if last_planner_seen.elapsed() > ORPHAN_TIMEOUT {
                return Err(WorkerError::NoPlanner(format!(
                    "no planner answered for {} s; is the study running?",
                    ORPHAN_TIMEOUT.as_secs()
                )));
            }
            continue;
        };
        last_planner_seen = Instant::now();
        match reply.kind {
            reply_kind::SHUTDOWN => return Ok(summary),
            reply_kind::JOB => {
                if options.abandon_after == Some(summary.jobs.len() as u64) {
                    summary.stop = WorkerStop::Abandoned;
                    return Ok(summary);
                }
                if let Some((at, pause)) = options.stall
                    && at == summary.jobs.len() as u64
                {
                    std::thread::sleep(pause);
                }
                let started = Instant::now();
                let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| exec(&reply.case)))
                    .unwrap_or_else(|_| Err((status::FAILED, "the simulator panicked".into())));
                let mut result = JobResult {
                    worker_node_id: node_id,
                    job_id: reply.job_id,
                    elapsed_ns: u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX),
                    status: status::OK,
                    reserved: 0,
                    outputs: RunOutputs::default(),
                    message: Default::default(),
                };
                match outcome {
                    Ok(outputs) => result.outputs = outputs,
                    Err((code, text)) => {
                        result.status = code;
                        result.message = wire_text(&text);
                    }
                }
                let receivers = publisher
                    .send_copy(result)
                    .map_err(fail(msg::RESULTS, "publishing a result"))?;
                if receivers == 0 {
                    // The planner is gone (study stopped or crashed): the
                    // job is not journaled, so a resumed study runs it again.
                    summary.stop = WorkerStop::PlannerGone;
                    return Ok(summary);
                }
                // The wake-up is owed: it goes with the next request.
                owe_wake = true;
                summary.jobs.push(reply.job_id);
            }
            other => {
                return Err(WorkerError::NoPlanner(format!(
                    "the planner sent an unknown reply kind {other}"
                )));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unusual_case() -> SimulationCase {
        let mut case = SimulationCase::default();
        // Every field away from its default, so a field dropped or swapped
        // on the way shows up.
        let v = &mut case.vehicle;
        let fields: [&mut f64; 21] = [
            &mut v.car_body_mass_t,
            &mut v.car_body_pitch_inertia_t_m2,
            &mut v.car_body_roll_inertia_t_m2,
            &mut v.bogie_mass_t,
            &mut v.bogie_pitch_inertia_t_m2,
            &mut v.bogie_roll_inertia_t_m2,
            &mut v.wheelset_mass_t,
            &mut v.bogie_centre_distance_m,
            &mut v.wheelbase_m,
            &mut v.wheel_diameter_m,
            &mut v.primary_lateral_semi_spacing_m,
            &mut v.secondary_lateral_semi_spacing_m,
            &mut v.contact_semi_spacing_m,
            &mut v.sensor_lateral_offset_m,
            &mut v.car_body_length_m,
            &mut v.car_body_width_m,
            &mut v.car_body_cg_height_m,
            &mut v.secondary_height_m,
            &mut v.mass_per_passenger_kg,
            &mut v.bending_frequency_hz,
            &mut v.bending_damping_ratio,
        ];
        for (i, f) in fields.into_iter().enumerate() {
            *f += 0.125 * (i as f64 + 1.0);
        }
        v.passenger_capacity = 77;
        case.suspension = Suspension {
            kpz_kn_per_m: 1111.0,
            cpz_kns_per_m: 22.5,
            ksz_kn_per_m: 166.0,
            csz_kns_per_m: 41.0,
        };
        case.condition = RunCondition {
            speed_kmh: 260.0,
            load: Load::Full,
            radius_m: Some(8000.0),
        };
        let s = &mut case.settings;
        s.model = ModelKind::Flexible;
        s.solver = SolverKind::Freq;
        s.track = TrackSettings {
            spectrum: Spectrum::GermanLow,
            min_wavelength_m: 1.5,
            max_wavelength_m: 70.0,
            section_length_m: 1234.0,
            seed: 987_654_321_012,
        };
        s.curve = CurveSettings {
            design_speed_kmh: 310.0,
            max_cant_mm: 150.0,
            max_cant_rate_mm_per_s: 30.0,
            tangent_length_m: 150.0,
            unbalanced_roll_moment: !CurveSettings::default().unbalanced_roll_moment,
        };
        s.ride = RideSettings {
            method: RideMethod::Filter,
            window: Window::Rect,
            window_s: 4.0,
            overlap: 0.25,
            min_frequency_hz: 0.6,
            max_frequency_hz: 35.0,
        };
        s.sample_rate_hz = 256.0;
        s.time_step_s = 0.0005;
        s.warmup_s = 7.0;
        case
    }

    #[test]
    fn case_round_trips_through_the_wire() {
        for case in [SimulationCase::default(), unusual_case()] {
            let back = decode_case(&encode_case(&case)).expect("decodes");
            assert_eq!(back, case);
        }
        let mut straight = unusual_case();
        straight.condition.radius_m = None;
        assert_eq!(
            decode_case(&encode_case(&straight)).expect("decodes"),
            straight
        );
    }

    #[test]
    fn unknown_codes_are_rejected_not_guessed() {
        let mut wire = encode_case(&SimulationCase::default());
        wire.load = 7;
        assert!(matches!(
            decode_case(&wire),
            Err(SimError::InvalidParameter { ref field, .. }) if field == "condition.load"
        ));
        let mut wire = encode_case(&SimulationCase::default());
        wire.has_radius = 2;
        assert!(decode_case(&wire).is_err());
    }

    #[test]
    fn invalid_values_give_an_error_outcome() {
        let mut wire = encode_case(&SimulationCase::default());
        wire.kpz_kn_per_m = f64::NAN;
        let outcome = simulate(&wire);
        assert!(matches!(outcome, Err((status::INVALID_INPUT, ref m)) if m.contains("kpz")));
        let mut wire = encode_case(&SimulationCase::default());
        wire.speed_kmh = -5.0;
        assert!(matches!(simulate(&wire), Err((status::INVALID_INPUT, _))));
    }
}
