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

use std::path::Path;

use std::collections::BTreeMap;

use railopt_simulator::parameters::Parameter;
use railopt_simulator::protocol::JobProtocol;
use railopt_simulator::{
    Load, RunCondition, SimSettings, SimulationCase, Simulator, SimulatorConfig, SolverKind,
    Suspension, VehicleParams,
};
use railopt_surrogate::{FitOptions, FitTask};
use serde::{Deserialize, Serialize};

use crate::constraints::{Constraints, ConstraintsConfig};
use crate::factors::{
    FactorName, FactorSpace, FactorValue, FactorValues, FactorsConfig, Levels, PAPER_CONTROL,
    PAPER_OUTER_COLUMNS, StudyFactor, check_levels,
};
use crate::goal::Goal;
use crate::montecarlo::{MonteCarloConfig, MonteCarloSample};
use crate::objective::{Objective, ObjectiveConfig};
use railopt_doe::DoeError;
use railopt_doe::design::{CrossedDesign, Design, Factor, Level};

/// The embedded default study (Tables 1, 2 and 4 of the paper).
const DEFAULT_TOML: &str = include_str!("../default-study.toml");

/// Most candidates a decision may name (best run, main-effects optimum,
/// continuous optimum, and one spare).
pub const MAX_CANDIDATES: usize = 4;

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

/// Levels of every factor by name: the training design and the robust
/// design each have one. Every check, design, box and point of a study is
/// derived from these lists and the study's [`FactorSpace`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FactorLevels(pub BTreeMap<String, Levels>);

impl FactorLevels {
    fn from_pairs(pairs: [(&str, Levels); 7]) -> Self {
        Self(
            pairs
                .into_iter()
                .map(|(name, levels)| (name.to_owned(), levels))
                .collect(),
        )
    }

    /// The levels of factor `name`.
    pub fn get(&self, name: &str) -> Option<&Levels> {
        self.0.get(name)
    }

    /// Checks that every factor of `space` has a valid list; `section` is
    /// the config path (`training.levels`). A list for a name that is no
    /// factor is refused, unless the section is the paper's (`paper`),
    /// which a config that names its own factors need not clear.
    fn check(&self, section: &str, space: &FactorSpace, paper: bool) -> Result<(), StudyError> {
        for factor in space.all() {
            let field = format!("{section}.{}", factor.name);
            let levels = self
                .get(&factor.name)
                .ok_or_else(|| invalid(&field, "a factor of the study needs levels"))?;
            levels.check(&field, factor)?;
        }
        if !paper && let Some(extra) = self.0.keys().find(|name| space.position(name).is_none()) {
            return Err(invalid(
                &format!("{section}.{extra}"),
                format!(
                    "`{extra}` is not a factor of the study; its factors are {}",
                    names_of(space.all())
                ),
            ));
        }
        Ok(())
    }

    /// The design-of-experiments factor of `factor` (its short name, unit
    /// and levels; loads labelled by name).
    fn design_factor(&self, factor: &StudyFactor) -> Factor {
        let levels = match self.get(&factor.name) {
            Some(Levels::Loads(loads)) => loads
                .iter()
                .map(|load| Level {
                    value: load.fraction(),
                    label: Some(load.name().to_owned()),
                })
                .collect(),
            Some(Levels::Numbers(values)) => values
                .iter()
                .map(|&value| Level { value, label: None })
                .collect(),
            None => Vec::new(),
        };
        Factor {
            name: factor.short.to_string(),
            unit: factor.unit.to_owned(),
            levels,
        }
    }

    /// The design factors of `factors`, in order: a design's columns.
    pub fn design_factors(&self, factors: &[StudyFactor]) -> Vec<Factor> {
        factors.iter().map(|f| self.design_factor(f)).collect()
    }

    /// `(lowest, highest)` level of each of `factors` (a load as its share).
    pub fn bounds(&self, factors: &[StudyFactor]) -> Vec<(f64, f64)> {
        factors
            .iter()
            .map(|f| {
                self.get(&f.name)
                    .map_or((f64::NAN, f64::NAN), Levels::bounds)
            })
            .collect()
    }

    /// Three levels per numeric factor (lowest, middle, highest) spanning
    /// these, and the same loads: a training design that covers this box.
    fn spanning(&self) -> Self {
        Self(
            self.0
                .iter()
                .map(|(name, levels)| {
                    let spanned = match levels {
                        Levels::Numbers(_) => {
                            let (lo, hi) = levels.bounds();
                            Levels::Numbers(vec![lo, 0.5 * (lo + hi), hi])
                        }
                        Levels::Loads(loads) => Levels::Loads(loads.clone()),
                    };
                    (name.clone(), spanned)
                })
                .collect(),
        )
    }

    /// The middle of factor `factor`'s levels: the middle of its range, or
    /// for a load the middle of its listed levels.
    fn middle(&self, factor: &StudyFactor) -> f64 {
        match self.get(&factor.name) {
            Some(Levels::Loads(loads)) => loads
                .get(loads.len() / 2)
                .map_or(f64::NAN, |load| load.fraction()),
            Some(levels) => {
                let (lo, hi) = levels.bounds();
                0.5 * (lo + hi)
            }
            None => f64::NAN,
        }
    }
}

/// The names of `factors`, comma-separated, for messages.
pub(crate) fn names_of(factors: &[StudyFactor]) -> String {
    factors
        .iter()
        .map(|f| f.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn numbers(values: &[f64]) -> Levels {
    Levels::Numbers(values.to_vec())
}

fn loads(values: &[Load]) -> Levels {
    Levels::Loads(values.to_vec())
}

/// `[condition]`: the built-in model's running condition where it is not a
/// factor of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConditionConfig {
    /// Running speed (km/h).
    pub speed_kmh: f64,
    /// Passenger load.
    pub load: Load,
    /// Curve radius (m); left out, straight track.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
}

impl Default for ConditionConfig {
    fn default() -> Self {
        Self {
            speed_kmh: 260.0,
            load: Load::Full,
            radius_m: None,
        }
    }
}

/// What kind of design trains the surrogate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrainingDesign {
    /// An orthogonal array of the factors' levels (the paper's L27).
    #[default]
    Array,
    /// A maximin Latin hypercube of `runs` points over the training box:
    /// for many factors, where an array of their levels grows large.
    Lhs,
}

fn is_default<T: Default + PartialEq>(value: &T) -> bool {
    *value == T::default()
}

/// The seed of a training hypercube unless the config gives one.
const TRAINING_LHS_SEED: u64 = 13;

fn training_lhs_seed() -> u64 {
    TRAINING_LHS_SEED
}

fn is_training_lhs_seed(seed: &u64) -> bool {
    *seed == TRAINING_LHS_SEED
}

/// Stage 1: the simulations the surrogate is fitted to, and its hold-out set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// An orthogonal array (`array`) or a Latin hypercube of `runs` points.
    #[serde(skip_serializing_if = "is_default")]
    pub design: TrainingDesign,
    /// Points of a hypercube design.
    #[serde(skip_serializing_if = "is_default")]
    pub runs: usize,
    /// Seed of a hypercube design.
    #[serde(
        default = "training_lhs_seed",
        skip_serializing_if = "is_training_lhs_seed"
    )]
    pub seed: u64,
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
            design: TrainingDesign::Array,
            runs: 0,
            seed: TRAINING_LHS_SEED,
            array: "L27".to_owned(),
            span: TrainingSpan::Table,
            holdout_runs: 20,
            holdout_seed: 7,
            levels: FactorLevels::from_pairs([
                ("kpz_kn_per_m", numbers(&[800.0, 1000.0, 1200.0])),
                ("cpz_kns_per_m", numbers(&[20.0, 25.0, 30.0])),
                ("ksz_kn_per_m", numbers(&[123.2, 154.0, 184.8])),
                ("csz_kns_per_m", numbers(&[32.0, 40.0, 48.0])),
                ("speed_kmh", numbers(&[200.0, 250.0, 300.0])),
                ("load", loads(&[Load::No, Load::Half, Load::Full])),
                ("radius_m", numbers(&[6000.0, 7000.0, 8000.0])),
            ]),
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
    /// Which noise factor fills which column of the outer array, in column
    /// order. Left out: the noise factors in the order of `[factors]`,
    /// except for the paper's three, which take its Table 4's order (load,
    /// speed, radius).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outer_columns: Option<Vec<String>>,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            inner_array: "L16(4^5)".to_owned(),
            outer_array: "L16(4^5)".to_owned(),
            goal: Goal::Smaller,
            pool_below_percent: 5.0,
            truth_check: true,
            levels: FactorLevels::from_pairs([
                ("kpz_kn_per_m", numbers(&[700.0, 900.0, 1100.0, 1300.0])),
                ("cpz_kns_per_m", numbers(&[17.5, 22.5, 27.5, 32.5])),
                ("ksz_kn_per_m", numbers(&[107.8, 138.6, 169.4, 200.2])),
                ("csz_kns_per_m", numbers(&[28.0, 34.0, 46.0, 52.0])),
                ("speed_kmh", numbers(&[180.0, 220.0, 260.0, 300.0])),
                ("load", loads(&[Load::No, Load::Half, Load::Full])),
                ("radius_m", numbers(&[6000.0, 7000.0, 8000.0, 9000.0])),
            ]),
            outer_columns: None,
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
///
/// Two forms: the paper's fields (`base_speed_kmh`, `speed_kmh`, …), for a
/// study whose noise factors are the paper's three, and the general one,
/// `base` (a value per noise factor; left out, the middle of its robust
/// levels) and `levels` (the values of each noise factor to sweep, run in
/// the order of `[factors]`). A study of other noise factors that writes
/// neither sweeps every noise factor over seven values across its robust
/// levels (a load over its levels) around the middle of them.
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
    /// The general form's base condition, by noise factor.
    #[serde(skip_serializing_if = "FactorValues::is_empty")]
    pub base: FactorValues,
    /// The general form's sweeps, by noise factor.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub levels: BTreeMap<String, Levels>,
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
            base: FactorValues::default(),
            levels: BTreeMap::new(),
        }
    }
}

impl SweepConfig {
    /// Whether the paper's fields are as they come by default.
    fn paper_fields_untouched(&self) -> bool {
        let default = Self::default();
        Self {
            base: FactorValues::default(),
            levels: BTreeMap::new(),
            ..self.clone()
        } == default
    }
}

/// One checked noise sweep: the factor it varies (its position among the
/// noise factors) and the values, in sweep order.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseSweep {
    /// The swept factor's short name.
    pub variable: FactorName,
    /// Its position among the noise factors.
    pub noise_index: usize,
    /// The values, as coordinates.
    pub values: Vec<f64>,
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

/// `[initial]`: the design the study starts from, by name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct InitialDesign(pub BTreeMap<String, f64>);

impl Default for InitialDesign {
    fn default() -> Self {
        let paper = Suspension::default();
        Self(
            PAPER_CONTROL
                .into_iter()
                .zip(paper.values())
                .map(|(name, value)| (name.to_owned(), value))
                .collect(),
        )
    }
}

/// A whole study as written in its TOML config.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyConfig {
    /// Name.
    pub study: StudyInfo,
    /// The control and noise factors, by name.
    pub factors: FactorsConfig,
    /// The response optimised and its goal.
    pub objective: ObjectiveConfig,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Solver, track, curve and ride-index settings shared by every run.
    pub settings: SimSettings,
    /// The design the study starts from, by control factor (Table 1). On
    /// the built-in model it may also set suspension parameters that are
    /// not factors; a control factor it leaves out starts from the
    /// vehicle's value.
    pub initial: InitialDesign,
    /// The built-in model's running condition where it is not a factor.
    pub condition: ConditionConfig,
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
            } => write!(f, "{variable} sweep, point {} of {set}", index + 1),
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
        /// The swept noise factor's short name.
        variable: FactorName,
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
    /// Every factor's value, control factors first (see [`FactorSpace`]):
    /// the surrogate's input.
    pub point: Vec<f64>,
    /// The complete simulation request: the study's base case with the
    /// factors written in.
    pub case: SimulationCase,
}

/// A parameter set the analysis proposes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Short name, e.g. "best-run" or "main-effects".
    pub name: String,
    /// The control factors' values, in study order.
    pub control: Vec<f64>,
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
    sets: Vec<(ParamSet, Vec<f64>)>,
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
    fn locate(&self, id: u64) -> Option<(&(ParamSet, Vec<f64>), usize)> {
        let index = usize::try_from(id.checked_sub(self.first_id)?).ok()?;
        if index >= self.len() {
            return None;
        }
        Some((self.sets.get(index / self.samples)?, index % self.samples))
    }

    /// What job `id` is for, without making its case.
    pub fn stage(&self, id: u64) -> Option<Stage> {
        let ((set, _), sample) = self.locate(id)?;
        Some(Stage::MonteCarlo { set: *set, sample })
    }

    /// Job `id` of the stage, made now.
    pub fn job(&self, plan: &StudyPlan, id: u64) -> Option<Job> {
        let ((set, control), sample) = self.locate(id)?;
        let (point, case) = plan.montecarlo_case(control, sample)?;
        Some(Job {
            id,
            stage: Stage::MonteCarlo { set: *set, sample },
            point,
            case,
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
    space: FactorSpace,
    parameters: Vec<Option<Parameter>>,
    base: SimulationCase,
    initial: Vec<f64>,
    training_levels: FactorLevels,
    training: Option<Design>,
    training_points: Vec<Vec<f64>>,
    holdout: Vec<Vec<f64>>,
    crossed: CrossedDesign,
    outer_columns: Vec<usize>,
    extra_conditions: Vec<Vec<f64>>,
    sweep_base: Vec<f64>,
    sweeps: Vec<NoiseSweep>,
    montecarlo: Vec<MonteCarloSample>,
    constraints: Constraints,
    objective: Objective,
    phase_one: Vec<Job>,
}

fn check_positive(field: &str, value: f64) -> Result<(), StudyError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(invalid(field, format!("{value} must be positive")));
    }
    Ok(())
}

/// `point` with every load coordinate taken to the nearest load the
/// simulator knows, so the surrogate sees the load that was simulated.
fn snap_loads(factors: &[StudyFactor], point: &mut [f64]) {
    for (factor, value) in factors.iter().zip(point.iter_mut()) {
        if factor.is_load() {
            *value = Load::nearest(*value).fraction();
        }
    }
}

/// Unit-cube coordinates mapped onto `bounds`.
fn in_box(unit: &[f64], bounds: &[(f64, f64)]) -> Vec<f64> {
    unit.iter()
        .zip(bounds)
        .map(|(u, (lo, hi))| lo + u * (hi - lo))
        .collect()
}

impl StudyPlan {
    fn new(config: StudyConfig) -> Result<Self, StudyError> {
        let t = &config.training;
        let r = &config.robust;
        let mut simulator = config.simulator.check()?;
        let space = FactorSpace::check(&config.factors, |name| {
            let known = railopt_simulator::parameters::parameter(name).map(|_| ());
            match &simulator {
                Simulator::Builtin => known.map_err(|error| error.to_string()),
                // Version 2 states every factor by name: any name goes.
                Simulator::External(spec) if spec.protocol == JobProtocol::V2 => Ok(()),
                Simulator::External(_) => known.map_err(|error| {
                    format!(
                        "the job protocol railopt-job/1 carries the built-in model's inputs only (set [simulator] protocol = \"railopt-job/2\" for a model of its own factors), and {error}"
                    )
                }),
            }
        })?;
        // A factor of an external model's own is written into no case: its
        // value travels with the job alone.
        let parameters: Vec<Option<Parameter>> = space
            .all()
            .iter()
            .map(|f| railopt_simulator::parameters::find(&f.name))
            .collect();
        if let Simulator::External(spec) = &mut simulator {
            spec.factors = space.all().iter().map(|f| f.name.clone()).collect();
        }
        t.levels.check(
            "training.levels",
            &space,
            t.levels == TrainingConfig::default().levels,
        )?;
        r.levels.check(
            "robust.levels",
            &space,
            r.levels == RobustConfig::default().levels,
        )?;
        if !(r.pool_below_percent.is_finite() && (0.0..100.0).contains(&r.pool_below_percent)) {
            return Err(invalid(
                "robust.pool_below_percent",
                "must be a share in [0, 100)",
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
        if config.continuous.enabled && config.continuous.starts == 0 {
            return Err(invalid(
                "continuous.starts",
                "needs at least one starting point",
            ));
        }
        let builtin = matches!(simulator, Simulator::Builtin);
        let constraints = config.constraints.check(builtin)?;
        let objective = config.objective.check(
            r.goal,
            builtin.then_some(&railopt_simulator::protocol::BUILTIN_OUTPUTS[..]),
        )?;

        let base = base_case(&config)?;
        let initial = initial_design(&config, builtin, &space, &parameters, &base)?;
        let in_curve = space.position("radius_m").is_some() || config.condition.radius_m.is_some();
        if config.settings.solver == SolverKind::Freq && in_curve {
            return Err(invalid(
                "settings.solver",
                "the frequency-domain solver handles straight track only, and this study runs in curves; use \"hybrid\" or \"time\"",
            ));
        }
        let (sweep_base, sweeps) = resolve_sweeps(&config, &space)?;

        let training_levels = match t.span {
            TrainingSpan::Table => t.levels.clone(),
            TrainingSpan::RobustBox => r.levels.spanning(),
        };
        let (training, training_points) = match t.design {
            TrainingDesign::Array => {
                let design = design_on(
                    "training.array",
                    &t.array,
                    training_levels.design_factors(space.all()),
                )?;
                let points = (0..design.runs().len())
                    .map(|run| design.values(run))
                    .collect();
                (Some(design), points)
            }
            TrainingDesign::Lhs => {
                // An RBF with its linear tail needs more points than
                // factors; two more leave something to fit.
                if t.runs < space.len() + 2 {
                    return Err(invalid(
                        "training.runs",
                        format!(
                            "a hypercube of {} points for {} factors; it needs at least {}",
                            t.runs,
                            space.len(),
                            space.len() + 2
                        ),
                    ));
                }
                let bounds = training_levels.bounds(space.all());
                let points = railopt_doe::lhs::maximin_lhs(t.runs, space.len(), t.seed, 64)?
                    .iter()
                    .map(|unit| {
                        let mut point = in_box(unit, &bounds);
                        snap_loads(space.all(), &mut point);
                        point
                    })
                    .collect();
                (None, points)
            }
        };
        let outer_columns = outer_columns(r, &space)?;
        let outer_factors: Vec<StudyFactor> = outer_columns
            .iter()
            .map(|&k| space.noise()[k].clone())
            .collect();
        let crossed = CrossedDesign::new(
            design_on(
                "robust.inner_array",
                &r.inner_array,
                r.levels.design_factors(space.control()),
            )?
            .with_centred_dummies()?,
            design_on(
                "robust.outer_array",
                &r.outer_array,
                r.levels.design_factors(&outer_factors),
            )?
            .with_centred_dummies()?,
        )?;

        let holdout = if t.holdout_runs == 0 {
            Vec::new()
        } else {
            railopt_doe::lhs::maximin_lhs(t.holdout_runs, space.len(), t.holdout_seed, 64)?
        };
        let extra_conditions = if config.validation.extra_conditions == 0 {
            Vec::new()
        } else {
            let unit = railopt_doe::lhs::maximin_lhs(
                config.validation.extra_conditions,
                space.noise().len(),
                config.validation.extra_seed,
                64,
            )?;
            let bounds = r.levels.bounds(space.noise());
            unit.iter()
                .map(|u| {
                    let mut noise = in_box(u, &bounds);
                    snap_loads(space.noise(), &mut noise);
                    noise
                })
                .collect()
        };

        let montecarlo =
            config
                .montecarlo
                .samples(config.settings.track.seed, &space, &r.levels)?;

        let mut plan = Self {
            config,
            simulator,
            space,
            parameters,
            base,
            initial,
            training_levels,
            training,
            training_points,
            holdout,
            crossed,
            outer_columns,
            extra_conditions,
            sweep_base,
            sweeps,
            montecarlo,
            constraints,
            objective,
            phase_one: Vec::new(),
        };
        plan.check_every_level()?;
        plan.phase_one = plan.build_phase_one()?;
        Ok(plan)
    }

    /// One full check of the initial design at the sweeps' base condition,
    /// and of every level of every factor written into it, catches a bad
    /// vehicle, setting or level before anything runs.
    fn check_every_level(&self) -> Result<(), StudyError> {
        let probe = self.point(&self.initial, &self.sweep_base);
        self.case_at(&probe)?.check()?;
        for (section, levels) in [
            ("training.levels", &self.training_levels),
            ("robust.levels", &self.config.robust.levels),
        ] {
            for (k, factor) in self.space.all().iter().enumerate() {
                for value in levels
                    .get(&factor.name)
                    .map(Levels::numbers)
                    .unwrap_or_default()
                {
                    let mut point = probe.clone();
                    point[k] = value;
                    let field = format!("{section}.{}", factor.name);
                    self.case_at(&point)
                        .and_then(|case| case.check().map_err(StudyError::from))
                        .map_err(|error| invalid(&field, format!("level {value}: {error}")))?;
                }
            }
        }
        Ok(())
    }

    /// The study's factors.
    pub fn factors(&self) -> &FactorSpace {
        &self.space
    }

    /// The simulation at `point` (every factor's value, control factors
    /// first): the base case with each factor written in.
    pub fn case_at(&self, point: &[f64]) -> Result<SimulationCase, StudyError> {
        if point.len() != self.parameters.len() {
            return Err(StudyError::Decision {
                reason: format!(
                    "a point of this study has {} values, not {}",
                    self.parameters.len(),
                    point.len()
                ),
            });
        }
        let mut case = self.base.clone();
        for (parameter, &value) in self.parameters.iter().zip(point) {
            if let Some(parameter) = parameter {
                parameter.set(&mut case, value)?;
            }
        }
        Ok(case)
    }

    /// The case of `control` values at the sweeps' base condition: where a
    /// candidate is checked and the report's modes and histories look.
    pub fn case_at_base(&self, control: &[f64]) -> Result<SimulationCase, StudyError> {
        self.case_at(&self.point(control, &self.sweep_base))
    }

    /// The point of `control` values at `noise` values.
    pub fn point(&self, control: &[f64], noise: &[f64]) -> Vec<f64> {
        [control, noise].concat()
    }

    /// The initial design's control values.
    pub fn initial_control(&self) -> &[f64] {
        &self.initial
    }

    /// Control values by name, the form results write.
    pub fn control_values(&self, control: &[f64]) -> FactorValues {
        FactorSpace::named(self.space.control(), control)
    }

    /// Noise values by name, the form results write.
    pub fn noise_values(&self, noise: &[f64]) -> FactorValues {
        FactorSpace::named(self.space.noise(), noise)
    }

    /// Every factor's value by name: a journal line's `factors`.
    pub fn point_values(&self, point: &[f64]) -> FactorValues {
        FactorSpace::named(self.space.all(), point)
    }

    /// The training design's orthogonal array; `None` for a hypercube.
    pub fn training_design(&self) -> Option<&Design> {
        self.training.as_ref()
    }

    /// The training design as a report names it.
    pub fn training_design_name(&self) -> String {
        self.training.as_ref().map_or_else(
            || "maximin Latin hypercube".to_owned(),
            |design| design.array_name().to_owned(),
        )
    }

    /// The training points, in run order.
    pub fn training_points(&self) -> &[Vec<f64>] {
        &self.training_points
    }

    /// The crossed robust design.
    pub fn crossed_design(&self) -> &CrossedDesign {
        &self.crossed
    }

    /// The box the surrogate is trained on, per factor: the extreme levels
    /// of the training design.
    pub fn training_box(&self) -> Vec<(f64, f64)> {
        self.training_levels.bounds(self.space.all())
    }

    /// The box of the robust design, per factor.
    pub fn robust_box(&self) -> Vec<(f64, f64)> {
        self.config.robust.levels.bounds(self.space.all())
    }

    /// The control values of inner run `run` of the crossed design.
    pub fn inner_control(&self, run: usize) -> Vec<f64> {
        self.crossed.inner.values(run)
    }

    /// The control values at 0-based levels of the control factors of the
    /// crossed design (which need not be a run of the inner array).
    pub fn control_at_levels(&self, levels: &[usize]) -> Result<Vec<f64>, StudyError> {
        let refuse = || StudyError::Decision {
            reason: format!("control-factor levels {levels:?} are not levels of the robust design"),
        };
        if levels.len() != self.space.control().len() {
            return Err(refuse());
        }
        self.space
            .control()
            .iter()
            .zip(levels)
            .map(|(factor, &level)| {
                self.config
                    .robust
                    .levels
                    .get(&factor.name)
                    .and_then(|list| list.numbers().get(level).copied())
                    .ok_or_else(refuse)
            })
            .collect()
    }

    /// The noise values of the outer array's runs, in run order (S1..S16
    /// of the paper's Table 7), in the order of the noise factors.
    pub fn outer_conditions(&self) -> Vec<Vec<f64>> {
        let width = self.space.noise().len();
        (0..self.crossed.outer.runs().len())
            .map(|run| {
                let columns = self.crossed.outer.values(run);
                let mut noise = vec![f64::NAN; width];
                for (&k, value) in self.outer_columns.iter().zip(columns) {
                    noise[k] = value;
                }
                noise
            })
            .collect()
    }

    /// The second validation set's noise values.
    pub fn extra_conditions(&self) -> &[Vec<f64>] {
        &self.extra_conditions
    }

    /// The points of the hold-out set, as surrogate inputs.
    pub fn holdout_points(&self) -> Vec<Vec<f64>> {
        let bounds = self.training_box();
        self.holdout
            .iter()
            .map(|unit| {
                let mut point = in_box(unit, &bounds);
                snap_loads(self.space.all(), &mut point);
                point
            })
            .collect()
    }

    /// The noise sweeps, in run order.
    pub fn sweeps(&self) -> &[NoiseSweep] {
        &self.sweeps
    }

    /// The sweeps' base condition.
    pub fn sweep_base(&self) -> &[f64] {
        &self.sweep_base
    }

    /// The noise values of sweep `sweep`, in sweep order.
    pub fn sweep_conditions(&self, sweep: &NoiseSweep) -> Vec<Vec<f64>> {
        sweep
            .values
            .iter()
            .map(|&value| {
                let mut noise = self.sweep_base.clone();
                noise[sweep.noise_index] = value;
                noise
            })
            .collect()
    }

    fn make_job(&self, id: u64, stage: Stage, point: Vec<f64>) -> Result<Job, StudyError> {
        let case = self.case_at(&point)?;
        Ok(Job {
            id,
            stage,
            point,
            case,
        })
    }

    fn build_phase_one(&self) -> Result<Vec<Job>, StudyError> {
        let mut points = Vec::new();
        for (run, point) in self.training_points.iter().enumerate() {
            points.push((Stage::Training { run }, point.clone()));
        }
        for (run, point) in self.holdout_points().into_iter().enumerate() {
            points.push((Stage::Holdout { run }, point));
        }
        let outer = self.outer_conditions();
        if self.config.robust.truth_check {
            for inner in 0..self.crossed.inner.runs().len() {
                let control = self.inner_control(inner);
                for (k, noise) in outer.iter().enumerate() {
                    points.push((
                        Stage::Truth { inner, outer: k },
                        self.point(&control, noise),
                    ));
                }
            }
        }
        points.extend(self.validation_points(ParamSet::Initial, &self.initial));
        points
            .into_iter()
            .enumerate()
            .map(|(id, (stage, point))| self.make_job(id as u64, stage, point))
            .collect()
    }

    fn validation_points(&self, set: ParamSet, control: &[f64]) -> Vec<(Stage, Vec<f64>)> {
        let mut points = Vec::new();
        for (condition, noise) in self.outer_conditions().iter().enumerate() {
            points.push((
                Stage::Validation { set, condition },
                self.point(control, noise),
            ));
        }
        for (condition, noise) in self.extra_conditions.iter().enumerate() {
            points.push((Stage::Extra { set, condition }, self.point(control, noise)));
        }
        for sweep in &self.sweeps {
            for (index, noise) in self.sweep_conditions(sweep).iter().enumerate() {
                points.push((
                    Stage::Sweep {
                        set,
                        variable: sweep.variable,
                        index,
                    },
                    self.point(control, noise),
                ));
            }
        }
        points
    }

    /// Jobs that need nothing but the config: training, hold-out, truth
    /// check and the initial design's validation runs.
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
            let control = &candidate.control;
            let refuse = |reason: String| StudyError::Decision {
                reason: format!("candidate `{}`: {reason}", candidate.name),
            };
            if control.len() != self.space.control().len() {
                return Err(refuse(format!(
                    "{} control values for {} control factors",
                    control.len(),
                    self.space.control().len()
                )));
            }
            self.case_at_base(control)
                .and_then(|case| case.check().map_err(StudyError::from))
                .map_err(|error| refuse(error.to_string()))?;
            for (stage, point) in self.validation_points(ParamSet::Candidate(k), control) {
                validation.push(self.make_job(id, stage, point)?);
                id += 1;
            }
        }
        // The Monte Carlo stage comes last and holds every set, the initial
        // design too: all sets then run while the same workers are busy,
        // and the stage's progress is one stretch.
        let sets = std::iter::once((ParamSet::Initial, self.initial.clone()))
            .chain(
                decision
                    .candidates
                    .iter()
                    .enumerate()
                    .map(|(k, candidate)| (ParamSet::Candidate(k), candidate.control.clone())),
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

    /// `control` at Monte Carlo sample `sample`, on the sample's track.
    fn montecarlo_case(
        &self,
        control: &[f64],
        sample: usize,
    ) -> Option<(Vec<f64>, SimulationCase)> {
        let drawn = self.montecarlo.get(sample)?;
        let point = self.point(control, &drawn.noise);
        let mut case = self.case_at(&point).ok()?;
        case.settings.track.seed = drawn.track_seed;
        Some((point, case))
    }

    /// Number of phase-two jobs per candidate.
    pub fn jobs_per_candidate(&self) -> usize {
        self.outer_conditions().len()
            + self.extra_conditions.len()
            + self.sweeps.iter().map(|s| s.values.len()).sum::<usize>()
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
    /// design.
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
                .filter_map(|id| self.job(id).map(|job| (id, job.point.clone())))
                .collect()
        };
        FitTask {
            fit: points(self.fit_job_ids()),
            holdout: points(self.holdout_job_ids()),
            bounds: self.training_box(),
            names: self.space.short_names(),
            response: self.objective.output.clone(),
            outputs: self.constraints.outputs(),
            options: self.config.surrogate.clone(),
        }
    }

    /// The checked limits beside W.
    pub fn constraints(&self) -> &Constraints {
        &self.constraints
    }

    /// The checked objective: the response optimised and its goal.
    pub fn objective(&self) -> &Objective {
        &self.objective
    }

    /// Every output a result must report: the objective's and the limits'.
    pub fn required_outputs(&self) -> Vec<String> {
        let mut outputs = vec![self.objective.output.clone()];
        for output in self.constraints.outputs() {
            if !outputs.contains(&output) {
                outputs.push(output);
            }
        }
        outputs
    }
}

/// The built-in model's case the factors are written into: the vehicle,
/// the suspension of `[initial]`, the condition of `[condition]` and the
/// settings.
fn base_case(config: &StudyConfig) -> Result<SimulationCase, StudyError> {
    let c = &config.condition;
    check_positive("condition.speed_kmh", c.speed_kmh)?;
    if let Some(radius) = c.radius_m {
        check_positive("condition.radius_m", radius)?;
    }
    let mut case = SimulationCase {
        vehicle: config.vehicle.clone(),
        suspension: Suspension::default(),
        condition: RunCondition {
            speed_kmh: c.speed_kmh,
            load: c.load,
            radius_m: c.radius_m,
        },
        settings: config.settings.clone(),
    };
    for (name, &value) in &config.initial.0 {
        if PAPER_CONTROL.contains(&name.as_str()) {
            railopt_simulator::parameters::parameter(name)?.set(&mut case, value)?;
        }
    }
    Ok(case)
}

/// The initial design's control values: `[initial]`'s, and on the built-in
/// model the base case's value of a control factor it leaves out.
fn initial_design(
    config: &StudyConfig,
    builtin: bool,
    space: &FactorSpace,
    parameters: &[Option<Parameter>],
    base: &SimulationCase,
) -> Result<Vec<f64>, StudyError> {
    for name in config.initial.0.keys() {
        let known = space.control().iter().any(|f| &f.name == name)
            || (builtin && PAPER_CONTROL.contains(&name.as_str()));
        if !known {
            return Err(invalid(
                &format!("initial.{name}"),
                format!(
                    "`{name}` is not a control factor of the study; they are {}",
                    names_of(space.control())
                ),
            ));
        }
    }
    space
        .control()
        .iter()
        .zip(parameters)
        .map(|(factor, parameter)| {
            let field = format!("initial.{}", factor.name);
            match config.initial.0.get(&factor.name) {
                Some(&value) if value.is_finite() => Ok(value),
                Some(&value) => Err(invalid(&field, format!("{value} is not finite"))),
                None if builtin => parameter
                    .map(|parameter| parameter.get(base))
                    .ok_or_else(|| invalid(&field, "every control factor needs its initial value")),
                None => Err(invalid(
                    &field,
                    "every control factor needs its initial value",
                )),
            }
        })
        .collect()
}

/// The outer array's columns as positions among the noise factors.
fn outer_columns(robust: &RobustConfig, space: &FactorSpace) -> Result<Vec<usize>, StudyError> {
    let field = "robust.outer_columns";
    let names: Vec<String> = match &robust.outer_columns {
        Some(names) => names.clone(),
        None if space.has_paper_noise() => PAPER_OUTER_COLUMNS.map(str::to_owned).to_vec(),
        None => space.noise().iter().map(|f| f.name.clone()).collect(),
    };
    let mut columns = Vec::new();
    for name in &names {
        let k = space
            .noise()
            .iter()
            .position(|f| &f.name == name)
            .ok_or_else(|| {
                invalid(
                    field,
                    format!(
                        "`{name}` is not a noise factor; they are {}",
                        names_of(space.noise())
                    ),
                )
            })?;
        if columns.contains(&k) {
            return Err(invalid(field, format!("`{name}` is listed twice")));
        }
        columns.push(k);
    }
    if columns.len() != space.noise().len() {
        return Err(invalid(field, "must list every noise factor once"));
    }
    Ok(columns)
}

/// The sweeps' base condition and the sweeps (see [`SweepConfig`]).
fn resolve_sweeps(
    config: &StudyConfig,
    space: &FactorSpace,
) -> Result<(Vec<f64>, Vec<NoiseSweep>), StudyError> {
    let s = &config.sweeps;
    let robust = &config.robust.levels;
    let noise = space.noise();
    let general = !s.base.0.is_empty() || !s.levels.is_empty();
    let noise_index = |name: &str| noise.iter().position(|f| f.name == name);
    if general || !space.has_paper_noise() {
        if !s.paper_fields_untouched() {
            return Err(invalid(
                "sweeps",
                if general {
                    "write either the paper's fields (base_speed_kmh, speed_kmh, …) or base and levels, not both"
                } else {
                    "the fields base_speed_kmh, speed_kmh, radius_m and load sweep the paper's noise factors; this study's are swept by sweeps.base and sweeps.levels"
                },
            ));
        }
        let mut base: Vec<f64> = noise.iter().map(|f| robust.middle(f)).collect();
        for (name, value) in &s.base.0 {
            let k = noise_index(name).ok_or_else(|| {
                invalid(
                    &format!("sweeps.base.{name}"),
                    format!("not a noise factor; they are {}", names_of(noise)),
                )
            })?;
            if noise[k].is_load() != matches!(value, FactorValue::Load(_)) {
                return Err(invalid(
                    &format!("sweeps.base.{name}"),
                    "a load is \"no\", \"half\" or \"full\", any other factor a number",
                ));
            }
            base[k] = value.number();
        }
        if let Some(name) = s.levels.keys().find(|name| noise_index(name).is_none()) {
            return Err(invalid(
                &format!("sweeps.levels.{name}"),
                format!("not a noise factor; they are {}", names_of(noise)),
            ));
        }
        let mut sweeps = Vec::new();
        for (k, factor) in noise.iter().enumerate() {
            let values = if general {
                match s.levels.get(&factor.name) {
                    Some(levels) => {
                        levels.check(&format!("sweeps.levels.{}", factor.name), factor)?;
                        levels.numbers()
                    }
                    None => continue,
                }
            } else {
                match robust.get(&factor.name) {
                    Some(Levels::Loads(loads)) => loads.iter().map(|l| l.fraction()).collect(),
                    Some(levels) => {
                        let (lo, hi) = levels.bounds();
                        (0..7)
                            .map(|i| lo + (hi - lo) * f64::from(i) / 6.0)
                            .collect()
                    }
                    None => continue,
                }
            };
            sweeps.push(NoiseSweep {
                variable: factor.short,
                noise_index: k,
                values,
            });
        }
        return Ok((base, sweeps));
    }
    // The paper's form, in its order: speed, radius, load.
    check_positive("sweeps.base_speed_kmh", s.base_speed_kmh)?;
    check_positive("sweeps.base_radius_m", s.base_radius_m)?;
    if !s.speed_kmh.is_empty() {
        check_levels("sweeps.speed_kmh", &s.speed_kmh, true)?;
    }
    if !s.radius_m.is_empty() {
        check_levels("sweeps.radius_m", &s.radius_m, true)?;
    }
    let mut base = vec![f64::NAN; noise.len()];
    let mut sweeps = Vec::new();
    let lists: [(&str, f64, Vec<f64>); 3] = [
        ("speed_kmh", s.base_speed_kmh, s.speed_kmh.clone()),
        ("radius_m", s.base_radius_m, s.radius_m.clone()),
        (
            "load",
            s.base_load.fraction(),
            s.load.iter().map(|l| l.fraction()).collect(),
        ),
    ];
    for (name, base_value, values) in lists {
        let k = noise_index(name)
            .ok_or_else(|| invalid("sweeps", format!("no noise factor `{name}`")))?;
        base[k] = base_value;
        if !values.is_empty() {
            sweeps.push(NoiseSweep {
                variable: noise[k].short,
                noise_index: k,
                values,
            });
        }
    }
    Ok((base, sweeps))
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
        // Name the field: a level list that does not fit the array is the
        // config's mistake, not the catalogue's.
        return Design::new(factors, Some(array))
            .map_err(|error| invalid(field, format!("\"{array}\": {error}")));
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
                control: plan.inner_control(k),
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
                let drawn = &samples[sample];
                assert_eq!(job.point[4..], drawn.noise[..]);
                assert_eq!(job.case.condition.speed_kmh, drawn.noise[0]);
                assert_eq!(job.case.condition.load.fraction(), drawn.noise[1]);
                assert_eq!(job.case.condition.radius_m, Some(drawn.noise[2]));
                assert_eq!(job.case.settings.track.seed, drawn.track_seed);
                let control = match set {
                    ParamSet::Initial => plan.initial_control().to_vec(),
                    ParamSet::Candidate(k) => plan.inner_control(k),
                };
                assert_eq!(job.case.suspension.values()[..], control[..]);
                assert_eq!(job.point[..4], control[..]);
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
                    control: plan.inner_control(0),
                },
                Candidate {
                    name: "b".into(),
                    control: plan.inner_control(1),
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
        for noise in &outer {
            let (load, radius) = (noise[1], noise[2]);
            *pairs.entry((load.to_bits(), radius.to_bits())).or_insert(0) += 1;
        }
        // Load has a dummy level: the repeated level pairs twice as often
        // with each radius as the others.
        let counts: std::collections::BTreeSet<i32> = pairs.values().copied().collect();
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
        fn set(levels: &mut FactorLevels, name: &str, to: Levels) {
            levels.0.insert(name.to_owned(), to);
        }
        let cases: [(Edit, &str); 9] = [
            (
                |c| {
                    set(
                        &mut c.training.levels,
                        "kpz_kn_per_m",
                        numbers(&[800.0, -1.0, 1200.0]),
                    )
                },
                "training.levels.kpz_kn_per_m",
            ),
            (
                |c| set(&mut c.robust.levels, "speed_kmh", numbers(&[])),
                "robust.levels.speed_kmh",
            ),
            (
                |c| set(&mut c.robust.levels, "radius_m", numbers(&[6000.0, 6000.0])),
                "robust.levels.radius_m",
            ),
            (
                |c| set(&mut c.robust.levels, "load", loads(&[Load::No, Load::No])),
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
