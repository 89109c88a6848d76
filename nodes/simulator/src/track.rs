//! Random track irregularities: German spectra and their realisation as a
//! sum of harmonics.
//!
//! Spectra (Ω in rad/m, S one-sided in m²/(rad/m), σ² = ∫S dΩ), as in the
//! checked reference (the widely cited German set):
//! * vertical profile `S_v = A_v Ω_c² / [(Ω² + Ω_r²)(Ω² + Ω_c²)]`
//! * alignment `S_a = A_a Ω_c² / [(Ω² + Ω_r²)(Ω² + Ω_c²)]` (not used by the
//!   vertical model; provided for completeness)
//! * cross-level angle `S_c = (A_v/b²) Ω_c² Ω² / [(Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)]`
//!   with Ω_c = 0.8246, Ω_r = 0.0206, Ω_s = 0.438 rad/m, b = 0.75 m.
//!
//! Realisation: the section of length L is periodic, harmonics sit on the
//! grid `Ω_k = 2πk/L` for every k with `2π/λ_max ≤ Ω_k ≤ 2π/λ_min`, with
//! amplitude `a_k = √(2 S(Ω_k) ΔΩ)`, `ΔΩ = 2π/L`, and a uniform random
//! phase. Realised variance is therefore `Σ S(Ω_k) ΔΩ ≈ ∫S dΩ` over the band.
//! Profile and cross-level angle use two independent phase sets: streams 0
//! and 1 of a `ChaCha8Rng` seeded with the track seed, so the same seed gives
//! the same track everywhere (common random numbers). Harmonic k takes draw
//! k − 1 of each stream whatever the band, so bands that overlap share the
//! phases of their common harmonics: a longer band adds wavelengths to the
//! same track.
//!
//! Rails: `z_L = z_v + b φ_c`, `z_R = z_v − b φ_c` (left rail first; y points
//! to the left as in [`crate::vehicle`]).

use std::cell::RefCell;

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::SimError;
use crate::kept::{Kept, kept};
use crate::params::{Spectrum, TrackSettings};
use crate::vehicle::{non_negative, positive};

/// Ω_c of the German spectra (rad/m).
pub const OMEGA_C: f64 = 0.8246;
/// Ω_r of the German spectra (rad/m).
pub const OMEGA_R: f64 = 0.0206;
/// Ω_s of the German cross-level spectrum (rad/m).
pub const OMEGA_S: f64 = 0.438;

/// Largest number of harmonics or track points a realisation may hold.
pub const MAX_POINTS: u64 = 50_000_000;

/// Roughness coefficients (A_v, A_a) in m·rad.
pub fn coefficients(spectrum: Spectrum) -> (f64, f64) {
    match spectrum {
        Spectrum::GermanHigh => (1.080e-6, 6.125e-7),
        Spectrum::GermanLow => (4.032e-7, 2.119e-7),
    }
}

/// Vertical-profile PSD S_v(Ω), m²/(rad/m).
pub fn vertical_psd(spectrum: Spectrum, omega: f64) -> f64 {
    let (a_v, _) = coefficients(spectrum);
    let w2 = omega * omega;
    a_v * OMEGA_C * OMEGA_C / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C))
}

/// Alignment PSD S_a(Ω), m²/(rad/m).
pub fn alignment_psd(spectrum: Spectrum, omega: f64) -> f64 {
    let (_, a_a) = coefficients(spectrum);
    let w2 = omega * omega;
    a_a * OMEGA_C * OMEGA_C / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C))
}

/// Cross-level angle PSD S_c(Ω), rad²/(rad/m), b the contact semi-spacing.
pub fn cross_level_psd(spectrum: Spectrum, omega: f64, b: f64) -> f64 {
    let (a_v, _) = coefficients(spectrum);
    let w2 = omega * omega;
    a_v / (b * b) * OMEGA_C * OMEGA_C * w2
        / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C) * (w2 + OMEGA_S * OMEGA_S))
}

/// Validates track settings; `prefix` is the dotted path of the settings
/// (`"settings.track"` inside a case).
pub fn validate(settings: &TrackSettings, prefix: &str) -> Result<(), SimError> {
    let f = |name: &str| format!("{prefix}.{name}");
    let min = positive(&f("min_wavelength_m"), settings.min_wavelength_m)?;
    let max = positive(&f("max_wavelength_m"), settings.max_wavelength_m)?;
    let length = positive(&f("section_length_m"), settings.section_length_m)?;
    positive(&f("quality"), settings.quality)?;
    if max <= min {
        return Err(SimError::invalid(
            f("max_wavelength_m"),
            max,
            "must exceed the shortest wavelength",
        ));
    }
    if length < max {
        return Err(SimError::invalid(
            f("section_length_m"),
            length,
            "must be at least the longest wavelength",
        ));
    }
    let harmonics = length / min;
    if harmonics > MAX_POINTS as f64 {
        return Err(SimError::TooLarge {
            what: "track harmonics",
            count: harmonics as u64,
            limit: MAX_POINTS,
        });
    }
    let (first, last) = band(settings);
    if first > last {
        return Err(SimError::invalid(
            f("section_length_m"),
            length,
            "leaves no harmonic of the section inside the wavelength band",
        ));
    }
    Ok(())
}

/// First and last harmonic index inside the band.
fn band(settings: &TrackSettings) -> (usize, usize) {
    let l = settings.section_length_m;
    // A hair of tolerance keeps band edges that fall on the grid inside.
    let first = (l / settings.max_wavelength_m - 1e-9).ceil().max(1.0) as usize;
    let last = (l / settings.min_wavelength_m + 1e-9).floor() as usize;
    (first, last)
}

/// The harmonics of one realisation: `z(s) = Re Σ Z_k e^{iΩ_k s}`.
#[derive(Clone, Debug, PartialEq)]
pub struct Harmonics {
    /// Section length L (m), the period of the profile.
    pub section_length_m: f64,
    /// Index k of the first harmonic (Ω_k = 2πk/L); the others follow.
    pub first_k: usize,
    /// Complex amplitudes of the left rail.
    pub left: Vec<Complex64>,
    /// Complex amplitudes of the right rail.
    pub right: Vec<Complex64>,
}

/// What a realisation's amplitudes depend on (not its seed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct AmplitudeKey {
    spectrum: Spectrum,
    first: usize,
    last: usize,
    /// Bits of ΔΩ and of b.
    d_omega: u64,
    b: u64,
}

/// The generator of one phase set, placed at harmonic `first`: harmonic k
/// always takes draw k − 1 of its stream, whatever the band, so that two
/// bands share the phases of the harmonics they share (a longer band adds
/// wavelengths to the same track instead of drawing another one).
fn phase_stream(seed: u64, stream: u64, first: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    // A draw of an f64 takes one u64, two of the generator's 32-bit words.
    rng.set_word_pos(2 * (first as u128 - 1));
    rng
}

/// Amplitude sets a thread keeps.
const KEPT_AMPLITUDES: usize = 4;

/// The sines and the cosines of `phases`, four at a time (vector code
/// for the portable target: the same numbers on every host).
fn sines_and_cosines(phases: [f64; PHASE_LANES]) -> ([f64; PHASE_LANES], [f64; PHASE_LANES]) {
    let (sines, cosines) = wide::f64x4::from(phases).sin_cos();
    (sines.to_array(), cosines.to_array())
}

/// Random phases whose sines and cosines are taken together: a vector
/// sine and cosine costs little more than one scalar pair, and the scalar
/// pairs were a tenth of a frequency-domain run.
const PHASE_LANES: usize = 4;

thread_local! {
    /// The amplitudes `(a_v, a_c b)` of the harmonics, by what they depend
    /// on: every run of a study has the same spectrum, band, section and
    /// rail spacing, and only its random phases differ.
    static AMPLITUDES: Kept<AmplitudeKey, [(f64, f64)]> = RefCell::default();
}

impl Harmonics {
    /// Draws the realisation for checked `settings` (see the module doc).
    pub fn new(settings: &TrackSettings, b: f64) -> Result<Self, SimError> {
        validate(settings, "track")?;
        positive("contact_semi_spacing_m", b)?;
        let (first, last) = band(settings);
        let l = settings.section_length_m;
        let d_omega = 2.0 * std::f64::consts::PI / l;
        let mut profile_rng = phase_stream(settings.seed, 0, first);
        let mut cross_rng = phase_stream(settings.seed, 1, first);
        let count = last + 1 - first;
        let mut left = Vec::with_capacity(count);
        let mut right = Vec::with_capacity(count);
        let key = AmplitudeKey {
            spectrum: settings.spectrum,
            first,
            last,
            d_omega: d_omega.to_bits(),
            b: b.to_bits(),
        };
        let amplitudes = kept(&AMPLITUDES, key, KEPT_AMPLITUDES, || {
            (first..=last)
                .map(|k| {
                    let omega = k as f64 * d_omega;
                    let a_v = (2.0 * vertical_psd(settings.spectrum, omega) * d_omega).sqrt();
                    let a_c = (2.0 * cross_level_psd(settings.spectrum, omega, b) * d_omega).sqrt();
                    (a_v, a_c * b)
                })
                .collect()
        });
        // Four harmonics at a time (the last group padded with zero
        // phases), so that every phase goes through the same sine and
        // cosine whatever the band's length.
        for group in amplitudes.chunks(PHASE_LANES) {
            let mut phase_v = [0.0; PHASE_LANES];
            let mut phase_c = [0.0; PHASE_LANES];
            for (v, c) in phase_v.iter_mut().zip(&mut phase_c).take(group.len()) {
                *v = profile_rng.random::<f64>() * std::f64::consts::TAU;
                *c = cross_rng.random::<f64>() * std::f64::consts::TAU;
            }
            let (sin_v, cos_v) = sines_and_cosines(phase_v);
            let (sin_c, cos_c) = sines_and_cosines(phase_c);
            for (h, &(a_v, a_c_b)) in group.iter().enumerate() {
                // a e^{iφ}, as `Complex64::from_polar(a, φ)` forms it.
                let zv = Complex64::new(a_v * cos_v[h], a_v * sin_v[h]);
                let zc = Complex64::new(a_c_b * cos_c[h], a_c_b * sin_c[h]);
                // Times 1.0 when the quality is as given: exact, the same bits.
                left.push((zv + zc) * settings.quality);
                right.push((zv - zc) * settings.quality);
            }
        }
        Ok(Self {
            section_length_m: l,
            first_k: first,
            left,
            right,
        })
    }

    /// The realisation whose first-order hold at `speed_m_s` and time step
    /// `step_s` reproduces this one: every harmonic divided by
    /// `sinc²(ω h / 2)` (with `ω = v Ω_k`).
    ///
    /// A first-order-hold scheme sees the forces as the piecewise-linear
    /// interpolant of their values at the steps, whose component at the
    /// harmonic's own frequency is `sinc²(ω h / 2) ≈ 1 − (ω h)²/12` of the
    /// true one: an O(h²) loss of amplitude that grows with frequency and
    /// is the leading error of a time-domain run against the exact
    /// harmonic solution. Scaling the harmonics up by its inverse removes
    /// it; what remains are the interpolant's images near multiples of the
    /// step rate, `(ω h / 2π m)²` smaller and filtered out by the
    /// suspension.
    pub fn hold_compensated(&self, speed_m_s: f64, step_s: f64) -> Self {
        let gain = |i: usize| {
            let x = 0.5 * speed_m_s * self.omega(i) * step_s;
            if x == 0.0 { 1.0 } else { (x / x.sin()).powi(2) }
        };
        let scale = |amplitudes: &[Complex64]| -> Vec<Complex64> {
            amplitudes
                .iter()
                .enumerate()
                .map(|(i, a)| a * gain(i))
                .collect()
        };
        Self {
            section_length_m: self.section_length_m,
            first_k: self.first_k,
            left: scale(&self.left),
            right: scale(&self.right),
        }
    }

    /// Index of the last harmonic.
    pub fn last_k(&self) -> usize {
        self.first_k + self.left.len() - 1
    }

    /// Spatial frequency of harmonic number `i` (0-based within the band).
    pub fn omega(&self, i: usize) -> f64 {
        (self.first_k + i) as f64 * std::f64::consts::TAU / self.section_length_m
    }

    /// Samples one period on `n` equally spaced points (step L/n) with the
    /// exact slope dz/ds: returns `[left, right, left_slope, right_slope]`.
    /// `n` must exceed twice the last harmonic index.
    pub fn sample_grid(&self, n: usize) -> Result<[Vec<f64>; 4], SimError> {
        if n <= 2 * self.last_k() {
            return Err(SimError::Numerical {
                stage: "track grid coarser than the shortest wavelength",
            });
        }
        let inverse = crate::fft::inverse_plan(n);
        let mut out: [Vec<f64>; 4] = Default::default();
        for (slot, (rail, slope)) in [
            (&self.left, false),
            (&self.right, false),
            (&self.left, true),
            (&self.right, true),
        ]
        .into_iter()
        .enumerate()
        {
            let mut spectrum = inverse.make_input_vec();
            for (i, z) in rail.iter().enumerate() {
                let factor = if slope {
                    Complex64::new(0.0, self.omega(i))
                } else {
                    Complex64::new(1.0, 0.0)
                };
                spectrum[self.first_k + i] = 0.5 * z * factor;
            }
            let mut signal = inverse.make_output_vec();
            inverse
                .process(&mut spectrum, &mut signal)
                .map_err(|_| SimError::Numerical {
                    stage: "inverse FFT of the track",
                })?;
            out[slot] = signal;
        }
        Ok(out)
    }
}

/// A sampled track: left and right rail vertical irregularity.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Positions along the track (m), from 0 in steps of `step_m`, below the
    /// section length.
    pub position_m: Vec<f64>,
    /// Left rail height (m).
    pub left_m: Vec<f64>,
    /// Right rail height (m).
    pub right_m: Vec<f64>,
}

/// Generates one section of track sampled every `step_m` metres.
/// When the section holds a whole number of steps fine enough for the
/// shortest wavelength this is an inverse FFT; otherwise the harmonics are
/// summed directly at each position (same values, slower).
pub fn generate(
    settings: &TrackSettings,
    contact_semi_spacing_m: f64,
    step_m: f64,
) -> Result<Track, SimError> {
    let step = positive("step_m", step_m)?;
    non_negative("contact_semi_spacing_m", contact_semi_spacing_m)?;
    let harmonics = Harmonics::new(settings, contact_semi_spacing_m)?;
    let l = settings.section_length_m;
    let ratio = l / step;
    if ratio > MAX_POINTS as f64 {
        return Err(SimError::TooLarge {
            what: "track points",
            count: ratio as u64,
            limit: MAX_POINTS,
        });
    }
    let whole = ratio.round();
    if (ratio - whole).abs() < 1e-9 * ratio.max(1.0) && whole as usize > 2 * harmonics.last_k() {
        let n = whole as usize;
        let [left, right, _, _] = harmonics.sample_grid(n)?;
        let position_m = (0..n).map(|m| m as f64 * step).collect();
        return Ok(Track {
            position_m,
            left_m: left,
            right_m: right,
        });
    }
    let n = (ratio - 1e-9).ceil().max(1.0) as usize;
    let mut position_m = Vec::with_capacity(n);
    let mut left_m = Vec::with_capacity(n);
    let mut right_m = Vec::with_capacity(n);
    for m in 0..n {
        let s = m as f64 * step;
        let (mut zl, mut zr) = (0.0, 0.0);
        for i in 0..harmonics.left.len() {
            let e = Complex64::from_polar(1.0, harmonics.omega(i) * s);
            zl += (harmonics.left[i] * e).re;
            zr += (harmonics.right[i] * e).re;
        }
        position_m.push(s);
        left_m.push(zl);
        right_m.push(zr);
    }
    Ok(Track {
        position_m,
        left_m,
        right_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_phases_sines_and_cosines_are_the_standard_ones_to_rounding() {
        // Phases are 2π u for u in [0, 1): the whole turn, its ends and
        // the quadrant boundaries where the reduction switches.
        let tau = std::f64::consts::TAU;
        let mut phases: Vec<f64> = (0..40_000).map(|i| tau * f64::from(i) / 40_000.0).collect();
        phases.extend([
            0.0,
            tau * (1.0 - f64::EPSILON),
            tau / 4.0,
            tau / 2.0,
            3.0 * tau / 4.0,
        ]);
        let mut worst = 0.0f64;
        for group in phases.chunks(PHASE_LANES) {
            let mut four = [0.0; PHASE_LANES];
            four[..group.len()].copy_from_slice(group);
            let (sines, cosines) = sines_and_cosines(four);
            for (h, &phase) in group.iter().enumerate() {
                let (sin, cos) = phase.sin_cos();
                worst = worst
                    .max((sines[h] - sin).abs())
                    .max((cosines[h] - cos).abs());
            }
        }
        // Two units in the last place of 1.
        assert!(worst <= 2.0 * f64::EPSILON, "largest difference {worst:e}");
    }
}
