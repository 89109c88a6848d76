//! Orthogonal arrays of strength 2 and the checks that prove them.
//!
//! An OA(N; s_1 ... s_k; 2) is an N × k array whose column j holds the codes
//! 0..s_j; it has strength 2 when for every pair of columns (i, j) every level
//! pair (a, b) occurs exactly N / (s_i s_j) times. After a dummy level
//! (see [`crate::mixed`]) the columns of a design are no longer balanced and the
//! right condition is Addelman's *proportional frequency*:
//! `n_ij(a, b) · N = n_i(a) · n_j(b)` for every level pair, which still makes
//! main-effect estimates of different factors uncorrelated.
//!
//! Names follow the Taguchi convention `L<N>(<s>^<count> ...)` with the level
//! groups in ascending order, e.g. `L18(2^1 3^7)`.

use crate::DoeError;

/// A checked orthogonal array of strength 2 with 0-based level codes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OrthogonalArray {
    name: String,
    levels: Vec<usize>,
    rows: Vec<Vec<usize>>,
}

/// The `L<N>(...)` name of an array with `runs` rows and the given column levels.
pub fn conventional_name(runs: usize, levels: &[usize]) -> String {
    format!("L{runs}({})", level_signature(levels))
}

/// The level groups of a column list, ascending, e.g. `2^1 3^7`.
pub fn level_signature(levels: &[usize]) -> String {
    let mut distinct: Vec<usize> = levels.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    distinct
        .iter()
        .map(|&s| format!("{s}^{}", levels.iter().filter(|&&l| l == s).count()))
        .collect::<Vec<_>>()
        .join(" ")
}

impl OrthogonalArray {
    /// Builds an array and proves it has strength 2; fails on ragged rows,
    /// codes out of range or any unbalanced column pair.
    pub fn new(
        name: impl Into<String>,
        levels: Vec<usize>,
        rows: Vec<Vec<usize>>,
    ) -> Result<Self, DoeError> {
        let oa = Self {
            name: name.into(),
            levels,
            rows,
        };
        oa.check_shape()?;
        oa.check_strength2()?;
        Ok(oa)
    }

    /// Builds an array named by the Taguchi convention from its rows.
    pub fn with_conventional_name(
        levels: Vec<usize>,
        rows: Vec<Vec<usize>>,
    ) -> Result<Self, DoeError> {
        let name = conventional_name(rows.len(), &levels);
        Self::new(name, levels, rows)
    }

    /// Name such as `L27(3^13)`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of runs (rows) N.
    pub fn runs(&self) -> usize {
        self.rows.len()
    }

    /// Number of columns k.
    pub fn columns(&self) -> usize {
        self.levels.len()
    }

    /// Number of levels of every column.
    pub fn levels(&self) -> &[usize] {
        &self.levels
    }

    /// Rows of 0-based level codes.
    pub fn rows(&self) -> &[Vec<usize>] {
        &self.rows
    }

    /// Rows with 1-based codes, as printed in tables.
    pub fn rows_one_based(&self) -> Vec<Vec<usize>> {
        self.rows
            .iter()
            .map(|r| r.iter().map(|c| c + 1).collect())
            .collect()
    }

    /// The codes of one column, or `None` if out of range.
    pub fn column(&self, j: usize) -> Option<Vec<usize>> {
        (j < self.columns()).then(|| self.rows.iter().map(|r| r[j]).collect())
    }

    fn check_shape(&self) -> Result<(), DoeError> {
        let bad = |reason: String| DoeError::Malformed {
            name: self.name.clone(),
            reason,
        };
        if self.rows.is_empty() || self.levels.is_empty() {
            return Err(bad("no rows or no columns".into()));
        }
        if let Some(&s) = self.levels.iter().find(|&&s| s < 2) {
            return Err(bad(format!("a column has {s} levels (need ≥ 2)")));
        }
        for (i, r) in self.rows.iter().enumerate() {
            if r.len() != self.levels.len() {
                return Err(bad(format!(
                    "row {i} has {} entries, expected {}",
                    r.len(),
                    self.levels.len()
                )));
            }
            if let Some(j) = (0..r.len()).find(|&j| r[j] >= self.levels[j]) {
                return Err(bad(format!(
                    "row {i} column {j}: code {} ≥ {} levels",
                    r[j], self.levels[j]
                )));
            }
        }
        Ok(())
    }

    /// Proves strength 2: every column is balanced and every pair of columns
    /// shows every level pair exactly N / (s_i s_j) times.
    pub fn check_strength2(&self) -> Result<(), DoeError> {
        self.check_shape()?;
        let n = self.runs();
        for (j, &s) in self.levels.iter().enumerate() {
            let counts = level_counts(self.rows.iter().map(|r| r[j]), s);
            if counts.iter().any(|&c| c * s != n) {
                return Err(DoeError::NotOrthogonal {
                    name: self.name.clone(),
                    first: j,
                    second: j,
                    detail: format!("column is unbalanced: level counts {counts:?}"),
                });
            }
        }
        check_pairs(&self.name, &self.rows, &self.levels, true)
    }

    /// The sub-array of the given columns (in that order); a sub-array of an
    /// orthogonal array is orthogonal, which the constructor re-proves anyway.
    pub fn select_columns(&self, columns: &[usize]) -> Result<Self, DoeError> {
        if let Some(&j) = columns.iter().find(|&&j| j >= self.columns()) {
            return Err(DoeError::invalid(
                "column",
                j,
                format!("{} has {} columns", self.name, self.columns()),
            ));
        }
        let levels: Vec<usize> = columns.iter().map(|&j| self.levels[j]).collect();
        let rows = self
            .rows
            .iter()
            .map(|r| columns.iter().map(|&j| r[j]).collect())
            .collect();
        Self::with_conventional_name(levels, rows)
    }

    /// The same array with rows and columns reordered: `rows[i]` of the result
    /// is row `row_order[i]` of `self`, and likewise for columns. Both orders
    /// must be permutations.
    pub fn permuted(&self, row_order: &[usize], column_order: &[usize]) -> Result<Self, DoeError> {
        if !is_permutation(row_order, self.runs()) {
            return Err(DoeError::invalid(
                "row_order",
                format!("{row_order:?}"),
                "not a permutation of the rows",
            ));
        }
        if !is_permutation(column_order, self.columns()) {
            return Err(DoeError::invalid(
                "column_order",
                format!("{column_order:?}"),
                "not a permutation of the columns",
            ));
        }
        let levels = column_order.iter().map(|&j| self.levels[j]).collect();
        let rows = row_order
            .iter()
            .map(|&i| column_order.iter().map(|&j| self.rows[i][j]).collect())
            .collect();
        Self::new(self.name.clone(), levels, rows)
    }
}

fn is_permutation(order: &[usize], n: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n
        && order
            .iter()
            .all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
}

/// How often each of the codes 0..s occurs.
pub fn level_counts(codes: impl Iterator<Item = usize>, s: usize) -> Vec<usize> {
    let mut counts = vec![0; s];
    for c in codes {
        if c < s {
            counts[c] += 1;
        }
    }
    counts
}

/// Proves Addelman's proportional-frequency condition for every pair of
/// columns of `rows` (codes 0..levels[j]): `n_ij(a, b) · N = n_i(a) · n_j(b)`,
/// and that every level of every column occurs. This is the strength-2 check
/// for designs whose columns carry dummy levels; on balanced columns it is the
/// ordinary strength-2 condition.
pub fn check_pairwise_proportional(
    name: &str,
    rows: &[Vec<usize>],
    levels: &[usize],
) -> Result<(), DoeError> {
    let bad = |reason: String| DoeError::Malformed {
        name: name.to_string(),
        reason,
    };
    if rows.is_empty() {
        return Err(bad("no rows".into()));
    }
    for (i, r) in rows.iter().enumerate() {
        if r.len() != levels.len() || r.iter().zip(levels).any(|(&c, &s)| c >= s) {
            return Err(bad(format!("row {i} does not match levels {levels:?}")));
        }
    }
    for (j, &s) in levels.iter().enumerate() {
        let counts = level_counts(rows.iter().map(|r| r[j]), s);
        if let Some(a) = counts.iter().position(|&c| c == 0) {
            return Err(bad(format!("column {j} never shows level {a}")));
        }
    }
    check_pairs(name, rows, levels, false)
}

fn check_pairs(
    name: &str,
    rows: &[Vec<usize>],
    levels: &[usize],
    balanced: bool,
) -> Result<(), DoeError> {
    let n = rows.len();
    let k = levels.len();
    let marginals: Vec<Vec<usize>> = (0..k)
        .map(|j| level_counts(rows.iter().map(|r| r[j]), levels[j]))
        .collect();
    for i in 0..k {
        for j in i + 1..k {
            let (si, sj) = (levels[i], levels[j]);
            let mut pair = vec![0usize; si * sj];
            for r in rows {
                pair[r[i] * sj + r[j]] += 1;
            }
            for a in 0..si {
                for b in 0..sj {
                    let got = pair[a * sj + b];
                    let ok = if balanced {
                        got * si * sj == n
                    } else {
                        got * n == marginals[i][a] * marginals[j][b]
                    };
                    if !ok {
                        return Err(DoeError::NotOrthogonal {
                            name: name.to_string(),
                            first: i,
                            second: j,
                            detail: format!(
                                "level pair ({}, {}) occurs {got} times, expected {}",
                                a + 1,
                                b + 1,
                                if balanced {
                                    format!("{}", n as f64 / (si * sj) as f64)
                                } else {
                                    format!(
                                        "{}",
                                        (marginals[i][a] * marginals[j][b]) as f64 / n as f64
                                    )
                                }
                            ),
                        });
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_l4_passes_and_a_full_factorial_column_pair_is_orthogonal() {
        let rows = vec![vec![0, 0, 0], vec![0, 1, 1], vec![1, 0, 1], vec![1, 1, 0]];
        let oa = OrthogonalArray::with_conventional_name(vec![2, 2, 2], rows).expect("L4");
        assert_eq!(oa.name(), "L4(2^3)");
    }

    #[test]
    fn a_repeated_column_is_rejected_with_the_pair_named() {
        // Columns 1 and 2 are identical: pair (1, 2) never occurs.
        let rows = vec![vec![0, 0, 0], vec![0, 1, 1], vec![1, 0, 0], vec![1, 1, 1]];
        let err = OrthogonalArray::with_conventional_name(vec![2, 2, 2], rows)
            .expect_err("not orthogonal");
        assert!(matches!(
            err,
            DoeError::NotOrthogonal {
                first: 1,
                second: 2,
                ..
            }
        ));
    }

    #[test]
    fn malformed_rows_are_rejected() {
        let ragged = vec![vec![0, 0], vec![1]];
        assert!(matches!(
            OrthogonalArray::new("x", vec![2, 2], ragged),
            Err(DoeError::Malformed { .. })
        ));
        let out_of_range = vec![vec![0, 2], vec![1, 1]];
        assert!(matches!(
            OrthogonalArray::new("x", vec![2, 2], out_of_range),
            Err(DoeError::Malformed { .. })
        ));
    }

    #[test]
    fn proportional_frequency_accepts_a_dummy_collapse_and_strength2_does_not() {
        // L9 columns 1 and 2 with column 2's level 3 collapsed onto level 1.
        let mut rows = Vec::new();
        for a in 0..3 {
            for b in 0..3 {
                rows.push(vec![a, if b == 2 { 0 } else { b }]);
            }
        }
        assert!(check_pairwise_proportional("dummy", &rows, &[3, 2]).is_ok());
        assert!(OrthogonalArray::new("dummy", vec![3, 2], rows).is_err());
    }

    #[test]
    fn level_signature_groups_ascending() {
        assert_eq!(level_signature(&[3, 2, 3, 3]), "2^1 3^3");
        assert_eq!(conventional_name(36, &[3; 12]), "L36(3^12)");
    }
}
