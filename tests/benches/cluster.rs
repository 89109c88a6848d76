//! Speed of a study with a host of a cluster, in-process: the study's
//! planner (listening on a loopback TCP endpoint), its local workers and a
//! stand-in consumer in the study's domain; a relay (joined over Zenoh)
//! and its workers in a domain of their own, so only Zenoh crosses
//! between the two sides.
//!
//! * throughput: 1000 jobs of 5 ms (a worker sleeps: what is measured is
//!   how busy the dispatch keeps the workers, not the two shared cores),
//!   2 local workers against 1 local worker + a host with 1, and against
//!   a host with 2 and none local;
//!   and how busy the host's workers were: the time they spent in jobs
//!   over their working spans (each worker's first job's start to its
//!   last job's end);
//! * messaging cost per remote job: 3000 no-op jobs through a host with
//!   one worker.
//!
//! `cargo bench -p railopt-tests --bench cluster` prints each of three
//! rounds (after one warm-up round) and their median; the figures are in
//! the README.

// Shared with the tests and `node_set`; this bench needs only its domains.
#[allow(dead_code)]
#[path = "../common.rs"]
mod common;
mod support;

use std::sync::Mutex;
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use railopt_messages::{self as msg, CaseWire, RunOutputs};
use railopt_planner::cluster::{self, Join, Listen, RelaySummary};
use railopt_planner::{FixedPlan, PlannerOptions, run_planner};
use railopt_worker::{JobOutcome, WorkerOptions, run_worker};

const ROUNDS: usize = 3;
const JOB: Duration = Duration::from_millis(5);

fn sleep_job(_: &CaseWire) -> JobOutcome {
    std::thread::sleep(JOB);
    Ok(RunOutputs::default())
}

/// What one of the host's workers did in a round: time in jobs, jobs,
/// and the span from its first job's start to its last job's end.
#[derive(Debug, Clone, Copy)]
struct WorkerWork {
    busy: Duration,
    jobs: u32,
    first_start: Instant,
    last_end: Instant,
}

/// The host's workers' work in a round, by the thread that ran the jobs.
static HOST_WORK: Mutex<Vec<(std::thread::ThreadId, WorkerWork)>> = Mutex::new(Vec::new());

/// [`sleep_job`] on the host's workers, timed.
fn timed_sleep_job(case: &CaseWire) -> JobOutcome {
    let start = Instant::now();
    let outcome = sleep_job(case);
    let end = Instant::now();
    let thread = std::thread::current().id();
    if let Ok(mut work) = HOST_WORK.lock() {
        match work.iter_mut().find(|(t, _)| *t == thread) {
            Some((_, w)) => {
                w.busy += end - start;
                w.jobs += 1;
                w.last_end = end;
            }
            None => work.push((
                thread,
                WorkerWork {
                    busy: end - start,
                    jobs: 1,
                    first_start: start,
                    last_end: end,
                },
            )),
        }
    }
    outcome
}

/// The share of their working spans (each worker's own, so a worker's
/// late start does not count) the host's workers spent in jobs, and the
/// mean time of a job (a 5 ms sleep takes longer).
fn host_busy(work: &[(std::thread::ThreadId, WorkerWork)]) -> Option<(f64, Duration)> {
    if work.is_empty() {
        return None;
    }
    let busy: Duration = work.iter().map(|(_, w)| w.busy).sum();
    let span: Duration = work
        .iter()
        .map(|(_, w)| w.last_end.duration_since(w.first_start))
        .sum();
    let jobs: u32 = work.iter().map(|(_, w)| w.jobs).sum();
    Some((busy.as_secs_f64() / span.as_secs_f64(), busy / jobs.max(1)))
}

fn noop_job(_: &CaseWire) -> JobOutcome {
    Ok(RunOutputs::default())
}

fn main() {
    let n = 1000;
    let fixed = support::default_cases(n);
    let ideal = JOB.as_secs_f64() * n as f64 / 2.0;
    run(&fixed, 2, None, sleep_job, sleep_job);
    for (local, remote, batch) in [
        (2, None, None),
        (1, Some(1), None),
        (0, Some(2), None),
        (0, Some(2), Some(4)),
    ] {
        let runs: Vec<Run> = (0..ROUNDS)
            .map(|_| {
                run(
                    &fixed,
                    local,
                    remote.map(|w| (w, batch)),
                    sleep_job,
                    timed_sleep_job,
                )
            })
            .collect();
        let busy: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.host_busy)
            .map(|b| b.0)
            .collect();
        let job_ms: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.host_busy)
            .map(|b| b.1.as_secs_f64() * 1e3)
            .collect();
        let busy = if busy.is_empty() {
            String::new()
        } else {
            format!(
                "; host's workers busy {} % (median {:.1} %), a job {:.2} ms on average (median)",
                busy.iter()
                    .map(|b| format!("{:.1}", 100.0 * b))
                    .collect::<Vec<_>>()
                    .join(" / "),
                100.0 * median(busy.clone()),
                median(job_ms)
            )
        };
        let what = match remote {
            None => format!("{local} local workers"),
            Some(w) => format!(
                "{local} local + a host with {w} (batch {})",
                batch.map_or("adaptive".to_owned(), |b| b.to_string())
            ),
        };
        let wall = median(runs.iter().map(|r| r.wall.as_secs_f64()).collect());
        println!(
            "throughput, {n} jobs of 5 ms, {what}: wall {} s; median {wall:.3} s = {:.0} jobs/s, \
             {:.1} % of the ideal {ideal:.2} s{busy}{}",
            rounds(&runs),
            n as f64 / wall,
            100.0 * ideal / wall,
            relay_figures(&runs)
        );
    }

    let n = 3000;
    let fixed = support::default_cases(n);
    let runs: Vec<Run> = (0..ROUNDS)
        .map(|_| run(&fixed, 0, Some((1, None)), noop_job, noop_job))
        .collect();
    let steady = median(
        runs.iter()
            .map(|r| r.steady.as_secs_f64() * 1e6 / (n - 1) as f64)
            .collect(),
    );
    let wall = median(runs.iter().map(|r| r.wall.as_secs_f64()).collect());
    println!(
        "messaging, {n} no-op jobs through a host with 1 worker: steady state median {steady:.1} us/job, \
         wall {} s (median {:.1} us/job with start-up and shutdown){}",
        rounds(&runs),
        wall * 1e6 / n as f64,
        relay_figures(&runs)
    );
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn rounds(runs: &[Run]) -> String {
    runs.iter()
        .map(|r| format!("{:.3}", r.wall.as_secs_f64()))
        .collect::<Vec<_>>()
        .join(" / ")
}

fn relay_figures(runs: &[Run]) -> String {
    let expired: u64 = runs.iter().map(|r| r.expired).sum();
    let duplicates: u64 = runs.iter().map(|r| r.duplicates).sum();
    let leases = format!("; over the rounds {expired} leases expired, {duplicates} duplicates");
    let Some(relay) = runs.last().and_then(|r| r.relay) else {
        return leases;
    };
    format!(
        "{leases}; last round: {} pulls, {:.1} jobs per pull, round trip {:.0} us",
        relay.pulls,
        relay.jobs_received as f64 / relay.pulls.max(1) as f64,
        relay.round_trip.unwrap_or_default().as_secs_f64() * 1e6
    )
}

struct Run {
    wall: Duration,
    steady: Duration,
    relay: Option<RelaySummary>,
    /// The share of their working span the host's workers spent in jobs
    /// (when they run [`timed_sleep_job`]).
    host_busy: Option<(f64, Duration)>,
    /// Leases the study's planner voided as stuck (held past the lease
    /// timeout), and results it dropped as duplicates.
    expired: u64,
    duplicates: u64,
}

/// One study of `fixed`: `local` workers in the study's domain running
/// `exec` and, with `remote = Some((workers, batch))`, a host joined over
/// Zenoh whose workers run `host_exec`.
fn run(
    fixed: &FixedPlan,
    local: usize,
    remote: Option<(usize, Option<usize>)>,
    exec: fn(&CaseWire) -> JobOutcome,
    host_exec: fn(&CaseWire) -> JobOutcome,
) -> Run {
    let n = fixed.first.len();
    let id = common::domain();
    let host_id = common::domain();
    let config = msg::domain_config(&id).expect("domain");
    let host_config = msg::domain_config(&host_id).expect("domain");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let endpoint =
        cluster::Endpoint::parse(&format!("tcp/127.0.0.1:{port}"), None).expect("a TCP endpoint");
    let token = cluster::new_token();
    if let Ok(mut work) = HOST_WORK.lock() {
        work.clear();
    }
    let options = PlannerOptions {
        consumers: 1,
        listen: Some(Listen {
            endpoint: endpoint.clone(),
            token: token.clone(),
            study: id.clone(),
        }),
        ..Default::default()
    };
    let started = Instant::now();
    let (steady, relay, (expired, duplicates)) = std::thread::scope(|s| {
        let planner = s.spawn(|| run_planner::<ipc::Service>(&config, fixed, &options));
        let consumer = s.spawn(|| support::count_and_complete(&config, n));
        for _ in 0..local {
            let config = &config;
            s.spawn(move || run_worker::<ipc::Service>(config, &WorkerOptions::default(), exec));
        }
        let relay = remote.map(|(workers, batch)| {
            let (endpoint, token, host_config) = (&endpoint, &token, &host_config);
            s.spawn(move || {
                let Join::Joined(joined) =
                    cluster::join(endpoint, token, Duration::from_secs(30)).expect("joins")
                else {
                    panic!("no study to join");
                };
                for _ in 0..workers {
                    s.spawn(move || {
                        run_worker::<ipc::Service>(
                            host_config,
                            &WorkerOptions::default(),
                            host_exec,
                        )
                    });
                }
                cluster::run_relay(*joined, host_config, workers, batch).expect("relay")
            })
        });
        let summary = planner.join().expect("planner thread").expect("planner");
        assert_eq!(summary.results.len(), n, "every job accepted");
        let relay = relay.map(|r| r.join().expect("relay thread"));
        let leases = (summary.expired, summary.duplicates);
        (consumer.join().expect("consumer thread"), relay, leases)
    });
    let wall = started.elapsed();
    msg::sweep_study_files(&id).expect("sweep");
    msg::sweep_study_files(&host_id).expect("sweep");
    let host_busy = remote.and_then(|_| HOST_WORK.lock().ok().and_then(|work| host_busy(&work)));
    Run {
        wall,
        steady,
        relay,
        host_busy,
        expired,
        duplicates,
    }
}
