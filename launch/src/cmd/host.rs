//! `railopt host`: runs this machine's simulator workers for a study that
//! listens elsewhere (`railopt study --listen`), over Zenoh.

use std::path::PathBuf;
use std::time::Duration;

use crate::host::{HostOutcome, HostSpec, run_host};

/// Arguments of `railopt host`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The study's endpoint, as given to `railopt study --listen`
    /// (`tcp/ADDRESS:PORT` or `tls/ADDRESS:PORT`, with an address this host
    /// can reach).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// With a `tls/…` endpoint: a directory holding the study's `ca.pem`,
    /// `host.pem` and `host.key` (from `railopt tls-init`).
    #[arg(long, value_name = "DIR")]
    pub tls_dir: Option<PathBuf>,
    /// A copy of the study's `OUT/host-token`.
    #[arg(long, value_name = "FILE")]
    pub token_file: PathBuf,
    /// Local simulator workers (default: number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Jobs per pull (default: adapted to the measured job time and round trip).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Seconds to wait for the study to answer before giving up.
    #[arg(long, default_value_t = 60)]
    pub wait_s: u64,
}

/// Runs `railopt host`: exits 0 when the study completed.
pub fn run(args: Args) -> anyhow::Result<()> {
    let workers = args.workers.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(usize::from)
            .unwrap_or(1)
    });
    let outcome = run_host(&HostSpec {
        connect: args.connect.clone(),
        tls_dir: args.tls_dir,
        token_file: args.token_file,
        workers,
        batch: args.batch,
        wait: Duration::from_secs(args.wait_s),
        bin_dir: None,
    })?;
    match outcome {
        HostOutcome::Done {
            study,
            ok: true,
            results,
        } => {
            railopt_messages::log_line!(
                "railopt host: study {study} completed; this host ran {results} jobs"
            );
            Ok(())
        }
        HostOutcome::Done {
            study, ok: false, ..
        } => {
            anyhow::bail!("study {study} failed (its output folder says why)")
        }
        HostOutcome::AlreadyFinished { study } => {
            railopt_messages::log_line!(
                "railopt host: study {study} has finished already; nothing to do"
            );
            Ok(())
        }
        HostOutcome::NoStudy => {
            railopt_messages::log_line!(
                "railopt host: no study answered at {} within {} s (finished, not started, or \
                 another address); nothing to do",
                args.connect,
                args.wait_s
            );
            Ok(())
        }
    }
}
