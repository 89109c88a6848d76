//! `railopt-planner`: the conductor and work dispatcher of one study.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::ipc;
use railopt_planner::node::{PlannerOptions, run_planner};
use railopt_planner::study::StudyConfig;

/// The planner node of a study.
#[derive(Debug, Parser)]
#[command(name = "railopt-planner", version, about)]
struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    study: String,
    /// Study config (TOML); the embedded default when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output directory; the journal goes to `<out>/runs.jsonl`.
    #[arg(long)]
    out: PathBuf,
    /// Continue the journal in `<out>` instead of starting afresh.
    #[arg(long)]
    resume: bool,
}

fn run(args: Args) -> anyhow::Result<()> {
    let text = match &args.config {
        Some(path) => std::fs::read_to_string(path)
            .with_context(|| format!("reading the study config `{}`", path.display()))?,
        None => StudyConfig::default_toml().to_owned(),
    };
    let plan = StudyConfig::from_toml(&text)?.check()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating `{}`", args.out.display()))?;
    let config = railopt_messages::domain_config(&args.study)?;
    let options = PlannerOptions {
        journal: Some(args.out.join("runs.jsonl")),
        resume: args.resume,
        // The fitter and the analyzer.
        consumers: 2,
    };
    let summary = run_planner::<ipc::Service>(&config, &plan, &options)?;
    eprintln!(
        "railopt-planner: {} results ({} replayed), {} workers, {} re-queued, {} duplicates dropped",
        summary.results.len(),
        summary.replayed,
        summary.workers,
        summary.requeued,
        summary.duplicates
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("railopt-planner: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
