//! The time-stepping solver (`time`): the vehicle started in static
//! equilibrium before the record and stepped with the exact
//! first-order-hold scheme of [`crate::solver`], driven at every step by
//! the track's forces and, on a curve, by the cant and the roll moments.
//! The hybrid's curve part is stepped with the same step, scheme, curve
//! inputs and outputs, and gets the same closed-form curve terms of the
//! limits, all from here.

use num_complex::Complex64;

use super::freq::{Phasors, RailCoupling, add_harmonic, delay_table, inverse_fft};
use super::scratch::{keep, scratch, zeroed};
use super::{CheckedCase, RawSignals, Signals, WHEELSETS};
use crate::curve::{CurveGeometry, Segment};
use crate::error::SimError;
use crate::fft::inverse_plan;
use crate::lanes;
use crate::limits::{AIR_SPRINGS, AXLE_BOXES, SparseOutput};
use crate::solver::Discretised;
use crate::track::{self, Harmonics};
use crate::vehicle::{
    BODY_ROLL, CheckedVehicle, FRONT_BOGIE, RAIL_INPUTS, REAR_BOGIE, inverse_of_mass,
};

/// Most time steps the stepper takes in one block. Between two samples it
/// takes a sample interval at a time, through the warm-up (nothing
/// recorded) this many; a block's matrices are stored for every length up
/// to this.
const MAX_BLOCK: usize = 32;

impl CheckedCase {
    /// The time solver: from static equilibrium `warmup_s` before the
    /// record to its end, the curve's inputs and limit terms added to the
    /// track's.
    pub(super) fn run_time(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        let settings = &self.case.settings;
        let v = self.speed_m_s;
        let StepTiming {
            rate_hz: rate,
            per_sample,
            dt,
        } = self.step_timing();
        let warmup_steps = (settings.warmup_s / dt).ceil() as usize;

        let model = &self.model;
        let dofs = model.dofs();
        let forced = self.forced_dofs();
        let block = MAX_BLOCK;
        let disc = self.discretised(&forced, dt, block)?;

        // A period of the track holds a whole number of steps.
        let period = self.samples * per_sample;
        let held = harmonics.hold_compensated(v, dt);
        let track_forces = self.track_forces(&held, &forced, per_sample)?;
        let m = forced.len();
        let left_rows = self.left_rail_rows(&forced);
        let time_of = |step: usize| {
            if step >= warmup_steps {
                (step - warmup_steps) as f64 * dt
            } else {
                -((warmup_steps - step) as f64) * dt
            }
        };
        // Where in the period the track is after `step` steps.
        let period_index =
            |step: usize| (step as i64 - warmup_steps as i64).rem_euclid(period as i64) as usize;
        // The inputs after `step` steps: the track's, and on a curve the
        // cant under each wheelset (left rail) and the roll moment.
        let mut curve_forces = self
            .curve
            .as_ref()
            .map(|curve| self.curve_forces(curve, &forced, &left_rows));
        // `index` is `period_index(step)`, which a caller that goes step by
        // step keeps without a division per step.
        let force_at =
            |curve_forces: &mut Option<CurveForces>, step: usize, index: usize, f: &mut [f64]| {
                f.copy_from_slice(&track_forces[index * m..(index + 1) * m]);
                if let Some(curve_forces) = curve_forces {
                    curve_forces.add(time_of(step), f);
                }
            };

        // Static equilibrium with the rail under the vehicle at the start.
        let mut forces = vec![0.0; block * m];
        force_at(&mut curve_forces, 0, period_index(0), &mut forces[..m]);
        let mut full = nalgebra::DVector::zeros(dofs);
        for (c, &dof) in forced.iter().enumerate() {
            full[dof] = forces[c];
        }
        let q0 = model
            .stiffness
            .clone()
            .lu()
            .solve(&full)
            .ok_or(SimError::SingularSystem { freq_hz: 0.0 })?;
        let mut x = vec![0.0; disc.states()];
        x[..dofs].copy_from_slice(q0.as_slice());
        let mut stepping = disc.start(&x, &forces[..m]);

        let outputs = self.stepped_outputs(&disc, &forced)?;
        let mut limit_values = self.limit_rail_parts(harmonics)?;
        let mut limit_signals: Vec<Vec<f64>> = limit_values
            .iter_mut()
            .map(|part| part.take().unwrap_or_else(|| zeroed(self.record)))
            .collect();

        let record = self.record;
        let mut samples = SampledRun::new(disc.states(), m, record);
        // Sample j is taken after warmup + j·per_sample steps.
        let mut step = 0;
        let mut f = vec![0.0; m];
        for sample in 0..record {
            let record_at = warmup_steps + sample * per_sample;
            while step < record_at {
                let len = block.min(record_at - step);
                let index = period_index(step);
                if self.curve.is_none() && index + len <= period {
                    // The track's inputs as they are: no copy.
                    let inputs = &track_forces[index * m..(index + len) * m];
                    disc.advance(&mut stepping, len, inputs);
                } else {
                    // The track's inputs, across the period's end if need be.
                    let first = len.min(period - index);
                    forces[..first * m]
                        .copy_from_slice(&track_forces[index * m..(index + first) * m]);
                    forces[first * m..len * m].copy_from_slice(&track_forces[..(len - first) * m]);
                    if let Some(curve_forces) = &mut curve_forces {
                        curve_forces.add_block(step, len, &time_of, &mut forces[..len * m]);
                    }
                    disc.advance(&mut stepping, len, &forces);
                }
                step += len;
            }
            force_at(&mut curve_forces, step, period_index(step), &mut f);
            samples.set(sample, stepping.shifted(), &f);
        }
        keep(track_forces);
        let mut accelerations: [Vec<f64>; 3] = std::array::from_fn(|_| zeroed(record));
        samples.add_outputs(0, &outputs, &mut accelerations, &mut limit_signals);
        if let Some(curve) = &self.curve {
            self.add_curve_limit_parts(curve, per_sample, dt, &mut limit_signals);
        }
        Ok(self.finish(RawSignals {
            rate_hz: rate,
            accelerations,
            limits: limit_signals,
        }))
    }

    /// The steps of the time solver and of the hybrid's curve part: a
    /// sample interval holds a whole number of them.
    pub(super) fn step_timing(&self) -> StepTiming {
        let rate = self.samples as f64 / self.period_s;
        let sample_dt = 1.0 / rate;
        let per_sample = ((sample_dt / self.case.settings.time_step_s).round() as usize).max(1);
        StepTiming {
            rate_hz: rate,
            per_sample,
            dt: sample_dt / per_sample as f64,
        }
    }

    /// The DOFs the stepper's input vector drives: those the rails move
    /// (rows of the rail-input matrices that are not zero), and the car
    /// body's and the bogies' roll when the curve's roll moments act on
    /// them.
    pub(super) fn forced_dofs(&self) -> Vec<usize> {
        let model = &self.model;
        let mut forced: Vec<usize> = (0..model.dofs())
            .filter(|&i| {
                (0..RAIL_INPUTS).any(|j| {
                    model.rail_stiffness[(i, j)] != 0.0 || model.rail_damping[(i, j)] != 0.0
                })
            })
            .collect();
        if self.roll_moment() {
            for dof in ROLLED_DOFS {
                if !forced.contains(&dof) {
                    forced.push(dof);
                }
            }
            forced.sort_unstable();
        }
        forced
    }

    fn roll_moment(&self) -> bool {
        self.curve.as_ref().is_some_and(|c| c.roll_moment)
    }

    /// The model discretised with step `dt` for the inputs `forced`, in
    /// blocks of up to `block` steps.
    pub(super) fn discretised(
        &self,
        forced: &[usize],
        dt: f64,
        block: usize,
    ) -> Result<Discretised, SimError> {
        let model = &self.model;
        Discretised::new(
            [&model.mass, &model.damping, &model.stiffness],
            forced,
            dt,
            block,
        )
    }

    /// The track's generalised forces on the `forced` DOFs after each of
    /// the `samples · per_sample` steps of one period, step after step.
    /// Harmonic k of the track drives them with `(K_u + iω C_u) u` (as in
    /// the frequency domain), `ω t = 2π k j / (samples · per_sample)` after
    /// j steps. The steps `q · per_sample + r` (q = 0..samples) sample it at
    /// bin k of `samples` points with the phase `2π k r / (samples ·
    /// per_sample)`, so per r one inverse FFT of the sample count gives the
    /// exact forces at those steps.
    fn track_forces(
        &self,
        harmonics: &Harmonics,
        forced: &[usize],
        per_sample: usize,
    ) -> Result<Vec<f64>, SimError> {
        let samples = self.samples;
        let period = samples * per_sample;
        if period as u64 > track::MAX_POINTS {
            return Err(SimError::TooLarge {
                what: "time steps per period of the track",
                count: period as u64,
                limit: track::MAX_POINTS,
            });
        }
        let m = forced.len();
        let coupling = RailCoupling::new(&self.model, forced);
        let delays = delay_table(&self.model.delays_m, harmonics);
        let mut force = vec![Complex64::new(0.0, 0.0); self.model.dofs()];
        let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
        // Per forced row, the amplitude of each harmonic.
        let mut amplitudes = vec![Vec::with_capacity(harmonics.left.len()); m];
        for i in 0..harmonics.left.len() {
            let k = harmonics.first_k + i;
            let omega = self.speed_m_s * harmonics.omega(i);
            let rails = [harmonics.left[i], harmonics.right[i]];
            coupling.delayed(delays.at(k), rails, &mut inputs);
            coupling.force(omega, &inputs, &mut force);
            for (row, &dof) in amplitudes.iter_mut().zip(forced) {
                row.push(force[dof]);
            }
        }
        let inverse = inverse_plan(samples);
        let mut spectrum = inverse.make_input_vec();
        let mut out = scratch(period * m);
        // Per step r of a sample interval, each forced row's forces at every
        // sample, then spread over the steps q · per_sample + r (rows the
        // track does not drive get zeros).
        let mut rows = scratch(m * samples);
        for r in 0..per_sample {
            let angle = std::f64::consts::TAU * r as f64 / period as f64;
            let shift = Phasors::new(harmonics.last_k(), |k| {
                [Complex64::from_polar(1.0, angle * k as f64)]
            });
            let shifts: Vec<Complex64> = (0..harmonics.left.len())
                .map(|i| shift.at(harmonics.first_k + i)[0])
                .collect();
            for (row, signal) in amplitudes.iter().zip(rows.chunks_exact_mut(samples)) {
                if row.iter().all(|a| *a == Complex64::new(0.0, 0.0)) {
                    signal.fill(0.0);
                    continue;
                }
                spectrum.fill(Complex64::new(0.0, 0.0));
                for (i, (&a, &phasor)) in row.iter().zip(&shifts).enumerate() {
                    add_harmonic(&mut spectrum, samples, harmonics.first_k + i, a * phasor);
                }
                let stage = "inverse FFT of the track forces";
                inverse_fft(inverse.as_ref(), &mut spectrum, signal, stage)?;
            }
            let steps = out.chunks_exact_mut(m.max(1)).skip(r).step_by(per_sample);
            for (q, step) in steps.enumerate() {
                for (c, slot) in step.iter_mut().enumerate() {
                    *slot = rows[c * samples + q];
                }
            }
        }
        keep(rows);
        Ok(out)
    }

    /// The rail part of every limit output that reads the rails (None for
    /// the others) at the first [`Self::record`] samples of the period:
    /// harmonic k of the track lands on bin k of the period's samples, as
    /// in the frequency domain.
    fn limit_rail_parts(&self, harmonics: &Harmonics) -> Result<Vec<Option<Vec<f64>>>, SimError> {
        let n = self.samples;
        let coupling = RailCoupling::new(&self.model, &[]);
        let phasors = delay_table(&self.model.delays_m, harmonics);
        let inverse = inverse_plan(n);
        let mut spectra: Vec<Option<Vec<Complex64>>> = self
            .limits
            .all()
            .map(|output| output.reads_rails().then(|| inverse.make_input_vec()))
            .collect();
        let limits: Vec<_> = self.limits.all().map(SparseOutput::new).collect();
        let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
        for i in 0..harmonics.left.len() {
            let k = harmonics.first_k + i;
            let omega = self.speed_m_s * harmonics.omega(i);
            let rails = [harmonics.left[i], harmonics.right[i]];
            coupling.delayed(phasors.at(k), rails, &mut inputs);
            for (spectrum, output) in spectra.iter_mut().zip(&limits) {
                if let Some(spectrum) = spectrum {
                    add_harmonic(spectrum, n, k, output.rail_harmonic(omega, &inputs));
                }
            }
        }
        spectra
            .into_iter()
            .map(|spectrum| {
                let stage = "inverse FFT of a limit output's rail part";
                spectrum
                    .map(|mut spectrum| self.recorded(inverse.as_ref(), &mut spectrum, stage))
                    .transpose()
            })
            .collect()
    }

    /// Per forced DOF, its rail-input stiffness and damping on the left
    /// rail under each wheelset: what the cant acts through.
    pub(super) fn left_rail_rows(&self, forced: &[usize]) -> Vec<[f64; 2 * WHEELSETS]> {
        let model = &self.model;
        forced
            .iter()
            .map(|&dof| {
                std::array::from_fn(|i| {
                    let matrix = if i < WHEELSETS {
                        &model.rail_stiffness
                    } else {
                        &model.rail_damping
                    };
                    matrix[(dof, 2 * (i % WHEELSETS))]
                })
            })
            .collect()
    }

    /// The curve's inputs to the stepper for the inputs `forced`.
    pub(super) fn curve_forces<'a>(
        &self,
        curve: &'a CurveGeometry,
        forced: &[usize],
        left_rows: &'a [[f64; 2 * WHEELSETS]],
    ) -> CurveForces<'a> {
        let vehicle = &self.vehicle;
        let slots = ROLLED_DOFS.map(|rolled| forced.iter().position(|&dof| dof == rolled));
        CurveForces {
            curve,
            speed_m_s: self.speed_m_s,
            delays_m: self.model.delays_m,
            moment_offsets_m: moment_offsets(vehicle),
            b: vehicle.b,
            body_mass_kg: vehicle.body_mass_kg,
            body_roll_arm_m: vehicle.cg_height - vehicle.secondary_height,
            bogie_roll_arm_m: vehicle.secondary_height - vehicle.wheel_radius,
            moment_slots: if curve.roll_moment { slots } else { [None; 3] },
            left_rows,
            parts: Vec::with_capacity(forced.len()),
            moments: [0.0; 3],
            steady: SteadyParts::default(),
        }
    }

    /// The floor accelerations `r·q̈`, `q̈ = M⁻¹(E f − K q − C q̇)`, and
    /// the state parts of the limit outputs, as outputs `(ã, b̃)` of the
    /// shifted state and the input (see [`Discretised::shifted_output`]).
    pub(super) fn stepped_outputs(
        &self,
        disc: &Discretised,
        forced: &[usize],
    ) -> Result<StepOutputs, SimError> {
        let model = &self.model;
        let dofs = model.dofs();
        let inv_mass = inverse_of_mass(&model.mass)?;
        let accelerations = self
            .output_rows()
            .iter()
            .map(|row| {
                let r = nalgebra::DVector::from_row_slice(row).transpose() * &inv_mass;
                let mut state_row = vec![0.0; 2 * dofs];
                for j in 0..dofs {
                    let mut k = 0.0;
                    let mut c = 0.0;
                    for i in 0..dofs {
                        k += r[i] * model.stiffness[(i, j)];
                        c += r[i] * model.damping[(i, j)];
                    }
                    state_row[j] = -k;
                    state_row[dofs + j] = -c;
                }
                let force_row: Vec<f64> = forced.iter().map(|&dof| r[dof]).collect();
                disc.shifted_output(&state_row, &force_row)
            })
            .collect();
        let limits = self
            .limits
            .all()
            .map(|output| disc.shifted_output(&output.state_row(), &vec![0.0; forced.len()]))
            .collect();
        Ok(StepOutputs {
            accelerations,
            limits,
        })
    }

    /// Adds what the curve adds to each limit output directly (see
    /// [`Self::curve_limit_parts`]) at every recorded sample; sample j is
    /// `j · per_sample` steps of `dt` into the record.
    pub(super) fn add_curve_limit_parts(
        &self,
        curve: &CurveGeometry,
        per_sample: usize,
        dt: f64,
        limit_signals: &mut [Vec<f64>],
    ) {
        let v = self.speed_m_s;
        // Per limit output, its weights on the left rail under each
        // wheelset: the cant's height, then its rate.
        let weights: Vec<[f64; 2 * WHEELSETS]> = self
            .limits
            .all()
            .map(|output| {
                std::array::from_fn(|i| {
                    if i < WHEELSETS {
                        output.rail[2 * i]
                    } else {
                        output.rail_velocity[2 * (i - WHEELSETS)]
                    }
                })
            })
            .collect();
        let mut steady = SteadyParts::default();
        let mut parts = Vec::new();
        for sample in 0..self.record {
            let t = (sample * per_sample) as f64 * dt;
            let key = segments_at(curve, v, &self.model.delays_m, None, t);
            // On the tangent every part is zero.
            if key.iter().all(|segment| *segment == Segment::Tangent) {
                continue;
            }
            if steady.stale(key) {
                self.curve_limit_parts(curve, t, &weights, &mut parts);
            }
            for (signal, &(rail, transfer)) in limit_signals.iter_mut().zip(&parts) {
                signal[sample] += rail;
                if let Some(transfer) = transfer {
                    signal[sample] += transfer;
                }
            }
        }
    }

    /// What the curve adds to each limit output at time `t`: the cant
    /// under each wheelset (left rail) through the outputs' `weights` on
    /// it (see [`Self::add_curve_limit_parts`]) and, with the roll moment,
    /// the lateral load transfer below the air springs (see
    /// [`crate::limits`]), the two kept apart so that they are added one
    /// after the other.
    fn curve_limit_parts(
        &self,
        curve: &CurveGeometry,
        t: f64,
        weights: &[[f64; 2 * WHEELSETS]],
        parts: &mut Vec<(f64, Option<f64>)>,
    ) {
        let v = self.speed_m_s;
        let mut cant = [0.0; WHEELSETS];
        let mut rate = [0.0; WHEELSETS];
        let mut unbalanced = [0.0; WHEELSETS];
        for (j, &a) in self.model.delays_m.iter().enumerate() {
            let s = v * t - a;
            cant[j] = curve.outer_rail_m(s);
            rate[j] = v * curve.outer_rail_slope(s);
            unbalanced[j] = curve.unbalanced_acceleration(s, v, self.vehicle.b);
        }
        let per_acceleration = self.limits.curve_load_per_acceleration_kg;
        parts.clear();
        parts.extend(weights.iter().enumerate().map(|(index, w)| {
            let transfer = (curve.roll_moment && index >= AIR_SPRINGS + AXLE_BOXES).then(|| {
                let wheel = index - AIR_SPRINGS - AXLE_BOXES;
                let outer = if wheel.is_multiple_of(2) { 1.0 } else { -1.0 };
                outer * per_acceleration * unbalanced[wheel / 2]
            });
            // The rail part `Σ_i d_i z_i + e_i ż_i` over the rail inputs
            // in their order; the cant raises the left rails only.
            let rail: f64 = (0..WHEELSETS)
                .map(|j| w[j] * cant[j] + w[WHEELSETS + j] * rate[j])
                .sum();
            (rail, transfer)
        }));
    }
}

/// How a run's steps lie: `per_sample` steps of `dt` a sample interval.
pub(super) struct StepTiming {
    pub(super) rate_hz: f64,
    pub(super) per_sample: usize,
    pub(super) dt: f64,
}

/// A stepped run's outputs `(ã, b̃)` of the shifted state and the input
/// (see [`Discretised::shifted_output`]).
pub(super) struct StepOutputs {
    /// The floor accelerations at the measuring points.
    accelerations: Vec<(Vec<f64>, Vec<f64>)>,
    /// The state parts of the limit outputs, in the order of
    /// [`LimitOutputs::all`](crate::limits::LimitOutputs::all).
    limits: Vec<(Vec<f64>, Vec<f64>)>,
}

/// A stepped run's shifted state and input at every recorded sample, so
/// that the outputs are formed afterwards a row at a time over many
/// samples. The samples are kept in chunks of [`SAMPLE_CHUNK`], each chunk
/// one row per entry: the rows an output reads stay in the nearest cache
/// while it is formed over the chunk.
pub(super) struct SampledRun {
    states: Vec<f64>,
    inputs: Vec<f64>,
    state_rows: usize,
    input_rows: usize,
    record: usize,
}

/// Samples per chunk of a [`SampledRun`]: a chunk of some 25 rows fills
/// about half of a 48 KB first-level cache.
const SAMPLE_CHUNK: usize = 128;

impl SampledRun {
    pub(super) fn new(states: usize, inputs: usize, record: usize) -> Self {
        let chunks = record.div_ceil(SAMPLE_CHUNK);
        Self {
            states: scratch(chunks * states * SAMPLE_CHUNK),
            inputs: scratch(chunks * inputs * SAMPLE_CHUNK),
            state_rows: states,
            input_rows: inputs,
            record,
        }
    }

    /// Keeps the shifted state and the input of `sample`.
    pub(super) fn set(&mut self, sample: usize, shifted: &[f64], f: &[f64]) {
        let (chunk, at) = (sample / SAMPLE_CHUNK, sample % SAMPLE_CHUNK);
        let rows = &mut self.states[chunk * self.state_rows * SAMPLE_CHUNK..];
        for (row, &value) in rows.chunks_exact_mut(SAMPLE_CHUNK).zip(shifted) {
            row[at] = value;
        }
        let rows = &mut self.inputs[chunk * self.input_rows * SAMPLE_CHUNK..];
        for (row, &value) in rows.chunks_exact_mut(SAMPLE_CHUNK).zip(f) {
            row[at] = value;
        }
    }

    /// Adds each output `y = ã·x̃ + b̃·f` at every sample from the chunk
    /// that holds sample `from` on (the state and the input are zero
    /// before `from`) to its signal: the floor accelerations to
    /// `accelerations`, the limits' state parts to `limits`.
    pub(super) fn add_outputs(
        self,
        from: usize,
        outputs: &StepOutputs,
        accelerations: &mut [Vec<f64>; 3],
        limits: &mut [Vec<f64>],
    ) {
        struct Add<'a>(
            SampledRun,
            usize,
            &'a StepOutputs,
            &'a mut [Vec<f64>; 3],
            &'a mut [Vec<f64>],
        );
        impl lanes::Kernel for Add<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                self.0.add_outputs_here(self.1, self.2, self.3, self.4)
            }
        }
        lanes::on_widest_unit(Add(self, from, outputs, accelerations, limits))
    }

    /// [`SampledRun::add_outputs`], compiled where it is called.
    #[inline(always)]
    fn add_outputs_here(
        self,
        from: usize,
        outputs: &StepOutputs,
        accelerations: &mut [Vec<f64>; 3],
        limits: &mut [Vec<f64>],
    ) {
        let mut from_state = [0.0; SAMPLE_CHUNK];
        let mut from_inputs = [0.0; SAMPLE_CHUNK];
        let (state_chunk, input_chunk) = (
            self.state_rows * SAMPLE_CHUNK,
            self.input_rows * SAMPLE_CHUNK,
        );
        for c in from / SAMPLE_CHUNK..self.record.div_ceil(SAMPLE_CHUNK) {
            let states = &self.states[c * state_chunk..(c + 1) * state_chunk];
            let inputs = &self.inputs[c * input_chunk..(c + 1) * input_chunk];
            let first = c * SAMPLE_CHUNK;
            let len = SAMPLE_CHUNK.min(self.record - first);
            let pairs = accelerations
                .iter_mut()
                .zip(&outputs.accelerations)
                .chain(limits.iter_mut().zip(&outputs.limits));
            for (signal, (a, b)) in pairs {
                // Each sum in the order of its terms.
                dot_rows(a, states, SAMPLE_CHUNK, &mut from_state[..len]);
                dot_rows(b, inputs, SAMPLE_CHUNK, &mut from_inputs[..len]);
                let sums = from_state.iter().zip(&from_inputs);
                for (y, (&x, &u)) in signal[first..first + len].iter_mut().zip(sums) {
                    *y += x + u;
                }
            }
        }
        keep(self.states);
        keep(self.inputs);
    }
}

/// `out[i] = Σ_j row_j · columns[j][i]` with column j at `j · stride` of
/// `columns`: per i the sum of a dot product (`Iterator::sum`, from −0 in
/// the order of j), for all i at once. Zero coefficients are skipped:
/// their terms are exact zeros, which change no sum that is not itself
/// zero.
#[inline(always)]
fn dot_rows(row: &[f64], columns: &[f64], stride: usize, out: &mut [f64]) {
    out.fill(-0.0);
    if out.is_empty() {
        return;
    }
    for (&r, column) in row.iter().zip(columns.chunks(stride)) {
        if r == 0.0 {
            continue;
        }
        for (o, &x) in out.iter_mut().zip(column) {
            *o += r * x;
        }
    }
}

/// The DOFs the curve's roll moments act on: the car body's roll, then the
/// front and the rear bogie's.
const ROLLED_DOFS: [usize; 3] = [BODY_ROLL, FRONT_BOGIE + 2, REAR_BOGIE + 2];

/// How far behind the leading wheelset the roll moments of
/// [`ROLLED_DOFS`] act (m): at the car centre and the bogie centres.
fn moment_offsets(vehicle: &CheckedVehicle) -> [f64; 3] {
    let (lc, lt) = (vehicle.l_c, vehicle.l_t);
    [lc + lt, lt, 2.0 * lc + lt]
}

/// Segments under every wheelset and, with roll moments, the car centre
/// and the bogie centres.
pub(super) type SegmentKey = [Segment; WHEELSETS + 3];

/// The segments of a curve's layout under each wheelset and, last, under
/// the positions of the roll moments (`None`: not asked for) at time `t`.
// Out of line: inlined into the stepping loops it made the hybrid's Monte
// Carlo runs a tenth slower (callgrind: 747 → 682 million instructions for
// 16 of them).
#[inline(never)]
pub(super) fn segments_at(
    curve: &CurveGeometry,
    speed_m_s: f64,
    delays_m: &[f64; WHEELSETS],
    moment_offsets_m: Option<[f64; 3]>,
    t: f64,
) -> SegmentKey {
    let mut key = [Segment::Tangent; WHEELSETS + 3];
    for (segment, &a) in key.iter_mut().zip(delays_m) {
        *segment = curve.segment(speed_m_s * t - a);
    }
    if let Some(offsets) = moment_offsets_m {
        for (segment, offset) in key[WHEELSETS..].iter_mut().zip(offsets) {
            *segment = curve.segment(speed_m_s * t - offset);
        }
    }
    key
}

/// For which segments under the vehicle a curve's contribution was last
/// worked out. On the tangent and on the circular curve it is the same
/// everywhere ([`CurveGeometry::segment`]), so it is worked out again only
/// while a wheelset is in the transition or when one moves on to the next
/// segment; the values are those of working it out at every instant.
#[derive(Default)]
struct SteadyParts {
    valid_for: Option<SegmentKey>,
}

impl SteadyParts {
    /// Whether the contribution must be worked out for `key`; remembers
    /// `key` as worked out.
    fn stale(&mut self, key: SegmentKey) -> bool {
        let steady = !key.contains(&Segment::Transition);
        let stale = !steady || self.valid_for != Some(key);
        self.valid_for = steady.then_some(key);
        stale
    }
}

/// The curve's part of the time stepper's inputs: the cant under each
/// wheelset through the rail-input matrices, and the roll moments on the
/// car body and the bogie frames ([`crate::curve`]).
pub(super) struct CurveForces<'a> {
    curve: &'a CurveGeometry,
    speed_m_s: f64,
    delays_m: [f64; WHEELSETS],
    /// How far behind the leading wheelset each roll moment acts (m).
    pub(super) moment_offsets_m: [f64; 3],
    b: f64,
    body_mass_kg: f64,
    /// Height of the car body's centre of mass above the air springs (m).
    body_roll_arm_m: f64,
    /// Height of the air springs above the axles (m): the lever of the
    /// car body's lateral force on a bogie frame.
    bogie_roll_arm_m: f64,
    /// The inputs that carry the roll moments of [`ROLLED_DOFS`], where
    /// they are applied.
    moment_slots: [Option<usize>; 3],
    /// Per input, the rail-input stiffness and damping on the left rail
    /// under each wheelset.
    left_rows: &'a [[f64; 2 * WHEELSETS]],
    /// Per input, the cant's part; and the roll moments (positive lowers
    /// the left side).
    parts: Vec<f64>,
    moments: [f64; 3],
    steady: SteadyParts,
}

impl CurveForces<'_> {
    /// Adds the curve's inputs at time `t` to the track's, `f`.
    pub(super) fn add(&mut self, t: f64, f: &mut [f64]) {
        let moments = self.moment_offsets();
        let key = segments_at(self.curve, self.speed_m_s, &self.delays_m, moments, t);
        if self.steady.stale(key) {
            self.evaluate(t);
        }
        self.apply(f);
    }

    /// Adds the parts last worked out to the inputs `f` of one step.
    fn apply(&self, f: &mut [f64]) {
        for (slot, part) in f.iter_mut().zip(&self.parts) {
            *slot += part;
        }
        for (slot, moment) in self.moment_slots.iter().zip(self.moments) {
            if let Some(slot) = *slot {
                f[slot] -= moment;
            }
        }
    }

    /// Where the roll moments act, if they are applied.
    fn moment_offsets(&self) -> Option<[f64; 3]> {
        self.moment_slots[0].map(|_| self.moment_offsets_m)
    }

    /// [`CurveForces::add`] for the `steps` steps from `first`, whose
    /// track inputs `f` holds one after the other; `time_of` gives a step's
    /// time. A block that starts and ends under the same segments stays
    /// under them (every position only moves on), so when those are steady
    /// the cached parts serve every step without looking again.
    fn add_block(
        &mut self,
        first: usize,
        steps: usize,
        time_of: &impl Fn(usize) -> f64,
        f: &mut [f64],
    ) {
        let m = self.left_rows.len().max(1);
        let moments = self.moment_offsets();
        let key = |t: f64| segments_at(self.curve, self.speed_m_s, &self.delays_m, moments, t);
        let (start, end) = (key(time_of(first)), key(time_of(first + steps - 1)));
        if steps > 1 && start == end && !start.contains(&Segment::Transition) {
            if self.steady.stale(start) {
                self.evaluate(time_of(first));
            }
            for step in f.chunks_exact_mut(m) {
                self.apply(step);
            }
        } else {
            for (k, step) in f.chunks_exact_mut(m).enumerate() {
                self.add(time_of(first + k), step);
            }
        }
    }

    fn evaluate(&mut self, t: f64) {
        let (curve, v) = (self.curve, self.speed_m_s);
        let mut cant = [0.0; 2 * WHEELSETS];
        for (j, &a) in self.delays_m.iter().enumerate() {
            let s = v * t - a;
            cant[j] = curve.outer_rail_m(s);
            cant[WHEELSETS + j] = v * curve.outer_rail_slope(s);
        }
        self.parts.clear();
        self.parts.extend(
            self.left_rows
                .iter()
                .map(|row| row.iter().zip(&cant).map(|(k, u)| k * u).sum::<f64>()),
        );
        let [body, front, rear] = self.moment_offsets_m.map(|offset| v * t - offset);
        let centrifugal = curve.centrifugal_acceleration(body, v);
        let per_bogie = |s: f64| {
            0.5 * self.body_mass_kg
                * curve.unbalanced_acceleration(s, v, self.b)
                * self.bogie_roll_arm_m
        };
        self.moments = [
            self.body_mass_kg * centrifugal * self.body_roll_arm_m,
            per_bogie(front),
            per_bogie(rear),
        ];
    }
}
