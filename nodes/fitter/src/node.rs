//! The fitter node: collects the training and hold-out results from the
//! planner's `accepted` stream, fits the surrogate once the training set is
//! complete, and publishes the model (history 1, so a late analyzer still
//! gets it).
//!
//! The node knows nothing about study plans (the planner crate depends on
//! this one, not the other way round): it is given a [`FitTask`], the list
//! of job ids with their surrogate inputs, the training box and the fit
//! options. Points enter the fit in task order, never in arrival order, so
//! the model is bit-identical whatever the number or timing of workers.

use std::collections::BTreeMap;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{CallbackProgression, EventId, SynchronousMultiplexing, WaitSetBuilder};
use iceoryx2::service::Service;
use iceoryx2::waitset::WaitSetRunResult;
use railopt_messages::{
    self as msg, JobResult, MAX_MODEL_BYTES, MessageError, ModelWire, StudyStatus, event_id, fail,
    status, study_state, text_of, wire_text,
};
use serde::{Deserialize, Serialize};

use crate::{FitOptions, RbfModel, fit};

/// What to fit: written by whoever holds the study plan.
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

/// Fitter failures.
#[derive(Debug, thiserror::Error)]
pub enum FitterError {
    /// Messaging failed.
    #[error(transparent)]
    Message(#[from] MessageError),
    /// A training or hold-out job failed, or the fit failed.
    #[error("{0}")]
    Fit(String),
    /// The study failed elsewhere.
    #[error("the study failed: {0}")]
    StudyFailed(String),
    /// SIGINT/SIGTERM.
    #[error("interrupted by a signal")]
    Interrupted,
}

/// Encodes a model into its wire payload; a model too big for
/// [`MAX_MODEL_BYTES`] is an error, never cut.
pub fn encode_model(model: &RbfModel) -> Result<Box<ModelWire>, MessageError> {
    let json = serde_json::to_vec(model).map_err(|e| MessageError::Capacity {
        field: "model",
        reason: e.to_string(),
    })?;
    if json.len() > MAX_MODEL_BYTES {
        return Err(MessageError::Capacity {
            field: "model",
            reason: format!(
                "{} bytes encoded ({} centres), the wire holds {MAX_MODEL_BYTES}",
                json.len(),
                model.centres.len()
            ),
        });
    }
    let mut wire = Box::new(ModelWire {
        ok: 1,
        len: json.len() as u32,
        message: Default::default(),
        bytes: [0; MAX_MODEL_BYTES],
    });
    wire.bytes[..json.len()].copy_from_slice(&json);
    Ok(wire)
}

/// Decodes a model payload; a failed fit arrives as `Err(message)`.
pub fn decode_model(wire: &ModelWire) -> Result<RbfModel, String> {
    if wire.ok != 1 {
        return Err(text_of(&wire.message));
    }
    let len = (wire.len as usize).min(MAX_MODEL_BYTES);
    serde_json::from_slice(&wire.bytes[..len]).map_err(|e| format!("corrupt model payload: {e}"))
}

/// Fits the task from collected results (in task order).
pub fn fit_task(task: &FitTask, results: &BTreeMap<u64, JobResult>) -> Result<RbfModel, String> {
    let collect = |jobs: &[(u64, Vec<f64>)]| -> Result<(Vec<Vec<f64>>, Vec<f64>), String> {
        let mut points = Vec::with_capacity(jobs.len());
        let mut values = Vec::with_capacity(jobs.len());
        for (id, point) in jobs {
            let result = results.get(id).ok_or(format!("job {id} has no result"))?;
            if result.status != status::OK {
                return Err(format!(
                    "training/hold-out job {id} failed: {}",
                    text_of(&result.message)
                ));
            }
            points.push(point.clone());
            values.push(result.outputs.w);
        }
        Ok((points, values))
    };
    let (points, values) = collect(&task.fit)?;
    let model = fit(&points, &values, Some(&task.bounds), &task.options)
        .map_err(|e| format!("surrogate fit failed: {e}"))?;
    let model = if task.names.is_empty() {
        model
    } else {
        model
            .with_names(task.names.clone())
            .map_err(|e| e.to_string())?
    };
    if task.holdout.is_empty() {
        return Ok(model);
    }
    let (points, values) = collect(&task.holdout)?;
    let holdout = model
        .holdout(&points, &values)
        .map_err(|e| format!("hold-out check failed: {e}"))?;
    Ok(model.with_holdout(holdout))
}

/// Runs the fitter in the domain of `config` until the study ends.
/// Returns the model it published.
pub fn run_fitter<S: Service>(config: &Config, task: &FitTask) -> Result<RbfModel, FitterError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-fitter")?;
    let accepted = msg::open_pubsub::<S, JobResult>(&node, &msg::ACCEPTED_SPEC)?;
    let accepted_sub = accepted
        .subscriber_builder()
        .buffer_size(msg::ACCEPTED_BUFFER)
        .create()
        .map_err(fail(msg::ACCEPTED, "creating a subscriber"))?;
    let accepted_listener = msg::listener(&node, msg::ACCEPTED)?;
    msg::announce_consumer(&node)?;
    let model_service = msg::open_pubsub::<S, ModelWire>(&node, &msg::MODEL_SPEC)?;
    let model_pub = msg::blocking_publisher(&model_service, msg::MODEL)?;
    let model_notifier = msg::notifier(&node, msg::MODEL)?;
    let status_sub = msg::subscriber(
        &msg::open_pubsub::<S, StudyStatus>(&node, &msg::STATUS_SPEC)?,
        msg::STATUS,
    )?;
    let status_listener = msg::listener(&node, msg::STATUS)?;

    let waitset = WaitSetBuilder::new()
        .create::<S>()
        .map_err(fail("waitset", "creating"))?;
    let _a = waitset
        .attach_notification(&accepted_listener)
        .map_err(fail("waitset", "attaching"))?;
    let _s = waitset
        .attach_notification(&status_listener)
        .map_err(fail("waitset", "attaching"))?;
    let _t = waitset
        .attach_interval(msg::IDLE_CHECK_INTERVAL)
        .map_err(fail("waitset", "attaching"))?;

    let wanted: std::collections::BTreeSet<u64> = task
        .fit
        .iter()
        .chain(&task.holdout)
        .map(|(id, _)| *id)
        .collect();
    let mut results = BTreeMap::new();
    let mut model: Option<RbfModel> = None;
    loop {
        let run = waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .map_err(fail("waitset", "waiting"))?;
        if matches!(
            run,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            return Err(FitterError::Interrupted);
        }
        accepted_listener
            .try_wait(|_| {})
            .map_err(fail(msg::ACCEPTED, "draining"))?;
        status_listener
            .try_wait(|_| {})
            .map_err(fail(msg::STATUS, "draining"))?;
        while let Some(sample) = accepted_sub
            .receive()
            .map_err(fail(msg::ACCEPTED, "receiving"))?
        {
            if wanted.contains(&sample.job_id) {
                results.entry(sample.job_id).or_insert(*sample);
            }
        }
        if model.is_none() && results.len() == wanted.len() {
            let fitted = fit_task(task, &results);
            let wire = match &fitted {
                Ok(m) => encode_model(m)?,
                Err(message) => {
                    let mut wire = Box::new(ModelWire {
                        ok: 0,
                        len: 0,
                        message: wire_text(message),
                        bytes: [0; MAX_MODEL_BYTES],
                    });
                    wire.ok = 0;
                    wire
                }
            };
            let sample = model_pub
                .loan_uninit()
                .map_err(fail(msg::MODEL, "loaning"))?;
            let sample = sample.write_payload(*wire);
            sample.send().map_err(fail(msg::MODEL, "publishing"))?;
            model_notifier
                .notify_with_custom_event_id(EventId::new(event_id::SENT))
                .map_err(fail(msg::MODEL, "notifying"))?;
            model = Some(fitted.map_err(FitterError::Fit)?);
        }
        while let Some(sample) = status_sub
            .receive()
            .map_err(fail(msg::STATUS, "receiving"))?
        {
            match sample.state {
                study_state::FINISHED => {
                    return model.ok_or(FitterError::Fit(
                        "the study finished before the surrogate was fitted".into(),
                    ));
                }
                study_state::FAILED => {
                    return Err(FitterError::StudyFailed(text_of(&sample.message)));
                }
                _ => {}
            }
        }
    }
}
