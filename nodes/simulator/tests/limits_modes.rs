//! The fixed-duration record and its ride statistic, the limits beside W
//! (spring travels, wheel unloading) against closed forms, and the modes.

use num_complex::Complex64;
use railopt_simulator::curve::GRAVITY;
use railopt_simulator::modes::{Motion, vehicle_modes};
use railopt_simulator::ride;
use railopt_simulator::vehicle::{CheckedVehicle, Model};
use railopt_simulator::*;

fn run(case: &SimulationCase) -> RunOutput {
    case.check().expect("valid case").run().expect("run")
}

#[test]
fn every_speed_records_the_same_windows() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Freq;
    let expected = ride::windows_in(&case.settings.ride, case.settings.record_s);
    assert!(expected > 1);
    for speed in [160.0, 180.0, 200.0, 250.0, 300.0, 350.0] {
        case.condition.speed_kmh = speed;
        let out = run(&case);
        assert_eq!(out.window_w_front.len(), expected, "{speed} km/h");
        assert_eq!(out.window_w_rear.len(), expected, "{speed} km/h");
        assert!((out.record_s - case.settings.record_s).abs() <= case.settings.ride.window_s);
    }
    // A section that the speed runs through faster than the record is refused.
    case.condition.speed_kmh = 400.0;
    assert!(matches!(
        case.check(),
        Err(SimError::InvalidParameter { field, .. }) if field == "settings.track.section_length_m"
    ));
}

#[test]
fn the_statistic_is_taken_over_the_window_values() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Freq;
    let mut w = Vec::new();
    for statistic in [RideStatistic::Max, RideStatistic::P95, RideStatistic::Mean] {
        case.settings.ride.statistic = statistic;
        let out = run(&case);
        assert_eq!(out.figures.w_front, statistic.of(&out.window_w_front));
        assert_eq!(out.figures.w, out.figures.w_front.max(out.figures.w_rear));
        assert!(out.figures.w_window_min <= out.figures.w);
        assert!(out.figures.w <= out.figures.w_window_max);
        w.push(out.figures.w);
    }
    // max ≥ p95 ≥ mean, and the windows are not all equal.
    assert!(w[0] >= w[1] && w[1] > w[2], "{w:?}");
}

#[test]
fn p95_interpolates_between_order_statistics() {
    let values = [3.0, 1.0, 2.0, 5.0, 4.0];
    // Rank 0.95 · 4 = 3.8 from 0: 4 + 0.8 (5 − 4).
    assert!((RideStatistic::P95.of(&values) - 4.8).abs() < 1e-12);
    assert_eq!(RideStatistic::Max.of(&values), 5.0);
    assert_eq!(RideStatistic::Mean.of(&values), 3.0);
    assert_eq!(RideStatistic::P95.of(&[2.5]), 2.5);
}

/// Half the car in pure bounce: the car-body half M/2 on two air springs,
/// one bogie frame on four axle boxes, the rail moving all of them with
/// `z`. Returns (body, bogie) amplitudes per unit rail displacement.
fn quarter_car(v: &CheckedVehicle, omega: f64) -> (Complex64, Complex64) {
    let i = Complex64::new(0.0, 1.0);
    let secondary = 2.0 * (v.ks + i * omega * v.cs);
    let primary = 4.0 * (v.kp + i * omega * v.cp);
    let a11 = -omega * omega * v.body_mass_kg / 2.0 + secondary;
    let a22 = -omega * omega * v.bogie_mass_kg + secondary + primary;
    let a12 = -secondary;
    let det = a11 * a22 - a12 * a12;
    // [a11 a12; a12 a22] [zb; zt] = [0; primary].
    let zb = -a12 * primary / det;
    let zt = a11 * primary / det;
    (zb, zt)
}

#[test]
fn travels_and_wheel_loads_follow_the_quarter_car_when_every_wheelset_moves_together() {
    // The wheelsets sit 0, 2.5, 17.5 and 20 m behind the first: a track
    // wavelength of 2.5 m moves all of them in phase, so the car bounces
    // without pitch and each half is a quarter car.
    let vehicle = VehicleParams::default();
    let suspension = Suspension::default();
    for load in [Load::No, Load::Full] {
        let checked = CheckedVehicle::new(&vehicle, &suspension, load).expect("valid");
        for f in [0.5, 0.8, 1.5, 3.0, 6.0, 9.0, 15.0] {
            let speed_kmh = 2.5 * f * 3.6;
            let inputs = FrfInputs {
                vehicle: &vehicle,
                suspension: &suspension,
                load,
                model: ModelKind::Rigid,
                speed_kmh,
            };
            let frf = limit_frf(&inputs, &[f]).expect("frf");
            let omega = std::f64::consts::TAU * f;
            let (zb, zt) = quarter_car(&checked, omega);
            let secondary = (zb - zt).norm();
            let primary = (zt - 1.0).norm();
            let i = Complex64::new(0.0, 1.0);
            let wheel = (-(checked.kp + i * omega * checked.cp) * (zt - 1.0)
                - omega * omega * checked.wheelset_mass_kg / 2.0)
                .norm();
            let close = |got: f64, want: f64| (got / want - 1.0).abs() < 1e-9;
            for travel in &frf.air_spring {
                assert!(
                    close(travel[0], secondary),
                    "{f} Hz: {} vs {secondary}",
                    travel[0]
                );
            }
            for travel in &frf.axle_box {
                assert!(
                    close(travel[0], primary),
                    "{f} Hz: {} vs {primary}",
                    travel[0]
                );
            }
            for load in &frf.wheel_load {
                assert!(close(load[0], wheel), "{f} Hz: {} vs {wheel}", load[0]);
            }
        }
    }
}

/// The car body's steady roll against the track in a curve, φ_c − θ, from
/// the closed form of body and bogie roll (both bogies alike): with S the
/// secondary and P the primary roll stiffness, G = m g (h_cg − h_s),
/// `(S − G) φ_c − S φ_t = −m (v²/R)(h_cg − h_s)` and
/// `−S φ_c + (S + P) φ_t = P θ − m a_u (h_s − r₀)`.
fn body_lean(v: &CheckedVehicle, radius: f64, speed: f64, cant_m: f64) -> f64 {
    let theta = cant_m / (2.0 * v.b);
    let centrifugal = speed * speed / radius;
    let unbalanced = centrifugal - GRAVITY * theta;
    let s = v.secondary_roll_stiffness();
    let p = v.primary_roll_stiffness();
    let g = v.gravity_roll_stiffness();
    let m = v.body_mass_kg;
    let f = [
        -m * centrifugal * (v.cg_height - v.secondary_height),
        p * theta - m * unbalanced * (v.secondary_height - v.wheel_radius),
    ];
    let det = (s - g) * (s + p) - s * s;
    let body = ((s + p) * f[0] + s * f[1]) / det;
    body - theta
}

#[test]
fn a_steady_curve_transfers_the_static_load_of_the_unbalanced_acceleration() {
    // Same track with and without the curve: the model is linear, so the
    // difference of the wheel loads is the curve's alone. Deep in the
    // circular part it must be the quasi-static overturning moment of every
    // mass's lateral force about the rail, shared by the four wheelsets.
    let mut straight = SimulationCase::default();
    straight.condition.speed_kmh = 200.0;
    straight.condition.load = Load::Half;
    straight.settings.track.section_length_m = 4000.0;
    straight.settings.record_s = 60.0;
    let mut curved = straight.clone();
    let radius = 7000.0;
    curved.condition.radius_m = Some(radius);
    let checked = curved.check().expect("valid");
    let curve = checked.curve().expect("a curve").clone();
    let (_, on_curve) = checked.run_with_limits().expect("curve run");
    let (_, on_straight) = straight
        .check()
        .expect("valid")
        .run_with_limits()
        .expect("straight run");

    let p = &curved.vehicle;
    let v = 200.0 / 3.6;
    let b = p.contact_semi_spacing_m;
    let a_u = v * v / radius - GRAVITY * curve.cant_m / (2.0 * b);
    let body =
        p.car_body_mass_t * 1e3 + 0.5 * f64::from(p.passenger_capacity) * p.mass_per_passenger_kg;
    let bogie = p.bogie_mass_t * 1e3;
    let wheelset = p.wheelset_mass_t * 1e3;
    let r0 = p.wheel_diameter_m / 2.0;
    // Σ m h of the lateral forces, over 4 wheelsets and a lever of 2b, and
    // the car body's weight leaning with its roll φ_r against the track.
    let moment = body * p.car_body_cg_height_m + (2.0 * bogie + 4.0 * wheelset) * r0;
    let lean = body_lean(checked.vehicle(), radius, v, curve.cant_m);
    let gravity_moment = checked.vehicle().gravity_roll_stiffness() * lean;
    let outer_gain = (a_u * moment - gravity_moment) / (4.0 * 2.0 * b);
    let static_load = GRAVITY * (body + 2.0 * bogie + 4.0 * wheelset) / 8.0;
    let expected = outer_gain / static_load;
    assert!(expected.abs() > 0.05, "a clear load transfer: {expected}");

    let last = on_curve.wheel_unloading[0].len() - 1;
    for wheel in 0..8_usize {
        // Unloading is −ΔQ/Q₀; the outer (left) wheels gain.
        let outer = if wheel.is_multiple_of(2) { 1.0 } else { -1.0 };
        let unloading =
            on_curve.wheel_unloading[wheel][last] - on_straight.wheel_unloading[wheel][last];
        assert!(
            (unloading + outer * expected).abs() < 1e-6 * expected.abs(),
            "wheel {wheel}: {unloading} vs {}",
            -outer * expected
        );
    }
}

#[test]
fn limits_are_positive_and_grow_with_the_track_irregularity() {
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Freq;
    let high = run(&case).figures;
    case.settings.track.spectrum = Spectrum::GermanLow;
    let low = run(&case).figures;
    for (name, h, l) in [
        (
            "secondary",
            high.secondary_travel_max_mm,
            low.secondary_travel_max_mm,
        ),
        (
            "primary",
            high.primary_travel_max_mm,
            low.primary_travel_max_mm,
        ),
        (
            "unloading",
            high.wheel_unloading_max,
            low.wheel_unloading_max,
        ),
    ] {
        assert!(l > 0.0 && h > l, "{name}: high {h}, low {l}");
    }
}

fn mode(modes: &[railopt_simulator::modes::Mode], motion: Motion) -> (f64, f64) {
    let m = modes
        .iter()
        .find(|m| m.motion == motion)
        .unwrap_or_else(|| panic!("{motion:?} missing"));
    (m.natural_frequency_hz, m.damping_ratio)
}

/// The default car with `suspension` at `load`, checked, and its modes.
fn default_car_modes(
    suspension: &Suspension,
    load: Load,
) -> (CheckedVehicle, Vec<railopt_simulator::modes::Mode>) {
    let vehicle = VehicleParams::default();
    let checked = CheckedVehicle::new(&vehicle, suspension, load).expect("valid");
    let modes = vehicle_modes(&vehicle, suspension, load, ModelKind::Rigid).expect("modes");
    (checked, modes)
}

/// Bogie pitch is its own single DOF, `k = 4 k_p l_t²`, `c = 4 c_p l_t²`:
/// (natural frequency in Hz, damping ratio).
fn bogie_pitch_closed_form(checked: &CheckedVehicle) -> (f64, f64) {
    let k = 4.0 * checked.kp * checked.l_t.powi(2);
    let c = 4.0 * checked.cp * checked.l_t.powi(2);
    let j = checked.bogie_pitch_inertia;
    (
        (k / j).sqrt() / std::f64::consts::TAU,
        c / (2.0 * (k * j).sqrt()),
    )
}

#[test]
fn bogie_pitch_and_body_bounce_match_their_closed_forms() {
    let vehicle = VehicleParams::default();
    let suspension = Suspension::default();
    let checked = CheckedVehicle::new(&vehicle, &suspension, Load::No).expect("valid");
    let modes = vehicle_modes(&vehicle, &suspension, Load::No, ModelKind::Rigid).expect("modes");
    let (f_expected, zeta_expected) = bogie_pitch_closed_form(&checked);
    let (f, zeta) = mode(&modes, Motion::BogiePitch);
    assert!((f / f_expected - 1.0).abs() < 1e-9);
    assert!((zeta / zeta_expected - 1.0).abs() < 1e-9);
    // Body bounce is a root of the quarter car's characteristic equation.
    let bounce = modes
        .iter()
        .find(|m| m.motion == Motion::BodyBounce)
        .expect("body bounce");
    let (f_d, zeta) = (
        bounce.damped_frequency_hz.expect("underdamped"),
        bounce.damping_ratio,
    );
    let damped = std::f64::consts::TAU * f_d;
    let lambda = Complex64::new(-zeta * damped / (1.0 - zeta * zeta).sqrt(), damped);
    let f = bounce.natural_frequency_hz;
    let secondary = 2.0 * (checked.ks + lambda * checked.cs);
    let primary = 4.0 * (checked.kp + lambda * checked.cp);
    let a11 = lambda * lambda * checked.body_mass_kg / 2.0 + secondary;
    let a22 = lambda * lambda * checked.bogie_mass_kg + secondary + primary;
    let det = a11 * a22 - secondary * secondary;
    let scale = a11.norm() * a22.norm() + secondary.norm_sqr();
    assert!(det.norm() < 1e-9 * scale, "{}", det.norm() / scale);
    assert!(
        f > 0.3 && f < 1.5 && zeta > 0.0 && zeta < 1.0,
        "{f} Hz, {zeta}"
    );
}

#[test]
fn without_damping_the_modes_are_the_undamped_natural_frequencies() {
    let suspension = Suspension {
        cpz_kns_per_m: 0.0,
        csz_kns_per_m: 0.0,
        ..Suspension::default()
    };
    let (checked, modes) = default_car_modes(&suspension, Load::Half);
    let natural = Model::new(&checked, ModelKind::Rigid).natural_frequencies_hz();
    assert_eq!(modes.len(), 7);
    for m in &modes {
        assert!(m.damping_ratio.abs() < 1e-9, "{m:?}");
        let damped = m.damped_frequency_hz.expect("undamped modes oscillate");
        assert!(
            (damped / m.natural_frequency_hz - 1.0).abs() < 1e-9,
            "{m:?}"
        );
        let nearest = natural
            .iter()
            .map(|f| (f / m.natural_frequency_hz - 1.0).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-9, "{m:?} not in {natural:?}");
    }
}

#[test]
fn levelled_air_springs_keep_the_body_bounce_frequency() {
    let suspension = Suspension::default();
    let bounce = |air_spring, load| {
        let vehicle = VehicleParams {
            air_spring,
            ..VehicleParams::default()
        };
        let modes = vehicle_modes(&vehicle, &suspension, load, ModelKind::Rigid).expect("modes");
        mode(&modes, Motion::BodyBounce).0
    };
    let vehicle = VehicleParams::default();
    let empty = vehicle.car_body_mass_t * 1e3;
    let full = empty + f64::from(vehicle.passenger_capacity) * vehicle.mass_per_passenger_kg;
    let stiff = AirSpring::ConstantStiffness;
    let levelled = AirSpring::ConstantFrequency;
    assert_eq!(bounce(stiff, Load::No), bounce(levelled, Load::No));
    // Nearly a single spring–mass: f ∝ √(k/m) within the bogies' share.
    let ratio = bounce(stiff, Load::Full) / bounce(stiff, Load::No);
    assert!(
        (ratio / (empty / full).sqrt() - 1.0).abs() < 0.01,
        "{ratio}"
    );
    // Levelled: only the axle boxes in series (not scaled) and the dampers
    // (the same c over a larger √(k m)) move it, by a few percent, against
    // the ≈ 9 % drop of constant stiffness.
    let levelled_ratio = bounce(levelled, Load::Full) / bounce(levelled, Load::No);
    assert!(
        (levelled_ratio - 1.0).abs() < 0.3 * (1.0 - ratio),
        "{levelled_ratio} vs {ratio}"
    );
}

#[test]
fn every_output_over_all_harmonics_at_once_is_the_same_as_harmonic_by_harmonic() {
    // The frequency solver forms each output over all harmonics at once;
    // the sweeps and the time solver's rail parts take one harmonic at a
    // time. Both must give the same bits, the rail band's cut included.
    use railopt_simulator::limits::{SparseOutput, SplitAmplitudes};
    use railopt_simulator::vehicle::RAIL_INPUTS;
    let mut case = SimulationCase::default();
    case.condition.speed_kmh = 330.0;
    let checked = case.check().expect("valid case");
    let dofs = checked.model().dofs();
    let count = 700;
    // Up to 60 Hz: the wheel loads' rail part stops at 20 Hz.
    let omegas: Vec<f64> = (0..count)
        .map(|i| std::f64::consts::TAU * 60.0 * (i + 1) as f64 / count as f64)
        .collect();
    let value = |row: usize, i: usize| {
        let phase = 0.37 * (row * count + i) as f64;
        Complex64::new(phase.sin() * 1e-3, (1.3 * phase).cos() * 1e-3)
    };
    let split = |rows: usize| {
        let mut amplitudes = SplitAmplitudes::in_buffers(rows, count, Vec::new(), Vec::new());
        for row in 0..rows {
            for i in 0..count {
                amplitudes.set(row, i, value(row, i));
            }
        }
        amplitudes
    };
    let (q, rails) = (split(dofs), split(RAIL_INPUTS));
    let mut out = SplitAmplitudes::in_buffers(2, count, Vec::new(), Vec::new());
    let mut outputs = 0;
    for output in checked.limit_outputs().all() {
        let sparse = SparseOutput::new(output);
        sparse.harmonics(&omegas, &q, &rails, &mut out);
        for (i, &omega) in omegas.iter().enumerate() {
            let q_i: Vec<Complex64> = (0..dofs).map(|d| q.get(d, i)).collect();
            let rails_i: Vec<Complex64> = (0..RAIL_INPUTS).map(|r| rails.get(r, i)).collect();
            let one = sparse.harmonic(omega, &q_i, &rails_i);
            let all = out.get(0, i);
            // Equal as numbers (a sum of zeros may differ in its sign).
            assert!(
                one == all,
                "output {outputs}, harmonic {i}: {one} against {all}"
            );
        }
        outputs += 1;
    }
    assert_eq!(outputs, 20);
}
