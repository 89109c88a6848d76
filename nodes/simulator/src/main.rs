//! `railopt-simulator`: one simulator worker of a running study.

use clap::Parser;
use iceoryx2::prelude::ipc;
use railopt_simulator::node::{WorkerOptions, run_worker, simulate};

/// A simulator worker: asks the study's planner for jobs until told to stop.
#[derive(Debug, Parser)]
#[command(name = "railopt-simulator", version, about)]
struct Args {
    /// Id of the running study (printed by `railopt study`).
    #[arg(long)]
    study: String,
}

fn run(args: Args) -> anyhow::Result<()> {
    let config = railopt_messages::domain_config(&args.study)?;
    let summary = run_worker::<ipc::Service>(&config, &WorkerOptions::default(), simulate)?;
    eprintln!(
        "railopt-simulator: {} jobs done, stopped: {:?}",
        summary.jobs.len(),
        summary.stop
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("railopt-simulator: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
