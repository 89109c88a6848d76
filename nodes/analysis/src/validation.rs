//! Validation figures for two parameter sets over the same running conditions.
//!
//! As in the study's Table 7 / Fig. 7: mean of W and its range (max − min) over
//! the conditions, before and after optimisation, with
//! improvement = (before − after)/before · 100 % for both, so a positive figure
//! means a smaller (better, for W) mean or a narrower spread.

use crate::AnalysisError;
use serde::{Deserialize, Serialize};

/// Before/after summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Number of running conditions.
    pub n: usize,
    /// Mean response before.
    pub mean_before: f64,
    /// Mean response after.
    pub mean_after: f64,
    /// max − min before.
    pub range_before: f64,
    /// max − min after.
    pub range_after: f64,
    /// Sample standard deviation before.
    pub std_before: f64,
    /// Sample standard deviation after.
    pub std_after: f64,
    /// (mean_before − mean_after)/mean_before · 100.
    pub mean_improvement_percent: f64,
    /// (range_before − range_after)/range_before · 100.
    pub range_reduction_percent: f64,
}

fn range(y: &[f64]) -> f64 {
    let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = y.iter().copied().fold(f64::INFINITY, f64::min);
    max - min
}

/// Compares responses before and after, condition by condition in the same order.
///
/// # Errors
/// Empty, mismatched or non-finite input; [`AnalysisError::Degenerate`] when
/// the mean or the range before is zero (percentages undefined).
pub fn compare(before: &[f64], after: &[f64]) -> Result<Comparison, AnalysisError> {
    if before.len() != after.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "responses after",
            expected: before.len(),
            got: after.len(),
        });
    }
    let (mean_before, std_before) = crate::sn::mean_std(before)?;
    let (mean_after, std_after) = crate::sn::mean_std(after)?;
    let (range_before, range_after) = (range(before), range(after));
    if mean_before == 0.0 || range_before == 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "comparison",
            reason: "the mean or the range before is zero",
        });
    }
    Ok(Comparison {
        n: before.len(),
        mean_before,
        mean_after,
        range_before,
        range_after,
        std_before,
        std_after,
        mean_improvement_percent: (mean_before - mean_after) / mean_before * 100.0,
        range_reduction_percent: (range_before - range_after) / range_before * 100.0,
    })
}
