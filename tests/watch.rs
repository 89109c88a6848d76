//! A running study seen with tools outside railopt: its domain config from
//! the output folder, its services as `iox2 service list` lists them, and
//! its progress through the official Python bindings
//! (`examples/watch-study/watch_study.py`). The parts that need the `iox2`
//! CLI or the bindings (`RAILOPT_IOX2`, `RAILOPT_PYTHON`, else `iox2` and
//! `python3` from PATH) are `#[ignore]`d with that reason and fail, naming
//! the missing tool, when run without it; `.ci/run` installs both and runs
//! them.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::{
    CallbackProgression, FilePath, MessagingPattern, SemanticString, ServiceName, ipc,
};
use iceoryx2::service::Service;
use railopt_messages::{self as msg, study_stage};

use crate::common::reduced_config;
use crate::process::{clean_study, node, simulations, wait_for_nodes};

/// Waits until `ready` holds; a study that never gets there fails the test.
fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while !ready() {
        assert!(Instant::now() < deadline, "waited in vain for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The iceoryx2 version every railopt process runs (pinned in the
/// workspace manifest), which the Python bindings must match.
fn iceoryx2_version() -> String {
    let manifest: toml::Table =
        toml::from_str(include_str!("../Cargo.toml")).expect("the workspace manifest");
    manifest["workspace"]["dependencies"]["iceoryx2"]
        .as_str()
        .expect("iceoryx2 is pinned by version")
        .trim_start_matches('=')
        .to_owned()
}

/// A Python whose `iceoryx2` bindings are railopt's iceoryx2 version, or
/// why there is none.
fn python_with_bindings() -> Result<String, String> {
    let python = std::env::var("RAILOPT_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let probe = "import importlib.metadata as m, iceoryx2; print(m.version('iceoryx2'))";
    let output = Command::new(&python)
        .args(["-c", probe])
        .output()
        .map_err(|e| format!("`{python}` cannot be run ({e})"))?;
    if !output.status.success() {
        return Err(format!(
            "`{python}` has no iceoryx2 bindings (pip install iceoryx2=={})",
            iceoryx2_version()
        ));
    }
    let found = String::from_utf8_lossy(&output.stdout).trim().to_owned();
    if found != iceoryx2_version() {
        return Err(format!(
            "`{python}` has iceoryx2 {found}; railopt speaks {}",
            iceoryx2_version()
        ));
    }
    Ok(python)
}

/// The `iox2` CLI, or why there is none.
fn iox2() -> Result<PathBuf, String> {
    let iox2 = PathBuf::from(std::env::var("RAILOPT_IOX2").unwrap_or_else(|_| "iox2".to_owned()));
    match Command::new(&iox2).arg("--version").output() {
        Ok(output) if output.status.success() => Ok(iox2),
        Ok(_) | Err(_) => Err(format!(
            "`{}` cannot be run (cargo install iceoryx2-cli --version ={} --locked)",
            iox2.display(),
            iceoryx2_version()
        )),
    }
}

/// Runs `iox2 ARGS` in `dir`. `iox2` finds its sub-commands (`iox2-service`)
/// on PATH, so its own folder goes first there.
fn run_iox2(iox2: &Path, dir: &Path, args: &[&str]) -> String {
    let mut path = std::env::var_os("PATH").unwrap_or_default();
    if let Some(folder) = iox2.parent().filter(|f| !f.as_os_str().is_empty()) {
        let mut dirs = vec![folder.to_owned()];
        dirs.extend(std::env::split_paths(&path));
        path = std::env::join_paths(dirs).expect("a PATH");
    }
    let output = Command::new(iox2)
        .args(args)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .expect("iox2 runs");
    assert!(
        output.status.success(),
        "iox2 {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// `(pattern, name)` of every service in the domain of `config`, listed
/// the way `iox2 service list` lists them.
fn services(config: &Config) -> BTreeSet<(String, String)> {
    let mut found = BTreeSet::new();
    ipc::Service::list(config, |service| {
        let details = &service.static_details;
        found.insert((
            details.messaging_pattern().to_string(),
            details.name().to_string(),
        ));
        CallbackProgression::Continue
    })
    .expect("the services can be listed");
    found
}

/// Every service a study has from the moment its planner, fitter and
/// analyzer run: the data services of `messages` and their events.
fn expected_services() -> BTreeSet<(String, String)> {
    let pattern = |pattern: &str, name: &str| (pattern.to_owned(), name.to_owned());
    let mut expected: BTreeSet<_> = [
        msg::RESULTS,
        msg::ACCEPTED,
        msg::FIT_TASK,
        msg::MODEL,
        msg::DECISION,
        msg::COMPLETE,
        msg::STATUS,
    ]
    .into_iter()
    .map(|name| pattern("PublishSubscribe", name))
    .collect();
    expected.insert(pattern("RequestResponse", msg::WORK));
    for name in [
        msg::WORK_EVENT,
        msg::WORK_REPLY_EVENT,
        msg::ACCEPTED,
        msg::MODEL,
        msg::DECISION,
        msg::COMPLETE,
        msg::STATUS,
    ] {
        expected.insert(pattern("Event", name));
    }
    expected
}

/// One line of `examples/watch-study/watch_study.py`: `done/total jobs, stage, phase
/// P, state`.
#[derive(Debug, PartialEq)]
struct Watched {
    done: u64,
    total: u64,
    stage: String,
    phase: u32,
    state: String,
}

fn watched(line: &str) -> Watched {
    let parts: Vec<&str> = line.split(", ").collect();
    assert_eq!(parts.len(), 4, "a progress line: {line}");
    let (done, total) = parts[0]
        .strip_suffix(" jobs")
        .and_then(|jobs| jobs.split_once('/'))
        .expect("done/total jobs");
    Watched {
        done: done.parse().expect("done"),
        total: total.parse().expect("total"),
        stage: parts[1].to_owned(),
        phase: parts[2]
            .strip_prefix("phase ")
            .and_then(|p| p.parse().ok())
            .expect("phase"),
        state: parts[3].to_owned(),
    }
}

/// A reduced study whose planner, fitter and analyzer run without a
/// worker: it waits, so every watcher is connected before the first job.
struct WaitingStudy {
    _dir: tempfile::TempDir,
    config: PathBuf,
    out: PathBuf,
    study: String,
    nodes: Vec<(&'static str, std::process::Child)>,
    /// The study's jobs, from its plan.
    predicted: u64,
}

impl WaitingStudy {
    /// Starts it under a study id of its own (`tag` and the process id) and
    /// waits until its domain config is in the output folder and every
    /// service of the study exists.
    fn start(tag: &str) -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        let config = dir.path().join("study.toml");
        std::fs::write(&config, reduced_config()).expect("write config");
        let plan = railopt_study::study::StudyConfig::from_toml(&reduced_config())
            .and_then(|config| config.check())
            .expect("the reduced study is valid");
        let predicted = (plan.phase_one().len() + plan.planned_phase_two_jobs()) as u64;
        let out = dir.path().join("study");
        let study = format!("{tag}{}", std::process::id());
        let nodes = ["planner", "fitter", "analyzer"]
            .into_iter()
            .map(|role| (role, node(role, &study, &config, &out)))
            .collect();
        let waiting = Self {
            _dir: dir,
            config,
            out,
            study,
            nodes,
            predicted,
        };
        let domain = waiting.domain();
        let status = ServiceName::new(msg::STATUS).expect("a service name");
        wait_until("the status service", || {
            ipc::Service::does_exist(&status, &domain, MessagingPattern::PublishSubscribe)
                .unwrap_or(false)
        });
        let expected = expected_services();
        wait_until("every service of the study", || {
            services(&domain).is_superset(&expected)
        });
        waiting
    }

    /// The domain config the planner left in the output folder.
    fn domain(&self) -> Config {
        let file = self.out.join(msg::DOMAIN_CONFIG_FILE);
        wait_until("the domain config", || file.is_file());
        let path = FilePath::new(file.to_string_lossy().as_bytes()).expect("a path iceoryx2 takes");
        Config::from_file(&path).expect("iceoryx2 reads the config")
    }

    /// Adds a worker and waits for the study to end; its simulations.
    fn finish(self) -> u64 {
        let worker = node("worker", &self.study, &self.config, &self.out);
        wait_for_nodes(self.nodes.into_iter().chain([("worker", worker)]));
        let simulations = simulations(&self.out);
        clean_study(&self.study);
        simulations
    }
}

#[test]
fn a_running_study_leaves_its_domain_config_and_offers_every_service() {
    let study = WaitingStudy::start("watch");
    assert_eq!(
        study.domain(),
        msg::domain_config(&study.study).expect("valid id")
    );
    assert!(services(&study.domain()).is_superset(&expected_services()));
    // The study still runs to its end once a worker joins.
    let predicted = study.predicted;
    let simulations = study.finish();
    assert!(
        simulations > 0 && predicted > 0,
        "{simulations} of {predicted}"
    );
}

#[test]
#[ignore = "needs the iox2 CLI of railopt's iceoryx2 version (RAILOPT_IOX2, else iox2 on PATH; .ci/run installs it)"]
fn iox2_lists_a_running_studys_services_and_hears_its_status() {
    let iox2 = iox2().unwrap_or_else(|why| panic!("{why}"));
    let study = WaitingStudy::start("iox2");
    let listed = run_iox2(&iox2, &study.out, &["service", "list"]);
    for (pattern, name) in &expected_services() {
        let entry = format!("{pattern}(\"{name}\")");
        assert!(listed.contains(&entry), "{entry} in: {listed}");
    }
    // The planner publishes its status every scan.
    let hz = run_iox2(
        &iox2,
        &study.out,
        &["service", "hz", msg::STATUS, "--timeout", "3"],
    );
    assert!(hz.contains("rate_hz"), "a rate: {hz}");
    study.finish();
}

#[test]
#[ignore = "needs the iceoryx2 Python bindings of railopt's iceoryx2 version (RAILOPT_PYTHON, else python3; .ci/run installs them)"]
fn the_python_example_follows_a_running_study_to_its_end() {
    let python = python_with_bindings().unwrap_or_else(|why| panic!("{why}"));
    let study = WaitingStudy::start("pywatch");
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/watch-study/watch_study.py");
    let mut child = Command::new(python)
        .arg(&script)
        .arg(&study.out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the Python example starts");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let first = lines.next().expect("a first line").expect("text");
    assert_eq!(
        watched(&first),
        Watched {
            done: 0,
            total: study.predicted,
            stage: "training".to_owned(),
            phase: 1,
            state: "running".to_owned(),
        },
        "before any worker: nothing done, the whole study's total"
    );
    let simulations = study.finish();
    let seen: Vec<Watched> = lines.map(|line| watched(&line.expect("text"))).collect();
    let status = child.wait().expect("the Python example ends");
    assert!(status.success(), "it ends with the study: {status}");
    let last = seen.last().expect("lines after the first");
    assert_eq!(
        (
            last.done,
            last.total,
            last.stage.as_str(),
            last.state.as_str()
        ),
        (simulations, simulations, "report", "finished")
    );
    for pair in seen.windows(2) {
        assert!(pair[0].done <= pair[1].done, "{pair:?}");
    }
    for line in &seen {
        assert!(
            study_stage::NAMES.contains(&line.stage.as_str()),
            "{line:?}"
        );
    }
}

/// What `railopt study` prints on stderr when it is not a terminal: the
/// way to reach the study with `iox2`, then one line per stage, in the
/// order the study runs them, each with the study's total from the start
/// (the default study's candidates do not coincide) and a rate of at most
/// three significant digits; the last is the report, with every job done.
pub fn the_plain_progress_has_one_line_per_stage(stderr: &str, out: &Path, simulations: u64) {
    let hint = format!("cd {} && iox2 service list", out.display());
    assert!(stderr.contains(&hint), "{hint} in: {stderr}");
    let mut stages = Vec::new();
    for line in stderr.lines() {
        // railopt:    2.7 s  hold-out              28/499 jobs  10.3 jobs/s
        let Some(rest) = line.strip_prefix("railopt: ") else {
            continue;
        };
        let words: Vec<&str> = rest.split_whitespace().collect();
        let per = words.last().is_some_and(|unit| unit.starts_with("jobs/"));
        if words.len() < 6 || words[1] != "s" || !per {
            continue;
        }
        let n = words.len();
        let stage = words[2..n - 4].join(" ");
        let (done, total) = words[n - 4].split_once('/').expect("done/total");
        assert_eq!(words[n - 3], "jobs", "{line}");
        let rate = words[n - 2];
        let digits = rate
            .trim_start_matches(['0', '.'])
            .chars()
            .filter(char::is_ascii_digit)
            .count();
        assert!(digits <= 3, "a rate of three digits at most: {line}");
        assert_eq!(total.parse::<u64>().ok(), Some(simulations), "{line}");
        stages.push((stage, done.parse::<u64>().expect("done")));
    }
    let names: Vec<&str> = stages.iter().map(|(stage, _)| stage.as_str()).collect();
    let codes: Vec<usize> = names
        .iter()
        .map(|name| {
            study_stage::NAMES
                .iter()
                .position(|known| known == name)
                .unwrap_or_else(|| panic!("an unknown stage `{name}`"))
        })
        .collect();
    assert!(
        codes.windows(2).all(|pair| pair[0] < pair[1]),
        "each stage once, in the study's order: {names:?}"
    );
    for stage in ["training", "truth check", "candidate validation"] {
        assert!(names.contains(&stage), "{stage} in {names:?}");
    }
    assert_eq!(
        stages.last(),
        Some(&("report".to_owned(), simulations)),
        "{names:?}"
    );
}

#[test]
#[ignore = "needs the iceoryx2 Python bindings of railopt's iceoryx2 version (RAILOPT_PYTHON, else python3; .ci/run installs them)"]
fn the_python_example_says_so_when_no_study_appears() {
    let python = python_with_bindings().unwrap_or_else(|why| panic!("{why}"));
    let dir = tempfile::tempdir().expect("temp dir");
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/watch-study/watch_study.py");
    let output = Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .args(["--timeout", "0"])
        .output()
        .expect("the Python example runs");
    assert_eq!(output.status.code(), Some(2));
    let said = String::from_utf8_lossy(&output.stderr);
    assert!(said.contains("no study config"), "{said}");
    assert!(output.stdout.is_empty());
}
