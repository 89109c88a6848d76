//! The hybrid solver (`hybrid`, the study's): the track's steady state
//! from [`super::freq`] plus, on a curve, the curve's own response,
//! stepped with the machinery of [`super::time`].

use super::time::{SampledRun, StepTiming, segments_at};
use super::{CheckedCase, RawSignals, Signals};
use crate::curve::{CurveGeometry, Segment};
use crate::error::SimError;
use crate::track::Harmonics;

impl CheckedCase {
    /// The hybrid solver: the frequency domain's periodic steady state of
    /// the track, plus on a curve the curve's own response, stepped with
    /// the time solver's scheme and step from rest. The model is linear,
    /// so the two add exactly; the track part carries no warm-up transient
    /// and no hold error, and the curve part starts where it is still zero
    /// (every position on the tangent), so no warm-up is needed at all.
    ///
    /// The curve's inputs are linear in time wherever every position stays
    /// on one segment of the layout (zero on the tangent, a ramp in the
    /// transition, constant on the circle), so between two samples whose
    /// positions lie on the same segments the steps' inputs are
    /// interpolated from the two samples' inputs; only across a segment's
    /// end are they worked out step by step.
    pub(super) fn run_hybrid(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        let mut raw = self.freq_response(harmonics)?;
        if let Some(curve) = &self.curve {
            self.add_curve_response(curve, &mut raw)?;
        }
        Ok(self.finish(raw))
    }

    /// Adds the curve's own response (see [`Self::run_hybrid`]) to `raw`.
    fn add_curve_response(
        &self,
        curve: &CurveGeometry,
        raw: &mut RawSignals,
    ) -> Result<(), SimError> {
        let StepTiming { per_sample, dt, .. } = self.step_timing();
        let model = &self.model;
        let forced = self.forced_dofs();
        let m = forced.len();
        let disc = self.discretised(&forced, dt, per_sample)?;
        let left_rows = self.left_rail_rows(&forced);
        let mut forces = self.curve_forces(curve, &forced, &left_rows);
        let moments = curve.roll_moment.then_some(forces.moment_offsets_m);
        let time_of = |step: usize| step as f64 * dt;
        let segments = |step: usize| {
            segments_at(
                curve,
                self.speed_m_s,
                &model.delays_m,
                moments,
                time_of(step),
            )
        };
        let record = self.record;
        let mut samples = SampledRun::new(disc.states(), m, record);
        let mut stepping = disc.start(&vec![0.0; disc.states()], &vec![0.0; m]);
        // The first sample the curve's inputs reach: the response is zero
        // before it.
        let mut started = None;
        let mut now = vec![0.0; m];
        let mut next = vec![0.0; m];
        let mut block = vec![0.0; per_sample * m];
        let mut ends = vec![0.0; 2 * m];
        for sample in 0..record {
            samples.set(sample, stepping.shifted(), &now);
            if sample + 1 == record {
                break;
            }
            let (first, last) = (sample * per_sample, (sample + 1) * per_sample);
            let end = segments(last);
            // Until a position leaves the tangent the curve's inputs, and so
            // its response, are zero.
            if started.is_none() && end.iter().all(|s| *s == Segment::Tangent) {
                continue;
            }
            started.get_or_insert(sample);
            next.fill(0.0);
            forces.add(time_of(last), &mut next);
            if segments(first) == end {
                ends[..m].copy_from_slice(&now);
                ends[m..].copy_from_slice(&next);
                disc.advance_ramp(&mut stepping, &ends);
            } else {
                block.fill(0.0);
                for (k, step) in block.chunks_exact_mut(m.max(1)).enumerate() {
                    forces.add(time_of(first + k), step);
                }
                disc.advance(&mut stepping, per_sample, &block);
            }
            std::mem::swap(&mut now, &mut next);
        }
        let outputs = self.stepped_outputs(&disc, &forced)?;
        let from = started.unwrap_or(record);
        samples.add_outputs(from, &outputs, &mut raw.accelerations, &mut raw.limits);
        self.add_curve_limit_parts(curve, per_sample, dt, &mut raw.limits);
        Ok(())
    }
}
