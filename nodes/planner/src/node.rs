//! The planner node: conductor of a study and the only work server.
//!
//! * Work dispatch (pull model): idle workers' "ready" requests wait in a
//!   queue; each is answered with exactly one job, lowest pending id first.
//!   Each job handed out gets a lease (job → worker node id).
//! * Liveness: every [`LEASE_SCAN_INTERVAL`](railopt_messages::LEASE_SCAN_INTERVAL)
//!   the planner lists the domain's nodes, cleans up the dead ones, and
//!   re-queues every job leased to a node that is no longer alive
//!   (at-least-once delivery; results are de-duplicated by job id).
//! * Results: each accepted result is re-published on `accepted` (single
//!   publisher, nothing dropped) for the fitter and analyzer, and written
//!   to the journal (`runs.jsonl`) in job-id order: as soon as every
//!   lower-id job is written, and at the latest when the planner stops,
//!   however it stops.
//! * Phases: phase one runs the jobs that do not depend on the
//!   robust-design decision; the analyzer's decision adds phase two; the
//!   analyzer's completion ends the study, after which every request is
//!   answered with "shutdown".
//! * Resume: journaled jobs are not run again; they are replayed on
//!   `accepted` as soon as their phase is planned.
//!
//! The rules live in `dispatch` (the `Planner`: one method per event, no
//! IPC) and the file format in `journal`; [`run_planner`] is the IPC side:
//! inside the shared node loop ([`railopt_messages::run_node_loop`]) it
//! receives from the ports, calls the planner, and sends what it returns.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::prelude::{CallbackProgression, EventId, PortFactory, SynchronousMultiplexing};
use iceoryx2::service::Service;
use iceoryx2::service::port_factory::server::ServerCreateError;
use railopt_fitter::wire::encode_task;
use railopt_messages::{
    self as msg, Completion, DecisionWire, FitTaskWire, JobResult, MessageError, StudyStatus,
    event_id, fail,
};
use railopt_simulator::SimulationCase;

mod dispatch;
mod journal;

use dispatch::{Planner, Verdict};
use journal::Journal;
pub use journal::{JournalRecord, read_journal};

/// One job as the dispatcher sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedJob {
    /// Unique, deterministic id.
    pub id: u64,
    /// What the job is for (journaled as is).
    pub stage: serde_json::Value,
    /// The simulation.
    pub case: SimulationCase,
}

/// What the dispatcher needs from a study plan.
pub trait JobPlan {
    /// Jobs that do not depend on the decision.
    fn phase_one(&self) -> Vec<PlannedJob>;
    /// Jobs that validate a decision.
    fn phase_two(&self, decision: &DecisionWire) -> Result<Vec<PlannedJob>, String>;
    /// The surrogate fitter's task, published once for the fitter; `None`
    /// when the plan has no fitter.
    fn fit_task(&self) -> Option<railopt_fitter::FitTask> {
        None
    }
}

/// Planner settings.
#[derive(Debug, Clone)]
pub struct PlannerOptions {
    /// Journal file (`<out>/runs.jsonl`); `None` keeps no journal.
    pub journal: Option<PathBuf>,
    /// Read the journal first and do not re-run what it holds.
    pub resume: bool,
    /// Subscribers that must be connected to `accepted` (fitter, analyzer)
    /// before any result is accepted, so none of them misses one.
    pub consumers: usize,
    /// A lease older than this (and than
    /// [`LEASE_TIMEOUT_PER_SLOWEST_JOB`](msg::LEASE_TIMEOUT_PER_SLOWEST_JOB)
    /// times the slowest job so far) is presumed stuck and handed out again.
    pub lease_timeout: std::time::Duration,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            journal: None,
            resume: false,
            consumers: 0,
            lease_timeout: msg::LEASE_TIMEOUT,
        }
    }
}

/// What the planner did.
#[derive(Debug, Clone, Default)]
pub struct PlannerSummary {
    /// Every accepted result, by job id.
    pub results: BTreeMap<u64, JobResult>,
    /// Jobs re-queued after their worker died or their lease expired.
    pub requeued: u64,
    /// Of those, jobs re-queued because their lease expired (the worker
    /// was alive but silent).
    pub expired: u64,
    /// Duplicate results dropped.
    pub duplicates: u64,
    /// Jobs replayed from the journal.
    pub replayed: u64,
    /// Distinct workers that took at least one job.
    pub workers: usize,
}

/// Planner failures.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// Messaging failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// The journal could not be read or written.
    #[error("journal `{path}`: {reason}")]
    Journal {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The study failed in another node.
    #[error("the study failed: {0}")]
    StudyFailed(String),
    /// SIGINT/SIGTERM.
    #[error("interrupted by a signal; finished runs are in the journal (resume with --resume)")]
    Interrupted,
    /// Another planner serves this study: a study has exactly one.
    #[error(
        "a planner is already running for this study; this one leaves it and its journal alone"
    )]
    AlreadyRunning,
}

/// Runs the planner in the domain of `config` until the analyzer reports
/// completion (Ok), the study fails, or a signal arrives. However it stops,
/// every accepted result is in the journal.
pub fn run_planner<S: Service>(
    config: &Config,
    plan: &dyn JobPlan,
    options: &PlannerOptions,
) -> Result<PlannerSummary, PlannerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-planner")?;

    // Ports. Receivers are created before anything can be sent to them.
    let work = msg::open_work(&node)?;
    let server = work
        .server_builder()
        .create()
        .map_err(|error| match error {
            ServerCreateError::ExceedsMaxSupportedServers => PlannerError::AlreadyRunning,
            other => msg::ipc_error(msg::WORK, "creating the server", other).into(),
        })?;
    let work_listener = msg::listener(&node, msg::WORK_EVENT)?;
    let reply_notifier = msg::notifier(&node, msg::WORK_REPLY_EVENT)?;

    let results = msg::open_pubsub::<S, JobResult>(&node, &msg::RESULTS_SPEC)?;
    let results_sub = results
        .subscriber_builder()
        .buffer_size(msg::RESULT_BUFFER)
        .create()
        .map_err(fail(msg::RESULTS, "creating a subscriber"))?;

    let accepted = msg::open_pubsub::<S, JobResult>(&node, &msg::ACCEPTED_SPEC)?;
    let accepted_pub = msg::blocking_publisher(&accepted, msg::ACCEPTED)?;
    let accepted_notifier = msg::notifier(&node, msg::ACCEPTED)?;

    let decision = msg::open_pubsub::<S, DecisionWire>(&node, &msg::DECISION_SPEC)?;
    let decision_sub = msg::subscriber(&decision, msg::DECISION)?;
    let decision_listener = msg::listener(&node, msg::DECISION)?;

    let complete = msg::open_pubsub::<S, Completion>(&node, &msg::COMPLETE_SPEC)?;
    let complete_sub = msg::subscriber(&complete, msg::COMPLETE)?;
    let complete_listener = msg::listener(&node, msg::COMPLETE)?;

    let status_service = msg::open_pubsub::<S, StudyStatus>(&node, &msg::STATUS_SPEC)?;
    let status_pub = status_service
        .publisher_builder()
        .create()
        .map_err(fail(msg::STATUS, "creating a publisher"))?;
    let status_notifier = msg::notifier(&node, msg::STATUS)?;

    // The fitter's task, once, with history: a fitter started before or
    // after this planner receives it from the service.
    let fit_task_service = msg::open_pubsub::<S, FitTaskWire>(&node, &msg::FIT_TASK_SPEC)?;
    let fit_task_pub = msg::blocking_publisher(&fit_task_service, msg::FIT_TASK)?;
    if let Some(task) = plan.fit_task() {
        let wire = encode_task(&task)?;
        let sample = fit_task_pub
            .loan_uninit()
            .map_err(fail(msg::FIT_TASK, "loaning"))?;
        sample
            .write_payload(*wire)
            .send()
            .map_err(fail(msg::FIT_TASK, "publishing"))?;
        msg::notifier(&node, msg::FIT_TASK)?
            .notify_with_custom_event_id(EventId::new(event_id::SENT))
            .map_err(fail(msg::FIT_TASK, "notifying"))?;
    }

    // Journal and resume.
    let replay = match (&options.journal, options.resume) {
        (Some(path), true) => read_journal(path)?,
        _ => BTreeMap::new(),
    };
    let mut journal = match &options.journal {
        Some(path) => Some(Journal::open(path, options.resume)?),
        None => None,
    };
    let mut write_journal = |records: &[JournalRecord]| match journal.as_mut() {
        Some(journal) => journal.append(records),
        None => Ok(()),
    };
    let mut planner = Planner::new(plan, options, replay)?;

    let publish_accepted = |result: &JobResult| -> Result<(), PlannerError> {
        let receivers = accepted_pub
            .send_copy(*result)
            .map_err(fail(msg::ACCEPTED, "publishing"))?;
        if receivers < options.consumers {
            return Err(PlannerError::StudyFailed(format!(
                "job {}'s result reached {receivers} of {} consumers (fitter, analyzer): one of them is gone",
                result.job_id, options.consumers
            )));
        }
        Ok(())
    };
    let publish_status = |status: &StudyStatus| -> Result<(), PlannerError> {
        status_pub
            .send_copy(*status)
            .map_err(fail(msg::STATUS, "publishing"))?;
        status_notifier
            .notify_with_custom_event_id(EventId::new(event_id::SENT))
            .map_err(fail(msg::STATUS, "notifying"))?;
        Ok(())
    };
    let mut listener_keys: HashMap<u128, ListenerKey> = HashMap::new();

    publish_status(&planner.status())?;
    let mut last_scan = Instant::now();
    let outcome = msg::run_node_loop(
        &[&work_listener, &decision_listener, &complete_listener],
        msg::LEASE_SCAN_INTERVAL,
        || -> Result<ControlFlow<()>, PlannerError> {
            let subscribers = accepted.dynamic_config().number_of_subscribers();
            for result in planner.on_consumers(subscribers, Instant::now()) {
                publish_accepted(&result)?;
            }

            while let Some(request) = server.receive().map_err(fail(msg::WORK, "receiving"))? {
                let worker = *request.payload();
                planner.on_request(request, worker);
            }

            if planner.accepts_results() {
                while let Some(sample) = results_sub
                    .receive()
                    .map_err(fail(msg::RESULTS, "receiving"))?
                {
                    let result = *sample;
                    drop(sample);
                    if let Verdict::Accepted { journal } = planner.on_result(result, Instant::now())
                    {
                        write_journal(&journal)?;
                        publish_accepted(&result)?;
                    }
                }
            }

            while let Some(sample) = decision_sub
                .receive()
                .map_err(fail(msg::DECISION, "receiving"))?
            {
                for result in planner.on_decision(&sample, Instant::now())? {
                    publish_accepted(&result)?;
                }
            }

            while let Some(sample) = complete_sub
                .receive()
                .map_err(fail(msg::COMPLETE, "receiving"))?
            {
                if let Some(status) = planner.on_completion(&sample, Instant::now()) {
                    publish_status(&status)?;
                }
            }

            // Wake-ups come far more often than the scan is worth.
            if last_scan.elapsed() >= msg::LEASE_SCAN_INTERVAL {
                last_scan = Instant::now();
                let census = msg::cleanup_dead_nodes::<S>(config)?;
                let alive: HashSet<u128> = census.alive.into_iter().collect();
                publish_status(&planner.on_scan(&alive, last_scan))?;
            }

            planner.forget_waiting(|request| !request.is_connected());
            let mut woken: Vec<u128> = Vec::new();
            while let Some((waiting, reply)) = planner.next_reply(Instant::now()) {
                if waiting.handle.send_copy(reply).is_err() {
                    planner.on_reply_lost(&reply);
                    continue;
                }
                let listener_id = waiting.worker.listener_id;
                if !woken.contains(&listener_id) {
                    woken.push(listener_id);
                    wake_worker(&mut listener_keys, &reply_notifier, listener_id);
                }
            }
            if planner.consumers_due(Instant::now()) {
                accepted_notifier
                    .notify_with_custom_event_id(EventId::new(event_id::SENT))
                    .map_err(fail(msg::ACCEPTED, "notifying"))?;
            }

            match planner.end(work.dynamic_config().number_of_clients(), Instant::now()) {
                Some(outcome) => outcome.map(ControlFlow::Break),
                None => Ok(ControlFlow::Continue(())),
            }
        },
    )
    .and_then(|end| end.done_or(PlannerError::Interrupted));

    // Goodbye: waiting workers get "shutdown", everyone learns the end
    // state, and no accepted result stays out of the journal.
    let stop = planner.stop(&outcome);
    if let Some(status) = &stop.status {
        let _ = publish_status(status);
    }
    for waiting in stop.farewell {
        let _ = waiting.handle.send_copy(dispatch::shutdown_reply());
        wake_worker(
            &mut listener_keys,
            &reply_notifier,
            waiting.worker.listener_id,
        );
    }
    let flushed = write_journal(&stop.journal);
    outcome?;
    flushed?;
    Ok(planner.into_summary())
}

/// Wakes the one worker whose reply listener is `listener_id`.
fn wake_worker<S: Service>(
    keys: &mut HashMap<u128, ListenerKey>,
    notifier: &Notifier<S>,
    listener_id: u128,
) {
    let id = EventId::new(event_id::REPLY);
    if let Some(key) = keys.get(&listener_id)
        && notifier
            .notify_single_listener_with_custom_event_id(key, id)
            .is_ok()
    {
        return;
    }
    // Key unknown or stale: look it up. A worker not found here still
    // picks its reply up at its next idle tick.
    notifier.for_each_listener(|monofier, details| {
        if details.listener_id.value() == listener_id {
            keys.insert(listener_id, monofier.listener_key());
            let _ =
                notifier.notify_single_listener_with_custom_event_id(&monofier.listener_key(), id);
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
}

fn planned(job: crate::study::Job) -> PlannedJob {
    PlannedJob {
        id: job.id,
        stage: serde_json::to_value(job.stage).unwrap_or(serde_json::Value::Null),
        case: job.case,
    }
}

impl JobPlan for crate::study::StudyPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        crate::study::StudyPlan::phase_one(self)
            .into_iter()
            .map(planned)
            .collect()
    }
    fn fit_task(&self) -> Option<railopt_fitter::FitTask> {
        Some(crate::study::StudyPlan::fit_task(self))
    }
    fn phase_two(&self, decision: &DecisionWire) -> Result<Vec<PlannedJob>, String> {
        let decision = crate::wire::decode_decision(decision).map_err(|e| e.to_string())?;
        crate::study::StudyPlan::phase_two(self, &decision)
            .map(|jobs| jobs.into_iter().map(planned).collect())
            .map_err(|e| e.to_string())
    }
}

/// A fixed list of jobs with an optional second phase, for tests and
/// benchmarks of the machinery.
#[derive(Debug, Clone, Default)]
pub struct FixedPlan {
    /// Phase one.
    pub first: Vec<PlannedJob>,
    /// Phase two (the decision is ignored).
    pub second: Vec<PlannedJob>,
}

impl JobPlan for FixedPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        self.first.clone()
    }
    fn phase_two(&self, _decision: &DecisionWire) -> Result<Vec<PlannedJob>, String> {
        Ok(self.second.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::time::Duration;

    use iceoryx2::node::NodeBuilder;
    use iceoryx2::prelude::ipc;
    use railopt_messages::{CaseWire, RunOutputs, status, text_of, wire_text};
    use railopt_simulator::node::{JobOutcome, WorkerError, WorkerOptions, WorkerStop, run_worker};
    use railopt_simulator::wire::{decode_case, encode_case};

    static DOMAIN: AtomicUsize = AtomicUsize::new(0);

    fn domain() -> String {
        format!(
            "t{}-{}",
            std::process::id(),
            DOMAIN.fetch_add(1, Ordering::Relaxed)
        )
    }

    /// A stand-in simulation: outputs that depend on every job differently.
    fn fake_exec(case: &CaseWire) -> JobOutcome {
        let case = decode_case(case).map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
        if !case.suspension.kpz_kn_per_m.is_finite() {
            return Err((
                status::INVALID_INPUT,
                "suspension.kpz_kn_per_m is not finite".into(),
            ));
        }
        Ok(RunOutputs {
            w: case.suspension.kpz_kn_per_m.sqrt() + case.condition.speed_kmh / 100.0,
            ..RunOutputs::default()
        })
    }

    /// Jobs `range` of a stand-in plan: each case differs in Kpz.
    pub(super) fn jobs(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
        range
            .map(|id| {
                let mut case = SimulationCase::default();
                case.suspension.kpz_kn_per_m = 900.0 + id as f64;
                PlannedJob {
                    id,
                    stage: serde_json::json!({"n": id}),
                    case,
                }
            })
            .collect()
    }

    /// Plays fitter + analyzer: waits for all phase-one results, decides,
    /// waits for phase two, reports completion. With `give_up_after`, it
    /// reports a failed study instead once it has that many results.
    /// Returns what it received.
    fn consumer(
        config: &Config,
        first: usize,
        second: usize,
        give_up_after: Option<usize>,
    ) -> Result<Vec<JobResult>, MessageError> {
        let node = NodeBuilder::new()
            .config(config)
            .create::<ipc::Service>()
            .map_err(fail("node", "creating"))?;
        let accepted = msg::open_pubsub::<ipc::Service, JobResult>(&node, &msg::ACCEPTED_SPEC)?;
        let sub = accepted
            .subscriber_builder()
            .create()
            .map_err(fail(msg::ACCEPTED, "sub"))?;
        let event = msg::open_event(&node, msg::ACCEPTED)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(fail(msg::ACCEPTED, "listener"))?;
        msg::announce_consumer(&node)?;
        let decision = msg::open_pubsub::<ipc::Service, DecisionWire>(&node, &msg::DECISION_SPEC)?;
        let decision_pub = msg::blocking_publisher(&decision, msg::DECISION)?;
        let decision_notifier = msg::open_event(&node, msg::DECISION)?
            .notifier_builder()
            .create()
            .map_err(fail(msg::DECISION, "n"))?;
        let complete = msg::open_pubsub::<ipc::Service, Completion>(&node, &msg::COMPLETE_SPEC)?;
        let complete_pub = msg::blocking_publisher(&complete, msg::COMPLETE)?;
        let complete_notifier = msg::open_event(&node, msg::COMPLETE)?
            .notifier_builder()
            .create()
            .map_err(fail(msg::COMPLETE, "n"))?;
        let mut got = Vec::new();
        let mut decided = false;
        loop {
            listener
                .timed_wait(|_| {}, msg::IDLE_CHECK_INTERVAL)
                .map_err(fail(msg::ACCEPTED, "wait"))?;
            while let Some(sample) = sub.receive().map_err(fail(msg::ACCEPTED, "recv"))? {
                got.push(*sample);
            }
            if give_up_after.is_some_and(|n| got.len() >= n) {
                complete_pub
                    .send_copy(Completion {
                        ok: 0,
                        reserved: 0,
                        message: wire_text("giving up"),
                    })
                    .map_err(fail(msg::COMPLETE, "send"))?;
                complete_notifier
                    .notify()
                    .map_err(fail(msg::COMPLETE, "notify"))?;
                return Ok(got);
            }
            if !decided && got.len() >= first {
                decided = true;
                let empty = msg::CandidateWire {
                    name: Default::default(),
                    kpz_kn_per_m: 0.0,
                    cpz_kns_per_m: 0.0,
                    ksz_kn_per_m: 0.0,
                    csz_kns_per_m: 0.0,
                };
                decision_pub
                    .send_copy(DecisionWire {
                        len: 0,
                        reserved: 0,
                        candidates: [empty; msg::DECISION_CAPACITY],
                    })
                    .map_err(fail(msg::DECISION, "send"))?;
                decision_notifier
                    .notify()
                    .map_err(fail(msg::DECISION, "notify"))?;
            }
            if got.len() >= first + second {
                complete_pub
                    .send_copy(Completion {
                        ok: 1,
                        reserved: 0,
                        message: Default::default(),
                    })
                    .map_err(fail(msg::COMPLETE, "send"))?;
                complete_notifier
                    .notify()
                    .map_err(fail(msg::COMPLETE, "notify"))?;
                return Ok(got);
            }
        }
    }

    struct Run {
        planner: PlannerSummary,
        consumer: Vec<JobResult>,
        workers: Vec<railopt_simulator::node::WorkerSummary>,
    }

    fn run_study(plan: FixedPlan, workers: Vec<WorkerOptions>) -> Run {
        run_study_with(plan, workers, PlannerOptions::default())
    }

    fn run_study_with(
        plan: FixedPlan,
        workers: Vec<WorkerOptions>,
        options: PlannerOptions,
    ) -> Run {
        run_study_on(plan, workers, options, fake_exec)
    }

    fn run_study_on(
        plan: FixedPlan,
        workers: Vec<WorkerOptions>,
        options: PlannerOptions,
        exec: fn(&CaseWire) -> JobOutcome,
    ) -> Run {
        let id = domain();
        let config = msg::domain_config(&id).expect("domain");
        let (first, second) = (plan.first.len(), plan.second.len());
        let run = std::thread::scope(|scope| {
            let planner = scope.spawn(|| {
                run_planner::<ipc::Service>(
                    &config,
                    &plan,
                    &PlannerOptions {
                        consumers: 1,
                        ..options
                    },
                )
            });
            let consumer = scope.spawn(|| consumer(&config, first, second, None));
            let workers: Vec<_> = workers
                .into_iter()
                .map(|options| {
                    let config = &config;
                    scope.spawn(move || run_worker::<ipc::Service>(config, &options, exec))
                })
                .collect();
            Run {
                planner: planner.join().expect("planner thread").expect("planner"),
                consumer: consumer.join().expect("consumer thread").expect("consumer"),
                workers: workers
                    .into_iter()
                    .map(|w| w.join().expect("worker thread").expect("worker"))
                    .collect(),
            }
        });
        msg::sweep_study_files(&id).expect("sweep");
        assert_eq!(msg::cleanup::count_shm_files(&id).expect("count"), 0);
        run
    }

    /// Runs the study up to ten times; the first run that shows `wanted`.
    fn first_run_where(
        plan: &FixedPlan,
        workers: &[WorkerOptions],
        options: &PlannerOptions,
        wanted: impl Fn(&Run) -> bool,
    ) -> Option<Run> {
        (0..10)
            .map(|_| run_study_with(plan.clone(), workers.to_vec(), options.clone()))
            .find(|run| wanted(run))
    }

    #[test]
    fn every_job_runs_once_and_reaches_the_consumer_in_both_phases() {
        let plan = FixedPlan {
            first: jobs(0..30),
            second: jobs(30..40),
        };
        let run = run_study(
            plan.clone(),
            vec![WorkerOptions::default(), WorkerOptions::default()],
        );
        let ids: BTreeSet<u64> = run.consumer.iter().map(|r| r.job_id).collect();
        assert_eq!(run.consumer.len(), 40, "no duplicates reach the consumer");
        assert_eq!(ids, (0..40).collect());
        let ran: usize = run.workers.iter().map(|w| w.jobs.len()).sum();
        assert_eq!(ran, 40);
        assert!(run.workers.iter().all(|w| w.stop == WorkerStop::Shutdown));
        for job in plan.first.iter().chain(&plan.second) {
            let expected = fake_exec(&encode_case(&job.case)).expect("valid");
            assert_eq!(
                run.planner.results[&job.id].outputs.w.to_bits(),
                expected.w.to_bits()
            );
        }
    }

    #[test]
    fn a_job_abandoned_by_a_vanished_worker_is_requeued_and_counted_once() {
        let plan = FixedPlan {
            first: jobs(0..200),
            second: Vec::new(),
        };
        let quitter = WorkerOptions {
            abandon_after: Some(2),
            ..Default::default()
        };
        // The other worker may, on a busy machine, finish every job before
        // the quitter takes its third; only a run in which the quitter did
        // vanish holding a job tests the re-queue, so retry until one does.
        let run = first_run_where(
            &plan,
            &[quitter, WorkerOptions::default()],
            &PlannerOptions::default(),
            |run| run.workers[0].stop == WorkerStop::Abandoned,
        )
        .expect("in ten runs the quitter took a third job at least once");
        assert_eq!(run.workers[0].jobs.len(), 2);
        // It vanished with the job it took and perhaps the one it had asked
        // ahead for; each is re-queued once.
        assert!(
            (1..=msg::WORK_REQUESTS_AHEAD as u64).contains(&run.planner.requeued),
            "{} re-queued",
            run.planner.requeued
        );
        assert_eq!(run.planner.expired, 0);
        assert_eq!(run.consumer.len(), 200);
        let ids: BTreeSet<u64> = run.consumer.iter().map(|r| r.job_id).collect();
        assert_eq!(ids, (0..200).collect());
    }

    #[test]
    fn a_job_held_by_a_stuck_but_alive_worker_is_handed_out_again_and_counted_once() {
        let plan = FixedPlan {
            first: jobs(0..200),
            second: Vec::new(),
        };
        let stuck = WorkerOptions {
            stall: Some((0, std::time::Duration::from_millis(1000))),
            ..Default::default()
        };
        // On a busy machine the other worker may finish every job before
        // the stuck one takes its first; only a run in which it did take
        // one tests the lease, so retry until one does.
        let run = first_run_where(
            &plan,
            &[stuck, WorkerOptions::default()],
            &PlannerOptions {
                lease_timeout: std::time::Duration::from_millis(200),
                ..Default::default()
            },
            |run| run.planner.expired > 0,
        )
        .expect("in ten runs the stuck worker held a job past its lease at least once");
        // The stuck worker held its first job (and perhaps one asked ahead)
        // far beyond the lease; once marked stuck it got no new job, so it
        // ran only what it held, and only late.
        assert!(run.workers[0].jobs.len() <= msg::WORK_REQUESTS_AHEAD);
        assert_eq!(run.planner.requeued, run.planner.expired, "nobody died");
        // Its late results, if the planner was still there, were dropped.
        assert!(run.planner.duplicates <= run.planner.expired);
        assert_eq!(run.consumer.len(), 200, "no duplicates reach the consumer");
        let ids: BTreeSet<u64> = run.consumer.iter().map(|r| r.job_id).collect();
        assert_eq!(ids, (0..200).collect());
        for job in &plan.first {
            let expected = fake_exec(&encode_case(&job.case)).expect("valid");
            assert_eq!(
                run.planner.results[&job.id].outputs.w.to_bits(),
                expected.w.to_bits()
            );
        }
    }

    #[test]
    fn a_malformed_job_gets_an_error_result_and_the_worker_keeps_serving() {
        let mut first = jobs(0..6);
        first[2].case.suspension.kpz_kn_per_m = f64::NAN;
        let run = run_study(
            FixedPlan {
                first,
                second: Vec::new(),
            },
            vec![WorkerOptions::default()],
        );
        assert_eq!(run.workers[0].jobs.len(), 6);
        let bad = &run.planner.results[&2];
        assert_eq!(bad.status, status::INVALID_INPUT);
        assert!(text_of(&bad.message).contains("kpz"));
        assert!(
            run.planner
                .results
                .values()
                .filter(|r| r.job_id != 2)
                .all(|r| r.status == status::OK)
        );
    }

    #[test]
    fn a_peer_with_another_schema_version_fails_to_connect_and_says_so() {
        use iceoryx2::prelude::ZeroCopySend;
        // Same size and alignment as v1: only the versioned name differs,
        // which is exactly the case the name must catch.
        #[derive(Debug, Clone, Copy, ZeroCopySend)]
        #[repr(C)]
        #[type_name("railopt/JobResult/v2")]
        struct JobResultV2 {
            payload: [u128; core::mem::size_of::<JobResult>() / 16],
        }
        assert_eq!(
            core::mem::size_of::<JobResultV2>(),
            core::mem::size_of::<JobResult>()
        );
        assert_eq!(
            core::mem::align_of::<JobResultV2>(),
            core::mem::align_of::<JobResult>()
        );
        let id = domain();
        let config = msg::domain_config(&id).expect("domain");
        {
            let node = NodeBuilder::new()
                .config(&config)
                .create::<ipc::Service>()
                .expect("node");
            let _v1 = msg::open_pubsub::<ipc::Service, JobResult>(&node, &msg::RESULTS_SPEC)
                .expect("v1 opens");
            let v2 = msg::open_pubsub::<ipc::Service, JobResultV2>(&node, &msg::RESULTS_SPEC);
            let Err(error) = v2 else {
                panic!("a v2 peer must not connect to a v1 service");
            };
            assert!(matches!(
                error,
                MessageError::SchemaMismatch {
                    service: msg::RESULTS,
                    ..
                }
            ));
            assert!(
                error.to_string().contains("incompatible message schema"),
                "{error}"
            );
        }
        msg::sweep_study_files(&id).expect("sweep");
    }

    /// [`fake_exec`], slower for some jobs than for others, so that with
    /// several workers results arrive out of id order.
    fn uneven_exec(case: &CaseWire) -> JobOutcome {
        let id = (case.kpz_kn_per_m - 900.0) as u64;
        std::thread::sleep(Duration::from_millis([4, 0, 1][id as usize % 3]));
        fake_exec(case)
    }

    fn journal_ids(bytes: &[u8]) -> Vec<u64> {
        String::from_utf8_lossy(bytes)
            .lines()
            .map(|line| {
                serde_json::from_str::<JournalRecord>(line)
                    .expect("a whole journal line")
                    .job_id
            })
            .collect()
    }

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("railopt-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        dir
    }

    #[test]
    fn the_journal_has_the_same_bytes_for_one_or_three_workers_whatever_the_arrival_order() {
        let plan = FixedPlan {
            first: jobs(0..24),
            second: jobs(24..30),
        };
        let dir = scratch_dir("journal-order");
        let journal_of = |workers: usize, attempt: usize| {
            let path = dir.join(format!("runs-{workers}-{attempt}.jsonl"));
            let run = run_study_on(
                plan.clone(),
                vec![WorkerOptions::default(); workers],
                PlannerOptions {
                    journal: Some(path.clone()),
                    ..PlannerOptions::default()
                },
                uneven_exec,
            );
            let arrival: Vec<u64> = run.consumer.iter().map(|r| r.job_id).collect();
            (std::fs::read(&path).expect("the journal"), arrival)
        };
        let (one, _) = journal_of(1, 0);
        assert_eq!(journal_ids(&one), (0..30).collect::<Vec<_>>());
        // Only a run whose results did arrive out of order tests the
        // ordering; on a busy machine three workers may still take turns.
        let (three, arrival) = (0..10)
            .map(|attempt| journal_of(3, attempt))
            .find(|(_, arrival)| arrival.windows(2).any(|w| w[1] < w[0]))
            .expect("in ten runs results arrived out of order at least once");
        assert_eq!(arrival.len(), 30);
        assert!(three == one, "journal bytes differ between 1 and 3 workers");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_planner_stopped_by_a_failed_study_journals_every_result_it_accepted() {
        let plan = FixedPlan {
            first: jobs(0..12),
            second: Vec::new(),
        };
        let dir = scratch_dir("journal-flush");
        let path = dir.join("runs.jsonl");
        let id = domain();
        let config = msg::domain_config(&id).expect("domain");
        // Job 0 does not finish before the planner is gone, so no accepted
        // result can become due in id order: only the final flush writes them.
        let release = AtomicBool::new(false);
        let exec = |case: &CaseWire| {
            if case.kpz_kn_per_m == 900.0 {
                while !release.load(Ordering::Acquire) {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            fake_exec(case)
        };
        let (planner, received) = std::thread::scope(|scope| {
            let planner = scope.spawn(|| {
                run_planner::<ipc::Service>(
                    &config,
                    &plan,
                    &PlannerOptions {
                        consumers: 1,
                        journal: Some(path.clone()),
                        ..PlannerOptions::default()
                    },
                )
            });
            let consumer = scope.spawn(|| consumer(&config, 12, 0, Some(5)));
            let workers: Vec<_> = (0..2)
                .map(|_| {
                    scope.spawn(|| {
                        run_worker::<ipc::Service>(&config, &WorkerOptions::default(), exec)
                    })
                })
                .collect();
            let planner = planner.join().expect("planner thread");
            release.store(true, Ordering::Release);
            for worker in workers {
                let outcome = worker.join().expect("worker thread");
                assert!(
                    matches!(outcome, Ok(_) | Err(WorkerError::StudyFailed(_))),
                    "{outcome:?}"
                );
            }
            let received = consumer.join().expect("consumer thread").expect("consumer");
            (planner, received)
        });
        msg::sweep_study_files(&id).expect("sweep");
        assert!(
            matches!(&planner, Err(PlannerError::StudyFailed(m)) if m == "giving up"),
            "{planner:?}"
        );
        let text = std::fs::read(&path).expect("the journal");
        let lines = journal_ids(&text);
        assert!(!lines.contains(&0), "job 0 never finished");
        assert!(
            lines.windows(2).all(|w| w[0] < w[1]),
            "in id order: {lines:?}"
        );
        let published: BTreeSet<u64> = received.iter().map(|r| r.job_id).collect();
        assert!(published.len() >= 5);
        assert!(
            published.iter().all(|id| lines.contains(id)),
            "published {published:?}, journaled {lines:?}"
        );
        for line in String::from_utf8_lossy(&text).lines() {
            let record: JournalRecord = serde_json::from_str(line).expect("a journal line");
            let expected = fake_exec(&encode_case(&record.inputs)).expect("valid");
            assert_eq!(record.to_result().outputs.w.to_bits(), expected.w.to_bits());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
