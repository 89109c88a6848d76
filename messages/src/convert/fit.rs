//! The one conversion between the fitter's types and their wire forms: the
//! fitted [`Surrogates`] as [`ModelWire`], a [`FitTask`] as [`FitTaskWire`].
//! Both are JSON with round-trip floats in a fixed-capacity zero-copy
//! payload (one message each per study), so the receiver rebuilds them bit
//! for bit. A failed fit travels as a model payload with `ok = 0` and its
//! message.

use crate::{
    FitTaskWire, MAX_FIT_TASK_BYTES, MAX_MODEL_BYTES, MessageError, ModelWire, text_of, wire_text,
};

use railopt_surrogate::{FitTask, Surrogates};

/// The JSON of `value`, if it fits `capacity` bytes; `what` names the
/// value and its size in the error (a payload is never cut).
fn json_within<T: serde::Serialize>(
    value: &T,
    field: &'static str,
    capacity: usize,
    what: impl FnOnce() -> String,
) -> Result<Vec<u8>, MessageError> {
    let json = serde_json::to_vec(value).map_err(|e| MessageError::Capacity {
        field,
        reason: e.to_string(),
    })?;
    if json.len() > capacity {
        return Err(MessageError::Capacity {
            field,
            reason: format!(
                "{} bytes encoded ({}), the wire holds {capacity}",
                json.len(),
                what()
            ),
        });
    }
    Ok(json)
}

/// Encodes a fit task; one too big for [`MAX_FIT_TASK_BYTES`] is an error.
pub fn encode_task(task: &FitTask) -> Result<Box<FitTaskWire>, MessageError> {
    let json = json_within(task, "fit task", MAX_FIT_TASK_BYTES, || {
        format!("{} training jobs", task.fit.len())
    })?;
    let mut wire = Box::new(FitTaskWire {
        len: json.len() as u32,
        reserved: 0,
        bytes: [0; MAX_FIT_TASK_BYTES],
    });
    wire.bytes[..json.len()].copy_from_slice(&json);
    Ok(wire)
}

/// Decodes a fit-task payload.
pub fn decode_task(wire: &FitTaskWire) -> Result<FitTask, String> {
    let len = (wire.len as usize).min(MAX_FIT_TASK_BYTES);
    serde_json::from_slice(&wire.bytes[..len]).map_err(|e| format!("corrupt fit-task payload: {e}"))
}

/// Encodes the surrogates; a set too big for [`MAX_MODEL_BYTES`] is an
/// error, never cut.
pub fn encode_surrogates(surrogates: &Surrogates) -> Result<Box<ModelWire>, MessageError> {
    let json = json_within(surrogates, "model", MAX_MODEL_BYTES, || {
        format!(
            "{} surrogates of {} centres",
            1 + surrogates.outputs.len(),
            surrogates.w.centres.len()
        )
    })?;
    let mut wire = empty(1, "");
    wire.len = json.len() as u32;
    wire.bytes[..json.len()].copy_from_slice(&json);
    Ok(wire)
}

/// The payload of a failed fit.
pub fn encode_failure(message: &str) -> Box<ModelWire> {
    empty(0, message)
}

fn empty(ok: u32, message: &str) -> Box<ModelWire> {
    Box::new(ModelWire {
        ok,
        len: 0,
        message: wire_text(message),
        bytes: [0; MAX_MODEL_BYTES],
    })
}

/// Decodes a payload; a failed fit arrives as `Err(message)`.
pub fn decode_surrogates(wire: &ModelWire) -> Result<Surrogates, String> {
    if wire.ok != 1 {
        return Err(text_of(&wire.message));
    }
    let len = (wire.len as usize).min(MAX_MODEL_BYTES);
    serde_json::from_slice(&wire.bytes[..len]).map_err(|e| format!("corrupt model payload: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use railopt_surrogate::{FitOptions, OutputSurrogate, fit};

    #[test]
    fn a_model_round_trips_bit_for_bit_and_a_failure_keeps_its_message() {
        let points: Vec<Vec<f64>> = (0..9)
            .map(|i| vec![f64::from(i % 3), f64::from(i / 3)])
            .collect();
        let values: Vec<f64> = points.iter().map(|p| (p[0] * 0.7).sin() + p[1]).collect();
        let model = fit(&points, &values, None, &FitOptions::default()).expect("fits");
        let travel: Vec<f64> = points.iter().map(|p| 1.0 / (1.0 + p[0] * p[1])).collect();
        let surrogates = Surrogates {
            w: model,
            outputs: vec![OutputSurrogate {
                output: "travel".into(),
                model: fit(&points, &travel, None, &FitOptions::default()).expect("fits"),
            }],
        };
        let back = decode_surrogates(&encode_surrogates(&surrogates).expect("fits the wire"))
            .expect("decodes");
        assert_eq!(back, surrogates);
        let probe = [0.37, 1.61];
        for (back, sent) in [
            (&back.w, &surrogates.w),
            (&back.outputs[0].model, &surrogates.outputs[0].model),
        ] {
            assert_eq!(
                back.predict(&probe).expect("predicts").value.to_bits(),
                sent.predict(&probe).expect("predicts").value.to_bits()
            );
        }
        assert_eq!(
            decode_surrogates(&encode_failure("singular system")),
            Err("singular system".to_owned())
        );
    }

    #[test]
    fn a_fit_task_round_trips_bit_for_bit() {
        let task = FitTask {
            fit: vec![(0, vec![0.1 + 0.2, 1e-300]), (3, vec![1.0 / 3.0, -0.0])],
            holdout: vec![(9, vec![2.5, 7.0])],
            bounds: vec![(0.0, 1.0), (-1.0, 1.0)],
            names: vec!["a".into(), "b".into()],
            options: FitOptions::paper(),
            outputs: vec!["secondary_travel_max_mm".into()],
            response: "w".into(),
        };
        let back = decode_task(&encode_task(&task).expect("fits the wire")).expect("decodes");
        assert_eq!(back, task);
        let bits = |t: &FitTask| -> Vec<u64> {
            t.fit
                .iter()
                .flat_map(|(_, p)| p.iter().map(|x| x.to_bits()))
                .collect()
        };
        assert_eq!(bits(&back), bits(&task));
        // A task larger than the payload is refused, never cut.
        let huge = FitTask {
            fit: (0..20_000).map(|id| (id, vec![1.0 / 3.0; 2])).collect(),
            ..task
        };
        let error = encode_task(&huge).expect_err("too big for the wire");
        assert!(error.to_string().contains("20000 training jobs"), "{error}");
    }
}
