//! Runs a user's vehicle model for the worker: child processes that speak
//! the job protocol (`railopt_simulator::protocol`), with timeouts, retries, and no
//! process left behind.
//!
//! Every model process starts in a process group of its own, so that a
//! timeout or a stopping worker kills the model together with whatever it
//! started (a wrapper's solver, say). A worker killed outright cannot do
//! that, so each model is started through a small `sh` guard: it forks a
//! watcher into the model's group and `exec`s the model in its own place.
//! The watcher checks every [`GUARD_POLL`] whether the model still has the
//! worker as its parent, and kills the whole group once it has not.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError};
use railopt_messages::{CaseWire, status};
use rustix::process::{Pid, Signal, kill_process_group};

use crate::{JobOutcome, JobRunner};
use railopt_messages::convert::case::{decode_case, decode_factors, encode_outputs};
use railopt_simulator::protocol::{self, ExternalModelSpec, JobProtocol, ModelMode, ModelOutputs};

/// How often a model's guard checks that its worker is alive.
pub const GUARD_POLL: &str = "0.2";
/// How often a waiting worker checks for a stop request.
const STOP_POLL: Duration = Duration::from_millis(50);
/// Lines of a model's stderr kept for error messages.
const STDERR_LINES: usize = 8;
/// Longest stderr line kept (characters).
const STDERR_LINE_CHARS: usize = 160;

/// `sh -c` script: `$1` is the worker's pid, the rest the model's argv.
/// `$$` stays the model's pid across `exec`. A zombie model (state `Z`) has
/// exited and waits for the worker to reap it.
const GUARD_SCRIPT: &str = r#"parent=$1; shift
model=$$
(
  while :; do
    { read -r stat < /proc/$model/stat; } 2>/dev/null || exit 0
    rest=${stat##*) }
    set -- $rest
    [ "$1" = Z ] && exit 0
    [ "$2" = "$parent" ] || kill -KILL 0
    sleep GUARD_POLL
  done
) </dev/null >/dev/null 2>&1 &
exec "$@"
"#;

/// The last lines a model wrote to stderr.
#[derive(Default)]
struct StderrTail {
    lines: VecDeque<String>,
}

impl StderrTail {
    fn push(&mut self, line: &str) {
        if self.lines.len() == STDERR_LINES {
            self.lines.pop_front();
        }
        self.lines
            .push_back(line.trim_end().chars().take(STDERR_LINE_CHARS).collect());
    }
}

/// What the stdout reader thread saw.
enum Stdout {
    Line(String),
    End,
    Failed(String),
}

/// One running model process.
struct ModelProcess {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: Receiver<Stdout>,
    stderr: Arc<Mutex<StderrTail>>,
    readers: Vec<JoinHandle<()>>,
    exit: Option<ExitStatus>,
}

impl ModelProcess {
    fn start(command: &[String], protocol: JobProtocol) -> Result<Self, String> {
        let script = GUARD_SCRIPT.replace("GUARD_POLL", GUARD_POLL);
        let mut child = {
            use std::os::unix::process::CommandExt;
            Command::new("sh")
                .arg("-c")
                .arg(script)
                .arg("railopt-model-guard")
                .arg(std::process::id().to_string())
                .args(command)
                .env("RAILOPT_JOB_PROTOCOL", protocol.name())
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .process_group(0)
                .spawn()
                .map_err(|e| format!("the model `{}` could not be started: {e}", command[0]))?
        };
        let stdin = child.stdin.take();
        let (Some(out), Some(err)) = (child.stdout.take(), child.stderr.take()) else {
            return Err("the model's pipes were not set up".into());
        };
        let (sender, stdout) = crossbeam_channel::unbounded();
        let stderr = Arc::new(Mutex::new(StderrTail::default()));
        let tail = Arc::clone(&stderr);
        let readers = vec![
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let event = match line {
                        Ok(line) => Stdout::Line(line),
                        Err(e) => Stdout::Failed(e.to_string()),
                    };
                    let failed = matches!(event, Stdout::Failed(_));
                    if sender.send(event).is_err() || failed {
                        return;
                    }
                }
                let _ = sender.send(Stdout::End);
            }),
            std::thread::spawn(move || {
                let mut reader = BufReader::new(err);
                let mut line = Vec::new();
                while reader.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
                    tail.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .push(&String::from_utf8_lossy(&line));
                    line.clear();
                }
                // Drain anything after a read error so the model never blocks.
                let _ = std::io::copy(&mut reader.into_inner(), &mut std::io::sink());
            }),
        ];
        Ok(Self {
            child,
            stdin,
            stdout,
            stderr,
            readers,
            exit: None,
        })
    }

    fn send(&mut self, text: &str) -> Result<(), String> {
        let stdin = self
            .stdin
            .as_mut()
            .ok_or("the model's stdin is already closed")?;
        stdin
            .write_all(text.as_bytes())
            .and_then(|()| stdin.write_all(b"\n"))
            .and_then(|()| stdin.flush())
            .map_err(|e| format!("the job could not be written to the model ({e})"))
    }

    fn close_stdin(&mut self) {
        self.stdin = None;
    }

    /// The exit status, once the model exited (reaped here).
    fn exited(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten();
        }
        self.exit
    }

    fn stderr_tail(&self) -> Vec<String> {
        self.stderr
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .lines
            .iter()
            .cloned()
            .collect()
    }

    /// Kills the model's whole process group and reaps the model.
    fn kill(mut self) -> Vec<String> {
        self.stdin = None;
        if let Some(group) = i32::try_from(self.child.id()).ok().and_then(Pid::from_raw) {
            // The group outlives a reaped model as long as the guard's
            // watcher or the model's children live in it.
            let _ = kill_process_group(group, Signal::KILL);
        }
        if self.exit.is_none() {
            let _ = self.child.kill();
            self.exit = self.child.wait().ok();
        }
        for reader in self.readers.drain(..) {
            let _ = reader.join();
        }
        self.stderr_tail()
    }
}

impl Drop for ModelProcess {
    fn drop(&mut self) {
        self.stdin = None;
        if let Some(group) = i32::try_from(self.child.id()).ok().and_then(Pid::from_raw) {
            let _ = kill_process_group(group, Signal::KILL);
        }
        if self.exit.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Why one attempt failed.
enum Attempt {
    /// It failed for the reason given; the stderr tail goes with it.
    Failed(String, Vec<String>),
    /// The worker was asked to stop while the model ran.
    Stopped,
}

fn describe_exit(status: Option<ExitStatus>) -> String {
    use std::os::unix::process::ExitStatusExt;
    match status {
        Some(s) if s.code().is_some() => format!("exit status {}", s.code().unwrap_or_default()),
        Some(s) => match s.signal() {
            Some(signal) => format!("signal {signal}"),
            None => s.to_string(),
        },
        None => "unknown exit".into(),
    }
}

/// A user's model, run through the job protocol. Dropping it kills every
/// process it started.
pub struct ExternalModel {
    spec: ExternalModelSpec,
    /// The persistent process, while it lives.
    process: Option<ModelProcess>,
}

impl ExternalModel {
    /// A model that starts its first process with its first job.
    pub fn new(spec: ExternalModelSpec) -> Self {
        Self {
            spec,
            process: None,
        }
    }

    /// Runs job `job_id` with every attempt the spec allows. `Err(None)`:
    /// the worker was asked to stop (`stop` turned true) and the model was
    /// killed; `Err(Some(message))`: every attempt failed.
    pub fn run_job(
        &mut self,
        job_id: u64,
        case: &railopt_simulator::SimulationCase,
        factors: &[f64],
        stop: &dyn Fn() -> bool,
    ) -> Result<ModelOutputs, Option<String>> {
        let job = self.job_line(job_id, case, factors).map_err(Some)?;
        let attempts = self.spec.retries + 1;
        let mut failures = Vec::new();
        let mut last_tail = Vec::new();
        for _ in 0..attempts {
            let outcome = match self.spec.mode {
                ModelMode::Persistent => self.attempt_persistent(job_id, &job, stop),
                ModelMode::PerJob => self.attempt_per_job(job_id, &job, stop),
            };
            match outcome {
                Ok(outputs) => return Ok(outputs),
                Err(Attempt::Stopped) => return Err(None),
                Err(Attempt::Failed(reason, tail)) => {
                    failures.push(reason);
                    last_tail = tail;
                }
            }
        }
        // The planner puts the job id and its inputs in front.
        let mut message = format!(
            "the external model `{}` failed {attempts} attempt{}: {}",
            self.spec.command.join(" "),
            if attempts == 1 { "" } else { "s" },
            failures.join("; then ")
        );
        if last_tail.is_empty() {
            message.push_str(". The model wrote nothing to stderr.");
        } else {
            message.push_str(". Last lines of the model's stderr:");
            for line in &last_tail {
                message.push_str("\n  | ");
                message.push_str(line);
            }
        }
        Err(Some(message))
    }

    /// Job `job_id` in the model's protocol: `railopt-job/1` states the
    /// case, `railopt-job/2` every factor of the study by name.
    fn job_line(
        &self,
        job_id: u64,
        case: &railopt_simulator::SimulationCase,
        factors: &[f64],
    ) -> Result<String, String> {
        match self.spec.protocol {
            JobProtocol::V1 => protocol::job_line(job_id, case).map_err(|e| e.to_string()),
            JobProtocol::V2 => {
                if factors.len() != self.spec.factors.len() {
                    return Err(format!(
                        "the job has {} factor values for the study's {} factors",
                        factors.len(),
                        self.spec.factors.len()
                    ));
                }
                let named: Vec<(&str, f64)> = self
                    .spec
                    .factors
                    .iter()
                    .map(String::as_str)
                    .zip(factors.iter().copied())
                    .collect();
                protocol::job_line_v2(job_id, &named, case).map_err(|e| e.to_string())
            }
        }
    }

    fn timed_out(&self) -> String {
        format!(
            "no result within the timeout of {} s; the model's process group was killed",
            self.spec.timeout.as_secs_f64()
        )
    }

    fn attempt_persistent(
        &mut self,
        job_id: u64,
        job: &str,
        stop: &dyn Fn() -> bool,
    ) -> Result<ModelOutputs, Attempt> {
        if self.process.as_mut().is_some_and(|p| p.exited().is_some()) {
            // It died after its last answer: start a new one.
            self.process.take().map(ModelProcess::kill);
        }
        if self.process.is_none() {
            let started = ModelProcess::start(&self.spec.command, self.spec.protocol)
                .map_err(|reason| Attempt::Failed(reason, Vec::new()))?;
            self.process = Some(started);
        }
        let Some(process) = self.process.as_mut() else {
            return Err(Attempt::Failed("no model process".into(), Vec::new()));
        };
        let outcome = match process.send(job) {
            Ok(()) => await_line(process, self.spec.timeout, stop),
            Err(reason) => Err(Waited::Broken(reason)),
        };
        let failure = match outcome {
            Ok(line) => match protocol::parse_result_of(self.spec.protocol, &line, job_id) {
                Ok(outputs) => return Ok(outputs),
                Err(error) => format!("its answer breaks {}: {error}", self.spec.protocol.name()),
            },
            Err(Waited::Stopped) => {
                self.process.take().map(ModelProcess::kill);
                return Err(Attempt::Stopped);
            }
            Err(Waited::TimedOut) => self.timed_out(),
            Err(Waited::Ended(exit)) => {
                format!("the model ended ({}) before answering", describe_exit(exit))
            }
            Err(Waited::Broken(reason)) => reason,
        };
        // A model that broke the protocol or its timeout is in an unknown
        // state: the next attempt starts a fresh one.
        let tail = self
            .process
            .take()
            .map(ModelProcess::kill)
            .unwrap_or_default();
        Err(Attempt::Failed(failure, tail))
    }

    fn attempt_per_job(
        &mut self,
        job_id: u64,
        job: &str,
        stop: &dyn Fn() -> bool,
    ) -> Result<ModelOutputs, Attempt> {
        let mut process = ModelProcess::start(&self.spec.command, self.spec.protocol)
            .map_err(|reason| Attempt::Failed(reason, Vec::new()))?;
        let deadline = Instant::now() + self.spec.timeout;
        if let Err(reason) = process.send(job) {
            return Err(Attempt::Failed(reason, process.kill()));
        }
        process.close_stdin();
        let mut text = String::new();
        let failure = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break self.timed_out();
            }
            if stop() {
                process.kill();
                return Err(Attempt::Stopped);
            }
            match process.stdout.recv_timeout(left.min(STOP_POLL)) {
                Ok(Stdout::Line(line)) => {
                    text.push_str(&line);
                    text.push('\n');
                }
                Ok(Stdout::Failed(reason)) => break format!("reading its stdout failed: {reason}"),
                Ok(Stdout::End) | Err(RecvTimeoutError::Disconnected) => {
                    match await_exit(&mut process, deadline, stop) {
                        Err(Waited::Stopped) => {
                            process.kill();
                            return Err(Attempt::Stopped);
                        }
                        Err(_) => {
                            break format!(
                                "it closed stdout but did not exit within the timeout of {} s",
                                self.spec.timeout.as_secs_f64()
                            );
                        }
                        Ok(status) if !status.success() => {
                            break format!("the model ended with {}", describe_exit(Some(status)));
                        }
                        Ok(_) if text.trim().is_empty() => {
                            break "the model exited without a result".into();
                        }
                        Ok(_) => match protocol::parse_result_of(self.spec.protocol, &text, job_id)
                        {
                            Ok(outputs) => {
                                // Whatever it left running goes with it.
                                process.kill();
                                return Ok(outputs);
                            }
                            Err(error) => {
                                break format!(
                                    "its answer breaks {}: {error}",
                                    self.spec.protocol.name()
                                );
                            }
                        },
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
            }
        };
        Err(Attempt::Failed(failure, process.kill()))
    }
}

/// Why no line came.
enum Waited {
    Stopped,
    TimedOut,
    Ended(Option<ExitStatus>),
    Broken(String),
}

/// The next non-blank stdout line of a persistent model.
fn await_line(
    process: &mut ModelProcess,
    timeout: Duration,
    stop: &dyn Fn() -> bool,
) -> Result<String, Waited> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(Waited::TimedOut);
        }
        if stop() {
            return Err(Waited::Stopped);
        }
        match process.stdout.recv_timeout(left.min(STOP_POLL)) {
            Ok(Stdout::Line(line)) if line.trim().is_empty() => {}
            Ok(Stdout::Line(line)) => return Ok(line),
            Ok(Stdout::Failed(reason)) => {
                return Err(Waited::Broken(format!(
                    "reading its stdout failed: {reason}"
                )));
            }
            Ok(Stdout::End) | Err(RecvTimeoutError::Disconnected) => {
                let exit = await_exit(process, deadline, stop).ok();
                return Err(Waited::Ended(exit));
            }
            Err(RecvTimeoutError::Timeout) => {}
        }
    }
}

/// Waits for the model to exit (its stdout is closed already).
fn await_exit(
    process: &mut ModelProcess,
    deadline: Instant,
    stop: &dyn Fn() -> bool,
) -> Result<ExitStatus, Waited> {
    loop {
        if let Some(status) = process.exited() {
            return Ok(status);
        }
        if stop() {
            return Err(Waited::Stopped);
        }
        if Instant::now() >= deadline {
            return Err(Waited::TimedOut);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

impl JobRunner for ExternalModel {
    fn run(&mut self, job_id: u64, case: &CaseWire, stop: &dyn Fn() -> bool) -> JobOutcome {
        let factors = decode_factors(case).map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
        let case = decode_case(case).map_err(|e| (status::INVALID_INPUT, e.to_string()))?;
        match self.run_job(job_id, &case, &factors, stop) {
            Ok(outputs) => encode_outputs(&outputs).map_err(|e| (status::FAILED, e.to_string())),
            Err(Some(message)) => Err((status::FAILED, message)),
            Err(None) => Err((status::FAILED, "the worker was stopped".into())),
        }
    }
}
