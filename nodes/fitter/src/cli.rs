//! The fitter process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use std::path::PathBuf;

use crate::FitTask;
use crate::node::run_fitter;
use anyhow::Context;
use iceoryx2::prelude::ipc;

/// The fitter node of a study.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-fitter", version, about)]
pub struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    pub study: String,
    /// The fit task (JSON: job ids with surrogate inputs, box, options),
    /// written by the launcher from the study plan.
    #[arg(long)]
    pub task: PathBuf,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.task)
        .with_context(|| format!("reading the fit task `{}`", args.task.display()))?;
    let task: FitTask = serde_json::from_str(&text)
        .with_context(|| format!("parsing the fit task `{}`", args.task.display()))?;
    let config = railopt_messages::domain_config(&args.study)?;
    let model = run_fitter::<ipc::Service>(&config, &task)?;
    eprintln!(
        "railopt-fitter: {} centres, LOO RMSE {:.4}",
        model.centres.len(),
        model.metrics.loo_rmse
    );
    Ok(())
}
