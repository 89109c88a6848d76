//! Speed of the node set, in-process (planner, workers and a stand-in
//! consumer as threads on `ipc::Service`, each run in its own domain):
//!
//! * messaging cost per job: 5000 no-op jobs (the worker answers at once),
//!   so what is measured is request, reply, result, accepted and every
//!   wake-up;
//! * scaling: the same 1200 time-domain simulations with 1 and 2 workers.
//!
//! `cargo bench -p railopt-tests --bench node_set` prints each of three
//! rounds (after one warm-up round) and their median; the targets are in
//! the README.

#[path = "../common.rs"]
mod common;
mod support;

use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use railopt_messages::{self as msg, CaseWire};
use railopt_planner::{FixedPlan, PlannedJob, PlannerOptions, run_planner};
use railopt_study::study::StudyConfig;
use railopt_worker::{JobOutcome, WorkerOptions, run_worker, simulate};

const ROUNDS: usize = 3;

fn main() {
    let noop = |_: &CaseWire| -> JobOutcome { Ok(railopt_messages::RunOutputs::default()) };
    let n = 5000;
    let fixed = support::default_cases(n as u64);
    // A first round pays for page faults in fresh shared memory; it is a
    // warm-up, not a figure.
    run(&fixed, 1, noop);
    for workers in [1, 2] {
        let runs: Vec<Run> = (0..ROUNDS).map(|_| run(&fixed, workers, noop)).collect();
        report(
            &format!("messaging, {n} no-op jobs, {workers} worker(s)"),
            &runs,
            n,
            1e6,
            "us/job",
        );
    }

    let plan = StudyConfig::from_toml(&common::reduced_config())
        .and_then(|c| c.check())
        .expect("the reduced config is valid");
    let base = plan.phase_one();
    let n = 1200;
    let fixed = FixedPlan {
        first: (0..n)
            .map(|i| {
                let mut case = base[i % base.len()].case.clone();
                case.settings.track.seed = i as u64;
                // The time solver, as the figures in the README were
                // measured with.
                case.settings.solver = railopt_simulator::SolverKind::Time;
                PlannedJob {
                    id: i as u64,
                    stage: serde_json::Value::Null,
                    factors: Default::default(),
                    case,
                }
            })
            .collect(),
        second: Vec::new(),
    };
    let mut medians = Vec::new();
    for workers in [1, 2] {
        let runs: Vec<Run> = (0..ROUNDS)
            .map(|_| run(&fixed, workers, simulate))
            .collect();
        medians.push(report(
            &format!("scaling, {n} time-domain simulations, {workers} worker(s)"),
            &runs,
            n,
            1e3,
            "ms/job",
        ));
    }
    println!(
        "scaling: 1 -> 2 workers {:.2}x (median wall times)",
        medians[0] / medians[1]
    );
}

/// One run: wall time from start to planner exit, and the steady state
/// from the first to the last accepted result (no start-up, no shutdown).
struct Run {
    wall: Duration,
    steady: Duration,
}

fn run(fixed: &FixedPlan, workers: usize, exec: fn(&CaseWire) -> JobOutcome) -> Run {
    let n = fixed.first.len();
    let id = common::domain();
    let config = msg::domain_config(&id).expect("domain");
    let started = Instant::now();
    let steady = std::thread::scope(|s| {
        let planner = s.spawn(|| {
            run_planner::<ipc::Service>(
                &config,
                fixed,
                &PlannerOptions {
                    consumers: 1,
                    ..Default::default()
                },
            )
        });
        let consumer = s.spawn(|| support::count_and_complete(&config, n));
        for _ in 0..workers {
            let config = &config;
            s.spawn(move || run_worker::<ipc::Service>(config, &WorkerOptions::default(), exec));
        }
        let summary = planner.join().expect("planner thread").expect("planner");
        assert_eq!(summary.results.len(), n, "every job accepted");
        consumer.join().expect("consumer thread")
    });
    let wall = started.elapsed();
    msg::sweep_study_files(&id).expect("sweep");
    Run { wall, steady }
}

/// Prints every round and the medians; returns the median wall time in s.
fn report(what: &str, runs: &[Run], n: usize, scale: f64, unit: &str) -> f64 {
    let per_job = |d: Duration, jobs: usize| d.as_secs_f64() * scale / jobs as f64;
    let mut steady: Vec<f64> = runs.iter().map(|r| per_job(r.steady, n - 1)).collect();
    let mut wall: Vec<f64> = runs.iter().map(|r| r.wall.as_secs_f64()).collect();
    println!(
        "{what}: steady state {} {unit}; wall {} s",
        steady
            .iter()
            .map(|x| format!("{x:.1}"))
            .collect::<Vec<_>>()
            .join(" / "),
        wall.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(" / ")
    );
    steady.sort_by(f64::total_cmp);
    wall.sort_by(f64::total_cmp);
    let (s, w) = (steady[steady.len() / 2], wall[wall.len() / 2]);
    println!(
        "{what}: median steady state {s:.1} {unit}, median wall {w:.3} s ({:.1} {unit} with start-up and shutdown)",
        w * scale / n as f64
    );
    w
}
