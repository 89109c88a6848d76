//! The modelling choices that decide a study's answer, each against a
//! closed form or an independent computation: the track band's long end,
//! the anti-roll bar and the roll terms of curving, and the modes table.

use nalgebra::{DMatrix, Matrix2};
use num_complex::Complex64;
use railopt_simulator::curve::GRAVITY;
use railopt_simulator::modes::{Mode, Motion, vehicle_modes};
use railopt_simulator::run::frf;
use railopt_simulator::track::{Harmonics, vertical_psd};
use railopt_simulator::vehicle::CheckedVehicle;
use railopt_simulator::{
    DEFAULT_MAX_WAVELENGTH_M, Load, ModelKind, SimError, SimulationCase, SolverKind, Suspension,
    TrackSettings, VehicleParams,
};

#[test]
fn the_default_band_reaches_the_ride_band_at_the_top_speed() {
    // 0.5 Hz at 350 km/h is a wavelength of 194.4 m.
    let needed = 350.0 / 3.6 / 0.5;
    assert!(DEFAULT_MAX_WAVELENGTH_M >= needed);
    assert_eq!(
        TrackSettings::default().max_wavelength_m,
        DEFAULT_MAX_WAVELENGTH_M
    );
}

#[test]
fn the_long_wavelengths_carry_the_german_spectrum_amplitude() {
    let settings = TrackSettings::default();
    let b = VehicleParams::default().contact_semi_spacing_m;
    let harmonics = Harmonics::new(&settings, b).expect("track");
    let length = settings.section_length_m;
    let d_omega = std::f64::consts::TAU / length;
    let mut checked = 0;
    for (i, (left, right)) in harmonics.left.iter().zip(&harmonics.right).enumerate() {
        let k = harmonics.first_k + i;
        let wavelength = length / k as f64;
        if !(100.0..=200.0).contains(&wavelength) {
            continue;
        }
        // The profile is the rails' mean; the cross-level cancels in it.
        let profile = (left + right) / 2.0;
        let omega = k as f64 * d_omega;
        let expected = (2.0 * vertical_psd(settings.spectrum, omega) * d_omega).sqrt();
        assert!(
            (profile.norm() / expected - 1.0).abs() < 1e-12,
            "λ = {wavelength} m: {} against {expected}",
            profile.norm()
        );
        checked += 1;
    }
    // k = 10 … 20 on a 2000 m section.
    assert_eq!(checked, 11);
}

#[test]
fn a_longer_band_adds_wavelengths_to_the_same_track() {
    let b = VehicleParams::default().contact_semi_spacing_m;
    let long = Harmonics::new(&TrackSettings::default(), b).expect("track");
    let short_settings = TrackSettings {
        max_wavelength_m: 80.0,
        ..TrackSettings::default()
    };
    let short = Harmonics::new(&short_settings, b).expect("track");
    let offset = short.first_k - long.first_k;
    assert_eq!(offset, 15);
    assert_eq!(short.left[..], long.left[offset..]);
    assert_eq!(short.right[..], long.right[offset..]);
}

/// The car-centre floor acceleration's spectrum over the default profile's
/// harmonics at `speed_kmh`, for a band ending at `max_wavelength_m`:
/// (Hz, power) per harmonic, `|H(f_k)|² a_k²` with H the car's frequency
/// response to the profile and a_k the harmonic's amplitude (zero outside
/// the band, as the track leaves it out).
fn centre_spectrum(speed_kmh: f64, max_wavelength_m: f64) -> Vec<(f64, f64)> {
    let settings = TrackSettings {
        max_wavelength_m,
        ..TrackSettings::default()
    };
    let length = settings.section_length_m;
    let d_omega = std::f64::consts::TAU / length;
    let speed = speed_kmh / 3.6;
    // Up to 3 Hz: harmonics 1 … 3 L / v.
    let last = (3.0 * length / speed) as usize;
    let freqs: Vec<f64> = (1..=last).map(|k| k as f64 * speed / length).collect();
    let response = frf(
        &VehicleParams::default(),
        &Suspension::default(),
        Load::No,
        ModelKind::Rigid,
        speed_kmh,
        &freqs,
    )
    .expect("frf");
    freqs
        .iter()
        .zip(&response.centre)
        .enumerate()
        .map(|(i, (&f, &h))| {
            let k = i + 1;
            let in_band = length / k as f64 <= max_wavelength_m;
            let omega = k as f64 * d_omega;
            let amplitude_squared = 2.0 * vertical_psd(settings.spectrum, omega) * d_omega;
            (
                f,
                if in_band {
                    h * h * amplitude_squared
                } else {
                    0.0
                },
            )
        })
        .collect()
}

#[test]
fn at_300_kmh_the_floor_spectrum_shows_the_body_bounce_peak() {
    let spectrum = centre_spectrum(300.0, DEFAULT_MAX_WAVELENGTH_M);
    let (peak_hz, peak) = spectrum
        .iter()
        .copied()
        .filter(|(f, _)| *f >= 0.3)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("harmonics");
    // Body bounce: f_n 0.67 Hz; the floor's acceleration over the profile's
    // f⁻² displacement peaks just above it, before the bogie distance's
    // filter zero at 2.38 Hz.
    assert!(
        (0.6..=1.0).contains(&peak_hz),
        "peak at {peak_hz} Hz: {spectrum:?}"
    );
    let power_at = |hz: f64| {
        spectrum
            .iter()
            .min_by(|a, b| (a.0 - hz).abs().total_cmp(&(b.0 - hz).abs()))
            .map(|p| p.1)
            .expect("harmonic")
    };
    assert!(power_at(0.45) < 0.8 * peak && power_at(2.0) < 0.5 * peak);
    // With the band cut at 80 m nothing reaches the body below 1.04 Hz,
    // and the largest power sits above that edge.
    let cut = centre_spectrum(300.0, 80.0);
    assert!(
        cut.iter()
            .filter(|(f, _)| *f < 1.04)
            .all(|(_, p)| *p == 0.0)
    );
    let (cut_peak_hz, _) = cut
        .iter()
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("harmonics");
    assert!(cut_peak_hz > 1.04, "{cut_peak_hz}");
}

/// A curve case at 180 km/h, R 6000 m (the study's largest cant excess),
/// with a short transition and no tangent so that the car is in the full
/// curve after about a second and a half.
fn steady_curve_case(anti_roll_bar_knm_per_rad: f64) -> SimulationCase {
    let mut case = SimulationCase::default();
    case.vehicle.anti_roll_bar_knm_per_rad = anti_roll_bar_knm_per_rad;
    case.condition.speed_kmh = 180.0;
    case.condition.radius_m = Some(6000.0);
    case.settings.curve.tangent_length_m = 0.0;
    case.settings.curve.max_cant_rate_mm_per_s = 280.0;
    case
}

/// The curve's own part of the front-left air spring and axle box at the
/// end of the record (m): the hybrid's curve run minus its straight run on
/// the same track (the model is linear, so the track's part cancels).
fn quasi_static_travel(case: &SimulationCase) -> (f64, f64) {
    let run = |case: &SimulationCase| {
        case.check()
            .expect("valid")
            .run_with_limits()
            .expect("run")
            .1
    };
    let curved = run(case);
    let mut straight_case = case.clone();
    straight_case.condition.radius_m = None;
    let straight = run(&straight_case);
    let last =
        |signals: &[Vec<f64>], index: usize| signals[index].last().copied().expect("samples");
    (
        last(&curved.air_spring_m, 0) - last(&straight.air_spring_m, 0),
        last(&curved.axle_box_m, 0) - last(&straight.axle_box_m, 0),
    )
}

/// The closed form of the steady curve: the car body's and the bogies'
/// roll (both bogies alike) from two equations, with the cant θ = h/2b,
/// S the secondary roll stiffness, P the primary, G = m g (h_cg − h_s):
/// `(S − G) φ_c − S φ_t = −m (v²/R)(h_cg − h_s)` and
/// `−S φ_c + (S + P) φ_t = P θ − m a_u (h_s − r₀)`.
/// Returns (front-left air-spring travel, front-left axle-box travel, φ_c − θ).
fn closed_form_curve(case: &SimulationCase) -> (f64, f64, f64) {
    let v =
        CheckedVehicle::new(&case.vehicle, &case.suspension, case.condition.load).expect("valid");
    let speed = case.condition.speed_kmh / 3.6;
    let radius = case.condition.radius_m.expect("a curve");
    let curve = &case.settings.curve;
    let cant_m = (11.8 * curve.design_speed_kmh.powi(2) / radius).min(curve.max_cant_mm) * 1e-3;
    let theta = cant_m / (2.0 * v.b);
    let centrifugal = speed * speed / radius;
    let unbalanced = centrifugal - GRAVITY * theta;
    let s = 4.0 * v.ks * v.d_s * v.d_s + 2.0 * v.anti_roll_bar;
    let p = 8.0 * v.kp * v.d_p * v.d_p;
    let m = v.body_mass_kg;
    let h = v.cg_height - v.secondary_height;
    let g = m * GRAVITY * h;
    let k = Matrix2::new(s - g, -s, -s, s + p);
    let f = nalgebra::Vector2::new(
        -m * centrifugal * h,
        p * theta - m * unbalanced * (v.secondary_height - v.wheel_radius),
    );
    let roll = k.lu().solve(&f).expect("regular");
    let (body, bogie) = (roll[0], roll[1]);
    (
        v.d_s * (body - bogie),
        v.d_p * (bogie - theta),
        body - theta,
    )
}

#[test]
fn curving_travel_matches_the_closed_form_with_and_without_the_bar() {
    let mut air_spring = Vec::new();
    for bar in [2500.0, 0.0] {
        let case = steady_curve_case(bar);
        let (air, axle) = quasi_static_travel(&case);
        let (air_expected, axle_expected, lean) = closed_form_curve(&case);
        assert!(
            (air / air_expected - 1.0).abs() < 1e-4,
            "bar {bar}: air spring {air} against {air_expected}"
        );
        assert!(
            (axle / axle_expected - 1.0).abs() < 1e-4,
            "bar {bar}: axle box {axle} against {axle_expected}"
        );
        // 180 km/h on R 6000 m with 175 mm of cant is a cant excess: the
        // body leans inward, the outer (left) air spring extends.
        assert!(lean > 0.0 && air > 0.0, "bar {bar}: {lean}, {air}");
        air_spring.push(air);
    }
    // The bar cuts the quasi-static air-spring travel several-fold.
    eprintln!(
        "quasi-static air-spring travel at 180 km/h, R 6000 m: {:.2} mm with the bar, {:.2} mm without",
        air_spring[0] * 1e3,
        air_spring[1] * 1e3
    );
    assert!(
        air_spring[1] > 4.0 * air_spring[0],
        "with the bar {} mm, without {} mm",
        air_spring[0] * 1e3,
        air_spring[1] * 1e3
    );
}

#[test]
fn the_bar_leaves_straight_track_vertical_ride_almost_unchanged() {
    let w = |bar: f64| {
        let mut case = SimulationCase::default();
        case.vehicle.anti_roll_bar_knm_per_rad = bar;
        case.settings.solver = SolverKind::Freq;
        case.check().expect("valid").run().expect("run").figures
    };
    let (with, without) = (w(2500.0), w(0.0));
    // Roll reaches W only through the measuring points 1 m off the
    // centreline; the car centre sees none of it.
    assert!(
        (with.w / without.w - 1.0).abs() < 0.01,
        "{} against {}",
        with.w,
        without.w
    );
    assert!((with.w_centre - without.w_centre).abs() < 1e-9 * without.w_centre);
    assert!(with.w != without.w, "the bar acts on the off-centre points");
}

#[test]
fn a_car_whose_weight_outweighs_its_roll_stiffness_is_refused() {
    let vehicle = VehicleParams {
        anti_roll_bar_knm_per_rad: 0.0,
        car_body_cg_height_m: 3.5,
        ..VehicleParams::default()
    };
    let suspension = Suspension {
        ksz_kn_per_m: 60.0,
        ..Suspension::default()
    };
    match CheckedVehicle::new(&vehicle, &suspension, Load::Full) {
        Err(SimError::RollUnstable {
            suspension_mn_m_per_rad,
            gravity_mn_m_per_rad,
        }) => assert!(suspension_mn_m_per_rad < gravity_mn_m_per_rad),
        other => panic!("expected a roll instability, got {other:?}"),
    }
    // The default bar holds the same car.
    let with_bar = VehicleParams {
        anti_roll_bar_knm_per_rad: 2500.0,
        ..vehicle
    };
    assert!(CheckedVehicle::new(&with_bar, &suspension, Load::Full).is_ok());
}

fn mode_of(modes: &[Mode], motion: Motion) -> Mode {
    *modes
        .iter()
        .find(|m| m.motion == motion)
        .unwrap_or_else(|| panic!("{motion:?} missing from {modes:?}"))
}

/// A two-DOF system `M = diag(m1, m2)`, K, C: the undamped natural
/// frequencies (Hz, ascending) in closed form, and whether λ is a root of
/// `det(λ²M + λC + K)`.
struct TwoDof {
    mass: [f64; 2],
    stiffness: Matrix2<f64>,
    damping: Matrix2<f64>,
}

impl TwoDof {
    fn natural_hz(&self) -> [f64; 2] {
        let [m1, m2] = self.mass;
        let k = &self.stiffness;
        // det(K − ω²M) = m1 m2 ω⁴ − (k11 m2 + k22 m1) ω² + det K.
        let a = m1 * m2;
        let b = -(k[(0, 0)] * m2 + k[(1, 1)] * m1);
        let c = k.determinant();
        let root = (b * b - 4.0 * a * c).sqrt();
        let hz = |w2: f64| w2.sqrt() / std::f64::consts::TAU;
        [hz((-b - root) / (2.0 * a)), hz((-b + root) / (2.0 * a))]
    }

    fn is_root(&self, lambda: Complex64) -> bool {
        let entry = |i: usize, j: usize| {
            let mass = if i == j { self.mass[i] } else { 0.0 };
            lambda * lambda * mass + lambda * self.damping[(i, j)] + self.stiffness[(i, j)]
        };
        let det = entry(0, 0) * entry(1, 1) - entry(0, 1) * entry(1, 0);
        let scale = entry(0, 0).norm() * entry(1, 1).norm() + entry(0, 1).norm_sqr();
        det.norm() < 1e-9 * scale
    }
}

/// The eigenvalue of an underdamped mode from its damped frequency and ζ.
fn eigenvalue(mode: &Mode) -> Complex64 {
    let damped = std::f64::consts::TAU * mode.damped_frequency_hz.expect("oscillates");
    let zeta = mode.damping_ratio;
    Complex64::new(-zeta * damped / (1.0 - zeta * zeta).sqrt(), damped)
}

#[test]
fn every_mode_matches_the_eigen_analysis_of_its_reduced_system() {
    for load in [Load::No, Load::Full] {
        let vehicle = VehicleParams::default();
        let suspension = Suspension::default();
        let v = CheckedVehicle::new(&vehicle, &suspension, load).expect("valid");
        let modes = vehicle_modes(&vehicle, &suspension, load, ModelKind::Rigid).expect("modes");
        let (ks, cs, kp, cp) = (v.ks, v.cs, v.kp, v.cp);
        let lc = v.l_c;
        // Bounce: z_c and the bogies together (z_t1 = z_t2 = w).
        let bounce = TwoDof {
            mass: [v.body_mass_kg, 2.0 * v.bogie_mass_kg],
            stiffness: Matrix2::new(4.0 * ks, -4.0 * ks, -4.0 * ks, 4.0 * ks + 8.0 * kp),
            damping: Matrix2::new(4.0 * cs, -4.0 * cs, -4.0 * cs, 4.0 * cs + 8.0 * cp),
        };
        // Pitch: θ_c and the bogies against each other (z_t1 = −z_t2 = u).
        let pitch = TwoDof {
            mass: [v.body_pitch_inertia, 2.0 * v.bogie_mass_kg],
            stiffness: Matrix2::new(
                4.0 * ks * lc * lc,
                -4.0 * ks * lc,
                -4.0 * ks * lc,
                4.0 * ks + 8.0 * kp,
            ),
            damping: Matrix2::new(
                4.0 * cs * lc * lc,
                -4.0 * cs * lc,
                -4.0 * cs * lc,
                4.0 * cs + 8.0 * cp,
            ),
        };
        // Roll: φ_c and both bogies alike, with the bar and gravity.
        let s = 4.0 * ks * v.d_s * v.d_s + 2.0 * v.anti_roll_bar;
        let roll = TwoDof {
            mass: [v.body_roll_inertia, 2.0 * v.bogie_roll_inertia],
            stiffness: Matrix2::new(
                s - v.gravity_roll_stiffness(),
                -s,
                -s,
                s + 8.0 * kp * v.d_p * v.d_p,
            ),
            damping: {
                let c = 4.0 * cs * v.d_s * v.d_s;
                Matrix2::new(c, -c, -c, c + 8.0 * cp * v.d_p * v.d_p)
            },
        };
        // The bogies rolling against each other leave the body still: one
        // DOF per bogie, the lowest bogie roll.
        let bogie_roll = mode_of(&modes, Motion::BogieRoll);
        let k_roll = s / 2.0 + 4.0 * kp * v.d_p * v.d_p;
        let c_roll = 2.0 * cs * v.d_s * v.d_s + 4.0 * cp * v.d_p * v.d_p;
        let i_roll = v.bogie_roll_inertia;
        let f_n = (k_roll / i_roll).sqrt() / std::f64::consts::TAU;
        assert!((bogie_roll.natural_frequency_hz / f_n - 1.0).abs() < 1e-9);
        let lambda = eigenvalue(&bogie_roll);
        let residual = lambda * lambda * i_roll + lambda * c_roll + k_roll;
        assert!(residual.norm() < 1e-9 * k_roll, "{bogie_roll:?}");
        for (system, motions) in [
            (
                &bounce,
                vec![(Motion::BodyBounce, 0), (Motion::BogieBounceInPhase, 1)],
            ),
            (
                &pitch,
                vec![(Motion::BodyPitch, 0), (Motion::BogieBounceAntiPhase, 1)],
            ),
            (&roll, vec![(Motion::BodyRoll, 0)]),
        ] {
            let expected = system.natural_hz();
            for (motion, root) in motions {
                let f_n = expected[root];
                let mode = mode_of(&modes, motion);
                assert!(
                    (mode.natural_frequency_hz / f_n - 1.0).abs() < 1e-9,
                    "{load:?} {motion:?}: {} against {f_n}",
                    mode.natural_frequency_hz
                );
                assert!(
                    system.is_root(eigenvalue(&mode)),
                    "{load:?} {motion:?}: {mode:?}"
                );
                // Non-proportional damping: |λ| is neither f_n nor f_d.
                let f_d = mode.damped_frequency_hz.expect("oscillates");
                assert!(f_d < mode.natural_frequency_hz, "{mode:?}");
            }
        }
        // Table 1's body bounce, empty: 0.67 Hz undamped.
        if load == Load::No {
            let f_n = mode_of(&modes, Motion::BodyBounce).natural_frequency_hz;
            assert!((f_n - 0.667).abs() < 0.005, "{f_n}");
        }
    }
}

#[test]
fn an_overdamped_mode_has_no_damped_frequency() {
    let suspension = Suspension {
        kpz_kn_per_m: 700.0,
        cpz_kns_per_m: 32.5,
        ..Suspension::default()
    };
    let vehicle = VehicleParams::default();
    let v = CheckedVehicle::new(&vehicle, &suspension, Load::No).expect("valid");
    let modes = vehicle_modes(&vehicle, &suspension, Load::No, ModelKind::Rigid).expect("modes");
    let pitch = mode_of(&modes, Motion::BogiePitch);
    // A bogie's pitch is its own single DOF: k = 4 k_p l_t², c = 4 c_p l_t².
    let k = 4.0 * v.kp * v.l_t.powi(2);
    let c = 4.0 * v.cp * v.l_t.powi(2);
    let j = v.bogie_pitch_inertia;
    let zeta = c / (2.0 * (k * j).sqrt());
    assert!(zeta > 1.0, "an overdamped case: {zeta}");
    assert!(pitch.overdamped() && pitch.damped_frequency_hz.is_none());
    assert!((pitch.damping_ratio / zeta - 1.0).abs() < 1e-6, "{pitch:?}");
    let f_n = (k / j).sqrt() / std::f64::consts::TAU;
    assert!((pitch.natural_frequency_hz / f_n - 1.0).abs() < 1e-9);
}

#[test]
fn undamped_frequencies_are_those_of_an_independent_generalised_eigen_solve() {
    // Cholesky of M, then the symmetric eigenproblem of L⁻¹ K L⁻ᵀ: another
    // route than the modes' M^{-1/2}, on every DOF of both models.
    for kind in [ModelKind::Rigid, ModelKind::Flexible] {
        let vehicle = VehicleParams::default();
        let suspension = Suspension::default();
        let checked = CheckedVehicle::new(&vehicle, &suspension, Load::Half).expect("valid");
        let model = railopt_simulator::vehicle::Model::new(&checked, kind);
        let l = model.mass.clone().cholesky().expect("positive mass").l();
        let l_inv = l.try_inverse().expect("regular");
        let a: DMatrix<f64> = &l_inv * &model.stiffness * l_inv.transpose();
        let mut all: Vec<f64> = nalgebra::SymmetricEigen::new(a)
            .eigenvalues
            .iter()
            .map(|w2| w2.sqrt() / std::f64::consts::TAU)
            .collect();
        all.sort_by(f64::total_cmp);
        let modes = vehicle_modes(&vehicle, &suspension, Load::Half, kind).expect("modes");
        for mode in &modes {
            let nearest = all
                .iter()
                .map(|f| (f / mode.natural_frequency_hz - 1.0).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-9, "{kind:?} {mode:?} not in {all:?}");
        }
        let expected = if kind == ModelKind::Flexible { 8 } else { 7 };
        assert_eq!(modes.len(), expected, "{modes:?}");
    }
}
