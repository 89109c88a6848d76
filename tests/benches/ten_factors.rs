//! Fit, decision and report of a study of ten factors with 100 training
//! points, in process: six control and four noise factors of an external
//! model's own (`railopt-job/2`), a 100-point Latin hypercube to train on,
//! 20 hold-out points, the crossed design of the factors' levels, the
//! continuous search, a lower limit and 250 Monte Carlo samples a set. The
//! runs themselves are a closed form, answered before the clock starts:
//! what is timed is what the fitter and the analyzer do.
//!
//! `cargo bench -p railopt-tests --bench ten_factors` prints a warm-up
//! round and three measured rounds with their parts, and the median.
//! Target (docs/performance.md): under 1 s.

use std::time::Instant;

use railopt_analysis::outcomes::Outcomes;
use railopt_analysis::study::{decide, fit_surrogates};
use railopt_simulator::protocol::ModelOutputs;
use railopt_study::study::{Job, StudyConfig, StudyPlan};

const ROUNDS: usize = 3;
const TARGET_S: f64 = 1.0;

const CONTROL: [&str; 6] = [
    "k1_kn_per_m",
    "k2_kn_per_m",
    "c1_kns_per_m",
    "c2_kns_per_m",
    "k3_kn_per_m",
    "c3_kns_per_m",
];
const NOISE: [&str; 4] = ["speed_kmh", "conicity", "track_quality", "mass_t"];

fn config() -> String {
    let names = |list: &[&str]| {
        list.iter()
            .map(|name| format!("\"{name}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut levels = String::new();
    for (k, name) in CONTROL.iter().chain(&NOISE).enumerate() {
        let centre = 10.0 + 5.0 * k as f64;
        levels.push_str(&format!(
            "{name} = [{}, {centre}, {}]\n",
            0.8 * centre,
            1.2 * centre
        ));
    }
    let initial: String = CONTROL
        .iter()
        .enumerate()
        .map(|(k, name)| format!("{name} = {}\n", 10.0 + 5.0 * k as f64))
        .collect();
    format!(
        "[factors]\ncontrol = [{}]\nnoise = [{}]\n\
         [objective]\noutput = \"y\"\n\
         [simulator]\nkind = \"external\"\ncommand = [\"model\"]\nprotocol = \"railopt-job/2\"\n\
         [initial]\n{initial}\
         [training]\ndesign = \"lhs\"\nruns = 100\nholdout_runs = 20\nspan = \"robust-box\"\n[training.levels]\n{levels}\
         [robust]\ninner_array = \"auto\"\nouter_array = \"auto\"\ntruth_check = false\n[robust.levels]\n{levels}\
         [constraints.limits]\nz = {{ min = 0.5 }}\n",
        names(&CONTROL),
        names(&NOISE),
    )
}

/// The closed form standing in for the model: a bowl in the control
/// factors scaled by the noise, and a limit output.
fn outputs(point: &[f64]) -> ModelOutputs {
    let bowl: f64 = point[..6]
        .iter()
        .enumerate()
        .map(|(k, v)| ((v - (10.0 + 5.0 * k as f64) * 1.05) / (10.0 + 5.0 * k as f64)).powi(2))
        .sum();
    let noise: f64 = 1.0 + point[6..].iter().map(|v| 0.01 * v).sum::<f64>();
    let y = noise * bowl.exp();
    let z = point[0] / 10.0 - 0.1 * point[7] / 40.0;
    ModelOutputs {
        w: f64::NAN,
        extra: [("y".to_owned(), y), ("z".to_owned(), z)]
            .into_iter()
            .collect(),
    }
}

fn answer(jobs: &[Job], results: &mut Outcomes) {
    for job in jobs {
        results.insert(job.id, Ok(outputs(&job.point)));
    }
}

/// Every job of the study answered: phase one, then the decision's phase
/// two (the decision taken once, outside the clock).
fn answered(plan: &StudyPlan) -> Outcomes {
    let mut results = Outcomes::new().with_response("y");
    answer(&plan.phase_one(), &mut results);
    let surrogates = fit_surrogates(plan, &results).unwrap_or_else(|e| panic!("fit: {e}"));
    let robust = decide(plan, &surrogates, &results).unwrap_or_else(|e| panic!("decision: {e}"));
    results.set_montecarlo(robust.phase_two.montecarlo.ids());
    answer(&robust.phase_two.jobs(plan), &mut results);
    results
}

/// One round: fit, decision and report, each timed.
fn round(plan: &StudyPlan, results: &Outcomes) -> [f64; 4] {
    let start = Instant::now();
    let surrogates = fit_surrogates(plan, results).unwrap_or_else(|e| panic!("fit: {e}"));
    let fitted = start.elapsed().as_secs_f64();
    let robust = decide(plan, &surrogates, results).unwrap_or_else(|e| panic!("decision: {e}"));
    let decided = start.elapsed().as_secs_f64();
    let files = railopt_report::report_files(plan, &surrogates, &robust, results)
        .unwrap_or_else(|e| panic!("report: {e}"));
    assert!(files.iter().any(|file| file.name == "report.md"));
    let total = start.elapsed().as_secs_f64();
    [fitted, decided - fitted, total - decided, total]
}

fn main() {
    let plan = StudyConfig::from_toml(&config())
        .and_then(|config| config.check())
        .unwrap_or_else(|e| panic!("the ten-factor study: {e}"));
    assert_eq!(plan.factors().len(), 10);
    let results = answered(&plan);
    let _warm_up = round(&plan, &results);
    let mut totals = Vec::new();
    for i in 0..ROUNDS {
        let [fit, decision, report, total] = round(&plan, &results);
        println!(
            "ten-factor study, round {}: fit {fit:.3} s, decision {decision:.3} s, report {report:.3} s, total {total:.3} s",
            i + 1
        );
        totals.push(total);
    }
    totals.sort_by(f64::total_cmp);
    let median = totals[ROUNDS / 2];
    println!(
        "ten-factor study: median {median:.3} s (rounds {:.3}–{:.3} s); target under {TARGET_S} s: {}",
        totals[0],
        totals[ROUNDS - 1],
        if median < TARGET_S { "met" } else { "NOT met" }
    );
}
