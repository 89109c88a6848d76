//! The limits beside W from the same run: the dynamic travel of every air
//! spring and axle-box spring and the unloading ΔQ/Q of every wheel, each a
//! linear output of the vehicle's state and the rail inputs.
//!
//! * **Air-spring travel**: the elongation `g_s·q` of each air spring, the
//!   body point above its bogie point (see [`crate::vehicle::air_spring_rows`]);
//!   0 is the static height on level straight track.
//! * **Axle-box travel**: the elongation `e = g_p·q − α_L z_L − α_R z_R` of
//!   each axle-box spring, the bogie point minus the axle box that the rails
//!   place (see [`crate::vehicle::axle_boxes`]).
//! * **Wheel load**: the wheelset follows the rails, so the contact forces
//!   are what holds it there. A wheelset of mass m_w is lumped as m_w/2 at
//!   each contact point (a roll inertia of m_w b²); its axle-box forces
//!   `P = P₀ − (k_p e + c_p ė)` at y = ±d_p reach the two contacts by the
//!   lever rule, the same shares `α_L, α_R` with which the rails move the
//!   axle box. So the left wheel of wheelset j carries
//!   `Q_L = Q₀ − Σ_boxes α_L(y) (k_p e + c_p ė) + (m_w/2) z̈_L + ΔQ_curve`,
//!   with the static wheel load `Q₀ = g (m_b/8 + m_t/4 + m_w/2)` (car body
//!   with its passengers, on level straight track).
//! * **Roll load transfer in curves**: the model carries the car body's
//!   unbalanced lateral force `m_b a_u` down to the air-spring plane as a
//!   roll moment on the body, and from there to the axles as roll moments
//!   on the bogie frames ([`crate::curve`]); the air springs, anti-roll
//!   bars and axle boxes bring them to the wheels. What lies below the
//!   axles has no vertical path in the model and is added quasi-statically,
//!   per wheelset: a quarter of the body's force, half of its bogie's and
//!   its own, all at axle height r₀ (the bogie frame's centre of mass is
//!   taken at axle height), `ΔQ_curve = ± a_u r₀ (m_b/4 + m_t/2 + m_w)/(2b)`,
//!   the outer (left) wheel gaining, with a_u at the wheelset. In a steady
//!   curve every wheel then carries
//!   `Q₀ ± (a_u (m_b h_cg + (2 m_t + 4 m_w) r₀) − m_b g (h_cg − h_s) φ_r)/(8b)`,
//!   φ_r the car body's roll relative to the track (negative when it leans
//!   outward): its weight, leaning with it, shifts load outward too.
//!
//! * **Band of the wheel loads**: with the wheelset on the rail, the rail's
//!   own motion (its acceleration on the wheelset mass, the axle-box
//!   damper's rate) grows without bound with frequency, up to 80 Hz and
//!   more at 300 km/h over a 1 m wavelength, where contact and track
//!   compliance would take over. So the rail part of the wheel loads counts
//!   the track's harmonics up to `settings.wheel_load_max_frequency_hz`
//!   (20 Hz, the usual low-pass of wheel-force limit values); the response
//!   of the bogie frames and the car body (highest mode 10.6 Hz) is counted
//!   in full. Both solvers cut the same harmonics, so they agree.
//!
//! Left out: wheel–rail contact and track compliance (the wheelset follows
//! the rail exactly, so the contact resonance near 50–100 Hz is absent and
//! short-wavelength loads are not what a compliant contact would give),
//! lateral dynamics (only the quasi-static unbalanced force), the
//! wheelset's own roll inertia beyond the lumped m_w b², and the
//! acceleration of the cant ramp's kinks (impulses on an ideal ramp).

use num_complex::Complex64;

use crate::curve::GRAVITY;
use crate::lanes;
use crate::vehicle::{CheckedVehicle, Model, RAIL_INPUTS, air_spring_rows, axle_boxes};

/// Air springs of the car: front bogie left, right; rear bogie left, right.
pub const AIR_SPRINGS: usize = 4;
/// Axle-box springs: wheelset j (leading first), left then right.
pub const AXLE_BOXES: usize = 8;
/// Wheels: wheelset j (leading first), left then right.
pub const WHEELS: usize = 8;

/// An output `y = a·q + c·q̇ + Σ_i (d_i z_i + e_i ż_i + h_i z̈_i)` of the
/// state and the eight rail inputs z_i (input `2j` the left rail under
/// wheelset j).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearOutput {
    /// a, on q.
    pub displacement: Vec<f64>,
    /// c, on q̇.
    pub velocity: Vec<f64>,
    /// d, on the rail inputs.
    pub rail: [f64; RAIL_INPUTS],
    /// e, on their velocities.
    pub rail_velocity: [f64; RAIL_INPUTS],
    /// h, on their accelerations.
    pub rail_acceleration: [f64; RAIL_INPUTS],
    /// Highest frequency (Hz) of the rail inputs counted in the rail part.
    pub rail_max_frequency_hz: f64,
}

impl LinearOutput {
    fn zero(dofs: usize) -> Self {
        Self {
            displacement: vec![0.0; dofs],
            velocity: vec![0.0; dofs],
            rail: [0.0; RAIL_INPUTS],
            rail_velocity: [0.0; RAIL_INPUTS],
            rail_acceleration: [0.0; RAIL_INPUTS],
            rail_max_frequency_hz: f64::INFINITY,
        }
    }

    /// Whether the rail inputs enter the output at all.
    pub fn reads_rails(&self) -> bool {
        [&self.rail, &self.rail_velocity, &self.rail_acceleration]
            .iter()
            .any(|row| row.iter().any(|&x| x != 0.0))
    }

    /// The state row `[a; c]` on `x = [q; q̇]`.
    pub fn state_row(&self) -> Vec<f64> {
        [self.displacement.as_slice(), &self.velocity].concat()
    }

    /// The complex amplitude at angular frequency ω of the rail part, for
    /// rail-input amplitudes `rails`.
    pub fn rail_harmonic(&self, omega: f64, rails: &[Complex64]) -> Complex64 {
        SparseOutput::new(self).rail_harmonic(omega, rails)
    }

    /// The complex amplitude at ω of the whole output, for the response
    /// amplitudes `q` (every DOF) and the rail-input amplitudes `rails`.
    pub fn harmonic(&self, omega: f64, q: &[Complex64], rails: &[Complex64]) -> Complex64 {
        SparseOutput::new(self).harmonic(omega, q, rails)
    }
}

/// A [`LinearOutput`] without its zero coefficients, to evaluate at many
/// harmonics. Its values are the full output's to the last bit: a term
/// left out is an exact zero, and adding one to a sum that starts from +0
/// changes nothing (such a sum is never −0).
#[derive(Clone, Debug, PartialEq)]
pub struct SparseOutput {
    /// `(dof, a, c)` where a or c is not zero.
    state: Vec<(usize, f64, f64)>,
    /// `(input, d, e, h)` where d, e or h is not zero.
    rail: Vec<(usize, f64, f64, f64)>,
    rail_max_frequency_hz: f64,
}

impl SparseOutput {
    /// The non-zero coefficients of `output`.
    pub fn new(output: &LinearOutput) -> Self {
        let state = output
            .displacement
            .iter()
            .zip(&output.velocity)
            .enumerate()
            .filter(|&(_, (&a, &c))| a != 0.0 || c != 0.0)
            .map(|(i, (&a, &c))| (i, a, c))
            .collect();
        let rail = (0..RAIL_INPUTS)
            .map(|i| {
                (
                    i,
                    output.rail[i],
                    output.rail_velocity[i],
                    output.rail_acceleration[i],
                )
            })
            .filter(|&(_, d, e, h)| d != 0.0 || e != 0.0 || h != 0.0)
            .collect();
        Self {
            state,
            rail,
            rail_max_frequency_hz: output.rail_max_frequency_hz,
        }
    }

    /// The output `r·q` of the displacements alone, for the row `r`.
    pub fn of_displacements(row: &[f64]) -> Self {
        Self {
            state: row
                .iter()
                .enumerate()
                .filter(|&(_, &r)| r != 0.0)
                .map(|(i, &r)| (i, r, 0.0))
                .collect(),
            rail: Vec::new(),
            rail_max_frequency_hz: f64::INFINITY,
        }
    }

    /// See [`LinearOutput::rail_harmonic`].
    pub fn rail_harmonic(&self, omega: f64, rails: &[Complex64]) -> Complex64 {
        if omega > std::f64::consts::TAU * self.rail_max_frequency_hz {
            return Complex64::new(0.0, 0.0);
        }
        self.rail
            .iter()
            .map(|&(i, d, e, h)| Complex64::new(d - omega * omega * h, omega * e) * rails[i])
            .sum()
    }

    /// See [`LinearOutput::harmonic`].
    pub fn harmonic(&self, omega: f64, q: &[Complex64], rails: &[Complex64]) -> Complex64 {
        let state: Complex64 = self
            .state
            .iter()
            .map(|&(i, a, c)| Complex64::new(a, omega * c) * q[i])
            .sum();
        state + self.rail_harmonic(omega, rails)
    }
}

/// Complex amplitudes at many harmonics, real and imaginary parts apart,
/// one row of `len` harmonics per entry: what an output evaluates at every
/// harmonic at once ([`SparseOutput::harmonics`]), a term at a time over
/// the harmonics, which the processor does several lanes at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct SplitAmplitudes {
    re: Vec<f64>,
    im: Vec<f64>,
    len: usize,
}

impl SplitAmplitudes {
    /// `rows` rows of `len` harmonics in the buffers `re` and `im`, their
    /// entries whatever the buffers held: for a caller that sets every
    /// entry it reads (fresh zeroed pages for every run cost more than
    /// the run's arithmetic on them).
    pub fn in_buffers(rows: usize, len: usize, mut re: Vec<f64>, mut im: Vec<f64>) -> Self {
        re.resize(rows * len, 0.0);
        im.resize(rows * len, 0.0);
        Self { re, im, len }
    }

    /// The buffers back, for [`SplitAmplitudes::in_buffers`].
    pub fn into_buffers(self) -> (Vec<f64>, Vec<f64>) {
        (self.re, self.im)
    }

    /// Harmonics per row.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the rows hold no harmonic.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sets harmonic `i` of row `row`.
    pub fn set(&mut self, row: usize, i: usize, value: Complex64) {
        self.re[row * self.len + i] = value.re;
        self.im[row * self.len + i] = value.im;
    }

    /// Harmonic `i` of row `row`.
    pub fn get(&self, row: usize, i: usize) -> Complex64 {
        Complex64::new(self.re[row * self.len + i], self.im[row * self.len + i])
    }

    /// Every row, real parts and imaginary parts, row after row.
    pub fn rows_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        (&mut self.re, &mut self.im)
    }

    /// Row `row`: its real and its imaginary parts.
    pub fn row(&self, row: usize) -> (&[f64], &[f64]) {
        let range = row * self.len..(row + 1) * self.len;
        (&self.re[range.clone()], &self.im[range])
    }
}

impl SparseOutput {
    /// [`SparseOutput::harmonic`] at every harmonic i: angular frequency
    /// `omega[i]`, DOF d's response at `q` row d and rail input r's
    /// amplitude at `rails` row r; into row 0 of `out` (two rows, the
    /// second scratch). The same numbers: each term is formed and summed
    /// in the same order.
    pub fn harmonics(
        &self,
        omega: &[f64],
        q: &SplitAmplitudes,
        rails: &SplitAmplitudes,
        out: &mut SplitAmplitudes,
    ) {
        struct Harmonics<'a> {
            output: &'a SparseOutput,
            omega: &'a [f64],
            q: &'a SplitAmplitudes,
            rails: &'a SplitAmplitudes,
            out: &'a mut SplitAmplitudes,
        }
        impl lanes::Kernel for Harmonics<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                (self.output).harmonics_here(self.omega, self.q, self.rails, self.out)
            }
        }
        lanes::on_widest_unit(Harmonics {
            output: self,
            omega,
            q,
            rails,
            out,
        })
    }

    /// [`SparseOutput::harmonics`], compiled where it is called.
    #[inline(always)]
    fn harmonics_here(
        &self,
        omega: &[f64],
        q: &SplitAmplitudes,
        rails: &SplitAmplitudes,
        out: &mut SplitAmplitudes,
    ) {
        let len = omega.len().min(out.len);
        let (out_re, rail_re) = out.re.split_at_mut(out.len);
        let (out_im, rail_im) = out.im.split_at_mut(out.len);
        let (omega, out_re, out_im) = (&omega[..len], &mut out_re[..len], &mut out_im[..len]);
        // The first term is written, the others added: the same sums as
        // from zero (0 + x = x), without a pass that zeroes the rows.
        let mut first = true;
        for &(d, a, c) in &self.state {
            let (x_re, x_im) = q.row(d);
            let terms = omega.iter().zip(&x_re[..len]).zip(&x_im[..len]);
            let outs = out_re.iter_mut().zip(out_im.iter_mut());
            if std::mem::take(&mut first) {
                for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(terms) {
                    // (a + iωc)(x_re + i x_im)
                    let wc = w * c;
                    *y_re = a * x_re - wc * x_im;
                    *y_im = a * x_im + wc * x_re;
                }
            } else {
                for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(terms) {
                    let wc = w * c;
                    *y_re += a * x_re - wc * x_im;
                    *y_im += a * x_im + wc * x_re;
                }
            }
        }
        if first {
            out_re.fill(0.0);
            out_im.fill(0.0);
        }
        if self.rail.is_empty() {
            return;
        }
        // The rail part counts the harmonics up to its band's end (ω grows
        // with i); it is summed apart and then added, as in `harmonic`.
        let limit = std::f64::consts::TAU * self.rail_max_frequency_hz;
        let counted = omega.partition_point(|&w| w <= limit);
        let omega = &omega[..counted];
        let (rail_re, rail_im) = (&mut rail_re[..counted], &mut rail_im[..counted]);
        for (term, &(r, d, e, h)) in self.rail.iter().enumerate() {
            let (x_re, x_im) = rails.row(r);
            let terms = omega.iter().zip(&x_re[..counted]).zip(&x_im[..counted]);
            let outs = rail_re.iter_mut().zip(rail_im.iter_mut());
            if term == 0 {
                for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(terms) {
                    // (d − ω²h + iωe)(x_re + i x_im)
                    let (real, imag) = (d - w * w * h, w * e);
                    *y_re = real * x_re - imag * x_im;
                    *y_im = real * x_im + imag * x_re;
                }
            } else {
                for ((y_re, y_im), ((&w, &x_re), &x_im)) in outs.zip(terms) {
                    let (real, imag) = (d - w * w * h, w * e);
                    *y_re += real * x_re - imag * x_im;
                    *y_im += real * x_im + imag * x_re;
                }
            }
        }
        let rails = rail_re.iter().zip(rail_im.iter());
        for ((y_re, y_im), (r_re, r_im)) in out_re.iter_mut().zip(out_im.iter_mut()).zip(rails) {
            *y_re += r_re;
            *y_im += r_im;
        }
    }
}

/// Every limit output of a vehicle, and what turns them into the figures.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitOutputs {
    /// Air-spring elongation (m), [`AIR_SPRINGS`] of them.
    pub air_springs: Vec<LinearOutput>,
    /// Axle-box spring elongation (m), [`AXLE_BOXES`] of them.
    pub axle_boxes: Vec<LinearOutput>,
    /// Change of each wheel's load from the suspension and the wheelset's
    /// inertia (N, positive: more load), [`WHEELS`] of them.
    pub wheel_loads: Vec<LinearOutput>,
    /// Static wheel load Q₀ on level straight track (N).
    pub static_wheel_load_n: f64,
    /// `r₀ (m_b/4 + m_t/2 + m_w)/(2b)` (kg): the outer wheel's load gain per
    /// m/s² of unbalanced acceleration below the axles.
    pub curve_load_per_acceleration_kg: f64,
}

impl LimitOutputs {
    /// The limit outputs of `model` built from `vehicle`; the rail part of
    /// the wheel loads counts the track up to `wheel_load_max_frequency_hz`.
    pub fn new(vehicle: &CheckedVehicle, model: &Model, wheel_load_max_frequency_hz: f64) -> Self {
        let dofs = model.dofs();
        let air_springs = air_spring_rows(vehicle, model.kind)
            .into_iter()
            .map(|spring| LinearOutput {
                displacement: spring.row,
                ..LinearOutput::zero(dofs)
            })
            .collect();
        let boxes = axle_boxes(vehicle, dofs);
        let axle_boxes = boxes
            .iter()
            .map(|b| {
                let mut out = LinearOutput::zero(dofs);
                out.displacement.clone_from(&b.row);
                out.rail[2 * b.wheelset] = -b.rail_share[0];
                out.rail[2 * b.wheelset + 1] = -b.rail_share[1];
                out
            })
            .collect();
        let mut wheel_loads: Vec<LinearOutput> = (0..WHEELS)
            .map(|_| LinearOutput {
                rail_max_frequency_hz: wheel_load_max_frequency_hz,
                ..LinearOutput::zero(dofs)
            })
            .collect();
        for b in &boxes {
            for side in 0..2 {
                let wheel = &mut wheel_loads[2 * b.wheelset + side];
                let share = b.rail_share[side];
                for (i, &g) in b.row.iter().enumerate() {
                    wheel.displacement[i] -= share * vehicle.kp * g;
                    wheel.velocity[i] -= share * vehicle.cp * g;
                }
                for rail_side in 0..2 {
                    let input = 2 * b.wheelset + rail_side;
                    let lever = share * b.rail_share[rail_side];
                    wheel.rail[input] += lever * vehicle.kp;
                    wheel.rail_velocity[input] += lever * vehicle.cp;
                }
            }
        }
        for (i, wheel) in wheel_loads.iter_mut().enumerate() {
            wheel.rail_acceleration[i] = 0.5 * vehicle.wheelset_mass_kg;
        }
        let (m_b, m_t, m_w) = (
            vehicle.body_mass_kg,
            vehicle.bogie_mass_kg,
            vehicle.wheelset_mass_kg,
        );
        let r0 = vehicle.wheel_radius;
        Self {
            air_springs,
            axle_boxes,
            wheel_loads,
            static_wheel_load_n: GRAVITY * (m_b / 8.0 + m_t / 4.0 + m_w / 2.0),
            curve_load_per_acceleration_kg: r0 * (m_b / 4.0 + m_t / 2.0 + m_w) / (2.0 * vehicle.b),
        }
    }

    /// Every output in the order of [`LimitSignals`]: air springs, axle
    /// boxes, wheels.
    pub fn all(&self) -> impl Iterator<Item = &LinearOutput> {
        self.air_springs
            .iter()
            .chain(&self.axle_boxes)
            .chain(&self.wheel_loads)
    }
}

/// The recorded limit outputs of one run, sample by sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LimitSignals {
    /// Air-spring elongation (m), one signal per spring.
    pub air_spring_m: Vec<Vec<f64>>,
    /// Axle-box spring elongation (m), one signal per spring.
    pub axle_box_m: Vec<Vec<f64>>,
    /// Wheel unloading `(Q₀ − Q)/Q₀`, one signal per wheel.
    pub wheel_unloading: Vec<Vec<f64>>,
}

impl LimitSignals {
    /// Splits the signals of [`LimitOutputs::all`] (wheel loads in N) and
    /// turns the wheel loads into unloading shares of `static_wheel_load_n`.
    pub fn from_outputs(mut signals: Vec<Vec<f64>>, static_wheel_load_n: f64) -> Self {
        let mut wheel_unloading = signals.split_off((AIR_SPRINGS + AXLE_BOXES).min(signals.len()));
        let axle_box_m = signals.split_off(AIR_SPRINGS.min(signals.len()));
        // One division, then a product a sample.
        let per_newton = -1.0 / static_wheel_load_n;
        for signal in &mut wheel_unloading {
            signal.iter_mut().for_each(|dq| *dq *= per_newton);
        }
        Self {
            air_spring_m: signals,
            axle_box_m,
            wheel_unloading,
        }
    }

    /// Largest |travel| of any air spring (mm).
    pub fn secondary_travel_max_mm(&self) -> f64 {
        1e3 * largest_magnitude(&self.air_spring_m)
    }

    /// Largest |travel| of any axle-box spring (mm).
    pub fn primary_travel_max_mm(&self) -> f64 {
        1e3 * largest_magnitude(&self.axle_box_m)
    }

    /// Largest unloading ΔQ/Q₀ of any wheel (negative when every wheel
    /// always carries more than its static load).
    pub fn wheel_unloading_max(&self) -> f64 {
        (self.wheel_unloading.iter()).fold(f64::NEG_INFINITY, |m, signal| lanes::largest(signal, m))
    }
}

fn largest_magnitude(signals: &[Vec<f64>]) -> f64 {
    (signals.iter()).fold(0.0, |m, signal| lanes::largest_magnitude(signal, m))
}
