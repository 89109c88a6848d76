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

use std::cell::Cell;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::{Ordering, fence};
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{CallbackProgression, EventId, PortFactory, SynchronousMultiplexing};
use iceoryx2::service::Service;
use iceoryx2::service::port_factory::server::ServerCreateError;
use railopt_messages::convert::case::encode_simulator;
use railopt_messages::convert::fit::encode_task;
use railopt_messages::{
    self as msg, Completion, DecisionWire, JobResult, MessageError, StudyStatus, event_id, fail,
};
use railopt_simulator::SimulationCase;

pub mod cli;
#[cfg(feature = "cluster")]
pub mod cluster;
pub mod config_file;
mod dispatch;
mod journal;

use dispatch::{Planner, Verdict};
use journal::Journal;
pub use journal::{JournalRecord, JournalReplay, read_journal};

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

/// The jobs of a phase: some listed, and perhaps a stretch made one at a
/// time as workers ask (a Monte Carlo stage of 100,000 runs is then never
/// held whole).
#[derive(Default)]
pub struct PhaseJobs<'a> {
    /// Jobs made up front.
    pub listed: Vec<PlannedJob>,
    /// Jobs made on demand; their ids follow the listed ones'.
    pub generated: Option<GeneratedJobs<'a>>,
}

impl From<Vec<PlannedJob>> for PhaseJobs<'_> {
    fn from(listed: Vec<PlannedJob>) -> Self {
        Self {
            listed,
            generated: None,
        }
    }
}

/// A stretch of jobs made on demand, in id order.
pub struct GeneratedJobs<'a> {
    /// Their ids.
    pub ids: std::ops::Range<u64>,
    /// Their [`study_stage`](msg::study_stage) code, for progress.
    pub stage_code: u32,
    /// Job `id`, made now: the same job whenever it is asked for.
    pub make: Box<dyn Fn(u64) -> Option<PlannedJob> + 'a>,
}

/// What the dispatcher needs from a study plan.
pub trait JobPlan {
    /// Jobs that do not depend on the decision.
    fn phase_one(&self) -> Vec<PlannedJob>;
    /// Jobs that validate a decision.
    fn phase_two(&self, decision: &DecisionWire) -> Result<PhaseJobs<'_>, String>;
    /// The surrogate fitter's task, published once for the fitter; `None`
    /// when the plan has no fitter.
    fn fit_task(&self) -> Option<railopt_surrogate::FitTask> {
        None
    }
    /// The model that runs the jobs, published once for the workers.
    fn simulator(&self) -> railopt_simulator::Simulator {
        railopt_simulator::Simulator::Builtin
    }
    /// Phase two's size as known before the decision (the progress shows
    /// it from the start; the decision corrects it).
    fn planned_phase_two_jobs(&self) -> usize {
        0
    }
    /// The [`study_stage`](msg::study_stage) code of a job, for progress.
    fn stage_code(&self, _job: &PlannedJob) -> u32 {
        msg::study_stage::JOBS
    }
    /// What a result must carry to count, and how often a job may come
    /// back without it; `None` takes results as they come (a host's relay
    /// forwards them, and its study judges).
    fn result_rule(&self) -> Option<ResultRule> {
        None
    }
}

/// What makes a result complete: a finite W and every output in
/// `outputs`, finite. A result from the lease holder that lacks one is a
/// failed attempt of its job: the job runs again, up to `attempts` times in
/// all, and then the study stops with the missing output named.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultRule {
    /// Outputs beside W that every result must report (the limits' outputs).
    pub outputs: Vec<String>,
    /// Attempts a job gets (at least 1).
    pub attempts: u32,
}

impl ResultRule {
    /// What `outputs` lacks, in words; `None` when it is complete.
    pub fn lacking(&self, outputs: &railopt_simulator::ModelOutputs) -> Option<String> {
        if !outputs.w.is_finite() {
            return Some(format!("its W is {}", outputs.w));
        }
        self.outputs
            .iter()
            .find_map(|name| match outputs.get(name) {
                None => Some(format!(
                    "it lacks the output `{name}`, which the study's [constraints] limit"
                )),
                Some(value) if !value.is_finite() => {
                    Some(format!("its output `{name}` is {value}"))
                }
                Some(_) => None,
            })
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
    /// Keep every accepted result for [`PlannerSummary::results`] (tests
    /// and relays compare them). A study's planner does not: the journal
    /// and the consumers have them, and a long study would keep them all.
    pub keep_results: bool,
    /// Where hosts of a cluster join the study; `None` serves local
    /// workers only.
    #[cfg(feature = "cluster")]
    pub listen: Option<cluster::Listen>,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            journal: None,
            resume: false,
            consumers: 0,
            lease_timeout: msg::LEASE_TIMEOUT,
            keep_results: true,
            #[cfg(feature = "cluster")]
            listen: None,
        }
    }
}

/// What the planner did.
#[derive(Debug, Clone, Default)]
pub struct PlannerSummary {
    /// Every accepted result, by job id, when
    /// [`PlannerOptions::keep_results`] asked for them.
    pub results: BTreeMap<u64, JobResult>,
    /// Results accepted from workers (not replayed from the journal).
    pub accepted: u64,
    /// The accepted runs' time as their workers measured it (ns).
    pub simulation_ns: u64,
    /// Jobs re-queued after their worker died or their lease expired.
    pub requeued: u64,
    /// Of those, jobs re-queued because their lease expired (the worker
    /// was alive but silent).
    pub expired: u64,
    /// Duplicate results dropped.
    pub duplicates: u64,
    /// Results dropped because their sender did not hold the job's lease.
    pub not_leased: u64,
    /// Results of the lease holder that lacked an output the study needs,
    /// each a failed attempt whose job ran again.
    pub incomplete: u64,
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
    /// The network side of a cluster failed.
    #[error("{what}: {detail}")]
    Cluster {
        /// What was being done.
        what: &'static str,
        /// What went wrong.
        detail: String,
    },
    /// A study refused this host, or stopped answering it.
    #[error("{0}")]
    Refused(String),
}

/// The network side of a planner loop: the hosts of a cluster (on the
/// study's planner) or the study upstream (on a host's relay). Called from
/// the loop; never blocks.
trait Link {
    /// Results that arrived from the network since the last call; the
    /// loop accepts them like a local worker's.
    fn take_results(&mut self) -> Vec<JobResult>;
    /// Acts on what arrived: answers pulls, queues jobs, ends the study.
    fn serve<R>(&mut self, planner: &mut Planner<'_, R>, now: Instant) -> Result<(), PlannerError>;
    /// The loop's planner judged `result` (a relay hands it upstream).
    fn on_verdict(&mut self, _result: &JobResult, _verdict: &Verdict) {}
    /// Remote node ids whose leases hold.
    fn alive(&self) -> Vec<u128> {
        Vec::new()
    }
    /// Remote peers that have yet to learn that the study is over.
    fn lingering(&self) -> usize {
        0
    }
}

/// A planner of local workers only.
struct NoLink;

impl Link for NoLink {
    fn take_results(&mut self) -> Vec<JobResult> {
        Vec::new()
    }
    fn serve<R>(&mut self, _: &mut Planner<'_, R>, _: Instant) -> Result<(), PlannerError> {
        Ok(())
    }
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
    #[cfg(feature = "cluster")]
    if let Some(listen) = &options.listen {
        let mut gateway = cluster::Gateway::listen::<S>(listen, &plan.simulator(), config)?;
        return run_linked::<S, _>(config, plan, options, &mut gateway);
    }
    run_linked::<S, _>(config, plan, options, &mut NoLink)
}

/// [`run_planner`] with the network side `link`.
fn run_linked<S: Service, L: Link>(
    config: &Config,
    plan: &dyn JobPlan,
    options: &PlannerOptions,
    link: &mut L,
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

    let results = msg::open_pubsub(&node, &msg::RESULTS_TOPIC)?;
    let results_sub = results
        .subscriber_builder()
        .buffer_size(msg::RESULT_BUFFER)
        .create()
        .map_err(fail(msg::RESULTS, "creating a subscriber"))?;

    let accepted = msg::open_pubsub(&node, &msg::ACCEPTED_TOPIC)?;
    let accepted_pub = msg::blocking_publisher(&accepted, msg::ACCEPTED)?;
    let accepted_notifier = msg::notifier(&node, msg::ACCEPTED)?;

    let msg::Inbox {
        subscriber: decision_sub,
        listener: decision_listener,
    } = msg::inbox(&node, &msg::DECISION_TOPIC)?;
    let msg::Inbox {
        subscriber: complete_sub,
        listener: complete_listener,
    } = msg::inbox(&node, &msg::COMPLETE_TOPIC)?;

    let status_service = msg::open_pubsub(&node, &msg::STATUS_TOPIC)?;
    let status_pub = status_service
        .publisher_builder()
        .create()
        .map_err(fail(msg::STATUS, "creating a publisher"))?;
    let status_notifier = msg::notifier(&node, msg::STATUS)?;

    // The fitter's task, once, with history: a fitter started before or
    // after this planner receives it from the service.
    let fit_task_service = msg::open_pubsub(&node, &msg::FIT_TASK_TOPIC)?;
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

    // The study's simulator, once, with history: a worker that joins at
    // any time learns from it which model runs the jobs.
    let simulator_service = msg::open_pubsub(&node, &msg::SIMULATOR_TOPIC)?;
    let simulator_pub = msg::blocking_publisher(&simulator_service, msg::SIMULATOR)?;
    let simulator_wire = encode_simulator(&plan.simulator())
        .map_err(|e| PlannerError::StudyFailed(e.to_string()))?;
    simulator_pub
        .send_copy(simulator_wire)
        .map_err(fail(msg::SIMULATOR, "publishing"))?;
    msg::notifier(&node, msg::SIMULATOR)?
        .notify_with_custom_event_id(EventId::new(event_id::SENT))
        .map_err(fail(msg::SIMULATOR, "notifying"))?;

    // Journal and resume.
    let replay = match (&options.journal, options.resume) {
        (Some(path), true) => JournalReplay::open(path)?,
        _ => JournalReplay::default(),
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

    // A completion read early, while a result was published (see below).
    let early_completion: Cell<Option<Completion>> = Cell::new(None);
    // `ended`: the study is over, so consumers may have left already.
    let publish_accepted = |result: &JobResult, ended: bool| -> Result<(), PlannerError> {
        let receivers = accepted_pub
            .send_copy(*result)
            .map_err(fail(msg::ACCEPTED, "publishing"))?;
        if receivers >= options.consumers || ended || early_completion.get().is_some() {
            return Ok(());
        }
        // The analyzer that ends a study sends its completion and leaves;
        // a result published in between finds it gone. Its completion,
        // still queued (a left publisher's samples stay receivable), says
        // how the study ended: it wins over "a consumer is gone".
        if let Some(sample) = complete_sub
            .receive()
            .map_err(fail(msg::COMPLETE, "receiving"))?
        {
            early_completion.set(Some(*sample));
            return Ok(());
        }
        Err(PlannerError::StudyFailed(format!(
            "job {}'s result reached {receivers} of {} consumers (fitter, analyzer): one of them is gone",
            result.job_id, options.consumers
        )))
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
    // One accept path for every result, a local worker's or a host's.
    let mut accept = |planner: &mut Planner<'_, _>,
                      link: &mut L,
                      result: JobResult|
     -> Result<(), PlannerError> {
        let verdict = planner.on_result(result, Instant::now());
        match &verdict {
            Verdict::Accepted { journal } => {
                write_journal(journal)?;
                publish_accepted(&result, planner.has_ended())?;
            }
            Verdict::Failed => publish_status(&planner.status())?,
            Verdict::NotLeased => railopt_messages::log_line!(
                "railopt-planner: dropped a result for job {} from {:032x} (the sending worker or host), which does not hold its lease",
                result.job_id,
                result.worker_node_id
            ),
            Verdict::Incomplete { reason } => railopt_messages::log_line!(
                "railopt-planner: the result for job {} from {:032x} counts as a failed attempt ({reason}); the job runs again",
                result.job_id,
                result.worker_node_id
            ),
            Verdict::Duplicate | Verdict::Foreign => {}
        }
        link.on_verdict(&result, &verdict);
        Ok(())
    };
    let mut listener_keys: HashMap<u128, ListenerKey> = HashMap::new();

    if let Some(status) = planner.stage_change() {
        publish_status(&status)?;
    }
    let mut last_scan = Instant::now();
    let outcome = msg::run_node_loop(
        &[&work_listener, &decision_listener, &complete_listener],
        msg::LEASE_SCAN_INTERVAL,
        || -> Result<ControlFlow<()>, PlannerError> {
            // History reaches a subscriber that connected after the sample
            // was sent only when its publisher updates its connections.
            fit_task_pub
                .update_connections()
                .map_err(fail(msg::FIT_TASK, "connecting"))?;
            simulator_pub
                .update_connections()
                .map_err(fail(msg::SIMULATOR, "connecting"))?;
            let subscribers = accepted.dynamic_config().number_of_subscribers();
            for id in planner.on_consumers(subscribers, Instant::now()) {
                let result = planner.replayed_result(id)?;
                publish_accepted(&result, planner.has_ended())?;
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
                    accept(&mut planner, link, result)?;
                }
            }
            // Hosts get jobs only once the consumers listen, so a result
            // from the network before then is a stranger's.
            for result in link.take_results() {
                if planner.accepts_results() {
                    accept(&mut planner, link, result)?;
                } else {
                    railopt_messages::log_line!(
                        "railopt-planner: dropped job {}'s result from the network: no job is out yet",
                        result.job_id
                    );
                }
            }
            link.serve(&mut planner, Instant::now())?;

            while let Some(sample) = decision_sub
                .receive()
                .map_err(fail(msg::DECISION, "receiving"))?
            {
                for id in planner.on_decision(&sample, Instant::now())? {
                    let result = planner.replayed_result(id)?;
                    publish_accepted(&result, planner.has_ended())?;
                }
            }

            if let Some(completion) = early_completion.take()
                && let Some(status) = planner.on_completion(&completion, Instant::now())
            {
                publish_status(&status)?;
            }
            while let Some(sample) = complete_sub
                .receive()
                .map_err(fail(msg::COMPLETE, "receiving"))?
            {
                if let Some(status) = planner.on_completion(&sample, Instant::now()) {
                    publish_status(&status)?;
                }
            }

            if let Some(status) = planner.stage_change() {
                publish_status(&status)?;
            }

            // Wake-ups come far more often than the scan is worth.
            if last_scan.elapsed() >= msg::LEASE_SCAN_INTERVAL {
                last_scan = Instant::now();
                let census = msg::cleanup_dead_nodes::<S>(config)?;
                let mut alive: HashSet<u128> = census.alive.into_iter().collect();
                alive.extend(link.alive());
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
                // Dropping the request closes it. A worker that sees it
                // closed must see the reply too, or it drops the request
                // with the job inside: the reply is ordered before.
                fence(Ordering::Release);
                drop(waiting);
            }
            if planner.consumers_due(Instant::now()) {
                accepted_notifier
                    .notify_with_custom_event_id(EventId::new(event_id::SENT))
                    .map_err(fail(msg::ACCEPTED, "notifying"))?;
            }

            let clients = work.dynamic_config().number_of_clients() + link.lingering();
            match planner.end(clients, Instant::now()) {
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

fn planned(job: railopt_study::study::Job) -> PlannedJob {
    PlannedJob {
        id: job.id,
        stage: serde_json::to_value(job.stage).unwrap_or(serde_json::Value::Null),
        case: job.case,
    }
}

impl JobPlan for railopt_study::study::StudyPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        railopt_study::study::StudyPlan::phase_one(self)
            .into_iter()
            .map(planned)
            .collect()
    }
    fn fit_task(&self) -> Option<railopt_surrogate::FitTask> {
        Some(railopt_study::study::StudyPlan::fit_task(self))
    }
    fn simulator(&self) -> railopt_simulator::Simulator {
        self.simulator.clone()
    }
    fn phase_two(&self, decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
        let decision = railopt_messages::convert::decision::decode_decision(decision)
            .map_err(|e| e.to_string())?;
        let two = railopt_study::study::StudyPlan::phase_two(self, &decision)
            .map_err(|e| e.to_string())?;
        let montecarlo = two.montecarlo;
        let ids = montecarlo.ids();
        let stage_code = montecarlo
            .stage(ids.start)
            .map_or(msg::study_stage::JOBS, |stage| {
                railopt_messages::convert::decision::stage_code(&stage)
            });
        Ok(PhaseJobs {
            listed: two.validation.into_iter().map(planned).collect(),
            generated: (!ids.is_empty()).then(|| GeneratedJobs {
                ids,
                stage_code,
                make: Box::new(move |id| montecarlo.job(self, id).map(planned)),
            }),
        })
    }
    fn planned_phase_two_jobs(&self) -> usize {
        railopt_study::study::StudyPlan::planned_phase_two_jobs(self)
    }
    fn result_rule(&self) -> Option<ResultRule> {
        Some(ResultRule {
            outputs: self.constraints().outputs(),
            attempts: self.config.simulator.retries.saturating_add(1),
        })
    }
    fn stage_code(&self, job: &PlannedJob) -> u32 {
        // The stage was serialised from a `Stage` by `planned`.
        serde_json::from_value::<railopt_study::study::Stage>(job.stage.clone())
            .map(|stage| railopt_messages::convert::decision::stage_code(&stage))
            .unwrap_or(msg::study_stage::JOBS)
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

impl PlannedJob {
    /// Jobs `range` of a stand-in plan for tests and benchmarks of the
    /// machinery: default cases that differ in Kpz (900 + id kN/m).
    pub fn stand_ins(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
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
}

impl JobPlan for FixedPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        self.first.clone()
    }
    fn phase_two(&self, _decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
        Ok(self.second.clone().into())
    }
    fn planned_phase_two_jobs(&self) -> usize {
        self.second.len()
    }
}
