//! Track realisation, Sperling index and whole runs.

use proptest::prelude::*;
use railopt_simulator::ride::{self, Direction};
use railopt_simulator::track::{self, cross_level_psd, vertical_psd};
use railopt_simulator::*;

/// Simpson's rule with `n` (even) panels.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut sum = f(a) + f(b);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * h);
    }
    sum * h / 3.0
}

#[test]
fn realised_track_variance_matches_the_spectrum_integral() {
    let b = 0.75;
    for (spectrum, max_wavelength_m) in [
        (Spectrum::GermanHigh, 80.0),
        (
            Spectrum::GermanHigh,
            TrackSettings::default().max_wavelength_m,
        ),
        (
            Spectrum::GermanLow,
            TrackSettings::default().max_wavelength_m,
        ),
    ] {
        let settings = TrackSettings {
            spectrum,
            max_wavelength_m,
            section_length_m: 4000.0,
            ..TrackSettings::default()
        };
        let t = track::generate(&settings, b, 0.25).expect("track");
        let n = t.left_m.len() as f64;
        let var =
            |x: &dyn Fn(usize) -> f64| (0..t.left_m.len()).map(|i| x(i).powi(2)).sum::<f64>() / n;
        let profile = var(&|i| 0.5 * (t.left_m[i] + t.right_m[i]));
        let cross = var(&|i| (t.left_m[i] - t.right_m[i]) / (2.0 * b));
        // On a whole period, sampled above Nyquist, the sample variance is
        // Σ S(Ω_k) ΔΩ over the band's harmonics exactly (Parseval).
        let d_omega = std::f64::consts::TAU / settings.section_length_m;
        let first = (settings.section_length_m / max_wavelength_m).round() as usize;
        let last = (settings.section_length_m / settings.min_wavelength_m).round() as usize;
        let omegas = || (first..=last).map(|k| k as f64 * d_omega);
        let sum_profile: f64 = omegas().map(|w| vertical_psd(spectrum, w) * d_omega).sum();
        let sum_cross: f64 = omegas()
            .map(|w| cross_level_psd(spectrum, w, b) * d_omega)
            .sum();
        assert!(
            (profile / sum_profile - 1.0).abs() < 1e-9,
            "{profile} vs {sum_profile}"
        );
        assert!(
            (cross / sum_cross - 1.0).abs() < 1e-9,
            "{cross} vs {sum_cross}"
        );
        // That sum is the band's integral but for its two edge harmonics,
        // which it counts whole where the integral takes half of each.
        let (lo, hi) = (first as f64 * d_omega, last as f64 * d_omega);
        let edges = |psd: &dyn Fn(f64) -> f64| 0.5 * (psd(lo) + psd(hi)) * d_omega;
        let integral_profile = simpson(|w| vertical_psd(spectrum, w), lo, hi, 200_000);
        let integral_cross = simpson(|w| cross_level_psd(spectrum, w, b), lo, hi, 200_000);
        let trapezoid_profile = sum_profile - edges(&|w| vertical_psd(spectrum, w));
        let trapezoid_cross = sum_cross - edges(&|w| cross_level_psd(spectrum, w, b));
        assert!(
            (trapezoid_profile / integral_profile - 1.0).abs() < 1e-3,
            "{trapezoid_profile} vs {integral_profile}"
        );
        assert!(
            (trapezoid_cross / integral_cross - 1.0).abs() < 1e-3,
            "{trapezoid_cross} vs {integral_cross}"
        );
        if spectrum == Spectrum::GermanHigh && max_wavelength_m == 80.0 {
            // Reference: σ_v ≈ 3.4 mm for the 1–80 m band.
            assert!(
                (profile.sqrt() - 3.4e-3).abs() < 0.2e-3,
                "σ = {}",
                profile.sqrt()
            );
        }
    }
}

#[test]
fn direct_summation_matches_the_fft_grid_and_seeds_repeat() {
    let settings = TrackSettings {
        section_length_m: 300.0,
        ..TrackSettings::default()
    };
    let fft = track::generate(&settings, 0.75, 0.25).expect("fft path");
    // 0.3 m does not divide 300 m exactly in binary: the direct sum runs.
    let direct = track::generate(&settings, 0.75, 0.125 * 3.0).expect("direct path");
    // Positions 0, 0.75, 1.5 … are shared (every 3rd / every 2nd sample).
    for m in 0..200 {
        let a = fft.left_m[3 * m];
        let b = direct.left_m[2 * m];
        assert!(
            (a - b).abs() < 1e-12,
            "{a} vs {b} at {}",
            fft.position_m[3 * m]
        );
    }
    let again = track::generate(&settings, 0.75, 0.25).expect("again");
    assert_eq!(fft, again);
    let other = track::generate(
        &TrackSettings {
            seed: 2,
            ..settings
        },
        0.75,
        0.25,
    )
    .expect("seed 2");
    assert_ne!(fft.left_m, other.left_m);
}

fn sine(amplitude: f64, f: f64, rate: f64, seconds: f64) -> Vec<f64> {
    let n = (rate * seconds).round() as usize;
    (0..n)
        .map(|i| amplitude * (std::f64::consts::TAU * f * i as f64 / rate + 0.3).sin())
        .collect()
}

#[test]
fn on_bin_sine_gives_the_closed_form_with_a_rectangular_window() {
    let rate = 200.0;
    let settings = RideSettings {
        window: Window::Rect,
        ..RideSettings::default()
    };
    for (f, dir) in [
        (1.0, Direction::Vertical),
        (4.4, Direction::Vertical),
        (8.0, Direction::Vertical),
        (25.0, Direction::Vertical),
        (3.0, Direction::Lateral),
        (12.0, Direction::Lateral),
    ] {
        let a = 0.35;
        let result = ride::sperling(&sine(a, f, rate, 20.0), rate, &settings, dir).expect("w");
        let weighting = match dir {
            Direction::Vertical if f < 5.9 => 0.325 * f * f,
            Direction::Vertical if f < 20.0 => 400.0 / (f * f),
            Direction::Vertical => 1.0,
            Direction::Lateral if f < 5.4 => 0.8 * f * f,
            Direction::Lateral if f < 26.0 => 650.0 / (f * f),
            Direction::Lateral => 1.0,
        };
        let exact = 0.896 * ((100.0 * a).powi(3) * weighting / f).powf(0.1);
        assert!(
            (result.w / exact - 1.0).abs() < 1e-3,
            "{f} Hz: {} vs {exact}",
            result.w
        );
        assert_eq!(result.window_w.len(), 7);
        // Hann: the neighbouring bins add about 2 %.
        let hann = ride::sperling(&sine(a, f, rate, 20.0), rate, &RideSettings::default(), dir)
            .expect("w");
        let excess = hann.w / exact - 1.0;
        assert!(excess > 0.005 && excess < 0.04, "Hann excess {excess}");
    }
}

#[test]
fn filter_method_matches_the_spectral_method_for_low_frequency_sines() {
    let rate = 200.0;
    let filter = RideSettings {
        method: RideMethod::Filter,
        ..RideSettings::default()
    };
    let rect = RideSettings {
        window: Window::Rect,
        ..RideSettings::default()
    };
    for f in [0.8, 1.6, 3.0, 5.0, 8.0, 10.0] {
        let x = sine(0.2, f, rate, 10.0);
        let wf = ride::sperling(&x, rate, &filter, Direction::Vertical)
            .expect("filter")
            .w;
        let ws = ride::sperling(&x, rate, &rect, Direction::Vertical)
            .expect("spectral")
            .w;
        assert!(
            (wf / ws - 1.0).abs() < 0.02,
            "{f} Hz: filter {wf} spectral {ws}"
        );
    }
}

#[test]
fn short_or_broken_signals_are_errors() {
    let s = RideSettings::default();
    assert!(matches!(
        ride::sperling(&[0.0; 100], 200.0, &s, Direction::Vertical),
        Err(SimError::SignalTooShort {
            samples: 100,
            needed: 1000,
            ..
        })
    ));
    let mut x = vec![0.0; 2000];
    x[7] = f64::NAN;
    assert!(matches!(
        ride::sperling(&x, 200.0, &s, Direction::Vertical),
        Err(SimError::NonFiniteSample { index: 7, .. })
    ));
    assert!(matches!(
        ride::sperling(&x, 50.0, &s, Direction::Vertical),
        Err(SimError::InvalidParameter { .. })
    ));
}

fn run(case: &SimulationCase) -> RunOutput {
    case.check().expect("valid case").run().expect("run")
}

#[test]
fn time_and_frequency_solvers_agree_on_straight_track() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let mut case = SimulationCase::default();
        case.settings.model = model;
        case.condition.speed_kmh = 250.0;
        case.condition.load = Load::Half;
        case.settings.solver = SolverKind::Freq;
        let freq = run(&case);
        case.settings.solver = SolverKind::Time;
        let time = run(&case);
        for (a, b) in [
            (time.figures.w, freq.figures.w),
            (time.figures.w_centre, freq.figures.w_centre),
            (time.figures.rms_front_m_s2, freq.figures.rms_front_m_s2),
            (
                time.figures.secondary_travel_max_mm,
                freq.figures.secondary_travel_max_mm,
            ),
            (
                time.figures.primary_travel_max_mm,
                freq.figures.primary_travel_max_mm,
            ),
            (
                time.figures.wheel_unloading_max,
                freq.figures.wheel_unloading_max,
            ),
        ] {
            assert!((a / b - 1.0).abs() < 0.01, "{model:?}: time {a} freq {b}");
        }
    }
}

#[test]
fn w_scales_as_the_track_quality_to_the_power_three_tenths_on_a_linear_model() {
    // Straight track: every acceleration is linear in the irregularity, so
    // a quality q scales each spectral amplitude by q, Σ a³ B/f by q³ and
    // W = 0.896 (Σ a³ B/f)^0.1 by q^0.3 (Sperling's exponent), in every
    // solver and body model. Powers of two scale every operation exactly;
    // 1.7 only to rounding.
    for (model, solver) in [
        (ModelKind::Rigid, SolverKind::Freq),
        (ModelKind::Flexible, SolverKind::Freq),
        (ModelKind::Rigid, SolverKind::Time),
        (ModelKind::Rigid, SolverKind::Hybrid),
    ] {
        let mut case = SimulationCase::default();
        case.settings.model = model;
        case.settings.solver = solver;
        let base = run(&case);
        for q in [0.5, 2.0, 4.0, 1.7] {
            case.settings.track.quality = q;
            let rougher = run(&case);
            for (a, b) in [
                (rougher.figures.w, base.figures.w),
                (rougher.figures.w_front, base.figures.w_front),
                (rougher.figures.w_centre, base.figures.w_centre),
            ] {
                let expected = b * q.powf(0.3);
                assert!(
                    ((a - expected) / expected).abs() < 1e-12,
                    "{model:?} {solver:?} q {q}: {a} against {expected}"
                );
            }
            // Travels and r.m.s. accelerations scale as q itself.
            let rms = rougher.figures.rms_front_m_s2 / base.figures.rms_front_m_s2;
            assert!(
                (rms / q - 1.0).abs() < 1e-12,
                "{model:?} {solver:?} q {q}: {rms}"
            );
        }
    }
}

#[test]
fn a_track_of_the_quality_as_given_is_the_track_before_the_factor_existed() {
    // The factor multiplies by 1.0 exactly, and a quality of 1 is not
    // written, so journals and jobs keep their bytes.
    let case = SimulationCase::default();
    assert_eq!(case.settings.track.quality, 1.0);
    let json = serde_json::to_string(&case.settings.track).expect("JSON");
    assert!(!json.contains("quality"), "{json}");
    let mut rough = case.settings.track.clone();
    rough.quality = 1.5;
    let json = serde_json::to_string(&rough).expect("JSON");
    assert!(json.contains("\"quality\":1.5"), "{json}");
    let back: TrackSettings = serde_json::from_str(&json).expect("parses");
    assert_eq!(back, rough);
    let b = VehicleParams::default().contact_semi_spacing_m;
    let given = track::Harmonics::new(&case.settings.track, b).expect("track");
    let doubled = track::Harmonics::new(
        &TrackSettings {
            quality: 2.0,
            ..case.settings.track.clone()
        },
        b,
    )
    .expect("track");
    assert_eq!(doubled.left.len(), given.left.len());
    for (d, g) in doubled.left.iter().zip(&given.left) {
        assert_eq!(*d, *g * 2.0);
    }
}

#[test]
fn the_time_solver_converges_on_the_frequency_solver_at_fourth_order() {
    // The first-order hold would lose sinc²(ωh/2) ≈ 1 − (ωh)²/12 of each
    // harmonic (1.3e-5 rigid, 2.3e-5 flexible in W at 1 ms); the run
    // scales the harmonics up by its inverse, which leaves an O(h⁴) error:
    // measured 1.3e-9 (rigid) and 1.9e-9 (flexible) at 1 ms, 16 times less
    // at 0.5 ms. The warm-up is long enough for the least damped mode, the
    // car body's roll (ζ ≈ 0.09 at 1 Hz with the anti-roll bar), to leave
    // less than the scheme's error.
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let mut case = SimulationCase::default();
        case.settings.model = model;
        case.settings.warmup_s = 40.0;
        case.settings.solver = SolverKind::Freq;
        let exact = run(&case).figures.w;
        case.settings.solver = SolverKind::Time;
        let gap = |case: &SimulationCase| (run(case).figures.w / exact - 1.0).abs();
        let coarse = gap(&case);
        case.settings.time_step_s = 0.0005;
        let fine = gap(&case);
        assert!(coarse < 1e-8, "{model:?}: {coarse:e} at 1 ms");
        assert!(
            fine < coarse / 8.0,
            "{model:?}: {coarse:e} at 1 ms, {fine:e} at 0.5 ms"
        );
    }
}

#[test]
fn halving_the_time_step_moves_w_by_less_than_half_a_percent() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Time;
    case.settings.time_step_s = 0.001;
    let coarse = run(&case);
    case.settings.time_step_s = 0.0005;
    let fine = run(&case);
    assert!(
        (coarse.figures.w / fine.figures.w - 1.0).abs() < 0.005,
        "{} vs {}",
        coarse.figures.w,
        fine.figures.w
    );
}

#[test]
fn default_case_lands_in_the_reference_range() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Freq;
    let out = run(&case);
    assert!(
        out.figures.w > 1.5 && out.figures.w < 3.5,
        "W = {}",
        out.figures.w
    );
    assert!(out.figures.w == out.figures.w_front.max(out.figures.w_rear));
    // Over the low-interference spectrum the ride is better.
    case.settings.track.spectrum = Spectrum::GermanLow;
    assert!(run(&case).figures.w < out.figures.w);
}

#[test]
fn history_has_the_record_length_and_gives_the_same_w() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Freq;
    let checked = case.check().expect("valid");
    let (out, history) = checked.run_with_history().expect("run");
    let n = history.time_s.len();
    assert_eq!(n, history.front_m_s2.len());
    // The record is the whole windows within record_s, 7 of 5 s at 50 %.
    let windows = ride::windows_in(&case.settings.ride, case.settings.record_s);
    assert_eq!(windows, 7);
    assert_eq!(out.window_w_front.len(), windows);
    assert!((n as f64 / out.sample_rate_hz - 20.0).abs() < 1.0 / out.sample_rate_hz);
    assert_eq!(out.record_s, n as f64 / out.sample_rate_hz);
    let again = ride::sperling(
        &history.front_m_s2,
        out.sample_rate_hz,
        &case.settings.ride,
        Direction::Vertical,
    )
    .expect("w");
    assert_eq!(again.w, out.figures.w_front);
    assert_eq!(checked.run().expect("run"), out);
}

#[test]
fn curves_run_in_the_time_domain_only() {
    let mut case = SimulationCase::default();
    case.condition.radius_m = Some(7000.0);
    case.settings.solver = SolverKind::Freq;
    assert!(matches!(
        case.check(),
        Err(SimError::SolverNeedsStraightTrack { .. })
    ));
    case.settings.solver = SolverKind::Time;
    let checked = case.check().expect("valid");
    let curve = checked.curve().expect("a curve");
    // h = 11.8 · 300² / 7000 mm, L_t = h · (300/3.6) / 28 m.
    let h_mm = 11.8 * 300.0 * 300.0 / 7000.0;
    assert!((curve.cant_m - h_mm * 1e-3).abs() < 1e-12);
    assert!((curve.transition_m - h_mm * (300.0 / 3.6) / 28.0).abs() < 1e-9);
    case.condition.radius_m = Some(5000.0);
    assert!((case.check().expect("valid").curve().expect("curve").cant_m - 0.175).abs() < 1e-12);
    let out = checked.run().expect("run");
    assert!(out.figures.w.is_finite() && out.figures.w > 1.0);
}

#[test]
fn curve_geometry_starts_after_the_tangent_and_excites_the_body() {
    // The model is linear: curve run − straight run (same seed) is the
    // response to the geometry alone.
    let mut case = SimulationCase::default();
    case.condition.speed_kmh = 300.0;
    let (_, straight) = case
        .check()
        .expect("valid")
        .run_with_history()
        .expect("run");
    case.condition.radius_m = Some(6000.0);
    let (_, curved) = case
        .check()
        .expect("valid")
        .run_with_history()
        .expect("run");
    let v = 300.0 / 3.6;
    let tangent_s = case.settings.curve.tangent_length_m / v;
    let mut before: f64 = 0.0;
    let mut after: f64 = 0.0;
    for i in 0..curved.time_s.len() {
        let d = (curved.front_m_s2[i] - straight.front_m_s2[i]).abs();
        if curved.time_s[i] < tangent_s - 0.05 {
            before = before.max(d);
        } else {
            after = after.max(d);
        }
    }
    assert!(before < 1e-9, "geometry felt on the tangent: {before}");
    assert!(after > 1e-3, "the transition kinks excite nothing: {after}");
}

#[test]
fn the_geometry_is_the_same_all_along_the_tangent_and_the_curve() {
    use railopt_simulator::curve::{CurveGeometry, Segment};
    // The time solver works a steady segment's contribution out once; that
    // is exact only if every quantity is bit-for-bit the same along it.
    let v = 300.0 / 3.6;
    let b = 0.75;
    let values = |g: &CurveGeometry, s: f64| {
        [
            g.outer_rail_m(s),
            g.outer_rail_slope(s),
            g.curvature(s),
            g.unbalanced_acceleration(s, v, b),
        ]
        .map(f64::to_bits)
    };
    let no_cant = CurveSettings {
        max_cant_mm: 0.0,
        ..CurveSettings::default()
    };
    for settings in [CurveSettings::default(), no_cant] {
        let g = CurveGeometry::new(&settings, 7000.0, "curve").expect("valid");
        let end = g.tangent_m + g.transition_m;
        let positions = (0..4000).map(|i| -900.0 + 0.7 * i as f64);
        let (mut tangent, mut curve, mut transition) = (None, None, 0);
        for s in positions.chain([g.tangent_m, end]) {
            match g.segment(s) {
                Segment::Tangent => {
                    assert!(s <= g.tangent_m);
                    assert_eq!(*tangent.get_or_insert(values(&g, s)), values(&g, s));
                }
                Segment::Curve => {
                    assert!(s >= end && s > g.tangent_m);
                    assert_eq!(*curve.get_or_insert(values(&g, s)), values(&g, s));
                }
                Segment::Transition => {
                    assert!(s > g.tangent_m && s < end);
                    transition += 1;
                }
            }
        }
        assert_eq!(tangent, Some([0.0, 0.0, 0.0, 0.0].map(f64::to_bits)));
        let full = curve.expect("the positions reach the curve");
        assert_eq!(f64::from_bits(full[2]), 1.0 / 7000.0);
        assert_eq!(transition > 0, g.transition_m > 0.0, "{}", g.transition_m);
    }
}

#[test]
fn serde_defaults_fill_missing_fields() {
    let case: SimulationCase = serde_json::from_str(
        r#"{"condition": {"speed_kmh": 250.0, "load": "half", "radius_m": null}}"#,
    )
    .expect("parse");
    assert_eq!(case.vehicle, VehicleParams::default());
    assert_eq!(case.settings, SimSettings::default());
    assert_eq!(case.condition.load, Load::Half);
    let empty: SimulationCase = serde_json::from_str("{}").expect("parse");
    assert_eq!(empty, SimulationCase::default());
}

#[test]
fn checked_types_are_send_sync_and_clone() {
    fn assert_traits<T: Send + Sync + Clone>() {}
    assert_traits::<CheckedCase>();
    assert_traits::<RunOutput>();
    assert_traits::<History>();
    assert_traits::<Frf>();
    assert_traits::<SimError>();
    assert_traits::<SimulationCase>();
}

fn field_of(result: Result<CheckedCase, SimError>) -> Option<String> {
    match result {
        Err(SimError::InvalidParameter { field, .. }) => Some(field),
        _ => None,
    }
}

fn bad_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        -1e9..-1e-9,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn bad_values_name_their_field(value in bad_value(), which in 0usize..11) {
        let mut case = SimulationCase::default();
        let field = match which {
            0 => { case.vehicle.car_body_mass_t = value; "vehicle.car_body_mass_t" }
            1 => { case.vehicle.bogie_pitch_inertia_t_m2 = value; "vehicle.bogie_pitch_inertia_t_m2" }
            2 => { case.suspension.kpz_kn_per_m = value; "suspension.kpz_kn_per_m" }
            3 => { case.suspension.ksz_kn_per_m = value; "suspension.ksz_kn_per_m" }
            4 => { case.condition.speed_kmh = value; "condition.speed_kmh" }
            5 => { case.settings.track.min_wavelength_m = value; "settings.track.min_wavelength_m" }
            6 => { case.settings.sample_rate_hz = value; "settings.sample_rate_hz" }
            7 => { case.settings.time_step_s = value; "settings.time_step_s" }
            8 => { case.condition.radius_m = Some(value); "condition.radius_m" }
            9 => { case.settings.track.quality = value; "settings.track.quality" }
            _ => { case.vehicle.wheelbase_m = value; "vehicle.wheelbase_m" }
        };
        prop_assert_eq!(field_of(case.check()), Some(field.to_string()));
    }

    #[test]
    fn negative_or_non_finite_damping_is_rejected(value in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -1e6..-1e-6]) {
        let mut case = SimulationCase::default();
        case.suspension.cpz_kns_per_m = value;
        prop_assert_eq!(field_of(case.check()), Some("suspension.cpz_kns_per_m".to_string()));
        let mut case = SimulationCase::default();
        case.suspension.csz_kns_per_m = value;
        prop_assert_eq!(field_of(case.check()), Some("suspension.csz_kns_per_m".to_string()));
    }

    #[test]
    fn frf_rejects_bad_speed(value in bad_value()) {
        let r = frf(&VehicleParams::default(), &Suspension::default(), Load::No, ModelKind::Rigid, value, &[1.0]);
        let field = match r {
            Err(SimError::InvalidParameter { field, .. }) => field,
            _ => String::new(),
        };
        prop_assert_eq!(field, "speed_kmh");
    }
}

#[test]
fn a_runs_result_does_not_depend_on_what_ran_before_on_its_thread() {
    // Sampled speeds give nearly every run its own record length, so a
    // worker's thread meets many FFT lengths in an order set by the pool;
    // each run must come out bit for bit as on a fresh thread, with
    // every solver (the frequency solver on straight track). Its buffers
    // come back to the thread after each run and hold the last run's
    // numbers when the next takes them.
    for solver in [SolverKind::Hybrid, SolverKind::Time, SolverKind::Freq] {
        let case = |speed_kmh: f64| {
            let mut case = SimulationCase::default();
            case.settings.solver = solver;
            case.settings.track.section_length_m = 1000.0;
            case.settings.warmup_s = 1.0;
            case.settings.record_s = 10.0;
            case.settings.ride.window_s = 2.0;
            case.condition.speed_kmh = speed_kmh;
            case.condition.radius_m = (solver != SolverKind::Freq).then_some(7000.0);
            case
        };
        let speeds: Vec<f64> = (0..40)
            .map(|i| 180.0 + (f64::from(i) * 37.77) % 120.0)
            .collect();
        let fresh: Vec<RunFigures> = speeds
            .iter()
            .map(|&speed| {
                let case = case(speed);
                std::thread::spawn(move || run(&case).figures)
                    .join()
                    .expect("the run's thread")
            })
            .collect();
        // The same runs on one thread, in reverse order.
        let mut one_thread: Vec<RunFigures> = speeds
            .iter()
            .rev()
            .map(|&s| run(&case(s)).figures)
            .collect();
        one_thread.reverse();
        assert_eq!(fresh, one_thread, "{solver:?}");
    }
}

#[test]
fn a_run_is_the_same_bit_for_bit_on_a_host_without_the_wide_vector_unit() {
    // The harmonic solve, the outputs, the stepping and the reductions run
    // compiled for the widest vector unit found at run time; a host
    // without it runs the portable code. A study mixing such hosts must
    // get the same numbers from both.
    let bits = |output: &RunOutput| serde_json::to_string(output).expect("serialise");
    for solver in [SolverKind::Freq, SolverKind::Hybrid, SolverKind::Time] {
        for model in [ModelKind::Rigid, ModelKind::Flexible] {
            let mut case = SimulationCase::default();
            case.settings.solver = solver;
            case.settings.model = model;
            case.settings.track.seed = 11;
            case.condition.speed_kmh = 270.0;
            case.condition.radius_m = (solver != SolverKind::Freq).then_some(6500.0);
            let widest = run(&case);
            let portable = with_portable_code(|| run(&case));
            assert_eq!(bits(&widest), bits(&portable), "{solver:?}, {model:?}");
            // Every figure, the limits among them, is a real number.
            assert!(widest.figures.w > 0.5 && widest.figures.primary_travel_max_mm > 0.0);
        }
    }
}

#[test]
fn a_realisation_is_the_same_whatever_the_thread_drew_before() {
    // A thread keeps the amplitudes of the bands it drew; what it drew
    // before must not leak into another band, rail spacing or spectrum.
    let draws = [
        (TrackSettings::default(), 0.75),
        (
            TrackSettings {
                min_wavelength_m: 2.0,
                seed: 7,
                ..TrackSettings::default()
            },
            0.75,
        ),
        (TrackSettings::default(), 0.7175),
        (
            TrackSettings {
                spectrum: Spectrum::GermanLow,
                ..TrackSettings::default()
            },
            0.75,
        ),
        (
            TrackSettings {
                section_length_m: 1500.0,
                ..TrackSettings::default()
            },
            0.75,
        ),
        (TrackSettings::default(), 0.75),
    ];
    let in_turn: Vec<_> = draws
        .iter()
        .map(|(settings, b)| track::Harmonics::new(settings, *b).expect("valid"))
        .collect();
    for ((settings, b), drawn) in draws.iter().zip(&in_turn) {
        let fresh = std::thread::scope(|s| {
            s.spawn(|| track::Harmonics::new(settings, *b).expect("valid"))
                .join()
                .expect("thread")
        });
        assert_eq!(drawn, &fresh, "{settings:?}, b = {b}");
    }
    assert_ne!(in_turn[0], in_turn[2], "another rail spacing");
    assert_eq!(in_turn[0], in_turn[5]);
}

#[test]
fn a_record_of_absurdly_many_windows_is_refused_not_overflowed() {
    // Found by the decoders' fuzz test: the window count and the record's
    // length in samples overflowed before the check that refuses them.
    for (record_s, window_s) in [(1e300, 5.0), (1e30, 1e-12), (f64::MAX, 0.01)] {
        let mut case = SimulationCase::default();
        case.settings.record_s = record_s;
        case.settings.ride.window_s = window_s;
        assert!(
            case.check().is_err(),
            "record {record_s} s of {window_s} s windows"
        );
        assert!(railopt_simulator::ride::windows_in(&case.settings.ride, record_s) > 0);
    }
}
