//! The job protocols `railopt-job/1` and `railopt-job/2`, by which a study
//! drives any vehicle model, and the `[simulator]` section that chooses the
//! model.
//!
//! A job is one JSON object: the protocol name, the job id, what the run
//! varies and the `[vehicle]` and `[settings]` fields as the study config
//! writes them (track seed included). Version 1 states the suspension and
//! the running condition; version 2 states every factor of the study by
//! name, whatever the names. A result is one JSON object: the job id and
//! finite numeric outputs, `w` among them (required in version 1, in
//! version 2 only where the study needs it). The full rules, with the
//! failure handling around them, are in `docs/job-protocol.md`.
//!
//! This module is text in, values out: building and reading the messages,
//! checking the `[simulator]` section. Running a model's processes is the
//! worker's job (`node::external`).

use std::collections::BTreeMap;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::{
    Load, RunCondition, RunFigures, SimError, SimSettings, SimulationCase, Suspension,
    VehicleParams,
};

/// The first protocol's name and version, the first field of its jobs.
pub const PROTOCOL: &str = "railopt-job/1";
/// The second protocol's: jobs state the study's factors by name.
pub const PROTOCOL_V2: &str = "railopt-job/2";

/// Which job protocol an external model speaks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum JobProtocol {
    /// `railopt-job/1`: the suspension and the running condition; every
    /// result carries `w`.
    #[default]
    #[serde(rename = "railopt-job/1")]
    V1,
    /// `railopt-job/2`: every factor by name; `w` only where it is needed.
    #[serde(rename = "railopt-job/2")]
    V2,
}

impl JobProtocol {
    /// The protocol's name, as jobs and configs write it.
    pub fn name(self) -> &'static str {
        match self {
            Self::V1 => PROTOCOL,
            Self::V2 => PROTOCOL_V2,
        }
    }
}
/// Most outputs a result may carry beside `job_id` and `w`: 32, room for
/// a study's own responses and limits (lateral and vertical indices,
/// EN 12299 comfort, Y/Q, wheel unloading, travels, accelerations …).
pub const MAX_EXTRA_OUTPUTS: usize = 32;
/// Longest output name (bytes).
pub const MAX_OUTPUT_NAME_BYTES: usize = 32;
/// Longest per-job timeout a config may set (one week).
pub const MAX_TIMEOUT_S: f64 = 7.0 * 24.0 * 3600.0;
/// Most further attempts a config may ask for after a failed one.
pub const MAX_RETRIES: u32 = 10;

/// The outputs of one run, whatever model made it: the ride index `w`, and
/// named further outputs (the built-in model's `w_front`, `w_rear`,
/// `w_centre`, window spread, r.m.s. accelerations, spring travels and
/// wheel unloading; an external model's own). In JSON the further outputs
/// sit beside `w`. A `railopt-job/2` model that reports no `w` leaves it
/// NaN, and it is left out of the JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelOutputs {
    /// The ride index (NaN when the model did not report it).
    #[serde(default = "absent", skip_serializing_if = "is_absent")]
    pub w: f64,
    /// Further outputs by name.
    #[serde(flatten)]
    pub extra: BTreeMap<String, f64>,
}

/// Every output of the built-in model, `w` first (what a study may name
/// as its objective or a limit on that model).
pub const BUILTIN_OUTPUTS: [&str; 12] = [
    "w",
    "w_window_min",
    "w_window_max",
    "secondary_travel_max_mm",
    "primary_travel_max_mm",
    "wheel_unloading_max",
    "w_front",
    "w_rear",
    "w_centre",
    "rms_front_m_s2",
    "rms_centre_m_s2",
    "rms_rear_m_s2",
];

impl ModelOutputs {
    /// A further output by name.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.extra.get(name).copied()
    }

    /// Any output by name, `w` included (when reported).
    pub fn value(&self, name: &str) -> Option<f64> {
        if name == "w" {
            (!is_absent(&self.w)).then_some(self.w)
        } else {
            self.get(name)
        }
    }
}

/// The `w` of a result that reports none.
fn absent() -> f64 {
    f64::NAN
}

fn is_absent(w: &f64) -> bool {
    w.is_nan()
}

impl From<RunFigures> for ModelOutputs {
    fn from(f: RunFigures) -> Self {
        // In the order of [`BUILTIN_OUTPUTS`] (a test holds them alike).
        let extra = [
            ("w_window_min", f.w_window_min),
            ("w_window_max", f.w_window_max),
            ("secondary_travel_max_mm", f.secondary_travel_max_mm),
            ("primary_travel_max_mm", f.primary_travel_max_mm),
            ("wheel_unloading_max", f.wheel_unloading_max),
            ("w_front", f.w_front),
            ("w_rear", f.w_rear),
            ("w_centre", f.w_centre),
            ("rms_front_m_s2", f.rms_front_m_s2),
            ("rms_centre_m_s2", f.rms_centre_m_s2),
            ("rms_rear_m_s2", f.rms_rear_m_s2),
        ]
        .into_iter()
        .map(|(name, value)| (name.to_owned(), value))
        .collect();
        Self { w: f.w, extra }
    }
}

/// Which model runs a study's jobs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SimulatorKind {
    /// railopt's own linear vehicle model.
    #[default]
    Builtin,
    /// A user's model, run as a child process through `railopt-job/1`.
    External,
}

/// How an external model's processes serve jobs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelMode {
    /// One process per job: the job is the whole of stdin, the result the
    /// whole of stdout.
    PerJob,
    /// One process per worker: one job per line on stdin, one result per
    /// line on stdout, in job order. Pays a model's start-up once.
    #[default]
    Persistent,
}

impl ModelMode {
    /// The name the config uses and the report prints.
    pub fn label(self) -> &'static str {
        match self {
            Self::PerJob => "per-job",
            Self::Persistent => "persistent",
        }
    }
}

/// The `[simulator]` section of a study config, as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulatorConfig {
    /// `builtin` or `external`.
    pub kind: SimulatorKind,
    /// The external model's argv (no shell). Relative paths are taken from
    /// the config file's folder when the config is read from a file.
    pub command: Vec<String>,
    /// `per-job` or `persistent`.
    pub mode: ModelMode,
    /// Per-job timeout (s); the model's whole process group is killed when
    /// it passes.
    pub timeout_s: f64,
    /// Further attempts after a failed one; then the study stops.
    pub retries: u32,
    /// The job protocol an external model speaks.
    #[serde(skip_serializing_if = "is_first_protocol")]
    pub protocol: JobProtocol,
}

fn is_first_protocol(protocol: &JobProtocol) -> bool {
    *protocol == JobProtocol::V1
}

impl Default for SimulatorConfig {
    fn default() -> Self {
        Self {
            kind: SimulatorKind::Builtin,
            command: Vec::new(),
            mode: ModelMode::Persistent,
            timeout_s: 600.0,
            retries: 1,
            protocol: JobProtocol::V1,
        }
    }
}

/// A checked `[simulator]` section.
#[derive(Clone, Debug, PartialEq)]
pub enum Simulator {
    /// railopt's own model.
    Builtin,
    /// A user's model.
    External(ExternalModelSpec),
}

/// A checked external model: what a worker needs to run it.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalModelSpec {
    /// argv; never empty.
    pub command: Vec<String>,
    /// Process per job or per worker.
    pub mode: ModelMode,
    /// Per-job timeout.
    pub timeout: Duration,
    /// Further attempts after a failed one.
    pub retries: u32,
    /// The job protocol it speaks.
    pub protocol: JobProtocol,
    /// The study's factor names, in study order: what a `railopt-job/2`
    /// job's `factors` are called (empty for `railopt-job/1`).
    pub factors: Vec<String>,
}

impl ExternalModelSpec {
    /// The spec with the study's factor names.
    #[must_use]
    pub fn with_factors(mut self, factors: Vec<String>) -> Self {
        self.factors = factors;
        self
    }

    /// Longest a job can take through all its attempts.
    pub fn longest_job(&self) -> Duration {
        self.timeout * (self.retries + 1)
    }
}

fn simulator_error(field: &'static str, reason: impl Into<String>) -> SimError {
    SimError::Simulator {
        field,
        reason: reason.into(),
    }
}

impl SimulatorConfig {
    /// The section as read from a config file in `folder`: a relative
    /// program path (one with a `/`, or a bare name that `exists` in the
    /// folder) and a relative argument that names a file existing there
    /// become paths in that folder; everything else (a program found on
    /// `PATH`, an option) is kept as written. Pure: `exists` is the only
    /// look at the file system.
    #[must_use]
    pub fn anchored_at(
        mut self,
        folder: &std::path::Path,
        exists: impl Fn(&std::path::Path) -> bool,
    ) -> Self {
        for (index, arg) in self.command.iter_mut().enumerate() {
            let path = std::path::Path::new(arg.as_str());
            if arg.is_empty() || path.is_absolute() {
                continue;
            }
            let candidate = folder.join(path);
            let program_path = index == 0 && arg.contains('/');
            if program_path || exists(&candidate) {
                *arg = candidate.to_string_lossy().into_owned();
            }
        }
        self
    }

    /// Validates the section.
    pub fn check(&self) -> Result<Simulator, SimError> {
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0 && self.timeout_s <= MAX_TIMEOUT_S)
        {
            return Err(simulator_error(
                "timeout_s",
                format!(
                    "{} is not a timeout in (0, {MAX_TIMEOUT_S}] seconds",
                    self.timeout_s
                ),
            ));
        }
        if self.retries > MAX_RETRIES {
            return Err(simulator_error(
                "retries",
                format!("{} exceeds the limit {MAX_RETRIES}", self.retries),
            ));
        }
        match self.kind {
            SimulatorKind::Builtin if !self.command.is_empty() => Err(simulator_error(
                "command",
                "is set, but kind is \"builtin\"; set kind = \"external\" to run it",
            )),
            SimulatorKind::Builtin => Ok(Simulator::Builtin),
            SimulatorKind::External => {
                match self.command.first() {
                    None => {
                        return Err(simulator_error(
                            "command",
                            "kind \"external\" needs the model's command, e.g. [\"python3\", \"model.py\"]",
                        ));
                    }
                    Some(program) if program.trim().is_empty() => {
                        return Err(simulator_error("command", "the program name is empty"));
                    }
                    Some(_) => {}
                }
                if self.command.iter().any(|arg| arg.contains('\0')) {
                    return Err(simulator_error("command", "an argument holds a NUL byte"));
                }
                Ok(Simulator::External(ExternalModelSpec {
                    command: self.command.clone(),
                    mode: self.mode,
                    timeout: Duration::from_secs_f64(self.timeout_s),
                    retries: self.retries,
                    protocol: self.protocol,
                    factors: Vec::new(),
                }))
            }
        }
    }
}

/// The running condition as a job states it (the load also as a share of
/// the capacity, so a model need not know railopt's level names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobCondition {
    speed_kmh: f64,
    load: Load,
    load_fraction: f64,
    radius_m: Option<f64>,
}

/// One job as it travels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobMessage {
    protocol: String,
    job_id: u64,
    suspension: Suspension,
    condition: JobCondition,
    vehicle: VehicleParams,
    settings: SimSettings,
}

fn protocol_error(reason: impl Into<String>) -> SimError {
    SimError::Protocol {
        reason: reason.into(),
    }
}

/// The job `job_id` for `case`, as one line of JSON (no newline).
pub fn job_line(job_id: u64, case: &SimulationCase) -> Result<String, SimError> {
    let message = JobMessage {
        protocol: PROTOCOL.to_owned(),
        job_id,
        suspension: case.suspension,
        condition: JobCondition {
            speed_kmh: case.condition.speed_kmh,
            load: case.condition.load,
            load_fraction: case.condition.load.fraction(),
            radius_m: case.condition.radius_m,
        },
        vehicle: case.vehicle.clone(),
        settings: case.settings.clone(),
    };
    serde_json::to_string(&message).map_err(|e| protocol_error(format!("encoding a job: {e}")))
}

/// One factor's value as a `railopt-job/2` job states it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum FactorEntry<'a> {
    Number(f64),
    Name(&'a str),
}

/// A `railopt-job/2` job's `factors`: every factor by name in the study's
/// order, a load by its level name and again as `load_fraction`.
struct FactorMap<'a>(Vec<(&'a str, FactorEntry<'a>)>);

impl Serialize for FactorMap<'_> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            match value {
                FactorEntry::Number(v) => map.serialize_entry(name, v)?,
                FactorEntry::Name(level) => map.serialize_entry(name, level)?,
            }
        }
        map.end()
    }
}

/// The `railopt-job/2` job `job_id`: `factors` (names and values, the
/// study's order; the load as its share) and `case`'s vehicle and settings,
/// as one line of JSON (no newline).
pub fn job_line_v2(
    job_id: u64,
    factors: &[(&str, f64)],
    case: &SimulationCase,
) -> Result<String, SimError> {
    #[derive(Serialize)]
    struct JobMessageV2<'a> {
        protocol: &'static str,
        job_id: u64,
        factors: FactorMap<'a>,
        vehicle: &'a VehicleParams,
        settings: &'a SimSettings,
    }
    let mut entries = Vec::with_capacity(factors.len() + 1);
    for &(name, value) in factors {
        if !value.is_finite() {
            return Err(protocol_error(format!(
                "factor `{name}` = {value} is not finite"
            )));
        }
        if name == crate::parameters::LOAD {
            entries.push((name, FactorEntry::Name(Load::nearest(value).name())));
            entries.push(("load_fraction", FactorEntry::Number(value)));
        } else {
            entries.push((name, FactorEntry::Number(value)));
        }
    }
    let message = JobMessageV2 {
        protocol: PROTOCOL_V2,
        job_id,
        factors: FactorMap(entries),
        vehicle: &case.vehicle,
        settings: &case.settings,
    };
    serde_json::to_string(&message).map_err(|e| protocol_error(format!("encoding a job: {e}")))
}

/// A `railopt-job/2` job as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JobMessageV2In {
    protocol: String,
    job_id: u64,
    factors: BTreeMap<String, serde_json::Value>,
    vehicle: VehicleParams,
    settings: SimSettings,
}

/// The built-in model's case of a `railopt-job/2` job: its vehicle and
/// settings with every factor written in by name (a suspension parameter
/// or running condition that is no factor keeps the built-in default). A
/// factor the built-in model lacks is an error naming the names it has.
fn job_v2_case(message: JobMessageV2In) -> Result<(u64, SimulationCase), SimError> {
    let mut case = SimulationCase {
        vehicle: message.vehicle,
        settings: message.settings,
        ..SimulationCase::default()
    };
    let load_fraction = message.factors.get("load_fraction").map(|v| v.as_f64());
    for (name, value) in &message.factors {
        if name == "load_fraction" {
            continue;
        }
        let number = if name == crate::parameters::LOAD {
            let level: Load = value
                .as_str()
                .ok_or_else(|| {
                    protocol_error(format!("factor `load` = {value} is not a load level"))
                })?
                .parse()
                .map_err(protocol_error)?;
            if load_fraction.is_some_and(|f| f != Some(level.fraction())) {
                return Err(protocol_error(format!(
                    "factors.load_fraction does not match load \"{}\" ({})",
                    level.name(),
                    level.fraction()
                )));
            }
            level.fraction()
        } else {
            value.as_f64().ok_or_else(|| {
                protocol_error(format!("factor `{name}` = {value} is not a number"))
            })?
        };
        crate::parameters::parameter(name)?.set(&mut case, number)?;
    }
    Ok((message.job_id, case))
}

/// Reads a job of either protocol: its id and its case (not yet checked).
pub fn parse_job(text: &str) -> Result<(u64, SimulationCase), SimError> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| protocol_error(format!("not a job: {e}")))?;
    job_of_value(value)
}

/// A job of either protocol, told apart by its `protocol` field.
fn job_of_value(value: serde_json::Value) -> Result<(u64, SimulationCase), SimError> {
    if value.get("protocol").and_then(serde_json::Value::as_str) == Some(PROTOCOL_V2) {
        let message: JobMessageV2In = serde_json::from_value(value)
            .map_err(|e| protocol_error(format!("not a {PROTOCOL_V2} job: {e}")))?;
        if message.protocol != PROTOCOL_V2 {
            return Err(protocol_error("protocol changed while reading"));
        }
        return job_v2_case(message);
    }
    let message: JobMessage =
        serde_json::from_value(value).map_err(|e| protocol_error(format!("not a job: {e}")))?;
    job_case(message)
}

/// Reads the jobs of a stream (one per line, or any whitespace between
/// objects), handing each to `serve` as soon as it is complete; stops at
/// the first error, from the stream or from `serve`.
pub fn serve_jobs(
    input: impl std::io::Read,
    mut serve: impl FnMut(u64, SimulationCase) -> Result<(), SimError>,
) -> Result<usize, SimError> {
    let mut served = 0;
    for value in serde_json::Deserializer::from_reader(input).into_iter::<serde_json::Value>() {
        let value = value.map_err(|e| protocol_error(format!("not a job: {e}")))?;
        let (id, case) = job_of_value(value)?;
        serve(id, case)?;
        served += 1;
    }
    Ok(served)
}

fn job_case(message: JobMessage) -> Result<(u64, SimulationCase), SimError> {
    if message.protocol != PROTOCOL {
        return Err(protocol_error(format!(
            "protocol \"{}\" is not \"{PROTOCOL}\"",
            message.protocol
        )));
    }
    let c = message.condition;
    if c.load_fraction.to_bits() != c.load.fraction().to_bits() {
        return Err(protocol_error(format!(
            "condition.load_fraction {} does not match load \"{}\" ({})",
            c.load_fraction,
            c.load.name(),
            c.load.fraction()
        )));
    }
    let case = SimulationCase {
        vehicle: message.vehicle,
        suspension: message.suspension,
        condition: RunCondition {
            speed_kmh: c.speed_kmh,
            load: c.load,
            radius_m: c.radius_m,
        },
        settings: message.settings,
    };
    Ok((message.job_id, case))
}

/// The result line of `job_id` (no newline).
pub fn result_line(job_id: u64, outputs: &ModelOutputs) -> Result<String, SimError> {
    #[derive(Serialize)]
    struct ResultMessage<'a> {
        job_id: u64,
        #[serde(flatten)]
        outputs: &'a ModelOutputs,
    }
    serde_json::to_string(&ResultMessage { job_id, outputs })
        .map_err(|e| protocol_error(format!("encoding a result: {e}")))
}

fn valid_output_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_OUTPUT_NAME_BYTES
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
}

/// Reads the result a model gave for job `expected_job`: one JSON object
/// with that `job_id`, a finite `w` and only finite numbers beside them.
pub fn parse_result(text: &str, expected_job: u64) -> Result<ModelOutputs, SimError> {
    parse_result_of(JobProtocol::V1, text, expected_job)
}

/// Reads a result of `protocol`: in `railopt-job/1` `w` is required, in
/// `railopt-job/2` it is an output like any other (the study says which it
/// needs).
pub fn parse_result_of(
    protocol: JobProtocol,
    text: &str,
    expected_job: u64,
) -> Result<ModelOutputs, SimError> {
    let shown: String = text.trim().chars().take(120).collect();
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        // JSON has no NaN or infinity; many languages print them anyway.
        let non_finite = ["NaN", "Infinity"].iter().any(|t| text.contains(t));
        let hint = if non_finite {
            "; `w` and every output must be finite numbers"
        } else {
            ""
        };
        protocol_error(format!("the result is not JSON ({e}): `{shown}`{hint}"))
    })?;
    let serde_json::Value::Object(fields) = value else {
        return Err(protocol_error(format!(
            "the result is not a JSON object: `{shown}`"
        )));
    };
    let job_id = fields
        .get("job_id")
        .ok_or_else(|| protocol_error("the result has no `job_id`"))?;
    match job_id.as_u64() {
        Some(id) if id == expected_job => {}
        Some(id) => {
            return Err(protocol_error(format!(
                "the result is for job {id}, but job {expected_job} was sent"
            )));
        }
        None => {
            return Err(protocol_error(format!(
                "the result's `job_id` {job_id} is not a job id"
            )));
        }
    }
    let number = |name: &str, value: &serde_json::Value| -> Result<f64, SimError> {
        match value.as_f64() {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(protocol_error(format!(
                "output `{name}` = {value} is not a finite number"
            ))),
        }
    };
    let w = match (fields.get("w"), protocol) {
        (Some(w), _) => number("w", w)?,
        (None, JobProtocol::V1) => return Err(protocol_error("the result has no `w`")),
        (None, JobProtocol::V2) => absent(),
    };
    let mut extra = BTreeMap::new();
    for (name, value) in fields.iter().filter(|(k, _)| *k != "job_id" && *k != "w") {
        if !valid_output_name(name) {
            return Err(protocol_error(format!(
                "output name `{name}` is not 1 to {MAX_OUTPUT_NAME_BYTES} letters, digits, `_`, `-` or `.`"
            )));
        }
        extra.insert(name.clone(), number(name, value)?);
    }
    if extra.len() > MAX_EXTRA_OUTPUTS {
        return Err(protocol_error(format!(
            "the result has {} outputs beside `w`; at most {MAX_EXTRA_OUTPUTS} are allowed",
            extra.len()
        )));
    }
    Ok(ModelOutputs { w, extra })
}

/// A one-line summary of a case's study inputs, for error messages.
pub fn describe_inputs(case: &SimulationCase) -> String {
    let s = &case.suspension;
    let c = &case.condition;
    let radius = c
        .radius_m
        .map_or_else(|| "straight track".to_owned(), |r| format!("R {r} m"));
    format!(
        "Kpz {} kN/m, Cpz {} kN s/m, Ksz {} kN/m, Csz {} kN s/m; {} km/h, {} load, {radius}; track seed {}",
        s.kpz_kn_per_m,
        s.cpz_kns_per_m,
        s.ksz_kn_per_m,
        s.csz_kns_per_m,
        c.speed_kmh,
        c.load.name(),
        case.settings.track.seed
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_protocol_job_states_every_factor_by_name() {
        let mut case = SimulationCase::default();
        case.vehicle.car_body_mass_t = 34.0;
        let factors = [
            ("kpz_kn_per_m", 900.0),
            ("load", 0.5),
            ("speed_kmh", 320.0),
            ("track_quality", 1.5),
        ];
        let line = job_line_v2(7, &factors, &case).expect("encodes");
        let value: serde_json::Value = serde_json::from_str(&line).expect("JSON");
        assert_eq!(value["protocol"], PROTOCOL_V2);
        assert_eq!(value["factors"]["load"], "half");
        assert_eq!(value["factors"]["load_fraction"], 0.5);
        assert_eq!(value["vehicle"]["car_body_mass_t"], 34.0);
        // In the order given, the load's share right after its level.
        let at = |key: &str| line.find(&format!("\"{key}\"")).expect("a key");
        assert!(at("kpz_kn_per_m") < at("load") && at("load_fraction") < at("speed_kmh"));
        // The built-in model serves it: every factor written into the case.
        let (id, read) = parse_job(&line).expect("parses");
        assert_eq!(id, 7);
        assert_eq!(read.suspension.kpz_kn_per_m, 900.0);
        assert_eq!(read.condition.load, Load::Half);
        assert_eq!(read.condition.speed_kmh, 320.0);
        assert_eq!(read.settings.track.quality, 1.5);
        assert_eq!(read.vehicle.car_body_mass_t, 34.0);
        // A name the built-in model lacks, and a share that contradicts the
        // level, are refused with what was wrong.
        let own = job_line_v2(8, &[("conicity", 0.2)], &case).expect("encodes");
        let error = parse_job(&own).expect_err("not built in").to_string();
        assert!(
            error.contains("conicity") && error.contains("kpz_kn_per_m"),
            "{error}"
        );
        let lying = line.replace("\"load_fraction\":0.5", "\"load_fraction\":1.0");
        let error = parse_job(&lying).expect_err("contradicts").to_string();
        assert!(error.contains("load_fraction"), "{error}");
        assert!(job_line_v2(9, &[("x", f64::NAN)], &case).is_err());
    }

    #[test]
    fn a_second_protocol_result_may_leave_out_w() {
        let text = r#"{"job_id": 3, "wy": 1.9, "critical_speed_kmh": 455.0}"#;
        let outputs = parse_result_of(JobProtocol::V2, text, 3).expect("valid in version 2");
        assert!(outputs.w.is_nan());
        assert_eq!(outputs.value("w"), None);
        assert_eq!(outputs.value("wy"), Some(1.9));
        let error = parse_result(text, 3)
            .expect_err("version 1 needs w")
            .to_string();
        assert!(error.contains("`w`"), "{error}");
        // Without W the result's JSON has none either, and reads back so.
        let json = serde_json::to_string(&outputs).expect("serialises");
        assert!(!json.contains("\"w\""), "{json}");
        let back: ModelOutputs = serde_json::from_str(&json).expect("reads back");
        assert!(back.w.is_nan() && back.extra == outputs.extra);
        // 32 outputs, W left out, fit; 33 do not.
        let many: Vec<String> = (0..=MAX_EXTRA_OUTPUTS)
            .map(|k| format!("\"o{k}\": 1.0"))
            .collect();
        let over = format!("{{\"job_id\": 3, {}}}", many.join(", "));
        assert!(parse_result_of(JobProtocol::V2, &over, 3).is_err());
        let fit = format!(
            "{{\"job_id\": 3, {}}}",
            many[..MAX_EXTRA_OUTPUTS].join(", ")
        );
        assert!(parse_result_of(JobProtocol::V2, &fit, 3).is_ok());
    }

    #[test]
    fn the_built_in_outputs_are_those_a_run_reports() {
        let outputs = ModelOutputs::from(crate::RunFigures::default());
        let mut names: Vec<&str> = std::iter::once("w")
            .chain(outputs.extra.keys().map(String::as_str))
            .collect();
        let mut listed = BUILTIN_OUTPUTS.to_vec();
        names.sort_unstable();
        listed.sort_unstable();
        assert_eq!(names, listed);
        assert_eq!(outputs.value("w"), Some(outputs.w));
        assert_eq!(outputs.value("w_front"), outputs.get("w_front"));
        assert_eq!(outputs.value("wy"), None);
    }

    fn curved_case() -> SimulationCase {
        let mut case = SimulationCase {
            condition: RunCondition {
                speed_kmh: 250.0,
                load: Load::Half,
                radius_m: Some(7000.0),
            },
            ..SimulationCase::default()
        };
        case.suspension.cpz_kns_per_m = 17.5;
        case.settings.track.seed = 42;
        case
    }

    #[test]
    fn a_job_round_trips_through_its_line() {
        let case = curved_case();
        let line = job_line(17, &case).expect("encodes");
        assert!(!line.contains('\n'));
        let value: serde_json::Value = serde_json::from_str(&line).expect("JSON");
        assert_eq!(value["protocol"], PROTOCOL);
        assert_eq!(value["condition"]["load"], "half");
        assert_eq!(value["condition"]["load_fraction"], 0.5);
        assert_eq!(value["settings"]["track"]["seed"], 42);
        assert_eq!(parse_job(&line).expect("parses"), (17, case));
        let straight = SimulationCase::default();
        let line = job_line(3, &straight).expect("encodes");
        assert!(line.contains("\"radius_m\":null"));
        assert_eq!(parse_job(&line).expect("parses"), (3, straight));
    }

    #[test]
    fn a_stream_of_jobs_is_served_in_order_and_stops_at_garbage() {
        let a = job_line(1, &curved_case()).expect("a");
        let b = job_line(2, &SimulationCase::default()).expect("b");
        let text = format!("{a}\n{b}\n");
        let mut seen = Vec::new();
        let served = serve_jobs(text.as_bytes(), |id, _| {
            seen.push(id);
            Ok(())
        })
        .expect("serves");
        assert_eq!((served, seen), (2, vec![1, 2]));
        let text = format!("{a}\nnot json\n{b}\n");
        let mut seen = Vec::new();
        let error = serve_jobs(text.as_bytes(), |id, _| {
            seen.push(id);
            Ok(())
        })
        .expect_err("garbage");
        assert_eq!(seen, vec![1]);
        assert!(matches!(error, SimError::Protocol { .. }));
    }

    #[test]
    fn a_job_of_another_protocol_or_inconsistent_load_is_refused() {
        let line = job_line(1, &curved_case()).expect("encodes");
        let other = line.replace(PROTOCOL, "railopt-job/2");
        assert!(parse_job(&other).is_err_and(|e| e.to_string().contains("railopt-job/2")));
        let bad = line.replace("\"load_fraction\":0.5", "\"load_fraction\":1.0");
        assert!(parse_job(&bad).is_err_and(|e| e.to_string().contains("load_fraction")));
    }

    #[test]
    fn results_keep_every_finite_output_and_round_trip() {
        let outputs = parse_result(
            r#"{"job_id": 4, "w": 2.41, "w_front": 2.3, "travel_mm": 12}"#,
            4,
        )
        .expect("valid");
        assert_eq!(outputs.w, 2.41);
        assert_eq!(outputs.get("w_front"), Some(2.3));
        assert_eq!(outputs.get("travel_mm"), Some(12.0));
        let line = result_line(4, &outputs).expect("encodes");
        assert_eq!(parse_result(&line, 4).expect("parses"), outputs);
        // Round-trip floats: every bit of W survives the text.
        let w = 2.0_f64.sqrt() * 1.0e-3 + 2.0;
        let exact = ModelOutputs {
            w,
            extra: BTreeMap::new(),
        };
        let back = parse_result(&result_line(9, &exact).expect("encodes"), 9).expect("parses");
        assert_eq!(back.w.to_bits(), w.to_bits());
    }

    #[test]
    fn broken_results_are_refused_with_the_reason() {
        let cases = [
            ("garbage", "not JSON"),
            ("[1, 2]", "not a JSON object"),
            (r#"{"w": 2.4}"#, "no `job_id`"),
            (r#"{"job_id": 5, "w": 2.4}"#, "is for job 5"),
            (r#"{"job_id": 4}"#, "no `w`"),
            (r#"{"job_id": 4, "w": "2.4"}"#, "not a finite number"),
            (r#"{"job_id": 4, "w": null}"#, "not a finite number"),
            (r#"{"job_id": 4, "w": 1e999}"#, "not JSON"),
            (r#"{"job_id": 4, "w": NaN}"#, "must be finite"),
            (r#"{"job_id": 4, "w": 2.4, "note": "ok"}"#, "`note`"),
            (r#"{"job_id": 4, "w": 2.4, "bad name": 1}"#, "output name"),
        ];
        for (text, expected) in cases {
            let error = parse_result(text, 4).expect_err(text);
            assert!(
                error.to_string().contains(expected),
                "{text}: {error} lacks {expected}"
            );
        }
        let outputs = |count: usize| -> String {
            let many: Vec<String> = (0..count).map(|k| format!("\"o{k}\": {k}.5")).collect();
            format!("{{\"job_id\": 4, \"w\": 1, {}}}", many.join(", "))
        };
        assert!(
            parse_result(&outputs(MAX_EXTRA_OUTPUTS + 1), 4)
                .is_err_and(|e| e.to_string().contains("at most"))
        );
        // 32 outputs beside W are kept, every one by name.
        assert_eq!(MAX_EXTRA_OUTPUTS, 32);
        let kept = parse_result(&outputs(32), 4).expect("32 outputs beside w");
        for k in 0..32 {
            assert_eq!(kept.get(&format!("o{k}")), Some(k as f64 + 0.5));
        }
    }

    #[test]
    fn the_simulator_section_is_checked() {
        assert_eq!(SimulatorConfig::default().check(), Ok(Simulator::Builtin));
        let external = SimulatorConfig {
            kind: SimulatorKind::External,
            command: vec!["python3".into(), "model.py".into()],
            mode: ModelMode::PerJob,
            timeout_s: 2.5,
            retries: 2,
            protocol: JobProtocol::V2,
        };
        let Ok(Simulator::External(spec)) = external.check() else {
            panic!("valid external section refused");
        };
        assert_eq!(spec.timeout, Duration::from_millis(2500));
        assert_eq!(spec.longest_job(), Duration::from_millis(7500));
        let refused = [
            SimulatorConfig {
                command: Vec::new(),
                ..external.clone()
            },
            SimulatorConfig {
                command: vec![" ".into()],
                ..external.clone()
            },
            SimulatorConfig {
                timeout_s: 0.0,
                ..external.clone()
            },
            SimulatorConfig {
                timeout_s: f64::NAN,
                ..external.clone()
            },
            SimulatorConfig {
                retries: MAX_RETRIES + 1,
                ..external.clone()
            },
            SimulatorConfig {
                kind: SimulatorKind::Builtin,
                ..external.clone()
            },
        ];
        for config in refused {
            assert!(
                matches!(config.check(), Err(SimError::Simulator { .. })),
                "{config:?} accepted"
            );
        }
    }

    #[test]
    fn relative_paths_are_taken_from_the_config_folder() {
        let config = SimulatorConfig {
            kind: SimulatorKind::External,
            command: vec![
                "python3".into(),
                "model.py".into(),
                "--fast".into(),
                "data/track.csv".into(),
                "/abs/file".into(),
            ],
            ..SimulatorConfig::default()
        };
        let folder = std::path::Path::new("/studies/a");
        let present = ["/studies/a/model.py", "/studies/a/data/track.csv"];
        let exists = |p: &std::path::Path| present.iter().any(|q| std::path::Path::new(q) == p);
        let anchored = config.clone().anchored_at(folder, exists);
        assert_eq!(
            anchored.command,
            [
                "python3",
                "/studies/a/model.py",
                "--fast",
                "/studies/a/data/track.csv",
                "/abs/file"
            ]
        );
        // Anchoring twice changes nothing.
        assert_eq!(anchored.clone().anchored_at(folder, exists), anchored);
        let wrapper = SimulatorConfig {
            command: vec!["./run.sh".into(), "input.dat".into()],
            ..config
        };
        assert_eq!(
            wrapper.anchored_at(folder, |_| false).command,
            ["/studies/a/./run.sh", "input.dat"]
        );
    }

    #[test]
    fn inputs_are_described_with_the_condition() {
        let text = describe_inputs(&curved_case());
        assert!(text.contains("Cpz 17.5"), "{text}");
        assert!(text.contains("250 km/h, half load, R 7000 m"), "{text}");
        assert!(text.contains("track seed 42"), "{text}");
    }
}
