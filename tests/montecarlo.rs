//! The Monte Carlo stage seen from its files: the journal alone holds every
//! sampled condition, track seed and W, and the statistics of
//! `results.json` follow from it.

use std::collections::BTreeMap;

use railopt_analysis::montecarlo::{MonteCarloResults, set_statistics};
use railopt_study::study::StudyConfig;

use crate::common::reduced_config;
use crate::process::{results_json, study_to};

/// One Monte Carlo line of `runs.jsonl`.
struct Line {
    sample: usize,
    inputs: serde_json::Value,
    seed: u64,
    w: f64,
}

#[test]
fn the_monte_carlo_statistics_follow_from_the_journal_alone() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config_path = dir.path().join("study.toml");
    let config_text = reduced_config();
    std::fs::write(&config_path, &config_text).expect("write config");
    let out = dir.path().join("out");
    study_to(&out, Some(&config_path));

    // Group the journal's Monte Carlo lines by parameter set: "initial" is
    // set 0, candidate k is set k + 1 (the order of results.json).
    let journal = std::fs::read_to_string(out.join("runs.jsonl")).expect("journal");
    let mut sets: BTreeMap<usize, Vec<Line>> = BTreeMap::new();
    for text in journal.lines() {
        let line: serde_json::Value = serde_json::from_str(text).expect("a JSON line");
        let stage = &line["stage"];
        if stage["stage"] != "monte-carlo" {
            continue;
        }
        let set = match &stage["set"] {
            serde_json::Value::String(name) if name == "initial" => 0,
            other => 1 + other["candidate"].as_u64().expect("a candidate index") as usize,
        };
        sets.entry(set).or_default().push(Line {
            sample: stage["sample"].as_u64().expect("a sample index") as usize,
            inputs: line["inputs"]["condition"].clone(),
            seed: line["seed"].as_u64().expect("a seed"),
            w: line["outputs"]["w"].as_f64().expect("W"),
        });
    }
    let config = StudyConfig::from_toml(&config_text).expect("the config");
    let runs = config.montecarlo.runs;
    assert_eq!(
        sets.len(),
        3,
        "the initial suspension and the two candidates"
    );
    for lines in sets.values_mut() {
        lines.sort_by_key(|line| line.sample);
        assert_eq!(lines.len(), runs);
    }

    // Common random numbers: sample i has one condition and one track in
    // every set, and every sample its own track.
    let initial = &sets[&0];
    for lines in sets.values() {
        for (a, b) in lines.iter().zip(initial) {
            assert_eq!((&a.inputs, a.seed), (&b.inputs, b.seed));
        }
    }
    let seeds: std::collections::BTreeSet<u64> = initial.iter().map(|line| line.seed).collect();
    assert_eq!(seeds.len(), runs, "a new track per run");

    let results = results_json(&out);
    let reported: MonteCarloResults =
        serde_json::from_value(results["montecarlo"].clone()).expect("the Monte Carlo results");
    let mc = &config.montecarlo;
    let w = |set: usize| sets[&set].iter().map(|line| line.w).collect::<Vec<f64>>();
    for (k, set) in reported.sets.iter().enumerate() {
        let values = w(k);
        // The simple figures by hand.
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        assert_eq!(set.mean_w.to_bits(), mean.to_bits(), "{}", set.name);
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let rank = (0.95 * runs as f64).ceil() as usize;
        assert_eq!(set.p95_w, sorted[rank - 1]);
        let above = values.iter().filter(|&&x| x > mc.limit_w).count();
        assert_eq!(set.exceedances, above);
        // Everything else, intervals included, by the library from the
        // journal's numbers: the same as the study reported.
        let initial = (k > 0).then(|| w(0));
        let seed = mc.seed.wrapping_add(k as u64);
        let again = set_statistics(
            &set.name,
            &values,
            initial.as_deref(),
            mc.limit_w,
            mc.bootstrap_resamples,
            seed,
        )
        .expect("statistics");
        assert_eq!(&again, set, "{}", set.name);
    }
    assert_eq!(reported.samples_dropped, 0);
    let report = std::fs::read_to_string(out.join("report.md")).expect("report");
    assert!(report.contains("## 9. Monte Carlo"));
    assert!(out.join("fig_montecarlo_ecdf.svg").is_file());
}
