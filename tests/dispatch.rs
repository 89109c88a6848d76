//! The dispatcher with real workers, in one process: planner and workers
//! as threads on `ipc::Service`, a stand-in consumer, each test in its own
//! iceoryx2 domain. The dispatcher's logic alone is tested without IPC in
//! `nodes/planner/src/dispatch.rs`.

use std::path::PathBuf;

use iceoryx2::config::Config;
use railopt_messages::{self as msg, Completion, DecisionWire, JobResult, MessageError, fail};
use railopt_planner::{
    FixedPlan, JournalRecord, PlannedJob, PlannerError, PlannerOptions, PlannerSummary, run_planner,
};
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::ipc;
use railopt_messages::convert::case::{decode_case, encode_case};
use railopt_messages::{CaseWire, RunOutputs, status, text_of, wire_text};
use railopt_worker::{JobOutcome, WorkerError, WorkerOptions, WorkerStop, run_worker};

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

fn jobs(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
    PlannedJob::stand_ins(range)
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
    let msg::Inbox {
        subscriber: sub,
        listener,
    } = msg::inbox(&node, &msg::ACCEPTED_TOPIC)?;
    msg::announce_consumer(&node)?;
    let decision = msg::open_pubsub(&node, &msg::DECISION_TOPIC)?;
    let decision_pub = msg::blocking_publisher(&decision, msg::DECISION)?;
    let decision_notifier = msg::open_event(&node, msg::DECISION)?
        .notifier_builder()
        .create()
        .map_err(fail(msg::DECISION, "n"))?;
    let complete = msg::open_pubsub(&node, &msg::COMPLETE_TOPIC)?;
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
                len: 0,
                reserved: 0,
                control: [0.0; msg::CONTROL_CAPACITY],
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
    workers: Vec<railopt_worker::WorkerSummary>,
}

fn run_study(plan: FixedPlan, workers: Vec<WorkerOptions>) -> Run {
    run_study_with(plan, workers, PlannerOptions::default())
}

fn run_study_with(plan: FixedPlan, workers: Vec<WorkerOptions>, options: PlannerOptions) -> Run {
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
    // Same size and alignment as the current version: only the versioned
    // name differs, which is exactly the case the name must catch.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[repr(C)]
    #[type_name("railopt/JobResult/v999")]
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
        let _v1 = msg::open_pubsub(&node, &msg::RESULTS_TOPIC).expect("v1 opens");
        let v2 = msg::open_pubsub(&node, &msg::RESULTS_TOPIC.with_payload::<JobResultV2>());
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
                scope.spawn(|| run_worker::<ipc::Service>(&config, &WorkerOptions::default(), exec))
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
        let result = record.to_result().expect("the outputs fit the wire");
        assert_eq!(result.outputs.w.to_bits(), expected.w.to_bits());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn listeners_created_by_many_threads_at_once_leave_the_umask_as_it_was() {
    use rustix::fs::Mode;
    // iceoryx2 sets the process's umask around each listener's bind; two
    // binds at once, unserialised, can leave its temporary 0177 in force.
    let id = domain();
    let config = msg::domain_config(&id).expect("domain");
    let before = {
        let _steady = msg::umask::hold();
        let before = rustix::process::umask(Mode::from_raw_mode(0o022));
        rustix::process::umask(Mode::from_raw_mode(0o022));
        before
    };
    let threads = 8;
    let start = std::sync::Barrier::new(threads);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let (config, start) = (&config, &start);
            scope.spawn(move || {
                let node = NodeBuilder::new()
                    .config(config)
                    .create::<ipc::Service>()
                    .expect("node");
                let event = msg::open_event(&node, msg::ACCEPTED).expect("event");
                start.wait();
                for _ in 0..200 {
                    let listener = msg::listener(&node, msg::ACCEPTED).expect("listener");
                    drop(listener);
                }
                drop(event);
            });
        }
    });
    let after = {
        let _steady = msg::umask::hold();
        let after = rustix::process::umask(before);
        after.as_raw_mode()
    };
    msg::sweep_study_files(&id).expect("sweep");
    assert_eq!(after, 0o022, "the umask is {after:o} after the listeners");
}
