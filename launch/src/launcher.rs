//! Starts a study's nodes as separate OS processes and supervises them.
//!
//! Planner, fitter, analyzer and N simulator workers are spawned from the
//! binaries next to the current executable, all in the study's own iceoryx2
//! domain. The launcher reaps every child (an unreaped zombie would look
//! alive to iceoryx2's dead-node scan), follows the planner's status
//! broadcast for the progress bar, and decides the outcome:
//!
//! * planner, fitter or analyzer exits non-zero or dies → the study fails,
//!   the others get SIGTERM (then SIGKILL after a grace period);
//! * a worker dies → a warning; the planner re-queues its jobs, the study
//!   goes on as long as some worker is left;
//! * SIGINT/SIGTERM → every node is stopped; the journal allows `--resume`.
//!
//! After the end the study's leftover shared-memory files (of killed
//! processes) are swept, so `/dev/shm` is left clean.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::{CallbackProgression, NodeName, WaitSetBuilder, ipc};
use iceoryx2::waitset::WaitSetRunResult;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use railopt_messages::{self as msg, StudyStatus, fail, study_state, text_of};
use railopt_planner::study::StudyConfig;

/// How often the launcher reaps children and redraws progress.
pub const SUPERVISE_INTERVAL: Duration = Duration::from_millis(100);
/// How long stopped nodes get between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);
/// How long the remaining nodes get to exit after the planner finished.
pub const FINISH_GRACE: Duration = Duration::from_secs(10);

/// What to run.
#[derive(Debug, Clone)]
pub struct StudySpec {
    /// The config text (TOML).
    pub config_text: String,
    /// Number of workers to start.
    pub workers: usize,
    /// Output directory.
    pub out: PathBuf,
    /// Continue the study in `out`.
    pub resume: bool,
    /// Directory of the `railopt` executable that runs the nodes (default:
    /// the current executable).
    pub bin_dir: Option<PathBuf>,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
}

/// How a study ended.
#[derive(Debug, Clone)]
pub struct StudyOutcome {
    /// The study id.
    pub study_id: String,
    /// Jobs accepted.
    pub done: u64,
    /// Jobs in the study.
    pub total: u64,
    /// Jobs re-queued after a worker died or its lease expired.
    pub requeued: u64,
    /// Workers that died on the way.
    pub workers_lost: usize,
}

/// A new study id: time and process id, hex; unique on one machine.
pub fn new_study_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or_default();
    format!(
        "{:x}-{:x}",
        (nanos / 1000) as u64 & 0xffff_ffff_ffff,
        std::process::id()
    )
}

/// The directory holding the node binaries: that of the current executable,
/// or its parent when running from `target/*/deps` (tests).
pub fn default_bin_dir() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the current executable")?;
    let dir = exe
        .parent()
        .context("the current executable has no directory")?
        .to_owned();
    if dir.ends_with("deps")
        && let Some(parent) = dir.parent()
    {
        return Ok(parent.to_owned());
    }
    Ok(dir)
}

/// The `railopt` executable in `dir`, which runs every node as
/// `railopt node <role>`.
fn railopt_executable(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("railopt");
    if !path.is_file() {
        bail!(
            "`{}` not found; build the workspace (cargo build --release)",
            path.display()
        );
    }
    Ok(path)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Planner,
    Fitter,
    Analyzer,
    Worker,
}

struct Proc {
    role: Role,
    name: String,
    child: Child,
    status: Option<ExitStatus>,
}

/// Sends SIGTERM through the system `kill` (the workspace forbids unsafe,
/// so no direct libc call).
fn terminate(pid: u32) {
    let _ = Command::new("kill")
        .arg("-TERM")
        .arg(pid.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

fn stop_all(procs: &mut [Proc]) {
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        terminate(p.child.id());
    }
    let deadline = Instant::now() + STOP_GRACE;
    while Instant::now() < deadline && procs.iter().any(|p| p.status.is_none()) {
        reap(procs);
        std::thread::sleep(SUPERVISE_INTERVAL);
    }
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        let _ = p.child.kill();
        p.status = p.child.wait().ok();
    }
}

fn reap(procs: &mut [Proc]) {
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        if let Ok(Some(status)) = p.child.try_wait() {
            p.status = Some(status);
        }
    }
}

/// Starts and supervises a whole study. Prints `study <id>` on stdout first.
pub fn run_study(spec: &StudySpec) -> anyhow::Result<StudyOutcome> {
    // Reject a bad config before anything runs.
    StudyConfig::from_toml(&spec.config_text)?.check()?;
    if spec.workers == 0 || spec.workers > msg::MAX_WORKERS {
        bail!("--workers must be between 1 and {}", msg::MAX_WORKERS);
    }
    std::fs::create_dir_all(&spec.out)
        .with_context(|| format!("creating `{}`", spec.out.display()))?;
    let id_file = spec.out.join("study-id");
    let study_id = if spec.resume {
        let id = std::fs::read_to_string(&id_file)
            .with_context(|| format!("--resume needs `{}`", id_file.display()))?;
        let id = id.trim().to_owned();
        // A killed run may have left dead nodes and files behind; clean them
        // before the id is reused, but never under a study that still runs.
        msg::sweep_ended_study::<ipc::Service>(&id)?;
        id
    } else {
        let id = new_study_id();
        std::fs::write(&id_file, &id)
            .with_context(|| format!("writing `{}`", id_file.display()))?;
        id
    };
    let config_path = spec.out.join("study.toml");
    std::fs::write(&config_path, &spec.config_text)
        .with_context(|| format!("writing `{}`", config_path.display()))?;
    println!("study {study_id}");

    let exe = match &spec.bin_dir {
        Some(dir) => railopt_executable(dir)?,
        None => std::env::current_exe().context("locating the current executable")?,
    };
    let node = |role: &str| {
        let mut command = Command::new(&exe);
        command.args(["node", role]);
        command
    };
    let out = spec.out.display().to_string();
    let cfg = config_path.display().to_string();
    // Every node gets the same arguments, exactly as launch/node-set.sh
    // starts them: the study id, the config and the output folder.
    let node = |role: &str| {
        let mut command = node(role);
        command.args(["--study", &study_id, "--config", &cfg, "--out", &out]);
        command
    };
    let mut commands: Vec<(Role, String, Command)> = Vec::new();
    let mut planner = node("planner");
    if spec.resume {
        planner.arg("--resume");
    }
    commands.push((Role::Planner, "planner".into(), planner));
    commands.push((Role::Fitter, "fitter".into(), node("fitter")));
    commands.push((Role::Analyzer, "analyzer".into(), node("analyzer")));
    for k in 0..spec.workers {
        commands.push((Role::Worker, format!("worker {k}"), node("worker")));
    }

    // The launcher's own node lives in this block, so its ports are gone
    // before the sweep below.
    let (result, last, workers_lost) = {
        // The launcher's own node: status subscriber, for progress and the end.
        let config = msg::domain_config(&study_id)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("railopt-launcher").map_err(fail("node", "naming"))?)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(fail("node", "creating the launcher node"))?;
        let status_sub = msg::subscriber(
            &msg::open_pubsub::<ipc::Service, StudyStatus>(&node, &msg::STATUS_SPEC)?,
            msg::STATUS,
        )?;
        let status_listener = msg::listener(&node, msg::STATUS)?;
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(fail("waitset", "creating"))?;
        let _l = waitset
            .attach_notification(&status_listener)
            .map_err(fail("waitset", "attaching"))?;
        let _t = waitset
            .attach_interval(SUPERVISE_INTERVAL)
            .map_err(fail("waitset", "attaching"))?;

        let mut procs = Vec::new();
        for (role, name, mut command) in commands {
            let child = command
                .stdin(Stdio::null())
                .spawn()
                .with_context(|| format!("starting the {name}"))?;
            procs.push(Proc {
                role,
                name,
                child,
                status: None,
            });
        }

        let bar = if spec.progress && std::io::stderr().is_terminal() {
            ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr())
        } else {
            ProgressBar::hidden()
        };
        if let Ok(style) = ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} jobs  {per_sec}  ETA {eta}  {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }

        let mut last = StudyStatus::default();
        let mut planner_done_at: Option<Instant> = None;
        let mut workers_lost = 0usize;
        let mut warned_no_workers = false;
        let result: anyhow::Result<()> = loop {
            let run = waitset
                .wait_and_process_once(|_| CallbackProgression::Continue)
                .map_err(fail("waitset", "waiting"));
            match run {
                Ok(WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) => {
                    break Err(anyhow::anyhow!(
                        "interrupted; finished runs are journaled in `{out}` (continue with --resume {out})"
                    ));
                }
                Err(e) => break Err(e.into()),
                Ok(_) => {}
            }
            let _ = status_listener.try_wait(|_| {});
            while let Ok(Some(sample)) = status_sub.receive() {
                last = *sample;
            }
            bar.set_length(last.total);
            bar.set_position(last.done);
            if last.requeued > 0 {
                bar.set_message(format!("{} re-queued", last.requeued));
            }

            let before: Vec<bool> = procs.iter().map(|p| p.status.is_some()).collect();
            reap(&mut procs);
            let mut failure = None;
            for (p, was_done) in procs.iter().zip(before) {
                let Some(status) = p.status else { continue };
                if was_done {
                    continue;
                }
                match p.role {
                    Role::Worker if !status.success() => {
                        workers_lost += 1;
                        bar.suspend(|| {
                            eprintln!(
                                "railopt: {} (pid {}) died ({status}); its jobs are re-queued",
                                p.name,
                                p.child.id()
                            );
                        });
                    }
                    Role::Worker => {}
                    Role::Planner if status.success() => planner_done_at = Some(Instant::now()),
                    _ if status.success() => {}
                    _ => {
                        failure = Some(format!("the {} failed ({status})", p.name));
                    }
                }
            }
            if let Some(failure) = failure {
                // A failed study names its cause in the status; the node
                // that happened to exit first is not it.
                let reason = if last.state == study_state::FAILED {
                    text_of(&last.message)
                } else {
                    failure
                };
                break Err(anyhow::anyhow!("study {study_id} failed: {reason}"));
            }
            let workers_alive = procs
                .iter()
                .any(|p| p.role == Role::Worker && p.status.is_none());
            if !workers_alive
                && planner_done_at.is_none()
                && last.state == study_state::RUNNING
                && !warned_no_workers
            {
                warned_no_workers = true;
                bar.suspend(|| {
                    eprintln!(
                        "railopt: no launched worker is left; the study waits for workers \
                         (add one with `railopt worker --study {study_id}`)"
                    );
                });
            }
            if procs.iter().all(|p| p.status.is_some()) {
                break Ok(());
            }
            if let Some(at) = planner_done_at
                && at.elapsed() > FINISH_GRACE
            {
                break Err(anyhow::anyhow!(
                    "study {study_id}: nodes still running {} s after the planner finished",
                    FINISH_GRACE.as_secs()
                ));
            }
        };
        bar.finish_and_clear();
        if result.is_err() {
            stop_all(&mut procs);
        }
        (result, last, workers_lost)
    };
    // Killed nodes leave files behind; nobody of this study runs any more.
    msg::sweep_study_files(&study_id)?;
    result?;
    Ok(StudyOutcome {
        study_id,
        done: last.done,
        total: last.total,
        requeued: last.requeued,
        workers_lost,
    })
}
