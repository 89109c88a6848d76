//! A checked simulation case and its run: track → vehicle → floor
//! accelerations → Sperling W at the GB 5599 measuring points.
//!
//! # What a run records
//! The recorded span is one period of the track section, `T = L / v`, while
//! the leading wheelset travels from s = 0 to s = L. The sample count is
//! `N = round(T f_s)`, so the rate actually used is `N / T` (within half a
//! sample per period of `sample_rate_hz`); it is reported in
//! [`RunOutput::sample_rate_hz`]. Both solvers produce the same samples:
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
//!   of steps. Rail heights between the points of the track grid (8 points
//!   per shortest wavelength) are cubic Hermite interpolations with the
//!   exact slopes. Curve geometry ([`crate::curve`]) is added to the left
//!   (outer) rail and the roll moment acts on the car body.
//!
//! Measuring points ([`crate::vehicle::measuring_points`]): above the front
//! and rear bogie centres `sensor_lateral_offset_m` to the left, and the car
//! centre on the centreline. A run's W is `max(W_front, W_rear)`.

use num_complex::Complex64;
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

use crate::curve::CurveGeometry;
use crate::error::SimError;
use crate::params::{Load, ModelKind, SimulationCase, SolverKind, Suspension, VehicleParams};
use crate::ride::{self, Direction};
use crate::solver::{Discretised, harmonic_response};
use crate::track::{self, Harmonics};
use crate::vehicle::{
    BODY_ROLL, CheckedVehicle, Model, Point, RAIL_INPUTS, measuring_points, non_negative, positive,
};

/// Largest number of recorded samples per signal.
pub const MAX_SAMPLES: u64 = 20_000_000;
/// Largest number of time steps of one run.
pub const MAX_STEPS: u64 = 200_000_000;
/// Track-grid points per shortest wavelength for the time solver.
const GRID_PER_WAVELENGTH: usize = 8;

/// A validated simulation case, ready to run any number of times.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedCase {
    case: SimulationCase,
    vehicle: CheckedVehicle,
    model: Model,
    speed_m_s: f64,
    curve: Option<CurveGeometry>,
    samples: usize,
    duration_s: f64,
}

/// The scalar figures of one run: what a worker sends back, the journal
/// keeps and the analysis uses (the one definition of these fields; the
/// wire form is `railopt_messages::RunOutputs`, converted in [`crate::wire`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunFigures {
    /// The run's ride index, `max(w_front, w_rear)`.
    pub w: f64,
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
    /// Recorded span (s).
    pub duration_s: f64,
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
        let speed_m_s = speed_kmh / 3.6;
        let length = s.track.section_length_m;
        let duration_s = length / speed_m_s;
        let samples_f = (duration_s * rate).round();
        if samples_f > MAX_SAMPLES as f64 {
            return Err(SimError::TooLarge {
                what: "recorded samples",
                count: samples_f as u64,
                limit: MAX_SAMPLES,
            });
        }
        let samples = samples_f as usize;
        if (samples as f64) < s.ride.window_s * rate {
            return Err(SimError::invalid(
                "settings.track.section_length_m",
                length,
                "is run through faster than one ride window at this speed",
            ));
        }
        let steps = (duration_s + warmup) / dt;
        if steps > MAX_STEPS as f64 && s.solver == SolverKind::Time {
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
        Ok(CheckedCase {
            case: self.clone(),
            vehicle,
            model,
            speed_m_s,
            curve,
            samples,
            duration_s,
        })
    }
}

/// The three measured signals.
struct Signals {
    rate_hz: f64,
    front: Vec<f64>,
    centre: Vec<f64>,
    rear: Vec<f64>,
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
        self.evaluate(&signals)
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
        };
        let all_finite = [&signals.front, &signals.centre, &signals.rear]
            .iter()
            .all(|s| s.iter().all(|x| x.is_finite()));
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
        let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
        Ok(RunOutput {
            figures: RunFigures {
                w: front.w.max(rear.w),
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
            duration_s: self.duration_s,
        })
    }

    fn output_rows(&self) -> Vec<Vec<f64>> {
        measuring_points(&self.vehicle)
            .iter()
            .map(|&p| self.model.output_row(&self.vehicle, p))
            .collect()
    }

    fn run_freq(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        let n = self.samples;
        let rows = self.output_rows();
        let dofs = self.model.dofs();
        let mut planner = RealFftPlanner::<f64>::new();
        let inverse = planner.plan_fft_inverse(n);
        let mut spectra: Vec<Vec<Complex64>> = (0..3).map(|_| inverse.make_input_vec()).collect();
        let mut work = Vec::with_capacity(dofs * dofs);
        let mut force = vec![Complex64::new(0.0, 0.0); dofs];
        let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
        for i in 0..harmonics.left.len() {
            let k = harmonics.first_k + i;
            let big_omega = harmonics.omega(i);
            let omega = self.speed_m_s * big_omega;
            for (j, &a) in self.model.delays_m.iter().enumerate() {
                let delay = Complex64::from_polar(1.0, -big_omega * a);
                inputs[2 * j] = harmonics.left[i] * delay;
                inputs[2 * j + 1] = harmonics.right[i] * delay;
            }
            rail_force(&self.model, omega, &inputs, &mut force);
            harmonic_response(
                &self.model.mass,
                &self.model.damping,
                &self.model.stiffness,
                omega,
                &mut force,
                &mut work,
            )?;
            for (spectrum, row) in spectra.iter_mut().zip(&rows) {
                let q: Complex64 = row.iter().zip(&force).map(|(r, q)| *r * q).sum();
                add_harmonic(spectrum, n, k, -omega * omega * q);
            }
        }
        let mut out = Vec::with_capacity(3);
        for mut spectrum in spectra {
            let mut signal = inverse.make_output_vec();
            // The DC and Nyquist bins must be real for a real signal.
            spectrum[0].im = 0.0;
            if n.is_multiple_of(2) {
                spectrum[n / 2].im = 0.0;
            }
            inverse
                .process(&mut spectrum, &mut signal)
                .map_err(|_| SimError::Numerical {
                    stage: "inverse FFT of the response",
                })?;
            out.push(signal);
        }
        let rear = out.pop().unwrap_or_default();
        let centre = out.pop().unwrap_or_default();
        let front = out.pop().unwrap_or_default();
        Ok(Signals {
            rate_hz: n as f64 / self.duration_s,
            front,
            centre,
            rear,
        })
    }

    fn run_time(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        let settings = &self.case.settings;
        let v = self.speed_m_s;
        let n = self.samples;
        let rate = n as f64 / self.duration_s;
        let sample_dt = 1.0 / rate;
        let per_sample = ((sample_dt / settings.time_step_s).round() as usize).max(1);
        let dt = sample_dt / per_sample as f64;
        let warmup_steps = (settings.warmup_s / dt).ceil() as usize;

        let grid_n = {
            let wanted = GRID_PER_WAVELENGTH * harmonics.last_k();
            (wanted + wanted % 2).max(2 * harmonics.last_k() + 2)
        };
        if grid_n as u64 > track::MAX_POINTS {
            return Err(SimError::TooLarge {
                what: "track grid points",
                count: grid_n as u64,
                limit: track::MAX_POINTS,
            });
        }
        let [left, right, left_slope, right_slope] = harmonics.sample_grid(grid_n)?;
        let rails = RailGrid {
            step: harmonics.section_length_m / grid_n as f64,
            length: harmonics.section_length_m,
            left,
            right,
            left_slope,
            right_slope,
        };

        let model = &self.model;
        let dofs = model.dofs();
        let roll_moment = self.curve.as_ref().is_some_and(|c| c.roll_moment);
        // Only rows of the rail-input matrices that are non-zero are forced.
        let mut forced: Vec<usize> = (0..dofs)
            .filter(|&i| {
                (0..RAIL_INPUTS).any(|j| {
                    model.rail_stiffness[(i, j)] != 0.0 || model.rail_damping[(i, j)] != 0.0
                })
            })
            .collect();
        if roll_moment && !forced.contains(&BODY_ROLL) {
            forced.push(BODY_ROLL);
            forced.sort_unstable();
        }
        let disc = Discretised::new(&model.mass, &model.damping, &model.stiffness, &forced, dt)?;

        // The forced rows of the rail-input matrices, flat for the inner loop.
        let rail_rows: Vec<([f64; RAIL_INPUTS], [f64; RAIL_INPUTS])> = forced
            .iter()
            .map(|&dof| {
                (
                    std::array::from_fn(|j| model.rail_stiffness[(dof, j)]),
                    std::array::from_fn(|j| model.rail_damping[(dof, j)]),
                )
            })
            .collect();
        let body_offset = self.vehicle.l_c + self.vehicle.l_t;
        let roll_arm = self.vehicle.cg_height - self.vehicle.secondary_height;
        let force_at = |t: f64, f: &mut [f64]| {
            let mut u = [0.0; RAIL_INPUTS];
            let mut du = [0.0; RAIL_INPUTS];
            for (j, &a) in model.delays_m.iter().enumerate() {
                let s = v * t - a;
                let (zl, sl, zr, sr) = rails.at(s);
                let (cant, cant_slope) = match &self.curve {
                    Some(c) => (c.outer_rail_m(s), c.outer_rail_slope(s)),
                    None => (0.0, 0.0),
                };
                u[2 * j] = zl + cant;
                du[2 * j] = v * (sl + cant_slope);
                u[2 * j + 1] = zr;
                du[2 * j + 1] = v * sr;
            }
            for ((slot, &dof), (ku, cu)) in f.iter_mut().zip(&forced).zip(&rail_rows) {
                let mut sum = 0.0;
                for j in 0..RAIL_INPUTS {
                    sum += ku[j] * u[j] + cu[j] * du[j];
                }
                if dof == BODY_ROLL
                    && roll_moment
                    && let Some(c) = &self.curve
                {
                    let a_u = c.unbalanced_acceleration(v * t - body_offset, v, self.vehicle.b);
                    sum -= self.vehicle.body_mass_kg * a_u * roll_arm;
                }
                *slot = sum;
            }
        };

        // Acceleration outputs: r·q̈ with q̈ = M⁻¹(E f − K q − C q̇).
        let inv_mass = model
            .mass
            .clone()
            .try_inverse()
            .ok_or(SimError::SingularSystem { freq_hz: 0.0 })?;
        let out_state: Vec<Vec<f64>> = self
            .output_rows()
            .iter()
            .map(|row| {
                let r = nalgebra::DVector::from_row_slice(row).transpose() * &inv_mass;
                let mut coeff = vec![0.0; 2 * dofs];
                for j in 0..dofs {
                    let mut k = 0.0;
                    let mut c = 0.0;
                    for i in 0..dofs {
                        k += r[i] * model.stiffness[(i, j)];
                        c += r[i] * model.damping[(i, j)];
                    }
                    coeff[j] = -k;
                    coeff[dofs + j] = -c;
                }
                coeff
            })
            .collect();
        let out_force: Vec<Vec<f64>> = self
            .output_rows()
            .iter()
            .map(|row| {
                let r = nalgebra::DVector::from_row_slice(row).transpose() * &inv_mass;
                forced.iter().map(|&dof| r[dof]).collect()
            })
            .collect();

        // Start in static equilibrium with the rail under the vehicle.
        let t0 = -(warmup_steps as f64) * dt;
        let mut f_now = vec![0.0; forced.len()];
        force_at(t0, &mut f_now);
        let mut full = nalgebra::DVector::zeros(dofs);
        for (c, &dof) in forced.iter().enumerate() {
            full[dof] = f_now[c];
        }
        let q0 = model
            .stiffness
            .clone()
            .lu()
            .solve(&full)
            .ok_or(SimError::SingularSystem { freq_hz: 0.0 })?;
        let mut x = vec![0.0; disc.states()];
        x[..dofs].copy_from_slice(q0.as_slice());
        let mut next = vec![0.0; disc.states()];
        let mut f_next = vec![0.0; forced.len()];

        let mut signals = [
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        ];
        let record = |x: &[f64], f: &[f64], signals: &mut [Vec<f64>; 3]| {
            for ((sig, cs), cf) in signals.iter_mut().zip(&out_state).zip(&out_force) {
                let a: f64 = cs.iter().zip(x).map(|(c, x)| c * x).sum::<f64>()
                    + cf.iter().zip(f).map(|(c, f)| c * f).sum::<f64>();
                sig.push(a);
            }
        };
        let total_steps = warmup_steps + (n - 1) * per_sample;
        for step in 0..total_steps {
            if step >= warmup_steps && (step - warmup_steps).is_multiple_of(per_sample) {
                record(&x, &f_now, &mut signals);
            }
            let t_next = if step + 1 >= warmup_steps {
                (step + 1 - warmup_steps) as f64 * dt
            } else {
                -((warmup_steps - step - 1) as f64) * dt
            };
            force_at(t_next, &mut f_next);
            disc.step(&x, &f_now, &f_next, &mut next);
            std::mem::swap(&mut x, &mut next);
            std::mem::swap(&mut f_now, &mut f_next);
        }
        record(&x, &f_now, &mut signals);
        let [front, centre, rear] = signals;
        Ok(Signals {
            rate_hz: rate,
            front,
            centre,
            rear,
        })
    }
}

/// Generalised force amplitude `(K_u + iω C_u) u` into `force`.
fn rail_force(model: &Model, omega: f64, inputs: &[Complex64], force: &mut [Complex64]) {
    for (i, slot) in force.iter_mut().enumerate() {
        let mut sum = Complex64::new(0.0, 0.0);
        for (j, u) in inputs.iter().enumerate() {
            let k = model.rail_stiffness[(i, j)];
            let c = model.rail_damping[(i, j)];
            if k != 0.0 || c != 0.0 {
                sum += Complex64::new(k, omega * c) * u;
            }
        }
        *slot = sum;
    }
}

/// Adds `Re(a e^{iω t})` with ω on bin k of an n-sample period to the
/// half spectrum of an inverse real FFT, folding aliases.
fn add_harmonic(spectrum: &mut [Complex64], n: usize, k: usize, a: Complex64) {
    let bin = k % n;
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

/// The rails on a periodic grid with exact slopes.
struct RailGrid {
    step: f64,
    length: f64,
    left: Vec<f64>,
    right: Vec<f64>,
    left_slope: Vec<f64>,
    right_slope: Vec<f64>,
}

impl RailGrid {
    /// Cubic Hermite interpolation: (left, left slope, right, right slope).
    fn at(&self, s: f64) -> (f64, f64, f64, f64) {
        let n = self.left.len();
        let wrapped = s.rem_euclid(self.length);
        let pos = wrapped / self.step;
        let i = (pos.floor() as usize).min(n - 1);
        let t = pos - i as f64;
        let j = if i + 1 == n { 0 } else { i + 1 };
        let h = self.step;
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        // Derivatives of the basis with respect to t.
        let d00 = 6.0 * t2 - 6.0 * t;
        let d10 = 3.0 * t2 - 4.0 * t + 1.0;
        let d01 = -6.0 * t2 + 6.0 * t;
        let d11 = 3.0 * t2 - 2.0 * t;
        let interp = |z: &[f64], dz: &[f64]| {
            let value = h00 * z[i] + h10 * h * dz[i] + h01 * z[j] + h11 * h * dz[j];
            let slope = (d00 * z[i] + d01 * z[j]) / h + d10 * dz[i] + d11 * dz[j];
            (value, slope)
        };
        let (zl, sl) = interp(&self.left, &self.left_slope);
        let (zr, sr) = interp(&self.right, &self.right_slope);
        (zl, sl, zr, sr)
    }
}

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
    let checked = CheckedVehicle::new(vehicle, suspension, load)?;
    let v = positive("speed_kmh", speed_kmh)? / 3.6;
    for &f in freqs_hz {
        positive("freqs_hz", f)?;
    }
    let model = Model::new(&checked, model);
    let dofs = model.dofs();
    let rows: Vec<Vec<f64>> = [checked.l_c, 0.0, -checked.l_c]
        .iter()
        .map(|&x| model.output_row(&checked, Point { x, y: 0.0 }))
        .collect();
    let mut out = Frf {
        freq_hz: freqs_hz.to_vec(),
        front: Vec::with_capacity(freqs_hz.len()),
        centre: Vec::with_capacity(freqs_hz.len()),
        rear: Vec::with_capacity(freqs_hz.len()),
    };
    let mut work = Vec::with_capacity(dofs * dofs);
    let mut force = vec![Complex64::new(0.0, 0.0); dofs];
    let mut inputs = [Complex64::new(0.0, 0.0); RAIL_INPUTS];
    for &f in freqs_hz {
        let omega = std::f64::consts::TAU * f;
        let big_omega = omega / v;
        for (j, &a) in model.delays_m.iter().enumerate() {
            let delay = Complex64::from_polar(1.0, -big_omega * a);
            inputs[2 * j] = delay;
            inputs[2 * j + 1] = delay;
        }
        rail_force(&model, omega, &inputs, &mut force);
        harmonic_response(
            &model.mass,
            &model.damping,
            &model.stiffness,
            omega,
            &mut force,
            &mut work,
        )?;
        let mag = |row: &[f64]| {
            let q: Complex64 = row.iter().zip(&force).map(|(r, q)| *r * q).sum();
            omega * omega * q.norm()
        };
        out.front.push(mag(&rows[0]));
        out.centre.push(mag(&rows[1]));
        out.rear.push(mag(&rows[2]));
    }
    Ok(out)
}
