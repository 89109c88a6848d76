//! The analyzer process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use std::path::PathBuf;

use crate::{StudyReport, run_analyzer};
use anyhow::Context;
use iceoryx2::prelude::ipc;
use railopt_study::study::StudyConfig;

/// The analyzer node of a study.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-analyzer", version, about)]
pub struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    pub study: String,
    /// Study config (TOML); the embedded default when absent.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory for the report.
    #[arg(long, default_value = "study-out")]
    pub out: PathBuf,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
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
    railopt_messages::log_line!(
        "railopt-analyzer: {} results analysed, output in `{}`",
        results.len(),
        args.out.display()
    );
    Ok(())
}
