//! The one conversion between a robust-design [`Decision`] and its wire
//! form ([`DecisionWire`]): the analyzer encodes it, the planner decodes it;
//! and the [`study_stage`] code of a job's [`Stage`] for the progress
//! broadcast.

use crate::{
    CONTROL_CAPACITY, CandidateWire, DECISION_CAPACITY, DecisionWire, MessageError, study_stage,
    text_of, wire_text,
};

use railopt_study::factors::MAX_CONTROL_FACTORS;
use railopt_study::study::{Candidate, Decision, MAX_CANDIDATES, ParamSet, Stage};

// Every decision the study may make must fit the wire.
const _: () = assert!(MAX_CANDIDATES <= DECISION_CAPACITY);
const _: () = assert!(MAX_CONTROL_FACTORS <= CONTROL_CAPACITY);

/// The wire form of a decision; more candidates than the wire holds is an
/// error, never a cut.
pub fn encode_decision(decision: &Decision) -> Result<DecisionWire, MessageError> {
    if decision.candidates.len() > DECISION_CAPACITY {
        return Err(MessageError::Capacity {
            field: "decision.candidates",
            reason: format!(
                "{} candidates, at most {DECISION_CAPACITY}",
                decision.candidates.len()
            ),
        });
    }
    let empty = CandidateWire {
        name: Default::default(),
        len: 0,
        reserved: 0,
        control: [0.0; CONTROL_CAPACITY],
    };
    let mut wire = DecisionWire {
        len: decision.candidates.len() as u32,
        reserved: 0,
        candidates: [empty; DECISION_CAPACITY],
    };
    for (slot, c) in wire.candidates.iter_mut().zip(&decision.candidates) {
        if c.control.len() > CONTROL_CAPACITY {
            return Err(MessageError::Capacity {
                field: "decision.candidates.control",
                reason: format!(
                    "{} control values, at most {CONTROL_CAPACITY}",
                    c.control.len()
                ),
            });
        }
        slot.name = wire_text(&c.name);
        slot.len = c.control.len() as u32;
        slot.control[..c.control.len()].copy_from_slice(&c.control);
    }
    Ok(wire)
}

/// The decision a wire message carries; a length beyond the wire's room (a
/// corrupt or foreign peer) is an error.
pub fn decode_decision(wire: &DecisionWire) -> Result<Decision, MessageError> {
    let len = usize::try_from(wire.len).unwrap_or(usize::MAX);
    if len > DECISION_CAPACITY {
        return Err(MessageError::Capacity {
            field: "decision.len",
            reason: format!("{len} candidates, the wire holds {DECISION_CAPACITY}"),
        });
    }
    let candidates = wire.candidates[..len]
        .iter()
        .map(|c| {
            let values = usize::try_from(c.len).unwrap_or(usize::MAX);
            let control = c
                .control
                .get(..values)
                .ok_or_else(|| MessageError::Capacity {
                    field: "decision.candidates.len",
                    reason: format!("{values} control values, the wire holds {CONTROL_CAPACITY}"),
                })?;
            Ok(Candidate {
                name: text_of(&c.name),
                control: control.to_vec(),
            })
        })
        .collect::<Result<_, MessageError>>()?;
    Ok(Decision { candidates })
}

/// The [`study_stage`] code of a job's stage: the validation runs of the
/// initial suspension and those of the candidates are told apart, so the
/// stage alone says which phase runs.
pub fn stage_code(stage: &Stage) -> u32 {
    match stage {
        Stage::Training { .. } => study_stage::TRAINING,
        Stage::Holdout { .. } => study_stage::HOLDOUT,
        Stage::Truth { .. } => study_stage::TRUTH_CHECK,
        Stage::Validation { set, .. } | Stage::Extra { set, .. } | Stage::Sweep { set, .. } => {
            match set {
                ParamSet::Initial => study_stage::VALIDATION,
                ParamSet::Candidate(_) => study_stage::CANDIDATE_VALIDATION,
            }
        }
        Stage::MonteCarlo { .. } => study_stage::MONTE_CARLO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decision_round_trips_and_an_oversized_one_is_refused() {
        let candidate = |name: &str, k: f64| Candidate {
            name: name.to_owned(),
            control: vec![700.0 + k, 17.5 + k, 107.8 + k, 28.0 + k],
        };
        let decision = Decision {
            candidates: vec![candidate("best-run", 0.0), candidate("main-effects", 0.5)],
        };
        let wire = encode_decision(&decision).expect("fits");
        assert_eq!(decode_decision(&wire).expect("decodes"), decision);
        let too_many = Decision {
            candidates: (0..=DECISION_CAPACITY)
                .map(|k| candidate("c", k as f64))
                .collect(),
        };
        assert!(encode_decision(&too_many).is_err());
        let mut corrupt = wire;
        corrupt.len = DECISION_CAPACITY as u32 + 1;
        assert!(decode_decision(&corrupt).is_err());
        let mut corrupt = wire;
        corrupt.candidates[1].len = CONTROL_CAPACITY as u32 + 1;
        assert!(decode_decision(&corrupt).is_err());
        let full = Decision {
            candidates: vec![Candidate {
                name: "sixteen".into(),
                control: (0..CONTROL_CAPACITY).map(|k| k as f64 + 0.25).collect(),
            }],
        };
        let wire = encode_decision(&full).expect("fits");
        assert_eq!(decode_decision(&wire).expect("decodes"), full);
        let over = Decision {
            candidates: vec![Candidate {
                name: "seventeen".into(),
                control: vec![1.0; CONTROL_CAPACITY + 1],
            }],
        };
        assert!(encode_decision(&over).is_err());
    }

    /// The stage codes of a plan's jobs in id order, runs of one code
    /// folded.
    fn stages(jobs: &[railopt_study::study::Job]) -> Vec<u32> {
        let mut codes: Vec<u32> = jobs.iter().map(|job| stage_code(&job.stage)).collect();
        codes.dedup();
        codes
    }

    #[test]
    fn jobs_go_through_the_stages_in_the_order_progress_reports_them() {
        let plan = railopt_study::study::StudyConfig::default()
            .check()
            .expect("valid");
        use study_stage::*;
        assert_eq!(
            stages(&plan.phase_one()),
            [TRAINING, HOLDOUT, TRUTH_CHECK, VALIDATION]
        );
        let candidate = |run: usize| Candidate {
            name: format!("run-{run}"),
            control: plan.inner_control(run),
        };
        let decision = Decision {
            candidates: vec![candidate(0), candidate(1)],
        };
        let two = plan.phase_two(&decision).expect("plans").jobs(&plan);
        assert_eq!(stages(&two), [CANDIDATE_VALIDATION, MONTE_CARLO]);
        for code in [
            TRAINING,
            VALIDATION,
            DECISION,
            CANDIDATE_VALIDATION,
            REPORT,
            MONTE_CARLO,
        ] {
            assert!(name(code).is_some(), "code {code} has a name");
        }
        assert_eq!(name(NAMES.len() as u32), None);
    }
}
