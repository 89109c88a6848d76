//! Studies run by external models through the job protocol, as real
//! processes: railopt's own model behind `railopt simulate --job -` equals
//! the built-in study bit for bit in both modes; a model that fails in each
//! way a user's model can stops the study with a message that names the job
//! and the model's last words, leaves no process behind, and a resume after
//! the fix completes the study; a worker killed while its model runs leaves
//! no orphan.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::reduced_config;
use crate::process::{bin_dir, journal, railopt, worker_pids};

fn faulty_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/faulty_model.py")
}

/// A TOML string array.
fn toml_list(items: &[String]) -> String {
    let quoted: Vec<String> = items
        .iter()
        .map(|item| toml::Value::String(item.clone()).to_string())
        .collect();
    format!("[{}]", quoted.join(", "))
}

/// The reduced study with a `[simulator]` section running `command`.
fn external_config(
    dir: &Path,
    name: &str,
    command: &[String],
    mode: &str,
    timeout_s: f64,
) -> PathBuf {
    let mut config: toml::Table = toml::from_str(&reduced_config()).expect("TOML");
    let simulator: toml::Table = toml::from_str(&format!(
        "kind = \"external\"\ncommand = {}\nmode = \"{mode}\"\ntimeout_s = {timeout_s}\nretries = 1\n",
        toml_list(command)
    ))
    .expect("simulator TOML");
    config.insert("simulator".into(), toml::Value::Table(simulator));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, toml::to_string(&config).expect("serialises")).expect("write config");
    path
}

/// Writes the built-in model's default limits into the config at `path`.
fn with_builtin_limits(path: &Path) {
    with_limits(
        path,
        railopt_study::constraints::BUILTIN_LIMITS
            .iter()
            .map(|(output, max, _)| ((*output).to_owned(), toml::Value::Float(*max)))
            .collect(),
    );
}

/// Sets `[constraints.limits]` of the config at `path` to `limits`.
fn with_limits(path: &Path, limits: toml::Table) {
    let text = std::fs::read_to_string(path).expect("read config");
    let mut config: toml::Table = toml::from_str(&text).expect("TOML");
    let constraints = config
        .entry("constraints")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .expect("a table");
    constraints.insert("limits".into(), toml::Value::Table(limits));
    std::fs::write(path, toml::to_string(&config).expect("serialises")).expect("write config");
}

fn run_study(config: Option<&Path>, out: &Path) -> Output {
    let mut command = railopt();
    command.args(["study", "--workers", "2", "--out"]).arg(out);
    if let Some(config) = config {
        command.arg("--config").arg(config);
    }
    command.output().expect("railopt study runs")
}

fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "railopt study failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Journal lines by job id, without the `command` an external study adds.
fn journal_values(out: &Path) -> Vec<(u64, serde_json::Value)> {
    journal(out)
        .into_iter()
        .map(|(id, line)| {
            let mut value: serde_json::Value = serde_json::from_str(&line).expect("json");
            if let Some(fields) = value.as_object_mut() {
                fields.remove("command");
            }
            (id, value)
        })
        .collect()
}

/// Processes whose command line mentions `marker` (a path that only the
/// test model's arguments name).
fn processes_naming(marker: &Path) -> Vec<String> {
    let output = std::process::Command::new("pgrep")
        .args(["-af", &marker.display().to_string()])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|line| !line.contains("pgrep"))
        .map(str::to_owned)
        .collect()
}

fn assert_nothing_left(marker: &Path) {
    // The guards poll every 0.2 s; give them a few rounds.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let left = processes_naming(marker);
        if left.is_empty() {
            return;
        }
        assert!(Instant::now() < deadline, "model processes left: {left:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_built_in_model_as_an_external_model_gives_the_built_in_study_bit_for_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let builtin_config = dir.path().join("builtin.toml");
    std::fs::write(&builtin_config, reduced_config()).expect("write");
    let builtin = dir.path().join("builtin");
    assert_success(&run_study(Some(&builtin_config), &builtin));
    let reference = journal_values(&builtin);
    assert!(!reference.is_empty());

    let own_model = vec![
        bin_dir().join("railopt").display().to_string(),
        "simulate".into(),
        "--job".into(),
        "-".into(),
    ];
    for mode in ["persistent", "per-job"] {
        let config = external_config(dir.path(), mode, &own_model, mode, 60.0);
        // An external model gets no default limits (its outputs are its
        // own); this one reports the built-in outputs, so it is held to
        // the built-in model's limits, as the built-in study is.
        with_builtin_limits(&config);
        let out = dir.path().join(mode);
        assert_success(&run_study(Some(&config), &out));
        let lines = journal(&out);
        let first = lines.values().next().expect("a line");
        assert!(
            first.contains("\"command\":["),
            "the journal names the model"
        );
        assert_eq!(
            journal_values(&out),
            reference,
            "{mode}: every job's inputs and outputs"
        );
        for file in ["validation.csv", "crossed_surrogate.csv"] {
            assert_eq!(
                std::fs::read(out.join(file)).expect("output"),
                std::fs::read(builtin.join(file)).expect("reference"),
                "{mode}: {file}"
            );
        }
    }
}

/// One way a model fails: the faulty model's option, the mode, the
/// timeout, and what the study's error must say.
struct Fault {
    option: &'static str,
    mode: &'static str,
    timeout_s: f64,
    says: &'static str,
}

#[test]
fn every_kind_of_model_failure_stops_the_study_with_the_job_and_the_models_words() {
    let faults = [
        Fault {
            option: "--fail-on",
            mode: "persistent",
            timeout_s: 30.0,
            says: "exit status 3",
        },
        Fault {
            option: "--fail-on",
            mode: "per-job",
            timeout_s: 30.0,
            says: "exit status 3",
        },
        // Long enough for a loaded machine to start Python within it.
        Fault {
            option: "--hang-on",
            mode: "persistent",
            timeout_s: 5.0,
            says: "no result within the timeout of 5 s",
        },
        Fault {
            option: "--hang-on",
            mode: "per-job",
            timeout_s: 5.0,
            says: "no result within the timeout of 5 s",
        },
        Fault {
            option: "--garbage-on",
            mode: "persistent",
            timeout_s: 30.0,
            says: "`Licence server not reachable, retrying`",
        },
        Fault {
            option: "--nan-on",
            mode: "persistent",
            timeout_s: 30.0,
            says: "must be finite",
        },
        Fault {
            option: "--wrong-id-on",
            mode: "per-job",
            timeout_s: 30.0,
            says: "the result is for job 1003, but job 3 was sent",
        },
        Fault {
            option: "--silent-on",
            mode: "per-job",
            timeout_s: 30.0,
            says: "exited without a result",
        },
    ];
    for (k, fault) in faults.iter().enumerate() {
        let dir = tempfile::tempdir().expect("temp dir");
        let broken = dir.path().join("broken");
        std::fs::write(&broken, "").expect("marker");
        let command = vec![
            "python3".to_owned(),
            faulty_model().display().to_string(),
            fault.option.into(),
            "3".into(),
            "--while-exists".into(),
            broken.display().to_string(),
        ];
        let config = external_config(dir.path(), "faulty", &command, fault.mode, fault.timeout_s);
        let out = dir.path().join("study");
        let failed = run_study(Some(&config), &out);
        let stderr = String::from_utf8_lossy(&failed.stderr);
        let case = format!("{} {} ({})", fault.option, fault.mode, k);
        assert!(!failed.status.success(), "{case}: the study must fail");
        let last = stderr
            .lines()
            .filter(|l| l.starts_with("railopt: error: study"))
            .collect::<Vec<_>>();
        let verdict = stderr
            .split("railopt: error: study ")
            .last()
            .unwrap_or_default();
        assert!(!last.is_empty(), "{case}: no final verdict in {stderr}");
        assert!(
            verdict.contains("job 3 (training, run 3; Kpz 800 kN/m"),
            "{case}: the job and its inputs: {verdict}"
        );
        assert!(verdict.contains("failed 2 attempts"), "{case}: {verdict}");
        assert!(
            verdict.contains(fault.says),
            "{case}: `{}` in {verdict}",
            fault.says
        );
        assert!(
            verdict.contains("| faulty model: job 3"),
            "{case}: the model's stderr: {verdict}"
        );
        assert_nothing_left(&broken);
        let finished = journal(&out);
        assert!(
            !finished.contains_key(&3),
            "{case}: the failed job is not journaled"
        );

        // Fixed: the resume runs only what is missing and completes.
        if k == 0 {
            std::fs::remove_file(&broken).expect("fix");
            let resumed = railopt()
                .args(["study", "--workers", "2", "--resume"])
                .arg(&out)
                .output()
                .expect("resume runs");
            assert_success(&resumed);
            let after = journal(&out);
            for (id, line) in &finished {
                assert_eq!(after.get(id), Some(line), "{case}: job {id} kept as it was");
            }
            assert!(after.contains_key(&3));
            assert!(out.join("report.md").is_file());
            assert_nothing_left(&broken);
            // A resume with another model is refused, saying why.
            let builtin = dir.path().join("builtin.toml");
            std::fs::write(&builtin, reduced_config()).expect("write");
            let refused = railopt()
                .args(["study", "--workers", "1", "--resume"])
                .arg(&out)
                .arg("--config")
                .arg(&builtin)
                .output()
                .expect("runs");
            let text = String::from_utf8_lossy(&refused.stderr);
            assert!(!refused.status.success());
            assert!(
                text.contains("this config runs the built-in model"),
                "{text}"
            );
        }
    }
}

#[test]
fn a_result_without_a_limits_output_is_a_failed_attempt_retried_then_fatal() {
    let dir = tempfile::tempdir().expect("temp dir");
    let with_limit = |name: &str, extra: &[&str], marker: &Path| {
        let mut command = vec![
            "python3".to_owned(),
            faulty_model().display().to_string(),
            "--bare-on".into(),
            "3".into(),
            "--while-exists".into(),
            marker.display().to_string(),
        ];
        command.extend(extra.iter().map(|s| (*s).to_owned()));
        let path = external_config(dir.path(), name, &command, "persistent", 30.0);
        // Far above any body acceleration: the limit never binds.
        with_limits(
            &path,
            toml::from_str("rms_body_m_s2 = 100.0").expect("TOML"),
        );
        path
    };

    // Job 3 never reports the limit's output: after retries + 1 = 2
    // attempts the study stops, naming the job and the output.
    let always = dir.path().join("always");
    std::fs::write(&always, "").expect("marker");
    let failing = with_limit("always", &[], &always);
    let out = dir.path().join("failing");
    let failed = run_study(Some(&failing), &out);
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(!failed.status.success(), "{stderr}");
    let verdict = stderr
        .split("railopt: error: study ")
        .last()
        .unwrap_or_default();
    assert!(verdict.contains("job 3 (training, run 3;"), "{verdict}");
    assert!(
        verdict.contains("it lacks the output `rms_body_m_s2`")
            && verdict.contains("(2 attempts); the model must report it"),
        "{verdict}"
    );
    assert_eq!(
        stderr.matches("counts as a failed attempt").count(),
        1,
        "one retry before the last attempt: {stderr}"
    );
    assert!(!journal(&out).contains_key(&3), "not journaled");

    // Once only: the retry completes the study, whose runs equal those of
    // a model that never lacked it.
    let reference_marker = dir.path().join("never");
    let steady = with_limit("steady", &[], &reference_marker);
    let reference = dir.path().join("steady");
    assert_success(&run_study(Some(&steady), &reference));
    let once = dir.path().join("once");
    std::fs::write(&once, "").expect("marker");
    let passing = with_limit("once", &["--once"], &once);
    let out = dir.path().join("passing");
    let passed = run_study(Some(&passing), &out);
    assert_success(&passed);
    let stderr = String::from_utf8_lossy(&passed.stderr);
    assert!(
        stderr.contains("1 incomplete results retried"),
        "the last line counts it: {stderr}"
    );
    assert_eq!(journal_values(&out), journal_values(&reference));
}

#[test]
fn a_persistent_model_that_dies_mid_stream_is_restarted_and_the_study_is_unchanged() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = |extra: &[&str]| {
        let mut command = vec!["python3".to_owned(), faulty_model().display().to_string()];
        command.extend(extra.iter().map(|s| (*s).to_owned()));
        command
    };
    let steady = external_config(dir.path(), "steady", &model(&[]), "persistent", 30.0);
    let reference = dir.path().join("steady");
    assert_success(&run_study(Some(&steady), &reference));

    let started = dir.path().join("started");
    std::fs::create_dir(&started).expect("dir");
    let started_arg = started.display().to_string();
    let dying = external_config(
        dir.path(),
        "dying",
        &model(&["--die-after", "7", "--started-dir", &started_arg]),
        "persistent",
        30.0,
    );
    let out = dir.path().join("dying");
    assert_success(&run_study(Some(&dying), &out));
    assert_eq!(journal_values(&out), journal_values(&reference));
    let pids: BTreeSet<String> = std::fs::read_dir(&started)
        .expect("list")
        .filter_map(|entry| entry.ok())
        .filter_map(|entry| {
            entry
                .file_name()
                .to_str()?
                .split('.')
                .nth(1)
                .map(str::to_owned)
        })
        .collect();
    let jobs = journal(&out).len();
    assert!(
        pids.len() >= jobs / 8,
        "{} model processes served {jobs} jobs, 7 each at most",
        pids.len()
    );
    assert_nothing_left(&started);
}

#[test]
fn a_worker_killed_while_its_model_runs_leaves_no_orphan() {
    let dir = tempfile::tempdir().expect("temp dir");
    let started = dir.path().join("started");
    std::fs::create_dir(&started).expect("dir");
    let command = vec![
        "python3".to_owned(),
        faulty_model().display().to_string(),
        "--hang-on".into(),
        "5".into(),
        "--started-dir".into(),
        started.display().to_string(),
    ];
    let config = external_config(dir.path(), "hang", &command, "persistent", 600.0);
    let out = dir.path().join("study");
    let mut launcher = railopt()
        .args(["study", "--workers", "1", "--out"])
        .arg(&out)
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts");
    let mut line = String::new();
    BufReader::new(launcher.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("id");
    let study = line.trim().strip_prefix("study ").expect("id").to_owned();
    // Wait until the model sits on job 5.
    let deadline = Instant::now() + Duration::from_secs(60);
    let model_pid = loop {
        let hung = std::fs::read_dir(&started)
            .expect("list")
            .filter_map(|e| e.ok())
            .find_map(|e| {
                e.file_name()
                    .to_str()?
                    .strip_prefix("5.")
                    .map(str::to_owned)
            });
        if let Some(pid) = hung {
            break pid;
        }
        assert!(Instant::now() < deadline, "job 5 never started");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(Path::new(&format!("/proc/{model_pid}")).exists());
    for pid in worker_pids(&study) {
        let killed = std::process::Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status()
            .expect("kill");
        assert!(killed.success());
    }
    assert_nothing_left(&started);
    let term = std::process::Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .expect("kill");
    assert!(term.success());
    let _ = launcher.wait();
    assert_nothing_left(&started);
}

#[test]
fn a_model_of_its_own_factors_is_asked_about_them_by_name_through_the_second_protocol() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/own_factors.py");
    let levels = "kpx_kn_per_m = [8000.0, 10000.0, 12000.0]\nyaw_damper_kns_per_m = [150.0, 250.0, 350.0]\nconicity = [0.1, 0.2, 0.3]\nspeed_kmh = [250.0, 300.0, 350.0]\n";
    let config = format!(
        "[factors]\ncontrol = [\"kpx_kn_per_m\", \"yaw_damper_kns_per_m\"]\nnoise = [\"conicity\", \"speed_kmh\"]\n\
         [objective]\noutput = \"wy\"\n\
         [simulator]\nkind = \"external\"\ncommand = [\"python3\", {}]\nprotocol = \"railopt-job/2\"\nretries = 0\n\
         [initial]\nkpx_kn_per_m = 10000.0\nyaw_damper_kns_per_m = 250.0\n\
         [training]\narray = \"auto\"\nholdout_runs = 4\n[training.levels]\n{levels}\
         [robust]\ninner_array = \"auto\"\nouter_array = \"auto\"\ntruth_check = false\n[robust.levels]\n{levels}\
         [validation]\nextra_conditions = 2\n[montecarlo]\nruns = 6\n[continuous]\nstarts = 2\n",
        toml::Value::String(model.display().to_string())
    );
    let path = dir.path().join("own.toml");
    std::fs::write(&path, config).expect("config written");
    let out = dir.path().join("study");
    assert_success(&run_study(Some(&path), &out));
    let lines = journal_values(&out);
    assert!(lines.len() > 40, "{} runs", lines.len());
    for (id, line) in &lines {
        let factors = &line["factors"];
        let value = |name: &str| factors[name].as_f64().expect("a factor's value");
        // The model saw these very values by name: its wy is their formula.
        let kpx = value("kpx_kn_per_m") / 10000.0;
        let yaw = value("yaw_damper_kns_per_m") / 250.0;
        let speed = value("speed_kmh") / 300.0;
        let expected = (1.0 + value("conicity") * speed * speed)
            * ((kpx - 1.1).powi(2) + (yaw - 0.9).powi(2)).exp();
        let outputs = &line["outputs"];
        let wy = outputs["wy"].as_f64().expect("wy");
        assert!(
            (wy - expected).abs() <= 1e-12 * expected,
            "job {id}: {wy} against {expected}"
        );
        assert_eq!(outputs["protocol_version"], 2.0, "job {id}");
        assert!(
            outputs.get("w").is_none(),
            "job {id} reported no w: {outputs}"
        );
    }
    // The study decided on wy and says so in its results.
    let results = crate::process::results_json(&out);
    let candidates = results["robust"]["decision"]["candidates"]
        .as_array()
        .expect("candidates");
    assert!(!candidates.is_empty());
    for candidate in candidates {
        let values = &candidate["suspension"];
        assert!(values["kpx_kn_per_m"].is_number() && values["yaw_damper_kns_per_m"].is_number());
    }
    assert_eq!(results["extrapolation"]["factors"][2], "conicity");
    // The report speaks of this study's factors, not of the paper's.
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("| kpx |"), "a column per control factor");
    assert!(
        !report.contains("Curve radius cannot change W"),
        "no curve radius here"
    );
    assert!(!report.contains("Kpz"), "no paper suspension here");
}
