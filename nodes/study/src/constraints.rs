//! `[constraints]`: the limits an engineer checks beside W, held against
//! the design.
//!
//! Softer springs and dampers buy ride comfort with suspension travel and
//! wheel-load variation, so a robust design that only maximises the S/N of
//! W drifts to the soft corner of the box. Each limit here is an upper bound
//! on one output of a run; the design must keep it at every running
//! condition of the outer array (its worst case), with a margin for the
//! error of the output's surrogate.
//!
//! The defaults are for railopt's own model, whose outputs they name:
//!
//! | output | limit | where it comes from |
//! |---|---|---|
//! | `secondary_travel_max_mm` | 50 mm | typical clearance of a high-speed air spring to its emergency bump stop (30–50 mm), the upper end since the output includes the quasi-static deflection in curves; a design value, not a standard |
//! | `primary_travel_max_mm` | 15 mm | typical dynamic clearance of an axle-box spring to its stop (15–25 mm, the lower end); a design value |
//! | `wheel_unloading_max` | 0.6 | GB 5599-85, rate of wheel-load reduction ΔP/P ≤ 0.60 (0.65 the allowable); the same figure as the ΔQ/Q ≤ 0.6 of EN 14363's quasi-static test |
//!
//! An external model's outputs are its own, so it gets no default limits:
//! its study names them in `[constraints.limits]`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::study::{StudyError, invalid};

/// The default limits of railopt's own model: output, upper bound, source.
pub const BUILTIN_LIMITS: [(&str, f64, &str); 3] = [
    (
        "secondary_travel_max_mm",
        50.0,
        "typical clearance of a high-speed air spring to its bump stop (30–50 mm; the upper end, as curves add their quasi-static deflection)",
    ),
    (
        "primary_travel_max_mm",
        15.0,
        "typical dynamic clearance of an axle-box spring (15–25 mm)",
    ),
    (
        "wheel_unloading_max",
        0.6,
        "GB 5599-85 rate of wheel-load reduction ≤ 0.60 (as EN 14363's ΔQ/Q ≤ 0.6)",
    ),
];

/// Outputs of railopt's own model that a limit may name.
pub const BUILTIN_OUTPUTS: [&str; 5] = [
    "secondary_travel_max_mm",
    "primary_travel_max_mm",
    "wheel_unloading_max",
    "w_window_min",
    "w_window_max",
];

/// `[constraints]` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConstraintsConfig {
    /// Hold the design to the limits at all.
    pub enabled: bool,
    /// The margin below each limit that the surrogate's worst case must keep,
    /// as a share of the limit; the margin is never less than the largest
    /// hold-out error of that output's surrogate.
    pub margin_share: f64,
    /// A bound per output: a number or `{ max = … }` for an upper limit,
    /// `{ min = … }` for a lower one. Left out: the defaults of the
    /// built-in model ([`BUILTIN_LIMITS`]), none for an external model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<BTreeMap<String, LimitSpec>>,
}

/// One limit as written: an upper bound as a plain number, or a table with
/// one of `max` and `min`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LimitSpec {
    /// An upper bound.
    Max(f64),
    /// `{ max = … }` or `{ min = … }`.
    Bounds(LimitBounds),
}

/// The long form of a limit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitBounds {
    /// The largest value allowed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The smallest value allowed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
}

impl From<f64> for LimitSpec {
    fn from(max: f64) -> Self {
        Self::Max(max)
    }
}

impl Default for ConstraintsConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin_share: 0.05,
            limits: None,
        }
    }
}

/// One checked limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// The output it bounds.
    pub output: String,
    /// Its bound: the largest value allowed, or with `lower` the smallest
    /// (called `max` in files, as before lower limits existed).
    pub max: f64,
    /// Where the value comes from: the default's source, or the study config.
    pub source: String,
    /// A lower limit: the output must stay at or above the bound.
    #[serde(default, skip_serializing_if = "is_false")]
    pub lower: bool,
}

fn is_false(value: &bool) -> bool {
    !*value
}

/// +1 for an upper limit, −1 for a lower one (`lower`): a value times it
/// grows the nearer it comes to breaking the limit.
pub fn limit_sign(lower: bool) -> f64 {
    if lower { -1.0 } else { 1.0 }
}

impl Limit {
    /// See [`limit_sign`].
    pub fn sign(&self) -> f64 {
        limit_sign(self.lower)
    }
}

/// Checked constraints: the limits in output-name order and the margin share.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Constraints {
    /// The limits (empty: the design is unconstrained).
    pub limits: Vec<Limit>,
    /// Share of each limit kept as margin at least.
    pub margin_share: f64,
}

impl Constraints {
    /// The constrained output names, in order.
    pub fn outputs(&self) -> Vec<String> {
        self.limits
            .iter()
            .map(|limit| limit.output.clone())
            .collect()
    }
}

/// What a printed config adds so that it says which limits hold: nothing
/// where `config` sets `[constraints.limits]` itself (they are in its
/// text), else the limits `checked` from it as that table, so that the
/// printed config runs with the same limits, or a comment saying that none
/// hold and why.
pub fn limits_in_force_toml(
    config: &ConstraintsConfig,
    checked: &Constraints,
    builtin: bool,
) -> String {
    if config.enabled && config.limits.is_some() {
        return String::new();
    }
    let mut text = String::from("\n# The limits in force for this config");
    if !config.enabled {
        text.push_str(": none ([constraints] enabled = false).\n");
        return text;
    }
    if checked.limits.is_empty() {
        text.push_str(if builtin {
            ": none.\n"
        } else {
            ": none. An external model's outputs are its own: name them in\n# [constraints.limits], e.g. secondary_travel_max_mm = 45.0\n"
        });
        return text;
    }
    text.push_str(", the built-in model's defaults, written out:\n[constraints.limits]\n");
    for limit in &checked.limits {
        let bound = if limit.lower {
            format!("{{ min = {:?} }}", limit.max)
        } else {
            format!("{:?}", limit.max)
        };
        text.push_str(&format!(
            "{} = {bound}   # {}\n",
            limit.output, limit.source
        ));
    }
    text
}

impl ConstraintsConfig {
    /// Validates the section; `builtin` tells whether railopt's own model
    /// runs the jobs (its outputs are known, and it has default limits).
    pub fn check(&self, builtin: bool) -> Result<Constraints, StudyError> {
        if !(self.margin_share.is_finite() && (0.0..1.0).contains(&self.margin_share)) {
            return Err(invalid(
                "constraints.margin_share",
                format!("{} must be a share in [0, 1)", self.margin_share),
            ));
        }
        if !self.enabled {
            return Ok(Constraints {
                limits: Vec::new(),
                margin_share: self.margin_share,
            });
        }
        let defaults: BTreeMap<&str, (f64, &str)> = BUILTIN_LIMITS
            .iter()
            .map(|&(output, max, source)| (output, (max, source)))
            .collect();
        let written: BTreeMap<String, LimitSpec> = match &self.limits {
            Some(limits) => limits.clone(),
            None if builtin => defaults
                .iter()
                .map(|(output, (max, _))| ((*output).to_owned(), LimitSpec::Max(*max)))
                .collect(),
            None => BTreeMap::new(),
        };
        let mut limits = Vec::with_capacity(written.len());
        for (output, spec) in written {
            let field = format!("constraints.limits.{output}");
            let (max, lower) = match spec {
                LimitSpec::Max(max)
                | LimitSpec::Bounds(LimitBounds {
                    max: Some(max),
                    min: None,
                }) => (max, false),
                LimitSpec::Bounds(LimitBounds {
                    max: None,
                    min: Some(min),
                }) => (min, true),
                LimitSpec::Bounds(_) => {
                    return Err(invalid(
                        &field,
                        "give one bound: a number or { max = … } for an upper limit, { min = … } for a lower one",
                    ));
                }
            };
            if output == "w" {
                return Err(invalid(
                    &field,
                    "W is what the design optimises; bound it with [montecarlo] limit_w",
                ));
            }
            if builtin && !BUILTIN_OUTPUTS.contains(&output.as_str()) {
                return Err(invalid(
                    &field,
                    format!(
                        "the built-in model has no output `{output}`; it reports {}",
                        BUILTIN_OUTPUTS.join(", ")
                    ),
                ));
            }
            if !(max.is_finite() && max > 0.0) {
                return Err(invalid(&field, format!("{max} must be a positive number")));
            }
            let source = match defaults.get(output.as_str()) {
                Some((default, source)) if builtin && default.to_bits() == max.to_bits() => {
                    (*source).to_owned()
                }
                _ => "set in the study config".to_owned(),
            };
            limits.push(Limit {
                output,
                max,
                source,
                lower,
            });
        }
        Ok(Constraints {
            limits,
            margin_share: self.margin_share,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_model_gets_the_cited_defaults_and_an_external_one_none() {
        let builtin = ConstraintsConfig::default().check(true).expect("valid");
        assert_eq!(
            builtin.outputs(),
            vec![
                "primary_travel_max_mm",
                "secondary_travel_max_mm",
                "wheel_unloading_max"
            ]
        );
        for limit in &builtin.limits {
            let (_, max, source) = BUILTIN_LIMITS
                .iter()
                .find(|(output, ..)| *output == limit.output)
                .expect("a default");
            assert_eq!(limit.max, *max);
            assert_eq!(limit.source, *source);
        }
        let external = ConstraintsConfig::default().check(false).expect("valid");
        assert!(external.limits.is_empty());
    }

    #[test]
    fn a_changed_limit_is_the_configs_own_and_bad_limits_are_refused() {
        let mut config = ConstraintsConfig {
            limits: Some(BTreeMap::from([(
                "secondary_travel_max_mm".to_owned(),
                35.0.into(),
            )])),
            ..ConstraintsConfig::default()
        };
        let checked = config.check(true).expect("valid");
        assert_eq!(checked.limits.len(), 1);
        assert_eq!(checked.limits[0].source, "set in the study config");

        let refused = |config: &ConstraintsConfig, builtin: bool, needle: &str| {
            let error = config.check(builtin).expect_err("refused").to_string();
            assert!(error.contains(needle), "{error}");
        };
        config.limits = Some(BTreeMap::from([("body_roll_deg".to_owned(), 3.0.into())]));
        refused(&config, true, "has no output `body_roll_deg`");
        // The same name is fine for an external model, which reports its own.
        assert_eq!(config.check(false).expect("valid").limits.len(), 1);
        config.limits = Some(BTreeMap::from([(
            "wheel_unloading_max".to_owned(),
            (-0.1).into(),
        )]));
        refused(&config, true, "must be a positive number");
        config.limits = Some(BTreeMap::from([("w".to_owned(), 2.5.into())]));
        refused(&config, false, "limit_w");
        config.limits = None;
        config.margin_share = 1.0;
        refused(&config, true, "margin_share");
    }

    #[test]
    fn a_limit_is_a_number_or_one_bound_of_either_kind() {
        let config: ConstraintsConfig = toml::from_str(
            "[limits]\ncritical_speed_kmh = { min = 420.0 }\ntravel_mm = { max = 40.0 }\nyq = 0.8\n",
        )
        .expect("parses");
        let checked = config.check(false).expect("valid");
        let by_name = |name: &str| {
            checked
                .limits
                .iter()
                .find(|l| l.output == name)
                .expect("a limit")
                .clone()
        };
        assert!(by_name("critical_speed_kmh").lower);
        assert_eq!(by_name("critical_speed_kmh").max, 420.0);
        assert!(!by_name("travel_mm").lower && !by_name("yq").lower);
        // The limits in force, written out, read back the same.
        let written = limits_in_force_toml(
            &ConstraintsConfig {
                limits: None,
                ..config.clone()
            },
            &checked,
            true,
        );
        assert!(
            written.contains("critical_speed_kmh = { min = 420.0 }"),
            "{written}"
        );
        for bad in [
            "x = { min = 1.0, max = 2.0 }",
            "x = {}",
            "x = { least = 1.0 }",
        ] {
            let parsed = toml::from_str::<ConstraintsConfig>(&format!("[limits]\n{bad}\n"));
            if let Ok(config) = parsed {
                let error = config.check(false).expect_err("refused").to_string();
                assert!(error.contains("constraints.limits.x"), "{error}");
            }
        }
    }

    #[test]
    fn disabled_constraints_hold_nothing() {
        let config = ConstraintsConfig {
            enabled: false,
            ..ConstraintsConfig::default()
        };
        assert!(config.check(true).expect("valid").limits.is_empty());
    }
}
