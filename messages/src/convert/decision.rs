//! The one conversion between a robust-design [`Decision`] and its wire
//! form ([`DecisionWire`]): the analyzer encodes it, the planner decodes it;
//! and the [`study_stage`] code of a job's [`Stage`] for the progress
//! broadcast.

use crate::{
    CandidateWire, DECISION_CAPACITY, DecisionWire, MessageError, study_stage, text_of, wire_text,
};
use railopt_simulator::Suspension;

use railopt_study::study::{Candidate, Decision, MAX_CANDIDATES, ParamSet, Stage};

// Every decision the study may make must fit the wire.
const _: () = assert!(MAX_CANDIDATES <= DECISION_CAPACITY);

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
        kpz_kn_per_m: 0.0,
        cpz_kns_per_m: 0.0,
        ksz_kn_per_m: 0.0,
        csz_kns_per_m: 0.0,
    };
    let mut wire = DecisionWire {
        len: decision.candidates.len() as u32,
        reserved: 0,
        candidates: [empty; DECISION_CAPACITY],
    };
    for (slot, c) in wire.candidates.iter_mut().zip(&decision.candidates) {
        let [kpz, cpz, ksz, csz] = c.suspension.values();
        *slot = CandidateWire {
            name: wire_text(&c.name),
            kpz_kn_per_m: kpz,
            cpz_kns_per_m: cpz,
            ksz_kn_per_m: ksz,
            csz_kns_per_m: csz,
        };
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
    Ok(Decision {
        candidates: wire.candidates[..len]
            .iter()
            .map(|c| Candidate {
                name: text_of(&c.name),
                suspension: Suspension::from_values([
                    c.kpz_kn_per_m,
                    c.cpz_kns_per_m,
                    c.ksz_kn_per_m,
                    c.csz_kns_per_m,
                ]),
            })
            .collect(),
    })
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
            suspension: Suspension::from_values([700.0 + k, 17.5 + k, 107.8 + k, 28.0 + k]),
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
            suspension: plan.inner_suspension(run),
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
