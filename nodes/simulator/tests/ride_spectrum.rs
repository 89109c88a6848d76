//! The ride index's amplitude spectrum: closed forms for on-bin sines, and
//! the Sperling index recomputed from it.

use railopt_simulator::ride::{self, AmplitudeSpectrum, Direction};
use railopt_simulator::{RideMethod, RideSettings, Window};

const RATE: f64 = 200.0;

fn sine(amplitude: f64, f: f64, seconds: f64) -> Vec<f64> {
    let n = (RATE * seconds).round() as usize;
    (0..n)
        .map(|i| amplitude * (std::f64::consts::TAU * f * i as f64 / RATE + 0.3).sin())
        .collect()
}

/// A deterministic broadband signal (a linear congruential generator), so
/// that every bin of the band carries something.
fn noise(samples: usize) -> Vec<f64> {
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    (0..samples)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn spectrum(signal: &[f64], settings: &RideSettings) -> AmplitudeSpectrum {
    ride::amplitude_spectrum(signal, RATE, settings).expect("spectrum of a valid signal")
}

fn bin_of(spectrum: &AmplitudeSpectrum, f: f64) -> usize {
    spectrum
        .frequency_hz
        .iter()
        .position(|&x| (x - f).abs() < 1e-9)
        .expect("the frequency is on a bin")
}

/// W from an averaged spectrum, by the formulas of the module doc written
/// out independently of `sperling`.
fn w_from_spectrum(s: &AmplitudeSpectrum, settings: &RideSettings, direction: Direction) -> f64 {
    let nyquist = RATE / 2.0;
    let in_band = s
        .frequency_hz
        .iter()
        .zip(&s.amplitude)
        .filter(|(f, _)| **f >= settings.min_frequency_hz && **f <= settings.max_frequency_hz);
    match settings.method {
        RideMethod::Gb5599 => in_band
            .map(|(&f, &a)| ride::harmonic_w(direction, a, f).powi(10))
            .sum::<f64>()
            .powf(0.1),
        RideMethod::Filter => {
            let mean_square: f64 = in_band
                .map(|(&f, &a)| {
                    let share = if (f - nyquist).abs() < 1e-9 { 1.0 } else { 0.5 };
                    share * (ride::b_weighting(direction, f) * a).powi(2)
                })
                .sum();
            4.42 * mean_square.sqrt().powf(0.3)
        }
    }
}

fn settings(method: RideMethod, window: Window) -> RideSettings {
    RideSettings {
        method,
        window,
        ..RideSettings::default()
    }
}

#[test]
fn on_bin_sine_shows_its_amplitude_at_its_bin() {
    let a = 0.35;
    for f in [1.0, 4.4, 12.6, 25.0] {
        let x = sine(a, f, 20.0);
        let rect = spectrum(&x, &settings(RideMethod::Gb5599, Window::Rect));
        let hann = spectrum(&x, &settings(RideMethod::Gb5599, Window::Hann));
        // 5 s windows at 200 Hz: 1000 samples, 0.2 Hz bins up to Nyquist;
        // half overlap gives 7 windows in 20 s.
        for s in [&rect, &hann] {
            assert_eq!(s.frequency_hz.len(), 500);
            assert!((s.frequency_hz[0] - 0.2).abs() < 1e-12);
            assert!((s.frequency_hz[499] - 100.0).abs() < 1e-12);
            assert_eq!(s.windows, 7);
        }
        let k = bin_of(&rect, f);
        assert!((rect.amplitude[k] / a - 1.0).abs() < 1e-9, "rect {f} Hz");
        assert!((hann.amplitude[k] / a - 1.0).abs() < 1e-9, "Hann {f} Hz");
        // Hann spreads an on-bin sine over its two neighbours at half height.
        for neighbour in [k - 1, k + 1] {
            assert!((hann.amplitude[neighbour] / (a / 2.0) - 1.0).abs() < 1e-9);
            assert!(rect.amplitude[neighbour] < 1e-9 * a);
        }
        let elsewhere = |s: &AmplitudeSpectrum| {
            s.amplitude
                .iter()
                .enumerate()
                .filter(|(j, _)| j.abs_diff(k) > 1)
                .map(|(_, v)| *v)
                .fold(0.0, f64::max)
        };
        assert!(elsewhere(&rect) < 1e-9 * a);
        assert!(elsewhere(&hann) < 1e-9 * a);
    }
}

#[test]
fn the_nyquist_bin_holds_the_full_amplitude() {
    let a = 0.2;
    let x: Vec<f64> = (0..2000).map(|i| if i % 2 == 0 { a } else { -a }).collect();
    let s = spectrum(&x, &settings(RideMethod::Gb5599, Window::Rect));
    let last = s.amplitude.len() - 1;
    assert!((s.frequency_hz[last] - RATE / 2.0).abs() < 1e-12);
    assert!((s.amplitude[last] / a - 1.0).abs() < 1e-12);
}

#[test]
fn each_window_has_its_mean_removed() {
    let x = sine(0.3, 2.0, 20.0);
    // Hann-weighted, a constant c would show in bin 1 at height c; removing
    // each window's mean takes it out.
    let shifted: Vec<f64> = x.iter().map(|v| v + 5.0).collect();
    let hann = settings(RideMethod::Gb5599, Window::Hann);
    let plain = spectrum(&x, &hann);
    let offset = spectrum(&shifted, &hann);
    for (p, o) in plain.amplitude.iter().zip(&offset.amplitude) {
        assert!((p - o).abs() < 1e-9, "{p} vs {o}");
    }
}

#[test]
fn the_filter_method_always_uses_rectangular_windows() {
    let x = noise(3000);
    let rect = spectrum(&x, &settings(RideMethod::Filter, Window::Rect));
    let hann = spectrum(&x, &settings(RideMethod::Filter, Window::Hann));
    assert_eq!(rect, hann);
    let spectral_hann = spectrum(&x, &settings(RideMethod::Gb5599, Window::Hann));
    assert_ne!(rect, spectral_hann);
}

#[test]
fn the_overlap_sets_the_hop() {
    // 20 s, 5 s windows: hop 2.5 s gives 7 windows, 1.25 s gives 13, 5 s gives 4.
    let x = sine(0.1, 3.0, 20.0);
    for (overlap, windows) in [(0.5, 7), (0.75, 13), (0.0, 4)] {
        let s = spectrum(
            &x,
            &RideSettings {
                overlap,
                ..RideSettings::default()
            },
        );
        assert_eq!(s.windows, windows, "overlap {overlap}");
    }
}

#[test]
fn sperling_w_recomputed_from_the_spectrum_is_sperlings_w() {
    for method in [RideMethod::Gb5599, RideMethod::Filter] {
        for window in [Window::Hann, Window::Rect] {
            let s = settings(method, window);
            for direction in [Direction::Vertical, Direction::Lateral] {
                // A stationary on-bin sine: every window has the same
                // spectrum, so the average is each window's spectrum.
                for f in [1.0, 4.4, 8.0, 25.0] {
                    let x = sine(0.35, f, 20.0);
                    let expected = ride::sperling(&x, RATE, &s, direction).expect("w").w;
                    let from_spectrum = w_from_spectrum(&spectrum(&x, &s), &s, direction);
                    assert!(
                        (from_spectrum / expected - 1.0).abs() < 1e-9,
                        "{method:?} {window:?} {direction:?} {f} Hz: {from_spectrum} vs {expected}"
                    );
                }
                // A broadband signal of exactly one window: the average is
                // that window.
                let x = noise(1000);
                let expected = ride::sperling(&x, RATE, &s, direction).expect("w");
                assert_eq!(expected.window_w.len(), 1);
                let from_spectrum = w_from_spectrum(&spectrum(&x, &s), &s, direction);
                assert!(
                    (from_spectrum / expected.w - 1.0).abs() < 1e-12,
                    "{method:?} {window:?} {direction:?} noise: {from_spectrum} vs {}",
                    expected.w
                );
            }
        }
    }
}

#[test]
fn the_spectrum_rejects_what_sperling_rejects() {
    let s = RideSettings::default();
    let mut broken = vec![0.0; 2000];
    broken[3] = f64::INFINITY;
    for signal in [vec![0.0; 100], broken] {
        let spectrum = ride::amplitude_spectrum(&signal, RATE, &s).map(|_| ());
        let index = ride::sperling(&signal, RATE, &s, Direction::Vertical).map(|_| ());
        assert_eq!(
            spectrum.map_err(|e| e.to_string()),
            index.map_err(|e| e.to_string())
        );
        assert!(ride::amplitude_spectrum(&signal, RATE, &s).is_err());
    }
}
