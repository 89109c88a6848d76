//! Analysis of variance of a response over an orthogonal array.
//!
//! Each factor's sum of squares is the increase of the residual sum of squares
//! when the factor is dropped from the additive main-effects model fitted by
//! least squares (Type III). For an orthogonal array — including one with dummy
//! levels, whose level counts stay proportional — this equals the textbook
//! Taguchi/Minitab figure SS_f = Σₗ nₗ (ȳₗ − ȳ)² and the sums of squares add up
//! to the total. For a non-orthogonal array (such as the study's outer array,
//! whose M and R columns are not balanced) the same definition stays
//! meaningful, but the factor sums of squares no longer add up; `orthogonal`
//! says which case applies.
//!
//! DOF of an m-level factor is m − 1 (less if confounded), percent contribution
//! is SS_f / SS_total · 100, F = MS_f / MS_error. Factors whose percent is below
//! the pooling threshold are pooled into the error (their rows stay, marked
//! `pooled`); the remaining factors are then re-tested against the pooled error.

use crate::AnalysisError;
use crate::taguchi::InnerArray;
use serde::{Deserialize, Serialize};

/// One factor's line of the ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnovaRow {
    /// Factor name.
    pub source: String,
    /// Degrees of freedom.
    pub dof: usize,
    /// Sum of squares.
    pub ss: f64,
    /// Mean square SS/DOF (0 for no DOF).
    pub ms: f64,
    /// F ratio against the (pooled) error; None when pooled or without error DOF.
    pub f: Option<f64>,
    /// Percent contribution SS/SS_total · 100.
    pub percent: f64,
    /// Whether the factor was pooled into the error.
    pub pooled: bool,
}

/// The error line (residual plus pooled factors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorRow {
    /// Degrees of freedom.
    pub dof: usize,
    /// Sum of squares.
    pub ss: f64,
    /// Mean square; None without degrees of freedom.
    pub ms: Option<f64>,
    /// Percent of the total sum of squares.
    pub percent: f64,
    /// Names of the pooled factors.
    pub pooled_sources: Vec<String>,
}

/// The total line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TotalRow {
    /// N − 1.
    pub dof: usize,
    /// Σ(y − ȳ)².
    pub ss: f64,
}

/// An ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Anova {
    /// One row per factor, in array order.
    pub rows: Vec<AnovaRow>,
    /// Error (residual plus pooled).
    pub error: ErrorRow,
    /// Total.
    pub total: TotalRow,
    /// Whether every pair of factors has proportional level frequencies, so
    /// the factor sums of squares are independent and add up.
    pub orthogonal: bool,
}

/// Least-squares fit of the additive model over `factors`: (residual SS, rank).
///
/// The design columns (intercept, then treatment-coded indicators) are
/// orthonormalised by modified Gram–Schmidt with re-orthogonalisation; a column
/// that is (numerically) a combination of earlier ones adds no rank, which is
/// how confounded factors lose degrees of freedom.
fn residual(array: &InnerArray, y: &[f64], factors: &[usize]) -> (f64, usize) {
    let n = y.len();
    let mut columns: Vec<Vec<f64>> = vec![vec![1.0; n]];
    for &f in factors {
        for level in 1..array.levels[f] {
            columns.push(
                array
                    .codes
                    .iter()
                    .map(|row| f64::from(u8::from(row[f] == level)))
                    .collect(),
            );
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for mut c in columns {
        let norm0 = dot(&c, &c).sqrt();
        for _ in 0..2 {
            for q in &basis {
                let p = dot(q, &c);
                c.iter_mut().zip(q).for_each(|(ci, qi)| *ci -= p * qi);
            }
        }
        let norm = dot(&c, &c).sqrt();
        if norm > 1e-9 * norm0 {
            c.iter_mut().for_each(|ci| *ci /= norm);
            basis.push(c);
        }
    }
    let mut r = y.to_vec();
    for _ in 0..2 {
        for q in &basis {
            let p = dot(q, &r);
            r.iter_mut().zip(q).for_each(|(ri, qi)| *ri -= p * qi);
        }
    }
    (dot(&r, &r), basis.len())
}

fn is_orthogonal(array: &InnerArray) -> bool {
    let n = array.codes.len();
    let k = array.levels.len();
    for a in 0..k {
        for b in a + 1..k {
            let mut pair = vec![vec![0usize; array.levels[b]]; array.levels[a]];
            let mut count_a = vec![0usize; array.levels[a]];
            let mut count_b = vec![0usize; array.levels[b]];
            for row in &array.codes {
                pair[row[a]][row[b]] += 1;
                count_a[row[a]] += 1;
                count_b[row[b]] += 1;
            }
            for (i, pi) in pair.iter().enumerate() {
                for (j, &p) in pi.iter().enumerate() {
                    if p * n != count_a[i] * count_b[j] {
                        return false;
                    }
                }
            }
        }
    }
    true
}

/// ANOVA of `y` (one value per run of `array`), pooling factors whose percent
/// contribution is below `pool_below_percent` (0: no pooling).
///
/// # Errors
/// An invalid array, a length mismatch, non-finite values, or a bad threshold.
pub fn anova(
    array: &InnerArray,
    y: &[f64],
    pool_below_percent: f64,
) -> Result<Anova, AnalysisError> {
    anova_pooling(array, y, pool_below_percent, &[])
}

/// [`anova`], with the factors named in `always_pooled` pooled into the
/// error whatever their share: factors known not to act on the response,
/// whose apparent effect is residual scatter.
///
/// # Errors
/// As [`anova`].
pub fn anova_pooling(
    array: &InnerArray,
    y: &[f64],
    pool_below_percent: f64,
    always_pooled: &[&str],
) -> Result<Anova, AnalysisError> {
    array.check()?;
    if y.len() != array.codes.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "responses (one per run)",
            expected: array.codes.len(),
            got: y.len(),
        });
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite {
            what: "response",
            index,
        });
    }
    if !(pool_below_percent.is_finite() && (0.0..=100.0).contains(&pool_below_percent)) {
        return Err(AnalysisError::InvalidParameter {
            field: "pool_below_percent",
            value: pool_below_percent.to_string(),
            reason: "must be within [0, 100]",
        });
    }
    let n = y.len();
    let mean = y.iter().sum::<f64>() / n as f64;
    let ss_total: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    let percent = |ss: f64| {
        if ss_total > 0.0 {
            ss / ss_total * 100.0
        } else {
            0.0
        }
    };
    let k = array.levels.len();

    // Drop-one sums of squares within the model made of `kept` factors.
    let effects = |kept: &[usize]| -> (Vec<(f64, usize)>, f64, usize) {
        let (rss, rank) = residual(array, y, kept);
        let per: Vec<(f64, usize)> = kept
            .iter()
            .map(|&f| {
                let without: Vec<usize> = kept.iter().copied().filter(|&g| g != f).collect();
                let (rss_f, rank_f) = residual(array, y, &without);
                ((rss_f - rss).max(0.0), rank - rank_f)
            })
            .collect();
        (per, rss, rank)
    };

    let all: Vec<usize> = (0..k).collect();
    let (full, _, _) = effects(&all);
    let pooled: Vec<bool> = full
        .iter()
        .zip(&array.factor_names)
        .map(|(&(ss, _), name)| {
            always_pooled.contains(&name.as_str())
                || (pool_below_percent > 0.0 && percent(ss) < pool_below_percent)
        })
        .collect();
    let kept: Vec<usize> = all.iter().copied().filter(|&f| !pooled[f]).collect();
    let (reduced, rss, rank) = effects(&kept);
    let error_dof = n - rank;
    let error_ms = (error_dof > 0).then(|| rss / error_dof as f64);

    let mut rows = Vec::with_capacity(k);
    let mut kept_iter = reduced.iter();
    for f in 0..k {
        let (ss, dof, is_pooled) = if pooled[f] {
            (full[f].0, full[f].1, true)
        } else {
            let &(ss, dof) = kept_iter.next().unwrap_or(&(0.0, 0));
            (ss, dof, false)
        };
        let ms = if dof > 0 { ss / dof as f64 } else { 0.0 };
        let f_ratio = match error_ms {
            Some(mse) if !is_pooled && dof > 0 && mse > 0.0 => Some(ms / mse),
            _ => None,
        };
        rows.push(AnovaRow {
            source: array.factor_names[f].clone(),
            dof,
            ss,
            ms,
            f: f_ratio,
            percent: percent(ss),
            pooled: is_pooled,
        });
    }
    Ok(Anova {
        rows,
        error: ErrorRow {
            dof: error_dof,
            ss: rss,
            ms: error_ms,
            percent: percent(rss),
            pooled_sources: (0..k)
                .filter(|&f| pooled[f])
                .map(|f| array.factor_names[f].clone())
                .collect(),
        },
        total: TotalRow {
            dof: n - 1,
            ss: ss_total,
        },
        orthogonal: is_orthogonal(array),
    })
}
