//! The journal (`runs.jsonl`): one line per accepted result. A resumed
//! study reads it, does not run again what it holds, and appends.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use railopt_messages::{JobResult, status, text_of, wire_text};
use railopt_simulator::{RunFigures, SimulationCase};
use serde::{Deserialize, Serialize};

use super::{PlannedJob, PlannerError};

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JournalRecord {
    /// Job id.
    pub job_id: u64,
    /// Stage, as the plan names it.
    pub stage: serde_json::Value,
    /// Track seed (also inside `inputs`; repeated for readers of the file).
    pub seed: u64,
    /// The complete simulation inputs.
    pub inputs: SimulationCase,
    /// `ok`, `invalid-input` or `failed`.
    pub status: String,
    /// Error message (empty when ok).
    #[serde(default)]
    pub message: String,
    /// Outputs (`None` unless ok).
    pub outputs: Option<RunFigures>,
}

fn status_name(code: u32) -> &'static str {
    match code {
        status::OK => "ok",
        status::INVALID_INPUT => "invalid-input",
        _ => "failed",
    }
}

fn status_code(name: &str) -> u32 {
    match name {
        "ok" => status::OK,
        "invalid-input" => status::INVALID_INPUT,
        _ => status::FAILED,
    }
}

impl JournalRecord {
    /// The journal line of an accepted result.
    pub fn new(job: &PlannedJob, result: &JobResult) -> Self {
        Self {
            job_id: job.id,
            stage: job.stage.clone(),
            seed: job.case.settings.track.seed,
            inputs: job.case.clone(),
            status: status_name(result.status).into(),
            message: text_of(&result.message),
            outputs: (result.status == status::OK).then(|| result.outputs.into()),
        }
    }

    /// The result this record stands for (worker and timing are not kept).
    pub fn to_result(&self) -> JobResult {
        JobResult {
            worker_node_id: 0,
            job_id: self.job_id,
            elapsed_ns: 0,
            status: status_code(&self.status),
            reserved: 0,
            outputs: self.outputs.map(Into::into).unwrap_or_default(),
            message: wire_text(&self.message),
        }
    }
}

/// Reads a journal; a torn last line (the planner died mid-write) is
/// ignored, any other bad line is an error.
pub fn read_journal(path: &Path) -> Result<BTreeMap<u64, JournalRecord>, PlannerError> {
    let journal_err = |reason: String| PlannerError::Journal {
        path: path.display().to_string(),
        reason,
    };
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(journal_err(e.to_string())),
    };
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|e| journal_err(e.to_string()))?;
    let mut records = BTreeMap::new();
    let count = lines.len();
    for (index, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<JournalRecord>(line) {
            Ok(record) => {
                records.insert(record.job_id, record);
            }
            Err(_) if index + 1 == count => {}
            Err(e) => return Err(journal_err(format!("line {}: {e}", index + 1))),
        }
    }
    Ok(records)
}

/// The journal file, open for writing.
pub(super) struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    /// Opens `path`: appending when resuming, truncating otherwise.
    pub(super) fn open(path: &Path, resume: bool) -> Result<Self, PlannerError> {
        let mut options = std::fs::OpenOptions::new();
        options.create(true);
        if resume {
            options.append(true);
        } else {
            options.write(true).truncate(true);
        }
        let file = options.open(path).map_err(|e| PlannerError::Journal {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            path: path.to_owned(),
            file,
        })
    }

    /// Appends `records` as lines and flushes, so a crash right after
    /// loses none of them.
    pub(super) fn append(&mut self, records: &[JournalRecord]) -> Result<(), PlannerError> {
        if records.is_empty() {
            return Ok(());
        }
        let err = |reason: String| PlannerError::Journal {
            path: self.path.display().to_string(),
            reason,
        };
        let mut text = String::new();
        for record in records {
            text.push_str(&serde_json::to_string(record).map_err(|e| err(e.to_string()))?);
            text.push('\n');
        }
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|e| err(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use railopt_messages::RunOutputs;

    fn unit_result() -> JobResult {
        JobResult {
            worker_node_id: 0,
            job_id: 1,
            elapsed_ns: 0,
            status: status::OK,
            reserved: 0,
            outputs: RunOutputs::default(),
            message: Default::default(),
        }
    }

    #[test]
    fn journal_records_round_trip_bit_exactly() {
        let job = PlannedJob {
            id: 42,
            stage: serde_json::json!({"stage": "training", "run": 3}),
            case: SimulationCase::default(),
        };
        let result = JobResult {
            worker_node_id: 7,
            job_id: 42,
            elapsed_ns: 5,
            status: status::OK,
            reserved: 0,
            outputs: RunOutputs {
                w: 2.345_678_901_234_567,
                w_front: 0.1 + 0.2,
                w_rear: 1e-300,
                w_centre: f64::MIN_POSITIVE,
                rms_front_m_s2: 1.0 / 3.0,
                rms_centre_m_s2: 123_456.789,
                rms_rear_m_s2: -0.0,
            },
            message: Default::default(),
        };
        let record = JournalRecord::new(&job, &result);
        let line = serde_json::to_string(&record).expect("serialises");
        let back: JournalRecord = serde_json::from_str(&line).expect("parses");
        assert_eq!(back, record);
        let again = back.to_result();
        let (a, b) = (again.outputs, result.outputs);
        for (x, y) in [
            (a.w, b.w),
            (a.w_front, b.w_front),
            (a.w_rear, b.w_rear),
            (a.w_centre, b.w_centre),
            (a.rms_front_m_s2, b.rms_front_m_s2),
            (a.rms_centre_m_s2, b.rms_centre_m_s2),
            (a.rms_rear_m_s2, b.rms_rear_m_s2),
        ] {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }

    #[test]
    fn a_torn_last_journal_line_is_ignored() {
        let dir = std::env::temp_dir().join(format!("railopt-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("runs.jsonl");
        let job = PlannedJob {
            id: 1,
            stage: serde_json::Value::Null,
            case: SimulationCase::default(),
        };
        let mut result =
            JournalRecord::new(&job, &JournalRecord::new(&job, &unit_result()).to_result());
        result.job_id = 1;
        let line = serde_json::to_string(&result).expect("serialises");
        std::fs::write(&path, format!("{line}\n{}", &line[..line.len() / 2])).expect("write");
        let records = read_journal(&path).expect("reads");
        assert_eq!(records.len(), 1);
        std::fs::write(&path, format!("{}\n{line}\n", &line[..line.len() / 2])).expect("write");
        assert!(read_journal(&path).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
