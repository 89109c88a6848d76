//! Every decoder that reads what another process or a user wrote, fed
//! mutated valid inputs: bit flips, truncation, inserted bytes, numbers
//! made huge, deep nesting, values of the wrong type. Each must answer
//! with a clean error or a value, never a panic; the cluster codec refuses
//! anything over its size cap before it parses.
//!
//! The decoders: the cluster codec (a host's pull, the study's answer),
//! the job protocol (a model's result line, a job line), the study config
//! reader (TOML, then its check) and the journal reader.

use proptest::prelude::*;
use railopt_messages::cluster::{self as wire, Answer, Pull, RemoteResult};
use railopt_planner::{JournalRecord, JournalReplay, PlannedJob, read_journal};
use railopt_simulator::SimulationCase;
use railopt_simulator::protocol::{job_line, parse_job, parse_result};
use railopt_study::study::StudyConfig;

/// One way of damaging an input.
#[derive(Clone, Debug)]
enum Mutation {
    /// Flip bit `bit` of the byte at `at` (as a share of the length).
    FlipBit { at: f64, bit: u8 },
    /// Cut the input at `at`.
    Truncate { at: f64 },
    /// Insert `bytes` at `at`.
    Insert { at: f64, bytes: Vec<u8> },
    /// Replace the first run of digits after `at` with a huge number.
    HugeNumber { at: f64, digits: usize },
    /// Wrap the whole input `depth` times in `[` … `]`.
    Nest { depth: usize },
    /// Replace the first `"` after `at` with a digit, a brace or `null`.
    WrongType { at: f64, with: &'static str },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = 0.0..1.0_f64;
    prop_oneof![
        (at.clone(), 0..8_u8).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        at.clone().prop_map(|at| Mutation::Truncate { at }),
        (at.clone(), proptest::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        (at.clone(), 20..400_usize).prop_map(|(at, digits)| Mutation::HugeNumber { at, digits }),
        (1..2000_usize).prop_map(|depth| Mutation::Nest { depth }),
        (
            at,
            prop_oneof![Just("7"), Just("{"), Just("null"), Just("[]")]
        )
            .prop_map(|(at, with)| Mutation::WrongType { at, with }),
    ]
}

fn index(at: f64, len: usize) -> usize {
    ((at * len as f64) as usize).min(len)
}

fn apply(input: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut bytes = input.to_vec();
    for m in mutations {
        match m {
            Mutation::FlipBit { at, bit } => {
                if !bytes.is_empty() {
                    let i = index(*at, bytes.len() - 1);
                    bytes[i] ^= 1 << bit;
                }
            }
            Mutation::Truncate { at } => bytes.truncate(index(*at, bytes.len())),
            Mutation::Insert { at, bytes: new } => {
                let i = index(*at, bytes.len());
                bytes.splice(i..i, new.iter().copied());
            }
            Mutation::HugeNumber { at, digits } => {
                let from = index(*at, bytes.len());
                if let Some(start) = bytes[from..].iter().position(u8::is_ascii_digit) {
                    let start = from + start;
                    let end = bytes[start..]
                        .iter()
                        .position(|b| !b.is_ascii_digit())
                        .map_or(bytes.len(), |n| start + n);
                    let huge = vec![b'9'; *digits];
                    bytes.splice(start..end, huge);
                }
            }
            Mutation::Nest { depth } => {
                let mut nested = vec![b'['; *depth];
                nested.extend_from_slice(&bytes);
                nested.extend(std::iter::repeat_n(b']', *depth));
                bytes = nested;
            }
            Mutation::WrongType { at, with } => {
                let from = index(*at, bytes.len());
                if let Some(quote) = bytes[from..].iter().position(|&b| b == b'"') {
                    let i = from + quote;
                    bytes.splice(i..=i, with.bytes());
                }
            }
        }
    }
    bytes
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    proptest::collection::vec(mutation(), 1..4)
}

/// 2000 cases from a fixed seed, so that CI runs the same inputs every
/// time; `PROPTEST_CASES` and `PROPTEST_RNG_SEED` explore further.
fn config() -> ProptestConfig {
    let from_env = ProptestConfig::default();
    let set = |name: &str| std::env::var_os(name).is_some();
    ProptestConfig {
        cases: if set("PROPTEST_CASES") {
            from_env.cases
        } else {
            2000
        },
        rng_seed: if set("PROPTEST_RNG_SEED") {
            from_env.rng_seed
        } else {
            proptest::test_runner::RngSeed::Fixed(2831)
        },
        failure_persistence: None,
        ..from_env
    }
}

/// A host's pull with two results, encoded as the relay sends it.
fn valid_pull() -> Vec<u8> {
    let result = |job_id| RemoteResult {
        job_id,
        elapsed_ns: 1_234_567,
        status: railopt_messages::status::OK,
        w_bits: 2.5_f64.to_bits(),
        extra: vec![("secondary_travel_max_mm".to_owned(), 17.5_f64.to_bits())],
        message: String::new(),
    };
    let pull = Pull {
        schema: wire::CLUSTER_SCHEMA,
        token: "0123456789abcdef0123456789abcdef".to_owned(),
        host: format!("{:032x}", 0x1234_u128),
        want: 4,
        hello: true,
        results: vec![result(3), result(7)],
    };
    wire::encode(&pull).expect("encodes")
}

/// The default config's first job, as the job protocol sends it.
fn valid_job() -> String {
    job_line(42, &SimulationCase::default()).expect("a job line")
}

const VALID_RESULT: &str =
    r#"{"job_id": 42, "w": 2.41, "w_front": 2.38, "w_rear": 2.41, "travel_mm": 21.5}"#;

/// Three journal lines of the default study's first jobs.
fn valid_journal() -> String {
    let plan = StudyConfig::from_toml(StudyConfig::default_toml())
        .and_then(|config| config.check())
        .expect("the default checks");
    plan.phase_one()
        .iter()
        .take(3)
        .map(|job| {
            let planned = PlannedJob {
                id: job.id,
                stage: serde_json::to_value(job.stage).expect("stage"),
                factors: plan.point_values(&job.point),
                case: job.case.clone(),
            };
            let result = railopt_messages::JobResult {
                worker_node_id: 1,
                job_id: job.id,
                elapsed_ns: 1_000,
                status: railopt_messages::status::OK,
                reserved: 0,
                outputs: railopt_messages::RunOutputs {
                    w: 2.5,
                    ..Default::default()
                },
                message: Default::default(),
            };
            let record = JournalRecord::new(&planned, &result);
            serde_json::to_string(&record).expect("a journal line") + "\n"
        })
        .collect()
}

#[test]
fn the_valid_seeds_decode() {
    let pull: Pull = wire::decode(&valid_pull()).expect("the pull decodes");
    assert_eq!(pull.results.len(), 2);
    assert_eq!(parse_job(&valid_job()).expect("the job parses").0, 42);
    assert!((parse_result(VALID_RESULT, 42).expect("the result parses").w - 2.41).abs() < 1e-12);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("runs.jsonl");
    std::fs::write(&path, valid_journal()).expect("write");
    assert_eq!(read_journal(&path).expect("the journal reads").len(), 3);
    assert_eq!(
        JournalReplay::open(&path)
            .expect("the journal indexes")
            .len(),
        3
    );
    assert!(StudyConfig::from_toml(StudyConfig::default_toml()).is_ok());
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn the_cluster_codec_answers_every_mutated_message(m in mutations()) {
        let bytes = apply(&valid_pull(), &m);
        let _ = wire::decode::<Pull>(&bytes);
        let _ = wire::decode::<Answer>(&bytes);
        if let Ok(pull) = wire::decode::<Pull>(&bytes) {
            // What decodes is still held to the limits before it is used.
            let _ = pull.checked_host();
            for result in &pull.results {
                let _ = result.to_wire(1);
            }
        }
    }

    #[test]
    fn the_job_protocol_answers_every_mutated_line(m in mutations()) {
        let result = apply(VALID_RESULT.as_bytes(), &m);
        let _ = parse_result(&String::from_utf8_lossy(&result), 42);
        let job = apply(valid_job().as_bytes(), &m);
        if let Ok((_, case)) = parse_job(&String::from_utf8_lossy(&job)) {
            let _ = case.check();
        }
    }

    #[test]
    fn the_config_reader_answers_every_mutated_config(m in mutations()) {
        let text = apply(StudyConfig::default_toml().as_bytes(), &m);
        if let Ok(config) = StudyConfig::from_toml(&String::from_utf8_lossy(&text)) {
            let _ = config.check();
        }
    }

    #[test]
    fn the_journal_reader_answers_every_mutated_journal(m in mutations()) {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("runs.jsonl");
        std::fs::write(&path, apply(valid_journal().as_bytes(), &m)).expect("write");
        let held = read_journal(&path);
        // The resume index agrees with the reader: the same verdict, and
        // as many finished jobs.
        let indexed = JournalReplay::open(&path);
        prop_assert_eq!(held.is_ok(), indexed.is_ok());
        if let (Ok(held), Ok(indexed)) = (held, indexed) {
            prop_assert_eq!(held.values().filter(|r| r.finished()).count(), indexed.len());
        }
    }
}

#[test]
fn a_cluster_message_over_the_cap_is_refused_before_it_is_parsed() {
    // Valid JSON padded past the cap: refused for its size alone.
    let mut bytes = valid_pull();
    bytes.pop();
    bytes.extend_from_slice(b", \"pad\": \"");
    bytes.extend(std::iter::repeat_n(b'x', wire::MAX_CLUSTER_MESSAGE_BYTES));
    bytes.extend_from_slice(b"\"}");
    match wire::decode::<Pull>(&bytes) {
        Err(railopt_messages::MessageError::ClusterTooLarge { bytes: n, limit }) => {
            assert_eq!(limit, wire::MAX_CLUSTER_MESSAGE_BYTES);
            assert!(n > limit);
        }
        other => panic!("expected a size refusal, got {other:?}"),
    }
}
