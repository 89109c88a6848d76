//! The whole study flow in one process: planner, workers, fitter and
//! analyzer as threads on `ipc::Service`, in a domain of their own.

use std::collections::BTreeMap;

use iceoryx2::prelude::ipc;
use railopt_analysis::study::JobOutcome;
use railopt_analyzer::{StudyReport, outcome, run_analyzer};
use railopt_fitter::run_fitter;
use railopt_messages::{self as msg, JobResult, status};
use railopt_planner::{PlannerOptions, run_planner};
use railopt_study::study::{StudyConfig, StudyPlan};
use railopt_worker::{WorkerOptions, WorkerStop, run_worker, simulate};

use crate::common::{domain, reduced_config};

struct Outcome {
    planner: BTreeMap<u64, JobResult>,
    analyzer: BTreeMap<u64, JobOutcome>,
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
    let task = plan.fit_task();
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
        // Quitters run first and alone, so each really takes the job it
        // vanishes with; the rest of the pool starts once they are gone.
        let (quitters, pool): (Vec<_>, Vec<_>) = workers
            .into_iter()
            .partition(|options| options.abandon_after.is_some());
        let mut summaries: Vec<_> = quitters
            .iter()
            .map(|options| run_worker::<ipc::Service>(&config, options, simulate).expect("quitter"))
            .collect();
        let workers: Vec<_> = pool
            .into_iter()
            .map(|options| {
                let config = &config;
                s.spawn(move || run_worker::<ipc::Service>(config, &options, simulate))
            })
            .collect();
        let planner = planner.join().expect("planner thread").expect("planner");
        fitter.join().expect("fitter thread").expect("fitter");
        let analyzer = analyzer.join().expect("analyzer thread").expect("analyzer");
        summaries.extend(
            workers
                .into_iter()
                .map(|w| w.join().expect("worker thread").expect("worker")),
        );
        let jobs_per_worker = summaries.iter().map(|w| w.jobs.len()).collect();
        let abandoned = summaries
            .iter()
            .filter(|w| matches!(w.stop, WorkerStop::Abandoned))
            .count() as u64;
        Outcome {
            planner: planner.results,
            analyzer: analyzer.to_map(),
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

/// A result's job id, and every output by name as bits or its error.
type ResultBits = (u64, Result<Vec<(String, u64)>, String>);

/// Every output of every result, as bits.
fn bits(results: &BTreeMap<u64, JobOutcome>) -> Vec<ResultBits> {
    results
        .iter()
        .map(|(id, outcome)| {
            let all = outcome.as_ref().map(|o| {
                let mut all = vec![("w".to_owned(), o.w.to_bits())];
                all.extend(o.extra.iter().map(|(k, v)| (k.clone(), v.to_bits())));
                all
            });
            (*id, all.map_err(Clone::clone))
        })
        .collect()
}

/// The planner's accepted results as the analysis reads them.
fn outcomes(results: &BTreeMap<u64, JobResult>) -> BTreeMap<u64, JobOutcome> {
    results.iter().map(|(id, r)| (*id, outcome(r))).collect()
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
    // The analyzer saw exactly what the planner accepted, and kept only W
    // of the Monte Carlo stage's runs (the last ids).
    let samples = plan.montecarlo_samples().len();
    let phase_two = one.planner.len() - phase_one;
    let candidates = (phase_two - samples) / (plan.jobs_per_candidate() + samples);
    assert_eq!(plan.phase_two_jobs(candidates), phase_two);
    let first_montecarlo = (one.planner.len() - (candidates + 1) * samples) as u64;
    let mut expected = outcomes(&one.planner);
    for (_, outcome) in expected.range_mut(first_montecarlo..) {
        let outputs = outcome.as_mut().expect("a run");
        assert!(!outputs.extra.is_empty(), "the planner has every output");
        outputs.extra.clear();
    }
    assert_eq!(bits(&one.analyzer), bits(&expected));
    // Same config, other pool, a lost worker: bit-identical results.
    assert_eq!(
        bits(&outcomes(&eight.planner)),
        bits(&outcomes(&one.planner))
    );
    assert_eq!(eight.results_json, one.results_json, "same report figures");
    // The quitter vanished holding the job it took (and perhaps the one it
    // had asked ahead for); each was re-queued once and run by another.
    assert_eq!(eight.abandoned, 1, "the quitter ran first and vanished");
    assert!(
        (1..=msg::WORK_REQUESTS_AHEAD as u64).contains(&eight.requeued),
        "{} re-queued",
        eight.requeued
    );
    assert_eq!(
        eight.jobs_per_worker.iter().sum::<usize>(),
        one.planner.len()
    );
    // Each result equals a direct simulator call.
    for job in plan.phase_one().iter().take(3) {
        let direct = job.case.check().expect("valid").run().expect("runs");
        assert_eq!(
            one.planner[&job.id].outputs.w.to_bits(),
            direct.figures.w.to_bits()
        );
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
