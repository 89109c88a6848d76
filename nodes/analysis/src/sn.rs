//! Taguchi signal-to-noise ratios, in decibels; larger is always better.
//!
//! - smaller-the-better: η = −10·log10(Σy²/n) — the study's eq. (4), which
//!   replaces μ² + σ² of eq. (3) by the mean square of the responses;
//! - larger-the-better: η = −10·log10(Σ(1/y²)/n);
//! - nominal-the-best: η = 10·log10(ȳ²/s²), s² the sample variance (n − 1).
//!
//! These are the definitions Minitab uses.

use crate::AnalysisError;

/// The quality characteristic's goal: one definition, owned by the design
/// that states it.
pub use railopt_study::Goal;

fn check_values(y: &[f64]) -> Result<(), AnalysisError> {
    if y.is_empty() {
        return Err(AnalysisError::Empty { what: "responses" });
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite {
            what: "response",
            index,
        });
    }
    Ok(())
}

/// Mean and sample standard deviation (n − 1 in the denominator; 0 for one value).
///
/// # Errors
/// Empty or non-finite input.
pub fn mean_std(y: &[f64]) -> Result<(f64, f64), AnalysisError> {
    check_values(y)?;
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    if y.len() < 2 {
        return Ok((mean, 0.0));
    }
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    Ok((mean, var.sqrt()))
}

/// The S/N ratio of one run's responses (over the outer array).
///
/// # Errors
/// Empty or non-finite input; [`AnalysisError::Degenerate`] when the ratio is
/// infinite (all zero for smaller, a zero for larger, zero variance or zero
/// mean for nominal, fewer than two values for nominal).
pub fn sn_ratio(goal: Goal, y: &[f64]) -> Result<f64, AnalysisError> {
    check_values(y)?;
    let n = y.len() as f64;
    let eta = match goal {
        Goal::Smaller => {
            let ms = y.iter().map(|v| v * v).sum::<f64>() / n;
            if ms == 0.0 {
                return Err(AnalysisError::Degenerate {
                    what: "smaller-the-better S/N",
                    reason: "all responses are zero",
                });
            }
            -10.0 * ms.log10()
        }
        Goal::Larger => {
            if y.contains(&0.0) {
                return Err(AnalysisError::Degenerate {
                    what: "larger-the-better S/N",
                    reason: "a response is zero",
                });
            }
            -10.0 * (y.iter().map(|v| 1.0 / (v * v)).sum::<f64>() / n).log10()
        }
        Goal::Nominal => {
            if y.len() < 2 {
                return Err(AnalysisError::Degenerate {
                    what: "nominal-the-best S/N",
                    reason: "needs at least two responses",
                });
            }
            let (mean, std) = mean_std(y)?;
            if std == 0.0 || mean == 0.0 {
                return Err(AnalysisError::Degenerate {
                    what: "nominal-the-best S/N",
                    reason: "zero variance or zero mean",
                });
            }
            10.0 * (mean * mean / (std * std)).log10()
        }
    };
    if eta.is_finite() {
        Ok(eta)
    } else {
        Err(AnalysisError::Degenerate {
            what: "S/N ratio",
            reason: "the ratio overflowed",
        })
    }
}
