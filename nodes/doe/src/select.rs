//! Choosing the smallest catalogue array for a set of factors and assigning
//! factors to its columns.
//!
//! A factor with m levels takes, in order of preference: a free column with
//! exactly m levels; for m = 3 or 4 in an array without such a column, three
//! free 2-level columns a, b, a ⊕ b merged into one 4-level column (with a
//! dummy level for m = 3); otherwise the free column with the fewest levels
//! n > m, with a dummy level. Factors are placed in order of decreasing level
//! count, so that many-level factors get the scarce columns first (a greedy
//! rule: it can miss an assignment a full search would find, never produce a
//! wrong one, because every assignment is re-proved by
//! [`Assignment::check`]). Among arrays with the fewest runs the one needing
//! fewer dummy levels, then fewer merges, then the earlier catalogue entry wins.

use crate::DoeError;
use crate::catalogue;
use crate::mixed::{DummyLevel, merge_columns};
use crate::oa::{OrthogonalArray, check_pairwise_proportional};

/// Factors assigned to the columns of an array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Assignment {
    /// The array used.
    pub array: OrthogonalArray,
    /// For each factor its array column (0-based); for a merged factor the
    /// first of its three source columns.
    pub columns: Vec<usize>,
    /// For each factor the dummy-level mapping, if its column has more levels.
    pub dummy: Vec<Option<DummyLevel>>,
    /// For each factor the merged source columns `[a, b, a ⊕ b]`, if merged.
    pub merged: Vec<Option<[usize; 3]>>,
    /// Level count of each factor.
    pub levels: Vec<usize>,
}

impl Assignment {
    /// Number of factors.
    pub fn factors(&self) -> usize {
        self.levels.len()
    }

    /// The column code (before any dummy mapping) of factor `f` in run `r`.
    fn column_code(&self, r: usize, f: usize) -> usize {
        let row = &self.array.rows()[r];
        match self.merged[f] {
            Some([a, b, _]) => 2 * row[a] + row[b],
            None => row[self.columns[f]],
        }
    }

    /// The design: one row per run with the 0-based level of every factor.
    pub fn design_rows(&self) -> Vec<Vec<usize>> {
        (0..self.array.runs())
            .map(|r| {
                (0..self.factors())
                    .map(|f| {
                        let code = self.column_code(r, f);
                        self.dummy[f].as_ref().map_or(code, |d| d.apply(code))
                    })
                    .collect()
            })
            .collect()
    }

    /// Proves the assigned design orthogonal (proportional frequencies for
    /// dummy-level factors, equal frequencies otherwise) and that no two
    /// factors share a column.
    pub fn check(&self) -> Result<(), DoeError> {
        let mut used = vec![false; self.array.columns()];
        for f in 0..self.factors() {
            let cols = match self.merged[f] {
                Some(c) => c.to_vec(),
                None => vec![self.columns[f]],
            };
            for c in cols {
                if c >= used.len() || std::mem::replace(&mut used[c], true) {
                    return Err(DoeError::invalid(
                        "columns",
                        format!("{:?}", self.columns),
                        format!("column {c} is out of range or used twice"),
                    ));
                }
            }
        }
        check_pairwise_proportional(self.array.name(), &self.design_rows(), &self.levels)
    }

    /// Makes the dummy level of factor `f` repeat level `level` (codes m..n all
    /// map to it).
    pub fn set_dummy_repeat(&mut self, f: usize, level: usize) -> Result<(), DoeError> {
        let current = self
            .dummy
            .get(f)
            .and_then(Option::as_ref)
            .ok_or_else(|| DoeError::invalid("factor", f, "has no dummy level"))?;
        let d = DummyLevel::repeating(current.column_levels, current.factor_levels, level)?;
        self.dummy[f] = Some(d);
        Ok(())
    }

    /// Number of factors with a dummy level.
    pub fn dummy_count(&self) -> usize {
        self.dummy.iter().filter(|d| d.is_some()).count()
    }

    /// Number of merged factors.
    pub fn merge_count(&self) -> usize {
        self.merged.iter().filter(|m| m.is_some()).count()
    }
}

fn validate_levels(levels: &[usize]) -> Result<(), DoeError> {
    if levels.is_empty() {
        return Err(DoeError::invalid("levels", "[]", "no factors given"));
    }
    if let Some(&m) = levels.iter().find(|&&m| m < 2) {
        return Err(DoeError::invalid(
            "levels",
            m,
            "every factor needs at least 2 levels",
        ));
    }
    Ok(())
}

/// Assigns factors with the given level counts to columns of `array` by the
/// greedy rule of the module docs, then proves the result orthogonal.
pub fn assign(array: &OrthogonalArray, levels: &[usize]) -> Result<Assignment, DoeError> {
    validate_levels(levels)?;
    let no_fit = |reason: String| DoeError::NoFittingArray {
        levels: levels.to_vec(),
        reason,
    };
    let lv = array.levels();
    let mut free = vec![true; lv.len()];
    let n_f = levels.len();
    let mut columns = vec![0; n_f];
    let mut dummy = vec![None; n_f];
    let mut merged = vec![None; n_f];
    let mut order: Vec<usize> = (0..n_f).collect();
    order.sort_by(|&x, &y| levels[y].cmp(&levels[x]));
    for f in order {
        let m = levels[f];
        let exact = (0..lv.len()).find(|&c| free[c] && lv[c] == m);
        let larger = (0..lv.len())
            .filter(|&c| free[c] && lv[c] > m)
            .min_by_key(|&c| (lv[c], c));
        let merge = if exact.is_none() && (m == 3 || m == 4) && larger.is_none_or(|c| lv[c] > 4) {
            find_merge(array, &free)
        } else {
            None
        };
        if let (None, Some(triple)) = (exact, merge) {
            for &c in &triple {
                free[c] = false;
            }
            columns[f] = triple[0];
            merged[f] = Some(triple);
            if m == 3 {
                dummy[f] = Some(DummyLevel::new(4, 3)?);
            }
            continue;
        }
        let c = exact.or(larger).ok_or_else(|| {
            no_fit(format!(
                "{} has no free column for a {m}-level factor",
                array.name()
            ))
        })?;
        free[c] = false;
        columns[f] = c;
        if lv[c] > m {
            dummy[f] = Some(DummyLevel::new(lv[c], m)?);
        }
    }
    let a = Assignment {
        array: array.clone(),
        columns,
        dummy,
        merged,
        levels: levels.to_vec(),
    };
    a.check()?;
    Ok(a)
}

/// Assigns factor i to column `columns[i]` of `array`, with a default dummy
/// level wherever the column has more levels than the factor.
pub fn assign_columns(
    array: &OrthogonalArray,
    levels: &[usize],
    columns: &[usize],
) -> Result<Assignment, DoeError> {
    validate_levels(levels)?;
    if columns.len() != levels.len() {
        return Err(DoeError::invalid(
            "columns",
            format!("{columns:?}"),
            format!("{} factors need {} columns", levels.len(), levels.len()),
        ));
    }
    let lv = array.levels();
    let mut dummy = Vec::with_capacity(levels.len());
    for (&m, &c) in levels.iter().zip(columns) {
        let n = *lv.get(c).ok_or_else(|| {
            DoeError::invalid(
                "column",
                c,
                format!("{} has {} columns", array.name(), lv.len()),
            )
        })?;
        dummy.push(match n.cmp(&m) {
            std::cmp::Ordering::Equal => None,
            std::cmp::Ordering::Greater => Some(DummyLevel::new(n, m)?),
            std::cmp::Ordering::Less => {
                return Err(DoeError::NoFittingArray {
                    levels: levels.to_vec(),
                    reason: format!("column {c} of {} has only {n} levels", array.name()),
                });
            }
        });
    }
    let a = Assignment {
        array: array.clone(),
        columns: columns.to_vec(),
        dummy,
        merged: vec![None; levels.len()],
        levels: levels.to_vec(),
    };
    a.check()?;
    Ok(a)
}

fn find_merge(array: &OrthogonalArray, free: &[bool]) -> Option<[usize; 3]> {
    let lv = array.levels();
    for a in 0..lv.len() {
        for b in a + 1..lv.len() {
            if !(free[a] && free[b] && lv[a] == 2 && lv[b] == 2) {
                continue;
            }
            if let Ok((_, triple)) = merge_columns(array, a, b)
                && free[triple[2]]
            {
                return Some(triple);
            }
        }
    }
    None
}

/// The smallest catalogue array that holds factors with the given level
/// counts, with the assignment (see the module docs for the rule).
pub fn select(levels: &[usize]) -> Result<Assignment, DoeError> {
    validate_levels(levels)?;
    let dof: usize = 1 + levels.iter().map(|m| m - 1).sum::<usize>();
    let max = levels.iter().copied().max().unwrap_or(0);
    let mut best: Option<(usize, usize, usize, Assignment)> = None;
    for entry in catalogue::list() {
        if best.as_ref().is_some_and(|b| entry.runs > b.0) {
            break;
        }
        // Necessary conditions: enough runs for the degrees of freedom, and a
        // column (or a merge of 2-level columns, up to 4 levels) big enough.
        let top = entry.levels.iter().copied().max().unwrap_or(0);
        if entry.runs < dof || (max > top && !(max <= 4 && entry.levels.contains(&2))) {
            continue;
        }
        let array = catalogue::get(&entry.name)?;
        if let Ok(a) = assign(&array, levels) {
            let key = (entry.runs, a.dummy_count(), a.merge_count());
            if best.as_ref().is_none_or(|b| key < (b.0, b.1, b.2)) {
                best = Some((key.0, key.1, key.2, a));
            }
        }
    }
    let widest = catalogue::list()
        .iter()
        .flat_map(|e| e.levels.iter().copied())
        .max()
        .unwrap_or(0);
    best.map(|b| b.3).ok_or_else(|| DoeError::NoFittingArray {
        levels: levels.to_vec(),
        reason: if max > widest {
            format!("a {max}-level factor exceeds the largest column of the catalogue ({widest} levels)")
        } else {
            format!(
                "needs at least {dof} runs and no catalogue array (up to {}) has enough suitable columns",
                catalogue::list().last().map_or(String::new(), |e| e.name.clone())
            )
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_four_four_picks_l16_4_5_with_one_dummy() {
        let a = select(&[3, 4, 4]).expect("fits");
        assert_eq!(a.array.name(), "L16(4^5)");
        assert_eq!(a.dummy_count(), 1);
        assert!(a.dummy[0].is_some());
        assert_eq!(a.merge_count(), 0);
    }

    #[test]
    fn seven_three_level_factors_fit_l18_not_l27() {
        let a = select(&[3; 7]).expect("fits");
        assert_eq!(a.array.name(), "L18(2^1 3^7)");
        assert_eq!(a.dummy_count(), 0);
    }

    #[test]
    fn a_four_level_factor_with_two_level_factors_merges_in_l8() {
        let a = select(&[4, 2, 2, 2, 2]).expect("fits");
        assert_eq!(a.array.name(), "L8(2^7)");
        assert_eq!(a.merged[0], Some([0, 1, 2]));
        // 4^1 2^4 in 8 runs is saturated: 1 + 3 + 4 = 8.
        assert!(select(&[4, 2, 2, 2, 2, 2]).expect("fits").array.runs() > 8);
    }

    #[test]
    fn impossible_and_invalid_requests_fail() {
        assert!(matches!(
            select(&[10]),
            Err(DoeError::NoFittingArray { .. })
        ));
        assert!(matches!(
            select(&[3; 41]),
            Err(DoeError::NoFittingArray { .. })
        ));
        assert!(matches!(
            select(&[0, 3]),
            Err(DoeError::InvalidParameter { .. })
        ));
        assert!(matches!(
            select(&[]),
            Err(DoeError::InvalidParameter { .. })
        ));
    }

    #[test]
    fn a_dummy_column_reports_proportional_counts() {
        let a = select(&[2, 3, 3]).expect("fits");
        assert_eq!(a.array.name(), "L9(3^4)");
        let d = a.dummy[0].as_ref().expect("dummy for the 2-level factor");
        assert_eq!(d.multiplicity(), vec![2, 1]);
        let rows = a.design_rows();
        assert_eq!(rows.iter().filter(|r| r[0] == 0).count(), 6);
    }
}
