//! A fit task: which simulations train the surrogates, which check them, in
//! which box, with which options, and which outputs beside W get a
//! surrogate of their own (the constrained ones).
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
    /// Outputs beside W that get a surrogate each, fitted like W's.
    #[serde(default)]
    pub outputs: Vec<String>,
    /// The response the study optimises, whose surrogate is
    /// [`Surrogates::w`]: the ride index ([`W_OUTPUT`]) unless the study
    /// names another output.
    #[serde(default = "w_output")]
    pub response: String,
}

fn w_output() -> String {
    W_OUTPUT.to_owned()
}

/// The name under which [`FitTask::run`] asks for a job's ride index.
pub const W_OUTPUT: &str = "w";

/// The surrogate of one output beside W.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSurrogate {
    /// The output's name.
    pub output: String,
    /// Its surrogate.
    pub model: RbfModel,
}

/// Every surrogate of a study: the response's (W's unless the study names
/// another objective), and one per constrained output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Surrogates {
    /// The response the study optimises (the ride index W by default).
    pub w: RbfModel,
    /// The outputs beside W, in task order.
    pub outputs: Vec<OutputSurrogate>,
}

impl Surrogates {
    /// The surrogate of `output`.
    pub fn output(&self, output: &str) -> Option<&RbfModel> {
        self.outputs
            .iter()
            .find(|surrogate| surrogate.output == output)
            .map(|surrogate| &surrogate.model)
    }
}

impl FitTask {
    /// Ids of every job the task needs, training first.
    pub fn job_ids(&self) -> impl Iterator<Item = u64> + '_ {
        self.fit.iter().chain(&self.holdout).map(|(id, _)| *id)
    }

    /// Fits the task. `value_of(id, output)` gives a job's value of
    /// `output` ([`W_OUTPUT`] for the ride index): `None` when the job has
    /// no result yet, `Some(Err(message))` when its simulation failed,
    /// `Some(Ok(None))` when the run did not report that output.
    pub fn run(
        &self,
        value_of: impl Fn(u64, &str) -> Option<Result<Option<f64>, String>>,
    ) -> Result<Surrogates, FitError> {
        let collect = |jobs: &[(u64, Vec<f64>)],
                       output: &str|
         -> Result<(Vec<Vec<f64>>, Vec<f64>), FitError> {
            let mut points = Vec::with_capacity(jobs.len());
            let mut values = Vec::with_capacity(jobs.len());
            for (job_id, point) in jobs {
                let value = value_of(*job_id, output)
                    .ok_or(FitError::MissingResult { job_id: *job_id })?
                    .map_err(|message| FitError::JobFailed {
                        job_id: *job_id,
                        message,
                    })?
                    .ok_or_else(|| FitError::MissingOutput {
                        job_id: *job_id,
                        output: output.to_owned(),
                    })?;
                points.push(point.clone());
                values.push(value);
            }
            Ok((points, values))
        };
        let fit_output = |output: &str| -> Result<RbfModel, FitError> {
            let (points, values) = collect(&self.fit, output)?;
            let mut model = fit(&points, &values, Some(&self.bounds), &self.options)?;
            if !self.names.is_empty() {
                model = model.with_names(self.names.clone())?;
            }
            if self.holdout.is_empty() {
                return Ok(model);
            }
            let (points, values) = collect(&self.holdout, output)?;
            let holdout = model.holdout(&points, &values)?;
            Ok(model.with_holdout(holdout))
        };
        Ok(Surrogates {
            w: fit_output(&self.response)?,
            outputs: self
                .outputs
                .iter()
                .map(|output| {
                    Ok(OutputSurrogate {
                        output: output.clone(),
                        model: fit_output(output)?,
                    })
                })
                .collect::<Result<_, FitError>>()?,
        })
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
            outputs: vec!["travel".into()],
            response: W_OUTPUT.into(),
        }
    }

    fn travel(point: &[f64]) -> f64 {
        4.0 - 0.1 * point[0] * point[1]
    }

    fn value(point: &[f64]) -> f64 {
        1.0 + 0.3 * point[0] - 0.2 * point[1]
    }

    /// W and the travel of every job of the task, by id.
    fn outputs(task: &FitTask) -> BTreeMap<u64, (f64, f64)> {
        task.fit
            .iter()
            .chain(&task.holdout)
            .map(|(id, p)| (*id, (value(p), travel(p))))
            .collect()
    }

    #[test]
    fn every_output_is_interpolated_at_the_training_jobs_in_task_order() {
        let task = task();
        let known = outputs(&task);
        let surrogates = task
            .run(|id, output| {
                known.get(&id).map(|(w, travel)| {
                    Ok(match output {
                        W_OUTPUT => Some(*w),
                        "travel" => Some(*travel),
                        _ => None,
                    })
                })
            })
            .expect("fits");
        let travel_model = surrogates.output("travel").expect("a travel surrogate");
        for (_, point) in &task.fit {
            let w = surrogates.w.predict(point).expect("predicts").value;
            assert!((w - value(point)).abs() < 1e-8);
            let t = travel_model.predict(point).expect("predicts").value;
            assert!((t - travel(point)).abs() < 1e-8);
        }
        assert_eq!(surrogates.w.names, vec!["a".to_owned(), "b".to_owned()]);
        for model in [&surrogates.w, travel_model] {
            let holdout = model.metrics.holdout.as_ref().expect("hold-out metrics");
            assert_eq!(holdout.n, task.holdout.len());
        }
        // The travel's hold-out figures are the travel's, not W's.
        let actual = &travel_model
            .metrics
            .holdout
            .as_ref()
            .expect("hold-out")
            .actual;
        let expected: Vec<f64> = task.holdout.iter().map(|(_, p)| travel(p)).collect();
        assert_eq!(actual, &expected);
        assert!(surrogates.output("w").is_none());
    }

    #[test]
    fn a_missing_or_failed_job_or_a_missing_output_is_named() {
        let task = task();
        let missing = task
            .run(|id, _| (id != 3).then_some(Ok(Some(1.0 + id as f64))))
            .unwrap_err();
        assert!(
            matches!(missing, FitError::MissingResult { job_id: 3 }),
            "{missing}"
        );
        let failed = task
            .run(|id, _| {
                Some(if id == 21 {
                    Err("diverged".into())
                } else {
                    Ok(Some(id as f64))
                })
            })
            .unwrap_err();
        assert!(
            matches!(&failed, FitError::JobFailed { job_id: 21, message } if message == "diverged"),
            "{failed}"
        );
        let known = outputs(&task);
        let unreported = task
            .run(|id, output| {
                known
                    .get(&id)
                    .map(|(w, _)| Ok((output == W_OUTPUT).then_some(*w)))
            })
            .unwrap_err();
        assert!(
            matches!(&unreported, FitError::MissingOutput { job_id: 0, output } if output == "travel"),
            "{unreported}"
        );
        assert!(unreported.to_string().contains("travel"), "{unreported}");
    }
}
