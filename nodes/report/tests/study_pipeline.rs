//! The study's analysis end to end without the node set: every job of a
//! reduced study simulated directly, the surrogate fitted, the decision
//! taken, the report rendered, and its numbers checked against the
//! simulator and the results file.

#![allow(clippy::unwrap_used)]

use railopt_analysis::outcomes::Outcomes;
use railopt_analysis::study::{SnSource, assemble, decide, fit_surrogates};
use railopt_report::{histories, render};
use railopt_simulator::SimulationCase;
use railopt_study::study::{Job, ParamSet, Stage, StudyConfig};

/// The surrogate input of a built-in case of the paper's factors, read off
/// the case itself: `[kpz, cpz, ksz, csz, speed, load share, radius]`.
fn point_of(case: &SimulationCase) -> Vec<f64> {
    let c = &case.condition;
    let mut point = case.suspension.values().to_vec();
    point.extend([
        c.speed_kmh,
        c.load.fraction(),
        c.radius_m.unwrap_or(f64::INFINITY),
    ]);
    point
}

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
[montecarlo]
runs = 8
"#;

fn run(jobs: &[Job], results: &mut Outcomes) {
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

#[test]
fn reduced_study_end_to_end() {
    let plan = StudyConfig::from_toml(REDUCED).unwrap().check().unwrap();
    let mut results = Outcomes::new();
    run(&plan.phase_one(), &mut results);
    let surrogates = fit_surrogates(&plan, &results).unwrap();
    let model = &surrogates.w;
    let robust = decide(&plan, &surrogates, &results).unwrap();
    assert!(!robust.decision.candidates.is_empty());
    // As the analyzer node keeps them: the Monte Carlo runs' W in a table.
    results.set_montecarlo(robust.phase_two.montecarlo.ids());
    // The best run is the inner run of largest surrogate S/N among those
    // that keep the limits.
    let limits = robust.limits.as_ref().unwrap();
    let sn: Vec<f64> = robust.analysis.runs.iter().map(|r| r.sn).collect();
    let best = (0..sn.len())
        .filter(|&run| limits.inner_feasible[run])
        .max_by(|&a, &b| sn[a].total_cmp(&sn[b]).then(b.cmp(&a)))
        .unwrap();
    assert_eq!(
        robust.candidates[0].control.numbers(),
        plan.inner_control(best)
    );
    // Every candidate says where its predicted S/N comes from, and carries
    // the surrogate's S/N at its point, computed here independently from
    // the W model over the outer conditions.
    let surrogate_sn_at = |control: Vec<f64>| {
        let w: Vec<f64> = plan
            .outer_conditions()
            .iter()
            .map(|noise| {
                let x = point_of(&plan.case_at(&plan.point(&control, noise)).unwrap());
                model.predict(&x).unwrap().value
            })
            .collect();
        railopt_analysis::sn_ratio(plan.config.robust.goal, &w).unwrap()
    };
    for c in &robust.candidates {
        let expected = surrogate_sn_at(c.control.numbers());
        assert!(
            (c.surrogate_sn - expected).abs() < 1e-9,
            "{}: {} against {expected}",
            c.name,
            c.surrogate_sn
        );
        match c.name.as_str() {
            "main-effects" => assert_eq!(c.predicted_by, SnSource::MainEffects),
            _ => {
                assert_eq!(c.predicted_by, SnSource::Surrogate);
                assert!((c.predicted_sn - c.surrogate_sn).abs() < 1e-9, "{}", c.name);
            }
        }
    }
    // The continuous optimum is at least as good as any feasible array run,
    // on the surrogate it maximised.
    let continuous = robust.continuous.as_ref().unwrap();
    assert!(
        continuous.sn >= sn[best] - 1e-9,
        "{} < {}",
        continuous.sn,
        sn[best]
    );

    let phase_two = plan.phase_two(&robust.decision).unwrap().jobs(&plan);
    run(&phase_two, &mut results);
    let assembled = assemble(&plan, &surrogates, &robust, &results).unwrap();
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
            let Some(Ok(ride)) = results.get(job.id) else {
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
            let point = plan.point(&plan.inner_control(inner), &plan.outer_conditions()[outer]);
            let case = plan.case_at(&point).unwrap();
            let predicted = model.predict(&point_of(&case)).unwrap().value;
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

/// The reduced study with one limit, on the air springs' travel.
fn with_travel_limit(max_mm: f64) -> railopt_study::study::StudyPlan {
    let text = format!("{REDUCED}[constraints.limits]\nsecondary_travel_max_mm = {max_mm:?}\n");
    StudyConfig::from_toml(&text).unwrap().check().unwrap()
}

#[test]
fn a_tight_travel_limit_moves_every_candidate_onto_feasible_ground_and_the_simulator_confirms_it() {
    // A limit no design reaches: the unconstrained choices.
    let loose = with_travel_limit(1000.0);
    let mut results = Outcomes::new();
    run(&loose.phase_one(), &mut results);
    let surrogates = fit_surrogates(&loose, &results).unwrap();
    assert_eq!(surrogates.outputs.len(), 1);
    let free = decide(&loose, &surrogates, &results).unwrap();
    let free_limits = free.limits.as_ref().unwrap();
    assert!(free_limits.refused.is_empty());
    assert!(free_limits.inner_feasible.iter().all(|&f| f));
    let travel = surrogates.output("secondary_travel_max_mm").unwrap();
    let outer = loose.outer_conditions();
    let worst_of = |s: Vec<f64>| {
        outer
            .iter()
            .map(|c| {
                let point = point_of(&loose.case_at(&loose.point(&s, c)).unwrap());
                travel.predict(&point).unwrap().value
            })
            .fold(f64::NEG_INFINITY, f64::max)
    };
    // The worst cases are the surrogate's maxima over the outer array.
    for (run, row) in free_limits.inner_worst.iter().enumerate() {
        assert_eq!(
            row[0].to_bits(),
            worst_of(loose.inner_control(run)).to_bits()
        );
    }

    // A limit whose bound lies between the least-travelling inner run and
    // the unconstrained best run: some runs keep it, and the choice that W
    // alone prefers does not.
    let mut worst: Vec<f64> = free_limits.inner_worst.iter().map(|row| row[0]).collect();
    worst.sort_by(f64::total_cmp);
    let free_best = &free.candidates[0];
    let best_worst = worst_of(free_best.control.numbers());
    assert!(
        worst[0] < best_worst,
        "an inner run travels less than the unconstrained best run"
    );
    let target = 0.5 * (worst[0] + best_worst);
    let travel_limit = &free_limits.limits[0];
    // The crossed design's shortfall, recomputed from its runs: how far the
    // surrogate's worst case of an inner run fell below the simulated one.
    let mut simulated_worst = vec![f64::NEG_INFINITY; free_limits.inner_worst.len()];
    for job in loose.phase_one() {
        if let Stage::Truth { inner, .. } = job.stage {
            let Some(Ok(outputs)) = results.get(job.id) else {
                panic!("failed")
            };
            let travel = outputs.get("secondary_travel_max_mm").unwrap();
            simulated_worst[inner] = simulated_worst[inner].max(travel);
        }
    }
    let shortfall = simulated_worst
        .iter()
        .zip(&free_limits.inner_worst)
        .map(|(simulated, surrogate)| (simulated - surrogate[0]).max(0.0))
        .fold(0.0, f64::max);
    assert_eq!(travel_limit.crossed_shortfall, Some(shortfall));
    let error = travel_limit.surrogate_error.max(
        travel_limit
            .crossed_shortfall
            .expect("the reduced study simulates the crossed design"),
    );
    // The bound is the limit less its margin, the larger of 5 % of the
    // limit and the surrogate's error: the limit that puts it at `target`.
    let max_mm = if 0.05 * target / 0.95 >= error {
        target / 0.95
    } else {
        target + error
    };
    let tight = with_travel_limit(max_mm);
    let limited = decide(&tight, &surrogates, &results).unwrap();
    let limits = limited.limits.as_ref().unwrap();
    let bound = limits.limits[0].surrogate_bound();
    assert!(
        (bound - target).abs() < 1e-9 * max_mm,
        "{bound} vs {target}"
    );
    let feasible = limits.inner_feasible.iter().filter(|&&f| f).count();
    assert!(feasible > 0 && feasible < limits.inner_feasible.len());
    for (run, &ok) in limits.inner_feasible.iter().enumerate() {
        assert_eq!(ok, limits.inner_worst[run][0] <= bound, "T{}", run + 1);
    }
    // Every candidate keeps the bound on the surrogate, and none beats the
    // unconstrained S/N.
    for (candidate, row) in limited.candidates.iter().zip(&limits.candidate_worst) {
        assert!(
            row[0] <= bound + 1e-9 * max_mm,
            "{}: {}",
            candidate.name,
            row[0]
        );
        assert_eq!(
            row[0].to_bits(),
            worst_of(candidate.control.numbers()).to_bits()
        );
    }
    assert!(limited.candidates[0].predicted_sn <= free_best.predicted_sn);
    let refused = limits
        .refused
        .iter()
        .find(|r| r.candidate == "best-run")
        .expect("the unconstrained best run breaks the limit");
    assert_eq!(refused.breaks, vec!["secondary_travel_max_mm".to_owned()]);
    assert_eq!(refused.control, free_best.control);
    // The continuous optimum presses on the limit it was held to.
    let (free_cont, cont) = (
        free.continuous.as_ref().unwrap(),
        limited.continuous.as_ref().unwrap(),
    );
    assert!(cont.sn <= free_cont.sn + 1e-9);
    let binding = limits.binding.as_ref().unwrap();
    assert_eq!(
        binding.active_limits,
        vec!["secondary_travel_max_mm".to_owned()]
    );
    assert!(worst_of(cont.control.numbers()) >= bound - 1e-3 * max_mm);

    // The simulator's worst case per set over the validation conditions,
    // recomputed from the runs themselves.
    let phase_two = tight.phase_two(&limited.decision).unwrap().jobs(&tight);
    run(&phase_two, &mut results);
    let assembled = assemble(&tight, &surrogates, &limited, &results).unwrap();
    let confirmed = assembled.limits_confirmed.as_ref().unwrap();
    assert_eq!(confirmed.sets.len(), 1 + limited.candidates.len());
    let mut maxima = vec![f64::NEG_INFINITY; confirmed.sets.len()];
    for job in tight.phase_one().iter().chain(&phase_two) {
        if let Stage::Validation { set, .. } = job.stage {
            let row = match set {
                ParamSet::Initial => 0,
                ParamSet::Candidate(k) => k + 1,
            };
            let Some(Ok(outputs)) = results.get(job.id) else {
                panic!("failed")
            };
            maxima[row] = maxima[row].max(outputs.get("secondary_travel_max_mm").unwrap());
        }
    }
    for (row, worst) in confirmed.worst.iter().enumerate() {
        assert_eq!(worst[0].to_bits(), maxima[row].to_bits());
        assert_eq!(confirmed.feasible[row], worst[0] <= max_mm);
    }
}

#[test]
fn another_objective_is_the_response_fitted_and_judged() {
    // The car body's centre W, nominal-the-best about 2.0: the surrogate
    // the decision reads is that output's, and each inner run's S/N is
    // −10 log₁₀ of its mean squared deviation from the target.
    let text = format!(
        "{REDUCED}\n[objective]\noutput = \"w_centre\"\ngoal = \"nominal\"\ntarget = 2.0\n"
    );
    let plan = StudyConfig::from_toml(&text).unwrap().check().unwrap();
    assert_eq!(plan.required_outputs()[0], "w_centre");
    let mut results = Outcomes::new().with_response("w_centre");
    let training: Vec<Job> = plan
        .phase_one()
        .into_iter()
        .filter(|job| !matches!(job.stage, Stage::Validation { .. } | Stage::Sweep { .. }))
        .collect();
    run(&training, &mut results);
    let surrogates = fit_surrogates(&plan, &results).unwrap();
    for id in plan.fit_job_ids() {
        let Some(Ok(outputs)) = results.get(id) else {
            panic!("job {id} ran")
        };
        let centre = outputs.get("w_centre").unwrap();
        assert_eq!(results.response(id), Some(Ok(centre)));
        let job = plan.job(id).unwrap();
        let predicted = surrogates.w.predict(&job.point).unwrap().value;
        assert!(
            (predicted - centre).abs() < 1e-6 * centre,
            "the response's surrogate interpolates w_centre: {predicted} against {centre}"
        );
    }
    let robust = decide(&plan, &surrogates, &results).unwrap();
    for (row, run) in robust.surrogate_w.iter().zip(&robust.analysis.runs) {
        let msd = row.iter().map(|w| (w - 2.0).powi(2)).sum::<f64>() / row.len() as f64;
        let expected = -10.0 * msd.log10();
        assert!(
            (run.sn - expected).abs() < 1e-9,
            "{} against {expected}",
            run.sn
        );
    }
}
