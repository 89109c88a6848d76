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
//!
//! [`Discretised::advance_ramp`]: crate::solver::Discretised::advance_ramp

mod freq;
mod hybrid;
mod scratch;
mod time;

use serde::{Deserialize, Serialize};

use crate::curve::CurveGeometry;
use crate::error::SimError;
use crate::fft::fft_friendly_length;
use crate::lanes;
use crate::limits::{LimitOutputs, LimitSignals};
use crate::params::{SimulationCase, SolverKind};
use crate::ride::{self, Direction};
use crate::track::{self, Harmonics};
use crate::vehicle::{
    CheckedVehicle, Model, RAIL_INPUTS, measuring_points, non_negative, positive,
};

pub use freq::{Frf, FrfInputs, LimitFrf, frf, limit_frf};
use scratch::keep;

/// Largest number of recorded samples per signal.
pub const MAX_SAMPLES: u64 = 20_000_000;
/// Largest number of time steps of one run.
pub const MAX_STEPS: u64 = 200_000_000;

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
}

/// Wheelsets of the car: rail input 2j is the left rail under wheelset j.
const WHEELSETS: usize = RAIL_INPUTS / 2;
