//! Hosts of a cluster: whole machines that join a study over Zenoh.
//!
//! iceoryx2 stops at the host boundary, so each host keeps its own local
//! pool (its workers in its own iceoryx2 domain) and one relay moves
//! batches across the network:
//!
//! * The study's planner runs a [`Gateway`]: a Zenoh queryable on
//!   [`WORK_KEY`](msg::cluster::WORK_KEY) where hosts pull, and a
//!   liveliness subscriber that tells when a host is gone. To the
//!   dispatcher a host is one more node id holding several leases; a pull
//!   leases a batch ([`Planner::lease_batch`]), its results go through the
//!   same accept path as a local worker's (de-duplicated by job id,
//!   journaled in id order), and a host whose liveliness token vanished is
//!   dropped from the live set, so the next scan re-queues its jobs.
//! * A host runs a relay ([`run_relay`]): the same planner loop in the
//!   host's own domain, serving the unchanged local workers, with its jobs
//!   fed by an upstream thread that pulls from the study ([`BatchSizing`]
//!   keeps the next batch coming before the local queue runs dry) and
//!   hands results back with the next pull.
//!
//! Zenoh calls back on its own threads; what they receive reaches the
//! planner's loop over a channel, and a small waker thread (an iceoryx2
//! node of the loop's domain) notifies the loop's `work` event so it does
//! not wait for its next tick. Every message is checked (size, schema,
//! token) in [`railopt_messages::cluster`]; whatever fails is dropped with
//! a log line, never a crash.

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use iceoryx2::config::Config;
use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::{EventId, NodeName, ipc};
use iceoryx2::service::Service;
use railopt_messages::cluster::{
    self as wire, Answer, CLUSTER_SCHEMA, MAX_BATCH, Pull, RemoteJob, RemoteResult,
    RemoteSimulator, Reply,
};
use railopt_messages::convert::case::{decode_simulator, encode_simulator};
use railopt_messages::{self as msg, Completion, JobResult, event_id, wire_text};
use railopt_simulator::Simulator;
use zenoh::Wait;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use super::dispatch::{Planner, Verdict};
use super::{DecisionWire, JobPlan, Link, PhaseJobs, PlannedJob, PlannerError, PlannerOptions};

/// How often a host pulls even when it needs nothing, so it learns the
/// end of the study and its results never wait long.
pub const HEARTBEAT: Duration = Duration::from_millis(500);
/// Longest a finished result waits on a host for a pull to carry it.
pub const RESULT_FLUSH_DELAY: Duration = Duration::from_millis(20);
/// A host that heard nothing from its study for this long gives up.
pub const STUDY_SILENCE: Duration = Duration::from_secs(30);

fn cluster_error(what: &'static str, detail: impl std::fmt::Display) -> PlannerError {
    PlannerError::Cluster {
        what,
        detail: detail.to_string(),
    }
}

/// Where a Zenoh session stands: the study listens as a peer; a host
/// connects as a client, to the study or to a router in between.
///
/// A router forwards everything to and from its clients, but between two
/// peers only when gossip tells it they cannot reach each other, and
/// gossip is off here. As a client a host reaches the study alike whether
/// its endpoint is the study's own or a router's (`zenohd -e STUDY`), and
/// it needs no port of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Study,
    Host,
}

/// A Zenoh endpoint of a study: plain TCP, or TCP with mutual TLS.
///
/// `tcp/ADDRESS:PORT` carries the token in clear and proves nothing about
/// either side: fit for a trusted network only. `tls/ADDRESS:PORT` with a
/// directory from `railopt tls-init` speaks only mutually authenticated TLS:
/// each side presents a certificate of the directory's CA and checks the
/// other's, and the host checks that the study's certificate names the
/// address it connects to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    text: String,
    tls: Option<std::path::PathBuf>,
}

impl Endpoint {
    /// Checks `text` (`tcp/…` or `tls/…`) and, for TLS, that `tls_dir` is
    /// given; `tls_dir` with a TCP endpoint is refused too, since the
    /// user meant TLS.
    pub fn parse(text: &str, tls_dir: Option<&std::path::Path>) -> Result<Self, PlannerError> {
        let refuse = |detail: String| Err(cluster_error("reading the endpoint", detail));
        let address = text
            .strip_prefix("tcp/")
            .or_else(|| text.strip_prefix("tls/"));
        if address.is_none_or(|a| a.is_empty()) {
            return refuse(format!(
                "`{text}` is neither a TCP nor a TLS endpoint (tcp/ADDRESS:PORT or tls/ADDRESS:PORT)"
            ));
        }
        match (text.starts_with("tls/"), tls_dir) {
            (true, None) => refuse(format!(
                "`{text}` is a TLS endpoint and needs --tls-dir DIR (made by `railopt tls-init DIR`)"
            )),
            (false, Some(dir)) => refuse(format!(
                "--tls-dir {} is given with the TCP endpoint `{text}`; use tls/… for TLS",
                dir.display()
            )),
            (_, dir) => Ok(Self {
                text: text.to_owned(),
                tls: dir.map(std::path::Path::to_path_buf),
            }),
        }
    }

    /// The endpoint as given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The TLS directory, for a TLS endpoint.
    pub fn tls_dir(&self) -> Option<&std::path::Path> {
        self.tls.as_deref()
    }

    /// `host:port` of the endpoint, for a plain TCP probe.
    fn address(&self) -> &str {
        &self.text[4..]
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// The TLS settings of `role` from `dir`: the CA, this side's certificate
/// and key (each checked to exist first, so a missing file is named), and
/// client authentication on.
fn tls_settings(role: Role, dir: &std::path::Path) -> Result<Vec<(String, String)>, PlannerError> {
    use msg::cluster::tls_files;
    let file = |name: &str| -> Result<String, PlannerError> {
        let path = dir.join(name);
        if !path.is_file() {
            return Err(cluster_error(
                "reading the TLS directory",
                format!(
                    "`{}` is missing; `railopt tls-init {}` writes it",
                    path.display(),
                    dir.display()
                ),
            ));
        }
        serde_json::to_string(&path.display().to_string())
            .map_err(|error| cluster_error("writing the Zenoh config", error))
    };
    let (side, cert, key) = match role {
        Role::Study => ("listen", tls_files::STUDY_CERT, tls_files::STUDY_KEY),
        Role::Host => ("connect", tls_files::HOST_CERT, tls_files::HOST_KEY),
    };
    Ok(vec![
        (
            "transport/link/tls/root_ca_certificate".to_owned(),
            file(tls_files::CA)?,
        ),
        (
            format!("transport/link/tls/{side}_certificate"),
            file(cert)?,
        ),
        (format!("transport/link/tls/{side}_private_key"), file(key)?),
        (
            "transport/link/tls/enable_mtls".to_owned(),
            "true".to_owned(),
        ),
        (
            "transport/link/tls/verify_name_on_connect".to_owned(),
            "true".to_owned(),
        ),
    ])
}

/// A Zenoh config for `role`: TCP or mutual TLS, no multicast or gossip
/// scouting (sessions meet at the endpoints they are given), a short link
/// lease so a cut connection is noticed within seconds.
fn zenoh_config(
    role: Role,
    listen: Option<&Endpoint>,
    connect: Option<&Endpoint>,
) -> Result<zenoh::Config, PlannerError> {
    let endpoints = |endpoint: Option<&Endpoint>| -> Result<String, PlannerError> {
        match endpoint {
            None => Ok("[]".to_owned()),
            Some(e) => serde_json::to_string(&[e.as_str()])
                .map_err(|error| cluster_error("writing the Zenoh config", error)),
        }
    };
    let lease_ms = wire::LINK_LEASE.as_millis().to_string();
    let mut settings = vec![
        (
            "mode".to_owned(),
            match role {
                Role::Study => "\"peer\"",
                Role::Host => "\"client\"",
            }
            .to_owned(),
        ),
        ("scouting/multicast/enabled".to_owned(), "false".to_owned()),
        ("scouting/gossip/enabled".to_owned(), "false".to_owned()),
        ("listen/endpoints".to_owned(), endpoints(listen)?),
        ("connect/endpoints".to_owned(), endpoints(connect)?),
        ("transport/link/tx/lease".to_owned(), lease_ms),
    ];
    if let Some(dir) = listen.or(connect).and_then(Endpoint::tls_dir) {
        settings.extend(tls_settings(role, dir)?);
    }
    let mut config = zenoh::Config::default();
    for (key, value) in settings {
        config.insert_json5(&key, &value).map_err(|error| {
            cluster_error("setting the Zenoh config", format!("{key}: {error}"))
        })?;
    }
    Ok(config)
}

fn open_session(config: zenoh::Config, endpoint: &str) -> Result<zenoh::Session, PlannerError> {
    zenoh::open(config)
        .wait()
        .map_err(|error| cluster_error("opening the Zenoh session", format!("{endpoint}: {error}")))
}

/// Wakes a planner loop from other threads: a thread that owns an iceoryx2
/// node of the loop's domain and notifies its `work` event once per burst
/// of wake-ups.
fn spawn_waker<S: Service>(config: &Config) -> Result<Sender<()>, PlannerError> {
    let (wake_tx, wake_rx) = crossbeam_channel::unbounded::<()>();
    let (ready_tx, ready_rx) = crossbeam_channel::bounded::<Result<(), PlannerError>>(1);
    let config = config.clone();
    std::thread::Builder::new()
        .name("railopt-cluster-waker".into())
        .spawn(move || {
            let notifier = NodeName::new("railopt-cluster-waker")
                .map_err(|e| msg::ipc_error("node", "naming", e))
                .and_then(|name| {
                    NodeBuilder::new()
                        .name(&name)
                        .config(&config)
                        .create::<S>()
                        .map_err(|e| msg::ipc_error("node", "creating", e))
                })
                .and_then(|node| msg::notifier(&node, msg::WORK_EVENT).map(|n| (node, n)));
            let (_node, notifier) = match notifier {
                Ok(ports) => {
                    let _ = ready_tx.send(Ok(()));
                    ports
                }
                Err(error) => {
                    let _ = ready_tx.send(Err(error.into()));
                    return;
                }
            };
            while wake_rx.recv().is_ok() {
                while wake_rx.try_recv().is_ok() {}
                let _ = notifier.notify_with_custom_event_id(EventId::new(event_id::REQUEST));
            }
        })
        .map_err(|error| cluster_error("starting the waker thread", error))?;
    ready_rx
        .recv()
        .map_err(|error| cluster_error("starting the waker thread", error))??;
    Ok(wake_tx)
}

/// What the gateway's Zenoh callbacks hand to the planner's loop.
enum Event {
    /// A checked pull of an authorised host, with the query to answer.
    Pull {
        // Boxed: a query is most of the event's size.
        query: Box<Query>,
        pull: Pull,
        host: u128,
    },
    /// A host's liveliness token appeared.
    HostUp(u128),
    /// A host's liveliness token vanished: the host died or was cut off.
    HostDown(u128),
}

/// An answer on the wire; a message that cannot be encoded is a bug
/// worth a log line, not a crash.
fn answer_bytes(study: &str, reply: Reply) -> Option<Vec<u8>> {
    let answer = Answer {
        schema: CLUSTER_SCHEMA,
        study: study.to_owned(),
        reply,
    };
    match wire::encode(&answer) {
        Ok(bytes) => Some(bytes),
        Err(error) => {
            railopt_messages::log_line!(
                "railopt-planner: an answer to a host could not be encoded: {error}"
            );
            None
        }
    }
}

fn answer(query: &Query, study: &str, reply: Reply) {
    if let Some(bytes) = answer_bytes(study, reply)
        && let Err(error) = query.reply(query.key_expr().clone(), bytes).wait()
    {
        railopt_messages::log_line!("railopt-planner: answering a host failed: {error}");
    }
}

/// Checks a query's payload: size, schema, token, limits. Returns the pull
/// and its host, or the reason to refuse it.
fn check_pull(payload: Option<&[u8]>, token: &str) -> Result<(Pull, u128), String> {
    let bytes = payload.ok_or("a pull without a payload")?;
    let pull: Pull = wire::decode(bytes).map_err(|e| e.to_string())?;
    if !wire::token_matches(&pull.token, token) {
        return Err(
            "wrong access token: use the study's OUT/host-token file (--token-file)".to_owned(),
        );
    }
    let host = pull.checked_host().map_err(|e| e.to_string())?;
    Ok((pull, host))
}

/// The study's side of a cluster; see the module docs.
pub(super) struct Gateway {
    study: String,
    simulator: RemoteSimulator,
    events: Receiver<Event>,
    /// Pulls taken from `events` whose results are accepted, waiting for
    /// their answer.
    pulls: Vec<(Query, Pull, u128)>,
    /// Hosts whose liveliness token is there.
    alive: HashSet<u128>,
    /// Hosts that pulled with the right token.
    authorised: HashSet<u128>,
    /// Hosts told that the study is over.
    told_end: HashSet<u128>,
    // Declared for as long as the gateway lives.
    _queryable: zenoh::query::Queryable<()>,
    _hosts: zenoh::pubsub::Subscriber<()>,
    session: zenoh::Session,
}

impl Gateway {
    /// Listens on `endpoint` for hosts presenting `token`, for the planner
    /// loop of the domain `config`.
    pub(super) fn listen<S: Service>(
        listen: &Listen,
        simulator: &Simulator,
        config: &Config,
    ) -> Result<Self, PlannerError> {
        let (endpoint, token, study) = (
            &listen.endpoint,
            listen.token.as_str(),
            listen.study.as_str(),
        );
        let simulator_wire =
            encode_simulator(simulator).map_err(|e| PlannerError::StudyFailed(e.to_string()))?;
        let session = open_session(
            zenoh_config(Role::Study, Some(endpoint), None)?,
            endpoint.as_str(),
        )?;
        let waker = spawn_waker::<S>(config)?;
        let (events_tx, events) = crossbeam_channel::unbounded();

        let (tx, wake, token, name) = (
            events_tx.clone(),
            waker.clone(),
            token.to_owned(),
            study.to_owned(),
        );
        let queryable = session
            .declare_queryable(wire::WORK_KEY)
            .callback(move |query: Query| {
                let payload = query.payload().map(|p| p.to_bytes());
                match check_pull(payload.as_deref(), &token) {
                    Ok((pull, host)) => {
                        let event = Event::Pull {
                            query: Box::new(query),
                            pull,
                            host,
                        };
                        if tx.send(event).is_ok() {
                            let _ = wake.send(());
                        }
                    }
                    Err(reason) => {
                        railopt_messages::log_line!(
                            "railopt-planner: refused a pull from a host: {reason}"
                        );
                        answer(&query, &name, Reply::Refused { reason });
                    }
                }
            })
            .wait()
            .map_err(|error| cluster_error("declaring the work queryable", error))?;

        let (tx, wake) = (events_tx, waker);
        let hosts = session
            .liveliness()
            .declare_subscriber(wire::HOSTS_KEY)
            .history(true)
            .callback(move |sample| {
                let Some(host) = wire::host_of_key(sample.key_expr().as_str()) else {
                    railopt_messages::log_line!(
                        "railopt-planner: ignored a foreign liveliness token `{}`",
                        sample.key_expr()
                    );
                    return;
                };
                let event = match sample.kind() {
                    SampleKind::Put => Event::HostUp(host),
                    SampleKind::Delete => Event::HostDown(host),
                };
                if tx.send(event).is_ok() {
                    let _ = wake.send(());
                }
            })
            .wait()
            .map_err(|error| cluster_error("declaring the host liveliness subscriber", error))?;

        Ok(Self {
            study: study.to_owned(),
            simulator: RemoteSimulator::from_wire(&simulator_wire),
            events,
            pulls: Vec::new(),
            alive: HashSet::new(),
            authorised: HashSet::new(),
            told_end: HashSet::new(),
            _queryable: queryable,
            _hosts: hosts,
            session,
        })
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}

impl Link for Gateway {
    fn take_results(&mut self) -> Vec<JobResult> {
        let mut results = Vec::new();
        while let Ok(event) = self.events.try_recv() {
            match event {
                Event::HostUp(host) => {
                    self.alive.insert(host);
                }
                Event::HostDown(host) => {
                    if self.alive.remove(&host) && self.authorised.contains(&host) {
                        railopt_messages::log_line!(
                            "railopt-planner: host {host:032x} is gone; its jobs are re-queued"
                        );
                    }
                }
                Event::Pull { query, pull, host } => {
                    if self.authorised.insert(host) {
                        railopt_messages::log_line!("railopt-planner: host {host:032x} joined");
                    }
                    for remote in &pull.results {
                        match remote.to_wire(host) {
                            Ok(result) => results.push(result),
                            Err(error) => railopt_messages::log_line!(
                                "railopt-planner: dropped a result of host {host:032x}: {error}"
                            ),
                        }
                    }
                    self.pulls.push((*query, pull, host));
                }
            }
        }
        results
    }

    fn serve<R>(&mut self, planner: &mut Planner<'_, R>, now: Instant) -> Result<(), PlannerError> {
        for (query, pull, host) in std::mem::take(&mut self.pulls) {
            let reply = match planner.finished_ok() {
                Some(ok) => {
                    self.told_end.insert(host);
                    Reply::Finished { ok }
                }
                None => {
                    // A host not yet seen alive gets nothing to hold: its
                    // lease would not survive the next scan.
                    let jobs = if self.alive.contains(&host) {
                        planner.lease_batch(host, pull.want as usize, now)
                    } else {
                        Vec::new()
                    };
                    Reply::Jobs {
                        simulator: pull.hello.then(|| self.simulator.clone()),
                        jobs: jobs
                            .into_iter()
                            .map(|(job_id, case)| RemoteJob { job_id, case })
                            .collect(),
                    }
                }
            };
            answer(&query, &self.study, reply);
        }
        Ok(())
    }

    fn alive(&self) -> Vec<u128> {
        self.alive.iter().copied().collect()
    }

    fn lingering(&self) -> usize {
        self.alive
            .iter()
            .filter(|h| self.authorised.contains(h) && !self.told_end.contains(h))
            .count()
    }
}

/// How many jobs a relay keeps on its host, from the measured job time
/// and round trip: enough that the workers never wait for a pull.
///
/// The local workers hold up to two jobs each (the one running and one
/// asked ahead); beyond that the host keeps `cover` jobs, the work its
/// workers finish in two round trips. A pull is due when the host holds
/// no more than that (`low_water`), and asks for one batch: by default
/// one job per worker plus `cover`, or a fixed size. With 5 ms jobs over
/// a 1 ms round trip the next batch arrives while each worker still has
/// a job queued behind the running one.
#[derive(Debug, Clone)]
pub struct BatchSizing {
    workers: usize,
    fixed: Option<usize>,
    /// Mean job time, seconds (exponentially weighted).
    job_s: Option<f64>,
    /// Mean round trip of a pull, seconds (exponentially weighted).
    rtt_s: Option<f64>,
}

/// Weight of a new measurement in the running means.
const MEAN_WEIGHT: f64 = 0.2;

fn weighted(mean: Option<f64>, sample: f64) -> Option<f64> {
    Some(match mean {
        Some(m) => m + MEAN_WEIGHT * (sample - m),
        None => sample,
    })
}

impl BatchSizing {
    /// Sizing for `workers` local workers, with batches of `fixed` jobs or
    /// adapted to the measurements when `None`.
    pub fn new(workers: usize, fixed: Option<usize>) -> Self {
        Self {
            workers: workers.max(1),
            fixed: fixed.map(|k| k.clamp(1, MAX_BATCH)),
            job_s: None,
            rtt_s: None,
        }
    }

    /// A job took `elapsed` on a worker.
    pub fn note_job(&mut self, elapsed: Duration) {
        self.job_s = weighted(self.job_s, elapsed.as_secs_f64());
    }

    /// A pull took `elapsed` from sending to its answer.
    pub fn note_round_trip(&mut self, elapsed: Duration) {
        self.rtt_s = weighted(self.rtt_s, elapsed.as_secs_f64());
    }

    /// Jobs the workers finish in two round trips (before any job was
    /// timed, as if a job took one round trip).
    fn cover(&self) -> usize {
        let rtt = self.rtt_s.unwrap_or(0.001);
        let job = self.job_s.unwrap_or(rtt).max(1e-6);
        let cover = (self.workers as f64 * 2.0 * rtt / job).ceil();
        (cover as usize).min(MAX_BATCH)
    }

    /// The host pulls once it holds no more jobs than this.
    pub fn low_water(&self) -> usize {
        2 * self.workers + self.cover()
    }

    /// Jobs asked for in one pull.
    pub fn batch(&self) -> usize {
        self.fixed
            .unwrap_or(self.workers + self.cover())
            .clamp(1, MAX_BATCH)
    }

    /// Jobs to ask for now that the host holds `in_hand`.
    pub fn want(&self, in_hand: usize) -> usize {
        let low = self.low_water();
        if in_hand > low {
            return 0;
        }
        (low + self.batch() - in_hand).min(MAX_BATCH)
    }
}

/// What the upstream thread tells the relay's loop.
enum Down {
    /// A batch leased to this host.
    Jobs(Vec<RemoteJob>),
    /// The study is over (ok or failed).
    Finished(bool),
    /// The study refused this host or stopped answering.
    Lost(String),
}

/// A study this host joined: its session, identity and simulator.
pub struct Joined {
    session: zenoh::Session,
    /// This host's id.
    pub host: u128,
    /// The study's id.
    pub study: String,
    /// The model that runs the study's jobs.
    pub simulator: Simulator,
    token: String,
    _liveliness: zenoh::liveliness::LivelinessToken,
}

/// How joining a study went.
pub enum Join {
    /// The study takes this host.
    Joined(Box<Joined>),
    /// The study is over already.
    Finished {
        /// The study's id.
        study: String,
    },
    /// Nothing answered at the endpoint in time.
    NoStudy,
}

fn exchange(session: &zenoh::Session, pull: &Pull) -> Result<Option<Answer>, String> {
    let bytes = wire::encode(pull).map_err(|e| e.to_string())?;
    let replies = session
        .get(wire::WORK_KEY)
        .payload(bytes)
        .timeout(wire::PULL_TIMEOUT)
        .wait()
        .map_err(|e| format!("sending a pull: {e}"))?;
    // No reply at all: no study listens (yet, or any more).
    let Ok(reply) = replies.recv() else {
        return Ok(None);
    };
    match reply.result() {
        Ok(sample) => {
            let answer: Answer =
                wire::decode(&sample.payload().to_bytes()).map_err(|e| e.to_string())?;
            Ok(Some(answer))
        }
        Err(error) => Err(format!(
            "the study answered with an error: {}",
            String::from_utf8_lossy(&error.payload().to_bytes())
        )),
    }
}

fn new_host_id() -> u128 {
    use rand::Rng;
    rand::rng().random()
}

/// TLS sessions that fail while the study's port accepts TCP before the
/// host gives up on the TLS handshake (a study under load may drop one).
const TLS_HANDSHAKE_TRIES: u32 = 3;

/// Joins the study at `endpoint` (the study's own, or a router's that
/// connects to it) with `token`: connects, declares this host's liveliness
/// and says hello, trying again until `wait` has passed while nothing
/// answers. A refusal (wrong token, another schema, a TLS handshake that
/// fails while the study's port is open) is an error.
pub fn join(endpoint: &Endpoint, token: &str, wait: Duration) -> Result<Join, PlannerError> {
    let deadline = Instant::now() + wait;
    let mut tls_failures = 0;
    // A client's session opens only once its endpoint answers: a host may
    // start before its study, or come after it ended.
    let session = loop {
        let config = zenoh_config(Role::Host, None, Some(endpoint))?;
        match open_session(config, endpoint.as_str()) {
            Ok(session) => break session,
            Err(error) => {
                // Zenoh says only that it could not connect. Where the port
                // takes a plain TCP connection, the study is there and it
                // was the TLS handshake that failed: one side's
                // certificate is not of the other's CA, or the study's
                // does not name the address.
                if endpoint.tls_dir().is_some() && port_open(endpoint.address()) {
                    tls_failures += 1;
                    if tls_failures >= TLS_HANDSHAKE_TRIES {
                        return Err(PlannerError::Refused(format!(
                            "{endpoint}: the TLS handshake with the study failed {tls_failures} \
                             times while its port accepts connections: the study and this host \
                             must hold certificates of the same `railopt tls-init` directory, and \
                             the study's certificate must name the address connected to \
                             (`--study-host`). Zenoh said: {error}"
                        )));
                    }
                }
                if Instant::now() >= deadline {
                    return Ok(Join::NoStudy);
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    };
    let host = new_host_id();
    let liveliness = session
        .liveliness()
        .declare_token(wire::host_key(host))
        .wait()
        .map_err(|error| cluster_error("declaring the host's liveliness", error))?;
    let hello = Pull {
        schema: CLUSTER_SCHEMA,
        token: token.to_owned(),
        host: format!("{host:032x}"),
        want: 0,
        hello: true,
        results: Vec::new(),
    };
    loop {
        let answer = exchange(&session, &hello)
            .map_err(|reason| PlannerError::Refused(format!("{endpoint}: {reason}")))?;
        match answer.map(|a| (a.study, a.reply)) {
            Some((study, Reply::Jobs { simulator, .. })) => {
                let simulator = simulator
                    .ok_or_else(|| cluster_error("joining", "the study sent no simulator"))?
                    .to_wire()
                    .map_err(PlannerError::Message)
                    .and_then(|w| decode_simulator(&w).map_err(|e| cluster_error("joining", e)))?;
                return Ok(Join::Joined(Box::new(Joined {
                    session,
                    host,
                    study,
                    simulator,
                    token: token.to_owned(),
                    _liveliness: liveliness,
                })));
            }
            Some((study, Reply::Finished { .. })) => return Ok(Join::Finished { study }),
            Some((study, Reply::Refused { reason })) => {
                return Err(PlannerError::Refused(format!("study {study}: {reason}")));
            }
            None if Instant::now() >= deadline => return Ok(Join::NoStudy),
            None => std::thread::sleep(Duration::from_millis(200)),
        }
    }
}

/// Whether `address` (`host:port`) takes a TCP connection within a second.
fn port_open(address: &str) -> bool {
    use std::net::ToSocketAddrs;
    address.to_socket_addrs().is_ok_and(|mut addresses| {
        addresses.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_secs(1)).is_ok())
    })
}

/// What the relay's loop shares with its upstream thread.
struct Shared {
    /// Jobs on this host not done yet (the relay planner's count).
    outstanding: AtomicUsize,
    /// Jobs pulled but not yet taken over by the relay's loop.
    in_channel: AtomicUsize,
}

/// The upstream thread: pulls batches and carries results back.
struct Upstream {
    session: zenoh::Session,
    token: String,
    host: String,
    sizing: BatchSizing,
    results: Receiver<JobResult>,
    down: Sender<Down>,
    wake: Sender<()>,
    shared: Arc<Shared>,
}

impl Upstream {
    fn run(mut self) -> UpstreamCounts {
        let mut counts = UpstreamCounts::default();
        self.exchange_until_done(&mut counts);
        counts.round_trip = self.sizing.rtt_s.map(Duration::from_secs_f64);
        counts
    }

    fn exchange_until_done(&mut self, counts: &mut UpstreamCounts) {
        let mut unsent: Vec<RemoteResult> = Vec::new();
        let mut oldest: Option<Instant> = None;
        let mut last_pull = Instant::now();
        let mut last_answer = Instant::now();
        let mut idle_until = Instant::now();
        let mut closing: Option<Instant> = None;
        let mut finished = false;
        loop {
            match self.results.recv_timeout(Duration::from_millis(5)) {
                Ok(result) => self.note(&result, &mut unsent, &mut oldest),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    closing.get_or_insert_with(Instant::now);
                }
            }
            loop {
                match self.results.try_recv() {
                    Ok(result) => self.note(&result, &mut unsent, &mut oldest),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        closing.get_or_insert_with(Instant::now);
                        break;
                    }
                }
            }
            let now = Instant::now();
            if let Some(since) = closing
                && (unsent.is_empty() || now.duration_since(since) > wire::PULL_TIMEOUT)
            {
                return;
            }
            let in_hand = self.shared.outstanding.load(Ordering::Acquire)
                + self.shared.in_channel.load(Ordering::Acquire);
            let want = if closing.is_some() || finished || now < idle_until {
                0
            } else {
                self.sizing.want(in_hand)
            };
            let due = want > 0
                || unsent.len() >= self.sizing.batch()
                || oldest.is_some_and(|t| now.duration_since(t) >= RESULT_FLUSH_DELAY)
                || (closing.is_some() && !unsent.is_empty())
                || (!finished && now.duration_since(last_pull) >= HEARTBEAT);
            if !due {
                continue;
            }
            let take = unsent.len().min(MAX_BATCH);
            let pull = Pull {
                schema: CLUSTER_SCHEMA,
                token: self.token.clone(),
                host: self.host.clone(),
                want: want as u32,
                hello: false,
                results: unsent[..take].to_vec(),
            };
            last_pull = now;
            match exchange(&self.session, &pull) {
                Ok(Some(answer)) => {
                    self.sizing.note_round_trip(now.elapsed());
                    counts.pulls += 1;
                    last_answer = Instant::now();
                    unsent.drain(..take);
                    oldest = (!unsent.is_empty()).then(Instant::now);
                    match answer.reply {
                        Reply::Jobs { jobs, .. } if jobs.is_empty() => {
                            if want > 0 {
                                idle_until = Instant::now() + wire::IDLE_PULL_INTERVAL;
                            }
                        }
                        Reply::Jobs { jobs, .. } => {
                            counts.jobs += jobs.len() as u64;
                            self.shared
                                .in_channel
                                .fetch_add(jobs.len(), Ordering::AcqRel);
                            self.send(Down::Jobs(jobs));
                        }
                        Reply::Finished { ok } => {
                            if !finished {
                                finished = true;
                                self.send(Down::Finished(ok));
                            }
                        }
                        Reply::Refused { reason } => {
                            self.send(Down::Lost(format!("the study refused this host: {reason}")));
                            return;
                        }
                    }
                }
                Ok(None) | Err(_) if closing.is_some() || finished => {
                    // The study is gone after its end: nothing left to tell.
                    if finished {
                        return;
                    }
                    std::thread::sleep(wire::IDLE_PULL_INTERVAL);
                }
                Ok(None) => {
                    if last_answer.elapsed() > STUDY_SILENCE {
                        self.send(Down::Lost(format!(
                            "the study stopped answering ({} s without an answer)",
                            STUDY_SILENCE.as_secs()
                        )));
                        return;
                    }
                    std::thread::sleep(wire::IDLE_PULL_INTERVAL);
                }
                Err(reason) => {
                    // A garbled answer is dropped; the results go again
                    // with the next pull (the study drops duplicates).
                    railopt_messages::log_line!("railopt host: {reason}");
                    if last_answer.elapsed() > STUDY_SILENCE {
                        self.send(Down::Lost(reason));
                        return;
                    }
                    std::thread::sleep(wire::IDLE_PULL_INTERVAL);
                }
            }
        }
    }

    fn note(
        &mut self,
        result: &JobResult,
        unsent: &mut Vec<RemoteResult>,
        oldest: &mut Option<Instant>,
    ) {
        self.sizing
            .note_job(Duration::from_nanos(result.elapsed_ns));
        unsent.push(RemoteResult::from_wire(result));
        oldest.get_or_insert_with(Instant::now);
    }

    fn send(&self, down: Down) {
        if self.down.send(down).is_ok() {
            let _ = self.wake.send(());
        }
    }
}

/// The relay's side of the planner loop.
struct RelayLink {
    results: Option<Sender<JobResult>>,
    down: Receiver<Down>,
    shared: Arc<Shared>,
    upstream: Option<JoinHandle<UpstreamCounts>>,
    lost: Option<String>,
    sent: u64,
}

impl Link for RelayLink {
    fn take_results(&mut self) -> Vec<JobResult> {
        Vec::new()
    }

    fn serve<R>(&mut self, planner: &mut Planner<'_, R>, now: Instant) -> Result<(), PlannerError> {
        while let Ok(down) = self.down.try_recv() {
            match down {
                Down::Jobs(jobs) => {
                    let n = jobs.len();
                    planner.add_remote_jobs(jobs.into_iter().map(|j| (j.job_id, j.case)).collect());
                    self.shared
                        .outstanding
                        .store(planner.outstanding(), Ordering::Release);
                    self.shared.in_channel.fetch_sub(n, Ordering::AcqRel);
                }
                Down::Finished(ok) => {
                    let completion = Completion {
                        ok: u32::from(ok),
                        reserved: 0,
                        message: wire_text(if ok { "" } else { "the study failed" }),
                    };
                    planner.on_completion(&completion, now);
                }
                Down::Lost(reason) => self.lost = Some(reason),
            }
        }
        self.shared
            .outstanding
            .store(planner.outstanding(), Ordering::Release);
        match &self.lost {
            Some(reason) => Err(PlannerError::Refused(reason.clone())),
            None => Ok(()),
        }
    }

    fn on_verdict(&mut self, result: &JobResult, verdict: &Verdict) {
        if matches!(verdict, Verdict::Accepted { .. } | Verdict::Failed)
            && let Some(results) = &self.results
            && results.send(*result).is_ok()
        {
            self.sent += 1;
        }
    }
}

impl RelayLink {
    /// Lets the upstream thread deliver what is left, then ends it.
    fn close(&mut self) -> UpstreamCounts {
        self.results = None;
        self.upstream
            .take()
            .and_then(|thread| thread.join().ok())
            .unwrap_or_default()
    }
}

/// The relay's plan: no jobs of its own; they arrive from the study.
struct RelayPlan {
    simulator: Simulator,
}

impl JobPlan for RelayPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        Vec::new()
    }
    fn phase_two(&self, _decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
        Ok(PhaseJobs::default())
    }
    fn simulator(&self) -> Simulator {
        self.simulator.clone()
    }
}

/// What a relay did.
#[derive(Debug, Clone, Copy)]
pub struct RelaySummary {
    /// Results handed back to the study (duplicates on the study's side
    /// included).
    pub results: u64,
    /// Whether the study completed (false: it failed).
    pub study_ok: bool,
    /// Pulls answered by the study.
    pub pulls: u64,
    /// Jobs received in batches.
    pub jobs_received: u64,
    /// Mean round trip of a pull (exponentially weighted), if any.
    pub round_trip: Option<Duration>,
}

/// What the upstream thread counted.
#[derive(Debug, Clone, Copy, Default)]
struct UpstreamCounts {
    pulls: u64,
    jobs: u64,
    round_trip: Option<Duration>,
}

/// Runs the relay of a joined host: serves the local workers of the
/// domain `config` (`workers` of them, for the batch sizing) with jobs
/// pulled from the study, until the study ends.
pub fn run_relay(
    joined: Joined,
    config: &Config,
    workers: usize,
    batch: Option<usize>,
) -> Result<RelaySummary, PlannerError> {
    let Joined {
        session,
        host,
        simulator,
        token,
        _liveliness: liveliness,
        ..
    } = joined;
    let wake = spawn_waker::<ipc::Service>(config)?;
    let (results_tx, results_rx) = crossbeam_channel::unbounded();
    let (down_tx, down_rx) = crossbeam_channel::unbounded();
    let shared = Arc::new(Shared {
        outstanding: AtomicUsize::new(0),
        in_channel: AtomicUsize::new(0),
    });
    let upstream = Upstream {
        session: session.clone(),
        token,
        host: format!("{host:032x}"),
        sizing: BatchSizing::new(workers, batch),
        results: results_rx,
        down: down_tx,
        wake,
        shared: Arc::clone(&shared),
    };
    let thread = std::thread::Builder::new()
        .name("railopt-relay-upstream".into())
        .spawn(move || upstream.run())
        .map_err(|error| cluster_error("starting the relay thread", error))?;
    let mut link = RelayLink {
        results: Some(results_tx),
        down: down_rx,
        shared,
        upstream: Some(thread),
        lost: None,
        sent: 0,
    };
    let plan = RelayPlan { simulator };
    let outcome = crate::node::run_linked::<ipc::Service, _>(
        config,
        &plan,
        &PlannerOptions::default(),
        &mut link,
    );
    // Every result reached the upstream thread before the loop ended; let
    // it deliver them before the session closes.
    let counts = link.close();
    drop(liveliness);
    let _ = session.close().wait();
    let summary = RelaySummary {
        results: link.sent,
        study_ok: true,
        pulls: counts.pulls,
        jobs_received: counts.jobs,
        round_trip: counts.round_trip,
    };
    match outcome {
        Ok(_) => Ok(summary),
        Err(PlannerError::StudyFailed(_)) => Ok(RelaySummary {
            study_ok: false,
            ..summary
        }),
        Err(error) => Err(error),
    }
}

/// Where a study listens for hosts, and the token they must present.
#[derive(Debug, Clone)]
pub struct Listen {
    /// Zenoh endpoint, TCP or TLS.
    pub endpoint: Endpoint,
    /// The access token.
    pub token: String,
    /// The study's id, for the hosts' logs.
    pub study: String,
}

/// A new random access token ([`TOKEN_HEX_LEN`](wire::TOKEN_HEX_LEN) hex digits).
pub fn new_token() -> String {
    format!("{:032x}", new_host_id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_5_ms_job_over_a_1_ms_round_trip_keeps_a_job_queued_behind_each_worker() {
        let mut sizing = BatchSizing::new(4, None);
        for _ in 0..50 {
            sizing.note_job(Duration::from_millis(5));
            sizing.note_round_trip(Duration::from_millis(1));
        }
        // 4 workers finish 1.6 jobs in two round trips: cover 2.
        assert_eq!(sizing.low_water(), 10);
        assert_eq!(sizing.batch(), 6);
        // A pull is due at the low-water mark, not above it.
        assert_eq!(sizing.want(11), 0);
        assert_eq!(sizing.want(10), 6);
        assert_eq!(sizing.want(0), 16);
        // While the next batch travels (one round trip, 1 ms) the workers
        // finish at most 4 × 1/5 jobs: of the 10 in hand, the 8 held by
        // the workers plus 2 queued outlast it.
        let drained_in_round_trip = 4.0 * 1.0 / 5.0;
        assert!((sizing.low_water() - 2 * 4) as f64 >= drained_in_round_trip);
    }

    #[test]
    fn slow_jobs_need_few_jobs_in_hand_and_a_fixed_batch_is_kept() {
        let mut sizing = BatchSizing::new(2, None);
        sizing.note_job(Duration::from_secs(60));
        sizing.note_round_trip(Duration::from_millis(2));
        assert_eq!((sizing.low_water(), sizing.batch()), (5, 3));
        let fixed = BatchSizing::new(2, Some(40));
        assert_eq!(fixed.batch(), 40);
        assert_eq!(BatchSizing::new(2, Some(100_000)).batch(), MAX_BATCH);
        assert!(fixed.want(0) <= MAX_BATCH);
    }

    #[test]
    fn pulls_are_checked_for_size_schema_token_and_limits() {
        let token = "0123456789abcdef0123456789abcdef";
        let pull = Pull {
            schema: CLUSTER_SCHEMA,
            token: token.to_owned(),
            host: format!("{:032x}", 5u128),
            want: 4,
            hello: true,
            results: Vec::new(),
        };
        let bytes = wire::encode(&pull).expect("encodes");
        assert_eq!(check_pull(Some(&bytes), token).map(|(_, h)| h), Ok(5));
        let wrong = check_pull(Some(&bytes), "ffffffffffffffffffffffffffffffff");
        assert!(wrong.is_err_and(|r| r.contains("wrong access token")));
        assert!(check_pull(None, token).is_err());
        assert!(check_pull(Some(b"{\"schema\": 9}"), token).is_err_and(|r| r.contains("v9")));
        let greedy = Pull {
            want: MAX_BATCH as u32 + 1,
            ..pull
        };
        let bytes = wire::encode(&greedy).expect("encodes");
        assert!(check_pull(Some(&bytes), token).is_err());
    }

    #[test]
    fn tokens_are_random_hex_of_the_documented_length() {
        let (a, b) = (new_token(), new_token());
        assert_eq!(a.len(), wire::TOKEN_HEX_LEN);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
    }

    #[test]
    fn only_tcp_and_tls_endpoints_are_taken_and_tls_needs_its_directory() {
        let tcp = Endpoint::parse("tcp/127.0.0.1:7447", None).expect("a TCP endpoint");
        let config = zenoh_config(Role::Study, Some(&tcp), None);
        assert!(config.is_ok(), "{:?}", config.err());
        assert_eq!(tcp.address(), "127.0.0.1:7447");
        assert!(Endpoint::parse("udp/127.0.0.1:7447", None).is_err());
        assert!(Endpoint::parse("tcp/", None).is_err());
        let no_dir = Endpoint::parse("tls/127.0.0.1:7447", None).expect_err("needs --tls-dir");
        assert!(no_dir.to_string().contains("--tls-dir"), "{no_dir}");
        let dir = std::path::Path::new("/nonexistent-railopt-tls");
        assert!(Endpoint::parse("tcp/127.0.0.1:7447", Some(dir)).is_err());
        let tls = Endpoint::parse("tls/127.0.0.1:7447", Some(dir)).expect("a TLS endpoint");
        let missing = zenoh_config(Role::Host, None, Some(&tls)).expect_err("no files there");
        assert!(
            missing.to_string().contains("ca.pem") && missing.to_string().contains("tls-init"),
            "{missing}"
        );
    }
}
