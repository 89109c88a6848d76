//! Mixed-level assignments: dummy levels and column merging (Taguchi; Phadke,
//! *Quality Engineering Using Robust Design*, ch. 7).
//!
//! * **Dummy level.** An m-level factor placed in an n-level column (n > m)
//!   maps the n codes onto its m levels; some levels then occur more often than
//!   others. The array stays orthogonal in the proportional-frequency sense
//!   (see [`crate::oa::check_pairwise_proportional`]) but is no longer
//!   balanced: level means must be taken over unequal counts and the factor
//!   carries m − 1 degrees of freedom, not n − 1. [`DummyLevel`] records the
//!   mapping so that downstream statistics can do this.
//! * **Column merging.** Three 2-level columns a, b and c = a ⊕ b (their
//!   interaction column) together carry 3 degrees of freedom and can host a
//!   4-level factor with code 2·a + b. A column c outside {a, b, a ⊕ b} of a
//!   linear 2-level array is linearly independent of a and b, so (a, b, c) is
//!   uniform and the merged column stays orthogonal to c.

use crate::DoeError;
use crate::oa::OrthogonalArray;

/// How the codes of an n-level column map onto the levels of an m-level factor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DummyLevel {
    /// Levels of the column (n).
    pub column_levels: usize,
    /// Levels of the factor (m < n).
    pub factor_levels: usize,
    /// `map[code]` = factor level (0-based) for each column code.
    pub map: Vec<usize>,
}

impl DummyLevel {
    /// Default mapping `code mod m`: the lowest levels are repeated, and when m
    /// divides n the factor stays balanced.
    pub fn new(column_levels: usize, factor_levels: usize) -> Result<Self, DoeError> {
        Self::with_map(
            (0..column_levels)
                .map(|c| c % factor_levels.max(1))
                .collect(),
            factor_levels,
        )
    }

    /// Codes 0..m map to themselves; the extra codes m..n all map to `repeated`.
    pub fn repeating(
        column_levels: usize,
        factor_levels: usize,
        repeated: usize,
    ) -> Result<Self, DoeError> {
        if repeated >= factor_levels {
            return Err(DoeError::invalid(
                "repeated",
                repeated,
                format!("the factor has {factor_levels} levels"),
            ));
        }
        Self::with_map(
            (0..column_levels)
                .map(|c| if c < factor_levels { c } else { repeated })
                .collect(),
            factor_levels,
        )
    }

    /// An explicit mapping; every factor level must be hit and m < n.
    pub fn with_map(map: Vec<usize>, factor_levels: usize) -> Result<Self, DoeError> {
        let n = map.len();
        if factor_levels < 2 || factor_levels >= n {
            return Err(DoeError::invalid(
                "factor_levels",
                factor_levels,
                format!("a dummy level needs 2 ≤ m < n = {n}"),
            ));
        }
        if let Some(level) = (0..factor_levels).find(|l| !map.contains(l)) {
            return Err(DoeError::invalid(
                "map",
                format!("{map:?}"),
                format!("factor level {level} never occurs"),
            ));
        }
        if let Some(&bad) = map.iter().find(|&&l| l >= factor_levels) {
            return Err(DoeError::invalid(
                "map",
                format!("{map:?}"),
                format!("level {bad} ≥ {factor_levels}"),
            ));
        }
        Ok(Self {
            column_levels: n,
            factor_levels,
            map,
        })
    }

    /// The factor level of a column code (codes past the column wrap around).
    pub fn apply(&self, code: usize) -> usize {
        self.map[code % self.column_levels]
    }

    /// How many column codes map to each factor level (the relative weights of
    /// the level means).
    pub fn multiplicity(&self) -> Vec<usize> {
        let mut m = vec![0; self.factor_levels];
        for &l in &self.map {
            m[l] += 1;
        }
        m
    }

    /// The factor levels that occur more often than once per column cycle.
    pub fn repeated_levels(&self) -> Vec<usize> {
        self.multiplicity()
            .iter()
            .enumerate()
            .filter(|&(_, &c)| c > 1)
            .map(|(l, _)| l)
            .collect()
    }
}

/// The column of a 2-level array equal to a ⊕ b, if there is one.
pub fn interaction_column(array: &OrthogonalArray, a: usize, b: usize) -> Option<usize> {
    let lv = array.levels();
    if a == b || a >= lv.len() || b >= lv.len() || lv[a] != 2 || lv[b] != 2 {
        return None;
    }
    (0..lv.len()).find(|&c| {
        c != a && c != b && lv[c] == 2 && array.rows().iter().all(|r| r[c] == r[a] ^ r[b])
    })
}

/// The 4-level column 2·a + b built from 2-level columns a, b and their
/// interaction column, with the three source columns `[a, b, a ⊕ b]`.
pub fn merge_columns(
    array: &OrthogonalArray,
    a: usize,
    b: usize,
) -> Result<(Vec<usize>, [usize; 3]), DoeError> {
    let c = interaction_column(array, a, b).ok_or_else(|| {
        DoeError::invalid(
            "columns",
            format!("({a}, {b})"),
            format!(
                "{} has no 2-level interaction column for this pair",
                array.name()
            ),
        )
    })?;
    let codes = array.rows().iter().map(|r| 2 * r[a] + r[b]).collect();
    Ok((codes, [a, b, c]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalogue;
    use crate::oa::check_pairwise_proportional;

    #[test]
    fn default_dummy_map_wraps_and_records_repeats() {
        let d = DummyLevel::new(4, 3).expect("dummy");
        assert_eq!(d.map, vec![0, 1, 2, 0]);
        assert_eq!(d.multiplicity(), vec![2, 1, 1]);
        assert_eq!(d.repeated_levels(), vec![0]);
        let half = DummyLevel::repeating(4, 3, 1).expect("dummy");
        assert_eq!(half.map, vec![0, 1, 2, 1]);
        assert!(DummyLevel::new(3, 3).is_err());
        assert!(DummyLevel::with_map(vec![0, 0, 1, 1], 3).is_err());
    }

    #[test]
    fn merging_l8_columns_1_2_3_gives_a_balanced_4_level_column_orthogonal_to_the_rest() {
        let l8 = catalogue::get("L8").expect("L8");
        assert_eq!(interaction_column(&l8, 0, 1), Some(2));
        let (merged, used) = merge_columns(&l8, 0, 1).expect("merge");
        assert_eq!(used, [0, 1, 2]);
        let rows: Vec<Vec<usize>> = l8
            .rows()
            .iter()
            .zip(&merged)
            .map(|(r, &m)| vec![m, r[3], r[4], r[5], r[6]])
            .collect();
        let mut counts = [0; 4];
        for &m in &merged {
            counts[m] += 1;
        }
        assert_eq!(counts, [2; 4]);
        check_pairwise_proportional("L8 merged", &rows, &[4, 2, 2, 2, 2]).expect("orthogonal");
    }

    #[test]
    fn plackett_burman_l12_has_no_interaction_columns() {
        let l12 = catalogue::get("L12").expect("L12");
        assert!((0..11).all(|a| (0..11).all(|b| interaction_column(&l12, a, b).is_none())));
    }
}
