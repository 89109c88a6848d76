//! The fitter node: collects the training and hold-out results from the
//! planner's `accepted` stream, fits the surrogate once the training set is
//! complete, and publishes the model (history 1, so a late analyzer still
//! gets it).
//!
//! The node knows nothing about study plans (it depends on the surrogate
//! library and the wire contract alone): it is given a [`FitTask`], the list
//! of job ids with their surrogate inputs, the training box and the fit
//! options.

pub mod cli;

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::SynchronousMultiplexing;
use iceoryx2::service::Service;
use railopt_messages::{self as msg, JobResult, MessageError, fail, status, study_state, text_of};

use railopt_messages::convert::fit::{decode_task, encode_failure, encode_surrogates};
use railopt_surrogate::{FitTask, Surrogates, W_OUTPUT};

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

/// Runs the fitter in the domain of `config` until the study ends.
/// Returns the surrogates it published.
pub fn run_fitter<S: Service>(config: &Config, task: &FitTask) -> Result<Surrogates, FitterError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-fitter")?;
    let msg::Inbox {
        subscriber: accepted_sub,
        listener: accepted_listener,
    } = msg::inbox(&node, &msg::ACCEPTED_TOPIC)?;
    msg::announce_consumer(&node)?;
    let models = msg::outbox(&node, &msg::MODEL_TOPIC)?;
    let msg::Inbox {
        subscriber: status_sub,
        listener: status_listener,
    } = msg::inbox(&node, &msg::STATUS_TOPIC)?;

    let wanted: std::collections::BTreeSet<u64> = task.job_ids().collect();
    let mut results = BTreeMap::new();
    let mut model: Option<Surrogates> = None;
    msg::run_node_loop(
        &[&accepted_listener, &status_listener],
        msg::IDLE_CHECK_INTERVAL,
        || -> Result<ControlFlow<()>, FitterError> {
            while let Some(sample) = accepted_sub
                .receive()
                .map_err(fail(msg::ACCEPTED, "receiving"))?
            {
                if wanted.contains(&sample.job_id) {
                    results.entry(sample.job_id).or_insert(*sample);
                }
            }
            if model.is_none() && results.len() == wanted.len() {
                let started = std::time::Instant::now();
                let fitted = task
                    .run(|id, output| {
                        results.get(&id).map(|r: &JobResult| {
                            if r.status == status::OK {
                                Ok(if output == W_OUTPUT {
                                    Some(r.outputs.w)
                                } else {
                                    r.outputs.value(output)
                                })
                            } else {
                                Err(text_of(&r.message))
                            }
                        })
                    })
                    .map_err(|e| e.to_string());
                railopt_messages::log_line!(
                    "railopt-fitter: fitted in {:.3} s",
                    started.elapsed().as_secs_f64()
                );
                let wire = match &fitted {
                    Ok(m) => encode_surrogates(m)?,
                    Err(message) => encode_failure(message),
                };
                models.post_large(&wire)?;
                model = Some(fitted.map_err(FitterError::Fit)?);
            }
            while let Some(sample) = status_sub
                .receive()
                .map_err(fail(msg::STATUS, "receiving"))?
            {
                match sample.state {
                    study_state::FINISHED => return Ok(ControlFlow::Break(())),
                    study_state::FAILED => {
                        return Err(FitterError::StudyFailed(text_of(&sample.message)));
                    }
                    _ => {}
                }
            }
            Ok(ControlFlow::Continue(()))
        },
    )?
    .done_or(FitterError::Interrupted)?;
    model.ok_or(FitterError::Fit(
        "the study finished before the surrogate was fitted".into(),
    ))
}

/// Waits for the study's fit task, which the planner publishes once from
/// the study plan (history 1, so a fitter started before or after the
/// planner receives it the same way). Returns early when the study fails
/// or a signal arrives.
pub fn receive_fit_task<S: Service>(config: &Config) -> Result<FitTask, FitterError>
where
    Listener<S>: SynchronousMultiplexing,
{
    let node = msg::join_study::<S>(config, "railopt-fitter-task")?;
    let msg::Inbox {
        subscriber: task_sub,
        listener: task_listener,
    } = msg::inbox(&node, &msg::FIT_TASK_TOPIC)?;
    let msg::Inbox {
        subscriber: status_sub,
        listener: status_listener,
    } = msg::inbox(&node, &msg::STATUS_TOPIC)?;
    let mut check = || -> Result<ControlFlow<FitTask>, FitterError> {
        if let Some(sample) = task_sub
            .receive()
            .map_err(fail(msg::FIT_TASK, "receiving"))?
        {
            return decode_task(&sample)
                .map(ControlFlow::Break)
                .map_err(FitterError::Fit);
        }
        while let Some(sample) = status_sub
            .receive()
            .map_err(fail(msg::STATUS, "receiving"))?
        {
            if sample.state == study_state::FAILED {
                return Err(FitterError::StudyFailed(text_of(&sample.message)));
            }
        }
        Ok(ControlFlow::Continue(()))
    };
    // The task may be in the service's history already: no wake-up for it.
    if let ControlFlow::Break(task) = check()? {
        return Ok(task);
    }
    msg::run_node_loop(
        &[&task_listener, &status_listener],
        msg::IDLE_CHECK_INTERVAL,
        &mut check,
    )?
    .done_or(FitterError::Interrupted)
}
