//! Feasibility of a design against the study's limits beside W.
//!
//! A design keeps a limit when the output's worst case over the outer
//! array (every running condition the robust design considers) stays below
//! it: a suspension that bottoms out at full load and 300 km/h is no
//! answer, however good its mean. On the surrogate the worst case must stay
//! below the limit minus a margin, since the surrogate errs: the margin is
//! the configured share of the limit and never less than the largest error
//! the output's surrogate made on the hold-out points (its leave-one-out
//! error when there are none), nor than its largest shortfall on the
//! simulated crossed design when the study runs it: how far an inner run's
//! worst case on the surrogate fell below its simulated worst case. The
//! hold-out points lie in the training box; the crossed design spans the
//! robust-design box where the candidates are chosen and the surrogate may
//! extrapolate, and its worst cases are the very figures feasibility is
//! judged on (only a shortfall matters against an upper bound). So a point
//! feasible on the surrogate is likely feasible on the simulator, which
//! then confirms each candidate against the limit itself.

use railopt_study::constraints::Constraints;
use railopt_study::factors::FactorValues;
use railopt_surrogate::{RbfModel, Surrogates};
use serde::{Deserialize, Serialize};

use crate::AnalysisError;

/// One limit as the design holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignLimit {
    /// The output bounded.
    pub output: String,
    /// The limit.
    pub max: f64,
    /// Where the limit comes from.
    pub source: String,
    /// The largest error of the output's surrogate on points it was not
    /// fitted to (hold-out, else leave-one-out).
    pub surrogate_error: f64,
    /// Whether that error came from the hold-out points.
    pub error_from_holdout: bool,
    /// The largest amount by which an inner run's worst case on the
    /// surrogate fell below its simulated worst case over the crossed
    /// design, when the study simulates it.
    #[serde(default)]
    pub crossed_shortfall: Option<f64>,
    /// The margin kept inside the limit on the surrogate.
    pub margin: f64,
    /// A lower limit: `max` is the smallest value allowed.
    #[serde(default, skip_serializing_if = "is_false")]
    pub lower: bool,
}

fn is_false(value: &bool) -> bool {
    !*value
}

impl DesignLimit {
    /// What the surrogate's worst case must not pass: the limit less its
    /// margin (plus it, for a lower limit).
    pub fn surrogate_bound(&self) -> f64 {
        if self.lower {
            self.max + self.margin
        } else {
            self.max - self.margin
        }
    }

    /// +1 for an upper limit, −1 for a lower one (see
    /// [`railopt_study::constraints::limit_sign`]).
    pub fn sign(&self) -> f64 {
        railopt_study::constraints::limit_sign(self.lower)
    }

    /// The worst of `values` for this limit: the largest, or for a lower
    /// limit the smallest. A NaN among them makes the worst NaN: a missing
    /// value cannot be confirmed.
    pub fn worst_of(&self, values: impl IntoIterator<Item = f64>) -> f64 {
        let sign = self.sign();
        sign * values.into_iter().fold(f64::NEG_INFINITY, |a, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(sign * b)
            }
        })
    }

    /// How far `value` lies past `bound`, as a share of the limit: > 0
    /// breaks it.
    pub fn excess(&self, value: f64, bound: f64) -> f64 {
        self.sign() * (value - bound) / self.max.abs()
    }

    /// The relation the limit holds its output to, as the report writes it.
    pub fn relation(&self) -> &'static str {
        if self.lower { "≥" } else { "≤" }
    }
}

/// The limits of `constraints` with their margins from the surrogates'
/// errors; `crossed_shortfall(output)` is the surrogate's largest worst-case
/// shortfall on the simulated crossed design, if the study has one.
pub fn design_limits(
    constraints: &Constraints,
    surrogates: &Surrogates,
    crossed_shortfall: impl Fn(&str) -> Option<f64>,
) -> Result<Vec<DesignLimit>, AnalysisError> {
    constraints
        .limits
        .iter()
        .map(|limit| {
            let crossed = crossed_shortfall(&limit.output);
            let model = surrogate_of(surrogates, &limit.output)?;
            let (surrogate_error, error_from_holdout) = match &model.metrics.holdout {
                Some(holdout) => (holdout.max_abs, true),
                None => (model.metrics.loo_max_abs, false),
            };
            Ok(DesignLimit {
                output: limit.output.clone(),
                max: limit.max,
                source: limit.source.clone(),
                surrogate_error,
                error_from_holdout,
                crossed_shortfall: crossed,
                margin: (constraints.margin_share * limit.max.abs())
                    .max(surrogate_error)
                    .max(crossed.unwrap_or(0.0)),
                lower: limit.lower,
            })
        })
        .collect()
}

/// The surrogate of a constrained output.
pub fn surrogate_of<'a>(
    surrogates: &'a Surrogates,
    output: &str,
) -> Result<&'a RbfModel, AnalysisError> {
    surrogates
        .output(output)
        .ok_or_else(|| AnalysisError::Study {
            reason: format!("the fitter sent no surrogate of the constrained output `{output}`"),
        })
}

/// By how much a design's worst cases exceed their bounds, as the largest
/// share of its limit: ≤ 0 when every limit is kept. `bound` gives the
/// bound of each limit (the surrogate's or the limit itself).
pub fn excess(limits: &[DesignLimit], worst: &[f64], bound: impl Fn(&DesignLimit) -> f64) -> f64 {
    limits
        .iter()
        .zip(worst)
        .map(|(limit, &value)| limit.excess(value, bound(limit)))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// How far past its bound, as a share of the limit, a worst case still
/// counts as kept: the constrained search's own tolerance, which ends on
/// the bound to within round-off.
pub const TOLERANCE: f64 = 1e-9;

/// Whether the worst cases keep every surrogate bound (to [`TOLERANCE`]).
pub fn surrogate_feasible(limits: &[DesignLimit], worst: &[f64]) -> bool {
    limits.is_empty() || excess(limits, worst, DesignLimit::surrogate_bound) <= TOLERANCE
}

/// Where a control factor of the continuous optimum sits in the box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoxPosition {
    /// On the lower bound.
    Lower,
    /// Strictly inside.
    Inside,
    /// On the upper bound.
    Upper,
}

/// Where `value` sits in `(lo, hi)`, to a millionth of the span.
pub fn box_position(value: f64, (lo, hi): (f64, f64)) -> BoxPosition {
    let tolerance = 1e-6 * (hi - lo).abs();
    if (value - lo).abs() <= tolerance {
        BoxPosition::Lower
    } else if (value - hi).abs() <= tolerance {
        BoxPosition::Upper
    } else {
        BoxPosition::Inside
    }
}

/// One control factor at the continuous optimum, with and without the limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactorPosition {
    /// Factor name.
    pub factor: String,
    /// Its value at the constrained optimum.
    pub value: f64,
    /// Where that sits in the box.
    pub position: BoxPosition,
    /// Its value at the unconstrained optimum.
    pub unconstrained: f64,
    /// Where that sits.
    pub unconstrained_position: BoxPosition,
}

/// What decides the continuous optimum: the limits it presses against and
/// the bounds of the box it sits on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Binding {
    /// Limits whose surrogate worst case is within 0.1 % of the limit of
    /// its bound at the optimum.
    pub active_limits: Vec<String>,
    /// The control factors.
    pub factors: Vec<FactorPosition>,
    /// S/N of the unconstrained optimum on the surrogate.
    pub unconstrained_sn: f64,
    /// The constrained optimum's S/N.
    pub sn: f64,
}

impl Binding {
    /// Factors that the limits moved off a bound into the box.
    pub fn moved_inside(&self) -> Vec<&FactorPosition> {
        self.factors
            .iter()
            .filter(|f| {
                f.position == BoxPosition::Inside && f.unconstrained_position != BoxPosition::Inside
            })
            .collect()
    }

    /// Factors on a bound of the box at the constrained optimum.
    pub fn on_bounds(&self) -> Vec<&FactorPosition> {
        self.factors
            .iter()
            .filter(|f| f.position != BoxPosition::Inside)
            .collect()
    }
}

/// Whether a limit presses on a design: its worst case within 0.1 % of the
/// limit of the surrogate bound.
pub fn is_active(limit: &DesignLimit, worst: f64) -> bool {
    limit.excess(worst, limit.surrogate_bound()) >= -1e-3
}

/// A choice the limits refused, and what replaced it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefusedChoice {
    /// The candidate's name.
    pub candidate: String,
    /// The design the unconstrained rule would have chosen, by control
    /// factor (`suspension` in the file).
    #[serde(rename = "suspension")]
    pub control: FactorValues,
    /// Its S/N on the surrogate.
    pub sn: f64,
    /// The limits its worst case breaks on the surrogate.
    pub breaks: Vec<String>,
}

/// The constrained robust design on the surrogate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LimitsOutcome {
    /// The limits with their margins.
    pub limits: Vec<DesignLimit>,
    /// Surrogate worst case per inner run (rows) and limit (columns).
    pub inner_worst: Vec<Vec<f64>>,
    /// Whether each inner run keeps every surrogate bound.
    pub inner_feasible: Vec<bool>,
    /// Surrogate worst case per candidate (decision order) and limit.
    pub candidate_worst: Vec<Vec<f64>>,
    /// Unconstrained choices the limits refused.
    pub refused: Vec<RefusedChoice>,
    /// What decides the continuous optimum, when there is one.
    pub binding: Option<Binding>,
}

impl LimitsOutcome {
    /// The limit nearest to binding over the candidates (largest worst
    /// case as a share of its surrogate bound): the one the trade-off
    /// figure is drawn against.
    pub fn closest_limit(&self) -> Option<usize> {
        (0..self.limits.len()).max_by(|&a, &b| {
            let share = |k: usize| {
                let limit = &self.limits[k];
                let bound = limit.surrogate_bound();
                self.candidate_worst
                    .iter()
                    .map(|worst| {
                        if limit.lower {
                            bound / worst[k]
                        } else {
                            worst[k] / bound
                        }
                    })
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            share(a).total_cmp(&share(b))
        })
    }
}

/// The simulator's confirmation of the limits at the validation conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LimitConfirmation {
    /// Parameter sets: `initial`, then the candidates in decision order.
    pub sets: Vec<String>,
    /// Simulated worst case per set (rows) and limit (columns); NaN when a
    /// run failed or did not report the output.
    pub worst: Vec<Vec<f64>>,
    /// Whether each set keeps every limit itself (not the surrogate bound).
    pub feasible: Vec<bool>,
    /// Validation conditions the worst cases are taken over.
    pub conditions: usize,
}

impl LimitConfirmation {
    /// From the simulated outputs of each set at each validation condition:
    /// `values[set][condition][limit]`.
    pub fn new(limits: &[DesignLimit], sets: Vec<String>, values: &[Vec<Vec<f64>>]) -> Self {
        let worst: Vec<Vec<f64>> = values
            .iter()
            .map(|runs| {
                limits
                    .iter()
                    .enumerate()
                    .map(|(k, limit)| limit.worst_of(runs.iter().map(|run| run[k])))
                    .collect()
            })
            .collect();
        let feasible = worst
            .iter()
            .map(|w| {
                w.iter().all(|v| v.is_finite())
                    && (limits.is_empty() || excess(limits, w, |limit| limit.max) <= 0.0)
            })
            .collect();
        Self {
            sets,
            worst,
            feasible,
            conditions: values.first().map_or(0, Vec::len),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use railopt_study::constraints::Limit;
    use railopt_surrogate::{FitOptions, OutputSurrogate, fit};

    fn limit(max: f64, margin: f64) -> DesignLimit {
        DesignLimit {
            lower: false,
            output: format!("out{max}"),
            max,
            source: String::new(),
            surrogate_error: 0.0,
            error_from_holdout: false,
            crossed_shortfall: None,
            margin,
        }
    }

    #[test]
    fn the_margin_is_the_share_or_the_surrogates_hold_out_error_whichever_is_larger() {
        let points: Vec<Vec<f64>> = (0..12)
            .map(|i| vec![f64::from(i % 4) / 3.0, f64::from(i / 4) / 2.0])
            .collect();
        let smooth: Vec<f64> = points.iter().map(|p| 10.0 + p[0] + p[1]).collect();
        let rough: Vec<f64> = points
            .iter()
            .map(|p| 10.0 + 3.0 * (9.0 * p[0]).sin() * (7.0 * p[1]).cos())
            .collect();
        let model = |values: &[f64], holdout: bool| {
            let m = fit(&points, values, None, &FitOptions::default()).expect("fits");
            if !holdout {
                return m;
            }
            let probe: Vec<Vec<f64>> = vec![vec![0.5, 0.25], vec![0.2, 0.8]];
            let truth: Vec<f64> = probe
                .iter()
                .map(|p| 10.0 + 3.0 * (9.0 * p[0]).sin() * (7.0 * p[1]).cos())
                .collect();
            let metrics = m.holdout(&probe, &truth).expect("hold-out");
            m.with_holdout(metrics)
        };
        let surrogates = Surrogates {
            w: model(&smooth, false),
            outputs: vec![
                OutputSurrogate {
                    output: "smooth".into(),
                    model: model(&smooth, false),
                },
                OutputSurrogate {
                    output: "rough".into(),
                    model: model(&rough, true),
                },
            ],
        };
        let constraints = Constraints {
            limits: ["rough", "smooth"]
                .iter()
                .map(|output| Limit {
                    lower: false,
                    output: (*output).into(),
                    max: 12.0,
                    source: "test".into(),
                })
                .collect(),
            margin_share: 0.05,
        };
        let limits = design_limits(&constraints, &surrogates, |_| None).expect("limits");
        let rough_error = surrogates.outputs[1]
            .model
            .metrics
            .holdout
            .as_ref()
            .expect("hold-out")
            .max_abs;
        assert!(
            rough_error > 0.6,
            "the rough output is hard to fit: {rough_error}"
        );
        assert_eq!(limits[0].margin, rough_error);
        assert!(limits[0].error_from_holdout);
        // The smooth output is fitted almost exactly: the share decides.
        assert!(limits[1].surrogate_error < 0.6);
        assert!(!limits[1].error_from_holdout);
        assert_eq!(limits[1].margin, 0.05 * 12.0);
        assert!((limits[1].surrogate_bound() - 11.4).abs() < 1e-12);

        let missing = Constraints {
            limits: vec![Limit {
                lower: false,
                output: "absent".into(),
                max: 1.0,
                source: String::new(),
            }],
            margin_share: 0.0,
        };
        assert!(design_limits(&missing, &surrogates, |_| None).is_err());
        // The crossed design's error raises the margin when it is larger.
        let crossed = design_limits(&constraints, &surrogates, |output| {
            (output == "smooth").then_some(1.5)
        })
        .expect("limits");
        assert_eq!(crossed[1].margin, 1.5);
        assert_eq!(crossed[0].margin, rough_error.max(0.6));
    }

    #[test]
    fn excess_is_the_largest_share_of_a_limit_beyond_its_bound() {
        let limits = [limit(40.0, 2.0), limit(0.6, 0.03)];
        // 39 mm against a 38 mm bound: 1/40; 0.5 against 0.57: inside.
        let e = excess(&limits, &[39.0, 0.5], DesignLimit::surrogate_bound);
        assert!((e - 1.0 / 40.0).abs() < 1e-12);
        assert!(!surrogate_feasible(&limits, &[39.0, 0.5]));
        assert!(surrogate_feasible(&limits, &[38.0, 0.57]));
        // Within the search's tolerance of the bound still counts as kept.
        assert!(surrogate_feasible(
            &limits,
            &[38.0 + 0.5 * TOLERANCE * 40.0, 0.57]
        ));
        assert!(!surrogate_feasible(
            &limits,
            &[38.0 + 2.0 * TOLERANCE * 40.0, 0.57]
        ));
        // Against the limit itself, 39 mm is kept.
        assert!(excess(&limits, &[39.0, 0.5], |l| l.max) < 0.0);
        assert!(surrogate_feasible(&[], &[]));
    }

    #[test]
    fn the_confirmation_takes_the_worst_condition_and_the_limit_itself() {
        let limits = [limit(40.0, 5.0), limit(0.6, 0.05)];
        let values = vec![
            // Initial: 41 mm at the second condition breaks the limit.
            vec![vec![30.0, 0.3], vec![41.0, 0.2]],
            // Candidate: 39 mm is beyond the surrogate bound but within the limit.
            vec![vec![39.0, 0.59], vec![20.0, 0.1]],
            // A run without the output cannot confirm anything.
            vec![vec![10.0, f64::NAN], vec![10.0, 0.1]],
        ];
        let confirmation = LimitConfirmation::new(
            &limits,
            vec!["initial".into(), "a".into(), "b".into()],
            &values,
        );
        assert_eq!(confirmation.worst[0], vec![41.0, 0.3]);
        assert_eq!(confirmation.worst[1], vec![39.0, 0.59]);
        assert!(confirmation.worst[2][1].is_nan());
        assert_eq!(confirmation.feasible, vec![false, true, false]);
        assert_eq!(confirmation.conditions, 2);
    }

    #[test]
    fn positions_in_the_box_and_what_moved_inside() {
        assert_eq!(box_position(107.8, (107.8, 200.2)), BoxPosition::Lower);
        assert_eq!(box_position(200.2, (107.8, 200.2)), BoxPosition::Upper);
        assert_eq!(box_position(150.0, (107.8, 200.2)), BoxPosition::Inside);
        let binding = Binding {
            active_limits: vec!["travel".into()],
            factors: vec![
                FactorPosition {
                    factor: "ksz".into(),
                    value: 150.0,
                    position: BoxPosition::Inside,
                    unconstrained: 107.8,
                    unconstrained_position: BoxPosition::Lower,
                },
                FactorPosition {
                    factor: "kpz".into(),
                    value: 700.0,
                    position: BoxPosition::Lower,
                    unconstrained: 700.0,
                    unconstrained_position: BoxPosition::Lower,
                },
            ],
            unconstrained_sn: -7.0,
            sn: -7.5,
        };
        let moved: Vec<&str> = binding
            .moved_inside()
            .iter()
            .map(|f| f.factor.as_str())
            .collect();
        assert_eq!(moved, vec!["ksz"]);
        let on: Vec<&str> = binding
            .on_bounds()
            .iter()
            .map(|f| f.factor.as_str())
            .collect();
        assert_eq!(on, vec!["kpz"]);
        let l = limit(40.0, 2.0);
        assert!(is_active(&l, 37.97));
        assert!(!is_active(&l, 37.9));
    }
}
