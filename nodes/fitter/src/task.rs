//! A fit task: which simulations train the surrogate, which check it, in
//! which box, with which options.
//!
//! Whoever holds the study plan writes the task; the fitter needs nothing
//! else. Points enter the fit in task order, never in arrival order, so the
//! model is bit-identical whatever the number or timing of workers.

use serde::{Deserialize, Serialize};

use crate::{FitError, FitOptions, RbfModel, fit};

/// What to fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitTask {
    /// Training jobs: id and surrogate input, in design order.
    pub fit: Vec<(u64, Vec<f64>)>,
    /// Hold-out jobs: id and surrogate input.
    pub holdout: Vec<(u64, Vec<f64>)>,
    /// Training box, one `(lower, upper)` per input.
    pub bounds: Vec<(f64, f64)>,
    /// Factor names (for the model's report).
    pub names: Vec<String>,
    /// Fit options.
    pub options: FitOptions,
}

impl FitTask {
    /// Ids of every job the task needs, training first.
    pub fn job_ids(&self) -> impl Iterator<Item = u64> + '_ {
        self.fit.iter().chain(&self.holdout).map(|(id, _)| *id)
    }

    /// Fits the task. `w_of(id)` gives a job's ride index, `None` when it
    /// has no result yet, `Some(Err(message))` when its simulation failed.
    pub fn run(
        &self,
        w_of: impl Fn(u64) -> Option<Result<f64, String>>,
    ) -> Result<RbfModel, FitError> {
        let collect = |jobs: &[(u64, Vec<f64>)]| -> Result<(Vec<Vec<f64>>, Vec<f64>), FitError> {
            let mut points = Vec::with_capacity(jobs.len());
            let mut values = Vec::with_capacity(jobs.len());
            for (job_id, point) in jobs {
                let w = w_of(*job_id)
                    .ok_or(FitError::MissingResult { job_id: *job_id })?
                    .map_err(|message| FitError::JobFailed {
                        job_id: *job_id,
                        message,
                    })?;
                points.push(point.clone());
                values.push(w);
            }
            Ok((points, values))
        };
        let (points, values) = collect(&self.fit)?;
        let mut model = fit(&points, &values, Some(&self.bounds), &self.options)?;
        if !self.names.is_empty() {
            model = model.with_names(self.names.clone())?;
        }
        if self.holdout.is_empty() {
            return Ok(model);
        }
        let (points, values) = collect(&self.holdout)?;
        let holdout = model.holdout(&points, &values)?;
        Ok(model.with_holdout(holdout))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn task() -> FitTask {
        let point = |i: u64| vec![i as f64, ((i * 7) % 5) as f64];
        FitTask {
            fit: (0..8).map(|i| (i, point(i))).collect(),
            holdout: (20..23).map(|i| (i, point(i - 19))).collect(),
            bounds: vec![(0.0, 8.0), (0.0, 4.0)],
            names: vec!["a".into(), "b".into()],
            options: FitOptions::default(),
        }
    }

    fn value(point: &[f64]) -> f64 {
        1.0 + 0.3 * point[0] - 0.2 * point[1]
    }

    #[test]
    fn the_model_interpolates_the_training_jobs_in_task_order() {
        let task = task();
        let values: BTreeMap<u64, f64> = task
            .fit
            .iter()
            .chain(&task.holdout)
            .map(|(id, p)| (*id, value(p)))
            .collect();
        let model = task
            .run(|id| values.get(&id).map(|w| Ok(*w)))
            .expect("fits");
        for (_, point) in &task.fit {
            let predicted = model.predict(point).expect("predicts").value;
            assert!((predicted - value(point)).abs() < 1e-8);
        }
        assert_eq!(model.names, vec!["a".to_owned(), "b".to_owned()]);
        let holdout = model.metrics.holdout.as_ref().expect("hold-out metrics");
        assert_eq!(holdout.n, task.holdout.len());
    }

    #[test]
    fn a_missing_or_failed_job_is_named() {
        let task = task();
        let missing = task.run(|id| (id != 3).then_some(Ok(1.0))).unwrap_err();
        assert!(
            matches!(missing, FitError::MissingResult { job_id: 3 }),
            "{missing}"
        );
        let failed = task
            .run(|id| {
                Some(if id == 21 {
                    Err("diverged".into())
                } else {
                    Ok(id as f64)
                })
            })
            .unwrap_err();
        assert!(
            matches!(&failed, FitError::JobFailed { job_id: 21, message } if message == "diverged"),
            "{failed}"
        );
    }
}
