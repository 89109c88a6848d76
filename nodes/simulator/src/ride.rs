//! Sperling ride index W (GB 5599), spectral and filter methods.
//!
//! Spectral method (GB 5599, as practised for GB/T 5599-2019): the signal is
//! cut into windows of `window_s` with `overlap`; each window has its mean
//! removed, is weighted (Hann `w[n] = ½(1 − cos 2πn/N)` or rectangular),
//! transformed, and amplitude-corrected so that an on-bin sine of amplitude
//! A shows peak amplitude A: `A_k = 2|X_k| / Σw`. Every bin with
//! `f_min ≤ f_k ≤ f_max` contributes
//! `W_k = 0.896 (A_k³ F(f_k) / f_k)^0.1` (A in cm/s²) and the window's index is
//! `W = (Σ W_k¹⁰)^0.1`. The result is the
//! [`RideStatistic`](crate::params::RideStatistic) of the window
//! values (the largest by default).
//! [`amplitude_spectrum`] averages the `A_k` of the same windows, so a plot
//! of it shows exactly what the index weighs.
//!
//! Frequency weighting F(f):
//! * vertical: 0.325 f² (f < 5.9 Hz), 400/f² (5.9–20 Hz), 1 (f ≥ 20 Hz);
//! * lateral: 0.8 f² (f < 5.4 Hz), 650/f² (5.4–26 Hz), 1 (f ≥ 26 Hz).
//!
//! Filter method (Forstberg): `W_z = 4.42 a_w^0.3`, a_w the RMS in m/s² of
//! the signal weighted by
//! `B(f) = 0.588 √[(1.911 f² + (0.25 f²)²) / ((1 − 0.277 f²)² + (1.563 f − 0.0368 f³)²)]`.
//! The weighting is applied to each (rectangular, mean-removed) window in the
//! frequency domain over the same band, which gives the same RMS as the
//! time-domain filter by Parseval, and W is again the statistic of the
//! window values.
//! B is defined for vertical motion; for the lateral direction this crate
//! uses `B_y = B · (F_y/F_z)^{1/3}`, which carries the lateral/vertical ratio
//! of the spectral weighting over to the filter (a documented choice, not
//! a standard).

use std::cell::RefCell;
use std::rc::Rc;

use num_complex::Complex64;

use crate::error::SimError;
use crate::kept::{Kept, kept};
use crate::lanes;
use crate::params::{RideMethod, RideSettings, Window};
use crate::vehicle::positive;

/// Direction of the acceleration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Vertical (W_z).
    Vertical,
    /// Lateral (W_y).
    Lateral,
}

/// The ride index of one signal.
#[derive(Clone, Debug, PartialEq)]
pub struct SperlingResult {
    /// The settings' statistic of the window values.
    pub w: f64,
    /// W of each analysis window, in time order.
    pub window_w: Vec<f64>,
}

/// Sperling frequency weighting F(f).
pub fn frequency_weighting(direction: Direction, f: f64) -> f64 {
    match direction {
        Direction::Vertical => {
            if f < 5.9 {
                0.325 * f * f
            } else if f < 20.0 {
                400.0 / (f * f)
            } else {
                1.0
            }
        }
        Direction::Lateral => {
            if f < 5.4 {
                0.8 * f * f
            } else if f < 26.0 {
                650.0 / (f * f)
            } else {
                1.0
            }
        }
    }
}

/// Sperling value of one harmonic of peak amplitude `amplitude_m_s2` at `f`.
pub fn harmonic_w(direction: Direction, amplitude_m_s2: f64, f: f64) -> f64 {
    let a_cm = amplitude_m_s2 * 100.0;
    0.896 * (a_cm.powi(3) * frequency_weighting(direction, f) / f).powf(0.1)
}

/// Forstberg's B weighting (vertical), and its lateral counterpart.
pub fn b_weighting(direction: Direction, f: f64) -> f64 {
    let f2 = f * f;
    let num = 1.911 * f2 + (0.25 * f2).powi(2);
    let den = (1.0 - 0.277 * f2).powi(2) + (1.563 * f - 0.0368 * f2 * f).powi(2);
    let b = 0.588 * (num / den).sqrt();
    match direction {
        Direction::Vertical => b,
        Direction::Lateral => {
            b * (frequency_weighting(Direction::Lateral, f)
                / frequency_weighting(Direction::Vertical, f))
            .cbrt()
        }
    }
}

/// Validates ride settings; `prefix` is their dotted path.
pub fn validate(settings: &RideSettings, prefix: &str) -> Result<(), SimError> {
    let f = |name: &str| format!("{prefix}.{name}");
    positive(&f("window_s"), settings.window_s)?;
    let overlap = settings.overlap;
    if !overlap.is_finite() || !(0.0..1.0).contains(&overlap) {
        return Err(SimError::invalid(
            f("overlap"),
            overlap,
            "must be a share in [0, 1)",
        ));
    }
    let lo = positive(&f("min_frequency_hz"), settings.min_frequency_hz)?;
    let hi = positive(&f("max_frequency_hz"), settings.max_frequency_hz)?;
    if hi <= lo {
        return Err(SimError::invalid(
            f("max_frequency_hz"),
            hi,
            "must exceed the lowest frequency",
        ));
    }
    Ok(())
}

/// Samples per window and from one window start to the next at `rate_hz`,
/// exactly as [`sperling`] cuts a signal.
pub fn window_layout(settings: &RideSettings, rate_hz: f64) -> Result<(usize, usize), SimError> {
    let n = validate_rate(settings, rate_hz)?;
    Ok((n, hop_of(settings, n)))
}

fn hop_of(settings: &RideSettings, n: usize) -> usize {
    (((1.0 - settings.overlap) * n as f64).round() as usize).max(1)
}

/// Whole windows in `record_s`, from the settings alone (so the same at
/// every sample rate): `1 + ⌊(record − window) / ((1 − overlap) window)⌋`,
/// none when the record is shorter than a window.
pub fn windows_in(settings: &RideSettings, record_s: f64) -> usize {
    let hop_s = (1.0 - settings.overlap) * settings.window_s;
    if record_s < settings.window_s || hop_s <= 0.0 {
        return 0;
    }
    // The tolerance keeps a record of exactly k hops from losing a window
    // to rounding; a count past usize (absurd settings, refused later)
    // saturates instead of overflowing.
    (((record_s - settings.window_s) / hop_s + 1e-9).floor() as usize).saturating_add(1)
}

/// Checks the signal-dependent limits: Nyquist and the window length.
fn validate_rate(settings: &RideSettings, rate_hz: f64) -> Result<usize, SimError> {
    positive("rate_hz", rate_hz)?;
    if settings.max_frequency_hz > rate_hz / 2.0 {
        return Err(SimError::invalid(
            "rate_hz",
            rate_hz,
            "must be at least twice the highest frequency of the ride index",
        ));
    }
    let n = (settings.window_s * rate_hz).round();
    if n < 4.0 {
        return Err(SimError::invalid(
            "ride.window_s",
            settings.window_s,
            "holds fewer than 4 samples at this rate",
        ));
    }
    if n > 1e8 {
        return Err(SimError::TooLarge {
            what: "window samples",
            count: n as u64,
            limit: 100_000_000,
        });
    }
    Ok(n as usize)
}

thread_local! {
    /// The Hann windows a thread used last, by length: a run weighs its
    /// three floor points with the same window, and a study's runs at one
    /// speed all do.
    static HANN_WINDOWS: Kept<usize, [f64]> = RefCell::default();
}

/// Hann windows a thread keeps.
const KEPT_HANN_WINDOWS: usize = 4;

/// The Hann window of n samples, `w_i = (1 − cos(2π i / n)) / 2`.
fn hann(n: usize) -> Rc<[f64]> {
    kept(&HANN_WINDOWS, n, KEPT_HANN_WINDOWS, || {
        (0..n)
            .map(|i| 0.5 * (1.0 - (std::f64::consts::TAU * i as f64 / n as f64).cos()))
            .collect()
    })
}

/// The one-sided peak amplitudes of the bins `wanted` of a window of `n`
/// samples from its spectrum.
struct BandAmplitudes<'a> {
    n: usize,
    spectrum: &'a [Complex64],
    amplitudes: &'a mut [f64],
    wanted: std::ops::Range<usize>,
    /// Σw of the window, the amplitude correction.
    weight_sum: f64,
}

impl lanes::Kernel for BandAmplitudes<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let wanted = self.wanted;
        let (amplitudes, spectrum) = (
            &mut self.amplitudes[wanted.clone()],
            &self.spectrum[wanted.clone()],
        );
        // |X| as √(re² + im²): `hypot`'s guard against overflow costs a
        // fifth of the ride index and no amplitude comes near the range it
        // guards. Every bin but 0 and n/2 (even n) holds half its
        // component's amplitude; those two hold it once.
        for (amplitude, value) in amplitudes.iter_mut().zip(spectrum) {
            *amplitude = 2.0 * value.norm_sqr().sqrt() / self.weight_sum;
        }
        // Halving is exact: the same number as the amplitude taken once.
        let once = [Some(0), self.n.is_multiple_of(2).then_some(self.n / 2)];
        for k in once.into_iter().flatten().filter(|k| wanted.contains(k)) {
            amplitudes[k - wanted.start] *= 0.5;
        }
    }
}

/// The ride index's cut of a signal into windows: length, hop and weights.
struct Windowing {
    /// Samples per window.
    n: usize,
    /// Samples from one window start to the next.
    hop: usize,
    /// Window weights.
    weights: Rc<[f64]>,
    /// Σw, the amplitude correction.
    weight_sum: f64,
}

impl Windowing {
    /// Checks the settings against the signal and builds the windows of
    /// [`sperling`]: Hann only for the spectral method with `window = hann`,
    /// because the filter method's Parseval argument needs rectangular
    /// windows.
    fn new(signal_m_s2: &[f64], rate_hz: f64, settings: &RideSettings) -> Result<Self, SimError> {
        validate(settings, "ride")?;
        let n = validate_rate(settings, rate_hz)?;
        // The sample is looked for only when there is one.
        if !lanes::all_finite(signal_m_s2)
            && let Some((index, &value)) =
                signal_m_s2.iter().enumerate().find(|(_, x)| !x.is_finite())
        {
            return Err(SimError::NonFiniteSample { index, value });
        }
        if signal_m_s2.len() < n {
            return Err(SimError::SignalTooShort {
                samples: signal_m_s2.len(),
                needed: n,
                window_s: settings.window_s,
            });
        }
        let hop = hop_of(settings, n);
        let weights = match (settings.method, settings.window) {
            (RideMethod::Gb5599, Window::Hann) => hann(n),
            _ => vec![1.0; n].into(),
        };
        let weight_sum = weights.iter().sum();
        Ok(Self {
            n,
            hop,
            weights,
            weight_sum,
        })
    }

    /// Hands the one-sided peak amplitudes `A_k`, k = 0..=N/2, of each
    /// window to `per_window`, in time order; only the bins `wanted` are
    /// worked out (the others hold whatever they held). Each window has its
    /// own mean removed first, so a slow drift of the signal does not leak
    /// into the lowest bins.
    fn for_each(
        &self,
        signal_m_s2: &[f64],
        wanted: std::ops::Range<usize>,
        mut per_window: impl FnMut(&[f64]),
    ) -> Result<(), SimError> {
        let n = self.n;
        let fft = crate::fft::forward_plan(n);
        let mut input = fft.make_input_vec();
        let mut spectrum: Vec<Complex64> = fft.make_output_vec();
        let mut amplitudes = vec![0.0; spectrum.len()];
        // One scratch for every window (`process` would allocate and zero
        // one per window: an odd length's Bluestein scratch is large).
        let mut scratch = fft.make_scratch_vec();
        let mut start = 0;
        while start + n <= signal_m_s2.len() {
            let segment = &signal_m_s2[start..start + n];
            let mean = lanes::sum(segment) / n as f64;
            for ((slot, &x), &w) in input.iter_mut().zip(segment).zip(self.weights.iter()) {
                *slot = (x - mean) * w;
            }
            fft.process_with_scratch(&mut input, &mut spectrum, &mut scratch)
                .map_err(|_| SimError::Numerical {
                    stage: "FFT of a ride window",
                })?;
            lanes::on_widest_unit(BandAmplitudes {
                n,
                spectrum: &spectrum,
                amplitudes: &mut amplitudes,
                wanted: wanted.clone(),
                weight_sum: self.weight_sum,
            });
            per_window(&amplitudes);
            start += self.hop;
        }
        Ok(())
    }
}

/// Averaged one-sided amplitude spectrum of a signal, windowed exactly as
/// [`sperling`] windows it.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudeSpectrum {
    /// Bin frequencies `k · rate / N` for k = 1..=N/2 (Hz), N the samples
    /// of one window.
    pub frequency_hz: Vec<f64>,
    /// Peak amplitude per bin, in the unit of the signal, averaged over the
    /// windows: an on-bin sine of amplitude A shows A at its bin.
    pub amplitude: Vec<f64>,
    /// Windows averaged.
    pub windows: usize,
}

/// The amplitude spectrum in which [`sperling`] weighs each frequency: the
/// same windows (length `window_s`, hop from `overlap`, mean removed, Hann
/// or rectangular as `sperling` chooses), the same amplitude correction,
/// averaged over the windows. Bins are not limited to the ride index's band.
pub fn amplitude_spectrum(
    signal_m_s2: &[f64],
    rate_hz: f64,
    settings: &RideSettings,
) -> Result<AmplitudeSpectrum, SimError> {
    let windowing = Windowing::new(signal_m_s2, rate_hz, settings)?;
    let mut sum = vec![0.0; windowing.n / 2 + 1];
    let mut windows = 0usize;
    windowing.for_each(signal_m_s2, 0..windowing.n / 2 + 1, |amplitudes| {
        for (acc, a) in sum.iter_mut().zip(amplitudes) {
            *acc += a;
        }
        windows += 1;
    })?;
    let df = rate_hz / windowing.n as f64;
    let (frequency_hz, amplitude) = (1..sum.len())
        .map(|k| (k as f64 * df, sum[k] / windows as f64))
        .unzip();
    Ok(AmplitudeSpectrum {
        frequency_hz,
        amplitude,
        windows,
    })
}

/// Sperling index of `signal_m_s2` sampled at `rate_hz` (see the module doc).
pub fn sperling(
    signal_m_s2: &[f64],
    rate_hz: f64,
    settings: &RideSettings,
    direction: Direction,
) -> Result<SperlingResult, SimError> {
    let windowing = Windowing::new(signal_m_s2, rate_hz, settings)?;
    let n = windowing.n;
    let df = rate_hz / n as f64;
    // Bin weights: W_k¹⁰ = c_k A_k³ (spectral) or a_w² = Σ c_k A_k² (filter).
    let bins: Vec<(usize, f64)> = (1..=n / 2)
        .filter_map(|k| {
            let f = k as f64 * df;
            if f < settings.min_frequency_hz - 1e-9 * df
                || f > settings.max_frequency_hz + 1e-9 * df
            {
                return None;
            }
            let c = match settings.method {
                RideMethod::Gb5599 => {
                    0.896f64.powi(10) * 1e6 * frequency_weighting(direction, f) / f
                }
                RideMethod::Filter => {
                    // A sine of peak A has mean square A²/2; the Nyquist bin
                    // of an even window is an alternating sequence with
                    // mean square A².
                    let share = if 2 * k == n { 1.0 } else { 0.5 };
                    share * b_weighting(direction, f).powi(2)
                }
            };
            Some((k, c))
        })
        .collect();

    let mut window_w = Vec::new();
    // Only the band's bins are weighed.
    let wanted = match (bins.first(), bins.last()) {
        (Some(&(first, _)), Some(&(last, _))) => first..last + 1,
        _ => 0..0,
    };
    windowing.for_each(signal_m_s2, wanted, |amplitudes| {
        let mut total = 0.0;
        for &(k, c) in &bins {
            let amplitude = amplitudes[k];
            total += match settings.method {
                RideMethod::Gb5599 => c * amplitude.powi(3),
                RideMethod::Filter => c * amplitude * amplitude,
            };
        }
        let w = match settings.method {
            RideMethod::Gb5599 => total.powf(0.1),
            RideMethod::Filter => 4.42 * total.sqrt().powf(0.3),
        };
        window_w.push(w);
    })?;
    let w = settings.statistic.of(&window_w);
    Ok(SperlingResult { w, window_w })
}
