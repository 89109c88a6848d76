//! The fitter process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use std::path::PathBuf;

use crate::{receive_fit_task, run_fitter};
use iceoryx2::prelude::ipc;

/// The fitter node of a study.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-fitter", version, about)]
pub struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    pub study: String,
    /// Study config (TOML). Accepted so every node takes the same
    /// arguments; the fitter's task comes from the planner, which plans it
    /// from this config, over `railopt/fit-task`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory (accepted for the same reason; the fitter writes
    /// no file, the analyzer reports the model).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config = railopt_messages::domain_config(&args.study)?;
    let task = receive_fit_task::<ipc::Service>(&config)?;
    let surrogates = run_fitter::<ipc::Service>(&config, &task)?;
    railopt_messages::log_line!(
        "railopt-fitter: W: {} centres, LOO RMSE {:.4}",
        surrogates.w.centres.len(),
        surrogates.w.metrics.loo_rmse
    );
    for surrogate in &surrogates.outputs {
        railopt_messages::log_line!(
            "railopt-fitter: {}: LOO RMSE {:.4}",
            surrogate.output,
            surrogate.model.metrics.loo_rmse
        );
    }
    Ok(())
}
