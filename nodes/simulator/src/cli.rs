//! The worker process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use crate::node::{WorkerOptions, run_worker, simulate};
use iceoryx2::prelude::ipc;

/// A simulator worker: asks the study's planner for jobs until told to stop.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-simulator", version, about)]
pub struct Args {
    /// Id of the running study (printed by `railopt study`).
    #[arg(long)]
    pub study: String,
    /// Study config (TOML). Accepted so every node takes the same
    /// arguments; a worker needs none, every job carries its whole case.
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// Output directory (accepted for the same reason; a worker writes no file).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config = railopt_messages::domain_config(&args.study)?;
    let summary = run_worker::<ipc::Service>(&config, &WorkerOptions::default(), simulate)?;
    eprintln!(
        "railopt worker: finished {} jobs of study {}, stopped: {:?}",
        summary.jobs.len(),
        args.study,
        summary.stop
    );
    Ok(())
}
