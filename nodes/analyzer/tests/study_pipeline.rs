//! The study's analysis end to end without the node set: every job of a
//! reduced study simulated directly, the surrogate fitted, the decision
//! taken, the report rendered, and its numbers checked against the
//! simulator and the results file.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use railopt_analyzer::report::{histories, render};
use railopt_analyzer::study::{JobOutcome, assemble, decide, samples};
use railopt_fitter::fit;
use railopt_planner::study::{Job, ParamSet, Stage, StudyConfig, StudyPlan};

/// A small study: a short section and few extra points, so the whole
/// pipeline runs in seconds in the test profile.
const REDUCED: &str = r#"
[study]
name = "reduced"
[settings]
warmup_s = 3.0
record_s = 10.0
[settings.track]
section_length_m = 1000.0
[settings.curve]
tangent_length_m = 100.0
[training]
holdout_runs = 8
[validation]
extra_conditions = 4
[sweeps]
speed_kmh = [200.0, 260.0, 300.0]
radius_m = [6000.0, 9000.0]
[continuous]
starts = 3
"#;

fn run(jobs: &[Job], results: &mut BTreeMap<u64, JobOutcome>) {
    for job in jobs {
        let outcome = job
            .case
            .check()
            .and_then(|checked| checked.run())
            .map(|output| output.figures.into())
            .map_err(|error| error.to_string());
        results.insert(job.id, outcome);
    }
}

fn fitted(plan: &StudyPlan, results: &BTreeMap<u64, JobOutcome>) -> railopt_fitter::RbfModel {
    let training = samples(plan, &plan.fit_job_ids(), results).unwrap();
    let holdout = samples(plan, &plan.holdout_job_ids(), results).unwrap();
    let points: Vec<Vec<f64>> = training.iter().map(|s| s.inputs.clone()).collect();
    let values: Vec<f64> = training.iter().map(|s| s.ride.w).collect();
    let model = fit(
        &points,
        &values,
        Some(&plan.training_box()),
        &plan.config.surrogate,
    )
    .unwrap();
    let hp: Vec<Vec<f64>> = holdout.iter().map(|s| s.inputs.clone()).collect();
    let hv: Vec<f64> = holdout.iter().map(|s| s.ride.w).collect();
    let metrics = model.holdout(&hp, &hv).unwrap();
    model.with_holdout(metrics)
}

#[test]
fn reduced_study_end_to_end() {
    let plan = StudyConfig::from_toml(REDUCED).unwrap().check().unwrap();
    let mut results = BTreeMap::new();
    run(&plan.phase_one(), &mut results);
    let model = fitted(&plan, &results);
    let robust = decide(&plan, &model).unwrap();
    assert!(!robust.decision.candidates.is_empty());
    // The best run is the inner run of largest surrogate S/N.
    let sn: Vec<f64> = robust.analysis.runs.iter().map(|r| r.sn).collect();
    let best = (0..sn.len())
        .max_by(|&a, &b| sn[a].total_cmp(&sn[b]))
        .unwrap();
    assert_eq!(robust.analysis.best_run, best);
    // The continuous optimum is at least as good as any array run, on the
    // surrogate it maximised.
    let continuous = robust.continuous.as_ref().unwrap();
    assert!(
        continuous.sn >= sn[best] - 1e-9,
        "{} < {}",
        continuous.sn,
        sn[best]
    );

    let phase_two = plan.phase_two(&robust.decision).unwrap();
    run(&phase_two, &mut results);
    let assembled = assemble(&plan, &model, &robust, &results).unwrap();
    assert!(assembled.failures.is_empty());
    assert_eq!(assembled.simulations, results.len());

    // Validation figures are the simulator's own numbers: re-simulate a
    // few directly and compare bit for bit.
    for job in phase_two.iter().chain(plan.phase_one().iter()) {
        if let Stage::Validation { set, condition } = job.stage {
            let direct = job.case.check().unwrap().run().unwrap().figures.w;
            let reported = match set {
                ParamSet::Initial => assembled.validation.initial[condition],
                ParamSet::Candidate(k) => assembled.validation.candidates[k][condition],
            };
            assert_eq!(direct.to_bits(), reported.to_bits(), "{:?}", job.stage);
        }
    }
    // The comparison agrees with an independent computation.
    let before = &assembled.validation.initial;
    let after = &assembled.validation.candidates[0];
    let mean = |w: &[f64]| w.iter().sum::<f64>() / w.len() as f64;
    let range = |w: &[f64]| {
        w.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - w.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let cmp = &assembled.validation.comparisons[0];
    let improvement = 100.0 * (mean(before) - mean(after)) / mean(before);
    assert!((cmp.mean_improvement_percent - improvement).abs() < 1e-9);
    let reduction = 100.0 * (range(before) - range(after)) / range(before);
    assert!((cmp.range_reduction_percent - reduction).abs() < 1e-9);

    // Truth check: the simulated crossed design is what the simulator says.
    let truth = assembled.truth.as_ref().unwrap();
    for job in plan.phase_one() {
        if let Stage::Truth { inner, outer } = job.stage {
            let Ok(ride) = &results[&job.id] else {
                panic!("failed")
            };
            assert_eq!(truth.simulated_w[inner][outer], ride.w);
        }
    }
    // Its error figures, recomputed here from the surrogate and the
    // simulated W: RMSE over all combinations, and Kendall's tau of the two
    // S/N rankings by brute-force pair counting (no ties among 16 floats).
    let mut sse = 0.0;
    let mut count = 0.0;
    for (inner, row) in truth.simulated_w.iter().enumerate() {
        for (outer, simulated) in row.iter().enumerate() {
            let case = plan.case(plan.inner_suspension(inner), plan.outer_conditions()[outer]);
            let predicted = model.predict(&plan.surrogate_point(&case)).unwrap().value;
            sse += (predicted - simulated).powi(2);
            count += 1.0;
        }
    }
    assert!(((sse / count).sqrt() - truth.rmse).abs() < 1e-12);
    let sn_of = |w: &[f64]| -10.0 * (w.iter().map(|x| x * x).sum::<f64>() / w.len() as f64).log10();
    let sn_truth: Vec<f64> = truth.simulated_w.iter().map(|row| sn_of(row)).collect();
    let sn_surrogate: Vec<f64> = robust.surrogate_w.iter().map(|row| sn_of(row)).collect();
    let mut concordance = 0.0;
    let mut pairs = 0.0;
    for i in 0..sn_truth.len() {
        for j in i + 1..sn_truth.len() {
            let sign = ((sn_truth[i] - sn_truth[j]) * (sn_surrogate[i] - sn_surrogate[j])).signum();
            concordance += sign;
            pairs += 1.0;
        }
    }
    assert!((concordance / pairs - truth.kendall_tau_sn).abs() < 1e-12);

    // Default training box is narrower than the robust box: the report must
    // say the surrogate extrapolated.
    assert!(assembled.extrapolation.points_outside > 0);
    assert!(
        assembled
            .extrapolation
            .factors_outside
            .contains(&"kpz".to_owned())
    );

    let histories = histories(&plan, &assembled).unwrap();
    assert_eq!(histories.len(), 2);
    let files = render(&plan, &assembled, &histories).unwrap();
    let file = |name: &str| {
        files
            .iter()
            .find(|f| f.name == name)
            .unwrap_or_else(|| panic!("{name} missing"))
    };
    let report = String::from_utf8(file("report.md").contents.clone()).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&file("results.json").contents).unwrap();
    // The report's headline numbers are those of the results file.
    let improvement = json["validation"]["comparisons"][0]["mean_improvement_percent"]
        .as_f64()
        .unwrap();
    assert!(
        report.contains(&format!("{improvement:+.2} % improvement")),
        "report does not state {improvement:+.2}"
    );
    let rmse = json["truth"]["rmse"].as_f64().unwrap();
    assert!(report.contains(&format!("RMSE {rmse:.4}")));
    for svg in [
        "fig6_mean_sn.svg",
        "fig7_validation.svg",
        "fig8_time_history.svg",
        "spectrum.svg",
        "surrogate_vs_simulator.svg",
        "main_effects_sn.svg",
        "main_effects_mean.svg",
        "fig9_speed.svg",
        "fig9_radius.svg",
        "fig9_load.svg",
    ] {
        let text = String::from_utf8(file(svg).contents.clone()).unwrap();
        assert!(
            text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{svg}"
        );
    }
    for csv in [
        "training.csv",
        "validation.csv",
        "crossed_surrogate.csv",
        "sweeps.csv",
    ] {
        let text = String::from_utf8(file(csv).contents.clone()).unwrap();
        assert!(text.lines().count() > 1, "{csv}");
    }
    // The training table lists every training run.
    let training_csv = String::from_utf8(file("training.csv").contents.clone()).unwrap();
    assert_eq!(training_csv.lines().count(), 1 + 27);
}
