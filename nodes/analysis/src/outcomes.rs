//! The job outcomes an analysis reads, by job id.
//!
//! Of a Monte Carlo run the analysis reads only the response (the study's
//! objective, W by default), and a long stage has tens of thousands of
//! them. So the stage's runs sit in a table over their ids, contiguous by
//! construction: a response and a state byte a run
//! (9 bytes), instead of an entry of an ordered map with the run's whole
//! outputs (about 150 bytes). Every other outcome, and a Monte Carlo
//! run's error, is kept whole in a map.

use std::collections::BTreeMap;
use std::ops::Range;

use crate::study::JobOutcome;
use railopt_simulator::ModelOutputs;

/// Job outcomes by id; first copy wins.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcomes {
    /// Every outcome outside the table, and the table's errors.
    by_id: BTreeMap<u64, JobOutcome>,
    /// The Monte Carlo stage's table.
    montecarlo: Table,
    /// The output the response is; `None` for W.
    response: Option<String>,
}

/// W by job id over one range of ids.
#[derive(Clone, Debug, Default, PartialEq)]
struct Table {
    first_id: u64,
    w: Vec<f64>,
    state: Vec<State>,
    /// Entries not [`State::Absent`].
    held: usize,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum State {
    #[default]
    Absent,
    /// W is in the table.
    Run,
    /// The run failed; its error is in the map.
    Failed,
}

impl Table {
    fn index(&self, id: u64) -> Option<usize> {
        let index = usize::try_from(id.checked_sub(self.first_id)?).ok()?;
        (index < self.state.len()).then_some(index)
    }
}

impl From<BTreeMap<u64, JobOutcome>> for Outcomes {
    fn from(by_id: BTreeMap<u64, JobOutcome>) -> Self {
        Self {
            by_id,
            montecarlo: Table::default(),
            response: None,
        }
    }
}

impl Outcomes {
    /// No outcome yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// These outcomes with `output` as the response (W unless a study's
    /// objective names another output). Set before any Monte Carlo run is
    /// held: the table keeps the response alone.
    #[must_use]
    pub fn with_response(mut self, output: &str) -> Self {
        self.response = (output != "w").then(|| output.to_owned());
        self
    }

    fn response_of(&self, outputs: &ModelOutputs) -> f64 {
        // A result without it was refused before it came here.
        outputs
            .value(self.response.as_deref().unwrap_or("w"))
            .unwrap_or(f64::NAN)
    }

    /// Keeps the jobs of `ids` (the Monte Carlo stage) in the table from
    /// now on, W only, and moves there the ones already held. Called once;
    /// a later call with another range is ignored.
    pub fn set_montecarlo(&mut self, ids: Range<u64>) {
        if !self.montecarlo.state.is_empty() {
            return;
        }
        let len = usize::try_from(ids.end.saturating_sub(ids.start)).unwrap_or(0);
        self.montecarlo = Table {
            first_id: ids.start,
            w: vec![f64::NAN; len],
            state: vec![State::Absent; len],
            held: 0,
        };
        let held: Vec<u64> = self.by_id.range(ids).map(|(&id, _)| id).collect();
        for id in held {
            if let Some(outcome) = self.by_id.remove(&id) {
                self.insert(id, outcome);
            }
        }
    }

    /// The range of the Monte Carlo table (empty before
    /// [`Outcomes::set_montecarlo`]).
    pub fn montecarlo_ids(&self) -> Range<u64> {
        let table = &self.montecarlo;
        table.first_id..table.first_id + table.state.len() as u64
    }

    /// Adds the outcome of job `id` unless one is held; true when added.
    pub fn insert(&mut self, id: u64, outcome: JobOutcome) -> bool {
        let Some(index) = self.montecarlo.index(id) else {
            if self.by_id.contains_key(&id) {
                return false;
            }
            self.by_id.insert(id, outcome);
            return true;
        };
        if self.montecarlo.state[index] != State::Absent {
            return false;
        }
        self.montecarlo.held += 1;
        match outcome {
            Ok(outputs) => {
                let value = self.response_of(&outputs);
                self.montecarlo.w[index] = value;
                self.montecarlo.state[index] = State::Run;
            }
            Err(message) => {
                self.montecarlo.state[index] = State::Failed;
                self.by_id.insert(id, Err(message));
            }
        }
        true
    }

    /// Whether an outcome of job `id` is held.
    pub fn contains(&self, id: u64) -> bool {
        match self.montecarlo.index(id) {
            Some(index) => self.montecarlo.state[index] != State::Absent,
            None => self.by_id.contains_key(&id),
        }
    }

    /// The whole outcome of job `id`, for a job outside the Monte Carlo
    /// table (of whose runs only the response is kept: see
    /// [`Outcomes::response`]) or one of
    /// its failed runs.
    pub fn get(&self, id: u64) -> Option<&JobOutcome> {
        self.by_id.get(&id)
    }

    /// The response of job `id` (W unless [`Outcomes::with_response`]
    /// named another output), or its error.
    pub fn response(&self, id: u64) -> Option<Result<f64, &str>> {
        if let Some(index) = self.montecarlo.index(id)
            && self.montecarlo.state[index] == State::Run
        {
            return Some(Ok(self.montecarlo.w[index]));
        }
        self.by_id.get(&id).map(|outcome| {
            outcome
                .as_ref()
                .map(|o| self.response_of(o))
                .map_err(String::as_str)
        })
    }

    /// The outcomes outside the table (and its failed runs), by id.
    pub fn iter(&self) -> impl Iterator<Item = (&u64, &JobOutcome)> {
        self.by_id.iter()
    }

    /// Outcomes held.
    pub fn len(&self) -> usize {
        let failed = self.by_id.range(self.montecarlo_ids()).count();
        self.by_id.len() - failed + self.montecarlo.held
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Outcomes held of the Monte Carlo table's jobs.
    pub fn montecarlo_held(&self) -> usize {
        self.montecarlo.held
    }

    /// Whether every job of the Monte Carlo table has its outcome.
    pub fn montecarlo_complete(&self) -> bool {
        self.montecarlo.held == self.montecarlo.state.len()
    }

    /// Drops the outcomes outside the table whose id `keep` refuses.
    pub fn retain_outside(&mut self, keep: impl Fn(u64) -> bool) {
        let table = self.montecarlo_ids();
        self.by_id.retain(|&id, _| table.contains(&id) || keep(id));
    }

    /// Every outcome in one map, a Monte Carlo run's as its W alone.
    pub fn to_map(&self) -> BTreeMap<u64, JobOutcome> {
        let mut all = self.by_id.clone();
        let table = &self.montecarlo;
        for (index, state) in table.state.iter().enumerate() {
            if *state == State::Run {
                let outputs = ModelOutputs {
                    w: table.w[index],
                    extra: BTreeMap::new(),
                };
                all.insert(table.first_id + index as u64, Ok(outputs));
            }
        }
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(w: f64) -> JobOutcome {
        Ok(ModelOutputs {
            w,
            extra: BTreeMap::from([("rms".to_owned(), 2.0 * w)]),
        })
    }

    #[test]
    fn a_table_entry_is_nine_bytes() {
        let mut outcomes = Outcomes::new();
        outcomes.set_montecarlo(0..1000);
        let table = &outcomes.montecarlo;
        let bytes = table.w.capacity() * std::mem::size_of::<f64>()
            + table.state.capacity() * std::mem::size_of::<State>();
        assert_eq!(bytes, 9 * 1000);
    }

    #[test]
    fn the_table_keeps_w_of_its_range_and_the_map_everything_else() {
        let mut outcomes = Outcomes::new();
        // Held before the range is known (a resumed study's replay).
        assert!(outcomes.insert(12, run(1.2)));
        assert!(outcomes.insert(3, run(0.3)));
        outcomes.set_montecarlo(10..20);
        assert_eq!(outcomes.montecarlo_ids(), 10..20);
        assert!(outcomes.insert(15, run(1.5)));
        assert!(outcomes.insert(16, Err("diverged".into())));
        // First copy wins, in the table and in the map.
        assert!(!outcomes.insert(15, run(9.0)));
        assert!(!outcomes.insert(16, run(9.0)));
        assert!(!outcomes.insert(3, run(9.0)));
        assert_eq!(outcomes.response(12), Some(Ok(1.2)));
        assert_eq!(outcomes.response(15), Some(Ok(1.5)));
        assert_eq!(outcomes.response(16), Some(Err("diverged")));
        assert_eq!(outcomes.response(3), Some(Ok(0.3)));
        assert_eq!(outcomes.response(11), None);
        assert!(outcomes.contains(12) && outcomes.contains(16) && !outcomes.contains(11));
        // Only W of a Monte Carlo run is kept; other jobs keep everything.
        assert_eq!(outcomes.get(12), None);
        assert_eq!(outcomes.get(3), Some(&run(0.3)));
        assert_eq!(outcomes.len(), 4);
        assert_eq!(outcomes.montecarlo_held(), 3);
        assert!(!outcomes.montecarlo_complete());
        let map = outcomes.to_map();
        assert_eq!(map.len(), 4);
        assert_eq!(
            map[&15].as_ref().map(|o| (o.w, o.extra.len())),
            Ok((1.5, 0))
        );
        assert_eq!(map[&3], run(0.3));
        outcomes.retain_outside(|id| id != 3);
        assert_eq!(outcomes.len(), 3);
        assert!(outcomes.contains(16), "a table's error stays");
    }
}
