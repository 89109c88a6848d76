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
//! Progress goes to stderr (stdout carries only the `study <id>` line that
//! scripts read): a bar with the running stage when stderr is a terminal,
//! one plain line per stage otherwise ([`Progress`]).
//!
//! After the end the study's leftover shared-memory files (of killed
//! processes) are swept, so `/dev/shm` is left clean.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::{CallbackProgression, NodeName, WaitSetBuilder, ipc};
use iceoryx2::waitset::WaitSetRunResult;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use railopt_messages::{self as msg, StudyStatus, fail, study_stage, study_state, text_of};
use railopt_study::study::StudyConfig;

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
    /// Show progress on stderr: a bar on a terminal, plain lines otherwise.
    pub progress: bool,
    /// Zenoh endpoint where worker hosts join (`tcp/ADDRESS:PORT` or
    /// `tls/ADDRESS:PORT`).
    pub listen: Option<String>,
    /// The `railopt tls-init` directory of a `tls/…` endpoint.
    pub tls_dir: Option<PathBuf>,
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
    /// Results dropped because their sender did not hold the job's lease.
    pub not_leased: u64,
    /// Results that lacked an output the study needs (their jobs retried).
    pub incomplete: u64,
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
pub fn railopt_executable(dir: &Path) -> anyhow::Result<PathBuf> {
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
pub(crate) fn terminate(pid: u32) {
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

/// A job rate with as many digits as it is worth: three significant ones,
/// per second, or per minute below one a second ("104 jobs/s",
/// "12.3 jobs/s"; 0.75 a second is "45.0 jobs/min").
pub fn format_rate(per_sec: f64) -> String {
    if !(per_sec.is_finite() && per_sec > 0.0) {
        return "0 jobs/s".to_owned();
    }
    let (value, unit) = if per_sec >= 1.0 {
        (per_sec, "s")
    } else {
        (per_sec * 60.0, "min")
    };
    let decimals = if value >= 99.95 {
        0
    } else if value >= 9.995 {
        1
    } else {
        2
    };
    format!("{value:.decimals$} jobs/{unit}")
}

/// The name of a status's stage.
fn stage_name(status: &StudyStatus) -> &'static str {
    study_stage::name(status.stage).unwrap_or("unknown stage")
}

/// The plain progress line of a status: when, which stage, how far, how
/// fast. The rate counts only the jobs run in this launch, not replayed ones.
pub fn stage_line(elapsed: Duration, status: &StudyStatus) -> String {
    let run = status.done.saturating_sub(status.replayed);
    let seconds = elapsed.as_secs_f64();
    let width = status.total.to_string().len();
    format!(
        "railopt: {seconds:6.1} s  {:<20}  {:>width$}/{} jobs  {}",
        stage_name(status),
        status.done,
        status.total,
        format_rate(run as f64 / seconds)
    )
}

/// How the launcher shows a study's progress.
pub enum Progress {
    /// Nothing.
    Hidden,
    /// An `indicatif` bar on a terminal.
    Bar {
        /// The bar.
        bar: ProgressBar,
        /// Jobs replayed from the journal, left out of the rate.
        replayed: Arc<AtomicU64>,
    },
    /// One line per stage, for logs and pipes.
    Lines {
        /// When the study started.
        started: Instant,
        /// The stage of the last line printed.
        stage: Option<u32>,
    },
}

impl Progress {
    /// A bar when `terminal`, plain lines otherwise; nothing unless `show`.
    pub fn new(show: bool, terminal: bool) -> Self {
        if !show {
            return Self::Hidden;
        }
        if !terminal {
            return Self::Lines {
                started: Instant::now(),
                stage: None,
            };
        }
        let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        let replayed = Arc::new(AtomicU64::new(0));
        let seen = Arc::clone(&replayed);
        // Like the plain lines: jobs run since the launch, not replayed ones
        // (indicatif's own rate would count a resume's replay as a burst).
        let rate = move |state: &ProgressState, w: &mut dyn std::fmt::Write| {
            let run = state.pos().saturating_sub(seen.load(Ordering::Relaxed));
            let _ = w.write_str(&format_rate(run as f64 / state.elapsed().as_secs_f64()));
        };
        if let Ok(style) = ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} jobs  {rate}  ETA {eta}  {msg}",
        ) {
            bar.set_style(style.with_key("rate", rate).progress_chars("=> "));
        }
        Self::Bar { bar, replayed }
    }

    /// Shows `status`; returns the plain line it printed, if any.
    pub fn update(&mut self, status: &StudyStatus) -> Option<String> {
        match self {
            Self::Hidden => None,
            Self::Bar { bar, replayed } => {
                replayed.store(status.replayed, Ordering::Relaxed);
                bar.set_length(status.total);
                bar.set_position(status.done);
                let mut message = stage_name(status).to_owned();
                if status.requeued > 0 {
                    let _ = write!(message, ", {} re-queued", status.requeued);
                }
                if status.not_leased > 0 {
                    let _ = write!(
                        message,
                        ", {} results without the lease dropped",
                        status.not_leased
                    );
                }
                if status.incomplete > 0 {
                    let _ = write!(message, ", {} incomplete retried", status.incomplete);
                }
                bar.set_message(message);
                None
            }
            Self::Lines { started, stage } => {
                if *stage == Some(status.stage) {
                    return None;
                }
                *stage = Some(status.stage);
                let line = stage_line(started.elapsed(), status);
                railopt_messages::log_line!("{line}");
                Some(line)
            }
        }
    }

    /// Prints `text` on stderr without tearing the bar.
    pub fn say(&self, text: &str) {
        match self {
            Self::Bar { bar, .. } => bar.suspend(|| railopt_messages::log_line!("{text}")),
            _ => railopt_messages::log_line!("{text}"),
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Self::Bar { bar, .. } = self {
            bar.finish_and_clear();
        }
    }
}

/// Starts and supervises a whole study. Prints `study <id>` on stdout first.
pub fn run_study(spec: &StudySpec) -> anyhow::Result<StudyOutcome> {
    // Reject a bad config before anything runs.
    StudyConfig::from_toml(&spec.config_text)?.check()?;
    check_workers(spec)?;
    let (study_id, config_path) = prepare_folder(spec)?;
    println!("study {study_id}");
    if spec.progress {
        // iceoryx2's tools read `config/iceoryx2.toml` under the working
        // directory, which the planner writes into the output folder.
        railopt_messages::log_line!(
            "railopt: watch it with iceoryx2's tools from its folder: cd {} && iox2 service list",
            spec.out.display()
        );
    }
    let commands = node_commands(spec, &study_id, &config_path)?;
    // The launcher's own node lives in `supervise`, so its ports are gone
    // before the sweep. A supervision that never got going sweeps nothing:
    // a node started outside the launcher may already hold the id.
    let supervised = supervise(spec, &study_id, commands)?;
    // Killed nodes leave files behind; nobody of this study runs any more.
    // The study's own end says more than a failed sweep.
    let swept = msg::sweep_study_files(&study_id);
    let Supervised { last, workers_lost } = supervised?;
    swept?;
    Ok(StudyOutcome {
        study_id,
        done: last.done,
        total: last.total,
        requeued: last.requeued,
        not_leased: last.not_leased,
        incomplete: last.incomplete,
        workers_lost,
    })
}

/// With hosts joining, every job may run on them: 0 workers only then.
fn check_workers(spec: &StudySpec) -> anyhow::Result<()> {
    let fewest = usize::from(spec.listen.is_none());
    if spec.workers < fewest || spec.workers > msg::MAX_WORKERS {
        bail!(
            "--workers must be between {fewest} and {}{}",
            msg::MAX_WORKERS,
            if fewest == 1 {
                " (0 only with --listen, when hosts run the jobs)"
            } else {
                ""
            }
        );
    }
    Ok(())
}

/// The output folder with the study's id and config in it: a new id, or
/// the folder's own when resuming. Returns the id and the config's path.
fn prepare_folder(spec: &StudySpec) -> anyhow::Result<(String, PathBuf)> {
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
    Ok((study_id, config_path))
}

/// The study's nodes as commands: planner, fitter, analyzer and the
/// workers, each with its role and a name for messages.
fn node_commands(
    spec: &StudySpec,
    study_id: &str,
    config_path: &Path,
) -> anyhow::Result<Vec<(Role, String, Command)>> {
    let exe = match &spec.bin_dir {
        Some(dir) => railopt_executable(dir)?,
        None => std::env::current_exe().context("locating the current executable")?,
    };
    let out = spec.out.display().to_string();
    let cfg = config_path.display().to_string();
    // Every node gets the same arguments, exactly as launch/node-set.sh
    // starts them: the study id, the config and the output folder.
    let node = |role: &str| {
        let mut command = Command::new(&exe);
        command.args(["node", role]);
        command.args(["--study", study_id, "--config", &cfg, "--out", &out]);
        command
    };
    let mut planner = node("planner");
    if spec.resume {
        planner.arg("--resume");
    }
    if let Some(endpoint) = &spec.listen {
        planner.args(["--listen", endpoint]);
    }
    if let Some(dir) = &spec.tls_dir {
        planner.arg("--tls-dir").arg(dir);
    }
    let mut commands = vec![
        (Role::Planner, "planner".to_owned(), planner),
        (Role::Fitter, "fitter".to_owned(), node("fitter")),
        (Role::Analyzer, "analyzer".to_owned(), node("analyzer")),
    ];
    for k in 0..spec.workers {
        commands.push((Role::Worker, format!("worker {k}"), node("worker")));
    }
    Ok(commands)
}

/// What supervision saw of a study that ended well.
struct Supervised {
    /// The planner's last status.
    last: StudyStatus,
    /// Workers that died on the way.
    workers_lost: usize,
}

/// Starts `commands` and follows them and the study's status until every
/// node exited; on a failure or a signal the rest are stopped. The outer
/// error: supervision never got going (the launcher's node, or a node that
/// would not start); the inner result: how the study ended.
fn supervise(
    spec: &StudySpec,
    study_id: &str,
    commands: Vec<(Role, String, Command)>,
) -> anyhow::Result<anyhow::Result<Supervised>> {
    // The launcher's own node: status subscriber, for progress and the end.
    let config = msg::domain_config(study_id)?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("railopt-launcher").map_err(fail("node", "naming"))?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(fail("node", "creating the launcher node"))?;
    let msg::Inbox {
        subscriber: status_sub,
        listener: status_listener,
    } = msg::inbox(&node, &msg::STATUS_TOPIC)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(fail("waitset", "creating"))?;
    let _status = waitset
        .attach_notification(&status_listener)
        .map_err(fail("waitset", "attaching"))?;
    let _tick = waitset
        .attach_interval(SUPERVISE_INTERVAL)
        .map_err(fail("waitset", "attaching"))?;

    let mut procs = Vec::new();
    for (role, name, mut command) in commands {
        match command.stdin(Stdio::null()).spawn() {
            Ok(child) => procs.push(Proc {
                role,
                name,
                child,
                status: None,
            }),
            Err(error) => {
                stop_all(&mut procs);
                return Err(anyhow::Error::new(error).context(format!("starting the {name}")));
            }
        }
    }
    let mut watch = Watch {
        progress: Progress::new(spec.progress, std::io::stderr().is_terminal()),
        last: StudyStatus::default(),
        planner_done_at: None,
        workers_lost: 0,
        warned_no_workers: false,
    };
    let out = spec.out.display();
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
        watch.read_status(|| status_sub.receive().ok().flatten().map(|sample| *sample));
        if let Some(reason) = watch.reap(&mut procs) {
            break Err(anyhow::anyhow!("study {study_id} failed: {reason}"));
        }
        watch.warn_when_no_worker_is_left(&procs, spec.workers, study_id);
        if procs.iter().all(|p| p.status.is_some()) {
            break Ok(());
        }
        if let Some(at) = watch.planner_done_at
            && at.elapsed() > FINISH_GRACE
        {
            break Err(anyhow::anyhow!(
                "study {study_id}: nodes still running {} s after the planner finished",
                FINISH_GRACE.as_secs()
            ));
        }
    };
    watch.progress.finish();
    if result.is_err() {
        stop_all(&mut procs);
    }
    Ok(result.map(|()| Supervised {
        last: watch.last,
        workers_lost: watch.workers_lost,
    }))
}

/// What the launcher knows of a running study between two wake-ups.
struct Watch {
    progress: Progress,
    /// The planner's last status.
    last: StudyStatus,
    /// When the planner exited well.
    planner_done_at: Option<Instant>,
    workers_lost: usize,
    warned_no_workers: bool,
}

impl Watch {
    /// Takes every status `next` has; the latest wins.
    fn read_status(&mut self, mut next: impl FnMut() -> Option<StudyStatus>) {
        let mut heard = false;
        while let Some(status) = next() {
            self.last = status;
            heard = true;
        }
        // Nothing to show before the planner's first status.
        if heard {
            self.progress.update(&self.last);
        }
    }

    /// Reaps the children that exited since the last call; the study's
    /// failure, in words, when a node other than a worker failed.
    fn reap(&mut self, procs: &mut [Proc]) -> Option<String> {
        let before: Vec<bool> = procs.iter().map(|p| p.status.is_some()).collect();
        reap(procs);
        let mut failure = None;
        for (p, was_done) in procs.iter().zip(before) {
            let Some(status) = p.status else { continue };
            if was_done {
                continue;
            }
            match p.role {
                Role::Worker if !status.success() => {
                    self.workers_lost += 1;
                    self.progress.say(&format!(
                        "railopt: {} (pid {}) died ({status}); its jobs are re-queued",
                        p.name,
                        p.child.id()
                    ));
                }
                Role::Worker => {}
                Role::Planner if status.success() => self.planner_done_at = Some(Instant::now()),
                _ if status.success() => {}
                _ => failure = Some(format!("the {} failed ({status})", p.name)),
            }
        }
        // A failed study names its cause in the status; the node that
        // happened to exit first is not it.
        failure.map(|failure| {
            if self.last.state == study_state::FAILED {
                text_of(&self.last.message)
            } else {
                failure
            }
        })
    }

    /// Says once that the launched workers are all gone while the study
    /// still needs one.
    fn warn_when_no_worker_is_left(&mut self, procs: &[Proc], launched: usize, study_id: &str) {
        let workers_alive = procs
            .iter()
            .any(|p| p.role == Role::Worker && p.status.is_none());
        if !workers_alive
            && launched > 0
            && self.planner_done_at.is_none()
            && self.last.state == study_state::RUNNING
            && !self.warned_no_workers
        {
            self.warned_no_workers = true;
            self.progress.say(&format!(
                "railopt: no launched worker is left; the study waits for workers \
                 (add one with `railopt worker --study {study_id}`)"
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_has_three_significant_digits_and_drops_to_minutes_below_one_a_second() {
        assert_eq!(format_rate(104.4558), "104 jobs/s");
        assert_eq!(format_rate(99.96), "100 jobs/s");
        assert_eq!(format_rate(12.345), "12.3 jobs/s");
        assert_eq!(format_rate(4.5678), "4.57 jobs/s");
        assert_eq!(format_rate(1.0), "1.00 jobs/s");
        assert_eq!(format_rate(0.75), "45.0 jobs/min");
        assert_eq!(format_rate(0.001), "0.06 jobs/min");
        assert_eq!(format_rate(0.0), "0 jobs/s");
        assert_eq!(format_rate(f64::NAN), "0 jobs/s");
        assert_eq!(format_rate(f64::INFINITY), "0 jobs/s");
    }

    #[test]
    fn a_stage_line_names_the_stage_and_counts_only_jobs_run_in_this_launch() {
        let status = StudyStatus {
            done: 75,
            total: 499,
            replayed: 50,
            stage: study_stage::TRUTH_CHECK,
            ..StudyStatus::default()
        };
        assert_eq!(
            stage_line(Duration::from_millis(2500), &status),
            "railopt:    2.5 s  truth check            75/499 jobs  10.0 jobs/s"
        );
        let unknown = StudyStatus {
            stage: 99,
            ..status
        };
        assert!(stage_line(Duration::from_secs(1), &unknown).contains("unknown stage"));
    }

    #[test]
    fn plain_progress_prints_a_line_only_when_the_stage_changes() {
        let mut progress = Progress::new(true, false);
        let mut status = StudyStatus {
            total: 10,
            stage: study_stage::TRAINING,
            ..StudyStatus::default()
        };
        assert!(
            progress
                .update(&status)
                .is_some_and(|l| l.contains("training"))
        );
        status.done = 3;
        assert_eq!(progress.update(&status), None, "same stage");
        status.stage = study_stage::HOLDOUT;
        assert!(
            progress
                .update(&status)
                .is_some_and(|l| l.contains("hold-out"))
        );
        assert_eq!(Progress::new(false, false).update(&status), None);
    }
}
