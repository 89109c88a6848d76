//! Wall time of the built-in model serving Monte Carlo jobs as an external
//! model: one `railopt simulate --job -` process fed 2000 jobs of the
//! protocol `railopt-job/1`, each a straight-track frequency-domain run at
//! 300 km/h on a track of its own (a new seed), one result line each.
//!
//! `cargo build --release -p railopt && cargo bench -p railopt-tests --bench
//! job_stream` prints a warm-up round and three measured rounds, the time a
//! job (process start-up spread over the jobs) and the median. Target (the
//! README): at most 1.5 ms a job.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

const JOBS: u64 = 2000;
const ROUNDS: usize = 3;
const TARGET_MS: f64 = 1.5;

/// The jobs, one line each, every one on its own track seed.
fn jobs() -> String {
    (0..JOBS)
        .map(|id| {
            format!(
                concat!(
                    r#"{{"protocol": "railopt-job/1", "job_id": {id}, "#,
                    r#""suspension": {{"kpz_kn_per_m": 1000.0, "cpz_kns_per_m": 25.0, "ksz_kn_per_m": 154.0, "csz_kns_per_m": 40.0}}, "#,
                    r#""condition": {{"speed_kmh": 300.0, "load": "no", "load_fraction": 0.0, "radius_m": null}}, "#,
                    r#""vehicle": {{}}, "settings": {{"solver": "freq", "track": {{"seed": {seed}}}}}}}"#,
                    "\n"
                ),
                id = id,
                seed = 1000 + id
            )
        })
        .collect()
}

/// One round: the wall time of the whole process over all jobs (s).
fn round(binary: &Path, input: &str) -> f64 {
    let start = Instant::now();
    let mut child = Command::new(binary)
        .args(["simulate", "--job", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", binary.display()));
    let mut stdin = child.stdin.take().expect("piped stdin");
    let text = input.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let output = child.wait_with_output().expect("the job server ends");
    let wall_s = start.elapsed().as_secs_f64();
    writer.join().expect("writer").expect("jobs written");
    assert!(
        output.status.success(),
        "the job server failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let results = String::from_utf8_lossy(&output.stdout);
    assert_eq!(results.lines().count() as u64, JOBS, "one result a job");
    wall_s
}

fn main() {
    let binary = railopt::launcher::default_bin_dir()
        .and_then(|dir| railopt::launcher::railopt_executable(&dir))
        .unwrap_or_else(|error| panic!("{error:#}"));
    let input = jobs();
    let _warm_up = round(&binary, &input);
    let mut per_job_ms: Vec<f64> = (0..ROUNDS)
        .map(|i| {
            let ms = round(&binary, &input) * 1e3 / JOBS as f64;
            println!("job stream, round {}: {ms:.3} ms a job", i + 1);
            ms
        })
        .collect();
    per_job_ms.sort_by(f64::total_cmp);
    let median = per_job_ms[ROUNDS / 2];
    let verdict = if median <= TARGET_MS {
        "met"
    } else {
        "not met"
    };
    println!(
        "job stream ({JOBS} frequency-domain jobs, a new track each): median {median:.3} ms a job (rounds {:.3}–{:.3}); target ≤ {TARGET_MS} ms: {verdict}",
        per_job_ms[0],
        per_job_ms[ROUNDS - 1]
    );
}
