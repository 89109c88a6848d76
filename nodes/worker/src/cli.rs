//! The worker process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use crate::external::ExternalModel;
use crate::parent::exit_with_parent;
use crate::{WorkerOptions, WorkerStop, receive_simulator, run_worker, simulate};
use iceoryx2::prelude::ipc;
use railopt_simulator::Simulator;

/// A simulator worker: asks the study's planner for jobs until told to stop.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-simulator", version, about)]
pub struct Args {
    /// Id of the running study (printed by `railopt study`).
    #[arg(long)]
    pub study: String,
    /// Study config (TOML). Accepted so every node takes the same
    /// arguments; a worker needs none: the planner publishes the study's
    /// simulator and every job carries its whole case.
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// Output directory (accepted for the same reason; a worker writes no file).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// End when the process with this pid, the worker's parent, dies
    /// (Linux): `railopt host` starts its workers so.
    #[arg(long, value_name = "PID")]
    pub exit_with_parent: Option<u32>,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(parent) = args.exit_with_parent {
        exit_with_parent(parent)?;
    }
    let config = railopt_messages::domain_config(&args.study)?;
    let options = WorkerOptions::default();
    let summary = match receive_simulator::<ipc::Service>(&config)? {
        None => {
            railopt_messages::log_line!(
                "railopt worker: study {} ended before it began",
                args.study
            );
            return Ok(());
        }
        Some(Simulator::Builtin) => run_worker::<ipc::Service>(&config, &options, simulate)?,
        // The model's processes end when the worker drops it, whatever
        // made the worker stop.
        Some(Simulator::External(spec)) => {
            run_worker::<ipc::Service>(&config, &options, ExternalModel::new(spec))?
        }
    };
    if summary.stop == WorkerStop::Signal {
        railopt_messages::log_line!("railopt worker: stopped by a signal");
    }
    railopt_messages::log_line!(
        "railopt worker: finished {} jobs of study {}, stopped: {:?}",
        summary.jobs.len(),
        args.study,
        summary.stop
    );
    Ok(())
}
