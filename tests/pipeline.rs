//! The whole study flow in one process: planner, workers, fitter and
//! analyzer as threads on `ipc::Service`, in a domain of their own.

use std::collections::BTreeMap;

use iceoryx2::prelude::ipc;
use railopt_analyzer::node::{StudyReport, run_analyzer};
use railopt_fitter::node::run_fitter;
use railopt_messages::{self as msg, JobResult, status};
use railopt_planner::node::{PlannerOptions, fit_task, run_planner};
use railopt_planner::study::{StudyConfig, StudyPlan};
use railopt_simulator::node::{WorkerOptions, WorkerStop, run_worker, simulate};

use crate::common::{domain, reduced_config};

struct Outcome {
    planner: BTreeMap<u64, JobResult>,
    analyzer: BTreeMap<u64, JobResult>,
    jobs_per_worker: Vec<usize>,
    requeued: u64,
    /// Workers that vanished holding a job.
    abandoned: u64,
    /// The analyzer's `results.json`.
    results_json: Vec<u8>,
}

fn run(plan: &StudyPlan, workers: Vec<WorkerOptions>) -> Outcome {
    run_with(plan, workers, None)
}

fn run_with(
    plan: &StudyPlan,
    workers: Vec<WorkerOptions>,
    journal: Option<(&std::path::Path, bool)>,
) -> Outcome {
    let id = domain();
    let config = msg::domain_config(&id).expect("domain");
    let task = fit_task(plan);
    let report_dir = tempfile::tempdir().expect("report dir");
    let outcome = std::thread::scope(|s| {
        let planner = s.spawn(|| {
            run_planner::<ipc::Service>(
                &config,
                plan,
                &PlannerOptions {
                    consumers: 2,
                    journal: journal.map(|(path, _)| path.to_owned()),
                    resume: journal.is_some_and(|(_, resume)| resume),
                    ..PlannerOptions::default()
                },
            )
        });
        let fitter = s.spawn(|| run_fitter::<ipc::Service>(&config, &task));
        let analyzer = s.spawn(|| {
            let mut analysis = StudyReport {
                plan,
                out_dir: report_dir.path().to_owned(),
                robust: None,
            };
            run_analyzer::<ipc::Service>(&config, &mut analysis)
        });
        let workers: Vec<_> = workers
            .into_iter()
            .map(|options| {
                let config = &config;
                s.spawn(move || run_worker::<ipc::Service>(config, &options, simulate))
            })
            .collect();
        let planner = planner.join().expect("planner thread").expect("planner");
        fitter.join().expect("fitter thread").expect("fitter");
        let analyzer = analyzer.join().expect("analyzer thread").expect("analyzer");
        let summaries: Vec<_> = workers
            .into_iter()
            .map(|w| w.join().expect("worker thread").expect("worker"))
            .collect();
        let jobs_per_worker = summaries.iter().map(|w| w.jobs.len()).collect();
        let abandoned = summaries
            .iter()
            .filter(|w| matches!(w.stop, WorkerStop::Abandoned))
            .count() as u64;
        Outcome {
            planner: planner.results,
            analyzer,
            jobs_per_worker,
            requeued: planner.requeued,
            abandoned,
            results_json: std::fs::read(report_dir.path().join("results.json"))
                .expect("the analyzer wrote results.json"),
        }
    });
    // A clean run leaves only iceoryx2's per-domain management segment.
    let prefix = msg::domain_prefix(&id).expect("prefix");
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .expect("/dev/shm")
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with(&prefix))
        .collect();
    assert!(
        left.iter().all(|name| name.ends_with("global_mgmt")) && left.len() <= 1,
        "a clean run left {left:?}"
    );
    msg::sweep_study_files(&id).expect("sweep");
    assert_eq!(msg::cleanup::count_shm_files(&id).expect("count"), 0);
    outcome
}

fn bits(results: &BTreeMap<u64, JobResult>) -> Vec<(u64, u32, [u64; 7])> {
    results
        .values()
        .map(|r| {
            let o = r.outputs;
            (
                r.job_id,
                r.status,
                [
                    o.w,
                    o.w_front,
                    o.w_rear,
                    o.w_centre,
                    o.rms_front_m_s2,
                    o.rms_centre_m_s2,
                    o.rms_rear_m_s2,
                ]
                .map(f64::to_bits),
            )
        })
        .collect()
}

#[test]
fn the_study_flows_through_both_phases_with_identical_results_for_one_or_eight_workers() {
    let plan = StudyConfig::from_toml(&reduced_config())
        .and_then(|c| c.check())
        .expect("reduced config is valid");
    let phase_one = plan.phase_one().len();

    let one = run(&plan, vec![WorkerOptions::default()]);
    // Eight workers on two cores; one vanishes mid-study holding a job.
    let mut pool = vec![WorkerOptions::default(); 8];
    pool[1].abandon_after = Some(3);
    let eight = run(&plan, pool);
    assert!(one.planner.len() > phase_one, "phase two ran");
    assert_eq!(one.jobs_per_worker, vec![one.planner.len()]);
    assert!(one.planner.values().all(|r| r.status == status::OK));
    // The analyzer saw exactly what the planner accepted.
    assert_eq!(bits(&one.analyzer), bits(&one.planner));
    // Same config, other pool, a lost worker: bit-identical results.
    assert_eq!(bits(&eight.planner), bits(&one.planner));
    assert_eq!(eight.results_json, one.results_json, "same report figures");
    // Under load the others may finish before the quitter takes the job it
    // would abandon; whenever it does vanish, the job it took (and perhaps
    // the one it had asked ahead for) is re-queued once.
    assert!(eight.requeued >= eight.abandoned);
    assert!(eight.requeued <= eight.abandoned * msg::WORK_REQUESTS_AHEAD as u64);
    assert_eq!(
        eight.jobs_per_worker.iter().sum::<usize>(),
        one.planner.len()
    );
    // Each result equals a direct simulator call.
    for job in plan.phase_one().iter().take(3) {
        let direct = job.case.check().expect("valid").run().expect("runs");
        assert_eq!(one.planner[&job.id].outputs.w.to_bits(), direct.w.to_bits());
    }
}

/// Scaling and messaging cost on the real simulator: the same ≥ 1000
/// time-domain simulations through planner and 1 or 2 worker threads.
/// A measurement, not a check:
/// `cargo test --release -p railopt-tests -- --ignored --nocapture scaling`.
#[test]
#[ignore = "measurement, not a check"]
fn scaling_one_vs_two_workers_on_time_domain_simulations() {
    use railopt_planner::node::{FixedPlan, PlannedJob};
    let plan = StudyConfig::from_toml(&reduced_config())
        .and_then(|c| c.check())
        .expect("reduced config is valid");
    let base = plan.phase_one();
    let n = 1200usize;
    let jobs: Vec<PlannedJob> = (0..n)
        .map(|i| {
            let mut case = base[i % base.len()].case.clone();
            case.settings.track.seed = i as u64;
            PlannedJob {
                id: i as u64,
                stage: serde_json::Value::Null,
                case,
            }
        })
        .collect();
    let fixed = FixedPlan {
        first: jobs,
        second: Vec::new(),
    };
    for workers in [1usize, 2] {
        let id = domain();
        let config = msg::domain_config(&id).expect("domain");
        let started = std::time::Instant::now();
        std::thread::scope(|s| {
            let planner = s.spawn(|| {
                run_planner::<ipc::Service>(
                    &config,
                    &fixed,
                    &PlannerOptions {
                        consumers: 1,
                        ..Default::default()
                    },
                )
            });
            s.spawn(|| count_and_complete(&config, n));
            for _ in 0..workers {
                let config = &config;
                s.spawn(move || {
                    run_worker::<ipc::Service>(config, &WorkerOptions::default(), simulate)
                });
            }
            let summary = planner.join().expect("planner thread").expect("planner");
            assert_eq!(summary.results.len(), n);
        });
        let elapsed = started.elapsed().as_secs_f64();
        println!(
            "{workers} worker(s): {n} simulations in {elapsed:.2} s ({:.2} ms/job)",
            elapsed * 1e3 / n as f64
        );
        msg::sweep_study_files(&id).expect("sweep");
    }
}

/// Messaging cost per job: no-op jobs (the worker answers at once) through
/// planner, worker(s) and a consumer: request, reply, result, accepted and
/// every wake-up. A measurement, not a check.
#[test]
#[ignore = "measurement, not a check"]
fn messaging_cost_per_noop_job() {
    use railopt_planner::node::{FixedPlan, PlannedJob};
    let n = 5000usize;
    let fixed = FixedPlan {
        first: (0..n as u64)
            .map(|id| PlannedJob {
                id,
                stage: serde_json::Value::Null,
                case: Default::default(),
            })
            .collect(),
        second: Vec::new(),
    };
    for workers in [1usize, 2] {
        let id = domain();
        let config = msg::domain_config(&id).expect("domain");
        let started = std::time::Instant::now();
        std::thread::scope(|s| {
            let planner = s.spawn(|| {
                run_planner::<ipc::Service>(
                    &config,
                    &fixed,
                    &PlannerOptions {
                        consumers: 1,
                        ..Default::default()
                    },
                )
            });
            let consumer = s.spawn(|| count_and_complete(&config, n));
            for _ in 0..workers {
                let config = &config;
                s.spawn(move || {
                    run_worker::<ipc::Service>(config, &WorkerOptions::default(), |_| {
                        Ok(railopt_messages::RunOutputs::default())
                    })
                });
            }
            assert_eq!(
                planner
                    .join()
                    .expect("planner thread")
                    .expect("planner")
                    .results
                    .len(),
                n
            );
            let steady = consumer.join().expect("consumer thread").as_secs_f64();
            println!(
                "{workers} worker(s): steady state {:.1} us/job (first to last accepted result)",
                steady * 1e6 / (n - 1) as f64
            );
        });
        let elapsed = started.elapsed().as_secs_f64();
        println!(
            "{workers} worker(s): {n} no-op jobs in {elapsed:.3} s wall, start-up and shutdown included = {:.1} us/job",
            elapsed * 1e6 / n as f64
        );
        msg::sweep_study_files(&id).expect("sweep");
    }
}

#[test]
fn a_resumed_study_reruns_nothing_and_replays_the_journal_bit_exactly() {
    let plan = StudyConfig::from_toml(&reduced_config())
        .and_then(|c| c.check())
        .expect("reduced config is valid");
    let dir = tempfile::tempdir().expect("temp dir");
    let journal = dir.path().join("runs.jsonl");
    let first = run_with(
        &plan,
        vec![WorkerOptions::default()],
        Some((&journal, false)),
    );
    let text = std::fs::read_to_string(&journal).expect("journal");
    assert_eq!(text.lines().count(), first.planner.len());
    let second = run_with(
        &plan,
        vec![WorkerOptions::default()],
        Some((&journal, true)),
    );
    assert_eq!(second.jobs_per_worker, vec![0], "nothing ran twice");
    assert_eq!(bits(&second.analyzer), bits(&first.analyzer));
    assert_eq!(
        std::fs::read_to_string(&journal).expect("journal"),
        text,
        "journal unchanged"
    );
}

/// Stands in for fitter + analyzer: counts accepted results, then completes.
/// Returns the time from the first to the last accepted result, which
/// leaves out start-up (nodes meeting, first request retried at the idle
/// tick) and shutdown.
fn count_and_complete(config: &iceoryx2::config::Config, n: usize) -> std::time::Duration {
    use iceoryx2::node::NodeBuilder;
    use railopt_messages::Completion;
    let node = NodeBuilder::new()
        .config(config)
        .create::<ipc::Service>()
        .expect("node");
    let sub = msg::open_pubsub::<ipc::Service, JobResult>(&node, &msg::ACCEPTED_SPEC)
        .expect("accepted")
        .subscriber_builder()
        .create()
        .expect("subscriber");
    let listener = msg::open_event(&node, msg::ACCEPTED)
        .expect("event")
        .listener_builder()
        .create()
        .expect("listener");
    msg::announce_consumer(&node).expect("announce");
    let complete = msg::blocking_publisher(
        &msg::open_pubsub::<ipc::Service, Completion>(&node, &msg::COMPLETE_SPEC)
            .expect("complete"),
        msg::COMPLETE,
    )
    .expect("publisher");
    let notifier = msg::open_event(&node, msg::COMPLETE)
        .expect("event")
        .notifier_builder()
        .create()
        .expect("notifier");
    let mut seen = 0;
    let mut first = None;
    while seen < n {
        listener
            .timed_wait(|_| {}, msg::IDLE_CHECK_INTERVAL)
            .expect("wait");
        while let Some(_sample) = sub.receive().expect("receive") {
            first.get_or_insert_with(std::time::Instant::now);
            seen += 1;
        }
    }
    let steady = first.map(|t| t.elapsed()).unwrap_or_default();
    complete
        .send_copy(Completion {
            ok: 1,
            reserved: 0,
            message: Default::default(),
        })
        .expect("send");
    notifier.notify().expect("notify");
    steady
}
