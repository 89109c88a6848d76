//! A study whose model is a closed form with a known robust optimum
//! (`tests/models/closed_form.py`): the optimum is computed here straight
//! from the crossed design, with no surrogate, and the study, which decides
//! on its surrogate, must choose it.

use std::path::Path;

use railopt_study::study::StudyConfig;

use crate::common::reduced_config;
use crate::process::{results_json, study_to};

/// The model's W, the formula of `closed_form.py`, at control values
/// `[kpz, cpz, ksz, csz]` and noise values `[speed, load share, radius]`.
fn closed_form_w(s: &[f64], c: &[f64]) -> f64 {
    let (speed, load, radius) = (c[0], c[1], c[2]);
    let curve = (9000.0 - radius) / 3000.0;
    let noise = 1.0 + 0.5 * ((speed - 180.0) / 120.0).powi(2) + 0.4 * load + 0.3 * curve;
    let bowls = ((s[0] - 1100.0) / 600.0).powi(2)
        + ((s[1] - 22.5) / 10.0).powi(2)
        + ((s[2] - 138.6) / 62.0).powi(2)
        + ((s[3] - 46.0) / 18.0).powi(2);
    noise * bowls.exp()
}

/// The reduced study on the closed form, trained over the robust design's
/// box (so the surrogate never extrapolates).
fn config() -> String {
    let mut config: toml::Table = toml::from_str(&reduced_config()).expect("TOML");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/closed_form.py");
    let simulator: toml::Table = toml::from_str(&format!(
        "kind = \"external\"\ncommand = [\"python3\", {}]\nmode = \"persistent\"\ntimeout_s = 60\nretries = 0\n",
        toml::Value::String(model.display().to_string())
    ))
    .expect("simulator TOML");
    config.insert("simulator".into(), toml::Value::Table(simulator));
    let training = config
        .get_mut("training")
        .and_then(toml::Value::as_table_mut)
        .expect("[training]");
    training.insert("span".into(), "robust-box".into());
    toml::to_string(&config).expect("serialises")
}

#[test]
fn a_closed_form_with_a_known_robust_optimum_is_found_by_the_study() {
    let text = config();
    let plan = StudyConfig::from_toml(&text)
        .and_then(|config| config.check())
        .expect("a valid study");

    // Straight from the crossed design: each inner run's S/N (smaller is
    // better) over the outer conditions, then the level of each control
    // factor with the highest mean S/N.
    let crossed = plan.crossed_design();
    let outer = plan.outer_conditions();
    let sn: Vec<f64> = (0..crossed.inner.run_count())
        .map(|run| {
            let s = plan.inner_control(run);
            let mean_square = outer
                .iter()
                .map(|c| closed_form_w(&s, c).powi(2))
                .sum::<f64>()
                / outer.len() as f64;
            -10.0 * mean_square.log10()
        })
        .collect();
    let best_run = (0..sn.len())
        .max_by(|&a, &b| sn[a].total_cmp(&sn[b]))
        .expect("inner runs");
    let factors = crossed.inner.factors().len();
    let best_levels: Vec<usize> = (0..factors)
        .map(|f| {
            let levels = crossed.inner.factors()[f].levels.len();
            let effect = |level: usize| {
                let runs: Vec<f64> = (0..sn.len())
                    .filter(|&run| crossed.inner.runs()[run][f] == level)
                    .map(|run| sn[run])
                    .collect();
                runs.iter().sum::<f64>() / runs.len() as f64
            };
            (0..levels)
                .max_by(|&a, &b| effect(a).total_cmp(&effect(b)))
                .expect("levels")
        })
        .collect();
    let main_effects = plan.control_at_levels(&best_levels).expect("levels");
    // The S/N is a constant minus a sum of one term a factor and the inner
    // array balances every pair of columns, so the main effects are exact:
    // the direct optimum is the bowls' bottoms, all levels of the design.
    assert_eq!(main_effects, [1100.0, 22.5, 138.6, 46.0]);

    let dir = tempfile::tempdir().expect("temp dir");
    let config_path = dir.path().join("closed-form.toml");
    std::fs::write(&config_path, &text).expect("config written");
    let out = dir.path().join("study");
    study_to(&out, Some(&config_path));
    let results = results_json(&out);
    let candidate = |name: &str| -> Vec<f64> {
        let found = results["robust"]["decision"]["candidates"]
            .as_array()
            .expect("candidates")
            .iter()
            .find(|c| c["name"] == name)
            .unwrap_or_else(|| panic!("a {name} candidate in {results}"));
        // The control values by name, taken in the study's order.
        railopt_study::factors::PAPER_CONTROL
            .iter()
            .map(|name| found["suspension"][name].as_f64().expect("a number"))
            .collect()
    };
    // The robust optimum, the Taguchi answer: exactly the direct one.
    assert_eq!(candidate("main-effects"), main_effects);
    // The best inner run is picked on the surrogate, where runs whose S/N
    // lie within the surrogate's error of each other trade places: the
    // pick must be one of the three best of the sixteen on the formula.
    let picked = candidate("best-run");
    let picked_run = (0..sn.len())
        .find(|&run| plan.inner_control(run) == picked)
        .expect("the best run is an inner run");
    let better = sn.iter().filter(|&&x| x > sn[picked_run]).count();
    assert!(
        better < 3,
        "the surrogate's best run {picked_run} has {better} better runs on the formula \
         (S/N {:.2} dB against the best, run {best_run}, {:.2} dB)",
        sn[picked_run],
        sn[best_run]
    );
}
