//! Every QoS limit of a study's services, fixed when the planner creates them.
//!
//! iceoryx2's defaults (2 publishers, 8 subscribers, 20 nodes, buffer 2,
//! safe overflow on) would cap the pool at a handful of workers and silently
//! overwrite results, so every limit is set here explicitly and every node
//! opens with the same values (an opener asking for more than the creator
//! set fails).
//!
//! Sizing argument: a worker runs one job at a time, keeps
//! [`WORK_REQUESTS_AHEAD`] requests out and publishes one result per job,
//! so per worker at most that many requests and results are in flight,
//! inside [`MAX_ACTIVE_REQUESTS_PER_CLIENT`] and [`RESULT_BUFFER`]; publishers
//! that must not drop use blocking backpressure
//! (`BackpressureStrategy::RetryUntilDelivered`) with safe overflow off, so
//! a full buffer stalls the sender instead of losing a result.

use core::time::Duration;

/// Most simulator workers that may be connected to one study at once.
pub const MAX_WORKERS: usize = 64;

/// Nodes that are not workers: planner, fitter, analyzer, launcher, plus
/// room for one monitoring tool.
pub const MAX_FIXED_NODES: usize = 5;

/// Most nodes per service.
pub const MAX_NODES: usize = MAX_WORKERS + MAX_FIXED_NODES;

/// Work service: the planner is the only server.
pub const WORK_MAX_SERVERS: usize = 1;
/// Work service: one client per worker.
pub const WORK_MAX_CLIENTS: usize = MAX_WORKERS;
/// Requests a worker keeps outstanding: one for the job it runs next and
/// one ahead, so that the planner's answer is usually there when a job ends
/// and neither side sleeps on the other in between. The price is at most
/// one job per worker waiting behind a busy worker at the end of a phase;
/// the planner answers the least-loaded worker first.
pub const WORK_REQUESTS_AHEAD: usize = 2;
/// Work service: the requests a worker keeps out, plus one spare for the
/// moment between receiving a reply and dropping its request.
pub const MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = WORK_REQUESTS_AHEAD + 1;
/// Work service: responses buffered per request (exactly one is sent).
pub const WORK_RESPONSE_BUFFER: usize = 2;

/// Results service: one publisher per worker (plus one for tests and tools).
pub const RESULTS_MAX_PUBLISHERS: usize = MAX_WORKERS + 1;
/// Results service: the planner, plus one monitor.
pub const RESULTS_MAX_SUBSCRIBERS: usize = 2;
/// Results buffered per worker connection; a worker has at most one in flight.
pub const RESULT_BUFFER: usize = 4;

/// Accepted service: the planner is the only publisher.
pub const ACCEPTED_MAX_PUBLISHERS: usize = 1;
/// Accepted service: fitter, analyzer, and two monitors.
pub const ACCEPTED_MAX_SUBSCRIBERS: usize = 4;
/// Accepted results buffered per subscriber. Blocking backpressure makes
/// any size safe (nothing is dropped); the size decides when the planner
/// stalls: while the fitter runs its leave-one-out fit it does not drain,
/// and the planner replays a whole journal in one burst on resume. 2048
/// holds every result of the default study (about 550 jobs) with room,
/// for about 17 MB of shared memory (4 subscribers × 2048 × 2 KiB, the
/// size of a `JobResult`, mostly its error text and output names).
pub const ACCEPTED_BUFFER: usize = 2048;

/// Model service: the fitter is the only publisher.
pub const MODEL_MAX_PUBLISHERS: usize = 1;
/// Model service: analyzer, and two monitors.
pub const MODEL_MAX_SUBSCRIBERS: usize = 3;
/// Model service: the one model is kept as history, so a subscriber that
/// connects after the fit still receives it.
pub const MODEL_HISTORY: usize = 1;
/// Model service buffer per subscriber.
pub const MODEL_BUFFER: usize = 1;

/// Fit-task service: the planner is the only publisher.
pub const FIT_TASK_MAX_PUBLISHERS: usize = 1;
/// Fit-task service: the fitter, and two monitors.
pub const FIT_TASK_MAX_SUBSCRIBERS: usize = 3;
/// Fit-task service: the one task is kept as history, so a fitter that
/// starts after the planner still receives it.
pub const FIT_TASK_HISTORY: usize = 1;
/// Fit-task service buffer per subscriber.
pub const FIT_TASK_BUFFER: usize = 1;

/// Simulator service: the planner is the only publisher.
pub const SIMULATOR_MAX_PUBLISHERS: usize = 1;
/// Simulator service: every worker, and two monitors.
pub const SIMULATOR_MAX_SUBSCRIBERS: usize = MAX_WORKERS + 2;
/// Simulator service: the one description is kept as history, so a worker
/// that joins at any time receives it.
pub const SIMULATOR_HISTORY: usize = 1;
/// Simulator service buffer per subscriber.
pub const SIMULATOR_BUFFER: usize = 1;

/// Decision service: the analyzer is the only publisher.
pub const DECISION_MAX_PUBLISHERS: usize = 1;
/// Decision service: the planner, and two monitors.
pub const DECISION_MAX_SUBSCRIBERS: usize = 3;
/// Decision service: history so a restarted planner still sees it.
pub const DECISION_HISTORY: usize = 1;
/// Decision service buffer per subscriber.
pub const DECISION_BUFFER: usize = 1;

/// Completion service: the analyzer is the only publisher.
pub const COMPLETE_MAX_PUBLISHERS: usize = 1;
/// Completion service: the planner, and two monitors.
pub const COMPLETE_MAX_SUBSCRIBERS: usize = 3;
/// Completion service history/buffer.
pub const COMPLETE_BUFFER: usize = 1;

/// Status service: the planner is the only publisher.
pub const STATUS_MAX_PUBLISHERS: usize = 1;
/// Status service: fitter, analyzer, launcher, every worker, two monitors.
pub const STATUS_MAX_SUBSCRIBERS: usize = MAX_WORKERS + 5;
/// Status is "latest wins" (progress), the one service with safe overflow
/// on; history 1 so a late subscriber sees the current state at once.
pub const STATUS_HISTORY: usize = 1;
/// Status buffer per subscriber.
pub const STATUS_BUFFER: usize = 1;

/// Event services: one notifier per sender of the companion data service.
pub const EVENT_MAX_NOTIFIERS: usize = MAX_WORKERS + MAX_FIXED_NODES;
/// Event services: one listener per receiver; the work-reply event has one
/// listener per worker.
pub const EVENT_MAX_LISTENERS: usize = MAX_WORKERS + MAX_FIXED_NODES;
/// Largest event id used (see [`crate::services::event`]).
pub const EVENT_ID_MAX: usize = 8;

/// How often the planner scans for dead nodes and publishes progress.
pub const LEASE_SCAN_INTERVAL: Duration = Duration::from_millis(200);
/// A consumer of `accepted` (fitter, analyzer) is woken once per this many
/// accepted results at most; with no-op jobs a wake-up per result costs
/// more than the rest of the round trip. Far below [`ACCEPTED_BUFFER`], so
/// a woken consumer always has room to drain before the planner stalls.
pub const ACCEPTED_WAKE_BATCH: usize = 64;
/// ... and at the latest this long after the oldest result it has not been
/// woken for (checked whenever the planner wakes, at least every
/// [`LEASE_SCAN_INTERVAL`]); when no job is outstanding it is woken at once.
pub const ACCEPTED_WAKE_DELAY: Duration = Duration::from_millis(2);

/// A lease older than this is presumed stuck (its worker alive but silent)
/// and its job is handed out again; the first result to arrive counts and
/// the other is dropped as a duplicate (both are equal: a job is a pure
/// function of its message).
pub const LEASE_TIMEOUT: Duration = Duration::from_secs(60);
/// A lease is never presumed stuck before this many times the slowest job
/// finished so far, so studies of long simulations do not run them twice.
pub const LEASE_TIMEOUT_PER_SLOWEST_JOB: u32 = 20;

/// How often an idle node wakes to check that its peers still exist and
/// whether a termination signal arrived (events wake it earlier).
pub const IDLE_CHECK_INTERVAL: Duration = Duration::from_millis(500);
/// How long the planner keeps answering "shutdown" after the study ended,
/// so workers that are mid-request get a clean goodbye.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);
