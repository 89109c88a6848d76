//! `results.json`: the results as their own types serialize them, except
//! that each candidate's origin is in the report's words, not the record
//! the analysis keeps, so that the file and `report.md` say the same, and
//! that the decision's candidates name their control values (the decision
//! itself, as it travels, holds them in the study's order only).
//!
//! The report's tests hold the file to the results' own serialization, so
//! a field added to the results and left out here fails them.

use std::collections::BTreeMap;

use railopt_analysis::feasibility::{LimitConfirmation, LimitsOutcome};
use railopt_analysis::montecarlo::MonteCarloResults;
use railopt_analysis::study::{
    CandidateInfo, ConditionSet, ContinuousOptimum, Extrapolation, FailedJob, RobustOutcome,
    Sample, SnSource, StudyResults, Sweep, TruthCheck,
};
use railopt_analysis::{Anova, TaguchiAnalysis};
use railopt_simulator::ModelOutputs;
use railopt_study::factors::FactorValues;
use railopt_surrogate::{OutputSurrogate, RbfModel};
use serde::Serialize;

use super::format::fmt_origin;

/// [`StudyResults`] as `results.json` has it.
#[derive(Serialize)]
struct Results<'a> {
    name: &'a String,
    simulations: &'a usize,
    training: &'a Vec<Sample>,
    holdout: &'a Vec<Sample>,
    surrogate: &'a RbfModel,
    limit_surrogates: &'a Vec<OutputSurrogate>,
    limits_confirmed: &'a Option<LimitConfirmation>,
    extrapolation: &'a Extrapolation,
    robust: Robust<'a>,
    truth: &'a Option<TruthCheck>,
    validation: &'a ConditionSet,
    extra_validation: &'a Option<ConditionSet>,
    sweeps: &'a Vec<Sweep>,
    montecarlo: &'a Option<MonteCarloResults>,
    failures: &'a Vec<FailedJob>,
    runs: &'a BTreeMap<u64, ModelOutputs>,
}

/// [`RobustOutcome`] as `results.json` has it.
#[derive(Serialize)]
struct Robust<'a> {
    surrogate_w: &'a Vec<Vec<f64>>,
    extrapolated_points: &'a usize,
    extrapolated_factors: &'a Vec<String>,
    analysis: &'a TaguchiAnalysis,
    outer_means: &'a Vec<f64>,
    noise_anova: &'a Anova,
    continuous: &'a Option<ContinuousOptimum>,
    limits: &'a Option<LimitsOutcome>,
    candidates: Vec<Candidate<'a>>,
    decision: DecisionView<'a>,
}

/// The [`Decision`](railopt_study::study::Decision) with its candidates'
/// control values by name.
#[derive(Serialize)]
struct DecisionView<'a> {
    candidates: Vec<DecidedCandidate<'a>>,
}

/// One candidate of the decision: its name and control values.
#[derive(Serialize)]
struct DecidedCandidate<'a> {
    name: &'a String,
    suspension: &'a FactorValues,
}

/// [`CandidateInfo`] as `results.json` has it: its origin in words.
#[derive(Serialize)]
struct Candidate<'a> {
    name: &'a String,
    origin: String,
    suspension: &'a FactorValues,
    predicted_sn: &'a f64,
    predicted_by: &'a SnSource,
    surrogate_sn: &'a f64,
    predicted_mean: &'a f64,
    levels: &'a Option<Vec<usize>>,
    same_as: &'a Vec<String>,
}

impl<'a> Candidate<'a> {
    fn new(info: &'a CandidateInfo) -> Self {
        Self {
            name: &info.name,
            origin: fmt_origin(&info.origin),
            suspension: &info.control,
            predicted_sn: &info.predicted_sn,
            predicted_by: &info.predicted_by,
            surrogate_sn: &info.surrogate_sn,
            predicted_mean: &info.predicted_mean,
            levels: &info.levels,
            same_as: &info.same_as,
        }
    }
}

impl<'a> Robust<'a> {
    /// The outcome without its phase-two jobs, which are the plan's, not
    /// results: the planner plans them again from the decision.
    fn new(robust: &'a RobustOutcome) -> Self {
        Self {
            surrogate_w: &robust.surrogate_w,
            extrapolated_points: &robust.extrapolated_points,
            extrapolated_factors: &robust.extrapolated_factors,
            analysis: &robust.analysis,
            outer_means: &robust.outer_means,
            noise_anova: &robust.noise_anova,
            continuous: &robust.continuous,
            limits: &robust.limits,
            candidates: robust.candidates.iter().map(Candidate::new).collect(),
            // The decision's candidates are the outcome's, in order.
            decision: DecisionView {
                candidates: robust
                    .candidates
                    .iter()
                    .map(|c| DecidedCandidate {
                        name: &c.name,
                        suspension: &c.control,
                    })
                    .collect(),
            },
        }
    }
}

/// The contents of `results.json`.
pub(super) fn results_json(results: &StudyResults) -> serde_json::Result<Vec<u8>> {
    serde_json::to_vec_pretty(&Results {
        name: &results.name,
        simulations: &results.simulations,
        training: &results.training,
        holdout: &results.holdout,
        surrogate: &results.surrogate,
        limit_surrogates: &results.limit_surrogates,
        limits_confirmed: &results.limits_confirmed,
        extrapolation: &results.extrapolation,
        robust: Robust::new(&results.robust),
        truth: &results.truth,
        validation: &results.validation,
        extra_validation: &results.extra_validation,
        sweeps: &results.sweeps,
        montecarlo: &results.montecarlo,
        failures: &results.failures,
        runs: &results.runs,
    })
}
