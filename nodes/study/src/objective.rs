//! `[objective]`: the response the robust design optimises, which way its
//! signal-to-noise ratio counts, and for a nominal goal the target.
//!
//! The default is the paper's: the ride index `w`, smaller is better. Any
//! output the model reports may be the objective (the built-in model's are
//! checked before any run; an external model's on its first result).
//!
//! A nominal goal with a target counts the deviation from it: the S/N is
//! Taguchi's −10 log₁₀ of the mean squared deviation, −10 log₁₀ mean (y −
//! m)², which is the smaller-is-better ratio of y − m. Without a target
//! (the legacy `robust.goal = "nominal"`) it is Taguchi's first nominal
//! ratio, 10 log₁₀ (ȳ² / s²).

use railopt_simulator::ModelOutputs;
use serde::{Deserialize, Serialize};

use crate::goal::Goal;
use crate::study::{StudyError, invalid};

/// `[objective]` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectiveConfig {
    /// The output optimised: any output the model reports.
    pub output: String,
    /// Which way its S/N counts; left out, `robust.goal` (smaller).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<Goal>,
    /// The target of a nominal goal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<f64>,
}

impl Default for ObjectiveConfig {
    fn default() -> Self {
        Self {
            output: "w".to_owned(),
            goal: None,
            target: None,
        }
    }
}

/// The checked objective.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// The output optimised.
    pub output: String,
    /// Which way its S/N counts.
    pub goal: Goal,
    /// The target of a nominal goal.
    pub target: Option<f64>,
}

impl Default for Objective {
    fn default() -> Self {
        Self {
            output: "w".to_owned(),
            goal: Goal::Smaller,
            target: None,
        }
    }
}

impl ObjectiveConfig {
    /// Checks the section against `robust_goal` (the goal's older place)
    /// and, where the model's outputs are known (`known`), the output.
    pub fn check(
        &self,
        robust_goal: Goal,
        known: Option<&[&str]>,
    ) -> Result<Objective, StudyError> {
        let output = self.output.as_str();
        if output.is_empty()
            || !output
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return Err(invalid(
                "objective.output",
                format!("`{output}`: an output's name is letters, digits and `_`"),
            ));
        }
        if let Some(known) = known
            && !known.contains(&output)
        {
            return Err(invalid(
                "objective.output",
                format!(
                    "the model reports no output `{output}`; it reports {}",
                    known.join(", ")
                ),
            ));
        }
        let goal = match self.goal {
            Some(goal) if robust_goal != Goal::default() && goal != robust_goal => {
                return Err(invalid(
                    "objective.goal",
                    format!("is {goal}, and robust.goal says {robust_goal}: write one of them"),
                ));
            }
            Some(goal) => goal,
            None => robust_goal,
        };
        match (goal, self.target) {
            (Goal::Nominal, None) if self.goal.is_some() => {
                return Err(invalid(
                    "objective.target",
                    "a nominal goal needs the target the output should meet",
                ));
            }
            (Goal::Nominal, Some(target)) if !target.is_finite() => {
                return Err(invalid(
                    "objective.target",
                    format!("{target} is not finite"),
                ));
            }
            (Goal::Smaller | Goal::Larger, Some(_)) => {
                return Err(invalid(
                    "objective.target",
                    format!("a target needs goal = \"nominal\", not \"{goal}\""),
                ));
            }
            _ => {}
        }
        Ok(Objective {
            output: self.output.clone(),
            goal,
            target: self.target,
        })
    }
}

impl Objective {
    /// Whether the objective is the ride index W (the paper's).
    pub fn is_w(&self) -> bool {
        self.output == "w"
    }

    /// The objective's value in a run's outputs.
    pub fn value(&self, outputs: &ModelOutputs) -> Option<f64> {
        outputs.value(&self.output)
    }

    /// The goal the S/N of [`Self::sn_values`] is computed with.
    pub fn sn_goal(&self) -> Goal {
        if self.target.is_some() {
            Goal::Smaller
        } else {
            self.goal
        }
    }

    /// The values the S/N is computed from: the objective's, or their
    /// deviations from the target.
    pub fn sn_values(&self, values: &[f64]) -> Vec<f64> {
        match self.target {
            Some(target) => values.iter().map(|y| y - target).collect(),
            None => values.to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(text: &str, robust: Goal) -> Result<Objective, StudyError> {
        toml::from_str::<ObjectiveConfig>(text)
            .map_err(|e| invalid("objective", e.to_string()))?
            .check(robust, Some(&["w", "wy", "y_q"]))
    }

    #[test]
    fn the_default_is_w_smaller_is_better() {
        let objective = check("", Goal::Smaller).expect("valid");
        assert_eq!(objective, Objective::default());
        assert!(objective.is_w());
        let legacy = check("", Goal::Larger).expect("valid");
        assert_eq!(legacy.goal, Goal::Larger);
    }

    #[test]
    fn a_target_turns_the_values_into_deviations() {
        let objective = check(
            "output = \"wy\"\ngoal = \"nominal\"\ntarget = 2.0",
            Goal::Smaller,
        )
        .expect("valid");
        assert_eq!(objective.sn_goal(), Goal::Smaller);
        assert_eq!(objective.sn_values(&[1.5, 2.5, 2.0]), [-0.5, 0.5, 0.0]);
        let outputs = ModelOutputs {
            w: 1.0,
            extra: [("wy".to_owned(), 2.25)].into_iter().collect(),
        };
        assert_eq!(objective.value(&outputs), Some(2.25));
    }

    #[test]
    fn bad_objectives_are_refused_naming_the_field() {
        let refused = |text: &str, robust: Goal, field: &str, words: &str| {
            let error = check(text, robust).expect_err("refused").to_string();
            assert!(error.contains(field) && error.contains(words), "{error}");
        };
        refused(
            "output = \"lateral\"",
            Goal::Smaller,
            "objective.output",
            "wy",
        );
        refused(
            "goal = \"nominal\"",
            Goal::Smaller,
            "objective.target",
            "target",
        );
        refused(
            "goal = \"larger\"\ntarget = 1.0",
            Goal::Smaller,
            "objective.target",
            "nominal",
        );
        refused(
            "goal = \"smaller\"",
            Goal::Larger,
            "objective.goal",
            "robust.goal",
        );
        refused(
            "output = \"a b\"",
            Goal::Smaller,
            "objective.output",
            "letters",
        );
    }
}
