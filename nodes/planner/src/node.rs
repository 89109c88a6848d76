//! The planner node: conductor of a study and the only work server.
//!
//! * Work dispatch (pull model): idle workers' "ready" requests wait in a
//!   queue; each is answered with exactly one job, lowest pending id first.
//!   Each job handed out gets a lease (job → worker node id).
//! * Liveness: every [`LEASE_SCAN_INTERVAL`](railopt_messages::LEASE_SCAN_INTERVAL)
//!   the planner lists the domain's nodes, cleans up the dead ones, and
//!   re-queues every job leased to a node that is no longer alive
//!   (at-least-once delivery; results are de-duplicated by job id).
//! * Results: each accepted result is appended to the journal
//!   (`runs.jsonl`, flushed per line) and re-published on `accepted`
//!   (single publisher, nothing dropped) for the fitter and analyzer.
//! * Phases: phase one runs the jobs that do not depend on the
//!   robust-design decision; the analyzer's decision adds phase two; the
//!   analyzer's completion ends the study, after which every request is
//!   answered with "shutdown".
//! * Resume: journaled jobs are not run again; they are replayed on
//!   `accepted` as soon as their phase is planned.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet, VecDeque};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Instant;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::prelude::{
    CallbackProgression, EventId, PortFactory, SynchronousMultiplexing, WaitSetBuilder,
};
use iceoryx2::service::Service;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::waitset::WaitSetRunResult;
use railopt_fitter::wire::encode_task;
use railopt_messages::{
    self as msg, CaseWire, Completion, DecisionWire, FitTaskWire, JobResult, MessageError,
    StudyStatus, WorkReply, WorkRequest, event_id, fail, reply_kind, status, study_state, text_of,
    wire_text,
};
use railopt_simulator::RunFigures;
use railopt_simulator::SimulationCase;
use railopt_simulator::wire::encode_case;
use serde::{Deserialize, Serialize};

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

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JournalRecord {
    /// Job id.
    pub job_id: u64,
    /// Stage, as the plan names it.
    pub stage: serde_json::Value,
    /// Track seed (also inside `inputs`; repeated for readers of the file).
    pub seed: u64,
    /// The complete simulation inputs.
    pub inputs: SimulationCase,
    /// `ok`, `invalid-input` or `failed`.
    pub status: String,
    /// Error message (empty when ok).
    #[serde(default)]
    pub message: String,
    /// Outputs (`None` unless ok).
    pub outputs: Option<RunFigures>,
}

fn status_name(code: u32) -> &'static str {
    match code {
        status::OK => "ok",
        status::INVALID_INPUT => "invalid-input",
        _ => "failed",
    }
}

fn status_code(name: &str) -> u32 {
    match name {
        "ok" => status::OK,
        "invalid-input" => status::INVALID_INPUT,
        _ => status::FAILED,
    }
}

impl JournalRecord {
    /// The journal line of an accepted result.
    pub fn new(job: &PlannedJob, result: &JobResult) -> Self {
        Self {
            job_id: job.id,
            stage: job.stage.clone(),
            seed: job.case.settings.track.seed,
            inputs: job.case.clone(),
            status: status_name(result.status).into(),
            message: text_of(&result.message),
            outputs: (result.status == status::OK).then(|| result.outputs.into()),
        }
    }

    /// The result this record stands for (worker and timing are not kept).
    pub fn to_result(&self) -> JobResult {
        JobResult {
            worker_node_id: 0,
            job_id: self.job_id,
            elapsed_ns: 0,
            status: status_code(&self.status),
            reserved: 0,
            outputs: self.outputs.map(Into::into).unwrap_or_default(),
            message: wire_text(&self.message),
        }
    }
}

/// Reads a journal; a torn last line (the planner died mid-write) is
/// ignored, any other bad line is an error.
pub fn read_journal(path: &std::path::Path) -> Result<BTreeMap<u64, JournalRecord>, PlannerError> {
    let journal_err = |reason: String| PlannerError::Journal {
        path: path.display().to_string(),
        reason,
    };
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(journal_err(e.to_string())),
    };
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|e| journal_err(e.to_string()))?;
    let mut records = BTreeMap::new();
    let count = lines.len();
    for (index, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<JournalRecord>(line) {
            Ok(record) => {
                records.insert(record.job_id, record);
            }
            Err(_) if index + 1 == count => {}
            Err(e) => return Err(journal_err(format!("line {}: {e}", index + 1))),
        }
    }
    Ok(records)
}

struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    fn open(path: &std::path::Path, resume: bool) -> Result<Self, PlannerError> {
        let mut options = std::fs::OpenOptions::new();
        options.create(true);
        if resume {
            options.append(true);
        } else {
            options.write(true).truncate(true);
        }
        let file = options.open(path).map_err(|e| PlannerError::Journal {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            path: path.to_owned(),
            file,
        })
    }

    fn append(&mut self, record: &JournalRecord) -> Result<(), PlannerError> {
        let err = |reason: String| PlannerError::Journal {
            path: self.path.display().to_string(),
            reason,
        };
        let mut line = serde_json::to_string(record).map_err(|e| err(e.to_string()))?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|e| err(e.to_string()))
    }
}

type Request<S> = ActiveRequest<S, WorkRequest, (), WorkReply, ()>;

struct Waiting<S: Service> {
    request: Request<S>,
    worker: WorkRequest,
}

/// A job handed out: to which worker node, since when.
struct Lease {
    node: u128,
    since: Instant,
}

/// Dispatcher state: which jobs exist, which are pending, leased, done.
#[derive(Default)]
struct Book {
    jobs: BTreeMap<u64, PlannedJob>,
    wires: BTreeMap<u64, CaseWire>,
    pending: BTreeSet<u64>,
    leases: HashMap<u64, Lease>,
    /// How many leases each worker node holds.
    held: HashMap<u128, usize>,
    /// Workers whose lease expired: served again once they deliver.
    stuck: HashSet<u128>,
    done: BTreeMap<u64, JobResult>,
    /// The longest a finished job took, as its worker measured it.
    slowest_job: std::time::Duration,
}

impl Book {
    /// Jobs whose lease no longer holds: `(lost, expired)`, leased to a
    /// node that is gone, or held longer than the stuck limit, which is
    /// `timeout` or, for slow studies, a multiple of the slowest job.
    fn void_leases(
        &self,
        alive: &HashSet<u128>,
        now: Instant,
        timeout: std::time::Duration,
    ) -> (Vec<u64>, Vec<u64>) {
        let limit = timeout.max(self.slowest_job * msg::LEASE_TIMEOUT_PER_SLOWEST_JOB);
        let mut lost = Vec::new();
        let mut expired = Vec::new();
        for (job, lease) in &self.leases {
            if !alive.contains(&lease.node) {
                lost.push(*job);
            } else if now.duration_since(lease.since) > limit {
                expired.push(*job);
            }
        }
        // Lowest id first, whatever the hash order.
        lost.sort_unstable();
        expired.sort_unstable();
        (lost, expired)
    }

    fn lease(&mut self, job: u64, node: u128, now: Instant) {
        self.leases.insert(job, Lease { node, since: now });
        *self.held.entry(node).or_default() += 1;
    }

    fn release(&mut self, job: u64) {
        let Some(lease) = self.leases.remove(&job) else {
            return;
        };
        if let Some(count) = self.held.get_mut(&lease.node) {
            *count -= 1;
            if *count == 0 {
                self.held.remove(&lease.node);
            }
        }
    }

    fn held_by(&self, node: u128) -> usize {
        self.held.get(&node).copied().unwrap_or(0)
    }

    fn add(&mut self, jobs: Vec<PlannedJob>) {
        for job in jobs {
            self.wires.insert(job.id, encode_case(&job.case));
            if !self.done.contains_key(&job.id) {
                self.pending.insert(job.id);
            }
            self.jobs.insert(job.id, job);
        }
    }
}

/// Accepted results the consumers have not been woken for yet.
///
/// A wake-up per result would cost a context switch per job in every
/// consumer; they only need complete sets, so they are woken per batch
/// ([`ACCEPTED_WAKE_BATCH`](msg::ACCEPTED_WAKE_BATCH)), after a short delay
/// ([`ACCEPTED_WAKE_DELAY`](msg::ACCEPTED_WAKE_DELAY)), or at once when no
/// job is outstanding (a set may just have become complete).
#[derive(Debug, Clone, Copy, Default)]
struct WakeBatch {
    count: usize,
    oldest: Option<Instant>,
}

impl WakeBatch {
    fn note(&mut self, now: Instant) {
        self.count += 1;
        self.oldest.get_or_insert(now);
    }

    fn due(&self, nothing_outstanding: bool, now: Instant) -> bool {
        self.count > 0
            && (nothing_outstanding
                || self.count >= msg::ACCEPTED_WAKE_BATCH
                || self
                    .oldest
                    .is_some_and(|t| now.duration_since(t) >= msg::ACCEPTED_WAKE_DELAY))
    }
}

/// Runs the planner in the domain of `config` until the analyzer reports
/// completion (Ok), the study fails, or a signal arrives.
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

    let waitset = WaitSetBuilder::new()
        .create::<S>()
        .map_err(fail("waitset", "creating"))?;
    let attach = |l| {
        waitset
            .attach_notification(l)
            .map_err(fail("waitset", "attaching"))
    };
    let _g1 = attach(&work_listener)?;
    let _g3 = attach(&decision_listener)?;
    let _g4 = attach(&complete_listener)?;
    let _tick = waitset
        .attach_interval(msg::LEASE_SCAN_INTERVAL)
        .map_err(fail("waitset", "attaching"))?;

    // Journal and resume.
    let replay = match (&options.journal, options.resume) {
        (Some(path), true) => read_journal(path)?,
        _ => BTreeMap::new(),
    };
    let mut journal = match &options.journal {
        Some(path) => Some(Journal::open(path, options.resume)?),
        None => None,
    };

    let mut book = Book::default();
    let mut summary = PlannerSummary::default();
    let mut status_now = StudyStatus::default();
    let mut idle: VecDeque<Waiting<S>> = VecDeque::new();
    let mut listener_keys: HashMap<u128, ListenerKey> = HashMap::new();
    let mut workers_seen: HashSet<u128> = HashSet::new();
    let mut phase_two_planned = false;
    let mut finished: Option<Result<(), String>> = None;
    let mut finished_at: Option<Instant> = None;
    let mut consumers_ready = options.consumers == 0;
    let mut wake_batch = WakeBatch::default();
    // Replayed results wait until the consumers are connected.
    let mut to_replay: Vec<JobResult> = Vec::new();

    let queue_jobs = |book: &mut Book,
                      jobs: Vec<PlannedJob>,
                      to_replay: &mut Vec<JobResult>|
     -> Result<(), PlannerError> {
        for job in &jobs {
            if let Some(record) = replay.get(&job.id) {
                if record.inputs != job.case {
                    return Err(PlannerError::Journal {
                        path: options
                            .journal
                            .as_ref()
                            .map(|p| p.display().to_string())
                            .unwrap_or_default(),
                        reason: format!(
                            "job {} in the journal has other inputs than the study config plans; \
                             resume only with the config that started the study",
                            job.id
                        ),
                    });
                }
                let result = record.to_result();
                book.done.insert(job.id, result);
                to_replay.push(result);
            }
        }
        book.add(jobs);
        Ok(())
    };
    queue_jobs(&mut book, plan.phase_one(), &mut to_replay)?;
    summary.replayed = to_replay.len() as u64;
    status_now.replayed = summary.replayed;

    let publish_accepted = |result: &JobResult,
                            batch: &mut WakeBatch|
     -> Result<(), PlannerError> {
        let receivers = accepted_pub
            .send_copy(*result)
            .map_err(fail(msg::ACCEPTED, "publishing"))?;
        if receivers < options.consumers {
            return Err(PlannerError::StudyFailed(format!(
                "job {}'s result reached {receivers} of {} consumers (fitter, analyzer): one of them is gone",
                result.job_id, options.consumers
            )));
        }
        batch.note(Instant::now());
        Ok(())
    };
    let wake_consumers = |batch: &mut WakeBatch, book: &Book| -> Result<(), PlannerError> {
        if batch.due(book.leases.is_empty(), Instant::now()) {
            accepted_notifier
                .notify_with_custom_event_id(EventId::new(event_id::SENT))
                .map_err(fail(msg::ACCEPTED, "notifying"))?;
            *batch = WakeBatch::default();
        }
        Ok(())
    };
    let publish_status = |s: &StudyStatus| -> Result<(), PlannerError> {
        status_pub
            .send_copy(*s)
            .map_err(fail(msg::STATUS, "publishing"))?;
        status_notifier
            .notify_with_custom_event_id(EventId::new(event_id::SENT))
            .map_err(fail(msg::STATUS, "notifying"))?;
        Ok(())
    };
    let wake_worker = |keys: &mut HashMap<u128, ListenerKey>,
                       n: &Notifier<S>,
                       listener_id: u128| {
        let id = EventId::new(event_id::REPLY);
        if let Some(key) = keys.get(&listener_id)
            && n.notify_single_listener_with_custom_event_id(key, id)
                .is_ok()
        {
            return;
        }
        // Key unknown or stale: look it up. A worker not found here still
        // picks its reply up at its next idle tick.
        n.for_each_listener(|monofier, details| {
            if details.listener_id.value() == listener_id {
                keys.insert(listener_id, monofier.listener_key());
                let _ = n.notify_single_listener_with_custom_event_id(&monofier.listener_key(), id);
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
    };

    publish_status(&status_now)?;
    let mut last_scan = Instant::now();
    let outcome = loop {
        let run = waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .map_err(fail("waitset", "waiting"))?;
        if matches!(
            run,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            break Err(PlannerError::Interrupted);
        }
        for l in [&work_listener, &decision_listener, &complete_listener] {
            l.try_wait(|_| {}).map_err(fail("listener", "draining"))?;
        }

        if !consumers_ready
            && accepted.dynamic_config().number_of_subscribers() >= options.consumers
        {
            consumers_ready = true;
        }
        if consumers_ready && !to_replay.is_empty() {
            for result in std::mem::take(&mut to_replay) {
                publish_accepted(&result, &mut wake_batch)?;
            }
        }

        // New requests.
        while let Some(request) = server.receive().map_err(fail(msg::WORK, "receiving"))? {
            let worker = *request.payload();
            idle.push_back(Waiting { request, worker });
        }

        // Results: de-duplicate, journal, re-publish.
        if consumers_ready {
            while let Some(sample) = results_sub
                .receive()
                .map_err(fail(msg::RESULTS, "receiving"))?
            {
                let result = *sample;
                drop(sample);
                let Some(job) = book.jobs.get(&result.job_id) else {
                    // Not a job of this study (a foreign or corrupt peer).
                    continue;
                };
                if book.done.contains_key(&result.job_id) {
                    summary.duplicates += 1;
                    continue;
                }
                if let Some(journal) = journal.as_mut() {
                    journal.append(&JournalRecord::new(job, &result))?;
                }
                book.release(result.job_id);
                book.pending.remove(&result.job_id);
                book.stuck.remove(&result.worker_node_id);
                book.slowest_job = book
                    .slowest_job
                    .max(std::time::Duration::from_nanos(result.elapsed_ns));
                book.done.insert(result.job_id, result);
                publish_accepted(&result, &mut wake_batch)?;
            }
        }

        // The decision adds phase two.
        while let Some(sample) = decision_sub
            .receive()
            .map_err(fail(msg::DECISION, "receiving"))?
        {
            if !phase_two_planned {
                let jobs = plan.phase_two(&sample).map_err(PlannerError::StudyFailed)?;
                queue_jobs(&mut book, jobs, &mut to_replay)?;
                summary.replayed += to_replay.len() as u64;
                status_now.replayed = summary.replayed;
                status_now.phase = 2;
                phase_two_planned = true;
                if consumers_ready {
                    for result in std::mem::take(&mut to_replay) {
                        publish_accepted(&result, &mut wake_batch)?;
                    }
                }
            }
        }

        // Completion.
        while let Some(sample) = complete_sub
            .receive()
            .map_err(fail(msg::COMPLETE, "receiving"))?
        {
            if finished.is_none() {
                finished = Some(if sample.ok == 1 {
                    Ok(())
                } else {
                    Err(text_of(&sample.message))
                });
                finished_at = Some(Instant::now());
                status_now.state = if sample.ok == 1 {
                    study_state::FINISHED
                } else {
                    status_now.message = sample.message;
                    study_state::FAILED
                };
                publish_status_now(&mut status_now, &book, &summary, &publish_status)?;
            }
        }

        // Liveness scan, at most once per scan interval.
        if last_scan.elapsed() >= msg::LEASE_SCAN_INTERVAL {
            last_scan = Instant::now();
            let census = msg::cleanup_dead_nodes::<S>(config)?;
            let alive: HashSet<u128> = census.alive.into_iter().collect();
            let (lost, expired) = book.void_leases(&alive, last_scan, options.lease_timeout);
            summary.expired += expired.len() as u64;
            // A worker that sat on a job gets no more until it answers.
            for job in &expired {
                if let Some(lease) = book.leases.get(job) {
                    book.stuck.insert(lease.node);
                }
            }
            for job in lost.into_iter().chain(expired) {
                book.release(job);
                if !book.done.contains_key(&job) {
                    book.pending.insert(job);
                    summary.requeued += 1;
                }
            }
            idle.retain(|w| alive.contains(&w.worker.node_id) && w.request.is_connected());
            publish_status_now(&mut status_now, &book, &summary, &publish_status)?;
        }

        // Dispatch, the least-loaded worker first: a request asked ahead
        // waits while another worker has nothing to run.
        idle.retain(|w| w.request.is_connected());
        let mut woken: Vec<u128> = Vec::new();
        while let Some(index) = (0..idle.len())
            .filter(|&i| finished.is_some() || !book.stuck.contains(&idle[i].worker.node_id))
            .min_by_key(|&i| book.held_by(idle[i].worker.node_id))
        {
            let Some(waiting) = idle.remove(index) else {
                break;
            };
            let reply = if finished.is_some() {
                WorkReply {
                    kind: reply_kind::SHUTDOWN,
                    stage: 0,
                    job_id: 0,
                    case: CaseWire::default(),
                }
            } else if consumers_ready && let Some(job_id) = book.pending.pop_first() {
                book.lease(job_id, waiting.worker.node_id, Instant::now());
                workers_seen.insert(waiting.worker.node_id);
                WorkReply {
                    kind: reply_kind::JOB,
                    stage: 0,
                    job_id,
                    case: book.wires.get(&job_id).copied().unwrap_or_default(),
                }
            } else {
                idle.insert(index, waiting);
                break;
            };
            if waiting.request.send_copy(reply).is_err() {
                if reply.kind == reply_kind::JOB {
                    book.release(reply.job_id);
                    book.pending.insert(reply.job_id);
                }
                continue;
            }
            let listener_id = waiting.worker.listener_id;
            if !woken.contains(&listener_id) {
                woken.push(listener_id);
                wake_worker(&mut listener_keys, &reply_notifier, listener_id);
            }
        }
        // After dispatch, so that "nothing outstanding" means a set may be
        // complete, not just that the next job has not gone out yet.
        wake_consumers(&mut wake_batch, &book)?;

        if let Some(at) = finished_at {
            let clients = work.dynamic_config().number_of_clients();
            if clients == 0 || at.elapsed() > msg::SHUTDOWN_GRACE {
                break match finished.take() {
                    Some(Err(message)) => Err(PlannerError::StudyFailed(message)),
                    _ => Ok(()),
                };
            }
        }
    };

    // Goodbye: waiting workers get "shutdown"; everyone learns the end state.
    if let Err(error) = &outcome {
        status_now.state = study_state::FAILED;
        status_now.message = wire_text(&error.to_string());
        let _ = publish_status_now(&mut status_now, &book, &summary, &publish_status);
    }
    for waiting in idle.drain(..) {
        let _ = waiting.request.send_copy(WorkReply {
            kind: reply_kind::SHUTDOWN,
            stage: 0,
            job_id: 0,
            case: CaseWire::default(),
        });
        wake_worker(
            &mut listener_keys,
            &reply_notifier,
            waiting.worker.listener_id,
        );
    }
    outcome?;
    summary.results = book.done;
    summary.workers = workers_seen.len();
    Ok(summary)
}

fn publish_status_now(
    s: &mut StudyStatus,
    book: &Book,
    summary: &PlannerSummary,
    publish: &dyn Fn(&StudyStatus) -> Result<(), PlannerError>,
) -> Result<(), PlannerError> {
    s.done = book.done.len() as u64;
    s.total = book.jobs.len() as u64;
    s.requeued = summary.requeued;
    s.duplicates = summary.duplicates;
    publish(s)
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
    use iceoryx2::node::NodeBuilder;

    use iceoryx2::prelude::ipc;
    use railopt_messages::RunOutputs;
    use railopt_simulator::node::{WorkerOptions, WorkerStop, run_worker};
    use railopt_simulator::wire::decode_case;
    use std::sync::atomic::{AtomicUsize, Ordering};

    static DOMAIN: AtomicUsize = AtomicUsize::new(0);

    fn domain() -> String {
        format!(
            "t{}-{}",
            std::process::id(),
            DOMAIN.fetch_add(1, Ordering::Relaxed)
        )
    }

    /// A stand-in simulation: outputs that depend on every job differently.
    fn fake_exec(case: &CaseWire) -> railopt_simulator::node::JobOutcome {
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

    fn jobs(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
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
    /// waits for phase two, reports completion. Returns what it received.
    fn consumer(
        config: &Config,
        first: usize,
        second: usize,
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
            let consumer = scope.spawn(|| consumer(&config, first, second));
            let workers: Vec<_> = workers
                .into_iter()
                .map(|options| {
                    let config = &config;
                    scope.spawn(move || run_worker::<ipc::Service>(config, &options, fake_exec))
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

    fn book_with_leases(leases: &[(u64, u128, Instant)]) -> Book {
        let mut book = Book::default();
        for &(job, node, since) in leases {
            book.lease(job, node, since);
        }
        book
    }

    #[test]
    fn leases_are_void_when_their_node_is_gone_or_they_outlive_the_stuck_limit() {
        use std::time::Duration;
        let start = Instant::now();
        let now = start + Duration::from_secs(100);
        let mut book = book_with_leases(&[
            (1, 10, start),                           // old, node alive
            (2, 11, start),                           // node gone
            (3, 10, now - Duration::from_millis(10)), // fresh
            (4, 12, now - Duration::from_secs(50)),   // 50 s old
        ]);
        assert_eq!(
            (book.held_by(10), book.held_by(11), book.held_by(99)),
            (2, 1, 0)
        );
        let alive: HashSet<u128> = [10, 12].into_iter().collect();
        let timeout = Duration::from_secs(60);
        assert_eq!(book.void_leases(&alive, now, timeout), (vec![2], vec![1]));
        // Slow jobs stretch the limit: 20 × 6 s = 120 s keeps job 1's lease.
        book.slowest_job = Duration::from_secs(6);
        assert_eq!(book.void_leases(&alive, now, timeout), (vec![2], vec![]));
        book.slowest_job = Duration::from_secs(2);
        assert_eq!(
            book.void_leases(&alive, now, Duration::from_secs(40)),
            (vec![2], vec![1, 4])
        );
        book.release(1);
        book.release(3);
        book.release(3);
        assert_eq!(book.held_by(10), 0);
        assert!(!book.held.contains_key(&10), "no empty counters kept");
    }

    #[test]
    fn consumers_are_woken_per_batch_after_a_delay_or_when_nothing_is_outstanding() {
        use std::time::Duration;
        let t0 = Instant::now();
        let mut batch = WakeBatch::default();
        assert!(!batch.due(true, t0), "nothing to announce");
        batch.note(t0);
        assert!(!batch.due(false, t0));
        assert!(batch.due(true, t0), "a set may be complete");
        assert!(batch.due(false, t0 + msg::ACCEPTED_WAKE_DELAY));
        for _ in 1..msg::ACCEPTED_WAKE_BATCH - 1 {
            batch.note(t0 + Duration::from_micros(1));
        }
        assert!(!batch.due(false, t0 + Duration::from_micros(1)));
        batch.note(t0 + Duration::from_micros(1));
        assert!(
            batch.due(false, t0 + Duration::from_micros(1)),
            "a full batch"
        );
        assert_eq!(batch.oldest, Some(t0), "the oldest result sets the delay");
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

    #[test]
    fn journal_records_round_trip_bit_exactly() {
        let job = PlannedJob {
            id: 42,
            stage: serde_json::json!({"stage": "training", "run": 3}),
            case: SimulationCase::default(),
        };
        let result = JobResult {
            worker_node_id: 7,
            job_id: 42,
            elapsed_ns: 5,
            status: status::OK,
            reserved: 0,
            outputs: RunOutputs {
                w: 2.345_678_901_234_567,
                w_front: 0.1 + 0.2,
                w_rear: 1e-300,
                w_centre: f64::MIN_POSITIVE,
                rms_front_m_s2: 1.0 / 3.0,
                rms_centre_m_s2: 123_456.789,
                rms_rear_m_s2: -0.0,
            },
            message: Default::default(),
        };
        let record = JournalRecord::new(&job, &result);
        let line = serde_json::to_string(&record).expect("serialises");
        let back: JournalRecord = serde_json::from_str(&line).expect("parses");
        assert_eq!(back, record);
        let again = back.to_result();
        let (a, b) = (again.outputs, result.outputs);
        for (x, y) in [
            (a.w, b.w),
            (a.w_front, b.w_front),
            (a.w_rear, b.w_rear),
            (a.w_centre, b.w_centre),
            (a.rms_front_m_s2, b.rms_front_m_s2),
            (a.rms_centre_m_s2, b.rms_centre_m_s2),
            (a.rms_rear_m_s2, b.rms_rear_m_s2),
        ] {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }

    #[test]
    fn a_torn_last_journal_line_is_ignored() {
        let dir = std::env::temp_dir().join(format!("railopt-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("runs.jsonl");
        let job = PlannedJob {
            id: 1,
            stage: serde_json::Value::Null,
            case: SimulationCase::default(),
        };
        let mut result =
            JournalRecord::new(&job, &JournalRecord::new(&job, &unit_result()).to_result());
        result.job_id = 1;
        let line = serde_json::to_string(&result).expect("serialises");
        std::fs::write(&path, format!("{line}\n{}", &line[..line.len() / 2])).expect("write");
        let records = read_journal(&path).expect("reads");
        assert_eq!(records.len(), 1);
        std::fs::write(&path, format!("{}\n{line}\n", &line[..line.len() / 2])).expect("write");
        assert!(read_journal(&path).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn unit_result() -> JobResult {
        JobResult {
            worker_node_id: 0,
            job_id: 1,
            elapsed_ns: 0,
            status: status::OK,
            reserved: 0,
            outputs: RunOutputs::default(),
            message: Default::default(),
        }
    }
}
