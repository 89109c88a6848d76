//! The planner process: arguments and run.
//!
//! Shared by the node's own binary and by `railopt node …`, the form in
//! which the launcher starts it, so one executable can run every node.

use std::path::PathBuf;

use crate::config_file::read_config;
use crate::{PlannerOptions, run_planner};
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
    /// Also accept worker hosts on this Zenoh endpoint (`tcp/ADDRESS:PORT`);
    /// they must present the token this planner writes to `<out>/host-token`.
    #[cfg(feature = "cluster")]
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// With a `tls/…` endpoint: the directory `railopt tls-init` wrote
    /// (`ca.pem`, `study.pem`, `study.key`).
    #[cfg(feature = "cluster")]
    #[arg(long, value_name = "DIR", requires = "listen")]
    pub tls_dir: Option<PathBuf>,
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
        keep_results: false,
        #[cfg(feature = "cluster")]
        listen: match &args.listen {
            Some(endpoint) => {
                let endpoint = crate::cluster::Endpoint::parse(endpoint, args.tls_dir.as_deref())?;
                Some(listen_for_hosts(endpoint, &args.study, &args.out)?)
            }
            None => None,
        },
        ..PlannerOptions::default()
    };
    let summary = run_planner::<ipc::Service>(&config, &plan, &options)?;
    // The workers' own measure of each job: where a study's time goes.
    railopt_messages::log_line!(
        "railopt-planner: {} results ({} replayed, {:.2} s of simulation on the workers), {} workers, {} re-queued ({} stuck), {} duplicates dropped, {} results without the lease dropped, {} incomplete results retried",
        summary.accepted + summary.replayed,
        summary.replayed,
        summary.simulation_ns as f64 * 1e-9,
        summary.workers,
        summary.requeued,
        summary.expired,
        summary.duplicates,
        summary.not_leased,
        summary.incomplete
    );
    Ok(())
}

/// A new access token for hosts, in `<out>/host-token`, readable by its
/// owner only; says on stderr how a host joins.
#[cfg(feature = "cluster")]
fn listen_for_hosts(
    endpoint: crate::cluster::Endpoint,
    study: &str,
    out: &std::path::Path,
) -> anyhow::Result<crate::cluster::Listen> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;

    let token = crate::cluster::new_token();
    let path = out.join(railopt_messages::cluster::TOKEN_FILE);
    // Written beside and renamed, so a host never reads half a token, and
    // created with the owner's permissions only, never wider for a moment.
    let partial = out.join(format!(
        ".{}.partial",
        railopt_messages::cluster::TOKEN_FILE
    ));
    let _ = std::fs::remove_file(&partial);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&partial)
        .with_context(|| format!("creating `{}`", partial.display()))?;
    writeln!(file, "{token}").with_context(|| format!("writing `{}`", partial.display()))?;
    drop(file);
    std::fs::rename(&partial, &path).with_context(|| format!("writing `{}`", path.display()))?;
    let tls = match endpoint.tls_dir() {
        Some(dir) => format!(
            " --tls-dir DIR (DIR holding {}, {} and {} from {})",
            railopt_messages::cluster::tls_files::CA,
            railopt_messages::cluster::tls_files::HOST_CERT,
            railopt_messages::cluster::tls_files::HOST_KEY,
            dir.display()
        ),
        None => String::new(),
    };
    railopt_messages::log_line!(
        "railopt-planner: hosts join with: railopt host --connect {endpoint} --token-file {}{tls} \
         (copy the files to each host; keys and token stay readable by their owner only)",
        path.display()
    );
    Ok(crate::cluster::Listen {
        endpoint,
        token,
        study: study.to_owned(),
    })
}
