//! `railopt host`: a whole machine joins a study running elsewhere.
//!
//! The host keeps its own iceoryx2 pool: N unchanged simulator workers in
//! a domain of its own, served by a relay (the planner loop of
//! `railopt_planner::cluster`) that pulls batches of jobs from the
//! study over Zenoh and hands the results back. The launcher here starts
//! the workers, reaps them (a zombie would look alive to the relay's
//! scan), and ends when the study does.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use railopt_messages as msg;
use railopt_planner::cluster::{self, Join};

use crate::launcher::{FINISH_GRACE, STOP_GRACE, SUPERVISE_INTERVAL, default_bin_dir, terminate};

/// What to run.
#[derive(Debug, Clone)]
pub struct HostSpec {
    /// The study's Zenoh endpoint, `tcp/ADDRESS:PORT` or `tls/ADDRESS:PORT`.
    pub connect: String,
    /// The TLS directory of a `tls/…` endpoint.
    pub tls_dir: Option<PathBuf>,
    /// The study's `host-token` file.
    pub token_file: PathBuf,
    /// Local simulator workers.
    pub workers: usize,
    /// Jobs per pull; `None` adapts to the measured job time.
    pub batch: Option<usize>,
    /// How long to wait for a study to answer at first.
    pub wait: Duration,
    /// Directory of the `railopt` executable that runs the workers
    /// (default: the current executable's).
    pub bin_dir: Option<PathBuf>,
}

/// How a host ended.
#[derive(Debug, Clone)]
pub enum HostOutcome {
    /// The study completed (`ok`) or failed; `results` were handed back.
    Done {
        /// The study id.
        study: String,
        /// Whether it completed.
        ok: bool,
        /// Results handed back.
        results: u64,
    },
    /// The study had finished before this host joined.
    AlreadyFinished {
        /// The study id.
        study: String,
    },
    /// No study answered at the endpoint within the wait.
    NoStudy,
}

/// Reads and checks a token file.
pub fn read_token(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the token file `{}`", path.display()))?;
    let token = text.trim();
    if token.len() != msg::cluster::TOKEN_HEX_LEN || !token.bytes().all(|b| b.is_ascii_hexdigit()) {
        bail!(
            "`{}` holds no study token ({} hex digits); copy the study's OUT/{}",
            path.display(),
            msg::cluster::TOKEN_HEX_LEN,
            msg::cluster::TOKEN_FILE
        );
    }
    Ok(token.to_owned())
}

fn reap(children: &mut [(Child, Option<std::process::ExitStatus>)]) {
    for (child, status) in children.iter_mut().filter(|(_, s)| s.is_none()) {
        if let Ok(Some(done)) = child.try_wait() {
            *status = Some(done);
        }
    }
}

/// Joins the study and runs this host's workers until it ends.
pub fn run_host(spec: &HostSpec) -> anyhow::Result<HostOutcome> {
    if spec.workers == 0 || spec.workers > msg::MAX_WORKERS {
        bail!("--workers must be between 1 and {}", msg::MAX_WORKERS);
    }
    if let Some(batch) = spec.batch
        && (batch == 0 || batch > msg::cluster::MAX_BATCH)
    {
        bail!("--batch must be between 1 and {}", msg::cluster::MAX_BATCH);
    }
    let endpoint = cluster::Endpoint::parse(&spec.connect, spec.tls_dir.as_deref())?;
    let token = read_token(&spec.token_file)?;
    let joined = match cluster::join(&endpoint, &token, spec.wait)? {
        Join::Joined(joined) => joined,
        Join::Finished { study } => return Ok(HostOutcome::AlreadyFinished { study }),
        Join::NoStudy => return Ok(HostOutcome::NoStudy),
    };
    let study = joined.study.clone();
    // The host's own domain: its workers never meet another host's.
    let local = format!(
        "host-{:012x}-{:x}",
        joined.host as u64 & 0xffff_ffff_ffff,
        std::process::id()
    );
    railopt_messages::log_line!(
        "railopt host: joined study {study} as host {:032x}; {} workers in the local domain {local}",
        joined.host,
        spec.workers
    );
    let config = msg::domain_config(&local)?;

    let dir = match &spec.bin_dir {
        Some(dir) => dir.clone(),
        None => default_bin_dir()?,
    };
    let exe = dir.join("railopt");
    // Spawned from this thread, which lives as long as the host: a worker's
    // parent-death signal fires when the thread that started it ends.
    let parent = std::process::id().to_string();
    let mut children = Vec::new();
    for k in 0..spec.workers {
        let child = Command::new(&exe)
            .args(["node", "worker", "--study", &local])
            .args(["--exit-with-parent", &parent])
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("starting worker {k} (`{}`)", exe.display()));
        match child {
            Ok(child) => children.push((child, None)),
            Err(error) => {
                for (child, _) in &children {
                    terminate(child.id());
                }
                return Err(error);
            }
        }
    }

    let (workers, batch) = (spec.workers, spec.batch);
    let relay_config = config.clone();
    let relay = std::thread::Builder::new()
        .name("railopt-relay".into())
        .spawn(move || cluster::run_relay(*joined, &relay_config, workers, batch))
        .context("starting the relay")?;
    while !relay.is_finished() {
        reap(&mut children);
        std::thread::sleep(SUPERVISE_INTERVAL);
    }
    let outcome = relay
        .join()
        .map_err(|_| anyhow::anyhow!("the relay panicked"))?;
    // Told "shutdown" by the relay, the workers leave on their own.
    let deadline = Instant::now() + FINISH_GRACE;
    loop {
        reap(&mut children);
        if children.iter().all(|(_, s)| s.is_some()) || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(SUPERVISE_INTERVAL);
    }
    for (child, _) in children.iter().filter(|(_, s)| s.is_none()) {
        terminate(child.id());
    }
    let deadline = Instant::now() + STOP_GRACE;
    while Instant::now() < deadline && children.iter().any(|(_, s)| s.is_none()) {
        reap(&mut children);
        std::thread::sleep(SUPERVISE_INTERVAL);
    }
    for (child, status) in children.iter_mut().filter(|(_, s)| s.is_none()) {
        let _ = child.kill();
        *status = child.wait().ok();
    }
    msg::sweep_study_files(&local)?;
    let summary = outcome.with_context(|| format!("host of study {study}"))?;
    Ok(HostOutcome::Done {
        study,
        ok: summary.study_ok,
        results: summary.results,
    })
}
