//! The study's analysis: from a fitted surrogate to the robust-design
//! decision, and from every simulation result to the figures of the report.
//!
//! Stage 3 ([`decide`]) evaluates the crossed design of the plan on the
//! surrogate (the paper's Table 5), runs the Taguchi analysis, and proposes
//! up to three candidates: the best inner run (the paper's choice), the
//! main-effects optimum (which may be no run of the array), and a
//! continuous optimum that maximises S/N over the whole robust-design box
//! (stage 8). Stages 4–7 ([`assemble`]) compare the surrogate with the
//! simulator on the same crossed design, validate the candidates against
//! the initial suspension, and collect the sweeps. Everything is computed in
//! job-id order, so the numbers are independent of which worker ran what.

use std::collections::BTreeMap;

use railopt_doe::design::Design;
use railopt_simulator::ModelOutputs;
use railopt_study::factors::{FactorName, FactorValues};
use railopt_study::study::{
    Candidate, Decision, MAX_CANDIDATES, ParamSet, PhaseTwo, Stage, StudyPlan,
};
use railopt_surrogate::{OutputSurrogate, RbfModel, Surrogates};
use serde::{Deserialize, Serialize};

use crate::feasibility::{
    Binding, DesignLimit, FactorPosition, LimitConfirmation, LimitsOutcome, RefusedChoice,
    box_position, design_limits, excess, is_active, surrogate_feasible, surrogate_of,
};
use crate::montecarlo::MonteCarloResults;
use crate::optimize::{SearchSettings, maximize, maximize_constrained};
use crate::outcomes::Outcomes;
use crate::{
    AnalysisError, Anova, Comparison, Goal, InnerArray, Optimum, TaguchiAnalysis, analyze, compare,
    noise_anova, predict_at, rank::kendall_tau, sn_ratio,
};

/// What became of one job: its figures, or the worker's error message.
pub type JobOutcome = Result<ModelOutputs, String>;

/// The analysis' view of a design: 0-based level codes per run and factor,
/// with the repeated level of each dummy-level factor.
pub fn inner_array(design: &Design) -> InnerArray {
    let factors = design.factors();
    InnerArray {
        factor_names: factors.iter().map(|factor| factor.name.clone()).collect(),
        levels: factors.iter().map(|factor| factor.levels.len()).collect(),
        codes: design.runs().to_vec(),
        dummy: (0..factors.len())
            .map(|k| {
                design.dummy(k).and_then(|dummy| {
                    // The level that more than one column code maps to.
                    (0..dummy.factor_levels)
                        .find(|level| dummy.map.iter().filter(|&&m| m == *level).count() > 1)
                })
            })
            .collect(),
    }
}

/// Where a predicted S/N comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SnSource {
    /// The surrogate at that point, over the outer array.
    Surrogate,
    /// The additive main-effects model of the surrogate's crossed design:
    /// the sum of the chosen levels' effects (no run of the array need sit
    /// there, and it may differ from the surrogate at the point).
    MainEffects,
}

impl SnSource {
    /// How the report names it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Surrogate => "surrogate at the point",
            Self::MainEffects => "main-effects additive model",
        }
    }
}

/// Where a candidate came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CandidateInfo {
    /// Short name (also in the [`Decision`]).
    pub name: String,
    /// How it was chosen, and what the limits made of it.
    pub origin: Origin,
    /// The control factors' values by name (`suspension` in the file, the
    /// paper's control factors being the suspension's).
    #[serde(rename = "suspension")]
    pub control: FactorValues,
    /// S/N predicted for it, by the model `predicted_by` names: the
    /// additive main-effects model for the main-effects optimum, the
    /// surrogate over the outer array for the others.
    pub predicted_sn: f64,
    /// Where `predicted_sn` comes from.
    pub predicted_by: SnSource,
    /// S/N of the surrogate at this point over the outer array, for every
    /// candidate alike: the one to compare candidates by.
    pub surrogate_sn: f64,
    /// Mean W predicted likewise.
    pub predicted_mean: f64,
    /// 0-based levels of the control factors, when it sits on the array's levels.
    pub levels: Option<Vec<usize>>,
    /// Other names this candidate also answers to (a coinciding optimum).
    pub same_as: Vec<String>,
}

/// How a candidate was chosen: its strategy, and what the study's limits
/// made of the strategy's own choice. A record rather than words: the
/// report words it (the origin column, the conclusions, `results.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// The inner run of largest S/N (the paper's rule).
    BestRun {
        /// The run chosen, 0-based.
        run: usize,
        /// The runs it is the largest S/N of.
        among: RunPool,
    },
    /// Per factor, the level of largest mean S/N (the additive model).
    MainEffects {
        /// What the limits made of that level combination.
        levels: LevelChoice,
    },
    /// S/N maximised on the surrogate over the whole robust-design box.
    Continuous {
        /// The limits binding at the optimum (perhaps none) when it was
        /// held to limits; `None` for a study without limits.
        binding: Option<Vec<String>>,
    },
}

/// The inner runs the best-run candidate was chosen among.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunPool {
    /// All of them: the study has no limits, or every run keeps them and
    /// the limits changed nothing.
    All,
    /// The runs that keep every limit on the surrogate.
    Feasible {
        /// How many runs keep every limit.
        feasible: usize,
        /// Inner runs in all.
        runs: usize,
    },
    /// None keeps every limit: the run chosen is the one that breaks them
    /// least.
    NoneFeasible,
}

/// What the limits made of the main-effects level combination.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LevelChoice {
    /// It keeps every limit on the surrogate, or the study has none.
    Kept,
    /// It breaks a limit, so the additive model's best combination that
    /// keeps them all replaces it.
    Feasible,
    /// It breaks a limit and so does every combination: it stays.
    NoneFeasible,
}

/// The continuous robust optimum on the surrogate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContinuousOptimum {
    /// The best control values found, by name (`suspension` in the file).
    #[serde(rename = "suspension")]
    pub control: FactorValues,
    /// S/N over the outer array, on the surrogate.
    pub sn: f64,
    /// Mean W over the outer array, on the surrogate.
    pub mean: f64,
    /// Surrogate evaluations of the search.
    pub evaluations: usize,
}

/// Stage 3 (and 8): the robust design on the surrogate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustOutcome {
    /// Surrogate W per inner run (rows) and outer run (columns).
    pub surrogate_w: Vec<Vec<f64>>,
    /// Crossed-design points outside the surrogate's training box.
    pub extrapolated_points: usize,
    /// Names of the surrogate inputs some crossed point lies outside of.
    pub extrapolated_factors: Vec<String>,
    /// Taguchi analysis of `surrogate_w`.
    pub analysis: TaguchiAnalysis,
    /// Mean surrogate W per outer run (over the inner runs).
    pub outer_means: Vec<f64>,
    /// ANOVA of `outer_means` over the outer array: which running condition
    /// drives W.
    pub noise_anova: Anova,
    /// The continuous optimum, if searched (under the limits, when there
    /// are any).
    pub continuous: Option<ContinuousOptimum>,
    /// The limits beside W on the surrogate: worst cases, feasibility, the
    /// choices they refused and what binds; `None` without limits.
    #[serde(default)]
    pub limits: Option<LimitsOutcome>,
    /// Where each candidate came from, in decision order.
    pub candidates: Vec<CandidateInfo>,
    /// The decision sent to the planner.
    pub decision: Decision,
    /// The phase-two jobs the decision implies, planned once here; the
    /// planner plans the same jobs from the same decision.
    #[serde(skip)]
    pub phase_two: PhaseTwo,
}

/// The surrogate's prediction for the control values `control` at each of
/// the noise values `conditions`, with the dimensions it extrapolated in.
fn surrogate_w(
    plan: &StudyPlan,
    model: &RbfModel,
    control: &[f64],
    conditions: &[Vec<f64>],
) -> Result<Vec<(f64, Vec<usize>)>, AnalysisError> {
    conditions
        .iter()
        .map(|noise| {
            let prediction = model.predict(&plan.point(control, noise))?;
            Ok((prediction.value, prediction.outside_dims))
        })
        .collect()
}

fn same_control(a: &[f64], b: &[f64]) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs());
    a.len() == b.len() && a.iter().zip(b).all(|(&x, &y)| close(x, y))
}

fn push_candidate(candidates: &mut Vec<CandidateInfo>, info: CandidateInfo) {
    if let Some(existing) = candidates
        .iter_mut()
        .find(|existing| same_control(&existing.control.numbers(), &info.control.numbers()))
    {
        existing.same_as.push(info.name);
    } else if candidates.len() < MAX_CANDIDATES {
        candidates.push(info);
    }
}

/// Names of the limits whose surrogate bound `worst` breaks.
fn broken_limits(limits: &[DesignLimit], worst: &[f64]) -> Vec<String> {
    limits
        .iter()
        .zip(worst)
        .filter(|(limit, value)| limit.excess(**value, limit.surrogate_bound()) > 0.0)
        .map(|(limit, _)| limit.output.clone())
        .collect()
}

/// Every combination of levels, `levels[k]` levels for factor k, in
/// lexicographic order.
fn level_combinations(levels: &[usize]) -> Vec<Vec<usize>> {
    let mut all = vec![Vec::new()];
    for &count in levels {
        all = all
            .into_iter()
            .flat_map(|prefix: Vec<usize>| {
                (0..count).map(move |level| {
                    let mut next = prefix.clone();
                    next.push(level);
                    next
                })
            })
            .collect();
    }
    all
}

/// The additive model's best level combination whose design keeps
/// every limit on the surrogate: the combinations in order of predicted
/// S/N, the first feasible one. `None` when none is.
fn feasible_main_effects(
    search: &Search<'_>,
    inner: &InnerArray,
    analysis: &TaguchiAnalysis,
) -> Result<Option<(Optimum, Vec<f64>)>, AnalysisError> {
    let mut ranked: Vec<Optimum> = level_combinations(&inner.levels)
        .iter()
        .map(|levels| predict_at(inner, &analysis.sn_table, &analysis.mean_table, levels))
        .collect::<Result<_, _>>()?;
    // Stable: equal predictions keep the lexicographic order.
    ranked.sort_by(|a, b| b.predicted_sn.total_cmp(&a.predicted_sn));
    for optimum in ranked {
        let control = search
            .plan
            .control_at_levels(&optimum.levels)
            .map_err(|error| AnalysisError::Study {
                reason: error.to_string(),
            })?;
        if search.feasible(&search.worst(&control)?) {
            return Ok(Some((optimum, control)));
        }
    }
    Ok(None)
}

/// Jobs whose results [`decide`] needs: the simulated crossed design, which
/// calibrates the margins of the limits, when the study has both.
pub fn decision_inputs(plan: &StudyPlan) -> Vec<u64> {
    if plan.constraints().limits.is_empty() {
        return Vec::new();
    }
    plan.phase_one()
        .iter()
        .filter(|job| matches!(job.stage, Stage::Truth { .. }))
        .map(|job| job.id)
        .collect()
}

/// How far the surrogate of `output` fell short of the simulator on the
/// simulated crossed design, in the figure feasibility is judged on: the
/// largest amount by which an inner run's worst case over the outer array
/// on the surrogate lies below its simulated worst case (0 when the
/// surrogate never falls short). `None` without a simulated crossed design;
/// failed runs are left out.
fn crossed_shortfall(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    results: &Outcomes,
    limit: &railopt_study::constraints::Limit,
) -> Result<Option<f64>, AnalysisError> {
    let output = limit.output.as_str();
    let model = surrogate_of(surrogates, output)?;
    // On the limit's scale: values grow towards breaking it (a lower
    // limit's are negated), so the worst is the largest.
    let sign = limit.sign();
    // Per inner run: (surrogate worst, simulated worst), on that scale.
    let mut worst: BTreeMap<usize, (f64, f64)> = BTreeMap::new();
    for id in decision_inputs(plan) {
        let job = plan
            .job(id)
            .ok_or(AnalysisError::MissingResult { job: id })?;
        let Stage::Truth { inner, .. } = job.stage else {
            continue;
        };
        let simulated = match results.get(id) {
            Some(Ok(outputs)) => outputs.get(output),
            Some(Err(_)) => None,
            None => return Err(AnalysisError::MissingResult { job: id }),
        };
        if let Some(simulated) = simulated {
            let predicted = sign * model.predict(&job.point)?.value;
            let entry = worst
                .entry(inner)
                .or_insert((f64::NEG_INFINITY, f64::NEG_INFINITY));
            *entry = (entry.0.max(predicted), entry.1.max(sign * simulated));
        }
    }
    Ok(worst
        .values()
        .map(|(surrogate, simulated)| (simulated - surrogate).max(0.0))
        .reduce(f64::max))
}

/// Stage 3: evaluates the crossed design on the surrogate, analyses it and
/// chooses the candidates to validate, each among the designs that keep the
/// study's limits on the surrogate. `results` holds at least the jobs of
/// [`decision_inputs`].
pub fn decide(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    results: &Outcomes,
) -> Result<RobustOutcome, AnalysisError> {
    let crossed = plan.crossed_design();
    let on_surrogate = crossed_on_surrogate(plan, &surrogates.w)?;
    let inner = inner_array(&crossed.inner);
    let analysis = analyze(
        &inner,
        &sn_inputs(plan, &on_surrogate.w),
        plan.objective().sn_goal(),
        plan.config.robust.pool_below_percent,
    )?;
    let noise_anova = noise_anova(&inner_array(&crossed.outer), &on_surrogate.outer_means)?;

    let search = Search {
        plan,
        surrogates,
        goal: plan.objective().sn_goal(),
        outer: plan.outer_conditions(),
        limits: limits_with_margins(plan, surrogates, results)?,
    };
    let screen = search.screen_inner_runs()?;
    let best_run = best_run_candidate(&search, &analysis, &crossed.inner, &screen);
    let main_effects = main_effects_candidate(&search, &inner, &analysis)?;
    let continuous = match continuous_candidate(&search)? {
        Some(free) if !search.limits.is_empty() => {
            let start = screen
                .any_feasible()
                .then(|| best_run.candidate.control.numbers());
            constrained_candidate(&search, free, start)?
        }
        free => ContinuousProposal::unlimited(free),
    };

    let mut candidates = Vec::new();
    let mut refused = Vec::new();
    for proposal in [best_run, main_effects] {
        push_candidate(&mut candidates, proposal.candidate);
        refused.extend(proposal.refused);
    }
    if let Some(info) = continuous.candidate() {
        push_candidate(&mut candidates, info);
    }
    refused.extend(continuous.refused);
    let limits = search.outcome(screen, &candidates, refused, continuous.binding)?;
    let decision = Decision {
        candidates: candidates
            .iter()
            .map(|info| Candidate {
                name: info.name.clone(),
                control: info.control.numbers(),
            })
            .collect(),
    };
    Ok(RobustOutcome {
        surrogate_w: on_surrogate.w,
        extrapolated_points: on_surrogate.extrapolated_points,
        extrapolated_factors: on_surrogate.extrapolated_factors,
        analysis,
        outer_means: on_surrogate.outer_means,
        noise_anova,
        continuous: continuous.optimum,
        limits,
        candidates,
        phase_two: plan
            .phase_two(&decision)
            .map_err(|error| AnalysisError::Study {
                reason: error.to_string(),
            })?,
        decision,
    })
}

/// The crossed design on W's surrogate, and where it extrapolated.
struct CrossedSurrogate {
    /// W per inner run (rows) and outer run (columns).
    w: Vec<Vec<f64>>,
    /// Points outside the surrogate's training box.
    extrapolated_points: usize,
    /// Names of the surrogate inputs some point lies outside of.
    extrapolated_factors: Vec<String>,
    /// Mean W per outer run, over the inner runs.
    outer_means: Vec<f64>,
}

fn crossed_on_surrogate(
    plan: &StudyPlan,
    model: &RbfModel,
) -> Result<CrossedSurrogate, AnalysisError> {
    let outer = plan.outer_conditions();
    let mut w = Vec::new();
    let names = plan.factors().short_names();
    let mut outside = vec![false; names.len()];
    let mut extrapolated_points = 0;
    for run in 0..plan.crossed_design().inner.runs().len() {
        let row = surrogate_w(plan, model, &plan.inner_control(run), &outer)?;
        for (_, dims) in &row {
            if !dims.is_empty() {
                extrapolated_points += 1;
            }
            for &dim in dims {
                if let Some(flag) = outside.get_mut(dim) {
                    *flag = true;
                }
            }
        }
        w.push(row.into_iter().map(|(w, _)| w).collect::<Vec<f64>>());
    }
    let outer_means = (0..outer.len())
        .map(|j| w.iter().map(|row| row[j]).sum::<f64>() / w.len() as f64)
        .collect();
    Ok(CrossedSurrogate {
        w,
        extrapolated_points,
        extrapolated_factors: names
            .into_iter()
            .zip(&outside)
            .filter(|(_, flag)| **flag)
            .map(|(name, _)| name)
            .collect(),
        outer_means,
    })
}

/// The study's limits with their margins, each calibrated on the simulated
/// crossed design where there is one.
fn limits_with_margins(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    results: &Outcomes,
) -> Result<Vec<DesignLimit>, AnalysisError> {
    let mut shortfalls = BTreeMap::new();
    for limit in &plan.constraints().limits {
        shortfalls.insert(
            limit.output.clone(),
            crossed_shortfall(plan, surrogates, results, limit)?,
        );
    }
    design_limits(plan.constraints(), surrogates, |output| {
        shortfalls.get(output).copied().flatten()
    })
}

/// What every candidate strategy reads: the plan, the surrogates, the
/// outer array and the limits with their margins (none without limits).
struct Search<'a> {
    plan: &'a StudyPlan,
    surrogates: &'a Surrogates,
    goal: Goal,
    outer: Vec<Vec<f64>>,
    limits: Vec<DesignLimit>,
}

/// The inner runs against the limits on the surrogate.
struct InnerScreen {
    /// Worst case per inner run (rows) and limit (columns).
    worst: Vec<Vec<f64>>,
    /// Whether each inner run keeps every limit.
    feasible: Vec<bool>,
}

impl InnerScreen {
    fn feasible_runs(&self) -> usize {
        self.feasible.iter().filter(|&&f| f).count()
    }

    fn any_feasible(&self) -> bool {
        self.feasible_runs() > 0
    }
}

/// A strategy's candidate, and the strategy's own choice when the limits
/// refused it.
struct Proposal {
    candidate: CandidateInfo,
    refused: Option<RefusedChoice>,
}

/// The continuous strategy's outcome.
struct ContinuousProposal {
    /// The optimum, under the limits when there are any; `None` when the
    /// study does not search or the search found nothing.
    optimum: Option<ContinuousOptimum>,
    /// Where the optimum sits against the free one and what binds it;
    /// only under limits.
    binding: Option<Binding>,
    /// The free optimum, when the limits refused it.
    refused: Option<RefusedChoice>,
}

impl ContinuousProposal {
    /// The free optimum, with no limits to hold it to.
    fn unlimited(optimum: Option<ContinuousOptimum>) -> Self {
        Self {
            optimum,
            binding: None,
            refused: None,
        }
    }

    fn candidate(&self) -> Option<CandidateInfo> {
        let found = self.optimum.as_ref()?;
        Some(CandidateInfo {
            name: "continuous".to_owned(),
            origin: Origin::Continuous {
                binding: self
                    .binding
                    .as_ref()
                    .map(|binding| binding.active_limits.clone()),
            },
            control: found.control.clone(),
            predicted_sn: found.sn,
            predicted_by: SnSource::Surrogate,
            surrogate_sn: found.sn,
            predicted_mean: found.mean,
            levels: None,
            same_as: Vec::new(),
        })
    }
}

impl Search<'_> {
    /// Worst case of each limit's surrogate at `control` over the outer
    /// array.
    fn worst(&self, control: &[f64]) -> Result<Vec<f64>, AnalysisError> {
        self.limits
            .iter()
            .map(|limit| {
                let model = surrogate_of(self.surrogates, &limit.output)?;
                // On the limit's scale (see `DesignLimit::sign`), so the
                // worst is the largest.
                let sign = limit.sign();
                Ok(sign
                    * surrogate_w(self.plan, model, control, &self.outer)?
                        .into_iter()
                        .map(|(value, _)| sign * value)
                        .fold(f64::NEG_INFINITY, f64::max))
            })
            .collect()
    }

    fn feasible(&self, worst: &[f64]) -> bool {
        surrogate_feasible(&self.limits, worst)
    }

    /// The S/N of `control` on W's surrogate over the outer array.
    fn sn(&self, control: &[f64]) -> f64 {
        surrogate_sn(
            self.plan,
            &self.surrogates.w,
            self.goal,
            &self.outer,
            control,
        )
    }

    /// `candidate`'s own choice, refused for the limits `worst` breaks.
    fn refusal(&self, candidate: &str, control: &[f64], sn: f64, worst: &[f64]) -> RefusedChoice {
        RefusedChoice {
            candidate: candidate.to_owned(),
            control: self.plan.control_values(control),
            sn,
            breaks: broken_limits(&self.limits, worst),
        }
    }

    fn screen_inner_runs(&self) -> Result<InnerScreen, AnalysisError> {
        let worst: Vec<Vec<f64>> = (0..self.plan.crossed_design().inner.runs().len())
            .map(|run| self.worst(&self.plan.inner_control(run)))
            .collect::<Result<_, _>>()?;
        let feasible = worst.iter().map(|worst| self.feasible(worst)).collect();
        Ok(InnerScreen { worst, feasible })
    }

    /// The limits' part of the outcome; `None` without limits.
    fn outcome(
        self,
        screen: InnerScreen,
        candidates: &[CandidateInfo],
        refused: Vec<RefusedChoice>,
        binding: Option<Binding>,
    ) -> Result<Option<LimitsOutcome>, AnalysisError> {
        if self.limits.is_empty() {
            return Ok(None);
        }
        let candidate_worst = candidates
            .iter()
            .map(|info| self.worst(&info.control.numbers()))
            .collect::<Result<_, _>>()?;
        Ok(Some(LimitsOutcome {
            limits: self.limits,
            inner_worst: screen.worst,
            inner_feasible: screen.feasible,
            candidate_worst,
            refused,
            binding,
        }))
    }
}

/// The paper's candidate: the inner run of largest S/N among those that
/// keep every limit; with none feasible, the run that breaks them least.
fn best_run_candidate(
    search: &Search<'_>,
    analysis: &TaguchiAnalysis,
    inner: &Design,
    screen: &InnerScreen,
) -> Proposal {
    let unconstrained = analysis.best_run;
    let runs = screen.feasible.len();
    let feasible = screen.feasible_runs();
    let best = if feasible > 0 {
        (0..runs)
            .filter(|&run| screen.feasible[run])
            .fold(None::<usize>, |best, run| match best {
                Some(b) if analysis.runs[b].sn >= analysis.runs[run].sn => Some(b),
                _ => Some(run),
            })
            .unwrap_or(unconstrained)
    } else {
        (0..screen.worst.len())
            .fold(None::<(usize, f64)>, |best, run| {
                let e = excess(
                    &search.limits,
                    &screen.worst[run],
                    DesignLimit::surrogate_bound,
                );
                match best {
                    Some((_, b)) if b <= e => best,
                    _ => Some((run, e)),
                }
            })
            .map_or(unconstrained, |(run, _)| run)
    };
    let among = if search.limits.is_empty() || best == unconstrained && feasible == runs {
        RunPool::All
    } else if feasible == 0 {
        RunPool::NoneFeasible
    } else {
        RunPool::Feasible { feasible, runs }
    };
    let control = search.plan.inner_control(best);
    Proposal {
        candidate: CandidateInfo {
            name: "best-run".to_owned(),
            origin: Origin::BestRun { run: best, among },
            control: search.plan.control_values(&control),
            predicted_sn: analysis.runs[best].sn,
            predicted_by: SnSource::Surrogate,
            surrogate_sn: search.sn(&control),
            predicted_mean: analysis.runs[best].mean,
            levels: inner.runs().get(best).cloned(),
            same_as: Vec::new(),
        },
        refused: (best != unconstrained).then(|| {
            search.refusal(
                "best-run",
                &search.plan.inner_control(unconstrained),
                analysis.runs[unconstrained].sn,
                &screen.worst[unconstrained],
            )
        }),
    }
}

/// The Taguchi main-effects candidate: per factor the level of largest
/// mean S/N; when that combination breaks a limit, the additive model's
/// best combination that keeps them all.
fn main_effects_candidate(
    search: &Search<'_>,
    inner: &InnerArray,
    analysis: &TaguchiAnalysis,
) -> Result<Proposal, AnalysisError> {
    let plan = search.plan;
    let optimum = &analysis.main_effects_optimum;
    let unconstrained =
        plan.control_at_levels(&optimum.levels)
            .map_err(|error| AnalysisError::Study {
                reason: error.to_string(),
            })?;
    let worst = search.worst(&unconstrained)?;
    let (optimum, control, levels, refused) = if search.feasible(&worst) {
        (optimum.clone(), unconstrained, LevelChoice::Kept, None)
    } else {
        let refused = search.refusal("main-effects", &unconstrained, optimum.predicted_sn, &worst);
        match feasible_main_effects(search, inner, analysis)? {
            Some((feasible, control)) => (feasible, control, LevelChoice::Feasible, Some(refused)),
            None => (
                optimum.clone(),
                unconstrained,
                LevelChoice::NoneFeasible,
                Some(refused),
            ),
        }
    };
    Ok(Proposal {
        candidate: CandidateInfo {
            name: "main-effects".to_owned(),
            origin: Origin::MainEffects { levels },
            control: plan.control_values(&control),
            predicted_sn: optimum.predicted_sn,
            predicted_by: SnSource::MainEffects,
            surrogate_sn: search.sn(&control),
            predicted_mean: optimum.predicted_mean,
            levels: Some(optimum.levels.clone()),
            same_as: Vec::new(),
        },
        refused,
    })
}

/// The continuous surrogate optimum: S/N maximised on W's surrogate over
/// the whole robust-design box, the limits aside. `None` when the study
/// does not search.
fn continuous_candidate(search: &Search<'_>) -> Result<Option<ContinuousOptimum>, AnalysisError> {
    if !search.plan.config.continuous.enabled {
        return Ok(None);
    }
    continuous_optimum(
        search.plan,
        &search.surrogates.w,
        search.goal,
        &search.outer,
    )
}

/// The constrained optimum: the free optimum when it keeps every limit,
/// else S/N maximised subject to them (from `feasible_start` first, a
/// design known to keep them); with where it sits against the free one.
fn constrained_candidate(
    search: &Search<'_>,
    free: ContinuousOptimum,
    feasible_start: Option<Vec<f64>>,
) -> Result<ContinuousProposal, AnalysisError> {
    let free_worst = search.worst(&free.control.numbers())?;
    let (optimum, worst, refused) = if search.feasible(&free_worst) {
        (Some(free.clone()), free_worst, None)
    } else {
        let refused = search.refusal("continuous", &free.control.numbers(), free.sn, &free_worst);
        let limited = constrained_optimum(
            search.plan,
            search.surrogates,
            &search.limits,
            search.goal,
            &search.outer,
            feasible_start,
        )?;
        let worst = match &limited {
            Some(found) => search.worst(&found.control.numbers())?,
            None => Vec::new(),
        };
        (limited, worst, Some(refused))
    };
    let binding = optimum
        .as_ref()
        .map(|found| binding_of(search.plan, &search.limits, found, &free, &worst));
    Ok(ContinuousProposal {
        optimum,
        binding,
        refused,
    })
}

/// Where the control factors of `found` sit, against the unconstrained
/// optimum `free`, and which limits press on it.
fn binding_of(
    plan: &StudyPlan,
    limits: &[DesignLimit],
    found: &ContinuousOptimum,
    free: &ContinuousOptimum,
    worst: &[f64],
) -> Binding {
    let bounds = plan.robust_box();
    let (at, unconstrained) = (found.control.numbers(), free.control.numbers());
    Binding {
        active_limits: limits
            .iter()
            .zip(worst)
            .filter(|(limit, value)| is_active(limit, **value))
            .map(|(limit, _)| limit.output.clone())
            .collect(),
        factors: plan
            .factors()
            .control()
            .iter()
            .zip(bounds)
            .zip(at.iter().zip(unconstrained))
            .map(|((factor, range), (&value, free_value))| FactorPosition {
                factor: factor.short.to_string(),
                value,
                position: box_position(value, range),
                unconstrained: free_value,
                unconstrained_position: box_position(free_value, range),
            })
            .collect(),
        unconstrained_sn: free.sn,
        sn: found.sn,
    }
}

/// The values a crossed design's S/N is computed from, per inner run: the
/// objective's, or their deviations from its target.
fn sn_inputs(plan: &StudyPlan, values: &[Vec<f64>]) -> Vec<Vec<f64>> {
    values
        .iter()
        .map(|row| plan.objective().sn_values(row))
        .collect()
}

/// The S/N of `control` over the outer array on the surrogate; NaN when
/// it cannot be computed (the search walks away from it).
fn surrogate_sn(
    plan: &StudyPlan,
    model: &RbfModel,
    goal: Goal,
    outer: &[Vec<f64>],
    control: &[f64],
) -> f64 {
    surrogate_w(plan, model, control, outer)
        .ok()
        .and_then(|row| {
            let w: Vec<f64> = row.into_iter().map(|(w, _)| w).collect();
            sn_ratio(goal, &plan.objective().sn_values(&w)).ok()
        })
        .unwrap_or(f64::NAN)
}

/// The continuous optimum's starting points in the unit box: the centre and
/// a seeded maximin Latin hypercube.
fn search_starts(plan: &StudyPlan) -> Result<Vec<Vec<f64>>, AnalysisError> {
    let settings = &plan.config.continuous;
    let dims = plan.factors().control().len();
    let mut starts = vec![vec![0.5; dims]];
    if settings.starts > 1 {
        starts.extend(
            railopt_doe::lhs::maximin_lhs(settings.starts - 1, dims, settings.seed, 32).map_err(
                |error| AnalysisError::Study {
                    reason: error.to_string(),
                },
            )?,
        );
    }
    Ok(starts)
}

fn optimum_at(
    plan: &StudyPlan,
    model: &RbfModel,
    goal: Goal,
    outer: &[Vec<f64>],
    x: &[f64],
    evaluations: usize,
) -> Result<ContinuousOptimum, AnalysisError> {
    let w: Vec<f64> = surrogate_w(plan, model, x, outer)?
        .into_iter()
        .map(|(w, _)| w)
        .collect();
    Ok(ContinuousOptimum {
        control: plan.control_values(x),
        sn: sn_ratio(goal, &plan.objective().sn_values(&w))?,
        mean: w.iter().sum::<f64>() / w.len() as f64,
        evaluations,
    })
}

fn continuous_optimum(
    plan: &StudyPlan,
    model: &RbfModel,
    goal: Goal,
    outer: &[Vec<f64>],
) -> Result<Option<ContinuousOptimum>, AnalysisError> {
    let bounds = control_box(plan);
    let search = SearchSettings {
        starts: search_starts(plan)?,
        iterations: 300,
        tolerance: 1e-10,
    };
    let objective = |x: &[f64]| surrogate_sn(plan, model, goal, outer, x);
    let Some(found) = maximize(&bounds, &search, objective) else {
        return Ok(None);
    };
    optimum_at(plan, model, goal, outer, &found.x, found.evaluations).map(Some)
}

/// The robust-design box of the control factors: the continuous search's.
fn control_box(plan: &StudyPlan) -> Vec<(f64, f64)> {
    let controls = plan.factors().control().len();
    plan.robust_box().into_iter().take(controls).collect()
}

/// The continuous optimum under the limits: S/N maximised subject to each
/// limit's surrogate staying below its bound at every outer condition (one
/// constraint per limit and condition, each a share of its limit, so they
/// weigh alike). `feasible_start`, a design known to keep the limits, is
/// tried first.
fn constrained_optimum(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    limits: &[DesignLimit],
    goal: Goal,
    outer: &[Vec<f64>],
    feasible_start: Option<Vec<f64>>,
) -> Result<Option<ContinuousOptimum>, AnalysisError> {
    let model = &surrogates.w;
    let bounds = control_box(plan);
    let mut starts = Vec::new();
    if let Some(start) = feasible_start {
        starts.push(
            start
                .iter()
                .zip(&bounds)
                .map(|(v, (lo, hi))| (v - lo) / (hi - lo))
                .collect(),
        );
    }
    starts.extend(search_starts(plan)?);
    let models: Vec<&RbfModel> = limits
        .iter()
        .map(|limit| surrogate_of(surrogates, &limit.output))
        .collect::<Result<_, _>>()?;
    let search = SearchSettings {
        starts,
        iterations: 2000,
        tolerance: 1e-10,
    };
    let objective = |x: &[f64]| surrogate_sn(plan, model, goal, outer, x);
    let constraints = |x: &[f64]| -> Vec<f64> {
        limits
            .iter()
            .zip(&models)
            .flat_map(|(limit, model)| {
                match surrogate_w(plan, model, x, outer) {
                    Ok(row) => row
                        .into_iter()
                        .map(|(value, _)| -limit.excess(value, limit.surrogate_bound()))
                        .collect(),
                    // An unpredictable point is infeasible.
                    Err(_) => vec![f64::NAN; outer.len()],
                }
            })
            .collect()
    };
    let Some(found) = maximize_constrained(&bounds, &search, objective, constraints) else {
        return Ok(None);
    };
    optimum_at(plan, model, goal, outer, &found.x, found.evaluations).map(Some)
}

/// One simulated sample with its surrogate inputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Job id.
    pub job: u64,
    /// Surrogate inputs: every factor's value, control factors first.
    pub inputs: Vec<f64>,
    /// Outputs of the run: `w` and whatever further outputs the model gave.
    pub ride: ModelOutputs,
}

/// Stage 4: the crossed design simulated, against the surrogate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthCheck {
    /// Simulated W per inner run and outer run.
    pub simulated_w: Vec<Vec<f64>>,
    /// Taguchi analysis of `simulated_w`.
    pub analysis: TaguchiAnalysis,
    /// RMS of surrogate − simulator over every combination.
    pub rmse: f64,
    /// Largest |surrogate − simulator|.
    pub max_abs: f64,
    /// 1 − Σe²/Σ(y − ȳ)² with the simulator as truth.
    pub r2: f64,
    /// Kendall's τ-b between the surrogate's and the simulator's S/N per
    /// inner run.
    pub kendall_tau_sn: f64,
    /// Whether the best inner run is the same on both.
    pub best_run_agrees: bool,
    /// Whether the main-effects optimum is the same on both.
    pub main_effects_agrees: bool,
}

/// W of each parameter set at a list of running conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSet {
    /// The running conditions: the noise factors' values by name.
    pub conditions: Vec<FactorValues>,
    /// W of the initial suspension.
    pub initial: Vec<f64>,
    /// W of each candidate, in decision order.
    pub candidates: Vec<Vec<f64>>,
    /// Initial vs each candidate.
    pub comparisons: Vec<Comparison>,
}

/// A one-at-a-time noise sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The swept noise factor's short name.
    pub variable: FactorName,
    /// Swept values (a load as its share).
    pub values: Vec<f64>,
    /// W of the initial suspension.
    pub initial: Vec<f64>,
    /// W of each candidate, in decision order.
    pub candidates: Vec<Vec<f64>>,
}

/// Extrapolation of the surrogate: training box against robust box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extrapolation {
    /// Names of the surrogate inputs.
    pub factors: Vec<String>,
    /// Training box per input.
    pub training_box: Vec<(f64, f64)>,
    /// Robust-design box per input.
    pub robust_box: Vec<(f64, f64)>,
    /// Crossed-design points outside the training box.
    pub points_outside: usize,
    /// Crossed-design points in all.
    pub points_total: usize,
    /// Inputs in which some point lies outside.
    pub factors_outside: Vec<String>,
}

/// A job that failed on the worker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedJob {
    /// Job id.
    pub job: u64,
    /// What it was for.
    pub stage: Stage,
    /// The worker's message.
    pub reason: String,
}

/// Everything the report says, machine-readable (`results.json`, which
/// words each candidate's [`Origin`] as the report does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyResults {
    /// Study name.
    pub name: String,
    /// Simulations run in all.
    pub simulations: usize,
    /// Training samples, in design order.
    pub training: Vec<Sample>,
    /// Hold-out samples.
    pub holdout: Vec<Sample>,
    /// The fitted surrogate of W (kernel, shape, scaling, weights, metrics).
    pub surrogate: RbfModel,
    /// The surrogates of the constrained outputs, fitted like W's.
    #[serde(default)]
    pub limit_surrogates: Vec<OutputSurrogate>,
    /// The limits confirmed on the simulator at the validation conditions
    /// (initial suspension and every candidate); `None` without limits.
    #[serde(default)]
    pub limits_confirmed: Option<LimitConfirmation>,
    /// Where the surrogate was used outside its training box.
    pub extrapolation: Extrapolation,
    /// Stage 3 on the surrogate.
    pub robust: RobustOutcome,
    /// Stage 4, when the config asks for it.
    pub truth: Option<TruthCheck>,
    /// Stage 6 at the outer-array conditions (the paper's Table 7).
    pub validation: ConditionSet,
    /// Stage 6 at the second set of conditions.
    pub extra_validation: Option<ConditionSet>,
    /// Stage 7.
    pub sweeps: Vec<Sweep>,
    /// The Monte Carlo stage, when the config runs it.
    #[serde(default)]
    pub montecarlo: Option<MonteCarloResults>,
    /// Jobs that failed.
    pub failures: Vec<FailedJob>,
    /// Every finished run's outputs by job id: `w` and the further outputs
    /// its model gave (for an external model, whatever it reported). The
    /// Monte Carlo stage's runs are left out: their W is summed up in
    /// `montecarlo`, their full lines are in `runs.jsonl`, and a stage of
    /// 100,000 runs would otherwise be kept whole for this file.
    #[serde(default)]
    pub runs: BTreeMap<u64, ModelOutputs>,
}

struct Lookup<'a> {
    results: &'a Outcomes,
    failures: Vec<FailedJob>,
}

impl Lookup<'_> {
    fn w(&mut self, job: u64, stage: Stage) -> Result<f64, AnalysisError> {
        match self.results.response(job) {
            Some(Ok(w)) => Ok(w),
            Some(Err(reason)) => {
                self.failures.push(FailedJob {
                    job,
                    stage,
                    reason: reason.to_owned(),
                });
                Ok(f64::NAN)
            }
            None => Err(AnalysisError::MissingResult { job }),
        }
    }
}

/// The study's surrogates fitted from job outcomes, as the fitter node fits
/// them from the accepted results: the plan's fit task run on `results`.
pub fn fit_surrogates(
    plan: &StudyPlan,
    results: &Outcomes,
) -> Result<Surrogates, railopt_surrogate::FitError> {
    plan.fit_task().run(|id, output| {
        results.get(id).map(|outcome| match outcome {
            Ok(outputs) => Ok(outputs.value(output)),
            Err(message) => Err(message.clone()),
        })
    })
}

/// Surrogate samples of a list of job ids.
pub fn samples(
    plan: &StudyPlan,
    ids: &[u64],
    results: &Outcomes,
) -> Result<Vec<Sample>, AnalysisError> {
    ids.iter()
        .map(|&id| {
            let job = plan
                .job(id)
                .ok_or(AnalysisError::MissingResult { job: id })?;
            match results.get(id) {
                Some(Ok(ride)) => Ok(Sample {
                    job: id,
                    inputs: job.point.clone(),
                    ride: ride.clone(),
                }),
                Some(Err(reason)) => Err(AnalysisError::FailedJob {
                    job: id,
                    reason: reason.clone(),
                }),
                None => Err(AnalysisError::MissingResult { job: id }),
            }
        })
        .collect()
}

/// Stages 4–7: assembles the results of every job (both phases) with the
/// surrogates and the decision into the report's figures.
pub fn assemble(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    robust: &RobustOutcome,
    results: &Outcomes,
) -> Result<StudyResults, AnalysisError> {
    let model = &surrogates.w;
    let phase_two = &robust.phase_two;
    let mut lookup = Lookup {
        results,
        failures: Vec::new(),
    };
    let training = samples(plan, &plan.fit_job_ids(), results)?;
    let holdout = samples(plan, &plan.holdout_job_ids(), results)?;

    let crossed = plan.crossed_design();
    let (inner_runs, outer_runs) = (crossed.inner.runs().len(), crossed.outer.runs().len());
    let mut simulated = vec![vec![f64::NAN; outer_runs]; inner_runs];
    let candidates = robust.decision.candidates.len();
    let blank = |n: usize| ConditionSet {
        conditions: Vec::new(),
        initial: vec![f64::NAN; n],
        candidates: vec![vec![f64::NAN; n]; candidates],
        comparisons: Vec::new(),
    };
    let mut validation = blank(outer_runs);
    validation.conditions = plan
        .outer_conditions()
        .iter()
        .map(|noise| plan.noise_values(noise))
        .collect();
    let extra_n = plan.extra_conditions().len();
    let mut extra = blank(extra_n);
    extra.conditions = plan
        .extra_conditions()
        .iter()
        .map(|noise| plan.noise_values(noise))
        .collect();
    let mut sweeps: Vec<Sweep> = plan
        .sweeps()
        .iter()
        .map(|sweep| {
            let n = sweep.values.len();
            Sweep {
                variable: sweep.variable,
                values: sweep.values.clone(),
                initial: vec![f64::NAN; n],
                candidates: vec![vec![f64::NAN; n]; candidates],
            }
        })
        .collect();

    let mut montecarlo_w = vec![vec![f64::NAN; plan.montecarlo_samples().len()]; candidates + 1];
    let mut truth_seen = false;
    let phase_one = plan.phase_one();
    let stages = phase_one
        .iter()
        .map(|job| (job.id, job.stage))
        .chain(phase_two.stages());
    for (id, stage) in stages {
        let slot: Option<&mut f64> = match stage {
            Stage::Training { .. } | Stage::Holdout { .. } => None,
            Stage::Truth { inner, outer } => {
                truth_seen = true;
                simulated.get_mut(inner).and_then(|row| row.get_mut(outer))
            }
            Stage::MonteCarlo { set, sample } => {
                let row = match set {
                    ParamSet::Initial => 0,
                    ParamSet::Candidate(k) => k + 1,
                };
                montecarlo_w.get_mut(row).and_then(|w| w.get_mut(sample))
            }
            Stage::Validation { set, condition } => set_slot(&mut validation, set, condition),
            Stage::Extra { set, condition } => set_slot(&mut extra, set, condition),
            Stage::Sweep {
                set,
                variable,
                index,
            } => sweeps
                .iter_mut()
                .find(|sweep| sweep.variable == variable)
                .and_then(|sweep| match set {
                    ParamSet::Initial => sweep.initial.get_mut(index),
                    ParamSet::Candidate(k) => sweep
                        .candidates
                        .get_mut(k)
                        .and_then(|row| row.get_mut(index)),
                }),
        };
        if let Some(slot) = slot {
            *slot = lookup.w(id, stage)?;
        }
    }

    let truth = if truth_seen {
        Some(truth_check(plan, robust, simulated)?)
    } else {
        None
    };
    fill_comparisons(&mut validation)?;
    let extra_validation = if extra_n > 0 {
        fill_comparisons(&mut extra)?;
        Some(extra)
    } else {
        None
    };
    let montecarlo = montecarlo(plan, robust, montecarlo_w)?;
    let limits_confirmed = robust
        .limits
        .as_ref()
        .map(|limits| confirm_limits(plan, &limits.limits, robust, results, outer_runs));
    let points_total = inner_runs * outer_runs;
    Ok(StudyResults {
        name: plan.config.study.name.clone(),
        simulations: plan.phase_one().len() + phase_two.len(),
        training,
        holdout,
        surrogate: model.clone(),
        limit_surrogates: surrogates.outputs.clone(),
        limits_confirmed,
        extrapolation: Extrapolation {
            factors: plan.factors().short_names(),
            training_box: plan.training_box(),
            robust_box: plan.robust_box(),
            points_outside: robust.extrapolated_points,
            points_total,
            factors_outside: robust.extrapolated_factors.clone(),
        },
        robust: robust.clone(),
        truth,
        validation,
        extra_validation,
        sweeps,
        montecarlo,
        failures: lookup.failures,
        runs: results
            .iter()
            .filter(|(id, _)| !phase_two.montecarlo.ids().contains(id))
            .filter_map(|(id, outcome)| Some((*id, outcome.as_ref().ok()?.clone())))
            .collect(),
    })
}

/// The simulated worst case of every limit for each parameter set over the
/// validation conditions (the outer array), from the runs' own outputs.
fn confirm_limits(
    plan: &StudyPlan,
    limits: &[DesignLimit],
    robust: &RobustOutcome,
    results: &Outcomes,
    conditions: usize,
) -> LimitConfirmation {
    let sets = 1 + robust.decision.candidates.len();
    let mut values = vec![vec![vec![f64::NAN; limits.len()]; conditions]; sets];
    // The initial suspension's validation runs need no decision: they are
    // in phase one.
    // The Monte Carlo stage's jobs are not validation runs.
    for job in plan.phase_one().iter().chain(&robust.phase_two.validation) {
        let Stage::Validation { set, condition } = job.stage else {
            continue;
        };
        let row = match set {
            ParamSet::Initial => 0,
            ParamSet::Candidate(k) => k + 1,
        };
        if let (Some(slot), Some(Ok(outputs))) = (
            values.get_mut(row).and_then(|set| set.get_mut(condition)),
            results.get(job.id),
        ) {
            for (value, limit) in slot.iter_mut().zip(limits) {
                *value = outputs.get(&limit.output).unwrap_or(f64::NAN);
            }
        }
    }
    let mut names = vec!["initial".to_owned()];
    names.extend(robust.decision.candidates.iter().map(|c| c.name.clone()));
    LimitConfirmation::new(limits, names, &values)
}

/// The Monte Carlo statistics of every set; `w[0]` holds the initial
/// suspension's samples, `w[k + 1]` candidate k's. A sample whose run
/// failed in some set is left out of every set, so the comparison stays
/// paired.
fn montecarlo(
    plan: &StudyPlan,
    robust: &RobustOutcome,
    w: Vec<Vec<f64>>,
) -> Result<Option<MonteCarloResults>, AnalysisError> {
    if plan.montecarlo_samples().is_empty() {
        return Ok(None);
    }
    let samples = plan.montecarlo_samples().len();
    let complete: Vec<usize> = (0..samples)
        .filter(|&i| w.iter().all(|set| set[i].is_finite()))
        .collect();
    let pick = |set: &[f64]| complete.iter().map(|&i| set[i]).collect::<Vec<f64>>();
    let candidates: Vec<(String, f64, Vec<f64>)> = robust
        .candidates
        .iter()
        .zip(&w[1..])
        .map(|(info, set)| (info.name.clone(), info.predicted_sn, pick(set)))
        .collect();
    let config = &plan.config.montecarlo;
    let mut results = crate::montecarlo::analyse(
        &pick(&w[0]),
        &candidates,
        config.limit_w,
        config.bootstrap_resamples,
        config.seed,
    )?;
    results.samples_dropped = samples - complete.len();
    Ok(Some(results))
}

fn set_slot(set: &mut ConditionSet, which: ParamSet, condition: usize) -> Option<&mut f64> {
    match which {
        ParamSet::Initial => set.initial.get_mut(condition),
        ParamSet::Candidate(k) => set
            .candidates
            .get_mut(k)
            .and_then(|row| row.get_mut(condition)),
    }
}

fn fill_comparisons(set: &mut ConditionSet) -> Result<(), AnalysisError> {
    set.comparisons = set
        .candidates
        .iter()
        .map(|after| compare(&set.initial, after))
        .collect::<Result<_, _>>()?;
    Ok(())
}

fn truth_check(
    plan: &StudyPlan,
    robust: &RobustOutcome,
    simulated: Vec<Vec<f64>>,
) -> Result<TruthCheck, AnalysisError> {
    let inner = inner_array(&plan.crossed_design().inner);
    let analysis = analyze(
        &inner,
        &sn_inputs(plan, &simulated),
        plan.objective().sn_goal(),
        plan.config.robust.pool_below_percent,
    )?;
    let pairs: Vec<(f64, f64)> = robust
        .surrogate_w
        .iter()
        .flatten()
        .copied()
        .zip(simulated.iter().flatten().copied())
        .collect();
    let n = pairs.len() as f64;
    let mean_truth = pairs.iter().map(|(_, t)| t).sum::<f64>() / n;
    let sse: f64 = pairs.iter().map(|(s, t)| (s - t).powi(2)).sum();
    let sst: f64 = pairs.iter().map(|(_, t)| (t - mean_truth).powi(2)).sum();
    let sn_surrogate: Vec<f64> = robust.analysis.runs.iter().map(|run| run.sn).collect();
    let sn_simulated: Vec<f64> = analysis.runs.iter().map(|run| run.sn).collect();
    Ok(TruthCheck {
        rmse: (sse / n).sqrt(),
        max_abs: pairs.iter().map(|(s, t)| (s - t).abs()).fold(0.0, f64::max),
        r2: 1.0 - sse / sst,
        kendall_tau_sn: kendall_tau(&sn_surrogate, &sn_simulated)?,
        best_run_agrees: analysis.best_run == robust.analysis.best_run,
        main_effects_agrees: analysis.main_effects_optimum.levels
            == robust.analysis.main_effects_optimum.levels,
        simulated_w: simulated,
        analysis,
    })
}
