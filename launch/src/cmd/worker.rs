//! `railopt worker`: adds a simulator worker to a running study.

use iceoryx2::prelude::ipc;
use railopt_simulator::node::{WorkerOptions, run_worker, simulate};

/// Arguments of `railopt worker`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Id of the running study (printed by `railopt study`).
    #[arg(long)]
    pub study: String,
}

/// Runs `railopt worker`: serves jobs until the study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config = railopt_messages::domain_config(&args.study)?;
    let summary = run_worker::<ipc::Service>(&config, &WorkerOptions::default(), simulate)?;
    eprintln!(
        "railopt: worker finished {} jobs of study {} ({:?})",
        summary.jobs.len(),
        args.study,
        summary.stop
    );
    Ok(())
}
