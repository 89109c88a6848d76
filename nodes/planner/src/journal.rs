//! The journal (`runs.jsonl`): one line per accepted result, written in
//! job-id order, so that its bytes depend on the plan and the results only,
//! never on which worker finished first.
//!
//! A result that arrives before a lower-id job of the plan has finished is
//! held in memory ([`JournalOrder`]) until that gap closes; when the planner
//! stops for any reason, whatever is still held is written in id order, so
//! no finished job is lost. A resumed study reads the journal, treats every
//! successful line in it as written, and appends.
//!
//! A line's `outputs` are `w` and whatever further outputs the model gave
//! (the built-in model's six, or an external model's own). A study run by
//! an external model also records its `command` on every line, so a resume
//! with another model is refused.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use railopt_messages::convert::case::{decode_outputs, encode_outputs};
use railopt_messages::{JobResult, status, text_of, wire_text};
use railopt_simulator::{ModelOutputs, SimulationCase};
use railopt_study::factors::FactorValues;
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
    /// Every factor of the study by name with its value for this job (a
    /// load by its name), in the study's order: what the run varied, for
    /// readers of the file. Left out of a line without factors.
    #[serde(default, skip_serializing_if = "FactorValues::is_empty")]
    pub factors: FactorValues,
    /// The complete simulation inputs.
    pub inputs: SimulationCase,
    /// `ok`, `invalid-input` or `failed`.
    pub status: String,
    /// Error message (empty when ok).
    #[serde(default)]
    pub message: String,
    /// Outputs (`None` unless ok).
    pub outputs: Option<ModelOutputs>,
    /// The external model's command that ran the job; empty (and left out
    /// of the line) for the built-in model.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub command: Vec<String>,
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
    /// The journal line of an accepted result (outputs that do not decode
    /// are left out; the planner refuses such results before).
    pub fn new(job: &PlannedJob, result: &JobResult) -> Self {
        Self {
            job_id: job.id,
            stage: job.stage.clone(),
            seed: job.case.settings.track.seed,
            factors: job.factors.clone(),
            inputs: job.case.clone(),
            status: status_name(result.status).into(),
            message: text_of(&result.message),
            outputs: (result.status == status::OK)
                .then(|| decode_outputs(&result.outputs).ok())
                .flatten(),
            command: Vec::new(),
        }
    }

    /// Whether the job finished: a line that is not is run again on resume.
    pub fn finished(&self) -> bool {
        status_code(&self.status) == status::OK && self.outputs.is_some()
    }

    /// The result this record stands for (worker and timing are not kept);
    /// an error when its outputs do not fit the wire.
    pub fn to_result(&self) -> Result<JobResult, String> {
        let outputs = match &self.outputs {
            Some(outputs) => encode_outputs(outputs).map_err(|e| e.to_string())?,
            None => Default::default(),
        };
        Ok(JobResult {
            worker_node_id: 0,
            job_id: self.job_id,
            elapsed_ns: 0,
            status: status_code(&self.status),
            reserved: 0,
            outputs,
            message: wire_text(&self.message),
        })
    }
}

/// Reads a journal; a torn last line (the planner died mid-write) is
/// ignored, any other bad line is an error. Holds every record: for
/// readers of a finished study's journal; a resuming planner takes a
/// [`JournalReplay`] instead.
pub fn read_journal(path: &Path) -> Result<BTreeMap<u64, JournalRecord>, PlannerError> {
    let mut records = BTreeMap::new();
    scan_journal(path, |record, _| {
        records.insert(record.job_id, record);
    })?;
    Ok(records)
}

/// Where one line sits in the journal file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LineSpan {
    offset: u64,
    len: u64,
}

/// Calls `each` with every record of the journal at `path` and where its
/// line sits, in file order; a missing file has none. A torn last line is
/// ignored, any other bad line is an error.
fn scan_journal(
    path: &Path,
    mut each: impl FnMut(JournalRecord, LineSpan),
) -> Result<(), PlannerError> {
    let journal_err = |reason: String| PlannerError::Journal {
        path: path.display().to_string(),
        reason,
    };
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(journal_err(e.to_string())),
    };
    // Line by line: a long study's journal is hundreds of megabytes. A bad
    // line is an error once another line follows it. Lines as bytes: a line
    // torn inside a multi-byte character is only a bad last line.
    let mut bad: Option<String> = None;
    let mut offset = 0u64;
    let mut line = Vec::new();
    let mut reader = std::io::BufReader::new(file);
    for index in 0.. {
        line.clear();
        let read = reader
            .read_until(b'\n', &mut line)
            .map_err(|e| journal_err(e.to_string()))?;
        if read == 0 {
            break;
        }
        let span = LineSpan {
            offset,
            len: read as u64,
        };
        offset += read as u64;
        if let Some(reason) = bad.take() {
            return Err(journal_err(reason));
        }
        if line.trim_ascii().is_empty() {
            continue;
        }
        match serde_json::from_slice::<JournalRecord>(&line) {
            Ok(record) => each(record, span),
            Err(e) => bad = Some(format!("line {}: {e}", index + 1)),
        }
    }
    Ok(())
}

/// The finished jobs of an earlier run's journal, for a resumed study:
/// where each job's last line sits, read again when the planner needs it,
/// so that resuming holds an index of the journal and not its records (a
/// record with its inputs is several kilobytes; 20,000 of them were 150 MB).
///
/// Built from a file by [`JournalReplay::open`], or from records held in
/// memory (`From<BTreeMap<…>>`, for tests of the planner).
#[derive(Debug, Default)]
pub struct JournalReplay {
    source: ReplaySource,
}

#[derive(Debug, Default)]
enum ReplaySource {
    #[default]
    Empty,
    Held(BTreeMap<u64, JournalRecord>),
    File {
        file: std::fs::File,
        lines: BTreeMap<u64, LineSpan>,
    },
}

impl From<BTreeMap<u64, JournalRecord>> for JournalReplay {
    fn from(mut records: BTreeMap<u64, JournalRecord>) -> Self {
        // A job that failed before runs again (the model may be fixed).
        records.retain(|_, record| record.finished());
        Self {
            source: ReplaySource::Held(records),
        }
    }
}

impl JournalReplay {
    /// Indexes the journal at `path` (none: nothing to replay). Every line
    /// is parsed once here, so a bad line stops the resume before anything
    /// runs; a job's last line counts, and a job whose last line did not
    /// finish runs again.
    pub fn open(path: &Path) -> Result<Self, PlannerError> {
        let mut lines = BTreeMap::new();
        scan_journal(path, |record, span| {
            if record.finished() {
                lines.insert(record.job_id, span);
            } else {
                lines.remove(&record.job_id);
            }
        })?;
        if lines.is_empty() {
            return Ok(Self::default());
        }
        let file = std::fs::File::open(path).map_err(|e| PlannerError::Journal {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            source: ReplaySource::File { file, lines },
        })
    }

    /// Finished jobs not yet taken.
    pub fn len(&self) -> usize {
        match &self.source {
            ReplaySource::Empty => 0,
            ReplaySource::Held(records) => records.len(),
            ReplaySource::File { lines, .. } => lines.len(),
        }
    }

    /// Whether no finished job is left.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The finished jobs with ids in `ids`, ascending.
    pub(super) fn ids_in(&self, ids: std::ops::Range<u64>) -> Vec<u64> {
        match &self.source {
            ReplaySource::Empty => Vec::new(),
            ReplaySource::Held(records) => records.range(ids).map(|(&id, _)| id).collect(),
            ReplaySource::File { lines, .. } => lines.range(ids).map(|(&id, _)| id).collect(),
        }
    }

    /// Job `id`'s record (`None`: the journal did not finish it). An
    /// error when its line no longer reads as it did (the file changed).
    pub(super) fn record(&self, id: u64) -> Option<Result<JournalRecord, String>> {
        match &self.source {
            ReplaySource::Empty => None,
            ReplaySource::Held(records) => records.get(&id).cloned().map(Ok),
            ReplaySource::File { file, lines } => {
                let span = *lines.get(&id)?;
                Some(read_line(file, span).and_then(|record| {
                    if record.job_id == id && record.finished() {
                        Ok(record)
                    } else {
                        Err(format!(
                            "the line of job {id} changed while the study resumed"
                        ))
                    }
                }))
            }
        }
    }

    /// Job `id`'s record, which is then forgotten.
    pub(super) fn take(&mut self, id: u64) -> Option<Result<JournalRecord, String>> {
        let record = self.record(id);
        match &mut self.source {
            ReplaySource::Empty => {}
            ReplaySource::Held(records) => {
                records.remove(&id);
            }
            ReplaySource::File { lines, .. } => {
                lines.remove(&id);
            }
        }
        record
    }
}

/// The record on the line at `span`.
fn read_line(file: &std::fs::File, span: LineSpan) -> Result<JournalRecord, String> {
    use std::os::unix::fs::FileExt;
    let len = usize::try_from(span.len).map_err(|e| e.to_string())?;
    let mut line = vec![0u8; len];
    file.read_exact_at(&mut line, span.offset)
        .map_err(|e| e.to_string())?;
    serde_json::from_slice(&line).map_err(|e| e.to_string())
}

/// The length of `file` up to and with its last newline (0 without one),
/// read backwards a block at a time: a journal is hundreds of megabytes.
fn whole_lines_len(file: &std::fs::File) -> std::io::Result<u64> {
    use std::io::{Read, Seek, SeekFrom};
    const BLOCK: u64 = 64 * 1024;
    let mut reader = file;
    let mut end = file.metadata()?.len();
    let mut block = vec![0u8; BLOCK as usize];
    while end > 0 {
        let start = end.saturating_sub(BLOCK);
        let bytes = &mut block[..(end - start) as usize];
        reader.seek(SeekFrom::Start(start))?;
        reader.read_exact(bytes)?;
        if let Some(at) = bytes.iter().rposition(|&b| b == b'\n') {
            return Ok(start + at as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// The journal file, open for writing.
pub(super) struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    /// Opens `path`: appending when resuming, truncating otherwise. A
    /// resumed journal loses its torn last line (one without its newline,
    /// which [`read_journal`] skipped) first, so the first appended record
    /// starts a line of its own.
    pub(super) fn open(path: &Path, resume: bool) -> Result<Self, PlannerError> {
        let err = |e: std::io::Error| PlannerError::Journal {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        let mut options = std::fs::OpenOptions::new();
        options.create(true);
        if resume {
            // Read too: its torn tail is looked for from the end.
            options.append(true).read(true);
        } else {
            options.write(true).truncate(true);
        }
        let file = options.open(path).map_err(err)?;
        if resume {
            let whole = whole_lines_len(&file).map_err(err)?;
            if whole < file.metadata().map_err(err)?.len() {
                file.set_len(whole).map_err(err)?;
            }
        }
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

/// Puts accepted results into job-id order for the journal: a record is
/// due once every lower-id job of the plan is done (each done job's line
/// is then in the file or due with it).
#[derive(Debug, Default)]
pub(super) struct JournalOrder {
    /// Accepted results waiting for a lower id.
    held: BTreeMap<u64, JournalRecord>,
}

impl JournalOrder {
    /// Holds `record` until its turn.
    pub(super) fn hold(&mut self, record: JournalRecord) {
        self.held.insert(record.job_id, record);
    }

    /// The held records now due, in id order, given the lowest job of the
    /// plan not done yet (`None`: every planned job is done).
    pub(super) fn due(&mut self, first_unfinished: Option<u64>) -> Vec<JournalRecord> {
        let later = match first_unfinished {
            Some(id) => self.held.split_off(&id),
            None => BTreeMap::new(),
        };
        std::mem::replace(&mut self.held, later)
            .into_values()
            .collect()
    }

    /// Every held record, in id order, whatever is missing below it: what
    /// a stopping planner must not lose.
    pub(super) fn flush(&mut self) -> Vec<JournalRecord> {
        std::mem::take(&mut self.held).into_values().collect()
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

    fn record(id: u64) -> JournalRecord {
        let job = PlannedJob {
            id,
            stage: serde_json::Value::Null,
            factors: FactorValues::default(),
            case: SimulationCase::default(),
        };
        JournalRecord::new(
            &job,
            &JobResult {
                job_id: id,
                ..unit_result()
            },
        )
    }

    fn ids(records: &[JournalRecord]) -> Vec<u64> {
        records.iter().map(|r| r.job_id).collect()
    }

    #[test]
    fn records_wait_for_the_lowest_unfinished_job() {
        let mut order = JournalOrder::default();
        order.hold(record(2));
        assert!(order.due(Some(0)).is_empty(), "0 and 1 are missing");
        order.hold(record(0));
        assert_eq!(ids(&order.due(Some(1))), [0]);
        order.hold(record(1));
        assert_eq!(ids(&order.due(Some(3))), [1, 2]);
        order.hold(record(4));
        assert!(order.due(Some(3)).is_empty());
        order.hold(record(3));
        assert_eq!(ids(&order.due(Some(5))), [3, 4]);
        order.hold(record(7));
        assert_eq!(ids(&order.due(None)), [7], "every planned job done");
        assert!(order.flush().is_empty(), "nothing left behind");
    }

    #[test]
    fn a_flush_writes_every_held_record_in_id_order_despite_gaps() {
        let mut order = JournalOrder::default();
        for id in [5, 1, 3] {
            order.hold(record(id));
            assert!(order.due(Some(0)).is_empty(), "job 0 never finished");
        }
        assert_eq!(ids(&order.flush()), [1, 3, 5]);
        assert!(order.flush().is_empty(), "each record is written once");
    }

    #[test]
    fn journal_records_round_trip_bit_exactly() {
        let job = PlannedJob {
            id: 42,
            stage: serde_json::json!({"stage": "training", "run": 3}),
            factors: FactorValues::default(),
            case: SimulationCase::default(),
        };
        let result = JobResult {
            worker_node_id: 7,
            job_id: 42,
            elapsed_ns: 5,
            status: status::OK,
            reserved: 0,
            outputs: encode_outputs(&ModelOutputs {
                w: 2.345_678_901_234_567,
                extra: [
                    ("w_front", 0.1 + 0.2),
                    ("w_rear", 1e-300),
                    ("w_centre", f64::MIN_POSITIVE),
                    ("rms_front_m_s2", 1.0 / 3.0),
                    ("rms_centre_m_s2", 123_456.789),
                    ("travel_mm", -0.0),
                ]
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v))
                .collect(),
            })
            .expect("fits"),
            message: Default::default(),
        };
        let mut record = JournalRecord::new(&job, &result);
        record.command = vec!["python3".into(), "/m/model.py".into()];
        let line = serde_json::to_string(&record).expect("serialises");
        let back: JournalRecord = serde_json::from_str(&line).expect("parses");
        assert_eq!(back, record);
        assert!(back.finished());
        let again = back.to_result().expect("fits");
        let (a, b) = (
            decode_outputs(&again.outputs).expect("decodes"),
            decode_outputs(&result.outputs).expect("decodes"),
        );
        assert_eq!(a.w.to_bits(), b.w.to_bits());
        assert_eq!(a.extra.len(), 6);
        for (name, x) in &a.extra {
            assert_eq!(x.to_bits(), b.extra[name].to_bits(), "{name}");
        }
        // A built-in study's lines carry no command.
        let builtin = serde_json::to_string(&JournalRecord::new(&job, &result)).expect("line");
        assert!(!builtin.contains("command"), "{builtin}");
    }

    #[test]
    fn a_torn_last_journal_line_is_ignored() {
        let dir = std::env::temp_dir().join(format!("railopt-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("runs.jsonl");
        let job = PlannedJob {
            id: 1,
            stage: serde_json::Value::Null,
            factors: FactorValues::default(),
            case: SimulationCase::default(),
        };
        let mut result = JournalRecord::new(
            &job,
            &JournalRecord::new(&job, &unit_result())
                .to_result()
                .expect("fits"),
        );
        result.job_id = 1;
        let line = serde_json::to_string(&result).expect("serialises");
        std::fs::write(&path, format!("{line}\n{}", &line[..line.len() / 2])).expect("write");
        let records = read_journal(&path).expect("reads");
        assert_eq!(records.len(), 1);
        std::fs::write(&path, format!("{}\n{line}\n", &line[..line.len() / 2])).expect("write");
        assert!(read_journal(&path).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_resumed_journal_drops_its_torn_tail_before_appending() {
        let dir = std::env::temp_dir().join(format!("railopt-torn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("runs.jsonl");
        let record = |id: u64, message: &str| {
            let job = PlannedJob {
                id,
                stage: serde_json::Value::Null,
                factors: FactorValues::default(),
                case: SimulationCase::default(),
            };
            let mut result = unit_result();
            result.job_id = id;
            let mut record = JournalRecord::new(&job, &result);
            record.message = message.to_owned();
            record
        };
        let first = serde_json::to_string(&record(1, "")).expect("serialises");
        // The torn line ends inside the two bytes of an "é".
        let torn = serde_json::to_string(&record(2, "vérifié")).expect("serialises");
        let cut = torn.find('é').expect("an é") + 1;
        std::fs::write(&path, format!("{first}\n")).expect("write");
        let mut bytes = std::fs::read(&path).expect("read");
        bytes.extend_from_slice(&torn.as_bytes()[..cut]);
        std::fs::write(&path, &bytes).expect("write");
        assert_eq!(
            read_journal(&path).expect("a torn tail is skipped").len(),
            1
        );
        let mut journal = Journal::open(&path, true).expect("opens");
        journal.append(&[record(3, "")]).expect("appends");
        drop(journal);
        let records = read_journal(&path).expect("reads");
        assert_eq!(records.keys().copied().collect::<Vec<_>>(), vec![1, 3]);
        assert_eq!(
            std::fs::read_to_string(&path)
                .expect("text")
                .lines()
                .count(),
            2,
            "the torn tail is gone, the new record on a line of its own"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
