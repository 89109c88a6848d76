//! The dispatcher's rules, apart from any IPC: [`Planner`] holds the book
//! of jobs, leases and results, the study's progress and the journal order,
//! and has one method per event (a work request, a result, a decision, a
//! completion, the consumers connecting, the liveness scan, a dispatch
//! step, the stop). Each takes plain values and returns what the ports must
//! send; `run_planner` only receives, calls, and sends.
//!
//! A waiting work request is kept as an opaque handle `R` (the IPC side's
//! active request), so the rules can be exercised with any stand-in.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use railopt_messages::convert::case::{decode_outputs, encode_case, encode_job_case};
use railopt_messages::{
    self as msg, CaseWire, Completion, DecisionWire, JobResult, StudyStatus, WorkReply,
    WorkRequest, reply_kind, status, study_stage, study_state, text_of, wire_text,
};
use railopt_simulator::Simulator;
use railopt_simulator::protocol::describe_inputs;

use super::journal::{JournalOrder, JournalRecord, JournalReplay};
use super::{
    GeneratedJobs, JobPlan, PhaseJobs, PlannedJob, PlannerError, PlannerOptions, PlannerSummary,
    ResultRule,
};

/// A job handed out: to which worker node, since when.
#[derive(Debug)]
struct Lease {
    node: u128,
    since: Instant,
}

/// A job made and not done yet: what it is, its wire form, its progress
/// stage.
#[derive(Debug)]
struct OpenJob {
    job: PlannedJob,
    wire: CaseWire,
    stage: u32,
}

/// Jobs of the plan not made yet: ids `next..end`, made in id order as
/// workers ask ([`GeneratedJobs`]).
struct Fresh<'p> {
    next: u64,
    jobs: GeneratedJobs<'p>,
}

impl std::fmt::Debug for Fresh<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fresh({}..{})", self.next, self.jobs.ids.end)
    }
}

/// Ids of done jobs: every id below `below`, and those in `above`. Jobs go
/// out lowest id first, so `above` holds about as many ids as are in
/// flight, and a long study keeps no set the size of its runs.
#[derive(Debug, Default)]
struct DoneIds {
    below: u64,
    above: BTreeSet<u64>,
    count: u64,
}

impl DoneIds {
    fn contains(&self, id: u64) -> bool {
        id < self.below || self.above.contains(&id)
    }

    fn insert(&mut self, id: u64) {
        if self.contains(id) {
            return;
        }
        self.count += 1;
        if id != self.below {
            self.above.insert(id);
            return;
        }
        self.below += 1;
        while self.above.first() == Some(&self.below) {
            self.above.pop_first();
            self.below += 1;
        }
    }

    fn len(&self) -> u64 {
        self.count
    }

    /// Marks `id` as not done (its study handed it out again).
    #[cfg(feature = "cluster")]
    fn forget(&mut self, id: u64) {
        if self.above.remove(&id) {
            self.count -= 1;
        } else if id < self.below {
            self.above.extend(id + 1..self.below);
            self.below = id;
            self.count -= 1;
        }
    }
}

/// Which jobs exist, which are pending, leased, done.
///
/// A job is made (its case built and encoded) when it is listed by the
/// plan or, for a [`GeneratedJobs`] stretch, when it is first handed out;
/// it is forgotten once its result is accepted. The book's size follows
/// the jobs in flight, not the study's runs.
#[derive(Debug, Default)]
pub(super) struct Book<'p> {
    /// Jobs made and not done yet.
    open: BTreeMap<u64, OpenJob>,
    /// Jobs the plan generates on demand, not made yet.
    fresh: Option<Fresh<'p>>,
    /// Jobs planned so far.
    planned: u64,
    /// Made jobs waiting for a worker (the fresh ones wait too).
    pending: BTreeSet<u64>,
    leases: HashMap<u64, Lease>,
    /// Nodes whose lease of a job was voided (the node was thought gone,
    /// or it sat past the stuck limit) while the job is not done: their
    /// late result is still the job's, and is accepted once.
    former_holders: HashMap<u64, Vec<u128>>,
    /// How many leases each worker node holds.
    held: HashMap<u128, usize>,
    /// Workers whose lease expired, and when: served again once they
    /// deliver, or once another stuck limit has passed (the job may have
    /// been lost, not merely slow, and the worker would otherwise never
    /// run again).
    stuck: HashMap<u128, Instant>,
    done: DoneIds,
    /// Incomplete results each job has given so far (failed attempts).
    incomplete: HashMap<u64, u32>,
    /// Every accepted result, when the planner's caller asked to keep them
    /// ([`PlannerOptions::keep_results`]).
    results: Option<BTreeMap<u64, JobResult>>,
    /// The longest a finished job took, as its worker measured it.
    slowest_job: Duration,
}

impl<'p> Book<'p> {
    /// Jobs whose lease no longer holds: `(lost, expired)`, leased to a
    /// node that is gone, or held longer than the stuck limit, which is
    /// `timeout` or, for slow studies, a multiple of the slowest job.
    fn void_leases(
        &self,
        alive: &HashSet<u128>,
        now: Instant,
        timeout: Duration,
    ) -> (Vec<u64>, Vec<u64>) {
        let limit = self.stuck_limit(timeout);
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

    /// How long a lease may be held: `timeout` or, for slow studies, a
    /// multiple of the slowest job.
    fn stuck_limit(&self, timeout: Duration) -> Duration {
        timeout.max(self.slowest_job * msg::LEASE_TIMEOUT_PER_SLOWEST_JOB)
    }

    /// Whether `node` sits on an expired lease and gets no job now.
    fn is_stuck(&self, node: u128, now: Instant, timeout: Duration) -> bool {
        self.stuck
            .get(&node)
            .is_some_and(|&since| now.duration_since(since) <= self.stuck_limit(timeout))
    }

    fn lease(&mut self, job: u64, node: u128, now: Instant) {
        self.leases.insert(job, Lease { node, since: now });
        *self.held.entry(node).or_default() += 1;
    }

    /// Whether `node` may deliver `job`'s result: it holds the job's
    /// lease, or held it before the lease was voided.
    fn holds(&self, job: u64, node: u128) -> bool {
        self.leases
            .get(&job)
            .is_some_and(|lease| lease.node == node)
            || self
                .former_holders
                .get(&job)
                .is_some_and(|nodes| nodes.contains(&node))
    }

    /// Voids `job`'s lease, remembering its holder (see
    /// [`Book::former_holders`]).
    fn void(&mut self, job: u64) {
        if let Some(lease) = self.leases.get(&job) {
            let holders = self.former_holders.entry(job).or_default();
            if !holders.contains(&lease.node) {
                holders.push(lease.node);
            }
        }
        self.release(job);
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

    /// The lowest job not done yet: pending, leased or not made yet.
    fn first_unfinished(&self) -> Option<u64> {
        [
            self.pending.first().copied(),
            self.leases.keys().min().copied(),
            self.fresh_next(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// The next generated job's id, if any is left.
    fn fresh_next(&self) -> Option<u64> {
        self.fresh
            .as_ref()
            .filter(|fresh| fresh.next < fresh.jobs.ids.end)
            .map(|fresh| fresh.next)
    }

    /// The progress stage of job `id`.
    fn stage(&self, id: u64) -> Option<u32> {
        if let Some(open) = self.open.get(&id) {
            return Some(open.stage);
        }
        self.fresh
            .as_ref()
            .filter(|fresh| fresh.jobs.ids.contains(&id))
            .map(|fresh| fresh.jobs.stage_code)
    }

    /// Adds a job with its wire form as given (a relay keeps the very case
    /// its study encoded).
    fn add_wired(&mut self, job: PlannedJob, wire: CaseWire, stage: u32) {
        if self.done.contains(job.id) || self.open.contains_key(&job.id) {
            return;
        }
        self.pending.insert(job.id);
        self.open.insert(job.id, OpenJob { job, wire, stage });
    }

    /// The lowest pending job, made now if it is the next generated one.
    fn take_pending(&mut self) -> Option<u64> {
        loop {
            let fresh = self.fresh_next();
            if let Some(&id) = self.pending.first()
                && fresh.is_none_or(|next| id < next)
            {
                self.pending.pop_first();
                return Some(id);
            }
            let id = fresh?;
            let generated = self.fresh.as_mut()?;
            generated.next = id + 1;
            // A replayed job is done already.
            if self.done.contains(id) || self.open.contains_key(&id) {
                continue;
            }
            let Some(job) = (generated.jobs.make)(id) else {
                continue;
            };
            let stage = generated.jobs.stage_code;
            let wire = wire_of(&job);
            self.open.insert(id, OpenJob { job, wire, stage });
            return Some(id);
        }
    }

    /// Jobs waiting for a worker, the generated ones not made yet too.
    #[cfg(feature = "cluster")]
    fn pending_count(&self) -> u64 {
        let fresh = self
            .fresh
            .as_ref()
            .map_or(0, |f| f.jobs.ids.end.saturating_sub(f.next));
        self.pending.len() as u64 + fresh
    }

    /// The wire form of a made job.
    fn wire(&self, id: u64) -> CaseWire {
        self.open.get(&id).map(|open| open.wire).unwrap_or_default()
    }

    /// Records an accepted (or replayed) result: the job is done, and what
    /// it was is no longer needed.
    fn accept(&mut self, result: JobResult) {
        self.done.insert(result.job_id);
        self.incomplete.remove(&result.job_id);
        self.former_holders.remove(&result.job_id);
        self.open.remove(&result.job_id);
        self.pending.remove(&result.job_id);
        if let Some(results) = &mut self.results {
            results.insert(result.job_id, result);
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

/// A worker's request that waits for an answer.
#[derive(Debug)]
pub(super) struct Waiting<R> {
    /// Where the answer goes (the IPC side's active request).
    pub(super) handle: R,
    /// What the worker said about itself.
    pub(super) worker: WorkRequest,
}

/// What became of a worker's result.
#[derive(Debug, PartialEq)]
pub(super) enum Verdict {
    /// A new result: append `journal` (the lines now due in job-id order,
    /// perhaps none, perhaps this and later ones), then publish the result
    /// on `accepted`.
    Accepted {
        /// Lines to append before the result is published.
        journal: Vec<JournalRecord>,
    },
    /// The job failed (on every attempt its worker made): the study stops;
    /// publish the status, which says why.
    Failed,
    /// The job was done already (it had been handed out again): dropped.
    Duplicate,
    /// Not a job of this plan (a foreign or corrupt peer): dropped.
    Foreign,
    /// A job of this plan that the sender does not hold: never leased to
    /// it (a forged result, a stale process, another study's relay), so
    /// dropped whatever it says.
    NotLeased,
    /// The lease holder's result lacks an output the study needs
    /// ([`ResultRule`]): a failed attempt, the job is pending again.
    Incomplete {
        /// What it lacks.
        reason: String,
    },
}

/// What a stopping planner must still send and write.
#[derive(Debug)]
pub(super) struct Stop<R> {
    /// The failed state, when the planner stops on an error or a signal.
    pub(super) status: Option<StudyStatus>,
    /// Requests still waiting: each gets "shutdown".
    pub(super) farewell: Vec<Waiting<R>>,
    /// Accepted results not yet journaled, in id order.
    pub(super) journal: Vec<JournalRecord>,
}

/// How the analyzer ended the study, and when.
#[derive(Debug)]
struct Finished {
    outcome: Result<(), String>,
    at: Instant,
}

/// The dispatcher's state; see the module docs.
pub(super) struct Planner<'p, R> {
    plan: &'p dyn JobPlan,
    journal_path: Option<PathBuf>,
    consumers: usize,
    lease_timeout: Duration,
    /// What a result must carry to count (`None`: anything readable).
    result_rule: Option<ResultRule>,
    /// The external model's command (empty for the built-in model), kept
    /// on every journal line.
    command: Vec<String>,
    /// The finished jobs of an earlier run's journal.
    replay: JournalReplay,
    book: Book<'p>,
    summary: PlannerSummary,
    status: StudyStatus,
    /// The stage of the last status handed out, to announce each change.
    announced_stage: Option<u32>,
    workers_seen: HashSet<u128>,
    phase_two_planned: bool,
    finished: Option<Finished>,
    consumers_ready: bool,
    wake_batch: WakeBatch,
    /// Replayed jobs wait until the consumers are connected; their results
    /// are read from the journal as they are published.
    to_replay: Vec<u64>,
    journal: JournalOrder,
    waiting: VecDeque<Waiting<R>>,
}

/// A job's stage as a reader names it: `{"stage": "training", "run": 3}`
/// reads "training, run 3".
fn stage_text(stage: &serde_json::Value) -> String {
    let Some(fields) = stage.as_object() else {
        return stage.to_string();
    };
    let plain = |v: &serde_json::Value| v.as_str().map_or_else(|| v.to_string(), str::to_owned);
    let mut parts: Vec<String> = fields.get("stage").map(plain).into_iter().collect();
    parts.extend(
        fields
            .iter()
            .filter(|(k, _)| *k != "stage")
            .map(|(k, v)| format!("{k} {}", plain(v))),
    );
    parts.join(", ")
}

/// Room beyond an external model's longest job (every attempt at its
/// timeout) before its lease is presumed stuck: start-ups and hand-over.
const EXTERNAL_LEASE_MARGIN: Duration = Duration::from_secs(30);

/// The reply that tells a worker the study is over.
pub(super) fn shutdown_reply() -> WorkReply {
    WorkReply {
        kind: reply_kind::SHUTDOWN,
        stage: 0,
        job_id: 0,
        case: CaseWire::default(),
    }
}

impl<'p, R> Planner<'p, R> {
    /// A planner for `plan` with phase one queued. Jobs in `replay` (the
    /// journal of an earlier run) count as done and are not run again.
    pub(super) fn new(
        plan: &'p dyn JobPlan,
        options: &PlannerOptions,
        replay: impl Into<JournalReplay>,
    ) -> Result<Self, PlannerError> {
        let replay = replay.into();
        let (command, lease_timeout) = match plan.simulator() {
            Simulator::Builtin => (Vec::new(), options.lease_timeout),
            // A slow model's job is not presumed stuck while its worker
            // may still be within its attempts.
            Simulator::External(spec) => (
                spec.command.clone(),
                options
                    .lease_timeout
                    .max(spec.longest_job() + EXTERNAL_LEASE_MARGIN),
            ),
        };
        let mut planner = Self {
            plan,
            journal_path: options.journal.clone(),
            consumers: options.consumers,
            lease_timeout,
            result_rule: plan.result_rule(),
            command,
            journal: JournalOrder::default(),
            replay,
            book: Book {
                results: options.keep_results.then(BTreeMap::new),
                ..Book::default()
            },
            summary: PlannerSummary::default(),
            status: StudyStatus::default(),
            announced_stage: None,
            workers_seen: HashSet::new(),
            phase_two_planned: false,
            finished: None,
            consumers_ready: options.consumers == 0,
            wake_batch: WakeBatch::default(),
            to_replay: Vec::new(),
            waiting: VecDeque::new(),
        };
        let jobs = PhaseJobs {
            listed: plan.phase_one(),
            generated: None,
        };
        planner.queue(jobs)?;
        Ok(planner)
    }

    fn journal_error(&self, reason: String) -> PlannerError {
        PlannerError::Journal {
            path: self
                .journal_path
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            reason,
        }
    }

    /// Adds `jobs` to the book; those the journal holds are done and wait
    /// to be replayed. Of the generated jobs only those the journal holds
    /// are made now, to check them against their lines.
    fn queue(&mut self, jobs: PhaseJobs<'p>) -> Result<(), PlannerError> {
        let PhaseJobs { listed, generated } = jobs;
        let mut replayed = 0;
        for job in &listed {
            replayed += u64::from(self.replay_if_journaled(job)?);
        }
        if let Some(generated) = &generated {
            // One at a time: a resumed Monte Carlo stage is tens of
            // thousands of jobs, each made only to be checked.
            for id in self.replay.ids_in(generated.ids.clone()) {
                if let Some(job) = (generated.make)(id) {
                    replayed += u64::from(self.replay_if_journaled(&job)?);
                }
            }
        }
        self.book.planned += listed.len() as u64;
        for job in listed {
            let stage = self.plan.stage_code(&job);
            let wire = wire_of(&job);
            self.book.add_wired(job, wire, stage);
        }
        if let Some(generated) = generated {
            self.book.planned += generated.ids.end.saturating_sub(generated.ids.start);
            self.book.fresh = Some(Fresh {
                next: generated.ids.start,
                jobs: generated,
            });
        }
        self.summary.replayed += replayed;
        self.status.replayed = self.summary.replayed;
        Ok(())
    }

    /// Takes `job` as done when the journal finished it (after checking
    /// that the same simulator ran the same inputs), to be replayed once
    /// the consumers listen. Whether it was journaled.
    fn replay_if_journaled(&mut self, job: &PlannedJob) -> Result<bool, PlannerError> {
        // Read now to check it, again when it is published.
        let Some(record) = self.replay.record(job.id) else {
            return Ok(false);
        };
        let record =
            record.map_err(|reason| self.journal_error(format!("job {}: {reason}", job.id)))?;
        if record.command != self.command {
            let name = |command: &[String]| {
                if command.is_empty() {
                    "the built-in model".to_owned()
                } else {
                    format!("the external model `{}`", command.join(" "))
                }
            };
            return Err(self.journal_error(format!(
                "job {} in the journal was run by {}, but this config runs {}; \
                     resume only with the simulator that started the study",
                job.id,
                name(&record.command),
                name(&self.command)
            )));
        }
        // A journal from before factors had names has none to compare; an
        // external model's own factors are in them alone, not in the case.
        let other_factors = !record.factors.is_empty() && record.factors != job.factors;
        if record.inputs != job.case || other_factors {
            return Err(self.journal_error(format!(
                "job {} in the journal has other inputs than the study config plans; \
                     resume only with the config that started the study",
                job.id
            )));
        }
        let result = record
            .to_result()
            .map_err(|reason| self.journal_error(format!("job {}: {reason}", job.id)))?;
        self.book.accept(result);
        self.to_replay.push(job.id);
        Ok(true)
    }

    /// The progress to broadcast. Its total counts phase two as the plan
    /// predicts it until the decision plans it; its stage is that of the
    /// lowest job not done, or what the study waits for once every planned
    /// job is done.
    pub(super) fn status(&self) -> StudyStatus {
        let predicted = if self.phase_two_planned {
            0
        } else {
            self.plan.planned_phase_two_jobs()
        };
        let stage = match self.book.first_unfinished() {
            Some(job) => self.book.stage(job).unwrap_or(study_stage::JOBS),
            None if self.phase_two_planned => study_stage::REPORT,
            None => study_stage::DECISION,
        };
        StudyStatus {
            done: self.book.done.len(),
            total: self.book.planned + predicted as u64,
            requeued: self.summary.requeued,
            duplicates: self.summary.duplicates,
            not_leased: self.summary.not_leased,
            incomplete: self.summary.incomplete,
            stage,
            ..self.status
        }
    }

    /// The status to broadcast now, when the stage changed since the last
    /// one handed out: quick stages are announced too, not only those
    /// that outlast a scan interval.
    pub(super) fn stage_change(&mut self) -> Option<StudyStatus> {
        let status = self.status();
        if self.announced_stage == Some(status.stage) {
            return None;
        }
        self.announced_stage = Some(status.stage);
        Some(status)
    }

    /// Whether results may be received: only once every consumer listens,
    /// so that none of them misses one.
    pub(super) fn accepts_results(&self) -> bool {
        self.consumers_ready
    }

    /// `connected` subscribers listen on `accepted`. Returns the replayed
    /// jobs whose results to publish now (none until every consumer is
    /// there), each read by [`Self::replayed_result`].
    pub(super) fn on_consumers(&mut self, connected: usize, now: Instant) -> Vec<u64> {
        if connected >= self.consumers {
            self.consumers_ready = true;
        }
        self.take_replay(now)
    }

    fn take_replay(&mut self, now: Instant) -> Vec<u64> {
        if !self.consumers_ready {
            return Vec::new();
        }
        let replay = std::mem::take(&mut self.to_replay);
        for _ in &replay {
            self.wake_batch.note(now);
        }
        replay
    }

    /// The journaled result of replayed job `id`, read from the journal
    /// once more and then forgotten.
    pub(super) fn replayed_result(&mut self, id: u64) -> Result<JobResult, PlannerError> {
        let record = self
            .replay
            .take(id)
            .unwrap_or_else(|| Err("it is no longer in the journal index".to_owned()));
        record
            .and_then(|record| record.to_result())
            .map_err(|reason| self.journal_error(format!("job {id}: {reason}")))
    }

    /// A worker asks for work; `handle` is where the answer goes.
    pub(super) fn on_request(&mut self, handle: R, worker: WorkRequest) {
        self.waiting.push_back(Waiting { handle, worker });
    }

    /// A worker delivered `result`.
    pub(super) fn on_result(&mut self, result: JobResult, now: Instant) -> Verdict {
        if self.book.done.contains(result.job_id) {
            self.summary.duplicates += 1;
            return Verdict::Duplicate;
        }
        let Some(OpenJob { job, .. }) = self.book.open.get(&result.job_id) else {
            return Verdict::Foreign;
        };
        if !self.book.holds(result.job_id, result.worker_node_id) {
            self.summary.not_leased += 1;
            return Verdict::NotLeased;
        }
        // A run that failed stops the study; a job its worker rejected as
        // invalid input is journaled as such and left to the analysis.
        let mut failure = match decode_outputs(&result.outputs) {
            _ if result.status == status::FAILED => Some(text_of(&result.message)),
            Err(error) if result.status == status::OK => {
                Some(format!("its outputs are unreadable: {error}"))
            }
            Ok(outputs) if result.status == status::OK => self
                .result_rule
                .as_ref()
                .and_then(|rule| rule.lacking(&outputs)),
            _ => None,
        };
        if result.status == status::OK
            && let Some(reason) = failure.take()
        {
            // Unreadable or incomplete: a failed attempt of the lease holder.
            let attempts = self.book.incomplete.entry(result.job_id).or_insert(0);
            *attempts += 1;
            let allowed = self.result_rule.as_ref().map_or(1, |rule| rule.attempts);
            if *attempts >= allowed {
                let attempts = *attempts;
                failure = Some(format!(
                    "{reason} ({attempts} attempt{}); the model must report it",
                    if attempts == 1 { "" } else { "s" }
                ));
            } else {
                self.summary.incomplete += 1;
                self.book.release(result.job_id);
                if let Some(holders) = self.book.former_holders.get_mut(&result.job_id) {
                    holders.retain(|&node| node != result.worker_node_id);
                }
                self.book.stuck.remove(&result.worker_node_id);
                self.book.pending.insert(result.job_id);
                return Verdict::Incomplete { reason };
            }
        }
        if let Some(reason) = failure {
            // Not journaled: a resumed study runs it again.
            let message = format!(
                "job {} ({}; {}) failed: {reason}",
                job.id,
                stage_text(&job.stage),
                describe_inputs(&job.case)
            );
            self.status.state = study_state::FAILED;
            self.status.message = wire_text(&message);
            if self.finished.is_none() {
                self.finished = Some(Finished {
                    outcome: Err(message),
                    at: now,
                });
            }
            return Verdict::Failed;
        }
        let mut record = JournalRecord::new(job, &result);
        record.command = self.command.clone();
        self.journal.hold(record);
        self.book.release(result.job_id);
        self.book.stuck.remove(&result.worker_node_id);
        self.book.slowest_job = self
            .book
            .slowest_job
            .max(Duration::from_nanos(result.elapsed_ns));
        self.summary.accepted += 1;
        self.summary.simulation_ns += result.elapsed_ns;
        self.book.accept(result);
        self.wake_batch.note(now);
        Verdict::Accepted {
            journal: self.journal.due(self.book.first_unfinished()),
        }
    }

    /// The analyzer decided: phase two is planned (on the first decision
    /// only). Returns the replayed jobs of phase two to publish now.
    pub(super) fn on_decision(
        &mut self,
        decision: &DecisionWire,
        now: Instant,
    ) -> Result<Vec<u64>, PlannerError> {
        if self.phase_two_planned {
            return Ok(Vec::new());
        }
        let plan = self.plan;
        let jobs = plan
            .phase_two(decision)
            .map_err(PlannerError::StudyFailed)?;
        self.queue(jobs)?;
        self.status.phase = 2;
        self.phase_two_planned = true;
        Ok(self.take_replay(now))
    }

    /// The analyzer ended the study. Returns the status to publish, on the
    /// first completion only.
    pub(super) fn on_completion(
        &mut self,
        completion: &Completion,
        now: Instant,
    ) -> Option<StudyStatus> {
        if self.finished.is_some() {
            return None;
        }
        let outcome = if completion.ok == 1 {
            self.status.state = study_state::FINISHED;
            Ok(())
        } else {
            self.status.state = study_state::FAILED;
            self.status.message = completion.message;
            Err(text_of(&completion.message))
        };
        self.finished = Some(Finished { outcome, at: now });
        Some(self.status())
    }

    /// The liveness scan found the nodes `alive`: the jobs of nodes that are
    /// gone and of leases that outlived the stuck limit are pending again,
    /// and the requests of gone nodes are forgotten. Returns the status to
    /// publish.
    pub(super) fn on_scan(&mut self, alive: &HashSet<u128>, now: Instant) -> StudyStatus {
        let (lost, expired) = self.book.void_leases(alive, now, self.lease_timeout);
        self.summary.expired += expired.len() as u64;
        // A worker that sat on a job gets no more until it answers.
        for job in &expired {
            if let Some(lease) = self.book.leases.get(job) {
                self.book.stuck.insert(lease.node, now);
            }
        }
        for job in lost.into_iter().chain(expired) {
            self.book.void(job);
            if !self.book.done.contains(job) {
                self.book.pending.insert(job);
                self.summary.requeued += 1;
            }
        }
        self.waiting.retain(|w| alive.contains(&w.worker.node_id));
        let status = self.status();
        self.announced_stage = Some(status.stage);
        status
    }

    /// Forgets the waiting requests for which `gone` holds (their worker
    /// no longer listens).
    pub(super) fn forget_waiting(&mut self, gone: impl Fn(&R) -> bool) {
        self.waiting.retain(|w| !gone(&w.handle));
    }

    /// The next request to answer and its answer, or `None` while nothing
    /// can be answered. The least-loaded worker goes first: a request asked
    /// ahead waits while another worker has nothing to run. Jobs go out
    /// lowest id first, only once the consumers listen, and never to a
    /// stuck worker; after the study ended every request gets "shutdown".
    pub(super) fn next_reply(&mut self, now: Instant) -> Option<(Waiting<R>, WorkReply)> {
        let finished = self.finished.is_some();
        let index = (0..self.waiting.len())
            .filter(|&i| {
                finished
                    || !self
                        .book
                        .is_stuck(self.waiting[i].worker.node_id, now, self.lease_timeout)
            })
            .min_by_key(|&i| self.book.held_by(self.waiting[i].worker.node_id))?;
        if finished {
            return self.waiting.remove(index).map(|w| (w, shutdown_reply()));
        }
        if !self.consumers_ready {
            return None;
        }
        let job_id = self.book.take_pending()?;
        let Some(waiting) = self.waiting.remove(index) else {
            self.book.pending.insert(job_id);
            return None;
        };
        self.book.lease(job_id, waiting.worker.node_id, now);
        self.workers_seen.insert(waiting.worker.node_id);
        let reply = WorkReply {
            kind: reply_kind::JOB,
            stage: 0,
            job_id,
            case: self.book.wire(job_id),
        };
        Some((waiting, reply))
    }

    #[cfg(feature = "cluster")]
    /// A remote host (a relay, node id `node`) pulls up to `want` jobs at
    /// once: each gets a lease on the host, lowest id first, under the
    /// rules of [`next_reply`](Self::next_reply) (consumers listening, the
    /// host not stuck, the study not over).
    pub(super) fn lease_batch(
        &mut self,
        node: u128,
        want: usize,
        now: Instant,
    ) -> Vec<(u64, CaseWire)> {
        if self.finished.is_some()
            || !self.consumers_ready
            || self.book.is_stuck(node, now, self.lease_timeout)
        {
            return Vec::new();
        }
        let mut batch = Vec::new();
        while batch.len() < want {
            let Some(job_id) = self.book.take_pending() else {
                break;
            };
            self.book.lease(job_id, node, now);
            batch.push((job_id, self.book.wire(job_id)));
        }
        if !batch.is_empty() {
            self.workers_seen.insert(node);
        }
        batch
    }

    #[cfg(feature = "cluster")]
    /// A relay received `jobs` from its study: they are pending here, with
    /// their cases as the study encoded them. A job in flight here (leased
    /// to this host again) is left as it is; a job done here runs again,
    /// since its study has not taken the result (it counted it as a failed
    /// attempt, or it was lost on the way).
    pub(super) fn add_remote_jobs(&mut self, jobs: Vec<(u64, CaseWire)>) {
        for (id, wire) in jobs {
            if self.book.open.contains_key(&id) {
                continue;
            }
            self.book.done.forget(id);
            // The case is decoded only for error messages; a worker rejects
            // a case it cannot read as invalid input.
            let case = railopt_messages::convert::case::decode_case(&wire).unwrap_or_default();
            let job = PlannedJob {
                id,
                stage: serde_json::Value::Null,
                factors: Default::default(),
                case,
            };
            self.book.planned += 1;
            self.book.add_wired(job, wire, study_stage::JOBS);
        }
    }

    #[cfg(feature = "cluster")]
    /// Jobs not done yet: pending or leased.
    pub(super) fn outstanding(&self) -> usize {
        self.book.pending_count() as usize + self.book.leases.len()
    }

    #[cfg(feature = "cluster")]
    /// How the study ended, once it did: `Some(true)` completed,
    /// `Some(false)` failed.
    pub(super) fn finished_ok(&self) -> Option<bool> {
        self.finished.as_ref().map(|f| f.outcome.is_ok())
    }

    /// Whether the study has ended (completed or failed).
    pub(super) fn has_ended(&self) -> bool {
        self.finished.is_some()
    }

    /// `reply` could not be sent: its job is pending again.
    pub(super) fn on_reply_lost(&mut self, reply: &WorkReply) {
        if reply.kind == reply_kind::JOB {
            self.book.release(reply.job_id);
            if !self.book.done.contains(reply.job_id) {
                self.book.pending.insert(reply.job_id);
            }
        }
    }

    /// Whether the consumers are to be woken for the results published
    /// since they last were. Asked after dispatch, so that "nothing
    /// outstanding" means a set may be complete, not just that the next job
    /// has not gone out yet.
    pub(super) fn consumers_due(&mut self, now: Instant) -> bool {
        let due = self.wake_batch.due(self.book.leases.is_empty(), now);
        if due {
            self.wake_batch = WakeBatch::default();
        }
        due
    }

    /// How the planner ends, once the study ended and every worker left
    /// (`work_clients` is 0) or the grace for their goodbyes is over;
    /// `None` while it runs on.
    pub(super) fn end(
        &self,
        work_clients: usize,
        now: Instant,
    ) -> Option<Result<(), PlannerError>> {
        let finished = self.finished.as_ref()?;
        if work_clients > 0 && now.duration_since(finished.at) <= msg::SHUTDOWN_GRACE {
            return None;
        }
        Some(finished.outcome.clone().map_err(PlannerError::StudyFailed))
    }

    /// The planner stops with `outcome`: what is left to send and write.
    pub(super) fn stop(&mut self, outcome: &Result<(), PlannerError>) -> Stop<R> {
        let status = outcome.as_ref().err().map(|error| {
            self.status.state = study_state::FAILED;
            self.status.message = wire_text(&error.to_string());
            self.status()
        });
        Stop {
            status,
            farewell: self.waiting.drain(..).collect(),
            journal: self.journal.flush(),
        }
    }

    /// What the planner did.
    pub(super) fn into_summary(self) -> PlannerSummary {
        PlannerSummary {
            results: self.book.results.unwrap_or_default(),
            workers: self.workers_seen.len(),
            ..self.summary
        }
    }
}

/// A job's wire form: its case and its factor values. A job's factors
/// come from a study plan, whose points fit the wire by construction
/// (`railopt_messages::convert::case` asserts at compile time that a
/// study's control and noise factors together fit a case), so the case
/// alone is sent only for jobs without factors.
fn wire_of(job: &PlannedJob) -> CaseWire {
    let values = job.factors.numbers();
    encode_job_case(&job.case, &values).unwrap_or_else(|_| encode_case(&job.case))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    use railopt_messages::{RunOutputs, status};

    fn jobs(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
        PlannedJob::stand_ins(range)
    }

    /// A fixed plan that counts how often phase two is asked for. Its
    /// first two jobs are training, the rest of phase one hold-out, phase
    /// two candidate validation.
    struct CountingPlan {
        first: Vec<PlannedJob>,
        second: Vec<PlannedJob>,
        /// Phase two's jobs made on demand, after `second`.
        generated: std::ops::Range<u64>,
        /// How many generated jobs were made.
        made: Cell<usize>,
        phase_two_calls: Cell<usize>,
        /// What the plan predicts of phase two before the decision.
        predicted_two: usize,
        /// What a complete result holds.
        rule: Option<ResultRule>,
    }

    impl CountingPlan {
        fn new(first: std::ops::Range<u64>, second: std::ops::Range<u64>) -> Self {
            let end = second.end;
            Self {
                first: jobs(first),
                second: jobs(second),
                generated: end..end,
                made: Cell::new(0),
                phase_two_calls: Cell::new(0),
                predicted_two: 0,
                rule: None,
            }
        }

        fn generating(mut self, generated: std::ops::Range<u64>) -> Self {
            self.generated = generated;
            self
        }
    }

    impl JobPlan for CountingPlan {
        fn phase_one(&self) -> Vec<PlannedJob> {
            self.first.clone()
        }
        fn phase_two(&self, _decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
            self.phase_two_calls.set(self.phase_two_calls.get() + 1);
            let generated = &self.generated;
            Ok(PhaseJobs {
                listed: self.second.clone(),
                generated: (!generated.is_empty()).then(|| GeneratedJobs {
                    ids: generated.clone(),
                    stage_code: study_stage::MONTE_CARLO,
                    make: Box::new(move |id| {
                        self.made.set(self.made.get() + 1);
                        (self.generated.contains(&id))
                            .then(|| jobs(id..id + 1).pop())
                            .flatten()
                    }),
                }),
            })
        }
        fn planned_phase_two_jobs(&self) -> usize {
            self.predicted_two
        }
        fn result_rule(&self) -> Option<ResultRule> {
            self.rule.clone()
        }
        fn stage_code(&self, job: &PlannedJob) -> u32 {
            match job.id {
                0 | 1 => study_stage::TRAINING,
                id if id < self.first.len() as u64 => study_stage::HOLDOUT,
                _ => study_stage::CANDIDATE_VALIDATION,
            }
        }
    }

    fn planner<'p>(plan: &'p dyn JobPlan, options: &PlannerOptions) -> Planner<'p, &'static str> {
        Planner::new(plan, options, BTreeMap::new()).expect("a plan without a journal")
    }

    fn request(node: u128) -> WorkRequest {
        WorkRequest {
            node_id: node,
            listener_id: node + 1000,
            pid: 0,
            jobs_done: 0,
        }
    }

    fn result(job_id: u64, node: u128) -> JobResult {
        JobResult {
            worker_node_id: node,
            job_id,
            elapsed_ns: 1_000,
            status: status::OK,
            reserved: 0,
            outputs: RunOutputs {
                w: 2.0 + job_id as f64,
                ..RunOutputs::default()
            },
            message: Default::default(),
        }
    }

    fn decision() -> DecisionWire {
        let empty = msg::CandidateWire {
            name: Default::default(),
            len: 0,
            reserved: 0,
            control: [0.0; msg::CONTROL_CAPACITY],
        };
        DecisionWire {
            len: 0,
            reserved: 0,
            candidates: [empty; msg::DECISION_CAPACITY],
        }
    }

    fn completion(ok: bool, message: &str) -> Completion {
        Completion {
            ok: u32::from(ok),
            reserved: 0,
            message: wire_text(message),
        }
    }

    /// What `next_reply` answered: which request, and the job or 0 for
    /// "shutdown".
    fn next(
        planner: &mut Planner<'_, &'static str>,
        now: Instant,
    ) -> Option<(&'static str, u32, u64)> {
        planner
            .next_reply(now)
            .map(|(waiting, reply)| (waiting.handle, reply.kind, reply.job_id))
    }

    fn ask(
        planner: &mut Planner<'_, &'static str>,
        handle: &'static str,
        node: u128,
        now: Instant,
    ) -> Option<(&'static str, u32, u64)> {
        planner.on_request(handle, request(node));
        next(planner, now)
    }

    /// `node` delivers job `job_id`'s result, holding its lease: leased to
    /// it first where nobody holds the job (the tests that are not about
    /// leases hand out jobs by id, not through requests).
    fn deliver(
        planner: &mut Planner<'_, &'static str>,
        job_id: u64,
        node: u128,
        now: Instant,
    ) -> Verdict {
        if !planner.book.leases.contains_key(&job_id) && planner.book.open.contains_key(&job_id) {
            planner.book.lease(job_id, node, now);
        }
        planner.on_result(result(job_id, node), now)
    }

    fn journaled(verdict: Verdict) -> Vec<u64> {
        match verdict {
            Verdict::Accepted { journal } => journal.iter().map(|r| r.job_id).collect(),
            other => panic!("expected an accepted result, got {other:?}"),
        }
    }

    /// The decision arrives: the ids of the replayed results to publish.
    fn replayed_at_decision(planner: &mut Planner<'_, &'static str>, now: Instant) -> Vec<u64> {
        planner.on_decision(&decision(), now).expect("plans")
    }

    const JOB: u32 = reply_kind::JOB;
    const SHUT: u32 = reply_kind::SHUTDOWN;

    #[test]
    fn a_result_for_a_job_outside_the_plan_is_dropped_as_foreign() {
        let plan = CountingPlan::new(0..3, 3..4);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        // Job 3 exists only once phase two is planned.
        for job in [3, 99] {
            assert_eq!(deliver(&mut p, job, 1, now), Verdict::Foreign);
        }
        assert_eq!(p.status().done, 0);
        assert_eq!(p.status().duplicates, 0);
        assert!(!p.consumers_due(now), "nothing to announce");
        assert!(p.into_summary().results.is_empty());
    }

    #[test]
    fn a_second_result_for_a_job_is_a_duplicate_counted_and_neither_published_nor_journaled() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(journaled(deliver(&mut p, 0, 1, now)), [0]);
        assert_eq!(deliver(&mut p, 0, 2, now), Verdict::Duplicate);
        assert_eq!(deliver(&mut p, 0, 1, now), Verdict::Duplicate);
        let status = p.status();
        assert_eq!((status.done, status.duplicates), (1, 2));
        let summary = p.into_summary();
        assert_eq!(summary.duplicates, 2);
        assert_eq!(
            summary.results[&0].worker_node_id, 1,
            "the first result counts"
        );
    }

    #[test]
    fn a_lease_of_a_dead_node_is_requeued_once_and_handed_to_the_next_request() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let t0 = Instant::now();
        assert_eq!(ask(&mut p, "a1", 10, t0), Some(("a1", JOB, 0)));
        assert_eq!(ask(&mut p, "a2", 10, t0), Some(("a2", JOB, 1)));
        // Node 10 is gone while it still asks (a request sent before it died).
        p.on_request("a3", request(10));
        let alive: HashSet<u128> = [20].into_iter().collect();
        assert_eq!(p.on_scan(&alive, t0).requeued, 2);
        assert_eq!(p.on_scan(&alive, t0).requeued, 2, "a lease is voided once");
        // The dead node's request is forgotten; the next one gets the
        // lowest re-queued job.
        assert_eq!(ask(&mut p, "b1", 20, t0), Some(("b1", JOB, 0)));
        assert_eq!(ask(&mut p, "b2", 20, t0), Some(("b2", JOB, 1)));
        assert_eq!(ask(&mut p, "b3", 20, t0), Some(("b3", JOB, 2)));
        assert_eq!(ask(&mut p, "b4", 20, t0), None, "nothing left");
        let summary = p.into_summary();
        assert_eq!((summary.requeued, summary.expired), (2, 0));
    }

    /// A planner of `plan` whose leases are presumed stuck after a second.
    fn one_second_leases(plan: &CountingPlan) -> Planner<'_, &'static str> {
        let options = PlannerOptions {
            lease_timeout: Duration::from_secs(1),
            ..PlannerOptions::default()
        };
        planner(plan, &options)
    }

    #[test]
    fn a_stuck_worker_gets_no_job_until_it_delivers() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = one_second_leases(&plan);
        let t0 = Instant::now();
        let late = t0 + Duration::from_secs(5);
        assert_eq!(ask(&mut p, "a1", 10, t0), Some(("a1", JOB, 0)));
        let alive: HashSet<u128> = [10, 20].into_iter().collect();
        let status = p.on_scan(&alive, late);
        assert_eq!(status.requeued, 1, "the expired job is pending again");
        // Node 10 is alive but sat on its job: it asks, and gets nothing.
        assert_eq!(ask(&mut p, "a2", 10, late), None);
        // Another worker gets the expired job, the stuck one still waits.
        assert_eq!(ask(&mut p, "b1", 20, late), Some(("b1", JOB, 0)));
        assert_eq!(next(&mut p, late), None, "a2 still waits");
        // Its late result is the first for job 0: accepted, and it is
        // served again.
        assert_eq!(journaled(deliver(&mut p, 0, 10, late)), [0]);
        assert_eq!(next(&mut p, late), Some(("a2", JOB, 1)));
        assert_eq!(deliver(&mut p, 0, 20, late), Verdict::Duplicate);
        let summary = p.into_summary();
        assert_eq!((summary.expired, summary.requeued), (1, 1));
    }

    #[test]
    fn a_stuck_worker_that_never_delivers_is_served_again_after_another_stuck_limit() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = one_second_leases(&plan);
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        assert_eq!(ask(&mut p, "a1", 10, t0), Some(("a1", JOB, 0)));
        let alive: HashSet<u128> = [10].into_iter().collect();
        // Expired at 1.5 s (limit 1 s): stuck from then on.
        assert_eq!(p.on_scan(&alive, at(1.5)).requeued, 1);
        assert_eq!(ask(&mut p, "a2", 10, at(1.5)), None);
        assert_eq!(next(&mut p, at(2.5)), None, "within a limit of the mark");
        // Its job was lost, not slow: a limit after the mark it runs again,
        // the lowest pending job first.
        assert_eq!(next(&mut p, at(2.6)), Some(("a2", JOB, 0)));
        // Sitting on that one too marks it again, from the new expiry.
        assert_eq!(p.on_scan(&alive, at(4.0)).requeued, 2);
        assert_eq!(ask(&mut p, "a3", 10, at(4.5)), None);
        assert_eq!(next(&mut p, at(5.1)), Some(("a3", JOB, 0)));
        assert_eq!(p.into_summary().expired, 2);
    }

    #[test]
    fn phase_two_is_planned_once_even_if_two_decisions_arrive() {
        let plan = CountingPlan::new(0..2, 2..5);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!((p.status().phase, p.status().total), (1, 2));
        assert!(p.on_decision(&decision(), now).expect("plans").is_empty());
        assert!(p.on_decision(&decision(), now).expect("ignored").is_empty());
        assert_eq!(plan.phase_two_calls.get(), 1);
        assert_eq!((p.status().phase, p.status().total), (2, 5));
        let handed: Vec<_> = (0..6).map(|_| ask(&mut p, "w", 10, now)).collect();
        let jobs: Vec<u64> = handed.iter().flatten().map(|(_, _, job)| *job).collect();
        assert_eq!(jobs, [0, 1, 2, 3, 4], "each job handed out once");
    }

    #[test]
    fn the_total_counts_the_predicted_phase_two_until_the_decision_corrects_it() {
        // Three candidates were expected; two coincided, so phase two is
        // smaller than predicted.
        let plan = CountingPlan {
            predicted_two: 3,
            ..CountingPlan::new(0..3, 3..5)
        };
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(p.status().total, 6, "the predicted total from the start");
        for job in 0..3 {
            deliver(&mut p, job, 10, now);
        }
        assert_eq!((p.status().done, p.status().total), (3, 6));
        p.on_decision(&decision(), now).expect("plans");
        assert_eq!((p.status().done, p.status().total), (3, 5));
    }

    #[test]
    fn the_stage_is_the_lowest_unfinished_jobs_and_each_change_is_announced_once() {
        let plan = CountingPlan::new(0..3, 3..5);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        let stage = |p: &mut Planner<'_, &'static str>| p.stage_change().map(|s| s.stage);
        assert_eq!(stage(&mut p), Some(study_stage::TRAINING));
        assert_eq!(stage(&mut p), None, "announced once");
        assert_eq!(ask(&mut p, "a1", 10, now), Some(("a1", JOB, 0)));
        assert_eq!(ask(&mut p, "a2", 10, now), Some(("a2", JOB, 1)));
        assert_eq!(ask(&mut p, "b1", 20, now), Some(("b1", JOB, 2)));
        deliver(&mut p, 1, 10, now);
        deliver(&mut p, 2, 20, now);
        assert_eq!(stage(&mut p), None, "job 0 is still out: still training");
        deliver(&mut p, 0, 10, now);
        assert_eq!(
            stage(&mut p),
            Some(study_stage::DECISION),
            "phase one is done; the decision is awaited"
        );
        p.on_decision(&decision(), now).expect("plans");
        assert_eq!(stage(&mut p), Some(study_stage::CANDIDATE_VALIDATION));
        assert_eq!(p.status().phase, 2);
        deliver(&mut p, 3, 10, now);
        assert_eq!(stage(&mut p), None);
        deliver(&mut p, 4, 10, now);
        assert_eq!(stage(&mut p), Some(study_stage::REPORT));
        // A scan's status counts as announced.
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let alive = HashSet::new();
        assert_eq!(p.on_scan(&alive, now).stage, study_stage::TRAINING);
        assert_eq!(stage(&mut p), None);
        deliver(&mut p, 0, 10, now);
        deliver(&mut p, 1, 10, now);
        assert_eq!(stage(&mut p), Some(study_stage::HOLDOUT));
    }

    #[test]
    fn after_completion_every_request_gets_shutdown() {
        let plan = CountingPlan::new(0..4, 0..0);
        let mut p = one_second_leases(&plan);
        let t0 = Instant::now();
        assert_eq!(ask(&mut p, "a1", 10, t0), Some(("a1", JOB, 0)));
        let alive: HashSet<u128> = [10, 20].into_iter().collect();
        p.on_scan(&alive, t0 + Duration::from_secs(5));
        p.on_request("a2", request(10)); // stuck
        p.on_request("b1", request(20));
        let status = p
            .on_completion(&completion(true, ""), t0)
            .expect("the first completion is announced");
        assert_eq!(status.state, study_state::FINISHED);
        assert!(p.on_completion(&completion(false, "late"), t0).is_none());
        // Pending jobs stay pending: even the stuck worker is told to stop.
        let mut replies = vec![next(&mut p, t0), next(&mut p, t0)];
        replies.sort();
        assert_eq!(replies, [Some(("a2", SHUT, 0)), Some(("b1", SHUT, 0))]);
        assert_eq!(ask(&mut p, "c1", 30, t0), Some(("c1", SHUT, 0)));
        // The planner ends once every worker left, or after the grace.
        assert!(p.end(2, t0).is_none());
        assert!(matches!(p.end(0, t0), Some(Ok(()))));
        assert!(matches!(
            p.end(2, t0 + msg::SHUTDOWN_GRACE + Duration::from_millis(1)),
            Some(Ok(()))
        ));
    }

    #[test]
    fn a_failed_completion_ends_the_planner_with_the_analyzers_message() {
        let plan = CountingPlan::new(0..1, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert!(p.end(0, now).is_none(), "running");
        let status = p
            .on_completion(&completion(false, "the fit failed"), now)
            .expect("announced");
        assert_eq!(status.state, study_state::FAILED);
        assert_eq!(text_of(&status.message), "the fit failed");
        assert!(matches!(
            p.end(0, now),
            Some(Err(PlannerError::StudyFailed(m))) if m == "the fit failed"
        ));
    }

    #[test]
    fn replayed_journal_records_are_published_once_the_consumers_listen_and_never_dispatched() {
        let plan = CountingPlan::new(0..4, 4..6);
        let record = |id: u64| JournalRecord::new(&jobs(id..id + 1)[0], &result(id, 7));
        // From a journal file, as a resumed study reads it: job 2's first
        // line did not finish, its second did; job 1's last line failed.
        let dir = std::env::temp_dir().join(format!("railopt-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("runs.jsonl");
        let failed = |id: u64| {
            let mut line = record(id);
            line.status = "failed".into();
            line.outputs = None;
            line
        };
        let mut journal = super::super::journal::Journal::open(&path, false).expect("opens");
        journal
            .append(&[
                record(0),
                record(1),
                failed(2),
                record(2),
                failed(1),
                record(4),
            ])
            .expect("writes");
        drop(journal);
        let replay = JournalReplay::open(&path).expect("indexes");
        assert_eq!(replay.len(), 3);
        let options = PlannerOptions {
            consumers: 2,
            ..PlannerOptions::default()
        };
        let mut p: Planner<'_, &'static str> =
            Planner::new(&plan, &options, replay).expect("matching journal");
        let now = Instant::now();
        assert_eq!((p.status().replayed, p.status().done), (2, 2));
        // Not before both consumers listen: neither a replay nor a job.
        assert!(p.on_consumers(1, now).is_empty());
        assert!(!p.accepts_results());
        assert_eq!(ask(&mut p, "w1", 10, now), None);
        let replayed = p.on_consumers(2, now);
        assert_eq!(replayed, [0, 2]);
        for id in replayed {
            let published = p.replayed_result(id).expect("reads its line again");
            let expected = record(id).to_result().expect("fits");
            assert_eq!(
                (published.job_id, published.outputs.w.to_bits()),
                (id, expected.outputs.w.to_bits())
            );
        }
        assert!(
            p.replayed_result(0).is_err(),
            "published once, then forgotten"
        );
        assert!(p.on_consumers(2, now).is_empty(), "replayed once");
        assert!(p.accepts_results());
        assert_eq!(next(&mut p, now), Some(("w1", JOB, 1)));
        assert_eq!(ask(&mut p, "w2", 10, now), Some(("w2", JOB, 3)));
        assert_eq!(ask(&mut p, "w3", 10, now), None);
        // A result for a replayed job is a duplicate; the journal skips
        // the lines it holds already.
        assert_eq!(deliver(&mut p, 2, 10, now), Verdict::Duplicate);
        assert_eq!(journaled(deliver(&mut p, 3, 10, now)), Vec::<u64>::new());
        assert_eq!(journaled(deliver(&mut p, 1, 10, now)), [1, 3]);
        // Phase two: job 4 is replayed, only job 5 runs.
        let replayed = replayed_at_decision(&mut p, now);
        assert_eq!(replayed, [4]);
        assert_eq!(p.replayed_result(4).expect("reads").outputs.w, 6.0);
        assert_eq!(next(&mut p, now), Some(("w3", JOB, 5)));
        assert_eq!(journaled(deliver(&mut p, 5, 10, now)), [5]);
        assert_eq!(p.into_summary().replayed, 3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_result_from_a_node_without_the_lease_is_dropped_and_counted() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a", 1, now), Some(("a", JOB, 0)));
        // Job 0 is node 1's; job 1 is pending, leased to nobody.
        for (job, node) in [(0, 2), (1, 1), (1, 2)] {
            assert_eq!(
                p.on_result(result(job, node), now),
                Verdict::NotLeased,
                "job {job} from node {node}"
            );
        }
        assert_eq!(p.status().done, 0);
        assert_eq!(p.status().not_leased, 3);
        // The holder's own result goes through; the job is then handed to
        // nobody else.
        assert_eq!(journaled(p.on_result(result(0, 1), now)), [0]);
        assert_eq!(ask(&mut p, "b", 2, now), Some(("b", JOB, 1)));
        assert_eq!(p.on_result(result(1, 1), now), Verdict::NotLeased);
        assert_eq!(journaled(p.on_result(result(1, 2), now)), [1]);
        let summary = p.into_summary();
        assert_eq!(summary.not_leased, 4);
        assert_eq!(summary.results[&0].worker_node_id, 1);
        assert_eq!(summary.results[&1].worker_node_id, 2);
    }

    #[test]
    fn the_late_result_of_a_node_thought_gone_is_accepted_once() {
        let plan = CountingPlan::new(0..2, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a", 1, now), Some(("a", JOB, 0)));
        // Node 1 is thought gone: its job goes to node 2.
        let alive: HashSet<u128> = [2].into_iter().collect();
        assert_eq!(p.on_scan(&alive, now).requeued, 1);
        assert_eq!(ask(&mut p, "b", 2, now), Some(("b", JOB, 0)));
        // Node 1 was only slow: its late result is the job's, once.
        assert_eq!(journaled(p.on_result(result(0, 1), now)), [0]);
        assert_eq!(p.on_result(result(0, 2), now), Verdict::Duplicate);
        assert_eq!(p.on_result(result(0, 1), now), Verdict::Duplicate);
        // A node that never held job 1 gets nothing in through it.
        assert_eq!(p.on_result(result(1, 3), now), Verdict::NotLeased);
        let summary = p.into_summary();
        assert_eq!(summary.results[&0].worker_node_id, 1);
        assert_eq!((summary.duplicates, summary.not_leased), (2, 1));
    }

    #[test]
    fn a_former_holder_is_forgotten_once_its_job_is_done() {
        let plan = CountingPlan::new(0..1, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a", 1, now), Some(("a", JOB, 0)));
        p.on_scan(&HashSet::new(), now);
        assert_eq!(p.book.former_holders.get(&0), Some(&vec![1]));
        assert!(matches!(
            p.on_result(result(0, 1), now),
            Verdict::Accepted { .. }
        ));
        assert!(p.book.former_holders.is_empty());
    }

    #[test]
    fn generated_jobs_are_made_only_as_they_go_out_and_forgotten_once_done() {
        // Phase two: job 2 listed, then a million generated jobs.
        let plan = CountingPlan::new(0..2, 2..3).generating(3..1_000_003);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        for (handle, job) in [("a", 0), ("b", 1)] {
            assert_eq!(ask(&mut p, handle, 10, now), Some((handle, JOB, job)));
        }
        assert!(p.on_decision(&decision(), now).expect("plans").is_empty());
        assert_eq!(plan.made.get(), 0, "nothing made before it goes out");
        assert_eq!(p.status().total, 1_000_003);
        assert_eq!(p.status().stage, study_stage::TRAINING);
        // Lowest id first: the listed job, then the generated ones in order.
        assert_eq!(ask(&mut p, "c", 10, now), Some(("c", JOB, 2)));
        assert_eq!(ask(&mut p, "d", 11, now), Some(("d", JOB, 3)));
        assert_eq!(ask(&mut p, "e", 12, now), Some(("e", JOB, 4)));
        assert_eq!(plan.made.get(), 2);
        // A generated job's case is the one the plan makes for its id.
        let mut handed = None;
        p.on_request("f", request(13));
        if let Some((_, reply)) = p.next_reply(now) {
            handed = railopt_messages::convert::case::decode_case(&reply.case).ok();
        }
        assert_eq!(handed, Some(jobs(5..6).remove(0).case));
        for (job, holder) in [(0, 10), (1, 10), (2, 10), (4, 12), (3, 11), (5, 13)] {
            assert!(matches!(
                deliver(&mut p, job, holder, now),
                Verdict::Accepted { .. }
            ));
        }
        assert_eq!(p.status().done, 6);
        assert_eq!(p.status().stage, study_stage::MONTE_CARLO);
        assert_eq!(deliver(&mut p, 4, 10, now), Verdict::Duplicate);
        assert_eq!(deliver(&mut p, 9, 10, now), Verdict::Foreign, "not out");
        // What is kept is the jobs in flight: none now.
        assert!(p.book.open.is_empty() && p.book.done.above.is_empty());
        assert_eq!(p.book.done.below, 6);
    }

    #[test]
    fn a_lost_generated_job_goes_out_again_before_the_next_is_made() {
        let plan = CountingPlan::new(0..0, 0..0).generating(0..5);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        p.on_decision(&decision(), now).expect("plans");
        assert_eq!(ask(&mut p, "a", 10, now), Some(("a", JOB, 0)));
        assert_eq!(ask(&mut p, "b", 11, now), Some(("b", JOB, 1)));
        let alive: HashSet<u128> = [11].into();
        assert_eq!(p.on_scan(&alive, now).requeued, 1);
        assert_eq!(ask(&mut p, "c", 11, now), Some(("c", JOB, 0)));
        assert_eq!(ask(&mut p, "d", 11, now), Some(("d", JOB, 2)));
        assert_eq!(plan.made.get(), 3, "job 0 was made once");
        // The journal waits for job 0, then takes everything below the
        // lowest unfinished job.
        assert!(journaled(deliver(&mut p, 1, 11, now)).is_empty());
        assert_eq!(journaled(deliver(&mut p, 0, 11, now)), [0, 1]);
    }

    #[test]
    fn replayed_generated_jobs_are_checked_against_the_plan_and_skipped() {
        let plan = CountingPlan::new(0..1, 0..0).generating(1..5);
        let record = |id: u64| (id, JournalRecord::new(&jobs(id..id + 1)[0], &result(id, 7)));
        let replay: BTreeMap<u64, JournalRecord> = [record(0), record(2), record(3)].into();
        let mut p: Planner<'_, &'static str> =
            Planner::new(&plan, &PlannerOptions::default(), replay).expect("matching journal");
        let now = Instant::now();
        let replayed = replayed_at_decision(&mut p, now);
        assert_eq!(replayed, [0, 2, 3]);
        assert_eq!(p.status().done, 3);
        assert_eq!(ask(&mut p, "a", 10, now), Some(("a", JOB, 1)));
        assert_eq!(ask(&mut p, "b", 10, now), Some(("b", JOB, 4)));
        assert_eq!(ask(&mut p, "c", 10, now), None);
        assert_eq!(journaled(deliver(&mut p, 4, 10, now)), Vec::<u64>::new());
        assert_eq!(journaled(deliver(&mut p, 1, 10, now)), [1, 4]);

        // A journal line that the plan would make otherwise is refused.
        let mut other = jobs(3..4).remove(0);
        other.case.suspension.kpz_kn_per_m = 1.0;
        let replay: BTreeMap<u64, JournalRecord> =
            [(3, JournalRecord::new(&other, &result(3, 7)))].into();
        let mut p: Planner<'_, ()> =
            Planner::new(&plan, &PlannerOptions::default(), replay).expect("phase one matches");
        assert!(matches!(
            p.on_decision(&decision(), now),
            Err(PlannerError::Journal { .. })
        ));
    }

    #[test]
    fn done_ids_keep_a_watermark_and_only_what_finished_above_it() {
        let mut done = DoneIds::default();
        for id in [2, 0, 5, 0] {
            done.insert(id);
        }
        assert_eq!((done.len(), done.below), (3, 1));
        assert!(done.contains(0) && done.contains(2) && !done.contains(1));
        done.insert(1);
        assert_eq!((done.below, done.above.len()), (3, 1), "5 is still above");
        assert!(done.contains(5) && !done.contains(4) && !done.contains(3));
    }

    #[test]
    fn a_journal_from_another_config_is_refused() {
        let plan = CountingPlan::new(0..2, 0..0);
        let mut other = jobs(1..2).remove(0);
        other.case.suspension.kpz_kn_per_m = 1.0;
        let replay: BTreeMap<u64, JournalRecord> =
            [(1, JournalRecord::new(&other, &result(1, 7)))].into();
        let refused = Planner::<'_, ()>::new(&plan, &PlannerOptions::default(), replay);
        assert!(matches!(refused, Err(PlannerError::Journal { .. })));
    }

    #[test]
    fn a_journal_run_by_another_simulator_is_refused() {
        let plan = CountingPlan::new(0..2, 0..0);
        let job = jobs(1..2).remove(0);
        let mut record = JournalRecord::new(&job, &result(1, 7));
        record.command = vec!["python3".into(), "/m/model.py".into()];
        let replay: BTreeMap<u64, JournalRecord> = [(1, record)].into();
        let refused = Planner::<'_, ()>::new(&plan, &PlannerOptions::default(), replay);
        let Err(PlannerError::Journal { reason, .. }) = refused else {
            panic!("a journal of an external model resumed with the built-in one");
        };
        assert!(reason.contains("python3 /m/model.py"), "{reason}");
        assert!(reason.contains("the built-in model"), "{reason}");
    }

    #[test]
    fn a_failed_job_stops_the_study_unjournaled_and_runs_again_on_resume() {
        let plan = CountingPlan::new(0..3, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a", 10, now), Some(("a", JOB, 0)));
        assert_eq!(ask(&mut p, "b", 20, now), Some(("b", JOB, 1)));
        assert_eq!(journaled(deliver(&mut p, 0, 10, now)), [0]);
        let failed = JobResult {
            status: status::FAILED,
            message: wire_text("the model ended (exit status 3) before answering"),
            ..result(1, 20)
        };
        assert_eq!(p.on_result(failed, now), Verdict::Failed);
        let status = p.status();
        assert_eq!(status.state, study_state::FAILED);
        let message = text_of(&status.message);
        assert!(message.starts_with("job 1 (n 1; Kpz 901 kN/m"), "{message}");
        assert!(
            message.ends_with("exit status 3) before answering"),
            "{message}"
        );
        // Every request now gets "shutdown"; the planner ends with the message.
        assert_eq!(ask(&mut p, "c", 10, now), Some(("c", SHUT, 0)));
        assert!(matches!(p.end(0, now), Some(Err(PlannerError::StudyFailed(m))) if m == message));
        assert!(
            p.stop(&Ok(())).journal.is_empty(),
            "the failure is not journaled"
        );

        // A journal line of a failed job (an older journal) is run again.
        let job = jobs(1..2).remove(0);
        let failed_line = JournalRecord::new(
            &job,
            &JobResult {
                status: status::FAILED,
                ..result(1, 20)
            },
        );
        assert!(!failed_line.finished());
        let ok_line = JournalRecord::new(&jobs(0..1).remove(0), &result(0, 10));
        let replay: BTreeMap<u64, JournalRecord> = [(0, ok_line), (1, failed_line)].into();
        let mut resumed = Planner::new(&plan, &PlannerOptions::default(), replay).expect("resumes");
        assert_eq!(ask(&mut resumed, "d", 10, now), Some(("d", JOB, 1)));
        assert_eq!(resumed.into_summary().replayed, 1);
    }

    #[test]
    fn a_result_lacking_a_needed_output_is_a_failed_attempt_retried_then_fatal() {
        let mut plan = CountingPlan::new(0..2, 0..0);
        plan.rule = Some(ResultRule {
            needs_w: true,
            outputs: vec!["travel_mm".into()],
            attempts: 2,
        });
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        let with_travel = |job_id, node, travel_mm: f64| {
            let outputs = railopt_simulator::ModelOutputs {
                w: 2.0,
                extra: [("travel_mm".to_string(), travel_mm)].into(),
            };
            JobResult {
                outputs: railopt_messages::convert::case::encode_outputs(&outputs).expect("fits"),
                ..result(job_id, node)
            }
        };
        let complete = |job_id, node| with_travel(job_id, node, 12.0);
        assert_eq!(ask(&mut p, "a", 10, now), Some(("a", JOB, 0)));
        assert_eq!(ask(&mut p, "b", 20, now), Some(("b", JOB, 1)));
        assert!(matches!(
            p.on_result(complete(0, 10), now),
            Verdict::Accepted { .. }
        ));

        // Job 1 comes back without `travel_mm`: released and queued again.
        let Verdict::Incomplete { reason } = p.on_result(result(1, 20), now) else {
            panic!("an incomplete result was taken");
        };
        assert!(reason.contains("`travel_mm`"), "{reason}");
        assert_eq!(p.status().done, 1, "not counted as done");
        assert_eq!(ask(&mut p, "b", 20, now), Some(("b", JOB, 1)), "retried");

        // A non-finite output is incomplete too; the second attempt is the
        // last, so the study stops naming the output and the attempts.
        assert_eq!(
            p.on_result(with_travel(1, 20, f64::NAN), now),
            Verdict::Failed
        );
        let message = text_of(&p.status().message);
        assert!(
            message.contains("`travel_mm` is NaN (2 attempts)"),
            "{message}"
        );
        assert_eq!(p.status().incomplete, 1);
        assert_eq!(p.status().state, study_state::FAILED);
        let summary = p.into_summary();
        assert_eq!(summary.incomplete, 1);
        assert_eq!(summary.accepted, 1);
    }

    #[test]
    fn a_complete_retry_is_accepted_and_clears_the_failed_attempts() {
        let mut plan = CountingPlan::new(0..1, 0..0);
        plan.rule = Some(ResultRule {
            needs_w: true,
            outputs: Vec::new(),
            attempts: 2,
        });
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a", 10, now), Some(("a", JOB, 0)));
        let mut infinite = result(0, 10);
        infinite.outputs.w = f64::INFINITY;
        assert!(matches!(
            p.on_result(infinite, now),
            Verdict::Incomplete { reason } if reason.contains("W is inf")
        ));
        // Another worker takes the retry; the first one's late copy of the
        // same job is no longer its lease.
        assert_eq!(ask(&mut p, "b", 20, now), Some(("b", JOB, 0)));
        assert_eq!(p.on_result(result(0, 10), now), Verdict::NotLeased);
        assert_eq!(journaled(p.on_result(result(0, 20), now)), [0]);
        assert!(p.book.incomplete.is_empty());
    }

    #[test]
    fn stages_read_as_words() {
        let stage = serde_json::json!({"stage": "training", "run": 3});
        assert_eq!(stage_text(&stage), "training, run 3");
        assert_eq!(stage_text(&serde_json::json!("sweep")), "\"sweep\"");
    }

    #[test]
    fn the_least_loaded_worker_is_answered_first() {
        let plan = CountingPlan::new(0..4, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a1", 10, now), Some(("a1", JOB, 0)));
        // Node 10 asks ahead before node 20 asks at all.
        p.on_request("a2", request(10));
        p.on_request("b1", request(20));
        assert_eq!(next(&mut p, now), Some(("b1", JOB, 1)));
        assert_eq!(next(&mut p, now), Some(("a2", JOB, 2)));
    }

    #[test]
    fn a_reply_that_could_not_be_sent_puts_its_job_back() {
        let plan = CountingPlan::new(0..2, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        p.on_request("a1", request(10));
        let (_, reply) = p.next_reply(now).expect("a job");
        p.on_reply_lost(&reply);
        assert_eq!(ask(&mut p, "b1", 20, now), Some(("b1", JOB, 0)));
        let alive: HashSet<u128> = [20].into_iter().collect();
        assert_eq!(
            p.on_scan(&alive, now).requeued,
            0,
            "no lease was left on node 10"
        );
    }

    #[test]
    fn the_journal_follows_job_ids_whatever_order_results_arrive_in() {
        let plan = CountingPlan::new(0..5, 5..7);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        let mut lines = Vec::new();
        for job in [3, 1, 0, 4, 2] {
            lines.extend(journaled(deliver(&mut p, job, 10, now)));
        }
        assert_eq!(lines, [0, 1, 2, 3, 4]);
        p.on_decision(&decision(), now).expect("plans");
        assert!(journaled(deliver(&mut p, 6, 10, now)).is_empty());
        assert_eq!(journaled(deliver(&mut p, 5, 10, now)), [5, 6]);
    }

    #[test]
    fn a_stopping_planner_journals_every_accepted_result_and_says_goodbye() {
        let plan = CountingPlan::new(0..5, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a1", 10, now), Some(("a1", JOB, 0)));
        for job in [3, 1, 4] {
            assert!(
                journaled(deliver(&mut p, job, 10, now)).is_empty(),
                "job 0 runs"
            );
        }
        p.on_request("a2", request(10));
        p.on_request("b1", request(20));
        let stop = p.stop(&Err(PlannerError::Interrupted));
        let flushed: Vec<u64> = stop.journal.iter().map(|r| r.job_id).collect();
        assert_eq!(flushed, [1, 3, 4]);
        let status = stop.status.expect("the failure is announced");
        assert_eq!(status.state, study_state::FAILED);
        assert!(text_of(&status.message).contains("interrupted"));
        let farewell: Vec<&str> = stop.farewell.iter().map(|w| w.handle).collect();
        assert_eq!(farewell, ["a2", "b1"]);
        // A clean stop announces nothing more and has nothing left to write.
        let stop = p.stop(&Ok(()));
        assert!(stop.status.is_none() && stop.journal.is_empty() && stop.farewell.is_empty());
    }

    #[test]
    fn consumers_are_woken_at_once_when_no_job_is_outstanding() {
        let plan = CountingPlan::new(0..2, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        assert_eq!(ask(&mut p, "a1", 10, now), Some(("a1", JOB, 0)));
        assert_eq!(ask(&mut p, "a2", 10, now), Some(("a2", JOB, 1)));
        deliver(&mut p, 0, 10, now);
        assert!(!p.consumers_due(now), "job 1 is still out");
        deliver(&mut p, 1, 10, now);
        assert!(p.consumers_due(now), "the set may be complete");
        assert!(!p.consumers_due(now), "woken once");
    }

    fn book_with_leases(leases: &[(u64, u128, Instant)]) -> Book<'static> {
        let mut book = Book::default();
        for &(job, node, since) in leases {
            book.lease(job, node, since);
        }
        book
    }

    #[test]
    fn leases_are_void_when_their_node_is_gone_or_they_outlive_the_stuck_limit() {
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

    #[cfg(feature = "cluster")]
    #[test]
    fn a_host_leases_a_batch_lowest_ids_first_and_loses_it_when_it_is_gone() {
        let plan = CountingPlan::new(0..6, 0..0);
        let options = PlannerOptions {
            consumers: 1,
            ..PlannerOptions::default()
        };
        let mut p = planner(&plan, &options);
        let now = Instant::now();
        assert!(
            p.lease_batch(77, 4, now).is_empty(),
            "not before the consumers listen"
        );
        p.on_consumers(1, now);
        assert_eq!(ask(&mut p, "w1", 10, now), Some(("w1", JOB, 0)));
        let batch: Vec<u64> = p
            .lease_batch(77, 3, now)
            .iter()
            .map(|(id, _)| *id)
            .collect();
        assert_eq!(batch, [1, 2, 3]);
        let wires = p.lease_batch(88, 10, now);
        assert_eq!(wires.len(), 2, "what is left");
        assert_eq!(
            wires[0].1,
            encode_case(&jobs(4..5)[0].case),
            "the case as planned"
        );
        assert_eq!(p.outstanding(), 6);
        // Host 77 vanishes: its three jobs are pending again; a late
        // result of one of them still counts, once.
        let alive: HashSet<u128> = [10, 88].into_iter().collect();
        assert_eq!(p.on_scan(&alive, now).requeued, 3);
        assert!(matches!(
            deliver(&mut p, 2, 77, now),
            Verdict::Accepted { .. }
        ));
        assert_eq!(deliver(&mut p, 2, 77, now), Verdict::Duplicate);
        let again: Vec<u64> = p
            .lease_batch(88, 10, now)
            .iter()
            .map(|(id, _)| *id)
            .collect();
        assert_eq!(again, [1, 3]);
        assert_eq!(p.finished_ok(), None);
        p.on_completion(&completion(true, ""), now);
        assert_eq!(p.finished_ok(), Some(true));
        assert!(
            p.lease_batch(88, 10, now).is_empty(),
            "nothing after the end"
        );
    }

    #[cfg(feature = "cluster")]
    #[test]
    fn a_relay_queues_remote_jobs_with_their_cases_as_sent_and_once() {
        let plan = CountingPlan::new(0..0, 0..0);
        let mut p = planner(&plan, &PlannerOptions::default());
        let now = Instant::now();
        let mut case = encode_case(&jobs(7..8)[0].case);
        case.speed_kmh = 123.456_789;
        p.add_remote_jobs(vec![(7, case), (9, case)]);
        p.add_remote_jobs(vec![(7, CaseWire::default())]);
        assert_eq!(p.outstanding(), 2);
        let Some((_, reply)) = ({
            p.on_request("w", request(10));
            p.next_reply(now)
        }) else {
            panic!("a job for the worker");
        };
        assert_eq!(
            (reply.job_id, reply.case),
            (7, case),
            "the case as the study sent it"
        );
        assert!(matches!(
            deliver(&mut p, 7, 10, now),
            Verdict::Accepted { .. }
        ));
        assert_eq!(p.outstanding(), 1);
    }
}
