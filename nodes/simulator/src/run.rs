//! A checked simulation case and its run: track → vehicle → floor
//! accelerations → Sperling W at the GB 5599 measuring points.
//!
//! # What a run records
//! The track section is periodic with `T = L / v`, the time the leading
//! wheelset takes from s = 0 to s = L. Its sample count N is `round(T f_s)`
//! raised to the next number whose only prime factors are 2, 3, 5 and 7
//! ([`fft_friendly_length`]), so the rate actually used is `N / T`, from
//! `sample_rate_hz` to 3.7 % above it for periods of 3000 samples or more
//! (more for shorter ones); it is
//! reported in [`RunOutput::sample_rate_hz`]. Every transform of a run has
//! length N: an N with a large prime factor makes each of them several
//! times slower, and a Monte Carlo stage that samples speeds continuously
//! would meet such an N in most runs. The record is the first `record_s` of the
//! period, cut to the whole ride windows it holds (the same number at every
//! speed; see [`crate::ride::windows_in`]), so the section must be run
//! through in no less than `record_s`. All three solvers produce the same
//! samples:
//!
//! * `freq`: harmonic k of the track drives the vehicle at `ω = v Ω_k` and
//!   lands exactly on FFT bin k of the record; the per-harmonic complex
//!   responses are assembled and inverse-transformed. Harmonics above the
//!   Nyquist frequency are folded onto their alias bin, exactly as sampling
//!   the continuous response would fold them.
//! * `time`: the vehicle starts `warmup_s` before the record in static
//!   equilibrium on the (periodic) track and is stepped with the exact
//!   first-order-hold scheme of [`crate::solver`]. The step is
//!   `time_step_s` shortened so that a sample interval holds a whole number
//!   of steps, and so does the period. The track's forces at the steps are
//!   exact: harmonic k drives the vehicle with `(K_u + iω C_u) u` as in the
//!   frequency domain and lands on bin k of the period of steps, so one
//!   inverse FFT per forced DOF gives the forces at every step (the scheme
//!   holds them linear between steps). Curve geometry ([`crate::curve`]) is
//!   added to the left (outer) rail at each step and the roll moments act
//!   on the car body and the bogie frames.
//! * `hybrid` (the study's solver): the model is linear, so a run in a curve
//!   is the track's response plus the curve's. The track's comes from the
//!   frequency domain as in `freq`: the exact periodic steady state, with
//!   neither the warm-up's leftover transient nor the hold's error. The
//!   curve's is stepped as in `time`, with the same step and scheme, from
//!   rest at the start of the record, where every position is still on the
//!   tangent; between two samples whose positions lie on the same segments
//!   of the layout the curve's inputs are linear in time, and a sample
//!   interval is one product ([`Discretised::advance_ramp`]). On straight
//!   track it is `freq`.
//!
//! Measuring points ([`crate::vehicle::measuring_points`]): above the front
//! and rear bogie centres `sensor_lateral_offset_m` to the left, and the car
//! centre on the centreline. A run's W is `max(W_front, W_rear)`, each the
//! settings' statistic over its windows.
//!
//! The same run records the limits of [`crate::limits`] (spring travels,
//! wheel unloading) as further linear outputs: in `freq` their harmonics
//! are assembled like the accelerations'; in `time` their state part is
//! read from the stepper and their rail part (exact, from the track's
//! harmonics) and the curve's cant and lateral load transfer are added;
//! in `hybrid` the curve's state part and the same closed-form curve
//! terms are added to `freq`'s.

use std::cell::RefCell;

use num_complex::Complex64;
use realfft::ComplexToReal;
use serde::{Deserialize, Serialize};

use crate::curve::{CurveGeometry, Segment};
use crate::error::SimError;
use crate::fft::{fft_friendly_length, inverse_plan};
use crate::lanes;
use crate::limits::{
    AIR_SPRINGS, AXLE_BOXES, LimitOutputs, LimitSignals, SparseOutput, SplitAmplitudes,
};
use crate::params::{Load, ModelKind, SimulationCase, SolverKind, Suspension, VehicleParams};
use crate::ride::{self, Direction};
use crate::solver::{Discretised, HarmonicSolver};
use crate::track::{self, Harmonics};
use crate::vehicle::{
    BODY_ROLL, CheckedVehicle, FRONT_BOGIE, Model, Point, RAIL_INPUTS, REAR_BOGIE, inverse_of_mass,
    measuring_points, non_negative, positive,
};

/// Largest number of recorded samples per signal.
pub const MAX_SAMPLES: u64 = 20_000_000;
/// Largest number of time steps of one run.
pub const MAX_STEPS: u64 = 200_000_000;
/// Most time steps the stepper takes in one block. Between two samples it
/// takes a sample interval at a time, through the warm-up (nothing
/// recorded) this many; a block's matrices are stored for every length up
/// to this.
const MAX_BLOCK: usize = 32;

/// A validated simulation case, ready to run any number of times.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedCase {
    case: SimulationCase,
    vehicle: CheckedVehicle,
    model: Model,
    speed_m_s: f64,
    curve: Option<CurveGeometry>,
    limits: LimitOutputs,
    /// Samples of one period of the section.
    samples: usize,
    /// Samples recorded, the first of the period.
    record: usize,
    /// One period of the section, `L / v` (s).
    period_s: f64,
}

/// The scalar figures of one run: what a worker sends back, the journal
/// keeps and the analysis uses (the one definition of these fields; the
/// wire form is `railopt_messages::RunOutputs`, converted in [`crate::wire`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunFigures {
    /// The run's ride index, `max(w_front, w_rear)`.
    pub w: f64,
    /// The smallest window value at the point that gives `w`.
    pub w_window_min: f64,
    /// The largest window value at the point that gives `w`.
    pub w_window_max: f64,
    /// Largest dynamic travel of any air spring (mm), see [`crate::limits`].
    pub secondary_travel_max_mm: f64,
    /// Largest dynamic travel of any axle-box spring (mm).
    pub primary_travel_max_mm: f64,
    /// Largest wheel-load reduction ΔQ/Q₀ over all wheels.
    pub wheel_unloading_max: f64,
    /// W above the front bogie centre, 1 m off the centreline.
    pub w_front: f64,
    /// W above the rear bogie centre, 1 m off the centreline.
    pub w_rear: f64,
    /// W at the car centre (centreline).
    pub w_centre: f64,
    /// RMS floor acceleration above the front bogie (m/s²).
    pub rms_front_m_s2: f64,
    /// RMS floor acceleration at the car centre (m/s²).
    pub rms_centre_m_s2: f64,
    /// RMS floor acceleration above the rear bogie (m/s²).
    pub rms_rear_m_s2: f64,
}

/// The result of one run: its scalar figures and the per-window detail.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunOutput {
    /// The scalar figures (flattened in JSON: `w`, `w_front`, …).
    #[serde(flatten)]
    pub figures: RunFigures,
    /// W of each analysis window above the front bogie.
    pub window_w_front: Vec<f64>,
    /// W of each analysis window at the car centre.
    pub window_w_centre: Vec<f64>,
    /// W of each analysis window above the rear bogie.
    pub window_w_rear: Vec<f64>,
    /// Sample rate of the record (Hz), see the module doc.
    pub sample_rate_hz: f64,
    /// Recorded span (s): the whole ride windows in `settings.record_s`.
    pub record_s: f64,
}

/// Recorded floor accelerations.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// Sample times from the start of the record (s).
    pub time_s: Vec<f64>,
    /// Above the front bogie, 1 m off the centreline (m/s²).
    pub front_m_s2: Vec<f64>,
    /// Car centre, centreline (m/s²).
    pub centre_m_s2: Vec<f64>,
    /// Above the rear bogie, 1 m off the centreline (m/s²).
    pub rear_m_s2: Vec<f64>,
}

/// Frequency response: floor acceleration per unit rail displacement,
/// the same profile on both rails, on the centreline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frf {
    /// Frequencies (Hz).
    pub freq_hz: Vec<f64>,
    /// Above the front bogie centre ((m/s²)/m).
    pub front: Vec<f64>,
    /// At the car centre ((m/s²)/m).
    pub centre: Vec<f64>,
    /// Above the rear bogie centre ((m/s²)/m).
    pub rear: Vec<f64>,
}

impl SimulationCase {
    /// Validates every parameter once and builds the model.
    pub fn check(&self) -> Result<CheckedCase, SimError> {
        let vehicle = CheckedVehicle::new(&self.vehicle, &self.suspension, self.condition.load)?;
        let speed_kmh = positive("condition.speed_kmh", self.condition.speed_kmh)?;
        let s = &self.settings;
        track::validate(&s.track, "settings.track")?;
        ride::validate(&s.ride, "settings.ride")?;
        let rate = positive("settings.sample_rate_hz", s.sample_rate_hz)?;
        if s.ride.max_frequency_hz > rate / 2.0 {
            return Err(SimError::invalid(
                "settings.sample_rate_hz",
                rate,
                "must be at least twice settings.ride.max_frequency_hz",
            ));
        }
        let dt = positive("settings.time_step_s", s.time_step_s)?;
        if dt > 1.0 / rate {
            return Err(SimError::invalid(
                "settings.time_step_s",
                dt,
                "must not exceed the sample interval",
            ));
        }
        let warmup = non_negative("settings.warmup_s", s.warmup_s)?;
        let record_s = positive("settings.record_s", s.record_s)?;
        let wheel_band = positive(
            "settings.wheel_load_max_frequency_hz",
            s.wheel_load_max_frequency_hz,
        )?;
        let speed_m_s = speed_kmh / 3.6;
        let length = s.track.section_length_m;
        let period_s = length / speed_m_s;
        let samples_f = (period_s * rate).round();
        if samples_f > MAX_SAMPLES as f64 {
            return Err(SimError::TooLarge {
                what: "recorded samples",
                count: samples_f as u64,
                limit: MAX_SAMPLES,
            });
        }
        let samples = fft_friendly_length(samples_f as usize);
        let rate = samples as f64 / period_s;
        let windows = ride::windows_in(&s.ride, record_s);
        if windows == 0 {
            return Err(SimError::invalid(
                "settings.record_s",
                record_s,
                "is shorter than one ride window",
            ));
        }
        let (window, hop) = ride::window_layout(&s.ride, rate)?;
        // A record of absurdly many windows overflows: it is longer than
        // any period too.
        let record = (windows - 1)
            .checked_mul(hop)
            .and_then(|span| span.checked_add(window))
            .filter(|&record| record <= samples);
        let Some(record) = record else {
            return Err(SimError::invalid(
                "settings.track.section_length_m",
                length,
                "is run through faster than settings.record_s at this speed",
            ));
        };
        let record_span_s = record as f64 / rate;
        let steps = match s.solver {
            SolverKind::Time => (record_span_s + warmup) / dt,
            SolverKind::Hybrid => record_span_s / dt,
            SolverKind::Freq => 0.0,
        };
        if steps > MAX_STEPS as f64 {
            return Err(SimError::TooLarge {
                what: "time steps",
                count: steps as u64,
                limit: MAX_STEPS,
            });
        }
        let curve = match self.condition.radius_m {
            None => None,
            Some(radius) => {
                let geometry = CurveGeometry::new(&s.curve, radius, "settings.curve")?;
                if s.solver == SolverKind::Freq {
                    return Err(SimError::SolverNeedsStraightTrack { radius_m: radius });
                }
                if geometry.tangent_m + geometry.transition_m >= length {
                    return Err(SimError::invalid(
                        "settings.track.section_length_m",
                        length,
                        "is shorter than the tangent plus the transition of the curve",
                    ));
                }
                Some(geometry)
            }
        };
        let model = Model::new(&vehicle, s.model);
        let limits = LimitOutputs::new(&vehicle, &model, wheel_band);
        Ok(CheckedCase {
            case: self.clone(),
            vehicle,
            model,
            speed_m_s,
            curve,
            limits,
            samples,
            record,
            period_s,
        })
    }
}

/// The three floor accelerations and the limit outputs in the order of
/// [`LimitOutputs::all`], wheel loads still in N.
struct RawSignals {
    rate_hz: f64,
    accelerations: [Vec<f64>; 3],
    limits: Vec<Vec<f64>>,
}

/// How a run's steps lie: `per_sample` steps of `dt` a sample interval.
struct StepTiming {
    rate_hz: f64,
    per_sample: usize,
    dt: f64,
}

/// A stepped run's outputs `(ã, b̃)` of the shifted state and the input
/// (see [`Discretised::shifted_output`]).
struct StepOutputs {
    /// The floor accelerations at the measuring points.
    accelerations: Vec<(Vec<f64>, Vec<f64>)>,
    /// The state parts of the limit outputs, in the order of
    /// [`LimitOutputs::all`].
    limits: Vec<(Vec<f64>, Vec<f64>)>,
}

/// A stepped run's shifted state and input at every recorded sample, so
/// that the outputs are formed afterwards a row at a time over many
/// samples. The samples are kept in chunks of [`SAMPLE_CHUNK`], each chunk
/// one row per entry: the rows an output reads stay in the nearest cache
/// while it is formed over the chunk.
struct SampledRun {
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
    fn new(states: usize, inputs: usize, record: usize) -> Self {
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
    fn set(&mut self, sample: usize, shifted: &[f64], f: &[f64]) {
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
    fn add_outputs(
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

/// The three measured signals and the limit outputs.
struct Signals {
    rate_hz: f64,
    front: Vec<f64>,
    centre: Vec<f64>,
    rear: Vec<f64>,
    limits: LimitSignals,
}

impl Signals {
    /// Hands every signal's buffer to the thread's kept buffers.
    fn recycle(self) {
        let limits = self.limits;
        [self.front, self.centre, self.rear]
            .into_iter()
            .chain(limits.air_spring_m)
            .chain(limits.axle_box_m)
            .chain(limits.wheel_unloading)
            .for_each(keep);
    }
}

impl CheckedCase {
    /// The case as given.
    pub fn case(&self) -> &SimulationCase {
        &self.case
    }

    /// The assembled model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The vehicle in SI units with the load applied.
    pub fn vehicle(&self) -> &CheckedVehicle {
        &self.vehicle
    }

    /// The curve layout, if the run is on a curve.
    pub fn curve(&self) -> Option<&CurveGeometry> {
        self.curve.as_ref()
    }

    /// Runs the case and returns its ride indices.
    pub fn run(&self) -> Result<RunOutput, SimError> {
        let signals = self.signals()?;
        let output = self.evaluate(&signals);
        signals.recycle();
        output
    }

    /// The limit outputs the run records.
    pub fn limit_outputs(&self) -> &LimitOutputs {
        &self.limits
    }

    /// Runs the case and also returns the recorded limit outputs.
    pub fn run_with_limits(&self) -> Result<(RunOutput, LimitSignals), SimError> {
        let signals = self.signals()?;
        let output = self.evaluate(&signals)?;
        // The caller keeps the limit signals; the accelerations go back.
        [signals.front, signals.centre, signals.rear]
            .into_iter()
            .for_each(keep);
        Ok((output, signals.limits))
    }

    /// The limit signals of the outputs' records in the order of
    /// [`LimitOutputs::all`] (wheel loads in N).
    fn limit_signals(&self, signals: Vec<Vec<f64>>) -> LimitSignals {
        LimitSignals::from_outputs(signals, self.limits.static_wheel_load_n)
    }

    /// Runs the case and also returns the recorded floor accelerations.
    pub fn run_with_history(&self) -> Result<(RunOutput, History), SimError> {
        let signals = self.signals()?;
        let output = self.evaluate(&signals)?;
        let history = History {
            time_s: (0..signals.front.len())
                .map(|i| i as f64 / signals.rate_hz)
                .collect(),
            front_m_s2: signals.front,
            centre_m_s2: signals.centre,
            rear_m_s2: signals.rear,
        };
        Ok((output, history))
    }

    fn signals(&self) -> Result<Signals, SimError> {
        let harmonics = Harmonics::new(&self.case.settings.track, self.vehicle.b)?;
        let signals = match self.case.settings.solver {
            SolverKind::Freq => self.run_freq(&harmonics)?,
            SolverKind::Time => self.run_time(&harmonics)?,
            SolverKind::Hybrid => self.run_hybrid(&harmonics)?,
        };
        let all_finite = [&signals.front, &signals.centre, &signals.rear]
            .into_iter()
            .chain(&signals.limits.air_spring_m)
            .chain(&signals.limits.axle_box_m)
            .chain(&signals.limits.wheel_unloading)
            .all(|s| lanes::all_finite(s));
        if all_finite {
            Ok(signals)
        } else {
            Err(SimError::Numerical {
                stage: "floor accelerations",
            })
        }
    }

    fn evaluate(&self, signals: &Signals) -> Result<RunOutput, SimError> {
        let settings = &self.case.settings.ride;
        let front = ride::sperling(
            &signals.front,
            signals.rate_hz,
            settings,
            Direction::Vertical,
        )?;
        let centre = ride::sperling(
            &signals.centre,
            signals.rate_hz,
            settings,
            Direction::Vertical,
        )?;
        let rear = ride::sperling(
            &signals.rear,
            signals.rate_hz,
            settings,
            Direction::Vertical,
        )?;
        let rms = |x: &[f64]| (lanes::sum_of_squares(x) / x.len().max(1) as f64).sqrt();
        let governing = if front.w >= rear.w { &front } else { &rear };
        let window_min = governing
            .window_w
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let window_max = governing.window_w.iter().copied().fold(0.0, f64::max);
        let limits = &signals.limits;
        Ok(RunOutput {
            figures: RunFigures {
                w: front.w.max(rear.w),
                w_window_min: window_min,
                w_window_max: window_max,
                secondary_travel_max_mm: limits.secondary_travel_max_mm(),
                primary_travel_max_mm: limits.primary_travel_max_mm(),
                wheel_unloading_max: limits.wheel_unloading_max(),
                w_front: front.w,
                w_rear: rear.w,
                w_centre: centre.w,
                rms_front_m_s2: rms(&signals.front),
                rms_centre_m_s2: rms(&signals.centre),
                rms_rear_m_s2: rms(&signals.rear),
            },
            window_w_front: front.window_w,
            window_w_centre: centre.window_w,
            window_w_rear: rear.window_w,
            sample_rate_hz: signals.rate_hz,
            record_s: signals.front.len() as f64 / signals.rate_hz,
        })
    }

    fn output_rows(&self) -> Vec<Vec<f64>> {
        measuring_points(&self.vehicle)
            .iter()
            .map(|&p| self.model.output_row(&self.vehicle, p))
            .collect()
    }

    fn run_freq(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        Ok(self.finish(self.freq_response(harmonics)?))
    }

    /// The exact periodic steady state of the track's excitation, harmonic
    /// by harmonic, at the recorded samples.
    fn freq_response(&self, harmonics: &Harmonics) -> Result<RawSignals, SimError> {
        let n = self.samples;
        let rows = self.output_rows();
        let dofs = self.model.dofs();
        // The limits read every DOF, so every subsystem is solved.
        let every_dof: Vec<usize> = (0..dofs).collect();
        let solver = HarmonicSolver::new(
            [&self.model.mass, &self.model.damping, &self.model.stiffness],
            &every_dof,
        );
        let coupling = RailCoupling::new(&self.model, &every_dof);
        let phasors = delay_table(&self.model.delays_m, harmonics);
        let inverse = inverse_plan(n);
        let limits: Vec<_> = self.limits.all().map(SparseOutput::new).collect();
        // Per harmonic the solve; then per output its amplitudes at every
        // harmonic, a term at a time over the harmonics.
        let count = harmonics.left.len();
        let mut omegas = Vec::with_capacity(count);
        let split = |rows: usize| {
            SplitAmplitudes::in_buffers(rows, count, scratch(rows * count), scratch(rows * count))
        };
        // Every entry is set below, harmonic by harmonic.
        let mut responses = split(dofs);
        let mut rails = split(RAIL_INPUTS);
        let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
        for i in 0..count {
            let k = harmonics.first_k + i;
            let big_omega = harmonics.omega(i);
            omegas.push(self.speed_m_s * big_omega);
            coupling.delayed(
                phasors.at(k),
                [harmonics.left[i], harmonics.right[i]],
                &mut inputs,
            );
            for (r, &u) in inputs.iter().enumerate() {
                rails.set(r, i, u);
            }
        }
        // The forces, then the responses in their place, every harmonic
        // at once.
        coupling.forces(&omegas, &rails, &mut responses);
        let (response_re, response_im) = responses.rows_mut();
        solver.solve_harmonics(&omegas, response_re, response_im)?;
        // Each output sets the rows it reads.
        let mut amplitudes = split(2);
        // One spectrum, used by each output in turn: it stays in the cache.
        let mut spectrum = inverse.make_input_vec();
        // Row 0 of `amplitudes`, each harmonic times its factor (if any).
        let mut signal_of = |amplitudes: &SplitAmplitudes,
                             factors: Option<&[f64]>,
                             stage: &'static str|
         -> Result<Vec<f64>, SimError> {
            let (re, im) = amplitudes.row(0);
            match factors {
                Some(factors) => set_harmonics(&mut spectrum, n, harmonics.first_k, count, |i| {
                    factors[i] * Complex64::new(re[i], im[i])
                }),
                None => set_harmonics(&mut spectrum, n, harmonics.first_k, count, |i| {
                    Complex64::new(re[i], im[i])
                }),
            }
            self.recorded(inverse.as_ref(), &mut spectrum, stage)
        };
        // −ω², which turns a displacement's amplitude into its acceleration's.
        let minus_omega_squared: Vec<f64> = omegas.iter().map(|&w| -w * w).collect();
        let mut accelerations = Vec::with_capacity(rows.len());
        for row in &rows {
            // −ω² r·Q, the sum in the order of the row's terms.
            let acceleration = SparseOutput::of_displacements(row);
            acceleration.harmonics(&omegas, &responses, &rails, &mut amplitudes);
            let stage = "inverse FFT of the response";
            accelerations.push(signal_of(&amplitudes, Some(&minus_omega_squared), stage)?);
        }
        let mut limit_signals = Vec::with_capacity(limits.len());
        for output in &limits {
            output.harmonics(&omegas, &responses, &rails, &mut amplitudes);
            let stage = "inverse FFT of a limit output";
            limit_signals.push(signal_of(&amplitudes, None, stage)?);
        }
        for buffers in [responses, rails, amplitudes] {
            let (re, im) = buffers.into_buffers();
            keep(re);
            keep(im);
        }
        let accelerations: [Vec<f64>; 3] =
            accelerations.try_into().map_err(|_| SimError::Numerical {
                stage: "floor accelerations",
            })?;
        Ok(RawSignals {
            rate_hz: n as f64 / self.period_s,
            accelerations,
            limits: limit_signals,
        })
    }

    /// The signals of `raw`, the wheel loads turned into unloadings.
    fn finish(&self, raw: RawSignals) -> Signals {
        let [front, centre, rear] = raw.accelerations;
        Signals {
            rate_hz: raw.rate_hz,
            front,
            centre,
            rear,
            limits: self.limit_signals(raw.limits),
        }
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

    /// The recorded samples (the first of the period) of a half spectrum
    /// built with [`add_harmonic`] (the transform uses `spectrum` as
    /// scratch): the whole period transformed into a kept buffer, then cut
    /// to the record, so nothing is copied.
    fn recorded(
        &self,
        inverse: &dyn ComplexToReal<f64>,
        spectrum: &mut [Complex64],
        stage: &'static str,
    ) -> Result<Vec<f64>, SimError> {
        let mut signal = scratch(self.samples);
        inverse_fft(inverse, spectrum, &mut signal, stage)?;
        signal.truncate(self.record);
        Ok(signal)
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

    /// The steps of the time solver and of the hybrid's curve part: a
    /// sample interval holds a whole number of them.
    fn step_timing(&self) -> StepTiming {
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
    fn forced_dofs(&self) -> Vec<usize> {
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

    /// The model discretised with step `dt` for the inputs `forced`, in
    /// blocks of up to `block` steps.
    fn discretised(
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

    fn roll_moment(&self) -> bool {
        self.curve.as_ref().is_some_and(|c| c.roll_moment)
    }

    /// Per forced DOF, its rail-input stiffness and damping on the left
    /// rail under each wheelset: what the cant acts through.
    fn left_rail_rows(&self, forced: &[usize]) -> Vec<[f64; 2 * WHEELSETS]> {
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
    fn curve_forces<'a>(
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
    fn stepped_outputs(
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

    fn run_time(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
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
    fn run_hybrid(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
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

    /// Adds what the curve adds to each limit output directly (see
    /// [`Self::curve_limit_parts`]) at every recorded sample; sample j is
    /// `j · per_sample` steps of `dt` into the record.
    fn add_curve_limit_parts(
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
type SegmentKey = [Segment; WHEELSETS + 3];

/// The segments of a curve's layout under each wheelset and, last, under
/// the positions of the roll moments (`None`: not asked for) at time `t`.
// Out of line: inlined into the stepping loops it made the hybrid's Monte
// Carlo runs a tenth slower (callgrind: 747 → 682 million instructions for
// 16 of them).
#[inline(never)]
fn segments_at(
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
struct CurveForces<'a> {
    curve: &'a CurveGeometry,
    speed_m_s: f64,
    delays_m: [f64; WHEELSETS],
    /// How far behind the leading wheelset each roll moment acts (m).
    moment_offsets_m: [f64; 3],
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
    fn add(&mut self, t: f64, f: &mut [f64]) {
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

/// `r · Q` for a sparse output row.
fn response(row: &[(usize, f64)], q: &[Complex64]) -> Complex64 {
    row.iter().map(|&(d, r)| r * q[d]).sum()
}

/// The non-zero entries `(dof, r_dof)` of each row.
fn sparse_rows(rows: &[Vec<f64>]) -> Vec<Vec<(usize, f64)>> {
    rows.iter()
        .map(|row| {
            row.iter()
                .enumerate()
                .filter(|&(_, &r)| r != 0.0)
                .map(|(d, &r)| (d, r))
                .collect()
        })
        .collect()
}

/// The rail-input matrices K_u, C_u by rows, zeros dropped.
struct RailCoupling {
    /// Per DOF: (rail input, stiffness, damping).
    rows: Vec<Vec<(usize, f64, f64)>>,
}

impl RailCoupling {
    /// The rows of the DOFs in `wanted`; the others are left out (their
    /// force is zero).
    fn new(model: &Model, wanted: &[usize]) -> Self {
        let rows = (0..model.dofs())
            .map(|i| {
                (0..RAIL_INPUTS)
                    .map(|j| (j, model.rail_stiffness[(i, j)], model.rail_damping[(i, j)]))
                    .filter(|&(_, k, c)| wanted.contains(&i) && (k != 0.0 || c != 0.0))
                    .collect()
            })
            .collect();
        Self { rows }
    }

    /// The rail inputs `z e^{−iΩ a_j}` of one harmonic of the (left,
    /// right) rails under each wheelset, given the `phasors` e^{−iΩ a_j}.
    fn delayed(
        &self,
        phasors: [Complex64; WHEELSETS],
        [left, right]: [Complex64; 2],
        inputs: &mut [Complex64],
    ) {
        for (pair, delay) in inputs.chunks_exact_mut(2).zip(phasors) {
            pair[0] = left * delay;
            pair[1] = right * delay;
        }
    }

    /// [`RailCoupling::force`] at every harmonic i, of angular frequency
    /// `omegas[i]` and rail inputs in column i of `rails`, into column i
    /// of `forces` (a row per DOF); the same sums, term by term.
    fn forces(&self, omegas: &[f64], rails: &SplitAmplitudes, forces: &mut SplitAmplitudes) {
        struct Forces<'a>(
            &'a RailCoupling,
            &'a [f64],
            &'a SplitAmplitudes,
            &'a mut SplitAmplitudes,
        );
        impl lanes::Kernel for Forces<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                self.0.forces_here(self.1, self.2, self.3)
            }
        }
        lanes::on_widest_unit(Forces(self, omegas, rails, forces))
    }

    /// [`RailCoupling::forces`], compiled where it is called.
    #[inline(always)]
    fn forces_here(&self, omegas: &[f64], rails: &SplitAmplitudes, forces: &mut SplitAmplitudes) {
        let count = omegas.len();
        let (force_re, force_im) = forces.rows_mut();
        let rows = force_re
            .chunks_exact_mut(count)
            .zip(force_im.chunks_exact_mut(count));
        for ((out_re, out_im), terms) in rows.zip(&self.rows) {
            if terms.is_empty() {
                out_re.fill(0.0);
                out_im.fill(0.0);
            }
            // The first term is written, the others added (0 + x = x).
            for (term, &(j, k, c)) in terms.iter().enumerate() {
                let (u_re, u_im) = rails.row(j);
                let columns = omegas.iter().zip(u_re).zip(u_im);
                let outs = out_re.iter_mut().zip(out_im.iter_mut());
                if term == 0 {
                    for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(columns) {
                        // (k + iωc)(x_re + i x_im)
                        let wc = w * c;
                        *y_re = k * x_re - wc * x_im;
                        *y_im = k * x_im + wc * x_re;
                    }
                } else {
                    for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(columns) {
                        let wc = w * c;
                        *y_re += k * x_re - wc * x_im;
                        *y_im += k * x_im + wc * x_re;
                    }
                }
            }
        }
    }

    /// Generalised force amplitude `(K_u + iω C_u) u` into `force`.
    fn force(&self, omega: f64, inputs: &[Complex64], force: &mut [Complex64]) {
        for (slot, row) in force.iter_mut().zip(&self.rows) {
            let mut sum = Complex64::new(0.0, 0.0);
            for &(j, k, c) in row {
                sum += Complex64::new(k, omega * c) * inputs[j];
            }
            *slot = sum;
        }
    }
}

/// `e^{−iΩ a_j}` for each wheelset delay a_j (exactly 1 for a_j = 0).
fn delay_phasors(delays_m: &[f64; WHEELSETS], big_omega: f64) -> [Complex64; WHEELSETS] {
    delays_m.map(|a| Complex64::from_polar(1.0, -big_omega * a))
}

/// Harmonics per row of a [`Phasors`] table.
const PHASOR_ROW: usize = 64;

/// `e^{iφ(k)}` for harmonics k = 0..=last of phases φ linear in k (N of
/// them at a time): with k = PHASOR_ROW·p + r, the product of the phasors of
/// PHASOR_ROW·p and of r, each from a correctly rounded sine and cosine.
/// Every value is then within a few units in the last place, for a sine
/// and cosine per row and per remainder instead of per harmonic.
struct Phasors<const N: usize> {
    rows: Vec<[Complex64; N]>,
    remainders: Vec<[Complex64; N]>,
}

impl<const N: usize> Phasors<N> {
    /// `phasors(k)` gives the N phasors of harmonic k directly.
    fn new(last: usize, phasors: impl Fn(usize) -> [Complex64; N]) -> Self {
        Self {
            rows: (0..=last / PHASOR_ROW)
                .map(|p| phasors(p * PHASOR_ROW))
                .collect(),
            remainders: (0..PHASOR_ROW).map(&phasors).collect(),
        }
    }

    /// The phasors of harmonic k (at most `last`).
    fn at(&self, k: usize) -> [Complex64; N] {
        let row = &self.rows[k / PHASOR_ROW];
        let remainder = &self.remainders[k % PHASOR_ROW];
        std::array::from_fn(|j| row[j] * remainder[j])
    }
}

/// The wheelset delays' phasors `e^{−iΩ_k a_j}` of a section's harmonics.
fn delay_table(delays_m: &[f64; WHEELSETS], harmonics: &Harmonics) -> Phasors<WHEELSETS> {
    Phasors::new(harmonics.last_k(), |k| {
        let big_omega = k as f64 * std::f64::consts::TAU / harmonics.section_length_m;
        delay_phasors(delays_m, big_omega)
    })
}

/// The real signal of a half spectrum built with [`add_harmonic`].
fn inverse_fft(
    inverse: &dyn ComplexToReal<f64>,
    spectrum: &mut [Complex64],
    signal: &mut [f64],
    stage: &'static str,
) -> Result<(), SimError> {
    // The DC and Nyquist bins must be real for a real signal.
    let n = signal.len();
    spectrum[0].im = 0.0;
    if n.is_multiple_of(2) {
        spectrum[n / 2].im = 0.0;
    }
    FFT_SCRATCH
        .with_borrow_mut(|scratch| {
            scratch.resize(inverse.get_scratch_len(), Complex64::new(0.0, 0.0));
            inverse.process_with_scratch(spectrum, signal, scratch)
        })
        .map_err(|_| SimError::Numerical { stage })
}

/// Most buffers a thread keeps in [`BUFFERS`]: as many as a run holds at
/// once, its 23 recorded signals (given back by [`CheckedCase::run`]) and
/// the solvers' own (the hybrid: its frequency part's six split rows,
/// then its curve part's two).
const MAX_KEPT_BUFFERS: usize = 32;

thread_local! {
    /// A thread's scratch for the inverse FFTs (the transforms write it
    /// before they read it, so it carries nothing from one to the next).
    static FFT_SCRATCH: RefCell<Vec<Complex64>> = RefCell::default();
    /// A thread's large buffers of a run (track forces, states at the
    /// samples, recorded signals), kept for the next run: fresh ones of
    /// that size come from the system page by page.
    static BUFFERS: RefCell<Vec<Vec<f64>>> = RefCell::default();
}

/// A buffer of `len` entries for a caller that writes every one before it
/// reads it: a buffer kept by the thread if it has one, holding what its
/// last user left (zeroing megabytes that are overwritten anyway is
/// memory traffic for nothing).
fn scratch(len: usize) -> Vec<f64> {
    let mut buffer = BUFFERS
        .with_borrow_mut(|buffers| {
            // The smallest kept buffer that holds `len`, else the largest
            // (it grows): buffers of every size are kept together.
            let fits = |b: &&Vec<f64>| b.capacity() >= len;
            let best = (buffers.iter().enumerate())
                .filter(|(_, b)| fits(b))
                .min_by_key(|(_, b)| b.capacity())
                .or_else(|| buffers.iter().enumerate().max_by_key(|(_, b)| b.capacity()))
                .map(|(i, _)| i);
            best.map(|i| buffers.swap_remove(i))
        })
        .unwrap_or_default();
    buffer.resize(len, 0.0);
    buffer
}

/// A [`scratch`] buffer of `len` zeros, for a caller that adds to it.
fn zeroed(len: usize) -> Vec<f64> {
    let mut buffer = scratch(len);
    buffer.fill(0.0);
    buffer
}

/// Keeps `buffer` for a later [`scratch`] on this thread.
fn keep(buffer: Vec<f64>) {
    BUFFERS.with_borrow_mut(|buffers| {
        if buffers.len() < MAX_KEPT_BUFFERS {
            buffers.push(buffer);
        }
    });
}

/// The half spectrum of an inverse real FFT that holds the `count`
/// harmonics from `first_k` on, harmonic `first_k + i` with the amplitude
/// `amplitude(i)`, and nothing else: what [`add_harmonic`] builds on a
/// zeroed spectrum. When every harmonic lies strictly between bin 0 and
/// the Nyquist bin (the usual band) each owns its bin, which is then
/// written once instead of zeroed and added to.
fn set_harmonics(
    spectrum: &mut [Complex64],
    n: usize,
    first_k: usize,
    count: usize,
    amplitude: impl Fn(usize) -> Complex64,
) {
    let zero = Complex64::new(0.0, 0.0);
    let end = first_k + count;
    if first_k > 0 && 2 * end <= n + 1 && end <= spectrum.len() {
        let (below, rest) = spectrum.split_at_mut(first_k);
        let (band, above) = rest.split_at_mut(count);
        below.fill(zero);
        for (i, slot) in band.iter_mut().enumerate() {
            *slot = 0.5 * amplitude(i);
        }
        above.fill(zero);
    } else {
        spectrum.fill(zero);
        for i in 0..count {
            add_harmonic(spectrum, n, first_k + i, amplitude(i));
        }
    }
}

/// Adds `Re(a e^{iω t})` with ω on bin k of an n-sample period to the
/// half spectrum of an inverse real FFT, folding aliases.
fn add_harmonic(spectrum: &mut [Complex64], n: usize, k: usize, a: Complex64) {
    // Most harmonics lie below the sampling rate: no division for them.
    let bin = if k < n { k } else { k % n };
    if bin == 0 {
        spectrum[0] += a.re;
    } else if 2 * bin == n {
        spectrum[bin] += a.re;
    } else if 2 * bin < n {
        spectrum[bin] += 0.5 * a;
    } else {
        spectrum[n - bin] += 0.5 * a.conj();
    }
}

/// Wheelsets of the car: rail input 2j is the left rail under wheelset j.
const WHEELSETS: usize = RAIL_INPUTS / 2;

/// Frequency response of the floor acceleration on the centreline to the
/// same rail displacement under both rails (each wheelset delayed by a_j/v),
/// magnitude in (m/s²)/m, at `freqs_hz`.
pub fn frf(
    vehicle: &VehicleParams,
    suspension: &Suspension,
    load: Load,
    model: ModelKind,
    speed_kmh: f64,
    freqs_hz: &[f64],
) -> Result<Frf, SimError> {
    let inputs = FrfInputs {
        vehicle,
        suspension,
        load,
        model,
        speed_kmh,
    };
    let sweep = Sweep::new(&inputs, freqs_hz)?;
    let (checked, model) = (&sweep.vehicle, &sweep.model);
    let rows: Vec<Vec<f64>> = [checked.l_c, 0.0, -checked.l_c]
        .iter()
        .map(|&x| model.output_row(checked, Point { x, y: 0.0 }))
        .collect();
    let rows = sparse_rows(&rows);
    let mut out = Frf {
        freq_hz: freqs_hz.to_vec(),
        front: Vec::with_capacity(freqs_hz.len()),
        centre: Vec::with_capacity(freqs_hz.len()),
        rear: Vec::with_capacity(freqs_hz.len()),
    };
    let wanted: Vec<usize> = rows.iter().flatten().map(|&(d, _)| d).collect();
    sweep.run(freqs_hz, &wanted, |omega, q, _| {
        let mag = |row: &[(usize, f64)]| omega * omega * response(row, q).norm();
        out.front.push(mag(&rows[0]));
        out.centre.push(mag(&rows[1]));
        out.rear.push(mag(&rows[2]));
    })?;
    Ok(out)
}

/// Frequency response of the limit outputs ([`crate::limits`]) to the
/// same rail displacement under both rails, as [`frf`] excites them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LimitFrf {
    /// Frequencies (Hz).
    pub freq_hz: Vec<f64>,
    /// Per air spring, its travel per unit rail displacement (m/m).
    pub air_spring: Vec<Vec<f64>>,
    /// Per axle box, its travel per unit rail displacement (m/m).
    pub axle_box: Vec<Vec<f64>>,
    /// Per wheel, its load change per unit rail displacement (N/m).
    pub wheel_load: Vec<Vec<f64>>,
}

/// What a frequency response is taken of: the vehicle, its suspension and
/// load, the model and the speed.
#[derive(Clone, Copy, Debug)]
pub struct FrfInputs<'a> {
    /// The vehicle.
    pub vehicle: &'a VehicleParams,
    /// The suspension.
    pub suspension: &'a Suspension,
    /// The passenger load.
    pub load: Load,
    /// The car-body model.
    pub model: ModelKind,
    /// Running speed (km/h), which sets the wheelsets' delays.
    pub speed_kmh: f64,
}

/// The magnitudes of [`LimitFrf`] at `freqs_hz`, every frequency of the
/// rails counted.
pub fn limit_frf(inputs: &FrfInputs<'_>, freqs_hz: &[f64]) -> Result<LimitFrf, SimError> {
    let sweep = Sweep::new(inputs, freqs_hz)?;
    let limits = LimitOutputs::new(&sweep.vehicle, &sweep.model, f64::INFINITY);
    let mut magnitudes: Vec<Vec<f64>> = limits.all().map(|_| Vec::new()).collect();
    let sparse: Vec<_> = limits.all().map(SparseOutput::new).collect();
    let every_dof: Vec<usize> = (0..sweep.model.dofs()).collect();
    sweep.run(freqs_hz, &every_dof, |omega, q, rails| {
        for (signal, output) in magnitudes.iter_mut().zip(&sparse) {
            signal.push(output.harmonic(omega, q, rails).norm());
        }
    })?;
    let wheel_load = magnitudes.split_off(AIR_SPRINGS + AXLE_BOXES);
    let axle_box = magnitudes.split_off(AIR_SPRINGS);
    Ok(LimitFrf {
        freq_hz: freqs_hz.to_vec(),
        air_spring: magnitudes,
        axle_box,
        wheel_load,
    })
}

/// A frequency sweep under the same unit rail displacement on both rails,
/// each wheelset delayed by a_j/v.
struct Sweep {
    vehicle: CheckedVehicle,
    model: Model,
    speed_m_s: f64,
}

impl Sweep {
    fn new(inputs: &FrfInputs<'_>, freqs_hz: &[f64]) -> Result<Self, SimError> {
        let checked = CheckedVehicle::new(inputs.vehicle, inputs.suspension, inputs.load)?;
        let speed_m_s = positive("speed_kmh", inputs.speed_kmh)? / 3.6;
        for &f in freqs_hz {
            positive("freqs_hz", f)?;
        }
        Ok(Self {
            model: Model::new(&checked, inputs.model),
            vehicle: checked,
            speed_m_s,
        })
    }

    /// Solves at each of `freqs_hz` for the subsystems holding `wanted`;
    /// `per_frequency` gets ω, the response Q (valid on those subsystems)
    /// and the eight rail-input amplitudes.
    fn run(
        &self,
        freqs_hz: &[f64],
        wanted: &[usize],
        mut per_frequency: impl FnMut(f64, &[Complex64], &[Complex64]),
    ) -> Result<(), SimError> {
        let model = &self.model;
        let dofs = model.dofs();
        let solver = HarmonicSolver::new([&model.mass, &model.damping, &model.stiffness], wanted);
        let coupling = RailCoupling::new(model, &solver.dofs());
        let mut work = Vec::with_capacity(dofs * dofs);
        let mut force = vec![Complex64::new(0.0, 0.0); dofs];
        let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
        for &f in freqs_hz {
            let omega = std::f64::consts::TAU * f;
            let big_omega = omega / self.speed_m_s;
            let one = Complex64::new(1.0, 0.0);
            coupling.delayed(
                delay_phasors(&model.delays_m, big_omega),
                [one, one],
                &mut inputs,
            );
            coupling.force(omega, &inputs, &mut force);
            solver.solve(omega, &mut force, &mut work)?;
            per_frequency(omega, &force, &inputs);
        }
        Ok(())
    }
}
