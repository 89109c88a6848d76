//! The messages between a study and the worker hosts that join it over the
//! network (Zenoh), and the one codec they travel in.
//!
//! iceoryx2 stops at the host boundary, so a host's relay pulls batches of
//! jobs from the study with a Zenoh query ([`Pull`], answered by an
//! [`Answer`]) and hands back the results of earlier ones in the next pull.
//! A host announces itself with a Zenoh liveliness token under
//! [`HOST_KEY_PREFIX`]; the study re-queues a host's jobs when its token
//! disappears.
//!
//! Unlike the zero-copy iceoryx2 types these payloads are encoded (JSON,
//! here and nowhere else): every message carries [`CLUSTER_SCHEMA`], its
//! size is checked against [`MAX_CLUSTER_MESSAGE_BYTES`] before anything is
//! parsed, and every pull carries the study's access token, compared in
//! constant time ([`token_matches`]). Cases travel as the very [`CaseWire`]
//! the study encoded and results as the bits of their floats, so a job run
//! on another host gives a bit-identical result.

use std::time::Duration;

use iceoryx2_bb_container::string::StaticString;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::MessageError;
use crate::wire::{
    CaseWire, JobResult, MAX_COMMAND_BYTES, MAX_EXTRA_OUTPUTS, MAX_FACTOR_NAME_BYTES, RunOutputs,
    SimulatorWire, text_of, wire_text,
};

/// Version of the cluster messages; a peer speaking another is refused
/// with a message that names both. v2: a case carries `CaseWire/v2` (the
/// record length, the wheel-load band, the ride statistic, the air spring);
/// v3: `CaseWire/v3` (the hybrid solver's code); v4: `CaseWire/v4` (the
/// anti-roll bar); v5: `CaseWire/v5` (the track's quality factor); v6: up
/// to 32 outputs a result beside W (`RunOutputs/v3`); v7: a case carries
/// its factor values (`CaseWire/v6`), the simulator the job protocol and
/// the factor names (`SimulatorWire/v2`).
pub const CLUSTER_SCHEMA: u32 = 7;
/// Largest encoded message either side accepts (checked before decoding).
pub const MAX_CLUSTER_MESSAGE_BYTES: usize = 1 << 20;
/// Most jobs in one batch and most results in one pull: keeps a message
/// well inside [`MAX_CLUSTER_MESSAGE_BYTES`] (a case is about 1.5 KiB of
/// JSON, a result with a full error message about 2 KiB).
pub const MAX_BATCH: usize = 256;
/// Key expression of the study's work queryable: hosts pull here.
pub const WORK_KEY: &str = "railopt/cluster/work";
/// Prefix of the hosts' liveliness tokens (`railopt/cluster/host/<id>`).
pub const HOST_KEY_PREFIX: &str = "railopt/cluster/host/";
/// Key expression matching every host's liveliness token.
pub const HOSTS_KEY: &str = "railopt/cluster/host/*";
/// Length of the access token, in hex characters (128 random bits).
pub const TOKEN_HEX_LEN: usize = 32;
/// Name of the token file in the study's output folder.
pub const TOKEN_FILE: &str = "host-token";

/// The files of a TLS directory (`railopt tls-init DIR`): the CA both sides
/// trust, and each side's certificate and key. The CA's own key is not
/// kept, so nobody can sign another certificate under it.
pub mod tls_files {
    /// The certificate authority both sides check the other against.
    pub const CA: &str = "ca.pem";
    /// The study's certificate (server and client).
    pub const STUDY_CERT: &str = "study.pem";
    /// The study's private key (`0600`).
    pub const STUDY_KEY: &str = "study.key";
    /// The hosts' certificate.
    pub const HOST_CERT: &str = "host.pem";
    /// The hosts' private key (`0600`).
    pub const HOST_KEY: &str = "host.key";
}
/// Zenoh's link lease: a host whose connection is cut (no FIN, no
/// keep-alive) is declared gone after this long, its liveliness token with
/// it. A killed process's socket closes at once and is noticed sooner.
pub const LINK_LEASE: Duration = Duration::from_secs(3);
/// How long a host waits for the answer to one pull.
pub const PULL_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a host waits before asking again when the study had no job
/// for it (phase two not planned yet, or everything leased).
pub const IDLE_PULL_INTERVAL: Duration = Duration::from_millis(20);

/// A host's liveliness key.
pub fn host_key(host: u128) -> String {
    format!("{HOST_KEY_PREFIX}{host:032x}")
}

/// The host id in a liveliness key, if it is one of ours.
pub fn host_of_key(key: &str) -> Option<u128> {
    let hex = key.strip_prefix(HOST_KEY_PREFIX)?;
    parse_host(hex)
}

/// A host id from its hex form (exactly 32 hex digits).
pub fn parse_host(hex: &str) -> Option<u128> {
    if hex.len() != 32 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u128::from_str_radix(hex, 16).ok()
}

/// Whether `presented` is `expected`, in time independent of where they
/// differ (the length of a token is no secret).
pub fn token_matches(presented: &str, expected: &str) -> bool {
    let (a, b) = (presented.as_bytes(), expected.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let difference = a
        .iter()
        .zip(b)
        .fold(0u8, |acc, (x, y)| acc | std::hint::black_box(x ^ y));
    difference == 0
}

/// A host's pull: the results of jobs it finished and how many more it
/// wants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pull {
    /// [`CLUSTER_SCHEMA`].
    pub schema: u32,
    /// The study's access token.
    pub token: String,
    /// The host's id (32 hex digits, that of its liveliness token).
    pub host: String,
    /// Jobs wanted, at most [`MAX_BATCH`]; 0 to only deliver results.
    pub want: u32,
    /// Whether the answer should carry the study's simulator (the first
    /// pull of a host).
    pub hello: bool,
    /// Results of jobs leased to this host, at most [`MAX_BATCH`].
    pub results: Vec<RemoteResult>,
}

impl Pull {
    /// The host id, once the pull is checked against the limits.
    pub fn checked_host(&self) -> Result<u128, MessageError> {
        if self.want as usize > MAX_BATCH || self.results.len() > MAX_BATCH {
            return Err(malformed(format!(
                "a pull of {} jobs with {} results; at most {MAX_BATCH} of each",
                self.want,
                self.results.len()
            )));
        }
        parse_host(&self.host).ok_or_else(|| malformed(format!("host id `{}`", self.host)))
    }
}

/// The study's answer to a pull.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// [`CLUSTER_SCHEMA`] (that of the study, also when it refuses a host
    /// for speaking another).
    pub schema: u32,
    /// The study id, for the host's logs.
    pub study: String,
    /// What the study says.
    pub reply: Reply,
}

/// What a study answers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reply {
    /// Jobs leased to the host (perhaps none for now).
    Jobs {
        /// The study's simulator, when the pull said hello.
        simulator: Option<RemoteSimulator>,
        /// The batch, lowest id first.
        jobs: Vec<RemoteJob>,
    },
    /// The study is over: the host stops its workers and exits.
    Finished {
        /// Whether the study completed (false: it failed).
        ok: bool,
    },
    /// The host gets no work: wrong token, another schema, a bad pull.
    Refused {
        /// Why, for the host's error message.
        reason: String,
    },
}

/// A job of a batch: its id and the whole case, as the study encoded it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteJob {
    /// The job id.
    pub job_id: u64,
    /// The case, field for field.
    pub case: CaseWire,
}

/// A [`JobResult`] for the network. Floats travel as their bits, so every
/// value (a NaN of a failed run included) arrives exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteResult {
    /// The job id.
    pub job_id: u64,
    /// Wall time of the run in nanoseconds.
    pub elapsed_ns: u64,
    /// One of [`crate::status`].
    pub status: u32,
    /// Bits of `w`.
    pub w_bits: u64,
    /// Further outputs: names and the bits of their values.
    pub extra: Vec<(String, u64)>,
    /// Error message.
    pub message: String,
}

impl RemoteResult {
    /// The network form of a worker's result.
    pub fn from_wire(result: &JobResult) -> Self {
        let outputs = &result.outputs;
        let count = (outputs.extra_count as usize).min(MAX_EXTRA_OUTPUTS);
        Self {
            job_id: result.job_id,
            elapsed_ns: result.elapsed_ns,
            status: result.status,
            w_bits: outputs.w.to_bits(),
            extra: (0..count)
                .map(|k| {
                    (
                        text_of(&outputs.extra_names[k]),
                        outputs.extra_values[k].to_bits(),
                    )
                })
                .collect(),
            message: text_of(&result.message),
        }
    }

    /// The result as the study's consumers see it, run by the node
    /// `worker_node_id` (the host). A result that does not fit the wire
    /// types (too many outputs, a name too long) is malformed.
    pub fn to_wire(&self, worker_node_id: u128) -> Result<JobResult, MessageError> {
        if self.extra.len() > MAX_EXTRA_OUTPUTS {
            return Err(malformed(format!(
                "job {}: {} outputs beside `w`; at most {MAX_EXTRA_OUTPUTS}",
                self.job_id,
                self.extra.len()
            )));
        }
        let mut outputs = RunOutputs {
            w: f64::from_bits(self.w_bits),
            extra_count: self.extra.len() as u32,
            ..RunOutputs::default()
        };
        for (k, (name, bits)) in self.extra.iter().enumerate() {
            outputs.extra_names[k] = StaticString::from_bytes(name.as_bytes())
                .map_err(|_| malformed(format!("job {}: output name `{name}`", self.job_id)))?;
            outputs.extra_values[k] = f64::from_bits(*bits);
        }
        Ok(JobResult {
            worker_node_id,
            job_id: self.job_id,
            elapsed_ns: self.elapsed_ns,
            status: self.status,
            reserved: 0,
            outputs,
            message: wire_text(&self.message),
        })
    }
}

/// The study's [`SimulatorWire`] for the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteSimulator {
    /// One of [`crate::simulator_kind`].
    pub kind: u32,
    /// One of [`crate::simulator_mode`].
    pub mode: u32,
    /// Per-job timeout in milliseconds.
    pub timeout_ms: u64,
    /// Further attempts after a failed one.
    pub retries: u32,
    /// The command's argv as JSON text.
    pub command: String,
    /// One of [`crate::job_protocol`].
    pub protocol: u32,
    /// The study's factor names as JSON text.
    pub factors: String,
}

impl RemoteSimulator {
    /// The network form of the study's simulator.
    pub fn from_wire(wire: &SimulatorWire) -> Self {
        let len = (wire.command_len as usize).min(MAX_COMMAND_BYTES);
        let factors = (wire.factors_len as usize).min(MAX_FACTOR_NAME_BYTES);
        Self {
            kind: wire.kind,
            mode: wire.mode,
            timeout_ms: wire.timeout_ms,
            retries: wire.retries,
            command: String::from_utf8_lossy(&wire.command[..len]).into_owned(),
            protocol: wire.protocol,
            factors: String::from_utf8_lossy(&wire.factors[..factors]).into_owned(),
        }
    }

    /// The wire form the host's workers read.
    pub fn to_wire(&self) -> Result<SimulatorWire, MessageError> {
        let command = self.command.as_bytes();
        if command.len() > MAX_COMMAND_BYTES {
            return Err(malformed(format!(
                "a simulator command of {} bytes; at most {MAX_COMMAND_BYTES}",
                command.len()
            )));
        }
        let factors = self.factors.as_bytes();
        if factors.len() > MAX_FACTOR_NAME_BYTES {
            return Err(malformed(format!(
                "factor names of {} bytes; at most {MAX_FACTOR_NAME_BYTES}",
                factors.len()
            )));
        }
        let mut wire = SimulatorWire {
            kind: self.kind,
            mode: self.mode,
            timeout_ms: self.timeout_ms,
            retries: self.retries,
            command_len: command.len() as u32,
            command: [0; MAX_COMMAND_BYTES],
            protocol: self.protocol,
            factors_len: factors.len() as u32,
            factors: [0; MAX_FACTOR_NAME_BYTES],
        };
        wire.command[..command.len()].copy_from_slice(command);
        wire.factors[..factors.len()].copy_from_slice(factors);
        Ok(wire)
    }
}

fn malformed(reason: String) -> MessageError {
    MessageError::ClusterMessage { reason }
}

/// Encodes a cluster message.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, MessageError> {
    let bytes = serde_json::to_vec(message).map_err(|e| malformed(e.to_string()))?;
    if bytes.len() > MAX_CLUSTER_MESSAGE_BYTES {
        return Err(MessageError::ClusterTooLarge {
            bytes: bytes.len(),
            limit: MAX_CLUSTER_MESSAGE_BYTES,
        });
    }
    Ok(bytes)
}

/// The schema version of a message, read before the rest.
#[derive(Deserialize)]
struct Version {
    schema: u32,
}

/// Decodes a cluster message: the size first, then the schema version,
/// then the message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, MessageError> {
    if bytes.len() > MAX_CLUSTER_MESSAGE_BYTES {
        return Err(MessageError::ClusterTooLarge {
            bytes: bytes.len(),
            limit: MAX_CLUSTER_MESSAGE_BYTES,
        });
    }
    let version: Version = serde_json::from_slice(bytes).map_err(|e| malformed(e.to_string()))?;
    if version.schema != CLUSTER_SCHEMA {
        return Err(MessageError::ClusterSchema {
            theirs: version.schema,
            ours: CLUSTER_SCHEMA,
        });
    }
    serde_json::from_slice(bytes).map_err(|e| malformed(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status;

    fn result() -> JobResult {
        let mut outputs = RunOutputs {
            w: 2.345_678_901_234_567,
            extra_count: 2,
            ..RunOutputs::default()
        };
        outputs.extra_names[0] = StaticString::from_bytes(b"w_front").expect("fits");
        outputs.extra_values[0] = 0.1 + 0.2;
        outputs.extra_names[1] = StaticString::from_bytes(b"odd").expect("fits");
        outputs.extra_values[1] = f64::NAN;
        JobResult {
            worker_node_id: 7,
            job_id: 42,
            elapsed_ns: 5_000_000,
            status: status::OK,
            reserved: 0,
            outputs,
            message: wire_text("fine"),
        }
    }

    #[test]
    fn a_result_crosses_the_network_bit_for_bit() {
        let sent = result();
        let pull = Pull {
            schema: CLUSTER_SCHEMA,
            token: "t".into(),
            host: format!("{:032x}", 9u128),
            want: 3,
            hello: false,
            results: vec![RemoteResult::from_wire(&sent)],
        };
        let back: Pull = decode(&encode(&pull).expect("encodes")).expect("decodes");
        assert_eq!(back, pull);
        assert_eq!(back.checked_host().expect("valid"), 9);
        let got = back.results[0].to_wire(99).expect("fits");
        assert_eq!(got.worker_node_id, 99);
        assert_eq!((got.job_id, got.elapsed_ns, got.status), (42, 5_000_000, 0));
        assert_eq!(got.outputs.w.to_bits(), sent.outputs.w.to_bits());
        assert_eq!(got.outputs.extra_count, 2);
        assert_eq!(got.outputs.extra_names, sent.outputs.extra_names);
        for k in 0..2 {
            assert_eq!(
                got.outputs.extra_values[k].to_bits(),
                sent.outputs.extra_values[k].to_bits()
            );
        }
        assert_eq!(text_of(&got.message), "fine");
    }

    #[test]
    fn a_case_crosses_the_network_field_for_field() {
        let case = CaseWire {
            kpz_kn_per_m: 1_234.567_890_123,
            speed_kmh: 1.0 / 3.0,
            track_seed: u64::MAX,
            load: 2,
            ..CaseWire::default()
        };
        let answer = Answer {
            schema: CLUSTER_SCHEMA,
            study: "s".into(),
            reply: Reply::Jobs {
                simulator: None,
                jobs: vec![RemoteJob { job_id: 3, case }],
            },
        };
        let back: Answer = decode(&encode(&answer).expect("encodes")).expect("decodes");
        assert_eq!(back, answer);
    }

    #[test]
    fn the_simulator_crosses_the_network() {
        let remote = RemoteSimulator {
            kind: 1,
            mode: 0,
            timeout_ms: 600_000,
            retries: 2,
            command: r#"["python3","/m/model.py"]"#.into(),
            protocol: 2,
            factors: r#"["kpx_kn_per_m","conicity"]"#.into(),
        };
        let wire = remote.to_wire().expect("fits");
        assert_eq!(RemoteSimulator::from_wire(&wire), remote);
        let huge = RemoteSimulator {
            command: "x".repeat(MAX_COMMAND_BYTES + 1),
            ..remote.clone()
        };
        assert!(huge.to_wire().is_err());
        let many = RemoteSimulator {
            factors: "x".repeat(MAX_FACTOR_NAME_BYTES + 1),
            ..remote
        };
        assert!(many.to_wire().is_err());
    }

    #[test]
    fn oversized_foreign_and_other_schema_messages_are_refused_with_reasons() {
        let big = vec![b' '; MAX_CLUSTER_MESSAGE_BYTES + 1];
        assert!(matches!(
            decode::<Pull>(&big),
            Err(MessageError::ClusterTooLarge { .. })
        ));
        assert!(matches!(
            decode::<Pull>(b"not json"),
            Err(MessageError::ClusterMessage { .. })
        ));
        let malformed = format!(r#"{{"schema": {CLUSTER_SCHEMA}, "token": 5}}"#);
        assert!(matches!(
            decode::<Pull>(malformed.as_bytes()),
            Err(MessageError::ClusterMessage { .. })
        ));
        let other = br#"{"schema": 1, "token": "t", "anything": []}"#;
        let Err(error) = decode::<Pull>(other) else {
            panic!("another schema decoded");
        };
        let text = error.to_string();
        let ours = format!("v{CLUSTER_SCHEMA}");
        assert!(text.contains("v1") && text.contains(&ours), "{text}");
    }

    #[test]
    fn pulls_beyond_the_limits_or_with_a_bad_host_id_are_malformed() {
        let pull = Pull {
            schema: CLUSTER_SCHEMA,
            token: String::new(),
            host: "zz".into(),
            want: 1,
            hello: true,
            results: Vec::new(),
        };
        assert!(pull.checked_host().is_err());
        let greedy = Pull {
            host: format!("{:032x}", 1u128),
            want: MAX_BATCH as u32 + 1,
            ..pull
        };
        assert!(greedy.checked_host().is_err());
        let long_name = RemoteResult {
            extra: vec![("n".repeat(100), 0)],
            ..RemoteResult::from_wire(&result())
        };
        assert!(long_name.to_wire(1).is_err());
    }

    #[test]
    fn tokens_match_only_when_equal_and_keys_name_hosts() {
        assert!(token_matches("abc", "abc"));
        assert!(!token_matches("abd", "abc"));
        assert!(!token_matches("ab", "abc"));
        assert!(!token_matches("", "abc"));
        assert_eq!(host_of_key(&host_key(0xabc)), Some(0xabc));
        assert_eq!(host_of_key("railopt/cluster/host/xyz"), None);
        assert_eq!(host_of_key("other/abc"), None);
    }
}
