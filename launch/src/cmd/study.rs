//! `railopt study`: runs a whole study through the node set.

use std::path::PathBuf;

use railopt_planner::config_file::read_config;
use railopt_study::constraints::limits_in_force_toml;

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
    /// Print the config as TOML and exit: the embedded default, or the
    /// `--config` file's, with the limits in force written out where the
    /// config leaves them to their defaults.
    #[arg(long)]
    pub print_config: bool,
    /// Also accept worker hosts (`railopt host`) on this Zenoh endpoint,
    /// `tcp/ADDRESS:PORT`; they need the token written to `OUT/host-token`.
    /// `--workers 0` then runs every job on them.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// With `--listen tls/ADDRESS:PORT`: the directory `railopt tls-init`
    /// wrote; the study then speaks only mutually authenticated TLS.
    #[arg(long, value_name = "DIR", requires = "listen")]
    pub tls_dir: Option<PathBuf>,
}

/// Runs `railopt study`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.print_config {
        let file = read_config(args.config.as_deref())?;
        let plan = file.config.clone().check()?;
        let builtin = matches!(plan.simulator, railopt_simulator::Simulator::Builtin);
        print!(
            "{}{}",
            file.text,
            limits_in_force_toml(&file.config.constraints, plan.constraints(), builtin)
        );
        return Ok(());
    }
    // Refused before any file is written or any node started.
    if let Some(listen) = &args.listen {
        railopt_planner::cluster::Endpoint::parse(listen, args.tls_dir.as_deref())?;
    }
    let (out, resume) = match args.resume {
        Some(dir) => (dir, true),
        None => (args.out, false),
    };
    let kept = out.join("study.toml");
    let config_file = match (&args.config, resume) {
        (Some(path), _) => Some(path.as_path()),
        // A resumed study runs the config it started with.
        (None, true) => Some(kept.as_path()),
        (None, false) => None,
    };
    let config_text = read_config(config_file)?.text_to_keep()?;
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
        listen: args.listen,
        tls_dir: args.tls_dir,
    })?;
    railopt_messages::log_line!(
        "railopt: study {} finished: {}/{} jobs, {} re-queued, {} workers lost, {} results without the lease dropped, {} incomplete results retried; output in `{}`",
        outcome.study_id,
        outcome.done,
        outcome.total,
        outcome.requeued,
        outcome.workers_lost,
        outcome.not_leased,
        outcome.incomplete,
        out.display()
    );
    Ok(())
}
