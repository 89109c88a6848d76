//! The frequency-domain solver (`freq`, and the track's part of
//! `hybrid`): the track's harmonics solved one by one for the exact
//! periodic steady state and assembled on the FFT bins of the record (see
//! [`super`]). The rail coupling, the wheelset delays' phasors and the half
//! spectra built here also give the time solver its exact track forces;
//! the frequency responses [`frf`] and [`limit_frf`] sweep the same solve
//! over given frequencies.

use num_complex::Complex64;
use realfft::ComplexToReal;
use serde::{Deserialize, Serialize};

use super::scratch::{INVERSE_FFT_SCRATCH, keep, scratch};
use super::{CheckedCase, RawSignals, Signals, WHEELSETS};
use crate::error::SimError;
use crate::fft::inverse_plan;
use crate::lanes;
use crate::limits::{AIR_SPRINGS, AXLE_BOXES, LimitOutputs, SparseOutput, SplitAmplitudes};
use crate::params::{Load, ModelKind, Suspension, VehicleParams};
use crate::solver::HarmonicSolver;
use crate::track::Harmonics;
use crate::vehicle::{CheckedVehicle, Model, Point, RAIL_INPUTS, positive};

impl CheckedCase {
    /// The frequency-domain solver: on straight track (the only track
    /// [`SimulationCase::check`](crate::params::SimulationCase::check)
    /// lets it run) the track's steady state is the whole run.
    pub(super) fn run_freq(&self, harmonics: &Harmonics) -> Result<Signals, SimError> {
        Ok(self.finish(self.freq_response(harmonics)?))
    }

    /// The exact periodic steady state of the track's excitation, harmonic
    /// by harmonic, at the recorded samples.
    pub(super) fn freq_response(&self, harmonics: &Harmonics) -> Result<RawSignals, SimError> {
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

    /// The recorded samples (the first of the period) of a half spectrum
    /// built with [`add_harmonic`] (the transform uses `spectrum` as
    /// scratch): the whole period transformed into a kept buffer, then cut
    /// to the record, so nothing is copied.
    pub(super) fn recorded(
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
pub(super) fn add_harmonic(spectrum: &mut [Complex64], n: usize, k: usize, a: Complex64) {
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

/// The real signal of a half spectrum built with [`add_harmonic`].
pub(super) fn inverse_fft(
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
    INVERSE_FFT_SCRATCH
        .with_borrow_mut(|scratch| {
            scratch.resize(inverse.get_scratch_len(), Complex64::new(0.0, 0.0));
            inverse.process_with_scratch(spectrum, signal, scratch)
        })
        .map_err(|_| SimError::Numerical { stage })
}

/// The rail-input matrices K_u, C_u by rows, zeros dropped.
pub(super) struct RailCoupling {
    /// Per DOF: (rail input, stiffness, damping).
    rows: Vec<Vec<(usize, f64, f64)>>,
}

impl RailCoupling {
    /// The rows of the DOFs in `wanted`; the others are left out (their
    /// force is zero).
    pub(super) fn new(model: &Model, wanted: &[usize]) -> Self {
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
    pub(super) fn delayed(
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
    pub(super) fn force(&self, omega: f64, inputs: &[Complex64], force: &mut [Complex64]) {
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
pub(super) struct Phasors<const N: usize> {
    rows: Vec<[Complex64; N]>,
    remainders: Vec<[Complex64; N]>,
}

impl<const N: usize> Phasors<N> {
    /// `phasors(k)` gives the N phasors of harmonic k directly.
    pub(super) fn new(last: usize, phasors: impl Fn(usize) -> [Complex64; N]) -> Self {
        Self {
            rows: (0..=last / PHASOR_ROW)
                .map(|p| phasors(p * PHASOR_ROW))
                .collect(),
            remainders: (0..PHASOR_ROW).map(&phasors).collect(),
        }
    }

    /// The phasors of harmonic k (at most `last`).
    pub(super) fn at(&self, k: usize) -> [Complex64; N] {
        let row = &self.rows[k / PHASOR_ROW];
        let remainder = &self.remainders[k % PHASOR_ROW];
        std::array::from_fn(|j| row[j] * remainder[j])
    }
}

/// The wheelset delays' phasors `e^{−iΩ_k a_j}` of a section's harmonics.
pub(super) fn delay_table(
    delays_m: &[f64; WHEELSETS],
    harmonics: &Harmonics,
) -> Phasors<WHEELSETS> {
    Phasors::new(harmonics.last_k(), |k| {
        let big_omega = k as f64 * std::f64::consts::TAU / harmonics.section_length_m;
        delay_phasors(delays_m, big_omega)
    })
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
