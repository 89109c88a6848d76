//! `railopt-fitter`: fits the surrogate of one study.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::ipc;
use railopt_fitter::node::{FitTask, run_fitter};

/// The fitter node of a study.
#[derive(Debug, Parser)]
#[command(name = "railopt-fitter", version, about)]
struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    study: String,
    /// The fit task (JSON: job ids with surrogate inputs, box, options),
    /// written by the launcher from the study plan.
    #[arg(long)]
    task: PathBuf,
}

fn run(args: Args) -> anyhow::Result<()> {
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

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("railopt-fitter: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
