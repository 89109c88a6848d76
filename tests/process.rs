//! The real binaries as separate processes: `railopt study` with its
//! planner, fitter, analyzer and workers; a worker killed with SIGKILL; a
//! worker added with `railopt worker`.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::reduced_config;

/// Directory of the workspace binaries (this test runs from `deps/`).
pub(crate) fn bin_dir() -> PathBuf {
    railopt::launcher::default_bin_dir().expect("binary directory")
}

pub(crate) fn railopt() -> Command {
    Command::new(bin_dir().join("railopt"))
}

/// Starts `railopt study` and reads the study id from its first line.
fn start_study(out: &Path, workers: usize) -> (Child, String) {
    start_study_with(out, workers, &[])
}

/// Starts `railopt study` on the reduced config with further arguments
/// and reads the study id from its first line.
pub(crate) fn start_study_with(out: &Path, workers: usize, args: &[&str]) -> (Child, String) {
    let config = out.with_extension("toml");
    std::fs::write(&config, reduced_config()).expect("write config");
    let mut child = railopt()
        .args(["study", "--workers", &workers.to_string(), "--out"])
        .arg(out)
        .arg("--config")
        .arg(&config)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("railopt study starts");
    let stdout = child.stdout.take().expect("stdout");
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("read id");
    let id = line
        .trim()
        .strip_prefix("study ")
        .expect("first line names the study")
        .to_owned();
    (child, id)
}

pub(crate) fn journal_lines(out: &Path) -> usize {
    std::fs::read_to_string(out.join("runs.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

pub(crate) fn wait_for_lines(out: &Path, n: usize) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while journal_lines(out) < n {
        assert!(Instant::now() < deadline, "the study made no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Journal content by job id (outputs as written, bit-exact text).
pub(crate) fn journal(out: &Path) -> BTreeMap<u64, String> {
    let text = std::fs::read_to_string(out.join("runs.jsonl")).expect("journal");
    text.lines()
        .map(|line| {
            let value: serde_json::Value = serde_json::from_str(line).expect("json line");
            let id = value["job_id"].as_u64().expect("job id");
            (id, line.to_owned())
        })
        .collect()
}

/// Pids of this study's worker processes (children of our launcher).
pub(crate) fn worker_pids(study: &str) -> Vec<u32> {
    let output = Command::new("pgrep")
        .args(["-f", &format!("railopt node worker --study {study} ")])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect()
}

#[test]
fn a_worker_killed_mid_study_changes_nothing_and_an_added_worker_takes_jobs() {
    let dir = tempfile::tempdir().expect("temp dir");

    // Undisturbed reference run.
    let reference = dir.path().join("reference");
    let (mut child, id) = start_study(&reference, 2);
    let status = child.wait().expect("wait");
    assert!(status.success(), "reference study failed: {status}");
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(&id).expect("count"),
        0
    );
    let expected = journal(&reference);
    assert!(!expected.is_empty());
    the_studys_crossed_design_is_the_one_doe_prints(&reference);

    // Disturbed run: one of two workers is SIGKILLed after a few results,
    // and a worker is added from outside.
    let disturbed = dir.path().join("disturbed");
    let (mut child, id) = start_study(&disturbed, 2);
    wait_for_lines(&disturbed, 4);
    let pids = worker_pids(&id);
    assert_eq!(pids.len(), 2, "two workers run: {pids:?}");
    let kill = |pid: u32| {
        let killed = Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status()
            .expect("kill");
        assert!(killed.success());
    };
    kill(pids[0]);
    // Added the way an operator would: launch/add-worker.sh, which runs
    // `railopt worker --study ID`.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/add-worker.sh");
    let added = Command::new("sh")
        .arg(&script)
        .arg(&id)
        .env("RAILOPT_BIN", bin_dir().join("railopt"))
        .stderr(Stdio::piped())
        .spawn()
        .expect("launch/add-worker.sh starts");
    // Once the added worker runs, the launcher's last worker goes too: the
    // rest of the study can only be done by the added one.
    wait_for_lines(&disturbed, journal_lines(&disturbed) + 2);
    kill(pids[1]);
    let status = child.wait().expect("wait");
    assert!(status.success(), "disturbed study failed: {status}");
    let added = added.wait_with_output().expect("added worker ends");
    assert!(added.status.success());
    let said = String::from_utf8_lossy(&added.stderr);
    let jobs: usize = said
        .split_whitespace()
        .skip_while(|w| *w != "finished")
        .nth(1)
        .and_then(|n| n.parse().ok())
        .expect("the added worker reports its jobs");
    assert!(jobs > 0, "the added worker took jobs: {said}");

    // The report (written by the analyzer process) is the same too.
    for name in ["report.md", "results.json"] {
        let a = std::fs::read(reference.join(name)).expect("reference report file");
        let b = std::fs::read(disturbed.join(name)).expect("disturbed report file");
        assert!(
            a == b,
            "{name} differs between the undisturbed and the disturbed run"
        );
    }
    let got = journal(&disturbed);
    assert_eq!(got, expected, "same results, nothing lost, nothing twice");
    assert_eq!(
        std::fs::read_to_string(disturbed.join("runs.jsonl"))
            .expect("journal")
            .lines()
            .count(),
        expected.len(),
        "each job journaled once"
    );
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(&id).expect("count"),
        0
    );
}

/// `railopt doe --crossed --config` prints the crossed design the study ran:
/// its inner runs are the rows of `crossed_surrogate.csv`, its outer runs
/// the conditions S1.. of `validation.csv`, in order.
fn the_studys_crossed_design_is_the_one_doe_prints(out: &Path) {
    let printed = railopt()
        .args(["doe", "--crossed", "--json", "--config"])
        .arg(out.join("study.toml"))
        .output()
        .expect("doe runs");
    assert!(
        printed.status.success(),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    let doe: serde_json::Value = serde_json::from_slice(&printed.stdout).expect("JSON");
    let rows = |name: &str| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(out.join(name)).expect("report CSV");
        text.lines()
            .skip(1)
            .map(|line| line.split(',').map(str::to_owned).collect())
            .collect()
    };
    let values = |part: &str| -> Vec<Vec<f64>> {
        doe[part]["values"]
            .as_array()
            .expect("values")
            .iter()
            .map(|run| {
                run.as_array()
                    .expect("run")
                    .iter()
                    .map(|v| v.as_f64().expect("number"))
                    .collect()
            })
            .collect()
    };
    let inner = values("inner");
    let crossed = rows("crossed_surrogate.csv");
    assert_eq!(inner.len(), crossed.len());
    for (run, row) in inner.iter().zip(&crossed) {
        let csv: Vec<f64> = row[1..5]
            .iter()
            .map(|v| v.parse().expect("number"))
            .collect();
        assert_eq!(&csv, run, "inner run {}", row[0]);
    }
    // Outer factors: load (share), speed, radius; validation.csv has
    // condition, speed, load name, radius.
    let outer = values("outer");
    let validation = rows("validation.csv");
    let share = |name: &str| match name {
        "no" => 0.0,
        "half" => 0.5,
        "full" => 1.0,
        other => panic!("load {other}"),
    };
    assert_eq!(outer.len(), validation.len());
    for (k, (run, row)) in outer.iter().zip(&validation).enumerate() {
        assert_eq!(row[0], format!("S{}", k + 1));
        assert_eq!(run[0], share(&row[2]), "load of S{}", k + 1);
        assert_eq!(
            run[1],
            row[1].parse::<f64>().expect("speed"),
            "speed of S{}",
            k + 1
        );
        assert_eq!(
            run[2],
            row[3].parse::<f64>().expect("radius"),
            "radius of S{}",
            k + 1
        );
    }
    // The outer array is centred on the nominal load: half is the repeated level.
    let half = outer.iter().filter(|run| run[0] == 0.5).count();
    assert_eq!(half, outer.len() / 2, "half load in half the outer runs");
}

#[test]
fn a_bad_config_is_rejected_before_anything_runs_or_is_written() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (text, field) in [
        ("[training]\nholdout_runs = \"many\"\n", "holdout_runs"),
        ("[surrogate]\nkernel = \"spline9\"\n", "spline9"),
        ("[surrogate]\nshape = -2.0\n", "shape parameter must be"),
        ("[surrogate]\ngrid_points = 1\n", "surrogate.grid_points"),
        (
            "[robust]\npool_below_percent = 150.0\n",
            "robust.pool_below_percent",
        ),
    ] {
        let config = dir.path().join("bad.toml");
        std::fs::write(&config, text).expect("write");
        let out = dir.path().join("out");
        let output = railopt()
            .args(["study", "--workers", "1", "--out"])
            .arg(&out)
            .arg("--config")
            .arg(&config)
            .output()
            .expect("runs");
        assert!(!output.status.success(), "{text}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(field), "{text}: {stderr}");
        assert!(output.stdout.is_empty(), "no study was started");
        assert!(!out.exists(), "{text}: nothing is written");
    }
}

#[test]
fn sigterm_stops_every_node_and_resume_finishes_the_study_without_rerunning() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("study");
    let config = dir.path().join("study.toml");
    std::fs::write(&config, reduced_config()).expect("write config");
    // Started through the script, as a user would.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/study.sh");
    let mut child = Command::new(script)
        .env("RAILOPT_BIN", bin_dir().join("railopt"))
        .arg("1")
        .arg("--out")
        .arg(&out)
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::piped())
        .spawn()
        .expect("study.sh starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("read id");
    let id = line
        .trim()
        .strip_prefix("study ")
        .expect("study id")
        .to_owned();
    wait_for_lines(&out, 5);
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(term.success());
    let status = child.wait().expect("wait");
    assert!(
        !status.success(),
        "an interrupted study must not report success"
    );
    let still = Command::new("pgrep")
        .args(["-f", &format!("--study {id}")])
        .output()
        .expect("pgrep");
    assert!(still.stdout.is_empty(), "every node stopped");
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(&id).expect("count"),
        0
    );
    let partial = std::fs::read_to_string(out.join("runs.jsonl")).expect("journal");

    let resumed = railopt()
        .arg("study")
        .arg("--workers")
        .arg("2")
        .arg("--resume")
        .arg(&out)
        .output()
        .expect("resume runs");
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let full = std::fs::read_to_string(out.join("runs.jsonl")).expect("journal");
    assert!(
        full.starts_with(&partial),
        "the journal is continued, not rewritten"
    );
    let ids = journal(&out);
    assert_eq!(ids.len(), full.lines().count(), "no job ran twice");
    assert!(out.join("report.md").is_file());
}

/// Runs `railopt study` on `config` with two workers into `out`; returns
/// what it said on stderr.
pub(crate) fn study_to(out: &Path, config: Option<&Path>) -> String {
    let mut command = railopt();
    command.args(["study", "--workers", "2", "--out"]).arg(out);
    if let Some(config) = config {
        command.arg("--config").arg(config);
    }
    let output = command.output().expect("railopt study runs");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "railopt study failed: {stderr}");
    stderr
}

#[test]
fn the_node_set_script_runs_the_default_study_byte_identically_to_railopt_study() {
    let dir = tempfile::tempdir().expect("temp dir");
    let front_door = dir.path().join("front-door");
    let progress = study_to(&front_door, None);
    let scripted = dir.path().join("scripted");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/node-set.sh");
    let output = Command::new("sh")
        .arg(&script)
        .arg("2")
        .arg("--out")
        .arg(&scripted)
        .env("RAILOPT_BIN", bin_dir().join("railopt"))
        .output()
        .expect("node-set.sh runs");
    assert!(
        output.status.success(),
        "node-set.sh failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let said = String::from_utf8_lossy(&output.stdout);
    let id = said
        .lines()
        .next()
        .and_then(|line| line.strip_prefix("study "))
        .expect("the script names the study");
    for log in ["planner", "fitter", "analyzer", "worker-0", "worker-1"] {
        assert!(
            scripted.join("logs").join(format!("{log}.log")).is_file(),
            "{log} has its own log"
        );
    }
    crate::watch::the_plain_progress_has_one_line_per_stage(
        &progress,
        &front_door,
        simulations(&front_door),
    );
    assert!(
        scripted
            .join(railopt_messages::DOMAIN_CONFIG_FILE)
            .is_file(),
        "a node set started without the launcher leaves its domain config too"
    );
    for name in ["results.json", "report.md", "runs.jsonl"] {
        let a = std::fs::read(front_door.join(name)).expect("front-door file");
        let b = std::fs::read(scripted.join(name)).expect("scripted file");
        assert!(
            a == b,
            "{name} differs between railopt study and node-set.sh"
        );
    }
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(id).expect("count"),
        0,
        "the script's nodes left no shared memory"
    );
}

/// Starts one node of a study as its own process, as a script would.
pub(crate) fn node(role: &str, study: &str, config: &Path, out: &Path) -> Child {
    railopt()
        .args(["node", role, "--study", study, "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("node starts")
}

#[test]
fn nodes_started_in_reverse_order_complete_the_study_and_a_second_planner_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("study.toml");
    std::fs::write(&config, reduced_config()).expect("write config");
    let out = dir.path().join("study");
    let study = format!("rev{}", std::process::id());
    // Workers first, then the analyzer and the fitter, the planner last.
    let mut started: Vec<(&str, Child)> = Vec::new();
    for role in ["worker", "worker", "analyzer", "fitter"] {
        started.push((role, node(role, &study, &config, &out)));
        std::thread::sleep(Duration::from_millis(300));
    }
    started.push(("planner", node("planner", &study, &config, &out)));
    wait_for_lines(&out, 3);
    // A second planner for the same study and folder is refused and leaves
    // the running one (and its journal) alone.
    let second = railopt()
        .args(["node", "planner", "--study", &study, "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("second planner runs");
    assert!(!second.status.success(), "a second planner must not start");
    let said = String::from_utf8_lossy(&second.stderr);
    assert!(said.contains("already"), "a clear reason: {said}");
    // Nor may the running study's files be swept.
    let early = railopt()
        .args(["clean", "--study", &study])
        .output()
        .expect("clean runs");
    assert!(!early.status.success(), "clean must refuse a running study");
    assert!(String::from_utf8_lossy(&early.stderr).contains("still running"));
    wait_for_nodes(started);
    let simulations = simulations(&out) as usize;
    assert_eq!(journal_lines(&out), simulations, "every job journaled once");
    assert_eq!(journal(&out).len(), simulations);
    // Started without the launcher, the study is swept the way a script does.
    clean_study(&study);
}

/// Waits for nodes started with [`node`]; each must succeed.
pub(crate) fn wait_for_nodes<'a>(nodes: impl IntoIterator<Item = (&'a str, Child)>) {
    for (role, child) in nodes {
        let output = child.wait_with_output().expect("node ends");
        assert!(
            output.status.success(),
            "{role} failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
}

/// `results.json` of a finished study in `out`.
pub(crate) fn results_json(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("results.json")).expect("results"))
        .expect("JSON")
}

/// The simulations a finished study in `out` counts in its results.
pub(crate) fn simulations(out: &Path) -> u64 {
    results_json(out)["simulations"]
        .as_u64()
        .expect("simulations")
}

/// `railopt clean --study` after a node set started without the launcher:
/// nothing of the study is left in shared memory.
pub(crate) fn clean_study(study: &str) {
    let clean = railopt()
        .args(["clean", "--study", study])
        .output()
        .expect("clean runs");
    assert!(
        clean.status.success(),
        "{}",
        String::from_utf8_lossy(&clean.stderr)
    );
    assert_eq!(
        railopt_messages::cleanup::count_shm_files(study).expect("count"),
        0
    );
}
