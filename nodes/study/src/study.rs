//! The study: its config, and the plan of simulations it implies.
//!
//! A study follows the paper's workflow (training design → surrogate →
//! crossed robust design → validation) and adds the checks the paper lacks:
//! hold-out simulations, a truth check of the whole crossed design on the
//! simulator, a second validation set, noise sweeps and a continuous
//! optimum. [`StudyConfig::check`] validates everything once and returns a
//! [`StudyPlan`]; every node of a study builds the same plan from the same
//! config, so a job id means the same simulation everywhere and no plan
//! needs to travel between processes.
//!
//! Jobs come in two phases. Phase one needs nothing but the config. Phase
//! two simulates the parameters the analysis chose, so it exists only once
//! the [`Decision`] is known; its ids continue after phase one's.

use std::collections::BTreeSet;
use std::path::Path;

use railopt_simulator::{
    Load, RunCondition, SimSettings, SimulationCase, Simulator, SimulatorConfig, SolverKind,
    Suspension, VehicleParams,
};
use railopt_surrogate::{FitOptions, FitTask};
use serde::{Deserialize, Serialize};

use crate::constraints::{Constraints, ConstraintsConfig};
use crate::goal::Goal;
use crate::montecarlo::{MonteCarloConfig, MonteCarloSample};
use railopt_doe::DoeError;
use railopt_doe::design::{CrossedDesign, Design, Factor, Level};

/// The embedded default study (Tables 1, 2 and 4 of the paper).
const DEFAULT_TOML: &str = include_str!("../default-study.toml");

/// Most candidates a decision may name (best run, main-effects optimum,
/// continuous optimum, and one spare).
pub const MAX_CANDIDATES: usize = 4;

/// Names of the surrogate's input dimensions, in order.
pub const SURROGATE_FACTORS: [&str; 7] = ["kpz", "cpz", "ksz", "csz", "speed", "load", "radius"];

/// The surrogate dimension of the load (its share of the capacity).
const LOAD_DIM: usize = 5;

/// Why a study config was rejected.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The TOML text does not parse into a study config.
    #[error("study config does not parse: {reason}")]
    Parse {
        /// What the TOML parser said.
        reason: String,
    },
    /// The config file could not be read.
    #[error("cannot read the study config `{path}`: {reason}")]
    Read {
        /// The file.
        path: String,
        /// What the system said.
        reason: String,
    },
    /// A field holds a value the study cannot use.
    #[error("study config field `{field}`: {reason}")]
    InvalidField {
        /// Dotted path of the field.
        field: String,
        /// Why it is wrong.
        reason: String,
    },
    /// The simulation settings or vehicle are invalid.
    #[error("study config: {0}")]
    Simulation(#[from] railopt_simulator::SimError),
    /// The `[surrogate]` section is invalid.
    #[error("study config field `surrogate.{field}` = {value}: {reason}")]
    Surrogate {
        /// The field inside `[surrogate]`.
        field: &'static str,
        /// Its value.
        value: String,
        /// Why it is wrong.
        reason: &'static str,
    },
    /// A design could not be built.
    #[error("study config design: {0}")]
    Design(#[from] DoeError),
    /// A decision does not fit the plan.
    #[error("decision rejected: {reason}")]
    Decision {
        /// Why.
        reason: String,
    },
}

pub(crate) fn invalid(field: &str, reason: impl Into<String>) -> StudyError {
    StudyError::InvalidField {
        field: field.to_owned(),
        reason: reason.into(),
    }
}

/// Name of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyInfo {
    /// A short name, shown in the report.
    pub name: String,
}

impl Default for StudyInfo {
    fn default() -> Self {
        Self {
            name: "paper-default".to_owned(),
        }
    }
}

/// How far the training design reaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrainingSpan {
    /// The levels written in `[training]` (the paper's ±20 %).
    Table,
    /// Three levels per numeric factor spanning the robust-design levels
    /// (min, middle, max), so the crossed design never extrapolates.
    RobustBox,
}

/// Levels of the study's seven factors: the four control factors (the
/// suspension) and the three noise factors (running conditions). The
/// training design and the robust design each have one; every check,
/// design, box and suspension of a study is derived from these lists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FactorLevels {
    /// Primary stiffness levels (kN/m).
    pub kpz_kn_per_m: Vec<f64>,
    /// Primary damping levels (kN·s/m).
    pub cpz_kns_per_m: Vec<f64>,
    /// Secondary stiffness levels (kN/m).
    pub ksz_kn_per_m: Vec<f64>,
    /// Secondary damping levels (kN·s/m).
    pub csz_kns_per_m: Vec<f64>,
    /// Speed levels (km/h).
    pub speed_kmh: Vec<f64>,
    /// Load levels.
    pub load: Vec<Load>,
    /// Curve-radius levels (m).
    pub radius_m: Vec<f64>,
}

impl FactorLevels {
    /// The numeric lists in surrogate order but without load, with their
    /// field names, units and surrogate dimension.
    fn numeric(&self) -> [(&'static str, &'static str, &'static str, usize, &[f64]); 6] {
        [
            ("kpz_kn_per_m", "kpz", "kN/m", 0, &self.kpz_kn_per_m),
            ("cpz_kns_per_m", "cpz", "kN·s/m", 1, &self.cpz_kns_per_m),
            ("ksz_kn_per_m", "ksz", "kN/m", 2, &self.ksz_kn_per_m),
            ("csz_kns_per_m", "csz", "kN·s/m", 3, &self.csz_kns_per_m),
            ("speed_kmh", "speed", "km/h", 4, &self.speed_kmh),
            ("radius_m", "radius", "m", 6, &self.radius_m),
        ]
    }

    /// Checks every list; `section` is the config path (`training.levels`).
    fn check(&self, section: &str) -> Result<(), StudyError> {
        for (field, _, _, _, levels) in self.numeric() {
            check_levels(&format!("{section}.{field}"), levels, true)?;
        }
        check_loads(&format!("{section}.load"), &self.load)
    }

    /// Factor `dim` of the surrogate order (see [`SURROGATE_FACTORS`]).
    fn factor(&self, dim: usize) -> Factor {
        if dim == LOAD_DIM {
            return load_factor(&self.load);
        }
        self.numeric()
            .into_iter()
            .find(|entry| entry.3 == dim)
            .map(|(_, name, unit, _, levels)| numeric_factor(name, unit, levels))
            .unwrap_or_else(|| numeric_factor("?", "", &[]))
    }

    /// The seven factors in surrogate order: the training design's columns.
    pub fn surrogate_factors(&self) -> Vec<Factor> {
        (0..SURROGATE_FACTORS.len())
            .map(|dim| self.factor(dim))
            .collect()
    }

    /// The control factors (Kpz, Cpz, Ksz, Csz): the inner array's columns.
    pub fn control_factors(&self) -> Vec<Factor> {
        (0..4).map(|dim| self.factor(dim)).collect()
    }

    /// The noise factors (load, speed, radius): the outer array's columns.
    pub fn noise_factors(&self) -> Vec<Factor> {
        [LOAD_DIM, 4, 6]
            .into_iter()
            .map(|dim| self.factor(dim))
            .collect()
    }

    /// `(lowest, highest)` level per surrogate dimension (load as its share).
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        let mut bounds: Vec<(f64, f64)> = self
            .numeric()
            .into_iter()
            .map(|(_, _, _, _, levels)| min_max(levels))
            .collect();
        bounds.insert(LOAD_DIM, load_box(&self.load));
        bounds
    }

    /// The suspension at 0-based levels of the four control factors.
    pub fn suspension_at(&self, levels: &[usize]) -> Option<Suspension> {
        let lists = [
            &self.kpz_kn_per_m,
            &self.cpz_kns_per_m,
            &self.ksz_kn_per_m,
            &self.csz_kns_per_m,
        ];
        let mut values = [0.0; 4];
        for ((slot, list), level) in values.iter_mut().zip(lists).zip(levels) {
            *slot = *list.get(*level)?;
        }
        (levels.len() == 4).then(|| Suspension::from_values(values))
    }

    /// Three levels per numeric factor (lowest, middle, highest) spanning
    /// these, and the same loads: a training design that covers this box.
    fn spanning(&self) -> Self {
        let span = |levels: &[f64]| {
            let (lo, hi) = min_max(levels);
            vec![lo, 0.5 * (lo + hi), hi]
        };
        Self {
            kpz_kn_per_m: span(&self.kpz_kn_per_m),
            cpz_kns_per_m: span(&self.cpz_kns_per_m),
            ksz_kn_per_m: span(&self.ksz_kn_per_m),
            csz_kns_per_m: span(&self.csz_kns_per_m),
            speed_kmh: span(&self.speed_kmh),
            load: self.load.clone(),
            radius_m: span(&self.radius_m),
        }
    }
}

/// Stage 1: the simulations the surrogate is fitted to, and its hold-out set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Orthogonal array of the training design: a catalogue name, or
    /// [`AUTO_ARRAY`] for the smallest that fits the factors' levels.
    pub array: String,
    /// Which levels the training design uses.
    pub span: TrainingSpan,
    /// Hold-out simulations (maximin Latin hypercube in the training box).
    pub holdout_runs: usize,
    /// Seed of the hold-out hypercube.
    pub holdout_seed: u64,
    /// The factor levels (Table 2: ±20 % around the initial suspension).
    pub levels: FactorLevels,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        Self {
            array: "L27".to_owned(),
            span: TrainingSpan::Table,
            holdout_runs: 20,
            holdout_seed: 7,
            levels: FactorLevels {
                kpz_kn_per_m: vec![800.0, 1000.0, 1200.0],
                cpz_kns_per_m: vec![20.0, 25.0, 30.0],
                ksz_kn_per_m: vec![123.2, 154.0, 184.8],
                csz_kns_per_m: vec![32.0, 40.0, 48.0],
                speed_kmh: vec![200.0, 250.0, 300.0],
                load: vec![Load::No, Load::Half, Load::Full],
                radius_m: vec![6000.0, 7000.0, 8000.0],
            },
        }
    }
}

/// Stage 3: the crossed (inner × outer) robust design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustConfig {
    /// Orthogonal array of the inner (control-factor) design: a catalogue
    /// name, or [`AUTO_ARRAY`].
    pub inner_array: String,
    /// Orthogonal array of the outer (noise-factor) design: a catalogue
    /// name, or [`AUTO_ARRAY`].
    pub outer_array: String,
    /// Signal-to-noise goal.
    pub goal: Goal,
    /// ANOVA: effects contributing less than this share (%) are pooled
    /// into the error term.
    pub pool_below_percent: f64,
    /// Simulate every combination of the crossed design too.
    pub truth_check: bool,
    /// The factor levels (Table 4: ±30 %).
    pub levels: FactorLevels,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            inner_array: "L16(4^5)".to_owned(),
            outer_array: "L16(4^5)".to_owned(),
            goal: Goal::Smaller,
            pool_below_percent: 5.0,
            truth_check: true,
            levels: FactorLevels {
                kpz_kn_per_m: vec![700.0, 900.0, 1100.0, 1300.0],
                cpz_kns_per_m: vec![17.5, 22.5, 27.5, 32.5],
                ksz_kn_per_m: vec![107.8, 138.6, 169.4, 200.2],
                csz_kns_per_m: vec![28.0, 34.0, 46.0, 52.0],
                speed_kmh: vec![180.0, 220.0, 260.0, 300.0],
                load: vec![Load::No, Load::Half, Load::Full],
                radius_m: vec![6000.0, 7000.0, 8000.0, 9000.0],
            },
        }
    }
}

/// Stage 6: the second validation set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidationConfig {
    /// Running conditions of the second set (a maximin Latin hypercube over
    /// the robust-design noise box); 0 leaves the set out.
    pub extra_conditions: usize,
    /// Seed of that hypercube.
    pub extra_seed: u64,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        Self {
            extra_conditions: 16,
            extra_seed: 11,
        }
    }
}

/// Stage 7: one-at-a-time noise sweeps around a base condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepConfig {
    /// Base speed (km/h).
    pub base_speed_kmh: f64,
    /// Base load.
    pub base_load: Load,
    /// Base radius (m).
    pub base_radius_m: f64,
    /// Speeds of the speed sweep (km/h).
    pub speed_kmh: Vec<f64>,
    /// Radii of the radius sweep (m).
    pub radius_m: Vec<f64>,
    /// Loads of the load sweep.
    pub load: Vec<Load>,
}

impl Default for SweepConfig {
    fn default() -> Self {
        Self {
            base_speed_kmh: 260.0,
            base_load: Load::Full,
            base_radius_m: 8000.0,
            speed_kmh: vec![180.0, 200.0, 220.0, 240.0, 260.0, 280.0, 300.0],
            radius_m: vec![6000.0, 6500.0, 7000.0, 7500.0, 8000.0, 8500.0, 9000.0],
            load: vec![Load::No, Load::Half, Load::Full],
        }
    }
}

/// Stage 8: the continuous robust optimum on the surrogate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContinuousConfig {
    /// Whether to search at all.
    pub enabled: bool,
    /// Starting points of the multi-start search.
    pub starts: usize,
    /// Seed of the starting points.
    pub seed: u64,
}

impl Default for ContinuousConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            starts: 8,
            seed: 3,
        }
    }
}

/// A whole study as written in its TOML config.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyConfig {
    /// Name.
    pub study: StudyInfo,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Solver, track, curve and ride-index settings shared by every run.
    pub settings: SimSettings,
    /// The suspension the study starts from (Table 1).
    pub initial: Suspension,
    /// Training design and hold-out set.
    pub training: TrainingConfig,
    /// Crossed robust design.
    pub robust: RobustConfig,
    /// Surrogate options.
    pub surrogate: FitOptions,
    /// Second validation set.
    pub validation: ValidationConfig,
    /// Noise sweeps.
    pub sweeps: SweepConfig,
    /// Continuous optimum.
    pub continuous: ContinuousConfig,
    /// The model that runs the jobs: built-in or external.
    pub simulator: SimulatorConfig,
    /// The Monte Carlo stage.
    pub montecarlo: MonteCarloConfig,
    /// The limits beside W that the design must keep.
    pub constraints: ConstraintsConfig,
}

impl StudyConfig {
    /// The embedded default study, as TOML.
    pub fn default_toml() -> &'static str {
        DEFAULT_TOML
    }

    /// Parses a study config; missing sections and fields take the defaults.
    pub fn from_toml(text: &str) -> Result<Self, StudyError> {
        toml::from_str(text).map_err(|error| StudyError::Parse {
            reason: error.to_string(),
        })
    }

    /// The config as TOML.
    pub fn to_toml(&self) -> Result<String, StudyError> {
        toml::to_string(self).map_err(|error| StudyError::Parse {
            reason: error.to_string(),
        })
    }

    /// The config as read from a file in `folder`: relative paths of the
    /// external model's command are taken from there (see
    /// [`SimulatorConfig::anchored_at`]; `exists` tells which files exist).
    #[must_use]
    pub fn anchored_at(mut self, folder: &Path, exists: impl Fn(&Path) -> bool) -> Self {
        self.simulator = self.simulator.anchored_at(folder, exists);
        self
    }

    /// Validates the whole config and builds the plan. Nothing runs before
    /// this succeeds.
    pub fn check(&self) -> Result<StudyPlan, StudyError> {
        StudyPlan::new(self.clone())
    }
}

/// Which parameter set a validation job simulates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParamSet {
    /// The study's initial suspension (Table 1).
    Initial,
    /// Candidate `k` of the decision.
    Candidate(usize),
}

/// Which noise factor a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepVariable {
    /// Running speed.
    Speed,
    /// Curve radius.
    Radius,
    /// Passenger load.
    Load,
}

impl SweepVariable {
    /// All variables, in report order.
    pub const ALL: [SweepVariable; 3] = [Self::Speed, Self::Radius, Self::Load];
}

impl std::fmt::Display for ParamSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Initial => f.write_str("the initial suspension"),
            Self::Candidate(k) => write!(f, "candidate {}", k + 1),
        }
    }
}

/// A job's stage as the report names it, counting from 1 as its tables do.
impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Training { run } => write!(f, "training run {}", run + 1),
            Self::Holdout { run } => write!(f, "hold-out point {}", run + 1),
            Self::Truth { inner, outer } => write!(
                f,
                "crossed design, inner run {} at outer run {}",
                inner + 1,
                outer + 1
            ),
            Self::Validation { set, condition } => {
                write!(f, "validation of {set} at condition {}", condition + 1)
            }
            Self::Extra { set, condition } => write!(
                f,
                "second validation set, {set} at condition {}",
                condition + 1
            ),
            Self::MonteCarlo { set, sample } => {
                write!(f, "Monte Carlo sample {} of {set}", sample + 1)
            }
            Self::Sweep {
                set,
                variable,
                index,
            } => {
                let name = match variable {
                    SweepVariable::Speed => "speed",
                    SweepVariable::Radius => "radius",
                    SweepVariable::Load => "load",
                };
                write!(f, "{name} sweep, point {} of {set}", index + 1)
            }
        }
    }
}

/// What a job is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "stage")]
pub enum Stage {
    /// Run `run` of the training design.
    Training {
        /// Run index (0-based).
        run: usize,
    },
    /// Point `run` of the hold-out hypercube.
    Holdout {
        /// Point index (0-based).
        run: usize,
    },
    /// Inner run `inner` at outer run `outer` of the crossed design.
    Truth {
        /// Inner run (0-based).
        inner: usize,
        /// Outer run (0-based).
        outer: usize,
    },
    /// A parameter set at outer-design condition `condition`.
    Validation {
        /// Parameter set.
        set: ParamSet,
        /// Outer run (0-based).
        condition: usize,
    },
    /// A parameter set at condition `condition` of the second validation set.
    Extra {
        /// Parameter set.
        set: ParamSet,
        /// Condition index (0-based).
        condition: usize,
    },
    /// A parameter set at sample `sample` of the Monte Carlo stage.
    MonteCarlo {
        /// Parameter set.
        set: ParamSet,
        /// Sample (0-based), the same conditions and track for every set.
        sample: usize,
    },
    /// A parameter set at point `index` of a noise sweep.
    Sweep {
        /// Parameter set.
        set: ParamSet,
        /// Swept variable.
        variable: SweepVariable,
        /// Point of the sweep (0-based).
        index: usize,
    },
}

/// One simulation to run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Unique, deterministic id within the study.
    pub id: u64,
    /// What the job is for.
    pub stage: Stage,
    /// The complete simulation request.
    pub case: SimulationCase,
}

/// A parameter set the analysis proposes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Short name, e.g. "best-run" or "main-effects".
    pub name: String,
    /// The suspension.
    pub suspension: Suspension,
}

/// The robust-design decision: the candidates phase two validates.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Candidates, at most [`MAX_CANDIDATES`].
    pub candidates: Vec<Candidate>,
}

/// Phase two of a study: the candidates' validation jobs, listed, and the
/// Monte Carlo stage, whose jobs are made one at a time on demand (a
/// stage of 100,000 runs would otherwise hold 100,000 cases at once).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhaseTwo {
    /// The candidates' validation runs, in candidate order.
    pub validation: Vec<Job>,
    /// The Monte Carlo stage, after them.
    pub montecarlo: MonteCarloJobs,
}

/// The Monte Carlo stage's jobs: every parameter set at every sample, set
/// by set, ids counting on from `first_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MonteCarloJobs {
    first_id: u64,
    samples: usize,
    sets: Vec<(ParamSet, Suspension)>,
}

impl MonteCarloJobs {
    /// Number of jobs.
    pub fn len(&self) -> usize {
        self.samples * self.sets.len()
    }

    /// Whether the stage is off.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stage's ids.
    pub fn ids(&self) -> std::ops::Range<u64> {
        self.first_id..self.first_id + self.len() as u64
    }

    /// The parameter set and sample of job `id`.
    fn locate(&self, id: u64) -> Option<(&(ParamSet, Suspension), usize)> {
        let index = usize::try_from(id.checked_sub(self.first_id)?).ok()?;
        if index >= self.len() {
            return None;
        }
        Some((self.sets.get(index / self.samples)?, index % self.samples))
    }

    /// What job `id` is for, without making its case.
    pub fn stage(&self, id: u64) -> Option<Stage> {
        let (&(set, _), sample) = self.locate(id)?;
        Some(Stage::MonteCarlo { set, sample })
    }

    /// Job `id` of the stage, made now.
    pub fn job(&self, plan: &StudyPlan, id: u64) -> Option<Job> {
        let (&(set, suspension), sample) = self.locate(id)?;
        Some(Job {
            id,
            stage: Stage::MonteCarlo { set, sample },
            case: plan.montecarlo_case(suspension, sample)?,
        })
    }
}

impl PhaseTwo {
    /// Number of jobs.
    pub fn len(&self) -> usize {
        self.validation.len() + self.montecarlo.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every job's id and stage, in id order, without making a case.
    pub fn stages(&self) -> impl Iterator<Item = (u64, Stage)> + '_ {
        self.validation.iter().map(|job| (job.id, job.stage)).chain(
            self.montecarlo
                .ids()
                .filter_map(|id| self.montecarlo.stage(id).map(|stage| (id, stage))),
        )
    }

    /// Every job, made now, in id order (tests and small studies; the
    /// planner makes the Monte Carlo jobs one at a time).
    pub fn jobs(&self, plan: &StudyPlan) -> Vec<Job> {
        self.validation
            .iter()
            .cloned()
            .chain(
                self.montecarlo
                    .ids()
                    .filter_map(|id| self.montecarlo.job(plan, id)),
            )
            .collect()
    }
}

/// A validated study and the designs it implies.
#[derive(Clone, Debug)]
pub struct StudyPlan {
    /// The validated config.
    pub config: StudyConfig,
    /// The checked `[simulator]` section.
    pub simulator: Simulator,
    training_levels: FactorLevels,
    training: Design,
    holdout: Vec<Vec<f64>>,
    crossed: CrossedDesign,
    extra_conditions: Vec<RunCondition>,
    montecarlo: Vec<MonteCarloSample>,
    constraints: Constraints,
    phase_one: Vec<Job>,
}

fn check_levels(field: &str, levels: &[f64], positive: bool) -> Result<(), StudyError> {
    if levels.is_empty() {
        return Err(invalid(field, "needs at least one level"));
    }
    for &value in levels {
        if !value.is_finite() {
            return Err(invalid(field, format!("level {value} is not finite")));
        }
        if positive && value <= 0.0 {
            return Err(invalid(field, format!("level {value} must be positive")));
        }
    }
    let distinct: BTreeSet<u64> = levels.iter().map(|value| value.to_bits()).collect();
    if distinct.len() != levels.len() {
        return Err(invalid(field, "levels must be distinct"));
    }
    Ok(())
}

fn check_loads(field: &str, loads: &[Load]) -> Result<(), StudyError> {
    if loads.is_empty() {
        return Err(invalid(field, "needs at least one level"));
    }
    let distinct: BTreeSet<&str> = loads.iter().map(|load| load.name()).collect();
    if distinct.len() != loads.len() {
        return Err(invalid(field, "levels must be distinct"));
    }
    Ok(())
}

fn numeric_factor(name: &str, unit: &str, levels: &[f64]) -> Factor {
    Factor {
        name: name.to_owned(),
        unit: unit.to_owned(),
        levels: levels
            .iter()
            .map(|&value| Level { value, label: None })
            .collect(),
    }
}

fn load_factor(levels: &[Load]) -> Factor {
    Factor {
        name: "load".to_owned(),
        unit: "share of capacity".to_owned(),
        levels: levels
            .iter()
            .map(|load| Level {
                value: load.fraction(),
                label: Some(load.name().to_owned()),
            })
            .collect(),
    }
}

fn load_from_share(share: f64) -> Load {
    // Load levels are categorical in the simulator; a continuous share (from
    // a hypercube) maps to the nearest of the three.
    if share < 0.25 {
        Load::No
    } else if share < 0.75 {
        Load::Half
    } else {
        Load::Full
    }
}

fn min_max(levels: &[f64]) -> (f64, f64) {
    levels
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &value| {
            (lo.min(value), hi.max(value))
        })
}

fn load_box(levels: &[Load]) -> (f64, f64) {
    let shares: Vec<f64> = levels.iter().map(|load| load.fraction()).collect();
    min_max(&shares)
}

impl StudyPlan {
    fn new(config: StudyConfig) -> Result<Self, StudyError> {
        let t = &config.training;
        let r = &config.robust;
        t.levels.check("training.levels")?;
        r.levels.check("robust.levels")?;
        if !(r.pool_below_percent.is_finite() && (0.0..100.0).contains(&r.pool_below_percent)) {
            return Err(invalid(
                "robust.pool_below_percent",
                "must be a share in [0, 100)",
            ));
        }
        if config.settings.solver == SolverKind::Freq {
            return Err(invalid(
                "settings.solver",
                "the frequency-domain solver handles straight track only, and every run of a study is in a curve; use \"hybrid\" or \"time\"",
            ));
        }
        if t.holdout_runs == 1 {
            return Err(invalid(
                "training.holdout_runs",
                "a hold-out set needs 0 or at least 2 points",
            ));
        }
        config.surrogate.check().map_err(|error| match error {
            railopt_surrogate::FitError::InvalidParameter {
                field,
                value,
                reason,
            } => StudyError::Surrogate {
                field,
                value,
                reason,
            },
            other => invalid("surrogate", other.to_string()),
        })?;
        check_levels(
            "sweeps.base_speed_kmh",
            &[config.sweeps.base_speed_kmh],
            true,
        )?;
        check_levels("sweeps.base_radius_m", &[config.sweeps.base_radius_m], true)?;
        if !config.sweeps.speed_kmh.is_empty() {
            check_levels("sweeps.speed_kmh", &config.sweeps.speed_kmh, true)?;
        }
        if !config.sweeps.radius_m.is_empty() {
            check_levels("sweeps.radius_m", &config.sweeps.radius_m, true)?;
        }
        if config.continuous.enabled && config.continuous.starts == 0 {
            return Err(invalid(
                "continuous.starts",
                "needs at least one starting point",
            ));
        }

        let simulator = config.simulator.check()?;
        let constraints = config
            .constraints
            .check(matches!(simulator, Simulator::Builtin))?;

        // One full check of a representative case catches bad vehicle or
        // settings values before anything runs; every job reuses them.
        let probe = SimulationCase {
            vehicle: config.vehicle.clone(),
            suspension: config.initial,
            condition: RunCondition {
                speed_kmh: config.sweeps.base_speed_kmh,
                load: config.sweeps.base_load,
                radius_m: Some(config.sweeps.base_radius_m),
            },
            settings: config.settings.clone(),
        };
        probe.check()?;

        let training_levels = match t.span {
            TrainingSpan::Table => t.levels.clone(),
            TrainingSpan::RobustBox => r.levels.spanning(),
        };
        let training = design_on(
            "training.array",
            &t.array,
            training_levels.surrogate_factors(),
        )?;
        let crossed = CrossedDesign::new(
            design_on(
                "robust.inner_array",
                &r.inner_array,
                r.levels.control_factors(),
            )?
            .with_centred_dummies()?,
            design_on(
                "robust.outer_array",
                &r.outer_array,
                r.levels.noise_factors(),
            )?
            .with_centred_dummies()?,
        )?;

        let holdout = if t.holdout_runs == 0 {
            Vec::new()
        } else {
            railopt_doe::lhs::maximin_lhs(
                t.holdout_runs,
                SURROGATE_FACTORS.len(),
                t.holdout_seed,
                64,
            )?
        };
        let extra_conditions = if config.validation.extra_conditions == 0 {
            Vec::new()
        } else {
            let unit = railopt_doe::lhs::maximin_lhs(
                config.validation.extra_conditions,
                3,
                config.validation.extra_seed,
                64,
            )?;
            let bounds = r.levels.bounds();
            let at = |dim: usize, u: f64| bounds[dim].0 + u * (bounds[dim].1 - bounds[dim].0);
            unit.iter()
                .map(|u| RunCondition {
                    speed_kmh: at(4, u[0]),
                    load: load_from_share(at(LOAD_DIM, u[1])),
                    radius_m: Some(at(6, u[2])),
                })
                .collect()
        };

        let montecarlo = config.montecarlo.samples(config.settings.track.seed)?;

        let mut plan = Self {
            config,
            simulator,
            training_levels,
            training,
            holdout,
            crossed,
            extra_conditions,
            montecarlo,
            constraints,
            phase_one: Vec::new(),
        };
        plan.phase_one = plan.build_phase_one();
        Ok(plan)
    }

    /// The simulation of `suspension` at `condition` with the study's
    /// vehicle and settings.
    pub fn case(&self, suspension: Suspension, condition: RunCondition) -> SimulationCase {
        SimulationCase {
            vehicle: self.config.vehicle.clone(),
            suspension,
            condition,
            settings: self.config.settings.clone(),
        }
    }

    /// The suspension and condition of a surrogate point
    /// `[kpz, cpz, ksz, csz, speed, load share, radius]`.
    pub fn point_case(&self, point: &[f64]) -> (Suspension, RunCondition) {
        let get = |k: usize| point.get(k).copied().unwrap_or(f64::NAN);
        (
            Suspension::from_slice(point),
            RunCondition {
                speed_kmh: get(4),
                load: load_from_share(get(LOAD_DIM)),
                radius_m: Some(get(6)),
            },
        )
    }

    /// The surrogate input of a simulation:
    /// `[kpz, cpz, ksz, csz, speed, load share, radius]` (see
    /// [`SURROGATE_FACTORS`]).
    pub fn surrogate_point(&self, case: &SimulationCase) -> Vec<f64> {
        let c = &case.condition;
        let mut point = case.suspension.values().to_vec();
        point.extend([
            c.speed_kmh,
            c.load.fraction(),
            c.radius_m.unwrap_or(f64::INFINITY),
        ]);
        point
    }

    /// The training design.
    pub fn training_design(&self) -> &Design {
        &self.training
    }

    /// The crossed robust design.
    pub fn crossed_design(&self) -> &CrossedDesign {
        &self.crossed
    }

    /// The box the surrogate is trained on, per surrogate dimension: the
    /// extreme levels of the training design.
    pub fn training_box(&self) -> Vec<(f64, f64)> {
        self.training_levels.bounds()
    }

    /// The box of the robust design, per surrogate dimension.
    pub fn robust_box(&self) -> Vec<(f64, f64)> {
        self.config.robust.levels.bounds()
    }

    /// The suspension of inner run `run` of the crossed design.
    pub fn inner_suspension(&self, run: usize) -> Suspension {
        Suspension::from_slice(&self.crossed.inner.values(run))
    }

    /// The suspension at 0-based levels of the four control factors of the
    /// crossed design (which need not be a run of the inner array).
    pub fn suspension_at_levels(&self, levels: &[usize]) -> Result<Suspension, StudyError> {
        self.config
            .robust
            .levels
            .suspension_at(levels)
            .ok_or_else(|| StudyError::Decision {
                reason: format!(
                    "control-factor levels {levels:?} are not levels of the robust design"
                ),
            })
    }

    /// The running conditions of the outer array, in run order (S1..S16 of
    /// the paper's Table 7).
    pub fn outer_conditions(&self) -> Vec<RunCondition> {
        let loads = &self.config.robust.levels.load;
        (0..self.crossed.outer.runs().len())
            .map(|run| {
                let codes = &self.crossed.outer.runs()[run];
                let values = self.crossed.outer.values(run);
                let load = codes
                    .first()
                    .and_then(|&code| loads.get(code))
                    .copied()
                    .unwrap_or(Load::No);
                RunCondition {
                    speed_kmh: values.get(1).copied().unwrap_or(f64::NAN),
                    load,
                    radius_m: Some(values.get(2).copied().unwrap_or(f64::NAN)),
                }
            })
            .collect()
    }

    /// The second validation set.
    pub fn extra_conditions(&self) -> &[RunCondition] {
        &self.extra_conditions
    }

    /// The points of the hold-out set, as surrogate inputs.
    pub fn holdout_points(&self) -> Vec<Vec<f64>> {
        let bounds = self.training_box();
        self.holdout
            .iter()
            .map(|unit| {
                let mut point: Vec<f64> = unit
                    .iter()
                    .zip(&bounds)
                    .map(|(u, (lo, hi))| lo + u * (hi - lo))
                    .collect();
                // The simulator knows three loads; snap the share so the
                // surrogate sees the load that was simulated.
                if let Some(share) = point.get_mut(5) {
                    *share = load_from_share(*share).fraction();
                }
                point
            })
            .collect()
    }

    /// The running conditions of a noise sweep, in sweep order.
    pub fn sweep_conditions(&self, variable: SweepVariable) -> Vec<RunCondition> {
        let s = &self.config.sweeps;
        let base = RunCondition {
            speed_kmh: s.base_speed_kmh,
            load: s.base_load,
            radius_m: Some(s.base_radius_m),
        };
        match variable {
            SweepVariable::Speed => s
                .speed_kmh
                .iter()
                .map(|&speed_kmh| RunCondition { speed_kmh, ..base })
                .collect(),
            SweepVariable::Radius => s
                .radius_m
                .iter()
                .map(|&radius| RunCondition {
                    radius_m: Some(radius),
                    ..base
                })
                .collect(),
            SweepVariable::Load => s
                .load
                .iter()
                .map(|&load| RunCondition { load, ..base })
                .collect(),
        }
    }

    fn build_phase_one(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        let mut push = |stage: Stage, case: SimulationCase| {
            let id = jobs.len() as u64;
            jobs.push(Job { id, stage, case });
        };
        for run in 0..self.training.runs().len() {
            let point = self.training.values(run);
            let (suspension, condition) = self.point_case(&point);
            // The design's load value is the share; take the labelled level.
            let condition = RunCondition {
                load: self.training_load(run).unwrap_or(condition.load),
                ..condition
            };
            push(Stage::Training { run }, self.case(suspension, condition));
        }
        for (run, point) in self.holdout_points().iter().enumerate() {
            let (suspension, condition) = self.point_case(point);
            push(Stage::Holdout { run }, self.case(suspension, condition));
        }
        let outer = self.outer_conditions();
        if self.config.robust.truth_check {
            for inner in 0..self.crossed.inner.runs().len() {
                let suspension = self.inner_suspension(inner);
                for (k, condition) in outer.iter().enumerate() {
                    push(
                        Stage::Truth { inner, outer: k },
                        self.case(suspension, *condition),
                    );
                }
            }
        }
        for job in self.validation_jobs(ParamSet::Initial, self.config.initial) {
            push(job.0, job.1);
        }
        jobs
    }

    fn training_load(&self, run: usize) -> Option<Load> {
        let code = *self.training.runs().get(run)?.get(LOAD_DIM)?;
        self.training_levels.load.get(code).copied()
    }

    fn validation_jobs(
        &self,
        set: ParamSet,
        suspension: Suspension,
    ) -> Vec<(Stage, SimulationCase)> {
        let mut jobs = Vec::new();
        for (condition, run) in self.outer_conditions().into_iter().enumerate() {
            jobs.push((
                Stage::Validation { set, condition },
                self.case(suspension, run),
            ));
        }
        for (condition, run) in self.extra_conditions.iter().enumerate() {
            jobs.push((Stage::Extra { set, condition }, self.case(suspension, *run)));
        }
        for variable in SweepVariable::ALL {
            for (index, run) in self.sweep_conditions(variable).into_iter().enumerate() {
                jobs.push((
                    Stage::Sweep {
                        set,
                        variable,
                        index,
                    },
                    self.case(suspension, run),
                ));
            }
        }
        jobs
    }

    /// Jobs that need nothing but the config: training, hold-out, truth
    /// check and the initial suspension's validation runs.
    pub fn phase_one(&self) -> Vec<Job> {
        self.phase_one.clone()
    }

    /// Jobs that validate the decision's candidates. Ids continue after
    /// phase one's, in candidate order; the Monte Carlo stage follows.
    pub fn phase_two(&self, decision: &Decision) -> Result<PhaseTwo, StudyError> {
        if decision.candidates.is_empty() || decision.candidates.len() > MAX_CANDIDATES {
            return Err(StudyError::Decision {
                reason: format!(
                    "needs 1 to {MAX_CANDIDATES} candidates, got {}",
                    decision.candidates.len()
                ),
            });
        }
        let mut validation = Vec::new();
        let mut id = self.phase_one.len() as u64;
        for (k, candidate) in decision.candidates.iter().enumerate() {
            let s = candidate.suspension;
            for value in s.values() {
                if !(value.is_finite() && value > 0.0) {
                    return Err(StudyError::Decision {
                        reason: format!(
                            "candidate `{}` has a non-positive or non-finite parameter",
                            candidate.name
                        ),
                    });
                }
            }
            for (stage, case) in self.validation_jobs(ParamSet::Candidate(k), s) {
                validation.push(Job { id, stage, case });
                id += 1;
            }
        }
        // The Monte Carlo stage comes last and holds every set, the initial
        // suspension too: all sets then run while the same workers are busy,
        // and the stage's progress is one stretch.
        let sets = std::iter::once((ParamSet::Initial, self.config.initial))
            .chain(
                decision
                    .candidates
                    .iter()
                    .enumerate()
                    .map(|(k, candidate)| (ParamSet::Candidate(k), candidate.suspension)),
            )
            .collect();
        Ok(PhaseTwo {
            validation,
            montecarlo: MonteCarloJobs {
                first_id: id,
                samples: self.montecarlo.len(),
                sets,
            },
        })
    }

    /// The Monte Carlo stage's samples (empty when it is off).
    pub fn montecarlo_samples(&self) -> &[MonteCarloSample] {
        &self.montecarlo
    }

    /// `suspension` at Monte Carlo sample `sample`, on the sample's track.
    fn montecarlo_case(&self, suspension: Suspension, sample: usize) -> Option<SimulationCase> {
        let drawn = self.montecarlo.get(sample)?;
        let mut case = self.case(suspension, drawn.condition);
        case.settings.track.seed = drawn.track_seed;
        Some(case)
    }

    /// Number of phase-two jobs per candidate.
    pub fn jobs_per_candidate(&self) -> usize {
        self.validation_jobs(ParamSet::Initial, self.config.initial)
            .len()
    }

    /// Candidates a decision names unless some coincide: the best inner
    /// run, the main-effects optimum, and the continuous optimum when
    /// `[continuous]` is enabled. Phase two's size depends on nothing else,
    /// so progress can show the study's total from the start.
    pub fn planned_candidates(&self) -> usize {
        2 + usize::from(self.config.continuous.enabled)
    }

    /// Phase two's jobs if the decision names [`Self::planned_candidates`].
    pub fn planned_phase_two_jobs(&self) -> usize {
        self.phase_two_jobs(self.planned_candidates())
    }

    /// Phase two's jobs for a decision of `candidates` candidates: their
    /// validation runs, and the Monte Carlo stage for them and the initial
    /// suspension.
    pub fn phase_two_jobs(&self, candidates: usize) -> usize {
        candidates * self.jobs_per_candidate() + (candidates + 1) * self.montecarlo.len()
    }

    /// Ids of the training jobs, in design order.
    pub fn fit_job_ids(&self) -> Vec<u64> {
        self.ids_where(|stage| matches!(stage, Stage::Training { .. }))
    }

    /// Ids of the hold-out jobs, in hypercube order.
    pub fn holdout_job_ids(&self) -> Vec<u64> {
        self.ids_where(|stage| matches!(stage, Stage::Holdout { .. }))
    }

    fn ids_where(&self, keep: impl Fn(&Stage) -> bool) -> Vec<u64> {
        self.phase_one
            .iter()
            .filter(|job| keep(&job.stage))
            .map(|job| job.id)
            .collect()
    }

    /// The phase-one job with this id.
    pub fn job(&self, id: u64) -> Option<&Job> {
        usize::try_from(id)
            .ok()
            .and_then(|index| self.phase_one.get(index))
    }

    /// The fitter's task: training and hold-out jobs with their surrogate
    /// inputs, the training box, the factor names and the options.
    pub fn fit_task(&self) -> FitTask {
        let points = |ids: Vec<u64>| -> Vec<(u64, Vec<f64>)> {
            ids.into_iter()
                .filter_map(|id| {
                    self.job(id)
                        .map(|job| (id, self.surrogate_point(&job.case)))
                })
                .collect()
        };
        FitTask {
            fit: points(self.fit_job_ids()),
            holdout: points(self.holdout_job_ids()),
            bounds: self.training_box(),
            names: SURROGATE_FACTORS
                .iter()
                .map(|name| (*name).to_owned())
                .collect(),
            outputs: self.constraints.outputs(),
            options: self.config.surrogate.clone(),
        }
    }

    /// The checked limits beside W.
    pub fn constraints(&self) -> &Constraints {
        &self.constraints
    }
}

/// The value of an array field that asks for the smallest fitting array.
pub const AUTO_ARRAY: &str = "auto";

/// The design of `factors` on the array `array` names, the config's
/// `field`: a catalogue array by name, or with [`AUTO_ARRAY`] the smallest
/// strength-2 array of the catalogue with enough columns at the factors'
/// level counts (a factor with fewer levels than its column takes a dummy
/// level). When none fits, the error names the factors, their level counts
/// and the largest arrays there are.
fn design_on(field: &str, array: &str, factors: Vec<Factor>) -> Result<Design, StudyError> {
    if array != AUTO_ARRAY {
        return Ok(Design::new(factors, Some(array))?);
    }
    let described: Vec<String> = factors
        .iter()
        .map(|f| format!("{} ({} levels)", f.name, f.levels.len()))
        .collect();
    Design::new(factors, None).map_err(|error| match error {
        DoeError::NoFittingArray { reason, .. } => {
            let mut largest = railopt_doe::catalogue::list();
            largest.sort_by_key(|entry| std::cmp::Reverse(entry.runs));
            let largest: Vec<String> = largest.into_iter().take(4).map(|e| e.name).collect();
            StudyError::InvalidField {
                field: field.to_owned(),
                reason: format!(
                    "\"auto\" finds no catalogue array for {}: {reason}; the largest arrays are {}",
                    described.join(", "),
                    largest.join(", ")
                ),
            }
        }
        other => other.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_plan() -> StudyPlan {
        StudyConfig::from_toml(StudyConfig::default_toml())
            .and_then(|config| config.check())
            .expect("the embedded default study is valid")
    }

    #[test]
    fn embedded_toml_is_the_rust_default() {
        let parsed = StudyConfig::from_toml(StudyConfig::default_toml()).unwrap();
        assert_eq!(parsed, StudyConfig::default());
        let round_trip = StudyConfig::from_toml(&parsed.to_toml().unwrap()).unwrap();
        assert_eq!(round_trip, parsed);
    }

    #[test]
    fn empty_config_takes_every_default() {
        assert_eq!(StudyConfig::from_toml("").unwrap(), StudyConfig::default());
    }

    #[test]
    fn default_plan_has_the_expected_stages() {
        let plan = default_plan();
        let jobs = plan.phase_one();
        let count = |keep: fn(&Stage) -> bool| jobs.iter().filter(|job| keep(&job.stage)).count();
        assert_eq!(count(|s| matches!(s, Stage::Training { .. })), 27);
        assert_eq!(count(|s| matches!(s, Stage::Holdout { .. })), 20);
        assert_eq!(count(|s| matches!(s, Stage::Truth { .. })), 16 * 16);
        assert_eq!(count(|s| matches!(s, Stage::Validation { .. })), 16);
        assert_eq!(count(|s| matches!(s, Stage::Extra { .. })), 16);
        assert_eq!(count(|s| matches!(s, Stage::Sweep { .. })), 7 + 7 + 3);
        for (k, job) in jobs.iter().enumerate() {
            assert_eq!(job.id, k as u64, "ids are the job's position");
            assert_eq!(plan.job(job.id), Some(job));
        }
    }

    #[test]
    fn the_default_study_plans_every_job_before_the_decision() {
        let plan = default_plan();
        assert_eq!(plan.phase_one().len(), 352);
        assert_eq!(plan.planned_candidates(), 3);
        // 3 candidates × 49 validation runs, and 4 sets × 250 Monte Carlo runs.
        assert_eq!(plan.montecarlo_samples().len(), 250);
        assert_eq!(plan.jobs_per_candidate(), 49);
        assert_eq!(
            plan.phase_one().len() + plan.planned_phase_two_jobs(),
            352 + 3 * 49 + 4 * 250
        );
        let mut config = StudyConfig::default();
        config.continuous.enabled = false;
        config.montecarlo.enabled = false;
        let plan = config.check().unwrap();
        assert_eq!(plan.planned_candidates(), 2);
        assert_eq!(plan.planned_phase_two_jobs(), 2 * plan.jobs_per_candidate());
    }

    #[test]
    fn every_set_runs_the_same_monte_carlo_samples_each_on_its_own_track() {
        let plan = default_plan();
        let candidates: Vec<Candidate> = (0..2)
            .map(|k| Candidate {
                name: format!("c{k}"),
                suspension: plan.inner_suspension(k),
            })
            .collect();
        let two = plan
            .phase_two(&Decision { candidates })
            .expect("a valid decision");
        assert_eq!(two.len(), plan.phase_two_jobs(2));
        let jobs = two.jobs(&plan);
        assert_eq!(jobs.len(), two.len());
        let samples = plan.montecarlo_samples();
        let mut seen = std::collections::BTreeMap::new();
        for job in &jobs {
            if let Stage::MonteCarlo { set, sample } = job.stage {
                let drawn = samples[sample];
                assert_eq!(job.case.condition, drawn.condition);
                assert_eq!(job.case.settings.track.seed, drawn.track_seed);
                let suspension = match set {
                    ParamSet::Initial => plan.config.initial,
                    ParamSet::Candidate(k) => plan.inner_suspension(k),
                };
                assert_eq!(job.case.suspension, suspension);
                *seen.entry(set).or_insert(0) += 1;
            }
        }
        assert_eq!(seen.len(), 3, "the initial suspension and both candidates");
        assert!(seen.values().all(|&n| n == samples.len()));
    }

    #[test]
    fn phase_two_ids_continue_after_phase_one() {
        let plan = default_plan();
        let decision = Decision {
            candidates: vec![
                Candidate {
                    name: "a".into(),
                    suspension: plan.inner_suspension(0),
                },
                Candidate {
                    name: "b".into(),
                    suspension: plan.inner_suspension(1),
                },
            ],
        };
        let two = plan.phase_two(&decision).unwrap();
        assert_eq!(two.len(), plan.phase_two_jobs(2));
        let first = plan.phase_one().len() as u64;
        let jobs = two.jobs(&plan);
        for (k, job) in jobs.iter().enumerate() {
            assert_eq!(job.id, first + k as u64);
        }
        // Stages read without making cases are those of the made jobs.
        let stages: Vec<(u64, Stage)> = jobs.iter().map(|job| (job.id, job.stage)).collect();
        assert_eq!(two.stages().collect::<Vec<_>>(), stages);
        let beyond = two.montecarlo.ids().end;
        assert_eq!(two.montecarlo.job(&plan, beyond), None);
        assert_eq!(two.montecarlo.stage(first), None, "a validation job's id");
        assert_eq!(plan.phase_two(&decision).unwrap(), two, "deterministic");
        assert_eq!(plan.phase_two(&decision).unwrap().jobs(&plan), jobs);
        assert!(plan.phase_two(&Decision::default()).is_err());
    }

    #[test]
    fn training_runs_are_the_papers_table_3() {
        let tables: serde_json::Value =
            serde_json::from_str(include_str!("../../analysis/tests/data/paper-tables.json"))
                .unwrap();
        let levels = &tables["table2_training_levels"]["levels"];
        let rows = tables["table3_L27_samples"]["rows"].as_array().unwrap();
        let plan = default_plan();
        let jobs = plan.phase_one();
        for (run, row) in rows.iter().enumerate() {
            let code = |k: usize| row[k].as_u64().unwrap() as usize - 1;
            let value = |k: usize| levels[k][code(k)].as_f64().unwrap();
            let case = &jobs[run].case;
            assert_eq!(case.suspension.kpz_kn_per_m, value(0), "run T{}", run + 1);
            assert_eq!(case.suspension.cpz_kns_per_m, value(1), "run T{}", run + 1);
            assert_eq!(case.suspension.ksz_kn_per_m, value(2), "run T{}", run + 1);
            assert_eq!(case.suspension.csz_kns_per_m, value(3), "run T{}", run + 1);
            assert_eq!(case.condition.speed_kmh, value(4), "run T{}", run + 1);
            let load = levels[5][code(5)].as_str().unwrap();
            assert_eq!(case.condition.load.name(), load, "run T{}", run + 1);
            assert_eq!(
                case.condition.radius_m,
                Some(1000.0 * value(6)),
                "run T{}",
                run + 1
            );
        }
    }

    #[test]
    fn outer_conditions_balance_load_against_radius() {
        // The paper's printed outer array does not; ours must.
        let plan = default_plan();
        let outer = plan.outer_conditions();
        assert_eq!(outer.len(), 16);
        let mut pairs = std::collections::BTreeMap::new();
        for c in &outer {
            *pairs
                .entry((c.load.name(), c.radius_m.unwrap().to_bits()))
                .or_insert(0) += 1;
        }
        // Load has a dummy level: the repeated level pairs twice as often
        // with each radius as the others.
        let counts: BTreeSet<i32> = pairs.values().copied().collect();
        assert_eq!(pairs.len(), 3 * 4);
        assert!(counts.len() <= 2, "{pairs:?}");
        for radius in [6000.0f64, 7000.0, 8000.0, 9000.0] {
            let per_radius: i32 = pairs
                .iter()
                .filter(|((_, r), _)| *r == radius.to_bits())
                .map(|(_, n)| n)
                .sum();
            assert_eq!(per_radius, 4);
        }
    }

    #[test]
    fn default_training_box_is_narrower_than_the_robust_box() {
        let plan = default_plan();
        let training = plan.training_box();
        let robust = plan.robust_box();
        assert_eq!(training[0], (800.0, 1200.0));
        assert_eq!(robust[0], (700.0, 1300.0));
        assert!(training[4].0 > robust[4].0, "speed 200 > 180");
    }

    #[test]
    fn robust_box_span_covers_the_robust_design() {
        let mut config = StudyConfig::default();
        config.training.span = TrainingSpan::RobustBox;
        let plan = config.check().unwrap();
        assert_eq!(plan.training_box(), plan.robust_box());
    }

    #[test]
    fn holdout_points_lie_in_the_training_box() {
        let plan = default_plan();
        let bounds = plan.training_box();
        for point in plan.holdout_points() {
            for (value, (lo, hi)) in point.iter().zip(&bounds) {
                assert!(lo <= value && value <= hi, "{value} outside {lo}..{hi}");
            }
        }
    }

    #[test]
    fn bad_fields_are_named() {
        type Edit = fn(&mut StudyConfig);
        let cases: [(Edit, &str); 9] = [
            (
                |c| c.training.levels.kpz_kn_per_m[1] = -1.0,
                "training.levels.kpz_kn_per_m",
            ),
            (
                |c| c.robust.levels.speed_kmh.clear(),
                "robust.levels.speed_kmh",
            ),
            (
                |c| c.robust.levels.radius_m[1] = 6000.0,
                "robust.levels.radius_m",
            ),
            (
                |c| c.robust.levels.load = vec![Load::No, Load::No],
                "robust.levels.load",
            ),
            (|c| c.settings.solver = SolverKind::Freq, "settings.solver"),
            (
                |c| c.robust.pool_below_percent = 120.0,
                "robust.pool_below_percent",
            ),
            (
                |c| c.surrogate.shape = railopt_surrogate::Shape::Fixed(-1.0),
                "surrogate.shape",
            ),
            (|c| c.surrogate.grid_points = 1, "surrogate.grid_points"),
            (|c| c.continuous.starts = 0, "continuous.starts"),
        ];
        for (edit, field) in cases {
            let mut config = StudyConfig::default();
            edit(&mut config);
            let error = config.check().unwrap_err();
            assert!(
                error.to_string().contains(field),
                "the edit of {field} gave `{error}`, which does not name it"
            );
        }
    }

    #[test]
    fn an_unknown_surrogate_kernel_is_a_parse_error_naming_it() {
        let error = StudyConfig::from_toml("[surrogate]\nkernel = \"spline9\"").unwrap_err();
        assert!(matches!(error, StudyError::Parse { .. }));
        assert!(error.to_string().contains("spline9"), "{error}");
    }

    #[test]
    fn bad_vehicle_is_rejected_before_anything_runs() {
        let error = StudyConfig::from_toml("[vehicle]\ncar_body_mass_t = 0.0")
            .and_then(|c| c.check())
            .unwrap_err();
        assert!(error.to_string().contains("car_body_mass_t"), "{error}");
    }

    #[test]
    fn unknown_fields_and_bad_syntax_are_parse_errors() {
        assert!(matches!(
            StudyConfig::from_toml("[training]\nkpzz = 3"),
            Err(StudyError::Parse { .. })
        ));
        assert!(matches!(
            StudyConfig::from_toml("[training"),
            Err(StudyError::Parse { .. })
        ));
    }
}
