//! Factors with physical level tables, designs built on orthogonal arrays,
//! and crossed (inner × outer) designs for Taguchi's robust design.
//!
//! A [`Design`] maps the 0-based codes of its array columns to the levels of
//! its factors; each level carries a number in the factor's unit and, for
//! categorical levels such as load "no"/"half"/"full", a label. A
//! [`CrossedDesign`] evaluates every inner (control) run under every outer
//! (noise) run, as in Taguchi's parameter design; the S/N ratio of an inner
//! run is taken over its outer runs.
//!
//! The factor levels of a study (the paper's Tables 2 and 4 by default) live
//! in its config (`railopt_study::study`); this module builds designs from
//! any levels.

use serde::{Deserialize, Serialize};

use crate::DoeError;
use crate::catalogue;
use crate::mixed::DummyLevel;
use crate::select::{self, Assignment};

/// One level of a factor: its value in the factor's unit and an optional name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Level {
    /// Numeric value in the factor's unit (named levels carry one too).
    pub value: f64,
    /// Name of a categorical level, e.g. "half".
    pub label: Option<String>,
}

impl Level {
    /// A plain numeric level.
    pub fn number(value: f64) -> Self {
        Self { value, label: None }
    }

    /// A named level with its numeric value.
    pub fn named(label: &str, value: f64) -> Self {
        Self {
            value,
            label: Some(label.to_string()),
        }
    }

    /// The label if there is one, else the number.
    pub fn display(&self) -> String {
        self.label
            .clone()
            .unwrap_or_else(|| format!("{}", self.value))
    }
}

/// A factor: name, unit and its levels in code order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    /// Name used across the system ("kpz", "speed", ...).
    pub name: String,
    /// Unit of the level values.
    pub unit: String,
    /// The levels; code i means `levels[i]`.
    pub levels: Vec<Level>,
}

impl Factor {
    /// A factor with numeric levels.
    pub fn numeric(name: &str, unit: &str, values: &[f64]) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
            levels: values.iter().map(|&v| Level::number(v)).collect(),
        }
    }

    /// A factor with named levels, each with a numeric value.
    pub fn named(name: &str, unit: &str, levels: &[(&str, f64)]) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
            levels: levels.iter().map(|&(l, v)| Level::named(l, v)).collect(),
        }
    }

    /// Validates: a name, at least 2 levels, finite and distinct values.
    pub fn check(&self) -> Result<(), DoeError> {
        if self.name.trim().is_empty() {
            return Err(DoeError::invalid("factor.name", "\"\"", "empty name"));
        }
        if self.levels.len() < 2 {
            return Err(DoeError::invalid(
                "factor.levels",
                self.levels.len(),
                format!("factor {} needs at least 2 levels", self.name),
            ));
        }
        for (i, l) in self.levels.iter().enumerate() {
            if !l.value.is_finite() {
                return Err(DoeError::invalid(
                    "factor.levels",
                    l.value,
                    format!("factor {} level {} is not finite", self.name, i + 1),
                ));
            }
            if self.levels[..i].iter().any(|o| o.value == l.value) {
                return Err(DoeError::invalid(
                    "factor.levels",
                    l.value,
                    format!("factor {} repeats a level value", self.name),
                ));
            }
        }
        Ok(())
    }

    /// The smallest and largest level value: the factor's box for space-filling
    /// samples.
    pub fn range(&self) -> (f64, f64) {
        self.levels
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
                (lo.min(l.value), hi.max(l.value))
            })
    }
}

/// Factors assigned to an orthogonal array, with the run table.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    factors: Vec<Factor>,
    assignment: Assignment,
    runs: Vec<Vec<usize>>,
}

impl Design {
    /// Builds a design on the named catalogue array (factors assigned to its
    /// columns by [`select::assign`]) or, with `None`, on the smallest fitting
    /// catalogue array ([`select::select`]).
    pub fn new(factors: Vec<Factor>, array: Option<&str>) -> Result<Self, DoeError> {
        let levels = Self::checked_levels(&factors)?;
        let assignment = match array {
            Some(name) => select::assign(&catalogue::get(name)?, &levels)?,
            None => select::select(&levels)?,
        };
        Self::from_assignment(factors, assignment)
    }

    /// Builds a design putting factor i in column `columns[i]` of the named array.
    pub fn with_columns(
        factors: Vec<Factor>,
        array: &str,
        columns: &[usize],
    ) -> Result<Self, DoeError> {
        let levels = Self::checked_levels(&factors)?;
        let assignment = select::assign_columns(&catalogue::get(array)?, &levels, columns)?;
        Self::from_assignment(factors, assignment)
    }

    /// Builds a design from an explicit assignment (e.g. one whose dummy
    /// levels were changed with [`Assignment::set_dummy_repeat`]).
    pub fn from_assignment(factors: Vec<Factor>, assignment: Assignment) -> Result<Self, DoeError> {
        let levels = Self::checked_levels(&factors)?;
        if levels != assignment.levels {
            return Err(DoeError::invalid(
                "assignment",
                format!("{:?}", assignment.levels),
                format!("factors have levels {levels:?}"),
            ));
        }
        assignment.check()?;
        let runs = assignment.design_rows();
        Ok(Self {
            factors,
            assignment,
            runs,
        })
    }

    fn checked_levels(factors: &[Factor]) -> Result<Vec<usize>, DoeError> {
        if factors.is_empty() {
            return Err(DoeError::invalid("factors", "[]", "a design needs factors"));
        }
        for (i, f) in factors.iter().enumerate() {
            f.check()?;
            if factors[..i].iter().any(|g| g.name == f.name) {
                return Err(DoeError::invalid(
                    "factors",
                    &f.name,
                    "factor names must be unique",
                ));
            }
        }
        Ok(factors.iter().map(|f| f.levels.len()).collect())
    }

    /// The factors in column order of the run table.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// Index of the factor with this name.
    pub fn factor_index(&self, name: &str) -> Option<usize> {
        self.factors.iter().position(|f| f.name == name)
    }

    /// Runs: 0-based level index of every factor.
    pub fn runs(&self) -> &[Vec<usize>] {
        &self.runs
    }

    /// Number of runs.
    pub fn run_count(&self) -> usize {
        self.runs.len()
    }

    /// The level values of every factor in run `run` (empty if out of range).
    pub fn values(&self, run: usize) -> Vec<f64> {
        self.runs.get(run).map_or_else(Vec::new, |r| {
            r.iter()
                .zip(&self.factors)
                .map(|(&l, f)| f.levels[l].value)
                .collect()
        })
    }

    /// The levels (value and label) of every factor in run `run` (empty if out of range).
    pub fn levels_of_run(&self, run: usize) -> Vec<&Level> {
        self.runs.get(run).map_or_else(Vec::new, |r| {
            r.iter()
                .zip(&self.factors)
                .map(|(&l, f)| &f.levels[l])
                .collect()
        })
    }

    /// How many runs put factor `factor` at each of its levels (unequal after a
    /// dummy level; empty if out of range).
    pub fn level_counts(&self, factor: usize) -> Vec<usize> {
        let Some(f) = self.factors.get(factor) else {
            return Vec::new();
        };
        let mut counts = vec![0; f.levels.len()];
        for r in &self.runs {
            counts[r[factor]] += 1;
        }
        counts
    }

    /// Degrees of freedom of a factor: its level count − 1, whatever its column.
    pub fn degrees_of_freedom(&self, factor: usize) -> Option<usize> {
        self.factors.get(factor).map(|f| f.levels.len() - 1)
    }

    /// The dummy-level mapping of a factor, if its column has more levels.
    pub fn dummy(&self, factor: usize) -> Option<&DummyLevel> {
        self.assignment.dummy.get(factor).and_then(Option::as_ref)
    }

    /// Name of the catalogue array the design uses, e.g. "L16(4^5)".
    pub fn array_name(&self) -> &str {
        self.assignment.array.name()
    }

    /// The column assignment.
    pub fn assignment(&self) -> &Assignment {
        &self.assignment
    }

    /// The same design with every dummy level that repeats one level moved
    /// to the factor's middle level: a 3-level noise factor in a 4-level
    /// column then repeats its nominal level (load: no, half, full, half),
    /// so the noise sample stays centred on the nominal condition instead
    /// of leaning towards one extreme. Dummy mappings that repeat more than
    /// one level (a balanced `code mod m`) are kept.
    pub fn with_centred_dummies(self) -> Result<Self, DoeError> {
        let mut assignment = self.assignment.clone();
        for (f, dummy) in self.assignment.dummy.iter().enumerate() {
            if let Some(dummy) = dummy
                && dummy.column_levels == dummy.factor_levels + 1
            {
                assignment.set_dummy_repeat(f, (dummy.factor_levels - 1) / 2)?;
            }
        }
        Self::from_assignment(self.factors, assignment)
    }
}

/// One evaluation of a crossed design: inner run × outer run (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CrossedRun {
    /// Inner (control) run.
    pub inner: usize,
    /// Outer (noise) run.
    pub outer: usize,
}

/// Taguchi's crossed array: every inner run under every outer run.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossedDesign {
    /// Control factors.
    pub inner: Design,
    /// Noise factors.
    pub outer: Design,
}

impl CrossedDesign {
    /// Crosses two designs; their factor names must not overlap.
    pub fn new(inner: Design, outer: Design) -> Result<Self, DoeError> {
        if let Some(f) = inner
            .factors()
            .iter()
            .find(|f| outer.factor_index(&f.name).is_some())
        {
            return Err(DoeError::invalid(
                "factors",
                &f.name,
                "appears in both the inner and the outer design",
            ));
        }
        Ok(Self { inner, outer })
    }

    /// Number of evaluations: inner runs × outer runs.
    pub fn len(&self) -> usize {
        self.inner.run_count() * self.outer.run_count()
    }

    /// Whether there is nothing to evaluate (never, for valid designs).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every (inner, outer) combination, inner run slowest (the order of the
    /// cells of a Taguchi results table read row by row).
    pub fn combinations(&self) -> impl Iterator<Item = CrossedRun> + '_ {
        let outer = self.outer.run_count();
        (0..self.len()).map(move |k| CrossedRun {
            inner: k / outer,
            outer: k % outer,
        })
    }

    /// Inner factors followed by outer factors.
    pub fn factors(&self) -> Vec<&Factor> {
        self.inner
            .factors()
            .iter()
            .chain(self.outer.factors())
            .collect()
    }

    /// Values of the inner factors then the outer factors for one combination
    /// (empty if out of range).
    pub fn values(&self, run: CrossedRun) -> Vec<f64> {
        if run.inner >= self.inner.run_count() || run.outer >= self.outer.run_count() {
            return Vec::new();
        }
        let mut v = self.inner.values(run.inner);
        v.extend(self.outer.values(run.outer));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_factors_are_rejected() {
        let one = vec![Factor::numeric("x", "m", &[1.0])];
        assert!(Design::new(one, None).is_err());
        let dup = vec![
            Factor::numeric("x", "m", &[1.0, 2.0]),
            Factor::numeric("x", "m", &[1.0, 2.0]),
        ];
        assert!(Design::new(dup, None).is_err());
        let same = vec![Factor::numeric("x", "m", &[1.0, 1.0])];
        assert!(Design::new(same, None).is_err());
        let nan = vec![Factor::numeric("x", "m", &[1.0, f64::NAN])];
        assert!(Design::new(nan, None).is_err());
        let ok = vec![Factor::numeric("x", "m", &[1.0, 2.0])];
        assert!(matches!(
            Design::new(ok, Some("L99")),
            Err(DoeError::UnknownArray { .. })
        ));
    }
}
