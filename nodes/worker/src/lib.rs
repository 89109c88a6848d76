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
//! A worker is stateless: a job carries the whole [`SimulationCase`](railopt_simulator::SimulationCase), so a
//! worker joins a study with nothing but the study id. A job that fails
//! validation (non-finite, out of range, unknown code) or whose run fails
//! gets an error result; a panic inside the simulator is caught and reported
//! the same way. The worker keeps serving in every case.

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{Ordering, fence};
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{EventId, SynchronousMultiplexing};
use iceoryx2::service::Service;
use railopt_messages::{
    self as msg, CaseWire, JobResult, MessageError, RunOutputs, Wake, WorkReply, WorkRequest,
    event_id, fail, reply_kind, status, study_state, wire_text,
};

use railopt_messages::convert::case::{decode_case, decode_simulator, encode_outputs};
use railopt_simulator::protocol::ModelOutputs;

pub mod cli;
pub mod external;
pub mod parent;

/// How long a worker that has seen its planner waits for it to answer again
/// before it takes the study for gone. A worker started before any planner
/// waits for one as long as it takes (nodes start in any order).
pub const ORPHAN_TIMEOUT: Duration = Duration::from_secs(15);

/// Outcome of one job as the worker reports it.
pub type JobOutcome = Result<RunOutputs, (u32, String)>;

/// Whatever runs a worker's jobs: the built-in model ([`simulate`], or any
/// closure over a case) or an [`external::ExternalModel`].
pub trait JobRunner {
    /// Runs job `job_id`. `stop` turns true when the worker is asked to
    /// stop; a long run should then give up (the worker drops its outcome).
    fn run(&mut self, job_id: u64, case: &CaseWire, stop: &dyn Fn() -> bool) -> JobOutcome;
}

impl<F: FnMut(&CaseWire) -> JobOutcome> JobRunner for F {
    fn run(&mut self, _job_id: u64, case: &CaseWire, _stop: &dyn Fn() -> bool) -> JobOutcome {
        self(case)
    }
}

/// Runs one wire job on the built-in simulator: decode, check, run.
/// Invalid input gives `status::INVALID_INPUT`, a failed run
/// `status::FAILED`.
pub fn simulate(case: &CaseWire) -> JobOutcome {
    let case = decode_case(case).map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
    let checked = case
        .check()
        .map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
    let output = checked.run().map_err(|e| (status::FAILED, e.to_string()))?;
    encode_outputs(&ModelOutputs::from(output.figures)).map_err(|e| (status::FAILED, e.to_string()))
}

/// Waits for the study's simulator (the planner publishes it with history,
/// so a worker that joins at any time receives it). `Ok(None)`: a signal
/// arrived or the study ended first.
pub fn receive_simulator<S: Service>(
    config: &Config,
) -> Result<Option<railopt_simulator::Simulator>, WorkerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node: Node<S> = msg::join_study::<S>(config, "railopt-worker-setup")?;
    let msg::Inbox {
        subscriber: simulator_sub,
        listener: simulator_listener,
    } = msg::inbox(&node, &msg::SIMULATOR_TOPIC)?;
    let msg::Inbox {
        subscriber: status_sub,
        listener: status_listener,
    } = msg::inbox(&node, &msg::STATUS_TOPIC)?;
    let mut check = || -> Result<ControlFlow<Option<railopt_simulator::Simulator>>, WorkerError> {
        if let Some(sample) = simulator_sub
            .receive()
            .map_err(fail(msg::SIMULATOR, "receiving"))?
        {
            return decode_simulator(&sample)
                .map(|s| ControlFlow::Break(Some(s)))
                .map_err(|e| WorkerError::Simulator(e.to_string()));
        }
        while let Some(sample) = status_sub
            .receive()
            .map_err(fail(msg::STATUS, "receiving"))?
        {
            match sample.state {
                study_state::FAILED => {
                    return Err(WorkerError::StudyFailed(msg::text_of(&sample.message)));
                }
                study_state::FINISHED => return Ok(ControlFlow::Break(None)),
                _ => {}
            }
        }
        Ok(ControlFlow::Continue(()))
    };
    // The description may be in the service's history already.
    if let ControlFlow::Break(simulator) = check()? {
        return Ok(simulator);
    }
    Ok(msg::run_node_loop(
        &[&simulator_listener, &status_listener],
        msg::IDLE_CHECK_INTERVAL,
        &mut check,
    )?
    .done_or(())
    .ok()
    .flatten())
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
    /// The study's simulator description is unusable.
    #[error("the study's simulator: {0}")]
    Simulator(String),
    /// The worker cannot tie its life to its parent's.
    #[error("{0}")]
    Parent(String),
}

type Asked<S> = PendingResponse<S, WorkRequest, (), WorkReply, ()>;

/// What a worker reads of a request it sent.
trait RequestState {
    /// A reply is there to receive.
    fn has_reply(&self) -> bool;
    /// The request reached the planner and the planner still holds it
    /// (it may still answer).
    fn is_open(&self) -> bool;
}

impl<S: Service> RequestState for Asked<S> {
    fn has_reply(&self) -> bool {
        self.has_response()
    }
    fn is_open(&self) -> bool {
        self.number_of_server_connections() > 0 && self.is_connected()
    }
}

/// Whether a request that had no reply when last received from is to be
/// kept: the planner still holds it, or its reply has arrived since.
///
/// The planner sends a reply and then drops its side of the request, which
/// closes it. So the request is read the other way round: open first, then
/// the reply. Read reply first, a reply sent and its request closed between
/// the two reads leave a request that looks unanswered and closed; it would
/// be dropped with its job inside, and the job would wait out its lease
/// before it is handed out again.
fn may_still_answer(request: &impl RequestState) -> bool {
    if request.is_open() {
        return true;
    }
    // Pairs with the planner's release fence between sending a reply and
    // closing its request: a request seen closed shows the reply sent
    // before.
    fence(Ordering::Acquire);
    request.has_reply()
}

/// Runs a worker in the domain of `config` until the planner sends
/// "shutdown", a signal arrives, or the study ends. `exec` runs one job
/// (the binary passes [`simulate`] or an external model); it may panic,
/// which is reported as a failed job.
pub fn run_worker<S: Service>(
    config: &Config,
    options: &WorkerOptions,
    mut exec: impl JobRunner,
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
    let listener: Listener<S> = msg::listener(&node, msg::WORK_REPLY_EVENT)?;
    // Results wake the planner through the work event, which its loop
    // sleeps on anyway.
    let work_notifier = msg::notifier(&node, msg::WORK_EVENT)?;
    let publisher =
        msg::blocking_publisher(&msg::open_pubsub(&node, &msg::RESULTS_TOPIC)?, msg::RESULTS)?;
    let status_sub = msg::reader(&node, &msg::STATUS_TOPIC)?;

    // Not `run_node_loop`: a worker with a reply in hand must not sleep.
    let waitset = msg::NodeWaitSet::<S>::new()?;
    let waiter = waitset.attach(&[&listener], msg::IDLE_CHECK_INTERVAL)?;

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
    // Until a planner has been seen, the worker waits for one to start.
    let mut planner_seen = false;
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
            // A wake-up carries no data: the replies are in the pending
            // responses.
            if waiter.wait()? == Wake::Signal {
                summary.stop = WorkerStop::Signal;
                return Ok(summary);
            }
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
            pending.retain(may_still_answer);
            if !pending.is_empty() {
                last_planner_seen = Instant::now();
                planner_seen = true;
                continue;
            }
            if last_state == study_state::FINISHED {
                return Ok(summary);
            }
            if last_state == study_state::FAILED {
                return Err(WorkerError::StudyFailed(last_message));
            }
            if planner_seen && last_planner_seen.elapsed() > ORPHAN_TIMEOUT {
                return Err(WorkerError::NoPlanner(format!(
                    "no planner answered for {} s; is the study running?",
                    ORPHAN_TIMEOUT.as_secs()
                )));
            }
            continue;
        };
        last_planner_seen = Instant::now();
        planner_seen = true;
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
                let stop = || node.wait(Duration::ZERO).is_err();
                let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
                    exec.run(reply.job_id, &reply.case, &stop)
                }))
                .unwrap_or_else(|_| Err((status::FAILED, "the simulator panicked".into())));
                if stop() {
                    // Stopped mid-job: the outcome is not a result; the
                    // planner re-queues the job.
                    summary.stop = WorkerStop::Signal;
                    return Ok(summary);
                }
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
    use std::cell::Cell;

    use iceoryx2::prelude::local;

    use railopt_messages::convert::case::encode_case;
    use railopt_simulator::SimulationCase;

    /// A request the planner answers, and closes, while the worker reads
    /// it: from the worker's `at`-th read on it shows answered and closed.
    struct AnsweredDuringRead {
        reads: Cell<usize>,
        at: usize,
    }

    impl AnsweredDuringRead {
        fn answered(&self) -> bool {
            let read = self.reads.get();
            self.reads.set(read + 1);
            read >= self.at
        }
    }

    impl RequestState for AnsweredDuringRead {
        fn has_reply(&self) -> bool {
            self.answered()
        }
        fn is_open(&self) -> bool {
            !self.answered()
        }
    }

    #[test]
    fn a_request_answered_while_the_worker_reads_it_is_kept() {
        for at in 0..4 {
            let request = AnsweredDuringRead {
                reads: Cell::new(0),
                at,
            };
            assert!(may_still_answer(&request), "answered at read {at}");
        }
    }

    #[test]
    fn a_request_closed_without_a_reply_is_dropped_and_one_answered_is_kept() {
        let id = format!("sim{}-asked", std::process::id());
        let config = msg::domain_config(&id).expect("domain");
        {
            let node: Node<local::Service> = msg::join_study(&config, "asked").expect("node");
            let work = msg::open_work(&node).expect("work");
            let server = work.server_builder().create().expect("server");
            let client = work.client_builder().create().expect("client");
            let ask = || {
                client
                    .send_copy(WorkRequest {
                        node_id: 1,
                        listener_id: 2,
                        pid: 3,
                        jobs_done: 0,
                    })
                    .expect("request")
            };

            let unanswered = ask();
            let active = server.receive().expect("receive").expect("a request");
            assert!(may_still_answer(&unanswered), "held by the planner");
            drop(active);
            assert!(!may_still_answer(&unanswered), "forgotten by the planner");

            let answered = ask();
            let active = server.receive().expect("receive").expect("a request");
            active.send_copy(job_reply()).expect("reply");
            drop(active);
            assert!(!answered.is_connected(), "the planner closed it");
            assert!(may_still_answer(&answered), "its reply is there");
            assert_eq!(
                answered.receive().expect("receive").map(|r| r.job_id),
                Some(7)
            );
        }
        msg::sweep_study_files(&id).expect("sweep");
    }

    fn job_reply() -> WorkReply {
        WorkReply {
            kind: reply_kind::JOB,
            stage: 0,
            job_id: 7,
            case: CaseWire::default(),
        }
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
