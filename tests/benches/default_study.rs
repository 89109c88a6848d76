//! Wall time of the default study through the front door: `railopt study`
//! with no arguments (the embedded config, 1499 simulations with its Monte
//! Carlo stage, 2 workers), as a user runs it, processes and all.
//!
//! `cargo build --release -p railopt && cargo bench -p railopt-tests --bench
//! default_study` prints one warm-up round and three measured rounds, each
//! with the parts the nodes report on stderr, and the median. Target (the
//! README): at most 3 s.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const ROUNDS: usize = 3;
const TARGET_S: f64 = 3.0;

/// One round: the wall time and what the nodes said about their parts.
struct Round {
    wall_s: f64,
    simulation_s: Option<f64>,
    fitted_s: Option<f64>,
    decided_s: Option<f64>,
    report_s: Option<f64>,
}

/// The figure in seconds next to `marker` in the first line of `text`
/// that holds it: before it (`"… 4.09 s of simulation"`) or after it
/// (`"fitted in 0.015 s"`).
fn figure(text: &str, marker: &str, before: bool) -> Option<f64> {
    let line = text.lines().find(|line| line.contains(marker))?;
    let (head, tail) = line.split_once(marker)?;
    let word = if before {
        // "… 4.09 s " before the marker: the number ahead of the unit.
        head.split_whitespace().rev().nth(1)?
    } else {
        tail.split_whitespace().next()?
    };
    word.parse().ok()
}

fn round(binary: &Path, out: &Path) -> Round {
    let start = Instant::now();
    let output = Command::new(binary)
        .arg("study")
        .arg("--out")
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", binary.display()));
    let wall_s = start.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "the default study failed: {stderr}"
    );
    Round {
        wall_s,
        simulation_s: figure(&stderr, "of simulation", true),
        fitted_s: figure(&stderr, "fitted in", false),
        decided_s: figure(&stderr, "decided in", false),
        report_s: figure(&stderr, "report built and written in", false),
    }
}

fn seconds(value: Option<f64>) -> String {
    value.map_or_else(|| "?".to_owned(), |v| format!("{v:.3} s"))
}

fn main() {
    let binary = railopt::launcher::default_bin_dir()
        .and_then(|dir| railopt::launcher::railopt_executable(&dir))
        .unwrap_or_else(|error| panic!("{error:#}"));
    let Ok(scratch) = tempfile::tempdir() else {
        panic!("cannot make a scratch directory");
    };
    let _warm_up = round(&binary, &scratch.path().join("warm-up"));
    let mut walls = Vec::new();
    for i in 0..ROUNDS {
        let r = round(&binary, &scratch.path().join(format!("round-{i}")));
        println!(
            "default study, round {}: {:.2} s wall; simulation {} on the workers, fit {}, decision {}, report {}",
            i + 1,
            r.wall_s,
            seconds(r.simulation_s),
            seconds(r.fitted_s),
            seconds(r.decided_s),
            seconds(r.report_s),
        );
        walls.push(r.wall_s);
    }
    walls.sort_by(f64::total_cmp);
    let median = walls[ROUNDS / 2];
    let verdict = if median <= TARGET_S { "met" } else { "not met" };
    println!(
        "default study: median {median:.2} s wall (rounds {:.2}–{:.2} s); target ≤ {TARGET_S} s: {verdict}",
        walls[0],
        walls[ROUNDS - 1]
    );
}
