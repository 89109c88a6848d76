//! Every example as its README says to run it. Each `examples/<name>/`
//! has a `README.md` whose `## Run` section holds one `sh` block; the block
//! runs with `sh -e` in a scratch folder where `examples/` is this
//! checkout's and `railopt` on `PATH` is the one just built, and then what
//! the README promises is checked against an independent computation.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use railopt_simulator::SimulationCase;
use railopt_simulator::protocol::job_line;
use serde_json::Value;

use crate::process::{self, bin_dir, results_json, study_to};

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

/// The folders under `examples/`.
fn example_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(examples_dir())
        .expect("examples/")
        .filter_map(|entry| entry.ok())
        .filter(|entry| entry.path().is_dir())
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The one `sh` block of the `## Run` section of `examples/<name>/README.md`.
fn run_block(name: &str) -> String {
    let path = examples_dir().join(name).join("README.md");
    let readme = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("examples/{name} has no README.md ({e})"));
    let section = readme
        .split("\n## Run\n")
        .nth(1)
        .unwrap_or_else(|| panic!("{} has no `## Run` section", path.display()));
    let section = section.split("\n## ").next().unwrap_or_default();
    let blocks: Vec<&str> = section
        .split("```sh\n")
        .skip(1)
        .filter_map(|rest| rest.split("\n```").next())
        .collect();
    assert_eq!(
        blocks.len(),
        1,
        "{}'s `## Run` holds one sh block",
        path.display()
    );
    blocks[0].to_owned()
}

/// Runs `examples/<name>`'s block in a fresh scratch folder, `extra_path`
/// first on `PATH`, then the built binaries; the folder and what the block
/// printed.
fn run_example(name: &str, extra_path: &[PathBuf]) -> (tempfile::TempDir, Output) {
    let block = run_block(name);
    let scratch = tempfile::tempdir().expect("scratch folder");
    std::os::unix::fs::symlink(examples_dir(), scratch.path().join("examples"))
        .expect("examples/ in the scratch folder");
    let mut dirs: Vec<PathBuf> = extra_path.to_vec();
    dirs.push(bin_dir());
    dirs.extend(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    ));
    let output = Command::new("sh")
        .args(["-e", "-c", &block])
        .current_dir(scratch.path())
        .env("PATH", std::env::join_paths(dirs).expect("a PATH"))
        .env_remove("RAILOPT_BIN")
        .stdin(Stdio::null())
        .output()
        .expect("sh runs");
    assert!(
        output.status.success(),
        "examples/{name}: `{block}` failed ({}): {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    (scratch, output)
}

/// Every journaled run of the study in `out`: its inputs and its outputs,
/// by job id.
fn journal(out: &Path) -> BTreeMap<u64, (Value, Value)> {
    process::journal(out)
        .into_iter()
        .map(|(id, line)| {
            let run: Value = serde_json::from_str(&line).expect("a JSON line");
            (id, (run["inputs"].clone(), run["outputs"].clone()))
        })
        .collect()
}

/// What `python3 model` answers to `jobs` (one a line), a result a line.
fn model_answers(model: &Path, jobs: &str) -> Vec<Value> {
    let mut child = Command::new("python3")
        .arg(model)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 model.py starts");
    std::io::Write::write_all(&mut child.stdin.take().expect("stdin"), jobs.as_bytes())
        .expect("jobs written");
    let answer = child.wait_with_output().expect("the model answers");
    String::from_utf8_lossy(&answer.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).expect("a result line"))
        .collect()
}

#[test]
fn every_example_has_a_readme_that_says_how_to_run_it_and_a_test_here() {
    // The examples this file runs; a new folder needs a test of its own.
    let tested = [
        "lateral-model",
        "montecarlo-20k",
        "python-model",
        "watch-study",
        "wrapper",
    ];
    assert_eq!(example_names(), tested);
    for name in tested {
        let block = run_block(name);
        assert!(
            block.contains("railopt") || block.contains("python3"),
            "{name}: {block}"
        );
    }
}

#[test]
fn the_lateral_model_example_keeps_the_critical_speed_on_the_model() {
    let (scratch, _) = run_example("lateral-model", &[]);
    let out = scratch.path().join("lateral-study");
    let lines: Vec<(u64, Value)> = process::journal(&out)
        .into_iter()
        .map(|(id, line)| (id, serde_json::from_str(&line).expect("a JSON line")))
        .collect();
    assert!(lines.len() > 500, "{} runs", lines.len());
    // Every tenth job again, straight through the model, stated by name as
    // the study stated it: the journal's outputs are the model's.
    let mut jobs = String::new();
    let mut expected = Vec::new();
    for (id, line) in lines.iter().step_by(10) {
        let job = serde_json::json!({
            "protocol": "railopt-job/2",
            "job_id": id,
            "factors": line["factors"],
            "vehicle": line["inputs"]["vehicle"],
            "settings": line["inputs"]["settings"],
        });
        jobs.push_str(&job.to_string());
        jobs.push('\n');
        expected.push((*id, line["outputs"].clone()));
    }
    let results = model_answers(&examples_dir().join("lateral-model/model.py"), &jobs);
    assert_eq!(results.len(), expected.len());
    for (result, (id, outputs)) in results.iter().zip(&expected) {
        for output in ["wy", "critical_speed_kmh"] {
            assert_eq!(
                result[output].as_f64(),
                outputs[output].as_f64(),
                "job {id} {output}"
            );
        }
    }
    // Each candidate's runs at the outer-array conditions, from the
    // journal: the lowest critical speed is at or above the limit; the
    // initial design's is not.
    let mut lowest: BTreeMap<String, f64> = BTreeMap::new();
    for (_, line) in &lines {
        let stage = &line["stage"];
        if stage["stage"] != "validation" {
            continue;
        }
        let set = stage["set"].to_string();
        let speed = line["outputs"]["critical_speed_kmh"]
            .as_f64()
            .expect("a speed");
        let entry = lowest.entry(set).or_insert(f64::INFINITY);
        *entry = entry.min(speed);
    }
    let results = process::results_json(&out);
    let candidates = results["robust"]["decision"]["candidates"]
        .as_array()
        .expect("candidates")
        .len();
    assert_eq!(lowest.len(), candidates + 1, "{lowest:?}");
    for (set, speed) in &lowest {
        if set.contains("initial") {
            assert!(*speed < 420.0, "the initial design hunts: {speed}");
        } else {
            assert!(*speed >= 420.0, "{set}: {speed} km/h");
        }
    }
    assert_eq!(results["robust"]["limits"]["limits"][0]["lower"], true);
}

#[test]
fn the_python_model_example_runs_every_job_on_its_model() {
    let (scratch, _) = run_example("python-model", &[]);
    let out = scratch.path().join("python-study");
    assert!(out.join("report.md").is_file() && out.join("results.json").is_file());
    let runs = journal(&out);
    assert!(runs.len() > 100, "{} runs", runs.len());
    // Every tenth job again, straight through the model: the journal's W is
    // the model's.
    let model = examples_dir().join("python-model/model.py");
    let mut jobs = String::new();
    let mut expected = Vec::new();
    for (id, (inputs, outputs)) in runs.iter().step_by(10) {
        let case: SimulationCase = serde_json::from_value(inputs.clone()).expect("a case");
        jobs.push_str(&job_line(*id, &case).expect("a job"));
        jobs.push('\n');
        expected.push((*id, outputs["w"].as_f64().expect("a W")));
    }
    let results = model_answers(&model, &jobs);
    assert_eq!(results.len(), expected.len());
    for (result, (id, w)) in results.iter().zip(expected) {
        assert_eq!(result["job_id"].as_u64(), Some(id));
        assert_eq!(result["w"].as_f64(), Some(w), "job {id}");
    }
}

#[test]
fn the_wrapper_example_gives_the_built_in_models_results() {
    let (scratch, _) = run_example("wrapper", &[]);
    let wrapped = journal(&scratch.path().join("wrapper-study"));
    // The README's figure: the default study without the truth check's 256
    // runs and the Monte Carlo stage's 1000.
    assert_eq!(wrapped.len(), 1499 - 256 - 1000);
    // The same study on the built-in model: the example's config without
    // its [simulator] table.
    let config = std::fs::read_to_string(examples_dir().join("wrapper/study.toml"))
        .expect("the example's config");
    let mut in_simulator = false;
    let built_in_config: String = config
        .lines()
        .filter(|line| {
            if line.starts_with('[') {
                in_simulator = line.trim() == "[simulator]";
            }
            !in_simulator
        })
        .map(|line| format!("{line}\n"))
        .collect();
    assert!(!built_in_config.contains("external"), "{built_in_config}");
    let built_in_toml = scratch.path().join("built-in.toml");
    std::fs::write(&built_in_toml, built_in_config).expect("config written");
    let built_in_out = scratch.path().join("built-in");
    study_to(&built_in_out, Some(&built_in_toml));
    let built_in = journal(&built_in_out);
    assert_eq!(
        wrapped.keys().collect::<Vec<_>>(),
        built_in.keys().collect::<Vec<_>>(),
        "the same jobs"
    );
    for (id, (_, outputs)) in &built_in {
        let through_wrapper = &wrapped[id].1;
        assert_eq!(through_wrapper["w"], outputs["w"], "job {id}");
    }
    let decision = |out: &Path| results_json(out)["robust"]["decision"].clone();
    assert_eq!(
        decision(&scratch.path().join("wrapper-study")),
        decision(&built_in_out)
    );
}

#[test]
fn the_montecarlo_example_runs_twenty_thousand_monte_carlo_jobs() {
    let (scratch, _) = run_example("montecarlo-20k", &[]);
    let out = scratch.path().join("mc-20k");
    let text = std::fs::read_to_string(out.join("runs.jsonl")).expect("runs.jsonl");
    let montecarlo = text
        .lines()
        .filter(|line| line.contains(r#""stage":"monte-carlo""#))
        .count();
    assert_eq!(montecarlo, 20_000);
    let results = results_json(&out);
    let sets = results["montecarlo"]["sets"]
        .as_array()
        .expect("the Monte Carlo sets");
    assert_eq!(sets.len(), 4);
    for set in sets {
        assert_eq!(set["runs"].as_u64(), Some(5000), "{set}");
    }
}

#[test]
#[ignore = "needs the iceoryx2 Python bindings of railopt's iceoryx2 version (RAILOPT_PYTHON, else python3; .ci/run installs them)"]
fn the_watch_example_follows_the_default_study_to_its_end() {
    // The README's `python3` is the one with the bindings.
    let python = std::env::var_os("RAILOPT_PYTHON")
        .map(PathBuf::from)
        .and_then(|python| python.parent().map(Path::to_path_buf));
    let (_scratch, output) = run_example("watch-study", python.as_slice());
    let printed = String::from_utf8_lossy(&output.stdout);
    let last = printed
        .lines()
        .rfind(|line| line.contains(" jobs, "))
        .expect("progress lines");
    let (done, rest) = last.split_once(" jobs, ").expect("`done/total jobs, …`");
    let (done, total) = done.split_once('/').expect("done/total");
    assert_eq!(done, total, "{last}");
    // The README's last line: the default study's 1499 jobs.
    assert_eq!(total, "1499", "{last}");
    assert!(rest.ends_with("finished"), "{last}");
}
