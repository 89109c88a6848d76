//! The planner process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use std::path::PathBuf;

use crate::config_file::read_config;
use crate::node::{PlannerOptions, run_planner};
use anyhow::Context;
use iceoryx2::prelude::ipc;

/// The planner node of a study.
#[derive(Debug, clap::Parser)]
#[command(name = "railopt-planner", version, about)]
pub struct Args {
    /// Id of the study (its iceoryx2 domain).
    #[arg(long)]
    pub study: String,
    /// Study config (TOML); the embedded default when absent.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory; the journal goes to `<out>/runs.jsonl`, the
    /// study's iceoryx2 config to `<out>/config/iceoryx2.toml`.
    #[arg(long, default_value = "study-out")]
    pub out: PathBuf,
    /// Continue the journal in `<out>` instead of starting afresh.
    #[arg(long)]
    pub resume: bool,
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = read_config(args.config.as_deref())?.config.check()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating `{}`", args.out.display()))?;
    let config = railopt_messages::domain_config(&args.study)?;
    // For tools outside railopt (iox2, the Python bindings): however the
    // node set was started, its output folder tells how to reach it.
    railopt_messages::write_domain_config(&args.study, &args.out)?;
    let options = PlannerOptions {
        journal: Some(args.out.join("runs.jsonl")),
        resume: args.resume,
        // The fitter and the analyzer.
        consumers: 2,
        ..PlannerOptions::default()
    };
    let summary = run_planner::<ipc::Service>(&config, &plan, &options)?;
    // The workers' own measure of each job: where a study's time goes.
    let simulation_ns: u64 = summary.results.values().map(|r| r.elapsed_ns).sum();
    eprintln!(
        "railopt-planner: {} results ({} replayed, {:.2} s of simulation on the workers), {} workers, {} re-queued ({} stuck), {} duplicates dropped",
        summary.results.len(),
        summary.replayed,
        simulation_ns as f64 * 1e-9,
        summary.workers,
        summary.requeued,
        summary.expired,
        summary.duplicates
    );
    Ok(())
}
