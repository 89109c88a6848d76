//! `railopt study`: runs a whole study through the node set.

use std::path::PathBuf;

use anyhow::Context;
use railopt_planner::study::StudyConfig;

use crate::launcher::{StudySpec, run_study};

/// Arguments of `railopt study`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Study config (TOML); the embedded default (the paper's study) when absent.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Simulator workers to start (default: number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "study-out")]
    pub out: PathBuf,
    /// Continue the interrupted study in DIR without repeating finished runs.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Print the embedded default config as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
}

/// Runs `railopt study`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.print_config {
        print!("{}", StudyConfig::default_toml());
        return Ok(());
    }
    let (out, resume) = match args.resume {
        Some(dir) => (dir, true),
        None => (args.out, false),
    };
    let config_text = match (&args.config, resume) {
        (Some(path), _) => std::fs::read_to_string(path)
            .with_context(|| format!("reading the study config `{}`", path.display()))?,
        // A resumed study runs the config it started with.
        (None, true) => std::fs::read_to_string(out.join("study.toml"))
            .with_context(|| format!("reading `{}`", out.join("study.toml").display()))?,
        (None, false) => StudyConfig::default_toml().to_owned(),
    };
    let workers = args.workers.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(usize::from)
            .unwrap_or(1)
    });
    let outcome = run_study(&StudySpec {
        config_text,
        workers,
        out: out.clone(),
        resume,
        bin_dir: None,
        progress: true,
    })?;
    eprintln!(
        "railopt: study {} finished: {}/{} jobs, {} re-queued, {} workers lost; output in `{}`",
        outcome.study_id,
        outcome.done,
        outcome.total,
        outcome.requeued,
        outcome.workers_lost,
        out.display()
    );
    Ok(())
}
