//! The one conversion between a robust-design [`Decision`] and its wire
//! form ([`DecisionWire`]): the analyzer encodes it, the planner decodes it.

use railopt_messages::{
    CandidateWire, DECISION_CAPACITY, DecisionWire, MessageError, text_of, wire_text,
};
use railopt_simulator::Suspension;

use crate::study::{Candidate, Decision, MAX_CANDIDATES};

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
}
