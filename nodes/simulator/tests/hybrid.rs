//! The hybrid solver: the track's periodic steady state from the frequency
//! domain plus the curve's response stepped in time.

use railopt_simulator::*;

fn with_solver(case: &SimulationCase, solver: SolverKind) -> SimulationCase {
    let mut case = case.clone();
    case.settings.solver = solver;
    case
}

fn history(case: &SimulationCase) -> (RunOutput, History) {
    case.check()
        .expect("valid case")
        .run_with_history()
        .expect("run")
}

fn figures(case: &SimulationCase) -> RunFigures {
    case.check()
        .expect("valid case")
        .run()
        .expect("run")
        .figures
}

#[test]
fn on_straight_track_the_hybrid_is_the_frequency_solver() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let mut case = SimulationCase::default();
        case.settings.model = model;
        case.condition.speed_kmh = 230.0;
        let freq = with_solver(&case, SolverKind::Freq).check().expect("valid");
        let hybrid = with_solver(&case, SolverKind::Hybrid)
            .check()
            .expect("valid");
        let (a, limits_a) = freq.run_with_limits().expect("run");
        let (b, limits_b) = hybrid.run_with_limits().expect("run");
        assert_eq!(a, b, "{model:?}");
        assert_eq!(limits_a, limits_b, "{model:?}");
    }
}

#[test]
fn in_curves_the_hybrid_agrees_with_the_time_solver() {
    // The time solver starts 10 s early from static equilibrium and holds
    // the track's forces linear between 1 ms steps (compensated to fourth
    // order); the hybrid has neither error. What is left between the two
    // is of the size the straight-track check measures: 2e-10 to 1.3e-9 in
    // W, up to 1e-6 in the travels and RMS values, which count the slow
    // motions the 10 s warm-up leaves least settled.
    for (model, speed_kmh, radius_m) in [
        (ModelKind::Rigid, 300.0, 7000.0),
        (ModelKind::Rigid, 190.0, 5500.0),
        (ModelKind::Flexible, 250.0, 8000.0),
    ] {
        let mut case = SimulationCase::default();
        case.settings.model = model;
        case.condition.speed_kmh = speed_kmh;
        case.condition.radius_m = Some(radius_m);
        case.condition.load = Load::Full;
        // Long enough for the car body's roll (ζ ≈ 0.09 at 1 Hz with the
        // anti-roll bar) to settle below the scheme's error.
        case.settings.warmup_s = 40.0;
        let time = figures(&with_solver(&case, SolverKind::Time));
        let hybrid = figures(&with_solver(&case, SolverKind::Hybrid));
        for (name, a, b) in [
            ("w", time.w, hybrid.w),
            ("w_centre", time.w_centre, hybrid.w_centre),
            ("rms_rear", time.rms_rear_m_s2, hybrid.rms_rear_m_s2),
            (
                "secondary travel",
                time.secondary_travel_max_mm,
                hybrid.secondary_travel_max_mm,
            ),
            (
                "primary travel",
                time.primary_travel_max_mm,
                hybrid.primary_travel_max_mm,
            ),
            (
                "unloading",
                time.wheel_unloading_max,
                hybrid.wheel_unloading_max,
            ),
        ] {
            let gap = (a / b - 1.0).abs();
            assert!(
                gap < 5e-6,
                "{model:?} {speed_kmh} km/h R {radius_m}: {name} time {a} hybrid {b} ({gap:e})"
            );
        }
    }
}

#[test]
fn the_hybrids_curve_part_is_the_time_solvers_response_to_the_curve() {
    // Both solvers are linear in their inputs: a curved run minus the
    // straight run on the same track is the response to the curve alone.
    // The time solver's track part cancels in its difference, so the two
    // differences must agree to round-off, sample by sample.
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let mut straight = SimulationCase::default();
        straight.settings.model = model;
        straight.condition.speed_kmh = 280.0;
        let mut curved = straight.clone();
        curved.condition.radius_m = Some(6500.0);
        let (_, time_straight) = history(&with_solver(&straight, SolverKind::Time));
        let (_, time_curved) = history(&with_solver(&curved, SolverKind::Time));
        let (_, freq_straight) = history(&with_solver(&straight, SolverKind::Freq));
        let (_, hybrid_curved) = history(&with_solver(&curved, SolverKind::Hybrid));
        let pairs = [
            (
                &time_curved.front_m_s2,
                &time_straight.front_m_s2,
                &hybrid_curved.front_m_s2,
                &freq_straight.front_m_s2,
            ),
            (
                &time_curved.centre_m_s2,
                &time_straight.centre_m_s2,
                &hybrid_curved.centre_m_s2,
                &freq_straight.centre_m_s2,
            ),
            (
                &time_curved.rear_m_s2,
                &time_straight.rear_m_s2,
                &hybrid_curved.rear_m_s2,
                &freq_straight.rear_m_s2,
            ),
        ];
        for (tc, ts, hc, fs) in pairs {
            assert_eq!(tc.len(), hc.len());
            let mut largest: f64 = 0.0;
            let mut gap: f64 = 0.0;
            for i in 0..tc.len() {
                let by_time = tc[i] - ts[i];
                let by_hybrid = hc[i] - fs[i];
                largest = largest.max(by_time.abs());
                gap = gap.max((by_time - by_hybrid).abs());
            }
            assert!(
                largest > 1e-3,
                "{model:?}: the curve excites nothing: {largest}"
            );
            // Measured: about 2e-14 m/s² against a largest 0.05-0.12 m/s².
            assert!(
                gap < 1e-10 * largest,
                "{model:?}: curve responses differ by {gap:e} (largest {largest:e})"
            );
        }
    }
}

#[test]
fn the_time_solver_approaches_the_hybrid_as_its_warm_up_grows() {
    // What separates the two in a curve is the time solver's start-up
    // transient, which its warm-up lets decay but never removes: the
    // hybrid is the limit of an ever longer warm-up. A lightly damped
    // secondary suspension decays slowest.
    let mut case = SimulationCase::default();
    case.suspension.csz_kns_per_m = 20.0;
    case.suspension.cpz_kns_per_m = 17.5;
    case.condition.speed_kmh = 200.0;
    case.condition.radius_m = Some(6000.0);
    let hybrid = figures(&with_solver(&case, SolverKind::Hybrid));
    let gap = |warmup_s: f64| {
        let mut time = with_solver(&case, SolverKind::Time);
        time.settings.warmup_s = warmup_s;
        let time = figures(&time);
        [
            time.secondary_travel_max_mm / hybrid.secondary_travel_max_mm,
            time.rms_centre_m_s2 / hybrid.rms_centre_m_s2,
        ]
        .map(|ratio| (ratio - 1.0).abs())
    };
    // Measured: travel 3.4e-6, 3.4e-7, 5.7e-10 and centre RMS 9.6e-6,
    // 3.5e-8, 1.5e-8 (the hold's floor) after 5, 10 and 20 s.
    let (short, long) = (gap(5.0), gap(20.0));
    for (short, long) in short.into_iter().zip(long) {
        assert!(long < short / 10.0, "5 s: {short:e}, 20 s: {long:e}");
    }
}
