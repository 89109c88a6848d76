//! Taguchi analysis of a crossed (inner × outer) design.
//!
//! Per inner run: mean, standard deviation and S/N of its responses over the
//! outer array (see [`crate::sn`]). Response tables (Minitab's "Response Table
//! for Signal to Noise Ratios" and "for Means"): per factor the level averages
//! ȳₗ = (1/nₗ) Σ_{runs at level l} y, Delta = max − min, Rank by Delta. With a
//! dummy level (an m-level factor in an n-level column, n > m, one level
//! repeated) the counts nₗ are unequal and the factor has m − 1 DOF.
//!
//! The best run is the run of largest S/N (larger S/N is better for every
//! goal) — what the study picked (T9). The main-effects optimum takes, per
//! factor, the level of largest S/N average; it need not be a run of the array.
//! Both get the additive-model prediction
//! η̂ = η̄ + Σ_f (η̄_{f,l_f} − η̄), and likewise for the mean, using all factors
//! (pooled or not), to be confirmed by simulation.

use crate::AnalysisError;
use crate::anova::{Anova, anova, anova_pooling};
use crate::sn::{Goal, mean_std, sn_ratio};
use serde::{Deserialize, Serialize};

/// An orthogonal array as the analysis sees it: plain 0-based level codes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InnerArray {
    /// One name per factor.
    pub factor_names: Vec<String>,
    /// Number of (real) levels per factor.
    pub levels: Vec<usize>,
    /// codes[run][factor], 0-based, each < levels[factor].
    pub codes: Vec<Vec<usize>>,
    /// Per factor, the level that was repeated to fill a larger column (dummy
    /// level), if any. Informational: the counts follow from `codes`.
    pub dummy: Vec<Option<usize>>,
}

impl InnerArray {
    /// An array from 0-based codes, taking each factor's level count as its
    /// largest code + 1 and no dummy levels.
    ///
    /// # Errors
    /// As [`Self::check`].
    pub fn from_codes(
        factor_names: Vec<String>,
        codes: Vec<Vec<usize>>,
    ) -> Result<Self, AnalysisError> {
        let k = factor_names.len();
        let mut levels = vec![0; k];
        for row in &codes {
            for (f, &c) in row.iter().enumerate().take(k) {
                levels[f] = levels[f].max(c + 1);
            }
        }
        let array = Self {
            factor_names,
            levels,
            codes,
            dummy: vec![None; k],
        };
        array.check()?;
        Ok(array)
    }

    /// Number of runs.
    #[must_use]
    pub fn runs(&self) -> usize {
        self.codes.len()
    }

    /// Checks shapes, codes, and that every level occurs.
    ///
    /// # Errors
    /// [`AnalysisError`] describing the first problem.
    pub fn check(&self) -> Result<(), AnalysisError> {
        let k = self.factor_names.len();
        if k == 0 {
            return Err(AnalysisError::Empty {
                what: "factor list",
            });
        }
        if self.codes.len() < 2 {
            return Err(AnalysisError::Degenerate {
                what: "array",
                reason: "needs at least two runs",
            });
        }
        for (what, len) in [("levels", self.levels.len()), ("dummy", self.dummy.len())] {
            if len != k {
                return Err(AnalysisError::LengthMismatch {
                    what,
                    expected: k,
                    got: len,
                });
            }
        }
        for (f, &m) in self.levels.iter().enumerate() {
            if m < 2 {
                return Err(AnalysisError::InvalidParameter {
                    field: "levels",
                    value: format!("{m} (factor {f})"),
                    reason: "a factor needs at least two levels",
                });
            }
            if let Some(d) = self.dummy[f]
                && d >= m
            {
                return Err(AnalysisError::InvalidParameter {
                    field: "dummy",
                    value: format!("{d} (factor {f})"),
                    reason: "the repeated level must be one of the factor's levels",
                });
            }
        }
        let mut seen: Vec<Vec<bool>> = self.levels.iter().map(|&m| vec![false; m]).collect();
        for (run, row) in self.codes.iter().enumerate() {
            if row.len() != k {
                return Err(AnalysisError::LengthMismatch {
                    what: "codes of a run",
                    expected: k,
                    got: row.len(),
                });
            }
            for (factor, &code) in row.iter().enumerate() {
                if code >= self.levels[factor] {
                    return Err(AnalysisError::InvalidCode {
                        run,
                        factor,
                        code,
                        levels: self.levels[factor],
                    });
                }
                seen[factor][code] = true;
            }
        }
        for (factor, s) in seen.iter().enumerate() {
            if let Some(level) = s.iter().position(|&x| !x) {
                return Err(AnalysisError::MissingLevel { factor, level });
            }
        }
        Ok(())
    }
}

/// Summary of one inner run over the outer array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Mean response.
    pub mean: f64,
    /// Sample standard deviation.
    pub std_dev: f64,
    /// S/N ratio in dB.
    pub sn: f64,
}

/// One factor's line of a response table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FactorEffect {
    /// Factor name.
    pub name: String,
    /// Average of the per-run values at each level.
    pub level_means: Vec<f64>,
    /// Number of runs at each level (unequal with a dummy level).
    pub level_counts: Vec<usize>,
    /// max − min of the level means.
    pub delta: f64,
    /// 1 for the largest Delta; ties keep array order.
    pub rank: usize,
}

/// A response table (for S/N or for means).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseTable {
    /// Average over all runs.
    pub grand_mean: f64,
    /// One entry per factor, in array order.
    pub factors: Vec<FactorEffect>,
}

/// A level combination with its additive-model prediction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    /// 0-based level per factor.
    pub levels: Vec<usize>,
    /// η̄ + Σ(η̄_{f,l} − η̄).
    pub predicted_sn: f64,
    /// ȳ + Σ(ȳ_{f,l} − ȳ).
    pub predicted_mean: f64,
    /// The (0-based) run of the array with exactly these levels, if any.
    pub is_array_run: Option<usize>,
}

/// The full analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaguchiAnalysis {
    /// The goal the S/N ratios were computed for.
    pub goal: Goal,
    /// Per inner run.
    pub runs: Vec<RunSummary>,
    /// Response table of S/N ratios.
    pub sn_table: ResponseTable,
    /// Response table of means.
    pub mean_table: ResponseTable,
    /// ANOVA of the S/N ratios.
    pub anova: Anova,
    /// 0-based index of the run with the largest S/N.
    pub best_run: usize,
    /// The additive-model prediction at the best run's levels.
    pub best_run_prediction: Optimum,
    /// Per factor, the level of largest S/N average.
    pub main_effects_optimum: Optimum,
}

/// Response table of one value per run.
///
/// # Errors
/// An invalid array, a length mismatch, or non-finite values.
pub fn response_table(array: &InnerArray, y: &[f64]) -> Result<ResponseTable, AnalysisError> {
    array.check()?;
    if y.len() != array.runs() {
        return Err(AnalysisError::LengthMismatch {
            what: "values (one per run)",
            expected: array.runs(),
            got: y.len(),
        });
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite {
            what: "value",
            index,
        });
    }
    let grand_mean = y.iter().sum::<f64>() / y.len() as f64;
    let mut factors: Vec<FactorEffect> = array
        .factor_names
        .iter()
        .enumerate()
        .map(|(f, name)| {
            let m = array.levels[f];
            let mut sums = vec![0.0; m];
            let mut counts = vec![0usize; m];
            for (row, v) in array.codes.iter().zip(y) {
                sums[row[f]] += v;
                counts[row[f]] += 1;
            }
            // check() guarantees every count > 0.
            let level_means: Vec<f64> = sums
                .iter()
                .zip(&counts)
                .map(|(s, &c)| s / c as f64)
                .collect();
            let max = level_means
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let min = level_means.iter().copied().fold(f64::INFINITY, f64::min);
            FactorEffect {
                name: name.clone(),
                level_means,
                level_counts: counts,
                delta: max - min,
                rank: 0,
            }
        })
        .collect();
    let mut order: Vec<usize> = (0..factors.len()).collect();
    order.sort_by(|&a, &b| {
        factors[b]
            .delta
            .total_cmp(&factors[a].delta)
            .then(a.cmp(&b))
    });
    for (rank, &f) in order.iter().enumerate() {
        factors[f].rank = rank + 1;
    }
    Ok(ResponseTable {
        grand_mean,
        factors,
    })
}

/// Additive-model prediction at `levels` from the two response tables.
///
/// # Errors
/// [`AnalysisError::LengthMismatch`] or [`AnalysisError::InvalidCode`] for bad levels.
pub fn predict_at(
    array: &InnerArray,
    sn_table: &ResponseTable,
    mean_table: &ResponseTable,
    levels: &[usize],
) -> Result<Optimum, AnalysisError> {
    if levels.len() != sn_table.factors.len() || levels.len() != mean_table.factors.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "levels (one per factor)",
            expected: sn_table.factors.len(),
            got: levels.len(),
        });
    }
    let additive = |table: &ResponseTable| -> Result<f64, AnalysisError> {
        let mut value = table.grand_mean;
        for (factor, (effect, &l)) in table.factors.iter().zip(levels).enumerate() {
            let m = effect
                .level_means
                .get(l)
                .ok_or(AnalysisError::InvalidCode {
                    run: 0,
                    factor,
                    code: l,
                    levels: effect.level_means.len(),
                })?;
            value += m - table.grand_mean;
        }
        Ok(value)
    };
    Ok(Optimum {
        levels: levels.to_vec(),
        predicted_sn: additive(sn_table)?,
        predicted_mean: additive(mean_table)?,
        is_array_run: array.codes.iter().position(|row| row == levels),
    })
}

/// Taguchi analysis of a crossed design: `responses[run]` holds the responses
/// of inner run `run` over the outer array (the same outer runs for every inner
/// run). ANOVA on S/N pools factors below `pool_below_percent` (0: none).
///
/// # Errors
/// An invalid array, ragged or non-finite responses, undefined S/N ratios.
pub fn analyze(
    inner: &InnerArray,
    responses: &[Vec<f64>],
    goal: Goal,
    pool_below_percent: f64,
) -> Result<TaguchiAnalysis, AnalysisError> {
    inner.check()?;
    if responses.len() != inner.runs() {
        return Err(AnalysisError::LengthMismatch {
            what: "responses (one row per inner run)",
            expected: inner.runs(),
            got: responses.len(),
        });
    }
    let outer = responses.first().map_or(0, Vec::len);
    let mut runs = Vec::with_capacity(responses.len());
    for (index, y) in responses.iter().enumerate() {
        if y.len() != outer {
            return Err(AnalysisError::LengthMismatch {
                what: "responses of an inner run (one per outer run)",
                expected: outer,
                got: y.len(),
            });
        }
        if y.iter().any(|v| !v.is_finite()) {
            return Err(AnalysisError::NonFinite {
                what: "response of inner run",
                index,
            });
        }
        let (mean, std_dev) = mean_std(y)?;
        runs.push(RunSummary {
            mean,
            std_dev,
            sn: sn_ratio(goal, y)?,
        });
    }
    let sn: Vec<f64> = runs.iter().map(|r| r.sn).collect();
    let means: Vec<f64> = runs.iter().map(|r| r.mean).collect();
    let sn_table = response_table(inner, &sn)?;
    let mean_table = response_table(inner, &means)?;
    let anova = anova(inner, &sn, pool_below_percent)?;
    let best_run = sn
        .iter()
        .enumerate()
        .fold(0, |best, (i, &v)| if v > sn[best] { i } else { best });
    let best_levels = inner.codes[best_run].clone();
    let optimum_levels: Vec<usize> = sn_table
        .factors
        .iter()
        .map(|e| {
            e.level_means.iter().enumerate().fold(
                0,
                |best, (l, &v)| if v > e.level_means[best] { l } else { best },
            )
        })
        .collect();
    let best_run_prediction = predict_at(inner, &sn_table, &mean_table, &best_levels)?;
    let main_effects_optimum = predict_at(inner, &sn_table, &mean_table, &optimum_levels)?;
    Ok(TaguchiAnalysis {
        goal,
        runs,
        sn_table,
        mean_table,
        anova,
        best_run,
        best_run_prediction,
        main_effects_optimum,
    })
}

/// The noise factor that a linear vertical model cannot act on: the curve
/// radius. The transition's cant gradient is the cant rate over the design
/// speed whatever the radius, and the circular curve is a static offset, so
/// what the radius seems to explain is residual scatter.
pub const POOLED_NOISE_FACTORS: [&str; 1] = ["radius"];

/// ANOVA of one response per outer run (e.g. the mean over inner runs at each
/// running condition) over the outer array's factors: which running condition
/// drives the response. No pooling by share; the factors of
/// [`POOLED_NOISE_FACTORS`] are pooled into the error.
///
/// # Errors
/// As [`anova`].
pub fn noise_anova(
    outer: &InnerArray,
    responses_per_outer_run: &[f64],
) -> Result<Anova, AnalysisError> {
    anova_pooling(outer, responses_per_outer_run, 0.0, &POOLED_NOISE_FACTORS)
}
