//! The planner's IPC side: its ports on the study's services, and the node
//! loop that hands the dispatcher ([`Planner`]) what arrives and sends what
//! it returns. The rules are the dispatcher's; this file only moves
//! messages, in the order one pass of the loop reads top to bottom in
//! [`Session::tick`].

use std::collections::{HashMap, HashSet};
use std::ops::ControlFlow;
use std::sync::atomic::{Ordering, fence};
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{CallbackProgression, EventId, PortFactory, SynchronousMultiplexing};
use iceoryx2::service::Service;
use iceoryx2::service::port_factory::publish_subscribe;
use iceoryx2::service::port_factory::server::ServerCreateError;
use railopt_messages::convert::case::encode_simulator;
use railopt_messages::convert::fit::encode_task;
use railopt_messages::{
    self as msg, Completion, DecisionWire, FitTaskWire, JobResult, SimulatorWire, StudyStatus,
    WorkReply, WorkRequest, event_id, fail,
};

use crate::dispatch::{self, Planner, Verdict};
use crate::journal::{Journal, JournalRecord, JournalReplay};
use crate::{JobPlan, Link, PlannerError, PlannerOptions, PlannerSummary};

/// A worker's request, held until its reply is sent.
type Request<S> = iceoryx2::active_request::ActiveRequest<S, WorkRequest, (), WorkReply, ()>;

/// The listeners the loop sleeps on, apart from the ports the loop's pass
/// uses (the WaitSet holds them while the pass borrows the session).
struct WakeUps<S: Service> {
    /// A request, a result or a consumer's arrival.
    work: Listener<S>,
    /// The analyzer's decision.
    decision: Listener<S>,
    /// The analyzer's completion.
    completion: Listener<S>,
}

/// Every port the planner sends or receives on. Receivers are created
/// before anything can be sent to them.
struct Ports<S: Service> {
    /// The work service (for its client count).
    work: msg::WorkFactory<S>,
    /// Answers workers' requests: the only server of the study.
    server: Server<S, WorkRequest, (), WorkReply, ()>,
    /// Wakes the one worker whose reply was sent.
    reply_notifier: Notifier<S>,
    /// Workers' results (the work event wakes the loop for them).
    results: Subscriber<S, JobResult, ()>,
    /// The accepted service (for its subscriber count).
    accepted_service: publish_subscribe::PortFactory<S, JobResult, ()>,
    /// Accepted results, for the fitter and analyzer.
    accepted: msg::Outbox<S, JobResult>,
    /// The analyzer's decision.
    decisions: Subscriber<S, DecisionWire, ()>,
    /// The analyzer's completion.
    completions: Subscriber<S, Completion, ()>,
    /// The study's progress, latest wins.
    status: msg::Outbox<S, StudyStatus>,
    /// The fitter's task, with history (kept to connect late subscribers).
    fit_task: msg::Outbox<S, FitTaskWire>,
    /// The study's model, with history (kept to connect late workers).
    simulator: msg::Outbox<S, SimulatorWire>,
}

impl<S: Service> Ports<S> {
    fn open(node: &Node<S>) -> Result<(Self, WakeUps<S>), PlannerError> {
        let work = msg::open_work(node)?;
        let server = work
            .server_builder()
            .create()
            .map_err(|error| match error {
                ServerCreateError::ExceedsMaxSupportedServers => PlannerError::AlreadyRunning,
                other => msg::ipc_error(msg::WORK, "creating the server", other).into(),
            })?;
        let work_listener = msg::listener(node, msg::WORK_EVENT)?;
        let decisions = msg::inbox(node, &msg::DECISION_TOPIC)?;
        let completions = msg::inbox(node, &msg::COMPLETE_TOPIC)?;
        let ports = Self {
            reply_notifier: msg::notifier(node, msg::WORK_REPLY_EVENT)?,
            results: msg::reader(node, &msg::RESULTS_TOPIC)?,
            accepted_service: msg::open_pubsub(node, &msg::ACCEPTED_TOPIC)?,
            accepted: msg::outbox(node, &msg::ACCEPTED_TOPIC)?,
            decisions: decisions.subscriber,
            completions: completions.subscriber,
            status: msg::outbox(node, &msg::STATUS_TOPIC)?,
            fit_task: msg::outbox(node, &msg::FIT_TASK_TOPIC)?,
            simulator: msg::outbox(node, &msg::SIMULATOR_TOPIC)?,
            work,
            server,
        };
        let wake_ups = WakeUps {
            work: work_listener,
            decision: decisions.listener,
            completion: completions.listener,
        };
        Ok((ports, wake_ups))
    }

    /// The fitter's task and the study's model, once each, with history: a
    /// fitter or worker started before or after this planner receives them
    /// from the service.
    fn publish_study(&self, plan: &dyn JobPlan) -> Result<(), PlannerError> {
        if let Some(task) = plan.fit_task() {
            let wire = encode_task(&task)?;
            self.fit_task.post_large(&wire)?;
        }
        let simulator = encode_simulator(&plan.simulator())
            .map_err(|e| PlannerError::StudyFailed(e.to_string()))?;
        self.simulator.post(simulator)?;
        Ok(())
    }
}

/// One study's planner at work: its ports, its dispatcher, the network side
/// and the journal.
struct Session<'a, S: Service, L: Link> {
    config: &'a Config,
    options: &'a PlannerOptions,
    ports: Ports<S>,
    planner: Planner<'a, Request<S>>,
    link: &'a mut L,
    journal: Option<Journal>,
    /// A completion read early, while a result was published (see
    /// [`Session::publish_accepted`]).
    early_completion: Option<Completion>,
    /// Reply listeners' keys by listener id, so that a wake-up finds its
    /// worker without a search.
    listener_keys: HashMap<u128, ListenerKey>,
    last_scan: Instant,
}

/// [`run_planner`](crate::run_planner) with the network side `link`.
pub(crate) fn run_linked<S: Service, L: Link>(
    config: &Config,
    plan: &dyn JobPlan,
    options: &PlannerOptions,
    link: &mut L,
) -> Result<PlannerSummary, PlannerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-planner")?;
    let (ports, wake_ups) = Ports::open(&node)?;
    ports.publish_study(plan)?;

    let replay = match (&options.journal, options.resume) {
        (Some(path), true) => JournalReplay::open(path)?,
        _ => JournalReplay::default(),
    };
    let journal = match &options.journal {
        Some(path) => Some(Journal::open(path, options.resume)?),
        None => None,
    };
    let mut session = Session {
        config,
        options,
        planner: Planner::new(plan, options, replay)?,
        ports,
        link,
        journal,
        early_completion: None,
        listener_keys: HashMap::new(),
        last_scan: Instant::now(),
    };
    session.publish_stage_change()?;
    let outcome = msg::run_node_loop(
        &[&wake_ups.work, &wake_ups.decision, &wake_ups.completion],
        msg::LEASE_SCAN_INTERVAL,
        || session.tick(),
    )
    .and_then(|end| end.done_or(PlannerError::Interrupted));
    session.finish(outcome)
}

impl<S: Service, L: Link> Session<'_, S, L> {
    /// One pass of the node loop: everything that arrived, then everything
    /// due. `Break` once the study is over and its workers are gone.
    fn tick(&mut self) -> Result<ControlFlow<()>, PlannerError> {
        self.connect_late_subscribers()?;
        self.replay_to_new_consumers()?;
        self.take_requests()?;
        self.take_results()?;
        self.link.serve(&mut self.planner, Instant::now())?;
        self.take_decisions()?;
        self.take_completions()?;
        self.publish_stage_change()?;
        self.scan_when_due()?;
        self.send_replies();
        if self.planner.consumers_due(Instant::now()) {
            self.ports.accepted.announce()?;
        }
        let clients = self.ports.work.dynamic_config().number_of_clients() + self.link.lingering();
        Ok(match self.planner.end(clients, Instant::now()) {
            Some(outcome) => ControlFlow::Break(outcome?),
            None => ControlFlow::Continue(()),
        })
    }

    /// History reaches a subscriber that connected after the sample was
    /// sent only when its publisher updates its connections.
    fn connect_late_subscribers(&self) -> Result<(), PlannerError> {
        (self.ports.fit_task.publisher.update_connections())
            .map_err(fail(msg::FIT_TASK, "connecting"))?;
        (self.ports.simulator.publisher.update_connections())
            .map_err(fail(msg::SIMULATOR, "connecting"))?;
        Ok(())
    }

    /// A consumer that (re)connected gets the journal's results again.
    fn replay_to_new_consumers(&mut self) -> Result<(), PlannerError> {
        let subscribers = (self.ports.accepted_service.dynamic_config()).number_of_subscribers();
        for id in self.planner.on_consumers(subscribers, Instant::now()) {
            self.publish_replayed(id)?;
        }
        Ok(())
    }

    fn take_requests(&mut self) -> Result<(), PlannerError> {
        while let Some(request) =
            (self.ports.server.receive()).map_err(fail(msg::WORK, "receiving"))?
        {
            let worker = *request.payload();
            self.planner.on_request(request, worker);
        }
        Ok(())
    }

    /// Local workers' results, then the network's.
    fn take_results(&mut self) -> Result<(), PlannerError> {
        if self.planner.accepts_results() {
            while let Some(sample) =
                (self.ports.results.receive()).map_err(fail(msg::RESULTS, "receiving"))?
            {
                let result = *sample;
                drop(sample);
                self.accept(result)?;
            }
        }
        // Hosts get jobs only once the consumers listen, so a result from
        // the network before then is a stranger's.
        for result in self.link.take_results() {
            if self.planner.accepts_results() {
                self.accept(result)?;
            } else {
                railopt_messages::log_line!(
                    "railopt-planner: dropped job {}'s result from the network: no job is out yet",
                    result.job_id
                );
            }
        }
        Ok(())
    }

    /// One accept path for every result, a local worker's or a host's.
    fn accept(&mut self, result: JobResult) -> Result<(), PlannerError> {
        let verdict = self.planner.on_result(result, Instant::now());
        match &verdict {
            Verdict::Accepted { journal } => {
                self.write_journal(journal)?;
                self.publish_accepted(&result)?;
            }
            Verdict::Failed => self.publish_status(&self.planner.status())?,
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
        self.link.on_verdict(&result, &verdict);
        Ok(())
    }

    /// The decision queues phase two, whose journaled jobs replay at once.
    fn take_decisions(&mut self) -> Result<(), PlannerError> {
        while let Some(sample) =
            (self.ports.decisions.receive()).map_err(fail(msg::DECISION, "receiving"))?
        {
            for id in self.planner.on_decision(&sample, Instant::now())? {
                self.publish_replayed(id)?;
            }
        }
        Ok(())
    }

    fn take_completions(&mut self) -> Result<(), PlannerError> {
        if let Some(completion) = self.early_completion.take()
            && let Some(status) = self.planner.on_completion(&completion, Instant::now())
        {
            self.publish_status(&status)?;
        }
        while let Some(sample) =
            (self.ports.completions.receive()).map_err(fail(msg::COMPLETE, "receiving"))?
        {
            if let Some(status) = self.planner.on_completion(&sample, Instant::now()) {
                self.publish_status(&status)?;
            }
        }
        Ok(())
    }

    fn publish_stage_change(&mut self) -> Result<(), PlannerError> {
        match self.planner.stage_change() {
            Some(status) => self.publish_status(&status),
            None => Ok(()),
        }
    }

    /// Lists the domain's nodes, cleans up the dead and re-queues their
    /// jobs; wake-ups come far more often than the scan is worth.
    fn scan_when_due(&mut self) -> Result<(), PlannerError> {
        if self.last_scan.elapsed() < msg::LEASE_SCAN_INTERVAL {
            return Ok(());
        }
        self.last_scan = Instant::now();
        let census = msg::cleanup_dead_nodes::<S>(self.config)?;
        let mut alive: HashSet<u128> = census.alive.into_iter().collect();
        alive.extend(self.link.alive());
        let status = self.planner.on_scan(&alive, self.last_scan);
        self.publish_status(&status)
    }

    /// Answers every waiting request that has a job (or "shutdown"), and
    /// wakes each worker once.
    fn send_replies(&mut self) {
        self.planner
            .forget_waiting(|request| !request.is_connected());
        let mut woken: Vec<u128> = Vec::new();
        while let Some((waiting, reply)) = self.planner.next_reply(Instant::now()) {
            if waiting.handle.send_copy(reply).is_err() {
                self.planner.on_reply_lost(&reply);
                continue;
            }
            let listener_id = waiting.worker.listener_id;
            if !woken.contains(&listener_id) {
                woken.push(listener_id);
                self.wake_worker(listener_id);
            }
            // Dropping the request closes it. A worker that sees it closed
            // must see the reply too, or it drops the request with the job
            // inside: the reply is ordered before.
            fence(Ordering::Release);
            drop(waiting);
        }
    }

    /// Goodbye: waiting workers get "shutdown", everyone learns the end
    /// state, and no accepted result stays out of the journal.
    fn finish(mut self, outcome: Result<(), PlannerError>) -> Result<PlannerSummary, PlannerError> {
        let stop = self.planner.stop(&outcome);
        if let Some(status) = &stop.status {
            let _ = self.publish_status(status);
        }
        for waiting in stop.farewell {
            let _ = waiting.handle.send_copy(dispatch::shutdown_reply());
            self.wake_worker(waiting.worker.listener_id);
        }
        let flushed = self.write_journal(&stop.journal);
        outcome?;
        flushed?;
        Ok(self.planner.into_summary())
    }

    fn write_journal(&mut self, records: &[JournalRecord]) -> Result<(), PlannerError> {
        match self.journal.as_mut() {
            Some(journal) => journal.append(records),
            None => Ok(()),
        }
    }

    fn publish_status(&self, status: &StudyStatus) -> Result<(), PlannerError> {
        self.ports.status.post(*status)?;
        Ok(())
    }

    fn publish_replayed(&mut self, id: u64) -> Result<(), PlannerError> {
        let result = self.planner.replayed_result(id)?;
        self.publish_accepted(&result)
    }

    /// Hands `result` to the consumers; fails when one of them is gone
    /// while the study still needs it.
    fn publish_accepted(&mut self, result: &JobResult) -> Result<(), PlannerError> {
        let receivers = (self.ports.accepted.publisher.send_copy(*result))
            .map_err(fail(msg::ACCEPTED, "publishing"))?;
        // The study is over: consumers may have left already.
        let ended = self.planner.has_ended();
        if receivers >= self.options.consumers || ended || self.early_completion.is_some() {
            return Ok(());
        }
        // The analyzer that ends a study sends its completion and leaves;
        // a result published in between finds it gone. Its completion,
        // still queued (a left publisher's samples stay receivable), says
        // how the study ended: it wins over "a consumer is gone".
        if let Some(sample) =
            (self.ports.completions.receive()).map_err(fail(msg::COMPLETE, "receiving"))?
        {
            self.early_completion = Some(*sample);
            return Ok(());
        }
        Err(PlannerError::StudyFailed(format!(
            "job {}'s result reached {receivers} of {} consumers (fitter, analyzer): one of them is gone",
            result.job_id, self.options.consumers
        )))
    }

    /// Wakes the one worker whose reply listener is `listener_id`.
    fn wake_worker(&mut self, listener_id: u128) {
        let (keys, notifier) = (&mut self.listener_keys, &self.ports.reply_notifier);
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
                let _ = notifier
                    .notify_single_listener_with_custom_event_id(&monofier.listener_key(), id);
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
    }
}
