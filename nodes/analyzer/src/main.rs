//! `railopt-analyzer`: decides the robust design of one study and writes
//! its report.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::ipc;
use railopt_analyzer::node::{StudyReport, run_analyzer};
use railopt_planner::study::StudyConfig;

/// The analyzer node of a study.
#[derive(Debug, Parser)]
#[command(name = "railopt-analyzer", version, about)]
struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    study: String,
    /// Study config (TOML); the embedded default when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output directory for the report.
    #[arg(long)]
    out: PathBuf,
}

fn run(args: Args) -> anyhow::Result<()> {
    let text = match &args.config {
        Some(path) => std::fs::read_to_string(path)
            .with_context(|| format!("reading the study config `{}`", path.display()))?,
        None => StudyConfig::default_toml().to_owned(),
    };
    let plan = StudyConfig::from_toml(&text)?.check()?;
    let config = railopt_messages::domain_config(&args.study)?;
    let mut analysis = StudyReport {
        plan: &plan,
        out_dir: args.out.clone(),
        robust: None,
    };
    let results = run_analyzer::<ipc::Service>(&config, &mut analysis)?;
    eprintln!(
        "railopt-analyzer: {} results analysed, output in `{}`",
        results.len(),
        args.out.display()
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("railopt-analyzer: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
