//! The planner node: conductor of a study and the only work server.
//!
//! * Work dispatch (pull model): idle workers' "ready" requests wait in a
//!   queue; each is answered with exactly one job, lowest pending id first.
//!   Each job handed out gets a lease (job → worker node id).
//! * Liveness: every [`LEASE_SCAN_INTERVAL`](railopt_messages::LEASE_SCAN_INTERVAL)
//!   the planner lists the domain's nodes, cleans up the dead ones, and
//!   re-queues every job leased to a node that is no longer alive
//!   (at-least-once delivery; results are de-duplicated by job id).
//! * Results: each accepted result is re-published on `accepted` (single
//!   publisher, nothing dropped) for the fitter and analyzer, and written
//!   to the journal (`runs.jsonl`) in job-id order: as soon as every
//!   lower-id job is written, and at the latest when the planner stops,
//!   however it stops.
//! * Phases: phase one runs the jobs that do not depend on the
//!   robust-design decision; the analyzer's decision adds phase two; the
//!   analyzer's completion ends the study, after which every request is
//!   answered with "shutdown".
//! * Resume: journaled jobs are not run again; they are replayed on
//!   `accepted` as soon as their phase is planned.
//!
//! The rules live in `dispatch` (the `Planner`: one method per event, no
//! IPC) and the file format in `journal`; [`run_planner`] is the IPC side:
//! inside the shared node loop ([`railopt_messages::run_node_loop`]) it
//! receives from the ports, calls the planner, and sends what it returns.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::SynchronousMultiplexing;
use iceoryx2::service::Service;
use railopt_messages::{self as msg, DecisionWire, JobResult, MessageError};
use railopt_simulator::SimulationCase;
use railopt_study::factors::FactorValues;

pub mod cli;
#[cfg(feature = "cluster")]
pub mod cluster;
pub mod config_file;
mod dispatch;
mod journal;
mod node;

use dispatch::{Planner, Verdict};
pub use journal::{JournalRecord, JournalReplay, read_journal};

/// One job as the dispatcher sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedJob {
    /// Unique, deterministic id.
    pub id: u64,
    /// What the job is for (journaled as is).
    pub stage: serde_json::Value,
    /// Every factor's value by name (journaled as is; empty for jobs that
    /// come without a study's factors).
    pub factors: FactorValues,
    /// The simulation.
    pub case: SimulationCase,
}

/// The jobs of a phase: some listed, and perhaps a stretch made one at a
/// time as workers ask (a Monte Carlo stage of 100,000 runs is then never
/// held whole).
#[derive(Default)]
pub struct PhaseJobs<'a> {
    /// Jobs made up front.
    pub listed: Vec<PlannedJob>,
    /// Jobs made on demand; their ids follow the listed ones'.
    pub generated: Option<GeneratedJobs<'a>>,
}

impl From<Vec<PlannedJob>> for PhaseJobs<'_> {
    fn from(listed: Vec<PlannedJob>) -> Self {
        Self {
            listed,
            generated: None,
        }
    }
}

/// A stretch of jobs made on demand, in id order.
pub struct GeneratedJobs<'a> {
    /// Their ids.
    pub ids: std::ops::Range<u64>,
    /// Their [`study_stage`](msg::study_stage) code, for progress.
    pub stage_code: u32,
    /// Job `id`, made now: the same job whenever it is asked for.
    pub make: Box<dyn Fn(u64) -> Option<PlannedJob> + 'a>,
}

/// What the dispatcher needs from a study plan.
pub trait JobPlan {
    /// Jobs that do not depend on the decision.
    fn phase_one(&self) -> Vec<PlannedJob>;
    /// Jobs that validate a decision.
    fn phase_two(&self, decision: &DecisionWire) -> Result<PhaseJobs<'_>, String>;
    /// The surrogate fitter's task, published once for the fitter; `None`
    /// when the plan has no fitter.
    fn fit_task(&self) -> Option<railopt_surrogate::FitTask> {
        None
    }
    /// The model that runs the jobs, published once for the workers.
    fn simulator(&self) -> railopt_simulator::Simulator {
        railopt_simulator::Simulator::Builtin
    }
    /// Phase two's size as known before the decision (the progress shows
    /// it from the start; the decision corrects it).
    fn planned_phase_two_jobs(&self) -> usize {
        0
    }
    /// The [`study_stage`](msg::study_stage) code of a job, for progress.
    fn stage_code(&self, _job: &PlannedJob) -> u32 {
        msg::study_stage::JOBS
    }
    /// What a result must carry to count, and how often a job may come
    /// back without it; `None` takes results as they come (a host's relay
    /// forwards them, and its study judges).
    fn result_rule(&self) -> Option<ResultRule> {
        None
    }
}

/// What makes a result complete: a finite W where the study needs it, and
/// every output in `outputs`, finite. A result from the lease holder that lacks one is a
/// failed attempt of its job: the job runs again, up to `attempts` times in
/// all, and then the study stops with the missing output named.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultRule {
    /// Outputs beside W that every result must report (the objective's and
    /// the limits').
    pub outputs: Vec<String>,
    /// Attempts a job gets (at least 1).
    pub attempts: u32,
    /// Whether W is needed (it is the objective or a limit's output; a
    /// `railopt-job/2` model need not report it otherwise).
    pub needs_w: bool,
}

impl ResultRule {
    /// What `outputs` lacks, in words; `None` when it is complete.
    pub fn lacking(&self, outputs: &railopt_simulator::ModelOutputs) -> Option<String> {
        if self.needs_w && !outputs.w.is_finite() {
            return Some(if outputs.w.is_nan() {
                "it lacks `w`, which the study's objective.output or constraints.limits name"
                    .to_owned()
            } else {
                format!("its W is {}", outputs.w)
            });
        }
        self.outputs
            .iter()
            .find_map(|name| match outputs.get(name) {
                None => Some(format!(
                    "it lacks the output `{name}`, which the study's objective.output or constraints.limits name"
                )),
                Some(value) if !value.is_finite() => {
                    Some(format!("its output `{name}` is {value}"))
                }
                Some(_) => None,
            })
    }
}

/// Planner settings.
#[derive(Debug, Clone)]
pub struct PlannerOptions {
    /// Journal file (`<out>/runs.jsonl`); `None` keeps no journal.
    pub journal: Option<PathBuf>,
    /// Read the journal first and do not re-run what it holds.
    pub resume: bool,
    /// Subscribers that must be connected to `accepted` (fitter, analyzer)
    /// before any result is accepted, so none of them misses one.
    pub consumers: usize,
    /// A lease older than this (and than
    /// [`LEASE_TIMEOUT_PER_SLOWEST_JOB`](msg::LEASE_TIMEOUT_PER_SLOWEST_JOB)
    /// times the slowest job so far) is presumed stuck and handed out again.
    pub lease_timeout: std::time::Duration,
    /// Keep every accepted result for [`PlannerSummary::results`] (tests
    /// and relays compare them). A study's planner does not: the journal
    /// and the consumers have them, and a long study would keep them all.
    pub keep_results: bool,
    /// Where hosts of a cluster join the study; `None` serves local
    /// workers only.
    #[cfg(feature = "cluster")]
    pub listen: Option<cluster::Listen>,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            journal: None,
            resume: false,
            consumers: 0,
            lease_timeout: msg::LEASE_TIMEOUT,
            keep_results: true,
            #[cfg(feature = "cluster")]
            listen: None,
        }
    }
}

/// What the planner did.
#[derive(Debug, Clone, Default)]
pub struct PlannerSummary {
    /// Every accepted result, by job id, when
    /// [`PlannerOptions::keep_results`] asked for them.
    pub results: BTreeMap<u64, JobResult>,
    /// Results accepted from workers (not replayed from the journal).
    pub accepted: u64,
    /// The accepted runs' time as their workers measured it (ns).
    pub simulation_ns: u64,
    /// Jobs re-queued after their worker died or their lease expired.
    pub requeued: u64,
    /// Of those, jobs re-queued because their lease expired (the worker
    /// was alive but silent).
    pub expired: u64,
    /// Duplicate results dropped.
    pub duplicates: u64,
    /// Results dropped because their sender did not hold the job's lease.
    pub not_leased: u64,
    /// Results of the lease holder that lacked an output the study needs,
    /// each a failed attempt whose job ran again.
    pub incomplete: u64,
    /// Jobs replayed from the journal.
    pub replayed: u64,
    /// Distinct workers that took at least one job.
    pub workers: usize,
}

/// Planner failures.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// Messaging failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// The journal could not be read or written.
    #[error("journal `{path}`: {reason}")]
    Journal {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The study failed in another node.
    #[error("the study failed: {0}")]
    StudyFailed(String),
    /// SIGINT/SIGTERM.
    #[error("interrupted by a signal; finished runs are in the journal (resume with --resume)")]
    Interrupted,
    /// Another planner serves this study: a study has exactly one.
    #[error(
        "a planner is already running for this study; this one leaves it and its journal alone"
    )]
    AlreadyRunning,
    /// The network side of a cluster failed.
    #[error("{what}: {detail}")]
    Cluster {
        /// What was being done.
        what: &'static str,
        /// What went wrong.
        detail: String,
    },
    /// A study refused this host, or stopped answering it.
    #[error("{0}")]
    Refused(String),
}

/// The network side of a planner loop: the hosts of a cluster (on the
/// study's planner) or the study upstream (on a host's relay). Called from
/// the loop; never blocks.
trait Link {
    /// Results that arrived from the network since the last call; the
    /// loop accepts them like a local worker's.
    fn take_results(&mut self) -> Vec<JobResult>;
    /// Acts on what arrived: answers pulls, queues jobs, ends the study.
    fn serve<R>(&mut self, planner: &mut Planner<'_, R>, now: Instant) -> Result<(), PlannerError>;
    /// The loop's planner judged `result` (a relay hands it upstream).
    fn on_verdict(&mut self, _result: &JobResult, _verdict: &Verdict) {}
    /// Remote node ids whose leases hold.
    fn alive(&self) -> Vec<u128> {
        Vec::new()
    }
    /// Remote peers that have yet to learn that the study is over.
    fn lingering(&self) -> usize {
        0
    }
}

/// A planner of local workers only.
struct NoLink;

impl Link for NoLink {
    fn take_results(&mut self) -> Vec<JobResult> {
        Vec::new()
    }
    fn serve<R>(&mut self, _: &mut Planner<'_, R>, _: Instant) -> Result<(), PlannerError> {
        Ok(())
    }
}

/// Runs the planner in the domain of `config` until the analyzer reports
/// completion (Ok), the study fails, or a signal arrives. However it stops,
/// every accepted result is in the journal.
pub fn run_planner<S: Service>(
    config: &Config,
    plan: &dyn JobPlan,
    options: &PlannerOptions,
) -> Result<PlannerSummary, PlannerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    #[cfg(feature = "cluster")]
    if let Some(listen) = &options.listen {
        let mut gateway = cluster::Gateway::listen::<S>(listen, &plan.simulator(), config)?;
        return node::run_linked::<S, _>(config, plan, options, &mut gateway);
    }
    node::run_linked::<S, _>(config, plan, options, &mut NoLink)
}

fn planned(plan: &railopt_study::study::StudyPlan, job: railopt_study::study::Job) -> PlannedJob {
    PlannedJob {
        id: job.id,
        stage: serde_json::to_value(job.stage).unwrap_or(serde_json::Value::Null),
        factors: plan.point_values(&job.point),
        case: job.case,
    }
}

impl JobPlan for railopt_study::study::StudyPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        railopt_study::study::StudyPlan::phase_one(self)
            .into_iter()
            .map(|job| planned(self, job))
            .collect()
    }
    fn fit_task(&self) -> Option<railopt_surrogate::FitTask> {
        Some(railopt_study::study::StudyPlan::fit_task(self))
    }
    fn simulator(&self) -> railopt_simulator::Simulator {
        self.simulator.clone()
    }
    fn phase_two(&self, decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
        let decision = railopt_messages::convert::decision::decode_decision(decision)
            .map_err(|e| e.to_string())?;
        let two = railopt_study::study::StudyPlan::phase_two(self, &decision)
            .map_err(|e| e.to_string())?;
        let montecarlo = two.montecarlo;
        let ids = montecarlo.ids();
        let stage_code = montecarlo
            .stage(ids.start)
            .map_or(msg::study_stage::JOBS, |stage| {
                railopt_messages::convert::decision::stage_code(&stage)
            });
        Ok(PhaseJobs {
            listed: two
                .validation
                .into_iter()
                .map(|job| planned(self, job))
                .collect(),
            generated: (!ids.is_empty()).then(|| GeneratedJobs {
                ids,
                stage_code,
                make: Box::new(move |id| montecarlo.job(self, id).map(|job| planned(self, job))),
            }),
        })
    }
    fn planned_phase_two_jobs(&self) -> usize {
        railopt_study::study::StudyPlan::planned_phase_two_jobs(self)
    }
    fn result_rule(&self) -> Option<ResultRule> {
        let required = self.required_outputs();
        Some(ResultRule {
            needs_w: required.iter().any(|output| output == "w"),
            outputs: required
                .into_iter()
                .filter(|output| output != "w")
                .collect(),
            attempts: self.config.simulator.retries.saturating_add(1),
        })
    }
    fn stage_code(&self, job: &PlannedJob) -> u32 {
        // The stage was serialised from a `Stage` by `planned`.
        serde_json::from_value::<railopt_study::study::Stage>(job.stage.clone())
            .map(|stage| railopt_messages::convert::decision::stage_code(&stage))
            .unwrap_or(msg::study_stage::JOBS)
    }
}

/// A fixed list of jobs with an optional second phase, for tests and
/// benchmarks of the machinery.
#[derive(Debug, Clone, Default)]
pub struct FixedPlan {
    /// Phase one.
    pub first: Vec<PlannedJob>,
    /// Phase two (the decision is ignored).
    pub second: Vec<PlannedJob>,
}

impl PlannedJob {
    /// Jobs `range` of a stand-in plan for tests and benchmarks of the
    /// machinery: default cases that differ in Kpz (900 + id kN/m).
    pub fn stand_ins(range: std::ops::Range<u64>) -> Vec<PlannedJob> {
        range
            .map(|id| {
                let mut case = SimulationCase::default();
                case.suspension.kpz_kn_per_m = 900.0 + id as f64;
                PlannedJob {
                    id,
                    stage: serde_json::json!({"n": id}),
                    factors: FactorValues::default(),
                    case,
                }
            })
            .collect()
    }
}

impl JobPlan for FixedPlan {
    fn phase_one(&self) -> Vec<PlannedJob> {
        self.first.clone()
    }
    fn phase_two(&self, _decision: &DecisionWire) -> Result<PhaseJobs<'_>, String> {
        Ok(self.second.clone().into())
    }
    fn planned_phase_two_jobs(&self) -> usize {
        self.second.len()
    }
}
