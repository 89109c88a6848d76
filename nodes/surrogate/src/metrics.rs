//! Honest error measures of a surrogate.
//!
//! R² on training points says nothing about an interpolant (it is 1 by
//! construction), so the model reports leave-one-out figures and, when given
//! points not used for fitting, hold-out figures:
//! RMSE = √(Σe²/n), Q² (or hold-out R²) = 1 − Σe²/Σ(y − ȳ)², max |e|.
//! When all y are equal, Σ(y − ȳ)² = 0: the measure is then 1 if every error is
//! zero and 0 otherwise (no better than the mean), so it stays finite and
//! serialisable.

use serde::{Deserialize, Serialize};

/// Quality of a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitMetrics {
    /// Root mean square of Rippa's leave-one-out residuals.
    pub loo_rmse: f64,
    /// Q² = 1 − Σeₖ²/Σ(yₖ − ȳ)² of the leave-one-out residuals.
    pub loo_q2: f64,
    /// Largest absolute leave-one-out residual.
    pub loo_max_abs: f64,
    /// eₖ = yₖ − s₍₋ₖ₎(xₖ), one per training point.
    pub loo_residuals: Vec<f64>,
    /// 1-norm condition number of the (bordered) interpolation matrix.
    pub condition_number: f64,
    /// Metrics on points not used for fitting, once computed.
    pub holdout: Option<HoldoutMetrics>,
    /// Things the user should know (ill-conditioning, shape at search edge).
    #[serde(default)]
    pub warnings: Vec<FitWarning>,
    /// Every shape tried by the search with its LOO RMSE (None: unusable).
    #[serde(default)]
    pub shape_trials: Vec<ShapeTrial>,
}

/// Metrics on points not used for fitting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoldoutMetrics {
    /// Root mean square error.
    pub rmse: f64,
    /// 1 − Σe²/Σ(y − ȳ)² over the hold-out points.
    pub r2: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// Number of hold-out points.
    pub n: usize,
    /// How many of them lie outside the training box.
    #[serde(default)]
    pub extrapolated: usize,
    /// Surrogate predictions, in input order.
    pub predicted: Vec<f64>,
    /// True values, in input order.
    pub actual: Vec<f64>,
}

/// A warning attached to a fit that still succeeded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FitWarning {
    /// The condition number exceeds the warning threshold.
    IllConditioned {
        /// 1-norm condition number.
        condition_number: f64,
        /// The warning threshold.
        threshold: f64,
    },
    /// The chosen c is at the edge of the search range: the optimum may lie beyond.
    ShapeAtSearchEdge {
        /// Chosen c.
        shape: f64,
        /// Lower end of the range.
        min: f64,
        /// Upper end of the range.
        max: f64,
    },
}

/// One candidate of the shape search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeTrial {
    /// Candidate c.
    pub shape: f64,
    /// Its leave-one-out RMSE; None when singular or too ill-conditioned.
    pub loo_rmse: Option<f64>,
    /// Its condition number, when known.
    pub condition_number: Option<f64>,
}

/// √(Σe²/n); 0 for no errors.
pub(crate) fn rmse(errors: &[f64]) -> f64 {
    if errors.is_empty() {
        return 0.0;
    }
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
}

/// 1 − Σe²/Σ(y − ȳ)², with the constant-y convention of the module docs.
pub(crate) fn q2_like(errors: &[f64], values: &[f64]) -> f64 {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sst: f64 = values.iter().map(|y| (y - mean) * (y - mean)).sum();
    let sse: f64 = errors.iter().map(|e| e * e).sum();
    if sst > 0.0 {
        1.0 - sse / sst
    } else if sse == 0.0 {
        1.0
    } else {
        0.0
    }
}
