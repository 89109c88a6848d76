//! Rank agreement between two orderings, e.g. surrogate against simulator.
//!
//! Kendall's τ-b, which corrects for ties:
//! τ_b = (C − D) / √((n₀ − n₁)(n₀ − n₂)), n₀ = n(n−1)/2, n₁ and n₂ the pairs
//! tied in a and in b, C and D the concordant and discordant pairs.

use crate::AnalysisError;

/// Kendall's τ-b of two equally long samples (O(n²), fine for design sizes).
///
/// # Errors
/// Mismatched lengths, fewer than two values, non-finite values, or one
/// sample entirely tied ([`AnalysisError::Degenerate`]).
pub fn kendall_tau(a: &[f64], b: &[f64]) -> Result<f64, AnalysisError> {
    if a.len() != b.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "second sample",
            expected: a.len(),
            got: b.len(),
        });
    }
    if a.len() < 2 {
        return Err(AnalysisError::Degenerate {
            what: "Kendall tau",
            reason: "needs at least two pairs",
        });
    }
    for (what, s) in [("first sample", a), ("second sample", b)] {
        if let Some(index) = s.iter().position(|v| !v.is_finite()) {
            return Err(AnalysisError::NonFinite { what, index });
        }
    }
    let (mut concordant, mut discordant, mut ties_a, mut ties_b) = (0i64, 0i64, 0i64, 0i64);
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            let (da, db) = (sign(a[i] - a[j]), sign(b[i] - b[j]));
            ties_a += i64::from(da == 0);
            ties_b += i64::from(db == 0);
            match da * db {
                1 => concordant += 1,
                -1 => discordant += 1,
                _ => {}
            }
        }
    }
    let n = a.len() as i64;
    let n0 = n * (n - 1) / 2;
    let denominator = (((n0 - ties_a) as f64) * ((n0 - ties_b) as f64)).sqrt();
    if denominator == 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "Kendall tau",
            reason: "one sample has all values tied",
        });
    }
    Ok((concordant - discordant) as f64 / denominator)
}

fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}
