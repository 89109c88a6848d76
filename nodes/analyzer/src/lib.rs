//! The analyzer node: turns the surrogate into a decision and, once every
//! job of both phases has arrived, into the report.
//!
//! 1. Waits for the surrogates (history 1 on `model`, so it may start late).
//! 2. Once the results the decision needs have arrived too (the simulated
//!    crossed design), calls the analysis' `decide` and publishes the
//!    decision to the planner, which queues phase two.
//! 3. Collects the accepted results of every job of both phases (keyed by
//!    job id, first copy wins; the planner already de-duplicates), each
//!    decoded once on arrival into what the analysis reads: a run's
//!    outputs or its error, not the whole wire message, and of a Monte
//!    Carlo run only W, in a table ([`railopt_analysis::outcomes`]).
//! 4. Calls `finish` (the report) with the results in job-id order and
//!    publishes the completion, after which the planner ends the study.

pub mod cli;
pub mod output;

use std::collections::BTreeSet;
use std::ops::ControlFlow;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::SynchronousMultiplexing;
use iceoryx2::service::Service;
use railopt_messages::convert::fit::decode_surrogates;
use railopt_messages::{
    self as msg, Completion, DecisionWire, JobResult, MessageError, fail, study_state, text_of,
    wire_text,
};
use railopt_study::study::StudyPlan;
use railopt_surrogate::Surrogates;

use railopt_analysis::outcomes::Outcomes;
use railopt_analysis::study::JobOutcome;
use railopt_messages::convert::decision::encode_decision;

/// What the analyzer node asks of the analysis.
pub trait StudyAnalysis {
    /// Jobs of phase one.
    fn phase_one_ids(&self) -> Vec<u64>;
    /// Jobs whose results the decision needs beside the surrogates.
    fn decision_inputs(&self) -> Vec<u64>;
    /// The decision on the surrogates and the results of
    /// [`Self::decision_inputs`], and the ids of the phase-two jobs it implies.
    fn decide(
        &mut self,
        surrogates: &Surrogates,
        results: &Outcomes,
    ) -> Result<(DecisionWire, Vec<u64>), String>;
    /// The jobs of which the analysis needs only W (the Monte Carlo
    /// stage's runs, known with the decision): kept in a table, so a long
    /// stage costs the analyzer 9 bytes a run.
    fn montecarlo_ids(&self) -> Option<std::ops::Range<u64>> {
        None
    }
    /// The output the analysis reads as its response: W unless the
    /// study's objective names another.
    fn response(&self) -> String {
        "w".to_owned()
    }
    /// Everything arrived: write the report.
    fn finish(&mut self, surrogates: &Surrogates, results: &Outcomes) -> Result<(), String>;
}

/// The study's analysis: the robust design on the surrogate decides
/// ([`railopt_analysis::study::decide`]), and the report ([`railopt_report::report_files`])
/// is written into `out_dir`, each file atomically (temporary file, then
/// rename).
#[derive(Debug)]
pub struct StudyReport<'a> {
    /// The study.
    pub plan: &'a StudyPlan,
    /// Where the report goes.
    pub out_dir: std::path::PathBuf,
    /// The decision's full outcome, once decided.
    pub robust: Option<railopt_analysis::study::RobustOutcome>,
}

impl StudyAnalysis for StudyReport<'_> {
    fn response(&self) -> String {
        self.plan.objective().output.clone()
    }

    fn phase_one_ids(&self) -> Vec<u64> {
        self.plan.phase_one().iter().map(|job| job.id).collect()
    }

    fn decision_inputs(&self) -> Vec<u64> {
        railopt_analysis::study::decision_inputs(self.plan)
    }

    fn decide(
        &mut self,
        surrogates: &Surrogates,
        results: &Outcomes,
    ) -> Result<(DecisionWire, Vec<u64>), String> {
        let started = std::time::Instant::now();
        let robust = railopt_analysis::study::decide(self.plan, surrogates, results)
            .map_err(|e| e.to_string())?;
        railopt_messages::log_line!(
            "railopt-analyzer: decided in {:.3} s",
            started.elapsed().as_secs_f64()
        );
        let ids = robust.phase_two.stages().map(|(id, _)| id).collect();
        let wire = encode_decision(&robust.decision).map_err(|e| e.to_string())?;
        self.robust = Some(robust);
        Ok((wire, ids))
    }

    fn montecarlo_ids(&self) -> Option<std::ops::Range<u64>> {
        self.robust
            .as_ref()
            .map(|robust| robust.phase_two.montecarlo.ids())
    }

    fn finish(&mut self, surrogates: &Surrogates, results: &Outcomes) -> Result<(), String> {
        let robust = self
            .robust
            .as_ref()
            .ok_or("the report was asked for before the decision")?;
        let started = std::time::Instant::now();
        let files = railopt_report::report_files(self.plan, surrogates, robust, results)
            .map_err(|e| format!("building the report: {e}"))?;
        crate::output::write_report(&self.out_dir, &files)?;
        railopt_messages::log_line!(
            "railopt-analyzer: report built and written in {:.3} s",
            started.elapsed().as_secs_f64()
        );
        Ok(())
    }
}

/// The analysis' view of an accepted result: the run's outputs or its error.
pub fn outcome(result: &JobResult) -> JobOutcome {
    if result.status == railopt_messages::status::OK {
        railopt_messages::convert::case::decode_outputs(&result.outputs).map_err(|e| e.to_string())
    } else {
        Err(text_of(&result.message))
    }
}

/// Analyzer failures.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzerError {
    /// Messaging failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// The analysis failed.
    #[error("{0}")]
    Analysis(String),
    /// The study failed elsewhere.
    #[error("the study failed: {0}")]
    StudyFailed(String),
    /// SIGINT/SIGTERM.
    #[error("interrupted by a signal")]
    Interrupted,
}

/// Runs the analyzer in the domain of `config` until the study ends.
/// Returns every result it used, by job id.
pub fn run_analyzer<S: Service>(
    config: &Config,
    analysis: &mut dyn StudyAnalysis,
) -> Result<Outcomes, AnalyzerError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-analyzer")?;
    let msg::Inbox {
        subscriber: accepted_sub,
        listener: accepted_listener,
    } = msg::inbox(&node, &msg::ACCEPTED_TOPIC)?;
    msg::announce_consumer(&node)?;
    let msg::Inbox {
        subscriber: model_sub,
        listener: model_listener,
    } = msg::inbox(&node, &msg::MODEL_TOPIC)?;
    let msg::Inbox {
        subscriber: status_sub,
        listener: status_listener,
    } = msg::inbox(&node, &msg::STATUS_TOPIC)?;
    let decisions = msg::outbox(&node, &msg::DECISION_TOPIC)?;
    let completions = msg::outbox(&node, &msg::COMPLETE_TOPIC)?;

    let complete = |ok: bool, message: &str| -> Result<(), AnalyzerError> {
        let receivers = completions
            .publisher
            .send_copy(Completion {
                ok: u32::from(ok),
                reserved: 0,
                message: wire_text(message),
            })
            .map_err(fail(msg::COMPLETE, "publishing"))?;
        // Nobody to wake: say so rather than announce to no one.
        if receivers == 0 {
            return Err(AnalyzerError::StudyFailed(
                "no planner received the completion".into(),
            ));
        }
        completions.announce()?;
        Ok(())
    };

    // The jobs the report needs outside the Monte Carlo table (all of
    // whose jobs it needs).
    let mut wanted: BTreeSet<u64> = analysis.phase_one_ids().into_iter().collect();
    let mut results = Outcomes::new().with_response(&analysis.response());
    // How many of `wanted` are in `results`: counted as they come, since
    // looking them all up at every wake-up grows with the square of a
    // study's size.
    let mut wanted_arrived = 0;
    let decision_inputs = analysis.decision_inputs();
    let mut pending: Option<Surrogates> = None;
    let mut model: Option<Surrogates> = None;
    let mut done = false;
    msg::run_node_loop(
        &[&accepted_listener, &model_listener, &status_listener],
        msg::IDLE_CHECK_INTERVAL,
        || -> Result<ControlFlow<()>, AnalyzerError> {
            while let Some(sample) = accepted_sub
                .receive()
                .map_err(fail(msg::ACCEPTED, "receiving"))?
            {
                if !results.contains(sample.job_id) {
                    results.insert(sample.job_id, outcome(&sample));
                    wanted_arrived += usize::from(wanted.contains(&sample.job_id));
                }
            }
            if pending.is_none()
                && model.is_none()
                && let Some(sample) = model_sub.receive().map_err(fail(msg::MODEL, "receiving"))?
            {
                match decode_surrogates(&sample) {
                    Ok(fitted) => pending = Some(fitted),
                    Err(message) => {
                        complete(false, &message)?;
                        return Err(AnalyzerError::Analysis(message));
                    }
                }
            }
            // The decision waits for its inputs (the simulated crossed
            // design calibrates the limits' margins) as well as the model.
            if model.is_none()
                && pending.is_some()
                && decision_inputs.iter().all(|&id| results.contains(id))
                && let Some(fitted) = pending.take()
            {
                match analysis.decide(&fitted, &results) {
                    Ok((decision, phase_two)) => {
                        if let Some(ids) = analysis.montecarlo_ids() {
                            results.set_montecarlo(ids);
                        }
                        let table = results.montecarlo_ids();
                        for id in phase_two.into_iter().filter(|id| !table.contains(id)) {
                            if wanted.insert(id) && results.contains(id) {
                                wanted_arrived += 1;
                            }
                        }
                        decisions.post(decision)?;
                    }
                    Err(message) => {
                        complete(false, &message)?;
                        return Err(AnalyzerError::Analysis(message));
                    }
                }
                model = Some(fitted);
            }
            if !done
                && let Some(fitted) = &model
                && wanted_arrived == wanted.len()
                && results.montecarlo_complete()
            {
                done = true;
                // Only the study's own jobs (a stray id is dropped).
                results.retain_outside(|id| wanted.contains(&id));
                match analysis.finish(fitted, &results) {
                    Ok(()) => complete(true, "")?,
                    Err(message) => {
                        complete(false, &message)?;
                        return Err(AnalyzerError::Analysis(message));
                    }
                }
            }
            while let Some(sample) = status_sub
                .receive()
                .map_err(fail(msg::STATUS, "receiving"))?
            {
                match sample.state {
                    study_state::FINISHED if done => return Ok(ControlFlow::Break(())),
                    study_state::FAILED => {
                        return Err(AnalyzerError::StudyFailed(text_of(&sample.message)));
                    }
                    _ => {}
                }
            }
            Ok(ControlFlow::Continue(()))
        },
    )?
    .done_or(AnalyzerError::Interrupted)?;
    Ok(results)
}
